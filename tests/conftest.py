"""Shared test fixtures: where the real DEMs live, and named tolerances."""
from __future__ import annotations

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
SHARED_DEM = SHARED / "dem"

DEG = 1.0  # tolerances are written as `0.02 * DEG`

ARCSEC = 1.0 / 3600.0


if os.environ.get("GEOILLUM_MUTANTS") == "1":
    # under tools/mutants.py (``make mutants``): hypothesis does not shrink a failing example.
    # The verdict is the same (the test fails on the first failing example); shrinking would
    # only look for a smaller one, seconds per killed mutant.  Loaded before the test modules
    # build their settings, which take their unset fields from the loaded profile.
    from hypothesis import Phase, settings as _settings

    _settings.register_profile("mutants", phases=[Phase.explicit, Phase.reuse, Phase.generate])
    _settings.load_profile("mutants")


def pytest_configure(config):
    """Before xdist starts its workers, fill numba's on-disk kernel cache in two processes.

    On a fresh clone every process that calls a kernel before its cache exists compiles it:
    both xdist workers, each dask worker and each CLI subprocess of the tests (minutes of CPU
    each). :func:`geoillum.distributed.warm.compile_kernels` compiles them once, two at a time
    (about 3 minutes on 2 cores; 5 s when cached). Runs in the xdist controller of a run with
    ``-n 2`` or more (``make test``), or wherever ``GEOILLUM_PRECOMPILE=1``; never with
    ``GEOILLUM_PRECOMPILE=0``.
    """
    flag = os.environ.get("GEOILLUM_PRECOMPILE", "")
    workers = getattr(config.option, "numprocesses", None) or 0
    if hasattr(config, "workerinput") or flag == "0" or not (flag == "1" or (isinstance(workers, int) and workers >= 2)):
        return
    from geoillum.distributed.warm import compile_kernels

    config.stash[_PRECOMPILE_S] = compile_kernels()


_PRECOMPILE_S = pytest.StashKey[float]()


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Say how long the kernel cache took (a fresh clone's first run: minutes; later: seconds)."""
    if _PRECOMPILE_S in config.stash:
        terminalreporter.write_line(f"numba kernels compiled or loaded from cache in {config.stash[_PRECOMPILE_S]:.0f} s "
                                    "before the tests (tests/conftest.py)")


@pytest.fixture(scope="session")
def shared_dem():
    """Return a function name -> pathlib.Path of a real DEM in ../shared/dem, or skip."""

    def get(name: str) -> pathlib.Path:
        path = SHARED_DEM / name
        if not path.exists():
            pytest.skip(f"real DEM {name} not available: ../shared/dem is absent (fresh user clone)")
        return path

    return get


#: how long a test waits for the cluster's workers: a worker's start includes its warm-up, which on
#: a fresh clone compiles the numba kernels (a minute or more on a busy machine) [s]
WORKERS_WAIT_S = 900.0
N_WORKERS = 2


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of 2 single-threaded, warmed-up worker processes per test module."""
    pytest.importorskip("distributed")
    from distributed import Client

    from geoillum import distributed

    cluster = distributed.local_cluster(N_WORKERS)
    c = Client(cluster)
    workers_back(c)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(autouse=True)
def _all_workers_back(request):
    """A test that uses ``client`` starts with both workers registered: a worker killed by an
    earlier test (its nanny restarts it, warm-up included) is waited for, however long a busy
    machine takes, instead of the test seeing one worker because it came early."""
    if "client" in request.fixturenames:
        workers_back(request.getfixturevalue("client"))


#: how long a nanny gets to restart its worker before the cluster replaces it [s]
RESTART_WAIT_S = 180.0


def workers_back(client, n=N_WORKERS):
    """Wait for ``n`` workers; a nanny that gave up restarting its worker is replaced.

    A nanny whose worker died restarts it, but if that restart fails (on a busy machine, seen
    once in several full runs under load) the nanny closes for good and its slot stays empty.
    After :data:`RESTART_WAIT_S` the nannies without a registered worker are dropped from the cluster's spec and the
    cluster is scaled back to ``n`` (new, warmed-up workers), then waited for as before.
    """
    try:
        client.wait_for_workers(n, timeout=RESTART_WAIT_S)
        return
    except TimeoutError:
        pass
    cluster = client.cluster
    registered = set(client.scheduler_info()["workers"])
    lost = [name for name, w in list(cluster.workers.items())  # closed, or still without a worker
            if getattr(w, "worker_address", None) not in registered]
    for name in lost:
        cluster.worker_spec.pop(name, None)  # the cluster closes what is not in its spec
    cluster.scale(n)
    client.wait_for_workers(n, timeout=WORKERS_WAIT_S)
