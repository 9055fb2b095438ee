"""The built-in light stages: the Sun, the Moon, sky light (twilight), the stars or airglow.

Each stage is bound to its models when the scene is compiled (:func:`~.stages.compile_scene`),
so nothing here reads the scene.  Light above the atmosphere (Eq. 9-14, or a validated model),
extinction (Eq. 15, :class:`~.stages.Atmosphere`), Lambert's law on each cell (Eq. 20).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..light import sources, surface
from .stages import LIGHT_STAGES, NEGLIGIBLE, Channel, Disabled, LightStage, half_ulp32

ZENITH_ENU = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SourceLight:
    """One direct source after the atmosphere."""

    extraterrestrial_lux: np.ndarray  #: E above the atmosphere, normal to the rays [lux]
    normal_lux: np.ndarray  #: E_DN at the ground (Eq. 15); 0 when below the horizon [lux]
    enu: np.ndarray  #: unit vector toward the source, (3, ...) [-] (its altitude: the SourceDirection's)

    @property
    def horizontal_lux(self):
        """E_DN·max(sin altitude, 0): on a horizontal plane (Eq. 20 with the vertical normal) [lux]."""
        return self.normal_lux * np.maximum(self.enu[2], 0.0)


def point_keys(name: str) -> tuple:
    return (f"{name}.extraterrestrial_lux", f"{name}.normal_lux", f"{name}.horizontal_lux")


def full32(a, shape):
    """A writable float32 array of ``shape`` holding ``a`` (no copy when it already is one)."""
    a = np.asarray(a)
    if a.shape == shape and a.dtype == np.float32 and a.flags.writeable:
        return a
    out = np.empty(shape, dtype=np.float32)
    out[...] = a
    return out


# ------------------------------------------------------------------------------ the Sun and the Moon
@dataclass(frozen=True)
class DirectSource(LightStage):
    """The Sun or the Moon: a direct beam on each cell's normal, optionally shadowed."""

    name: str = ""
    model: str = ""  #: light model (``sun.model`` / ``moon.model``)
    shadows: bool = False  #: cast shadows (``terrain.shadows``)
    sun_distance: str = "eq9"  #: the Sun's distance law (``sun.distance``)

    @property
    def channels(self):
        lux = Channel(f"{self.name}.lux", "lux", 0, doc=f"direct light of the {self.name.capitalize()}, Eq. 20")
        if not self.shadows:
            return (lux,)
        return lux, Channel(f"{self.name}.shadow", "1", 3, doc="1 where the terrain casts a shadow")

    def light(self, eph, d, c, atmosphere) -> SourceLight:
        raise NotImplementedError

    def decide(self, ctx, part):
        hi, _ = ctx.bounds(self.name)
        if hi <= 0.0:
            ctx.skipped.append((self.name, f"below the horizon over the whole tile (max {hi:.2f}°)"))
        else:
            ctx.sources.append(self.name)
            if self.shadows:
                ctx.shadows.append(self.name)

    def compute(self, blk):
        s, t = self.name, blk.terrain
        with blk.timer(f"directions.{s}"):
            d = blk.direction(s, azimuth=s in blk.tplan.shadows)
            blk.dirs[s] = d
        with blk.timer(f"light.{s}"):
            light = self.light(blk.eph, d, blk.c, blk.pipeline.atmosphere)
            cos_t = surface.cos_incidence(t.normal, light.enu)  # Eq. 20
            e = surface.lambert_lux(light.normal_lux, cos_t)
        chans = {}
        if s in blk.tplan.shadows:
            with blk.timer(f"shadows.{s}"):
                shadow = blk.pipeline.terrain.cast_shadow(t, d)  # 1 shadow, 0 lit, 255 nodata
                e = e * (shadow == 0)
                chans[f"{s}.shadow"] = (shadow == 1).astype(np.float32)
        e = full32(e, t.shape)
        chans[f"{s}.lux"] = e
        return e, chans

    def point(self, pt):
        light = self.light(pt.eph, getattr(pt.sky, self.name), pt.c, pt.atmosphere)
        pt.out.update(zip(point_keys(self.name), (light.extraterrestrial_lux, light.normal_lux,
                                                  light.horizontal_lux)))
        pt.total = pt.total + light.horizontal_lux


