"""The compiled stride map against the Appendix map, symmetry, and failures."""

import numpy as np
import pytest

import hopperlab as hl
from hopperlab._appendix import appendix_map

PERTURBATIONS = [(0.0, 0.0), (0.02, 0.03), (-0.05, -0.02), (0.1, 0.05), (-0.03, 0.08)]


@pytest.mark.parametrize("dx", PERTURBATIONS)
@pytest.mark.parametrize("branch", [0, 1])
def test_slip3d_matches_appendix_map(models, slip_fixed_points, branch, dx):
    P = hl.StrideMap(models["slip3d"])
    x = np.array([0.0, slip_fixed_points[branch]]) + dx
    assert np.max(np.abs(P(x) - appendix_map(x, 10.0))) <= 1e-10


@pytest.mark.parametrize("k", [6.0, 14.0])
def test_slip3d_matches_appendix_map_other_k(k):
    from hopperlab._appendix import sagittal_fixed_points
    P = hl.StrideMap(hl.preset("slip3d", k=k, g=0.3))
    for d in sagittal_fixed_points(k):
        x = np.array([0.03, d - 0.02])
        assert np.max(np.abs(P(x) - appendix_map(x, k, g=0.3))) <= 1e-10


@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex"])
@pytest.mark.parametrize("stance_gravity", [False, True])
def test_mirror_symmetry(name, stance_gravity):
    P = hl.StrideMap(hl.preset(name, stance_gravity=stance_gravity))
    for x in ([0.04, 0.6], [0.1, 0.9], [0.0, 0.7]):
        a = P(np.array(x))
        b = P(np.array([-x[0], x[1]]))
        assert b[0] == pytest.approx(-a[0], abs=1e-13) and b[1] == pytest.approx(a[1], abs=1e-13)


def test_full_and_reduced_maps_agree(models):
    P = hl.StrideMap(models["kangaroo"])
    x = np.array([0.03, 0.25])
    full = P(np.array([1.0, *x]))
    assert np.array_equal(full[1:], P(x))
    s = P.evaluate(x)
    assert s.v_next == full[0] and s.stance_time > 0 and s.flight_time > 0
    assert s.liftoff_state.shape == (6,) and s.leg in (0, 1)


def test_stride_reports_stance_time_and_liftoff(models, slip_fixed_points):
    """At a sagittal 3D-SLIP fixed point liftoff mirrors touchdown: r_LO = (0, cos β2, sin β2)."""
    b2 = 2 * np.pi / 5
    s = hl.StrideMap(models["slip3d"]).evaluate(np.array([0.0, slip_fixed_points[0]]))
    assert np.allclose(s.liftoff_state[:3], [0, np.cos(b2), np.sin(b2)], atol=1e-11)
    assert s.leg == 0


def test_failures_name_their_reason():
    P = hl.StrideMap(hl.preset("slip3d", k=1.0, stance_gravity=True, g=2.0))
    with pytest.raises(hl.StrideFailure) as e:
        P(np.array([0.0, 1.2]))
    assert e.value.reason == "ground" and "ground" in str(e.value)
    # a stance longer than the cap: a leg that never unloads in time
    with pytest.raises(hl.StrideFailure) as e:
        hl.StrideMap(hl.preset("slip3d", k=0.05), time_cap=0.5)(np.array([0.0, 0.3]))
    assert e.value.reason == "time_cap"
    # leaving at an angle that cannot bring the mass back to touchdown height
    with pytest.raises(hl.StrideFailure) as e:
        hl.StrideMap(hl.preset("slip3d", g=0.0))(np.array([0.0, 0.05]))
    assert e.value.reason == "no_touchdown"
    # kangaroo moving sideways away from a foot: that leg extends at touchdown
    with pytest.raises(hl.StrideFailure) as e:
        hl.StrideMap(hl.preset("kangaroo"))(np.array([1.2, 0.2]))
    assert e.value.reason == "no_load"


@pytest.mark.parametrize("bad", [[np.nan, 0.2], [0.0, 2.0], [0.1], [-1.0, 0.0, 0.2]])
def test_bad_states_are_rejected(models, bad):
    with pytest.raises(ValueError):
        hl.StrideMap(models["slip3d"])(np.array(bad))


def test_trajectory_is_dense_output_of_the_same_stance(models, slip_fixed_points):
    P = hl.StrideMap(models["slip3d"])
    x = np.array([0.01, slip_fixed_points[0]])
    s = P.evaluate(x)
    t = np.linspace(0, s.stance_time, 7)
    y = P.stance_trajectory(x, t)
    assert np.allclose(y[-1], s.liftoff_state, atol=1e-12)
    # gravity-free single leg: energy |ṙ|²/2 + k(1−|r|)²/2 is conserved along stance
    e = 0.5 * np.sum(y[:, 3:] ** 2, 1) + 5.0 * (1 - np.linalg.norm(y[:, :3], axis=1)) ** 2
    assert np.max(np.abs(e - 0.5)) < 1e-11
