"""Time: Julian date (paper Algorithm 1), instants, day of year and Delta T.

All Julian dates are float64 days of UT (the paper's time scale).  float32 cannot hold a
Julian date (it resolves only ~0.25 day near JD 2.46e6), so every function here promotes
its inputs to float64.

References
----------
[1] J. Meeus, *Astronomical Algorithms*, 2nd ed., Willmann-Bell, 1998, ch. 7 (Julian day).
[2] F. Espenak and J. Meeus, *Five Millennium Canon of Solar Eclipses*, NASA/TP-2006-214141
    (polynomial expressions for Delta T).
"""
from __future__ import annotations

import datetime as _dt
import re

import numpy as np

from ..errors import InputError

J2000 = 2451545.0  #: JD of 2000-01-01 12:00 [d]
DAYS_PER_CENTURY = 36525.0
UNIX_EPOCH_JD = 2440587.5  #: JD of 1970-01-01 00:00 UTC [d]


def julian_date(year, month, day, hour=0, minute=0, second=0):
    """Julian date of a calendar date and time of day (paper Algorithm 1, corrected).

    Gregorian calendar from 1582-10-15, Julian calendar up to 1582-10-04; the ten dates in
    between never existed and raise :class:`~geoillum.errors.InputError` (a ``ValueError``).

    Parameters
    ----------
    year, month, day : array_like of int — calendar date (astronomical years: 0 = 1 BC) [-]
    hour, minute, second : array_like — time of day, UT [h], [min], [s]

    Returns
    -------
    numpy.ndarray of float64 (a numpy float64 for scalar input) — Julian date [d]
    """
    y, m, d, hh, mm, ss = np.broadcast_arrays(
        *(np.asarray(v, dtype=np.float64) for v in (year, month, day, hour, minute, second))
    )
    bad = (m < 1) | (m > 12) | (m != np.floor(m))
    if np.any(bad):
        raise InputError(f"month must be an integer in 1..12, got {_shown(month, bad)}")
    bad = (d < 1) | (d >= 32)
    if np.any(bad):
        raise InputError(f"day must be in 1..31, got {_shown(day, bad)}")
    ymd = y * 10000 + m * 100 + np.floor(d)
    if np.any((ymd >= 15821005) & (ymd <= 15821014)):
        raise InputError(
            "dates 1582-10-05 to 1582-10-14 do not exist (the Julian calendar ends on 1582-10-04, "
            "the Gregorian starts on 1582-10-15); pick a date outside that gap"
        )
    gregorian = ymd >= 15821015
    yy = np.where(m < 3, y - 1, y)  # Algorithm 1, lines 1-3
    mo = np.where(m < 3, m + 12, m)
    a = np.floor(yy / 100.0)  # MODEL-NOTES: floor, not integer() of a fraction
    b = np.where(gregorian, 2.0 - a + np.floor(a / 4.0), 0.0)  # line 6 (Meeus), line 8
    days = d + hh / 24.0 + mm / 1440.0 + ss / 86400.0  # line 9
    return np.floor(365.25 * (yy + 4716.0)) + np.floor(30.6001 * (mo + 1.0)) + days + b - 1524.5  # a scalar from 0-d


def _shown(value, bad) -> str:
    """The offending value(s) of an argument, for a message: ``13``, or ``[13, 0]`` (at most 5)."""
    v = np.broadcast_to(np.asarray(value), np.shape(bad))
    if v.ndim == 0:
        return repr(v.item())
    picked = v[bad].ravel().tolist()
    return repr(picked[:5]) + (f" and {len(picked) - 5} more" if len(picked) > 5 else "")


def calendar_from_jd(jd):
    """Gregorian/Julian calendar date of a Julian date (Meeus ch. 7, the inverse).

    Returns ``(year, month, day_fraction)`` as float64 arrays; ``day_fraction`` is the day of
    the month with the time of day as a fraction.
    """
    jd = np.asarray(jd, dtype=np.float64) + 0.5
    z = np.floor(jd)
    f = jd - z
    alpha = np.floor((z - 1867216.25) / 36524.25)
    a = np.where(z < 2299161, z, z + 1 + alpha - np.floor(alpha / 4.0))
    b = a + 1524
    c = np.floor((b - 122.1) / 365.25)
    d = np.floor(365.25 * c)
    e = np.floor((b - d) / 30.6001)
    day = b - d - np.floor(30.6001 * e) + f
    month = np.where(e < 14, e - 1, e - 13)
    year = np.where(month > 2, c - 4716, c - 4715)
    return year, month, day


