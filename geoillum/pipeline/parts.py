"""What a run's parts hold and when they can be reused: the fingerprint of everything that
changes an output byte, whether a finished stack is already in place, the channels of a
timestep part (constant planes for skipped stages) and its header attributes."""
from __future__ import annotations

import hashlib
import json

import numpy as np

from .. import __version__
from ..config.scene import Scene
from ..errors import InputError
from ..io import safety
from .plan import RunPlan
from .stages import as_pipeline


#: config keys that change no output byte (so not the fingerprint): the run's label and whether
#: a finished run is recomputed; every other key of :class:`~geoillum.config.ConfigModel` is hashed
NOT_FINGERPRINTED = {"name": True, "description": True, "output": {"overwrite": True}}


def fingerprint(cfg, scene: Scene, dem) -> str:
    """Hash of everything that changes an output byte (for safe resume and "up to date").

    Every key of the config model is in it (the model's own dump, so a new key cannot be
    forgotten) except :data:`NOT_FINGERPRINTED`; so are the scene with its preset resolved,
    the config file's path (every part records it, :mod:`geoillum.io.safety`), the size and
    modification time of each input raster (DEM tiles, albedo), the DEM's shape, the horizon
    block lattice and the version.
    """
    from . import tiling

    files = [[str(p), p.stat().st_size, p.stat().st_mtime_ns] if p.exists() else [str(p), 0, 0]
             for what, p in safety.input_files(cfg) if what != "the config file"]
    lattice = [tiling.HORIZON_BLOCK_CELLS, tiling.HORIZON_BLOCK_HALOS, tiling.HORIZON_BLOCK_ROUND,
               tiling.HORIZON_HALO_MARGIN_CELLS]
    settings = cfg.model.model_dump(mode="json", exclude=NOT_FINGERPRINTED)
    blob = json.dumps({"config": safety.config_identity(cfg), "settings": settings, "scene": scene.nested(),
                       "horizon_lattice": lattice, "inputs": files, "shape": list(dem.shape),
                       "version": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def stack_up_to_date(out_path, out, fp, plan, targets=()) -> bool:
    """True when a finished multipart stack of this very run is already in place, with every
    other output the run writes (``targets``, :func:`output_targets`): each NetCDF / Zarr
    store, GeoTIFF and preview PNG.  A folder alone is not enough (the run's safety check
    creates the output folders before this is asked)."""
    from ..io.exr import part_name_for_time, read_exr_headers
    from ..io.exr_header import incomplete

    if out.layout != "multipart" or not out_path.is_file():
        return False
    if not all(t.path.exists() for t in targets if t.kind != "folder"):
        return False
    try:
        headers = read_exr_headers(out_path)
        if incomplete(out_path) is not None:
            return False  # cut short (a copy that stopped): recompute and replace it atomically
    except InputError:
        return False  # a foreign or broken file: recompute and replace it atomically
    names = [h.get("name") for h in headers]  # a multi-part EXR names every part (OpenEXR's rule)
    want = ["terrain"] + [part_name_for_time(t.time_utc) for t in plan.timesteps]
    if out.summary.enabled and plan.timesteps:
        want.append("summary")
    return names == want and all(h.get("geoillum:fingerprint") == fp for h in headers)


def written_layers(out, plan: RunPlan):
    """The layers written: the config's (resolved, never empty) that the plan's channels hold."""
    return [c for c in out.layers if c in plan.channels or c == "sky_view"]


def complete_channels(channels, plan, tp, shape, layers):
    """Constant planes for sources skipped at this timestep, so every part has the same channels.

    Below the horizon (or exactly 0) the light is 0; a channel whose stages were skipped as
    negligible (:attr:`TimestepPlan.negligible`: starlight under the day sky) was not computed
    and is NaN — 0 lx would claim no starlight.  ``total.lux`` is computed either way (the
    skipped term cannot change it).  The header's ``geoillum:skipped`` says which and why.
    """
    negligible = tp.negligible
    pipeline = as_pipeline(plan.scene)  # (compiled once per scene)
    full = {}
    for ch in plan.channels:
        if ch in channels:
            full[ch] = channels[ch]
        else:
            stages = pipeline.channel_parts(ch)
            full[ch] = np.full(shape, np.nan if negligible & set(stages) else 0.0, dtype=np.float32)
    return {k: v for k, v in full.items() if k in layers or k == "total.lux"}


def part_attrs(tp, skipped):
    c = tp.centre
    return {
        "geoillum:julian_date": float(tp.jd),
        "geoillum:sun_altitude_deg": c["sun_altitude_deg"], "geoillum:sun_azimuth_deg": c["sun_azimuth_deg"],
        "geoillum:moon_altitude_deg": c["moon_altitude_deg"], "geoillum:moon_azimuth_deg": c["moon_azimuth_deg"],
        "geoillum:moon_fraction": c["moon_fraction"], "geoillum:moon_phase_angle_deg": c["moon_phase_angle_deg"],
        "geoillum:sources": ",".join(tp.sources + tp.diffuse),
        "geoillum:skipped": json.dumps({s: r for s, r in skipped}),
    }


def output_targets(cfg, js) -> list:
    """Every path this run writes (:mod:`geoillum.io.safety`): the stack or its per-timestep
    files, the exports, each GeoTIFF and preview PNG."""
    import pathlib

    from ..astro.timescale import jd_to_iso
    from ..io.exr import file_token_for_part
    from ..io.part_names import part_name_for_time
    from .job_outputs import nearest_steps

    out, plan = cfg.output, js.plan
    stamps = [part_name_for_time(jd_to_iso(tp.jd)) for tp in plan.timesteps]
    tokens = ["terrain"] + [file_token_for_part(n) for n in stamps]
    if out.summary.enabled and stamps:
        tokens.append("summary")
    pngs = []
    if out.previews.enabled:
        want = set(range(len(stamps))) if out.previews.times in (None, "all") else nearest_steps(out.previews.times, plan)
        pngs = [f"{plan.timesteps[i].time_utc.replace(':', '-')}.png" for i in sorted(want)]
        if out.previews.contact_sheet and len(pngs) > 1:
            pngs.append("contact_sheet.png")
    targets = safety.run_targets(cfg, tuple(tokens), tuple(pngs))
    if out.geotiff:
        stem = pathlib.Path(out.path).stem
        layers = list(dict.fromkeys(written_layers(out, plan) + ["total.lux"]))
        names = [f"{stem}_{layer}_{file_token_for_part(n)}.tif" for n in stamps for layer in layers]
        if out.summary.enabled and stamps:  # the night summary's layers (and its events) too
            from ..io.exr import NightSummary
            from .events import event_channel_names

            summary = NightSummary(out.summary.thresholds_lux, windows=True).channel_names() + \
                (event_channel_names(cfg.scene) if out.summary.events else [])
            names += [f"{stem}_summary.{layer}.tif" for layer in summary]
        targets += safety.geotiff_targets(out.geotiff, names)
    return targets
