"""Worker side of a distributed run: the tasks and what they read (issue 7).

Every task returns ``(path, reused, seconds, info)``: the file it wrote (or found), whether
it found its work already done (resume), its stage seconds, and a small dict for the client.
Tasks never return pixels: they read the DEM and the geometry from the ``.npy`` files the
client staged (memory-mapped: each reads only its window) and write their pixels to files.
"""
from __future__ import annotations

import json
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from ..pipeline import tiling
from ..pipeline import as_pipeline
from ..errors import OutputError
from ..io.space import write_error

__all__ = ["Spec", "terrain_task", "light_task", "terrain_tile_task", "light_tile_task", "finish_tile_task"]


@dataclass
class Spec:
    """Everything a task needs, shipped once to every worker (no per-cell data)."""

    folder: str
    shape: tuple
    geographic: bool
    scene: object
    x_sign: float
    y_sign: float
    centre_lat_deg: float
    centre_lon_deg: float
    dy_m: float
    convergence_scalar: float | None  #: None: per-cell convergence from conv.npy
    dx_rows_m: object  #: per-row east-west spacing of the whole grid (float or (ny,)) [m]
    k_norm_scalar: float | None  #: None: per-cell albedo from k_norm.npy
    horizons: bool
    sky_view: bool
    block: int  #: horizon block side [cells]
    extinction: float
    kill_once: object = None  #: test hook (marker file, chunk name): that chunk's worker dies once


def _mm(spec, name):
    return np.load(os.path.join(spec.folder, f"{name}.npy"), mmap_mode="r")


def save_npz(path, arrays):
    """Write ``arrays`` to ``path`` atomically (temp file in the same folder, then rename).

    Not fsync'ed: these are run-cache files, and a killed process leaves either the whole file
    or none; a file left unreadable by a crash of the machine fails :func:`_readable` (no
    ``__done__``) and its task runs again.
    """
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException as exc:
        err = write_error(path, "run-cache file", exc) if isinstance(exc, OSError) else exc
        tmp.unlink(missing_ok=True)
        if err is exc:
            raise
        raise err from exc


def _readable(path):
    try:
        with np.load(path) as z:
            return "__done__" in z.files
    except (OSError, ValueError, EOFError):
        return False


def _chunk_geometry(spec, w: tiling.Window):
    """lat, lon, dx, dy, convergence of a window, sliced from the global geometry (exact)."""
    if spec.geographic:
        lat, lon = _mm(spec, "lat_row")[w.r0:w.r1], _mm(spec, "lon_col")[w.c0:w.c1]
        dx = np.array(_mm(spec, "dx")[w.r0:w.r1]).reshape(-1, 1)
        dy = np.array(_mm(spec, "dy")[w.r0:w.r1]).reshape(-1, 1)
        return np.array(lat)[:, None], np.array(lon)[None, :], dx, dy, 0.0
    sl = w.slices
    return tuple(np.array(_mm(spec, k)[sl]) for k in ("lat", "lon", "dx", "dy")) + (np.array(_mm(spec, "conv")[sl]),)


def _kill_hook(spec, ch):
    """Test hook: the worker running this chunk's first light task dies (once per marker file)."""
    if spec.kill_once is not None and ch.name == spec.kill_once[1] and not os.path.exists(spec.kill_once[0]):
        pathlib.Path(spec.kill_once[0]).write_text(str(os.getpid()))
        os._exit(1)


