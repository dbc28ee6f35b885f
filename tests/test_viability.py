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
    with pytest.raises(ValueError, match="one leg in the plane"):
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
    assert "keeps its energy over a stride" in capsys.readouterr().err
    assert main(["robustness", "slip3d", "--k", "10", "--viability", "--step"]) == 2
    assert "--viability goes alone" in capsys.readouterr().err


def test_grids_and_energies_out_of_range_are_refused():
    m = hl.preset("slip3d", k=10, stance_gravity=True)
    with pytest.raises(ValueError, match="no bools"):
        apex_viability(m, 1.0, [0.2, 0.5], [True])
    with pytest.raises(ValueError, match="energy per mass in"):
        apex_viability(m, 1e9, [0.2, 0.5], [0.3])


# --- in three dimensions: the apex state (s, ψ), the actions (α, β1) -----------------------

def _kangaroo():
    # gravity in stance and each leg lifting off at its own rest length: a stride keeps the
    # energy, so (s, ψ) is the whole apex state
    return hl.preset("kangaroo", stance_gravity=True, liftoff="each")


@pytest.fixture(scope="module")
def spatial():
    # a small grid around the kangaroo's gait (k = 10, gravity in stance), symmetric in the
    # heading and the lean, at the energy of a touchdown at speed 1
    m = _kangaroo()
    e = 0.5 + m.g * math.sin(m.beta2)
    return apex_viability(m, e, np.linspace(0.3, 0.95, 14), np.radians([8.0, 14.0, 18.0, 24.0]),
                          headings=np.radians(np.linspace(-6.0, 6.0, 7)),
                          leans=np.radians([-3.0, 0.0, 3.0]))


def test_a_spatial_stride_is_scipy_s(spatial):
    # route: scipy's solve_ivp stance (hopperlab.reference) from the touchdown computed here
    # by hand from the apex, the next apex by the ballistic flight's vertex
    from hopperlab.reference import stance_scipy

    v, m, e = spatial, spatial.model, spatial.energy
    checked = 0
    for i, q, col in [(4, 3, 5), (7, 1, 7), (9, 5, 10), (11, 6, 2), (6, 0, 11)]:
        alpha, lean = v.pairs[col]
        y = v.states[i] * e / m.g
        u, w = math.sqrt(2 * (e - m.g * y)), math.sqrt(2 * m.g * (y - math.cos(alpha)))
        x = np.array([math.hypot(u, w), v.headings[q], math.atan2(w, u)])
        _, y_lo = stance_scipy(m.with_(beta2=math.pi / 2 - alpha, beta1=lean), x)
        assert not v.falls[i, q, col] and y_lo[5] > 0
        apex = y_lo[2] + y_lo[5] ** 2 / (2 * m.g)
        assert v.next_state[i, q, col] == pytest.approx(m.g * apex / e, abs=1e-10)
        assert v.next_heading[i, q, col] == pytest.approx(math.atan2(-y_lo[3], y_lo[4]),
                                                          abs=1e-10)
        # energy, gravity in stance: the apex's speed and height share e
        assert 0.5 * (y_lo[3] ** 2 + y_lo[4] ** 2) + m.g * apex == pytest.approx(e, rel=1e-10)
        checked += 1
    assert checked == 5


def test_the_kangaroo_s_kernel_is_mirror_symmetric(spatial):
    # route: the kangaroo is symmetric under x → −x: a state (s, ψ) with lean β1 goes where
    # (s, −ψ) with −β1 goes, mirrored; the grids are symmetric, so the pair arrays are too
    v = spatial
    q, r, m = v.headings.size, v.leans.size, v.actions.size
    mirror = np.array([j * r + (r - 1 - l) for j in range(m) for l in range(r)])
    flipped = lambda a: a[:, ::-1][:, :, mirror]  # noqa: E731
    assert np.array_equal(v.falls, flipped(v.falls))
    ok = ~v.falls
    assert np.allclose(v.next_state[ok], flipped(v.next_state)[ok], atol=1e-12, rtol=0)
    assert np.allclose(v.next_heading[ok], -flipped(v.next_heading)[ok], atol=1e-12, rtol=0)
    assert ok.sum() > 0.3 * ok.size and 0 < v.measure < 1
    assert np.array_equal(v.viable, v.viable[:, ::-1])
    assert q == 7


