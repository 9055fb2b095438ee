"""Julian date (Algorithm 1), calendar, day of year, instants and Delta T, against references
nobody here wrote: Meeus' worked examples (Astronomical Algorithms, 2nd ed., ch. 7), ERFA
(``erfa.cal2jd``, ``erfa.gmst82``, ``erfa.gmst06``) and a day count written from the calendar
rules alone.
"""
from __future__ import annotations

import datetime as dt
import warnings

import erfa
import numpy as np
import pytest

from geoillum.astro.coordinates import gmst_deg
from geoillum.errors import InputError
from geoillum.astro.timescale import (
    calendar_from_jd,
    datetime64_to_jd,
    datetime_to_jd,
    day_of_year,
    delta_t_seconds,
    jd_range,
    jd_to_datetime64,
    jd_to_iso,
    julian_date,
    parse_instant,
    parse_step_seconds,
)

DAY = 1.0
SECOND = 1.0 / 86400.0  # [d]
TIME_SECOND_DEG = 360.0 / 86400.0 * 1.002737909  # one second of sidereal time, as an angle [deg]

# (year, month, day[.fraction], hour, minute) -> JD; Meeus ch. 7 (examples 7.a, 7.b and the
# table of "more examples"), with the list.
MEEUS = [
    ((1957, 10, 4.81, 0, 0), 2436116.31),  # ex. 7.a: Sputnik 1
    ((333, 1, 27, 12, 0), 1842713.0),  # ex. 7.b: Julian calendar
    ((2000, 1, 1.5, 0, 0), 2451545.0),
    ((1999, 1, 1, 0, 0), 2451179.5),
    ((1987, 1, 27, 0, 0), 2446822.5),
    ((1987, 6, 19, 12, 0), 2446966.0),
    ((1988, 1, 27, 0, 0), 2447187.5),
    ((1988, 6, 19, 12, 0), 2447332.0),
    ((1900, 1, 1, 0, 0), 2415020.5),
    ((1600, 1, 1, 0, 0), 2305447.5),
    ((1600, 12, 31, 0, 0), 2305812.5),
    ((837, 4, 10, 7, 12), 2026871.8),
    ((-123, 12, 31, 0, 0), 1676496.5),
    ((-122, 1, 1, 0, 0), 1676497.5),
    ((-1000, 7, 12, 12, 0), 1356001.0),
    ((-1000, 2, 29, 0, 0), 1355866.5),
    ((-1001, 8, 17.9, 0, 0), 1355671.4),
    ((-4712, 1, 1.5, 0, 0), 0.0),
]


@pytest.mark.parametrize(("ymd", "expected"), MEEUS, ids=[f"{a[0]}-{a[1]}-{a[2]}" for a, _ in MEEUS])
def test_julian_date_meeus_examples(ymd, expected):
    y, m, d, hh, mi = ymd
    assert julian_date(y, m, d, hh, mi) == pytest.approx(expected, abs=1e-9 * DAY)


def test_julian_date_model_notes_checks():
    assert julian_date(2000, 1, 1, 12) == 2451545.0
    assert julian_date(-4712, 1, 1, 12) == 0.0
    assert julian_date(333, 1, 27, 12) == 1842713.0


def test_julian_date_matches_erfa_gregorian():
    rng = np.random.default_rng(7)
    n = 5000
    y = rng.integers(1583, 4000, n)
    m = rng.integers(1, 13, n)
    d = rng.integers(1, 29, n)
    hh, mi, ss = rng.integers(0, 24, n), rng.integers(0, 60, n), rng.uniform(0, 60, n)
    d1, d2 = erfa.cal2jd(y, m, d)
    expected = d1 + d2 + (hh + mi / 60.0 + ss / 3600.0) / 24.0
    assert np.max(np.abs(julian_date(y, m, d, hh, mi, ss) - expected)) <= 1e-6 * DAY


def test_julian_date_matches_erfa_on_the_last_day_of_every_month():
    y = np.repeat(np.arange(1583, 2501), 12)
    m = np.tile(np.arange(1, 13), 2501 - 1583)
    first_next = julian_date(np.where(m == 12, y + 1, y), np.where(m == 12, 1, m + 1), 1)
    d1, d2 = erfa.cal2jd(np.where(m == 12, y + 1, y), np.where(m == 12, 1, m + 1), 1)
    assert np.array_equal(first_next, d1 + d2)


