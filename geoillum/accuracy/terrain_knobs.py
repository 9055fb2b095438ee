"""Raster knobs: source directions, normals and cast shadows.

References
----------
* Directions: the per-cell result (every cell's own direction, with parallax and refraction)
  is the reference for ``per_tile`` and ``coarse_grid`` — they are approximations of it.  The
  error is the largest |Δ total lux| at the four corners of a 1°×1° tile over the timesteps.
* Normals: an analytic surface with an exact gradient (stencils), gdaldem (GDAL, run as a
  subprocess on the same GeoTIFF), and for the spacing an ellipsoidal "geodesic plane" whose
  exact true-ENU gradient on its centre meridian comes from PROJ's geodesics.
* Shadows: the brute-force ray march of :mod:`geoillum.accuracy.raymarch` (unlimited
  distance, ¼-cell steps), over several source directions; the error is the share of valid
  cells whose shadow flag differs.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time

import numpy as np

from ..pipeline.engine import Stages, light_timestep
from ..config.scene import resolve_scene
from .common import Row, Skipped, best_time
from ..pipeline import compile_scene
from .harness import light_dem, make_dem

# -------------------------------------------------------------------------------- directions
TILE_WEST, TILE_NORTH = 8.0, 47.0  #: the 1° tile 46–47° N, 8–9° E


def _tile_dem(n):
    yy, xx = np.mgrid[0:n, 0:n] / (n - 1)
    z = 1500.0 + 400.0 * np.sin(2 * np.pi * 3 * xx) * np.cos(2 * np.pi * 2 * yy)
    return make_dem(z, west_deg=TILE_WEST, north_deg=TILE_NORTH, dx_deg=1.0 / n, dy_deg=1.0 / n, source="1° tile")


def direction_rows(*, quick: bool) -> list[Row]:
    from ..astro.ephemeris import compute_ephemeris
    from ..astro.timescale import julian_date

    n = 161 if quick else 601
    dem = _tile_dem(n)
    hours = np.arange(4.0, 20.01, 4.0 if quick else 1.0)
    jd = np.concatenate([julian_date(2026, 6, 21, hours), julian_date(2026, 12, 21, hours),
                         julian_date(2026, 12, 24, hours + 12.0)])  # last: a night near full Moon
    base = {"moon.parallax": True, "refraction": "bennett", "twilight.enabled": True, "moon.model": "krisciunas1991"}
    corners = (np.array([0, 0, -1, -1]), np.array([0, -1, 0, -1]))
    ref = None
    out = []
    modes = [("per_cell", {}), ("per_tile", {}), ("coarse_grid", {"directions_grid_step": 16}),
             ("coarse_grid", {"directions_grid_step": 64})]
    for mode, extra in modes:
        scene = resolve_scene("undeger2009", {**base, "directions": mode, **extra})
        lit = light_dem(dem, scene, jd)
        tot = lit.channels["total.lux"].astype(np.float64)
        if ref is None:
            ref = tot
        err_all = float(np.max(np.abs(tot - ref)))
        err = np.abs(tot - ref)[:, corners[0], corners[1]]
        r_c = ref[:, corners[0], corners[1]]
        big = r_c > 1.0
        rel = float(np.max(err[big] / r_c[big])) if big.any() else 0.0
        terrain = lit.terrain
        eph_all = compute_ephemeris(jd, delta_t=compile_scene(scene).delta_t)
        day = [tp for tp in lit.plan.timesteps if "sun" in tp.sources]
        tp = day[len(day) // 2] if day else lit.plan.timesteps[0]
        st = Stages()
        sec = best_time(lambda: light_timestep(terrain, scene, eph_all.at(tp.index), tp, st), repeat=3)
        label = mode + (f" (step {extra['directions_grid_step']})" if extra else "")
        out.append(Row("directions", f"directions {label}", "per-cell directions", float(max(err.max(), 0.0)), "lux",
                       "max at tile corners", sec, "timestep",
                       f"{n}×{n} cells, {jd.size} timesteps; max relative {100 * rel:.3g} % where > 1 lx; "
                       f"max over all cells {err_all:.3g} lx" + ("; corners are grid nodes" if mode == "coarse_grid"
                                                                 else "")))
    out.append(_twilight_corner_row(dem, base))
    return out


def _twilight_corner_row(dem, base):
    """Per-cell raster vs the point chain at the tile corners while the Sun is down (sky light)."""
    from ..astro.ephemeris import compute_ephemeris
    from ..pipeline.point import evaluate
    from ..astro.timescale import julian_date

    scene = resolve_scene("undeger2009", {**base, "directions": "per_cell", "skip_negligible": False})
    n = dem.shape[0]
    dem = make_dem(np.zeros((n, n)), west_deg=TILE_WEST, north_deg=TILE_NORTH, dx_deg=1.0 / n, dy_deg=1.0 / n,
                   source="flat 1° tile")  # flat: the sky on a horizontal plane, as the point chain gives it
    jd = np.array([float(julian_date(2026, 12, 21, 16.25))])  # Sun ≈ −5° at the tile centre
    lit = light_dem(dem, scene, jd)
    ny, nx = dem.shape
    lat, lon = dem["y"].values, dem["x"].values
    rel = []
    for r, c in ((0, 0), (0, nx - 1), (ny - 1, 0), (ny - 1, nx - 1)):
        p = evaluate(scene, jd, np.array([lat[r]]), np.array([lon[c]]), np.zeros(1))
        sky_point = float(p["total_horizontal_lux"][0] - p["moon.horizontal_lux"][0] - p["stars.horizontal_lux"][0])
        rel.append(abs(float(lit.channels["sky.lux"][0, r, c]) / sky_point - 1.0))
    eph = compute_ephemeris(jd, delta_t=compile_scene(scene).delta_t)
    tp = lit.plan.timesteps[0]
    sec = best_time(lambda: light_timestep(lit.terrain, scene, eph.at(0), tp, Stages()), repeat=3)
    return Row("directions (sky)", "per_cell, twilight sky (Sun down)", "point chain at each corner",
               100 * float(max(rel)), "% sky lux", "max at tile corners", sec, "timestep",
               f"{tp.describe().split('  run:')[0]}; the Sun's direct light is skipped, its sky term is per cell")


# -------------------------------------------------------------------------------- normals
def _analytic_surface(n, h):
    """z = A sin(kx x) sin(ky y) + B x: exact slope everywhere [deg]."""
    x = np.arange(n) * h
    y = np.arange(n) * h
    xx, yy = np.meshgrid(x, y[::-1])  # row 0 north
    amp, lx, ly, tilt = 300.0, 2500.0, 1800.0, 0.05
    kx, ky = 2 * np.pi / lx, 2 * np.pi / ly
    z = amp * np.sin(kx * xx) * np.sin(ky * yy) + tilt * xx
    gx = amp * kx * np.cos(kx * xx) * np.sin(ky * yy) + tilt
    gy = amp * ky * np.sin(kx * xx) * np.cos(ky * yy)
    return z, np.degrees(np.arctan(np.hypot(gx, gy)))


def _gdaldem_slope(z, h, alg, tmp):
    import rasterio
    from affine import Affine

    src, dst = os.path.join(tmp, "z.tif"), os.path.join(tmp, f"slope_{alg}.tif")
    with rasterio.open(src, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1, dtype="float64",
                       crs="EPSG:32632", transform=Affine(h, 0.0, 400000.0, 0.0, -h, 5200000.0)) as ds:
        ds.write(z, 1)
    t0 = time.perf_counter()
    subprocess.run(["gdaldem", "slope", "-alg", alg, "-q", src, dst], check=True, capture_output=True)
    sec = time.perf_counter() - t0
    with rasterio.open(dst) as ds:
        s = ds.read(1).astype(np.float64)
        nod = ds.nodata
    if nod is not None:
        s[s == nod] = np.nan
    return s, sec


def _geodesic_plane(lat0, nrow, dlat, dlon, s_e, s_n, ncol=5):
    import pyproj

    from ..terrain.readers import build_dem

    geod = pyproj.Geod(ellps="WGS84")
    lat = lat0 - dlat * np.arange(nrow)
    lon = 8.5 + dlon * (np.arange(ncol) - ncol // 2)
    _, _, m = geod.inv(np.zeros(nrow), np.full(nrow, lat.min()), np.zeros(nrow), lat)
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    nu = a / np.sqrt(1 - e2 * np.sin(np.radians(lat)) ** 2)  # prime-vertical radius (closed form)
    east = (nu * np.cos(np.radians(lat)))[:, None] * np.radians(lon - 8.5)[None, :]
    z = 1000.0 + s_n * m[:, None] + s_e * east
    return build_dem(z, transform=(dlon, 0, lon[0] - dlon / 2, 0, -dlat, lat[0] + dlat / 2), crs="EPSG:4326",
                     registration="point", source="geodesic plane", nodata=None)


def normals_rows(*, quick: bool) -> tuple[list[Row], list[Skipped]]:
    from ..terrain import cell_geometry, normals, normals_array

    n, h = (400 if quick else 1000), 30.0
    z, exact = _analytic_surface(n, h)
    inner = (slice(1, -1), slice(1, -1))
    out, skipped = [], []
    for method in ("horn", "zevenbergen_thorne"):
        s = normals_array(z, h, h, method=method, out_dtype=np.float64)[3]
        sec = best_time(lambda: normals_array(z, h, h, method=method), repeat=3) * 1e6 / z.size
        err = np.abs(s - exact)[inner]
        out.append(Row("normals", f"normals {method}", "analytic surface (30 m cells)", float(err.max()), "deg",
                       "max slope error", sec, "10⁶ cells", f"RMS {np.sqrt(np.mean(err ** 2)):.3g}°"))
    if shutil.which("gdaldem") is None:
        skipped.append(Skipped("normals", "gdaldem (gdal-bin) not installed: gdaldem rows skipped"))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            for alg in ("Horn", "ZevenbergenThorne"):
                s, sec = _gdaldem_slope(z, h, alg, tmp)
                err = np.abs(s - exact)[inner]
                ours = normals_array(z, h, h, method="horn" if alg == "Horn" else "zevenbergen_thorne")[3]
                agree = np.nanmax(np.abs(ours.astype(np.float64) - s)[inner])
                out.append(Row("normals", f"gdaldem {alg}", "analytic surface (30 m cells)", float(np.nanmax(err)),
                               "deg", "max slope error", sec * 1e6 / z.size, "10⁶ cells",
                               f"incl. process start; geoillum's stencil agrees within {agree:.2g}°"))
    # spacing: geodesic per-row dx/dy vs gdaldem-style single scale (111 120 m per degree)
    dlat = dlon = 1.0 / 1200
    s_e, s_n = 0.45, -0.2
    dem = _geodesic_plane(60.5, 1201, dlat, dlon, s_e, s_n)
    exact_slope = np.degrees(np.arctan(np.hypot(s_e, s_n)))

    def geodesic():
        return normals(dem, geometry=cell_geometry(dem))

    s_geo = np.asarray(geodesic()["slope_deg"].values)[:, 2]
    sec_geo = best_time(geodesic, repeat=2) * 1e6 / dem.size
    s_one = normals_array(dem.values, 111120.0 * dlon, 111120.0 * dlat)[3][:, 2]
    sec_one = best_time(lambda: normals_array(dem.values, 111120.0 * dlon, 111120.0 * dlat), repeat=3) * 1e6 / dem.size
    for label, s, sec, note in (("geodesic spacing", s_geo, sec_geo, "incl. cell_geometry"),
                                ("single scale (−s 111120)", s_one, sec_one, "gdaldem's -s convention")):
        out.append(Row("normals", f"spacing: {label}", "geodesic plane at 60° N (PROJ geodesics)",
                       float(np.abs(s - exact_slope).max()), "deg", "max slope error", sec, "10⁶ cells", note))
    return out, skipped


# -------------------------------------------------------------------------------- shadows
def _shadow_dems(quick: bool):
    from ..pipeline.job import load_dem
    from ..terrain import cell_geometry

    n = 160 if quick else 400
    dems = {"builtin:jacksboro": load_dem("builtin:jacksboro").isel(y=slice(0, n), x=slice(0, n))}
    shared = os.environ.get("GEOILLUM_SHARED_DEM", os.path.join(os.path.dirname(__file__), "..", "..", "..",
                                                                   "shared", "dem"))
    notes = []
    path = os.path.join(shared, "N46E008.tif")
    if os.path.exists(path) and not quick:
        from ..terrain import open_dem

        d = open_dem(path)
        dems["N46E008 (Alps)"] = d.isel(y=slice(500, 500 + n), x=slice(500, 500 + n))
    elif not quick:
        notes.append(Skipped("shadows", f"real DEM crop N46E008.tif not found under {shared}: Alps rows skipped"))
    out = {}
    for name, d in dems.items():
        g = cell_geometry(d)
        out[name] = (np.asarray(d.values, dtype=np.float64), np.asarray(g["dx_m"].values, dtype=np.float64),
                     float(np.mean(g["dy_m"].values)))
    return out, notes


SUN_DIRECTIONS = ((37.5, 5.0), (200.0, 10.0), (290.0, 3.0))  #: (grid azimuth, altitude) [deg]
RUN_TIMESTEPS = 100  #: the sector precompute is amortised over a run of this many timesteps
SHADOW_TIME_UNIT = f"10⁶ cell-timesteps ({RUN_TIMESTEPS}-timestep run)"


def shadow_rows(*, quick: bool) -> tuple[list[Row], list[Skipped]]:
    from ..terrain import shadows as sh
    from .raymarch import ray_march_shadow

    dems, skipped = _shadow_dems(quick)
    ks = (8, 32, 128) if quick else (8, 16, 32, 64, 128)
    ds_km = (1.0, 5.0) if quick else (1.0, 2.0, 5.0, 10.0)
    out = []
    for name, (z, dx, dy) in dems.items():
        refs = [ray_march_shadow(z, dx_m=dx, dy_m=dy, azimuth_deg=a, altitude_deg=h) for a, h in SUN_DIRECTIONS]
        valid = np.isfinite(z)

        def wrong(masks):
            return 100.0 * float(np.mean([np.mean((m != r)[valid]) for m, r in zip(masks, refs)]))

        cells = z.size
        cases = [(k, None) for k in ks] + [(32, d) for d in ds_km]
        for k, dkm in cases:
            dist = None if dkm is None else dkm * 1000.0
            t0 = time.perf_counter()
            hz = sh.horizon_angles(z, dx_m=dx, dy_m=dy, n_sectors=k, max_distance_m=dist)
            t_pre = time.perf_counter() - t0
            masks = [sh.shadow_from_horizons(hz, azimuth_deg=a, altitude_deg=h) for a, h in SUN_DIRECTIONS]
            t_ts = best_time(lambda: sh.shadow_from_horizons(hz, azimuth_deg=SUN_DIRECTIONS[0][0],
                                                             altitude_deg=SUN_DIRECTIONS[0][1]), repeat=5)
            label = f"sectors K={k}" + (f", D={dkm:g} km" if dkm is not None else ", D=∞")
            out.append(Row("shadows", f"{label} [{name}]", "ray march (D = ∞, ¼-cell steps)", wrong(masks),
                           "% cells", "wrong", (t_pre / RUN_TIMESTEPS + t_ts) * 1e6 / cells, SHADOW_TIME_UNIT,
                           f"precompute {t_pre:.3g} s, per timestep {t_ts * 1e3:.3g} ms, {z.shape[0]}×{z.shape[1]}",
                           group=name))
        masks = [sh.shadow_sweep(z, dx_m=dx, dy_m=dy, azimuth_deg=a, altitude_deg=h) for a, h in SUN_DIRECTIONS]
        t_sw = best_time(lambda: sh.shadow_sweep(z, dx_m=dx, dy_m=dy, azimuth_deg=SUN_DIRECTIONS[0][0],
                                                 altitude_deg=SUN_DIRECTIONS[0][1]), repeat=2)
        out.append(Row("shadows", f"sweep (exact azimuth) [{name}]", "ray march (D = ∞, ¼-cell steps)", wrong(masks),
                       "% cells", "wrong", t_sw * 1e6 / cells, SHADOW_TIME_UNIT,
                       "one sweep per timestep, no precompute", group=name))
        t_rm = best_time(lambda: ray_march_shadow(z, dx_m=dx, dy_m=dy, azimuth_deg=SUN_DIRECTIONS[0][0],
                                                  altitude_deg=SUN_DIRECTIONS[0][1]), repeat=1)
        out.append(Row("shadows", f"ray march reference [{name}]", "itself", 0.0, "% cells", "wrong",
                       t_rm * 1e6 / cells, SHADOW_TIME_UNIT, "the reference, for its cost",
                       candidate=False, group=name))
    return out, skipped
