"""The file-safety rule: geoillum replaces only what it wrote, for the same config, and never an input.

Every path a run writes (``output.path`` and its per-timestep files, ``netcdf``, ``zarr``,
``geotiff``, ``previews``, ``tiles``) is a :class:`Target`.  Before any cell is lit,
:func:`check_targets` refuses (one :class:`~geoillum.errors.OutputError` listing every
problem, exit 2 in the CLI) when

- a target *is* an input of the run (a DEM tile, a file GDAL reads with it, the albedo
  raster, the config file), or an input lies inside a folder the run replaces — whatever
  ``output.overwrite`` says;
- a target exists and geoillum did not write it (no ownership record, unreadable, or the
  wrong kind: a folder where a file goes, a file where a store goes);
- a target exists and geoillum wrote it for *another* config file.

A target that geoillum wrote for the same config file may be replaced; when its settings
changed (another fingerprint), the run says so.  Ownership is recorded in each output's own
metadata (:data:`OWNER_ATTR`): the EXR header ``geoillum:config``, the NetCDF/Zarr global
attribute ``geoillum_config``, the GeoTIFF tag ``geoillum_config``, the PNG text chunk
``geoillum:config``, the tiles manifest's ``config``.  Its value is :func:`config_identity`.

:func:`prepare_folders` creates missing output folders (never a new folder at the
filesystem root) and says which; :class:`RunLock` keeps a second run off the same outputs.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import pathlib

from ..errors import OutputError
from ..pipeline import compile_scene
from .part_names import OWNER_ATTR

__all__ = ["OWNER_ATTR", "Target", "config_identity", "run_targets", "geotiff_targets", "input_files",
           "check_targets", "check_foreign", "prepare_folders", "RunLock", "owner_of"]

#: the ownership record is OWNER_ATTR in EXR and PNG; NetCDF, Zarr and GeoTIFF spell it ``geoillum_config``
_FLAT_OWNER = OWNER_ATTR.replace(":", "_")
_FP_ATTR = "geoillum:fingerprint"


@dataclasses.dataclass(frozen=True)
class Target:
    """One path a run writes.

    ``kind``: ``exr``, ``netcdf``, ``zarr`` (a folder store, replaced whole), ``geotiff``,
    ``png``, ``json``, or ``folder`` (a folder the run writes files into: it is never
    replaced or emptied, only the listed files in it).  ``key`` is the config key path.
    """

    key: str
    path: pathlib.Path
    kind: str


@dataclasses.dataclass(frozen=True)
class Owner:
    """What an existing path's metadata says: written by geoillum, for which config, which settings."""

    geoillum: bool
    config: str | None = None
    fingerprint: str | None = None
    why: str = ""  #: when not geoillum's: what was found instead


def config_identity(cfg) -> str:
    """The config a run's outputs record as their owner: the config file's absolute path
    (``python:<source>`` for a mapping validated from Python)."""
    if cfg.config_path is not None:
        return str(pathlib.Path(os.path.realpath(cfg.config_path)))
    return "python:<config>"


# ------------------------------------------------------------------------------ what a run writes
def run_targets(cfg, part_files: tuple[str, ...] = (), preview_files: tuple[str, ...] = ()) -> list[Target]:
    """Every path a run of ``cfg`` writes.

    ``part_files`` are the file tokens of the per-timestep layout's files (``terrain``,
    ``2026-12-14T22-00-00Z``, ``summary``); ``preview_files`` the preview PNG names.
    """
    from .part_names import tiles_folder

    out = cfg.output
    path = pathlib.Path(out.path)
    t = []
    if out.tiles.enabled:
        folder = tiles_folder(path)
        t += [Target("output.tiles", folder, "folder"), Target("output.tiles", folder / "manifest.json", "json")]
    elif out.layout == "multipart":
        t.append(Target("output.path", path, "exr"))
    else:
        t.append(Target("output.path", path.parent, "folder"))
        t += [Target("output.path", path.with_name(f"{path.stem}_{tok}.exr"), "exr") for tok in part_files]
    if out.netcdf:
        t.append(Target("output.netcdf", pathlib.Path(out.netcdf), "netcdf"))
    if out.zarr:
        t.append(Target("output.zarr", pathlib.Path(out.zarr), "zarr"))
    if out.geotiff:
        t.append(Target("output.geotiff", pathlib.Path(out.geotiff), "folder"))
    if out.previews.enabled:
        folder = path.with_name(path.stem + "_previews")
        t.append(Target("output.previews", folder, "folder"))
        t += [Target("output.previews", folder / name, "png") for name in preview_files]
    return t


