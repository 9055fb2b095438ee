#!/usr/bin/env python3
"""Mutation testing of geoillum's computing and deciding code with mutmut 3 (``make mutants``).

mutmut plants one small bug at a time (a flipped operator, a changed constant, a dropped
argument...) in a copy of the code and runs the tests that reach the mutated function; a
mutant that no test notices *survives*.  This driver runs mutmut once per **module group**
(``GROUPS`` below), each in its own work folder ``mutants/<group>/`` with its own
``pyproject.toml`` (the project's, with ``[tool.mutmut]`` extended by the group's modules and
test files), so that

* the one pass over the tests that mutmut makes to learn which test reaches which function
  (its "stats" run) covers only the group's test files, not the whole suite, and
* a mutant runs only those of the group's tests that reach its function (mutmut's own
  per-function selection), fastest first, stopping at the first failure.

It prints the mutation score per module, killed / (mutants - equivalent), lists the survivors,
writes their ``mutmut show`` diffs to ``mutants/survivors.diff`` and rewrites
``docs/mutation.md`` (score table, the run's date, wall time and command, survivors by
module).  The section "Equivalent mutants" of ``docs/mutation.md`` is kept as written: each
line there names a mutant judged equivalent (it cannot change any result) and says why; the
driver reads that list and takes those mutants out of the score, so that list is the one
place where a mutant is declared equivalent.

Usage (from the repository root; ``make mutants [MODULES=...]`` installs the ``mutants``
extra first)::

    .venv/bin/python tools/mutants.py                  # every group, in sequence
    .venv/bin/python tools/mutants.py --only plan      # one group, or one module of a group
    .venv/bin/python tools/mutants.py --only atmosphere,surface --fresh
    .venv/bin/python tools/mutants.py --report         # re-render docs/mutation.md (e.g. after
                                                       # editing the equivalent list)
    .venv/bin/python tools/mutants.py --list           # the groups, modules and test files

A group's folder keeps mutmut's results: a second run tests again only the mutants that were
not killed (after a new test, the survivors), then whatever mutmut has not checked (mutants
of edited functions); ``--resume`` tests only the never-checked ones (a run cut short);
``--fresh`` starts over.  mutmut itself forgets all of a group's results when the group's test
selection changes (a listed test file appears, or a test failing without mutants is left out).

After a run, mutmut's own commands work inside a group's folder, e.g.
``cd mutants/plan && ../../.venv/bin/mutmut show geoillum.pipeline.plan.x_make_plan__mutmut_7``
(or ``browse``, or ``run NAME`` to retest one mutant after adding a test).
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import difflib
import io
import json
import os
import pathlib
import platform
import re
import shutil
import signal
import subprocess
import sys
import time
import tokenize
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]
WORK = ROOT / "mutants"  # mutmut's work folders (git-ignored)
DOC = ROOT / "docs" / "mutation.md"
DIFFS = WORK / "survivors.diff"
PY = sys.executable

#: root entries a group's folder links to: the package, and what the tests read beside it
LINKED = ["geoillum", "tests", "configs", "docs", "bench", "README.md", "CONTRIBUTING.md"]
#: copied into mutmut's tree besides ``tests/`` and ``pyproject.toml`` (which mutmut copies itself)
ALSO_COPY = ["configs", "docs", "bench", "README.md", "CONTRIBUTING.md"]

#: mutmut forks one child per mutant from the process that ran the tests once (its stats run).
#: Two thread pools the tests start do not survive a fork: numba's default OpenMP layer (GNU
#: libgomp aborts the child: "fork() called from a process already using GNU OpenMP") and
#: OpenEXR's global pool behind OpenImageIO (the child's first EXR write waits forever).  numba's
#: workqueue layer is fork-safe, and exr_threads=-1 has OpenEXR work in the calling thread; neither
#: changes a result.
FORK_SAFE = {"NUMBA_THREADING_LAYER": "workqueue", "OPENIMAGEIO_OPTIONS": "exr_threads=-1",
             # tests/conftest.py: hypothesis does not shrink a failing example (same verdict)
             "GEOILLUM_MUTANTS": "1"}

# Test files per topic.  A group lists the files that test its modules; a listed file that does
# not exist (yet) is left out.  Every tests/test_*.py must be in some group or in NOT_RUN: the
# driver warns about one that is in neither, so a new test file is not forgotten.
T_TIME = ["tests/test_timescale.py", "tests/test_corrections.py", "tests/test_ephemeris_de421.py"]
T_LIGHT = ["tests/test_photometry_paper.py", "tests/test_validated_models.py", "tests/test_usno_functions.py", "tests/test_light_rules.py",
           "tests/test_chain_wiring.py",
           "tests/test_corrections.py",
           "tests/test_point_hard_cases.py", "tests/test_apparent_altitude.py", "tests/test_continuity.py"]
T_RASTER = ["tests/test_hard_cases.py", "tests/test_precision.py", "tests/test_independent_cells.py"]
ROTATION = "tests/test_hard_cases.py::test_rotation_invariance"  #: normals and sector shadows, rotated
T_JOB = ["tests/test_job.py", "tests/test_resume_parts.py", "tests/test_negligible_channels.py", "tests/test_part_headers.py"]
#: never run for mutants: dask clusters (minutes each; the work runs in subprocesses mutmut does
#: not see), subprocesses and signals, a tmpfs, pyvista, and the CLI / config-validation tests
#: (they reach the scoped code only through paths the listed files test directly)
NOT_RUN = ["tests/test_distributed.py", "tests/test_distributed_tiles.py", "tests/test_signals.py",
           "tests/test_disk_full.py", "tests/test_preview.py", "tests/test_bad_input_corpus.py",
           "tests/test_user_mistakes.py", "tests/test_point_cli.py", "tests/test_terrain_cli.py",
           "tests/test_file_safety.py", "tests/test_readme.py", "tests/test_config_bounds.py",
           "tests/test_architecture.py",  # (the architecture test reads the source, it runs no code)
           "tests/test_almanac.py", "tests/test_terrain_almanac.py",  # (the almanac is not a scoped module)
           "tests/test_examples.py", "tests/test_presets.py",  # (scripts in subprocesses; the CLI listing)
           "tests/test_night_events.py", "tests/test_night_windows.py",  # (events, windows: not scoped modules)
           "tests/test_gdal_exports.py", "tests/test_honest_previews.py"]  # (gdalinfo; pyvista)

#: the raster property tests of test_hard_cases (random DEMs x scenes, 10-40 s each): kept where
#: the raster pipeline is what is mutated (surface, terrain); the light models are reached by
#: the point tests, the plan by its own decision and soundness tests, and the engine by
#: test_independent_cells (every cell against the paper evaluated independently) and
#: test_engine_rules, at a fraction of the cost per surviving mutant
RASTER_PROPERTIES = [f"tests/test_hard_cases.py::{t}" for t in
                     ("test_random_small_dems", "test_rotation_invariance", "test_split_tile_mosaic_equals_whole")]
#: the ray-march comparison on real DEMs at the Sun's 2° and 5° (15-35 s each, two minutes in
#: all), which every survivor reaching it would pay; the 10° cases stay
RAY_MARCH_LOW_SUN = [f"tests/test_shadows.py::test_sweep_matches_ray_march_real_dem[{alt}-{dem}]"
                     for alt in ("2.0", "5.0") for dem in ("N46E008.tif", "S33W071.tif")]

#: job.py: only its header / resume / fingerprint / planning helpers (the rest is I/O wiring)
JOB_FUNCTIONS = {"geoillum/pipeline/job.py": ["durations_h", "plan_run"],
                 "geoillum/pipeline/parts.py": ["fingerprint", "stack_up_to_date", "complete_channels", "part_attrs",
                                                "written_layers"],
                 "geoillum/pipeline/prepare.py": ["coarse_grid", "_arc_deg"]}


@dataclasses.dataclass(frozen=True)
class Group:
    modules: tuple[str, ...]  #: files mutated (paths from the repository root)
    tests: tuple[str, ...]  #: the group's test files
    functions: dict | None = None  #: {module path: [function names]} restricting a module
    deselect: tuple[str, ...] = ()  #: test ids left out of the group's tests
    exclude: tuple[str, ...] = ()  #: functions not mutated (``Class.method`` for a method)
    #: mutmut's ``process_isolation`` for the group: None keeps mutmut's ``fork`` (workers forked
    #: from the process that ran the tests); ``forkserver`` for tests that are not fork-safe
    isolation: str | None = None

    @property
    def selection(self) -> list[str]:
        """pytest arguments selecting the group's tests (the files that exist)."""
        files = [t for t in self.tests if (ROOT / t.split("::")[0]).exists()]
        return files + [a for t in self.deselect for a in ("--deselect", t)]


