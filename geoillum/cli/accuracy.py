"""``geoillum accuracy [--quick] [--out DIR] [--only FAMILY ...]``: the accuracy study.

Measures every accuracy knob against a reference beside its time on the machine at hand and
writes ``DIR/accuracy.md`` (the table) and ``DIR/accuracy.png`` (error against time, Pareto
front marked).  See :mod:`geoillum.accuracy.study`.
"""
from __future__ import annotations

import sys

from ..errors import InputError

DEFAULT_OUT = "outputs/accuracy"


def add_parser(subparsers):
    from ..accuracy.study import FAMILIES

    p = subparsers.add_parser(
        "accuracy", help="measure what each accuracy knob buys and costs (report + plot)",
        description="Measure every accuracy knob against a reference (DE421, published tables, gdaldem, "
                    "a brute-force ray march, float64) beside its time, here and now; write accuracy.md "
                    "and accuracy.png.")
    p.add_argument("--quick", action="store_true", help="smaller samples and rasters (about a minute)")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--only", nargs="+", metavar="FAMILY", default=None,
                   help=f"measure only these families: {', '.join(repr(f) for f in FAMILIES)}")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    import pathlib

    from ..accuracy.study import all_families, run_study, write_report

    fams = None
    if args.only:
        bad = [f for f in args.only if f not in all_families()]
        if bad:
            raise InputError(f"--only: unknown family {bad[0]!r}; choose from {', '.join(repr(f) for f in all_families())}")
        fams = list(args.only)
    out = pathlib.Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file; give a folder (it is created when missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {str(out)!r}: cannot create the folder ({exc.strerror}); "
                         f"pick a writable path") from None

    def progress(msg):
        if not args.quiet:
            print(f"geoillum accuracy: {msg}", file=sys.stderr, flush=True)

    study = run_study(quick=args.quick, families=fams, progress=progress)
    cmd = "geoillum accuracy" + (" --quick" if args.quick else "") + (f" --only {' '.join(repr(f) for f in fams)}"
                                                                      if fams else "")
    md, png = write_report(study, out, command=cmd)
    print(f"{md}\n{png}")
    for s in study.skipped:
        print(f"skipped ({s.family}): {s.reason}", file=sys.stderr)
    return 0
