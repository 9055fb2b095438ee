"""Instants and calendars as a user meets them: what is accepted, what is refused and how, and
what float32 or odd numpy inputs do (issue 13: the timescale survivors).

References: Python's :mod:`calendar` (proleptic Gregorian month lengths), ERFA ``jd2cal``
(the Gregorian calendar of a Julian date), the Julian calendar's rule (every fourth year is a
leap year, Meeus ch. 7), ISO 8601 (years 0000-9999 in four digits, others signed and expanded).
"""
from __future__ import annotations

import calendar
import datetime as dt
import warnings

import erfa
import numpy as np
import pytest

from geoillum.errors import GeoillumWarning, InputError
from geoillum.astro.timescale import (
    calendar_from_jd,
    datetime64_to_jd,
    datetime_to_jd,
    day_of_year,
    decimal_year,
    delta_t_seconds,
    jd_range,
    jd_to_datetime64,
    jd_to_iso,
    julian_centuries,
    julian_date,
    parse_instant,
    parse_step_seconds,
    parse_utc_offset_h,
)

SECOND = 1.0 / 86400.0  #: [d]


# ------------------------------------------------------------------------------ month lengths
def _julian_month_days(y, m):
    """Days of a month in the Julian calendar: February has 29 in every year divisible by 4."""
    return 29 if (m == 2 and y % 4 == 0) else calendar.monthrange(2001, m)[1]  # 2001: not leap


GREGORIAN_YEARS = (1583, 1600, 1700, 1900, 2000, 2024, 2026, 2100, 2400, 9999)
JULIAN_YEARS = (-4712, -1, 0, 4, 100, 1300, 1500, 1503, 1504, 1582)


@pytest.mark.parametrize("year", GREGORIAN_YEARS + JULIAN_YEARS)
def test_every_month_accepts_its_last_day_and_refuses_the_next(year):
    for m in range(1, 13):
        last = calendar.monthrange(year, m)[1] if year > 1582 else _julian_month_days(year, m)
        ys = f"{year:04d}" if year >= 0 else f"{year:05d}"
        parse_instant(f"{ys}-{m:02d}-{last:02d}T12:00Z")
        with pytest.raises(InputError, match=rf"has {last} days"):
            parse_instant(f"{ys}-{m:02d}-{last + 1:02d}T12:00Z")


def test_calendar_from_jd_matches_erfa_on_every_day_1582_to_2600():
    jd = np.arange(2299160.5, 2671000.5, 1.0) + 0.25  # every day from 1582-10-15, at 06:00
    y, m, d = calendar_from_jd(jd)
    ey, em, ed, ef = erfa.jd2cal(jd, 0.0)
    assert np.array_equal(y, ey) and np.array_equal(m, em)
    assert np.array_equal(np.floor(d), ed) and np.allclose(d - np.floor(d), ef, atol=1e-9)


def test_calendar_from_jd_inverts_the_julian_calendar_on_every_day_before_1582():
    """The Julian-calendar days, counted from the rules (every day from -4712 to 1582-10-04)."""
    n = int(julian_date(1582, 10, 4) + 0.5) + 1
    jd = np.arange(n) - 0.5  # 00:00 of each day
    y, m, d = calendar_from_jd(jd)
    assert np.array_equal(julian_date(y, m, d), jd)
    assert (y[0], m[0], d[0]) == (-4712, 1, 1) and (y[-1], m[-1], d[-1]) == (1582, 10, 4)
    assert np.all(d >= 1) and np.all(d <= 31)


# ------------------------------------------------------------------------------ float32 and numpy inputs
def test_float32_inputs_are_computed_in_float64():
    """float32 holds a Julian date only to ~0.25 d: every function promotes it first."""
    jd32 = np.float32(2461000.5)  # exactly representable
    for f in (julian_centuries, decimal_year, day_of_year, delta_t_seconds):
        got = np.asarray(f(jd32))
        assert got.dtype == np.float64 and got == f(np.float64(jd32)), f.__name__
    for a, b in zip(calendar_from_jd(jd32 + np.float32(0.25)), calendar_from_jd(np.float64(jd32) + 0.25)):
        assert a == b
    assert jd_to_datetime64(np.float32(2451545.25)) == np.datetime64("2000-01-01T18:00:00.000")
    # float32 Julian dates that float32 arithmetic would get wrong (a day, a year, 1.5 h off)
    for jd in (4733300.5, 5295981.0):
        assert [float(v) for v in calendar_from_jd(np.float32(jd))] == [float(v) for v in calendar_from_jd(jd)]
    assert day_of_year(np.float32(4799017.5)) == day_of_year(4799017.5)
    assert jd_to_datetime64(np.float32(1000000.3125)) == jd_to_datetime64(1000000.3125)
    hours = julian_date(2026, 12, 24, np.float32(22.0), np.float32(13.0), np.float32(47.25))
    assert hours.dtype == np.float64
    assert hours == julian_date(2026, 12, 24, 22.0, 13.0, 47.25)


