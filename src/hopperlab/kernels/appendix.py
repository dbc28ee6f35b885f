"""The Appendix of the paper: the analytic stride map P_a of gravity-free 3D-SLIP.

Everything here is closed form or a smooth quadrature, independent of the stance
integrator, so that the simulation can be tested against it.

Conventions (conventions: Appendix): the δ1 that comes out of the printed R (eq. 18) has the opposite
sign to eq. (7); :func:`appendix_map` returns δ1 in the convention of eq. (7) unless
``printed_sign=True``. The printed n_xy exponent −1/2 is a misprint for +1/2.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre

from .jit import njit

_GAUSS_NODES, _GAUSS_WEIGHTS = legendre.leggauss(48)
_T = 0.5 * (_GAUSS_NODES + 1.0)  # nodes on [0, 1]
_W = 0.5 * _GAUSS_WEIGHTS


@njit(cache=True)
def _turning_point(s2, k):
    """ζ_b: the largest root below 1 of Q(ζ) = ζ²(1 − k(1−ζ)²) − sin²θ.

    For real sin²θ, Q(1 − 1/√k) = −sin²θ ≤ 0 < Q(1) brackets it: Newton safeguarded by
    bisection. A complex sin²θ (complex step) continues the real root by Newton. Returns NaN
    where there is no stance turning point."""
    sr = s2.real
    lo = max(1.0 - 1.0 / np.sqrt(k), 0.0)
    hi = 1.0
    z = 0.5 * (lo + hi)
    for _ in range(200):
        q = -k * z**4 + 2 * k * z**3 + (1 - k) * z**2 - sr
        if q < 0.0:
            lo = z
        else:
            hi = z
        dq = -4 * k * z**3 + 6 * k * z**2 + 2 * (1 - k) * z
        zn = z - q / dq if dq != 0.0 else 0.5 * (lo + hi)
        if not (lo < zn < hi):
            zn = 0.5 * (lo + hi)
        if abs(zn - z) <= 1e-16:
            z = zn
            break
        z = zn
    zb = z + 0.0 * s2  # same type as s2
    for _ in range(4):  # polish (and continue into the complex plane)
        q = -k * zb**4 + 2 * k * zb**3 + (1 - k) * zb**2 - s2
        dq = -4 * k * zb**3 + 6 * k * zb**2 + 2 * (1 - k) * zb
        zb = zb - q / dq
    return zb


@njit(cache=True)
def sweep_angle(theta, k):
    """Δψ(θ, k), the leg's sweep angle over a gravity-free stance (eq. 17).

    Q(ζ) = (ζ − ζ_b) R(ζ) with R the deflated cubic; the substitution ζ = ζ_b + u² removes
    the inverse-square-root singularity, leaving Δψ = 2 sinθ ∫₀^√(1−ζ_b) 2 du / (ζ √R(ζ)),
    a smooth integral done by 48-point Gauss–Legendre. Works for complex θ (complex step).
    """
    s = np.sin(theta)
    zb = _turning_point(s * s, k)
    # synthetic division of Q by (ζ − ζ_b): coefficients of the cubic R
    c3 = -k + 0.0 * zb
    c2 = 2.0 * k + zb * c3
    c1 = 1.0 - k + zb * c2
    c0 = zb * c1
    umax = np.sqrt(1.0 - zb)
    acc = 0.0 * zb
    for i in range(_T.shape[0]):
        u = umax * _T[i]
        zeta = zb + u * u
        R = ((c3 * zeta + c2) * zeta + c1) * zeta + c0
        acc += _W[i] * 2.0 / (zeta * np.sqrt(R))
    return 2.0 * s * umax * acc


def sweep_angle_dtheta(theta, k):
    """∂Δψ/∂θ by complex-step differentiation of the smooth quadrature (exact to rounding)."""
    h = 1e-30
    return sweep_angle(complex(theta, h), float(k)).imag / h


@njit(cache=True)
def _appendix(delta1, delta2, k, g, beta1, beta2, exact, printed_sign):
    sb2, cb2 = np.sin(beta2), np.cos(beta2)
    sd2, cd2 = np.sin(delta2), np.cos(delta2)
    c1 = np.cos(beta1 - delta1)
    # B, eq. (16)
    theta = np.arccos(cd2 * cb2 * c1 + sb2 * sd2)
    num = sb2 * cb2 * cd2 * c1 - cb2**2 * sd2
    den = np.sqrt(sb2**2 * cd2**2 - 2 * sb2 * cb2 * sd2 * cd2 * c1 + cb2**2 * sd2**2)
    beta = np.arccos(min(1.0, max(-1.0, num / den)))
    # n = −r × v, eq. (14)
    nx = sb2 * cd2 * np.cos(delta1) - cb2 * np.cos(beta1) * sd2
    ny = sb2 * cd2 * np.sin(delta1) - cb2 * np.sin(beta1) * sd2
    nz = -cb2 * cd2 * np.sin(beta1 - delta1)
    nxy = np.sqrt(nx * nx + ny * ny)  # printed with exponent −1/2: a misprint (conventions: Appendix)
    phi1 = np.arctan2(ny, nx)
    phi2 = -np.arctan(nz / nxy)
    # P_2D, eq. (17)
    dpsi = sweep_angle(theta, k)
    delta_lo = np.pi - theta - beta - dpsi
    z_lo = np.sin(beta + dpsi) * np.cos(phi2)
    # R, eq. (18)
    d1_lo = np.arctan(np.tan(delta_lo) * np.sin(phi2)) - phi1
    d2_lo = np.arcsin(np.sin(delta_lo) * np.cos(phi2))
    # P_fl, eq. (19)
    if exact:
        d2 = np.arccos(np.cos(d2_lo) / np.sqrt(1.0 + 2.0 * g * (z_lo - sb2)))
    else:
        d2 = np.arccos(np.cos(d2_lo) * np.sqrt(1.0 + 2.0 * g * (sb2 - z_lo)))
    return (d1_lo if printed_sign else -d1_lo), d2


def appendix_map(delta, k, g=0.4, beta1=0.0, beta2=2 * np.pi / 5, flight="exact", printed_sign=False):
    """P_a = P_fl ∘ R ∘ P_2D ∘ B (eq. 15): (δ1, δ2) at TD → (δ1, δ2) at the next TD.

    ``flight="exact"`` uses the exact ballistic step cos δ2' = cos δ2^LO / √(1 + 2g(z^LO − sin β2));
    ``flight="printed"`` uses eq. (19) as printed (first-order equivalent).
    """
    if flight not in ("exact", "printed"):
        raise ValueError(f"flight must be 'exact' or 'printed', got {flight!r}")
    d1, d2 = _appendix(float(delta[0]), float(delta[1]), float(k), float(g), float(beta1),
                       float(beta2), flight == "exact", printed_sign)
    return np.array([d1, d2])


def eigenvalues_eq20(delta2, k, g=0.4, beta2=2 * np.pi / 5, printed_sign=False):
    """Eq. (20) at a sagittal fixed point: (λ1 out of plane, λ2 in plane).

    With δ1 measured by eq. (7) at both touchdowns λ1 = +sin(β+δ)/sin(β−δ); the printed form
    (``printed_sign=True``) carries a minus sign (conventions: Appendix).
    """
    beta, delta = beta2, delta2
    lam1 = np.sin(beta + delta) / np.sin(beta - delta)
    if printed_sign:
        lam1 = -lam1
    lam2 = 1.0 + (1.0 + g * np.cos(beta) / np.tan(delta)) * sweep_angle_dtheta(beta - delta, k)
    return lam1, lam2


def sagittal_fixed_points(k, beta2=2 * np.pi / 5, n_scan=400):
    """The δ2 solving Δψ(β2 − δ, k) = π − 2β2, in increasing order (lower, upper).

    Gravity enters only the flight, which is symmetric at a sagittal fixed point, so the
    condition is independent of g. Returns an empty tuple above the fold.
    """
    from scipy.optimize import brentq  # here, not at import: scipy.optimize takes 0.2 s

    target = np.pi - 2.0 * beta2

    def residual(d):
        return sweep_angle(beta2 - d, float(k)) - target

    grid = np.linspace(1e-6, beta2 - 1e-6, n_scan)
    values = np.array([residual(d) for d in grid])
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            roots.append(brentq(residual, a, b, xtol=1e-15, rtol=1e-15))
    return tuple(roots)
