"""The stage plan's decisions, each stated and checked on its own in well under a second.

:mod:`tests.test_plan_soundness` proves the plan sound on 2 100 random (tile, instant) cases;
this file states what each decision of :func:`geoillum.pipeline.plan.make_plan` is, on fixed cases:

* the terrain stages a scene needs (horizons only for sector shadows or the sky view);
* a disabled source is skipped as disabled and has no channel; a source up over the tile is
  computed and has its shadow when the scene has shadows; one down everywhere is skipped with
  its tile maximum in the reason;
* the tile's altitude bounds hold for every place within the half-diagonal of a node, and are
  no looser than the stated margin (Sun; the topocentric Moon with its parallax stretch; with
  refraction, which is applied to the bounds);
* starlight is negligible in daylight only when the scene allows skipping, and the sky terms
  are skipped as exactly 0 or kept as the Sun's depression says;
* the tile centre's altitudes, azimuths, the Moon's fraction and phase angle, recorded in each
  part's header, agree with JPL DE421 (Skyfield), which nobody here wrote;
* the soundness property of ``test_plan_soundness`` on a fixed set of its own cases (each kind
  of tile and place, at the plan's decision boundary), so a broken plan fails in a second.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.accuracy.harness import make_dem
from geoillum.astro.coordinates import refraction_deg
from geoillum.astro.ephemeris import compute_ephemeris, source_direction
from geoillum.pipeline.job import coarse_grid
from geoillum.pipeline.plan import DIRECTION_MARGIN_DEG, NEGLIGIBLE, make_plan, tile_altitude_bounds
from geoillum.config.scene import resolve_scene
from geoillum.terrain import cell_geometry
from geoillum.astro.timescale import julian_date

from test_apparent_altitude import bennett_deg
from test_ephemeris_de421 import ref  # noqa: F401  (the DE421 reference fixture)
from test_plan_soundness import STATS, _day_floor, _night_floor, _stars_bound, build_case, check_case


PARALLAX_RADIUS_KM = 6399.594  #: WGS84 polar radius of curvature a/√(1−e²) [km]
#: 2026-06-21 at 12:00 and 00:00 UT: the Sun 67° up and 20° down at (45° N, 0° E)
NOON = float(julian_date(2026, 6, 21, 12, 0))
MIDNIGHT = float(julian_date(2026, 6, 21, 0, 0))


def _tile(lat=45.0, lon=0.0, n=5, cell_deg=0.01):
    """A flat geographic tile of n × n cells centred on (lat, lon)."""
    return make_dem(np.full((n, n), 200.0), west_deg=lon - n * cell_deg / 2, north_deg=lat + n * cell_deg / 2,
                    dx_deg=cell_deg, dy_deg=cell_deg, source="decisions")


def _plan(scene, jd, dem=None):
    dem = dem if dem is not None else _tile()
    geom = cell_geometry(dem)
    ny, nx = dem.shape
    clat, clon, half = coarse_grid(geom, ny, nx)
    lat = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    eph = compute_ephemeris(np.atleast_1d(np.asarray(jd, dtype=np.float64)), delta_t=scene["delta_t"])
    return make_plan(scene, eph, coarse_lat=clat, coarse_lon=clon, half_diag_deg=half,
                     centre_lat=float(lat[ny // 2, nx // 2]), centre_lon=float(lon[ny // 2, nx // 2]))


# ------------------------------------------------------------------------------ terrain stages
@pytest.mark.parametrize("shadows, method, sky_view, horizons", [
    (False, "sectors", False, False), (True, "sectors", False, True), (True, "sweep", False, False),
    (False, "sweep", True, True), (True, "sweep", True, True), (False, "sectors", True, True)])
def test_horizons_are_computed_only_for_sector_shadows_or_the_sky_view(shadows, method, sky_view, horizons):
    scene = resolve_scene("planning", {"terrain.shadows": shadows, "terrain.shadow_method": method,
                                       "terrain.sky_view": sky_view})
    stages = _plan(scene, NOON).terrain_stages
    assert stages[:2] == ("geometry", "normals")
    assert ("horizons" in stages) is horizons
    assert ("sky_view" in stages) is sky_view
    assert len(stages) == 2 + horizons + sky_view


# ------------------------------------------------------------------------------ sources
def test_a_source_up_is_computed_with_its_shadow_and_one_down_is_skipped_with_its_maximum():
    scene = resolve_scene("planning", {"terrain.shadows": True, "twilight.enabled": False})
    noon, night = _plan(scene, [NOON, MIDNIGHT]).timesteps
    assert "sun" in noon.sources and "sun" in noon.shadows and "sun" not in dict(noon.skipped)
    assert "sun" not in night.sources and "sun" not in night.shadows
    why = dict(night.skipped)["sun"]
    assert why.startswith("below the horizon over the whole tile")
    top = float(why.split("max ")[1].rstrip("°)"))
    assert -30.0 < top < -15.0, why  # the Sun is ~21° down at midnight at 45° N at the solstice
    assert (noon.index, night.index) == (0, 1)
    assert noon.time_utc.startswith("2026-06-21T12:00") and night.time_utc.startswith("2026-06-21T00:00")
    assert noon.jd == pytest.approx(NOON, abs=1e-9)


def test_without_shadows_no_shadow_is_computed():
    scene = resolve_scene("planning", {"terrain.shadows": False})
    tp = _plan(scene, NOON).timesteps[0]
    assert "sun" in tp.sources and tp.shadows == ()
    assert not any(c.endswith(".shadow") for c in _plan(scene, NOON).channels)


@pytest.mark.parametrize("disabled", ["sun", "moon", "stars"])
def test_a_disabled_source_is_skipped_as_disabled_and_has_no_channel(disabled):
    scene = resolve_scene("planning", {f"{disabled}.enabled": False, "terrain.shadows": True,
                                       "twilight.enabled": True})
    plan = _plan(scene, [NOON, MIDNIGHT])
    for tp in plan.timesteps:
        assert dict(tp.skipped)[disabled] == "disabled in the scene"
        assert disabled not in tp.sources and disabled not in tp.shadows
        if disabled != "stars":
            assert f"{disabled}.sky" not in tp.diffuse
    assert f"{disabled}.lux" not in plan.channels and f"{disabled}.shadow" not in plan.channels
    others = [s for s in ("sun", "moon", "stars") if s != disabled]
    assert all(f"{s}.lux" in plan.channels for s in others)
    assert ("sky.lux" in plan.channels) is True  # the other of the Sun and the Moon still has sky light
    for tp in plan.timesteps:  # the sources after a disabled one are still decided, each once
        decided = [s for s in ("sun", "moon", "stars") if s in tp.sources] + [s for s, _ in tp.skipped if "." not in s]
        assert sorted(decided) == ["moon", "stars", "sun"], tp.describe()


def test_the_channels_of_a_run():
    full = _plan(resolve_scene("planning", {"terrain.shadows": True, "twilight.enabled": True}), NOON).channels
    assert full == ("sun.lux", "moon.lux", "stars.lux", "sky.lux", "total.lux", "luminance",
                    "sun.shadow", "moon.shadow")
    bare = _plan(resolve_scene("planning", {"terrain.shadows": False, "twilight.enabled": False}), NOON).channels
    assert bare == ("sun.lux", "moon.lux", "stars.lux", "total.lux", "luminance")
    stars_only = _plan(resolve_scene("planning", {"sun.enabled": False, "moon.enabled": False,
                                                  "twilight.enabled": True}), NOON).channels
    assert "sky.lux" not in stars_only and stars_only[0] == "stars.lux"


def test_a_scalar_ephemeris_is_one_timestep():
    scene = resolve_scene("planning", {})
    dem = _tile()
    geom = cell_geometry(dem)
    clat, clon, half = coarse_grid(geom, *dem.shape)
    eph = compute_ephemeris(np.float64(NOON))
    plan = make_plan(scene, eph, coarse_lat=clat, coarse_lon=clon, half_diag_deg=half,
                     centre_lat=45.0, centre_lon=0.0)
    assert len(plan.timesteps) == 1 and "sun" in plan.timesteps[0].sources


# ------------------------------------------------------------------------------ negligible terms
@pytest.mark.parametrize("stars_model", ["undeger2009", "airglow"])
def test_starlight_is_negligible_at_noon_only_when_the_scene_allows_skipping(stars_model):
    """At noon on the solstice at 45° N every cell gets ≥ ~6 000 lx of sky light (half the
    horizontal value at the lowest altitude), half an ulp of which is 2.4e-4 lx: Eq. 14's
    starlight (2.2e-4 lx) is below it and is skipped; the airglow background (8e-4 lx) is not."""
    if stars_model == "airglow":
        tp = _plan(resolve_scene("planning", {"skip_negligible": True, "twilight.enabled": True,
                                              "terrain.sky_view": False, "stars.model": "airglow"}), NOON).timesteps[0]
        assert "stars" in tp.sources and tp.negligible == frozenset()
        return
    on = _plan(resolve_scene("planning", {"skip_negligible": True, "twilight.enabled": True,
                                          "terrain.sky_view": False, "stars.model": stars_model}), NOON)
    tp = on.timesteps[0]
    assert "stars" not in tp.sources
    assert dict(tp.skipped)["stars"].startswith(NEGLIGIBLE) and tp.negligible == frozenset({"stars"})
    off = _plan(resolve_scene("planning", {"skip_negligible": False, "twilight.enabled": True,
                                           "terrain.sky_view": False, "stars.model": stars_model}), NOON)
    assert "stars" in off.timesteps[0].sources and off.timesteps[0].negligible == frozenset()
    # no floor without the Sun's sky light (twilight off) or with the sky view (a canyon sees little sky)
    for opts in ({"twilight.enabled": False}, {"twilight.enabled": True, "terrain.sky_view": True}):
        tp = _plan(resolve_scene("planning", {"skip_negligible": True, "stars.model": stars_model, **opts}),
                   NOON).timesteps[0]
        assert "stars" in tp.sources, (opts, tp.describe())


def test_starlight_in_fog_at_night_is_kept_however_faint():
    """Without the day sky nothing floors a cell's total, so no term is negligible against it:
    the paper's starlight through fog (turbidity model, 0.5 km: ~1e-15 lx at the zenith) is
    still computed at midnight, whether or not twilight is on."""
    for twilight in (False, True):
        scene = resolve_scene("planning", {"stars.model": "undeger2009", "atmosphere.model": "turbidity",
                                           "atmosphere.visibility_km": 0.5, "skip_negligible": True,
                                           "twilight.enabled": twilight, "twilight.model": "urban2013"})
        assert 0.0 < _stars_bound(scene) < 1e-10
        tp = _plan(scene, MIDNIGHT).timesteps[0]
        assert "stars" in tp.sources and tp.negligible == frozenset(), tp.describe()


def _stars_lux_from_the_engine(scene, z):
    """The engine's own ``stars.lux`` on a 10 m UTM tile of elevations ``z`` at midnight [lux]."""
    from geoillum.pipeline.engine import Stages, light_timestep
    from geoillum.pipeline.job import prepare_terrain

    dem = make_dem(z, west_deg=440_000.0, north_deg=5_100_000.0, dx_deg=10.0, dy_deg=10.0, crs="EPSG:32632",
                   source="stars")
    geom = cell_geometry(dem)
    tp = _plan(scene, MIDNIGHT, dem=dem).timesteps[0]
    assert "stars" in tp.sources, tp.describe()
    terrain = prepare_terrain(dem, scene, Stages(), geometry=geom)
    eph = compute_ephemeris(np.array([MIDNIGHT]), delta_t=scene["delta_t"]).at(0)
    return np.asarray(light_timestep(terrain, scene, eph, tp, Stages())[0]["stars.lux"], dtype=np.float64)


