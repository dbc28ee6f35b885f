"""Compiled kernels are cached on disk by numba; the first run compiles them. This says so,
and how long it took, instead of leaving a first run silent for half a minute."""

from __future__ import annotations

import os
import time

import numpy as np


def _kernels(atlas: bool):
    from ._batch import _strides, newton
    from ._stride import stride_kernel

    return (stride_kernel, _strides, newton) if atlas else (stride_kernel, _strides)


def cached(atlas: bool = False) -> bool:
    """True when every kernel the command line uses (with ``atlas``: the atlas's compiled
    Newton too) has a compiled copy on disk."""
    try:
        return all(os.path.exists(k._cache._cache_file._index_path) for k in _kernels(atlas))
    except AttributeError:  # a numba without this cache layout: assume nothing is cached
        return False


def warm_up(say=None, *, atlas: bool = False) -> float | None:
    """If the kernels are not cached, compile them, telling ``say`` before and after.
    Returns the compile time in seconds, or None when they were cached (nothing is run).
    An atlas compiles before it hands work to other processes, which then load the cache."""
    if cached(atlas):
        return None
    if say:
        say("compiling the stride kernels (first run only; cached afterwards) ...")
    t0 = time.perf_counter()
    from ._gait import find_gait
    from ._presets import slip3d

    find_gait(slip3d(), guess=np.array([0.0, 0.17]))
    from ._batch import strides

    strides(slip3d(), np.array([[0.0, 0.17]]))  # the gait discovery's scan
    if atlas:
        from ._batch import Solver

        Solver(slip3d()).solve(np.array([1.0, 0.0, 0.17]))
    seconds = time.perf_counter() - t0
    if say:
        say(f"compiled in {seconds:.1f} s")
    return seconds
