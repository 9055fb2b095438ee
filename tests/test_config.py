"""Run configs: loading, every problem at once with its YAML line, times, schema, examples."""
from __future__ import annotations

import json
import os
import pathlib
import textwrap

import numpy as np
import pytest

from geoillum.config import (SCHEMA_PATH, RunConfig, describe, json_schema, load_config, schema_text,
                             validate_mapping, write_schema)
from geoillum.errors import ConfigError, GeoillumError
from geoillum.astro.timescale import jd_to_iso, parse_instant

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED_DEM = ROOT.parent / "shared" / "dem"

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
MINUTE = 1.0 / 1440.0  # [d]
SECOND = 1.0 / 86400.0  # [d]

MINIMAL = """\
dem: {dem}
times: [2026-12-24T22:00:00Z, 2026-12-25T10:00:00Z]
scene:
  preset: undeger2009
  moon: {{parallax: true}}
  atmosphere: {{model: turbidity, visibility_km: 20}}
output:
  path: outputs/alps.exr
"""


def write(folder: pathlib.Path, text: str, name: str = "run.yaml") -> pathlib.Path:
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def problems_of(path, **kw) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_config(path, **kw)
    return info.value.problems


@pytest.fixture
def tiny_dem(tmp_path) -> pathlib.Path:
    """A stand-in DEM file (the config only checks that it exists; reading is the job's)."""
    p = tmp_path / "tiny.tif"
    p.write_bytes(b"II*\x00")
    return p


# ----------------------------------------------------------------------------- minimal form
def test_minimal_form_relative_paths(tmp_path, tiny_dem):
    cfg = load_config(write(tmp_path, MINIMAL.format(dem="tiny.tif")))
    assert isinstance(cfg, RunConfig)
    assert cfg.dem == str(tiny_dem)  # resolved against the config's folder, not the cwd
    assert cfg.output.path == tmp_path / "outputs" / "alps.exr"
    assert cfg.scene.preset == "undeger2009"
    assert cfg.scene["moon.parallax"] is True
    assert cfg.scene["atmosphere.model"] == "turbidity"
    assert cfg.scene["atmosphere.visibility_km"] == 20.0
    assert cfg.scene["surface.albedo"] == 1.0  # K_norm: the paper's dull white
    assert cfg.output.layout == "multipart" and cfg.output.pixel_type == "float"
    assert cfg.output.compression == "zip" and cfg.output.overwrite is False
    assert cfg.output.layers == ("sun.lux", "moon.lux", "stars.lux", "total.lux", "luminance")
    jd = cfg.resolve_times(46.5, 8.5)
    assert jd.dtype == np.float64
    assert [jd_to_iso(j) for j in jd] == ["2026-12-24T22:00:00Z", "2026-12-25T10:00:00Z"]
    assert not (tmp_path / "outputs").exists()  # validation creates nothing


def test_minimal_form_from_a_sibling_folder(tmp_path, tiny_dem):
    sub = tmp_path / "configs"
    sub.mkdir()
    cfg = load_config(write(sub, MINIMAL.format(dem="../tiny.tif")))
    assert cfg.dem == str(tiny_dem)
    assert cfg.output.path == sub / "outputs" / "alps.exr"


def test_minimal_form_real_dem(tmp_path, shared_dem):
    dem = shared_dem("N46E008.tif")
    cfg = load_config(write(tmp_path, MINIMAL.format(dem=dem)))
    assert cfg.dem == str(dem)
    assert "moon.parallax=True" in describe(cfg)


def test_albedo_raster_resolves(tmp_path, tiny_dem):
    (tmp_path / "albedo.tif").write_bytes(b"II*\x00")
    text = MINIMAL.format(dem="tiny.tif") + "  overwrite: true\n"
    text = text.replace("scene:\n", "scene:\n  surface: {albedo: albedo.tif}\n")
    cfg = load_config(write(tmp_path, text))
    assert cfg.scene["surface.albedo"] == str(tmp_path / "albedo.tif")
    assert cfg.output.overwrite is True
    (tmp_path / "albedo.tif").unlink()
    (p,) = problems_of(tmp_path / "run.yaml")
    assert p.startswith("scene.surface.albedo (line 4): no such albedo raster")


