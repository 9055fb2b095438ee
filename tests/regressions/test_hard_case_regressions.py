"""Failing examples found by tests/test_hard_cases.py and the accuracy study, kept as plain tests.

Each test names the property it broke and the example that broke it.  A test marked
``xfail(strict=True)`` documents a bug in code this suite does not own: it must keep failing
until the bug is fixed, and then the marker must go.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.pipeline.point import evaluate
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

TWILIGHT_REL_TOL = 1e-3  #: per-cell sky light vs the point chain at the same cell [-]


def _twilight_tile():
    """A flat 1° tile (46–47° N, 8–9° E) at an instant when the Sun is below the horizon everywhere."""
    dem = make_dem(np.zeros((41, 41)), west_deg=8.0, north_deg=47.0, dx_deg=1 / 41, dy_deg=1 / 41)
    jd = np.array([float(julian_date(2026, 12, 21, 16.25))])  # Sun ≈ −5° at the centre
    return dem, jd


def test_twilight_sky_is_per_cell_when_the_sun_is_down():
    dem, jd = _twilight_tile()
    scene = resolve_scene("planning", {"skip_negligible": False, "directions": "per_cell"})
    lit = light_dem(dem, scene, jd)
    assert "sun" not in lit.plan.timesteps[0].sources and "sun.sky" in lit.plan.timesteps[0].diffuse
    lat, lon = dem["y"].values, dem["x"].values
    for r, c in ((0, 0), (0, 40), (40, 0), (40, 40)):
        p = evaluate(scene, jd, np.array([lat[r]]), np.array([lon[c]]), np.zeros(1))
        got, want = float(lit.channels["total.lux"][0, r, c]), float(p["total_horizontal_lux"][0])
        assert abs(got / want - 1.0) <= TWILIGHT_REL_TOL, ((r, c), got, want)


def test_split_tile_flat_planning_example_without_twilight():
    """The example that first broke test_split_tile_mosaic_equals_whole (flat 9×11, planning, seed 0),
    with twilight off: the mosaic equals the whole tile."""
    z = np.full((9, 11), 522.6215)
    dem = make_dem(z, west_deg=-100.0, north_deg=40.0, dx_deg=1 / 1200, dy_deg=1 / 1200)
    scene = resolve_scene("planning", {"twilight.enabled": False, "skip_negligible": False})
    jd = np.array([2451545.0, 2451545.3, 2451545.7])
    whole = light_dem(dem, scene, jd).channels["total.lux"]
    left = light_dem(dem.isel(x=slice(0, 6)), scene, jd).channels["total.lux"]
    right = light_dem(dem.isel(x=slice(4, 11)), scene, jd).channels["total.lux"]
    mosaic = np.concatenate([left[:, :, :5], right[:, :, 1:]], axis=2)
    np.testing.assert_allclose(mosaic, whole, rtol=2e-7)


def test_coarse_grid_directions_with_the_moon_up_and_no_parallax():
    dem = make_dem(np.zeros((5, 6)), west_deg=8.0, north_deg=47.0, dx_deg=0.01, dy_deg=0.01)
    scene = resolve_scene("undeger2009", {"directions": "coarse_grid", "directions_grid_step": 2})
    jd = np.arange(2461200.0, 2461201.0, 1 / 24)  # a whole day: the Moon is up at some hour
    lit = light_dem(dem, scene, jd)
    assert np.all(np.isfinite(lit.channels["total.lux"]))
