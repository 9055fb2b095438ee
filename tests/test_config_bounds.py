"""Every bounded config value, on both sides of its bound: accepted just inside, refused just outside
(``load_config`` → ConfigError naming the dotted key; ``geoillum validate`` → exit 2, same key).

The list of bounds is not written here: it is read from the live config model
(``ConfigModel``'s JSON Schema, which the scene section takes from the option registry
``geoillum.config.options.OPTIONS``).  A new bounded option therefore gets tested the day it appears; a
bound this file cannot build a config for fails :func:`test_every_bound_has_a_sample` until a
sample value is added below.  "Just" means the next float64 (``math.nextafter``) or the next
integer, so ``gt`` written as ``ge`` (or the reverse) is caught.
"""
from __future__ import annotations

import copy
import json
import math

import pytest

from geoillum.cli import main
from geoillum.config import json_schema, load_config
from geoillum.errors import ConfigError, InputError
from geoillum.config.options import OPTIONS
from geoillum.config.scene import resolve_scene

TIME = "2026-06-21T10:00:00Z"
BASE = {"dem": "builtin:jacksboro", "times": [TIME], "scene": {"preset": "undeger2009"},
        "output": {"path": "out/stack.exr"}}
#: a valid element / value where a bound needs one (dotted key paths; lists by their own key)
SAMPLES = {
    "dem": "builtin:jacksboro",
    "dem.path": "builtin:jacksboro",
    "dem.bbox": [-84.5, -60.0, -84.0, 60.0],
    "times": TIME,
    "output.layers": "total.lux",
    "output.previews.times": TIME,
    "output.summary.thresholds_lux": 0.01,
}
NUMERIC = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")
#: a bound whose inside value another rule refuses: south = 90° or north = −90° cannot have
#: south < north (DemSource._bbox_ok), so there the inside value must be refused for the order
CROSS_FIELD = {("dem.bbox.1", "maximum"): "must be < north", ("dem.bbox.3", "minimum"): "must be < north"}


def _bounds(schema):
    """(steps, keyword, bound, node) for every numeric bound and item count in the schema.

    steps: ("key", name) | ("item",) | ("prefix", k); ``node`` is the schema node that carries it.
    """
    defs = schema.get("$defs", {})
    out = []

    def walk(node, steps, seen):
        if not isinstance(node, dict):
            return
        if "$ref" in node:
            name = node["$ref"].rsplit("/", 1)[-1]
            if name not in seen:
                walk(defs[name], steps, seen | {name})
        for kw in NUMERIC + ("minItems", "maxItems"):
            if kw in node:
                out.append((tuple(steps), kw, node[kw], node))
        for alt in node.get("anyOf", []) + node.get("oneOf", []):
            walk(alt, steps, seen)
        for k, sub in node.get("properties", {}).items():
            walk(sub, steps + [("key", k)], seen)
        if isinstance(node.get("items"), dict):
            walk(node["items"], steps + [("item",)], seen)
        for k, sub in enumerate(node.get("prefixItems", [])):
            walk(sub, steps + [("prefix", k)], seen)

    walk(schema, [], frozenset())
    return out


def _dotted(steps, *, index=True):
    parts = []
    for s in steps:
        if s[0] == "key":
            parts.append(s[1])
        elif index:
            parts.append("0" if s[0] == "item" else str(s[1]))
    return ".".join(parts)


def _values(kw, bound, node):
    """(inside, outside) for one bound: the bound's own neighbourhood."""
    if kw in ("minItems", "maxItems"):
        return (bound, bound - 1) if kw == "minItems" else (bound, bound + 1)
    integer = node.get("type") == "integer"
    up = (lambda b: b + 1) if integer else (lambda b: math.nextafter(b, math.inf))
    down = (lambda b: b - 1) if integer else (lambda b: math.nextafter(b, -math.inf))
    return {"minimum": (bound, down(bound)), "exclusiveMinimum": (up(bound), bound),
            "maximum": (bound, up(bound)), "exclusiveMaximum": (down(bound), bound)}[kw]


def _config(steps, kw, leaf):
    """BASE with the value at ``steps`` set: a number, or (item bounds) a list of ``leaf`` samples."""
    cfg = copy.deepcopy(BASE)
    keys = _dotted(steps, index=False)
    if kw in ("minItems", "maxItems"):
        sample = SAMPLES[keys]
        leaf = (sample * 2)[:leaf] if isinstance(sample, list) else [sample] * leaf
    node, path = cfg, []
    for i, s in enumerate(steps):
        last = i == len(steps) - 1
        if s[0] == "key":
            path.append(s[1])
            cur = node.get(s[1]) if isinstance(node, dict) else None
            if last:
                node[s[1]] = leaf
            elif steps[i + 1][0] == "key":
                if not isinstance(cur, dict):  # e.g. dem: PATH -> dem: {path: PATH, ...}
                    cur = {}
                    if ".".join(path) == "dem":
                        cur["path"] = SAMPLES["dem.path"]
                    node[s[1]] = cur
                node = cur
            else:  # a list comes next: start from the sample
                sample = SAMPLES[".".join(path)]
                node[s[1]] = list(sample) if isinstance(sample, list) else [sample]
                node = node[s[1]]
        else:
            k = 0 if s[0] == "item" else s[1]
            if last:
                node[k] = leaf
            else:
                node = node[k]
    return cfg


CASES = _bounds(json_schema())
IDS = [f"{_dotted(st)}:{kw}" for st, kw, _, _ in CASES]


