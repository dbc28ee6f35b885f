"""Simulation, perturbations, foot-placement control, pictures."""

import json

import numpy as np
import pytest

import hopperlab as hl
from hopperlab._cli import main

# the stabilising interval located by continuation in the gain (examples/sweep_gain.py)
GAIN_LO, GAIN_HI = 1.0147156031, 18.1372897704


@pytest.mark.parametrize("x0", [[0.01, 0.18], [1.0, 0.01, 0.18]])
def test_simulated_strides_equal_the_stride_map(x0):
    m = hl.preset("kangaroo")
    sim = hl.simulate(m, x0, strides=6)
    P = hl.StrideMap(m)
    x = np.array(x0)
    for n in range(6):
        x = P(x)
        assert np.max(np.abs(sim.touchdowns[n + 1] - x)) <= 1e-12
    assert sim.failure is None and len(sim.events) == 12
    # positions are continuous across touchdown and liftoff, and stance ends at liftoff
    jumps = np.linalg.norm(np.diff(sim.position, axis=0), axis=1)
    assert jumps.max() < 0.2
    lo = [e for e in sim.events if e.kind == "liftoff"][0]
    i = np.nonzero(sim.stance & (sim.stride == 0))[0][-1]
    assert np.allclose(sim.position[i], lo.position, atol=1e-12)


@pytest.mark.parametrize("name,branch", [("kangaroo", "lower"), ("rhex", "lower"), ("roach", "upper")])
def test_contraction_matches_the_spectral_radius(name, branch):
    model = hl.preset(name, branch=branch) if name == "roach" else hl.preset(name)
    gait = hl.find_gait(model) if name == "roach" else hl.find_gait(model, branch=branch)
    delta = np.zeros(gait.x.size)
    delta[-2] = 1e-3
    delta[-1] = 5e-4
    r = hl.perturbation_response(gait, delta, strides=20)
    assert r.simulation.failure is None
    assert abs(r.contraction / gait.spectral_radius - 1) < 0.05
    assert r.distance[-1] < r.distance[0]


def test_slip3d_drifts_out_of_plane():
    gait = hl.find_gait(hl.preset("slip3d"), branch="lower")
    r = hl.perturbation_response(gait, [1e-4, 0.0], strides=15)
    d1 = np.abs(r.simulation.touchdowns[:, 0])
    assert np.all(np.diff(d1) > 0) and d1[-1] > 5 * d1[0]  # 1.1185^15 ≈ 5.4
    assert abs(r.contraction / gait.spectral_radius - 1) < 0.05


@pytest.mark.parametrize("gain,stable", [(0.5, False), (1.5, True), (10.0, True), (20.0, False)])
def test_controlled_slip3d_inside_and_outside_the_gain_interval(gain, stable):
    m = hl.preset("slip3d", placement_gain=gain)
    gait = hl.find_gait(m, branch="lower")
    assert gait.stable == stable
    assert gait.stable == (GAIN_LO < gain < GAIN_HI)
    sim = hl.simulate(m, gait.x + [1e-4, 0.0], strides=25)
    d = np.abs(sim.touchdowns[:, 0])
    assert (d[-1] < d[0]) == stable


def test_gain_interval_ends_are_unit_circle_crossings():
    for gain, lam in ((GAIN_LO, 1.0), (GAIN_HI, -1.0)):
        gait = hl.find_gait(hl.preset("slip3d", placement_gain=gain), branch="lower")
        assert abs(gait.out_of_plane - lam) < 1e-8
    upper = hl.find_gait(hl.preset("slip3d", placement_gain=3.0), branch="upper")
    assert abs(upper.out_of_plane) < 1 and not upper.stable  # in-plane 1.675 stays


def test_forces_roach_push_against_each_other_rhex_in_unison():
    roach = hl.simulate(hl.preset("roach"), [1.0, 0.0, hl.preset("roach").design_delta2], 1)
    mid = np.nonzero(roach.stance)[0][len(np.nonzero(roach.stance)[0]) // 2]
    fx = roach.leg_forces[mid, :, 0]
    assert fx.max() > 0.2 and fx.min() < -0.2 and abs(fx.sum()) < 1e-9
    rhex = hl.simulate(hl.preset("rhex"), [0.0, 0.17051324326], 1)
    F = rhex.leg_forces[rhex.stance]
    assert np.allclose(F[:, 0], F[:, 1]) and np.allclose(F[:, 1], F[:, 2])
    # the net force of the roach is the 3D-SLIP force along the same path
    net = roach.net_force[roach.stance]
    r = roach.position[roach.stance] - roach.feet[0].mean(axis=0)
    slip = 10.0 * (1 / np.linalg.norm(r, axis=1) - 1)[:, None] * r
    assert np.max(np.abs(net - slip)) < 1e-8


def test_failures_stop_the_simulation_with_reason_and_stride():
    m = hl.preset("slip3d")
    gait = hl.find_gait(m, branch="upper")
    sim = hl.simulate(m, gait.x + [0.05, 0.0], strides=40)
    assert sim.failure is not None
    reason, stride, message = sim.failure
    assert reason in hl.BATCH_REASONS.values() and 0 < stride < 40 and "failed" in message
    assert len(sim.touchdowns) == stride + 1


def test_basin_of_the_kangaroo():
    gait = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    b = hl.basin(gait, np.linspace(-0.4, 0.4, 5), np.linspace(-0.15, 0.15, 5), max_strides=60,
                 tolerance=1e-4)
    assert b.strides[2, 2] == 1  # the gait itself
    assert b.strides[2, 1] > 1 and b.strides[2, 3] > 1  # recovers from small δ1 kicks
    assert (b.strides == -1).any()  # large kicks fail, with reasons
    assert all(r for r, s in zip(b.reasons.ravel(), b.strides.ravel()) if s == -1)


def test_simulate_command_json_and_pictures(tmp_path, capsys):
    gif = tmp_path / "run.gif"
    assert main(["simulate", "kangaroo", "--k", "10", "--perturb", "delta1=0.01", "--strides", "5",
                 "--plot", str(tmp_path), "--animate", str(gif), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert len(obj["touchdowns"]) == 6 and obj["failure"] is None
    t0 = obj["touchdowns"][0]
    gait = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    assert t0["delta1"] == pytest.approx(0.01) and t0["delta2"] == pytest.approx(gait.delta2)
    for name in ("trajectory.png", "forces.png", "eigenvalues.png", "response.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    from PIL import Image
    assert Image.open(gif).n_frames > 10


def test_simulate_command_reports_a_fall(capsys):
    assert main(["simulate", "slip3d", "--k", "10", "--branch", "upper", "--perturb", "delta1=0.05",
                 "--strides", "40", "--json", "--placement-gain", "0"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["failure"]["reason"] and obj["failure"]["stride"] == len(obj["touchdowns"]) - 1
    assert main(["simulate", "slip3d", "--k", "10", "--perturb", "delta3=1"]) == 2
