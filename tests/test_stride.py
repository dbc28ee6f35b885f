"""The compiled stride map against independent routes: the Appendix map (analytic), scipy's
solve_ivp (``hopperlab.reference``), closed-form quadratures of the gravity-free stance,
energy conservation and the mirror symmetry x → −x. Plus failures and bad input."""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import hopperlab as hl
from hopperlab.kernels.appendix import appendix_map, sweep_angle
from hopperlab.reference import stride_scipy
from conftest import deflated_turning_quartic

BETA2 = 2 * np.pi / 5
MODELS = Path(__file__).parent.parent / "examples" / "models"
PERTURBATIONS = [(0.0, 0.0), (0.02, 0.03), (-0.05, -0.02), (0.1, 0.05), (-0.03, 0.08)]


# ---------------------------------------------------------------- the Appendix route (analytic)

@pytest.mark.parametrize("dx", PERTURBATIONS)
@pytest.mark.parametrize("branch", [0, 1])
def test_slip3d_matches_appendix_map(models, slip_fixed_points, branch, dx):
    # route: the Appendix map P_a (eqs. 14–19, exact flight), exact for gravity-free stance
    P = hl.StrideMap(models["slip3d"])
    x = np.array([0.0, slip_fixed_points[branch]]) + dx
    assert np.max(np.abs(P(x) - appendix_map(x, 10.0))) <= 1e-10


@pytest.mark.parametrize("k,states", [(6.0, [(0.03, 0.06), (-0.04, 0.6), (0.05, 1.0)]),
                                      (14.0, [(0.03, 0.2), (-0.1, 0.5), (0.05, 1.0)])])
def test_slip3d_matches_appendix_map_other_k(k, states):
    # route: the Appendix map at g = 0.3 (k = 14 is above the fold: no fixed point, off-gait states)
    P = hl.StrideMap(hl.preset("slip3d", k=k, g=0.3))
    for x in states:
        x = np.array(x)
        assert np.max(np.abs(P(x) - appendix_map(x, k, g=0.3))) <= 1e-10


def _appendix_liftoff_height(x, k, beta2=BETA2):
    """z at liftoff of the gravity-free 3D-SLIP stance, from the paper's formulas (eqs. 14, 16,
    17, β1 = 0, n_xy with exponent +1/2): z_LO = sin(β + Δψ(θ, k)) cos φ2."""
    d1, d2 = x
    sb, cb, sd, cd = np.sin(beta2), np.cos(beta2), np.sin(d2), np.cos(d2)
    theta = np.arccos(cd * cb * np.cos(d1) + sb * sd)
    beta = np.arccos((sb * cb * cd * np.cos(d1) - cb**2 * sd)
                     / np.sqrt(sb**2 * cd**2 - 2 * sb * cb * sd * cd * np.cos(d1) + cb**2 * sd**2))
    nx = np.sin(beta2) * np.cos(d2) * np.cos(d1) - np.cos(beta2) * np.sin(d2)
    ny = np.sin(beta2) * np.cos(d2) * np.sin(d1)
    nz = np.cos(beta2) * np.cos(d2) * np.sin(d1)
    phi2 = -np.arctan(nz / np.hypot(nx, ny))
    return np.sin(beta + sweep_angle(theta, k)) * np.cos(phi2)


@pytest.mark.parametrize("v", [0.9, 1.0, 1.15])
@pytest.mark.parametrize("x", [(0.03, 0.2), (-0.06, 0.7), (0.1, 0.45)])
def test_full_map_at_any_speed_is_the_appendix_map_rescaled(v, x):
    """Gravity-free stance at speed v is the unit-speed stance of k/v² (time scaled by v), and
    the flight is that of g/v²: (δ1', δ2') = P_a(δ1, δ2; k/v², g/v²). The next speed follows
    from energy: the spring is at rest at liftoff, so v'² = v² + 2g(z_LO − sin β2)."""
    m = hl.preset("slip3d")
    out = hl.StrideMap(m)(np.array([v, *x]))
    k_v, g_v = m.k / v**2, m.g / v**2
    # route: Appendix map + energy conservation in flight
    assert np.max(np.abs(out[1:] - appendix_map(x, k_v, g=g_v))) <= 1e-10
    v_next = np.sqrt(v**2 + 2 * m.g * (_appendix_liftoff_height(x, k_v) - np.sin(BETA2)))
    assert out[0] == pytest.approx(v_next, abs=1e-10)


