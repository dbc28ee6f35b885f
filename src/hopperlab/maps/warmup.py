"""Compiled kernels are cached on disk by numba; the first run compiles them. This says so,
and how long it took, instead of leaving a first run silent for a minute."""

from __future__ import annotations

import os
import time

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
    from ..kernels.cache import intact

    try:
        return all(os.path.exists(k._cache._cache_file._index_path) and intact(k._cache)
                   for k in _kernels())
    except AttributeError:  # a numba without this cache layout: assume nothing is cached
        return False


def warm_up(say=None) -> float | None:
    """If the kernels are not cached, compile them, telling ``say`` before and after.
    Returns the compile time in seconds, or None when they were cached (nothing is run).
    An atlas compiles before it hands work to other processes, which then load the cache."""
    if cached():
        return None
    if say:
        say("compiling the stride kernels (first run only; cached afterwards) ...")
    t0 = time.perf_counter()
    _run_kernels()
    seconds = time.perf_counter() - t0
    if say:
        say(f"compiled in {seconds:.1f} s")
    return seconds


def _run_kernels() -> None:
    """Call every kernel a command reaches once (numba compiles it, or loads its cache)."""
    from ..model.model import Leg, Model
    from .batch import gaits, strides
    from .gait import find_gait

    slip = Model(legs=(Leg(),), k=10.0, g=0.4, beta2=1.2566370614359172)  # the paper's 3D-SLIP
    find_gait(slip, guess=np.array([0.0, 0.17]))  # the stride and the compiled Newton
    strides(slip, np.array([[0.0, 0.17]]))  # the gait discovery's scan
    gaits(slip, np.array([[0.0, 0.17]]))  # batches of gait solves (atlases)


def compile_all() -> None:
    """Compile (or load) every kernel, the Appendix's analytic map's included: what a test
    run does once before it starts processes that must only load the cache."""
    from ..kernels.appendix import appendix_map, sagittal_fixed_points

    _run_kernels()
    sagittal_fixed_points(10.0)
    appendix_map(np.array([0.0, 0.17]), 10.0)
