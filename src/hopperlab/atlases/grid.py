"""Stability atlases: the gaits of both branches and their stability over a grid of design
parameters, with the exact boundaries between the grid's points.

The grid is the product of the axes. A *row* runs along the first axis with the others
fixed; rows are independent, so the atlas is the same however rows are grouped into tasks.
Along a row each branch is filled by continuation: every point starts the compiled Newton
from the row's gaits extrapolated (``_predict``), and a point is accepted only when Newton
converges, lands within ``JUMP`` of the prediction and on the same side of the fold (the sign
of det(∂F/∂x − I), in-plane where it decouples: conventions: branches). Where it is not, the branch is
followed by pseudo-arclength continuation from the point before (``_follow``). The full gait
discovery (the adaptive scan of ``maps.discovery``) runs at the start of a row, where the
followed gait ends, and wherever there is no gait, and labels its gaits lower / upper.

Between two neighbours of a row the continuation's locators find what changed, exactly:
a fold (the gait ends), an eigenvalue crossing the unit circle (+1, flip, torus, per piece and
block), a smooth piece that ends, or an edge where the gait is lost without a fold (its
strides start to fail). They are kept per row and branch in ``SLOTS`` slots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING, Sequence, cast

import numpy as np

from ..hoppers.family import Family, family
from ..kernels.batch import PARAMS
from ..kernels.status import CODES, NEWTON, NO_GAIT, OK, REASONS, StrideFailure
from ..maps import eigen
from ..maps.batch import Solver
from ..maps.stride import DEFAULT_ATOL, DEFAULT_RTOL, StrideMap
from ..util.checks import numbers_array, short
from . import robust as robustness  # (``robust`` is make_grid's argument)

if TYPE_CHECKING:
    from ..maps.discovery import Scan
    from ..maps.gait import Gait

STATUS = {**REASONS, NO_GAIT: "no_gait"}  # no gait here (beyond its fold): a result, not a failure
KINDS = ("fold", "+1", "flip", "torus", "piece", "edge")
BLOCKS = ("in-plane", "out-of-plane", "mixed")
SLOTS = 16  # boundary points kept per row and branch
JUMP = 0.05  # rad: a continued gait farther than this from its prediction is re-discovered
CERTIFY = True  # a point near a rootless full scan of its row is first offered its certificate
MAX_POINTS = 10**9
BRANCH_NAMES = ("lower", "upper")
# which boundaries each row locates: every fold, crossing and piece end ("all"); only where
# the gait appears, vanishes or changes stability ("stability": what a picture of the stable
# region needs, at a fraction of the cost for many-piece hoppers); none
BOUNDARIES = ("all", "stability", "none")


@dataclass(frozen=True)
class Grid:
    """What an atlas computes: the family, the axes (name, values) in order, the branches
    and the integration tolerances."""

    family: Family
    axes: tuple[tuple[str, tuple[float, ...]], ...]
    branches: tuple[str, ...] = BRANCH_NAMES
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    boundaries: str = "all"
    robust: robustness.Robustness | None = None  # steps and rough ground at each stable gait

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def row_values(self, row: int) -> dict[str, float]:
        idx = np.unravel_index(row, self.shape[1:]) if len(self.shape) > 1 else ()
        return {name: values[int(i)] for (name, values), i in zip(self.axes[1:], idx)}

    @cached_property
    def base(self):
        """The hopper at the grid's first point (its legs decide the state's and the pieces'
        sizes, which every point shares)."""
        first = {name: values[0] for name, values in self.axes}
        if self.family.retraces:
            return family(self.family.retraces).model(
                **{k: v for k, v in first.items() if k in family(self.family.retraces).defaults})
        return self.family.model(**first)

    @cached_property
    def dim(self) -> int:
        """2 for (δ1, δ2), 3 for (v, δ1, δ2)."""
        return 3 if self.family.retraces or not self.base.conservative else 2

    @cached_property
    def n_legs(self) -> int:
        return len(self.family.model().legs) if self.family.retraces else len(self.base.legs)


def make_grid(model, axes: dict, branches: Sequence[str] = BRANCH_NAMES, *,
              rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, fixed: dict | None = None,
              boundaries: str = "all", robust: robustness.Robustness | None = None) -> Grid:
    """The grid, every value checked: names the family has, at least one value per axis,
    distinct values in order along each axis, every value a valid hopper."""
    from ..maps.stride import check_tolerances

    check_tolerances("atlas", rtol, atol, 50.0)
    base = family(model)
    for name, value in (fixed or {}).items():
        if name in ("stance_gravity", "liftoff", "alternate"):
            continue
        try:
            base.check(name, value)
        except ValueError as e:
            raise ValueError(f"fixed {name}: {' '.join(str(e).split())}") from None
    fam = family(base, **(fixed or {}))
    if not isinstance(axes, dict) or not axes:
        raise ValueError("atlas axes must be a dict {name: values} with at least one axis")
    out = []
    for name, values in axes.items():
        if not isinstance(name, str) or name not in fam.parameters:
            raise ValueError(f"axis {name!r}: {fam.name} has no such parameter; its parameters "
                             f"are {', '.join(fam.parameters)}")
        if fixed and name in fixed:
            raise ValueError(f"axis {name}: it is also fixed to {fixed[name]!r}")
        vals = numbers_array(values)
        if vals is None:
            raise ValueError(f"axis {name}: {short(values)} must be numbers (no bools or "
                             "strings)")
        if vals.ndim > 1:
            raise ValueError(f"axis {name}: give a flat list of values, not shape {vals.shape}")
        vals = vals.ravel()
        if vals.size < 1:
            raise ValueError(f"axis {name}: give at least one value")
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"axis {name}: every value must be finite")
        d = np.diff(vals)
        if vals.size > 1 and not (np.all(d > 0) or np.all(d < 0)):
            raise ValueError(f"axis {name}: the values must be distinct and in increasing or "
                             "decreasing order")
        for v in (vals.min(), vals.max()) if name in PARAMS else vals:
            try:
                fam.check(name, float(v))
            except ValueError as e:
                raise ValueError(f"axis {name}: value {float(v):g} is not allowed: "
                                 f"{' '.join(str(e).split())}") from None
        out.append((name, tuple(float(v) for v in vals)))
    branches = tuple(branches)
    if not branches or len(set(branches)) != len(branches) or not set(branches) <= set(BRANCH_NAMES):
        raise ValueError(f"atlas branches = {branches!r}: give lower, upper or both, once each")
    if boundaries not in BOUNDARIES:
        raise ValueError(f"atlas boundaries = {boundaries!r} must be one of {', '.join(BOUNDARIES)}")
    if robust is not None and not isinstance(robust, robustness.Robustness):
        raise ValueError(f"robust = {robust!r} must be a Robustness (atlases.robust)")
    grid = Grid(fam, tuple(out), branches, float(rtol), float(atol), boundaries,
                robust if robust is not None and robust.wanted else None)
    if grid.size > MAX_POINTS:
        raise ValueError(f"the grid has {grid.size} points: at most {MAX_POINTS} in one atlas")
    return grid


@dataclass
class Point:
    """One branch's result at one grid point."""

    status: int
    x: np.ndarray | None = None  # (dim,)
    residual: float = math.nan
    pieces: tuple = ()  # ((leg, side, J (dim, dim)), ...), the stride's own piece first
    side: float | None = None  # the side of the fold (see _fold_side), once asked
    rediscovered: bool = False  # found by discovery after the gait before it was lost
    turn: np.ndarray | None = None  # where the gait followed to it turned back (a fold)
    last: np.ndarray | None = None  # where the gait followed to it ended