def _g(modules, tests, functions=None, deselect=(), exclude=(), isolation=None) -> Group:
    return Group(tuple(modules), tuple(dict.fromkeys(tests)), functions, tuple(deselect), tuple(exclude), isolation)


#: text for people, not results: the dry-run plan description and the stage-timing table
PRESENTATION = ("TimestepPlan.describe", "RunPlan.describe", "Stages.table")


GROUPS: dict[str, Group] = {
    "timescale": _g(["geoillum/astro/timescale.py"], T_TIME + ["tests/test_time_parsing.py", "tests/test_config.py"]),
    "ephemeris": _g(["geoillum/astro/sun.py", "geoillum/astro/moon.py", "geoillum/astro/coordinates.py", "geoillum/astro/ephemeris.py"],
                    T_TIME + ["tests/test_point_hard_cases.py", "tests/test_precision.py",
                              "tests/test_bright_limb.py", "tests/test_apparent_altitude.py",
                              "tests/test_topocentric.py", "tests/test_validated_dates_warning.py",
                              "tests/test_paper_series.py"]),
    "light": _g(["geoillum/light/sources.py", "geoillum/light/moonmag.py", "geoillum/light/usno.py", "geoillum/light/nightsky.py",
                 "geoillum/light/atmosphere.py"], T_LIGHT + T_RASTER, deselect=RASTER_PROPERTIES),
    # the compiled scene: every stage's decision (the plan's tests), block (the engine's), point
    # (the light tests) and registration (the walk-through's toy stage)
    "stages": _g(["geoillum/pipeline/stages.py", "geoillum/pipeline/effects.py"],
                 T_LIGHT + T_RASTER + T_JOB + ["tests/test_plan_decisions.py", "tests/test_plan_soundness.py",
                                               "tests/test_continuity.py", "tests/test_apparent_altitude.py",
                                               "tests/test_luminance_albedo.py", "tests/test_engine_rules.py",
                                               "tests/test_engine_edges.py", "tests/test_add_an_effect.py",
                                               "tests/test_stage_rules.py"],
                 deselect=RASTER_PROPERTIES),
    "surface": _g(["geoillum/light/surface.py"], ["tests/test_photometry_paper.py", "tests/test_luminance_albedo.py"]
                  + T_RASTER),
    "plan": _g(["geoillum/pipeline/plan.py"], T_RASTER + T_JOB + ["tests/test_plan_decisions.py", "tests/test_plan_soundness.py",
                                                         "tests/test_continuity.py", "tests/test_apparent_altitude.py"],
               deselect=RASTER_PROPERTIES, exclude=PRESENTATION),
    "engine": _g(["geoillum/pipeline/engine.py"], T_RASTER + T_JOB + ["tests/test_luminance_albedo.py", "tests/test_engine_rules.py",
                                                           "tests/test_engine_edges.py"],
                 deselect=RASTER_PROPERTIES, exclude=PRESENTATION),
    "job": _g(list(JOB_FUNCTIONS), T_JOB + ["tests/test_fingerprint.py", "tests/test_coarse_grid.py", "tests/test_accuracy.py"],
              JOB_FUNCTIONS),
    # terrain/ in three groups, so that each module's survivors run only its own direct tests
    # (cell_geometry is reached by the ray-march tests too, a minute or two per survivor)
    "geometry": _g(["geoillum/terrain/geometry.py"],
                   ["tests/test_terrain_geometry.py", "tests/test_geometry_rules.py", "tests/test_geometry_edges.py",
                    "tests/test_terrain_readers.py", "tests/test_synthetic_terrain.py",
                    "tests/test_terrain_normals.py"]),
    "normals": _g(["geoillum/terrain/normals.py"],
                  ["tests/test_terrain_normals.py", "tests/test_normals_rules.py", "tests/test_normals_edges.py",
                   "tests/test_synthetic_terrain.py", ROTATION]),
    "shadows": _g(["geoillum/terrain/horizons.py", "geoillum/terrain/shadows.py"],
                  ["tests/test_horizons.py", "tests/test_shadows.py", "tests/test_shadows_rules.py",
                   "tests/test_shadows_edges.py", "tests/test_synthetic_terrain.py", ROTATION],
                  deselect=RAY_MARCH_LOW_SUN),
    # forkserver: the NetCDF tests leave HDF5 (netCDF4) open in the process that ran them, and a
    # worker forked from it could hang in HDF5's locks when a mutant failed a NetCDF test (21
    # "timeouts" with fork); the fork server forks every worker from a process that only collected
    "georef": _g(["geoillum/io/georef.py"], ["tests/test_georef_rules.py", "tests/test_io_exr.py", "tests/test_io_gis.py",
                                             "tests/test_resume_parts.py"], isolation="forkserver"),
}


#: names for several groups at once (``--only terrain``)
ALIASES = {"terrain": ["geometry", "normals", "shadows"],
           "physics": ["timescale", "ephemeris", "light", "surface"]}


def unassigned_tests() -> list[str]:
    """tests/test_*.py in no group and not in NOT_RUN."""
    known = set(NOT_RUN) | {t.split("::")[0] for g in GROUPS.values() for t in g.tests}
    return sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").glob("test_*.py")
                  if p.relative_to(ROOT).as_posix() not in known)


