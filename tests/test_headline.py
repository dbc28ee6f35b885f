"""The documentation's headline numbers, pinned.

Each number is written here as the documentation prints it (``docs/index.md``,
``docs/hoppers.md``; ``test_the_pages_print_the_pinned_numbers`` checks that they still do)
and checked two ways:

- against an independent route computed in the test where that is cheap: the Appendix map
  and eq. (20) (3D-SLIP, and RHex, whose sagittal dynamics are 3D-SLIP's: three coincident
  legs of k/3, the hip spring idle at x = 0), or brentq on finite differences of scipy's
  solve_ivp (``hopperlab.reference``) for the kangaroo, RHex's out-of-plane flips and the roach;
- as a regression of hopperlab's own continuation (``hl.follow``), whose located points are
  compared by kind with the documentation to ~1e-7.
"""

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

import hopperlab as hl
from hopperlab.analysis.summary import stable_intervals
from hopperlab.kernels.appendix import (appendix_map, eigenvalues_eq20, sweep_angle,
                                        sweep_angle_dtheta)
from hopperlab.cli.paper import conclusions
from hopperlab.reference import stride_scipy

BETA2 = 2 * np.pi / 5
TARGET = np.pi - 2 * BETA2  # sagittal fixed points: Δψ(β2 − δ2, k) = π − 2β2
TIGHT = dict(rtol=1e-13, atol=1e-13)

# ---------------------------------------------------------------- the documentation, as printed

SLIP_FLIP, SLIP_FOLD = 7.2179008518, 13.1867929452  # 3D-SLIP and RHex
KANGAROO_FLIP, KANGAROO_FOLD, KANGAROO_PLUS1_UPPER = 7.1398154978, 13.1519098927, 9.0167687
RHEX_OUT_FLIPS_UPPER = (6.3144654, 7.4622829)
STABLE = {  # stable k-intervals in [5, 14], lower and upper half
    "slip3d": ([], []),
    "kangaroo": ([[7.139815, 13.151910]], []),
    "rhex": ([[7.217901, 13.186793]], []),
    "roach": ([[10.356398, 13.186793]], [[7.251618, 12.428111], [13.173669, 13.186793]]),
}
GAIN_WINDOW_LOWER = (1.0147156, 18.1372898)  # 3D-SLIP at k = 10 with lateral foot placement
GAIN_WINDOW_UPPER_OUT_OF_PLANE = (1.3506, 4.5787)  # |λ_out| < 1 there; λ_in stays 1.6754
K10_TABLE = {  # (model, branch): delta2, in-plane, out-of-plane, rho (k = 10, as the docs print)
    ("slip3d", "lower"): (0.170513, 0.035003, 1.118524, 1.118524),
    ("slip3d", "upper"): (0.737134, 1.675377, 1.836790, 1.836790),
    ("kangaroo", "lower"): (0.174384, 0.055559, 0.829881, 0.829881),
    ("kangaroo", "upper"): (0.748459, 1.680554, 0.950216, 1.680554),
    ("rhex", "lower"): (0.170513, 0.035003, -0.366711, 0.366711),
    ("rhex", "upper"): (0.737134, 1.675377, -0.823463, 1.675377),
    ("roach", "lower"): (0.170513, None, None, 1.105973),
    ("roach", "upper"): (0.737134, None, None, 0.730107),
}


# ---------------------------------------------------------------- independent routes

def _turning(k):
    """δ2 where ∂Δψ/∂θ(β2 − δ2, k) = 0: between the two sagittal fixed points."""
    return brentq(lambda d: sweep_angle_dtheta(BETA2 - d, k), 0.05, BETA2 - 0.05, xtol=1e-15)


def _slip_fixed_point(k, half):
    """The Appendix's lower or upper sagittal fixed point of 3D-SLIP at k."""
    a, b = (1e-6, _turning(k)) if half == "lower" else (_turning(k), BETA2 - 1e-6)
    return brentq(lambda d: sweep_angle(BETA2 - d, k) - TARGET, a, b, xtol=1e-15, rtol=1e-15)


def _richardson(f, x, h):
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


@pytest.fixture(scope="module")
def branches():
    """hopperlab's continuation in k over [5, 14] from the lower gait, as `hopperlab paper`."""
    return {name: hl.follow(name, "k", 5.0, 14.0) for name in ("slip3d", "kangaroo", "rhex", "roach")}


def _special(branch, kind, block=None):
    return sorted(sp.p for sp in branch.special
                  if sp.kind == kind and (block is None or sp.block == block))


