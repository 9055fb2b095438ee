"""The light chain's wiring of the validated models (issue 13): what `illuminate_point` gives
for a scene with ``sun.model``/``moon.model`` = ``circular171`` or a magnitude-law Moon is the
published function evaluated at the right inputs, found independently:

* the Sun's direct normal term is Circular 171's ``sun_direct_normal_lux`` at the apparent
  altitude while the Sun is up (also between 0° and 1°), 0 below;
* its light above the atmosphere is the scene's ``sun.distance`` law whichever light model
  runs (the paper's model as the comparison);
* the Moon's terms are Circular 171's at the **geocentric** distance (the Circular applies its
  own parallax), taken from the ephemeris alone (`compute_ephemeris`, checked against DE421 in
  test_ephemeris_de421.py), not the topocentric distance the paper's Moon takes;
* a magnitude-law Moon (``krisciunas1991``, ``allen1973``) is the named law at the phase
  angle and the topocentric distance;
* no direct light at or below the horizon whatever the air-mass model (MODEL-NOTES, Eq. 16);
* the sky terms (``sun.sky``, ``moon.sky``) are the Circular's and the twilight law's, at the
  apparent altitudes, under their own keys.

The functions themselves are checked against the Circular's tables in test_validated_models.py;
this file checks that the chain hands them the right arguments.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.light import atmosphere, moonmag, usno
from geoillum.pipeline import compile_scene
from geoillum.astro.ephemeris import compute_ephemeris, source_direction
from geoillum.pipeline.point import illuminate_point
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import datetime64_to_jd

LAT, LON = 36.6, -84.2  #: the builtin DEM's place
#: two days every 2 minutes (the Sun and the Moon each rise and set twice, and pass 0°-1° in
#: steps of about 0.5°), around a first-quarter Moon
TIMES = np.arange(np.datetime64("2026-06-21T00:00"), np.datetime64("2026-06-23T00:00"),
                  np.timedelta64(2, "m"))


@pytest.fixture(scope="module")
def geocentric_moon_km():
    return compute_ephemeris(datetime64_to_jd(TIMES)).moon_distance_km


def _run(**options):
    return illuminate_point(TIMES, LAT, LON, options=options)


@pytest.mark.parametrize("distance", ["eq9", "eq10", "inverse_square"])
def test_the_circular171_sun_is_the_circular_s_direct_term_at_the_apparent_altitude(distance):
    ds = _run(**{"sun.model": "circular171", "sun.distance": distance, "refraction": "bennett"})
    alt = ds["sun.altitude_deg"].values
    want = np.where(alt > 0, usno.sun_direct_normal_lux(alt), 0.0)
    got = ds["sun.normal_lux"].values
    low = (alt > 0) & (alt < 1)
    assert low.sum() >= 2 and (alt > 1).sum() > 100 and (alt < 0).sum() > 100  # every branch is sampled
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    assert np.all(got[low] > 0)
    # above the atmosphere: the scene's sun.distance law, as the paper's model has it
    paper = _run(**{"sun.distance": distance, "refraction": "bennett"})
    np.testing.assert_allclose(ds["sun.extraterrestrial_lux"].values, paper["sun.extraterrestrial_lux"].values,
                               rtol=1e-12)
    # (and the laws differ here by more than that, so the comparison tells one from another)
    other = _run(**{"sun.distance": "eq10" if distance != "eq10" else "eq9"})["sun.extraterrestrial_lux"].values
    assert np.min(np.abs(other / paper["sun.extraterrestrial_lux"].values - 1.0)) > 1e-5


def test_the_circular171_moon_takes_the_geocentric_distance(geocentric_moon_km):
    ds = _run(**{"moon.model": "circular171", "moon.parallax": True, "refraction": "bennett"})
    alt, phase = ds["moon.altitude_deg"].values, ds["moon.phase_angle_deg"].values
    d = geocentric_moon_km
    want = np.where(alt > 0, usno.moon_direct_normal_lux(alt, phase, d), 0.0)
    got = ds["moon.normal_lux"].values
    low = (alt > 0) & (alt < 1)
    assert low.sum() >= 2 and (alt > 1).sum() > 100 and (alt < 0).sum() > 100
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    assert np.all(got[low] > 0)
    np.testing.assert_allclose(ds["moon.extraterrestrial_lux"].values, usno.moon_extraterrestrial_lux(phase, d),
                               rtol=1e-12)
    topo = ds["moon.distance_km"].values
    assert np.max(np.abs(topo / d - 1.0)) > 0.01  # the topocentric distance would be up to 1.7 % off


@pytest.mark.parametrize("model", ["krisciunas1991", "allen1973"])
def test_a_magnitude_law_moon_takes_the_named_law_at_the_topocentric_distance(model):
    ds = _run(**{"moon.model": model, "moon.parallax": True})
    phase = np.radians(ds["moon.phase_angle_deg"].values)
    topo = ds["moon.distance_km"].values
    want = moonmag.moon_toa_illuminance_lux(phase, topo, model=model)
    np.testing.assert_allclose(ds["moon.extraterrestrial_lux"].values, want, rtol=1e-12)
    other = "allen1973" if model == "krisciunas1991" else "krisciunas1991"
    assert np.max(np.abs(moonmag.moon_toa_illuminance_lux(phase, topo, model=other) / want - 1.0)) > 1e-2


# ------------------------------------------------------------------------------ Eq. 15 at the horizon
@pytest.mark.parametrize("airmass", ["eq16", "kasten1966", "kastenyoung1989"])
def test_no_direct_light_at_or_below_the_horizon_whatever_the_air_mass(airmass):
    """MODEL-NOTES, Eq. 16: a source at or below the horizon contributes 0. Kasten's air masses
    are finite there (38 at 0°, 500 below −1°), so the chain itself must give the 0; just above
    the horizon the light is Eq. 15 with the model's air mass."""
    scene = resolve_scene("undeger2009", {"atmosphere.airmass": airmass})
    atm = compile_scene(scene).atmosphere
    c = atm.extinction_coefficient()
    alt = np.array([-5.0, -1.0, -0.5, 0.0, 0.5, 0.9, 3.0])
    e_toa = np.full(alt.shape, 1.0e5)
    got = atm.transmit(e_toa, alt, c)
    assert np.all(got[alt <= 0] == 0.0), airmass
    up = alt > 0
    want = 1.0e5 * np.exp(-c * atmosphere.airmass(alt[up], model=airmass))
    np.testing.assert_allclose(got[up], want, rtol=1e-12)
    assert np.all(got[up] > 0)