def test_constant_albedo(tmp_path, tiny_dem):
    text = MINIMAL.format(dem="tiny.tif").replace("scene:\n", "scene:\n  surface: {albedo: 0.3}\n")
    assert load_config(write(tmp_path, text)).scene["surface.albedo"] == 0.3


# ----------------------------------------------------------------------------- problems
SEVERAL = """\
dem: tiny.tif
times:
  start: 2026-12-24T22:00:00Z
  end: 2026-12-25T06:00:00Z
  step: 1h
scene:
  preset: undeger2009
  moon:
    parallax: true
    colour: red
  atmosphere:
    model: turbidity
    sky: clear
    visibility_km: -5
output:
  path: outputs/alps.exr
  pixel_type: double
  layers: [total.lux, sun.lux, 7]
  summary: {thresholds_lux: [0.01, x]}
"""


def test_several_problems_at_once_with_lines(tmp_path, tiny_dem):
    probs = problems_of(write(tmp_path, SEVERAL))
    assert len(probs) == 5, probs
    assert probs[0].startswith("scene.moon.colour (line 10): unknown key")
    assert probs[1] == "scene.atmosphere.visibility_km (line 14): must be > 0.0, got -5" \
        or probs[1] == "scene.atmosphere.visibility_km (line 14): must be > 0, got -5"
    assert probs[2].startswith("output.pixel_type (line 17): must be one of 'float' or 'half', got 'double'")
    assert probs[3].startswith("output.layers.2 (line 18): ")
    assert probs[4].startswith("output.summary.thresholds_lux.1 (line 19): ")
    # the ConfigError message carries them all
    with pytest.raises(ConfigError, match=r"5 problems") as info:
        load_config(tmp_path / "run.yaml")
    assert "scene.atmosphere.visibility_km (line 14)" in str(info.value)
    assert isinstance(info.value, (GeoillumError, ValueError))


@pytest.mark.parametrize("snippet, expected", [
    ("scene: {atmosphere: {visibility_km: -5}}", "scene.atmosphere.visibility_km (line 4): must be > 0"),
    ("scene: {preset: undeger2010}", "scene.preset (line 4): must be one of 'undeger2009'"),
    ("scene: {moon: {parallax: 3}}", "scene.moon.parallax (line 4): "),
    ("scene: {terrain: {sectors: many}}", "scene.terrain.sectors (line 4): "),
    ("scene: {sun: {brightness: 2}}", "scene.sun.brightness (line 4): unknown key"),
    ("colour: red", "colour (line 4): unknown key"),
])
def test_one_problem(tmp_path, tiny_dem, snippet, expected):
    text = f"dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z]\noutput: {{path: out.exr}}\n{snippet}\n"
    probs = problems_of(write(tmp_path, text))
    assert len(probs) == 1 and probs[0].startswith(expected), probs


def test_unknown_output_key_and_wrong_types(tmp_path, tiny_dem):
    text = """\
    dem: tiny.tif
    times: [2026-12-24T22:00:00Z]
    output:
      path: out.exr
      compresion: zip
      previews: 3
      netcdf: 4
      overwrite: "yes please"
    """
    probs = problems_of(write(tmp_path, text))
    assert [p.split(":")[0] for p in probs] == [
        "output.compresion (line 5)", "output.previews (line 6)", "output.netcdf (line 7)",
        "output.overwrite (line 8)"]


