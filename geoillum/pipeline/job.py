"""The batch raster job: config → scene plan → terrain (once) → timesteps → writers.

One timestep at a time: memory does not grow with the number of timesteps.  Each timestep
is written as its own part file (atomically) before the next starts, so an interrupted run
resumes where it stopped; the final multipart EXR is assembled (atomically) at the end.
"""
from __future__ import annotations

import hashlib
import json
import pathlib
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from .engine import PreparedTerrain, Stages, coarse_index, light_timestep
from ..astro.ephemeris import compute_ephemeris
from ..errors import DEMError, InputError, OutputError
from .plan import RunPlan, make_plan
from . import as_pipeline
from ..config.scene import Scene
from ..astro.timescale import jd_to_iso
from ..io import safety
from ..io.part_names import part_name_for_time
from ..io.space import needs_space
from .job_outputs import GisExports, Previews, Progress, nearest_steps, pixel_types, read_back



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


# ------------------------------------------------------------------------------ terrain
def load_dem(spec, *, crs=None, bbox=None):
    """Open the DEM of a config: a path, a list of tiles, a glob, or ``builtin:jacksboro``."""
    from ..terrain.sample import is_builtin, open_builtin

    if is_builtin(spec) or (isinstance(spec, (list, tuple)) and len(spec) == 1 and is_builtin(spec[0])):
        dem = open_builtin(spec if isinstance(spec, str) else spec[0])
        if bbox is not None:
            from ..terrain.readers import crop_bbox

            dem = crop_bbox(dem, bbox)
        return dem
    from ..terrain import open_dem

    return open_dem(spec, crs=crs, bbox=bbox)


