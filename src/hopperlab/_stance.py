"""The compiled core: stance by Dormand–Prince 8(5,3) with its variational equations.

One thing only: integrate the stance equations (eqs. 2 and 13) from touchdown to the
liftoff surface (eq. 5), optionally with the 6×6 fundamental matrix Φ = ∂y(t)/∂y(0).
Step size control looks at the state y alone, so the trajectory is the same with or
without Φ. Liftoff is located on the 7th-order dense output, not by re-integration.

The model reaches this module as a tuple of arrays (see ``_stride.compile_model``):

    feet (N,3), kleg (N,), law_T (N,), cheb (N,M), chebd (N,M), kappa_h, g_stance, rule

``law_T[i] < 0`` marks a passive leg (rest length = leg length at touchdown); otherwise
leg i's rest length is the Chebyshev series ``cheb[i]`` on [0, law_T[i]] and keeps its
last value after that (SPEC §2).
"""

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _dop

_A = np.ascontiguousarray(_dop.A)
_B = np.ascontiguousarray(_dop.B)
_C = np.ascontiguousarray(_dop.C)
_E3 = np.ascontiguousarray(_dop.E3)
_E5 = np.ascontiguousarray(_dop.E5)
_D = np.ascontiguousarray(_dop.D)
_NS = _dop.N_STAGES  # 12
_NSE = _dop.N_STAGES_EXTENDED  # 16

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0
MAX_STEPS = 100_000

# status codes of a stance integration
OK = 0
GROUND = 1  # the mass reached the ground
TIME_CAP = 2  # no leg unloaded before the stance time cap
NO_LOAD = 3  # a leg is extending at touchdown and never loads (eq. 5 rule)
STEP_UNDERFLOW = 4  # step size fell below rounding
NONFINITE = 5  # the state became non-finite
NO_TOUCHDOWN = 6  # the flight never returns to touchdown height (set by the stride map)

RULE_FIRST = 0  # eq. (5): stance ends when any leg reaches its rest length
RULE_EACH = 1  # each leg leaves on its own; flight starts when the last has left


@njit(cache=True)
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


@njit(cache=True)
def leg_lengths(t, r, side, rest, feet, law_T, cheb, chebd, zeta, lrest, ldot):
    """Fill ζ_i = |r − b_i|, l_i(t) and dl_i/dt for every leg."""
    n = feet.shape[0]
    for i in range(n):
        q0 = r[0] - feet[i, 0]
        q1 = r[1] - feet[i, 1]
        q2 = r[2] - feet[i, 2]
        zeta[i] = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if law_T[i] < 0.0:
            lrest[i] = rest[i]
            ldot[i] = 0.0
        else:
            lrest[i], ldot[i] = rest_length(i, t, side, law_T, cheb, chebd)


@njit(cache=True)
def rhs(t, z, dz, nvar, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance):
    """Stance vector field, eqs. (2) and (13), and (if nvar) the variational equations
    dΦ/dt = [[0, I], [∂a/∂r, 0]] Φ, with Φ stored row-major after the state."""
    rx, ry, rz = z[0], z[1], z[2]
    dz[0] = z[3]
    dz[1] = z[4]
    dz[2] = z[5]
    ax = -kappa_h * rx
    ay = 0.0
    az = -g_stance
    # ∂a/∂r, symmetric
    jxx = -kappa_h
    jxy = 0.0
    jxz = 0.0
    jyy = 0.0
    jyz = 0.0
    jzz = 0.0
    n = feet.shape[0]
    for i in range(n):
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
        if nvar:
            e = kleg[i] * li / (zeta * zeta * zeta)
            jxx += c - e * q0 * q0
            jyy += c - e * q1 * q1
            jzz += c - e * q2 * q2
            jxy -= e * q0 * q1
            jxz -= e * q0 * q2
            jyz -= e * q1 * q2
    dz[3] = ax
    dz[4] = ay
    dz[5] = az
    if nvar:
        # Φ rows 0..2 (position) and 3..5 (velocity), 6 columns each
        for col in range(6):
            p0 = z[6 + 0 * 6 + col]
            p1 = z[6 + 1 * 6 + col]
            p2 = z[6 + 2 * 6 + col]
            dz[6 + 0 * 6 + col] = z[6 + 3 * 6 + col]
            dz[6 + 1 * 6 + col] = z[6 + 4 * 6 + col]
            dz[6 + 2 * 6 + col] = z[6 + 5 * 6 + col]
            dz[6 + 3 * 6 + col] = jxx * p0 + jxy * p1 + jxz * p2
            dz[6 + 4 * 6 + col] = jxy * p0 + jyy * p1 + jyz * p2
            dz[6 + 5 * 6 + col] = jxz * p0 + jyz * p1 + jzz * p2