@pytest.mark.parametrize("times, expected", [
    ("[]", "times (line 2): the list of times is empty"),
    ("{start: 2026-12-24T22:00:00Z, end: 2026-12-25T06:00:00Z, step: -15min}", "times.step (line 2): must be a positive"),
    ("{start: 2026-12-24T22:00:00Z, end: 2026-12-25T06:00:00Z, step: 0s}", "times.step (line 2): must be a positive"),
    ("{start: 2026-12-25T06:00:00Z, end: 2026-12-24T22:00:00Z, step: 1h}", "times.end (line 2): end '2026-12-24T22:00:00Z'"),
    ("[2026-12-24T22:00:00Z, 2026-12-24T23:00:00+01:00]", "times.1 (line 2): '2026-12-24T23:00:00+01:00' is the same instant"),
    ("[2026-02-30T22:00:00Z]", "times.0 (line 2): cannot parse"),
    ("{night_of: 2026-12-32}", "times.night_of (line 2): must be a calendar date"),
    ("{start: 2026-12-24T22:00, end: 2026-12-25T06:00, step: 1h, timezone: Mars/Olympus}",
     "times.timezone (line 2): unknown time zone 'Mars/Olympus'"),
    ("{start: 2026-12-24T22:00:00Z, step: 1h}", "times.end (line 2): field required"),
    ("2026-12-24T22:00:00Z", "times (line 2): must be a list of ISO 8601 instants, a range"),
])
def test_bad_times(tmp_path, tiny_dem, times, expected):
    text = f"dem: tiny.tif\ntimes: {times}\noutput: {{path: out.exr}}\n"
    probs = problems_of(write(tmp_path, text))
    assert len(probs) == 1 and probs[0].startswith(expected), probs


def test_missing_dem_and_glob(tmp_path):
    text = "dem: [nothere.tif, 'tiles/*.hgt', builtin:nope]\ntimes: [2026-12-24T22:00:00Z]\noutput: {path: o.exr}\n"
    probs = problems_of(write(tmp_path, text))
    assert probs[0] == (f"dem.0 (line 1): no such DEM file {str(tmp_path / 'nothere.tif')!r}; check the path "
                        f"(relative paths resolve against the config file's folder {str(tmp_path)!r})")
    assert probs[1].startswith("dem.1 (line 1): the glob") and "matches no file" in probs[1]
    assert probs[2].startswith("dem.2 (line 1): unknown built-in DEM 'builtin:nope'")
    # check_files=False: structure only
    cfg = load_config(write(tmp_path, text.replace(", builtin:nope", "")), check_files=False)
    assert cfg.dem[0] == str(tmp_path / "nothere.tif")


def test_dem_glob_sorted_and_mapping(tmp_path):
    for n in ("b.hgt", "a.hgt", "c.txt"):
        (tmp_path / "tiles").mkdir(exist_ok=True)
        (tmp_path / "tiles" / n).write_bytes(b"\0")
    text = ("dem: {path: 'tiles/*.hgt', crs: 'EPSG:4326', bbox: [8.4, 46.5, 8.8, 46.8]}\n"
            "times: [2026-12-24T22:00:00Z]\noutput: {path: o.exr}\n")
    cfg = load_config(write(tmp_path, text))
    assert cfg.dem == (str(tmp_path / "tiles" / "a.hgt"), str(tmp_path / "tiles" / "b.hgt"))
    assert cfg.dem_crs == "EPSG:4326" and cfg.bbox == (8.4, 46.5, 8.8, 46.8)
    bad = text.replace("46.5, 8.8, 46.8", "46.9, 8.8, 46.8").replace("EPSG:4326", "EPSG:0")
    probs = problems_of(write(tmp_path, bad))
    assert probs[0].startswith("dem.crs (line 1): unknown CRS 'EPSG:0'")
    assert probs[1].startswith("dem.bbox (line 1): south (46.9) must be < north (46.8)")


def test_builtin_dem(tmp_path):
    cfg = load_config(write(tmp_path, "dem: builtin:jacksboro\ntimes: [2026-12-24T22:00:00Z]\noutput: {path: o.exr}\n"))
    assert cfg.dem == "builtin:jacksboro"


def _unwritable_parent(tmp_path) -> pathlib.Path:
    """A folder no output can be created in.  Root ignores chmod: use a file as the parent."""
    if os.geteuid() == 0:
        blocker = tmp_path / "not_a_folder"
        blocker.write_text("x")
        return blocker / "sub"
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    return ro / "sub"


