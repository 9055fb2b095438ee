"""EXR stacks: one georeferenced OpenEXR part per timestep, written through OpenImageIO.

Layouts
-------
``"multipart"`` (default)
    One file ``alps.exr``.  Parts, in order: ``terrain`` (static channels: ``elevation``,
    ``slope_deg``, ``aspect_deg``...), one part per timestep named by its UTC time
    (``2026-12-14T22:00:00Z``), and optionally ``summary`` (night-light layers accumulated by
    :class:`NightSummary`).  While a run is going,
    each part is written as its own single-part file in a hidden cache folder
    ``.alps.exr.parts/`` (resumable); :meth:`ExrStackWriter.close` assembles them into
    the final file one part at a time (memory does not grow with the number of
    timesteps) and removes the cache.
``"per-timestep"``
    One single-part file per part, next to the final path: ``alps_terrain.exr``,
    ``alps_2026-12-14T22-00-00Z.exr`` (colons in the time become ``-`` because ``:`` is
    not allowed in Windows file names), ``alps_summary.exr``.  The part name inside each
    file keeps the colons; :func:`open_stack` reads times from the part names, never
    from file names.

Georeferencing (GDAL EXR driver convention)
-------------------------------------------
Every part carries ``gdal:crsWkt`` (string) and ``gdal:geoTransform``, an ``m33d``
(3x3 double) matrix ``[[dx, rx, x0], [ry, dy, y0], [0, 0, 1]]`` for the GDAL
geotransform ``(x0, dx, rx, y0, ry, dy)``, i.e. the affine matrix of the pixel-corner
grid, read by GDAL's EXR driver (``frmts/exr/exrdataset.cpp``).

The m33d route
--------------
OpenImageIO's Python binding silently drops double-precision attributes (``double``
and ``matrix33d``).  So the pixels and every other attribute are written by
OpenImageIO, and each double attribute is first written as a *placeholder string*
whose encoded size equals that of the double attribute (``string`` + 70 bytes for an
``m33d``: ``len("string\\0") + 4 + 70 == len("m33d\\0") + 4 + 72``; ``string`` + 8
bytes for a ``double``).  Before the temp file is renamed into place, the headers are
parsed and each placeholder's type, size and value are overwritten in place with the
double attribute.  Nothing moves, so the offset tables and pixel chunks stay valid.
Python ``float`` attributes are written as EXR ``double`` this way (lossless: a Julian
date keeps its microseconds); ``numpy.float32`` values as EXR ``float``.
"""
from __future__ import annotations

import json
import pathlib
import shutil
from collections.abc import Mapping

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, check_writable_folder
from .exr_assemble import (COMPRESSIONS, NO_WRITE_TIME, assemble_multipart, check_choice, exr_output,
                           finish_exr)
from .exr_header import incomplete, patch_doubles, read_exr_headers, read_header_attrs, set_attributes
from .cf import units_for
from .georef import Georef
from .space import write_error
from .part_names import (PART_ATTR, SUMMARY_PART, TERRAIN_PART, file_token_for_part, part_name_for_time, time_from_part_name)
from .stack import open_stack
from .summary import NightSummary

__all__ = [
    "Georef",
    "ExrStackWriter",
    "NightSummary",
    "write_part_file",
    "assemble_multipart",
    "fit_pixel_types",
    "open_stack",
    "read_exr_headers",
    "part_name_for_time",
    "time_from_part_name",
    "file_token_for_part",
    "TERRAIN_PART",
    "SUMMARY_PART",
    "LAYOUTS",
]


LAYOUTS = ("multipart", "per-timestep")
#: per-part attribute: JSON {channel: CF/UDUNITS units} (``open_stack`` sets them on its variables)
UNITS_ATTR = "geoillum:units"
PIXEL_TYPES = ("float", "half")


def _georef_attributes(georef: Georef) -> dict[str, object]:
    return {"gdal:crsWkt": georef.crs_wkt, "gdal:geoTransform": georef.m33()}


# ----------------------------------------------------------------------------- writing
def _make_spec(name, channels, georef, attributes, pixel_type, compression):
    import OpenImageIO as oiio

    if not channels:
        raise InputError(f"part {name!r} has no channels: pass at least one (ny, nx) array")
    names = list(channels)
    for ch, arr in channels.items():
        shape = np.shape(arr)
        if shape != (georef.height, georef.width):
            raise InputError(
                f"channel {ch!r} of part {name!r} has shape {shape!r}, expected "
                f"(ny, nx) = {(georef.height, georef.width)!r} from the georef"
            )
    if isinstance(pixel_type, Mapping):
        types = [pixel_type.get(ch, "float") for ch in names]
    else:
        types = [pixel_type] * len(names)
    for t in types:
        check_choice("pixel_type", t, PIXEL_TYPES)
    check_choice("compression", compression, COMPRESSIONS)
    spec = oiio.ImageSpec(georef.width, georef.height, len(names), types[0])
    spec.channelnames = tuple(names)
    if len(set(types)) > 1:
        spec.channelformats = tuple(oiio.TypeDesc(t) for t in types)
    spec.attribute("compression", compression)
    spec.attribute("oiio:subimagename", name)
    spec.attribute("DateTime", NO_WRITE_TIME)
    attrs = {**(attributes or {}), **_georef_attributes(georef), PART_ATTR: name}
    patches = set_attributes(spec, attrs)
    return spec, names, patches


