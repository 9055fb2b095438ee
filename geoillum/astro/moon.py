"""The Moon: geocentric position (Eq. 5), phase angle (Eq. 6), fraction (Eq. 7), bright limb (Eq. 8).

References
----------
[1] Jensen et al., "A Physically-Based Night Sky Model", SIGGRAPH 2001 (source of Eq. 5).
[2] J. Meeus, *Astronomical Algorithms*, 2nd ed., 1998, ch. 48 (position angle of the bright limb).
"""
from __future__ import annotations

import numpy as np

from . import _fastmath as fm
from .sun import AU_KM
from .timescale import julian_centuries

EARTH_RADII_PER_AU = 23455.0  #: the paper's au / Earth radius [-]
MOON_RADIUS_KM = 1737.4  #: R_M of Eq. 12 [km]


def moon_ecliptic(jd):
    """Geocentric ecliptic longitude, latitude and distance of the Moon (Eq. 5, corrected).

    MODEL-NOTES: the mean-longitude rate is 8399.7091 rad/century, not the printed 9399.7091,
    and the distance comes out in km (the bracket is the sine of the horizontal parallax).

    Parameters
    ----------
    jd : array_like — Julian date [d]

    Returns
    -------
    longitude_rad, latitude_rad, distance_km : numpy.ndarray — λ [rad], β [rad], τ [km]
    """
    t = julian_centuries(jd)
    lu = 3.8104 + 8399.7091 * t  # Eq. 5 (MODEL-NOTES correction of 9399.7091)
    mu = 2.3554 + 8328.6911 * t
    mm = 6.23 + 628.3019 * t
    dd = 5.1985 + 7771.3772 * t
    ff = 1.6280 + 8433.4663 * t
    lam = (lu + 0.1098 * fm.sin(mu) + 0.0222 * fm.sin(2 * dd - mu)
           + 0.0115 * fm.sin(2 * dd) + 0.0037 * fm.sin(2 * mu)
           - 0.0032 * fm.sin(mm) - 0.002 * fm.sin(2 * ff)
           + 0.001 * fm.sin(2 * dd - 2 * mm)
           + 0.001 * fm.sin(2 * dd - mm - mu)
           + 0.0009 * fm.sin(2 * dd + mu) + 0.0008 * fm.sin(2 * dd - mm)
           + 0.0007 * fm.sin(mu - mm) - 0.0006 * fm.sin(dd)
           - 0.0005 * fm.sin(mm + mu))
    beta = (0.0895 * fm.sin(ff) + 0.0049 * fm.sin(mu + ff)
            + 0.0048 * fm.sin(mu - ff) + 0.003 * fm.sin(2 * dd - ff)
            + 0.001 * fm.sin(2 * dd + ff - mu)
            + 0.0008 * fm.sin(2 * dd - ff - mu)
            + 0.0006 * fm.sin(2 * dd + ff))
    sin_parallax = (0.016593 + 0.000904 * fm.cos(mu)
                    + 0.000166 * fm.cos(2 * dd - mu) + 0.000137 * fm.cos(2 * dd)
                    + 0.000049 * fm.cos(2 * mu) + 0.000015 * fm.cos(2 * dd + mu)
                    + 0.000009 * fm.cos(2 * dd - mm))
    distance_km = (AU_KM / EARTH_RADII_PER_AU) / sin_parallax  # Eq. 5 [km]
    return fm.wrap(lam, 2.0 * np.pi), beta, distance_km


def phase_angle(sun_longitude_rad, sun_distance_au, moon_longitude_rad, moon_latitude_rad, moon_distance_km):
    """Phase angle φ of the Moon (Sun–Moon–Earth), 0 at full, π at new (Eq. 6, corrected).

    MODEL-NOTES: φ = atan2(R sin LE, τ_moon − R cos LE) with R = au·τ_sun in km and τ_moon
    already in km.  The printed plain arctangent reports a new Moon as full.

    Returns
    -------
    numpy.ndarray — φ [rad], in [0, π]
    """
    le = np.arccos(np.clip(np.cos(moon_latitude_rad) * np.cos(sun_longitude_rad - moon_longitude_rad), -1.0, 1.0))
    r_km = AU_KM * np.asarray(sun_distance_au, dtype=np.float64)  # Eq. 6
    return np.arctan2(r_km * np.sin(le), moon_distance_km - r_km * np.cos(le))  # Eq. 6 (atan2)


def illuminated_fraction(phase_angle_rad):
    """Illuminated fraction of the Moon's disk, p = (1 + cos φ) / 2 (Eq. 7) [-]."""
    return 0.5 * (1.0 + np.cos(phase_angle_rad))


def bright_limb_side(sun_azimuth_deg, moon_azimuth_deg):
    """Side of the bright limb as seen by the observer (Eq. 8): True for "right".

    Eq. 8 as printed: right if (A_sun < A_moon and A_moon − A_sun > 180) or
    (A_sun > A_moon and A_sun − A_moon < 180); "left or middle" otherwise.
    """
    a_s = np.asarray(sun_azimuth_deg, dtype=np.float64)
    a_m = np.asarray(moon_azimuth_deg, dtype=np.float64)
    return ((a_s < a_m) & ((a_m - a_s) > 180.0)) | ((a_s > a_m) & ((a_s - a_m) < 180.0))


def bright_limb_position_angle(sun_ra_rad, sun_dec_rad, moon_ra_rad, moon_dec_rad):
    """Position angle of the Moon's bright limb, from north through east (Meeus eq. 48.5) [rad].

    Beyond the paper: the quantity a renderer wants in place of Eq. 8's left/right.
    """
    y = np.cos(sun_dec_rad) * np.sin(sun_ra_rad - moon_ra_rad)
    x = (np.sin(sun_dec_rad) * np.cos(moon_dec_rad)
         - np.cos(sun_dec_rad) * np.sin(moon_dec_rad) * np.cos(sun_ra_rad - moon_ra_rad))
    return np.mod(np.arctan2(y, x), 2.0 * np.pi)
