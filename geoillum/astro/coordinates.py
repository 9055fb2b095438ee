"""Coordinates: ecliptic → equatorial (Eq. 2–4), sidereal time (Algorithm 3), local
east-north-up unit vectors (Algorithm 2, MODEL-NOTES form), topocentric parallax, refraction.

The primary output is the unit vector toward a source in the observer's local
east-north-up (ENU) frame: it has no singularity at the zenith or the poles and it is what a
surface normal is dotted with.  Altitude and azimuth are derived from it.

References
----------
[1] J. Meeus, *Astronomical Algorithms*, 2nd ed., 1998, ch. 12 (sidereal time), ch. 40 (parallax).
[2] G. G. Bennett, "The calculation of astronomical refraction in marine navigation",
    J. Inst. Navigation 35 (1982) 255–259.
[3] T. Sæmundsson, "Astronomical refraction", Sky and Telescope 72 (1986) 70.
"""
from __future__ import annotations

import numpy as np

from . import _fastmath as fm
from .timescale import J2000, julian_centuries

WGS84_A_KM = 6378.137  #: WGS84 equatorial radius [km]
WGS84_F = 1.0 / 298.257223563  #: WGS84 flattening [-]
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  #: first eccentricity squared [-]


def obliquity_rad(t_centuries):
    """Obliquity of the ecliptic, E = 0.409093 − 0.000227·T (Eq. 3) [rad]."""
    return 0.409093 - 0.000227 * np.asarray(t_centuries, dtype=np.float64)


def ecliptic_to_equatorial(longitude_rad, latitude_rad, t_centuries):
    """Ecliptic (λ, β) → equatorial right ascension and declination (Eq. 2–4).

    MODEL-NOTES, Eq. 4: α = atan2(y′, x′), δ = atan2(z′, √(x′² + y′²)).  The distance does not
    change the direction, so unit vectors are used.

    Returns
    -------
    ra_rad, dec_rad : numpy.ndarray — α in [0, 2π) [rad], δ [rad]
    """
    sl, cl = fm.sincos(longitude_rad)  # sine and cosine from one SIMD tangent (see _fastmath)
    e = obliquity_rad(t_centuries)  # Eq. 3
    se, ce = fm.sincos(e)
    if np.any(latitude_rad):
        z, cb = fm.sincos(latitude_rad)
        x = cl * cb  # Eq. 2
        y = sl * cb
        yq = y * ce - z * se
        zq = y * se + z * ce
    else:  # β = 0 (the Sun, Eq. 1): cos β = 1, sin β = 0 exactly
        x, yq, zq = cl, sl * ce, sl * se
    ra = fm.wrap(np.arctan2(yq, x), 2.0 * np.pi)  # Eq. 4 (atan2)
    dec = np.arctan2(zq, np.sqrt(x * x + yq * yq))  # Eq. 4 (atan2)
    return ra, dec


def gmst_deg(jd_ut):
    """Greenwich mean sidereal time (Algorithm 3, as fixed by MODEL-NOTES) [deg], in [0, 360).

    GMST = 280.46061837° + 360.98564736629°·(JD − 2451545) + 0.000387933°·T² − T³/38710000°.
    The day count is split into whole and fractional parts so float64 keeps ~1e-9 deg.
    """
    jd = np.asarray(jd_ut, dtype=np.float64)
    d = jd - J2000
    t = julian_centuries(jd)
    whole = np.floor(d)
    # 360.98564736629 * d = 360*whole (drops out mod 360) + 0.98564736629*whole + 360.98564736629*frac
    theta = (280.46061837 + fm.wrap(0.98564736629 * whole, 360.0) + 360.98564736629 * (d - whole)
             + 0.000387933 * t * t - t * t * t / 38710000.0)
    return wrap_360_deg(theta)


def wrap_360_deg(angle_deg):
    """Reduce an angle to [0, 360) [deg].  ``np.mod(-1e-15, 360)`` rounds to 360.0: map that to 0."""
    return fm.wrap(angle_deg, 360.0)


