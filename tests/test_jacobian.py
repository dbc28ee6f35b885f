"""Exact Jacobians: central differences where smooth, eq. (20), one-sided rays per piece."""

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.kernels.appendix import eigenvalues_eq20
from hopperlab.reference import stride_scipy
from conftest import central_difference

SMOOTH_CASES = [
    ("slip3d", {}, [0.03, 0.2]),
    ("slip3d", {"stance_gravity": True}, [0.05, 0.8]),
    ("kangaroo", {}, [0.03, 0.3]),
    ("kangaroo", {"stance_gravity": True}, [-0.04, 0.75]),
    ("kangaroo", {"liftoff": "each"}, [0.05, 0.3]),
    ("rhex", {}, [0.02, 0.25]),
    ("rhex", {"stance_gravity": True, "k": 20.0}, [0.03, 0.4]),
    ("roach", {}, [1.02, 0.01, 0.75]),
    ("roach", {"liftoff": "each"}, [0.99, -0.02, 0.72]),
]


def _model(name, params):
    rule = params.get("liftoff")
    base = {key: v for key, v in params.items() if key != "liftoff"}
    m = hl.preset(name, **base)
    return m.with_(liftoff=rule) if rule else m


@pytest.mark.parametrize("name,params,x", SMOOTH_CASES)
def test_jacobian_matches_central_differences(name, params, x):
    P = hl.StrideMap(_model(name, params))
    x = np.array(x)
    s = P.evaluate(x, jacobian=True)
    assert len(s.pieces) == 1
    fd = central_difference(P, x, 1e-5)
    assert np.max(np.abs(s.jacobian - fd)) <= 1e-6


def _richardson_jacobian(f, x, h):
    """Fourth-order central differences, column by column."""
    return (4 * central_difference(f, x, h) - central_difference(f, x, 2 * h)) / 3


# lateral foot placement (docs/conventions.md): β1 = −G·v_x moves the foot, and with it the passive rest
# lengths of legs whose feet are off the virtual foot (the kangaroo's)
PLACEMENT_CASES = [
    ("slip3d", {"placement_gain": 5.0}, [0.03, 0.2]),
    ("slip3d", {"placement_gain": 5.0}, [-0.05, 0.6]),
    ("slip3d", {"placement_gain": 5.0}, [1.05, 0.03, 0.2]),
    ("slip3d", {"placement_gain": 5.0, "stance_gravity": True}, [0.04, 0.8]),
    ("kangaroo", {"placement_gain": 2.0}, [0.03, 0.3]),
    ("rhex", {"placement_gain": 3.0}, [0.02, 0.4]),
]


@pytest.mark.parametrize("name,params,x", PLACEMENT_CASES)
def test_jacobian_with_foot_placement_matches_central_differences(name, params, x):
    """Smooth states off any fixed point (one piece): exact Jacobian vs a fourth-order central
    difference (h = 1e-4, truncation ~1e-11 here)."""
    m = hl.preset(name, **params)
    P = hl.StrideMap(m)
    x = np.array(x)
    s = P.evaluate(x, jacobian=True)
    assert len(s.pieces) == 1
    # route: finite differences of the stride map
    assert np.max(np.abs(s.jacobian - _richardson_jacobian(P, x, 1e-4))) <= 1e-8
    # the placement really enters: without it the Jacobian differs
    J0 = hl.StrideMap(m.with_(placement_gain=0.0)).jacobian(x)
    assert np.max(np.abs(s.jacobian - J0)) > 1e-2


def test_jacobian_with_foot_placement_matches_solve_ivp_differences():
    """The same against finite differences of the scipy route, which implements the placement
    law (and the rest lengths it implies) on its own."""
    m = hl.preset("kangaroo", placement_gain=2.0)
    x = np.array([0.03, 0.3])
    # route: fourth-order central differences of hopperlab.reference at 1e-13
    fd = _richardson_jacobian(lambda y: stride_scipy(m, y, rtol=1e-13, atol=1e-13)[0], x, 1e-4)
    assert np.max(np.abs(hl.StrideMap(m).jacobian(x) - fd)) <= 1e-8


def test_jacobian_matches_eq20(models, slip_fixed_points):
    P = hl.StrideMap(models["slip3d"])
    for d in slip_fixed_points:
        J = P.jacobian(np.array([0.0, d]))
        lam1, lam2 = eigenvalues_eq20(d, 10.0)
        assert abs(J[0, 0] - lam1) <= 1e-8 and abs(J[1, 1] - lam2) <= 1e-8
        assert abs(J[0, 1]) <= 1e-8 and abs(J[1, 0]) <= 1e-8


def _one_sided(P, x, d, eps):
    """Second-order one-sided difference along the ray x + t d, t ≥ 0."""
    return (-3 * P(x) + 4 * P(x + eps * d) - P(x + 2 * eps * d)) / (2 * eps)


@pytest.mark.parametrize("name", ["kangaroo", "roach"])
def test_every_piece_matches_one_sided_rays(gaits, name):
    """At the kangaroo's and roach's fixed points several legs lift at once: each ray
    realises one piece, and that piece's Jacobian predicts the ray's derivative."""
    G = gaits[name, "upper"]
    P = hl.StrideMap(G.model)
    x = G.x
    pieces = {(p.leg, p.side): p.jacobian for p in G.stride.pieces}
    assert len(pieces) >= 2
    law_end = max((leg.rest_length.duration for leg in G.model.legs
                   if hasattr(leg.rest_length, "duration")), default=None)
    rng = np.random.default_rng(1)
    seen = set()
    for _ in range(40):
        d = rng.normal(size=x.size)
        d /= np.linalg.norm(d)
        eps = 1e-5
        s = P.evaluate(x + eps * d)
        side = 0 if law_end is None else (1 if s.stance_time > law_end else -1)
        J = pieces[s.leg, side]
        err = np.max(np.abs(_one_sided(P, x, d, eps) - J @ d))
        assert err <= 1e-6, (s.leg, side, err)
        seen.add((s.leg, side))
    # the pieces really differ: a central difference would average them
    assert len(seen) >= 2
    Js = list(pieces.values())
    assert max(np.max(np.abs(a - b)) for a in Js for b in Js) > 1e-3
