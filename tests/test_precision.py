"""Precision audit: Julian dates and hour angles stay float64; float32 inputs give float64 answers.

MODEL-NOTES ("Precision"): a JD ≈ 2.46e6 needs float64 — float32 resolves only 0.25 day — all
the way to the hour angle; per-cell rasters may be float32.  This file checks both halves:

1. a static audit of the package source: no Julian date, sidereal time or hour angle is ever
   cast to float32/float16;
2. every quantity derived from time is float64 even when the places (and the DEM) are float32;
3. float32 places, float32 DEMs and float32 direction products give the float64 result
   within the model's own accuracy (the Sun is within 0.017° of DE421; we ask 1000× less);
4. float64 resolution where it matters: sidereal time moves by 1 ms steps, datetime64 round
   trips in 1600 and 2500 keep the millisecond.
"""
from __future__ import annotations

import ast
import pathlib

import numpy as np
import pytest

from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.astro.coordinates import equatorial_to_enu, gmst_deg
from geoillum.astro.ephemeris import Ephemeris, compute_ephemeris, local_sky
from geoillum.pipeline.point import evaluate, illuminate_point
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import datetime64_to_jd, jd_to_datetime64, julian_date

DEG = 1.0
MODEL_SUN_DEG = 0.017 * DEG  #: MODEL-NOTES: the paper Sun is within 0.017° of DE421
FLOAT32_PLACE_DEG = MODEL_SUN_DEG / 1000  #: float32 places may move a source by at most this
PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "geoillum"
TIME_NAMES = ("jd", "julian", "gmst", "hour_angle", "sidereal")
NARROW = ("float32", "float16", "half")
CONVERTERS = ("astype", "asarray", "array", "asanyarray", "ascontiguousarray") + NARROW  #: not allocations by shape


