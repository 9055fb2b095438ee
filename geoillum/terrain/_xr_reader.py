"""NetCDF / Zarr DEMs through xarray: find the elevation variable, its axes and its CRS."""
from __future__ import annotations

import pathlib

import numpy as np

from ..errors import DEMError

#: names tried, in order, for the elevation variable when a file holds several
ELEVATION_NAMES = ("elevation", "elevation_m", "elev", "z", "height", "altitude", "dem",
                   "band1", "topo", "hgt")
_X_NAMES = ("x", "lon", "longitude", "easting")
_Y_NAMES = ("y", "lat", "latitude", "northing")


def _pick(names, candidates):
    low = {n.lower(): n for n in names}
    for c in candidates:
        if c in low:
            return low[c]
    return None


def read_xarray(p: pathlib.Path, *, crs=None):
    """Read a NetCDF or Zarr DEM into the terrain ``DataArray`` (see :func:`readers.open_dem`)."""
    import xarray as xr

    from .dem import build_dem

    src = str(p)
    try:
        if p.name.lower().endswith(".zarr") or p.is_dir():
            ds = xr.open_zarr(p, mask_and_scale=True)
        else:
            ds = xr.open_dataset(p, mask_and_scale=True)
    except Exception as exc:  # noqa: BLE001 - any backend failure is a bad file for the user
        raise DEMError(f"{src!r}: cannot open with xarray ({type(exc).__name__}: {exc}); the file "
                       f"may be truncated, or not NetCDF/Zarr") from None
    with ds:
        data_vars = [v for v in ds.data_vars if ds[v].ndim == 2]
        if not data_vars:
            raise DEMError(f"{src!r}: no 2-D data variable to use as elevation; found "
                           f"{list(ds.data_vars)!r}")
        name = data_vars[0] if len(data_vars) == 1 else _pick(data_vars, ELEVATION_NAMES)
        if name is None:
            raise DEMError(f"{src!r}: several 2-D variables {data_vars!r} and none is named like "
                           f"elevation ({', '.join(ELEVATION_NAMES)}); keep only the DEM variable")
        var = ds[name]
        ydim, xdim = var.dims
        xname = _pick(list(var.coords) + [xdim], _X_NAMES) or xdim
        yname = _pick(list(var.coords) + [ydim], _Y_NAMES) or ydim
        if xname not in ds.variables or yname not in ds.variables:
            raise DEMError(f"{src!r}: variable {name!r} has no 1-D x/y or lon/lat coordinates")
        x = np.asarray(ds[xname].values, dtype=np.float64)
        y = np.asarray(ds[yname].values, dtype=np.float64)
        if x.ndim != 1 or y.ndim != 1 or x.size < 2 or y.size < 2:
            raise DEMError(f"{src!r}: coordinates {xname!r}/{yname!r} must be 1-D and regular "
                           f"(curvilinear grids are not supported); regrid it first")
        z = np.asarray(var.transpose(ydim, xdim).values)
        z = z.astype(np.float64 if z.dtype == np.float64 else np.float32)
        nodata = var.encoding.get("_FillValue", var.attrs.get("missing_value", np.nan))
        file_crs = None
        gm = var.attrs.get("grid_mapping")
        for cand in ([gm] if gm else []) + ["spatial_ref", "crs"]:
            if cand and cand in ds.variables:
                a = ds[cand].attrs
                file_crs = a.get("crs_wkt") or a.get("spatial_ref")
                if file_crs is None and a.get("grid_mapping_name"):
                    import pyproj

                    file_crs = pyproj.CRS.from_cf(dict(a)).to_wkt()
                if file_crs:
                    break
        if file_crs is None and xname.lower() in ("lon", "longitude") or (
                file_crs is None and str(ds[xname].attrs.get("units", "")).startswith("degree")):
            file_crs = "EPSG:4326"
        if file_crs is None:
            file_crs = crs
        if file_crs is None:
            raise DEMError(f"{src!r} has no CRS (no grid_mapping/spatial_ref variable, and the "
                           f"coordinates are not lon/lat); pass crs=\"EPSG:<code>\" to open_dem "
                           f"or set dem.crs in the config")
        unit = var.attrs.get("units")
        reg = str(var.attrs.get("AREA_OR_POINT", ds.attrs.get("AREA_OR_POINT", "Area"))).lower()
    if y[-1] > y[0]:  # south-up (ascending latitude, common in NetCDF): flip to north-up
        y, z = y[::-1], z[::-1]
    if x[-1] < x[0]:
        x, z = x[::-1], z[:, ::-1]
    z = np.ascontiguousarray(z)
    dx, dy = (x[-1] - x[0]) / (x.size - 1), (y[-1] - y[0]) / (y.size - 1)
    if not (np.allclose(np.diff(x), dx, rtol=1e-6, atol=0) and
            np.allclose(np.diff(y), dy, rtol=1e-6, atol=0)):
        raise DEMError(f"{src!r}: the x/y coordinates are not evenly spaced; regrid the DEM to a "
                       f"regular grid first")
    transform = (dx, 0.0, x[0] - dx / 2, 0.0, dy, y[0] - dy / 2)
    return build_dem(z, transform=transform, crs=file_crs,
                     registration="point" if reg.startswith("point") else "area", source=src,
                     nodata=float(nodata) if nodata is not None else np.nan,
                     vertical_unit=unit)
