"""The command line: tables, one JSON object, exit status 2 with one line on bad input."""

import json

import pytest

from hopperlab._cli import main

KEYS = {"model", "k", "g", "beta2", "branch", "v", "delta1", "delta2", "eigenvalues",
        "spectral_radius", "stable", "pieces"}


@pytest.mark.parametrize("model", ["slip3d", "kangaroo", "rhex", "roach"])
@pytest.mark.parametrize("branch", ["lower", "upper"])
def test_gait_json_for_every_preset_and_branch(capsys, model, branch):
    assert main(["gait", model, "--k", "10", "--branch", branch, "--json"]) == 0
    out = capsys.readouterr().out
    obj = json.loads(out)
    assert set(obj) == KEYS and obj["model"] == model and obj["branch"] == branch
    assert all(len(z) == 2 for z in obj["eigenvalues"])
    assert obj["spectral_radius"] == max(p["spectral_radius"] for p in obj["pieces"])
    expected_stable = {("kangaroo", "lower"), ("rhex", "lower"), ("roach", "upper")}
    assert obj["stable"] == ((model, branch) in expected_stable)


def test_gait_table(capsys):
    assert main(["gait", "kangaroo", "--k", "10", "--g", "0.4", "--beta2", "1.2566370614359172"]) == 0
    out = capsys.readouterr().out
    assert "out-of-plane" in out and "STABLE" in out


def test_stance_gravity_option(capsys):
    assert main(["gait", "slip3d", "--k", "10", "--stance-gravity", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["delta2"] > 0.5


@pytest.mark.parametrize("argv", [
    ["gait", "spider", "--k", "10"], ["gait", "slip3d"], ["gait", "slip3d", "--k", "-2"],
    ["gait", "slip3d", "--k", "nan"], ["gait", "slip3d", "--k", "60", "--branch", "upper"],
    ["gait", "slip3d", "--k", "10", "--beta2", "2"], ["gait", "slip3d", "--k", "10", "--branch", "x"],
    [],
])
def test_bad_input_exits_2_with_one_line(capsys, argv):
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and len(cap.err.strip().splitlines()) == 1
    assert "Traceback" not in cap.err


def test_paper_writes_figures_data_and_summary(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "gaits.json").read_text())
    assert len(rows) == 8 and {r["model"] for r in rows} == {"slip3d", "kangaroo", "rhex", "roach"}
    for name in ("fig3.png", "fig3.svg", "fig4.png", "fig4.svg", "fig3a_paths.csv", "summary.md",
                 "branch_slip3d.csv", "branch_kangaroo.csv", "branch_rhex.csv", "branch_roach.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    summary = json.loads((tmp_path / "summary.json").read_text())
    status = [c["status"] for c in summary["conclusions"]]
    assert status[:3] == ["reproduced"] * 3 and status[4] == "reproduced"
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind
    assert "[6/6]" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["simulate", "slip3d", "--k", "10", "--perturb", "delta1=abc"],
    ["simulate", "slip3d", "--k", "10", "--perturb", "delta3=1"],
    ["simulate", "slip3d", "--k", "10", "--strides", "0"],
    ["simulate", "rhex", "--k", "10", "--perturb", "delta2=2"],
    ["simulate", "roach", "--k", "10", "--perturb", "v=-2"],
    ["gait", "slip3d", "--k", "10", "--placement-gain", "1e308"],
    ["gait", "slip3d", "--k", "1e-9"],
    ["branch", "slip3d", "--param", "k", "--from", "5", "--to", "5"],
    ["gait", "missing.toml"],
])
def test_more_bad_input_exits_2_with_one_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and "np.float64" not in err
