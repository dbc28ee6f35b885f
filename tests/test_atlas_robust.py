"""Robustness over an atlas: each cell's largest steps and Monte Carlo strides to a fall are
those of its own gait, found here by the gait discovery on the cell's own hopper and run
through largest_step and rough_ground_runs with the cell's seed; the same store on a real
`dask scheduler` with two `dask worker`s on 127.0.0.1, then resumed in this process after a
block's mark is removed. (The Monte Carlo runs themselves are checked against the mean
first-passage time of the mesh in test_rough.py, and the steps against solve_ivp in
test_steps.py.)"""

import json
import subprocess

import numpy as np
import pytest
import xarray as xr

import hopperlab as hl
from hopperlab.analysis.rough import rough_ground_runs
from hopperlab.analysis.steps import RESOLUTION, largest_step
from hopperlab.atlases.robust import Robustness, cell_seed
from hopperlab.atlases.run import atlas
from hopperlab.cli.main import main
from guards import HANG
from test_atlas_store import ENV, HOPPERLAB, _done, cluster  # noqa: F401 - the fixture

GRID = {"k": [8.0, 10.0, 12.0], "beta2": [1.2, 1.25]}
ROBUST = Robustness(steps=True, sigmas=(0.02, 0.03), runs=60, seed=7)
ARGS = ["--axis", "k=8,10,12", "--axis", "beta2=1.2,1.25", "--step", "--rough", "0.02",
        "--rough", "0.03", "--runs", "60", "--seed", "7"]


@pytest.fixture(scope="module")
def robust_atlas():
    return atlas("kangaroo", GRID, robust=ROBUST)


def test_each_cell_is_its_own_gait_s_steps_and_runs(robust_atlas):
    ds = robust_atlas
    assert ds.strides_to_fall.dims == ("k", "beta2", "branch", "sigma")
    assert ds.sigma.values.tolist() == [0.02, 0.03] and ds.attrs["rough_runs"] == 60
    computed = 0
    for i, k in enumerate(GRID["k"]):
        for j, b2 in enumerate(GRID["beta2"]):
            for ib, branch in enumerate(("lower", "upper")):
                status = int(ds.robust_status.values[i, j, ib])
                if not ds.stable.values[i, j, ib]:
                    assert status == 1 and np.isnan(ds.step_up.values[i, j, ib])
                    assert np.all(np.isnan(ds.strides_to_fall.values[i, j, ib]))
                    continue
                # the cell's gait, by the discovery on its own hopper (not the atlas's state)
                gait = hl.find_gait(hl.preset("kangaroo", k=k, beta2=b2), branch=branch)
                assert gait.x[-1] == pytest.approx(ds.delta2.values[i, j, ib], abs=1e-10)
                assert status == 0
                # to the bisection's resolution: the two gaits differ in their last bits, and
                # a bisection may then end on either side within its last bracket
                lim = largest_step(gait)
                assert ds.step_up.values[i, j, ib] == pytest.approx(lim.up.height,
                                                                   abs=RESOLUTION)
                assert ds.step_down.values[i, j, ib] == pytest.approx(lim.down.height,
                                                                     abs=RESOLUTION)
                point = i * len(GRID["beta2"]) + j  # the flat index in the axes' C order
                for s, sigma in enumerate(ROBUST.sigmas):
                    r = rough_ground_runs(gait, sigma, runs=60, seed=cell_seed(7, point, ib, s))
                    assert ds.strides_to_fall.values[i, j, ib, s] == r.mean
                    assert ds.strides_to_fall_half_width.values[i, j, ib, s] == pytest.approx(
                        r.half_width, rel=1e-12)
                    assert ds.strides_censored.values[i, j, ib, s] == r.censored
                # rougher ground, fewer strides (route: the runs of the two σ are independent
                # and far apart: 0.02 against 0.03 L0 is 3-10 times as many strides)
                assert ds.strides_to_fall.values[i, j, ib, 0] > ds.strides_to_fall.values[i, j, ib, 1]
                computed += 1
    assert computed >= 3