def day_of_year(jd):
    """Day of the year N as a real number, 1.0 at 00:00 UT on 1 January (MODEL-NOTES, Eq. 9).

    Parameters
    ----------
    jd : array_like — Julian date, UT [d]

    Returns
    -------
    numpy.ndarray — N [d]
    """
    jd = np.asarray(jd, dtype=np.float64)
    year, _, _ = calendar_from_jd(jd)
    jan1 = julian_date(year, 1, 1)
    return jd - jan1 + 1.0


def julian_centuries(jd):
    """Julian centuries since J2000.0, T = (JD − 2451545) / 36525 (Eq. 1) [century]."""
    return (np.asarray(jd, dtype=np.float64) - J2000) / DAYS_PER_CENTURY


def decimal_year(jd):
    """Approximate decimal year of a Julian date (for Delta T) [yr]."""
    return 2000.0 + (np.asarray(jd, dtype=np.float64) - J2000) / 365.25


def delta_t_seconds(jd):
    """Delta T = TT − UT [s], Espenak & Meeus (2006) polynomials [2].

    After 2015 the NASA polynomial overestimates the observed Delta T (about 69 s in 2026);
    there a linear fit to the IERS values (67.6 s in 2015, 69.2 s in 2025) is used up to 2050.
    Beyond-paper option ``delta_t``; the paper works in UT throughout.
    """
    y = decimal_year(jd)
    out = np.empty_like(y)
    u = (y - 1820.0) / 100.0
    long_term = -20.0 + 32.0 * u * u
    out[...] = long_term
    pieces = [
        (-500, 500, lambda y: _poly(y / 100.0, [10583.6, -1014.41, 33.78311, -5.952053, -0.1798452, 0.022174192, 0.0090316521])),
        (500, 1600, lambda y: _poly((y - 1000.0) / 100.0, [1574.2, -556.01, 71.23472, 0.319781, -0.8503463, -0.005050998, 0.0083572073])),
        (1600, 1700, lambda y: _poly(y - 1600.0, [120.0, -0.9808, -0.01532, 1.0 / 7129.0])),
        (1700, 1800, lambda y: _poly(y - 1700.0, [8.83, 0.1603, -0.0059285, 0.00013336, -1.0 / 1174000.0])),
        (1800, 1860, lambda y: _poly(y - 1800.0, [13.72, -0.332447, 0.0068612, 0.0041116, -0.00037436, 0.0000121272, -0.0000001699, 0.000000000875])),
        (1860, 1900, lambda y: _poly(y - 1860.0, [7.62, 0.5737, -0.251754, 0.01680668, -0.0004473624, 1.0 / 233174.0])),
        (1900, 1920, lambda y: _poly(y - 1900.0, [-2.79, 1.494119, -0.0598939, 0.0061966, -0.000197])),
        (1920, 1941, lambda y: _poly(y - 1920.0, [21.20, 0.84493, -0.076100, 0.0020936])),
        (1941, 1961, lambda y: _poly(y - 1950.0, [29.07, 0.407, -1.0 / 233.0, 1.0 / 2547.0])),
        (1961, 1986, lambda y: _poly(y - 1975.0, [45.45, 1.067, -1.0 / 260.0, -1.0 / 718.0])),
        (1986, 2005, lambda y: _poly(y - 2000.0, [63.86, 0.3345, -0.060374, 0.0017275, 0.000651814, 0.00002373599])),
        (2005, 2015, lambda y: _poly(y - 2000.0, [62.92, 0.32217, 0.005589])),
        (2015, 2050, lambda y: 67.6 + 0.16 * (y - 2015.0)),
        # E&M's 2050-2150 bridge to the long-term parabola, with its slope term re-fitted
        # (0.5628 -> 0.7608 s/yr) so that it meets the 2015-2050 line at 2050 (73.2 s);
        # the original joins E&M's own 2005-2050 polynomial (93 s) and jumped by 19.8 s here.
        (2050, 2150, lambda y: -20.0 + 32.0 * ((y - 1820.0) / 100.0) ** 2 - _BRIDGE_2050 * (2150.0 - y)),
    ]
    for lo, hi, f in pieces:
        sel = (y >= lo) & (y < hi)
        if np.any(sel):
            out[sel] = f(y[sel])
    return out[()] if out.ndim == 0 else out


#: slope of the 2050-2150 Delta T bridge: (long-term(2050) - line(2050)) / 100 yr [s/yr]
_BRIDGE_2050 = ((-20.0 + 32.0 * 2.3 ** 2) - (67.6 + 0.16 * 35.0)) / 100.0


def _poly(t, coeffs):
    acc = np.zeros_like(t)
    for c in reversed(coeffs):
        acc = acc * t + c
    return acc


