"""The picture of a design: ρ over two free parameters, the stability boundary ρ = 1, the
local searches' paths and the optimum."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

from .pictures import save  # the one atomic writer of figures


def _axis(name: str, unit: str):
    """Angles in degrees on the axes (the data stay in rad)."""
    from .atlas_figure import SYMBOLS

    label = SYMBOLS.get(name, name)
    if unit == "rad" and name.startswith("beta"):
        return math.degrees(1.0), f"{label} (°)"
    return 1.0, f"{label} ({unit})" if unit not in ("1", "") else label


def design_figure(result, land, path) -> Path:
    """Write the landscape ``land`` of ``result`` with its path to ``path`` (PNG)."""
    from .style import house

    with house():
        return _design_figure(result, land, path)


def _design_figure(result, land, path) -> Path:
    import matplotlib.pyplot as plt

    fx, lx = _axis(land.names[0], land.units[0])
    fy, ly = _axis(land.names[1], land.units[1])
    X, Y = np.meshgrid(land.x * fx, land.y * fy)
    from .style import ONE_COLUMN

    fig, ax = plt.subplots(figsize=(1.4 * ONE_COLUMN, 1.25 * ONE_COLUMN), layout="constrained")
    rho = np.ma.masked_invalid(land.rho)
    top = float(np.nanmax(land.rho)) if np.isfinite(land.rho).any() else 2.0
    ceiling = min(top, 1.5)  # the stable region and its edge get the colours
    low = float(np.nanmin(land.rho)) if np.isfinite(land.rho).any() else 0.0
    levels = np.linspace(low, max(ceiling, low + 1e-3), 21)
    cs = ax.contourf(X, Y, np.minimum(rho, ceiling), levels=levels, cmap="viridis",
                     extend="max" if top > ceiling else "neither")
    if np.nanmin(land.rho) < 1.0 < np.nanmax(land.rho):
        ax.contour(X, Y, rho, levels=[1.0], colors="w", linewidths=1.2)
    ax.set_facecolor("0.85")  # no gait on the branch
    bar = fig.colorbar(cs, ax=ax)
    bar.set_label(r"spectral radius $\rho$")
    names = list(land.names)
    by_start: dict[int, list] = {}
    for row in result.path:
        by_start.setdefault(row["start"], []).append(row)
    for rows in by_start.values():
        px = [r[names[0]] * fx for r in rows]
        py = [r[names[1]] * fy for r in rows]
        ax.plot(px, py, "-", color="w", lw=0.8, alpha=0.9)
        ax.plot(px[0], py[0], "o", ms=4, mfc="none", mec="w")
    ax.plot(result.values[names[0]] * fx, result.values[names[1]] * fy, "*", ms=13,
            mfc="#e8a33d", mec="k", label=f"optimum, ρ = {result.spectral_radius:.4f}")
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 5, 10]))
    step = next(d for d in (0.05, 0.1, 0.2, 0.5, 1.0) if (levels[-1] - levels[0]) / d <= 8)
    # matplotlib's stubs want a Sequence; set_ticks takes any array
    bar.set_ticks(cast("Sequence[float]", np.arange(math.ceil(levels[0] / step) * step,
                                                  levels[-1] + 1e-9, step)))
    ax.set_xlabel(lx)
    ax.set_ylabel(ly)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="0.3", lw=1.2, label="ρ = 1: the stability boundary"),
                Line2D([], [], color="0.3", lw=0.8, marker="o", mfc="none", ms=4,
                       label="local searches, from their starts"),
                Patch(facecolor="0.85", label=f"no {result.branch} gait")]
    fig.legend(handles=handles, loc="outside lower center", ncols=2)
    return save(fig, path)
