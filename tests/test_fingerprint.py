"""Resume and fingerprint (issue 13): every config key that changes an output byte changes the
fingerprint, and a rerun after changing it reuses no old part.

The keys come from the config model itself (its JSON Schema), so a key added later is
checked without anyone listing it here; a key of a kind this file cannot vary fails the
test until a variation is added.  ``job.NOT_FINGERPRINTED`` (the keys that change no byte)
is checked the other way: changing one leaves every output byte as it was.
"""
from __future__ import annotations

import copy
import hashlib
import types

import pytest

from badfiles import make_dem, write_cfg
from geoillum.pipeline import job, parts
from geoillum.config import json_schema, load_config, validate_mapping

BASE = {"dem": "builtin:jacksboro", "times": ["2026-06-21T10:00:00Z"], "scene": {"preset": "undeger2009"},
        "output": {"path": "out/stack.exr"}}

#: leaves whose values this file cannot derive from the schema: the variations to try
EXPLICIT = {
    ("dem",): ["other.tif"],
    ("dem", "path"): [None],  # the DEM's identity is in the inputs' (path, size, mtime); see test below
    ("dem", "crs"): ["EPSG:4326"],
    ("dem", "bbox"): [[-84.3, 36.55, -84.25, 36.6]],
    ("times",): [["2026-06-21T11:00:00Z"], ["2026-06-21T10:00:00Z", "2026-06-21T11:00:00Z"]],
    ("times", "start"): ["2026-06-21T09:00:00Z"],
    ("times", "end"): ["2026-06-21T13:00:00Z"],
    ("times", "step"): ["30min"],
    ("times", "timezone"): ["+02:00", "Europe/Zurich"],
    ("times", "night_of"): ["2026-06-22"],
    ("output", "path"): ["out/other.exr"],
    ("output", "netcdf"): [True, "out/x.nc"],
    ("output", "zarr"): [True, "out/x.zarr"],
    ("output", "geotiff"): [True, "out/gt"],
    ("output", "previews", "times"): [["2026-06-21T10:00:00Z"]],
    ("scene", "surface", "albedo"): [0.5],
    ("name",): ["renamed"],
    ("description",): ["described"],
}
#: the parent mapping a nested leaf needs (a times range, a night, a DemSource)
PARENTS = {
    ("times",): {"start": "2026-06-21T10:00:00Z", "end": "2026-06-21T12:00:00Z", "step": "1h"},
    ("dem",): {"path": "builtin:jacksboro"},
}
NIGHT = {"night_of": "2026-06-21", "step": "1h"}


def resolve_path(schema, node):
    while "$ref" in node:
        node = schema["$defs"][node["$ref"].split("/")[-1]]
    return node


def leaves(schema, node=None, path=()):
    """(key path, leaf schema) of every leaf of the config model, through objects in oneOf/anyOf."""
    node = resolve_path(schema, schema if node is None else node)
    objs = [resolve_path(schema, v) for v in node.get("oneOf", []) + node.get("anyOf", [])]
    objs = [o for o in objs if "properties" in o] + ([node] if "properties" in node else [])
    if not objs:
        yield path, node
        return
    scalar = [v for v in node.get("oneOf", []) + node.get("anyOf", []) if "properties" not in resolve_path(schema, v)
              and resolve_path(schema, v).get("type") != "null"]
    if path and scalar:
        yield path, node  # the scalar form (``previews: true``) is a leaf too
    seen = set()
    for o in objs:
        for k, v in o["properties"].items():
            if k not in seen:
                seen.add(k)
                yield from leaves(schema, v, path + (k,))


def candidates(path, leaf):
    if path in EXPLICIT:
        return EXPLICIT[path]
    kinds = [leaf] + [v for v in leaf.get("oneOf", []) + leaf.get("anyOf", [])]
    out = []
    for k in kinds:
        if "enum" in k:
            out += list(k["enum"])
        if k.get("type") == "boolean":
            out += [True, False]
        if k.get("type") in ("number", "integer"):
            lo = k.get("minimum", k.get("exclusiveMinimum", 0))
            hi = k.get("maximum", k.get("exclusiveMaximum", 10 ** 6))
            vals = [lo + 1, (lo + hi) / 2, lo + 0.5, hi - 1, 3, 2]
            out += [int(v) if k["type"] == "integer" else float(v) for v in vals]
        if k.get("type") == "array":
            item = k.get("items", {})
            out += [[v] for v in item.get("enum", [])] if "enum" in item else [[0.002, 0.2], [0.5]]
    return out


