"""hopperlab against the way a researcher computes stride maps today (scipy's solve_ivp with
events, finite-difference Jacobians, scipy.optimize.root), measured in the same process.

Beside each baseline, the compiled limit: the same stride written by hand in C (slip3d.c: the
same DOP853, step control and liftoff location), built with the system C compiler, checked to
agree with hopperlab to 1e-13 rad and step for step, and timed in the same run, interleaved
with hopperlab ("×C" is hopperlab's time over C's).

Prints a table and writes out/bench/results.json and out/bench/work_precision.png (a copy goes
to docs/ with --docs). Times are medians over repeated runs with their min–max; errors are
against the Appendix map P_a of gravity-free 3D-SLIP. Run by `make bench`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
from scipy.integrate import quad
from scipy.optimize import root

import hopperlab as hl
from hopperlab.kernels.appendix import appendix_map, sagittal_fixed_points
from hopperlab.reference import stride_scipy

TARGET_ERROR = 1e-10
K = 10.0


def timeit(fn, *, repeats=7, min_time=0.2):
    """(median, min, max) seconds per call over ``repeats`` runs of as many calls as fill
    ``min_time``."""
    fn()
    n, t = 1, 0.0
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        t = time.perf_counter() - t0
        if t >= min_time / repeats or n >= 1 << 20:
            break
        n *= 2
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - t0) / n)
    return float(np.median(runs)), float(min(runs)), float(max(runs))


def states(n=24, seed=0):
    """Touchdown states near both 3D-SLIP fixed points at k = 10."""
    rng = np.random.default_rng(seed)
    lower, upper = sagittal_fixed_points(K)
    base = np.array([[0.0, lower], [0.0, upper]])[rng.integers(0, 2, n)]
    return base + rng.uniform(-0.05, 0.05, (n, 2))


def max_error(fn, X):
    return max(float(np.max(np.abs(fn(x) - appendix_map(x, K)))) for x in X)


def choose_tolerance(make, X, grid):
    """The loosest tolerance in ``grid`` (loose to tight) whose error is ≤ TARGET_ERROR."""
    for tol in grid:
        err = max_error(make(tol), X)
        if err <= TARGET_ERROR:
            return tol, err
    return grid[-1], max_error(make(grid[-1]), X)


def scipy_map(tol, method="DOP853"):
    model = hl.preset("slip3d", k=K)
    return lambda x: stride_scipy(model, x, method=method, rtol=tol, atol=tol)[0]


def hopper_map(tol):
    return hl.StrideMap(hl.preset("slip3d", k=K), rtol=tol, atol=tol)


def fd_jacobian(f, x, h=1e-6):
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.array(cols).T


def ring(n, radius=0.3, k=K):
    """n legs with feet on a circle around the virtual foot, stiffness k/n each."""
    angles = 2 * np.pi * np.arange(n) / n
    legs = tuple(hl.Leg((radius * math.cos(a), radius * math.sin(a), 0.0), 1.0 / n) for a in angles)
    return hl.Model(legs=legs, k=k, name=f"ring{n}")


def row(name, ours, base=None, note="", c=None):
    r = {"case": name, "hopperlab_s": ours[0], "hopperlab_min_s": ours[1], "hopperlab_max_s": ours[2],
         "note": note}
    if base is not None:
        r.update(baseline_s=base[0], baseline_min_s=base[1], baseline_max_s=base[2],
                 ratio=base[0] / ours[0])
    if c is not None:
        r.update(c_s=c[0], c_min_s=c[1], c_max_s=c[2], c_ratio=ours[0] / c[0],
                 c_ratio_min=ours[1] / c[1])
    return r


def interleaved(fns, *, repeats=7, min_time=0.2):
    """{name: (median, min, max)} seconds per call, the functions timed in turn in every
    repeat so that all of them see the same machine."""
    counts = {}
    for name, fn in fns.items():
        fn()
        n = 1
        while True:
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            if time.perf_counter() - t0 >= min_time / repeats or n >= 1 << 20:
                break
            n *= 2
        counts[name] = n
    runs = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(counts[name]):
                fn()
            runs[name].append((time.perf_counter() - t0) / counts[name])
    return {name: (float(np.median(r)), float(min(r)), float(max(r))) for name, r in runs.items()}


def hopperlab_steps(model, X, tol):
    """Stance steps of hopperlab's integrator per full state (v, δ1, δ2) in X."""
    from hopperlab.kernels.flight import touchdown_state
    from hopperlab.kernels.stance import integrate_stance
    from hopperlab.kernels.stride import compile_model

    c = compile_model(model)
    n = len(model.legs)
    out = []
    for x in X:
        y0, dy0 = np.zeros(6), np.zeros((6, 3))
        touchdown_state(x, model.beta1, model.beta2, model.placement_gain, y0, dy0)
        rest = np.array([np.linalg.norm(y0[:3] - np.array(leg.foot)) for leg in model.legs])
        res = integrate_stance(y0, dy0, np.zeros((n, 3)), False, rest, c.record, c.par, tol, tol,
                               50.0, np.empty(0), np.empty((0, 6)), np.empty(6),
                               np.empty((6, 3)), np.empty(6), np.empty(n),
                               np.empty(n, dtype=np.bool_))
        out.append(res[3])
    return np.array(out)


