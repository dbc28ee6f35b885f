"""The atlas explorer: one self-contained HTML page (Plotly, no server) to look through an
atlas directory.

For each branch the page draws the stability map over the atlas's first two axes (the
spectral radius as colour on one scale for every branch, white at 1, no gait grey, failures
dark grey, points not yet computed sand, the stable cells outlined along their edges) with the
rows' exact boundary points on top; hovering a cell shows its parameters,
δ2, eigenvalues, spectral radius and status. Clicking a cell draws its eigenvalues in the
complex plane with the unit circle and, where the cell has a gait, the path over ``STRIDES``
strides of the nearest gait of a coarser path grid (simulated when the page is written). Later axes are
fixed at one value each (``at``). Plotly's JavaScript is inlined, so the page opens offline
from a file.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from ..atlases.grid import BLOCKS, KINDS, NO_GAIT, STATUS
from ..atlases.store import NOT_COMPUTED, grid_of
from ..util.atomic import write_atomic
from .atlas_figure import shown

STRIDES = 3  # strides of each precomputed path
PATH_POINTS = 24  # samples per stance and per flight of a path
NO_GAIT_COLOR, FAILED_COLOR = "#dbdbdb", "#737373"  # as the PNG atlases (plots.atlas_figure)
NOT_COMPUTED_COLOR = "#f3e3b3"  # a block of the store not yet computed (an interrupted run)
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


def _status_word(status: int, stable: bool) -> str:
    if status == 0:
        return "stable" if stable else "unstable"
    if status == NOT_COMPUTED:
        return "not computed"
    word = STATUS.get(status, str(status)).replace("_", " ")
    return word if status == NO_GAIT else f"failed ({word})"


def _colorscale(top: float) -> list:
    """Spectral radius 0 … top, white at 1 (stable blue, unstable red)."""
    one = 1.0 / top
    stops = (0.0, 0.5 * one, one, one + 0.5 * (1 - one), 1.0)
    return [[s, c] for s, c in zip(stops, RADIUS_COLORS)]


def _selection(ds, names, at: dict | None) -> dict:
    """Each axis after the second at one value: ``at``'s (the axis value nearest it, within
    1e-5 relative: a value as printed to six digits is found) or the first."""
    at = dict(at or {})
    sel = {}
    for name in names[2:]:
        values = np.asarray(ds[name].values, dtype=float)
        units = ds[name].attrs.get("units", "")
        if name in at:
            v = at.pop(name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name} = {v!r} (a value for an axis after the first two): "
                                 "give a finite number")
            k = int(np.argmin(np.abs(values - v)))
            if abs(values[k] - v) > 1e-5 * max(abs(values[k]), 1e-7):
                raise ValueError(f"{name} = {v!r} is not on the atlas's {name} axis: its "
                                 f"values are {', '.join(f'{x:.10g}' for x in values)}"
                                 + (f" ({units})" if units not in ("", "1") else ""))
            sel[name] = float(values[k])
        else:
            sel[name] = float(values[0])
    if at:
        name = sorted(at)[0]
        raise ValueError(f"{name} is not an axis after the atlas's first two (those are "
                         f"{', '.join(names[2:]) or 'none'}; the first two are "
                         f"{', '.join(names[:2])})")
    return sel


def _fixed_text(ds, sel: dict) -> str:
    """The later axes' values as the page names them (angles in degrees and rad)."""
    out = []
    for n, v in sel.items():
        units = ds[n].attrs.get("units", "")
        if units == "rad":
            out.append(f"{n} = {math.degrees(v):.6g}° ({v:.6g} rad)")
        else:
            out.append(f"{n} = {v:.6g}" + (f" {units}" if units not in ("", "1") else ""))
    return ", ".join(out)


def _load(directory: Path):
    """The atlas Dataset and its Grid, or one ValueError that names the damaged store."""
    from ..atlases.run import open_atlas
    from ..atlases.store import blocks, stored_rows_per_block

    store = directory / "atlas.zarr"
    try:
        ds = open_atlas(directory).load()
        grid = grid_of(json.loads(ds.attrs["hopperlab_grid"]))
    except Exception as e:  # zarr, numcodecs, json and xarray each raise their own kinds
        raise ValueError(f"{store} cannot be read as a hopperlab atlas (damaged, or not made by "
                         f"hopperlab atlas): {' '.join(str(e).split())[:160]}") from None
    rpb, marks = stored_rows_per_block(directory), directory / ".blocks"
    if rpb is not None and marks.is_dir():
        done = {int(p.name) for p in marks.iterdir() if p.name.isdigit()}
        status = ds.status.values.reshape(grid.shape[0], -1, len(grid.branches))
        for b in blocks(grid, rpb):
            if b.index in done and np.any(status[:, list(b.rows)] == NOT_COMPUTED):
                raise ValueError(f"{store} is damaged: block {b.index} is marked done in {marks} "
                                 "but its points read back as not computed; run hopperlab "
                                 "atlas again into a new directory")
    return ds, grid