@dataclass(frozen=True)
class RowCrossing:
    """A special point located exactly on one row of an atlas (a fold, an eigenvalue's
    crossing, a piece's end, the edge of the map's domain): the ``boundary_*`` table's row. A
    curve of such points in two parameters is ``analysis.boundary.Boundary``."""

    kind: str
    block: str
    p: float  # the first axis's value
    delta2: float
    leg: int
    side: int
    eigenvalue: complex


class _Row:
    """One row's hopper as a function of the first axis: the compiled solver (one per row
    when the first axis is a Model field, else one per point), the discovery, and the
    continuation problem whose locators find the boundaries."""

    def __init__(self, grid: Grid, row: int):
        self.grid = grid
        self.values = grid.row_values(row)
        self.name, self.ps = grid.axes[0]
        fam = grid.family
        self.retraced = family(fam.retraces) if fam.retraces else None
        self.traced = self.retraced or fam
        keep = set(self.traced.defaults)
        self.traced_values = {k: v for k, v in self.values.items() if k in keep}
        self.moves = self.name in keep  # the traced hopper depends on the first axis
        self.batch = self.name in PARAMS
        self._solver = None
        self._at = (None, None)  # (j, solver) when every point has its own model
        self.references: dict[int, Scan] = {}  # the row's full scans without a root, by point
        self.first: Scan | None = None  # the first point's full scan, when run for the block

    def model(self, p):
        vals = dict(self.traced_values)
        if self.moves:
            vals[self.name] = p
        return self.traced.model(**vals)

    def solver(self, j):
        if self.batch or not self.moves:
            if self._solver is None:
                self._solver = Solver(self.model(self.ps[0]), self.grid.rtol, self.grid.atol)
            s = self._solver
            par = s.params(**{self.name: self.ps[j]}) if self.batch else s.par
            return s, par
        if self._at[0] != j:
            self._at = (j, Solver(self.model(self.ps[j]), self.grid.rtol, self.grid.atol))
        s = self._at[1]
        return s, s.par

    def solve(self, j, x0) -> Point:
        s, par = self.solver(j)
        full = np.asarray(x0, dtype=float)
        if full.size == 2:
            full = np.concatenate([[1.0], full])
        code, x, res, pieces = s.solve(full, par)
        if code != OK:
            return Point(code)
        if s.reduced:
            x, pieces = x[1:], tuple((l, sd, J[1:, 1:]) for l, sd, J in pieces)
        else:
            pieces = tuple(pieces)
        if s.model.mirror_symmetric and abs(x[-2]) <= 1e-12:
            x[-2] = 0.0
        return Point(OK, x, res, pieces)

    def discover(self, js: Sequence[int]) -> list[dict[str, Point]]:
        """The full gait discovery at each point of ``js``: the labelled gaits, or each
        branch's reason. Where the row's hoppers are mirror symmetric, the scans run in
        lockstep (``maps.gait.sagittal_scans``), and a point near one whose full scan found
        no root is first offered that scan's certificate (``maps.discovery.certify``): it
        has no gait when the certificate holds, else its own full scan decides."""
        problems = [self.solver(j) for j in js]
        scanned: Sequence[Scan | None] = [None] * len(js)
        if all(s.model.mirror_symmetric for s, _ in problems):
            scanned = self._scans(js, problems)
        return [self._discover(j, sc) for j, sc in zip(js, scanned)]

    def _scans(self, js: Sequence[int], problems) -> list[Scan]:
        """Each point's scan: certified against the nearest of the row's rootless full
        scans where that holds (all in one lockstep call), else its own full scan (all the
        rest in another). Where the row has no such scan yet, the first point's full scan
        runs first and serves the others."""
        from ..maps.gait import sagittal_certificates, sagittal_scans

        out: list[Scan | None] = [None] * len(js)

        def full(idx):
            ready = [i for i in idx if js[i] == 0 and self.first is not None]
            rest = [i for i in idx if i not in ready]
            scanned = [self.first] * len(ready) + (
                sagittal_scans([problems[i] for i in rest]) if rest else [])
            for i, sc in zip(ready + rest, scanned):
                out[i] = sc
                if not sc.roots:
                    self.references[js[i]] = sc

        todo = list(range(len(js)))
        if CERTIFY and not self.references:
            full(todo[:1])
            todo = todo[1:]
        if CERTIFY and todo and self.references:
            def nearest(i):
                return min(self.references, key=lambda r: (abs(self.ps[r] - self.ps[js[i]]), r))
            got = sagittal_certificates([problems[i] for i in todo],
                                        [self.references[nearest(i)] for i in todo])
            for i, sc in zip(todo, got):
                out[i] = sc
            todo = [i for i, sc in zip(todo, got) if sc is None]
        if todo:
            full(todo)
        return cast("list[Scan]", out)

    def _discover(self, j, scanned) -> dict[str, Point]:
        from ..maps.gait import GaitNotFound, sagittal_gaits

        gaits: list[Gait]
        if scanned is not None and not scanned.roots:
            gaits, sc = [], scanned  # no root: no gait to solve for
        else:
            P = StrideMap(self.model(self.ps[j]), rtol=self.grid.rtol, atol=self.grid.atol)
            try:
                gaits, sc = sagittal_gaits(P, scanned=scanned)
            except GaitNotFound:
                return {b: Point(NEWTON) for b in BRANCH_NAMES}
        found = {g.branch: Point(OK, g.x.copy(), g.residual,
                                 tuple((q.leg, q.side, q.jacobian) for q in g.stability))
                 for g in gaits if g.branch in BRANCH_NAMES}
        missing = NO_GAIT
        if not gaits and sc.failures:  # every stride fails: the failure is the result
            covered = sum(b - a for a, b, _ in sc.failures)
            if covered >= 0.99 * (sc.hi - sc.lo):
                longest = max(sc.failures, key=lambda f: f[1] - f[0])[2]
                missing = CODES.get(longest, NO_GAIT)
        return {b: found.get(b, Point(missing)) for b in BRANCH_NAMES}