# ---------------------------------------------------------------- the scipy route

@pytest.mark.parametrize("name", ["kangaroo", "rhex"])
@pytest.mark.parametrize("x", [(0.03, 0.25), (-0.05, 0.7), (0.08, 0.45)])
def test_reduced_and_full_maps_match_solve_ivp(models, name, x):
    """Each map on its own against the scipy route: the reduced map (eq. 9, v = 1) and the full
    map (eq. 8) at v = 1 and v ≠ 1."""
    m = models[name]
    P = hl.StrideMap(m)
    # route: hopperlab.reference (solve_ivp DOP853 with events, rtol = atol = 1e-13)
    ref, _, _ = stride_scipy(m, x, rtol=1e-13, atol=1e-13)
    assert np.max(np.abs(P(np.array(x)) - ref)) <= 1e-9
    for v in (1.0, 1.1):
        ref, t_lo, _ = stride_scipy(m, [v, *x], rtol=1e-13, atol=1e-13)
        s = P.evaluate(np.array([v, *x]))
        assert np.max(np.abs(s.x_next - ref)) <= 1e-9
        assert s.stance_time == pytest.approx(t_lo, abs=1e-9)


# ---------------------------------------------------------------- conservation

@pytest.mark.parametrize("v", [0.85, 1.0, 1.2])
@pytest.mark.parametrize("name,rule", [("slip3d", "first"), ("kangaroo", "each")])
def test_full_map_keeps_the_speed_with_gravity_in_stance(name, rule, v):
    """With gravity in stance and passive legs that leave one by one at zero force, nothing is
    stored at liftoff and touchdown heights are equal: energy conservation gives v' = v."""
    m = hl.preset(name, stance_gravity=True).with_(liftoff=rule)
    P = hl.StrideMap(m)
    for x in ([0.05, 0.7], [-0.08, 0.9]):
        # route: energy conservation
        assert P(np.array([v, *x]))[0] == pytest.approx(v, abs=1e-10)


def _stance_time_by_quad(x, k, beta2=BETA2):
    """Gravity-free 3D-SLIP stance time from energy and angular momentum: with h = sin θ,
    ζ̇² = 1 − k(1−ζ)² − h²/ζ² = Q(ζ)/ζ², so T = 2 ∫_{ζ_b}^1 ζ dζ / √Q(ζ). The square-root
    singularity at ζ_b is quad's 'alg' weight; Q is deflated at ζ_b by numpy's polydiv."""
    d1, d2 = x
    cos_t = np.cos(d2) * np.cos(beta2) * np.cos(d1) + np.sin(beta2) * np.sin(d2)
    zb, R = deflated_turning_quartic(k, 1.0 - cos_t**2)
    val, _ = quad(lambda z: z / np.sqrt(np.polyval(R, z)), zb, 1.0, weight="alg",
                  wvar=(-0.5, 0.0), epsabs=1e-14, epsrel=1e-14)
    return 2 * val


@pytest.mark.parametrize("x", [(0.0, 0.17051324326724804), (0.04, 0.3), (-0.1, 0.75)])
def test_gravity_free_stance_time_and_liftoff(models, x):
    s = hl.StrideMap(models["slip3d"]).evaluate(np.array(x))
    # route: quadrature of energy and angular momentum conservation
    assert s.stance_time == pytest.approx(_stance_time_by_quad(x, 10.0), abs=1e-10)
    # a passive single leg lifts off at its rest length, with the touchdown speed (energy)
    assert np.linalg.norm(s.liftoff_state[:3]) == pytest.approx(1.0, abs=1e-11)
    assert np.linalg.norm(s.liftoff_state[3:]) == pytest.approx(1.0, abs=1e-11)


def test_sagittal_fixed_point_lifts_off_in_the_mirror_of_touchdown(models, slip_fixed_points):
    """At the Appendix's sagittal fixed point the stance is symmetric about midstance (time
    reversal): r_LO = (0, cos β2, sin β2)."""
    for d in slip_fixed_points:
        s = hl.StrideMap(models["slip3d"]).evaluate(np.array([0.0, d]))
        assert np.allclose(s.liftoff_state[:3], [0, np.cos(BETA2), np.sin(BETA2)], rtol=0,
                           atol=1e-11)
        assert s.leg == 0


