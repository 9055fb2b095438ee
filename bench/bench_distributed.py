"""Benchmark of issue 7: a 4-tile mosaic with shadows on dask.distributed, 1 vs 2 workers; worker memory.

    .venv/bin/python bench/bench_distributed.py            # speed-up table + memory table
    .venv/bin/python bench/bench_distributed.py --quick    # smaller mosaic, fewer timesteps
    .venv/bin/python bench/bench_distributed.py --no-memory --side 600 --times 8 --repeats 2

The 4 tiles are cut from ../shared/dem/N46E008.tif into adjacent GeoTIFFs in a temp folder
(a real mosaic: ``dem:`` lists the 4 files).  Each line of the speed table is the best of
``--repeats`` runs of the same config; the 1-worker and 2-worker runs use the same config and
run side by side: both clusters are started once (warmed up while they start: that start is
the "cluster start" column, not part of the wall time) and their runs alternate.  Two output modes:
``output.tiles`` (each worker writes its tiles, the client only plans and writes the
manifest) and the single stack (the client assembles and writes every timestep).  The
in-process run is shown for reference; the stage table of the tiled runs shows where the
time goes (worker stages summed over tasks; ``client CPU`` is ``time.process_time`` of this
process, the dask scheduler thread included).  Peak memory is ``VmHWM`` (the peak
resident set) of each worker process, on a fresh cluster per line.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import resource
import shutil
import sys
import tempfile
import textwrap
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SRC = ROOT.parent / "shared" / "dem" / "N46E008.tif"


def cut_tiles(folder: pathlib.Path, side: int, r0=0, c0=0):
    """4 adjacent side×side GeoTIFF tiles (2×2) from N46E008, starting at (r0, c0)."""
    import rasterio
    from rasterio.windows import Window

    paths = []
    with rasterio.open(SRC) as src:
        for i in range(2):
            for j in range(2):
                win = Window(c0 + j * side, r0 + i * side, side, side)
                prof = {**src.profile, "height": side, "width": side, "transform": src.window_transform(win),
                        "driver": "GTiff", "tiled": False}
                prof.pop("blockxsize", None)
                prof.pop("blockysize", None)
                p = folder / f"tile_{i}{j}.tif"
                with rasterio.open(p, "w", **prof) as dst:
                    dst.write(src.read(1, window=win), 1)
                paths.append(p)
    return paths


def write_cfg(folder, tiles, n_times, out_name, *, sectors=32, max_km=20.0, tile_side=None):
    hours = np.linspace(4, 20, n_times)
    times = ", ".join(f"2026-06-21T{int(h):02d}:{int(round((h % 1) * 60)) % 60:02d}:00Z" for h in hours)
    p = folder / f"{out_name}.yaml"
    p.write_text(textwrap.dedent(f"""\
        dem: [{", ".join(str(t) for t in tiles)}]
        times: [{times}]
        scene:
          preset: undeger2009
          terrain: {{shadows: true, sectors: {sectors}, max_distance_km: {max_km}}}
        output:
          path: {folder / ("out_" + out_name) / (out_name + ".exr")}
        """) + (f"  tiles: {{side_cells: {tile_side}}}\n" if tile_side else ""))
    return p


def _peak_rss_mb():
    """This process's peak resident set [MiB]: VmHWM of its own address space.

    (``ru_maxrss`` is not used: Linux carries it over fork + exec, so a spawned worker would
    report its parent's peak.)"""
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _import_engine():
    import geoillum.distributed  # noqa: F401
    import geoillum.pipeline.engine  # noqa: F401
    import geoillum.terrain.shadows  # noqa: F401


def _cpu_s():
    """CPU seconds of this worker process so far (user + system)."""
    return time.process_time()


def _busy_s():
    """CPU seconds all processes of this machine have used (``/proc/stat``: user+nice+system+irq+softirq+steal)."""
    try:
        f = pathlib.Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return float("nan")
    v = [int(x) for x in f]
    return (v[0] + v[1] + v[2] + v[5] + v[6] + (v[7] if len(v) > 7 else 0)) / os.sysconf("SC_CLK_TCK")


def cluster(n, numba_threads=None):
    from distributed import Client

    from geoillum.distributed import local_cluster

    return Client(local_cluster(n, numba_threads=numba_threads))


def close(client):
    cl = client.cluster
    client.close()
    cl.close()


def _clean(cfg_path):
    from geoillum.config import load_config

    cfg = load_config(cfg_path)
    shutil.rmtree(pathlib.Path(cfg.output.path).parent, ignore_errors=True)
    return cfg


def run_once(cfg_path, client, chunk, batch):
    """One distributed run from scratch.

    Returns (wall [s], summary, client CPU [s], worker CPU [s] per worker, other load [cores]):
    the last is the CPU time every other process of the machine used during the run, per
    second of wall time (another job on a shared machine).
    """
    from geoillum import distributed

    cfg = _clean(cfg_path)
    w0 = client.run(_cpu_s)
    b0, c0, t0 = _busy_s(), time.process_time(), time.perf_counter()
    s = distributed.run_distributed(cfg, scheduler=client, chunk=chunk, batch=batch, progress=False)
    wall, cpu, busy = time.perf_counter() - t0, time.process_time() - c0, _busy_s() - b0
    w1 = client.run(_cpu_s)
    wcpu = {k: w1[k] - w0[k] for k in w1}
    return wall, s, cpu, wcpu, max(0.0, busy - cpu - sum(wcpu.values())) / wall


def run_inprocess(cfg_path):
    """(wall [s], other load [cores]) of an in-process run from scratch."""
    from geoillum.pipeline import job

    cfg = _clean(cfg_path)
    b0, c0, t0 = _busy_s(), time.process_time(), time.perf_counter()
    job.run_job(cfg, progress=False)
    wall = time.perf_counter() - t0
    return wall, max(0.0, _busy_s() - b0 - (time.process_time() - c0)) / wall


def speedup(tmp, side, n_times, batch, *, repeats=2, max_km=5.0, sectors=32, thread_modes=(1, None)):
    """The speed table: in-process, then 1 and 2 workers in both output modes, per thread mode."""
    from geoillum.pipeline import tiling

    tiling.HORIZON_BLOCK_CELLS, tiling.HORIZON_BLOCK_HALOS = side, 0  # 4 tiles = 4 chunks = 4 horizon blocks
    r0 = c0 = max(0, (1201 - 2 * side) // 2)
    tiles = cut_tiles(tmp, side, r0, c0)
    modes = {"tiles": write_cfg(tmp, tiles, n_times, "tiles", sectors=sectors, max_km=max_km, tile_side=side),
             "one stack": write_cfg(tmp, tiles, n_times, "stack", sectors=sectors, max_km=max_km)}
    cells = (2 * side) ** 2
    rows = []  # (run, mode, thread mode, threads per worker, wall, start, other load)
    for mode, cfg in modes.items():
        wall, other = min(run_inprocess(cfg) for _ in range(repeats))
        rows.append(("in-process", mode, "in", os.cpu_count(), wall, None, other))
    profiles = {}
    for threads in thread_modes:
        # both clusters up at once (an idle worker costs nothing) and their runs interleaved,
        # 1 worker then 2 workers, so that a busy spell of a shared machine hits both alike
        clients, starts = {}, {}
        try:
            for n in (1, 2):
                t0 = time.perf_counter()
                clients[n] = cluster(n, threads)
                starts[n] = time.perf_counter() - t0
            best = {}
            for _ in range(repeats):  # best of: the machine is shared
                for mode, cfg in modes.items():
                    for n in (1, 2):
                        r = run_once(cfg, clients[n], side if mode == "one stack" else None, batch)
                        if (n, mode) not in best or r[0] < best[(n, mode)][0]:
                            best[(n, mode)] = r
        finally:
            for c in clients.values():
                close(c)
        for n in (1, 2):
            for mode in modes:
                b = best[(n, mode)]
                rows.append((f"{n} worker{'s' if n > 1 else ''}", mode, threads,
                             threads or max(1, (os.cpu_count() or 1) // n), b[0], starts[n], b[4]))
            profiles[(threads, n)] = best[(n, "tiles")]
    s = profiles[(thread_modes[0], 2)][1]
    print(f"\n### 4-tile mosaic {2 * side}×{2 * side} (4 GeoTIFFs of {side}², N46E008), shadows on "
          f"({sectors} sectors, D = {max_km:g} km), {n_times} timesteps; chunk = tile = horizon block = "
          f"{side}², {batch} timesteps per task: {s.tasks['chunks']} chunks, {s.tasks['light_computed']} light "
          f"tasks; {os.cpu_count()} cores\n")
    print("| run | output | threads per worker | wall [s] | cluster start [s] | speed-up vs 1 worker | "
          "Mcell·timestep/s | other load [cores] |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name, mode, tmode, threads, wall, start, other in rows:
        base = [w for nm, md, tm, _, w, _, _ in rows if nm == "1 worker" and md == mode and tm == tmode]
        sp = "" if name == "in-process" or not base else f"{base[0] / wall:.2f}×"
        print(f"| {name} | {mode} | {threads} | {wall:.2f} | {'' if start is None else f'{start:.1f}'} | "
              f"{'**' + sp + '**' if sp and name == '2 workers' else sp} | {cells * n_times / wall / 1e6:.2f} | "
              f"{other:.2f} |")
    print("\n(other load: CPU time used by every other process of the machine during the run, per second; "
          f"the machine has {os.cpu_count()} cores)")
    print(f"\nWhere the time goes (output.tiles, {thread_modes[0]} thread per worker; CPU seconds from "
          "time.process_time):\n")
    print("| run | wall [s] | client CPU [s] | worker CPU [s] (each) | worker CPU / (workers × wall) |")
    print("|---|---:|---:|---:|---:|")
    for n in (1, 2):
        wall, _, cpu, wcpu, _ = profiles[(thread_modes[0], n)]
        each = ", ".join(f"{v:.2f}" for v in sorted(wcpu.values()))
        print(f"| {n} worker{'s' if n > 1 else ''} | {wall:.2f} | {cpu:.2f} | {each} | "
              f"{sum(wcpu.values()) / (n * wall):.0%} |")
    print("\nstage table of the 2-worker tiled run (worker stages summed over tasks):\n")
    print(s.stages.table())


def memory(tmp, cases):
    from geoillum.pipeline import tiling

    print("\n### Peak RSS per worker (2 workers, fresh cluster per line; VmHWM)\n")
    print("| mosaic | chunk | timesteps | tasks | worker peak RSS [MiB] | client peak RSS [MiB] |")
    print("|---|---:|---:|---:|---:|---:|")
    from distributed import Client

    from geoillum.distributed import local_cluster

    client = Client(local_cluster(2, warm=False))
    try:  # an idle worker that only imported geoillum
        client.run(_import_engine)
        cold = max(client.run(_peak_rss_mb).values())
    finally:
        close(client)
    client = cluster(2)
    try:  # an idle worker after its warm-up (kernels loaded, a tiny job run): the floor of every line below
        idle = max(client.run(_peak_rss_mb).values())
    finally:
        close(client)
    print(f"| (idle worker, geoillum imported, no warm-up) | | | 0 | {cold:.0f} | |")
    print(f"| (idle worker, warmed up) | | | 0 | {idle:.0f} | |")
    for side, chunk, n_times in cases:
        tiling.HORIZON_BLOCK_CELLS, tiling.HORIZON_BLOCK_HALOS = chunk, 0  # chunk = block
        sub = tmp / f"mem_{side}_{chunk}_{n_times}"
        sub.mkdir()
        tiles = cut_tiles(sub, side, 50, 50)
        cfg = write_cfg(sub, tiles, n_times, "mem", sectors=16, max_km=3.0)
        client = cluster(2)
        try:
            s = run_once(cfg, client, chunk, 2)[1]
            peaks = client.run(_peak_rss_mb)
        finally:
            close(client)
        print(f"| {2 * side}² | {chunk}² | {n_times} | {s.tasks['light_computed'] + s.tasks['terrain_computed']} | "
              f"{max(peaks.values()):.0f} | {_peak_rss_mb():.0f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 tiles of 200², 4 timesteps, 1 repeat, no memory table")
    ap.add_argument("--no-memory", action="store_true")
    ap.add_argument("--no-speed", action="store_true")
    ap.add_argument("--side", type=int, default=600, help="tile side [cells] (the mosaic is 2 side × 2 side)")
    ap.add_argument("--times", type=int, default=8, help="timesteps")
    ap.add_argument("--batch", type=int, default=2, help="timesteps per light task")
    ap.add_argument("--repeats", type=int, default=2, help="best of this many runs per line")
    ap.add_argument("--max-km", type=float, default=5.0,
                    help="horizon search distance D [km] (scene default 20; 5 keeps the run short)")
    ap.add_argument("--both-thread-modes", action="store_true",
                    help="also run with cores ÷ workers numba threads per worker (local:N's default)")
    a = ap.parse_args()
    if not SRC.exists():
        print(f"skipped: {SRC} is absent")
        return 0
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        if not a.no_speed:
            (tmp / "speed").mkdir()
            if a.quick:
                speedup(tmp / "speed", 200, 4, 2, repeats=1, max_km=a.max_km)
            else:
                speedup(tmp / "speed", a.side, a.times, a.batch, repeats=a.repeats, max_km=a.max_km,
                        thread_modes=(1, None) if a.both_thread_modes else (1,))
        if not (a.no_memory or a.quick):
            (tmp / "memory").mkdir()
            memory(tmp / "memory", [(256, 128, 4), (256, 256, 4), (512, 128, 4), (256, 128, 16),
                                    (512, 256, 4), (512, 512, 4)])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