def test_julian_date_returns_a_scalar_for_scalars_and_an_array_for_arrays():
    one = julian_date(2000, 1, 1, 12)
    assert isinstance(one, np.float64) and not isinstance(one, np.ndarray) and one == 2451545.0
    many = julian_date([2000, 2000], 1, 1, 12)
    assert isinstance(many, np.ndarray) and many.shape == (2,)


def test_julian_date_seconds_match_erfa_to_a_few_float64_ulps():
    rng = np.random.default_rng(3)
    y, m, d = rng.integers(1583, 2500, 2000), rng.integers(1, 13, 2000), rng.integers(1, 29, 2000)
    hh, mi, ss = rng.integers(0, 24, 2000), rng.integers(0, 60, 2000), rng.uniform(50.0, 60.0, 2000)
    d1, d2 = erfa.cal2jd(y, m, d)
    want = d1 + d2 + (hh * 3600.0 + mi * 60.0 + ss) / 86400.0
    assert np.max(np.abs(julian_date(y, m, d, hh, mi, ss) - want)) <= 4 * np.spacing(2.5e6)


@pytest.mark.parametrize(("value", "want"), [
    ("2000-01-01T12:00:00", 2451545.0),  # a string: read as datetime64
    (np.datetime64("2000", "Y"), 2451544.5),
    (np.datetime64("2000-01-06", "W"), 2451549.5),  # numpy's weeks start on Thursdays from 1970
    (np.datetime64("2000-01-01T12:00:00.000000001", "ns"), 2451545.0 + 1e-9 * SECOND),
])
def test_datetime64_of_any_unit_or_a_string(value, want):
    assert datetime64_to_jd(value) == pytest.approx(want, abs=1e-6 * SECOND)


def test_datetime64_to_jd_returns_a_scalar_for_a_scalar():
    one = datetime64_to_jd(np.datetime64("2000-01-01T12:00"))
    assert isinstance(one, np.float64) and not isinstance(one, np.ndarray) and one == 2451545.0


def test_not_a_time_is_nan():
    assert np.isnan(datetime64_to_jd(np.datetime64("NaT")))  # numpy's generic unit
    got = datetime64_to_jd(np.array(["2000-01-01T12:00", "NaT"], dtype="datetime64[m]"))
    assert got[0] == 2451545.0 and np.isnan(got[1])


def test_datetime_to_jd_reads_aware_datetimes_in_utc_and_naive_ones_as_utc():
    aware = dt.datetime(2026, 12, 24, 23, 0, tzinfo=dt.timezone(dt.timedelta(hours=1)))
    naive = dt.datetime(2026, 12, 24, 22, 0)
    assert datetime_to_jd(aware) == datetime_to_jd(naive) == parse_instant("2026-12-24T22:00Z")


# ------------------------------------------------------------------------------ formatting
@pytest.mark.parametrize(("text", "iso"), [
    ("0000-03-01T00:00Z", "0000-03-01T00:00:00Z"),
    ("9999-12-31T23:59:59Z", "9999-12-31T23:59:59Z"),
    ("-0001-03-01T06:00Z", "-0001-03-01T06:00:00Z"),
    ("-4712-01-01T12:00Z", "-4712-01-01T12:00:00Z"),
])
def test_jd_to_iso_writes_iso_8601_years(text, iso):
    """Four digits for 0000-9999; a sign and at least four digits otherwise."""
    assert jd_to_iso(parse_instant(text)) == iso


