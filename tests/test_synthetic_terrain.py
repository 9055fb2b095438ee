"""Every terrain rule on DEM files made here (tests/synthetic_dems.py), so a fresh clone without
../shared still tests them: reading (GeoTIFF, SRTM .hgt/.hgt.zip written byte for byte, ESRI
ASCII with and without .prj, DTED), registration and tile edges, nodata, geodesic spacing at a
high latitude and at a pole row, grid convergence and scale of a UTM grid, and normals in true
east-north-up on both kinds of grid.

References nobody here wrote: pyproj.Geod (PROJ's C geodesics, independent of the Python
GeographicLib geoillum uses), PROJ's ``get_factors`` and finite differences of PROJ's forward
projection, the spherical closed form tan γ = tan Δλ · sin φ for the meridian convergence, and
the SRTM tile convention (a 1201/3601-row tile named after its SW corner, cell centres on the
degree lines).
"""
from __future__ import annotations

import numpy as np
import pyproj
import pytest

import synthetic_dems as sd
from geoillum.errors import DEMError
from geoillum.terrain import cell_geometry, normals, open_dem

GEOD = pyproj.Geod(ellps="WGS84")
REL_SPACING_TOL = 1e-9  #: geodesic spacing vs PROJ (GeographicLib rounds ~1e-11 on cell-sized lines)
CONV_TOL_DEG = 1e-6  #: convergence vs PROJ's own get_factors (the same quantity, no approximation)
CONV_FD_TOL_DEG = 1e-4  #: vs a 1 m finite difference of PROJ's forward projection
ANGLE_TOL_DEG = 0.01  #: slope/aspect of a plane built from geodesics: the stencil is exact on it
ARCSEC = 1.0 / 3600.0


# ----------------------------------------------------------------------------- geographic spacing
def _spacing_refs(lat, dlon, dlat):
    n = lat.size
    _, _, dx = GEOD.inv(np.zeros(n), lat, np.full(n, dlon), lat)
    _, _, dy = GEOD.inv(np.zeros(n), lat - dlat / 2, np.zeros(n), lat + dlat / 2)
    return dx, dy


