"""Tiled EXR outputs (``output.tiles``): one georeferenced multipart stack per tile, a manifest.

For ``output.path: outputs/alps.exr`` a tiled run writes, instead of ``alps.exr``::

    outputs/alps_tiles/
        manifest.json              every tile, its window, georeferencing, the parts
        r000000_c000000.exr        rows 0.. and columns 0.. of the whole grid
        r000000_c000512.exr
        r000512_c000000.exr
        ...

Tiles lie on a lattice of ``side``-cell squares anchored at the grid's first cell (the last
row and column of tiles may be smaller).  A tile's name is its first row and column in the
whole grid, zero-padded to the same width (at least 6 digits), so names sort row-major and
say where the tile lies.  Each tile is the stack an in-process run writes, cut to the tile:
parts ``terrain``, one per timestep (named by its UTC time), ``summary`` when the night
summary is on (computed from the tile's own stored ``total.lux``); the same channels and
``geoillum:`` attributes, plus ``geoillum:tile_window`` (JSON: the window in the whole grid);
``gdal:crsWkt`` and ``gdal:geoTransform`` (m33d) are the tile's own
(:meth:`geoillum.io.georef.Georef.window`).

While a tile is written its parts live in a hidden folder ``.r000000_c000000.<fingerprint>.parts/``
beside it (each part written atomically, by whichever process computed it); the tile is
assembled from them at the end (temp file + rename) and the folder removed.  So an
interrupted run leaves no partial tile, and a rerun skips finished tiles and reuses
finished parts.  ``manifest.json`` is written last (atomically) by the process that drives
the run; it lists only the current tiles, and a tile file of another lattice left from an
earlier run is removed when it is written.

:func:`open_mosaic` reads the tiles back as one :func:`~geoillum.io.stack.open_stack`-like
dataset (the whole grid in memory: for inspection and small grids).
"""
from __future__ import annotations

import json
import pathlib
import re
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, OutputError
from .atomic import atomic_path
from .georef import Georef
from .part_names import OWNER_ATTR, SUMMARY_PART, TERRAIN_PART, tiles_folder

__all__ = ["TileSet", "TileStack", "TiledStackWriter", "tiles_folder", "tile_name", "read_manifest", "open_mosaic",
           "MANIFEST", "TILE_ATTR", "FORMAT"]

#: the manifest's file name inside the tiles folder
MANIFEST = "manifest.json"
#: the manifest's ``format`` value
FORMAT = "geoillum-tiles/1"
#: header attribute of every part of a tile: its window in the whole grid (JSON)
TILE_ATTR = "geoillum:tile_window"
_TILE_FILE = re.compile(r"r\d+_c\d+\.exr")


def tile_digits(shape) -> int:
    """Zero-padding of tile names for a grid of ``shape`` (at least 6 digits)."""
    return max(6, len(str(max(int(v) for v in shape))))


def tile_name(row0: int, col0: int, digits: int = 6) -> str:
    """``r000512_c001024``: a tile's first row and column in the whole grid."""
    return f"r{int(row0):0{digits}d}_c{int(col0):0{digits}d}"


def _windows(shape, side):
    ny, nx = (int(v) for v in shape)
    return [(r, min(r + side, ny), c, min(c + side, nx)) for r in range(0, ny, side) for c in range(0, nx, side)]


