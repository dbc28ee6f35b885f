"""The atlas explorer: one self-contained HTML page (Plotly, no server) to look through an
atlas directory.

For each branch the page draws the stability map over the atlas's first two axes (the
spectral radius as colour, white at 1, no gait grey, failures dark grey, the stable region
outlined) with the rows' exact boundary points on top; hovering a cell shows its parameters,
δ2, eigenvalues, spectral radius and status. Clicking a cell draws its eigenvalues in the
complex plane with the unit circle, and the gait's path over ``STRIDES`` strides of the
nearest point of a coarser path grid (simulated when the page is written). Later axes are
fixed at one value each (``at``). Plotly's JavaScript is inlined, so the page opens offline
from a file.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from ._atlas import BLOCKS, KINDS, NO_GAIT, STATUS
from ._atlas_figure import _shown
from ._atlas_store import NOT_COMPUTED, grid_of
from ._atomic import write_atomic

STRIDES = 3  # strides of each precomputed path
PATH_POINTS = 24  # samples per stance and per flight of a path
NO_GAIT_COLOR, FAILED_COLOR = "#dbdbdb", "#737373"  # as the PNG atlases (_atlas_figure)
RADIUS_COLORS = ("#2166ac", "#92c5de", "#f7f7f7", "#f4a582", "#b2182b")  # RdBu reversed
MARKERS = {"fold": ("triangle-up", "black"), "+1": ("circle-open", "#1b7837"),
           "flip": ("square-open", "#762a83"), "torus": ("diamond", "#e08214"),
           "piece": ("line-ns-open", "#333333"), "edge": ("x-thin-open", "#1a1a1a")}


def _number(z: complex) -> str:
    if not math.isfinite(z.real):
        return "–"
    if abs(z.imag) < 5e-7:
        return f"{z.real:.6f}"
    return f"{z.real:.6f} {'+' if z.imag >= 0 else '−'} {abs(z.imag):.6f}i"


def _piece_name(leg: int, side: int) -> str:
    """A smooth piece by the leg whose liftoff ends its stance and, where liftoff falls on a
    prescribed law's end, the side of it (:class:`Piece`)."""
    if leg < 0:
        return "the map"
    return f"leg {leg}" + (f", side {side:+d}" if side else "")


def _colorscale(top: float) -> list:
    """Spectral radius 0 … top, white at 1 (stable blue, unstable red)."""
    one = 1.0 / top
    stops = (0.0, 0.5 * one, one, one + 0.5 * (1 - one), 1.0)
    return [[s, c] for s, c in zip(stops, RADIUS_COLORS)]


def _selection(ds, names, at: dict | None) -> dict:
    """Each axis after the second at one value: ``at`` or the first."""
    at = dict(at or {})
    sel = {}
    for name in names[2:]:
        values = np.asarray(ds[name].values, dtype=float)
        if name in at:
            v = float(at.pop(name))
            hit = np.nonzero(np.isclose(values, v, rtol=1e-9, atol=1e-12))[0]
            if hit.size == 0:
                raise ValueError(f"--at {name}={v:g} is not on the atlas's {name} axis: its "
                                 f"values are {', '.join(f'{x:g}' for x in values)}")
            sel[name] = float(values[hit[0]])
        else:
            sel[name] = float(values[0])
    if at:
        name = sorted(at)[0]
        raise ValueError(f"--at {name}: the atlas's axes after its first two are "
                         f"{', '.join(names[2:]) or 'none'}")
    return sel


