"""Property-based tests (hypothesis): random hoppers and states, each property checked
against an independent fact (physics, symmetry, dimensional analysis, a second route, a file
format's round trip, the command line's contract), never against the code's own output.

Random models (``models()``): 1–6 legs, feet (x, y) in [−0.5, 0.5]², z = 0, stiffness shares
in [0.05, 1], passive or prescribed rest lengths (Chebyshev c0 in [0.95, 1.25], up to three
higher coefficients in ±0.08, duration in [0.1, 1.5]), κ_h in [0, 20], placement gain 0 or in
[−3, 3], k in [1, 50], g in [0, 1], β2 in [0.8, 1.45], β1 in [−0.3, 0.3], stance gravity on /
off, liftoff "first" / "each"; half of them "runners" (k·Σ shares in [5, 30], g in [0.2, 0.6],
β2 in [1.1, 1.4]) so that most strides complete. Touchdown states: δ1 in [−0.5, 0.5], δ2 in
[0.01, 1.2], v in [0.5, 2] (full map), or near gaits.

Each test, its example count, and what it checks ([FOUND A BUG]: see the end):

 1. test_stride_map_total (400): P(x) is finite (v′ > 0, δ2′ in (−π/2, π/2), δ1′ in [−π, π])
    or raises StrideFailure with a reason of _status.REASONS; with jacobian=True, finite
    pieces; never another exception, never NaN.
 2. test_stride_batch_matches_single_calls (300): stride_batch(jacobian=True), with and
    without per-element params: codes of REASONS, finite where 0, NaN elsewhere, equal to
    single StrideMap calls element by element.
 3. test_mirror_symmetry (600): feet x → −x and β1 → −β1 map (v, δ1, δ2) → (v′, δ1′, δ2′)
    to (v′, −δ1′, δ2′) from (v, −δ1, δ2), to 1e-9; failures alike.
 4. test_speed_conserved_reduced_equals_full (300): stance gravity, passive legs, κ_h = 0,
    "each" or a single leg: v′ = v (1e-9) and P(1, δ1, δ2) = (1, P(δ1, δ2)).
 5. test_speed_scaling (400): dimensional analysis: P(v, δ1, δ2) = (v·v″, δ1″, δ2″), the
    stride at speed 1 of the model with k/v², g/v², κ_h/v², gain·v, durations·v (1e-8).
 6. test_energy_bookkeeping (400): simulate(strides=1), passive legs: touchdown by eqs.
    (6)–(7); ½|ṙ|² + g_s z + Σ ½ k_i (ζ_i − l_i)² + ½ κ_h x² constant in stance (1e-8);
    ½|ṙ|² + g z constant in flight and equal to the stance energy less what the springs hold
    at liftoff; the next touchdown speed; leg forces k_i (l_i/ζ_i − 1) q_i.
 7. test_agrees_with_scipy_route (250): compiled stride = hopperlab.reference (solve_ivp)
    to 1e-8, legs on distinct feet.
 8. test_scipy_route_twin_legs (30): the scipy route with two identical legs equals it with
    one leg of twice the share. [FOUND A BUG in hopperlab.reference, fixed]
 9. test_independent_of_integrator_tolerance (500): rtol = atol = 1e-12 and 1e-10 give the
    same outcome and the same stride to 1e-6.
10. test_failure_reason_independent_of_tolerance (300): ... and the same failure reason.
    [FOUND A BUG: the ground was not checked within a step, fixed]
11. test_leg_beyond_rest_length_at_touchdown (100): a prescribed leg with l(0) < ζ(0) never
    gives a stance of zero length (P(x) = x), and the stride is independent of the
    tolerance. [FOUND A BUG: such a leg "lifted off" at t ≈ 0, fixed]
12. test_legs_are_a_set (600): a leg split into two on one foot, legs reordered: the same
    stride to 1e-9, or the same failure.
13. test_simulation_is_finite (200): every sample simulate() returns is finite.
    [FOUND A BUG: flight samples overflowed for tiny g; g ≥ 1e-9 now]
14. test_toml_round_trip (200): load_model(model_toml(m)) == m for random models with
    every field anywhere in its allowed range, names of plain unicode text.
15. test_toml_round_trip_any_name (200): the same with ANY name: quotes, backslashes,
    newlines, tabs, control characters (failed before model_toml wrote through tomli-w; the
    failing names are kept as explicit examples).
16. test_cli_exit_status (300): hopperlab.cli.main.main for gait / branch / simulate with random
    options: exit 0 or 2; on 2 one non-progress line on stderr and nothing on stdout; on 0 no
    error line and, with --json, one strict JSON document; never a traceback.

[FOUND A BUG]: a real bug this property found, pinned by an explicit @example (the minimal
case hypothesis found) and described in the test's docstring; each is fixed.

All with ``derandomize=True`` and no example database, so every run tests the same examples.
About 30 s on one core with warm kernel caches (more if the kernels recompile after a source
change).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, note, settings
from hypothesis import strategies as st

import hopperlab as hl
from hopperlab.model.model import MIN_G
from hopperlab.kernels.status import REASONS

FAIL_REASONS = set(REASONS.values()) - {"ok"}
HALF_PI = math.pi / 2


def _settings(n):
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------ strategies


def _f(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


@st.composite
def prescribed_laws(draw):
    """A rest-length law near 1 (so the legs load): c0 in [0.95, 1.25], up to three small
    higher coefficients, duration in [0.1, 1.5]."""
    c0 = draw(_f(0.95, 1.25))
    rest = draw(st.lists(_f(-0.08, 0.08), max_size=3))
    return hl.Prescribed((c0, *rest), draw(_f(0.1, 1.5)))


@st.composite
def legs(draw, prescribed=True):
    foot = (draw(_f(-0.5, 0.5)), draw(_f(-0.5, 0.5)), 0.0)
    law = draw(prescribed_laws()) if prescribed and draw(st.booleans()) else hl.Passive()
    return hl.Leg(foot, draw(_f(0.05, 1.0)), law)


@st.composite
def models(draw, prescribed=True, kappa_h=True, stance_gravity=None, liftoff=None,
           gain=True, max_legs=6, tiny_g=True):
    """A random valid hopper. Half the time a "runner": total leg stiffness k·Σ shares in
    [5, 30], g in [0.2, 0.6], β2 in [1.1, 1.4], so that most strides complete; otherwise
    anything in the ranges."""
    n = draw(st.integers(1, max_legs))
    allow_laws = prescribed and draw(st.booleans())
    legs_ = tuple(draw(legs(prescribed=allow_laws)) for _ in range(n))
    runner = draw(st.booleans())
    if runner:
        k = min(50.0, max(1.0, draw(_f(5.0, 30.0)) / sum(leg.stiffness for leg in legs_)))
        g, beta2 = draw(_f(0.2, 0.6)), draw(_f(1.1, 1.4))
    else:
        k = draw(_f(1.0, 50.0))
        g = draw(st.just(0.0) | (_f(MIN_G, 1.0) if tiny_g else _f(1e-3, 1.0)))
        beta2 = draw(_f(0.8, 1.45))
    return hl.Model(
        legs=legs_, k=k, g=g, beta2=beta2,
        beta1=draw(_f(-0.3, 0.3)),
        kappa_h=draw(st.just(0.0) | _f(0.0, 20.0)) if kappa_h else 0.0,
        placement_gain=draw(st.just(0.0) | _f(-3.0, 3.0)) if gain else 0.0,
        stance_gravity=draw(st.booleans()) if stance_gravity is None else stance_gravity,
        liftoff=draw(st.sampled_from(["first", "each"])) if liftoff is None else liftoff,
    )


def full_states():
    """(v, δ1, δ2): v in [0.5, 2], δ1 in [−0.5, 0.5], δ2 in [0.01, 1.2], or near gaits."""
    wide = st.tuples(_f(0.5, 2.0), _f(-0.5, 0.5), _f(0.01, 1.2))
    near = st.tuples(_f(0.8, 1.25), _f(-0.1, 0.1), _f(0.1, 0.8))
    return (wide | near).map(np.array)


def reduced_states():
    wide = st.tuples(_f(-0.5, 0.5), _f(0.01, 1.2))
    near = st.tuples(_f(-0.1, 0.1), _f(0.1, 0.8))
    return (wide | near).map(np.array)


def _outcome(P, x, **kw):
    """('ok', value) or ('fail', reason): any other exception propagates."""
    try:
        return "ok", P(x) if not kw else P.evaluate(x, **kw)
    except hl.StrideFailure as e:
        return "fail", e.reason


def _check_finite_state(y, full):
    assert np.all(np.isfinite(y)), y
    d2 = y[-1]
    assert -HALF_PI < d2 < HALF_PI, y
    assert -math.pi <= y[-2] <= math.pi, y  # δ1′ is an angle atan2 returns
    if full:
        assert y[0] > 0.0, y


# ------------------------------------------------------------------ 1. totality


@_settings(400)
@given(model=models(), xs=st.lists(full_states() | reduced_states(), min_size=1, max_size=3))
def test_stride_map_total(model, xs):
    P = hl.StrideMap(model)
    for x in xs:
        kind, value = _outcome(P, x)
        event(f"stride {value if kind == 'fail' else 'ok'}")
        if kind == "fail":
            assert value in FAIL_REASONS, value
            continue
        assert value.shape == x.shape
        _check_finite_state(value, x.size == 3)
        # with the Jacobian: finite pieces, or a failure with a reason (grazing is found only here)
        kind, s = _outcome(P, x, jacobian=True)
        if kind == "fail":
            assert s in FAIL_REASONS, s
            continue
        assert len(s.pieces) >= 1
        for p in s.pieces:
            assert np.all(np.isfinite(p.jacobian)), p
        assert np.isfinite(s.stance_time) and s.stance_time > 0
        assert s.flight_time >= 0  # (may overflow to inf when g is tiny: t_f ~ 1/g)
        assert np.all(np.isfinite(s.liftoff_state))


# ------------------------------------------------------------------ 2. batch = single calls

BATCH_PARAMS = {"k": _f(1.0, 50.0), "g": st.just(0.0) | _f(MIN_G, 1.0), "beta1": _f(-0.3, 0.3),
                "beta2": _f(0.8, 1.45), "kappa_h": _f(0.0, 20.0),
                "placement_gain": _f(-3.0, 3.0)}


@st.composite
def batches(draw):
    model = draw(models())
    n = draw(st.integers(1, 5))
    reduced = model.conservative and draw(st.booleans())
    X = np.array([draw(reduced_states() if reduced else full_states()) for _ in range(n)])
    names = draw(st.lists(st.sampled_from(sorted(BATCH_PARAMS)), unique=True, max_size=3))
    params = {name: np.array([draw(BATCH_PARAMS[name]) for _ in range(n)]) for name in names}
    return model, X, params


@_settings(300)
@given(batch=batches())
def test_stride_batch_matches_single_calls(batch):
    model, X, params = batch
    r = hl.stride_batch(model, X, params=params or None, jacobian=True)
    n, d = X.shape
    assert r.status.shape == (n,) and r.x_next.shape == (n, d)
    for e in range(n):
        code = int(r.status[e])
        event(f"batch element {REASONS[code]}")
        assert code in REASONS
        m = model.with_(**{name: float(v[e]) for name, v in params.items()})
        kind, s = _outcome(hl.StrideMap(m), X[e], jacobian=True)
        note(f"element {e}: batch {REASONS[code]}, single {kind} {s if kind == 'fail' else ''}")
        if code != 0:
            assert np.all(np.isnan(r.x_next[e]))
            assert np.all(np.isnan(r.jacobians[e]))
            assert kind == "fail" and s == REASONS[code]
            continue
        assert kind == "ok"
        _check_finite_state(r.x_next[e], d == 3)
        np.testing.assert_allclose(r.x_next[e], s.x_next, rtol=0, atol=1e-12)
        npc = int(r.n_pieces[e])
        assert npc == len(s.pieces) >= 1
        assert np.all(np.isfinite(r.jacobians[e, :npc]))
        assert np.all(np.isnan(r.jacobians[e, npc:]))
        for p in range(npc):
            np.testing.assert_allclose(r.jacobians[e, p], s.pieces[p].jacobian,
                                       rtol=1e-10, atol=1e-10)


# ------------------------------------------------------------------ 3. mirror symmetry


def mirror(model: hl.Model) -> hl.Model:
    legs = tuple(hl.Leg((-leg.foot[0], leg.foot[1], 0.0), leg.stiffness, leg.rest_length)
                 for leg in model.legs)
    return model.with_(legs=legs, beta1=-model.beta1)


@_settings(600)
@given(model=models(), x=full_states() | reduced_states())
def test_mirror_symmetry(model, x):
    xm = x.copy()
    xm[-2] = -xm[-2]
    a = _outcome(hl.StrideMap(model), x)
    b = _outcome(hl.StrideMap(mirror(model)), xm)
    note(f"model: {a}, mirror: {b}")
    event(f"mirror {a[0]} {a[1] if a[0] == 'fail' else ''}")
    assert a[0] == b[0]
    if a[0] == "fail":
        assert a[1] == b[1]
        return
    ya, yb = a[1], b[1].copy()
    yb[-2] = -yb[-2]
    np.testing.assert_allclose(ya, yb, rtol=0, atol=1e-9)


# ------------------------------------------------------------------ 4. speed conserved


@st.composite
def conservative_models(draw):
    """Stance gravity, passive legs, no hip spring (its energy ½κ_h x² would be left behind
    at liftoff), legs that leave the ground at zero force: "each", or a single leg."""
    one = draw(st.booleans())
    return draw(models(prescribed=False, kappa_h=False, stance_gravity=True,
                       liftoff=None if one else "each", max_legs=1 if one else 6))


@_settings(300)
@given(model=conservative_models(), x=reduced_states(), v=_f(0.5, 2.0))
def test_speed_conserved_reduced_equals_full(model, x, v):
    P = hl.StrideMap(model)
    a = _outcome(P, np.array([1.0, *x]))
    b = _outcome(P, x)
    event(f"conserved {a[0]} {a[1] if a[0] == 'fail' else ''}")
    assert a[0] == b[0]
    if a[0] == "fail":
        assert a[1] == b[1]
    else:
        assert abs(a[1][0] - 1.0) <= 1e-9, a[1]
        np.testing.assert_allclose(a[1][1:], b[1], rtol=0, atol=1e-9)
    c = _outcome(P, np.array([v, *x]))
    if c[0] == "ok":
        assert abs(c[1][0] - v) <= 1e-9 * v, (v, c[1])


# ------------------------------------------------------------------ 5. speed scaling


def scaled(model: hl.Model, v: float) -> hl.Model:
    """The model seen in time units in which the touchdown speed v becomes 1."""
    legs = tuple(hl.Leg(leg.foot, leg.stiffness,
                        leg.rest_length if isinstance(leg.rest_length, hl.Passive)
                        else hl.Prescribed(leg.rest_length.coefficients,
                                           leg.rest_length.duration * v))
                 for leg in model.legs)
    return model.with_(legs=legs, k=model.k / v**2, g=model.g / v**2,
                       kappa_h=model.kappa_h / v**2, placement_gain=model.placement_gain * v)


@_settings(400)
@given(model=models(), x=reduced_states(), v=_f(0.5, 2.0),
       margins=st.lists(st.just(0.0) | _f(0.0, 0.05), min_size=6, max_size=6))
def test_speed_scaling(model, x, v, margins):
    """Prescribed legs start at or above their touchdown length here (a leg beyond it hits
    the bug of ``test_leg_beyond_rest_length_at_touchdown``); which failure a failing stride
    reports is ``test_failure_reason_independent_of_tolerance``'s business."""
    assume(model.g == 0.0 or model.g / v**2 >= MIN_G)  # the scaled model must be a Model
    model = _law_at_least_touchdown_length(model, np.array([v, *x]), margins)
    a = _outcome(hl.StrideMap(model), np.array([v, *x]))
    b = _outcome(hl.StrideMap(scaled(model, v)), np.array([1.0, *x]))
    note(f"at v: {a}; scaled at 1: {b}")
    event(f"scaling {a[0]} {b[0]}")
    if a[0] == "fail" or b[0] == "fail":
        # both fail (the time cap, 50, is not scaled: only it may fail on one side)
        assert a[0] == b[0] or "time_cap" in (a[1], b[1]), (a, b)
        return
    expected = b[1] * np.array([v, 1.0, 1.0])
    np.testing.assert_allclose(a[1], expected, rtol=1e-8, atol=1e-8)


