"""Hoppers without mirror symmetry (β1 ≠ 0): their lower / upper gaits continue the sagittal
ones, and fixed points that only graze the ground at the flight's apex are not gaits."""

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.reference import stride_scipy


def _continued(model, branch, steps=100):
    """The test's own route: the gait on ``branch`` of the same hopper at β1 = 0 followed in
    β1 by gait_batch in ``steps`` equal steps (natural continuation, no predictor)."""
    x = hl.find_gait(model.with_(beta1=0.0), branch=branch).x
    for b1 in np.linspace(0.0, model.beta1, steps + 1)[1:]:
        x = hl.gait_batch(model, [x], params={"beta1": [b1]}).x[0]
    return x


@pytest.mark.parametrize("k", [6.0, 8.0, 10.0, 12.0, 13.0])
@pytest.mark.parametrize("beta1", [0.02, 0.1])
def test_rhex_lower_gait_continues_the_sagittal_one(k, beta1):
    m = hl.preset("rhex", k=k, beta1=beta1)
    g = hl.find_gait(m, branch="lower")
    x = _continued(m, "lower")
    assert np.max(np.abs(g.x - x)) <= 1e-9
    assert g.stride.stance_time > 0.1  # a stance, not a graze (sagittal gaits: about 0.6)
    # route: scipy's solve_ivp stride at tight tolerance maps the gait onto itself
    assert np.max(np.abs(stride_scipy(m, g.x, rtol=1e-12, atol=1e-12)[0] - g.x)) <= 1e-9


def test_the_issues_cases_against_published_and_scipy_values():
    # route: the values a continuation from β1 = 0 gave outside the package, to their digits
    g = hl.find_gait(hl.preset("rhex", k=10, beta1=0.02), branch="lower")
    assert g.x == pytest.approx([0.01293461, 0.17045522], abs=1e-8)
    assert g.spectral_radius == pytest.approx(0.365946, abs=1e-6) and g.stable
    # route: the kangaroo's lower branch at β1 = 0.1 followed in k (its fold moves past 14)
    g = hl.find_gait(hl.preset("kangaroo", k=14, beta1=0.1), branch="lower")
    assert g.x == pytest.approx([-0.10090, 0.31670], abs=1e-5)
    assert g.spectral_radius == pytest.approx(0.8459, abs=1e-4) and g.stable
    # route: scipy's solve_ivp stride at tight tolerance maps each gait onto itself
    x_next = stride_scipy(g.model, g.x, rtol=1e-12, atol=1e-12)[0]
    assert np.max(np.abs(x_next - g.x)) <= 1e-9


@pytest.mark.parametrize("k", [12.8, 13.15, 13.5])
def test_kangaroo_gait_where_newton_from_the_slice_walks_to_another_root(k):
    """Newton from a root of the scan's slice δ1 = β1 ends at another gait: not an error."""
    m = hl.preset("kangaroo", k=k, beta1=0.1)
    g = hl.find_gait(m)
    # route: the branch followed in k from k = 12 (pseudo-arclength, its own corrector)
    b = hl.follow(m, "k", 12.0, 13.6)
    i = int(np.argmin(np.abs(b.p - k)))
    assert abs(b.p[i] - k) < 0.05 and abs(b.x[i][-1] - g.delta2) < 0.01
    gaits = hl.find_gaits(m)
    assert any(np.max(np.abs(h.x - g.x)) <= 1e-9 for h in gaits)
    assert g.branch == "lower" and g.stable
    # route: scipy's solve_ivp stride at tight tolerance maps the gait onto itself
    assert np.max(np.abs(stride_scipy(m, g.x, rtol=1e-12, atol=1e-12)[0] - g.x)) <= 1e-9


def test_rhex_branch_at_beta1_starts_from_the_continued_gait():
    b = hl.follow("rhex", "k", 6.0, 12.0, fixed={"beta1": 0.1})
    assert len(b) > 10 and np.all(b.x[:, -1] > 0.05)  # no graze at the flight's apex


@pytest.mark.parametrize("name,k,beta1,start", [
    ("rhex", 10.0, 0.02, [1.566, 1.349e-6]),
    ("kangaroo", 14.0, 0.1, [0.7667, 1.22e-10]),
])
def test_a_graze_at_the_flights_apex_is_not_a_gait(name, k, beta1, start):
    """Touchdowns at the apex that slide along the leg map onto themselves to rounding (the
    issue's pseudo-gaits, stance times 4e-9 to 0.015): Newton ends there, and the map's
    Jacobian there has an eigenvalue near +1 and another in the thousands."""
    m = hl.preset(name, k=k, beta1=beta1)
    with pytest.raises(hl.GaitNotFound, match="a graze at the apex of the flight"):
        hl.find_gait(m, guess=start)
    b = hl.gait_batch(m, [start])
    assert b.status[0] != 0 and np.all(np.isnan(b.x[0]))


