"""Run configs: the YAML of ``geoillum run CONFIG.yaml`` / ``geoillum validate CONFIG.yaml``.

:func:`load_config` reads a YAML file into a frozen :class:`RunConfig`, or raises
:class:`~geoillum.errors.ConfigError` listing *every* problem at once, each as a dotted key
path with its YAML line: ``scene.atmosphere.visibility_km (line 14): must be > 0, got -5``.
Nothing is created or written while loading.

One pydantic model, :class:`ConfigModel`, validates the whole file in one pass: ``dem``,
``times`` (:mod:`geoillum.config.times`), ``scene`` (the registry-generated
:data:`geoillum.config.scene.SceneModel`) and ``output``.  ``extra="forbid"`` everywhere, so a
misspelt key is an error.  The shipped JSON Schema
(``geoillum/schema/geoillum-config.schema.json``) is generated from the same model by
:func:`json_schema` / :func:`write_schema` (``python -m geoillum.config --write-schema``).

Relative paths resolve against the config file's folder.  ``dem: builtin:jacksboro`` names
the sample DEM shipped with matplotlib (read by :mod:`geoillum.terrain.sample`).

Layout: YAML parsing and problem formatting in :mod:`geoillum.config.yaml_io`, the pydantic
models in :mod:`geoillum.config.models`; this module loads, builds the frozen
:class:`RunConfig`, writes the schema and describes a config, and re-exports the rest.
"""
from __future__ import annotations

import dataclasses
import json
import os
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import pydantic

from . import times as ct
from .models import (LAYOUT_ALIASES, OUTPUT_LAYERS, ConfigModel, DemSource, OutputModel, PreviewsModel, SummaryModel,
                     TilesModel, expand_dem, is_glob, resolve_path, side_path)
from .yaml_io import format_problems, LineMap, parse_yaml
from ..errors import ConfigError, InputError
from .options import defaults_for
from .scene import Scene, scene_from_model
from ..astro.timescale import jd_to_iso, parse_instant
from ..userfiles import read_text

__all__ = ["load_config", "validate_mapping", "RunConfig", "OutputConfig", "PreviewsModel", "SummaryModel",
           "TilesModel",
           "ConfigModel", "json_schema", "write_schema", "describe", "SCHEMA_PATH", "OUTPUT_LAYERS"]

SCHEMA_PATH = pathlib.Path(__file__).resolve().parents[1] / "schema" / "geoillum-config.schema.json"
SCHEMA_ID = "https://geoillum.invalid/schema/geoillum-config.schema.json"


def _layers(model: OutputModel, scene: Scene) -> tuple[str, ...]:
    """The layers written: the config's, or by default every channel of the scene's pipeline
    (the lux of each light stage, total.lux, luminance, the shadow masks)."""
    if model.layers is not None:
        return tuple(model.layers)
    from ..pipeline import compile_scene

    return tuple(c.name for c in compile_scene(scene).channels)


# ============================================================================ RunConfig
@dataclasses.dataclass(frozen=True)
class OutputConfig:
    path: pathlib.Path  #: the EXR stack (absolute)
    layout: str  #: "multipart" | "per-timestep" (geoillum.io.exr.LAYOUTS)
    pixel_type: str
    compression: str
    layers: tuple[str, ...]  #: resolved: the default depends on the scene
    netcdf: pathlib.Path | None
    zarr: pathlib.Path | None
    geotiff: pathlib.Path | None  #: a folder
    previews: PreviewsModel  #: ``output.previews`` as a mapping (``true``/``false`` expanded); times as UTC ISO
    summary: SummaryModel  #: ``output.summary`` as a mapping
    overwrite: bool
    tiles: TilesModel = dataclasses.field(default_factory=lambda: TilesModel(enabled=False))  #: one stack per tile (<stem>_tiles/) instead of one stack