# ------------------------------------------------------------------ 6. energy


def _touchdown(model, x):
    """Eqs. (6), (7) with the placement law β1 = beta1 − G v_x, written out again."""
    v, d1, d2 = x
    vx = -v * math.cos(d2) * math.sin(d1)
    b1 = model.beta1 - model.placement_gain * vx
    b2 = model.beta2
    r = np.array([math.cos(b2) * math.sin(b1), -math.cos(b2) * math.cos(b1), math.sin(b2)])
    u = v * np.array([-math.cos(d2) * math.sin(d1), math.cos(d2) * math.cos(d1), -math.sin(d2)])
    return r, u


@_settings(400)
@given(model=models(prescribed=False, tiny_g=False), x=full_states())
def test_energy_bookkeeping(model, x):
    sim = hl.simulate(model, x, strides=1)
    event(f"simulate {'ok' if sim.failure is None else sim.failure[0]}")
    if sim.failure is not None:
        note(f"failed: {sim.failure}")
        assert sim.failure[0] in FAIL_REASONS
        return
    feet = np.array([leg.foot for leg in model.legs])
    kleg = model.k * np.array([leg.stiffness for leg in model.legs])
    r0, u0 = _touchdown(model, x)
    rest = np.linalg.norm(r0 - feet, axis=1)
    st_, fl = sim.stance, ~sim.stance
    R, U = sim.position, sim.velocity
    np.testing.assert_allclose(R[0], r0, atol=1e-14)
    np.testing.assert_allclose(U[0], u0, atol=1e-14)
    assert st_[0] and fl[-1] and not np.any(st_[np.argmax(fl):])  # stance, then flight

    # stance: which legs still stand (a leg that has reached its rest length has left)
    Rs, Us = R[st_], U[st_]
    q = Rs[:, None, :] - feet[None]
    zeta = np.linalg.norm(q, axis=2)
    compressed = zeta < rest[None]
    compressed[0] = True  # at touchdown every leg is at its rest length
    if model.liftoff == "each":
        standing = np.logical_and.accumulate(compressed[1:], axis=0)
        standing = np.vstack([np.ones((1, len(rest)), bool), standing])
    else:
        standing = np.ones_like(compressed)  # eq. (5): all legs stand until stance ends
    g_s = model.g if model.stance_gravity else 0.0
    springs = 0.5 * kleg[None] * np.where(standing, zeta - rest[None], 0.0) ** 2
    hip = 0.5 * model.kappa_h * Rs[:, 0] ** 2
    E_stance = 0.5 * np.sum(Us**2, axis=1) + g_s * Rs[:, 2] + springs.sum(axis=1) + hip
    scale = 1.0 + np.max(np.abs(E_stance))
    assert np.ptp(E_stance) <= 1e-8 * scale, (np.ptp(E_stance), E_stance)

    # leg forces: k_i (l_i/ζ_i − 1) q_i for standing legs, zero otherwise
    F = kleg[None, :, None] * (rest[None, :, None] / zeta[:, :, None] - 1.0) * q
    F = np.where(standing[:, :, None], F, 0.0)
    np.testing.assert_allclose(sim.leg_forces[st_], F, rtol=0, atol=1e-8 * (1 + np.abs(F).max()))
    assert np.all(sim.leg_forces[fl] == 0.0)

    # flight: ballistic energy, equal to the stance energy less what is left in the springs
    Rf, Uf = R[fl], U[fl]
    E_flight = 0.5 * np.sum(Uf**2, axis=1) + model.g * Rf[:, 2]
    assert np.ptp(E_flight) <= 1e-10 * (1.0 + np.max(np.abs(E_flight)))
    left = springs[-1].sum() + hip[-1]
    expected = E_stance[-1] - left + (model.g - g_s) * Rs[-1, 2]
    assert E_flight[0] == pytest.approx(expected, abs=1e-8 * scale)
    # and the next touchdown, at height sin β2, at the speed this energy gives
    v_next = sim.touchdowns[1][0]
    assert 0.5 * v_next**2 + model.g * math.sin(model.beta2) == pytest.approx(
        E_flight[0], abs=1e-8 * scale)
    t_f = sim.t[-1] - sim.t[np.argmax(fl) - 1]  # the flight time; the ballistic terms are big
    size = 1.0 + abs(Us[-1, 2]) * t_f + model.g * t_f**2
    assert R[-1, 2] == pytest.approx(math.sin(model.beta2), abs=1e-12 * size)