def _fold_side(point: Point) -> float:
    """sign det(B − I) of the stride's own piece, B its in-plane block where it decouples
    (kept on the point: each is asked twice)."""
    if point.side is None:
        J = point.pieces[0][2]
        i1 = J.shape[0] - 2
        if eigen.decoupled(J, i1):
            others = [j for j in range(J.shape[0]) if j != i1]
            J = J[np.ix_(others, others)]
        n = J.shape[0]
        det = J[0, 0] - 1.0 if n == 1 else float(np.linalg.det(J - np.eye(n)))
        point.side = float(np.sign(det))
    return point.side


def _first_scans(grid: Grid, rows: Sequence[int]) -> dict[int, _Row]:
    """The rows of a block with the full scans of their first points run in lockstep (where
    every row's first hopper is mirror symmetric): each scan is the one the row would run
    alone (``maps.discovery.scans``), in one compiled call per stage for the whole block."""
    from ..maps.gait import sagittal_scans

    prepared = {row: _Row(grid, row) for row in rows}
    problems = [r.solver(0) for r in prepared.values()]
    if len(problems) < 2 or not all(s.model.mirror_symmetric for s, _ in problems):
        return prepared
    for r, sc in zip(prepared.values(), sagittal_scans(problems)):
        r.first = sc
    return prepared


