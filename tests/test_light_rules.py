"""Stated rules of the light models that the mutation run found unchecked (issue 13), each
against the published formula or the documented rule written out here, not against a stored
output:

* the opposition effect of Eq. 13 is exactly 1 beyond 7° (the paper: "else 1");
* the lunar terms of Eq. 11–13 compute a float32 phase angle or distance in float64;
* USNO's altitude check: within 1e-9° beyond ±90° (round-off of a zenith computation) an
  altitude is accepted and treated as exactly ±90°; beyond it, refused;
* the sky-condition divisor SK must be finite (NaN and ∞ are refused, like SK < 1);
* the Supplement's Moon phase angle is folded about 180° (α and 360° − α are one phase);
* the Supplement's table rows are joined by a smoothstep (C¹): half the step at the
  window's middle and no extra slope at either end;
* an unknown sky condition of Table 1 names the key and the choices;
* the Moon's magnitude laws and the Circular's P fold the phase just past 180°, compute float32
  inputs in float64, and refuse a distance ≤ 0; P's default altitude is the horizon (Z = 0).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.light import atmosphere, moonmag, sources, usno
from geoillum.errors import InputError
from test_usno_functions import _phase_function_lux  # the Circular's P, written out there


# ------------------------------------------------------------------------------ Eq. 13
@pytest.mark.parametrize("phi_deg", [7.0 + 1e-6, 7.5, 8.0, 10.0, 45.0, 120.0, 179.0])
def test_the_opposition_effect_is_one_beyond_seven_degrees(phi_deg):
    """Eq. 13: O_ef = 1.27 − 0.045·(|φ| − 1) for |φ| ≤ 7°, else 1."""
    for sign in (1.0, -1.0):
        assert sources.opposition_effect(math.radians(sign * phi_deg)) == 1.0


@pytest.mark.parametrize("phi_deg", [0.0, 1.0, 3.0, 6.5, 7.0])
def test_the_opposition_effect_inside_seven_degrees(phi_deg):
    want = 1.27 - 0.045 * (abs(phi_deg) - 1.0)
    assert sources.opposition_effect(math.radians(phi_deg)) == pytest.approx(want, rel=1e-12)
    assert sources.opposition_effect(math.radians(-phi_deg)) == pytest.approx(want, rel=1e-12)


ANGLES = np.radians(np.array([0.3, 2.0, 6.9, 7.3, 33.3, 91.7, 150.1, 179.3]))


@pytest.mark.parametrize("name, fn, values", [
    ("opposition_effect", sources.opposition_effect, ANGLES),
    ("lommel_seeliger_f", sources.lommel_seeliger_f, ANGLES),
    ("moon_extraterrestrial_lux_undeger phase",
     lambda v: sources.moon_extraterrestrial_lux_undeger(v, 384400.0), ANGLES),
    ("moon_extraterrestrial_lux_undeger distance",
     lambda v: sources.moon_extraterrestrial_lux_undeger(0.4, v),
     np.array([356400.7, 363104.3, 384400.1, 405696.9, 406700.3])),
])
def test_float32_lunar_terms_are_computed_in_float64(name, fn, values):
    """The hard case 'float32 inputs' in Eq. 11–13: a float32 value gives exactly what the
    same value in float64 gives (no float32 arithmetic inside, 1e-7 off)."""
    v32 = values.astype(np.float32)
    got, want = fn(v32), fn(v32.astype(np.float64))
    assert np.asarray(got).dtype == np.float64, name
    assert np.array_equal(got, want), (name, got, want)
    for v in v32:
        assert np.array_equal(fn(v), fn(np.float64(v))), (name, v)


# ------------------------------------------------------------------------------ USNO's checks
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_round_off_beyond_the_zenith_or_nadir_is_treated_as_exactly_ninety(sign):
    """A geometric altitude of 90° + 5e-10° (round-off of a zenith computation) is 90°: the same
    apparent altitude to the last bit, not refused and not 5e-10° beyond."""
    at, beyond = sign * 90.0, sign * (90.0 + 5e-10)
    for body in ("sun", "moon"):
        assert usno.apparent_altitude_deg(beyond, body=body) == usno.apparent_altitude_deg(at, body=body), body
    assert float(usno.apparent_altitude_deg(-90.0 - 5e-10)) == -90.0  # no refraction there: the clamp itself
    with pytest.raises(InputError, match="must be within"):
        usno.apparent_altitude_deg(sign * (90.0 + 1e-6))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_sky_condition_must_be_finite(bad):
    with pytest.raises(InputError, match="cloud_divisor must be a finite number >= 1"):
        usno.sun_horizontal_lux(20.0, cloud_divisor=bad)
    with pytest.raises(InputError, match="cloud_divisor"):
        usno.moon_horizontal_lux(20.0, 30.0, cloud_divisor=np.array([1.0, bad]))


@pytest.mark.parametrize("x", [0.25, 0.5, 0.99, 1.0])
def test_the_supplement_moon_phase_is_folded_about_180_degrees(x):
    """The Supplement's L2 takes the phase angle in [0°, 180°]: 180° + x is 180° − x."""
    for h in (10.0, 40.0):
        a = usno.moon_horizontal_lux(h, 180.0 + x, model="urban2013")
        b = usno.moon_horizontal_lux(h, 180.0 - x, model="urban2013")
        assert a == pytest.approx(b, rel=1e-12), (h, x)


