"""The accuracy study: every accuracy knob against a reference, beside its time, in one run.

:func:`run_study` measures the rows of every knob family on the machine at hand and
:func:`write_report` writes ``accuracy.md`` (machine header, one table per family, the
references, the command that reproduces it) and ``accuracy.png`` (log-log error against time,
one panel per family, the Pareto front marked).

Families and their references (details in each module's docstring):

========== ============================================================ ===========================
family     knobs                                                        reference
========== ============================================================ ===========================
ephemeris  paper Sun/Moon, parallax, refraction, ΔT                     DE421 (Skyfield, offline)
directions per cell / per tile / coarse grid on a 1° tile               the per-cell result
air mass   Eq. 16, Kasten 1966, Kasten & Young 1989                     Kasten & Young 1989 formula
atmosphere simple (Table 1) vs turbidity at several visibilities        Circular 171 clear beam
moon       paper, Krisciunas & Schaefer, Allen, Circular 171            Allen's phase-law table
twilight   off, Circular 171, Explanatory Supplement                    AMS Glossary twilight lux
normals    Horn, Zevenbergen–Thorne, gdaldem; geodesic vs single scale  analytic surfaces
shadows    sectors K = 8…128, distance D, sweep                         brute-force ray march
precision  float32 vs float64 rasters                                  the float64 computation
EXR        half vs float pixels (error, file size, write time)          the float32 raster
========== ============================================================ ===========================
"""
from __future__ import annotations

import datetime as _dt
import os
import pathlib
import platform
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .common import Row, Skipped, mark_pareto

FAMILIES = ("ephemeris", "directions", "directions (sky)", "air mass", "atmosphere", "moon", "twilight", "normals",
            "shadows", "precision", "EXR")
COMMAND = "geoillum accuracy"


def all_families() -> tuple:
    """The built-in families, then those of registered stages (:func:`geoillum.pipeline.register_stage`)."""
    from ..pipeline.stages import STAGE_ACCURACY

    return FAMILIES + tuple(f for f in STAGE_ACCURACY if f not in FAMILIES)


@dataclass
class Study:
    rows: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)  #: family -> wall time of its measurement [s]
    quick: bool = False
    machine: dict = field(default_factory=dict)

    def family(self, name):
        return [r for r in self.rows if r.family == name]


def _measure(family: str, *, quick: bool):
    from . import ephem, photometry, precision, terrain_knobs

    fns = {
        "ephemeris": ephem.rows,
        "directions": terrain_knobs.direction_rows,
        "directions (sky)": lambda quick: ([], []),  # measured with "directions" (same tile)
        "air mass": photometry.airmass_rows,
        "atmosphere": photometry.atmosphere_rows,
        "moon": photometry.moon_rows,
        "twilight": photometry.twilight_rows,
        "normals": terrain_knobs.normals_rows,
        "shadows": terrain_knobs.shadow_rows,
        "precision": precision.raster_rows,
        "EXR": precision.exr_rows,
    }
    if family not in fns:
        from ..pipeline.stages import STAGE_ACCURACY

        fns[family] = STAGE_ACCURACY[family]
    res = fns[family](quick=quick)
    return res if isinstance(res, tuple) else (res, [])