def equatorial_to_enu(ra_rad, dec_rad, gmst_rad, latitude_deg, longitude_deg, *, dtype=np.float64):
    """Unit vector toward a source in the local east-north-up frame (Algorithm 2, ENU form).

    H = GMST + longitude (east positive) − α;
    up = sin φ sin δ + cos φ cos δ cos H; east = −cos δ sin H;
    north = cos φ sin δ − sin φ cos δ cos H.

    Parameters
    ----------
    ra_rad, dec_rad : array_like — right ascension, declination [rad]
    gmst_rad : array_like — Greenwich mean sidereal time [rad]
    latitude_deg, longitude_deg : array_like — geodetic latitude, east longitude [deg]

    Returns
    -------
    (east, north, up) : tuple of arrays that broadcast together [-].  With latitude as
    (ny, 1) and longitude as (1, nx), ``east`` stays (1, nx): the trigonometry is done once
    per row and once per column, and only the products are per cell.  The hour angle is
    always float64; ``dtype=np.float32`` makes only those per-cell products float32 (a unit
    vector component to two float32 ulps of 1, 2.4e-7, i.e. 1.4e-5°; measured 1.2e-7 by
    tests/test_topocentric.py), which is what raster layers need.
    """
    lat = np.radians(np.asarray(latitude_deg, dtype=np.float64))
    lon = np.radians(np.asarray(longitude_deg, dtype=np.float64))
    h = gmst_rad + lon - ra_rad  # Algorithm 2, line 4 (hour angle)
    sd, cd = fm.sincos(dec_rad)  # sine and cosine from one SIMD tangent (see _fastmath)
    sl, cl = fm.sincos(lat)
    sh, ch = fm.sincos(h)
    if dtype != np.float64:
        sd, cd, sl, cl, sh, ch = (np.asarray(v).astype(dtype) for v in (sd, cd, sl, cl, sh, ch))
    cdch = cd * ch
    east = -cd * sh
    north = cl * sd - sl * cdch
    up = sl * sd + cl * cdch
    return east, north, up


def enu_array(enu):
    """Stack an (east, north, up) tuple into one (3, ...) array of the broadcast shape."""
    return np.stack(np.broadcast_arrays(*enu))


def enu_to_altaz(enu):
    """(east, north, up) → (altitude_deg, azimuth_deg): azimuth clockwise from north in [0, 360).

    MODEL-NOTES: azimuth needs atan2; at the zenith the azimuth is 0 (any value is right).
    """
    e, n, u = np.broadcast_arrays(*enu)
    alt = np.degrees(np.arctan2(u, np.sqrt(e * e + n * n)))
    az = wrap_360_deg(np.degrees(np.arctan2(e, n)))
    return alt, az


def altaz_to_enu(altitude_deg, azimuth_deg):
    """(altitude, azimuth) [deg] → unit (east, north, up) vector, shape (3, ...)."""
    a = np.radians(altitude_deg)
    z = np.radians(azimuth_deg)
    ca = np.cos(a)
    return np.stack(np.broadcast_arrays(ca * np.sin(z), ca * np.cos(z), np.sin(a)))


def observer_offset_enu_km(latitude_deg, elevation_m=0.0):
    """Position of the observer relative to the Earth's centre, in its own ENU frame [km].

    On the WGS84 ellipsoid the geocentre lies off the local vertical: r·east = 0,
    r·north = −N e² sin φ cos φ, r·up = N + h − N e² sin² φ (N: prime-vertical radius).
    """
    lat = np.radians(np.asarray(latitude_deg, dtype=np.float64))
    s, c = np.sin(lat), np.cos(lat)
    n = WGS84_A_KM / np.sqrt(1.0 - WGS84_E2 * s * s)
    h = np.asarray(elevation_m, dtype=np.float64) / 1000.0
    north = -n * WGS84_E2 * s * c
    up = n + h - n * WGS84_E2 * s * s
    return np.stack(np.broadcast_arrays(np.zeros_like(north), north, up))


