"""Photometric knobs: air mass, atmosphere, Moon models, twilight — against published values.

References
----------
* Air mass: Kasten & Young (1989), their approximation formula written from the paper in
  :mod:`geoillum.accuracy.reference_data` (not geoillum's ``kastenyoung1989`` code path,
  which is one of the rows).
* Atmosphere: the clear-sky direct beam of USNO Circular 171 (Janiczek & DeYoung 1987) as
  implemented in :mod:`geoillum.light.usno`, whose program output is checked against the
  Circular's Table A by ``tests/test_validated_models.py``.  It is a single clear sky, so a
  low visibility is *expected* to differ: the rows show how far each setting is from it.
* Moon: Allen's tabulated phase law (Astrophysical Quantities, 1973) on V(0) = −12.73 with
  Krisciunas & Schaefer's Eq. 8 magnitude → lux, at the mean distance.
* Twilight: the AMS Glossary of Meteorology's twilight illuminances (Sun −0.83°, −6°, −12°,
  −18°); lux at −3°, −6°, −12° is listed in the note of each row.
"""
from __future__ import annotations

import numpy as np

from ..light import atmosphere as atm
from ..light import moonmag, sources, usno
from .common import Row, best_time
from .reference_data import AMS_TWILIGHT_LUX, allen_moon_lux, kasten_young_1989_airmass, ALLEN_PHASE_LAW_DEG_DMAG

N_TIME = 1_000_000
MEAN_KM = 384_400.0


def _per_million(fn, n):
    return best_time(fn, repeat=3) * (1e6 / n)


def airmass_rows(*, quick: bool) -> list[Row]:
    h = np.arange(0.5, 10.0 + 1e-9, 0.05)
    ref = kasten_young_1989_airmass(h)
    n = 200_000 if quick else N_TIME
    ht = np.random.default_rng(2).uniform(0.5, 90.0, n)
    out = []
    for model in ("eq16", "kasten1966", "kastenyoung1989"):
        m = atm.airmass(h, model=model)
        rel = np.abs(m / ref - 1.0)
        at = {a: float(atm.airmass(a, model=model) / kasten_young_1989_airmass(a) - 1.0) for a in (1.0, 2.0, 5.0)}
        note = "; ".join(f"{a:g}°: {100 * v:+.2f} %" for a, v in at.items())
        out.append(Row("air mass", f"air mass {model}", "Kasten & Young 1989 formula", float(100 * rel.max()), "%",
                       "max, 0.5–10°", _per_million(lambda: atm.airmass(ht, model=model), n), "10⁶ evaluations",
                       note))
    return out


def _beam(scene_model, sky, vis, airmass_model, h):
    c = (atm.extinction_coefficient_simple(sky) if scene_model == "simple"
         else float(atm.extinction_coefficient_turbidity(atm.turbidity_from_visibility(vis))))
    e0 = sources.sun_extraterrestrial_lux(model="inverse_square", distance_au=1.0)
    return atm.transmitted(e0, extinction_coefficient=c, airmass=atm.airmass(h, model=airmass_model)), c


def atmosphere_rows(*, quick: bool) -> list[Row]:
    h = np.arange(5.0, 90.0 + 1e-9, 0.5)
    ref = usno.sun_direct_normal_lux(h)
    n = 200_000 if quick else N_TIME
    ht = np.random.default_rng(3).uniform(5.0, 90.0, n)
    cases = [("simple", "clear", None, "eq16", "simple clear (C = 0.21, Eq. 16)"),
             ("simple", "partly-cloudy", None, "eq16", "simple partly cloudy (C = 0.80)")]
    for vis in ((5.0, 20.0, 100.0) if quick else (5.0, 10.0, 20.0, 50.0, 100.0)):
        cases.append(("turbidity", "clear", vis, "kasten1966", f"turbidity, visibility {vis:g} km"))
    out = []
    for model, sky, vis, am, label in cases:
        e, c = _beam(model, sky, vis, am, h)
        rel = np.abs(e / ref - 1.0)
        sec = _per_million(lambda: _beam(model, sky, vis, am, ht), n)
        out.append(Row("atmosphere", label, "Circular 171 clear-sky direct beam", float(100 * rel.max()), "%",
                       "max, Sun 5–90°", sec, "10⁶ evaluations",
                       f"C = {c:.3f}; at 30°: {100 * (e[h == 30.0][0] / ref[h == 30.0][0] - 1):+.1f} %"))
    return out


