"""Simulation, perturbations, foot-placement control, pictures — each number against a route
that does not go through the simulation: scipy's solve_ivp (``hopperlab.reference``),
conservation laws, eq. (20), and finite differences of the scipy route."""

import json

import numpy as np
import pytest
from scipy.optimize import brentq

import hopperlab as hl
from hopperlab.kernels.appendix import eigenvalues_eq20, sagittal_fixed_points
from hopperlab.cli.main import main
from hopperlab.reference import stride_scipy

TIGHT = dict(rtol=1e-13, atol=1e-13)
BETA2 = 2 * np.pi / 5
SLIP_LOWER, SLIP_UPPER = sagittal_fixed_points(10.0)  # the Appendix's sagittal gaits at k = 10

# docs/conventions.md: 3D-SLIP at k = 10 with lateral foot placement is stable on its lower
# gait for 1.0147156 < G < 18.1372898 — checked below by brentq on the scipy route's eigenvalue
DOCS_GAIN_WINDOW = (1.0147156, 18.1372898)


def _scipy_orbit(model, x0, strides):
    xs = [np.asarray(x0, dtype=float)]
    for _ in range(strides):
        xs.append(stride_scipy(model, xs[-1], **TIGHT)[0])
    return np.array(xs)


def _richardson(f, x, h):
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


def _scipy_jacobian(model, x, h=1e-4, one_sided_delta1=False):
    """The stride map's Jacobian by differences of the scipy route: fourth-order central
    columns; with ``one_sided_delta1`` the δ1 column by a second-order one-sided difference
    towards δ1 > 0 (one smooth piece of a map that is only piecewise smooth at δ1 = 0)."""
    x = np.asarray(x, dtype=float)
    f = lambda y: stride_scipy(model, y, **TIGHT)[0]
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = 1.0
        if one_sided_delta1 and j == x.size - 2:
            cols.append((-3 * f(x) + 4 * f(x + h * e) - f(x + 2 * h * e)) / (2 * h))
        else:
            cols.append(_richardson(lambda t: f(x + t * e), 0.0, h))
    return np.array(cols).T


# ---------------------------------------------------------------- the trajectory

@pytest.mark.parametrize("x0", [[0.01, 0.18], [1.0, 0.01, 0.18], [1.05, -0.02, 0.2]])
def test_simulated_touchdowns_match_solve_ivp(x0):
    m = hl.preset("kangaroo")
    sim = hl.simulate(m, x0, strides=6)
    # route: hopperlab.reference, iterated stride by stride (reduced map for (δ1, δ2))
    assert np.max(np.abs(sim.touchdowns - _scipy_orbit(m, x0, 6))) <= 1e-9
    assert sim.failure is None and len(sim.events) == 12


def _switches(sim):
    """Sample indices (last stance sample, first flight sample) and (last flight sample, first
    stance sample of the next stride)."""
    s = sim.stance.astype(int)
    lo = np.nonzero(np.diff(s) == -1)[0]
    td = np.nonzero(np.diff(s) == 1)[0]
    return lo, td


