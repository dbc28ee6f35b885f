"""Model files: round trips, the shipped files behaving as independent routes say they must
(the Appendix and eq. 20 for 3D-SLIP, scipy's solve_ivp for the others, the roach's design
geometry), one clear message per malformed file, and the examples."""

import json
import subprocess
import sys
from pathlib import Path

from dataclasses import replace

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.kernels.appendix import eigenvalues_eq20, sagittal_fixed_points
from hopperlab.cli.main import main
from hopperlab.reference import stride_scipy
from guards import HANG

EXAMPLES = Path(__file__).parent.parent / "examples"
MODELS = EXAMPLES / "models"
TIGHT = dict(rtol=1e-13, atol=1e-13)
BETA2 = 2 * np.pi / 5


@pytest.mark.parametrize("name", list(hl.PRESETS))
def test_round_trip_and_shipped_files(tmp_path, name):
    m = hl.preset(name)
    path = tmp_path / f"{name}.toml"
    path.write_text(hl.model_toml(m))
    assert hl.load_model(path) == m
    shipped = hl.load_model(MODELS / f"{name}.toml")  # the shipped file is the preset
    # a preset with fitted rest-length laws (the roach) refits them at import: on another
    # CPU its stance integration rounds differently (numba compiles for the host's vector
    # units), so the fit may differ from the file in the last bits, never by more than 1e-14
    laws = [(a.rest_length, b.rest_length) for a, b in zip(shipped.legs, m.legs)]
    if any(isinstance(a, hl.Prescribed) for a, _ in laws):
        for (a, b), la, lb in zip(laws, shipped.legs, m.legs):
            assert a.duration == pytest.approx(b.duration, rel=1e-14, abs=0)
            assert np.allclose(a.coefficients, b.coefficients, rtol=0, atol=1e-14)
            assert np.allclose(la.foot, lb.foot, rtol=0, atol=1e-14)  # z_m: the midstance
            assert la.stiffness == lb.stiffness
        assert shipped.design_delta2 == pytest.approx(m.design_delta2, rel=0, abs=1e-14)
        shipped = replace(shipped, legs=m.legs, design_delta2=m.design_delta2)
    assert shipped == m


def test_slip3d_file_gaits_are_the_appendix_gaits():
    m = hl.load_model(MODELS / "slip3d.toml")
    for branch, d in zip(("lower", "upper"), sagittal_fixed_points(10.0)):
        gait = hl.find_gait(m, branch=branch)
        # route: the Appendix's sagittal fixed points and eq. (20)
        assert gait.delta1 == 0.0 and gait.delta2 == pytest.approx(d, abs=1e-10)
        lam1, lam2 = eigenvalues_eq20(d, 10.0)
        assert gait.out_of_plane.real == pytest.approx(lam1, abs=1e-8)
        assert gait.in_plane[0].real == pytest.approx(lam2, abs=1e-8)


@pytest.mark.parametrize("name,states", [
    ("kangaroo", [[0.03, 0.25], [-0.05, 0.7]]),
    ("rhex", [[0.04, 0.3], [0.01, 0.74]]),
    ("quadruped", [[0.03, 0.5], [-0.06, 0.7], [1.05, 0.02, 0.5]]),
    ("hexapod", [[0.02, 0.8], [-0.04, 0.85], [0.95, 0.03, 0.8]]),
    ("roach", [[1.0, 0.03, 0.72], [0.98, -0.02, 0.75]]),
])
def test_file_models_stride_like_solve_ivp(name, states):
    m = hl.load_model(MODELS / f"{name}.toml")
    P = hl.StrideMap(m)
    for x in states:
        # route: hopperlab.reference on the model read from the file
        ref, t_lo, _ = stride_scipy(m, x, **TIGHT)
        s = P.evaluate(np.array(x))
        assert np.max(np.abs(s.x_next - ref)) <= 1e-9 and abs(s.stance_time - t_lo) <= 1e-9


@pytest.mark.parametrize("name", ["quadruped", "hexapod", "rhex"])
def test_file_model_gaits_are_fixed_points_of_solve_ivp(name):
    m = hl.load_model(MODELS / f"{name}.toml")
    gaits = hl.find_gaits(m)
    assert gaits
    for gait in gaits:
        # route: hopperlab.reference
        ref, _, _ = stride_scipy(m, gait.x, **TIGHT)
        assert np.max(np.abs(ref - gait.x)) <= 1e-9
    if name == "rhex":  # its sagittal gaits are 3D-SLIP's (Appendix)
        assert [g.delta2 for g in gaits] == pytest.approx(list(sagittal_fixed_points(10.0)), abs=1e-10)


def _midstance_height(delta2, k=10.0, beta2=BETA2):
    """ζ_b, the turning point of the gravity-free sagittal stance from (0, δ2): the largest root
    below 1 of ζ²(1 − k(1−ζ)²) = sin²(β2 − δ2) (energy and angular momentum)."""
    roots = np.roots([-k, 2 * k, 1 - k, 0.0, -np.sin(beta2 - delta2) ** 2])
    return max(r.real for r in roots if abs(r.imag) < 1e-12 and r.real < 1)


