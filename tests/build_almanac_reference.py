"""Build ``tests/data/almanac_reference.npz``: rise, set, transit and twilight times from JPL DE421
through Skyfield's almanac (offline: ``skyfield-data``).

Run from the repository root whenever the sample design below changes::

    .venv/bin/python tests/build_almanac_reference.py

Sample design (fixed seed): ``N`` place-days, each a UT1 day from 0h, uniform over 1960–2040;
places uniform on the sphere, with 10 % forced to |lat| 60–89° (polar days and nights, grazing
Suns and Moons); elevation 0 m.  Skyfield's conventions are the USNO's: the Sun's centre at
−0.8333° (34′ refraction + 16′ semi-diameter), the Moon's topocentric centre at −34′ − its
semi-diameter, twilight at −6/−12/−18° (``dark_twilight_day``), transits at hour angle 0.

Stored: ``jd0`` (UT1 day start), ``lat``, ``lon``, and per event kind an (N, 3) array of UT1
Julian dates, NaN-padded (``sun.rise``, ``sun.set``, ``sun.transit``, ``sun.civil_begin`` …
``sun.astronomical_end``, ``moon.rise``, ``moon.set``, ``moon.transit``).
"""
from __future__ import annotations

import pathlib
import sys

import numpy as np

N = 1200
SEED = 20261224
OUT = pathlib.Path(__file__).resolve().parent / "data" / "almanac_reference.npz"
sys.path.insert(0, str(OUT.parents[1]))  # (tests/: the DE421 builder's loader)
JD_1960 = 2436934.5
JD_2040 = 2466154.5
KINDS = ("sun.rise", "sun.set", "sun.transit", "sun.civil_begin", "sun.civil_end", "sun.nautical_begin",
         "sun.nautical_end", "sun.astronomical_begin", "sun.astronomical_end", "moon.rise", "moon.set",
         "moon.transit")
#: dark_twilight_day's value change (before, after) -> event kind
TWILIGHT_STEPS = {(0, 1): "sun.astronomical_begin", (1, 2): "sun.nautical_begin", (2, 3): "sun.civil_begin",
                  (1, 0): "sun.astronomical_end", (2, 1): "sun.nautical_end", (3, 2): "sun.civil_end"}


def build(n: int = N, seed: int = SEED) -> dict[str, np.ndarray]:
    import skyfield
    from skyfield import almanac
    from skyfield.api import wgs84

    from build_de421_reference import load_de421

    eph, ts = load_de421()
    earth, sun, moon = eph["earth"], eph["sun"], eph["moon"]
    rng = np.random.default_rng(seed)
    jd0 = np.floor(rng.uniform(JD_1960, JD_2040, n) - 0.5) + 0.5
    lat = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    polar = rng.choice(n, n // 10, replace=False)
    lat[polar] = rng.uniform(60.0, 89.0, polar.size) * rng.choice([-1.0, 1.0], polar.size)
    lon = rng.uniform(-180.0, 180.0, n)
    out = {k: np.full((n, 3), np.nan) for k in KINDS}
    for i in range(n):
        place = wgs84.latlon(float(lat[i]), float(lon[i]))
        observer = earth + place
        t0, t1 = ts.ut1_jd(jd0[i]), ts.ut1_jd(jd0[i] + 1.0)
        found = {k: [] for k in KINDS}
        for name, body in (("sun", sun), ("moon", moon)):
            for kind, fn in (("rise", almanac.find_risings), ("set", almanac.find_settings)):
                t, real = fn(observer, body, t0, t1)
                found[f"{name}.{kind}"] += [float(x) for x, r in zip(t.ut1, real) if r]
            t = almanac.find_transits(observer, body, t0, t1)
            found[f"{name}.transit"] += [float(x) for x in t.ut1]
        f = almanac.dark_twilight_day(eph, place)
        t, y = almanac.find_discrete(t0, t1, f)
        before = int(f(t0))
        for x, after in zip(t.ut1, y):
            kind = TWILIGHT_STEPS.get((before, int(after)))
            if kind:
                found[kind].append(float(x))
            before = int(after)
        for k, v in found.items():
            v = sorted(v)[:3]
            out[k][i, :len(v)] = v
    out.update(jd0=jd0, lat=lat, lon=lon, skyfield_version=np.array(skyfield.__version__))
    return out


if __name__ == "__main__":
    OUT.parent.mkdir(exist_ok=True)
    data = build()
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({len(data['jd0'])} place-days)")
