"""A distributed run with ``output.tiles``: the workers write the tiles, the client only plans.

Per tile (= chunk) three kinds of task: terrain (normals, horizons, sky view → the tile's
``terrain`` part), light (a batch of timesteps → one part each) and finish (the tile's night
summary from its stored ``total.lux``, then the tile's assembly, atomically).  The client reads
the DEM, plans, stages the inputs, submits, waits, and writes ``manifest.json``: no pixel of
any timestep passes through it.
"""
from __future__ import annotations

import shutil
import sys
import time
import uuid

from ..pipeline.engine import Stages
from ..errors import InputError
from ..pipeline.job import RunSummary, start_job
from ..io import safety
from ..pipeline.job_outputs import Progress
from . import tasks
from .backend import BATCH_TIMESTEPS, RETRIES, TaskRunner, stage_inputs

__all__ = ["run_tiles", "TileRun"]


def run_tiles(cfg, client, *, chunk=None, batch=None, retries=RETRIES, progress=True, stream=None,
              kill_once=None, folders=None) -> RunSummary:
    """Run a config with ``output.tiles`` on ``client``'s cluster; see the module docstring.

    ``folders``: a list that gets the folders the workers write in (the run cache, the tiles)."""
    stream = stream or sys.stderr
    t0 = time.perf_counter()
    stages = Stages()
    js = start_job(cfg, stages)
    js.lock = safety.RunLock(cfg).acquire()  # released by the finally below
    if folders is not None:
        folders += [js.cache, js.tiles.folder]
    try:
        return _run_tiles(cfg, client, js, stages, t0, chunk=chunk, batch=batch, retries=retries,
                          progress=progress, stream=stream, kill_once=kill_once)
    finally:
        js.release()


def _run_tiles(cfg, client, js, stages, t0, *, chunk, batch, retries, progress, stream, kill_once) -> RunSummary:
    from .. import __version__

    tiles = js.tiles
    summary = RunSummary(plan=js.plan, stages=stages, notes=list(js.notes))
    if chunk is not None and int(chunk) != tiles.side:
        raise InputError(f"chunk={chunk}: with output.tiles the chunks are the tiles ({tiles.side} cells); "
                         "set output.tiles.side_cells instead")
    run = TileRun(client, batch=batch, retries=retries, kill_once=kill_once)
    run.summary = summary
    if not cfg.output.overwrite and tiles.up_to_date():
        summary.up_to_date = True
        summary.outputs.append(str(tiles.manifest_path))
        summary.tasks = {"chunks": 0, "terrain_computed": 0, "terrain_reused": 0, "light_computed": 0,
                         "light_reused": 0, "tiles_computed": 0, "tiles_reused": len(tiles.windows)}
        summary.wall_s = time.perf_counter() - t0
        return summary
    run.go(cfg, js, stages, progress=progress, stream=stream)
    with stages("write.manifest"):
        summary.outputs.append(str(tiles.write_manifest(version=__version__, stack_path=js.out_path)))
    summary.tiles = {"tiles": len(run.chunks), "reused": run.tiles_reused, "folder": tiles.folder}
    summary.tasks = run.report()
    shutil.rmtree(run.folder, ignore_errors=True)  # the staged inputs and chunk terrain
    try:
        run.folder.parent.rmdir()
    except OSError:
        pass
    summary.wall_s = time.perf_counter() - t0
    return summary


