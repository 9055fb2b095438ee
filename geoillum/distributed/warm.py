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
import subprocess
import sys
import tempfile
import time

import numpy as np

__all__ = ["warm_up", "dask_setup", "set_image_threads", "compile_kernels"]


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
    from ..pipeline.job import run_job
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


def _compile_part(part: int) -> None:
    """Compile (or load from numba's on-disk cache) one share of the numba kernels.

    Part 0: the horizon sweep (``_sweep_range``, about 60 % of all compile time; finite and
    unlimited search distance) and then the whole :func:`warm_up` job, whose other kernels part 1
    has cached by then. Part 1: the normals kernel and the per-timestep shadow and sky-view
    kernels, the types the job passes them.
    """
    if part == 0:
        from ..terrain.shadows import horizon_angles

        z = np.linspace(0.0, 50.0, 16 * 12, dtype=np.float32).reshape(16, 12)
        for d in (300.0, None):
            horizon_angles(z, dx_m=30.0, dy_m=30.0, n_sectors=4, max_distance_m=d)
        warm_up()
    else:
        from ..terrain.normals import normals_array
        from ..terrain.shadows import shadow_from_horizons, sky_view_factor

        z = np.linspace(0.0, 50.0, 16 * 12, dtype=np.float32).reshape(16, 12)
        normals_array(z, 30.0, 30.0)
        hz = np.full((4, 16, 12), -0.1, dtype=np.float32)
        shadow_from_horizons(hz, azimuth_deg=90.0, altitude_deg=5.0)
        sky_view_factor(hz)


def compile_kernels(timeout_s: float = 3600.0) -> float:
    """Fill numba's on-disk cache for the kernels a run uses, in two processes at once; seconds.

    A fresh install compiles each kernel in the first process that calls it (several minutes
    of CPU), and every process started before that cache is written compiles it again: pytest's
    workers, dask workers, the CLI. This compiles the kernels once, split across two processes
    so that the longest compile (the horizon sweep) runs beside all the others. With a warm
    cache it costs two interpreter starts. A part that fails is not an error: the kernels it
    did not cache are compiled where they are first used, as without this call.
    """
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", f"from geoillum.distributed.warm import _compile_part; "
                                                     f"_compile_part({part})"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for part in (0, 1)]
    for p in procs:
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    return time.perf_counter() - t0
