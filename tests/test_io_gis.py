"""NetCDF / Zarr / GeoTIFF exports: reopened by xarray, netCDF4, pyproj, rasterio and GDAL."""
from __future__ import annotations

import json

import numpy as np
import pytest

from geoillum.errors import InputError, OutputError
from geoillum.io.exr import ExrStackWriter, Georef, NightSummary, open_stack
from geoillum.io.gis import NetCDFAppender, ZarrAppender, write_geotiffs, write_netcdf, write_zarr

xr = pytest.importorskip("xarray")
pyproj = pytest.importorskip("pyproj")
rasterio = pytest.importorskip("rasterio")

NY, NX = 6, 9
GT = (345000.0, 30.0, 0.0, 5105000.0, 0.0, -25.0)
TIMES = np.array(["2026-12-14T22:00:00", "2026-12-14T23:00:00", "2026-12-15T00:30:00"], dtype="datetime64[ns]")
JD = np.array([2461389.4166666665, 2461389.4583333335, 2461389.5208333335])


def _stack(tmp_path, epsg=32632, gt=GT):
    """A small stack written as EXR and opened back: the Dataset form all exports take."""
    wkt = pyproj.CRS.from_epsg(epsg).to_wkt()
    g = Georef(wkt, gt, NX, NY)
    rng = np.random.default_rng(11)
    s = NightSummary()
    with ExrStackWriter(tmp_path / "s.exr", georef=g, attributes={"geoillum:scene": json.dumps({"a": 1}),
                                                                   "geoillum:version": "0.1.0"}) as w:
        w.add_terrain({"elevation": 500 + 1000 * rng.random((NY, NX))})
        for k, t in enumerate(TIMES):
            total = rng.random((NY, NX)) * 0.1
            total[1, 2] = np.nan
            w.add_timestep(t, {"total.lux": total, "luminance": total / np.pi},
                           {"geoillum:julian_date": JD[k], "geoillum:sun_altitude_deg": -30.0 - k})
            s.add(total, 1.0)
        w.add_summary(s)
    return open_stack(tmp_path / "s.exr"), g


@pytest.fixture
def stack(tmp_path):
    return _stack(tmp_path)


def _check_cf(back, ds, g):
    np.testing.assert_array_equal(back["time"].values, TIMES)
    for name in ds.data_vars:
        np.testing.assert_array_equal(back[name].values, ds[name].values)
        assert back[name].encoding.get("grid_mapping") == "spatial_ref"
    np.testing.assert_array_equal(back["julian_date"].values, JD)  # float64 survives
    assert "spatial_ref" in back.coords
    sr = back["spatial_ref"].attrs
    crs = pyproj.CRS.from_epsg(32632)
    assert pyproj.CRS.from_cf(sr) == crs  # CF grid-mapping attributes alone rebuild it
    assert pyproj.CRS.from_wkt(sr["crs_wkt"]) == crs
    assert sr["grid_mapping_name"] == "transverse_mercator"
    assert [float(v) for v in sr["GeoTransform"].split()] == list(GT)
    assert back["x"].attrs["standard_name"] == "projection_x_coordinate"
    assert back["y"].attrs["standard_name"] == "projection_y_coordinate"
    np.testing.assert_array_equal(back["x"].values, 345000.0 + 30.0 * (np.arange(NX) + 0.5))
    assert back["total.lux"].attrs["units"] == "lux"
    assert back["luminance"].attrs["units"] == "cd m-2"
    assert back["elevation"].attrs["units"] == "m"
    assert back["summary.hours_below_0.01lux"].attrs["units"] == "h"
    assert json.loads(back.attrs["scene"]) == {"a": 1}


def test_netcdf_cf_roundtrip(tmp_path, stack):
    ds, g = stack
    path = write_netcdf(ds, tmp_path / "out.nc")
    with xr.open_dataset(path, decode_coords="all") as back:
        _check_cf(back, ds, g)
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        assert nc.dimensions["time"].isunlimited()
        assert nc["time"].units == "seconds since 1970-01-01 00:00:00"
        assert nc["time"][0] == (TIMES[0] - np.datetime64("1970-01-01", "ns")) / np.timedelta64(1, "s")
        assert nc["total.lux"].grid_mapping == "spatial_ref"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.nc", "s.exr"]


def test_netcdf_georeferencing_read_by_gdal(tmp_path, stack):
    ds, g = stack
    path = write_netcdf(ds, tmp_path / "out.nc")
    with rasterio.open(f'netcdf:{path}:elevation') as src:
        assert src.crs == rasterio.crs.CRS.from_epsg(32632)
        assert src.transform.to_gdal() == pytest.approx(GT, abs=1e-6)
        np.testing.assert_array_equal(src.read(1), ds["elevation"].values)


