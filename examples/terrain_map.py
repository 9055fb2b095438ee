"""A daytime terrain illumination map: total lux on the built-in DEM at a winter noon, with the
sky light of the `planning` preset (cells in cast shadow get the sky, not starlight).

    .venv/bin/python examples/terrain_map.py [--out DIR] [--small]

Writes the EXR stack, a GeoTIFF per layer (QGIS opens them) and a plan map PNG.
"""
import pathlib

import geoillum
from geoillum.config import validate_mapping
from geoillum.pipeline.job import run_job

from _common import arguments, dem_spec, plan_map

args = arguments(__doc__.splitlines()[0])
out = pathlib.Path(args.out).resolve()
cfg = validate_mapping({
    "dem": dem_spec(args.small),
    "times": ["2026-12-21T17:30:00Z"],  # 12:30 local (UTC−5)
    "scene": {"preset": "planning", "terrain": {"shadows": True}},
    "output": {"path": str(out / "terrain_map.exr"), "geotiff": True, "layers": ["sun.lux", "sky.lux", "total.lux"]},
})
summary = run_job(cfg, progress=False)
ds = geoillum.open_stack(out / "terrain_map.exr")
total = ds["total.lux"].isel(time=0)
png = plan_map(total.values, ds, out / "terrain_map.png", title="total illuminance, 2026-12-21 12:30 EST (planning)",
               units="total illuminance [lux]")
print(f"total lux {float(total.min()):.0f} .. {float(total.max()):.0f}; sky light in the shadows "
      f"≥ {float(ds['sky.lux'].min()):.0f} lux; wrote {png}")
