"""The pydantic model of a run config: :class:`ConfigModel` and its parts (dem, output...).

``extra="forbid"`` everywhere, so a misspelt key is an error.  The file checks (DEM files
exist, output folders are writable) run in the validators only with a validation context
(``{"base", "check_files", "problems"}``) and add their problems to it, so one pass
reports everything.  The helpers that resolve and check paths live here too.
"""
from __future__ import annotations

import glob as _glob
import os
import pathlib
from typing import Annotated, Literal, Optional

import pydantic
from pydantic import ConfigDict, Field, StrictBool, field_validator

from . import times as ct
from .times import Instant, TimesSpec, tagged_union
from ..io.exr import COMPRESSIONS, LAYOUTS, PIXEL_TYPES
from .scene import SceneModel, scene_from_model

__all__ = ["ConfigModel", "OutputModel", "PreviewsModel", "SummaryModel", "TilesModel", "DemSource", "OUTPUT_LAYERS",
           "TILE_MIN_CELLS"]

_FORBID = ConfigDict(extra="forbid")

#: output layer -> the scene options it needs (all must be true)
OUTPUT_LAYERS: dict[str, tuple[str, ...]] = {
    "sun.lux": ("sun.enabled",),
    "moon.lux": ("moon.enabled",),
    "stars.lux": ("stars.enabled",),
    "sky.lux": ("twilight.enabled",),  # diffuse sky light / twilight of the Sun and the Moon
    "total.lux": (),
    "luminance": (),
    "sun.shadow": ("sun.enabled", "terrain.shadows"),
    "moon.shadow": ("moon.enabled", "terrain.shadows"),
    "sky_view": ("terrain.sky_view",),
}
#: ``per_timestep`` is accepted as a spelling of the writer's ``per-timestep``
LAYOUT_ALIASES = {"per_timestep": "per-timestep"}


def _finite(**kw):
    return Annotated[float, Field(allow_inf_nan=False, **kw)]


# ============================================================================ the model
def _pick_str_list_map(v):
    if isinstance(v, str):
        return "~str"
    if isinstance(v, (list, tuple)):
        return "~list"
    if isinstance(v, (dict, DemSource)):
        return "~map"
    return None


def _pick_str_list(v):
    return "~str" if isinstance(v, str) else "~list" if isinstance(v, (list, tuple)) else None


NonEmptyPaths = Annotated[list[str], Field(min_length=1)]
DemPaths = tagged_union({"~str": str, "~list": NonEmptyPaths}, _pick_str_list,
                   "must be a path, a glob or a list of paths",
                   description="DEM file, glob ('tiles/*.hgt'), list of tiles, or builtin:jacksboro")


class DemSource(pydantic.BaseModel):
    """``dem: {path, crs, bbox}``: a DEM with a CRS override and a crop."""

    model_config = _FORBID
    path: DemPaths
    crs: Optional[str] = Field(None, description="horizontal CRS for a DEM that has none (EPSG:4326...)")
    bbox: Optional[tuple[_finite(ge=-180, le=360), _finite(ge=-90, le=90), _finite(ge=-180, le=360),
                         _finite(ge=-90, le=90)]] = Field(
        None, description="crop (west, south, east, north) [deg]; west > east crosses the antimeridian")

    @field_validator("crs")
    @classmethod
    def _crs_ok(cls, v):
        if v is not None:
            import pyproj

            try:
                pyproj.CRS.from_user_input(v)
            except pyproj.exceptions.CRSError:
                raise ct.config_problem(f"unknown CRS {v!r}; write e.g. EPSG:4326 or a WKT/PROJ string") from None
        return v

    @field_validator("bbox")
    @classmethod
    def _bbox_ok(cls, v):
        if v is not None and not v[1] < v[3]:
            raise ct.config_problem(f"south ({v[1]!r}) must be < north ({v[3]!r}); the order is "
                                    "[west, south, east, north]")
        return v


DemSpec = tagged_union({"~str": str, "~list": NonEmptyPaths, "~map": DemSource}, _pick_str_list_map,
                  "must be a path, a glob, a list of paths or a mapping {path, crs, bbox}",
                  description="the terrain: a DEM path, glob, list of tiles, builtin:jacksboro, "
                              "or {path, crs, bbox}")


