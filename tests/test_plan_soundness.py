"""The stage plan is sound: what it skips could not have changed a cell (issue 13, deliverable 2).

Property-based (hypothesis, derandomized): 300 random tiles × 7 instants = 2 100
(tile, instant) cases — tiles of 3 to 40 cells a side, cells from 1 m (lidar) to 8 km (the
plan's coarse grid has a stride > 1 from 17 cells on, so its half-diagonal matters),
geographic (EPSG:4326; across the antimeridian; cells up to 10× wider in longitude; polar
caps with the pole row on a cell centre or on the edge), UTM (in and beside the zone,
zones 1/60 across the antimeridian) and polar stereographic (EPSG:3031/3413, the pole inside
the tile or on a cell centre), instants 1950–2050 a few minutes apart as a run's steps are.
Most tiles are placed where decisions are made: on the horizon of the Sun or the Moon, at a
pole when the source is near it, or below sea level with lidar cells at moonrise (the only
place where the margin, not the half-diagonal, is what keeps the plan sound: with parallax a
cell at −430 m sees the Moon up to 6e-5° higher than the grid's 0 m); and most of those at
the instant — or, for a polar cap, with the cap's size — where the plan's decision flips,
found by bisection on the plan itself, so a weaker plan is met at its own boundary.

The plan is built the way a run builds it (:func:`geoillum.pipeline.job.coarse_grid` on
:func:`geoillum.terrain.cell_geometry`, then :func:`geoillum.pipeline.plan.make_plan`), and checked
against a brute-force evaluation of the source's apparent altitude at **every** cell
(:func:`geoillum.astro.ephemeris.source_direction`, float64, the cell's elevation, the scene's
parallax and refraction) and against the raster engine itself
(:func:`geoillum.pipeline.engine.light_timestep` with a plan that keeps what was skipped):

* a source skipped as below the horizon is at or below it at every cell, and forcing it
  in adds exactly 0 lx to every cell;
* a sky term skipped as exactly 0 is exactly 0 on every cell; starlight skipped as
  negligible leaves every cell's float32 ``total.lux`` bit-identical (it is added last and
  is below half an ulp of every cell's total); a sky term skipped as negligible changes
  ``total.lux`` by at most 2 float32 ulps (it is summed into the sky before that is rounded
  to float32, and the stars are added after it);
* a source the plan keeps is up at some cell, or within the plan's margin
  (``DIRECTION_MARGIN_DEG`` + the half-diagonal, times the Moon's parallax factor) of it;
* every cell lies within the coarse grid's stated half-diagonal of a coarse node (what the
  bound rests on; half the diagonal is not enough on a polar cap, whose rows bulge);
* the margin's cost — how often a kept source is up at no cell — is reported and bounded.

Planted bugs this file catches (checked by hand, each reverted): ``DIRECTION_MARGIN_DEG = 0``
(a depression at moonrise), the half-diagonal dropped from ``tile_altitude_bounds`` (a polar
cap), ``coarse_grid`` without its lat/lon bound (a polar cap), a skip at ``hi <= 0.1``, the
exactly-0 sky test loosened to ``< 1e-6``, the day-sky floor doubled (starlight then moves
totals by an ulp), a 20× margin (the cost bound), the ``floor·2⁻²⁴`` negligibility rule
(:func:`test_a_term_below_half_an_ulp_of_the_floor_changes_no_float32_total`).
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geoillum.pipeline import plan as plan_mod
from geoillum.accuracy.harness import make_dem
from geoillum.pipeline.engine import Stages, light_timestep
from geoillum.astro.ephemeris import compute_ephemeris, source_direction
from geoillum.pipeline.job import coarse_grid, prepare_terrain
from geoillum.pipeline.plan import DIRECTION_MARGIN_DEG, make_plan
from geoillum.config.scene import resolve_scene
from geoillum.terrain import cell_geometry
from geoillum.astro.timescale import julian_date
from geoillum.pipeline import compile_scene


def _day_floor(scene, e, clat, clon, half):
    """The Sky stage's floor of the Sun's sky light on every cell, with ``sun.sky`` planned."""
    p = compile_scene(scene)
    ctx = plan_mod.PlanContext(p, e, clat, clon, half, diffuse=["sun.sky"])
    return p.stage("sky").floor_lux(ctx)


def _night_floor(scene):
    """The stars stage's floor (the light it gives every cell whatever its slope), 0 without one."""
    st = compile_scene(scene).stage("stars")
    return st.floor_lux(None) if st is not None else 0.0


def _stars_bound(scene):
    p = compile_scene(scene)
    return p.stage("stars").bound_lux(p.atmosphere)


