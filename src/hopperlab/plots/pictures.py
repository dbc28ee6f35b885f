"""Pictures of simulations, forces, eigenvalues, basins and gains (matplotlib, at the edge), in
the house style (``style``): journal sizes, symbols and units on the axes, no titles."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..maps.simulate import Simulation
from ..util.atomic import atomic_path
from .style import (BLACK, BLUE, GREEN, ONE_COLUMN, ORANGE, PURPLE, SKY, TWO_COLUMNS, VERMILLION,
                    house, letter)

LEG_COLORS = [BLUE, VERMILLION, GREEN, ORANGE, SKY, PURPLE]  # the house's, black kept for paths
NEVER = "0.55"  # a basin's kicks that neither recover nor fail within its strides


def save(fig, path: Path, dpi: int | None = None) -> Path:
    """Write the figure whole or not at all (``util.atomic``), at the style's 300 dpi unless
    ``dpi`` says otherwise."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi if dpi is not None else 300)
    finally:
        plt.close(fig)
    return Path(path)


WINDOW = 1.5  # the animation shows the path this far ahead of and behind the hopper


def frame_3d(ax, points, *, min_span=(1.2, 1.2, 1.2), elev=22.0, azim=-58.0,
             zoom: float = 1.3) -> None:
    """Equal data aspect for a 3D path: each axis spans its data (feet and path, the ground
    z = 0 included), at least ``min_span``, and the box has those spans' proportions, so a
    leg looks as long lying as standing; at most four ticks per axis, and one on a short
    side, so that labels do not run together; a camera from the front and the side, where
    the legs' splay shows."""
    from matplotlib.ticker import FixedLocator, MaxNLocator

    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    lo = np.minimum(p.min(axis=0), [np.inf, np.inf, 0.0])
    hi = p.max(axis=0)
    mid, span = 0.5 * (lo + hi), np.maximum(hi - lo, min_span) * 1.08
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(max(0.0, mid[2] - span[2] / 2), max(0.0, mid[2] - span[2] / 2) + span[2])
    ax.set_box_aspect(tuple(span), zoom=zoom)
    for i, (axis, m, w) in enumerate(zip((ax.xaxis, ax.yaxis, ax.zaxis), mid, span)):
        if i < 2 and w < 0.25 * span.max():  # a short side on the ground, foreshortened:
            d = next((d for d in (1.0, 0.5, 0.2, 0.1) if d <= 0.5 * w), 0.05)  # one tick
            axis.set_major_locator(FixedLocator([round(round(float(m) / d) * d, 2)]))
            axis.labelpad = 2  # (the box has equal aspect: the long sides give the scale),
        else:  # or two labels would run together
            axis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
            axis.labelpad = 12
    ax.view_init(elev=elev, azim=azim)


def _legs_at(ax, sim: Simulation, idx, color, alpha=0.8):
    """The legs from their feet to the mass at sample ``idx``."""
    k = sim.stride[idx]
    for foot in sim.feet[k]:
        ax.plot([foot[0], sim.position[idx, 0]], [foot[1], sim.position[idx, 1]],
                [foot[2], sim.position[idx, 2]], color=color, lw=1.0, alpha=alpha)


def _force_unit(model) -> tuple[float, str]:
    """Forces in body weights where the hopper has gravity (F / (m g) = F̃ / g̃), else in
    the model's unit m v0² / L0."""
    g = float(model.g)
    return (g, "body weights") if g > 0 else (1.0, "m v₀²/L₀")


def trajectory(sim: Simulation, path: Path, strides: int = 5) -> Path:
    """The path in 3D over the first ``strides`` strides, stance in black and flight in grey,
    feet as triangles, legs drawn at every touchdown (blue) and liftoff (vermillion)."""
    with house():
        fig = plt.figure(figsize=(TWO_COLUMNS, 3.2))
        ax = fig.add_subplot(projection="3d")
        shown = sim.stride < strides
        st = sim.stance & shown
        for mask, color, lab in ((st, BLACK, "stance"), (~sim.stance & shown, "0.6", "flight")):
            p = np.where(mask[:, None], sim.position, np.nan)
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, label=lab)
        for k in range(min(strides, len(sim.feet))):
            ax.scatter(sim.feet[k, :, 0], sim.feet[k, :, 1], sim.feet[k, :, 2], marker="^",
                       s=12, color=PURPLE)
            idx = np.nonzero(sim.stride == k)[0]
            stance_idx = idx[sim.stance[idx]]
            _legs_at(ax, sim, stance_idx[0], BLUE)
            _legs_at(ax, sim, stance_idx[-1], VERMILLION)
        ax.set_xlabel("x, lateral (L₀)")
        ax.set_ylabel("y, forward (L₀)")
        ax.set_zlabel("z (L₀)")
        frame_3d(ax, np.vstack([sim.position[shown], sim.feet[:strides].reshape(-1, 3)]),
                 zoom=1.35)
        ax.plot([], [], color=BLUE, label="legs at touchdown")
        ax.plot([], [], color=VERMILLION, label="legs at liftoff")
        ax.scatter([], [], marker="^", s=12, color=PURPLE, label="feet")
        fig.legend(loc="upper left", bbox_to_anchor=(0.01, 0.99), ncol=5)
        fig.subplots_adjust(left=0.0, right=0.97, bottom=0.1, top=0.93)
        return save(fig, path)


