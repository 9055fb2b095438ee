"""CONTRIBUTING.md's "How to add an effect", run as written: its toy stage (a city's sky glow) is
registered at run time, then pruned, planned, run on a raster and on points, exported and
measured in the accuracy study, with no other module changed.

References: the sky glow is a diffuse source of known horizontal illuminance E, so a plane of
slope S gets E·(1 + cos S)/2 (an isotropic sky, no obstruction) and a point's horizontal total
grows by exactly E; the exported EXR is read back with OpenImageIO through ``open_stack``.
"""
from __future__ import annotations

import pathlib
import re
import textwrap

import numpy as np
import pytest

import geoillum
from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.pipeline import compile_scene, stages as stages_module
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

CONTRIBUTING = pathlib.Path(__file__).resolve().parents[1] / "CONTRIBUTING.md"
GLOW_LUX = 0.002  #: a suburban sky glow, about twice the airglow background [lux]
MIDNIGHT = float(julian_date(2026, 12, 24, 5, 0, 0.0))  # 00:00 local in Tennessee (UTC−5)
NOON = float(julian_date(2026, 6, 21, 17, 30, 0.0))


def _walkthrough_code() -> str:
    text = CONTRIBUTING.read_text()
    section = text[text.index("## How to add an effect"):]
    return textwrap.dedent(re.search(r"```python\n(.*?)```", section, flags=re.S).group(1))


def _accuracy_rows(quick=True):
    """The toy's accuracy row: its raster on a 30° slope against E·(1 + cos S)/2."""
    import time

    from geoillum.accuracy.common import Row

    slope = 30.0
    z = np.tile(np.arange(16) * 30.0 * np.tan(np.radians(slope)), (16, 1))
    dem = make_dem(z, west_deg=440_000.0, north_deg=4_050_000.0, dx_deg=30.0, dy_deg=30.0, crs="EPSG:32616")
    scene = resolve_scene("planning", {"skyglow.horizontal_lux": GLOW_LUX, "terrain.shadows": False})
    t0 = time.perf_counter()
    lit = light_dem(dem, scene, np.array([MIDNIGHT]))
    seconds = time.perf_counter() - t0
    from geoillum.terrain import cell_geometry

    got = lit.channels["skyglow.lux"][0, 2:-2, 2:-2].astype(np.float64)
    # the ground slope: the rise per column over PROJ's ground spacing (UTM's scale factor included)
    dx_m = np.asarray(cell_geometry(dem)["dx_m"].values)[2:-2, 2:-2]
    want = GLOW_LUX * (1.0 + np.cos(np.arctan(30.0 * np.tan(np.radians(slope)) / dx_m))) / 2.0
    return [Row("skyglow", "constant glow, isotropic", "E (1 + cos S)/2 on a 30° slope",
                float(np.max(np.abs(got / want - 1.0))), "1", "max", seconds, "timestep")]


@pytest.fixture
def skyglow():
    """Register the walk-through's stage (and the accuracy family) for one test, then remove it."""
    ns: dict = {}
    exec(compile(_walkthrough_code(), str(CONTRIBUTING), "exec"), ns)
    builder = ns["build_skyglow"]
    opts = [geoillum.config.options.OPTIONS["skyglow.horizontal_lux"]]
    stages_module.register_stage(builder, options=opts, before="stars", accuracy=("skyglow", _accuracy_rows))
    yield ns
    stages_module.unregister_stage(builder, options=opts, accuracy=("skyglow", _accuracy_rows))


def _plan(scene, jd, dem):
    lit = light_dem(dem, scene, np.array([jd]))
    return lit, lit.plan.timesteps[0]


def _flat():
    return make_dem(np.full((12, 12), 300.0), west_deg=-84.3, north_deg=36.6)


def test_the_toy_stage_is_pruned_planned_and_run(skyglow):
    # pruned: without the option the scene does not call for it, so it is no stage and no channel
    off = compile_scene(resolve_scene("planning"))
    assert off.stage("skyglow") is None and "skyglow.lux" not in [c.name for c in off.channels]
    scene = resolve_scene("planning", {"skyglow.horizontal_lux": GLOW_LUX})
    on = compile_scene(scene)
    names = [s.name for s in on.light]
    assert names.index("skyglow") == names.index("stars") - 1  # registered before the stars
    assert {c.name: c.units for c in on.channels}["skyglow.lux"] == "lux"
    # planned and run at midnight: in the timestep plan, in its channel and in the total
    lit, tp = _plan(scene, MIDNIGHT, _flat())
    assert "skyglow" in tp.diffuse, tp.describe()
    glow = lit.channels["skyglow.lux"][0]
    np.testing.assert_allclose(glow, GLOW_LUX, rtol=1e-6)  # flat ground: the horizontal value
    base = light_dem(_flat(), resolve_scene("planning"), np.array([MIDNIGHT])).channels["total.lux"][0]
    np.testing.assert_allclose(lit.channels["total.lux"][0] - base, GLOW_LUX, rtol=1e-3)
    assert lit.stages.calls["light.skyglow"] == 1
    # at noon a micro-lux glow is below float32 precision of the day sky on every cell: skipped,
    # never run, and its channel is NaN ("not computed") in the job's parts
    faint = resolve_scene("planning", {"skyglow.horizontal_lux": 1e-6})
    lit, tp = _plan(faint, NOON, _flat())
    assert "skyglow" in tp.negligible and "light.skyglow" not in lit.stages.calls, tp.describe()


def test_the_toy_stage_runs_on_points(skyglow):
    base = geoillum.illuminate_point("2026-12-24T05:00:00Z", 36.6, -84.2, preset="planning")
    glow = geoillum.illuminate_point("2026-12-24T05:00:00Z", 36.6, -84.2, preset="planning",
                                     options={"skyglow.horizontal_lux": GLOW_LUX})
    assert float(glow["total_horizontal_lux"][0]) == pytest.approx(float(base["total_horizontal_lux"][0]) + GLOW_LUX,
                                                                   rel=1e-12)


def test_the_toy_stage_is_exported_and_measured(skyglow, tmp_path):
    from geoillum.accuracy.study import run_study
    from geoillum.config import load_config
    from geoillum.pipeline.job import run_job

    cfg = tmp_path / "glow.yaml"
    cfg.write_text(textwrap.dedent("""\
        dem: builtin:jacksboro
        times: ["2026-12-24T05:00:00Z"]
        scene: {preset: planning, skyglow: {horizontal_lux: 0.002}}
        output:
          path: out/stack.exr
        """))
    run_job(load_config(cfg), progress=False)
    ds = geoillum.open_stack(tmp_path / "out" / "stack.exr")
    assert "skyglow.lux" in ds.data_vars
    assert float(np.nanmin(ds["skyglow.lux"].values)) > 0.5 * GLOW_LUX  # a diffuse source: ≥ half on any slope
    assert float(np.nanmax(ds["skyglow.lux"].values)) <= GLOW_LUX * (1 + 1e-6)
    study = run_study(quick=True, families=["skyglow"])
    (row,) = study.family("skyglow")
    assert row.error < 1e-6, row
