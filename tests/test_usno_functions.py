"""USNO Circular 171 (and the Explanatory Supplement's Moon) as functions: each stated rule of
the Circular checked on its own, against the Circular's formulas written out here.

* REFR and the Moon's parallax (:func:`geoillum.light.usno.apparent_altitude_deg`): the printed
  formula h + 1/tan(h + 8.6/(h + 4.42))/60 from −5/6° up, nothing below; the Moon first
  lowered by 0.95°·cos h;
* the lunar phase function P (with its Sun–Moon and topocentric distance terms) and the
  inverse square of the distance;
* the sky-condition divisor SK divides every term, the night sky's too;
* the phase angle is folded (|α|, α mod 360°, 360° − α), in both Moon models;
* nodata (NaN) in, NaN out; bad arguments are refused with the argument named;
* float32 inputs are computed in float64 (no float32 rounding inside).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.light import atmosphere, moonmag, nightsky, usno
from geoillum.errors import InputError


def _refr_deg(h):
    """Circular 171's REFR, as printed: R = 1/tan(h + 8.6/(h + 4.42)) / 60 [deg], h in degrees."""
    return 1.0 / math.tan(math.radians(h + 8.6 / (h + 4.42))) / 60.0


def _phase_function_lux(phase_angle_deg, altitude_deg=0.0):
    """The Circular's lunar phase function P [lux], elongation E = 180° − α, altitude Z."""
    e = math.radians(180.0 - phase_angle_deg)
    num = 0.892 * math.exp(-3.343 / math.tan(e / 2.0) ** 0.632) + 0.0344 * (math.sin(e) - e * math.cos(e))
    return 0.418 * num / (1.0 - 0.005 * math.cos(e) - 0.03 * math.sin(math.radians(altitude_deg)))


# ------------------------------------------------------------------------------ altitudes
@pytest.mark.parametrize("h", [-0.8333, -0.5, 0.0, 0.5, 2.0, 10.0, 45.0, 89.0])
def test_refr_as_printed_from_minus_five_sixths_up(h):
    assert usno.apparent_altitude_deg(h) == pytest.approx(h + _refr_deg(h), abs=1e-12)
    assert usno.apparent_altitude_deg(h, body="sun") == usno.apparent_altitude_deg(h)  # the default body


def test_no_refraction_below_minus_five_sixths_and_the_step_there():
    for h in (-90.0, -30.0, -2.0, -5.0 / 6.0 - 1e-9):
        assert usno.apparent_altitude_deg(h) == h
    at = float(usno.apparent_altitude_deg(-5.0 / 6.0))
    assert at == pytest.approx(-5.0 / 6.0 + _refr_deg(-5.0 / 6.0), abs=1e-12)
    assert 0.55 < at + 5.0 / 6.0 < 0.65  # the Circular's own 0.61° step


@pytest.mark.parametrize("h", [-60.0, -1.0, 0.0, 0.8, 5.0, 30.0, 90.0])
def test_the_moon_is_lowered_by_its_parallax_before_refraction(h):
    lowered = h - 0.95 * math.cos(math.radians(h))
    want = lowered + (_refr_deg(lowered) if lowered >= -5.0 / 6.0 else 0.0)
    assert usno.apparent_altitude_deg(h, body="moon") == pytest.approx(want, abs=1e-12)


def test_an_altitude_out_of_range_names_the_argument():
    with pytest.raises(InputError, match="geometric_altitude_deg must be within"):
        usno.apparent_altitude_deg(95.0)
    for model in ("janiczek1987", "urban2013"):
        with pytest.raises(InputError, match="sun_altitude_deg must be within"):
            usno.twilight_sky_lux(-95.0, model=model)


# ------------------------------------------------------------------------------ the Moon's light
@pytest.mark.parametrize("alpha", [0.0, 30.0, 90.0, 150.0])
def test_the_phase_function_with_its_distance_terms(alpha):
    assert usno.moon_extraterrestrial_lux(alpha) == pytest.approx(_phase_function_lux(alpha), rel=1e-12)
    assert usno.moon_toa_normal_lux(alpha, altitude_deg=40.0) == pytest.approx(_phase_function_lux(alpha, 40.0),
                                                                               rel=1e-12)
    assert usno.moon_extraterrestrial_lux(alpha, altitude_deg=40.0) == pytest.approx(
        _phase_function_lux(alpha, 40.0), rel=1e-12)
    half = usno.MEAN_MOON_DISTANCE_KM / 2.0
    assert usno.moon_extraterrestrial_lux(alpha, half) == pytest.approx(4.0 * _phase_function_lux(alpha), rel=1e-12)


