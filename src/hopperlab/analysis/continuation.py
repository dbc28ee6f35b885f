"""Branches of gaits: pseudo-arclength continuation of fixed points in one model parameter.

A branch is traced as a curve u = (x, p) of solutions of F(x, p) = P_p(x) − x = 0 (in the
sagittal coordinates when the model is mirror symmetric, so δ1 = 0 stays exact), through
folds. Along it, each smooth piece's eigenvalues are watched through test functions; a sign
change brackets a special point, which is then located by Newton on the augmented system
{F(x, p) = 0, ψ(x, p) = 0}:

- ``fold`` / ``+1``: an eigenvalue +1, ψ = det(B − I) (a fold when B is the sagittal block);
- ``flip``: an eigenvalue −1, ψ = det(B + I);
- ``torus``: a complex pair on the unit circle, ψ = det(B ⊙ B − I) (bialternate product).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..hoppers.family import family
from ..kernels.newton import newton
from ..kernels.status import StrideFailure
from ..maps import eigen
from ..maps.gait import PieceStability
from ..maps.stride import DEFAULT_ATOL, DEFAULT_RTOL, StrideMap
from ..model.model import Model
from ..util.progress import Progress
from .branch import Branch, SpecialPoint

CORRECTOR_TOL = 1e-11  # residual of the corrector and the locator
ROW_RESIDUAL = 1e-10  # every row's full fixed-point residual is at most this
PREDICTOR_ERROR = 0.1  # a step is refused when the corrector moves farther than this × h
TURN = 0.995  # ... or the tangent turns by more than acos(TURN)
EIGEN_STEP = 0.1  # ... or |λ| of a piece moves by more than this × max(1, |λ|)
GRAZING_DELTA2 = 1e-3  # a branch whose touchdowns graze (δ2 below this, rad) ends there
CREEP_STEP, CREEP_POINTS = 1e-5, 25  # ... and one whose last 25 steps were all below 1e-5
CREEP_WHY = "steps refused: the eigenvalues or the tangent change too fast"


@dataclass(frozen=True)
class Problem:
    """F(x, s) = P_p^period(x) − x on the free coordinates ``free`` of x (the rest fixed at
    ``x_fixed``), with the parameter scaled to s = (p − p_min) / span so that a step means the
    same in x and in p whatever the parameter's units."""

    build: Callable[[float], Model]
    x_fixed: np.ndarray
    free: tuple[int, ...]
    p_min: float = 0.0
    span: float = 1.0
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    period: int = 1  # F = P^period − x: a period-2 gait is a fixed point of P ∘ P
    _maps: dict = field(default_factory=dict, compare=False, repr=False)
    noun = "branch"

    def p_of(self, s) -> float:
        return self.p_min + float(s) * self.span

    def where(self, u) -> str:
        """The point u in words, for messages."""
        return f"{self.p_of(u[-1]):.8g}"

    def stride_map(self, s: float) -> StrideMap:
        """The stride map at s (the last few kept: locators come back to the same s)."""
        key = float(s)
        if key not in self._maps:
            if len(self._maps) >= 16:
                self._maps.clear()
            self._maps[key] = StrideMap(self.build(self.p_of(s)), rtol=self.rtol, atol=self.atol)
        return self._maps[key]

    def embed(self, xc) -> np.ndarray:
        x = self.x_fixed.copy()
        x[list(self.free)] = xc
        return x

    def apply(self, s: float, x) -> np.ndarray:
        """P^period(x) at s."""
        P = self.stride_map(s)
        for _ in range(self.period):
            x = P(x)
        return x

    def step(self, s: float, x) -> tuple[np.ndarray, np.ndarray]:
        """(P^period(x), its Jacobian: the product of the pieces the strides take) at s."""
        P = self.stride_map(s)
        y, J = P.step(x)
        for _ in range(self.period - 1):
            y, J_next = P.step(y)
            J = J_next @ J
        return y, J

    def orbit(self, u) -> np.ndarray:
        """(period, d): the touchdown states of the gait at u, the first one x."""
        x = self.embed(u[:-1])
        P = self.stride_map(float(u[-1]))
        out = [x]
        for _ in range(self.period - 1):
            out.append(P(out[-1]))
        return np.array(out)

    def residual(self, u, *, jacobian=True):
        """(F, ∂F/∂x, ∂F/∂s, None) at u = (x_free, s); ∂F/∂s by central differences."""
        xc, sv = u[:-1], float(u[-1])
        x = self.embed(xc)
        idx = list(self.free)
        if not jacobian:
            return (self.apply(sv, x) - x)[idx], None, None, None
        y, J = self.step(sv, x)
        Fx = J[np.ix_(idx, idx)] - np.eye(len(idx))
        return (y - x)[idx], Fx, self._dF_ds(x, sv, y[idx]), None

    def _dF_ds(self, x, sv, here):
        """∂F/∂s by a central difference; one-sided where one side leaves the parameter's
        range or makes the stride fail (a gait beside a failing edge), with smaller steps if
        need be."""
        idx = list(self.free)

        def at(s):
            try:
                return self.apply(s, x)[idx]
            except (StrideFailure, ValueError):
                return None

        hs = 1e-6 * max(1.0, abs(self.p_of(sv))) / self.span
        return difference(lambda d: at(sv + d), here, hs,
                          f"no stride near {self.p_of(sv):.10g} to take ∂F/∂p from: every "
                          "neighbouring parameter value fails")

    def fold_test(self, u) -> float:
        """det ∂F/∂x on the free coordinates: it changes sign where the branch folds."""
        x = self.embed(u[:-1])
        idx = list(self.free)
        J = self.step(float(u[-1]), x)[1]
        return float(np.linalg.det(J[np.ix_(idx, idx)] - np.eye(len(idx))))

    def full_residual(self, u) -> float:
        """max |P^period(x) − x| over every coordinate, the fixed ones included."""
        x = self.embed(u[:-1])
        return float(np.max(np.abs(self.apply(float(u[-1]), x) - x)))


