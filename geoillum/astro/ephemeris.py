"""The ephemeris of one or many instants: geocentric Sun and Moon, evaluated once per timestep.

:func:`compute_ephemeris` does the per-time work (Eq. 1, 3–7, Algorithm 3); it never sees a
cell.  :func:`local_sky` turns it into directions at places (Algorithm 2, parallax,
refraction): per cell, per tile or on a coarse grid, as the caller chooses.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from . import coordinates as co
from .moon import illuminated_fraction, moon_ecliptic, phase_angle
from .sun import sun_ecliptic
from .timescale import day_of_year, delta_t_seconds, julian_centuries


@dataclass(frozen=True)
class Ephemeris:
    """Geocentric state at one or more instants (arrays of one shape) — no per-cell data."""

    jd_ut: np.ndarray  #: Julian date, UT [d]
    jd_ephemeris: np.ndarray  #: JD used for positions: UT, or TT with delta_t [d]
    gmst_rad: np.ndarray  #: Greenwich mean sidereal time [rad]
    day_of_year: np.ndarray  #: N of Eq. 9 [d]
    sun_longitude_rad: np.ndarray
    sun_distance_au: np.ndarray
    sun_ra_rad: np.ndarray
    sun_dec_rad: np.ndarray
    moon_longitude_rad: np.ndarray
    moon_latitude_rad: np.ndarray
    moon_distance_km: np.ndarray  #: geocentric [km]
    moon_ra_rad: np.ndarray
    moon_dec_rad: np.ndarray
    phase_angle_rad: np.ndarray  #: φ, 0 full, π new
    illuminated_fraction: np.ndarray

    def at(self, index) -> "Ephemeris":
        """The ephemeris of one instant (or a slice) — e.g. one raster timestep."""
        return Ephemeris(**{f.name: np.asarray(getattr(self, f.name))[index] for f in fields(self)})

    @property
    def shape(self):
        return np.shape(self.jd_ut)


def compute_ephemeris(jd_ut, *, delta_t: bool = False) -> Ephemeris:
    """Sun and Moon geocentric positions, phase and sidereal time at Julian dates ``jd_ut``.

    Parameters
    ----------
    jd_ut : array_like — Julian date, UT [d] (promoted to float64)
    delta_t : bool — evaluate positions at TT = UT + ΔT (beyond paper); GMST stays in UT.
    """
    jd = np.asarray(jd_ut, dtype=np.float64)
    jde = jd + delta_t_seconds(jd) / 86400.0 if delta_t else jd
    t = julian_centuries(jde)
    sl, sb, sd = sun_ecliptic(jde)
    s_ra, s_dec = co.ecliptic_to_equatorial(sl, sb, t)
    ml, mb, md = moon_ecliptic(jde)
    m_ra, m_dec = co.ecliptic_to_equatorial(ml, mb, t)
    phi = phase_angle(sl, sd, ml, mb, md)
    return Ephemeris(
        jd_ut=jd, jd_ephemeris=jde, gmst_rad=np.radians(co.gmst_deg(jd)), day_of_year=day_of_year(jd),
        sun_longitude_rad=sl, sun_distance_au=sd, sun_ra_rad=s_ra, sun_dec_rad=s_dec,
        moon_longitude_rad=ml, moon_latitude_rad=mb, moon_distance_km=md, moon_ra_rad=m_ra, moon_dec_rad=m_dec,
        phase_angle_rad=phi, illuminated_fraction=illuminated_fraction(phi),
    )


@dataclass(frozen=True)
class SourceDirection:
    """Direction of one source at places."""

    enu: tuple  #: unit vector (east, north, up), apparent (refracted when asked); broadcastable arrays
    altitude_deg: np.ndarray  #: apparent altitude [deg]
    #: geometric altitude [deg]: the USNO sunset rule (−0.833°) takes it; twilight and sky light take the apparent one
    true_altitude_deg: np.ndarray
    azimuth_deg: np.ndarray  #: clockwise from true north [deg]
    distance_km: np.ndarray | None = None  #: topocentric with parallax, else geocentric [km]


def source_direction(eph: Ephemeris, source: str, latitude_deg, longitude_deg, elevation_m=0.0, *,
                     parallax: bool = False, refraction: str = "none", azimuth: bool = True,
                     dtype=np.float64) -> SourceDirection:
    """Direction of ``"sun"`` or ``"moon"`` at places (Algorithm 2 in ENU form, + options).

    ``eph`` arrays and the place arrays must broadcast (one instant × a grid of cells, or n
    instants × n places).  Latitude as (ny, 1) and longitude as (1, nx) keep the trigonometry
    per row and per column on geographic grids.  ``azimuth=False`` skips the azimuth (the
    raster engine does not need it per cell); ``dtype=np.float32`` keeps only the per-cell
    products in float32 (time and hour angle stay float64).
    """
    ra, dec = (eph.sun_ra_rad, eph.sun_dec_rad) if source == "sun" else (eph.moon_ra_rad, eph.moon_dec_rad)
    enu = co.equatorial_to_enu(ra, dec, eph.gmst_rad, latitude_deg, longitude_deg, dtype=dtype)
    dist = None
    if source == "moon":
        dist = eph.moon_distance_km
        if parallax:
            enu, dist = co.topocentric(enu, eph.moon_distance_km, latitude_deg, elevation_m)
    shape = np.broadcast_shapes(*(np.shape(c) for c in enu))
    true_alt = np.degrees(np.arcsin(np.clip(enu[2], -1.0, 1.0)))
    if refraction != "none":
        enu, alt = co.refract_enu(enu, model=refraction)
    else:
        alt = true_alt
    az = co.wrap_360_deg(np.degrees(np.arctan2(*np.broadcast_arrays(enu[0], enu[1])))) if azimuth else None
    return SourceDirection(enu=enu, altitude_deg=np.broadcast_to(alt, shape), true_altitude_deg=np.broadcast_to(true_alt, shape),
                           azimuth_deg=az, distance_km=dist)


@dataclass(frozen=True)
class LocalSky:
    """Directions of the Sun and the Moon at places."""

    sun: SourceDirection
    moon: SourceDirection


def local_sky(eph: Ephemeris, latitude_deg, longitude_deg, elevation_m=0.0, *,
              parallax: bool = False, refraction: str = "none") -> LocalSky:
    """Both sources' directions at places (see :func:`source_direction`)."""
    return LocalSky(
        sun=source_direction(eph, "sun", latitude_deg, longitude_deg, elevation_m, refraction=refraction),
        moon=source_direction(eph, "moon", latitude_deg, longitude_deg, elevation_m, parallax=parallax,
                              refraction=refraction),
    )


