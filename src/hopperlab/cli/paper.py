"""The paper's results from branch data: stable intervals, special points and verdicts on each
conclusion of docs/index.md. Everything here is computed from :class:`Branch` objects; nothing is
written by hand."""

from __future__ import annotations

import logging
import math

import numpy as np

from ..analysis.branch import Branch
from ..analysis.summary import (
    eig,
    halves,
    hopper_summary,
    interp,
    stable_intervals,
    stable_intervals_of_values,
)
from ..util.results import to_json

log = logging.getLogger(__name__)

HOPPERS = ("slip3d", "kangaroo", "rhex", "roach")
K_RANGE = (5.0, 14.0)
FIG5_BETA2_DEG = (62.0, 82.0)  # around the paper's 72°
FIG5_POINTS = 60  # per axis
FIG6_K_WITHIN = (3.0, 16.0)  # a fig6 curve is followed until it leaves the picture's k by 2


def paper_atlas(name: str, points: int = FIG5_POINTS):
    """Figure 5's atlas of one hopper over (k, β2), k in the paper's range, β2 within 10° of
    72°, both branches, the boundaries where stability or existence changes located exactly."""
    from ..atlases.run import atlas

    axes = {"k": np.linspace(*K_RANGE, points),
            "beta2": np.radians(np.linspace(*FIG5_BETA2_DEG, points))}
    return atlas(name, axes, boundaries="stability")


def fig6_specials(name: str, br: Branch) -> list:
    """The special points of a hopper's branch in k that fig6 follows in β2: every fold,
    flip and out-of-plane +1 (the roach, whose six pieces cross the unit circle eighteen
    times: those that bound its stable intervals)."""
    from ..hoppers.family import family

    fam = family(name)
    ends = {round(v, 9) for h in ("lower", "upper") for iv in stable_intervals(br, h)
            for v in iv}
    return [sp for sp in br.special if sp.kind in ("fold", "flip", "+1")
            and (sp.kind != "+1" or sp.block != "in-plane")
            and (not fam.retraces or round(sp.p, 9) in ends)]


def paper_boundary(name: str, br: Branch, sp):
    """One fig6 curve: the special point ``sp`` of the branch ``br`` followed across fig5's
    β2 range."""
    from ..analysis.boundary import boundary_through
    from ..hoppers.family import family

    return boundary_through(family(name), br, sp, "beta2", tuple(np.radians(FIG5_BETA2_DEG)),
                            span=K_RANGE, within=FIG6_K_WITHIN, max_points=240)


def boundary_findings(curves: dict) -> dict:
    """Per curve: its kind, piece, where it crosses fig5's β2 bounds (or why it stops), and
    its codimension-two points."""
    out = {}
    for name, bds in curves.items():
        out[name] = [{"kind": bd.kind, "block": bd.block, "piece": list(bd.piece),
                      "points": len(bd), "stops": list(bd.stops),
                      "ends": [[float(bd.p[i, 0]), float(np.degrees(bd.p[i, 1]))] for i in (0, -1)],
                      "max_residual": float(np.max(bd.residual)),
                      "max_test": float(np.max(np.abs(bd.test))),
                      "codim2": [{"kind": c.kind, "k": c.p[0], "beta2_deg": math.degrees(c.p[1])}
                                 for c in bd.special if c.kind not in ("edge", "stop")]}
                     for bd in bds]
    return out


def alternating_roach(plain: Branch, progress=None) -> dict:
    """The roach with alternating tripods (half-stride M ∘ P) along the paper's branch, against
    the paper's roach verdict (stable along the upper half)."""
    from ..analysis.follow import follow

    if progress:
        progress("the roach with alternating tripods")
    alt = follow("roach", "k", *K_RANGE, branch="lower", fixed={"alternate": True})
    res: dict = {}
    for label, br in (("same_tripod", plain), ("alternating", alt)):
        up = halves(br) == "upper"
        res[label] = {"stable_intervals_upper": stable_intervals(br, "upper"),
                      "stable_intervals_lower": stable_intervals(br, "lower"),
                      "stable_share_of_upper_rows": float(np.mean(br.stable[up])),
                      "min_spectral_radius_upper": float(np.min(br.spectral_radius[up]))}
    a, b = res["same_tripod"], res["alternating"]
    res["verdict_changes"] = bool(a["stable_intervals_upper"]) != bool(b["stable_intervals_upper"])
    return res


