"""Energy bookkeeping over a stride with gravity in stance (docs/hoppers.md)."""

import numpy as np
import pytest

import hopperlab as hl


def _stored_energy(model, stride):
    """Spring energy left in the legs and the hip spring at liftoff."""
    y = stride.liftoff_state
    r0 = np.array(model.touchdown_position)
    e = 0.5 * model.kappa_h * y[0] ** 2
    for leg in model.legs:
        rest = np.linalg.norm(r0 - leg.foot)
        zeta = np.linalg.norm(y[:3] - leg.foot)
        e += 0.5 * model.k * leg.stiffness * min(zeta - rest, 0.0) ** 2
    return e


@pytest.mark.parametrize("x", [[0.05, 0.6], [-0.1, 0.9], [0.2, 0.7]])
def test_slip3d_returns_to_unit_speed(x):
    s = hl.StrideMap(hl.preset("slip3d", stance_gravity=True)).evaluate(np.array(x))
    assert abs(s.v_next - 1.0) <= 1e-10


@pytest.mark.parametrize("name", ["kangaroo", "rhex"])
@pytest.mark.parametrize("x", [[0.05, 0.6], [-0.1, 0.9], [0.15, 0.75]])
def test_loss_equals_energy_stored_at_liftoff(name, x):
    m = hl.preset(name, stance_gravity=True)
    s = hl.StrideMap(m).evaluate(np.array(x))
    e = _stored_energy(m, s)
    assert e > 1e-6  # something is really lost off the fixed point
    assert 0.5 * s.v_next**2 == pytest.approx(0.5 - e, abs=1e-10)


def test_gravity_free_stance_bookkeeping():
    """Gravity-free stance: the flight adds g (z_LO − sin β2) to the kinetic energy."""
    m = hl.preset("kangaroo")
    s = hl.StrideMap(m).evaluate(np.array([0.1, 0.3]))
    e = _stored_energy(m, s) - m.g * (s.liftoff_state[2] - np.sin(m.beta2))
    assert 0.5 * s.v_next**2 == pytest.approx(0.5 - e, abs=1e-10)


def test_each_leg_on_its_own_conserves_energy():
    """Legs leaving one by one leave at zero force: nothing stays stored."""
    m = hl.preset("kangaroo", stance_gravity=True).with_(liftoff="each")
    s = hl.StrideMap(m).evaluate(np.array([0.1, 0.7]))
    assert abs(s.v_next - 1.0) <= 1e-10
