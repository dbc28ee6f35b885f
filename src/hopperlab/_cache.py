"""Keep numba's on-disk kernel cache honest.

numba invalidates a cached function when its own source file changes, but not when a function
it inlines from another file does: an edit to ``_stance.py`` would leave ``_batch.py``'s cached
kernels running the old stance code. So the cache is dropped whenever any kernel source
changes, before the first kernel loads.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

KERNEL_SOURCES = ("_appendix.py", "_batch.py", "_flight.py", "_stance.py", "_status.py", "_stride.py")
MARKER = "hopperlab-kernels.sha256"


def drop_stale(here: Path | None = None) -> bool:
    """Remove cached kernels compiled from other kernel sources; True if any were removed."""
    here = Path(__file__).parent if here is None else Path(here)
    cache = here / "__pycache__"
    try:
        digest = hashlib.sha256(b"".join((here / f).read_bytes() for f in KERNEL_SOURCES)).hexdigest()
        marker = cache / MARKER
        if marker.exists() and marker.read_text() == digest:
            return False
        stems = {f[:-3] for f in KERNEL_SOURCES}
        stale = [f for f in cache.glob("*.nb[ic]") if f.name.split(".")[0] in stems]
        for f in stale:
            f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        marker.write_text(digest)
        return bool(stale)
    except OSError:  # a read-only install: numba then caches elsewhere, per file
        return False