#: mutmut's verdicts counted as killed: a test failed.  A mutant that ran past its time limit
#: ("timeout"; mutmut calls a child killed by the hard CPU limit, SIGKILL one second after
#: SIGXCPU, a "segfault") is **not** counted as killed: in the georef group such children were
#: seen to hang in the forked test process (NetCDF/HDF5 I/O after mutmut's fork) on mutants that
#: every test passes when run directly (``from_dataset``'s ``or`` → ``and``, 2026-12-18).  So a
#: timeout counts as not killed, is listed, and is tested again on the next run; every other
#: verdict (survived, no tests, suspicious...) counts as not killed too.
KILLED = {"killed", "caught by type check"}
SLOW = {"timeout", "segfault"}


# ------------------------------------------------------------------------------ names
def module_of(path: str) -> str:
    return path.removesuffix(".py").replace("/", ".")


def split_name(mutant: str) -> tuple[str, str]:
    """``geoillum.pipeline.plan.x_make_plan__mutmut_7`` -> (``geoillum.pipeline.plan``, ``make_plan``); a method
    ``geoillum.io.georef.xǁGeorefǁwindow__mutmut_2`` -> (``geoillum.io.georef``, ``Georef.window``)."""
    head = mutant.rsplit("__mutmut_", 1)[0]
    m = re.match(r"^(.*?)\.x(?:_|ǁ)(.*)$", head)
    if not m:
        return head, "?"
    return m.group(1), m.group(2).replace("ǁ", ".")


def _by_function(names) -> list[str]:
    return sorted(names, key=lambda k: (split_name(k)[1], int(k.rsplit("_", 1)[1])))


def functions_of(path: str) -> list[str]:
    """The module's functions and methods (``Class.method``), as mutmut names them."""
    return list(function_sources((ROOT / path).read_text()))


def function_sources(text: str) -> dict[str, str]:
    """{function or ``Class.method``: its source} of a module's text (as :func:`functions_of` names them)."""
    import ast

    tree, out = ast.parse(text), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = ast.get_source_segment(text, node)
        elif isinstance(node, ast.ClassDef):
            for n in node.body:
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out[f"{node.name}.{n.name}"] = ast.get_source_segment(text, n)
    return out


def changed_functions(path: str, since: str) -> set[str]:
    """Functions of ``path`` whose source differs between commit ``since`` and the working tree."""
    old = function_sources(_git("show", f"{since}:{path}"))  # "" if not in that commit: every function is new
    new = function_sources((ROOT / path).read_text())
    return {f for f, src in new.items() if old.get(f) != src}


def patterns(group: Group, modules: list[str]) -> list[str]:
    """``mutmut run`` name patterns for the scoped functions of ``modules``."""
    out = []
    for path in modules:
        mod = module_of(path)
        funcs = (group.functions or {}).get(path)
        if funcs is None and group.exclude:
            funcs = [f for f in functions_of(path) if f not in group.exclude]
        if funcs is None:
            out += [f"{mod}.x_*", f"{mod}.xǁ*"]
        else:
            out += [f"{mod}.x{'ǁ' + f.replace('.', 'ǁ') if '.' in f else '_' + f}__mutmut_*" for f in funcs]
    return out


def in_scope(group: Group, path: str, mutant: str) -> bool:
    mod, func = split_name(mutant)
    funcs = (group.functions or {}).get(path)
    return mod == module_of(path) and (funcs is None or func in funcs) and func not in group.exclude


# ------------------------------------------------------------------------------ a group's folder
def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    return "[" + ", ".join(_toml(x) for x in v) + "]"


def _without_table(text: str, header: str) -> str:
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        if line.strip().startswith("["):
            skip = line.strip() == header
        if not skip:
            out.append(line)
    return "".join(out)


def group_pyproject(group: Group) -> str:
    """The project's pyproject.toml with ``[tool.mutmut]`` extended for one group."""
    text = (ROOT / "pyproject.toml").read_text()
    conf = dict(tomllib.loads(text).get("tool", {}).get("mutmut", {}))
    conf["only_mutate"] = list(group.modules)
    conf["pytest_add_cli_args_test_selection"] = group.selection
    conf["also_copy"] = list(conf.get("also_copy", [])) + ALSO_COPY
    if group.isolation:
        conf["process_isolation"] = group.isolation
    body = "".join(f"{k} = {_toml(v)}\n" for k, v in conf.items())
    return (_without_table(text, "[tool.mutmut]").rstrip()
            + "\n\n# written by tools/mutants.py for this group\n[tool.mutmut]\n" + body)


def prepare(name: str, group: Group, fresh: bool) -> pathlib.Path:
    work = WORK / name
    if fresh and work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    for entry in LINKED:
        link, target = work / entry, ROOT / entry
        if target.exists() and not link.is_symlink():
            link.symlink_to(os.path.relpath(target, work))
    # the tests look for ../shared beside the repository (ROOT.parent / "shared"); mutmut runs
    # them from mutants/<group>/mutants/, whose parent is this folder
    shared = ROOT.parent / "shared"
    if shared.is_dir() and not (work / "shared").is_symlink():
        (work / "shared").symlink_to(shared.resolve())
    (work / "pyproject.toml").write_text(group_pyproject(group))
    sync_sources(work, group)
    return work


def sync_sources(work: pathlib.Path, group: Group) -> None:
    """Bring mutmut's copy of the package up to date with the working tree.

    mutmut regenerates a mutated file when its source is newer, but copies every other file only
    once (it skips a target that exists), so a second run would test the mutants against the
    unmutated modules as they were at the first run.  Copy those again when they changed, and
    drop copies of files that are gone.
    """
    src, dst = ROOT / "geoillum", work / "mutants" / "geoillum"
    if not dst.is_dir():
        return  # the first run: mutmut copies everything
    mutated = {ROOT / m for m in group.modules}
    for f in src.rglob("*"):
        if "__pycache__" in f.parts or not f.is_file() or f in mutated:
            continue
        g = dst / f.relative_to(src)
        s = f.stat()
        if not g.exists() or (g.stat().st_size, g.stat().st_mtime_ns) != (s.st_size, s.st_mtime_ns):
            g.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, g)
    for g in dst.rglob("*.py"):
        if "__pycache__" not in g.parts and not (src / g.relative_to(dst)).exists():
            g.unlink()
    for m in mutated:  # a mutated file left empty by a run killed while generating: make it again
        g = dst / m.relative_to(src)
        if g.exists() and g.stat().st_size == 0 and m.stat().st_size > 0:
            g.unlink()


