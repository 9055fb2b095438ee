"""Beyond the paper: the ground-illumination tables of the Explanatory Supplement to the
Astronomical Almanac, 3rd ed. (Urban & Seidelmann 2013) — the ``urban2013`` models of
:mod:`geoillum.light.usno` (its Sun's twilight and its Moon): the published piecewise cubics in
log10 lux, evaluated as printed (:func:`log_polynomial`) or with their rows joined smoothly
(:func:`joined_log_polynomial`).  Pure functions: no I/O."""
from __future__ import annotations

import numpy as np

# Ground-illumination polynomials: log10 E[lux] = L0 + L1 x + L2 x² + L3 x³, x = h / 90°, h the
# Sun's / Moon's altitude [deg].  Explanatory Supplement to the Astronomical Almanac, 3rd ed.
# (Urban & Seidelmann 2013), pp. 518 ff.; the same table is Vallado, Fundamentals of
# Astrodynamics and Applications (2022), Table 5-1, p. 317.  Rows: (low, high, L0, L1, L2, L3,
# stated max error [dex]).
SUN_LOG_POLYNOMIALS = (
    (20.0, 90.0, 3.74, 3.97, -4.07, 1.47, 0.02),
    (5.0, 20.0, 3.05, 13.28, -45.98, 64.33, 0.02),
    (-0.8, 5.0, 2.88, 22.26, -207.64, 1034.30, 0.02),
    (-5.0, -0.8, 2.88, 21.81, -258.11, -858.36, 0.02),
    (-12.0, -5.0, 2.70, 12.17, -431.69, -1899.83, 0.01),
    (-18.0, -12.0, 13.84, 262.72, 1447.42, 2797.93, 0.01),
)
MOON_LOG_POLYNOMIALS = (
    (20.0, 90.0, -1.95, 4.06, -4.24, 1.56, 0.02),
    (5.0, 20.0, -2.58, 12.58, -42.58, 59.06, 0.03),
    (-0.8, 5.0, -2.79, 24.27, -252.95, 1321.29, 0.03),
)
URBAN2013_REFERENCE_PARALLAX_DEG = 0.951  #: lunar horizontal parallax of the Moon table [deg]


def log_polynomial(rows, h_deg):
    """log10 E from the piecewise cubic rows; NaN outside every row (lower bound inclusive)."""
    x = h_deg / 90.0
    out = np.full(np.shape(h_deg), np.nan)
    for lo, hi, c0, c1, c2, c3, _err in rows:
        inside = (h_deg >= lo) & (h_deg <= hi) & np.isnan(out)
        out = np.where(inside, c0 + x * (c1 + x * (c2 + x * c3)), out)
    return out


def row_at(row, h_deg):
    c0, c1, c2, c3 = row[2:6]
    x = h_deg / 90.0
    return c0 + x * (c1 + x * (c2 + x * c3))


def smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def joined_log_polynomial(rows, h_deg, width_deg):
    """:func:`log_polynomial` with its rows joined: the published rows meet with steps of up to
    0.0043 dex (−12°); over the last ``width_deg`` below each boundary the lower row is shifted
    smoothly (a smoothstep, C¹) onto the upper row's value there."""
    out = log_polynomial(rows, h_deg)
    for upper, lower in zip(rows[:-1], rows[1:]):  # rows run from the zenith down: upper[0] == lower[1]
        node = upper[0]
        t = (h_deg - (node - width_deg)) / width_deg
        step = row_at(upper, node) - row_at(lower, node)
        out = np.where((t > 0.0) & (h_deg < node), out + step * smoothstep(t), out)
    return out


URBAN2013_TWILIGHT_END_DEG = -18.0  #: where the Supplement's Sun table ends: astronomical night [deg]
#: the table's own value there, 6.45e-4 lux: the moonless night sky (AMS Glossary: astronomical
#: twilight "decreases from ∼0.008 lux to ∼6 × 10⁻⁴ lux"), not light of the Sun [lux]
URBAN2013_NIGHT_LUX = float(10.0 ** row_at(SUN_LOG_POLYNOMIALS[-1], URBAN2013_TWILIGHT_END_DEG))
TWILIGHT_JOIN_DEG = 0.2  #: width over which the twilight's rows, and the day sky at 0°, are joined [deg]