def _julian_calendar_day_count(y, m, d):
    """JD at 00:00 of a Julian-calendar date from the calendar rules alone (no Algorithm 1).

    JD 0.0 is −4712-01-01 12:00, so −4712-01-01 00:00 is −0.5; every year divisible by 4
    (−4712 included) has 366 days; month lengths are the ordinary ones.
    """
    y = np.asarray(y, dtype=np.int64)
    leaps_before = (y - 1) // 4 - (-4712 - 1) // 4  # years −4712 .. y−1 divisible by 4
    days_before_year = 365 * (y + 4712) + leaps_before
    cum = np.array([0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334])
    leap = (y % 4 == 0) & (np.asarray(m) > 2)
    return -0.5 + days_before_year + cum[np.asarray(m) - 1] + leap + np.asarray(d) - 1


def test_julian_branch_matches_the_calendar_rules():
    rng = np.random.default_rng(11)
    n = 5000
    y = rng.integers(-4712, 1582, n)
    m = rng.integers(1, 13, n)
    d = rng.integers(1, 29, n)
    assert np.array_equal(julian_date(y, m, d), _julian_calendar_day_count(y, m, d))
    # and the last dates of the Julian calendar
    assert julian_date(1582, 10, 4) == _julian_calendar_day_count(1582, 10, 4)
    assert julian_date(1582, 10, 15) == julian_date(1582, 10, 4) + 1.0  # the switch: no gap in JD


def test_erfa_is_proleptic_gregorian_before_1582_by_design():
    """ERFA reads every date as Gregorian; geoillum (Algorithm 1) reads old dates as Julian."""
    d1, d2 = erfa.cal2jd(1582, 10, 4)
    assert julian_date(1582, 10, 4) - (d1 + d2) == 10.0  # 1582-10-04 Julian = 1582-10-14 Gregorian
    d1, d2 = erfa.cal2jd(1000, 1, 1)
    assert julian_date(1000, 1, 1) - (d1 + d2) == 5.0  # 6 days only after Julian 1000-02-29


@pytest.mark.parametrize("day", range(5, 15))
def test_the_ten_missing_days_of_1582_are_rejected(day):
    with pytest.raises(InputError, match="do not exist"):
        julian_date(1582, 10, day)
    with pytest.raises(InputError, match="do not exist"):
        parse_instant(f"1582-10-{day:02d}T12:00:00Z")


@pytest.mark.parametrize("bad", [dict(month=0), dict(month=13), dict(month=2.5), dict(day=0), dict(day=32)])
def test_julian_date_rejects_bad_fields(bad):
    args = dict(year=2000, month=1, day=1) | bad
    with pytest.raises(InputError):
        julian_date(**args)


def test_julian_date_is_float64_and_broadcasts():
    jd = julian_date(np.array([2000, 2001], dtype=np.int32), 1, np.float32(1.5))
    assert jd.dtype == np.float64 and jd.shape == (2,)
    assert isinstance(julian_date(2000, 1, 1), float | np.floating)


def test_calendar_from_jd_inverts_julian_date():
    rng = np.random.default_rng(3)
    jd = rng.uniform(0.0, 2634166.5, 20000)  # −4712 .. 2500
    y, m, d = calendar_from_jd(jd)
    assert np.max(np.abs(julian_date(y, m, d) - jd)) <= 1e-6 * DAY


def test_day_of_year():
    assert day_of_year(julian_date(2026, 1, 1)) == 1.0  # MODEL-NOTES: 1.0 at 00:00 UTC on 1 January
    assert day_of_year(julian_date(2026, 1, 1, 12)) == 1.5
    assert day_of_year(julian_date(2026, 12, 31, 18)) == 365.75
    assert day_of_year(julian_date(2024, 12, 31)) == 366.0  # leap year
    assert day_of_year(julian_date(1900, 3, 1)) == 60.0  # 1900 is not a Gregorian leap year
    assert day_of_year(julian_date(1500, 3, 1)) == 61.0  # 1500 is a Julian leap year


# ------------------------------------------------------------------------- sidereal time
def test_gmst_matches_erfa_gmst82():
    rng = np.random.default_rng(5)
    jd = rng.uniform(julian_date(1900, 1, 1), julian_date(2100, 1, 1), 20000)
    jd[:3] = [2451545.0, julian_date(1900, 1, 1), julian_date(2100, 1, 1)]
    ref = np.degrees(erfa.gmst82(2400000.5, jd - 2400000.5))
    err_s = np.abs((gmst_deg(jd) - ref + 180.0) % 360.0 - 180.0) / TIME_SECOND_DEG
    assert err_s.max() <= 0.001  # seconds of time: the same IAU 1982 expression