# ------------------------------------------------------------------------------ running mutmut
def mutmut(work: pathlib.Path, *args, log=None) -> tuple[int, str]:
    """Run mutmut in a group's folder: (exit code, output); with ``log``, the output is appended there."""
    env = dict(os.environ)
    env.pop("MUTANT_UNDER_TEST", None)
    env.update(FORK_SAFE)
    env["PYTEST_DEBUG_TEMPROOT"] = str(work / "tmp")  # tmp_path folders stay in the work folder
    (work / "tmp").mkdir(exist_ok=True)
    cmd = [PY, "-m", "mutmut", *args]
    if log is None:
        p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
        return p.returncode, p.stdout + p.stderr
    start = log.stat().st_size if log.exists() else 0
    with open(log, "a") as f:
        shown = " ".join(args[:6]) + (f" … ({len(args) - 3} names)" if len(args) > 6 else "")
        f.write(f"\n[tools/mutants.py {_dt.datetime.now():%Y-%m-%d %H:%M:%S}] mutmut {shown}\n")
        f.flush()
        p = subprocess.run(cmd, cwd=work, env=env, stdout=f, stderr=subprocess.STDOUT, text=True)
        f.write(f"\n[tools/mutants.py {_dt.datetime.now():%Y-%m-%d %H:%M:%S}] mutmut exited with {p.returncode}\n")
    with open(log, errors="replace") as f:
        f.seek(start)
        return p.returncode, f.read()


def statuses(work: pathlib.Path) -> dict[str, str]:
    """{mutant name: mutmut's verdict} of a group's folder ({} before its first run)."""
    if not any((work / "mutants").rglob("*.meta")):
        return {}
    out = {}
    for line in mutmut(work, "results", "--all", "true")[1].splitlines():
        m = re.match(r"^\s+(\S+__mutmut_\d+): (.+)$", line)
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


_SHOW = r"""
import sys
from mutmut.__main__ import cli
for name in sys.stdin.read().split():
    print("\x1e" + name, flush=True)
    try:
        cli.main(["show", name], standalone_mode=False)
    except SystemExit:
        pass
    sys.stdout.flush()
"""


def show_all(work: pathlib.Path, names: list[str]) -> dict[str, str]:
    """``mutmut show NAME`` for each name (one process for all)."""
    if not names:
        return {}
    p = subprocess.run([PY, "-c", _SHOW], cwd=work, input="\n".join(names), capture_output=True, text=True)
    diffs = {}
    for chunk in p.stdout.split("\x1e")[1:]:
        name, _, body = chunk.partition("\n")
        diffs[name.strip()] = body.rstrip() + "\n"
    return diffs


def change_of(diff: str, context: int = 25, width: int = 110) -> str:
    """The mutation in one line, ``old → new``: the changed part with a little context."""
    minus = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:].strip() for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    if not minus and not plus:
        return "?"
    old, new = " ".join(minus), " ".join(plus)
    pre = 0
    while pre < min(len(old), len(new)) and old[pre] == new[pre]:
        pre += 1
    suf = 0
    while suf < min(len(old), len(new)) - pre and old[-1 - suf] == new[-1 - suf]:
        suf += 1
    a0 = max(0, pre - context)

    def cut(s):
        end = len(s) - max(0, suf - context)
        part = s[a0:end]
        if len(part) > width:  # a long changed stretch: its start and its end
            part = part[:width - 40] + " … " + part[-37:]
        return ("…" if a0 else "") + part + ("…" if end < len(s) else "")

    return f"`{cut(old)}` → `{cut(new)}`"


def write_diffs() -> None:
    """mutants/survivors.diff: the survivors' diffs of every group's last run."""
    WORK.mkdir(exist_ok=True)
    DIFFS.write_text("".join((WORK / n / "survivors.diff").read_text() for n in GROUPS
                             if (WORK / n / "survivors.diff").exists()))


def diffs_from_file(path: pathlib.Path) -> dict[str, str]:
    """{mutant name: its diff} from a survivors.diff written by an earlier run."""
    out, name = {}, None
    for line in path.read_text().splitlines(keepends=True) if path.exists() else []:
        m = re.match(r"^# (\S+__mutmut_\d+): ", line)
        if m:
            name = m.group(1)
            out[name] = ""
        if name:
            out[name] += line
    return out


def _git(*args) -> str:
    p = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    return p.stdout.strip()


class GroupFailed(Exception):
    pass


def baseline_failures(work: pathlib.Path, group: Group, extra: list[str]) -> list[str]:
    """Node ids of the group's tests that fail on the unmutated code (mutmut's copy of it)."""
    import xml.etree.ElementTree as ET

    tree = work / "mutants"
    xml = work / "baseline.xml"
    env = dict(os.environ)
    env.pop("MUTANT_UNDER_TEST", None)
    env.update(FORK_SAFE)
    env["PYTHONPATH"] = str(tree)
    env["PYTEST_DEBUG_TEMPROOT"] = str(work / "tmp")
    args = [PY, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--hypothesis-profile=ci",
            f"--junitxml={xml}", *group.selection, *[x for t in extra for x in ("--deselect", t)]]
    subprocess.run(args, cwd=tree, env=env, capture_output=True, text=True)
    failed = []
    for case in ET.parse(xml).iter("testcase"):
        if case.find("failure") is None and case.find("error") is None:
            continue
        parts = case.get("classname", "").split(".")
        for n in range(len(parts), 0, -1):  # tests.test_x[.Class] -> tests/test_x.py[::Class]
            path = "/".join(parts[:n]) + ".py"
            if (tree / path).exists():
                failed.append("::".join([path, *parts[n:], case.get("name", "")]))
                break
    return failed