# ------------------------------------------------------------------------------ terrain
def terrain_task(spec: Spec, ch: tiling.Chunk):
    """Normals, slope, aspect, horizons and sky view of one chunk → ``terrain_<chunk>.npz``."""
    from ..pipeline.engine import Stages
    from ..terrain.normals import normals_array

    path = os.path.join(spec.folder, f"terrain_{ch.name}.npz")
    if _readable(path):
        return path, True, {}, {}
    stages = Stages()
    z_all = _mm(spec, "dem")
    rd = ch.read
    with stages("terrain.normals"):
        _, _, dx, dy, conv = _chunk_geometry(spec, rd)
        outs = normals_array(np.array(z_all[rd.slices]), dx, dy, conv, x_sign=spec.x_sign, y_sign=spec.y_sign,
                             method=as_pipeline(spec.scene).terrain.normals_method)
    inner = ch.core.within(rd)
    arrays = {k: np.ascontiguousarray(np.asarray(v, dtype=np.float32)[inner])
              for k, v in zip(("normal_east", "normal_north", "normal_up", "slope_deg", "aspect_deg"), outs)}
    if spec.horizons:
        from ..terrain import shadows as sh

        with stages("terrain.horizons"):
            hz = tiling.horizon_angles_blocked(lambda w: np.asarray(z_all[w.slices], dtype=np.float32), spec.shape,
                                               ch.core, dx_rows_m=spec.dx_rows_m, dy_m=spec.dy_m,
                                               n_sectors=as_pipeline(spec.scene).terrain.sectors,
                                               max_distance_m=as_pipeline(spec.scene).terrain.max_distance_m,
                                               block=spec.block)
        arrays["horizons"] = hz
        if spec.sky_view:
            with stages("terrain.sky_view"):
                arrays["sky_view"] = sh.sky_view_factor(hz, slope_deg=arrays["slope_deg"],
                                                        aspect_deg=arrays["aspect_deg"])
    arrays["__done__"] = np.ones(1)
    with stages("write.chunk"):
        save_npz(path, arrays)
    _chunk_terrain(spec, ch, path, arrays)  # this worker's next light task of the chunk need not read it
    return path, False, dict(stages.seconds), {}


#: this worker's last prepared chunk terrain: the light tasks of a chunk often follow each other
_LAST_TERRAIN: dict = {}


def _chunk_terrain(spec: Spec, ch: tiling.Chunk, terrain_path, arrays=None):
    """The :class:`~geoillum.pipeline.engine.PreparedTerrain` of a chunk's core, whole-DEM scalars included.

    ``arrays``: the terrain file's arrays when the caller has them (else read from the file)."""
    from ..pipeline.engine import PreparedTerrain

    st = os.stat(terrain_path)
    key = (ch.name, str(terrain_path), st.st_mtime_ns, st.st_size)  # a rewritten file is read again
    if key in _LAST_TERRAIN:
        return _LAST_TERRAIN[key]
    w = ch.core
    elev = np.asarray(_mm(spec, "dem")[w.slices], dtype=np.float32)
    lat, lon, dx, _, conv = _chunk_geometry(spec, w)
    if arrays is not None:
        arr = dict(arrays)
    else:
        with np.load(terrain_path) as t:
            arr = {k: t[k] for k in t.files}
    conv = spec.convergence_scalar if spec.convergence_scalar is not None else conv
    dx_rows = spec.dx_rows_m if np.ndim(spec.dx_rows_m) == 0 else np.asarray(spec.dx_rows_m)[w.r0:w.r1]
    k_norm = spec.k_norm_scalar if spec.k_norm_scalar is not None else np.array(_mm(spec, "k_norm")[w.slices])
    t = PreparedTerrain(
        elevation_m=elev, valid=np.isfinite(elev), lat_deg=lat, lon_deg=lon,
        normal=(arr["normal_east"], arr["normal_north"], arr["normal_up"]),
        slope_deg=arr["slope_deg"], aspect_deg=arr["aspect_deg"],
        centre_lat_deg=spec.centre_lat_deg, centre_lon_deg=spec.centre_lon_deg, convergence_deg=conv,
        dx_m=dx_rows if as_pipeline(spec.scene).terrain.shadows else dx, dy_m=spec.dy_m, k_norm=k_norm,
        horizons=arr.get("horizons"), sky_view=arr.get("sky_view"))
    _LAST_TERRAIN.clear()  # memory: one chunk's terrain per worker
    _LAST_TERRAIN[key] = t
    return t


def _lit(spec: Spec, plan, eph, ch: tiling.Chunk, indices, terrain_result, stages):
    """``(index, timestep, terrain, channels, skipped)`` for each timestep index: the chunk lit."""
    from ..pipeline.engine import light_timestep

    terrain = _chunk_terrain(spec, ch, terrain_result[0])
    for i in indices:
        tp = plan.timesteps[i]
        channels, skipped = light_timestep(terrain, spec.scene, eph.at(tp.index), tp, stages,
                                           extinction_coefficient=spec.extinction)
        yield i, tp, terrain, channels, skipped


