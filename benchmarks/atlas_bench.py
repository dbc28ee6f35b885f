"""Atlas throughput, measured in one run (called by run.py; `make bench`).

- one core, in this process: the kangaroo on a 200 × 200 (k, β2) grid around the paper's
  design point (k 5–14, β2 62°–82°), every boundary located, written to a Zarr store;
- the same grid's gaits by one seeded gait_batch, one core (the kernels' cost of the grid's
  gaits, and the atlas's time over it);
- the same grid on one LocalCluster worker and on two, in alternating pairs (the overhead of
  Dask and of the worker process against the in-process path, and the scaling on a long
  atlas), beside what the machine itself gives: a 200 × 50 slice's two halves (alternate
  rows) in two plain processes without Dask, at once against one after the other;
- the parts: a seeded gait analysis (Newton from the neighbours' extrapolated gait, to 1e-12,
  plus every piece's eigenvalues), a full gait discovery where there is no gait, and the
  location of one boundary point.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

import hopperlab as hl
import hopperlab.atlases.grid as grid_module
from hopperlab.atlases.grid import NO_GAIT, make_grid, _Row, _predict, Point
from hopperlab.atlases.run import atlas

AXES = {"k": np.linspace(5.0, 14.0, 200), "beta2": np.radians(np.linspace(62.0, 82.0, 200))}
SLICE = {"k": np.linspace(5.0, 14.0, 200), "beta2": np.radians(np.linspace(70.0, 82.0, 50))}


def _run(axes, workers, rows_per_block=None):
    tmp = Path(tempfile.mkdtemp(prefix="atlas-bench-"))
    try:
        t0 = time.perf_counter()
        ds = atlas("kangaroo", axes, out=tmp, workers=workers, rows_per_block=rows_per_block)
        status = ds.status.values
        seconds = time.perf_counter() - t0
        found = (ds.delta1.values, ds.delta2.values)
        return seconds, status, int((ds.boundary_kind.values >= 0).sum()), found
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def seeded_kernel(axes, status, found):
    """Seconds of one compiled gait_batch seeded at the atlas's own gaits (each element at
    its own k and β2): what the atlas's gaits cost the kernels alone. The gaits it lands on
    must be the atlas's."""
    K, B = np.meshgrid(axes["k"], axes["beta2"], indexing="ij")
    ok = status == 0
    ks = np.broadcast_to(K[..., None], status.shape)[ok]
    bs = np.broadcast_to(B[..., None], status.shape)[ok]
    X = np.stack([found[0][ok], found[1][ok]], axis=1)
    model = hl.preset("kangaroo")
    t0 = time.perf_counter()
    r = hl.gait_batch(model, X, params={"k": ks, "beta2": bs})
    seconds = time.perf_counter() - t0
    if not (r.ok.all() and np.max(np.abs(r.x - X)) <= 1e-9):
        raise RuntimeError("the seeded batch did not land on the atlas's gaits")
    return seconds, int(ok.sum())