def difference(at: Callable, here, h: float, failure: str):
    """A derivative from ``at(d)``, the value at a shift d (None where it cannot be had): a
    central difference, one-sided where one side fails (beside a failing edge), the step
    shrunk tenfold up to three times; StrideFailure(``failure``) where every try fails."""
    for _ in range(4):
        up, down = at(h), at(-h)
        if up is not None and down is not None:
            return (up - down) / (2 * h)
        if up is not None:
            return (up - here) / h
        if down is not None:
            return (here - down) / h
        h /= 10
    raise StrideFailure("nonfinite", failure)


def stability_of(problem: Problem):
    """The default stability evaluator: at u, the fixed point and the pieces of the map
    there, keyed by (leg, side) (a period-q map: by the q strides' (leg, side), each
    combination of their pieces one piece of the q-step map)."""
    i_delta1 = problem.x_fixed.size - 2

    def pieces(u):
        x = problem.embed(u[:-1])
        P = problem.stride_map(float(u[-1]))
        combos = {(): np.eye(x.size)}
        y = x
        for _ in range(problem.period):
            s = P.evaluate(y, jacobian=True)
            combos = {key + (q.leg, q.side): q.jacobian @ J for key, J in combos.items()
                      for q in s.pieces}
            y = s.x_next
        keys = list(combos)
        return x, dict(zip(keys, PieceStability.of_many(
            [(key[0], key[1], combos[key]) for key in keys], i_delta1)))

    return pieces


def test_functions(piece: PieceStability) -> dict[str, float]:
    """ψ for each kind of unit-circle crossing of one piece, on its decoupled blocks."""
    i1 = piece.jacobian.shape[0] - 2
    return {k: float(v) for k, v in
            eigen.test_functions(piece.jacobian, i1, piece.out_of_plane is not None).items()}


def _moduli(pieces: dict) -> dict:
    return {key: np.sort(np.abs(ps.eigenvalues)) for key, ps in pieces.items()}


