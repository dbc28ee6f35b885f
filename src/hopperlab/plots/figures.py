"""The paper's Figures 3 and 4 from branch data (matplotlib; nothing in the core imports this)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.branch import Branch
from ..analysis.summary import halves
from ..util.atomic import atomic_path
from .pictures import frame_3d

IN, OUT, MIXED = "#1f5fa8", "#c0392b", "#6a3d9a"
STYLE = {"lower": "-", "upper": "--"}


def save(fig, out: Path, stem: str, dpi: int = 150) -> list[Path]:
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    try:
        for path in paths:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return paths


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
    fig = plt.figure(figsize=(17, 5.0))
    grid = fig.add_gridspec(1, 3, width_ratios=(1.9, 1, 1))
    ax = fig.add_subplot(grid[0], projection="3d")
    for half, color in (("lower", IN), ("upper", OUT)):
        xyz, phase, feet = paths[half]
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=color, lw=1.6,
                label=f"{half}: δ2 = {paths[half + '_delta2']:.4f}")
        ax.scatter(feet[:, 0], feet[:, 1], 0 * feet[:, 2], color=color, s=14, marker="^")
        stance = np.nonzero(phase == "stance")[0]
        starts = stance[np.r_[True, np.diff(stance) > 1]]
        ends = stance[np.r_[np.diff(stance) > 1, True]]
        for foot, a, b in zip(feet, starts, ends):  # the leg at touchdown and at liftoff
            for m in (a, b):
                ax.plot([foot[0], xyz[m, 0]], [foot[1], xyz[m, 1]], [0, xyz[m, 2]], color=color,
                        lw=0.7, alpha=0.6)
    ax.set_xlabel("x (lateral)")
    ax.set_ylabel("y (forward)")
    ax.set_zlabel("z")
    ax.set_title("(a) sagittal gaits at k = 10, 3 strides")
    ax.legend(loc="upper left", fontsize=8)
    frame_3d(ax, np.vstack([np.vstack([paths[h][0], np.c_[paths[h][2][:, :2], 0 * paths[h][2][:, 2]]])
                            for h in ("lower", "upper")]), elev=18, azim=-62)

    ax = fig.add_subplot(grid[1])
    for half, idx in _by_half(slip):
        ax.plot(slip.p[idx], slip.x[idx, -1], STYLE[half], color="k", label=f"{half} branch")
    _special(ax, slip, lambda sp: sp.x[-1])
    ax.set_xlabel("k")
    ax.set_ylabel("δ2 at touchdown (rad)")
    ax.set_title("(b) solution branches (□ fold, ▽ flip)")
    ax.legend(fontsize=8)

    ax = fig.add_subplot(grid[2])
    _unit_bounds(ax)
    _decoupled(ax, slip)
    _special(ax, slip, lambda sp: sp.eigenvalue.real)
    ax.set_ylim(-3, 3.5)
    ax.set_xlabel("k")
    ax.set_ylabel("eigenvalue")
    ax.set_title("(c) eigenvalues of 3D-SLIP")
    ax.legend(fontsize=7, loc="lower left")
    fig.suptitle("Fig. 3: 3D-SLIP, β1 = 0, β2 = 2π/5, g = 0.4 (gravity-free stance)")
    fig.tight_layout()
    return save(fig, out, "fig3", dpi)


def figure4(branches: dict[str, Branch], out: Path, dpi: int = 150) -> list[Path]:
    """Eigenvalues versus k: (a) 3D-SLIP, (b) kangaroo, (c) roach (upper half), (d) RHex,
    with 3D-SLIP faint in (b)–(d) and the unit circle's bounds marked."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5), sharex=True)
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
                        ax.plot(B.p[up][cplx], y[cplx], "x", color="#e67e22", ms=4,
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
        ax.set_title(title)
        ax.set_ylabel("eigenvalue")
        ax.legend(fontsize=7, loc="lower left")
    for ax in axes[1]:
        ax.set_xlabel("k")
    fig.suptitle("Fig. 4: stride-map eigenvalues versus k (solid: lower half, dashed: upper half; "
                 "faint ○: 3D-SLIP)")
    fig.tight_layout()
    return save(fig, out, "fig4", dpi)
