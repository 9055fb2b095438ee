"""Beyond-paper photometric models against their published sources.

geoillum.light.moonmag (Allen / Krisciunas & Schaefer Moon), geoillum.light.usno (USNO Circular 171 and
the Explanatory Supplement tables), geoillum.light.nightsky (natural night background).  The
reference values are typed in from the publications in tests/data/circular171_tables.py.
Tolerances are in dex (log10 units): 0.01 dex = 2.3 %.
"""
from __future__ import annotations

import importlib.util
import math
import pathlib

import numpy as np
import pytest

from geoillum.light import moonmag, nightsky, usno
from geoillum.errors import InputError

_spec = importlib.util.spec_from_file_location(
    "circular171_tables", pathlib.Path(__file__).parent / "data" / "circular171_tables.py")
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)

DEX = 1.0  # tolerances are written as `0.01 * DEX`
ALTITUDES = np.linspace(-90.0, 90.0, 18001)  # 0.01° steps
PHASES = np.array([0.0, 1e-9, 1.0, 6.999, 7.0, 7.001, 45.0, 90.0, 135.0, 179.999, 180.0])


def dex(a, b):
    return np.abs(np.log10(np.asarray(a, dtype=float) / np.asarray(b, dtype=float)))


# ----------------------------------------------------------------------------- moonmag
def test_allen1973_reproduces_allen_phase_table():
    a, dm = np.array(ref.ALLEN_PHASE_LAW_DEG_DMAG).T
    m = moonmag.moon_magnitude_v(a, model="allen1973")
    expected = ref.ALLEN_FULL_MOON_V_MAG + dm
    assert np.max(np.abs(0.4 * (m - expected))) <= 0.01 * DEX
    # between the nodes: monotone, inside the neighbouring values
    mid = moonmag.moon_magnitude_v((a[1:] + a[:-1]) / 2, model="allen1973")
    assert np.all(mid > expected[:-1]) and np.all(mid < expected[1:])


def test_krisciunas1991_fit_against_allen_table():
    """K&S's formula is a fit to Allen's table: ≤ 0.021 dex out to 120° and at 150°;
    the documented residuals at 130°, 140° (too faint) and 160° (too bright) are checked."""
    a, dm = np.array(ref.ALLEN_PHASE_LAW_DEG_DMAG).T
    e_fit = moonmag.moon_toa_illuminance_lux(np.radians(a), model="krisciunas1991")
    e_tab = moonmag.magnitude_to_lux(ref.ALLEN_FULL_MOON_V_MAG + dm)
    resid = np.log10(e_fit / e_tab)
    good = (a <= 120) | (a == 150)
    assert np.max(np.abs(resid[good])) <= 0.021 * DEX
    documented = {130: -0.033, 140: -0.043, 160: +0.287}
    for angle, value in documented.items():
        assert abs(resid[a == angle][0] - value) <= 0.005 * DEX, (angle, resid[a == angle])


def test_ks_eq8_and_eq20_literal():
    a = np.array([0.0, 10.0, 45.0, 90.0, 135.0, 180.0])
    fc = 10 ** (-0.4 * (ref.KS1991_EQ20_CONSTANT + 0.026 * a + 4e-9 * a**4))  # K&S Eq. 20
    lux = moonmag.moon_toa_illuminance_lux(np.radians(a))
    assert np.max(dex(lux, fc * ref.LUX_PER_FOOTCANDLE)) <= 1e-6 * DEX
    m = np.array([-12.73, 0.0, 5.0])
    assert np.max(dex(moonmag.magnitude_to_lux(m),
                      ref.LUX_PER_FOOTCANDLE * 10 ** (-0.4 * (m + ref.KS1991_EQ8_FC_ZERO_POINT)))) <= 1e-9
    assert dex(moonmag.magnitude_to_lux(0.0), ref.V_ZERO_MAG_LUX) <= 0.002 * DEX
    assert np.allclose(moonmag.lux_to_magnitude(moonmag.magnitude_to_lux(m)), m, atol=1e-12)


#: Allen's magnitudes are printed to 0.01 mag: ±0.005 mag = ±0.002 dex is their own rounding
ALLEN_ROUNDING_DEX = 0.4 * 0.005 * DEX


