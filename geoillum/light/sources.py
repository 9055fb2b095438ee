"""Light at the top of the atmosphere from the Sun, the Moon and the stars (Eq. 9–14).

Illuminance on a plane normal to the source's direction, just outside the atmosphere [lux].
The validated (beyond-paper) Moon models live in :mod:`geoillum.light.moonmag` and
:mod:`geoillum.light.usno`; :mod:`geoillum.chain` selects among them by name.

References
----------
[1] IES RP-21 / Pattini et al. 1996 (E_SC = 127 500 lux, Eq. 9–10).
[2] Jensen et al., "A Physically-Based Night Sky Model", SIGGRAPH 2001 (Eq. 11–12, C = 0.072).
"""
from __future__ import annotations

import numpy as np

from ..astro.moon import MOON_RADIUS_KM

SOLAR_ILLUMINANCE_CONSTANT_LUX = 127500.0  #: E_SC [lux]
ORBIT_ECCENTRICITY = 0.01672  #: ε of Eq. 9 [-]
MOON_ALBEDO = 0.072  #: C of Eq. 12 — the Moon's mean albedo (Jensen et al.), not Eq. 15's C [-]
SUN_ON_MOON_W_M2 = 1300.0  #: E_sm [W/m²]
FULL_EARTHSHINE_W_M2 = 0.19  #: full earthshine; Eq. 11 uses half of it, 0.095 [W/m²]
LUMENS_PER_WATT_555NM = 683.0  #: [lm/W]
STARS_GROUND_LUX = 0.00022  #: total starlight at the ground, clear sky (Eq. 14) [lux]
PHASE_CLAMP_RAD = 1e-4  #: φ is clamped to [1e-4, π − 1e-4] before F() (paper, MODEL-NOTES)


def sun_extraterrestrial_lux(day_of_year=None, *, model="eq9", distance_au=None):
    """Solar illuminance at the top of the atmosphere, normal to the rays [lux].

    ``"eq9"``: E_SC·(1 + ε cos(2π(N − 2)/365.2))² / (1 − ε²) (Eq. 9, N = day of year,
    MODEL-NOTES); ``"eq10"``: E_SC·(1 + 0.034 cos(2π(N − 2)/365.2)) (Eq. 10);
    ``"inverse_square"``: E_SC / τ² with τ from Eq. 1 [au] (beyond paper).

    Parameters
    ----------
    day_of_year : array_like — N, 1.0 at 00:00 UT on 1 January [d]
    distance_au : array_like — Sun–Earth distance τ (for ``inverse_square``) [au]
    """
    if model == "inverse_square":
        tau = np.asarray(distance_au, dtype=np.float64)
        return SOLAR_ILLUMINANCE_CONSTANT_LUX / (tau * tau)
    n = np.asarray(day_of_year, dtype=np.float64)
    c = np.cos(2.0 * np.pi * (n - 2.0) / 365.2)
    if model == "eq9":
        e = ORBIT_ECCENTRICITY
        return SOLAR_ILLUMINANCE_CONSTANT_LUX * (1.0 + e * c) ** 2 / (1.0 - e * e)  # Eq. 9
    if model == "eq10":
        return SOLAR_ILLUMINANCE_CONSTANT_LUX * (1.0 + 0.034 * c)  # Eq. 10
    raise ValueError(f"unknown sun.distance model {model!r}; choose 'eq9', 'eq10' or 'inverse_square'")


def lommel_seeliger_f(x_rad):
    """F(x) = 1 − sin(x/2)·tan(x/2)·ln(1/tan(x/4)) of Eq. 11–12, with x clamped to [1e-4, π − 1e-4]."""
    x = np.clip(np.asarray(x_rad, dtype=np.float64), PHASE_CLAMP_RAD, np.pi - PHASE_CLAMP_RAD)
    return 1.0 - np.sin(x / 2.0) * np.tan(x / 2.0) * np.log(1.0 / np.tan(x / 4.0))


def opposition_effect(phase_angle_rad):
    """O_ef = 1.27 − 0.045·(|φ_d| − 1) for φ_d ≤ 7°, else 1 (Eq. 13) [-]."""
    phi_d = np.abs(np.degrees(np.asarray(phase_angle_rad, dtype=np.float64)))
    return np.where(phi_d <= 7.0, 1.27 - 0.045 * (phi_d - 1.0), 1.0)


def moon_extraterrestrial_lux_undeger(phase_angle_rad, distance_km):
    """The paper's Moon at the top of the atmosphere, normal to the rays (Eq. 11–13) [lux].

    E_MT = 683·(2/3)·O_ef·C·(R_M/τ)²·(E_em + E_sm·F(φ)), E_em = 0.095·F(π − φ), C = 0.072.
    Known bias (MODEL-NOTES): about 1.1 lux at full Moon, 3–4× brighter than observed.

    Parameters
    ----------
    phase_angle_rad : array_like — φ, 0 at full Moon [rad]
    distance_km : array_like — Earth–Moon distance τ_moon [km]
    """
    phi = np.asarray(phase_angle_rad, dtype=np.float64)
    e_em = (FULL_EARTHSHINE_W_M2 / 2.0) * lommel_seeliger_f(np.pi - phi)  # Eq. 11, P_E = π − φ
    ratio = MOON_RADIUS_KM / np.asarray(distance_km, dtype=np.float64)
    return (LUMENS_PER_WATT_555NM * (2.0 / 3.0) * opposition_effect(phi) * MOON_ALBEDO * ratio * ratio
            * (e_em + SUN_ON_MOON_W_M2 * lommel_seeliger_f(phi)))  # Eq. 12


def stars_extraterrestrial_lux():
    """Starlight above the atmosphere, E_STT = 0.00022 / e^(−0.21) = 0.0002714 lux (Eq. 14)."""
    return STARS_GROUND_LUX / np.exp(-0.21)
