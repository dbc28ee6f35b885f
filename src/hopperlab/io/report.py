"""Gaits as plain JSON-ready records and as readable text."""

from __future__ import annotations

from ..maps.gait import Gait
from ..maps.measures import MEASURES, stride_record
from ..model.units import UNITS, physical_values


def _pair(z) -> list[float]:
    z = complex(z)
    return [float(z.real), float(z.imag)]


def gait_record(gait: Gait) -> dict:
    """The gait as a JSON object; angles in radians, each eigenvalue as [re, im]."""
    m = gait.model
    return {
        "model": m.name,
        "k": m.k,
        "g": m.g,
        "beta2": m.beta2,
        "branch": gait.branch,
        "v": gait.v,
        "delta1": gait.delta1,
        "delta2": gait.delta2,
        "eigenvalues": [_pair(z) for z in gait.eigenvalues],
        "spectral_radius": gait.spectral_radius,
        "stable": gait.stable,
        "pieces": [{"leg": p.leg, "side": p.side,
                    "eigenvalues": [_pair(z) for z in p.eigenvalues],
                    "spectral_radius": p.spectral_radius} for p in gait.stability],
        **({"alternate": True, "full_stride": _full_stride(gait)} if m.alternate else {}),
        "measures": stride_record(gait.measures()),
        **({"physical": _physical(m)} if m.scale is not None else {}),
    }


def _physical(model) -> dict:
    """The model's physical values, each with its unit beside it."""
    out = {}
    for name, value in physical_values(model).items():
        out[name] = value
        out[f"{name}_unit"] = UNITS[name]
    return out


def _full_stride(gait: Gait) -> dict:
    """The full stride of an alternating hopper (two half-strides): each pair of pieces'
    eigenvalues and the largest modulus among them."""
    ev = gait.full_stride
    return {"eigenvalues": [[_pair(z) for z in w] for w in ev],
            "spectral_radius": float(max(abs(z) for w in ev for z in w))}


def _given(x: float) -> str:
    """A parameter as given: the shortest decimal that reads back as the same float."""
    s = repr(float(x))
    return s[:-2] if s.endswith(".0") else s