def against_c(out, say, P, X, tol, reps):
    """Build the C stride, check it against hopperlab, time both interleaved. Returns the
    C section of the results (or why it was skipped) and the C timings for the table."""
    import c_reference

    lib, info = c_reference.build(out / "c")
    if lib is None:
        say(info)
        return {"skipped": info}, None
    m = P.model
    XF = np.column_stack([np.ones(len(X)), X])
    kw = dict(k=m.k, g=m.g, beta2=m.beta2, tol=tol)
    check = {}
    for jac in (False, True):
        xn, J, steps = lib.strides(XF, jacobian=jac, **kw)
        b = hl.stride_batch(m, XF, rtol=tol, atol=tol, jacobian=jac)
        check["max_difference_rad" + ("_with_jacobian" if jac else "")] = float(
            np.max(np.abs(xn - b.x_next)))
        if jac:
            check["max_jacobian_difference"] = float(np.nanmax(np.abs(J - b.jacobians[:, 0])))
    ours_steps = hopperlab_steps(m, XF, tol)
    check.update(steps_equal=bool(np.array_equal(steps, ours_steps)),
                 mean_steps=float(np.mean(steps)))
    if not (check["max_difference_rad"] <= 1e-13 and check["max_difference_rad_with_jacobian"]
            <= 1e-13 and check["steps_equal"]):
        raise SystemExit(f"the C reference disagrees with hopperlab: {check}")
    say(f"C reference ({info}) agrees: {check['max_difference_rad']:.1e} rad, "
        f"{check['mean_steps']:.2f} steps per stride in both")
    XB = np.tile(XF, (100, 1))
    t = interleaved({
        "c": lambda: lib.strides(XB, **kw),
        "hopperlab": lambda: hl.stride_batch(m, XB, rtol=tol, atol=tol),
        "c_jac": lambda: lib.strides(XB, jacobian=True, **kw),
        "hopperlab_jac": lambda: hl.stride_batch(m, XB, rtol=tol, atol=tol, jacobian=True),
        "single": lambda: P(X[3]),
        "single_jac": lambda: P.jacobian(X[3]),
        "batch_fixed": lambda: hl.stride_batch(m, XF[:1], rtol=tol, atol=tol),
    }, repeats=3 * reps)
    per = {k: tuple(v / len(XB) for v in t[k]) for k in ("c", "hopperlab", "c_jac",
                                                          "hopperlab_jac")}
    # the fixed cost of a batch call: a one-state call less one stride
    fixed = tuple(v - per["hopperlab"][0] for v in t["batch_fixed"])
    section = {"compiler": info, "check": check, "states_per_call": len(XB),
               "c_s": per["c"][0], "c_min_s": per["c"][1], "c_jac_s": per["c_jac"][0],
               "c_jac_min_s": per["c_jac"][1], "batch_fixed_s": fixed[0]}
    return section, {"per": per, "single": t["single"], "single_jac": t["single_jac"],
                     "batch_fixed": fixed}