# --------------------------------------------------------------------------- instants
_ISO = re.compile(
    r"^\s*(?P<y>[+-]?\d{4,})-(?P<mo>\d{2})-(?P<d>\d{2})"
    r"(?:[T ](?P<h>\d{2})(?::(?P<mi>\d{2})(?::(?P<s>\d{2}(?:\.\d+)?))?)?)?"
    r"\s*(?P<tz>Z|z|UTC|[+-]\d{2}(?::?\d{2})?)?\s*$"
)


MIN_YEAR, MAX_YEAR = -4712, 9999  #: years an instant may have: from Julian day 0 to four digits
UTC_OFFSET_RANGE_H = (-12.0, 14.0)  #: the UTC offsets in use (Baker Island ... Kiribati) [h]


def parse_instant(text: str, *, what: str | None = "time", warn: bool = True) -> float:
    """Parse an ISO 8601 instant (UTC unless an offset is given) into a Julian date (UT) [d].

    Dates before 1582-10-15 are read in the Julian calendar, as in Algorithm 1.  A time
    without an offset is UTC.  Every caller gets the same message for the same bad text:
    ``WHAT: cannot parse TEXT: REASON`` (:class:`InputError`; no prefix when ``what`` is
    empty).  A leap second ``23:59:60`` is read as the next minute's ``:00`` (the model's UT
    has no leap seconds), with a warning unless ``warn`` is False.
    """
    try:
        jd, leap = _instant_jd(str(text))
    except InputError as exc:
        raise InputError(f"{_prefix(what)}cannot parse {text!r}: {exc}") from None
    if leap and warn:
        from ..errors import warn as _warn

        _warn(f"{_prefix(what)}{text!r} has second 60 (a leap second), read as {jd_to_iso(jd)}: "
              "the model's UT has no leap seconds")
    return jd


def _prefix(what: str | None) -> str:
    return f"{what}: " if what else ""


def _instant_jd(text: str) -> tuple[float, bool]:
    """(Julian date, is a leap second) of an ISO 8601 instant; InputError(reason) when bad."""
    m = _ISO.match(text)
    if not m:
        raise InputError("not an ISO 8601 time; write e.g. 2026-12-24T22:00:00Z or 2026-12-24T23:00:00+01:00")
    y, mo, d = int(m["y"]), int(m["mo"]), int(m["d"])
    hh, mi, ss = int(m["h"] or 0), int(m["mi"] or 0), float(m["s"] or 0.0)
    if not MIN_YEAR <= y <= MAX_YEAR:
        raise InputError(f"year {y} is outside {MIN_YEAR}..{MAX_YEAR}, the years geoillum reads "
                         "(from Julian day 0 to four digits); pick a date within them")
    for name, value, ok in (("month", mo, 1 <= mo <= 12), ("hour", hh, hh < 24 or (hh == 24 and not (mi or ss))),
                            ("minute", mi, mi <= 59), ("second", m["s"], ss < 61)):
        if not ok:
            raise InputError(f"not a real date and time ({name} {value} does not exist); check the digits")
    if not (1 <= d <= _days_in_month(y, mo)):
        raise InputError(f"not a real date ({y:04d}-{mo:02d} has {_days_in_month(y, mo)} days)")
    off_h = 0.0 if m["tz"] in (None, "Z", "z", "UTC") else parse_utc_offset_h(m["tz"])
    jd = julian_date(y, mo, d, hh, mi, ss)
    return float(jd - off_h / 24.0), ss >= 60.0


def parse_utc_offset_h(text: str) -> float:
    """A UTC offset ``+hh:mm``, ``+hhmm`` or ``+hh`` in hours; InputError(reason) outside the offsets in use."""
    m = re.fullmatch(r"\s*([+-])(\d{2}):?(\d{2})?\s*", str(text))
    if not m or int(m[3] or 0) > 59:
        raise InputError(f"{text!r} is not a UTC offset; write e.g. +01:00 or -05:30")
    off_h = (-1.0 if m[1] == "-" else 1.0) * (int(m[2]) + int(m[3] or 0) / 60.0)
    lo, hi = UTC_OFFSET_RANGE_H
    if not lo <= off_h <= hi:
        raise InputError(f"UTC offset {text.strip()} is not in use: UTC offsets in use lie within "
                         "−12:00…+14:00; check the sign and the digits")
    return off_h


def _days_in_month(y: int, m: int) -> int:
    """Days in a month: Gregorian from 1582-10-15, Julian before (so February 1582 is Julian)."""
    if m == 2:
        if y > 1582:
            leap = (y % 4 == 0 and y % 100 != 0) or y % 400 == 0
        else:
            leap = y % 4 == 0
        return 29 if leap else 28
    return 30 if m in (4, 6, 9, 11) else 31