# ------------------------------------------------------------------------------ the table's joins
def _row(row, h):
    """One published row: log10 E = c0 + c1·x + c2·x² + c3·x³, x = h/90 (the Supplement's form)."""
    c0, c1, c2, c3 = row[2:6]
    x = h / 90.0
    return c0 + c1 * x + c2 * x ** 2 + c3 * x ** 3


def test_the_rows_of_the_sun_table_are_joined_by_a_smoothstep():
    """Below each row boundary the lower row is shifted onto the upper row by a smoothstep
    3t² − 2t³ over the join width w: by half the step at the window's middle, by the whole step
    at the boundary, and with no extra slope at either end of the window (C¹)."""
    rows, w = usno.SUN_LOG_POLYNOMIALS, 0.2
    for upper, lower in zip(rows[:-1], rows[1:]):
        node = upper[0]
        step = _row(upper, node) - _row(lower, node)
        assert abs(step) > 1e-4, node  # every join moves something (else this test would be empty)

        def shift(h):
            return float(usno.joined_log_polynomial(rows, np.float64(h), w)) - _row(lower, h)

        assert shift(node - w / 2.0) == pytest.approx(step / 2.0, rel=1e-9, abs=1e-15), node
        assert shift(node - w / 4.0) == pytest.approx(step * (3 * 0.75 ** 2 - 2 * 0.75 ** 3), rel=1e-9), node
        assert shift(node - w - 1e-3) == pytest.approx(0.0, abs=1e-12), node  # below the window: the row itself
        d = 1e-5  # the extra slope at both ends of the window [dex/deg]: 0 for a C¹ join
        assert abs(shift(node - d) - step) / d < 0.01 * abs(step) / w, node
        assert abs(shift(node - w + d)) / d < 0.01 * abs(step) / w, node


def test_an_unknown_sky_condition_names_the_key_and_the_choices():
    with pytest.raises(InputError, match=r"atmosphere\.sky: unknown sky 'hazy'; choose one of \[.*'clear'"):
        atmosphere.extinction_coefficient_simple("hazy")


# ------------------------------------------------------------------------------ the Moon's magnitude laws
@pytest.mark.parametrize("model", ["krisciunas1991", "allen1973"])
def test_the_magnitude_laws_fold_the_phase_just_past_180_degrees(model):
    for x in (0.25, 0.5, 1.0):
        assert moonmag.moon_magnitude_v(180.0 + x, model=model) == pytest.approx(
            moonmag.moon_magnitude_v(180.0 - x, model=model), abs=1e-12), (model, x)