def test_unwritable_output_folder(tmp_path, tiny_dem):
    target = _unwritable_parent(tmp_path)
    text = f"dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z]\noutput:\n  path: {target}/alps.exr\n"
    (p,) = problems_of(write(tmp_path, text))
    assert p.startswith("output.path (line 4): ")
    assert ("is a file, not a folder" in p) or ("is not writable" in p)
    assert not (target.parent.is_dir() and target.exists())  # nothing created
    # also reported when other output keys are wrong
    probs = problems_of(write(tmp_path, text + "  layout: sideways\n"))
    assert [q.split(":")[0] for q in probs] == ["output.path (line 4)", "output.layout (line 5)"]


def test_file_as_parent_folder(tmp_path, tiny_dem):
    (tmp_path / "afile").write_text("x")
    text = "dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z]\noutput: {path: afile/x.exr, geotiff: afile/tifs}\n"
    probs = problems_of(write(tmp_path, text))
    assert probs[0].startswith(f"output.path (line 3): {str(tmp_path / 'afile')!r} is a file, not a folder")
    assert probs[1].startswith("output.geotiff (line 3): ")


def test_layers_need_the_scene(tmp_path, tiny_dem):
    text = ("dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z]\nscene: {sun: {enabled: false}}\n"
            "output: {path: o.exr, layers: [total.lux, sun.shadow, sky_view]}\n")
    probs = problems_of(write(tmp_path, text))
    assert probs == [
        "output.layers.1 (line 4): layer 'sun.shadow' needs sun.enabled: true and terrain.shadows: true in the "
        "scene; turn it on or drop the layer",
        "output.layers.2 (line 4): layer 'sky_view' needs terrain.sky_view: true in the scene; turn it on or "
        "drop the layer"]


def test_output_options(tmp_path, tiny_dem):
    text = """\
    dem: tiny.tif
    times: [2026-12-24T22:00:00Z, 2026-12-24T23:00:00Z]
    scene: {terrain: {shadows: true}}
    output:
      path: out/alps.exr
      layout: per_timestep
      pixel_type: half
      compression: piz
      layers: [moon.lux, moon.shadow, total.lux]
      netcdf: true
      zarr: other/alps.zarr
      geotiff: true
      previews: {times: [2026-12-24T23:00:00+01:00], vertical_exaggeration: 3, contact_sheet: false}
      summary: {thresholds_lux: [0.005]}
    """
    o = load_config(write(tmp_path, text)).output
    assert o.layout == "per-timestep"  # the writer's spelling
    assert (o.pixel_type, o.compression) == ("half", "piz")
    assert o.layers == ("moon.lux", "moon.shadow", "total.lux")
    assert o.netcdf == tmp_path / "out" / "alps.nc"
    assert o.zarr == tmp_path / "other" / "alps.zarr"
    assert o.geotiff == tmp_path / "out" / "alps_geotiff"
    assert o.previews.enabled and o.previews.times == ("2026-12-24T22:00:00Z",)
    assert o.previews.vertical_exaggeration == 3.0 and o.previews.contact_sheet is False
    assert o.summary.enabled and o.summary.thresholds_lux == (0.005,)
    short = load_config(write(tmp_path, "dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z]\n"
                                        "output: {path: o.exr, previews: true, summary: true}\n")).output
    assert short.previews.enabled and short.previews.times == "all"
    assert short.summary.enabled and short.summary.thresholds_lux == (0.001, 0.01, 0.1)


def test_yaml_syntax_and_duplicates(tmp_path, tiny_dem):
    with pytest.raises(ConfigError, match="not valid YAML") as info:
        load_config(write(tmp_path, "dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z\noutput: {path: o.exr}\n"))
    assert info.value.problems[0].startswith("line 3, column ")
    probs = problems_of(write(tmp_path, "dem: tiny.tif\ntimes: [2026-12-24T22:00:00Z]\n"
                                        "output: {path: o.exr}\ndem: other.tif\n"))
    assert probs[0] == "dem (line 4): duplicate key; the first is on line 1"
    with pytest.raises(ConfigError, match="must be a mapping"):
        load_config(write(tmp_path, "- a\n- b\n"))
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "absent.yaml")
    probs = problems_of(write(tmp_path, "dem: tiny.tif\n"))
    assert [p.split(":")[0] for p in probs] == ["times", "output"]


