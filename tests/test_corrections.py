"""Every correction of MODEL-NOTES.md, each pinned by a test that fails on the literal misprint.

Pattern: the printed formula is written out inline (``literal_...``), it is shown to disagree
with a reference nobody here wrote (DE421 via the committed builder's file, ERFA, Meeus,
pvlib, the paper's sources), and geoillum's function is shown to agree with that reference.
"""
from __future__ import annotations

import pathlib

import erfa
import numpy as np
import pytest

from geoillum.light import atmosphere as atm
from geoillum.light import sources
from geoillum.astro.coordinates import ecliptic_to_equatorial, enu_to_altaz, equatorial_to_enu, gmst_deg
from geoillum.astro.ephemeris import compute_ephemeris
from geoillum.astro.moon import illuminated_fraction, moon_ecliptic, phase_angle
from geoillum.astro.sun import AU_KM, sun_ecliptic
from geoillum.astro.timescale import J2000, day_of_year, julian_centuries, julian_date

DEG = 1.0
DATA = pathlib.Path(__file__).resolve().parent / "data" / "de421_reference.npz"


@pytest.fixture(scope="module")
def ref():
    with np.load(DATA) as z:
        return {k: z[k] for k in z.files}


def sep_radec_deg(ra1_rad, dec1_rad, ra2_deg, dec2_deg):
    ra2, dec2 = np.radians(ra2_deg), np.radians(dec2_deg)
    c = np.sin(dec1_rad) * np.sin(dec2) + np.cos(dec1_rad) * np.cos(dec2) * np.cos(ra1_rad - ra2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def wrap180(x_deg):
    return (np.asarray(x_deg) + 180.0) % 360.0 - 180.0


# ------------------------------------------------------------------ Algorithm 1 (JD)
def literal_algorithm1(year, month, day, hour=0.0):
    """Algorithm 1 exactly as printed: integer() truncates, Gregorian from 1582-10-04."""
    if month < 3:  # lines 1-3
        year, month = year - 1, month + 12
    a = int(year / 100)  # line 4
    if year > 1582 or (year == 1582 and (month > 10 or (month == 10 and day >= 4))):  # line 5
        b = int(2 - a + a / 4)  # line 6: truncates the fraction (toward zero)
    else:
        b = 0
    days = day + hour / 24.0
    return int(365.25 * (year + 4716)) + int(30.6001 * (month + 1)) + days + b - 1524.5  # line 10


@pytest.mark.parametrize(("ymd", "meeus"), [((1957, 10, 4.81), 2436116.31), ((1987, 6, 19.5), 2446966.0),
                                            ((1900, 1, 1), 2415020.5), ((1988, 1, 27), 2447187.5)])
def test_algorithm1_floor_of_b(ymd, meeus):
    """MODEL-NOTES: B = 2 − A + floor(A/4); the printed integer(2 − a + a/4) is a day off."""
    y, m, d = ymd
    d1, d2 = erfa.cal2jd(y, m, int(d))
    assert d1 + d2 + (d - int(d)) == pytest.approx(meeus)  # ERFA agrees with Meeus
    assert abs(literal_algorithm1(y, m, d) - meeus) == pytest.approx(1.0)  # the misprint: one day off
    assert julian_date(y, m, d) == pytest.approx(meeus, abs=1e-9)


def test_algorithm1_calendar_switch():
    """MODEL-NOTES: Gregorian from 1582-10-15; the printed test puts 1582-10-04 in the Gregorian."""
    meeus_last_julian_day = 2299159.5  # 1582-10-04 (Julian) 0h; the next day is 1582-10-15 (Gregorian)
    assert literal_algorithm1(1582, 10, 4) != meeus_last_julian_day
    assert julian_date(1582, 10, 4) == meeus_last_julian_day
    assert julian_date(1582, 10, 15) == meeus_last_julian_day + 1.0
    d1, d2 = erfa.cal2jd(1582, 10, 15)
    assert julian_date(1582, 10, 15) == d1 + d2


# ------------------------------------------------------------------ Eq. 4 (RA, Dec)
def test_eq4_atan2(ref):
    """α = atan2(y′, x′), δ = atan2(z′, √(x′²+y′²)): against DE421's apparent RA/Dec of date."""
    jd = ref["jd_ut1"]
    t = julian_centuries(jd)
    lam, beta, _ = sun_ecliptic(jd)
    e = 0.409093 - 0.000227 * t  # Eq. 3
    x, y, z = np.cos(lam) * np.cos(beta), np.sin(lam) * np.cos(beta), np.sin(beta)  # Eq. 2
    xq, yq, zq = x, y * np.cos(e) - z * np.sin(e), y * np.sin(e) + z * np.cos(e)
    # literal (a): α as a plain arctangent of y′/x′ loses the quadrant
    ra_plain = np.mod(np.arctan(yq / xq), 2 * np.pi)
    # literal (b): δ as the angle from (x, y, 0) to (x′, y′, z′) (ecliptic vs equatorial numbers)
    cosang = (x * xq + y * yq) / (np.hypot(x, y) * np.sqrt(xq**2 + yq**2 + zq**2))
    dec_lit = np.sign(zq) * np.arccos(np.clip(cosang, -1, 1))
    ra, dec = ecliptic_to_equatorial(lam, beta, t)
    assert np.mean(sep_radec_deg(ra_plain, dec, ref["sun_ra_app_date"], ref["sun_dec_app_date"]) > 90) > 0.4
    assert np.max(np.abs(np.degrees(dec_lit) - ref["sun_dec_app_date"])) > 0.15 * DEG  # ~0.2°: 10× the budget
    assert np.max(sep_radec_deg(ra, dec, ref["sun_ra_app_date"], ref["sun_dec_app_date"])) <= 0.02 * DEG


# ------------------------------------------------------------------ Algorithm 3 (GMST)
def test_algorithm3_gmst_constant():
    """The printed layout drops 280.46061837° out of the line: without it GMST is 280° off."""
    rng = np.random.default_rng(1)
    jd = rng.uniform(julian_date(1900, 1, 1), julian_date(2100, 1, 1), 2000)
    t = (jd - J2000) / 36525.0
    literal = np.mod(360.98564736629 * (jd - 2451545) + 0.000387933 * t**2 - t**3 / 38710000, 360.0)
    ref = np.degrees(erfa.gmst82(2400000.5, jd - 2400000.5))
    assert np.min(np.abs(wrap180(literal - ref))) > 79.0 * DEG  # 280.46° ≡ −79.54°
    assert np.max(np.abs(wrap180(gmst_deg(jd) - ref))) <= 1e-5 * DEG


# ------------------------------------------------------------------ Algorithm 2 (azimuth)
def literal_algorithm2_azimuth(ra, dec, gmst_rad, lat_deg, lon_deg):
    """Algorithm 2, lines 3–19 as printed (ArcTan(as/ac), azimuth from south + π)."""
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    h = gmst_rad + lon - ra
    a = np.sin(lat) * np.sin(dec) + np.cos(lat) * np.cos(dec) * np.cos(h)
    zs = np.sin(np.arccos(a))
    ac = (np.sin(lat) * np.cos(dec) * np.cos(h) - np.cos(lat) * np.sin(dec)) / zs
    as_ = np.cos(dec) * np.sin(h) / zs
    at = np.arctan(as_ / ac)  # line 16: plain arctangent
    at = np.where(at < 0, 2 * np.pi + at, at)
    return np.mod(np.degrees(at + np.pi), 360.0)


def test_algorithm2_azimuth_atan2(ref):
    eph = compute_ephemeris(ref["jd_ut1"])
    args = (eph.sun_ra_rad, eph.sun_dec_rad, eph.gmst_rad, ref["lat"], ref["lon"])
    ok = (np.abs(ref["lat"]) < 80.0) & (np.abs(ref["sun_alt_app"]) < 80.0)  # azimuth well defined
    want = ref["sun_az_app"][ok]
    literal = literal_algorithm2_azimuth(*args)[ok]
    _, az = enu_to_altaz(equatorial_to_enu(*args))
    assert np.mean(np.abs(wrap180(literal - want)) > 90.0) > 0.3  # "half the sky in the wrong place"
    assert np.max(np.abs(wrap180(az[ok] - want))) <= 0.1 * DEG


# ------------------------------------------------------------------ Eq. 5 (Moon longitude rate)
def test_eq5_mean_longitude_rate(ref):
    """LU = 3.8104 + 8399.7091·T, not 9399.7091·T: with the misprint the Moon is anywhere."""
    jd = ref["jd_ut1"]
    t = julian_centuries(jd)
    lam, beta, _ = moon_ecliptic(jd)
    lam_literal = lam + (9399.7091 - 8399.7091) * t  # LU enters λ additively, nowhere else
    ra_l, dec_l = ecliptic_to_equatorial(lam_literal, beta, t)
    ra, dec = ecliptic_to_equatorial(lam, beta, t)
    assert np.median(sep_radec_deg(ra_l, dec_l, ref["moon_ra_app_date"], ref["moon_dec_app_date"])) > 30 * DEG
    assert np.percentile(sep_radec_deg(ra, dec, ref["moon_ra_app_date"], ref["moon_dec_app_date"]), 99) <= 0.17 * DEG


def test_eq5_distance_in_km(ref):
    """τ_moon = (au/23455)/(0.016593 + …) is in km (the bracket is sin of the horizontal parallax)."""
    _, _, dist = moon_ecliptic(ref["jd_ut1"])
    assert np.max(np.abs(dist / ref["moon_dist_geo_km"] - 1.0)) <= 0.005
    assert 356000 < dist.min() and dist.max() < 407000  # [km], the Moon's perigee/apogee range


# ------------------------------------------------------------------ Eq. 6 (phase angle)
def literal_eq6(sun_lon, sun_dist_au, moon_lon, moon_lat, moon_dist_km):
    """Eq. 6 as printed: plain ArcTan, and au·τ_moon with τ_moon already in km."""
    le = np.arccos(np.cos(moon_lat) * np.cos(sun_lon - moon_lon))
    r = AU_KM * sun_dist_au
    return np.arctan(r * np.sin(le) / (AU_KM * moon_dist_km - r * np.cos(le)))


def literal_eq6_km(sun_lon, sun_dist_au, moon_lon, moon_lat, moon_dist_km):
    """Eq. 6 with τ_moon in km but still a plain ArcTan."""
    le = np.arccos(np.cos(moon_lat) * np.cos(sun_lon - moon_lon))
    r = AU_KM * sun_dist_au
    return np.arctan(r * np.sin(le) / (moon_dist_km - r * np.cos(le)))


def test_eq6_atan2_and_km(ref):
    eph = compute_ephemeris(ref["jd_ut1"])
    args = (eph.sun_longitude_rad, eph.sun_distance_au, eph.moon_longitude_rad, eph.moon_latitude_rad,
            eph.moon_distance_km)
    want = ref["moon_fraction"]
    new = ref["moon_phase_deg"] > 150.0  # near new Moon (DE421)
    assert new.sum() > 50 and np.all(want[new] < 0.07)
    p_literal = illuminated_fraction(literal_eq6(*args))
    p_plain = illuminated_fraction(literal_eq6_km(*args))
    assert np.all(p_literal > 0.999)  # τ_moon·au: φ ≈ 0 always, every Moon is full
    assert np.all(p_plain[new] > 0.93)  # plain arctangent: a new Moon reports as full
    p = illuminated_fraction(phase_angle(*args))
    assert np.max(np.abs(p - want)) <= 0.002
    # MODEL-NOTES' Sun (0.017°) + Moon (0.17°) direction accuracy bounds the elongation, hence φ
    assert np.max(np.abs(np.degrees(phase_angle(*args)) - ref["moon_phase_deg"])) <= 0.19 * DEG


# ------------------------------------------------------------------ Eq. 9 (day of year)
def test_eq9_day_of_year_not_jd(ref):
    """cos(2π(N − 2)/365.2) with N the day of the year; with the astronomical JD the phase drifts.

    Reference: E_SC/r² with DE421's Sun–Earth distance r [au] (the physics Eq. 9 approximates).
    """
    jd = ref["jd_ut1"]
    want = sources.SOLAR_ILLUMINANCE_CONSTANT_LUX / ref["sun_dist_au"] ** 2
    eps = 0.01672
    literal = 127500.0 * (1 + eps * np.cos(2 * np.pi * (jd - 2) / 365.2)) ** 2 / (1 - eps**2)
    got = sources.sun_extraterrestrial_lux(day_of_year(jd), model="eq9")
    assert np.max(np.abs(literal / want - 1.0)) > 0.02  # 2.6 % over 1950–2050, phase set by JD mod 365.2
    assert np.max(np.abs(got / want - 1.0)) <= 0.003
    eq10 = sources.sun_extraterrestrial_lux(day_of_year(jd), model="eq10")
    assert np.max(np.abs(eq10 / want - 1.0)) <= 0.003


# ------------------------------------------------------------------ Eq. 12 (C) and Eq. 13 (O_ef)
def test_eq12_c_is_the_moon_albedo():
    """C of Eq. 12 is the Moon's albedo 0.072 (Jensen et al. 2001), not Eq. 15's C = 0.21."""
    phi, d = np.radians(1.0), 384400.0  # O_ef(1°) = 1.27 exactly
    f = 1 - np.sin(phi / 2) * np.tan(phi / 2) * np.log(1 / np.tan(phi / 4))
    fe = 1 - np.sin((np.pi - phi) / 2) * np.tan((np.pi - phi) / 2) * np.log(1 / np.tan((np.pi - phi) / 4))
    bracket = 0.095 * fe + 1300.0 * f
    with_c = lambda c: 683 * 2 / 3 * 1.27 * c * (1737.4 / d) ** 2 * bracket  # noqa: E731
    got = sources.moon_extraterrestrial_lux_undeger(phi, d)
    assert got == pytest.approx(with_c(0.072), rel=1e-12)
    assert got == pytest.approx(1.106, abs=0.002)  # MODEL-NOTES: "about 1.1 lux" at full Moon
    assert with_c(0.21) == pytest.approx(3.22, abs=0.01)  # the misreading: three times too bright


def test_eq13_opposition_effect_continuous_at_7_degrees():
    below, above = np.radians(7.0 - 1e-9), np.radians(7.0 + 1e-9)
    o = sources.opposition_effect(np.array([below, np.radians(7.0), above]))
    assert np.max(np.abs(o - 1.0)) <= 1e-9
    literal_no_minus_one = 1.27 - 0.045 * 7.0  # misreading "(φ_d − 1)" as φ_d: a 4.5 % jump at 7°
    assert abs(literal_no_minus_one - 1.0) > 0.04
    assert sources.opposition_effect(np.radians(1.0)) == pytest.approx(1.27)
    assert sources.opposition_effect(np.radians(90.0)) == 1.0


# ------------------------------------------------------------------ Eq. 14 (stars)
def test_eq14_starlight_above_the_atmosphere():
    assert sources.stars_extraterrestrial_lux() == pytest.approx(0.0002714, abs=5e-8)
    assert sources.stars_extraterrestrial_lux() == pytest.approx(0.00022 / 0.810584, rel=1e-6)
    literal_multiplied = 0.00022 * np.exp(-0.21)  # the inverse applied the wrong way
    assert abs(literal_multiplied - 0.0002714) > 5e-5
    # through the clear simple atmosphere at the zenith it gives back the 0.00022 lux of [14]
    ground = atm.transmitted(sources.stars_extraterrestrial_lux(), extinction_coefficient=0.21,
                             airmass=atm.airmass(90.0, model="eq16"))
    assert ground == pytest.approx(0.00022, rel=1e-12)


# ------------------------------------------------------------------ Eq. 16 and Eq. 18 (air mass)
def test_eq16_no_nan_at_or_below_horizon():
    m = atm.airmass(np.array([-10.0, 0.0, 1e-9, 90.0]), model="eq16")
    assert np.isinf(m[0]) and np.isinf(m[1]) and np.isfinite(m[2]) and m[3] == pytest.approx(1.0)
    e = atm.transmitted(np.full(4, 127500.0), extinction_coefficient=0.21, airmass=m)
    assert np.all(np.isfinite(e)) and e[0] == 0.0 and e[1] == 0.0


def test_eq18_kasten_additive_term_in_degrees():
    """Kasten (1966): m = 1/(sin α + 0.15·(α_deg + 3.885)^−1.253); pvlib's ``kasten1966`` is the reference."""
    from pvlib.atmosphere import get_relative_airmass

    alt = np.array([0.5, 2.0, 5.0, 10.0, 20.0, 45.0, 90.0])
    want = get_relative_airmass(90.0 - alt, model="kasten1966")
    a = np.radians(alt)
    literal = 1.0 / (np.cos(np.pi / 2 - a) + 0.15 * (3.885 + a) ** -1.253)  # α in radians as printed
    got = atm.airmass(alt, model="kasten1966")
    assert np.max(np.abs(got / want - 1.0)) <= 1e-9
    assert literal[alt == 10.0][0] / want[alt == 10.0][0] - 1.0 == pytest.approx(-0.10, abs=0.01)  # 10 % at 10°
    assert atm.airmass(-2.0, model="kasten1966") == 500.0  # α_deg ≤ −1°
    assert np.isfinite(atm.airmass(-0.999, model="kasten1966"))


# ------------------------------------------------------------------ Eq. 17 and Eq. 19 (turbidity)
def test_eq17_turbidity_185_gives_c_021():
    assert atm.extinction_coefficient_turbidity(1.85) == pytest.approx(0.21, abs=0.005)


def test_eq19_clip_values():
    lo = atm.turbidity_from_visibility(np.array([1e-9, 0.1, 0.6]))
    hi = atm.turbidity_from_visibility(np.array([1e3, 1e6, 1e300]))
    assert lo == pytest.approx(267.81, abs=0.005)  # 2^(−2.3·ln 0.03)
    assert 2.0 ** (-2.3 * np.log(0.03)) == pytest.approx(267.81, abs=0.005)
    assert np.all(hi == 1.75)
    literal_log10 = 2.0 ** (-2.3 * np.log10(0.03))  # "ln" misread as log10: 11.3, not 267.81
    assert abs(literal_log10 - 267.81) > 200
    # continuity at the to = 0.03 knee (vr ≈ 0.6733 km)
    vr_knee = 10 ** (0.03 * np.log10(4) / 0.26) - 0.5
    t = atm.turbidity_from_visibility(np.array([vr_knee * (1 - 1e-9), vr_knee * (1 + 1e-9)]))
    assert abs(t[0] - t[1]) <= 1e-5


@pytest.mark.parametrize("bad", [0.0, -5.0, np.nan, np.inf])
def test_eq19_rejects_bad_visibility(bad):
    with pytest.raises(ValueError, match="visibility_km"):
        atm.turbidity_from_visibility(bad)
