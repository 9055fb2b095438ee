"""Which altitude each model takes: apparent (refracted) or true (geometric) — issue 13.

* **Twilight and sky light take the apparent altitude** when refraction is on: USNO
  Circular 171's ATMOS is a function of the apparent altitude (its program applies REFR
  first), and so is the Explanatory Supplement's table (:mod:`geoillum.light.usno`, "Altitudes").
  Checked at points (:func:`geoillum.pipeline.point.evaluate`) and on a raster
  (:func:`geoillum.pipeline.engine.light_timestep`), against the twilight functions evaluated at an
  apparent altitude the test computes itself from the true one (Bennett's or Sæmundsson's
  formula, written out here); with the Sun 0.65–2.5° below the horizon (still below it once
  refracted) refraction moves it by 0.3–0.6°, which changes the twilight by 4–40 %, so using
  the true altitude fails.
* **Sunset for ``times: {night_of}`` takes the true altitude**: the USNO convention puts
  the Sun's centre at a geometric −0°50′ (−0.833° = 34′ of standard refraction + 16′ of
  semidiameter) when its upper limb touches the refracted horizon; refracting it again
  would set the Sun ~0.57° (2–3 minutes) late.
* **Refraction's taper below the horizon** (:func:`geoillum.astro.coordinates.refraction_deg`):
  refraction raises an altitude (R ≥ 0, never lowers it), follows its formula down to −1°,
  then falls linearly to 0 at −3° and stays 0 below; apparent altitude grows with the true
  one (the plan's tile bounds rely on that).  Both the exact path and the table path (large
  arrays) are checked.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.light import usno
from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.astro.coordinates import refraction_deg
from geoillum.astro.ephemeris import compute_ephemeris, source_direction
from geoillum.pipeline.point import evaluate
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

TAPER_TOP_DEG, TAPER_BOTTOM_DEG = -1.0, -3.0  #: refraction_deg's documented taper [deg]
FORMULA_TOL_DEG = 1e-6  #: the refraction table's stated interpolation error [deg]


def bennett_deg(true_deg):
    """Bennett (1982): R = 1′·cot(h_a + 7.31/(h_a + 4.4)), h_a = h + R, solved by bisection [deg]."""
    lo, hi = np.zeros_like(true_deg), np.full_like(true_deg, 2.0)
    for _ in range(60):
        r = 0.5 * (lo + hi)
        ha = true_deg + r
        f = r - 1.0 / np.tan(np.radians(ha + 7.31 / (ha + 4.4))) / 60.0
        lo, hi = np.where(f < 0, r, lo), np.where(f < 0, hi, r)
    return 0.5 * (lo + hi)


def saemundsson_deg(true_deg):
    """Sæmundsson (1986): R = 1.02′·cot(h + 10.3/(h + 5.11)), h the true altitude [deg]."""
    return 1.02 / np.tan(np.radians(true_deg + 10.3 / (true_deg + 5.11))) / 60.0


FORMULAS = {"bennett": bennett_deg, "saemundsson": saemundsson_deg}


def reference_apparent_deg(true_deg, model):
    """True → apparent altitude with the formula above, and the documented taper below −1°."""
    true_deg = np.asarray(true_deg, dtype=np.float64)
    r = FORMULAS[model](np.maximum(true_deg, TAPER_TOP_DEG))
    taper = np.clip((true_deg - TAPER_BOTTOM_DEG) / (TAPER_TOP_DEG - TAPER_BOTTOM_DEG), 0.0, 1.0)
    return true_deg + r * taper


def _sun_near_horizon(n, seed, lo=-2.5, hi=-0.65):
    """n (jd, lat, lon) with the Sun's true altitude in [lo, hi] (random places, 1950–2050)."""
    rng = np.random.default_rng(seed)
    jd = rng.uniform(float(julian_date(1950, 1, 1)), float(julian_date(2050, 12, 31)), 100 * n)
    lat = np.degrees(np.arcsin(rng.uniform(-0.95, 0.95, jd.size)))
    lon = rng.uniform(-180.0, 180.0, jd.size)
    true = source_direction(compute_ephemeris(jd), "sun", lat, lon).true_altitude_deg
    pick = np.flatnonzero((true > lo) & (true < hi))[:n]
    assert pick.size == n
    return jd[pick], lat[pick], lon[pick]