# ---------------------------------------------------------------- symmetry x → −x

def _mirror(x):
    y = np.array(x, dtype=float)
    y[-2] = -y[-2]
    return y


MIRROR_MODELS = {
    "slip3d": lambda sg: hl.preset("slip3d", stance_gravity=sg),
    "kangaroo": lambda sg: hl.preset("kangaroo", stance_gravity=sg),
    "kangaroo each": lambda sg: hl.preset("kangaroo", stance_gravity=sg).with_(liftoff="each"),
    "rhex": lambda sg: hl.preset("rhex", stance_gravity=sg),
    "slip3d placed": lambda sg: hl.preset("slip3d", stance_gravity=sg, placement_gain=3.0),
    "quadruped": lambda sg: hl.load_model(MODELS / "quadruped.toml").with_(stance_gravity=sg),
}


@pytest.mark.parametrize("name", list(MIRROR_MODELS))
@pytest.mark.parametrize("stance_gravity", [False, True])
def test_mirror_symmetry(name, stance_gravity):
    """For a hopper invariant under x → −x, with M: δ1 → −δ1, P(M x) = M P(x): reduced and
    full map."""
    m = MIRROR_MODELS[name](stance_gravity)
    assert m.mirror_symmetric
    P = hl.StrideMap(m)
    for x in ([0.04, 0.6], [0.1, 0.9], [0.0, 0.7], [1.1, 0.05, 0.8], [0.9, -0.07, 0.75]):
        a, b = P(np.array(x)), P(_mirror(x))
        # route: symmetry
        assert np.max(np.abs(b - _mirror(a))) <= 1e-13


@pytest.mark.parametrize("name", list(MIRROR_MODELS))
def test_sagittal_strides_stay_exactly_sagittal(name):
    """A mirror-symmetric hopper started on the sagittal plane stays on it exactly (docs/conventions.md:
    sagittal gaits, and the continuation through out-of-plane crossings, rest on it): the
    mirror legs' forces cancel to the bit in every stage, and the δ1 row of the Jacobian
    vanishes off the diagonal to the bit. Route: symmetry (M x = x on the plane)."""
    m = MIRROR_MODELS[name](False)
    P = hl.StrideMap(m)
    for x in ([0.0, 0.6], [0.0, 0.7], [1.05, 0.0, 0.75]):
        s = P.evaluate(np.array(x), jacobian=True)
        i1 = len(x) - 2
        assert s.x_next[i1] == 0.0 and s.liftoff_state[0] == 0.0 and s.liftoff_state[3] == 0.0
        for piece in s.pieces:
            row = np.delete(piece.jacobian[i1], i1)
            assert np.all(np.abs(row) <= 1e-14 * np.max(np.abs(piece.jacobian)))


def test_mirror_image_of_the_roach():
    """The roach's tripod is not mirror symmetric, but its mirror image (feet x → −x, the same
    rest-length laws: they retrace a sagittal gait) is a hopper too, and
    P_mirror(M x) = M P(x)."""
    roach = hl.preset("roach")
    legs = tuple(hl.Leg((-leg.foot[0], leg.foot[1], 0.0), leg.stiffness, leg.rest_length)
                 for leg in roach.legs)
    mirror = roach.with_(legs=legs)
    assert not roach.mirror_symmetric and mirror != roach
    P, Pm = hl.StrideMap(roach), hl.StrideMap(mirror)
    for x in ([1.0, 0.03, 0.72], [0.97, -0.02, 0.76], [1.02, 0.01, 0.74]):
        # route: symmetry
        assert np.max(np.abs(Pm(_mirror(x)) - _mirror(P(np.array(x))))) <= 1e-12
        # and the asymmetry is real: the roach itself does not commute with M
        assert np.max(np.abs(P(_mirror(x)) - _mirror(P(np.array(x))))) > 1e-6


# ---------------------------------------------------------------- failures and bad input