# ------------------------------------------------------------------------------ sky light
def _directions(jd, options):
    scene = resolve_scene("planning", options)
    eph = compute_ephemeris(np.asarray(jd))
    lat, lon = np.full(jd.shape, LAT), np.full(jd.shape, LON)
    sun = source_direction(eph, "sun", lat, lon, refraction=scene["refraction"])
    moon = source_direction(eph, "moon", lat, lon, parallax=True, refraction=scene["refraction"])
    return scene, eph, sun, moon


@pytest.mark.parametrize("twilight, law", [("circular171", "janiczek1987"), ("urban2013", "urban2013")])
def test_the_sky_terms_are_the_circular_s_at_the_apparent_altitudes(twilight, law):
    """sun.sky: Circular 171's day sky while the Sun is up, the scene's twilight law below; moon.sky:
    the Circular's Moon sky term at the phase angle and the geocentric distance."""
    jd = datetime64_to_jd(TIMES)
    scene, eph, sun, moon = _directions(jd, {"twilight.enabled": True, "twilight.model": twilight})
    sky = compile_scene(scene).stage("sky")
    out = {f"{s}.sky": sky.horizontal_lux(eph, s, d.altitude_deg) for s, d in (("sun", sun), ("moon", moon))}
    h = sun.altitude_deg
    want_sun = np.where(h > 0, usno.sun_sky_horizontal_lux(np.maximum(h, 0.0)), usno.twilight_sky_lux(h, model=law))
    np.testing.assert_allclose(out["sun.sky"], want_sun, rtol=1e-12, atol=0)
    want_moon = usno.moon_sky_horizontal_lux(moon.altitude_deg, np.degrees(eph.phase_angle_rad), eph.moon_distance_km)
    np.testing.assert_allclose(out["moon.sky"], want_moon, rtol=1e-12, atol=0)
    assert np.any(want_moon > 0) and np.any((h < 0) & (want_sun > 0)) and np.any(h > 0)
    # without the Sun the sky stage holds the Moon's term only
    no_sun = compile_scene(resolve_scene("planning", {"twilight.enabled": True, "sun.enabled": False}))
    assert no_sun.stage("sky").parts == ("moon.sky",) and no_sun.stage("sun") is None


def test_a_sky_term_of_another_source_is_refused():
    jd = datetime64_to_jd(TIMES[:3])
    scene, eph, sun, _ = _directions(jd, {"twilight.enabled": True})
    with pytest.raises(ValueError, match="source must be 'sun' or 'moon'"):
        compile_scene(scene).stage("sky").horizontal_lux(eph, "stars", sun.altitude_deg)
