"""The Moon's bright-limb position angle (geoillum.astro.moon.bright_limb_position_angle, Meeus ch. 48)
against JPL DE421 through Skyfield, over random instants 1950–2050.

Reference: ``skyfield.trigonometry.position_angle_of(moon.radec('date'), sun.radec('date'))`` —
the position angle of the Sun seen from the Moon's apparent geocentric place, from north
through east, which is the position angle of the midpoint of the bright limb.  Skyfield's
formula (atan2 of sin Δα and cos δ₁ tan δ₂ − sin δ₁ cos Δα) is written independently of
Meeus's (48.5).

Two checks:
1. the formula: fed DE421's own RA/Dec it must reproduce Skyfield to float64 rounding;
2. the chain: fed the paper model's RA/Dec (Eq. 1–5) it must stay within what MODEL-NOTES'
   direction accuracy allows — a displacement ε of either end of a great-circle arc of length d
   turns its bearing by at most ε/sin d, and moving the Moon by ε turns local north by at most
   ε·tan|δ_moon|.

Note: nothing in geoillum calls bright_limb_position_angle yet (the point output carries Eq. 8's
left/right); these tests keep it right for the renderer it is meant for.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from geoillum.astro.ephemeris import compute_ephemeris
from geoillum.astro.moon import bright_limb_position_angle

skyfield_api = pytest.importorskip("skyfield.api")
skyfield_data = pytest.importorskip("skyfield_data")
from skyfield.trigonometry import position_angle_of  # noqa: E402

DEG = 1.0
N_TIMES = 600
JD_1950, JD_2050 = 2433282.5, 2469807.5  # UT1, inside DE421
FLOAT_PA_DEG = 1e-9 * DEG  #: two exact formulas in float64 (the worst case is a Sun 1° from the Moon)
SUN_DEG = 0.02 * DEG  #: paper Sun vs DE421 apparent (MODEL-NOTES 0.017°; tests/test_ephemeris_de421 SUN_MAX)
MOON_GEO_DEG = 0.20 * DEG  #: paper geocentric Moon vs DE421 (MODEL-NOTES 0.17°; test_ephemeris_de421 MOON_GEO_MAX)


@pytest.fixture(scope="module")
def de421():
    with warnings.catch_warnings():  # "finals2000A.all has expired": the built-in ΔT is used
        warnings.simplefilter("ignore")
        load = skyfield_api.Loader(skyfield_data.get_skyfield_data_path())
        eph = load("de421.bsp")
        ts = load.timescale(builtin=True)
    jd = np.random.default_rng(20090148).uniform(JD_1950, JD_2050, N_TIMES)
    t = ts.ut1_jd(jd)
    earth = eph["earth"].at(t)
    moon = earth.observe(eph["moon"]).apparent().radec(epoch="date")
    sun = earth.observe(eph["sun"]).apparent().radec(epoch="date")
    return {"jd": jd, "moon": moon, "sun": sun, "pa_deg": position_angle_of(moon, sun).degrees,
            "elongation_rad": np.arccos(np.clip(
                np.sin(moon[1].radians) * np.sin(sun[1].radians)
                + np.cos(moon[1].radians) * np.cos(sun[1].radians) * np.cos(moon[0].radians - sun[0].radians),
                -1.0, 1.0))}


def _wrap180(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def test_position_angle_formula_reproduces_skyfield(de421):
    m, s = de421["moon"], de421["sun"]
    got = np.degrees(bright_limb_position_angle(s[0].radians, s[1].radians, m[0].radians, m[1].radians))
    assert np.all((got >= 0.0) & (got < 360.0))
    err = np.abs(_wrap180(got - de421["pa_deg"]))
    assert err.max() <= FLOAT_PA_DEG, (err.max(), de421["jd"][np.argmax(err)])
    # the sample spans every quadrant (so a lost atan2 quadrant cannot hide)
    assert np.histogram(de421["pa_deg"], bins=4, range=(0, 360))[0].min() > N_TIMES // 10


def test_position_angle_from_the_paper_ephemeris_within_its_direction_accuracy(de421):
    eph = compute_ephemeris(de421["jd"])
    got = np.degrees(bright_limb_position_angle(eph.sun_ra_rad, eph.sun_dec_rad, eph.moon_ra_rad, eph.moon_dec_rad))
    err = np.abs(_wrap180(got - de421["pa_deg"]))
    d = de421["elongation_rad"]
    bound = (np.radians(SUN_DEG + MOON_GEO_DEG) / np.sin(d)
             + np.radians(MOON_GEO_DEG) * np.abs(np.tan(de421["moon"][1].radians)))
    bound = np.degrees(bound)
    bad = err > bound
    assert not bad.any(), list(zip(de421["jd"][bad], err[bad], bound[bad]))
    assert np.median(bound) < 0.5 * DEG  # the bound is tight where the limb is well defined


# ----------------------------------------------------------------- Eq. 8: left or right
def test_eq8_bright_limb_is_right_when_the_sun_is_clockwise_of_the_moon_by_less_than_180():
    """Eq. 8 (the point output's ``moon.bright_limb``) on every pair of azimuths 0, 0.5, …, 359.5°.

    The bright limb faces the Sun: it is on the observer's right exactly when the Sun's azimuth
    is clockwise of the Moon's by less than a half turn, (A_sun − A_moon) mod 360° ∈ (0°, 180°).
    Same azimuth ("middle") and exactly opposite ones are "left or middle", as Eq. 8 prints.
    Covers the wrap through north (A_sun 350°, A_moon 10°: left) and half-degree steps either
    side of 180° (a bound moved by 1° or made inclusive fails).
    """
    from geoillum.astro.moon import bright_limb_side

    a = np.arange(0.0, 360.0, 0.5)
    a_sun, a_moon = np.meshgrid(a, a, indexing="ij")
    got = bright_limb_side(a_sun, a_moon)
    d = np.mod(a_sun - a_moon, 360.0)
    np.testing.assert_array_equal(got, (d > 0.0) & (d < 180.0))
    assert got.mean() == pytest.approx(0.5 - 1.0 / 720.0, abs=1e-12)  # half of the pairs, less the d=180 row
    # named cases: wrap through north, opposite, equal
    assert bool(bright_limb_side(10.0, 350.0)) and not bool(bright_limb_side(350.0, 10.0))
    assert not bool(bright_limb_side(10.0, 190.0)) and not bool(bright_limb_side(190.0, 10.0))
    assert not bool(bright_limb_side(123.0, 123.0))


def test_eq8_takes_integer_azimuths_as_degrees():
    """Whole-degree azimuths (uint16 rasters, int lists) give the same sides as floats: no
    unsigned wrap-around in A_moon − A_sun."""
    from geoillum.astro.moon import bright_limb_side

    a_sun = np.array([10, 350, 100, 200, 5], dtype=np.uint16)
    a_moon = np.array([350, 10, 200, 100, 5], dtype=np.uint16)
    want = bright_limb_side(a_sun.astype(float), a_moon.astype(float))
    np.testing.assert_array_equal(want, [True, False, False, True, False])
    np.testing.assert_array_equal(bright_limb_side(a_sun, a_moon), want)
    np.testing.assert_array_equal(bright_limb_side(list(a_sun.tolist()), list(a_moon.tolist())), want)