def _pick_bool_map(v):
    return "~bool" if isinstance(v, bool) else "~map" if isinstance(v, (dict, pydantic.BaseModel)) else None


def _pick_all_list(v):
    return "~all" if isinstance(v, str) else "~list" if isinstance(v, (list, tuple)) else None


class PreviewsModel(pydantic.BaseModel):
    """3-D preview pictures of ``total.lux`` on the terrain (pyvista)."""

    model_config = _FORBID
    enabled: StrictBool = True
    times: tagged_union({"~all": Literal["all"], "~list": Annotated[list[Instant], Field(min_length=1)]},
                   _pick_all_list, "must be 'all' or a list of ISO 8601 instants",
                   description="'all' or the instants to render (each matched to the nearest timestep)") = "all"
    vertical_exaggeration: _finite(gt=0) = 2.0
    contact_sheet: StrictBool = True


class SummaryModel(pydantic.BaseModel):
    """Per-cell night summary of ``total.lux``: min/mean/max and hours below/above thresholds."""

    model_config = _FORBID
    enabled: StrictBool = True
    thresholds_lux: Annotated[list[_finite(gt=0)], Field(min_length=1)] = [0.001, 0.01, 0.1]
    events: StrictBool = Field(False, description="per-cell direct-light events of the Sun and the Moon with the "
                                                 "terrain: first/last time (minutes since the run's first timestep) "
                                                 "and hours; in-process runs without tiles")


#: the smallest tile side of ``output.tiles.side_cells`` [cells]
TILE_MIN_CELLS = 16


class TilesModel(pydantic.BaseModel):
    """One EXR stack per tile of the grid, each with its own georeferencing (scale-out, issue 7)."""

    model_config = _FORBID
    enabled: StrictBool = True
    side_cells: Optional[Annotated[int, Field(ge=TILE_MIN_CELLS, strict=True)]] = Field(
        None, description="tile side [cells] on a lattice anchored at the grid's first cell; default: the "
                          "horizon block side (one tile per block, at least 512)")


BoolOrPath = tagged_union({"~bool": StrictBool, "~str": str},
                     lambda v: "~bool" if isinstance(v, bool) else "~str" if isinstance(v, str) else None,
                     "must be true, false or a path")


class OutputModel(pydantic.BaseModel):
    """Where and how the stack is written."""

    model_config = _FORBID
    path: str = Field(description="the EXR stack (relative paths: against the config file's folder)",
                      examples=["outputs/alps.exr"])
    layout: Literal[LAYOUTS + tuple(LAYOUT_ALIASES)] = Field(
        "multipart", description="one multi-part EXR, or one EXR per timestep")
    pixel_type: Literal[PIXEL_TYPES] = Field("float", description="EXR pixel type (half tops out at 65504 lux)")
    compression: Literal[COMPRESSIONS] = "zip"
    layers: Optional[Annotated[list[Literal[tuple(OUTPUT_LAYERS)]], Field(min_length=1)]] = Field(
        None, description="channels per timestep; default: the lux layers of the enabled sources, "
                          "total.lux and luminance")
    netcdf: BoolOrPath = Field(False, description="also write CF NetCDF (true: beside the EXR as .nc)")
    zarr: BoolOrPath = Field(False, description="also write Zarr (true: beside the EXR as .zarr)")
    geotiff: BoolOrPath = Field(False, description="also write GeoTIFFs into a folder (true: <stem>_geotiff/)")
    previews: tagged_union({"~bool": StrictBool, "~map": PreviewsModel}, _pick_bool_map,
                      "must be true, false or a mapping {enabled, times, vertical_exaggeration, contact_sheet}") = False
    summary: tagged_union({"~bool": StrictBool, "~map": SummaryModel}, _pick_bool_map,
                     "must be true, false or a mapping {enabled, thresholds_lux}") = False
    tiles: tagged_union({"~bool": StrictBool, "~map": TilesModel}, _pick_bool_map,
                   "must be true, false or a mapping {enabled, side_cells}",
                   description="true: one multipart EXR per tile in <stem>_tiles/ plus manifest.json, "
                               "instead of one stack") = False
    overwrite: StrictBool = Field(False, description="false: keep finished outputs and resume the run")

    @field_validator("path")
    @classmethod
    def _exr(cls, v):
        if not v.lower().endswith(".exr"):
            raise ct.config_problem(f"must be an .exr file path, got {v!r}")
        return v

    @field_validator("layers")
    @classmethod
    def _unique(cls, v):
        if v is not None:
            for i, name in enumerate(v):
                if name in v[:i]:
                    raise ct.config_problem(f"layer {name!r} is listed twice", sub=(i,))
        return v