FLAT = np.zeros((8, 8))
SLOPES = np.cumsum(np.full((8, 8), 7.0), axis=1)  #: a 35° slope, and a 600 m cliff beside it
SLOPES[:, 5:] += 600.0


@pytest.mark.parametrize("stars_model", ["undeger2009", "airglow"])
def test_starlight_bound_is_the_most_a_cell_gets(stars_model):
    """The bound used against the floor: no cell of the engine's ``stars.lux`` exceeds it, and a
    flat cell (cos θ = 1, the whole sky) reaches it (to float32 rounding)."""
    scene = resolve_scene("planning", {"stars.model": stars_model, "terrain.shadows": False,
                                       "terrain.sky_view": False, "twilight.enabled": False})
    bound = _stars_bound(scene)
    flat, slopes = _stars_lux_from_the_engine(scene, FLAT), _stars_lux_from_the_engine(scene, SLOPES)
    assert float(np.max(slopes)) <= bound * (1 + 1e-6) and float(np.max(flat)) <= bound * (1 + 1e-6)
    assert float(np.min(flat)) == pytest.approx(bound, rel=1e-6)
    assert 1e-4 < bound < 1e-2  # starlight, or the airglow background: ~1e-3 lx


def test_the_night_floor_is_half_the_airglow_and_only_for_a_diffuse_background():
    """With the airglow background (diffuse) and no sky-view weighting, the floor is half what a
    flat cell gets from the engine, and no cell of a tile with a slope and a cliff gets less; the
    paper's zenith starlight, the sky view or no stars give no floor."""
    glow = resolve_scene("planning", {"stars.model": "airglow", "terrain.sky_view": False,
                                      "terrain.shadows": False, "twilight.enabled": False})
    floor = _night_floor(glow)
    flat = _stars_lux_from_the_engine(glow, FLAT)
    assert floor == pytest.approx(0.5 * float(np.min(flat)), rel=1e-6) and floor > 0.0
    assert floor <= float(np.min(_stars_lux_from_the_engine(glow, SLOPES)))
    for opts in ({"stars.model": "undeger2009"}, {"stars.model": "airglow", "terrain.sky_view": True},
                 {"stars.model": "airglow", "stars.enabled": False}):
        assert _night_floor(resolve_scene("planning", {"terrain.sky_view": False, **opts})) == 0.0


