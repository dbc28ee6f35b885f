"""Compiled kernels are cached on disk by numba; the first run compiles them. This says so,
and how long it took, instead of leaving a first run silent for a minute."""

from __future__ import annotations

import logging
import os
import threading
import time

HEARTBEAT = 10.0  # seconds between the compile's lines of progress
log = logging.getLogger(__name__)
_warm = False  # the kernels are known to be compiled and cached, in this process

import numpy as np


def _kernels():
    """Every kernel a command can reach: the model's record, the stride, the batches of
    strides (the gait discovery's scan) and of gait solves, and the compiled Newton
    (find_gait, atlases)."""
    from ..kernels.batch import gaits_kernel, newton_kernel, strides_kernel
    from ..kernels.record import new_record
    from ..kernels.stride import stride_kernel

    return new_record, stride_kernel, strides_kernel, gaits_kernel, newton_kernel


def cached() -> bool:
    """True when every kernel has a compiled copy on disk that matches its checksum (a
    damaged entry is recompiled here, before an atlas hands work to other processes, which
    must only load: a worker that compiles a parallel kernel can fail)."""
    return cached_part(_kernels())


def warm_up() -> float | None:
    """If the kernels are not cached, compile them, logging (INFO, the ``hopperlab`` logger)
    before, every HEARTBEAT seconds while it runs and after: the CLI shows these lines.
    Returns the compile time in seconds, or None when they were cached (nothing is run).
    An atlas compiles before it hands work to other processes, which then load the cache."""
    global _warm
    if _warm:  # this process has checked or compiled them already
        return None
    from ..kernels.cache import cache_dir

    log.debug(f"compiled kernels cached in {cache_dir()}")
    if cached():
        _warm = True
        return None
    log.info("compiling the stride kernels (first run only; cached afterwards; about a minute "
             "on 2 cores) ...")
    t0 = time.perf_counter()
    done = threading.Event()

    def heartbeat():  # a line every HEARTBEAT seconds: a sign of life where no bar is drawn
        while not done.wait(HEARTBEAT):
            log.info(f"still compiling: {time.perf_counter() - t0:.0f} s so far")

    beat = threading.Thread(target=heartbeat, daemon=True)
    beat.start()
    try:
        _compile(PARTS)
    finally:
        done.set()
        beat.join()
    seconds = time.perf_counter() - t0
    log.info(f"compiled in {seconds:.1f} s")
    _warm = True
    return seconds


def load() -> None:
    """The kernels from the cache into this process (a worker's, before its first task):
    they are loaded, not compiled, once ``warm_up`` has run on this machine."""
    if cached():
        for part in PARTS.values():
            part()


def _solve() -> None:
    """The stride, its record and the compiled Newton (find_gait)."""
    from .gait import find_gait

    find_gait(_slip(), guess=np.array([0.0, 0.17]))


def _batches() -> None:
    """The parallel batches: of strides (the gait discovery's scan) and of gait solves
    (atlases)."""
    from .batch import gaits, strides

    strides(_slip(), np.array([[0.0, 0.17]]))
    gaits(_slip(), np.array([[0.0, 0.17]]))


def _appendix() -> None:
    """The Appendix's analytic map (the tests' reference route)."""
    from ..kernels.appendix import appendix_map, sagittal_fixed_points

    sagittal_fixed_points(10.0)
    appendix_map(np.array([0.0, 0.17]), 10.0)


def _slip():
    from ..model.model import Leg, Model

    return Model(legs=(Leg(),), k=10.0, g=0.4, beta2=1.2566370614359172)  # the paper's 3D-SLIP


# compiled in two processes where there are two cores: numba compiles on one thread, and the
# batches (about half the compile time) share no top-level kernel with the solve
PARTS = {"solve": _solve, "batches": _batches}


def _compile(parts: dict) -> None:
    """Call every kernel of ``parts`` once (numba compiles it, or loads its cache): the
    ``batches`` part in a second process when the machine has a second core, then here again
    (a load from the cache it wrote; a compile if that process failed)."""
    import subprocess
    import sys

    helper = None
    if "batches" in parts and (os.cpu_count() or 1) > 1 and not cached_part(_batch_kernels()):
        # Ctrl-C reaches this process too: it ends quietly, and the parent says so
        helper = subprocess.Popen([sys.executable, "-c", "import sys\ntry:\n"
                                   " from hopperlab.maps.warmup import _batches; _batches()\n"
                                   "except KeyboardInterrupt:\n sys.exit(130)"],
                                  stdout=subprocess.DEVNULL)
    try:
        for name, run in parts.items():
            if name != "batches":
                run()
    finally:
        if helper is not None:
            helper.wait()
    if "batches" in parts:
        parts["batches"]()


def cached_part(kernels) -> bool:
    """True when each of ``kernels`` has an intact compiled copy on disk."""
    from ..kernels.cache import intact

    try:
        return all(os.path.exists(k._cache._cache_file._index_path) and intact(k._cache)
                   for k in kernels)
    except AttributeError:
        return False


def _batch_kernels():
    from ..kernels.batch import gaits_kernel, strides_kernel

    return strides_kernel, gaits_kernel


def compile_all() -> None:
    """Compile (or load) every kernel, the Appendix's analytic map's included: what a test
    run does once before it starts processes that must only load the cache."""
    _compile({**PARTS, "appendix": _appendix})
