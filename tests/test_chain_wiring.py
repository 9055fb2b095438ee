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
  angle and the topocentric distance.

The functions themselves are checked against the Circular's tables in test_validated_models.py;
this file checks that the chain hands them the right arguments.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum import moonmag, usno
from geoillum.ephemeris import compute_ephemeris
from geoillum.point import illuminate_point
from geoillum.timescale import datetime64_to_jd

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


def test_the_sun_distance_laws_differ_here():
    """(So the test above could tell one law from another.)"""
    e = {d: _run(**{"sun.distance": d})["sun.extraterrestrial_lux"].values for d in ("eq9", "eq10", "inverse_square")}
    assert np.min(np.abs(e["eq9"] - e["eq10"]) / e["eq9"]) > 1e-5
    assert np.min(np.abs(e["eq9"] - e["inverse_square"]) / e["eq9"]) > 1e-5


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
