"""Output written whole or not at all: the one writer behind every file hopperlab makes.

- :func:`atomic_path` hands out a temporary path beside the target (same directory, same
  suffix, so matplotlib and Pillow pick the format from it); when the block ends without an
  error the file is flushed to disk, given the directory's usual permissions (0666 less the
  umask) and renamed onto the target, else removed.
- :class:`Staging` is a multi-file job's run-private directory inside the output directory:
  files are made there and published together under a lock when the job succeeds, the
  manifest last, so a reader never sees two runs mixed; a killed run's staging directory is
  removed by the next run.
- Every failure to write becomes an :class:`OutputError` (a ``ValueError``) that names the path
  and the reason.
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

STAGING_PREFIX = ".hopperlab-run-"
STALE = 86400.0  # s: another machine's temporary file or staging directory older is abandoned


def _host() -> str:
    import re
    import socket

    return re.sub(r"[^A-Za-z0-9]", "_", socket.gethostname())[:40] or "host"


OWNER = f"{_host()}-{os.getpid()}"  # names this process's temporaries on shared storage too


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


class OutputError(ValueError):
    """An output that cannot be written: the path and why."""

    def __init__(self, path, reason: str):
        super().__init__(f"cannot write {path}: {reason}")
        self.path = Path(path)


def _reason(e: OSError) -> str:
    if isinstance(e, IsADirectoryError):
        return "it is a directory"
    if isinstance(e, NotADirectoryError):
        return "a part of the path is a file, not a directory"
    if isinstance(e, FileExistsError):
        return "a part of the path exists and is not a directory"
    return (e.strerror or str(e)).lower()


def _directory(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(path, _reason(e)) from None
    except RecursionError:
        raise OutputError(str(path)[:80] + "...", "the path is nested too deeply") from None
    if not path.is_dir():
        raise OutputError(path, "it exists and is not a directory")


def output_file(text: str, default_name: str) -> Path:
    """The file a user means by ``--out TEXT``: TEXT itself, or ``default_name`` inside it
    when TEXT names a directory (an existing one, or one written with a trailing slash)."""
    if not text:
        raise OutputError("''", "the output path is empty: give a file or a directory")
    path = Path(text)
    if text.endswith(("/", os.sep)) or path.is_dir():
        return path / default_name
    return path


@contextmanager
def atomic_path(path):
    """A temporary path to write ``path`` through (see the module docstring). A symbolic link
    is written through (the file it names is replaced, the link stays); a device or pipe that
    already exists (``/dev/null``) is written to directly, never replaced."""
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.is_dir():
        raise OutputError(path, "it is a directory")
    if path.exists() and not path.is_file():  # a device, a pipe, a socket: write into it
        try:
            yield path
        except OSError as e:
            raise OutputError(path, _reason(e)) from None
        return
    _directory(path.parent)
    _clean_temporaries(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{OWNER}.",
                                   suffix=path.suffix)
        os.close(fd)
    except OSError as e:
        raise OutputError(path, _reason(e)) from None
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except OSError as e:
        raise OutputError(path, _reason(e)) from None
    finally:
        tmp.unlink(missing_ok=True)


def _clean_temporaries(path: Path) -> None:
    """Remove temporary files that killed writers of ``path`` left behind."""
    for tmp in path.parent.glob(f".{glob_escape(path.name)}.*"):
        if _abandoned(tmp.name[len(path.name) + 2:].split(".")[0], tmp):
            tmp.unlink(missing_ok=True)


def glob_escape(name: str) -> str:
    import glob

    return glob.escape(name)


def write_atomic(path, data: str | bytes) -> Path:
    """Write all of ``data`` (text as UTF-8) to ``path`` or nothing."""
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
    return Path(path)


def _abandoned(owner: str, path: Path) -> bool:
    """Whether the temporary ``path`` of writer ``owner`` (``host-pid``) is abandoned: its
    process is gone, if it ran on this machine; it is older than STALE, if it ran on another
    (a pid of another machine says nothing here: on shared storage, its file may be live)."""
    host, _, pid = owner.rpartition("-")
    if not pid.isdigit():
        return False  # not a name this writer gives
    if host == _host():
        return not _alive(int(pid))
    import time

    try:
        return time.time() - path.stat().st_mtime > STALE
    except OSError:
        return False


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this machine runs (psutil: os.kill(pid, 0) would end it on
    Windows)."""
    import psutil

    return psutil.pid_exists(pid)


