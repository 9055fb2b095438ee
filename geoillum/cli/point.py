"""``geoillum point``: the illumination chain at a place and time (or a range, or a CSV)."""
from __future__ import annotations

import argparse
import csv
import io
import json
import sys
import time

import numpy as np

from ..errors import InputError
from ..config.options import OPTIONS, PRESETS


def add_parser(sub):
    p = sub.add_parser(
        "point", help="illumination at a place and time",
        description="Sun, Moon and starlight at points: positions, phase, and lux through the atmosphere.",
        epilog="Option keys: " + ", ".join(f"{k}" for k in OPTIONS),
    )
    p.add_argument("--lat", type=float, help="geodetic latitude [deg], -90..90")
    p.add_argument("--lon", type=float, help="east longitude [deg]")
    p.add_argument("--elevation", type=float, default=None, metavar="M", help="height [m] (default 0)")
    p.add_argument("--time", help="ISO 8601 instant, UTC unless an offset is given (2026-12-24T22:00:00Z)")
    p.add_argument("--until", help="end of a time range (ISO 8601), with --time as its start")
    p.add_argument("--step", default=None, help="step of a time range: 15min, 1h, 30s (default 1h)")
    p.add_argument("--csv", metavar="FILE", help="CSV with columns time,lat,lon[,elevation_m]")
    p.add_argument("--preset", default="undeger2009", help=f"one of: {', '.join(PRESETS)}")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="scene option, repeatable (e.g. moon.parallax=true, atmosphere.model=turbidity)")
    p.add_argument("--json", action="store_true", help="print one JSON object per row (JSON lines)")
    p.set_defaults(func=run)
    return p


def _parse_options(pairs):
    from ..config.scene import parse_option_value

    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise InputError(f"--option {pair!r}: write KEY=VALUE, e.g. moon.parallax=true")
        k, v = pair.split("=", 1)
        out[k.strip()] = parse_option_value(k.strip(), v)
    return out


def _read_csv(path):
    """(jd, lat, lon, elevation_m) arrays of a CSV time,lat,lon[,elevation_m]; InputError names the line."""
    from ..pipeline.point import east_longitude_deg
    from ..userfiles import read_text

    text = read_text(path, what="--csv", kind="CSV file")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        cols = [c.strip() for c in (reader.fieldnames or [])]
        missing = [c for c in ("time", "lat", "lon") if c not in cols]
        if missing:
            raise InputError(f"--csv {path}: missing column(s) {missing}; the header must be time,lat,lon[,elevation_m]")
        rows = [_csv_row(row, f"--csv {path}, line {i}") for i, row in enumerate(reader, start=2)]
    except csv.Error as exc:
        raise InputError(f"--csv {path}, line {reader.line_num}: not a CSV row ({exc}); the file must be "
                         "text with columns time,lat,lon[,elevation_m]") from None
    if not rows:
        raise InputError(f"--csv {path}: no data rows")
    jd, lat, lon, el = (np.array(c, dtype=np.float64) for c in zip(*rows))
    return jd, lat, east_longitude_deg(lon, what=f"--csv {path}, column 'lon':"), el


def _csv_row(row: dict, where: str) -> tuple[float, float, float, float]:
    """(jd, lat, lon, elevation_m) of one CSV row; ``where`` names the file and line."""
    from ..pipeline.point import check_longitude_deg
    from ..astro.timescale import parse_instant

    row = {(k or "").strip(): (v.strip() if isinstance(v, str) else v) for k, v in row.items()}
    for col in ("time", "lat", "lon"):
        if row.get(col) in (None, ""):
            raise InputError(f"{where}: column {col!r} is missing or empty")
    jd = parse_instant(row["time"], what=f"{where}, column 'time'")
    lat, lon, el = (_csv_number(row, col, where) for col in ("lat", "lon", "elevation_m"))
    if not -90.0 <= lat <= 90.0:
        raise InputError(f"{where}, column 'lat': must be within [-90, 90], got {lat}")
    check_longitude_deg(lon, what=f"{where}, column 'lon':")
    return jd, lat, lon, el


def _csv_number(row: dict, col: str, where: str) -> float:
    val = row.get(col)
    if col == "elevation_m" and val in (None, ""):
        return 0.0
    try:
        return float(val)
    except ValueError:
        raise InputError(f"{where}, column {col!r}: not a number: {val!r}") from None


#: more rows than this get a warning with the count before anything is computed
WARN_ROWS = 100_000
#: more rows than this are refused (at ~5000 rows/s, half an hour and ~7 GB of JSON lines)
MAX_ROWS = 10_000_000
CHUNK_ROWS = 10_000  #: rows computed and written at a time (bounded memory, progress between chunks)
PROGRESS_EVERY_S = 5.0  #: a progress line at most this often on a non-terminal stderr [s]


def run(args) -> int:
    from ..astro.ephemeris import warn_unvalidated_dates

    if args.preset not in PRESETS:
        raise InputError(f"--preset: unknown preset {args.preset!r}; choose one of {', '.join(PRESETS)}")
    options = _parse_options(args.option)
    if args.csv:
        given = [f"--{k}" for k in ("time", "until", "lat", "lon", "elevation") if getattr(args, k) is not None]
        if given:
            raise InputError(f"--csv takes times and places from the file; drop {', '.join(given)}")
        jd, lat, lon, el = _read_csv(args.csv)
        warn_unvalidated_dates(jd, what=f"--csv {args.csv}, column 'time'")
    else:
        jd, lat, lon, el = _single_place(args)
        warn_unvalidated_dates(jd, what="--time/--until" if args.until else "--time")
    _write(jd, lat, lon, el, args, options)
    return 0