# --------------------------------------------------------------------------- validated range
#: the years of the DE421 validation (README "Validation"): [1950-01-01, 2051-01-01) UT
VALIDATED_JD = (2433282.5, 2469807.5 + 365.0)
#: what tests/test_user_mistakes.py measures against ERFA (epv00, moon98) at TT: max great-circle
#: error of the geocentric apparent direction [deg], Sun and Moon, over years 1600-2500 and around year 0
FAR_ERROR_DEG = {"1600-2500": (0.02, 0.22), "year 0": (0.12, 1.2)}


def warn_unvalidated_dates(jd, *, what: str = "times", counted: bool = True) -> None:
    """One warning when any Julian date (UT) [d] lies outside the validated 1950–2050, with what is known there."""
    from ..errors import warn
    from .timescale import jd_to_iso

    jd = np.asarray(jd, dtype=np.float64).ravel()
    lo, hi = VALIDATED_JD
    outside = jd[(jd < lo) | (jd >= hi)]
    if outside.size == 0:
        return
    near, far = FAR_ERROR_DEG["1600-2500"], FAR_ERROR_DEG["year 0"]
    count = f" ({outside.size} of {jd.size} times)" if counted and jd.size > 1 else ""
    extreme = outside.min() if outside.min() < lo else outside.max()
    warn(f"{what}: {jd_to_iso(extreme)}{count} is outside 1950–2050, where the Sun and Moon were validated "
         f"against DE421 (p99 0.014° and 0.14°); against ERFA they stay within {near[0]}° / {near[1]}° over "
         f"1600–2500 and drift farther out ({far[0]}° / {far[1]}° around year 0), and ΔT is extrapolated there")
