"""Terrain geometry helpers against outside formulas (issue 13's mutation survivors):

* ``_bilinear`` (projection factors of a large projected grid, from coarse nodes) is bilinear
  interpolation on the node lattice, as scipy's ``RegularGridInterpolator`` computes it, with
  irregular node spacings, first and last cells, and a single node row or column;
* ``_linear_interp_error`` (when the geodesic spacing keeps its few exact rows) is the
  classical bound h²/8·max|y''|, exact for a quadratic on any spacing;
* ``curvature_drop_m`` is √(R² + d²) − R with Euler's radius of the WGS84 ellipsoid in the
  line's direction (M and N written out here), at the equator by default.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.terrain import geometry

def _scipy_bilinear(coarse, rows, cols, ny, nx):
    scipy_interpolate = pytest.importorskip("scipy.interpolate")  # (only these tests need it)
    f = scipy_interpolate.RegularGridInterpolator((rows.astype(float), cols.astype(float)), coarse, method="linear")
    rr, cc = np.meshgrid(np.arange(ny, dtype=float), np.arange(nx, dtype=float), indexing="ij")
    return f(np.stack([rr.ravel(), cc.ravel()], axis=-1)).reshape(ny, nx)


@pytest.mark.parametrize("seed", range(6))
def test_bilinear_from_coarse_nodes_is_scipy_s_bilinear(seed):
    rng = np.random.default_rng(seed)
    ny, nx = int(rng.integers(5, 40)), int(rng.integers(5, 40))
    # nodes always include the first and the last row/column (as projection_factors picks them)
    rows = np.unique(np.r_[0, rng.choice(np.arange(1, ny - 1), size=int(rng.integers(1, ny - 2)), replace=False),
                           ny - 1])
    cols = np.unique(np.r_[0, rng.choice(np.arange(1, nx - 1), size=int(rng.integers(1, nx - 2)), replace=False),
                           nx - 1])
    coarse = rng.normal(size=(rows.size, cols.size)) * 10.0
    got = geometry._bilinear(coarse, rows, cols, ny, nx)
    np.testing.assert_allclose(got, _scipy_bilinear(coarse, rows, cols, ny, nx), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got[np.ix_(rows, cols)], coarse)  # the nodes themselves


def test_bilinear_with_one_node_row_or_column_is_constant_along_it():
    rng = np.random.default_rng(7)
    cols = np.array([0, 3, 9])
    line = rng.normal(size=(1, 3))
    got = geometry._bilinear(line, np.array([0]), cols, 4, 10)
    assert got.shape == (4, 10)
    want = np.interp(np.arange(10), cols, line[0])
    np.testing.assert_allclose(got, np.broadcast_to(want, (4, 10)), atol=1e-12)
    rows = np.array([0, 2, 5])
    col = rng.normal(size=(3, 1))
    got = geometry._bilinear(col, rows, np.array([0]), 6, 3)
    np.testing.assert_allclose(got, np.broadcast_to(np.interp(np.arange(6), rows, col[:, 0])[:, None], (6, 3)),
                               atol=1e-12)


def test_the_linear_interpolation_error_bound_is_h2_over_8_times_y2():
    """For y = a·x² the second divided differences are 2a on any spacing, so the estimate is
    exactly |a|·h_max²/4; with several curves it is the largest."""
    x = np.array([0.0, 0.5, 1.7, 2.0, 3.5, 3.6, 5.0])
    h_max = 1.5
    for a in (1.0, -3.0, 0.25):
        assert geometry._linear_interp_error(x, a * x ** 2) == pytest.approx(abs(a) * h_max ** 2 / 4.0, rel=1e-12)
    assert geometry._linear_interp_error(x, 1.0 * x ** 2, -3.0 * x ** 2, 2.0 * x + 1.0) == pytest.approx(
        3.0 * h_max ** 2 / 4.0, rel=1e-12)
    assert geometry._linear_interp_error(x, 2.0 * x + 1.0) == pytest.approx(0.0, abs=1e-12)  # a line: no error
    # and it bounds the true error of linear interpolation of a smooth curve
    xs = np.linspace(0.0, 5.0, 2001)
    for nodes in (x, np.linspace(0.0, 5.0, 9)):
        true = np.max(np.abs(np.interp(xs, nodes, np.sin(nodes)) - np.sin(xs)))
        assert true <= geometry._linear_interp_error(nodes, np.sin(nodes)) * 1.5


A, F = 6378137.0, 1 / 298.257223563  #: WGS84


def _euler_radius(lat_deg, az_deg):
    e2 = F * (2 - F)
    s2 = math.sin(math.radians(lat_deg)) ** 2
    m = A * (1 - e2) / (1 - e2 * s2) ** 1.5
    n = A / math.sqrt(1 - e2 * s2)
    if az_deg is None:
        return math.sqrt(m * n)
    return 1.0 / (math.cos(math.radians(az_deg)) ** 2 / m + math.sin(math.radians(az_deg)) ** 2 / n)


@pytest.mark.parametrize("lat, az", [(0.0, None), (0.0, 0.0), (45.0, 30.0), (60.0, 90.0), (-70.0, 0.0),
                                     (89.0, 135.0)])
def test_the_curvature_drop_uses_euler_s_radius_in_the_line_s_direction(lat, az):
    for d in (1.0e3, 2.0e4, 1.5e5):
        r = _euler_radius(lat, az)
        want = math.hypot(r, d) - r
        assert geometry.curvature_drop_m(d, lat_deg=lat, azimuth_deg=az) == pytest.approx(want, rel=1e-12)
        k = 0.13
        r_eff = r / (1 - k)
        assert geometry.curvature_drop_m(d, lat_deg=lat, azimuth_deg=az, refraction_coefficient=k) == \
            pytest.approx(math.hypot(r_eff, d) - r_eff, rel=1e-12)


def test_the_curvature_drop_defaults_to_the_equator_s_mean_radius():
    d = 5.0e4
    r = _euler_radius(0.0, None)
    assert geometry.curvature_drop_m(d) == pytest.approx(math.hypot(r, d) - r, rel=1e-12)
    # directions differ enough at 60 deg for the azimuth to matter (M < N there)
    assert geometry.curvature_drop_m(d, lat_deg=60.0, azimuth_deg=0.0) > \
        geometry.curvature_drop_m(d, lat_deg=60.0, azimuth_deg=90.0) * 1.001


# ------------------------------------------------------------------------------ geodesic row spacing
def _geographiclib_rows(lat, dlon, dlat, a, f):
    """Per row, straight from GeographicLib: the geodesic between two cell centres one column
    apart along the row, and the meridian arc between the row's edges (lat ± dlat/2, clipped at
    a pole and scaled back to the full step, as the docstring says)."""
    from geographiclib.geodesic import Geodesic

    g = Geodesic(a, f)
    dx, dy = [], []
    for phi in lat:
        dx.append(0.0 if abs(phi) == 90.0 else g.Inverse(phi, 0.0, phi, dlon)["s12"])
        lo, hi = max(-90.0, phi - dlat / 2), min(90.0, phi + dlat / 2)
        dy.append(g.Inverse(lo, 0.0, hi, 0.0)["s12"] * dlat / (hi - lo))
    return np.array(dx), np.array(dy)


GRIDS = [  # (first row centre, n rows, dlat (negative: north-up), dlon, ellipsoid a, f)
    (89.5, 180, -1.0, 1.0, A, F),  # a 1° global-ish grid from the North Pole row down
    (-90.0, 91, 2.0, 3.0, A, F),  # a row on the South Pole itself, coarse cells
    (60.0, 200, -0.05, 0.05, A, F),
    (10.0, 120, -0.5, 0.25, 6378388.0, 1 / 297.0),  # the International ellipsoid
    (89.9, 70, -0.001, 0.002, 6377397.155, 1 / 299.1528128),  # Bessel, fine cells at the pole
    (-45.0, 65, 1.5, 1.5, A, F),  # just over exact_rows
    (90.0, 100, -0.001, 0.25, A, F),  # fine rows from the pole row itself, wide columns
    (-89.9995, 100, 0.001, 1.0, A, F),  # the first row half a cell from the South Pole
]


@pytest.mark.parametrize("lat0, n, dlat, dlon, a, f", GRIDS)
def test_geodesic_row_spacing_is_geographiclib_s_on_every_row(lat0, n, dlat, dlon, a, f):
    lat = lat0 + dlat * np.arange(n)
    lat = lat[np.abs(lat) <= 90.0]
    dx, dy = geometry.geodesic_row_spacing_m(lat, dlon, dlat, a_m=a, f=f)
    want_dx, want_dy = _geographiclib_rows(lat, abs(dlon), abs(dlat), a, f)
    # GEODESIC_INTERP_TOL (1e-10) is the interpolation's stated bound
    np.testing.assert_allclose(dx, want_dx, rtol=geometry.GEODESIC_INTERP_TOL, atol=1e-9)
    np.testing.assert_allclose(dy, want_dy, rtol=geometry.GEODESIC_INTERP_TOL)
    # the same with the latitudes as a column (a 2-D grid's rows): the shape is kept
    dx2, dy2 = geometry.geodesic_row_spacing_m(lat[:, None], dlon, dlat, a_m=a, f=f)
    assert dx2.shape == dy2.shape == (lat.size, 1)
    np.testing.assert_array_equal(dx2[:, 0], dx)


def test_a_short_grid_keeps_its_shape_on_the_exact_path():
    lat = np.array([[10.0], [9.0], [8.0]])  # fewer rows than GEODESIC_EXACT_ROWS: every row exact
    dx, dy = geometry.geodesic_row_spacing_m(lat, 1.0, -1.0)
    assert dx.shape == dy.shape == (3, 1)
    want_dx, want_dy = _geographiclib_rows(lat[:, 0], 1.0, 1.0, A, F)
    np.testing.assert_allclose(dx[:, 0], want_dx, rtol=1e-12)
    np.testing.assert_allclose(dy[:, 0], want_dy, rtol=1e-12)


# ------------------------------------------------------------------------------ cell_geometry's contract
def _dem(crs, *, west, north, cell, ny=6, nx=7):
    from geoillum.accuracy.harness import make_dem

    return make_dem(np.zeros((ny, nx)), west_deg=west, north_deg=north, dx_deg=cell, dy_deg=cell, crs=crs)


CASES = {
    "geographic": ("EPSG:4326", 10.0, 47.0, 1.0 / 1200),
    "utm metres": ("EPSG:32632", 500000.0, 5200000.0, 30.0),
    "us survey feet": ("EPSG:2227", 6000000.0, 2100000.0, 100.0),  # California zone 3, ftUS
    "bessel geographic": ("EPSG:4314", 10.0, 52.0, 1.0 / 1200),  # DHDN: the Bessel ellipsoid
}


@pytest.mark.parametrize("case", CASES)
def test_cell_geometry_dataset_contract(case):
    """The documented variables with their dims, the DEM's coordinates, units and attrs; ground
    spacing in metres from the CRS's own unit and point scale (pyproj's factors), and the
    CRS's own ellipsoid."""
    import pyproj

    crs_name, west, north, cell = CASES[case]
    dem = _dem(crs_name, west=west, north=north, cell=cell)
    g = geometry.cell_geometry(dem)
    crs = pyproj.CRS.from_user_input(crs_name)
    for v in ("lat_deg", "lon_deg", "convergence_deg", "scale_factor"):
        assert g[v].dims == ("y", "x"), (case, v)
    for v in ("dx_m", "dy_m"):
        assert g[v].dims == (("y",) if crs.is_geographic else ("y", "x")), (case, v)
        assert g[v].attrs["units"] == "m", (case, v)
    np.testing.assert_array_equal(g["x"].values, dem["x"].values)
    np.testing.assert_array_equal(g["y"].values, dem["y"].values)
    assert g.attrs["geographic"] == int(crs.is_geographic)
    assert g.attrs["x_sign"] == 1.0 and g.attrs["y_sign"] == -1.0  # north-up, columns eastward
    assert g.attrs["a_m"] == pytest.approx(crs.ellipsoid.semi_major_metre, rel=1e-15)
    assert g.attrs["f"] == pytest.approx(1.0 / crs.ellipsoid.inverse_flattening, rel=1e-15)
    assert pyproj.CRS.from_wkt(g.attrs["crs_wkt"]).equals(crs)
    xx, yy = np.meshgrid(dem["x"].values, dem["y"].values)
    to_geo = pyproj.Transformer.from_crs(crs, crs.geodetic_crs, always_xy=True)
    lon, lat = to_geo.transform(xx, yy) if not crs.is_geographic else (xx, yy)
    np.testing.assert_allclose(g["lat_deg"].values, lat, atol=1e-9)
    np.testing.assert_allclose(g["lon_deg"].values, lon, atol=1e-9)
    if not crs.is_geographic:
        fac = pyproj.Proj(crs).get_factors(lon, lat)
        k = np.sqrt(np.asarray(fac.meridional_scale) * np.asarray(fac.parallel_scale))
        metre = crs.axis_info[0].unit_conversion_factor
        assert (metre == 1.0) == (case == "utm metres")
        np.testing.assert_allclose(g["dx_m"].values, cell * metre / k, rtol=1e-9)
        np.testing.assert_allclose(g["dy_m"].values, cell * metre / k, rtol=1e-9)
        np.testing.assert_allclose(g["convergence_deg"].values, -np.asarray(fac.meridian_convergence), atol=1e-9)
    else:
        want_dx, want_dy = _geographiclib_rows(dem["y"].values, cell, cell, crs.ellipsoid.semi_major_metre,
                                               1.0 / crs.ellipsoid.inverse_flattening)
        np.testing.assert_allclose(g["dx_m"].values, want_dx, rtol=1e-10)
        np.testing.assert_allclose(g["dy_m"].values, want_dy, rtol=1e-10)
        assert np.all(g["convergence_deg"].values == 0.0) and np.all(g["scale_factor"].values == 1.0)


