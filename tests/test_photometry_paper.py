"""The paper model's photometry against values worked out by hand from the paper (Eq. 9–21).

Each expected value is written as the literal arithmetic of the paper, with the constants
the paper prints (MODEL-NOTES fixes which reading), so the test reads like the hand
computation it is.  End-to-end cases go through :func:`geoillum.pipeline.point.illuminate_point`.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.light import atmosphere as atm
from geoillum.light import sources, surface
from geoillum.pipeline.point import illuminate_point
from geoillum.astro.timescale import day_of_year, julian_date

LUX = 1.0
REL = 1e-9  # the same arithmetic in another order: float noise only


def eq9_factor(n):
    """(1 + ε cos(2π(N − 2)/365.2))² / (1 − ε²), ε = 0.01672 (Eq. 9)."""
    return (1 + 0.01672 * math.cos(2 * math.pi * (n - 2) / 365.2)) ** 2 / (1 - 0.01672**2)


def f_lommel(x):
    """F(x) = 1 − sin(x/2)·tan(x/2)·ln(1/tan(x/4)) (Eq. 11–12), clamped to [1e-4, π − 1e-4]."""
    x = min(max(x, 1e-4), math.pi - 1e-4)
    return 1 - math.sin(x / 2) * math.tan(x / 2) * math.log(1 / math.tan(x / 4))


def test_full_moon_at_384400_km_above_the_atmosphere():
    # φ = 1°: O_ef = 1.27 − 0.045·(1 − 1) = 1.27 (Eq. 13)
    # F(1°) = 1 − sin(0.5°)·tan(0.5°)·ln(1/tan(0.25°)) = 1 − 7.6e-5·5.44 = 0.999586
    # E_em = 0.095·F(179°) ≈ 0.095·2e-5 W/m² (the Earth seen from a full Moon is new)
    # E_MT = 683·(2/3)·1.27·0.072·(1737.4/384400)²·(E_em + 1300·0.999586)
    #      = 455.33·1.27·0.072·2.04286e-5·1299.46 = 1.1053 lux
    phi = math.radians(1.0)
    hand = (683 * (2 / 3) * 1.27 * 0.072 * (1737.4 / 384400) ** 2
            * (0.095 * f_lommel(math.pi - phi) + 1300 * f_lommel(phi)))
    assert hand == pytest.approx(1.106, abs=0.001)
    assert sources.moon_extraterrestrial_lux_undeger(phi, 384400.0) == pytest.approx(hand, rel=REL)


def test_exactly_full_moon_uses_the_clamp_and_eq13_extrapolated():
    # φ = 0: the clamp to [1e-4, π − 1e-4] applies to F() only (paper §4.2, MODEL-NOTES);
    # Eq. 13 is evaluated at φ_d = 0: O_ef = 1.27 − 0.045·(0 − 1) = 1.315,
    # so E_MT = 1.1053·1.315/1.27 ≈ 1.145 lux (MODEL-NOTES: "about 1.1 lux")
    o_ef = 1.27 - 0.045 * (0.0 - 1)
    hand = 683 * (2 / 3) * o_ef * 0.072 * (1737.4 / 384400) ** 2 * (0.095 * f_lommel(math.pi) + 1300 * f_lommel(1e-4))
    got = sources.moon_extraterrestrial_lux_undeger(0.0, 384400.0)
    assert hand == pytest.approx(1.145, abs=0.001)
    assert got == pytest.approx(hand, rel=REL)


def test_quarter_moon_above_the_atmosphere():
    # φ = 90°: F(90°) = 1 − sin 45°·tan 45°·ln(1/tan 22.5°) = 1 − 0.70711·0.88137 = 0.37677
    # E_MT = 455.33·1·0.072·2.04286e-5·(0.095·0.37677 + 1300·0.37677) = 0.3281 lux (MODEL-NOTES: 0.33)
    hand = 683 * (2 / 3) * 1.0 * 0.072 * (1737.4 / 384400) ** 2 * (0.095 * 0.376775 + 1300 * 0.376775)
    assert hand == pytest.approx(0.328, abs=0.001)
    assert sources.moon_extraterrestrial_lux_undeger(math.pi / 2, 384400.0) == pytest.approx(hand, rel=1e-5)


def test_new_moon_is_earthshine_only():
    # φ → π − 1e-4: F(φ) ≈ 1.7e-9, so E_MT ≈ 455.33·1.27..·0.072·2.04e-5·0.095·F(1e-4) ≈ 6.4e-5 lux
    got = sources.moon_extraterrestrial_lux_undeger(math.pi, 384400.0)
    hand = 683 * (2 / 3) * 1.0 * 0.072 * (1737.4 / 384400) ** 2 * (0.095 * f_lommel(1e-4) + 1300 * f_lommel(math.pi))
    assert got == pytest.approx(hand, rel=1e-9)
    assert 5e-5 < got < 8e-5


def test_sun_at_30_degrees_clear_simple():
    # Eq. 9 on 2026-06-21 00:00 UT: N = 172.0, f = (1 + 0.01672·cos(2π·170/365.2))² / (1 − 0.01672²)
    # Eq. 16: m = 1/sin 30° = 2;  Eq. 15: E_DN = 127500·f·exp(−0.21·2);  Eq. 20: E_h = E_DN·sin 30°
    n = 172.0
    assert day_of_year(julian_date(2026, 6, 21)) == n
    f = eq9_factor(n)
    e_dn = 127500 * f * math.exp(-0.21 * 2)
    assert e_dn == pytest.approx(81_083.0, abs=1.0)  # f = 0.96791 in late June (near aphelion)
    e_toa = sources.sun_extraterrestrial_lux(n, model="eq9")
    got = atm.transmitted(e_toa, extinction_coefficient=atm.extinction_coefficient_simple("clear"),
                          airmass=atm.airmass(30.0, model="eq16"))
    assert got == pytest.approx(e_dn, rel=REL)
    assert surface.lambert_lux(got, math.sin(math.radians(30.0))) == pytest.approx(e_dn / 2, rel=REL)


def test_sun_end_to_end_clear_simple():
    """illuminate_point agrees with the hand chain at its own altitude and day of year."""
    ds = illuminate_point("2026-06-21T10:00:00Z", 48.0, 11.0)
    alt = float(ds["sun.altitude_deg"][0])
    assert 40 < alt < 70
    n = 172 + 10 / 24  # day of year of 2026-06-21 10:00 UT
    e_st = 127500 * eq9_factor(n)  # Eq. 9
    e_dn = e_st * math.exp(-0.21 / math.sin(math.radians(alt)))  # Eq. 15, 16
    assert float(ds["sun.extraterrestrial_lux"][0]) == pytest.approx(e_st, rel=REL)
    assert float(ds["sun.normal_lux"][0]) == pytest.approx(e_dn, rel=REL)
    assert float(ds["sun.horizontal_lux"][0]) == pytest.approx(e_dn * math.sin(math.radians(alt)), rel=1e-7)
    total = float(ds["sun.horizontal_lux"][0] + ds["moon.horizontal_lux"][0] + ds["stars.horizontal_lux"][0])
    assert float(ds["total_horizontal_lux"][0]) == pytest.approx(total, rel=1e-12)


def test_partly_cloudy_uses_c_080():
    ds = illuminate_point("2026-06-21T10:00:00Z", 48.0, 11.0, options={"atmosphere.sky": "partly-cloudy"})
    alt = float(ds["sun.altitude_deg"][0])
    e_dn = 127500 * eq9_factor(172 + 10 / 24) * math.exp(-0.80 / math.sin(math.radians(alt)))  # Table 1
    assert float(ds["sun.normal_lux"][0]) == pytest.approx(e_dn, rel=REL)


def test_turbidity_at_20_km_visibility():
    # Eq. 19: to = 0.26·log10(20.5)/log10(4) = 0.26·1.311754/0.602060 = 0.566482
    #         tt = 2^(−2.3·ln 0.566482) = 2^(1.307141) = 2.47446  (> 1.75: no clip)
    # Eq. 17: C = (0.04608·2.47446 − 0.04586)·0.555^−1.3 + 0.008735·0.555^−4.08 + 0.02975
    #           = 0.0681631·2.149904 + 0.008735·11.048025 + 0.02975 = 0.146544 + 0.096505 + 0.02975 = 0.272799
    to = 0.26 * math.log10(20.5) / math.log10(4)
    tt = 2 ** (-2.3 * math.log(to))
    assert tt == pytest.approx(2.47446, abs=1e-5)
    c = (0.04608 * tt - 0.04586) * 0.555**-1.3 + 0.008735 * 0.555**-4.08 + 0.02975
    assert c == pytest.approx(0.272799, abs=1e-6)
    assert atm.turbidity_from_visibility(20.0) == pytest.approx(tt, rel=REL)
    assert atm.extinction_coefficient_turbidity(atm.turbidity_from_visibility(20.0)) == pytest.approx(c, rel=REL)
    # Sun at 30° through it, Kasten air mass (Eq. 18, degrees): m = 1/(0.5 + 0.15·33.885^−1.253) = 1.99276
    m = 1 / (math.sin(math.radians(30)) + 0.15 * (30 + 3.885) ** -1.253)
    assert m == pytest.approx(1.99276, abs=1e-5)
    got = atm.transmitted(127500.0, extinction_coefficient=c, airmass=atm.airmass(30.0, model="kasten1966"))
    assert got == pytest.approx(127500 * math.exp(-c * m), rel=REL)
    assert got == pytest.approx(74031.7, abs=0.5)


def test_turbidity_end_to_end():
    ds = illuminate_point("2026-06-21T10:00:00Z", 48.0, 11.0,
                          options={"atmosphere.model": "turbidity", "atmosphere.visibility_km": 20.0})
    alt = float(ds["sun.altitude_deg"][0])
    m = 1 / (math.sin(math.radians(alt)) + 0.15 * (alt + 3.885) ** -1.253)  # Eq. 18
    e_dn = 127500 * eq9_factor(172 + 10 / 24) * math.exp(-0.272799 * m)
    assert float(ds["sun.normal_lux"][0]) == pytest.approx(e_dn, rel=1e-6)


def test_stars_at_the_ground():
    # Eq. 14: E_STT = 0.00022/0.810584 = 0.0002714 lux; at the zenith through the clear simple
    # atmosphere: 0.0002714·exp(−0.21·1) = 0.00022 lux on a horizontal plane
    ds = illuminate_point(["2026-06-21T00:00:00Z", "2026-06-21T12:00:00Z"], 0.0, 0.0)
    assert np.allclose(ds["stars.extraterrestrial_lux"], 0.00022 / 0.810584, rtol=1e-6)
    assert np.allclose(ds["stars.normal_lux"], 0.00022, rtol=1e-12)
    assert np.allclose(ds["stars.horizontal_lux"], 0.00022, rtol=1e-12)


def test_moon_end_to_end():
    """A moonlit night: the chain equals Eq. 12–16 applied by hand to its own φ and distance."""
    ds = illuminate_point("2026-01-01T00:00:00Z", 45.0, 0.0)
    alt = float(ds["moon.altitude_deg"][0])
    phi = math.radians(float(ds["moon.phase_angle_deg"][0]))
    d = float(ds["moon.distance_km"][0])
    assert alt > 30 and float(ds["sun.altitude_deg"][0]) < -18
    o_ef = 1.27 - 0.045 * (math.degrees(phi) - 1) if math.degrees(phi) <= 7 else 1.0
    e_mt = 683 * (2 / 3) * o_ef * 0.072 * (1737.4 / d) ** 2 * (0.095 * f_lommel(math.pi - phi) + 1300 * f_lommel(phi))
    e_dn = e_mt * math.exp(-0.21 / math.sin(math.radians(alt)))
    assert float(ds["moon.extraterrestrial_lux"][0]) == pytest.approx(e_mt, rel=REL)
    assert float(ds["moon.normal_lux"][0]) == pytest.approx(e_dn, rel=REL)
    assert float(ds["moon.illuminated_fraction"][0]) == pytest.approx((1 + math.cos(phi)) / 2, rel=1e-12)  # Eq. 7
    assert float(ds["sun.horizontal_lux"][0]) == 0.0


def test_lambert_and_luminance():
    # Eq. 20: E_DV = E_DN·max(cos θ, 0); Eq. 21: R = E_DV·K/π [cd/m²]
    n = np.array([0.0, math.sin(math.radians(20)), math.cos(math.radians(20))])  # slope 20°, facing north
    s = np.array([0.0, math.cos(math.radians(40)), math.sin(math.radians(40))])  # source 40° up, in the north
    cos_t = surface.cos_incidence(n, s)
    assert cos_t == pytest.approx(math.cos(math.radians(30)), rel=1e-12)  # 90 − 40 − 20 = 30° off the normal
    assert surface.lambert_lux(1000.0, cos_t) == pytest.approx(1000 * math.cos(math.radians(30)), rel=1e-12)
    assert surface.lambert_lux(1000.0, -0.3) == 0.0
    assert surface.luminance_cd_m2(1000.0, k_norm=0.5) == pytest.approx(1000 * 0.5 / math.pi, rel=1e-12)


def test_eq10_approximation():
    # Eq. 10: E_ST = 127500·(1 + 0.034·cos(2π(N − 2)/365.2)); on N = 2 (perihelion): 131835 lux
    assert sources.sun_extraterrestrial_lux(2.0, model="eq10") == pytest.approx(127500 * 1.034, rel=REL)
    eq9_at_perihelion = 127500 * 1.01672**2 / (1 - 0.01672**2)
    assert sources.sun_extraterrestrial_lux(2.0, model="eq9") == pytest.approx(eq9_at_perihelion, rel=REL)
    assert 127500 * 1.034 == pytest.approx(131835.0 * LUX, abs=1)


def _isotropic_sky_on_a_plane(slope_deg, n=720):
    """Illuminance on a plane of a given slope under a sky of radiance 1/π [lux per horizontal lux],
    by quadrature over the sky: ∫ max(n·ω, 0) dΩ over the directions above the horizon."""
    alt = (np.arange(n) + 0.5) * (0.5 * math.pi / n)
    az = (np.arange(4 * n) + 0.5) * (2.0 * math.pi / (4 * n))
    a, z = np.meshgrid(alt, az, indexing="ij")
    w = np.stack([np.cos(a) * np.sin(z), np.cos(a) * np.cos(z), np.sin(a)])  # east, north, up
    s = math.radians(slope_deg)
    normal = np.array([0.0, math.sin(s), math.cos(s)])
    cos_t = np.maximum(np.tensordot(normal, w, axes=1), 0.0)
    d_omega = np.cos(a) * (0.5 * math.pi / n) * (2.0 * math.pi / (4 * n))
    return float(np.sum(cos_t * d_omega) / math.pi)


@pytest.mark.parametrize("slope_deg", [0.0, 30.0, 60.0, 89.0])
def test_diffuse_sky_on_a_tilted_cell_against_a_quadrature_of_the_sky(slope_deg):
    """An isotropic sky on a tilted plane, without a sky-view factor, against the integral of
    its radiance over the part of the sky the plane faces; with one, E_h·V; flat: E_h."""
    up = math.cos(math.radians(slope_deg))
    want = 1000.0 * _isotropic_sky_on_a_plane(slope_deg)
    assert surface.diffuse_on_tilt_lux(1000.0, normal_up=up) == pytest.approx(want, rel=2e-4)
    assert surface.diffuse_on_tilt_lux(1000.0, normal_up=up, sky_view=0.25) == pytest.approx(250.0, rel=1e-12)
    assert surface.diffuse_on_tilt_lux(1000.0) == 1000.0


def test_a_white_lambertian_surface_has_luminance_e_over_pi():
    """Eq. 21 with K_norm = 1 by default: a perfect diffuse reflector, L = E/π [cd/m²]."""
    assert surface.luminance_cd_m2(1000.0) == pytest.approx(1000.0 / math.pi, rel=1e-12)
