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
    said, real_warn = threading.Event(), userfiles.warn

    def warn(message):
        real_warn(message)
        said.set()

    monkeypatch.setattr(userfiles, "warn", warn)

    def writer():  # writes once the reader has said it waits, however slowly the CLI started
        said.wait(timeout=300)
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


# --------------------------------------------------------------------------- 2. no silent acceptance
PLACE = ["--lat", "46.5", "--lon", "8.0"]
T0 = ["--time", "2026-06-21T10:00:00Z"]


def write_config(tmp_path, times: str, *, extra: str = "", name: str = "run.yaml"):
    """A small valid config (builtin DEM) with ``times`` (YAML, one line) and ``extra`` lines."""
    path = tmp_path / name
    path.write_text(f"dem: builtin:jacksboro\ntimes: {times}\n{extra}output:\n  path: {tmp_path / 'out.exr'}\n")
    return path


@pytest.mark.parametrize("lon", ["400", "-200", "360.5", "-180.01", "nan"])
def test_longitude_outside_minus_180_to_360_is_refused(capsys, lon):
    refused(capsys, ["point", "--lat", "46.5", f"--lon={lon}", *T0], "--lon", "[-180, 180]")


def test_longitude_above_180_is_read_in_the_0_360_convention_with_a_warning(capsys):
    rc, out, err = run_cli(capsys, ["point", "--lat", "46.5", "--lon", "190", *T0, "--json"])
    assert rc == 0
    assert warning_lines(err, "point") == ["geoillum point: warning: --lon 190 read as -170 (0–360° convention)"]
    rc, want, _ = run_cli(capsys, ["point", "--lat", "46.5", "--lon", "-170", *T0, "--json"])
    assert out == want
    for lon in ("180", "-180"):  # the edges of [-180, 180] are silent
        rc, _, err = run_cli(capsys, ["point", "--lat", "46.5", f"--lon={lon}", *T0])
        assert rc == 0 and err == ""


def test_csv_longitudes_follow_the_same_rule(capsys, tmp_path):
    good = tmp_path / "good.csv"
    good.write_text("time,lat,lon\n2026-06-21T10:00Z,46,190\n2026-06-21T10:00Z,46,350\n2026-06-21T10:00Z,46,8\n")
    rc, out, err = run_cli(capsys, ["point", "--csv", good, "--json"])
    assert rc == 0 and len(out.splitlines()) == 3
    (line,) = warning_lines(err, "point")  # one warning for the file, not one per row
    assert "column 'lon'" in line and "190 read as -170" in line and "1 more" in line
    bad = tmp_path / "bad.csv"
    bad.write_text("time,lat,lon\n2026-06-21T10:00Z,46,8\n2026-06-21T10:00Z,46,400\n")
    refused(capsys, ["point", "--csv", bad], str(bad), "line 3", "column 'lon'", "400")


def test_api_longitudes_follow_the_same_rule():
    from geoillum.errors import InputError

    with pytest.raises(InputError, match=r"longitude must be an east longitude within \[-180, 180\]"):
        geoillum.illuminate_point("2026-06-21T10:00:00Z", 46.5, 400.0)
    with pytest.warns(GeoillumWarning, match="longitude 190 read as -170"):
        ds = geoillum.illuminate_point("2026-06-21T10:00:00Z", 46.5, 190.0)
    assert float(ds["longitude_deg"][0]) == -170.0


@pytest.mark.parametrize("offset", ["+25:00", "+15:00", "-13:00", "+14:30"])
def test_utc_offset_not_in_use_is_refused_in_point(capsys, offset):
    refused(capsys, ["point", *PLACE, "--time", f"2026-06-21T10:00{offset}"], "--time", offset,
            "UTC offsets in use lie within −12:00…+14:00")
    refused(capsys, ["point", *PLACE, *T0, "--until", f"2026-06-21T12:00{offset}"], "--until", offset)
    for ok in ("+14:00", "-12:00", "+05:45"):  # the offsets in use are accepted silently
        rc, _, err = run_cli(capsys, ["point", *PLACE, "--time", f"2026-06-21T10:00{ok}"])
        assert rc == 0 and err == ""


