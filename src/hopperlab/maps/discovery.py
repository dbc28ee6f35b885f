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
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Sequence, cast

import numpy as np

from ..kernels.status import StrideFailure

SCAN_POINTS = 300
EDGE_TOL = 1e-9  # failing intervals are located to this, in rad
END_TOL = 1e-11  # the scan's end cells are sampled geometrically down to this from each end
ROOT_XTOL = 1e-14
MIN_XTOL = 1e-13  # a local minimum of |δ2′ − δ2| is located to this, in rad,
MIN_XRTOL = 1.5e-8  # plus this relative to δ2 (√ε, as Brent's bounded minimisation)
COARSE = 7  # a certificate samples every 7th point of the scan's grid (its 301 cells: 43 × 7)
MARGIN = 0.5  # ... and asks |F − F_ref| ≤ MARGIN · min |F_ref|, its interpolation error included
END_EVERY = 3  # ... every sample of its end cells where strides work, every 3rd where they fail
MOSTLY_FAILING = 0.9  # a reference whose strides fail over this share of the range is not used
PROBES = 6  # ... first at the 6 samples where the reference's |F| is smallest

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
    # every sample, ascending: (δ2, residual) or (δ2, failure reason)
    samples: tuple[tuple[float, float | str], ...] = field(default=(), repr=False, compare=False)
    certified: bool = False  # no root, shown against a neighbour's full scan (``certify``)

    @cached_property
    def plan(self) -> _Plan | None:
        """What a certificate against this scan samples (``certify``), once per scan."""
        return _plan(self)

    def describe(self) -> str:
        """One sentence: what was scanned, at what resolution, and what was seen."""
        how = (f"certified free of roots against a neighbouring hopper's full scan from "
               f"{self.evaluations} strides (every {COARSE}th point of its grid, spacing "
               f"{self.spacing:.2g} rad, with its end cells, failing edges bisected to "
               f"{EDGE_TOL:g} rad and local minima)" if self.certified else
               f"{self.evaluations} strides (grid spacing {self.spacing:.2g} rad, end cells "
               f"sampled to {END_TOL:g} rad from the ends, failing edges bisected to "
               f"{EDGE_TOL:g} rad, every local minimum of |δ2′ − δ2| refined)")
        parts = [f"scanned δ2 in ({self.lo:.6g}, {self.hi:.6g}) rad at {how}"]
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
    full, ends = _first_samples(lo, hi, points)  # the grid, and the end cells towards each end
    grid = full[1:-1]
    step = float(grid[1] - grid[0])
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
        out.append(_scan(distinct, lo, hi, step, S.of[k]))
    return out


def _scan(roots, lo: float, hi: float, spacing: float, samples: dict,
          certified: bool = False) -> Scan:
    """The Scan of these samples ({δ2: residual or failure reason}): its closest approach,
    its failing intervals and the samples themselves."""
    xs, values, good = _arrays(samples)
    closest = (math.inf, math.nan)
    if good.any():
        size = np.abs(values[good])
        smallest = size.min()
        closest = (float(smallest), float(np.asarray(xs)[good][size == smallest].min()))
    return Scan(roots, lo, hi, spacing, len(samples), closest, _failures(xs, samples),
                tuple(zip(xs, map(samples.__getitem__, xs))), certified)


def _first_samples(lo: float, hi: float, points: int) -> tuple[np.ndarray, np.ndarray]:
    """The scan's uniform grid (``points`` + 2 values, the ends included) and its end cells'
    geometric samples, as ``scans`` evaluates them first."""
    grid = np.linspace(lo, hi, points + 2)
    step = float(grid[2] - grid[1])
    ends = []
    gap = step / 2
    while gap >= END_TOL:
        ends += [lo + gap, hi - gap]
        gap /= 2
    return grid, np.array(ends)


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