def test_a_one_legged_hopper_turns_with_its_lean():
    # route: a single leg at the virtual foot has no direction of its own: turning the
    # heading and the lean by the same Δ turns the next heading by Δ and keeps s′
    m = hl.preset("slip3d", stance_gravity=True)
    e = 0.5 + m.g * math.sin(m.beta2)
    step = math.radians(2.0)
    v = apex_viability(m, e, np.linspace(0.45, 0.9, 6), np.radians([12.0, 18.0]),
                       headings=step * np.arange(-2, 3), leans=step * np.arange(-2, 3))
    r = v.leans.size
    for j in range(v.actions.size):
        for q in range(v.headings.size - 1):
            for l in range(r - 1):
                a, b = j * r + l, j * r + l + 1  # lean l and l + 1, headings q and q + 1
                assert np.array_equal(v.falls[:, q, a], v.falls[:, q + 1, b])
                ok = ~v.falls[:, q, a]
                assert np.allclose(v.next_state[ok, q, a], v.next_state[ok, q + 1, b],
                                   atol=1e-12, rtol=0)
                assert np.allclose(v.next_heading[ok, q, a] + step,
                                   v.next_heading[ok, q + 1, b], atol=1e-12, rtol=0)
    assert (~v.falls).sum() > 50


def test_a_two_dimensional_kernel_by_hand():
    # route: the rule applied by hand on a 3 × 2 grid with one action, and by brute force
    # (every cell corner tested in plain loops) on a random map
    s, psi = np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0])
    # (0, ψ0) → (1.5, 0.5): its cell's four corners (1..2, 0..1); (2, ψ1) → beyond the last
    # s (judged by s = 2) at ψ 0.5: corners (2, 0) and (2, 1); (1, 0) → ψ beyond the last:
    # outside; (2, 0) falls
    nxt = np.array([[1.5, 0.0], [1.0, 1.0], [0.0, 2.5]])[:, :, None]
    turn = np.array([[0.5, 0.0], [1.5, 0.0], [0.0, 0.5]])[:, :, None]
    falls = np.zeros(nxt.shape, bool)
    falls[2, 0] = True
    pairs, viable, _ = kernel((nxt, turn), falls, (s, psi))
    # (1, 0) leaves; (2, 1) needs (2, 0), which falls; (0, 0) needs (1..2, 0..1): out;
    # (0, 1) → (0, 0) cell [0..1] × [0..1] needs (1, 0): out; (1, 1) → (1, 0): cell needs
    # (2, ·): out. Nothing is viable
    assert not viable.any()
    rng = np.random.default_rng(3)
    S, Q, A = 6, 5, 4
    s, psi = np.arange(S, dtype=float), np.arange(Q, dtype=float)
    nxt = rng.uniform(-0.5, S + 0.5, (S, Q, A))
    turn = rng.uniform(-0.5, Q - 0.2, (S, Q, A))
    falls = rng.uniform(size=(S, Q, A)) < 0.2
    pairs, viable, _ = kernel((nxt, turn), falls, (s, psi))
    K = np.ones((S, Q), bool)
    while True:
        ok = np.zeros((S, Q, A), bool)
        for i in range(S):
            for q in range(Q):
                for a in range(A):
                    x, p = nxt[i, q, a], turn[i, q, a]
                    if falls[i, q, a] or x < 0 or p < 0 or p > Q - 1:
                        continue
                    xs = [min(int(x), S - 1), min(int(x) + 1, S - 1)]  # beyond: the last
                    ps = [int(p), min(int(p) + 1, Q - 1)]
                    ok[i, q, a] = all(K[a_, b_] for a_ in xs for b_ in ps)
        now = K & ok.any(axis=2)
        if np.array_equal(now, K):
            break
        K = now
    assert np.array_equal(viable, K) and np.array_equal(pairs, ok & K[:, :, None])
    assert 0 < K.sum() < K.size


