"""The atlas explorer: the stability maps of an atlas directory in the browser.

For each branch the page draws the stability map over the atlas's first two axes (the
spectral radius as colour on one scale for every branch and every slice, white at 1, no gait
grey, failures dark grey, points not yet computed sand, the stable cells outlined along their
edges) with the rows' exact boundary points on top. Hovering a cell names it; clicking it
shows that cell's own gait: its numbers, the eigenvalues of each smooth piece in the complex
plane with the unit circle, and its path over ``STRIDES`` strides. Each axis after the first
two has a slider that picks its value.

The page comes two ways, with one page and one script:

- **served** (:func:`serve`, ``hopperlab explore DIR --serve``): a server on 127.0.0.1 sends
  the page and plotly.js, then each slice's maps when a slider moves, and each clicked cell's
  gait, its path simulated then. The page stays small however large the atlas (the maps
  travel as float32 and int8 arrays, compressed), and every cell's path can be seen.
- **a file** (:func:`explore`, ``hopperlab explore DIR``): one self-contained HTML file
  (plotly.js inside, no server, no network) with every slice and every cell's eigenvalues;
  paths are simulated when the file is written, on ``paths × paths`` cells per branch of the
  first slice. It grows with the atlas, about 200 bytes per point and branch.

The JavaScript is Plotly's cartesian bundle (``vendor/plotly-cartesian.min.js``, plotly.js
4.1.1, MIT), which holds the heatmaps and scatter plots the page draws at a third of the full
bundle's size.
"""

from __future__ import annotations

import base64
import html
import itertools
import json
import math
import numbers
from functools import cached_property
from pathlib import Path

import numpy as np

from ..atlases.grid import BLOCKS, KINDS, NO_GAIT, STATUS
from ..atlases.store import NOT_COMPUTED, grid_of
from ..util.atomic import write_atomic
from .atlas_figure import shown

STRIDES = 3  # strides of each path
PATH_POINTS = 24  # samples per stance and per flight of a path
NO_GAIT_COLOR, FAILED_COLOR = "#dbdbdb", "#737373"  # as the PNG atlases (plots.atlas_figure)
NOT_COMPUTED_COLOR = "#f3e3b3"  # a block of the store not yet computed (an interrupted run)
RADIUS_COLORS = ("#2166ac", "#92c5de", "#f7f7f7", "#f4a582", "#b2182b")  # RdBu reversed
MARKERS = {"fold": ("triangle-up", "black"), "+1": ("circle-open", "#1b7837"),
           "flip": ("square-open", "#762a83"), "torus": ("diamond", "#e08214"),
           "piece": ("line-ns-open", "#333333"), "edge": ("x-thin-open", "#1a1a1a")}
VENDOR = Path(__file__).parent / "vendor"
POINT_VARIABLES = ("spectral_radius", "status", "stable", "delta1", "delta2", "n_pieces",
                   "eigenvalues", "piece_leg", "piece_side")  # what the page reads of a point
PLOTLY_JS = VENDOR / "plotly-cartesian.min.js"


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


def _b64(a: np.ndarray, dtype: str) -> str:
    """An array as the page reads it: little-endian bytes of ``dtype``, in base64."""
    return base64.b64encode(np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<"))
                            .tobytes()).decode("ascii")


def selection(ds, names, at: dict | None) -> tuple[int, ...]:
    """The index along each axis after the second of ``at``'s value (the axis value nearest
    it, within 1e-5 relative: a value as printed to six digits is found), or 0."""
    at = dict(at or {})
    index = []
    for name in names[2:]:
        values = np.asarray(ds[name].values, dtype=float)
        units = ds[name].attrs.get("units", "")
        if name not in at:
            index.append(0)
            continue
        v = at.pop(name)
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ValueError(f"{name} = {v!r} (a value for an axis after the first two): "
                             "give a finite number")
        k = int(np.argmin(np.abs(values - v)))
        if abs(values[k] - v) > 1e-5 * max(abs(values[k]), 1e-7):
            listed = ", ".join(f"{x:.10g}" for x in values)
            if units == "rad":  # an angle: in degrees too, as the page shows it
                raise ValueError(
                    f"{name} = {float(v):.10g} rad ({math.degrees(v):.6g}°) is not on the "
                    f"atlas's {name} axis: its values are "
                    f"{', '.join(f'{math.degrees(x):.6g}°' for x in values)} ({listed} rad)")
            raise ValueError(f"{name} = {v!r} is not on the atlas's {name} axis: its "
                             f"values are {listed}"
                             + (f" ({units})" if units not in ("", "1") else ""))
        index.append(k)
    if at:
        name = sorted(at)[0]
        raise ValueError(f"{name} is not an axis after the atlas's first two (those are "
                         f"{', '.join(names[2:]) or 'none'}; the first two are "
                         f"{', '.join(names[:2])})")
    return tuple(index)


class DamagedAtlas(ValueError):
    """An atlas store that cannot be read as one: one line that says why."""


