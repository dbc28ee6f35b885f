"""What a branch says: its halves, stable intervals and special points, as plain data. Used by
the paper's summary, the figures and ``hopperlab branch --json``."""

from __future__ import annotations

import numpy as np

from .branch import Branch, SpecialPoint


def halves(branch: Branch) -> np.ndarray:
    """'lower' / 'upper' per row: its side of the branch's folds, counted from the start
    gait's side (``Branch.half``), so the labels do not depend on the direction of travel."""
    assert branch.half is not None  # analyse and read_branch_csv, which make every Branch, set it
    return branch.half


def stable_intervals(branch: Branch, half: str) -> list[list[float]]:
    """Parameter intervals [lo, hi] where every piece is stable on one half; ends snapped to
    the located crossings (or the fold) between the rows that bound them."""
    return _intervals(branch, half, branch.stable, lambda sp: _half_of(branch, sp) == half)


def _intervals(branch: Branch, half: str, inside, counts) -> list[list[float]]:
    mask = halves(branch) == half
    idx = np.nonzero(mask)[0]
    idx = idx[np.argsort(branch.p[idx])]
    p, st = branch.p[idx], np.asarray(inside)[idx]
    ends = [sp.p for sp in branch.special if counts(sp)]
    fold = next((sp.p for sp in branch.special if sp.kind == "fold"), None)
    span = float(branch.p.max() - branch.p.min())

    def between(a, b, nearest):
        """The crossing in [a, b] nearest to ``nearest``: where several pieces cross between
        two rows, stability starts at the last crossing and ends at the first."""
        c = [e for e in ends if min(a, b) - 1e-12 <= e <= max(a, b) + 1e-12]
        return min(c, key=lambda e: abs(e - nearest)) if c else None

    out, i = [], 0
    while i < len(idx):
        if not st[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(idx) and st[j + 1]:
            j += 1
        lo = between(p[i - 1], p[i], p[i]) if i > 0 else None
        if j + 1 < len(idx):
            hi = between(p[j], p[j + 1], p[j])
        else:  # the half ends at the fold, where an eigenvalue is +1
            hi = fold if fold is not None and abs(fold - p[j]) <= 0.05 * span else None
        out.append([float(p[i] if lo is None else lo), float(p[j] if hi is None else hi)])
        i = j + 1
    return out


def _half_of(branch: Branch, sp: SpecialPoint) -> str:
    """The half a special point lies on: that of the rows that bracket it."""
    if sp.kind == "fold":
        return "fold"
    assert branch.half is not None  # analyse and read_branch_csv, which make every Branch, set it
    return str(branch.half[sp.after_row])


def _on_half(branch: Branch, half: str):
    mask = halves(branch) == half
    order = np.argsort(branch.p[mask])
    return mask, order


def eig(branch: Branch, what: str, half: str):
    """(p, values) along one half for the first piece: 'in' or 'out' (real parts)."""
    mask, order = _on_half(branch, half)
    vals = branch.in_plane[mask, 0, 0] if what == "in" else branch.out_of_plane[mask, 0]
    return branch.p[mask][order], vals[order].real


def interp(p_ref, v_ref, p):
    return np.interp(p, p_ref, v_ref, left=np.nan, right=np.nan)


def hopper_summary(B: Branch) -> dict:
    """Stable intervals per half, special points and spectral radii of one branch."""
    h = halves(B)
    return {
        "model": B.model.name,
        "param": B.param,
        "period": B.period,
        "origin": B.origin or None,
        "range": [float(B.p.min()), float(B.p.max())],
        "points": len(B),
        "stops": list(B.stops),
        "max_residual": float(np.max(B.residual)) if B.residual is not None else None,
        "stable_intervals": {half: stable_intervals(B, half)
                             for half in ("lower", "upper")},
        "special_points": [{
            "kind": sp.kind, "block": sp.block, "half": _half_of(B, sp),
            "pieces": [list(k) for k in sp.pieces], B.param: sp.p, "delta1": float(sp.x[-2]),
            "delta2": float(sp.x[-1]),
            "eigenvalue": None if np.isnan(sp.eigenvalue) else [sp.eigenvalue.real, sp.eigenvalue.imag],
            "residual": sp.residual}
            for sp in B.special],
        "max_spectral_radius": {half: float(np.max(B.spectral_radius[h == half]))
                                for half in ("lower", "upper") if np.any(h == half)},
        "min_spectral_radius": {half: float(np.min(B.spectral_radius[h == half]))
                                for half in ("lower", "upper") if np.any(h == half)},
    }


def stable_intervals_of_values(branch: Branch, what: str, half: str) -> list[list[float]]:
    """Intervals of p where |in-plane| (or |out-of-plane|) < 1 on a half, ends snapped to
    located crossings of that block."""
    vals = branch.in_plane[:, 0, 0] if what == "in" else branch.out_of_plane[:, 0]
    block = "in-plane" if what == "in" else "out-of-plane"
    return _intervals(branch, half, np.abs(vals) < 1.0, lambda sp: sp.block == block)