#: OpenImageIO stamps an EXR with the time it was written (``capDate``) unless DateTime is set;
#: empty writes none, so that a rerun of the same config writes the same bytes

HALF_MAX = 65504.0  # largest finite IEEE-754 binary16


def _check_half_range(part, names, pixels, pixel_type):
    """Refuse values that would become inf in half (daylight reaches ~1.2e5 lux)."""
    for j, ch in enumerate(names):
        t = pixel_type.get(ch, "float") if isinstance(pixel_type, Mapping) else pixel_type
        if t != "half":
            continue
        col = pixels[:, :, j]
        big = np.abs(col[np.isfinite(col)])
        if big.size and float(big.max()) > HALF_MAX:
            raise InputError(
                f"channel {ch!r} of part {part!r} reaches {float(big.max())!r}, beyond the half-float maximum "
                f"{HALF_MAX}: write it as float (pixel_type='float' or pixel_type={{{ch!r}: 'float', ...}})"
            )


def fit_pixel_types(pixel_type, channels: Mapping[str, np.ndarray]):
    """``half`` stores a channel as half only where it fits; daylight lux (> 65504) stays float.

    Returns ``pixel_type`` itself unless it is ``"half"``, else ``{channel: "half" | "float"}``.
    """
    if pixel_type != "half":
        return pixel_type
    return {k: ("float" if np.nanmax(np.abs(v), initial=0.0) > HALF_MAX else "half") for k, v in channels.items()}


def _pixels(channels, names) -> np.ndarray:
    return np.stack([np.asarray(channels[n], dtype=np.float32) for n in names], axis=-1)


def write_part_file(
    path,
    name: str,
    channels: Mapping[str, np.ndarray],
    *,
    georef: Georef,
    attributes: Mapping[str, object] | None = None,
    pixel_type: str | Mapping[str, str] = "float",
    compression: str = "zip",
) -> pathlib.Path:
    """Write one single-part, georeferenced EXR (atomic: temp file + rename).

    Parameters
    ----------
    path : path-like
        Final file (``.exr``).
    name : str
        Part name (``terrain``, ``summary`` or a UTC time ``2026-12-14T22:00:00Z``).
    channels : mapping of str to ndarray (ny, nx)
        Channel name -> raster (``total.lux`` [lux], ``luminance`` [cd m-2], ...); NaN = nodata.
    georef : Georef
        CRS and geotransform; sets ``gdal:crsWkt`` and ``gdal:geoTransform`` (m33d).
    attributes : mapping, optional
        Extra header attributes (``geoillum:*``): str, int, float (stored as double),
        numpy.float32 (stored as float), list/dict (stored as a JSON string).
    pixel_type : {"float", "half"} or mapping of channel -> type
        Storage type (half: 16-bit, relative error <= 2**-11).
    compression : str
        EXR compression (``zip``, ``piz``, ``none``...).
    """
    spec, names, patches = _make_spec(name, channels, georef, attributes, pixel_type, compression)
    pixels = _pixels(channels, names)
    _check_half_range(name, names, pixels, pixel_type)
    final = pathlib.Path(path)
    with atomic_path(final) as tmp:
        out = exr_output(tmp, final)
        try:
            if not out.open(str(tmp), spec) or not out.write_image(pixels):
                raise write_error(final, "EXR", out.geterror(), needed_bytes=pixels.nbytes)
        except BaseException:
            out.close()
            raise
        finish_exr(out, tmp, final, pixels.nbytes)
        patch_doubles(tmp, [patches])
    return final


def _not_this_part(path, name: str, fingerprint) -> str | None:
    """Why the finished part file ``path`` cannot be reused as part ``name`` of this run, or None."""
    try:
        (header, *rest) = read_header_attrs(path)
        why = incomplete(path)
    except InputError as exc:
        return f"not a readable EXR part ({exc})"
    if why is not None:
        return f"a truncated part file ({why})"
    if rest:
        return "a multi-part file, not a part file"
    got = header[PART_ATTR].value if PART_ATTR in header else None
    if got != name:
        return f"holds part {got!r}, not {name!r}"
    fp = header["geoillum:fingerprint"].value if "geoillum:fingerprint" in header else None
    if fingerprint is not None and fp != fingerprint:
        return f"a part of another run (fingerprint {fp!r}, this run's is {fingerprint!r})"
    return None


