"""Rules of the compiled scene (geoillum.pipeline) that the outputs alone do not show:

* registering stages: in order (``before``, or last), builders without a name, and undone
  completely by ``unregister_stage`` (no stage, no option, no accuracy family left);
* a stage's negligibility is judged against the light of the *other* stages (its own light is
  no floor for itself);
* each source's direction is computed once per timestep, the sky light reusing it;
* the units a stage declares for a channel are the units the exports write (io.cf.units_for).
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.config.options import OPTIONS, Option
from geoillum.errors import InputError
from geoillum.io.cf import units_for
from geoillum.pipeline import LIGHT_STAGES, compile_scene, engine, register_stage, unregister_stage
from geoillum.pipeline import plan as plan_module
from geoillum.pipeline.effects import Sky, Stars
from geoillum.pipeline.stages import STAGE_ACCURACY, LightStage
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

NOON = float(julian_date(2026, 6, 21, 11, 0, 0.0))  # 46°N 8°E: the Sun ~67° up


class _Glow(LightStage):
    """A do-nothing diffuse stage for the registry tests (never planned: no scene calls for it)."""

    def __init__(self, name):
        self.name = name


def _builder(name, option_key):
    def build(scene, built):
        return _Glow(name) if scene[option_key] else None
    return build


def test_stages_register_in_order_and_unregister_completely():
    first, second = _builder("glow_a", "glow_a.on"), _builder("glow_b", "glow_b.on")
    opts_a = [Option("glow_a.on", "bool", False, "toy A", paper=False)]
    opts_b = [Option("glow_b.on", "bool", False, "toy B", paper=False)]
    rows = ("glow_a", lambda quick=True: [])
    register_stage(first, options=opts_a, before="stars", accuracy=rows)
    register_stage(second, options=opts_b)  # no ``before``: last; ``first`` has no stage_name
    try:
        assert LIGHT_STAGES.index(first) == LIGHT_STAGES.index(next(b for b in LIGHT_STAGES
                                                                    if getattr(b, "stage_name", "") == "stars")) - 1
        assert LIGHT_STAGES[-1] is second
        names = [s.name for s in compile_scene(resolve_scene("planning", {"glow_a.on": True, "glow_b.on": True})).light]
        assert names[-3:] == ["glow_a", "stars", "glow_b"]
        assert "glow_a" in STAGE_ACCURACY and "glow_a.on" in OPTIONS
    finally:
        unregister_stage(first, options=opts_a, accuracy=rows)
        unregister_stage(second, options=opts_b)
    assert first not in LIGHT_STAGES and second not in LIGHT_STAGES
    assert "glow_a" not in STAGE_ACCURACY and "glow_a.on" not in OPTIONS and "glow_b.on" not in OPTIONS
    with pytest.raises(InputError, match="glow_a"):
        resolve_scene("planning", {"glow_a.on": True})
    assert [s.name for s in compile_scene(resolve_scene("planning")).light] == ["sun", "moon", "sky", "stars"]


class _RecordingContext(plan_module.PlanContext):
    def floor_lux(self, asking):
        self.asked.append(asking)
        return super().floor_lux(asking)


@pytest.mark.parametrize("stage_name, part", [("sky", "sun.sky"), ("sky", "moon.sky"), ("stars", "stars")])
def test_a_stage_is_judged_against_the_other_stages_light(stage_name, part):
    """The floor a term is compared with excludes the term's own stage: the airglow is no floor
    for the stars, and the day sky is none for the Moon's sky term (both are summed into one
    sky before rounding)."""
    pipeline = compile_scene(resolve_scene("planning", {"terrain.sky_view": False}))
    stage = pipeline.stage(stage_name)
    assert isinstance(stage, (Sky, Stars))
    from geoillum.astro.ephemeris import compute_ephemeris

    e = compute_ephemeris(np.array([NOON])).at(0)
    ctx = _RecordingContext(pipeline, e, np.array([[46.0]]), np.array([[8.0]]), 0.01, diffuse=["sun.sky"])
    ctx.asked = []
    stage.decide(ctx, part)
    assert ctx.asked == [stage]
    own = stage.floor_lux(ctx)
    others = sum(s.floor_lux(ctx) for s in pipeline.light if s is not stage)
    assert ctx.floor_lux(stage) == others and (own > 0.0)  # its own light is there, and left out


def test_each_source_direction_is_computed_once_per_timestep(monkeypatch):
    """At noon with twilight on, the Sun's direct light and its sky term share one direction."""
    calls = []
    real = engine.directions

    def counting(terrain, eph, source, scene, **kw):
        calls.append(source)
        return real(terrain, eph, source, scene, **kw)

    monkeypatch.setattr(engine, "directions", counting)
    dem = make_dem(np.full((8, 8), 500.0), west_deg=8.0, north_deg=46.0)
    scene = resolve_scene("planning", {"moon.enabled": False, "stars.enabled": False})
    lit = light_dem(dem, scene, np.array([NOON]))
    tp = lit.plan.timesteps[0]
    assert "sun" in tp.sources and "sun.sky" in tp.diffuse, tp.describe()
    assert calls == ["sun"]


@pytest.mark.parametrize("options", [{}, {"terrain.shadows": True}, {"twilight.enabled": False}])
@pytest.mark.parametrize("preset", ["undeger2009", "planning"])
def test_declared_channel_units_are_the_exported_units(preset, options):
    for ch in compile_scene(resolve_scene(preset, options)).channels:
        assert ch.units == units_for(ch.name), ch


def test_unregistering_twice_or_what_was_never_registered_is_harmless():
    """Unregistering is idempotent: a second call (or one for options and an accuracy family that
    were never added) leaves the registry as it is, raising nothing."""
    build = _builder("glow_c", "glow_c.on")
    opts = [Option("glow_c.on", "bool", False, "toy C", paper=False)]
    before = list(LIGHT_STAGES)
    register_stage(build, options=opts)
    unregister_stage(build, options=opts, accuracy=("glow_c", None))  # no family was registered
    unregister_stage(build, options=opts, accuracy=("glow_c", None))
    assert LIGHT_STAGES == before and "glow_c.on" not in OPTIONS and "glow_c" not in STAGE_ACCURACY


@pytest.mark.parametrize("time", ["2026-12-24T16:45:00Z", "2026-12-24T12:00:00Z"])
def test_the_point_terms_add_up_to_the_total(time):
    """Every light stage reports its horizontal term at a point, the sky stage included, and the
    terms are the total (so no stage adds light that no column shows)."""
    import geoillum

    ds = geoillum.illuminate_point(time, 46.5, 8.0, preset="planning")
    parts = sum(float(ds[f"{s}.horizontal_lux"][0]) for s in ("sun", "moon", "stars", "sky"))
    assert float(ds["sky.horizontal_lux"][0]) > 0.0
    assert parts == pytest.approx(float(ds["total_horizontal_lux"][0]), rel=1e-12)