def prepare_terrain(dem, scene, stages: Stages, *, geometry=None, k_norm=1.0) -> PreparedTerrain:
    """Geometry, normals and (when the scene's terrain plan asks) horizons and sky view of a DEM —
    once per run.  ``scene``: a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`."""
    from ..terrain import cell_geometry, normals

    tp = as_pipeline(scene).terrain
    with stages("terrain.geometry"):
        geom = geometry if geometry is not None else cell_geometry(dem)
    with stages("terrain.normals"):
        nrm = normals(dem, method=tp.normals_method, geometry=geom)
    elev = np.asarray(dem.values, dtype=np.float32)
    valid = np.isfinite(elev)
    if not valid.any():
        raise DEMError(f"{dem.attrs.get('source', 'DEM')}: every cell is nodata; nothing to light")
    lat = np.asarray(geom["lat_deg"].values)
    lon = np.asarray(geom["lon_deg"].values)
    if int(geom.attrs.get("geographic", 0)):
        lat, lon = lat[:, :1].copy(), lon[:1, :].copy()  # separable: trig per row / per column
    dx = np.asarray(geom["dx_m"].values)
    dy = np.asarray(geom["dy_m"].values)
    ny, nx = elev.shape
    conv = np.asarray(geom["convergence_deg"].values)
    t = PreparedTerrain(
        elevation_m=elev, valid=valid, lat_deg=lat, lon_deg=lon,
        normal=tuple(np.asarray(nrm[k].values, dtype=np.float32) for k in ("normal_east", "normal_north", "normal_up")),
        slope_deg=np.asarray(nrm["slope_deg"].values, dtype=np.float32),
        aspect_deg=np.asarray(nrm["aspect_deg"].values, dtype=np.float32),
        centre_lat_deg=float(np.broadcast_to(geom["lat_deg"].values, (ny, nx))[ny // 2, nx // 2]),
        centre_lon_deg=float(np.broadcast_to(geom["lon_deg"].values, (ny, nx))[ny // 2, nx // 2]),
        convergence_deg=conv if np.ptp(conv) > 1e-6 else float(conv.flat[0]),
        dx_m=dx, dy_m=float(np.mean(dy)), k_norm=k_norm,
    )
    if tp.horizons:
        from ..terrain import shadows as sh
        from .tiling import Window, horizon_angles_blocked

        with stages("terrain.horizons"):
            # on the global block lattice of geoillum.pipeline.tiling, so that tiled runs are bit-identical
            t.horizons = horizon_angles_blocked(lambda w: elev[w.slices], elev.shape, Window(0, ny, 0, nx),
                                                dx_rows_m=row_dx_m(dx, ny), dy_m=t.dy_m,
                                                n_sectors=tp.sectors, max_distance_m=tp.max_distance_m)
        if tp.sky_view:
            with stages("terrain.sky_view"):
                t.sky_view = sh.sky_view_factor(t.horizons, slope_deg=t.slope_deg, aspect_deg=t.aspect_deg)
    if tp.shadows:
        t.dx_m = row_dx_m(dx, ny)
    return t


def row_dx_m(dx, ny):
    """Per-row east-west spacing for the shadow kernels (mean over a row on projected grids) [m].

    A geographic row whose cell centres lie on a pole has no east-west spacing (its cells are
    one point); the kernels need one, so it gets the mean width of such a cell over its
    half-cell cap, a quarter of the next row's spacing (R·Δλ·Δφ/4 against R·Δλ·Δφ).
    """
    dx = np.asarray(dx, dtype=np.float64)
    if dx.ndim == 0:
        return float(dx)
    rows = dx if dx.ndim == 1 else dx.mean(axis=1)
    pole = ~(rows > 0.0)
    if pole.any() and (~pole).any():
        rows = np.where(pole, 0.25 * float(np.min(rows[~pole])), rows)
    return rows


def coarse_grid(geom, ny, nx, n=9):
    """A coarse grid of cell centres and its half-diagonal [deg of arc]: no cell is farther than that
    from its nearest node (the plan's bound, :func:`geoillum.pipeline.plan.tile_altitude_bounds`).

    The nodes are every ``max(1, (cells − 1) // (n − 1))``-th row and column plus the last
    (edges included): from ``min(cells, n)`` to ``2n − 2`` a side (every cell while a side has
    fewer than ``2n − 1`` cells)."""
    ri, ci = coarse_index(ny, max(1, (ny - 1) // (n - 1))), coarse_index(nx, max(1, (nx - 1) // (n - 1)))
    lat = np.broadcast_to(geom["lat_deg"].values, (ny, nx))[np.ix_(ri, ci)]
    lon = np.broadcast_to(geom["lon_deg"].values, (ny, nx))[np.ix_(ri, ci)]
    half = 0.0
    if lat.shape[0] > 1 and lat.shape[1] > 1:
        diag = _arc_deg(lat[:-1, :-1], lon[:-1, :-1], lat[1:, 1:], lon[1:, 1:])
        anti = _arc_deg(lat[1:, :-1], lon[1:, :-1], lat[:-1, 1:], lon[:-1, 1:])
        half = 0.5 * float(max(diag.max(), anti.max()))
    elif lat.size > 1:
        half = 0.5 * float(_arc_deg(lat.ravel()[:-1], lon.ravel()[:-1], lat.ravel()[1:], lon.ravel()[1:]).max())
    if int(geom.attrs.get("geographic", 0)) and lat.size > 1:
        # a lat/lon cell is no parallelogram near a pole: its equatorward row bulges, and a cell
        # there can lie beyond half the diagonal from every node (9 % on a polar cap).  Bound the
        # arc to the corner nearest in latitude and in longitude instead: hav ≤ sin²(Δφ/4) +
        # cos²φ_eq·sin²(Δλ/4), φ_eq the row of the two nearer the equator.
        p = np.radians(lat[:, 0])
        p0, p1 = (p[:-1], p[1:]) if p.size > 1 else (p, p)
        c_eq = np.where(p0 * p1 <= 0.0, 1.0, np.cos(np.minimum(np.abs(p0), np.abs(p1))))  # 1 across the equator
        dl = np.radians(np.abs((np.diff(lon[0, :]) + 180.0) % 360.0 - 180.0)) if lon.shape[1] > 1 else np.zeros(1)
        hav = np.sin(np.abs(p1 - p0) / 4)[:, None] ** 2 + (c_eq[:, None] * np.sin(dl / 4)[None, :]) ** 2
        half = max(half, float(np.degrees(2 * np.arcsin(np.sqrt(np.clip(hav.max(), 0, 1))))))
    return lat, lon, half


def _arc_deg(lat1, lon1, lat2, lon2):
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dl = np.radians(lon2 - lon1)
    h = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return np.degrees(2 * np.arcsin(np.sqrt(np.clip(h, 0, 1))))


# ------------------------------------------------------------------------------ the job
#: config keys that change no output byte (so not the fingerprint): the run's label and whether
#: a finished run is recomputed; every other key of :class:`~geoillum.config.ConfigModel` is hashed
NOT_FINGERPRINTED = {"name": True, "description": True, "output": {"overwrite": True}}


def fingerprint(cfg, scene: Scene, dem) -> str:
    """Hash of everything that changes an output byte (for safe resume and "up to date").

    Every key of the config model is in it (the model's own dump, so a new key cannot be
    forgotten) except :data:`NOT_FINGERPRINTED`; so are the scene with its preset resolved,
    the config file's path (every part records it, :mod:`geoillum.io.safety`), the size and
    modification time of each input raster (DEM tiles, albedo), the DEM's shape, the horizon
    block lattice and the version.
    """
    from . import tiling

    files = [[str(p), p.stat().st_size, p.stat().st_mtime_ns] if p.exists() else [str(p), 0, 0]
             for what, p in safety.input_files(cfg) if what != "the config file"]
    lattice = [tiling.HORIZON_BLOCK_CELLS, tiling.HORIZON_BLOCK_HALOS, tiling.HORIZON_BLOCK_ROUND,
               tiling.HORIZON_HALO_MARGIN_CELLS]
    settings = cfg.model.model_dump(mode="json", exclude=NOT_FINGERPRINTED)
    blob = json.dumps({"config": safety.config_identity(cfg), "settings": settings, "scene": scene.nested(),
                       "horizon_lattice": lattice, "inputs": files, "shape": list(dem.shape),
                       "version": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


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


def output_targets(cfg, js: JobStart) -> list:
    """Every path this run writes (:mod:`geoillum.io.safety`): the stack or its per-timestep
    files, the exports, each GeoTIFF and preview PNG."""
    from ..io.exr import file_token_for_part

    out, plan = cfg.output, js.plan
    stamps = [part_name_for_time(jd_to_iso(tp.jd)) for tp in plan.timesteps]
    tokens = ["terrain"] + [file_token_for_part(n) for n in stamps]
    if out.summary.enabled and stamps:
        tokens.append("summary")
    pngs = []
    if out.previews.enabled:
        want = set(range(len(stamps))) if out.previews.times in (None, "all") else nearest_steps(out.previews.times, plan)
        pngs = [f"{plan.timesteps[i].time_utc.replace(':', '-')}.png" for i in sorted(want)]
        if out.previews.contact_sheet and len(pngs) > 1:
            pngs.append("contact_sheet.png")
    targets = safety.run_targets(cfg, tuple(tokens), tuple(pngs))
    if out.geotiff:
        stem = pathlib.Path(out.path).stem
        layers = list(dict.fromkeys(_layers(out, plan) + ["total.lux"]))
        targets += safety.geotiff_targets(out.geotiff, [f"{stem}_{layer}_{file_token_for_part(n)}.tif"
                                                        for n in stamps for layer in layers])
    return targets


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
                   layers=tuple(_layers(out, plan)))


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
    bound = 4 * js.georef.width * js.georef.height * max(1, len(_layers(out, js.plan)))  # float32 channels
    return run_space_error(exc, cache=cache, part_paths=parts, n_timesteps=len(js.plan.timesteps), n_done=n_done,
                           stack=out.layout == "multipart", exports=exports, out_path=js.out_path, part_bound=bound)


def _run_started(cfg, js: JobStart, summary: RunSummary, stages: Stages, t0: float, *, backend, progress, stream):
    """The body of :func:`run_job` once the job is started (and its outputs locked)."""
    from ..io.exr import ExrStackWriter, NightSummary
    from ..io.tiles import TiledStackWriter

    scene = cfg.scene
    dem, geom, plan, eph, jd = js.dem, js.geom, js.plan, js.eph, js.jd
    out = cfg.output
    k_norm, georef, fp, out_path, common, tiles = js.k_norm, js.georef, js.fp, js.out_path, js.common, js.tiles
    if tiles is not None and backend is not None:
        raise InputError("output.tiles: a backend run writes no tiles; use geoillum.distributed.run_distributed")
    if not out.overwrite and (tiles.up_to_date() if tiles is not None else _up_to_date(out_path, out, fp, plan, output_targets(cfg, js))):
        summary.up_to_date = True
        summary.outputs.append(str(out_path if tiles is None else tiles.manifest_path))
        summary.wall_s = time.perf_counter() - t0
        return summary
    cache = js.cache
    if backend is None:
        terrain = prepare_terrain(dem, scene, stages, geometry=geom, k_norm=k_norm)
    else:
        terrain = backend.prepare(cfg, dem, geom, plan, eph, stages, k_norm=k_norm, cache=cache, summary=summary)
    layers = _layers(out, plan)
    c = as_pipeline(scene).atmosphere.extinction_coefficient()
    # with tiles the night summary is each tile's own, made when the tile is finished
    night = NightSummary(out.summary.thresholds_lux) if out.summary.enabled and tiles is None else None
    hours = durations_h(jd)
    owner = {k: common[k] for k in (safety.OWNER_ATTR, "geoillum:fingerprint")}
    previews = Previews(cfg, terrain, dem, plan, owner=owner) if out.previews.enabled else None
    if tiles is not None:
        writer = TiledStackWriter(tiles, overwrite=out.overwrite)
    else:
        writer = ExrStackWriter(out_path, georef=georef, layout=out.layout.replace("_", "-"),
                                pixel_type=out.pixel_type, compression=out.compression, attributes=common,
                                cache_dir=cache)
    gis = GisExports(cfg, georef, terrain, common)  # last: its NetCDF temp is removed by the except below
    try:
        if not writer.has_part("terrain"):
            tchan = {"elevation": terrain.elevation_m, "slope_deg": terrain.slope_deg, "aspect_deg": terrain.aspect_deg}
            if terrain.sky_view is not None and "sky_view" in layers:
                tchan["sky_view"] = terrain.sky_view
            with stages("write"):
                if tiles is None:  # tiles fit the pixel type per tile
                    writer.pixel_type = pixel_types(out.pixel_type, tchan)
                writer.add_terrain(tchan)
        if backend is not None:
            backend.submit([tp for tp in plan.timesteps if not writer.has_part(part_name_for_time(jd_to_iso(tp.jd)))])
        bar = Progress(len(plan.timesteps), stream, enabled=progress)
        for tp in plan.timesteps:
            name = part_name_for_time(jd_to_iso(tp.jd))
            if writer.has_part(name):
                summary.resumed.append(tp.time_utc)
                channels = None
                if night is not None or gis.active or previews is not None:
                    channels = read_back(writer.part_path(name))
            else:
                if backend is None:
                    channels, skipped = light_timestep(terrain, scene, eph.at(tp.index), tp, stages,
                                                       extinction_coefficient=c)
                else:
                    channels, skipped = backend.timestep(tp, stages)
                for st, why in list(tp.skipped) + list(skipped):
                    summary.skipped.append((tp.time_utc, st, why))
                channels = complete_channels(channels, plan, tp, terrain.shape, layers)
                attrs = part_attrs(tp, list(tp.skipped) + list(skipped))
                with stages("write"):
                    if tiles is None:
                        writer.pixel_type = pixel_types(out.pixel_type, channels)
                    writer.add_timestep(name, channels, attrs)
                summary.computed.append(tp.time_utc)
            if night is not None:
                with stages("summary"):
                    night.add(channels["total.lux"], float(hours[tp.index]))
            gis.append(name, channels, tp)
            if previews is not None:
                with stages("previews"):
                    previews.add(tp, channels)
            bar.step(tp.time_utc)
        bar.done()
        if night is not None and len(plan.timesteps):
            with stages("write"):
                writer.pixel_type = pixel_types(out.pixel_type, night.channels())
                writer.add_summary(night)
        with stages("write.assemble"):
            if tiles is not None:
                writer.close(version=__version__, stack_path=out_path)
                summary.tiles = {"tiles": len(writer.all), "reused": writer.reused, "folder": tiles.folder}
            else:
                writer.close()
    except BaseException:
        gis.abort()  # finished timestep parts stay in the cache: a rerun resumes from them
        raise
    if tiles is not None:
        summary.outputs.append(str(tiles.manifest_path))
    else:
        summary.outputs.append(str(out_path) if out.layout == "multipart" else str(out_path.parent))
    summary.outputs += gis.close()
    if previews is not None:
        with stages("previews"):
            summary.outputs += previews.close()
    summary.wall_s = time.perf_counter() - t0
    return summary


def _up_to_date(out_path, out, fp, plan, targets=()) -> bool:
    """True when a finished multipart stack of this very run is already in place, with every
    other output the run writes (``targets``, :func:`output_targets`): each NetCDF / Zarr
    store, GeoTIFF and preview PNG.  A folder alone is not enough (the run's safety check
    creates the output folders before this is asked)."""
    from ..io.exr import part_name_for_time, read_exr_headers
    from ..io.exr_header import incomplete

    if out.layout != "multipart" or not out_path.is_file():
        return False
    if not all(t.path.exists() for t in targets if t.kind != "folder"):
        return False
    try:
        headers = read_exr_headers(out_path)
        if incomplete(out_path) is not None:
            return False  # cut short (a copy that stopped): recompute and replace it atomically
    except InputError:
        return False  # a foreign or broken file: recompute and replace it atomically
    names = [h.get("name") for h in headers]  # a multi-part EXR names every part (OpenEXR's rule)
    want = ["terrain"] + [part_name_for_time(t.time_utc) for t in plan.timesteps]
    if out.summary.enabled and plan.timesteps:
        want.append("summary")
    return names == want and all(h.get("geoillum:fingerprint") == fp for h in headers)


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


def _layers(out, plan: RunPlan):
    """The layers written: the config's (resolved, never empty) that the plan's channels hold."""
    return [c for c in out.layers if c in plan.channels or c == "sky_view"]


def complete_channels(channels, plan, tp, shape, layers):
    """Constant planes for sources skipped at this timestep, so every part has the same channels.

    Below the horizon (or exactly 0) the light is 0; a channel whose stages were skipped as
    negligible (:attr:`TimestepPlan.negligible`: starlight under the day sky) was not computed
    and is NaN — 0 lx would claim no starlight.  ``total.lux`` is computed either way (the
    skipped term cannot change it).  The header's ``geoillum:skipped`` says which and why.
    """
    negligible = tp.negligible
    pipeline = plan.pipeline or as_pipeline(plan.scene)
    full = {}
    for ch in plan.channels:
        if ch in channels:
            full[ch] = channels[ch]
        else:
            stages = pipeline.channel_parts(ch)
            full[ch] = np.full(shape, np.nan if negligible & set(stages) else 0.0, dtype=np.float32)
    return {k: v for k, v in full.items() if k in layers or k == "total.lux"}


def part_attrs(tp, skipped):
    c = tp.centre
    return {
        "geoillum:julian_date": float(tp.jd),
        "geoillum:sun_altitude_deg": c["sun_altitude_deg"], "geoillum:sun_azimuth_deg": c["sun_azimuth_deg"],
        "geoillum:moon_altitude_deg": c["moon_altitude_deg"], "geoillum:moon_azimuth_deg": c["moon_azimuth_deg"],
        "geoillum:moon_fraction": c["moon_fraction"], "geoillum:moon_phase_angle_deg": c["moon_phase_angle_deg"],
        "geoillum:sources": ",".join(tp.sources + tp.diffuse),
        "geoillum:skipped": json.dumps({s: r for s, r in skipped}),
    }


