"""Independent validation of sagittal gait discovery: ``hl.find_gaits`` / ``hl.find_gait``
against ``planar_slip`` (tests/planar_slip.py), a planar-SLIP route in plain numpy + scipy
(solve_ivp DOP853 at rtol = atol = 1e-13 with a liftoff event, closed-form flight) that imports
nothing from hopperlab and finds every fixed point in (0, β2) by its own skeptical scan.

What is compared, at every point: the number of forward sagittal gaits, each δ2 (1e-8), the
in-plane eigenvalue (1e-6 of the reference's chain-rule/finite-difference value, relative
when |λ| > 1: a gait 1.2e-9 rad below a no_touchdown edge has λ = −4738.63, and the reference's
own value moves by 1.7e-3 (3.6e-7 relative) between integration tolerances 1e-12 … 3e-14),
δ1 = 0, v = 1 and the branch labels ("lower" = smallest δ2, "upper" = largest; a lone gait by its
eigenvalue: < 1 lower, > 1 upper), and ``find_gait(branch=...)`` including its GaitNotFound.

The grid (test_grid): 3D-SLIP with and without gravity in stance, k̃ ∈ {2, 3, 5, 8, 12, 20, 30},
g̃ ∈ {0.2, 0.3, 0.4}, β2 ∈ {55°, 62°, 68°, 72° (= 2π/5), 75°} above the ground: 210 points,
plus 2 points (k_t ∓ 1e-3) at each transition k_t (planar_slip_grid.GRID_TRANSITIONS) where
the gait count changes (folds, and the lower gait leaving through δ2 = 0 with gravity in
stance), located by bisecting the reference's gait count in k: 86 points, 296 in all. 0, 1
(upper only) and 2 gaits all occur, upper gaits on islands between no_touchdown and reversal with eigenvalues up
to ~200, and lower gaits down to δ2 ~ 1.5e-5 with eigenvalues down to −4739.

The reference's answers on the grid are kept in tests/data/planar_slip_grid.json (written by
``python tests/planar_slip_grid.py``, 7 min of scipy strides on one core): the grid compares
hopperlab with them (~15 ms per find_gaits), and a sample of 12 points is recomputed by the
reference in every run and must equal the file (test_the_grid_file_is_the_reference_route).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import hopperlab as hl
import planar_slip as ps
import planar_slip_grid as grid

B72 = 2.0 * math.pi / 5.0  # the paper's β2 = 72°
D2_TOL = 1e-8
EIG_TOL = 1e-6


def slip(k, g=0.4, beta2=B72, stance_gravity=False):
    return hl.preset("slip3d", k=k, g=g, beta2=beta2, stance_gravity=stance_gravity)


def hl_stride(P, d2):
    """hopperlab's reduced map at (δ1, δ2) = (0, d2): (δ1', δ2') or the failure reason."""
    try:
        return P(np.array([0.0, d2])), None
    except hl.StrideFailure as e:
        return None, e.reason


def ref_stride(R, d2):
    try:
        return R.stride(d2), None
    except ps.Failure as e:
        return None, e.reason


def expected_labels(ref):
    if not ref:
        return []
    if len(ref) == 1:
        return ["lower" if ref[0][1] < 1.0 else "upper"]
    return ["lower"] + [None] * (len(ref) - 2) + ["upper"]


def assert_same_gaits(model, found, ref, *, d2_tol=D2_TOL, eig_tol=EIG_TOL, n_in_plane=None):
    """hopperlab's gaits ``found`` against the reference list [(δ2, eigenvalue), ...]."""
    where = f"{model.name} k={model.k!r} g={model.g!r} beta2={model.beta2!r} " \
            f"stance_gravity={model.stance_gravity}"
    got = [g.delta2 for g in found]
    assert len(found) == len(ref), \
        f"{where}: hopperlab finds δ2 = {got}, the reference {[r[0] for r in ref]}"
    assert got == sorted(got), f"{where}: not ascending in δ2: {got}"
    for g, (d2, lam), label in zip(found, ref, expected_labels(ref)):
        assert abs(g.delta2 - d2) <= d2_tol, f"{where}: δ2 {g.delta2!r} vs reference {d2!r}"
        assert abs(g.delta1) <= 1e-12 and g.v == pytest.approx(1.0, abs=1e-12), where
        assert np.isfinite(g.residual) and g.residual <= 1e-9, f"{where}: residual {g.residual}"
        lam_hl = np.atleast_1d(np.asarray(g.in_plane, dtype=float))
        if n_in_plane is not None:
            assert lam_hl.size == n_in_plane, f"{where}: in_plane = {lam_hl}"
        assert np.all(np.abs(lam_hl - lam) <= eig_tol * max(1.0, abs(lam))), \
            f"{where}: δ2 = {d2:.10f}: in-plane {lam_hl} vs reference {lam!r}"
        if label is not None:
            assert g.branch == label, \
                f"{where}: δ2 = {d2:.10f} labelled {g.branch!r}, not {label!r}"
        else:
            assert g.branch not in ("lower", "upper"), f"{where}: a middle gait is {g.branch!r}"


