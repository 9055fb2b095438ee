#!/usr/bin/env python3
"""Reference outputs for a behaviour-preserving restructure (issue 14): the digest of every
channel of every shipped config's stack, and every ``geoillum point --json`` row of a fixed set
of calls, made from the code *before* the restructure and compared after it.

    .venv/bin/python tools/reference_outputs.py write            # tests/fixtures/reference_outputs.json
    .venv/bin/python tools/reference_outputs.py write --only default
    .venv/bin/python tools/reference_outputs.py check            # every difference, exit 1 if any

Each config runs as shipped (its DEM, bbox, times and scene) with its output redirected into a
temporary folder and without previews or exports (they are drawn from the same arrays).  A
stack's digest is the sha256 of each part's channel as stored (float32 or half, row-major)
plus the part's numeric ``geoillum:`` header values (times, positions, phase).  Configs whose
DEM is missing (no ``../shared``) are left out and said so.  The point rows are the JSON lines
themselves (small), at the hard cases of the mission: poles, the antimeridian, a source at the
horizon, new and full Moon, far dates, both presets and several models.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import pathlib
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "reference_outputs.json"
#: header attributes that are data (not the version, the config's path or the fingerprint)
DATA_ATTRS = ("geoillum:julian_date", "geoillum:time", "geoillum:sun_altitude_deg", "geoillum:sun_azimuth_deg",
              "geoillum:moon_altitude_deg", "geoillum:moon_azimuth_deg", "geoillum:moon_fraction",
              "geoillum:moon_phase_angle_deg", "geoillum:stages", "geoillum:skipped", "geoillum:units")

POINT_CALLS = [
    ["--lat", "46.5", "--lon", "8.0", "--time", "2026-12-24T00:00Z", "--until", "2026-12-25T00:00Z", "--step", "3h"],
    ["--lat", "46.5", "--lon", "8.0", "--time", "2026-12-24T00:00Z", "--until", "2026-12-25T00:00Z", "--step", "3h",
     "--preset", "planning"],
    ["--lat", "90", "--lon", "0", "--time", "2026-03-20T00:00Z", "--until", "2026-03-21T00:00Z", "--step", "6h",
     "--preset", "planning"],
    ["--lat", "-90", "--lon", "0", "--time", "2026-06-21T12:00Z", "--preset", "planning"],
    ["--lat", "-16.5", "--lon", "179.999", "--time", "2026-12-08T12:00Z", "--until", "2026-12-09T12:00Z",
     "--step", "4h", "--preset", "planning"],
    ["--lat", "-16.5", "--lon", "-179.999", "--time", "2026-12-23T20:00Z", "--until", "2026-12-24T08:00Z",
     "--step", "4h", "--option", "moon.parallax=true"],
    ["--lat", "36.6", "--lon", "-84.2", "--elevation", "500", "--time", "2026-09-23T00:00Z", "--preset", "planning",
     "--option", "twilight.model=urban2013", "--option", "atmosphere.model=turbidity",
     "--option", "atmosphere.visibility_km=0.5"],
    ["--lat", "36.6", "--lon", "-84.2", "--time", "1650-07-01T12:00Z", "--preset", "planning"],
    ["--lat", "36.6", "--lon", "-84.2", "--time", "2450-07-01T12:00Z", "--preset", "planning"],
    ["--lat", "70.0", "--lon", "25.0", "--time", "2026-12-21T11:00Z", "--until", "2026-12-21T13:00Z",
     "--step", "30min", "--preset", "planning", "--option", "moon.model=krisciunas1991",
     "--option", "stars.model=airglow"],
]


def _configs():
    return sorted((ROOT / "configs").glob("*.yaml"))


def _digest_stack(path: pathlib.Path) -> dict:
    import numpy as np
    import OpenImageIO as oiio

    from geoillum.io.exr import read_exr_headers

    out = {}
    headers = read_exr_headers(path)
    inp = oiio.ImageInput.open(str(path))
    try:
        for k, h in enumerate(headers):
            spec = inp.spec(k, 0)
            pixels = inp.read_image(k, 0, 0, spec.nchannels, "unknown")
            name = h.get("name")
            attrs = {a: _plain(h[a]) for a in DATA_ATTRS if a in h}
            chans = {}
            pixels = pixels.reshape(spec.height, spec.width, spec.nchannels)
            for c, ch in enumerate(spec.channelnames):
                arr = np.ascontiguousarray(pixels[..., c])
                chans[ch] = f"{arr.dtype.str}:{hashlib.sha256(arr.tobytes()).hexdigest()}"
            out[name] = {"channels": chans, "attrs": attrs}
    finally:
        inp.close()
    return out


def _plain(v):
    import numpy as np

    if isinstance(v, np.ndarray):
        return [float(x) for x in np.ravel(v)]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v if isinstance(v, (str, int, float, bool, type(None), list)) else str(v)


def run_config(path: pathlib.Path, folder: pathlib.Path) -> dict | str:
    """The digests of one shipped config's stack, or why it was left out."""
    from geoillum.pipeline import job
    from geoillum.config import validate_mapping
    from geoillum.config.yaml_io import parse_yaml
    from geoillum.errors import InputError

    data = parse_yaml(path.read_text(), source=str(path))[0]
    out = data.setdefault("output", {})
    for k in ("previews", "geotiff", "netcdf", "zarr"):
        out.pop(k, None)
    out["path"] = str(folder / f"{path.stem}.exr")
    try:
        cfg = validate_mapping(data, base=path.parent)
    except InputError as exc:
        return f"left out: {exc}"
    job.run_job(cfg, progress=False)
    return _digest_stack(folder / f"{path.stem}.exr")


