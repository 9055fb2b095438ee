"""Rise, set, transit and twilight times of the Sun and the Moon at a place (the almanac).

Conventions are the USNO's (and Skyfield's, which the tests compare with):

* the Sun rises or sets when its centre's geometric altitude is −50′: 34′ of refraction at
  the horizon plus its 16′ semi-diameter (:data:`SUN_HORIZON_DEG`);
* the Moon when its topocentric centre is at −34′ − its semi-diameter (radius / topocentric
  distance): its upper limb on the refracted horizon (:func:`moon_horizon_deg`);
* civil, nautical and astronomical twilight begin or end when the Sun's centre is at −6°, −12°,
  −18° (geometric, :data:`TWILIGHTS`);
* a transit is the crossing of the local meridian, above the pole (the body's direction turns
  from east to west of the meridian).

The positions are the paper's (Eq. 1, 5–7 through :func:`geoillum.astro.ephemeris.compute_ephemeris`,
with ΔT), sampled every :data:`STEP_MIN` minutes and refined by bisection to
:data:`TOLERANCE_S`; the error of a time is the position error divided by the rate of the
altitude (see the README's validation table for the figures against DE421).  Pure functions.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .ephemeris import compute_ephemeris, source_direction

SUN_HORIZON_DEG = -50.0 / 60.0  #: the Sun's centre at rise/set: 34′ refraction + 16′ semi-diameter [deg]
SUN_SEMIDIAMETER_DEG = 16.0 / 60.0  #: [deg]
REFRACTION_AT_HORIZON_DEG = 34.0 / 60.0  #: the USNO's standard refraction at the horizon [deg]
MOON_RADIUS_KM = 1737.4  #: IAU mean radius of the Moon [km]
TWILIGHTS = {"civil": -6.0, "nautical": -12.0, "astronomical": -18.0}  #: Sun's centre [deg]
STEP_MIN = 5.0  #: sampling step of the altitude tracks [min]
TOLERANCE_S = 0.5  #: bisection stops when the bracket is shorter [s]
MINUTES_PER_DAY = 1440.0
GRAZING_DEG = 0.5  #: extrema of a track this close to a level are searched for a brief crossing [deg]


def moon_horizon_deg(distance_km):
    """Topocentric altitude of the Moon's centre at rise/set [deg]: −34′ − semi-diameter."""
    return -REFRACTION_AT_HORIZON_DEG - np.degrees(np.arcsin(MOON_RADIUS_KM / np.asarray(distance_km)))


def _tracks(jd, lat, lon, elevation_m, horizon=None):
    """At ``jd``: the Sun's geometric altitude, the Moon's above its rise/set level, both bodies'
    east components (the meridian), the Moon's fraction, and with a terrain ``horizon``
    ``(azimuths_deg, horizon_deg)`` each body's upper limb, refracted, above the terrain [deg]."""
    eph = compute_ephemeris(jd, delta_t=True)
    sun = source_direction(eph, "sun", lat, lon, elevation_m)
    moon = source_direction(eph, "moon", lat, lon, elevation_m, parallax=True)
    out = {"sun": np.asarray(sun.true_altitude_deg, dtype=np.float64),
           "moon": np.asarray(moon.true_altitude_deg - moon_horizon_deg(moon.distance_km), dtype=np.float64),
           "sun_east": np.asarray(sun.enu[0], dtype=np.float64),
           "moon_east": np.asarray(moon.enu[0], dtype=np.float64),
           "moon_fraction": np.asarray(eph.illuminated_fraction, dtype=np.float64)}
    if horizon is not None:
        from .coordinates import refraction_deg

        az_h, h_deg = (np.asarray(v, dtype=np.float64) for v in horizon)
        for body, d, sd in (("sun", sun, SUN_SEMIDIAMETER_DEG),
                            ("moon", moon, np.degrees(np.arcsin(MOON_RADIUS_KM / np.asarray(moon.distance_km))))):
            alt = np.asarray(d.true_altitude_deg, dtype=np.float64)
            az = np.mod(np.degrees(np.arctan2(np.asarray(d.enu[0]), np.asarray(d.enu[1]))), 360.0)
            terrain = np.interp(az, np.r_[az_h, az_h[0] + 360.0], np.r_[h_deg, h_deg[0]], period=360.0)
            out[f"{body}_terrain"] = alt + refraction_deg(alt, model="bennett") + sd - terrain
    return out


