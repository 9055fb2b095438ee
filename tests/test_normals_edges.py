"""Normals on grids and dtypes at the edge of what readers produce: columns running west (a
transform with a < 0), half-float elevations, float32 spacing and convergence.

The reference for each is the same surface given the ordinary way (columns east, float64
inputs): a mirrored or re-typed copy of a DEM describes the same ground, so its normals, slope
and aspect at each place must be the same.
"""
from __future__ import annotations

import importlib

import numpy as np
import pytest

from geoillum.accuracy.harness import make_dem
from geoillum.terrain import normals
from geoillum.terrain.readers import build_dem

normals_module = importlib.import_module("geoillum.terrain.normals")
VARS = ("normal_east", "normal_north", "normal_up", "slope_deg", "aspect_deg")


def _surface(ny=30, nx=40):
    yy, xx = np.mgrid[0:ny, 0:nx]
    return 300.0 + 4.0 * xx + 1.5 * yy + 20.0 * np.sin(xx / 5.0) * np.cos(yy / 7.0)


@pytest.mark.parametrize("crs, west, north, cell", [("EPSG:4326", 8.0, 46.0, 1.0 / 1200),
                                                     ("EPSG:32632", 500000.0, 5200000.0, 30.0)])
def test_columns_running_west_give_the_same_ground_normals(crs, west, north, cell):
    """A DEM stored east-to-west (negative x pixel size, as some rasters are) is the same ground as
    its east-up twin: normals, slope and aspect match cell for cell, the east component included."""
    z = _surface()
    east_up = make_dem(z, west_deg=west, north_deg=north, dx_deg=cell, dy_deg=cell, crs=crs)
    east = west + cell * z.shape[1]
    mirrored = build_dem(np.ascontiguousarray(z[:, ::-1], dtype=np.float32),
                         transform=(-cell, 0.0, east, 0.0, -cell, north), crs=crs, registration="area",
                         source="in-memory", nodata=np.nan, check_empty=False)
    np.testing.assert_allclose(mirrored["x"].values[::-1], east_up["x"].values, rtol=1e-12)
    want, got = normals(east_up), normals(mirrored)
    assert np.abs(want["normal_east"].values).max() > 0.05  # the surface does tilt east-west
    for v in VARS:
        np.testing.assert_allclose(got[v].values[:, ::-1], want[v].values, rtol=2e-6, atol=2e-5, err_msg=v)


def test_half_float_elevations_are_computed_in_float64():
    """float16 (a half-float EXR or NetCDF elevation) is widened like any non-float32 dtype: the
    result is the float64 result of the same values."""
    z16 = _surface().astype(np.float16)
    want = normals_module.normals_array(z16.astype(np.float64), 30.0, 30.0)
    got = normals_module.normals_array(z16, 30.0, 30.0)
    for v, a, b in zip(VARS, got, want):
        np.testing.assert_array_equal(a, b, err_msg=v)


def test_float32_convergence_is_computed_in_float64():
    """A float32 convergence field rotates the normals by exactly its float32 values (widened
    first), not by float32-rounded sines and cosines: float64 outputs show the difference."""
    z = _surface()
    conv32 = np.linspace(-3.0, 3.0, z.size).reshape(z.shape).astype(np.float32)
    want = normals_module.normals_array(z, 30.0, 30.0, conv32.astype(np.float64), out_dtype=np.float64)
    got = normals_module.normals_array(z, 30.0, 30.0, conv32, out_dtype=np.float64)
    for v, a, b in zip(VARS, got, want):
        np.testing.assert_array_equal(a, b, err_msg=v)