@pytest.mark.parametrize("name, fn, values", [
    ("moon_magnitude_v phase", lambda v: moonmag.moon_magnitude_v(v), np.array([0.3, 6.9, 33.3, 120.7, 170.1])),
    ("moon_magnitude_v phase allen", lambda v: moonmag.moon_magnitude_v(v, model="allen1973"),
     np.array([0.3, 6.9, 33.3, 120.7, 165.1])),
    ("moon_magnitude_v distance", lambda v: moonmag.moon_magnitude_v(30.0, distance_km=v),
     np.array([356400.7, 384400.1, 406700.3])),
    ("magnitude_to_lux", moonmag.magnitude_to_lux, np.array([-12.7, -10.1, -3.3, 0.0, 6.1])),
    ("usno moon_toa_normal_lux", usno.moon_toa_normal_lux, np.array([0.3, 33.3, 120.7, 179.3])),
])
def test_float32_magnitude_terms_are_computed_in_float64(name, fn, values):
    v32 = values.astype(np.float32)
    got, want = fn(v32), fn(v32.astype(np.float64))
    assert np.asarray(got).dtype == np.float64 and np.array_equal(got, want), (name, got, want)


def test_a_lunar_distance_must_be_positive():
    """moon_magnitude_v's contract: any d > 0 [km] scales by 5·log10(d / 384 400 km); 0 is refused."""
    with pytest.raises(InputError, match=r"distance_km must be > 0"):
        moonmag.moon_magnitude_v(30.0, distance_km=0.0)
    with pytest.raises(InputError, match=r"distance_km must be > 0"):
        moonmag.moon_magnitude_v(30.0, distance_km=np.array([384400.0, -1.0]))
    d = 0.5
    assert moonmag.moon_magnitude_v(30.0, distance_km=d) == pytest.approx(
        moonmag.moon_magnitude_v(30.0) + 5.0 * math.log10(d / 384400.0), abs=1e-12)


# ------------------------------------------------------------------------------ the Circular's P
@pytest.mark.parametrize("alpha", [0.0, 10.0, 60.0, 120.0, 170.0])
def test_the_circular_s_moon_above_the_atmosphere_is_p_at_the_horizon_by_default(alpha):
    """Without an altitude, P is evaluated with Z = 0 (the Circular's denominator 1 − 0.005 cos E)."""
    assert usno.moon_toa_normal_lux(alpha) == pytest.approx(_phase_function_lux(alpha, 0.0), rel=1e-12)
    assert usno.moon_extraterrestrial_lux(alpha) == pytest.approx(_phase_function_lux(alpha, 0.0), rel=1e-12)


@pytest.mark.parametrize("x", [0.25, 0.5, 1.0])
def test_the_circular_s_phase_is_folded_just_past_180_degrees(x):
    assert usno.moon_toa_normal_lux(180.0 + x) == pytest.approx(usno.moon_toa_normal_lux(180.0 - x), rel=1e-12,
                                                                abs=1e-300)
    assert usno.moon_toa_normal_lux(180.0 - x) > 0.0


# ------------------------------------------------------------------------------ air mass and Eq. 15
def _kasten1966_zenith(z_deg):
    """Kasten (1966) as published, in the zenith angle z [deg]: 1/(cos z + 0.15 (93.885 − z)^−1.253)."""
    return 1.0 / (math.cos(math.radians(z_deg)) + 0.15 * (93.885 - z_deg) ** -1.253)


def _kasten_young_1989_zenith(z_deg):
    """Kasten & Young (1989), Appl. Opt. 28, 4735: 1/(cos z + 0.50572 (96.07995 − z)^−1.6364)."""
    return 1.0 / (math.cos(math.radians(z_deg)) + 0.50572 * (96.07995 - z_deg) ** -1.6364)


@pytest.mark.parametrize("model, published", [("kasten1966", _kasten1966_zenith),
                                              ("kastenyoung1989", _kasten_young_1989_zenith)])
def test_the_air_mass_formulas_as_published(model, published):
    """Eq. 18 (Kasten 1966, MODEL-NOTES: the additive term in degrees) and Kasten & Young 1989,
    for α > −1°; 500 at and below −1° (Eq. 18's rule for both)."""
    for alt in (90.0, 60.0, 30.0, 10.0, 5.0, 2.0, 0.5, 0.0, -0.5, -0.99):
        assert atmosphere.airmass(alt, model=model) == pytest.approx(published(90.0 - alt), rel=1e-12), (model, alt)
    for alt in (-1.0, -1.5, -5.0, -90.0):
        assert atmosphere.airmass(alt, model=model) == 500.0, (model, alt)