_STEP = re.compile(r"^\s*(?P<n>[+-]?\d+(?:\.\d+)?)\s*(?P<u>s|sec|min|m|h|hour|hours|d|day|days)\s*$")
_UNIT_S = {"s": 1, "sec": 1, "min": 60, "m": 60, "h": 3600, "hour": 3600, "hours": 3600,
           "d": 86400, "day": 86400, "days": 86400}


def parse_step_seconds(text: str, *, what: str = "step") -> float:
    """Parse a step such as ``15min``, ``1h``, ``30s`` or ``1d`` into seconds (> 0) [s]."""
    m = _STEP.match(str(text))
    if not m:
        raise InputError(f"{what}: cannot parse {text!r}; write a number and a unit, e.g. 15min, 1h, 30s")
    value = float(m["n"]) * _UNIT_S[m["u"]]
    if not value > 0:
        raise InputError(f"{what}: must be positive, got {text!r}")
    return value


RANGE_SLACK_S = 1e-3  #: an end this close after the last step still counts as on it [s]


def jd_range_count(start_jd: float, end_jd: float, step_s: float) -> int:
    """How many instants :func:`jd_range` gives (counted before allocating them) [-]."""
    # a float64 JD near 2.46e6 resolves ~40 µs: an end that is a whole number of steps after
    # the start may come out up to that much short, so the count allows 1 ms
    return int(np.floor(((end_jd - start_jd) * 86400.0 + RANGE_SLACK_S) / step_s)) + 1


def jd_range(start_jd: float, end_jd: float, step_s: float) -> np.ndarray:
    """Julian dates from start to end inclusive, every ``step_s`` seconds [d]."""
    if end_jd < start_jd:
        raise InputError("the end time is before the start time; swap them or fix the range")
    n = jd_range_count(start_jd, end_jd, step_s)
    return start_jd + np.arange(n, dtype=np.float64) * (step_s / 86400.0)


def jd_to_iso(jd) -> str:
    """Format a Julian date as an ISO 8601 UTC string rounded to the second: ``2026-12-14T22:00:00Z``."""
    jd = float(jd)
    # round to the nearest second
    total_s = round((jd + 0.5) * 86400.0)
    day0 = np.floor(total_s / 86400.0)
    sec = int(total_s - day0 * 86400)
    y, mo, d = calendar_from_jd(day0 - 0.5)
    hh, rem = divmod(sec, 3600)
    mi, ss = divmod(rem, 60)
    yi = int(y)
    ys = f"{yi:04d}" if 0 <= yi <= 9999 else f"{yi:+05d}"
    return f"{ys}-{int(mo):02d}-{int(np.floor(d)):02d}T{hh:02d}:{mi:02d}:{ss:02d}Z"


def jd_to_datetime64(jd) -> np.ndarray:
    """Julian date(s) → numpy datetime64[ms] (proleptic Gregorian, as numpy defines it).

    Millisecond resolution (a float64 JD resolves ~40 µs near 2.46e6) spans ±2.9e8 years;
    nanoseconds would overflow silently outside 1677–2262 (e.g. in 1600 or 2500).
    """
    jd = np.asarray(jd, dtype=np.float64)
    days = jd - UNIX_EPOCH_JD
    whole = np.floor(days)
    ms = whole.astype("int64") * 86_400_000 + np.round((days - whole) * 86400e3).astype("int64")
    return np.datetime64("1970-01-01T00:00:00", "ms") + ms.astype("timedelta64[ms]")


def datetime64_to_jd(t) -> np.ndarray:
    """numpy datetime64 instant(s) (UTC) → Julian date (UT) [d], in float64.

    Works in the input's own unit (datetime64[ms] in 1600 or 2500 does not fit in ns).  NaT
    (not a time) gives NaN.
    """
    t = np.asarray(t)
    if t.dtype.kind != "M":
        t = t.astype("datetime64[ns]")
    unit, _ = np.datetime_data(t.dtype)
    if unit in ("Y", "M", "W", "generic"):
        t = t.astype("datetime64[s]")
        unit = "s"
    ticks = t.astype("int64")
    per_day = int(np.timedelta64(1, "D") // np.timedelta64(1, unit))
    days, rem = np.divmod(ticks, per_day)
    jd = UNIX_EPOCH_JD + days.astype(np.float64) + rem.astype(np.float64) / per_day
    jd = np.where(np.isnat(t), np.nan, jd)
    return jd[()] if jd.ndim == 0 else jd


def datetime_to_jd(t: _dt.datetime) -> float:
    """A timezone-aware (or naive = UTC) :class:`datetime.datetime` → Julian date (UT) [d]."""
    if t.tzinfo is not None:
        t = t.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    return float(julian_date(t.year, t.month, t.day, t.hour, t.minute, t.second + t.microsecond * 1e-6))
