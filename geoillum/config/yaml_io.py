"""Config YAML: parsing with line numbers, duplicate keys, and problems formatted with their line.

:func:`parse_yaml` reads YAML text into ``(data, line map, duplicate-key problems)``; the
:class:`LineMap` maps a dotted key path to its YAML line (the nearest enclosing key for a
missing one); :func:`format_problems` turns pydantic errors and file problems into
``dotted.key (line N): message`` lines for :class:`~geoillum.errors.ConfigError`.
"""
from __future__ import annotations

import re
import types
import typing
from typing import Any

import pydantic
import yaml

from .times import PROBLEM_TYPE, UNION_TAGS
from ..errors import ConfigError
from .scene import format_validation_error

__all__ = ["parse_yaml"]

_PYDANTIC_LABELS = ("float", "str", "int", "bool", "union")


class _Loader(yaml.SafeLoader):
    """Safe YAML without implicit timestamps (times stay the strings the user wrote) and
    with YAML 1.2 exponent floats (``1e-3``)."""


_Loader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in rs if tag != "tag:yaml.org,2002:timestamp"]
    for ch, rs in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
                              list("-+0123456789."))


class LineMap(dict):
    """``{(key, path): line}``; ``get`` falls back to the nearest enclosing key (missing keys)."""

    def get(self, key, default=None):
        key = tuple(key)
        while key:
            if key in self:
                return self[key]
            key = key[:-1]
        return default


def _walk(node, path: tuple, lines: dict, problems: list, depth: int = 0) -> None:
    if depth > 64:
        return
    if isinstance(node, yaml.MappingNode):
        first: dict = {}
        for knode, vnode in node.value:
            key = str(knode.value) if isinstance(knode, yaml.ScalarNode) else "?"
            p = path + (key,)
            ln = knode.start_mark.line + 1
            if key in first and key != "<<":
                problems.append((ln, f"{'.'.join(p)} (line {ln}): duplicate key; the first is on line {first[key]}"))
            first.setdefault(key, ln)
            lines[p] = ln
            _walk(vnode, p, lines, problems, depth + 1)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            p = path + (str(i),)
            lines.setdefault(p, item.start_mark.line + 1)
            _walk(item, p, lines, problems, depth + 1)


def parse_yaml(text: str, *, source: str = "<config>") -> tuple[Any, LineMap, list[tuple[int, str]]]:
    """YAML text → (data, line map, duplicate-key problems).  Raises :class:`ConfigError` on bad YAML."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        lines, problems = LineMap(), []
        if node is not None:
            _walk(node, (), lines, problems)
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        what = " ".join(str(s) for s in (exc.context, exc.problem) if s)
        raise ConfigError(f"{source}: not valid YAML", problems=[f"{where}: {what}"]) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML", problems=[str(exc)]) from None
    finally:
        loader.dispose()
    return data, lines, problems


class _Errors:
    """Duck-typed stand-in for a ValidationError, for :func:`format_validation_error`."""

    def __init__(self, errors):
        self._errors = errors

    def errors(self):
        return self._errors


def _clean_loc(err) -> tuple[str, ...]:
    loc: list[str] = []
    for part in (str(p) for p in err["loc"]):
        if part in UNION_TAGS or part in _PYDANTIC_LABELS or part.startswith(("function-", "literal[", "constrained")):
            continue
        loc.append(part)
    for part in (err.get("ctx") or {}).get("sub", ()) if err["type"] == PROBLEM_TYPE else ():
        loc.append(str(part))
    return tuple(loc)


def format_problems(exc: pydantic.ValidationError | None, extra: list[tuple[tuple, str]],
                     lines: LineMap) -> list[tuple[int | None, str]]:
    out, seen = [], set()
    for err in exc.errors() if exc is not None else ():
        loc = _clean_loc(err)
        if loc in seen:  # the other branch of a union (e.g. number-or-path) says the same thing
            continue
        seen.add(loc)
        ln = lines.get(loc)
        keys = _known_keys(err["loc"]) if err["type"] == "extra_forbidden" and loc[:1] != ("scene",) else None
        if err["type"] == PROBLEM_TYPE or keys:
            where = f" (line {ln})" if ln is not None else ""
            msg = err["msg"] if not keys else f"unknown key; check the spelling (valid keys here: {', '.join(keys)})"
            out.append((ln, f"{'.'.join(loc) or '(top level)'}{where}: {msg}"))
        else:
            out.extend((ln, s) for s in format_validation_error(_Errors([dict(err, loc=loc)]), lines=lines))
    for loc, msg in extra:
        ln = lines.get(loc)
        out.append((ln, f"{'.'.join(loc)}{' (line %d)' % ln if ln is not None else ''}: {msg}"))
    return out


def _members(ann) -> list[tuple[str | None, Any]]:
    """(union tag or None, type) of each member of a field's annotation, ``Annotated`` unwrapped."""
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(ann)
        tag = next((m.tag for m in meta if isinstance(m, pydantic.Tag)), None)
        return [(tag or t, a) for t, a in _members(base)]
    if origin in (typing.Union, types.UnionType):
        return [m for arg in typing.get_args(ann) for m in _members(arg)]
    return [(None, ann)]


def _is_model(a) -> bool:
    return isinstance(a, type) and issubclass(a, pydantic.BaseModel)


def _known_keys(raw_loc) -> list[str] | None:
    """The keys of the config model where an unknown key was found (its pydantic ``loc``), or
    None when that place is not one model (a union of two)."""
    from .models import ConfigModel

    cands = [(None, ConfigModel)]
    for part in (str(p) for p in raw_loc[:-1]):
        if part in UNION_TAGS:
            cands = [(t, a) for t, a in cands if t == part]
        elif part.isdigit():
            cands = [m for _, a in cands if typing.get_origin(a) is list for m in _members(typing.get_args(a)[0])]
        elif part in _PYDANTIC_LABELS or part.startswith(("function-", "literal[", "constrained")):
            continue
        else:
            cands = [m for _, a in cands if _is_model(a) and part in a.model_fields
                     for m in _members(a.model_fields[part].annotation)]
    models = [a for _, a in cands if _is_model(a)]
    return list(models[0].model_fields) if len(models) == 1 else None
