"""The Sun's geocentric ecliptic position (paper Eq. 1).

Low-precision solar coordinates after Jensen et al. (2001), accurate to about 0.017° against
DE421 over 1901–2049 (MODEL-NOTES).  Pure functions of the Julian date.
"""
from __future__ import annotations

import numpy as np

from . import _fastmath as fm
from .timescale import julian_centuries

AU_KM = 149597870.0  #: astronomical unit used by the paper [km]


def sun_ecliptic(jd):
    """Geocentric ecliptic longitude, latitude and distance of the Sun (Eq. 1).

    Parameters
    ----------
    jd : array_like — Julian date (UT, or TT when the ``delta_t`` option is on) [d]

    Returns
    -------
    longitude_rad, latitude_rad, distance_au : numpy.ndarray — λ [rad], β = 0 [rad], τ [au]
    """
    t = julian_centuries(jd)
    m = 6.24 + 628.302 * t  # Eq. 1, mean anomaly [rad]
    sm, cm = fm.sincos(m)
    s2m = 2.0 * sm * cm  # sin 2M, cos 2M by the double-angle identities (one tangent, not four sines)
    c2m = (cm - sm) * (cm + sm)
    lam = (4.895048 + 628.331951 * t
           + (0.033417 - 0.000084 * t) * sm
           + 0.000351 * s2m)  # Eq. 1
    beta = np.zeros_like(lam)
    tau = 1.000140 - (0.016708 - 0.000042 * t) * cm - 0.000141 * c2m  # Eq. 1
    return fm.wrap(lam, 2.0 * np.pi), beta, tau
