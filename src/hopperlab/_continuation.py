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

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ._gait import PieceStability
from ._model import Model
from ._stride import StrideFailure, StrideMap

CORRECTOR_TOL = 1e-11
LOCATE_TOL = 1e-11


@dataclass(frozen=True)
class Problem:
    """F(x, p) = P_p(x) − x on the free coordinates ``free`` of x (the rest fixed at ``x_fixed``)."""

    build: Callable[[float], Model]
    x_fixed: np.ndarray
    free: tuple[int, ...]
    rtol: float = 1e-12

    def stride_map(self, p: float) -> StrideMap:
        return StrideMap(self.build(p), rtol=self.rtol, atol=self.rtol)

    def embed(self, xc) -> np.ndarray:
        x = self.x_fixed.copy()
        x[list(self.free)] = xc
        return x

    def residual(self, u, *, jacobian=True):
        """(F, ∂F/∂x, ∂F/∂p) at u = (x_free, p); ∂F/∂p by central differences."""
        xc, p = u[:-1], float(u[-1])
        x = self.embed(xc)
        idx = list(self.free)
        s = self.stride_map(p).evaluate(x, jacobian=jacobian)
        F = (s.x_next - x)[idx]
        if not jacobian:
            return F, None, None, s
        Fx = s.jacobian[np.ix_(idx, idx)] - np.eye(len(idx))
        hp = 1e-6 * max(1.0, abs(p))
        try:
            Fp = (self.stride_map(p + hp)(x)[idx] - self.stride_map(p - hp)(x)[idx]) / (2 * hp)
        except ValueError:  # at the edge of the parameter's range: one-sided
            Fp = (self.stride_map(p + hp)(x)[idx] - s.x_next[idx]) / hp
        return F, Fx, Fp, s


def _stability_of(problem: Problem):
    """The default stability evaluator: at u, the fixed point and the pieces of the stride
    map there, keyed by (leg, side)."""
    i_delta1 = problem.x_fixed.size - 2

    def pieces(u):
        x = problem.embed(u[:-1])
        s = problem.stride_map(float(u[-1])).evaluate(x, jacobian=True)
        return x, {(q.leg, q.side): PieceStability.of(q.leg, q.side, q.jacobian, i_delta1)
                   for q in s.pieces}

    return pieces


def _bialternate_minus_identity(B):
    """B ⊙ B − I for a square B: its determinant vanishes when λ_i λ_j = 1."""
    m = B.shape[0]
    pairs = [(p, q) for p in range(1, m) for q in range(p)]
    M = np.empty((len(pairs), len(pairs)))
    for a, (p, q) in enumerate(pairs):
        for b, (r, s) in enumerate(pairs):
            M[a, b] = B[p, r] * B[q, s] - B[p, s] * B[q, r]
    return M - np.eye(len(pairs))


def test_functions(piece: PieceStability) -> dict[str, float]:
    """ψ for each kind of unit-circle crossing of one piece, on its decoupled blocks."""
    J = piece.jacobian
    out = {}
    if piece.out_of_plane is not None:
        i1 = J.shape[0] - 2
        idx = [j for j in range(J.shape[0]) if j != i1]
        blocks = {"in-plane": J[np.ix_(idx, idx)]}
        a = J[i1, i1]
        out["+1 out-of-plane"] = a - 1.0
        out["flip out-of-plane"] = a + 1.0
    else:
        blocks = {"mixed": J}
    for name, B in blocks.items():
        n = B.shape[0]
        out[f"+1 {name}"] = float(np.linalg.det(B - np.eye(n)))
        out[f"flip {name}"] = float(np.linalg.det(B + np.eye(n)))
        if n >= 2:
            out[f"torus {name}"] = float(np.linalg.det(_bialternate_minus_identity(B)))
    return out


@dataclass(frozen=True)
class SpecialPoint:
    """A fold or an eigenvalue crossing of the unit circle located on a branch."""

    kind: str  # "fold", "+1", "flip" or "torus"
    block: str  # "in-plane", "out-of-plane" or "mixed"
    pieces: tuple[tuple[int, int], ...]  # the pieces (leg, side) it belongs to
    p: float
    x: np.ndarray
    eigenvalue: complex  # the crossing eigenvalue
    after_row: int  # located between rows after_row and after_row + 1
    residual: float


