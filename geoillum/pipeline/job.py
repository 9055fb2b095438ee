"""The batch raster job: config → scene plan → terrain (once) → timesteps → writers.

One timestep at a time: memory does not grow with the number of timesteps.  Each timestep
is written as its own part file (atomically) before the next starts, so an interrupted run
resumes where it stopped; the final multipart EXR is assembled (atomically) at the end.
"""
from __future__ import annotations

import pathlib
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from .engine import PreparedTerrain, Stages, light_timestep
from ..astro.ephemeris import compute_ephemeris
from ..errors import InputError, OutputError
from .plan import RunPlan, make_plan
from .stages import as_pipeline
from ..astro.timescale import jd_to_iso
from ..io import safety
from ..io.part_names import part_name_for_time
from ..io.space import needs_space
from .prepare import coarse_grid, load_dem, prepare_terrain, row_dx_m  # noqa: F401  (the job's API)
from .parts import (NOT_FINGERPRINTED, complete_channels, fingerprint, output_targets,  # noqa: F401
                    part_attrs, stack_up_to_date, written_layers)
from .job_outputs import GisExports, Previews, Progress, pixel_types, read_back



@dataclass
class RunSummary:
    plan: RunPlan
    stages: Stages
    outputs: list = field(default_factory=list)
    resumed: list = field(default_factory=list)
    computed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)  #: (time, stage, reason)
    wall_s: float = 0.0
    up_to_date: bool = False  #: the output already holds this run (same fingerprint and times)
    tiles: dict | None = None  #: with output.tiles: {"tiles": count, "reused": finished before, "folder"}
    notes: list = field(default_factory=list)  #: what the file-safety check said (an output replaced)

    def text(self) -> str:
        if self.up_to_date:
            return (f"geoillum run: {self.outputs[0]} is up to date (same scene, DEM and times); "
                    "set output.overwrite: true to recompute")
        lines = [f"geoillum run: {len(self.computed)} timestep(s) computed, {len(self.resumed)} resumed, "
                 f"{self.wall_s:.2f} s"]
        lines += [f"note: {n}" for n in self.notes]
        if self.skipped:
            lines.append("skipped stages:")
            lines += [f"  {t}  {s}: {r}" for t, s, r in self.skipped]
        if self.tiles:
            lines.append(f"tiles: {self.tiles['tiles']} ({self.tiles['reused']} finished before) in "
                         f"{self.tiles['folder']}")
        lines.append("time per stage:")
        lines.append(self.stages.table())
        lines.append("outputs:")
        lines += [f"  {p}" for p in self.outputs]
        return "\n".join(lines)


# ------------------------------------------------------------------------------ the job
#: the night's dark part, for the summary's dark-part statistics: the Sun below this at the
#: tile centre (astronomical night) [deg]
DARK_SUN_ALTITUDE_DEG = -18.0


def is_dark(tp) -> bool:
    """Whether a timestep is in the night's dark part (:data:`DARK_SUN_ALTITUDE_DEG`)."""
    return bool(tp.centre.get("sun_altitude_deg", 0.0) < DARK_SUN_ALTITUDE_DEG)


def durations_h(jd: np.ndarray) -> np.ndarray:
    """Hours each timestep stands for (midpoint rule); one timestep stands for 0 h."""
    jd = np.asarray(jd, dtype=np.float64)
    if jd.size < 2:
        return np.zeros(jd.size)
    edges = np.concatenate([[jd[0]], 0.5 * (jd[1:] + jd[:-1]), [jd[-1]]])
    return np.diff(edges) * 24.0


