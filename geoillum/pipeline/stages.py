"""The scene compiled once into stages: which effects run, with which model, adding which channels.

:func:`compile_scene` is the one place that reads a :class:`~geoillum.config.scene.Scene`'s options
(``scene["moon.model"]`` and the rest) to choose what runs.  It returns a :class:`Pipeline`:

* :attr:`Pipeline.light` — the light stages the scene calls for, in the order the engine sums
  them (the Sun, the Moon, sky light, the stars; a disabled source is no stage at all);
* :attr:`Pipeline.decisions` — the plan's per-timestep decisions, in order (a source's own
  terms, ``sun.sky``, right after it);
* :attr:`Pipeline.terrain` — the terrain products the scene needs (:class:`TerrainPlan`);
* the settings every stage shares: :class:`Directions`, :class:`Atmosphere`, ``delta_t``,
  ``skip_negligible``, the albedo.

A light stage (:class:`LightStage`) says which channels it adds (with units), decides per
timestep whether it is needed (its own rigorous bound: :meth:`LightStage.decide`), lights a
block of cells (:meth:`LightStage.compute`) and a set of points (:meth:`LightStage.point`).
The plan (:mod:`geoillum.pipeline.plan`) runs the decisions, the engine (:mod:`geoillum.pipeline.engine`) the
blocks, the point chain (:mod:`geoillum.pipeline.point`) the points; the exports, ``--dry-run`` and the
accuracy study read the channels.  :data:`LIGHT_STAGES` lists the stage builders;
:func:`register_stage` adds one (CONTRIBUTING.md, "How to add an effect").
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..light import atmosphere as atm
from ..config.scene import Scene


# ------------------------------------------------------------------------------ shared settings
@dataclass(frozen=True)
class Channel:
    """One output channel a stage adds."""

    name: str  #: e.g. ``"sun.lux"``
    units: str  #: CF/UDUNITS, as the exports write them: ``"lux"``, ``"cd m-2"``, ``"1"``
    rank: int  #: where it goes in the channel list: 0 direct light, 1 sky light, 2 totals, 3 masks
    parts: tuple = ()  #: the plan's stage names that fill it (default: the stage's own name)
    doc: str = ""


@dataclass(frozen=True)
class Directions:
    """Where and how source directions are evaluated (scene ``directions``, ``refraction``, ...)."""

    mode: str  #: "per_cell" | "per_tile" | "coarse_grid"
    grid_step: int  #: cell stride of the coarse direction grid
    refraction: str  #: "none" | "bennett" | "saemundsson"
    moon_parallax: bool  #: topocentric Moon

    def options(self, source: str) -> dict:
        """Keyword arguments of :func:`geoillum.astro.ephemeris.source_direction` for ``source``."""
        return dict(parallax=self.moon_parallax and source == "moon", refraction=self.refraction)


@dataclass(frozen=True)
class Atmosphere:
    """Extinction (Eq. 15) with the scene's coefficient (Table 1 or Eq. 17 + 19) and air mass."""

    model: str  #: "simple" | "turbidity"
    sky: str  #: Table 1 condition of the simple model
    visibility_km: float  #: meteorological range of the turbidity model [km]
    airmass_model: str  #: resolved: "eq16" | "kasten1966" | "kastenyoung1989"

    def extinction_coefficient(self) -> float:
        """C of Eq. 15 [-]."""
        if self.model == "simple":
            return atm.extinction_coefficient_simple(self.sky)
        return float(atm.extinction_coefficient_turbidity(atm.turbidity_from_visibility(self.visibility_km)))

    def transmit(self, e_toa, altitude_deg, c, sin_altitude=None):
        """E_DN at the ground (Eq. 15) of light ``e_toa`` [lux] from an apparent altitude [deg];
        0 (never NaN) at or below the horizon."""
        m = atm.airmass(altitude_deg, model=self.airmass_model, sin_altitude=sin_altitude)
        e_dn = atm.transmitted(e_toa, extinction_coefficient=c, airmass=m)
        return np.where(altitude_deg > 0.0, e_dn, e_dn.dtype.type(0))