def test_zarr_cf_roundtrip(tmp_path, stack):
    ds, g = stack
    path = write_zarr(ds, tmp_path / "out.zarr")
    back = xr.open_zarr(path, decode_coords="all")
    _check_cf(back, ds, g)
    assert back["total.lux"].encoding["chunks"][0] == 1
    with rasterio.open(f'ZARR:"{path}":/total.lux') as src:  # GDAL's Zarr driver
        assert src.crs == rasterio.crs.CRS.from_epsg(32632)
        assert src.transform.to_gdal() == pytest.approx(GT, abs=1e-6)
        assert src.count == len(TIMES)
        np.testing.assert_array_equal(src.read(3), ds["total.lux"].values[2])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.zarr", "s.exr"]
    # an existing store is replaced whole, with no leftovers
    write_zarr(ds.isel(time=slice(0, 1)), path)
    assert xr.open_zarr(path).sizes["time"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.zarr", "s.exr"]


@pytest.mark.parametrize("appender, name", [(NetCDFAppender, "a.nc"), (ZarrAppender, "a.zarr")])
def test_appender_failure_mid_stream_leaves_old_output(tmp_path, stack, appender, name):
    ds, g = stack
    final = tmp_path / name
    (write_netcdf if name.endswith(".nc") else write_zarr)(ds, final)
    before = xr.open_dataset(final, engine=None if name.endswith(".nc") else "zarr")["total.lux"].values.copy()
    with pytest.raises(KeyboardInterrupt):
        with appender(final, georef=g) as app:
            app.append(TIMES[0], {"total.lux": np.zeros((NY, NX))})
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "s.exr"])
    after = xr.open_dataset(final, engine=None if name.endswith(".nc") else "zarr")["total.lux"].values
    np.testing.assert_array_equal(after, before)
    with pytest.raises(InputError, match="layers"):
        with appender(tmp_path / ("b" + name), georef=g) as app:
            app.append(TIMES[0], {"total.lux": np.zeros((NY, NX))})
            app.append(TIMES[1], {"moon.lux": np.zeros((NY, NX))})
    assert not (tmp_path / ("b" + name)).exists()


def test_geotiffs_reopened_by_rasterio(tmp_path, stack):
    ds, g = stack
    out = tmp_path / "tif"
    out.mkdir()
    paths = write_geotiffs(ds, out, "alps", layers=["total.lux", "elevation"])
    names = sorted(p.name for p in out.iterdir())
    assert names == ["alps_elevation.tif", "alps_total.lux_2026-12-14T22-00-00Z.tif",
                     "alps_total.lux_2026-12-14T23-00-00Z.tif", "alps_total.lux_2026-12-15T00-30-00Z.tif"]
    assert len(paths) == 4
    with rasterio.open(out / "alps_total.lux_2026-12-15T00-30-00Z.tif") as src:
        assert src.crs == rasterio.crs.CRS.from_epsg(32632)
        assert src.transform.to_gdal() == GT
        assert src.dtypes[0] == "float32" and np.isnan(src.nodata)
        assert src.compression == rasterio.enums.Compression.deflate
        np.testing.assert_array_equal(src.read(1), ds["total.lux"].values[2])
        assert src.tags()["units"] == "lux"
    with rasterio.open(out / "alps_elevation.tif") as src:
        np.testing.assert_array_equal(src.read(1), ds["elevation"].values)
    with pytest.raises(InputError, match="moon.lux"):
        write_geotiffs(ds, out, "alps", layers=["moon.lux"])
    with pytest.raises(OutputError, match="does not exist"):
        write_geotiffs(ds, tmp_path / "nope", "alps")


def test_geographic_crs_coordinates(tmp_path):
    ds, g = _stack(tmp_path, epsg=4326, gt=(7.0, 0.01, 0.0, 46.5, 0.0, -0.01))
    path = write_netcdf(ds, tmp_path / "geo.nc")
    with xr.open_dataset(path, decode_coords="all") as back:
        assert back["x"].attrs["standard_name"] == "longitude"
        assert back["x"].attrs["units"] == "degrees_east"
        assert back["y"].attrs["standard_name"] == "latitude"
        assert back["spatial_ref"].attrs["grid_mapping_name"] == "latitude_longitude"
        assert pyproj.CRS.from_cf(back["spatial_ref"].attrs) == pyproj.CRS.from_epsg(4326)


def test_a_window_of_a_rotated_grid_is_rasterios_translated_transform():
    """Georef.window against rasterio/affine: ``transform * Affine.translation(col0, row0)``,
    on a geotransform with every term non-zero (rotation included)."""
    from affine import Affine

    gt = (345000.0, 30.0, 4.0, 5105000.0, -3.0, -25.0)  # GDAL order: x0, dx, rx, y0, ry, dy
    g = Georef("EPSG:32632", gt, 40, 30)
    a = Affine.from_gdal(*gt) * Affine.translation(7, 5)
    w = g.window(5, 7, 10, 12)
    assert w.geotransform == pytest.approx(a.to_gdal(), rel=0, abs=1e-9)
    assert (w.width, w.height) == (12, 10)