def test_utc_offset_not_in_use_is_refused_in_config(capsys, tmp_path):
    cfg = write_config(tmp_path, "[2026-06-21T10:00:00+25:00]")
    refused(capsys, ["validate", cfg], "times.0 (line 2)", "+25:00", "UTC offsets in use")
    cfg = write_config(tmp_path, "{start: 2026-06-21T10:00, end: 2026-06-21T12:00, step: 1h, timezone: '+15:00'}")
    refused(capsys, ["validate", cfg], "times.timezone (line 2)", "+15:00", "UTC offsets in use")


def test_leap_second_is_read_as_the_next_minute_with_a_warning(capsys, tmp_path):
    rc, out, err = run_cli(capsys, ["point", *PLACE, "--time", "2016-12-31T23:59:60Z", "--json"])
    assert rc == 0
    assert '"time_utc": "2017-01-01T00:00:00Z"' in out
    (line,) = warning_lines(err, "point")
    assert "--time" in line and "23:59:60" in line and "leap second" in line and "2017-01-01T00:00:00Z" in line
    cfg = write_config(tmp_path, "[2016-12-31T23:59:60Z, 2017-01-01T01:00:00Z]")
    rc, _, err = run_cli(capsys, ["validate", cfg])
    assert rc == 0
    (leap,) = [ln for ln in warning_lines(err, "validate") if "leap second" in ln]
    assert leap.startswith("geoillum validate: warning: times: ")


@pytest.mark.parametrize("when", ["10000-01-01T00:00Z", "99999-06-01T00:00Z", "-4713-01-01T00:00Z",
                                  "-99999-01-01T00:00Z"])
def test_year_outside_minus_4712_to_9999_is_refused(capsys, tmp_path, when):
    refused(capsys, ["point", *PLACE, f"--time={when}"], "--time", when, "-4712..9999")
    refused(capsys, ["validate", write_config(tmp_path, f"['{when}']")], "times.0 (line 2)", "-4712..9999")
    for ok in ("-4712-01-01T12:00Z", "9999-12-31T23:59:59Z"):  # the first and last years are read
        rc, _, err = run_cli(capsys, ["point", *PLACE, f"--time={ok}", "--json"])
        assert rc == 0 and "Traceback" not in err, err


def test_date_outside_1950_2050_warns_once_with_the_measured_accuracy(capsys, tmp_path):
    rc, out, err = run_cli(capsys, ["point", *PLACE, "--time", "1700-06-21T00:00Z", "--until",
                                    "1700-06-23T00:00Z", "--step", "1h"])
    assert rc == 0
    (line,) = warning_lines(err, "point")  # one per command, not one per row (49 rows)
    assert "1950–2050" in line and "DE421" in line and "ERFA" in line and "0.02°" in line and "0.22°" in line
    assert "49 of 49" in line
    rc, _, err = run_cli(capsys, ["validate", write_config(tmp_path, "{start: 2100-01-01T00:00Z, "
                                                           "end: 2100-01-02T00:00Z, step: 1h}")])
    assert rc == 0
    assert len([ln for ln in warning_lines(err, "validate") if "1950–2050" in ln]) == 1
    rc, _, err = run_cli(capsys, ["point", *PLACE, "--time", "1950-01-01T00:00Z", "--until", "2050-12-31T00:00Z",
                                  "--step", "3650d"])
    assert rc == 0 and err == ""  # inside 1950–2050: silent