def test_gmst_matches_erfa_gmst06_within_a_tenth_of_a_second():
    rng = np.random.default_rng(6)
    jd = rng.uniform(julian_date(1900, 1, 1), julian_date(2100, 1, 1), 20000)
    tt = jd + delta_t_seconds(jd) * SECOND
    ref = np.degrees(erfa.gmst06(2400000.5, jd - 2400000.5, 2400000.5, tt - 2400000.5))
    err_s = np.abs((gmst_deg(jd) - ref + 180.0) % 360.0 - 180.0) / TIME_SECOND_DEG
    assert err_s.max() <= 0.1


def test_gmst_meeus_example_12a_and_12b():
    assert gmst_deg(2446895.5) == pytest.approx(197.693195, abs=1e-6)  # 1987-04-10 0h UT: 13h10m46.3668s
    assert gmst_deg(julian_date(1987, 4, 10, 19, 21)) == pytest.approx(128.7378734, abs=1e-6)  # 8h34m57.0896s


def test_gmst_keeps_float64_from_float32_input():
    jd32 = np.float32(2460000.5)  # exactly representable
    assert gmst_deg(jd32) == gmst_deg(2460000.5)


# ------------------------------------------------------------------------------ Delta T
def test_delta_t_matches_skyfield_builtin_table():
    import skyfield_data
    from skyfield.api import Loader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ts = Loader(skyfield_data.get_skyfield_data_path()).timescale(builtin=True)
    jd = np.linspace(julian_date(1900, 1, 1), julian_date(2026, 1, 1), 300)
    assert np.max(np.abs(delta_t_seconds(jd) - ts.ut1_jd(jd).delta_t)) <= 1.5
    assert delta_t_seconds(julian_date(2026, 1, 1)) == pytest.approx(69.0, abs=1.0)  # MODEL-NOTES


#: Delta T [s] at the start of a year (decimal year y.0), the table that Espenak & Meeus fitted
#: their polynomials to: "Five Millennium Canon of Solar Eclipses" (NASA/TP-2006-214141),
#: section 2.3 / NASA eclipse web site, "Historical values of Delta T"; before 1600 from
#: Morrison & Stephenson (2004), given to 10 s; 1700-1950 to 1 s; from 1955 to 0.1 s
ESPENAK_MEEUS_TABLE_S = {
    -500: 17190, -400: 15530, -300: 14080, -200: 12790, -100: 11640, 0: 10580, 100: 9600, 200: 8640,
    300: 7680, 400: 6700, 500: 5710, 600: 4740, 700: 3810, 800: 2960, 900: 2200, 1000: 1570, 1100: 1090,
    1200: 740, 1300: 490, 1400: 320, 1500: 200, 1600: 120, 1700: 9, 1750: 13, 1800: 14, 1850: 7,
    1900: -3, 1950: 29, 1955: 31.1, 1960: 33.2, 1965: 35.7, 1970: 40.2, 1975: 45.5, 1980: 50.5,
    1985: 54.3, 1990: 56.9, 1995: 60.8, 2000: 63.8, 2005: 64.7,
}


def _at_decimal_year(y):
    """The Julian date whose decimal year (2000 + (JD - J2000)/365.25, E&M's y) is exactly y."""
    return 2451545.0 + (y - 2000.0) * 365.25


@pytest.mark.parametrize("year", sorted(ESPENAK_MEEUS_TABLE_S))
def test_delta_t_reproduces_the_table_its_polynomials_were_fitted_to(year):
    """Each of E&M's pieces against the published values it was fitted to.  Tolerance: the
    table's own rounding plus E&M's stated fit error (a few seconds before 1600, where the
    table is given to 10 s and its uncertainty is minutes; under 0.5 s since)."""
    want = ESPENAK_MEEUS_TABLE_S[year]
    tol = max(5.0, 1e-3 * want) if year < 1600 else (0.5 if year <= 1950 else 0.15)
    assert float(delta_t_seconds(_at_decimal_year(year))) == pytest.approx(want, abs=tol)


@pytest.mark.parametrize("year", [-2000.0, -1000.0, -500.5, 2150.0, 2150.5, 2200.0, 3000.0])
def test_delta_t_outside_the_polynomials_is_the_long_term_parabola(year):
    """Before -500 and from 2150 on, E&M give Delta T = -20 + 32 u², u = (y - 1820)/100 [s]."""
    u = (year - 1820.0) / 100.0
    assert float(delta_t_seconds(_at_decimal_year(year))) == pytest.approx(-20.0 + 32.0 * u * u, abs=1e-6)