class ConfigModel(pydantic.BaseModel):
    """A geoillum run config (``geoillum run CONFIG.yaml``)."""

    model_config = ConfigDict(extra="forbid", title="geoillum run config")
    name: Optional[str] = Field(None, description="a short name for the run")
    description: Optional[str] = Field(None, description="free text")
    dem: DemSpec
    times: TimesSpec
    scene: SceneModel = Field(default_factory=SceneModel,
                              description="preset + the option keys of `geoillum point`, nested by their dots")
    output: OutputModel

    # File checks need the config folder: they run only with a validation context and add
    # their problems to it (several per field), so one pass reports everything.
    @field_validator("dem")
    @classmethod
    def _dem_files(cls, v, info):
        ctx = info.context
        if ctx is not None:
            _, problems = expand_dem(v, ctx["base"], ctx["check_files"])
            ctx["problems"].extend(problems)
        return v

    @field_validator("scene")
    @classmethod
    def _albedo_raster(cls, v, info):
        ctx = info.context
        alb = v.surface.albedo if v.surface is not None else None
        if ctx is None or not isinstance(alb, str):
            return v
        path = resolve_path(alb, ctx["base"])
        if ctx["check_files"] and not path.is_file():
            ctx["problems"].append((("scene", "surface", "albedo"),
                                    f"no such albedo raster {str(path)!r}; give a number in (0, 1] or an existing raster"))
        return v.model_copy(update={"surface": v.surface.model_copy(update={"albedo": str(path)})})

    @field_validator("output", mode="wrap")
    @classmethod
    def _output_ok(cls, v, handler, info):
        ctx = info.context
        try:
            out = handler(v)
        except pydantic.ValidationError:
            # still check the folder, so an unwritable path is reported with the other problems
            if ctx is not None and isinstance(v, dict) and isinstance(v.get("path"), str) and ctx["check_files"]:
                ctx["problems"].extend(_path_problems(v["path"], ctx["base"]))
            raise
        if ctx is not None:
            ctx["problems"].extend(_output_problems(out, ctx["base"], info.data.get("scene"), ctx["check_files"]))
        return out


# ============================================================================ helpers
def resolve_path(text: str, base: pathlib.Path) -> pathlib.Path:
    p = pathlib.Path(os.path.expanduser(str(text)))
    return pathlib.Path(os.path.abspath(p if p.is_absolute() else base / p))


def is_glob(s: str) -> bool:
    return any(ch in s for ch in "*?[")


def expand_dem(v, base: pathlib.Path, check: bool) -> tuple[list[str], list[tuple[tuple, str]]]:
    """DEM entries → absolute paths (globs expanded and sorted, builtins kept) + problems."""
    if isinstance(v, DemSource):
        entries, loc = v.path, ("dem", "path")
    else:
        entries, loc = v, ("dem",)
    single = isinstance(entries, str)
    items = [entries] if single else list(entries)
    out, problems = [], []
    for i, item in enumerate(items):
        where = loc if single else loc + (str(i),)
        if item.startswith("builtin:"):
            from ..terrain.sample import BUILTIN

            if item not in BUILTIN:
                problems.append((where, f"unknown built-in DEM {item!r}; available: {', '.join(BUILTIN)}"))
            out.append(item)
            continue
        path = resolve_path(item, base)
        if is_glob(item):
            found = sorted(_glob.glob(str(path)))
            if not found and check:
                problems.append((where, f"the glob {str(path)!r} matches no file; check the folder and pattern"))
            out.extend(found or ([] if check else [str(path)]))
        else:
            if check and not path.exists():
                problems.append((where, f"no such DEM file {str(path)!r}; check the path (relative paths "
                                        f"resolve against the config file's folder {str(base)!r})"))
            out.append(str(path))
    return out, problems


