"""A night planning layer: the night of 2026-12-24 (full Moon) on the built-in DEM, every 30 min,
with cast shadows; the night summary (hours below 0.01 lux) and the event map (when the Moon
first lights each cell over the terrain) written as Cloud-Optimized GeoTIFFs and opened back
with rasterio, as a GIS would.

    .venv/bin/python examples/night_layer.py [--out DIR] [--small]
"""
import pathlib

import numpy as np
import rasterio

import geoillum
from geoillum.config import validate_mapping
from geoillum.pipeline.job import run_job

from _common import arguments, dem_spec, plan_map

args = arguments(__doc__.splitlines()[0])
out = pathlib.Path(args.out).resolve()
cfg = validate_mapping({
    "dem": dem_spec(args.small),
    "times": {"night_of": "2026-12-24", "step": "30min" if not args.small else "2h"},
    "scene": {"preset": "planning", "terrain": {"shadows": True}},
    "output": {"path": str(out / "night_layer.exr"), "summary": {"thresholds_lux": [0.01, 0.1], "events": True},
               "geotiff": True},
})
run_job(cfg, progress=False)
ds = geoillum.open_stack(out / "night_layer.exr")
hours = ds["summary.hours_below_0.01lux"]
cog = out / "night_layer_geotiff" / "night_layer_summary.hours_below_0.01lux.tif"  # the run's COG export
with rasterio.open(cog) as src:
    print(f"{cog.name}: {src.width}x{src.height}, {src.crs.to_string()}, units {src.units[0]}, "
          f"{float(np.nanmin(src.read(1))):.1f} .. {float(np.nanmax(src.read(1))):.1f} h below 0.01 lux")
plan_map(hours.values, ds, out / "night_hours_below.png", title="hours below 0.01 lux, night of 2026-12-24",
         units="hours below 0.01 lux [h]", log=False)
# the event map: local time (EST, UTC−5) at which the Moon first lights each cell over the terrain
epoch = np.datetime64(ds["summary.moon.first_direct_min"].attrs["events_epoch_utc"].rstrip("Z"))  # the layer says
first = ds["summary.moon.first_direct_min"].values
clock_h = ((epoch - np.datetime64("2026-12-24T05:00")) / np.timedelta64(1, "h")) + first / 60.0  # h after 00:00 EST
plan_map(np.where(np.isfinite(first), clock_h, np.nan), ds, out / "night_moon_first_light.png",
         title="first direct moonlight over the terrain, night of 2026-12-24 (EST)",
         units="first direct moonlight [h of the day, EST]", log=False)
print(f"the Moon first lights the cells between {np.nanmin(clock_h):.2f} and {np.nanmax(clock_h):.2f} h EST; "
      f"{np.isnan(first).mean() * 100:.1f} % of the cells never see it")
