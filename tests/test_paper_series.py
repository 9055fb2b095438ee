"""Eq. 1 (the Sun) and Eq. 5 (the Moon) term by term, as the paper prints them (issue 13).

The DE421 comparisons (tests/test_ephemeris_de421.py) bound the series' total error at
0.02° (Sun) and 0.2° (Moon), which is the truncated series' own accuracy: a term of the
Moon's series is 0.0005–0.11 rad, and a dropped or mistyped small term (0.001 rad = 0.06°)
stays inside that bound.  So each series is also written here as the paper's table of
terms — coefficient and the integer multiples of the fundamental arguments — transcribed from
``../shared/paper/undeger-daytime-night-illumination.md`` (Eq. 1 and Eq. 5; the one change is
MODEL-NOTES' LU rate 8399.7091 for the printed 9399.7091), evaluated with ``np.sin``/``np.cos``,
and geoillum's λ, β, τ must equal it to float64 rounding over 1800–2200 (|T| ≤ 2, so the
arguments stay below 2e4 rad, whose ulp is 4e-12, and ``_fastmath``'s sines agree with
numpy's to ~1e-15).
"""
from __future__ import annotations

import numpy as np

from geoillum.astro.moon import moon_ecliptic
from geoillum.astro.sun import sun_ecliptic

AU_KM = 149597870.0  #: Eq. 5 "au (1 astronomical unit) is 149597870 km"
EARTH_RADII_PER_AU = 23455.0  #: Eq. 5 "radii_earth is 23455 per au"

#: Eq. 5 fundamental arguments [rad] = a + b·T
ARGS = {"LU": (3.8104, 8399.7091), "MU": (2.3554, 8328.6911), "MM": (6.23, 628.3019),
        "DD": (5.1985, 7771.3772), "FF": (1.6280, 8433.4663)}
#: Eq. 5, λ: LU + Σ c·sin(k_DD·DD + k_MU·MU + k_MM·MM + k_FF·FF); (c, k_DD, k_MU, k_MM, k_FF)
LAMBDA = [(0.1098, 0, 1, 0, 0), (0.0222, 2, -1, 0, 0), (0.0115, 2, 0, 0, 0), (0.0037, 0, 2, 0, 0),
          (-0.0032, 0, 0, 1, 0), (-0.002, 0, 0, 0, 2), (0.001, 2, 0, -2, 0), (0.001, 2, -1, -1, 0),
          (0.0009, 2, 1, 0, 0), (0.0008, 2, 0, -1, 0), (0.0007, 0, 1, -1, 0), (-0.0006, 1, 0, 0, 0),
          (-0.0005, 0, 1, 1, 0)]
#: Eq. 5, β: Σ c·sin(...)
BETA = [(0.0895, 0, 0, 0, 1), (0.0049, 0, 1, 0, 1), (0.0048, 0, 1, 0, -1), (0.003, 2, 0, 0, -1),
        (0.001, 2, -1, 0, 1), (0.0008, 2, -1, 0, -1), (0.0006, 2, 0, 0, 1)]
#: Eq. 5, τ = au / (Σ c·cos(...)) / radii_earth (the first term has no argument)
TAU = [(0.016593, 0, 0, 0, 0), (0.000904, 0, 1, 0, 0), (0.000166, 2, -1, 0, 0), (0.000137, 2, 0, 0, 0),
       (0.000049, 0, 2, 0, 0), (0.000015, 2, 1, 0, 0), (0.000009, 2, 0, -1, 0)]


def _jd():
    rng = np.random.default_rng(15)
    return np.concatenate([rng.uniform(2378496.5, 2524593.5, 4000), [2451545.0, 2378496.5, 2524593.5]])


def _series(terms, t, fn):
    a = {k: v[0] + v[1] * t for k, v in ARGS.items()}
    return sum(c * fn(kd * a["DD"] + ku * a["MU"] + km * a["MM"] + kf * a["FF"]) for c, kd, ku, km, kf in terms)


def _wrapped_diff(x, y):
    return (x - y + np.pi) % (2 * np.pi) - np.pi


def test_moon_eq5_term_by_term():
    jd = _jd()
    t = (jd - 2451545.0) / 36525.0
    lam, beta, dist = moon_ecliptic(jd)
    want_lam = ARGS["LU"][0] + ARGS["LU"][1] * t + _series(LAMBDA, t, np.sin)
    want_beta = _series(BETA, t, np.sin)
    want_dist = AU_KM / _series(TAU, t, np.cos) / EARTH_RADII_PER_AU
    assert np.abs(_wrapped_diff(lam, want_lam)).max() < 1e-10  # λ ~ 2e4 rad before the wrap: ulp 4e-12
    assert np.abs(beta - want_beta).max() < 1e-12
    np.testing.assert_allclose(dist, want_dist, rtol=1e-13)
    assert np.all((lam >= 0.0) & (lam < 2 * np.pi))
    # each term matters at this precision: the smallest (0.0005 rad) is 5e6 times the tolerance
    assert min(abs(c) for c, *_ in LAMBDA + BETA) > 1e6 * 1e-10


def test_sun_eq1_term_by_term():
    jd = _jd()
    t = (jd - 2451545.0) / 36525.0
    m = 6.24 + 628.302 * t
    want_lam = 4.895048 + 628.331951 * t + (0.033417 - 0.000084 * t) * np.sin(m) + 0.000351 * np.sin(2 * m)
    want_tau = 1.000140 - (0.016708 - 0.000042 * t) * np.cos(m) - 0.000141 * np.cos(2 * m)
    lam, beta, tau = sun_ecliptic(jd)
    assert np.abs(_wrapped_diff(lam, want_lam)).max() < 1e-11
    assert np.all(beta == 0.0)
    np.testing.assert_allclose(tau, want_tau, rtol=0, atol=1e-14)