def test_every_bound_has_a_sample():
    """Nothing bounded is skipped: each bound found in the model can be built into a config."""
    assert len(CASES) >= 15, IDS  # the model has at least these today (see the schema snapshot)
    for steps, kw, bound, node in CASES:
        for v in _values(kw, bound, node):
            try:
                _config(steps, kw, v)
            except KeyError as exc:
                pytest.fail(f"{_dotted(steps)} ({kw} {bound}): add a sample value for {exc} to SAMPLES")


def test_registry_bounds_reach_the_config_model():
    """Each bound declared in geoillum.config.options.OPTIONS is enforced under ``scene`` in the config."""
    found = {(_dotted(st), kw) for st, kw, _, _ in CASES}
    want = {"gt": "exclusiveMinimum", "ge": "minimum", "le": "maximum"}
    for key, opt in OPTIONS.items():
        for attr, kw in want.items():
            if getattr(opt, attr) is not None:
                assert (f"scene.{key}", kw) in found, (key, attr)
    # and those are the ones the task names: none may go missing silently
    for key in ("scene.terrain.max_distance_km", "scene.terrain.sectors", "scene.atmosphere.visibility_km",
                "scene.surface.albedo", "scene.directions_grid_step", "output.summary.thresholds_lux.0",
                "output.previews.vertical_exaggeration", "output.tiles.side_cells"):
        assert key in {k for k, _ in found}, key


#: values that must stay refused whatever the model says (so a bound loosened in the model, e.g.
#: gt=0 turned into ge=0, is caught): MODEL-NOTES Eq. 19 (a visibility that is not a positive
#: number), K_norm in (0, 1] (README / configs/README.md), issue 13 (a search distance of 0, a
#: negative threshold), quantities that are positive by meaning (exaggeration), and today's
#: limits of the registry / TILE_MIN_CELLS (K ≥ 4, grid step ≥ 2, tiles ≥ 16 cells): loosening
#: one of those is a decision, to be made here too
DOCUMENTED_REFUSALS = {
    "scene.terrain.max_distance_km": [0, -1.0],
    "scene.terrain.sectors": [0, 1, 3],
    "scene.atmosphere.visibility_km": [0, -5.0],
    "scene.surface.albedo": [0, -0.1, 1.0000000000000002],
    "scene.directions_grid_step": [0, 1],
    "output.summary.thresholds_lux.0": [0, -0.001],
    "output.previews.vertical_exaggeration": [0, -2.0],
    "output.tiles.side_cells": [0, 1, 15],
    "dem.bbox.1": [-90.0000001], "dem.bbox.3": [90.0000001], "dem.bbox.0": [-180.5], "dem.bbox.2": [360.5],
}


@pytest.mark.parametrize("key", sorted(DOCUMENTED_REFUSALS))
def test_documented_refusals(tmp_path, capsys, key):
    steps = next(st for st, kw, _, _ in CASES if _dotted(st) == key)
    for value in DOCUMENTED_REFUSALS[key]:
        with pytest.raises(ConfigError) as info:
            load_config(_write(tmp_path, _config(steps, "value", value)))
        assert len(info.value.problems) == 1 and info.value.problems[0].startswith(f"{key} (line "), \
            (value, info.value.problems)
    assert main(["validate", str(tmp_path / "run.yaml")]) == 2
    assert f"  - {key} (line " in capsys.readouterr().err


def _write(tmp_path, cfg):
    p = tmp_path / "run.yaml"
    p.write_text(json.dumps(cfg), encoding="utf-8")  # JSON is YAML; floats keep all 17 digits
    return p


@pytest.mark.parametrize("steps, kw, bound, node", CASES, ids=IDS)
def test_bound_inside_accepted_outside_refused(tmp_path, capsys, steps, kw, bound, node):
    inside, outside = _values(kw, bound, node)
    key = _dotted(steps)
    ok = _write(tmp_path, _config(steps, kw, inside))
    if (key, kw) in CROSS_FIELD:
        with pytest.raises(ConfigError) as info:
            load_config(ok)
        assert CROSS_FIELD[key, kw] in " ".join(info.value.problems) and "must be >=" not in \
            " ".join(info.value.problems) and "must be <=" not in " ".join(info.value.problems)
    else:
        load_config(ok)  # accepted
        assert main(["validate", str(ok)]) == 0, capsys.readouterr().err
    capsys.readouterr()

    bad = _write(tmp_path, _config(steps, kw, outside))
    with pytest.raises(ConfigError) as info:
        load_config(bad)
    probs = info.value.problems
    # the key itself, or one of its items (a list one short: "dem.bbox.3: field required")
    assert len(probs) == 1 and probs[0].startswith((f"{key} (line ", f"{key}.")), (outside, probs)
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "geoillum validate: error:" in err and probs[0] in err, err


@pytest.mark.parametrize("key", [k for k, o in OPTIONS.items() if (o.gt, o.ge, o.le) != (None, None, None)])
def test_scene_option_bounds_through_resolve_scene(key):
    """The same bounds where ``geoillum point --option`` and the API resolve a scene."""
    opt = OPTIONS[key]
    cases = []
    if opt.gt is not None:
        cases.append((math.nextafter(opt.gt, math.inf), opt.gt))
    if opt.ge is not None:
        cases.append((opt.ge, opt.ge - 1) if opt.kind == "int" else (opt.ge, math.nextafter(opt.ge, -math.inf)))
    if opt.le is not None:
        cases.append((opt.le, math.nextafter(opt.le, math.inf)))
    for inside, outside in cases:
        assert resolve_scene("undeger2009", {key: inside})[key] == inside
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            resolve_scene("undeger2009", {key: outside})
