"""Scenes: which effects a scene calls for, validated against the option registry.

:data:`SceneModel` is a pydantic model generated from :data:`geoillum.config.options.OPTIONS`
(nested like the YAML: ``moon: {parallax: true}``; ``extra="forbid"`` so a misspelt key
fails).  :func:`resolve_scene` turns a preset plus overrides into a frozen :class:`Scene`.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Literal, Optional, Union

import pydantic
from pydantic import ConfigDict, Field, StrictBool

from ..errors import InputError
from .options import OPTIONS, PRESETS, defaults_for

_FORBID = ConfigDict(extra="forbid")


def _field_type(opt):
    if opt.kind == "bool":
        return Optional[StrictBool], Field(default=None, description=opt.doc)
    if opt.kind == "choice":
        return Optional[Literal[opt.choices]], Field(default=None, description=opt.doc)
    if opt.kind == "int":
        return Optional[int], Field(default=None, ge=opt.ge, description=opt.doc)
    if opt.kind == "float":
        return Optional[float], Field(default=None, gt=opt.gt, ge=opt.ge, le=opt.le,
                                      allow_inf_nan=False, description=opt.doc)
    if opt.kind == "albedo":
        num = pydantic.confloat(gt=opt.gt, le=opt.le, allow_inf_nan=False)
        return Optional[Union[num, str]], Field(default=None, description=opt.doc)
    raise AssertionError(opt.kind)


def build_scene_model():
    groups: dict[str, dict] = {}
    top: dict[str, Any] = {}
    for key, opt in OPTIONS.items():
        if "." in key:
            g, name = key.split(".", 1)
            groups.setdefault(g, {})[name] = _field_type(opt)
        else:
            top[key] = _field_type(opt)
    for g, fields in groups.items():
        model = pydantic.create_model(f"{g.capitalize()}Options", __config__=_FORBID, **fields)
        top[g] = (Optional[model], Field(default=None))
    top["preset"] = (Literal[tuple(PRESETS)], Field(default="undeger2009",
                                                     description="named preset the options override"))
    return pydantic.create_model("SceneModel", __config__=_FORBID, **top)


#: pydantic model of a scene mapping (YAML ``scene:`` section, or CLI ``--option`` pairs)
SceneModel = build_scene_model()


@dataclass(frozen=True)
class Scene:
    """A resolved scene: every option has a value.  Index with dotted keys (``Scene.__getitem__("moon.parallax")``); only the scene compiler (:mod:`geoillum.pipeline.stages`) does."""

    preset: str
    values: tuple  # sorted (key, value) pairs, so the Scene is hashable and frozen

    def __getitem__(self, key: str):
        return dict(self.values)[key]

    def as_dict(self) -> dict[str, Any]:
        return dict(self.values)

    def nested(self) -> dict[str, Any]:
        out: dict[str, Any] = {"preset": self.preset}
        for k, v in self.values:
            if "." in k:
                g, n = k.split(".", 1)
                out.setdefault(g, {})[n] = v
            else:
                out[k] = v
        return out

    def to_json(self) -> str:
        return json.dumps(self.nested(), sort_keys=True)


def format_validation_error(exc: pydantic.ValidationError, *, prefix: str = "", lines: dict | None = None) -> list[str]:
    """pydantic errors → one human line each: ``scene.atmosphere.visibility_km (line 14): must be > 0, got -5``."""
    out = []
    for err in exc.errors():
        loc = tuple(str(p) for p in err["loc"] if not str(p).startswith(("function-", "literal[", "constrained")))
        # drop pydantic's union-branch labels (e.g. 'float', 'str')
        loc = tuple(p for p in loc if p not in ("float", "str", "int", "bool", "union"))
        path = ".".join(((prefix,) if prefix else ()) + loc)
        where = ""
        if lines is not None:
            ln = lines.get(tuple(((prefix,) if prefix else ()) + loc))
            if ln is not None:
                where = f" (line {ln})"
        out.append(f"{path}{where}: {_message(err, loc)}")
    return out


def _num(v):
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else repr(v)


def _valid_keys(loc) -> str:
    """The keys allowed where an unknown scene key was found (from the option registry)."""
    group = ".".join(loc[:-1])
    if not group:
        names = sorted({k.split(".")[0] for k in OPTIONS} | {"preset"})
    else:
        names = sorted(k.split(".", 1)[1] for k in OPTIONS if k.startswith(group + "."))
    return ", ".join(names)


def _message(err, loc=()) -> str:
    t = err["type"]
    got = err.get("input")
    ctx = err.get("ctx") or {}
    if t == "extra_forbidden":
        if loc and loc[0] == "scene":
            loc = loc[1:]
        if loc and (len(loc) == 1 or loc[0] in {k.split(".")[0] for k in OPTIONS}):
            return f"unknown key; check the spelling (valid keys here: {_valid_keys(loc)})"
        return "unknown key; check the spelling"
    if t == "literal_error":
        return f"must be one of {ctx.get('expected')}, got {got!r}"
    if t == "greater_than":
        return f"must be > {_num(ctx.get('gt'))}, got {_num(got)}"
    if t == "greater_than_equal":
        return f"must be >= {_num(ctx.get('ge'))}, got {_num(got)}"
    if t == "less_than_equal":
        return f"must be <= {_num(ctx.get('le'))}, got {_num(got)}"
    if t in ("finite_number",):
        return f"must be a finite number, got {got!r}"
    return f"{err['msg'][0].lower()}{err['msg'][1:]}, got {got!r}"


def nest_dotted(pairs: dict[str, Any]) -> dict[str, Any]:
    """{"moon.parallax": True} → {"moon": {"parallax": True}}."""
    out: dict[str, Any] = {}
    for k, v in pairs.items():
        parts = k.split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise InputError(f"option {k!r}: {p!r} is not a group")
        d[parts[-1]] = v
    return out


def parse_option_value(key: str, text: str):
    """Parse a CLI ``KEY=VALUE`` value by the registry's type for ``key``."""
    opt = OPTIONS.get(key)
    if opt is None:
        raise InputError(f"--option: unknown key {key!r}; valid keys: {', '.join(OPTIONS)}")
    t = text.strip()
    if opt.kind == "bool":
        low = t.lower()
        if low in ("true", "yes", "on", "1"):
            return True
        if low in ("false", "no", "off", "0"):
            return False
        raise InputError(f"--option {key}: expected true or false, got {text!r}")
    if opt.kind == "int":
        try:
            return int(t)
        except ValueError:
            raise InputError(f"--option {key}: expected an integer, got {text!r}") from None
    if opt.kind in ("float", "albedo"):
        try:
            return float(t)
        except ValueError:
            if opt.kind == "albedo":
                return t
            raise InputError(f"--option {key}: expected a number, got {text!r}") from None
    return t


