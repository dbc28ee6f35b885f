"""Atlases against routes that do not go through them: the Appendix's analytic fixed points
and eq. (20)'s closed-form eigenvalues (3D-SLIP), find_gait at sampled points, the stable
intervals and special points that pseudo-arclength continuation (follow) finds, and the
mirror symmetry and grid invariances the results must have."""

import math

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.analysis.summary import stable_intervals
from hopperlab.kernels.appendix import eigenvalues_eq20, sagittal_fixed_points
from hopperlab.atlases.grid import NO_GAIT, make_grid
from hopperlab.atlases.run import atlas

B72 = 2 * math.pi / 5


@pytest.fixture(scope="module")
def slip_atlas():
    return atlas("slip3d", {"k": np.linspace(5.0, 14.0, 10),
                            "beta2": np.radians([66.0, 70.0, 72.0, 76.0])})


def test_layout_and_attributes(slip_atlas):
    ds = slip_atlas
    assert ds.status.dims == ("k", "beta2", "branch")
    assert list(ds.branch.values) == ["lower", "upper"]
    assert ds.eigenvalues.dims == ("k", "beta2", "branch", "piece", "mode")
    assert ds.eigenvalues.dtype == np.complex128
    assert ds.k.attrs["units"] == "1" and ds.beta2.attrs["units"] == "rad"
    assert "long_name" in ds.k.attrs and "long_name" in ds.beta2.attrs
    meanings = ds.status.attrs["flag_meanings"].split()
    assert len(meanings) == len(ds.status.attrs["flag_values"])
    assert {"ok", "no_gait", "ground", "reversal", "grazing"} <= set(meanings)
    assert hl.load_model  # the model travels as TOML text
    assert 'name = "slip3d"' in ds.attrs["model_toml"] and ds.attrs["rtol"] > 0
    assert ds.attrs["hopperlab_version"] and ds.attrs["Conventions"].startswith("CF-")
    assert all("long_name" in ds[c].attrs for c in ("branch", "piece", "mode", "slot"))
    assert ds.boundary_p.attrs["units"] == "1"  # k's units: the rows run along k


def test_slip3d_gaits_equal_the_appendix(slip_atlas):
    # route: the Appendix's analytic sagittal fixed points (sweep angle by quadrature,
    # gravity-free stance is exact there) and eq. (20)'s eigenvalues
    ds = slip_atlas
    checked = 0
    for k in ds.k.values:
        for b2 in ds.beta2.values:
            roots = sagittal_fixed_points(k, b2)
            pt = ds.sel(k=k, beta2=b2)
            if len(roots) < 2:  # beyond the fold: no gait on either branch
                assert np.all(pt.status.values == NO_GAIT), (k, b2)
                continue
            for b, d2 in zip(("lower", "upper"), (roots[0], roots[-1])):
                p = pt.sel(branch=b)
                assert int(p.status) == 0
                assert abs(float(p.delta2) - d2) <= 1e-9, (k, b2, b)
                lam1, lam2 = eigenvalues_eq20(d2, k, 0.4, b2)
                assert abs(complex(p.out_of_plane.values[0]) - lam1) <= 1e-7
                assert abs(complex(p.in_plane.values[0, 0]) - lam2) <= 1e-7
                rho = max(abs(lam1), abs(lam2))
                assert abs(float(p.spectral_radius) - rho) <= 1e-7
                checked += 1
    assert checked >= 40


@pytest.mark.parametrize("name", ["kangaroo", "rhex"])
def test_values_equal_find_gait_at_sampled_points(name):
    # route: find_gait, the adaptive discovery at each point on its own (no continuation)
    ds = atlas(name, {"beta2": np.radians([64.0, 72.0, 80.0]), "k": [6.0, 11.0]})
    for b2 in ds.beta2.values:
        for k in ds.k.values:
            m = hl.preset(name, k=float(k), beta2=float(b2))
            gaits = {g.branch: g for g in hl.find_gaits(m)}
            for b in ("lower", "upper"):
                p = ds.sel(beta2=b2, k=k, branch=b)
                if b not in gaits:
                    assert int(p.status) == NO_GAIT
                    assert np.isnan(float(p.delta2))
                    continue
                g = gaits[b]
                assert int(p.status) == 0
                assert abs(float(p.delta2) - g.delta2) <= 1e-10
                assert float(p.delta1) == 0.0  # mirror symmetric: exactly sagittal
                assert abs(float(p.spectral_radius) - g.spectral_radius) <= 1e-8
                assert bool(p.stable) == (g.spectral_radius < 1)
                assert int(p.n_pieces) == len(g.stability)