@dataclass(frozen=True)
class Branch:
    """A branch of gaits as data: one row per point."""

    model: str
    param: str
    p: np.ndarray  # (n,)
    x: np.ndarray  # (n, d) fixed points, (δ1, δ2) or (v, δ1, δ2)
    segment: np.ndarray  # (n,) int: how many folds lie before the row
    keys: tuple[tuple[int, int], ...]  # piece keys (leg, side), one per piece column
    eigenvalues: np.ndarray  # (n, P, m) complex, each piece's eigenvalues
    in_plane: np.ndarray  # (n, P, m−1) complex, NaN where mixed
    out_of_plane: np.ndarray  # (n, P) complex, NaN where mixed
    special: tuple[SpecialPoint, ...] = field(default=())

    @property
    def piece_radius(self) -> np.ndarray:
        """(n, P) spectral radius of each piece; NaN where that piece does not exist."""
        a = np.abs(self.eigenvalues)
        return np.where(np.all(np.isnan(a), axis=2), np.nan,
                        np.max(np.where(np.isnan(a), -np.inf, a), axis=2))

    @property
    def rho(self) -> np.ndarray:
        """Spectral radius of the least stable piece that exists, per row."""
        r = self.piece_radius
        return np.max(np.where(np.isnan(r), -np.inf, r), axis=1)

    @property
    def stable(self) -> np.ndarray:
        return self.rho < 1.0

    def __len__(self):
        return self.p.size


def trace(problem: Problem, p0: float, x0, p_min: float, p_max: float, *, direction: int = 1,
          h0: float | None = None, h_max: float | None = None, max_points: int = 400,
          progress: Callable[[str], None] | None = None) -> tuple[list[np.ndarray], str]:
    """Pseudo-arclength continuation from the solution (x0, p0) while p stays in
    [p_min, p_max]. Returns the points u = (x_free, p) and why it stopped."""
    span = p_max - p_min
    h = h0 or 0.01 * span
    h_max = h_max or 0.04 * span
    u = np.append(np.asarray(x0, dtype=float)[list(problem.free)], p0)
    F, Fx, Fp, _ = problem.residual(u)
    n = u.size
    # initial tangent: null vector of [Fx Fp], oriented by direction in p
    A = np.vstack([np.hstack([Fx, Fp[:, None]]), np.eye(n)[-1]])
    t = np.linalg.solve(A, np.eye(n)[-1])
    t *= direction / np.linalg.norm(t)
    points = [u]
    reason = "max_points"
    while len(points) < max_points:
        u_pred = u + h * t
        ok, u_new = _correct(problem, u_pred, t)
        if ok and (u_new[-1] < p_min or u_new[-1] > p_max):
            bound = p_min if u_new[-1] < p_min else p_max
            ok_b, u_b = _correct_at(problem, u_new, bound)
            if ok_b:
                points.append(u_b)
            reason = "range"
            break
        if ok:
            _, Fx, Fp, _ = problem.residual(u_new)
            A = np.vstack([np.hstack([Fx, Fp[:, None]]), t])
            t_new = np.linalg.solve(A, np.eye(n)[-1])
            t_new /= np.linalg.norm(t_new)
            if t_new @ t < 0.995 and h > 1e-4 * span:  # turning too fast: refine
                h *= 0.5
                continue
            u, t = u_new, t_new
            points.append(u)
            h = min(1.3 * h, h_max)
            if progress and len(points) % 20 == 0:
                progress(f"{len(points)} points, {problem.build(u[-1]).name} at p = {u[-1]:.5g}")
        else:
            h *= 0.5
            if h < 1e-7 * span:
                reason = "step_underflow"
                break
    return points, reason


def _newton(fun, u, max_iter=12, tol=CORRECTOR_TOL):
    for _ in range(max_iter):
        try:
            H, DH = fun(u)
        except (StrideFailure, ValueError, np.linalg.LinAlgError):
            return False, u
        try:
            du = np.linalg.solve(DH, -H)
        except np.linalg.LinAlgError:
            return False, u
        u = u + du
        if not np.all(np.isfinite(u)):
            return False, u
        if np.max(np.abs(du)) <= tol * (1 + np.max(np.abs(u))):
            return True, u
    return False, u


def _correct(problem, u_pred, t):
    def fun(u):
        F, Fx, Fp, _ = problem.residual(u)
        return np.append(F, t @ (u - u_pred)), np.vstack([np.hstack([Fx, Fp[:, None]]), t])
    return _newton(fun, u_pred)


def _correct_at(problem, u, p):
    def fun(v):
        F, Fx, _, _ = problem.residual(np.append(v, p))
        return F, Fx
    ok, v = _newton(fun, u[:-1])
    return ok, np.append(v, p)


def analyse(name: str, param: str, problem: Problem, points: list[np.ndarray],
            stability: Callable | None = None,
            progress: Callable[[str], None] | None = None) -> Branch:
    """Eigenvalues of every piece at every point, and the special points between them."""
    stability = stability or _stability_of(problem)
    evaluated = [stability(u) for u in points]
    rows = [r for _, r in evaluated]
    keys = tuple(sorted({k for r in rows for k in r}))
    n, P = len(points), len(keys)
    m = max(ps.eigenvalues.size for r in rows for ps in r.values())
    ev = np.full((n, P, m), np.nan + 0j)
    inp = np.full((n, P, m - 1), np.nan + 0j)
    out = np.full((n, P), np.nan + 0j)
    for i, r in enumerate(rows):
        for j, key in enumerate(keys):
            if key not in r:
                continue
            ps = r[key]
            ev[i, j] = ps.eigenvalues
            if ps.in_plane is not None:
                inp[i, j] = ps.in_plane
                out[i, j] = ps.out_of_plane
    # folds: the parameter turns; crossings: a test function changes sign
    special = []
    p = np.array([u[-1] for u in points])
    dp = np.diff(p)
    psis = [{key: test_functions(r[key]) for key in r} for r in rows]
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
                sp = _locate(problem, stability, points[i], points[i + 1], a[tf], b[tf], key, tf, i)
                if sp is not None:
                    special.append(sp)
    special = _merge(special)
    segment = np.zeros(n, dtype=int)
    for i in range(1, n):
        segment[i] = segment[i - 1] + (1 if i >= 2 and dp[i - 1] * dp[i - 2] < 0 else 0)
    xs = np.array([x for x, _ in evaluated])
    return Branch(name, param, p, xs, segment, keys, ev, inp, out, tuple(special))