# ------------------------------------------------------------------ 9. the scipy route


def _law_at_least_touchdown_length(model, x, margins):
    """The model with each prescribed law raised (its c0) so that the leg starts at or above
    its touchdown length, l_i(0) ≥ ζ_i(0) (+ margin): every leg touches the ground."""
    r0, _ = _touchdown(model, x)
    out = []
    for leg, margin in zip(model.legs, margins):
        law = leg.rest_length
        if isinstance(law, hl.Prescribed):
            gap = float(np.linalg.norm(r0 - np.array(leg.foot))) - float(law(0.0))
            c = list(law.coefficients)
            c[0] += max(0.0, gap) + margin
            law = hl.Prescribed(tuple(c), law.duration)
        out.append(hl.Leg(leg.foot, leg.stiffness, law))
    return model.with_(legs=tuple(out))


def _scipy(model, x, t_cap=50.0):
    """The independent solve_ivp route (hopperlab.reference), or None where it fails (its
    stance longer than ``t_cap``, its flight without a touchdown, ...)."""
    from hopperlab.reference import stride_scipy

    with np.errstate(invalid="ignore"):
        try:
            y = stride_scipy(model, x, t_cap=t_cap)[0]
        except RuntimeError:
            return None
    return y if np.all(np.isfinite(y)) else None