def assert_find_gait_agrees(model, ref, d2_tol=D2_TOL):
    """find_gait(branch=...) returns the first / last gait, or raises GaitNotFound saying none."""
    labels = expected_labels(ref)
    for branch in ("lower", "upper"):
        want = [r for r, lab in zip(ref, labels) if lab == branch]
        if want:
            g = hl.find_gait(model, branch=branch)
            assert abs(g.delta2 - want[0][0]) <= d2_tol and g.branch == branch
        else:
            with pytest.raises(hl.GaitNotFound) as e:
                hl.find_gait(model, branch=branch)
            assert isinstance(e.value, ValueError)
            assert re.search(r"\bno\b.*\bgait\b", str(e.value), re.I), str(e.value)


# ============================================================================================
# 1. Stride by stride: the reference and hl.StrideMap share their conventions
# ============================================================================================
STRIDE_CASES = [
    # (preset, preset kwargs, reference kwargs)
    ("slip3d", dict(k=10.0), {}),
    ("slip3d", dict(k=2.0), {}),                                 # no_touchdown over most of δ2
    ("slip3d", dict(k=9.548, g=0.3747, beta2=math.radians(70), stance_gravity=True), {}),
    ("slip3d", dict(k=20.0, g=0.2, beta2=math.radians(60), stance_gravity=True), {}),
    ("slip3d", dict(k=2.0, beta2=B72, stance_gravity=True), {}),  # ground, reversal, island
    ("rhex", dict(k=10.0), {}),                                   # three legs at the origin
    ("kangaroo", dict(k=10.0), dict(D=0.35, stiffness=1.15)),
    ("kangaroo", dict(k=6.0, g=0.3, stance_gravity=True), dict(D=0.35, stiffness=1.15)),
]
STRIDE_D2 = [1e-6, 0.0206849887, 0.05, 0.17, 0.3, 0.5, 0.737, 0.9, 1.0, 1.1, 1.13, 1.15,
             1.186, 1.1905190295, 1.192, 1.2, 1.25, 1.3, 1.5]


@pytest.mark.parametrize("name,kw,rkw", STRIDE_CASES,
                         ids=[f"{n}-{'-'.join(f'{a}{b:.4g}' for a, b in kw.items())}"
                              for n, kw, _ in STRIDE_CASES])
def test_reference_stride_matches_stridemap(name, kw, rkw):
    m = hl.preset(name, **kw)
    P = hl.StrideMap(m)
    R = ps.Planar(m.k, m.g, m.beta2, m.stance_gravity, **rkw)
    n_ok = 0
    for d2 in STRIDE_D2:
        (h, hr), (r, rr) = hl_stride(P, d2), ref_stride(R, d2)
        assert hr == rr, f"δ2 = {d2}: hopperlab {hr or h}, reference {rr or r}"
        if r is not None:
            n_ok += 1
            assert abs(h[0]) <= 1e-12, f"δ2 = {d2}: δ1' = {h[0]} off the sagittal plane"
            assert abs(h[1] - r) <= 1e-10, f"δ2 = {d2}: δ2' {h[1]!r} vs reference {r!r}"
    assert n_ok >= 2