def trace(problem: Problem, s0: float, x0, *, direction: int = 1, stability=None,
          h0: float = 0.01, h_max: float = 0.02, h_min: float = 1e-7, max_points: int = 400,
          progress: Progress | None = None, until_turn: bool = False,
          stop: Callable[[np.ndarray], str] | None = None):
    """Pseudo-arclength continuation from the solution (x0, s0) while s stays in [0, 1].

    A step is refused and halved when the corrector fails (a stride fails, the gait stops
    being forward), when the corrector lands farther than ``PREDICTOR_ERROR``·h from the
    predictor, when the tangent turns by more than acos(``TURN``) or when an eigenvalue of a
    piece moves by more than ``EIGEN_STEP`` (so no pair of crossings hides in one step).
    Returns the points u = (x_free, s), the stability at each (when ``stability`` is given)
    and why it stopped (``until_turn``: also at the first point past a fold, "turn";
    ``stop``: also at the first point where it returns a reason)."""
    stability = stability or stability_of(problem)
    h = h0
    u = np.append(np.asarray(x0, dtype=float)[list(problem.free)], s0)
    F, Fx, Fp, _ = problem.residual(u)
    n = u.size
    A = np.vstack([np.hstack([Fx, Fp[:, None]]), np.eye(n)[-1]])
    t = np.linalg.solve(A, np.eye(n)[-1])
    t *= direction / np.linalg.norm(t)
    points = [u]
    rows = [stability(u)]
    last_failure = ""
    creeping = 0  # accepted steps in a row shorter than CREEP_STEP
    while len(points) < max_points:
        if h < h_min:
            why = last_failure or "the corrector fails"
            return points, rows, (f"the {problem.noun} ends near {problem.where(u)}: no gait "
                                  f"can be continued beyond it ({why})")
        u_pred = u + h * t
        if not 0.0 <= u_pred[-1] <= 1.0:  # the step leaves the range: end on its bound
            bound = 0.0 if u_pred[-1] < 0.0 else 1.0
            if _end_on(problem, u + ((bound - u[-1]) / t[-1]) * t, bound, u, h, points, rows,
                       stability):
                return points, rows, "range"
            h *= 0.5
            continue
        r = _correct(problem, u_pred, t)
        if not r.converged:
            last_failure = r.reason
            h *= 0.5
            continue
        u_new = r.x
        err = float(np.linalg.norm(u_new - u_pred))
        if err > PREDICTOR_ERROR * h and h > 2 * h_min:
            h *= 0.5
            continue
        if u_new[-1] < 0.0 or u_new[-1] > 1.0:
            if _end_on(problem, u_new, 0.0 if u_new[-1] < 0.0 else 1.0, u, h, points, rows,
                       stability):
                return points, rows, "range"
            h *= 0.5
            continue
        try:
            _, Fx, Fp, _ = problem.residual(u_new)
            row = stability(u_new)
        except (StrideFailure, ValueError) as e:
            last_failure = str(e)
            h *= 0.5
            continue
        A = np.vstack([np.hstack([Fx, Fp[:, None]]), t])
        t_new = np.linalg.solve(A, np.eye(n)[-1])
        t_new /= np.linalg.norm(t_new)
        if h > 2 * h_min:
            if t_new @ t < TURN:
                h *= 0.5
                continue
            before, after = _moduli(rows[-1][1]), _moduli(row[1])
            jump = max([float(np.max(np.abs(before[k] - after[k])
                                     / np.maximum(1.0, np.maximum(before[k], after[k]))))
                        for k in before if k in after and before[k].shape == after[k].shape]
                       + [0.0])
            if jump > EIGEN_STEP and h > h0 / 64:
                h *= 0.5
                continue
            if _crossings(rows[-1][1], row[1]) > 1 and h > h0 / 1024:
                h *= 0.5  # two crossings of one piece in one step: a test function may not
                continue  # change sign (det(J − I) with two eigenvalues through +1)
        turned = until_turn and (u_new[-1] - u[-1]) * direction < 0
        u, t = u_new, t_new
        points.append(u)
        rows.append(row)
        if turned:
            return points, rows, "turn"
        why = stop(u) if stop is not None else ""
        if why:
            return points, rows, why
        if problem.embed(u[:-1])[-1] < GRAZING_DELTA2:
            return points, rows, graze_stop(problem, points, lambda w: problem.embed(w[:-1])[-1],
                                            f"the {problem.noun}", "its touchdowns graze")
        creeping = creeping + 1 if h < CREEP_STEP else 0
        if creeping >= CREEP_POINTS:
            return points, rows, (f"the {problem.noun} ends near {problem.where(u)}: its last "
                                  f"{CREEP_POINTS} steps were all shorter than {CREEP_STEP:g}, "
                                  "creeping towards an edge it cannot cross ("
                                  f"{last_failure or CREEP_WHY})")
        h = min(1.3 * h if err < 0.25 * PREDICTOR_ERROR * h else h, h_max)
        if progress and len(points) % 20 == 0:
            progress(f"{len(points)} points, at {problem.where(u)}")
    where = f"stopped after {max_points} points, at {problem.where(u)}"
    return points, rows, where + (f" (steps refused beside failing strides: {last_failure})"
                                  if last_failure else "")