def _load(directory: Path):
    """The atlas Dataset and its Grid, or one ValueError that names the damaged store."""
    from ..atlases.run import open_atlas
    from ..atlases.store import blocks, stored_rows_per_block

    store = directory / "atlas.zarr"
    # the blocks marked done, listed before the store is read: a run still writing marks a
    # block after its points are written, so every block listed here is in what is read
    marks = directory / ".blocks"
    done = {int(p.name) for p in marks.iterdir() if p.name.isdigit()} if marks.is_dir() else set()

    def damaged(why: str) -> ValueError:
        return DamagedAtlas(f"{store} cannot be read as a hopperlab atlas (damaged, or not made "
                          f"by hopperlab atlas): {' '.join(why.split())[:160]}")

    try:
        ds = open_atlas(directory).load()
        grid = grid_of(json.loads(ds.attrs["hopperlab_grid"]))
        missing = [v for v in POINT_VARIABLES if v not in ds]
        if missing:
            raise damaged(f"its {', '.join(missing)} are missing")
        if ds.status.shape != (*grid.shape, len(grid.branches)):
            raise damaged(f"its points are {ds.status.shape}, its grid says "
                          f"{(*grid.shape, len(grid.branches))}")
        for name, values in grid.axes:
            if not np.array_equal(np.asarray(ds[name].values, dtype=float), values):
                raise damaged(f"its {name} axis differs from its grid's")
        rpb = stored_rows_per_block(directory)
        layout = blocks(grid, rpb) if rpb is not None else []
    except DamagedAtlas:
        raise
    except Exception as e:  # zarr, numcodecs, json and xarray each raise their own kinds
        raise damaged(str(e)) from None
    status = ds.status.values
    flat = status.reshape(grid.shape[0], -1, len(grid.branches))  # a view: (k, row, branch)
    if marks.is_dir():  # a block not marked done may be half written: shown as not computed
        for b in layout:
            if b.index not in done:
                flat[:, list(b.rows)] = NOT_COMPUTED
    ok = status == 0  # a gait: its numbers are all there (a lost chunk reads back as NaN)
    if not (np.isfinite(ds.spectral_radius.values[ok]).all() and np.isfinite(ds.delta2.values[ok]).all()
            and np.isfinite(ds.eigenvalues.values[..., 0, 0][ok]).all()):
        raise ValueError(f"{store} is damaged: some gaits' numbers read back as missing (NaN); "
                         "run hopperlab atlas again into a new directory")
    for b in layout:
        if b.index in done and np.any(flat[:, list(b.rows)] == NOT_COMPUTED):
            raise ValueError(f"{store} is damaged: block {b.index} is marked done in {marks} "
                             "but its points read back as not computed; run hopperlab "
                             "atlas again into a new directory")
    return ds, grid


def _path(grid, values: dict, x: np.ndarray) -> dict | None:
    """The path over STRIDES strides from the gait ``x`` of the hopper at ``values``, or
    None where it cannot be drawn (its simulation fails)."""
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

    def part(mask: np.ndarray) -> list[list]:  # one phase's samples, None between its runs
        out: list[list] = [[], [], []]  # (Plotly breaks the line there)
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


