"""Hard cases of the point chain: poles, the antimeridian, a source on the horizon and at the
zenith, phase angle 0 and π, extreme visibility, 1600 and 2500, float32 places, domain errors,
and a hypothesis sweep over presets × every option of :data:`geoillum.config.options.OPTIONS`.

The sweep size is ``GEOILLUM_SWEEP_EXAMPLES`` (default 40 per test, so the file stays fast);
``GEOILLUM_SWEEP_EXAMPLES=2000 pytest tests/test_point_hard_cases.py -k sweep`` is the big run.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geoillum.light import moonmag, sources, usno
from geoillum.astro.coordinates import enu_to_altaz
from geoillum.astro.ephemeris import compute_ephemeris
from geoillum.errors import InputError
from geoillum.config.options import OPTIONS, PRESETS
from geoillum.pipeline.point import POINT_KEYS, evaluate, illuminate_point
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

DEG = 1.0
LUX = 1.0
FLOAT_NOISE_LUX = 1e-6 * LUX  # "within float noise of 0" for a source 1e-9° off the horizon
SWEEP_EXAMPLES = int(os.environ.get("GEOILLUM_SWEEP_EXAMPLES", "40"))
JD_1600 = float(julian_date(1600, 1, 1))
JD_2500 = float(julian_date(2501, 1, 1))
SOURCES = ("sun", "moon", "stars")


def run(jd, lat, lon, elev=0.0, *, preset="undeger2009", **options):
    scene = resolve_scene(preset, options)
    jd, lat, lon, elev = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (jd, lat, lon, elev))
    jd, lat, lon, elev = np.broadcast_arrays(jd, lat, lon, elev)
    return evaluate(scene, jd, lat, lon, elev)


def assert_physical(res, *, where=""):
    """No NaN/Inf; 0 ≤ ground ≤ top of the atmosphere per source; 0 ≤ fraction ≤ 1."""
    for k, v in res.items():
        if np.asarray(v).dtype.kind == "f":
            assert np.all(np.isfinite(v)), f"{k} not finite {where}"
    for s in SOURCES:
        toa, dn, h = res[f"{s}.extraterrestrial_lux"], res[f"{s}.normal_lux"], res[f"{s}.horizontal_lux"]
        assert np.all(toa >= 0) and np.all(dn >= 0) and np.all(h >= 0), f"{s}: negative lux {where}"
        assert np.all(dn <= toa * (1 + 1e-12)), f"{s}: ground above the top of the atmosphere {where}"
        assert np.all(h <= dn * (1 + 1e-12)), f"{s}: horizontal above normal {where}"
    toa_total = sum(res[f"{s}.extraterrestrial_lux"] for s in SOURCES)
    assert np.all(res["total_horizontal_lux"] >= 0), where
    assert np.all(res["total_horizontal_lux"] <= toa_total * (1 + 1e-12)), f"total above TOA {where}"
    f = res["moon.illuminated_fraction"]
    assert np.all((f >= 0) & (f <= 1)), where
    assert np.all((res["sun.altitude_deg"] >= -90) & (res["sun.altitude_deg"] <= 90)), where
    assert np.all((res["sun.azimuth_deg"] >= 0) & (res["sun.azimuth_deg"] < 360)), where
    assert np.all((res["moon.azimuth_deg"] >= 0) & (res["moon.azimuth_deg"] < 360)), where
    assert np.all((res["moon.phase_angle_deg"] >= 0) & (res["moon.phase_angle_deg"] <= 180)), where


# --------------------------------------------------------------------------- poles
@pytest.mark.parametrize("lat", [90.0, -90.0])
def test_poles_altitude_independent_of_longitude(lat):
    jd = 2461200.25
    lons = np.array([-540.0, -180.0, -90.0, 0.0, 33.3, 179.999, 180.0, 540.0])
    res = run(jd, lat, lons)
    assert_physical(res)
    eph = compute_ephemeris(jd)
    for s in ("sun", "moon"):
        alt = res[f"{s}.altitude_deg"]
        assert np.ptp(alt) <= 1e-9 * DEG
        dec = math.degrees(float(getattr(eph, f"{s}_dec_rad")))
        if s == "sun":  # geocentric: at a pole the altitude is ± the declination
            assert alt[0] == pytest.approx(math.copysign(1, lat) * dec, abs=1e-9)


def test_pole_with_parallax_and_refraction_finite():
    res = run(np.linspace(2451545.0, 2451575.0, 50), 90.0, 0.0, preset="planning")
    assert_physical(res)


# --------------------------------------------------------------------------- antimeridian
def test_antimeridian_and_wrapped_longitudes_agree():
    jd = np.full(5, 2460700.6)
    res = run(jd, 12.5, np.array([180.0, -180.0, 540.0, -540.0, 900.0]))
    assert_physical(res)
    for k in ("sun.altitude_deg", "moon.altitude_deg", "total_horizontal_lux"):
        assert np.max(np.abs(res[k] - res[k][0])) <= 1e-9 * max(1.0, abs(res[k][0])), k
    az = res["sun.azimuth_deg"]
    assert np.max(np.abs((az - az[0] + 180) % 360 - 180)) <= 1e-9 * DEG


def test_antimeridian_is_continuous():
    res = run(2460700.6, -33.0, np.array([180.0 - 1e-9, -180.0 + 1e-9]))
    assert abs(res["sun.altitude_deg"][0] - res["sun.altitude_deg"][1]) <= 1e-8 * DEG
    assert abs(res["moon.altitude_deg"][0] - res["moon.altitude_deg"][1]) <= 1e-8 * DEG


# --------------------------------------------------------------------------- horizon / zenith
HORIZON_SCENES = [
    ("undeger2009", {}),
    ("undeger2009", {"atmosphere.model": "turbidity"}),
    ("undeger2009", {"atmosphere.airmass": "kastenyoung1989"}),
    ("undeger2009", {"atmosphere.model": "turbidity", "atmosphere.visibility_km": 1e-6}),
    ("undeger2009", {"refraction": "bennett"}),
    ("undeger2009", {"refraction": "saemundsson", "atmosphere.airmass": "kasten1966"}),
    ("undeger2009", {"sun.model": "circular171", "moon.model": "circular171"}),
    ("undeger2009", {"moon.model": "krisciunas1991", "moon.parallax": True}),
    ("planning", {}),
]


def _meridian_latitude_for_altitude(source, target_deg, preset, options, jd):
    """Bisect the latitude on the source's meridian so that its (apparent) altitude = target."""
    eph = compute_ephemeris(jd)
    ra, dec = (eph.sun_ra_rad, eph.sun_dec_rad) if source == "sun" else (eph.moon_ra_rad, eph.moon_dec_rad)
    lon = math.degrees(float(ra - eph.gmst_rad))  # hour angle 0: the source is on this meridian
    dec_d = math.degrees(float(dec))
    # along the meridian, from the sub-point (up) toward the far pole (down): monotone altitude
    hi, lo = dec_d, (-90.0 if dec_d > 0 else 90.0)

    def alt(lat):
        return float(run(jd, lat, lon, preset=preset, **options)[f"{source}.altitude_deg"][0])

    assert alt(hi) > target_deg > alt(lo)
    for _ in range(200):
        mid = 0.5 * (hi + lo)
        if mid in (hi, lo):
            break
        if alt(mid) > target_deg:
            hi = mid
        else:
            lo = mid
    return hi, lo, lon


