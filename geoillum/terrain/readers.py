"""Read the DEMs users have into one terrain object (``open_dem``).

Formats: GeoTIFF/COG, SRTM ``.hgt`` and ``.hgt.zip`` (tile origin checked against, or taken
from, the file name), DTED, ESRI ASCII grid (``.asc`` with or without ``.prj``), anything else
GDAL reads (through rasterio), and NetCDF/Zarr through xarray (:mod:`._xr_reader`).  Several
tiles (a list or a glob) are mosaicked into one grid by :mod:`.mosaic`.

The result follows the DEM convention of ``CONTRIBUTING.md``: an ``xarray.DataArray`` with dims
``(y, x)``, 1-D cell-centre coordinates, nodata as NaN, elevations in metres, attrs ``crs_wkt``,
``transform`` (a, b, c, d, e, f), ``registration``, ``source``, ``nodata``, ``vertical_unit``,
and a scalar rioxarray-style ``spatial_ref`` coordinate.
"""
from __future__ import annotations

import glob as _glob
import os
import pathlib
import re
import zipfile

import numpy as np
import xarray as xr

from ..errors import DEMError, InputError
from ..userfiles import special_kind
from .dem import VERTICAL_UNITS_M, build_dem, vertical_factor  # noqa: F401  (re-exported)

XARRAY_SUFFIXES = (".nc", ".nc4", ".netcdf", ".cdf", ".zarr")
SUPPORTED = ("GeoTIFF/COG (.tif)", "SRTM .hgt / .hgt.zip", "DTED (.dt0/.dt1/.dt2)",
             "ESRI ASCII grid (.asc)", "NetCDF (.nc)", "Zarr (.zarr)", "other GDAL rasters")
_HGT_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})", re.IGNORECASE)


def open_dem(path, *, crs=None, bbox=None, check_size: bool = True) -> xr.DataArray:
    """Open a DEM file, a list of tiles, or a glob of tiles as one terrain grid.

    Parameters
    ----------
    path : str, os.PathLike or list of them — a DEM file, a glob pattern (``"tiles/*.hgt"``) or
        a list of adjacent tiles to mosaic.
    crs : str or pyproj.CRS, optional — horizontal CRS to use where the file has none (an
        ``.asc`` without ``.prj``); it overrides nothing that the file declares.
    bbox : tuple of float, optional — ``(west, south, east, north)`` [deg] crop (cells whose
        centres fall inside are kept).
    check_size : bool — refuse a grid without one 3×3 block of valid cells (the normals
        stencil); False only to describe a file (``geoillum info``).

    Returns
    -------
    xarray.DataArray — elevation [m], dims ``(y, x)``, nodata as NaN (see module docstring).

    Raises
    ------
    DEMError — a file that is missing, truncated, of unknown format, all nodata, without a CRS,
        with an unknown vertical unit, smaller than 3×3 valid cells, or tiles that are not adjacent.
    """
    paths = _expand(path)
    if len(paths) == 1:
        dem = read_one(paths[0], crs=crs)
    else:
        from .mosaic import mosaic

        dem = mosaic([read_one(p, crs=crs) for p in paths])
    if bbox is not None:
        return crop_bbox(dem, bbox, check_size=check_size)
    return require_stencil(dem) if check_size else dem


STENCIL_CELLS = 3  #: the normals stencil is 3×3 cells (Horn, Zevenbergen–Thorne)


def require_stencil(dem: xr.DataArray, *, bbox=None) -> xr.DataArray:
    """``dem`` itself when it holds one 3×3 block of valid cells, else a DEMError naming its source."""
    ny, nx = dem.shape
    name = f"{dem.attrs.get('source')!r}" + ("" if bbox is None else f" cropped to bbox {list(bbox)!r}")
    need = f"the normals stencil needs at least {STENCIL_CELLS}×{STENCIL_CELLS} valid-grid cells"
    if ny < STENCIL_CELLS or nx < STENCIL_CELLS:
        raise DEMError(f"{name} is {nx}×{ny} cells; {need}; use a larger DEM" + ("" if bbox is None else " or bbox"))
    valid = np.isfinite(np.asarray(dem.values))
    rows = valid[:-2] & valid[1:-1] & valid[2:]
    if not (rows[:, :-2] & rows[:, 1:-1] & rows[:, 2:]).any():
        raise DEMError(f"{name} has no 3×3 block of valid (not nodata) cells; {need}; check the nodata value "
                       "or pick another area")
    return dem