# ----------------------------------------------------------------------------- times
def _cfg(tmp_path, times: str) -> RunConfig:
    return load_config(write(tmp_path, f"dem: builtin:jacksboro\ntimes: {times}\noutput: {{path: o.exr}}\n"))


def test_range_in_a_time_zone(tmp_path):
    # Zurich is UTC+2 in July (DST) and UTC+1 in January
    jd = _cfg(tmp_path, "{start: 2026-07-01T06:00, end: 2026-07-01T08:00, step: 30min, "
                        "timezone: Europe/Zurich}").resolve_times()
    assert [jd_to_iso(j) for j in jd] == ["2026-07-01T04:00:00Z", "2026-07-01T04:30:00Z", "2026-07-01T05:00:00Z",
                                          "2026-07-01T05:30:00Z", "2026-07-01T06:00:00Z"]
    jd = _cfg(tmp_path, "{start: 2026-01-01T06:00, end: '2026-01-01T07:00:00Z', step: 1h, "
                        "timezone: '+05:30'}").resolve_times()
    assert jd.size == 7  # 06:00+05:30 to 07:00Z: the end carries its own offset
    assert (jd_to_iso(jd[0]), jd_to_iso(jd[-1])) == ("2026-01-01T00:30:00Z", "2026-01-01T06:30:00Z")
    jd = _cfg(tmp_path, "{start: 2026-01-01T00:00:00Z, end: 2026-01-02T00:00:00Z, step: 1h}").resolve_times()
    assert jd.size == 25 and abs(jd[1] - jd[0] - 1 / 24) < SECOND


def _skyfield_sun_events(lat, lon, jd0, jd1):
    almanac = pytest.importorskip("skyfield.almanac")
    from skyfield.api import Loader, wgs84
    from skyfield_data import get_skyfield_data_path

    load = Loader(get_skyfield_data_path(), expire=False)
    ts = load.timescale(builtin=True)
    eph = load("de421.bsp")
    t, up = almanac.find_discrete(ts.ut1_jd(jd0), ts.ut1_jd(jd1), almanac.sunrise_sunset(eph, wgs84.latlon(lat, lon)))
    return t.ut1[up == 0], t.ut1[up == 1]  # settings, risings (UT1 ≈ UTC within 0.9 s)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("lat, lon, date, tz", [
    (46.6, 8.6, "2026-12-24", "Europe/Zurich"),
    (36.6, -84.2, "2026-06-21", None),
    (-33.0, -70.5, "2026-03-20", "America/Santiago"),
])
def test_night_of_matches_skyfield(tmp_path, lat, lon, date, tz):
    spec = f"{{night_of: {date}, step: 1h" + (f", timezone: {tz}" if tz else "") + "}"
    cfg = _cfg(tmp_path, spec)
    sunset, sunrise = cfg.night_bounds(lat, lon)
    sets, rises = _skyfield_sun_events(lat, lon, sunset - 0.5, sunrise + 0.5)
    assert np.min(np.abs(sets - sunset)) < 2 * MINUTE
    assert np.min(np.abs(rises - sunrise)) < 2 * MINUTE
    assert 0.2 < sunrise - sunset < 0.8  # the same night, not the next one
    jd = cfg.resolve_times(lat, lon)
    assert jd[0] == sunset and jd[-1] == sunrise
    assert np.all(np.diff(jd) <= 1 / 24 + SECOND) and np.all(np.diff(jd) > 0)


def test_night_of_local_date(tmp_path):
    # the evening of 24 Dec in Zurich: sunset ~15:4x UTC on 24 Dec, sunrise on 25 Dec
    sunset, sunrise = _cfg(tmp_path, "{night_of: 2026-12-24, timezone: Europe/Zurich}").night_bounds(46.6, 8.6)
    assert jd_to_iso(sunset).startswith("2026-12-24T15:")
    assert jd_to_iso(sunrise).startswith("2026-12-25T07:")