def _crossings(before: dict, after: dict) -> int:
    """The most unit-circle crossings any one piece makes between two rows: its eigenvalues
    paired across the rows by the nearest match (every pairing of at most three), each pair
    whose modulus passes 1 counted (two that cross in opposite directions leave every test
    function's sign unchanged)."""
    from itertools import permutations

    most = 0
    for key in before.keys() & after.keys():
        a, b = before[key].eigenvalues, after[key].eigenvalues
        if a.shape != b.shape:
            continue
        pair = min(permutations(range(b.size)), key=lambda q: float(np.sum(np.abs(a - b[list(q)]))))
        most = max(most, int(np.sum((np.abs(a) - 1.0) * (np.abs(b[list(pair)]) - 1.0) < 0)))
    return most


def _end_on(problem, guess, bound, u, h, points, rows, stability) -> bool:
    """Correct ``guess`` onto the branch at the range's ``bound``; if that lands within two
    steps of the last point ``u``, append it as the branch's last row."""
    ok, u_b = correct_at(problem, guess, bound)
    if ok and np.linalg.norm(u_b - u) <= 2 * h:
        points.append(u_b)
        rows.append(stability(u_b))
        return True
    return False


def _correct(problem, u_pred, t):
    def fun(u):
        def jacobian():  # only where Newton steps from u
            _, Fx, Fp, _ = problem.residual(u)
            return np.vstack([np.hstack([Fx, Fp[:, None]]), t])
        return np.append(problem.residual(u, jacobian=False)[0], t @ (u - u_pred)), jacobian
    return newton(fun, u_pred, tol=CORRECTOR_TOL, max_iter=12, accept=ROW_RESIDUAL)


def trace_to(problem, u0, s_end, max_points: int = 200):
    """The branch through u0 followed (pseudo-arclength, through folds) until it reaches the
    parameter s_end: (the point there, or None if it turns back, ends or fails first; the
    first point past a fold where the parameter turns back, or None; the last point reached,
    rescaled to ``problem``)."""
    direction = 1 if s_end > u0[-1] else -1
    sub = Problem(problem.build, problem.x_fixed, problem.free,
                  problem.p_of(min(u0[-1], s_end)), abs(s_end - u0[-1]) * problem.span,
                  problem.rtol, problem.atol)
    v0 = np.append(u0[:-1], 0.0 if direction > 0 else 1.0)
    try:
        points, _, why = trace(sub, v0[-1], sub.embed(v0[:-1]), direction=direction,
                               stability=lambda u: (None, {}), max_points=max_points,
                               until_turn=True, h0=0.1, h_max=0.5)
    except (StrideFailure, ValueError, np.linalg.LinAlgError):
        return None, None, None
    s_of = [sub.p_of(u[-1]) for u in points]
    ds = np.diff(s_of) * direction
    turn = next((i for i in range(len(ds)) if ds[i] < 0), None)
    near = None
    if turn is not None:
        u = points[turn]
        near = np.append(u[:-1], (sub.p_of(u[-1]) - problem.p_min) / problem.span)
    end = points[-1]
    last = np.append(end[:-1], (sub.p_of(end[-1]) - problem.p_min) / problem.span)
    if why != "range" or turn is not None or abs(end[-1] - (1.0 if direction > 0 else 0.0)) > 1e-12:
        return None, near, last
    return np.append(end[:-1], s_end), None, last


