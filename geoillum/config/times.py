"""The ``times:`` section of a run config: instants, ranges and "the night of DATE".

Three forms (see ``configs/README.md``):

* a list of ISO 8601 instants, UTC unless they carry an offset
  (``[2026-12-24T22:00:00Z, 2026-12-25T10:00:00+01:00]``);
* a range ``{start, end, step, timezone}``: ``start`` to ``end`` inclusive every ``step``
  (``15min``, ``1h``...); ``timezone`` (an IANA name such as ``Europe/Zurich``, or an
  offset such as ``+01:00``) applies to instants written without an offset;
* a night ``{night_of: DATE, step, timezone}``: from sunset on the local date ``DATE`` to
  the next sunrise at the tile centre, every ``step``, sunset and sunrise included.  The
  local date is that of ``timezone``, or of local mean solar time at the tile centre when
  no timezone is given.  Sunset and sunrise are when the Sun's upper limb touches the
  horizon: true (geometric) altitude of the Sun's centre −0.833° (34′ of refraction plus
  16′ of semi-diameter), found on a 10-minute grid and refined by bisection to ~1 s.

Duplicate instants in a list are an *error* (two timesteps would share one EXR part name);
the message names both entries.

The pydantic models here are part of :mod:`geoillum.config`'s model; their validators raise
:func:`config_problem` errors, which :mod:`geoillum.config` formats with the YAML line.
"""
from __future__ import annotations

import datetime as _dt
from typing import Annotated, Any, Optional, Union

import numpy as np
import pydantic
from pydantic import ConfigDict, Discriminator, Field, Tag
from pydantic_core import PydanticCustomError

from ..astro import timescale as ts
from ..errors import InputError

_FORBID = ConfigDict(extra="forbid")

#: pydantic error type of the config's own checks (message written in full, no "got ...")
PROBLEM_TYPE = "geoillum_config"
#: labels of the config's tagged unions, dropped from error paths
UNION_TAGS = frozenset({"~list", "~range", "~night", "~str", "~map", "~bool", "~all"})

SUNSET_ALTITUDE_DEG = -0.833  #: true altitude of the Sun's centre at sunset/sunrise [deg]
SEARCH_STEP_S = 600.0  #: coarse sampling of the altitude for the crossing search [s]
BISECTION_TOL_S = 1.0  #: bisection stops below this bracket width [s]
MAX_TIMESTEPS = 100_000  #: a range beyond this is almost surely a typo in the step


def config_problem(message: str, sub: tuple = ()) -> PydanticCustomError:
    """An error for a validator to raise: ``message`` as written, at the field path + ``sub``."""
    return PydanticCustomError(PROBLEM_TYPE, "{msg}", {"msg": message, "sub": tuple(str(s) for s in sub)})


def tagged_union(choices: dict[str, Any], pick, message: str, **field):
    """A union whose branch is chosen by ``pick(value)`` (so errors name only that branch)."""
    members = tuple(Annotated[t, Tag(tag)] for tag, t in choices.items())
    return Annotated[Union[members], Discriminator(pick, custom_error_type=PROBLEM_TYPE,
                                                    custom_error_message=message), Field(**field)]


# --------------------------------------------------------------------------- instants
def has_offset(text: str) -> bool:
    """True when an ISO 8601 instant carries its own UTC offset (``Z``, ``+01:00``...)."""
    m = ts._ISO.match(str(text))  # the lead's one ISO 8601 grammar, not a second copy
    return bool(m and m["tz"])


def timezone_offset_h(timezone: str | None, local: _dt.datetime) -> float:
    """UTC offset [h] of ``timezone`` (IANA name, ``UTC`` or ``+hh:mm``) at wall time ``local``."""
    if timezone is None:
        return 0.0
    tz = str(timezone).strip()
    if tz[:1] in ("+", "-"):
        try:
            return ts.parse_utc_offset_h(tz)
        except InputError as exc:
            raise InputError(f"time zone {tz!r}: {exc}") from None
    if tz.upper() in ("UTC", "Z", "GMT"):
        return 0.0
    import zoneinfo

    try:
        zone = zoneinfo.ZoneInfo(tz)
    except (zoneinfo.ZoneInfoNotFoundError, ValueError):
        raise InputError(f"unknown time zone {tz!r}; write an IANA name such as 'Europe/Zurich', "
                         "'UTC' or an offset such as '+01:00'") from None
    return local.replace(tzinfo=zone).utcoffset().total_seconds() / 3600.0


def instant_jd(text: str, timezone: str | None = None, *, what: str = "time") -> float:
    """Julian date (UT) of an ISO 8601 instant; ``timezone`` applies when it has no offset [d]."""
    jd = ts.parse_instant(text, what=what, warn=False)  # warned once, by the field's validator
    if timezone is None or has_offset(text):
        return jd
    # parse_instant read the wall time as UTC; shift by the zone's offset at that wall time
    y, mo, d = ts.calendar_from_jd(jd)
    secs = round((float(d) % 1.0) * 86400.0)
    wall = _dt.datetime(int(y), int(mo), int(d)) + _dt.timedelta(seconds=secs)
    return jd - timezone_offset_h(timezone, wall) / 24.0


