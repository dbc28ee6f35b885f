"""Strides to a fall on rough ground. Routes: Monte Carlo runs of the stride map itself (a
fixed seed) against the mesh's Markov chain, which never runs a stride from a touchdown
state of a run; the first stride's fall probability in closed form (the normal
distribution's tail beyond the gait's flight apex); refinement of the mesh."""

import json
import math

import numpy as np
import pytest
from scipy.special import ndtr

import hopperlab as hl
from hopperlab.analysis.rough import mean_first_passage, rough_ground_runs


@pytest.fixture(scope="module")
def gaits():
    return {name: hl.find_gait(hl.preset(name, k=10), branch="lower")
            for name in ("kangaroo", "rhex")}


@pytest.mark.parametrize("name,sigma,distribution", [("kangaroo", 0.02, "normal"),
                                                     ("rhex", 0.015, "normal"),
                                                     ("kangaroo", 0.02, "uniform")])
def test_the_mesh_agrees_with_monte_carlo(gaits, name, sigma, distribution):
    # route: 2000 Monte Carlo runs of the stride map (95 % interval) against the chain
    # (its discretisation error): the two share no stride evaluation
    gait = gaits[name]
    fp = mean_first_passage(gait, sigma, distribution=distribution,
                            bins=16 if distribution == "uniform" else 32)
    mc = rough_ground_runs(gait, sigma, runs=2000, seed=7, distribution=distribution)
    assert mc.censored == 0 and fp.escaped < 1e-3
    assert abs(fp.strides - mc.mean) <= mc.half_width + fp.error
    assert 5 < mc.mean < 100  # a case where falls are neither certain nor rare
    # the refinements converge: each change smaller than the one before, the same way
    e = [lv[3] for lv in fp.levels]
    assert abs(e[2] - e[1]) < abs(e[1] - e[0]) and fp.settled
    assert 1 < fp.mfpt < fp.strides * 2 and 0 < fp.eigenvalue < 1


def test_the_mesh_agrees_with_monte_carlo_where_falls_are_rare(gaits):
    # route: as above, at σ = 0.008 (hundreds of strides to a fall). Meshes spaced alike in
    # height and speed stayed 6-8 % above these runs, beyond their stated error; the speed's
    # own spacing (a third of the height's for the kangaroo) brings them within it
    gait = gaits["kangaroo"]
    fp = mean_first_passage(gait, 0.008, bins=16)  # the bins matter least (about 1 in 330)
    mc = rough_ground_runs(gait, 0.008, runs=2000, seed=7)
    assert mc.censored == 0 and fp.escaped < 1e-4 and fp.settled
    assert abs(fp.strides - mc.mean) <= mc.half_width + fp.error
    assert 200 < mc.mean < 500
    nz, nu = fp.levels[0][:2]
    assert nu >= 3 * nz  # the speed finer than the height


def test_an_unsettled_refinement_states_both_changes():
    # route: the rule itself on made-up answers of three meshes
    from hopperlab.analysis.rough import _settled

    assert _settled([100.0, 150.0, 160.0]) and not _settled([100.0, 150.0, 140.0])
    assert not _settled([100.0, 110.0, 108.0]) and not _settled([100.0, 104.0, 107.0])
    assert not _settled([100.0, 150.0])
    # a last change far smaller than a quarter of the one before: the coarse meshes were not
    # yet converging as the finer ones do (seen: 821, 1386, 1404 where 1365 is right)
    assert not _settled([820.8, 1386.2, 1404.1]) and _settled([300.3, 322.0, 327.0])


def test_a_mesh_the_chain_leaves_has_no_answer(gaits):
    # route: the tight bounds hold 40 % of the default extent; runs leave them at once, and
    # the answer would count each exit as a fall (3.5 strides where Monte Carlo finds 10)
    gait = gaits["kangaroo"]
    with pytest.raises(ValueError, match="leaves its mesh .* widen the bounds given"):
        mean_first_passage(gait, 0.02, levels=2, nodes=8, bins=8,
                           bounds=(0.93, 1.03, 0.97, 0.99))
    with pytest.raises(ValueError, match="finest mesh would take"):
        mean_first_passage(gait, 0.02, nodes=512, levels=6)


def test_the_first_stride_falls_with_the_tail_beyond_the_apex(gaits):
    # route: the first stride from the gait falls exactly when H_1 lies above the flight's
    # apex less sin β2: probability 1 − Φ(apex / σ); the runs' share within its binomial 4σ
    gait = gaits["kangaroo"]
    z, uz = gait.stride.liftoff_state[2], gait.stride.liftoff_state[5]
    apex = z + uz ** 2 / (2 * gait.model.g) - math.sin(gait.model.beta2)
    sigma = 0.02
    p = 1.0 - ndtr(apex / sigma)
    mc = rough_ground_runs(gait, sigma, runs=20000, seed=3, max_strides=1)
    share = float(np.mean(mc.strides == 0))
    assert abs(share - p) <= 4 * math.sqrt(p * (1 - p) / 20000)
    assert set(mc.reasons[mc.strides == 0]) == {"no_touchdown"}