class TileRun(TaskRunner):
    """Submits the tasks of every unfinished tile and collects what they report."""

    def __init__(self, client, *, batch=None, retries=RETRIES, kill_once=None):
        super().__init__(client, retries=retries)
        self.batch = int(batch or BATCH_TIMESTEPS)
        self.kill_once = kill_once
        self.finish_f = {}

    def go(self, cfg, js, stages, *, progress, stream):
        plan, tiles, summary = js.plan, js.tiles, self.summary
        spec, self.chunks, self.folder = stage_inputs(cfg, js.dem, js.geom, stages, k_norm=js.k_norm, cache=js.cache,
                                                      chunk=tiles.side, kill_once=self.kill_once)
        self.chunk = tiles.side
        windows = {ch.name: (ch.core.r0, ch.core.r1, ch.core.c0, ch.core.c1) for ch in self.chunks}
        pending = [ch for ch in self.chunks
                   if cfg.output.overwrite or not tiles.stack(*windows[ch.name]).finished()]
        self.tiles_reused = len(self.chunks) - len(pending)
        sc = self.scatter(stages, spec=spec, plan=plan, eph=js.eph, tiles=tiles)
        n = len(plan.timesteps)
        batches = [list(range(b, min(b + self.batch, n))) for b in range(0, n, self.batch)]
        tag = f"{js.cache.name}-{self.folder.name}-{uuid.uuid4().hex[:8]}"
        what = {}  # future key -> (kind, chunk name, batch)
        sub = self.client.submit
        for ch in pending:
            tf = sub(tasks.terrain_tile_task, sc["spec"], ch, sc["tiles"], key=f"terrain-{tag}-{ch.name}",
                     retries=self.retries, priority=100, pure=False)
            self.terrain_f[ch.name] = tf
            what[tf.key] = ("terrain", ch.name, None)
        by_name = {ch.name: ch for ch in pending}

        def submit_light(ch, terrain_path):
            """A chunk's light tasks and its tile's finish task, once its terrain is on disk.

            The light tasks get the terrain file's path as a value, not the terrain task as a
            dependency, so dask hands each to whichever worker is free (no pinning to the
            worker that computed the terrain): the run ends with the workers evenly busy."""
            light = []
            for b, idx in enumerate(batches):  # chunk-major: tiles finish one after another
                f = sub(tasks.light_tile_task, sc["spec"], sc["plan"], sc["eph"], ch, idx, (terrain_path,),
                        sc["tiles"], key=f"light-{tag}-{ch.name}-b{b:06d}", retries=self.retries,
                        priority=-ch.index, pure=False)
                self.futures[(b, ch.name)] = f
                what[f.key] = ("light", ch.name, b)
                light.append(f)
            ff = sub(tasks.finish_tile_task, sc["tiles"], windows[ch.name], light, key=f"tile-{tag}-{ch.name}",
                     retries=self.retries, priority=50, pure=False)
            self.finish_f[ch.name] = ff
            what[ff.key] = ("tile", ch.name, None)
            return light + [ff]

        computed, skipped = set(), {}
        bar = Progress(len(pending), stream, enabled=progress)
        from distributed import as_completed

        running = as_completed(list(self.terrain_f.values()))
        try:
            with stages("distributed.wait"):
                for fut in running:
                    kind, name, b = what[fut.key]
                    path, info = self.result(kind, fut, name, batch=b)
                    if kind == "terrain":
                        running.update(submit_light(by_name[name], path))
                    elif kind == "light":
                        computed.update(info["computed"])
                        for i, sk in info["skipped"].items():
                            skipped.setdefault(int(i), sk)
                    self._done(kind, name)
                    if kind == "tile":
                        bar.step(name)
        except BaseException:
            # finished parts and tiles stay: a rerun resumes from them
            self.client.cancel(list(self.terrain_f.values()) + list(self.futures.values())
                               + list(self.finish_f.values()))
            raise
        bar.done()
        for tp in plan.timesteps:
            if tp.index in computed:
                summary.computed.append(tp.time_utc)
                for st, why in list(tp.skipped) + [tuple(s) for s in skipped.get(tp.index, [])]:
                    summary.skipped.append((tp.time_utc, st, why))
            else:
                summary.resumed.append(tp.time_utc)

    def _done(self, kind, name):
        """Called after each finished task (a test hook: a client killed mid-run)."""

    def report(self):
        return {**super().report(), "batch_timesteps": self.batch, "tiles_computed": self.counts["tile"][0],
                "tiles_reused": self.counts["tile"][1] + self.tiles_reused}