def resolve_scene(preset: str = "undeger2009", options: dict[str, Any] | None = None, *,
                  nested: dict[str, Any] | None = None) -> Scene:
    """A preset plus overrides → :class:`Scene`.

    ``options`` uses dotted keys (``{"moon.parallax": True}``); ``nested`` uses the YAML form.
    Raises :class:`InputError` with one line per problem.
    """
    mapping = dict(nested or {})
    if options:
        for k in options:
            if k not in OPTIONS:
                raise InputError(f"unknown option {k!r}; valid keys: {', '.join(OPTIONS)}")
        for g, v in nest_dotted(options).items():
            if isinstance(v, dict) and isinstance(mapping.get(g), dict):
                mapping[g] = {**mapping[g], **v}
            else:
                mapping[g] = v
    mapping.setdefault("preset", preset)
    try:
        model = SceneModel.model_validate(mapping)
    except pydantic.ValidationError as exc:
        raise InputError("; ".join(format_validation_error(exc, prefix="scene"))) from None
    return scene_from_model(model)


def scene_from_model(model) -> Scene:
    """A validated :data:`SceneModel` instance → :class:`Scene` (preset defaults filled in)."""
    values = defaults_for(model.preset)
    data = model.model_dump(exclude_none=True)
    data.pop("preset", None)
    for k, v in data.items():
        if isinstance(v, dict):
            for n, vv in v.items():
                values[f"{k}.{n}"] = vv
        else:
            values[k] = v
    return Scene(preset=model.preset, values=tuple(sorted(values.items())))
