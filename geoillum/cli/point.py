"""``geoillum point``: the illumination chain at a place and time (or a range, or a CSV)."""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys

import numpy as np

from ..errors import InputError
from ..models import OPTIONS, PRESETS


def add_parser(sub):
    p = sub.add_parser(
        "point", help="illumination at a place and time",
        description="Sun, Moon and starlight at points: positions, phase, and lux through the atmosphere.",
        epilog="Option keys: " + ", ".join(f"{k}" for k in OPTIONS),
    )
    p.add_argument("--lat", type=float, help="geodetic latitude [deg], -90..90")
    p.add_argument("--lon", type=float, help="east longitude [deg]")
    p.add_argument("--elevation", type=float, default=0.0, metavar="M", help="height [m] (default 0)")
    p.add_argument("--time", help="ISO 8601 instant, UTC unless an offset is given (2026-12-24T22:00:00Z)")
    p.add_argument("--until", help="end of a time range (ISO 8601), with --time as its start")
    p.add_argument("--step", default="1h", help="step of a time range: 15min, 1h, 30s (default 1h)")
    p.add_argument("--csv", metavar="FILE", help="CSV with columns time,lat,lon[,elevation_m]")
    p.add_argument("--preset", default="undeger2009", help=f"one of: {', '.join(PRESETS)}")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="scene option, repeatable (e.g. moon.parallax=true, atmosphere.model=turbidity)")
    p.add_argument("--json", action="store_true", help="print one JSON object per row (JSON lines)")
    p.set_defaults(func=run)
    return p


def _parse_options(pairs):
    from ..scene import parse_option_value

    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise InputError(f"--option {pair!r}: write KEY=VALUE, e.g. moon.parallax=true")
        k, v = pair.split("=", 1)
        out[k.strip()] = parse_option_value(k.strip(), v)
    return out


def _read_csv(path):
    from ..timescale import parse_instant

    from ..userfiles import read_text

    text = read_text(path, what="--csv", kind="CSV file")
    jd, lat, lon, el = [], [], [], []
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        cols = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in ("time", "lat", "lon") if c not in cols]
        if missing:
            raise InputError(f"--csv {path}: missing column(s) {missing}; the header must be time,lat,lon[,elevation_m]")
        for i, row in enumerate(reader, start=2):
            row = {(k or "").strip(): (v.strip() if isinstance(v, str) else v) for k, v in row.items()}
            for col in ("time", "lat", "lon"):
                if row.get(col) in (None, ""):
                    raise InputError(f"--csv {path}, line {i}: column {col!r} is missing or empty")
            jd.append(parse_instant(row["time"], what=f"--csv {path}, line {i}, column 'time'"))
            for col, dest in (("lat", lat), ("lon", lon), ("elevation_m", el)):
                val = row.get(col)
                if col == "elevation_m" and val in (None, ""):
                    dest.append(0.0)
                    continue
                try:
                    dest.append(float(val))
                except ValueError:
                    raise InputError(f"--csv {path}, line {i}, column {col!r}: not a number: {val!r}") from None
            if not -90.0 <= lat[-1] <= 90.0:
                raise InputError(f"--csv {path}, line {i}, column 'lat': must be within [-90, 90], got {lat[-1]}")
    except csv.Error as exc:
        raise InputError(f"--csv {path}, line {reader.line_num}: not a CSV row ({exc}); the file must be "
                         "text with columns time,lat,lon[,elevation_m]") from None
    if not jd:
        raise InputError(f"--csv {path}: no data rows")
    return np.array(jd), np.array(lat), np.array(lon), np.array(el)


def run(args) -> int:
    from ..point import POINT_KEYS, illuminate_point
    from ..scene import nest_dotted
    from ..timescale import jd_range, parse_instant, parse_step_seconds

    if args.preset not in PRESETS:
        raise InputError(f"--preset: unknown preset {args.preset!r}; choose one of {', '.join(PRESETS)}")
    options = _parse_options(args.option)
    if args.csv:
        if args.time or args.lat is not None:
            raise InputError("--csv takes times and places from the file; drop --time/--lat/--lon")
        jd, lat, lon, el = _read_csv(args.csv)
    else:
        if args.lat is None or args.lon is None or not args.time:
            raise InputError("give --lat, --lon and --time (or --csv FILE)")
        if not -90.0 <= args.lat <= 90.0:
            raise InputError(f"--lat must be within [-90, 90], got {args.lat}")
        if not math.isfinite(args.lon):
            raise InputError(f"--lon must be a finite number, got {args.lon}")
        start = parse_instant(args.time, what="--time")
        if args.until:
            end = parse_instant(args.until, what="--until")
            if end < start:
                raise InputError("--until is before --time; swap them")
            jd = jd_range(start, end, parse_step_seconds(args.step, what="--step"))
        else:
            jd = np.array([start])
        lat, lon, el = args.lat, args.lon, args.elevation
    ds = illuminate_point(jd, lat, lon, elevation_m=el, preset=args.preset, options=options)
    rows = _rows(ds, POINT_KEYS)
    out = sys.stdout
    if args.json:
        for r in rows:
            out.write(json.dumps(nest_dotted(r)) + "\n")
    else:
        _table(rows, out)
    return 0


def _rows(ds, keys):
    n = ds.sizes[next(iter(ds.sizes))]
    cols = {k: ds[k].values for k in keys}
    rows = []
    for i in range(n):
        r = {}
        for k in keys:
            v = cols[k][i]
            r[k] = v.item() if hasattr(v, "item") else v
        rows.append(r)
    return rows


def _table(rows, out):
    cols = [("time_utc", "time (UTC)", "{}"), ("sun.altitude_deg", "sun alt°", "{:.2f}"),
            ("sun.azimuth_deg", "sun az°", "{:.2f}"), ("sun.horizontal_lux", "sun lx", "{:.4g}"),
            ("moon.altitude_deg", "moon alt°", "{:.2f}"), ("moon.azimuth_deg", "moon az°", "{:.2f}"),
            ("moon.illuminated_fraction", "moon frac", "{:.3f}"), ("moon.horizontal_lux", "moon lx", "{:.4g}"),
            ("stars.horizontal_lux", "stars lx", "{:.3g}"), ("total_horizontal_lux", "total lx", "{:.4g}")]
    cells = [[c[1] for c in cols]] + [[fmt.format(r[k]) for k, _, fmt in cols] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    for j, row in enumerate(cells):
        out.write("  ".join(s.rjust(w) for s, w in zip(row, widths)) + "\n")
        if j == 0:
            out.write("  ".join("-" * w for w in widths) + "\n")