def test_far_date_accuracy_that_the_warning_states_is_measured_against_erfa():
    """The warning's numbers: max error of the geocentric apparent Sun and Moon against ERFA
    (epv00 + aberration, moon98; precession-nutation IAU 2006/2000A) at TT."""
    import erfa
    import numpy as np

    from geoillum.astro.ephemeris import FAR_ERROR_DEG, compute_ephemeris
    from geoillum.astro.timescale import julian_date

    def unit(v):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    def sep_deg(ra, dec, ref):
        ours = np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], -1)
        return np.degrees(np.arctan2(np.linalg.norm(np.cross(ours, ref), axis=-1), np.sum(ours * ref, -1)))

    rng = np.random.default_rng(12)
    for span, (y0, y1) in (("1600-2500", (1600, 2500)), ("year 0", (-5, 5))):
        jd_ut = rng.uniform(float(julian_date(y0, 1, 1)), float(julian_date(y1, 1, 1)), 2000)
        eph = compute_ephemeris(jd_ut, delta_t=True)
        d2 = eph.jd_ephemeris - 2400000.5
        with pytest.warns(erfa.ErfaWarning) if y0 < 1900 else _nothing():
            pvh, pvb = erfa.epv00(2400000.5, d2)
        v_c = pvb["v"] / 173.1446326846693  # [c]
        sun = erfa.ab(unit(-pvh["p"]), v_c, np.linalg.norm(pvh["p"], axis=-1), np.sqrt(1 - np.sum(v_c ** 2, -1)))
        npb = erfa.pnm06a(2400000.5, d2)
        sun = np.einsum("...ij,...j->...i", npb, sun)
        moon = unit(np.einsum("...ij,...j->...i", npb, erfa.moon98(2400000.5, d2)["p"]))
        sun_max, moon_max = FAR_ERROR_DEG[span]
        assert sep_deg(eph.sun_ra_rad, eph.sun_dec_rad, sun).max() <= sun_max, span
        assert sep_deg(eph.moon_ra_rad, eph.moon_dec_rad, moon).max() <= moon_max, span


def _nothing():
    import contextlib

    return contextlib.nullcontext()


@pytest.mark.parametrize("bad", ["2026-02-30T00:00Z", "2026-13-01T00:00Z", "yesterday", "2026-06-21T25:00Z"])
def test_one_bad_time_is_worded_the_same_by_point_run_and_preview(capsys, tmp_path, bad):
    from geoillum.errors import InputError
    from geoillum.io.preview_stack import parse_time_utc

    point = refused(capsys, ["point", *PLACE, "--time", bad], "--time", bad)
    run = refused(capsys, ["run", write_config(tmp_path, f"['{bad}']")], "times.0 (line 2)", bad)
    with pytest.raises(InputError) as preview:
        parse_time_utc(bad)
    reason = point.strip().split("--time: ", 1)[1]
    assert reason.startswith(f"cannot parse {bad!r}: ")
    assert run.strip().splitlines()[-1].split("times.0 (line 2): ", 1)[1] == reason
    assert str(preview.value) == f"--time: {reason}"


def _stop_at_compute(monkeypatch, capsys, seen: list):
    """Make the point chain record the stderr printed so far, then stop with a user error."""
    import geoillum.pipeline.point as point_mod
    from geoillum.errors import InputError

    def fake(*args, **kwargs):
        seen.append(capsys.readouterr().err)
        raise InputError("stopped by the test before computing")

    monkeypatch.setattr(point_mod, "illuminate_jd", fake)


def test_many_rows_are_warned_with_their_count_before_computing(capsys, monkeypatch):
    seen: list = []
    _stop_at_compute(monkeypatch, capsys, seen)
    rc, _, _ = run_cli(capsys, ["point", *PLACE, "--time", "2026-01-01T00:00Z", "--until", "2026-04-01T00:00Z",
                                "--step", "1min"])
    assert rc == 2 and len(seen) == 1
    (line,) = warning_lines(seen[0], "point")
    assert "129,601 rows" in line and "--step 1min" in line


