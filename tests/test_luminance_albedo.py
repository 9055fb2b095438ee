"""Eq. 21 with a per-cell albedo raster: R = E_DV · K_norm / π, summed over the sources.

MODEL-NOTES (Eq. 21): ``R = E_DV·K_norm/π`` is the reflected luminance in cd/m², summed over
the Sun, the Moon and the stars.  A run with ``scene.surface.albedo: albedo.tif`` whose K varies
from cell to cell (no symmetry, so a transposed or flipped raster shows) must write, in every
cell, luminance = K(cell) · total.lux / π — with K read here from the raster by rasterio and π
from the math module, not from geoillum's luminance function — while total.lux itself does not
depend on the albedo at all.
"""
from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import synthetic_dems as sd
from geoillum.cli import main

pytest.importorskip("OpenImageIO")
NY, NX = 14, 19
CELL = 3.0 / 3600.0
WEST, NORTH = 8.0, 46.6
TIMES = "[2026-06-21T07:00:00Z, 2026-06-21T12:00:00Z, 2026-03-26T21:00:00Z]"  # low Sun, high Sun, Moon
FLOAT32_REL = 2.0 ** -22  #: float32 products: E and R are written as float32 (round to nearest)


def _albedo():
    i, j = np.mgrid[0:NY, 0:NX]
    return (0.04 + 0.96 * (((3 * i + 7 * j + i * j) % 13) / 12.0)).astype(np.float32)  # in (0, 1]


def _run(folder, albedo):
    sd.geographic_tile(folder / "dem.tif", sd.terrain(NY, NX, seed=11), west_deg=WEST, north_deg=NORTH, cell_deg=CELL)
    (folder / "run.yaml").write_text(textwrap.dedent(f"""\
        dem: dem.tif
        times: {TIMES}
        scene: {{preset: undeger2009, surface: {{albedo: {albedo}}}, skip_negligible: false}}
        output: {{path: out/stack.exr, layers: [sun.lux, moon.lux, stars.lux, total.lux, luminance]}}
        """), encoding="utf-8")
    assert main(["run", str(folder / "run.yaml"), "--no-progress"]) == 0
    from geoillum import open_stack

    return open_stack(folder / "out" / "stack.exr").load()


def test_luminance_is_albedo_times_illuminance_over_pi(tmp_path):
    import rasterio

    k = _albedo()
    (tmp_path / "a").mkdir()
    (tmp_path / "one").mkdir()
    sd.geographic_tile(tmp_path / "a" / "albedo.tif", k, west_deg=WEST, north_deg=NORTH, cell_deg=CELL)
    with rasterio.open(tmp_path / "a" / "albedo.tif") as src:
        k_file = src.read(1).astype(np.float64)
    assert np.ptp(k_file) > 0.9 and not np.array_equal(k_file, k_file[::-1]) and not np.array_equal(k_file, k_file[:, ::-1])
    ds = _run(tmp_path / "a", "albedo.tif")
    white = _run(tmp_path / "one", 1.0)
    e = ds["total.lux"].values.astype(np.float64)
    r = ds["luminance"].values.astype(np.float64)
    assert e.shape == (3, NY, NX) and np.all(e > 0)
    # the sum over the sources (Eq. 21: "sum over the Sun, the Moon and the stars")
    parts = sum(ds[c].values.astype(np.float64) for c in ("sun.lux", "moon.lux", "stars.lux"))
    np.testing.assert_allclose(e, parts, rtol=4 * FLOAT32_REL)
    assert float(ds["moon.lux"].values[2].max()) > 0.01 and float(ds["sun.lux"].values[1].min()) > 1e3
    # Eq. 21 per cell, with this raster's K
    np.testing.assert_allclose(r, k_file[None] * e / math.pi, rtol=4 * FLOAT32_REL, atol=0)
    # the albedo is a property of the reflection only: the illuminance is that of a white scene
    np.testing.assert_array_equal(e, white["total.lux"].values.astype(np.float64))
    np.testing.assert_allclose(white["luminance"].values, e / math.pi, rtol=4 * FLOAT32_REL)
