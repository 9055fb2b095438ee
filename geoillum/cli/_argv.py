"""An argv pre-pass: ``--step -15min`` reaches geoillum's own validation, like ``--step=-15min``.

argparse reads a token that starts with ``-`` as an option, so ``--step -15min`` or
``--time -0500-01-01T00:00Z`` fail with "expected one argument", which hides the real reason
("--step must be positive").  :func:`join_negative_values` rewrites ``--opt -VALUE`` to
``--opt=-VALUE`` for the options of the chosen subcommand that take a value, when the value
looks like a negative number, date or duration (``-5``, ``-.5``, ``-15min``, ``-inf``).
"""
from __future__ import annotations

import argparse
import re

#: a value, not an option: a minus sign then a digit, a decimal point and digit, inf or nan
_NEGATIVE_VALUE = re.compile(r"^-(?:\d|\.\d|inf|nan)", re.IGNORECASE)


def value_options(parser: argparse.ArgumentParser, command: str | None) -> set[str]:
    """The long option strings of ``command`` (and of the top level) that take a value."""
    parsers = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            parsers.append(action.choices[command])
    return {opt for p in parsers for a in p._actions if a.nargs != 0
            for opt in a.option_strings if opt.startswith("--")}


def join_negative_values(argv: list[str], parser: argparse.ArgumentParser,
                         commands) -> list[str]:
    """``argv`` with ``--opt -VALUE`` written ``--opt=-VALUE`` (see the module docstring)."""
    command = next((a for a in argv if a in commands), None)
    takes_value = value_options(parser, command)
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            out.extend(argv[i:])
            break
        if tok in takes_value and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out
