"""Point-query throughput: the whole chain, and the Sun alone against pvlib's NREL SPA.

Run (a script, never part of the test suite)::

    .venv/bin/python bench/bench_point.py            # 10^6 (time, place) pairs
    .venv/bin/python bench/bench_point.py --n 200000 # quicker

What is timed (best of ``--repeat`` runs, wall clock, one process):

* **full chain** — :func:`geoillum.pipeline.point.evaluate` for each preset: ephemeris of the Sun and
  the Moon, directions, phase, photometry of Sun, Moon and stars, totals (the arrays
  ``geoillum point`` prints, without the xarray wrapping).
* **Sun alone, geoillum** — the ephemeris and local-sky steps for the Sun only: Eq. 1
  (:func:`~geoillum.astro.sun.sun_ecliptic`), Eq. 2–4 (:func:`~geoillum.astro.coordinates.ecliptic_to_equatorial`),
  Algorithm 3 (:func:`~geoillum.astro.coordinates.gmst_deg`), Algorithm 2 in ENU form
  (:func:`~geoillum.astro.coordinates.equatorial_to_enu`) and altitude/azimuth.
* **Sun alone, pvlib** — ``pvlib.solarposition.spa_python(..., how='numpy')`` ("nrel_numpy") on
  the same instants and places (pvlib's default ΔT of 67 s; times built once, outside the timer).

Accuracy: both Sun paths against JPL DE421 topocentric apparent places (Skyfield), on the
rows of ``tests/data/de421_reference.npz`` (built by ``tests/build_de421_reference.py``):
great-circle error of the direction [deg].  pvlib's ``elevation`` (not refracted) is used.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import platform
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "de421_reference.npz"
JD_1950, JD_2050 = 2433282.5, 2469807.5
GOAL_RATIO = 50.0
GOAL_ACCURACY_DEG = 0.02


def inputs(n, seed=1):
    rng = np.random.default_rng(seed)
    jd = rng.uniform(JD_1950, JD_2050, n)
    lat = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    lon = rng.uniform(-180.0, 180.0, n)
    elev = rng.uniform(0.0, 3000.0, n)
    return jd, lat, lon, elev


def geoillum_sun(jd, lat, lon):
    """geoillum's Sun alone: (altitude_deg, azimuth_deg) at (time, place) pairs."""
    from geoillum.astro.coordinates import ecliptic_to_equatorial, enu_to_altaz, equatorial_to_enu, gmst_deg
    from geoillum.astro.sun import sun_ecliptic
    from geoillum.astro.timescale import julian_centuries

    lam, beta, _ = sun_ecliptic(jd)  # Eq. 1
    ra, dec = ecliptic_to_equatorial(lam, beta, julian_centuries(jd))  # Eq. 2-4
    enu = equatorial_to_enu(ra, dec, np.radians(gmst_deg(jd)), lat, lon)  # Algorithms 2-3
    return enu_to_altaz(enu)


def pvlib_times(jd):
    import pandas as pd

    return pd.DatetimeIndex(pd.to_datetime((jd - 2440587.5) * 86400.0, unit="s", utc=True))


def pvlib_sun(times, lat, lon, elev=0.0):
    from pvlib import solarposition

    df = solarposition.spa_python(times, lat, lon, altitude=elev, how="numpy")
    return df["elevation"].to_numpy(), df["azimuth"].to_numpy()


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def separation_deg(alt1, az1, alt2, az2):
    a1, z1, a2, z2 = (np.radians(v) for v in (alt1, az1, alt2, az2))
    v1 = np.stack([np.cos(a1) * np.sin(z1), np.cos(a1) * np.cos(z1), np.sin(a1)])
    v2 = np.stack([np.cos(a2) * np.sin(z2), np.cos(a2) * np.cos(z2), np.sin(a2)])
    c = np.cross(v1, v2, axis=0)
    return np.degrees(np.arctan2(np.sqrt(np.sum(c * c, axis=0)), np.sum(v1 * v2, axis=0)))