@njit(cache=True)
def _dense_coefficients(F, K, z_old, z_new, f_old, f_new, h, t_old, active, rest, feet, kleg,
                        law_T, cheb, chebd, kappa_h, g_stance, nvar, nz, tmp):
    """The three extra stages and the interpolant coefficients F (7, nz) of the last step."""
    for s in range(_NS + 1, _NSE):
        for j in range(nz):
            acc = 0.0
            for m in range(s):
                acc += K[m, j] * _A[s, m]
            tmp[j] = z_old[j] + h * acc
        rhs(t_old + _C[s] * h, tmp, K[s], nvar, active, rest, feet, kleg, law_T, cheb, chebd,
            kappa_h, g_stance)
    for j in range(nz):
        dy = z_new[j] - z_old[j]
        F[0, j] = dy
        F[1, j] = h * f_old[j] - dy
        F[2, j] = 2.0 * dy - h * (f_new[j] + f_old[j])
        for p in range(4):
            acc = 0.0
            for m in range(_NSE):
                acc += _D[p, m] * K[m, j]
            F[3 + p, j] = h * acc


@njit(cache=True)
def _dense_eval(F, z_old, x, n, out):
    """Evaluate the DOP853 interpolant at fraction x of the step, first n components."""
    for j in range(n):
        y = 0.0
        for i in range(7):
            y += F[6 - i, j]
            if i % 2 == 0:
                y *= x
            else:
                y *= 1.0 - x
        out[j] = y + z_old[j]


@njit(cache=True)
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