@pytest.mark.parametrize("stance_gravity,rule", [(False, "first"), (True, "each")])
def test_path_is_continuous_and_conserves_energy(stance_gravity, rule):
    """The full-physics path of the kangaroo, at the switches and along each phase:

    - liftoff: the flight starts from the stance's last state (ballistic extrapolation);
    - touchdown: position and velocity continuous, at height sin β2 over the ground, the
      virtual leg of length 1 (eq. 6), the speed equal to the next touchdown state's v;
    - energy: flight conserves |ṙ|²/2 + g z; stance conserves |ṙ|²/2 + springs (+ g z with
      gravity in stance); with gravity in stance and legs leaving one by one at zero force,
      the total is conserved over the whole run."""
    m = hl.preset("kangaroo", stance_gravity=stance_gravity).with_(liftoff=rule)
    g = m.g
    # near the lower gait (gravity-free stance) or the only one, δ2 = 0.8388 (gravity in stance)
    x0 = [1.0, 0.03, 0.2] if not stance_gravity else [1.0, 0.002, 0.8398]
    sim = hl.simulate(m, x0, 5)
    assert sim.failure is None
    lo, td = _switches(sim)
    assert len(lo) == 5 and len(td) == 4
    r, u, t = sim.position, sim.velocity, sim.t
    for i in lo:
        dt = t[i + 1] - t[i]
        # route: ballistic flight (eq. 3) from the stance's last sample
        r_pred = r[i] + u[i] * dt - [0, 0, 0.5 * g * dt**2]
        assert np.max(np.abs(r[i + 1] - r_pred)) <= 1e-9
        assert np.max(np.abs(u[i + 1] - (u[i] - [0, 0, g * dt]))) <= 1e-9
    for n, i in enumerate(td, start=1):
        assert t[i + 1] - t[i] <= 1e-12
        assert np.max(np.abs(r[i + 1] - r[i])) <= 1e-9 and np.max(np.abs(u[i + 1] - u[i])) <= 1e-9
        virtual_foot = sim.feet[n].mean(axis=0)
        assert abs(r[i + 1][2] - np.sin(BETA2)) <= 1e-9 and np.max(np.abs(sim.feet[n][:, 2])) <= 1e-12
        assert np.linalg.norm(r[i + 1] - virtual_foot) == pytest.approx(1.0, abs=1e-9)
        assert np.linalg.norm(u[i + 1]) == pytest.approx(sim.touchdowns[n][0], abs=1e-9)
    # energy along the path: springs from the sampled leg forces, E_i = |F_i|² / (2 k_i)
    kleg = m.k * np.array([leg.stiffness for leg in m.legs])
    springs = (np.sum(sim.leg_forces**2, axis=2) / (2 * kleg)).sum(axis=1)
    kinetic = 0.5 * np.sum(u**2, axis=1)
    flight = kinetic + g * r[:, 2]
    stance = kinetic + springs + (g * r[:, 2] if stance_gravity else 0.0)
    for n in range(5):
        f = (sim.stride == n) & ~sim.stance
        s = (sim.stride == n) & sim.stance
        # route: energy conservation in each phase
        assert np.ptp(flight[f]) <= 1e-10 and np.ptp(stance[s]) <= 1e-10
    if stance_gravity and rule == "each":
        assert np.ptp(np.where(sim.stance, stance, flight)) <= 1e-10
        assert np.max(np.abs(sim.touchdowns[:, 0] - 1.0)) <= 1e-10


# ---------------------------------------------------------------- contraction per stride

@pytest.fixture(scope="module")
def rhex_rho():
    """RHex's spectral radius at its lower gait (k = 10) by the scipy route: its sagittal gait
    is 3D-SLIP's (three coincident legs of k/3, hip spring idle at x = 0), the Jacobian by
    fourth-order differences of solve_ivp."""
    J = _scipy_jacobian(hl.preset("rhex"), [0.0, SLIP_LOWER])
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def test_rhex_spectral_radius_matches_the_scipy_route(rhex_rho):
    gait = hl.find_gait(hl.preset("rhex"), branch="lower")
    assert gait.smooth
    # route: scipy finite differences (rhex_rho ≈ 0.366711, the out-of-plane eigenvalue)
    assert gait.spectral_radius == pytest.approx(rhex_rho, abs=1e-8)


@pytest.mark.parametrize("kick,strides", [([1e-3, 5e-4], 20), ([1e-3, 0.0], 100)])
def test_rhex_contraction_matches_the_spectral_radius(rhex_rho, kick, strides):
    """A smooth (one-piece) gait contracts by ρ per stride. Over 100 strides the distance
    reaches round-off after ~20; only the strides above it are measured."""
    gait = hl.find_gait(hl.preset("rhex"), branch="lower")
    r = hl.perturbation_response(gait, kick, strides=strides)
    assert r.simulation.failure is None
    if strides == 100:
        assert r.distance[-1] <= 1e-9 * r.distance[0]  # round-off at the end
    # route: scipy finite differences
    assert abs(r.contraction - rhex_rho) <= 1e-3


