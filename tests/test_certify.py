"""The certificate that a hopper has no gait, shown against a neighbour's full scan
(``maps.discovery.certify``): against residuals whose roots are known in closed form, where
roots appear at a fold, on an island, beside a failing interval that moves, and in a window
that opens inside one; and atlases computed with it against the same atlases computed with a
full scan at every point."""

import math

import numpy as np
import pytest

import hopperlab.atlases.grid as grid_module
import hopperlab.maps.gait as gait_module
from hopperlab.atlases.run import atlas
from hopperlab.maps.discovery import COARSE, MARGIN, certify, scans

LO, HI = 0.0, math.pi / 2
certificates = gait_module.sagittal_certificates


def family(F):
    """``evaluate(k, d)`` for the hoppers ps[k] of a residual F(d, p), which returns a
    number or a failure reason (str)."""
    def make(ps):
        def evaluate(k, d):
            got = [F(float(di), ps[int(ki)]) for ki, di in zip(k, d)]
            values = np.array([math.nan if type(v) is str else v for v in got])
            return values, [v if type(v) is str else None for v in got]
        return evaluate
    return make


def check(F, p_ref, ps):
    """Each p's certificate against p_ref's full scan, beside p's own full scan: a
    certificate is never given where the full scan finds a root. Returns which held."""
    make = family(F)
    ref, = scans(make([p_ref]), 1, LO, HI)
    assert not ref.roots
    got = certify(make(list(ps)), [ref] * len(ps))
    own = scans(make(list(ps)), len(ps), LO, HI)
    for p, c, s in zip(ps, got, own):
        if c is not None:
            assert not s.roots, (p, s.roots)
            assert c.certified and not c.roots and c.evaluations < s.evaluations / 2
    return [c is not None for c in got], [bool(s.roots) for s in own]


def test_a_fold_is_certified_far_from_it_and_never_across_it():
    # F = (d − 0.6)² + (p − 0.3)/2: two roots for p < 0.3, none beyond (route: the closed
    # form). Against p = 0.5 (smallest |F| 0.1): p within MARGIN · 0.1 / 0.5 = 0.1 of it
    # holds, p across the fold never
    F = lambda d, p: (d - 0.6) ** 2 + (p - 0.3) / 2  # noqa: E731
    ps = [0.2, 0.29, 0.31, 0.35, 0.42, 0.45, 0.5, 0.55, 0.58, 0.62, 0.7, 0.9]
    held, rooted = check(F, 0.5, ps)
    assert rooted == [p < 0.3 for p in ps]
    assert held == [0.42 <= p <= 0.58 for p in ps]


@pytest.mark.parametrize("width", [0.01, 0.004])
def test_an_island_of_roots_on_the_references_own_dip_is_refused(width):
    # a dip at d0, half-way between two coarse samples (0.018 rad from each, where it is
    # e^-3.2 or e^-20 deep), that reaches below zero for |p − 0.5| < 0.05 · √ln 2: two roots
    # there, none elsewhere (route: the closed form). The reference at p = 0.35 has the dip
    # too, 0.1 · e^-9 deep, which its scan refines as a local minimum: the certificate samples
    # it and refuses every p of the island
    d0 = LO + 21.5 * COARSE * (HI - LO) / 301

    def F(d, p):
        return 0.05 - 0.1 * math.exp(-((d - d0) / width) ** 2 - ((p - 0.5) / 0.05) ** 2)
    ps = np.linspace(0.36, 0.64, 29)
    held, rooted = check(F, 0.35, ps)
    assert any(rooted) and not any(h and r for h, r in zip(held, rooted))
    assert held[0]  # beside the reference it holds


def test_a_root_beside_a_moving_failing_edge():
    # strides fail above e(p) = 1.1 − 0.004 p (a reversal); F = 0.3 − p (d − 0.7) has a
    # root at 0.7 + 0.3/p, inside the working interval once it lies below e(p), for p a
    # little above 0.75 (route: the closed form). The edge moves within its zone
    def F(d, p):
        if d > 1.1 - 0.004 * p:
            return "reversal"
        return 0.3 - p * (d - 0.7)
    ps = np.linspace(0.3, 0.9, 25)
    held, rooted = check(F, 0.3, ps)
    assert rooted == [0.7 + 0.3 / p < 1.1 - 0.004 * p for p in ps]
    assert held[0] and not any(h and r for h, r in zip(held, rooted))


def test_a_working_window_opening_inside_a_failing_interval_is_refused():
    # strides fail on (1.0, π/2) but for a window [1.2, 1.2 + w(p)] that opens at p = 0.5 and
    # widens by 0.2 rad per unit p; F = 0.2 − 10 (d − 1.2) there, a root at d = 1.22 once the
    # window is wider than 0.02 (route: the closed form). A window as wide as COARSE grid
    # cells holds a coarse sample: from there on the certificate is refused
    def F(d, p):
        w = 0.2 * (p - 0.5)
        if d > 1.0 and not (1.2 <= d <= 1.2 + w):
            return "reversal"
        return 1.5 - d if d <= 1.0 else 0.2 - 10 * (d - 1.2)
    ps = np.linspace(0.3, 1.2, 46)
    held, rooted = check(F, 0.3, ps)
    cell = (HI - LO) / 301
    wide = [0.2 * (p - 0.5) >= COARSE * cell for p in ps]
    assert any(rooted)
    assert not any(h and w for h, w in zip(held, wide))
    assert not any(h and r for h, r in zip(held, rooted))