def correct_at(problem, u, s):
    def fun(v):
        u = np.append(v, s)
        return problem.residual(u, jacobian=False)[0], lambda: problem.residual(u)[1]
    r = newton(fun, u[:-1], tol=CORRECTOR_TOL, max_iter=12, accept=ROW_RESIDUAL)
    return r.converged, np.append(r.x, s)


GRAZES = "grazes"  # a stop function's reason: the orbit's smallest δ2 is below GRAZING_DELTA2


def graze_stop(problem: Problem, points: list, low: Callable, noun: str, what: str,
               name: str = "") -> str:
    """The stop reason of a branch whose touchdowns come to graze, with its end located
    (``graze_end``) where that succeeds."""
    u = points[-1]
    found = graze_end(problem, points[-2], u, low) if len(points) >= 2 else None
    if found is None:
        return (f"{noun} ends near {problem.where(u)}, where {what} (δ2 = {low(u):.2g} < "
                f"{GRAZING_DELTA2:g} rad: the flight's apex at touchdown height)")
    p, err = found
    return (f"{noun} ends at {name}{p:.10g} (± {max(err, 1e-12):.1g}), where {what} (δ2 "
            "reaches 0: the flight's apex at touchdown height; its last row has δ2 = "
            f"{low(u):.2g} rad)")


def graze_end(problem: Problem, before: np.ndarray, u: np.ndarray,
              low: Callable[[np.ndarray], float]):
    """Where a branch whose touchdowns come to graze ends: the parameter at which the
    smallest touchdown δ2 of its orbit, ``low``, reaches 0 beyond the branch's last points
    ``before`` and ``u`` (where it fell below ``GRAZING_DELTA2``). The branch is corrected at
    fixed parameter (it does not fold here) where ``low`` is u's over 2, 4, 8 and 16 (secant
    iterations on the parameter); the parameter at low = 0 is the cubic through those five
    points (inverse interpolation: the parameter is smooth in δ2 through the graze), its
    error the cubic's difference from the quadratic through the last four. Returns (p at the
    graze, error estimate) or None where a correction fails."""
    pairs = [(low(u), float(u[-1]))]
    older = (low(before), float(before[-1]))
    cur = u
    for target in (pairs[0][0] / 2 ** i for i in range(1, 5)):
        (l_a, s_a), (l_b, s_b) = pairs[-1], older
        for _ in range(30):
            if l_a == l_b:
                return None
            s_new = s_a + (target - l_a) * (s_b - s_a) / (l_b - l_a)
            conv, w = correct_at(problem, cur, s_new)
            if not conv:
                return None
            l_b, s_b, l_a, s_a = l_a, s_a, low(w), s_new
            cur = w
            if abs(l_a - target) <= 1e-6 * target:
                break
        else:
            return None
        older = pairs[-1]
        pairs.append((l_a, s_a))
    from scipy.interpolate import BarycentricInterpolator

    ls = np.array([q[0] for q in pairs])
    ss = np.array([q[1] for q in pairs])
    s_star = float(BarycentricInterpolator(ls, ss)(0.0))
    s_quad = float(BarycentricInterpolator(ls[1:], ss[1:])(0.0))
    return problem.p_of(s_star), abs(s_star - s_quad) * problem.span