def staged_files(directory: Path) -> dict[str, str]:
    """Every file in ``directory`` with its SHA-256: the ``"files"`` of a manifest."""
    import hashlib

    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(directory).iterdir()) if p.is_file()}


def _listed(manifest: Path) -> set[str]:
    """The plain file names a published manifest lists (none if it is absent or damaged)."""
    import json

    try:
        files = json.loads(manifest.read_text()).get("files", {})
    except (OSError, ValueError, AttributeError):
        return set()
    return {n for n in files if isinstance(n, str) and n == Path(n).name and n}


def lock(directory: Path):
    """An exclusive lock on ``directory`` between the processes of this machine (filelock:
    any OS), held while a run publishes into it or makes a store in it. Its file lives in the
    system's temporary directory, named after the directory's resolved path, so that nothing
    is left in the output. Runs on other machines do not see it: an atlas store is made
    without it (``atlases.store.prepare``), and two machines publishing into one shared
    directory at the same moment may interleave their sets (each file is still whole)."""
    import hashlib

    from filelock import FileLock

    key = hashlib.sha256(str(Path(directory).resolve()).encode()).hexdigest()[:32]
    return FileLock(str(Path(tempfile.gettempdir()) / f"hopperlab-{key}.lock"))


class Staging:
    """A run-private directory inside ``out`` whose files are published together.

    >>> with Staging(out) as st:
    ...     write_atomic(st / "a.csv", text)
    ...     st.publish(manifest="summary.json")
    """

    def __init__(self, out) -> None:
        self.out = Path(out)
        self.dir: Path | None = None

    def __enter__(self) -> Staging:
        _directory(self.out)
        self.clean_leftovers()
        self.dir = self.out / f"{STAGING_PREFIX}{OWNER}-{secrets.token_hex(4)}"
        try:
            self.dir.mkdir()
        except OSError as e:
            raise OutputError(self.out, _reason(e)) from None
        return self

    def __truediv__(self, name: str) -> Path:
        assert self.dir is not None  # set by __enter__: a Staging is used in a with block
        return self.dir / name

    def files(self) -> dict[str, str]:
        """Every file staged so far with its SHA-256 (:func:`staged_files`): a manifest's
        ``"files"``."""
        assert self.dir is not None  # set by __enter__: a Staging is used in a with block
        return staged_files(self.dir)

    def clean_leftovers(self) -> None:
        """Remove staging directories of runs that are no longer alive."""
        for d in self.out.glob(f"{STAGING_PREFIX}*"):
            if _abandoned(d.name[len(STAGING_PREFIX):].rpartition("-")[0], d):
                shutil.rmtree(d, ignore_errors=True)

    def publish(self, manifest: str | None = None) -> list[Path]:
        """Move every staged file into ``out`` (``manifest`` last) under an exclusive lock, so
        that concurrent runs publish one after the other. With ``manifest`` (a JSON file whose
        ``"files"`` lists the set), the files the previous set's manifest listed that this set
        does not have are removed before the new manifest lands: what lies beside a manifest
        is always its own set."""
        assert self.dir is not None  # set by __enter__: a Staging is used in a with block
        names = sorted(p.name for p in self.dir.iterdir() if p.is_file())
        if manifest in names:
            names.remove(manifest)
            names.append(manifest)
        try:
            with lock(self.out):
                stale = _listed(self.out / manifest) - set(names) if manifest else set()
                for name in names:
                    if name == manifest:
                        for old in sorted(stale):
                            if (self.out / old).is_file():
                                (self.out / old).unlink()
                    os.replace(self.dir / name, self.out / name)
        except OSError as e:
            raise OutputError(self.out, _reason(e)) from None
        return [self.out / n for n in names]

    def __exit__(self, *exc) -> None:
        if self.dir is not None:
            shutil.rmtree(self.dir, ignore_errors=True)