def fmt_time(s):
    return f"{s * 1e6:9.2f} µs" if s < 1e-3 else f"{s * 1e3:9.2f} ms" if s < 1 else f"{s:9.2f} s "


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--docs", action="store_true", help="also copy the figure to docs/")
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    reps = 3 if args.quick else 7
    say = lambda msg: print(f"  ... {msg}", file=sys.stderr, flush=True)  # noqa: E731
    numba.set_num_threads(1)
    X = states()
    rows = []

    say("choosing tolerances that reach ≤ 1e-10 rad against the Appendix map")
    grid = [1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11, 1e-11, 3e-12, 1e-12, 1e-13]
    tol_h, err_h = choose_tolerance(hopper_map, X, grid)
    tol_s, err_s = choose_tolerance(scipy_map, X[:8], grid)
    P = hopper_map(tol_h)
    base = scipy_map(tol_s)
    tolerances = {"hopperlab_rtol_atol": tol_h, "hopperlab_error": err_h,
                  "scipy_DOP853_rtol_atol": tol_s, "scipy_error": err_s}

    say("reduced 3D-SLIP stride map, against scipy and against C")
    baseline = timeit(lambda: base(X[3]), repeats=reps, min_time=1.0)
    c_section, ct = against_c(out, say, P, X, tol_h, reps)
    if ct is None:  # no C compiler: hopperlab alone
        XB = np.tile(X, (100, 1))
        batch = timeit(lambda: hl.stride_batch(P.model, XB, rtol=tol_h, atol=tol_h), repeats=reps)
        ct = {"per": {"hopperlab": tuple(t / len(XB) for t in batch),
                      "hopperlab_jac": tuple(t / len(XB) for t in timeit(
                          lambda: hl.stride_batch(P.model, XB, rtol=tol_h, atol=tol_h,
                                                  jacobian=True), repeats=reps))},
              "single": timeit(lambda: P(X[3]), repeats=reps),
              "single_jac": timeit(lambda: P.jacobian(X[3]), repeats=reps)}
    per = ct["per"]
    c, c_jac = per.get("c"), per.get("c_jac")
    rows.append(row("stride map, batch call, 1 core (per stride)", per["hopperlab"], baseline,
                    "2400 states per call", c=c))
    rows.append(row("stride map, single Python call", ct["single"], baseline, c=c))

    say("stride map with its Jacobian")
    base_jac = timeit(lambda: fd_jacobian(base, X[3]), repeats=reps, min_time=1.0)
    lower = sagittal_fixed_points(K)[0]
    from hopperlab.kernels.appendix import eigenvalues_eq20
    lam = np.array(eigenvalues_eq20(lower, K))
    x_fp = np.array([0.0, lower])
    err_jac = float(np.max(np.abs(np.diag(P.jacobian(x_fp)) - lam)))
    err_fd = float(np.max(np.abs(np.diag(fd_jacobian(base, x_fp)) - lam)))
    rows.append(row("stride map + Jacobian, batch call, 1 core (per stride)",
                    per["hopperlab_jac"], base_jac, c=c_jac))
    rows.append(row("stride map + exact Jacobian, single call (baseline: central differences)",
                    ct["single_jac"], base_jac,
                    f"error vs eq. (20): {err_jac:.1e} (ours), {err_fd:.1e} (finite differences)",
                    c=c_jac))
    if "batch_fixed" in ct:
        rows.append(row("fixed cost of a batch call (a one-state call less one stride)",
                        ct["batch_fixed"]))

    say("roach stride map (prescribed rest lengths)")
    roach = hl.preset("roach", k=K)
    PR = hl.StrideMap(roach, rtol=tol_h, atol=tol_h)
    xr = np.array([1.01, 0.01, roach.design_delta2 + 0.01])
    roach_t = timeit(lambda: PR(xr), repeats=reps)
    roach_base = timeit(lambda: stride_scipy(roach, xr, rtol=tol_s, atol=tol_s), repeats=reps,
                        min_time=1.0)
    rows.append(row("roach stride map, single call", roach_t, roach_base))

    say("find_gait from a guess within 0.05 rad")
    guess = np.array([0.03, lower + 0.04])
    fg = timeit(lambda: hl.find_gait(P.model, guess=guess, stride_map=P), repeats=reps)
    fg_base = timeit(lambda: root(lambda x: base(x) - x, guess, method="hybr",
                                  options={"xtol": 1e-12}), repeats=reps, min_time=1.0)
    sol = root(lambda x: base(x) - x, guess, method="hybr", options={"xtol": 1e-12})
    ours_fp = hl.find_gait(P.model, guess=guess, stride_map=P).x
    rows.append(row("find_gait (baseline: scipy.optimize.root, finite differences)", fg, fg_base,
                    f"fixed point error: {abs(ours_fp[1] - lower):.1e} (ours), "
                    f"{abs(sol.x[1] - lower):.1e} (baseline)"))

    say("the Appendix map")
    xa = np.array([0.02, lower + 0.02])
    pa = timeit(lambda: appendix_map(xa, K), repeats=reps)
    pa_base = timeit(lambda: appendix_by_quad(xa), repeats=reps)
    err_pa = float(np.max(np.abs(appendix_by_quad(xa) - appendix_map(xa, K))))
    rows.append(row("Appendix map P_a (Gauss–Legendre; baseline: adaptive quad)", pa, pa_base,
                    f"difference {err_pa:.1e}"))

    say("a batch over both cores")
    cores = min(2, numba.config.NUMBA_NUM_THREADS)
    XS = np.tile(X, (400, 1))
    times = {1: [], cores: []}
    for _ in range(3 * reps):  # alternate, so that both see the same machine
        for nt in (1, cores):
            numba.set_num_threads(nt)
            t0 = time.perf_counter()
            hl.stride_batch(P.model, XS, rtol=tol_h, atol=tol_h)
            times[nt].append(time.perf_counter() - t0)
    numba.set_num_threads(1)
    ratios = np.array(times[1]) / np.array(times[cores])
    scaling = {"one_core_s": float(np.median(times[1])), "two_cores_s": float(np.median(times[cores])),
               "speedup": float(np.median(times[1]) / np.median(times[cores])),
               "speedup_min": float(ratios.min()), "speedup_max": float(ratios.max()),
               "threads": cores, "states": len(XS)}

    say("hopperlab paper (wall time, kernels cached)")
    walls = []
    for _ in range(1 if args.quick else 3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "hopperlab", "paper", "--out", str(out / "paper")],
                       check=True, capture_output=True)
        walls.append(time.perf_counter() - t0)
    rows.append(row("hopperlab paper, wall", (float(np.median(walls)), min(walls), max(walls))))

    say("start-up: import hopperlab, and a warm hopperlab gait (wall, 5 runs each)")
    startup = {}
    for name, cmd in (("import_s", [sys.executable, "-c", "import hopperlab"]),
                      ("gait_command_s", [sys.executable, "-m", "hopperlab", "gait", "slip3d",
                                          "--k", "10"])):
        walls = []
        for _ in range(5):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
        startup[name] = float(np.median(walls))
        startup[name.replace("_s", "_min_s")] = float(min(walls))
    python = []
    for _ in range(5):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        python.append(time.perf_counter() - t0)
    startup["bare_python_s"] = float(np.median(python))

    say("cost against the number of legs")
    legs = []
    for n in range(1, 13):
        m = ring(n)
        xs = np.array([[0.0, 0.3]] * 400)
        t = timeit(lambda: hl.stride_batch(m, xs, rtol=tol_h, atol=tol_h), repeats=3)
        steps = float(np.mean(hopperlab_steps(m, np.column_stack([np.ones(1), xs[:1]]), tol_h)))
        legs.append({"legs": n, "s_per_stride": t[0] / len(xs), "steps": steps,
                     "s_per_step": t[0] / len(xs) / steps})
    slope = np.polyfit([p["legs"] for p in legs], [p["s_per_step"] for p in legs], 1)[0]

    say("work–precision: error against time per stride")
    wp = {"hopperlab": [], "C": [], "RK45": [], "DOP853": [], "LSODA": []}
    Xw = X[:6]
    XB = np.tile(X, (100, 1))
    XF = np.column_stack([np.ones(len(XB)), XB])
    clib = None
    if "skipped" not in c_section:
        import c_reference

        clib = c_reference.CStride(out / "c" / "libslip3d.so")
    for tol in [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13]:
        Pt = hopper_map(tol)
        fns = {"hopperlab": lambda: hl.stride_batch(Pt.model, XB, rtol=tol, atol=tol)}
        if clib is not None:
            kw = dict(k=K, g=Pt.model.g, beta2=Pt.model.beta2, tol=tol)
            fns["C"] = lambda: clib.strides(XF, **kw)
        t = interleaved(fns, repeats=3)
        wp["hopperlab"].append({"tol": tol, "error": max_error(Pt, X), "s": t["hopperlab"][0] / len(XB)})
        if clib is not None:
            xn = clib.strides(XF[:len(X)], **kw)[0][:, 1:]
            err = float(np.max(np.abs(xn - np.array([appendix_map(x, K) for x in X]))))
            wp["C"].append({"tol": tol, "error": err, "s": t["C"][0] / len(XB)})
    for method, tols in (("RK45", [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]),
                         ("DOP853", [1e-6, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13]),
                         ("LSODA", [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12])):
        for tol in tols:
            f = scipy_map(tol, method)
            t = timeit(lambda: f(Xw[0]), repeats=3, min_time=0.3)
            wp[method].append({"tol": tol, "error": max_error(f, Xw), "s": t[0]})

    import atlas_bench

    atlas_results = atlas_bench.main(say, quick=args.quick)
    import rough_bench

    rough_results = rough_bench.main(say, quick=args.quick)

    results = {"machine": {"python": platform.python_version(), "numba": numba.__version__,
                           "cpu_count": os.cpu_count(), "processor": platform.processor()},
               "target_error": TARGET_ERROR, "tolerances": tolerances, "cases": rows,
               "c_reference": c_section,
               "two_cores": scaling, "legs": legs, "s_per_step_per_leg": float(slope),
               "startup": startup, "work_precision": wp, "atlas": atlas_results,
               "rough": rough_results}
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    figure(wp, legs, out / "work_precision.png")
    if args.docs:
        figure(wp, legs, Path("docs") / "work_precision.png", dpi=70)
    report(results)