JD_1950 = float(julian_date(1950, 1, 1))
JD_2050 = float(julian_date(2050, 12, 31))
EXAMPLES = 300  #: tiles per CI run
INSTANTS = 7  #: instants per tile: 2 100 (tile, instant) cases, 4 200 Sun/Moon decisions
MAX_CELLS = 40
#: the margin's cost: of the sources the plan keeps on tiles placed anywhere at random
#: instants (as a run meets them), at most this fraction is up at no cell ...
MAX_WASTED_FRACTION = 0.01
#: ... and of all, with the tiles placed on a horizon, a pole or the plan's decision boundary
MAX_WASTED_FRACTION_BOUNDARY = 0.35
#: a sky term skipped as negligible is < half an ulp of every total, but it enters the float64
#: sky sum that is rounded once to float32 (any change can flip that rounding: 1 ulp of the
#: sky) and the stars are added after it (a tie then rounds to even: one more ulp)
SKY_NEGLIGIBLE_ULPS = 2
#: a skipped source within this of the horizon somewhere is also put back into the engine [deg]
NEAR_HORIZON_DEG = 2.0
PARALLAX_RADIUS_KM = 6399.594  #: WGS84 polar radius of curvature a/√(1−e²): most ground per radian [km]
REFRACTION_MAX_SLOPE = 4.0 / 3.0  #: d(apparent)/d(true) ≤ 1 + R(−1°)/2° ≈ 1.33 in the taper [-]

SETTINGS = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                    suppress_health_check=list(HealthCheck))

# ------------------------------------------------------------------------------ tiles
KINDS = ("geographic", "geographic", "utm", "polar_stereographic")
PLACES = ("anywhere", "horizon", "horizon", "pole", "pole", "antimeridian", "depression")


@functools.lru_cache(maxsize=None)
def _to_crs(crs):
    import pyproj

    return pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True)


def _destination(lat_deg, lon_deg, distance_deg, bearing_deg):
    """The point ``distance_deg`` of arc from (lat, lon) along ``bearing_deg`` (sphere) [deg]."""
    p, l0 = math.radians(lat_deg), math.radians(lon_deg)
    d, b = math.radians(distance_deg), math.radians(bearing_deg)
    lat = math.asin(max(-1.0, min(1.0, math.sin(p) * math.cos(d) + math.cos(p) * math.sin(d) * math.cos(b))))
    lon = l0 + math.atan2(math.sin(b) * math.sin(d) * math.cos(p), math.cos(d) - math.sin(p) * math.sin(lat))
    return math.degrees(lat), (math.degrees(lon) + 180.0) % 360.0 - 180.0


def _vertical(lat_deg, lon_deg):
    """Unit vectors of the local verticals (geodetic latitude) at places, (n, 3) [-]:
    the angle between two is what a source's altitude can differ by between them."""
    p, l = np.radians(lat_deg), np.radians(lon_deg)
    return np.stack([np.cos(p) * np.cos(l), np.cos(p) * np.sin(l), np.sin(p)], axis=-1)


def _sub_point(eph, source):
    """Where the source is at the zenith (geocentric direction; geodetic latitude) [deg]."""
    ra, dec = (eph.sun_ra_rad, eph.sun_dec_rad) if source == "sun" else (eph.moon_ra_rad, eph.moon_dec_rad)
    lon = math.degrees(float(ra) - float(eph.gmst_rad))
    return math.degrees(float(dec)), (lon + 180.0) % 360.0 - 180.0


@dataclasses.dataclass
class Case:
    dem: object
    jd: np.ndarray
    scene: object
    label: str
    geom: object = None
    placed: bool = False  #: put on a horizon, a pole or a decision boundary on purpose


