"""The DOP853 tableau hopperlab carries is scipy's, to the last bit, and its dense output
and error estimate behave as a Dormand–Prince 8(5,3) pair does."""

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as scipy_dop

from hopperlab.kernels import dop853 as dop
def test_tableau_is_scipys_bit_for_bit():
    # route: scipy.integrate's own coefficient module, compared exactly
    assert dop.N_STAGES == scipy_dop.N_STAGES
    assert dop.N_STAGES_EXTENDED == scipy_dop.N_STAGES_EXTENDED
    for name in ("A", "C", "E3", "E5", "D"):
        ours, theirs = getattr(dop, name), getattr(scipy_dop, name)
        assert ours.shape == theirs.shape, name
        assert np.array_equal(ours, theirs), name
    assert np.array_equal(dop.A[dop.N_STAGES, : dop.N_STAGES], scipy_dop.B)


def _step(f, y, h):
    """One DOP853 step of y' = f(y) with the module's helpers; (y_new, stages)."""
    n = len(y)
    K = np.zeros((dop.N_STAGES_EXTENDED, n))
    K[0] = f(y)
    out = np.empty(n)
    for s in range(1, dop.N_STAGES_EXTENDED):
        dop.stage_state(K, s, y, h, out, n)
        K[s] = f(out)
        if s == dop.N_STAGES:
            y_new = out.copy()
    return y_new, K


def test_step_is_eighth_order_and_dense_output_seventh():
    # route: the closed-form solution of the harmonic oscillator y'' = -y
    f = lambda y: np.array([y[1], -y[0]])  # noqa: E731
    y0 = np.array([1.0, 0.0])
    errs, dense_errs = [], []
    for h in (0.4, 0.2):
        y_new, K = _step(f, y0, h)
        errs.append(abs(y_new[0] - np.cos(h)))
        F = np.empty((7, 2))
        dop.interpolant(F, K, y0, y_new, h, 2)
        mid = np.empty(2)
        dop.dense(F, y0, 0.37, 2, mid)
        dense_errs.append(abs(mid[0] - np.cos(0.37 * h)))
    assert np.log2(errs[0] / errs[1]) > 8.5  # local error O(h^9)
    assert np.log2(dense_errs[0] / dense_errs[1]) > 7.5  # interpolant O(h^8)


def test_controller_matches_scipy_rules():
    # route: scipy's DOP853 controller constants (SAFETY 0.9, factors 0.2 and 10, exponent -1/8)
    assert dop.step_factor(0.0, False) == 10.0
    assert dop.step_factor(0.5, False) == min(10.0, 0.9 * 0.5 ** (-1 / 8))
    assert dop.step_factor(0.5, True) == min(1.0, 0.9 * 0.5 ** (-1 / 8))
    assert dop.step_factor(1e-9, True) == 1.0  # no growth in a step that was rejected
    assert dop.step_factor(2.0, False) == max(0.2, 0.9 * 2.0 ** (-1 / 8))
    assert dop.step_factor(1e12, False) == 0.2