@_settings(250)
@given(model=models(), x=full_states(),
       margins=st.lists(st.just(0.0) | _f(0.0, 0.05), min_size=6, max_size=6))
def test_agrees_with_scipy_route(model, x, margins):
    """Where the compiled stride completes, scipy's solve_ivp route (its own touchdown, vector
    field, events and flight) reaches the same next touchdown, to 1e-8. Legs stand on
    distinct feet here: the scipy route mishandles two legs lifting at once (next test)."""
    assume(len({leg.foot for leg in model.legs}) == len(model.legs))
    model = _law_at_least_touchdown_length(model, x, margins)
    kind, s = _outcome(hl.StrideMap(model), x, jacobian=False)
    event(f"compiled {s if kind == 'fail' else 'ok'}")
    if kind == "fail":
        return
    ref = _scipy(model, x, t_cap=2 * s.stance_time + 1)  # (a bound on scipy's cost)
    note(f"compiled {s.x_next!r} (stance {s.stance_time!r}), scipy {ref!r}")
    assert ref is not None
    np.testing.assert_allclose(s.x_next, ref, rtol=0, atol=1e-8)


ONE_LEG_EACH = hl.Model(legs=(hl.Leg((0.0, -0.25, 0.0), 1.0),), k=18.0, g=1.0, beta1=0.125,
                        beta2=0.8125, liftoff="each")


