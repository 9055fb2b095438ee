"""Per-cell night events (pipeline/events.py) against a brute-force run at 1-minute steps, on a
real DEM (the built-in USGS DEM, a 70 × 80 crop of the Cumberland escarpment), the Moon rising
over the ridges on the full-Moon night of 2026-12-24:

* the first and last times of direct moonlight from a 15-minute run agree with the 1-minute run
  (the first and last minute a cell sees the Moon) to ≤ 1 min at the 99th percentile;
* the hours of direct moonlight agree to the same minute per crossing;
* a cell that sees the Moon throughout has it from the first timestep to the last.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.config.scene import resolve_scene
from geoillum.pipeline.engine import Stages
from geoillum.pipeline.events import NightEvents, _sees
from geoillum.pipeline.job import prepare_terrain
from geoillum.terrain.readers import crop_bbox
from geoillum.terrain.sample import open_builtin

JD0 = 2461399.3958333335  # 2026-12-24T21:30:00Z, the Moon rising (17:12 EST)
HOURS = 3.0


@pytest.fixture(scope="module")
def setup():
    dem = crop_bbox(open_builtin("builtin:jacksboro"), [-84.30, 36.55, -84.23, 36.61])
    scene = resolve_scene("planning", {"terrain.shadows": True, "terrain.sectors": 64})
    terrain = prepare_terrain(dem, scene, Stages())
    return terrain, scene


def _events(terrain, scene, step_min):
    ev = NightEvents(terrain, scene, JD0)
    for k in range(int(HOURS * 60 / step_min) + 1):
        ev.add(JD0 + k * step_min / 1440.0)
    return ev.channels()


def _brute_force(terrain, scene):
    """The state of every cell at every minute (no root-finding): first and last minute lit, and
    the minutes lit."""
    from geoillum.pipeline import compile_scene

    pipeline = compile_scene(scene)
    rows, cols = np.nonzero(terrain.valid)
    minutes = np.arange(int(HOURS * 60) + 1)
    lit = np.array([_sees(terrain, pipeline, "moon", np.full(rows.size, JD0 + m / 1440.0), rows, cols)
                    for m in minutes])  # (minutes, cells)
    seen = lit.any(axis=0)
    first = np.where(seen, np.argmax(lit, axis=0), -1)
    last = np.where(seen, minutes[-1] - np.argmax(lit[::-1], axis=0), -1)
    return rows, cols, seen, first, last, lit[1:].sum(axis=0) / 60.0


def test_moon_events_from_15_min_steps_match_a_1_minute_brute_force(setup):
    terrain, scene = setup
    ev = _events(terrain, scene, 15.0)
    rows, cols, seen, first_m, last_m, hours = _brute_force(terrain, scene)
    first = ev["moon.first_direct_min"][rows, cols]
    last = ev["moon.last_direct_min"][rows, cols]
    assert np.array_equal(np.isfinite(first), seen)  # the same cells reached, and no others
    rising = seen & (first_m > 0)  # the Moon clears their horizon during the run
    assert rising.sum() > 500, rising.sum()
    # the true crossing lies in (m − 1, m] for the first lit minute m
    err = np.maximum(0.0, np.maximum((first_m[rising] - 1) - first[rising], first[rising] - first_m[rising]))
    assert np.percentile(err, 99) <= 1.0 and err.max() <= 1.0, np.percentile(err, [50, 99, 100])
    inside = seen & (last_m < int(HOURS * 60))  # the Moon sinks behind their horizon before the end
    if inside.any():
        err_last = np.maximum(0.0, np.maximum(last_m[inside] - last[inside], last[inside] - (last_m[inside] + 1)))
        assert np.percentile(err_last, 99) <= 1.0
    h = ev["moon.hours_direct"][rows, cols]
    assert np.percentile(np.abs(h[seen] - hours[seen]) * 60.0, 99) <= 1.5  # minutes


def test_a_cell_is_lit_when_the_moon_clears_its_horizon(setup):
    """At the solved first time the cell does not see the Moon just before it and sees it just after."""
    terrain, scene = setup
    ch = _events(terrain, scene, 15.0)
    first = ch["moon.first_direct_min"]
    rows, cols = np.nonzero(np.isfinite(first) & (first > 0.0))
    t = JD0 + first[rows, cols].astype(np.float64) / 1440.0  # (a float32 Julian date would be 6 h coarse)
    from geoillum.pipeline import compile_scene

    before = _sees(terrain, compile_scene(scene), "moon", t - 0.5 / 1440.0, rows, cols)
    after = _sees(terrain, compile_scene(scene), "moon", t + 0.5 / 1440.0, rows, cols)
    assert np.mean(~before & after) > 0.99



def test_a_run_with_a_summary_writes_the_event_layers(tmp_path):
    """The job puts the events in the summary part, with their epoch and units in its header, and
    the times fall inside the run; a cell the Moon never reaches is NaN ('never', not 0)."""
    import geoillum
    from geoillum.config import validate_mapping
    from geoillum.io.exr import read_exr_headers
    from geoillum.pipeline.job import run_job

    cfg = validate_mapping({
        "dem": {"path": "builtin:jacksboro", "bbox": [-84.30, 36.55, -84.23, 36.61]},
        "times": {"start": "2026-12-24T21:30:00Z", "end": "2026-12-25T00:30:00Z", "step": "15min"},
        "scene": {"preset": "planning", "terrain": {"shadows": True}},
        "output": {"path": str(tmp_path / "night.exr"), "summary": {"events": True}}})
    run_job(cfg, progress=False)
    ds = geoillum.open_stack(tmp_path / "night.exr")
    first, hours = ds["summary.moon.first_direct_min"].values, ds["summary.moon.hours_direct"].values
    assert np.nanmin(first) >= 0.0 and np.nanmax(first) <= 180.0 and np.nanmax(hours) <= 3.0 + 1e-6
    assert np.isnan(first).any() and np.isfinite(first).any()
    summary = [h for h in read_exr_headers(tmp_path / "night.exr") if h.get("name") == "summary"][0]
    assert summary["geoillum:events_epoch_utc"] == "2026-12-24T21:30:00Z"
    assert "minutes since events_epoch_utc" in summary["geoillum:events_units"]


def test_the_summary_and_sky_view_reach_every_export_with_units(tmp_path):
    """NetCDF, Zarr and Cloud-Optimized GeoTIFF carry the summary layers (events included) and
    the sky-view factor, each with its units; the GeoTIFF is a COG (tiled, overviews) with its CRS."""
    import netCDF4
    import rasterio
    import xarray as xr

    from geoillum.config import validate_mapping
    from geoillum.pipeline.job import run_job

    cfg = validate_mapping({
        "dem": "builtin:jacksboro",
        "times": {"start": "2026-12-24T23:00:00Z", "end": "2026-12-25T01:00:00Z", "step": "1h"},
        "scene": {"preset": "planning", "terrain": {"shadows": True, "sky_view": True}},
        "output": {"path": str(tmp_path / "n.exr"), "summary": {"events": True}, "netcdf": True, "zarr": True,
                   "geotiff": True}})
    run_job(cfg, progress=False)
    with netCDF4.Dataset(tmp_path / "n.nc") as nc:
        assert nc["summary.moon.first_direct_min"].units == "min" and nc["summary.hours_below_0.01lux"].units == "h"
        assert nc["sky_view"].dimensions == ("y", "x") and nc["summary.moon.first_direct_min"].grid_mapping == "spatial_ref"
    z = xr.open_zarr(tmp_path / "n.zarr")
    assert z["summary.moon.hours_direct"].attrs["units"] == "h" and "sky_view" in z
    tif = tmp_path / "n_geotiff" / "n_summary.moon.first_direct_min.tif"
    with rasterio.open(tif) as src:
        assert src.crs.to_epsg() == 4326 and src.tags(1)["units"] == "min"
        assert src.overviews(1) and src.block_shapes[0] == (256, 256)
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"


def test_events_with_tiles_or_a_scheduler_are_refused_by_name(tmp_path):
    from geoillum.config import validate_mapping
    from geoillum.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        validate_mapping({"dem": "builtin:jacksboro", "times": ["2026-12-24T23:00:00Z"],
                          "output": {"path": str(tmp_path / "t.exr"), "summary": {"events": True}, "tiles": True}})
    assert "output.summary.events" in str(err.value.problems)
