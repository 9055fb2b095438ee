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


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of 2 single-threaded, warmed-up worker processes per test module."""
    pytest.importorskip("distributed")
    from distributed import Client

    from geoillum import distributed

    cluster = distributed.local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()
