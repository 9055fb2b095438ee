"""The batch raster job end to end: config → plan → EXR stack, resume, skips, bad input."""
from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import textwrap

import numpy as np
import pytest

import geoillum
from geoillum.pipeline import engine, job
from geoillum.pipeline import effects as light_stages
from geoillum.cli import main
from geoillum.config import load_config

from conftest import SHARED

MINIMAL = """\
dem: ../shared/dem/N46E008.tif
times: [2026-12-24T22:00:00Z, 2026-12-25T10:00:00Z]
scene:
  preset: undeger2009
  moon: {parallax: true}
  atmosphere: {model: turbidity, visibility_km: 20}
output:
  path: outputs/alps.exr
"""


def _write(folder: pathlib.Path, text: str, name="run.yaml") -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def _jacksboro(folder, times, scene="{preset: undeger2009}", extra_output="", name="run.yaml"):
    return _write(folder, f"""\
        dem: builtin:jacksboro
        times: {times}
        scene: {scene}
        output:
          path: out/stack.exr
        {extra_output}""", name)


def _pixels(path):
    ds = geoillum.open_stack(path)
    return {k: np.asarray(ds[k].values) for k in ds.data_vars}


def test_minimal_form_works_exactly_as_written(tmp_path):
    if not (SHARED / "dem" / "N46E008.tif").exists():
        pytest.skip("../shared/dem is absent (fresh user clone)")
    (tmp_path / "shared").symlink_to(SHARED)  # the config's ../shared resolves against its folder
    cfg = _write(tmp_path / "project", MINIMAL, "alps.yaml")
    assert main(["run", str(cfg), "--no-progress"]) == 0
    out = tmp_path / "project" / "outputs" / "alps.exr"
    ds = geoillum.open_stack(out)
    assert [str(t)[:19] for t in ds.time.values] == ["2026-12-24T22:00:00", "2026-12-25T10:00:00"]
    assert ds["total.lux"].shape == (2, 1201, 1201)
    assert {"elevation", "slope_deg", "aspect_deg", "sun.lux", "moon.lux", "stars.lux", "total.lux",
            "luminance"} <= set(ds.data_vars)
    # K_norm defaults to 1 (the paper's dull white): luminance = E / pi (Eq. 21)
    np.testing.assert_allclose(ds["luminance"].values, ds["total.lux"].values / np.pi, rtol=1e-6)
    # GDAL's EXR georeferencing convention, checked with the OpenEXR library's own reader
    import OpenEXR

    f = OpenEXR.File(str(out))
    names = [p.name() for p in f.parts]
    assert names == ["terrain", "2026-12-24T22:00:00Z", "2026-12-25T10:00:00Z"]
    gt = f.parts[1].header["gdal:geoTransform"]
    assert gt.dtype == np.float64 and gt.shape == (3, 3)
    np.testing.assert_allclose(gt[0], [0.0008333333333333334, 0, 7.99958333], atol=1e-8)
    assert "WGS 84" in f.parts[1].header["gdal:crsWkt"]


def test_skipped_stages_do_not_execute(tmp_path, monkeypatch):
    # 2026-09-22T15:00Z: Sun up, Moon 71° below the horizon over Tennessee
    def boom(*a, **k):
        raise AssertionError("the Moon stage ran although the Moon is below the horizon")

    monkeypatch.setattr(light_stages.Moon, "light", boom)
    cfg = load_config(_jacksboro(tmp_path, "[2026-09-22T15:00:00Z]"))
    summary = job.run_job(cfg, progress=False)
    assert summary.stages.calls["light.sun"] == 1
    assert "light.moon" not in summary.stages.calls and "directions.moon" not in summary.stages.calls
    assert any(s == "moon" and "below the horizon" in r for _, s, r in summary.skipped)
    ds = geoillum.open_stack(tmp_path / "out" / "stack.exr")
    assert np.nanmax(ds["moon.lux"].values) == 0.0  # a constant plane: the light there is exactly 0
    # the patch is live: with the Moon up (2026-09-23T05:00Z) the same stage does run
    cfg2 = load_config(_jacksboro(tmp_path / "b", "[2026-09-23T05:00:00Z]"))
    with pytest.raises(AssertionError, match="Moon stage ran"):
        job.run_job(cfg2, progress=False)