def test_slip3d_drifts_out_of_plane_at_the_eq20_rate():
    gait = hl.find_gait(hl.preset("slip3d"), branch="lower")
    lam1, _ = eigenvalues_eq20(SLIP_LOWER, 10.0)
    # route: eq. (20) (λ1 = sin(β+δ)/sin(β−δ) ≈ 1.1185 in the eq. (7) convention)
    assert gait.spectral_radius == pytest.approx(lam1, abs=1e-8)
    r = hl.perturbation_response(gait, [1e-4, 0.0], strides=15)
    d1 = np.abs(r.simulation.touchdowns[:, 0])
    assert np.all(np.diff(d1) > 0) and d1[-1] > 5 * d1[0]  # 1.1185^15 ≈ 5.4
    assert abs(r.contraction - lam1) <= 1e-3


def test_kangaroo_contraction_matches_its_pieces():
    """The kangaroo's two pieces (either leg lifts first) are mirror images with the same
    eigenvalues; a δ1 > 0 kick stays on one of them, so the rate is that piece's ρ."""
    gait = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    # route: scipy differences, δ1 one-sided (towards the kick), δ2 central along δ1 = 0
    J = _scipy_jacobian(gait.model, gait.x, h=1e-5, one_sided_delta1=True)
    rho = float(np.max(np.abs(np.linalg.eigvals(J))))
    assert gait.spectral_radius == pytest.approx(rho, abs=1e-6)
    r = hl.perturbation_response(gait, [1e-3, 5e-4], strides=20)
    assert abs(r.contraction - rho) <= 1e-3


def test_roach_contraction_is_near_its_spectral_radius():
    """Six pieces (each leg first, before or after its law ends, ρ 0.70–0.73): a kicked orbit
    visits several, so the measured rate is a mixture, not one piece's ρ. Regression: 0.7232
    against the worst piece's 0.7301 (docs/hoppers.md)."""
    gait = hl.find_gait(hl.preset("roach"))
    r = hl.perturbation_response(gait, [0.0, 1e-3, 5e-4], strides=20)
    assert r.simulation.failure is None and r.distance[-1] < r.distance[0]
    assert abs(r.contraction / gait.spectral_radius - 1) < 0.02


def test_contraction_is_not_measurable_without_a_perturbation():
    gait = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    r = hl.perturbation_response(gait, [0.0, 0.0], strides=20)
    assert r.distance[0] == 0 and np.isnan(r.contraction)  # not round-off's 1.0987
    with pytest.raises(ValueError):
        hl.perturbation_response(gait, [1e-3, 0.0], strides=5, tail=0)


def test_contraction_window_on_known_sequences():
    """measured_contraction on sequences with a known ratio: geometric decay that reaches a
    round-off floor (only strides above 1e-9 d_0 count), growth, a window shorter than tail."""
    from hopperlab.analysis.perturb import measured_contraction
    n = np.arange(101)
    decay = np.maximum(1e-3 * 0.37**n, 3e-16)  # below 1e-9 d_0 from stride 21, a floor from 29
    # route: the closed-form ratio of the sequence
    assert measured_contraction(decay, 10) == pytest.approx(0.37, rel=1e-12)
    assert measured_contraction(np.where(n < 30, decay, 1e-12 * (1.5 ** (n - 30))), 10) == \
        pytest.approx(0.37, rel=1e-12)  # round-off growing again later is not measured
    assert measured_contraction(2e-4 * 1.1**n[:16], 10) == pytest.approx(1.1, rel=1e-12)
    assert measured_contraction(2e-4 * 1.1**n[:4], 10) == pytest.approx(1.1, rel=1e-12)
    assert measured_contraction([1e-3, 3.7e-4], 1) == pytest.approx(0.37, rel=1e-12)
    assert np.isnan(measured_contraction(np.zeros(20), 10))
    assert np.isnan(measured_contraction([1e-3, 1e-16, 1e-16], 10))  # round-off after one stride
    assert np.isnan(measured_contraction([1e-3], 10))
    for bad in (0, -1, 2.5):
        with pytest.raises(ValueError):
            measured_contraction(decay, bad)


# ---------------------------------------------------------------- lateral foot placement

