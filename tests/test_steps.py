"""The largest step a gait recovers from. Routes: direct simulation by scipy's solve_ivp
(stance by ``hopperlab.reference``, the flight integrated to its touchdown event on the
step's ground) just inside and just outside each edge; the flight's apex for the step up;
and, for the search itself, outcomes of known shape."""

import json

import numpy as np
import pytest

import hopperlab as hl
from ground_route import stride_on
from hopperlab.analysis import steps


def _scipy_run(model, x0, s, strides, tolerance):
    """(failing stride or 0, last change): the step's run simulated directly."""
    x, change = x0.copy(), np.inf
    for k in range(1, strides + 1):
        x_next = stride_on(model, x, s if k == 1 else 0.0, tol=1e-12)
        if x_next is None:
            return k, change
        change, x = np.max(np.abs(x_next - x)), x_next
    return 0, change


@pytest.fixture(scope="module")
def kangaroo():
    g = hl.find_gait(hl.preset("kangaroo", k=10), branch="lower")
    return g, hl.largest_step(g, strides=60, tolerance=1e-5)


def test_the_step_up_is_bounded_by_the_flight_apex(kangaroo):
    # route: the apex of the gait's flight above touchdown height, z + ż²/(2g) − sin β2
    gait, limits = kangaroo
    z, uz = gait.stride.liftoff_state[2], gait.stride.liftoff_state[5]
    apex = z + uz ** 2 / (2 * gait.model.g) - np.sin(gait.model.beta2)
    assert limits.up.height <= apex and limits.up.range_end == pytest.approx(apex, abs=1e-12)
    assert limits.up.reason == "no_touchdown" and limits.up.failed_stride == 1


@pytest.mark.parametrize("direction", ["up", "down"])
def test_each_edge_against_direct_simulation(kangaroo, direction):
    # route: solve_ivp strides just inside (recovers: steady, no failure) and just outside
    # (fails at the same stride) of the located edge
    gait, limits = kangaroo
    lim = getattr(limits, direction)
    sign = 1.0 if direction == "up" else -1.0
    x0 = np.array([1.0, *gait.x])
    margin = 2e-4
    failed, change = _scipy_run(gait.model, x0, sign * (lim.height - margin), 60, 1e-5)
    assert failed == 0 and change <= 1e-5
    failed, _ = _scipy_run(gait.model, x0, sign * (lim.height + margin), 60, 1e-5)
    assert failed == lim.failed_stride and lim.reason == "no_touchdown"
    assert lim.height > 0.03 and not lim.recovers_beyond


def test_a_step_down_settles_at_the_speed_its_energy_gives():
    # route: energy with gravity in stance (every stride conserves it): after a step of s
    # down, the hopper runs at v = √(1 + 2 g s)
    gait = hl.find_gait(hl.preset("rhex", k=16, stance_gravity=True), branch="lower")
    assert gait.stable  # ρ = 0.48
    limits = hl.largest_step(gait, strides=80, tolerance=1e-5, max_down=0.2)
    s = limits.down.height
    assert limits.down.settled_speed == pytest.approx(np.sqrt(1 + 2 * gait.model.g * s),
                                                      abs=1e-9)


def test_the_search_finds_a_failing_window_and_says_recoveries_go_on_beyond(monkeypatch):
    # route: a known outcome — recovery everywhere but in a failing window [0.30, 0.33]
    # (wider than the grid's spacing of 1/48); the edge is the window's start
    window = (0.30, 0.33)

    def outcome(s):
        return "ground" if window[0] <= abs(s) <= window[1] else ""

    def runs(model, x0, hs, strides, tolerance):
        reason = np.array([outcome(s) for s in hs], dtype=object)
        stride = np.where(reason == "", -1, 2)
        return reason, stride, np.repeat(x0[None, :], hs.size, axis=0)

    monkeypatch.setattr(steps, "_runs", runs)  # the grid's runs and the bisection's
    gait = hl.find_gait(hl.preset("kangaroo", k=10), branch="lower")
    lim = hl.largest_step(gait).down
    assert lim.height == pytest.approx(window[0], abs=2e-6) and lim.height < window[0]
    assert lim.reason == "ground" and lim.failed_stride == 2 and lim.recovers_beyond


def test_an_unstable_gait_and_bad_options_are_refused():
    slip = hl.find_gait(hl.preset("slip3d", k=10), branch="lower")
    with pytest.raises(ValueError, match="unstable"):
        hl.largest_step(slip)
    gait = hl.find_gait(hl.preset("kangaroo", k=10), branch="lower")
    for kw, match in (({"strides": 1}, "strides"), ({"tolerance": 0.0}, "tolerance"),
                      ({"max_down": np.nan}, "max_down"), ({"samples": True}, "samples")):
        with pytest.raises(ValueError, match=match):
            hl.largest_step(gait, **kw)
    with pytest.raises(ValueError, match="must be a Gait"):
        hl.largest_step("kangaroo")


