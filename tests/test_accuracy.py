"""The accuracy study (``geoillum accuracy``): its rows say what the references say.

Each family is run in quick mode and its rows are checked against facts that hold whatever
the machine: parallax brings the Moon within MODEL-NOTES' 0.17° of DE421, refraction brings a
low Sun back, Kasten–Young is the reference air mass, more sectors give fewer wrong shadow
cells, half floats lose ≤ 2⁻¹¹, and so on.  A study that measured nothing (or the wrong
thing) fails here.  The CLI writes the Markdown and the PNG, and refuses bad arguments with
exit code 2.
"""
from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

from geoillum.accuracy import common, photometry, precision, terrain_knobs
from geoillum.accuracy.common import Row, mark_pareto
from geoillum.cli import main

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

DEG = 1.0
HALF_REL = 2.0 ** -11  #: half-float relative rounding (10-bit mantissa, round to nearest)


def by_knob(rows):
    return {r.knob: r for r in rows}


def test_pareto_front_marks_only_undominated_rows():
    rows = [Row("f", "a", "r", 1.0, "u", "max", 1.0, "t"), Row("f", "b", "r", 0.5, "u", "max", 2.0, "t"),
            Row("f", "c", "r", 2.0, "u", "max", 3.0, "t"), Row("f", "d", "r", 0.0, "u", "max", 9.0, "t",
                                                                 candidate=False)]
    mark_pareto(rows)
    assert [r.pareto for r in rows] == [True, True, False, False]


@pytest.fixture(scope="module")
def ephem_rows():
    pytest.importorskip("skyfield")
    pytest.importorskip("skyfield_data")
    from geoillum.accuracy import ephem

    rows, skipped = ephem.rows(quick=True)
    assert not skipped
    return by_knob(rows)


def test_ephemeris_rows_match_model_notes(ephem_rows):
    r = ephem_rows
    assert r["Sun, paper (UT)"].error < 0.02 * DEG  # MODEL-NOTES: within 0.017°
    assert r["Moon, paper (geocentric direction)"].error > 0.5 * DEG  # no parallax: ~1° from the surface
    assert r["Moon, + parallax"].error < 0.17 * DEG
    assert r["Sun, + refraction Bennett"].error < 0.2 * r["Sun, no refraction (vs refracted sky)"].error
    assert all(row.seconds > 0 and np.isfinite(row.error) for row in r.values())


def test_photometry_rows():
    am = by_knob(photometry.airmass_rows(quick=True))
    assert am["air mass kastenyoung1989"].error < 1e-6  # the same published formula
    assert am["air mass kasten1966"].error < 2.0  # %, near the horizon
    assert am["air mass eq16"].error > 100.0  # 1/sin h blows up near the horizon
    moon = by_knob(photometry.moon_rows(quick=True))
    assert moon["Moon undeger2009"].error > 1.0  # dex: ~3.5x at full, ~11x at quarter, worse at crescents
    assert moon["Moon krisciunas1991"].error < 0.3
    assert moon["Moon allen1973"].error < 1e-5
    tw = by_knob(photometry.twilight_rows(quick=True))
    assert tw["twilight off"].error == pytest.approx(100.0)
    assert tw["twilight on, urban2013"].error < tw["twilight on, circular171"].error
    atm = by_knob(photometry.atmosphere_rows(quick=True))
    assert atm["turbidity, visibility 100 km"].error < atm["turbidity, visibility 5 km"].error


def test_normals_rows_agree_with_gdaldem_and_geodesics():
    pytest.importorskip("rasterio")
    rows, skipped = terrain_knobs.normals_rows(quick=True)
    r = by_knob(rows)
    assert r["spacing: geodesic spacing"].error < 0.01 * DEG
    assert r["spacing: single scale (−s 111120)"].error > 1.0 * DEG
    assert r["normals zevenbergen_thorne"].error < r["normals horn"].error  # smooth surface: ZT is closer
    if not skipped:
        assert abs(r["gdaldem Horn"].error - r["normals horn"].error) < 0.01 * DEG


