"""The compiled core: stance by Dormand–Prince 8(5,3) with its variational equations.

One thing only: integrate the stance equations (eqs. 2 and 13) from touchdown to the
liftoff surface (eq. 5), optionally with their variational equations for the sensitivity
Φ(t)·S0 of the state to the three touchdown coordinates (Φ the fundamental matrix).
Step size control looks at the state y alone, so the trajectory is the same with or
without the sensitivity. Liftoff is located on the 7th-order dense output, not by re-integration.

The model reaches this module as arrays (see ``_stride.compile_model``):

    feet (N,3), kleg (N,), law_T (N,), cheb (N,M), chebd (N,M), kappa_h, g_stance, rule

``law_T[i] < 0`` marks a passive leg (rest length = leg length at touchdown); otherwise
leg i's rest length is the Chebyshev series ``cheb[i]`` on [0, law_T[i]] and keeps its
last value after that (SPEC §2).
"""

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _dop

from ._status import GROUND, NO_LOAD, NONFINITE, OK, STEP_UNDERFLOW, TIME_CAP

_A = np.ascontiguousarray(_dop.A)
_C = np.ascontiguousarray(_dop.C)
_E3 = np.ascontiguousarray(_dop.E3)
_E5 = np.ascontiguousarray(_dop.E5)
_D = np.ascontiguousarray(_dop.D)
_NS = _dop.N_STAGES  # 12
_NSE = _dop.N_STAGES_EXTENDED  # 16

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0
MAX_STEPS = 100_000

SIMULTANEOUS = 1e-9  # legs within this (time, or length) of their rest length lift "at once"
GROUND_WATCH = 0.25  # below this height a step's interpolant is searched for the ground
GROUND_SAMPLES = 8

RULE_FIRST = 0  # eq. (5): stance ends when any leg reaches its rest length
RULE_EACH = 1  # each leg leaves on its own; flight starts when the last has left


@njit(cache=True, inline="always")
def rest_length(i, t, side, law_T, cheb, chebd):
    """(l_i, dl_i/dt) at time t since touchdown; ``side`` = −1 or +1 picks the one-sided
    derivative exactly at the end of a prescribed law."""
    T = law_T[i]
    if T < 0.0:
        return np.nan, 0.0
    after = t > T or (t == T and side > 0)
    s = 1.0 if t >= T else 2.0 * t / T - 1.0
    # Clenshaw recurrences for the series and its derivative
    b1 = 0.0
    b2 = 0.0
    d1 = 0.0
    d2 = 0.0
    m = cheb.shape[1]
    for j in range(m - 1, 0, -1):
        b1, b2 = 2.0 * s * b1 - b2 + cheb[i, j], b1
        d1, d2 = 2.0 * s * d1 - d2 + chebd[i, j], d1
    val = s * b1 - b2 + cheb[i, 0]
    der = s * d1 - d2 + chebd[i, 0]
    if after:
        return val, 0.0
    return val, der * 2.0 / T


@njit(cache=True, inline="always")
def _event_value(i, t, r, side, rest, feet, law_T, cheb, chebd):
    """h_i = ζ_i − l_i(t): leg i is at its rest length where h_i = 0 (eq. 5)."""
    q0 = r[0] - feet[i, 0]
    q1 = r[1] - feet[i, 1]
    q2 = r[2] - feet[i, 2]
    zeta = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    if law_T[i] < 0.0:
        return zeta - rest[i]
    li, _ = rest_length(i, t, side, law_T, cheb, chebd)
    return zeta - li


@njit(cache=True, inline="always")
def accel(t, y, dy, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance):
    """Stance vector field d(r, ṙ)/dt, eqs. (2) and (13)."""
    rx, ry, rz = y[0], y[1], y[2]
    ax = -kappa_h * rx
    ay = 0.0
    az = -g_stance
    for i in range(feet.shape[0]):
        if not active[i]:
            continue
        q0 = rx - feet[i, 0]
        q1 = ry - feet[i, 1]
        q2 = rz - feet[i, 2]
        zeta = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if law_T[i] < 0.0:
            li = rest[i]
        else:
            li, _ = rest_length(i, t, -1, law_T, cheb, chebd)
        c = kleg[i] * (li / zeta - 1.0)
        ax += c * q0
        ay += c * q1
        az += c * q2
    dy[0] = y[3]
    dy[1] = y[4]
    dy[2] = y[5]
    dy[3] = ax
    dy[4] = ay
    dy[5] = az