def forces(sim: Simulation, path: Path, stride: int = 0) -> Path:
    """(a) each leg's axial force (positive: pushing the mass away from its foot, solid) and
    its lateral part (dotted), (b) the net ground-reaction force, over one stance."""
    idx = np.nonzero((sim.stride == stride) & sim.stance)[0]
    t = sim.t[idx] - sim.t[idx[0]]
    F = sim.leg_forces[idx]
    q = sim.position[idx, None, :] - sim.feet[stride][None]
    axial = np.sum(F * q, axis=2) / np.linalg.norm(q, axis=2)
    scale, unit = _force_unit(sim.model)
    with house():
        fig, (a, b) = plt.subplots(1, 2, figsize=(TWO_COLUMNS, 2.6))
        for i in range(F.shape[1]):
            color = LEG_COLORS[i % len(LEG_COLORS)]
            a.plot(t, axial[:, i] / scale, color=color, label=f"leg {i}")
            a.plot(t, F[:, i, 0] / scale, color=color, ls=":", lw=0.9)
        a.plot([], [], color="0.4", ls=":", lw=0.9, label="lateral part")
        a.axhline(0, color="0.6", lw=0.6)
        a.set_xlabel("t since touchdown (L₀/v₀)")
        a.set_ylabel(f"F along the leg ({unit})")
        a.legend(loc="center left", bbox_to_anchor=(1.0, 0.5))
        letter(a, "(a)")
        net = F.sum(axis=1) / scale
        for j, name in enumerate("xyz"):
            b.plot(t, net[:, j], label=f"$F_{name}$")
        b.axhline(0, color="0.6", lw=0.6)
        b.set_xlabel("t since touchdown (L₀/v₀)")
        b.set_ylabel(f"net ground reaction ({unit})")
        b.legend(loc="center left", bbox_to_anchor=(1.0, 0.5))
        letter(b, "(b)")
        fig.tight_layout()
        return save(fig, path)


def eigenvalues(gaits, path: Path) -> Path:
    """Every piece's eigenvalues of each gait in the complex plane, with the unit circle."""
    with house():
        fig, ax = plt.subplots(figsize=(ONE_COLUMN, ONE_COLUMN + 0.5))
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
        lim = 1.2
        for j, (label, g) in enumerate(gaits):
            lam = np.concatenate([p.eigenvalues for p in g.stability])
            ax.plot(lam.real, lam.imag, "o", mfc="none", color=LEG_COLORS[j % len(LEG_COLORS)],
                    label=f"{label} (ρ = {g.spectral_radius:.3f})")
            lim = max(lim, 1.1 * np.max(np.abs(lam)))
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.axhline(0, color="0.85", lw=0.5)
        ax.axvline(0, color="0.85", lw=0.5)
        ax.set_xlabel("Re λ")
        ax.set_ylabel("Im λ")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18))
        fig.tight_layout()
        return save(fig, path)


def response(resp, path: Path) -> Path:
    """Distance to the gait stride by stride, against the spectral radius' slope."""
    from matplotlib.ticker import MaxNLocator

    with house():
        fig, ax = plt.subplots(figsize=(ONE_COLUMN, 2.6))
        n = np.arange(len(resp.distance))
        ax.semilogy(n, np.maximum(resp.distance, 1e-16), "o-", color=BLACK, ms=2.5,
                    label=f"simulation ({resp.contraction:.4f} per stride)")
        ax.semilogy(n, resp.distance[0] * resp.spectral_radius ** n, "--", color=VERMILLION,
                    label=f"ρⁿ, ρ = {resp.spectral_radius:.4f}")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # strides are whole
        ax.set_xlabel("stride n")
        ax.set_ylabel("|xₙ − x*| (max norm)")
        ax.legend(loc="lower left")
        fig.tight_layout()
        return save(fig, path)


