"""The compiled batches: many strides or gait solves in one call, parallel over cores, and the
compiled Newton on the stride map (``newton_kernel``).

Each element has its own touchdown state and, optionally, its own k, g, beta1, beta2,
kappa_h and placement_gain (a row of PAR); legs, feet and rest-length laws are the model's
record (``kernels.record``). A failing element gets a status code (see ``REASONS``) and NaNs;
the others are unaffected.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit, prange
from .newton import ACCEPT_TOL, BACKTRACKS, GRAZE, GRAZE_REL, RISE_MIN
from .status import APEX, FIRST_FAILS, MAX_ITERATIONS, NO_DECREASE, OK, OUTSIDE, SINGULAR
from .status import NEWTON as NEWTON_FAILED
from .stride import MAX_SPEED, stride_kernel

PARAMS = ("k", "g", "beta1", "beta2", "kappa_h", "placement_gain")


@njit(cache=True, parallel=True)
def strides_kernel(X, want_jac, m, PAR, rtol, atol, t_cap, X_next, T, status, JAC, NP, LEGS,
                   SIDES):
    """Strides of the model ``m`` (``kernels.record``) from every row of X, element e at the
    parameters PAR[e]."""
    for e in prange(X.shape[0]):
        y_lo = np.empty(6)
        res = stride_kernel(X[e], want_jac, m, PAR[e], rtol, atol, t_cap, np.empty(0),
                            np.empty((0, 6)), X_next[e], y_lo, JAC[e], LEGS[e], SIDES[e])
        status[e] = res[0]
        T[e] = res[1]
        NP[e] = res[4]
        if res[0] != OK:
            X_next[e, :] = np.nan


@njit(cache=True, inline="always")
def _solve(A, b, n, out):
    """out = A⁻¹ b for n ≤ 3 by Gaussian elimination with partial pivoting; False if singular."""
    M = np.empty((3, 4))
    for i in range(n):
        for j in range(n):
            M[i, j] = A[i, j]
        M[i, n] = b[i]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if M[p, c] == 0.0:
            return False
        for j in range(n + 1):
            M[c, j], M[p, j] = M[p, j], M[c, j]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for j in range(c, n + 1):
                M[r, j] -= f * M[c, j]
    for i in range(n - 1, -1, -1):
        acc = M[i, n]
        for j in range(i + 1, n):
            acc -= M[i, j] * out[j]
        out[i] = acc / M[i, i]
    return True


@njit(cache=True)
def newton_kernel(x0, free, m, par, rtol, atol, t_cap, tol, max_iter, x, xn, y_lo, jac, legs,
                  sides):
    """Newton on P(x) − x of the model ``m`` (``kernels.record``) at the parameters ``par``,
    over the coordinates ``free`` of x = (v, δ1, δ2) from ``x0``, with the Jacobian of the
    piece each stride takes, backtracking on failed or worse strides.

    Fills ``x`` and, from the stride at x: ``xn`` = P(x), ``y_lo`` and every piece's
    Jacobian. Returns (status, residual, iterations, pieces, stance time, flight time, leg
    that ended stance, why it stopped (0, or FIRST_FAILS ...), the last failed stride's
    status)."""
    d = free.shape[0]
    no_t, no_y = np.empty(0), np.empty((0, 6))  # no output times
    x_try = np.empty(3)
    A = np.empty((3, 3))
    r = np.empty(3)
    dx = np.zeros(3)
    for i in range(3):
        x[i] = x0[i]
    res = stride_kernel(x, True, m, par, rtol, atol, t_cap, no_t, no_y, xn, y_lo, jac, legs,
                        sides)
    code = res[0]
    if code != OK:
        return code, np.inf, 0, 0, 0.0, 0.0, -1, FIRST_FAILS, code
    norm = np.inf
    it = 0
    why = 0
    failed = OK
    while it < max_iter:
        norm = 0.0
        for i in range(d):
            r[i] = -(xn[free[i]] - x[free[i]])
            norm = max(norm, abs(r[i]))
        if norm <= tol:
            break
        taken = 0  # the piece of the leg that ended stance
        for p in range(res[4]):
            if legs[p] == res[3]:
                taken = p
                break
        for i in range(d):
            for j in range(d):
                A[i, j] = jac[taken, free[i], free[j]] - (1.0 if i == j else 0.0)
        if not _solve(A, r, d, dx):
            why = SINGULAR
            break
        lam = 1.0
        accepted = False
        failed = OK  # why this iteration's trials failed, if they did
        for _ in range(BACKTRACKS):
            for i in range(3):
                x_try[i] = x[i]
            for i in range(d):
                x_try[free[i]] = x[free[i]] + lam * dx[i]
            if not (0.0 < x_try[0] <= MAX_SPEED and abs(x_try[2]) < 0.5 * np.pi):
                failed = OUTSIDE  # not a touchdown state: not evaluated
                lam *= 0.5
                continue
            res = stride_kernel(x_try, True, m, par, rtol, atol, t_cap, no_t, no_y, xn, y_lo,
                                jac, legs, sides)
            if res[0] == OK:
                n_try = 0.0
                for i in range(d):
                    n_try = max(n_try, abs(xn[free[i]] - x_try[free[i]]))
                if n_try < norm or n_try <= tol:
                    accepted = True
                    break
            else:
                failed = res[0]
            lam *= 0.5
        it += 1
        if not accepted:  # no step reduces the residual: at rounding, or lost
            why = NO_DECREASE
            break
        for i in range(3):
            x[i] = x_try[i]
    if why == 0 and not norm <= tol:  # iterations ran out
        why = MAX_ITERATIONS
    if why != 0:  # the buffers hold a trial's stride: the outputs are x's
        res = stride_kernel(x, True, m, par, rtol, atol, t_cap, no_t, no_y, xn, y_lo, jac, legs,
                            sides)
        norm = 0.0
        for i in range(d):
            norm = max(norm, abs(xn[free[i]] - x[free[i]]))
        code = NEWTON_FAILED if norm > ACCEPT_TOL else OK
        if code == OK:
            why = 0
    if code == OK and not ((x[0] * math.sin(x[2])) ** 2 > 2.0 * par[1] * RISE_MIN
                           and res[1] > GRAZE and norm <= GRAZE_REL * x[2]):
        code, why = NEWTON_FAILED, APEX  # a graze at the flight's apex, not a gait (kernels.newton)
    return code, norm, it, (res[4] if code == OK else 0), res[1], res[2], res[3], why, failed


@njit(cache=True, parallel=True)
def gaits_kernel(X0, free, m, PAR, rtol, atol, t_cap, tol, max_iter, X_out, status, RES, JAC, NP,
                 LEGS, SIDES, ITERS):
    """``newton_kernel`` from every row of X0, element e at the parameters PAR[e]."""
    for e in prange(X0.shape[0]):
        xn = np.empty(3)
        y_lo = np.empty(6)
        res = newton_kernel(X0[e], free, m, PAR[e], rtol, atol, t_cap, tol, max_iter, X_out[e],
                            xn, y_lo, JAC[e], LEGS[e], SIDES[e])
        code, norm, it, npc = res[0], res[1], res[2], res[3]
        status[e] = code
        RES[e] = norm
        NP[e] = npc
        ITERS[e] = it
        if code != OK:
            X_out[e, :] = np.nan
