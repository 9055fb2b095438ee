"""Ephemeris knobs against JPL DE421 (Skyfield, offline): parallax, refraction, ΔT.

The reference is DE421 through Skyfield with the ``skyfield-data`` files (nothing is
downloaded): the topocentric *apparent* direction (light time, aberration, deflection,
precession–nutation), seen from the surface at random places, random UT1 instants
1950–2050.  Refraction rows compare with Skyfield's own refraction (10 °C, 1010 mbar) applied
to that apparent altitude.  The error is the great-circle angle between the two unit vectors.
Times are per 10⁶ (time, place) evaluations of the ephemeris + local directions.
"""
from __future__ import annotations

import warnings

import numpy as np

from ..astro.coordinates import altaz_to_enu
from ..astro.ephemeris import compute_ephemeris, source_direction
from .common import Row, Skipped, best_time, separation_deg

JD_1950, JD_2050 = 2433282.5, 2469807.5
SEED = 20261214
REFRACTION_T_C, REFRACTION_P_MBAR = 10.0, 1010.0  #: the conditions geoillum's refraction assumes


def de421_reference(n: int, seed: int = SEED) -> dict:
    """DE421 Sun and Moon at ``n`` random (UT1 time, place) samples (Skyfield, offline)."""
    from skyfield.api import Loader, wgs84
    from skyfield.earthlib import refract

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from skyfield_data import get_skyfield_data_path

        load = Loader(get_skyfield_data_path())
        eph = load("de421.bsp")
        ts = load.timescale(builtin=True)
    rng = np.random.default_rng(seed)
    jd = rng.uniform(JD_1950, JD_2050, n)
    lat = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    lon = rng.uniform(-180.0, 180.0, n)
    elev = rng.uniform(0.0, 3000.0, n)
    t = ts.ut1_jd(jd)
    place = wgs84.latlon(lat, lon, elevation_m=elev)
    observer = eph["earth"] + place
    out = {"jd": jd, "lat": lat, "lon": lon, "elev": elev}
    for name in ("sun", "moon"):
        app = observer.at(t).observe(eph[name]).apparent()
        x_n, y_e, z_u = app.frame_xyz(place).au
        alt = np.degrees(np.arctan2(z_u, np.hypot(x_n, y_e)))
        az = np.mod(np.degrees(np.arctan2(y_e, x_n)), 360.0)
        out[f"{name}_alt"], out[f"{name}_az"] = alt, az
        out[f"{name}_alt_refr"] = np.where(alt > -1.0, refract(alt, REFRACTION_T_C, REFRACTION_P_MBAR), alt)
    return out


def _directions(ref, source, *, parallax=False, refraction="none", delta_t=False):
    eph = compute_ephemeris(ref["jd"], delta_t=delta_t)
    return source_direction(eph, source, ref["lat"], ref["lon"], ref["elev"], parallax=parallax,
                            refraction=refraction, azimuth=False)


CASES = (  # (source, label, options, refracted reference?)
    ("sun", "Sun, paper (UT)", {}, False),
    ("sun", "Sun, paper + ΔT", {"delta_t": True}, False),
    ("moon", "Moon, paper (geocentric direction)", {}, False),
    ("moon", "Moon, + parallax", {"parallax": True}, False),
    ("moon", "Moon, + parallax + ΔT", {"parallax": True, "delta_t": True}, False),
    ("sun", "Sun, no refraction (vs refracted sky)", {}, True),
    ("sun", "Sun, + refraction Bennett", {"refraction": "bennett"}, True),
    ("sun", "Sun, + refraction Sæmundsson", {"refraction": "saemundsson"}, True),
    ("moon", "Moon, parallax, no refraction (vs refracted sky)", {"parallax": True}, True),
    ("moon", "Moon, parallax + refraction Bennett", {"parallax": True, "refraction": "bennett"}, True),
)


def rows(*, quick: bool) -> tuple[list[Row], list[Skipped]]:
    """The ephemeris rows (p99 angle against DE421, time per 10⁶ evaluations)."""
    try:
        ref = de421_reference(400 if quick else 10_000)
    except Exception as exc:  # skyfield or skyfield-data missing / unreadable
        return [], [Skipped("ephemeris", f"DE421 via skyfield + skyfield-data unavailable: {exc}")]
    n_time = 100_000 if quick else 1_000_000
    rng = np.random.default_rng(1)
    tj = rng.uniform(JD_1950, JD_2050, n_time)
    tlat, tlon = rng.uniform(-90, 90, n_time), rng.uniform(-180, 180, n_time)
    out = []
    for source, label, kw, refracted in CASES:
        d = _directions(ref, source, **kw)
        alt_key = f"{source}_alt_refr" if refracted else f"{source}_alt"
        keep = ref[f"{source}_alt"] > (-1.0 if refracted else -90.0)
        want = altaz_to_enu(ref[alt_key], ref[f"{source}_az"])
        sep = separation_deg(tuple(np.asarray(c)[keep] for c in np.broadcast_arrays(*d.enu)),
                             tuple(np.asarray(c)[keep] for c in want))
        eph_kw = {"delta_t": kw.get("delta_t", False)}
        dir_kw = {k: v for k, v in kw.items() if k != "delta_t"}

        def work():
            e = compute_ephemeris(tj, **eph_kw)
            source_direction(e, source, tlat, tlon, 0.0, azimuth=False, **dir_kw)

        sec = best_time(work, repeat=2) * (1e6 / n_time)
        note = f"max {np.max(sep):.3g}°, median {np.median(sep):.3g}°, n = {keep.sum()}"
        if refracted:
            note += "; apparent altitude > −1°"
        out.append(Row("ephemeris", label, "DE421 apparent, topocentric" + (" + refraction" if refracted else ""),
                       float(np.percentile(sep, 99)), "deg", "p99", sec, "10⁶ evaluations", note,
                       group=source.capitalize() + (", refracted sky" if refracted else "")))
    return out, []
