"""Keep numba's on-disk kernel cache honest: never stale, never fatal.

numba keys a cached kernel to its own source file only, not to the functions it inlines from
other files, and it trusts whatever it finds on disk. hopperlab therefore gives its kernels a
locator of its own (installed before any kernel is decorated):

- **Keyed by content.** Every kernel's cache lives in a directory named after the SHA-256 of
  all kernel sources together (``KERNEL_SOURCES``), and that digest is also the source stamp
  numba checks. An edit anywhere in the kernel sources means a new directory; a process that
  imported the old sources compiles the old code into the old directory, never under the new
  key. Directories of other digests are pruned.
- **Wherever numba may cache.** The directory is made under ``NUMBA_CACHE_DIR`` when the user
  sets it, else under the package's ``__pycache__`` when writable, else under the user's cache
  directory (``$XDG_CACHE_HOME`` or ``~/.cache``): a read-only install works.
- **Keyed by what was compiled.** A kernel module imported after the digest was taken is
  checked against it when its kernels are decorated; if its file changed in between, this
  process compiles its kernels into a private directory of its own, removed when it exits.
- **Checked before it is trusted.** After numba saves a kernel, the SHA-256 of its index and
  data files is written beside them; before a load they are compared, and a file that differs,
  is missing or cannot be read is treated as absent: it is removed and the kernel recompiled,
  with one line on stderr. A load that raises for any reason is handled the same way.

This relies on ``numba.core.caching`` (its locator list and ``Cache`` load/save); if that
changes, the guard steps aside and numba's own caching applies.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import sys
import tempfile
from pathlib import Path

# every module a kernel reads code or constants from (tests/test_batch.py checks the imports)
KERNEL_SOURCES = ("appendix.py", "batch.py", "dop853.py", "flight.py", "newton.py", "record.py",
                  "stance.py", "status.py", "stride.py")
HERE = Path(__file__).parent
SUBDIR = "hopperlab-kernels"
_warned = False


def source_digest(here: Path = HERE) -> str:
    """SHA-256 of every kernel source, in a fixed order."""
    h = hashlib.sha256()
    for name in KERNEL_SOURCES:
        h.update(name.encode() + b"\0" + (here / name).read_bytes() + b"\0")
    return h.hexdigest()


def _file_digests(here: Path = HERE) -> dict[str, str]:
    return {name: hashlib.sha256((here / name).read_bytes()).hexdigest()
            for name in KERNEL_SOURCES}


def _imported() -> set[str]:
    return {name for name in KERNEL_SOURCES if f"{__package__}.{name[:-3]}" in sys.modules}


DIGEST = source_digest()
_DIGESTED = _file_digests()  # each kernel source as DIGEST saw it
_IMPORTED_FIRST = _imported()  # kernel modules this process had imported before that


def as_digested(here: Path = HERE, digested: dict | None = None,
                names: set | None = None) -> bool:
    """Whether the kernel sources ``names`` (default: those this process imported after
    DIGEST was taken) are still the ones DIGEST was taken from. A module edited in between is
    compiled by this process from its new source, which must not be cached under DIGEST (nor
    served to other processes); a module imported before runs its old code."""
    digested = _DIGESTED if digested is None else digested
    names = _imported() - _IMPORTED_FIRST if names is None else names
    try:
        now = _file_digests(here)
    except OSError:
        return False
    return all(now[name] == digested[name] for name in names)


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _bases() -> list[Path]:
    from numba.core import config

    out = []
    if config.CACHE_DIR:  # type: ignore[attr-defined]  # numba sets its config at import
        out.append(Path(config.CACHE_DIR))  # type: ignore[attr-defined]
    out.append(HERE / "__pycache__")
    out.append(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "hopperlab")
    return out


def cache_dir() -> Path | None:
    """The directory the kernels of these sources are cached in (None: nowhere writable)."""
    for base in _bases():
        if _writable(base / SUBDIR / DIGEST[:24]):
            return base / SUBDIR / DIGEST[:24]
    return None


def _say(message: str) -> None:
    """A damaged cache entry, once per process, as a warning of the ``hopperlab`` logger."""
    global _warned
    if not _warned:
        logging.getLogger(__name__).warning(message)
        _warned = True


def _prune(current: Path) -> None:
    """Remove cache directories of other kernel sources (best effort): at once inside the
    package (they belong to its own earlier sources), after 30 days elsewhere (a shared cache
    directory may serve other installs)."""
    import time

    in_tree = current.is_relative_to(HERE)
    for other in current.parent.glob("*"):
        if other == current or not other.is_dir():
            continue
        try:
            old = time.time() - other.stat().st_mtime > 30 * 86400
        except OSError:
            continue
        if in_tree or old:
            shutil.rmtree(other, ignore_errors=True)


class _Files:
    """The on-disk files of one kernel's cache: index, data files and their checksums."""

    def __init__(self, cache):
        cf = cache._cache_file
        self.dir = Path(cf._cache_path)
        self.index = Path(cf._index_path)
        self.pattern = cf._data_name_pattern.replace("{number:d}", "*")
        self.sums = self.index.with_name(self.index.name + ".sha256")

    def _present(self) -> list[Path]:
        if not (self.index.exists() or self.sums.exists()):
            return []
        return [self.index] + sorted(self.dir.glob(self.pattern))

    def intact(self) -> bool:
        present = self._present()
        if not present:
            return True  # nothing cached: numba compiles
        try:
            sums = json.loads(self.sums.read_text())
            return all(hashlib.sha256(p.read_bytes()).hexdigest() == sums.get(p.name)
                       for p in present)
        except (OSError, ValueError):
            return False

    def record(self) -> None:
        sums = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in self._present()}
        tmp = self.sums.with_name(f"{self.sums.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(sums))
        os.replace(tmp, self.sums)

    def remove(self) -> None:
        for p in [self.sums, self.index, *sorted(self.dir.glob(self.pattern))]:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)