def test_the_command_line_gives_the_spatial_kernel_of_a_hopper_with_several_legs(capsys,
                                                                                tmp_path):
    # route: apex_viability on the grids the command line documents (default_grids)
    from hopperlab.analysis.viability import default_grids
    from hopperlab.cli.main import main

    png = tmp_path / "kernel.png"
    assert main(["robustness", "kangaroo", "--k", "10", "--stance-gravity", "--branch",
                 "upper", "--set", "liftoff=each", "--viability", "-q", "--json",
                 "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    m = _kangaroo()
    grids = default_grids(True)
    assert grids["states"].size * grids["headings"].size == out["states"] == 1860
    gait = hl.find_gait(m, branch="upper")
    assert out["gait"]["delta2"] == pytest.approx(gait.x[1], abs=1e-12)
    assert out["gait"]["in_kernel"] and 0.5 < out["measure"] < 1.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the record's parts agree with each other and with the documented grids
    assert out["measure"] == pytest.approx(out["viable_states"] / 1860, rel=1e-12)
    assert out["actions"] == grids["actions"].size * grids["leans"].size == 180
    assert out["headings"] == [pytest.approx(-math.radians(15)),
                               pytest.approx(math.radians(15)), 31]


def test_spatial_bad_input_is_refused(capsys):
    from hopperlab.cli.main import main

    m = _kangaroo()
    # eq. (5) cuts the other leg's spring off while loaded; a hip spring's potential is cut
    # off at liftoff: neither keeps the energy, so the apex alone is not the state
    with pytest.raises(ValueError, match="'each' liftoff rule"):
        apex_viability(m.with_(liftoff="first"), 1.0, [0.2, 0.5], [0.3], headings=[-0.1, 0.1])
    with pytest.raises(ValueError, match="no hip spring"):
        apex_viability(hl.preset("rhex", stance_gravity=True, liftoff="each"), 1.0,
                       [0.2, 0.5], [0.3], headings=[-0.1, 0.1])
    assert main(["robustness", "kangaroo", "--k", "10", "--stance-gravity", "--viability"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--set liftoff=each" in err
    assert main(["robustness", "kangaroo", "--k", "10", "--stance-gravity", "--set",
                 "liftoff=each", "--branch", "all", "--viability"]) == 2
    assert "marks one gait" in capsys.readouterr().err
    with pytest.raises(ValueError, match="state grid's shape"):
        kernel(np.zeros((3, 2)), np.zeros((3, 2), bool), np.arange(4.0))
    with pytest.raises(ValueError, match="leans go with headings"):
        apex_viability(hl.preset("slip3d", stance_gravity=True), 1.0, [0.2, 0.5], [0.3],
                       leans=[0.0])
    with pytest.raises(ValueError, match="do not alternate"):
        apex_viability(m.with_(alternate=True), 1.0, [0.2, 0.5], [0.3], headings=[-0.1, 0.1])
    with pytest.raises(ValueError, match="headings must be"):
        apex_viability(m, 1.0, [0.2, 0.5], [0.3], headings=[0.1, -0.1])
    with pytest.raises(ValueError, match="leans must be"):
        apex_viability(m, 1.0, [0.2, 0.5], [0.3], headings=[-0.1, 0.1], leans=[2.0])


def test_a_kangaroo_with_its_feet_together_is_one_leg():
    # route: two legs on one foot, each 0.575 k, are one leg of 1.15 k: the kangaroo at
    # D = 0 and 3D-SLIP at k = 11.5 have the same strides, so the same spatial kernel (the
    # docs' table: D = 0 keeps a third of the grid, as one leg does)
    grids = dict(states=np.linspace(0.3, 0.95, 10), actions=np.radians([10.0, 16.0, 22.0]),
                 headings=np.radians(np.linspace(-8.0, 8.0, 5)),
                 leans=np.radians([-3.0, 0.0, 3.0]))
    # (no lean equal to a heading but 0: a leg along the motion keeps the heading, to the
    # last bits of each hopper's own rounding, so its next state would sit on a grid node)
    two = hl.preset("kangaroo", D=0.0, stance_gravity=True, liftoff="each")
    one = hl.preset("slip3d", k=11.5, stance_gravity=True)
    e = 0.5 + two.g * math.sin(two.beta2)
    a, b = apex_viability(two, e, **grids), apex_viability(one, e, **grids)
    assert np.array_equal(a.falls, b.falls) and np.array_equal(a.viable, b.viable)
    ok = ~a.falls
    assert np.allclose(a.next_state[ok], b.next_state[ok], atol=1e-11, rtol=0)
    assert np.allclose(a.next_heading[ok], b.next_heading[ok], atol=1e-11, rtol=0)
    assert ok.sum() > 100