def test_full_and_quarter_moon_above_atmosphere():
    a, dm = np.array(ref.ALLEN_PHASE_LAW_DEG_DMAG).T
    allen_lux = ref.LUX_PER_FOOTCANDLE * 10 ** (-0.4 * (ref.ALLEN_FULL_MOON_V_MAG + dm + ref.KS1991_EQ8_FC_ZERO_POINT))
    lo, hi = ref.OBSERVED_FULL_MOON_RANGE_LUX
    for model in moonmag.MOON_MODELS:
        full = moonmag.moon_toa_illuminance_lux(0.0, model=model)
        quarter = moonmag.moon_toa_illuminance_lux(np.pi / 2, model=model)
        assert lo <= full <= hi, model
        # V(0) = −12.73 (Allen p. 144) through K&S Eq. 8, to the rounding of the printed magnitude
        assert dex(full, allen_lux[a == 0][0]) <= ALLEN_ROUNDING_DEX, model
        # MODEL-NOTES "about 0.31 lux": two digits, so within half a unit of the last one
        assert abs(full - 0.31) <= 0.005, (model, full)
        # "≈ 0.03 lux" has one significant digit (0.025–0.035): it cannot say more than this;
        # Allen's table at 90° (2.63 mag below full) can: the interpolating model to its
        # rounding, K&S's fit within its documented residual out to 120° (≤ 0.021 dex, above)
        assert abs(quarter - ref.OBSERVED_QUARTER_MOON_LUX) <= 0.005, model
        tol = ALLEN_ROUNDING_DEX if model == "allen1973" else 0.021 * DEX
        assert dex(quarter, allen_lux[a == 90][0]) <= tol, (model, quarter)


def test_opposition_surge_and_distance():
    a = np.array([0.0, 3.0, 6.999, 7.0, 7.001, 20.0])
    plain = moonmag.moon_toa_illuminance_lux(np.radians(a))
    surged = moonmag.moon_toa_illuminance_lux(np.radians(a), opposition_surge=True)
    np.testing.assert_allclose(surged / plain, [1.35, 1.20, 1.00005, 1.0, 1.0, 1.0], rtol=1e-9)
    with pytest.raises(InputError, match="opposition_surge"):
        moonmag.moon_magnitude_v(0.0, model="allen1973", opposition_surge=True)
    near = moonmag.moon_toa_illuminance_lux(0.0, moonmag.MEAN_MOON_DISTANCE_KM / 2)
    assert near / moonmag.moon_toa_illuminance_lux(0.0) == pytest.approx(4.0, rel=1e-12)
    with pytest.raises(InputError, match="distance_km"):
        moonmag.moon_toa_illuminance_lux(0.0, -1.0)
    with pytest.raises(InputError, match="krisciunas1991"):
        moonmag.moon_toa_illuminance_lux(0.0, model="allen")


# ----------------------------------------------------------------------------- usno
def _circular171_sun_altitude_deg(year, month, day, ut_hours, east_lon_deg, lat_deg):
    """The Circular's own low-precision Sun (its SUN and ALTAZ subroutines, p. 21–22), so
    that Table A can be reproduced end to end.  Geometric altitude [deg]."""
    j = (367 * year - int(7 * (year + int((month + 9) / 12)) / 4) + int(275 * month / 9)
         + day - 730531)
    e = ut_hours / 24.0
    d = j - 0.5 + e
    t = math.fmod(280.46 + 0.98565 * d, 360.0) % 360.0  # mean longitude
    g = math.radians(357.5 + 0.98560 * d)  # mean anomaly
    ls = math.radians(t + 1.91 * math.sin(g))  # ecliptic longitude
    ra = math.degrees(math.atan2(0.91775 * math.sin(ls), math.cos(ls)))  # cos ε = 0.91775
    sin_dec = 0.39715 * math.sin(ls)  # sin ε = 0.39715
    hour_angle = math.radians(t - 180.0 + 360.0 * e + east_lon_deg - ra)
    lat = math.radians(lat_deg)
    cos_dec = math.sqrt(1.0 - sin_dec**2)
    return math.degrees(math.asin(sin_dec * math.sin(lat) + cos_dec * math.cos(lat) * math.cos(hour_angle)))


