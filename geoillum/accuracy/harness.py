"""Light an in-memory DEM at given times: the raster engine without files.

:func:`light_dem` runs the same steps as ``geoillum run`` (cell geometry → stage plan →
prepared terrain → :func:`geoillum.pipeline.engine.light_timestep` per timestep) and returns the
channels as float32 ``(time, y, x)`` arrays.  :func:`make_dem` builds a DEM ``DataArray`` in
the project's convention (CONTRIBUTING.md) from a plain array.  The accuracy study and the
hard-case tests use both; a caller that wants rasters in memory can too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..pipeline.engine import PreparedTerrain, Stages, light_timestep
from ..astro.ephemeris import compute_ephemeris
from ..pipeline.job import coarse_grid, prepare_terrain
from ..pipeline import compile_scene
from ..pipeline.plan import RunPlan, make_plan
from ..config.scene import Scene


def make_dem(z, *, west_deg=0.0, north_deg=0.0, dx_deg=1.0 / 1200, dy_deg=1.0 / 1200, crs="EPSG:4326",
             source="in-memory"):
    """A geographic (or ``crs``) DEM ``DataArray`` from an elevation array, row 0 north.

    Parameters
    ----------
    z : array_like (ny, nx) — elevation [m], NaN = nodata
    west_deg, north_deg : float — west and north edges of the grid (cell edges) [deg or CRS units]
    dx_deg, dy_deg : float — cell size [deg or CRS units]
    """
    from ..terrain.readers import build_dem

    z = np.asarray(z, dtype=np.float32)
    if z.ndim != 2:
        raise ValueError(f"z must be a 2-D array (ny, nx), got shape {z.shape!r}")
    return build_dem(z, transform=(dx_deg, 0.0, west_deg, 0.0, -dy_deg, north_deg), crs=crs,
                     registration="area", source=source, nodata=np.nan, check_empty=False)


@dataclass
class LitDEM:
    """Result of :func:`light_dem`."""

    channels: dict  #: channel -> float32 (time, y, x); every planned channel, 0 where skipped
    plan: RunPlan
    terrain: PreparedTerrain
    stages: Stages


def light_dem(dem, scene: Scene, jd, *, geometry=None, terrain: PreparedTerrain | None = None) -> LitDEM:
    """Light ``dem`` under ``scene`` at Julian dates ``jd`` (UT) with the raster engine.

    A source below the horizon over the whole DEM is 0, a source skipped as negligible is 0
    too (the job writes NaN there; here 0 keeps sums simple).  Nodata cells are NaN.
    """
    from ..terrain import cell_geometry

    jd = np.atleast_1d(np.asarray(jd, dtype=np.float64))
    stages = Stages()
    geom = geometry if geometry is not None else cell_geometry(dem)
    ny, nx = dem.shape
    lat2 = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon2 = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    eph = compute_ephemeris(jd, delta_t=compile_scene(scene).delta_t)
    clat, clon, half = coarse_grid(geom, ny, nx)
    plan = make_plan(scene, eph, coarse_lat=clat, coarse_lon=clon, half_diag_deg=half,
                     centre_lat=float(lat2[ny // 2, nx // 2]), centre_lon=float(lon2[ny // 2, nx // 2]))
    if terrain is None:
        terrain = prepare_terrain(dem, scene, stages, geometry=geom)
    out = {ch: np.zeros((jd.size, ny, nx), dtype=np.float32) for ch in plan.channels}
    for tp in plan.timesteps:
        channels, _ = light_timestep(terrain, scene, eph.at(tp.index), tp, stages)
        for ch, v in channels.items():
            out.setdefault(ch, np.zeros((jd.size, ny, nx), dtype=np.float32))[tp.index] = v
    for v in out.values():
        v[:, ~terrain.valid] = np.nan
    return LitDEM(channels=out, plan=plan, terrain=terrain, stages=stages)