@dataclass(frozen=True, eq=False)
class TileSet:
    """The tiles of one run: lattice, the parts each tile holds, their common attributes.

    Small and picklable: a distributed run ships it to every worker once.

    Parameters
    ----------
    folder : str — the tiles folder (:func:`tiles_folder` of ``output.path``).
    georef : Georef — of the whole grid.
    side : int — tile side [cells].
    parts : tuple of str — the parts of every finished tile, in order (terrain, timesteps, summary).
    jd : tuple of float — Julian date (UT) of each timestep part, in the order of ``parts``.
    hours : tuple of float — hours each timestep stands for (night summary weights) [h].
    thresholds_lux : tuple of float or None — night summary thresholds [lux]; None: no summary.
    fingerprint, attributes, pixel_type, compression, layers — as the single-stack writer's.
    dark : tuple of bool — per timestep, whether it is in the night's dark part (the summary's
        dark-part statistics and darkest windows, :class:`geoillum.io.summary.NightSummary`).
    """

    folder: str
    georef: Georef
    side: int
    parts: tuple
    jd: tuple
    hours: tuple
    thresholds_lux: tuple | None
    fingerprint: str
    attributes: Mapping
    pixel_type: str
    compression: str
    layers: tuple
    dark: tuple = ()  #: per timestep: in the night's dark part (the Sun below −18° at the centre)

    @property
    def shape(self):
        return (self.georef.height, self.georef.width)

    @property
    def windows(self) -> list[tuple[int, int, int, int]]:
        """``(row0, row1, col0, col1)`` of every tile, row-major."""
        return _windows(self.shape, self.side)

    def stack(self, row0: int, row1: int, col0: int, col1: int) -> "TileStack":
        return TileStack(self, (int(row0), int(row1), int(col0), int(col1)))

    def stacks(self) -> list["TileStack"]:
        return [self.stack(*w) for w in self.windows]

    @property
    def manifest_path(self) -> pathlib.Path:
        return pathlib.Path(self.folder) / MANIFEST

    def up_to_date(self) -> bool:
        """True when the manifest and every tile of this very run are in place."""
        try:
            m = read_manifest(self.manifest_path)
        except InputError:
            return False
        if m.get("fingerprint") != self.fingerprint or m.get("parts") != list(self.parts) \
                or [t["file"] for t in m.get("tiles", [])] != [s.path.name for s in self.stacks()]:
            return False
        return all(s.finished() for s in self.stacks())

    def write_manifest(self, *, version: str, stack_path=None) -> pathlib.Path:
        """Write ``manifest.json`` (atomically) and remove tile files of another lattice.

        Reads no pixels: everything comes from the lattice and the run.
        """
        from .part_names import time_from_part_name

        stacks = self.stacks()
        timesteps = [p for p in self.parts if time_from_part_name(p) is not None]
        doc = {
            "format": FORMAT,
            "config": self.attributes.get(OWNER_ATTR),
            "stack": None if stack_path is None else str(stack_path),
            "version": version,
            "fingerprint": self.fingerprint,
            "grid": {"rows": self.georef.height, "cols": self.georef.width, "crs_wkt": self.georef.crs_wkt,
                     "geotransform_gdal": list(self.georef.geotransform),
                     "transform_affine": list(self.georef.affine)},
            "tile_side_cells": self.side,
            "parts": list(self.parts),
            "layers": list(self.layers),
            "timesteps": [{"part": p, "julian_date": float(j)} for p, j in zip(timesteps, self.jd)],
            "tiles": [{"name": s.name, "file": s.path.name,
                       "window": dict(zip(("row0", "row1", "col0", "col1"), s.window)),
                       "rows": s.georef.height, "cols": s.georef.width,
                       "geotransform_gdal": list(s.georef.geotransform)} for s in stacks],
        }
        with atomic_path(self.manifest_path) as tmp:
            try:
                tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
            except OSError as exc:  # a full disk: ENOSPC
                from .space import write_error

                raise write_error(self.manifest_path, "tiles manifest", exc) from exc
        keep = {s.path.name for s in stacks}
        for f in pathlib.Path(self.folder).iterdir():
            if _TILE_FILE.fullmatch(f.name) and f.name not in keep and self._own(f):
                f.unlink()  # a tile of an earlier run of this config on another lattice
        return self.manifest_path


    def _own(self, path) -> bool:
        """True when ``path`` is a tile EXR geoillum wrote for this run's config (file-safety rule)."""
        from .safety import Target, owner_of

        own = owner_of(Target("output.tiles", pathlib.Path(path), "exr"))
        return own.geoillum and own.config == self.attributes.get(OWNER_ATTR)