#: where geoillum's Delta T changes from one polynomial to the next [decimal year]
DELTA_T_JOINS = (500, 1600, 1700, 1800, 1860, 1900, 1920, 1941, 1961, 1986, 2005, 2015, 2050, 2150)


@pytest.mark.parametrize("year", DELTA_T_JOINS)
def test_delta_t_pieces_meet_at_their_joins(year):
    """E&M's pieces meet within 0.26 s at every join; the 2015 join between their 2005-2015
    polynomial and the line fitted to the IERS values (69.0 vs 67.6 s) is the one known step.
    The value exactly at the join is the next piece's, and just before it the previous one's."""
    at = float(delta_t_seconds(_at_decimal_year(year)))
    before = float(delta_t_seconds(_at_decimal_year(year - 1e-7)))
    after = float(delta_t_seconds(_at_decimal_year(year + 1e-7)))
    assert abs(after - at) < 1e-3  # the join belongs to the piece after it
    assert abs(at - before) <= (1.5 if year == 2015 else 0.3)
    if year == 2015:  # the step is there, not a year later: 69.0 s (E&M) to 67.6 s (IERS line)
        assert abs(at - before) > 1.0


def test_delta_t_is_finite_and_has_no_large_jumps_1600_2500():
    jd = np.linspace(julian_date(1600, 1, 1), julian_date(2500, 1, 1), 200001)  # ~1.6 d apart
    v = delta_t_seconds(jd)
    assert np.all(np.isfinite(v))
    assert np.max(np.abs(np.diff(v))) <= 2.0  # seconds; E&M pieces join within ~1.4 s


# ------------------------------------------------------------------------------ instants
def test_parse_instant_with_offset():
    assert parse_instant("2026-12-24T23:00:00+01:00") == pytest.approx(
        parse_instant("2026-12-24T22:00:00Z"), abs=1e-3 * SECOND)
    assert parse_instant("2026-12-24T17:30:00-04:30") == pytest.approx(
        parse_instant("2026-12-24T22:00:00Z"), abs=1e-3 * SECOND)
    assert parse_instant("2000-01-01T12:00:00") == 2451545.0  # no offset: UTC


@pytest.mark.parametrize("text", ["yesterday", "2026-13-01T00:00:00Z", "2026-02-30T00:00:00Z",
                                  "2025-02-29", "2026-01-01T25:00Z", "2026-01-01T24:30Z", ""])
def test_parse_instant_rejects(text):
    with pytest.raises(InputError):
        parse_instant(text)


def test_parse_instant_leap_days():
    parse_instant("2024-02-29T00:00:00Z")
    parse_instant("1500-02-29T00:00:00Z")  # Julian calendar
    with pytest.raises(InputError):
        parse_instant("1900-02-29T00:00:00Z")


def test_steps_and_ranges():
    assert parse_step_seconds("15min") == 900.0
    assert parse_step_seconds("1h") == 3600.0
    jd = jd_range(2451545.0, 2451545.0 + 1.0 / 24.0, 900.0)
    assert jd.size == 5 and jd.dtype == np.float64
    with pytest.raises(InputError):
        parse_step_seconds("-1h")


@pytest.mark.parametrize("year", [1600, 1700, 2000, 2262, 2300, 2500])
def test_datetime64_round_trip_in_1600_and_2500(year):
    jd = julian_date(year, 7, 4, 13, 14, 15.25)
    t = jd_to_datetime64(jd)
    assert str(t) == f"{year}-07-04T13:14:15.250"  # nanoseconds would overflow outside 1677–2262
    assert datetime64_to_jd(t) == pytest.approx(jd, abs=1e-3 * SECOND)
    assert jd_to_iso(jd) == f"{year}-07-04T13:14:15Z"
    assert datetime_to_jd(dt.datetime(year, 7, 4, 13, 14, 15, 250000)) == pytest.approx(jd, abs=1e-3 * SECOND)


def test_datetime64_of_any_unit():
    assert datetime64_to_jd(np.datetime64("2000-01-01T12:00:00", "ns")) == 2451545.0
    assert datetime64_to_jd(np.datetime64("2000-01-01", "D")) == 2451544.5
    assert datetime64_to_jd(np.datetime64("2000-01", "M")) == 2451544.5
