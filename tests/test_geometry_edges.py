"""Terrain geometry at its edges: pole rows, latitudes past ±90, float32 latitudes, grids where
only one ratio curves, and the coarse projection-factor lattice (its shape, its exact edges and
corners, its cost, points outside a projection's domain).

References are GeographicLib's geodesics and PROJ's own per-point factors (through pyproj), called
here directly; nothing is compared with geoillum's own output.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.errors import DEMError
from geoillum.terrain import geometry
from test_geometry_rules import A, F, _geographiclib_rows, count_exact_rows

# -------------------------------------------------------------------------- geodesic row spacing


@pytest.mark.parametrize("lat0, n, dlat, dlon", [
    (90.0, 100, -0.001, 0.25),  # from the North Pole row itself, fine rows (the interpolated path)
    (-90.0, 200, 0.01, 0.01),  # from the South Pole row
    (-89.0, 181, -0.01, 0.5),  # rows down to the South Pole row, the pole last
])
def test_a_pole_row_has_zero_east_west_spacing_and_its_clipped_meridian_arc(lat0, n, dlat, dlon):
    """The docstring's contract at a pole: dx_m is exactly 0 on a row at ±90° (the two cell centres
    are one point), and dy_m is the meridian arc from the row's inner edge to the pole, scaled to a
    full step, as GeographicLib gives it - not the small-arc shape interpolated from inner rows."""
    lat = lat0 + dlat * np.arange(n)
    lat = np.round(lat, 9)
    lat = lat[np.abs(lat) <= 90.0]
    assert lat.size > geometry.GEODESIC_EXACT_ROWS and np.any(np.abs(lat) == 90.0)
    dx, dy = geometry.geodesic_row_spacing_m(lat, dlon, dlat)
    pole = np.abs(lat) == 90.0
    assert np.all(dx[pole] == 0.0)
    want_dx, want_dy = _geographiclib_rows(lat, abs(dlon), abs(dlat), A, F)
    # rows at or next to a pole are evaluated exactly: GeographicLib's own rounding
    near = np.abs(lat) >= 90.0 - abs(dlat)
    np.testing.assert_allclose(dy[near], want_dy[near], rtol=1e-13)
    np.testing.assert_allclose(dx[near & ~pole], want_dx[near & ~pole], rtol=1e-13)


@pytest.mark.parametrize("lat0, n, dlat, dlon", [
    (10.0, 100, -1.0, 0.01),  # tall cells, narrow columns: only the meridian arc's ratio curves
    (-30.0, 200, 0.5, 0.005),
    (85.0, 70, -0.05, 2.0),  # wide columns near the pole: only the east-west ratio curves
    (60.0, 300, -0.2, 2.0),  # wide columns: the 64-row trial passes the meridian arc, not the row
])
def test_the_interpolation_check_covers_both_spacings(lat0, n, dlat, dlon):
    """GeographicLib on every row within the stated bound where one spacing's geodesic/closed-form
    ratio curves and the other's does not: the few-exact-rows shortcut must check both."""
    lat = lat0 + dlat * np.arange(n)
    dx, dy = geometry.geodesic_row_spacing_m(lat, dlon, dlat)
    want_dx, want_dy = _geographiclib_rows(lat, abs(dlon), abs(dlat), A, F)
    np.testing.assert_allclose(dx, want_dx, rtol=geometry.GEODESIC_INTERP_TOL)
    np.testing.assert_allclose(dy, want_dy, rtol=geometry.GEODESIC_INTERP_TOL)


def test_float32_latitudes_are_computed_in_float64():
    """A float32 latitude column (a float32 DEM's coordinates) gives the geodesics at exactly those
    latitudes, to the interpolation's bound, not float32's 6e-8."""
    lat = (47.0 - 0.01 * np.arange(300)).astype(np.float32)
    dx, dy = geometry.geodesic_row_spacing_m(lat, 0.01, -0.01)
    assert dx.dtype == dy.dtype == np.float64
    want_dx, want_dy = _geographiclib_rows(lat.astype(np.float64), 0.01, 0.01, A, F)
    np.testing.assert_allclose(dx, want_dx, rtol=geometry.GEODESIC_INTERP_TOL)
    np.testing.assert_allclose(dy, want_dy, rtol=geometry.GEODESIC_INTERP_TOL)