# ------------------------------------------------------------------------------ ranges
@pytest.mark.parametrize(("span_s", "step_s", "n"), [
    (0.0, 900.0, 1), (86400.0, 900.0, 97), (86400.0 + 899.5, 900.0, 97), (86400.0 + 900.0, 900.0, 98),
    (3 * 86400.0 + 3599.9, 3600.0, 73), (10.0, 0.5, 21), (60.0, 0.1, 601), (3600.0, 1.0, 3601),
])
def test_jd_range_ends_at_or_before_the_end_and_steps_exactly(span_s, step_s, n):
    """The end is included when it is a whole number of steps after the start (it was dropped
    for steps under ~40 s: the float64 JD difference came out a few µs short)."""
    start = parse_instant("2026-12-24T00:00Z")
    jd = jd_range(start, start + span_s * SECOND, step_s)
    assert jd.size == n and jd.dtype == np.float64
    assert np.allclose(np.diff(jd) * 86400.0, step_s, rtol=0, atol=1e-4)
    assert (jd[-1] - start) * 86400.0 == pytest.approx((n - 1) * step_s, abs=1e-4)


def test_jd_range_refuses_an_end_before_its_start():
    with pytest.raises(InputError, match="end time is before the start time"):
        jd_range(2461000.5, 2461000.4, 900.0)


# ------------------------------------------------------------------------------ messages
def test_a_bad_instant_names_its_key_and_the_text():
    with pytest.raises(InputError) as err:
        parse_instant("yesterday", what="times.start")
    assert str(err.value).startswith("times.start: cannot parse 'yesterday': not an ISO 8601 time")
    with pytest.raises(InputError) as err:
        parse_instant("yesterday")
    assert str(err.value).startswith("time: cannot parse 'yesterday'")
    with pytest.raises(InputError) as err:
        parse_instant("yesterday", what=None)
    assert str(err.value).startswith("cannot parse 'yesterday'")


@pytest.mark.parametrize(("text", "says"), [
    ("-4713-12-31T00:00Z", "year -4713 is outside -4712..9999"),
    ("10000-01-01T00:00Z", "year 10000 is outside -4712..9999"),
    ("2026-13-01T00:00Z", "month 13 does not exist"),
    ("2026-00-01T00:00Z", "month 0 does not exist"),
    ("2026-01-01T25:00Z", "hour 25 does not exist"),
    ("2026-01-01T24:01Z", "hour 24 does not exist"),
    ("2026-01-01T23:60Z", "minute 60 does not exist"),
    ("2026-01-01T23:59:61Z", "second 61 does not exist"),
    ("2026-02-29T00:00Z", "2026-02 has 28 days"),
    ("2026-04-31T00:00Z", "2026-04 has 30 days"),
    ("2026-01-01T00:00+15:00", "+15:00 is not in use"),
    ("2026-01-01T00:00-12:30", "-12:30 is not in use"),
    ("2026-01-01T00:00+01:75", "'+01:75' is not a UTC offset"),
])
def test_each_bad_field_is_named_with_its_value(text, says):
    with pytest.raises(InputError) as err:
        parse_instant(text)
    assert says in str(err.value)


@pytest.mark.parametrize(("text", "iso"), [
    ("-4712-01-01T12:00Z", "-4712-01-01T12:00:00Z"), ("9999-12-31T23:59:59Z", "9999-12-31T23:59:59Z"),
    ("2026-01-01T24:00Z", "2026-01-02T00:00:00Z"), ("2026-01-01T23:59:59.7Z", "2026-01-02T00:00:00Z"),
    ("2026-01-01T09:00+14:00", "2025-12-31T19:00:00Z"), ("2026-01-01T00:00-12:00", "2026-01-01T12:00:00Z"),
    ("2026-01-01T00:00+0530", "2025-12-31T18:30:00Z"), ("2026-01-01T00:00-05", "2026-01-01T05:00:00Z"),
    ("2026-01-01 00:00 UTC", "2026-01-01T00:00:00Z"), ("2026-01-01T00:00z", "2026-01-01T00:00:00Z"),
    ("2026-01-01T06", "2026-01-01T06:00:00Z"), ("2026-01-01", "2026-01-01T00:00:00Z"),
])
def test_the_edges_of_what_is_accepted(text, iso):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and none of them warns
        assert jd_to_iso(parse_instant(text)) == iso


def test_utc_offsets_at_the_edges_of_those_in_use():
    assert parse_utc_offset_h("+14:00") == 14.0 and parse_utc_offset_h("-12:00") == -12.0
    assert parse_utc_offset_h("+05:45") == pytest.approx(5.75) and parse_utc_offset_h("-0930") == -9.5
    assert parse_utc_offset_h("+01:59") == pytest.approx(1.0 + 59 / 60)