@pytest.mark.parametrize("row", ref.CIRCULAR171_TABLE_A, ids=["1986-12-18", "1988-08-13"])
def test_circular171_table_a(row):
    y, mo, d, ut, lon, lat, sun_alt, _az, sun_lux, moon_alt, moon_lux, _frac, total = row
    h_geo = _circular171_sun_altitude_deg(y, mo, d, ut, lon, lat)
    h_app = usno.apparent_altitude_deg(h_geo, body="sun")
    assert abs(h_app - sun_alt) <= 0.5  # the Table prints whole degrees
    e = usno.sun_horizontal_lux(h_app)
    assert dex(e, sun_lux) <= 0.01 * DEX
    assert abs(e - sun_lux) <= 0.5  # in fact to the printed digit
    assert abs(e + usno.NIGHT_SKY_LUX - total) <= 0.5


def circular171_literal_air_mass(h):
    """ATMOS's relative path length M, as printed."""
    u = np.sin(np.radians(h))
    x = 753.66156
    s = np.arcsin(x * np.cos(np.radians(h)) / (x + 1.0))
    return x * (np.cos(s) - u) + np.cos(s)


def _atmos_literal(h):
    """ATMOS exactly as printed (both terms, direct term not clipped)."""
    u = np.sin(np.radians(h))
    m = circular171_literal_air_mass(h)
    return np.exp(-0.21 * m) * u + 0.0289 * np.exp(-0.042 * m) * (1.0 + (h + 90.0) * u / 57.29577951)


def test_direct_sky_split_adds_up_to_the_circular_total():
    h = ALTITUDES
    sin_h = np.maximum(np.sin(np.radians(h)), 0.0)
    for direct, sky, total, extra in [
        (usno.sun_direct_normal_lux, usno.sun_sky_horizontal_lux, usno.sun_horizontal_lux, ()),
        (usno.moon_direct_normal_lux, usno.moon_sky_horizontal_lux, usno.moon_horizontal_lux, (30.0,)),
    ]:
        d, s, t = direct(h, *extra), sky(h, *extra), total(h, *extra)
        np.testing.assert_allclose(d * sin_h + s, t, rtol=1e-13, atol=0)
        assert np.all(d[h <= 0] == 0) and np.all(s > 0)
    # the clip of the negative direct term below the horizon changes the Circular's total < 0.02 %
    lit = 133775.0 * _atmos_literal(h)
    ok = lit > 1e-200
    assert np.max(dex(usno.sun_horizontal_lux(h[ok]), lit[ok])) <= 1e-4 * DEX
    # Moon: the same ATMOS times the Circular's phase function
    assert dex(usno.moon_horizontal_lux(90.0, 0.0),
               0.418 * 1.0001 / (1 - 0.005 * -1 - 0.03) * _atmos_literal(90.0)) <= 1e-4 * DEX


def test_twilight_against_ams_glossary():
    """AMS Glossary values vs the Sun's unrefracted altitude.  urban2013 matches all four;
    the Circular matches sunset and −6°, and is documented too dark below −10°.

    The AMS gives ranges ("∼585–410 lux", "∼3.5–2 lux": up to ±27 % about their middle), which
    is its own stated precision, so lo ≤ E ≤ hi is as tight as it allows.  The two formulas
    the chain evaluates (``twilight_sky_lux``) are pinned to their published form below."""
    h = np.arange(-12.0, 0.001, 0.25)
    want = np.array([_urban2013_reference(ref.URBAN2013_SUN, v) for v in h])
    # the Supplement's coefficients evaluated here: the same published numbers, so float rounding only.
    # The twilight term is the table less its own night sky at −18° (the table is a total), and it
    # is joined over the last 0.2° below each row boundary and below 0° (tests/test_continuity.py)
    joins = [(b - usno.TWILIGHT_JOIN_DEG, b) for b in (-12.0, -5.0, -0.8)] + [(-usno.TWILIGHT_JOIN_DEG, 0.001)]
    free = np.array([not any(a < v < b for a, b in joins) for v in h])
    got = usno.twilight_sky_lux(h, model="urban2013") + usno.URBAN2013_NIGHT_LUX
    assert np.max(np.abs(np.log10(got[free]) - want[free])) <= 1e-9 * DEX
    assert usno.URBAN2013_NIGHT_LUX == pytest.approx(10 ** _urban2013_reference(ref.URBAN2013_SUN, -18.0), rel=1e-12)
    assert np.all(np.isfinite(want))
    # Circular 171: the ATMOS sky term as printed (SK = 1), the only light with the Sun down
    u = np.sin(np.radians(h))
    m = circular171_literal_air_mass(h)
    sky = 133775.0 * 0.0289 * np.exp(-0.042 * m) * (1.0 + (h + 90.0) * u / 57.29577951)
    assert np.max(dex(usno.twilight_sky_lux(h, model="janiczek1987"), sky)) <= 1e-9 * DEX
    for h, (lo, hi) in ref.AMS_TWILIGHT_LUX.items():
        e = usno.sun_horizontal_lux(h, model="urban2013")
        assert lo <= e <= hi, (h, e)
    for h in (-0.83, -6.0):
        lo, hi = ref.AMS_TWILIGHT_LUX[h]
        assert lo <= usno.sun_horizontal_lux(h) <= hi
    lo, hi = ref.AMS_TWILIGHT_LUX[-12.0]
    assert abs(np.log10(usno.twilight_sky_lux(-12.0) / math.sqrt(lo * hi)) - (-0.26)) <= 0.03 * DEX
    lo, hi = ref.AMS_TWILIGHT_LUX[-18.0]
    assert usno.twilight_sky_lux(-18.0) < 1e-5 < lo