def _elevation(rng, ny, nx, cell_m):
    """A rough surface: slopes up to ~50°, heights from the Dead Sea's −430 m to 8.8 km."""
    base = rng.uniform(-430.0, 0.0) if rng.random() < 0.3 else rng.uniform(0.0, 6000.0)
    rough = rng.uniform(0.0, 1.2) * min(cell_m, 2000.0)
    z = base + np.cumsum(rng.normal(0.0, rough, (ny, nx)), axis=int(rng.integers(0, 2)))
    if rng.random() < 0.2:  # a cliff (~89°): Eq. 14's zenith starlight barely reaches its face
        z[:, nx // 2:] += 60.0 * cell_m
    return np.clip(z, -430.0, 8800.0)


def cases():
    """What a case is made of: hypothesis draws the categories and a seed; :func:`build_case`
    draws the numbers from that seed (independent draws: more distinct tiles per run) and
    does the work once per example (hypothesis may draw a strategy more often than it runs a test)."""
    return st.tuples(st.sampled_from(KINDS), st.sampled_from(PLACES),
                     st.sampled_from(("sun", "moon")),  # the source a horizon or pole tile is placed for
                     st.sampled_from((True, True, False)),  # at the instant where the plan's decision flips
                     st.sampled_from(("undeger2009", "planning")), st.integers(0, 2**32 - 1))


def build_case(kind, place, src, boundary, preset, seed, overrides=None) -> Case:
    """A tile, a scene and INSTANTS instants (``overrides``: scene options set after the draws)."""
    rng = np.random.default_rng(seed)
    targeted = ""  # how the case was put on a decision boundary, if it was
    if place == "depression":  # lidar cells below sea level at moonrise: what only the margin covers
        src, boundary = "moon", True
    options = {
        "refraction": str(rng.choice(("none", "bennett", "saemundsson"))),
        "moon.parallax": bool(rng.integers(0, 2)) or place == "depression",
        "twilight.enabled": bool(rng.random() < 0.7),
        "twilight.model": str(rng.choice(("circular171", "urban2013"))),
        "stars.model": str(rng.choice(("undeger2009", "airglow"))),
        "sun.model": str(rng.choice(("undeger2009", "circular171"))),
        "moon.model": str(rng.choice(("undeger2009", "krisciunas1991", "circular171"))),
        "atmosphere.model": str(rng.choice(("simple", "turbidity"))),
        "delta_t": bool(rng.integers(0, 2)),
        "directions": "per_cell", "skip_negligible": True,
        "terrain.shadows": False, "terrain.sky_view": False,
        "stars.enabled": bool(rng.random() > 0.15),  # without stars nothing floors the night
    }
    options.update(overrides or {})
    scene = resolve_scene(preset, options)
    jd0 = rng.uniform(JD_1950, JD_2050)
    step_min = rng.uniform(0.5, 30.0)
    jd = jd0 + np.arange(INSTANTS) * step_min / 1440.0
    ny, nx = (int(n) for n in rng.integers(3, MAX_CELLS + 1, 2))
    cell_m = 10.0 ** rng.uniform(0.0, math.log10(8000.0))  # 1 m (lidar) to 8 km
    u, v = rng.uniform(-1.0, 1.0), rng.uniform(-180.0, 180.0)
    lat, lon = math.degrees(math.asin(u)), v
    if place == "depression":
        cell_m = 10.0 ** rng.uniform(0.0, 1.0)
    if place in ("horizon", "depression"):
        slat, slon = _sub_point(compute_ephemeris(np.array([jd0])).at(0), src)
        lat, lon = _destination(slat, slon, 90.0 + rng.uniform(-2.5, 2.5), v)
    elif place == "pole":
        # an instant when the source is near the horizon at a pole: |declination| small
        scan = jd0 + (np.arange(0.0, 400.0, 1.0) if src == "sun" else np.arange(0.0, 30.0, 1.0 / 12.0))
        e = compute_ephemeris(scan)
        dec = np.degrees(e.sun_dec_rad if src == "sun" else e.moon_dec_rad)
        i = int(np.argmin(np.abs(np.abs(dec) - rng.uniform(0.0, 6.0))))
        jd = scan[i] + np.arange(INSTANTS) * step_min / 1440.0
        dark = rng.random() < 0.75  # the pole where the source is down
        lat = math.copysign(90.0, -dec[i] if dark else dec[i])
        cap_deg = max(abs(float(dec[i])) + rng.uniform(-1.5, 1.5), 0.02)  # colatitude the tile reaches
    elif place == "antimeridian":
        lon = 180.0 + rng.uniform(-0.5, 0.5) * nx * cell_m / 111e3 / max(math.cos(math.radians(lat)), 0.05)
        lon = (lon + 180.0) % 360.0 - 180.0
    if kind == "utm" and (abs(lat) > 80.0 or place == "pole"):
        kind = "polar_stereographic"
    if kind == "polar_stereographic" and abs(lat) < 50.0:
        lat = math.copysign(50.0 + 40.0 * abs(u), u if u else 1.0)
    z = _elevation(rng, ny, nx, cell_m) if place != "depression" else rng.uniform(-430.0, -100.0, (ny, nx))
    if kind == "geographic":
        dy = cell_m / 111e3
        dx = min(dy * float(rng.choice((1.0, 1.0, 2.0, 3.0, 10.0))) / max(math.cos(math.radians(lat)), 1e-3),
                 360.0 / nx)
        north = lat + ny * dy / 2
        on_centre = rng.random() < 0.5  # a pole row on a cell centre, or on the tile's edge
        if place == "pole":  # a polar cap (a miniature of a cap DEM: the plan sees its coarse grid)
            nx = max(nx, 17)  # coarse columns more than one cell apart: rows bulge between them
            z = _elevation(rng, ny, nx, cell_m)
            dx = 360.0 / nx * float(rng.choice((1.0, 1.0, 1.0, 0.5, 0.25)))
            flip = _cap_boundary(scene, src, float(jd[0]), lat, lon - nx * dx / 2, ny, nx, dx, on_centre) \
                if boundary else None
            if flip is not None:  # the cap's size where the plan's decision flips, at this instant
                cap_deg, targeted = flip, f", the cap's size at the plan's {src} boundary"
                jd = jd[0] + (np.arange(INSTANTS) - INSTANTS // 2) * 10.0 ** rng.uniform(-9.5, -5.0)
            dy = cap_deg / ny
        if place == "pole" or abs(lat) + ny * dy / 2 > 90.0:
            north = _cap_north(lat, ny, dy, on_centre)
        dem = make_dem(z, west_deg=lon - nx * dx / 2, north_deg=north, dx_deg=dx, dy_deg=dy, source="soundness")
    else:
        if kind == "utm":
            zone = int((lon + 180.0) // 6.0) % 60 + 1
            zone = (zone - 1 + int(rng.choice((0, 0, 1, -1)))) % 60 + 1  # in or beside the zone
            crs = f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"
        else:
            crs = "EPSG:3413" if lat > 0 else "EPSG:3031"
        x, y = _to_crs(crs).transform(lon, lat)
        if place == "pole":
            cell_m = 2.0 * cap_deg * 111e3 / max(nx, ny)
            x, y = rng.uniform(-0.5, 0.5) * nx * cell_m, rng.uniform(-0.5, 0.5) * ny * cell_m
            if rng.random() < 0.5:  # the pole exactly on a cell centre
                x, y = cell_m * (nx / 2 - nx // 2 - 0.5), cell_m * (ny // 2 + 0.5 - ny / 2)
        dem = make_dem(z, west_deg=x - nx * cell_m / 2, north_deg=y + ny * cell_m / 2,
                       dx_deg=cell_m, dy_deg=cell_m, crs=crs, source="soundness")
    geom = cell_geometry(dem)
    a, e = dem.attrs["transform"][0], dem.attrs["transform"][4]
    cells = f"cells {abs(e):.4g}° x {a:.4g}°" if kind == "geographic" else f"cells {a:.4g} m"
    where = f"{kind} {place} ({src}) {ny}x{nx} {cells} at ({lat:.3f}, {lon:.3f})"
    if place in ("horizon", "pole", "depression") and boundary and not (place == "pole" and kind == "geographic"):
        # the hardest instants: where the plan's decision for the source flips
        span = 4.0 if place == "pole" and src == "sun" else 0.5
        t_star = _decision_boundary(scene, src, geom, float(jd[0]), span)
        if t_star is not None:
            eps = 10.0 ** rng.uniform(-9.5, -4.0)  # [d]
            jd = t_star + (np.arange(INSTANTS) - INSTANTS // 2) * eps
            targeted = f", at the plan's {src} boundary {t_star!r} ± k·{eps:.1e} d"
    label = f"{where}{targeted}, jd {jd.tolist()}, {preset} {options}"
    return Case(dem=dem, jd=jd, scene=scene, label=label, geom=geom,
                placed=bool(targeted) or place in ("horizon", "pole", "depression"))


def _cap_north(lat, ny, dy, on_centre):
    """North edge of a geographic tile whose first (or last) row is at the pole [deg]."""
    edge = 90.0 + (dy / 2 if on_centre else 0.0)
    return edge if lat > 0 else -edge + ny * dy


def _cap_boundary(scene, source, jd, lat, west, ny, nx, dx, on_centre):
    """The colatitude a polar cap must reach for the plan's decision on ``source`` to flip at
    ``jd`` (bisection on the cap's size: the tile's highest altitude grows with it), or None."""
    import xarray as xr

    eph = compute_ephemeris(np.asarray(jd, dtype=np.float64), delta_t=scene["delta_t"])

    def top(cap):
        dy = cap / ny
        north = _cap_north(lat, ny, dy, on_centre)
        rows = np.clip(north - dy * (np.arange(ny) + 0.5), -90.0, 90.0)
        cols = (west + dx * (np.arange(nx) + 0.5) + 180.0) % 360.0 - 180.0
        geom = xr.Dataset({"lat_deg": (("y", "x"), np.broadcast_to(rows[:, None], (ny, nx))),
                           "lon_deg": (("y", "x"), np.broadcast_to(cols[None, :], (ny, nx)))},
                          attrs={"geographic": 1})  # what coarse_grid reads of cell_geometry's output
        clat, clon, half = coarse_grid(geom, ny, nx)
        return plan_mod.tile_altitude_bounds(eph, source, clat, clon, half, scene)[0]

    a, b = 0.02, 8.0
    if (top(a) > 0.0) == (top(b) > 0.0):
        return None
    for _ in range(40):
        m = 0.5 * (a + b)
        if top(m) > 0.0:
            b = m
        else:
            a = m
    return a  # the largest cap the plan still calls dark


def _decision_boundary(scene, source, geom, jd0, span_days):
    """An instant near ``jd0`` where the plan's tile maximum of ``source`` crosses 0°, or None."""
    ny, nx = geom["lat_deg"].shape
    clat, clon, half = coarse_grid(geom, ny, nx)

    def top(t):
        e = compute_ephemeris(np.asarray(t, dtype=np.float64), delta_t=scene["delta_t"])
        return plan_mod.tile_altitude_bounds(e, source, clat, clon, half, scene)[0]

    scan = jd0 + np.linspace(-span_days, span_days, 17)
    eph = compute_ephemeris(scan, delta_t=scene["delta_t"])
    f = np.array([plan_mod.tile_altitude_bounds(eph.at(i), source, clat, clon, half, scene)[0]
                  for i in range(scan.size)])
    flips = np.flatnonzero((f[1:] > 0.0) != (f[:-1] > 0.0))
    if flips.size == 0:
        return None
    i = int(flips[np.argmin(np.abs(scan[flips] - jd0))])
    a, b, fa, fb = float(scan[i]), float(scan[i + 1]), float(f[i]), float(f[i + 1])
    m = 0.5 * (a + b)
    for _ in range(30):  # regula falsi (Illinois): the bound is smooth in time
        m = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        m = min(max(m, a), b)
        fm = top(m)
        if abs(fm) < 1e-9 or b - a < 1e-10:  # [deg], [d]: far below the instants' spacing
            break
        if (fm > 0.0) == (fa > 0.0):
            a, fa, fb = m, fm, fb / 2.0
        else:
            b, fb, fa = m, fm, fa / 2.0
    return m


# ------------------------------------------------------------------------------ the property
STATS = {"cases": 0, "kept": 0, "kept_unseen": 0, "kept_random": 0, "kept_unseen_random": 0, "skipped_below": 0,
         "closest_deg": math.inf, "negligible": 0, "exactly_zero": 0, "ulps": 0}


def _forced(tp, *, source=None, diffuse=None):
    """The timestep plan with a skipped stage put back."""
    skipped = tuple((n, r) for n, r in tp.skipped if n not in (source, diffuse))
    return dataclasses.replace(tp, sources=tp.sources + ((source,) if source else ()),
                               diffuse=tp.diffuse + ((diffuse,) if diffuse else ()), skipped=skipped)


def _margin_deg(eph, source, scene, half_deg, top_elevation_m):
    """How far below the horizon a source the plan keeps may be at every cell [deg].

    The plan's margin (:data:`DIRECTION_MARGIN_DEG` + the half-diagonal, stretched for the
    Moon's parallax by 1 + R/(d − R)); refraction stretches an altitude interval by at most
    4/3 (the slope of its taper between −3° and −1°); the plan evaluates its coarse grid at
    0 m, and with parallax a cell h metres up sees the Moon up to h/(d − R) rad lower.
    """
    margin, extra = half_deg + DIRECTION_MARGIN_DEG, 0.0
    if source == "moon" and scene["moon.parallax"]:
        d = float(eph.moon_distance_km) - PARALLAX_RADIUS_KM
        margin = (1.0 + PARALLAX_RADIUS_KM / d) * half_deg + DIRECTION_MARGIN_DEG
        extra = math.degrees(max(top_elevation_m, 0.0) / 1000.0 / d)
    return margin * (REFRACTION_MAX_SLOPE if scene["refraction"] != "none" else 1.0) + extra


def _planned(case: Case):
    """The plan of a case, built as a run builds it: (geometry, cell lat/lon, ephemeris, the
    coarse grid's lat/lon and half-diagonal, the plan)."""
    dem, scene = case.dem, case.scene
    geom = case.geom if case.geom is not None else cell_geometry(dem)
    ny, nx = dem.shape
    lat2 = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon2 = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    eph = compute_ephemeris(case.jd, delta_t=scene["delta_t"])
    clat, clon, half = coarse_grid(geom, ny, nx)
    plan = make_plan(scene, eph, coarse_lat=clat, coarse_lon=clon, half_diag_deg=half,
                     centre_lat=float(lat2[ny // 2, nx // 2]), centre_lon=float(lon2[ny // 2, nx // 2]))
    return geom, lat2, lon2, eph, clat, clon, half, plan


def check_case(case: Case, stats=STATS):
    dem, scene = case.dem, case.scene
    ny, nx = dem.shape
    geom, lat2, lon2, eph, clat, clon, half, plan = _planned(case)
    # the coarse grid's contract: every cell lies within its half-diagonal of a coarse node
    cells, nodes = _vertical(lat2.ravel(), lon2.ravel()), _vertical(clat.ravel(), clon.ravel())
    chord = np.sqrt(np.min(np.sum((cells[:, None, :] - nodes[None, :, :]) ** 2, axis=2), axis=1))
    nearest = np.degrees(2.0 * np.arcsin(np.minimum(chord / 2.0, 1.0)))
    far = int(np.argmax(nearest))
    assert nearest[far] <= half * (1.0 + 1e-12) + 1e-12, (
        f"cell {np.unravel_index(far, (ny, nx))} at ({lat2.flat[far]:.4f}, {lon2.flat[far]:.4f}) is "
        f"{nearest[far]:.6f}° from every coarse node, beyond the coarse grid's half-diagonal {half:.6f}°: "
        f"{case.label}")
    terrain = prepare_terrain(dem, scene, Stages(), geometry=geom)
    elev = np.asarray(dem.values, dtype=np.float64)
    for tp in plan.timesteps:
        e = eph.at(tp.index)
        skipped = dict(tp.skipped)
        where = f"{case.label}, timestep {tp.index} ({tp.time_utc}), plan {tp.describe()}"
        base_out = {}

        def baseline(key="total.lux"):
            if not base_out:
                base_out.update(light_timestep(terrain, scene, e, tp, Stages())[0])
            return base_out.get(key, 0.0)

        stats["cases"] += 1
        below = []
        for s in ("sun", "moon"):
            if not scene[f"{s}.enabled"]:
                continue
            alt = source_direction(e, s, lat2, lon2, elev, parallax=scene["moon.parallax"] and s == "moon",
                                   refraction=scene["refraction"]).altitude_deg
            top = float(np.max(alt))
            if s in tp.sources:
                stats["kept"] += 1
                stats["kept_unseen"] += top <= 0.0
                if not case.placed:  # tiles anywhere at random instants, as a run meets them
                    stats["kept_random"] += 1
                    stats["kept_unseen_random"] += top <= 0.0
                margin = _margin_deg(e, s, scene, half, float(np.max(elev)))
                assert top > -margin, f"{s} kept though {-top:.4f}° below the horizon everywhere " \
                                      f"(margin {margin:.4f}°): {where}"
            else:
                assert skipped[s].startswith("below the horizon"), where
                stats["skipped_below"] += 1
                stats["closest_deg"] = min(stats["closest_deg"], -top)
                assert top <= 0.0, f"{s} skipped as below the horizon but up by {top:.6f}° at a cell " \
                                   f"{np.unravel_index(np.argmax(alt), alt.shape)}: {where}"
                if top > -NEAR_HORIZON_DEG:
                    below.append(s)
        if below:  # put the skipped sources back (near the horizon): they add exactly nothing
            forced = dataclasses.replace(tp, sources=tp.sources + tuple(below),
                                         skipped=tuple((n, r) for n, r in tp.skipped if n not in below))
            out = light_timestep(terrain, scene, e, forced, Stages())[0]
            for s in below:
                assert np.all(out[f"{s}.lux"] == 0.0), f"{s} skipped but lights a cell: {where}"
            assert np.array_equal(out["total.lux"], baseline()), where
        for k in ("sun.sky", "moon.sky"):
            if k not in skipped or "disabled" in skipped[k]:
                continue
            out = light_timestep(terrain, scene, e, _forced(tp, diffuse=k), Stages())[0]
            if "exactly 0" in skipped[k]:
                stats["exactly_zero"] += 1
                sky = out["sky.lux"] - baseline("sky.lux")
                assert np.all(sky == 0.0), f"{k} skipped as exactly 0 but is {float(sky.max())!r} lx: {where}"
                assert np.array_equal(out["total.lux"], baseline()), where
            else:
                assert "negligible" in skipped[k], where
                stats["negligible"] += 1
                base = baseline()
                step = np.abs(out["total.lux"].astype(np.float64) - base) / np.spacing(base)
                assert np.all(step <= SKY_NEGLIGIBLE_ULPS), f"{k} skipped as negligible changes total.lux by " \
                                                            f"{float(np.max(step)):.1f} ulp: {where}"
                stats["ulps"] += int(np.any(step > 0))
        if "stars" in skipped and "negligible" in skipped["stars"]:
            stats["negligible"] += 1
            out = light_timestep(terrain, scene, e, _forced(tp, source="stars"), Stages())[0]
            base = baseline()
            changed = out["total.lux"] != base
            assert not changed.any(), (
                f"stars skipped as negligible change total.lux at {int(changed.sum())} cells, by up to "
                f"{float(np.max(np.abs(out['total.lux'] - base) / np.spacing(base))):.1f} ulp: {where}")


@SETTINGS
@given(spec=cases())
def test_plan_is_sound(spec):
    check_case(build_case(*spec))


def test_margin_cost_is_reported_and_bounded(capsys):
    """How often the plan keeps a source that no cell sees: the price of the rigorous margin."""
    if STATS["cases"] < EXAMPLES * INSTANTS:  # run alone: run the property first
        test_plan_is_sound()
    s = STATS
    wasted = s["kept_unseen"] / max(s["kept"], 1)
    wasted_random = s["kept_unseen_random"] / max(s["kept_random"], 1)
    with capsys.disabled():
        print(f"\nplan soundness: {s['cases']} (tile, instant) cases; Sun/Moon kept {s['kept']} times, "
              f"{s['kept_unseen']} of them up at no cell ({100 * wasted:.1f} %; on tiles anywhere at random "
              f"instants {s['kept_unseen_random']} of {s['kept_random']}, {100 * wasted_random:.2f} %: "
              f"the margin's cost); "
              f"skipped below the horizon {s['skipped_below']} times, the closest with its highest cell "
              f"{s['closest_deg']:.2e}° below; negligible terms {s['negligible']} "
              f"({s['ulps']} moved a total by ≤ {SKY_NEGLIGIBLE_ULPS} ulp); exactly-0 sky terms {s['exactly_zero']}")
    assert s["cases"] >= 2000
    assert s["skipped_below"] > 200 and s["kept"] > 200 and s["negligible"] > 20
    assert wasted <= MAX_WASTED_FRACTION_BOUNDARY and wasted_random <= MAX_WASTED_FRACTION


@settings(max_examples=300, derandomize=True, database=None, deadline=None)
@given(log_floor=st.floats(-30.0, 6.0), seed=st.integers(0, 2**32 - 1))
def test_a_term_below_half_an_ulp_of_the_floor_changes_no_float32_total(log_floor, seed):
    """plan.half_ulp32: any term below it, added to any float32 total at or above the floor, is
    absorbed (round to nearest even).  The former rule, floor·2⁻²⁴, is up to one ulp."""
    floor = 10.0 ** log_floor
    rng = np.random.default_rng(seed)
    totals = (floor * rng.uniform(1.0, 4.0, 2000)).astype(np.float32)
    totals = np.where(totals < floor, np.nextafter(totals, np.float32(np.inf)), totals)
    totals[:3] = np.nextafter(np.float32(floor), np.float32(np.inf)), np.float32(2 * floor), np.float32(3.999 * floor)
    limit = plan_mod.half_ulp32(floor)
    terms = (limit * rng.uniform(0.0, 1.0, totals.size)).astype(np.float32)
    terms[:3] = np.nextafter(np.float32(limit), np.float32(0))  # the largest float32 below the limit
    assert np.all(terms < limit)
    assert np.array_equal(totals + terms, totals)  # float32 + float32 in float32
    assert limit >= 0.25 * floor * 2.0 ** -24  # and no needlessly small bound (within the binade: ≥ ¼)


#: floors [lux] across float32's range: normal binades (their start, middle and top), floors
#: whose limit is a float32 subnormal (2⁻¹²⁴ to 2⁻¹⁰²: -110, -103) and subnormal floors
FLOORS_LUX = [2.0 ** k * m for k in (-125, -110, -103, -60, -24, -1, 0, 1, 20) for m in (1.0, 1.5, 1.999)] + \
             [1e-40, 1e-44, 2.0 ** -149, 3.0 * 2.0 ** -149, 2.0 ** -127]


@pytest.mark.parametrize("floor", FLOORS_LUX)
def test_half_ulp32_is_the_largest_safe_bound_in_float64_and_in_float32(floor):
    """The term just below the limit (float64 ``nextafter``) leaves every float32 total at or
    above the floor unchanged, whether it is added in float64 and rounded or rounded first and
    added in float32; and the limit is no smaller than it must be: at least half the float32
    spacing at the floor less 2⁻²³ of it, or, where that is below float32's normal range, the
    largest subnormal under half the spacing (found by this test: a limit of 2⁻¹⁴⁹·(1 − 2⁻²⁴)
    rounds to the tie 2⁻¹⁴⁹ in float32).
    A limit raised by 2⁻²⁴ of itself lets a float32-rounded term tie with half an ulp, and ties
    round odd totals up; the totals here include odd ones in the floor's own binade."""
    limit = plan_mod.half_ulp32(floor)
    f32 = np.float32(floor)
    f32 = f32 if float(f32) >= floor else np.nextafter(f32, np.float32(np.inf))  # the least float32 >= floor
    totals = [f32]
    for _ in range(5):  # the next floats up: odd and even mantissas
        totals.append(np.nextafter(totals[-1], np.float32(np.inf)))
    totals += [np.float32(2.0 * float(f32)), np.float32(3.0 * float(f32))]
    totals = np.array([t for t in totals if np.isfinite(t)], dtype=np.float32)
    t64 = np.nextafter(limit, 0.0)
    assert np.array_equal((totals.astype(np.float64) + t64).astype(np.float32), totals), (floor, limit)
    assert np.array_equal(totals + np.float32(t64), totals), (floor, limit)
    half_spacing = 0.5 * float(np.spacing(np.float32(2.0 ** (np.frexp(floor)[1] - 1)))) if floor >= 2.0 ** -126 \
        else 2.0 ** -150
    assert limit < half_spacing
    if half_spacing * (1.0 - 2.0 ** -24) >= 2.0 ** -126:  # float32 holds the bound: within 2⁻²³ of half a spacing
        assert limit >= half_spacing * (1.0 - 2.0 ** -23), (floor, limit, half_spacing)
    else:  # the largest float32 subnormal below half a spacing (0 when that is 2⁻¹⁴⁹ or less)
        assert limit == max(half_spacing - 2.0 ** -149, 0.0), (floor, limit, half_spacing)


def test_half_ulp32_of_no_floor_is_zero():
    for floor in (0.0, -1.0, float("nan")):
        assert plan_mod.half_ulp32(floor) == 0.0


def test_no_day_sky_floor_while_the_sun_is_on_the_horizon_somewhere(monkeypatch):
    """The Sky stage's day floor: a floor only while the Sun is up over the whole tile; with its lowest
    altitude at exactly 0° (on the horizon at some cell) there is none, just above there is one."""
    scene = resolve_scene("planning", {"terrain.sky_view": False})
    seen = []

    def bounds(lowest):
        def f(*a, **k):
            seen.append(lowest)
            return 30.0, lowest
        return f

    monkeypatch.setattr(plan_mod, "tile_altitude_bounds", bounds(0.0))
    assert _day_floor(scene, None, None, None, 0.0) == 0.0
    monkeypatch.setattr(plan_mod, "tile_altitude_bounds", bounds(1e-6))
    assert _day_floor(scene, None, None, None, 0.0) > 0.0
    assert seen == [0.0, 1e-6]


@settings(max_examples=80, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
@given(spec=cases(), sky_view=st.sampled_from((True, False, False)))
def test_the_day_sky_floor_holds_in_every_cell_and_is_used_when_the_sun_is_up(spec, sky_view):
    """What makes starlight negligible in daylight: the plan's floor of the Sun's sky light.

    It must be a lower bound of the sky light every cell gets (``sky.lux`` from the engine,
    any slope; with the sky-view factor a canyon sees little sky, so then there is no floor),
    and, once the Sun is up at every cell by more than twice the plan's margin, it must be
    positive without the sky-view factor (else daylight never lets the plan drop a term).
    """
    case = build_case(*spec, overrides={"twilight.enabled": True, "terrain.sky_view": sky_view,
                                        "terrain.shadows": False})
    dem, scene = case.dem, case.scene
    ny, nx = dem.shape
    geom, lat2, lon2, eph, clat, clon, half, plan = _planned(case)
    terrain = prepare_terrain(dem, scene, Stages(), geometry=geom)
    elev = np.asarray(dem.values, dtype=np.float64)
    for tp in plan.timesteps:
        e = eph.at(tp.index)
        floor = _day_floor(scene, e, clat, clon, half)
        where = f"{case.label}, sky view {sky_view}, timestep {tp.index} ({tp.time_utc}), floor {floor!r} lx"
        forced = _forced(tp, diffuse="sun.sky") if "sun.sky" not in tp.diffuse else tp
        forced = dataclasses.replace(forced, diffuse=tuple(k for k in forced.diffuse if k != "moon.sky"))
        sky = light_timestep(terrain, scene, e, forced, Stages())[0]["sky.lux"]
        low = float(np.nanmin(sky))
        assert floor <= low * (1.0 + 2.0 ** -20), f"the floor exceeds a cell's sun sky light {low!r} lx: {where}"
        alt = source_direction(e, "sun", lat2, lon2, elev, parallax=False, refraction=scene["refraction"]).altitude_deg
        if not sky_view and float(np.min(alt)) > 2.0 * _margin_deg(e, "sun", scene, half, 0.0):
            assert floor > 0.0, f"the Sun is up by >= {float(np.min(alt)):.3f} deg everywhere but no floor: {where}"


@pytest.mark.parametrize("stars_model", ["undeger2009", "airglow"])
@pytest.mark.parametrize("sky_view", [False, True], ids=["no_sky_view", "sky_view"])
def test_the_night_floor_holds_on_a_cliff_and_is_used_for_the_airglow(stars_model, sky_view):
    """What lets the plan drop a faint sky term at night: the starlight every cell gets.

    Eq. 14's starlight comes from the zenith (a cell gets it times cos of its slope), so a
    cliff gets almost none and there is no floor; the airglow background is diffuse, and
    without the sky-view factor every plane gets at least half of it.  Checked on a tile with
    an 89° cliff against the engine's own ``stars.lux`` in every cell, at midnight in winter.
    """
    z = np.zeros((12, 12))
    z[:, 6:] = 600.0  # a 600 m step between 10 m cells: a slope of 89°
    dem = make_dem(z, west_deg=440_000.0, north_deg=5_100_000.0, dx_deg=10.0, dy_deg=10.0,
                   crs="EPSG:32632", source="cliff")
    scene = resolve_scene("planning", {"stars.model": stars_model, "terrain.sky_view": sky_view,
                                       "terrain.shadows": False, "twilight.enabled": True})
    case = Case(dem=dem, jd=np.array([float(julian_date(2026, 12, 24, 0, 0))]), scene=scene,
                label="cliff", geom=None, placed=False)
    geom, *_, eph, clat, clon, half, plan = _planned(case)
    tp = plan.timesteps[0]
    assert "stars" in tp.sources, tp.describe()
    terrain = prepare_terrain(dem, scene, Stages(), geometry=geom)
    stars = light_timestep(terrain, scene, eph.at(0), tp, Stages())[0]["stars.lux"]
    # the cliff is in the tile: it gets far less than the flat ground (diffuse light: about half)
    assert float(np.nanmax(stars)) > 1.5 * float(np.nanmin(stars)) > 0.0
    floor = _night_floor(scene)
    assert floor <= float(np.nanmin(stars)), f"night floor {floor!r} lx above a cell's {float(np.nanmin(stars))!r} lx"
    if stars_model == "airglow" and not sky_view:
        assert floor > 0.0  # else a faint twilight term is never dropped at night
