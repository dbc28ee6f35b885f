"""The kernel cache's checks, on files the tests write (the live cache is left alone: a
damaged entry in it would cost the rest of the suite a recompile)."""

import hashlib
import json
from types import SimpleNamespace

from hopperlab.kernels import cache as _cache

from hopperlab.maps import warmup as _warmup
def test_a_kernel_source_edited_between_digest_and_import_is_not_cached_under_the_digest(
        tmp_path):
    """The digest's sources against the files as they are when a later module is imported
    (route: the files' own SHA-256, written by the test)."""
    for name in _cache.KERNEL_SOURCES:
        (tmp_path / name).write_text(f"# {name}\n")
    digested = _cache._file_digests(tmp_path)
    later = set(_cache.KERNEL_SOURCES)  # as if every kernel module came after the digest
    assert _cache.as_digested(tmp_path, digested, later)
    (tmp_path / "batch.py").write_text("# edited\n")
    assert not _cache.as_digested(tmp_path, digested, later)
    # a module imported before the digest runs its old code: an edit to it changes nothing
    assert _cache.as_digested(tmp_path, digested, later - {"batch.py"})


def _entry(tmp_path):
    """A cache entry laid out as numba's: an index, one data file, and the checksums."""
    index, data = tmp_path / "k-1.py311.nbi", tmp_path / "k-1.py311.1.nbc"
    index.write_bytes(b"index")
    data.write_bytes(b"compiled code")
    sums = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (index, data)}
    (tmp_path / "k-1.py311.nbi.sha256").write_text(json.dumps(sums))
    cf = SimpleNamespace(_cache_path=str(tmp_path), _index_path=str(index),
                         _data_name_pattern="k-1.py311.{number:d}.nbc")
    return SimpleNamespace(_cache=SimpleNamespace(_cache_file=cf)), data


def test_a_damaged_entry_is_not_cached_so_the_client_recompiles_before_its_workers(
        tmp_path, monkeypatch):
    kernel, data = _entry(tmp_path)
    monkeypatch.setattr(_warmup, "_kernels", lambda: (kernel,))
    assert _warmup.cached()
    data.write_bytes(b"compiled cod")  # truncated by one byte: the checksum differs
    assert not _warmup.cached()
