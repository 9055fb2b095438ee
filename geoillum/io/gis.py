"""GIS exports of a stack: CF NetCDF, Zarr and GeoTIFF, streamed one timestep at a time.

The in-memory form is the ``xarray.Dataset`` of :func:`geoillum.io.exr.open_stack`:
``(time, y, x)`` layers, ``(y, x)`` static layers, ``(time,)`` coordinates
(``sun_altitude_deg``...), and a scalar ``spatial_ref`` coordinate.

Every file carries a CF grid-mapping variable ``spatial_ref`` (``pyproj.CRS.to_cf()``
attributes plus ``crs_wkt``, ``spatial_ref`` and ``GeoTransform`` for GDAL/rioxarray),
``grid_mapping = "spatial_ref"`` on each data variable, CF attributes on ``x``/``y``
(``projection_x_coordinate`` or ``longitude``...), ``units`` (``lux``, ``cd m-2``...),
and CF time ``seconds since 1970-01-01 00:00:00`` (float64, UTC, proleptic Gregorian).
Variable names are the EXR channel names (``total.lux``); NetCDF and Zarr accept dots.

All writers are atomic: they write a hidden temp file/folder next to the output and
rename it into place only when complete.

This module holds the NetCDF and Zarr writers; the CF metadata helpers live in
:mod:`geoillum.io.cf`, the GeoTIFF writers in :mod:`geoillum.io.geotiff`; both are
re-exported here.
"""
from __future__ import annotations

import contextlib
import os
import pathlib
from collections.abc import Mapping

import numpy as np

from ..errors import GeoillumError, InputError
from .atomic import temp_name, remove_path, replace_path
from .space import write_error
from .cf import (TIME_CALENDAR, TIME_UNITS, attr_value, check_layer, seconds_since_epoch, split_layer, target_path, variable_attrs, grid_mapping_attrs, units_for, xy_coord_attrs)
from .geotiff import write_geotiff, write_geotiffs
from .georef import Georef

__all__ = [
    "NetCDFAppender",
    "ZarrAppender",
    "write_netcdf",
    "write_zarr",
    "write_geotiff",
    "write_geotiffs",
    "grid_mapping_attrs",
    "xy_coord_attrs",
    "units_for",
    "TIME_UNITS",
]


# ----------------------------------------------------------------------------- NetCDF
def _failed(path, what, exc, needed_bytes=0):
    """A writer library's exception (netCDF4's ``RuntimeError("NetCDF: HDF error")``, Zarr's
    ``OSError(ENOSPC)``...) as an ``OutputError`` naming ``path``; geoillum's own errors and
    ``KeyboardInterrupt`` pass through.  Call it before the temp output is removed."""
    if isinstance(exc, GeoillumError) or not isinstance(exc, Exception):
        return exc
    return write_error(path, what, exc, needed_bytes=needed_bytes)


def _reraise(err, exc):
    if err is exc:
        raise exc
    raise err from exc