def test_the_distance_scales_every_moon_term_by_its_inverse_square():
    d = usno.MEAN_MOON_DISTANCE_KM * 1.1
    f = 1.0 / 1.1 ** 2
    for fn in (usno.moon_direct_normal_lux, usno.moon_sky_horizontal_lux, usno.moon_horizontal_lux):
        assert fn(35.0, 40.0, d) == pytest.approx(f * fn(35.0, 40.0), rel=1e-12), fn.__name__
    sun = usno.sun_horizontal_lux(-30.0)
    total = usno.total_horizontal_lux(-30.0, 35.0, 40.0, distance_km=d)
    assert total - sun - usno.NIGHT_SKY_LUX == pytest.approx(f * usno.moon_horizontal_lux(35.0, 40.0), rel=1e-12)


@pytest.mark.parametrize("model", ["janiczek1987", "urban2013"])
def test_a_distance_must_be_positive_and_is_named(model):
    for bad in (0.0, -1.0):
        with pytest.raises(InputError, match="distance_km must be > "):
            usno.moon_horizontal_lux(30.0, 10.0, bad, model=model)
    assert np.isfinite(usno.moon_horizontal_lux(30.0, 10.0, 1.0e4, model=model))


def test_the_supplement_parallax_needs_a_distance_beyond_the_earth_radius():
    """urban2013's L3 = 2 log10(HP/0.951°) with HP = asin(6378.14 km / d): a distance inside
    the Earth (or NaN) has no parallax and is refused by name, not turned into 0 lux."""
    for bad in (0.5, 1.0, 5000.0, 6378.14, float("nan")):
        with pytest.raises(InputError, match=r"distance_km must be > 6378\.14"):
            usno.moon_horizontal_lux(30.0, 10.0, bad, model="urban2013")
    assert usno.moon_horizontal_lux(30.0, 10.0, 6400.0, model="urban2013") > 0.0
    assert usno.moon_horizontal_lux(30.0, 10.0, 0.5) > 0.0  # the Circular's inverse square takes any d > 0


@pytest.mark.parametrize("model", ["janiczek1987", "urban2013"])
def test_the_phase_angle_is_folded(model):
    """α, −α, 360° − α and α + 360° are one phase (the elongation's cosine and sine in P; |α|
    in the Supplement's L2 = −8.68e-3 α − 2.2e-9 α⁴)."""
    for a in (0.0, 20.0, 90.0, 170.0, 180.0):
        base = usno.moon_horizontal_lux(40.0, a, model=model)
        for same in (-a, 360.0 - a, a + 360.0, -a - 720.0):
            assert usno.moon_horizontal_lux(40.0, same, model=model) == pytest.approx(base, rel=1e-9, abs=1e-300), \
                (model, a, same)
    if model == "urban2013":  # the Supplement's L2 between two phases, at one altitude
        ratio = usno.moon_horizontal_lux(40.0, 60.0, model=model) / usno.moon_horizontal_lux(40.0, 0.0, model=model)
        assert math.log10(ratio) == pytest.approx(-8.68e-3 * 60.0 - 2.2e-9 * 60.0 ** 4, abs=1e-12)


# ------------------------------------------------------------------------------ sky condition
def test_the_sky_condition_divides_every_term():
    sk = 3.0
    pairs = [
        (lambda c: usno.sun_horizontal_lux(20.0, cloud_divisor=c)),
        (lambda c: usno.sun_horizontal_lux(20.0, cloud_divisor=c, model="urban2013")),
        (lambda c: usno.sun_direct_normal_lux(20.0, cloud_divisor=c)),
        (lambda c: usno.sun_sky_horizontal_lux(20.0, cloud_divisor=c)),
        (lambda c: usno.twilight_sky_lux(-4.0, cloud_divisor=c)),
        (lambda c: usno.twilight_sky_lux(-4.0, cloud_divisor=c, model="urban2013")),
        (lambda c: usno.moon_direct_normal_lux(30.0, 20.0, cloud_divisor=c)),
        (lambda c: usno.moon_sky_horizontal_lux(30.0, 20.0, cloud_divisor=c)),
        (lambda c: usno.moon_horizontal_lux(30.0, 20.0, cloud_divisor=c)),
        (lambda c: usno.moon_horizontal_lux(30.0, 20.0, cloud_divisor=c, model="urban2013")),
        (lambda c: usno.total_horizontal_lux(20.0, 30.0, 20.0, cloud_divisor=c)),
        (lambda c: usno.total_horizontal_lux(-30.0, -10.0, 20.0, cloud_divisor=c)),  # the night sky alone
    ]
    for i, f in enumerate(pairs):
        assert f(sk) * sk == pytest.approx(f(1.0), rel=1e-12), i
    night = (usno.total_horizontal_lux(-30.0, -10.0, 20.0) - usno.sun_horizontal_lux(-30.0)
             - usno.moon_horizontal_lux(-10.0, 20.0))
    assert night == pytest.approx(usno.NIGHT_SKY_LUX, rel=1e-9)