def _merge(special):
    """One special point per kind and location: pieces that share it are listed together."""
    out = []
    for sp in sorted(special, key=lambda s: (s.after_row, s.kind, s.block, s.p)):
        prev = out[-1] if out else None
        if prev and prev.kind == sp.kind and prev.block == sp.block and abs(prev.p - sp.p) < 1e-7:
            out[-1] = SpecialPoint(prev.kind, prev.block, prev.pieces + sp.pieces, prev.p, prev.x,
                                   prev.eigenvalue, prev.after_row, max(prev.residual, sp.residual))
        else:
            out.append(sp)
    return out


def _locate(problem, stability, ua, ub, fa, fb, key, tf, row):
    """Newton on {F = 0, ψ = 0} from the linear interpolant of the bracket."""
    kind, block = tf.split(" ", 1)

    def psi(u):
        _, pieces = stability(u)
        if key not in pieces:
            raise ValueError(f"piece {key} does not exist at {u}")
        return test_functions(pieces[key])[tf]

    w = fa / (fa - fb)
    u0 = ua + w * (ub - ua)
    n = u0.size

    def fun(u):
        F, Fx, Fp, _ = problem.residual(u)
        h = 1e-6
        grad = np.array([(psi(u + h * e) - psi(u - h * e)) / (2 * h) for e in np.eye(n)])
        return np.append(F, psi(u)), np.vstack([np.hstack([Fx, Fp[:, None]]), grad])

    ok, u = _newton(fun, u0, max_iter=15, tol=LOCATE_TOL)
    lo, hi = sorted((ua[-1], ub[-1]))
    span = abs(ub[-1] - ua[-1]) + 1e-9
    if not ok or not (lo - span <= u[-1] <= hi + span):
        return None
    F, _, _, _ = problem.residual(u, jacobian=False)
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
    return SpecialPoint(kind, block, (key,), float(u[-1]), x, complex(lam_c),
                        row, float(np.max(np.abs(F))))


def follow(name: str, param: str, p_from: float, p_to: float, *, branch: str = "lower",
           start: float | None = None, fixed: dict | None = None,
           progress: Callable[[str], None] | None = None) -> Branch:
    """The branch of sagittal gaits of preset ``name`` through the gait on ``branch`` at
    ``start`` (default ``p_from``), continued in ``param`` both ways while it stays in
    [p_from, p_to], through folds.

    The roach is evaluated along the 3D-SLIP branch it is built from (paper §III-C): each
    point's roach retraces that point's 3D-SLIP gait.
    """
    from ._gait import find_gait
    from ._presets import preset

    fixed = dict(fixed or {})
    p_min, p_max = sorted((float(p_from), float(p_to)))
    if not p_min < p_max:
        raise ValueError(f"--from and --to must differ, got {p_from!r} and {p_to!r}")
    start = float(p_from if start is None else start)
    if not p_min <= start <= p_max:
        raise ValueError(f"start {start!r} lies outside [{p_min!r}, {p_max!r}]")
    traced = "slip3d" if name == "roach" else name

    def build(p):
        return preset(traced, **{**fixed, param: p})

    model0 = build(start)
    gait = find_gait(model0, branch=branch)
    d = gait.x.size
    free = ((d - 1,) if d == 2 else (0, d - 1)) if model0.mirror_symmetric else tuple(range(d))
    problem = Problem(build, gait.x.copy(), free)
    up = 1 if p_to >= p_from else -1
    points, _ = trace(problem, start, gait.x, p_min, p_max, direction=up, progress=progress)
    if p_min < start < p_max:
        back, _ = trace(problem, start, gait.x, p_min, p_max, direction=-up, progress=progress)
        points = back[:0:-1] + points
    stability = None
    if name == "roach":
        def stability(u):
            model = preset("roach", **{**fixed, param: float(u[-1])}, target_delta2=float(u[0]))
            P = StrideMap(model)
            g = find_gait(model, guess=[1.0, 0.0, float(u[0])], stride_map=P)
            return g.x, {(q.leg, q.side): q for q in g.pieces}
    return analyse(name, param, problem, points, stability, progress)
