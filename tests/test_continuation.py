"""Continuation: folds and flips against the Appendix, retracing, CSV round trips."""

import json

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from hopperlab.kernels.appendix import eigenvalues_eq20, sagittal_fixed_points, sweep_angle
from hopperlab.analysis.branch import read_branch_csv, write_branch_csv
from hopperlab.cli.main import main
from hopperlab.analysis.follow import follow
from hopperlab.analysis.summary import stable_intervals
from hopperlab.cli.paper import conclusions
import hopperlab as hl

BETA2 = 2 * np.pi / 5


@pytest.fixture(scope="module")
def slip_branch():
    return follow("slip3d", "k", 5.0, 14.0, branch="lower")


def analytic_fold():
    """The fold of Δψ(β2 − δ, k) = π − 2β2: the largest k on the solution curve k(θ)."""
    target = np.pi - 2 * BETA2

    def k_of(theta):
        return brentq(lambda k: sweep_angle(theta, k) - target, 1.0, 100.0, xtol=1e-15, rtol=1e-15)

    r = minimize_scalar(lambda th: -k_of(th), bounds=(0.5, 1.1), method="bounded",
                        options={"xatol": 1e-10})
    return -r.fun, BETA2 - r.x


def analytic_flip():
    """The k on the lower branch where eq. (20)'s in-plane eigenvalue is −1."""
    def lam2_plus_1(k):
        return eigenvalues_eq20(sagittal_fixed_points(k)[0], k)[1] + 1.0
    return brentq(lam2_plus_1, 6.5, 8.0, xtol=1e-13, rtol=1e-15)


def test_fold_matches_the_analytic_condition(slip_branch):
    k_fold, d_fold = analytic_fold()
    folds = [sp for sp in slip_branch.special if sp.kind == "fold"]
    assert len(folds) == 1
    assert abs(folds[0].p - k_fold) <= 1e-7
    assert abs(folds[0].x[-1] - d_fold) <= 1e-4  # δ is flat at the fold: only √ precision


def test_flip_of_the_lower_branch_matches_eq20(slip_branch):
    flips = [sp for sp in slip_branch.special if sp.kind == "flip" and sp.block == "in-plane"]
    assert len(flips) == 1
    assert abs(flips[0].p - analytic_flip()) <= 1e-7
    assert abs(flips[0].eigenvalue + 1) <= 1e-9


def test_every_row_is_an_analytic_fixed_point(slip_branch):
    assert set(slip_branch.segment) == {0, 1}  # through the fold and back
    assert set(slip_branch.half) == {"lower", "upper"}
    assert np.max(slip_branch.residual) <= 1e-10
    assert slip_branch.p[0] == 5.0 and slip_branch.p[-1] == pytest.approx(5.0, abs=1e-12)
    for i in range(0, len(slip_branch), 7):
        k, d = slip_branch.p[i], slip_branch.x[i, -1]
        assert min(abs(d - r) for r in sagittal_fixed_points(k)) <= 1e-9
        lam1, lam2 = eigenvalues_eq20(d, k)
        assert abs(slip_branch.out_of_plane[i, 0] - lam1) <= 1e-7
        assert abs(slip_branch.in_plane[i, 0, 0] - lam2) <= 1e-7


def test_continuation_back_reproduces_the_same_points(slip_branch):
    """Starting on the upper half runs the branch the other way round: same curve, same
    special points."""
    back = follow("slip3d", "k", 5.0, 14.0, branch="upper")
    assert back.x[0, -1] == pytest.approx(slip_branch.x[-1, -1], abs=1e-10)
    assert back.x[-1, -1] == pytest.approx(slip_branch.x[0, -1], abs=1e-10)
    a = sorted((sp.kind, sp.p) for sp in slip_branch.special)
    b = sorted((sp.kind, sp.p) for sp in back.special)
    assert [x[0] for x in a] == [x[0] for x in b]
    assert np.allclose([x[1] for x in a], [x[1] for x in b], atol=1e-9)
    # any point of one lies on the other: interpolate the forward half in k
    for half in ("lower", "upper"):
        fwd = slip_branch.half == half
        rev = back.half == half
        kf, df = slip_branch.p[fwd], slip_branch.x[fwd, -1]
        order = np.argsort(kf)
        k_in = back.p[rev][(back.p[rev] > kf.min() + 0.1) & (back.p[rev] < kf.max() - 0.1)]
        d_in = back.x[rev, -1][(back.p[rev] > kf.min() + 0.1) & (back.p[rev] < kf.max() - 0.1)]
        for k, d in zip(k_in, d_in):
            exact = min(sagittal_fixed_points(k), key=lambda r: abs(r - d))
            assert abs(d - exact) <= 1e-9
        assert np.max(np.abs(np.interp(k_in, kf[order], df[order]) - d_in)) < 1e-2