@dataclasses.dataclass(frozen=True, eq=False)
class RunConfig:
    """A validated run config.  Paths are absolute; ``times`` stays a spec until a place is known."""

    config_path: pathlib.Path | None
    dem: str | tuple[str, ...]  #: one path / ``builtin:NAME``, or several tiles (globs expanded, sorted)
    dem_crs: str | None
    bbox: tuple[float, float, float, float] | None  #: (west, south, east, north) [deg]
    times: Any  #: the validated spec: list of ISO strings, or a dict (range / night_of)
    scene: Scene
    output: OutputConfig
    name: str | None = None
    description: str | None = None
    model: ConfigModel | None = dataclasses.field(default=None, repr=False)
    lines: Mapping = dataclasses.field(default_factory=dict, repr=False)

    @property
    def dem_paths(self) -> tuple[str, ...]:
        return (self.dem,) if isinstance(self.dem, str) else tuple(self.dem)

    @property
    def times_kind(self) -> str:
        """``"list"``, ``"range"`` or ``"night"``."""
        return "list" if isinstance(self.times, list) else "night" if "night_of" in self.times else "range"

    def _where(self, *path) -> str:
        ln = LineMap(self.lines).get(tuple(path))
        return f" (line {ln})" if ln is not None else ""

    def resolve_times(self, center_lat_deg: float | None = None, center_lon_deg: float | None = None) -> np.ndarray:
        """Julian dates (UT, float64) of the timesteps; the tile centre [deg] is used by ``night_of``.

        Raises :class:`ConfigError` (e.g. polar day/night for ``night_of``).
        """
        try:
            return ct.resolve_times(self.model.times, center_lat_deg, center_lon_deg)
        except InputError as exc:
            key = "times.night_of" if self.times_kind == "night" else "times"
            where = self._where(*key.split("."))
            raise ConfigError(f"{self.config_path}: the times cannot be resolved",
                              problems=[f"{key}{where}: {exc}"]) from None

    def night_bounds(self, center_lat_deg: float, center_lon_deg: float) -> tuple[float, float]:
        """(sunset, sunrise) JD (UT) of a ``night_of`` spec at the tile centre [d]."""
        if self.times_kind != "night":
            raise InputError("night_bounds: the times are not a night_of spec")
        try:
            t = self.model.times
            return ct.night_bounds(t.night_of, center_lat_deg, center_lon_deg, t.timezone)
        except InputError as exc:
            raise ConfigError(f"{self.config_path}: the times cannot be resolved",
                              problems=[f"times.night_of{self._where('times', 'night_of')}: {exc}"]) from None


def validate_mapping(data: Any, *, base: str | os.PathLike = ".", check_files: bool = True,
                     lines: Mapping | None = None, source: str = "<config>") -> RunConfig:
    """Validate an already-parsed config mapping (paths resolve against ``base``)."""
    return _build(data, pathlib.Path(os.path.abspath(base)), check_files, LineMap(lines or {}), [], source, None)


def load_config(path: str | os.PathLike, *, check_files: bool = True) -> RunConfig:
    """Read and validate a YAML run config.

    Parameters
    ----------
    path : path-like — the YAML file
    check_files : bool — check that DEMs / albedo rasters exist and output folders are
        writable (False: only the structure and values, e.g. for shipped examples)

    Raises
    ------
    ConfigError — with ``problems``: every problem, ``dotted.key (line N): message``.
    """
    p = pathlib.Path(os.path.abspath(os.path.expanduser(os.fspath(path))))
    text = read_text(p, what="config", kind="config file", error=ConfigError)
    data, lines, dup = parse_yaml(text, source=str(p))
    return _build(data, p.parent, check_files, lines, dup, str(p), p)


