"""Periodic gaits and the paper's verdicts at k = 10 (SPEC §5)."""

import numpy as np
import pytest

import hopperlab as hl
from hopperlab._appendix import eigenvalues_eq20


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
    assert np.allclose(M @ a @ M, b, atol=1e-10)
    assert np.allclose(np.sort(a.diagonal()), np.sort(G.stability[0].eigenvalues.real), atol=1e-10)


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
