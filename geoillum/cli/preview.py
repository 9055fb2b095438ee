"""``geoillum preview STACK``: 3-D preview pictures of a finished stack.

One PNG per selected timestep (terrain in 3-D coloured by log10 lux, Sun/Moon arrows) and,
for more than one timestep, a contact sheet (and, with ``--gif``, an animated GIF).
pyvista is imported only when the command runs, so building the parser stays light.
"""
from __future__ import annotations

import argparse
import pathlib


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``preview`` subcommand."""
    p = subparsers.add_parser(
        "preview",
        help="render 3-D preview PNGs (and a contact sheet) of a finished stack",
        description=(
            "Render the terrain of a finished stack in 3-D, coloured by log10 illuminance, "
            "with arrows toward the Sun and the Moon: one PNG per timestep and a contact "
            "sheet. A source below the horizon gets no arrow, only a note."
        ),
    )
    p.add_argument("stack", metavar="STACK",
                   help="finished stack written by `geoillum run` (EXR file, folder or glob)")
    p.add_argument("--time", dest="times", action="append", metavar="T", default=None,
                   help="ISO 8601 UTC time to preview (e.g. 2026-06-21T12:00Z), matched to the "
                        "nearest stack time; repeat for several; default: all times")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: <stem>_previews/ beside the stack)")
    p.add_argument("--exaggeration", type=_positive_float, default=2.0, metavar="F",
                   help="vertical exaggeration (default: 2)")
    p.add_argument("--variable", default="total.lux", metavar="NAME",
                   help="illuminance variable to colour by (default: total.lux)")
    p.add_argument("--gif", action="store_true",
                   help="also write an animated GIF of the selected timesteps")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run ``geoillum preview``; returns the exit code (0)."""
    from ..io.preview_stack import preview_stack

    paths = preview_stack(
        pathlib.Path(args.stack),
        None if args.out is None else pathlib.Path(args.out),
        times=args.times,
        vertical_exaggeration=args.exaggeration,
        lux_var=getattr(args, "variable", "total.lux"),
        gif=bool(getattr(args, "gif", False)),
    )
    for path in paths:
        print(path)
    return 0
