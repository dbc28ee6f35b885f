"""The atlas store and its engines with real processes: a `dask scheduler` and two
`dask worker`s on 127.0.0.1, one of them killed with SIGKILL mid-run; the client killed with
SIGKILL and run again; two runs into one new store at once. A store of another grid refused
and the command line's one-line errors, by the command run in this process. Every store is
compared with the in-process atlas of the same grid, value for value."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hopperlab.atlases.run import atlas
from hopperlab.cli.main import main
from guards import HANG

BIN = Path(sys.executable).parent
HOPPERLAB = str(BIN / "hopperlab")
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
       "OPENBLAS_NUM_THREADS": "1"}
AXES = ["--axis", "k=5:14:13", "--axis", "beta2=1.15:1.38:20"]
GRID = {"k": np.linspace(5, 14, 13), "beta2": np.linspace(1.15, 1.38, 20)}
BLOCKS = 20  # one row (one beta2) per block with --rows-per-block 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(cond, timeout, what, run=None):
    t0 = time.monotonic()
    while not cond():
        if run is not None and run.poll() is not None:
            err = run.stderr.read() if run.stderr else ""
            raise AssertionError(f"the run ended (status {run.returncode}) before {what}: {err}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _cli(capsys, *args) -> tuple[int, str, str]:
    """``hopperlab atlas ARGS`` in this process: the command's own parser, checks and run,
    without a process's start-up (the tests that need a process of its own start one)."""
    code = main(["atlas", *map(str, args)])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _done(out: Path) -> int:
    d = out / ".blocks"
    return sum(1 for p in d.iterdir() if p.name.isdigit()) if d.exists() else 0


@pytest.fixture(scope="module")
def reference():
    return atlas("kangaroo", GRID)


def _same(store: Path, ref):
    ds = xr.open_zarr(store / "atlas.zarr")
    for v in ref.data_vars:
        assert np.array_equal(ds[v].values, ref[v].values, equal_nan=True), v
    for c in ref.coords:
        assert np.array_equal(ds[c].values, ref[c].values), c