def test_backward_bounce_is_a_reversal_failure_in_both():
    # REVERSAL: a steep touchdown bounces the body backwards (δ1' = ±π in 3D).
    # docs/conventions.md calls that a failure, never a stride.
    m = slip(10.0)
    R = ps.Planar(m.k, m.g, m.beta2, False)
    t_lo, s_lo = R.stance(1.2)
    assert s_lo[2] < 0.0  # ẏ at liftoff: the body moves backwards
    assert ref_stride(R, 1.2) == (None, "reversal")
    with pytest.raises(hl.StrideFailure) as e:  # REVERSAL
        hl.StrideMap(m)(np.array([0.0, 1.2]))
    assert e.value.reason == "reversal"  # REVERSAL
    # and the reversal edge is the same in both (the reference's edge, bisected to 1e-9)
    lo, hi = 1.1, 1.2
    while hi - lo > 1e-10:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ref_stride(R, mid)[0] is not None else (lo, mid)
    P = hl.StrideMap(m)
    assert hl_stride(P, lo - 1e-8)[0] is not None
    assert hl_stride(P, hi + 1e-8)[1] == "reversal"


def test_reference_self_consistency():
    """The reference against itself: tolerance, energy, the two eigenvalue routes, and no
    forward stride at δ2 ≥ β2 (so (0, β2) holds every gait)."""
    for args in [(10.0, 0.4, B72, False), (2.0, 0.4, B72, False),
                 (9.548, 0.3747, math.radians(70), True), (30.0, 0.2, math.radians(55), True)]:
        A, B = ps.Planar(*args), ps.Planar(*args, rtol=2.5e-14, atol=2.5e-14)
        for d2 in np.linspace(0.001, args[2] - 0.01, 15):
            try:
                a, v, _, _ = A.stride_full(d2)
            except ps.Failure:
                continue
            assert abs(a - B.stride(d2)) <= 1e-11
            _, z, vy, vz = A.stance(d2)[1]
            gs = args[1] if args[3] else 0.0  # stance energy ½|v|² + g_s z + spring, at rest at LO
            assert abs(0.5 * (vy * vy + vz * vz) + gs * z - 0.5 - gs * math.sin(args[2])) <= 1e-12
            if args[3]:  # gravity in stance: energy is conserved over the stride, v' = 1
                assert abs(v - 1.0) <= 1e-12
            # (gravity-free stance: v' = √(1 + 2g(z_LO − sin β2)) ≠ 1 off a gait; the reduced
            # map, hopperlab's and this one, ignores v'; at a gait z_LO = sin β2 and v' = 1)
        for d2 in np.linspace(args[2], math.pi / 2 - 1e-3, 12):
            assert ref_stride(A, d2)[0] is None
    # the eigenvalue: chain rule (stance difference + exact flight) vs a Richardson pair of
    # differences of the whole map, at gaits well away from any failure edge
    for args in [(10.0, 0.4, B72, False), (12.0, 0.2, B72, True)]:
        gaits, _ = ps.sagittal_gaits(*args)
        assert len(gaits) == 2
        P = ps.Planar(*args)
        for x, lam in gaits:
            assert abs(P.stride_full(x)[1] - 1.0) <= 1e-11  # v' = 1 at a gait
            assert abs(lam - P.eigenvalue(x, h=2e-5)) <= 1e-8
            assert abs(lam - P.eigenvalue_fd(x)) <= 1e-7


def test_reference_scan_resolution_does_not_matter():
    """Coarser and finer scans find the same gaits on hard cases (a fold, a lower gait beside a
    no_touchdown edge, a gait on an island between no_touchdown and reversal, a lower gait at
    δ2 ~ 1e-4)."""
    for args in [(13.1867, 0.4, B72, False), (9.548, 0.3747, math.radians(70), True),
                 (2.0, 0.4, B72, True), (2.4752040, 0.3, math.radians(55), True)]:
        a, _ = ps.sagittal_gaits(*args, n_scan=60)
        b, _ = ps.sagittal_gaits(*args, n_scan=337)
        assert len(a) == len(b) and np.allclose([x for x, _ in a], [x for x, _ in b],
                                                rtol=0, atol=1e-12), (args, a, b)


# ============================================================================================
# 2. The validation grid
# ============================================================================================
GRID = [pytest.param(*point[1:], id=point[0]) for point in grid.GRID]
REFERENCE = grid.load()  # the planar-SLIP route's answer at every grid point (see planar_slip_grid)
SAMPLE = grid.GRID[::25]  # recomputed by the route in every run


