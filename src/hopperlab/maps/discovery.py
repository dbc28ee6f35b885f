"""Every sagittal gait: an adaptive scan of the residual δ2′ − δ2 that states what it covered.

A root of a function sampled on a grid can hide in three places: between two samples of the
same sign (two roots close together, as near a fold), beside an interval where the function
does not exist (strides that fail), and at a tangency. The scan samples δ2 on a uniform grid,
bisects every edge between working and failing strides down to ``EDGE_TOL``, brackets every
sign change, and refines every local minimum of |δ2′ − δ2| (a minimisation between its
neighbours; a minimum of the other sign splits the cell into two brackets). What it did not
find it reports: the smallest residual it saw, where, and where strides fail and why.
The two end cells of the grid are sampled geometrically towards the ends (down to ``END_TOL``),
so that a root hugging an end (δ2 → 0 as the touchdown grazes) is bracketed like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..kernels.status import StrideFailure

SCAN_POINTS = 300
EDGE_TOL = 1e-9  # failing intervals are located to this, in rad
END_TOL = 1e-11  # the scan's end cells are sampled geometrically down to this from each end
ROOT_XTOL = 1e-14


@dataclass(frozen=True)
class Scan:
    """What a scan of δ2 ∈ (lo, hi) found and how closely it looked."""

    roots: tuple[float, ...]  # ascending δ2 with δ2′ = δ2
    lo: float
    hi: float
    spacing: float  # of the uniform grid, rad
    evaluations: int
    closest: tuple[float, float]  # (smallest |δ2′ − δ2| seen, its δ2); (inf, nan) if none
    failures: tuple[tuple[float, float, str], ...]  # [a, b] of failing strides, main reason

    def describe(self) -> str:
        """One sentence: what was scanned, at what resolution, and what was seen."""
        parts = [f"scanned δ2 in ({self.lo:.6g}, {self.hi:.6g}) rad at "
                 f"{self.evaluations} strides (grid spacing {self.spacing:.2g} rad, end cells "
                 f"sampled to {END_TOL:g} rad from the ends, failing edges bisected to "
                 f"{EDGE_TOL:g} rad, every local minimum of |δ2′ − δ2| refined)"]
        if math.isfinite(self.closest[0]):
            parts.append(f"smallest |δ2′ − δ2| = {self.closest[0]:.3g} at δ2 = "
                         f"{self.closest[1]:.6g}")
        if self.failures:
            parts.append("strides fail for " + ", ".join(
                f"δ2 in [{a:.6g}, {b:.6g}] ({why})" for a, b, why in self.failures))
        return "; ".join(parts)


def scan(residual: Callable[[float], float], lo: float, hi: float, *,
         points: int = SCAN_POINTS, many: Callable | None = None) -> Scan:
    """All roots of ``residual`` on (lo, hi); ``residual`` raises :class:`StrideFailure` where
    the stride fails. ``many(d2s)``, when given, evaluates the uniform grid and the end cells
    at once (a residual value or a failure reason for each; the same values ``residual``
    gives, in one compiled call)."""
    from scipy.optimize import brentq, minimize_scalar  # not at import: 0.2 s

    samples: dict[float, float | str] = {}

    def ev(d):
        if d not in samples:
            try:
                samples[d] = float(residual(d))
            except StrideFailure as e:
                samples[d] = e.reason
        return samples[d]

    grid = np.linspace(lo, hi, points + 2)[1:-1]
    step = float(grid[1] - grid[0])
    ends = []
    gap = step / 2
    while gap >= END_TOL:  # the end cells, towards each end
        ends += [lo + gap, hi - gap]
        gap /= 2
    first = [float(d) for d in grid] + ends
    if many is not None:
        samples.update(zip(first, many(first)))
    for d in first:
        ev(d)
    # the edges of failing intervals (the bisection's working samples crowd the edge)
    xs, values, good = _arrays(samples)
    for i in np.nonzero(good[:-1] != good[1:])[0]:
        a, b = xs[i], xs[i + 1]
        good_end, bad = (a, b) if good[i] else (b, a)
        while abs(bad - good_end) > EDGE_TOL:
            m = 0.5 * (good_end + bad)
            if isinstance(ev(m), str):
                bad = m
            else:
                good_end = m

    roots: list[float] = []

    def bracket(a, b):
        fa, fb = samples[a], samples[b]
        if fa == 0.0:
            roots.append(a)
        elif fa * fb < 0.0:
            try:
                roots.append(brentq(_finite(ev), a, b, xtol=ROOT_XTOL, rtol=4 * np.finfo(float).eps))
            except (StrideFailure, ValueError):  # a failing stride inside: split around it
                pass

    xs, values, good = _arrays(samples)
    pair = good[:-1] & good[1:]
    for i in np.nonzero(pair & ((values[:-1] == 0.0) | (values[:-1] * values[1:] < 0.0)))[0]:
        bracket(xs[i], xs[i + 1])
    if xs and good[-1] and values[-1] == 0.0:
        roots.append(xs[-1])
    # local minima of |f| without a sign change: a pair of roots may hide between samples
    # (neighbours within one run of working strides)
    v = values
    has_l = np.concatenate([[False], pair])
    has_r = np.concatenate([pair, [False]])
    vl = np.concatenate([[np.nan], v[:-1]])
    vr = np.concatenate([v[1:], [np.nan]])
    with np.errstate(invalid="ignore"):
        sign_change = (has_l & (vl * v <= 0.0)) | (has_r & (vr * v <= 0.0))
        lower_beside = (has_l & (np.abs(vl) < np.abs(v))) | (has_r & (np.abs(vr) < np.abs(v)))
    candidates = good & (v != 0.0) & ~sign_change & ~lower_beside & (has_l | has_r)
    for i in np.nonzero(candidates)[0]:
        fi = v[i]
        a = xs[i - 1] if has_l[i] else xs[i]
        b = xs[i + 1] if has_r[i] else xs[i]
        sgn = 1.0 if fi > 0 else -1.0
        m = minimize_scalar(lambda t: sgn * _value_or(ev, t, sgn), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-13})
        xm = float(m.x)
        fm = ev(xm)
        if isinstance(fm, str) or fm * fi > 0.0:
            continue
        if fm == 0.0:
            roots.append(xm)
        else:
            for p, q in ((a, xm), (xm, b)):
                if p != q:
                    bracket(p, q)
    roots = sorted(roots)
    distinct = [r for i, r in enumerate(roots) if i == 0 or r - roots[i - 1] > 1e-10]
    xs, values, good = _arrays(samples)
    closest = (math.inf, math.nan)
    if good.any():
        size = np.abs(values[good])
        smallest = size.min()
        closest = (float(smallest), float(np.asarray(xs)[good][size == smallest].min()))
    return Scan(tuple(distinct), lo, hi, float(grid[1] - grid[0]), len(samples), closest,
                _failures(xs, samples))


def _arrays(samples):
    """The samples in ascending δ2: (δ2 as a list, residuals (NaN where the stride fails),
    whether the stride works)."""
    xs = sorted(samples)
    raw = [samples[d] for d in xs]
    good = np.array([not isinstance(v, str) for v in raw], dtype=bool)
    values = np.array([v if g else np.nan for v, g in zip(raw, good)], dtype=float)
    return xs, values, good


def _finite(ev):
    def f(d):
        v = ev(d)
        if isinstance(v, str):
            raise StrideFailure(v, f"stride fails at δ2 = {d}")
        return v
    return f


def _value_or(ev, t, s):
    v = ev(float(t))
    return s * math.inf if isinstance(v, str) else v


def _failures(xs, samples):
    """Runs of failing samples with one reason each, as [first, last] sample."""
    out, cur = [], []
    for d in xs + [None]:
        if cur and (d is None or samples[d] != samples[cur[0]]):
            out.append((cur[0], cur[-1], samples[cur[0]]))
            cur = []
        if d is not None and isinstance(samples[d], str):
            cur.append(d)
    return tuple(out)