# ------------------------------------------------------------------------------ twilight
@pytest.mark.parametrize("twilight", ["circular171", "urban2013"])
@pytest.mark.parametrize("refraction", ["bennett", "saemundsson"])
def test_twilight_at_points_uses_the_apparent_altitude(twilight, refraction):
    scene = resolve_scene("planning", {"refraction": refraction, "twilight.model": twilight,
                                       "moon.enabled": False, "stars.enabled": False})
    jd, lat, lon = _sun_near_horizon(200, seed=1)
    res = evaluate(scene, jd, lat, lon, np.zeros_like(jd))
    true = source_direction(compute_ephemeris(jd, delta_t=scene["delta_t"]), "sun", lat, lon).true_altitude_deg
    apparent = reference_apparent_deg(true, refraction)
    model = "janiczek1987" if twilight == "circular171" else "urban2013"
    want, geometric = usno.twilight_sky_lux(apparent, model=model), usno.twilight_sky_lux(true, model=model)
    got = res["total_horizontal_lux"]  # the Sun down, no Moon, no stars: the twilight alone
    np.testing.assert_allclose(got, want, rtol=1e-5)
    assert np.min(np.abs(geometric / want - 1.0)) > 0.04  # the true altitude would be told apart everywhere
    np.testing.assert_allclose(res["sun.altitude_deg"], apparent, atol=FORMULA_TOL_DEG)


@pytest.mark.parametrize("refraction", ["bennett", "saemundsson"])
def test_moonlit_sky_at_points_uses_the_apparent_altitude(refraction):
    scene = resolve_scene("planning", {"refraction": refraction, "sun.enabled": False, "stars.enabled": False,
                                       "moon.model": "circular171"})
    rng = np.random.default_rng(2)
    jd = rng.uniform(float(julian_date(1950, 1, 1)), float(julian_date(2050, 12, 31)), 20000)
    lat = np.degrees(np.arcsin(rng.uniform(-0.95, 0.95, jd.size)))
    lon = rng.uniform(-180.0, 180.0, jd.size)
    eph = compute_ephemeris(jd, delta_t=scene["delta_t"])
    true = source_direction(eph, "moon", lat, lon, parallax=True).true_altitude_deg
    pick = (true > -2.5) & (true < 1.0)
    jd, lat, lon, true = jd[pick], lat[pick], lon[pick], true[pick]
    res = evaluate(scene, jd, lat, lon, np.zeros_like(jd))
    eph = compute_ephemeris(jd, delta_t=scene["delta_t"])
    apparent = reference_apparent_deg(true, refraction)
    phase = np.degrees(eph.phase_angle_rad)
    want = usno.moon_sky_horizontal_lux(apparent, phase, eph.moon_distance_km)
    got = res["total_horizontal_lux"] - res["moon.horizontal_lux"]  # the Moon's sky term
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-12)
    geometric = usno.moon_sky_horizontal_lux(true, phase, eph.moon_distance_km)
    lit = want > 1e-6
    assert lit.sum() > 20 and np.min(np.abs(geometric[lit] / want[lit] - 1.0)) > 0.01


def test_sky_light_on_a_raster_uses_the_apparent_altitude():
    """The raster engine too: sky.lux on a flat tile is the twilight at each cell's apparent altitude."""
    scene = resolve_scene("planning", {"refraction": "bennett", "moon.enabled": False, "stars.enabled": False})
    jd, lat, lon = _sun_near_horizon(1, seed=3, lo=-2.0, hi=-0.5)
    dem = make_dem(np.full((5, 6), 200.0), west_deg=float(lon[0]) - 0.05, north_deg=float(lat[0]) + 0.05,
                   dx_deg=0.02, dy_deg=0.02)
    lit = light_dem(dem, scene, jd)
    lat2 = np.broadcast_to(lit.terrain.lat_deg, dem.shape)
    lon2 = np.broadcast_to(lit.terrain.lon_deg, dem.shape)
    true = source_direction(compute_ephemeris(jd, delta_t=True).at(0), "sun", lat2, lon2).true_altitude_deg
    want = usno.twilight_sky_lux(reference_apparent_deg(true, "bennett"), model="urban2013")
    np.testing.assert_allclose(lit.channels["sky.lux"][0], want, rtol=1e-5)
    assert np.min(np.abs(usno.twilight_sky_lux(true, model="urban2013") / want - 1.0)) > 0.04


# ------------------------------------------------------------------------------ sunset
def test_night_of_sunset_is_at_the_true_altitude_of_the_usno_convention():
    """Sunset and sunrise of ``night_of``: the Sun's centre at a true −0.833°, not an apparent one."""
    from geoillum.config.times import night_bounds

    for lat, lon, date in [(46.6, 8.6, "2026-12-24"), (-33.0, -70.5, "2026-03-20"), (64.1, -21.9, "2026-09-01")]:
        for jd in night_bounds(date, lat, lon):
            d = source_direction(compute_ephemeris(np.array(jd), delta_t=True), "sun", lat, lon)
            assert abs(float(d.true_altitude_deg) + 0.833) < 1e-3, (lat, date, float(d.true_altitude_deg))
            assert abs(float(reference_apparent_deg(d.true_altitude_deg, "bennett")) + 0.833) > 0.4