def certify(evaluate: Evaluate, refs: Sequence[Scan]) -> list[Scan | None]:
    """For each hopper k, near hopper ``refs[k]`` whose full scan found no root: a Scan
    showing that hopper k has no root either, or None where it cannot be shown this way (then
    its own full scan decides). ``evaluate(k, d)`` as for ``scans``; all certificates run in
    lockstep.

    Write F(δ2) = δ2′ − δ2 for hopper k and F_r for the reference, and m_r for the smallest
    |F_r| its scan saw (its local minima refined). The reference must have finite residuals
    and its strides must work over at least a tenth of the range (where nearly all fail,
    the detail of the failures is the point's status). The certificate evaluates F at some
    of the reference's own samples: every ``COARSE``-th point of the grid, each end-cell
    sample where the reference's strides work (every ``END_EVERY``-th where they fail), every
    refined local minimum of |F_r|, and the ``COARSE`` samples on either side of each edge of
    a failing interval (its *zone*). It holds when

    1. every sample outside the zones works or fails as it does for the reference (failing
       for the same reason); in each zone the strides work up to one sample and fail beyond
       it for the reason the reference's fail there, the edge having moved within the zone;
    2. where both work, D = F − F_r stays within MARGIN · m_r, the bound being D's largest
       value plus twice its largest departure from the line through its coarse neighbours
       (an estimate of what D does between the coarse samples); and
    3. every edge, located anew by the full scan's own bisection from the zone's samples
       beside it, has on its working side, at every sample where the reference has no
       residual, the sign of the reference's run and |F| ≥ (1 − MARGIN) · m_r, with |F|
       free of local minima along them (a minimum there the full scan would refine);
       between two failure reasons no stride works.

    Then |F| ≥ |F_r| − |D| ≥ (1 − MARGIN) · m_r > 0 wherever the full scan of hopper k
    would look, with the sign of F_r: it would see no sign change and no local minimum of
    |F| that reaches zero, so it would find no root. What this rests on beyond the full
    scan's own assumptions: that D, a difference of two nearby hoppers' residuals, is
    resolved by the samples (condition 2's interpolation term estimates the error; a dip in
    D narrower than about 3 grid cells between two coarse samples would pass unseen), and
    that no interval of working strides inside a failing one, or of failing strides inside
    a working one, narrower than ``COARSE`` grid cells opens between the two hoppers (one as
    wide holds a sample of condition 1). Where the reference's margin m_r is small (near a
    fold, where roots appear), condition 2 fails and the full scan runs."""
    n = len(refs)
    S = _Samples(evaluate, n)
    plans: list[_Plan | None] = [R.plan for R in refs]

    def sample(which):
        ks = [k for k, plan in enumerate(plans) if plan is not None for _ in which(plan)]
        if ks:
            S(np.array(ks, dtype=np.int64),
              np.array([x for plan in plans if plan is not None for x in which(plan)]))

    # first where the margin is thinnest (a refusal costs these few strides), then the rest
    sample(lambda plan: plan.probes)
    for k, plan in enumerate(plans):
        if plan is not None and not _probed(S.of[k], plan):
            plans[k] = None
    sample(lambda plan: plan.xs)
    found = [_compare(S.of[k], plan) if plan is not None else None
             for k, plan in enumerate(plans)]
    # the edges located anew, as the full scan locates them: between two reasons a window of
    # working strides may open (a stride that works there ends the bisection); then between
    # working and failing strides, down to EDGE_TOL
    def edges(kind):
        return [(k, a, b) for k, f in enumerate(found) if f is not None
                for a, b, what, _ in f if what == kind]

    def reason_side(kk, a, m, v):
        return np.array([-1 if w == w else 0 if S.of[k][mi] == S.of[k][ai] else 1
                         for k, ai, mi, w in zip(kk.tolist(), a.tolist(), m.tolist(),
                                                 v.tolist())], dtype=np.int64)

    _bisect(S, edges("reasons"), reason_side)
    _bisect(S, edges("edge"), lambda kk, a, m, v: np.isnan(v).astype(np.int64))
    out: list[Scan | None] = []
    for k, f in enumerate(found):
        plan = plans[k]
        if f is None or plan is None:
            out.append(None)
            continue
        floor = (1.0 - MARGIN) * plan.ref.closest[0]
        held = all(_beside(S.of[k], plan, edge, floor) for edge in f)  # condition 3
        R = plan.ref
        out.append(_scan((), R.lo, R.hi, R.spacing, S.of[k], True) if held else None)
    return out


