"""A local Dask cluster of single-threaded worker processes, for the parts of a job that run
side by side (atlas blocks, the paper's parts).

Each worker runs one task at a time and is itself single-threaded: numba, OpenMP and BLAS
get one thread each, so that N workers keep N cores busy and no more. These variables are
set before the worker processes start (Dask's ``pre-spawn-environ``): a worker imports its
parent's main module first, and a main module that imports numba (any script or console
entry point that imports hopperlab's kernels) would otherwise fix numba's thread count
before the worker's own environment is applied, and two workers would each run numba on
every core.
"""

from __future__ import annotations

import logging

ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1"}


def local_cluster(workers: int, preload=None):
    """(cluster, client): a ``LocalCluster`` of ``workers`` single-threaded processes on this
    machine, its dashboard on a free port, its logs silenced, and a client of it.
    ``preload``: run on every worker as it starts, beside the caller (``maps.warmup.load``:
    the kernels from the cache, so that a worker's first task does not wait for them)."""
    import dask
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    spawn = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **ONE_THREAD}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": spawn}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL,
                               env=ONE_THREAD)
    client = Client(cluster)
    if preload is not None:
        client.run(_in_background, preload, wait=False)
    return cluster, client


async def _in_background(fn) -> None:
    """``fn()`` on a thread of the worker beside its tasks (Dask runs a function on every
    worker without waiting only as a coroutine)."""
    import asyncio

    asyncio.get_running_loop().run_in_executor(None, fn)
