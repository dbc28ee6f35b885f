"""Rough ground's throughput, in strides per second per core (called by run.py; `make bench`).

- Monte Carlo of one gait (the kangaroo's lower gait at k = 10, σ = 0.01 L0, 2000 runs to
  their falls), batched stride by stride: on one numba thread, and on every thread;
- a robust atlas (the kangaroo, k 8–12 × β2 1.15–1.35, 8 × 16, σ = 0.015 L0, 100 runs per
  cell): in this process on one core, and on a LocalCluster of one worker against two, in
  alternating pairs. Its strides are counted from the store: each run completes its mean's
  strides and fails at one more (or is censored).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import hopperlab as hl
from hopperlab.analysis.rough import rough_ground_runs
from hopperlab.atlases.robust import Robustness
from hopperlab.atlases.run import atlas

AXES = {"k": np.linspace(8.0, 12.0, 8), "beta2": np.linspace(1.15, 1.35, 16)}
ROBUST = Robustness(sigmas=(0.015,), runs=100)


def _mc(threads: int) -> dict:
    gait = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        rough_ground_runs(gait, 0.01, runs=20)  # compiled and warm
        t0 = time.perf_counter()
        r = rough_ground_runs(gait, 0.01, runs=2000)
        seconds = time.perf_counter() - t0
    finally:
        numba.set_num_threads(before)
    strides = int(r.strides.sum()) + int(r.strides.size - r.censored)
    return {"threads": threads, "seconds": seconds, "strides": strides,
            "strides_per_second": strides / seconds,
            "strides_per_second_per_core": strides / seconds / threads}


def _atlas(workers: int) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="rough-bench-"))
    try:
        t0 = time.perf_counter()
        ds = atlas("kangaroo", AXES, out=tmp, workers=workers, robust=ROBUST)
        m = ds.strides_to_fall.values
        cens = ds.strides_censored.values
        seconds = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    done = np.isfinite(m)
    strides = float(np.sum(m[done]) * ROBUST.runs + np.sum(ROBUST.runs - cens[done]))
    cores = max(1, workers)
    return {"workers": workers, "seconds": seconds, "cells": int(done.sum()),
            "strides": strides, "strides_per_second": strides / seconds,
            "strides_per_second_per_core": strides / seconds / cores, "values": m}


def main(say, quick=False) -> dict:
    out: dict = {"grid": "kangaroo, k 8–12 × beta2 1.15–1.35, 8 × 16, sigma 0.015, 100 runs"}
    say("rough ground: Monte Carlo of one gait, one thread and every thread")
    out["mc_one_thread"] = _mc(1)
    out["mc_threads"] = _mc(numba.config.NUMBA_NUM_THREADS)  # every thread numba may use
    say("rough ground: a robust atlas in this process, one core")
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        out["atlas_in_process"] = _atlas(0)
    finally:
        numba.set_num_threads(before)
    ref = out["atlas_in_process"].pop("values")
    if (os.cpu_count() or 1) >= 2:
        say("rough ground: the robust atlas on one LocalCluster worker against two, pairs")
        pairs = []
        for _ in range(1 if quick else 2):
            one, two = _atlas(1), _atlas(2)
            same = all(np.array_equal(r.pop("values"), ref, equal_nan=True) for r in (one, two))
            pairs.append({"one": one, "two": two, "same_values": same,
                          "speedup": one["seconds"] / two["seconds"]})
        out["pairs"] = pairs
    return out


def report(a) -> None:
    print(f"\nrough ground ({a['grid']}):")
    for key in ("mc_one_thread", "mc_threads"):
        r = a[key]
        print(f"  Monte Carlo, {r['threads']} thread(s): {r['strides']} strides in "
              f"{r['seconds']:.2f} s, {r['strides_per_second']:.0f}/s, "
              f"{r['strides_per_second_per_core']:.0f}/s per core")
    i = a["atlas_in_process"]
    print(f"  robust atlas in process, one core: {i['cells']} cells, {i['strides']:.0f} strides "
          f"in {i['seconds']:.1f} s, {i['strides_per_second_per_core']:.0f} strides/s per core")
    for p in a.get("pairs", []):
        print(f"  one worker {p['one']['seconds']:.1f} s "
              f"({p['one']['strides_per_second_per_core']:.0f}/s per core), two "
              f"{p['two']['seconds']:.1f} s ({p['two']['strides_per_second_per_core']:.0f}/s "
              f"per core): {p['speedup']:.2f}×, same values: {p['same_values']}")