@pytest.fixture
def cluster(tmp_path):
    """A real scheduler and two single-threaded workers (no nanny: a SIGKILL ends one)."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "w")
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard", "--no-show"], stdout=log,
                              stderr=log, env=ENV)]
    _wait(lambda: _connects(port), 60, "the scheduler")
    for i in range(2):
        procs.append(subprocess.Popen(
            [str(BIN / "dask"), "worker", addr, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}"],
            stdout=log, stderr=log, env=ENV))
    from distributed import Client

    with Client(addr, timeout="30s") as c:
        c.wait_for_workers(2, timeout=HANG)
    yield addr, procs[1:]
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait()
    log.close()


def _connects(port) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


def test_a_worker_killed_mid_run(cluster, tmp_path, reference):
    addr, workers = cluster
    out = tmp_path / "a"
    run = subprocess.Popen([HOPPERLAB, "atlas", "kangaroo", *AXES, "--rows-per-block", "1",
                            "--scheduler", addr, "--out", str(out), "--json"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, text=True)
    _wait(lambda: _done(out) >= 2, 120, "two blocks", run)
    workers[0].send_signal(signal.SIGKILL)
    killed_at = _done(out)
    assert killed_at < BLOCKS, "the run ended before the worker was killed"
    stdout, stderr = run.communicate(timeout=HANG)
    assert run.returncode == 0, stderr
    summary = json.loads(stdout)
    assert summary["blocks_computed"] == BLOCKS and _done(out) == BLOCKS
    assert workers[0].wait() == -signal.SIGKILL
    _same(out, reference)


@pytest.mark.parametrize("after", [0, 4])
def test_the_client_killed_then_run_again(tmp_path, reference, after):
    out = tmp_path / "b"
    cmd = [HOPPERLAB, "atlas", "kangaroo", *AXES, "--rows-per-block", "1", "--workers", "2",
           "--out", str(out), "--json"]
    run = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV,
                           start_new_session=True)
    if after:
        _wait(lambda: _done(out) >= after, 120, f"{after} blocks", run)
    else:
        _wait(lambda: (out / "atlas.zarr").exists(), 120, "the store", run)
    os.killpg(run.pid, signal.SIGKILL)  # the client and its local workers, at once
    run.wait()
    time.sleep(0.2)
    done = _done(out)
    assert done < BLOCKS, "the run ended before it was killed"
    again = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=HANG)
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout)
    assert summary["blocks_total"] == BLOCKS
    assert summary["blocks_computed"] == BLOCKS - done  # only the missing ones
    _same(out, reference)
    for name in ("atlas.png", "atlas.svg", "summary.json"):
        assert (out / name).stat().st_size > 0


def test_another_grid_or_model_is_refused_and_the_store_untouched(tmp_path, capsys):
    out = tmp_path / "c"
    tail = ["--out", out, "--workers", "0", "--json"]
    assert _cli(capsys, "kangaroo", "--axis", "k=8:10:3", *tail)[0] == 0
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    for other in (["--axis", "k=8:10:4"],                       # another grid
                  ["--axis", "k=8:10:3", "--set", "D=0.3"],     # another shape
                  ["--axis", "k=8:10:3", "--g", "0.3"],         # another fixed value
                  ["--axis", "k=8:10:3", "--branch", "lower"]):  # other branches
        code, _, err = _cli(capsys, "kangaroo", *other, *tail)
        assert code == 2, (other, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "holds an atlas made with another" in lines[0], err
    code, _, err = _cli(capsys, "rhex", "--axis", "k=8:10:3", *tail)
    assert code == 2 and "another" in err and "model" in err
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    assert after == before


@pytest.mark.parametrize("args,fragment", [
    (["--axis", "q=1:2:3"], "no such parameter"),
    (["--axis", "k=1:2:0"], "at least 1"),
    (["--axis", "k=1:2"], "three parts"),
    (["--axis", "k=1:2:x"], "whole number"),
    (["--axis", "k=-1:2:3"], "not allowed"),
    (["--axis", "beta2=0.5:1.7:3"], "not allowed"),
    (["--axis", "k=1:2:1"], "one value"),
    (["--axis", "k=2,1,2"], "distinct"),
    (["--axis", "k=1,nan"], "finite"),
    (["--axis", "k"], "NAME="),
    (["--axis", "k=8:10:3", "--axis", "k=1"], "twice"),
    (["--axis", "k=8:10:3", "--k", "10"], "varied"),
    (["--axis", "k=8:10:3", "--branch", "middle"], "lower, upper or both"),
    (["--axis", "k=8:10:3", "--workers", "-1"], "--workers"),
    (["--axis", "k=8:10:3", "--workers", "1", "--scheduler", "tcp://x:1"], "not both"),
    (["--axis", "D=0:20:3"], "not allowed"),
])
def test_bad_axes_one_line_exit_2(tmp_path, capsys, args, fragment):
    code, _, err = _cli(capsys, "kangaroo", *args, "--out", tmp_path / "d")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err
    assert "Traceback" not in err
    assert not (tmp_path / "d").exists()


def test_progress_line_and_outputs(tmp_path, capsys):
    out = tmp_path / "e"
    code, _, err = _cli(capsys, "kangaroo", "--axis", "k=8:10:3", "--axis", "D=0.2,0.35",
                        "--out", out, "--workers", "0")
    assert code == 0, err
    assert err.strip().splitlines()[-1].startswith("hopperlab atlas: 6 of 6 points")
    s = json.loads((out / "summary.json").read_text())
    assert s["points"] == 6 and s["gait_analyses"] == 12
    assert s["stable"] + s["unstable"] + s["no_gait"] + s["failed"] == 12
    ds = xr.open_zarr(out / "atlas.zarr")
    assert ds.status.dims == ("k", "D", "branch")


def test_progress_bar_on_a_terminal(tmp_path):
    # stderr a real pseudo-terminal: tqdm draws points done / total, a rate and a time left
    from terminal import stderr_on_a_terminal

    code, text = stderr_on_a_terminal([HOPPERLAB, "atlas", "kangaroo", "--axis", "k=8:10:5",
                                       "--out", str(tmp_path / "f"), "--workers", "0"], env=ENV)
    assert code == 0, text
    assert "5/5" in text and "pt/s" in text and "<" in text, text


def test_json_is_silent_on_stderr(tmp_path, capsys):
    code, out, err = _cli(capsys, "kangaroo", "--axis", "k=8:10:3", "--out", tmp_path / "g",
                          "--workers", "0", "--json")
    assert code == 0 and err == "", err
    assert json.loads(out)["points"] == 3


def test_a_store_this_program_did_not_make_is_left_alone(tmp_path, capsys):
    out = tmp_path / "h"
    (out / "atlas.zarr").mkdir(parents=True)
    (out / "atlas.zarr" / "mine.txt").write_text("someone's data")
    code, _, err = _cli(capsys, "kangaroo", "--axis", "k=9,10", "--out", out, "--workers", "0")
    assert code == 2 and "did not make" in err
    assert (out / "atlas.zarr" / "mine.txt").read_text() == "someone's data"


def test_a_damaged_description_is_one_line(tmp_path, capsys):
    out = tmp_path / "i"
    args = ["kangaroo", "--axis", "k=9,10", "--out", out, "--workers", "0"]
    assert _cli(capsys, *args)[0] == 0
    (out / ".blocks" / "grid.json").write_text("[1, 2]")
    code, _, err = _cli(capsys, *args)
    assert code == 2 and "damaged" in err and len(err.splitlines()) == 1


def test_no_scheduler_is_one_line_and_no_output(tmp_path, capsys):
    code, _, err = _cli(capsys, "kangaroo", "--axis", "k=9,10", "--out", tmp_path / "j",
                        "--scheduler", f"tcp://127.0.0.1:{_free_port()}")
    assert code == 2 and "--scheduler" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "j").exists()


def _chunk(store: Path, name: str, block: int) -> Path:
    """Variable ``name``'s chunk of block ``block`` (one row of beta2 per block: chunk
    coordinates (0, block, 0, ...) in zarr's default key encoding)."""
    return next(p for p in (store / name / "c" / "0" / str(block)).rglob("*") if p.is_file())


