"""The command line: the values it prints against independent routes (eq. 20 and the
Appendix's fixed points for 3D-SLIP, differences of scipy's solve_ivp for the others), the
shape of its JSON, and exit status 2 with one line on stderr for bad input."""

import json
import subprocess
from pathlib import Path
import sys

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.kernels.appendix import eigenvalues_eq20, sagittal_fixed_points
from hopperlab.cli.main import main
from hopperlab.reference import stride_scipy
from conftest import appendix_fold_and_flip
from guards import HANG

KEYS = {"model", "k", "g", "beta2", "branch", "v", "delta1", "delta2", "eigenvalues",
        "spectral_radius", "stable", "pieces", "measures"}
PIECE_KEYS = {"leg", "side", "eigenvalues", "spectral_radius"}
TIGHT = dict(rtol=1e-13, atol=1e-13)
BETA2 = 2 * np.pi / 5


def _json(capsys, argv):
    assert main(argv) == 0
    cap = capsys.readouterr()
    return json.loads(cap.out)


def _eig(obj):
    return np.array([complex(*z) for z in obj["eigenvalues"]])


def _state(obj):
    x = [obj["delta1"], obj["delta2"]]
    return np.array(x if obj["model"] != "roach" else [obj["v"], *x])


def _scipy_eigenvalues(model, x, one_sided_delta1=False):
    """Eigenvalues of the stride map's Jacobian by differences of the scipy route:
    fourth-order central columns; the δ1 column one-sided towards δ1 > 0 where two legs lift
    at once at the gait (the kangaroo: one smooth piece)."""
    f = lambda y: stride_scipy(model, y, **TIGHT)[0]
    cols = []
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = 1.0
        if one_sided_delta1 and j == x.size - 2:
            h = 1e-5
            cols.append((-3 * f(x) + 4 * f(x + h * e) - f(x + 2 * h * e)) / (2 * h))
        else:
            h = 1e-4
            cols.append((-f(x + 2 * h * e) + 8 * f(x + h * e) - 8 * f(x - h * e)
                         + f(x - 2 * h * e)) / (12 * h))
    return np.linalg.eigvals(np.array(cols).T)


# ---------------------------------------------------------------- hopperlab gait

@pytest.mark.parametrize("model", ["slip3d", "kangaroo", "rhex", "roach"])
@pytest.mark.parametrize("branch", ["lower", "upper"])
def test_gait_json_shape_and_fixed_point(capsys, model, branch):
    obj = _json(capsys, ["gait", model, "--k", "10", "--branch", branch, "--json"])
    assert set(obj) == KEYS and obj["model"] == model and obj["branch"] == branch
    assert (obj["k"], obj["g"], obj["beta2"]) == (10.0, 0.4, BETA2)
    assert all(len(z) == 2 and all(isinstance(c, float) for c in z) for z in obj["eigenvalues"])
    assert len(obj["eigenvalues"]) == (3 if model == "roach" else 2)
    assert obj["pieces"] and all(set(p) == PIECE_KEYS for p in obj["pieces"])
    assert isinstance(obj["stable"], bool)
    # route: the printed state is a fixed point of hopperlab.reference's stride map
    x = _state(obj)
    ref, _, _ = stride_scipy(hl.preset(model, **({"branch": branch} if model == "roach" else {})),
                             x, **TIGHT)
    assert np.max(np.abs(ref - x)) <= 1e-9
    # the paper's verdicts at k = 10 (Figs. 3–4) and the documentation's for the roach's lower half
    expected_stable = {("kangaroo", "lower"), ("rhex", "lower"), ("roach", "upper")}
    assert obj["stable"] == ((model, branch) in expected_stable)


@pytest.mark.parametrize("branch", ["lower", "upper"])
def test_slip3d_gait_is_eq20(capsys, branch):
    obj = _json(capsys, ["gait", "slip3d", "--k", "10", "--branch", branch, "--json"])
    d = sagittal_fixed_points(10.0)[0 if branch == "lower" else 1]
    # route: the Appendix's fixed point and eq. (20) (λ1 in the eq. (7) convention)
    assert obj["delta1"] == 0.0 and obj["delta2"] == pytest.approx(d, abs=1e-10)
    lam1, lam2 = eigenvalues_eq20(d, 10.0)
    eig = _eig(obj)
    assert np.max(np.abs(np.sort(eig.real) - np.sort([lam1, lam2]))) <= 1e-8
    assert np.max(np.abs(eig.imag)) == 0.0
    assert obj["spectral_radius"] == pytest.approx(max(abs(lam1), abs(lam2)), abs=1e-8)
    assert obj["stable"] is False  # λ1 > 1 on both branches