def analyse(model: Model, param: str, problem: Problem, points: list[np.ndarray], rows: list,
            stability: Callable, *, start: int = 0, start_half: str = "lower",
            stops: tuple[str, ...] = (),
            progress: Progress | None = None) -> Branch:
    """Eigenvalues of every piece at every point, the special points between them, and each
    row's side of the folds, counted from the start row (on ``start_half``). ``model`` is
    the hopper at the first point (``Branch.model``)."""
    name = model.name
    pieces = [r for _, r in rows]
    keys = tuple(sorted({k for r in pieces for k in r}))
    n, P = len(points), len(keys)
    m = max(ps.eigenvalues.size for r in pieces for ps in r.values())
    ev = np.full((n, P, m), np.nan + 0j)
    inp = np.full((n, P, m - 1), np.nan + 0j)
    out = np.full((n, P), np.nan + 0j)
    for i, r in enumerate(pieces):
        for j, key in enumerate(keys):
            if key not in r:
                continue
            ps = r[key]
            ev[i, j] = ps.eigenvalues
            if ps.in_plane is not None:
                inp[i, j] = ps.in_plane
                out[i, j] = ps.out_of_plane
    p = np.array([problem.p_of(u[-1]) for u in points])
    special = []
    psis = [{key: test_functions(r[key]) for key in r} for r in pieces]
    for i in range(n - 1):
        for key in keys:
            a, b = psis[i].get(key), psis[i + 1].get(key)
            if a is None or b is None:
                continue
            for tf in a:
                if tf not in b or not (a[tf] * b[tf] < 0):
                    continue
                if progress:
                    progress(f"locating {tf} of {name} near {param} = {p[i]:.4g}")
                sp = locate(problem, stability, points[i], points[i + 1], key, tf, i)
                if sp is not None:
                    special.append(sp)
    # where a piece appears or vanishes between two rows (a liftoff surface reached at zero
    # speed: the piece's Jacobian diverges there), located by bisection along the branch
    for i in range(n - 1):
        for key in sorted(set(pieces[i]) ^ set(pieces[i + 1])):
            if progress:
                progress(f"locating where piece {key} of {name} ends near {param} = {p[i]:.4g}")
            sp = locate_piece_edge(problem, stability, points[i], points[i + 1], key, i)
            if sp is not None:
                special.append(sp)
    # folds of the traced branch itself: det ∂F/∂x changes sign, or the parameter turns
    block = "in-plane" if len(problem.free) < problem.x_fixed.size else "mixed"
    dets = [problem.fold_test(u) for u in points]
    ds = np.diff([u[-1] for u in points])
    for i in range(n - 1):
        turn = i >= 1 and ds[i - 1] * ds[i] < 0 and not dets[i - 1] * dets[i] < 0
        if dets[i] * dets[i + 1] < 0 or turn:
            if progress:
                progress(f"locating the fold of {name} near {param} = {p[i]:.6g}")
            sp = _locate_fold(problem, points, i, dets, block)
            if sp is not None:
                special.append(sp)
    special = _merge(special)
    folds = sorted(sp.after_row for sp in special if sp.kind == "fold")
    segment = np.array([sum(1 for f in folds if f < i) for i in range(n)], dtype=int)
    other = {"lower": "upper", "upper": "lower"}
    half = np.array([start_half if (seg - segment[start]) % 2 == 0 else other[start_half]
                     for seg in segment])
    residual = np.array([problem.full_residual(u) for u in points])
    xs = np.array([x for x, _ in rows])
    return Branch(model, param, p, xs, segment, keys, ev, inp, out, tuple(special), half,
                  residual, stops)


def _merge(special):
    """One special point per kind and location: pieces that share it are listed together."""
    out = []
    for sp in sorted(special, key=lambda s: (s.after_row, s.kind, s.block, s.p)):
        prev = out[-1] if out else None
        if prev and {prev.kind, sp.kind} == {"fold", "+1"} and prev.block == sp.block == "mixed" \
                and abs(prev.p - sp.p) < 1e-7:  # a +1 of the whole map there is its fold
            prev = replace(prev, kind="fold", x=prev.x if prev.kind == "fold" else sp.x)
            sp = replace(sp, kind="fold")
        if prev and prev.kind == sp.kind and prev.block == sp.block and abs(prev.p - sp.p) < 1e-7:
            pieces = prev.pieces + tuple(k for k in sp.pieces if k not in prev.pieces)
            out[-1] = SpecialPoint(prev.kind, prev.block, pieces, prev.p, prev.x,
                                   prev.eigenvalue, prev.after_row, max(prev.residual, sp.residual))
        else:
            out.append(sp)
    return out


