"""The picture of a viability kernel: over the apex state and the angle of attack, the pairs
that fall, those that do not but leave the kernel, and the viable ones; the kernel itself
beside the state axis, and the gait marked."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .pictures import save  # the one atomic writer of figures


def viability_figure(v, path, gait=None) -> Path:
    """Write the kernel ``v`` (``analysis.viability.Viability``) to ``path`` (PNG); ``gait``
    = (s, α) of the hopper's own gait, marked."""
    from .style import house

    with house():
        return _viability_figure(v, path, gait)


def _viability_figure(v, path, gait) -> Path:
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    from .style import ONE_COLUMN

    fig, ax = plt.subplots(figsize=(1.4 * ONE_COLUMN, ONE_COLUMN), layout="constrained")
    code = np.where(v.falls, 0, np.where(v.viable_pairs, 2, 1))
    a = np.degrees(v.actions)
    da, ds = (a[1] - a[0]) / 2 if a.size > 1 else 0.5, (v.states[1] - v.states[0]) / 2
    cmap = ListedColormap(["0.85", "#9ecae1", "#08519c"])
    ax.imshow(code, origin="lower", aspect="auto", cmap=cmap, vmin=0, vmax=2,
              extent=(a[0] - da, a[-1] + da, v.states[0] - ds, v.states[-1] + ds),
              interpolation="nearest")
    edge = a[-1] + 3 * da
    ax.scatter(np.full(int(v.viable.sum()), edge), v.states[v.viable], s=2, color="#08519c",
               clip_on=False, marker="s")
    if gait is not None:
        ax.plot(math.degrees(gait[1]), gait[0], "*", color="#d55e00", markersize=9,
                label="the gait")
        ax.legend(frameon=False, fontsize="small", loc="upper left")
    ax.set_xlabel(r"angle of attack $\alpha = 90° - \beta_2$ (°)")
    ax.set_ylabel(r"apex state $s = \tilde g\, y / e$")
    ax.set_title(f"viable: {v.measure:.0%} of the states (right edge); dark: viable pairs",
                 fontsize="small")
    return save(fig, Path(path))
