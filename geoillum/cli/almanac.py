"""``geoillum almanac --lat --lon --date [--days N] [--utc-offset H] [--json]``: rise, set and
transit of the Sun and the Moon, civil/nautical/astronomical twilight, the Moon's phase."""
from __future__ import annotations

import json
import re

from ..errors import InputError

ORDER = ("sun.astronomical_begin", "sun.nautical_begin", "sun.civil_begin", "sun.rise", "sun.transit",
         "sun.set", "sun.civil_end", "sun.nautical_end", "sun.astronomical_end",
         "moon.rise", "moon.transit", "moon.set")
TERRAIN_ORDER = ("sun.terrain_rise", "sun.terrain_set", "moon.terrain_rise", "moon.terrain_set")
LABELS = {"sun.astronomical_begin": "astronomical dawn", "sun.nautical_begin": "nautical dawn",
          "sun.civil_begin": "civil dawn", "sun.rise": "sunrise", "sun.transit": "Sun transit",
          "sun.set": "sunset", "sun.civil_end": "civil dusk", "sun.nautical_end": "nautical dusk",
          "sun.astronomical_end": "astronomical dusk", "moon.rise": "moonrise",
          "moon.transit": "Moon transit", "moon.set": "moonset",
          "sun.terrain_rise": "terrain sunrise", "sun.terrain_set": "terrain sunset",
          "moon.terrain_rise": "terrain moonrise", "moon.terrain_set": "terrain moonset"}


def add_parser(subparsers):
    p = subparsers.add_parser(
        "almanac", help="Sun and Moon rise, set, transit and twilight times at a place",
        description="Rise, set and transit of the Sun and the Moon, civil, nautical and astronomical "
                    "twilight and the Moon's illuminated fraction, day by day (USNO conventions: 34' "
                    "refraction, upper limb, topocentric Moon).  Times in UTC and, with --utc-offset, "
                    "local.")
    p.add_argument("--lat", type=float, required=True, help="latitude [deg], north positive")
    p.add_argument("--lon", type=float, required=True, help="longitude [deg], east positive")
    p.add_argument("--date", required=True, help="first day, YYYY-MM-DD (local when --utc-offset is given)")
    p.add_argument("--days", type=int, default=1, help="number of days (default 1, at most 366)")
    p.add_argument("--utc-offset", type=float, default=0.0, metavar="HOURS",
                   help="local time = UTC + HOURS (the days run from local midnight); default 0")
    p.add_argument("--elevation", type=float, default=0.0, metavar="M", help="observer height [m] (default 0)")
    p.add_argument("--dem", default=None, metavar="DEM",
                   help="also the terrain-aware times: when the Sun and the Moon clear, or sink behind, "
                        "the terrain horizon of the point on this DEM")
    p.add_argument("--max-distance-km", type=float, default=20.0, metavar="KM",
                   help="how far the terrain horizon is searched (default 20 km)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)
    return p


def _check(args):
    if not -90.0 <= args.lat <= 90.0:
        raise InputError(f"--lat must be within [-90, 90] degrees, got {args.lat!r}")
    if not -180.0 <= args.lon <= 360.0:
        raise InputError(f"--lon must be within [-180, 360] degrees (east positive), got {args.lon!r}")
    if not 1 <= args.days <= 366:
        raise InputError(f"--days must be 1 to 366, got {args.days!r}")
    if not -14.0 <= args.utc_offset <= 14.0:
        raise InputError(f"--utc-offset must be within [-14, 14] hours, got {args.utc_offset!r}")
    m = re.fullmatch(r"(\d{4})-(\d{2})-(\d{2})", args.date.strip())
    if not m:
        raise InputError(f"--date must be YYYY-MM-DD, got {args.date!r}")
    return tuple(int(v) for v in m.groups())


def run(args) -> int:
    from ..astro.almanac import events
    from ..astro.timescale import jd_to_iso, julian_date

    year, month, day = _check(args)
    try:
        jd0 = float(julian_date(year, month, day)) - args.utc_offset / 24.0
    except (ValueError, InputError) as exc:
        raise InputError(f"--date {args.date!r} is not a calendar date ({exc})") from None
    lon = args.lon - 360.0 if args.lon > 180.0 else args.lon
    horizon = None
    if args.dem is not None:
        from ..terrain import open_dem
        from ..terrain.point_horizon import horizon_profile_deg

        if not args.max_distance_km > 0:
            raise InputError(f"--max-distance-km must be > 0, got {args.max_distance_km!r}")
        horizon = horizon_profile_deg(open_dem(args.dem), args.lat, lon, max_distance_m=1000.0 * args.max_distance_km,
                                      observer_height_m=0.0)
    days = events(args.lat, lon, jd0, days=args.days, elevation_m=args.elevation, horizon=horizon)
    order = ORDER + (TERRAIN_ORDER if horizon is not None else ())
    shift = args.utc_offset / 24.0

    def stamp(jd):
        return {"utc": jd_to_iso(jd), "local": jd_to_iso(jd + shift)[:-1]} if args.utc_offset else {"utc": jd_to_iso(jd)}

    out = []
    for d in days:
        out.append({
            "date": jd_to_iso(d.jd_start + shift)[:10],
            "events": {k: [stamp(t) for t in d.events[k]] for k in order},
            "sun_always_up": d.sun_always_up, "sun_always_down": d.sun_always_down,
            "moon_always_up": d.moon_always_up, "moon_always_down": d.moon_always_down,
            "moon_illuminated_fraction": round(d.moon_fraction_noon, 4),
        })
    doc = {"dem": args.dem, "latitude_deg": args.lat, "longitude_deg": lon, "elevation_m": args.elevation,
           "utc_offset_h": args.utc_offset, "conventions": "USNO: Sun centre at -50', Moon upper limb "
           "(topocentric) at -34', twilight at -6/-12/-18 deg", "days": out}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    zone = f"UTC{args.utc_offset:+g}" if args.utc_offset else "UTC"
    for d in out:
        print(f"{d['date']}  ({zone})  lat {args.lat:g}  lon {lon:g}  "
              f"Moon {100 * d['moon_illuminated_fraction']:.0f} % illuminated")
        for k in order:
            times = d["events"][k]
            when = ", ".join((t.get("local") or t["utc"][:-1])[11:16] for t in times) if times else _none(k, d)
            print(f"  {LABELS[k]:<18} {when}")
    return 0


def _none(kind, d):
    body = kind.split(".")[0]
    if d[f"{body}_always_up"] and kind.endswith(("rise", "set")):
        return "-- (up all day)"
    if d[f"{body}_always_down"] and kind.endswith(("rise", "set", "transit")) and kind != f"{body}.transit":
        return "-- (down all day)"
    return "--"