@_settings(30)
# the minimal example hypothesis found (a bug in hopperlab.reference, since fixed)
@example(model=ONE_LEG_EACH, x=np.array([0.5, 0.0, 0.5]))
@given(model=models(prescribed=False, liftoff="each", max_legs=4), x=full_states())
def test_scipy_route_twin_legs(model, x):
    """The scipy route (``hopperlab.reference``) on a hopper with two identical legs (same
    foot, same law) equals the scipy route on the hopper with one leg of their summed
    stiffness (they push as one), to 1e-8, where the compiled stride completes.

    Found by this test and since fixed: with liftoff = "each", ``stance_scipy`` drops one leg per event;
    its twin starts the restarted integration at h = ζ − l = +1.1e-16 (not below 0), so its
    event (h crossing 0 upwards) never fires: it stays in stance pulling in tension, and the
    stance runs on. @example: one
    leg, foot (0, −0.25, 0), k = 18, g = 1, β1 = 0.125, β2 = 0.8125, x = (0.5, 0, 0.5), twinned
    (two legs of share 1) against merged (one of share 2): scipy's stance with twins lasts
    1.98075 to (0.679976, −0.319074, 1.099387); merged, scipy and the compiled stride (twins
    or merged) agree: stance 0.511208 to (0.609572, −0.810435, 1.358551). (Foot (0.25, −0.25,
    0), k = 1, β1 = 0.25: scipy's flight with twins has no touchdown at all, NaN.) The
    compiled route drops every leg within SIMULTANEOUS of its rest length at once."""
    legs_ = list(model.legs)
    twin = legs_[0]
    merged = model.with_(legs=(hl.Leg(twin.foot, 2 * twin.stiffness, twin.rest_length),
                               *legs_[1:]))
    model = model.with_(legs=(twin, *legs_))
    kind, s = _outcome(hl.StrideMap(merged), x, jacobian=False)
    if kind == "fail":
        return
    t_cap = 2 * s.stance_time + 1  # (a bound on scipy's cost)
    r1, r2 = _scipy(model, x, t_cap), _scipy(merged, x, t_cap)
    note(f"compiled {s.x_next!r} (stance {s.stance_time!r}), scipy with twins {r1!r}, "
         f"merged {r2!r}")
    assert r1 is not None and r2 is not None
    np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-8)


def _two_tolerances(model, x):
    return (_outcome(hl.StrideMap(model), x),
            _outcome(hl.StrideMap(model, rtol=1e-10, atol=1e-10), x))


@_settings(500)
@given(model=models(), x=full_states(),
       margins=st.lists(st.just(0.0) | _f(0.0, 0.05), min_size=6, max_size=6))
def test_independent_of_integrator_tolerance(model, x, margins):
    """The stride does not depend on the integrator's tolerances beyond them: rtol = atol =
    1e-12 (the default) and 1e-10 both complete, to the same next touchdown to 1e-6, or both
    fail."""
    model = _law_at_least_touchdown_length(model, x, margins)
    a, b = _two_tolerances(model, x)
    note(f"1e-12: {a}, 1e-10: {b}")
    event(f"tolerance {a[0]}")
    assert a[0] == b[0]
    if a[0] == "ok":
        np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-6)


THROUGH_THE_GROUND = hl.Model(legs=(hl.Leg((0.0, 0.0, 0.0), 1.0), hl.Leg((0.0, 0.5, 0.0), 0.5)),
                              k=2.0, g=0.0, beta2=1.25)


@_settings(300)
# the minimal example hypothesis found (see the docstring; since fixed)
@example(model=THROUGH_THE_GROUND, x=np.array([2.0, 0.5, 0.8125]), margins=[0.0] * 6)
@given(model=models(), x=full_states(),
       margins=st.lists(st.just(0.0) | _f(0.0, 0.05), min_size=6, max_size=6))