def _chord(problem, ua, ub):
    """τ ∈ [0, 1] ↦ the branch point on the plane normal to the chord ua → ub through
    ua + τ (ub − ua): between two neighbouring rows, a parametrisation of the branch."""
    chord = ub - ua
    t = chord / np.linalg.norm(chord)

    def at(tau):
        if tau <= 0.0:
            return ua
        if tau >= 1.0:
            return ub
        r = _correct(problem, ua + tau * chord, t)
        if not r.converged:
            raise ValueError(f"the branch cannot be corrected between the rows: {r.reason}")
        return r.x

    return at


def root_on_chord(problem, ua, ub, f):
    """The point between two rows where ``f`` (of a branch point) changes sign: Brent's method
    along the chord, every evaluation corrected onto the branch. Where ``f`` cannot be
    evaluated at one of Brent's trials (a piece that flickers off where legs lift within the
    simultaneity tolerance of each other, a stride that fails), bisection stepping around such
    points instead. None if that fails too."""
    from scipy.optimize import brentq  # here, not at import: scipy.optimize takes 0.2 s

    at = _chord(problem, ua, ub)
    try:
        tau = brentq(lambda tau: f(at(tau)), 0.0, 1.0, xtol=1e-13, rtol=4 * np.finfo(float).eps)
        return at(tau)
    except (StrideFailure, ValueError):
        pass
    try:
        lo, hi, f_lo, f_hi = 0.0, 1.0, f(ua), f(ub)
    except (StrideFailure, ValueError):
        return None
    while hi - lo > 1e-13:
        for shift in (0.0, 1e-3, -1e-3, 1e-2, -1e-2, 0.1, -0.1, 0.3, -0.3):
            mid = 0.5 * (lo + hi) + shift * (hi - lo)
            try:
                f_mid = f(at(mid))
                break
            except (StrideFailure, ValueError):
                continue
        else:  # f cannot be evaluated anywhere inside: the nearer end of the bracket
            break
        if f_mid * f_lo > 0:
            lo, f_lo = mid, f_mid
        else:
            hi, f_hi = mid, f_mid
    return at(lo) if abs(f_lo) < abs(f_hi) else at(hi)  # f was evaluated there


def _special_at(problem, stability, u, key, tf, row):
    kind, block = tf.split(" ", 1)
    x, pieces = stability(u)
    ps = pieces.get(key)
    if ps is None:
        return None
    if kind == "torus":
        lam = ps.in_plane if block == "in-plane" else ps.eigenvalues
        pair = [z for z in lam if abs(z.imag) > 1e-9 and abs(abs(z) - 1) < 1e-6]
        if not pair:
            return None  # λ_i λ_j = 1 with real eigenvalues: a neutral saddle, not a crossing
        lam_c = pair[0]
    else:
        target = 1.0 if kind == "+1" else -1.0
        pool = ([ps.out_of_plane] if block == "out-of-plane" else
                list(ps.in_plane) if block == "in-plane" else list(ps.eigenvalues))
        lam_c = min(pool, key=lambda z: abs(z - target))
        if kind == "+1" and block == "in-plane":
            kind = "fold"
    return SpecialPoint(kind, block, (key,), problem.p_of(u[-1]), x, complex(lam_c), row,
                        problem.full_residual(u))


def locate(problem, stability, ua, ub, key, tf, row):
    """The zero of the test function ``tf`` of piece ``key`` between two rows where it
    changes sign, on the branch."""
    def psi(u):
        _, pieces = stability(u)
        if key not in pieces:
            raise ValueError(f"piece {key} does not exist at {u}")
        return test_functions(pieces[key])[tf]

    u = root_on_chord(problem, ua, ub, psi)
    return None if u is None else _special_at(problem, stability, u, key, tf, row)


