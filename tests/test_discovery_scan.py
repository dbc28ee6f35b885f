"""The adaptive scan against functions whose roots are known in closed form: the places a
sampled search misses roots (two in one cell, one beside a failing interval, a tangency)."""

import math

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.maps.discovery import EDGE_TOL, scan
from hopperlab.kernels.status import StrideFailure


def test_two_roots_inside_one_grid_cell():
    # roots at 0.5 ± 1e-4: both inside one cell of a 300-point grid on (0, π/2) (spacing 5e-3)
    f = lambda d: (d - 0.5) ** 2 - 1e-8  # noqa: E731
    s = scan(f, 0.0, math.pi / 2)
    assert s.spacing > 2e-4
    assert len(s.roots) == 2
    assert s.roots[0] == pytest.approx(0.5 - 1e-4, abs=1e-12)
    assert s.roots[1] == pytest.approx(0.5 + 1e-4, abs=1e-12)


def test_a_root_beside_a_failing_interval():
    # f fails above 0.3 + 1e-7; its only root is at 0.3, between the last grid point and the edge
    def f(d):
        if d > 0.3 + 1e-7:
            raise StrideFailure("no_touchdown", "fails")
        return 0.3 - d + 0.0 * d
    s = scan(f, 0.0, math.pi / 2)
    assert len(s.roots) == 1 and s.roots[0] == pytest.approx(0.3, abs=1e-12)
    (a, b, why), = s.failures
    assert why == "no_touchdown" and a == pytest.approx(0.3 + 1e-7, abs=2 * EDGE_TOL)


def test_a_root_pair_hugging_a_failing_edge():
    # two roots 3e-8 and 7e-8 below an edge at 0.2: found in the bisection's samples
    edge = 0.2

    def f(d):
        if d > edge:
            raise StrideFailure("ground", "fails")
        return (d - (edge - 3e-8)) * (d - (edge - 7e-8)) * 1e12
    s = scan(f, 0.0, math.pi / 2)
    assert len(s.roots) == 2
    assert s.roots[0] == pytest.approx(edge - 7e-8, abs=1e-13)
    assert s.roots[1] == pytest.approx(edge - 3e-8, abs=1e-13)


def test_a_root_in_a_working_window_between_two_failure_reasons():
    # strides work only on [0.4, 0.40004], inside one grid cell (5.2e-3), with a root at
    # 0.40002; both grid samples beside it fail, for different reasons (no touchdown below,
    # a reversal and then the ground above): the reason edge is bisected into the window
    def f(d):
        if d < 0.4:
            raise StrideFailure("no_touchdown", "fails")
        if d > 0.40005:
            raise StrideFailure("ground", "fails")
        if d > 0.40004:
            raise StrideFailure("reversal", "fails")
        return d - 0.40002
    s = scan(f, 0.0, math.pi / 2)
    assert len(s.roots) == 1 and s.roots[0] == pytest.approx(0.40002, abs=1e-12)


def test_no_root_is_stated_with_the_closest_approach():
    # a minimum of 1e-6 above zero at 0.7: no root, and the scan says how close it came
    s = scan(lambda d: (d - 0.7) ** 2 + 1e-6, 0.0, math.pi / 2)
    assert s.roots == ()
    assert s.closest[0] == pytest.approx(1e-6, rel=1e-3) and s.closest[1] == pytest.approx(0.7, abs=1e-4)
    assert "smallest |δ2′ − δ2| = 1e-06" in s.describe()


def test_roots_of_a_many_rooted_function():
    # sin(40 d) has roots at jπ/40: twenty of them in (0, π/2), none invented
    s = scan(lambda d: math.sin(40 * d), 0.0, math.pi / 2)
    expected = [j * math.pi / 40 for j in range(1, 20)]
    assert len(s.roots) == len(expected)
    assert np.max(np.abs(np.array(s.roots) - expected)) <= 1e-12


def test_a_backward_bounce_is_a_failure_not_a_stride():
    # δ2 = β2: the touchdown velocity points along the leg at the foot; the body comes back
    # along the leg (docs/conventions.md), so δ1' would be ±π
    P = hl.StrideMap(hl.preset("slip3d", k=10.0))
    with pytest.raises(hl.StrideFailure) as e:
        P(np.array([0.0, P.model.beta2]))
    assert e.value.reason == "reversal"
    with pytest.raises(hl.StrideFailure) as e:  # touching down while moving backwards
        P(np.array([2.0, 0.2]))
    assert e.value.reason == "reversal"
    r = hl.stride_batch(P.model, [[0.0, P.model.beta2], [0.0, 0.17]])
    assert r.reasons == ["reversal", "ok"]