def test_failure_reason_independent_of_tolerance(model, x, margins):
    """A stride that fails, fails for the same reason at rtol = atol = 1e-12 and 1e-10.

    Found by this test and since fixed: the stance checks z ≤ 0 ("ground") only at the end of an accepted
    step, not on the step's interpolant nor at the liftoff it locates. In the @example (two
    legs, feet (0, 0, 0) and (0, 0.5, 0), shares 1 and 0.5, k = 2, g = 0, β2 = 1.25, touchdown
    (2, 0.5, 0.8125)) the mass sinks through the ground and a leg reaches its rest length at
    t = 0.857206 with z = −0.0254 (scipy's route agrees). At 1e-12 (and 1e-11) a step ends
    below ground first: "ground" at t = 0.8474; at 1e-10 (and 1e-9 … 1e-6) one step spans the
    ground crossing and the liftoff, the liftoff below ground is accepted, and the stride fails
    later as "no_touchdown" (the flight starts below touchdown height, moving down)."""
    model = _law_at_least_touchdown_length(model, x, margins)
    a, b = _two_tolerances(model, x)
    note(f"1e-12: {a}, 1e-10: {b}")
    if a[0] == b[0] == "fail":
        event(f"both fail {a[1]}")
        assert a[1] == b[1]


SHORT_LEG = hl.Model(legs=(hl.Leg((0.0, 0.0, 0.0), 1.0, hl.Passive()),))


@_settings(100)
# the one-leg hopper whose law is 1 % short (see the docstring; since fixed)
@example(model=SHORT_LEG, x=np.array([1.0, 0.0, 0.3]), short=0.01)
@given(model=models(), x=full_states(), short=_f(1e-3, 0.1))
def test_leg_beyond_rest_length_at_touchdown(model, x, short):
    """Leg 0 gets a prescribed rest length ``short`` below its distance to the foot at
    touchdown (l(0) = ζ(0) − short: h = ζ − l > 0, the leg is not at its rest length and
    shortens). By eq. (5) it cannot end stance at t = 0 (that needs ζ = l while extending),
    and the stride cannot depend on the integrator's first step. So the stride either fails,
    or has a stance of positive duration and is the same at rtol = atol = 1e-12 and 1e-10.

    Found by this test and since fixed: the compiled stance arms every leg as if h started below 0
    (``h_old = -inf``), so a leg with h(0) > 0 "lifts off" at t ≈ 0 whenever the first
    integrator step is long enough for h to stay positive over it. For the @example (one leg
    at the virtual foot, k = 10, g = 0.4, β2 = 2π/5, x = (1, 0, 0.3)) l(0) ≤ 0.99053 gives
    P(x) = x exactly with stance time ~4e-18, l(0) = 0.99054 a real stance (0.717) to
    (0.98734, 0, 0.14557). With jacobian=True the same stride fails as "grazing", so
    P(x) succeeds where P.jacobian(x) fails. (With liftoff = "each" the leg was silently
    dropped at t ≈ 0 instead; the scipy route kept it, pulling in tension.) The decision now
    (docs/conventions.md): a leg longer than its rest length at touchdown would pull on the
    ground, so it does not load: "no_load" under eq. (5), left out of the stance under "each"."""
    r0, _ = _touchdown(model, x)
    legs_ = list(model.legs)
    z0 = float(np.linalg.norm(r0 - np.array(legs_[0].foot)))
    legs_[0] = hl.Leg(legs_[0].foot, legs_[0].stiffness, hl.Prescribed((z0 - short,), 1.0))
    model = model.with_(legs=tuple(legs_))
    a = _outcome(hl.StrideMap(model), x, jacobian=False)
    b = _outcome(hl.StrideMap(model, rtol=1e-10, atol=1e-10), x)
    note(f"1e-12: {a}; 1e-10: {b}")
    event(f"beyond {a[0]}")
    if a[0] == "fail":
        assert b[0] == "fail"  # (which reason: test_failure_reason_independent_of_tolerance)
        return
    assert a[1].stance_time > 1e-9, "a stance of zero duration: P(x) = x"
    assert b[0] == "ok"
    np.testing.assert_allclose(a[1].x_next, b[1], rtol=0, atol=1e-6)


# ------------------------------------------------------------------ 10. legs are a set


@st.composite
def split_and_shuffled(draw):
    """A model and the same hopper described differently: one leg split into two with the
    same foot and law (stiffness shares f·s and (1 − f)·s), and/or the legs reordered."""
    model = draw(models(max_legs=5))
    legs_ = list(model.legs)
    if draw(st.booleans()):
        i = draw(st.integers(0, len(legs_) - 1))
        f = draw(_f(0.1, 0.9))
        leg = legs_[i]
        legs_[i] = hl.Leg(leg.foot, f * leg.stiffness, leg.rest_length)
        legs_.insert(draw(st.integers(0, len(legs_))),
                     hl.Leg(leg.foot, (1.0 - f) * leg.stiffness, leg.rest_length))
    legs_ = draw(st.permutations(legs_))
    return model, model.with_(legs=tuple(legs_))


@_settings(600)
@given(pair=split_and_shuffled(), x=full_states())
def test_legs_are_a_set(pair, x):
    """Two legs on one foot with one law push like one leg with their summed stiffness, and
    the order of the legs means nothing: the same stride, to 1e-9, or the same failure."""
    model, other = pair
    a = _outcome(hl.StrideMap(model), x)
    b = _outcome(hl.StrideMap(other), x)
    note(f"model {a}, split / reordered {b}")
    event(f"legs {a[0]}")
    assert a[0] == b[0]
    if a[0] == "fail":
        assert a[1] == b[1]
    else:
        np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-9)