def _unwritable(folder: pathlib.Path) -> str | None:
    """Why files cannot be created in ``folder`` (which may not exist yet), or None."""
    p = folder
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    if not p.is_dir():
        also = "" if p == folder else f", so {str(folder)!r} cannot be created"
        return f"{str(p)!r} is a file, not a folder{also}; choose another output path"
    if not os.access(p, os.W_OK | os.X_OK):
        return f"folder {str(p)!r} is not writable; fix its permissions or choose another output path"
    return None


def side_path(v, exr: pathlib.Path, suffix: str, base: pathlib.Path) -> pathlib.Path | None:
    if v is False:
        return None
    if v is True:
        return exr.with_name(exr.stem + suffix)
    return resolve_path(v, base)


def _path_problems(path: str, base: pathlib.Path) -> list[tuple[tuple, str]]:
    exr = resolve_path(path, base)
    if exr.is_dir():
        return [(("output", "path"), f"{str(exr)!r} is a folder; give an .exr file path")]
    why = _unwritable(exr.parent)
    return [(("output", "path"), why)] if why else []


def _output_problems(v: OutputModel, base: pathlib.Path, scene_model, check: bool) -> list[tuple[tuple, str]]:
    problems = _path_problems(v.path, base) if check else []
    exr = resolve_path(v.path, base)
    for key, suffix in (("netcdf", ".nc"), ("zarr", ".zarr"), ("geotiff", "_geotiff")):
        side = side_path(getattr(v, key), exr, suffix, base)
        if check and side is not None and isinstance(getattr(v, key), str):
            why = _unwritable(side if key == "geotiff" else side.parent)
            if why:
                problems.append((("output", key), why))
    problems += _tiles_problems(v)
    if scene_model is not None and v.layers is not None:
        scene = scene_from_model(scene_model)
        for i, name in enumerate(v.layers):
            off = [k for k in OUTPUT_LAYERS[name] if not scene[k]]
            if off:
                problems.append((("output", "layers", str(i)),
                                 f"layer {name!r} needs {' and '.join(k + ': true' for k in off)} in the scene; "
                                 f"turn it on or drop the layer"))
    return problems


def _tiles_problems(v: OutputModel) -> list[tuple[tuple, str]]:
    """What ``output.tiles`` cannot be combined with (every export that needs the whole grid)."""
    on = v.tiles if isinstance(v.tiles, bool) else v.tiles.enabled
    if not on:
        return []
    problems = []
    if LAYOUT_ALIASES.get(v.layout, v.layout) != "multipart":
        problems.append((("output", "layout"), f"{v.layout!r} is not available with output.tiles (each tile is "
                                               "one multipart EXR); use multipart or turn output.tiles off"))
    whole = [k for k in ("netcdf", "zarr", "geotiff") if getattr(v, k) is not False]
    pv = v.previews if isinstance(v.previews, bool) else v.previews.enabled
    if pv:
        whole.append("previews")
    if not isinstance(v.summary, bool) and v.summary.events:
        problems.append((("output", "summary", "events"), "is not available with output.tiles yet (the events "
                                                          "need the whole grid's horizons): set events: false"))
    for k in whole:
        problems.append((("output", k), "is not available with output.tiles (it needs the whole grid in one "
                                        "process): remove it or turn output.tiles off; to export tiles, mosaic "
                                        "them afterwards with geoillum.io.tiles.open_mosaic"))
    return problems


def rebuild_scene_model() -> None:
    """Regenerate the scene model (:data:`geoillum.config.scene.SceneModel`) and this config's
    ``scene`` field after options were added to or removed from the registry
    (:func:`geoillum.pipeline.register_stage`)."""
    from . import scene as scene_module

    scene_module.SceneModel = scene_module.build_scene_model()
    ConfigModel.model_fields["scene"].annotation = scene_module.SceneModel
    ConfigModel.model_fields["scene"].default_factory = scene_module.SceneModel
    ConfigModel.model_rebuild(force=True)
