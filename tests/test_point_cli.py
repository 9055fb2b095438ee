"""``geoillum point`` end to end through :func:`geoillum.cli.main`: JSON keys, ranges, CSV,
offsets, and bad input (exit code 2, one line naming the problem, no traceback)."""
from __future__ import annotations

import json

import pytest

from geoillum.cli import main
from geoillum.config.options import OPTIONS, PRESETS
from geoillum.pipeline.point import illuminate_point

EXPECTED_KEYS = [
    "time_utc", "julian_date",
    "sun.altitude_deg", "sun.azimuth_deg", "sun.distance_au", "sun.extraterrestrial_lux", "sun.normal_lux",
    "sun.horizontal_lux",
    "moon.altitude_deg", "moon.azimuth_deg", "moon.distance_km", "moon.phase_angle_deg", "moon.illuminated_fraction",
    "moon.bright_limb", "moon.extraterrestrial_lux", "moon.normal_lux", "moon.horizontal_lux",
    "stars.extraterrestrial_lux", "stars.normal_lux", "stars.horizontal_lux",
    "sky.horizontal_lux",  # issue 15: the sky/twilight term, so that the columns add up to the total
    "total_horizontal_lux",
]
BASE = ["point", "--lat", "45.5", "--lon", "7.25", "--time", "2026-12-24T22:00:00Z"]


def run_cli(capsys, args):
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def json_rows(out):
    return [json.loads(line) for line in out.splitlines() if line.strip()]


def flatten(row):
    flat = {}
    for k, v in row.items():
        if isinstance(v, dict):
            flat.update({f"{k}.{n}": vv for n, vv in v.items()})
        else:
            flat[k] = v
    return flat


# --------------------------------------------------------------------------- JSON
def test_json_keys_exactly_as_the_issue_lists(capsys):
    rc, out, err = run_cli(capsys, BASE + ["--json"])
    assert rc == 0 and err == ""
    (row,) = json_rows(out)
    assert set(row) == {"time_utc", "julian_date", "sun", "moon", "stars", "sky", "total_horizontal_lux"}
    assert list(flatten(row)) == EXPECTED_KEYS
    assert row["time_utc"] == "2026-12-24T22:00:00Z"
    assert row["moon"]["bright_limb"] in ("left", "right")
    for k, v in flatten(row).items():
        if k not in ("time_utc", "moon.bright_limb"):
            assert isinstance(v, float), k


def test_json_values_match_the_library(capsys):
    rc, out, _ = run_cli(capsys, BASE + ["--json", "--option", "moon.parallax=true"])
    assert rc == 0
    flat = flatten(json_rows(out)[0])
    ds = illuminate_point("2026-12-24T22:00:00Z", 45.5, 7.25, options={"moon.parallax": True})
    for k in EXPECTED_KEYS:
        want = ds[k].values[0]
        assert flat[k] == (want.item() if hasattr(want, "item") else want), k


def test_time_range_with_step(capsys):
    rc, out, _ = run_cli(capsys, ["point", "--lat", "-33.9", "--lon", "18.4", "--time", "2026-06-21T00:00:00Z",
                                  "--until", "2026-06-21T01:00:00Z", "--step", "15min", "--json"])
    assert rc == 0
    rows = json_rows(out)
    assert [r["time_utc"] for r in rows] == [f"2026-06-21T00:{m:02d}:00Z" for m in (0, 15, 30, 45)] + [
        "2026-06-21T01:00:00Z"]
    jds = [r["julian_date"] for r in rows]
    assert all(abs((b - a) * 1440 - 15) < 1e-6 for a, b in zip(jds, jds[1:]))


def test_time_with_offset(capsys):
    rc, out, _ = run_cli(capsys, ["point", "--lat", "45.5", "--lon", "7.25", "--time", "2026-12-24T23:00:00+01:00",
                                  "--json"])
    assert rc == 0
    rc2, out2, _ = run_cli(capsys, BASE + ["--json"])
    a, b = json_rows(out)[0], json_rows(out2)[0]
    assert a["time_utc"] == "2026-12-24T22:00:00Z"
    assert a["julian_date"] == pytest.approx(b["julian_date"], abs=1e-3 / 86400)
    assert a["sun"]["altitude_deg"] == pytest.approx(b["sun"]["altitude_deg"], abs=1e-6)