def test_a_dip_where_a_failing_edge_withdrew_is_refused():
    # the edge of the failing strides moves out by 5 cells, and where they now work F dips
    # to −0.05 between two grid points (narrower than a cell): two roots there (route: the
    # full scan, which refines the minimum of |F| at the grid point beside the dip). Every
    # grid point keeps |F| above the margin, so only the shape of |F| on the new samples
    # (a local minimum) refuses the certificate
    cell = (HI - LO) / 301
    grid = np.linspace(LO, HI, 302)
    edge, x0 = grid[200] + 0.5 * cell, grid[202] + 0.45 * cell

    def F(d, p):
        if d > edge + p * 5 * cell:
            return "reversal"
        return 0.1 - 0.15 * p * math.exp(-((d - x0) / (0.42 * cell)) ** 2)
    held, rooted = check(F, 0.0, [0.0, 1.0])
    assert rooted == [False, True] and held == [True, False]


def test_infinite_or_mostly_failing_references_are_not_used():
    # an infinite residual at the reference would make D = inf − inf = NaN, which compares
    # false with any bound; a reference whose strides fail over 90 % of the range decides
    # the status by its failures' detail: neither serves, and the full scan decides
    dip = lambda d, p: 0.1 - 0.2 * p * math.exp(-((d - 0.8) / 0.03) ** 2)  # noqa: E731
    with_inf = lambda d, p: math.inf if d < 1e-10 else dip(d, p)  # noqa: E731
    held, rooted = check(with_inf, 0.0, [0.0, 1.0])
    assert rooted == [False, True] and held == [False, False]
    mostly = lambda d, p: "reversal" if d > 0.1 else 0.1 + 0.0 * p  # noqa: E731
    held, rooted = check(mostly, 0.0, [0.0, 0.01])
    assert rooted == [False, False] and held == [False, False]


def test_a_certificate_states_the_full_scans_failures():
    # a failing interval whose edge moves: the certified scan's failing intervals are the
    # full scan's, their ends located to the bisection's 1e-9 rad (route: the full scan);
    # here the edge lies in an end cell of the grid
    F = lambda d, p: "reversal" if d > 1.5692307 + 1e-6 * p else 0.3 - 0.1 * d  # noqa: E731
    make = family(F)
    ref, = scans(make([0.0]), 1, LO, HI)
    got, = certify(make([1.0]), [ref])
    own, = scans(make([1.0]), 1, LO, HI)
    assert got is not None and not own.roots
    assert [f[2] for f in got.failures] == [f[2] for f in own.failures] == ["reversal"]
    assert np.allclose([f[:2] for f in got.failures], [f[:2] for f in own.failures],
                       rtol=0, atol=2e-9)


def test_the_margin_is_what_the_docstring_says():
    # F = 0.2 + c (p − p_ref), D = c (p − p_ref) exactly, flat in d (no interpolation error):
    # the certificate holds while |D| ≤ MARGIN · 0.2 (route: arithmetic)
    F = lambda d, p: 0.2 + 0.5 * (p - 0.0)  # noqa: E731
    bound = MARGIN * 0.2 / 0.5
    ps = [bound * f for f in (0.5, 0.99, 1.01, 2.0)]
    held, _ = check(F, 0.0, ps)
    assert held == [True, True, False, False]


GRIDS = [  # (hopper, axes, at least this many certificates held)
    ("kangaroo", {"k": np.linspace(5.0, 14.0, 80), "beta2": np.radians(np.linspace(62, 82, 6))},
     5),
    ("slip3d", {"k": np.linspace(5.0, 14.0, 60), "beta2": np.radians([62.0, 66.0, 70.0])}, 5),
    ("rhex", {"k": np.linspace(5.0, 14.0, 60), "beta2": np.radians([63.0, 67.0])}, 5),
    ("roach", {"k": np.linspace(5.0, 14.0, 30), "beta2": np.radians([62.0, 68.0])}, 5),
    ("kangaroo", {"k": np.linspace(5.0, 14.0, 40), "beta2": np.radians([64.0, 70.0]),
                  "D": [0.1, 0.6]}, 5),
    # along β2 the gaits appear, and at k = 2.5 the upper branch leaves and comes back; the
    # residual moves fast with β2 here, and the full scans decide
    ("kangaroo", {"beta2": np.radians(np.linspace(40.0, 89.0, 60)), "k": [2.5, 6.0]}, 0),
]


@pytest.mark.parametrize("name,axes,least", GRIDS, ids=[f"{n}-{'x'.join(a)}" for n, a, _ in GRIDS])
def test_an_atlas_with_certificates_is_the_atlas_with_a_full_scan_everywhere(name, axes, least,
                                                                             monkeypatch):
    # route: the same atlas with every discovery a full scan (the certificate switched off):
    # every variable the same, bit for bit, the gaitless points many and certificates held
    held = []

    def counted(problems, refs, heading=0.0):
        out = certificates(problems, refs, heading)
        held.extend(c is not None for c in out)
        return out
    monkeypatch.setattr(gait_module, "sagittal_certificates", counted)
    fast = atlas(name, axes)
    assert sum(held) >= least
    monkeypatch.setattr(grid_module, "CERTIFY", False)
    full = atlas(name, axes)
    assert int((full.status.values == grid_module.NO_GAIT).sum()) >= 10
    for v in full.data_vars:
        assert np.array_equal(fast[v].values, full[v].values, equal_nan=True), v
