"""Issue 12, "nothing lost, nothing silent": a user mistake is refused (exit 2, one line that
names the argument, key or file, no traceback) or accepted with one warning line that says what
was assumed; anything else that escapes is a bug (traceback + a report line, exit 1).

Every test runs the CLI in-process through :func:`geoillum.cli.main`.
"""
from __future__ import annotations

import sys

import pytest

import geoillum
from geoillum.cli import main
from geoillum.errors import GeoillumWarning, warn


def run_cli(capsys, args):
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def refused(capsys, args, *needles):
    """Run, expect exit 2 with one error line naming every needle, no traceback; return stderr."""
    rc, _, err = run_cli(capsys, args)
    assert rc == 2, err
    assert "Traceback" not in err, err
    assert err.startswith(f"geoillum {args[0]}: error: "), err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


def warning_lines(err: str, command: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith(f"geoillum {command}: warning: ")]


# --------------------------------------------------------------------------- 0. the warning channel
def test_warning_is_one_line_printed_when_issued_and_never_deduplicated(capsys, monkeypatch):
    import geoillum.cli.point as point_cli

    def fake_run(args):
        for i in range(3):
            warn("the same words")  # same text, same line: must print three times
            print(f"step {i}", file=sys.stderr)
        return 0

    monkeypatch.setattr(point_cli, "run", fake_run)
    rc, _, err = run_cli(capsys, ["point"])
    assert rc == 0
    assert err.splitlines() == [line for i in range(3) for line in
                                ("geoillum point: warning: the same words", f"step {i}")]


def test_warn_issues_a_geoillum_warning_for_api_callers():
    with pytest.warns(GeoillumWarning, match="assumed"):
        warn("assumed something")
    assert issubclass(GeoillumWarning, UserWarning)