def _check_intervals(branch, name, tol):
    for half, expected in zip(("lower", "upper"), STABLE[name]):
        got = stable_intervals(branch, half)
        assert len(got) == len(expected), (name, half, got)
        for g, e in zip(got, expected):
            assert g == pytest.approx(e, abs=tol), (name, half, got)


# ---------------------------------------------------------------- 3D-SLIP and RHex

def test_slip3d_fold_and_flip_from_the_appendix():
    # route: the Appendix map — the fold is where the two sagittal fixed points merge
    # (Δψ = π − 2β2 with ∂Δψ/∂θ = 0), the flip where eq. (20)'s in-plane λ2 = −1 on the
    # lower one
    fold = brentq(lambda k: sweep_angle(BETA2 - _turning(k), k) - TARGET, 12.0, 14.0, xtol=1e-13)
    flip = brentq(lambda k: eigenvalues_eq20(_slip_fixed_point(k, "lower"), k)[1] + 1, 6.0, 9.0,
                  xtol=1e-13)
    assert fold == pytest.approx(SLIP_FOLD, abs=1e-9)
    assert flip == pytest.approx(SLIP_FLIP, abs=1e-9)


@pytest.mark.parametrize("name", ["slip3d", "rhex"])
def test_slip3d_and_rhex_branches(branches, name):
    b = branches[name]
    # regression of the continuation run; the route above reproduces both to 1e-10
    assert _special(b, "fold") == pytest.approx([SLIP_FOLD], abs=1e-9)
    assert _special(b, "flip", "in-plane") == pytest.approx([SLIP_FLIP], abs=1e-9)
    _check_intervals(b, name, 1e-6)
    # route: every row is an Appendix fixed point with eq. (20)'s in-plane eigenvalue
    # (and, for 3D-SLIP, its out-of-plane λ1 = sin(β+δ)/sin(β−δ) > 1: unstable everywhere)
    for k, d, lam_in, lam_out in zip(b.p, b.x[:, -1], b.in_plane[:, 0, 0], b.out_of_plane[:, 0]):
        assert abs(sweep_angle(BETA2 - d, k) - TARGET) <= 1e-10
        lam1, lam2 = eigenvalues_eq20(d, k)
        assert abs(lam_in - lam2) <= 1e-8
        if name == "slip3d":
            assert abs(lam_out - lam1) <= 1e-8 and lam1 > 1
    if name == "slip3d":
        assert _special(b, "+1", "out-of-plane") == [] and _special(b, "flip", "out-of-plane") == []


def test_rhex_out_of_plane_flips_on_the_upper_half(branches):
    assert _special(branches["rhex"], "flip", "out-of-plane") == pytest.approx(
        list(RHEX_OUT_FLIPS_UPPER), abs=1e-7)  # regression of the continuation run

    # route: brentq on k of λ_out + 1, λ_out = ∂δ1'/∂δ1 by a fourth-order difference of the
    # scipy route at the Appendix's upper fixed point (RHex's sagittal gait is 3D-SLIP's)
    def lam_out(k):
        m, d = hl.preset("rhex", k=k), _slip_fixed_point(k, "upper")
        return _richardson(lambda t: stride_scipy(m, [t, d], **TIGHT)[0][0], 0.0, 1e-4)

    for k_readme, (a, b) in zip(RHEX_OUT_FLIPS_UPPER, [(6.2, 6.45), (7.35, 7.6)]):
        assert brentq(lambda k: lam_out(k) + 1, a, b, xtol=1e-10) == pytest.approx(k_readme, abs=1e-6)


# ---------------------------------------------------------------- kangaroo

def _kangaroo_residual(k, d):
    return stride_scipy(hl.preset("kangaroo", k=k), [0.0, d], **TIGHT)[0][1] - d


def _kangaroo_fixed_point(k, a, b):
    return brentq(lambda d: _kangaroo_residual(k, d), a, b, xtol=1e-14, rtol=1e-15)


