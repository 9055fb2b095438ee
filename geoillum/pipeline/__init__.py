"""The pipeline: the scene compiled into stages (:mod:`.stages`; the built-in light stages in
:mod:`.effects`) that the plan (:mod:`.plan`) prunes per timestep, the engine (:mod:`.engine`) runs
on blocks and the point chain (:mod:`.point`) on points; the raster job (:mod:`.job`) drives them."""
from .stages import (LIGHT_STAGES, NEGLIGIBLE, Atmosphere, Channel, Directions, Disabled, LightStage, Pipeline,
                     TerrainPlan, as_pipeline, compile_scene, half_ulp32, register_stage, unregister_stage)
from . import effects  # noqa: E402,F401  (registers the built-in light stages)

__all__ = ["LIGHT_STAGES", "NEGLIGIBLE", "Atmosphere", "Channel", "Directions", "Disabled", "LightStage", "Pipeline",
           "TerrainPlan", "as_pipeline", "compile_scene", "half_ulp32", "register_stage", "unregister_stage"]
