"""Which cluster a distributed run uses: ``local:N``, ``tcp://HOST:PORT`` or a ``distributed.Client``."""
from __future__ import annotations

import os

from ..errors import InputError

__all__ = ["connect", "local_cluster", "WARM_PRELOAD"]

#: dask settings of a ``local:N`` cluster (its scheduler runs in this process, its workers beside it)
CLUSTER_CONFIG = {
    # a worker is sent its next task only when it is free (dask's default 1.1 sends 2 per
    # thread): no task waits on a busy worker while another is idle; tasks take 0.1-2 s, so
    # the extra round trip is cheap, and there is nothing left to steal
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.scheduler.work-stealing": False,
    # dask's own diagnostics (statistical profiler every 10 ms, event-loop tick every 20 ms,
    # system monitor): CPU taken from the workers' cores when every core runs a worker
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}
#: the dask preload module that warms a worker up at start (imports, numba kernels, OpenImageIO)
WARM_PRELOAD = "geoillum.distributed.warm"


def connect(scheduler):
    """``(client, owned)`` for ``local:N``, ``tcp://HOST:PORT`` or an existing ``distributed.Client``."""
    from distributed import Client

    if isinstance(scheduler, Client):
        return scheduler, False
    s = str(scheduler).strip()
    if s.startswith("local:"):
        try:
            n = int(s.split(":", 1)[1])
        except ValueError:
            n = 0
        if n < 1:
            raise InputError(f"--scheduler {scheduler!r}: local:N needs a worker count N >= 1, e.g. 'local:4'")
        return Client(local_cluster(n)), True
    if "://" in s:
        try:
            return Client(s, timeout="20s"), True
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler!r}: no dask scheduler answers there ({exc}); "
                             "start one with `dask scheduler` or use local:N") from None
    raise InputError(f"--scheduler {scheduler!r}: give local:N (a local cluster of N workers) "
                     "or tcp://HOST:PORT (a running dask scheduler)")


def local_cluster(n_workers: int, *, numba_threads: int | None = None, warm: bool = True, **kw):
    """A LocalCluster of single-threaded worker processes sharing this machine's cores.

    The numba kernels (normals, horizons, shadows) and OpenImageIO's EXR compression run
    ``cores // n_workers`` threads per worker (``NUMBA_NUM_THREADS`` in each worker's
    environment; :mod:`geoillum.distributed.warm` sets OpenImageIO's ``threads`` and
    ``exr_threads`` from it), so N workers do not oversubscribe the cores that one
    in-process run already uses.  With ``warm`` (default) every worker runs
    :func:`geoillum.distributed.warm.warm_up` while it starts (dask ``preload``), so the
    cluster is ready when this returns and the first task pays no imports or kernel loads.
    """
    import dask
    from distributed import LocalCluster

    threads = int(numba_threads or max(1, (os.cpu_count() or 1) // int(n_workers)))
    env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1", **kw.pop("env", {})}
    preload = list(kw.pop("preload", [])) + ([WARM_PRELOAD] if warm else [])
    with dask.config.set(CLUSTER_CONFIG):
        return LocalCluster(n_workers=int(n_workers), threads_per_worker=1, processes=True,
                            dashboard_address=None, env=env, preload=preload, **kw)