def test_geographic_high_latitude_tile(tmp_path):
    """70°N, 3″ × 1.5″ cells (SRTM-like above 50°): each row its own geodesic east spacing."""
    dlat, dlon = 1.5 * ARCSEC, 3.0 * ARCSEC
    z = sd.terrain(40, 30, seed=1)
    path = sd.write_geotiff(tmp_path / "n70.tif", z, transform=(dlon, 0, 25.0, 0, -dlat, 70.05), crs="EPSG:4326")
    dem = open_dem(path)
    assert dem.attrs["registration"] == "area"
    np.testing.assert_allclose(dem["x"].values, 25.0 + dlon * (np.arange(30) + 0.5), rtol=0, atol=1e-12)
    np.testing.assert_allclose(dem["y"].values, 70.05 - dlat * (np.arange(40) + 0.5), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(dem.values, z)
    geom = cell_geometry(dem)
    lat = dem["y"].values
    ref_dx, ref_dy = _spacing_refs(lat, dlon, dlat)
    np.testing.assert_allclose(geom["dx_m"].values, ref_dx, rtol=REL_SPACING_TOL)
    np.testing.assert_allclose(geom["dy_m"].values, ref_dy, rtol=REL_SPACING_TOL)
    assert np.all(geom["convergence_deg"].values == 0) and np.all(geom["scale_factor"].values == 1)
    np.testing.assert_array_equal(geom["lat_deg"].values[:, 3], lat)
    # across 40 rows at 70°N the east spacing changes by tan(70°)·Δφ ≈ 0.046 %: no single scale fits
    assert ref_dx[-1] / ref_dx[0] - 1 > 4e-4


def test_rows_next_to_the_pole(tmp_path):
    """A tile whose north edge is 90°N: the first row centre is half a cell from the pole (80 rows:
    more than geoillum evaluates exactly, so the rows beside the pole take its special path)."""
    d = 3.0 * ARCSEC
    dem = open_dem(sd.write_geotiff(tmp_path / "pole.tif", sd.terrain(80, 16, seed=2),
                                    transform=(d, 0, -10.0, 0, -d, 90.0), crs="EPSG:4326"))
    geom = cell_geometry(dem)
    lat = dem["y"].values
    ref_dx, ref_dy = _spacing_refs(lat, d, d)
    np.testing.assert_allclose(geom["dx_m"].values, ref_dx, rtol=REL_SPACING_TOL)
    np.testing.assert_allclose(geom["dy_m"].values, ref_dy, rtol=REL_SPACING_TOL)
    assert 0 < ref_dx[0] < 0.1  # [m]: cells are slivers here, but not zero
    nrm = normals(dem)
    assert np.all(np.isfinite(nrm["normal_up"].values))
    # point registration: the first row *is* the pole; its east spacing is 0, its north spacing
    # the half step it has (doubled), and its normal the local vertical
    point = open_dem(sd.write_geotiff(tmp_path / "pole_point.tif", sd.terrain(80, 16, seed=2),
                                      transform=(d, 0, -10.0, 0, -d, 90.0 + d / 2), crs="EPSG:4326"))
    geom = cell_geometry(point)
    assert point["y"].values[0] == 90.0 and geom["dx_m"].values[0] == 0.0
    _, _, half = GEOD.inv(0.0, 90.0 - d / 2, 0.0, 90.0)
    assert geom["dy_m"].values[0] == pytest.approx(2 * half, rel=REL_SPACING_TOL)
    ref_dx, ref_dy = _spacing_refs(point["y"].values[1:], d, d)
    np.testing.assert_allclose(geom["dx_m"].values[1:], ref_dx, rtol=REL_SPACING_TOL)
    np.testing.assert_allclose(geom["dy_m"].values[1:], ref_dy, rtol=REL_SPACING_TOL)
    up = normals(point)["normal_up"].values
    np.testing.assert_array_equal(up[0], 1.0)


# ----------------------------------------------------------------------------- projected grids
@pytest.fixture
def utm(tmp_path):
    z = sd.terrain(20, 24, seed=3)
    return open_dem(sd.utm_tile(tmp_path / "utm.tif", z, lon_deg=13.5, lat_deg=62.0, cell_m=50.0)), z


def test_utm_convergence_and_scale(utm):
    dem, _ = utm
    geom = cell_geometry(dem)
    crs = pyproj.CRS.from_epsg(32632)
    x, y = np.meshgrid(dem["x"].values, dem["y"].values)
    lon, lat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
    np.testing.assert_allclose(geom["lat_deg"].values, lat, rtol=0, atol=1e-10)
    np.testing.assert_allclose(geom["lon_deg"].values, lon, rtol=0, atol=1e-10)
    fac = pyproj.Proj(crs).get_factors(lon, lat)
    conv = geom["convergence_deg"].values
    # geoillum: clockwise from grid north to true north = −(PROJ's meridian convergence)
    np.testing.assert_allclose(conv, -np.asarray(fac.meridian_convergence), rtol=0, atol=CONV_TOL_DEG)
    # and the spherical closed form, for the sign and size (ellipsoid: < 0.01° here)
    closed = np.degrees(np.arctan(np.tan(np.radians(lon - 9.0)) * np.sin(np.radians(lat))))
    np.testing.assert_allclose(conv, -closed, rtol=0, atol=0.01)
    assert -4.1 < conv.min() < conv.max() < -3.8
    # where true north points on the grid: a 1 m step north, projected by PROJ
    fwd = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    lon2, lat2, _ = GEOD.fwd(lon, lat, np.zeros_like(lon), np.ones_like(lon))
    x2, y2 = fwd.transform(lon2, lat2)
    np.testing.assert_allclose(conv, np.degrees(np.arctan2(x2 - x, y2 - y)), rtol=0, atol=CONV_FD_TOL_DEG)
    k = np.sqrt(np.asarray(fac.meridional_scale) * np.asarray(fac.parallel_scale))
    np.testing.assert_allclose(geom["scale_factor"].values, k, rtol=1e-9)
    np.testing.assert_allclose(geom["dx_m"].values, 50.0 / k, rtol=1e-9)
    # ground distance between neighbouring centres (PROJ geodesic) = grid spacing / scale
    _, _, s = GEOD.inv(lon[:, :-1], lat[:, :-1], lon[:, 1:], lat[:, 1:])
    np.testing.assert_allclose(s, 0.5 * (geom["dx_m"].values[:, :-1] + geom["dx_m"].values[:, 1:]), rtol=1e-6)


def test_utm_plane_rising_to_true_north_faces_true_south(tmp_path, utm):
    """z = 0.3 × (geodesic distance north along each cell's meridian): slope atan 0.3, and the
    downslope aspect is 180° from *true* north (grid south is 4° off it here)."""
    dem, _ = utm
    geom = cell_geometry(dem)
    lat, lon = geom["lat_deg"].values, geom["lon_deg"].values
    lat0 = float(lat.min()) - 0.01
    _, _, s = GEOD.inv(lon, np.full_like(lat, lat0), lon, lat)
    z = (0.3 * s).astype(np.float32)
    a, b, c, d, e, f = dem.attrs["transform"]
    plane = open_dem(sd.write_geotiff(tmp_path / "plane.tif", z, transform=(a, b, c, d, e, f), crs="EPSG:32632"))
    nrm = normals(plane)
    slope, aspect = nrm["slope_deg"].values, nrm["aspect_deg"].values
    np.testing.assert_allclose(slope, np.degrees(np.arctan(0.3)), rtol=0, atol=ANGLE_TOL_DEG)
    np.testing.assert_allclose(aspect, 180.0, rtol=0, atol=ANGLE_TOL_DEG)
    ne, nn, nu = (nrm[k].values for k in ("normal_east", "normal_north", "normal_up"))
    np.testing.assert_allclose(ne, 0.0, atol=2e-4)
    np.testing.assert_allclose(nn, -0.3 / np.hypot(1, 0.3), atol=2e-4)


def test_geographic_surface_rising_east(tmp_path):
    """z = g·(λ − λ0) on a 3″ grid at 65°S rises due east (aspect 270°, downslope west) with a
    slope set by each row's own east spacing: atan(g / (PROJ's geodesic metres per degree there))."""
    d = 3.0 * ARCSEC
    ny, nx = 14, 18
    lat = -64.9 - d * (np.arange(ny) + 0.5)
    lon = 100.0 + d * (np.arange(nx) + 0.5)
    g = 2000.0  # [m per degree of longitude]: about 0.042 m/m here
    z = np.broadcast_to(g * (lon - lon[0]), (ny, nx)).astype(np.float32)
    dem = open_dem(sd.write_geotiff(tmp_path / "s65.tif", z, transform=(d, 0, 100.0, 0, -d, -64.9), crs="EPSG:4326"))
    nrm = normals(dem)
    _, _, m_per_cell = GEOD.inv(np.zeros(ny), lat, np.full(ny, d), lat)
    want = np.degrees(np.arctan(g * d / m_per_cell))
    got = nrm["slope_deg"].values
    np.testing.assert_allclose(got[1:-1], np.broadcast_to(want[1:-1, None], (ny - 2, nx)), rtol=0, atol=1e-5)
    # the edge rows' stencil is one-sided in y, so it mixes in the next row's east spacing, which
    # differs by tan|φ|·Δφ (relative)
    edge_rel = np.tan(np.radians(65.0)) * np.radians(d) * 1.2
    np.testing.assert_allclose(got[[0, -1]], np.broadcast_to(want[[0, -1], None], (2, nx)), rtol=edge_rel, atol=0)
    np.testing.assert_allclose(nrm["aspect_deg"].values, 270.0, rtol=0, atol=1e-5)


# ----------------------------------------------------------------------------- nodata
def test_nodata_cells_and_their_neighbours(tmp_path):
    """−9999 (float) and −32768 (int16) nodata become NaN; every valid cell keeps the plane's slope,
    beside a hole and on the tile's edges (one-sided differences), and only nodata is NaN."""
    ny, nx = 12, 15
    jj = np.arange(nx)[None, :] * np.ones((ny, 1))
    for dtype, nod in ((np.float32, -9999.0), (np.int16, -32768)):
        z = (10 * jj).astype(dtype)  # 10 m per 50 m column: slope atan(0.2 k)
        holes = [(0, 0), (5, 7), (5, 8), (11, 14), (3, 0)]
        for i, j in holes:
            z[i, j] = nod
        dem = open_dem(sd.utm_tile(tmp_path / f"nod_{np.dtype(dtype).name}.tif", z, lon_deg=9.0, lat_deg=47.0,
                                   nodata=nod))
        assert dem.attrs["nodata"] == nod
        mask = np.isnan(dem.values)
        assert {tuple(p) for p in np.argwhere(mask)} == set(holes)
        nrm = normals(dem)
        k = cell_geometry(dem)["scale_factor"].values
        for name in ("normal_east", "normal_north", "normal_up", "slope_deg", "aspect_deg"):
            v = nrm[name].values
            assert np.all(np.isnan(v[mask])) and np.all(np.isfinite(v[~mask])), name
        np.testing.assert_allclose(nrm["slope_deg"].values[~mask], np.degrees(np.arctan(0.2 * k[~mask])),
                                   rtol=0, atol=1e-4)


# ----------------------------------------------------------------------------- SRTM .hgt
@pytest.mark.parametrize("lat_sw, lon_sw, n", [(46, 8, 1201), (-33, -71, 1201), (46, 8, 3601)])
def test_hgt_written_byte_for_byte(tmp_path, lat_sw, lon_sw, n):
    """Point registration: row 0 lies on the north edge lat_sw + 1, column 0 on lon_sw, the last
    row/column on the south/east edges; the grid's outer edge is half a cell outside the tile."""
    z = sd.hgt_values(n, seed=n)
    p = sd.write_hgt(tmp_path, lat_sw, lon_sw, z)
    dem = open_dem(p)
    step = 1.0 / (n - 1)
    assert dem.shape == (n, n) and dem.attrs["registration"] == "point"
    np.testing.assert_allclose(dem.attrs["transform"],
                               (step, 0, lon_sw - step / 2, 0, -step, lat_sw + 1 + step / 2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(dem["x"].values[[0, -1]], [lon_sw, lon_sw + 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(dem["y"].values[[0, -1]], [lat_sw + 1, lat_sw], rtol=0, atol=1e-9)
    void = z == sd.HGT_VOID
    assert void.sum() > 0 and dem.attrs["nodata"] == sd.HGT_VOID
    np.testing.assert_array_equal(np.isnan(dem.values), void)
    np.testing.assert_array_equal(dem.values[~void], z[~void].astype(np.float32))
    # spacing per row against PROJ's geodesics, on the edge rows too
    geom = cell_geometry(dem)
    rows = np.array([0, 1, n // 2, n - 2, n - 1])
    ref_dx, ref_dy = _spacing_refs(dem["y"].values[rows], step, step)
    np.testing.assert_allclose(geom["dx_m"].values[rows], ref_dx, rtol=REL_SPACING_TOL)
    np.testing.assert_allclose(geom["dy_m"].values[rows], ref_dy, rtol=REL_SPACING_TOL)


def test_hgt_zip_and_a_name_gdal_does_not_know_read_the_same(tmp_path):
    z = sd.hgt_values(1201, seed=7)
    ref = open_dem(sd.write_hgt(tmp_path, 46, 8, z))
    (tmp_path / "zip").mkdir()
    zipped = open_dem(sd.write_hgt_zip(tmp_path / "zip", 46, 8, z))
    (tmp_path / "raw").mkdir()
    raw = open_dem(sd.write_hgt(tmp_path / "raw", 46, 8, z, suffix="v2.1.hgt"))  # read without GDAL
    for other in (zipped, raw):
        np.testing.assert_array_equal(other.values, ref.values)
        np.testing.assert_allclose(other.attrs["transform"], ref.attrs["transform"], rtol=0, atol=1e-12)
        assert other.attrs["registration"] == "point"


def test_hgt_neighbours_share_their_edge(tmp_path):
    """N46E008 + N46E009: the column on 9°E is in both files; the mosaic has it once (2401 columns)."""
    a, b = sd.hgt_values(1201, seed=1, voids=0), sd.hgt_values(1201, seed=2, voids=0)
    b[:, 0] = a[:, -1]  # a real pair agrees on the shared meridian
    dem = open_dem([sd.write_hgt(tmp_path, 46, 8, a), sd.write_hgt(tmp_path, 46, 9, b)])
    assert dem.shape == (1201, 2401)
    np.testing.assert_allclose(dem["x"].values[[0, 1200, -1]], [8.0, 9.0, 10.0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(dem.values[:, :1201], a.astype(np.float32))
    np.testing.assert_array_equal(dem.values[:, 1200:], b.astype(np.float32))


def test_truncated_or_misnamed_hgt_is_refused(tmp_path):
    z = sd.hgt_values(1201, voids=0)
    p = sd.write_hgt(tmp_path, 46, 8, z, suffix="v2.1.hgt")
    p.write_bytes(p.read_bytes()[:1_000_000])
    with pytest.raises(DEMError, match="truncated"):
        open_dem(p)
    q = tmp_path / "tile.hgt"
    q.write_bytes(z.astype(">i2").tobytes())
    with pytest.raises(DEMError, match="named after its tile"):
        open_dem(q)


# ----------------------------------------------------------------------------- ESRI ASCII, DTED
def test_esri_ascii_with_and_without_prj(tmp_path):
    cs = 3.0 * ARCSEC
    z = sd.terrain(10, 12, seed=4).astype(np.float64).round(2)
    z[4, 5] = np.nan
    with_prj = sd.write_esri_ascii(tmp_path / "a.asc", z, xll=8.0, yll=46.0, cellsize=cs, prj_crs="EPSG:4326")
    dem = open_dem(with_prj)
    assert pyproj.CRS.from_wkt(dem.attrs["crs_wkt"]).equals(pyproj.CRS.from_epsg(4326), ignore_axis_order=True)
    assert dem.attrs["registration"] == "area"
    np.testing.assert_allclose(dem.attrs["transform"], (cs, 0, 8.0, 0, -cs, 46.0 + 10 * cs), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(dem.values), np.isnan(z))
    np.testing.assert_allclose(dem.values, z, rtol=1e-7, equal_nan=True)
    bare = sd.write_esri_ascii(tmp_path / "b.asc", z, xll=8.0, yll=46.0, cellsize=cs)
    with pytest.raises(DEMError, match='crs="EPSG:4326"'):
        open_dem(bare)
    np.testing.assert_array_equal(open_dem(bare, crs="EPSG:4326").values, dem.values)
    centre = sd.write_esri_ascii(tmp_path / "c.asc", z, xll=8.0 + cs / 2, yll=46.0 + cs / 2, cellsize=cs,
                                 centre=True, prj_crs="EPSG:4326")
    np.testing.assert_allclose(open_dem(centre).attrs["transform"], dem.attrs["transform"], rtol=0, atol=1e-12)
    e0, n0 = 500000.0, 5200000.0
    utm = sd.write_esri_ascii(tmp_path / "u.asc", z, xll=e0, yll=n0, cellsize=30.0, prj_crs="EPSG:32632")
    assert pyproj.CRS.from_wkt(open_dem(utm).attrs["crs_wkt"]).to_epsg() == 32632


def test_dted_level1(tmp_path):
    z = sd.hgt_values(1201, seed=5, voids=0)
    p = sd.write_dted(tmp_path, 0, 6, z)
    if p is None:
        pytest.skip("this GDAL has no DTED writer")
    dem = open_dem(p)
    assert dem.shape == (1201, 1201) and dem.attrs["registration"] == "point"
    np.testing.assert_allclose(dem["x"].values[[0, -1]], [6.0, 7.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(dem["y"].values[[0, -1]], [1.0, 0.0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(dem.values, z.astype(np.float32))


def test_shadows_and_sky_view_on_a_dem_whose_first_row_is_on_the_pole(tmp_path):
    """A geographic DEM with cell centres on 90°N (a row with no east-west spacing): a run with
    sector shadows and the sky-view factor completes, and every cell, the pole row included,
    gets a sky-view factor in (0, 1] and a finite total (it failed with a ZeroDivisionError)."""
    import geoillum
    from badfiles import write_cfg
    from geoillum.pipeline import job
    from geoillum.config import load_config

    cell = 0.01  # [deg]
    z = sd.terrain(16, 16, seed=3, base_m=2800.0, relief_m=40.0)
    sd.geographic_tile(tmp_path / "pole.tif", z, west_deg=0.0, north_deg=90.0 + cell / 2, cell_deg=cell)
    cfg = write_cfg(tmp_path, dem="pole.tif", times="[2026-06-21T12:00:00Z]",
                    scene="{preset: planning, terrain: {shadows: true, sky_view: true, max_distance_km: 2}}",
                    output="path: out/stack.exr\nlayers: [sun.lux, total.lux, sky_view]")
    job.run_job(load_config(cfg), progress=False)
    ds = geoillum.open_stack(tmp_path / "out" / "stack.exr")
    assert float(ds["y"].values[0]) == pytest.approx(90.0)
    sv = ds["sky_view"].values
    assert np.all((sv > 0.0) & (sv <= 1.0)), sv[0]
    assert np.all(np.isfinite(ds["total.lux"].values)) and np.all(ds["sun.lux"].values[0, 0] > 0.0)