def test_georef_from_a_dem_whose_transform_is_an_affine():
    """A DEM's ``transform`` attribute as rasterio's Affine (9 numbers, the last row 0 0 1)."""
    import xarray as xr
    from affine import Affine

    t = Affine(30.0, 0.0, 345000.0, 0.0, -25.0, 5105000.0)
    dem = xr.DataArray(np.zeros((3, 4)), dims=("y", "x"), attrs={"crs_wkt": "EPSG:32632", "transform": t})
    g = Georef.from_dem(dem)
    assert g.geotransform == t.to_gdal() and (g.width, g.height) == (4, 3)


@pytest.mark.parametrize("wkt_attr", ["crs_wkt", "spatial_ref"])
def test_georef_from_a_dataset_with_either_wkt_attribute(wkt_attr):
    """CF writers (xarray, rioxarray) name the WKT ``crs_wkt``, GDAL's netCDF driver ``spatial_ref``:
    a ``spatial_ref`` coordinate with either one alone (and ``GeoTransform``) is read."""
    import xarray as xr

    wkt = "EPSG:32632"
    gt = (345000.0, 30.0, 0.0, 5105000.0, 0.0, -25.0)
    ds = xr.Dataset({"v": (("y", "x"), np.zeros((3, 4)))},
                    coords={"spatial_ref": ((), 0, {wkt_attr: wkt, "GeoTransform": " ".join(map(str, gt))})})
    g = Georef.from_dataset(ds)
    assert g.crs_wkt == wkt and g.geotransform == gt and (g.width, g.height) == (4, 3)
    if wkt_attr == "crs_wkt":  # with both, crs_wkt is the one taken
        ds["spatial_ref"].attrs["spatial_ref"] = "EPSG:4326"
        assert Georef.from_dataset(ds).crs_wkt == wkt
    bare = ds.copy()
    bare["spatial_ref"].attrs = {"GeoTransform": " ".join(map(str, gt))}
    with pytest.raises(InputError) as err:
        Georef.from_dataset(bare)
    assert "'spatial_ref' coordinate with 'crs_wkt' and 'GeoTransform'" in str(err.value)


@pytest.mark.parametrize(("attrs", "why"), [
    ({"transform": (30.0, 0.0, 345000.0, 0.0, -25.0, 5105000.0)}, "'crs_wkt'"),
    ({"crs_wkt": "EPSG:32632"}, "'transform'"),
    ({"crs_wkt": "EPSG:32632", "transform": (30.0, 0.0, 345000.0)}, "not enough values"),
    ({"crs_wkt": "EPSG:32632", "transform": (30.0, "x", 345000.0, 0.0, -25.0, 5105000.0)}, "could not convert"),
])
def test_a_dem_without_its_georeferencing_is_refused_saying_what_it_needs(attrs, why):
    """Georef.from_dem names the two attributes it needs, where they come from, and what was wrong."""
    import xarray as xr

    dem = xr.DataArray(np.zeros((3, 4)), dims=("y", "x"), attrs=attrs)
    with pytest.raises(InputError) as err:
        Georef.from_dem(dem)
    msg = str(err.value)
    assert "'crs_wkt'" in msg and "'transform'" in msg and "geoillum.open_dem" in msg, msg
    assert why in msg, msg


@pytest.mark.parametrize(("gt", "size", "says"), [
    ((345000.0, 30.0, 0.0, 5105000.0, 0.0), (4, 3), "geotransform must be 6 finite numbers"),
    ((345000.0, 30.0, 0.0, float("nan"), 0.0, -25.0), (4, 3), "geotransform must be 6 finite numbers"),
    ((345000.0, float("inf"), 0.0, 5105000.0, 0.0, -25.0), (4, 3), "geotransform must be 6 finite numbers"),
    ((345000.0, 30.0, 0.0, 5105000.0, 0.0, -25.0), (0, 3), "width and height must be >= 1, got 0 x 3"),
    ((345000.0, 30.0, 0.0, 5105000.0, 0.0, -25.0), (4, 0), "width and height must be >= 1, got 4 x 0"),
])
def test_a_bad_georef_is_refused_with_what_is_wrong(gt, size, says):
    """One bad number (or one bad side) is enough; the message says which rule and the value."""
    with pytest.raises(InputError) as err:
        Georef("EPSG:32632", gt, *size)
    assert says in str(err.value)


def test_a_georef_keeps_floats_and_ints():
    g = Georef("EPSG:32632", [345000, 30, 0, 5105000, 0, -25], 4.0, 3.0)
    assert g.geotransform == (345000.0, 30.0, 0.0, 5105000.0, 0.0, -25.0) and isinstance(g.geotransform, tuple)
    assert all(isinstance(v, float) for v in g.geotransform)
    assert (g.width, g.height) == (4, 3) and isinstance(g.width, int) and isinstance(g.height, int)
