"""Per-cell night events: when direct light of the Sun or the Moon first and last reaches each
cell, and for how long, with the terrain.

A cell sees a source when the source's apparent altitude is above 0 and above the cell's own
terrain horizon toward it (the sector horizons the run precomputed, interpolated in azimuth as
the cast shadows are: :func:`geoillum.terrain.horizons.is_shadowed`); without horizons (no
sector shadows) when it is above 0.  Between two timesteps whose states differ, the crossing is
solved per cell by bisection on the source's track (its direction at the cell, at any instant,
from the ephemeris) to :data:`TOLERANCE_MIN`, so the times are right to the minute whatever the
run's step (two crossings inside one step are not seen: at 15 min, a source that clears and
hides again within it).

Layers (float32, NaN where the source never reaches the cell): ``{s}.first_direct_min`` and
``{s}.last_direct_min`` [minutes since the run's first timestep, :attr:`NightEvents.epoch_utc`]
and ``{s}.hours_direct`` [h], for ``s`` the Sun and the Moon when the scene has them.
"""
from __future__ import annotations

import numpy as np

from ..astro.ephemeris import compute_ephemeris, source_direction
from .stages import as_pipeline

TOLERANCE_MIN = 0.25  #: the bisection stops when the bracket is shorter [min]
MINUTES_PER_DAY = 1440.0


def _horizon_at(horizons, az_grid_deg, rows, cols):
    """Sector horizon [rad] toward grid azimuths at cells (rows, cols), as the shadow kernels do."""
    k = horizons.shape[0]
    step = 360.0 / k
    u = np.mod(az_grid_deg, 360.0) / step
    k0 = np.floor(u).astype(int)
    f = u - k0
    k0 %= k
    k1 = (k0 + 1) % k
    h0 = horizons[k0, rows, cols].astype(np.float64)
    h1 = horizons[k1, rows, cols].astype(np.float64)
    return h0 + f * (h1 - h0)


def _sees(terrain, pipeline, source, jd, rows, cols):
    """Whether the cells (rows, cols) see ``source`` at ``jd`` (an array, one instant per cell)."""
    lat = np.broadcast_to(terrain.lat_deg, terrain.shape)[rows, cols]
    lon = np.broadcast_to(terrain.lon_deg, terrain.shape)[rows, cols]
    elev = np.nan_to_num(terrain.elevation_m[rows, cols])
    eph = compute_ephemeris(jd, delta_t=pipeline.delta_t)
    d = source_direction(eph, source, lat, lon, elev, **pipeline.directions.options(source))
    alt = np.asarray(d.altitude_deg, dtype=np.float64)
    up = alt > 0.0
    if terrain.horizons is not None:
        conv = np.broadcast_to(terrain.convergence_deg, terrain.shape)[rows, cols]
        h = _horizon_at(terrain.horizons, np.asarray(d.azimuth_deg) + conv, rows, cols)
        up &= ~(h > np.radians(alt))  # THE shadow rule: horizon strictly above the source
    return up


def event_channel_names(scene) -> list[str]:
    """The layers :class:`NightEvents` writes for ``scene`` (its Sun and Moon stages)."""
    pipeline = as_pipeline(scene)
    return [f"{s}.{what}" for s in ("sun", "moon") if pipeline.stage(s) is not None
            for what in ("first_direct_min", "last_direct_min", "hours_direct")]


class NightEvents:
    """Accumulates the events of the run's timesteps (in time order) on prepared terrain."""

    def __init__(self, terrain, scene, jd_first: float):
        self.terrain, self.pipeline = terrain, as_pipeline(scene)
        self.sources = tuple(s for s in ("sun", "moon") if self.pipeline.stage(s) is not None)
        self.jd0 = float(jd_first)
        shape = terrain.shape
        self.rows, self.cols = np.nonzero(terrain.valid)
        n = self.rows.size
        self.first = {s: np.full(n, np.nan) for s in self.sources}
        self.last = {s: np.full(n, np.nan) for s in self.sources}
        self.hours = {s: np.zeros(n) for s in self.sources}
        self.prev = None  # (jd, {source: state})
        self.shape = shape

    @property
    def epoch_utc(self) -> str:
        from ..astro.timescale import jd_to_iso

        return jd_to_iso(self.jd0)

    def add(self, jd: float) -> None:
        """The states at the next timestep ``jd`` [JD, UT]; crossings since the last one solved."""
        jd = float(jd)
        n = self.rows.size
        state = {s: _sees(self.terrain, self.pipeline, s, np.full(n, jd), self.rows, self.cols) for s in self.sources}
        if self.prev is None:
            for s in self.sources:
                self.first[s][state[s]] = jd
                self.last[s][state[s]] = jd
        else:
            jd_prev, before = self.prev
            for s in self.sources:
                self._interval(s, jd_prev, jd, before[s], state[s])
        self.prev = (jd, state)

    def _interval(self, s, t0, t1, a, b):
        both = a & b
        self.hours[s][both] += (t1 - t0) * 24.0
        self.last[s][both] = t1
        change = np.nonzero(a != b)[0]
        if change.size:
            lo, hi = np.full(change.size, t0), np.full(change.size, t1)
            rising = b[change]  # dark -> lit
            rows, cols = self.rows[change], self.cols[change]
            while (hi - lo).max() * MINUTES_PER_DAY > TOLERANCE_MIN:
                mid = 0.5 * (lo + hi)
                sees = _sees(self.terrain, self.pipeline, s, mid, rows, cols)
                crossed = sees == rising  # the change happened before ``mid``
                hi, lo = np.where(crossed, mid, hi), np.where(crossed, lo, mid)
            t = 0.5 * (lo + hi)
            up, down = change[rising], change[~rising]
            self.hours[s][up] += (t1 - t[rising]) * 24.0
            self.hours[s][down] += (t[~rising] - t0) * 24.0
            self.first[s][up] = np.where(np.isnan(self.first[s][up]), t[rising], self.first[s][up])
            self.last[s][up] = t1
            self.last[s][down] = t[~rising]

    def channels(self) -> dict[str, np.ndarray]:
        out = {}
        for s in self.sources:
            for name, v in ((f"{s}.first_direct_min", (self.first[s] - self.jd0) * MINUTES_PER_DAY),
                            (f"{s}.last_direct_min", (self.last[s] - self.jd0) * MINUTES_PER_DAY),
                            (f"{s}.hours_direct", np.where(np.isnan(self.first[s]), np.nan, self.hours[s]))):
                grid = np.full(self.shape, np.nan, dtype=np.float32)
                grid[self.rows, self.cols] = v
                out[name] = grid
        return out

    def joined(self, night):
        """One summary part: the night summary's layers and these events (channels, attributes)."""
        return _Joined(night, self)

    def attributes(self) -> dict[str, object]:
        return {"geoillum:events_epoch_utc": self.epoch_utc,
                "geoillum:events_units": "first/last_direct_min: minutes since events_epoch_utc; hours_direct: h",
                "geoillum:events_tolerance_min": TOLERANCE_MIN}


class _Joined:
    """The night summary's layers and the per-cell direct-light events, one summary part."""

    def __init__(self, night, events):
        self.night, self.events = night, events

    def channels(self):
        return {**self.night.channels(), **self.events.channels()}

    def attributes(self):
        return {**self.night.attributes(), **self.events.attributes()}