class _Atomic:
    """Context manager for the appenders: ``close()`` on success, ``abort()`` on an exception
    (the temp output is removed and any existing output stays untouched)."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False


class NetCDFAppender(_Atomic):
    """Write a CF NetCDF-4 file one timestep at a time (unlimited ``time`` dimension).

    Parameters
    ----------
    path : path-like
        Final ``.nc`` file; written as a hidden temp file, renamed on :meth:`close`.
    georef : Georef
    static : mapping of str to ndarray (ny, nx), optional
        Time-independent layers (``elevation`` [m], ``slope_deg``...).
    attrs : mapping, optional
        Global attributes (``scene`` JSON, ``version``).
    complevel : int
        zlib level (0 = none); chunks are one timestep.

    Use :meth:`append` per timestep, then :meth:`close`; as a context manager an
    exception removes the temp file and leaves any existing output untouched.
    """

    def __init__(self, path, *, georef: Georef, static: Mapping[str, np.ndarray] | None = None,
                 attrs: Mapping[str, object] | None = None, var_attrs: Mapping[str, Mapping] | None = None,
                 complevel: int = 4):
        import netCDF4

        self.path, self.var_attrs = target_path(path, var_attrs)
        self.georef = georef
        self.complevel = int(complevel)
        self.tmp = temp_name(self.path)
        self._layers: list[str] | None = None
        self._coords: list[str] = []
        try:
            self.nc = netCDF4.Dataset(str(self.tmp), "w", format="NETCDF4")
            nc = self.nc
            nc.setncattr("Conventions", "CF-1.8")
            for k, v in (attrs or {}).items():
                nc.setncattr(str(k), attr_value(v))
            nc.createDimension("time", None)
            nc.createDimension("y", georef.height)
            nc.createDimension("x", georef.width)
            t = nc.createVariable("time", "f8", ("time",))
            t.setncatts({"standard_name": "time", "long_name": "time (UTC)", "units": TIME_UNITS,
                         "calendar": TIME_CALENDAR, "axis": "T"})
            x_attrs, y_attrs = xy_coord_attrs(georef)
            x = nc.createVariable("x", "f8", ("x",))
            x.setncatts(x_attrs)
            x[:] = georef.x_coords()
            y = nc.createVariable("y", "f8", ("y",))
            y.setncatts(y_attrs)
            y[:] = georef.y_coords()
            sr = nc.createVariable("spatial_ref", "i4", ())
            sr.setncatts(grid_mapping_attrs(georef))
            for name, arr in (static or {}).items():
                check_layer(name, arr, georef)
                v = self._create(name, ("y", "x"))
                v[:, :] = np.asarray(arr, dtype=np.float32)
        except BaseException as exc:
            err = _failed(self.path, "NetCDF", exc, 4 * georef.height * georef.width * (1 + len(static or {})))
            self._abort()
            _reraise(err, exc)

    def _create(self, name, dims):
        kw = {"zlib": self.complevel > 0, "complevel": max(self.complevel, 1), "fill_value": np.float32(np.nan)}
        if dims[0] == "time":
            kw["chunksizes"] = (1, self.georef.height, self.georef.width)
        v = self.nc.createVariable(name, "f4", dims, **kw)
        v.setncatts(variable_attrs(name, self.var_attrs.get(name)))
        return v

    def add_static(self, layers: Mapping[str, np.ndarray]) -> None:
        """More ``(y, x)`` layers (a run's night summary, written after its timesteps)."""
        try:
            for name, arr in layers.items():
                check_layer(name, arr, self.georef)
                v = self._create(name, ("y", "x"))
                v[:, :] = np.asarray(arr, dtype=np.float32)
        except BaseException as exc:
            err = _failed(self.path, "NetCDF", exc, 4 * self.georef.height * self.georef.width * len(layers))
            self._abort()
            _reraise(err, exc)

    def append(self, time, layers: Mapping[str, np.ndarray], coords: Mapping[str, float] | None = None) -> None:
        """Append one timestep: ``layers`` (ny, nx) and per-time scalars ``coords``."""
        nc = self.nc
        try:
            k = len(nc.dimensions["time"])
            if self._layers is None:
                self._layers = list(layers)
                self._coords = list(coords or {})
                for name in self._layers:
                    self._create(name, ("time", "y", "x"))
                for name in self._coords:
                    c = nc.createVariable(name, "f8", ("time",), fill_value=np.nan)
                    u = units_for(name)
                    if u:
                        c.units = u
                coord_list = " ".join(self._coords)
                if coord_list:
                    for name in self._layers:
                        nc[name].coordinates = coord_list
            if set(layers) != set(self._layers):
                raise InputError(f"timestep {k} has layers {sorted(layers)!r}, the first had {sorted(self._layers)!r}")
            nc["time"][k] = seconds_since_epoch(time)
            for name, arr in layers.items():
                check_layer(name, arr, self.georef)
                nc[name][k, :, :] = np.asarray(arr, dtype=np.float32)
            for name in self._coords:
                nc[name][k] = float((coords or {}).get(name, np.nan))
        except BaseException as exc:
            err = _failed(self.path, "NetCDF", exc, 4 * self.georef.height * self.georef.width * len(layers))
            self._abort()
            _reraise(err, exc)

    def abort(self):
        """Remove the temp file; an existing output stays untouched."""
        self._abort()

    def _abort(self):
        with contextlib.suppress(Exception):
            self.nc.close()
        # a close that failed (a full disk) leaves HDF5 holding the file open: empty it, so that
        # removing it frees the space now, not when the process exits
        with contextlib.suppress(OSError):
            os.truncate(self.tmp, 0)
        remove_path(self.tmp)

    def close(self) -> pathlib.Path:
        """Close and rename into place; returns the final path."""
        try:
            self.nc.close()  # HDF5 flushes here: a full disk fails here too
            replace_path(self.tmp, self.path)
        except BaseException as exc:
            err = _failed(self.path, "NetCDF", exc)
            self._abort()
            _reraise(err, exc)
        return self.path



# ----------------------------------------------------------------------------- Zarr
class ZarrAppender(_Atomic):
    """Write a CF Zarr store one timestep at a time (``to_zarr(append_dim="time")``).

    Same arguments as :class:`NetCDFAppender`; the store is written to a hidden temp
    folder and renamed into place (an old store is replaced) on :meth:`close`.
    """

    def __init__(self, path, *, georef: Georef, static: Mapping[str, np.ndarray] | None = None,
                 attrs: Mapping[str, object] | None = None, var_attrs: Mapping[str, Mapping] | None = None,
                 zarr_format: int = 2):
        self.path, self.var_attrs = target_path(path, var_attrs)
        self.georef = georef
        self.attrs = {"Conventions": "CF-1.8", **{k: attr_value(v) for k, v in (attrs or {}).items()}}
        self.static = dict(static or {})
        for name, arr in self.static.items():
            check_layer(name, arr, georef)
        self.zarr_format = zarr_format
        self.tmp = temp_name(self.path)
        self._n = 0
        self._layers = None

    def _frame(self, time, layers, coords, first):
        import xarray as xr

        g = self.georef
        x_attrs, y_attrs = xy_coord_attrs(g)
        data = {n: (("time", "y", "x"), np.asarray(a, dtype=np.float32)[None], variable_attrs(n, self.var_attrs.get(n)))
                for n, a in layers.items()}
        cds = {"time": ("time", np.array([np.datetime64(str(time).rstrip("Z") if isinstance(time, str) else time, "ns")])),
               **{n: ("time", np.array([float(v)]), ({"units": units_for(n)} if units_for(n) else {}))
                  for n, v in (coords or {}).items()}}
        if first:
            data.update({n: (("y", "x"), np.asarray(a, dtype=np.float32), variable_attrs(n, self.var_attrs.get(n)))
                         for n, a in self.static.items()})
            cds.update({"x": ("x", g.x_coords(), x_attrs), "y": ("y", g.y_coords(), y_attrs),
                        "spatial_ref": ((), np.int32(0), grid_mapping_attrs(g))})
        # appends must repeat the global attrs: to_zarr(append_dim=...) rewrites them
        ds = xr.Dataset(data, coords=cds, attrs=self.attrs)
        ds["time"].attrs.update({"standard_name": "time", "long_name": "time (UTC)", "axis": "T"})
        # grid_mapping is a CF encoding attribute for xarray: move it to encoding; GDAL's Zarr
        # driver reads the CRS from each array's _CRS attribute (it does not follow grid_mapping)
        for n in ds.data_vars:
            ds[n].encoding["grid_mapping"] = ds[n].attrs.pop("grid_mapping")
            ds[n].attrs["_CRS"] = {"wkt": g.crs_wkt}
        return ds

    def append(self, time, layers: Mapping[str, np.ndarray], coords: Mapping[str, float] | None = None) -> None:
        """Append one timestep: ``layers`` (ny, nx) and per-time scalars ``coords``."""
        try:
            for name, arr in layers.items():
                check_layer(name, arr, self.georef)
            first = self._n == 0
            if first:
                self._layers = set(layers)
            elif set(layers) != self._layers:
                raise InputError(f"timestep {self._n} has layers {sorted(layers)!r}, the first had {sorted(self._layers)!r}")
            ds = self._frame(time, layers, coords, first)
            kw = {} if self.zarr_format is None else {"zarr_format": self.zarr_format}
            if first:
                enc = {"time": {"units": TIME_UNITS, "calendar": TIME_CALENDAR, "dtype": "float64"}}
                ds.to_zarr(str(self.tmp), mode="w-", encoding=enc, consolidated=True, **kw)
            else:
                ds.to_zarr(str(self.tmp), append_dim="time", consolidated=True, **kw)
            self._n += 1
        except BaseException as exc:
            err = _failed(self.path, "Zarr store", exc, 4 * self.georef.height * self.georef.width * len(layers))
            remove_path(self.tmp)
            _reraise(err, exc)

    def add_static(self, layers: Mapping[str, np.ndarray]) -> None:
        """More ``(y, x)`` layers after the timesteps (a run's night summary)."""
        import xarray as xr

        try:
            for name, arr in layers.items():
                check_layer(name, arr, self.georef)
            ds = xr.Dataset({n: (("y", "x"), np.asarray(a, dtype=np.float32), variable_attrs(n, self.var_attrs.get(n)))
                             for n, a in layers.items()}, attrs=self.attrs)
            for n in ds.data_vars:
                ds[n].encoding["grid_mapping"] = ds[n].attrs.pop("grid_mapping")
                ds[n].attrs["_CRS"] = {"wkt": self.georef.crs_wkt}  # for GDAL (see _frame)
            ds.to_zarr(str(self.tmp), mode="a", consolidated=True,
                       **({} if self.zarr_format is None else {"zarr_format": self.zarr_format}))
        except BaseException as exc:
            err = _failed(self.path, "Zarr store", exc, 4 * self.georef.height * self.georef.width * len(layers))
            remove_path(self.tmp)
            _reraise(err, exc)

    def close(self) -> pathlib.Path:
        """Rename the store into place; returns the final path."""
        if self._n == 0:
            raise InputError(f"Zarr store {str(self.path)!r} has no timesteps: call append() at least once")
        try:
            replace_path(self.tmp, self.path)
        except BaseException as exc:
            err = _failed(self.path, "Zarr store", exc)
            remove_path(self.tmp)
            _reraise(err, exc)
        return self.path

    def abort(self):
        remove_path(self.tmp)



# ----------------------------------------------------------------------------- datasets
def _var_attrs_of(ds, names):
    return {n: {k: v for k, v in ds[n].attrs.items() if isinstance(v, (str, int, float, np.number))} for n in names}


def _global_attrs(ds):
    return {k: v for k, v in ds.attrs.items() if isinstance(v, (str, int, float, np.number))}


def _stream(appender, ds, timed, tcoords):
    for k in range(ds.sizes["time"]):
        appender.append(ds["time"].values[k], {n: ds[n].values[k] for n in timed},
                        {n: float(ds[n].values[k]) for n in tcoords})


def write_netcdf(ds, path, *, complevel: int = 4) -> pathlib.Path:
    """Export a stack Dataset to CF NetCDF-4, one timestep at a time (atomic)."""
    georef = Georef.from_dataset(ds)
    timed, static, tcoords = split_layer(ds)
    with NetCDFAppender(path, georef=georef, static={n: ds[n].values for n in static}, attrs=_global_attrs(ds),
                        var_attrs=_var_attrs_of(ds, timed + static), complevel=complevel) as app:
        _stream(app, ds, timed, tcoords)
    return pathlib.Path(path)


def write_zarr(ds, path, *, zarr_format: int = 2) -> pathlib.Path:
    """Export a stack Dataset to a CF Zarr store, one timestep at a time (atomic)."""
    georef = Georef.from_dataset(ds)
    timed, static, tcoords = split_layer(ds)
    if ds.sizes["time"] == 0:
        raise InputError("dataset has no timesteps to export")
    with ZarrAppender(path, georef=georef, static={n: ds[n].values for n in static}, attrs=_global_attrs(ds),
                      var_attrs=_var_attrs_of(ds, timed + static), zarr_format=zarr_format) as app:
        _stream(app, ds, timed, tcoords)
    return pathlib.Path(path)
