"""Reading EXR stacks: :func:`open_stack` (a multi-part file, a folder or a glob) -> ``xarray.Dataset``.

Part names (not file names) give the times; every part must be on the same grid.
"""
from __future__ import annotations

import glob as _glob
import pathlib

import numpy as np

from ..errors import InputError
from .exr_header import read_header_attrs
from .georef import Georef
from .part_names import PART_ATTR, TERRAIN_PART, time_from_part_name

__all__ = ["open_stack"]


def _resolve_files(path) -> list[pathlib.Path]:
    s = str(path)
    p = pathlib.Path(path)
    if any(c in s for c in "*?["):
        files = sorted(pathlib.Path(f) for f in _glob.glob(s))
    elif p.is_dir():
        files = sorted(f for f in p.glob("*.exr") if not f.name.startswith("."))
    elif p.is_file():
        return [p]
    else:
        files = sorted(f for f in p.parent.glob(f"{_glob.escape(p.stem)}_*.exr")) if p.suffix == ".exr" else []
        if not files:
            raise InputError(
                f"EXR stack {s!r} does not exist (no file, folder or per-timestep files "
                f"{p.stem}_*.exr): check the path"
            )
    if not files:
        raise InputError(f"no EXR files match {s!r}: check the path or pattern")
    return files


def _read_part_pixels(path, index, nchannels):
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"cannot read EXR {str(path)!r}: {oiio.geterror()}")
    try:
        if not inp.seek_subimage(index, 0):
            raise InputError(f"cannot read part {index} of EXR {str(path)!r}: {inp.geterror()}")
        names = tuple(inp.spec().channelnames)
        pixels = inp.read_image(index, 0, 0, nchannels, "float")
        if pixels is None:
            raise InputError(f"EXR {str(path)!r} part {index} is corrupt or truncated: {inp.geterror()}")
    finally:
        inp.close()
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return names, pixels


def _short(name: str) -> str:
    return name.split(":", 1)[1] if name.startswith("geoillum:") else name


def open_stack(path) -> "xarray.Dataset":  # noqa: F821
    """Open an EXR stack (multi-part file, folder or glob of per-timestep files).

    Returns
    -------
    xarray.Dataset
        Timestep channels as ``(time, y, x)`` variables named like the channels
        (``ds["total.lux"]``), ``terrain`` channels as ``(y, x)``, other parts'
        channels as ``(y, x)`` variables ``"{part}.{channel}"`` (``summary.total.lux.min``);
        coordinate ``time`` (datetime64[ns], UTC) from the part names, one ``(time,)``
        coordinate per numeric ``geoillum:`` attribute of the timesteps
        (``sun_altitude_deg``, ``julian_date``...), ``x``/``y`` cell centres, scalar
        ``spatial_ref`` (``crs_wkt``, ``GeoTransform``); ``attrs`` holds the string and
        terrain attributes (``scene``, ``version``...) without the ``geoillum:`` prefix.

    Raises
    ------
    InputError
        A missing or corrupt EXR (named), or parts on different grids.
    """
    import xarray as xr

    parts = _stack_parts(_resolve_files(path))
    georef = _common_georef(parts)
    timed = sorted(((time_from_part_name(n), n, f, i, h) for n, f, i, h in parts if time_from_part_name(n) is not None),
                   key=lambda r: r[0])
    times = np.array([t for t, *_ in timed], dtype="datetime64[ns]")
    data_vars: dict[str, tuple] = {}
    tcoords: dict[str, np.ndarray] = {}
    attrs: dict[str, object] = {}
    _read_timesteps(timed, georef, data_vars, tcoords, attrs)
    _read_other_parts(parts, data_vars, attrs)
    coords = {
        "time": ("time", times),
        "y": ("y", georef.y_coords()),
        "x": ("x", georef.x_coords()),
        "spatial_ref": ((), np.int32(0), {"crs_wkt": georef.crs_wkt, "spatial_ref": georef.crs_wkt,
                                           "GeoTransform": georef.gdal_geotransform_str()}),
    }
    for k2, arr in tcoords.items():
        coords[k2] = ("time", arr)
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    ds.attrs["source"] = ", ".join(sorted({str(f) for _, f, _, _ in parts}))
    return ds


NUMERIC = ("int", "float", "double")  #: EXR attribute types read as numbers


