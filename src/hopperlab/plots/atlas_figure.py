"""Pictures of atlases: the spectral radius over the first two axes, the stable region
outlined, the rows' exact boundary points on top (matplotlib)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from ..atlases.grid import KINDS, NO_GAIT
from .figures import save
from .style import TWO_COLUMNS, house

MARKERS = {"fold": ("^", "k"), "+1": ("o", "#1b7837"), "flip": ("s", "#762a83"),
           "torus": ("D", "#e08214"), "piece": ("|", "0.2"), "edge": ("x", "0.1")}
NO_GAIT_COLOR, FAILED_COLOR = "0.86", "0.45"
MAX_FACETS = 4


SYMBOLS = {"k": r"leg stiffness $\tilde k$", "g": r"gravity $\tilde g$",
           "beta1": r"$\beta_1$", "beta2": r"touchdown angle $\beta_2$",
           "kappa_h": r"hip stiffness $\tilde\kappa_h$", "placement_gain": "placement gain $G$",
           "D": "foot offset $D$"}


def shown(ds, name, symbols: bool = False):
    """Axis values as drawn (angles in degrees) and the axis label: the parameter's name, or
    with ``symbols`` its symbol in matplotlib's mathtext (a figure; the explorer's page shows
    plain names), and its unit."""
    v = np.asarray(ds[name].values, dtype=float)
    units = ds[name].attrs.get("units", "")
    label = SYMBOLS.get(name, name) if symbols else name
    if units == "rad":
        return np.degrees(v), f"{label} (°)" if symbols else f"{label} (deg)"
    return v, label if units in ("", "1") else f"{label} ({units})"


def edges(v):
    """Cell edges around the values (one value gets a cell of its own)."""
    v = np.asarray(v, dtype=float)
    if v.size == 1:
        w = max(0.02 * abs(v[0]), 1e-3)
        return np.array([v[0] - w, v[0] + w])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _radius_norm(rho):
    top = np.nanmax(rho) if np.any(np.isfinite(rho)) else 2.0
    return TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=float(np.clip(top, 1.5, 4.0)))


def panel(ax, ds, branch: str, design: dict | None = None, sel: dict | None = None,
          norm=None, title: str | None = None):
    """One branch of a two-axis atlas (``sel`` fixes the later axes): the spectral radius
    as colour, no gait light grey, failures dark grey, the stable region outlined in black,
    the exact boundary points of every row as markers, the design point as a star."""
    names = [d for d in ds.status.dims if d not in ("branch",)]
    a0, a1 = names[0], names[1]
    sub = ds.sel(branch=branch, **(sel or {}))
    x, xl = shown(ds, a0, symbols=True)
    y, yl = shown(ds, a1, symbols=True)
    rho = sub.spectral_radius.transpose(a1, a0).values
    status = sub.status.transpose(a1, a0).values
    stable = sub.stable.transpose(a1, a0).values
    norm = norm or _radius_norm(rho)
    ax.set_facecolor(NO_GAIT_COLOR)
    xe, ye = edges(x), edges(y)
    mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(rho), cmap="RdBu_r", norm=norm,
                         shading="flat", rasterized=True)
    failed = (status != 0) & (status != NO_GAIT) & (status >= 0)
    if failed.any():
        ax.pcolormesh(xe, ye, np.ma.masked_where(~failed, np.ones_like(rho)),
                      cmap=matplotlib.colors.ListedColormap([FAILED_COLOR]), shading="flat",
                      rasterized=True)
    if stable.any() and not stable.all() and len(x) > 1 and len(y) > 1:
        ax.contour(x, y, stable.astype(float), levels=[0.5], colors="k", linewidths=1.2)
    kinds = sub.boundary_kind.values  # (a1, slot)
    ps = sub.boundary_p.values
    if ds[a0].attrs.get("units") == "rad":
        ps = np.degrees(ps)
    for code, kind in enumerate(KINDS):
        rows, slots = np.nonzero(kinds == code)
        if rows.size:
            m, c = MARKERS[kind]
            ax.scatter(ps[rows, slots], y[rows], marker=m, s=14, c=c, lw=0.9, zorder=3)
    at_design = all(abs(float(v) - design[k]) <= 1e-9 * max(1.0, abs(design[k]))
                    for k, v in (sel or {}).items() if design and k in design)
    if design and a0 in design and a1 in design and at_design:
        dx, dy = design[a0], design[a1]
        if ds[a0].attrs.get("units") == "rad":
            dx = math.degrees(dx)
        if ds[a1].attrs.get("units") == "rad":
            dy = math.degrees(dy)
        if min(x) <= dx <= max(x) and min(y) <= dy <= max(y):
            ax.plot(dx, dy, marker="*", ms=13, mfc="gold", mec="k", zorder=4, ls="none")
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):  # ticks at round values (65°, not 62.5°)
        axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 5, 10]))
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(title or branch, fontsize=plt.rcParams["axes.titlesize"])
    return mesh


def legend_handles(design: bool = True):
    h = [Patch(fc=NO_GAIT_COLOR, ec="0.5", label="no gait"),
         Patch(fc=FAILED_COLOR, ec="0.5", label="failed"),
         Line2D([], [], color="k", lw=1.2, label="stable region (grid)")]
    h += [Line2D([], [], marker=MARKERS[k][0], color=MARKERS[k][1], ls="none",
                 label={"fold": "fold (exact)", "+1": "+1 crossing", "flip": "flip (−1)",
                        "torus": "complex pair on |λ| = 1", "piece": "piece ends",
                        "edge": "strides start to fail"}[k]) for k in KINDS]
    if design:
        h.append(Line2D([], [], marker="*", ms=11, mfc="gold", mec="k", ls="none",
                        label="design point"))
    return h


def atlas_figure(ds, out: Path, design: dict | None = None, stem: str = "atlas",
                 dpi: int = 150) -> list[Path]:
    """``out/atlas.png`` and ``.svg``: per branch a panel; a third axis becomes facets (up to
    four of its values, evenly chosen); later axes are shown at their first value."""
    names = [d for d in ds.status.dims if d != "branch"]
    branches = list(ds.branch.values)
    if len(names) == 1:
        return _line_figure(ds, out, names[0], stem, dpi)
    later = {n: ds[n].values[0] for n in names[3:]}
    facets: list[dict] = [{}]
    if len(names) >= 3:
        vals = ds[names[2]].values
        pick = np.unique(np.linspace(0, len(vals) - 1, min(MAX_FACETS, len(vals))).round().astype(int))
        facets = [{names[2]: vals[i]} for i in pick]
    rows, cols = len(branches), len(facets)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols + 2.4, 3.6 * rows), squeeze=False,
                             constrained_layout=True)
    norm = _radius_norm(ds.spectral_radius.values)
    mesh = None
    for i, b in enumerate(branches):
        for j, f in enumerate(facets):
            extra = ", ".join(f"{k} = {_fmt(ds, k, v)}" for k, v in {**f, **later}.items())
            mesh = panel(axes[i, j], ds, b, design, {**f, **later}, norm,
                         f"{b} branch" + (f", {extra}" if extra else ""))
    assert mesh is not None  # subplots took rows, cols >= 1: the loop drew a panel
    fig.colorbar(mesh, ax=axes, shrink=0.8, label="spectral radius (largest |λ| over pieces)")
    fig.legend(handles=legend_handles(bool(design)), loc="outside lower center",
               ncol=4, fontsize=8, frameon=False)
    fig.suptitle(ds.attrs.get("title", "stability atlas"))
    return save(fig, out, stem, dpi)


def _fmt(ds, name, v):
    if ds[name].attrs.get("units") == "rad":
        return f"{math.degrees(float(v)):.4g}°"
    return f"{float(v):.4g}"


def _line_figure(ds, out, name, stem, dpi):
    x, xl = shown(ds, name, symbols=True)
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for b, ls in zip(ds.branch.values, ("-", "--")):
        sub = ds.sel(branch=b)
        ax.plot(x, sub.spectral_radius.values, ls=ls, color="k", marker="o" if x.size < 30 else None,
                ms=3, label=f"{b} branch")
        ps = sub.boundary_p.values
        ps = np.degrees(ps) if ds[name].attrs.get("units") == "rad" else ps
        for code, kind in enumerate(KINDS):
            for p in ps[sub.boundary_kind.values == code]:
                ax.axvline(p, color=MARKERS[kind][1], lw=0.8, ls=":")
    ax.axhline(1.0, color="0.4", lw=0.8)
    e = edges(x)
    ax.set_xlim(e[0], e[-1])
    ax.set_xlabel(xl)
    ax.set_ylabel("spectral radius")
    ax.legend(fontsize=8)
    ax.set_title(ds.attrs.get("title", "stability atlas"))
    return save(fig, out, stem, dpi)


def figure5(atlases: dict, out: Path, dpi: int = 150) -> list[Path]:
    """fig5: the four hoppers (columns) on both branches (rows) over (k, β2), one colour
    scale, the paper's design point (k = 10, β2 = 72°) starred."""
    with house():
        return _figure5(atlases, out, dpi)


def _figure5(atlases, out, dpi):
    names = list(atlases)
    fig, axes = plt.subplots(2, len(names), figsize=(TWO_COLUMNS, 4.4),
                             squeeze=False, constrained_layout=True, sharex=True, sharey=True)
    norm = TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=3.0)
    design = {"k": 10.0, "beta2": 2 * math.pi / 5}
    mesh = None
    for j, name in enumerate(names):
        for i, b in enumerate(("lower", "upper")):
            mesh = panel(axes[i, j], atlases[name], b, design, None, norm, f"{name}, {b} branch")
            if j:
                axes[i, j].set_ylabel("")
            if i == 0:
                axes[i, j].set_xlabel("")
    fig.colorbar(mesh, ax=axes, shrink=0.7, extend="max",
                 label=r"spectral radius $\rho$ (largest |λ| over the pieces)")
    fig.legend(handles=legend_handles(), loc="outside lower center", ncol=5, frameon=False)
    return save(fig, out, "fig5", dpi)
