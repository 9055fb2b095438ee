"""Beyond the paper: USNO Circular 171 (Janiczek & DeYoung 1987) — Sun, Moon, twilight, sky.

The Circular's FORTRAN program computes the natural illuminance on a horizontal surface at
sea level from the *apparent* altitude h of the Sun or Moon with one function, ATMOS, valid
from the zenith through twilight (no altitude ranges, no polynomial pieces):

.. math::

    A(h) = \\underbrace{e^{-0.21\\,M(h)}\\,\\sin h}_{\\text{direct, horizontal}}
         + \\underbrace{0.0289\\,e^{-0.042\\,M(h)}\\left(1 + \\frac{h + 90°}{57.29577951°}
           \\sin h\\right)}_{\\text{sky (diffuse)}}

    M(h) = X(\\cos S - \\sin h) + \\cos S,\\quad \\sin S = \\frac{X\\cos h}{X + 1},\\quad
    X = 753.66156

M is the slant path through a homogeneous spherical atmosphere in units of its height
(X = Earth radius / scale height, H ≈ 8.46 km): M = 1 at the zenith, 38.8 at the horizon,
and it keeps growing below the horizon, where it is the grazing path of the twilight light.
Sun: E = 133 775 lux · A(h).  Moon: E = P(E_l) · A(h) with the Circular's phase function

.. math::

    P = 0.418\\,\\frac{0.892\\,e^{-3.343/\\tan(E_l/2)^{0.632}}
        + 0.0344(\\sin E_l - E_l\\cos E_l)}{1 - 0.005\\cos E_l - 0.03\\sin Z}  \\ \\text{lux}

(E_l the elongation of the Moon from the Sun, Z its altitude; the two denominator terms are
the Sun–Moon distance and the topocentric distance).  The total adds 0.0005 lux for the
night sky, and every term is divided by the sky-condition divisor SK (1 clear or < 70 %
cover, 2 Sun/Moon behind thin cloud, 3 average cloud, 10 dark stratus).

The direct/sky split is the Circular's own: the first term of A is the direct beam
(Beer–Lambert with zenith optical depth 0.21 — the paper's clear-sky C of Table 1 — along
M, times sin h), the second term is the sky light.  geoillum exposes

* ``*_direct_normal_lux`` = K·e^(−0.21 M) for h > 0, else 0 (normal to the rays; a point
  source for Eq. 20 and the cast shadows);
* ``*_sky_horizontal_lux`` = K·0.0289·e^(−0.042 M)·(1 + (h + 90°) sin h / 57.3°) (diffuse,
  on a horizontal surface; weight it with the sky view factor);

so that ``direct_normal · max(sin h, 0) + sky_horizontal == *_horizontal_lux`` exactly.
Below the horizon the Circular's direct term is slightly *negative* (sin h < 0); geoillum
clips it to 0.  This changes the Circular's total by less than 0.02 % at any altitude
(−0.09 lux of 565 lux at h = −0.5°), far below its stated accuracy of "one or two digits".

Twilight is the sky term with the Sun below the horizon: 756 lux at 0°, 66 lux at −3°,
3.0 lux at −6°, 4.4e-3 lux at −12°, 6.6e-6 lux at −18°.  It is continuous (and smooth) at
0°, and it is not cut to zero at −18°: below −18° it is < 1e-5 lux, already fifty times
below the Circular's 5e-4 lux night sky, and decays on its own.

A second, table-based model, ``model="urban2013"``, is the piecewise log-cubic fit of the
Explanatory Supplement (Urban & Seidelmann 2013) [2]_ (also Vallado 2022, Table 5-1 [3]_):
Sun from 90° down to −18° (twilight included), Moon from 90° to −0.8° with phase and
parallax terms.  It gives totals only (no direct/sky split).  It is the better twilight
below about −10°, where the Circular (fitted down to nautical twilight) falls too fast.
Its value at −18°, where the Sun table ends, is the moonless night sky (6.45e-4 lux), so
as a twilight term it is used less that night level (exactly 0 at −18°, then 0 below) and
with its rows joined continuously (:func:`twilight_sky_lux`).

Altitudes
---------
Every function here takes the **apparent** (refracted) topocentric altitude, as ATMOS does.
The Circular gets it from the geometric altitude with its REFR routine (a Bennett-type
refraction, switched off below −5/6°, so it has a 0.61° step there) and, for the Moon, a
0.95° parallax: :func:`apparent_altitude_deg` reproduces both, for users who want the
Circular end to end.  geoillum's own refraction / parallax options may be used instead.

References
----------
.. [1] P. M. Janiczek and J. A. DeYoung, "Computer Programs for Sun and Moon Illuminance
   With Contingent Tables and Diagrams", U.S. Naval Observatory Circular No. 171,
   Washington D.C., 1987 (DTIC ADA182110).  FORTRAN program pp. 16–24, subroutines REFR
   and ATMOS p. 22; Table A (program certification values); Appendix B (illuminance
   justification).
.. [2] S. E. Urban and P. K. Seidelmann (eds.), *Explanatory Supplement to the Astronomical
   Almanac*, 3rd ed., University Science Books (2013), pp. 518 ff. (ground illuminance of
   the Sun and the Moon).
.. [3] D. A. Vallado, *Fundamentals of Astrodynamics and Applications*, 5th ed. (2022),
   Table 5-1, p. 317 (ground illumination indices).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from .urban2013 import (MOON_LOG_POLYNOMIALS, SUN_LOG_POLYNOMIALS, TWILIGHT_JOIN_DEG,  # noqa: F401  (re-exported)
                        URBAN2013_NIGHT_LUX, URBAN2013_REFERENCE_PARALLAX_DEG, URBAN2013_TWILIGHT_END_DEG,
                        joined_log_polynomial, log_polynomial, smoothstep)

__all__ = [
    "SUN_MODELS",
    "MOON_MODELS",
    "SUN_CONSTANT_LUX",
    "NIGHT_SKY_LUX",
    "apparent_altitude_deg",
    "circular171_air_mass",
    "sun_direct_normal_lux",
    "sun_sky_horizontal_lux",
    "sun_horizontal_lux",
    "twilight_sky_lux",
    "moon_toa_normal_lux",
    "moon_extraterrestrial_lux",
    "moon_direct_normal_lux",
    "moon_sky_horizontal_lux",
    "moon_horizontal_lux",
    "total_horizontal_lux",
]

SUN_CONSTANT_LUX = 133775.0  #: Circular 171's solar scale (ATMOS multiplier) [lux]
EARTH_RADIUS_OVER_SCALE_HEIGHT = 753.66156  #: X of ATMOS [-]
DIRECT_OPTICAL_DEPTH = 0.21  #: zenith optical depth of the direct beam in ATMOS [-]
SKY_FRACTION = 0.0289  #: sky-light coefficient of ATMOS [-]
SKY_OPTICAL_DEPTH = 0.042  #: attenuation of the sky light along M in ATMOS [-]
DEG_PER_RAD_C171 = 57.29577951  #: the Circular's degrees per radian [deg/rad]
MOON_FULL_TOA_LUX = 0.418  #: scale of the Circular's lunar phase function [lux]
MOON_PARALLAX_DEG = 0.95  #: the Circular's lunar horizontal parallax [deg]
REFRACTION_OFF_BELOW_DEG = -5.0 / 6.0  #: REFR adds no refraction below this altitude [deg]
NIGHT_SKY_LUX = 0.0005  #: the program's constant night-sky term (starlight, airglow) [lux]
MEAN_MOON_DISTANCE_KM = 384_400.0  #: reference distance for the optional distance_km [km]


# ---------------------------------------------------------------------------- checks
def _altitude(altitude_deg, name="altitude_deg"):
    h = np.asarray(altitude_deg, dtype=np.float64)
    bad = np.isfinite(h) & (np.abs(h) > 90.0 + 1e-9)
    if np.any(bad):
        raise InputError(f"{name} must be within [-90, 90] degrees, got {h[bad].ravel()[0]!r}")
    return np.clip(h, -90.0, 90.0)


def _divisor(cloud_divisor):
    sk = np.asarray(cloud_divisor, dtype=np.float64)
    if np.any(~np.isfinite(sk)) or np.any(sk < 1.0):
        raise InputError(
            f"cloud_divisor must be a finite number >= 1 (Circular 171 SK: 1 clear, 2 thin cloud, "
            f"3 average cloud, 10 dark stratus), got {cloud_divisor!r}"
        )
    return sk


# ---------------------------------------------------------------------------- geometry
def apparent_altitude_deg(geometric_altitude_deg, *, body="sun"):
    """Circular 171's apparent altitude from the geometric (airless) altitude [deg].

    Moon: first the topocentric parallax h − 0.95°·cos h; then for both bodies REFR:
    h + 1/tan(h + 8.6/(h + 4.42))/60 (arguments in degrees) for h ≥ −5/6°, h unchanged below
    (a 0.61° step at −5/6°, the Circular's own).

    Parameters
    ----------
    geometric_altitude_deg : array_like — geocentric airless altitude [deg]
    body : {"sun", "moon"}

    Returns
    -------
    ndarray — apparent altitude for ATMOS [deg]
    """
    h = _altitude(geometric_altitude_deg, "geometric_altitude_deg")
    if body == "moon":
        h = h - MOON_PARALLAX_DEG * np.cos(np.radians(h))  # Circular 171, Moon section
    elif body != "sun":
        raise InputError(f"body must be 'sun' or 'moon', got {body!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 1.0 / np.tan(np.radians(h + 8.6 / (h + 4.42))) / 60.0  # REFR
    return np.where(h < REFRACTION_OFF_BELOW_DEG, h, h + r)


def circular171_air_mass(altitude_deg):
    """Slant path M of ATMOS through a homogeneous spherical atmosphere [-].

    M = X(cos S − sin h) + cos S with sin S = X cos h / (X + 1), X = 753.66156: 1 at the
    zenith, 38.8 at the horizon, 1508 at h = −90°.

    Parameters
    ----------
    altitude_deg : array_like — apparent altitude [deg], in [-90, 90]
    """
    h = np.radians(_altitude(altitude_deg))
    x = EARTH_RADIUS_OVER_SCALE_HEIGHT
    cos_s = np.cos(np.arcsin(x * np.cos(h) / (x + 1.0)))
    return x * (cos_s - np.sin(h)) + cos_s  # ATMOS


def _direct_transmittance(h_deg):
    """e^(−0.21 M) for h > 0, else 0 — ATMOS's first term without sin h."""
    m = circular171_air_mass(h_deg)
    return np.where(h_deg > 0.0, np.exp(-DIRECT_OPTICAL_DEPTH * m), 0.0)


def _sky_fraction(h_deg):
    """0.0289 e^(−0.042 M) (1 + (h + 90°) sin h / 57.29577951°) — ATMOS's second term (> 0)."""
    m = circular171_air_mass(h_deg)
    u = np.sin(np.radians(h_deg))
    return SKY_FRACTION * np.exp(-SKY_OPTICAL_DEPTH * m) * (1.0 + (h_deg + 90.0) * u / DEG_PER_RAD_C171)



EARTH_EQUATORIAL_RADIUS_KM = 6378.14  #: for the parallax from distance_km [km]
SUN_MODELS = ("janiczek1987", "urban2013")  #: valid ``model=`` of the Sun/twilight functions
MOON_MODELS = ("janiczek1987", "urban2013")  #: valid ``model=`` of moon_horizontal_lux


def _check(model, valid):
    if model not in valid:
        raise InputError(f"unknown illuminance model {model!r}; choose one of {list(valid)}")

# ---------------------------------------------------------------------------- Sun
def sun_direct_normal_lux(altitude_deg, *, cloud_divisor=1.0):
    """Direct sunlight on a plane normal to the rays, Circular 171 [lux].

    133 775 lux · e^(−0.21 M(h)) / SK for h > 0, 0 at and below the horizon.

    Parameters
    ----------
    altitude_deg : array_like — apparent altitude of the Sun [deg]
    cloud_divisor : array_like — the Circular's sky condition SK (≥ 1) [-]
    """
    h = _altitude(altitude_deg)
    return SUN_CONSTANT_LUX * _direct_transmittance(h) / _divisor(cloud_divisor)


def sun_sky_horizontal_lux(altitude_deg, *, cloud_divisor=1.0):
    """Skylight (diffuse) from the Sun on a horizontal surface, day and twilight [lux].

    133 775 lux · 0.0289 e^(−0.042 M)(1 + (h + 90°) sin h / 57.3°) / SK: 15 350 lux with the
    Sun at the zenith, 756 lux at 0°, 3.0 lux at −6°, 4.4e-3 lux at −12°.

    Parameters
    ----------
    altitude_deg : array_like — apparent altitude of the Sun [deg]
    cloud_divisor : array_like — SK (≥ 1) [-]
    """
    h = _altitude(altitude_deg)
    return SUN_CONSTANT_LUX * _sky_fraction(h) / _divisor(cloud_divisor)


def sun_horizontal_lux(altitude_deg, *, cloud_divisor=1.0, model="janiczek1987"):
    """Total (direct + sky) sunlight on a horizontal surface [lux].

    ``"janiczek1987"``: ``sun_direct_normal_lux · max(sin h, 0) + sun_sky_horizontal_lux``
    (Circular 171); 123 789 lux at the zenith, 756 lux at the horizon.
    ``"urban2013"``: the Explanatory Supplement's piecewise log-cubic table (no direct/sky
    split; 0 below −18°, where the table ends with 6.4e-4 lux), divided by SK.

    Parameters
    ----------
    altitude_deg : array_like — apparent altitude of the Sun [deg]
    cloud_divisor : array_like — SK (≥ 1) [-]
    model : {"janiczek1987", "urban2013"}
    """
    _check(model, SUN_MODELS)
    h = _altitude(altitude_deg)
    if model == "urban2013":
        log_e = log_polynomial(SUN_LOG_POLYNOMIALS, h)
        e = np.where(np.isnan(log_e), 0.0, 10.0 ** np.where(np.isnan(log_e), 0.0, log_e))
        return np.where(np.isnan(h), np.nan, e) / _divisor(cloud_divisor)
    direct = sun_direct_normal_lux(h, cloud_divisor=cloud_divisor) * np.maximum(np.sin(np.radians(h)), 0.0)
    return direct + sun_sky_horizontal_lux(h, cloud_divisor=cloud_divisor)


def twilight_sky_lux(sun_altitude_deg, *, cloud_divisor=1.0, model="janiczek1987"):
    """Twilight: the Sun's sky light on a horizontal surface while the Sun is down [lux].

    0 for h > 0 (by day the sky term is part of :func:`sun_horizontal_lux`).

    ``"janiczek1987"``: :func:`sun_sky_horizontal_lux` for h ≤ 0, so the sky light is
    continuous (and smooth) at 0°.  Not truncated at −18°: there it is 6.6e-6 lux and it
    decays smoothly below.  The Circular was fitted down to nautical twilight; below about
    −10° it falls under the published twilight values (0.27 dex under at −12°, 2 dex at −18°).
    ``"urban2013"``: the Sun's part of the Explanatory Supplement's table for −18° ≤ h ≤ 0,
    0 below.  The table gives the *total* illuminance (no direct/sky split), and at −18°,
    where it ends, that total is the moonless night sky itself: 6.45e-4 lux
    (:data:`URBAN2013_NIGHT_LUX`; the AMS Glossary's end of astronomical twilight, "∼6 × 10⁻⁴
    lux", the Sun no longer lighting the sky).  So the twilight term is the table less that
    night level — 3.4 lux at −6°, 7.4e-3 lux at −12°, 3.6e-4 lux at −17°,
    exactly 0 at −18° — and a scene's night background (``stars``) is added to it once,
    not on top of the table's own.  Before, the table was used as it is and cut to 0 below
    −18°: a 6.4e-4 lux step that made ``total.lux`` jump ×1.8 over the airglow background.
    The table's rows meet with steps of up to 0.0043 dex (at −12°), and at 0° it exceeds the
    Circular's day sky that takes over there by 0.0011 dex: over the last 0.2°
    (:data:`TWILIGHT_JOIN_DEG`) below each row boundary and below 0° the value is shifted
    smoothly onto the next, so the twilight is continuous from −18° into the day sky (756.6 lux
    at 0°).
    :func:`sun_horizontal_lux` keeps the published table as it is.

    Parameters
    ----------
    sun_altitude_deg : array_like — apparent altitude of the Sun [deg]
    cloud_divisor : array_like — SK (≥ 1) [-]
    model : {"janiczek1987", "urban2013"}
    """
    _check(model, SUN_MODELS)
    h = _altitude(sun_altitude_deg, "sun_altitude_deg")
    if model == "urban2013":
        sk = _divisor(cloud_divisor)
        rows = SUN_LOG_POLYNOMIALS
        log_e = joined_log_polynomial(rows, h, TWILIGHT_JOIN_DEG)
        # onto the Circular's day sky at 0° (the sky term that takes over above the horizon)
        day = (np.log10(float(sun_sky_horizontal_lux(0.0)) + URBAN2013_NIGHT_LUX)
               - log_polynomial(rows, np.float64(0.0)))
        log_e = log_e + day * smoothstep((h + TWILIGHT_JOIN_DEG) / TWILIGHT_JOIN_DEG)
        inside = (h >= URBAN2013_TWILIGHT_END_DEG) & (h <= 0.0)
        e = 10.0 ** np.where(inside, log_e, 0.0) - URBAN2013_NIGHT_LUX
        return np.where(inside, np.maximum(e, 0.0), np.where(np.isnan(h), np.nan, 0.0)) / sk
    return np.where(h <= 0.0, sun_sky_horizontal_lux(h, cloud_divisor=cloud_divisor), np.where(np.isnan(h), np.nan, 0.0))


# ---------------------------------------------------------------------------- Moon
def moon_toa_normal_lux(phase_angle_deg, *, altitude_deg=0.0, distance_km=None):
    """The Circular's lunar illuminance above the atmosphere, normal to the Moon [lux].

    P = 0.418·[0.892 e^(−3.343/tan(E/2)^0.632) + 0.0344 (sin E − E cos E)] /
    (1 − 0.005 cos E − 0.03 sin Z), with the elongation E = 180° − α (the parallax of the
    Sun, < 0.15°, is neglected) and Z the Moon's altitude.  0.416 lux at full Moon on the
    horizon, 0 at new Moon.

    Parameters
    ----------
    phase_angle_deg : array_like — phase angle α, 0 full, 180 new [deg]
    altitude_deg : array_like — the Moon's altitude, for the topocentric distance term [deg]
    distance_km : array_like, optional — **geocentric** Earth–Moon distance [km].  The
        Circular has no distance input (it is normalised to the mean distance); when given,
        geoillum multiplies by (384 400 km / d)² (beyond the Circular).  The topocentric
        correction stays in the −0.03 sin Z term, so passing a topocentric distance would
        count it twice (≤ 3.3 % at the zenith).

    Returns
    -------
    ndarray — illuminance [lux], ≥ 0 and finite for α in [0°, 180°]
    """
    a = np.mod(np.abs(np.asarray(phase_angle_deg, dtype=np.float64)), 360.0)
    a = np.where(a > 180.0, 360.0 - a, a)
    e = np.radians(180.0 - a)
    z = np.radians(_altitude(altitude_deg))
    t = np.tan(e / 2.0) ** 0.632
    with np.errstate(divide="ignore"):
        spike = np.where(t > 0.0, np.exp(-3.343 / np.where(t > 0.0, t, 1.0)), 0.0)
    p = 0.892 * spike + 0.0344 * (np.sin(e) - e * np.cos(e))
    p = MOON_FULL_TOA_LUX * p / (1.0 - 0.005 * np.cos(e) - 0.03 * np.sin(z))
    if distance_km is not None:
        d = np.asarray(distance_km, dtype=np.float64)
        if np.any(d <= 0):
            raise InputError(f"distance_km must be > 0 (the Earth–Moon distance in km), got {distance_km!r}")
        p = p * (MEAN_MOON_DISTANCE_KM / d) ** 2
    return np.maximum(p, 0.0)


def moon_extraterrestrial_lux(phase_angle_deg, distance_km=None, *, altitude_deg=0.0):
    """Alias of :func:`moon_toa_normal_lux` with the distance positional [lux].

    Parameters
    ----------
    phase_angle_deg : array_like — phase angle, 0 full, 180 new [deg]
    distance_km : array_like, optional — geocentric Earth–Moon distance [km]
    altitude_deg : array_like — the Moon's altitude (topocentric distance term) [deg]
    """
    return moon_toa_normal_lux(phase_angle_deg, altitude_deg=altitude_deg, distance_km=distance_km)


def moon_direct_normal_lux(altitude_deg, phase_angle_deg, distance_km=None, *, cloud_divisor=1.0):
    """Direct moonlight on a plane normal to the rays, Circular 171 [lux].

    :func:`moon_toa_normal_lux` · e^(−0.21 M(h)) / SK for h > 0, else 0.

    Parameters
    ----------
    altitude_deg : array_like — apparent topocentric altitude of the Moon [deg]
    phase_angle_deg : array_like — phase angle, 0 full, 180 new [deg]
    distance_km : array_like, optional — geocentric distance [km] (see moon_toa_normal_lux)
    cloud_divisor : array_like — SK (≥ 1) [-]
    """
    h = _altitude(altitude_deg)
    toa = moon_toa_normal_lux(phase_angle_deg, altitude_deg=h, distance_km=distance_km)
    return toa * _direct_transmittance(h) / _divisor(cloud_divisor)


def moon_sky_horizontal_lux(altitude_deg, phase_angle_deg, distance_km=None, *, cloud_divisor=1.0):
    """Moonlit sky (diffuse) on a horizontal surface, Circular 171 [lux].

    Parameters
    ----------
    altitude_deg : array_like — apparent topocentric altitude of the Moon [deg]
    phase_angle_deg : array_like — phase angle, 0 full, 180 new [deg]
    distance_km : array_like, optional — geocentric distance [km]
    cloud_divisor : array_like — SK (≥ 1) [-]
    """
    h = _altitude(altitude_deg)
    toa = moon_toa_normal_lux(phase_angle_deg, altitude_deg=h, distance_km=distance_km)
    return toa * _sky_fraction(h) / _divisor(cloud_divisor)


def moon_horizontal_lux(altitude_deg, phase_angle_deg, distance_km=None, *, cloud_divisor=1.0,
                        model="janiczek1987"):
    """Total (direct + sky) moonlight on a horizontal surface [lux].

    ``"janiczek1987"``: ``moon_direct_normal_lux · max(sin h, 0) + moon_sky_horizontal_lux``
    (Circular 171); full Moon at the zenith ≈ 0.40 lux.
    ``"urban2013"``: the Explanatory Supplement's table, log10 E = L1(h) + L2(α) + L3 with
    L2 = −8.68e-3 α − 2.2e-9 α⁴ (α the phase angle = 180° − elongation, in degrees) and
    L3 = 2 log10(HP / 0.951°), HP = asin(6378.14 km / d); 0 below −0.8°; full Moon at the
    zenith 0.27 lux.  No direct/sky split.

    Parameters
    ----------
    altitude_deg : array_like — apparent topocentric altitude of the Moon [deg]
    phase_angle_deg : array_like — phase angle, 0 full, 180 new [deg]
    distance_km : array_like, optional — geocentric distance [km]; default: the mean
        distance (HP = 0.951°)
    cloud_divisor : array_like — SK (≥ 1) [-]
    model : {"janiczek1987", "urban2013"}
    """
    _check(model, MOON_MODELS)
    h = _altitude(altitude_deg)
    if model == "urban2013":
        a = np.mod(np.abs(np.asarray(phase_angle_deg, dtype=np.float64)), 360.0)
        a = np.where(a > 180.0, 360.0 - a, a)
        log_e = log_polynomial(MOON_LOG_POLYNOMIALS, h) - 8.68e-3 * a - 2.2e-9 * a**4
        if distance_km is not None:
            d = np.asarray(distance_km, dtype=np.float64)
            if np.any(~(d > EARTH_EQUATORIAL_RADIUS_KM)):  # the parallax asin(R/d) needs d > R (and NaN is no distance)
                raise InputError(f"distance_km must be > {EARTH_EQUATORIAL_RADIUS_KM} (the Earth–Moon distance in km, "
                                 f"beyond the Earth's radius, for the urban2013 parallax term), got {distance_km!r}")
            hp = np.degrees(np.arcsin(EARTH_EQUATORIAL_RADIUS_KM / d))
            log_e = log_e + 2.0 * np.log10(hp / URBAN2013_REFERENCE_PARALLAX_DEG)
        out = np.where(np.isnan(log_e), 0.0, 10.0 ** np.where(np.isnan(log_e), -np.inf, log_e))
        return np.where(np.isnan(h) | np.isnan(a), np.nan, out) / _divisor(cloud_divisor)
    kw = dict(distance_km=distance_km, cloud_divisor=cloud_divisor)
    direct = moon_direct_normal_lux(h, phase_angle_deg, **kw) * np.maximum(np.sin(np.radians(h)), 0.0)
    return direct + moon_sky_horizontal_lux(h, phase_angle_deg, **kw)


def total_horizontal_lux(sun_altitude_deg, moon_altitude_deg, phase_angle_deg, distance_km=None, *,
                         cloud_divisor=1.0):
    """The Circular's total: Sun + Moon + 0.0005 lux night sky, all divided by SK [lux].

    Parameters
    ----------
    sun_altitude_deg : array_like — apparent altitude of the Sun [deg]
    moon_altitude_deg : array_like — apparent topocentric altitude of the Moon [deg]
    phase_angle_deg : array_like — lunar phase angle [deg]
    distance_km : array_like, optional — geocentric Earth–Moon distance [km]
    cloud_divisor : array_like — SK (≥ 1) [-]
    """
    sk = _divisor(cloud_divisor)
    return (sun_horizontal_lux(sun_altitude_deg, cloud_divisor=sk)
            + moon_horizontal_lux(moon_altitude_deg, phase_angle_deg, distance_km=distance_km, cloud_divisor=sk)
            + NIGHT_SKY_LUX / sk)