def test_moon_phase_angle_eq6_as_corrected():
    """Eq. 6 with MODEL-NOTES' atan2: φ = atan2(R sin LE, τ_moon − R cos LE), LE = arccos(cos β·cos(λ_sun − λ_moon)),
    R = au·τ_sun [km]; evaluated here from Eq. 1 and Eq. 5 outputs and compared to float64 rounding."""
    from geoillum.astro.moon import phase_angle

    jd = _jd()
    sl, _, sd = sun_ecliptic(jd)
    ml, mb, md = moon_ecliptic(jd)
    le = np.arccos(np.cos(mb) * np.cos(sl - ml))
    r = AU_KM * sd
    want = np.arctan2(r * np.sin(le), md - r * np.cos(le))
    got = phase_angle(sl, sd, ml, mb, md)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert np.all((got >= 0.0) & (got <= np.pi))
    # the Sun's distance matters here: φ differs from π − LE by (τ_moon/R)·sin LE ≈ 0.0026 rad
    assert np.abs(got - (np.pi - le)).max() > 2e-3


def test_delta_t_moves_the_positions_to_tt_and_leaves_sidereal_time_in_ut():
    """compute_ephemeris(delta_t=True): Eq. 1 and Eq. 5 at TT = UT + ΔT, GMST (Algorithm 3) at UT.
    ΔT near 2000 is about 64 s (Espenak & Meeus: 63.8 s in 2000.0)."""
    from geoillum.astro.coordinates import gmst_deg
    from geoillum.astro.ephemeris import compute_ephemeris
    from geoillum.astro.timescale import delta_t_seconds

    jd = np.array([2451545.0, 2451545.0 + 3652.5, 2433282.5])
    e = compute_ephemeris(jd, delta_t=True)
    step_s = (e.jd_ephemeris - e.jd_ut) * 86400.0
    np.testing.assert_allclose(step_s, delta_t_seconds(jd), rtol=0, atol=1e-4)  # jd's ulp is 4e-5 s
    assert 63.0 < step_s[0] < 65.0
    np.testing.assert_allclose(e.sun_longitude_rad, sun_ecliptic(e.jd_ephemeris)[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(e.moon_longitude_rad, moon_ecliptic(e.jd_ephemeris)[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(e.gmst_rad, np.radians(gmst_deg(jd)), rtol=0, atol=1e-15)
    plain = compute_ephemeris(jd)
    assert np.all(plain.jd_ephemeris == jd)
    assert np.abs(plain.moon_longitude_rad - e.moon_longitude_rad).min() > 1e-5  # ~0.01° in 64 s: the Moon moved


def test_float32_and_integer_dates_are_read_as_float64():
    """Dates given as float32 or integers: the ephemeris of those values in float64, with float64 fields."""
    from geoillum.astro.ephemeris import compute_ephemeris

    jd64 = np.array([2451545.0, 2460000.0, 2433283.0])
    for jd in (jd64.astype(np.float32), jd64.astype(np.int64), [2451545, 2460000, 2433283]):
        e = compute_ephemeris(jd, delta_t=True)
        ref = compute_ephemeris(np.asarray(jd, dtype=np.float64), delta_t=True)
        assert e.jd_ut.dtype == np.float64 and e.jd_ephemeris.dtype == np.float64
        np.testing.assert_array_equal(e.moon_ra_rad, ref.moon_ra_rad)
        np.testing.assert_array_equal(e.gmst_rad, ref.gmst_rad)


def test_float32_inputs_of_eq3_and_eq6_are_read_as_float64():
    """Eq. 3's obliquity of a float32 T, and Eq. 6's phase angle of a float32 Sun distance: the
    float64 results of those values (numpy would keep a float32 array float32 through a product
    with a Python float)."""
    from geoillum.astro.coordinates import obliquity_rad
    from geoillum.astro.moon import phase_angle

    t32 = np.array([-2.0, 0.26, 1.7], dtype=np.float32)
    assert obliquity_rad(t32).dtype == np.float64
    np.testing.assert_array_equal(obliquity_rad(t32), obliquity_rad(t32.astype(np.float64)))
    jd = _jd()[:100]
    sl, _, sd = sun_ecliptic(jd)
    ml, mb, md = moon_ecliptic(jd)
    sd32 = sd.astype(np.float32)
    np.testing.assert_array_equal(phase_angle(sl, sd32, ml, mb, md), phase_angle(sl, sd32.astype(np.float64), ml, mb, md))


def test_algorithm3_gmst_matches_iau1982_over_four_millennia():
    """Algorithm 3 (MODEL-NOTES' reading, Meeus 12.4) is the IAU 1982 GMST: ERFA's gmst82 over
    years 0–4000 (|T| ≤ 20), where the T³ term reaches 2e-4°, to 5e-6° (float64 day counts)."""
    import erfa

    from geoillum.astro.coordinates import gmst_deg

    t = np.linspace(-20.0, 20.0, 161)
    jd = 2451545.0 + 36525.0 * t
    ref = np.degrees(erfa.gmst82(2400000.5, jd - 2400000.5))
    err = np.abs((gmst_deg(jd) - ref + 180.0) % 360.0 - 180.0)
    assert err.max() <= 5e-6, err.max()  # the T³ term there, 20³/38 710 000 = 2.1e-4°, is 40× this