def test_the_day_sky_floor_is_half_the_horizontal_sky_at_the_lowest_altitude():
    from geoillum.light import usno

    scene = resolve_scene("planning", {"terrain.sky_view": False, "refraction": "none"})
    dem = _tile(n=5, cell_deg=1.0)  # 4° of arc across: the Sun's altitude varies over the tile
    geom = cell_geometry(dem)
    clat, clon, half = coarse_grid(geom, *dem.shape)
    e = compute_ephemeris(np.array([NOON])).at(0)
    alt = source_direction(e, "sun", geom["lat_deg"].values, geom["lon_deg"].values).altitude_deg
    floor = _day_floor(scene, e, clat, clon, half)
    lowest = float(np.min(alt))
    assert 0.5 * usno.sun_sky_horizontal_lux(lowest - half - DIRECTION_MARGIN_DEG - 1e-9) <= floor
    assert floor <= 0.5 * usno.sun_sky_horizontal_lux(lowest)
    sky_view = resolve_scene("planning", {"terrain.sky_view": True, "refraction": "none"})
    assert _day_floor(sky_view, e, clat, clon, half) == 0.0


@pytest.mark.parametrize("twilight_model", ["circular171", "urban2013"])
def test_the_sky_term_is_skipped_as_exactly_zero_deep_in_the_night_and_kept_in_twilight(twilight_model):
    """Dusk (the Sun 8.8° down) has twilight; at midnight (21.5° down) urban2013's sky term
    is exactly 0 and is skipped as such, while circular171's tapers into the night (~1e-7 lx,
    not 0, and above half an ulp of the paper's starlight-free floor of 0) and is kept."""
    dusk = float(julian_date(2026, 6, 21, 20, 50))  # the Sun ~8° down at (45° N, 0° E)
    scene = resolve_scene("planning", {"twilight.enabled": True, "twilight.model": twilight_model,
                                       "skip_negligible": True, "refraction": "none"})
    night, evening = _plan(scene, [MIDNIGHT, dusk]).timesteps
    if twilight_model == "urban2013":
        assert "exactly 0" in dict(night.skipped)["sun.sky"] and "sun.sky" not in night.diffuse
    else:
        assert "sun.sky" in night.diffuse and "sun.sky" not in dict(night.skipped)
    assert evening.centre["sun_altitude_deg"] < -3.0 and "sun.sky" in evening.diffuse
    no_twilight = _plan(resolve_scene("planning", {"twilight.enabled": False}), [MIDNIGHT, dusk])
    for tp in no_twilight.timesteps:
        assert tp.diffuse == () and not any(k.endswith(".sky") for k in dict(tp.skipped))