def test_failures_name_their_reason():
    P = hl.StrideMap(hl.preset("slip3d", k=1.0, stance_gravity=True, g=2.0))
    with pytest.raises(hl.StrideFailure) as e:
        P(np.array([0.0, 1.2]))
    assert e.value.reason == "ground" and "ground" in str(e.value)
    # a stance longer than the cap: a leg that never unloads in time
    with pytest.raises(hl.StrideFailure) as e:
        hl.StrideMap(hl.preset("slip3d", k=0.05), time_cap=0.5)(np.array([0.0, 0.3]))
    assert e.value.reason == "time_cap"
    # leaving at an angle that cannot bring the mass back to touchdown height
    with pytest.raises(hl.StrideFailure) as e:
        hl.StrideMap(hl.preset("slip3d", g=0.0))(np.array([0.0, 0.05]))
    assert e.value.reason == "no_touchdown"
    # kangaroo moving sideways away from a foot: that leg extends at touchdown
    with pytest.raises(hl.StrideFailure) as e:
        hl.StrideMap(hl.preset("kangaroo"))(np.array([1.2, 0.2]))
    assert e.value.reason == "no_load"


@pytest.mark.parametrize("bad", [[np.nan, 0.2], [0.0, 2.0], [0.1], [-1.0, 0.0, 0.2]])
def test_bad_states_are_rejected(models, bad):
    with pytest.raises(ValueError):
        hl.StrideMap(models["slip3d"])(np.array(bad))


# ---------------------------------------------------------------- the stance trajectory

@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex"])
def test_stance_trajectory_matches_solve_ivp(models, name):
    m = models[name]
    P = hl.StrideMap(m)
    x = np.array([0.03, 0.4])
    s = P.evaluate(x)
    t = np.linspace(0, s.stance_time, 9)
    y = P.stance_trajectory(x, t)
    # route: solve_ivp's DOP853 dense output from the same touchdown state (eqs. 2, 6, 7, 13)
    r0 = np.array([0.0, -np.cos(BETA2), np.sin(BETA2)])
    u0 = np.array([-np.cos(x[1]) * np.sin(x[0]), np.cos(x[1]) * np.cos(x[0]), -np.sin(x[1])])
    feet = np.array([leg.foot for leg in m.legs])
    kleg = m.k * np.array([leg.stiffness for leg in m.legs])
    rest = np.linalg.norm(r0 - feet, axis=1)

    def rhs(_, z):
        q = z[:3] - feet
        zeta = np.linalg.norm(q, axis=1)
        a = ((kleg * (rest / zeta - 1))[:, None] * q).sum(0) - [m.kappa_h * z[0], 0, 0]
        return np.concatenate([z[3:], a])

    ref = solve_ivp(rhs, (0, s.stance_time), np.concatenate([r0, u0]), method="DOP853",
                    t_eval=t, rtol=1e-13, atol=1e-13)
    assert np.max(np.abs(y - ref.y.T)) <= 1e-9
    # gravity-free stance: |ṙ|²/2 + springs (+ hip spring) is conserved along it
    q = y[:, None, :3] - feet[None]
    zeta = np.linalg.norm(q, axis=2)
    e = (0.5 * np.sum(y[:, 3:] ** 2, 1) + 0.5 * (kleg * (zeta - rest) ** 2).sum(1)
         + 0.5 * m.kappa_h * y[:, 0] ** 2)
    assert np.max(np.abs(e - 0.5)) < 1e-11


def test_hoppers_that_differ_in_parameters_alone_share_one_record():
    # the record holds the legs and rules; k, g, β1, β2, κ_h and the gain are the parameter
    # vector, with the next ground's height (level: 0). Route: a record made for the hopper alone (the cache emptied) gives the same
    # strides, bit for bit
    from hopperlab.kernels import stride as ks

    a = hl.preset("kangaroo", k=10.0)
    b = a.with_(k=12.0, beta2=1.2)
    other = hl.preset("kangaroo", D=0.5)
    ca, cb = ks.compile_model(a), ks.compile_model(b)
    assert ca.record is cb.record and ks.compile_model(other).record is not ca.record
    assert cb.par.tolist() == [12.0, b.g, b.beta1, 1.2, b.kappa_h, b.placement_gain, 0.0]  # h
    x = np.array([0.01, 0.3])
    shared = hl.StrideMap(b).jacobian(x)
    ks._RECORDS.clear(), ks._COMPILED.clear()
    alone = hl.StrideMap(b.with_(k=12.0)).jacobian(x)
    assert np.array_equal(shared[0], alone[0]) and np.array_equal(shared[1], alone[1])
