"""Shared test fixtures: where the real DEMs live, and named tolerances."""
from __future__ import annotations

import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
SHARED_DEM = SHARED / "dem"

DEG = 1.0  # tolerances are written as `0.02 * DEG`
ARCSEC = 1.0 / 3600.0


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
    c.wait_for_workers(N_WORKERS, timeout=WORKERS_WAIT_S)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(autouse=True)
def _all_workers_back(request):
    """A test that uses ``client`` starts with both workers registered: a worker killed by an
    earlier test (its nanny restarts it, warm-up included) is waited for, however long a busy
    machine takes, instead of the test seeing one worker because it came early."""
    if "client" in request.fixturenames:
        request.getfixturevalue("client").wait_for_workers(N_WORKERS, timeout=WORKERS_WAIT_S)