@pytest.mark.parametrize("name", ["slip3d", "kangaroo", "rhex", "roach"])
def test_stable_flags_along_k_equal_follow(name):
    # route: pseudo-arclength continuation through the fold (follow), whose halves and stable
    # intervals do not come from the atlas's natural-parameter rows
    ks = np.linspace(5.0, 14.0, 37 if name != "roach" else 19)
    ds = atlas(name, {"k": ks})
    br = hl.follow(name, "k", 5.0, 14.0, branch="lower")
    for b in ("lower", "upper"):
        iv = stable_intervals(br, b)
        ks_half = br.p[br.half == b]
        for k, st, s in zip(ks, ds.stable.sel(branch=b).values, ds.status.sel(branch=b).values):
            if any(abs(k - e) < 1e-6 for lohi in iv for e in lohi):
                continue
            exists = ks_half.size and ks_half.min() - 1e-9 <= k <= ks_half.max() + 1e-9
            if not exists:
                assert s == NO_GAIT, (name, b, k)
                continue
            assert s == 0, (name, b, k)
            assert bool(st) == any(lo <= k <= hi for lo, hi in iv), (name, b, k, iv)


@pytest.mark.parametrize("name", ["kangaroo", "rhex"])
def test_boundaries_are_follows_special_points(name):
    # route: the special points follow locates along its own traced branch
    ds = atlas(name, {"k": np.linspace(5.0, 14.0, 13)})
    br = hl.follow(name, "k", 5.0, 14.0, branch="lower")
    ours = []
    for b in ("lower", "upper"):
        sub = ds.sel(branch=b)
        for kind, p in zip(sub.boundary_kind.values, sub.boundary_p.values):
            if kind >= 0:
                ours.append(p)
    theirs = [sp.p for sp in br.special if sp.kind in ("fold", "flip", "+1", "torus")]
    assert theirs
    for p in theirs:
        assert min(abs(p - q) for q in ours) <= 1e-8, (p, ours)
    for q in ours:
        assert min(abs(p - q) for p in theirs) <= 1e-8, (q, theirs)


def test_results_do_not_depend_on_blocks():
    axes = {"k": np.linspace(6.0, 13.5, 8), "beta2": np.radians([68.0, 70.0, 72.0, 74.0, 76.0])}
    one = atlas("kangaroo", axes, rows_per_block=1)
    all_ = atlas("kangaroo", axes, rows_per_block=5)
    three = atlas("kangaroo", axes, rows_per_block=3)
    for v in one.data_vars:
        assert np.array_equal(one[v].values, all_[v].values, equal_nan=True), v
        assert np.array_equal(one[v].values, three[v].values, equal_nan=True), v


def test_a_single_value_and_a_shape_axis():
    # the kangaroo's D as a row axis: each point has its own feet. At D = 0 the kangaroo is
    # 3D-SLIP with stiffness 1.15 k (two legs at the virtual foot): route, slip3d at 1.15 k
    ds = atlas("kangaroo", {"D": [0.0, 0.2, 0.35], "k": [10.0]})
    slip = hl.find_gait(hl.preset("slip3d", k=11.5), branch="lower")
    p = ds.sel(D=0.0, k=10.0, branch="lower")
    assert abs(float(p.delta2) - slip.delta2) <= 1e-10
    ref = hl.find_gait(hl.preset("kangaroo", D=0.2), branch="upper")
    assert abs(float(ds.sel(D=0.2, k=10.0, branch="upper").delta2) - ref.delta2) <= 1e-10


def test_toml_parameters_drive_an_atlas(tmp_path):
    # a model file declaring the kangaroo's half-width b: the same hopper as the preset's D
    f = tmp_path / "Splay.TOML"  # the suffix in any case
    f.write_text('k = 10.0\ng = 0.4\nbeta2 = 1.2566370614359172\n[parameters]\nb = 0.35\n'
                 's = "1.15 / 2"\n[[legs]]\nfoot = ["b", 0, 0]\nstiffness = "s"\n'
                 '[[legs]]\nfoot = ["-b", 0, 0]\nstiffness = "s"\n')
    a = atlas(str(f), {"b": [0.25, 0.35]})
    b = atlas("kangaroo", {"D": [0.25, 0.35]})
    for v in ("delta2", "spectral_radius", "status"):
        assert np.array_equal(a[v].values, b[v].values, equal_nan=True), v
    assert "[parameters]" in a.attrs["model_toml"]


def test_mirror_pair_of_beta1():
    # symmetry: β1 → −β1 mirrors the hopper (x → −x), so δ1 → −δ1 and the spectra are equal
    ds = atlas("kangaroo", {"beta1": [-0.1, 0.1], "k": [8.0, 10.0]})
    for k in (8.0, 10.0):
        a, b = ds.sel(beta1=-0.1, k=k), ds.sel(beta1=0.1, k=k)
        assert np.allclose(a.delta2.values, b.delta2.values, rtol=0, atol=1e-10, equal_nan=True)
        assert np.allclose(a.delta1.values, -b.delta1.values, rtol=0, atol=1e-10, equal_nan=True)
        assert np.allclose(a.spectral_radius.values, b.spectral_radius.values, rtol=0, atol=1e-8,
                           equal_nan=True)


