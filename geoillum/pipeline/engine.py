"""One timestep over a grid: runs only the planned stages.

Data flow: :func:`prepare_terrain` (once per run: geometry, normals, horizons, sky view)
→ :func:`light_timestep` (per timestep: directions per cell / per tile / coarse grid →
light above the atmosphere → extinction → Eq. 20 on each normal → lux per source → total →
luminance, Eq. 21).  The ephemeris comes in already evaluated for the timestep.
"""
from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..light import surface
from ..astro.coordinates import enu_array
from ..astro.ephemeris import Ephemeris, SourceDirection, source_direction
from . import Pipeline, as_pipeline
from .plan import TimestepPlan


class Stages:
    """Wall time and call count per stage; the run summary prints it, tests read ``calls``."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)
        self.skipped = defaultdict(int)

    @contextmanager
    def __call__(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0
            self.calls[name] += 1

    def skip(self, name: str):
        self.skipped[name] += 1

    def table(self) -> str:
        rows = ["| stage | calls | seconds | skipped |", "|---|---:|---:|---:|"]
        for k in sorted(set(self.seconds) | set(self.skipped)):
            rows.append(f"| {k} | {self.calls.get(k, 0)} | {self.seconds.get(k, 0.0):.3f} | {self.skipped.get(k, 0)} |")
        return "\n".join(rows)


@dataclass
class PreparedTerrain:
    """Everything per cell that does not change between timesteps."""

    elevation_m: np.ndarray  #: float32 (ny, nx), NaN = nodata
    valid: np.ndarray  #: bool (ny, nx)
    lat_deg: np.ndarray  #: (ny, 1) on geographic grids, else (ny, nx) [deg]
    lon_deg: np.ndarray  #: (1, nx) on geographic grids, else (ny, nx) [deg]
    normal: tuple  #: (east, north, up) float32 arrays (ny, nx)
    slope_deg: np.ndarray
    aspect_deg: np.ndarray
    centre_lat_deg: float
    centre_lon_deg: float
    convergence_deg: np.ndarray | float  #: grid-north → true-north angle [deg]
    dx_m: np.ndarray | float
    dy_m: float
    k_norm: np.ndarray | float = 1.0
    horizons: np.ndarray | None = None  #: (K, ny, nx) horizon elevation angles [rad]
    sky_view: np.ndarray | None = None  #: (ny, nx) [-]

    @property
    def shape(self):
        return self.elevation_m.shape


def directions(terrain: PreparedTerrain, eph: Ephemeris, source: str, scene, *,
               azimuth: bool = False) -> SourceDirection:
    """A source's direction at every cell, where the scene's ``directions`` choice evaluates it
    (``scene``: a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`)."""
    d = as_pipeline(scene).directions
    kw = d.options(source)
    if d.mode == "per_cell":
        return source_direction(eph, source, terrain.lat_deg, terrain.lon_deg, terrain.elevation_m,
                                azimuth=azimuth, dtype=np.float32, **kw)
    if d.mode == "per_tile":
        return source_direction(eph, source, terrain.centre_lat_deg, terrain.centre_lon_deg, 0.0, **kw)
    return _coarse_directions(terrain, eph, source, d.grid_step, kw)


def coarse_index(n, step):
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _interp_weights(n, idx):
    pos = np.arange(n, dtype=np.float64)
    j = np.clip(np.searchsorted(idx, pos, side="right") - 1, 0, len(idx) - 2) if len(idx) > 1 else np.zeros(n, int)
    if len(idx) == 1:
        return j, j, np.zeros(n)
    w = (pos - idx[j]) / (idx[j + 1] - idx[j])
    return j, j + 1, w


def _coarse_directions(terrain, eph, source, step, kw):
    ny, nx = terrain.shape
    ri, ci = coarse_index(ny, step), coarse_index(nx, step)
    lat = np.broadcast_to(terrain.lat_deg, (ny, nx))[np.ix_(ri, ci)]
    lon = np.broadcast_to(terrain.lon_deg, (ny, nx))[np.ix_(ri, ci)]
    el = np.nan_to_num(terrain.elevation_m[np.ix_(ri, ci)])
    d = source_direction(eph, source, lat, lon, el, **kw)
    r0, r1, wr = _interp_weights(ny, ri)
    c0, c1, wc = _interp_weights(nx, ci)
    v = enu_array(d.enu)
    rows = v[:, r0, :] * (1 - wr)[None, :, None] + v[:, r1, :] * wr[None, :, None]
    full = rows[:, :, c0] * (1 - wc)[None, None, :] + rows[:, :, c1] * wc[None, None, :]
    full /= np.sqrt(np.sum(full * full, axis=0))
    alt = np.degrees(np.arcsin(np.clip(full[2], -1, 1)))
    az = np.mod(np.degrees(np.arctan2(full[0], full[1])), 360.0)
    dist = None
    if d.distance_km is not None and np.ndim(d.distance_km) == 0:
        dist = d.distance_km  # geocentric: one distance for the tile
    elif d.distance_km is not None:
        dd = d.distance_km
        rows_d = dd[r0, :] * (1 - wr)[:, None] + dd[r1, :] * wr[:, None]
        dist = rows_d[:, c0] * (1 - wc)[None, :] + rows_d[:, c1] * wc[None, :]
    tr = d.true_altitude_deg
    rows_t = tr[r0, :] * (1 - wr)[:, None] + tr[r1, :] * wr[:, None]
    true_alt = rows_t[:, c0] * (1 - wc)[None, :] + rows_t[:, c1] * wc[None, :]
    return SourceDirection(enu=full, altitude_deg=alt, true_altitude_deg=true_alt, azimuth_deg=az, distance_km=dist)


@dataclass
class Block:
    """What a stage's :meth:`~geoillum.pipeline.LightStage.compute` sees: one block at one timestep."""

    terrain: PreparedTerrain
    pipeline: Pipeline
    eph: Ephemeris
    tplan: TimestepPlan
    timer: Stages
    c: float  #: extinction coefficient of Eq. 15
    dirs: dict  #: source -> SourceDirection computed so far

    def direction(self, source: str, *, azimuth: bool = False) -> SourceDirection:
        return directions(self.terrain, self.eph, source, self.pipeline, azimuth=azimuth)


def light_timestep(terrain: PreparedTerrain, scene, eph: Ephemeris, tplan: TimestepPlan,
                   stages: Stages, *, extinction_coefficient: float | None = None):
    """Light every cell at one timestep: run the light stages the timestep plan keeps.

    ``scene`` is a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`.  Returns
    ``(channels, skipped)``: ``channels`` maps channel names (``sun.lux``, ``moon.lux``,
    ``stars.lux``, ``sky.lux``, ``sun.shadow``, ``total.lux``, ``luminance``) to float32 (ny, nx)
    arrays, NaN on nodata cells; ``skipped`` lists ``(stage, reason)`` pairs decided at run time
    (none: every decision is the plan's, so a tiled run decides exactly as a whole-tile run).
    """
    pipeline = as_pipeline(scene)
    shape = terrain.shape
    c = pipeline.atmosphere.extinction_coefficient() if extinction_coefficient is None else extinction_coefficient
    blk = Block(terrain, pipeline, eph, tplan, stages, c, {})
    out: dict[str, np.ndarray] = {}
    total = np.zeros(shape, dtype=np.float32)  # the output precision; see plan.FLOAT32_HALF_ULP
    planned_skips = dict(tplan.skipped)
    for stage in pipeline.light:  # in summation order: the stars last (see geoillum.pipeline.plan)
        if not stage.runs(tplan):
            if any(p in planned_skips for p in stage.parts):
                stages.skip(f"light.{stage.name}")
            continue
        lux, chans = stage.compute(blk)
        out.update(chans)
        if lux is not None:
            total += lux
    with stages("total"):
        out["total.lux"] = total
        out["luminance"] = surface.luminance_cd_m2(total, k_norm=terrain.k_norm).astype(np.float32)  # Eq. 21
        if not terrain.valid.all():
            for v in out.values():
                v[~terrain.valid] = np.nan
    return out, []