def period2_findings(br: Branch, parent: Branch) -> dict:
    """Where 3D-SLIP's period-2 branch runs and whether it is stable in the sagittal plane."""
    inp = np.real(br.in_plane[:, 0, 0])
    flip = next(sp.p for sp in parent.special if sp.kind == "flip")
    return {"flip_k": float(flip),
            "k_range": [float(np.min(br.p)), float(np.max(br.p))], "stop": br.stops[-1],
            "in_plane": [float(inp[0]), float(inp[-1])],
            "in_plane_stable": bool(np.all(np.abs(inp) < 1.0))}


def atlas_findings(atlases: dict) -> dict:
    """From each atlas: the stable fraction per branch, and along k = 10 (the grid's nearest
    row) the β2 interval of stable gaits containing 72° (or the nearest stable β2)."""
    out = {}
    for name, ds in atlases.items():
        k = float(ds.k.values[np.argmin(np.abs(ds.k.values - 10.0))])
        b2 = np.degrees(ds.beta2.values)
        rec: dict = {"k_row": k, "beta2_step_deg": float(abs(b2[1] - b2[0])) if b2.size > 1 else 0.0}
        for b in ("lower", "upper"):
            st = ds.stable.sel(branch=b)
            rec[f"stable_fraction_{b}"] = float(st.values.mean())
            row = st.sel(k=k).values
            i72 = int(np.argmin(np.abs(b2 - 72.0)))
            if row[i72]:
                lo = hi = i72
                while lo > 0 and row[lo - 1]:
                    lo -= 1
                while hi < row.size - 1 and row[hi + 1]:
                    hi += 1
                rec[f"stable_beta2_deg_at_k_row_{b}"] = [float(b2[lo]), float(b2[hi])]
            else:
                rec[f"stable_beta2_deg_at_k_row_{b}"] = None
        out[name] = rec
    return out


def _atlas_sentences(f: dict) -> list[str]:
    lines = []
    for name, rec in f.items():
        parts = []
        for b in ("lower", "upper"):
            iv = rec[f"stable_beta2_deg_at_k_row_{b}"]
            where = (f"stable at k = {rec['k_row']:.4g} for β2 from {iv[0]:.1f}° to {iv[1]:.1f}°"
                     f" (to the grid's {rec['beta2_step_deg']:.2f}°)"
                     if iv else f"not stable at k = {rec['k_row']:.3g}, β2 = 72°")
            parts.append(f"{b} branch {where} ({100 * rec[f'stable_fraction_{b}']:.0f} % of "
                         "the grid stable)")
        lines.append(f"- {name}: " + "; ".join(parts) + ".")
    return lines


def summarise(branches: dict[str, Branch]) -> dict:
    """Each hopper's summary and the verdicts on the paper's conclusions, from the branches."""
    return {"hoppers": {name: hopper_summary(B) for name, B in branches.items()},
            "conclusions": conclusions(branches)}