def _urban2013_reference(rows, h):
    for lo, hi, c0, c1, c2, c3 in rows:
        if lo <= h <= hi:
            x = h / 90.0
            return c0 + c1 * x + c2 * x * x + c3 * x**3
    return None


def test_urban2013_reproduces_the_supplement_table():
    for h in np.arange(-18.0, 90.01, 0.5):
        want = _urban2013_reference(ref.URBAN2013_SUN, h)
        assert abs(np.log10(usno.sun_horizontal_lux(h, model="urban2013")) - want) <= 0.001 * DEX, h
    k1, k4 = ref.URBAN2013_MOON_PHASE
    for h in np.arange(-0.5, 90.01, 0.5):
        for f in (0.0, 45.0, 90.0, 135.0, 170.0):
            want = _urban2013_reference(ref.URBAN2013_MOON, h) + k1 * f + k4 * f**4
            got = np.log10(usno.moon_horizontal_lux(h, f, model="urban2013"))
            assert abs(got - want) <= 0.001 * DEX, (h, f)
    hp = ref.URBAN2013_MOON_HP_DEG
    d = 6378.14 / math.sin(math.radians(hp))  # the table's own distance: no correction
    assert dex(usno.moon_horizontal_lux(30.0, 0.0, model="urban2013", distance_km=d),
               usno.moon_horizontal_lux(30.0, 0.0, model="urban2013")) <= 1e-9
    assert usno.sun_horizontal_lux(-18.01, model="urban2013") == 0.0
    assert usno.moon_horizontal_lux(-0.81, 0.0, model="urban2013") == 0.0


def test_circular171_and_urban2013_sun_agree_to_documented_spread():
    h = np.linspace(-10.0, 90.0, 1001)
    spread = np.log10(usno.sun_horizontal_lux(h) / usno.sun_horizontal_lux(h, model="urban2013"))
    assert np.max(np.abs(spread)) <= 0.09 * DEX
    print(f"\nCircular 171 vs Explanatory Supplement, Sun −10..90°: max |Δ| = {np.max(np.abs(spread)):.3f} dex")


