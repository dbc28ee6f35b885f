"""The analytic route of the Appendix (``hopperlab.kernels.appendix``) against routes that share
nothing with it: the compiled stride map and scipy's solve_ivp (which integrate eq. 2),
scipy's adaptive quad with an algebraic weight (for Δψ), and finite differences (for ∂Δψ/∂θ
and eq. 20)."""

import numpy as np
import pytest
from scipy.integrate import quad

import hopperlab as hl
from hopperlab.kernels.appendix import (appendix_map, eigenvalues_eq20, sagittal_fixed_points,
                                        sweep_angle, sweep_angle_dtheta)
from hopperlab.reference import stride_scipy
from conftest import deflated_turning_quartic

BETA2 = 2 * np.pi / 5
TIGHT = dict(rtol=1e-13, atol=1e-13)


def _richardson(f, x, h):
    """Fourth-order central difference of a scalar or vector function."""
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


# ---------------------------------------------------------------- the map itself

CASES = [  # (k, g, beta1, beta2, states)
    (10.0, 0.4, 0.0, BETA2, [(0.0, 0.1705), (0.05, 0.2), (-0.1, 0.74), (0.2, 0.5)]),
    (8.0, 0.3, 0.0, 1.2, [(0.03, 0.3), (-0.02, 0.8)]),
    (12.0, 0.4, 0.1, BETA2, [(0.1, 0.2), (0.05, 0.6), (-0.05, 0.4)]),
]


@pytest.mark.parametrize("k,g,beta1,beta2,states", CASES)
def test_appendix_map_matches_the_compiled_stride_map(k, g, beta1, beta2, states):
    """Gravity-free stance makes P_a exact (docs/hoppers.md, the Appendix map): it must equal an accurate integration of
    eqs. (2)–(7) with one leg. β1 ≠ 0 exercises eq. (16)'s β ≠ β2 and n_xy (exponent +1/2)."""
    m = hl.preset("slip3d", k=k, g=g, beta1=beta1, beta2=beta2)
    P = hl.StrideMap(m)
    for x in states:
        a = appendix_map(x, k, g=g, beta1=beta1, beta2=beta2)
        # route: the compiled integrator (DOP853, rtol = atol = 1e-12)
        assert np.max(np.abs(a - P(np.array(x)))) <= 1e-10


def test_appendix_map_matches_solve_ivp(slip_fixed_points):
    m = hl.preset("slip3d")
    for x in ([0.04, slip_fixed_points[0]], [-0.03, slip_fixed_points[1] + 0.02], [0.1, 0.4]):
        # route: hopperlab.reference (solve_ivp DOP853 at 1e-13)
        ref, _, _ = stride_scipy(m, x, **TIGHT)
        assert np.max(np.abs(appendix_map(x, 10.0) - ref)) <= 1e-10


# ---------------------------------------------------------------- the sweep angle Δψ

def _sweep_by_quad(theta, k):
    """Δψ = 2 ∫_{ζ_b}^1 sin θ dζ / (ζ √Q(ζ)), Q = ζ²(1 − k(1−ζ)²) − sin²θ, by scipy's adaptive
    quad (QAWS) with the weight (ζ − ζ_b)^(−1/2): ζ_b from numpy's companion-matrix roots
    (Newton-polished), Q/(ζ − ζ_b) by numpy's polydiv. Nothing shared with sweep_angle's
    bisection, synthetic division, substitution ζ = ζ_b + u² and Gauss–Legendre rule."""
    zb, R = deflated_turning_quartic(k, np.sin(theta) ** 2)
    val, _ = quad(lambda z: 1.0 / (z * np.sqrt(np.polyval(R, z))), zb, 1.0, weight="alg",
                  wvar=(-0.5, 0.0), epsabs=1e-14, epsrel=1e-14, limit=200)
    return 2 * np.sin(theta) * val


@pytest.mark.parametrize("theta,k", [(0.05, 10.0), (0.3, 10.0), (0.9, 10.0), (1.1, 10.0),
                                     (1.5, 10.0), (0.5, 4.0), (1.0, 20.0), (1.2, 60.0),
                                     (0.7, 1.5)])
def test_sweep_angle_matches_adaptive_quad_with_algebraic_weight(theta, k):
    # route: scipy.integrate.quad, weight 'alg' (independent quadrature of eq. 17's integral)
    assert sweep_angle(theta, k) == pytest.approx(_sweep_by_quad(theta, k), abs=1e-12)


@pytest.mark.parametrize("theta,k", [(0.3, 10.0), (0.9, 10.0), (1.1, 15.0), (0.6, 5.0)])
def test_sweep_angle_derivative_matches_a_finite_difference(theta, k):
    # route: fourth-order central difference of the quad route (not of the code under test)
    d = _richardson(lambda t: _sweep_by_quad(t, k), theta, 1e-3)
    assert sweep_angle_dtheta(theta, k) == pytest.approx(d, abs=1e-9)


# ---------------------------------------------------------------- sagittal fixed points