def test_disabled_and_negligible_sources_are_not_computed(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a skipped stage ran")

    monkeypatch.setattr(light_stages.Moon, "light", boom)
    monkeypatch.setattr(light_stages.Stars, "compute", boom)
    # Moon disabled; Eq. 14's 0.00022 lx is below float32 precision against the noon sky
    # (≥ 5000 lx on any slope; half an ulp there is 3e-4 lx).  The airglow background (0.8 mlx)
    # would not be: the rule is precision, not a threshold.
    cfg = load_config(_jacksboro(tmp_path, "[2026-09-22T18:00:00Z]",
                                 "{preset: undeger2009, twilight: {enabled: true}, moon: {enabled: false}}"))
    summary = job.run_job(cfg, progress=False)
    assert summary.stages.skipped["light.stars"] == 1 and "light.stars" not in summary.stages.calls
    reasons = {s: r for _, s, r in summary.skipped}
    assert "negligible" in reasons["stars"] and "disabled" in reasons["moon"]
    ds = geoillum.open_stack(tmp_path / "out" / "stack.exr")
    assert "moon.lux" not in ds.data_vars  # a disabled source has no channel at all


def test_dry_run_prints_the_plan(tmp_path, capsys):
    cfg = _jacksboro(tmp_path, "[2026-09-22T15:00:00Z, 2026-09-23T05:00:00Z]")
    assert main(["run", str(cfg), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "2026-09-22T15:00:00Z" in out and "moon: below the horizon" in out
    assert "2026-09-23T05:00:00Z" in out and "sun: below the horizon" in out
    assert not (tmp_path / "out").exists()


def test_interrupted_run_resumes_and_is_bit_identical(tmp_path, monkeypatch):
    times = "[2026-09-22T12:00:00Z, 2026-09-22T22:00:00Z, 2026-09-23T02:00:00Z]"
    scene = "{preset: planning, terrain: {shadows: true}}"
    clean = load_config(_jacksboro(tmp_path / "clean", times, scene, "  summary: true"))
    job.run_job(clean, progress=False)
    ref = _pixels(tmp_path / "clean" / "out" / "stack.exr")

    cfg_path = _jacksboro(tmp_path / "run", times, scene, "  summary: true")
    real = engine.light_timestep
    calls = {"n": 0}

    def interrupt_second(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(job, "light_timestep", interrupt_second)
    with pytest.raises(KeyboardInterrupt):
        job.run_job(load_config(cfg_path), progress=False)
    final = tmp_path / "run" / "out" / "stack.exr"
    assert not final.exists()  # no partial output
    assert not [p for p in final.parent.iterdir() if ".tmp" in p.name]
    monkeypatch.setattr(job, "light_timestep", real)
    summary = job.run_job(load_config(cfg_path), progress=False)
    assert summary.resumed == ["2026-09-22T12:00:00Z"]
    assert summary.computed == ["2026-09-22T22:00:00Z", "2026-09-23T02:00:00Z"]
    got = _pixels(final)
    assert got.keys() == ref.keys()
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)


@pytest.mark.parametrize("bad, message", [
    ("times: []", "times"),
    ("times: {start: 2026-09-22T12:00:00Z, end: 2026-09-22T18:00:00Z, step: -1h}", "step"),
])
def test_bad_config_exits_2_and_touches_nothing(tmp_path, capsys, bad, message):
    cfg = _write(tmp_path, f"""\
        dem: builtin:jacksboro
        {bad}
        output:
          path: out/stack.exr
        """)
    assert main(["run", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_missing_dem_and_unwritable_output(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    cfg = _write(tmp_path, """\
        dem: no/such/dem.tif
        times: [2026-09-22T12:00:00Z]
        output:
          path: afile/stack.exr
        """)
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "no/such/dem.tif" in err and "output.path" in err


def test_lambert_term_matches_gdaldem_hillshade(tmp_path):
    """cos θ of Eq. 20 on real terrain against GDAL's hillshade (a reference nobody here wrote)."""
    gdaldem = shutil.which("gdaldem")
    dem_file = SHARED / "dem" / "dem_SouthGlacier.tif"
    if gdaldem is None or not dem_file.exists():
        pytest.skip("needs gdaldem and ../shared/dem/dem_SouthGlacier.tif")
    cfg = load_config(_write(tmp_path, f"""\
        dem: {dem_file}
        times: [2026-06-21T20:00:00Z]
        scene: {{preset: undeger2009, directions: per_tile, moon: {{enabled: false}}, stars: {{enabled: false}}}}
        output:
          path: out/glacier.exr
        """))
    summary = job.run_job(cfg, progress=False)
    ds = geoillum.open_stack(tmp_path / "out" / "glacier.exr")
    tp = summary.plan.timesteps[0]
    dem = job.load_dem(str(dem_file))
    from geoillum.terrain import cell_geometry

    geom = cell_geometry(dem)
    ny, nx = dem.shape
    conv = float(np.asarray(geom["convergence_deg"].values)[ny // 2, nx // 2])
    from geoillum.astro.ephemeris import compute_ephemeris, source_direction

    d = source_direction(compute_ephemeris(np.array(tp.jd)), "sun", float(np.asarray(geom["lat_deg"])[ny // 2, nx // 2]),
                         float(np.asarray(geom["lon_deg"])[ny // 2, nx // 2]))
    alt, az = float(d.altitude_deg), float(d.azimuth_deg)
    hs = tmp_path / "hs.tif"
    subprocess.run([gdaldem, "hillshade", str(dem_file), str(hs), "-az", str((az + conv) % 360), "-alt", str(alt),
                    "-compute_edges", "-q"], check=True)
    import rasterio

    with rasterio.open(hs) as src:
        shade = src.read(1).astype(float)
    from geoillum.pipeline import compile_scene
    from geoillum.config.scene import resolve_scene

    p = compile_scene(resolve_scene("undeger2009"))
    light = p.stage("sun").light(compute_ephemeris(np.array(tp.jd)), d, p.atmosphere.extinction_coefficient(),
                                 p.atmosphere)
    cos_ours = ds["sun.lux"].values[0] / float(light.normal_lux)
    ref = (shade - 1.0) / 254.0  # GDAL: 1 + 254·max(cos θ, 0), 0 = nodata
    inner = (slice(2, -2), slice(2, -2))
    err = np.abs(cos_ours[inner] - ref[inner])
    assert np.percentile(err, 99) < 0.01, np.percentile(err, 99)


@pytest.mark.parametrize("summary", [False, True], ids=["no_summary", "summary"])
def test_a_finished_run_is_up_to_date_and_overwrite_recomputes(tmp_path, summary):
    cfg_path = _jacksboro(tmp_path, "[2026-09-22T15:00:00Z]", extra_output="  summary: true" if summary else "")
    first = job.run_job(load_config(cfg_path), progress=False)
    assert first.computed == ["2026-09-22T15:00:00Z"]
    # the stage table a run prints accounts for the ephemeris and the plan, once per run
    assert first.stages.calls["ephemeris"] == 1 and first.stages.calls["plan"] == 1
    assert "| ephemeris | 1 |" in first.text() and "| plan | 1 |" in first.text()
    out = tmp_path / "out" / "stack.exr"
    mtime = out.stat().st_mtime_ns
    again = job.run_job(load_config(cfg_path), progress=False)
    assert again.up_to_date and not again.computed and out.stat().st_mtime_ns == mtime
    # a changed scene is a different run: recomputed and replaced atomically
    changed = _jacksboro(tmp_path, "[2026-09-22T15:00:00Z]", "{preset: planning}")
    third = job.run_job(load_config(changed), progress=False)
    assert third.computed == ["2026-09-22T15:00:00Z"] and not third.up_to_date


def test_config_errors_read_like_the_issue(tmp_path, capsys):
    cfg = _write(tmp_path, """\
        dem: builtin:jacksboro
        times: [2026-12-24T22:00:00Z]
        scene:
          preset: undeger2009
          atmosphere: {model: turbidity, visibility_km: -5}
          moon: {parralax: true}
        output:
          path: out/alps.exr
        """)
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "scene.atmosphere.visibility_km (line 5): must be > 0, got -5" in err
    assert "scene.moon.parralax (line 6): unknown key" in err and "parallax" in err.split("parralax", 1)[1]


def test_only_the_chosen_layers_and_the_total_are_written_and_the_summary_still_sees_the_total(tmp_path):
    """``output.layers`` picks the light channels written; ``total.lux`` is always written (the
    summary, the previews and ``open_stack`` read it) and the summary is computed from it."""
    import geoillum
    from badfiles import make_dem, write_cfg

    make_dem(tmp_path / "dem.tif", n=12)
    cfg = write_cfg(tmp_path, output="path: out/stack.exr\nlayers: [sun.lux]\nsummary: {thresholds_lux: [1.0]}",
                    scene="{preset: planning}", times="[2026-06-21T10:00:00Z, 2026-06-21T22:30:00Z]")
    job.run_job(load_config(cfg), progress=False)
    ds = geoillum.open_stack(tmp_path / "out" / "stack.exr")
    per_time = {k for k, v in ds.data_vars.items() if "time" in v.dims}
    assert per_time == {"sun.lux", "total.lux"}
    total = ds["total.lux"].values
    night = (total < 1.0).astype(np.float64)  # day at 10:00Z, night at 22:30Z: 6.25 h each side
    np.testing.assert_allclose(ds["summary.hours_below_1lux"].values, 6.25 * night.sum(axis=0), atol=1e-5)
    assert np.all(total[0] > 1000.0) and np.all(total[1] < 1.0)


def test_the_sky_view_layer_is_written_beside_the_light_channels(tmp_path):
    """The sky-view factor is a terrain layer, not a light channel of the plan: asked for, it is
    written (once, per cell, in (0, 1]) with the chosen light channels and the total."""
    import geoillum
    from badfiles import make_dem, write_cfg

    make_dem(tmp_path / "dem.tif", n=12)
    cfg = write_cfg(tmp_path, output="path: out/stack.exr\nlayers: [sky_view, sun.lux]",
                    scene="{preset: undeger2009, terrain: {sky_view: true}}", times="[2026-06-21T10:00:00Z]")
    job.run_job(load_config(cfg), progress=False)
    ds = geoillum.open_stack(tmp_path / "out" / "stack.exr")
    assert {k for k, v in ds.data_vars.items() if "time" in v.dims} == {"sun.lux", "total.lux"}
    assert "sky_view" in ds.data_vars and ds["sky_view"].dims == ("y", "x")
    v = ds["sky_view"].values
    assert np.all((v > 0.0) & (v <= 1.0))