# ------------------------------------------------------------------ 11. simulate is finite


@_settings(200)
@example(model=hl.Model(legs=(hl.Leg(),), k=10.0, g=MIN_G), x=np.array([1.0, 0.0, 0.5]),
         strides=1)  # the smallest gravity a Model takes (below it the flight overflowed)
@given(model=models(), x=full_states(), strides=st.integers(1, 3))
def test_simulation_is_finite(model, x, strides):
    """Every sample of a simulation is finite up to the stride that fails (if any). (Found
    here: with g ≲ 1e-154 the flight samples z_LO + u_z t − ½ g t² overflowed to ±inf, since
    t_f ~ 2 u_z / g; a Model now takes g = 0 or g ≥ MIN_G = 1e-9, see the test below.)"""
    with np.errstate(all="ignore"):
        sim = hl.simulate(model, x, strides=strides)
    event("fails" if sim.failure else "completes")
    for name in ("t", "position", "velocity", "leg_forces", "feet", "touchdowns"):
        arr = getattr(sim, name)
        assert np.all(np.isfinite(arr)), (name, arr[~np.isfinite(arr)][:5])
    if sim.failure is not None:
        assert sim.failure[0] in FAIL_REASONS


def test_a_vanishing_but_nonzero_gravity_is_refused():
    with pytest.raises(ValueError) as e:
        hl.Model(legs=(hl.Leg(),), g=1e-200)
    assert "must be 0 (no gravity) or in [1e-09, 1000]" in str(e.value)


# ------------------------------------------------------------------ 7. TOML round trip