def _stack_parts(files) -> list:
    """(name, file, index, header) of every part of the stack's files."""
    parts = []
    for f in files:
        for i, h in enumerate(read_header_attrs(f)):
            name = h[PART_ATTR].value if PART_ATTR in h else (h["name"].value if "name" in h else f.stem)
            parts.append((name, f, i, h))
    return parts


def _common_georef(parts) -> Georef:
    """The one grid of every part (InputError naming a part on another grid or a name twice)."""
    georef = None
    for name, f, _, h in parts:
        if "gdal:geoTransform" not in h or "gdal:crsWkt" not in h:
            raise InputError(f"part {name!r} of {str(f)!r} has no gdal:geoTransform/gdal:crsWkt: not a geoillum stack")
        xmin, ymin, xmax, ymax = h["dataWindow"].value
        g = Georef.from_m33(h["gdal:crsWkt"].value, h["gdal:geoTransform"].value, xmax - xmin + 1, ymax - ymin + 1)
        if georef is None:
            georef = g
        elif (g.width, g.height, g.geotransform) != (georef.width, georef.height, georef.geotransform):
            raise InputError(
                f"part {name!r} of {str(f)!r} is on another grid ({g.width}x{g.height}, {g.geotransform!r}) "
                f"than the first part ({georef.width}x{georef.height}, {georef.geotransform!r})"
            )
    seen = {}
    for name, f, _, _ in parts:
        if name in seen:
            raise InputError(f"part {name!r} appears twice ({str(seen[name])!r} and {str(f)!r}): keep one")
        seen[name] = f
    return georef


UNITS_ATTR = "geoillum:units"  #: (the writer's, geoillum.io.exr.UNITS_ATTR)


def _units(h) -> dict:
    """{channel: units} of a part header (stacks written before units were recorded: {})."""
    import json

    return json.loads(h[UNITS_ATTR].value) if UNITS_ATTR in h else {}


def _channel_names(h):
    return [c for c, _ in h["channels"].value]


def _read_timesteps(timed, georef, data_vars, tcoords, attrs):
    """Timestep channels into ``(time, y, x)`` variables, numeric attributes into ``(time,)``
    coordinates, string attributes into ``attrs``."""
    ny, nx = georef.height, georef.width
    for k, (_, name, f, i, h) in enumerate(timed):
        got, pixels = _read_part_pixels(f, i, len(_channel_names(h)))
        units = _units(h)
        for j, ch in enumerate(got):
            if ch not in data_vars:
                data_vars[ch] = (("time", "y", "x"), np.full((len(timed), ny, nx), np.nan, np.float32),
                                 {"grid_mapping": "spatial_ref", **({"units": units[ch]} if ch in units else {})})
            data_vars[ch][1][k] = pixels[:, :, j]
        del pixels
        for an, a in h.items():
            if an.startswith("geoillum:") and a.type in NUMERIC:
                key = _short(an)
                arr = tcoords.setdefault(key, np.full(len(timed), np.nan))
                arr[k] = a.value
            elif an.startswith("geoillum:") and a.type == "string" and an not in (PART_ATTR, "geoillum:time", UNITS_ATTR):
                attrs.setdefault(_short(an), a.value)


def _read_other_parts(parts, data_vars, attrs):
    """The terrain part's channels as ``(y, x)`` variables, other parts' as ``"{part}.{channel}"``."""
    for name, f, i, h in parts:
        if time_from_part_name(name) is not None:
            continue
        got, pixels = _read_part_pixels(f, i, len(_channel_names(h)))
        units = _units(h)
        part_attrs = {_short(an): a.value for an, a in h.items()
                      if an.startswith("geoillum:") and an not in (PART_ATTR, UNITS_ATTR) and a.type in NUMERIC + ("string",)}
        for j, ch in enumerate(got):
            var = ch if name == TERRAIN_PART else f"{name}.{ch}"
            if var in data_vars:
                raise InputError(f"channel {ch!r} of part {name!r} ({str(f)!r}) clashes with variable {var!r}")
            va = {"grid_mapping": "spatial_ref"}
            if name != TERRAIN_PART:
                va.update(part_attrs)
            if ch in units:
                va["units"] = units[ch]
            data_vars[var] = (("y", "x"), np.ascontiguousarray(pixels[:, :, j]), va)
        del pixels
        if name == TERRAIN_PART:
            for k2, v in part_attrs.items():
                attrs.setdefault(k2, v)
        else:
            for k2, v in part_attrs.items():
                if isinstance(v, str) and k2 in ("scene", "version"):
                    attrs.setdefault(k2, v)