def conclusions(br: dict[str, Branch]) -> list[dict]:
    slip, kang, rhex, roach = (br[n] for n in HOPPERS)
    out = []

    # 1. 3D-SLIP unstable everywhere through the out-of-plane eigenvalue; in-plane SLIP-like,
    #    stable on part of the lower branch
    min_out = float(np.min(np.abs(slip.out_of_plane[:, 0])))
    in_lower = stable_intervals_of_values(slip, "in", "lower")
    out.append(_verdict(
        "3D-SLIP is unstable at every k: its out-of-plane eigenvalue has modulus above one on "
        "both branches; its in-plane eigenvalue (SLIP's) is stable on part of the lower branch",
        min_out > 1.0 and not np.any(slip.stable) and bool(in_lower),
        {"min_abs_out_of_plane": min_out, "stable_rows": int(np.sum(slip.stable)),
         "in_plane_stable_on_lower": in_lower}))

    # 2. kangaroo stable on one half; out-of-plane correction slower than RHex's
    kl, ku = stable_intervals(kang, "lower"), stable_intervals(kang, "upper")
    p_k, out_k = eig(kang, "out", "lower")
    p_r, out_r = eig(rhex, "out", "lower")
    stable_k = np.array([any(lo <= p <= hi for lo, hi in kl) for p in p_k])
    ratio = np.abs(out_k) / np.abs(interp(p_r, out_r, p_k))
    ok = np.isfinite(ratio) & stable_k
    out.append(_verdict(
        "Kangaroo: stable on one half of its branch, and slower than RHex to correct "
        "out-of-plane perturbations (|λ_out| larger)",
        bool(kl) and not ku and bool(np.all(ratio[ok] > 1.0)),
        {"stable_intervals_lower": kl,
         "stable_intervals_upper": ku,
         "min_ratio_abs_out_kangaroo_to_rhex": float(np.min(ratio[ok])) if ok.any() else None,
         "compared_at": int(ok.sum())}))

    # 3. RHex stable on one half; in-plane eigenvalue equals 3D-SLIP's
    rl, ru = stable_intervals(rhex, "lower"), stable_intervals(rhex, "upper")
    diffs = []
    for h in ("lower", "upper"):
        p_s, in_s = eig(slip, "in", h)
        p_x, in_x = eig(rhex, "in", h)
        if p_x.size == 0 or p_s.size == 0:
            continue
        # compare where the rows coincide in k (the sagittal dynamics are identical)
        same = np.isin(np.round(p_x, 12), np.round(p_s, 12))
        d = np.abs(in_x - interp(p_s, in_s, p_x))[same if same.any() else slice(None)]
        if np.isfinite(d).any():
            diffs.append(float(np.nanmax(d)))
    diffs = diffs or [float("nan")]
    out.append(_verdict(
        "RHex: stable on one half of its branch; its in-plane eigenvalue matches 3D-SLIP's",
        bool(rl) and not ru and max(diffs) < 1e-8,
        {"stable_intervals_lower": rl,
         "stable_intervals_upper": ru,
         "max_abs_in_plane_difference_to_slip3d": max(diffs)}))

    # 4. roach: all three eigenvalues inside the unit circle along the upper half
    up = halves(roach) == "upper"
    rho_up = roach.spectral_radius[up]
    ru_iv = stable_intervals(roach, "upper")
    out.append(_verdict(
        "Roach: all three eigenvalues inside the unit circle along the upper half of the branch",
        bool(up.any() and np.all(rho_up < 1.0)),
        {"max_spectral_radius_upper": float(np.max(rho_up)) if up.any() else None,
         "stable_share_of_upper_rows": float(np.mean(roach.stable[up])) if up.any() else None,
         "stable_intervals_upper": ru_iv,
         "stable_intervals_lower": stable_intervals(roach, "lower"),
         "pieces": len(roach.keys)},
        partial=bool(ru_iv)))

    # 5. decoupling of kangaroo and RHex
    dec = {n: bool(np.all(np.isfinite(br[n].out_of_plane))) for n in ("kangaroo", "rhex")}
    out.append(_verdict(
        "Kangaroo and RHex eigenvalues decouple into an in-plane (δ2) and an out-of-plane (δ1) one",
        all(dec.values()), {"decoupled_at_every_point": dec,
                            "roach_mixed": bool(np.all(~np.isfinite(roach.out_of_plane)))}))
    return out


def _verdict(claim, holds, numbers, partial=False):
    status = "reproduced" if holds else ("partly reproduced" if partial else "not reproduced")
    return {"claim": claim, "status": status, "numbers": numbers}