def test_a_sphere_has_zero_flattening():
    import pyproj

    a, f = geometry.ellipsoid_of(pyproj.CRS.from_proj4("+proj=longlat +R=6371000 +no_defs"))
    assert (a, f) == (6371000.0, 0.0)
    a, f = geometry.ellipsoid_of(pyproj.CRS.from_epsg(4326))
    assert (a, f) == (6378137.0, pytest.approx(1 / 298.257223563, rel=1e-15))


# ------------------------------------------------------------------------------ projection factors from nodes
def test_projection_factors_from_coarse_nodes_match_every_cell():
    """A grid larger than ``full_max_cells`` takes the factors at FACTORS_COARSE_NODES nodes per
    side (the first and last rows and columns among them) and interpolates. In polar
    stereographic 400-1000 km from the South Pole the convergence spans 56° across the grid;
    every cell agrees with pyproj's own factors there within 0.001° and 1e-7 in scale (the
    coarse path's accuracy; see the notes on grids that contain a pole)."""
    import pyproj

    crs = pyproj.CRS.from_epsg(3031)
    x = 400_000.0 + 2000.0 * np.arange(300)
    y = 600_000.0 - 2000.0 * np.arange(280)
    coarse = geometry.projection_factors(crs, x, y, full_max_cells=0)
    full = geometry.projection_factors(crs, x, y, full_max_cells=x.size * y.size)
    assert min(x.size, y.size) > geometry.FACTORS_COARSE_NODES and np.ptp(full["convergence_deg"]) > 50.0
    np.testing.assert_allclose(coarse["convergence_deg"], full["convergence_deg"], atol=1e-3, rtol=0)
    for k in ("scale_factor", "meridional_scale", "parallel_scale"):
        np.testing.assert_allclose(coarse[k], full[k], rtol=1e-7, err_msg=k)
    small = geometry.projection_factors(crs, x[:20], y[:20], full_max_cells=20 * 20)  # at the limit: every cell
    np.testing.assert_array_equal(small["scale_factor"], full["scale_factor"][:20, :20])