def run_group(name: str, group: Group, modules: list[str], *, fresh: bool, max_children: int,
              resume: bool = False, known_equivalent: frozenset = frozenset(),
              retest: tuple[str, set] | None = None) -> dict:
    """Run mutmut on ``modules`` of a group.  In a folder with earlier results, only the mutants that
    were not killed are run again (only those never checked with ``resume``), and then those
    mutmut has not checked (new or changed code, or a run cut short); ``fresh`` starts over."""
    work = prepare(name, group, fresh)
    log = work / "run.log"
    print(f"[{name}] mutmut run: {', '.join(modules)}  (log: {log.relative_to(ROOT)})", flush=True)

    def scoped(st):
        return {k: v for k, v in st.items() if any(in_scope(group, p, k) for p in modules)}

    t0 = time.perf_counter()
    before = scoped(statuses(work))
    todo = sorted(k for k, v in before.items() if (v == "not checked" if resume else v not in KILLED)
                  and not (k in known_equivalent and v != "not checked"))
    kept_verdicts: dict[str, str] = {}
    if retest is not None:
        # mutmut forgot its verdicts (its configuration changed: the group's test list); test again
        # only what an added test could have killed (the last run's survivors and timeouts, less the
        # named equivalents) and every mutant of a function edited since that run's code (``since``),
        # and keep "killed" for the rest: their code is unchanged and no test file was edited
        since, previous = retest
        edited = {f for p in modules for f in changed_functions(p, since)}
        if not before:
            mutmut(work, "run", "--max-children", str(max_children), "nothing-matches-this", log=log)
            before = scoped(statuses(work))
        todo = sorted(k for k in before if (k in previous and k not in known_equivalent)
                      or split_name(k)[1] in edited)
        kept_verdicts = {k: ("survived" if k in previous else "killed") for k in before if k not in todo}
        print(f"[{name}] re-testing {len(todo)} mutants ({len(edited)} functions edited since {since}); "
              f"{len(kept_verdicts)} keep their verdict", flush=True)
    if known_equivalent & set(before):
        print(f"[{name}] {len([k for k in before if k in known_equivalent])} named equivalents keep their "
              "verdict (not tested again)", flush=True)
    names = todo or sorted(before)[:1] or patterns(group, modules)  # (one name regenerates the mutants)
    broken: list[str] = []
    checked_baseline = False
    speed: list[str] = []
    st: dict[str, str] = {}
    for attempt in range(1, 5):
        rc, out = mutmut(work, "run", "--max-children", str(max_children), *names, log=log)
        speed = re.findall(r"([\d.]+) mutations/second", out) or speed
        stopped = re.search(r"failed to collect stats|Failed to run clean test", out)
        if stopped and not checked_baseline:
            # a test that fails without any mutant (someone's work in progress) stops mutmut:
            # leave it out, say so, and run again
            checked_baseline = True
            broken = baseline_failures(work, group, [])
            if broken:
                print(f"[{name}] failing without any mutant, left out: {', '.join(broken)}", flush=True)
                group = dataclasses.replace(group, deselect=group.deselect + tuple(broken))
                (work / "pyproject.toml").write_text(group_pyproject(group))
                continue
        if "nothing matches" in out and names != patterns(group, modules):
            names = patterns(group, modules)  # the names of an earlier run are gone (edited code)
            continue
        if stopped:
            break  # still failing without mutants: no use trying again
        st = scoped(statuses(work))
        st.update(kept_verdicts)
        pending = sorted(k for k, v in st.items() if v == "not checked")
        if not pending or attempt == 4:
            break
        print(f"[{name}] mutmut exited with {rc} and left {len(pending)} mutants unchecked; "
              "running those again", flush=True)
        names = pending
    wall = time.perf_counter() - t0
    if not st:
        tail = "\n".join(ln for ln in out.replace("\r", "\n").splitlines()[-40:] if ln.strip())
        raise GroupFailed(f"[{name}] mutmut tested no mutant; the end of {log}:\n{tail}")
    status = st
    date = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    per = {}
    for path in modules:
        mine = {k: v for k, v in status.items() if in_scope(group, path, k)}
        counts: dict[str, int] = {}
        for v in mine.values():
            counts[v] = counts.get(v, 0) + 1
        undetected = _by_function(k for k, v in mine.items() if v not in KILLED | {"skipped"})
        slow = _by_function(k for k, v in mine.items() if v in SLOW)
        diffs = show_all(work, undetected + slow)

        def item(k):
            return {"name": k, "function": split_name(k)[1], "status": mine[k], "change": change_of(diffs.get(k, "")),
                    "wording": wording(diffs.get(k, ""))}

        per[path] = {"counts": counts, "survivors": [item(k) for k in undetected],
                     "timeouts": [item(k) for k in slow], "date": date, "run_wall_s": wall,
                     "diffs": "".join(diffs.get(k, f"# {k}: (no diff)\n") for k in undetected)}
    kept = {k: d for k, d in diffs_from_file(work / "survivors.diff").items()  # the group's other modules
            if split_name(k)[0] not in {module_of(p) for p in modules}}
    (work / "survivors.diff").write_text("".join(kept.values()) + "".join(r["diffs"] for r in per.values()))
    return {"group": name, "modules": per, "modules_run": list(modules), "wall_s": wall, "date": date,
            "commit": _git("rev-parse", "--short", "HEAD"),
            "dirty": bool(_git("status", "--porcelain", "--", *modules, "tests")),
            "mutations_per_s": float(speed[-1]) if speed else None, "tests": [t for t in group.tests if (ROOT / t.split("::")[0]).exists()],
            "deselect": list(group.deselect), "failing": broken,
            "complete": all("not checked" not in r["counts"] for r in per.values())}


# ------------------------------------------------------------------------------ the report
EQ_HEADING = "## Equivalent mutants"
DATA_OPEN, DATA_CLOSE = "<!-- mutants-data", "-->"
EQ_DEFAULT = f"""{EQ_HEADING}

One line per mutant judged equivalent (it cannot change any result), saying why; `tools/mutants.py`
reads this list and takes these mutants out of the score. Format (one line each):

    - `geoillum.<module>.x_<function>__mutmut_<N>`: why no input can tell it from the original

mutmut numbers a function's mutants in order, so an entry can go stale when that function is
edited: the driver warns about entries that name no surviving mutant.

"""


def prune(data: dict) -> dict:
    """Drop stored results of groups and modules that ``GROUPS`` no longer has (or has elsewhere)."""
    groups = data.get("groups", {})
    for name in list(groups):
        if name not in GROUPS:
            del groups[name]
            continue
        mods = groups[name]["modules"]
        for path in list(mods):
            if path not in GROUPS[name].modules:
                del mods[path]
        if not mods:  # all its modules moved to other groups: nothing of this run is left
            del groups[name]
    return data


def read_doc() -> tuple[str, dict]:
    """(the "Equivalent mutants" section as written, the data stored by earlier runs)."""
    if not DOC.exists():
        return EQ_DEFAULT, {}
    text = DOC.read_text()
    data = {}
    i = text.find(DATA_OPEN)
    if i >= 0:
        data = prune(json.loads(text[i + len(DATA_OPEN):text.find(DATA_CLOSE, i)]))
        text = text[:i]
    k = text.find(EQ_HEADING)
    if k < 0:
        return EQ_DEFAULT, data
    rest = text[k + len(EQ_HEADING):]
    # the hand-written part ends at the next section or at the driver's own wording list
    m = re.search(r"^(## |### Message wording)", rest, flags=re.M)
    return (EQ_HEADING + (rest[:m.start()] if m else rest)).rstrip() + "\n\n", data


def equivalents(section: str) -> dict[str, str]:
    """{mutant name: why} from the lines ``- `NAME`: why`` of the section."""
    out = {}
    for line in section.splitlines():
        m = re.match(r"^[-*]\s+`?(geoillum\.[^\s`:]+__mutmut_\d+)`?\s*[:—–]\s*(.*)$", line.strip())
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


def _strings(line: str) -> list[tuple[int, int, str]]:
    """(start, end, text) of the string literals of one line of code, as Python tokenizes it."""
    out = []
    try:
        for tok in tokenize.generate_tokens(io.StringIO(line.strip() + "\n").readline):
            if tok.type == tokenize.STRING:
                out.append((tok.start[1], tok.end[1], tok.string))
    except (tokenize.TokenError, IndentationError, SyntaxError):
        pass  # a line cut out of a longer statement: the literals read so far
    return out