def machine_info() -> dict:
    """CPU, core count, Python, numpy and the date, for the report header."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    from .. import __version__

    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count()
    return {"cpu": cpu, "cores": cores, "python": platform.python_version(), "numpy": np.__version__,
            "platform": platform.platform(), "geoillum": __version__,
            "date_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}


def run_study(*, quick: bool = False, families=None, progress=None) -> Study:
    """Measure every knob family (or ``families``) here and now.  ``progress(msg)`` is told each step."""
    chosen = list(all_families() if not families else families)
    study = Study(quick=quick, machine=machine_info())
    if "directions (sky)" in chosen and "directions" not in chosen:
        chosen.insert(chosen.index("directions (sky)"), "directions")
    for fam in chosen:
        if fam == "directions (sky)":
            continue
        if progress:
            progress(f"measuring {fam} ...")
        t0 = time.perf_counter()
        rows, skipped = _measure(fam, quick=quick)
        study.seconds[fam] = time.perf_counter() - t0
        study.rows += rows
        study.skipped += skipped
    mark_pareto(study.rows)
    return study


# ------------------------------------------------------------------------------- report
def _fmt(v: float) -> str:
    if v == 0:
        return "0"
    if not np.isfinite(v):
        return str(v)
    return f"{v:.3g}" if 1e-3 <= abs(v) < 1e5 else f"{v:.2e}"


def markdown(study: Study, *, command: str | None = None) -> str:
    m = study.machine
    cmd = command or (COMMAND + (" --quick" if study.quick else ""))
    lines = [
        "# geoillum accuracy study",
        "",
        f"Measured by `{cmd}` on {m.get('date_utc', '?')}: every accuracy knob against a reference, beside its",
        "time, in the same run.  ★ marks the Pareto front of each family (no other setting is both",
        "more accurate and faster).  Times are wall-clock on this machine (best of a few repeats);",
        "compare them within a table, not across machines — on a shared machine, times less than",
        "about 30 % apart are within the noise, and so is a Pareto star they decide.",
        "",
        f"- machine: {m.get('cpu')} ({m.get('cores')} cores available), {m.get('platform')}",
        f"- Python {m.get('python')}, numpy {m.get('numpy')}, geoillum {m.get('geoillum')}",
        f"- mode: {'quick (--quick)' if study.quick else 'full'}; measured in "
        f"{sum(study.seconds.values()):.0f} s",
        "",
        "![error against time](accuracy.png)",
        "",
    ]
    for fam in all_families():
        rows = study.family(fam)
        if not rows and not any(s.family == fam for s in study.skipped):
            continue
        lines += [f"## {fam}", ""]
        if rows:
            lines += ["| setting | reference | error | time | ★ | note |", "|---|---|---:|---:|:-:|---|"]
            for r in rows:
                lines.append(f"| {r.knob} | {r.reference} | {_fmt(r.error)} {r.error_unit} ({r.metric}) | "
                             f"{_fmt(r.seconds)} s / {r.time_unit} | {'★' if r.pareto else ''} | {r.note} |")
            lines.append("")
        for s in study.skipped:
            if s.family == fam:
                lines += [f"*Skipped:* {s.reason}", ""]
    lines += [
        "## references",
        "",
        "- ephemeris: JPL DE421 through Skyfield with the `skyfield-data` files (offline), topocentric",
        "  apparent place; refraction rows against Skyfield's refraction at 10 °C, 1010 mbar.",
        "- directions: the per-cell result is the reference for per-tile and coarse-grid directions.",
        "- air mass: Kasten & Young (1989), Applied Optics 28, 4735, approximation formula.",
        "- atmosphere: USNO Circular 171 (Janiczek & DeYoung 1987) clear-sky direct beam.",
        "- moon: Allen, Astrophysical Quantities (1973), phase law on V(0) = −12.73, K&S (1991) Eq. 8.",
        "- twilight: AMS Glossary of Meteorology, civil and astronomical twilight illuminances.",
        "- normals: analytic surfaces (exact gradients), gdaldem, PROJ geodesics.",
        "- shadows: a brute-force ray march from every cell (¼-cell steps, unlimited distance).",
        "- precision: the float64 computation; the float32 raster before it is written.",
        "",
        "Reproduce: `geoillum accuracy --out outputs/accuracy` (full, a few minutes) or add `--quick`.",
        "",
    ]
    return "\n".join(lines)


def plot(study: Study, path) -> pathlib.Path:
    """Log-log error against time, one panel per family, the Pareto front marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

    fams = [f for f in all_families() if study.family(f)]
    ncol = 3
    nrow = max(1, -(-len(fams) // ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.9 * nrow), squeeze=False)
    for ax in axes.ravel()[len(fams):]:
        ax.axis("off")
    for ax, fam in zip(axes.ravel(), fams):
        rows = study.family(fam)
        errs = np.array([r.error for r in rows], dtype=np.float64)
        secs = np.array([r.seconds for r in rows], dtype=np.float64)
        pos = errs[errs > 0]
        floor = (pos.min() / 10.0) if pos.size else 1e-6
        e_plot = np.where(errs > 0, errs, floor)
        s_plot = np.where(secs > 0, secs, np.min(secs[secs > 0]) / 10.0 if np.any(secs > 0) else 1e-9)
        pareto = np.array([r.pareto for r in rows])
        ref = np.array([not r.candidate for r in rows])
        groups = np.array([r.group for r in rows])
        colours = dict(zip(dict.fromkeys(groups), ("tab:red", "tab:purple", "tab:green", "tab:orange")))
        other = ~pareto & ~ref
        ax.scatter(s_plot[other], e_plot[other], c="tab:gray", s=28, label="setting")
        if ref.any():
            ax.scatter(s_plot[ref], e_plot[ref], c="tab:blue", marker="s", s=28, label="reference (cost only)")
        for g, col in colours.items():
            on = pareto & (groups == g)
            ax.scatter(s_plot[on], e_plot[on], c=col, marker="*", s=110, label=f"Pareto front {g}".strip())
            order = np.argsort(s_plot[on])
            ax.plot(s_plot[on][order], e_plot[on][order], c=col, lw=1, alpha=0.6)
        for x, y, r in zip(s_plot, e_plot, rows):
            label = r.knob.replace(f"{fam} ", "").split(" [")[0][:34]
            ax.annotate(label, (x, y), fontsize=6.5, xytext=(3, 2),
                        textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis, v in ((ax.xaxis, s_plot), (ax.yaxis, e_plot)):
            narrow = np.log10(v.max() / v.min()) < 1.0 if v.size else False
            # within one decade matplotlib labels crowded minor ticks: label 1-2-5 instead
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)) if narrow else LogLocator(subs="auto"))
            axis.set_minor_formatter(FormatStrFormatter("%.3g") if narrow else NullFormatter())
        if len(colours) > 1:
            ax.legend(fontsize=6, loc="best")
        ax.set_title(fam)
        ax.set_xlabel(f"time [s / {rows[0].time_unit}]", fontsize=8)
        floor_note = " (0 drawn at floor)" if (errs == 0).any() else ""
        ax.set_ylabel(f"error [{rows[0].error_unit}, {rows[0].metric}]{floor_note}",
                      fontsize=8)
        ax.grid(True, which="both", alpha=0.25)
    axes.ravel()[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"geoillum accuracy vs time ({'quick' if study.quick else 'full'}) — {study.machine.get('cpu', '')}",
                 fontsize=10)
    fig.tight_layout()
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path


def write_report(study: Study, out_dir, *, command: str | None = None) -> tuple[pathlib.Path, pathlib.Path]:
    """Write ``accuracy.md`` and ``accuracy.png`` under ``out_dir`` (atomically: temp + rename)."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png = plot(study, out / "accuracy.png")
    md = out / "accuracy.md"
    tmp = md.with_name(f".{md.name}.tmp")
    tmp.write_text(markdown(study, command=command), encoding="utf-8")
    tmp.replace(md)
    return md, png


def main(argv=None) -> int:  # pragma: no cover - convenience: python -m geoillum.accuracy.study
    from ..cli import main as cli_main

    return cli_main(["accuracy"] + list(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