def appendix_by_quad(x):
    """P_a with Δψ by scipy's adaptive quad on the singular integrand, as usually written."""
    import hopperlab.kernels.appendix as ap

    beta2 = 2 * np.pi / 5
    d1, d2 = x
    theta = np.arccos(np.cos(d2) * np.cos(beta2) * np.cos(-d1) + np.sin(beta2) * np.sin(d2))
    s = np.sin(theta)
    zb = ap._turning_point(s * s, K)
    dpsi = quad(lambda z: 2 * s / (z * np.sqrt(max((1 - K * (1 - z) ** 2) * z * z - s * s, 1e-300))),
                zb, 1.0, limit=200)[0]
    # the rest of the map as in hopperlab.kernels.appendix, with this Δψ
    return _appendix_with(d1, d2, dpsi, theta)


def _appendix_with(d1, d2, dpsi, theta, g=0.4, beta2=2 * np.pi / 5):
    sb2, cb2 = np.sin(beta2), np.cos(beta2)
    sd2, cd2 = np.sin(d2), np.cos(d2)
    c1 = np.cos(-d1)
    num = sb2 * cb2 * cd2 * c1 - cb2**2 * sd2
    den = np.sqrt(sb2**2 * cd2**2 - 2 * sb2 * cb2 * sd2 * cd2 * c1 + cb2**2 * sd2**2)
    beta = np.arccos(np.clip(num / den, -1, 1))
    nx = sb2 * cd2 * np.cos(d1) - cb2 * sd2
    ny = sb2 * cd2 * np.sin(d1)
    nz = cb2 * cd2 * np.sin(d1)
    phi1, phi2 = np.arctan2(ny, nx), -np.arctan(nz / np.hypot(nx, ny))
    delta_lo = np.pi - theta - beta - dpsi
    z_lo = np.sin(beta + dpsi) * np.cos(phi2)
    d1_lo = np.arctan(np.tan(delta_lo) * np.sin(phi2)) - phi1
    d2_lo = np.arcsin(np.sin(delta_lo) * np.cos(phi2))
    return np.array([-d1_lo, np.arccos(np.cos(d2_lo) / np.sqrt(1 + 2 * g * (z_lo - sb2)))])