def test_csv_file(capsys, tmp_path):
    f = tmp_path / "places.csv"
    f.write_text("time,lat,lon,elevation_m\n"
                 "2026-12-24T22:00:00Z,45.5,7.25,1200\n"
                 "2026-12-25T06:00:00+01:00,-89.9,-179.5,\n"
                 "1600-03-01T12:00:00Z,0,180,0\n")
    rc, out, err = run_cli(capsys, ["point", "--csv", str(f), "--json"])
    assert rc == 0, err
    rows = json_rows(out)
    assert [r["time_utc"] for r in rows] == ["2026-12-24T22:00:00Z", "2026-12-25T05:00:00Z", "1600-03-01T12:00:00Z"]
    ds = illuminate_point(["2026-12-24T22:00:00Z"], 45.5, 7.25, elevation_m=1200.0)
    assert rows[0]["sun"]["altitude_deg"] == pytest.approx(float(ds["sun.altitude_deg"][0]), abs=1e-12)


def test_table_output(capsys):
    rc, out, err = run_cli(capsys, BASE)
    assert rc == 0 and err == ""
    lines = out.splitlines()
    assert len(lines) == 3 and "total lx" in lines[0] and "2026-12-24T22:00:00Z" in lines[2]


# --------------------------------------------------------------------------- bad input
def assert_user_error(rc, out, err, *needles):
    assert rc == 2
    assert "Traceback" not in err and "Traceback" not in out
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("geoillum point: error: "), lines[0]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.mark.parametrize("lat", ["91", "-90.5", "nan"])
def test_latitude_outside_range(capsys, lat):
    rc, out, err = run_cli(capsys, ["point", "--lat", lat, "--lon", "0", "--time", "2026-01-01T00:00:00Z"])
    assert_user_error(rc, out, err, "--lat", "[-90, 90]")


def test_unparsable_time(capsys):
    rc, out, err = run_cli(capsys, ["point", "--lat", "1", "--lon", "0", "--time", "next tuesday"])
    assert_user_error(rc, out, err, "--time", "'next tuesday'", "ISO 8601")


@pytest.mark.parametrize("when", ["2026-02-30T00:00:00Z", "2025-02-29T00:00:00Z", "2026-04-31T00:00:00Z",
                                  "1582-10-10T00:00:00Z"])
def test_non_existent_date(capsys, when):
    rc, out, err = run_cli(capsys, ["point", "--lat", "1", "--lon", "0", "--time", when])
    assert_user_error(rc, out, err, "--time", when[:10])


def test_bad_until_and_step(capsys):
    rc, out, err = run_cli(capsys, BASE + ["--until", "2026-12-24T21:00:00Z"])
    assert_user_error(rc, out, err, "--until")
    rc, out, err = run_cli(capsys, BASE + ["--until", "2026-12-25T22:00:00Z", "--step", "fortnightly"])
    assert_user_error(rc, out, err, "--step", "'fortnightly'")


@pytest.mark.parametrize(("body", "needles"), [
    ("time,lat,lon\n2026-12-24T22:00:00Z,45,7\n2026-12-24T23:00:00Z,,7\n", ("line 3", "'lat'")),
    ("time,lat,lon\n2026-12-24T22:00:00Z,45\n", ("line 2", "'lon'")),
    ("time,lat\n2026-12-24T22:00:00Z,45\n", ("missing column", "lon")),
    ("time,lat,lon\n2026-12-24T22:00:00Z,45,east\n", ("line 2", "'lon'", "'east'")),
    ("time,lat,lon\n2026-12-24T22:00:00Z,45,7\nsoon,45,7\n", ("line 3", "'time'", "'soon'")),
    ("time,lat,lon\n2026-12-24T22:00:00Z,95,7\n", ("line 2", "'lat'", "[-90, 90]")),
])
def test_csv_bad_rows(capsys, tmp_path, body, needles):
    f = tmp_path / "bad.csv"
    f.write_text(body)
    rc, out, err = run_cli(capsys, ["point", "--csv", str(f)])
    assert_user_error(rc, out, err, "--csv", str(f), *needles)


