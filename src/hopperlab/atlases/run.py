"""Running an atlas: in this process, or block by block on a Dask cluster into a Zarr store.

- ``workers=0`` (the library's default): in this process; with ``out`` the blocks are
  written to the store as they finish, so a rerun resumes.
- ``workers=N``: a ``LocalCluster`` of N worker processes on this machine, one thread each.
- ``scheduler=ADDRESS``: any running Dask cluster (``dask scheduler`` / ``dask worker``,
  dask-jobqueue, Kubernetes); its workers must see ``out``.

Compiled kernels are compiled (or found in the on-disk cache) before any block is handed
out, so every worker loads them from the cache. A block is marked done by this process only
after the task that wrote it has returned; a killed worker's tasks are rescheduled by Dask,
a killed client's unmarked blocks are recomputed by the next run.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from ..maps.stride import DEFAULT_ATOL, DEFAULT_RTOL
from ..util.checks import is_number
from . import store
from .grid import BRANCH_NAMES, make_grid
from .robust import Robustness
from ..util.extras import needs

if TYPE_CHECKING:
    import xarray as xr

log = logging.getLogger(__name__)


@needs
def atlas(model, axes: dict, branches: Sequence[str] = BRANCH_NAMES, *, fixed: dict | None = None,
          out=None, workers: int = 0, scheduler: str | None = None,
          rows_per_block: int | None = None, rtol: float = DEFAULT_RTOL,
          atol: float = DEFAULT_ATOL, boundaries: str = "all",
          progress: bool | Callable | None = None, verify: bool = False,
          worker_wait: float = 60.0, robust: Robustness | None = None) -> xr.Dataset:
    """The stability atlas of ``model`` (a preset name, a model file, a Model or a Family)
    over the product of ``axes`` ({name: values}, any design parameter; rows run along the
    first) on ``branches``, as an ``xarray.Dataset``.

    Dimensions: one per axis (coordinates with ``long_name`` and ``units``), ``branch``,
    ``piece`` (the stride map's smooth pieces), ``mode`` / ``in_plane_mode`` (eigenvalues),
    ``slot`` (the exact boundary points of each row). Variables: ``delta2``, ``delta1`` (and
    ``v`` for non-conservative hoppers), ``spectral_radius``, ``stable``, ``status`` (flag
    codes: ok, no_gait, each failure reason), ``residual``, ``n_pieces``, ``eigenvalues``,
    ``in_plane``, ``out_of_plane``, ``piece_leg``, ``piece_side`` and the ``boundary_*``
    table (``boundary_p``: the first axis's value at each fold, crossing, piece end or edge).
    ``boundaries``: "all" (every one), "stability" (only where the gait appears, vanishes or
    changes stability) or "none". With ``robust`` (``Robustness``), each stable gait also has
    its largest steps and its strides to a fall on rough ground (``atlases.robust``).

    With ``out`` (a directory) the atlas is the Zarr store ``out/atlas.zarr``, resumed if it
    exists for the same grid: a block marked done is skipped only if its chunk files are
    those its writer recorded (presence and size; with ``verify``, every value read back
    against the recorded SHA-256), else computed again (``attrs["blocks_damaged"]``).
    ``progress``: True for a bar on stderr, or a callable ``(message, done_points,
    total_points)``.

    Parameters
    ----------
    model : str or Model or Family
        A preset's name, a model file (``*.toml``), a Model or a Family.
    axes : dict
        ``{name: values}``: each name a design parameter of the family
        (``family(model).parameters``), its values a 1-D sequence of distinct, ordered
        numbers in the parameter's units (``Family.describe``: rad for angles, L0 for
        lengths, 1 for k̃, g̃ and shares). The grid is their product; rows run along the
        first axis.
    branches : sequence of str
        ``"lower"``, ``"upper"`` or both (the default), each once.
    fixed : dict, optional
        Values of other parameters (and the flags ``stance_gravity``, ``liftoff``,
        ``alternate``) held for the whole grid.
    out : str or os.PathLike, optional
        A directory for the Zarr store; None (the default) computes in memory.
    workers : int
        0 (the default): compute in this process; N: a ``LocalCluster`` of N worker
        processes (needs ``out``).
    scheduler : str, optional
        The address of a running Dask scheduler (needs ``out``, which its workers must see).
    rows_per_block : int, optional
        Rows of the first axis per block (the unit of work and of a resumed run); default
        chosen from the grid, or the store's own when resuming.
    rtol : float
        Relative tolerance of the stance integrator; default 1e-12.
    atol : float
        Absolute tolerance of the stance integrator; default 1e-12.
    boundaries : str
        ``"all"``, ``"stability"`` or ``"none"``.
    progress : bool or callable, optional
        True for a bar on stderr; a callable ``progress(message, done_points,
        total_points)`` (``util.progress.Progress``).
    verify : bool
        On a resumed store, read every value of the blocks marked done and compare it with
        the digest recorded when the block was written (default: presence and sizes only).
    worker_wait : float
        Seconds a Dask cluster may go without any worker before the atlas stops with
        ``ClusterLost`` (the store keeps the blocks done; the same call resumes); ``inf``
        waits for ever. Default 60.
    robust : Robustness, optional
        Robustness at each stable gait: ``Robustness(steps=True)`` for ``step_up`` and
        ``step_down`` (L0), ``Robustness(sigmas=(0.01, 0.02), runs=200, seed=0)`` for
        ``strides_to_fall``, ``strides_to_fall_half_width`` and ``strides_censored`` over a
        ``sigma`` dimension (Monte Carlo, each cell seeded on its own:
        ``atlases.robust.cell_seed``), with ``robust_status`` saying why a cell has none.
        Blocks are then about 100 points.

    Returns
    -------
    xarray.Dataset
        Over the axes' dimensions (in their order, with ``long_name`` and ``units``) and
        ``branch``: ``delta2``, ``delta1`` (rad; and ``v``, in v0, for a hopper that does
        not conserve energy), ``spectral_radius``, ``stable``, ``status``, ``residual``
        (rad) and ``n_pieces``; with ``piece`` (size 2 × the number of legs) as well:
        ``piece_leg``, ``piece_side``, ``out_of_plane``, and with ``mode`` (size d) or
        ``in_plane_mode`` (size d − 1): ``eigenvalues`` and ``in_plane`` (complex, NaN
        where absent). The ``boundary_*`` variables run over every axis but the first,
        ``branch`` and ``slot`` (at most 16 points per row). Lazy (Dask arrays) when read
        from a store.

    Raises
    ------
    ValueError
        If an axis is not a parameter of the family, its values are not distinct, ordered
        and valid hoppers, a branch or ``boundaries`` is not one of those allowed,
        ``workers`` or ``scheduler`` is given without ``out``, no Dask scheduler answers,
        or ``out`` holds a store of another grid.

    Examples
    --------
    >>> import hopperlab as hl
    >>> ds = hl.atlas("slip3d", {"k": [8.0, 10.0, 12.0], "beta2": [1.2, 1.25]})
    >>> ds.spectral_radius.dims, ds.k.attrs["units"], ds.delta2.attrs["units"]
    (('k', 'beta2', 'branch'), '1', 'rad')
    >>> ds.spectral_radius.sel(branch="lower").values.round(3)  # NaN: past the fold
    array([[1.225, 1.089],
           [  nan, 1.136],
           [  nan, 1.229]])
    """
    from ..maps.warmup import warm_up

    grid = make_grid(model, axes, branches, rtol=rtol, atol=atol, fixed=fixed,
                     boundaries=boundaries, robust=robust)
    for name, v, lo in (("rows_per_block", rows_per_block, 1), ("workers", workers, 0)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer))
                              or not lo <= v <= 10**9):
            raise ValueError(f"{name} = {v!r} must be a whole number ≥ {lo}")
    workers = int(workers)
    if not (is_number(worker_wait) and worker_wait > 0):
        raise ValueError(f"worker_wait = {worker_wait!r} must be a number of seconds > 0 "
                         "(inf: wait for ever)")
    if rows_per_block is None and out is not None:  # a rerun resumes with the store's blocks
        rows_per_block = store.stored_rows_per_block(Path(out))
    if scheduler is not None and out is None:
        raise ValueError("a Dask cluster writes into a store: give out= (a directory its "
                         "workers can reach)")
    if workers and out is None:
        raise ValueError("worker processes write into a store: give out= (a directory)")
    client = _client(scheduler) if scheduler is not None else None  # fails before any output
    if client is not None:  # its workers now, for the blocks' size
        workers_seen = max(1, len(client.scheduler_info().get("workers", {})))
    rpb = store.clamp_rows(grid, int(rows_per_block or store.block_rows(
        grid, workers_seen if client is not None else workers)))
    warm_up()
    bl = store.blocks(grid, rpb)
    if out is None:
        return _in_memory(grid, bl, rpb, _reporter(progress, grid.size))
    out = Path(out)
    marked = store.prepare(out, grid, rpb)
    done = store.sound(out, grid, rpb, marked, verify=verify)
    todo = [b for b in bl if b.index not in done]
    log.debug(f"atlas {out}: {len(bl)} blocks of {rpb} rows, {len(done)} done before, "
              f"{len(todo)} to compute")
    report = _reporter(progress, grid.size)
    report(sum(len(b.rows) for b in bl if b.index in done) * grid.shape[0])
    t0 = time.perf_counter()
    if scheduler is None and workers == 0:
        s = store.spec(grid)
        for b in todo:
            store.compute_block(s, str(out), b.index, rpb)
            store.mark_done(out, b)
            log.debug(f"atlas block {b.index} written ({len(b.rows)} rows)")
            report(len(b.rows) * grid.shape[0])
    else:
        _on_dask(grid, out, todo, rpb, min(workers, max(1, len(todo))), client, report,
                 worker_wait)
    report(None)
    ds = open_atlas(out)
    ds.attrs.update(seconds=time.perf_counter() - t0, blocks_total=len(bl),
                    blocks_computed=len(todo), blocks_damaged=len(marked - done),
                    points_computed=sum(len(b.rows) for b in todo) * grid.shape[0])
    return ds


@needs
def open_atlas(out) -> xr.Dataset:
    """The atlas store under ``out`` as a lazy Dataset.

    Parameters
    ----------
    out : str or os.PathLike
        The directory ``atlas`` wrote into (it holds ``atlas.zarr``).

    Returns
    -------
    xarray.Dataset
        The atlas, with the variables and dimensions ``atlas`` describes, as Dask arrays.
    """
    import xarray as xr

    return xr.open_zarr(Path(out) / "atlas.zarr")


def _in_memory(grid, bl, rpb, report):
    s = store.spec(grid)
    arrays = None
    for b in bl:
        _, a = store.compute_block(s, None, b.index, rpb)
        if arrays is None:
            arrays = {k: [] for k in a}
        for k, v in a.items():
            arrays[k].append(v)
        report(len(b.rows) * grid.shape[0])
    report(None)
    order = np.argsort(np.concatenate([b.rows for b in bl]))
    merged = {k: np.concatenate(v)[order] for k, v in arrays.items()}
    return store.dataset(grid, merged)


WORKER_WAIT = 60.0  # s a cluster may take to show its first worker


def _client(address: str):
    """A client of the running cluster at ``address``, with a worker, or one clear error."""
    from distributed import Client

    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    try:
        client = Client(address, timeout="10s")
    except (OSError, ValueError, TypeError) as e:
        raise ValueError(f"--scheduler {address}: no Dask scheduler answers there "
                         f"({' '.join(str(e).split())[:120]})") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT)
    except Exception:
        client.close()
        raise ValueError(f"--scheduler {address}: the scheduler has no workers (none joined "
                         f"within {WORKER_WAIT:g} s)") from None
    return client


POLL = 1.0  # s between looks at the cluster while no block finishes


class ClusterLost(RuntimeError):
    """The cluster had no worker for longer than the atlas may wait; the store keeps what is
    done, and the same call resumes it."""


def _on_dask(grid, out: Path, todo, rpb, workers, client, report, worker_wait):
    from distributed import wait

    from ..maps.warmup import load
    from ..util.cluster import local_cluster

    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    cluster = None
    if client is None:
        cluster, client = local_cluster(workers, preload=load)
    log.debug(f"atlas on the Dask scheduler at {client.scheduler.address} "
              f"({len(client.scheduler_info().get('workers', {}))} workers)")
    try:
        s = store.spec(grid)
        futures = {client.submit(store.compute_block, s, str(out.resolve()), b.index, rpb,
                                 pure=False, retries=3): b for b in todo}
        pending = set(futures)
        alone_since = None  # when the cluster was last seen without a worker
        while pending:
            try:
                done, pending = wait(pending, timeout=POLL, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished within POLL
                done = set()
            for fut in done:
                if fut.status != "finished":
                    fut.result()  # raises the block's error (held by the scheduler)
                fut.release()  # written to the store: the result itself stays unread, so
                b = futures[fut]  # no gather waits on a worker that has gone
                store.mark_done(out, b)
                log.debug(f"atlas block {b.index} written ({len(b.rows)} rows)")
                report(len(b.rows) * grid.shape[0])
            if done or client.scheduler_info().get("workers"):
                alone_since = None
            elif alone_since is None:
                alone_since = time.monotonic()
            elif time.monotonic() - alone_since > worker_wait:
                raise ClusterLost(
                    f"the Dask cluster has had no worker for {worker_wait:g} s, with "
                    f"{len(pending)} of {len(todo)} blocks still to do: start workers "
                    f"(dask worker {client.scheduler.address}) and run the same command again "
                    "to resume from the blocks done (or give a longer --worker-wait)")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _reporter(progress, total: int):
    """progress(n) adds n points; progress(None) ends."""
    if callable(progress):
        done = [0]

        def call(n):
            if n is not None:
                done[0] += n
                progress(f"{done[0]} of {total} points", done[0], total)
        return call
    if not progress:
        return lambda n: None
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    width = os.get_terminal_size(sys.stderr.fileno()).columns if tty else 0
    bar = tqdm(total=total, unit="pt", file=sys.stderr, ncols=width or 80, smoothing=0.1,
               disable=not tty, leave=False, desc="atlas")
    t0 = time.perf_counter()
    state = {"done": 0}

    def update(n):
        if n is None:
            bar.close()
            if not sys.stderr.isatty():
                dt = time.perf_counter() - t0
                print(f"hopperlab atlas: {state['done']} of {total} points in {dt:.1f} s",
                      file=sys.stderr)
            return
        state["done"] += n
        bar.update(n)
    return update