def _value(kind, tracks):
    """The function of the tracks whose sign change is the event ``kind`` (see :data:`EVENT_KINDS`)."""
    body, what = kind.split(".", 1)
    if what.startswith("terrain_"):
        return tracks[f"{body}_terrain"]
    if what == "transit":
        return -tracks[f"{body}_east"]  # − → +: from east to west of the meridian
    if body == "sun":
        level = SUN_HORIZON_DEG if what in ("rise", "set") else TWILIGHTS[what.split("_")[0]]
        return tracks["sun"] - level
    return tracks["moon"]


def _crossings(f, rising):
    """Indices i with a sign change of ``f`` between samples i and i + 1, upward or downward."""
    a, b = f[:-1], f[1:]
    return np.nonzero((a < 0) & (b >= 0))[0] if rising else np.nonzero((a >= 0) & (b < 0))[0]


def _grazing(kind, jd, f, rising, lat, lon, elevation_m, horizon=None):
    """Brackets of crossings the samples miss: a body that rises and sets again (or sets and
    rises) between two samples.  At each sampled extremum of ``f`` on the wrong side of the level
    but within GRAZING_DEG of it, the extremum itself is found (golden-section search); when it
    crosses the level, its two sides bracket one upward and one downward crossing."""
    peak = (f[1:-1] > f[:-2]) & (f[1:-1] >= f[2:]) & (f[1:-1] < 0) & (f[1:-1] > -GRAZING_DEG)
    dip = (f[1:-1] < f[:-2]) & (f[1:-1] <= f[2:]) & (f[1:-1] >= 0) & (f[1:-1] < GRAZING_DEG)
    lo, hi = [], []
    for i, sign in [(i + 1, 1.0) for i in np.nonzero(peak)[0]] + [(i + 1, -1.0) for i in np.nonzero(dip)[0]]:
        a, b = jd[i - 1], jd[i + 1]
        for _ in range(40):  # golden section on sign·f: its maximum
            c, d = b - 0.618 * (b - a), a + 0.618 * (b - a)
            fc, fd = (sign * _value(kind, _tracks(np.array([c, d]), lat, lon, elevation_m, horizon)))
            a, b = (a, d) if fc > fd else (c, b)
        t = 0.5 * (a + b)
        v = _value(kind, _tracks(np.array([t]), lat, lon, elevation_m, horizon))[0]
        if (v >= 0) if sign > 0 else (v < 0):  # the extremum reaches across the level
            up = (jd[i - 1], t) if sign > 0 else (t, jd[i + 1])
            down = (t, jd[i + 1]) if sign > 0 else (jd[i - 1], t)
            lo.append((up if rising else down)[0])
            hi.append((up if rising else down)[1])
    return np.array(lo), np.array(hi)


def _refine(brackets, lat, lon, elevation_m, horizon=None):
    """Bisect every bracket ``{kind: (lo, hi)}`` at once (one ephemeris per step) until each is
    shorter than TOLERANCE_S; returns ``{kind: times}`` [JD, UT]."""
    kinds = list(brackets)
    lo = np.concatenate([brackets[k][0] for k in kinds]) if kinds else np.zeros(0)
    hi = np.concatenate([brackets[k][1] for k in kinds]) if kinds else np.zeros(0)
    owner = np.concatenate([np.full(len(brackets[k][0]), n) for n, k in enumerate(kinds)]) if kinds else np.zeros(0, int)
    rising = np.array([{**EVENT_KINDS, **TERRAIN_KINDS}[k] for k in kinds])[owner] if kinds else np.zeros(0, bool)
    while lo.size and np.max(hi - lo) * 86400.0 > TOLERANCE_S:
        mid = 0.5 * (lo + hi)
        tr = _tracks(mid, lat, lon, elevation_m, horizon)
        value = np.empty(mid.size)
        for n, k in enumerate(kinds):
            sel = owner == n
            value[sel] = _value(k, {key: v[sel] for key, v in tr.items()})
        after = (value >= 0) == rising  # the crossing lies before ``mid``
        hi, lo = np.where(after, mid, hi), np.where(after, lo, mid)
    t = 0.5 * (lo + hi)
    return {k: t[owner == n] for n, k in enumerate(kinds)}