def test_continuity_across_altitude_boundaries():
    h = ALTITUDES
    for name, e in {
        "sun janiczek1987": usno.sun_horizontal_lux(h),
        "sun sky": usno.sun_sky_horizontal_lux(h),
        "moon janiczek1987": usno.moon_horizontal_lux(h, 60.0),
        "twilight+day sky": np.where(h <= 0, usno.twilight_sky_lux(h), usno.sun_sky_horizontal_lux(h)),
    }.items():
        step = np.abs(np.diff(np.log10(e)))
        assert np.max(step) <= 0.01 * DEX, name  # no jump anywhere (0.01° grid)
    # the published table's own range boundaries: its pieces meet within 0.01 dex
    # (largest: 0.0066 dex, Moon at 5°; 0.004 dex, Sun at 5° and −12°)
    for rows, body in [(usno.SUN_LOG_POLYNOMIALS, "sun"), (usno.MOON_LOG_POLYNOMIALS, "moon")]:
        for lo, *_ in rows[:-1]:
            f = (usno.sun_horizontal_lux if body == "sun" else
                 (lambda hh, model: usno.moon_horizontal_lux(hh, 0.0, model=model)))
            below, above = f(np.array([lo - 1e-9]), model="urban2013"), f(np.array([lo + 1e-9]), model="urban2013")
            assert dex(below, above) <= 0.01 * DEX, (body, lo)
    # twilight meets the day sky at 0°: exactly (Circular), within 0.0012 dex (urban2013)
    day_sky = usno.sun_sky_horizontal_lux(1e-9)
    assert dex(usno.twilight_sky_lux(0.0), day_sky) <= 1e-9
    assert dex(usno.twilight_sky_lux(0.0, model="urban2013"), day_sky) <= 0.0013 * DEX
    assert usno.twilight_sky_lux(1e-6) == 0.0


def test_nonnegative_finite_and_broadcasting():
    h = ALTITUDES[::100][:, None]
    a = PHASES[None, :]
    arrays = [
        usno.sun_horizontal_lux(h), usno.sun_direct_normal_lux(h), usno.sun_sky_horizontal_lux(h),
        usno.twilight_sky_lux(h), usno.sun_horizontal_lux(h, model="urban2013"),
        usno.twilight_sky_lux(h, model="urban2013"),
        usno.moon_horizontal_lux(h, a), usno.moon_direct_normal_lux(h, a), usno.moon_sky_horizontal_lux(h, a),
        usno.moon_horizontal_lux(h, a, model="urban2013"), usno.moon_toa_normal_lux(a, altitude_deg=h),
        usno.total_horizontal_lux(h, h, a, distance_km=384400.0, cloud_divisor=2.0),
        usno.apparent_altitude_deg(h, body="moon"),
    ] + [moonmag.moon_toa_illuminance_lux(np.radians(a), 384400.0 + 0 * h, model=m, opposition_surge=o)
         for m, o in [("krisciunas1991", False), ("krisciunas1991", True), ("allen1973", False)]]
    for arr in arrays[:-4] + arrays[-3:]:
        arr = np.broadcast_to(arr, (h.size, a.size))
        assert np.all(np.isfinite(arr)) and np.all(arr >= 0)
    for arr in arrays[6:12] + arrays[-3:]:
        assert np.shape(arr) == (h.size, a.size)
    assert np.shape(usno.sun_horizontal_lux(h)) == h.shape
    assert np.all(np.isfinite(arrays[12]))
    assert usno.moon_toa_normal_lux(180.0) == 0.0


def test_input_errors_name_the_argument():
    with pytest.raises(InputError, match="altitude_deg must be within"):
        usno.sun_horizontal_lux(91.0)
    with pytest.raises(InputError, match="cloud_divisor"):
        usno.sun_horizontal_lux(10.0, cloud_divisor=0.5)
    with pytest.raises(InputError, match="janiczek1987"):
        usno.twilight_sky_lux(-5.0, model="brown1952")
    with pytest.raises(InputError, match="body"):
        usno.apparent_altitude_deg(0.0, body="mars")
    with pytest.raises(InputError, match="duriscoe2016"):
        nightsky.night_background_horizontal_lux(model="airglow")


def test_cloud_divisor_and_distance():
    assert usno.sun_horizontal_lux(30.0, cloud_divisor=3.0) * 3.0 == pytest.approx(usno.sun_horizontal_lux(30.0))
    near = usno.moon_horizontal_lux(45.0, 20.0, distance_km=usno.MEAN_MOON_DISTANCE_KM / 2)
    assert near / usno.moon_horizontal_lux(45.0, 20.0) == pytest.approx(4.0, rel=1e-12)
    # urban2013: 2 log10(HP/0.951°); perigee (356 500 km) is +0.066 dex brighter
    gain = usno.moon_horizontal_lux(45.0, 0.0, model="urban2013", distance_km=356500.0) / \
        usno.moon_horizontal_lux(45.0, 0.0, model="urban2013")
    assert math.log10(gain) == pytest.approx(0.0655, abs=0.001)


