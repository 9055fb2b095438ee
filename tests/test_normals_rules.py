"""Bad arguments to :func:`geoillum.normals` get an InputError that names what is wrong and how
to fix it (the project's rule for user errors), found by issue 13's mutation run."""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.accuracy.harness import make_dem
from geoillum.errors import InputError
from geoillum.terrain import cell_geometry, normals


def _dem(ny=5, nx=6):
    return make_dem(np.arange(ny * nx, dtype=float).reshape(ny, nx), west_deg=8.0, north_deg=46.0)


def test_a_plain_array_is_refused_with_its_type_named():
    with pytest.raises(InputError, match=r"dem must be an xarray.DataArray with dims \('y', 'x'\) from "
                                         r"geoillum.open_dem, got ndarray None; use DataArray.transpose"):
        normals(np.zeros((4, 4)))


def test_transposed_dims_are_refused_with_the_dims_named():
    dem = _dem().transpose("x", "y")
    with pytest.raises(InputError, match=r"got DataArray \('x', 'y'\); use DataArray.transpose\('y', 'x'\)"):
        normals(dem)


def test_a_geometry_of_another_dem_is_refused_with_both_shapes():
    geom = cell_geometry(_dem(4, 6))
    with pytest.raises(InputError, match=r"geometry has shape \(4, 6\), dem has \(5, 6\); compute it with "
                                         r"cell_geometry\(dem\) for this DEM"):
        normals(_dem(5, 6), geometry=geom)


def test_each_output_carries_its_documented_unit():
    ds = normals(_dem())
    want = {"normal_east": "1", "normal_north": "1", "normal_up": "1", "slope_deg": "deg", "aspect_deg": "deg"}
    assert {k: ds[k].attrs["units"] for k in want} == want
    assert ds["aspect_deg"].attrs["convention"] == "clockwise from true north, downslope direction"


@pytest.mark.parametrize("south_up", [False, True])
def test_a_square_geographic_dem_takes_each_row_s_own_spacing(south_up):
    """Geographic spacings are per row (dims ``(y,)``): on a square DEM at 70°N they must apply
    along the rows (dx shrinks with cos φ row by row), not along the columns, which a square
    grid would broadcast silently. The wrapper equals the kernel given the spacings as columns,
    with the grid's own row direction (a south-up grid too)."""
    from geoillum.terrain.normals import normals_array
    from geoillum.terrain.readers import build_dem

    rng = np.random.default_rng(4)
    n, cell = 8, 1.0 / 120  # 30″ cells: dx changes by ~3 % from row to row at 70°N
    z = (rng.normal(size=(n, n)) * 40.0).astype(np.float32)
    transform = (cell, 0.0, 20.0, 0.0, cell, 70.0) if south_up else (cell, 0.0, 20.0, 0.0, -cell, 70.0 + n * cell)
    dem = build_dem(z, transform=transform, crs="EPSG:4326", registration="area", source="test",
                    nodata=np.nan, check_empty=False)
    geom = cell_geometry(dem)
    assert geom["dx_m"].dims == ("y",)
    got = normals(dem, geometry=geom)
    want = normals_array(z, geom["dx_m"].values[:, None], geom["dy_m"].values[:, None], 0.0,
                         x_sign=1.0, y_sign=1.0 if south_up else -1.0, method="horn")
    for name, arr in zip(("normal_east", "normal_north", "normal_up", "slope_deg", "aspect_deg"), want):
        np.testing.assert_array_equal(got[name].values, arr, err_msg=name)
    # and the north component has the sign of the terrain falling to the north, whichever way rows run
    ramp = build_dem(np.repeat(np.arange(n, dtype=np.float32)[:, None] * 10.0, n, axis=1), transform=transform,
                     crs="EPSG:4326", registration="area", source="ramp", nodata=np.nan, check_empty=False)
    north = normals(ramp)["normal_north"].values[1:-1, 1:-1]
    rows_go_south = not south_up  # z grows with the row index: southward on a north-up grid
    assert np.all(north > 0) if rows_go_south else np.all(north < 0)


