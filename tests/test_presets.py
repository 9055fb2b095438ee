"""Presets a user can see and shipped examples that teach the right one (issue 15):

* ``geoillum presets`` lists every option of the registry with its value in every preset (the
  registry itself is the reference: geoillum.config.options);
* every shipped config whose run has daylight has sky light in its scene: with ``undeger2009``
  (no sky light) a cell in a cast shadow at noon would get only starlight.
"""
from __future__ import annotations

import json
import pathlib

import pytest

from geoillum.config.options import OPTIONS, PRESETS, defaults_for

CONFIGS = pathlib.Path(__file__).resolve().parents[1] / "configs"
SHARED = pathlib.Path(__file__).resolve().parents[2] / "shared"


def test_presets_lists_every_option_in_every_preset(capsys):
    from geoillum.cli import main

    assert main(["presets", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["presets"]) == set(PRESETS) and set(doc["options"]) == set(OPTIONS)
    for key, o in doc["options"].items():
        assert o["values"] == {p: json.loads(json.dumps(defaults_for(p)[key], default=str)) for p in PRESETS}, key
    assert main(["presets"]) == 0
    table = capsys.readouterr().out
    assert all(key in table for key in OPTIONS) and "undeger2009" in table and "planning" in table


@pytest.mark.parametrize("name", sorted(p.name for p in CONFIGS.glob("*.yaml")))
def test_shipped_configs_with_daylight_have_sky_light(name):
    from geoillum.config import load_config
    from geoillum.pipeline import compile_scene
    from geoillum.pipeline.engine import Stages
    from geoillum.pipeline.job import start_job

    cfg = load_config(CONFIGS / name, check_files=False)
    if any(not p.startswith("builtin:") and not pathlib.Path(p).exists() for p in cfg.dem_paths):
        pytest.skip(f"{name}: its DEM is in ../shared, absent here (a user's fresh clone)")
    cfg = load_config(CONFIGS / name)
    js = start_job(cfg, Stages(), dry_run=True)
    daylight = any("sun" in tp.sources for tp in js.plan.timesteps)
    if daylight:
        assert compile_scene(cfg.scene).stage("sky") is not None, f"{name} lights daytime without sky light"