def _set(data, path, value):
    d = data
    for i, k in enumerate(path[:-1]):
        cur = d.get(k)
        if not isinstance(cur, dict):
            d[k] = copy.deepcopy(PARENTS.get(path[: i + 1], {}))
        d = d[k]
    d[path[-1]] = value


def _fp(data, tmp_path):
    cfg = validate_mapping(data, base=tmp_path, check_files=False)
    return job.fingerprint(cfg, cfg.scene, types.SimpleNamespace(shape=(8, 8)))


def _meaning(data, tmp_path):
    """What a config means once resolved (preset defaults filled in, aliases and paths resolved)."""
    c = validate_mapping(data, base=tmp_path, check_files=False)
    return (c.scene.values, c.output, c.dem, c.dem_crs, c.bbox, repr(c.times), c.name, c.description)


def _base_for(path):
    """The config a leaf is varied from: its parent mapping present, with the defaults."""
    data = copy.deepcopy(BASE)
    if path[0] == "times" and path[1:] in (("night_of",), ("timezone",)):
        data["times"] = dict(NIGHT)
    elif len(path) > 1 and path[0] in ("times", "dem"):
        data[path[0]] = copy.deepcopy(PARENTS[(path[0],)])
    elif len(path) > 2:  # output.previews.x, scene.moon.x: the mapping form of the parent
        _set(data, path[:-1], {"enabled": True} if path[1] in ("previews", "summary", "tiles") else {})
        if path[-2] in ("previews", "summary", "tiles") and path[-1] == "enabled":
            _set(data, path[:-1], {})
    return data


def test_every_config_key_that_changes_an_output_byte_changes_the_fingerprint(tmp_path):
    schema = json_schema()
    found = list(leaves(schema))
    assert len(found) > 40  # the walk reaches every section (scene options, output, times, dem)
    not_fp = set()
    for k, v in job.NOT_FINGERPRINTED.items():
        not_fp |= {(k,)} if v is True else {(k, kk) for kk in v}
    missed, unvaried = [], []
    for path, leaf in found:
        if path == ("dem", "path"):
            continue  # the DEM file: test_a_changed_input_raster_changes_the_fingerprint
        base = _base_for(path)
        try:
            fp0 = _fp(base, tmp_path)
        except Exception as exc:  # noqa: BLE001 — a base that does not validate is this file's bug
            raise AssertionError(f"{'.'.join(path)}: base config invalid: {exc}") from None
        changed = None
        for value in candidates(path, leaf):
            data = copy.deepcopy(base)
            _set(data, path, value)
            try:
                fp = _fp(data, tmp_path)
            except Exception:  # noqa: BLE001 — an invalid combination: try the next value
                continue
            if _meaning(data, tmp_path) == _meaning(base, tmp_path):
                continue  # the same config once resolved (the value was the default, or an alias)
            changed = fp != fp0
            break
        if changed is None:
            unvaried.append(".".join(path))
        elif changed == (path in not_fp):
            missed.append(".".join(path))
    assert not unvaried, f"no valid variation for {unvaried}: add one to EXPLICIT"
    assert not missed, f"fingerprint wrong for {missed} (hashed though NOT_FINGERPRINTED, or not hashed)"


def test_a_changed_input_raster_changes_the_fingerprint(tmp_path):
    make_dem(tmp_path / "dem.tif")
    make_dem(tmp_path / "alb.tif", value=0.5)
    cfg = load_config(write_cfg(tmp_path, scene="{surface: {albedo: alb.tif}}"))
    dem = types.SimpleNamespace(shape=(24, 24))
    fp0 = job.fingerprint(cfg, cfg.scene, dem)
    for name, kw in (("dem.tif", {}), ("alb.tif", {"value": 0.25})):
        make_dem(tmp_path / name, n=24, lat0=46.6, **kw)  # new content, same path
        fp1 = job.fingerprint(cfg, cfg.scene, dem)
        assert fp1 != fp0, name
        fp0 = fp1


@pytest.mark.parametrize("what", ["HORIZON_BLOCK_CELLS", "HORIZON_BLOCK_HALOS", "HORIZON_BLOCK_ROUND",
                                  "HORIZON_HALO_MARGIN_CELLS", "shape", "version", "config file"])