class ExrStackWriter:
    """Streaming writer of an EXR stack (see the module docstring for the layouts).

    Parameters
    ----------
    path : path-like
        ``alps.exr``; for ``per-timestep`` the files are ``alps_<part>.exr`` next to it.
    georef : Georef
    layout : {"multipart", "per-timestep"}
    pixel_type, compression : see :func:`write_part_file`.
    attributes : mapping, optional
        Attributes put on every part (``geoillum:scene`` JSON, ``geoillum:version``).
    cache_dir : path-like, optional
        Where multipart runs keep their per-part files (default ``.alps.exr.parts/``
        next to the output).  Parts already there are kept: :meth:`has_part` lets a
        resumed run skip them.
    keep_cache : bool
        Keep the per-part cache folder after a multipart assembly (default: removed).

    Use as a context manager: on success ``close()`` assembles (multipart) and returns
    the written paths; on an exception nothing final is written and the cache stays.
    """

    def __init__(self, path, *, georef: Georef, layout: str = "multipart", pixel_type="float",
                 compression: str = "zip", attributes: Mapping[str, object] | None = None,
                 cache_dir=None, keep_cache: bool = False):
        check_choice("layout", layout, LAYOUTS)
        self.path = pathlib.Path(path)
        if self.path.suffix.lower() != ".exr":
            raise InputError(f"EXR stack path must end in .exr, got {str(self.path)!r}")
        check_writable_folder(self.path.parent if str(self.path.parent) else pathlib.Path("."))
        self.georef, self.layout = georef, layout
        self.pixel_type, self.compression = pixel_type, compression
        self.attributes = dict(attributes or {})
        self.keep_cache = keep_cache
        if layout == "multipart":
            self.cache_dir = pathlib.Path(cache_dir) if cache_dir else self.path.with_name(f".{self.path.name}.parts")
            self.cache_dir.mkdir(parents=True, exist_ok=True)
        else:
            self.cache_dir = None
        self._parts: dict[str, pathlib.Path] = {}
        self._rejected: set = set()  # (file, why) of part files has_part refused

    def part_path(self, name: str) -> pathlib.Path:
        """File of part ``name``: the cache file (multipart) or the final file (per-timestep)."""
        fname = f"{self.path.stem}_{file_token_for_part(name)}.exr"
        return (self.cache_dir / fname) if self.cache_dir else self.path.with_name(fname)

    def has_part(self, name: str) -> bool:
        """True when part ``name`` was already written (resume); it is then added to the stack.

        The file must be whole (:func:`~geoillum.io.exr_header.incomplete`: every pixel chunk
        inside it) and this run's (its part name and, when the stack has one, its
        ``geoillum:fingerprint``); a file cut short, foreign or of another run is said (a
        warning) and computed again (the new part replaces it atomically).
        """
        p = self.part_path(name)
        if not p.is_file():
            return False
        why = _not_this_part(p, name, self.attributes.get("geoillum:fingerprint"))
        if why is not None:
            if (p, why) not in self._rejected:  # said once, however often a run asks
                from ..errors import warn

                self._rejected.add((p, why))
                warn(f"{str(p)!r}: {why}; computing part {name!r} again")
            return False
        self._parts[name] = p
        return True

    def write_part(self, name: str, channels: Mapping[str, np.ndarray],
                   attributes: Mapping[str, object] | None = None) -> pathlib.Path:
        units = {c: u for c in channels if (u := units_for(c if name != SUMMARY_PART else f"summary.{c}"))}
        p = write_part_file(self.part_path(name), name, channels, georef=self.georef,
                            attributes={**self.attributes, UNITS_ATTR: json.dumps(units, sort_keys=True),
                                        **(attributes or {})},
                            pixel_type=self.pixel_type, compression=self.compression)
        self._parts[name] = p
        return p

    def add_terrain(self, channels, attributes=None) -> pathlib.Path:
        return self.write_part(TERRAIN_PART, channels, attributes)

    def add_timestep(self, time, channels, attributes=None) -> pathlib.Path:
        name = part_name_for_time(time)
        return self.write_part(name, channels, {"geoillum:time": name, **(attributes or {})})

    def add_summary(self, summary: "NightSummary", attributes=None) -> pathlib.Path:
        return self.write_part(SUMMARY_PART, summary.channels(), {**summary.attributes(), **(attributes or {})})

    def ordered_parts(self) -> list[str]:
        """terrain, timesteps by time, other parts by name, summary last."""
        def key(n):
            t = time_from_part_name(n)
            if n == TERRAIN_PART:
                return (0, 0, n)
            if t is not None:
                return (1, int(t.astype("int64")), n)
            return (3 if n == SUMMARY_PART else 2, 0, n)
        return sorted(self._parts, key=key)

    def close(self) -> list[pathlib.Path]:
        """Finish the stack; return the final file(s)."""
        names = self.ordered_parts()
        if self.layout == "per-timestep":
            return [self._parts[n] for n in names]
        assemble_multipart(self.path, [self._parts[n] for n in names])
        if not self.keep_cache:
            shutil.rmtree(self.cache_dir, ignore_errors=True)
        return [self.path]

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        return False