@pytest.mark.parametrize("source", ["sun", "moon"])
@pytest.mark.parametrize(("preset", "options"), HORIZON_SCENES, ids=[f"{p}-{o}" for p, o in HORIZON_SCENES])
def test_source_on_the_horizon_is_continuous(source, preset, options):
    jd = 2461213.0 if source == "sun" else 2461230.3  # the Moon well away from the Sun
    for target in (1e-9, -1e-9, 0.0):
        above, below, lon = _meridian_latitude_for_altitude(source, target, preset, options, jd)
        res = run(jd, np.array([above, below]), lon, preset=preset, **options)
        assert_physical(res, where=f"target {target}")
        alt = res[f"{source}.altitude_deg"]
        assert abs(alt[0] - target) <= 1e-10 and abs(alt[1] - target) <= 1e-10
        h = res[f"{source}.horizontal_lux"]
        assert np.all(h <= FLOAT_NOISE_LUX), (target, h)


@pytest.mark.parametrize("source", ["sun", "moon"])
def test_source_at_the_zenith(source):
    jd = 2461213.37
    eph = compute_ephemeris(jd)
    ra, dec = (eph.sun_ra_rad, eph.sun_dec_rad) if source == "sun" else (eph.moon_ra_rad, eph.moon_dec_rad)
    lat, lon = math.degrees(float(dec)), math.degrees(float(ra - eph.gmst_rad))
    res = run(jd, lat, lon)
    assert_physical(res)
    assert res[f"{source}.altitude_deg"][0] >= 90.0 - 1e-6 * DEG
    toa = res[f"{source}.extraterrestrial_lux"][0]
    assert res[f"{source}.normal_lux"][0] == pytest.approx(toa * math.exp(-0.21), rel=1e-9)  # m = 1
    assert res[f"{source}.horizontal_lux"][0] == pytest.approx(res[f"{source}.normal_lux"][0], rel=1e-9)
    alt, az = enu_to_altaz((np.array(0.0), np.array(0.0), np.array(1.0)))  # exactly overhead
    assert alt == 90.0 and 0.0 <= az < 360.0