@pytest.mark.parametrize("lat0, dtype", [(90.0, np.float64), (-90.0, np.float64), (47.0, np.float32)])
def test_a_pole_row_or_float32_latitudes_keep_the_few_exact_rows(monkeypatch, lat0, dtype):
    """The speed of the shortcut survives a row on a pole (evaluated exactly by itself, kept out of
    the interpolation's nodes, so the ratio stays smooth) and float32 latitudes (converted first,
    so float32 rounding of cos(lat) cannot look like curvature): GEODESIC_FIRST_ROWS rows plus the
    rows at a pole, not every row."""
    calls = count_exact_rows(monkeypatch)
    dlat = -np.sign(lat0) / 1200
    lat = np.round(lat0 + dlat * np.arange(2000), 12).astype(dtype)
    dx, dy = geometry.geodesic_row_spacing_m(lat, 1 / 1200, dlat)
    assert sum(calls) <= geometry.GEODESIC_FIRST_ROWS + 2, calls
    want_dx, want_dy = _geographiclib_rows(lat[::101].astype(np.float64), 1 / 1200, 1 / 1200, A, F)
    np.testing.assert_allclose(dx[::101], want_dx, rtol=geometry.GEODESIC_INTERP_TOL)
    np.testing.assert_allclose(dy[::101], want_dy, rtol=geometry.GEODESIC_INTERP_TOL)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_latitude_a_hair_past_a_pole_is_the_pole(sign):
    """Latitudes that rounding puts just past ±90° (on the exact and on the interpolated path)
    are the pole: zero east-west spacing, the pole row's meridian arc, nothing non-finite."""
    for n in (10, 200):
        lat = sign * (90.0 - 0.01 * np.arange(n))
        lat[0] = sign * (90.0 + 1e-9)
        dx, dy = geometry.geodesic_row_spacing_m(lat, 0.01, 0.01)
        want_dx, want_dy = _geographiclib_rows(np.r_[sign * 90.0, lat[1:]], 0.01, 0.01, A, F)
        assert dx[0] == 0.0 and np.all(np.isfinite(dy))
        np.testing.assert_allclose(dy[0], want_dy[0], rtol=1e-13)
        np.testing.assert_allclose(dx, want_dx, rtol=geometry.GEODESIC_INTERP_TOL)