def geotiff_targets(folder, names) -> list[Target]:
    """The GeoTIFF files a run writes into ``output.geotiff`` (checked like any target)."""
    return [Target("output.geotiff", pathlib.Path(folder) / n, "geotiff") for n in names]


def input_files(cfg) -> list[tuple[str, pathlib.Path]]:
    """(what, path) of every file the run reads: the config, the DEM tiles and the files GDAL
    opens with them (sidecars, a VRT's sources), the albedo raster."""
    found = []
    if cfg.config_path is not None:
        found.append(("the config file", pathlib.Path(cfg.config_path)))
    for p in cfg.dem_paths:
        if p.startswith("builtin:"):
            from ..terrain.sample import builtin_path

            found.append(("the DEM", pathlib.Path(builtin_path(p))))
        else:
            found += [("the DEM", f) for f in _gdal_files(p)]
    alb = compile_scene(cfg.scene).albedo
    if isinstance(alb, str):
        found += [("the albedo raster (scene.surface.albedo)", f) for f in _gdal_files(alb)]
    return found


def _gdal_files(path) -> list[pathlib.Path]:
    files = [pathlib.Path(path)]
    with contextlib.suppress(Exception):  # the reader reports unreadable inputs itself
        import rasterio

        with rasterio.open(path) as ds:
            files += [pathlib.Path(f) for f in ds.files]
    return files


# ------------------------------------------------------------------------------ the rule
def check_targets(cfg, targets: list[Target], *, fingerprint: str | None = None) -> list[str]:
    """Refuse targets that are inputs, foreign, or another config's; return notes for the user.

    Raises
    ------
    OutputError
        Listing every refused target, with its config key (and YAML line), the path and how
        to proceed.
    """
    return _check(targets, input_files(cfg), owner=config_identity(cfg), fingerprint=fingerprint,
                  where=lambda key: cfg._where(*key.split(".")))


def check_foreign(targets: list[Target], inputs: list[tuple[str, pathlib.Path]] = ()) -> None:
    """The rule for commands without a config (``geoillum preview``): refuse a target that is
    an input or that geoillum did not write (any geoillum run's picture may be replaced)."""
    _check(targets, list(inputs), owner=None)


def _check(targets, inputs, *, owner, fingerprint=None, where=lambda key: "") -> list[str]:
    problems, notes = [], []
    for t in targets:
        head = f"{t.key}{where(t.key)}: {str(t.path)!r}"
        problem, note = _verdict(t, inputs, owner, fingerprint)
        if problem:
            problems.append(f"{head} {problem}")
        if note:
            notes.append(note)
    if problems:
        n = len(problems)
        raise OutputError(f"{n} output path{'s are' if n > 1 else ' is'} refused (nothing was run or written):\n"
                          + "\n".join(f"  - {p}" for p in problems))
    return notes


def _verdict(t: Target, inputs, owner, fingerprint) -> tuple[str | None, str | None]:
    """(why ``t`` is refused or None, a note for the user or None)."""
    clash = _input_clash(t, inputs)
    if clash:
        return (f"is {clash}; geoillum never writes over an input, whatever output.overwrite says: "
                "choose another path"), None
    if not _exists(t.path):
        return None, None
    if t.kind == "folder":
        return (None if t.path.is_dir() else "exists and is not a folder: choose another path"), None
    own = owner_of(t)
    if not own.geoillum:
        return (f"exists and is not a geoillum {_KIND_WORDS[t.kind]} ({own.why}); geoillum replaces only its "
                "own outputs: move it away or choose another path"), None
    if owner is not None and own.config != owner:
        whose = f"the config {own.config!r}" if own.config else "an unknown config (an older geoillum)"
        return (f"was written by geoillum for {whose}, not for {owner!r}; run that config, delete the "
                "output yourself, or choose another path"), None
    if fingerprint and own.fingerprint and own.fingerprint != fingerprint and t.kind in ("exr", "json"):
        return None, f"{str(t.path)!r} was written by this config with other settings: it is recomputed and replaced"
    return None, None