# --------------------------------------------------------------------------- phase 0 and π
@pytest.mark.parametrize("phase", [0.0, 1e-12, math.pi - 1e-12, math.pi])
def test_phase_angle_extremes_every_moon_model(phase):
    d = 384400.0
    values = [sources.moon_extraterrestrial_lux_undeger(phase, d),
              usno.moon_extraterrestrial_lux(math.degrees(phase), d)]
    values += [moonmag.moon_toa_illuminance_lux(phase, d, model=m)
               for m in OPTIONS["moon.model"].choices if m not in ("undeger2009", "circular171")]
    v = np.array(values, dtype=np.float64)
    assert np.all(np.isfinite(v)) and np.all(v >= 0)
    if phase < 1:
        assert np.all(v > 0.05)  # a full Moon is bright in every model
    else:
        assert np.all(v < 1e-3)  # a new Moon is dark in every model


def test_phase_angle_extremes_through_the_chain():
    """At the instants of a real new Moon and a real full Moon the chain stays physical."""
    month = np.arange(2461041.5, 2461071.5, 0.01)  # January 2026
    phase = compute_ephemeris(month).phase_angle_rad
    for jd0, want_fraction in ((month[np.argmax(phase)], 0.0), (month[np.argmin(phase)], 1.0)):
        res = run(jd0 + np.linspace(-0.01, 0.01, 41), np.linspace(-90, 90, 41), np.linspace(-180, 180, 41))
        assert_physical(res)
        assert np.min(np.abs(res["moon.illuminated_fraction"] - want_fraction)) < 0.002


# --------------------------------------------------------------------------- visibility
@pytest.mark.parametrize("vis", [1e-12, 1e-3, 0.5, 1e4, 1e12, 1e300])
def test_visibility_tiny_and_huge(vis):
    res = run(2461213.0, 48.0, 11.0, **{"atmosphere.model": "turbidity", "atmosphere.visibility_km": vis})
    assert_physical(res)


def test_visibility_clips_to_the_turbidity_range():
    def dn(v):
        return run(2461213.0, 48.0, 11.0, **{"atmosphere.model": "turbidity", "atmosphere.visibility_km": v})[
            "sun.normal_lux"][0]

    assert dn(1e-12) == dn(0.5) and dn(1e4) == dn(1e300)  # turbidity clipped at 267.81 / 1.75
    assert dn(1e-12) < dn(20.0) < dn(1e300)


@pytest.mark.parametrize("vis", [0.0, -5.0, float("nan"), float("inf")])
def test_bad_visibility_is_an_input_error(vis):
    with pytest.raises(InputError, match="visibility_km"):
        illuminate_point("2026-06-21T10:00:00Z", 48.0, 11.0,
                         options={"atmosphere.model": "turbidity", "atmosphere.visibility_km": vis})


# --------------------------------------------------------------------------- 1600 and 2500
@pytest.mark.parametrize("when", ["1600-01-01T00:00:00Z", "1600-06-30T12:34:56Z", "2500-12-31T23:59:59Z"])
def test_dates_in_1600_and_2500(when):
    ds = illuminate_point(when, -45.0, 170.0)
    for k in POINT_KEYS:
        v = ds[k].values
        if v.dtype.kind == "f":
            assert np.all(np.isfinite(v)), k
    assert ds["time_utc"].values[0] == when
    assert str(ds["time"].values[0])[:19] == when[:19]  # no silent datetime64[ns] overflow
    y, mo, rest = when.split("-", 2)
    d, hms = rest[:2], rest[3:-1].split(":")
    assert float(ds["julian_date"][0]) == julian_date(int(y), int(mo), int(d), *map(int, hms))


# --------------------------------------------------------------------------- float32
def test_float32_places_are_promoted():
    lat32 = np.array([-89.99, -12.3456, 0.0, 45.1, 89.99], dtype=np.float32)
    lon32 = np.array([-179.9, 0.001, 123.456, -180.0, 359.9], dtype=np.float32)
    t = "2026-03-20T18:00:00Z"
    a = illuminate_point(t, lat32, lon32)
    b = illuminate_point(t, lat32.astype(np.float64), lon32.astype(np.float64))
    for k in POINT_KEYS:
        if a[k].dtype.kind == "f":
            assert a[k].dtype == np.float64, k
            np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)