# ------------------------------------------------------------------------------ altitude bounds
def _around(lat, lon, radius_deg, n_bearings=72, n_rings=6):
    """Places within ``radius_deg`` of arc of (lat, lon), on rings out to the radius [deg]."""
    from test_plan_soundness import _destination

    pts = [(lat, lon)]
    for r in np.linspace(radius_deg / n_rings, radius_deg, n_rings):
        pts += [_destination(lat, lon, float(r), float(b)) for b in np.arange(n_bearings) * 360.0 / n_bearings]
    return np.array(pts).T


@pytest.mark.parametrize("refraction", ["none", "bennett"])
@pytest.mark.parametrize("source, parallax", [("sun", False), ("moon", False), ("moon", True)])
def test_the_altitude_bounds_hold_within_the_half_diagonal_and_are_no_looser_than_the_margin(
        source, parallax, refraction):
    """One coarse node and a 6° half-diagonal (a coarse global raster), the source 1-7° up
    along its azimuth: the extremes over every place within 6° of the node lie inside the
    bounds, and the bounds are within the margin of them.  With parallax the bound stretches
    the arc by 1 + R/(d − R) (a worst case, reached with the Moon near the zenith); low in the
    sky the topocentric altitude follows the arc 1:1, so the tightness allows that stretch."""
    scene = resolve_scene("planning", {"moon.parallax": parallax, "refraction": refraction})
    jd = float(julian_date(2026, 3, 14, 0, 0)) + np.arange(0.0, 1.0, 1.0 / 48.0)
    eph = compute_ephemeris(jd)
    half = 6.0
    checked = 0
    for i in range(jd.size):
        e = eph.at(i)
        for lat0, lon0 in ((45.0, 10.0), (-70.0, -150.0), (5.0, 179.0)):
            c = source_direction(e, source, lat0, lon0, parallax=parallax).true_altitude_deg
            if not 1.0 < float(c) < 7.0:  # the extremes of the disc straddle the horizon region
                continue
            lat, lon = _around(lat0, lon0, half)
            d = source_direction(e, source, lat, lon, 0.0, parallax=parallax, refraction=refraction)
            hi, lo = tile_altitude_bounds(e, source, np.array([[lat0]]), np.array([[lon0]]), half, scene)
            top, bottom = float(np.max(d.altitude_deg)), float(np.min(d.altitude_deg))
            slope = 1.0 if refraction == "none" else 1.0 + 0.5  # refraction shrinks with the altitude
            # the parallax stretch is a worst case (the Moon at the zenith); here, low in the
            # sky, the topocentric altitude follows the arc 1:1 and the stretch is slack
            stretch = PARALLAX_RADIUS_KM / (float(e.moon_distance_km) - PARALLAX_RADIUS_KM) * half if parallax else 0.0
            assert bottom >= lo and top <= hi, (i, lat0, lon0, lo, bottom, top, hi)
            assert hi - top <= slope * (DIRECTION_MARGIN_DEG + stretch) + 0.01, (i, lat0, lon0, top, hi)
            checked += 1
    assert checked >= 8