def _out_of_plane_scipy(gain):
    """∂δ1'/∂δ1 of 3D-SLIP with placement gain G at the sagittal gait (which placement does not
    move: β1 = 0 at δ1 = 0), by a fourth-order difference of the scipy route (h = 1e-4; a
    plain central difference at 1e-5 is 6e-8 off at G = 18, where the map's cubic term in δ1
    grows like G³)."""
    m = hl.preset("slip3d", placement_gain=gain)
    return _richardson(lambda t: stride_scipy(m, [t, SLIP_LOWER], **TIGHT)[0][0], 0.0, 1e-4)


@pytest.fixture(scope="module")
def gain_window():
    # route: brentq on the scipy-route eigenvalue crossing +1 and −1
    lo = brentq(lambda G: _out_of_plane_scipy(G) - 1.0, 0.5, 2.0, xtol=1e-11)
    hi = brentq(lambda G: _out_of_plane_scipy(G) + 1.0, 15.0, 20.0, xtol=1e-11)
    return lo, hi


def test_gain_window_of_the_readme(gain_window):
    # route: scipy finite differences + brentq (1.0147156032, 18.1372897703 here)
    assert gain_window[0] == pytest.approx(DOCS_GAIN_WINDOW[0], abs=1e-7)
    assert gain_window[1] == pytest.approx(DOCS_GAIN_WINDOW[1], abs=1e-7)


def test_gain_window_ends_are_unit_circle_crossings(gain_window):
    for gain, lam in zip(gain_window, (1.0, -1.0)):
        gait = hl.find_gait(hl.preset("slip3d", placement_gain=gain), branch="lower")
        assert abs(gait.out_of_plane - lam) < 1e-8
        # placement moves only the out-of-plane eigenvalue: the in-plane one is eq. (20)'s
        assert gait.in_plane[0] == pytest.approx(eigenvalues_eq20(SLIP_LOWER, 10.0)[1], abs=1e-8)
    upper = hl.find_gait(hl.preset("slip3d", placement_gain=3.0), branch="upper")
    assert abs(upper.out_of_plane) < 1 and not upper.stable
    assert upper.in_plane[0] == pytest.approx(eigenvalues_eq20(SLIP_UPPER, 10.0)[1], abs=1e-8)


@pytest.mark.parametrize("gain", [0.5, 1.5, 10.0, 20.0])
def test_controlled_slip3d_inside_and_outside_the_gain_window(gain_window, gain):
    stable = gain_window[0] < gain < gain_window[1]
    m = hl.preset("slip3d", placement_gain=gain)
    gait = hl.find_gait(m, branch="lower")
    assert gait.stable == stable
    sim = hl.simulate(m, gait.x + [1e-4, 0.0], strides=25)
    d = np.abs(sim.touchdowns[:, 0])
    assert (d[-1] < d[0]) == stable


# ---------------------------------------------------------------- forces