@dataclass(frozen=True)
class _Plan:
    """What a certificate against the reference scan ``ref`` samples: ``xs`` (ascending),
    of which ``coarse`` is the coarse grid (in order); ``zones``: per edge between working
    and failing strides, its run's sign of F_r and the zone's samples from the working side
    to the failing side; ``reasons``: the edges (a, b) between two failure reasons."""

    ref: Scan
    of: dict  # the reference's samples, {δ2: residual or failure reason}
    xs: tuple[float, ...]
    coarse: tuple[float, ...]
    zones: tuple[tuple[float, tuple[float, ...]], ...]
    reasons: tuple[tuple[float, float], ...]
    probes: tuple[float, ...]  # the working samples of xs where |F_r| is smallest


def _plan(R: Scan) -> _Plan | None:
    """The certificate's samples against the reference scan R, or None where R cannot serve
    (it has roots, no working stride, or a grid the coarse one does not divide)."""
    if R.roots or not R.samples or not math.isfinite(R.closest[0]) or \
            not (1.0 - MARGIN) * R.closest[0] > 0.0:
        return None
    if sum(b - a for a, b, _ in R.failures) > MOSTLY_FAILING * (R.hi - R.lo):
        return None  # where nearly every stride fails, the failures' detail is the status
    points = round((R.hi - R.lo) / R.spacing) - 1  # the grid's interior points
    if (points + 1) % COARSE:
        return None
    full, ends = _first_samples(R.lo, R.hi, points)
    of = dict(R.samples)
    grid = full[1:-1].tolist()
    base = sorted(set(grid) | set(ends.tolist()))
    if any(x not in of for x in base):
        return None  # R is not a scan of this grid
    if not all(math.isfinite(v) for v in of.values() if not isinstance(v, str)):
        return None

    def works(x):
        return type(of[x]) is not str

    coarse = full[COARSE:-1:COARSE].tolist()
    take = set(coarse)
    # the end cells (their samples halve the distance to the end): each sample where the
    # strides work there, every few (and the one nearest the end) where they fail
    for cell in (sorted((e for e in ends.tolist() if e < grid[0]), reverse=True),
                 sorted(e for e in ends.tolist() if e > grid[-1])):
        failing = [e for e in cell if not works(e)]
        take |= {e for e in cell if works(e)} | set(failing[::END_EVERY]) | set(failing[-1:])
    # the edges among the samples the full scan starts from: between working and failing
    # strides (a zone of grid points around each), or between two failure reasons
    zones, reasons = [], []
    for i, (a, b) in enumerate(zip(base[:-1], base[1:])):
        wa, wb = works(a), works(b)
        if (wa and wb) or (not wa and not wb and of[a] == of[b]):
            continue
        take |= {a, b}
        if not (wa or wb):
            reasons.append((a, b))
            continue
        zone = base[max(0, i - COARSE + 1): i + COARSE + 1]  # COARSE samples each side
        good = a if wa else b
        zone = zone if wa else zone[::-1]  # from the working side to the failing side
        w = [works(x) for x in zone]
        if w != sorted(w, reverse=True):  # another edge inside the zone: too close to share
            return None
        zones.append((math.copysign(1.0, cast(float, of[good])), tuple(zone)))
        take |= set(zone)
    # the refined local minima of |F_r| inside working runs: the lowest of the refinement's
    # own samples, or a grid sample lower than both its neighbours
    xs = [x for x, _ in R.samples]
    first = set(base)
    for i in range(1, len(xs) - 1):
        x, l, r = xs[i], xs[i - 1], xs[i + 1]
        if works(x) and works(l) and works(r):
            f, fl, fr = (abs(cast(float, of[y])) for y in (x, l, r))
            if (f <= min(fl, fr)) if x not in first else (f < min(fl, fr)):
                take.add(x)
    zoned = {x for _, zone in zones for x in zone}
    working = [x for x in take if works(x) and x not in zoned]
    probes = sorted(sorted(working, key=lambda x: abs(cast(float, of[x])))[:PROBES])
    return _Plan(R, of, tuple(sorted(take)), tuple(coarse), tuple(zones), tuple(reasons),
                 tuple(probes))