def _fmt(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12:
        return f"{z.real:+.6f}"
    return f"{z.real:+.6f}{z.imag:+.6f}i"


def gait_text(gait: Gait) -> str:
    m = gait.model
    lines = [
        f"{m.name}  k = {_given(m.k)}  g = {_given(m.g)}  beta2 = {m.beta2:.6f}"
        + (f"  beta1 = {_given(m.beta1)}" if m.beta1 else "") + f"  branch = {gait.branch or '-'}",
        f"  fixed point   v = {gait.v:.12f}  delta1 = {gait.delta1:+.3e}  delta2 = {gait.delta2:.12f} rad",
        f"  stance time   {gait.stride.stance_time:.9f} L0/v0   residual {gait.residual:.1e}",
    ]
    if gait.in_plane is not None:
        lines.append(f"  in-plane      {'  '.join(_fmt(z) for z in gait.in_plane)}")
        lines.append(f"  out-of-plane  {_fmt(gait.out_of_plane)}")
    for p in gait.stability:
        tag = f"leg {p.leg}" + ({-1: ", before law end", 1: ", after law end"}.get(p.side, ""))
        label = "eigenvalues" if gait.smooth else f"piece ({tag})"
        lines.append(f"  {label:<13} {'  '.join(_fmt(z) for z in p.eigenvalues)}"
                     f"   |lambda|max = {p.spectral_radius:.6f}")
    lines.append(f"  spectral radius {gait.spectral_radius:.6f}: {'STABLE' if gait.stable else 'unstable'}")
    lines += _measures_text(gait)
    if m.alternate:
        full = _full_stride(gait)
        lines.insert(1, "  alternating feet: the stride is the half-stride M o P")
        lines.append(f"  full stride   {'  '.join(_fmt(z) for z in gait.full_stride[0])}"
                     + (f"  (and {len(gait.full_stride) - 1} more piece pairs)"
                        if len(gait.full_stride) > 1 else "")
                     + f"   |lambda|max = {full['spectral_radius']:.6f}")
    return "\n".join(lines)


def _measures_text(gait: Gait) -> list[str]:
    """The stride as measured on a runner, in SI units where the model has a scale."""
    m = gait.measures()
    u = {name: m.unit(name, m.units) for name in MEASURES}
    forces = "  ".join(f"{p:.4g}" for p in m.peak_force)
    means = "  ".join(f"{p:.4g}" for p in m.mean_force)
    weights = ("  (" + "  ".join(f"{p / m.body_weight:.3g}" for p in m.peak_force)
               + " body weights)") if m.body_weight > 0 else ""
    lines = [f"  stride        period {m.period:.6g} {u['period']}  stance {m.stance_time:.6g} "
             f"{u['stance_time']}  flight {m.flight_time:.6g} {u['flight_time']}  duty factor "
             f"{m.duty_factor:.4f}",
             f"                forward speed {m.forward_speed:.6g} {u['forward_speed']}  "
             f"stride length {m.stride_length:.6g} {u['stride_length']}  apex height "
             f"{m.apex_height:.6g} {u['apex_height']}",
             f"  leg forces    peak {forces} {u['peak_force']}{weights}  mean in stance {means} "
             f"{u['mean_force']}"]
    if gait.model.scale is not None:
        p = physical_values(gait.model)
        lines.insert(0, f"  physical      m = {p['mass']:.6g} kg  L0 = {p['leg_length']:.6g} m  "
                        f"v0 = {p['touchdown_speed']:.6g} m/s  k = {p['stiffness']:.6g} N/m  "
                        f"g = {p['gravity']:.6g} m/s^2  beta2 = {p['beta2_deg']:.4g} deg")
    return lines


def gait_table(gaits: list[Gait]) -> str:
    head = (f"{'model':<9} {'branch':<6} {'delta1':>10} {'delta2':>10} {'in-plane':>22} "
            f"{'out-of-plane':>13} {'rho':>9}  verdict")
    rows = [head, "-" * len(head)]
    for G in gaits:
        inp = "  ".join(_fmt(z) for z in G.in_plane) if G.in_plane is not None else "mixed"
        out = _fmt(G.out_of_plane) if G.out_of_plane is not None else "mixed"
        rows.append(f"{G.model.name:<9} {G.branch or '-':<6} {G.delta1:>+10.6f} {G.delta2:>10.6f} "
                    f"{inp:>22} {out:>13} "
                    f"{G.spectral_radius:>9.6f}  {'stable' if G.stable else 'unstable'}"
                    f"{'' if G.smooth else f'  ({len(G.stability)} pieces)'}")
    return "\n".join(rows)


def step_record(limits) -> dict:
    """A gait's largest steps (``analysis.steps.StepLimits``) as a JSON object: heights in
    L0 (and in metres where the hopper has a physical scale), each with the failure beyond
    it."""
    length = limits.gait.model.scale.length if limits.gait.model.scale is not None else None
    out: dict = {"strides": limits.strides, "tolerance": limits.tolerance}
    for lim in (limits.up, limits.down):
        out[lim.direction] = {
            "height": lim.height, "height_unit": "L0",
            **({"height_m": lim.height * length} if length is not None else {}),
            "reason_beyond": lim.reason or None, "failed_stride": lim.failed_stride,
            "settled_speed": lim.settled_speed, "range_end": lim.range_end,
            "recovers_beyond": lim.recovers_beyond}
    return out


def step_text(limits) -> list[str]:
    """The largest steps up and down, as lines under the gait's own."""
    g = limits.gait
    length = g.model.scale.length if g.model.scale is not None else None
    lines = [f"  steps: steady again within {limits.strides} strides, to {limits.tolerance:g}"]
    for lim in (limits.up, limits.down):
        metres = f" ({lim.height * length:.4g} m)" if length is not None else ""
        if lim.reason:
            beyond = f"beyond: {lim.reason} at stride {lim.failed_stride}"
        else:
            beyond = f"no step {lim.direction} to the range's end ({lim.range_end:g} L0) fails"
        note = "; recovers again further out" if lim.recovers_beyond else ""
        lines.append(f"  step {lim.direction:<5} {lim.height:.6f} L0{metres}   {beyond}{note}   "
                     f"settles at v = {lim.settled_speed:.6f}")
    return lines


NO_MESH = "the gait is not a sagittal gait of a mirror-symmetric hopper"


def rough_record(mesh, runs, why: str | None = None) -> dict:
    """Strides to a fall on rough ground as a JSON object: the mesh's (``FirstPassage``,
    None where it has no answer, ``why``: by default the gait has no sagittal mesh) and the
    Monte Carlo runs' (``Runs``)."""
    censored = runs.censored > 0  # then the mean is a lower bound, without an interval
    out: dict = {"sigma": runs.sigma, "sigma_unit": "L0", "distribution": runs.distribution,
                 "monte_carlo": {"mean": runs.mean, "mean_is_lower_bound": censored,
                                 "half_width_95": None if censored else runs.half_width,
                                 "runs": int(runs.strides.size), "censored": runs.censored,
                                 "seed": runs.seed, "max_strides": runs.max_strides}}
    if mesh is None:
        out["mesh"], out["mesh_reason"] = None, why or NO_MESH
    else:
        out["mesh"] = {"strides": mesh.strides, "error": mesh.error, "settled": mesh.settled,
                       "mfpt": mesh.mfpt,
                       "eigenvalue": mesh.eigenvalue, "escaped": mesh.escaped,
                       "levels": [list(level) for level in mesh.levels],
                       "bounds": list(mesh.bounds)}
    return out


def rough_text(mesh, runs, why: str | None = None) -> list[str]:
    """Strides to a fall on rough ground, as lines under the gait's own."""
    lines = [f"  rough ground, sigma = {runs.sigma:g} L0 ({runs.distribution}): strides to a "
             "fall from the gait"]
    if mesh is not None:
        lines.append(f"    mesh         {mesh.strides:.4g} +- {mesh.error:.2g} (discretisation"
                     f"{'' if mesh.settled else ', not settled: the last two changes'}; "
                     f"{mesh.levels[-1][0]} x {mesh.levels[-1][1]} nodes, "
                     f"{mesh.levels[-1][2]} bins)   "
                     f"MFPT 1/(1 - lambda) = {mesh.mfpt:.4g}")
    else:
        lines.append(f"    mesh         none: {why or NO_MESH}")
    if runs.censored:
        lines.append(f"    Monte Carlo  at least {runs.mean:.4g}: {runs.censored} of "
                     f"{runs.strides.size} runs did not fall within {runs.max_strides} strides "
                     f"(seed {runs.seed}; give a larger --max-strides)")
    else:
        lines.append(f"    Monte Carlo  {runs.mean:.4g} +- {runs.half_width:.2g} (95 %; "
                     f"{runs.strides.size} runs, seed {runs.seed})")
    return lines