@pytest.mark.parametrize("axes,fragment", [
    ({"q": [1.0]}, "has no such parameter"),
    ({"k": []}, "at least one value"),
    ({"k": [1.0, 1.0]}, "distinct"),
    ({"k": [-1.0, 2.0]}, "is not allowed"),
    ({"beta2": [2.0]}, "is not allowed"),
    ({"D": [11.0]}, "is not allowed"),
    ({"k": [float("nan")]}, "finite"),
])
def test_bad_axes_are_one_clear_error(axes, fragment):
    with pytest.raises(ValueError, match=fragment):
        make_grid("kangaroo", axes)


def test_bad_branches():
    with pytest.raises(ValueError, match="lower, upper or both"):
        make_grid("kangaroo", {"k": [10.0]}, branches=("middle",))


def test_a_gait_that_ends_between_two_points_is_a_boundary():
    # kangaroo with unequal shares (no mirror symmetry: askew gaits, δ1 up to 1 rad). Every
    # cell holds the gait its own discovery names (route: find_gaits at that point), so the
    # atlas does not depend on the axis's direction; the upper gait at D = 0.4 turns askew
    # (its heading more than 45° off the feet's) before D = 0.5, where the discovery names no
    # upper gait: the row records where the followed gait ended
    Ds = [0.4, 0.5, 0.6, 0.7, 0.8]
    ds = atlas("kangaroo", {"D": Ds, "share1": [0.4]})
    up = ds.sel(share1=0.4, branch="upper")
    for D in Ds:
        named = {g.branch: g for g in hl.find_gaits(hl.preset("kangaroo", D=D, share1=0.4))}
        if "upper" in named:
            assert abs(float(up.sel(D=D).delta2) - named["upper"].delta2) <= 1e-10
        else:
            assert np.isnan(float(up.sel(D=D).delta2))
    kinds, ps = up.boundary_kind.values, up.boundary_p.values
    between = [(k, p) for k, p in zip(kinds, ps) if k >= 0 and 0.4 < p < 0.5]
    assert between, (kinds, ps)


@pytest.mark.parametrize("k,counts", [(3.0, {0, 1, 2}), (20.0, {0, 2})])
def test_slip3d_cells_hold_the_appendix_fixed_points_where_gaits_appear_and_vanish(k, counts):
    # route: the Appendix's analytic map (its own scan of the sweep angle, not the stride
    # map's). Along β2 from 40° to 89° the row starts without gaits (points discovered ahead,
    # in lockstep) and has both over its middle; near 89° the lower one grazes (δ2 → 0).
    # Every cell holds exactly the Appendix's fixed points there, none missed, none invented,
    # but for those whose flight rises less than 1e-10 L0 (v² sin²δ2 / 2g̃), which are
    # grazes and not gaits (docs/conventions.md: at k = 3, β2 = 89°, δ2 = 5.3e-6 rises 3.5e-11)
    b2s = np.radians(np.linspace(40.0, 89.0, 50))
    ds = atlas("slip3d", {"beta2": b2s, "k": [k]})
    g = hl.preset("slip3d").g
    seen = set()
    for b2 in ds.beta2.values:
        expected = [d for d in sagittal_fixed_points(k, beta2=float(b2))
                    if math.sin(d) ** 2 / (2 * g) >= 1e-10]
        cells = ds.sel(beta2=b2, k=k)
        found = sorted(float(d) for d, s in zip(cells.delta2.values, cells.status.values)
                       if s == 0)
        assert len(found) == len(expected), (np.degrees(b2), found, expected)
        # 1e-10, or 1e-9 where the gait grazes (δ2 < 1e-3: the fixed point is ill
        # conditioned there, its residual flat in δ2; 3.3e-11 seen at δ2 = 1.4e-4)
        tol = [1e-9 if d < 1e-3 else 1e-10 for d in expected]
        assert np.all(np.abs(np.subtract(found, expected)) <= tol), (found, expected)
        seen.add(len(expected))
    assert seen == counts  # cells without gaits, with both and (k = 3: a graze) with one


@pytest.mark.parametrize("name,axes", [
    ("kangaroo", {"beta2": np.radians(np.linspace(40.0, 89.0, 36)), "k": [2.5, 6.0]}),
    ("rhex", {"k": np.linspace(5.0, 14.0, 30), "beta2": np.radians([64.0, 68.0])}),
])
def test_every_cell_is_what_its_own_discovery_finds(name, axes):
    # route: find_gaits at each point on its own (its scan alone, no continuation and no
    # lockstep): the rows hold runs without gaits at their start or end, discovered ahead
    # in windows, and an island of gaits between them
    ds = atlas(name, axes)
    first, second = axes
    gaitless = 0
    for p in ds[first].values:
        for q in ds[second].values:
            gaits = {g.branch: g for g in hl.find_gaits(hl.preset(name, **{first: float(p),
                                                                          second: float(q)}))}
            for b in ("lower", "upper"):
                cell = ds.sel({first: p, second: q, "branch": b})
                if b not in gaits:
                    assert int(cell.status) == NO_GAIT, (p, q, b)
                    gaitless += 1
                else:
                    assert int(cell.status) == 0, (p, q, b)
                    assert abs(float(cell.delta2) - gaits[b].delta2) <= 1e-10
    assert gaitless >= 20
