"""Every script in examples/ runs on a small crop of the built-in DEM and does what it says
(issue 15): each writes its outputs, and what it prints is checked against its own files."""
from __future__ import annotations

import csv
import pathlib
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("*.py") if not p.stem.startswith("_"))


def _run(name, out):
    r = subprocess.run([sys.executable, str(ROOT / "examples" / f"{name}.py"), "--out", str(out), "--small"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_every_example_is_tested():
    assert set(EXAMPLES) == {"terrain_map", "night_layer", "point_series", "accuracy_tradeoff", "distributed_run"}


def test_terrain_map(tmp_path):
    import rasterio

    out = _run("terrain_map", tmp_path)
    assert (tmp_path / "terrain_map.png").stat().st_size > 10_000
    tifs = sorted((tmp_path / "terrain_map_geotiff").glob("*total.lux*.tif"))
    with rasterio.open(tifs[0]) as src:
        total = src.read(1)
        assert src.crs.to_epsg() == 4326
    assert np.nanmin(total) > 1000.0  # winter noon with sky light: no cell left to starlight
    assert "sky light in the shadows" in out


def test_night_layer_writes_a_cog_a_gis_opens(tmp_path):
    import rasterio

    out = _run("night_layer", tmp_path)
    cog = tmp_path / "night_layer_geotiff" / "night_layer_summary.hours_below_0.01lux.tif"
    with rasterio.open(cog) as src:
        assert src.driver == "GTiff" and src.crs.to_epsg() == 4326 and src.units[0] == "h"
        assert src.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        hours = src.read(1)
    assert np.nanmax(hours) <= 14.0 and "h below 0.01 lux" in out


def test_point_series_csv(tmp_path):
    out = _run("point_series", tmp_path)
    with open(tmp_path / "moonlight_series.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 72 and "72 hours" in out
    total = np.array([float(r["total_horizontal_lux"]) for r in rows])
    moon = np.array([float(r["moon_horizontal_lux"]) for r in rows])
    assert np.all(total >= moon) and moon.max() > 0.0


def test_accuracy_tradeoff(tmp_path):
    out = _run("accuracy_tradeoff", tmp_path)
    assert "kastenyoung1989" in out and (tmp_path / "accuracy_tradeoff.md").exists()


def test_distributed_run_is_bit_identical(tmp_path):
    out = _run("distributed_run", tmp_path)
    assert "bit-identical to one process" in out
