"""Touchdown geometry (eqs. 6, 7) and the ballistic flight (eqs. 3, 4), in closed form with
their derivatives. Compiled so that a whole stride runs without Python in the loop."""

import numpy as np

from .jit import njit


@njit(cache=True)
def touchdown_state(x, beta1, beta2, gain, y0, dy0):
    """(r, ṙ) at touchdown from x = (v, δ1, δ2), eqs. (6), (7); ``dy0`` = ∂y0/∂x (6×3).

    Lateral foot placement (conventions: foot placement): β1 = beta1 − gain · v_x, with
    v_x = −v cos δ2 sin δ1 the
    lateral velocity at touchdown, which flight leaves equal to that at the previous liftoff.
    Returns β1."""
    v, d1, d2 = x[0], x[1], x[2]
    s1, c1 = np.sin(d1), np.cos(d1)
    s2, c2 = np.sin(d2), np.cos(d2)
    b1 = beta1 + gain * v * c2 * s1
    cb1, sb1, cb2 = np.cos(b1), np.sin(b1), np.cos(beta2)
    y0[0] = cb2 * sb1
    y0[1] = -cb2 * cb1
    y0[2] = np.sin(beta2)
    y0[3] = -v * c2 * s1
    y0[4] = v * c2 * c1
    y0[5] = -v * s2
    dy0[:, :] = 0.0
    # ∂r/∂β1 · ∂β1/∂x
    db = (gain * c2 * s1, gain * v * c2 * c1, -gain * v * s2 * s1)
    for j in range(3):
        dy0[0, j] = cb2 * cb1 * db[j]
        dy0[1, j] = cb2 * sb1 * db[j]
    dy0[3, 0], dy0[4, 0], dy0[5, 0] = -c2 * s1, c2 * c1, -s2
    dy0[3, 1], dy0[4, 1], dy0[5, 1] = -v * c2 * c1, -v * c2 * s1, 0.0
    dy0[3, 2], dy0[4, 2], dy0[5, 2] = v * s2 * s1, -v * s2 * c1, -v * c2
    return b1


@njit(cache=True)
def touchdown_parameters(x, beta1, beta2, gain, dy0):
    """∂y0/∂p at fixed x into ``dy0[:, 3:]``, p = (k, g, β1, β2, κ_h, gain): only the
    touchdown position depends on them (eq. 6, β1 = beta1 + gain · v cos δ2 sin δ1)."""
    v, d1, d2 = x[0], x[1], x[2]
    b1 = beta1 + gain * v * np.cos(d2) * np.sin(d1)
    cb1, sb1 = np.cos(b1), np.sin(b1)
    cb2, sb2 = np.cos(beta2), np.sin(beta2)
    dy0[:, 3:] = 0.0
    dy0[0, 5], dy0[1, 5] = cb2 * cb1, cb2 * sb1  # β1
    dy0[0, 6], dy0[1, 6], dy0[2, 6] = -sb2 * sb1, sb2 * cb1, cb2  # β2
    lever = v * np.cos(d2) * np.sin(d1)  # ∂β1/∂gain
    dy0[0, 8], dy0[1, 8] = cb2 * cb1 * lever, cb2 * sb1 * lever


@njit(cache=True)
def flight_parameters(y_lo, g, beta2, h, dxp):
    """∂x_next/∂p at a fixed liftoff state into ``dxp`` (3×6), p = (k, g, β1, β2, κ_h, gain):
    g and β2 (the touchdown height h + sin β2) move the landing (eqs. 3, 4, 7)."""
    z, ux, uy, uz = y_lo[2], y_lo[3], y_lo[4], y_lo[5]
    dxp[:, :] = 0.0
    z = z - h  # the landing depends on the liftoff height above the next ground alone
    disc = uz * uz + 2.0 * g * (z - np.sin(beta2))
    if disc <= 0.0:
        return
    s = np.sqrt(disc)
    rho2 = ux * ux + uy * uy
    v = np.sqrt(rho2 + disc)
    den = rho2 + disc
    rho = np.sqrt(rho2)
    for col, ds in ((1, (z - np.sin(beta2)) / s), (3, -g * np.cos(beta2) / s)):
        dxp[0, col] = s * ds / v
        dxp[2, col] = rho * ds / den


@njit(cache=True)
def flight(y_lo, g, beta2, h, x_next, dx):
    """Ballistic flight from liftoff y_lo = (r, ṙ) to the next touchdown z = h + sin β2, ż ≤ 0
    (eqs. 3, 4), on ground a height h above that of the stance (conventions: uneven ground).
    Fills x_next = (v, δ1, δ2) by eq. (7) and ``dx`` = ∂x_next/∂y_lo (3×6); x_next depends
    on z and h through z − h alone, so ∂x_next/∂h = −dx[:, 2]. Returns the flight time, or
    −1 if the mass never comes down to touchdown height."""
    z, ux, uy, uz = y_lo[2], y_lo[3], y_lo[4], y_lo[5]
    z_td = np.sin(beta2) + h  # bit for bit sin β2 at h = 0
    disc = uz * uz + 2.0 * g * (z - z_td)
    if disc < 0.0 or (z < z_td and uz <= 0.0) or (g == 0.0 and (uz >= 0.0 or z < z_td)):
        return -1.0
    s = np.sqrt(disc)  # −ż at touchdown
    t_f = (uz + s) / g if g > 0.0 else (z - z_td) / (-uz)
    rho2 = ux * ux + uy * uy
    rho = np.sqrt(rho2)
    v = np.sqrt(rho2 + disc)
    x_next[0] = v
    x_next[1] = np.arctan2(-ux, uy)
    x_next[2] = np.arctan2(s, rho)
    dx[:, :] = 0.0
    if s == 0.0 or rho == 0.0:
        return t_f
    ds_dz = g / s
    ds_duz = uz / s
    # v = √(ρ² + s²)
    dx[0, 3] = ux / v
    dx[0, 4] = uy / v
    dx[0, 2] = s * ds_dz / v
    dx[0, 5] = s * ds_duz / v
    # δ1 = atan2(−u_x, u_y)
    dx[1, 3] = -uy / rho2
    dx[1, 4] = ux / rho2
    # δ2 = atan2(s, ρ)
    den = rho2 + s * s
    dx[2, 2] = rho * ds_dz / den
    dx[2, 5] = rho * ds_duz / den
    dx[2, 3] = -s * (ux / rho) / den
    dx[2, 4] = -s * (uy / rho) / den
    return t_f