def test_rows_of_any_spacing_clustered_at_a_pole():
    """Row latitudes need not be regular: many rows with two, one or no rows away from a pole are
    every one GeographicLib's geodesic (and never an interpolation through fewer than 3 nodes)."""
    for lat in (np.r_[89.5, 89.6, np.linspace(89.97, 90.0, 70)],
                np.r_[80.0, np.linspace(89.97, 90.0, 70)],
                np.linspace(-90.0, -89.97, 70)):
        dx, dy = geometry.geodesic_row_spacing_m(lat, 0.01, 0.04)
        want_dx, want_dy = _geographiclib_rows(lat, 0.01, 0.04, A, F)
        np.testing.assert_allclose(dx, want_dx, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(dy, want_dy, rtol=1e-12)


# -------------------------------------------------------------------------- cell_geometry at ±90°
def _polar_dem(north, ny=4, nx=5, cell=0.25):
    from geoillum.accuracy.harness import make_dem

    return make_dem(np.zeros((ny, nx)), west_deg=0.0, north_deg=north, dx_deg=cell, dy_deg=cell)


def _with_rows(dem, y):
    return dem.assign_coords(y=("y", np.asarray(y, dtype=np.float64)))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_row_centre_a_rounding_past_a_pole_is_the_pole(sign):
    """Row centres that float arithmetic puts a hair past ±90° (the transform's origin plus
    i·dlat) are clipped onto the pole: latitude exactly ±90 and no east-west extent."""
    dem = _polar_dem(90.125)
    y = sign * np.array([90.0 + 5e-10, 89.75, 89.5, 89.25])
    g = geometry.cell_geometry(_with_rows(dem, y))
    assert np.all(g["lat_deg"].values[0] == sign * 90.0)
    assert np.all(np.abs(g["lat_deg"].values) <= 90.0)
    assert g["dx_m"].values[0] == 0.0


@pytest.mark.parametrize("past", [90.5, -90.5, 90.001])
def test_latitudes_past_a_pole_are_a_dem_error_naming_the_file_and_range(past):
    dem = _polar_dem(90.125)
    dem.attrs["source"] = "/data/polar_cap.tif"
    y = np.array([past, 89.75, 89.5, 89.25]) * (1 if past > 0 else -1) * np.sign(past)
    with pytest.raises(DEMError) as err:
        geometry.cell_geometry(_with_rows(dem, y))
    msg = str(err.value)
    assert "/data/polar_cap.tif" in msg and "90" in msg and "georeferencing" in msg
    assert f"{y.min():.4f}" in msg and f"{y.max():.4f}" in msg


def test_the_convergence_convention_is_recorded():
    g = geometry.cell_geometry(_polar_dem(47.0))
    assert g.attrs["convergence_convention"].startswith("clockwise from grid north to true north")


# -------------------------------------------------------------------------- projection factors
KEYS = {"convergence_deg", "scale_factor", "meridional_scale", "parallel_scale"}


def _pyproj_factors(crs, x, y):
    import pyproj

    xx, yy = np.meshgrid(x, y)
    lon, lat = pyproj.Transformer.from_crs(crs, crs.geodetic_crs, always_xy=True).transform(xx, yy)
    fac = pyproj.Proj(crs).get_factors(lon, lat)
    return {"convergence_deg": -np.asarray(fac.meridian_convergence),
            "meridional_scale": np.asarray(fac.meridional_scale),
            "parallel_scale": np.asarray(fac.parallel_scale)}


@pytest.mark.parametrize("ny, nx", [(300, 40), (40, 300), (300, 300)])
def test_the_coarse_lattice_covers_every_cell_and_is_exact_at_the_corners(ny, nx):
    """Above ``full_max_cells`` the factors come from at most FACTORS_COARSE_NODES nodes per axis,
    whichever axis is long: every documented key, the full (ny, nx) shape, and PROJ's own values
    at the four corners (the first and last rows and columns are nodes, never extrapolated)."""
    import pyproj

    crs = pyproj.CRS.from_epsg(3031)
    x = 400_000.0 + 2000.0 * np.arange(nx)
    y = 600_000.0 - 2000.0 * np.arange(ny)
    got = geometry.projection_factors(crs, x, y, full_max_cells=100)
    assert set(got) == KEYS
    for key in KEYS:
        assert got[key].shape == (ny, nx), key
    corners = (np.array([0, 0, -1, -1]), np.array([0, -1, 0, -1]))
    want = _pyproj_factors(crs, x[[0, -1]], y[[0, -1]])
    for key, val in want.items():
        np.testing.assert_allclose(got[key][corners], val[[0, 0, 1, 1], [0, 1, 0, 1]], rtol=1e-13,
                                   atol=1e-12, err_msg=key)


def test_a_large_grid_evaluates_proj_on_the_coarse_lattice_only(monkeypatch):
    import pyproj

    seen = []
    real = geometry.to_lonlat

    def counting(crs, x, y):
        seen.append(np.size(x))
        return real(crs, x, y)

    monkeypatch.setattr(geometry, "to_lonlat", counting)
    crs = pyproj.CRS.from_epsg(3031)
    x = 400_000.0 + 2000.0 * np.arange(300)
    y = 600_000.0 - 2000.0 * np.arange(280)
    geometry.projection_factors(crs, x, y, full_max_cells=1000)
    assert seen == [geometry.FACTORS_COARSE_NODES ** 2]
    seen.clear()
    geometry.projection_factors(crs, x[:30], y[:30], full_max_cells=1000)  # 900 cells: every cell
    assert seen == [900]


def test_points_outside_the_projection_get_no_rotation_and_unit_scale():
    """An orthographic grid wider than the visible hemisphere: PROJ has no factors beyond the disc
    (non-finite), which the documented fallback turns into convergence 0 and scale 1; inside the
    disc the factors are PROJ's."""
    import pyproj

    crs = pyproj.CRS.from_proj4("+proj=ortho +lat_0=40 +lon_0=10 +ellps=sphere +units=m")
    x = -7.0e6 + 1.0e5 * np.arange(141)
    y = 7.0e6 - 1.0e5 * np.arange(141)
    got = geometry.projection_factors(crs, x, y)
    xx, yy = np.meshgrid(x, y)
    outside = np.hypot(xx, yy) > 6.5e6  # (the sphere's radius is 6 370 997 m)
    assert outside.any() and (~outside).any()
    assert np.all(got["convergence_deg"][outside] == 0.0)
    for key in ("scale_factor", "meridional_scale", "parallel_scale"):
        assert np.all(got[key][outside] == 1.0), key
    inside = np.hypot(xx, yy) < 5.0e6
    want = _pyproj_factors(crs, x, y)
    np.testing.assert_allclose(got["convergence_deg"][inside], want["convergence_deg"][inside], atol=1e-9)
    np.testing.assert_allclose(got["parallel_scale"][inside], want["parallel_scale"][inside], rtol=1e-9)