class TileStack:
    """The stack of one tile: parts written to its hidden cache folder, assembled by :meth:`finish`.

    Any process may write parts (each atomically); :meth:`finish` runs once all are there.
    """

    def __init__(self, tiles: TileSet, window):
        from .exr import ExrStackWriter

        self.tiles = tiles
        self.window = tuple(int(v) for v in window)
        r0, r1, c0, c1 = self.window
        folder = pathlib.Path(tiles.folder)
        self.name = tile_name(r0, c0, tile_digits(tiles.shape))
        self.path = folder / f"{self.name}.exr"
        self.georef = tiles.georef.window(r0, c0, r1 - r0, c1 - c0)
        self.cache = folder / f".{self.name}.{tiles.fingerprint}.parts"
        win = {"row0": r0, "row1": r1, "col0": c0, "col1": c1, "grid_rows": tiles.shape[0],
               "grid_cols": tiles.shape[1]}
        self.attributes = {**tiles.attributes, TILE_ATTR: json.dumps(win)}
        self._writer_cls = ExrStackWriter
        self._writer = None

    @property
    def slices(self):
        r0, r1, c0, c1 = self.window
        return (slice(r0, r1), slice(c0, c1))

    @property
    def writer(self):
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = self._writer_cls(self.path, georef=self.georef, layout="multipart",
                                            pixel_type=self.tiles.pixel_type, compression=self.tiles.compression,
                                            attributes=self.attributes, cache_dir=self.cache)
        return self._writer

    def has_part(self, name: str) -> bool:
        return self.writer.has_part(name)

    def write(self, kind: str, name: str, channels: Mapping[str, np.ndarray], attributes=None) -> pathlib.Path:
        """Write one part (``kind``: ``terrain``, ``timestep`` or ``summary``), pixel type fitted to this tile."""
        from .exr import fit_pixel_types

        w = self.writer
        w.pixel_type = fit_pixel_types(self.tiles.pixel_type, channels)
        if kind == "terrain":
            return w.add_terrain(channels, attributes)
        if kind == "timestep":
            return w.add_timestep(name, channels, attributes)
        raise InputError(f"unknown part kind {kind!r}")

    def finished(self) -> bool:
        """True when the tile file holds exactly this run's parts (names, fingerprint, window)."""
        from .exr_header import incomplete, read_exr_headers

        if not self.path.is_file():
            return False
        try:
            headers = read_exr_headers(self.path)
            if incomplete(self.path) is not None:  # a tile file cut short is computed again
                return False
        except InputError:
            return False
        names = [h.get("name") or h.get("oiio:subimagename") for h in headers]
        return names == list(self.tiles.parts) and all(
            h.get("geoillum:fingerprint") == self.tiles.fingerprint and h.get(TILE_ATTR) == self.attributes[TILE_ATTR]
            for h in headers)

    def finish(self) -> pathlib.Path:
        """Night summary from the tile's stored ``total.lux`` (when on), then assemble the tile.

        Atomic (temp file + rename); the cache folder is removed afterwards.
        """
        from .exr import assemble_multipart
        from .summary import NightSummary

        w = self.writer
        timed = [p for p in self.tiles.parts if p not in (TERRAIN_PART, SUMMARY_PART)]
        missing = [p for p in self.tiles.parts if p != SUMMARY_PART and not w.has_part(p)]
        if missing:
            raise OutputError(f"tile {self.name}: parts {missing!r} are missing from {str(self.cache)!r}; "
                              "run the same command again to compute them")
        if SUMMARY_PART in self.tiles.parts and not w.has_part(SUMMARY_PART):
            night = NightSummary(self.tiles.thresholds_lux, windows=True)
            jd0 = self.tiles.jd[0] if self.tiles.jd else 0.0
            for p, h, jd, dark in zip(timed, self.tiles.hours, self.tiles.jd, self.tiles.dark):
                night.add(_read_channel(w.part_path(p), "total.lux"), float(h), time_min=(jd - jd0) * 1440.0,
                          dark=dark)
            channels = night.channels()
            from .exr import fit_pixel_types

            w.pixel_type = fit_pixel_types(self.tiles.pixel_type, channels)
            w.add_summary(night)
        assemble_multipart(self.path, [w.part_path(p) for p in self.tiles.parts])
        shutil.rmtree(self.cache, ignore_errors=True)
        return self.path