def point_rows(args: list[str]) -> list[dict]:
    from geoillum.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["point", "--json", *args])
    if rc not in (0, None):
        raise SystemExit(f"geoillum point {' '.join(args)} exited with {rc}")
    return [json.loads(line) for line in buf.getvalue().splitlines() if line.strip()]


def make(only: str | None) -> dict:
    result = {"configs": {}, "point": []}
    with tempfile.TemporaryDirectory(prefix="geoillum-reference-") as tmp:
        for p in _configs():
            if only and p.stem != only:
                continue
            print(f"running {p.name} ...", file=sys.stderr, flush=True)
            result["configs"][p.stem] = run_config(p, pathlib.Path(tmp))
    if not only:
        result["point"] = [{"args": a, "rows": point_rows(a)} for a in POINT_CALLS]
    return result


def diff(ref: dict, now: dict) -> list[str]:
    out = []
    for name, want in ref["configs"].items():
        got = now["configs"].get(name)
        if isinstance(want, str) or got is None:
            continue
        if isinstance(got, str):
            out.append(f"{name}: {got}")
            continue
        for part in sorted(set(want) | set(got)):
            w, g = want.get(part), got.get(part)
            if w is None or g is None:
                out.append(f"{name}/{part}: part {'added' if w is None else 'missing'}")
                continue
            for ch in sorted(set(w["channels"]) | set(g["channels"])):
                if w["channels"].get(ch) != g["channels"].get(ch):
                    out.append(f"{name}/{part}/{ch}: differs")
            for a in sorted(set(w["attrs"]) | set(g["attrs"])):
                if w["attrs"].get(a) != g["attrs"].get(a):
                    out.append(f"{name}/{part} {a}: {w['attrs'].get(a)!r} -> {g['attrs'].get(a)!r}")
    for w, g in zip(ref.get("point", []), now.get("point", [])):
        # a key the reference lacks is a later addition (issue 15's sky term): every key it has
        # must be as it was
        if len(w["rows"]) != len(g["rows"]) or any(_kept(rw, rg) != rw for rw, rg in zip(w["rows"], g["rows"])):
            out.append(f"point {' '.join(w['args'])}: rows differ")
    return out


def _kept(want, got):
    """``got`` restricted to the (nested) keys of ``want``."""
    if not isinstance(want, dict) or not isinstance(got, dict):
        return got
    return {k: _kept(v, got.get(k)) for k, v in want.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("write", "check"))
    ap.add_argument("--only", help="one config (its file stem), e.g. default")
    a = ap.parse_args(argv)
    now = make(a.only)
    if a.action == "write":
        old = json.loads(FIXTURE.read_text()) if FIXTURE.exists() and a.only else {"configs": {}, "point": []}
        old["configs"].update(now["configs"])
        if not a.only:
            old["point"] = now["point"]
        FIXTURE.parent.mkdir(parents=True, exist_ok=True)
        tmp = FIXTURE.with_suffix(".tmp")
        tmp.write_text(json.dumps(old, indent=1, sort_keys=True) + "\n")
        tmp.replace(FIXTURE)
        left = [k for k, v in old["configs"].items() if isinstance(v, str)]
        print(f"wrote {FIXTURE.relative_to(ROOT)}: {len(old['configs'])} configs ({len(left)} left out), "
              f"{sum(len(p['rows']) for p in old['point'])} point rows")
        return 0
    ref = json.loads(FIXTURE.read_text())
    if a.only:
        ref = {"configs": {a.only: ref["configs"][a.only]}, "point": []}
    bad = diff(ref, now)
    print("\n".join(bad) if bad else "bit-identical: every channel, header value and point row")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