_KIND_WORDS = {"exr": "EXR output", "netcdf": "NetCDF export", "zarr": "Zarr store", "geotiff": "GeoTIFF export",
               "png": "picture", "gif": "animation", "json": "tiles manifest"}


def _exists(p: pathlib.Path) -> bool:
    return os.path.lexists(p)


def _same(a: pathlib.Path, b: pathlib.Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)  # hard links
    except OSError:
        return False


def _inside(child: pathlib.Path, folder: pathlib.Path) -> bool:
    c, f = os.path.realpath(child), os.path.realpath(folder)
    return c.startswith(f.rstrip(os.sep) + os.sep)


def _input_clash(t: Target, inputs) -> str | None:
    for what, p in inputs:
        if _same(t.path, p):
            return f"{what} of this run"
        if t.kind == "zarr" and _inside(p, t.path):
            return f"a folder that holds {what} of this run ({str(p)!r})"
    return None


def owner_of(t: Target) -> Owner:
    """Read the ownership record of an existing target (never raises)."""
    reader = {"exr": _exr_owner, "netcdf": _netcdf_owner, "zarr": _zarr_owner, "geotiff": _geotiff_owner,
              "png": _png_owner, "gif": _png_owner, "json": _json_owner}[t.kind]
    if t.kind != "zarr" and t.path.is_dir():
        return Owner(False, why="it is a folder")
    if t.kind == "zarr" and not t.path.is_dir():
        return Owner(False, why="it is a file, not a Zarr store")
    try:
        return reader(t.path)
    except Exception as exc:  # unreadable: not an output geoillum can vouch for
        return Owner(False, why=f"it cannot be read as a geoillum {t.kind} output: {type(exc).__name__}")


def _record(attrs, config_key, fp_key) -> Owner:
    if not any(str(k).startswith(("geoillum:", "geoillum_")) for k in attrs):
        return Owner(False, why="no geoillum metadata")
    return Owner(True, config=attrs.get(config_key), fingerprint=attrs.get(fp_key))


def _exr_owner(p) -> Owner:
    from .exr_header import read_exr_headers

    headers = read_exr_headers(p)
    own = [_record(h, OWNER_ATTR, _FP_ATTR) for h in headers]
    if not all(o.geoillum for o in own):
        return Owner(False, why="a part without geoillum metadata")
    configs = {o.config for o in own}
    return Owner(True, config=configs.pop() if len(configs) == 1 else None, fingerprint=own[0].fingerprint)


def _netcdf_owner(p) -> Owner:
    import netCDF4

    with netCDF4.Dataset(str(p), "r") as nc:
        attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
    return _record(attrs, _FLAT_OWNER, "geoillum_fingerprint")


def _zarr_owner(p) -> Owner:
    import zarr

    attrs = dict(zarr.open_group(str(p), mode="r").attrs)
    return _record(attrs, _FLAT_OWNER, "geoillum_fingerprint")


def _geotiff_owner(p) -> Owner:
    import rasterio

    with rasterio.open(p) as ds:
        tags = ds.tags()
    return _record(tags, _FLAT_OWNER, "geoillum_fingerprint")


def _png_owner(p) -> Owner:
    from PIL import Image

    with Image.open(p) as im:
        text = dict(getattr(im, "text", {}) or {})
        comment = im.info.get("comment", b"")  # a GIF's comment block
    if isinstance(comment, bytes) and comment.startswith(b"geoillum"):
        text.setdefault("geoillum:version", comment.decode(errors="replace"))
    return _record(text, OWNER_ATTR, _FP_ATTR)


