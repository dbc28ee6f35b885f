"""The batch API: the same numbers as one stride at a time, per-element failures."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hopperlab as hl


def test_batch_strides_equal_single_strides():
    m = hl.preset("kangaroo")
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.normal(0, 0.03, 40), 0.2 + rng.normal(0, 0.03, 40)])
    r = hl.stride_batch(m, X, jacobian=True)
    P = hl.StrideMap(m)
    assert r.ok.all()
    for x, xn, J, n in zip(X, r.x_next, r.jacobians, r.n_pieces):
        s = P.evaluate(x, jacobian=True)
        assert np.array_equal(xn, s.x_next)  # the same compiled code: bit for bit
        assert n == len(s.pieces) and np.array_equal(J[0], s.pieces[0].jacobian)


def test_batch_parameters_per_element():
    """Each element can have its own k, g, beta2: equal to building each model."""
    ks = np.array([8.0, 10.0, 12.0])
    gs = np.array([0.3, 0.4, 0.5])
    r = hl.stride_batch(hl.preset("rhex"), [[0.02, 0.2]], params={"k": ks, "g": gs})
    for k, g, xn in zip(ks, gs, r.x_next):
        assert np.array_equal(xn, hl.StrideMap(hl.preset("rhex", k=k, g=g))(np.array([0.02, 0.2])))


def test_failures_do_not_abort_the_batch():
    m = hl.preset("kangaroo")
    X = np.array([[0.0, 0.2], [1.2, 0.2], [0.02, 0.25]])
    r = hl.stride_batch(m, X)
    assert r.reasons == ["ok", "no_load", "ok"]
    assert np.isnan(r.x_next[1]).all() and np.isfinite(r.x_next[[0, 2]]).all()
    with pytest.raises(ValueError, match="Model.k"):
        hl.stride_batch(m, X, params={"k": [10.0, -1.0, 10.0]})
    with pytest.raises(ValueError, match="not finite"):
        hl.stride_batch(m, [[np.nan, 0.2]])
    with pytest.raises(ValueError, match="unknown batch parameter"):
        hl.stride_batch(m, X, params={"mass": 1.0})


@pytest.mark.parametrize("parallel", [False, True])
def test_batch_gaits_match_find_gait(parallel):
    m = hl.preset("slip3d")
    guesses = np.array([[0.0, 0.2], [0.0, 0.7], [0.01, 0.3], [0.0, 0.4]])
    r = hl.gait_batch(m, guesses, params={"k": [10.0, 10.0, 12.0, 60.0]}, parallel=parallel)
    lower = hl.find_gait(m, branch="lower")
    upper = hl.find_gait(m, branch="upper")
    k12 = hl.find_gait(hl.preset("slip3d", k=12.0), branch="lower")
    assert np.allclose(r.x[0], lower.x, atol=1e-12) and np.allclose(r.x[1], upper.x, atol=1e-12)
    assert np.allclose(r.x[2], k12.x, atol=1e-11)
    assert abs(r.spectral_radius[0] - lower.spectral_radius) < 1e-10
    assert r.status[3] != 0 and np.isnan(r.x[3]).all()  # k = 60: above the fold, no gait
    assert r.reasons[3] in hl.BATCH_REASONS.values()


def test_batch_gaits_keep_every_piece():
    r = hl.gait_batch(hl.preset("roach"), [[1.0, 0.0, 0.74]], parallel=False)
    G = hl.find_gait(hl.preset("roach"))
    assert r.n_pieces[0] == len(G.stability) == 6
    assert abs(r.spectral_radius[0] - G.spectral_radius) < 1e-9


def test_importing_compiles_nothing():
    code = ("import hopperlab, hopperlab.kernels.stride as s, hopperlab.kernels.batch as b;"
            "import hopperlab.maps.batch, hopperlab.maps.gait;"
            "print(len(s.stride_kernel.signatures) + len(b.strides_kernel.signatures))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_kernel_cache_is_keyed_by_every_kernel_source(tmp_path):
    """numba keys a kernel to its own file only, not to what it inlines from others: the
    cache directory and stamp are the digest of all kernel sources, so any edit moves them."""
    import shutil

    from hopperlab.kernels import cache as _cache
    src = Path(_cache.__file__).parent
    for f in _cache.KERNEL_SOURCES:
        shutil.copy(src / f, tmp_path / f)
    before = _cache.source_digest(tmp_path)
    assert before == _cache.DIGEST  # the running package's sources
    for f in _cache.KERNEL_SOURCES:
        (tmp_path / f).write_text((src / f).read_text() + "\n# edited\n")
        assert _cache.source_digest(tmp_path) != before, f
        shutil.copy(src / f, tmp_path / f)
    assert _cache.source_digest(tmp_path) == before
    # the running kernels are cached under that digest
    from hopperlab.kernels.stride import stride_kernel
    assert _cache.DIGEST[:24] in stride_kernel._cache.cache_path



def test_kernel_sources_cover_every_module_a_kernel_reads():
    """A kernel module's imports from the package are kernel sources too (their constants
    and functions are compiled in), except the model's data classes, the checks of what a
    user gives and the decorator; and
    every module in kernels/ with a kernel is a kernel source."""
    import re

    from hopperlab.kernels import cache as _cache
    src = Path(_cache.__file__).parent
    for f in _cache.KERNEL_SOURCES:
        text = (src / f).read_text()
        mods = re.findall(r"^from \.(\w+) import", text, flags=re.M) + re.findall(
            r"^from \. import (\w+)", text, flags=re.M)
        for mod in mods:
            assert f"{mod}.py" in _cache.KERNEL_SOURCES or mod == "jit", (f, mod)
        outside = re.findall(r"^from \.\.(\w+)\.(\w+) import", text, flags=re.M)
        assert set(outside) <= {("model", "model"), ("util", "checks")}, (f, outside)
    for f in src.glob("*.py"):
        if "@njit" in f.read_text():
            assert f.name in _cache.KERNEL_SOURCES, f.name


def test_compiled_models_are_shared_safely_between_threads():
    """A Dask worker runs tasks in threads: the per-model cache of compiled records must
    neither raise nor hand one model another's (route: each model's own k against the cached
    parameter vector's)."""
    import threading

    from hopperlab.kernels import stride as _stride
    base = hl.preset("slip3d")
    models = [base.with_(k=5 + 0.05 * i) for i in range(150)]  # more than the cache holds
    errors = []

    def work(offset):
        for i in range(300):
            m = models[(i * 7 + offset) % len(models)]
            try:
                c = _stride.compile_model(m)
                assert c.par[0] == m.k
            except Exception as e:  # noqa: BLE001 - any failure is the defect
                errors.append(repr(e))

    threads = [threading.Thread(target=work, args=(t,)) for t in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(_stride._COMPILED) <= _stride._COMPILED_MAX


@pytest.mark.parametrize("params, says", [
    ({"k": [10.0, 11.0]}, "k has 2 values where 3 are needed"),
    ({"k": []}, r"k = \[\] must be a number or a 1-D array"),
    ({"k": [[10.0, 11.0], [12.0, 13.0]]}, "must be a number or a 1-D array"),
    ({"k": None}, "k = None must be a number"),
    ({"k": [10.0, 11.0], "g": [0.3, 0.4, 0.5]}, "where 3 are needed"),
])
def test_bad_batch_parameters_get_one_clear_line(params, says):
    with pytest.raises(ValueError, match=says) as e:
        hl.stride_batch(hl.preset("slip3d"), [[0.0, 0.3]] * 3, params=params)
    assert str(e.value).startswith("batch parameter")
    assert "\n" not in str(e.value)


def test_bad_states_name_the_value_as_given():
    m = hl.preset("slip3d")
    with pytest.raises(ValueError, match=r"state 2 = \[0.0, 2.0\]: δ2 = 2.0 must lie"):
        hl.stride_batch(m, [[0, 0.3], [0, 0.2], [0, 2.0]])
    with pytest.raises(ValueError, match=r"v = -1.0 must be in"):
        hl.stride_batch(m, [[1.0, 0.0, 0.3], [-1.0, 0.0, 0.3]])
    for bad in ([[0, 0.3 + 1j]], [[0, 0.3], [0]]):
        with pytest.raises(ValueError, match="real numbers in an array of shape"):
            hl.stride_batch(m, bad)


def test_gait_batch_refuses_the_flights_apex_as_find_gait_does():
    # route: a touchdown with δ2 ≈ 0 does not descend (the apex of the flight), so it is no
    # gait; find_gait has always said so, and the compiled Newton now agrees
    m = hl.preset("slip3d", k=10)
    x0 = [-0.40497820947432306, -0.16513181009765043]
    b = hl.gait_batch(m, [x0])
    with pytest.raises(hl.GaitNotFound, match="a graze at the apex of the flight"):
        hl.find_gait(m, guess=x0)
    assert b.status[0] != 0 and np.all(np.isnan(b.x[0]))


def test_a_small_batch_runs_in_this_thread_and_gives_the_parallel_strides():
    # route: the same states inside a batch large enough for the parallel kernel. A batch of
    # at most SERIAL_MAX strides runs the stride kernel one element after another; its
    # strides, failures and Jacobians are the parallel kernel's, bit for bit
    from hopperlab.maps.batch import SERIAL_MAX

    m = hl.preset("kangaroo", k=11.0)
    few = np.array([[0.0, 0.17], [0.05, 0.4], [0.0, m.beta2], [0.0, 0.75]])  # one fails
    assert len(few) <= SERIAL_MAX
    many = np.concatenate([few, np.tile([[0.01, 0.3]], (3 * SERIAL_MAX, 1))])
    a = hl.stride_batch(m, few, jacobian=True, params={"k": [11.0, 12.0, 11.0, 9.0]})
    b = hl.stride_batch(m, many, jacobian=True,
                        params={"k": [11.0, 12.0, 11.0, 9.0] + [11.0] * (3 * SERIAL_MAX)})
    assert a.reasons == b.reasons[:4] and "reversal" in a.reasons
    for name in ("x_next", "jacobians", "stance_time", "n_pieces"):
        x, y = getattr(a, name), getattr(b, name)[:4]
        assert np.array_equal(x, y, equal_nan=True), name