@pytest.mark.parametrize("model", ["bennett", "saemundsson"])
def test_refraction_is_applied_to_the_bounds_not_to_the_nodes(model):
    """hi_refracted = hi + R(hi): the geometric bound raised by the refraction at it (Bennett
    evaluated independently for the bennett model), for a tile near the horizon."""
    dem = _tile(lat=45.0, lon=0.0, n=5, cell_deg=0.02)
    geom = cell_geometry(dem)
    clat, clon, half = coarse_grid(geom, *dem.shape)
    jd = float(julian_date(2026, 6, 21, 19, 40)) + np.arange(0.0, 60.0, 5.0) / 1440.0  # sunset at 45° N
    eph = compute_ephemeris(jd)
    none = resolve_scene("planning", {"refraction": "none"})
    refr = resolve_scene("planning", {"refraction": model})
    for i in range(jd.size):
        e = eph.at(i)
        hi0, lo0 = tile_altitude_bounds(e, "sun", clat, clon, half, none)
        hi1, lo1 = tile_altitude_bounds(e, "sun", clat, clon, half, refr)
        assert hi1 == pytest.approx(hi0 + float(refraction_deg(hi0, model=model)), abs=1e-12)
        assert lo1 == pytest.approx(lo0 + float(refraction_deg(lo0, model=model)), abs=1e-12)
        if model == "bennett" and hi0 > 0.5:
            assert hi1 - hi0 == pytest.approx(float(bennett_deg(np.array(hi0))), abs=0.01)
        assert hi1 >= hi0 and lo1 >= lo0 and (hi1 > hi0 or hi0 < -1.0)  # refraction raises (0 in its taper's end)
        assert hi0 > lo0