def find_events(latitude_deg: float, longitude_deg: float, jd_from: float, jd_to: float, *,
                elevation_m: float = 0.0, horizon=None) -> dict:
    """Every event of :data:`EVENT_KINDS` in [``jd_from``, ``jd_to``): ``{kind: UT Julian dates}``;
    with a terrain ``horizon`` ``(azimuths_deg, horizon_deg)`` (:func:`geoillum.terrain.point_horizon.horizon_profile_deg`)
    the :data:`TERRAIN_KINDS` too."""
    n = max(1, int(np.ceil((jd_to - jd_from) * MINUTES_PER_DAY / STEP_MIN)))
    jd = float(jd_from) + np.arange(n + 1) * STEP_MIN / MINUTES_PER_DAY
    lat, lon = float(latitude_deg), float(longitude_deg)
    tr = _tracks(jd, lat, lon, elevation_m, horizon)
    brackets = {}
    kinds = {**EVENT_KINDS, **(TERRAIN_KINDS if horizon is not None else {})}
    for kind, rising in kinds.items():
        f = _value(kind, tr)
        i = _crossings(f, rising)
        lo, hi = jd[i], jd[i + 1]
        if not kind.endswith(".transit"):  # a grazing pass between two samples: two crossings
            extra = _grazing(kind, jd, f, rising, lat, lon, elevation_m, horizon)
            lo, hi = np.r_[lo, extra[0]], np.r_[hi, extra[1]]
        brackets[kind] = (lo, hi)
    found = _refine(brackets, lat, lon, elevation_m, horizon)
    return {k: v[(v >= jd_from) & (v < jd_to)] for k, v in found.items()}


#: event kind -> (upward crossing?) ; twilight "_begin" is the Sun rising through the level
EVENT_KINDS = {
    "sun.rise": True, "sun.set": False, "sun.transit": True,
    "sun.civil_begin": True, "sun.civil_end": False,
    "sun.nautical_begin": True, "sun.nautical_end": False,
    "sun.astronomical_begin": True, "sun.astronomical_end": False,
    "moon.rise": True, "moon.set": False, "moon.transit": True,
}
#: with a terrain horizon: the upper limb (Bennett's refraction) clears / sinks behind the terrain
TERRAIN_KINDS = {"sun.terrain_rise": True, "sun.terrain_set": False,
                 "moon.terrain_rise": True, "moon.terrain_set": False}


@dataclass
class Day:
    """The almanac of one day at one place: UT Julian dates of each event kind (0, 1 or 2 a day)."""

    jd_start: float  #: the day's start [JD, UT]
    events: dict = field(default_factory=dict)  #: kind -> list of JD (UT)
    sun_always_up: bool = False  #: above the rise/set level all day (polar day)
    sun_always_down: bool = False
    moon_always_up: bool = False
    moon_always_down: bool = False
    moon_fraction_noon: float = float("nan")  #: illuminated fraction at the day's middle


def events(latitude_deg: float, longitude_deg: float, jd_start: float, *, days: int = 1,
           elevation_m: float = 0.0, horizon=None) -> list[Day]:
    """Rise, set, transit and twilight times on ``days`` consecutive days from ``jd_start``.

    Parameters
    ----------
    latitude_deg, longitude_deg : float — the place [deg, east positive]
    jd_start : float — start of the first day [JD, UT] (e.g. 0h UT, or local midnight)
    days : int — number of 24 h days
    elevation_m : float — height of the observer [m] (the Moon's parallax)
    horizon : (azimuths_deg, horizon_deg), optional — the terrain horizon at the place: adds
        :data:`TERRAIN_KINDS` (when each body clears, or sinks behind, the terrain)

    Returns
    -------
    list of :class:`Day` — every event kind of :data:`EVENT_KINDS`, UT Julian dates.
    """
    found = find_events(latitude_deg, longitude_deg, jd_start, jd_start + days, elevation_m=elevation_m,
                        horizon=horizon)
    lat, lon = float(latitude_deg), float(longitude_deg)
    n = int(round(days * MINUTES_PER_DAY / STEP_MIN))
    jd = float(jd_start) + np.arange(n + 1) * STEP_MIN / MINUTES_PER_DAY
    per_step = int(round(MINUTES_PER_DAY / STEP_MIN))
    tr = _tracks(jd, lat, lon, elevation_m)
    out = []
    for d in range(int(days)):
        t0, t1 = float(jd_start) + d, float(jd_start) + d + 1
        sl = slice(d * per_step, (d + 1) * per_step + 1)
        sun, moon = tr["sun"][sl] - SUN_HORIZON_DEG, tr["moon"][sl]
        day = Day(jd_start=t0, events={k: [float(t) for t in v if t0 <= t < t1] for k, v in found.items()})
        day.sun_always_up = bool(np.all(sun >= 0) and not day.events["sun.rise"] and not day.events["sun.set"])
        day.sun_always_down = bool(np.all(sun < 0) and not day.events["sun.rise"] and not day.events["sun.set"])
        day.moon_always_up = bool(np.all(moon >= 0) and not day.events["moon.rise"] and not day.events["moon.set"])
        day.moon_always_down = bool(np.all(moon < 0) and not day.events["moon.rise"] and not day.events["moon.set"])
        day.moon_fraction_noon = float(tr["moon_fraction"][sl][per_step // 2])
        out.append(day)
    return out
