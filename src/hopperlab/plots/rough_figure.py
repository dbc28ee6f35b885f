"""The picture of running on rough ground: strides to a fall against the ground's roughness,
on log scales, from the mesh (with its discretisation error) and from Monte Carlo (with its
95 % interval), one colour per gait."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .pictures import save  # the one atomic writer of figures


def rough_figure(results: dict, path) -> Path:
    """Write ``results`` = {label: [(FirstPassage or None, Runs or None), ...]} (one pair per
    σ) to ``path`` (PNG)."""
    from .style import house

    with house():
        return _rough_figure(results, path)


def _rough_figure(results, path) -> Path:
    import matplotlib.pyplot as plt

    from .style import ONE_COLUMN

    fig, ax = plt.subplots(figsize=(1.3 * ONE_COLUMN, ONE_COLUMN), layout="constrained")
    for i, (label, pairs) in enumerate(results.items()):
        colour = f"C{i}"
        mesh = [(fp.sigma, fp.strides, fp.error) for fp, _ in pairs if fp is not None]
        if mesh:
            s, e, err = map(np.asarray, zip(*mesh))
            ax.plot(s, e, "-", color=colour, label=f"{label}: mesh")
            ax.fill_between(s, np.maximum(e - err, 1e-3), e + err, color=colour, alpha=0.25,
                            linewidth=0)
        runs = [(r.sigma, r.mean, r.half_width) for _, r in pairs if r is not None]
        if runs:
            s, m, hw = map(np.asarray, zip(*runs))
            ax.errorbar(s, m, yerr=hw, fmt="o", color=colour, markerfacecolor="white",
                        capsize=2, label=f"{label}: Monte Carlo")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"ground roughness $\sigma$ ($L_0$)")
    ax.set_ylabel("strides to a fall, from the gait")
    ax.legend(frameon=False, fontsize="small")
    return save(fig, Path(path))