def test_the_total_is_sun_plus_moon_plus_the_night_sky():
    for hs, hm, a in ((30.0, 40.0, 10.0), (-3.0, 20.0, 90.0), (-40.0, 60.0, 0.0)):
        d = 370_000.0
        want = usno.sun_horizontal_lux(hs) + usno.moon_horizontal_lux(hm, a, d) + usno.NIGHT_SKY_LUX
        assert usno.total_horizontal_lux(hs, hm, a, d) == pytest.approx(want, rel=1e-12)
        assert usno.total_horizontal_lux(hs, hm, a, distance_km=d) > usno.sun_horizontal_lux(hs)


# ------------------------------------------------------------------------------ nodata and errors
def test_nodata_in_is_nodata_out():
    nan = float("nan")
    assert np.isnan(usno.sun_horizontal_lux(nan))
    assert np.isnan(usno.sun_horizontal_lux(nan, model="urban2013"))
    for model in ("janiczek1987", "urban2013"):
        assert np.isnan(usno.moon_horizontal_lux(nan, 20.0, model=model)), model
        assert np.isnan(usno.moon_horizontal_lux(30.0, nan, model=model)), model
    out = usno.moon_horizontal_lux(np.array([30.0, nan, 30.0]), np.array([20.0, 20.0, nan]), model="urban2013")
    assert np.isfinite(out[0]) and np.isnan(out[1]) and np.isnan(out[2])
    out = usno.sun_horizontal_lux(np.array([10.0, nan]), model="urban2013")
    assert np.isfinite(out[0]) and out[0] > 0 and np.isnan(out[1])


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -0.1])
def test_a_bad_extinction_is_refused_and_named(bad):
    with pytest.raises(InputError, match=r"extinction_mag must be a finite number >= 0"):
        nightsky.night_background_horizontal_lux(model="krisciunas1991", extinction_mag=bad)


def test_the_krisciunas_schaefer_sky_integrated_over_the_hemisphere():
    """The night background of model krisciunas1991 is K&S Eq. 2 — B(z) = B_zen ·
    10^(−0.4 k (X − 1)) · X, X = (1 − 0.96 sin² z)^−½ — integrated over the sky, weighted by
    cos z (horizontal illuminance), done here by quadrature."""
    mu, k = 21.6, 0.172
    b_zen = float(nightsky.sky_luminance_cd_m2(mu))
    z = np.linspace(0.0, math.pi / 2, 20001)
    x = (1.0 - 0.96 * np.sin(z) ** 2) ** -0.5
    b = b_zen * 10.0 ** (-0.4 * k * (x - 1.0)) * x
    e = 2.0 * math.pi * np.trapezoid(b * np.cos(z) * np.sin(z), z)
    got = float(nightsky.night_background_horizontal_lux(model="krisciunas1991", zenith_mag_arcsec2=mu,
                                                         extinction_mag=k))
    assert got == pytest.approx(e, rel=2e-4)


# ------------------------------------------------------------------------------ float32 inputs
ALT = np.array([0.1, 12.3, 33.3, 61.7])  #: [deg]; none of them a float32 exactly
DIST = np.array([357_123.4, 370_001.7, 384_400.3, 406_699.9])  #: [km]