def summary_markdown(summary: dict, seconds: float | None = None) -> str:
    lines = ["# hopperlab: the paper's results, reproduced", "",
             "Seipel, *The Stability of Point-mass Hoppers with Varying Morphology and Minimal "
             "Feedback*: gravity-free stance, β1 = 0, β2 = 2π/5, g = 0.4, k from "
             f"{K_RANGE[0]:g} to {K_RANGE[1]:g}. Every number below is computed from the branch "
             "data written beside this file.", ""]
    lines += ["## Conclusions", ""]
    for c in summary["conclusions"]:
        lines.append(f"- **{c['status']}**: {c['claim']}.")
        for key, val in c["numbers"].items():
            lines.append(f"  - {key.replace('_', ' ')}: {_fmt(val)}")
    lines += ["", "## Each hopper", ""]
    for name, h in summary["hoppers"].items():
        lines.append(f"### {name}")
        lines.append("")
        for half in ("lower", "upper"):
            iv = h["stable_intervals"][half]
            txt = ", ".join(f"[{a:.6f}, {b:.6f}]" for a, b in iv) if iv else "none"
            lines.append(f"- stable for k in {txt} on the {half} half "
                         f"(spectral radius from {_fmt(h['min_spectral_radius'].get(half))} to "
                         f"{_fmt(h['max_spectral_radius'].get(half))})")
        for sp in h["special_points"]:
            if sp["eigenvalue"] is None:  # where a piece ends, its eigenvalue diverges
                lam = "unbounded (the piece ends here)"
            else:
                lam = _fmt(complex(*sp["eigenvalue"]))
            lines.append(f"- {sp['kind']} ({sp['block']}, {sp['half']}) at k = {sp[h['param']]:.10f}, "
                         f"δ2 = {sp['delta2']:.6f}, λ = {lam}, pieces {sp['pieces']}")
        lines.append("")
    lines += ["## Where this differs from the paper's text", "",
              "- δ1 is measured by eq. (7) at both touchdowns; the Appendix's R returns it with "
              "the opposite sign, so eq. (20)'s λ1 = −sin(β+δ)/sin(β−δ) < −1 appears here as "
              "+sin(β+δ)/sin(β−δ) > 1 (same modulus, same verdict).",
              "- 'Lower' and 'upper' are the halves of the branch below and above the fold in δ2; "
              "the paper's 'upper curve' of eigenvalues in Fig. 3 is the in-plane one.",
              "- At the kangaroo's and roach's fixed points several legs reach rest length at once, "
              "so the stride map is only piecewise smooth; a gait is called stable only if every "
              "piece is. The roach has 6 pieces (each leg first, before or after its rest-length "
              "law ends).", ""]
    if "atlas" in summary:
        lines += ["## Beyond the paper: stability in (k, β2) (fig5)", "",
                  f"Figure 5 maps the spectral radius of both branches of each hopper over k from "
                  f"{K_RANGE[0]:g} to {K_RANGE[1]:g} and β2 from {FIG5_BETA2_DEG[0]:g}° to "
                  f"{FIG5_BETA2_DEG[1]:g}° ({summary['atlas_points']} × "
                  f"{summary['atlas_points']} points), the stable regions outlined and the exact "
                  "folds and stability edges of every row marked. How far the stable bands "
                  "reach from the paper's β2 = 72°:", ""]
        lines += _atlas_sentences(summary["atlas"]) + [""]
    if "boundaries" in summary:
        lines += _boundary_sentences(summary["boundaries"], summary.get("period2"))
    if "alternating_roach" in summary:
        lines += _alternating_sentences(summary["alternating_roach"])
    if seconds is not None:
        lines.append(f"Run time of `hopperlab paper`: {seconds:.1f} s.")
    return "\n".join(lines) + "\n"


def _boundary_sentences(found: dict, period2: dict | None) -> list[str]:
    lines = ["## Beyond the paper: the boundaries in two parameters (fig6)", "",
             "Each fold, flip and out-of-plane +1 of the branches above, followed in (k, β2) "
             f"from {FIG5_BETA2_DEG[0]:g}° to {FIG5_BETA2_DEG[1]:g}° (k at the ends, or why "
             "the curve stops first), and the codimension-two points on it:", ""]
    for name, curves in found.items():
        for c in curves:
            ends = "; ".join(f"k = {k:.6f} at β2 = {b:.4f}°" for k, b in c["ends"])
            stop = [s for s in c["stops"] if s != "range"]
            extra = f" (stops: {'; '.join(stop)})" if stop else ""
            cod = ", ".join(f"{d['kind']} at k = {d['k']:.6f}, β2 = {d['beta2_deg']:.4f}°"
                            for d in c["codim2"]) or "none"
            lines.append(f"- {name}, {c['kind']} ({c['block']}, piece {c['piece'][0]}:"
                         f"{c['piece'][1]}): {ends}{extra}; codimension two: {cod}")
    if period2:
        lines += ["", f"3D-SLIP's period-2 gaits from its flip at k = {period2['flip_k']:.10f} "
                  f"exist for k from {period2['k_range'][0]:.6f} to {period2['k_range'][1]:.6f} "
                  f"({period2['stop']}); in the sagittal plane they are "
                  f"{'stable' if period2['in_plane_stable'] else 'unstable'} "
                  f"(in-plane eigenvalue of P∘P from {period2['in_plane'][0]:.6f} to "
                  f"{period2['in_plane'][1]:.6f}): the flip is "
                  f"{'supercritical' if period2['in_plane_stable'] else 'subcritical'}."]
    return lines + [""]


