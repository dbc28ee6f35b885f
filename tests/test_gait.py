"""Periodic gaits and the paper's verdicts at k = 10 (docs/index.md)."""

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.kernels.appendix import eigenvalues_eq20, sagittal_fixed_points


def test_slip3d_gaits_are_the_analytic_fixed_points(gaits, slip_fixed_points):
    for b, d in zip(("lower", "upper"), slip_fixed_points):
        G = gaits["slip3d", b]
        assert abs(G.delta2 - d) <= 1e-10 and G.delta1 == 0.0 and G.v == 1.0
        lam1, lam2 = eigenvalues_eq20(d, 10.0)
        assert abs(G.out_of_plane - lam1) <= 1e-8 and abs(G.in_plane[0] - lam2) <= 1e-8


def test_paper_verdicts_at_k10(gaits):
    # 3D-SLIP: unstable on both branches, through the out-of-plane eigenvalue
    for b in ("lower", "upper"):
        G = gaits["slip3d", b]
        assert not G.stable and abs(G.out_of_plane) > 1
    assert abs(gaits["slip3d", "lower"].in_plane[0]) < 1  # SLIP's in-plane: stable on the lower
    # kangaroo and rhex: stable on the lower branch, not the upper
    for name in ("kangaroo", "rhex"):
        assert gaits[name, "lower"].stable and not gaits[name, "upper"].stable
    # roach: stable on the upper branch (every piece), three eigenvalues
    R = gaits["roach", "upper"]
    assert R.stable and R.eigenvalues.size == 3 and all(p.spectral_radius < 1 for p in R.stability)
    assert not gaits["roach", "lower"].stable


def test_decoupling_and_the_papers_comparisons(gaits):
    """Kangaroo and RHex decouple into in-plane and out-of-plane; RHex's in-plane equals
    3D-SLIP's; the kangaroo corrects out-of-plane perturbations more slowly than RHex."""
    slip, kang, rhex = (gaits[n, "lower"] for n in ("slip3d", "kangaroo", "rhex"))
    for G in (kang, rhex):
        assert G.in_plane is not None and G.out_of_plane is not None
    assert abs(rhex.in_plane[0] - slip.in_plane[0]) <= 1e-9
    assert abs(kang.out_of_plane) > abs(rhex.out_of_plane)
    assert gaits["roach", "upper"].in_plane is None  # the roach's eigenvectors are mixed


def test_kangaroo_pieces_are_mirror_images(gaits):
    G = gaits["kangaroo", "lower"]
    assert len(G.stability) == 2 and {p.leg for p in G.stability} == {0, 1}
    a, b = (p.jacobian for p in G.stability)
    M = np.diag([-1.0, 1.0])
    assert np.allclose(M @ a @ M, b, rtol=0, atol=1e-10)
    assert np.allclose(np.sort(a.diagonal()), np.sort(G.stability[0].eigenvalues.real), rtol=0,
                       atol=1e-10)


def test_roach_retraces_its_target(gaits):
    """With rest lengths from eqs. (10)–(12) the roach follows the 3D-SLIP gait exactly."""
    R = gaits["roach", "upper"]
    target = gaits["slip3d", "upper"]
    assert abs(R.v - 1) <= 1e-10 and abs(R.delta1) <= 1e-10 and abs(R.delta2 - target.delta2) <= 1e-10
    T = target.stride.stance_time
    assert abs(R.stride.stance_time - T) <= 1e-9
    t = np.linspace(0.0, T, 41)[:-1]
    yr = hl.StrideMap(R.model).stance_trajectory(np.array([1.0, 0.0, target.delta2]), t)
    ys = hl.StrideMap(target.model).stance_trajectory(target.x, t)
    assert np.max(np.abs(yr - ys)) <= 1e-10
    # the laws start at the touchdown leg lengths and the feet sit at z_m from the virtual foot
    z_m = ys[20, 2]
    for leg in R.model.legs:
        assert np.linalg.norm(leg.foot) == pytest.approx(z_m, rel=1e-9)
        r0 = np.array(R.model.touchdown_position)
        # to the accuracy of the sampled target trajectory (integrator tolerance)
        assert leg.rest_length(0.0) == pytest.approx(np.linalg.norm(r0 - leg.foot), abs=1e-10)


def test_general_fixed_point_from_a_guess(gaits):
    G = gaits["kangaroo", "lower"]
    H = hl.find_gait(G.model, guess=[0.02, G.delta2 + 0.03])
    assert np.allclose(H.x, G.x, atol=1e-10)
    assert hl.find_gait(G.model, delta2=G.delta2 - 0.02).delta2 == pytest.approx(G.delta2, abs=1e-11)