def test_what_decides_an_output_byte_outside_the_config_changes_the_fingerprint(tmp_path, monkeypatch, what):
    """Besides the config: the horizon block lattice (the blocks a tiled run's horizons are
    computed in, which set their float32 rounding), the DEM's shape, geoillum's version and
    which config file the run belongs to (every part records it)."""
    from geoillum.pipeline import tiling

    make_dem(tmp_path / "dem.tif")
    cfg = load_config(write_cfg(tmp_path))
    dem = types.SimpleNamespace(shape=(24, 24))
    fp0 = job.fingerprint(cfg, cfg.scene, dem)
    assert job.fingerprint(load_config(write_cfg(tmp_path)), cfg.scene, dem) == fp0  # the same run: the same
    if what == "shape":
        dem = types.SimpleNamespace(shape=(24, 25))
    elif what == "version":
        monkeypatch.setattr(parts, "__version__", parts.__version__ + ".post1")  # (the fingerprint's module)
    elif what == "config file":
        cfg = load_config(write_cfg(tmp_path, name="copy.yaml"))  # the same text, another file
    else:
        monkeypatch.setattr(tiling, what, getattr(tiling, what) + 1)
    assert job.fingerprint(cfg, cfg.scene, dem) != fp0


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("edit", [
    ("scene: {preset: undeger2009}", "scene: {preset: undeger2009, moon: {parallax: true}}"),
    ("  path: out/stack.exr", "  path: out/stack.exr\n  layers: [total.lux]"),
    ("  path: out/stack.exr", "  path: out/stack.exr\n  pixel_type: half"),
    ("  path: out/stack.exr", "  path: out/stack.exr\n  compression: piz"),
    ("  summary: true", "  summary: {enabled: true, thresholds_lux: [0.5]}"),
    ("dem: dem.tif", "dem: {path: dem.tif, bbox: [8.001, 46.496, 8.019, 46.4995]}"),
    ("times: [2026-06-21T10:00:00Z, 2026-06-21T22:00:00Z]", "times: [2026-06-21T10:00:00Z, 2026-06-21T22:00:00Z, "
                                                            "2026-06-21T23:00:00Z]"),
], ids=["scene", "layers", "pixel_type", "compression", "summary", "bbox", "times"])
def test_a_rerun_after_a_change_reuses_no_old_part(tmp_path, edit, monkeypatch):
    make_dem(tmp_path / "dem.tif")
    p = write_cfg(tmp_path, output="path: out/stack.exr\nsummary: true")
    first = job.run_job(load_config(p), progress=False)
    assert len(first.computed) == 2
    p.write_text(p.read_text().replace(*edit))
    assert edit[1] in p.read_text()
    cfg = load_config(p)
    reused = []
    real = job._run_started

    def spy(cfg, js, summary, *a, **kw):
        out = real(cfg, js, summary, *a, **kw)
        reused.extend(summary.resumed)
        return out

    monkeypatch.setattr(job, "_run_started", spy)
    s = job.run_job(cfg, progress=False)
    assert not s.up_to_date and not reused and len(s.computed) == len(cfg.model.times)


def test_a_key_outside_the_fingerprint_changes_no_output_byte(tmp_path):
    make_dem(tmp_path / "dem.tif")
    p = write_cfg(tmp_path, output="path: out/stack.exr\nsummary: true")
    job.run_job(load_config(p), progress=False)
    before = _sha(tmp_path / "out" / "stack.exr")
    p.write_text("name: renamed\ndescription: a label only\n" + p.read_text().replace(
        "  path: out/stack.exr", "  path: out/stack.exr\n  overwrite: true"))
    s = job.run_job(load_config(p), progress=False)  # overwrite: recomputed from scratch
    assert len(s.computed) == 2 and _sha(tmp_path / "out" / "stack.exr") == before


def test_a_new_name_or_description_leaves_a_finished_run_up_to_date(tmp_path):
    """The config file changes (its bytes, size and time) but no key that changes an output byte
    does: the finished stack is kept as it is, not recomputed."""
    make_dem(tmp_path / "dem.tif")
    p = write_cfg(tmp_path)
    job.run_job(load_config(p), progress=False)
    before = _sha(tmp_path / "out" / "stack.exr")
    p.write_text("name: renamed\ndescription: a longer label than before\n" + p.read_text())
    s = job.run_job(load_config(p), progress=False)
    assert s.up_to_date and not s.computed and _sha(tmp_path / "out" / "stack.exr") == before