def _narrowing_calls(tree):
    """(line, source) of casts to a narrow float whose argument mentions a time quantity."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        text = ast.unparse(node)
        func = ast.unparse(node.func)
        kw = {k.arg: ast.unparse(k.value) for k in node.keywords if k.arg}
        narrow = (func.endswith(NARROW) or (func.endswith("astype") and node.args and
                                            ast.unparse(node.args[0]).endswith(NARROW))
                  or any(kw.get("dtype", "").endswith(n) for n in NARROW))
        if not narrow or not func.endswith(CONVERTERS):
            continue
        target = ast.unparse(node.func.value) if func.endswith("astype") and isinstance(node.func, ast.Attribute) else \
            " ".join(ast.unparse(a) for a in node.args)
        if any(n in target.lower() for n in TIME_NAMES):
            yield node.lineno, text


def test_static_audit_no_time_quantity_is_narrowed():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        bad += [f"{path.relative_to(PACKAGE.parent)}:{ln}: {src}" for ln, src in _narrowing_calls(tree)]
    assert not bad, "Julian date / hour angle cast to a narrow float:\n" + "\n".join(bad)


def test_static_audit_catches_a_narrowing():
    """The audit is not vacuous: it flags a cast that would lose the JD."""
    src = "import numpy as np\ndef f(jd_ut):\n    return jd_ut.astype(np.float32)\n"
    assert list(_narrowing_calls(ast.parse(src)))


def test_time_derived_state_is_float64_with_float32_places():
    jd = np.linspace(2451545.0, 2461545.0, 7)
    eph = compute_ephemeris(jd)
    for name in Ephemeris.__dataclass_fields__:
        assert np.asarray(getattr(eph, name)).dtype == np.float64, name
    lat = np.linspace(-90, 90, 7).astype(np.float32)
    lon = np.linspace(-180, 180, 7).astype(np.float32)
    sky = local_sky(eph, lat, lon, np.float32(100.0), parallax=True, refraction="bennett")
    for d in (sky.sun, sky.moon):
        assert all(np.asarray(c).dtype == np.float64 for c in d.enu)
        assert np.asarray(d.altitude_deg).dtype == np.float64


@pytest.mark.parametrize("preset", ["undeger2009", "planning"])
def test_float32_places_equal_float64_within_model_accuracy(preset):
    rng = np.random.default_rng(11)
    n = 2000
    jd = rng.uniform(float(julian_date(1600, 1, 1)), float(julian_date(2500, 12, 31)), n)
    lat64 = np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    lon64 = rng.uniform(-180, 180, n)
    el64 = rng.uniform(0, 5000, n)
    lat32, lon32, el32 = lat64.astype(np.float32), lon64.astype(np.float32), el64.astype(np.float32)
    scene = resolve_scene(preset)
    a = evaluate(scene, jd, lat32, lon32, el32)
    # the float64 answer *at the float32-rounded place*: what float32 inputs can mean
    b = evaluate(scene, jd, lat32.astype(np.float64), lon32.astype(np.float64), el32.astype(np.float64))
    c = evaluate(scene, jd, lat64, lon64, el64)
    for s in ("sun", "moon"):
        np.testing.assert_array_equal(a[f"{s}.altitude_deg"], b[f"{s}.altitude_deg"])
        assert np.max(np.abs(a[f"{s}.altitude_deg"] - c[f"{s}.altitude_deg"])) <= FLOAT32_PLACE_DEG
    np.testing.assert_allclose(a["total_horizontal_lux"], c["total_horizontal_lux"], rtol=1e-4, atol=1e-9)


def test_float32_direction_products_keep_the_hour_angle():
    """``equatorial_to_enu(dtype=float32)``: per-cell products narrow, the hour angle does not."""
    eph = compute_ephemeris(np.array(2461400.123456789))
    lat = np.linspace(-89.0, 89.0, 181, dtype=np.float32).reshape(-1, 1)
    lon = np.linspace(-180.0, 180.0, 361, dtype=np.float32).reshape(1, -1)
    ref = equatorial_to_enu(eph.sun_ra_rad, eph.sun_dec_rad, eph.gmst_rad, lat.astype(np.float64),
                            lon.astype(np.float64))
    # dtype= is API (raster layers use it): a TypeError here is a regression, not a skip
    got = equatorial_to_enu(eph.sun_ra_rad, eph.sun_dec_rad, eph.gmst_rad, lat, lon, dtype=np.float32)
    assert all(np.asarray(c).dtype == np.float32 for c in got), [np.asarray(c).dtype for c in got]
    a = np.stack(np.broadcast_arrays(*got)).astype(np.float64)
    b = np.stack(np.broadcast_arrays(*ref))
    sep = np.degrees(np.arccos(np.clip(np.sum(a * b, axis=0) / np.linalg.norm(a, axis=0), -1, 1)))
    assert sep.max() <= FLOAT32_PLACE_DEG, sep.max()


def test_float32_dem_equals_float64_dem():
    rng = np.random.default_rng(2)
    z = rng.normal(0, 80, (24, 30)).cumsum(axis=0) + 1500.0
    jd = np.array([2461200.4, 2461200.6, 2461213.9])
    scene = resolve_scene("planning", {"terrain.shadows": True, "terrain.sectors": 8})
    kw = dict(west_deg=7.5, north_deg=46.2, dx_deg=1 / 1200, dy_deg=1 / 1200)
    a = light_dem(make_dem(z.astype(np.float32), **kw), scene, jd).channels["total.lux"]
    b = light_dem(make_dem(z, **kw), scene, jd).channels["total.lux"]
    np.testing.assert_allclose(a, b, rtol=1e-6)


def test_sidereal_time_resolves_a_millisecond_in_2500():
    jd = float(julian_date(2500, 6, 1, 12))
    ms = 1e-3 / 86400.0
    step = (gmst_deg(jd + ms) - gmst_deg(jd)) % 360.0
    assert step == pytest.approx(360.98564736629 * ms, rel=0.05)  # float32 would give 0 or 90°


@pytest.mark.parametrize("when", ["1600-01-01T00:00:00.001", "2500-12-31T23:59:59.999", "2026-12-14T06:30:00.123"])
def test_datetime64_round_trip_keeps_the_millisecond(when):
    t = np.datetime64(when, "ms")
    jd = datetime64_to_jd(t)
    assert jd.dtype == np.float64
    assert abs((jd_to_datetime64(jd) - t).astype(int)) <= 1  # ms


@pytest.mark.parametrize("narrow", [np.float32])
def test_float32_julian_dates_are_refused(narrow):
    """A float32 JD resolves ~0.25 day: the API refuses it (InputError naming float64), and the
    same instants as float64 are accepted and differ from the rounded ones by far more than the
    model's accuracy (so accepting the narrow value silently would be a real error)."""
    from geoillum.errors import InputError

    jd64 = np.array([2461388.8, 2461389.1, 2461389.45])
    with pytest.raises(InputError, match=r"times: .*float64"):
        illuminate_point(jd64.astype(narrow), 40.0, -105.0)
    a = illuminate_point(jd64.astype(np.float32).astype(np.float64), 40.0, -105.0)
    b = illuminate_point(jd64, 40.0, -105.0)
    assert np.max(np.abs(a["sun.altitude_deg"].values - b["sun.altitude_deg"].values)) > 100 * MODEL_SUN_DEG
