"""A night planning layer: the night of 2026-12-24 (full Moon) on the built-in DEM, every 30 min,
with cast shadows; the night summary (hours below 0.01 lux, the darkest total) written as a
Cloud-Optimized GeoTIFF and opened back with rasterio, as a GIS would.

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
    "output": {"path": str(out / "night_layer.exr"), "summary": {"thresholds_lux": [0.01, 0.1]}},
})
run_job(cfg, progress=False)
ds = geoillum.open_stack(out / "night_layer.exr")
hours = ds["summary.hours_below_0.01lux"]
cog = out / "night_hours_below_0.01lux.tif"
a, b, c, d, e, f = (float(v) for v in ds["spatial_ref"].attrs["GeoTransform"].split())
with rasterio.open(cog, "w", driver="COG", width=hours.shape[1], height=hours.shape[0], count=1, dtype="float32",
                   crs=ds["spatial_ref"].attrs["crs_wkt"], transform=rasterio.Affine(b, c, a, e, f, d),
                   nodata=np.nan) as dst:
    dst.write(np.asarray(hours.values, dtype=np.float32), 1)
    dst.update_tags(1, units="h", long_name=hours.name)
with rasterio.open(cog) as src:
    print(f"{cog.name}: {src.width}x{src.height}, {src.crs.to_string()}, units {src.tags(1)['units']}, "
          f"{float(np.nanmin(src.read(1))):.1f} .. {float(np.nanmax(src.read(1))):.1f} h below 0.01 lux")
plan_map(hours.values, ds, out / "night_hours_below.png", title="hours below 0.01 lux, night of 2026-12-24",
         units="hours below 0.01 lux [h]", log=False)