def test_shadow_rows_converge_with_sectors():
    rows, _ = terrain_knobs.shadow_rows(quick=True)
    r = by_knob(rows)
    name = "[builtin:jacksboro]"
    k8, k128 = r[f"sectors K=8, D=∞ {name}"].error, r[f"sectors K=128, D=∞ {name}"].error
    assert k128 < k8
    assert r[f"sectors K=32, D=1 km {name}"].error >= r[f"sectors K=32, D=5 km {name}"].error
    assert r[f"sweep (exact azimuth) {name}"].error < 1.0  # % cells
    assert not r[f"ray march reference {name}"].pareto


def test_direction_rows_per_tile_is_worst():
    rows = by_knob(terrain_knobs.direction_rows(quick=True))
    assert rows["directions per_cell"].error == 0.0  # the reference itself
    assert rows["directions per_tile"].error > 10.0 * max(rows["directions coarse_grid (step 16)"].error, 1e-3)


def test_precision_rows():
    r = by_knob(precision.raster_rows(quick=True))
    assert r["rasters float64"].error == 0.0
    assert 0.0 < r["rasters float32"].error < 0.1  # % — float32 normals are plenty
    pytest.importorskip("OpenImageIO")
    rows, _ = precision.exr_rows(quick=True)
    e = by_knob(rows)
    assert e["EXR float"].error == 0.0
    assert 0.0 < e["EXR half"].error <= 100 * HALF_REL * 1.0001
    assert "KiB" in e["EXR half"].note


def test_light_dem_matches_the_point_chain_on_flat_ground():
    """The harness's raster result on a flat DEM = the point chain's horizontal total.

    Both sides run the same chain code, so this checks the harness's plumbing only; the raster
    against the paper evaluated independently, cell by cell on real slopes, is
    tests/test_independent_cells.py."""
    from geoillum.accuracy.harness import light_dem, make_dem
    from geoillum.pipeline.point import evaluate
    from geoillum.config.scene import resolve_scene

    dem = make_dem(np.zeros((3, 3)), west_deg=10.0, north_deg=45.0, dx_deg=0.01, dy_deg=0.01)
    jd = np.array([2461200.0, 2461200.3, 2461200.6])
    for preset in ("undeger2009", "planning"):
        scene = resolve_scene(preset, {"skip_negligible": False})
        lit = light_dem(dem, scene, jd)
        lat, lon = float(dem["y"][1]), float(dem["x"][1])
        pt = evaluate(scene, jd, np.full(3, lat), np.full(3, lon), np.zeros(3))
        # rasters keep per-cell direction products in float32 (3e-6°): 1e-5 relative near the horizon
        np.testing.assert_allclose(lit.channels["total.lux"][:, 1, 1], pt["total_horizontal_lux"], rtol=1e-5)


def test_cli_quick_subset_writes_report_and_plot(tmp_path, capsys):
    out = tmp_path / "acc"
    rc = main(["accuracy", "--quick", "--quiet", "--only", "air mass", "moon", "twilight", "--out", str(out)])
    assert rc == 0
    md = (out / "accuracy.md").read_text()
    assert "| air mass kasten1966 |" in md and "## moon" in md and "numpy" in md
    assert "★" in md
    png = (out / "accuracy.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.parametrize("argv", [["--only", "nonsense"], ["--out", "FILE"]])
def test_cli_errors_exit_2(tmp_path, capsys, argv):
    f = tmp_path / "a_file"
    f.write_text("x")
    argv = [str(f) if a == "FILE" else a for a in argv]
    assert main(["accuracy", "--quick", "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and ("--only" in err or "--out" in err)


def test_markdown_lists_skips_and_machine():
    from geoillum.accuracy.study import Study, machine_info, markdown

    s = Study(rows=[Row("moon", "Moon x", "Allen", 0.1, "dex", "max", 0.01, "10⁶ evaluations")],
              skipped=[common.Skipped("shadows", "real DEM crop absent")], machine=machine_info())
    md = markdown(s)
    assert "*Skipped:* real DEM crop absent" in md and "| Moon x |" in md and s.machine["numpy"] in md
