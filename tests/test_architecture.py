"""The house rules of CONTRIBUTING.md that code can check, read from the source with ``ast``:

* no import cycle between geoillum's modules, counting the imports inside functions too (an
  import moved into a function only hides a cycle);
* what modules share is a named API: no module imports another module's ``_private`` name;
* the physics (``astro/``, ``light/``, the terrain kernels) imports no I/O, CLI or job code;
* only the scene compiler (``pipeline/stages.py`` and the stage builders of
  ``pipeline/effects.py``) reads a scene's options (``scene["…"]``);
* no module over ~400 lines of code (its docstring not counted) except the numba kernels, no
  function over ~80 lines outside them.
"""
from __future__ import annotations

import ast
import pathlib
import re

import pytest

PKG = pathlib.Path(__file__).resolve().parents[1] / "geoillum"
KERNEL_MODULES = {"terrain/_sweep.py", "terrain/_hull.py", "terrain/_nearfield.py"}  #: numba kernels
PHYSICS = ("astro/", "light/", "terrain/normals.py", "terrain/geometry.py", "terrain/horizons.py",
           "terrain/shadows.py", "terrain/_sweep.py", "terrain/_hull.py", "terrain/_nearfield.py")
NOT_PHYSICS = ("geoillum.io", "geoillum.cli", "geoillum.pipeline", "geoillum.distributed", "geoillum.config",
               "rasterio", "OpenImageIO", "OpenEXR", "pyvista", "yaml")
SCENE_READERS = {"pipeline/stages.py", "pipeline/effects.py"}
MAX_MODULE_LINES = 420  #: a module's lines, its docstring (the equations, the references) not counted
MAX_FUNCTION_LINES = 85  #: a function's lines, its docstring included


def _modules():
    out = {}
    for p in PKG.rglob("*.py"):
        rel = p.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return out


MODULES = _modules()


def _imports(mod, is_pkg, tree):
    """(imported module, imported name or None) for every import statement anywhere in ``tree``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                yield (sub, None) if sub in MODULES else (target, a.name)


def _graph():
    graph, private = {}, []
    for mod, (path, is_pkg) in MODULES.items():
        tree = ast.parse(path.read_text())
        deps = set()
        for target, name in _imports(mod, is_pkg, tree):
            if target in MODULES and target != mod:
                deps.add(target)
                if name and name.startswith("_") and not name.startswith("__"):
                    private.append(f"{mod} imports {target}.{name}")
        graph[mod] = deps
    return graph, private


def _cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles_even_through_function_level_imports():
    graph, _ = _graph()
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_module_imports_another_module_s_private_names():
    _, private = _graph()
    assert private == []


@pytest.mark.parametrize("rel", sorted(str(p.relative_to(PKG)) for p in PKG.rglob("*.py")
                                       if str(p.relative_to(PKG)).startswith(PHYSICS)))
def test_physics_imports_no_io(rel):
    mod = "geoillum." + rel[:-3].replace("/", ".").removesuffix(".__init__")
    path, is_pkg = MODULES[mod]
    bad = sorted({t for t, _ in _imports(mod, is_pkg, ast.parse(path.read_text()))
                  if t.startswith(NOT_PHYSICS)})
    assert bad == [], f"{rel} imports {bad}"


def test_only_the_scene_compiler_reads_scene_options():
    readers = []
    for p in PKG.rglob("*.py"):
        rel = str(p.relative_to(PKG))
        for node in ast.walk(ast.parse(p.read_text())):
            if (isinstance(node, ast.Subscript) and isinstance(node.value, (ast.Name, ast.Attribute))
                    and (getattr(node.value, "id", None) or getattr(node.value, "attr", None)) == "scene"
                    and isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str)):
                readers.append(rel)
    assert readers and set(readers) <= SCENE_READERS, sorted(set(readers) - SCENE_READERS)


def test_modules_and_functions_stay_small():
    too_long, long_functions = [], []
    for p in PKG.rglob("*.py"):
        rel = str(p.relative_to(PKG))
        if rel in KERNEL_MODULES:
            continue
        text = p.read_text()
        tree = ast.parse(text)
        first = tree.body[0] if tree.body else None
        doc = (first.end_lineno - first.lineno + 1 if isinstance(first, ast.Expr)
               and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str) else 0)
        if len(text.splitlines()) - doc > MAX_MODULE_LINES:
            too_long.append(f"{rel}: {len(text.splitlines()) - doc} lines")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                jitted = any(re.search(r"jit", ast.unparse(d)) for d in node.decorator_list)
                if not jitted and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES:
                    long_functions.append(f"{rel}:{node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert too_long == [] and long_functions == [], (too_long, long_functions)