@njit(cache=True)
def _locate(i, F, z_old, t_old, h, ha, hb, rest, feet, law_T, cheb, chebd, buf):
    """Root of h_i on the interpolant of the last step, bracketed by (0, ha < 0), (1, hb ≥ 0):
    Illinois regula falsi on the step fraction, to rounding."""
    a, b = 0.0, 1.0
    fa, fb = ha, hb
    side = 0
    for _ in range(200):
        if fb == 0.0 or b - a <= 1e-16:
            break
        x = b - fb * (b - a) / (fb - fa)
        if not (a < x < b):
            x = 0.5 * (a + b)
        _dense_eval(F, z_old, x, 3, buf)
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
def integrate_stance(y0, nvar, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance, rule,
                     rtol, atol, t_cap, breaks, t_eval, y_eval, z_out, f_out, roots, active):
    """Integrate one stance from touchdown state ``y0`` = (r, ṙ).

    Returns (status, t_liftoff, leg, n_steps, n_eval_filled). On success ``z_out`` holds the
    liftoff state (and Φ if ``nvar``), ``f_out`` the stance vector field there, ``roots[i]``
    the time leg i reached its rest length in the last step (inf if it did not) and
    ``active`` the legs in stance just before liftoff. ``t_eval`` (sorted) are extra output
    times; their states fill ``y_eval`` rows as the integration passes them. ``breaks``
    (sorted) are times the step must land on (ends of prescribed rest-length laws).
    """
    n = feet.shape[0]
    nz = 42 if nvar else 6
    z = np.zeros(nz)
    z[:6] = y0
    if nvar:
        for j in range(6):
            z[6 + j * 6 + j] = 1.0
    K = np.zeros((_NSE, nz))
    F = np.zeros((7, nz))
    z_new = np.zeros(nz)
    f = np.zeros(nz)
    f_new = np.zeros(nz)
    tmp = np.zeros(nz)
    buf = np.zeros(nz)
    zeta = np.zeros(n)
    lrest = np.zeros(n)
    ldot = np.zeros(n)
    h_old = np.zeros(n)
    h_new = np.zeros(n)
    for i in range(n):
        roots[i] = np.inf
        active[i] = True

    # which legs load at touchdown: dh_i/dt(0) = q̂_i·ṙ − l̇_i(0) < 0
    leg_lengths(0.0, y0[:3], 1, rest, feet, law_T, cheb, chebd, zeta, lrest, ldot)
    n_active = 0
    for i in range(n):
        q0 = y0[0] - feet[i, 0]
        q1 = y0[1] - feet[i, 1]
        q2 = y0[2] - feet[i, 2]
        hdot = (q0 * y0[3] + q1 * y0[4] + q2 * y0[5]) / zeta[i] - ldot[i]
        if hdot >= 0.0:
            if rule == RULE_FIRST:
                return NO_LOAD, 0.0, i, 0, 0
            active[i] = False
        else:
            n_active += 1
        h_old[i] = -np.inf  # armed: a crossing to h ≥ 0 is a liftoff
    if n_active == 0:
        return NO_LOAD, 0.0, -1, 0, 0

    t = 0.0
    rhs(t, z, f, nvar, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
    # initial step, as scipy's select_initial_step (order 8)
    d0 = 0.0
    d1 = 0.0
    for j in range(6):
        sc = atol + abs(z[j]) * rtol
        d0 += (z[j] / sc) ** 2
        d1 += (f[j] / sc) ** 2
    d0 = np.sqrt(d0 / 6.0)
    d1 = np.sqrt(d1 / 6.0)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    for j in range(nz):
        tmp[j] = z[j] + h0 * f[j]
    rhs(t + h0, tmp, buf, nvar, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
    d2 = 0.0
    for j in range(6):
        sc = atol + abs(z[j]) * rtol
        d2 += ((buf[j] - f[j]) / sc) ** 2
    d2 = np.sqrt(d2 / 6.0) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    h_abs = min(100.0 * h0, h1)

    i_eval = 0
    i_break = 0
    while i_break < breaks.shape[0] and breaks[i_break] <= 0.0:
        i_break += 1
    for step in range(MAX_STEPS):
        # one accepted step
        rejected = False
        while True:
            min_step = 10.0 * (np.nextafter(t, np.inf) - t)
            if h_abs < min_step:
                return STEP_UNDERFLOW, t, -1, step, i_eval
            t_new = t + h_abs
            landing = False
            if i_break < breaks.shape[0] and t_new >= breaks[i_break]:
                t_new = breaks[i_break]
                landing = True
            h = t_new - t
            for j in range(nz):
                K[0, j] = f[j]
            for s in range(1, _NS):
                for j in range(nz):
                    acc = 0.0
                    for m in range(s):
                        acc += K[m, j] * _A[s, m]
                    tmp[j] = z[j] + h * acc
                rhs(t + _C[s] * h, tmp, K[s], nvar, active, rest, feet, kleg, law_T, cheb, chebd,
                    kappa_h, g_stance)
            for j in range(nz):
                acc = 0.0
                for m in range(_NS):
                    acc += K[m, j] * _B[m]
                z_new[j] = z[j] + h * acc
            rhs(t_new, z_new, f_new, nvar, active, rest, feet, kleg, law_T, cheb, chebd,
                kappa_h, g_stance)
            for j in range(nz):
                K[_NS, j] = f_new[j]
            e5 = 0.0
            e3 = 0.0
            for j in range(6):
                sc = atol + max(abs(z[j]), abs(z_new[j])) * rtol
                a5 = 0.0
                a3 = 0.0
                for m in range(_NS + 1):
                    a5 += K[m, j] * _E5[m]
                    a3 += K[m, j] * _E3[m]
                e5 += (a5 / sc) ** 2
                e3 += (a3 / sc) ** 2
            if e5 == 0.0 and e3 == 0.0:
                err = 0.0
            else:
                err = h * e5 / np.sqrt((e5 + 0.01 * e3) * 6.0)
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

        # liftoff surfaces crossed in this step?
        crossed = False
        for i in range(n):
            if active[i]:
                h_new[i] = _event_value(i, t_new, z_new, -1, rest, feet, law_T, cheb, chebd)
                if h_new[i] >= 0.0 and h_old[i] < 0.0:
                    crossed = True
        dense = crossed or (i_eval < t_eval.shape[0] and t_eval[i_eval] <= t_new)
        if dense:
            _dense_coefficients(F, K, z, z_new, f, f_new, h, t, active, rest, feet, kleg,
                                law_T, cheb, chebd, kappa_h, g_stance, nvar, nz, tmp)
        if crossed:
            x_first = 2.0
            for i in range(n):
                roots[i] = np.inf
                if active[i] and h_new[i] >= 0.0 and h_old[i] < 0.0:
                    ha = _event_value(i, t, z, -1, rest, feet, law_T, cheb, chebd)
                    if ha >= 0.0:  # armed leg still at rest length at the step start
                        ha = -1e-300
                    x = _locate(i, F, z, t, h, ha, h_new[i], rest, feet, law_T, cheb, chebd, buf)
                    roots[i] = t + x * h
                    x_first = min(x_first, x)
            t_first = t + x_first * h
            # outputs requested before the crossing
            while i_eval < t_eval.shape[0] and t_eval[i_eval] <= t_first:
                _dense_eval(F, z, (t_eval[i_eval] - t) / h, 6, buf)
                for j in range(6):
                    y_eval[i_eval, j] = buf[j]
                i_eval += 1
            _dense_eval(F, z, x_first, nz, z_out)
            leg = -1
            remaining = 0
            for i in range(n):
                if roots[i] < np.inf and leg < 0 and roots[i] == t_first:
                    leg = i
            for i in range(n):
                if active[i] and not (roots[i] - t_first <= 1e-12 * (1.0 + t_first)):
                    remaining += 1
            if rule == RULE_FIRST or remaining == 0:
                rhs(t_first, z_out, f_out, nvar, active, rest, feet, kleg, law_T, cheb, chebd,
                    kappa_h, g_stance)
                return OK, t_first, leg, step + 1, i_eval
            # each leg on its own: drop the legs that left, restart from the crossing
            for i in range(n):
                if active[i] and roots[i] - t_first <= 1e-12 * (1.0 + t_first):
                    active[i] = False
            t = t_first
            for j in range(nz):
                z[j] = z_out[j]
            rhs(t, z, f, nvar, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
            for i in range(n):
                h_old[i] = -np.inf if active[i] else 0.0
                roots[i] = np.inf
            continue

        while i_eval < t_eval.shape[0] and t_eval[i_eval] <= t_new:
            _dense_eval(F, z, (t_eval[i_eval] - t) / h, 6, buf)
            for j in range(6):
                y_eval[i_eval, j] = buf[j]
            i_eval += 1
        t = t_new
        for j in range(nz):
            z[j] = z_new[j]
            f[j] = f_new[j]
        for i in range(n):
            if active[i]:
                h_old[i] = h_new[i]
        if landing:
            i_break += 1
            rhs(t, z, f, nvar, active, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance)
        if z[2] <= 0.0:
            return GROUND, t, -1, step + 1, i_eval
        if t >= t_cap:
            return TIME_CAP, t, -1, step + 1, i_eval
    return TIME_CAP, t, -1, MAX_STEPS, i_eval