# ------------------------------------------------------------------------------ radii and longitudes
def test_radii_of_curvature_on_any_ellipsoid_and_float32_latitudes():
    """M = a(1 − e²)/(1 − e² sin²φ)^1.5, N = a/√(1 − e² sin²φ) (written out here) on the given
    ellipsoid, and Euler's radius in a direction; float32 latitudes and azimuths are computed in
    float64."""
    a, f = 6378388.0, 1 / 297.0  # the International ellipsoid
    e2 = f * (2 - f)
    for lat, az in ((0.0, 0.0), (33.3, 40.0), (71.7, 90.0), (-60.1, 123.4)):
        s2 = math.sin(math.radians(lat)) ** 2
        m, n = a * (1 - e2) / (1 - e2 * s2) ** 1.5, a / math.sqrt(1 - e2 * s2)
        got_m, got_n = geometry.radii_of_curvature_m(lat, a_m=a, f=f)
        assert (got_m, got_n) == (pytest.approx(m, rel=1e-14), pytest.approx(n, rel=1e-14))
        euler = 1.0 / (math.cos(math.radians(az)) ** 2 / m + math.sin(math.radians(az)) ** 2 / n)
        assert geometry.radius_of_curvature_m(lat, az, a_m=a, f=f) == pytest.approx(euler, rel=1e-14)
        assert geometry.radius_of_curvature_m(lat, a_m=a, f=f) == pytest.approx(math.sqrt(m * n), rel=1e-14)
    lat32 = np.array([10.1, 45.7, 80.3], dtype=np.float32)
    az32 = np.array([12.3, 200.1, 359.9], dtype=np.float32)
    for got, want in ((geometry.radii_of_curvature_m(lat32), geometry.radii_of_curvature_m(lat32.astype(float))),
                      ((geometry.radius_of_curvature_m(lat32, az32),),
                       (geometry.radius_of_curvature_m(lat32.astype(float), az32.astype(float)),))):
        for g, w in zip(got, want):
            assert g.dtype == np.float64 and np.array_equal(g, w)