def fill_row(grid: Grid, row: int, r: _Row | None = None
             ) -> tuple[dict[str, list[Point]], dict[str, list[RowCrossing]]]:
    """Every branch's gaits along one row, and the boundaries between its points (``r``:
    the row, prepared by ``_first_scans``)."""
    r = r or _Row(grid, row)
    N = len(r.ps)
    found: dict[int, dict[str, Point]] = {}
    run = {"last": -2, "width": 1}

    def discovered(j):
        # a run of points asking for discovery one after another (beyond a fold, where
        # there is no gait) is discovered ahead in windows of doubling width, in lockstep:
        # at most the run's own length is discovered past its end
        if j not in found:
            run["width"] = 2 * run["width"] if run["last"] == j - 1 else 1
            js = [i for i in range(j, min(N, j + run["width"])) if i not in found]
            found.update(zip(js, r.discover(js)))
        run["last"] = j
        return found[j]

    # without mirror symmetry a gait's name is its own discovery's (``maps.gait._asymmetric_gaits``):
    # a branch continued along the row may change its name, so every point is named where it
    # is, and the atlas does not depend on the order or direction of its axes
    named = not r.model(r.ps[0]).mirror_symmetric
    traced = {}
    for b in grid.branches:
        pts: list[Point] = []
        for j in range(N):
            prev = pts[j - 1] if j >= 1 and pts[j - 1].status == OK else None
            point = cand = None
            if prev is not None:
                pred = _predict(r.ps, pts, j)
                cand = r.solve(j, pred)
                if (cand.status == OK and np.max(np.abs(cand.x - pred)) <= JUMP
                        and cand.pieces and _fold_side(cand) == _fold_side(prev)):
                    point = cand
            turn = last = None
            # cand is a Point wherever prev is not None
            if point is None and prev is not None and (cast(Point, cand).status == OK
                                                       or discovered(j)[b].status == OK):
                # Newton failed or went elsewhere, and the label still names a gait here (a
                # big step, or a fold between and another gait): follow the branch
                point, turn, last = _follow(r, j, prev)
            if point is not None and named and not _same(point, discovered(j)[b]):
                point = None  # a continued gait that the point's own discovery names otherwise
            if point is None:
                point = discovered(j)[b]
                if prev is not None:  # the gait followed from j − 1 ends before j
                    point = replace(point, rediscovered=True, turn=turn, last=last)
            pts.append(point)
        traced[b] = pts
    if grid.family.retraces:
        points = {b: [_retrace(r, j, p) for j, p in enumerate(traced[b])] for b in grid.branches}
    else:
        points = traced
    bounds = {b: _boundaries(r, traced[b], points[b]) for b in grid.branches}
    return points, bounds