def test_roach_file_is_built_on_the_upper_slip_gait():
    """The roach's file carries data made for the upper 3D-SLIP gait at k = 10 (paper §III-C):
    feet at z_m (−1/2, √3/2, 0), z_m (1, 0, 0), z_m (−1/2, −√3/2, 0) with z_m the target's
    midstance height, rest lengths starting at the touchdown leg lengths (zero force, as the
    target's at |r| = 1), and its design gait is the Appendix's upper fixed point."""
    m = hl.load_model(MODELS / "roach.toml")
    upper = sagittal_fixed_points(10.0)[1]
    # route: the Appendix's fixed point, and the stance's turning point from conservation
    assert m.design_delta2 == pytest.approx(upper, abs=1e-9)
    zm = _midstance_height(upper)
    expected = zm * np.array([[-0.5, np.sqrt(3) / 2, 0], [1, 0, 0], [-0.5, -np.sqrt(3) / 2, 0]])
    assert np.max(np.abs(np.array([leg.foot for leg in m.legs]) - expected)) <= 1e-9
    r_td = np.array([0.0, -np.cos(BETA2), np.sin(BETA2)])
    for leg in m.legs:
        assert leg.rest_length(0.0) == pytest.approx(np.linalg.norm(r_td - leg.foot), abs=1e-9)
    gait = hl.find_gait(m)
    assert gait.delta2 == pytest.approx(upper, abs=1e-9) and gait.v == pytest.approx(1.0, abs=1e-9)
    # route: the scipy route (prescribed laws as Chebyshev series) keeps the design gait
    ref, _, _ = stride_scipy(m, [1.0, 0.0, m.design_delta2], **TIGHT)
    assert np.max(np.abs(ref - [1.0, 0.0, m.design_delta2])) <= 1e-9


@pytest.mark.parametrize("name", ["quadruped", "hexapod"])
def test_new_morphologies_from_files_on_the_command_line(name, capsys):
    path = str(MODELS / f"{name}.toml")
    assert main(["gait", path, "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["model"] == name
    x = np.array([obj["delta1"], obj["delta2"]])
    # route: hopperlab.reference
    ref, _, _ = stride_scipy(hl.load_model(path), x, **TIGHT)
    assert np.max(np.abs(ref - x)) <= 1e-9
    # the upper gait: the hexapod's lower one grazes (δ2 ≈ 6e-5) and a kick ends its flight
    assert main(["simulate", path, "--branch", "upper", "--perturb", "delta1=0.001",
                 "--strides", "3", "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    td = np.array([[t["delta1"], t["delta2"]] for t in sim["touchdowns"]])
    assert np.max(np.abs(td[1] - stride_scipy(hl.load_model(path), td[0], **TIGHT)[0])) <= 1e-9


HEAD = 'k = 10.0\ng = 0.4\nbeta2 = 1.2\n'
LEG = '[[legs]]\nfoot = [0.0, 0.0, 0.0]\nstiffness = 1.0\n'
GOOD = HEAD + LEG
BAD = [
    ("k = 10.0\ng = 0.4\n[[legs]]\nfoot = [0, 0, 0]\nstiffness = 1.0\n", "missing required field(s) beta2"),
    (GOOD.replace("k = 10.0", "k = -1.0"), "Model.k = -1.0 is out of range"),
    (GOOD.replace("k = 10.0", 'k = "ten"'), "k = 'ten' must be a number"),
    (HEAD + "kapa_h = 2.0\n" + LEG, "unknown field(s) kapa_h"),
    (GOOD.replace("stiffness = 1.0", "stiffnes = 1.0"), "legs[0]: unknown field(s) stiffnes"),
    (GOOD.replace("foot = [0.0, 0.0, 0.0]", "foot = [0.0, 0.0]"), "legs[0]: foot = [0.0, 0.0] must be a list of 3"),
    (GOOD.replace("foot = [0.0, 0.0, 0.0]", "foot = [0.0, 0.0, 0.2]"), "feet stand on the ground"),
    (GOOD + 'rest_length = "springy"\n', 'rest_length = \'springy\' must be "passive"'),
    (GOOD + "rest_length = { duration = 1.0 }\n", "rest_length must be \"passive\" or a table"),
    (GOOD + "rest_length = { duration = 1.0, chebyshev = [-1.0] }\n", "rest length reaches"),
    (HEAD + 'liftoff = "last"\n' + LEG, "liftoff = 'last' must be one of first, each"),
    (HEAD + "stance_gravity = 1\n" + LEG, "stance_gravity = 1 must be true or false"),
    (GOOD + "liftoff = \"first\"\n", "legs[0]: unknown field(s) liftoff"),
    ('k = 10.0\ng = 0.4\nbeta2 = 1.2\nlegs = 3\n', "legs must be one or more [[legs]] tables"),
    ("k = = 1", "not valid TOML"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_malformed_files_get_clear_messages(tmp_path, text, message, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(hl.ModelFileError) as e:
        hl.load_model(path)
    assert str(path) in str(e.value) and message in str(e.value)
    assert main(["gait", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_missing_file(capsys):
    assert main(["gait", "/nonexistent/model.toml"]) == 2
    assert "no such model file" in capsys.readouterr().err


@pytest.mark.parametrize("script,args", [("add_a_leg.py", []), ("sweep_gain.py", ["{tmp}"]),
                                         ("reproduce_figure4.py", ["{tmp}", "9", "14"])])
def test_examples_run(tmp_path, script, args):
    argv = [a.format(tmp=tmp_path) for a in args]
    out = subprocess.run([sys.executable, str(EXAMPLES / script), *argv], capture_output=True,
                         text=True, timeout=HANG)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip()
    if script == "sweep_gain.py":
        # the documentation's gain window, which test_simulate checks by the scipy route and
        # test_headline by the Appendix map
        assert "1.0147156" in out.stdout and "18.137289" in out.stdout