# ------------------------------------------------------------------------------ the taper
@pytest.mark.parametrize("model", ["bennett", "saemundsson"])
@pytest.mark.parametrize("size", [1001, 40001])  # the exact path, and the table path (> 20 000 values)
def test_refraction_raises_follows_its_formula_and_tapers_to_zero(model, size):
    h = np.linspace(-6.0, 89.0, size)
    r = refraction_deg(h, model=model)
    assert np.all(r >= 0.0), "refraction lowered an altitude"
    above = h >= TAPER_TOP_DEG
    np.testing.assert_allclose(r[above], FORMULAS[model](h[above]), atol=FORMULA_TOL_DEG)
    # below −1°: linear from the formula's value at −1° down to 0 at −3°, and 0 below
    r_top = float(FORMULAS[model](np.array(TAPER_TOP_DEG)))
    band = (h < TAPER_TOP_DEG) & (h > TAPER_BOTTOM_DEG)
    np.testing.assert_allclose(r[band], r_top * (h[band] - TAPER_BOTTOM_DEG) / (TAPER_TOP_DEG - TAPER_BOTTOM_DEG),
                               atol=FORMULA_TOL_DEG)
    assert np.all(r[h <= TAPER_BOTTOM_DEG] == 0.0)
    assert 0.5 < r_top < 0.8  # ≈ 0.64° at −1°: the taper starts from the real refraction there
    # continuous at both ends of the taper, and apparent altitude grows with the true one
    for edge in (TAPER_TOP_DEG, TAPER_BOTTOM_DEG):
        pair = refraction_deg(np.array([edge - 1e-9, edge + 1e-9]), model=model)
        assert abs(pair[1] - pair[0]) < 1e-6, (edge, pair)
    assert np.all(np.diff(h + r) > 0.0)


@pytest.mark.parametrize("refraction", ["bennett", "saemundsson"])
def test_directions_carry_the_taper(refraction):
    """source_direction: apparent = true + the tapered refraction, the true altitude kept beside it."""
    jd, lat, lon = _sun_near_horizon(300, seed=4, lo=-4.0, hi=1.0)
    d = source_direction(compute_ephemeris(jd), "sun", lat, lon, refraction=refraction)
    np.testing.assert_allclose(d.altitude_deg, reference_apparent_deg(d.true_altitude_deg, refraction),
                               atol=FORMULA_TOL_DEG)
    none = source_direction(compute_ephemeris(jd), "sun", lat, lon)
    np.testing.assert_allclose(d.true_altitude_deg, none.altitude_deg, atol=1e-12)
    assert math.isclose(float(np.linalg.norm([d.enu[0][0], d.enu[1][0], d.enu[2][0]])), 1.0, rel_tol=1e-12)


@pytest.mark.parametrize("model", ["bennett", "saemundsson"])
def test_the_refraction_table_built_afresh_follows_the_formula(model, monkeypatch):
    """The table path (arrays of more than 20 000 values) from an empty table cache: built over
    −3…90° at 0.005°, it follows the formula to the stated 1e-6° everywhere, the taper included."""
    from geoillum.astro import coordinates

    monkeypatch.setattr(coordinates, "_TABLES", {})
    h = np.linspace(-3.5, 90.0, 40001)
    r = refraction_deg(h, model=model)
    assert model in coordinates._TABLES
    grid, table = coordinates._TABLES[model]
    assert grid[0] == -3.0 and abs(grid[-1] - 90.0) < 1e-9 and np.allclose(np.diff(grid), 0.005)
    above = h >= TAPER_TOP_DEG  # near the zenith the formulas dip below 0, where refraction is 0
    np.testing.assert_allclose(r[above], np.maximum(FORMULAS[model](h[above]), 0.0), atol=FORMULA_TOL_DEG)
    r_top = float(FORMULAS[model](np.array(TAPER_TOP_DEG)))
    band = (h < TAPER_TOP_DEG) & (h > TAPER_BOTTOM_DEG)
    np.testing.assert_allclose(r[band], r_top * (h[band] - TAPER_BOTTOM_DEG) / (TAPER_TOP_DEG - TAPER_BOTTOM_DEG),
                               atol=FORMULA_TOL_DEG)
    assert np.all(r[h <= TAPER_BOTTOM_DEG] == 0.0)
    # a second call reuses the table and gives the same values
    np.testing.assert_array_equal(refraction_deg(h, model=model), r)


@pytest.mark.parametrize("size", [101, 20001])
def test_refraction_of_float32_altitudes_is_computed_in_float64(size):
    """float32 altitudes (rasters) are read as float64: the same refraction as the float64 values."""
    h32 = np.linspace(-2.5, 60.0, size, dtype=np.float32)
    r32 = refraction_deg(h32)
    assert r32.dtype == np.float64
    np.testing.assert_array_equal(r32, refraction_deg(h32.astype(np.float64)))


def test_an_unknown_refraction_model_is_named_with_the_choices():
    with pytest.raises(ValueError) as err:
        refraction_deg(np.array([1.0]), model="bennet")
    assert "'bennet'" in str(err.value) and "'bennett'" in str(err.value) and "'saemundsson'" in str(err.value)