def _check_instant(v: str, info: pydantic.ValidationInfo) -> str:
    try:
        ts.parse_instant(v, what=None, warn=False)  # the one parser: the same message as `point --time`
    except InputError as exc:
        raise config_problem(str(exc)) from None
    ts.parse_instant(v, what=info.field_name or "time")  # a leap second: warned, naming the key
    return v


def _check_timezone(v: Optional[str]) -> Optional[str]:
    if v is not None:
        try:
            timezone_offset_h(v, _dt.datetime(2000, 1, 1))
        except InputError as exc:
            raise config_problem(str(exc)) from None
    return v


def _check_step(v: str) -> str:
    try:
        ts.parse_step_seconds(v)
    except InputError:
        raise config_problem(f"must be a positive duration such as 30s, 15min, 1h or 1d, got {v!r}") from None
    return v


def _check_date(v: str) -> str:
    try:
        _dt.date.fromisoformat(str(v).strip())
    except ValueError:
        raise config_problem(f"must be a calendar date YYYY-MM-DD, got {v!r}") from None
    return v


Instant = Annotated[str, pydantic.AfterValidator(_check_instant),
                    Field(description="ISO 8601 instant, UTC unless it carries an offset",
                          examples=["2026-12-24T22:00:00Z"])]
Step = Annotated[str, pydantic.AfterValidator(_check_step),
                 Field(description="time step: a number and a unit (s, min, h, d)", examples=["15min"])]
TimeZone = Annotated[Optional[str], pydantic.AfterValidator(_check_timezone),
                     Field(description="IANA time zone (Europe/Zurich), UTC or an offset "
                                                     "(+01:00); applies to times written without an offset")]


class TimesRange(pydantic.BaseModel):
    """``start`` to ``end`` inclusive, every ``step``."""

    model_config = _FORBID
    start: Instant
    end: Instant
    step: Step
    timezone: TimeZone = None

    @pydantic.model_validator(mode="after")
    def _range_ok(self):
        j0, j1 = instant_jd(self.start, self.timezone), instant_jd(self.end, self.timezone)
        if j1 < j0:
            raise config_problem(f"end {self.end!r} ({ts.jd_to_iso(j1)}) is before start {self.start!r} "
                                 f"({ts.jd_to_iso(j0)}); swap them or fix the range", sub=("end",))
        n = (j1 - j0) * 86400.0 / ts.parse_step_seconds(self.step) + 1
        if n > MAX_TIMESTEPS:
            raise config_problem(f"step {self.step!r} gives {int(n)} timesteps (more than {MAX_TIMESTEPS}); "
                                 "use a longer step or a shorter range", sub=("step",))
        _warn_unvalidated([j0, j1], "times", counted=False)
        return self


class TimesNight(pydantic.BaseModel):
    """From sunset on the local date ``night_of`` to the next sunrise at the tile centre."""

    model_config = _FORBID
    night_of: Annotated[str, pydantic.AfterValidator(_check_date),
                        Field(description="local date of the evening (YYYY-MM-DD)", examples=["2026-12-24"])]
    step: Step = "30min"
    timezone: TimeZone = None

    @pydantic.model_validator(mode="after")
    def _date_validated(self):
        date = _dt.date.fromisoformat(str(self.night_of).strip())
        _warn_unvalidated([float(ts.julian_date(date.year, date.month, date.day, 12))], "times.night_of",
                         counted=False)
        return self


def _warn_unvalidated(jd, what: str, *, counted: bool = True) -> None:
    """One warning per times section whose instants leave the validated 1950–2050."""
    from ..astro.ephemeris import warn_unvalidated_dates

    warn_unvalidated_dates(jd, what=what, counted=counted)


def _check_list(v: list) -> list:
    if not v:
        raise config_problem("the list of times is empty; give at least one ISO 8601 instant")
    seen: dict[float, int] = {}
    for i, text in enumerate(v):
        jd = round(ts.parse_instant(text, warn=False) * 86400.0 * 1000.0)  # to the millisecond
        if jd in seen:
            raise config_problem(f"{text!r} is the same instant as times.{seen[jd]} ({v[seen[jd]]!r}); "
                                 "remove the duplicate", sub=(str(i),))
        seen[jd] = i
    _warn_unvalidated([k / 86400e3 for k in seen], "times")
    return v


TimesList = Annotated[list[Instant], pydantic.AfterValidator(_check_list), Field(json_schema_extra={"minItems": 1})]


def _pick_times(v):
    if isinstance(v, (list, tuple)):
        return "~list"
    if isinstance(v, dict):
        return "~night" if "night_of" in v else "~range"
    if isinstance(v, TimesNight):
        return "~night"
    if isinstance(v, TimesRange):
        return "~range"
    return None