def test_runs_are_reproducible_and_censored_when_short(gaits):
    gait = gaits["rhex"]
    a = rough_ground_runs(gait, 0.015, runs=50, seed=11)
    b = rough_ground_runs(gait, 0.015, runs=50, seed=11)
    assert np.array_equal(a.strides, b.strides)
    short = rough_ground_runs(gait, 0.002, runs=20, seed=1, max_strides=30)
    assert short.censored == 20 and np.all(short.strides == 30)  # σ tiny: nobody falls


def test_bad_input_is_refused(gaits):
    gait = gaits["kangaroo"]
    with pytest.raises(ValueError, match="sigma"):
        mean_first_passage(gait, 0.0)
    with pytest.raises(ValueError, match="distribution"):
        rough_ground_runs(gait, 0.01, distribution="cauchy")
    with pytest.raises(ValueError, match="runs"):
        rough_ground_runs(gait, 0.01, runs=1)
    with pytest.raises(ValueError, match="levels"):
        mean_first_passage(gait, 0.01, levels=1)
    with pytest.raises(ValueError, match="around the gait"):
        mean_first_passage(gait, 0.01, bounds=(0, 0.1, 0, 0.1))
    roach = hl.find_gait(hl.preset("roach", k=10))
    with pytest.raises(ValueError, match="mirror-symmetric"):
        mean_first_passage(roach, 0.01)


def test_the_command_line_gives_the_mesh_and_the_runs(capsys, gaits, tmp_path):
    # route: the library's runs with the same seed (the agreement itself is checked above)
    from hopperlab.cli.main import main

    # the JSON against the library; then the text, with the picture
    argv = ["robustness", "rhex", "--k", "10", "--rough", "0.015", "--runs", "300", "-q"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)["rough"][0]
    mc = rough_ground_runs(gaits["rhex"], 0.015, runs=300, seed=0)
    assert out["monte_carlo"]["mean"] == mc.mean and out["sigma"] == 0.015
    assert abs(out["mesh"]["strides"] - mc.mean) <= mc.half_width + out["mesh"]["error"]
    assert out["mesh"]["settled"] is True
    png = tmp_path / "rough.png"
    assert main(["robustness", "rhex", "--k", "10", "--rough", "0.03", "--runs", "300", "-q",
                 "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "    mesh " in text and "    Monte Carlo  " in text and "300 runs, seed 0" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for bad, what in ((["--runs", "1"], "--runs 1: must be"),
                      (["--max-strides", "0"], "--max-strides 0: must be")):
        assert main(argv + bad) == 2
        assert what in capsys.readouterr().err
    assert main(["robustness", "rhex", "--k", "10", "--rough", "-0.1"]) == 2
    assert "--rough -0.1: must be a ground roughness in (0, 1]" in capsys.readouterr().err
    # several σ: one result each, in the order given (the roach: Monte Carlo alone, cheap)
    assert main(["robustness", "roach", "--k", "10", "--rough", "0.03", "--rough", "0.01",
                 "--runs", "5", "--max-strides", "20", "--json", "-q"]) == 0
    both = json.loads(capsys.readouterr().out)["rough"]
    assert [r["sigma"] for r in both] == [0.03, 0.01] and both[0]["mesh"] is None


def test_the_picture_is_written_whole(tmp_path, gaits):
    from hopperlab.plots.rough_figure import rough_figure

    gait = gaits["kangaroo"]
    pairs = [(mean_first_passage(gait, s, levels=2, nodes=8, bins=16),
              rough_ground_runs(gait, s, runs=50, seed=0)) for s in (0.02, 0.03)]
    out = rough_figure({"kangaroo": pairs, "kangaroo, Monte Carlo alone": [(None, pairs[0][1])]},
                       tmp_path / "rough.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and list(tmp_path.iterdir()) == [out]


def test_rough_ground_refusals_and_lower_bounds(capsys, gaits):
    from hopperlab.cli.main import main

    with pytest.raises(ValueError, match="roughness in"):
        rough_ground_runs(gaits["kangaroo"], 1e300)
    with pytest.raises(ValueError, match="seed"):
        rough_ground_runs(gaits["kangaroo"], 0.01, seed=-5)
    with pytest.raises(ValueError, match="u_min > 0"):
        mean_first_passage(gaits["kangaroo"], 0.02, bounds=(0.5, 1.5, 0.0, 2.0))
    # a rough σ whose pilot runs reach forward speeds near 0: the mesh stays on forward ones
    fp = mean_first_passage(gaits["kangaroo"], 0.5, levels=2)
    assert fp.bounds[2] > 0 and 0 < fp.strides < 2
    # the roach (no mesh: not mirror-symmetric) on mild ground: no run falls in 20 strides
    argv = ["robustness", "roach", "--k", "10", "--rough", "0.01", "--runs", "5",
            "--max-strides", "20", "-q"]
    assert main(argv + ["--json"]) == 0
    rough = json.loads(capsys.readouterr().out)["rough"][0]
    mc = rough["monte_carlo"]
    assert mc["mean_is_lower_bound"] and mc["half_width_95"] is None and mc["censored"] == 5
    assert rough["mesh"] is None and "mirror-symmetric" in rough["mesh_reason"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "at least 20: 5 of 5 runs did not fall" in text and "mirror-symmetric" in text
    assert main(argv[:6] + ["--seed", "-5"]) == 2
    assert "--seed -5: must be" in capsys.readouterr().err
