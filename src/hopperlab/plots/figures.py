"""The paper's Figures 3 and 4 from branch data (matplotlib; nothing in the core imports this)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.branch import Branch
from ..analysis.summary import halves
from .pictures import frame_3d
from .style import BLUE, ORANGE, PURPLE, TWO_COLUMNS, VERMILLION, house, letter, save_all

IN, OUT, MIXED = BLUE, VERMILLION, PURPLE
STYLE = {"lower": "-", "upper": "--"}
K_LABEL = r"leg stiffness $\tilde k$"


def save(fig, out: Path, stem: str, dpi: int = 300) -> list[Path]:
    """The figure as PNG, SVG and PDF (``style.save_all``)."""
    return save_all(fig, out, stem)


def _value(z):
    """A real eigenvalue as itself, a complex one by its modulus (flagged)."""
    z = np.asarray(z)
    cplx = np.abs(z.imag) > 1e-9
    return np.where(cplx, np.abs(z), z.real), cplx


def _unit_bounds(ax):
    for y in (-1.0, 1.0):
        ax.axhline(y, color="0.35", lw=0.8, ls=":")
    ax.axhspan(-1, 1, color="0.93", zorder=0)


def _by_half(branch: Branch):
    h = halves(branch)
    for half in ("lower", "upper"):
        idx = np.nonzero(h == half)[0]
        if idx.size:
            yield half, idx


def _decoupled(ax, branch: Branch, *, faint=False, label=True):
    """In-plane and out-of-plane eigenvalues of the first piece along the branch."""
    kw = dict(alpha=0.25, lw=0, marker="o", ms=3, mfc="none") if faint else dict(lw=1.8)
    for half, idx in _by_half(branch):
        for vals, color, name in ((branch.in_plane[idx, 0, 0], IN, "in-plane (δ2)"),
                                  (branch.out_of_plane[idx, 0], OUT, "out-of-plane (δ1)")):
            y, _ = _value(vals)
            lab = None
            if label and not faint:
                lab = f"{name}, {half}"
            elif label and faint and half == "lower" and color == IN:
                lab = "3D-SLIP"
            ax.plot(branch.p[idx], y, color="0.4" if faint else color,
                    ls="none" if faint else STYLE[half], label=lab, **kw)


def _special(ax, branch: Branch, y_of):
    for sp in branch.special:
        ax.plot(sp.p, y_of(sp), marker={"fold": "s", "flip": "v", "+1": "^", "torus": "D", "piece": "|"}[sp.kind],
                color="k", ms=6, mfc="w", zorder=5)


def figure3(slip: Branch, paths: dict, out: Path, dpi: int = 150) -> list[Path]:
    """(a) the two sagittal gaits at k = 10 in inertial space, (b) the solution branches
    versus k, (c) the eigenvalues versus k, in-plane and out-of-plane apart."""
    with house():
        return _figure3(slip, paths, out, dpi)


def _figure3(slip, paths, out, dpi):
    fig = plt.figure(figsize=(TWO_COLUMNS, 3.0), layout="constrained")
    grid = fig.add_gridspec(1, 3, width_ratios=(2.1, 1, 1))
    ax = fig.add_subplot(grid[0], projection="3d")
    for half, color in (("lower", IN), ("upper", OUT)):
        xyz, phase, feet = paths[half]
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=color, lw=1.2,
                label=f"{half}: $\\delta_2$ = {paths[half + '_delta2']:.4f} rad")
        ax.scatter(feet[:, 0], feet[:, 1], 0 * feet[:, 2], color=color, s=14, marker="^")
        stance = np.nonzero(phase == "stance")[0]
        starts = stance[np.r_[True, np.diff(stance) > 1]]
        ends = stance[np.r_[np.diff(stance) > 1, True]]
        for foot, a, b in zip(feet, starts, ends):  # the leg at touchdown and at liftoff
            for m in (a, b):
                ax.plot([foot[0], xyz[m, 0]], [foot[1], xyz[m, 1]], [0, xyz[m, 2]], color=color,
                        lw=0.7, alpha=0.6)
    ax.set_xlabel("$x$ ($L_0$)", labelpad=2)
    ax.set_ylabel("$y$ ($L_0$)", labelpad=2)
    ax.set_zlabel("$z$ ($L_0$)", labelpad=2)
    letter(ax, "(a)", three_d=True)
    ax.legend(loc="upper right", bbox_to_anchor=(1.0, 1.02))
    frame_3d(ax, np.vstack([np.vstack([paths[h][0], np.c_[paths[h][2][:, :2], 0 * paths[h][2][:, 2]]])
                            for h in ("lower", "upper")]), elev=18, azim=-62, zoom=1.15)
    for axis, pad in ((ax.xaxis, 1), (ax.yaxis, 12), (ax.zaxis, 7)):  # clear of the ticks
        axis.labelpad = pad

    ax = fig.add_subplot(grid[1])
    for half, idx in _by_half(slip):
        ax.plot(slip.p[idx], slip.x[idx, -1], STYLE[half], color="k", label=f"{half} half")
    _special(ax, slip, lambda sp: sp.x[-1])
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(r"touchdown angle $\delta_2$ (rad)")
    letter(ax, "(b)")
    ax.plot([], [], "s", color="k", mfc="w", label="fold")
    ax.plot([], [], "v", color="k", mfc="w", label="flip")
    ax.legend(loc="center left")

    ax = fig.add_subplot(grid[2])
    _unit_bounds(ax)
    _decoupled(ax, slip)
    _special(ax, slip, lambda sp: sp.eigenvalue.real)
    ax.set_ylim(-3, 3.5)
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(r"eigenvalue $\lambda$")
    letter(ax, "(c)")
    from matplotlib.lines import Line2D

    ax.legend(handles=[Line2D([], [], color=IN, label=r"in-plane ($\delta_2$)"),
                       Line2D([], [], color=OUT, label=r"out-of-plane ($\delta_1$)")],
              loc="center left", handlelength=1.6)  # solid and dashed: (b)'s halves
    return save(fig, out, "fig3", dpi)


def figure4(branches: dict[str, Branch], out: Path, dpi: int = 150) -> list[Path]:
    """Eigenvalues versus k: (a) 3D-SLIP, (b) kangaroo, (c) roach (upper half), (d) RHex,
    with 3D-SLIP faint in (b)–(d) and the unit circle's bounds marked."""
    with house():
        return _figure4(branches, out, dpi)