def test_a_resumed_store_recomputes_the_blocks_whose_chunks_were_damaged(tmp_path):
    # route: the in-process atlas of the same grid, computed without any store
    axes = {"k": [8.0, 10.0, 12.0], "beta2": [1.2, 1.25, 1.3, 1.35]}
    ref = atlas("slip3d", axes)
    out = tmp_path / "a"
    atlas("slip3d", axes, out=out, rows_per_block=1)
    store = out / "atlas.zarr"
    damaged = _chunk(store, "delta2", 1)
    damaged.write_bytes(damaged.read_bytes()[:-3])  # truncated: it fails to decode
    _chunk(store, "residual", 2).unlink()  # gone: it would read back as NaN
    ds = atlas("slip3d", axes, out=out)
    assert ds.attrs["blocks_damaged"] == 2 and ds.attrs["blocks_computed"] == 2
    for v in ("delta2", "residual", "spectral_radius", "status"):
        np.testing.assert_array_equal(ds[v].values, ref[v].values)
    # a byte changed in place keeps the size: only --verify reads it (zstd's checksum fails)
    flipped = _chunk(store, "spectral_radius", 3)
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0xFF
    flipped.write_bytes(bytes(data))
    assert atlas("slip3d", axes, out=out).attrs["blocks_damaged"] == 0
    ds = atlas("slip3d", axes, out=out, verify=True)
    assert ds.attrs["blocks_damaged"] == 1
    np.testing.assert_array_equal(ds.spectral_radius.values, ref.spectral_radius.values)


def test_two_runs_started_together_into_one_new_directory(tmp_path):
    """The store is made under the directory's lock: the second run finds it whole (an
    unlocked creation lost 1 run in 8 to "'delta2' not found in consolidated metadata", and
    every later run on that directory with it). Route: the in-process atlas of the grid."""
    ref = atlas("slip3d", {"k": [8.0, 10.0, 12.0], "beta2": [1.2, 1.25, 1.3]})
    cmd = [HOPPERLAB, "atlas", "slip3d", "--axis", "k=8:12:3", "--axis", "beta2=1.2:1.3:3",
           "--rows-per-block", "1", "--workers", "0", "--quiet", "--out"]
    for trial in range(2):
        out = tmp_path / f"t{trial}"
        runs = [subprocess.Popen(cmd + [str(out)], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE, text=True, env=ENV) for _ in range(2)]
        for r in runs:
            _, err = r.communicate(timeout=HANG)
            assert r.returncode == 0, err
        ds = xr.open_zarr(out / "atlas.zarr")
        np.testing.assert_array_equal(ds.delta2.values, ref.delta2.values)
    again = subprocess.run(cmd + [str(out)], capture_output=True, text=True, env=ENV, timeout=HANG)
    assert again.returncode == 0, again.stderr