def parts(say):
    """µs per seeded analysis, ms per discovery and per boundary, on one row."""
    grid = make_grid("kangaroo", {"k": AXES["k"], "beta2": [2 * np.pi / 5]})
    r = _Row(grid, 0)
    start = r.discover([0])[0]["lower"]
    pts = [start]
    times = []
    for j in range(1, len(r.ps)):
        if pts[-1].status != 0:
            break
        pred = _predict(r.ps, pts, j)
        t0 = time.perf_counter()
        p = r.solve(j, pred)
        if p.status == 0:
            np.linalg.eigvals(np.array([J for _, _, J in p.pieces]))
        times.append(time.perf_counter() - t0)
        pts.append(p if p.status == 0 else Point(p.status))
    seeded = np.array(times[3:-3]) * 1e6
    none = [j for j in range(len(r.ps)) if r.ps[j] > 13.6]  # beyond the fold (≈ 13.15)
    grid_module.CERTIFY = False  # full scans: one at a time, then in lockstep
    try:
        t0 = time.perf_counter()
        for j in none:
            assert r.discover([j])[0]["lower"].status == NO_GAIT
        discovery = (time.perf_counter() - t0) / len(none) * 1e3
        t0 = time.perf_counter()  # the same points' scans in lockstep, as a row runs them
        assert all(d["lower"].status == NO_GAIT for d in r.discover(none))
        lockstep = (time.perf_counter() - t0) / len(none) * 1e3
    finally:
        grid_module.CERTIFY = True
    fresh = _Row(grid, 0)  # certificates against the first point's full scan
    assert fresh.discover(none[:1])[0]["lower"].status == NO_GAIT
    t0 = time.perf_counter()
    assert all(d["lower"].status == NO_GAIT for d in fresh.discover(none[1:]))
    certified = (time.perf_counter() - t0) / (len(none) - 1) * 1e3
    row = {"k": AXES["k"]}
    t0 = time.perf_counter()
    ds = atlas("kangaroo", row, boundaries="all")
    with_b = time.perf_counter() - t0
    t0 = time.perf_counter()
    atlas("kangaroo", row, boundaries="none")
    without = time.perf_counter() - t0
    nb = int((ds.boundary_kind.values >= 0).sum())
    return {"seeded_analysis_us_median": float(np.median(seeded)),
            "seeded_analysis_us_p10_p90": [float(np.percentile(seeded, 10)),
                                           float(np.percentile(seeded, 90))],
            "seeded_analyses_per_second": float(1e6 / np.median(seeded)),
            "discovery_ms_per_point_without_gait": discovery,
            "discovery_ms_per_point_without_gait_lockstep": lockstep,
            "certified_ms_per_point_without_gait": certified,
            "points_without_gait_on_row": len(none),
            "boundary_ms_each": (with_b - without) / max(1, nb) * 1e3, "boundaries_on_row": nb}


HALF = """import sys, time, numpy as np
from hopperlab.atlases.run import atlas
half = int(sys.argv[1])
axes = {"k": np.linspace(5.0, 14.0, 200),
        "beta2": np.radians(np.linspace(70.0, 82.0, 50))[half::2]}
atlas("kangaroo", axes)
"""


def plain_pair():
    """The slice's two halves (alternate β2 rows) in two plain processes: seconds one after
    the other, and at once (each process is started, imported and run the same way)."""
    cmd = [[sys.executable, "-c", HALF, str(h)] for h in (0, 1)]
    t0 = time.perf_counter()
    for c in cmd:
        subprocess.run(c, check=True)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen(c) for c in cmd]
    for p in procs:
        if p.wait():
            raise RuntimeError("a half of the slice failed")
    return serial, time.perf_counter() - t0