@pytest.mark.parametrize("name, fn, values", [
    ("apparent_altitude_deg", lambda v: usno.apparent_altitude_deg(v), ALT),
    ("apparent_altitude_deg moon", lambda v: usno.apparent_altitude_deg(v, body="moon"), ALT),
    ("sun_horizontal_lux", lambda v: usno.sun_horizontal_lux(v), ALT),
    ("sun_horizontal_lux urban2013", lambda v: usno.sun_horizontal_lux(v, model="urban2013"), ALT),
    ("moon_horizontal_lux phase", lambda v: usno.moon_horizontal_lux(30.0, v), ALT),
    ("moon_horizontal_lux urban2013 phase", lambda v: usno.moon_horizontal_lux(30.0, v, model="urban2013"), ALT),
    ("moon_horizontal_lux urban2013 distance", lambda v: usno.moon_horizontal_lux(30.0, 20.0, v, model="urban2013"),
     DIST),
    ("moon_horizontal_lux distance", lambda v: usno.moon_horizontal_lux(30.0, 20.0, v), DIST),
    ("night background zenith mag", lambda v: nightsky.night_background_horizontal_lux(
        model="krisciunas1991", zenith_mag_arcsec2=v), 20.0 + ALT / 30.0),
    ("night background extinction", lambda v: nightsky.night_background_horizontal_lux(
        model="krisciunas1991", extinction_mag=v), ALT / 100.0),
    ("turbidity_from_visibility", lambda v: atmosphere.turbidity_from_visibility(v), ALT + 1.0),
    ("extinction_coefficient_turbidity", lambda v: atmosphere.extinction_coefficient_turbidity(v), ALT / 10.0 + 2.0),
    ("lux_to_magnitude", lambda v: moonmag.lux_to_magnitude(v), ALT / 100.0),
])
def test_float32_inputs_are_computed_in_float64(name, fn, values):
    """The hard case 'float32 inputs': a float32 value gives exactly what its float64 value
    gives (promoted on the way in), not a float32 computation 1e-7 off."""
    v32 = values.astype(np.float32)
    for v in v32:
        got, want = fn(v), fn(np.float64(v))
        assert np.asarray(got).dtype == np.float64, name
        assert np.array_equal(got, want), (name, v, got, want)
    got, want = fn(v32), fn(v32.astype(np.float64))
    assert np.asarray(got).dtype == np.float64 and np.array_equal(got, want), name


# ------------------------------------------------------------------------------ the Moon's phase laws
def test_allen_s_table_is_extrapolated_past_its_last_node_along_its_last_step():
    """Allen's phase law ends at 160°; beyond, the magnitude continues the table's last step
    (150° → 160°) linearly, from the published rows (typed in tests/data), and is continuous
    at 160°."""
    from test_validated_models import ref

    a, dm = np.array(ref.ALLEN_PHASE_LAW_DEG_DMAG).T
    slope = (dm[-1] - dm[-2]) / (a[-1] - a[-2])
    for x in (160.0, 161.0, 165.0, 170.0, 179.0, 180.0):
        want = ref.ALLEN_FULL_MOON_V_MAG + dm[-1] + slope * (x - a[-1])
        assert moonmag.moon_magnitude_v(x, model="allen1973") == pytest.approx(want, abs=1e-9), x
    below = moonmag.moon_magnitude_v(a[-1] - 1e-9, model="allen1973")
    assert abs(moonmag.moon_magnitude_v(a[-1] + 1e-9, model="allen1973") - below) < 1e-6


@pytest.mark.parametrize("model", ["krisciunas1991", "allen1973"])
def test_the_phase_laws_fold_the_phase_angle(model):
    for a in (0.0, 3.0, 45.0, 150.0, 170.0, 180.0):
        base = moonmag.moon_magnitude_v(a, model=model)
        for same in (-a, 360.0 - a, a + 360.0, -a - 720.0):
            assert moonmag.moon_magnitude_v(same, model=model) == pytest.approx(base, abs=1e-9), (model, a, same)


def test_the_default_phase_law_is_krisciunas_schaefer():
    for a in (0.0, 40.0, 120.0):
        assert moonmag.moon_magnitude_v(a) == moonmag.moon_magnitude_v(a, model="krisciunas1991")


def test_a_float32_phase_angle_is_computed_in_float64():
    v32 = np.radians(ALT * 2.0).astype(np.float32)
    for model in ("krisciunas1991", "allen1973"):
        got = moonmag.moon_toa_illuminance_lux(v32, model=model)
        want = moonmag.moon_toa_illuminance_lux(v32.astype(np.float64), model=model)
        assert got.dtype == np.float64 and np.array_equal(got, want), model


@pytest.mark.parametrize("model", ["janiczek1987", "urban2013"])
def test_twilight_is_zero_with_the_sun_up_and_nodata_stays_nodata(model):
    """twilight_sky_lux is the Sun's sky light while the Sun is down: 0 for h > 0 (by day the
    sky term belongs to sun_horizontal_lux), positive just below 0°, NaN for NaN."""
    h = np.array([0.01, 0.5, 1.0, 30.0])
    assert np.all(usno.twilight_sky_lux(h, model=model) == 0.0)
    assert usno.twilight_sky_lux(-0.5, model=model) > 1.0
    out = usno.twilight_sky_lux(np.array([-3.0, np.nan, 5.0]), model=model)
    assert out[0] > 0.0 and np.isnan(out[1]) and out[2] == 0.0
    assert np.shape(usno.twilight_sky_lux(np.zeros((2, 3)) - 5.0, model=model)) == (2, 3)
    assert np.shape(usno.sun_horizontal_lux(np.zeros((2, 3)) + 5.0, model="urban2013")) == (2, 3)
