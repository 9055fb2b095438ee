"""Terrain-aware rise and set (``geoillum almanac --dem``): a point in a round valley whose rim
stands 600 m high at 3 km in every direction.

* the horizon profile (terrain/point_horizon.py) is the rim's elevation angle, atan((600 m −
  the curvature drop) / distance), in every azimuth, to the sampling's half-cell step;
* with that constant horizon, the terrain sunrise and sunset, moonrise and moonset are Skyfield's
  (JPL DE421) risings and settings over a horizon at the altitude where the upper limb,
  refracted (Bennett), touches the rim: within 1 min (Sun) and 2 min (Moon), over 20 days.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.accuracy.harness import make_dem
from geoillum.astro import almanac as al
from geoillum.astro.coordinates import refraction_deg
from geoillum.terrain.geometry import curvature_drop_m
from geoillum.terrain.point_horizon import horizon_profile_deg

LAT, LON = 46.5, 9.0
RIM_M, RADIUS_M, CELL_M, HALF = 600.0, 3000.0, 25.0, 200  #: a 10 km square of 25 m cells


@pytest.fixture(scope="module")
def valley():
    from pyproj import Transformer

    x0, y0 = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(LON, LAT)
    n = 2 * HALF + 1
    xx, yy = np.meshgrid((np.arange(n) - HALF) * CELL_M, (HALF - np.arange(n)) * CELL_M)
    z = np.where(np.hypot(xx, yy) >= RADIUS_M, RIM_M, 0.0)
    dem = make_dem(z, west_deg=x0 - (HALF + 0.5) * CELL_M, north_deg=y0 + (HALF + 0.5) * CELL_M,
                   dx_deg=CELL_M, dy_deg=CELL_M, crs="EPSG:32632")
    return dem, horizon_profile_deg(dem, LAT, LON, max_distance_m=4500.0)


def test_the_rim_is_the_horizon_in_every_azimuth(valley):
    _, (az, h) = valley
    want = math.degrees(math.atan2(RIM_M - float(curvature_drop_m(RADIUS_M, lat_deg=LAT)), RADIUS_M))
    # the first sample on the rim's top is within a cell (and a UTM scale factor) beyond 3 km
    low = math.degrees(math.atan2(RIM_M - 1.0, RADIUS_M + 2 * CELL_M))
    assert az.size == 360 and np.all(h <= want + 1e-6) and np.all(h >= low), (h.min(), h.max(), want)


def _skyfield_events(level_sun, level_moon, jd0, days):
    from skyfield import almanac
    from skyfield.api import wgs84

    from build_de421_reference import load_de421

    eph, ts = load_de421()
    observer = eph["earth"] + wgs84.latlon(LAT, LON)
    t0, t1 = ts.ut1_jd(jd0), ts.ut1_jd(jd0 + days)
    out = {}
    for name, level in (("sun", level_sun), ("moon", level_moon)):
        for kind, fn in (("terrain_rise", almanac.find_risings), ("terrain_set", almanac.find_settings)):
            t, real = fn(observer, eph[name], t0, t1, horizon_degrees=level)
            out[f"{name}.{kind}"] = np.array([x for x, r in zip(t.ut1, real) if r])
    return out


def _centre_altitude(rim_deg, semidiameter_deg):
    """The geometric altitude of the centre at which the refracted upper limb touches the rim."""
    alt = rim_deg - semidiameter_deg
    for _ in range(20):
        alt = rim_deg - semidiameter_deg - float(refraction_deg(alt, model="bennett"))
    return alt


def test_terrain_rise_and_set_are_skyfields_over_the_rim(valley):
    _, (az, h) = valley
    rim = float(np.median(h))
    jd0, days = 2461398.5, 20  # 2026-12-24 .. 2027-01-13: a lunation's worth of Moon
    ours = al.find_events(LAT, LON, jd0, jd0 + days, horizon=(az, h))
    # the Moon's semi-diameter changes with its distance (±7 %): take the mean, 15.5'
    ref = _skyfield_events(_centre_altitude(rim, al.SUN_SEMIDIAMETER_DEG),
                           _centre_altitude(rim, 15.5 / 60.0), jd0, days)
    for kind, want in ref.items():
        got = ours[kind]
        assert got.size == want.size and want.size >= 10, (kind, got.size, want.size)
        err_min = np.abs(got - want) * 1440.0
        limit = 1.0 if kind.startswith("sun") else 2.0
        assert err_min.max() <= limit, (kind, err_min.max())
    # the terrain delays the sunrise and advances the sunset against the flat horizon
    assert np.all(ours["sun.terrain_rise"] > ours["sun.rise"]) and np.all(ours["sun.terrain_set"] < ours["sun.set"])


def test_a_point_outside_the_dem_is_a_clear_error(valley):
    from geoillum.errors import InputError

    dem, _ = valley
    with pytest.raises(InputError, match="outside"):
        horizon_profile_deg(dem, LAT + 1.0, LON)


def test_a_lake_hides_nothing_and_a_summit_sees_the_sea_level_horizon(valley):
    from geoillum.terrain.geometry import radius_of_curvature_m

    dem, (_, h) = valley
    lake = dem.copy(data=np.where((np.abs(dem.x.values[None, :] - float(dem.x[HALF])) < 1500.0)
                                  & (dem.y.values[:, None] > float(dem.y[HALF]) + 500.0)
                                  & (dem.y.values[:, None] < float(dem.y[HALF]) + 2500.0), np.nan, dem.values))
    _, h_lake = horizon_profile_deg(lake, LAT, LON, max_distance_m=4500.0)  # a lake between the point and the rim
    np.testing.assert_allclose(h_lake, h, atol=1e-9)
    r_m = np.hypot(*np.meshgrid(dem.x - dem.x[HALF], dem.y - dem.y[HALF]))
    summit = dem.copy(data=np.maximum(2000.0 - 0.5 * r_m, 0.0).astype(np.float32))
    az, h_top = horizon_profile_deg(summit, LAT, LON, max_distance_m=4500.0)  # a 2 km cone (27° slopes)
    r = radius_of_curvature_m(LAT, az)
    np.testing.assert_allclose(h_top, -np.degrees(np.arccos(r / (r + 2000.0))), rtol=1e-9)


def test_the_cli_gives_terrain_times_with_dem(valley, tmp_path, capsys):
    import json

    import rasterio
    from affine import Affine

    from geoillum.cli import main

    dem, _ = valley
    path = tmp_path / "valley.tif"
    with rasterio.open(path, "w", driver="GTiff", width=dem.shape[1], height=dem.shape[0], count=1, dtype="float32",
                       crs="EPSG:32632", transform=Affine(*dem.attrs["transform"])) as dst:
        dst.write(np.asarray(dem.values, dtype=np.float32), 1)
    assert main(["almanac", "--lat", str(LAT), "--lon", str(LON), "--date", "2026-12-24", "--dem", str(path),
                 "--max-distance-km", "4.5", "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)["days"][0]["events"]
    assert ev["sun.terrain_rise"][0]["utc"] > ev["sun.rise"][0]["utc"]
    assert ev["sun.terrain_set"][0]["utc"] < ev["sun.set"][0]["utc"]