class Sun(DirectSource):
    """Eq. 9/10 (or 1/τ²) above the atmosphere, Eq. 15 through it; or USNO Circular 171."""

    def light(self, eph, d, c, atmosphere):
        alt = d.altitude_deg
        e_toa = sources.sun_extraterrestrial_lux(eph.day_of_year, model=self.sun_distance,
                                                 distance_au=eph.sun_distance_au)  # Eq. 9 / 10
        if self.model == "circular171":
            from ..light import usno

            e_dn = np.where(alt > 0, usno.sun_direct_normal_lux(alt), 0.0)
            return SourceLight(np.broadcast_to(e_toa, np.shape(alt)), e_dn, d.enu)
        e_toa = np.broadcast_to(e_toa, np.shape(alt))
        return SourceLight(e_toa, atmosphere.transmit(e_toa, alt, c, d.enu[2]), d.enu)


class Moon(DirectSource):
    """Eq. 11-13 (or a validated phase law) above the atmosphere, Eq. 15 through it; or USNO
    Circular 171 (which applies its own lunar parallax: it takes the geocentric distance)."""

    def extraterrestrial_lux(self, eph, distance_km):
        """The Moon above the atmosphere [lux] by this stage's model."""
        if self.model == "undeger2009":
            return sources.moon_extraterrestrial_lux_undeger(eph.phase_angle_rad, distance_km)  # Eq. 11-13
        from ..light import moonmag

        return moonmag.moon_toa_illuminance_lux(eph.phase_angle_rad, distance_km, model=self.model)

    def light(self, eph, d, c, atmosphere):
        alt = d.altitude_deg
        if self.model == "circular171":
            from ..light import usno

            phase_deg = np.degrees(eph.phase_angle_rad)
            e_dn = np.where(alt > 0, usno.moon_direct_normal_lux(alt, phase_deg, eph.moon_distance_km), 0.0)
            e_toa = usno.moon_extraterrestrial_lux(phase_deg, eph.moon_distance_km)
            return SourceLight(np.broadcast_to(e_toa, np.shape(alt)), e_dn, d.enu)
        e_toa = np.broadcast_to(self.extraterrestrial_lux(eph, d.distance_km), np.shape(alt))
        return SourceLight(e_toa, atmosphere.transmit(e_toa, alt, c, d.enu[2]), d.enu)


def _build_sun(scene, built):
    if not scene["sun.enabled"]:
        return Disabled(name="sun", point_keys=point_keys("sun"))
    return Sun(name="sun", model=scene["sun.model"], shadows=scene["terrain.shadows"],
               sun_distance=scene["sun.distance"])


def _build_moon(scene, built):
    if not scene["moon.enabled"]:
        return Disabled(name="moon", point_keys=point_keys("moon"))
    return Moon(name="moon", model=scene["moon.model"], shadows=scene["terrain.shadows"])


