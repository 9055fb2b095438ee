"""Moonlight as a predictor: hourly horizontal illuminance at a point for a month, to CSV (for
ecologists' models of nocturnal activity).

    .venv/bin/python examples/point_series.py [--out DIR] [--small]
"""
import csv
import pathlib

import numpy as np

import geoillum

from _common import arguments

args = arguments(__doc__.splitlines()[0])
out = pathlib.Path(args.out).resolve()
out.mkdir(parents=True, exist_ok=True)
days = 3 if args.small else 30
times = np.datetime64("2026-12-01T00:00") + np.arange(24 * days) * np.timedelta64(1, "h")
ds = geoillum.illuminate_point(times, 36.6, -84.2, preset="planning")
path = out / "moonlight_series.csv"
with open(path, "w", newline="") as fh:
    w = csv.writer(fh)
    w.writerow(["time_utc", "moon_altitude_deg", "moon_illuminated_fraction", "moon_horizontal_lux",
                "sky_horizontal_lux", "total_horizontal_lux"])
    for i in range(ds.sizes["time"]):
        w.writerow([str(ds["time_utc"].values[i]), f"{float(ds['moon.altitude_deg'][i]):.3f}",
                    f"{float(ds['moon.illuminated_fraction'][i]):.4f}", f"{float(ds['moon.horizontal_lux'][i]):.6g}",
                    f"{float(ds['sky.horizontal_lux'][i]):.6g}", f"{float(ds['total_horizontal_lux'][i]):.6g}"])
night = ds["sun.altitude_deg"].values < -18
print(f"wrote {path}: {ds.sizes['time']} hours; at astronomical night the Moon gives "
      f"{float(np.max(ds['moon.horizontal_lux'].values[night])):.3f} lux at most")