def moon_rows(*, quick: bool) -> list[Row]:
    deg = np.array([d for d, _ in ALLEN_PHASE_LAW_DEG_DMAG], dtype=np.float64)
    ref = allen_moon_lux(deg)
    n = 200_000 if quick else N_TIME
    pt = np.random.default_rng(4).uniform(0.0, 180.0, n)
    models = {
        "undeger2009": lambda p: sources.moon_extraterrestrial_lux_undeger(np.radians(p), MEAN_KM),
        "krisciunas1991": lambda p: moonmag.moon_toa_illuminance_lux(np.radians(p), MEAN_KM, model="krisciunas1991"),
        "allen1973": lambda p: moonmag.moon_toa_illuminance_lux(np.radians(p), MEAN_KM, model="allen1973"),
        "circular171": lambda p: usno.moon_extraterrestrial_lux(p, MEAN_KM),
    }
    out = []
    for name, fn in models.items():
        e = np.asarray(fn(deg), dtype=np.float64)
        dex = np.abs(np.log10(e / ref))
        full, quarter = float(fn(np.array([0.0]))[0]), float(fn(np.array([90.0]))[0])
        note = f"full {full:.3g} lx, quarter {quarter:.3g} lx (Allen {ref[0]:.3g} / {ref[deg == 90][0]:.3g})"
        if name == "allen1973":
            note += "; interpolates this very table (0 at its nodes by construction)"
        out.append(Row("moon", f"Moon {name}", "Allen 1973 phase law (0–160°)", float(max(dex.max(), 1e-6)), "dex",
                       "max", _per_million(lambda: fn(pt), n), "10⁶ evaluations", note))
    return out


TWILIGHT_ALTITUDES_DEG = (-3.0, -6.0, -12.0)


def twilight_rows(*, quick: bool) -> list[Row]:
    alts = np.array(sorted(AMS_TWILIGHT_LUX), dtype=np.float64)
    ref = np.array([np.sqrt(lo * hi) for lo, hi in (AMS_TWILIGHT_LUX[a] for a in alts)])
    n = 200_000 if quick else N_TIME
    ht = np.random.default_rng(5).uniform(-18.0, 0.0, n)
    cases = {"off": lambda h: np.zeros_like(np.asarray(h, dtype=np.float64)),
             "on, circular171": lambda h: usno.twilight_sky_lux(h, model="janiczek1987"),
             # the Sun's part of the Supplement's table, plus the night sky it leaves out (the
             # table's own value at −18°): the table's total, which is what AMS's values are
             "on, urban2013": lambda h: usno.twilight_sky_lux(h, model="urban2013") + usno.URBAN2013_NIGHT_LUX}
    out = []
    for name, fn in cases.items():
        e = np.asarray(fn(alts), dtype=np.float64)
        rel = np.abs(e / ref - 1.0)
        at = np.asarray(fn(np.array(TWILIGHT_ALTITUDES_DEG)), dtype=np.float64)
        note = ", ".join(f"{a:g}°: {v:.3g} lx" for a, v in zip(TWILIGHT_ALTITUDES_DEG, at))
        out.append(Row("twilight", f"twilight {name}", "AMS Glossary twilight (−0.83, −6, −12, −18°)",
                       float(100 * rel.max()), "%", "max", _per_million(lambda: fn(ht), n), "10⁶ evaluations", note))
    return out