@pytest.mark.parametrize("k,beta2", [(0.5, 2 * math.pi / 5), (10.0, 1.5), (10.0, 1.57)])
def test_gaits_hugging_the_ends_of_the_scan_match_the_appendix(k, beta2):
    """Gaits within one grid cell of δ2 = 0 or of π/2 (the Appendix map's fixed points:
    δ2 = 0.00506 at k = 0.5, 0.00120 at β2 = 1.5; 1.56902 at β2 = 1.57)."""
    from hopperlab.kernels.appendix import sagittal_fixed_points
    expected = sagittal_fixed_points(k, beta2=beta2)
    found = hl.find_gaits(hl.preset("slip3d", k=k, beta2=beta2))
    assert len(found) == len(expected)
    for g, d in zip(found, expected):
        assert g.delta2 == pytest.approx(d, abs=1e-9)


def test_a_hopper_without_mirror_symmetry_gets_its_gaits_off_the_heading():
    """Two legs at (±0.3, 0, 0) with the feet turned by β1 = 0.3: four forward gaits, each a
    fixed point of the scipy route; the scan at the heading alone brackets two of them.
    ``lower`` / ``upper`` are the sagittal gaits at β1 = 0 followed in β1 (here by the test's
    own small steps of gait_batch), the two that touch down almost sideways at the flight's
    apex are ``askew``."""
    from hopperlab.reference import stride_scipy
    legs = (hl.Leg((0.3, 0.0, 0.0), 0.5), hl.Leg((-0.3, 0.0, 0.0), 0.5))
    m = hl.Model(legs=legs, k=10.0, beta1=0.3, name="two")
    gaits = hl.find_gaits(m)
    assert len(gaits) == 4 and [g.branch for g in gaits] == ["askew", "lower", "upper", "askew"]
    for g in gaits:
        x_next = stride_scipy(m, g.x, rtol=1e-12, atol=1e-12)[0]
        assert np.max(np.abs(x_next - g.x)) <= 1e-9
    for g0 in hl.find_gaits(m.with_(beta1=0.0)):  # natural continuation in β1, 300 steps
        x = g0.x
        for b1 in np.linspace(0.0, 0.3, 301)[1:]:
            x = hl.gait_batch(m, [x], params={"beta1": [b1]}).x[0]
        assert np.all(np.isfinite(x))
        same = [g for g in gaits if np.max(np.abs(g.x - x)) <= 1e-8]
        assert [g.branch for g in same] == [g0.branch]
    from hopperlab.maps.gait import sagittal_scan
    assert len(sagittal_scan(hl.StrideMap(m)).roots) < 4  # the heading's scan alone misses some


def test_scans_in_lockstep_equal_each_scan_alone():
    # route: each function's scan on its own (one δ2 at a time) and its roots in closed form;
    # in lockstep every stage asks for all the scans' samples at once, and no scan's samples
    # or answer may depend on the others beside it
    from hopperlab.maps.discovery import scans

    def failing_above(edge):
        def f(d):
            if d > edge:
                raise StrideFailure("ground", "fails")
            return (d - (edge - 3e-8)) * (d - (edge - 7e-8)) * 1e12
        return f

    fs = [lambda d: (d - 0.5) ** 2 - 1e-8, lambda d: (d - 0.7) ** 2 + 1e-6,
          lambda d: math.sin(40 * d), failing_above(0.2), lambda d: 1.0 + d]
    roots = [(0.5 - 1e-4, 0.5 + 1e-4), (), tuple(j * math.pi / 40 for j in range(1, 20)),
             (0.2 - 7e-8, 0.2 - 3e-8), ()]

    def evaluate(k, d):
        values, reasons = np.empty(len(d)), []
        for i, (ki, di) in enumerate(zip(k, d)):
            try:
                values[i], why = fs[ki](float(di)), None
            except StrideFailure as e:
                values[i], why = math.nan, e.reason
            reasons.append(why)
        return values, reasons

    together = scans(evaluate, len(fs), 0.0, math.pi / 2)
    for f, s, expected in zip(fs, together, roots):
        assert s == scan(f, 0.0, math.pi / 2)
        assert len(s.roots) == len(expected)
        assert np.max(np.abs(np.array(s.roots) - expected), initial=0.0) <= 1e-12


def test_a_row_of_hoppers_scanned_in_lockstep_equals_each_scan_alone():
    # route: each hopper's own scan through its own StrideMap (one compiled call per stage for
    # one hopper); the kangaroo along k across its fold, with and without gaits
    from hopperlab.maps.batch import Solver
    from hopperlab.maps.gait import sagittal_scan, sagittal_scans

    ks = [6.0, 12.0, 13.0, 13.5, 20.0]
    solver = Solver(hl.preset("kangaroo", k=ks[0]))
    together = sagittal_scans([(solver, solver.params(k=k)) for k in ks])
    alone = [sagittal_scan(hl.StrideMap(hl.preset("kangaroo", k=k))) for k in ks]
    assert together == alone
    assert {len(s.roots) for s in alone} == {0, 2}
    # hoppers of different shapes (their own records), mixed with one another in a batch
    models = [hl.preset("kangaroo", k=13.3, D=D) for D in (0.1, 0.3, 0.5)] + \
        [hl.preset("slip3d", k=k) for k in (13.0, 14.0)]
    together = sagittal_scans([(Solver(m), Solver(m).par) for m in models])
    assert together == [sagittal_scan(hl.StrideMap(m)) for m in models]