def _outline(stable: np.ndarray, xe: np.ndarray, ye: np.ndarray):
    """The edges between stable and other cells (and the grid's border), as one polyline
    with None between segments: cells that touch only at a corner stay apart."""
    ny, nx = stable.shape
    xs, ys = [], []

    def seg(x0, y0, x1, y1):
        xs.extend((float(x0), float(x1), None))
        ys.extend((float(y0), float(y1), None))

    for j in range(ny):
        for i in range(nx):
            if not stable[j, i]:
                continue
            if i == 0 or not stable[j, i - 1]:
                seg(xe[i], ye[j], xe[i], ye[j + 1])
            if i == nx - 1 or not stable[j, i + 1]:
                seg(xe[i + 1], ye[j], xe[i + 1], ye[j + 1])
            if j == 0 or not stable[j - 1, i]:
                seg(xe[i], ye[j], xe[i + 1], ye[j])
            if j == ny - 1 or not stable[j + 1, i]:
                seg(xe[i], ye[j + 1], xe[i + 1], ye[j + 1])
    return xs, ys


def _path_indices(n: int, m: int) -> list[int]:
    """``m`` indices spread evenly over 0 … n−1, both ends included."""
    if n <= m:
        return list(range(n))
    return sorted({int(round(i * (n - 1) / (m - 1))) for i in range(m)}) if m > 1 else [n // 2]


def _path(grid, values: dict, x: np.ndarray) -> dict | None:
    """The path over STRIDES strides from the gait ``x`` of the hopper at ``values``."""
    from ..kernels.status import StrideFailure
    from ..maps.gait import GaitNotFound
    from ..maps.simulate import simulate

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


def _map_figure(ds, sub, branch, names, xs, ys, labels, design, top):
    """The Plotly figure (as plain data) of one branch's stability map, spectral radius
    coloured from 0 to ``top``."""
    import plotly.graph_objects as go

    from .atlas_figure import edges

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
    words = [[_status_word(int(status[j, i]), bool(stable[j, i])) for i in range(len(xs))]
             for j in range(len(ys))]
    text = []  # the hover text of each cell, which the page's panel shows on a click too
    for j in range(len(ys)):
        row = []
        for i in range(len(xs)):
            lines = [f"{labels[0]} = {xs[i]:.6g}"] + ([f"{labels[1]} = {ys[j]:.6g}"] if a1 else [])
            if status[j, i] == 0:
                lines += [f"δ2 = {d2[j, i]:.6f} rad", f"spectral radius = {rho[j, i]:.6f}"]
            lines.append(f"status: {words[j][i]}")
            for n in range(int(npieces[j, i]) if status[j, i] == 0 else 0):
                lines.append(f"{_piece_name(leg[j, i, n], side[j, i, n])}: "
                             + ", ".join(_number(z) for z in eig[j, i, n]))
            row.append("<br>".join(lines))
        text.append(row)
    y_axis = ys if a1 else [0.0]
    traces = [go.Heatmap(x=xs, y=y_axis, z=np.where(status == 0, np.minimum(rho, top), np.nan),
                         zmin=0.0, zmax=top, colorscale=_colorscale(top), name="gaits",
                         text=text, hovertemplate="%{text}<extra></extra>", hoverongaps=True,
                         colorbar={"title": {"text": "spectral<br>radius"}, "len": 0.9})]
    failed = (status != 0) & (status != NO_GAIT) & (status != NOT_COMPUTED)
    for what, mask, color in (("no gait", status == NO_GAIT, NO_GAIT_COLOR),
                              ("failed", failed, FAILED_COLOR),
                              ("not computed", status == NOT_COMPUTED, NOT_COMPUTED_COLOR)):
        if not mask.any():
            continue
        if what != "no gait":  # no gait is the plot's background; the others are drawn over
            traces.append(go.Heatmap(x=xs, y=y_axis, z=np.where(mask, 1.0, np.nan),  # it, and
                                     showscale=False, colorscale=[[0, color], [1, color]],  # the
                                     name=what, hoverinfo="skip"))  # gaits' trace hovers there
        traces.append(go.Scatter(x=[None], y=[None], mode="markers", name=what,  # the legend
                                 marker={"symbol": "square", "size": 12, "color": color,
                                         "line": {"color": "#999", "width": 1}}))
    if stable.any():
        ox, oy = _outline(stable, edges(xs), edges(y_axis))
        traces.append(go.Scatter(x=ox, y=oy, mode="lines", name="stable cells",
                                 line={"color": "black", "width": 2}, hoverinfo="skip"))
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
        "status": words}