def plan_run(cfg, dem, geom, stages: Stages):
    """Resolve times at the tile centre, evaluate the ephemeris once per timestep, plan stages."""
    scene = cfg.scene
    ny, nx = dem.shape
    lat2 = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon2 = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    clat, clon = float(lat2[ny // 2, nx // 2]), float(lon2[ny // 2, nx // 2])
    jd = np.asarray(cfg.resolve_times(clat, clon), dtype=np.float64)
    from .job_outputs import check_preview_times

    check_preview_times(cfg, jd)  # a preview time the run lacks is refused before any terrain work
    with stages("ephemeris"):
        eph = compute_ephemeris(jd, delta_t=as_pipeline(scene).delta_t)
    clat_g, clon_g, half = coarse_grid(geom, ny, nx)
    with stages("plan"):
        plan = make_plan(scene, eph, coarse_lat=clat_g, coarse_lon=clon_g, half_diag_deg=half,
                         centre_lat=clat, centre_lon=clon)
    return plan, eph, jd


@dataclass
class JobStart:
    """What every run works out before any cell is lit (in-process and distributed alike)."""

    dem: object
    geom: object
    plan: RunPlan
    eph: object
    jd: np.ndarray
    georef: object = None
    fp: str = ""
    out_path: pathlib.Path | None = None
    common: dict = field(default_factory=dict)  #: attributes of every part: scene, version, fingerprint
    k_norm: object = 1.0
    tiles: object = None  #: the :class:`~geoillum.io.tiles.TileSet` with ``output.tiles``, else None
    notes: list = field(default_factory=list)  #: what the file-safety check said (replacements)
    lock: object = None  #: the :class:`~geoillum.io.safety.RunLock` a run takes after start_job

    def release(self) -> None:
        """Release the run's lock (every run calls this when it ends, however it ends)."""
        if self.lock is not None:
            self.lock.release()

    @property
    def cache(self) -> pathlib.Path:
        """The run cache folder ``.<output>.<fingerprint>.parts`` beside the output."""
        return self.out_path.with_name(f".{self.out_path.name}.{self.fp}.parts")


def start_job(cfg, stages: Stages, *, dry_run: bool = False) -> JobStart:
    """Read the DEM, its geometry, the times, the ephemeris and the plan; then (unless
    ``dry_run``) the fingerprint, the output folder, the common attributes and the tiles."""
    from ..io.exr import Georef
    from ..terrain import cell_geometry

    scene = cfg.scene
    with stages("terrain.read"):
        dem = load_dem(cfg.dem, crs=cfg.dem_crs, bbox=cfg.bbox)
    with stages("terrain.geometry"):
        geom = cell_geometry(dem)
    plan, eph, jd = plan_run(cfg, dem, geom, stages)
    js = JobStart(dem=dem, geom=geom, plan=plan, eph=eph, jd=jd)
    if dry_run:
        return js
    out = cfg.output
    js.k_norm = _albedo(scene, dem)
    js.georef = Georef.from_dem(dem)
    js.fp = fingerprint(cfg, scene, dem)
    js.out_path = pathlib.Path(out.path)
    targets = output_targets(cfg, js)
    js.notes = safety.check_targets(cfg, targets, fingerprint=js.fp)  # refuses before any work
    js.notes += [f"created the output folder {str(f)!r}" for f in safety.prepare_folders(targets)]
    js.common = {"geoillum:scene": scene.to_json(), "geoillum:version": __version__, "geoillum:fingerprint": js.fp,
                 safety.OWNER_ATTR: safety.config_identity(cfg)}
    if out.tiles.enabled:
        js.tiles = tile_set(cfg, js)
    return js


def horizon_block(scene, geom, ny: int) -> int:
    """Side of this run's global horizon block lattice [cells] (:mod:`geoillum.pipeline.tiling`)."""
    from . import tiling

    dx_rows = row_dx_m(np.asarray(geom["dx_m"].values, dtype=np.float64), ny)
    dy_mean = float(np.mean(np.asarray(geom["dy_m"].values, dtype=np.float64)))
    return tiling.horizon_block_cells(tiling.horizon_halo_cells(
        as_pipeline(scene).terrain.max_distance_m, dx_rows_m=dx_rows, dy_m=dy_mean))


def tile_set(cfg, js: JobStart):
    """The :class:`~geoillum.io.tiles.TileSet` of a run with ``output.tiles`` (lattice, parts, weights)."""
    from ..io.exr import SUMMARY_PART, TERRAIN_PART, part_name_for_time
    from ..io.tiles import TileSet, tiles_folder

    out, plan = cfg.output, js.plan
    side = out.tiles.side_cells or horizon_block(cfg.scene, js.geom, js.georef.height)
    stamps = tuple(part_name_for_time(jd_to_iso(tp.jd)) for tp in plan.timesteps)
    night = bool(out.summary.enabled and plan.timesteps)
    hours = durations_h(js.jd)
    return TileSet(folder=str(tiles_folder(js.out_path)), georef=js.georef, side=int(side),
                   parts=(TERRAIN_PART,) + stamps + ((SUMMARY_PART,) if night else ()),
                   jd=tuple(float(tp.jd) for tp in plan.timesteps),
                   hours=tuple(float(hours[tp.index]) for tp in plan.timesteps),
                   thresholds_lux=tuple(out.summary.thresholds_lux) if night else None, fingerprint=js.fp,
                   attributes=dict(js.common), pixel_type=out.pixel_type, compression=out.compression,
                   layers=tuple(written_layers(out, plan)), dark=tuple(is_dark(tp) for tp in plan.timesteps))


def run_job(cfg, *, dry_run: bool = False, progress: bool = True, stream=None, backend=None) -> RunSummary:
    """Run a loaded config (:func:`geoillum.config.load_config`).

    ``backend`` computes the terrain and the timesteps' channels (default: in this process);
    :func:`geoillum.distributed.run_distributed` passes one that runs them on dask.distributed.
    With ``output.tiles`` the whole grid is computed here as always and each part is cut
    into the tiles (:class:`geoillum.io.tiles.TiledStackWriter`); a distributed tiled run
    does not come here (:mod:`geoillum.distributed.tiles`: the workers write the tiles).
    """
    t0 = time.perf_counter()
    stages = Stages()
    js = start_job(cfg, stages, dry_run=dry_run)
    summary = RunSummary(plan=js.plan, stages=stages, notes=list(js.notes))
    if dry_run:
        summary.wall_s = time.perf_counter() - t0
        return summary
    js.lock = safety.RunLock(cfg).acquire()  # held until the run ends, however it ends
    try:
        return _run_started(cfg, js, summary, stages, t0, backend=backend, progress=progress,
                            stream=stream or sys.stderr)
    except OutputError as exc:
        if needs_space(exc):  # a full disk: say how much space the rerun needs
            raise _space_error(exc, cfg, js) from exc
        raise
    finally:
        js.release()


def _space_error(exc, cfg, js: JobStart):
    """``exc`` (a full disk) restated with the free space the run still needs (:mod:`geoillum.io.space`)."""
    from ..io.part_names import file_token_for_part
    from ..io.space import run_space_error

    out = cfg.output
    tokens = [file_token_for_part(part_name_for_time(jd_to_iso(tp.jd))) for tp in js.plan.timesteps]
    if js.tiles is not None:  # each tile's parts in its own hidden folder (finished tiles have none)
        cache = pathlib.Path(js.tiles.folder)
        parts = [p for t in tokens for p in cache.glob(f".*.parts/*_{t}.exr")]
        n_done = len(parts) // max(1, len(js.tiles.windows))
    else:
        cache = js.cache if out.layout == "multipart" else js.out_path.parent
        parts = [cache / f"{js.out_path.stem}_{t}.exr" for t in tokens]
        parts = [p for p in parts if p.is_file()]
        n_done = len(parts)
    exports = sum(1 for x in (out.netcdf, out.zarr, out.geotiff) if x)
    bound = 4 * js.georef.width * js.georef.height * max(1, len(written_layers(out, js.plan)))  # float32 channels
    return run_space_error(exc, cache=cache, part_paths=parts, n_timesteps=len(js.plan.timesteps), n_done=n_done,
                           stack=out.layout == "multipart", exports=exports, out_path=js.out_path, part_bound=bound)


def _run_started(cfg, js: JobStart, summary: RunSummary, stages: Stages, t0: float, *, backend, progress, stream):
    """The body of :func:`run_job` once the job is started (and its outputs locked)."""
    from ..io.exr import NightSummary

    out, tiles, plan = cfg.output, js.tiles, js.plan
    if tiles is not None and backend is not None:
        raise InputError("output.tiles: a backend run writes no tiles; use geoillum.distributed.run_distributed")
    if not out.overwrite and (tiles.up_to_date() if tiles is not None
                              else stack_up_to_date(js.out_path, out, js.fp, plan, output_targets(cfg, js))):
        summary.up_to_date = True
        summary.outputs.append(str(js.out_path if tiles is None else tiles.manifest_path))
        summary.wall_s = time.perf_counter() - t0
        return summary
    if backend is None:
        terrain = prepare_terrain(js.dem, cfg.scene, stages, geometry=js.geom, k_norm=js.k_norm)
    else:
        terrain = backend.prepare(cfg, js.dem, js.geom, plan, js.eph, stages, k_norm=js.k_norm, cache=js.cache,
                                  summary=summary)
    run = _Run(cfg=cfg, js=js, terrain=terrain, stages=stages, summary=summary, backend=backend,
               layers=written_layers(out, plan), c=as_pipeline(cfg.scene).atmosphere.extinction_coefficient(),
               # with tiles the night summary is each tile's own, made when the tile is finished
               night=NightSummary(out.summary.thresholds_lux, windows=True) if out.summary.enabled and tiles is None
               else None,
               hours=durations_h(js.jd))
    if run.night is not None and out.summary.events and backend is None and js.plan.timesteps:
        from .events import NightEvents

        run.events = NightEvents(terrain, cfg.scene, js.plan.timesteps[0].jd)  # per-cell direct-light events
    owner = {k: js.common[k] for k in (safety.OWNER_ATTR, "geoillum:fingerprint")}
    run.previews = Previews(cfg, terrain, js.dem, plan, owner=owner) if out.previews.enabled else None
    run.writer = _open_writer(cfg, js)
    run.gis = GisExports(cfg, js.georef, terrain, js.common)  # last: its NetCDF temp is removed by the except below
    try:
        _write_terrain_part(run)
        if backend is not None:
            backend.submit([tp for tp in plan.timesteps
                            if not run.writer.has_part(part_name_for_time(jd_to_iso(tp.jd)))])
        bar = Progress(len(plan.timesteps), stream, enabled=progress)
        for tp in plan.timesteps:
            _write_timestep(run, tp)
            bar.step(tp.time_utc)
        bar.done()
        _close_writer(run)
    except BaseException:
        run.gis.abort()  # finished timestep parts stay in the cache: a rerun resumes from them
        raise
    if tiles is not None:
        summary.outputs.append(str(tiles.manifest_path))
    else:
        summary.outputs.append(str(js.out_path) if out.layout == "multipart" else str(js.out_path.parent))
    summary.outputs += run.gis.close()
    if run.previews is not None:
        with stages("previews"):
            summary.outputs += run.previews.close()
    summary.wall_s = time.perf_counter() - t0
    return summary


@dataclass
class _Run:
    """One started run's terrain, writers and exports (what each timestep of :func:`run_job` uses)."""

    cfg: object
    js: JobStart
    terrain: PreparedTerrain
    stages: Stages
    summary: RunSummary
    backend: object
    layers: list
    c: float  #: extinction coefficient of Eq. 15
    night: object  #: NightSummary, or None
    hours: np.ndarray  #: each timestep's duration [h]
    previews: object = None
    writer: object = None
    gis: object = None
    events: object = None  #: NightEvents, or None


def _open_writer(cfg, js: JobStart):
    from ..io.exr import ExrStackWriter
    from ..io.tiles import TiledStackWriter

    out = cfg.output
    if js.tiles is not None:
        return TiledStackWriter(js.tiles, overwrite=out.overwrite)
    return ExrStackWriter(js.out_path, georef=js.georef, layout=out.layout.replace("_", "-"),
                          pixel_type=out.pixel_type, compression=out.compression, attributes=js.common,
                          cache_dir=js.cache)


def _write_terrain_part(run: _Run):
    writer, terrain = run.writer, run.terrain
    if writer.has_part("terrain"):
        return
    tchan = {"elevation": terrain.elevation_m, "slope_deg": terrain.slope_deg, "aspect_deg": terrain.aspect_deg}
    if terrain.sky_view is not None and "sky_view" in run.layers:
        tchan["sky_view"] = terrain.sky_view
    with run.stages("write"):
        if run.js.tiles is None:  # tiles fit the pixel type per tile
            writer.pixel_type = pixel_types(run.cfg.output.pixel_type, tchan)
        writer.add_terrain(tchan)


def _write_timestep(run: _Run, tp):
    """Light (or resume) one timestep, write its part and feed the summary, exports and previews."""
    writer, stages, summary, js = run.writer, run.stages, run.summary, run.js
    name = part_name_for_time(jd_to_iso(tp.jd))
    if writer.has_part(name):
        summary.resumed.append(tp.time_utc)
        channels = None
        if run.night is not None or run.gis.active or run.previews is not None:
            channels = read_back(writer.part_path(name))
    else:
        if run.backend is None:
            channels, skipped = light_timestep(run.terrain, run.cfg.scene, js.eph.at(tp.index), tp, stages,
                                               extinction_coefficient=run.c)
        else:
            channels, skipped = run.backend.timestep(tp, stages)
        for st, why in list(tp.skipped) + list(skipped):
            summary.skipped.append((tp.time_utc, st, why))
        channels = complete_channels(channels, js.plan, tp, run.terrain.shape, run.layers)
        attrs = part_attrs(tp, list(tp.skipped) + list(skipped))
        with stages("write"):
            if js.tiles is None:
                writer.pixel_type = pixel_types(run.cfg.output.pixel_type, channels)
            writer.add_timestep(name, channels, attrs)
        summary.computed.append(tp.time_utc)
    if run.night is not None:
        with stages("summary"):
            run.night.add(channels["total.lux"], float(run.hours[tp.index]),
                          time_min=(tp.jd - js.plan.timesteps[0].jd) * 1440.0, dark=is_dark(tp))
            if run.events is not None:
                run.events.add(tp.jd)
    run.gis.append(name, channels, tp)
    if run.previews is not None:
        with stages("previews"):
            run.previews.add(tp, channels)


def _close_writer(run: _Run):
    writer, stages = run.writer, run.stages
    if run.night is not None and len(run.js.plan.timesteps):
        summary = run.night if run.events is None else run.events.joined(run.night)
        with stages("write"):
            writer.pixel_type = pixel_types(run.cfg.output.pixel_type, summary.channels())
            writer.add_summary(summary)
            run.gis.add_summary(summary.channels())
    with stages("write.assemble"):
        if run.js.tiles is not None:
            writer.close(version=__version__, stack_path=run.js.out_path)
            run.summary.tiles = {"tiles": len(writer.all), "reused": writer.reused, "folder": run.js.tiles.folder}
        else:
            writer.close()


def _albedo(scene, dem):
    alb = as_pipeline(scene).albedo
    if isinstance(alb, str):
        from ..terrain import open_dem

        a = open_dem(alb, crs=dem.attrs.get("crs_wkt"))
        if a.shape != dem.shape:
            raise InputError(f"scene.surface.albedo: raster {alb!r} is {a.shape[1]}×{a.shape[0]} cells; "
                             f"it must match the DEM's {dem.shape[1]}×{dem.shape[0]}")
        v = np.asarray(a.values, dtype=np.float32)
        if np.nanmin(v) < 0 or np.nanmax(v) > 1:
            raise InputError(f"scene.surface.albedo: raster {alb!r} must hold values in [0, 1]")
        return v
    return float(alb)
