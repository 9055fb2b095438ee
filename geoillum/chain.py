"""The light chain for one scene: top of the atmosphere → extinction → direct normal and
diffuse horizontal illuminance per source.  Shared by point queries and the raster engine.

Nothing here knows about cells or normals: the engine applies Eq. 20 with each cell's
normal; a point query applies it to a horizontal plane.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import atmosphere as atm
from . import sources
from .ephemeris import Ephemeris, SourceDirection
from .scene import Scene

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


def extinction_coefficient(scene: Scene):
    """C of Eq. 15 for the scene's atmosphere (Table 1 or Eq. 17 + Eq. 19) [-]."""
    if scene["atmosphere.model"] == "simple":
        return atm.extinction_coefficient_simple(scene["atmosphere.sky"])
    return float(atm.extinction_coefficient_turbidity(atm.turbidity_from_visibility(scene["atmosphere.visibility_km"])))


def _through_atmosphere(scene: Scene, e_toa, altitude_deg, c, sin_altitude=None):
    m = atm.airmass(altitude_deg, model=scene.airmass_model, sin_altitude=sin_altitude)
    e_dn = atm.transmitted(e_toa, extinction_coefficient=c, airmass=m)
    return np.where(altitude_deg > 0.0, e_dn, e_dn.dtype.type(0))  # below the horizon: 0, never NaN


def sun_light(scene: Scene, eph: Ephemeris, d: SourceDirection, c) -> SourceLight:
    """The Sun: Eq. 9/10 (or 1/τ²) above the atmosphere, Eq. 15 through it."""
    alt = d.altitude_deg
    if scene["sun.model"] == "circular171":
        from . import usno

        e_dn = np.where(alt > 0, usno.sun_direct_normal_lux(alt), 0.0)
        e_toa = np.broadcast_to(sources.sun_extraterrestrial_lux(
            eph.day_of_year, model=scene["sun.distance"], distance_au=eph.sun_distance_au), np.shape(alt))
        return SourceLight(e_toa, e_dn, d.enu)
    e_toa = sources.sun_extraterrestrial_lux(eph.day_of_year, model=scene["sun.distance"],
                                             distance_au=eph.sun_distance_au)  # Eq. 9 / 10
    e_toa = np.broadcast_to(e_toa, np.shape(alt))
    return SourceLight(e_toa, _through_atmosphere(scene, e_toa, alt, c, d.enu[2]), d.enu)


def moon_extraterrestrial_lux(scene: Scene, eph: Ephemeris, distance_km):
    """The Moon above the atmosphere by the scene's ``moon.model`` [lux]."""
    model = scene["moon.model"]
    if model == "undeger2009":
        return sources.moon_extraterrestrial_lux_undeger(eph.phase_angle_rad, distance_km)  # Eq. 11-13
    from . import moonmag

    return moonmag.moon_toa_illuminance_lux(eph.phase_angle_rad, distance_km, model=model)


def moon_light(scene: Scene, eph: Ephemeris, d: SourceDirection, c) -> SourceLight:
    """The Moon: Eq. 11-13 (or a validated model) above the atmosphere, Eq. 15 through it."""
    alt = d.altitude_deg
    if scene["moon.model"] == "circular171":
        from . import usno

        phase_deg = np.degrees(eph.phase_angle_rad)
        # Circular 171 applies its own lunar parallax: it wants the geocentric distance
        e_dn = np.where(alt > 0, usno.moon_direct_normal_lux(alt, phase_deg, eph.moon_distance_km), 0.0)
        e_toa = usno.moon_extraterrestrial_lux(phase_deg, eph.moon_distance_km)
        return SourceLight(np.broadcast_to(e_toa, np.shape(alt)), e_dn, d.enu)
    e_toa = np.broadcast_to(moon_extraterrestrial_lux(scene, eph, d.distance_km), np.shape(alt))
    return SourceLight(e_toa, _through_atmosphere(scene, e_toa, alt, c, d.enu[2]), d.enu)


def stars_light(scene: Scene, shape, c) -> SourceLight:
    """Starlight as a source at the zenith (Eq. 14), through the same atmosphere."""
    e_toa = np.full(shape, sources.stars_extraterrestrial_lux())
    alt = np.full(shape, 90.0)
    enu = np.broadcast_to(ZENITH_ENU.reshape((3,) + (1,) * len(shape)), (3,) + tuple(shape))
    return SourceLight(e_toa, _through_atmosphere(scene, e_toa, alt, c), enu)


def sky_horizontal_lux(scene: Scene, eph: Ephemeris, source: str, altitude_deg) -> np.ndarray:
    """Sky light of the Sun or the Moon on a horizontal plane at apparent altitudes [lux].

    The Sun: USNO Circular 171's ATMOS sky term while it is up; at or below the horizon, the
    scene's ``twilight.model`` (``circular171`` → Janiczek & DeYoung 1987, ``urban2013`` → the
    Explanatory Supplement's table).  The Moon: Circular 171's sky term at the phase angle and
    the geocentric lunar distance.  Grows with the altitude (the plan bounds it with that).
    """
    from . import usno

    alt = np.asarray(altitude_deg, dtype=np.float64)
    if source == "sun":
        model = "janiczek1987" if scene["twilight.model"] == "circular171" else "urban2013"
        day = usno.sun_sky_horizontal_lux(np.maximum(alt, 0.0))
        return np.where(alt > 0, day, usno.twilight_sky_lux(alt, model=model))
    if source != "moon":
        raise ValueError(f"source must be 'sun' or 'moon', got {source!r}")
    return usno.moon_sky_horizontal_lux(alt, np.degrees(eph.phase_angle_rad), eph.moon_distance_km)


def diffuse_horizontal(scene: Scene, eph: Ephemeris, sun: SourceDirection | None, moon: SourceDirection | None,
                       shape) -> dict[str, np.ndarray]:
    """Diffuse sources on a horizontal plane [lux]: twilight/sky light, night background.

    Sky light of the Sun: USNO Circular 171's ATMOS sky term while the Sun is up; below the
    horizon, the scene's ``twilight.model``.  Sky light of the Moon: Circular 171's sky term.
    Circular 171 takes apparent altitudes and the geocentric lunar distance.
    """
    out: dict[str, np.ndarray] = {}
    if scene["twilight.enabled"]:
        if sun is not None:
            out["sun.sky"] = np.broadcast_to(sky_horizontal_lux(scene, eph, "sun", sun.altitude_deg), shape)
        if moon is not None:
            out["moon.sky"] = np.broadcast_to(sky_horizontal_lux(scene, eph, "moon", moon.altitude_deg), shape)
    if scene["stars.enabled"] and scene["stars.model"] == "airglow":
        from . import nightsky

        out["stars.background"] = np.broadcast_to(nightsky.night_background_horizontal_lux(), shape)
    return out