def _path_indices(n: int, m: int) -> list[int]:
    """``m`` indices spread evenly over 0 … n−1, both ends included."""
    if n <= m:
        return list(range(n))
    return sorted({int(round(i * (n - 1) / (m - 1))) for i in range(m)}) if m > 1 else [n // 2]


def _path(grid, values: dict, x: np.ndarray) -> dict | None:
    """The path over STRIDES strides from the gait ``x`` of the hopper at ``values``."""
    from ._gait import GaitNotFound
    from ._simulate import simulate
    from ._stride import StrideFailure

    fam = grid.family
    try:
        kw = dict(values)
        if fam.retraces:  # built around the retraced gait, whose δ2 its own gait shares
            kw["target_delta2"] = float(x[-1])
        sim = simulate(fam.model(**kw), x, STRIDES, points=PATH_POINTS)
    except (GaitNotFound, StrideFailure, ValueError):
        return None
    if sim.failure is not None:
        return None
    r = np.round(sim.position, 5)

    def part(mask):  # the samples of one phase, None between runs (Plotly breaks the line)
        out = [[], [], []]
        for k in range(len(r)):
            if mask[k]:
                for c in range(3):
                    out[c].append(float(r[k, c]))
            elif k and mask[k - 1]:
                for c in range(3):
                    out[c].append(None)
        return out

    feet = np.round(sim.feet.reshape(-1, 3), 5)
    return {"stance": part(sim.stance), "flight": part(~sim.stance),
            "feet": [feet[:, 0].tolist(), feet[:, 1].tolist()]}


def _map_figure(ds, sub, branch, names, xs, ys, labels, design):
    """The Plotly figure (as plain data) of one branch's stability map."""
    import plotly.graph_objects as go

    a0, a1 = names[0], names[1] if len(names) > 1 else None
    order = (a1, a0) if a1 else (a0,)
    rho = sub.spectral_radius.transpose(*order).values.reshape(len(ys), len(xs))
    status = sub.status.transpose(*order).values.reshape(len(ys), len(xs))
    stable = sub.stable.transpose(*order).values.reshape(len(ys), len(xs))
    d2 = sub.delta2.transpose(*order).values.reshape(len(ys), len(xs))
    eig = sub.eigenvalues.transpose(*order, "piece", "mode").values.reshape(len(ys), len(xs), -1, ds.sizes["mode"])
    leg = sub.piece_leg.transpose(*order, "piece").values.reshape(len(ys), len(xs), -1)
    side = sub.piece_side.transpose(*order, "piece").values.reshape(len(ys), len(xs), -1)
    npieces = sub.n_pieces.transpose(*order).values.reshape(len(ys), len(xs))
    text = []
    for j in range(len(ys)):
        row = []
        for i in range(len(xs)):
            s = int(status[j, i])
            lines = [f"{labels[0]} = {xs[i]:.6g}"] + ([f"{labels[1]} = {ys[j]:.6g}"] if a1 else [])
            if s == 0:
                lines += [f"δ2 = {d2[j, i]:.6f} rad", f"spectral radius = {rho[j, i]:.6f}",
                          "status: " + ("stable" if stable[j, i] else "unstable")]
                for n in range(int(npieces[j, i])):
                    lines.append(f"{_piece_name(leg[j, i, n], side[j, i, n])}: "
                                 + ", ".join(_number(z) for z in eig[j, i, n]))
            else:
                lines.append("status: " + ("not computed" if s == NOT_COMPUTED
                                           else STATUS.get(s, str(s)).replace("_", " ")))
            row.append("<br>".join(lines))
        text.append(row)
    finite = rho[np.isfinite(rho)]
    top = float(np.clip(finite.max(), 1.5, 4.0)) if finite.size else 2.0
    y_axis = ys if a1 else [0.0]
    traces = [go.Heatmap(x=xs, y=y_axis, z=np.where(status == 0, np.minimum(rho, top), np.nan),
                         zmin=0.0, zmax=top, colorscale=_colorscale(top), name="gaits",
                         text=text, hovertemplate="%{text}<extra></extra>", hoverongaps=True,
                         colorbar={"title": {"text": "spectral<br>radius"}, "len": 0.9})]
    failed = (status != 0) & (status != NO_GAIT) & (status != NOT_COMPUTED)
    if failed.any():
        traces.append(go.Heatmap(x=xs, y=y_axis, z=np.where(failed, 1.0, np.nan), showscale=False,
                                 colorscale=[[0, FAILED_COLOR], [1, FAILED_COLOR]], name="failed",
                                 text=text, hovertemplate="%{text}<extra></extra>",
                                 hoverongaps=False))
    if a1 and stable.any() and not stable.all() and len(xs) > 1 and len(ys) > 1:
        traces.append(go.Contour(x=xs, y=ys, z=stable.astype(float), showscale=False,
                                 contours={"start": 0.5, "end": 0.5, "size": 1, "coloring": "none"},
                                 line={"color": "black", "width": 2, "smoothing": 0},
                                 name="stable region",
                                 hoverinfo="skip", showlegend=True))
    kinds = sub.boundary_kind.values.reshape(len(y_axis), -1)
    ps = sub.boundary_p.values.reshape(len(y_axis), -1)
    bd2 = sub.boundary_delta2.values.reshape(len(y_axis), -1)
    blocks = sub.boundary_block.values.reshape(len(y_axis), -1)
    beig = sub.boundary_eigenvalue.values.reshape(len(y_axis), -1)
    if ds[a0].attrs.get("units") == "rad":
        ps = np.degrees(ps)
    for code, kind in enumerate(KINDS):
        rows, slots = np.nonzero(kinds == code)
        if not rows.size:
            continue
        symbol, color = MARKERS[kind]
        hover = [f"{kind} ({BLOCKS[blocks[r, s]] if blocks[r, s] >= 0 else 'the map'})<br>"
                 f"{labels[0]} = {ps[r, s]:.8g}" + (f"<br>{labels[1]} = {y_axis[r]:.6g}" if a1 else "")
                 + f"<br>δ2 = {bd2[r, s]:.6f} rad"
                 + (f"<br>eigenvalue {_number(beig[r, s])}" if np.isfinite(beig[r, s].real) else "")
                 for r, s in zip(rows, slots)]
        traces.append(go.Scatter(x=ps[rows, slots], y=np.asarray(y_axis)[rows], mode="markers",
                                 name=kind, marker={"symbol": symbol, "color": color, "size": 9,
                                                    "line": {"color": color, "width": 1.5}},
                                 text=hover, hovertemplate="%{text}<extra></extra>"))
    if design:
        traces.append(go.Scatter(x=[design[0]], y=[design[1]], mode="markers", name="model's design",
                                 marker={"symbol": "star", "size": 15, "color": "gold",
                                         "line": {"color": "black", "width": 1}},
                                 hoverinfo="skip"))
    traces.append(go.Scatter(x=[], y=[], mode="markers", name="selected", showlegend=False,
                             marker={"symbol": "square-open", "size": 16, "color": "black",
                                     "line": {"width": 2.5}}, hoverinfo="skip"))
    layout = {"title": {"text": f"{branch} branch"}, "plot_bgcolor": NO_GAIT_COLOR,
              "xaxis": {"title": {"text": labels[0]}, "showgrid": False, "zeroline": False},
              "yaxis": {"title": {"text": labels[1] if a1 else ""}, "showgrid": False,
                        "zeroline": False, "showticklabels": bool(a1)},
              "margin": {"l": 60, "r": 20, "t": 50, "b": 50}, "height": 440,
              "legend": {"orientation": "h", "y": -0.18}, "hovermode": "closest",
              "clickmode": "event"}
    return json.loads(go.Figure(traces, layout).to_json()), {
        "eig": [[[[[float(z.real), float(z.imag)] for z in eig[j, i, n] if np.isfinite(z)]
                  for n in range(int(npieces[j, i]))] for i in range(len(xs))] for j in range(len(ys))],
        "pieces": [[[_piece_name(leg[j, i, n], side[j, i, n]) for n in range(int(npieces[j, i]))]
                    for i in range(len(xs))] for j in range(len(ys))],
        "text": text}


def explore(directory, out=None, *, at: dict | None = None, paths: int = 5,
            progress=None) -> Path:
    """Write the explorer page of an atlas: one self-contained HTML file.

    Parameters
    ----------
    directory : str or Path
        An atlas directory (``atlas(..., out=directory)`` or ``hopperlab atlas --out``); it
        must hold ``atlas.zarr``. A store with blocks not yet computed is shown with those
        points marked "not computed".
    out : str or Path, optional
        Where to write the page; default ``directory/explore.html``.
    at : dict, optional
        The value of each axis after the first two (``{"kappa_h": 4.0}``); it must be one
        of the axis's values. Default: each one's first value.
    paths : int, default 5
        ``paths × paths`` points of each branch, spread evenly over the first two axes,
        whose gait paths over three strides are simulated now (0 to 20; 0: none).
    progress : callable, optional
        Called with a short message before each path.

    Returns
    -------
    Path
        The page written.

    Raises
    ------
    ValueError
        No atlas in ``directory``, an ``at`` value not on its axis, or ``paths`` out of range.
    """
    import plotly.offline

    from ._atlas_run import open_atlas

    directory = Path(directory)
    if not (directory / "atlas.zarr").is_dir():
        raise ValueError(f"{directory}: no atlas here ({directory / 'atlas.zarr'} is missing); "
                         f"make one with hopperlab atlas MODEL --axis ... --out {directory}")
    if isinstance(paths, bool) or not isinstance(paths, int) or not 0 <= paths <= 20:
        raise ValueError(f"paths = {paths!r} must be a whole number from 0 to 20")
    ds = open_atlas(directory).load()
    grid = grid_of(json.loads(ds.attrs["hopperlab_grid"]))
    names = list(grid.names)
    sel = _selection(ds, names, at)
    xs, xl = _shown(ds, names[0])
    ys, yl = _shown(ds, names[1]) if len(names) > 1 else (np.array([0.0]), "")
    design_values = grid.family.defaults
    design = None
    if len(names) > 1 and all(n in design_values for n in names[:2]) and all(
            math.isclose(design_values.get(n, v), v) for n, v in sel.items()):
        d = [math.degrees(design_values[n]) if ds[n].attrs.get("units") == "rad"
             else design_values[n] for n in names[:2]]
        if min(xs) <= d[0] <= max(xs) and min(ys) <= d[1] <= max(ys):
            design = d
    maps, points, path_data = {}, {}, {}
    pi, pj = _path_indices(len(xs), paths), _path_indices(len(ys), paths) if paths else []
    todo = len(pi) * len(pj) * len(grid.branches)
    done = 0
    for branch in grid.branches:
        sub = ds.sel(branch=branch, **sel)
        maps[branch], points[branch] = _map_figure(ds, sub, branch, names, xs, ys, (xl, yl), design)
        found = []
        for j in pj:
            for i in pi:
                idx = {names[0]: i} | ({names[1]: j} if len(names) > 1 else {})
                pt = sub.isel(**idx)
                done += 1
                if progress:
                    progress(f"paths {done}/{todo}")
                if int(pt.status) != 0:
                    continue
                x = np.array([float(pt.v), float(pt.delta1), float(pt.delta2)] if grid.dim == 3
                             else [float(pt.delta1), float(pt.delta2)])
                values = {names[0]: float(ds[names[0]].values[i]), **sel}
                if len(names) > 1:
                    values[names[1]] = float(ds[names[1]].values[j])
                p = _path(grid, values, x)
                if p is not None:
                    found.append({"i": i, "j": j, **p})
        path_data[branch] = found
    title = f"Stability atlas of {grid.family.name}"
    fixed = ", ".join(f"{n} = {v:g}" for n, v in sel.items())
    data = {"branches": list(grid.branches), "x": xs.tolist(), "y": np.asarray(ys).tolist(),
            "labels": [xl, yl], "maps": maps, "points": points, "paths": path_data,
            "strides": STRIDES}
    page = _PAGE.format(
        title=html.escape(title), plotly=plotly.offline.get_plotlyjs(),
        subtitle=html.escape(f"{len(xs)} × {len(ys)} points, branches "
                             f"{', '.join(grid.branches)}" + (f"; {fixed}" if fixed else "")
                             + f"; paths precomputed on {len(pi)} × {len(pj)} points per branch"),
        maps="\n".join(f'<div class="map" id="map-{html.escape(b)}"></div>' for b in grid.branches),
        data=json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/"),
        app=_APP)
    target = Path(out) if out is not None else directory / "explore.html"
    return write_atomic(target, page)


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>{title}</title>
<script>{plotly}</script>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.2em 2em; color: #222; }}
h1 {{ font-size: 1.4em; margin-bottom: 0.1em; }}
.sub {{ color: #555; margin-top: 0; }}
#maps {{ display: flex; flex-wrap: wrap; gap: 1em; }}
.map {{ flex: 1 1 520px; min-width: 420px; }}
#details {{ display: flex; flex-wrap: wrap; gap: 1em; margin-top: 1em; }}
#info {{ flex: 1 1 300px; font-size: 0.9em; line-height: 1.4; }}
#eig, #path {{ flex: 1 1 420px; min-width: 360px; }}
</style></head>
<body>
<h1>{title}</h1>
<p class="sub">{subtitle}. Hover a cell for its numbers; click it for its eigenvalues and path.</p>
<div id="maps">
{maps}
</div>
<div id="details"><div id="info">Click a cell of a map.</div><div id="eig"></div><div id="path"></div></div>
<script type="application/json" id="atlas-data">{data}</script>
<script>{app}</script>
</body></html>
"""

_APP = r"""
"use strict";
const D = JSON.parse(document.getElementById("atlas-data").textContent);
const CONFIG = {displaylogo: false, responsive: true};
const DETAIL = {displaylogo: false, responsive: true, displayModeBar: false};
const CIRCLE = {x: [], y: []};
for (let n = 0; n <= 200; n++) { CIRCLE.x.push(Math.cos(2 * Math.PI * n / 200)); CIRCLE.y.push(Math.sin(2 * Math.PI * n / 200)); }
const SYMBOLS = ["circle-open", "x-thin-open", "square-open", "diamond-open", "triangle-up-open", "cross-thin-open"];
const TITLE = text => ({text: text, x: 0.01, xanchor: "left", font: {size: 14}});

function nearestPath(branch, i, j) {
  let best = null, dist = Infinity;
  for (const p of D.paths[branch]) {
    const d = (p.i - i) ** 2 + (p.j - j) ** 2;
    if (d < dist) { dist = d; best = p; }
  }
  return best;
}

function show(branch, j, i) {
  const P = D.points[branch];
  for (const b of D.branches) {  // the selected cell, on its own map only
    const gd = document.getElementById("map-" + b);
    const k = gd.data.findIndex(t => t.name === "selected");
    Plotly.restyle(gd, {x: [b === branch ? [D.x[i]] : []], y: [b === branch ? [D.labels[1] ? D.y[j] : 0] : []]}, [k]);
  }
  const eig = P.eig[j][i], names = P.pieces[j][i];
  document.getElementById("info").innerHTML = "<b>" + branch + " branch</b><br>" + P.text[j][i];
  const traces = [{x: CIRCLE.x, y: CIRCLE.y, mode: "lines", name: "unit circle",
                   line: {color: "#888", dash: "dot"}, hoverinfo: "skip"}];
  eig.forEach((piece, n) => traces.push({
    x: piece.map(z => z[0]), y: piece.map(z => z[1]), mode: "markers", name: names[n],
    marker: {size: 13, symbol: SYMBOLS[n % SYMBOLS.length], line: {width: 2}},
    hovertemplate: "λ = %{x:.6f} %{y:+.6f}i<extra>%{fullData.name}</extra>"}));
  const title = eig.length ? "eigenvalues" : "no gait here";
  Plotly.react("eig", traces, {title: TITLE(title), height: 400,
    xaxis: {title: {text: "Re λ"}, zeroline: true}, yaxis: {title: {text: "Im λ"}, scaleanchor: "x", scaleratio: 1},
    margin: {l: 55, r: 10, t: 45, b: 45}, legend: {orientation: "h", y: -0.2}}, DETAIL);
  const p = nearestPath(branch, i, j);
  if (!p) { Plotly.purge("path"); document.getElementById("path").textContent = "No path precomputed on this branch."; return; }
  document.getElementById("path").textContent = "";
  const at = D.labels[0] + " = " + D.x[p.i].toPrecision(4) + (D.labels[1] ? ", " + D.labels[1] + " = " + D.y[p.j].toPrecision(4) : "");
  const line = (part, color, name, axes, c) => ({x: part[1], y: part[c], mode: "lines", name: name,
    line: {color: color, width: 2}, xaxis: axes[0], yaxis: axes[1], showlegend: c === 0, legendgroup: name, hoverinfo: "skip"});
  Plotly.react("path", [
    line(p.stance, "black", "stance", ["x", "y"], 0), line(p.flight, "#999", "flight", ["x", "y"], 0),
    {x: p.feet[1], y: p.feet[0], mode: "markers", name: "feet", marker: {symbol: "triangle-up", color: "#6a3d9a", size: 9}, xaxis: "x", yaxis: "y", hoverinfo: "skip"},
    line(p.stance, "black", "stance", ["x2", "y2"], 2), line(p.flight, "#999", "flight", ["x2", "y2"], 2)],
    {title: TITLE("path over " + D.strides + " strides at " + at), height: 400, showlegend: true,
     xaxis: {anchor: "y", domain: [0, 1], showticklabels: false}, yaxis: {domain: [0.58, 1], title: {text: "x (lateral)"}, scaleanchor: "x"},
     xaxis2: {anchor: "y2", domain: [0, 1], matches: "x", title: {text: "y (forward)"}}, yaxis2: {domain: [0, 0.46], title: {text: "z"}, scaleanchor: "x2"},
     margin: {l: 60, r: 10, t: 45, b: 45}, legend: {orientation: "h", y: -0.25}}, DETAIL);
}

for (const b of D.branches) {
  const gd = document.getElementById("map-" + b);
  Plotly.newPlot(gd, D.maps[b].data, D.maps[b].layout, CONFIG);
  gd.on("plotly_click", ev => {
    const pt = ev.points[0];
    if (pt.data.type !== "heatmap") return;
    const [j, i] = Array.isArray(pt.pointNumber) ? pt.pointNumber : [0, pt.pointNumber];
    show(b, j, i);
  });
}
window.hopperlab = {data: D, show: show};
"""