def test_no_gait_is_a_clear_error():
    with pytest.raises(hl.GaitNotFound) as e:
        hl.find_gait(hl.preset("slip3d", k=60.0), branch="upper")
    text = str(e.value)
    # says what was scanned, at what resolution, how close it came and where strides fail
    assert "no sagittal gait" in text and "scanned δ2" in text and "spacing" in text
    assert "smallest |δ2′ − δ2|" in text and "(reversal)" in text
    assert np.isfinite(e.value.residual) and e.value.residual > 0
    with pytest.raises(ValueError):
        hl.find_gait(hl.preset("slip3d"), branch="middle")


def test_askew_gaits_come_in_mirror_pairs_and_are_fixed_points_of_the_scipy_route():
    """The kangaroo with gravity in stance at k = 20 has no sagittal gait but runs steadily
    askew (δ1 ≠ 0); a mirror-symmetric hopper has each such gait with its mirror image."""
    from hopperlab.reference import stride_scipy
    m = hl.preset("kangaroo", k=20.0, stance_gravity=True)
    gaits = hl.find_gaits(m, askew=True)
    assert gaits and all(g.branch == "askew" for g in gaits)
    assert len(gaits) % 2 == 0
    for g in gaits:
        assert abs(g.delta1) > 1e-3
        assert any(np.max(np.abs(h.x - np.array([-g.delta1, g.delta2]))) <= 1e-9 for h in gaits)
        x_next = stride_scipy(m, np.array([1.0, *g.x]), rtol=1e-12, atol=1e-12)[0]
        # solve_ivp: the same fixed point of the reduced map (eq. 9; off the plane one leg
        # lifts off still loaded, so the full map's speed would not return to 1)
        assert np.max(np.abs(x_next[1:] - g.x)) <= 1e-9
    with pytest.raises(hl.GaitNotFound):
        hl.find_gait(m, branch="lower")  # askew gaits are never lower or upper


def test_a_lone_gait_is_labelled_by_its_side_of_the_fold():
    """3D-SLIP with gravity in stance at k = 10 has one sagittal gait; its in-plane eigenvalue
    (a central difference of the scipy route, independent of the exact Jacobian) is above 1, so
    it is the upper gait; asking for the lower one is an error that names it."""
    from hopperlab.reference import stride_scipy
    m = hl.preset("slip3d", k=10.0, stance_gravity=True)
    (g,) = hl.find_gaits(m)
    h = 1e-5
    fd = (stride_scipy(m, np.array([0.0, g.delta2 + h]))[0][1]
          - stride_scipy(m, np.array([0.0, g.delta2 - h]))[0][1]) / (2 * h)
    assert fd > 1.0 and g.in_plane[0].real == pytest.approx(fd, abs=1e-6)
    assert g.branch == "upper" and hl.find_gait(m, branch="upper").delta2 == g.delta2
    assert hl.find_gait(m).delta2 == g.delta2  # asking for no side gives the one there is
    with pytest.raises(hl.GaitNotFound) as e:
        hl.find_gait(m, branch="lower")
    assert "upper side of the fold" in str(e.value) and f"{g.delta2:.6f}"[:8] in str(e.value)


def test_gait_command_lists_every_gait_and_refuses_branches_of_a_design_model(capsys):
    import json
    from hopperlab.cli.main import main
    assert main(["gait", "slip3d", "--k", "10", "--branch", "all", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    lo, up = sagittal_fixed_points(10.0)  # the Appendix map's two fixed points
    assert [r["branch"] for r in rows] == ["lower", "upper"]
    assert rows[0]["delta2"] == pytest.approx(lo, abs=1e-9) and rows[1]["delta2"] == pytest.approx(up, abs=1e-9)
    assert main(["gait", "slip3d", "--k", "10", "--delta2", "0.7", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["delta2"] == pytest.approx(up, abs=1e-9)
    assert main(["gait", "examples/models/roach.toml", "--branch", "lower"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "design gait" in err


def test_newton_failure_names_only_this_iterations_trials():
    """The reason a compiled Newton stopped is that of its last iteration: here every trial
    stride of the last backtracking succeeds (none is below the residual), so no failed trial
    is blamed; a roach guess whose trial steps leave the map's domain says so. Route: the
    twelve halvings from the final point re-run one by one through StrideMap (all succeed, with
    residuals 1.333e-8 down to 9.4206e-9), and the Python Newton of ``_newton.py`` on the same
    guesses, which names no failed trial for the first and a v out of (0, 1000] for the
    second."""
    m = hl.preset("slip3d", k=10)
    with pytest.raises(hl.GaitNotFound) as e:
        hl.find_gait(m, guess=[1.1296112892497416, -0.08988889805187128])
    assert "trial strides fail" not in str(e.value)
    with pytest.raises(hl.GaitNotFound) as e:
        hl.find_gait(hl.preset("roach"), guess=[0.36907064847534304, 0.0, -0.6862875683334363])
    assert "no_load" not in str(e.value) and "reversal" not in str(e.value)