def _same(a: Point, b: Point) -> bool:
    # a point whose status is OK has its gait x
    return a.status == OK and b.status == OK and np.max(np.abs(cast(np.ndarray, a.x) - b.x)) <= 1e-8


def _predict(ps, pts: list[Point], j: int) -> np.ndarray:
    """The gait at point j extrapolated from the run of gaits before it: the polynomial
    through the last one, two or three (quadratic: one Newton step usually lands within the
    tolerance, so a seeded point costs two strides with their Jacobian)."""
    run = 0
    while run < 3 and j - run - 1 >= 0 and pts[j - run - 1].status == OK:
        run += 1
    idx = range(j - run, j)
    pred = np.zeros_like(pts[j - 1].x)
    for a in idx:  # Lagrange's form
        w = 1.0
        for b in idx:
            if b != a:
                w *= (ps[j] - ps[b]) / (ps[a] - ps[b])
        pred += w * cast(np.ndarray, pts[a].x)  # the run's points are OK: they have x
    return pred


def _retrace(r: _Row, j: int, slip: Point) -> Point:
    """The retracing hopper (the roach) built on the traced gait at point j, and its gait."""
    from ..maps.gait import GaitNotFound

    if slip.status != OK:
        return slip
    assert slip.x is not None  # a point whose status is OK has its gait x
    d2 = float(slip.x[-1])
    values = {**r.values, r.name: r.ps[j]}
    try:
        g = r.grid.family.retraced_gait(slip.x, rtol=r.grid.rtol, atol=r.grid.atol, **values)
    except (GaitNotFound, StrideFailure, ValueError):
        try:
            m = r.grid.family.model(**values, target_delta2=d2)
        except (GaitNotFound, StrideFailure, ValueError):
            return Point(NEWTON)
        try:  # the stride from the retraced state says why, when it fails
            StrideMap(m, rtol=r.grid.rtol, atol=r.grid.atol)(np.array([1.0, 0.0, d2]))
        except StrideFailure as e:
            return Point(CODES.get(e.reason, NEWTON))
        return Point(NEWTON)
    return Point(OK, g.x.copy(), g.residual, tuple((q.leg, q.side, q.jacobian) for q in g.stability))