@pytest.mark.parametrize("k", [6.0, 10.0, 12.5])
def test_fixed_points_are_fixed_points_of_solve_ivp(k):
    """Two sagittal fixed points below the fold, each a fixed point of the scipy route, whose
    sagittal residual changes sign at them (one lower, one upper root)."""
    m = hl.preset("slip3d", k=k)
    lower, upper = sagittal_fixed_points(k)
    assert lower < upper
    for d in (lower, upper):
        # route: hopperlab.reference
        ref, _, _ = stride_scipy(m, [0.0, d], **TIGHT)
        assert abs(ref[0]) <= 1e-13 and abs(ref[1] - d) <= 1e-10
        left = stride_scipy(m, [0.0, d - 1e-4], **TIGHT)[0][1] - (d - 1e-4)
        right = stride_scipy(m, [0.0, d + 1e-4], **TIGHT)[0][1] - (d + 1e-4)
        assert left * right < 0


def test_no_fixed_point_above_the_fold():
    """At k = 14 (above the fold at 13.19) the compiled sagittal residual δ2' − δ2 keeps its
    sign over the whole forward range that completes a stride."""
    assert sagittal_fixed_points(14.0) == () and sagittal_fixed_points(60.0) == ()
    P = hl.StrideMap(hl.preset("slip3d", k=14.0))
    res = []
    for d in np.linspace(0.01, BETA2 - 0.01, 120):
        try:
            res.append(P(np.array([0.0, d]))[1] - d)
        except hl.StrideFailure:
            pass
    # route: the compiled integrator
    assert len(res) > 60 and (np.all(np.array(res) > 0) or np.all(np.array(res) < 0))


# ---------------------------------------------------------------- eq. (20)

@pytest.mark.parametrize("k,g,beta2", [(10.0, 0.4, BETA2), (8.0, 0.4, BETA2), (12.0, 0.3, 1.3),
                                      (7.0, 0.5, 1.2)])
def test_eq20_matches_finite_differences_of_the_map(k, g, beta2):
    points = sagittal_fixed_points(k, beta2=beta2)
    assert len(points) == 2
    for d in points:
        f = lambda x: appendix_map(x, k, g=g, beta2=beta2)
        # route: fourth-order central differences of the Appendix map
        col1 = _richardson(lambda t: f([t, d]), 0.0, 1e-4)
        col2 = _richardson(lambda t: f([0.0, t]), d, 1e-4)
        lam1, lam2 = eigenvalues_eq20(d, k, g=g, beta2=beta2)
        assert col1[0] == pytest.approx(lam1, abs=1e-8)
        assert col2[1] == pytest.approx(lam2, abs=1e-8)
        assert abs(col1[1]) < 1e-8 and abs(col2[0]) < 1e-8  # decoupled at a sagittal gait


def test_sign_convention_against_solve_ivp(slip_fixed_points):
    """δ1 measured by eq. (7) at both touchdowns (the scipy route's convention) is the default;
    the printed R returns it with the opposite sign, and eq. (20)'s printed λ1 < −1 is the
    negative of the eq. (7) one > 1 (docs/hoppers.md, the Appendix map)."""
    m = hl.preset("slip3d")
    lower = slip_fixed_points[0]
    x = np.array([0.02, lower + 0.03])
    ref, _, _ = stride_scipy(m, x, **TIGHT)
    # route: hopperlab.reference
    assert appendix_map(x, 10.0)[0] == pytest.approx(ref[0], abs=1e-10)
    assert appendix_map(x, 10.0, printed_sign=True)[0] == pytest.approx(-ref[0], abs=1e-10)
    h = 1e-4
    fd = _richardson(lambda t: stride_scipy(m, [t, lower], **TIGHT)[0][0], 0.0, h)
    lam1, _ = eigenvalues_eq20(lower, 10.0)
    lam1_printed, _ = eigenvalues_eq20(lower, 10.0, printed_sign=True)
    assert lam1 == pytest.approx(fd, abs=1e-8) and lam1 > 1
    assert lam1_printed == pytest.approx(-fd, abs=1e-8) and lam1_printed < -1


def test_printed_flight_is_first_order_only(slip_fixed_points):
    """The printed flight step (eq. 19) differs from an accurate integration off the fixed
    point, but has the same derivative at the fixed points (same eigenvalues)."""
    m = hl.preset("slip3d")
    x = np.array([0.02, slip_fixed_points[0] + 0.03])
    ref, _, _ = stride_scipy(m, x, **TIGHT)
    printed = appendix_map(x, 10.0, flight="printed")
    # route: hopperlab.reference
    assert abs(printed[1] - ref[1]) > 1e-6 and printed[0] == pytest.approx(ref[0], abs=1e-10)
    for d in slip_fixed_points:
        fd = _richardson(lambda t: stride_scipy(m, [0.0, t], **TIGHT)[0][1], d, 1e-4)
        dp = _richardson(lambda t: appendix_map([0.0, t], 10.0, flight="printed")[1], d, 1e-4)
        assert dp == pytest.approx(fd, abs=1e-7)
    with pytest.raises(ValueError):
        appendix_map(x, 10.0, flight="approximate")