def _json_owner(p) -> Owner:
    doc = json.loads(pathlib.Path(p).read_text(encoding="utf-8"))
    if not isinstance(doc, dict) or not str(doc.get("format", "")).startswith("geoillum"):
        return Owner(False, why="not a geoillum manifest")
    return Owner(True, config=doc.get("config"), fingerprint=doc.get("fingerprint"))


# ------------------------------------------------------------------------------ folders
def prepare_folders(targets: list[Target]) -> list[pathlib.Path]:
    """Create the folders the targets need; return the outermost ones created (the run says which).

    A folder directly under the filesystem root is never created (``/nonexistent/out.exr``
    is almost always a typo); a folder that cannot be created is an :class:`OutputError`
    naming the key.
    """
    created = []
    for t in targets:
        folder = t.path if t.kind == "folder" else t.path.parent
        missing = _missing_chain(folder)
        if not missing:
            continue
        top = missing[0]
        if top.parent == pathlib.Path(top.anchor):
            raise OutputError(f"{t.key}: {str(t.path)!r} needs a new folder {str(top)!r} at the filesystem root; "
                              f"geoillum does not create top-level folders: create it yourself or fix the path")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{t.key}: cannot create the folder {str(folder)!r} for {str(t.path)!r} "
                              f"({exc.strerror or exc}); choose a writable location") from None
        created.append(top)
    return [c for c in dict.fromkeys(created) if not any(_inside(c, o) for o in created)]


def _missing_chain(folder: pathlib.Path) -> list[pathlib.Path]:
    """The missing folders from the first missing one down to ``folder`` (outermost first)."""
    folder = pathlib.Path(os.path.abspath(folder))
    chain = []
    while not os.path.lexists(folder):
        chain.append(folder)
        if folder.parent == folder:
            break
        folder = folder.parent
    return chain[::-1]


# ------------------------------------------------------------------------------ one run at a time
class RunLock:
    """An exclusive lock per output target: ``.<name>.lock`` beside it, held with ``flock``.

    The kernel drops a ``flock`` when its process dies, so a killed run never leaves a lock
    stuck: the next run takes it over.  A second live run on the same outputs is refused.
    """

    def __init__(self, cfg):
        out = cfg.output
        paths = [out.path, out.netcdf, out.zarr, out.geotiff]
        if out.previews.enabled:
            paths.append(out.path.with_name(out.path.stem + "_previews"))
        self.paths = sorted({pathlib.Path(p).with_name(f".{pathlib.Path(p).name}.lock") for p in paths if p})
        self._held: list[tuple[pathlib.Path, int]] = []

    def acquire(self) -> "RunLock":
        try:
            for p in self.paths:
                self._held.append((p, _lock_one(p)))
        except BaseException:
            self.release()
            raise
        return self

    def release(self) -> None:
        while self._held:
            p, fd = self._held.pop()
            with contextlib.suppress(OSError):
                os.unlink(p)  # while still holding it: a waiting run re-checks the inode
            os.close(fd)

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


def _lock_one(path: pathlib.Path) -> int:
    import fcntl

    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = _holder(fd)
            os.close(fd)
            raise OutputError(f"another geoillum run{who} is writing these outputs (lock {str(path)!r}); "
                              f"wait for it to finish or stop it, then run again (a rerun resumes)") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False  # released (unlinked) between our open and our lock: take a fresh one
        if same:
            os.ftruncate(fd, 0)
            # the pid only names the holder in a refusal; on a full disk the run goes on without
            # it and its first real write says that the disk is full, with the space it needs
            with contextlib.suppress(OSError):
                os.write(fd, json.dumps({"pid": os.getpid()}).encode())
            return fd
        os.close(fd)


def _holder(fd) -> str:
    with contextlib.suppress(Exception):
        pid = json.loads(os.pread(fd, 200, 0).decode()).get("pid")
        if pid:
            return f" (process {int(pid)})"
    return ""