def _alternating_sentences(r: dict) -> list[str]:
    a, b = r["same_tripod"], r["alternating"]

    def iv(x):
        return ", ".join(f"[{lo:.6f}, {hi:.6f}]" for lo, hi in x) or "none"

    return ["## Beyond the paper: the roach with alternating tripods", "",
            "The paper's stride map lands on the same tripod every step. A running roach "
            "alternates tripods, each the mirror image of the other; the stride is then the "
            "half-stride M ∘ P (M: δ1 → −δ1), whose eigenvalues are those of M J.", "",
            f"- same tripod: stable for k in {iv(a['stable_intervals_upper'])} on the upper half "
            f"({a['stable_share_of_upper_rows']:.0%} of its rows), {iv(a['stable_intervals_lower'])} "
            "on the lower",
            f"- alternating tripods: stable for k in {iv(b['stable_intervals_upper'])} on the "
            f"upper half ({b['stable_share_of_upper_rows']:.0%} of its rows), "
            f"{iv(b['stable_intervals_lower'])} on the lower",
            "- the paper's roach verdict (stable along the upper half) "
            + ("**changes** with alternating tripods." if r["verdict_changes"] else
               "**holds** with alternating tripods: the eigenvalues change, the stable band "
               "moves a little."), ""]


def _fmt(v):
    if isinstance(v, complex):
        return f"{v.real:+.6f}" if abs(v.imag) < 1e-12 else f"{v.real:+.6f}{v.imag:+.6f}i"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    return str(v)


def paper_gaits(k: float = 10.0, progress=None) -> list:
    """The sagittal gaits of the four presets on both branches at ``k``."""
    from ..hoppers.accept import preset_gait
    from ..hoppers.presets import PRESETS
    from ..maps.gait import BRANCHES

    gaits = []
    for name in PRESETS:
        for branch in BRANCHES:
            if progress:
                progress(f"{name} {branch}")
            gaits.append(preset_gait(name, branch, k=k))
    return gaits


# Each part's cost, in seconds on one core of the development machine: with workers, the
# ready parts start longest first (the order alone; every part's result is the same wherever
# it runs)
COSTS = {("branch", "slip3d"): 2.5, ("branch", "kangaroo"): 1.0, ("branch", "rhex"): 1.0,
         ("branch", "roach"): 4.5, ("atlas", "slip3d"): 6.5, ("atlas", "kangaroo"): 7.0,
         ("atlas", "rhex"): 8.0, ("atlas", "roach"): 22.0, ("period2",): 2.0,
         ("alternating",): 3.0, ("curve", "slip3d"): 1.5, ("curve", "kangaroo"): 1.5,
         ("curve", "rhex"): 1.5, ("curve", "roach"): 5.0, ("figure", "fig3"): 3.0,
         ("figure", "fig4"): 2.0, ("figure", "fig5"): 4.0, ("figure", "fig6"): 3.0}
FIRST = 100.0  # branches first: each unlocks its fig6 curves


class _Here:
    """The paper's parts run in this process, one after another, in the order given."""

    def __init__(self) -> None:
        from collections import deque

        self.queue: deque = deque()
        self.keys: set = set()

    def submit(self, key, fn, *args):
        self.queue.append((key, fn, args))
        self.keys.add(key)

    def submitted(self, kind: str) -> set:
        """The keys of the parts of ``kind`` submitted so far."""
        return {key for key in self.keys if key[0] == kind}

    def finished(self):
        while self.queue:
            key, fn, args = self.queue.popleft()
            yield key, fn(*args)

    def ref(self, key, results):
        """What a later part is given for the result of part ``key``: the result itself."""
        return results[key]

    def close(self):
        pass


class _Cluster:
    """The paper's parts on a local Dask cluster of ``workers`` single-threaded processes,
    ready parts longest first."""

    def __init__(self, workers: int):
        from distributed import as_completed

        from ..maps.warmup import load, warm_up
        from ..util.cluster import local_cluster

        warm_up()  # the workers load what this process compiled
        self.cluster, self.client = local_cluster(workers, preload=load)
        self.pending = as_completed()
        self.keys: dict = {}
        self.futures: dict = {}

    def submit(self, key, fn, *args):
        cost = COSTS.get(key, COSTS.get(key[:2], 1.0)) + (FIRST if key[0] == "branch" else 0.0)
        fut = self.client.submit(fn, *args, priority=cost, pure=False)
        self.keys[fut.key], self.futures[key] = key, fut
        self.pending.add(fut)

    def submitted(self, kind: str) -> set:
        """The keys of the parts of ``kind`` submitted so far."""
        return {key for key in self.futures if key[0] == kind}

    def ref(self, key, results):
        """What a later part is given for the result of part ``key``: its future (the result
        stays on the worker that holds it)."""
        return self.futures[key]

    def finished(self):
        from distributed import as_completed

        for fut in self.pending:
            yield self.keys[fut.key], fut.result()
        self.pending = as_completed()

    def close(self):
        """Stop the workers (at once, whatever they are running); a second call does nothing."""
        if self.cluster is not None:
            self.client.close()
            self.cluster.close()
            self.cluster = None