def test_kangaroo_special_points_by_the_scipy_route():
    """Brackets in δ2 from Fig. 4: the lower gait near 0.10 at the flip, the fold near 0.42,
    the upper gait near 0.81 at the out-of-plane +1."""
    # route: brentq on the scipy route's sagittal fixed point and its differences
    def lam_in(k):  # in-plane eigenvalue on the lower half: central difference along δ1 = 0
        m, d = hl.preset("kangaroo", k=k), _kangaroo_fixed_point(k, 0.09, 0.12)
        return _richardson(lambda t: stride_scipy(m, [0.0, t], **TIGHT)[0][1], d, 1e-4)

    def extremum(k):  # the residual's extremum between the two gaits: zero at the fold
        return minimize_scalar(lambda d: _kangaroo_residual(k, d), bounds=(0.35, 0.5),
                               method="bounded", options={"xatol": 1e-9}).fun

    def lam_out(k):  # out-of-plane eigenvalue on the upper half, one-sided towards δ1 > 0
        m, d = hl.preset("kangaroo", k=k), _kangaroo_fixed_point(k, 0.78, 0.84)
        f = lambda t: stride_scipy(m, [t, d], **TIGHT)[0][0]
        h = 1e-5
        return (-3 * f(0.0) + 4 * f(h) - f(2 * h)) / (2 * h)

    assert brentq(lambda k: lam_in(k) + 1, 7.1, 7.2, xtol=1e-11) == pytest.approx(
        KANGAROO_FLIP, abs=1e-9)
    assert brentq(extremum, 13.14, 13.16, xtol=1e-12) == pytest.approx(KANGAROO_FOLD, abs=1e-9)
    assert brentq(lambda k: lam_out(k) - 1, 8.95, 9.05, xtol=1e-11) == pytest.approx(
        KANGAROO_PLUS1_UPPER, abs=1e-7)


def test_kangaroo_branch(branches):
    # regression of the continuation run; the scipy route above reproduces all three
    b = branches["kangaroo"]
    assert _special(b, "flip", "in-plane") == pytest.approx([KANGAROO_FLIP], abs=1e-9)
    assert _special(b, "fold") == pytest.approx([KANGAROO_FOLD], abs=1e-9)
    assert _special(b, "+1", "out-of-plane") == pytest.approx([KANGAROO_PLUS1_UPPER], abs=1e-7)
    assert _special(b, "flip", "out-of-plane") == []
    _check_intervals(b, "kangaroo", 1e-6)


# ---------------------------------------------------------------- roach

ROACH_ENDS = [  # (k, kind, piece (leg, side)) of the located interval ends
    (10.356398, "flip", (2, 1)),   # lower half: stable from here to the fold
    (7.251618, "+1", (1, 1)),      # upper half: stable from here ...
    (12.428111, "+1", (0, 1)),     # ... to here
]


def _roach_leg0_extension_at_liftoff(k):
    """ζ̇ of the roach's leg 0 at the end of its rest-length law, on the upper gait, where its
    rest length stops changing: the piece "leg 0 lifts first after the law ends" exists while
    this is > 0. The target is the Appendix's upper sagittal gait, whose liftoff mirrors its
    touchdown: r = (0, cos β2, sin β2), ṙ = (0, cos δ2, sin δ2); the foot is z_m (−1/2, √3/2, 0)
    with z_m the midstance height, the stance's turning point ζ_b (paper §III-C)."""
    d = _slip_fixed_point(k, "upper")
    roots = np.roots([-k, 2 * k, 1 - k, 0.0, -np.sin(BETA2 - d) ** 2])
    zm = max(r.real for r in roots if abs(r.imag) < 1e-12 and r.real < 1)
    q = np.array([0.0, np.cos(BETA2), np.sin(BETA2)]) - zm * np.array([-0.5, np.sqrt(3) / 2, 0.0])
    return q @ np.array([0.0, np.cos(d), np.sin(d)]) / np.linalg.norm(q)


def test_roach_branch(branches):
    """Regression of the continuation run: the intervals, their located ends by kind and piece,
    and the fold (3D-SLIP's, which the roach is built along)."""
    b = branches["roach"]
    lower, upper = stable_intervals(b, "lower"), stable_intervals(b, "upper")
    assert len(lower) == 1 and len(upper) == 2
    assert lower[0] == pytest.approx(STABLE["roach"][0][0], abs=1e-6)
    assert upper[0] == pytest.approx(STABLE["roach"][1][0], abs=1e-6)
    assert upper[1][1] == pytest.approx(STABLE["roach"][1][1][1], abs=1e-6)
    # the second upper interval begins where the unstable piece (leg 0 first, after its law's
    # end) ceases to exist. route: the Appendix gait's geometry, brentq on leg 0's extension
    # rate (13.1736686464), printed in the documentation to six decimals
    k_gone = brentq(_roach_leg0_extension_at_liftoff, 13.0, SLIP_FOLD - 1e-6, xtol=1e-12)
    assert k_gone == pytest.approx(STABLE["roach"][1][1][0], abs=1e-6)
    assert upper[1][0] == pytest.approx(k_gone, abs=1e-8)
    for k, kind, piece in ROACH_ENDS:
        near = [sp for sp in b.special if sp.kind == kind and abs(sp.p - k) < 1e-6]
        assert len(near) == 1 and near[0].pieces == (piece,)
    # route: the fold is 3D-SLIP's, from the Appendix (test above)
    assert _special(b, "fold") == pytest.approx([SLIP_FOLD], abs=1e-9)