def check(directory) -> None:
    """What ``explore`` needs before any work: plotly (ImportError) and an atlas store in
    ``directory`` (ValueError); the CLI checks it before the kernels compile."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        raise ImportError("explore draws with plotly, which is not installed: pip install "
                          "'hopperlab[explore]' (or pip install plotly)") from None
    directory = Path(directory)
    if not (directory / "atlas.zarr").is_dir():
        raise ValueError(f"{directory}: no atlas here ({directory / 'atlas.zarr'} is missing); "
                         f"make one with hopperlab atlas MODEL --axis ... --out {directory}")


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
        The value of each axis after the first two (``{"kappa_h": 4.0}``), in the axis's
        own units (angles in rad); it must be one of the axis's values (to 1e-5 relative,
        so a value printed to six digits is found). Default: each one's first value.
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
        No atlas in ``directory``, a damaged store, an ``at`` value not on its axis, or
        ``paths`` out of range.
    ImportError
        Without plotly (the ``explore`` extra).
    """
    import plotly.offline

    directory = Path(directory)
    check(directory)
    if isinstance(paths, bool) or not isinstance(paths, int) or not 0 <= paths <= 20:
        raise ValueError(f"paths = {paths!r} must be a whole number from 0 to 20")
    ds, grid = _load(directory)
    names = list(grid.names)
    sel = _selection(ds, names, at)
    xs, xl = shown(ds, names[0])
    ys, yl = shown(ds, names[1]) if len(names) > 1 else (np.array([0.0]), "")
    design_values = grid.family.defaults
    design = None
    if len(names) > 1 and all(n in design_values for n in names[:2]) and all(
            math.isclose(design_values.get(n, v), v) for n, v in sel.items()):
        d = [math.degrees(design_values[n]) if ds[n].attrs.get("units") == "rad"
             else design_values[n] for n in names[:2]]
        if min(xs) <= d[0] <= max(xs) and min(ys) <= d[1] <= max(ys):
            design = d
    maps, points, path_data = {}, {}, {}
    pi, pj = (_path_indices(len(xs), paths), _path_indices(len(ys), paths)) if paths else ([], [])
    rho = ds.spectral_radius.sel(**sel).values
    finite = rho[np.isfinite(rho)]  # one colour scale for every branch
    top = float(np.clip(finite.max(), 1.5, 4.0)) if finite.size else 2.0
    todo = len(pi) * len(pj) * len(grid.branches)
    done = 0
    for branch in grid.branches:
        sub = ds.sel(branch=branch, **sel)
        maps[branch], points[branch] = _map_figure(ds, sub, branch, names, xs, ys, (xl, yl),
                                                   design, top)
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
    fixed = _fixed_text(ds, sel)
    status = ds.status.values
    computed = int(np.sum(np.all(status != NOT_COMPUTED, axis=-1)))
    count = (f"{len(xs)} × {len(ys)} points" if len(names) > 1 else f"{len(xs)} points") + (
        f" ({computed} of {grid.size} points of the store computed)" if computed < grid.size else "")
    data = {"branches": list(grid.branches), "x": xs.tolist(), "y": np.asarray(ys).tolist(),
            "labels": [xl, yl], "maps": maps, "points": points, "paths": path_data,
            "strides": STRIDES}
    page = _PAGE.format(
        title=html.escape(title), plotly=plotly.offline.get_plotlyjs(),
        subtitle=html.escape(f"{count}, branches {', '.join(grid.branches)}"
                             + (f"; {fixed}" if fixed else "")
                             + (f"; paths precomputed on {len(pi)} × {len(pj)} points per branch"
                                if paths else "; no paths precomputed")),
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

function nearest(values, v) {
  let k = 0;
  values.forEach((u, n) => { if (Math.abs(u - v) < Math.abs(values[k] - v)) k = n; });
  return k;
}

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
  const gaits = document.getElementById("map-" + branch).data.find(t => t.name === "gaits");
  document.getElementById("info").innerHTML = "<b>" + branch + " branch</b><br>" + gaits.text[j][i];
  const traces = [{x: CIRCLE.x, y: CIRCLE.y, mode: "lines", name: "unit circle",
                   line: {color: "#888", dash: "dot"}, hoverinfo: "skip"}];
  eig.forEach((piece, n) => traces.push({
    x: piece.map(z => z[0]), y: piece.map(z => z[1]), mode: "markers", name: names[n],
    marker: {size: 13, symbol: SYMBOLS[n % SYMBOLS.length], line: {width: 2}},
    hovertemplate: "λ = %{x:.6f} %{y:+.6f}i<extra>%{fullData.name}</extra>"}));
  const title = eig.length ? "eigenvalues" : P.status[j][i] + ": no eigenvalues";
  Plotly.react("eig", traces, {title: TITLE(title), height: 400,
    xaxis: {title: {text: "Re λ"}, zeroline: true}, yaxis: {title: {text: "Im λ"}, scaleanchor: "x", scaleratio: 1},
    margin: {l: 55, r: 10, t: 45, b: 45}, legend: {orientation: "h", y: -0.2}}, DETAIL);
  const p = eig.length ? nearestPath(branch, i, j) : null;
  if (!p) {
    Plotly.purge("path");
    document.getElementById("path").textContent = eig.length ? "No path precomputed on this branch."
                                                             : "No path: " + P.status[j][i] + ".";
    return;
  }
  document.getElementById("path").textContent = "";
  const at = D.labels[0] + " = " + D.x[p.i].toPrecision(4) + (D.labels[1] ? ", " + D.labels[1] + " = " + D.y[p.j].toPrecision(4) : "");
  const which = (p.i === i && p.j === j) ? "path over " + D.strides + " strides at "
                                         : "nearest precomputed gait's path, at ";
  const line = (part, color, name, axes, c) => ({x: part[1], y: part[c], mode: "lines", name: name,
    line: {color: color, width: 2}, xaxis: axes[0], yaxis: axes[1], showlegend: c === 0, legendgroup: name, hoverinfo: "skip"});
  Plotly.react("path", [
    line(p.stance, "black", "stance", ["x", "y"], 0), line(p.flight, "#999", "flight", ["x", "y"], 0),
    {x: p.feet[1], y: p.feet[0], mode: "markers", name: "feet", marker: {symbol: "triangle-up", color: "#6a3d9a", size: 9}, xaxis: "x", yaxis: "y", hoverinfo: "skip"},
    line(p.stance, "black", "stance", ["x2", "y2"], 2), line(p.flight, "#999", "flight", ["x2", "y2"], 2)],
    {title: TITLE(which + at), height: 400, showlegend: true,
     xaxis: {anchor: "y", domain: [0, 1], showticklabels: false}, yaxis: {domain: [0.58, 1], title: {text: "x (lateral)"}, scaleanchor: "x"},
     xaxis2: {anchor: "y2", domain: [0, 1], matches: "x", title: {text: "y (forward)"}}, yaxis2: {domain: [0, 0.46], title: {text: "z"}, scaleanchor: "x2"},
     margin: {l: 60, r: 10, t: 45, b: 45}, legend: {orientation: "h", y: -0.25}}, DETAIL);
}

for (const b of D.branches) {
  const gd = document.getElementById("map-" + b);
  Plotly.newPlot(gd, D.maps[b].data, D.maps[b].layout, CONFIG);
  gd.on("plotly_click", ev => {
    const pt = ev.points[0];
    if (pt.data.type === "heatmap") {
      const [j, i] = Array.isArray(pt.pointNumber) ? pt.pointNumber : [0, pt.pointNumber];
      show(b, j, i);
    } else if (pt.x !== null && pt.x !== undefined) {  // a marker: the cell under it
      show(b, D.labels[1] ? nearest(D.y, pt.y) : 0, nearest(D.x, pt.x));
    }
  });
}
window.hopperlab = {data: D, show: show};
"""