@dataclass(frozen=True)
class TerrainPlan:
    """The terrain products a scene needs, computed once per run before any timestep."""

    normals_method: str  #: "horn" | "zevenbergen_thorne"
    shadow_method: str | None  #: None (no cast shadows), "sectors" or "sweep"
    sectors: int  #: horizon azimuth sectors K
    max_distance_m: float  #: horizon / shadow search distance D [m]
    sky_view: bool  #: weight diffuse light by the sky-view factor

    @property
    def shadows(self) -> bool:
        return self.shadow_method is not None

    @property
    def horizons(self) -> bool:
        """Horizon angles per sector: for sector shadows and for the sky-view factor."""
        return self.shadow_method == "sectors" or self.sky_view

    @property
    def names(self) -> tuple:
        return (("geometry", "normals") + (("horizons",) if self.horizons else ())
                + (("sky_view",) if self.sky_view else ()))

    def cast_shadow(self, terrain, d):
        """Cast shadow of a source in direction ``d`` on prepared terrain: uint8 1 shadow, 0 lit,
        255 nodata (sector horizons per cell, or one exact sweep at the tile-centre direction)."""
        from ..terrain import shadows as sh

        grid_az = np.mod(d.azimuth_deg + terrain.convergence_deg, 360.0)
        if self.shadow_method == "sectors":
            return sh.shadow_from_horizons(terrain.horizons, azimuth_deg=grid_az, altitude_deg=d.altitude_deg)
        return sh.shadow_sweep(terrain.elevation_m, dx_m=terrain.dx_m, dy_m=terrain.dy_m,
                               azimuth_deg=float(np.mean(grid_az)), altitude_deg=float(np.mean(d.altitude_deg)),
                               max_distance_m=self.max_distance_m)


# ------------------------------------------------------------------------------ negligible terms
FLOAT32_HALF_ULP = 2.0 ** -24  #: y·2⁻²⁴ is 0.5–1 ulp of a float32 y; see :func:`half_ulp32`
NEGLIGIBLE = "negligible"  #: how the reason of a stage skipped as negligible starts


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


# ------------------------------------------------------------------------------ stages
class LightStage:
    """A light term.  Subclasses set ``name``, ``channels`` and ``parts`` and implement the rest.

    ``parts`` are the names under which the plan decides about the stage (default: its name);
    a part named ``"<source>.<term>"`` is decided right after that source's own decision.
    ``diffuse`` stages are summed after the direct ones in the point chain.
    """

    name: str = ""
    channels: tuple = ()
    diffuse: bool = False

    @property
    def parts(self) -> tuple:
        return (self.name,)

    def decide(self, ctx, part: str) -> None:
        """Add this part to ``ctx.sources``/``ctx.diffuse`` or a reason to ``ctx.skipped``."""
        raise NotImplementedError

    def runs(self, tplan) -> bool:
        """Whether the timestep plan ``tplan`` computes this stage."""
        return self.name in tplan.sources

    def compute(self, blk):
        """Light a block: ``(lux, channels)`` — the float32 term added to ``total.lux`` (or None)
        and the channels it fills."""
        raise NotImplementedError

    def point(self, pt) -> None:
        """Fill this stage's point keys in ``pt.out`` and add its horizontal lux to ``pt.total``."""
        raise NotImplementedError

    # what the other stages may ask of this one
    def floor_lux(self, ctx) -> float:
        """Light this stage gives every cell whatever its slope [lux] (a bound for the others)."""
        return 0.0


@dataclass(frozen=True)
class Disabled(LightStage):
    """A source the scene switches off: never computed, recorded as skipped."""

    name: str = ""
    point_keys: tuple = ()

    def decide(self, ctx, part):
        ctx.skipped.append((self.name, "disabled in the scene"))

    def point(self, pt):
        zero = np.zeros(pt.shape)
        pt.out.update(dict.fromkeys(self.point_keys, zero))


#: builders of the light stages, in the order the engine sums them: ``builder(scene, built)``
#: returns a :class:`LightStage`, a :class:`Disabled` or None (``built``: the stages so far)
LIGHT_STAGES: list[Callable] = []
#: accuracy-study families that registered stages add: name -> ``rows(quick=...)`` giving
#: :class:`geoillum.accuracy.Row` (error against a reference beside the time)
STAGE_ACCURACY: dict[str, Callable] = {}


def register_stage(builder: Callable, *, options=(), before: str | None = None,
                   accuracy: tuple | None = None) -> None:
    """Add a light-stage builder (and its scene options) to the registry.

    ``options`` are :class:`geoillum.config.options.Option` entries for the scene keys the stage reads;
    ``before`` names a registered builder's stage to insert before (default: at the end);
    ``accuracy`` is ``(family, rows)`` for the accuracy study.  The scene model is rebuilt so
    that the new keys validate.
    """
    from ..config import models as config_models, options as models

    if accuracy is not None:
        STAGE_ACCURACY[accuracy[0]] = accuracy[1]
    for opt in options:
        models.OPTIONS[opt.key] = opt
    if builder not in LIGHT_STAGES:
        names = [getattr(b, "stage_name", None) for b in LIGHT_STAGES]
        at = names.index(before) if before is not None and before in names else len(LIGHT_STAGES)
        LIGHT_STAGES.insert(at, builder)
    # (a builder's ``stage_name`` attribute names the stage it builds, for ``before``)
    if options:
        config_models.rebuild_scene_model()
    compile_scene.cache_clear()