def locate_piece_edge(problem, stability, ua, ub, key, row, tol=1e-10):
    """The point between rows ``ua`` and ``ub`` where piece ``key`` (present at one, absent at
    the other) ends: bisection along the chord (``_chord``), on the side where it differs."""
    at = _chord(problem, ua, ub)
    gap = float(np.linalg.norm(ub - ua))
    here = key in stability(ua)[1]
    lo, hi = 0.0, 1.0
    try:
        while (hi - lo) * gap > tol:
            mid = 0.5 * (lo + hi)
            if (key in stability(at(mid))[1]) == here:
                lo = mid
            else:
                hi = mid
        u_edge = at(hi)
        x, _ = stability(u_edge)
    except (StrideFailure, ValueError):
        return None
    return SpecialPoint("piece", "mixed", (key,), problem.p_of(u_edge[-1]), x,
                        complex(np.nan, np.nan), row, problem.full_residual(u_edge))


def fold_newton(problem, u0):
    """The fold nearest ``u0``: Newton on {F(x, s) = 0, det ∂F/∂x = 0} in (x, s) (the
    determinant's gradient by central differences); None if it does not converge."""
    n = u0.size

    def fun(u):
        def jacobian():  # only where Newton steps from u
            _, Fx, Fp, _ = problem.residual(u)
            h = 1e-7
            grad = np.array([(problem.fold_test(u + h * e) - problem.fold_test(u - h * e))
                             / (2 * h) for e in np.eye(n)])
            return np.vstack([np.hstack([Fx, Fp[:, None]]), grad])
        return np.append(problem.residual(u, jacobian=False)[0], problem.fold_test(u)), jacobian

    try:
        r = newton(fun, u0, tol=CORRECTOR_TOL, max_iter=15, accept=ROW_RESIDUAL)
    except (StrideFailure, ValueError):
        return None
    return r.x if r.converged else None


def _locate_fold(problem, points, i, dets, block):
    """The fold between rows i and i + 1 (a sign change of det ∂F/∂x, located on the branch),
    or next to row i where the parameter turns (Newton on {F = 0, det ∂F/∂x = 0} from it)."""
    ua, ub = points[i], points[i + 1]
    if dets[i] * dets[i + 1] < 0:
        u = root_on_chord(problem, ua, ub, problem.fold_test)
    else:
        u = fold_newton(problem, ua)
        gap = max(float(np.linalg.norm(ub - ua)), float(np.linalg.norm(ua - points[i - 1])))
        if u is not None and min(np.linalg.norm(u - ua), np.linalg.norm(u - ub)) > 1.5 * gap:
            u = None
    return None if u is None else fold_at(problem, u, i, block)


def fold_at(problem, u, row, block) -> SpecialPoint:
    """The fold at the branch point u, with its eigenvalue nearest +1."""
    x = problem.embed(u[:-1])
    idx = list(problem.free)
    J = problem.step(float(u[-1]), x)[1][np.ix_(idx, idx)]
    lam = np.linalg.eigvals(J)
    return SpecialPoint("fold", block, (), problem.p_of(u[-1]), x,
                        complex(min(lam, key=lambda z: abs(z - 1.0))), row, problem.full_residual(u))


def retracing_stability(problem: Problem, fam, param: str, fixed: dict, rtol: float,
                        atol: float):
    """The stability evaluator of a family built around another one's gait (the roach,
    paper §III-C): at each point u of the traced branch, the hopper retracing that point's
    gait, and its own gait and pieces."""
    def pieces(u):
        p = problem.p_of(u[-1])
        g = fam.retraced_gait(problem.embed(u[:-1]), rtol=rtol, atol=atol, **fixed,
                              **{param: p})
        return g.x, {(q.leg, q.side): q for q in g.stability}

    return pieces


def builder(model, params: tuple[str, ...], fixed: dict):
    """(p, ...) ↦ Model: the family of ``model`` (a preset name, a model file, a Model or a
    Family) with ``fixed`` set and ``params`` at the values given; for a family that retraces
    another one's gait (the roach), the traced family, which ignores the parameters it does
    not have."""
    fam = family(model)
    fam.check_names({**fixed, **{name: 0.0 for name in params}})
    traced = family(fam.retraces) if fam.retraces else fam
    keep = set(traced.defaults) | {"stance_gravity", "liftoff", "alternate"}
    base = {k: v for k, v in fixed.items() if k in keep}
    own = [name in traced.defaults for name in params]
    return lambda *values: traced.model(**base, **{name: v for name, v, mine
                                                   in zip(params, values, own) if mine})