def figure(wp, legs, path, dpi=130):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.3))
    style = {"hopperlab": ("k", "o"), "C": ("#7f7f7f", "x"), "DOP853": ("#c0392b", "s"),
             "RK45": ("#1f5fa8", "^"), "LSODA": ("#2e8b57", "D")}
    labels = {"hopperlab": "hopperlab (compiled DOP853)", "C": "the same DOP853 hand-written in C"}
    for name, pts in wp.items():
        if not pts:
            continue
        c, mk = style[name]
        err = np.maximum([p["error"] for p in pts], 1e-16)
        lab = labels.get(name, f"scipy solve_ivp {name}")
        a.loglog([p["s"] * 1e6 for p in pts], err, marker=mk, color=c, label=lab)
    a.axhline(TARGET_ERROR, color="0.5", ls=":", lw=1)
    a.set_xlabel("time per stride (µs)")
    a.set_ylabel("max error against the Appendix map (rad)")
    a.set_title("work–precision, gravity-free 3D-SLIP, k = 10")
    a.legend(fontsize=8)
    b.plot([p["legs"] for p in legs], [p["s_per_step"] * 1e6 for p in legs], "ko-")
    b.set_xlabel("legs (feet on a ring)")
    b.set_ylabel("time per DOP853 step (µs), batch, 1 core")
    b.set_title("cost against the number of legs")
    b.set_ylim(bottom=0)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def report(r):
    t = r["tolerances"]
    print(f"\nTolerances reaching ≤ {r['target_error']:g} rad: hopperlab rtol = atol = "
          f"{t['hopperlab_rtol_atol']:g} (error {t['hopperlab_error']:.1e}); scipy DOP853 "
          f"rtol = atol = {t['scipy_DOP853_rtol_atol']:g} (error {t['scipy_error']:.1e})\n")
    cr = r.get("c_reference", {})
    if "skipped" in cr:
        print(f"C reference: {cr['skipped']}\n")
    elif cr:
        k = cr["check"]
        print(f"C reference ({cr['compiler']}): agrees with hopperlab to "
              f"{k['max_difference_rad']:.1e} rad, {k['mean_steps']:.2f} steps per stride in "
              f"both; C {cr['c_s'] * 1e6:.2f} µs per stride, {cr['c_jac_s'] * 1e6:.2f} µs with "
              "the 6×3 sensitivity\n")
    print(f"{'case':<62} {'hopperlab (median, min–max)':>34} {'baseline':>13} {'ratio':>8} "
          f"{'C':>10} {'×C':>6}")
    for c in r["cases"]:
        ours = f"{fmt_time(c['hopperlab_s'])} ({c['hopperlab_min_s'] * 1e6:.1f}–{c['hopperlab_max_s'] * 1e6:.1f} µs)" \
            if c["hopperlab_s"] < 1e-3 else f"{fmt_time(c['hopperlab_s'])} ({c['hopperlab_min_s']:.2f}–{c['hopperlab_max_s']:.2f} s)"
        base = fmt_time(c["baseline_s"]) if "baseline_s" in c else ""
        ratio = f"{c['ratio']:7.0f}×" if "ratio" in c else ""
        cs = fmt_time(c["c_s"]) if "c_s" in c else ""
        cr_ = f"{c['c_ratio']:5.2f}×" if "c_ratio" in c else ""
        print(f"{c['case']:<62} {ours:>34} {base:>13} {ratio:>8} {cs:>10} {cr_:>6}")
        if c["note"]:
            print(f"{'':<4}{c['note']}")
    s = r["two_cores"]
    print(f"\nbatch over both cores: {s['speedup']:.2f}× one core (per-pair range "
          f"{s['speedup_min']:.2f}–{s['speedup_max']:.2f}, {s['states']} states per call)")
    print("time per stride against legs: " + ", ".join(
        f"{p['legs']}: {p['s_per_stride'] * 1e6:.1f} µs" for p in r["legs"]))
    print("time per step against legs: " + ", ".join(
        f"{p['legs']}: {p['s_per_step'] * 1e6:.3f} µs" for p in r["legs"])
          + f"; fitted {r['s_per_step_per_leg'] * 1e6:.3f} µs per step per extra leg")
    st = r["startup"]
    print(f"start-up (wall, median of 5): python alone {st['bare_python_s']:.2f} s, import "
          f"hopperlab {st['import_s']:.2f} s, warm `hopperlab gait slip3d --k 10` "
          f"{st['gait_command_s']:.2f} s")
    print("work–precision (error @ µs per stride):")
    for name, pts in r["work_precision"].items():
        print(f"  {name:<9} " + "  ".join(f"{p['error']:.0e}@{p['s'] * 1e6:.0f}" for p in pts))
    if "atlas" in r:
        import atlas_bench

        atlas_bench.report(r["atlas"])
    if "rough" in r:
        import rough_bench

        rough_bench.report(r["rough"])


if __name__ == "__main__":
    main()
