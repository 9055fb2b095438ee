"""The warning for dates outside the validated 1950–2050 (geoillum.astro.ephemeris.warn_unvalidated_dates).

What it promises: one :class:`~geoillum.errors.GeoillumWarning` when any date lies outside
[1950-01-01, 2051-01-01) UT — none inside, however many dates — naming what was given, the
date farthest out (the earliest if any is before 1950, else the latest), how many of how many
when asked to count, and the measured direction errors of tests/test_user_mistakes.py
(Sun / Moon, 1600–2500 and around year 0) in that order.  Julian dates of the calendar dates are
from the USNO/Meeus tables (JD 2433282.5 = 1950 Jan 1.0, 2415020.5 = 1900 Jan 1.0,
2488069.5 = 2100 Jan 1.0, 2469807.5 = 2050 Jan 1.0).
"""
from __future__ import annotations

import warnings

import pytest

from geoillum.astro.ephemeris import FAR_ERROR_DEG, warn_unvalidated_dates
from geoillum.errors import GeoillumWarning

JD_1950 = 2433282.5
JD_2051 = 2469807.5 + 365.0  # 2051 Jan 1.0 (2050 is no leap year)
JD_1900 = 2415020.5
JD_2100 = 2488069.5
JD_1800 = 2378496.5  # 1800 Jan 1.0


def caught(jd, **kw):
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        warn_unvalidated_dates(jd, **kw)
    return [str(w.message) for w in got if issubclass(w.category, GeoillumWarning)]


@pytest.mark.parametrize("jd", [JD_1950, JD_1950 + 1e-6, JD_2051 - 1e-4, [JD_1950, JD_2051 - 1e-4, 2461000.5]],
                         ids=["1950-01-01T00:00", "just after", "2050-12-31T23:59:51", "several inside"])
def test_no_warning_inside_the_validated_span(jd):
    assert caught(jd) == []


@pytest.mark.parametrize("jd", [JD_2051, JD_1950 - 1e-5, JD_1900, JD_2100], ids=["2051-01-01T00:00", "just before 1950",
                                                                              "1900", "2100"])
def test_one_warning_at_and_beyond_the_edges(jd):
    assert len(caught(jd)) == 1


def test_the_message_names_what_the_farthest_date_and_the_measured_errors():
    (one,) = caught(JD_1900, what="times: [0]")
    assert one.startswith("times: [0]: 1900-01-01") and " is outside 1950–2050" in one, one
    near, far = FAR_ERROR_DEG["1600-2500"], FAR_ERROR_DEG["year 0"]
    assert f"within {near[0]}° / {near[1]}° over 1600–2500" in one, one
    assert f"({far[0]}° / {far[1]}° around year 0)" in one, one
    assert near[0] != near[1] and far[0] != far[1]  # so a swapped pair cannot pass
    assert "(" not in one.split(" is outside")[0].split(": ", 1)[1], one  # one date: no count


@pytest.mark.parametrize(("jd", "farthest"), [
    ([2461000.5, JD_1900, JD_1800, JD_2100], "1800-01-01"),  # any before 1950: the earliest
    ([JD_1900, 2461000.5], "1900-01-01"),
    ([2461000.5, JD_2051 + 10.0, JD_2100], "2100-01-01"),  # only after 2050: the latest
])
def test_the_farthest_date_out_is_named(jd, farthest):
    (msg,) = caught(jd)
    assert msg.split(": ", 1)[1].startswith(farthest), msg


def test_the_count_is_given_for_several_dates_when_asked():
    (two,) = caught([JD_1900, 2461000.5])
    assert "1900-01-01" in two and " (1 of 2 times) is outside" in two, two
    (three,) = caught([JD_1900, JD_2100, 2461000.5])
    assert " (2 of 3 times) is outside" in three, three
    (uncounted,) = caught([JD_1900, JD_2100, 2461000.5], counted=False)
    assert " times) is outside" not in uncounted and "of 3" not in uncounted, uncounted
    (single,) = caught([JD_1900])
    assert single.startswith("times: 1900-01-01"), single  # what defaults to "times"
    assert " is outside" in single and "of 1" not in single and "XX" not in single, single