# --------------------------------------------------------------------------- domain errors
@pytest.mark.parametrize(("kw", "match"), [
    (dict(lat=90.0001), r"latitude must be within \[-90, 90\]"),
    (dict(lat=-91.0), r"latitude must be within \[-90, 90\]"),
    (dict(lat=float("nan")), "latitude"),
    (dict(lon=float("inf")), "longitude"),
    (dict(elevation_m=1e7), "elevation_m"),
    (dict(times="2026-02-30T00:00:00Z"), "not a real date"),
    (dict(times="noon"), "cannot parse"),
    (dict(times="1582-10-10T00:00:00Z"), "do not exist"),
    (dict(preset="undeger2010"), "undeger2009"),
    (dict(options={"moon.paralax": True}), "moon.parallax"),
    (dict(options={"moon.model": "jensen2001"}), "krisciunas1991"),
])
def test_domain_errors_are_clear(kw, match):
    args = dict(times="2026-06-21T10:00:00Z", lat=48.0, lon=11.0) | kw
    times, lat, lon = args.pop("times"), args.pop("lat"), args.pop("lon")
    with pytest.raises(InputError, match=match):
        illuminate_point(times, lat, lon, **args)


# --------------------------------------------------------------------------- property sweep
def _option_values(opt):
    if opt.kind == "bool":
        return st.booleans()
    if opt.kind == "choice":
        return st.sampled_from(opt.choices)
    if opt.kind == "int":
        lo = int(opt.ge if opt.ge is not None else (opt.gt + 1 if opt.gt is not None else 0))
        return st.integers(lo, lo + 64)
    if opt.kind == "float":
        lo = opt.ge if opt.ge is not None else (opt.gt if opt.gt is not None else -1e6)
        return st.floats(1e-9, 1e9).filter(lambda x: x > lo) if lo >= 0 else st.floats(lo, 1e6)
    if opt.kind == "albedo":
        return st.floats(1e-6, 1.0)
    raise AssertionError(f"sweep does not know option kind {opt.kind!r} of {opt.key!r}: extend _option_values")


OPTION_SETS = st.fixed_dictionaries({}, optional={k: _option_values(o) for k, o in OPTIONS.items()})
PLACES = st.lists(
    st.tuples(st.floats(JD_1600, JD_2500), st.floats(-90.0, 90.0), st.floats(-540.0, 540.0), st.floats(0.0, 5000.0)),
    min_size=1, max_size=6)


@settings(max_examples=SWEEP_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(preset=st.sampled_from(sorted(PRESETS)), options=OPTION_SETS, places=PLACES)
def test_sweep_presets_and_options(preset, options, places):
    jd, lat, lon, elev = (np.array(c, dtype=np.float64) for c in zip(*places))
    res = run(jd, lat, lon, elev, preset=preset, **options)
    assert_physical(res, where=f"{preset} {options}")


def _every_single_option_value():
    cases = []
    for key, opt in OPTIONS.items():
        if opt.kind == "bool":
            vals = (True, False)
        elif opt.kind == "choice":
            vals = opt.choices
        else:
            continue
        cases += [(p, key, v) for p in sorted(PRESETS) for v in vals]
    return cases


@pytest.mark.parametrize(("preset", "key", "value"), _every_single_option_value())
def test_every_option_value_on_a_fixed_grid(preset, key, value):
    """Each registry value on its own (deterministic), over 1600–2500 and the whole globe."""
    n = 64
    jd = np.linspace(JD_1600, JD_2500, n)
    lat = np.linspace(-90.0, 90.0, n)
    lon = np.linspace(-540.0, 540.0, n)[::-1]
    res = run(jd, lat, lon, preset=preset, **{key: value})
    assert_physical(res, where=f"{preset} {key}={value}")


# --------------------------------------------------------------------------- fast trig helpers
@settings(max_examples=SWEEP_EXAMPLES * 5, deadline=None)
@given(x=st.one_of(st.floats(-1e6, 1e6), st.sampled_from([0.0, -0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2,
                                                         2 * math.pi, 1e-300, -1e-300, 5e-324, 1e6])))
def test_fast_trig_matches_numpy(x):
    """The hot path's sin/cos (one SIMD tangent) and angle wrap agree with numpy to float noise."""
    from geoillum.astro import _fastmath as fm

    s, c = fm.sincos(np.float64(x))
    assert abs(s - np.sin(x)) <= 5e-16 and abs(c - np.cos(x)) <= 5e-16
    assert abs(fm.sin(x) - np.sin(x)) <= 5e-16 and abs(fm.cos(x) - np.cos(x)) <= 5e-16
    for period in (360.0, 2 * math.pi):
        w = float(fm.wrap(x, period))
        assert 0.0 <= w < period
        d = abs(w - float(np.mod(x, period)))
        assert min(d, period - d) <= 1e-15 * max(1.0, abs(x))