def _expand(path) -> list[str]:
    if isinstance(path, (list, tuple)):
        out = []
        for p in path:
            out.extend(_expand(p))
        if not out:
            raise InputError("open_dem: the list of DEM paths is empty; pass at least one file")
        return out
    s = os.fspath(path)
    if any(ch in s for ch in "*?["):
        found = sorted(_glob.glob(s))
        if not found:
            raise DEMError(f"{s!r}: the glob matches no file; check the folder and pattern")
        return found
    return [s]


def read_one(path: str, *, crs=None) -> xr.DataArray:
    """Read one DEM file (any supported format) into the terrain ``DataArray``."""
    p = pathlib.Path(path)
    if not p.exists():
        raise DEMError(f"{str(p)!r}: no such DEM file; check the path")
    lower = p.name.lower()
    if lower.endswith(XARRAY_SUFFIXES) or (p.is_dir() and (p / ".zgroup").exists()
                                            or p.is_dir() and (p / "zarr.json").exists()):
        from ._xr_reader import read_xarray

        return read_xarray(p, crs=crs)
    if p.is_dir():
        raise DEMError(f"{str(p)!r} is a folder, not a DEM; pass a file, a list or a glob")
    special = special_kind(p)
    if special:
        raise DEMError(f"{str(p)!r} is {special}, not a DEM file (GDAL reads a DEM with random access); "
                       "save it to a file and pass that")
    return _read_rasterio(p, crs=crs)


def _gdal_path(p: pathlib.Path) -> tuple[str, str | None]:
    """The path GDAL should open and the SRTM tile name that fixes its origin (if any)."""
    lower = p.name.lower()
    if lower.endswith(".zip"):
        try:
            with zipfile.ZipFile(p) as zf:
                members = [n for n in zf.namelist() if not n.endswith("/")]
        except (zipfile.BadZipFile, OSError) as exc:
            raise DEMError(f"{str(p)!r}: not a readable zip archive ({exc}); the file may be "
                           f"truncated, download it again") from None
        hgts = [n for n in members if n.lower().endswith(".hgt")]
        pick = hgts or members
        if len(pick) != 1:
            raise DEMError(f"{str(p)!r}: expected one DEM inside the zip, found {members!r}; "
                           f"unzip it and pass the DEM file")
        return f"/vsizip/{p}/{pick[0]}", (pick[0] if hgts else None)
    return str(p), (p.name if lower.endswith(".hgt") else None)