def _problem(r: _Row, point: Point, ends):
    """The continuation problem along the row through ``point``'s gait (traced hopper), on
    the sagittal coordinates when the hopper is mirror symmetric at both ``ends``."""
    from ..analysis.continuation import Problem

    assert point.x is not None  # only points with a gait (status OK) are continued
    d = point.x.size
    sagittal = point.x[-2] == 0.0 and all(r.model(p).mirror_symmetric for p in ends)
    free = ((d - 1,) if d == 2 else (0, d - 1)) if sagittal else tuple(range(d))
    lo, hi = min(r.ps), max(r.ps)
    span = (hi - lo) or 1.0
    return Problem(r.model, point.x.copy(), free, lo, span, r.grid.rtol, r.grid.atol)


def _u(problem, r: _Row, j: int, point: Point):
    assert point.x is not None  # only points with a gait (status OK) are continued
    return np.append(point.x[list(problem.free)], (r.ps[j] - problem.p_min) / problem.span)


def _boundaries(r: _Row, traced: list[Point], points: list[Point]) -> list[RowCrossing]:
    """What changes between neighbours j, j + 1 of one branch, located on the branch."""
    from ..analysis.continuation import (
        fold_at,
        fold_newton,
        locate,
        locate_piece_edge,
        retracing_stability,
        stability_of,
    )

    if len(r.ps) < 2 or not r.moves or r.grid.boundaries == "none":
        return []
    psis = _test_functions(points)
    out: list[RowCrossing] = []
    for j in range(len(r.ps) - 1):
        a, b = traced[j], traced[j + 1]
        if a.status != OK and b.status != OK:
            continue
        ends = a.status != OK or b.status != OK or b.rediscovered  # the gait ends before j + 1
        pa, pb = points[j], points[j + 1]
        keys_a, keys_b = psis[j], psis[j + 1]
        compare = (pa.status == OK and pb.status == OK and not (
            r.grid.boundaries == "stability" and _stable(pa) == _stable(pb)))
        crossings = [(key, tf) for key in sorted(set(keys_a) & set(keys_b))
                     for tf in keys_a[key] if tf in keys_b[key]
                     and keys_a[key][tf] * keys_b[key][tf] < 0] if compare else []
        changed = sorted(set(keys_a) ^ set(keys_b)) if compare else []
        if not (ends or crossings or changed):
            continue
        here = a if a.status == OK else b
        problem = _problem(r, here, (r.ps[j], r.ps[j + 1]))
        block = "in-plane" if len(problem.free) < problem.x_fixed.size else "mixed"
        if ends and a.status == OK and b.status == OK and b.turn is None and b.last is None:
            found, b.turn, b.last = _follow(r, j + 1, a)  # where the followed gait ended
            if found is not None and np.max(np.abs(found.x - b.x)) <= 1e-8:
                ends = b.rediscovered = False
        if ends:
            k = j if a.status == OK else j + 1
            u0 = _u(problem, r, k, here)
            u = fold_newton(problem, b.turn if b.turn is not None else u0)
            lo, hi = sorted((r.ps[j], r.ps[j + 1]))
            if u is not None and lo <= problem.p_of(u[-1]) <= hi:
                sp = fold_at(problem, u, j, block)
                out.append(RowCrossing("fold", block, sp.p, float(sp.x[-1]), -1, -1, sp.eigenvalue))
            elif b.status == OK and a.status == OK and b.last is not None:  # it ended there
                x = problem.embed(b.last[:-1])
                out.append(RowCrossing("edge", "mixed", problem.p_of(b.last[-1]), float(x[-1]),
                                    -1, -1, complex(np.nan, np.nan)))
            else:
                out.append(_edge(problem, r, k, j + 1 if k == j else j, u0))
            if a.status != OK or b.status != OK:
                continue
        if not (crossings or changed):
            continue
        if r.grid.family.retraces:
            stability = retracing_stability(problem, r.grid.family, r.name, r.values,
                                            r.grid.rtol, r.grid.atol)
        else:
            stability = stability_of(problem)
        ua, ub = _u(problem, r, j, a), _u(problem, r, j + 1, b)
        for key, tf in crossings:
            sp = locate(problem, stability, ua, ub, key, tf, j)
            if sp is not None:
                out.append(RowCrossing(sp.kind, sp.block, sp.p, float(sp.x[-1]), key[0], key[1],
                                    sp.eigenvalue))
        for key in changed:
            sp = locate_piece_edge(problem, stability, ua, ub, key, j)
            if sp is not None:
                out.append(RowCrossing("piece", "mixed", sp.p, float(sp.x[-1]), key[0], key[1],
                                    sp.eigenvalue))
    return out