def test_forces_roach_push_against_each_other_rhex_in_unison():
    roach = hl.simulate(hl.preset("roach"), [1.0, 0.0, hl.preset("roach").design_delta2], 1)
    mid = np.nonzero(roach.stance)[0][len(np.nonzero(roach.stance)[0]) // 2]
    fx = roach.leg_forces[mid, :, 0]
    assert fx.max() > 0.2 and fx.min() < -0.2 and abs(fx.sum()) < 1e-9
    rhex = hl.simulate(hl.preset("rhex"), [0.0, SLIP_LOWER], 1)
    F = rhex.leg_forces[rhex.stance]
    assert np.allclose(F[:, 0], F[:, 1]) and np.allclose(F[:, 1], F[:, 2])
    # route: the roach's design law (eqs. 10–12): its net force is the 3D-SLIP force
    # k (1/|r| − 1) r along the same path
    net = roach.net_force[roach.stance]
    r = roach.position[roach.stance] - roach.feet[0].mean(axis=0)
    slip = 10.0 * (1 / np.linalg.norm(r, axis=1) - 1)[:, None] * r
    assert np.max(np.abs(net - slip)) < 1e-8


# ---------------------------------------------------------------- failures, basin, command line

@pytest.mark.filterwarnings("ignore:invalid value encountered in sqrt:RuntimeWarning")
def test_failures_stop_the_simulation_with_reason_and_stride():
    m = hl.preset("slip3d")
    gait = hl.find_gait(m, branch="upper")
    sim = hl.simulate(m, gait.x + [0.05, 0.0], strides=40)
    assert sim.failure is not None
    reason, stride, message = sim.failure
    assert reason in hl.BATCH_REASONS.values() and 0 < stride < 40 and "failed" in message
    assert len(sim.touchdowns) == stride + 1
    # the scipy route agrees: the orbit up to the failure, then a liftoff from which the
    # ballistic flight never comes back down to touchdown height (ż² + 2g(z − sin β2) < 0)
    assert reason == "no_touchdown"
    assert np.max(np.abs(sim.touchdowns - _scipy_orbit(m, sim.touchdowns[0], stride))) <= 1e-8
    _, _, y_lo = stride_scipy(m, sim.touchdowns[-1], **TIGHT)
    assert y_lo[5] ** 2 + 2 * m.g * (y_lo[2] - np.sin(BETA2)) < 0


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
    td = np.array([[t["delta1"], t["delta2"]] for t in obj["touchdowns"]])
    assert td[0, 0] == pytest.approx(0.01, abs=1e-15)
    # route: hopperlab.reference iterated from the JSON's first (perturbed) touchdown
    assert np.max(np.abs(td - _scipy_orbit(hl.preset("kangaroo"), td[0], 5))) <= 1e-9
    assert all(t["v"] == 1.0 for t in obj["touchdowns"])  # the reduced map: v = 1 (eq. 9)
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


def test_path_pictures_keep_equal_data_aspect_and_few_ticks():
    """A leg looks as long lying as standing: the 3D box has the proportions of the axes'
    data spans; the short lateral side, foreshortened, carries one tick label (two ran
    together in Figure 3(a); the equal aspect gives its scale from the long sides)."""
    import matplotlib.pyplot as plt

    from hopperlab.plots.pictures import frame_3d

    g = hl.find_gait(hl.preset("kangaroo"), branch="lower")
    sim = hl.simulate(g.model, g.x, strides=5)
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    frame_3d(ax, np.vstack([sim.position, sim.feet.reshape(-1, 3)]))
    spans = np.array([np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())])
    box = np.asarray(ax.get_box_aspect())
    assert np.allclose(box / box[1], spans / spans[1], rtol=1e-9)
    [tick] = ax.get_xticks()
    assert ax.get_xlim()[0] < tick < ax.get_xlim()[1] and len(ax.get_zticks()) <= 5
    lo, hi = sim.feet[..., 0].min(), sim.feet[..., 0].max()
    assert ax.get_xlim()[0] < lo and hi < ax.get_xlim()[1]  # both feet of the splay in view
    plt.close(fig)


def test_plot_sets_carry_a_manifest_and_never_mix_with_an_earlier_set(tmp_path, capsys):
    """Two simulate --plot runs into one directory: a kangaroo with a stance (trajectory and
    forces drawn) and then a 3D-SLIP kicked so hard that its first stride fails (no
    trajectory): the second set's manifest lists exactly the files beside it, with their
    SHA-256 (route: hashlib on the files as read back), and the first set's trajectory is
    gone. An animation that cannot be made is said so, never reported as written."""
    import hashlib
    import json

    from hopperlab.cli.main import main
    where = tmp_path / "p"
    assert main(["simulate", "kangaroo", "--k", "10", "--strides", "2", "--plot", str(where),
                 "--quiet"]) == 0
    assert (where / "trajectory.png").exists()
    gif = tmp_path / "a.gif"
    assert main(["simulate", "slip3d", "--k", "10", "--strides", "2", "--perturb",
                 "delta2=1.4", "--plot", str(where), "--animate", str(gif)]) == 0
    files = json.loads((where / "manifest.json").read_text())["files"]
    beside = {p.name for p in where.iterdir() if not p.name.startswith(".")} - {"manifest.json"}
    assert set(files) == beside and "trajectory.png" not in beside
    for name, digest in files.items():
        assert hashlib.sha256((where / name).read_bytes()).hexdigest() == digest
    assert not gif.exists() and "no animation" in capsys.readouterr().err
