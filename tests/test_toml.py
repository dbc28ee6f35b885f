"""Model files: round trips for every preset, one clear message per malformed file."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hopperlab as hl
from hopperlab._cli import main

EXAMPLES = Path(__file__).parent.parent / "examples"


@pytest.mark.parametrize("name", list(hl.PRESETS))
def test_round_trip_gives_identical_gaits(tmp_path, name):
    m = hl.preset(name)
    path = tmp_path / f"{name}.toml"
    path.write_text(hl.model_toml(m))
    back = hl.load_model(path)
    assert back == m
    a = hl.find_gait(m) if m.design_delta2 else hl.find_gait(m, branch="lower")
    b = hl.find_gait(back) if back.design_delta2 else hl.find_gait(back, branch="lower")
    assert np.array_equal(a.x, b.x) and np.array_equal(a.eigenvalues, b.eigenvalues)


def test_shipped_files_are_the_presets():
    for name in hl.PRESETS:
        assert hl.load_model(EXAMPLES / "models" / f"{name}.toml") == hl.preset(name)


@pytest.mark.parametrize("name", ["quadruped", "hexapod"])
def test_new_morphologies_from_files(name, capsys):
    path = str(EXAMPLES / "models" / f"{name}.toml")
    assert main(["gait", path, "--json"]) == 0
    assert '"model": "%s"' % name in capsys.readouterr().out
    assert main(["simulate", path, "--perturb", "delta1=0.001", "--strides", "3", "--json"]) == 0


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
    assert "cannot read" in capsys.readouterr().err


@pytest.mark.parametrize("script,args", [("add_a_leg.py", []), ("sweep_gain.py", ["{tmp}"]),
                                         ("reproduce_figure4.py", ["{tmp}", "9", "14"])])
def test_examples_run(tmp_path, script, args):
    argv = [a.format(tmp=tmp_path) for a in args]
    out = subprocess.run([sys.executable, str(EXAMPLES / script), *argv], capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip()