def _follow(r: _Row, j: int, prev: Point):
    """The gait at j on the branch through ``prev`` (at j − 1), by pseudo-arclength
    continuation through any fold between: (the point or None, where the branch turned back,
    where it ended) — the last two say where the gait followed from j − 1 ends."""
    from ..analysis.continuation import trace_to

    problem = _problem(r, prev, (r.ps[j - 1], r.ps[j]))
    u, turn, last = trace_to(problem, _u(problem, r, j - 1, prev),
                              (r.ps[j] - problem.p_min) / problem.span)
    if u is None:
        return None, turn, last
    cand = r.solve(j, problem.embed(u[:-1]))
    if cand.status != OK or np.max(np.abs(cand.x - problem.embed(u[:-1]))) > 1e-8:
        return None, turn, last
    return cand, None, None


def _stable(point: Point) -> bool:
    return all(np.max(np.abs(np.linalg.eigvals(J))) < 1.0 for _, _, J in point.pieces)


def _test_functions(points: list[Point]) -> list[dict]:
    """Per point, {piece key: {test function: value}}, split into in-plane and out-of-plane
    as :class:`PieceStability` splits them; evaluated on all the row's pieces at once."""
    items = [(j, (leg, side), J) for j, p in enumerate(points) if p.status == OK
             for leg, side, J in p.pieces]
    out: list[dict] = [{} for _ in points]
    if not items:
        return out
    J = np.array([J for _, _, J in items])
    i1 = J.shape[-1] - 2
    split = eigen.decoupled(J, i1)
    assert isinstance(split, np.ndarray)  # J is a stack (items is not empty): an array
    for flag in (True, False):
        idx = np.nonzero(split == flag)[0]
        if idx.size:
            tfs = eigen.test_functions(J[idx], i1, flag)
            for n, i in enumerate(idx):
                j, key, _ = items[i]
                out[j][key] = {name: float(v[n]) for name, v in tfs.items()}
    return out


def _edge(problem, r: _Row, k: int, k_lost: int, u0) -> RowCrossing:
    """Where the branch through point k is lost towards point k_lost without a fold (its
    strides start to fail): bisection in the first axis, each point corrected from the last
    one kept, to 1e-9 of the axis's span."""
    from ..analysis.continuation import correct_at

    s_good, s_bad = u0[-1], (r.ps[k_lost] - problem.p_min) / problem.span
    u_good = u0
    while abs(s_bad - s_good) > 1e-9:
        s_mid = 0.5 * (s_good + s_bad)
        try:
            ok, u = correct_at(problem, u_good, s_mid)
            ok = ok and float(np.max(np.abs(u[:-1] - u_good[:-1]))) <= JUMP  # the same gait
        except (StrideFailure, ValueError):
            ok = False
        if ok:
            s_good, u_good = s_mid, u
        else:
            s_bad = s_mid
    x = problem.embed(u_good[:-1])
    return RowCrossing("edge", "mixed", problem.p_of(s_good), float(x[-1]), -1, -1,
                    complex(np.nan, np.nan))


# ---- arrays -------------------------------------------------------------------------------

def _merged(bounds: list[RowCrossing]) -> list[RowCrossing]:
    """In order of p, one entry per boundary: the same crossing of mirror-image pieces (the
    kangaroo's two legs) is kept once, with its first piece."""
    out: list[RowCrossing] = []
    for z in sorted(bounds, key=lambda z: (z.p, z.kind, z.block, z.leg, z.side)):
        if any(o.kind == z.kind and o.block == z.block and abs(o.p - z.p) <= 1e-9
               and (np.isnan(z.eigenvalue) or abs(o.eigenvalue - z.eigenvalue) <= 1e-8)
               for o in out):
            continue
        out.append(z)
    return out


