"""Pictures that do not mislead (issue 15): a run's previews share one log-lux colour scale, so a
darker scene never looks brighter — checked on the rendered PNGs of a run at noon, dusk and a
moonless pre-dawn (the terrain's mean picture luminance falls with its mean lux)."""
from __future__ import annotations

import numpy as np
import pytest


def test_a_darker_scene_never_looks_brighter(tmp_path):
    pytest.importorskip("pyvista")
    from PIL import Image

    import geoillum
    from geoillum.config import validate_mapping
    from geoillum.pipeline.job import run_job

    times = ["2026-09-22T18:00:00Z", "2026-09-23T00:00:00Z", "2026-09-23T09:00:00Z"]  # noon, dusk, no Moon
    cfg = validate_mapping({
        "dem": {"path": "builtin:jacksboro", "bbox": [-84.30, 36.55, -84.22, 36.62]},
        "times": times, "scene": {"preset": "planning"},
        "output": {"path": str(tmp_path / "p.exr"), "previews": {"contact_sheet": False}}})
    run_job(cfg, progress=False)
    ds = geoillum.open_stack(tmp_path / "p.exr")
    mean_lux = [float(np.nanmean(ds["total.lux"].values[i])) for i in range(3)]
    assert mean_lux[0] > mean_lux[1] > mean_lux[2]
    looks = []
    for t in times:
        img = np.asarray(Image.open(tmp_path / "p_previews" / f"{t.replace(':', '-')}.png").convert("RGB"), float)
        h, w, _ = img.shape
        centre = img[int(0.35 * h):int(0.65 * h), int(0.25 * w):int(0.55 * w)]  # the terrain, not the sky
        looks.append(float((0.2126 * centre[..., 0] + 0.7152 * centre[..., 1] + 0.0722 * centre[..., 2]).mean()))
    assert looks[0] > looks[1] > looks[2], looks


def test_the_local_time_beside_utc_follows_the_timezone_rules():
    """Summer and winter time from the IANA database (Python's zoneinfo), a fixed offset, none."""
    from geoillum.pipeline.job_outputs import _local_time

    assert _local_time("2026-06-21T10:00:00Z", "Europe/Zurich") == " (12:00 CEST)"
    assert _local_time("2026-12-21T10:00:00Z", "Europe/Zurich") == " (11:00 CET)"
    assert _local_time("2026-12-21T10:00:00Z", "+05:30") == " (15:30 local)"
    assert _local_time("2026-12-21T10:00:00Z", None) == ""