def _beside(of: dict, plan: _Plan, edge, floor: float) -> bool:
    """Condition 3 of ``certify`` at one edge located anew, ``of`` holding its samples:
    between two reasons no stride works; beside a working run, the samples the reference
    has no residual at (the zone's where its strides failed, the bisection's) have the
    run's sign and |F| ≥ ``floor``, and |F| along them, from the last sample both share
    outwards, has no local minimum (which the full scan would refine)."""
    a, b, what, sign = edge
    if what == "reasons":
        return not any(min(a, b) < x < max(a, b) and type(v) is not str for x, v in of.items())
    zone = next(z for _, z in plan.zones if min(z[0], z[-1]) <= a <= max(z[0], z[-1]))
    ref = plan.of
    lo, hi = min(zone[0], zone[-1]), max(zone[0], zone[-1])
    near = sorted(x for x, v in of.items() if lo <= x <= hi and type(v) is not str)
    outward = near if zone[0] < zone[-1] else near[::-1]  # from the run towards the edge
    new = [i for i, x in enumerate(outward) if type(ref.get(x, "")) is str]
    if not new:
        return True
    if any(sign * cast(float, of[outward[i]]) < floor for i in new):
        return False
    size = [abs(cast(float, of[x])) for x in outward[max(0, new[0] - 1):]]
    steps = np.diff(size)
    return bool(np.all(steps >= 0.0) or np.all(steps <= 0.0))


def _probed(samples: dict, plan: _Plan) -> bool:
    """Condition 2 of ``certify`` at the probes alone (where it is most likely to fail)."""
    of = plan.of
    bound = MARGIN * plan.ref.closest[0]
    for x in plan.probes:
        mine, theirs = samples[x], cast(float, of[x])
        if isinstance(mine, str) or not abs(mine - theirs) <= bound:
            return False
    return True


def _compare(samples: dict, plan: _Plan) -> list[tuple[float, float, str, float]] | None:
    """Conditions 1 and 2 of ``certify`` on the plan's samples: None where they fail, else
    the edges to locate anew, (a, b, "edge" (working end, failing end) or "reasons", the
    sign of the run beside it)."""
    of = plan.of
    edges: list[tuple[float, float, str, float]] = []
    zoned: set[float] = set()
    for sign, zone in plan.zones:
        w = [type(samples[x]) is not str for x in zone]
        if not (w[0] and not w[-1]) or w != sorted(w, reverse=True):
            return None  # the edge left its zone, or another one opened there
        i = w.index(False)
        if any(samples[x] != of[zone[-1]] for x in zone[i:]):
            return None  # another reason on the failing side
        edges.append((zone[i - 1], zone[i], "edge", sign))
        zoned |= set(zone)
    edges += [(a, b, "reasons", 0.0) for a, b in plan.reasons]
    D = {}
    for x in plan.xs:
        mine, theirs = samples[x], of[x]
        if isinstance(mine, str) or isinstance(theirs, str):
            if x not in zoned and mine != theirs:  # works where the reference fails, or
                return None                        # fails otherwise
            continue
        if not math.isfinite(mine) or math.copysign(1.0, mine) != math.copysign(1.0, theirs):
            return None
        D[x] = mine - theirs
    if not D:
        return None
    bound = max(abs(d) for d in D.values())
    wiggle = 0.0  # D's departure from the line through its coarse neighbours
    c = plan.coarse
    for a, m, b in zip(c[:-2], c[1:-1], c[2:]):
        if a in D and m in D and b in D:
            wiggle = max(wiggle, abs(D[m] - 0.5 * (D[a] + D[b])))
    if not bound + 2.0 * wiggle <= MARGIN * plan.ref.closest[0]:
        return None
    return edges