@pytest.mark.parametrize("model,branch", [("rhex", "lower"), ("rhex", "upper"),
                                          ("kangaroo", "lower"), ("kangaroo", "upper")])
def test_gait_eigenvalues_match_solve_ivp_differences(capsys, model, branch):
    obj = _json(capsys, ["gait", model, "--k", "10", "--branch", branch, "--json"])
    # route: differences of hopperlab.reference at the printed fixed point
    ref = _scipy_eigenvalues(hl.preset(model), _state(obj), one_sided_delta1=model == "kangaroo")
    eig = _eig(obj)
    assert np.max(np.abs(np.sort(eig.real) - np.sort(ref.real))) <= 1e-6
    assert obj["spectral_radius"] == pytest.approx(np.max(np.abs(ref)), abs=1e-6)
    if model == "rhex":  # its sagittal dynamics are 3D-SLIP's: eq. (20)'s in-plane eigenvalue
        lam2 = eigenvalues_eq20(sagittal_fixed_points(10.0)[branch == "upper"], 10.0)[1]
        assert np.min(np.abs(eig - lam2)) <= 1e-8


def test_gait_table(capsys):
    assert main(["gait", "kangaroo", "--k", "10", "--g", "0.4", "--beta2", "1.2566370614359172"]) == 0
    out = capsys.readouterr().out
    assert "out-of-plane" in out and "STABLE" in out
    line = next(ln for ln in out.splitlines() if "spectral radius" in ln)
    rho = float(line.split("spectral radius")[1].split(":")[0])
    gait = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    # route: scipy differences (one-sided in δ1): ρ = 0.829881
    ref = _scipy_eigenvalues(hl.preset("kangaroo"), gait.x, one_sided_delta1=True)
    assert rho == pytest.approx(np.max(np.abs(ref)), abs=1e-6)


def test_stance_gravity_option(capsys):
    obj = _json(capsys, ["gait", "slip3d", "--k", "10", "--stance-gravity", "--branch", "upper",
                         "--json"])
    # route: a fixed point of the scipy route with gravity in stance; energy keeps v = 1
    m = hl.preset("slip3d", stance_gravity=True)
    x = _state(obj)
    ref, _, _ = stride_scipy(m, [1.0, *x], **TIGHT)
    assert np.max(np.abs(ref - [1.0, *x])) <= 1e-9
    assert obj["delta2"] > 0.5  # a different gait from the gravity-free one (0.7371)
    assert abs(obj["delta2"] - sagittal_fixed_points(10.0)[1]) > 0.05


# ---------------------------------------------------------------- hopperlab branch

def test_branch_json_special_points_are_the_appendix_fold_and_flip(capsys, tmp_path):
    out = tmp_path / "slip.csv"
    obj = _json(capsys, ["branch", "slip3d", "--param", "k", "--from", "5", "--to", "14",
                         "--out", str(out), "--json"])
    assert {"model", "param", "stable_intervals", "special_points"} <= set(obj)
    assert obj["model"] == "slip3d" and obj["param"] == "k"
    assert obj["stable_intervals"] == {"lower": [], "upper": []}
    kinds = {sp["kind"]: sp for sp in obj["special_points"]}
    fold, flip = appendix_fold_and_flip()
    # route: the Appendix map (fold 13.1867929452, flip 7.2179008518)
    assert kinds["fold"]["k"] == pytest.approx(fold, abs=1e-8)
    assert kinds["flip"]["k"] == pytest.approx(flip, abs=1e-8)
    assert kinds["flip"]["eigenvalue"][0] == pytest.approx(-1.0, abs=1e-9)
    import csv
    rows = list(csv.DictReader(ln for ln in out.read_text().splitlines() if not ln.startswith("#")))
    assert len(rows) > 20 and {"point", "k", "delta2", "rho"} <= set(rows[0])
    special = {r["point"]: float(r["k"]) for r in rows if r["point"] != "regular"}
    assert special == pytest.approx({"fold": fold, "flip": flip}, abs=1e-8)
    # route: the Appendix's fixed points along the branch (both halves), away from the fold
    for r in rows[::10]:
        k, d2 = float(r["k"]), float(r["delta2"])
        if r["point"] == "regular" and k < 13.0:
            assert np.min(np.abs(np.array(sagittal_fixed_points(k)) - d2)) <= 1e-9


# ---------------------------------------------------------------- hopperlab simulate

