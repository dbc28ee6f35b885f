"""Newton's method with backtracking: the one iteration behind gaits, batches and continuation.

This is its Python form, for continuation's augmented systems; its compiled form
(``kernels.batch.newton_kernel``: the same iteration with the same constants, on the stride map itself) serves
``find_gait``, the batches and the atlases.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .status import StrideFailure

NEWTON_TOL = 1e-12  # max-norm residual at which an iteration has converged
ACCEPT_TOL = 1e-9  # the largest residual still called a solution when iterations run out
MAX_ITER = 40
BACKTRACKS = 12  # step halvings tried when a full step fails or does not reduce the residual
# A fixed point is a gait only if it touches down from a flight. Strides that touch down at
# the flight's apex and graze the leg (δ2 → 0, often sliding sideways with |δ1| near π/2)
# map onto themselves to rounding without being strides: a near-continuum of false fixed
# points with an eigenvalue near +1 and another of modulus in the thousands. A converged
# point is rejected when its flight rises less than RISE_MIN above touchdown height
# ((v sin δ2)² / 2g, in L0: 100 times the stance integrator's tolerance, so the touchdown
# cannot be told from a graze), when its stance time is at rounding scale (≤ GRAZE), or when
# its residual is not small against δ2 (> GRAZE_REL · δ2: not resolved in the coordinate
# that defines it).
RISE_MIN = 1e-10  # L0
GRAZE = 1e-8  # L0 / v0
GRAZE_REL = 1e-3


def _needed(jac, norm: float, tol: float):
    """The Jacobian at a point of residual ``norm``: None where it has converged (no step is
    taken from there), else ``jac`` (called, if it is a function)."""
    if norm <= tol:
        return None
    return jac() if callable(jac) else jac


@dataclass(frozen=True)
class NewtonResult:
    x: np.ndarray
    residual: float  # max norm of fun(x)
    iterations: int
    converged: bool
    reason: str  # "" when converged, else why it stopped


def newton(fun: Callable, x0, *, tol: float = NEWTON_TOL, max_iter: int = MAX_ITER,
           accept: float = ACCEPT_TOL) -> NewtonResult:
    """Solve fun(x) = 0, where fun(x) returns (residual, Jacobian) and raises
    :class:`StrideFailure` or ``ValueError`` outside its domain. Each step is halved until the
    residual's max norm decreases; converged when it is ≤ ``tol`` (or ≤ ``accept`` when the
    residual stops decreasing at rounding). The Jacobian may be a function of no arguments
    that gives it: it is called only where a step is taken from x (not at the point that
    converges), and a trial point whose Jacobian fails is refused as one whose residual does."""
    x = np.array(x0, dtype=float)
    try:
        res, jac = fun(x)
        norm = float(np.max(np.abs(res)))
        jac = _needed(jac, norm, tol)
    except (StrideFailure, ValueError) as e:
        return NewtonResult(x, np.inf, 0, False, f"the first evaluation fails ({e})")
    for it in range(max_iter + 1):
        if norm <= tol:
            return NewtonResult(x, norm, it, True, "")
        if it == max_iter:
            break
        if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(res))):
            return NewtonResult(x, norm, it, False, "the Jacobian is not finite")
        try:
            dx = np.linalg.solve(jac, -res)
        except np.linalg.LinAlgError:
            return NewtonResult(x, norm, it, norm <= accept, "the Jacobian is singular")
        lam = 1.0
        failed = ""
        for _ in range(BACKTRACKS):
            x_try = x + lam * dx
            try:
                res_try, jac_try = fun(x_try)
                n_try = float(np.max(np.abs(res_try)))
                if n_try < norm or n_try <= tol:
                    jac_try = _needed(jac_try, n_try, tol)
                    break
            except (StrideFailure, ValueError) as e:
                failed = getattr(e, "reason", "") or str(e)
            lam *= 0.5
        else:  # no step reduces the residual: at rounding, or lost
            why = "no step reduces the residual" + (f" (trial strides fail: {failed})"
                                                    if failed else "")
            return NewtonResult(x, norm, it, norm <= accept, "" if norm <= accept else why)
        x, res, jac, norm = x_try, res_try, jac_try, n_try
    return NewtonResult(x, norm, max_iter, norm <= accept,
                        "" if norm <= accept else f"no convergence in {max_iter} iterations")