@pytest.mark.parametrize("point", SAMPLE, ids=[p[0] for p in SAMPLE])
def test_the_grid_file_is_the_reference_route(point):
    """The file's answers are the reference's own, recomputed here: the same gaits, δ2 to
    1e-11 and eigenvalues to 1e-7 relative (on another CPU the route rounds differently, and
    its eigenvalue is a difference quotient with h = 1e-5, which amplifies that rounding)."""
    live, kept = grid.reference(point), REFERENCE[point[0]]
    assert live["gave_up"] == kept["gave_up"] == []
    assert len(live["gaits"]) == len(kept["gaits"]), (live, kept)
    for (d2, lam), (d2k, lamk) in zip(live["gaits"], kept["gaits"]):
        assert abs(d2 - d2k) <= 1e-11 and abs(lam - lamk) <= 1e-7 * max(1.0, abs(lam))


@pytest.mark.parametrize("k,g,b,sg", GRID)
def test_grid(k, g, b, sg, request):
    """hopperlab against the planar-SLIP route's answer at the point (planar_slip_grid)."""
    answer = REFERENCE[request.node.callspec.id]
    assert answer["gave_up"] == []
    ref = [tuple(gait) for gait in answer["gaits"]]
    m = slip(k, g, grid.beta_of(b), sg)
    found = hl.find_gaits(m)
    assert_same_gaits(m, found, ref, n_in_plane=1)
    assert_find_gait_agrees(m, ref)


# ============================================================================================
# 3. The hard cases
# ============================================================================================
def test_hard_case_a_gravity_free_k2_two_gaits():
    # (a) 3D-SLIP, gravity-free stance, k = 2, β2 = 2π/5, g = 0.4: two gaits; the lower one
    # sits 1.06e-3 rad below the edge where strides start to fail (no_touchdown).
    ref, info = ps.sagittal_gaits(2.0, 0.4, B72, False)
    assert len(ref) == 2
    assert abs(ref[0][0] - 0.0215276069208) <= 1e-10   # planar_slip route
    assert abs(ref[1][0] - 1.1958999245159) <= 1e-10   # planar_slip route
    edges = [(v, r) for v, f, r in info.edges if v < 0.1]
    assert len(edges) == 1 and edges[0][1] == "no_touchdown"
    assert abs(edges[0][0] - 0.0225889756) <= 1e-8     # planar_slip route (bisected edge)
    m = slip(2.0)
    assert_same_gaits(m, hl.find_gaits(m), ref)
    assert_find_gait_agrees(m, ref)


def test_hard_case_b_stance_gravity_classic_running_slip():
    # (b) k̃ = 9.548, g̃ = 0.3747, β2 = 70° above the ground (angle of attack 20° from the
    # vertical by docs/conventions.md: π/2 − β2), gravity in stance.
    b70 = math.radians(70)
    ref, info = ps.sagittal_gaits(9.548, 0.3747, b70, True)
    assert len(ref) == 2
    # planar_slip route: the lower gait is 0.0206849888, not the issue's 0.020707; that value
    # is the gait at the unrounded g̃ = g k̃ m / k = 9.81·9.548·80/20000 = 0.37466352 (m = 80 kg,
    # k = 20 kN/m, L0 = 1 m), where the route gives 0.0207062573: g̃ rounded to 4 digits moves
    # this steep lower gait (eigenvalue −4.55) by 2.1e-5.
    assert abs(ref[0][0] - 0.0206849887574) <= 1e-10  # planar_slip route
    assert abs(ref[0][1] - -4.552065561) <= 1e-6        # planar_slip route
    issue, _ = ps.sagittal_gaits(9.548, 9.81 * 9.548 * 80 / 20000, b70, True)
    assert abs(issue[0][0] - 0.020707) <= 1e-6
    # strides fail (no_touchdown) just above: the edge is at δ2 = 0.0229661 (planar_slip)
    edges = [(v, f, r) for v, f, r in info.edges if v < 0.1]
    assert len(edges) == 1 and edges[0][2] == "no_touchdown"
    edge = edges[0][0]
    assert abs(edge - 0.0229660660) <= 1e-8             # planar_slip route
    m = slip(9.548, 0.3747, b70, True)
    P, R = hl.StrideMap(m), ps.Planar(9.548, 0.3747, b70, True)
    for d2 in (edge + 1e-7, edge + 1e-4, 0.0235, 0.05):
        assert hl_stride(P, d2)[1] == "no_touchdown" and ref_stride(R, d2)[1] == "no_touchdown"
    # valid just below; 1e-7 below the edge δ2' ~ √(distance) amplifies any integration error
    # (both routes agree to 1e-9 there only), so the values are compared further down
    assert hl_stride(P, edge - 1e-7)[0] is not None and ref_stride(R, edge - 1e-7)[0] is not None
    for d2 in (edge - 1e-4, edge - 1e-3):
        assert abs(hl_stride(P, d2)[0][1] - ref_stride(R, d2)[0]) <= 1e-10
    assert_same_gaits(m, hl.find_gaits(m), ref)
    assert_find_gait_agrees(m, ref)


