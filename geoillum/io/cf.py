"""CF metadata shared by the GIS exports: units, grid mapping, x/y attributes, CF time, layer checks.

:func:`units_for` gives the CF/UDUNITS units of a layer name; :func:`grid_mapping_attrs`
and :func:`xy_coord_attrs` the attributes of ``spatial_ref`` and of ``x``/``y`` (from the
CRS, via pyproj).  Used by :mod:`geoillum.io.gis` (NetCDF, Zarr) and
:mod:`geoillum.io.geotiff`.
"""
from __future__ import annotations

import pathlib
from collections.abc import Mapping

import numpy as np

from ..errors import InputError
from .atomic import check_writable_folder
from .georef import Georef

__all__ = ["grid_mapping_attrs", "xy_coord_attrs", "units_for", "TIME_UNITS", "TIME_CALENDAR"]

TIME_UNITS = "seconds since 1970-01-01 00:00:00"
TIME_CALENDAR = "proleptic_gregorian"
_EPOCH = np.datetime64("1970-01-01T00:00:00", "ns")


def units_for(name: str) -> str | None:
    """CF/UDUNITS units of a geoillum layer name (``total.lux`` -> ``lux``), or None."""
    n = name.lower()
    if n.startswith("summary."):
        n = n[len("summary."):]
    if n.startswith("hours_") or n.endswith(("_h", ".hours")) or ".hours_" in n:
        return "h"
    if n.endswith("lux") or n.endswith((".lux.min", ".lux.mean", ".lux.max", ".lux.dark_min", ".lux.dark_mean",
                                         ".lux.dark_max")):
        return "lux"
    if n.endswith(("_direct_min", ".start_min", ".end_min")):  # minutes since the run's first timestep
        return "min"
    if n.startswith("luminance") or n.endswith("luminance") or n.endswith("_cd_m2"):
        return "cd m-2"
    if n.endswith("_deg"):
        return "degree"
    if n.endswith("_m") or n == "elevation":
        return "m"
    if n.endswith("shadow") or n.endswith("fraction") or n.endswith("sky_view"):
        return "1"
    if n.endswith("_km"):
        return "km"
    return None


def _crs(georef: Georef):
    from pyproj import CRS

    try:
        return CRS.from_wkt(georef.crs_wkt)
    except Exception as exc:  # pyproj.exceptions.CRSError
        raise InputError(f"crs_wkt cannot be read by pyproj: {exc}; pass a valid WKT") from exc


def grid_mapping_attrs(georef: Georef) -> dict[str, object]:
    """Attributes of the CF grid-mapping variable ``spatial_ref``."""
    crs = _crs(georef)
    attrs = dict(crs.to_cf())
    attrs["crs_wkt"] = georef.crs_wkt
    attrs["spatial_ref"] = georef.crs_wkt
    attrs["GeoTransform"] = georef.gdal_geotransform_str()
    return attrs


def xy_coord_attrs(georef: Georef) -> tuple[dict, dict]:
    """CF attributes of the ``x`` and ``y`` coordinates (from the CRS's axes)."""
    crs = _crs(georef)
    x_attrs, y_attrs = {}, {}
    for ax in crs.cs_to_cf():
        if ax.get("axis") == "X":
            x_attrs = dict(ax)
        elif ax.get("axis") == "Y":
            y_attrs = dict(ax)
    if not x_attrs:
        x_attrs = {"standard_name": "projection_x_coordinate", "axis": "X"}
    if not y_attrs:
        y_attrs = {"standard_name": "projection_y_coordinate", "axis": "Y"}
    return x_attrs, y_attrs


def seconds_since_epoch(time) -> float:
    t = np.datetime64(str(time).rstrip("Z") if isinstance(time, str) else time, "ns")
    return float((t - _EPOCH).astype("int64")) / 1e9


def variable_attrs(name: str, extra: Mapping | None = None) -> dict:
    attrs = {k: v for k, v in (extra or {}).items() if k not in ("grid_mapping", "units")}
    u = units_for(name)
    if extra and "units" in extra:
        u = extra["units"]
    if u:
        attrs["units"] = u
    attrs["grid_mapping"] = "spatial_ref"
    return attrs


def check_layer(name, arr, georef):
    if np.shape(arr) != (georef.height, georef.width):
        raise InputError(
            f"layer {name!r} has shape {np.shape(arr)!r}, expected (ny, nx) = {(georef.height, georef.width)!r}"
        )


def split_layer(ds):
    if "time" not in ds.dims:
        raise InputError("dataset needs a 'time' dimension (as returned by geoillum.open_stack)")
    timed = [n for n in ds.data_vars if ds[n].dims == ("time", "y", "x")]
    static = [n for n in ds.data_vars if ds[n].dims == ("y", "x")]
    other = [n for n in ds.data_vars if n not in timed and n not in static]
    if other:
        raise InputError(f"variables {other!r} are not (time, y, x) or (y, x): transpose or drop them")
    tcoords = [n for n in ds.coords if n != "time" and ds[n].dims == ("time",)]
    return timed, static, tcoords


def target_path(path, var_attrs: Mapping[str, Mapping] | None):
    """(final path, per-variable attrs) of an appender; the output folder must be writable."""
    path = pathlib.Path(path)
    check_writable_folder(path.parent if str(path.parent) else pathlib.Path("."))
    return path, dict(var_attrs or {})


def attr_value(v):
    """A global attribute as NetCDF/Zarr store it: dicts, lists and tuples as their str()."""
    return v if not isinstance(v, (dict, list, tuple)) else str(v)