@pytest.mark.parametrize("k,kind,piece", ROACH_ENDS)
def test_roach_interval_ends_by_solve_ivp_rays(branches, k, kind, piece):
    """At each located end, one piece has an eigenvalue ±1. Rebuild that piece's Jacobian from
    the scipy route alone: second-order one-sided differences along directions d whose strides
    (at x* + ε d and x* + 2ε d) take that piece, J = [Δ_j] [d_j]⁺."""
    sp = next(s for s in branches["roach"].special if s.kind == kind and abs(s.p - k) < 1e-6)
    model = hl.preset("roach", k=sp.p, target_delta2=float(sp.x[-1]))
    x = hl.find_gait(model, guess=[1.0, 0.0, float(sp.x[-1])]).x
    f = lambda y: stride_scipy(model, y, **TIGHT)[0]
    f0 = f(x)
    # route: the scipy route says x is the roach's gait ...
    assert np.max(np.abs(f0 - x)) <= 1e-10
    P = hl.StrideMap(model)
    law_end = model.legs[0].rest_length.duration
    eps, rng, dirs = 1e-5, np.random.default_rng(7), []

    def piece_of(y):
        s = P.evaluate(y)
        return s.leg, 1 if s.stance_time > law_end else -1

    for _ in range(20000):
        if len(dirs) == 4:
            break
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        if piece_of(x + eps * d) == piece_of(x + 2 * eps * d) == piece:
            dirs.append(d)
    assert len(dirs) == 4, f"piece {piece} not met by random rays"
    D = np.array(dirs).T
    cols = np.array([(-3 * f0 + 4 * f(x + eps * d) - f(x + 2 * eps * d)) / (2 * eps) for d in dirs]).T
    lam = np.linalg.eigvals(cols @ np.linalg.pinv(D))
    # ... and that piece's eigenvalue is ±1 there
    target = 1.0 if kind == "+1" else -1.0
    assert np.min(np.abs(lam - target)) <= 1e-5


def test_verdicts_and_the_roach_verdict(branches):
    """The documentation: 3D-SLIP, kangaroo, RHex and the decoupling reproduced; the roach partly (stable on
    most of the upper half, not below k ≈ 7.25 nor between 12.43 and 13.18)."""
    out = conclusions(branches)
    assert [c["status"] for c in out] == ["reproduced"] * 3 + ["partly reproduced", "reproduced"]
    roach = out[3]["numbers"]
    assert roach["pieces"] == 6 and roach["max_spectral_radius_upper"] > 1.0
    assert len(roach["stable_intervals_upper"]) == 2


# ---------------------------------------------------------------- lateral foot placement

def _out_of_plane_appendix(gain, d):
    """∂δ1'/∂δ1 at the sagittal gait δ2 = d of 3D-SLIP with placement β1 = G cos δ2 sin δ1
    (β1 = −G v_x, docs/conventions.md), by a fourth-order difference of the Appendix map."""
    return _richardson(lambda t: appendix_map([t, d], 10.0, beta1=gain * np.cos(d) * np.sin(t))[0],
                       0.0, 1e-4)


def test_gain_window_from_the_appendix():
    # route: the Appendix map with β1 set by the placement law, brentq on the ±1 crossings
    lower, upper = _slip_fixed_point(10.0, "lower"), _slip_fixed_point(10.0, "upper")
    lo = brentq(lambda G: _out_of_plane_appendix(G, lower) - 1, 0.5, 2.0, xtol=1e-12)
    hi = brentq(lambda G: _out_of_plane_appendix(G, lower) + 1, 15.0, 20.0, xtol=1e-12)
    assert (lo, hi) == pytest.approx(GAIN_WINDOW_LOWER, abs=1e-7)
    lo_u = brentq(lambda G: _out_of_plane_appendix(G, upper) - 1, 0.5, 3.0, xtol=1e-12)
    hi_u = brentq(lambda G: _out_of_plane_appendix(G, upper) + 1, 3.0, 8.0, xtol=1e-12)
    assert (lo_u, hi_u) == pytest.approx(GAIN_WINDOW_UPPER_OUT_OF_PLANE, abs=5e-5)
    # placement leaves the sagittal gait alone: the in-plane eigenvalue is eq. (20)'s
    assert eigenvalues_eq20(upper, 10.0)[1] == pytest.approx(1.6754, abs=5e-5)