def test_hard_case_c_two_gaits_beside_the_fold():
    # (c) gravity-free 3D-SLIP at β2 = 2π/5: the fold is at k = 13.1867929452 (the Appendix's
    # analytic map, as published in the brief); the reference locates it independently.
    ref, _ = ps.sagittal_gaits(13.18, 0.4, B72, False)
    k_fold = ps.fold_k(0.4, B72, False, 13.18, 13.19, window=(ref[0][0], ref[1][0]))
    assert abs(k_fold - 13.1867929452) <= 1e-9
    ref, info = ps.sagittal_gaits(13.1867, 0.4, B72, False)
    assert len(ref) == 2
    assert abs(ref[0][0] - 0.40899048989) <= 1e-9  # planar_slip route
    assert abs(ref[1][0] - 0.41199685639) <= 1e-9  # planar_slip route
    assert ref[0][1] < 1.0 < ref[1][1]
    m = slip(13.1867)
    assert_same_gaits(m, hl.find_gaits(m), ref)
    assert_find_gait_agrees(m, ref)
    # just above the fold there is none (the residual's hump stays 1.9e-7 above zero)
    ref, _ = ps.sagittal_gaits(13.1868, 0.4, B72, False)
    assert ref == []
    m = slip(13.1868)
    assert len(hl.find_gaits(m)) == 0
    assert_find_gait_agrees(m, ref)


@pytest.mark.parametrize("k,g,b,d2_low", [
    # planar_slip route: k = k_t + 1e-3 past a transition k_t (grid.GRID_TRANSITIONS) where the
    # lower gait enters through δ2 = 0; it lives in a sliver (0, edge) of valid strides below a
    # no_touchdown band
    (2.475204, 0.3, 55, 1.16486702e-4),     # edge 1.16521e-4, eigenvalue −1671.56
    (11.4620498, 0.4, 72, 2.69327106e-5),   # edge 2.69357e-5, eigenvalue −3837.17
])
def test_hard_case_d_lower_gait_in_a_sliver_beside_delta2_zero(k, g, b, d2_low):
    beta2 = grid.beta_of(b)
    ref, info = ps.sagittal_gaits(k, g, beta2, True)
    assert len(ref) == 2 and abs(ref[0][0] - d2_low) <= 1e-12 and ref[0][1] < -1000
    edge = min(v for v, f, r in info.edges)
    assert 0 < edge - ref[0][0] < 1e-7
    assert [r for v, f, r in info.edges if v == edge] == ["no_touchdown"]
    m = slip(k, g, beta2, True)
    # hopperlab's own stride map has the fixed point there (its residual changes sign across it)
    P = hl.StrideMap(m)
    lo, hi = hl_stride(P, 0.5 * d2_low)[0], hl_stride(P, d2_low + 0.5 * (edge - d2_low))[0]
    assert (lo[1] - 0.5 * d2_low) * (hi[1] - d2_low - 0.5 * (edge - d2_low)) < 0
    assert hl_stride(P, 2 * edge)[1] == "no_touchdown"
    assert_same_gaits(m, hl.find_gaits(m), ref, n_in_plane=1)
    assert_find_gait_agrees(m, ref)


