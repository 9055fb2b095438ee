"""Precision knobs: float32 vs float64 rasters, EXR half vs float storage.

References: the same computation in float64 (for float32) and the float32 raster before
writing (for the EXR pixel types, read back with OpenImageIO).
"""
from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from .common import Row, Skipped, best_time

SUN_ENU = np.array([0.55, -0.72, np.sin(np.radians(15.0))])  #: a low afternoon Sun (unnormalised here)
SUN_ENU = SUN_ENU / np.linalg.norm(SUN_ENU)
E_DN_LUX = 60000.0


def _lambert(z, dx, dy, dtype):
    from ..terrain import normals_array

    ne, nn, nu = normals_array(z.astype(dtype), dx, dy, out_dtype=dtype)[:3]
    cos_t = ne * dtype(SUN_ENU[0]) + nn * dtype(SUN_ENU[1]) + nu * dtype(SUN_ENU[2])
    return dtype(E_DN_LUX) * np.maximum(cos_t, dtype(0.0))


def raster_rows(*, quick: bool) -> list[Row]:
    from ..pipeline.job import load_dem
    from ..terrain import cell_geometry

    dem = load_dem("builtin:jacksboro")
    g = cell_geometry(dem)
    z = np.asarray(dem.values, dtype=np.float64)
    dx = np.asarray(g["dx_m"].values).reshape(-1, 1)
    dy = np.asarray(g["dy_m"].values).reshape(-1, 1)
    ref = _lambert(z, dx, dy, np.float64)
    out = []
    for dtype in (np.float64, np.float32):
        got = _lambert(z, dx, dy, dtype).astype(np.float64)
        lit = ref > 1.0
        rel = float(np.max(np.abs(got[lit] / ref[lit] - 1.0))) if lit.any() else 0.0
        sec = best_time(lambda: _lambert(z, dx, dy, dtype), repeat=3) * 1e6 / z.size
        out.append(Row("precision", f"rasters {np.dtype(dtype).name}", "float64 pipeline", 100 * rel, "%",
                       "max relative lux", sec, "10⁶ cells", f"normals + Eq. 20 on {z.shape[0]}×{z.shape[1]} cells, "
                       f"max |Δ| {np.max(np.abs(got - ref)):.3g} lx"))
    return out


def exr_rows(*, quick: bool) -> tuple[list[Row], list[Skipped]]:
    try:
        import OpenImageIO as oiio  # noqa: F401

        from ..io.exr import Georef, open_stack, write_part_file
    except Exception as exc:
        return [], [Skipped("EXR", f"OpenImageIO unavailable: EXR rows skipped ({exc})")]
    from ..pipeline.job import load_dem

    dem = load_dem("builtin:jacksboro")
    z = np.asarray(dem.values, dtype=np.float64)
    # a moonlit night: 1 mlx (the night background) to 0.2 lx, inside half's normal range (≥ 6.1e-5)
    rng = np.random.default_rng(6)
    night = (0.2 * (0.5 + 0.5 * np.sin(z / 50.0)) + 1e-3 * (1.0 + rng.random(z.shape))).astype(np.float32)
    georef = Georef.from_dem(dem)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for ptype in ("float", "half"):
            path = os.path.join(tmp, f"night_{ptype}.exr")

            def write():
                write_part_file(path, "2026-12-24T22:00:00Z", {"total.lux": night}, georef=georef, pixel_type=ptype)

            t0 = time.perf_counter()
            write()
            sec = min(time.perf_counter() - t0, best_time(write, repeat=2))
            back = np.asarray(open_stack(path)["total.lux"].values, dtype=np.float64).reshape(night.shape)
            rel = float(np.max(np.abs(back / night - 1.0)))
            size = os.path.getsize(path)
            out.append(Row("EXR", f"EXR {ptype}", "float32 raster before writing", 100 * rel, "%",
                           "max relative lux", sec, "write (344×403, zip)", f"file {size / 1024:.0f} KiB; "
                           "half holds ≤ 65504 lx: daylight channels are kept float by the job"))
    return out, []
