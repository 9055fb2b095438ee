"""Per-timestep cost of the raster job against the I/O floor, and memory vs timestep count.

Run: ``.venv/bin/python bench/bench_engine.py`` (part of ``make bench``).

1. Marginal time per timestep on ``N46E008.tif`` (1201×1201) for the full chain (Sun, Moon
   and stars all above the horizon; per-cell directions; no shadows): compute (light_timestep)
   and compute + write (the same part written through OpenImageIO, georeferenced, atomic),
   side by side with the I/O floor: OpenImageIO alone writing the same channels.
2. The same with terrain shadows (sector horizons), against the cost without.
3. Peak memory of whole runs of 1 and 100 timesteps (a fresh process each, builtin DEM).
"""
from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

DEM = ROOT.parent / "shared" / "dem" / "N46E008.tif"


def _both_up_time(lat, lon):
    """A 2026 instant with the Sun and the Moon both ≥ 15° up at (lat, lon)."""
    from geoillum.astro.ephemeris import compute_ephemeris, local_sky
    from geoillum.astro.timescale import julian_date

    jd = julian_date(2026, 1, 1) + np.arange(0, 365, 1 / 48)
    sky = local_sky(compute_ephemeris(jd), lat, lon)
    ok = np.flatnonzero((sky.sun.altitude_deg > 15) & (sky.moon.altitude_deg > 15))
    return float(jd[ok[0]])


def per_timestep(shadows: bool, repeats: int = 5):
    from bench_io_floor import oiio_write_floor_seconds
    from geoillum.pipeline.engine import Stages, light_timestep
    from geoillum.astro.ephemeris import compute_ephemeris
    from geoillum.io.exr import Georef, write_part_file
    from geoillum.pipeline.job import coarse_grid, load_dem, prepare_terrain
    from geoillum.pipeline.plan import make_plan
    from geoillum.config.scene import resolve_scene
    from geoillum.terrain import cell_geometry

    dem = load_dem(str(DEM))
    scene = resolve_scene("undeger2009", {"terrain.shadows": shadows, "terrain.sectors": 16})
    st = Stages()
    geom = cell_geometry(dem)
    t = prepare_terrain(dem, scene, st, geometry=geom)
    jd = _both_up_time(t.centre_lat_deg, t.centre_lon_deg)
    eph = compute_ephemeris(np.array([jd]))
    ny, nx = dem.shape
    la, lo, half = coarse_grid(geom, ny, nx)
    plan = make_plan(scene, eph, coarse_lat=la, coarse_lon=lo, half_diag_deg=half,
                     centre_lat=t.centre_lat_deg, centre_lon=t.centre_lon_deg)
    tp = plan.timesteps[0]
    assert set(tp.sources) == {"sun", "moon", "stars"}, tp.describe()
    e = eph.at(0)
    light_timestep(t, scene, e, tp, st)  # warm-up (numba JIT for shadows)
    georef = Georef.from_dem(dem)
    comp, full = [], []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(repeats):
            t0 = time.perf_counter()
            ch, _ = light_timestep(t, scene, e, tp, st)
            t1 = time.perf_counter()
            write_part_file(pathlib.Path(d) / "part.exr", tp.time_utc, ch, georef=georef)
            t2 = time.perf_counter()
            comp.append(t1 - t0)
            full.append(t2 - t0)
        floor = oiio_write_floor_seconds(ch, georef, repeats=repeats)
    return {"channels": sorted(ch), "compute_s": min(comp), "compute_write_s": min(full), "floor_s": floor,
            "prep": dict(st.seconds)}


def peak_memory(n_steps: int) -> float:
    code = f"""
import resource, json, tempfile, pathlib, textwrap
from geoillum.config import load_config
from geoillum.pipeline.job import run_job
d = pathlib.Path(tempfile.mkdtemp())
(d / "c.yaml").write_text(textwrap.dedent('''
dem: builtin:jacksboro
times: {{start: 2026-09-22T00:00:00Z, end: 2026-09-26T03:00:00Z, step: {max(1, int(99 * 60 / max(n_steps - 1, 1)))}min}}
scene: {{preset: planning}}
output: {{path: out/s.exr, summary: true}}
''' if {n_steps} > 1 else '''
dem: builtin:jacksboro
times: [2026-09-22T18:00:00Z]
scene: {{preset: planning}}
output: {{path: out/s.exr, summary: true}}
'''))
cfg = load_config(d / "c.yaml")
s = run_job(cfg, progress=False)
print(json.dumps({{"n": len(s.computed), "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    rows = ["| case (N46E008, 1201×1201) | compute [s] | compute + write [s] | OIIO floor [s] | (compute+write)/floor |",
            "|---|---:|---:|---:|---:|"]
    res = {}
    if DEM.exists():
        for shadows in (False, True):
            r = per_timestep(shadows)
            res[shadows] = r
            rows.append(f"| Sun+Moon+stars, per-cell{' + shadows (16 sectors)' if shadows else ''} | "
                        f"{r['compute_s']:.3f} | {r['compute_write_s']:.3f} | {r['floor_s']:.3f} | "
                        f"{r['compute_write_s'] / r['floor_s']:.2f} |")
        print("\n".join(rows))
        print(f"\nshadow cost per timestep: compute with/without = {res[True]['compute_s'] / res[False]['compute_s']:.2f}×; "
              f"compute+write with/without = {res[True]['compute_write_s'] / res[False]['compute_write_s']:.2f}×; "
              f"one-off horizon precompute {res[True]['prep'].get('terrain.horizons', 0):.2f} s")
    else:
        print("N46E008.tif not found (../shared/dem): per-timestep rows skipped")
    m1, m100 = peak_memory(1), peak_memory(100)
    print("\n| run (builtin DEM, planning preset, summary on) | timesteps | peak RSS [MB] |\n|---|---:|---:|")
    print(f"| 1 timestep | {m1['n']} | {m1['maxrss_kb'] / 1024:.0f} |")
    print(f"| 100 timesteps | {m100['n']} | {m100['maxrss_kb'] / 1024:.0f} |")
    print(f"\npeak memory ratio 100/1: {m100['maxrss_kb'] / m1['maxrss_kb']:.3f}")


if __name__ == "__main__":
    main()
