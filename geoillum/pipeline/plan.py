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

import math
from dataclasses import dataclass, field

import numpy as np

from ..astro.ephemeris import Ephemeris, source_direction
from . import Pipeline, as_pipeline
from .effects import NEGLIGIBLE
from ..config.scene import Scene
from ..astro.timescale import jd_to_iso

#: Slack on the altitude bounds for what the coarse grid does not see [deg]: a cell's height
#: (with parallax a cell 9 km up sees the Moon ≤ 0.0014° lower than the grid's 0 m), the
#: engine's float32 directions (3e-6°) and refraction table (1e-6°)
DIRECTION_MARGIN_DEG = 0.05
#: the most ground per radian of turn of the vertical on WGS84: the polar radius of curvature
#: a/√(1−e²) [km]; moving that far turns the topocentric Moon by ≤ R/(d − R) besides [rad]
PARALLAX_RADIUS_KM = 6399.594
FLOAT32_HALF_ULP = 2.0 ** -24  #: y·2⁻²⁴ is 0.5–1 ulp of a float32 y; see :func:`half_ulp32`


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
    pipeline: Pipeline | None = None  #: the compiled scene the plan was made from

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


def half_ulp32(floor_lux: float) -> float:
    """A term below this, added to any float32 total T ≥ ``floor_lux``, leaves T unchanged [lux].

    Half the float32 spacing in the binade of the floor, 2^(⌊log2 floor⌋ − 24), is at most half
    an ulp of every float32 ≥ the floor; less 2⁻²⁴ of it so that the term, rounded to float32
    itself, stays below it (a tie would round to even).  ``floor·2⁻²⁴`` is no such bound: in
    the upper half of a binade it is up to a whole ulp.  Where that bound is below float32's
    normal range (floors under ~2⁻¹⁰²), the largest float32 subnormal under half the spacing (they
    are 2⁻¹⁴⁹ apart: a term rounded to float32 could otherwise tie), which is 0 for floors under
    2⁻¹²⁴.  0 for a floor ≤ 0: nothing is negligible then.
    """
    if not floor_lux > 0.0:
        return 0.0
    _, e = np.frexp(float(floor_lux))  # floor = m·2^e, 0.5 ≤ m < 1
    limit = float(np.ldexp(1.0 - 2.0 ** -24, int(e) - 25))
    if limit < 2.0 ** -126:
        limit = math.floor(limit / 2.0 ** -149) * 2.0 ** -149
    return limit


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
                   channels=tuple(c.name for c in pipeline.channels), pipeline=pipeline)