# ------------------------------------------------------------------------------ the header's centre
def test_the_tile_centre_altitudes_and_the_moon_phase_match_de421(ref):  # noqa: F811
    """What each part's header records about the sky at the tile centre, against DE421."""
    scene = resolve_scene("planning", {"moon.parallax": True, "refraction": "none"})
    rows = np.arange(0, 2000, 40)
    sun_err, moon_err, az_err = [], [], []
    for k in rows:
        lat, lon = float(ref["lat"][k]), float(ref["lon"][k])
        if abs(lat) > 89.0:
            continue
        eph = compute_ephemeris(np.array([ref["jd_ut1"][k]]))
        clat, clon = np.array([[lat]]), np.array([[lon]])
        c = make_plan(scene, eph, coarse_lat=clat, coarse_lon=clon, half_diag_deg=0.0, centre_lat=lat,
                      centre_lon=lon).timesteps[0].centre
        sun_err.append(abs(c["sun_altitude_deg"] - ref["sun_alt_app"][k]))
        moon_err.append(abs(c["moon_altitude_deg"] - ref["moon_alt_app"][k]))
        cosalt = math.cos(math.radians(ref["sun_alt_app"][k]))
        az_err.append(abs((c["sun_azimuth_deg"] - ref["sun_az_app"][k] + 180.0) % 360.0 - 180.0) * cosalt)
        cosalt = math.cos(math.radians(ref["moon_alt_app"][k]))
        az_err.append(abs((c["moon_azimuth_deg"] - ref["moon_az_app"][k] + 180.0) % 360.0 - 180.0) * cosalt)
        assert c["moon_fraction"] == pytest.approx(float(ref["moon_fraction"][k]), abs=0.002)
        assert c["moon_phase_angle_deg"] == pytest.approx(float(ref["moon_phase_deg"][k]), abs=0.19)
    assert len(sun_err) > 40
    # the limits of tests/test_ephemeris_de421.py (the Sun 0.02°, the topocentric Moon 0.2°, ~p99)
    assert max(sun_err) <= 0.02 and max(moon_err) <= 0.25 and max(az_err) <= 0.25


def test_without_parallax_the_tile_centre_moon_is_off_by_the_parallax(ref):  # noqa: F811
    """The scene's parallax option decides the header's Moon too: off, the Moon's altitude is
    the geocentric direction's, off DE421's topocentric one by about the horizontal parallax
    times cos(altitude) (~0.95°·cos h, always lower with it: the Moon seen from the surface)."""
    scene = resolve_scene("planning", {"moon.parallax": False, "refraction": "none"})
    excess = []
    for k in np.arange(0, 2000, 40):
        lat, lon = float(ref["lat"][k]), float(ref["lon"][k])
        eph = compute_ephemeris(np.array([ref["jd_ut1"][k]]))
        c = make_plan(scene, eph, coarse_lat=np.array([[lat]]), coarse_lon=np.array([[lon]]), half_diag_deg=0.0,
                      centre_lat=lat, centre_lon=lon).timesteps[0].centre
        hp = math.degrees(math.asin(6378.137 / float(eph.moon_distance_km[0])))
        excess.append((c["moon_altitude_deg"] - float(ref["moon_alt_app"][k])) / (hp * math.cos(math.radians(
            float(ref["moon_alt_app"][k])))))
    assert 0.8 < float(np.median(excess)) < 1.2, np.median(excess)