def test_a_cluster_without_workers_is_reported_and_resumed(cluster, tmp_path, reference):
    """Every worker killed mid-run: the client says so within --worker-wait (not silently
    for ever), exits 3 with how to resume, and the same command completes the store once a
    worker is back. Route: the in-process atlas of the grid."""
    addr, workers = cluster
    out = tmp_path / "c"
    cmd = [HOPPERLAB, "atlas", "kangaroo", *AXES, "--rows-per-block", "1", "--scheduler", addr,
           "--out", str(out), "--json", "--worker-wait", "5"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV,
                           text=True)
    _wait(lambda: _done(out) >= 2, 120, "two blocks", run)
    for w in workers:
        w.send_signal(signal.SIGKILL)
    t0 = time.monotonic()
    _, stderr = run.communicate(timeout=HANG)
    assert run.returncode == 3, stderr
    assert time.monotonic() - t0 < 60
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "no worker for 5 s" in lines[0] and "run the same command" \
        in lines[0]
    log = open(tmp_path / "worker.log", "w")
    back = subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nthreads", "1",
                             "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                            stdout=log, stderr=log, env=ENV)
    try:  # the worker may take longer than 5 s to start on a loaded machine: wait for it
        resume = cmd[:-1] + [str(HANG)]
        again = subprocess.run(resume, capture_output=True, text=True, env=ENV, timeout=HANG)
        assert again.returncode == 0, again.stderr
    finally:
        back.kill()
        back.wait()
        log.close()
    _same(out, reference)


def test_local_workers_print_no_dashboard_warning_when_its_port_is_taken(tmp_path):
    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))  # Dask's usual dashboard port, taken
        holder.listen()
    except OSError:
        pass  # already taken by another process: the same condition
    try:
        r = subprocess.run([HOPPERLAB, "atlas", "slip3d", "--axis", "k=8:12:3", "--axis",
                            "beta2=1.2:1.3:2", "--workers", "2", "--out", str(tmp_path / "w"),
                            "--json"], capture_output=True, text=True, env=ENV, timeout=HANG)
    finally:
        holder.close()
    assert r.returncode == 0, r.stderr
    assert [ln for ln in r.stderr.splitlines() if ln.strip()] == [], r.stderr


def test_the_largest_grid_prepares_its_store_within_6_gb(tmp_path):
    """A 10⁹-point grid (the documented maximum): its store is made without a task per
    block (route: zarr's own view of the store it made), under a 6 GB address-space limit."""
    script = f"""
import resource, numpy as np
from pathlib import Path
resource.setrlimit(resource.RLIMIT_AS, (6 * 2**30, 6 * 2**30))
from hopperlab.atlases.grid import make_grid
from hopperlab.hoppers.family import family
from hopperlab.atlases import store as st
grid = make_grid(family("kangaroo"), {{"k": np.linspace(5, 14, 1000),
                 "beta2": np.linspace(1.1, 1.4, 1000), "D": np.linspace(0.2, 0.5, 1000)}})
assert grid.size == 10**9
st.prepare(Path({str(tmp_path / 'big')!r}), grid, st.clamp_rows(grid, st.block_rows(grid)))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       env=ENV, timeout=HANG)
    assert r.returncode == 0, r.stderr
    import zarr
    g = zarr.open_group(str(tmp_path / "big" / "atlas.zarr"), mode="r")
    assert g["delta2"].shape == (1000, 1000, 1000, 2) and g["delta2"].chunks == (1000, 2, 1, 2)


@pytest.mark.parametrize("shape,workers,rows,count", [
    # route: by hand, ceil(2000 / 200) = 10 rows; 50 rows in blocks of 10 are 5 blocks, too
    # few for 2 workers (8 each): 3 rows make ceil(50 / 3) = 17 ≥ 16, 4 rows only 13
    ((200, 50), 1, 10, 5), ((200, 50), 2, 3, 17),
    ((200, 200), 2, 10, 20),  # 20 blocks are enough for 2 workers: the default stands
    ((200, 10), 4, 1, 10),  # fewer rows than 8 × 4 blocks: one row each
    ((20, 6, 3), 2, 1, 18),  # a third axis multiplies the blocks: 3 × ceil(6 / 2) = 9 < 16
])
def test_blocks_leave_every_worker_several(shape, workers, rows, count):
    """A block of about 2000 points, fewer rows where that leaves under 8 blocks per worker
    (Dask hands blocks out as workers free up: the run's tail is one block long)."""
    from hopperlab.atlases import store as st
    from hopperlab.atlases.grid import make_grid

    names = ("k", "beta2", "g")
    lo_hi = {"k": (5.0, 14.0), "beta2": (1.1, 1.4), "g": (0.3, 0.5)}
    axes = {n: np.linspace(*lo_hi[n], m) for n, m in zip(names, shape)}
    grid = make_grid("slip3d", axes, boundaries="none")
    assert st.block_rows(grid, workers) == rows
    assert len(st.blocks(grid, rows)) == count