def wording(diff: str) -> bool:
    """Whether a mutant only re-cases or XX-wraps the prose of a message: one string literal of
    three words or more, changed by mutmut's string mutations, the rest of the line unchanged.
    Such a mutant changes no result, no exit code and no file, only letters a person reads; a
    message dropped or replaced (``None``) is not wording, nor is a short literal (a key, a unit)."""
    minus = [ln[1:] for ln in diff.splitlines() if ln.startswith("-") and not ln.startswith("---")]
    plus = [ln[1:] for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")]
    if len(minus) != 1 or len(plus) != 1:
        return False
    old, new = minus[0].strip(), plus[0].strip()
    a, b = _strings(old), _strings(new)
    if len(a) != len(b) or old == new:
        return False
    changed = [(x, y) for x, y in zip(a, b) if x[2] != y[2]]
    if len(changed) != 1:
        return False
    (s0, e0, t0), (s1, e1, t1) = changed[0]
    if old[:s0] != new[:s1] or old[e0:] != new[e1:]:
        return False  # something outside the literal changed too
    quote = len(t0) - len(t0.lstrip("rbfuRBFU"))  # the prefix (f, r, ...) and then the quotes
    body0, body1 = t0[quote + 1:-1], t1[quote + 1:-1]
    same = body1 in (body0.lower(), body0.upper(), f"XX{body0}XX") and body1 != body0
    return same and len(body0.split()) >= 3


def scores(data: dict, eq: dict[str, str]) -> list[dict]:
    rows = []
    for g in data.get("groups", {}).values():
        for path, r in g["modules"].items():
            c = r["counts"]
            total = sum(v for k, v in c.items() if k != "skipped")
            killed = sum(c.get(k, 0) for k in KILLED)
            words = [s for s in r["survivors"] if s["name"] not in eq and s.get("wording")]
            n_eq = sum(1 for s in r["survivors"] if s["name"] in eq) + len(words)
            denom = total - n_eq
            rows.append({"module": path, "group": g["group"], "total": total, "killed": killed,
                         "survived": c.get("survived", 0), "no_tests": c.get("no tests", 0),
                         "timeout": sum(c.get(k, 0) for k in SLOW), "equivalent": n_eq,
                         "other": len(r["survivors"]) - c.get("survived", 0) - c.get("no tests", 0),
                         "score": killed / denom if denom else 1.0, "date": r.get("date", g["date"]),
                         "survivors": [s for s in r["survivors"] if s["name"] not in eq and s not in words],
                         "wording": words,
                         "timeouts": r.get("timeouts", [])})
    order = [m for g in GROUPS.values() for m in g.modules]
    rows.sort(key=lambda r: order.index(r["module"]) if r["module"] in order else len(order))
    return rows


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def table(rows: list[dict]) -> str:
    keys = ("total", "killed", "survived", "no_tests", "other", "timeout", "equivalent")
    lines = ["| module | mutants | killed | survived | no tests | other | (timeouts) | equivalent | score |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    tot = dict.fromkeys(keys, 0)
    for r in rows:
        lines.append(f"| `{r['module']}` | " + " | ".join(str(r[k]) for k in keys)
                     + f" | {100 * r['score']:.1f} % |")
        for k in keys:
            tot[k] += r[k]
    d = tot["total"] - tot["equivalent"]
    lines.append("| **all** | " + " | ".join(str(tot[k]) for k in keys)
                 + f" | **{100 * tot['killed'] / d if d else 100:.1f} %** |")
    return "\n".join(lines)


SCOPE = """
Scope: the physics modules (`timescale`, `sun`, `moon`, `coordinates`, `ephemeris`, `sources`,
`moonmag`, `usno`, `nightsky`, `atmosphere`, `surface`, `pipeline/light`, `pipeline/stages`), `plan.py`, `engine.py`,
`terrain/` (`geometry`, `normals`, `horizons`, `shadows`), `io/georef.py`, and of `job.py` only
the header / resume / fingerprint / planning helpers (`fingerprint`, `_up_to_date`, `complete_channels`,
`part_attrs`, `_layers`, `durations_h`, `coarse_grid`, `_arc_deg`, `plan_run`).

Not mutated, and why:

- **numba kernels.** mutmut 3 mutates no decorated function: its trampoline (a Python wrapper
  that calls the active mutant) would replace what the decorator returns, and copying the
  decorator for each mutant would run it at import. So no `@njit` function is mutated, and none
  could be usefully: numba compiles the function's source and cannot call the Python trampoline
  from compiled code (and each mutant would cost a recompile). Left as they are: all of
  `terrain/_sweep.py`, `_hull.py` and `_nearfield.py` (kernels only; also listed in
  `[tool.mutmut] do_not_mutate`), and the `@njit` kernels inside `normals.py` (`_normals_kernel`,
  `_general`, `_fixup`, `_diff3`, `combine_near_far`, `_atan2_reduced`, …) and `horizons.py`
  (`shadow_from_horizons_kernel`, `shadow_from_two_planes`, `darken_from_two_planes`,
  `compare_kernel`, `sky_view_kernel`). The Python code around them (argument checks, spacing and
  frames, the sector loop, buffers, output assembly) is mutated; bugs inside the kernels are left
  to the tests against outside references (gdaldem, the brute-force ray march, closed forms).
- **Other decorated functions**, for the same reason: the `@property` accessors
  `pipeline.light.SourceLight.horizontal_lux`, `ephemeris.Ephemeris.shape`, `engine.PreparedTerrain.shape`,
  `georef.Georef.affine`, and `engine.Stages.__call__` (`@contextmanager`). `@classmethod`s and
  `@staticmethod`s are mutated.
- Module-level code (constants, tables, dataclass fields) is not mutated by mutmut 3: only
  function and method bodies and their simple default arguments.
- Text for people, not results: `plan.TimestepPlan.describe`, `plan.RunPlan.describe` (the
  `--dry-run` description) and `engine.Stages.table` (the stage-timing table). Their mutants
  changed only wording, and each survivor cost a full pass of the plan's tests (over a minute).

Tests: each group runs only its own test files (the table above; `GROUPS` in
`tools/mutants.py`); per mutant, mutmut runs only those of them that reach the mutated function,
fastest first, up to the first failure. A new test file must be added to a group there to count
(the driver warns about a `tests/test_*.py` that is in no group and not in `NOT_RUN`). Never run:
the distributed and tiled-distributed tests (dask clusters; the work happens in subprocesses
mutmut does not see), the signal tests (subprocesses), the disk-full tests (tmpfs), previews, the
CLI and config-validation tests and the benchmarks. Left out of some groups: in `light`, `plan`
and `engine`, the three raster property tests of `test_hard_cases.py` (random DEMs × scenes,
10–40 s each, which each survivor reaching them would pay; the light models are reached by the
point tests, the plan by its decision and soundness tests, the engine by `test_independent_cells`
and `test_engine_rules`/`test_engine_edges`; `surface` and the terrain groups keep them); in
`shadows`, the ray-march comparisons on real DEMs at the Sun's 2° and 5° (two minutes together;
the 10° cases stay).

Hypothesis runs with its `ci` profile (derandomized, no example database), so every mutant meets
the same examples. A mutant's time limit is mutmut's: 15 × (its tests' time + 1 s) of wall time.
mutmut forks each mutant's test process from the one that ran the tests once; numba's OpenMP
threading layer and OpenEXR's thread pool do not survive a fork, so the driver runs mutmut with
`NUMBA_THREADING_LAYER=workqueue` and `OPENIMAGEIO_OPTIONS=exr_threads=-1` (neither changes a
result). mutmut's work folders are `mutants/<group>/` (git-ignored): a rerun tests again the
survivors and whatever mutmut has not checked yet (edited functions), `--resume` only the latter
(after a run was cut short), `--fresh` starts over; mutmut forgets a group's results by itself
when the group's test selection changes.
"""


def render(section: str, data: dict) -> str:
    rows = scores(data, equivalents(section))
    groups = data.get("groups", {})
    last = data.get("last_run", {})
    runs = ["| group | modules | last run | its wall time | mutants/s | test files |", "|---|---|---|---:|---:|---|"]
    for name in [n for n in GROUPS if n in groups] + [n for n in groups if n not in GROUPS]:
        g = groups[name]
        mods = ", ".join(pathlib.Path(p).stem for p in g["modules"])
        run_mods = "" if set(g.get("modules_run", g["modules"])) == set(g["modules"]) else \
            " (" + ", ".join(pathlib.Path(p).stem for p in g["modules_run"]) + " only)"
        flag = "" if g.get("complete", True) else " (incomplete)"
        rev = f" at {g['commit']}" + (" + uncommitted changes" if g.get("dirty") else "") if g.get("commit") else ""
        wall = _hms(g["wall_s"]) + (f" (resumed after {_hms(g['resumed_after_s'])})" if g.get("resumed_after_s") else "")
        runs.append(f"| {name} | {mods} | {g['date']}{rev}{run_mods} | {wall}{flag} | "
                    f"{g.get('mutations_per_s') or 0:.2f} | "
                    + ", ".join(f"`{t.removeprefix('tests/')}`" for t in g["tests"])
                    + "".join(f"; not `{t.removeprefix('tests/')}`" + (" (failing without mutants)" if t in
                              g.get("failing", []) else "") for t in g.get("deselect", [])) + " |")
    surv = []
    for r in rows:
        if r["survivors"]:
            surv.append(f"### `{r['module']}` ({len(r['survivors'])})\n")
            for s in r["survivors"]:
                tag = "" if s["status"] == "survived" else f" *({s['status']})*"
                surv.append(f"- `{s['name'].rsplit('.', 1)[-1]}` {s['function']}{tag}: {s['change']}")
            surv.append("")
    slow = [f"- `{s['name']}` ({s['status']}): {s['change']}" for r in rows for s in r["timeouts"]]
    words = [f"- `{s['name']}`: {s['change']}" for r in rows for s in r["wording"]]
    return f"""# Mutation testing

Generated by `tools/mutants.py` (`make mutants`; mutmut {data.get('mutmut', '?')}). Each run rewrites
this file except the section "Equivalent mutants", which is written by hand.

mutmut plants one small bug at a time in a copy of the code (a flipped operator or comparison, a
changed constant or string, a dropped argument, `None` for a value) and runs the tests that reach the
mutated function. A mutant no test notices **survives**. Score = killed / (mutants − equivalent),
where killed does **not** include the mutants that ran past their time limit ("timeouts", listed
at the end: a worker forked from the process that ran the NetCDF tests could hang in HDF5's
locks, so a timeout is no proof of a kill; the georef group therefore runs under mutmut's fork
server); "no tests": mutants in code that none of the
group's tests reach; "other": timeouts, suspicious (the tests crashed oddly) or not checked.

**Last run:** `{last.get('command', '?')}`, {last.get('date', '?')}, wall time
{_hms(last.get('wall_s', 0))} ({last.get('machine', '?')}). A group run on its own since keeps its own
date below.

## Score per module

{table(rows)}

{chr(10).join(runs)}

Run it: `make mutants` (everything, in sequence), `make mutants MODULES=plan` (a group or a module;
comma-separated for several), or `.venv/bin/python tools/mutants.py --help`. It never runs in
`make test` or CI.

## What is mutated, and what is not

{SCOPE.strip()}

## Survivors

By module: the mutant's name (`cd mutants/<group> && ../../.venv/bin/mutmut show geoillum.<module>.<name>`
prints its diff; after a run all of them are in `mutants/survivors.diff`), its function, and the
mutation, `original → mutant`.

{chr(10).join(surv) if surv else "None."}

{section.rstrip()}

### Message wording (found by the driver, counted as equivalent)

A surviving mutant that only re-cases or wraps in `XX` the prose of a message (a string literal
of three words or more) changes no result, no exit code and no file: the tests check that a
message names the key, the file and the value, not its letters. `wording()` in
`tools/mutants.py` finds these; a message dropped or replaced by `None` is not among them.

{chr(10).join(words) if words else "None."}

## Timeouts (not counted as killed)

{chr(10).join(slow) if slow else "None."}

{DATA_OPEN}
{json.dumps(data, ensure_ascii=False, indent=0)}
{DATA_CLOSE}
"""


def write_doc_merged(data: dict, groups: list[str]) -> None:
    """Write this run's ``groups`` into docs/mutation.md as it is *now*: its hand-written
    equivalent list and the other groups' results may have changed during a long run (an
    edit, another run of the driver at the same time)."""
    section, fresh = read_doc()
    fresh.setdefault("groups", {}).update({n: data["groups"][n] for n in groups if n in data.get("groups", {})})
    for k in ("mutmut", "last_run"):
        if k in data:
            fresh[k] = data[k]
    write_doc(section, fresh)


def write_doc(section: str, data: dict) -> None:
    DOC.parent.mkdir(exist_ok=True)
    tmp = DOC.with_name(DOC.name + ".tmp")
    tmp.write_text(render(section, data))
    tmp.replace(DOC)


def print_summary(section: str, data: dict, names: list[str]) -> None:
    eq = equivalents(section)
    rows = [r for r in scores(data, eq) if r["group"] in names]
    w = max([len(r["module"]) for r in rows] + [6])
    print(f"\n{'module':<{w}}  mutants  killed  survived  no-tests  other  equiv   score")
    for r in rows:
        print(f"{r['module']:<{w}}  {r['total']:7d}  {r['killed']:6d}  {r['survived']:8d}  {r['no_tests']:8d}  "
              f"{r['other']:5d}  {r['equivalent']:5d}  {100 * r['score']:5.1f} %")
    for r in rows:
        if r["survivors"]:
            print(f"\nsurvivors in {r['module']}:")
            for s in r["survivors"]:
                tag = "" if s["status"] == "survived" else f" ({s['status']})"
                print(f"  {s['name']}{tag}  [{s['function']}] {s['change'].replace('`', '')}")
    known = {s["name"] for g in data.get("groups", {}).values() for m in g["modules"].values()
             for s in m["survivors"]}
    stale = sorted(set(eq) - known)
    if stale:
        print("\nwarning: docs/mutation.md lists as equivalent mutants that are not survivors of the last "
              "run (renumbered after an edit, or killed now): " + ", ".join(stale))


# ------------------------------------------------------------------------------ main
def select(only: str | None) -> dict[str, list[str]]:
    """{group: [module paths]} for ``--only`` (group names, module stems, dotted names or paths)."""
    if not only:
        return {n: list(g.modules) for n, g in GROUPS.items()}
    chosen: dict[str, list[str]] = {}
    for word in filter(None, re.split(r"[,\s]+", only.strip())):
        if word in GROUPS or word in ALIASES:
            hits = [(n, p) for n in ALIASES.get(word, [word]) for p in GROUPS[n].modules]
        else:
            hits = [(n, p) for n, g in GROUPS.items() for p in g.modules
                    if word in (p, pathlib.Path(p).stem, module_of(p), module_of(p).removeprefix("geoillum."))]
        if not hits:
            stems = sorted({pathlib.Path(p).stem for g in GROUPS.values() for p in g.modules})
            raise SystemExit(f"--only: no group or module {word!r}; groups: {', '.join([*GROUPS, *ALIASES])}; "
                             f"modules: {', '.join(stems)}")
        for n, p in hits:
            if p not in chosen.setdefault(n, []):
                chosen[n].append(p)
    return chosen


def _last_run(a, wall: float, chosen, *, done: bool) -> dict:
    cmd = "tools/mutants.py" + (f" --only {a.only}" if a.only else "") + (" --fresh" if a.fresh else "") \
        + (" --resume" if a.resume else "")
    return {"command": cmd, "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
            "wall_s": wall, "groups": list(chosen), "done": done,
            "machine": f"{os.cpu_count()} CPUs, Python {platform.python_version()}, "
                       f"{a.max_children} mutants at once" + ("" if done else "; still running")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", help="groups or modules, comma-separated (e.g. plan, or atmosphere,surface)")
    ap.add_argument("--max-children", type=int, default=os.cpu_count() or 2,
                    help="mutants tested at once (default: the CPU count)")
    ap.add_argument("--fresh", action="store_true",
                    help="delete the groups' work folders first (mutmut then re-learns which tests reach what)")
    ap.add_argument("--resume", action="store_true",
                    help="in folders with earlier results, test only the mutants never checked (a run cut "
                         "short); by default the survivors are tested again too")
    ap.add_argument("--keep-equivalents", action="store_true",
                    help="on a re-run, leave the mutants named in docs/mutation.md as equivalent with their "
                         "stored verdict instead of testing them again (each costs its tests' full time); "
                         "a mutant of edited code is tested again all the same")
    ap.add_argument("--retest", metavar="COMMIT",
                    help="after a change mutmut cannot see per function (its configuration: a group's "
                         "test list), test only the last run's survivors and the mutants of functions "
                         "edited since COMMIT (the code the last run tested); the rest keep their verdict")
    ap.add_argument("--report", action="store_true", help="only re-render docs/mutation.md from its stored data")
    ap.add_argument("--no-doc", action="store_true", help="leave docs/mutation.md as it is")
    ap.add_argument("--list", action="store_true", help="print the groups, their modules and test files")
    a = ap.parse_args(argv)
    os.chdir(ROOT)

    def stop(signum, frame):  # say so in the output, then unwind (subprocess.run kills mutmut)
        print(f"[tools/mutants.py] stopped by signal {signum}", file=sys.stderr, flush=True)
        raise SystemExit(128 + signum)

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, stop)
    if a.list:
        for n, g in GROUPS.items():
            extra = "".join(f" ({p}: {', '.join(f)})" for p, f in (g.functions or {}).items())
            print(f"{n}: {' '.join(g.modules)}{extra}\n    tests: {' '.join(g.tests)}"
                  + "".join(f"\n    not: {t}" for t in g.deselect))
        return 0
    section, data = read_doc()
    if a.report:
        diffs = diffs_from_file(DIFFS)  # the one-line changes again, from the diffs of the last runs
        for g in data.get("groups", {}).values():
            for r in g["modules"].values():
                for s in r["survivors"] + r.get("timeouts", []):
                    if s["name"] in diffs:
                        s["change"] = change_of(diffs[s["name"]])
        write_doc(section, data)
        print_summary(section, data, list(data.get("groups", {})))
        return 0
    try:
        from importlib.metadata import version

        mutmut_version = version("mutmut")
    except ImportError:
        raise SystemExit("mutmut is not installed: make mutants (or .venv/bin/pip install -e '.[mutants]')")
    chosen = select(a.only)
    for path in sorted({t.split("::")[0] for g in GROUPS.values() for t in g.tests
                        if not (ROOT / t.split("::")[0]).exists()}):
        print(f"note: {path} (listed in GROUPS) does not exist; left out", flush=True)
    for path in unassigned_tests():
        print(f"warning: {path} is in no group of tools/mutants.py and not in NOT_RUN: its tests kill "
              "no mutant until it is added", flush=True)
    for name, g in GROUPS.items():
        for path, funcs in (g.functions or {}).items():
            src = (ROOT / path).read_text()
            for f in funcs:
                if not re.search(rf"^def {re.escape(f)}\(", src, flags=re.M):
                    print(f"warning: {path} has no function {f} (GROUPS[{name!r}].functions)", flush=True)
    data.setdefault("groups", {})
    data["mutmut"] = mutmut_version
    t0 = time.perf_counter()
    failed = []
    for name, modules in chosen.items():
        try:
            previous = {s["name"] for r in data["groups"].get(name, {}).get("modules", {}).values()
                        for s in r["survivors"] + r.get("timeouts", [])}
            res = run_group(name, GROUPS[name], modules, fresh=a.fresh, max_children=a.max_children,
                            resume=a.resume,
                            known_equivalent=frozenset(equivalents(section)) if a.keep_equivalents else frozenset(),
                            retest=(a.retest, previous) if a.retest else None)
        except GroupFailed as e:
            print(e, file=sys.stderr, flush=True)
            failed.append(name)
            continue
        for r in res["modules"].values():
            r.pop("diffs")
        old = data["groups"].get(name)
        if old and a.resume:  # the time of the run that was cut short, and of earlier resumptions
            res["resumed_after_s"] = old.get("wall_s", 0) + old.get("resumed_after_s", 0)
        if old and set(modules) != set(GROUPS[name].modules):  # part of a group: keep its other modules
            res["modules"] = {**{p: r for p, r in old["modules"].items() if p not in modules}, **res["modules"]}
        data["groups"][name] = res
        print(f"[{name}] done in {_hms(res['wall_s'])}", flush=True)
        if not a.no_doc:  # a long run leaves what it has
            data["last_run"] = _last_run(a, time.perf_counter() - t0, chosen, done=False)
            write_doc_merged(data, list(chosen))
    wall = time.perf_counter() - t0
    data["last_run"] = _last_run(a, wall, chosen, done=True)
    write_diffs()
    if not a.no_doc and len(failed) < len(chosen):
        write_doc_merged(data, list(chosen))
    section, data = read_doc() if not a.no_doc else (section, data)
    print_summary(section, data, [n for n in chosen if n not in failed])
    print(f"\nwall time {_hms(wall)}; the survivors' diffs: {DIFFS.relative_to(ROOT)}"
          + ("" if a.no_doc else f"; summary: {DOC.relative_to(ROOT)}"))
    if failed:
        print(f"failed groups (their run.log says why): {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