def _any(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def any_laws(draw):
    c0 = draw(_any(1.0, 1e6))
    n = draw(st.integers(0, 5))
    rest = [draw(_any(-c0 / (2 * n), c0 / (2 * n))) for _ in range(n)]
    return hl.Prescribed((c0, *rest), draw(_any(1e-300, 1e300).filter(lambda t: t > 0)))


def _limit(name, default=1e300):
    from hopperlab.model import model as _model
    return getattr(_model, name, default)


@st.composite
def any_models(draw):
    """Any valid model (no physics needed): every field over its whole allowed range (a
    draw the Model rejects, e.g. beyond a limit added later, is not an example)."""
    def leg():
        foot = (draw(_any(-1e300, 1e300)), draw(_any(-1e300, 1e300)),
                draw(st.sampled_from([0.0, -0.0])))
        law = draw(st.just(hl.Passive()) | any_laws())
        return hl.Leg(foot, draw(_any(1e-300, 1e300).filter(lambda s: s > 0)), law)

    open_half = _any(-HALF_PI, HALF_PI).filter(lambda b: -HALF_PI < b < HALF_PI)
    try:
        legs_ = tuple(leg() for _ in range(draw(st.integers(1, 4))))
    except ValueError:
        assume(False)
    fields = dict(
        legs=legs_,
        k=draw(_any(1e-300, _limit("MAX_K"))),
        g=draw(_any(0.0, _limit("MAX_G"))),
        beta1=draw(open_half),
        beta2=draw(_any(0.0, HALF_PI).filter(lambda b: 0.0 < b < HALF_PI)),
        kappa_h=draw(_any(0.0, 1e300)),
        placement_gain=draw(_any(-1e300, 1e300)),
        stance_gravity=draw(st.booleans()),
        liftoff=draw(st.sampled_from(["first", "each"])),
        name=draw(st.text(max_size=20) | st.sampled_from(["slip3d", "kangaroo", "a b", ""])),
        design_delta2=draw(st.none() | open_half),
    )
    try:
        return hl.Model(**fields)
    except ValueError:
        assume(False)


# names a TOML basic string holds as they are: no control characters, quotes or backslashes
PLAIN_NAMES = st.text(st.characters(blacklist_categories=("Cc", "Cs"),
                                    blacklist_characters='"\\'), max_size=20)


def _round_trip(tmp_path_factory, model):
    path = tmp_path_factory.mktemp("toml") / "model.toml"
    path.write_text(hl.model_toml(model), encoding="utf-8")  # TOML files are UTF-8
    back = hl.load_model(path)
    assert back == model, (back, model)
    assert back.name == model.name


@_settings(100)
@given(model=any_models(), name=PLAIN_NAMES)
def test_toml_round_trip(tmp_path_factory, model, name):
    """Random models (every field anywhere in its allowed range, -0.0 feet, long Chebyshev
    laws), with names of plain text (unicode included): file and back, equal."""
    _round_trip(tmp_path_factory, model.with_(name=name))


SLIP = hl.Model(legs=(hl.Leg(),))


@_settings(100)
# Names a TOML basic string must escape: a double quote would end it, a backslash starts an
# escape (the two characters backslash + t must not read back as a tab), and a newline or
# any other control character but tab (U+0000–U+0008, U+000A–U+001F, U+007F) is not allowed
# in it unescaped.
@example(model=SLIP, name='say "hi"')  # would end the string early
@example(model=SLIP, name="back\\slash")  # would start an escape
@example(model=SLIP, name="a\\tb")  # backslash + t: would have read back as a tab
@example(model=SLIP, name="two\nlines")  # not allowed unescaped
@example(model=SLIP, name="\x1f")  # a control character
@example(model=SLIP, name="\x7f")  # DEL
@example(model=SLIP, name="tab\there")  # a tab is allowed in a basic string: always passed
@example(model=SLIP, name="δ₂ café 🦘")  # plain unicode: always passed
@given(model=any_models(), name=st.text(max_size=12))
def test_toml_round_trip_any_name(tmp_path_factory, model, name):
    """Random models with ANY name (unicode, quotes, backslashes, newlines, tabs, control
    characters): file and back, equal."""
    _round_trip(tmp_path_factory, model.with_(name=name))


# ------------------------------------------------------------------ 8. command line

PRESET_NAMES = ["slip3d", "kangaroo", "rhex", "roach"]
NUMBERS = st.sampled_from(["10", "0.4", "1.2", "0", "-5", "-0.2", "1e300", "-1e300", "1e-300",
                           "nan", "inf", "-inf", "abc", ""]) | \
    _f(-2.0, 60.0).map(lambda x: repr(round(x, 3)))
SENSIBLE = {"k": _f(5.0, 13.0), "g": _f(0.0, 1.0), "beta2": _f(0.9, 1.45),
            "beta1": _f(-0.3, 0.3), "placement-gain": _f(-5.0, 20.0), "kappa-h": _f(0.0, 20.0)}
RANGES = {"k": (5.0, 13.0), "g": (0.0, 1.0), "beta2": (0.9, 1.45), "beta1": (-0.3, 0.3),
          "kappa_h": (0.0, 20.0), "D": (0.0, 0.5), "bogus": (0.0, 1.0)}
PROGRESS = ("  ... ", "hopperlab: compiling", "hopperlab: compiled",  # and summary lines
            "hopperlab branch: ", "hopperlab boundary: ", "hopperlab paper: ",
            "hopperlab simulate: ", "hopperlab explore: ", "hopperlab atlas: ")


@st.composite
def option(draw, name, weird=0.1):
    """--name VALUE or --name=VALUE (the second lets negative numbers through argparse);
    a weird value (huge, negative, nan, inf, not a number) with probability ``weird``."""
    if draw(st.floats(0.0, 1.0)) > 1.0 - weird:  # (hypothesis favours 0.0)
        value = draw(NUMBERS)
    else:
        value = draw(SENSIBLE[name].map(lambda x: repr(round(x, 4))))
    if draw(st.booleans()):
        return [f"--{name}={value}"]
    return [f"--{name}", value]


@st.composite
def cli_argv(draw):
    cmd = draw(st.sampled_from(["gait", "branch", "simulate"]))
    model = draw(st.sampled_from(PRESET_NAMES * 3 + ["spider"]))
    argv = [cmd, model]
    names = ["k", "g", "beta2", "beta1", "placement-gain"]
    names += ["kappa-h"] if cmd == "branch" else []
    for name in names:
        # k is usually given (required for presets); the others now and then
        if draw(st.integers(0, 9)) < (9 if name == "k" else 3):
            argv += draw(option(name))
    if draw(st.integers(0, 3)) == 0:
        argv.append("--stance-gravity")
    branches = ["lower", "upper"] * 3 + ["bogus"] + (["all"] * 3 if cmd == "gait" else
                                                     ["all"] if cmd == "simulate" else [])
    if draw(st.booleans()):
        argv += ["--branch", draw(st.sampled_from(branches))]
    if cmd == "branch":
        param = "D" if model == "kangaroo" and draw(st.booleans()) else \
            draw(st.sampled_from(sorted(RANGES)))  # D is the kangaroo's only
        lo, hi = RANGES[param]
        if draw(st.integers(0, 9)) == 7:  # a bad range: weird numbers
            p_from, p_to = draw(NUMBERS), draw(NUMBERS)
        else:
            a = draw(_f(lo, hi))
            w = draw(st.sampled_from([0.02, 0.1, 0.3]))
            a = round(a, 4)
            p_from, p_to = repr(a), repr(round(a + w if draw(st.booleans()) else a - w, 4))
        argv += ["--param", param, f"--from={p_from}", f"--to={p_to}"]
    if cmd == "simulate":
        bad = draw(st.integers(0, 9)) == 7  # (hypothesis favours 0 and the ends)
        argv.append(f"--strides={draw(st.integers(-3, 0) if bad else st.integers(1, 30))}")
        for _ in range(draw(st.integers(0, 2))):
            key = draw(st.sampled_from(["v", "delta1", "delta2"] * 3 + ["bogus"]))
            val = draw(st.sampled_from(["0.01", "-0.02", "0.001", "0.05", "-0.1", "0.3"] * 2
                                       + ["nan", "inf", "1e300", "abc", "-2", ""]))
            argv += ["--perturb", f"{key}={val}" if draw(st.integers(0, 9)) != 7 else key]
    if draw(st.booleans()):
        argv.append("--json")
    return argv


@_settings(300)
@given(argv=cli_argv())
def test_cli_exit_status(capsys, argv):
    from hopperlab.cli.main import main

    capsys.readouterr()
    rc = main(argv)
    cap = capsys.readouterr()
    event(f"{argv[0]} exit {rc}")
    note(f"argv = {argv!r}\nrc = {rc}\nstderr = {cap.err!r}\nstdout[:300] = {cap.out[:300]!r}")
    assert "Traceback" not in cap.err
    errors = [line for line in cap.err.splitlines() if not line.startswith(PROGRESS)]
    assert rc in (0, 1, 2)  # 1: a valid question without an answer (no gait here)
    if rc in (1, 2):
        assert len(errors) == 1, errors
        assert errors[0].startswith("hopperlab: error: " if rc == 2 else "hopperlab: no gait: ")
        assert cap.out == ""  # nothing half-written on stdout
    else:
        assert errors == [], errors
        if "--json" in argv:
            def strict(const):
                raise ValueError(f"not JSON: {const}")

            json.loads(cap.out, parse_constant=strict)