def test_rows_beyond_the_hard_cap_are_refused_with_the_reason_and_the_way_out(capsys, monkeypatch):
    seen: list = []
    _stop_at_compute(monkeypatch, capsys, seen)
    err = refused(capsys, ["point", *PLACE, "--time", "2000-01-01T00:00Z", "--until", "2030-01-01T00:00Z",
                           "--step", "1min"], "--step", "15,779,521 rows", "larger --step", "geoillum run")
    assert seen == [] and "stopped by the test" not in err


def test_long_requests_show_progress_on_stderr(capsys, monkeypatch):
    import itertools

    import geoillum.cli.point as point_cli

    ticks = itertools.count(0.0, 6.0)  # each chunk "takes" 6 s
    monkeypatch.setattr(point_cli, "CHUNK_ROWS", 10)
    monkeypatch.setattr(point_cli, "_clock", lambda: next(ticks))
    rc, out, err = run_cli(capsys, ["point", *PLACE, "--time", "2026-06-21T00:00Z", "--until", "2026-06-21T00:49Z",
                                    "--step", "1min"])
    assert rc == 0
    assert out.count("time (UTC)") == 1 and len(out.splitlines()) == 2 + 50  # one header for all chunks
    progress = [ln for ln in err.splitlines() if ln.startswith("geoillum point: ") and " rows (" in ln]
    assert [ln.split(" rows")[0] for ln in progress] == [f"geoillum point: {k} of 50" for k in (10, 20, 30, 40)]


def test_step_without_until_is_warned_as_ignored(capsys):
    rc, out, err = run_cli(capsys, ["point", *PLACE, *T0, "--step", "15min"])
    assert rc == 0 and len(out.splitlines()) == 3
    (line,) = warning_lines(err, "point")
    assert "--step" in line and "ignored without --until" in line


@pytest.mark.parametrize("extra", [["--lon", "8"], ["--until", "2026-06-21T12:00Z"], ["--elevation", "100"]])
def test_csv_with_place_or_time_arguments_is_refused(capsys, tmp_path, extra):
    f = tmp_path / "p.csv"
    f.write_text("time,lat,lon\n2026-06-21T10:00Z,46,8\n")
    refused(capsys, ["point", "--csv", f, *extra], "--csv", extra[0])


def test_negative_step_reaches_our_own_check(capsys):
    base = ["point", *PLACE, *T0, "--until", "2026-06-21T12:00Z"]
    err = refused(capsys, base + ["--step", "-15min"], "--step", "-15min", "must be positive")
    assert "expected one argument" not in err
    assert refused(capsys, base + ["--step=-15min"]) == err  # the same words as the = form


def test_negative_year_and_numbers_after_a_space_are_values(capsys):
    rc, out, err = run_cli(capsys, ["point", "--lat", "-33.9", "--lon", "-70.6", "--time", "-0500-03-01T12:00Z",
                                    "--json"])
    assert rc == 0, err
    assert '"time_utc": "-0500-03-01T12:00:00Z"' in out
    err = refused(capsys, ["point", *PLACE, *T0, "--elevation", "-99999"], "--elevation", "-99999")
    assert "expected one argument" not in err
    err = refused(capsys, ["point", "--lat", "46", "--lon", "-inf", *T0], "--lon")
    assert "expected one argument" not in err


def test_an_option_after_an_option_is_still_an_option(capsys):
    """The pre-pass joins only values that look negative: `--until --step 1h` is still a missing value."""
    from geoillum.cli import build_parser
    from geoillum.cli._argv import join_negative_values

    argv = ["point", "--until", "--step", "1h", "--lat", "-5", "--json", "--", "--time", "-1"]
    assert join_negative_values(argv, build_parser(), ["point"]) == [
        "point", "--until", "--step", "1h", "--lat=-5", "--json", "--", "--time", "-1"]


