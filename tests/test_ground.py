"""Uneven ground in the stride map: the next touchdown on ground a height h above the stance's
(conventions: uneven ground). Routes: scipy's solve_ivp for the stance and for the ballistic
flight to the event z = h + sin β2 (no closed form shared), the energy of a hopper with
gravity in stance, central differences in h on one smooth piece, and level ground."""

import numpy as np
import pytest

import hopperlab as hl
from ground_route import stride_on

HEIGHTS = (-0.15, -0.03, 0.01, 0.025)  # the lower gaits' apex is 0.036 above touchdown


def _gait_state(name, **kw):
    m = hl.preset(name, k=10, **kw)
    g = hl.find_gait(m) if name == "roach" else hl.find_gait(m, branch="lower")
    return m, np.array([1.0, 0.0, g.x[-1]])


@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex", "roach"])
def test_a_step_lands_where_an_integrated_flight_lands(name):
    # route: solve_ivp stance and solve_ivp flight with a touchdown event at h + sin β2
    m, x = _gait_state(name)
    P = hl.StrideMap(m)
    for h in HEIGHTS:
        xp = x + np.array([0.0, 0.01, 0.005])
        assert np.max(np.abs(P(xp, h=h) - stride_on(m, xp, h))) <= 1e-9


def test_level_ground_is_the_map_without_h_bit_for_bit():
    # route: the map called without h (the kernel's own default) and the batch's h = 0
    for name in ("kangaroo", "roach"):
        m, x = _gait_state(name)
        P = hl.StrideMap(m)
        X = x + np.random.default_rng(3).normal(0.0, 0.02, (6, 3))
        for xi in X:
            assert P(xi).tobytes() == P(xi, h=0.0).tobytes()
            a, b = P.pieces(xi, parameters=True), P.pieces(xi, parameters=True, h=0.0)
            assert all(p.jacobian.tobytes() == q.jacobian.tobytes()
                       and p.parameters.tobytes() == q.parameters.tobytes() for p, q in zip(a, b))
        b0, bh = hl.stride_batch(m, X, jacobian=True), hl.stride_batch(m, X, h=0.0, jacobian=True)
        assert b0.x_next.tobytes() == bh.x_next.tobytes()
        assert b0.jacobians.tobytes() == bh.jacobians.tobytes()


def test_the_energy_of_a_step_with_gravity_in_stance():
    # route: energy conservation, ½ v'² + g (h + sin β2) = ½ v² + g sin β2, with gravity in
    # stance (the whole stride conserves energy)
    m = hl.preset("slip3d", k=10, stance_gravity=True)
    P = hl.StrideMap(m)
    x = np.array([1.0, 0.02, 0.7])
    for h in HEIGHTS:
        v_next = P(x, h=h)[0]
        assert abs(v_next ** 2 - (1.0 - 2.0 * m.g * h)) <= 1e-11


@pytest.mark.parametrize("name,kw", [("slip3d", {}), ("kangaroo", {}), ("roach", {}),
                                     ("kangaroo", {"alternate": True})])
def test_the_derivative_in_h_matches_central_differences(name, kw):
    # route: central differences in h (the map is smooth in h: h moves the landing alone)
    m, x = _gait_state(name, **kw)
    P = hl.StrideMap(m)
    xp = x + np.array([0.0, 0.02, 0.01])
    for h in (0.0, 0.015, -0.08):
        piece = P.pieces(xp, parameters=True, h=h)[0]
        e = 1e-6
        fd = (P(xp, h=h + e) - P(xp, h=h - e)) / (2 * e)
        assert np.max(np.abs(piece.ground - fd)) <= 1e-7 * (1 + np.max(np.abs(fd)))
        assert np.max(np.abs(piece.ground)) > 0.1  # a step moves the landing
    # route: without h in the flight, a step down is a longer fall from the same liftoff:
    # the touchdown angle steepens (∂δ2/∂h < 0) and the speed grows (∂v/∂h < 0)
    d = P.pieces(xp, parameters=True, h=0.0)[0].ground
    assert d[0] < 0 and d[2] < 0


def test_the_batch_takes_a_height_per_element():
    # route: each element's own single call
    m, x = _gait_state("kangaroo")
    P = hl.StrideMap(m)
    h = np.array([0.0, 0.02, -0.05, 0.01, -0.2, 0.015])
    X = np.tile(x + [0.0, 0.01, 0.0], (len(h), 1))
    b = hl.stride_batch(m, X, h=h)
    for i in range(len(h)):
        assert np.array_equal(b.x_next[i], P(X[i], h=float(h[i])))
    assert np.array_equal(hl.stride_batch(m, X[:1], h=h).x_next, b.x_next)  # one state, many h


def test_a_step_higher_than_the_flight_is_a_failure_with_its_reason():
    # route: the flight's apex, z_lo + ż_lo²/(2g), lies below h + sin β2
    m, x = _gait_state("slip3d")
    P = hl.StrideMap(m)
    s = P.evaluate(x)
    z, uz = s.liftoff_state[2], s.liftoff_state[5]
    apex = z + uz ** 2 / (2 * m.g)
    h_max = apex - np.sin(m.beta2)
    assert P(x, h=h_max - 1e-6)[0] > 0
    with pytest.raises(hl.StrideFailure) as e:
        P(x, h=h_max + 1e-6)
    assert e.value.reason == "no_touchdown"
    b = hl.stride_batch(m, np.tile(x, (2, 1)), h=[h_max - 1e-6, h_max + 1e-6])
    assert b.reasons == ["ok", "no_touchdown"] and np.isnan(b.x_next[1]).all()


@pytest.mark.parametrize("h,match", [(np.nan, "finite number"), ("a", "finite number"),
                                     (True, "finite number"), (np.inf, "finite number")])
def test_bad_heights_are_refused(h, match):
    P = hl.StrideMap(hl.preset("slip3d"))
    with pytest.raises(ValueError, match=match):
        P(np.array([1.0, 0.0, 0.2]), h=h)
    with pytest.raises(ValueError, match="finite"):
        hl.stride_batch(P.model, [[1.0, 0.0, 0.2]], h=[0.0, h])


def test_a_step_needs_the_full_state():
    # the reduced map (eq. 9) is the level ground's, at v = 1: a step changes the speed
    P = hl.StrideMap(hl.preset("slip3d"))
    with pytest.raises(ValueError, match="full state"):
        P(np.array([0.0, 0.2]), h=0.01)
    assert np.array_equal(P(np.array([0.0, 0.2]), h=0.0), P(np.array([0.0, 0.2])))
    with pytest.raises(ValueError, match="full states"):
        hl.stride_batch(P.model, [[0.0, 0.2]], h=0.01)
    with pytest.raises(ValueError, match="2 states but 3"):
        hl.stride_batch(P.model, [[1.0, 0.0, 0.2], [1.0, 0.0, 0.3]], h=[0.0, 0.1, 0.2])