def _build(data, base, check_files, lines, early, source, config_path) -> RunConfig:
    if not isinstance(data, dict):
        got = "an empty file" if data is None else f"a {type(data).__name__}"
        raise ConfigError(f"{source}: a config must be a mapping with keys dem, times, scene, output; got {got}")
    ctx = {"base": base, "check_files": check_files, "problems": []}
    model, exc = None, None
    try:
        model = ConfigModel.model_validate(data, context=ctx)
    except pydantic.ValidationError as e:
        exc = e
    problems = list(early) + format_problems(exc, ctx["problems"], lines)
    if problems:
        problems.sort(key=lambda t: (t[0] is None, t[0] or 0))
        n = len(problems)
        raise ConfigError(f"{source}: {n} problem{'s' if n > 1 else ''} (nothing was run)",
                          problems=[msg for _, msg in problems])
    scene = scene_from_model(model.scene)
    dem_paths, _ = expand_dem(model.dem, base, False)
    src = model.dem if isinstance(model.dem, DemSource) else None
    entries = src.path if src else model.dem
    dem = dem_paths[0] if isinstance(entries, str) and not is_glob(entries) else tuple(dem_paths)
    o = model.output
    exr = resolve_path(o.path, base)
    pv = o.previews
    # the sections that may be given as true/false are expanded into their one model
    previews = PreviewsModel(enabled=pv) if isinstance(pv, bool) else pv.model_copy(update={
        "times": pv.times if isinstance(pv.times, str) else
        tuple(jd_to_iso(parse_instant(t, warn=False)) for t in pv.times)})
    summary = SummaryModel(enabled=o.summary) if isinstance(o.summary, bool) else o.summary
    summary = summary.model_copy(update={"thresholds_lux": tuple(summary.thresholds_lux)})  # resolved: immutable
    tiles = TilesModel(enabled=o.tiles) if isinstance(o.tiles, bool) else o.tiles
    output = OutputConfig(
        path=exr, layout=LAYOUT_ALIASES.get(o.layout, o.layout), pixel_type=o.pixel_type,
        compression=o.compression, layers=_layers(o, scene),
        netcdf=side_path(o.netcdf, exr, ".nc", base), zarr=side_path(o.zarr, exr, ".zarr", base),
        geotiff=side_path(o.geotiff, exr, "_geotiff", base), previews=previews, summary=summary,
        overwrite=o.overwrite, tiles=tiles)
    times = model.times if isinstance(model.times, list) else model.times.model_dump(exclude_none=True)
    cfg = RunConfig(config_path=config_path, dem=dem, dem_crs=src.crs if src else None,
                    bbox=tuple(src.bbox) if src and src.bbox else None, times=times, scene=scene,
                    output=output, name=model.name, description=model.description, model=model,
                    lines=dict(lines))
    if cfg.times_kind != "night":  # a night's times need the DEM: the run checks those (job.plan_run)
        from ..pipeline.job_outputs import check_preview_times

        check_preview_times(cfg, cfg.resolve_times())
    return cfg