def test_every_documented_form_of_the_spacing_gives_the_same_normals():
    """dx_m/dy_m as a scalar, a per-row 1-D array, a (ny, 1) column, a full (ny, nx) grid or a
    list: the same normals as the full grid of the same values."""
    from geoillum.terrain.normals import normals_array

    rng = np.random.default_rng(9)
    ny, nx = 7, 9
    z = rng.normal(size=(ny, nx)) * 30.0
    row_dx = np.linspace(20.0, 25.0, ny)
    full = normals_array(z, np.repeat(row_dx[:, None], nx, axis=1), np.full((ny, nx), 30.0))
    for dx in (row_dx, row_dx[:, None], list(row_dx)):
        for dy in (30.0, np.full(ny, 30.0), np.full((ny, 1), 30.0), [30.0] * ny):
            for a, b in zip(normals_array(z, dx, dy), full):
                np.testing.assert_array_equal(a, b)
    flat = normals_array(z, 22.0, 30.0)
    for a, b in zip(flat, normals_array(z, np.full((ny, nx), 22.0), np.full((ny, nx), 30.0))):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("spelling, same", [("Horn", "horn"), (" horn1981 ", "horn"),
                                            ("Zevenbergen-Thorne", "zevenbergen_thorne"),
                                            ("zevenbergen thorne", "zevenbergen_thorne"), ("ZT", "zevenbergen_thorne")])
def test_method_names_are_read_loosely(spelling, same):
    from geoillum.terrain.normals import method_code, normals_array

    assert method_code(spelling) == method_code(same)
    z = np.random.default_rng(1).normal(size=(6, 6)) * 20.0
    for a, b in zip(normals_array(z, 30.0, 30.0, method=spelling), normals_array(z, 30.0, 30.0, method=same)):
        np.testing.assert_array_equal(a, b)


def test_the_default_method_is_horn_and_differs_from_zevenbergen_thorne():
    from geoillum.terrain.normals import normals_array

    z = np.random.default_rng(2).normal(size=(6, 6)) * 20.0
    horn = normals_array(z, 30.0, 30.0, method="horn")
    for a, b in zip(normals_array(z, 30.0, 30.0), horn):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(normals_array(z, 30.0, 30.0, method="zt")[0], horn[0])


@pytest.mark.parametrize("method, name", [("horn", "horn1981"), ("zevenbergen_thorne", "zevenbergenthorne1987")])
def test_the_output_names_its_method_and_frame_and_keeps_the_dem_s_attrs(method, name):
    dem = _dem()
    dem.attrs["units"] = "m"
    ds = normals(dem, method=method)
    assert ds.attrs["normals_method"] == name
    assert ds.attrs["frame"] == "true east-north-up of each cell"
    assert "units" not in ds.attrs  # the DEM's elevation unit is not the normals' unit
    assert ds.attrs["crs_wkt"] == dem.attrs["crs_wkt"] and ds.attrs["transform"] == dem.attrs["transform"]


def test_a_rotation_of_zero_is_no_rotation_and_one_degree_is():
    from geoillum.terrain.normals import normals_array

    z = np.random.default_rng(3).normal(size=(6, 7)) * 25.0
    plain = normals_array(z, 30.0, 30.0)
    for a, b in zip(normals_array(z, 30.0, 30.0, np.zeros((6, 7))), plain):
        np.testing.assert_array_equal(a, b)
    for deg in (1.0, np.degrees(1.0)):  # 1°, and 57.3° (1 rad: polar stereographic far from its meridian)
        e, n = normals_array(z, 30.0, 30.0, np.full((6, 7), deg))[:2]
        _check_rotation(plain, e, n, np.radians(deg))


def _check_rotation(plain, e, n, g):
    # true north γ clockwise of grid north: grid east = (cos γ, sin γ), grid north = (−sin γ, cos γ)
    # in true (east, north), so a grid-frame vector (e', n') is (e' cos γ − n' sin γ, e' sin γ + n' cos γ)
    np.testing.assert_allclose(e, plain[0] * np.cos(g) - plain[1] * np.sin(g), atol=2e-6)
    np.testing.assert_allclose(n, plain[0] * np.sin(g) + plain[1] * np.cos(g), atol=2e-6)
