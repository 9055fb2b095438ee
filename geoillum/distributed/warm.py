"""Warm a dask worker up at start: imports, numba kernels and OpenImageIO before the first task.

A dask *preload* module: :func:`geoillum.distributed.local_cluster` passes it to every worker
it starts; for a cluster of your own, start the workers with

    dask worker tcp://HOST:8786 --preload geoillum.distributed.warm

Without it a worker pays, inside its first task, for importing geoillum, numba, pyproj and
OpenImageIO and for loading every numba kernel from its on-disk cache (or compiling it):
seconds that do not parallelise.  :func:`warm_up` pays them once, while the worker starts,
by running a tiny tiled job (a synthetic 48×48 geographic DEM, shadows and sky view on, a day
and a night timestep) in a temporary folder, through the same functions a task calls.
"""
from __future__ import annotations

import os
import pathlib
import tempfile
import time

import numpy as np

__all__ = ["warm_up", "dask_setup", "set_image_threads"]


def set_image_threads(threads: int | None = None) -> int:
    """OpenImageIO's worker threads (EXR compression) = ``threads`` or ``NUMBA_NUM_THREADS`` if set."""
    import OpenImageIO as oiio

    n = int(threads or os.environ.get("NUMBA_NUM_THREADS", 0) or 0)
    if n > 0:
        oiio.attribute("threads", n)
        oiio.attribute("exr_threads", n)
    return oiio.get_int_attribute("threads")


def _synthetic_dem(path: pathlib.Path, n: int = 48) -> None:
    import rasterio
    from rasterio.transform import from_origin

    y, x = np.mgrid[0:n, 0:n].astype(np.float32)
    z = 1500.0 + 400.0 * np.sin(x / 7.0) * np.cos(y / 9.0) + 3.0 * x
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1, dtype="float32", crs="EPSG:4326",
                       transform=from_origin(8.0, 46.5, 1 / 1200, 1 / 1200), nodata=-32768.0) as dst:
        dst.write(z.astype(np.float32), 1)


def warm_up() -> float:
    """Run a tiny tiled job in this process (imports, numba kernels, EXR writer); returns seconds."""
    t0 = time.perf_counter()
    from ..config import validate_mapping
    from ..job import run_job
    from . import tasks  # noqa: F401  (what a task imports)

    set_image_threads()
    with tempfile.TemporaryDirectory(prefix="geoillum-warm-") as d:
        dem = pathlib.Path(d) / "warm.tif"
        _synthetic_dem(dem)
        cfg = validate_mapping({
            "dem": str(dem), "times": ["2026-06-21T10:00:00Z", "2026-06-21T22:00:00Z"],
            "scene": {"preset": "undeger2009", "terrain": {"shadows": True, "sky_view": True, "sectors": 8,
                                                           "max_distance_km": 0.5}},
            "output": {"path": str(pathlib.Path(d) / "warm.exr"), "summary": True, "tiles": {"side_cells": 24},
                       "layers": ["sun.lux", "moon.lux", "stars.lux", "total.lux", "luminance", "sun.shadow",
                                  "moon.shadow", "sky_view"]}}, base=d)
        run_job(cfg, progress=False)
    return time.perf_counter() - t0


def dask_setup(worker) -> None:
    """dask calls this in every worker process that preloads this module, before it takes tasks.

    A warm-up that fails (no writable temp folder, say) is logged and the worker starts cold:
    its first task pays the imports, nothing else changes.
    """
    try:
        worker.geoillum_warm_up_s = warm_up()
    except Exception as exc:  # noqa: BLE001 - a cold worker still computes the right answer
        import logging

        logging.getLogger("distributed.worker").warning("geoillum warm-up failed (%s: %s); the worker "
                                                       "starts cold", type(exc).__name__, exc)
        worker.geoillum_warm_up_s = None