def _tiny_dem(path, n: int, *, nodata_every: int = 0):
    import numpy as np

    from badfiles import make_dem

    make_dem(path, n=n)
    if nodata_every:
        import rasterio

        with rasterio.open(path, "r+") as ds:
            z = ds.read(1)
            z[::nodata_every, :] = -9999.0
            z[:, ::nodata_every] = -9999.0
            ds.write(z.astype(np.float32), 1)
    return path


@pytest.mark.parametrize("n", [1, 2])
def test_dem_smaller_than_3x3_is_refused_before_a_run(capsys, tmp_path, n):
    dem = _tiny_dem(tmp_path / "tiny.tif", n)
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"dem: {dem}\ntimes: [2026-06-21T10:00:00Z]\noutput:\n  path: {tmp_path / 'out' / 's.exr'}\n")
    refused(capsys, ["run", cfg], str(dem), f"{n}×{n} cells", "3×3")
    assert not (tmp_path / "out").exists()
    rc, out, _ = run_cli(capsys, ["info", dem])  # info still describes the file
    assert rc == 0 and f"{n} x {n} cells" in out


def test_dem_without_a_3x3_block_of_valid_cells_is_refused(capsys, tmp_path):
    dem = _tiny_dem(tmp_path / "holes.tif", 12, nodata_every=2)  # valid cells only in 1×1 islands
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"dem: {dem}\ntimes: [2026-06-21T10:00:00Z]\noutput:\n  path: {tmp_path / 's.exr'}\n")
    refused(capsys, ["run", cfg], str(dem), "no 3×3 block of valid", "nodata")
    three = _tiny_dem(tmp_path / "three.tif", 3)  # exactly one full stencil: runs
    cfg.write_text(f"dem: {three}\ntimes: [2026-06-21T10:00:00Z]\noutput:\n  path: {tmp_path / 's.exr'}\n")
    rc, _, err = run_cli(capsys, ["run", cfg, "--no-progress"])
    assert rc == 0, err


@pytest.mark.parametrize("dem", ["builtin:jacksboro", "file"])
def test_bbox_crop_leaving_less_than_3x3_is_refused(capsys, tmp_path, dem):
    if dem == "file":
        dem = str(_tiny_dem(tmp_path / "dem.tif", 24))  # 3″ cells from 8.0°E, 46.5°N going south-east
        bboxes = ([8.0001, 46.4998, 8.0002, 46.4999], [8.0, 46.498, 8.0012, 46.5])  # inside one cell; 1×2 cells
    else:
        bboxes = ([-84.2, 36.6, -84.1999, 36.6001], [-84.2, 36.6, -84.199, 36.6005])
    for bbox in bboxes:
        cfg = tmp_path / "run.yaml"
        cfg.write_text(f"dem: {{path: '{dem}', bbox: {bbox}}}\ntimes: [2026-06-21T10:00:00Z]\n"
                       f"output:\n  path: {tmp_path / 's.exr'}\n")
        refused(capsys, ["run", cfg], dem, "bbox", "3×3")


def test_unknown_top_level_key_lists_the_top_level_keys(capsys, tmp_path):
    cfg = write_config(tmp_path, "[2026-06-21T10:00:00Z]", extra="scnee: {preset: planning}\n")
    err = refused(capsys, ["validate", cfg], "scnee (line 3)", "valid keys here: name, description, dem, times, "
                                                               "scene, output")
    assert "atmosphere" not in err  # not the scene's keys


def test_unknown_nested_key_lists_the_keys_of_its_section(capsys, tmp_path):
    cfg = tmp_path / "run.yaml"
    cfg.write_text("dem: {path: builtin:jacksboro, bboxx: [1, 2, 3, 4]}\n"
                   "times: {start: 2026-06-21T10:00Z, end: 2026-06-21T11:00Z, step: 1h, stpe: 2h}\n"
                   f"output:\n  path: {tmp_path / 's.exr'}\n  pth: x.exr\n")
    refused(capsys, ["validate", cfg], "dem.bboxx (line 1)", "valid keys here: path, crs, bbox",
            "times.stpe (line 2)", "start, end, step, timezone", "output.pth (line 5)", "path, layout")


