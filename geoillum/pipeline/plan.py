"""The stage plan: what a scene calls for, per timestep, decided before any cell is lit.

A disabled source, effect or layer is never computed.  A source that is below the horizon
over the whole tile at a timestep is skipped; that is decided here from a coarse grid of
the tile with a rigorous margin (every cell lies within the coarse grid's half-diagonal of
a coarse node, and a source's geometric altitude changes by at most the angle between two
places' verticals, so the coarse maximum plus the half-diagonal bounds the maximum over
every cell; refraction, which raises an altitude monotonically, is applied to that bound).
Whether a source is negligible against float32 precision (starlight at noon: below half an
ulp of every cell's total, :func:`half_ulp32`) is decided here too, from a lower bound of
the other light that holds in every cell (the diffuse day sky: a sunlit slope may face away
from the Sun, but no cell escapes the sky, which reaches a plane of any slope at ≥ half its
horizontal value), and only when the scene allows it (``skip_negligible``).  Starlight, added
last, then leaves every total bit-identical; a sky term, summed into the sky before that is
rounded to float32, may still move a total by up to 2 ulps.  Every decision is made
once per timestep for the whole DEM, so a tiled run decides exactly as a whole-tile run.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..astro.ephemeris import Ephemeris, source_direction
from ..astro.timescale import jd_to_iso
from ..config.scene import Scene
from .stages import FLOAT32_HALF_ULP, NEGLIGIBLE, Pipeline, as_pipeline, half_ulp32  # noqa: F401  (the plan's API)

#: Slack on the altitude bounds for what the coarse grid does not see [deg]: a cell's height
#: (with parallax a cell 9 km up sees the Moon ≤ 0.0014° lower than the grid's 0 m), the
#: engine's float32 directions (3e-6°) and refraction table (1e-6°)
DIRECTION_MARGIN_DEG = 0.05
#: the most ground per radian of turn of the vertical on WGS84: the polar radius of curvature
#: a/√(1−e²) [km]; moving that far turns the topocentric Moon by ≤ R/(d − R) besides [rad]
PARALLAX_RADIUS_KM = 6399.594


@dataclass(frozen=True)
class TimestepPlan:
    index: int
    jd: float
    time_utc: str
    sources: tuple  #: direct sources to compute: subset of ("sun", "moon", "stars")
    diffuse: tuple  #: diffuse sky terms: subset of ("sun.sky", "moon.sky")
    shadows: tuple  #: sources whose cast shadows are computed
    skipped: tuple  #: ((stage, reason), ...)
    centre: dict = field(default_factory=dict)  #: source alt/az at the tile centre [deg], moon fraction

    @property
    def negligible(self) -> frozenset:
        """Stages skipped as negligible (not computed: their channel is NaN, not 0)."""
        return frozenset(stage for stage, why in self.skipped if why.startswith(NEGLIGIBLE))

    def describe(self) -> str:
        run = ", ".join(self.sources + self.diffuse) or "nothing"
        sk = "; ".join(f"{n}: {r}" for n, r in self.skipped) or "-"
        c = self.centre
        return (f"{self.time_utc}  sun {c.get('sun_altitude_deg', float('nan')):6.2f}°  "
                f"moon {c.get('moon_altitude_deg', float('nan')):6.2f}° ({c.get('moon_fraction', float('nan')):.2f})  "
                f"run: {run}" + (f"  shadows: {', '.join(self.shadows)}" if self.shadows else "") + f"  skipped: {sk}")


@dataclass(frozen=True)
class RunPlan:
    scene: Scene
    terrain_stages: tuple  #: ("geometry", "normals", "horizons", "sky_view")
    timesteps: tuple  #: TimestepPlan per instant
    channels: tuple  #: every channel any timestep part may hold

    def describe(self) -> str:
        lines = [f"scene preset {self.scene.preset}; terrain stages: {', '.join(self.terrain_stages)}",
                 f"channels: {', '.join(self.channels)}"]
        lines += [t.describe() for t in self.timesteps]
        return "\n".join(lines)


def tile_altitude_bounds(eph: Ephemeris, source: str, coarse_lat, coarse_lon, half_diag_deg, scene):
    """(max, min) apparent altitude of a source over a tile, from a coarse grid + margin [deg].

    Every cell is within ``half_diag_deg`` of arc of a coarse node (:func:`geoillum.pipeline.job.coarse_grid`).
    The geometric altitude of the Sun (or the geocentric Moon) changes by at most the angle
    between two places' verticals, that arc; with parallax the topocentric Moon by at most
    (1 + R/(d − R)) times it (the observer moves R per radian, R ≤ :data:`PARALLAX_RADIUS_KM`).
    So the coarse extremes ± that arc ± :data:`DIRECTION_MARGIN_DEG` bound every cell's true
    altitude.  Refraction raises an altitude monotonically, so it is applied to the bounds, not
    to the nodes: applied first, its taper below −1° (slope 4/3) would outgrow the arc.
    ``scene`` is a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`.
    """
    dirs = as_pipeline(scene).directions
    parallax = dirs.options(source)["parallax"]
    d = source_direction(eph, source, coarse_lat, coarse_lon, 0.0, parallax=parallax, refraction="none",
                         azimuth=False)
    alt = d.true_altitude_deg
    stretch = 1.0 + PARALLAX_RADIUS_KM / (float(eph.moon_distance_km) - PARALLAX_RADIUS_KM) if parallax else 1.0
    margin = stretch * half_diag_deg + DIRECTION_MARGIN_DEG
    hi, lo = float(np.max(alt)) + margin, float(np.min(alt)) - margin
    if dirs.refraction != "none":
        from ..astro.coordinates import refraction_deg

        hi, lo = (h + float(refraction_deg(np.clip(h, -90.0, 90.0), model=dirs.refraction)) for h in (hi, lo))
    return hi, lo


@dataclass
class PlanContext:
    """What a stage's :meth:`~geoillum.pipeline.LightStage.decide` sees at one timestep."""

    pipeline: Pipeline
    eph: Ephemeris  #: the timestep's ephemeris
    coarse_lat: np.ndarray
    coarse_lon: np.ndarray
    half_diag_deg: float
    sources: list = field(default_factory=list)
    diffuse: list = field(default_factory=list)
    shadows: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    _bounds: dict = field(default_factory=dict)

    def bounds(self, source: str) -> tuple:
        """(max, min) apparent altitude of ``source`` over the tile [deg] (:func:`tile_altitude_bounds`)."""
        if source not in self._bounds:
            self._bounds[source] = tile_altitude_bounds(self.eph, source, self.coarse_lat, self.coarse_lon,
                                                        self.half_diag_deg, self.pipeline)
        return self._bounds[source]

    def floor_lux(self, asking) -> float:
        """Light every cell gets from the stages other than ``asking`` [lux] (a lower bound)."""
        return sum(st.floor_lux(self) for st in self.pipeline.light if st is not asking)


def make_plan(scene, eph: Ephemeris, *, coarse_lat, coarse_lon, half_diag_deg: float,
              centre_lat: float, centre_lon: float) -> RunPlan:
    """Build the stage plan for all timesteps of a run (cheap: coarse grid only).

    ``scene`` is a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`; each timestep runs
    the pipeline's decisions in order (a source, then its sky term; the stars last).
    """
    pipeline = as_pipeline(scene)
    steps = []
    for i in range(eph.shape[0] if eph.shape else 1):
        e = eph.at(i) if eph.shape else eph
        centre = {}
        for s in ("sun", "moon"):
            d = source_direction(e, s, centre_lat, centre_lon, 0.0, **pipeline.directions.options(s))
            centre[f"{s}_altitude_deg"] = float(d.altitude_deg)
            centre[f"{s}_azimuth_deg"] = float(d.azimuth_deg)
        centre["moon_fraction"] = float(e.illuminated_fraction)
        centre["moon_phase_angle_deg"] = float(np.degrees(e.phase_angle_rad))
        ctx = PlanContext(pipeline, e, coarse_lat, coarse_lon, half_diag_deg)
        for stage, part in pipeline.decisions:
            stage.decide(ctx, part)
        steps.append(TimestepPlan(index=i, jd=float(e.jd_ut), time_utc=jd_to_iso(e.jd_ut), sources=tuple(ctx.sources),
                                  diffuse=tuple(ctx.diffuse), shadows=tuple(ctx.shadows), skipped=tuple(ctx.skipped),
                                  centre=centre))
    # the scene's stages have a channel in every part (a constant plane where a timestep skips them)
    return RunPlan(scene=pipeline.scene, terrain_stages=pipeline.terrain.names, timesteps=tuple(steps),
                   channels=tuple(c.name for c in pipeline.channels))