@njit(cache=True, inline="always")
def variational(t, y, P, dP, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, dl):
    """dS/dt = [[0, I], [∂a/∂r, 0]] S + [0; Σ_i k_i q̂_i ∂l_i/∂x] along y, for the sensitivity
    S (6×3, row-major in P) of the state to the three touchdown coordinates; ``dl`` (N×3) is
    ∂l_i/∂x of the passive rest lengths (non-zero when foot placement depends on the state).

    The leg geometry is written out again rather than shared with ``accel``: a shared inline
    helper returning a tuple made the whole stride 55% slower (numba/LLVM)."""
    rx, ry, rz = y[0], y[1], y[2]
    fx0 = fx1 = fx2 = fy0 = fy1 = fy2 = fz0 = fz1 = fz2 = 0.0  # the rest-length forcing
    jxx = -kappa_h  # ∂a/∂r, symmetric
    jxy = 0.0
    jxz = 0.0
    jyy = 0.0
    jyz = 0.0
    jzz = 0.0
    for i in range(feet.shape[0]):
        if not active[i]:
            continue
        q0 = rx - feet[i, 0]
        q1 = ry - feet[i, 1]
        q2 = rz - feet[i, 2]
        zeta = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if law_T[i] < 0.0:
            li = rest[i]
        else:
            li, _ = rest_length(i, t, -1, law_T, cheb, chebd)
        c = kleg[i] * (li / zeta - 1.0)
        e = kleg[i] * li / (zeta * zeta * zeta)
        if law_T[i] < 0.0:  # ∂a/∂l_i = k_i q_i / ζ_i
            f = kleg[i] / zeta
            d0, d1, d2 = f * dl[i, 0], f * dl[i, 1], f * dl[i, 2]
            fx0 += q0 * d0
            fx1 += q0 * d1
            fx2 += q0 * d2
            fy0 += q1 * d0
            fy1 += q1 * d1
            fy2 += q1 * d2
            fz0 += q2 * d0
            fz1 += q2 * d1
            fz2 += q2 * d2
        jxx += c - e * q0 * q0
        jyy += c - e * q1 * q1
        jzz += c - e * q2 * q2
        jxy -= e * q0 * q1
        jxz -= e * q0 * q2
        jyz -= e * q1 * q2
    fx = (fx0, fx1, fx2)
    fy = (fy0, fy1, fy2)
    fz = (fz0, fz1, fz2)
    for col in range(3):
        p0 = P[col]
        p1 = P[3 + col]
        p2 = P[6 + col]
        dP[col] = P[9 + col]
        dP[3 + col] = P[12 + col]
        dP[6 + col] = P[15 + col]
        dP[9 + col] = jxx * p0 + jxy * p1 + jxz * p2 + fx[col]
        dP[12 + col] = jxy * p0 + jyy * p1 + jyz * p2 + fy[col]
        dP[15 + col] = jxz * p0 + jyz * p1 + jzz * p2 + fz[col]


@njit(cache=True, inline="always")
def _combine(K, s, x, h, out, n):
    """out = x + h Σ_{m<s} A[s, m] K[m] (first n components): the state at stage s."""
    for j in range(n):
        out[j] = x[j]
    for m in range(s):
        a = h * _A[s, m]
        if a != 0.0:
            for j in range(n):
                out[j] += a * K[m, j]