def test_gain_window_by_continuation():
    # regression of examples/sweep_gain.py's run; the Appendix route above reproduces it
    for branch, window, tol in (("lower", GAIN_WINDOW_LOWER, 1e-7),
                                ("upper", GAIN_WINDOW_UPPER_OUT_OF_PLANE, 5e-5)):
        b = hl.follow("slip3d", "placement_gain", 0.0, 25.0, branch=branch, fixed={"k": 10.0})
        assert _special(b, "+1", "out-of-plane") == pytest.approx([window[0]], abs=tol)
        assert _special(b, "flip", "out-of-plane") == pytest.approx([window[1]], abs=tol)
        assert np.ptp(b.in_plane[:, 0, 0].real) < 1e-9  # placement moves only the out-of-plane one


# ---------------------------------------------------------------- the k = 10 table

@pytest.mark.parametrize("model,branch", list(K10_TABLE))
def test_k10_table(model, branch):
    d2, lam_in, lam_out, rho = K10_TABLE[model, branch]
    m = hl.preset(model, branch=branch) if model == "roach" else hl.preset(model)
    gait = hl.find_gait(m) if model == "roach" else hl.find_gait(m, branch=branch)
    # regression of hopperlab's gaits, to the documentation's six decimals
    assert gait.delta2 == pytest.approx(d2, abs=5e-7)
    assert gait.spectral_radius == pytest.approx(rho, abs=5e-7)
    if lam_in is not None:
        assert gait.in_plane[0].real == pytest.approx(lam_in, abs=5e-7)
        assert gait.out_of_plane.real == pytest.approx(lam_out, abs=5e-7)
    if model in ("slip3d", "rhex", "roach"):
        # route: the Appendix's fixed point (the roach retraces 3D-SLIP's gait) and eq. (20)
        d = _slip_fixed_point(10.0, branch)
        assert d2 == pytest.approx(d, abs=5e-7)
        if lam_in is not None:
            assert lam_in == pytest.approx(eigenvalues_eq20(d, 10.0)[1], abs=5e-7)
        if model == "slip3d":
            assert lam_out == pytest.approx(eigenvalues_eq20(d, 10.0)[0], abs=5e-7)


def test_the_pages_print_the_pinned_numbers():
    """The k = 10 tables of the home page and the hoppers page, and the special points and
    stable intervals of the hoppers page, are the numbers pinned above (which the tests in
    this file check by independent routes): a page cannot drift from what is checked."""
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    home, hoppers = ((docs / n).read_text(encoding="utf-8") for n in ("index.md", "hoppers.md"))
    names = {"3D-SLIP": "slip3d", "kangaroo": "kangaroo", "RHex": "rhex", "roach": "roach"}
    rows = {}
    for line in hoppers.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 7 and cells[0] in names and cells[1] in ("lower", "upper"):
            rows[names[cells[0]], cells[1]] = cells[2:6]
    text = {}
    for line in home.splitlines():
        cells = line.split()
        if len(cells) >= 8 and cells[0] in names.values() and cells[1] in ("lower", "upper"):
            text[cells[0], cells[1]] = [cells[3], cells[4], cells[5], cells[6]]
    assert set(rows) == set(text) == set(K10_TABLE)
    for key, (d2, lin, lout, rho) in K10_TABLE.items():
        want = [f"{d2:.6f}", "mixed" if lin is None else f"{lin:+.6f}",
                "mixed" if lout is None else f"{lout:+.6f}", f"{rho:.6f}"]
        assert text[key] == want, key
        assert [c.replace("−", "-") for c in rows[key]] == want, key
    for value in (SLIP_FLIP, SLIP_FOLD, KANGAROO_FLIP, KANGAROO_FOLD):
        assert f"{value:.10f}" in hoppers
    assert f"{KANGAROO_PLUS1_UPPER:.7f}" in hoppers
    assert all(f"{v:.7f}" in hoppers for v in RHEX_OUT_FLIPS_UPPER)
    for lower, upper in STABLE.values():
        for a, b in lower + upper:
            assert f"[{a:.6f}, {b:.6f}]" in hoppers
