"""The compiled integrator against scipy's solve_ivp (DOP853 with events, tight tolerance)."""

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.reference import stride_scipy

CASES = {
    "slip3d": [[0.0, 0.17], [0.05, 0.6]],
    "kangaroo": [[0.03, 0.2], [-0.02, 0.7]],
    "rhex": [[0.04, 0.3], [0.01, 0.74]],
    "roach": [[1.0, 0.0, 0.7371343671264537], [1.03, 0.02, 0.72], [0.97, -0.01, 0.76]],
}


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("stance_gravity", [False, True])
def test_compiled_stride_matches_solve_ivp(models, name, stance_gravity):
    m = models[name] if not stance_gravity else models[name].with_(stance_gravity=True)
    P = hl.StrideMap(m)
    for x in CASES[name]:
        x = np.array(x)
        if stance_gravity and x[-1] < 0.5:
            x[-1] += 0.5
        s = P.evaluate(x)
        ref, t_lo, y_lo = stride_scipy(m, x, rtol=1e-13, atol=1e-13)
        assert abs(s.stance_time - t_lo) <= 1e-9
        assert np.max(np.abs(s.liftoff_state - y_lo)) <= 1e-9
        assert np.max(np.abs(s.x_next - ref)) <= 1e-9


def test_each_rule_matches_solve_ivp():
    m = hl.preset("kangaroo").with_(liftoff="each")
    x = np.array([0.08, 0.3])
    s = hl.StrideMap(m).evaluate(x)
    ref, t_lo, _ = stride_scipy(m, x)
    assert abs(s.stance_time - t_lo) <= 1e-9 and np.max(np.abs(s.x_next - ref)) <= 1e-9