def _branch(name: str):
    from ..analysis.follow import follow

    return follow(name, "k", *K_RANGE, branch="lower")


def _period2():
    from ..analysis.follow import follow

    return follow("slip3d", "k", *K_RANGE, period=2)


def _figure(which: str, data: dict, out):
    from ..plots.atlas_figure import figure5
    from ..plots.boundary_figure import figure6
    from ..plots.figures import figure3, figure4

    if which == "fig3":
        return figure3(data["branches"]["slip3d"], data["paths"], out)
    if which == "fig4":
        return figure4(data["branches"], out)
    if which == "fig5":
        return figure5(data["atlases"], out)
    return figure6(data["atlases"], data["curves"], data["branches"]["slip3d"],
                   data["period2"], out)


def _describe_part(key) -> str:
    if key[0] == "branch":
        return f"branch of {key[1]} in k from {K_RANGE[0]:g} to {K_RANGE[1]:g}"
    if key[0] == "atlas":
        return f"fig5: atlas of {key[1]} over (k, beta2)"
    if key[0] == "curve":
        return f"fig6: the {key[3]} of {key[1]} at k = {key[4]:.6g} followed in beta2"
    if key[0] == "period2":
        return "3D-SLIP's period-2 gaits"
    if key[0] == "alternating":
        return "the roach with alternating tripods"
    return f"{key[1]} drawn"


def _paper_paths(gaits) -> tuple[dict, str]:
    """Figure 3(a)'s paths: three strides of each sagittal 3D-SLIP gait at k = 10, and the
    same as CSV text."""
    import csv
    import io

    from ..maps.simulate import simulate

    paths: dict = {}
    rows = io.StringIO()
    w = csv.writer(rows, lineterminator="\n")
    w.writerow(["half", "stride_phase", "x", "y", "z"])
    for g in gaits[:2]:
        sim = simulate(g.model, g.x, strides=3, points=60)
        xyz, phase = sim.position, np.where(sim.stance, "stance", "flight")
        paths[g.branch], paths[g.branch + "_delta2"] = (xyz, phase, sim.feet[:, 0]), g.delta2
        w.writerows([g.branch, ph, repr(float(p[0])), repr(float(p[1])), repr(float(p[2]))]
                    for ph, p in zip(phase, xyz))
    return paths, rows.getvalue()


def _figure_inputs(which: str, results: dict, runner, paths: dict) -> dict | None:
    """What figure ``which`` is drawn from, once every part it needs has finished (None
    before): Figures 3 and 4 need the branches, 5 the atlases, 6 the atlases, every fig6
    curve and the period-2 branch as well."""
    done = {key[:2] for key in results}
    branches = all(("branch", name) in done for name in HOPPERS)
    atlases = all(("atlas", name) in done for name in HOPPERS)
    ref = lambda key: runner.ref(key, results)  # noqa: E731
    if which == "fig3" and ("branch", "slip3d") in done:
        return {"branches": {"slip3d": ref(("branch", "slip3d"))}, "paths": paths}
    if which == "fig4" and branches:
        return {"branches": {name: ref(("branch", name)) for name in HOPPERS}}
    if which == "fig5" and atlases:
        return {"atlases": {name: ref(("atlas", name)) for name in HOPPERS}}
    if which == "fig6" and branches and atlases and ("period2",) in done and \
            runner.submitted("curve") <= set(results):  # every curve of every branch is in
        return {"atlases": {name: ref(("atlas", name)) for name in HOPPERS},
                "curves": {name: [ref(k) for k in _curve_keys(results, name)]
                           for name in HOPPERS},
                "branches": {"slip3d": ref(("branch", "slip3d"))}, "period2": ref(("period2",))}
    return None