def _path_indices(n: int, m: int) -> list[int]:
    """``m`` indices spread evenly over 0 … n−1, both ends included."""
    if n <= m:
        return list(range(n))
    return sorted({int(round(i * (n - 1) / (m - 1))) for i in range(m)}) if m > 1 else [n // 2]


def _complex_pairs(z: np.ndarray) -> list:
    return [[float(w.real), float(w.imag)] for w in z if np.isfinite(w)]


class Atlas:
    """An atlas directory as the page reads it: its axes, the maps of one slice, one cell.

    ``index`` names a slice by its index along each axis after the first two; a cell adds
    its indices along the first two (``i`` along the first, ``j`` along the second).
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        check(self.directory)
        self.ds, self.grid = _load(self.directory)
        self.names = list(self.grid.names)
        self.later = self.names[2:]
        self.xs, self.xlabel = shown(self.ds, self.names[0])
        if len(self.names) > 1:
            self.ys, self.ylabel = shown(self.ds, self.names[1])
        else:
            self.ys, self.ylabel = np.array([0.0]), ""
        # each point variable as (y, x, later axes…, branch, …); one axis: y of length 1
        order = self.names[1::-1] + self.later + ["branch"]

        def points(v):
            a = self.ds[v].transpose(*order, ...).values
            return a if len(self.names) > 1 else a[None]

        self._point = {v: points(v) for v in ("spectral_radius", "status", "stable", "delta2",
                                              "n_pieces", "eigenvalues", "piece_leg",
                                              "piece_side")}
        self.later_text = [[f"{n} = {math.degrees(u):.6g}° ({u:.6g} rad)"
                            if self.ds[n].attrs.get("units") == "rad" else f"{n} = {u:.6g}"
                            for u in self.ds[n].values] for n in self.later]
        self._state = np.stack([points(v) for v in (("v", "delta1", "delta2")
                                                    if self.grid.dim == 3
                                                    else ("delta1", "delta2"))], axis=-1)

    def slices(self) -> list[tuple[int, ...]]:
        return list(itertools.product(*(range(self.ds.sizes[n]) for n in self.later)))

    def check_index(self, index) -> tuple[int, ...]:
        index = tuple(int(k) for k in index)
        if len(index) != len(self.later) or any(
                not 0 <= k < self.ds.sizes[n] for k, n in zip(index, self.later)):
            raise ValueError(f"index {index} is not a slice of this atlas (one index along each "
                             f"of {', '.join(self.later) or 'no axes'})")
        return index

    @cached_property
    def top(self) -> float:
        """The colour scale's top: the largest spectral radius of the atlas, in 1.5 … 4."""
        rho = self.ds.spectral_radius.values
        finite = rho[np.isfinite(rho)]
        return float(np.clip(finite.max(), 1.5, 4.0)) if finite.size else 2.0

    def values(self, index, i: int, j: int) -> dict:
        """The parameter values of a cell, in model units (angles in rad)."""
        out = {self.names[0]: float(self.ds[self.names[0]].values[i])}
        if len(self.names) > 1:
            out[self.names[1]] = float(self.ds[self.names[1]].values[j])
        for n, k in zip(self.later, index):
            out[n] = float(self.ds[n].values[k])
        return out

    def meta(self, index=None) -> dict:
        """What the page shows before any slice: the axes, branches, scale and title."""
        grid, ds = self.grid, self.ds
        computed = int(np.sum(np.all(ds.status.values != NOT_COMPUTED, axis=-1)))
        count = (f"{len(self.xs)} × {len(self.ys)} points" if len(self.names) > 1
                 else f"{len(self.xs)} points")
        if computed < grid.size:
            count += f" ({computed} of {grid.size} points of the store computed)"
        later: list[dict] = []
        for n, text in zip(self.later, self.later_text):
            v, label = shown(ds, n)
            later.append({"name": n, "label": label, "values": v.tolist(), "text": text})
        defaults = grid.family.defaults
        design = None
        if len(self.names) > 1 and all(n in defaults for n in self.names[:2]):
            d = [math.degrees(defaults[n]) if ds[n].attrs.get("units") == "rad" else defaults[n]
                 for n in self.names[:2]]
            # the slice it lies in: the index of its value along each later axis (-1: an
            # axis it has no value of, shown on every slice)
            at = [int(np.argmin(np.abs(ds[n].values - defaults[n]))) if n in defaults else -1
                  for n in self.later]
            on_axes = all(k < 0 or math.isclose(ds[n].values[k], defaults[n])
                          for n, k in zip(self.later, at))
            if on_axes and min(self.xs) <= d[0] <= max(self.xs) and min(self.ys) <= d[1] <= max(self.ys):
                design = {"x": d[0], "y": d[1], "at": at}
        return {"title": f"Stability atlas of {grid.family.name}", "count": count,
                "branches": list(grid.branches), "x": self.xs.tolist(),
                "y": np.asarray(self.ys).tolist(), "labels": [self.xlabel, self.ylabel],
                "later": later, "index": list(self.check_index(index or [0] * len(self.later))),
                "top": self.top, "colorscale": _colorscale(self.top), "design": design,
                "strides": STRIDES, "kinds": list(KINDS), "blocks": list(BLOCKS),
                "markers": MARKERS, "no_gait": NO_GAIT, "not_computed": NOT_COMPUTED,
                "status_words": {str(c): _status_word(c, False) for c in
                                 [NOT_COMPUTED, NO_GAIT, *STATUS] if c != 0},
                "colors": {"no gait": NO_GAIT_COLOR, "failed": FAILED_COLOR,
                           "not computed": NOT_COMPUTED_COLOR}}

    def slice(self, index, cells: bool = False) -> dict:
        """The maps of one slice, each branch's arrays in row order (``j`` along the second
        axis, then ``i`` along the first): the spectral radius (float32, NaN without a
        gait), the status and whether stable (int8), and the rows' boundary points. With
        ``cells``, each cell's eigenvalues and gait too (float64), for a page without a
        server."""
        index = self.check_index(index)
        ds, ny = self.ds, len(self.ys)
        rows = {n: k for n, k in zip(self.later, index)}
        out = {}
        for b, branch in enumerate(self.grid.branches):
            at = (slice(None), slice(None), *index, b)
            status = self._point["status"][at]
            rho = np.where(status == 0, self._point["spectral_radius"][at], np.nan)
            sub = ds.isel(**rows).sel(branch=branch)

            def rows_of(name):  # a boundary variable as (row j, slot)
                return sub[f"boundary_{name}"].values.reshape(ny, -1)

            kinds = rows_of("kind")
            jj, ss = np.nonzero(kinds >= 0)
            ps = rows_of("p")[jj, ss]
            if ds[self.names[0]].attrs.get("units") == "rad":
                ps = np.degrees(ps)
            data = {"rho": _b64(rho, "f4"), "status": _b64(status, "i1"),
                    "stable": _b64(self._point["stable"][at], "i1"),
                    "boundaries": {"j": jj.tolist(), "p": ps.tolist(),
                                   "kind": kinds[jj, ss].tolist(),
                                   "block": rows_of("block")[jj, ss].tolist(),
                                   "delta2": rows_of("delta2")[jj, ss].tolist(),
                                   "eig": [[float(z.real), float(z.imag)] if np.isfinite(z.real)
                                           else None for z in rows_of("eigenvalue")[jj, ss]]}}
            if cells:
                eig = self._point["eigenvalues"][at]
                data.update(
                    eig=_b64(np.stack([eig.real, eig.imag], axis=-1), "f8"),
                    eig_shape=list(eig.shape[2:]),
                    n_pieces=_b64(self._point["n_pieces"][at], "i1"),
                    piece_leg=_b64(self._point["piece_leg"][at], "i1"),
                    piece_side=_b64(self._point["piece_side"][at], "i1"),
                    delta2=_b64(self._point["delta2"][at], "f8"),
                    rho64=_b64(self._point["spectral_radius"][at], "f8"))
            out[branch] = data
        return {"index": list(index), "branches": out}

    def cell(self, branch: str, index, i: int, j: int, path: bool = True) -> dict:
        """One cell's own numbers: its parameters, status, gait, the eigenvalues of each
        smooth piece and (``path``) its path over STRIDES strides, simulated now."""
        index = self.check_index(index)
        if branch not in self.grid.branches:
            raise ValueError(f"branch {branch!r}: the atlas has {', '.join(self.grid.branches)}")
        if not (0 <= i < len(self.xs) and 0 <= j < len(self.ys)):
            raise ValueError(f"cell ({i}, {j}) is outside the {len(self.xs)} × {len(self.ys)} map")
        at = (j, i, *index, self.grid.branches.index(branch))
        p = {v: a[at] for v, a in self._point.items()}
        status = int(p["status"])
        word = _status_word(status, bool(p["stable"]))
        lines = [f"{self.xlabel} = {self.xs[i]:.6g}"] + (
            [f"{self.ylabel} = {self.ys[j]:.6g}"] if self.ylabel else []) + [
            self.later_text[n][k] for n, k in enumerate(index)]
        pieces = []
        if status == 0:
            lines += [f"δ2 = {float(p['delta2']):.6f} rad",
                      f"spectral radius = {float(p['spectral_radius']):.6f}"]
            pieces = [{"name": _piece_name(int(p["piece_leg"][n]), int(p["piece_side"][n])),
                       "eig": _complex_pairs(p["eigenvalues"][n])}
                      for n in range(int(p["n_pieces"]))]
        lines.append(f"status: {word}")
        out = {"branch": branch, "i": i, "j": j, "index": list(index), "status": status,
               "word": word, "lines": lines, "pieces": pieces,
               "x": self._state[at].tolist() if status == 0 else None, "path": None}
        if status == 0 and path:
            out["path"] = _path(self.grid, self.values(index, i, j), self._state[at])
        return out


def check(directory) -> None:
    """What the explorer needs before any work: an atlas store in ``directory``
    (ValueError); the CLI checks it before the kernels compile."""
    directory = Path(directory)
    if not (directory / "atlas.zarr").is_dir():
        raise ValueError(f"{directory}: no atlas here ({directory / 'atlas.zarr'} is missing); "
                         f"make one with hopperlab atlas MODEL --axis ... --out {directory}")


def page(meta: dict, *, slices: dict | None = None, paths: dict | None = None,
         note: str = "", inline: bool = True) -> str:
    """The explorer's HTML: ``meta`` (:meth:`Atlas.meta`), and for a page without a server
    every slice (:meth:`Atlas.slice` with cells) and the paths simulated for it; with
    ``inline`` False, plotly.js is loaded from ``plotly.js`` beside the page."""
    data = {"meta": meta, "slices": slices, "paths": paths}
    first = ",".join(map(str, meta["index"]))
    plotly = (f"<script>{PLOTLY_JS.read_text(encoding='utf-8')}</script>" if inline else
              # served: the first slice is asked for at once, while plotly.js loads
              f'<script>window.firstSlice = {{key: "{first}", response: '
              f'fetch("slice?index={first}")}};</script>\n<script src="plotly.js"></script>')
    subtitle = f"{meta['count']}, branches {', '.join(meta['branches'])}" + (
        f"; {note}" if note else "")
    return _PAGE.format(
        title=html.escape(meta["title"]), plotly=plotly, subtitle=html.escape(subtitle),
        sliders="\n".join(
            f'<label class="slider">{html.escape(a["label"])} '
            f'<input type="range" id="slider-{html.escape(a["name"])}" min="0" '
            f'max="{len(a["values"]) - 1}" step="1" value="{k}"> '
            f'<span id="value-{html.escape(a["name"])}"></span></label>'
            for a, k in zip(meta["later"], meta["index"])),
        maps="\n".join(f'<div class="map" id="map-{html.escape(b)}"></div>'
                       for b in meta["branches"]),
        data=json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/"),
        app=_APP)


def explore(directory, out=None, *, at: dict | None = None, paths: int = 5,
            progress=None) -> Path:
    """Write the explorer page of an atlas as one self-contained HTML file.

    Parameters
    ----------
    directory : str or Path
        An atlas directory (``atlas(..., out=directory)`` or ``hopperlab atlas --out``); it
        must hold ``atlas.zarr``. A store with blocks not yet computed is shown with those
        points marked "not computed".
    out : str or Path, optional
        Where to write the page; default ``directory/explore.html``.
    at : dict, optional
        The slice the page opens at: the value of each axis after the first two
        (``{"kappa_h": 4.0}``), in the axis's own units (angles in rad); it must be one of
        the axis's values (to 1e-5 relative, so a value printed to six digits is found).
        Default: each one's first value. The page's sliders move to the others.
    paths : int, default 5
        ``paths × paths`` cells of each branch of that slice, spread evenly over the first
        two axes, whose gait paths over three strides are simulated now (0 to 20; 0: none).
        A served page (:func:`serve`) simulates every clicked cell's.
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
    """
    if isinstance(paths, bool) or not isinstance(paths, int) or not 0 <= paths <= 20:
        raise ValueError(f"paths = {paths!r} must be a whole number from 0 to 20")
    atlas = Atlas(directory)
    index = selection(atlas.ds, atlas.names, at)
    meta = atlas.meta(index)
    slices = {",".join(map(str, s)): atlas.slice(s, cells=True) for s in atlas.slices()}
    pi, pj = ((_path_indices(len(atlas.xs), paths), _path_indices(len(atlas.ys), paths))
              if paths else ([], []))
    todo, done, found = len(pi) * len(pj) * len(atlas.grid.branches), 0, {}
    for branch in atlas.grid.branches:
        for j in pj:
            for i in pi:
                done += 1
                if progress:
                    progress(f"paths {done}/{todo}")
                cell = atlas.cell(branch, index, i, j)
                if cell["path"] is not None:
                    found[f"{branch}/{','.join(map(str, index))}/{i},{j}"] = cell["path"]
    note = (f"paths simulated on {len(pi)} × {len(pj)} cells per branch of the first slice "
            "(hopperlab explore --serve simulates any cell's)" if paths
            else "no paths precomputed (hopperlab explore --serve simulates any cell's)")
    text = page(meta, slices=slices, paths=found, note=note)
    target = Path(out) if out is not None else atlas.directory / "explore.html"
    return write_atomic(target, text)


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>{title}</title>
<link rel="icon" href="data:,">
{plotly}
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.2em 2em; color: #222; }}
h1 {{ font-size: 1.4em; margin-bottom: 0.1em; }}
.sub {{ color: #555; margin-top: 0; }}
#sliders {{ display: flex; flex-wrap: wrap; gap: 0.4em 2em; margin: 0.4em 0; }}
.slider input {{ width: 16em; vertical-align: middle; }}
#hover {{ min-height: 1.3em; font-size: 0.9em; color: #333; }}
#maps {{ display: flex; flex-wrap: wrap; gap: 1em; }}
.map {{ flex: 1 1 520px; min-width: 420px; }}
#details {{ display: flex; flex-wrap: wrap; gap: 1em; margin-top: 1em; }}
#info {{ flex: 1 1 300px; font-size: 0.9em; line-height: 1.4; }}
#eig, #path {{ flex: 1 1 420px; min-width: 360px; }}
</style></head>
<body>
<h1>{title}</h1>
<p class="sub">{subtitle}. Hover a cell for its numbers; click it for its eigenvalues and path.</p>
<div id="sliders">
{sliders}
</div>
<div id="hover"></div>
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
const DATA = JSON.parse(document.getElementById("atlas-data").textContent);
const M = DATA.meta, SERVED = DATA.slices === null;
const NX = M.x.length, NY = M.y.length, TWO = M.labels[1] !== "";
const CONFIG = {displaylogo: false, responsive: true};
const DETAIL = {displaylogo: false, responsive: true, displayModeBar: false};
const CIRCLE = {x: [], y: []};
for (let n = 0; n <= 200; n++) { CIRCLE.x.push(Math.cos(2 * Math.PI * n / 200)); CIRCLE.y.push(Math.sin(2 * Math.PI * n / 200)); }
const SYMBOLS = ["circle-open", "x-thin-open", "square-open", "diamond-open", "triangle-up-open", "cross-thin-open"];
const TITLE = text => ({text: text, x: 0.01, xanchor: "left", font: {size: 14}});
const state = {index: M.index.slice(), slice: null, selected: null, request: 0};

function bytes(s) { const b = atob(s), a = new Uint8Array(b.length); for (let n = 0; n < b.length; n++) a[n] = b.charCodeAt(n); return a.buffer; }
function decode(S) {  // a slice's base64 arrays as typed arrays (little-endian, as written)
  const out = {index: S.index, branches: {}};
  for (const [b, d] of Object.entries(S.branches)) {
    const e = {rho: new Float32Array(bytes(d.rho)), status: new Int8Array(bytes(d.status)),
               stable: new Int8Array(bytes(d.stable)), boundaries: d.boundaries};
    if (d.eig) Object.assign(e, {eig: new Float64Array(bytes(d.eig)), eigShape: d.eig_shape,
      nPieces: new Int8Array(bytes(d.n_pieces)), leg: new Int8Array(bytes(d.piece_leg)),
      side: new Int8Array(bytes(d.piece_side)), delta2: new Float64Array(bytes(d.delta2)),
      rho64: new Float64Array(bytes(d.rho64))});
    out.branches[b] = e;
  }
  return out;
}
const key = index => index.join(",");
const cache = {};
async function getSlice(index) {
  const k = key(index);
  if (!cache[k]) {
    if (SERVED) {  // the first slice was asked for before plotly.js loaded (the page's head)
      const ask = window.firstSlice && window.firstSlice.key === k ? window.firstSlice.response : fetch("slice?index=" + k);
      const r = await ask;
      if (!r.ok) throw new Error(await r.text());
      cache[k] = decode(await r.json());
    }
    else cache[k] = decode(DATA.slices[k]);
  }
  return cache[k];
}

// a map's values as Plotly takes them: one typed array per row (views, no copies); NaN: no cell
const rows = a => Array.from({length: NY}, (_, j) => a.subarray(j * NX, (j + 1) * NX));
const mask = (status, test) => Float32Array.from(status, c => test(c) ? 1 : NaN);
function outline(stable) {  // the edges between stable and other cells (or the border)
  const xe = edges(M.x), ye = edges(TWO ? M.y : [0]), xs = [], ys = [];
  const s = (j, i) => i >= 0 && i < NX && j >= 0 && j < NY && stable[j * NX + i] === 1;
  const seg = (x0, y0, x1, y1) => { xs.push(x0, x1, null); ys.push(y0, y1, null); };
  for (let j = 0; j < NY; j++) for (let i = 0; i < NX; i++) {
    if (!s(j, i)) continue;
    if (!s(j, i - 1)) seg(xe[i], ye[j], xe[i], ye[j + 1]);
    if (!s(j, i + 1)) seg(xe[i + 1], ye[j], xe[i + 1], ye[j + 1]);
    if (!s(j - 1, i)) seg(xe[i], ye[j], xe[i + 1], ye[j]);
    if (!s(j + 1, i)) seg(xe[i], ye[j + 1], xe[i + 1], ye[j + 1]);
  }
  return [xs, ys];
}
function edges(v) {
  if (v.length === 1) { const w = Math.max(0.02 * Math.abs(v[0]), 1e-3); return [v[0] - w, v[0] + w]; }
  const mid = v.slice(1).map((u, n) => 0.5 * (u + v[n]));
  return [2 * v[0] - mid[0], ...mid, 2 * v[v.length - 1] - mid[mid.length - 1]];
}
const g = (v, n) => String(Number(v.toPrecision(n)));  // as Python's format(v, ".ng") for these values
const g6 = v => g(v, 6);
const fmt = (z, d) => Number.isFinite(z) ? z.toFixed(d) : "–";
const number = (re, im) => Math.abs(im) < 5e-7 ? fmt(re, 6) : fmt(re, 6) + (im >= 0 ? " + " : " − ") + fmt(Math.abs(im), 6) + "i";

function mapTraces(branch, d) {
  const y = TWO ? M.y : [0];
  const traces = [{type: "heatmap", name: "gaits", x: M.x, y: y, z: rows(d.rho.map(v => Math.min(v, M.top))),
    zmin: 0, zmax: M.top, colorscale: M.colorscale, hoverongaps: true,
    hovertemplate: M.labels[0] + " = %{x:.6~g}" + (TWO ? "<br>" + M.labels[1] + " = %{y:.6~g}" : "") + "<br>spectral radius %{z:.4f}<extra></extra>",
    colorbar: {title: {text: "spectral<br>radius"}, len: 0.9}}];
  const failed = c => c !== 0 && c !== M.no_gait && c !== M.not_computed;
  for (const [what, test] of [["no gait", c => c === M.no_gait], ["failed", failed], ["not computed", c => c === M.not_computed]]) {
    if (!d.status.some(test)) continue;
    const color = M.colors[what];
    if (what !== "no gait")  // no gait is the plot's background; the others are drawn over it
      traces.push({type: "heatmap", name: what, x: M.x, y: y, z: rows(mask(d.status, test)),
                   showscale: false, colorscale: [[0, color], [1, color]], hoverinfo: "skip"});
    traces.push({type: "scatter", x: [null], y: [null], mode: "markers", name: what,
                 marker: {symbol: "square", size: 12, color: color, line: {color: "#999", width: 1}}});
  }
  if (d.stable.some(v => v === 1)) {
    const [ox, oy] = outline(d.stable);
    traces.push({type: "scatter", x: ox, y: oy, mode: "lines", name: "stable cells", line: {color: "black", width: 2}, hoverinfo: "skip"});
  }
  const B = d.boundaries;
  M.kinds.forEach((kind, code) => {
    const n = B.kind.map((c, m) => c === code ? m : -1).filter(m => m >= 0);
    if (!n.length) return;
    const [symbol, color] = M.markers[kind];
    traces.push({type: "scatter", name: kind, x: n.map(m => B.p[m]), y: n.map(m => y[B.j[m]]), mode: "markers",
      marker: {symbol: symbol, color: color, size: 9, line: {color: color, width: 1.5}},
      text: n.map(m => kind + " (" + (B.block[m] >= 0 ? M.blocks[B.block[m]] : "the map") + ")<br>" + M.labels[0] + " = " + B.p[m].toPrecision(8)
        + (TWO ? "<br>" + M.labels[1] + " = " + y[B.j[m]].toPrecision(6) : "") + "<br>δ2 = " + fmt(B.delta2[m], 6) + " rad"
        + (B.eig[m] ? "<br>eigenvalue " + number(B.eig[m][0], B.eig[m][1]) : "")),
      hovertemplate: "%{text}<extra></extra>"});
  });
  if (M.design && M.design.at.every((k, n) => k < 0 || k === state.index[n]))
    traces.push({type: "scatter", x: [M.design.x], y: [M.design.y], mode: "markers", name: "model's design",
                 marker: {symbol: "star", size: 15, color: "gold", line: {color: "black", width: 1}}, hoverinfo: "skip"});
  const sel = state.selected && state.selected.branch === branch && key(state.selected.index) === key(state.index);
  traces.push({type: "scatter", x: sel ? [M.x[state.selected.i]] : [], y: sel ? [y[state.selected.j]] : [], mode: "markers", name: "selected",
               showlegend: false, marker: {symbol: "square-open", size: 16, color: "black", line: {width: 2.5}}, hoverinfo: "skip"});
  return traces;
}
function mapLayout(branch) {
  return {title: {text: branch + " branch"}, plot_bgcolor: M.colors["no gait"],
    xaxis: {title: {text: M.labels[0]}, showgrid: false, zeroline: false},
    yaxis: {title: {text: M.labels[1]}, showgrid: false, zeroline: false, showticklabels: TWO},
    margin: {l: 60, r: 20, t: 50, b: 50}, height: 440, legend: {orientation: "h", y: -0.18},
    hovermode: "closest", clickmode: "event"};
}
function statusWord(d, n) {
  const c = d.status[n];
  return c === 0 ? (d.stable[n] ? "stable" : "unstable") : M.status_words[String(c)];
}

async function draw(index) {
  const request = ++state.request;
  const S = await getSlice(index);
  if (request !== state.request) return;  // a later slider move won
  state.index = index.slice();
  state.slice = S;
  M.later.forEach((a, n) => { document.getElementById("value-" + a.name).textContent = a.text[index[n]]; });
  for (const b of M.branches) {
    const gd = document.getElementById("map-" + b);
    const first = !gd.data;
    await Plotly.react(gd, mapTraces(b, S.branches[b]), mapLayout(b), CONFIG);
    if (first) listen(b, gd);
  }
  if (state.drawnAt === undefined) state.drawnAt = performance.now();  // the page's opening time
  document.body.dataset.slice = key(index);
}

function listen(b, gd) {
  gd.on("plotly_click", ev => {  // the cell under the pointer (a marker near it takes the event)
    const L = gd._fullLayout, r = gd.getBoundingClientRect();
    const x = L.xaxis.p2l(ev.event.clientX - r.left - L._size.l);
    const y = L.yaxis.p2l(ev.event.clientY - r.top - L._size.t);
    show(b, TWO ? nearest(M.y, y) : 0, nearest(M.x, x)).catch(e => {
      document.getElementById("info").textContent = "error: " + e.message;
      document.body.dataset.cell = "error";
    });
  });
  gd.on("plotly_hover", ev => {
    const pt = ev.points[0];
    if (pt.data.name !== "gaits") return;
    const [j, i] = Array.isArray(pt.pointNumber) ? pt.pointNumber : [0, pt.pointNumber];
    const d = state.slice.branches[b], n = j * NX + i;
    document.getElementById("hover").textContent = b + " branch: " + M.labels[0] + " = " + g6(M.x[i])
      + (TWO ? ", " + M.labels[1] + " = " + g6(M.y[j]) : "") + ", status: " + statusWord(d, n)
      + (d.status[n] === 0 ? ", spectral radius " + fmt(d.rho[n], 4) : "");  // float32: 4 places
  });
}

function nearest(values, v) {
  let k = 0;
  values.forEach((u, n) => { if (Math.abs(u - v) < Math.abs(values[k] - v)) k = n; });
  return k;
}

async function getCell(branch, j, i) {
  if (SERVED) {
    const r = await fetch(`cell?branch=${encodeURIComponent(branch)}&index=${key(state.index)}&i=${i}&j=${j}`);
    if (!r.ok) throw new Error(await r.text());
    return r.json();
  }
  const d = state.slice.branches[branch], n = j * NX + i, ok = d.status[n] === 0;
  const [P, K] = d.eigShape, lines = [M.labels[0] + " = " + g6(M.x[i])];
  if (TWO) lines.push(M.labels[1] + " = " + g6(M.y[j]));
  M.later.forEach((a, m) => lines.push(a.text[state.index[m]]));
  const pieces = [];
  if (ok) {
    lines.push("δ2 = " + fmt(d.delta2[n], 6) + " rad", "spectral radius = " + fmt(d.rho64[n], 6));
    for (let p = 0; p < d.nPieces[n]; p++) {
      const eig = [];
      for (let m = 0; m < K; m++) {
        const o = ((n * P + p) * K + m) * 2;
        if (Number.isFinite(d.eig[o])) eig.push([d.eig[o], d.eig[o + 1]]);
      }
      const leg = d.leg[n * P + p], side = d.side[n * P + p];
      pieces.push({name: leg < 0 ? "the map" : "leg " + leg + (side ? ", side " + (side > 0 ? "+" : "") + side : ""), eig: eig});
    }
  }
  lines.push("status: " + statusWord(d, n));
  return {branch: branch, i: i, j: j, index: state.index, status: d.status[n], word: statusWord(d, n), lines: lines,
          pieces: pieces, path: (DATA.paths || {})[branch + "/" + key(state.index) + "/" + i + "," + j] || null};
}

async function show(branch, j, i) {
  state.selected = {branch: branch, i: i, j: j, index: state.index.slice()};
  for (const b of M.branches) {  // the selected cell, on its own map only
    const gd = document.getElementById("map-" + b);
    const k = gd.data.findIndex(t => t.name === "selected");
    Plotly.restyle(gd, {x: [b === branch ? [M.x[i]] : []], y: [b === branch ? [TWO ? M.y[j] : 0] : []]}, [k]);
  }
  document.getElementById("info").innerHTML = "<b>" + branch + " branch</b><br>computing…";
  const C = await getCell(branch, j, i);
  if (state.selected.i !== i || state.selected.j !== j || state.selected.branch !== branch) return;
  document.getElementById("info").innerHTML = "<b>" + branch + " branch</b><br>" + C.lines.concat(
    C.pieces.map(p => p.name + ": " + p.eig.map(z => number(z[0], z[1])).join(", "))).join("<br>");
  const traces = [{x: CIRCLE.x, y: CIRCLE.y, mode: "lines", name: "unit circle",
                   line: {color: "#888", dash: "dot"}, hoverinfo: "skip"}];
  C.pieces.forEach((piece, n) => traces.push({
    x: piece.eig.map(z => z[0]), y: piece.eig.map(z => z[1]), mode: "markers", name: piece.name,
    marker: {size: 13, symbol: SYMBOLS[n % SYMBOLS.length], line: {width: 2}},
    hovertemplate: "λ = %{x:.6f} %{y:+.6f}i<extra>%{fullData.name}</extra>"}));
  const title = C.pieces.length ? "eigenvalues" : C.word + ": no eigenvalues";
  await Plotly.react("eig", traces, {title: TITLE(title), height: 400,
    xaxis: {title: {text: "Re λ"}, zeroline: true}, yaxis: {title: {text: "Im λ"}, scaleanchor: "x", scaleratio: 1},
    margin: {l: 55, r: 10, t: 45, b: 45}, legend: {orientation: "h", y: -0.2}}, DETAIL);
  const p = C.path;
  if (!p) {
    Plotly.purge("path");
    document.getElementById("path").textContent = C.status !== 0 ? "No path: " + C.word + "."
      : SERVED ? "The path of this gait could not be simulated."
      : "No path stored for this cell: hopperlab explore --serve simulates any cell's.";
    document.body.dataset.cell = branch + "/" + i + "," + j;
    return;
  }
  document.getElementById("path").textContent = "";
  const at = M.labels[0] + " = " + g(M.x[i], 4) + (TWO ? ", " + M.labels[1] + " = " + g(M.y[j], 4) : "")
    + M.later.map((a, m) => ", " + a.text[C.index[m]]).join("");
  const line = (part, color, name, axes, c) => ({x: part[1], y: part[c], mode: "lines", name: name,
    line: {color: color, width: 2}, xaxis: axes[0], yaxis: axes[1], showlegend: c === 0, legendgroup: name, hoverinfo: "skip"});
  await Plotly.react("path", [
    line(p.stance, "black", "stance", ["x", "y"], 0), line(p.flight, "#999", "flight", ["x", "y"], 0),
    {x: p.feet[1], y: p.feet[0], mode: "markers", name: "feet", marker: {symbol: "triangle-up", color: "#6a3d9a", size: 9}, xaxis: "x", yaxis: "y", hoverinfo: "skip"},
    line(p.stance, "black", "stance", ["x2", "y2"], 2), line(p.flight, "#999", "flight", ["x2", "y2"], 2)],
    {title: TITLE("path over " + M.strides + " strides at " + at), height: 400, showlegend: true,
     xaxis: {anchor: "y", domain: [0, 1], showticklabels: false}, yaxis: {domain: [0.58, 1], title: {text: "x (lateral)"}, scaleanchor: "x"},
     xaxis2: {anchor: "y2", domain: [0, 1], matches: "x", title: {text: "y (forward)"}}, yaxis2: {domain: [0, 0.46], title: {text: "z"}, scaleanchor: "x2"},
     margin: {l: 60, r: 10, t: 45, b: 45}, legend: {orientation: "h", y: -0.25}}, DETAIL);
  document.body.dataset.cell = branch + "/" + i + "," + j;
}

M.later.forEach((a, n) => {
  document.getElementById("slider-" + a.name).addEventListener("input", ev => {
    const index = state.index.slice();
    index[n] = Number(ev.target.value);
    draw(index).catch(e => { document.getElementById("hover").textContent = "error: " + e.message; });
  });
});
draw(state.index).catch(e => { document.getElementById("hover").textContent = "error: " + e.message; });
window.hopperlab = {meta: M, state: state, show: show, draw: draw};
"""
