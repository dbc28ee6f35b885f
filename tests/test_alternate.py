"""Alternating legs: the half-stride M ∘ P (docs/conventions.md) against the plain map with the mirror
applied by hand, eq. (20)'s printed sign, the squares of the full stride, and the physical
path (a hopper whose feet are their own mirror image moves the same either way)."""

import json

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.kernels.appendix import eigenvalues_eq20
from hopperlab.cli.main import main

M = np.diag([1.0, -1.0, 1.0])  # (v, δ1, δ2) → (v, −δ1, δ2)


@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex", "roach"])
def test_half_stride_is_the_mirror_of_the_stride(name):
    """M ∘ P and its Jacobian M J, from the plain map and the mirror applied by hand, at a
    touchdown off the sagittal plane (every coordinate, every piece)."""
    plain, alt = hl.preset(name), hl.preset(name, alternate=True)
    x = np.array([1.02, 0.03, 0.72]) if name == "roach" else np.array([0.03, 0.2])
    Pp, Pa = hl.StrideMap(plain), hl.StrideMap(alt)
    d = x.size
    Md = M if d == 3 else M[1:, 1:]
    assert np.array_equal(Pa(x), Md @ Pp(x))
    for a, b in zip(Pp.pieces(x), Pa.pieces(x)):
        assert np.max(np.abs(Md @ a.jacobian - b.jacobian)) <= 1e-15


@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex"])
@pytest.mark.parametrize("branch", ["lower", "upper"])
def test_mirror_symmetric_half_strides_flip_the_out_of_plane_sign(name, branch):
    plain = hl.find_gait(hl.preset(name), branch=branch)
    alt = hl.find_gait(hl.preset(name, alternate=True), branch=branch)
    assert np.array_equal(plain.x, alt.x)  # M fixes the sagittal gait
    assert np.max(np.abs(np.asarray(alt.in_plane) - np.asarray(plain.in_plane))) <= 1e-12
    assert abs(alt.out_of_plane + plain.out_of_plane) <= 1e-12
    # the full stride (M ∘ P)² has the squares of the half-stride's eigenvalues
    for w, p in zip(alt.full_stride[::len(alt.stability) + 1], alt.stability):
        assert np.allclose(np.sort_complex(w), np.sort_complex(p.eigenvalues ** 2),
                           rtol=0, atol=1e-12)


def test_slip_half_stride_has_eq20_as_printed():
    """The paper prints λ1 = −sin(β+δ)/sin(β−δ): the half-stride's out-of-plane eigenvalue."""
    g = hl.find_gait(hl.preset("slip3d", alternate=True), branch="lower")
    lam1, lam2 = eigenvalues_eq20(g.delta2, 10.0, printed_sign=True)
    assert abs(g.out_of_plane - lam1) <= 1e-8
    assert abs(g.in_plane[0] - lam2) <= 1e-8


def test_roach_eigenvalues_change_with_alternating_tripods():
    """The roach is not mirror symmetric: its half-stride eigenvalues are those of M J, which
    differ from J's; the full stride's pairs (a, a) are the squares of piece a's."""
    plain = hl.find_gait(hl.preset("roach"))
    alt = hl.find_gait(hl.preset("roach", alternate=True))
    assert np.max(np.abs(plain.x - alt.x)) <= 1e-12  # the sagittal design gait, fixed by M
    for p, a in zip(plain.stability, alt.stability):
        expected = np.linalg.eigvals(M @ p.jacobian)
        assert np.allclose(np.sort_complex(a.eigenvalues), np.sort_complex(expected),
                           rtol=0, atol=1e-10)
        assert np.max(np.abs(np.sort_complex(a.eigenvalues)
                             - np.sort_complex(p.eigenvalues))) > 1e-2
    n = len(alt.stability)
    for i, a in enumerate(alt.stability):
        w = alt.full_stride[i * n + i]
        assert np.allclose(np.sort_complex(w), np.sort_complex(a.eigenvalues ** 2),
                           rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", ["slip3d", "kangaroo"])
def test_self_mirrored_feet_move_the_same_either_way(name):
    """Feet that are their own mirror image (one at the virtual foot; the kangaroo's ±D):
    alternating changes the coordinates, not the motion."""
    x0 = np.array([0.05, 0.2])
    a = hl.simulate(hl.preset(name), x0, strides=4)
    b = hl.simulate(hl.preset(name, alternate=True), x0, strides=4)
    assert np.max(np.abs(a.position - b.position)) <= 1e-12
    # each touchdown in the frame of the feet it lands on: δ1 → (−1)^n δ1
    signs = np.array([(-1.0) ** n for n in range(len(a.touchdowns))])
    assert np.max(np.abs(b.touchdowns[:, 0] - signs * a.touchdowns[:, 0])) <= 1e-12
    assert np.max(np.abs(b.touchdowns[:, 1] - a.touchdowns[:, 1])) <= 1e-12


def test_alternating_roach_plants_mirrored_tripods():
    g = hl.find_gait(hl.preset("roach", alternate=True))
    sim = hl.simulate(g.model, g.x, strides=3)
    feet = np.array([leg.foot for leg in g.model.legs])
    spread = feet - feet[0]  # the tripod's shape, from leg 0's foot
    for n, sign in ((0, 1.0), (1, -1.0), (2, 1.0)):
        planted = sim.feet[n] - sim.feet[n, 0]
        assert np.max(np.abs(planted - spread * np.array([sign, 1.0, 1.0]))) <= 1e-12
    assert sim.failure is None


def test_model_files_and_the_command_line(tmp_path, capsys):
    m = hl.preset("rhex", alternate=True)
    path = tmp_path / "rhex_alt.toml"
    path.write_text(hl.model_toml(m))
    assert hl.load_model(path).alternate is True
    bad = tmp_path / "bad.toml"
    bad.write_text(hl.model_toml(m).replace("alternate = true", "alternate = 1"))
    with pytest.raises(hl.ModelFileError, match="alternate = 1 must be true or false"):
        hl.load_model(bad)
    with pytest.raises(ValueError, match="alternate"):
        hl.preset("slip3d", alternate="yes")
    assert main(["gait", "slip3d", "--k", "10", "--alternate", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["alternate"] is True and rec["full_stride"]["spectral_radius"] > 1.0