@pytest.mark.parametrize("lat, lon, word", [(-73.0, -87.0, "polar night"), (78.0, 15.0, "polar day")])
def test_night_of_polar(tmp_path, lat, lon, word):
    cfg = _cfg(tmp_path, "{night_of: 2026-06-21, step: 1h}")
    with pytest.raises(ConfigError) as info:
        cfg.resolve_times(lat, lon)
    (p,) = info.value.problems
    assert p.startswith("times.night_of (line 2): the Sun does not set on 2026-06-21")
    assert word in p and "start, end, step" in p


# ----------------------------------------------------------------------------- schema + examples
def test_shipped_schema_is_current():
    assert SCHEMA_PATH.read_text(encoding="utf-8") == schema_text(), \
        "geoillum/schema/geoillum-config.schema.json is stale: run `make schema`"


def test_write_schema(tmp_path):
    p = write_schema(tmp_path / "s.json")
    assert json.loads(p.read_text()) == json_schema()
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.Draft202012Validator.check_schema(json_schema())


def _schema_validator():
    jsonschema = pytest.importorskip("jsonschema")
    return jsonschema.Draft202012Validator(json.loads(SCHEMA_PATH.read_text()))


def test_schema_rejects_what_the_loader_rejects():
    from geoillum.config import parse_yaml

    v = _schema_validator()
    good, _, _ = parse_yaml(MINIMAL.format(dem="x.tif"))
    assert not list(v.iter_errors(good))
    for bad in (SEVERAL, MINIMAL.format(dem="x.tif").replace("preset: undeger2009", "preset: nope"),
                "dem: x.tif\ntimes: []\noutput: {path: o.exr}\n"):
        data, _, _ = parse_yaml(bad)
        assert list(v.iter_errors(data)), bad


def test_examples_exist():
    names = {p.name for p in CONFIGS}
    assert {"default.yaml", "alps_day.yaml", "moonlit_planning.yaml", "polar_night.yaml",
            "full_moon.yaml", "new_moon.yaml"} <= names
    readme = (ROOT / "configs" / "README.md").read_text()
    for n in names:
        assert f"`{n}`" in readme, f"configs/README.md does not document {n}"


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_example_configs_validate(path):
    from geoillum.config import parse_yaml

    data, _, _ = parse_yaml(path.read_text())
    assert not [e.message for e in _schema_validator().iter_errors(data)]
    cfg = load_config(path, check_files=SHARED_DEM.is_dir())
    text = describe(cfg)
    assert "timestep" in text or "night of" in text
    assert str(cfg.output.path).startswith(str(ROOT / "outputs"))


def test_default_config():
    cfg = load_config(ROOT / "configs" / "default.yaml")
    assert cfg.dem == "builtin:jacksboro"
    assert cfg.output.path == ROOT / "outputs" / "default.exr"
    assert cfg.output.previews.enabled and cfg.output.summary.enabled
    assert cfg.output.layers == ("sun.lux", "moon.lux", "stars.lux", "sky.lux", "total.lux", "luminance",
                                 "sun.shadow", "moon.shadow")  # shadows on: their layers by default
    jd = cfg.resolve_times(36.6, -84.2)
    assert 4 <= jd.size <= 12 and (jd[-1] - jd[0]) < 1.5  # a day and the following night


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_polar_example_is_a_polar_night():
    from geoillum.config.times import sun_true_altitude_deg

    cfg = load_config(ROOT / "configs" / "polar_night.yaml", check_files=False)
    jd = cfg.resolve_times(-73.1, -87.2)
    assert np.all(sun_true_altitude_deg(jd, -73.1, -87.2) < -0.833)


def test_validate_mapping_without_a_file(tmp_path):
    cfg = validate_mapping({"dem": "builtin:jacksboro", "times": ["2026-12-24T22:00:00Z"],
                            "output": {"path": "o.exr"}}, base=tmp_path)
    assert cfg.config_path is None and cfg.output.path == tmp_path / "o.exr"
    assert parse_instant(cfg.times[0]) == cfg.resolve_times()[0]