# ------------------------------------------------------------------------------ sky light
@dataclass(frozen=True)
class Sky(LightStage):
    """Sky light (diffuse) of the Sun and the Moon: USNO Circular 171's ATMOS sky term while a
    source is up; below the horizon, the Sun's twilight model.  One ``sky.lux`` channel."""

    sky_sources: tuple = ()  #: ("sun", "moon") that are enabled
    twilight_model: str = "janiczek1987"  #: or "urban2013" (:func:`geoillum.light.usno.twilight_sky_lux`)
    sky_view: bool = False  #: weighted by the sky-view factor (then no floor holds in a canyon)
    name: str = "sky"
    diffuse: bool = True

    @property
    def parts(self):
        return tuple(f"{s}.sky" for s in self.sky_sources)

    @property
    def channels(self):
        return (Channel("sky.lux", "lux", 1, parts=self.parts, doc="sky light on the tilted cell"),)

    def horizontal_lux(self, eph, source: str, altitude_deg):
        """Sky light of ``source`` on a horizontal plane at apparent altitudes [deg] [lux]; grows
        with the altitude (the plan bounds it with that)."""
        from ..light import usno

        alt = np.asarray(altitude_deg, dtype=np.float64)
        if source == "sun":
            day = usno.sun_sky_horizontal_lux(np.maximum(alt, 0.0))
            return np.where(alt > 0, day, usno.twilight_sky_lux(alt, model=self.twilight_model))
        if source != "moon":
            raise ValueError(f"source must be 'sun' or 'moon', got {source!r}")
        return usno.moon_sky_horizontal_lux(alt, np.degrees(eph.phase_angle_rad), eph.moon_distance_km)

    def runs(self, tplan):
        return any(p in tplan.diffuse for p in self.parts)

    def decide(self, ctx, part):
        s = part.split(".")[0]
        hi, _ = ctx.bounds(s)
        sky_max = float(self.horizontal_lux(ctx.eph, s, float(hi)))  # its tile maximum is at ``hi``
        floor = ctx.floor_lux(self)
        if sky_max == 0.0:
            ctx.skipped.append((part, f"the sky term is exactly 0 at ≤ {hi:.1f}° over the whole tile"))
        elif ctx.pipeline.skip_negligible and sky_max < half_ulp32(floor):
            ctx.skipped.append((part, f"{NEGLIGIBLE}: ≤ {sky_max:.3g} lx against a night background "
                                      f"of ≥ {floor:.3g} lx everywhere"))
        else:
            ctx.diffuse.append(part)

    def floor_lux(self, ctx):
        """While the Sun is up over the whole tile (the day-sky term grows with altitude) and
        without sky-view weighting (a deep canyon can see little sky), every cell gets at least
        half the horizontal sky light at the lowest solar altitude over the tile."""
        from ..light import usno

        if "sun.sky" not in ctx.diffuse or self.sky_view:
            return 0.0
        _, lo = ctx.bounds("sun")
        if lo <= 0.0:
            return 0.0
        return 0.5 * float(usno.sun_sky_horizontal_lux(lo))

    def compute(self, blk):
        t = blk.terrain
        with blk.timer("light.sky"):
            # sky light varies across a tile like its source's altitude: per cell, like the direct light
            terms = []
            for s in self.sky_sources:
                if f"{s}.sky" in blk.tplan.diffuse:
                    d = blk.dirs.get(s) or blk.direction(s)
                    terms.append(np.broadcast_to(self.horizontal_lux(blk.eph, s, d.altitude_deg), t.shape))
            sky_h = sum(np.asarray(v) for v in terms)
            sky = surface.diffuse_on_tilt_lux(np.broadcast_to(sky_h, t.shape), normal_up=t.normal[2],
                                              sky_view=t.sky_view)
            sky = full32(sky, t.shape)
        return sky, {"sky.lux": sky}

    def point(self, pt):
        sky = np.zeros(pt.shape)
        for s in self.sky_sources:
            term = np.broadcast_to(self.horizontal_lux(pt.eph, s, getattr(pt.sky, s).altitude_deg), pt.shape)
            pt.total = pt.total + term
            sky = sky + term
        pt.out["sky.horizontal_lux"] = sky  # sky light and twilight on a horizontal plane [lux]


def _build_sky(scene, built):
    sky_sources = tuple(s.name for s in built if s.name in ("sun", "moon"))
    if not scene["twilight.enabled"] or not sky_sources:
        return None
    return Sky(sky_sources=sky_sources, sky_view=scene["terrain.sky_view"],
               twilight_model="janiczek1987" if scene["twilight.model"] == "circular171" else "urban2013")