def intact(cache) -> bool:
    """Whether one kernel's cache entry matches its checksums (the check made before a load)."""
    try:
        return _Files(cache).intact()
    except Exception:  # noqa: BLE001 - an unreadable entry is not intact
        return False


def _ours(cache) -> bool:
    return isinstance(getattr(cache._impl, "locator", None), KernelCacheLocator)


def _forget(cache) -> None:
    """Remove one kernel's cache entry, whatever state it is in (best effort)."""
    try:
        _Files(cache).remove()
    except Exception:  # noqa: BLE001
        pass


def _guard(Cache) -> None:
    load, save = Cache.load_overload, Cache.save_overload
    if getattr(load, "_hopperlab", False):
        return

    def load_overload(self, sig, target_context):
        if not _ours(self):
            return load(self, sig, target_context)
        try:
            files = _Files(self)
            if not files.intact():
                files.remove()
                _say("a cached compiled kernel did not match its checksum; recompiling it")
                return None
            return load(self, sig, target_context)
        except Exception as e:  # noqa: BLE001 - a cache entry must never break the program
            _forget(self)
            _say(f"a cached compiled kernel could not be read ({type(e).__name__}); "
                 "recompiling it")
            return None

    def save_overload(self, sig, data):
        if not _ours(self):
            return save(self, sig, data)
        try:
            save(self, sig, data)
            _Files(self).record()
        except Exception as e:  # noqa: BLE001 - the kernel runs from memory all the same
            _forget(self)
            _say(f"a compiled kernel could not be cached ({type(e).__name__}); it runs "
                 "uncached this time")

    load_overload._hopperlab = True  # type: ignore[attr-defined]  # the mark of our guard
    Cache.load_overload, Cache.save_overload = load_overload, save_overload


try:
    from numba.core import caching as _caching

    class KernelCacheLocator(_caching._SourceFileBackedLocatorMixin, _caching._CacheLocator):
        """hopperlab's kernels: cached in :func:`cache_dir`, stamped with :data:`DIGEST`."""

        _dir: Path | None = None

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(self._dir)

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return DIGEST

        @classmethod
        def from_function(cls, py_func, py_file):
            if cls._dir is None or not getattr(py_func, "__module__", "").startswith("hopperlab."):
                return None
            if not as_digested():  # sources edited while this process imported them
                cls._dir = _scratch()
            return super().from_function(py_func, py_file)

    _AVAILABLE = True
except (ImportError, AttributeError):  # another numba: its own caching applies
    _AVAILABLE = False


_SCRATCH: Path | None = None


def _scratch() -> Path:
    """A private cache directory for a process whose kernel sources changed under it (removed
    when it exits): its kernels are compiled from what it imported and shared with nobody."""
    global _SCRATCH
    if _SCRATCH is None:
        import atexit

        _SCRATCH = Path(tempfile.mkdtemp(prefix="hopperlab-kernels-"))
        atexit.register(shutil.rmtree, _SCRATCH, True)
        _say("the kernel sources changed while this process imported them: its kernels are "
             "compiled for it alone, not cached")
    return _SCRATCH


def install() -> Path | None:
    """Route hopperlab's kernels through :class:`KernelCacheLocator`; returns the directory."""
    if not _AVAILABLE:
        return None
    if KernelCacheLocator._dir is None:
        KernelCacheLocator._dir = cache_dir()
        if KernelCacheLocator._dir is not None:
            _prune(KernelCacheLocator._dir)
    impl = getattr(_caching, "CacheImpl", None) or getattr(_caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):  # another numba: its own caching applies
        return None
    if KernelCacheLocator not in classes:
        classes.insert(0, KernelCacheLocator)
    _guard(_caching.Cache)
    return KernelCacheLocator._dir