def main(say, quick=False):
    out = {"grid": "kangaroo, k 5–14 × beta2 62°–82°, 200 × 200, both branches"}
    say("atlas: the parts of a row (seeded analysis, discovery, boundary)")
    out["parts"] = parts(say)
    axes = SLICE if quick else AXES
    say(f"atlas: {len(axes['k'])} × {len(axes['beta2'])} kangaroo, one core, in this process")
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # one core: the batches of the lockstep scans too
    try:
        t_in, status, nb, found = _run(axes, 0)
        say("atlas: the same grid's gaits by one seeded gait_batch, one core")
        t_kernel, n_gaits = seeded_kernel(axes, status, found)
    finally:
        numba.set_num_threads(threads)
    n_points = status.shape[0] * status.shape[1]
    ok = int((status == 0).sum())
    out["in_process"] = {"seconds": t_in, "points": n_points, "gait_analyses": ok,
                         "no_gait_point_branches": int((status == NO_GAIT).sum()),
                         "boundaries": nb, "points_per_second": n_points / t_in,
                         "gait_analyses_per_second": ok / t_in}
    out["seeded_kernel"] = {"seconds": t_kernel, "gaits": n_gaits,
                            "gaits_per_second": n_gaits / t_kernel,
                            "atlas_over_kernel": t_in / t_kernel}
    say("atlas: the same grid on one LocalCluster worker against two, alternating pairs")
    pairs = []
    for _ in range(1 if quick else 2):
        one, status1, _, _ = _run(axes, 1)
        two, status2, _, _ = _run(axes, 2)
        pairs.append({"one_s": one, "two_s": two, "speedup": one / two,
                      "same_result": bool(np.array_equal(status, status1)
                                          and np.array_equal(status, status2))})
    t_one = float(np.median([p["one_s"] for p in pairs]))
    out["one_worker"] = {"seconds": t_one, "overhead": t_one / t_in - 1.0,
                         "same_result": all(p["same_result"] for p in pairs)}
    sp = [p["speedup"] for p in pairs]
    out["two_workers"] = {"pairs": pairs, "speedup_median": float(np.median(sp)),
                          "speedup_min": float(min(sp)), "speedup_max": float(max(sp))}
    say("atlas: the slice's halves in two plain processes, at once against one after the other")
    plain = []
    for _ in range(1 if quick else 3):
        serial, together = plain_pair()
        plain.append({"serial_s": serial, "together_s": together, "speedup": serial / together})
    pp = [p["speedup"] for p in plain]
    out["plain_pair"] = {"pairs": plain, "speedup_median": float(np.median(pp)),
                         "speedup_min": float(min(pp)), "speedup_max": float(max(pp))}
    return out


def report(a):
    p, i, o, t = a["parts"], a["in_process"], a["one_worker"], a["two_workers"]
    print(f"\natlas ({a['grid']}):")
    print(f"  in process, one core: {i['seconds']:.1f} s, {i['points_per_second']:.0f} points/s, "
          f"{i['gait_analyses_per_second']:.0f} gait analyses/s ({i['gait_analyses']} analyses, "
          f"{i['no_gait_point_branches']} point-branches without a gait, {i['boundaries']} "
          "boundary points)")
    k = a["seeded_kernel"]
    print(f"  the same grid's {k['gaits']} gaits by one seeded gait_batch, one core: "
          f"{k['seconds']:.2f} s ({k['gaits_per_second']:.0f}/s); the atlas takes "
          f"{k['atlas_over_kernel']:.1f}× that")
    print(f"  a seeded gait analysis: {p['seeded_analysis_us_median']:.0f} µs median "
          f"({p['seeded_analysis_us_p10_p90'][0]:.0f}–{p['seeded_analysis_us_p10_p90'][1]:.0f} "
          f"µs p10–p90; {p['seeded_analyses_per_second']:.0f}/s); a discovery where there is "
          f"no gait: {p['discovery_ms_per_point_without_gait']:.1f} ms alone, "
          f"{p['discovery_ms_per_point_without_gait_lockstep']:.1f} ms in lockstep with the "
          f"row's {p['points_without_gait_on_row']}, "
          f"{p['certified_ms_per_point_without_gait']:.1f} ms certified against the first's "
          f"scan; a boundary point: "
          f"{p['boundary_ms_each']:.1f} ms")
    print(f"  one-worker LocalCluster: {o['seconds']:.1f} s, overhead {100 * o['overhead']:+.1f} % "
          f"(same result: {o['same_result']})")
    print(f"  two workers against one: {t['speedup_median']:.2f}× (pairs "
          f"{t['speedup_min']:.2f}–{t['speedup_max']:.2f})")
    if "plain_pair" in a:
        q = a["plain_pair"]
        print(f"  the same work in two plain processes, at once against one after the other: "
              f"{q['speedup_median']:.2f}× ({q['speedup_min']:.2f}–{q['speedup_max']:.2f}): "
              f"Dask delivers {t['speedup_median'] / q['speedup_median']:.0%} of what the "
              "machine gives two processes")
