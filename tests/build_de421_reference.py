"""Build ``tests/data/de421_reference.npz``: Sun and Moon from JPL DE421 via Skyfield.

Run from the repository root whenever the sample design below changes::

    .venv/bin/python tests/build_de421_reference.py

Offline: the ephemeris and the time-scale tables come from the ``skyfield-data`` package
(``skyfield_data.get_skyfield_data_path()`` + ``skyfield.api.Loader``); nothing is downloaded.
The script is deterministic (fixed seed), so a rebuild reproduces the committed file up to
Skyfield/skyfield-data versions, which are stored in the file.

Sample design
-------------
* ``N`` instants uniform in UT1 over 1950-01-01 .. 2050-01-01 (inside DE421's span).
* Places uniform on the sphere, with 10 % forced to |lat| > 85° and 1 % exactly at a pole;
  longitudes in [−180, 180); elevations 0–4000 m.
* Times are **UT1** Julian dates (``ts.ut1_jd``): geoillum's JD is UT, so both sides see the
  same Earth rotation, and Skyfield's built-in ΔT turns UT1 into TT for DE421.

Stored per row (degrees unless the name says otherwise)
-------------------------------------------------------
* ``sun_alt_app``, ``sun_az_app``: topocentric **apparent** (light time, aberration, light
  deflection, precession-nutation, true sidereal time), no refraction;
* ``sun_alt_ast``, ``sun_az_ast``: topocentric **astrometric** (light time only), in the same
  local frame;
* ``moon_alt_app``, ``moon_az_app``, ``moon_alt_ast``, ``moon_az_ast``: the same for the Moon,
  seen from the surface (so with parallax);
* ``moon_ra_app_date``, ``moon_dec_app_date``, ``sun_ra_app_date``, ``sun_dec_app_date``:
  geocentric apparent right ascension and declination, equator and equinox of date;
* ``moon_dist_geo_km``, ``moon_dist_topo_km``, ``sun_dist_au``: distances;
* ``moon_fraction``: illuminated fraction (``almanac.fraction_illuminated``, geocentric);
* ``moon_phase_deg``: phase angle Sun–Moon–Earth (``almanac.phase_angle``).
"""
from __future__ import annotations

import pathlib
import warnings

import numpy as np

N = 2000
SEED = 20090101
OUT = pathlib.Path(__file__).resolve().parent / "data" / "de421_reference.npz"
JD_1950 = 2433282.5  # 1950-01-01 00:00 UT1
JD_2050 = 2469807.5  # 2050-01-01 00:00 UT1


def load_de421():
    """(DE421 ephemeris, timescale) from skyfield-data, offline; the built-in ΔT table."""
    from skyfield.api import Loader

    with warnings.catch_warnings():  # "finals2000A.all has expired": the built-in ΔT is used
        warnings.simplefilter("ignore")
        import skyfield_data

        load = Loader(skyfield_data.get_skyfield_data_path())
        return load("de421.bsp"), load.timescale(builtin=True)


def build(n: int = N, seed: int = SEED) -> dict[str, np.ndarray]:
    import skyfield
    from skyfield import almanac
    from skyfield.api import wgs84

    eph, ts = load_de421()
    earth, sun, moon = eph["earth"], eph["sun"], eph["moon"]

    rng = np.random.default_rng(seed)
    jd = rng.uniform(JD_1950, JD_2050, n)
    lat = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    polar = rng.choice(n, n // 10, replace=False)
    lat[polar] = rng.uniform(85.0, 90.0, polar.size) * rng.choice([-1.0, 1.0], polar.size)
    lat[polar[: n // 100]] = 90.0 * np.sign(lat[polar[: n // 100]])
    lon = rng.uniform(-180.0, 180.0, n)
    elev = rng.uniform(0.0, 4000.0, n)

    t = ts.ut1_jd(jd)
    place = wgs84.latlon(lat, lon, elevation_m=elev)
    observer = earth + place
    out = {"jd_ut1": jd, "lat": lat, "lon": lon, "elevation_m": elev}
    for name, body in (("sun", sun), ("moon", moon)):
        ast = observer.at(t).observe(body)
        for kind, pos in (("ast", ast), ("app", ast.apparent())):
            x_north, y_east, z_up = pos.frame_xyz(place).au  # (north, east, up) of the place
            out[f"{name}_alt_{kind}"] = np.degrees(np.arctan2(z_up, np.hypot(x_north, y_east)))
            out[f"{name}_az_{kind}"] = np.mod(np.degrees(np.arctan2(y_east, x_north)), 360.0)
        geo = earth.at(t).observe(body).apparent()
        ra, dec, dist = geo.radec(epoch="date")
        out[f"{name}_ra_app_date"] = ra._degrees
        out[f"{name}_dec_app_date"] = dec.degrees
        if name == "sun":
            out["sun_dist_au"] = dist.au
        else:
            out["moon_dist_geo_km"] = dist.km
            out["moon_dist_topo_km"] = ast.distance().km
    out["moon_fraction"] = np.asarray(almanac.fraction_illuminated(eph, "moon", t), dtype=np.float64)
    out["moon_phase_deg"] = almanac.phase_angle(eph, "moon", t).degrees
    out["meta"] = np.array(f"skyfield {skyfield.__version__}; skyfield-data {_version('skyfield-data')}; "
                           f"de421.bsp; seed {seed}; n {n}; times UT1 1950-2050")
    return out


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)


def main() -> None:
    data = build()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_name(OUT.stem + ".tmp.npz")
    np.savez_compressed(tmp, **data)
    tmp.replace(OUT)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1024:.0f} KiB, {len(data['jd_ut1'])} rows)")


if __name__ == "__main__":
    main()
