"""The summary and event layers open in GDAL's own ``gdalinfo`` (no Python in between) from the
COG, NetCDF and Zarr exports with the DEM's CRS, bounds and units (issue 15's acceptance).
Skipped where gdal-bin is not installed (CI installs it)."""
from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

GDALINFO = shutil.which("gdalinfo")
LAYER = "summary.moon.first_direct_min"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from geoillum.config import validate_mapping
    from geoillum.pipeline.job import run_job

    out = tmp_path_factory.mktemp("gdal")
    cfg = validate_mapping({
        "dem": {"path": "builtin:jacksboro", "bbox": [-84.30, 36.55, -84.27, 36.58]},
        "times": {"start": "2026-12-24T22:00:00Z", "end": "2026-12-25T01:00:00Z", "step": "1h"},
        "scene": {"preset": "planning", "terrain": {"shadows": True}},
        "output": {"path": str(out / "n.exr"), "summary": {"events": True}, "netcdf": True, "zarr": True,
                   "geotiff": True}})
    run_job(cfg, progress=False)
    import geoillum

    return out, geoillum.open_stack(out / "n.exr")


@pytest.mark.skipif(GDALINFO is None, reason="gdalinfo (gdal-bin) is not installed")
@pytest.mark.parametrize("kind, name", [
    ("cog", "{out}/n_geotiff/n_summary.moon.first_direct_min.tif"),
    ("netcdf", 'NETCDF:"{out}/n.nc":summary.moon.first_direct_min'),
    ("zarr", 'ZARR:"{out}/n.zarr":/summary.moon.first_direct_min'),
    ("zarr hours", 'ZARR:"{out}/n.zarr":/summary.hours_below_0.01lux'),
])
def test_gdalinfo_sees_crs_bounds_and_units(run, kind, name):
    out, ds = run
    info = json.loads(subprocess.run([GDALINFO, "-json", name.format(out=out)], capture_output=True, text=True,
                                     check=True).stdout)
    assert "4326" in json.dumps(info.get("coordinateSystem", {})), kind
    assert info["size"] == [ds.sizes["x"], ds.sizes["y"]]
    gt = info["geoTransform"]
    west = float(ds["x"].values[0]) - 0.5 * gt[1]
    north = float(ds["y"].values[0]) - 0.5 * gt[5]
    np.testing.assert_allclose([gt[0], gt[3]], [west, north], atol=1e-9)
    unit = info["bands"][0].get("unit")  # GDAL's own unit type of the band
    assert unit == ("h" if "hours" in kind else "min"), (kind, info["bands"][0])


def test_every_exr_channel_carries_its_units(run):
    """Each part records its channels' units (``geoillum:units``), and ``open_stack`` puts them on
    every variable: lux, cd m-2, h, min, degree, m, 1."""
    from geoillum.io.cf import units_for

    _, ds = run
    for v in ds.data_vars:
        assert ds[v].attrs.get("units") == units_for(v), v
    assert ds["summary.moon.first_direct_min"].attrs["units"] == "min" and ds["luminance"].attrs["units"] == "cd m-2"