def test_seeds_differ_by_cell_branch_and_sigma():
    seeds = {cell_seed(0, p, b, s) for p in range(20) for b in range(2) for s in range(3)}
    assert len(seeds) == 120 and cell_seed(0, 3, 1, 2) == cell_seed(0, 3, 1, 2)
    assert cell_seed(1, 3, 1, 2) != cell_seed(0, 3, 1, 2)


def test_on_a_real_cluster_then_resumed_here(cluster, tmp_path, robust_atlas):  # noqa: F811
    addr, _ = cluster
    out = tmp_path / "r"
    run = subprocess.run([HOPPERLAB, "atlas", "kangaroo", *ARGS, "--rows-per-block", "1",
                          "--scheduler", addr, "--out", str(out), "--json"],
                         capture_output=True, text=True, env=ENV, timeout=HANG)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["blocks_computed"] == 2 and _done(out) == 2
    rough = summary["robustness"]["lower"]["rough"]["0.02"]
    ref = robust_atlas
    done = ref.robust_status.values[..., 0] == 0
    # every run completes its strides and then fails at one more (none is censored here)
    assert rough["strides_run"] == pytest.approx(
        60 * (ref.strides_to_fall.values[..., 0, 0][done] + 1).sum(), rel=1e-12)
    ds = xr.open_zarr(out / "atlas.zarr")
    for v in ref.data_vars:
        assert np.array_equal(ds[v].values, ref[v].values, equal_nan=True), v
    (out / ".blocks" / "1").unlink()
    assert main(["atlas", "kangaroo", *ARGS, "--out", str(out), "--workers", "0", "--json"]) == 0
    assert _done(out) == 2
    ds = xr.open_zarr(out / "atlas.zarr")
    for v in ref.data_vars:
        assert np.array_equal(ds[v].values, ref[v].values, equal_nan=True), v


def test_another_robustness_is_another_grid(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["atlas", "kangaroo", "--axis", "k=10,12", "--axis", "beta2=1.25",
                 "--rough", "0.03", "--runs", "20", "--out", str(out), "--workers", "0",
                 "-q"]) == 0
    capsys.readouterr()
    assert main(["atlas", "kangaroo", "--axis", "k=10,12", "--axis", "beta2=1.25",
                 "--rough", "0.03", "--runs", "21", "--out", str(out), "--workers", "0",
                 "-q"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "runs 20 there, 21 asked" in err


def test_a_censored_cell_reads_as_a_lower_bound(tmp_path, capsys):
    # runs of one stride at most: every run that survives it is censored
    assert main(["atlas", "kangaroo", "--axis", "k=10", "--axis", "beta2=1.25",
                 "--branch", "lower", "--rough", "0.01", "--runs", "20", "--max-strides", "1",
                 "--out", str(tmp_path / "c"), "--workers", "0", "-q"]) == 0
    out = capsys.readouterr().out
    assert "1 cell," in out and "(at least: " in out and "runs did not fall" in out
    ds = xr.open_zarr(tmp_path / "c" / "atlas.zarr")
    assert int(ds.strides_censored.values[0, 0, 0, 0]) > 10


@pytest.mark.parametrize("args, fragment", [
    (["--rough", "0"], "roughness in (0, 1]"),
    (["--rough", "0.02", "--rough", "0.02"], "each σ once"),
    (["--rough", "0.02", "--runs", "1"], "runs = 1"),
    (["--rough", "0.02", "--distribution", "uniform", "--max-strides", "0"], "max_strides = 0"),
])
def test_bad_robustness_is_one_line(tmp_path, capsys, args, fragment):
    code = main(["atlas", "kangaroo", "--axis", "k=10,12", "--out", str(tmp_path / "x"),
                 *args])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x").exists()