def test_simulate_json_against_solve_ivp(capsys):
    obj = _json(capsys, ["simulate", "rhex", "--k", "10", "--perturb", "delta1=0.001",
                         "--strides", "30", "--json"])
    assert obj["failure"] is None and len(obj["touchdowns"]) == 31
    td = np.array([[t["delta1"], t["delta2"]] for t in obj["touchdowns"]])
    m = hl.preset("rhex")
    # route: hopperlab.reference iterated from the printed first touchdown
    x = td[0]
    for n in range(1, 6):
        x = stride_scipy(m, x, **TIGHT)[0]
        assert np.max(np.abs(td[n] - x)) <= 1e-9
    # route: scipy differences at the Appendix's (= RHex's) sagittal fixed point: ρ = 0.366711
    rho = np.max(np.abs(_scipy_eigenvalues(m, np.array([0.0, sagittal_fixed_points(10.0)[0]]))))
    assert obj["spectral_radius"] == pytest.approx(rho, abs=1e-8)
    assert obj["contraction"] == pytest.approx(rho, abs=1e-3)


def test_simulate_without_perturbation_has_no_contraction(capsys):
    obj = _json(capsys, ["simulate", "kangaroo", "--k", "10", "--strides", "5", "--json"])
    assert obj["contraction"] is None and obj["failure"] is None


# ---------------------------------------------------------------- hopperlab paper

# the paper's outputs and numbers: tests/test_faults.py::test_the_paper_publishes_one_whole_set


# ---------------------------------------------------------------- bad input

BAD = [
    ["gait", "spider", "--k", "10"], ["gait", "slip3d"], ["gait", "slip3d", "--k", "-2"],
    ["gait", "slip3d", "--k", "nan"],
    ["gait", "slip3d", "--k", "10", "--beta2", "2"], ["gait", "slip3d", "--k", "10", "--branch", "x"],
    [],
    ["simulate", "slip3d", "--k", "10", "--perturb", "delta1=abc"],
    ["simulate", "slip3d", "--k", "10", "--perturb", "delta3=1"],
    ["simulate", "slip3d", "--k", "10", "--strides", "0"],
    ["simulate", "rhex", "--k", "10", "--perturb", "delta2=2"],
    ["simulate", "roach", "--k", "10", "--perturb", "v=-2"],
    ["gait", "slip3d", "--k", "10", "--placement-gain", "1e308"],
    ["branch", "slip3d", "--param", "k", "--from", "5", "--to", "5"],
    ["branch", "spider", "--param", "k", "--from", "5", "--to", "6"],
    ["gait", "missing.toml"],
]


@pytest.mark.parametrize("argv", BAD)
def test_bad_input_exits_2_with_one_line(capsys, argv):
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and len(cap.err.strip().splitlines()) == 1
    assert "Traceback" not in cap.err and "np.float64" not in cap.err


def test_exit_status_of_the_process():
    out = subprocess.run([sys.executable, "-m", "hopperlab", "gait", "spider", "--k", "10"],
                         capture_output=True, text=True, timeout=HANG)
    assert out.returncode == 2 and out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1 and "spider" in out.stderr