def test_continuation_in_other_parameters():
    """beta2 and kappa_h: every point a fixed point; RHex's out-of-plane eigenvalue moves with
    κ_h while its in-plane one does not."""
    b = follow("slip3d", "beta2", 1.25, 1.3, fixed={"k": 10.0})
    assert b.p.min() == pytest.approx(1.25) and b.p.max() == pytest.approx(1.3)
    for i in (0, len(b) // 2, len(b) - 1):
        beta2, d = b.p[i], b.x[i, -1]
        assert min(abs(d - r) for r in sagittal_fixed_points(10.0, beta2=beta2)) <= 1e-9
    h = follow("rhex", "kappa_h", 2.0, 20.0, fixed={"k": 10.0})
    assert np.ptp(h.in_plane[:, 0, 0].real) < 1e-9
    assert np.ptp(h.out_of_plane[:, 0].real) > 0.1


def test_a_branch_names_its_hopper_at_its_first_row(slip_branch):
    """``Branch.model`` is the Model at p[0] (route: the preset built there); the roach's is
    the roach retracing the first row's 3D-SLIP gait."""
    assert slip_branch.model == hl.preset("slip3d", k=float(slip_branch.p[0]))
    R = follow("roach", "k", 9.0, 11.0, branch="upper")
    want = hl.preset("roach", k=float(R.p[0]))  # the upper 3D-SLIP gait retraced, as follow's
    assert R.model.name == "roach" and R.model.k == R.p[0]
    assert R.model.design_delta2 == pytest.approx(want.design_delta2, abs=1e-10)
    for leg, other in zip(R.model.legs, want.legs):
        assert np.allclose(leg.foot, other.foot, rtol=0, atol=1e-10)


def test_branch_csv_round_trips(slip_branch, tmp_path):
    for B in (slip_branch, follow("roach", "k", 9.0, 11.0, branch="upper")):
        path = tmp_path / f"{B.model.name}.csv"
        write_branch_csv(B, path)
        C = read_branch_csv(path)
        assert C.model == B.model and C.param == B.param and C.keys == B.keys
        assert C.stops == B.stops
        assert list(C.half) == list(B.half)
        for name in ("p", "x", "segment", "residual", "eigenvalues", "in_plane", "out_of_plane"):
            assert np.array_equal(getattr(B, name), getattr(C, name), equal_nan=True), name
        assert [(s.kind, s.block, s.pieces, s.p, s.after_row) for s in B.special] == \
               [(s.kind, s.block, s.pieces, s.p, s.after_row) for s in C.special]
        for s, t in zip(B.special, C.special):
            assert np.array_equal(s.x, t.x) and s.eigenvalue == t.eigenvalue


def test_verdicts_follow_the_data(slip_branch):
    """Conclusions are computed from branches: changing the data changes the verdict."""
    import dataclasses
    br = {n: follow(n, "k", 5.0, 14.0) for n in ("kangaroo", "rhex")}
    br["roach"] = follow("roach", "k", 9.0, 11.0, branch="upper")
    br["slip3d"] = slip_branch
    before = {c["claim"][:10]: c["status"] for c in conclusions(br)}
    assert before["3D-SLIP is"] == "reproduced" and before["RHex: stab"] == "reproduced"
    # a RHex whose out-of-plane eigenvalue were 3D-SLIP's would not be stable anywhere
    r = br["rhex"]
    worse = dataclasses.replace(r, eigenvalues=r.eigenvalues * 4, out_of_plane=r.out_of_plane * 4)
    after = {c["claim"][:10]: c["status"] for c in conclusions({**br, "rhex": worse})}
    assert after["RHex: stab"] == "not reproduced"
    assert stable_intervals(worse, "lower") == []


def test_branch_command(tmp_path, capsys):
    out = tmp_path / "b.csv"
    assert main(["branch", "kangaroo", "--param", "k", "--from", "8", "--to", "10",
                 "--out", str(out)]) == 0
    # the file holds its hopper whole: the kangaroo at the first row's k (route: the preset)
    B = read_branch_csv(out)
    assert B.model == hl.preset("kangaroo", k=float(B.p[0]))
    capsys.readouterr()
    assert main(["branch", "slip3d", "--param", "k", "--from", "6", "--to", "14", "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert {sp["kind"] for sp in obj["special_points"]} == {"fold", "flip"}
    assert main(["branch", "slip3d", "--param", "mass", "--from", "1", "--to", "2"]) == 2
    # no gait to start from (3D-SLIP's branches fold below 30: the Appendix map has no fixed
    # point there): a valid question without an answer
    assert main(["branch", "slip3d", "--param", "k", "--from", "30", "--to", "40"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "Traceback" not in err


def test_torus_test_function_vanishes_for_a_complex_pair_on_the_circle():
    """det(B ⊙ B − I) = Π_{i<j} (λ_i λ_j − 1): zero exactly when a pair has λ_i λ_j = 1."""
    from hopperlab.maps.eigen import bialternate_minus_identity as _bialternate_minus_identity
    rng = np.random.default_rng(5)
    for m in (2, 3):
        B = rng.normal(size=(m, m))
        lam = np.linalg.eigvals(B)
        expected = np.prod([lam[i] * lam[j] - 1 for i in range(m) for j in range(i)])
        assert np.linalg.det(_bialternate_minus_identity(B)) == pytest.approx(expected.real, rel=1e-10)
    # a rotation by 0.3 rad scaled by r: the pair crosses the circle at r = 1
    for r, sign in ((0.9, -1), (1.1, 1)):
        R = r * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
        assert np.sign(np.linalg.det(_bialternate_minus_identity(R))) == sign


def test_slip3d_in_beta1_turns_its_gait_rigidly():
    """3D-SLIP's stance force is central about the foot and flight is symmetric about the
    vertical, so a feet placement turned by β1 turns the gait: (δ1, δ2) = (β1, δ2*) with the
    eigenvalues unchanged (an exact symmetry). β1 breaks mirror symmetry, so δ1 is free."""
    b = follow("slip3d", "beta1", -0.3, 0.3, fixed={"k": 10.0}, start=0.0)
    d_star = sagittal_fixed_points(10.0)[0]  # the Appendix map's lower fixed point
    lam1, lam2 = eigenvalues_eq20(d_star, 10.0)
    assert b.p.min() == pytest.approx(-0.3) and b.p.max() == pytest.approx(0.3)
    assert np.max(np.abs(b.x[:, 0] - b.p)) <= 1e-9
    assert np.max(np.abs(b.x[:, 1] - d_star)) <= 1e-9
    lam = np.sort(np.abs(b.eigenvalues[:, 0]), axis=1)
    assert np.max(np.abs(lam - sorted([abs(lam1), abs(lam2)]))) <= 1e-7
    assert np.max(b.residual) <= 1e-10


def test_a_parameter_that_breaks_the_mirror_frees_delta1():
    """The kangaroo with β1 ≠ 0 is not mirror symmetric: its gaits leave the sagittal plane and
    every row is still a fixed point of the full map (checked by the scipy route)."""
    from hopperlab.reference import stride_scipy
    b = follow("kangaroo", "beta1", 0.0, 0.2, fixed={"k": 10.0})
    assert np.max(b.residual) <= 1e-10
    i = len(b) - 1
    assert abs(b.x[i, 0]) > 1e-3  # off the plane
    m = hl.preset("kangaroo", k=10.0, beta1=float(b.p[i]))
    x_next = stride_scipy(m, np.array([1.0, *b.x[i]]))[0]
    assert np.max(np.abs(x_next[1:] - b.x[i])) <= 1e-9


@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex", "roach"])
def test_a_long_range_turns_at_the_fold_with_the_same_stable_intervals(name):
    """Over k ∈ [5, 100] the branch turns at its fold (no gait beyond it) and comes back: the
    same fold, special points and stable intervals as over [5, 14], every end a located point
    (a crossing, the fold, or where one of the roach's pieces ends). An invariance of the
    continuation under its range; the intervals themselves are checked against independent
    routes (the Appendix map, solve_ivp, the roach leg's extension rate) in test_headline.py."""
    branch = "upper" if name == "roach" else "lower"
    short = follow(name, "k", 5.0, 14.0, branch=branch)
    long = follow(name, "k", 5.0, 100.0, branch=branch)
    for b in (short, long):
        folds = [sp for sp in b.special if sp.kind == "fold"]
        assert len(folds) == 1 and b.stops == ("range",)
        assert b.p.max() < 14.0 and np.max(b.residual) <= 1e-10
    assert folds[0].p == pytest.approx([sp.p for sp in short.special if sp.kind == "fold"][0], abs=1e-8)
    for half in ("lower", "upper"):
        a, c = stable_intervals(short, half), stable_intervals(long, half)
        assert len(a) == len(c), (half, a, c)
        for (a0, a1), (c0, c1) in zip(a, c):
            assert abs(a0 - c0) <= 1e-7 and abs(a1 - c1) <= 1e-7


def test_labels_do_not_depend_on_the_direction():
    """From k = 10 down to 5 on the lower gait: every row is on the lower half (the Appendix
    map's lower fixed point) and the flip there is the lower branch's (eq. 20's λ2 = −1)."""
    b = follow("kangaroo", "k", 10.0, 5.0, branch="lower")
    assert set(b.half) == {"lower"}
    flips = [sp for sp in b.special if sp.kind == "flip"]
    assert len(flips) == 1 and b.half[flips[0].after_row] == "lower"
    # the interval starts at the located flip (itself checked against eq. 20 above)
    assert stable_intervals(b, "lower")[0][0] == pytest.approx(flips[0].p, abs=1e-12)
    s = follow("slip3d", "k", 10.0, 5.0, branch="lower")
    for k, d in zip(s.p, s.x[:, -1]):
        assert abs(d - sagittal_fixed_points(k)[0]) <= 1e-9


def test_a_branch_that_leaves_the_domain_says_where_and_why():
    """With gravity in stance, 3D-SLIP's gait at k = 10 folds at k ≈ 17.25 and its other half
    runs towards grazing touchdowns (δ2 → 0 near k ≈ 11.46, strides beside it never come back
    down): the branch says so and stops there, its last row still a fixed point of the scipy
    route."""
    from hopperlab.reference import stride_scipy
    b = follow("slip3d", "k", 10.0, 60.0, branch="upper", fixed={"stance_gravity": True})
    assert len(b.stops) == 1 and "touchdowns graze" in b.stops[0]
    assert 11.46 < b.p[-1] < 11.6 and b.x[-1, -1] < 1e-3
    m = hl.preset("slip3d", k=float(b.p[-1]), stance_gravity=True)
    assert np.max(np.abs(stride_scipy(m, b.x[-1])[0] - b.x[-1])) <= 1e-9
    assert np.max(b.residual) <= 1e-10
    # a stride that fails, with its reason, ends a branch too: the corrector's reason is kept
    with pytest.raises(ValueError) as e:
        follow("slip3d", "k", 20.0, 30.0)
    assert "no sagittal gait" in str(e.value)


def test_follow_takes_a_model_and_rejects_bad_ranges():
    m = hl.load_model("examples/models/slip3d.toml").with_(k=10.0)
    b = follow(m, "k", 6.0, 8.0, rtol=1e-11, atol=1e-11)
    for k, d in zip(b.p, b.x[:, -1]):  # the Appendix map's fixed points
        assert min(abs(d - r) for r in sagittal_fixed_points(k)) <= 1e-8
    for bad in (dict(p_to=float("inf")), dict(p_to=6.0)):
        with pytest.raises(ValueError) as e:
            follow(m, "k", 6.0, **bad)
        assert "--" not in str(e.value)
    with pytest.raises(ValueError):
        follow(m, "D", 0.2, 0.3)  # a Model has no D: that is the kangaroo preset's


def test_where_a_roach_piece_ends_is_located():
    """On the roach's upper half one liftoff piece (leg 0 just after its law ends) exists only
    below k ≈ 13.1737: there its leg meets the liftoff surface at zero speed and the piece's
    eigenvalue diverges. Direct gait solves on either side (no continuation) bracket the
    located end."""
    b = follow("roach", "k", 13.0, 13.18, branch="upper")
    (edge,) = [sp for sp in b.special if sp.kind == "piece"]
    assert edge.pieces == ((0, 1),) and b.half[edge.after_row] == "upper"
    below = hl.find_gait(hl.preset("roach", k=edge.p - 1e-6, branch="upper"))
    above = hl.find_gait(hl.preset("roach", k=edge.p + 1e-6, branch="upper"))
    assert (0, 1) in {(q.leg, q.side) for q in below.stability}
    assert (0, 1) not in {(q.leg, q.side) for q in above.stability}
    assert below.spectral_radius > 100  # diverging as the end nears
    assert stable_intervals(b, "upper")[-1][0] == pytest.approx(edge.p, abs=1e-12)


def test_the_spectrum_of_one_matrix_is_that_of_a_stack_of_it():
    """``spectrum`` takes one Jacobian or a stack: a decoupled 2 × 2 (row δ1 zero off the
    diagonal) gives its diagonal entries as in-plane and out-of-plane eigenvalues (closed
    form: a triangular matrix's eigenvalues are its diagonal), alone as in a stack."""
    from hopperlab.maps.eigen import spectrum

    J = np.array([[0.5, 0.0], [0.1, 0.3]])  # δ1 first: row 0 vanishes off the diagonal
    w, inp, out, dec = spectrum(J, 0)
    assert bool(dec) and out == 0.5 and inp.tolist() == [0.3] and w.tolist() == [0.5, 0.3]
    stack = spectrum(np.stack([J, J]), 0)
    for one, many in zip((w, inp, out, dec), stack):
        assert np.array_equal(np.asarray(one), np.asarray(many)[0])
