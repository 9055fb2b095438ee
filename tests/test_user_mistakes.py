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


# --------------------------------------------------------------------------- 1. no traceback
def test_a_non_user_exception_is_a_bug_with_traceback_and_exit_1(capsys, monkeypatch):
    import geoillum.cli.point as point_cli

    def broken(args):
        raise ZeroDivisionError("oops")

    monkeypatch.setattr(point_cli, "run", broken)
    rc, _, err = run_cli(capsys, ["point"])
    assert rc == 1
    assert "Traceback" in err and "ZeroDivisionError: oops" in err
    assert err.splitlines()[-1] == (f"geoillum point: this is a bug in geoillum {geoillum.__version__}; please "
                                    "report it with the command line and the traceback above")


def test_binary_csv_is_refused_naming_the_file(capsys, tmp_path):
    path = tmp_path / "places.csv"
    path.write_bytes(b"\xff\xfe\x00\x89PNG\x00\xee" * 50)
    refused(capsys, ["point", "--csv", path], "--csv", str(path), "not a text CSV file", "UTF-8")


def test_csv_that_is_a_folder_is_refused(capsys, tmp_path):
    refused(capsys, ["point", "--csv", tmp_path], "--csv", str(tmp_path), "is a folder")


def test_csv_from_a_named_pipe_is_read_and_a_wait_is_said(capsys, tmp_path, monkeypatch):
    import os
    import threading

    import geoillum.userfiles as userfiles

    monkeypatch.setattr(userfiles, "PIPE_WAIT_S", 0.05)
    fifo = tmp_path / "rows.csv"
    os.mkfifo(fifo)

    def writer():
        import time

        time.sleep(0.5)
        with open(fifo, "w") as fh:
            fh.write("time,lat,lon\n2026-12-24T22:00:00Z,45.5,7.25\n")

    t = threading.Thread(target=writer)
    t.start()
    rc, out, err = run_cli(capsys, ["point", "--csv", fifo, "--json"])
    t.join()
    assert rc == 0, err
    assert len(out.splitlines()) == 1
    (line,) = warning_lines(err, "point")
    assert str(fifo) in line and "named pipe" in line and "waiting" in line


def test_dem_that_is_a_named_pipe_is_refused_without_hanging(capsys, tmp_path):
    import os

    fifo = tmp_path / "dem.tif"
    os.mkfifo(fifo)
    refused(capsys, ["info", fifo], str(fifo), "named pipe", "save it to a file")


@pytest.mark.parametrize("kind", ["folder", "binary"])
def test_config_that_is_a_folder_or_binary_is_refused(capsys, tmp_path, kind):
    path = tmp_path / "run.yaml"
    if kind == "folder":
        path.mkdir()
        needle = "is a folder, not a config file"
    else:
        path.write_bytes(b"dem: \xff\xfe\x00\xee\n" * 20)
        needle = "not a text config file"
    for command in ("validate", "run"):
        refused(capsys, [command, path], str(path), needle)