def _single_place(args):
    """(jd, lat, lon, elevation) of --lat/--lon/--elevation and --time [--until --step]."""
    from ..pipeline.point import east_longitude_deg

    if args.lat is None or args.lon is None or not args.time:
        raise InputError("give --lat, --lon and --time (or --csv FILE)")
    if not -90.0 <= args.lat <= 90.0:
        raise InputError(f"--lat must be within [-90, 90], got {args.lat}")
    lon = float(east_longitude_deg(args.lon, what="--lon"))
    el = 0.0 if args.elevation is None else args.elevation
    if not -12000.0 <= el <= 100000.0:
        raise InputError(f"--elevation must be a height within [-12000, 100000] m, got {el}")
    return _times(args), args.lat, lon, el


def _times(args) -> np.ndarray:
    """Julian dates of --time, or of --time to --until every --step (counted before allocating)."""
    from ..errors import warn
    from ..astro.timescale import jd_range, jd_range_count, parse_instant, parse_step_seconds

    start = parse_instant(args.time, what="--time")
    if not args.until:
        if args.step is not None:
            warn(f"--step {args.step!r} is ignored without --until (one time, --time)")
        return np.array([start])
    end = parse_instant(args.until, what="--until")
    if end < start:
        raise InputError("--until is before --time; swap them")
    step = "1h" if args.step is None else args.step
    step_s = parse_step_seconds(step, what="--step")
    n = jd_range_count(start, end, step_s)
    if n > MAX_ROWS:
        raise InputError(f"--time {args.time} --until {args.until} --step {step} gives {n:,} rows, more than "
                         f"{MAX_ROWS:,} that point prints (tens of minutes to hours, gigabytes of text); use a larger --step, split the "
                         "range into several calls, or `geoillum run` for rasters")
    if n > WARN_ROWS:
        warn(f"--time {args.time} --until {args.until} --step {step} gives {n:,} rows; "
             "this takes a while (progress on stderr)")
    return jd_range(start, end, step_s)


def _write(jd, lat, lon, el, args, options) -> None:
    """Compute and print the rows CHUNK_ROWS at a time, with progress on stderr for long requests."""
    from ..pipeline.point import POINT_KEYS, illuminate_jd
    from ..config.scene import nest_dotted

    n = jd.size
    progress = _Progress(n, sys.stderr)
    widths = None
    for i in range(0, n, CHUNK_ROWS):
        part = [v[i:i + CHUNK_ROWS] if np.ndim(v) else v for v in (jd, lat, lon, el)]
        ds = illuminate_jd(part[0], part[1], part[2], elevation_m=part[3], preset=args.preset, options=options)
        rows = _rows(ds, POINT_KEYS + (PLACE_KEYS if args.csv else ()))
        if args.json:
            sys.stdout.write("".join(json.dumps(nest_dotted(r)) + "\n" for r in rows))
        else:
            widths = _table(rows, sys.stdout, widths)
        progress.update(min(i + CHUNK_ROWS, n))
    progress.close()


def _clock() -> float:
    return time.monotonic()


class _Progress:
    """Rows done on stderr: a line every PROGRESS_EVERY_S, or one updated line on a terminal."""

    def __init__(self, n: int, stream):
        self.n, self.stream = n, stream
        self.t0 = self.last = _clock()
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.shown = False

    def update(self, done: int) -> None:
        now = _clock()
        if done >= self.n or now - self.last < (0.5 if self.tty else PROGRESS_EVERY_S):
            return
        self.last, el = now, now - self.t0
        left = el / done * (self.n - done)
        line = (f"geoillum point: {done:,} of {self.n:,} rows ({100.0 * done / self.n:.1f} %), "
                f"{el:.0f} s elapsed, about {left:.0f} s left")
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")


#: with --csv each row also says its place
PLACE_KEYS = ("latitude_deg", "longitude_deg", "elevation_m")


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


def _table(rows, out, widths=None):
    """Print rows as a table; the header and widths come from the first call (``widths`` None)."""
    cols = [("time_utc", "time (UTC)", "{}"), ("sun.altitude_deg", "sun alt°", "{:.2f}"),
            ("sun.azimuth_deg", "sun az°", "{:.2f}"), ("sun.horizontal_lux", "sun lx", "{:.4g}"),
            ("moon.altitude_deg", "moon alt°", "{:.2f}"), ("moon.azimuth_deg", "moon az°", "{:.2f}"),
            ("moon.illuminated_fraction", "moon frac", "{:.3f}"), ("moon.horizontal_lux", "moon lx", "{:.4g}"),
            ("stars.horizontal_lux", "stars lx", "{:.3g}"), ("sky.horizontal_lux", "sky lx", "{:.4g}"),
            ("total_horizontal_lux", "total lx", "{:.4g}")]
    if rows and "latitude_deg" in rows[0]:  # places from --csv: say which row is which
        cols[1:1] = [("latitude_deg", "lat°", "{:.5f}"), ("longitude_deg", "lon°", "{:.5f}"),
                     ("elevation_m", "elev m", "{:.1f}")]
    body = [[fmt.format(r[k]) for k, _, fmt in cols] for r in rows]
    if widths is None:  # the first chunk sets the widths and prints the header
        header = [c[1] for c in cols]
        widths = [max(len(row[i]) for row in [header] + body) for i in range(len(cols))]
        body = [header, ["-" * w for w in widths]] + body
    for row in body:
        out.write("  ".join(s.rjust(w) for s, w in zip(row, widths)) + "\n")
    return widths
