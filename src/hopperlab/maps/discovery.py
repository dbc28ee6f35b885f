"""Every sagittal gait: an adaptive scan of the residual δ2′ − δ2 that states what it covered.

A root of a function sampled on a grid can hide in three places: between two samples of the
same sign (two roots close together, as near a fold), beside an interval where the function
does not exist (strides that fail), and at a tangency. The scan samples δ2 on a uniform grid,
bisects every edge between working and failing strides, and between strides that fail for
two different reasons (a window of working strides may lie between), down to ``EDGE_TOL``,
brackets every sign change, and refines every local minimum of |δ2′ − δ2| (a minimisation
between its neighbours; a minimum of the other sign splits the cell into two brackets). What
it did not find it reports: the smallest residual it saw, where, and where strides fail and why.
The two end cells of the grid are sampled geometrically towards the ends (down to ``END_TOL``),
so that a root hugging an end (δ2 → 0 as the touchdown grazes) is bracketed like any other.

Many scans run in lockstep (``scans``): every stage asks for the samples of all of them at
once (the grid, each bisection step, each step of the root and minimum searches, which are
scipy's elementwise ``find_root`` and ``find_minimum``), so that a row of an atlas pays one
compiled call per stage instead of one per stride. Each scan's samples, and so its answer,
do not depend on which others run beside it.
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
MIN_XTOL = 1e-13  # a local minimum of |δ2′ − δ2| is located to this, in rad,
MIN_XRTOL = 1.5e-8  # plus this relative to δ2 (√ε, as Brent's bounded minimisation)

# evaluate(k, d) -> the residuals of scans k at δ2 = d (arrays of one length), and a failure
# reason per element (None where the stride works)
Evaluate = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, list]]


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
         points: int = SCAN_POINTS) -> Scan:
    """All roots of ``residual`` on (lo, hi), one δ2 at a time; ``residual`` raises
    :class:`StrideFailure` where the stride fails."""

    def evaluate(k, d):
        values, reasons = np.empty(len(d)), []
        for i, di in enumerate(d):
            try:
                values[i], why = float(residual(float(di))), None
            except StrideFailure as e:
                values[i], why = math.nan, e.reason
            reasons.append(why)
        return values, reasons

    return scans(evaluate, 1, lo, hi, points=points)[0]


class _Samples:
    """Every scan's samples, {δ2: residual or failure reason} per scan, and the one call
    that adds many of them."""

    def __init__(self, evaluate: Evaluate, n: int):
        self.evaluate = evaluate
        self.of: list[dict[float, float | str]] = [dict() for _ in range(n)]

    def __call__(self, k, d) -> np.ndarray:
        """The residuals of scans k at d (NaN where the stride fails), new ones evaluated in
        one call."""
        k, d = np.broadcast_arrays(np.asarray(k, dtype=np.int64), np.asarray(d, dtype=float))
        shape = d.shape
        ks, ds = k.ravel().tolist(), d.ravel().tolist()
        of = self.of
        new = [i for i, (ki, di) in enumerate(zip(ks, ds)) if di not in of[ki]]
        if new:
            values, reasons = self.evaluate(k.ravel()[new], d.ravel()[new])
            for i, v, why in zip(new, values.tolist(), reasons):
                of[ks[i]][ds[i]] = v if why is None else why
        got = [of[ki][di] for ki, di in zip(ks, ds)]
        return np.array([math.nan if type(v) is str else v for v in got]).reshape(shape)


def scans(evaluate: Evaluate, n: int, lo: float, hi: float, *,
          points: int = SCAN_POINTS) -> list[Scan]:
    """The scans of n residuals on (lo, hi), in lockstep: ``evaluate(k, d)`` gives the
    residuals of scans ``k`` at δ2 = ``d`` in one call (see ``Evaluate``)."""
    from scipy.optimize.elementwise import find_minimum  # not at import: 0.2 s

    S = _Samples(evaluate, n)
    grid = np.linspace(lo, hi, points + 2)[1:-1]
    step = float(grid[1] - grid[0])
    ends = []
    gap = step / 2
    while gap >= END_TOL:  # the end cells, towards each end
        ends += [lo + gap, hi - gap]
        gap /= 2
    first = np.concatenate([grid, ends])
    S(np.repeat(np.arange(n), first.size), np.tile(first, n))

    # between two failure reasons a window of working strides narrower than a grid cell may
    # lie: each such edge is bisected, and stops where a stride works (the window's own edges
    # are then bisected below)
    edges = []
    for k in range(n):
        xs, _, good = _arrays(S.of[k])
        edges += [(k, xs[i], xs[i + 1]) for i in np.nonzero(~good[:-1] & ~good[1:])[0]
                  if S.of[k][xs[i]] != S.of[k][xs[i + 1]]]

    def reason_side(ks, a, m, v):
        return np.array([-1 if w == w else 0 if S.of[k][mi] == S.of[k][ai] else 1
                         for k, ai, mi, w in zip(ks.tolist(), a.tolist(), m.tolist(),
                                                 v.tolist())], dtype=np.int64)

    _bisect(S, edges, reason_side)
    # the edges of failing intervals, (scan, working end, failing end): the bisection's
    # working samples crowd the edge
    edges = []
    for k in range(n):
        xs, _, good = _arrays(S.of[k])
        edges += [(k, xs[i], xs[i + 1]) if good[i] else (k, xs[i + 1], xs[i])
                  for i in np.nonzero(good[:-1] != good[1:])[0]]
    _bisect(S, edges, lambda ks, a, m, v: np.isnan(v).astype(np.int64))

    roots: list[list[float]] = [[] for _ in range(n)]
    brackets: list[tuple[int, float, float]] = []  # (scan, a, b) with a sign change
    minima: list[tuple[int, float, float, float]] = []  # (scan, a, x_i, b): |f| lowest at x_i
    for k in range(n):
        xs, values, good = _arrays(S.of[k])
        pair = good[:-1] & good[1:]
        zero = good & (values == 0.0)
        roots[k] += [xs[i] for i in np.nonzero(zero)[0]]
        for i in np.nonzero(pair & (values[:-1] * values[1:] < 0.0))[0]:
            brackets.append((k, xs[i], xs[i + 1]))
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
            a = xs[i - 1] if has_l[i] else xs[i]
            b = xs[i + 1] if has_r[i] else xs[i]
            minima.append((k, a, xs[i], b))

    if minima:
        mk = np.array([m[0] for m in minima], dtype=np.int64)
        a, xi, b = (np.array([m[j] for m in minima]) for j in (1, 2, 3))
        sign = np.sign(S(mk, xi))
        # a minimum at the end of a working run (beside a failing edge): its cell's middle
        # as the bracket's middle where it lies lower, else the minimum is the end itself
        one_sided = (a == xi) | (b == xi)
        if one_sided.any():
            mid = np.where(one_sided, 0.5 * (a + b), xi)
            lower = sign * S(mk, mid) < sign * S(mk, xi)
            keep = ~one_sided | lower
            mk, a, xi, b, sign, mid = mk[keep], a[keep], xi[keep], b[keep], sign[keep], mid[keep]
            xi = mid
        if mk.size:
            res = find_minimum(lambda x, k, s: s * S(k, x), (a, xi, b), args=(mk, sign),
                               tolerances={"xatol": MIN_XTOL, "xrtol": MIN_XRTOL})
            xm = np.where(res.status == 0, res.x, np.nan)
            ok = np.isfinite(xm)
            fm = np.full(xm.shape, np.nan)
            fm[ok] = S(mk[ok], xm[ok])
            crossed = ok & (fm * sign <= 0.0)
            for k, p, x, q, f in zip(mk[crossed], a[crossed], xm[crossed], b[crossed],
                                     fm[crossed]):
                if f == 0.0:
                    roots[k].append(float(x))
                else:
                    brackets += [(int(k), p, float(x)), (int(k), float(x), q)]

    if brackets:
        _roots_in(S, brackets, roots)

    out = []
    for k in range(n):
        rs = sorted(roots[k])
        distinct = tuple(r for i, r in enumerate(rs) if i == 0 or r - rs[i - 1] > 1e-10)
        xs, values, good = _arrays(S.of[k])
        closest = (math.inf, math.nan)
        if good.any():
            size = np.abs(values[good])
            smallest = size.min()
            closest = (float(smallest), float(np.asarray(xs)[good][size == smallest].min()))
        out.append(Scan(distinct, lo, hi, step, len(S.of[k]), closest,
                        _failures(xs, S.of[k])))
    return out


def _bisect(S: _Samples, edges, side) -> None:
    """Bisect every edge (scan, a, b) in lockstep down to ``EDGE_TOL``: ``side(k, a, m,
    f(m))`` says, per edge, which end its midpoint m replaces (0: a, 1: b) or that the edge
    is done (−1)."""
    if not edges:
        return
    ks = np.array([e[0] for e in edges], dtype=np.int64)
    a = np.array([e[1] for e in edges])
    b = np.array([e[2] for e in edges])
    live = np.abs(b - a) > EDGE_TOL
    while live.any():
        idx = np.nonzero(live)[0]
        m = 0.5 * (a[idx] + b[idx])
        s = side(ks[idx], a[idx], m, S(ks[idx], m))
        a[idx[s == 0]], b[idx[s == 1]] = m[s == 0], m[s == 1]
        live[idx[s < 0]] = False
        live &= np.abs(b - a) > EDGE_TOL


def _roots_in(S: _Samples, brackets, roots) -> None:
    """The root in each bracket (scan, a, b) of a sign change, all at once; a bracket with a
    failing stride inside is dropped (the failing interval's edges are brackets of their
    own)."""
    from scipy.optimize.elementwise import find_root

    bk = np.array([b[0] for b in brackets], dtype=np.int64)
    a = np.array([b[1] for b in brackets])
    b = np.array([b[2] for b in brackets])
    res = find_root(lambda x, k: S(k, x), (a, b), args=(bk,),
                    tolerances={"xatol": ROOT_XTOL, "xrtol": 4 * np.finfo(float).eps})
    for k, x, status in zip(bk, res.x, res.status):
        if status == 0:
            roots[k].append(float(x))


def _arrays(samples):
    """The samples in ascending δ2: (δ2 as a list, residuals (NaN where the stride fails),
    whether the stride works)."""
    xs = sorted(samples)
    raw = list(map(samples.__getitem__, xs))
    good = np.array([type(v) is not str for v in raw], dtype=bool)
    values = np.array([math.nan if type(v) is str else v for v in raw], dtype=float)
    return xs, values, good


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