def _read_rasterio(p: pathlib.Path, *, crs=None) -> xr.DataArray:
    import rasterio
    from rasterio.errors import RasterioError

    gpath, hgt_name = _gdal_path(p)
    try:
        with rasterio.open(gpath) as src:
            band = src.read(1, masked=False)
            meta = dict(crs=src.crs, transform=src.transform, nodata=src.nodata,
                        units=(src.units or (None,))[0], tags=src.tags(), driver=src.driver,
                        scale=(src.scales or (1.0,))[0], offset=(src.offsets or (0.0,))[0])
    except RasterioError as exc:
        if hgt_name and p.suffix.lower() == ".hgt":
            return _read_raw_hgt(p)
        msg = str(exc)
        if "not recognized" in msg or "not a supported" in msg.lower():
            raise DEMError(f"{str(p)!r}: unknown DEM format (GDAL: {msg.strip()}); convert it to "
                           f"one of: {', '.join(SUPPORTED)}") from None
        raise DEMError(f"{str(p)!r}: cannot read the DEM, the file looks truncated or corrupt "
                       f"(GDAL: {msg.strip()}); download or export it again") from None
    if meta["crs"] is None:
        if crs is None:
            raise DEMError(
                f"{str(p)!r} has no CRS (no .prj beside an .asc, or an untagged raster); pass "
                f"crs=\"EPSG:4326\" to open_dem (or set dem.crs in the config, or --crs on the "
                f"command line), or write a .prj file next to it")
        meta["crs"] = crs
    else:  # an ESRI .prj or a GeoTIFF key set that names a known EPSG code: keep the EPSG CRS
        try:
            epsg = meta["crs"].to_epsg()
        except Exception:  # noqa: BLE001 - no code is fine
            epsg = None
        meta["crs"] = f"EPSG:{epsg}" if epsg else meta["crs"].to_wkt()
    if hgt_name:
        _check_hgt_origin(p, hgt_name, meta["transform"])
    reg = str(meta["tags"].get("AREA_OR_POINT", "Area")).strip().lower()
    registration = "point" if reg.startswith("point") else "area"
    z = band.astype(np.float64 if band.dtype == np.float64 else np.float32)
    nod = meta["nodata"]
    all_nodata = None  # known without a scan of z for integer bands with a nodata value
    if nod is not None and not np.isnan(nod):  # (NaN nodata is NaN already)
        # compare in the band's own dtype where the nodata value is one of its values (an
        # integer compare is cheaper than a float one); mask in place, without a temporary
        exact = band.dtype.kind in "iu" and float(nod).is_integer() and \
            np.iinfo(band.dtype).min <= nod <= np.iinfo(band.dtype).max
        bad = band == band.dtype.type(nod) if exact else z == nod
        np.copyto(z, np.nan, where=bad)
        if band.dtype.kind in "iu":
            all_nodata = bool(bad.all())
    if meta["scale"] not in (None, 1.0) or meta["offset"] not in (None, 0.0):
        z = z * (meta["scale"] or 1.0) + (meta["offset"] or 0.0)
    return build_dem(z, transform=tuple(meta["transform"])[:6], crs=meta["crs"],
                     registration=registration, source=str(p), nodata=nod,
                     vertical_unit=meta["units"], check_empty=all_nodata is not False)


def _tile_origin(name: str) -> tuple[float, float] | None:
    """SW corner (lat, lon) [deg] of an SRTM tile named like ``N22W160...``."""
    m = _HGT_NAME.match(pathlib.Path(name).name)
    if m is None:
        return None
    lat = float(m.group(2)) * (1 if m.group(1).upper() == "N" else -1)
    lon = float(m.group(4)) * (1 if m.group(3).upper() == "E" else -1)
    return lat, lon


def _check_hgt_origin(p, hgt_name, transform):
    origin = _tile_origin(hgt_name) or _tile_origin(p.name)
    if origin is None:
        return
    lat0, lon0 = origin
    a, _, c, _, e, f = tuple(transform)[:6]
    west_centre, north_centre = c + 0.5 * a, f + 0.5 * e
    if abs(west_centre - lon0) > 0.25 * abs(a) or abs(north_centre - (lat0 + 1)) > 0.25 * abs(e):
        raise DEMError(f"{str(p)!r}: the georeferencing (NW cell centre {north_centre:.6f}, "
                       f"{west_centre:.6f}) disagrees with the tile name (SW corner {lat0:g}, "
                       f"{lon0:g}); rename the file after its tile")