def basin(b, path: Path) -> Path:
    """Strides to recover over the grid of perturbations; failures and non-recovery marked."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    with house():
        fig, ax = plt.subplots(figsize=(ONE_COLUMN + 0.6, 3.2))
        data = np.where(b.strides > 0, b.strides, np.nan).astype(float)
        m = ax.pcolormesh(b.d1, b.d2, data, shading="nearest", cmap="viridis")
        for code, color in ((-1, VERMILLION), (0, NEVER)):  # fails; not back in time
            ax.pcolormesh(b.d1, b.d2, np.where(b.strides == code, 1.0, np.nan),
                          shading="nearest", cmap=ListedColormap([color]))
        fig.colorbar(m, label=f"strides to within {b.tolerance:g}")
        ax.set_xlabel("Δδ₁ (rad)")
        ax.set_ylabel("Δδ₂ (rad)")
        ax.legend(handles=[Patch(color=VERMILLION, label="a stride fails"),
                           Patch(color=NEVER, label=f"not back in {b.max_strides} strides")],
                  loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
        fig.tight_layout()
        return save(fig, path)


def gain(branch, path: Path, intervals) -> Path:
    """Out-of-plane and in-plane eigenvalues of 3D-SLIP against the placement gain, the
    stable intervals shaded."""
    from matplotlib.patches import Patch

    with house():
        fig, ax = plt.subplots(figsize=(ONE_COLUMN + 1.0, 2.6))
        order = np.argsort(branch.p)
        ax.axhspan(-1, 1, color="0.93", zorder=0)
        ax.plot(branch.p[order], branch.out_of_plane[order, 0].real, color=VERMILLION,
                label="out-of-plane (δ₁)")
        ax.plot(branch.p[order], branch.in_plane[order, 0, 0].real, color=BLUE,
                label="in-plane (δ₂)")
        for lo, hi in intervals:
            ax.axvspan(lo, hi, color=GREEN, alpha=0.15, lw=0)
        for sp in branch.special:
            ax.plot(sp.p, sp.eigenvalue.real, "kv" if sp.kind == "flip" else "k^", mfc="w")
        ax.set_xlabel("placement gain G")
        ax.set_ylabel("eigenvalue λ")
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(handles=handles + [Patch(color=GREEN, alpha=0.15, label="stable")],
                  loc="center left", bbox_to_anchor=(1.0, 0.5))
        fig.tight_layout()
        return save(fig, path)


def animate(sim: Simulation, path: Path, frames: int = 80, fps: int = 20) -> Path:
    """A GIF of the hopper over its strides, legs drawn in stance; the camera follows it
    along a window of ``2 * WINDOW`` forward, at equal data aspect."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.ticker import MaxNLocator

    fig = plt.figure(figsize=(6, 4.5))
    ax = fig.add_subplot(projection="3d")
    trail, = ax.plot([], [], [], color="0.75", lw=0.8)
    feet = ax.scatter([], [], [], marker="^", s=12, color="#6a3d9a")
    mass, = ax.plot([], [], [], "o", color="k", ms=8)
    legs = [ax.plot([], [], [], color=LEG_COLORS[i % 10], lw=2)[0] for i in range(sim.feet.shape[1])]
    top = max(1.2, float(sim.position[:, 2].max()))
    ax.set_box_aspect((1.6, 2 * WINDOW, top))  # equal data aspect: the spans of the limits
    mid = round(float(sim.position[:, 0].mean()), 1)
    ax.set_xlim(mid - 0.8, mid + 0.8)
    ax.set_zlim(0, top)
    for axis, n in ((ax.xaxis, 2), (ax.yaxis, 4), (ax.zaxis, 3)):  # labels that do not
        axis.set_major_locator(MaxNLocator(nbins=n, steps=[1, 2, 5, 10]))  # run together
    ax.view_init(elev=18, azim=-55)
    ax.set_xlabel("x (lateral)")
    ax.set_ylabel("y (forward)")
    times = np.linspace(sim.t[0], sim.t[-1], frames)
    all_feet = sim.feet.reshape(-1, 3)

    def draw(f):
        i = int(np.searchsorted(sim.t, times[f]).clip(0, len(sim.t) - 1))
        p = sim.position[i]
        lo, hi = p[1] - WINDOW, p[1] + WINDOW
        ax.set_ylim(lo, hi)  # the camera follows the hopper; what lies outside is not drawn
        seen = (sim.position[:, 1] >= lo) & (sim.position[:, 1] <= hi)
        q = np.where(seen[:, None], sim.position, np.nan)
        trail.set_data_3d(q[:, 0], q[:, 1], q[:, 2])
        near = all_feet[(all_feet[:, 1] >= lo) & (all_feet[:, 1] <= hi)]
        feet._offsets3d = (near[:, 0], near[:, 1], near[:, 2])
        mass.set_data_3d([p[0]], [p[1]], [p[2]])
        for j, line in enumerate(legs):
            if sim.stance[i] and np.any(sim.leg_forces[i, j] != 0):
                foot = sim.feet[sim.stride[i], j]
                line.set_data_3d([foot[0], p[0]], [foot[1], p[1]], [foot[2], p[2]])
            else:
                line.set_data_3d([], [], [])
        ax.set_title(f"{sim.model.name}  t = {sim.t[i]:.2f}  stride {sim.stride[i]}")
        return [trail, mass, *legs]

    try:
        with atomic_path(path) as tmp:  # the path is checked before the animation is made
            FuncAnimation(fig, draw, frames=frames, blit=False).save(
                tmp, writer=PillowWriter(fps=fps))
    finally:
        plt.close(fig)
    return Path(path)