def reference(n_acc):
    if REFERENCE.exists():
        with np.load(REFERENCE) as z:
            ref = {k: z[k] for k in z.files}
    else:  # fresh clone without the data file: build it in memory (offline)
        sys.path.insert(0, str(ROOT / "tests"))
        from build_de421_reference import build

        ref = build(n_acc)
    return {k: (v[:n_acc] if np.ndim(v) else v) for k, v in ref.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="(time, place) pairs (default 10^6)")
    ap.add_argument("--pvlib-n", type=int, default=None, help="pairs for pvlib (default: --n)")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs, best kept (default 3)")
    ap.add_argument("--accuracy-n", type=int, default=2000, help="DE421 rows for the accuracy columns")
    args = ap.parse_args(argv)

    from geoillum.pipeline.point import evaluate
    from geoillum.config.scene import resolve_scene

    n = args.n
    n_pv = args.pvlib_n or n
    jd, lat, lon, elev = inputs(n)
    rows = []

    # ---- accuracy (subsample vs DE421) -------------------------------------------
    ref = reference(args.accuracy_n)
    alt_g, az_g = geoillum_sun(ref["jd_ut1"], ref["lat"], ref["lon"])
    err_g = separation_deg(alt_g, az_g, ref["sun_alt_app"], ref["sun_az_app"])
    alt_p, az_p = pvlib_sun(pvlib_times(ref["jd_ut1"]), ref["lat"], ref["lon"], ref["elevation_m"])
    err_p = separation_deg(alt_p, az_p, ref["sun_alt_app"], ref["sun_az_app"])

    # ---- full chain ----------------------------------------------------------------
    for preset in ("undeger2009", "planning"):
        scene = resolve_scene(preset)
        evaluate(scene, jd[:1000], lat[:1000], lon[:1000], elev[:1000])  # warm-up (imports, tables)
        t = best_of(lambda: evaluate(scene, jd, lat, lon, elev), args.repeat)
        rows.append((f"full chain, `{preset}` (`point.evaluate`)", n, t, None))

    # ---- Sun alone -------------------------------------------------------------------
    geoillum_sun(jd[:1000], lat[:1000], lon[:1000])
    t_g = best_of(lambda: geoillum_sun(jd, lat, lon), args.repeat)
    times = pvlib_times(jd[:n_pv])
    pvlib_sun(times[:1000], lat[:1000], lon[:1000])
    t_p = best_of(lambda: pvlib_sun(times, lat[:n_pv], lon[:n_pv]), max(1, min(args.repeat, 2)))
    rate_p = n_pv / t_p
    rows.append(("Sun alone, geoillum (Eq. 1-4, Alg. 2-3)", n, t_g, err_g))
    rows.append(("Sun alone, pvlib `spa_python(how='numpy')`", n_pv, t_p, err_p))

    print(f"# geoillum point benchmark\n\n{platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} logical CPUs (load {os.getloadavg()[0]:.2f}), Python {platform.python_version()}, "
          f"numpy {np.__version__}; best of {args.repeat}; accuracy on {len(ref['jd_ut1'])} DE421 rows "
          f"(1950–2050, apparent topocentric)\n")
    print("| path | pairs | time [s] | rate [pairs/s] | × pvlib | p50 [deg] | p99 [deg] | max [deg] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, npairs, t, err in rows:
        rate = npairs / t
        acc = (f"{np.median(err):.4f} | {np.percentile(err, 99):.4f} | {np.max(err):.4f}" if err is not None
               else "– | – | –")
        print(f"| {name} | {npairs:,} | {t:.3f} | {rate:,.0f} | {rate / rate_p:.1f} | {acc} |")
    ratio = (n / t_g) / rate_p
    ok = ratio >= GOAL_RATIO and np.percentile(err_g, 99) <= GOAL_ACCURACY_DEG
    print(f"\nSun alone: geoillum is {ratio:.1f}× pvlib's rate at p99 {np.percentile(err_g, 99):.4f}° "
          f"(goal ≥ {GOAL_RATIO:.0f}× at ≤ {GOAL_ACCURACY_DEG}°): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