@pytest.mark.parametrize("b", [55, 72])
def test_lone_gait_below_one_is_lower(b):
    # Below the grid's k range, gravity-free k = 1: only the lower gait exists (planar_slip
    # route: δ2 = 0.0755 at β2 = 55°, 0.0103 at 72°; the upper one appears between k = 1 and
    # 1.5), so the label rule for a lone gait is exercised on the "lower" side too.
    ref, _ = ps.sagittal_gaits(1.0, 0.4, grid.beta_of(b), False)
    assert len(ref) == 1 and ref[0][1] < 1.0
    m = slip(1.0, 0.4, grid.beta_of(b), False)
    assert_same_gaits(m, hl.find_gaits(m), ref, n_in_plane=1)
    assert_find_gait_agrees(m, ref)


# ============================================================================================
# 4. RHex and the kangaroo within 1e-6 of their folds
# ============================================================================================
def _near_fold_d2_tol(ref):
    """Beside a fold a root is ill-conditioned: a map error ε moves it by ε/|λ − 1|, and here
    |λ − 1| ~ 3.4e-4. With the two routes' strides within ~3e-12 of each other at k ≈ 13 (test
    1) allow 3e-12 / |λ − 1| (≈ 9e-9), never less than 1e-8; seen: 1.1e-9 (RHex, 3D-SLIP),
    2.2e-9 (kangaroo)."""
    return max(D2_TOL, max(3e-12 / abs(lam - 1.0) for _, lam in ref))


@pytest.fixture(scope="module")
def slip_fold():
    ref, _ = ps.sagittal_gaits(13.18, 0.4, B72, False)
    return ps.fold_k(0.4, B72, False, 13.18, 13.19, window=(ref[0][0], ref[1][0]))


@pytest.mark.parametrize("name", ["rhex", "slip3d"])
def test_rhex_beside_its_fold(slip_fold, name):
    # RHex's sagittal dynamics are 3D-SLIP's: three legs of k/3 at the origin, the hip spring
    # idle at x = 0. So its fold is 3D-SLIP's, k = 13.1867929452 (Appendix map, and the
    # planar_slip route to 1e-9).
    assert abs(slip_fold - 13.1867929452) <= 1e-9
    k = slip_fold - 1e-6
    ref, _ = ps.sagittal_gaits(k, 0.4, B72, False)
    assert len(ref) == 2 and ref[0][1] < 1.0 < ref[1][1]
    m = hl.preset(name, k=k)
    assert_same_gaits(m, hl.find_gaits(m), ref, d2_tol=_near_fold_d2_tol(ref))
    m = hl.preset(name, k=slip_fold + 1e-6)
    assert ps.sagittal_gaits(slip_fold + 1e-6, 0.4, B72, False)[0] == []
    assert len(hl.find_gaits(m)) == 0


def test_kangaroo_beside_its_fold():
    # Kangaroo: feet at x = ±0.35, each leg 1.15 k / 2, rest length √(1 + D²). Its fold by the
    # planar_slip route (the residual's hump minimum brought to zero in k): 13.1519098928;
    # hopperlab reports 13.1519098927 — checked here, not trusted.
    kw = dict(D=0.35, stiffness=1.15)
    ref, _ = ps.sagittal_gaits(13.14, 0.4, B72, False, **kw)
    assert len(ref) == 2
    k_fold = ps.fold_k(0.4, B72, False, 13.14, 13.16, window=(ref[0][0], ref[1][0]), **kw)
    assert abs(k_fold - 13.1519098928) <= 1e-9  # planar_slip route
    ref, _ = ps.sagittal_gaits(k_fold - 1e-6, 0.4, B72, False, **kw)
    assert len(ref) == 2 and ref[0][1] < 1.0 < ref[1][1]
    m = hl.preset("kangaroo", k=k_fold - 1e-6)
    found = hl.find_gaits(m)
    assert_same_gaits(m, found, ref, d2_tol=_near_fold_d2_tol(ref))
    assert ps.sagittal_gaits(k_fold + 1e-6, 0.4, B72, False, **kw)[0] == []
    assert len(hl.find_gaits(hl.preset("kangaroo", k=k_fold + 1e-6))) == 0