def test_a_leap_second_is_the_next_minute_with_a_warning_unless_asked_not_to():
    with pytest.warns(GeoillumWarning, match=r"times\.end: '2016-12-31T23:59:60Z' has second 60 "
                                            r"\(a leap second\), read as 2017-01-01T00:00:00Z") as rec:
        jd = parse_instant("2016-12-31T23:59:60Z", what="times.end")
    assert len(rec) == 1 and jd == parse_instant("2017-01-01T00:00Z")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert parse_instant("2016-12-31T23:59:60Z", warn=False) == jd
        parse_instant("2016-12-31T23:59:59Z")  # no leap second: no warning


@pytest.mark.parametrize(("text", "seconds"), [
    ("15min", 900.0), ("0.5s", 0.5), ("1 h", 3600.0), ("2hours", 7200.0), ("1d", 86400.0), ("+30sec", 30.0)])
def test_steps(text, seconds):
    assert parse_step_seconds(text) == seconds


@pytest.mark.parametrize(("text", "says"), [
    ("fast", "step: cannot parse 'fast'; write a number and a unit"),
    ("-15min", "step: must be positive, got '-15min'"),
    ("0h", "step: must be positive, got '0h'"),
])
def test_a_bad_step_names_its_key(text, says):
    with pytest.raises(InputError) as err:
        parse_step_seconds(text)
    assert str(err.value).startswith(says)
    with pytest.raises(InputError) as err:
        parse_step_seconds(text, what="times.step")
    assert str(err.value).startswith("times.step: ")


# ------------------------------------------------------------------------------ more edges
@pytest.mark.parametrize(("kw", "says"), [(dict(month=13), "month must be an integer in 1..12, got 13"),
                                          (dict(day=32), "day must be in 1..31, got 32")])
def test_julian_date_names_the_bad_field_and_its_value(kw, says):
    with pytest.raises(InputError) as err:
        julian_date(**(dict(year=2000, month=1, day=1) | kw))
    assert str(err.value) == says
    with pytest.raises(InputError) as err:  # in an array: the bad values only
        julian_date(2000, [1, 13, 0, 12] if "month" in kw else 1, [1, 32, 5, 0] if "day" in kw else 1)
    assert str(err.value).endswith("got [13, 0]" if "month" in kw else "got [32, 0]")
    with pytest.raises(InputError) as err:  # many: the first five and how many more
        julian_date(2000, np.arange(13, 20) if "month" in kw else 1, np.arange(32, 39) if "day" in kw else 1)
    first = "[13, 14, 15, 16, 17]" if "month" in kw else "[32, 33, 34, 35, 36]"
    assert str(err.value).endswith(f"got {first} and 2 more")
    for n, tail in ((5, ""), (6, " and 1 more")):  # five are all shown; a sixth is counted
        with pytest.raises(InputError) as err:
            julian_date(2000, np.arange(13, 13 + n) if "month" in kw else 1, np.arange(32, 32 + n) if "day" in kw else 1)
        assert str(err.value).endswith(f"got {first}{tail}")


def test_delta_t_returns_a_scalar_for_a_scalar():
    one = delta_t_seconds(2461000.5)
    assert isinstance(one, np.float64) and not isinstance(one, np.ndarray)
    assert delta_t_seconds(np.array([2461000.5, 2461001.5])).shape == (2,)


def test_minutes_of_a_utc_offset_stop_at_59():
    with pytest.raises(InputError, match="is not a UTC offset"):
        parse_utc_offset_h("+01:60")


def test_a_year_past_9999_is_written_signed():
    """A night that starts on 9999-12-31 ends in the year 10000 (ISO 8601: signed, expanded)."""
    assert jd_to_iso(julian_date(10000, 1, 1, 6)) == "+10000-01-01T06:00:00Z"


def test_an_aware_datetime_is_read_in_utc_whatever_the_local_zone(monkeypatch):
    import time

    if not hasattr(time, "tzset"):
        pytest.skip("time.tzset: POSIX only")
    aware = dt.datetime(2026, 12, 24, 23, 0, tzinfo=dt.timezone(dt.timedelta(hours=1)))
    monkeypatch.setenv("TZ", "America/New_York")
    time.tzset()
    try:
        assert datetime_to_jd(aware) == parse_instant("2026-12-24T22:00Z")
    finally:
        monkeypatch.undo()
        time.tzset()