PREVIEWS = "output:\n  path: {out}\n  previews:\n    enabled: true\n    times: {times}\n"


def _previews_config(tmp_path, times: str, preview_times: str):
    cfg = tmp_path / "run.yaml"
    cfg.write_text(f"dem: builtin:jacksboro\ntimes: {times}\n"
                   + PREVIEWS.format(out=tmp_path / "out" / "s.exr", times=preview_times))
    return cfg


@pytest.mark.parametrize("command", ["validate", "run"])
def test_preview_time_outside_the_run_is_refused(capsys, tmp_path, command):
    cfg = _previews_config(tmp_path, "{start: 2026-06-21T10:00Z, end: 2026-06-21T12:00Z, step: 1h}",
                           "[2026-06-21T11:20Z, 2027-01-01T00:00Z]")
    err = refused(capsys, [command, cfg], "output.previews.times.1 (line 7)", "2027-01-01T00:00:00Z",
                  "2026-06-21T10:00:00Z to 2026-06-21T12:00:00Z")
    assert "times.0" not in err  # 11:20 is within half a step (30 min) of 11:00
    assert not (tmp_path / "out").exists()
    if command == "run":  # a time within half a step of a timestep runs
        cfg = _previews_config(tmp_path, "[2026-06-21T10:00Z, 2026-06-21T22:00Z]", "[2026-06-21T15:59Z]")
        rc, _, err = run_cli(capsys, ["run", cfg, "--no-progress"])
        assert rc == 0, err
        assert (tmp_path / "out" / "s_previews" / "2026-06-21T10-00-00Z.png").exists()


def test_preview_time_outside_a_night_is_refused_before_terrain_work(capsys, tmp_path, monkeypatch):
    import geoillum.pipeline.job as job

    def no_terrain(*a, **k):
        raise AssertionError("terrain work started")

    monkeypatch.setattr(job, "prepare_terrain", no_terrain)
    cfg = _previews_config(tmp_path, "{night_of: 2026-06-21, step: 2h}", "[2026-06-25T01:00Z]")
    rc, _, err = run_cli(capsys, ["validate", cfg])
    assert rc == 0, err  # a night's times need the DEM's centre: the run checks them
    refused(capsys, ["run", cfg], "output.previews.times.0 (line 7)", "2026-06-25T01:00:00Z", "go from 2026-06-22")


def test_info_crs_that_pyproj_does_not_know_is_refused(capsys, tmp_path):
    dem = _tiny_dem(tmp_path / "dem.tif", 5)
    refused(capsys, ["info", dem, "--crs", "nonsense"], "--crs", "'nonsense'", "EPSG:4326")


def test_info_crs_ignored_for_a_dem_with_its_own_is_warned(capsys, tmp_path):
    dem = _tiny_dem(tmp_path / "dem.tif", 5)  # EPSG:4326
    rc, out, err = run_cli(capsys, ["info", dem, "--crs", "EPSG:32632"])
    assert rc == 0 and "EPSG:4326" in out
    (line,) = warning_lines(err, "info")
    assert "--crs EPSG:32632 is ignored" in line and str(dem) in line
    rc, _, err = run_cli(capsys, ["info", dem, "--crs", "EPSG:4326"])
    assert rc == 0 and err == ""


def test_a_closed_stdout_is_not_reported_as_a_bug():
    """`geoillum point ... | head -1`: the reader goes away; no traceback, no bug report."""
    import subprocess

    cmd = [sys.executable, "-m", "geoillum", "point", *PLACE, "--time", "2026-01-01T00:00Z", "--until",
           "2026-01-08T00:00Z", "--step", "1min", "--json"]  # 10 081 rows: two chunks, two writes
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().startswith(b'{"time_utc"')
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "bug" not in err
