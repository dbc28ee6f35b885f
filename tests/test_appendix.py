"""The analytic route of the Appendix, checked against itself by independent means."""

import numpy as np
import pytest
from scipy.integrate import quad

from hopperlab._appendix import (appendix_map, eigenvalues_eq20, sagittal_fixed_points,
                                 sweep_angle, sweep_angle_dtheta)


def _sweep_by_quad(theta, k):
    """Δψ by scipy's adaptive quad on the original integrand after ζ = ζ_b + u², with Q in
    extended precision (np.longdouble) so that the cancellation near ζ_b does not show."""
    L = np.longdouble
    s2 = L(np.sin(theta)) ** 2
    k = L(k)
    roots = np.roots([-float(k), 2 * float(k), 1 - float(k), 0, -float(s2)])
    zb = L(max(r.real for r in roots if abs(r.imag) < 1e-9 and r.real < 1))
    for _ in range(4):  # Newton polish in extended precision
        q = -k * zb**4 + 2 * k * zb**3 + (1 - k) * zb**2 - s2
        zb -= q / (-4 * k * zb**3 + 6 * k * zb**2 + 2 * (1 - k) * zb)

    def f(u):
        z = zb + L(u) ** 2
        Q = (1 - k * (1 - z) ** 2) * z * z - s2
        return float(2 * np.sqrt(s2) * 2 * L(u) / (z * np.sqrt(Q)))

    val, _ = quad(f, 0, float(np.sqrt(1 - zb)), epsabs=1e-15, epsrel=1e-15, limit=200)
    return val


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("theta,k", [(0.3, 10.0), (0.9, 10.0), (1.1, 10.0), (0.5, 4.0), (1.0, 20.0)])
def test_sweep_angle_smooth_quadrature_matches_adaptive_quad(theta, k):
    assert sweep_angle(theta, k) == pytest.approx(_sweep_by_quad(theta, k), abs=1e-13)


def test_sweep_angle_quadrature_has_converged():
    """48 Gauss–Legendre nodes give the same Δψ as 160 on the same smooth integrand."""
    from numpy.polynomial import legendre
    from hopperlab._appendix import _turning_point
    t, w = legendre.leggauss(160)
    for th, k in [(0.3, 10.0), (1.1, 10.0), (1.0, 30.0)]:
        s = np.sin(th)
        zb = _turning_point(s * s, k)
        c3 = -k
        c2 = 2 * k + zb * c3
        c1 = 1 - k + zb * c2
        c0 = zb * c1
        umax = np.sqrt(1 - zb)
        u = umax * 0.5 * (t + 1)
        z = zb + u * u
        R = ((c3 * z + c2) * z + c1) * z + c0
        ref = 2 * s * umax * np.sum(0.5 * w * 2 / (z * np.sqrt(R)))
        assert abs(sweep_angle(th, k) - ref) < 1e-14


@pytest.mark.parametrize("theta,k", [(0.3, 10.0), (0.9, 10.0), (1.1, 15.0)])
def test_sweep_angle_derivative_matches_richardson_difference(theta, k):
    h = 1e-3
    f = lambda t: sweep_angle(t, k)
    d = (-f(theta + 2 * h) + 8 * f(theta + h) - 8 * f(theta - h) + f(theta - 2 * h)) / (12 * h)
    assert sweep_angle_dtheta(theta, k) == pytest.approx(d, abs=1e-9)


def test_fixed_points_satisfy_the_sweep_condition():
    beta2 = 2 * np.pi / 5
    lower, upper = sagittal_fixed_points(10.0)
    assert lower < upper
    for d in (lower, upper):
        assert sweep_angle(beta2 - d, 10.0) == pytest.approx(np.pi - 2 * beta2, abs=1e-13)
        assert np.allclose(appendix_map([0.0, d], 10.0), [0.0, d], atol=1e-12)
    assert sagittal_fixed_points(60.0) == ()


def test_eq20_matches_finite_differences_of_the_map(slip_fixed_points):
    for d in slip_fixed_points:
        h = 1e-5
        f = lambda x: appendix_map(x, 10.0)
        J = np.array([(f([h, d]) - f([-h, d])) / (2 * h), (f([0, d + h]) - f([0, d - h])) / (2 * h)]).T
        lam1, lam2 = eigenvalues_eq20(d, 10.0)
        assert J[0, 0] == pytest.approx(lam1, abs=1e-7)
        assert J[1, 1] == pytest.approx(lam2, abs=1e-7)
        assert abs(J[0, 1]) < 1e-7 and abs(J[1, 0]) < 1e-7


def test_printed_sign_and_flight_conventions(slip_fixed_points):
    lower, upper = slip_fixed_points
    lam1, _ = eigenvalues_eq20(lower, 10.0)
    assert lam1 > 1.0 and eigenvalues_eq20(lower, 10.0, printed_sign=True)[0] == -lam1
    x = np.array([0.02, lower + 0.03])
    exact, printed = appendix_map(x, 10.0), appendix_map(x, 10.0, flight="printed")
    assert exact[0] == -appendix_map(x, 10.0, printed_sign=True)[0]
    # the printed flight step is first-order equivalent only
    assert exact[0] == printed[0] and abs(exact[1] - printed[1]) > 1e-6
    h = 1e-6
    for d in slip_fixed_points:
        de = (appendix_map([0, d + h], 10.0)[1] - appendix_map([0, d - h], 10.0)[1]) / (2 * h)
        dp = (appendix_map([0, d + h], 10.0, flight="printed")[1]
              - appendix_map([0, d - h], 10.0, flight="printed")[1]) / (2 * h)
        assert de == pytest.approx(dp, abs=1e-8)