def test_kasten_and_young_at_the_horizon_is_their_published_38():
    """Kasten & Young 1989: an air mass of 37.92 at the horizon (z = 90°)."""
    assert atmosphere.airmass(0.0, model="kastenyoung1989") == pytest.approx(37.92, abs=0.005)


def test_the_default_air_mass_is_the_paper_s_eq_16():
    for alt in (1.0, 30.0, 90.0):
        assert atmosphere.airmass(alt) == 1.0 / math.sin(math.radians(alt))
    with pytest.raises(ValueError, match="unknown air-mass model 'eq17'; choose 'eq16', 'kasten1966' or"):
        atmosphere.airmass(10.0, model="eq17")


@pytest.mark.parametrize("model", ["eq16", "kasten1966", "kastenyoung1989"])
def test_float32_air_masses_stay_float32(model):
    """Per-cell float32 altitudes (and their float32 sines) give float32 air masses, and float32
    transmissions: the engine's per-cell arrays keep their precision and halve their memory."""
    alt = np.array([-3.0, -1.0, 0.0, 0.5, 5.0, 45.0, 90.0], dtype=np.float32)
    sin = np.sin(np.radians(alt))
    for m in (atmosphere.airmass(alt, model=model), atmosphere.airmass(alt, model=model, sin_altitude=sin),
              atmosphere.airmass(alt, model=model, sin_altitude=sin.astype(np.float64))):
        assert m.dtype == np.float32, model
    np.testing.assert_allclose(atmosphere.airmass(alt, model=model),
                               atmosphere.airmass(alt.astype(np.float64), model=model), rtol=1e-5)
    m = atmosphere.airmass(alt, model=model)
    assert atmosphere.transmitted(128000.0, extinction_coefficient=0.21, airmass=m).dtype == np.float32
    assert atmosphere.transmitted(np.float64(128000.0), extinction_coefficient=0.21, airmass=m).dtype == np.float32


def test_an_extraterrestrial_array_is_computed_in_float64():
    e32 = np.array([1.0e5, 1.27e5, 0.17], dtype=np.float32)
    m = np.array([1.0, 2.0, 3.0], dtype=np.float32)
    got = atmosphere.transmitted(e32, extinction_coefficient=0.21, airmass=m)
    want = atmosphere.transmitted(e32.astype(np.float64), extinction_coefficient=0.21, airmass=m)
    assert got.dtype == np.float64 and np.array_equal(got, want)
    np.testing.assert_allclose(want, e32.astype(np.float64) * np.exp(-0.21 * m), rtol=1e-7)  # Eq. 15


# ------------------------------------------------------------------------------ Eq. 9, Eq. 10, 1/τ²
def test_the_inverse_square_sun_is_the_solar_constant_over_the_distance_squared():
    for tau in (0.98329, 1.0, 1.01671):
        assert sources.sun_extraterrestrial_lux(model="inverse_square", distance_au=tau) == pytest.approx(
            sources.SOLAR_ILLUMINANCE_CONSTANT_LUX / tau ** 2, rel=1e-15)
    tau32 = np.array([0.98329, 1.01671], dtype=np.float32)
    got = sources.sun_extraterrestrial_lux(model="inverse_square", distance_au=tau32)
    assert got.dtype == np.float64 and np.array_equal(
        got, sources.sun_extraterrestrial_lux(model="inverse_square", distance_au=tau32.astype(np.float64)))


def test_the_default_sun_distance_law_is_the_paper_s_eq_9():
    n = np.array([1.0, 3.0, 94.5, 185.0, 300.25])
    assert np.array_equal(sources.sun_extraterrestrial_lux(n), sources.sun_extraterrestrial_lux(n, model="eq9"))
    n32 = n.astype(np.float32)
    for model in ("eq9", "eq10"):
        got = sources.sun_extraterrestrial_lux(n32, model=model)
        assert got.dtype == np.float64 and np.array_equal(got, sources.sun_extraterrestrial_lux(
            n32.astype(np.float64), model=model)), model
    with pytest.raises(ValueError, match="unknown sun.distance model 'eq11'; choose 'eq9', 'eq10' or 'inverse_square'"):
        sources.sun_extraterrestrial_lux(10.0, model="eq11")