def block_arrays(grid: Grid, rows: Sequence[int]) -> dict[str, np.ndarray]:
    """The atlas variables for ``rows``: point variables (rows, N0, branch, ...) and boundary
    variables (rows, branch, slot)."""
    R, N, B = len(rows), grid.shape[0], len(grid.branches)
    d, P = grid.dim, 2 * grid.n_legs
    nan = np.nan
    a = {
        "status": np.full((R, N, B), NO_GAIT, dtype=np.int8),
        "x": np.full((R, N, B, d), nan),
        "residual": np.full((R, N, B), nan),
        "n_pieces": np.zeros((R, N, B), dtype=np.int8),
        "piece_leg": np.full((R, N, B, P), -1, dtype=np.int8),
        "piece_side": np.full((R, N, B, P), -1, dtype=np.int8),
        "jacobian": np.full((R, N, B, P, d, d), nan),
        "boundary_kind": np.full((R, B, SLOTS), -1, dtype=np.int8),
        "boundary_block": np.full((R, B, SLOTS), -1, dtype=np.int8),
        "boundary_p": np.full((R, B, SLOTS), nan),
        "boundary_delta2": np.full((R, B, SLOTS), nan),
        "boundary_leg": np.full((R, B, SLOTS), -1, dtype=np.int8),
        "boundary_side": np.full((R, B, SLOTS), -1, dtype=np.int8),
        "boundary_eigenvalue": np.full((R, B, SLOTS), complex(nan, nan)),
        "boundary_count": np.zeros((R, B), dtype=np.int16),
    }
    prepared = _first_scans(grid, rows)
    for i, row in enumerate(rows):
        points, bounds = fill_row(grid, row, prepared.get(row))
        for ib, b in enumerate(grid.branches):
            for j, p in enumerate(points[b]):
                a["status"][i, j, ib] = p.status
                if p.status != OK:
                    continue
                a["x"][i, j, ib] = p.x
                a["residual"][i, j, ib] = p.residual
                a["n_pieces"][i, j, ib] = len(p.pieces)
                for q, (leg, side, J) in enumerate(p.pieces):
                    a["piece_leg"][i, j, ib, q] = leg
                    a["piece_side"][i, j, ib, q] = side
                    a["jacobian"][i, j, ib, q] = J
            bs = _merged(bounds[b])
            a["boundary_count"][i, ib] = len(bs)
            for s, z in enumerate(bs[:SLOTS]):
                a["boundary_kind"][i, ib, s] = KINDS.index(z.kind)
                a["boundary_block"][i, ib, s] = BLOCKS.index(z.block)
                a["boundary_p"][i, ib, s] = z.p
                a["boundary_delta2"][i, ib, s] = z.delta2
                a["boundary_leg"][i, ib, s] = z.leg
                a["boundary_side"][i, ib, s] = z.side
                a["boundary_eigenvalue"][i, ib, s] = z.eigenvalue
    a = derived(grid, a)
    a.update(robustness.arrays(grid, rows, a))
    return a


def derived(grid: Grid, a: dict) -> dict[str, np.ndarray]:
    """Eigenvalues, their split, spectral radius and stability from the Jacobians."""
    J = a.pop("jacobian")
    d = J.shape[-1]
    i1 = d - 2
    have = ~np.isnan(J[..., 0, 0])
    Jz = np.where(have[..., None, None], J, 0.0)
    w, inp, out, _ = eigen.spectrum(Jz, i1)
    nanc = complex(np.nan, np.nan)
    w = np.where(have[..., None], w, nanc)
    inp = np.where(have[..., None], inp, nanc)
    out = np.where(have, out, nanc)
    radius = np.where(have, np.abs(w[..., 0]), -np.inf).max(axis=-1)
    ok = a["status"] == OK
    a["spectral_radius"] = np.where(ok, radius, np.nan)
    a["stable"] = ok & (radius < 1.0)
    a["eigenvalues"] = w
    a["in_plane"] = inp
    a["out_of_plane"] = out
    return a