TimesSpec = tagged_union({"~list": TimesList, "~range": TimesRange, "~night": TimesNight}, _pick_times,
                    "must be a list of ISO 8601 instants, a range {start, end, step, timezone} "
                    "or a night {night_of, step, timezone}",
                    description="when: a list of instants, a range or the night of a date")


# --------------------------------------------------------------------------- resolution
def sun_true_altitude_deg(jd, latitude_deg: float, longitude_deg: float) -> np.ndarray:
    """True (geometric) altitude of the Sun's centre at Julian dates ``jd`` (UT) [deg]."""
    from ..astro.ephemeris import compute_ephemeris, source_direction

    eph = compute_ephemeris(np.asarray(jd, dtype=np.float64), delta_t=True)
    return np.asarray(source_direction(eph, "sun", latitude_deg, longitude_deg).true_altitude_deg)


def _crossings(jd0: float, hours: float, lat: float, lon: float, direction: int) -> list[float]:
    """Instants in [jd0, jd0 + hours] where the altitude crosses −0.833° (+1 rising, −1 setting)."""
    t = jd0 + np.arange(0.0, hours * 3600.0 + SEARCH_STEP_S, SEARCH_STEP_S) / 86400.0
    f = sun_true_altitude_deg(t, lat, lon) - SUNSET_ALTITUDE_DEG
    if direction > 0:
        idx = np.flatnonzero((f[:-1] < 0) & (f[1:] >= 0))
    else:
        idx = np.flatnonzero((f[:-1] >= 0) & (f[1:] < 0))
    out = []
    for i in idx:
        a, b = float(t[i]), float(t[i + 1])
        fa = float(f[i])
        while (b - a) * 86400.0 > BISECTION_TOL_S:
            m = 0.5 * (a + b)
            fm = float(sun_true_altitude_deg(m, lat, lon)) - SUNSET_ALTITUDE_DEG
            if (fm >= 0) == (fa >= 0):
                a, fa = m, fm
            else:
                b = m
        out.append(0.5 * (a + b))
    return out


def night_bounds(night_of: str, latitude_deg: float, longitude_deg: float,
                 timezone: str | None = None) -> tuple[float, float]:
    """Sunset on the local date ``night_of`` and the next sunrise at a place, as JD (UT) [d].

    Raises :class:`InputError` when the Sun does not set that day (polar day) or does not
    rise again within 36 hours (polar night), suggesting a ``start/end/step`` range instead.
    """
    date = _dt.date.fromisoformat(str(night_of).strip())
    noon_ut = float(ts.julian_date(date.year, date.month, date.day, 12))
    if timezone is None:
        noon = noon_ut - float(longitude_deg) / 360.0  # local mean solar noon
    else:
        noon = noon_ut - timezone_offset_h(timezone, _dt.datetime(date.year, date.month, date.day, 12)) / 24.0
    where = f"at latitude {latitude_deg:.3f}°, longitude {longitude_deg:.3f}°"
    fix = "use a range {start, end, step} instead of night_of"
    sets = _crossings(noon, 24.0, latitude_deg, longitude_deg, -1)
    if not sets:
        alt = sun_true_altitude_deg(noon, latitude_deg, longitude_deg)
        kind = "polar day: the Sun stays up" if alt > SUNSET_ALTITUDE_DEG else \
            "polar night: the Sun stays below the horizon"
        raise InputError(f"the Sun does not set on {night_of} {where} ({kind}); {fix}")
    sunset = sets[0]
    rises = _crossings(sunset, 36.0, latitude_deg, longitude_deg, +1)
    if not rises:
        raise InputError(f"the Sun sets on {night_of} {where} but does not rise again within 36 h "
                         f"(the polar night begins); {fix}")
    return sunset, rises[0]


def resolve_times(spec, latitude_deg: float | None = None, longitude_deg: float | None = None) -> np.ndarray:
    """Julian dates (UT, float64) of a validated times spec (``list``, :class:`TimesRange`, :class:`TimesNight`).

    The place (the tile centre [deg]) is needed only for ``night_of``.  Raises :class:`InputError`.
    """
    if isinstance(spec, (list, tuple)):
        return np.array([ts.parse_instant(t, warn=False) for t in spec], dtype=np.float64)
    if isinstance(spec, TimesRange):
        j0, j1 = instant_jd(spec.start, spec.timezone), instant_jd(spec.end, spec.timezone)
        return ts.jd_range(j0, j1, ts.parse_step_seconds(spec.step))
    if isinstance(spec, TimesNight):
        if latitude_deg is None or longitude_deg is None:
            raise InputError("night_of needs the tile centre (latitude_deg, longitude_deg)")
        sunset, sunrise = night_bounds(spec.night_of, latitude_deg, longitude_deg, spec.timezone)
        jd = ts.jd_range(sunset, sunrise, ts.parse_step_seconds(spec.step))
        if (sunrise - jd[-1]) * 86400.0 > BISECTION_TOL_S:
            jd = np.append(jd, sunrise)
        return jd
    raise TypeError(f"not a times spec: {spec!r}")
