"""Beyond the paper: the natural night-sky background (starlight, airglow, zodiacal light).

The paper's stars (Eq. 14) are 0.22 mlx at the ground from a point at the zenith.  The real
moonless, cloudless natural sky is a *diffuse* source of roughly 0.5–2 mlx on a horizontal
surface (MODEL-NOTES), most of it airglow and zodiacal light, not stars.  Every model here
returns the illuminance on an unobstructed **horizontal** surface from the whole sky; for a
cell on terrain, multiply by its sky view factor (diffuse weighting, done by the caller).

Models (``model=``)
-------------------
``"duriscoe2016"`` (default)
    The U.S. National Park Service natural reference condition for a moonless night: 0.8 mlx
    horizontal illuminance from the whole natural sky (airglow, zodiacal light, integrated
    starlight and Milky Way) [1]_.
``"janiczek1987"``
    The constant night-sky term of USNO Circular 171's program, 0.0005 lux [2]_.
``"krisciunas1991"``
    A uniform-airglow sky integrated over the hemisphere: the dark-sky luminance at zenith
    angle Z is B(Z) = B_zen · 10^(−0.4 k (X − 1)) · X, X = (1 − 0.96 sin² Z)^(−1/2)
    (Krisciunas & Schaefer 1991, Eq. 1–3 [3]_: the van Rhijn-type brightening of a
    layer of airglow, dimmed by extinction k), and E_h = 2π ∫ B(Z) cos Z sin Z dZ.
    B_zen is given as a V surface brightness ``zenith_mag_arcsec2`` (default 22.0 mag/arcsec²,
    a natural dark sky) and converted with the same V zero point as
    :func:`geoillum.light.moonmag.magnitude_to_lux` (m = 0 ↔ 2.535e-6 lux per arcsec²,
    i.e. 22.0 mag/arcsec² = 1.71e-4 cd/m²).  With k = 0.172 (K&S's V-band value) this gives
    0.77 mlx, within 0.02 dex of [1]_.

References
----------
.. [1] D. M. Duriscoe, "Photometric indicators of visual night sky quality derived from
   all-sky brightness maps", J. Quant. Spectrosc. Radiat. Transfer 181, 33–45 (2016),
   doi:10.1016/j.jqsrt.2016.02.022 — natural reference horizontal illuminance 0.8 mlx.
.. [2] P. M. Janiczek and J. A. DeYoung, USNO Circular 171 (1987), FORTRAN program:
   total illuminance = Sun + Moon + 0.0005 lux.
.. [3] K. Krisciunas and B. E. Schaefer, PASP 103, 1033 (1991), Eq. 1–3.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from .moonmag import magnitude_to_lux

__all__ = ["NIGHT_SKY_MODELS", "night_background_horizontal_lux", "sky_luminance_cd_m2"]

NIGHT_SKY_MODELS = ("duriscoe2016", "janiczek1987", "krisciunas1991")  #: valid ``model=``
DURISCOE2016_HORIZONTAL_LUX = 0.8e-3  #: natural moonless reference, Duriscoe 2016 [lux]
JANICZEK1987_NIGHT_SKY_LUX = 0.0005  #: USNO Circular 171 night-sky constant [lux]
ARCSEC2_PER_SR = (180.0 * 3600.0 / np.pi) ** 2  #: 4.2545e10 [arcsec²/sr]
KS_V_EXTINCTION = 0.172  #: K&S 1991 V-band extinction at Mauna Kea [mag/air mass]
NATURAL_ZENITH_MAG_ARCSEC2 = 22.0  #: natural dark-sky V zenith brightness [mag/arcsec²]

# Gauss–Legendre nodes for the hemisphere integral, fixed once (64 nodes: exact to 1e-12
# for the smooth integrand).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_Z = (_GL_X + 1.0) * (np.pi / 4.0)  # zenith angle on [0, π/2] [rad]
_WZ = _GL_W * (np.pi / 4.0)


def sky_luminance_cd_m2(surface_brightness_mag_arcsec2):
    """Luminance of a sky of V surface brightness μ [cd/m²].

    L = E(μ) per arcsec² × arcsec²/sr, with E from :func:`geoillum.light.moonmag.magnitude_to_lux`:
    22.0 mag/arcsec² → 1.71e-4 cd/m² (the usual 10.8e4·10^(−0.4 μ)).

    Parameters
    ----------
    surface_brightness_mag_arcsec2 : array_like — μ [mag/arcsec²]
    """
    return magnitude_to_lux(surface_brightness_mag_arcsec2) * ARCSEC2_PER_SR


def night_background_horizontal_lux(*, model="duriscoe2016", zenith_mag_arcsec2=NATURAL_ZENITH_MAG_ARCSEC2,
                                    extinction_mag=KS_V_EXTINCTION):
    """Natural night-sky illuminance on a horizontal surface, moonless and cloudless [lux].

    A diffuse source: weight it with the sky view factor of each cell.

    Parameters
    ----------
    model : {"duriscoe2016", "janiczek1987", "krisciunas1991"} — see the module docstring.
    zenith_mag_arcsec2 : array_like — ``krisciunas1991`` only: dark-sky zenith V surface
        brightness [mag/arcsec²]
    extinction_mag : array_like — ``krisciunas1991`` only: extinction coefficient k
        [mag/air mass]

    Returns
    -------
    float or ndarray — horizontal illuminance [lux] (0.8e-3 for the default model)
    """
    if model == "duriscoe2016":
        return DURISCOE2016_HORIZONTAL_LUX
    if model == "janiczek1987":
        return JANICZEK1987_NIGHT_SKY_LUX
    if model != "krisciunas1991":
        raise InputError(f"unknown night-sky model {model!r}; choose one of {list(NIGHT_SKY_MODELS)}")
    mu = np.asarray(zenith_mag_arcsec2, dtype=np.float64)
    k = np.asarray(extinction_mag, dtype=np.float64)
    if np.any(~np.isfinite(k)) or np.any(k < 0):
        raise InputError(f"extinction_mag must be a finite number >= 0 [mag/air mass], got {extinction_mag!r}")
    b_zen = sky_luminance_cd_m2(mu)[..., None]
    x = 1.0 / np.sqrt(1.0 - 0.96 * np.sin(_Z) ** 2)  # K&S Eq. 3
    b = b_zen * 10.0 ** (-0.4 * k[..., None] * (x - 1.0)) * x  # K&S Eq. 2
    return 2.0 * np.pi * np.sum(b * np.cos(_Z) * np.sin(_Z) * _WZ, axis=-1)