@pytest.mark.parametrize("argv, bar, summary", [
    (["branch", "slip3d", "--param", "k", "--from", "5", "--to", "14", "--out", "{tmp}/b.csv"],
     "\rbranch: 20 points, at ", "hopperlab branch: "),
    (["simulate", "kangaroo", "--k", "10", "--strides", "3", "--plot", "{tmp}/p"],
     "\rsimulate: basin stride 1/80", "hopperlab simulate: pictures and basin written"),
])
def test_progress_bar_on_a_terminal_one_line_otherwise_none_when_quiet(tmp_path, capsys, argv,
                                                                       bar, summary):
    from terminal import stderr_on_a_terminal

    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    _, tty = stderr_on_a_terminal([sys.executable, "-m", "hopperlab", *argv])
    assert bar in tty  # the bar's first step, redrawn in place after it
    assert tty.rstrip().splitlines()[-1].split("\r")[-1].startswith(summary.split(":")[0] + ": ")
    assert main(argv) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith(summary)
    assert main(argv + ["--quiet"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("argv", [
    # route: the kangaroo's upper gait at β1 = 0 folds in β1 before 0.1 (test_asymmetric)
    ["gait", "kangaroo", "--k", "10", "--beta1", "0.1", "--branch", "upper"],
    # route: 3D-SLIP's branches fold below k = 60 (the Appendix map's fixed points)
    ["gait", "slip3d", "--k", "60", "--branch", "upper"],
    ["gait", "slip3d", "--k", "1e-9"],
])
def test_no_gait_here_exits_1_with_its_reason(capsys, argv):
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hopperlab: no gait: no ")


@pytest.mark.parametrize("argv, says", [
    (["paper", "--out", "/proc/hopperlab"], "cannot write in /proc"),
    (["branch", "slip3d", "--param", "k", "--from", "9", "--to", "10", "--out", "-"],
     "never standard output"),
    (["gait", "slip3d", "--k", "-inf"], "'-inf' is not a finite number"),
])
def test_outputs_and_negative_values_are_checked_before_any_work(capsys, argv, says):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1
    assert not Path("-").exists()


@pytest.mark.parametrize("argv, says", [
    (["simulate", "slip3d", "--k", "10", "--perturb", "v=-1", "--strides", "2"],
     "--perturb v=-1: the gait's touchdown speed 1 perturbed by -1 is 0"),
])
def test_options_are_named_as_given(capsys, argv, says):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and says in err


def test_explore_at_given_twice_is_refused():
    from hopperlab.cli.main import UsageError, _explore_at
    with pytest.raises(UsageError, match="k is given twice"):
        _explore_at(["k=1", "k=2"])


def test_gait_takes_set_kappa_h_and_angles_with_units(capsys):
    """One grammar: gait takes --set and --kappa-h as branch and atlas do, and angles in
    degrees with their unit; route: the same gait from the preset's own parameters."""
    a = _json(capsys, ["gait", "kangaroo", "--k", "10", "--beta2", "73deg", "--set", "D=0.3",
                       "--json"])
    ref = hl.find_gait(hl.preset("kangaroo", k=10, D=0.3, beta2=np.radians(73)), branch="lower")
    assert a["delta2"] == pytest.approx(ref.delta2, abs=1e-12)
    assert a["beta2"] == pytest.approx(np.radians(73), rel=1e-15)
    b = _json(capsys, ["gait", "rhex", "--k", "10", "--kappa-h", "4", "--json"])
    ref = hl.find_gait(hl.preset("rhex", k=10, kappa_h=4.0), branch="lower")
    assert b["eigenvalues"][0][0] == pytest.approx(ref.eigenvalues[0].real, abs=1e-12)


@pytest.mark.parametrize("argv, words", [
    (["gait", "kangaroo", "--k", "10", "--beta2", "72"], "Model.beta2 = 72.0 is out of range"),
    (["gait", "kangaroo", "--k", "10", "--beta2", "72 m"], "is not an angle"),
    (["gait", "kangaroo", "--k", "10", "--set", "D=x"], "'x' is not a number"),
    (["atlas", "kangaroo", "--axis", "k=8:9:2", "--branch", "middle", "--out", "/tmp/never"],
     "lower, upper or both"),
])
def test_one_grammar_rejects_in_one_line(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_an_empty_output_name_is_refused(capsys):
    assert main(["design", "kangaroo", "--free", "k=5:14", "--out", ""]) == 2
    assert "give a directory, not nothing" in capsys.readouterr().err


def test_verbose_and_quiet_set_what_the_library_logs(capsys, tmp_path, monkeypatch):
    """Library messages go through the ``hopperlab`` logger; the CLI shows INFO by default,
    DEBUG with -v (where the kernels are cached, each atlas block), WARNING with -q."""
    import logging

    from hopperlab.kernels.cache import cache_dir
    from hopperlab.maps import warmup

    monkeypatch.setattr(warmup, "_warm", False)  # as in a new process: the kernels not yet checked
    import logging.config

    for child in logging.root.manager.loggerDict.values():  # restored when the test ends
        if isinstance(child, logging.Logger):
            monkeypatch.setattr(child, "disabled", child.disabled)
    logging.config.dictConfig({"version": 1})  # as another tool in the process may: it
    assert logging.getLogger("hopperlab.maps.warmup").disabled  # disables existing loggers

    argv = ["atlas", "kangaroo", "--axis", "k=8:9:2", "--axis", "beta2=1.25", "--rows-per-block", "1"]
    assert main(argv + ["--out", str(tmp_path / "a"), "-v"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err.count(f"hopperlab: compiled kernels cached in {cache_dir()}") == 1  # once
    assert any(line.startswith(f"hopperlab: atlas {tmp_path / 'a'}: 1 blocks of 1 rows") for line in err)
    assert "hopperlab: atlas block 0 written (1 rows)" in err
    assert main(argv + ["--out", str(tmp_path / "b")]) == 0  # the default: no debug lines
    err = capsys.readouterr().err
    assert "atlas block" not in err and err.count("\n") == 1  # the summary line alone
    assert main(argv + ["--out", str(tmp_path / "c"), "-q"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["-v", "-q", "gait", "slip3d", "--k", "10"]) == 2  # before the command too
    assert "contradict" in capsys.readouterr().err
    # -q keeps warnings: a library warning reaches stderr as one "hopperlab:" line
    logging.getLogger("hopperlab.kernels.cache").warning("a test warning")
    assert capsys.readouterr().err == "hopperlab: a test warning\n"