# ------------------------------------------------------------------------------ soundness, fixed cases
#: one of each (kind of tile, place), most at the plan's decision boundary: the same property
#: as test_plan_is_sound, which draws 300 of them at random
FIXED = [(kind, place, src, True, preset, seed)
         for seed, (kind, place, src, preset) in enumerate([
             ("geographic", "horizon", "sun", "planning"), ("geographic", "horizon", "moon", "undeger2009"),
             ("utm", "horizon", "sun", "undeger2009"), ("utm", "horizon", "moon", "planning"),
             ("polar_stereographic", "pole", "sun", "planning"), ("polar_stereographic", "pole", "moon", "planning"),
             ("geographic", "pole", "sun", "undeger2009"), ("geographic", "pole", "moon", "planning"),
             ("geographic", "antimeridian", "moon", "planning"), ("utm", "depression", "moon", "undeger2009"),
             ("geographic", "depression", "moon", "planning"), ("geographic", "anywhere", "sun", "planning")])]


@pytest.mark.parametrize("spec", FIXED, ids=[f"{s[0]}-{s[1]}-{s[2]}" for s in FIXED])
def test_plan_is_sound_on_fixed_cases(spec):
    stats = dict.fromkeys(STATS, 0)
    stats["closest_deg"] = math.inf
    check_case(build_case(*spec), stats=stats)
    assert stats["cases"] > 0


@pytest.mark.parametrize("source, parallax", [("sun", False), ("moon", True), ("moon", False)])
def test_a_source_just_up_at_one_cell_is_kept(source, parallax):
    """Through a setting, every 20 s: whenever the source is up at any cell of a small tile
    (brute force, every cell, its own elevation), the plan keeps it; it skips it only once it
    is down everywhere, and keeps it no longer than the margin's worth of minutes after."""
    scene = resolve_scene("planning", {"moon.parallax": parallax, "refraction": "none"})
    dem = make_dem(np.array([[0.0, 5.0, 10.0], [3.0, 8.0, 2.0], [1.0, 4.0, 6.0]]), west_deg=10.0,
                   north_deg=45.0, dx_deg=1e-4, dy_deg=1e-4, source="lidar")
    geom = cell_geometry(dem)
    lat, lon = geom["lat_deg"].values, geom["lon_deg"].values
    lat2, lon2 = np.broadcast_to(lat, (3, 3)), np.broadcast_to(lon, (3, 3))
    jd0 = float(julian_date(2026, 6, 21, 0, 0))
    scan = compute_ephemeris(jd0 + np.arange(0.0, 1.0, 1.0 / 288.0))
    alt0 = source_direction(scan, source, 45.0, 10.0, parallax=parallax).true_altitude_deg
    k = int(np.flatnonzero((alt0[:-1] > 0.0) & (alt0[1:] <= 0.0))[0])  # the 5 minutes of its setting
    jd = float(scan.jd_ut[k]) - 5.0 / 1440.0 + np.arange(0.0, 15.0 * 60.0, 20.0) / 86400.0
    eph = compute_ephemeris(jd)
    plan = _plan(scene, jd, dem=dem)
    up = down = 0
    for tp in plan.timesteps:
        e = eph.at(tp.index)
        alt = source_direction(e, source, lat2, lon2, np.asarray(dem.values, float), parallax=parallax).altitude_deg
        top = float(np.max(alt))
        if top > 0.0:
            up += 1
            assert source in tp.sources, (tp.time_utc, top, tp.describe())
        elif source not in tp.sources:
            down += 1
        else:
            assert top > -2.0 * DIRECTION_MARGIN_DEG, (tp.time_utc, top)  # kept only within the margin
    assert up >= 10 and down >= 10