def topocentric(enu_geocentric, distance_km, latitude_deg, elevation_m=0.0):
    """Topocentric direction and distance of a near source (beyond paper: lunar parallax).

    The geocentric vector d·û minus the observer's position (Meeus ch. 40 in vector form).
    Seen from the surface the Moon is up to ~1° lower than its geocentric direction.

    Returns
    -------
    enu : tuple (east, north, up) — topocentric unit vector [-]
    distance_km : numpy.ndarray — topocentric distance [km]
    """
    d = np.asarray(distance_km, dtype=np.float64)
    _, o_n, o_u = observer_offset_enu_km(latitude_deg, elevation_m)
    e = enu_geocentric[0] * d
    n = enu_geocentric[1] * d - o_n
    u = enu_geocentric[2] * d - o_u
    dist = np.sqrt(e * e + n * n + u * u)
    inv = 1.0 / dist
    return (e * inv, n * inv, u * inv), dist


def refraction_deg(true_altitude_deg, *, model="bennett"):
    """Atmospheric refraction R to add to a true (geometric) altitude [deg].

    ``"saemundsson"`` [3]: R = 1.02′ / tan(h + 10.3/(h + 5.11)), h true altitude in degrees.
    ``"bennett"`` [2]: R = 1′ / tan(h_a + 7.31/(h_a + 4.4)) in the apparent altitude h_a,
    solved for h_a = h + R by fixed-point iteration.  Standard pressure (1010 hPa) and 10 °C.
    Below −1° the refraction tapers linearly to 0 at −3°, so it stays finite and continuous.
    Large arrays (rasters) are evaluated by linear interpolation in a 0.005° table of the
    same formula (error < 1e-6°).
    """
    h = np.asarray(true_altitude_deg, dtype=np.float64)
    if model not in ("bennett", "saemundsson"):
        raise ValueError(f"unknown refraction model {model!r}; choose 'bennett' or 'saemundsson'")
    if h.size > _TABLE_MIN_SIZE:
        grid, table = _refraction_table(model)
        return np.interp(h, grid, table)
    return _refraction_exact(h, model)


_TABLE_MIN_SIZE = 20000
_TABLES: dict = {}


def _refraction_table(model):
    if model not in _TABLES:
        grid = np.arange(-3.0, 90.0 + 1e-9, 0.005)
        _TABLES[model] = (grid, _refraction_exact(grid, model))
    return _TABLES[model]


def _refraction_exact(h, model):
    hc = np.maximum(h, -1.0)
    if model == "saemundsson":
        r = 1.02 / np.tan(np.radians(hc + 10.3 / (hc + 5.11))) / 60.0
    else:
        r = np.zeros_like(hc)
        # the fixed point contracts by |dR/dh_a| ≤ 0.2 (at −1°): 12 steps leave < 1e-8°
        # (4 left 0.0027° at −1° and 0.0004° at 0°, more than Bennett's own 0.07′ accuracy)
        for _ in range(12):
            ha = hc + r
            r = 1.0 / np.tan(np.radians(ha + 7.31 / (ha + 4.4))) / 60.0
    r = np.maximum(r, 0.0)  # cot(>90°) is negative near the zenith: refraction there is 0
    taper = np.clip((h + 3.0) / 2.0, 0.0, 1.0)
    return np.where(h < -1.0, r * taper, r)


def refract_enu(enu, *, model):
    """Raise a unit ENU vector by the refraction of its altitude, keeping its azimuth.

    Returns the refracted (east, north, up) tuple and the apparent altitude [deg].
    """
    e, n, u = enu
    alt = np.degrees(np.arcsin(np.clip(u, -1.0, 1.0)))
    alt_app = alt + refraction_deg(alt, model=model)
    a = np.radians(alt_app)
    horiz = np.sqrt(np.maximum(1.0 - u * u, 0.0))
    scale = np.cos(a) / np.maximum(horiz, 1e-300)
    return (e * scale, n * scale, np.sin(a)), alt_app