def unregister_stage(builder: Callable, *, options=(), accuracy: tuple | None = None) -> None:
    """Undo :func:`register_stage` (tests)."""
    from ..config import models as config_models, options as models

    if accuracy is not None:
        STAGE_ACCURACY.pop(accuracy[0], None)
    if builder in LIGHT_STAGES:
        LIGHT_STAGES.remove(builder)
    for opt in options:
        models.OPTIONS.pop(opt.key, None)
    if options:
        config_models.rebuild_scene_model()
    compile_scene.cache_clear()


# ------------------------------------------------------------------------------ the pipeline
@dataclass(frozen=True)
class Pipeline:
    """A scene compiled into stages (see the module docstring)."""

    scene: Scene
    delta_t: bool  #: ephemeris in TT = UT + ΔT
    skip_negligible: bool  #: skip a term below float32 precision of every total
    albedo: float | str  #: K_norm, or a raster path
    directions: Directions
    atmosphere: Atmosphere
    terrain: TerrainPlan
    light: tuple  #: LightStage, in the engine's summation order
    disabled: tuple = ()  #: Disabled sources (a skipped entry each, no channel)
    every: tuple = ()  #: the light and the disabled stages, in registry order
    decisions: tuple = ()  #: (stage, part) in the plan's order

    def stage(self, name: str):
        """The light stage called ``name``, or None when the scene does not run it."""
        return next((s for s in self.light if s.name == name), None)

    @property
    def channels(self) -> tuple:
        """Every channel a timestep part may hold, in output order."""
        chans = [c for s in self.light for c in s.channels] + list(TOTAL_CHANNELS)
        return tuple(sorted(chans, key=lambda c: c.rank))

    def channel_parts(self, channel: str) -> tuple:
        """The plan stage names whose skipping leaves ``channel`` unfilled."""
        for s in self.light:
            for c in s.channels:
                if c.name == channel:
                    return c.parts or (s.name,)
        return ()  # total.lux and luminance: every timestep computes them


TOTAL_CHANNELS = (Channel("total.lux", "lux", 2, doc="sum of every light term"),
                  Channel("luminance", "cd m-2", 2, doc="reflected luminance, Eq. 21"))


def _airmass_model(scene: Scene) -> str:
    am = scene["atmosphere.airmass"]
    if am != "paper":
        return am
    return "eq16" if scene["atmosphere.model"] == "simple" else "kasten1966"


@functools.lru_cache(maxsize=64)
def compile_scene(scene: Scene) -> Pipeline:
    """Resolve every option of ``scene`` once into a :class:`Pipeline` (cached per scene)."""
    terrain = TerrainPlan(
        normals_method=scene["terrain.normals"],
        shadow_method=scene["terrain.shadow_method"] if scene["terrain.shadows"] else None,
        sectors=scene["terrain.sectors"], max_distance_m=scene["terrain.max_distance_km"] * 1000.0,
        sky_view=scene["terrain.sky_view"])
    ordered: list = []  # registry order, Disabled included
    for builder in LIGHT_STAGES:
        st = builder(scene, tuple(s for s in ordered if not isinstance(s, Disabled)))
        if st is not None:
            ordered.append(st)
    built = [s for s in ordered if not isinstance(s, Disabled)]
    disabled = [s for s in ordered if isinstance(s, Disabled)]
    decisions: list = []
    for st in ordered:
        for part in st.parts:
            source = part.split(".")[0] if "." in part else None
            after = [i for i, (_, p) in enumerate(decisions) if source and p.split(".")[0] == source]
            decisions.insert(after[-1] + 1 if after else len(decisions), (st, part))
    base = dict(
        scene=scene, delta_t=scene["delta_t"], skip_negligible=scene["skip_negligible"],
        albedo=scene["surface.albedo"],
        directions=Directions(mode=scene["directions"], grid_step=scene["directions_grid_step"],
                              refraction=scene["refraction"], moon_parallax=scene["moon.parallax"]),
        atmosphere=Atmosphere(model=scene["atmosphere.model"], sky=scene["atmosphere.sky"],
                              visibility_km=scene["atmosphere.visibility_km"], airmass_model=_airmass_model(scene)),
        terrain=terrain)
    return Pipeline(light=tuple(built), disabled=tuple(disabled), every=tuple(ordered), decisions=tuple(decisions),
                    **base)


def as_pipeline(scene_or_pipeline) -> Pipeline:
    """A :class:`Pipeline` from a Scene (compiled, cached) or a Pipeline (as it is)."""
    if isinstance(scene_or_pipeline, Pipeline):
        return scene_or_pipeline
    return compile_scene(scene_or_pipeline)
