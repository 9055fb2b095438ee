"""The batch job on dask.distributed (issue 7): tiled mosaics, one task per (chunk, timestep batch).

``geoillum run CONFIG --scheduler local:N`` starts a :class:`distributed.LocalCluster` of N
single-threaded worker processes, each warmed up while it starts (:mod:`.warm`);
``--scheduler tcp://HOST:PORT`` uses a running cluster.  The config is the same as for an
in-process run, and so are the pixels, bit for bit.

How a run goes
--------------
1. The client does what :func:`geoillum.pipeline.job.run_job` does before any cell is lit
   (:func:`geoillum.pipeline.job.start_job`): it reads the DEM, computes the global cell geometry,
   resolves the times, evaluates the ephemeris once per timestep and makes the stage plan
   **once** for the whole DEM (so every chunk skips exactly what the whole-DEM run skips).
   It saves the DEM and the geometry as ``.npy`` files in the run cache (workers memory-map
   them and read only their window) and scatters the plan and the ephemeris (tiny) to every
   worker (:func:`.backend.stage_inputs`).
2. One *terrain* task per chunk: normals from the chunk read with a 1-cell halo (clipped at
   the DEM edge, where the in-process edge rule applies unchanged), horizons and sky view on
   the global block lattice of :mod:`geoillum.pipeline.tiling` (the in-process run uses the same
   lattice), every whole-DEM quantity (tile centre, mean ``dy``, convergence, per-row
   ``dx``) taken from the global grid, never from the chunk.
3. One *light* task per (chunk, batch of timesteps): :func:`geoillum.pipeline.engine.light_timestep`
   on the chunk for each planned timestep of the batch.
4. The outputs, in one of two modes:

   * **one stack** (default, :class:`.backend.DaskBackend`): every task writes its pixels
     atomically to its own ``.npz`` in ``<output cache>/tiles-c<chunk>-b<block>/``; the client
     assembles one timestep at a time (memory: one full-size part) and hands it to
     :func:`geoillum.pipeline.job.run_job`'s own writer loop: same EXR parts, attributes, night
     summary, GIS exports and previews as an in-process run.
   * **one stack per tile** (``output.tiles``, :mod:`.tiles`): the chunks are the tiles; each
     task writes its parts straight into its tile's hidden part folder, a *finish* task per
     tile makes the tile's night summary and assembles the tile
     (:class:`geoillum.io.tiles.TileStack`), and the client writes only ``manifest.json``:
     it touches no pixel of any timestep, so it does not compete with the workers.

5. A task whose file (or part) exists is not recomputed, so a killed worker or a killed
   client loses at most the tasks in flight; a finished tile is not touched again.  Dask
   retries failed tasks (``retries``) and reschedules the tasks of a lost worker on the others.

Not distributed yet (refused with an error naming the option): ``terrain.shadow_method:
sweep`` and ``directions: coarse_grid``; both evaluate something per array (a mean
direction, a coarse lattice) that would have to come from the whole DEM.

Modules: :mod:`.scheduler` (``local:N`` / ``tcp://``), :mod:`.warm` (worker warm-up preload),
:mod:`.tasks` (worker side), :mod:`.backend` (staging, task bookkeeping, single-stack mode),
:mod:`.tiles` (tiled mode).
"""
from __future__ import annotations

import shutil

from ..io.atomic import remove_temps
from ..pipeline.job import RunSummary, run_job
from .backend import BATCH_TIMESTEPS, RETRIES, DaskBackend, TaskRunner, stage_inputs
from .scheduler import WARM_PRELOAD, connect, local_cluster
from .tiles import TileRun, run_tiles

__all__ = ["run_distributed", "connect", "local_cluster", "DaskBackend", "TileRun", "TaskRunner", "stage_inputs",
           "run_tiles", "BATCH_TIMESTEPS", "RETRIES", "WARM_PRELOAD"]


def run_distributed(cfg, *, scheduler, progress: bool = True, stream=None, dry_run: bool = False,
                    chunk: int | None = None, batch: int | None = None, retries: int = RETRIES,
                    _kill_once=None) -> RunSummary:
    """Run a loaded config on dask.distributed; same outputs as :func:`geoillum.pipeline.job.run_job`.

    Parameters
    ----------
    cfg : RunConfig — from :func:`geoillum.config.load_config`.
    scheduler : str or distributed.Client — ``local:N``, ``tcp://HOST:PORT`` or a client.
    chunk : int — chunk side [cells]; default: the horizon block side
        (:func:`geoillum.pipeline.tiling.horizon_block_cells`), one chunk per block.  With
        ``output.tiles`` the chunks are the tiles (``output.tiles.side_cells``).
    batch : int — timesteps per task; default :data:`BATCH_TIMESTEPS`.
    retries : int — retries of a task that raised.
    dry_run : bool — plan only (no cluster is started), as ``run_job(dry_run=True)``.

    Returns
    -------
    RunSummary — as ``run_job``'s, plus ``tasks``: counts of computed / reused tasks
    (and tiles, with ``output.tiles``).
    """
    if dry_run:
        return run_job(cfg, dry_run=True, progress=progress, stream=stream)
    client, owned = connect(scheduler)
    folders = []  # where the workers write: swept of temp files once our own cluster is closed
    try:
        if cfg.output.tiles.enabled:
            return run_tiles(cfg, client, chunk=chunk, batch=batch, retries=retries, progress=progress,
                             stream=stream, kill_once=_kill_once, folders=folders)
        backend = DaskBackend(client, chunk=chunk, batch=batch, retries=retries, kill_once=_kill_once,
                              folders=folders)
        summary = run_job(cfg, progress=progress, stream=stream, backend=backend)
        if backend.folder is None:  # the stack was up to date: nothing was submitted
            summary.tasks = {"chunks": 0, "terrain_computed": 0, "terrain_reused": 0, "light_computed": 0,
                             "light_reused": 0}
            return summary
        summary.tasks = backend.report()
        # finished: the chunk files are no longer needed (the multipart writer removes its
        # cache folder itself; the per-timestep layout keeps it, so remove ours)
        shutil.rmtree(backend.folder, ignore_errors=True)
        try:
            backend.folder.parent.rmdir()
        except OSError:
            pass
        return summary
    finally:
        if owned:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
            # a worker killed mid-write (Ctrl-C or SIGTERM sent to the whole process group, a
            # worker lost) runs no cleanup: no process writes there now, so remove its temp files
            for f in folders:
                remove_temps(f)
