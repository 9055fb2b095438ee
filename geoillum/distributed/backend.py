"""Client side of a distributed run: staging the inputs, tracking tasks, the single-stack backend."""
from __future__ import annotations

import json
import pathlib
import uuid
from dataclasses import dataclass

import numpy as np

from ..pipeline import tiling
from ..pipeline import as_pipeline
from ..errors import GeoillumError, InputError
from ..pipeline.job import row_dx_m, horizon_block
from . import tasks

#: timesteps per light task
BATCH_TIMESTEPS = 4
#: times dask retries a task that raised (a lost worker is rescheduled on its own)
RETRIES = 3

__all__ = ["DaskBackend", "TaskRunner", "stage_inputs", "BATCH_TIMESTEPS", "RETRIES"]


def _save_npy(folder, name, a):
    p = pathlib.Path(folder) / f"{name}.npy"
    tmp = p.with_name(f".{p.name}.tmp")
    with open(tmp, "wb") as f:
        np.save(f, np.ascontiguousarray(a))
    tmp.replace(p)


def refuse_unsupported(scene):
    pipeline = as_pipeline(scene)
    if pipeline.terrain.shadow_method == "sweep":
        raise InputError("scene.terrain.shadow_method: 'sweep' does not run on a scheduler yet; "
                         "use 'sectors' (the default) or run without --scheduler")
    if pipeline.directions.mode == "coarse_grid":
        raise InputError("scene.directions: 'coarse_grid' does not run on a scheduler yet; "
                         "use 'per_cell' or 'per_tile', or run without --scheduler")