# ----------------------------------------------------------------------------- nightsky
def test_night_background():
    lo, hi = ref.MODEL_NOTES_NIGHT_BACKGROUND_RANGE_LUX
    assert nightsky.night_background_horizontal_lux() == ref.DURISCOE2016_HORIZONTAL_LUX
    assert nightsky.night_background_horizontal_lux(model="janiczek1987") == ref.CIRCULAR171_NIGHT_SKY_LUX
    ks = nightsky.night_background_horizontal_lux(model="krisciunas1991")
    assert dex(ks, ref.DURISCOE2016_HORIZONTAL_LUX) <= 0.02 * DEX
    for model in nightsky.NIGHT_SKY_MODELS:
        assert lo <= nightsky.night_background_horizontal_lux(model=model) <= hi
    assert dex(nightsky.sky_luminance_cd_m2(ref.FALCHI2016_NATURAL_SKY_MAG_ARCSEC2),
               ref.FALCHI2016_NATURAL_SKY_CD_M2) <= 0.01 * DEX
    # a uniform sky (k = 0, no brightening: X·10^0 still brightens) is ≥ π·B_zen
    b = nightsky.sky_luminance_cd_m2(22.0)
    assert nightsky.night_background_horizontal_lux(model="krisciunas1991", extinction_mag=0.0) > math.pi * b
    v = nightsky.night_background_horizontal_lux(model="krisciunas1991", zenith_mag_arcsec2=[21.0, 22.0, 23.0])
    assert v.shape == (3,) and np.all(np.diff(v) < 0)
    assert dex(v[0] / v[1], 10**0.4) <= 1e-12


# ----------------------------------------------------------------------------- paper vs validated
def _paper_moon_toa_lux(phase_rad, distance_km=384400.0):
    """MODEL-NOTES Eq. 11–13 (the paper's Moon), written out here for the comparison."""
    def f(x):
        x = np.clip(x, 1e-4, np.pi - 1e-4)
        return 1 - np.sin(x / 2) * np.tan(x / 2) * np.log(1 / np.tan(x / 4))
    phi = np.clip(np.asarray(phase_rad, dtype=float), 1e-4, np.pi - 1e-4)
    phi_d = np.degrees(phi)
    o_ef = np.where(phi_d <= 7, 1.27 - 0.045 * (np.abs(phi_d) - 1), 1.0)
    e_em = 0.095 * f(np.pi - phi)
    return 683 * (2 / 3) * o_ef * 0.072 * (1737.4 / distance_km) ** 2 * (e_em + 1300 * f(phi))


def test_report_paper_moon_vs_validated_moons():
    phases = np.array([0.0, 45.0, 90.0, 135.0])
    rad = np.radians(phases)
    paper = _paper_moon_toa_lux(rad)
    ks = moonmag.moon_toa_illuminance_lux(rad)
    allen = moonmag.moon_toa_illuminance_lux(rad, model="allen1973")
    c171 = usno.moon_toa_normal_lux(phases)
    print("\nMoon above the atmosphere [lux], mean distance")
    print("phase  paper(E_MT)  krisciunas1991  allen1973  janiczek1987  paper/K&S")
    for row in zip(phases, paper, ks, allen, c171, paper / ks):
        print("{:5.0f}  {:11.4f}  {:14.4f}  {:9.4f}  {:12.4f}  {:9.2f}".format(*row))
    # the paper's own numbers (MODEL-NOTES): ≈ 1.1 lux full, ≈ 0.33 lux quarter
    assert dex(paper[0], ref.PAPER_MOON_FULL_LUX) <= 0.02 * DEX
    assert dex(paper[2], ref.PAPER_MOON_QUARTER_LUX) <= 0.01 * DEX
    # documented spread: paper/K&S = 3.65 at full, 6.17 at 45°, 11.5 at quarter, 24.1 at 135°
    np.testing.assert_allclose(paper / ks, [3.65, 6.17, 11.5, 24.1], rtol=0.02)
    # K&S is a fit to Allen's table: out to 135° within its documented residuals (≤ 0.033 dex to
    # 130°, 0.043 dex at 140°) plus the table's rounding; the Circular's Moon differs by its own model
    assert np.max(dex(allen, ks)) <= 0.043 * DEX + ALLEN_ROUNDING_DEX
    assert np.max(dex(c171, ks)) <= 0.2 * DEX