@njit(cache=True, inline="always")
def _interpolant(F, K, x_old, x_new, h, n):
    """Coefficients of the DOP853 dense output of the last step (rows 0..6)."""
    for j in range(n):
        dy = x_new[j] - x_old[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2.0 * dy - h * (K[_NS, j] + K[0, j])
        for p in range(4):
            acc = 0.0
            for m in range(_NSE):
                acc += _D[p, m] * K[m, j]
            F[3 + p, j] = h * acc


@njit(cache=True, inline="always")
def _dense_eval(F, x_old, x, n, out):
    """The DOP853 interpolant at fraction x of the last step, first n components."""
    for j in range(n):
        y = 0.0
        for i in range(7):
            y += F[6 - i, j]
            if i % 2 == 0:
                y *= x
            else:
                y *= 1.0 - x
        out[j] = y + x_old[j]


@njit(cache=True)
def _locate(i, F, y_old, t_old, h, ha, hb, rest, feet, law_T, cheb, chebd, buf):
    """Root of h_i on the interpolant of the last step, bracketed by (0, ha < 0), (1, hb ≥ 0):
    Illinois regula falsi on the step fraction, to rounding."""
    a, b = 0.0, 1.0
    fa, fb = ha, hb
    side = 0
    x_prev = -1.0
    for _ in range(100):
        if fb == 0.0 or b - a <= 1e-16:
            break
        x = b - fb * (b - a) / (fb - fa)
        if not (a < x < b):
            x = 0.5 * (a + b)
        if abs(x - x_prev) <= 2e-16:
            break
        x_prev = x
        _dense_eval(F, y_old, x, 3, buf)
        fx = _event_value(i, t_old + x * h, buf, -1, rest, feet, law_T, cheb, chebd)
        if fx >= 0.0:
            b, fb = x, fx
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = x, fx
            if side == -1:
                fb *= 0.5
            side = -1
    return b


@njit(cache=True)
def integrate_stance(y0, s0, dl, nvar, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance, rule,
                     rtol, atol, t_cap, breaks, t_eval, y_eval, y_out, s_out, f_out, roots,
                     active):
    """Integrate one stance from touchdown state ``y0`` = (r, ṙ).

    Returns (status, t_liftoff, leg, n_steps, n_eval_filled). On success ``y_out`` holds the
    liftoff state, ``s_out`` (if ``nvar``) the sensitivity Φ(t_LO) s0 at fixed time of the state
    to the touchdown coordinates whose initial sensitivity is ``s0`` (6×3), ``f_out`` the stance
    vector field there, ``roots[i]`` the time leg i reached its rest length in the last step
    (inf if it did not) and ``active`` the legs in stance just before liftoff. ``t_eval``
    (sorted) are extra output times, filling ``y_eval`` rows as the integration passes them.
    ``breaks`` (sorted) are times a step must land on (ends of prescribed rest-length laws).
    """
    n = feet.shape[0]
    npv = 18 if nvar else 0
    # one allocation for every work array (small allocations dominate a short stance)
    w = np.empty(24 + 23 * 6 + npv * (3 + 23) + 2 * n)
    y, y_new, tmp, buf = w[0:6], w[6:12], w[12:18], w[18:24]
    Ky = w[24:120].reshape((_NSE, 6))
    Fy = w[120:162].reshape((7, 6))
    o = 162
    P, P_new, ptmp = w[o:o + npv], w[o + npv:o + 2 * npv], w[o + 2 * npv:o + 3 * npv]
    o += 3 * npv
    Kp = w[o:o + _NSE * npv].reshape((_NSE, npv))
    o += _NSE * npv
    Fp = w[o:o + 7 * npv].reshape((7, npv))
    o += 7 * npv
    h_old, h_new = w[o:o + n], w[o + n:o + 2 * n]
    for j in range(6):
        y[j] = y0[j]
        if nvar:
            for c in range(3):
                P[3 * j + c] = s0[j, c]
    for i in range(n):
        roots[i] = np.inf
        active[i] = True

    # which legs load at touchdown: dh_i/dt(0) = q̂_i·ṙ − l̇_i(0) < 0
    n_active = 0
    for i in range(n):
        q0 = y0[0] - feet[i, 0]
        q1 = y0[1] - feet[i, 1]
        q2 = y0[2] - feet[i, 2]
        zeta = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        l0, ldot = zeta, 0.0  # a passive leg starts at its rest length
        if law_T[i] >= 0.0:
            l0, ldot = rest_length(i, 0.0, 1, law_T, cheb, chebd)
        hdot = (q0 * y0[3] + q1 * y0[4] + q2 * y0[5]) / zeta - ldot
        # a leg extending, or longer than its rest length (it would pull), does not load
        if hdot >= 0.0 or zeta - l0 > SIMULTANEOUS:
            if rule == RULE_FIRST:
                return NO_LOAD, 0.0, i, 0, 0
            active[i] = False
        else:
            n_active += 1
        h_old[i] = -np.inf  # armed: a crossing to h ≥ 0 is a liftoff
    if n_active == 0:
        return NO_LOAD, 0.0, -1, 0, 0

    t = 0.0
    accel(t, y, Ky[0], active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
    # initial step, as scipy's select_initial_step (order 8)
    d0 = 0.0
    d1 = 0.0
    for j in range(6):
        sc = atol + abs(y[j]) * rtol
        d0 += (y[j] / sc) ** 2
        d1 += (Ky[0, j] / sc) ** 2
    d0 = np.sqrt(d0 / 6.0)
    d1 = np.sqrt(d1 / 6.0)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for j in range(6):
        tmp[j] = y[j] + h0 * Ky[0, j]
    accel(t + h0, tmp, buf, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
    d2 = 0.0
    for j in range(6):
        d2 += ((buf[j] - Ky[0, j]) / (atol + abs(y[j]) * rtol)) ** 2
    d2 = np.sqrt(d2 / 6.0) / h0
    h1 = max(1e-6, h0 * 1e-3) if (d1 <= 1e-15 and d2 <= 1e-15) else (0.01 / max(d1, d2)) ** 0.125
    h_abs = min(100.0 * h0, h1)
    if nvar:
        variational(t, y, P, Kp[0], active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, dl)

    i_eval = 0
    i_break = 0
    while i_break < breaks.shape[0] and breaks[i_break] <= 0.0:
        i_break += 1
    for step in range(MAX_STEPS):
        rejected = False
        while True:  # one accepted step of DOP853 (error control on y alone)
            if h_abs < 10.0 * (np.nextafter(t, np.inf) - t):
                return STEP_UNDERFLOW, t, -1, step, i_eval
            t_new = t + h_abs
            landing = i_break < breaks.shape[0] and t_new >= breaks[i_break]
            if landing:
                t_new = breaks[i_break]
            h = t_new - t
            for s in range(1, _NS):
                _combine(Ky, s, y, h, tmp, 6)
                accel(t + _C[s] * h, tmp, Ky[s], active, rest, feet, kleg, law_T, cheb, chebd,
                      kappa_h, g_stance)
            _combine(Ky, _NS, y, h, y_new, 6)  # row _NS of A holds the weights B
            accel(t_new, y_new, Ky[_NS], active, rest, feet, kleg, law_T, cheb, chebd,
                  kappa_h, g_stance)
            e5 = 0.0
            e3 = 0.0
            for j in range(6):
                sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
                a5 = 0.0
                a3 = 0.0
                for m in range(_NS + 1):
                    a5 += Ky[m, j] * _E5[m]
                    a3 += Ky[m, j] * _E3[m]
                e5 += (a5 / sc) ** 2
                e3 += (a3 / sc) ** 2
            err = 0.0 if e5 == 0.0 and e3 == 0.0 else h * e5 / np.sqrt((e5 + 0.01 * e3) * 6.0)
            if not np.isfinite(err):
                return NONFINITE, t, -1, step, i_eval
            if err < 1.0:
                factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            rejected = True
        if nvar:  # Φ through the accepted step, on the same stages
            for s in range(1, _NS + 1):
                _combine(Ky, s, y, h, tmp, 6)
                _combine(Kp, s, P, h, ptmp, 18)
                variational(t + _C[s] * h, tmp, ptmp, Kp[s], active, rest, feet, kleg, law_T,
                            cheb, chebd, kappa_h, dl)
                if s == _NS:
                    for j in range(18):
                        P_new[j] = ptmp[j]

        # liftoff surfaces crossed in this step?
        crossed = False
        for i in range(n):
            if active[i]:
                h_new[i] = _event_value(i, t_new, y_new, -1, rest, feet, law_T, cheb, chebd)
                if h_new[i] >= 0.0 and h_old[i] < 0.0:
                    crossed = True
        wanted = i_eval < t_eval.shape[0] and t_eval[i_eval] <= t_new
        near = min(y[2], y_new[2]) < GROUND_WATCH  # the step may dip through the ground
        if crossed or wanted or near:
            for s in range(_NS + 1, _NSE):  # the three extra stages of the interpolant
                _combine(Ky, s, y, h, tmp, 6)
                accel(t + _C[s] * h, tmp, Ky[s], active, rest, feet, kleg, law_T, cheb, chebd,
                      kappa_h, g_stance)
                if crossed and nvar:
                    _combine(Kp, s, P, h, ptmp, 18)
                    variational(t + _C[s] * h, tmp, ptmp, Kp[s], active, rest, feet, kleg,
                                law_T, cheb, chebd, kappa_h, dl)
            _interpolant(Fy, Ky, y, y_new, h, 6)
        t_stop = t_new
        if crossed:
            x_first = 2.0
            for i in range(n):
                roots[i] = np.inf
                if active[i] and h_new[i] >= 0.0 and h_old[i] < 0.0:
                    ha = _event_value(i, t, y, -1, rest, feet, law_T, cheb, chebd)
                    if ha >= 0.0:  # armed leg still at rest length at the step start
                        ha = -1e-300
                    x = _locate(i, Fy, y, t, h, ha, h_new[i], rest, feet, law_T, cheb, chebd, buf)
                    roots[i] = t + x * h
                    x_first = min(x_first, x)
            t_stop = t + x_first * h
        if near:  # the ground on the interpolant, up to the liftoff if there is one
            x_stop = (t_stop - t) / h
            for j in range(1, GROUND_SAMPLES + 1):
                _dense_eval(Fy, y, x_stop * j / GROUND_SAMPLES, 6, buf)
                if buf[2] <= 0.0:
                    return GROUND, t + x_stop * j / GROUND_SAMPLES * h, -1, step + 1, i_eval
        while i_eval < t_eval.shape[0] and t_eval[i_eval] <= t_stop:
            _dense_eval(Fy, y, (t_eval[i_eval] - t) / h, 6, buf)
            for j in range(6):
                y_eval[i_eval, j] = buf[j]
            i_eval += 1
        if crossed:
            _dense_eval(Fy, y, x_first, 6, y_out)
            if nvar:
                _interpolant(Fp, Kp, P, P_new, h, 18)
                _dense_eval(Fp, P, x_first, 18, ptmp)
            leg = -1
            remaining = 0
            for i in range(n):
                if leg < 0 and roots[i] == t_stop:
                    leg = i
                if active[i] and not (roots[i] - t_stop <= SIMULTANEOUS):
                    remaining += 1
            if rule == RULE_FIRST or remaining == 0:
                accel(t_stop, y_out, f_out, active, rest, feet, kleg, law_T, cheb, chebd,
                      kappa_h, g_stance)
                if nvar:
                    for a in range(6):
                        for b in range(3):
                            s_out[a, b] = ptmp[a * 3 + b]
                return OK, t_stop, leg, step + 1, i_eval
            # each leg on its own: drop the legs that left, restart from the crossing
            for i in range(n):
                if active[i] and roots[i] - t_stop <= SIMULTANEOUS:
                    active[i] = False
            t = t_stop
            for j in range(6):
                y[j] = y_out[j]
            for j in range(npv):
                P[j] = ptmp[j]
            for i in range(n):
                h_old[i] = -np.inf if active[i] else 0.0
                roots[i] = np.inf
        else:
            t = t_new
            for j in range(6):
                y[j] = y_new[j]
            for j in range(npv):
                P[j] = P_new[j]
            for i in range(n):
                if active[i]:
                    h_old[i] = h_new[i]
            if landing:
                i_break += 1
            if y[2] <= 0.0:
                return GROUND, t, -1, step + 1, i_eval
            if t >= t_cap:
                return TIME_CAP, t, -1, step + 1, i_eval
        # the first stage of the next step (FSAL, unless the field changed)
        if crossed or landing:
            accel(t, y, Ky[0], active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
        else:
            for j in range(6):
                Ky[0, j] = Ky[_NS, j]
        if nvar:
            variational(t, y, P, Kp[0], active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, dl)
    return TIME_CAP, t, -1, MAX_STEPS, i_eval
