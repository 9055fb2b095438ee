"""The ``geoillum`` command line: a thin layer that parses arguments and calls the library.

Each subcommand lives in its own module with two functions, ``add_parser(subparsers)`` and
``run(args) -> int``.  User errors (:class:`geoillum.errors.GeoillumError`) print one message
and exit with code 2, without a traceback; any other exception is a bug: its traceback and a
line asking for a report, exit code 1; a :class:`geoillum.errors.GeoillumWarning` prints
as one line ``geoillum CMD: warning: MESSAGE`` when it is issued (every time, never deduplicated).
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from ..errors import GeoillumError, GeoillumWarning
from ._argv import join_negative_values
from .signals import exit_code, terminate_as_interrupt

#: subcommand name -> module (relative to this package); one list, used for the parser
SUBCOMMANDS = {
    "point": ".point",
    "info": ".info",
    "run": ".run",
    "validate": ".run",
    "preview": ".preview",
    "accuracy": ".accuracy",
    "almanac": ".almanac",
    "presets": ".presets",
}


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="geoillum",
        description="Natural light (Sun, Moon, stars) on terrain, after Undeger's illumination model.",
    )
    parser.add_argument("--version", action="version", version=f"geoillum {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    seen = set()
    for name, modname in SUBCOMMANDS.items():
        if modname in seen:
            continue
        try:
            mod = importlib.import_module(modname, __name__)
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name and exc.name.startswith(__name__):
                continue
            raise
        seen.add(modname)
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(join_negative_values(argv, parser, SUBCOMMANDS))  # `--step -15min` reaches our checks
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)  # a usage error: help on stderr, exit 2
        print(f"geoillum: error: no COMMAND given; choose one of: {', '.join(SUBCOMMANDS)}", file=sys.stderr)
        return 2
    with warnings.catch_warnings(), terminate_as_interrupt():  # SIGTERM/SIGHUP unwind like Ctrl-C
        warnings.simplefilter("always", GeoillumWarning)
        warnings.showwarning = _warning_printer(args.command, warnings.showwarning)
        return _call(args)


def _warning_printer(command: str, fallback):
    """A ``warnings.showwarning`` that prints a GeoillumWarning as one line on stderr."""

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, GeoillumWarning):
            print(f"geoillum {command}: warning: {message}", file=sys.stderr, flush=True)
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


def _call(args) -> int:
    try:
        return int(args.func(args) or 0)
    except GeoillumError as exc:
        print(f"geoillum {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP (.signals.Terminated)
        print(f"geoillum {args.command}: interrupted; complete outputs were kept, rerun to resume",
              file=sys.stderr)
        return exit_code(exc)
    except BrokenPipeError:  # the reader of stdout went away (`| head`): not a bug, stop quietly
        return _stdout_gone()
    except Exception:  # not a user mistake: a bug, shown in full
        return _report_bug(args.command)


def _stdout_gone() -> int:
    """Point stdout at /dev/null (so the exit flush cannot fail again); 141 = 128 + SIGPIPE, as a shell reports it."""
    import os

    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (captured)
        pass
    return 141


def _report_bug(command: str) -> int:
    """Print the traceback and how to report it; exit code 1 (2 is for user mistakes)."""
    import traceback

    from .. import __version__

    traceback.print_exc()
    print(f"geoillum {command}: this is a bug in geoillum {__version__}; please report it with the "
          "command line and the traceback above", file=sys.stderr)
    return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
