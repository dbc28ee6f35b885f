"""Branch switching: the gaits a flip or an out-of-plane +1 creates, and their branches.

- At a flip (an eigenvalue −1 of the stride map P) a branch of period-2 gaits crosses the
  period-1 branch: fixed points of P ∘ P whose two touchdowns differ. At an in-plane flip of
  a sagittal gait they stay sagittal; at an out-of-plane one (RHex's upper branch) they
  weave, δ1 alternating in sign.
- At an out-of-plane +1 of a mirror-symmetric hopper the symmetry breaks: a pair of gaits
  with δ1 ≠ 0 (running steadily askew), mirror images of each other, leaves the sagittal
  branch (a pitchfork).

In both cases the new branch is a solution curve of F(x, s) = P^q(x) − x (q = 2 or 1) that
the old one's gaits solve too. Its first point is found by Newton on the bordered system
{F(x, s) = 0, m(x) = ε}, from the crossing displaced by ε along the crossing's eigenvector v,
with m a measure that vanishes on the whole old branch: m = v·(x − P(x)) / 2 at a flip (a
period-1 gait has x = P(x)), m = δ1 at a +1 (a sagittal gait has δ1 = 0). The branch is then
traced by pseudo-arclength continuation away from the crossing, and ends where m changes
sign (it has come back to the old branch) or the range ends.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..kernels.newton import newton
from .branch import Branch, SpecialPoint
from .continuation import GRAZES, GRAZING_DELTA2, Problem, analyse, graze_stop, stability_of, trace

EPSILON = (1e-3, 3e-4, 1e-4)  # m(x) of the first point, tried in turn
KINDS = {"flip": -1.0, "+1": 1.0}


def _eigenvector(J: np.ndarray, target: float) -> np.ndarray:
    w, V = np.linalg.eig(J)
    j = int(np.argmin(np.abs(w - target)))
    v = np.real(V[:, j])
    return v / np.linalg.norm(v)


def switch(parent: Problem, sp: SpecialPoint, *, param: str, max_points: int = 400,
           progress=None, half: str = "lower") -> Branch:
    """The branch created at ``sp`` (a flip or an out-of-plane +1 located on the branch
    of ``parent``): period-2 gaits at a flip, askew gaits at a +1. ``half``: the side of the
    parent's folds the crossing lies on, the new branch's label until a fold of its own."""
    if sp.kind not in KINDS or (sp.kind == "+1" and sp.block != "out-of-plane"):
        raise ValueError(f"no branch to switch onto at a {sp.kind} ({sp.block}): switching "
                         "needs a flip or an out-of-plane +1")
    d = parent.x_fixed.size
    s_star = (sp.p - parent.p_min) / parent.span
    x_star = np.asarray(sp.x, dtype=float)
    P = parent.stride_map(s_star)
    pieces = {(q.leg, q.side): q.jacobian for q in P.evaluate(x_star, jacobian=True).pieces}
    key = sp.pieces[0] if sp.pieces and sp.pieces[0] in pieces else next(iter(pieces))
    v = _eigenvector(pieces[key], KINDS[sp.kind])
    flip = sp.kind == "flip"
    free = parent.free if sp.block == "in-plane" else tuple(range(d))
    problem = Problem(parent.build, x_star.copy(), free, parent.p_min, parent.span,
                      parent.rtol, parent.atol, period=2 if flip else 1)
    idx = list(free)

    def measure(u) -> float:
        x = problem.embed(u[:-1])
        if not flip:
            return float(x[d - 2])
        return float(v @ (x - problem.stride_map(float(u[-1]))(x))) / 2

    u0 = _first_point(problem, measure, x_star, v, s_star, idx)
    if u0 is None:
        raise ValueError(f"no {'period-2' if flip else 'askew'} gait found beside the "
                         f"{sp.kind} ({sp.block}) at {param} = {sp.p:.10g}: Newton on "
                         f"{{P{'∘P' if flip else ''}(x) − x = 0, m(x) = ε}} did not converge")
    sign = np.sign(measure(u0))
    direction = _away(problem, measure, u0)
    what = "period-2" if flip else "askew"

    def _low(u):
        return float(np.min(problem.orbit(u)[:, -1]))

    def back(u):
        if np.sign(measure(u)) != sign:
            return (f"the {what} branch returns to the period-1 branch near "
                    f"{param} = {problem.p_of(u[-1]):.8g}")
        if _low(u) < GRAZING_DELTA2:
            return GRAZES
        return ""

    stability = stability_of(problem)
    if progress:
        progress(f"{what} gaits from the {sp.kind} ({sp.block}) at {param} = {sp.p:.8g}")
    points, rows, why = trace(problem, u0[-1], problem.embed(u0[:-1]), direction=direction,
                              stability=stability, max_points=max_points, progress=progress,
                              stop=back, h0=1e-3)  # small first steps: rows beside the crossing
    if why.startswith(f"the {what} branch returns"):
        points, rows = points[:-1], rows[:-1]  # the last point is past the old branch
    if why == GRAZES:
        why = graze_stop(problem, points, _low, f"the {what} branch",
                         "one of its touchdowns grazes", f"{param} = ")
    first = problem.build(problem.p_of(points[0][-1]))  # the hopper at the first row
    branch = analyse(first, param, problem, points, rows, stability, stops=(why,),
                     start_half=half, progress=progress)
    orbit = np.array([problem.orbit(u) for u in points])
    return replace(branch, period=problem.period, orbit=orbit,
                   origin=f"{what} gaits from the {sp.kind} ({sp.block}) at "
                          f"{param} = {sp.p:.10g}")


def _first_point(problem: Problem, measure, x_star, v, s_star, idx):
    """The new branch's point with m(x) = ε: Newton on {F = 0, m − ε = 0} from the crossing
    moved by ε along v (m's gradient by central differences); checked to be off the old
    branch."""
    for eps in EPSILON:
        def fun(u, eps=eps):
            F, Fx, Fs, _ = problem.residual(u)
            m = measure(u)
            grad = np.empty(u.size)
            for j in range(u.size):
                e = np.zeros(u.size)
                e[j] = 1e-7
                grad[j] = (measure(u + e) - measure(u - e)) / 2e-7
            return (np.append(F, m - eps),
                    np.vstack([np.hstack([Fx, Fs[:, None]]), grad]))

        # m ≈ a along x* + a v: a at a flip (P(x) ≈ x* − a v), a·v_δ1 at a +1
        a = eps if problem.period == 2 else eps / v[-2]
        start = np.append(x_star[idx] + a * v[idx], s_star)
        r = newton(fun, start, tol=1e-12, max_iter=30, accept=1e-10)
        if r.converged and abs(measure(r.x) - eps) <= 1e-9:
            return r.x
    return None


def _away(problem: Problem, measure, u0) -> int:
    """+1 or −1: the direction in s along the branch in which |m| grows."""
    _, Fx, Fs, _ = problem.residual(u0)
    n = u0.size
    A = np.vstack([np.hstack([Fx, Fs[:, None]]), np.eye(n)[-1]])
    t = np.linalg.solve(A, np.eye(n)[-1])
    t /= np.linalg.norm(t)
    h = 1e-5
    m0 = abs(measure(u0))
    return 1 if abs(measure(u0 + h * t)) > m0 else -1
