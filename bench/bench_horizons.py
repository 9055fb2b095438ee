"""Benchmark: horizon precompute vs GRASS r.horizon, and per-timestep cost of shadows (issue 5).

Usage::

    .venv/bin/python bench/bench_horizons.py [--size 2000] [--grass-size 2000] [--no-grass]

1. Builds a ``size`` x ``size`` DEM (default 2000 x 2000 = 4 M cells) as a 2 x 2 mosaic of
   real SRTM 3" tiles from ``../shared/dem`` (N46E008, S33W071, N44W072, N46E008 again),
   written as a GeoTIFF with 90 m square cells (EPSG:32632 georeferencing, so both tools
   use the same metric spacing and ``maxdistance`` is unambiguous).
2. Times ``horizon_angles(K=16, D=20 km)``: the JIT compile (once per install, reported
   apart), the first full-size call of the process, and the median of 3 more calls (the
   headline: the computation; the first call also pays the first touch of its 256 MB result,
   which this VM backs lazily at ~2.7 ms/MB).
3. When the ``grass`` command exists, runs ``r.horizon step=22.5 maxdistance=20000`` (16
   directions) on the same GeoTIFF in a temporary location, and prints the ratio.
4. Per-timestep cost on N46E008.tif: Lambert multiply alone vs Lambert multiply with
   ``shadow_from_horizons`` (and the exact ``shadow_sweep`` for reference).

Prints a Markdown table; ``--json`` writes the figures too.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEM_DIR = ROOT.parent / "shared" / "dem"
CELL_M = 90.0
K = 16
D_M = 20000.0


def _read(name):
    import rasterio

    path = DEM_DIR / name
    with rasterio.open(path) as ds:
        z = ds.read(1).astype(np.float32)
        nd = ds.nodata
    if nd is not None:
        z[z == nd] = np.nan
    return z


def build_mosaic(size):
    half = size // 2
    a = _read("N46E008.tif")
    b = _read("S33W071.tif")
    c = _read("N44W072.hgt")
    tiles = [a[:half, :half], b[:half, :half], c[:half, :half], a[-half:, -half:]]
    z = np.block([[tiles[0], tiles[1]], [tiles[2], tiles[3]]])
    return np.ascontiguousarray(z[:size, :size])


def write_geotiff(z, path):
    import rasterio
    from rasterio.transform import from_origin

    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype="float32", crs="EPSG:32632", nodata=-9999.0,
                       transform=from_origin(400000.0, 5200000.0, CELL_M, CELL_M)) as ds:
        ds.write(np.where(np.isfinite(z), z, -9999.0).astype(np.float32), 1)


def time_geoillum(z, repeats=3):
    """(JIT warm-up [s], first full-size call [s], median of ``repeats`` more calls [s], horizons).

    The first full-size call in a process also pays for the memory it touches for the first
    time (256 MB of result on 2000²: on this VM a never-touched page costs ~2.7 ms/MB); the
    later calls measure the computation. ``time_geoillum.cpu_s`` is the CPU time of the
    steady calls (median, both threads summed).
    """
    from geoillum.terrain.shadows import horizon_angles

    t0 = time.perf_counter()
    horizon_angles(z[:64, :64], dx_m=CELL_M, dy_m=CELL_M, n_sectors=K, max_distance_m=D_M)
    jit = time.perf_counter() - t0
    t0 = time.perf_counter()
    hz = horizon_angles(z, dx_m=CELL_M, dy_m=CELL_M, n_sectors=K, max_distance_m=D_M)
    first = time.perf_counter() - t0
    walls, cpus = [], []
    for _ in range(repeats):
        del hz
        t0 = time.perf_counter()
        c0 = time.process_time()
        hz = horizon_angles(z, dx_m=CELL_M, dy_m=CELL_M, n_sectors=K, max_distance_m=D_M)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    time_geoillum.cpu_s = float(np.median(cpus))
    time_geoillum.walls = walls
    return jit, first, float(np.median(walls)), hz


def time_grass(tif, workdir):
    grass = shutil.which("grass")
    if grass is None:
        return None, "grass not installed"
    loc = pathlib.Path(workdir) / "loc"
    subprocess.run([grass, "-c", str(tif), str(loc), "-e"], check=True, capture_output=True)
    mapset = str(loc / "PERMANENT")

    def ex(*args):
        return subprocess.run([grass, mapset, "--exec", *args], check=True, capture_output=True, text=True)

    ex("r.in.gdal", f"input={tif}", "output=dem", "--overwrite")
    ex("g.region", "raster=dem")
    import resource

    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    ex("r.horizon", "elevation=dem", "step=22.5", "start=0", "end=360", f"maxdistance={D_M:.0f}",
       "output=hor", "--overwrite")
    run = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    # one direction back as a sanity check of the comparison (GRASS: CCW from east)
    names = ex("g.list", "type=raster", "pattern=hor*").stdout.split()
    north = [n for n in names if "090" in n]  # 90 deg CCW from east = north
    if not north:
        return run, {"maps": " ".join(names), "cpu_s": cpu}
    out = ex("r.univar", "-g", f"map={north[0]}")
    stats = dict(line.split("=") for line in out.stdout.split() if "=" in line)
    stats["n_maps"] = len(names)
    stats["cpu_s"] = cpu
    return run, stats


def per_timestep(repeats=30, sweep_repeats=3):
    from geoillum.terrain.shadows import (apply_shadow_from_horizons, horizon_angles, shadow_from_horizons,
                                          shadow_sweep)

    z = _read("N46E008.tif").astype(np.float64)
    from geographiclib.geodesic import Geodesic

    ny = z.shape[0]
    lats = 47.0 - (np.arange(ny)) / 1200.0
    g = Geodesic.WGS84
    dx = np.array([g.Inverse(la, 0.0, la, 1.0 / 1200.0)["s12"] for la in lats])
    dy = g.Inverse(46.5, 0.0, 46.5 + 1.0 / 1200.0, 0.0)["s12"]
    # JIT warm-up of the float64 / per-row-dx specialisation (a cold cache compiles it here)
    horizon_angles(z[:64, :64], dx_m=dx[:64], dy_m=dy, n_sectors=K, max_distance_m=D_M)
    t0 = time.perf_counter()
    hz = horizon_angles(z, dx_m=dx, dy_m=dy, n_sectors=K, max_distance_m=D_M)
    t_pre = time.perf_counter() - t0
    # surface normals (plain central differences: the benchmark only needs the cost)
    gy, gx = np.gradient(z, dy, axis=0), np.gradient(z, axis=1) / dx[:, None]
    nrm = np.sqrt(1 + gx * gx + gy * gy)
    ne, nn, nu = (-gx / nrm).astype(np.float32), (gy / nrm).astype(np.float32), (1 / nrm).astype(np.float32)
    e0 = np.float32(1.0e5)
    rng = np.random.default_rng(0)
    dirs = [(rng.uniform(0, 360), rng.uniform(2, 40)) for _ in range(repeats)]

    def lambert(az, alt):
        a, h = np.radians(az), np.radians(alt)
        s = np.float32(np.cos(h) * np.sin(a)), np.float32(np.cos(h) * np.cos(a)), np.float32(np.sin(h))
        cosi = ne * s[0] + nn * s[1] + nu * s[2]
        return e0 * np.maximum(cosi, 0.0)

    def with_shadow(az, alt):
        lux = lambert(az, alt)
        sh = shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt)
        np.multiply(lux, sh == 0, out=lux)
        return lux

    def fused(az, alt):
        lux = lambert(az, alt)
        apply_shadow_from_horizons(lux, hz, azimuth_deg=az, altitude_deg=alt)
        return lux

    def with_sweep(az, alt):
        lux = lambert(az, alt)
        sh = shadow_sweep(z, dx_m=dx, dy_m=dy, azimuth_deg=az, altitude_deg=alt)
        np.multiply(lux, sh == 0, out=lux)
        return lux

    with_shadow(*dirs[0])
    fused(*dirs[0])
    with_sweep(*dirs[0])
    res = {}
    for name, fn in (("lambert", lambert), ("lambert+shadow_from_horizons", with_shadow),
                     ("lambert+apply_shadow_from_horizons (fused)", fused),
                     ("lambert+shadow_sweep", with_sweep)):
        ts = []
        for az, alt in (dirs[:sweep_repeats] if fn is with_sweep else dirs):
            t0 = time.perf_counter()
            fn(az, alt)
            ts.append(time.perf_counter() - t0)
        res[name] = float(np.median(ts))
        res[name + " (min)"] = float(np.min(ts))
    res["precompute_K16_D20km"] = t_pre
    res["cells"] = int(z.size)
    return res


def accuracy_study(ks=(8, 16, 32, 64), alts=(2.0, 5.0, 10.0), azimuths=(37.5, 101.25, 225.0), n=300):
    """Agreement with the brute-force ray march (tests/raymarch.py), per method and K.

    Crops of ``n`` x ``n`` cells; agreement counted over valid cells not touching a void;
    the sector method uses D = unlimited (as the ray march) so only K differs.
    """
    sys.path.insert(0, str(ROOT / "tests"))
    from raymarch import ray_march_shadow
    from test_shadows import CROPS, agreement, load_crop

    from geoillum.terrain.shadows import horizon_angles, shadow_from_horizons, shadow_sweep

    rows = []
    for name, (r0, c0) in CROPS.items():
        z, dx, dy = load_crop(DEM_DIR / name, r0, c0, n)
        hz = {k: horizon_angles(z, dx_m=dx, dy_m=dy, n_sectors=k, max_distance_m=None) for k in ks}
        for alt in alts:
            acc = {"sweep": [], **{k: [] for k in ks}}
            for az in azimuths:
                ref = ray_march_shadow(z, dx_m=dx, dy_m=dy, azimuth_deg=az, altitude_deg=alt, step_cells=0.1)
                acc["sweep"].append(agreement(shadow_sweep(z, dx_m=dx, dy_m=dy, azimuth_deg=az,
                                                           altitude_deg=alt), ref, z)[0])
                for k in ks:
                    acc[k].append(agreement(shadow_from_horizons(hz[k], azimuth_deg=az, altitude_deg=alt),
                                            ref, z)[0])
            rows.append((name, alt, {m: (min(v), float(np.mean(v))) for m, v in acc.items()}))
    print("\n| DEM | altitude | sweep (min / mean) | " + " | ".join(f"K={k}" for k in ks) + " |")
    print("|---|---|---|" + "---|" * len(ks))
    for name, alt, r in rows:
        cells = [f"{r['sweep'][0]:.2%} / {r['sweep'][1]:.2%}"] + [f"{r[k][0]:.2%} / {r[k][1]:.2%}" for k in ks]
        print(f"| {name} | {alt:g} deg | " + " | ".join(cells) + " |")
    print(f"(azimuths {azimuths}; min / mean over them)")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=2000, help="DEM side for geoillum [cells]")
    ap.add_argument("--grass-size", type=int, default=None, help="DEM side for the side-by-side run "
                    "(default: --size); both tools are timed on it")
    ap.add_argument("--no-grass", action="store_true")
    ap.add_argument("--json", type=pathlib.Path, default=None)
    ap.add_argument("--accuracy", action="store_true", help="run only the accuracy study (vs ray march)")
    args = ap.parse_args(argv)
    if args.accuracy:
        accuracy_study()
        return 0
    import numba

    out = {"threads": numba.config.NUMBA_NUM_THREADS, "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        z = build_mosaic(args.size)
        gsize = args.grass_size or args.size
        side = not args.no_grass and shutil.which("grass")
        if not side or gsize != args.size:
            jit, first, steady, hz = time_geoillum(z)
            out.update(size=args.size, cells=int(z.size), jit_s=jit, geoillum_first_s=first, geoillum_s=steady)
            del hz
        if side:
            zg = z if gsize == args.size else build_mosaic(gsize)
            tif = pathlib.Path(tmp) / "dem.tif"
            write_geotiff(zg, tif)
            jit, first, steady, hz = time_geoillum(zg)
            out.setdefault("size", gsize)
            out.setdefault("cells", int(zg.size))
            out.setdefault("jit_s", jit)
            out.setdefault("geoillum_first_s", first)
            out.setdefault("geoillum_s", steady)
            north = float(np.nanmean(hz[0]))
            del hz
            grass_s, stats = time_grass(tif, tmp)
            out.update(grass_size=gsize, grass_cells=int(zg.size), grass_s=grass_s,
                       geoillum_same_dem_first_s=first, geoillum_same_dem_s=steady,
                       geoillum_same_dem_runs_s=time_geoillum.walls,
                       geoillum_same_dem_cpu_s=time_geoillum.cpu_s,
                       grass_cpu_s=stats.get("cpu_s"), grass_hor090_mean_rad=float(stats.get("mean", "nan")),
                       geoillum_north_mean_rad=north)
        out["per_timestep"] = per_timestep()
    print()
    print(f"| benchmark | cells | geoillum [s] | GRASS r.horizon [s] | ratio |")
    print(f"|---|---|---|---|---|")
    print(f"| horizons K=16, D=20 km (median of 3 after a full-size first call) | {out['cells']:,} | "
          f"{out['geoillum_s']:.2f} (JIT {out['jit_s']:.1f} s once) | | |")
    if "grass_s" in out:
        runs = ", ".join(f"{t:.2f}" for t in out["geoillum_same_dem_runs_s"])
        print(f"| side by side, same GeoTIFF: median of 3 runs ({runs}) | {out['grass_cells']:,} | "
              f"{out['geoillum_same_dem_s']:.2f} | {out['grass_s']:.1f} | "
              f"{out['grass_s'] / out['geoillum_same_dem_s']:.0f}x |")
        print(f"| same, first full-size call of the process (incl. first-touch of the result) | "
              f"{out['grass_cells']:,} | {out['geoillum_same_dem_first_s']:.2f} | {out['grass_s']:.1f} | "
              f"{out['grass_s'] / out['geoillum_same_dem_first_s']:.0f}x |")
        print(f"| same, CPU time (GRASS 1 thread; geoillum both threads summed) | {out['grass_cells']:,} | "
              f"{out['geoillum_same_dem_cpu_s']:.2f} | {out['grass_cpu_s']:.1f} | "
              f"{out['grass_cpu_s'] / out['geoillum_same_dem_cpu_s']:.0f}x |")
    pt = out["per_timestep"]
    base = pt["lambert"]
    print()
    bmin = pt["lambert (min)"]
    print(f"| per timestep on N46E008.tif ({pt['cells']:,} cells) | median [ms] | vs Lambert | min [ms] | vs Lambert |")
    print(f"|---|---|---|---|---|")
    for k in ("lambert", "lambert+shadow_from_horizons", "lambert+apply_shadow_from_horizons (fused)",
              "lambert+shadow_sweep"):
        print(f"| {k} | {pt[k] * 1e3:.1f} | {pt[k] / base:.2f}x | {pt[k + ' (min)'] * 1e3:.1f} | "
              f"{pt[k + ' (min)'] / bmin:.2f}x |")
    print(f"| (once per DEM: horizon_angles K=16 D=20 km) | {pt['precompute_K16_D20km'] * 1e3:.0f} | |")
    print(f"\nnumba threads {out['threads']}, cpus {out['cpus']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