# ------------------------------------------------------------------------------ the stars
@dataclass(frozen=True)
class Stars(LightStage):
    """Starlight: Eq. 14 as a source at the zenith through the atmosphere (``undeger2009``), or
    the diffuse night background with airglow (``airglow``, :mod:`geoillum.light.nightsky`)."""

    model: str = "undeger2009"  #: or "airglow"
    sky_view: bool = False
    name: str = "stars"

    @property
    def channels(self):
        return (Channel("stars.lux", "lux", 0, doc="starlight / night-sky background"),)

    def zenith_light(self, shape, c, atmosphere) -> SourceLight:
        """Eq. 14's starlight from the zenith, through the same atmosphere."""
        e_toa = np.full(shape, sources.stars_extraterrestrial_lux())
        alt = np.full(shape, 90.0)
        enu = np.broadcast_to(ZENITH_ENU.reshape((3,) + (1,) * len(shape)), (3,) + tuple(shape))
        return SourceLight(e_toa, atmosphere.transmit(e_toa, alt, c), enu)

    def background_lux(self) -> float:
        from ..light import nightsky

        return float(nightsky.night_background_horizontal_lux())

    def bound_lux(self, atmosphere) -> float:
        """Most starlight any cell can get [lux] (cos θ ≤ 1, sky view ≤ 1)."""
        if self.model == "airglow":
            return self.background_lux()
        return float(self.zenith_light((), atmosphere.extinction_coefficient(), atmosphere).normal_lux)

    def floor_lux(self, ctx):
        """Eq. 14's starlight comes from the zenith, so a vertical cliff gets none of it; the
        airglow background is diffuse, ≥ half its horizontal value on any plane (without sky-view
        weighting)."""
        if self.model != "airglow" or self.sky_view:
            return 0.0
        return 0.5 * self.background_lux()

    def decide(self, ctx, part):
        floor = ctx.floor_lux(self)
        bound = self.bound_lux(ctx.pipeline.atmosphere)
        if ctx.pipeline.skip_negligible and bound < half_ulp32(floor):
            ctx.skipped.append(("stars", f"{NEGLIGIBLE}: ≤ {bound:.3g} lx against a sky of ≥ {floor:.3g} lx everywhere"))
        else:
            ctx.sources.append("stars")

    def compute(self, blk):
        t = blk.terrain
        with blk.timer("light.stars"):
            nu = t.normal[2]
            if self.model == "airglow":
                e = surface.diffuse_on_tilt_lux(self.background_lux(), normal_up=nu, sky_view=t.sky_view)
            else:
                e_dn = float(self.zenith_light((), blk.c, blk.pipeline.atmosphere).normal_lux)  # Eq. 14 + 15
                if self.sky_view and t.sky_view is not None:
                    e = e_dn * t.sky_view
                else:
                    e = surface.lambert_lux(e_dn, nu)  # Eq. 20 with the zenith direction: cos θ = normal_up
            e = full32(e, t.shape)
        return e, {"stars.lux": e}

    def point(self, pt):
        out = pt.out
        if self.model == "undeger2009":
            stars = self.zenith_light(pt.shape, pt.c, pt.atmosphere)
            out["stars.extraterrestrial_lux"], out["stars.normal_lux"] = stars.extraterrestrial_lux, stars.normal_lux
            out["stars.horizontal_lux"] = stars.horizontal_lux
        else:  # night background (airglow): a diffuse source at the ground
            bg = np.broadcast_to(self.background_lux(), pt.shape)
            out["stars.normal_lux"] = out["stars.horizontal_lux"] = bg
            out["stars.extraterrestrial_lux"] = bg / np.exp(-pt.c)
        pt.total = pt.total + out["stars.horizontal_lux"]


def _build_stars(scene, built):
    if not scene["stars.enabled"]:
        return Disabled(name="stars", point_keys=point_keys("stars"))
    return Stars(model=scene["stars.model"], sky_view=scene["terrain.sky_view"])


for _builder, _name in ((_build_sun, "sun"), (_build_moon, "moon"), (_build_sky, "sky"), (_build_stars, "stars")):
    _builder.stage_name = _name
    if _builder not in LIGHT_STAGES:
        LIGHT_STAGES.append(_builder)
