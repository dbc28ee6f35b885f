"""Every public object used from several threads at once gives, call for call, the serial
answer bit for bit (route: the same calls made one after another in one thread first); and an
atlas on a Dask worker with four threads equals the atlas computed in this process."""

import threading

import numpy as np
import pytest

import hopperlab as hl
from guards import HANG

THREADS = 4


def _states(gait, n, seed):
    """n touchdown states near a gait (those of a stable and an unstable branch alike)."""
    rng = np.random.default_rng(seed)
    return [gait.x + rng.uniform(-0.02, 0.02, gait.x.size) for _ in range(n)]


def _calls(P, states):
    """(name, state) pairs: strides, Jacobians, whole strides with every piece, and compiled
    gait solves, interleaved."""
    kinds = ("stride", "jacobian", "evaluate", "solve")
    return [(kinds[i % 4], x) for i, x in enumerate(states)]


def _answer(P, kind, x):
    if kind == "stride":
        return (P(x),)
    if kind == "jacobian":
        return P.step(x)
    if kind == "evaluate":
        s = P.evaluate(x, jacobian=True)
        return (s.x_next, np.array([s.stance_time, s.flight_time, s.v_next]), s.liftoff_state,
                *[p.jacobian for p in s.pieces])
    full = x if x.size == 3 else np.concatenate([[1.0], x])
    code, xs, res, pieces = P.solver.solve(full)
    return (np.array([code, res]),) + (() if xs is None else (xs, *[J for _, _, J in pieces]))


def _same(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(u, v, equal_nan=True) for u, v in zip(a, b))


def _in_threads(work, n_threads=THREADS):
    """Run work(t) in n_threads threads released together; their results and any errors."""
    barrier = threading.Barrier(n_threads)
    results, errors = [None] * n_threads, []

    def run(t):
        barrier.wait()
        try:
            results[t] = work(t)
        except Exception as e:  # noqa: BLE001 - any exception is the defect under test
            errors.append(repr(e))

    threads = [threading.Thread(target=run, args=(t,)) for t in range(n_threads)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(timeout=HANG)  # a guard against a hang, not a measure of speed
    assert not any(th.is_alive() for th in threads), "a thread hung"
    assert errors == []
    return results


@pytest.mark.parametrize("name", ["slip3d", "rhex", "roach"])
def test_one_stride_map_from_four_threads_matches_the_serial_calls(gaits, name):
    """1,600 calls per model (4,800 in all: 4 threads × 400), each thread in its own order,
    on one shared map and its shared compiled solver."""
    gait = gaits[name, "upper"]
    P = hl.StrideMap(gait.model)
    calls = _calls(P, _states(gait, 400, seed=len(name)))
    serial = [_answer(P, kind, x) for kind, x in calls]

    def work(t):
        order = np.random.default_rng(t).permutation(len(calls))
        return {int(i): _answer(P, *calls[i]) for i in order}

    for got in _in_threads(work):
        bad = [i for i in range(len(calls)) if not _same(got[i], serial[i])]
        assert bad == []


def test_gaits_and_batches_from_four_threads_match_the_serial_calls(models):
    """find_gait, stride_batch and gait_batch (one parallel kernel at a time) on shared models
    (route: the same calls made serially): 4 threads × 3 × 8 calls."""
    kangaroo = models["kangaroo"]
    ks = np.linspace(8.0, 12.0, 6)
    X = np.array([[0.0, d] for d in np.linspace(0.1, 0.6, len(ks))])

    def calls():
        out = []
        for k in ks:
            m = kangaroo.with_(k=float(k))
            g = hl.find_gait(m, branch="lower")
            out.append((g.x, *[p.jacobian for p in g.stability]))
        r = hl.stride_batch(kangaroo, X, params={"k": ks}, jacobian=True)
        out.append((r.x_next, r.jacobians, r.status))
        r = hl.gait_batch(kangaroo, [0.0, 0.2], params={"k": ks})
        out.append((r.x, r.jacobians, r.status, r.residual))
        return out

    serial = calls()

    def work(t):
        return [c for _ in range(3) for c in calls()]

    for got in _in_threads(work):
        assert len(got) == 3 * len(serial)
        assert all(_same(g, serial[i % len(serial)]) for i, g in enumerate(got))


def test_an_atlas_on_a_threaded_dask_worker_equals_the_serial_atlas(tmp_path):
    """A real in-process Dask cluster, one worker with four threads, computing blocks of one
    row each at once (route: the same atlas computed in this process, no Dask)."""
    distributed = pytest.importorskip("distributed")
    axes = {"k": np.linspace(9.0, 13.0, 8), "beta2": [1.2, 1.2566370614359172]}
    serial = hl.atlas("kangaroo", axes, boundaries="stability")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=4, processes=False,
                                  dashboard_address=":0") as cluster:
        threaded = hl.atlas("kangaroo", axes, boundaries="stability", out=tmp_path / "a",
                            scheduler=cluster.scheduler_address, rows_per_block=1)
    for name in ("delta2", "delta1", "spectral_radius", "status", "eigenvalues", "stable",
                 "boundary_p"):
        np.testing.assert_array_equal(threaded[name].values, serial[name].values,
                                      err_msg=name)


PROFILED = """
import sys, threading, time
import numpy as np
import hopperlab as hl
from hopperlab.maps.batch import Solver
m, x = hl.preset("slip3d"), np.array([0.0, 0.17])
stop = False
def profile():  # what Dask's profiler does in every worker, every few milliseconds
    while not stop:
        sys._current_frames()
        time.sleep(0.0005)
threading.Thread(target=profile, daemon=True).start()
for i in range(30000):
    P, S = hl.StrideMap(m), Solver(m)
    P(x), S.buffers()
    P.cycle, S.cycle = P, S  # garbage that only the collector frees
stop = True
print("done")
"""


def test_maps_dropped_while_a_profiler_samples_every_thread_do_not_hang():
    """Stride maps and solvers freed by the garbage collector while another thread calls
    sys._current_frames(), as Dask's profiler does in a worker: with a threading.local for
    their buffers, CPython 3.11 deadlocked within seconds (the collector ran inside the
    interpreter's thread-list lock, which the local's cleanup takes again); with per-thread
    buffers in a dict (util.perthread) this ends in about 5 s."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", PROFILED], capture_output=True, text=True,
                       timeout=HANG)  # a guard against the hang this test is about
    assert r.returncode == 0 and r.stdout.strip() == "done", r.stderr


def test_no_threading_local_in_the_package():
    """The reason is the test above: no module keeps state in a threading.local."""
    from pathlib import Path

    src = Path(hl.__file__).parent
    users = [p.relative_to(src).as_posix() for p in src.rglob("*.py")
             if "threading.local" in p.read_text() and p.name != "perthread.py"]
    assert users == []