def _figure4(branches, out, dpi):
    fig, axes = plt.subplots(2, 2, figsize=(TWO_COLUMNS, 5.0), sharex=True, layout="constrained")
    slip = branches["slip3d"]
    panels = (("slip3d", "(a) 3D-SLIP"), ("kangaroo", "(b) kangaroo"),
              ("roach", "(c) roach, upper half"), ("rhex", "(d) RHex"))
    for ax, (name, title) in zip(axes.flat, panels):
        _unit_bounds(ax)
        B = branches[name]
        if name != "slip3d":
            _decoupled(ax, slip, faint=True)
        if name == "roach":
            up = halves(B) == "upper"
            m = B.eigenvalues.shape[2]
            labelled = False
            for j in range(B.eigenvalues.shape[1]):
                for i in range(m):
                    y, cplx = _value(B.eigenvalues[up, j, i])
                    ax.plot(B.p[up][~cplx], y[~cplx], ".", color=MIXED, ms=3,
                            label="eigenvalues, every piece" if i == j == 0 else None)
                    if cplx.any():
                        ax.plot(B.p[up][cplx], y[cplx], "x", color=ORANGE, ms=4,
                                label=None if labelled else "complex pair: |λ|")
                        labelled = True
            for sp in B.special:
                if sp.kind != "piece" and up.any() and sp.x[-1] > np.min(B.x[up, -1]):
                    ax.plot(sp.p, sp.eigenvalue.real, "^" if sp.kind == "+1" else "v",
                            color="k", mfc="w", ms=6)
        else:
            _decoupled(ax, B)
            _special(ax, B, lambda sp: sp.eigenvalue.real)
        ax.set_ylim(-2.5, 2.5)
        letter(ax, title.split(" ")[0])
        ax.text(0.98, 0.97, " ".join(title.split(" ")[1:]), transform=ax.transAxes,
                ha="right", va="top")
        ax.set_ylabel(r"eigenvalue $\lambda$")
        if name == "roach":  # its own marks; the others share the figure's legend
            handles, labels = ax.get_legend_handles_labels()
            keep = [(h, lab) for h, lab in zip(handles, labels) if lab != "3D-SLIP"]
            ax.legend(*zip(*keep), loc="lower right")
    for ax in axes[1]:
        ax.set_xlabel(K_LABEL)
    from matplotlib.lines import Line2D

    shared = [Line2D([], [], color=IN, ls="-", label="in-plane ($\\delta_2$), lower half"),
              Line2D([], [], color=OUT, ls="-", label="out-of-plane ($\\delta_1$), lower half"),
              Line2D([], [], color=IN, ls="--", label="in-plane, upper half"),
              Line2D([], [], color=OUT, ls="--", label="out-of-plane, upper half"),
              Line2D([], [], color="0.4", marker="o", mfc="none", ls="none", alpha=0.5,
                     label="3D-SLIP, for comparison"),
              Line2D([], [], color="k", marker="s", mfc="w", ls="none", label="fold"),
              Line2D([], [], color="k", marker="v", mfc="w", ls="none", label="flip (−1)"),
              Line2D([], [], color="k", marker="^", mfc="w", ls="none", label="+1")]
    fig.legend(handles=shared, loc="outside lower center", ncols=4)
    return save(fig, out, "fig4", dpi)
