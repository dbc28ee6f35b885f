"""The picture of a viability kernel, the gait marked. In the plane: over the apex state and
the angle of attack, the pairs that fall, those that do not but leave the kernel, and the
viable ones, with the kernel itself beside the state axis. In three dimensions: the kernel
over the touchdown state (δ1, δ2) at the hopper's own touchdown angle, and over the apex
state (ψ, s), shaded by the share of the actions that keep each state viable."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .pictures import save  # the one atomic writer of figures


def viability_figure(v, path, gait=None) -> Path:
    """Write the kernel ``v`` (``analysis.viability.Viability``) to ``path`` (PNG), the
    hopper's own gait marked: ``gait`` = (s, α) in the plane, (δ1, δ2) in three dimensions
    (its touchdown state at speed 1, the kernel's energy)."""
    from .style import house

    with house():
        if v.headings is not None:
            return _spatial_figure(v, path, gait)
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


def _spatial_figure(v, path, gait) -> Path:
    import matplotlib.pyplot as plt

    from .style import TWO_COLUMNS

    fig, (left, right) = plt.subplots(1, 2, figsize=(TWO_COLUMNS, 0.42 * TWO_COLUMNS),
                                      layout="constrained")
    share = np.where(v.viable, v.action_measure, np.nan)  # (s, ψ)
    psi = np.degrees(v.headings)
    d2 = v.touchdown_angle()
    reach = np.isfinite(d2)  # apexes above the model's own touchdown height
    from matplotlib.colors import ListedColormap

    # the least share still a visible blue, apart from the grey of the states not viable
    cmap = ListedColormap(plt.get_cmap("Blues")(np.linspace(0.15, 1.0, 256))).with_extremes(
        bad="0.85")
    top = max(float(np.nanmax(share)) if np.isfinite(share).any() else 1.0, 1e-3)
    if reach.sum() >= 2:
        left.pcolormesh(psi, np.degrees(d2[reach]), share[reach], shading="nearest",
                               cmap=cmap, vmin=0.0, vmax=top)
    mesh = right.pcolormesh(psi, v.states, share, shading="nearest", cmap=cmap, vmin=0.0, vmax=top)
    if reach.any():  # the apex state of a flight whose apex is at touchdown height
        right.axhline(v.model.g * math.sin(v.model.beta2) / v.energy, color="0.3", lw=0.6,
                      ls=":")
    if gait is not None:
        d1, delta2 = gait
        s = v.apex_state((1.0, d1, delta2))  # the gait's touchdown at speed 1
        for ax, at in ((left, math.degrees(delta2)), (right, s)):
            ax.plot(math.degrees(d1), at, "*", color="#d55e00", markersize=9, label="the gait")
        left.legend(frameon=False, fontsize="small", loc="upper left")
    left.set_xlabel(r"$\delta_1$ (°)")
    left.set_ylabel(rf"$\delta_2$ (°) at touchdown, "
                    rf"$\beta_2$ = {math.degrees(v.model.beta2):.0f}°")
    right.set_xlabel(r"heading at the apex $\psi$ (°)")
    right.set_ylabel(r"apex state $s = \tilde g\, y / e$")
    right.set_title(f"dotted: the touchdown height; viable: {v.measure:.0%} of the states",
                    fontsize="small")
    left.set_title("the kernel at the touchdown state (grey: not viable)", fontsize="small")
    fig.colorbar(mesh, ax=right, label="share of the actions that stay viable")
    return save(fig, Path(path))