# ============================================================================ schema
def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a run config, generated from :class:`ConfigModel`."""
    schema = ConfigModel.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID, **schema}


def write_schema(path: str | os.PathLike | None = None) -> pathlib.Path:
    """Write :func:`json_schema` to ``path`` (default: the shipped ``geoillum/schema/`` file)."""
    p = pathlib.Path(path) if path is not None else SCHEMA_PATH
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(schema_text(), encoding="utf-8")
    return p


def schema_text() -> str:
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


# ============================================================================ describe
def approximate_center(config: RunConfig) -> tuple[float, float] | None:
    """(latitude, longitude) [deg] of the middle of the bbox, or of the first DEM file's bounds
    (read from its header), or None when neither is cheap to know (built-in DEMs, unreadable files)."""
    if config.bbox is not None:
        w, s, e, n = config.bbox
        lon = (w + ((e - w) % 360.0) / 2.0 + 180.0) % 360.0 - 180.0
        return 0.5 * (s + n), lon
    first = config.dem_paths[0]
    if first.startswith("builtin:") or not os.path.isfile(first):
        return None
    try:
        import pyproj
        import rasterio

        with rasterio.open(first) as ds:
            b = ds.bounds
            crs = ds.crs or (pyproj.CRS.from_user_input(config.dem_crs) if config.dem_crs else None)
            if crs is None:
                return None
            x, y = 0.5 * (b.left + b.right), 0.5 * (b.bottom + b.top)
            lon, lat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
        return float(lat), float(lon)
    except Exception:  # only a convenience for describe(); the run reads the DEM properly
        return None


def describe(config: RunConfig, *, center_lat_deg: float | None = None, center_lon_deg: float | None = None) -> str:
    """A human summary of a config (what ``geoillum validate`` prints)."""
    lines = [f"config: {config.config_path}" + (f"  ({config.name})" if config.name else "")]
    if config.description:
        lines.append(f"  {config.description.strip()}")
    paths = config.dem_paths
    lines.append(f"DEM: {paths[0]}" if len(paths) == 1 else f"DEM: {len(paths)} tiles")
    if len(paths) > 1:
        lines += [f"  - {p}" for p in paths]
    if config.dem_crs:
        lines.append(f"  crs: {config.dem_crs}")
    if config.bbox:
        lines.append("  bbox (W, S, E, N): " + ", ".join(f"{v:g}" for v in config.bbox))
    t = config.times
    if config.times_kind == "night" and (center_lat_deg is None or center_lon_deg is None):
        center_lat_deg, center_lon_deg = approximate_center(config) or (None, None)
    if config.times_kind == "night" and center_lat_deg is None:
        tz = f" ({t['timezone']})" if "timezone" in t else ""
        lines.append(f"times: the night of {t['night_of']}{tz}, every {t['step']}, sunset to sunrise at the "
                     f"tile centre (computed when the DEM is read)")
    else:
        jd = config.resolve_times(center_lat_deg, center_lon_deg)
        if config.times_kind == "list":
            how = "listed"
        elif config.times_kind == "range":
            how = f"every {t['step']}"
        else:
            how = (f"night of {t['night_of']}, sunset to sunrise at {center_lat_deg:.3f}°, "
                   f"{center_lon_deg:.3f}°, every {t['step']}")
        lines.append(f"times: {jd.size} timestep{'s' if jd.size != 1 else ''} ({how}), "
                     f"{jd_to_iso(jd[0])} … {jd_to_iso(jd[-1])}")
    base = defaults_for(config.scene.preset)
    changed = [f"{k}={v!r}" for k, v in config.scene.values if base.get(k) != v]
    lines.append(f"scene: preset {config.scene.preset}" + (f"; overrides: {', '.join(changed)}" if changed
                                                            else " (no overrides)"))
    o = config.output
    lines.append(f"output: {o.path} ({o.layout}, {o.pixel_type}, {o.compression}"
                 f"{', overwrite' if o.overwrite else ', resume'})")
    lines.append(f"  layers: {', '.join(o.layers)}")
    if o.tiles.enabled:
        side = f"{o.tiles.side_cells}² cells" if o.tiles.side_cells else "one per horizon block"
        lines.append(f"  tiles: one stack per tile ({side}) in {o.path.with_name(o.path.stem + '_tiles')}/")
    for key in ("netcdf", "zarr", "geotiff"):
        if getattr(o, key) is not None:
            lines.append(f"  {key}: {getattr(o, key)}")
    if o.previews.enabled:
        when = o.previews.times if isinstance(o.previews.times, str) else ", ".join(o.previews.times)
        lines.append(f"  previews: {when} (vertical exaggeration {o.previews.vertical_exaggeration:g}"
                     f"{', contact sheet' if o.previews.contact_sheet else ''})")
    if o.summary.enabled:
        lines.append("  night summary: thresholds " + ", ".join(f"{v:g}" for v in o.summary.thresholds_lux) + " lux")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import sys

    if sys.argv[1:] == ["--write-schema"]:
        print(write_schema())
    else:
        print("usage: python -m geoillum.config --write-schema", file=sys.stderr)
        sys.exit(2)