# ------------------------------------------------------------------------------ single stack
def light_task(spec: Spec, plan, eph, ch: tiling.Chunk, indices, terrain_result):
    """Light one chunk at the timesteps ``indices`` → ``light_<chunk>_<first>.npz`` (single-stack mode)."""
    from ..pipeline.engine import Stages

    path = os.path.join(spec.folder, f"light_{ch.name}_t{indices[0]:06d}.npz")
    if _readable(path):
        return path, True, {}, {}
    _kill_hook(spec, ch)
    stages = Stages()
    arrays = {}
    for i, tp, terrain, channels, skipped in _lit(spec, plan, eph, ch, indices, terrain_result, stages):
        for k, v in channels.items():
            arrays[f"{i}|{k}"] = np.ascontiguousarray(v, dtype=np.float32)
        arrays[f"{i}|__skipped__"] = np.array(json.dumps(list(skipped)))
    arrays["__done__"] = np.ones(1)
    with stages("write.chunk"):
        save_npz(path, arrays)
    return path, False, dict(stages.seconds), {}


# ------------------------------------------------------------------------------ tiles
def terrain_tile_task(spec: Spec, ch: tiling.Chunk, tiles):
    """:func:`terrain_task`, then the ``terrain`` part of the chunk's tile (output.tiles)."""
    from ..pipeline.engine import Stages
    from ..io.part_names import TERRAIN_PART

    path, reused, seconds, info = terrain_task(spec, ch)
    stack = tiles.stack(ch.core.r0, ch.core.r1, ch.core.c0, ch.core.c1)
    if stack.has_part(TERRAIN_PART):
        return path, reused, seconds, info
    stages = Stages()
    with np.load(path) as t:
        tchan = {"elevation": np.asarray(_mm(spec, "dem")[ch.core.slices], dtype=np.float32),
                 "slope_deg": t["slope_deg"], "aspect_deg": t["aspect_deg"]}
        if "sky_view" in t.files and "sky_view" in tiles.layers:
            tchan["sky_view"] = t["sky_view"]
    with stages("write.tile"):
        stack.write("terrain", TERRAIN_PART, tchan)
    for k, v in stages.seconds.items():
        seconds[k] = seconds.get(k, 0.0) + v
    return path, False, seconds, info


def light_tile_task(spec: Spec, plan, eph, ch: tiling.Chunk, indices, terrain_result, tiles):
    """Light one chunk at the timesteps ``indices``; write each as a part of the chunk's tile.

    ``info``: ``{"computed": [timestep index...], "skipped": {index: [(stage, why)...]}}``.
    """
    from ..pipeline.engine import Stages
    from ..io.part_names import part_name_for_time
    from ..pipeline.job import complete_channels, part_attrs
    from ..astro.timescale import jd_to_iso

    stack = tiles.stack(ch.core.r0, ch.core.r1, ch.core.c0, ch.core.c1)
    names = {i: part_name_for_time(jd_to_iso(plan.timesteps[i].jd)) for i in indices}
    todo = [i for i in indices if not stack.has_part(names[i])]
    if not todo:
        return str(stack.cache), True, {}, {"computed": [], "skipped": {}}
    _kill_hook(spec, ch)
    stages = Stages()
    skipped_by = {}
    for i, tp, terrain, channels, skipped in _lit(spec, plan, eph, ch, todo, terrain_result, stages):
        channels = complete_channels(channels, plan, tp, terrain.shape, list(tiles.layers))
        with stages("write.tile"):
            stack.write("timestep", names[i], channels, part_attrs(tp, list(tp.skipped) + list(skipped)))
        skipped_by[i] = list(skipped)
    return str(stack.cache), False, dict(stages.seconds), {"computed": todo, "skipped": skipped_by}


def finish_tile_task(tiles, window, light_results):
    """Night summary and assembly of one tile, once every light task of its chunk is done."""
    from ..pipeline.engine import Stages

    del light_results  # a dependency only: this task runs after them
    stack = tiles.stack(*window)
    if stack.finished():
        return str(stack.path), True, {}, {}
    stages = Stages()
    with stages("write.tile_assemble"):
        try:
            stack.finish()
        except OutputError:
            if stack.finished():  # a duplicate of this task (a lost worker's) finished it meanwhile
                return str(stack.path), True, {}, {}
            raise
    return str(stack.path), False, dict(stages.seconds), {}