def _read_raw_hgt(p: pathlib.Path) -> xr.DataArray:
    """Raw big-endian int16 SRTM tile whose name GDAL does not recognise (``N44W072v2.hgt``)."""
    origin = _tile_origin(p.name)
    size = p.stat().st_size
    n = {1201 * 1201 * 2: 1201, 3601 * 3601 * 2: 3601}.get(size)
    if origin is None:
        raise DEMError(f"{str(p)!r}: an .hgt file must be named after its tile (like "
                       f"'N44W072.hgt') so that its origin is known; rename it")
    if n is None:
        raise DEMError(f"{str(p)!r}: {size} bytes is not an SRTM tile (1201x1201 or 3601x3601 "
                       f"int16); the file looks truncated, download it again")
    z = np.fromfile(p, dtype=">i2").reshape(n, n).astype(np.float32)
    z[z == -32768] = np.nan
    lat0, lon0 = origin
    step = 1.0 / (n - 1)
    transform = (step, 0.0, lon0 - step / 2, 0.0, -step, lat0 + 1 + step / 2)
    return build_dem(z, transform=transform, crs="EPSG:4326", registration="point",
                     source=str(p), nodata=-32768.0, vertical_unit="m")


def _bbox_within_a_cell(dem, crs, west, south, east, north) -> bool:
    """True when a geographic bbox meets the DEM's cells (their edges) but holds no cell centre."""
    if not crs.is_geographic:
        return False
    a, e = abs(dem.attrs["transform"][0]), abs(dem.attrs["transform"][4])
    x, y = dem["x"].values, dem["y"].values
    span = (east - west) % 360.0 or 360.0
    meets_x = ((x + a / 2 - west) % 360.0 <= span + a)
    meets_y = (y + e / 2 >= south) & (y - e / 2 <= north)
    return bool(meets_x.any() and meets_y.any())


def crop_bbox(dem: xr.DataArray, bbox, *, check_size: bool = True) -> xr.DataArray:
    """Keep the cells whose centres lie in ``bbox = (west, south, east, north)`` [deg].

    Refuses (DEMError) a crop without one 3×3 block of valid cells unless ``check_size`` is False.
    """
    import pyproj

    try:
        west, south, east, north = (float(v) for v in bbox)
    except (TypeError, ValueError):
        raise InputError(f"bbox must be (west, south, east, north) in degrees, got {bbox!r}") from None
    if not south < north:
        raise InputError(f"bbox south must be < north, got {bbox!r}")
    crs = pyproj.CRS.from_wkt(dem.attrs["crs_wkt"])
    x, y = dem["x"].values, dem["y"].values
    if crs.is_geographic:
        span = (east - west) % 360.0 or 360.0
        keep_x = ((x - west) % 360.0) <= span
        keep_y = (y >= south) & (y <= north)
    else:
        from .geometry import to_lonlat

        xx, yy = np.meshgrid(x, y)
        lon, lat = to_lonlat(crs, xx, yy)
        span = (east - west) % 360.0 or 360.0
        inside = (((lon - west) % 360.0) <= span) & (lat >= south) & (lat <= north)
        keep_x, keep_y = inside.any(axis=0), inside.any(axis=1)
    if (not keep_x.any() or not keep_y.any()) and check_size and _bbox_within_a_cell(dem, crs, west, south, east, north):
        raise DEMError(f"{dem.attrs.get('source')!r} cropped to bbox {list(bbox)!r} holds no cell centre; the "
                       f"normals stencil needs at least {STENCIL_CELLS}×{STENCIL_CELLS} valid-grid cells; use a "
                       "larger bbox")
    if not keep_x.any() or not keep_y.any():
        raise InputError(f"bbox {bbox!r} does not overlap the DEM {dem.attrs.get('source')!r}; "
                         f"check the order (west, south, east, north)")
    ix, iy = np.flatnonzero(keep_x), np.flatnonzero(keep_y)
    out = dem.isel(x=slice(ix[0], ix[-1] + 1), y=slice(iy[0], iy[-1] + 1))
    a, b, c, d, e, f = dem.attrs["transform"]
    t = (a, b, c + a * ix[0], d, e, f + e * iy[0])
    out.attrs = dict(dem.attrs, transform=t)
    ref_attrs = dict(dem["spatial_ref"].attrs,
                     GeoTransform=" ".join(repr(v) for v in (t[2], a, b, t[5], d, e)))
    out = out.assign_coords(spatial_ref=xr.Variable((), 0, attrs=ref_attrs))
    return require_stencil(out, bbox=bbox) if check_size else out
