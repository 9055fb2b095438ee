"""A source skipped as negligible (issue 13, item 3): its channel is NaN ("not computed"), not
0 lx, and the claim behind the skip holds — computing it anyway leaves ``total.lux`` unchanged
bit for bit.  The builtin DEM (matplotlib's USGS sample) at local noon, twilight on."""
from __future__ import annotations

import json
import textwrap

import numpy as np

import geoillum
from geoillum.config import load_config
from geoillum.io.exr import read_exr_headers
from geoillum.pipeline.job import run_job

NOON = "2026-09-22T18:00:00Z"  # Sun ~53° up at 36.6°N 84.2°W: the day sky dwarfs starlight


def _run(tmp_path, name, *, skip: bool):
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(textwrap.dedent(f"""\
        dem: {{path: builtin:jacksboro, bbox: [-84.30, 36.55, -84.25, 36.60]}}
        times: [{NOON}, 2026-09-23T05:00:00Z]
        scene: {{preset: undeger2009, twilight: {{enabled: true}}, skip_negligible: {str(skip).lower()}}}
        output: {{path: {name}/stack.exr}}
        """))
    c = load_config(cfg)
    run_job(c, progress=False)
    return c.output.path


def test_a_negligible_source_is_nan_and_computing_it_changes_no_total(tmp_path):
    skipped = _run(tmp_path, "skip", skip=True)
    full = _run(tmp_path, "full", skip=False)
    a, b = geoillum.open_stack(skipped), geoillum.open_stack(full)
    valid = np.isfinite(a["elevation"].values)
    head = {h.get("geoillum:time"): h for h in read_exr_headers(skipped)}
    assert "stars" in json.loads(head[NOON]["geoillum:skipped"])  # the plan called it negligible
    noon_a, noon_b = a.sel(time=np.datetime64(NOON.rstrip("Z"))), b.sel(time=np.datetime64(NOON.rstrip("Z")))
    assert np.isnan(noon_a["stars.lux"].values[valid]).all()  # not computed: not 0 lx
    stars = noon_b["stars.lux"].values[valid]
    assert np.isfinite(stars).all() and (stars > 0).all()  # what it would have been
    # the skip's claim: starlight cannot change a float32 total under the day sky
    ta, tb = noon_a["total.lux"].values, noon_b["total.lux"].values
    assert np.array_equal(ta.view(np.uint32), tb.view(np.uint32))
    night = np.datetime64("2026-09-23T05:00:00")
    assert np.isfinite(a["stars.lux"].sel(time=night).values[valid]).all()  # computed at night
    # a source below the horizon is exactly 0, not NaN
    assert (noon_a["moon.lux"].values[valid] == 0).all() or "moon" not in json.loads(head[NOON]["geoillum:skipped"])


def test_sky_light_skipped_as_negligible_is_nan_and_changes_no_total_by_more_than_2_ulps(tmp_path):
    """Midnight near new Moon in December (46.5°N 8°E: the Sun ~67° down, the Moon far below),
    twilight by Circular 171 (never exactly 0) over the airglow background: both sky terms are
    below half an ulp of the night background, so ``sky.lux`` is NaN ("not computed"), and
    computing them anyway moves no ``total.lux`` by more than the plan's stated 2 ulps."""
    from badfiles import make_dem, write_cfg

    make_dem(tmp_path / "dem.tif", n=12)
    runs = {}
    for skip in (True, False):
        cfg = write_cfg(tmp_path, name=f"{skip}.yaml", output=f"path: {skip}/stack.exr",
                        times="[2026-12-08T23:30:00Z]",
                        scene="{preset: planning, twilight: {model: circular171}, skip_negligible: %s}"
                              % str(skip).lower())
        c = load_config(cfg)
        run_job(c, progress=False)
        runs[skip] = c.output.path
    head = [h for h in read_exr_headers(runs[True]) if "geoillum:time" in h][0]
    skipped = json.loads(head["geoillum:skipped"])
    assert skipped["sun.sky"].startswith("negligible") and skipped["moon.sky"].startswith("negligible"), skipped
    a, b = geoillum.open_stack(runs[True]), geoillum.open_stack(runs[False])
    assert np.isnan(a["sky.lux"].values).all()
    assert np.all(b["sky.lux"].values > 0)  # computed anyway: tiny, not 0
    ta, tb = a["total.lux"].values, b["total.lux"].values
    assert np.all(np.abs(ta.astype(np.float64) - tb) <= 2 * np.spacing(ta))