@pytest.mark.parametrize("name", ["rhex", "kangaroo", "slip3d"])
@pytest.mark.parametrize("beta1", [0.02, 0.1])
def test_no_listed_gait_is_a_graze(name, beta1):
    for g in hl.find_gaits(hl.preset(name, k=10, beta1=beta1)):
        rise = np.sin(g.delta2) ** 2 / (2 * g.model.g)  # the flight's rise above touchdown
        assert rise > 1e-10 and g.stride.stance_time > 1e-8
        assert g.residual <= 1e-3 * g.delta2


def _cells(ds, names):
    ds = ds.transpose(*names, "branch", ...)
    return {v: ds[v].values for v in ("delta1", "delta2", "spectral_radius", "status")}


def _assert_same_cells(a, b, names):
    ca, cb = _cells(a, names), _cells(b, names)
    for v in ca:
        A, B = ca[v], cb[v]
        if A.dtype.kind == "f":
            assert np.array_equal(np.isnan(A), np.isnan(B)), v
            assert np.nanmax(np.abs(A - B), initial=0.0) <= 1e-8, v
        else:
            assert np.array_equal(A, B), v


def test_an_atlas_of_an_asymmetric_hopper_does_not_depend_on_its_axes_order():
    ks, b1s = np.linspace(6, 14, 5), [0.0, 0.05, 0.1]
    a = hl.atlas("rhex", {"k": ks, "beta1": b1s})
    b = hl.atlas("rhex", {"beta1": b1s, "k": ks})
    _assert_same_cells(a, b, ("k", "beta1"))
    # route: the continuation of the sagittal lower gait, by the test's own steps
    for i, k in enumerate(ks[:4]):
        x = _continued(hl.preset("rhex", k=k, beta1=0.1), "lower", steps=50)
        assert a["delta2"].sel(branch="lower").values[i, 2] == pytest.approx(x[-1], abs=1e-9)


def test_an_atlas_of_an_asymmetric_hopper_does_not_depend_on_its_axis_direction():
    ks = np.linspace(5, 14, 37)
    a = hl.atlas("kangaroo", {"k": ks}, fixed={"beta1": 0.1})
    b = hl.atlas("kangaroo", {"k": ks[::-1]}, fixed={"beta1": 0.1}).reindex(k=ks)
    _assert_same_cells(a, b, ("k",))
    assert (a["status"].sel(branch="lower").values == 0).sum() == len(ks)  # lower everywhere


def test_results_are_read_only_and_compare_after_a_pickle_round_trip():
    import pickle
    g = hl.find_gait(hl.preset("kangaroo", k=10))
    with pytest.raises(ValueError):
        g.x[0] = 1.0
    h = pickle.loads(pickle.dumps(g))
    assert (h == g) is False and h == h  # identity, never an array's ambiguous truth value
    assert np.array_equal(h.x, g.x)
    b = hl.follow("slip3d", "k", 9.0, 10.0)
    with pytest.raises(ValueError):
        b.p[0] = 0.0
    assert pickle.loads(pickle.dumps(b)) != b


def test_model_names_and_leg_counts_are_checked():
    with pytest.raises(ValueError, match="Model.name = 5 must be a string"):
        hl.Model(legs=(hl.Leg((0.0, 0.0, 0.0), 1.0),), name=5)
    legs = tuple(hl.Leg((0.0, 0.0, 0.0), 1.0 / 65) for _ in range(65))
    with pytest.raises(ValueError, match="65 legs: at most 64"):
        hl.Model(legs=legs)


def test_a_single_off_centre_leg_is_not_split_into_in_plane_and_out_of_plane():
    m = hl.Model(legs=(hl.Leg((0.3, 0.0, 0.0), 1.0),), k=10.0, name="offset")
    for g in hl.find_gaits(m):
        assert g.in_plane is None and g.out_of_plane is None


def test_basin_with_every_cell_out_of_range():
    g = hl.find_gait(hl.preset("rhex", k=10))
    b = hl.basin(g, [0.0, 0.1], [1.5])
    assert np.all(b.strides == -1) and set(b.reasons.ravel()) == {"state out of range"}


def test_the_gait_header_prints_k_as_given():
    from hopperlab.io.report import gait_text
    assert "k = 13.18679 " in gait_text(hl.find_gait(hl.preset("slip3d", k=13.18679)))

