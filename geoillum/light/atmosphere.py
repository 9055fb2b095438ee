"""Through the atmosphere: extinction (Eq. 15), extinction coefficient (Table 1, Eq. 17),
optical air mass (Eq. 16, Eq. 18) and turbidity from visibility (Eq. 19).

References
----------
[1] F. Kasten, "A new table and approximation formula for the relative optical air mass",
    Arch. Meteorol. Geophys. Bioklimatol. B14 (1966) 206–223 (Eq. 18).
[2] F. Kasten and A. T. Young, "Revised optical air mass tables and approximation formula",
    Applied Optics 28 (1989) 4735–4738 (reference air mass, beyond paper).
[3] Preetham, Shirley and Smits, "A practical analytic model for daylight", SIGGRAPH 1999.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

#: Table 1: extinction coefficient C by sky condition [-]
SKY_EXTINCTION = {"clear": 0.21, "partly-cloudy": 0.80}
AIRMASS_BELOW_HORIZON = 500.0  #: Eq. 18, for altitudes ≤ −1° [-]


def extinction_coefficient_simple(sky):
    """Extinction coefficient C of the simple model (Table 1) [-].

    sky : str — the sky condition, one of Table 1's rows (``SKY_EXTINCTION``); no default: a
    scene always names it (``atmosphere.sky``)
    """
    try:
        return SKY_EXTINCTION[sky]
    except KeyError:
        raise InputError(f"atmosphere.sky: unknown sky {sky!r}; choose one of {sorted(SKY_EXTINCTION)}") from None


def turbidity_from_visibility(visibility_km):
    """Turbidity from the meteorological range vr (Eq. 19) [-], in [1.75, 267.81].

    to = 0.26·log10(vr + 0.5)/log10(4); tt = 2^(−2.3·ln to) for to > 0.03, else 2^(−2.3·ln 0.03);
    turbidity = max(tt, 1.75).

    Parameters
    ----------
    visibility_km : array_like — meteorological range vr, positive and finite [km]
    """
    vr = np.asarray(visibility_km, dtype=np.float64)
    if not np.all(np.isfinite(vr) & (vr > 0)):
        raise InputError(f"atmosphere.visibility_km: must be a positive finite number of km, got {visibility_km!r}")
    to = 0.26 * np.log10(vr + 0.5) / np.log10(4.0)
    tt = np.where(to > 0.03, 2.0 ** (-2.3 * np.log(np.maximum(to, 0.03))), 2.0 ** (-2.3 * np.log(0.03)))
    return np.maximum(tt, 1.75)


def extinction_coefficient_turbidity(turbidity):
    """Extinction coefficient at 555 nm from turbidity (Eq. 17) [-].

    C = (0.04608·T − 0.04586)·0.555^−1.3 + 0.008735·0.555^−4.08 + 0.02975.
    """
    t = np.asarray(turbidity, dtype=np.float64)
    c_aerosol = (0.04608 * t - 0.04586) * 0.555 ** -1.3
    c_rayleigh = 0.008735 * 0.555 ** -4.08
    c_ozone = 0.02975
    return c_aerosol + c_rayleigh + c_ozone


def airmass(altitude_deg, *, model="eq16", sin_altitude=None):
    """Relative optical air mass m [-] of a source at ``altitude_deg``.

    ``"eq16"``: m = 1/sin α (Eq. 16); ``+inf`` at or below the horizon (no light, never NaN).
    ``"kasten1966"``: m = 1/(sin α + 0.15·(α_deg + 3.885)^−1.253) for α_deg > −1, else 500
    (Eq. 18, MODEL-NOTES: the additive term is in degrees).
    ``"kastenyoung1989"``: m = 1/(sin α + 0.50572·(α_deg + 6.07995)^−1.6364) (reference),
    for α_deg > −1, else 500.

    Parameters
    ----------
    altitude_deg : array_like — (apparent) altitude of the source [deg]
    sin_altitude : array_like, optional — sin α when the caller has it (the up component of
        the unit vector toward the source): saves a sine per cell [-]
    """
    a = np.asarray(altitude_deg)
    if a.dtype != np.float32:
        a = a.astype(np.float64)
    s = np.sin(np.radians(a)) if sin_altitude is None else np.asarray(sin_altitude, dtype=a.dtype)
    if model == "eq16":
        return np.divide(1.0, s, out=np.full(np.shape(s), np.inf, dtype=s.dtype), where=s > 0)
    if model == "kasten1966":
        ok = a > -1.0
        ac = np.where(ok, a, 0.0)
        return np.where(ok, 1.0 / (s + 0.15 * (ac + 3.885) ** -1.253), AIRMASS_BELOW_HORIZON)
    if model == "kastenyoung1989":
        ok = a > -1.0
        ac = np.where(ok, a, 0.0)
        return np.where(ok, 1.0 / (s + 0.50572 * (ac + 6.07995) ** -1.6364), AIRMASS_BELOW_HORIZON)
    raise ValueError(f"unknown air-mass model {model!r}; choose 'eq16', 'kasten1966' or 'kastenyoung1989'")


def transmitted(extraterrestrial_lux, *, extinction_coefficient, airmass):
    """Direct normal illuminance at the ground, E_DN = E·exp(−C·m) (Eq. 15) [lux].

    An infinite air mass gives exactly 0.
    """
    m = np.asarray(airmass)
    t = np.exp(-extinction_coefficient * m)  # keeps float32 per-cell air masses float32
    e = np.asarray(extraterrestrial_lux, dtype=np.float64)
    return t * (float(e) if e.ndim == 0 else e)
