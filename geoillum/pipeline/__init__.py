"""The pipeline: the scene compiled into stages (:mod:`.stages`, :mod:`.light`) that the plan
prunes per timestep and the engine, the point chain and the exports read."""
from .stages import (LIGHT_STAGES, Atmosphere, Channel, Directions, Disabled, LightStage, Pipeline, TerrainPlan, as_pipeline, compile_scene, register_stage, unregister_stage)

__all__ = ["LIGHT_STAGES", "Atmosphere", "Channel", "Directions", "Disabled", "LightStage", "Pipeline",
           "TerrainPlan", "as_pipeline", "compile_scene", "register_stage", "unregister_stage"]