def stage_inputs(cfg, dem, geom, stages, *, k_norm, cache, chunk, kill_once=None):
    """Save the DEM and the geometry as ``.npy`` in the run cache; the :class:`~tasks.Spec` and chunks.

    Returns ``(spec, chunks, folder)``; ``chunk`` is the chunk side [cells] (None: the
    horizon block side, one chunk per block).
    """
    scene = cfg.scene
    pipeline = as_pipeline(scene)
    refuse_unsupported(scene)
    if cfg.output.summary.enabled and cfg.output.summary.events:
        raise InputError("output.summary.events: the event layers are not computed on a scheduler yet; "
                         "run without --scheduler, or set events: false")
    ny, nx = dem.shape
    dx_rows = row_dx_m(np.asarray(geom["dx_m"].values, dtype=np.float64), ny)
    dy_mean = float(np.mean(np.asarray(geom["dy_m"].values, dtype=np.float64)))
    block = horizon_block(scene, geom, ny)
    chunk = int(chunk or block)
    folder = pathlib.Path(cache) / f"tiles-c{chunk}-b{block}"
    folder.mkdir(parents=True, exist_ok=True)
    geographic = bool(int(geom.attrs.get("geographic", 0)))
    with stages("distributed.stage_inputs"):
        if not (folder / "dem.npy").is_file():
            _save_npy(folder, "dem", np.asarray(dem.values))
        dx = np.asarray(geom["dx_m"].values, dtype=np.float64)
        dy = np.asarray(geom["dy_m"].values, dtype=np.float64)
        conv = np.asarray(geom["convergence_deg"].values)
        if geographic:
            named = {"lat_row": np.asarray(geom["lat_deg"].values)[:, 0],
                     "lon_col": np.asarray(geom["lon_deg"].values)[0, :], "dx": dx, "dy": dy}
        else:
            named = {"lat": geom["lat_deg"].values, "lon": geom["lon_deg"].values, "dx": dx, "dy": dy, "conv": conv}
        if not np.isscalar(k_norm) and np.ndim(k_norm) > 0:
            named["k_norm"] = k_norm
        for k, v in named.items():
            if not (folder / f"{k}.npy").is_file():
                _save_npy(folder, k, v)
    lat2 = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon2 = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    a, _, _, _, e, _ = dem.attrs["transform"]
    spec = tasks.Spec(folder=str(folder), shape=(ny, nx), geographic=geographic, scene=scene,
                      x_sign=float(np.sign(a)), y_sign=float(np.sign(e)),
                      centre_lat_deg=float(lat2[ny // 2, nx // 2]), centre_lon_deg=float(lon2[ny // 2, nx // 2]),
                      dy_m=dy_mean, convergence_scalar=None if np.ptp(conv) > 1e-6 else float(conv.flat[0]),
                      dx_rows_m=dx_rows, k_norm_scalar=None if "k_norm" in named else float(k_norm),
                      horizons=pipeline.terrain.horizons, sky_view=pipeline.terrain.sky_view, block=block,
                      extinction=float(pipeline.atmosphere.extinction_coefficient()), kill_once=kill_once)
    return spec, tiling.chunk_grid((ny, nx), chunk, tiling.NORMALS_HALO_CELLS), folder


class TaskRunner:
    """Counts computed/reused tasks, sums their stage seconds, names the failed ones."""

    def __init__(self, client, *, retries=RETRIES):
        self.client = client
        self.retries = int(retries)
        self.counts = {"terrain": [0, 0], "light": [0, 0], "tile": [0, 0]}  # computed, reused
        self.terrain_f, self.futures = {}, {}
        self._counted = set()  # task keys already counted in the report and the stage table
        self.folder = None

    def result(self, kind, fut, name, batch=None):
        """``(path, info)`` of a finished task; a failed task raises an error naming every failed task."""
        try:
            path, reused, seconds, info = fut.result()
        except Exception as exc:  # noqa: BLE001 - reported with every failed task
            bad = self._failures()
            what = f"{kind} task of chunk {name}" + (f", timestep batch {batch}" if batch is not None else "")
            raise GeoillumError(
                f"{what} failed after {self.retries} retries ({type(exc).__name__}: {exc}); failed tasks: "
                f"{', '.join(bad) or what}. Finished tasks are kept in {str(self.folder)!r}: run the same "
                f"command again to resume") from exc
        if fut.key not in self._counted:
            self._counted.add(fut.key)
            self.counts[kind][1 if reused else 0] += 1
            for k, v in seconds.items():
                self.summary.stages.seconds[k] += v
                self.summary.stages.calls[k] += 1
        return path, info

    def _failures(self):
        futs = ([(n, f) for n, f in self.terrain_f.items()]
                + [(f"{n} batch {b}", f) for (b, n), f in self.futures.items()]
                + [(f"{n} (tile assembly)", f) for n, f in getattr(self, "finish_f", {}).items()])
        return [str(n) for n, f in futs if f.status == "error"]

    def scatter(self, stages, **objects):
        with stages("distributed.scatter"):
            return {k: self.client.scatter(v, broadcast=True, hash=False) for k, v in objects.items()}

    def report(self):
        return {"chunks": len(self.chunks), "chunk_cells": self.chunk,
                "terrain_computed": self.counts["terrain"][0], "terrain_reused": self.counts["terrain"][1],
                "light_computed": self.counts["light"][0], "light_reused": self.counts["light"][1],
                "folder": str(self.folder)}


@dataclass
class _FullTerrain:
    """What run_job's writer loop reads of the terrain: full-size planes and the tile centre."""

    elevation_m: np.ndarray
    slope_deg: np.ndarray
    aspect_deg: np.ndarray
    sky_view: np.ndarray | None
    centre_lat_deg: float
    centre_lon_deg: float

    @property
    def shape(self):
        return self.elevation_m.shape


class DaskBackend(TaskRunner):
    """The ``backend`` of :func:`geoillum.pipeline.job.run_job` that runs chunks on a dask cluster (one stack)."""

    def __init__(self, client, *, chunk=None, batch=None, retries=RETRIES, kill_once=None, folders=None):
        super().__init__(client, retries=retries)
        self.chunk_arg = chunk
        self.batch = int(batch or BATCH_TIMESTEPS)
        self.kill_once = kill_once
        self.folders = folders  #: a list that gets the folder the workers write in, or None

    # -- run_job hooks ---------------------------------------------------------------
    def prepare(self, cfg, dem, geom, plan, eph, stages, *, k_norm, cache, summary):
        self.summary, self.plan = summary, plan
        spec, self.chunks, self.folder = stage_inputs(cfg, dem, geom, stages, k_norm=k_norm, cache=cache,
                                                      chunk=self.chunk_arg, kill_once=self.kill_once)
        if self.folders is not None:
            self.folders.append(self.folder)
        self.chunk = int(self.chunk_arg or spec.block)
        ny, nx = dem.shape
        # unique per run: a resumed run finds its finished tasks by their files, never by key
        self.tag = f"{pathlib.Path(cache).name}-{self.folder.name}-{uuid.uuid4().hex[:8]}"
        sc = self.scatter(stages, spec=spec, plan=plan, eph=eph)
        self.spec_f, self.plan_f, self.eph_f = sc["spec"], sc["plan"], sc["eph"]
        self.terrain_f = {
            ch.name: self.client.submit(tasks.terrain_task, self.spec_f, ch, key=f"terrain-{self.tag}-{ch.name}",
                                        retries=self.retries, priority=100, pure=False)
            for ch in self.chunks}
        with stages("distributed.terrain"):
            full = {k: np.empty((ny, nx), np.float32) for k in ("slope_deg", "aspect_deg")}
            if as_pipeline(cfg.scene).terrain.sky_view:
                full["sky_view"] = np.empty((ny, nx), np.float32)
            for ch in self.chunks:
                path, _ = self.result("terrain", self.terrain_f[ch.name], ch.name)
                with np.load(path) as t:
                    for k, v in full.items():
                        v[ch.core.slices] = t[k]
        return _FullTerrain(elevation_m=np.asarray(dem.values, dtype=np.float32), slope_deg=full["slope_deg"],
                            aspect_deg=full["aspect_deg"], sky_view=full.get("sky_view"),
                            centre_lat_deg=spec.centre_lat_deg, centre_lon_deg=spec.centre_lon_deg)

    def submit(self, timesteps):
        """Submit the light tasks of every batch holding a timestep still to write."""
        batches = sorted({tp.index // self.batch for tp in timesteps})
        n = len(self.plan.timesteps)
        for b in batches:
            idx = list(range(b * self.batch, min((b + 1) * self.batch, n)))
            for ch in self.chunks:
                key = f"light-{self.tag}-{ch.name}-b{b:06d}"
                self.futures[(b, ch.name)] = self.client.submit(
                    tasks.light_task, self.spec_f, self.plan_f, self.eph_f, ch, idx, self.terrain_f[ch.name],
                    key=key, retries=self.retries, priority=-b, pure=False)

    def timestep(self, tp, stages):
        """Wait for the tasks of ``tp``'s batch; assemble its full-size channels (one timestep)."""
        b = tp.index // self.batch
        shape = self.chunks[-1].core.r1, self.chunks[-1].core.c1
        channels, skipped = {}, None
        with stages("distributed.wait"):
            paths = {ch.name: self.result("light", self.futures[(b, ch.name)], ch.name, batch=b)[0]
                     for ch in self.chunks}
        with stages("distributed.assemble"):
            for ch in self.chunks:
                with np.load(paths[ch.name]) as z:
                    pre = f"{tp.index}|"
                    for key in z.files:
                        if not key.startswith(pre):
                            continue
                        name = key[len(pre):]
                        if name == "__skipped__":
                            skipped = [tuple(s) for s in json.loads(str(z[key]))] if skipped is None else skipped
                            continue
                        if name not in channels:
                            channels[name] = np.empty(shape, np.float32)
                        channels[name][ch.core.slices] = z[key]
        if tp.index == min(tp.index // self.batch * self.batch + self.batch, len(self.plan.timesteps)) - 1:
            for ch in self.chunks:  # the batch is written: let dask forget its tasks
                self.futures.pop((b, ch.name), None)
        return channels, skipped or []

    def report(self):
        return {**super().report(), "batch_timesteps": self.batch}
