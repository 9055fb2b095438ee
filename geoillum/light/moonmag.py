"""Beyond the paper: a magnitude-based Moon (Allen's phase law, Krisciunas & Schaefer 1991).

The paper's Moon (Eq. 11–13) is about 3.5× too bright at full Moon and 11× at quarter
(MODEL-NOTES, "Known bias of the paper's Moon").  This module gives the Moon's illuminance
at the top of the atmosphere, on a plane normal to the Moon's direction, from its V-band
magnitude, which is what observations and the almanacs use.

Models (the ``model=`` strings, author-year)
--------------------------------------------
``"krisciunas1991"``
    Krisciunas & Schaefer's fit to Allen's phase law [1]_ (their Eq. 20 written as a
    magnitude; the same fit is printed in Allen [2]_, p. 144):

    .. math:: m(\\alpha) = -12.73 + 0.026\\,|\\alpha| + 4\\times10^{-9}\\,\\alpha^4

    with α the phase angle in degrees, at the mean Earth–Moon distance.  Optional
    opposition surge for |α| < 7°: the illuminance is multiplied by (1.35 − 0.05|α|) [1]_
    (continuous at 7°, +35 % at α = 0).  Against Allen's table the fit is within 0.021 dex
    for α ≤ 120° and at 150°; it is 0.033 / 0.043 dex too faint at 130° / 140° and
    0.29 dex too bright at 160° (tests/test_validated_models.py).
``"allen1973"``
    Allen's tabulated phase law [2]_ (m(α) − m(0) for α = 0, 5, 10, 20 … 160°),
    interpolated linearly in magnitude, on m(0) = −12.73.  Beyond 160° the table has no
    entry: the last segment (150–160°) is extrapolated linearly to 180°, so the value stays
    finite (≈ 10.7 mag below full at α = 180°); it is an extrapolation, not data.

Magnitude → illuminance
-----------------------
K&S Eq. 8 [1]_: I* = 10^(−0.4 (m + 16.57)) foot-candles.  With 1 fc = 10.7639 lux this is
E = 10^(−0.4 (m + 13.990)) lux, i.e. m = 0 ↔ 2.535e-6 lux — the standard V-band zero point
(2.54e-6 lux, m + 13.99) to 1e-4 mag.  :func:`magnitude_to_lux` uses the K&S form exactly.
Full Moon (m = −12.73) is 0.313 lux, quarter (α = 90°, m = −10.13) 0.0285 lux.

Distance
--------
The magnitudes refer to the mean distance; K&S scale I* by (60.27 R_E / d)², 60.27 Earth
radii ≈ 384 400 km (:data:`MEAN_MOON_DISTANCE_KM`).  Passing ``distance_km`` applies
(384 400 km / d)², i.e. +5 log10(d / 384 400 km) in magnitude.

References
----------
.. [1] K. Krisciunas and B. E. Schaefer, "A model of the brightness of moonlight",
   PASP 103, 1033–1039 (1991), Eq. 8 and Eq. 20 and the text on the opposition effect.
   doi:10.1086/132921
.. [2] C. W. Allen, *Astrophysical Quantities*, 3rd ed., Athlone Press, London (1973),
   §"Moon", pp. 143–144: Moon's phase law table and V(1, 0) of the full Moon −12.73.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = [
    "MOON_MODELS",
    "MEAN_MOON_DISTANCE_KM",
    "FULL_MOON_V_MAG",
    "magnitude_to_lux",
    "lux_to_magnitude",
    "moon_magnitude_v",
    "moon_toa_illuminance_lux",
]

MOON_MODELS = ("krisciunas1991", "allen1973")  #: valid ``model=`` strings
MEAN_MOON_DISTANCE_KM = 384_400.0  #: K&S's 60.27 Earth radii, the distance of m(α) [km]
FULL_MOON_V_MAG = -12.73  #: V magnitude of the full Moon at mean distance, Allen p. 144 [mag]
LUX_PER_FOOTCANDLE = 1.0 / 0.3048**2  #: 1 fc = 1 lm/ft² = 10.7639 lux [lux/fc]
KS_FOOTCANDLE_ZERO_POINT = 16.57  #: K&S Eq. 8: I* = 10^(−0.4(m + 16.57)) fc [mag]
OPPOSITION_LIMIT_DEG = 7.0  #: K&S opposition surge applies for |α| < 7° [deg]

# Allen (1973) pp. 143–144, "Moon's phase law": m(α) − m(0) [mag] at phase angle α [deg].
# Same table in the 2nd ed. (1963).  Typed in from the published table; see
# tests/data/circular171_tables.py (ALLEN_PHASE_LAW) for the citation used by the tests.
_ALLEN_PHASE_DEG = np.array(
    [0.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0,
     100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0]
)
_ALLEN_DELTA_MAG = np.array(
    [0.00, 0.08, 0.23, 0.51, 0.79, 1.06, 1.35, 1.62, 1.91, 2.24, 2.63,
     3.04, 3.48, 3.93, 4.44, 5.07, 5.9, 7.5]
)


def _check_model(model):
    if model not in MOON_MODELS:
        raise InputError(f"unknown Moon magnitude model {model!r}; choose one of {list(MOON_MODELS)}")


def _phase_deg(phase_angle_deg):
    """|α| folded into [0°, 180°]; NaN stays NaN."""
    a = np.mod(np.abs(np.asarray(phase_angle_deg, dtype=np.float64)), 360.0)
    return np.where(a > 180.0, 360.0 - a, a)  # 190° -> 170°


def magnitude_to_lux(magnitude_v):
    """Illuminance of a point source of V magnitude m, normal to its direction [lux].

    K&S 1991 Eq. 8: I* = 10^(−0.4 (m + 16.57)) fc, times 10.7639 lux/fc; equivalently
    10^(−0.4 (m + 13.990)) lux (m = 0 ↔ 2.535e-6 lux).

    Parameters
    ----------
    magnitude_v : array_like — apparent V magnitude [mag]

    Returns
    -------
    ndarray — illuminance [lux]
    """
    m = np.asarray(magnitude_v, dtype=np.float64)
    return LUX_PER_FOOTCANDLE * 10.0 ** (-0.4 * (m + KS_FOOTCANDLE_ZERO_POINT))  # K&S Eq. 8


def lux_to_magnitude(illuminance_lux):
    """Inverse of :func:`magnitude_to_lux`: V magnitude of an illuminance [mag].

    Parameters
    ----------
    illuminance_lux : array_like — illuminance normal to the source [lux], > 0
    """
    e = np.asarray(illuminance_lux, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return -2.5 * np.log10(e / LUX_PER_FOOTCANDLE) - KS_FOOTCANDLE_ZERO_POINT


def moon_magnitude_v(phase_angle_deg, *, distance_km=None, model="krisciunas1991",
                     opposition_surge=False):
    """V magnitude of the Moon above the atmosphere vs phase angle [mag].

    Parameters
    ----------
    phase_angle_deg : array_like — phase angle α (Sun–Moon–Earth), 0 full, 180 new [deg];
        the sign is ignored.
    distance_km : array_like, optional — Earth–Moon distance d [km]; adds
        5·log10(d / 384 400 km).  Default: the mean distance.
    model : {"krisciunas1991", "allen1973"} — phase law (see module docstring).
    opposition_surge : bool — ``krisciunas1991`` only: brighten by the factor
        (1.35 − 0.05|α|) for |α| < 7° (K&S 1991).  Allen's table already contains the
        surge between 0° and 10°.

    Returns
    -------
    ndarray — V magnitude [mag], finite for every α in [0°, 180°].
    """
    _check_model(model)
    a = _phase_deg(phase_angle_deg)
    if model == "krisciunas1991":
        m = FULL_MOON_V_MAG + 0.026 * a + 4e-9 * a**4  # K&S Eq. 20 as a magnitude / Allen p. 144
        if opposition_surge:
            surge = np.where(a < OPPOSITION_LIMIT_DEG, 1.35 - 0.05 * a, 1.0)
            m = m - 2.5 * np.log10(surge)
    else:
        if opposition_surge:
            raise InputError("opposition_surge=True applies to model 'krisciunas1991' only; "
                             "Allen's table 'allen1973' already includes the surge")
        slope = (_ALLEN_DELTA_MAG[-1] - _ALLEN_DELTA_MAG[-2]) / (_ALLEN_PHASE_DEG[-1] - _ALLEN_PHASE_DEG[-2])
        dm = np.interp(a, _ALLEN_PHASE_DEG, _ALLEN_DELTA_MAG)
        dm = np.where(a > _ALLEN_PHASE_DEG[-1], _ALLEN_DELTA_MAG[-1] + slope * (a - _ALLEN_PHASE_DEG[-1]), dm)
        m = FULL_MOON_V_MAG + dm
    if distance_km is not None:
        d = np.asarray(distance_km, dtype=np.float64)
        if np.any(d <= 0):
            raise InputError(f"distance_km must be > 0 (the Earth–Moon distance in km), got {distance_km!r}")
        m = m + 5.0 * np.log10(d / MEAN_MOON_DISTANCE_KM)
    return m


def moon_toa_illuminance_lux(phase_angle_rad, distance_km=None, *, model="krisciunas1991",
                             opposition_surge=False):
    """The Moon's illuminance at the top of the atmosphere, normal to its direction [lux].

    :func:`moon_magnitude_v` converted with :func:`magnitude_to_lux` (K&S Eq. 8 and 20):
    0.313 lux at full Moon (0.42 lux with the opposition surge), 0.0285 lux at quarter, at
    the mean distance.  This is a direct (point-source) term: attenuate it with Eq. 15 and
    project with Eq. 20 like the paper's E_MT.

    Parameters
    ----------
    phase_angle_rad : array_like — phase angle φ of Eq. 6, 0 full, π new [rad]
    distance_km : array_like, optional — Earth–Moon distance τ_moon [km]; default mean
        distance 384 400 km.
    model : {"krisciunas1991", "allen1973"}
    opposition_surge : bool — see :func:`moon_magnitude_v`.

    Returns
    -------
    ndarray — illuminance normal to the Moon's direction, above the atmosphere [lux],
    finite and > 0 for every φ in [0, π].
    """
    phase_deg = np.degrees(np.asarray(phase_angle_rad, dtype=np.float64))
    m = moon_magnitude_v(phase_deg, distance_km=distance_km, model=model,
                         opposition_surge=opposition_surge)
    return magnitude_to_lux(m)