def test_csv_missing_file(capsys, tmp_path):
    rc, out, err = run_cli(capsys, ["point", "--csv", str(tmp_path / "nope.csv")])
    assert_user_error(rc, out, err, "--csv", "nope.csv")


@pytest.mark.parametrize("vis", ["-5", "0", "nan", "inf"])
def test_negative_visibility(capsys, vis):
    rc, out, err = run_cli(capsys, BASE + ["--option", "atmosphere.model=turbidity",
                                           "--option", f"atmosphere.visibility_km={vis}"])
    assert_user_error(rc, out, err, "visibility_km")


def test_unknown_option_key_lists_valid_keys(capsys):
    rc, out, err = run_cli(capsys, BASE + ["--option", "moon.paralax=true"])
    line = assert_user_error(rc, out, err, "'moon.paralax'")
    assert all(k in line for k in OPTIONS)


def test_unknown_model_name_lists_choices(capsys):
    rc, out, err = run_cli(capsys, BASE + ["--option", "moon.model=jensen2001"])
    line = assert_user_error(rc, out, err, "moon.model", "'jensen2001'")
    assert all(c in line for c in OPTIONS["moon.model"].choices)


def test_unknown_preset_lists_choices(capsys):
    rc, out, err = run_cli(capsys, BASE + ["--preset", "undeger2010"])
    line = assert_user_error(rc, out, err, "'undeger2010'")
    assert all(p in line for p in PRESETS)


def test_bad_option_syntax_and_value(capsys):
    rc, out, err = run_cli(capsys, BASE + ["--option", "moon.parallax"])
    assert_user_error(rc, out, err, "KEY=VALUE")
    rc, out, err = run_cli(capsys, BASE + ["--option", "moon.parallax=maybe"])
    assert_user_error(rc, out, err, "moon.parallax", "'maybe'")


def test_missing_place_or_time(capsys):
    rc, out, err = run_cli(capsys, ["point", "--lat", "1", "--lon", "2"])
    assert_user_error(rc, out, err, "--time")


@pytest.mark.parametrize("time", ["2026-12-24T16:45:00Z", "2026-12-24T12:00:00Z", "2026-12-24T22:00:00Z"])
@pytest.mark.parametrize("preset", ["planning", "undeger2009"])
def test_the_columns_add_up_to_the_total(capsys, time, preset):
    """sun + moon + stars + sky = total (issue 15: at planning dusk the sky term was missing and
    the printed sources summed to 0.0008 of a 79 lx total)."""
    rc, out, _ = run_cli(capsys, ["point", "--lat", "46.5", "--lon", "8.0", "--time", time, "--preset", preset, "--json"])
    assert rc == 0
    f = flatten(json_rows(out)[0])
    parts = f["sun.horizontal_lux"] + f["moon.horizontal_lux"] + f["stars.horizontal_lux"] + f["sky.horizontal_lux"]
    assert parts == pytest.approx(f["total_horizontal_lux"], rel=1e-12)
    if preset == "undeger2009":
        assert f["sky.horizontal_lux"] == 0.0  # the paper has no sky light


def test_csv_rows_say_their_place(capsys, tmp_path):
    csv = tmp_path / "places.csv"
    csv.write_text("time,lat,lon,elevation_m\n2026-12-24T16:45:00Z,46.5,8.0,500\n2026-12-24T16:45:00Z,-33.5,-70.6,600\n")
    rc, out, _ = run_cli(capsys, ["point", "--csv", str(csv), "--json"])
    rows = [flatten(r) for r in json_rows(out)]
    assert rc == 0 and [(r["latitude_deg"], r["longitude_deg"], r["elevation_m"]) for r in rows] == \
        [(46.5, 8.0, 500.0), (-33.5, -70.6, 600.0)]
    rc, out, _ = run_cli(capsys, ["point", "--csv", str(csv)])
    assert rc == 0 and "lat°" in out.splitlines()[0] and "-33.50000" in out
