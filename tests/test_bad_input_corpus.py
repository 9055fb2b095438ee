"""The bad-input corpus (issue 12): ≥ 100 mistakes a user makes, across the CLI's arguments,
configs, DEM files, export paths and signals.  Each case asserts

- the exit code (2 for a user error; 0 where the mistake is accepted with a documented
  one-line warning, and then the warning's text);
- that the message names the argument, the config key path or the file;
- that there is no traceback;
- that every file in the test folder (inputs and earlier outputs) keeps its sha256, and that a
  refused command creates no file at all.

The broken inputs are made here (empty, truncated, text renamed .tif, all nodata, no CRS, one
cell...), never copied from ../shared.  Commands run in-process (``geoillum.cli.main``) with
the test folder as the working directory; the signal cases run a real process.
"""
from __future__ import annotations

import dataclasses
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest

from badfiles import digests, make_dem, write_cfg
from geoillum.cli import main

TIMES = "[2026-06-21T10:00:00Z]"


# ----------------------------------------------------------------------------- inputs to break
def dem_ok(d):
    make_dem(d / "dem.tif")


def write(name, data):
    def make(d):
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        (p.write_bytes if isinstance(data, bytes) else p.write_text)(data)
    return make


def truncated_tif(d):
    make_dem(d / "good.tif")
    raw = (d / "good.tif").read_bytes()
    (d / "bad.tif").write_bytes(raw[: len(raw) // 3])


def all_nodata_tif(d):
    make_dem(d / "bad.tif", value=-9999.0)


def no_crs_tif(d):
    import rasterio
    from affine import Affine

    with rasterio.open(d / "bad.tif", "w", driver="GTiff", width=8, height=8, count=1, dtype="float32",
                       transform=Affine(1.0, 0, 0, 0, -1.0, 8)) as ds:
        ds.write(np.ones((8, 8), np.float32), 1)


def tiny_tif(n):
    def make(d):
        make_dem(d / "bad.tif", n=n)
    return make


def hgt_wrong_size(d):
    (d / "N46E008.hgt").write_bytes(b"\x00\x01" * 1000)


def asc_malformed(d):
    (d / "bad.asc").write_text("ncols 4\nnrows 4\nxllcorner 8\nyllcorner 46\ncellsize 0.001\n1 2 3\n")


def stack_of(cfg_name="a.yaml", path="out/stack.exr", extra=""):
    """A finished geoillum stack written by config ``cfg_name`` (an earlier output)."""
    def make(d):
        dem_ok(d)
        cfg = write_cfg(d, cfg_name, output=f"path: {path}\n{extra}", times=TIMES)
        assert main(["run", str(cfg), "--no-progress"]) == 0
    return make


def foreign_exr(d):
    import OpenImageIO as oiio

    dem_ok(d)
    (d / "out").mkdir()
    assert oiio.ImageBuf(oiio.ImageSpec(8, 8, 3, "float")).write(str(d / "out" / "stack.exr"))


def both(*makers):
    def make(d):
        for m in makers:
            m(d)
    return make


def cfg(text_or_output=None, *, name="run.yaml", raw=None, scene="{preset: undeger2009}", times=TIMES,
        dem="dem.tif", extra_makers=()):
    """A config maker: ``raw`` YAML text as is, or the default config with this ``output`` block."""
    def make(d):
        if "dem.tif" in dem and not (d / "dem.tif").exists():
            dem_ok(d)
        for m in extra_makers:
            m(d)
        if raw is not None:
            (d / name).write_text(raw)
        else:
            write_cfg(d, name, dem=dem, output=text_or_output or "", scene=scene, times=times)
    return make


def base(**over):
    """The default config's YAML with top-level keys replaced (``None`` drops a key)."""
    keys = {"dem": "dem.tif", "times": TIMES, "scene": "{preset: undeger2009}", "output": "{path: out/stack.exr}"}
    keys.update(over)
    return "".join(f"{k}: {v}\n" for k, v in keys.items() if v is not None)


def scene_cfg(scene):
    return cfg(scene=scene)


# ----------------------------------------------------------------------------- the cases
@dataclasses.dataclass
class Case:
    id: str
    argv: list[str]
    needles: tuple[str, ...]
    setup: Callable | None = None
    code: int = 2


def P(id, args, *needles, code=2, setup=None):
    return Case(id, ["point", *args], needles, setup, code)


def R(id, setup, *needles, code=2, cmd="run", extra=()):
    return Case(id, [cmd, "run.yaml", *extra], needles, setup, code)


def I(id, setup, dem, *needles):
    return Case(id, ["info", dem], needles, setup)


T = ["--time", "2026-06-21T10:00Z"]
PT = ["--lat", "46.5", "--lon", "8.0"]

CASES = [
    # --- point: arguments
    P("point-no-place", T, "--lat"),
    P("point-lat-91", ["--lat", "91", "--lon", "8", *T], "--lat", "91"),
    P("point-lat--91", ["--lat", "-91", "--lon", "8", *T], "--lat"),
    P("point-lat-text", ["--lat", "north", "--lon", "8", *T], "--lat"),
    P("point-lat-nan", ["--lat", "nan", "--lon", "8", *T], "--lat"),
    P("point-lat-inf", ["--lat", "inf", "--lon", "8", *T], "--lat"),
    P("point-lon-400", ["--lat", "46", "--lon", "400", *T], "--lon", "400"),
    P("point-lon--200", ["--lat", "46", "--lon", "-200", *T], "--lon"),
    P("point-lon-nan", ["--lat", "46", "--lon", "nan", *T], "--lon"),
    P("point-lon-190-warns", ["--lat", "46", "--lon", "190", *T], "--lon", "190", "-170", code=0),
    P("point-elevation-text", [*PT, "--elevation", "high", *T], "--elevation"),
    P("point-no-time", PT, "--time"),
    P("point-time-garbage", [*PT, "--time", "yesterday"], "--time", "yesterday"),
    P("point-time-feb-30", [*PT, "--time", "2026-02-30T00:00Z"], "--time", "2026-02-30"),
    P("point-time-month-13", [*PT, "--time", "2026-13-01T00:00Z"], "--time", "2026-13-01"),
    P("point-time-hour-25", [*PT, "--time", "2026-06-01T25:00Z"], "--time"),
    P("point-time-empty", [*PT, "--time", ""], "--time"),
    P("point-offset-25h", [*PT, "--time", "2026-06-01T12:00+25:00"], "--time", "+25:00"),
    P("point-offset-15h", [*PT, "--time", "2026-06-01T12:00+15:00"], "--time", "+15:00"),
    P("point-year-10000", [*PT, "--time", "10000-01-01T00:00Z"], "--time", "10000"),
    P("point-leap-second-warns", [*PT, "--time", "2016-12-31T23:59:60Z"], "23:59:60", code=0),
    P("point-far-date-warns", [*PT, "--time", "1700-06-21T12:00Z"], "1950", "2050", code=0),
    P("point-until-before", [*PT, *T, "--until", "2026-06-20T10:00Z"], "--until"),
    P("point-until-garbage", [*PT, *T, "--until", "soon"], "--until", "soon"),
    P("point-step-zero", [*PT, *T, "--until", "2026-06-21T12:00Z", "--step", "0min"], "--step"),
    P("point-step-negative", [*PT, *T, "--until", "2026-06-21T12:00Z", "--step", "-15min"], "--step", "-15min"),
    P("point-step-negative-eq", [*PT, *T, "--until", "2026-06-21T12:00Z", "--step=-15min"], "--step", "-15min"),
    P("point-step-unit", [*PT, *T, "--until", "2026-06-21T12:00Z", "--step", "1parsec"], "--step", "1parsec"),
    P("point-option-no-equals", [*PT, *T, "--option", "moon.parallax"], "--option", "KEY=VALUE"),
    P("point-option-unknown-key", [*PT, *T, "--option", "moon.paralax=true"], "moon.paralax"),
    P("point-option-bad-bool", [*PT, *T, "--option", "moon.parallax=maybe"], "moon.parallax", "maybe"),
    P("point-option-bad-choice", [*PT, *T, "--option", "refraction=strong"], "refraction", "strong"),
    P("point-option-negative-visibility", [*PT, *T, "--option", "atmosphere.visibility_km=-5"],
      "atmosphere.visibility_km"),
    P("point-preset-unknown", [*PT, *T, "--preset", "fancy"], "--preset", "fancy"),
    P("point-csv-missing", ["--csv", "nope.csv"], "--csv", "nope.csv"),
    P("point-csv-binary", ["--csv", "bin.csv"], "--csv", "bin.csv", setup=write("bin.csv", bytes(range(256)) * 8)),
    P("point-csv-folder", ["--csv", "afolder"], "--csv", "afolder", setup=lambda d: (d / "afolder").mkdir()),
    P("point-csv-no-columns", ["--csv", "p.csv"], "--csv", "time", setup=write("p.csv", "when,where\n1,2\n")),
    P("point-csv-empty", ["--csv", "p.csv"], "--csv", "p.csv", setup=write("p.csv", "")),
    P("point-csv-bad-lat", ["--csv", "p.csv"], "p.csv", "lat",
      setup=write("p.csv", "time,lat,lon\n2026-06-21T10:00Z,46,8\n2026-06-21T10:00Z,95,8\n")),
    P("point-csv-bad-time", ["--csv", "p.csv"], "p.csv", "time",
      setup=write("p.csv", "time,lat,lon\nnoon,46,8\n")),
    P("point-csv-and-lat", ["--csv", "p.csv", "--lat", "4"], "--csv",
      setup=write("p.csv", "time,lat,lon\n2026-06-21T10:00Z,46,8\n")),
    Case("no-command", [], ("COMMAND",)),
    Case("unknown-command", ["illuminate"], ("illuminate",)),
    # --- info: DEM files
    I("info-missing", None, "nope.tif", "nope.tif"),
    I("info-folder", lambda d: (d / "tiles").mkdir(), "tiles", "tiles"),
    I("info-empty-tif", write("bad.tif", b""), "bad.tif", "bad.tif"),
    I("info-truncated-tif", truncated_tif, "bad.tif", "bad.tif"),
    I("info-text-as-tif", write("bad.tif", "this is not a raster\n" * 20), "bad.tif", "bad.tif"),
    I("info-no-crs", no_crs_tif, "bad.tif", "bad.tif", "CRS"),
    I("info-hgt-wrong-size", hgt_wrong_size, "N46E008.hgt", "N46E008.hgt"),
    I("info-asc-malformed", asc_malformed, "bad.asc", "bad.asc"),
    I("info-glob-no-match", None, "tiles/*.hgt", "tiles/*.hgt"),
    # --- run: DEM files
    R("run-dem-missing", cfg(dem="nope.tif"), "dem", "nope.tif"),
    R("run-dem-empty", cfg(dem="bad.tif", extra_makers=[write("bad.tif", b"")]), "bad.tif"),
    R("run-dem-truncated", cfg(dem="bad.tif", extra_makers=[truncated_tif]), "bad.tif"),
    R("run-dem-text", cfg(dem="bad.tif", extra_makers=[write("bad.tif", "not a raster\n")]), "bad.tif"),
    R("run-dem-all-nodata", cfg(dem="bad.tif", extra_makers=[all_nodata_tif]), "bad.tif", "nodata"),
    R("run-dem-no-crs", cfg(dem="bad.tif", extra_makers=[no_crs_tif]), "bad.tif", "CRS"),
    R("run-dem-one-cell", cfg(dem="bad.tif", extra_makers=[tiny_tif(1)]), "bad.tif", "3×3"),
    R("run-dem-two-cells", cfg(dem="bad.tif", extra_makers=[tiny_tif(2)]), "bad.tif", "3×3"),
    R("run-dem-hgt-wrong-size", cfg(dem="N46E008.hgt", extra_makers=[hgt_wrong_size]), "N46E008.hgt"),
    R("run-dem-glob-no-match", cfg(dem="'tiles/*.tif'"), "dem", "tiles/*.tif"),
    R("run-dem-builtin-unknown", cfg(dem="builtin:everest"), "builtin:everest"),
    R("run-bbox-outside", cfg(dem="{path: dem.tif, bbox: [20, 10, 21, 11]}"), "bbox"),
    R("run-bbox-inverted", cfg(dem="{path: dem.tif, bbox: [8.01, 46.5, 8.0, 46.49]}"), "bbox"),
    R("run-bbox-tiny", cfg(dem="{path: dem.tif, bbox: [8.0001, 46.4998, 8.0002, 46.4999]}"), "3×3"),
    R("run-dem-crs-bad", cfg(dem="{path: dem.tif, crs: 'EPSG:99999999'}"), "dem.crs"),
    # --- run / validate: configs
    R("cfg-missing", None, "run.yaml", "no such config file"),
    R("cfg-folder", lambda d: (d / "run.yaml").mkdir(), "run.yaml"),
    R("cfg-empty", write("run.yaml", ""), "run.yaml", "empty file"),
    R("cfg-binary", write("run.yaml", bytes(range(256))), "run.yaml"),
    R("cfg-a-list", write("run.yaml", "- dem\n- times\n"), "run.yaml", "mapping"),
    R("cfg-yaml-syntax", write("run.yaml", "dem: [dem.tif\ntimes: x\n"), "run.yaml", "line"),
    R("cfg-tab-indent", write("run.yaml", "output:\n\tpath: x.exr\n"), "run.yaml", "line"),
    R("cfg-duplicate-key", cfg(raw=base() + "times: [2026-06-21T11:00:00Z]\n"), "times", "line"),
    R("cfg-unknown-top-key", cfg(raw=base(scene=None) + "scnee: {preset: planning}\n"), "scnee", "dem, times"),
    R("cfg-missing-dem", cfg(raw=base(dem=None)), "dem"),
    R("cfg-missing-times", cfg(raw=base(times=None)), "times"),
    R("cfg-times-empty", cfg(times="[]"), "times"),
    R("cfg-times-bad-date", cfg(times="[2026-02-30T00:00:00Z]"), "times", "2026-02-30"),
    R("cfg-times-offset-25h", cfg(times="['2026-06-01T12:00+25:00']"), "times", "+25:00"),
    R("cfg-times-year-10000", cfg(times="['10000-01-01T00:00Z']"), "times", "10000"),
    R("cfg-range-backwards", cfg(times="{start: 2026-06-21T12:00Z, end: 2026-06-21T10:00Z, step: 1h}"), "times"),
    R("cfg-range-step-negative", cfg(times="{start: 2026-06-21T10:00Z, end: 2026-06-21T12:00Z, step: -1h}"),
      "times.step"),
    R("cfg-range-step-unit", cfg(times="{start: 2026-06-21T10:00Z, end: 2026-06-21T12:00Z, step: 1 fortnight}"),
      "times.step"),
    R("cfg-night-of-bad", cfg(times="{night_of: 2026-02-31, step: 1h}"), "times.night_of"),
    R("cfg-timezone-unknown", cfg(times="{night_of: 2026-06-21, step: 1h, timezone: Mars/Olympus}"),
      "times.timezone", "Mars/Olympus"),
    R("cfg-preset-unknown", scene_cfg("{preset: fancy}"), "scene.preset", "fancy"),
    R("cfg-scene-unknown-key", scene_cfg("{preset: undeger2009, mooon: {parallax: true}}"), "scene.mooon"),
    R("cfg-visibility-negative", scene_cfg("{atmosphere: {model: turbidity, visibility_km: -5}}"),
      "scene.atmosphere.visibility_km", "-5"),
    R("cfg-max-distance-zero", scene_cfg("{terrain: {shadows: true, max_distance_km: 0}}"),
      "scene.terrain.max_distance_km"),
    R("cfg-sectors-zero", scene_cfg("{terrain: {shadows: true, sectors: 0}}"), "scene.terrain.sectors"),
    R("cfg-albedo-above-1", scene_cfg("{surface: {albedo: 1.5}}"), "scene.surface.albedo"),
    R("cfg-albedo-missing-raster", scene_cfg("{surface: {albedo: nope.tif}}"), "scene.surface.albedo", "nope.tif"),
    R("cfg-albedo-wrong-shape", cfg(scene="{surface: {albedo: alb.tif}}",
                                    extra_makers=[lambda d: make_dem(d / "alb.tif", n=10, value=0.5)]),
      "scene.surface.albedo", "alb.tif"),
    R("cfg-albedo-raster-above-1", cfg(scene="{surface: {albedo: alb.tif}}",
                                       extra_makers=[lambda d: make_dem(d / "alb.tif", value=3.0)]),
      "scene.surface.albedo", "[0, 1]"),
    R("cfg-option-wrong-type", scene_cfg("{moon: {parallax: 7}}"), "scene.moon.parallax"),
    R("cfg-pixel-type", cfg("path: out/stack.exr\npixel_type: double"), "output.pixel_type", "double"),
    R("cfg-compression", cfg("path: out/stack.exr\ncompression: lzma"), "output.compression", "lzma"),
    R("cfg-layout", cfg("path: out/stack.exr\nlayout: stacked"), "output.layout", "stacked"),
    R("cfg-layers-unknown", cfg("path: out/stack.exr\nlayers: [moonlight]"), "output.layers", "moonlight"),
    R("cfg-path-not-exr", cfg("path: out/stack.tif"), "output.path"),
    R("cfg-summary-negative", cfg("path: out/stack.exr\nsummary: {enabled: true, thresholds_lux: [-1]}"),
      "output.summary.thresholds_lux"),
    R("cfg-previews-time-outside", cfg("path: out/stack.exr\npreviews: {enabled: true, times: [2027-01-01T00:00Z]}"),
      "output.previews.times", "2027-01-01"),
    R("cfg-tiles-bad", cfg("path: out/stack.exr\ntiles: sometimes"), "output.tiles"),
    R("validate-unknown-key", cfg(raw=base() + "ouptut: {}\n"), "ouptut", cmd="validate"),
    R("validate-export-onto-dem", cfg("path: out/stack.exr\nnetcdf: dem.tif"), "output.netcdf", "the DEM",
      cmd="validate"),
    # --- run: export paths
    R("out-netcdf-is-dem", cfg("path: out/stack.exr\nnetcdf: dem.tif"), "output.netcdf", "the DEM of this run"),
    R("out-netcdf-is-config", cfg("path: out/stack.exr\nnetcdf: run.yaml"), "output.netcdf", "the config file"),
    R("out-zarr-is-dem", cfg("path: out/stack.exr\nzarr: dem.tif"), "output.zarr", "the DEM of this run"),
    R("out-zarr-is-geotiff", cfg("path: out/stack.exr\nzarr: other.tif",
                                 extra_makers=[lambda d: make_dem(d / "other.tif")]), "output.zarr", "other.tif"),
    R("out-path-is-dem-overwrite", cfg("path: dem.exr\noverwrite: true",
                                       extra_makers=[lambda d: os.link(d / "dem.tif", d / "dem.exr")]),
      "output.path", "the DEM of this run"),
    R("out-path-foreign-exr", both(foreign_exr, cfg("path: out/stack.exr\noverwrite: true")),
      "output.path", "not a geoillum EXR output"),
    R("out-path-other-config", both(stack_of("a.yaml"), cfg("path: out/stack.exr")),
      "output.path", "a.yaml"),
    R("out-path-other-config-overwrite", both(stack_of("a.yaml"), cfg("path: out/stack.exr\noverwrite: true")),
      "output.path", "a.yaml"),
    R("out-netcdf-other-config", both(stack_of("a.yaml", extra="netcdf: true"),
                                      cfg("path: out/b.exr\nnetcdf: out/stack.nc")), "output.netcdf", "a.yaml"),
    R("out-path-is-folder", cfg("path: out/stack.exr", extra_makers=[lambda d: (d / "out/stack.exr").mkdir(
        parents=True)]), "output.path", "folder"),
    R("out-geotiff-is-file", cfg("path: out/stack.exr\ngeotiff: notes.txt",
                                 extra_makers=[write("notes.txt", "mine")]), "output.geotiff", "notes.txt"),
    R("out-geotiff-foreign-file", cfg("path: out/stack.exr\ngeotiff: gt", extra_makers=[
        lambda d: ((d / "gt").mkdir(), make_dem(d / "gt" / "stack_total.lux_2026-06-21T10-00-00Z.tif"))]),
      "output.geotiff", "stack_total.lux_2026-06-21T10-00-00Z.tif"),
    R("out-previews-foreign-png", cfg("path: out/stack.exr\npreviews: true", extra_makers=[
        write("out/stack_previews/2026-06-21T10-00-00Z.png", b"\x89PNG\r\n\x1a\n not really")]),
      "output.previews", "2026-06-21T10-00-00Z.png"),
    R("out-root-folder", cfg("path: /nonexistent_geoillum_dir/sub/out.exr"), "output.path", "/nonexistent_geoillum_dir"),
    R("out-proc-folder", cfg("path: /proc/geoillum_no/out.exr"), "output.path", "/proc/geoillum_no"),
    R("out-netcdf-folder", cfg("path: out/stack.exr\nnetcdf: adir", extra_makers=[lambda d: (d / "adir").mkdir()]),
      "output.netcdf", "adir"),
    # --- preview
    Case("preview-missing", ["preview", "nope.exr"], ("nope.exr",)),
    Case("preview-not-exr", ["preview", "dem.tif"], ("dem.tif",), dem_ok),
    Case("preview-time-outside", ["preview", "out/stack.exr", "--time", "2030-01-01T00:00Z"], ("2030-01-01",),
         stack_of("a.yaml")),
    Case("preview-time-garbage", ["preview", "out/stack.exr", "--time", "teatime"], ("teatime",), stack_of("a.yaml")),
    Case("preview-exaggeration", ["preview", "out/stack.exr", "--exaggeration", "-1"], ("--exaggeration",),
         stack_of("a.yaml")),
    Case("preview-variable", ["preview", "out/stack.exr", "--variable", "nope.lux"], ("nope.lux",),
         stack_of("a.yaml")),
    Case("preview-out-is-file", ["preview", "out/stack.exr", "--out", "notes.txt"], ("notes.txt",),
         both(stack_of("a.yaml"), write("notes.txt", "mine"))),
    Case("preview-foreign-png", ["preview", "out/stack.exr", "--out", "pics"], ("--out", "not a geoillum picture"),
         both(stack_of("a.yaml"), write("pics/stack_20260621T100000Z.png", b"\x89PNG\r\n\x1a\n"))),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_a_mistake_is_refused_or_warned_and_loses_nothing(case, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    if case.setup is not None:
        case.setup(tmp_path)
    capsys.readouterr()
    before = digests(tmp_path)
    try:
        code = main(list(case.argv))
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code == case.code, f"exit {code}\nstdout: {out[-2000:]}\nstderr: {err[-3000:]}"
    assert "Traceback" not in err and "Traceback" not in out
    said = err if case.code else err + out
    for n in case.needles:
        assert n in said, f"{n!r} not in:\n{said[-3000:]}"
    if case.code:
        assert "warning" in err or "error" in err
    else:
        assert "warning:" in err  # accepted only with a one-line warning that says what was assumed
    after = digests(tmp_path)
    changed = [f for f in before if after.get(f) != before[f]]
    assert not changed, f"files changed or removed: {changed}"
    if case.code:
        assert sorted(after) == sorted(before), f"a refused command wrote {sorted(set(after) - set(before))}"


def test_the_corpus_has_at_least_100_cases():
    assert len(CASES) + len(SIGNALS) >= 100 and len({c.id for c in CASES}) == len(CASES)


# ----------------------------------------------------------------------------- signals
SIGNALS = [(signal.SIGTERM, 143), (signal.SIGINT, 130)]
#: ``python -c`` this, then a program and its arguments: runs it with SIGINT, SIGTERM and SIGHUP
#: at their defaults whatever this process inherited
DEFAULT_SIGNALS_THEN_EXEC = ("import os, signal, sys\n"
                             "for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):\n"
                             "    signal.signal(s, signal.SIG_DFL)\n"
                             "os.execv(sys.argv[1], sys.argv[1:])")


@pytest.mark.parametrize("sig, code", SIGNALS, ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_run_keeps_every_file_and_leaves_no_temp(tmp_path, sig, code):
    dem_ok(tmp_path)
    times = "{start: 2026-06-21T00:00Z, end: 2026-06-23T00:00Z, step: 20min}"
    c = write_cfg(tmp_path, output="path: out/stack.exr", times=times)
    before = digests(tmp_path)
    exe = pathlib.Path(sys.executable).with_name("geoillum")
    # as from a terminal: SIGINT at its default (a background job of a script inherits it
    # ignored, and Python then leaves it ignored); set before exec, which keeps a default
    proc = subprocess.Popen([sys.executable, "-c", DEFAULT_SIGNALS_THEN_EXEC, str(exe), "run", str(c), "--no-progress"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        while not list(tmp_path.glob("out/.stack.exr.*.parts/*_2026*.exr")):  # a timestep part is on disk
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "the run wrote no part in 300 s"
            time.sleep(0.05)
        proc.send_signal(sig)
        err = proc.communicate(timeout=300)[1]
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert "interrupted" in err and "rerun to resume" in err and "Traceback" not in err
    after = digests(tmp_path)
    assert all(after[f] == h for f, h in before.items())
    assert not [f for f in after if ".tmp-" in f], sorted(after)
    assert not (tmp_path / "out" / "stack.exr").exists()
    shutil.rmtree(tmp_path / "out")