def _curve_keys(results: dict, name: str) -> list:
    return sorted((k for k in results if k[0] == "curve" and k[1] == name), key=lambda k: k[2])


def run_paper(out, progress=None, atlas_points: int = FIG5_POINTS, workers: int = 0) -> dict:
    """Everything of ``hopperlab paper``: branches, Figures 3 to 6, their data, the k = 10
    gait table and the summary, written into ``out`` as one set (``util.atomic.Staging``:
    ``summary.json``, published last, lists every file of the run with its SHA-256). Returns
    the summary (with the gait table as text under ``"table"``); prints nothing.

    ``workers``: 0 runs every part in this process; N runs them on a local Dask cluster of
    N single-threaded processes, the longest ready part first (the branches, the four
    atlases, each fig6 curve, the period-2 branch, the alternating roach, each figure, drawn
    as soon as its parts are done). The results are the same either way."""
    import time
    from pathlib import Path

    from ..analysis.boundary import write_boundary_csv, word
    from ..analysis.branch import write_branch_csv
    from ..io.report import gait_record, gait_table
    from ..util.atomic import Staging, write_atomic

    t0 = time.perf_counter()
    out = Path(out)
    say = progress or (lambda msg: None)
    runner = _Cluster(workers) if workers else _Here()
    try:
        with Staging(out) as st:
            try:
                for name in HOPPERS:
                    runner.submit(("branch", name), _branch, name)
                runner.submit(("atlas", "roach"), paper_atlas, "roach", atlas_points)
                for name in HOPPERS[:-1]:
                    runner.submit(("atlas", name), paper_atlas, name, atlas_points)
                runner.submit(("period2",), _period2)
                say("gaits at k = 10 and their paths")
                gaits = paper_gaits(10.0)
                paths, rows = _paper_paths(gaits)
                results: dict = {}
                waiting = ["fig3", "fig4", "fig5", "fig6"]
                for key, value in runner.finished():
                    results[key] = value
                    say(_describe_part(key))
                    log.debug(f"paper: {' '.join(map(str, key))} done at "
                              f"{time.perf_counter() - t0:.1f} s")
                    if key[0] == "branch":
                        for i, sp in enumerate(fig6_specials(key[1], value)):
                            runner.submit(("curve", key[1], i, sp.kind, sp.p), paper_boundary,
                                          key[1], value, sp)
                        if key[1] == "roach":
                            runner.submit(("alternating",), alternating_roach, value)
                    for which in list(waiting):
                        data = _figure_inputs(which, results, runner, paths)
                        if data is not None:
                            runner.submit(("figure", which), _figure, which, data, st.dir)
                            waiting.remove(which)
                branches = {name: results[("branch", name)] for name in HOPPERS}
                atlases = {name: results[("atlas", name)] for name in HOPPERS}
                curves = {name: [results[k] for k in _curve_keys(results, name)]
                          for name in HOPPERS}
                period2 = results[("period2",)]
                summary = summarise(branches)
                summary["k10_gaits"] = [gait_record(g) for g in gaits]
                summary["atlas"] = atlas_findings(atlases)
                summary["atlas_points"] = atlas_points
                summary["boundaries"] = boundary_findings(curves)
                summary["period2"] = period2_findings(period2, branches["slip3d"])
                summary["alternating_roach"] = results[("alternating",)]
                for name in HOPPERS:  # each CSV with its metadata beside it
                    write_branch_csv(branches[name], st / f"branch_{name}.csv")
                write_atomic(st / "fig3a_paths.csv", rows)
                write_branch_csv(period2, st / "branch_slip3d_period2.csv")
                for name, bds in curves.items():
                    for i, bd in enumerate(bds, 1):
                        write_boundary_csv(bd, st / f"boundary_{name}_{i}_{word(bd.kind)}.csv")
                write_atomic(st / "gaits.json", to_json(summary["k10_gaits"], indent=2) + "\n")
                seconds = time.perf_counter() - t0
                summary["seconds"] = seconds
                write_atomic(st / "summary.md", summary_markdown(summary, seconds))
                summary["files"] = st.files()
                write_atomic(st / "summary.json", to_json(summary, indent=2) + "\n")
                st.publish(manifest="summary.json")
            except BaseException:  # the workers stop writing figures before the folder goes
                runner.close()
                raise
    finally:
        runner.close()
    summary["table"] = gait_table(gaits)
    return summary