def test_the_command_line_reports_both_steps_and_refuses_an_unstable_gait(capsys):
    # route: the flight's apex bounds the step up (as above); the command's numbers are the
    # library's, whose edges the tests above check against direct simulation
    from hopperlab.cli.main import main

    assert main(["robustness", "kangaroo", "--k", "10", "--step", "--json", "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    gait = hl.find_gait(hl.preset("kangaroo", k=10), branch="lower")
    z, uz = gait.stride.liftoff_state[2], gait.stride.liftoff_state[5]
    apex = z + uz ** 2 / (2 * gait.model.g) - np.sin(gait.model.beta2)
    assert out["step"]["up"]["range_end"] == pytest.approx(apex, abs=1e-12)
    assert apex - 1e-5 < out["step"]["up"]["height"] <= apex
    assert out["step"]["down"]["reason_beyond"] == "no_touchdown"
    assert main(["robustness", "kangaroo", "--k", "10", "--step"]) == 0
    text = capsys.readouterr()
    up = next(line for line in text.out.splitlines() if line.startswith("  step up "))
    assert up.startswith("  step up    0.0376") and "no_touchdown at stride 1" in up
    assert text.err.startswith("hopperlab robustness: the robustness of 1 gait in ")
    assert main(["robustness", "slip3d", "--k", "10", "--step"]) == 1  # no answer, and why
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unstable (spectral radius 1.11852" in err[0]
    assert main(["robustness", "kangaroo", "--k", "10"]) == 2  # no measure asked for
    assert "give --step" in capsys.readouterr().err
    for bad, what in ((["--strides", "1"], "--strides 1: must be"),
                      (["--tolerance", "0"], "--tolerance 0: must be a number > 0"),
                      (["--max-down", "-1"], "--max-down -1: must be")):
        assert main(["robustness", "kangaroo", "--k", "10", "--step", *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and what in err[0]


def test_steps_along_a_branch_are_each_rows_own(tmp_path):
    # route: each row's gait found afresh at the row's k (find_gait, not the branch) and its
    # largest_step; the branch's unstable rows are NaN; the picture is written whole
    from hopperlab.analysis.steps import largest_steps
    from hopperlab.plots.steps_figure import steps_figure

    br = hl.follow("kangaroo", "k", 12.9, 13.3)  # through the fold: 105 rows, 50 stable
    st = largest_steps(br, every=13, strides=60, tolerance=1e-5)
    assert st.rows[-1] == len(br) - 1 and np.array_equal(st.p, br.p[st.rows])
    assert np.array_equal(np.isfinite(st.up), br.stable[st.rows])
    lower = [j for j in range(st.rows.size) if br.stable[st.rows[j]]]
    assert len(lower) >= 2
    for j in lower[:2]:
        gait = hl.find_gait(hl.preset("kangaroo", k=float(st.p[j])), branch=br.half[st.rows[j]])
        own = hl.largest_step(gait, strides=60, tolerance=1e-5)
        assert st.up[j] == pytest.approx(own.up.height, abs=2e-6)
        assert st.down[j] == pytest.approx(own.down.height, abs=2e-6)
    assert set(st.reason_up[~np.isfinite(st.up)]) == {"unstable"}
    out = steps_figure(st, tmp_path / "steps.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="every"):
        largest_steps(br, every=0)


def test_the_command_line_follows_a_branch_and_draws_it(capsys, tmp_path):
    # route: the library's largest_steps on the same branch (checked row by row above)
    from hopperlab.analysis.steps import largest_steps
    from hopperlab.cli.main import main

    png = tmp_path / "steps.png"
    argv = ["robustness", "kangaroo", "--step", "--along", "k=12.9:13.3", "--every", "13",
            "--strides", "60", "-q"]
    assert main(argv + ["--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    st = largest_steps(hl.follow("kangaroo", "k", 12.9, 13.3), every=13, strides=60)
    assert [r["k"] for r in out["rows"]] == st.p.tolist()
    assert [r["up"] for r in out["rows"]] == [None if np.isnan(u) else u for u in st.up]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["k", "half", "step"] and "unstable" in lines[-1]
    for bad, what in ((["--along", "k=13:12"], "FROM must be below TO"),
                      (["--along", "k"], "give NAME=FROM:TO")):
        assert main(["robustness", "kangaroo", "--step", *bad]) == 2
        assert what in capsys.readouterr().err
    assert main(["robustness", "kangaroo", "--k", "10", "--step", "--plot", "x.png"]) == 2
    assert "--plot goes with --along" in capsys.readouterr().err


def test_a_gait_of_the_reduced_map_alone_is_refused_not_reported_as_a_fall(capsys):
    # route: the full map at the reduced gait's state, (1, δ1, δ2): with β1 ≠ 0 and no
    # gravity in stance, lift-off is lower than touchdown and the speed drifts (6e-4 per
    # stride), so no steady running exists to return to
    from hopperlab.cli.main import main

    gait = hl.find_gait(hl.preset("kangaroo", k=10, beta1=0.04), branch="lower")
    x = np.array([1.0, *gait.x])
    assert gait.stable and np.max(np.abs(hl.StrideMap(gait.model)(x) - x)) > 1e-4
    with pytest.raises(hl.GaitNotFound, match="not of the full map"):
        hl.largest_step(gait)
    with pytest.raises(hl.GaitNotFound, match="not of the full map"):
        hl.rough_ground_runs(gait, 0.01, runs=10)
    assert main(["robustness", "kangaroo", "--k", "10", "--beta1", "0.04", "--step"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hopperlab: no gait:")


def test_a_resolution_finer_than_rounding_ends_and_options_are_checked_first():
    gait = hl.find_gait(hl.preset("kangaroo", k=10), branch="lower")
    with pytest.raises(ValueError, match="resolution"):
        hl.largest_step(gait, resolution=1e-18)
    # at the finest allowed, the bisection stops where the bracket is one rounding step
    lim = hl.largest_step(gait, resolution=1e-12, strides=5, samples=2, max_down=0.001)
    assert lim.down.height == pytest.approx(0.001)
    br = hl.follow("slip3d", "k", 9.0, 9.5)  # unstable everywhere: options still checked
    with pytest.raises(ValueError, match="tolerance"):
        hl.largest_steps(br, tolerance=-1.0)
