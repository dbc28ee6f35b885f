"""Viability kernels. Routes: vibly's own SLIP kernel (Heim and Spröwitz 2019), pinned; a
hand-iterated kernel of a made-up transition map; energy conservation.

The pinned kernel, tests/data/vibly_slip.npz, is vibly's (sheim/vibly at commit
73d5c1583ae1c5d5a14dcb5b0f1cbdb9757a69db), produced by its own demo,

    cd vibly && PYTHONPATH=. python demos/computeQ_slip.py

which writes data/dynamics/slip_map.pickle; its arrays Q_map (as int16), Q_F and Q_V are kept
here, with S_V = Q_V.any(axis=1), the kernel (compute_QV's second output). The demo's hopper: m = 80 kg, k = 8200 N/m, L0 = 1 m, g = 9.81 m/s², the
energy of the apex y = 0.85 m at 5.5 m/s (1877.08 J); its grid rule: states s =
linspace(0.1, 1, 181)[:-1] (the share of the energy that is apex height), actions α =
linspace(−10°, 70°, 161) (the angle of attack from the vertical); a next state binned by
numpy.digitize on the state grid, a pair viable when both grid values around its bin are.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.analysis.viability import apex_viability, kernel

VIBLY = Path(__file__).parent / "data" / "vibly_slip.npz"


@pytest.fixture(scope="module")
def vibly_and_ours():
    ref = np.load(VIBLY)
    # vibly's hopper in hopperlab's units: L0 = 1 m and v0 = 1 m/s, so k̃ = k L0²/(m v0²)
    model = hl.preset("slip3d", k=8200.0 / 80.0, g=9.81, stance_gravity=True)
    energy = 9.81 * 0.85 + 0.5 * 5.5 ** 2  # per unit mass: vibly's total energy / m
    assert energy * 80.0 == pytest.approx(float(ref["total_energy"]), rel=1e-12)
    return ref, apex_viability(model, energy, ref["s_grid"], ref["a_grid"])


def test_the_kernel_is_vibly_s_cell_by_cell(vibly_and_ours):
    ref, ours = vibly_and_ours
    assert np.array_equal(ours.viable, ref["S_V"])  # all 180 states
    assert ours.viable.sum() == 170


def test_every_difference_is_an_angle_the_model_does_not_take(vibly_and_ours):
    # vibly also tries α ≤ 0 (the foot at or behind the mass); hopperlab's β2 = π/2 − α
    # must lie in (0, π/2), so those pairs fall as "unsupported". Everywhere else the falls,
    # the next states' bins and the viable pairs are vibly's.
    ref, ours = vibly_and_ours
    unsupported = ours.reasons == "unsupported"
    assert np.all(ref["a_grid"][np.any(unsupported, axis=0)] <= 1e-12)
    assert np.array_equal(ours.falls[~unsupported], ref["Q_F"][~unsupported])
    bins = np.digitize(ours.next_state, ours.states)
    ok = ~ours.falls & ~ref["Q_F"]
    assert np.array_equal(bins[ok], ref["Q_map"][ok])
    assert np.array_equal(ours.viable_pairs[~unsupported], ref["Q_V"][~unsupported])
    # vibly finds 41 viable pairs there; none is a state's only viable action
    extra = ref["Q_V"] & unsupported
    assert extra.sum() == 41 and np.all(ours.viable_pairs[extra.any(axis=1)].any(axis=1))


def test_an_apex_to_apex_stride_keeps_the_energy(vibly_and_ours):
    # route: energy conservation with gravity in stance: the next apex state s' = g y'/e
    # with its forward speed u' = √(2 (e − g y')) is a state of the same energy, and the
    # stride's own next touchdown speed is that energy's at touchdown height
    _, ours = vibly_and_ours
    ok = ~ours.falls
    assert np.all((ours.next_state[ok] > 0) & (ours.next_state[ok] < 1))
    model = hl.preset("slip3d", k=8200.0 / 80.0, g=9.81, stance_gravity=True)
    e = 9.81 * 0.85 + 0.5 * 5.5 ** 2
    i, j = 60, 100  # s = 0.4, α = 40°
    s, alpha = ours.states[i], ours.actions[j]
    y = s * e / model.g
    u, w = math.sqrt(2 * (e - model.g * y)), math.sqrt(2 * model.g * (y - math.cos(alpha)))
    x_next = hl.StrideMap(model.with_(beta2=math.pi / 2 - alpha))(
        np.array([math.hypot(u, w), 0.0, math.atan2(w, u)]))
    assert 0.5 * x_next[0] ** 2 + model.g * math.cos(alpha) == pytest.approx(e, rel=1e-11)


def test_the_kernel_of_a_made_up_map_by_hand():
    # route: the iteration done by hand. Five states, two actions. State 4 falls whatever it
    # does; state 1 leaves the grid below (outside); state 0 reaches only the bin [3, 4];
    # states 2 and 3 can reach the bin [2, 3] (and 2 the bin [0, 1], 3 the value 4)
    grid = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    nxt = np.array([[3.5, 3.5], [-1.0, -1.0], [0.5, 2.5], [2.5, 4.0], [0.0, 0.0]])
    falls = np.zeros(nxt.shape, bool)
    falls[4] = True
    pairs, viable, passes = kernel(nxt, falls, grid)
    # pass 1 drops 4 (falls) and 1 (outside); then 0 (its bin needs 4), 3's action 1 (4
    # sits in the bin above the grid's last value, judged by 4 alone) and 2's action 0 (its
    # bin needs 0 and 1). 2 and 3 keep each other: the bin [2, 3] needs only them
    assert viable.tolist() == [False, False, True, True, False]
    assert pairs.tolist() == [[False, False], [False, False], [False, True], [True, False],
                              [False, False]]
    assert passes >= 2


def test_bad_input_is_refused():
    m = hl.preset("slip3d", k=10, stance_gravity=True)
    with pytest.raises(ValueError, match="gravity in stance"):
        apex_viability(hl.preset("slip3d", k=10), 1.0, [0.2, 0.5], [0.3])
    with pytest.raises(ValueError, match="one-legged"):
        apex_viability(hl.preset("kangaroo", stance_gravity=True), 1.0, [0.2, 0.5], [0.3])
    with pytest.raises(ValueError, match="energy"):
        apex_viability(m, -1.0, [0.2, 0.5], [0.3])
    with pytest.raises(ValueError, match="ascending"):
        apex_viability(m, 1.0, [0.5, 0.2], [0.3])


def test_the_command_line_gives_the_kernel_around_the_gait(capsys, tmp_path):
    # route: apex_viability at the gait's energy on the same grids (the kernel itself is
    # checked against vibly above)
    from hopperlab.cli.main import main

    png = tmp_path / "kernel.png"
    argv = ["robustness", "slip3d", "--k", "10", "--stance-gravity", "--branch", "upper",
            "--viability", "-q"]
    assert main(argv + ["--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    gait = hl.find_gait(hl.preset("slip3d", k=10, stance_gravity=True), branch="upper")
    e = 0.5 + gait.model.g * math.sin(gait.model.beta2)
    v = apex_viability(gait.model, e, np.linspace(0.1, 1.0, 181)[:-1],
                       np.radians(np.linspace(0.5, 70.0, 140)))
    assert out["energy"] == pytest.approx(e, rel=1e-12)
    assert out["viable_states"] == int(v.viable.sum()) and out["gait"]["in_kernel"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["robustness", "kangaroo", "--k", "10", "--viability"]) == 2
    assert "one-legged hopper with --stance-gravity" in capsys.readouterr().err
    assert main(["robustness", "slip3d", "--k", "10", "--viability", "--step"]) == 2
    assert "--viability goes alone" in capsys.readouterr().err


def test_grids_and_energies_out_of_range_are_refused():
    m = hl.preset("slip3d", k=10, stance_gravity=True)
    with pytest.raises(ValueError, match="no bools"):
        apex_viability(m, 1.0, [0.2, 0.5], [True])
    with pytest.raises(ValueError, match="energy per mass in"):
        apex_viability(m, 1e9, [0.2, 0.5], [0.3])