def test_wrap_lon_into_minus_180_to_180_in_float64():
    lon = np.array([-540.0, -180.0, -179.5, 0.0, 179.9, 180.0, 359.0, 725.25])
    np.testing.assert_allclose(geometry.wrap_lon(lon), [-180.0, -180.0, -179.5, 0.0, 179.9, -180.0, -1.0, 5.25],
                               rtol=0, atol=1e-12)
    l32 = np.array([179.91, -0.37, 200.13], dtype=np.float32)
    got = geometry.wrap_lon(l32)
    assert got.dtype == np.float64 and np.array_equal(got, geometry.wrap_lon(l32.astype(np.float64)))


def count_exact_rows(monkeypatch) -> list:
    """Record how many rows each call of GeographicLib's exact row spacing evaluates."""
    calls = []
    real = geometry._geodesic_row_spacing_exact

    def counting(lat, *args):
        calls.append(np.size(lat))
        return real(lat, *args)

    monkeypatch.setattr(geometry, "_geodesic_row_spacing_exact", counting)
    return calls


@pytest.mark.parametrize("lat0, n, dlat, exact_most", [
    (46.0, 3000, -1.0 / 1200, geometry.GEODESIC_FIRST_ROWS),  # 3″ rows: the first few exact rows do
    (89.9995, 2000, -0.001, geometry.GEODESIC_FIRST_ROWS + 1),  # + the pole row, evaluated exactly
    (20.0, 400, -0.1, geometry.GEODESIC_FIRST_ROWS + geometry.GEODESIC_EXACT_ROWS),  # 6′ rows: 5, then 64 rows
])
def test_fine_grids_take_few_exact_rows(monkeypatch, lat0, n, dlat, exact_most):
    """The point of the interpolation is speed: a fine grid evaluates GeographicLib on a few rows
    (and on the rows at a pole), not on each of its thousands; the result is still every row's
    geodesic (the test above)."""
    calls = count_exact_rows(monkeypatch)
    lat = lat0 + dlat * np.arange(n)
    dx, dy = geometry.geodesic_row_spacing_m(lat, abs(dlat), dlat)
    assert sum(calls) <= exact_most, calls
    want_dx, want_dy = _geographiclib_rows(lat[::97], abs(dlat), abs(dlat), A, F)
    np.testing.assert_allclose(dx[::97], want_dx, rtol=geometry.GEODESIC_INTERP_TOL, atol=1e-9)
    np.testing.assert_allclose(dy[::97], want_dy, rtol=geometry.GEODESIC_INTERP_TOL)
