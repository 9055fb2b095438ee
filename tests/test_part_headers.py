"""What each timestep part of a stack says about itself, against JPL DE421 (via Skyfield).

A stack's part header (``geoillum:julian_date``, the Sun's and the Moon's altitude and azimuth
at the tile centre, the Moon's illuminated fraction and phase angle, the stages run and
skipped) is what a planner reads without opening the pixels, and what ``open_stack`` turns
into the time coordinates.  Here a small run's headers are compared with Skyfield's DE421
positions for the same instants and place (the tile's centre cell at 0 m), within the paper
model's own accuracy (MODEL-NOTES, and tests/test_ephemeris_de421.py's limits); the stages
listed as run and skipped are checked against the pixels; and the summary's hours are the
midpoint rule over uneven steps (each instant stands for half the gaps to its neighbours).
"""
from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from badfiles import make_dem, write_cfg
from geoillum.config import load_config

skyfield_api = pytest.importorskip("skyfield.api")
skyfield_data = pytest.importorskip("skyfield_data")
almanac = pytest.importorskip("skyfield.almanac")

N = 24  #: cells a side of badfiles.make_dem (3″ cells from 46.5°N, 8°E)
CELL_DEG = 3.0 / 3600.0
CENTRE = (46.5 - (N // 2 + 0.5) * CELL_DEG, 8.0 + (N // 2 + 0.5) * CELL_DEG)  #: the centre cell (row, col N//2)
SUN_DEG = 0.03  #: paper Sun vs DE421 (0.02°) + two refraction formulas above 10° (< 0.01°)
MOON_DEG = 0.25  #: paper topocentric Moon vs DE421 (MODEL-NOTES p99 0.2°) + refraction
FRACTION = 0.002  #: tests/test_ephemeris_de421.py FRACTION_MAX
PHASE_DEG = 0.19  #: tests/test_ephemeris_de421.py PHASE_MAX
UT1_UTC_D = 1.0 / 86400.0  #: |UT1 − UTC| < 0.9 s: the header's UT Julian date vs Skyfield's UT1 [d]


@pytest.fixture(scope="module")
def de421():
    with warnings.catch_warnings():  # "finals2000A.all has expired": the built-in ΔT is used
        warnings.simplefilter("ignore")
        load = skyfield_api.Loader(skyfield_data.get_skyfield_data_path())
        return load("de421.bsp"), load.timescale(builtin=True)


def _sky(de421, t):
    """(sun alt, az, moon alt, az [deg], fraction, phase angle [deg]) from DE421, apparent, refracted."""
    eph, _ = de421
    site = eph["earth"] + skyfield_api.wgs84.latlon(CENTRE[0], CENTRE[1], elevation_m=0.0)
    out = []
    for body in ("sun", "moon"):
        alt, az, _ = site.at(t).observe(eph[body]).apparent().altaz(temperature_C=10.0, pressure_mbar=1010.0)
        out += [alt.degrees, az.degrees]
    return (*out, almanac.fraction_illuminated(eph, "moon", t), almanac.phase_angle(eph, "moon", t).degrees)


def _separation_deg(alt1, az1, alt2, az2):
    a1, z1, a2, z2 = (math.radians(v) for v in (alt1, az1, alt2, az2))
    c = math.sin(a1) * math.sin(a2) + math.cos(a1) * math.cos(a2) * math.cos(z1 - z2)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


@pytest.fixture
def run(de421, tmp_path_factory):
    """A run at three uneven instants of 2026-06-21 picked from DE421: the Sun up and the Moon
    down, both up, and night (each source > 10° from the horizon).  Function-scoped, and all
    checks in one test: mutmut maps code to the tests that ran it, and a module-scoped
    fixture's work would be credited to the first test only."""
    _, ts = de421
    hours = np.arange(0, 24)
    t = ts.utc(2026, 6, 21, hours)
    sun_alt, _, moon_alt, *_ = _sky(de421, t)
    picks = [int(np.flatnonzero((sun_alt > 20) & (moon_alt < -10))[0]),
             int(np.flatnonzero((sun_alt > 20) & (moon_alt > 10))[0]),
             int(np.flatnonzero(sun_alt < -12)[0])]
    picks = sorted(set(picks))
    assert len(picks) == 3
    times = [f"2026-06-21T{int(hours[i]):02d}:00:00Z" for i in picks]
    folder = tmp_path_factory.mktemp("headers")
    make_dem(folder / "dem.tif", n=N)
    cfg = write_cfg(folder, output="path: out/stack.exr\nsummary: {thresholds_lux: [1.0, 1.0e9]}",
                    scene="{preset: planning}", times="[" + ", ".join(times) + "]")
    from geoillum.pipeline import job
    from geoillum.io.exr import read_exr_headers

    job.run_job(load_config(cfg), progress=False)
    import geoillum

    ds = geoillum.open_stack(folder / "out" / "stack.exr")
    headers = [h for h in read_exr_headers(folder / "out" / "stack.exr") if "geoillum:time" in h]
    return {"times": times, "hours": [int(hours[i]) for i in picks], "headers": headers, "ds": ds}


def _each_part_says_when_it_is_and_where_the_sun_and_moon_are(run, de421):
    _, ts = de421
    assert [h["geoillum:time"] for h in run["headers"]] == run["times"]
    for h, hour in zip(run["headers"], run["hours"]):
        t = ts.utc(2026, 6, 21, hour)
        sun_alt, sun_az, moon_alt, moon_az, fraction, phase = (float(v) for v in _sky(de421, t))
        where = f"{h['geoillum:time']}: header {h}"
        assert abs(float(np.ravel(h["geoillum:julian_date"])[0]) - t.ut1) <= UT1_UTC_D, where
        assert _separation_deg(h["geoillum:sun_altitude_deg"], h["geoillum:sun_azimuth_deg"], sun_alt, sun_az) \
            <= SUN_DEG, (sun_alt, sun_az, where)
        assert abs(h["geoillum:sun_altitude_deg"] - sun_alt) <= SUN_DEG, where
        assert _separation_deg(h["geoillum:moon_altitude_deg"], h["geoillum:moon_azimuth_deg"], moon_alt, moon_az) \
            <= MOON_DEG, (moon_alt, moon_az, where)
        assert abs(h["geoillum:moon_fraction"] - fraction) <= FRACTION, (fraction, where)
        assert abs(h["geoillum:moon_phase_angle_deg"] - phase) <= PHASE_DEG, (phase, where)


def _the_time_coordinates_of_the_stack_are_the_headers(run):
    ds = run["ds"]
    for k, h in enumerate(run["headers"]):
        for name in ("julian_date", "sun_altitude_deg", "sun_azimuth_deg", "moon_altitude_deg", "moon_azimuth_deg",
                     "moon_fraction", "moon_phase_angle_deg"):
            assert float(ds[name].values[k]) == float(np.ravel(h[f"geoillum:{name}"])[0]), (name, k)


def _the_stages_a_part_lists_are_those_that_lit_it(run):
    ds = run["ds"]
    for k, h in enumerate(run["headers"]):
        ran = set(h["geoillum:sources"].split(","))
        skipped = json.loads(h["geoillum:skipped"])
        assert not ran & set(skipped), h
        sun_up, moon_up = h["geoillum:sun_altitude_deg"] > 0, h["geoillum:moon_altitude_deg"] > 0
        for source, up in (("sun", sun_up), ("moon", moon_up)):
            lux = ds[f"{source}.lux"].values[k]
            if up:
                assert source in ran and np.any(lux > 0), (source, h)  # a slope may face away
            else:
                assert source not in ran and "below the horizon" in skipped[source], (source, h)
                assert np.all(lux == 0.0), (source, h)
        assert "stars" in ran and np.all(ds["stars.lux"].values[k] > 0), h  # airglow: never negligible here
        assert ("sun.sky" in ran) == (h["geoillum:sun_altitude_deg"] > -18.0 - 1.0) or "sun.sky" in skipped, h


def _summary_hours_are_the_midpoint_rule_over_uneven_steps(run):
    ds = run["ds"]
    t = np.array(run["hours"], dtype=np.float64)
    edges = np.concatenate([[t[0]], 0.5 * (t[1:] + t[:-1]), [t[-1]]])
    stands_for = np.diff(edges)  # [h]
    total = ds["total.lux"].values.astype(np.float64)
    below = (total < 1.0).astype(np.float64)
    expect_below = np.tensordot(stands_for, below, axes=1)
    np.testing.assert_allclose(ds["summary.hours_below_1lux"].values, expect_below, rtol=0, atol=1e-5)
    np.testing.assert_allclose(ds["summary.hours_above_1lux"].values, t[-1] - t[0] - expect_below, rtol=0, atol=1e-5)
    # every cell is below 1e9 lx throughout: the whole span, first to last instant
    assert np.all(ds["summary.hours_below_1e+09lux"].values == np.float32(t[-1] - t[0]))
    assert expect_below.max() > 0 and expect_below.min() < t[-1] - t[0]  # both outcomes occur


def _the_headers_agree_with_point_for_the_same_scene(run):
    """The run's sky at the centre is `geoillum point`'s for the same scene (planning: Delta T,
    parallax, refraction on), place (the centre cell at 0 m) and instants, to float noise: both
    front ends wire the scene's options into the ephemeris alike (Delta T moves the Moon by
    ~0.01°, far inside the DE421 tolerances above)."""
    from geoillum.pipeline.point import illuminate_point

    pt = illuminate_point([h["geoillum:time"] for h in run["headers"]], CENTRE[0], CENTRE[1], preset="planning")
    for k, h in enumerate(run["headers"]):
        for body in ("sun", "moon"):
            for what in ("altitude", "azimuth"):
                got = float(np.ravel(h[f"geoillum:{body}_{what}_deg"])[0])
                want = float(pt[f"{body}.{what}_deg"].values[k])
                assert abs(got - want) <= 1e-6, (h["geoillum:time"], body, what, got, want)


def test_a_run_says_when_and_where_each_part_is_what_lit_it_and_how_long_it_lasted(run, de421):
    _each_part_says_when_it_is_and_where_the_sun_and_moon_are(run, de421)
    _the_headers_agree_with_point_for_the_same_scene(run)
    _the_time_coordinates_of_the_stack_are_the_headers(run)
    _the_stages_a_part_lists_are_those_that_lit_it(run)
    _summary_hours_are_the_midpoint_rule_over_uneven_steps(run)


def test_each_instant_stands_for_half_the_gaps_to_its_neighbours():
    """job.durations_h: the midpoint rule [h]; a single instant stands for no time."""
    from geoillum.pipeline.job import durations_h

    assert durations_h(np.array([2461000.25])).tolist() == [0.0]
    np.testing.assert_allclose(durations_h(np.array([0.0, 1.0 / 24.0])), [0.5, 0.5], rtol=1e-12)
    np.testing.assert_allclose(durations_h(np.array([0.0, 1.0, 3.0]) / 24.0), [0.5, 1.5, 1.0], rtol=1e-12)
    assert durations_h(np.array([])).size == 0
    # float32 Julian dates (exact here: 0.25 d apart) are computed in float64: the midpoints
    # 2461000.125 and .375 do not exist in float32 (its spacing is 0.25 d near 2.46e6)
    np.testing.assert_array_equal(durations_h(np.array([2461000.0, 2461000.25, 2461000.5], dtype=np.float32)),
                                  [3.0, 6.0, 3.0])


def _night_of_matches_the_almanac_at(de421, folder, site_lat, site_lon, date, tz):
    """Run ``times: {night_of: DATE}`` on the DEM in ``folder``; its first instant must be sunset at
    (site_lat, site_lon) by Skyfield's almanac on DE421 (USNO −0.833°), its last the next sunrise."""
    from geoillum.pipeline import job
    from geoillum.io.exr import read_exr_headers

    eph, ts = de421
    cfg = write_cfg(folder, times=f"{{night_of: {date}, step: 1h, timezone: '{tz}'}}")
    job.run_job(load_config(cfg), progress=False)
    jd = [float(np.ravel(h["geoillum:julian_date"])[0]) for h in read_exr_headers(folder / "out" / "stack.exr")
          if "geoillum:time" in h]
    site = skyfield_api.wgs84.latlon(site_lat, site_lon)
    y, m, d = (int(v) for v in date.split("-"))
    t, up = almanac.find_discrete(ts.utc(y, m, d - 1, 12), ts.utc(y, m, d + 1, 12), almanac.sunrise_sunset(eph, site))
    t0 = jd[0] - 0.5
    k = min((i for i, u in enumerate(up) if not u), key=lambda i: abs(float(t.ut1[i]) - t0))
    sunset, sunrise = float(t.ut1[k]), float(t.ut1[list(up).index(True, k)])
    tol = 6.0 / 86400.0  # 2 s seen: the paper's Sun series (~0.01°) is ~3 s of time here
    assert abs(jd[0] - sunset) <= tol, ((jd[0] - sunset) * 86400.0, "s")
    assert abs(jd[-1] - sunrise) <= tol, ((jd[-1] - sunrise) * 86400.0, "s")  # the night's last instant is sunrise
    np.testing.assert_allclose(np.diff(jd)[:-1], 1.0 / 24.0, atol=1e-9)  # hourly from sunset
    assert 0.0 < jd[-1] - jd[-2] <= 1.0 / 24.0


def test_a_night_of_run_spans_sunset_to_sunrise_at_the_tile(de421, tmp_path):
    """``times: {night_of: DATE}`` in a run: the first instant is sunset at the tile's centre
    (Skyfield's almanac on DE421, the USNO −0.833° convention), then every step, and the last is
    the next sunrise, on a tile at 100°E, where a sunset for another longitude would be hours
    off.  The tile is 1.25° a side (25 cells of 0.05°): sunset a third of the way across instead
    of at the centre would be about 50 s off."""
    n, cell = 25, 0.05  # odd: the centre cell's centre is the tile's centre
    make_dem(tmp_path / "dem.tif", n=n, lat0=46.5, lon0=100.0, cell_deg=cell)
    _night_of_matches_the_almanac_at(de421, tmp_path, 46.5 - n * cell / 2, 100.0 + n * cell / 2,
                                     "2026-06-21", "+07:00")


def test_a_night_of_run_on_a_polar_stereographic_tile_is_timed_at_its_centre(de421, tmp_path):
    """The same on a projected tile (Antarctic polar stereographic, 62°S on the 45°E diagonal,
    25 cells of 5 km), where latitude and longitude change along both rows and columns: the
    centre's latitude from another column, or its longitude from another row, is tens of
    seconds off in sunset."""
    import rasterio
    from affine import Affine
    from pyproj import Transformer

    n, cell = 25, 5000.0
    x, y = Transformer.from_crs("EPSG:4326", "EPSG:3031", always_xy=True).transform(45.0, -62.0)
    z = np.full((n, n), 20.0, dtype=np.float32)
    with rasterio.open(tmp_path / "dem.tif", "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:3031", transform=Affine(cell, 0.0, x - n * cell / 2, 0.0, -cell, y + n * cell / 2),
                       nodata=-9999.0) as ds:
        ds.write(z, 1)
    lon, lat = Transformer.from_crs("EPSG:3031", "EPSG:4326", always_xy=True).transform(x, y)  # the centre
    _night_of_matches_the_almanac_at(de421, tmp_path, lat, lon, "2026-06-21", "+03:00")