def _read_channel(path, channel: str) -> np.ndarray:
    """One channel of a single-part EXR as float32 (ny, nx)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"cannot read EXR {str(path)!r}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        names = list(spec.channelnames)
        if channel not in names:
            raise InputError(f"EXR {str(path)!r} has no channel {channel!r} (it has {names!r})")
        k = names.index(channel)
        px = inp.read_image(0, 0, k, k + 1, "float")
        if px is None:
            raise InputError(f"EXR {str(path)!r} is corrupt or truncated: {inp.geterror()}")
        shape = (spec.height, spec.width)
    finally:
        inp.close()
    return np.asarray(px, dtype=np.float32).reshape(shape)


class TiledStackWriter:
    """The in-process run's writer for ``output.tiles``: cuts each whole-grid part into the tiles.

    Same calls as :class:`~geoillum.io.exr.ExrStackWriter` where :func:`geoillum.pipeline.job.run_job`
    uses them (``has_part``, ``add_terrain``, ``add_timestep``, ``close``); the night summary
    is computed per tile at :meth:`close`, from the stored parts, exactly as a worker does.
    Tiles already finished by an earlier run of the same config are not touched.
    """

    def __init__(self, tiles: TileSet, *, overwrite: bool = False):
        self.tiles = tiles
        self.all = tiles.stacks()
        self.pending = [s for s in self.all if overwrite or not s.finished()]
        self.reused = len(self.all) - len(self.pending)

    def has_part(self, name: str) -> bool:
        return all(s.has_part(name) for s in self.pending)

    def add_terrain(self, channels, attributes=None):
        for s in self.pending:
            if not s.has_part(TERRAIN_PART):
                s.write("terrain", TERRAIN_PART, {k: v[s.slices] for k, v in channels.items()}, attributes)

    def add_timestep(self, name, channels, attributes=None):
        for s in self.pending:
            if not s.has_part(name):
                s.write("timestep", name, {k: v[s.slices] for k, v in channels.items()}, attributes)

    def close(self, *, version: str, stack_path=None) -> list[pathlib.Path]:
        for s in self.pending:
            s.finish()
        return [self.tiles.write_manifest(version=version, stack_path=stack_path)]


# ----------------------------------------------------------------------------- reading
def read_manifest(path) -> dict:
    """The manifest of a tiled run (``manifest.json`` or its folder)."""
    p = pathlib.Path(path)
    if p.is_dir():
        p = p / MANIFEST
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{str(p)!r}: no tile manifest there; give the manifest.json of a run with "
                         "output.tiles (or its <stem>_tiles folder)") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{str(p)!r}: not a readable tile manifest ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{str(p)!r}: not a geoillum tile manifest (format {FORMAT!r})")
    return doc


def open_mosaic(path, *, tiles: Sequence[str] | None = None) -> "xarray.Dataset":  # noqa: F821
    """The tiles of a tiled run as one dataset, like :func:`~geoillum.io.stack.open_stack` of a single stack.

    Parameters
    ----------
    path : path-like — ``manifest.json`` or the ``<stem>_tiles`` folder.
    tiles : names of the tiles to read (default: all); cells of other tiles are NaN.

    The whole grid is held in memory (one float32 plane per channel and timestep).
    """
    import xarray as xr

    from .stack import open_stack

    p = pathlib.Path(path)
    folder = p if p.is_dir() else p.parent
    m = read_manifest(p)
    grid = m["grid"]
    ny, nx = int(grid["rows"]), int(grid["cols"])
    georef = Georef(grid["crs_wkt"], tuple(grid["geotransform_gdal"]), nx, ny)
    want = None if tiles is None else set(tiles)
    data, coords, attrs = {}, None, None
    for t in m["tiles"]:
        if want is not None and t["name"] not in want:
            continue
        w = t["window"]
        sl = (slice(w["row0"], w["row1"]), slice(w["col0"], w["col1"]))
        ds = open_stack(folder / t["file"])
        for k, v in ds.data_vars.items():
            if k not in data:
                shape = (ds.sizes["time"], ny, nx) if "time" in v.dims else (ny, nx)
                data[k] = (v.dims, np.full(shape, np.nan, np.float32), dict(v.attrs))
            data[k][1][(Ellipsis,) + sl] = v.values
        if coords is None:
            coords = {k: ("time", ds[k].values) for k in ds.coords if ds[k].dims == ("time",)}
            attrs = {k: v for k, v in ds.attrs.items() if k not in ("source", TILE_ATTR.split(":", 1)[1])}
    if coords is None:
        raise InputError(f"{str(p)!r}: none of the tiles {sorted(want or [])!r} is in the manifest")
    coords.update({"y": ("y", georef.y_coords()), "x": ("x", georef.x_coords()),
                   "spatial_ref": ((), np.int32(0), {"crs_wkt": georef.crs_wkt, "spatial_ref": georef.crs_wkt,
                                                     "GeoTransform": georef.gdal_geotransform_str()})})
    out = xr.Dataset(data, coords=coords, attrs=attrs)
    out.attrs["source"] = str(folder / MANIFEST)
    return out
