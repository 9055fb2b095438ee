"""More of the raster engine's rules (issue 13, the engine's second mutation pass).

Companion of ``test_engine_rules.py`` (kept apart so that the mutation run's verdicts on the
functions that file reaches stay valid).
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.pipeline import engine
from geoillum.light import surface
from geoillum.pipeline import compile_scene
from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.astro.ephemeris import compute_ephemeris, source_direction
from geoillum.config.scene import resolve_scene
from geoillum.terrain import cell_geometry
from geoillum.astro.timescale import julian_date

from test_engine_rules import _dem, _eph, _rough, _terrain, _timestep


def test_per_cell_directions_are_the_ephemeris_at_every_cell():
    dem = _dem(_rough((19, 23), seed=7))
    scene = resolve_scene("undeger2009", {"directions": "per_cell", "moon.parallax": True, "refraction": "bennett"})
    terrain, eph = _terrain(dem, scene), _eph()
    for source in ("sun", "moon"):
        got = engine.directions(terrain, eph, source, scene, azimuth=True)
        ref = source_direction(eph, source, terrain.lat_deg, terrain.lon_deg, terrain.elevation_m,
                               parallax=source == "moon", refraction="bennett", dtype=np.float32)
        for name in ("altitude_deg", "true_altitude_deg", "azimuth_deg"):
            np.testing.assert_array_equal(np.asarray(getattr(got, name)), np.asarray(getattr(ref, name)), err_msg=name)


def test_the_coarse_grid_interpolates_between_its_nodes():
    # between nodes the direction is interpolated, not evaluated: it differs from the exact one by
    # the curvature of the field over a step (here > 1e-9 deg somewhere, < 2e-5 deg everywhere)
    from test_engine_rules import _reference

    dem = _dem(_rough((25, 25), seed=1))
    scene = resolve_scene("undeger2009", {"directions": "coarse_grid", "directions_grid_step": 12,
                                          "moon.parallax": True})
    terrain, eph = _terrain(dem, scene), _eph()
    got = engine.directions(terrain, eph, "moon", scene)
    ref = _reference(dem, eph, "moon", scene)
    err = np.abs(np.asarray(got.altitude_deg) - np.asarray(ref.altitude_deg))
    assert err.max() < 2e-5
    on = [0, 12, 24]
    off = [k for k in range(25) if k not in on]
    assert err[np.ix_(on, on)].max() < 1e-10
    assert err[np.ix_(off, on)].max() > 1e-9  # down the columns: interpolated between node rows
    assert err[np.ix_(on, off)].max() > 1e-9  # along the rows: between node columns


def test_the_sectors_method_reads_the_sector_horizons():
    from test_engine_rules import WINTER_NOON, _tower_utm

    from geoillum.terrain.shadows import shadow_from_horizons

    dem = _tower_utm()
    base = {"terrain.shadows": True, "terrain.sectors": 64, "moon.enabled": False, "stars.enabled": False}
    sectors, terrain, _ = _timestep(dem, resolve_scene("undeger2009", {**base, "terrain.shadow_method": "sectors"}),
                                    WINTER_NOON)
    sweep, *_ = _timestep(dem, resolve_scene("undeger2009", {**base, "terrain.shadow_method": "sweep"}), WINTER_NOON)
    assert terrain.horizons is not None and terrain.horizons.shape[0] == 64
    d = engine.directions(terrain, _eph(WINTER_NOON), "sun", resolve_scene("undeger2009", base), azimuth=True)
    want = shadow_from_horizons(terrain.horizons, azimuth_deg=np.mod(d.azimuth_deg + terrain.convergence_deg, 360.0),
                                altitude_deg=d.altitude_deg) == 1
    got = sectors["sun.shadow"] == 1
    assert (got != want).sum() <= 0.005 * want.sum()
    # a narrow tower is where the two methods part: the sectors' interpolation widens its shadow
    assert ((sweep["sun.shadow"] == 1) != got).sum() > 0.2 * want.sum()


def test_a_midnight_sun_just_east_of_north_on_a_projected_grid():
    # at 70°N, 27°E on UTM 34N (6° east of its central meridian) the grid azimuth of a Sun 1-3°
    # east of true north is below 0°: it must wrap to just under 360°, not 361°
    from pyproj import CRS, Proj, Transformer

    from geoillum.accuracy.raymarch import ray_march_shadow

    x0, y0 = Transformer.from_crs("EPSG:4326", "EPSG:32634", always_xy=True).transform(27.0, 70.0)
    n = 100
    z = np.full((n, n), 50.0)
    z[8:12, n // 2 - 2:n // 2 + 2] += 150.0  # near the north edge: the shadow runs south
    dem = make_dem(z, west_deg=x0, north_deg=y0, dx_deg=30.0, dy_deg=30.0, crs="EPSG:32634")
    geom = cell_geometry(dem)
    lat = float(np.asarray(geom["lat_deg"].values)[n // 2, n // 2])
    lon = float(np.asarray(geom["lon_deg"].values)[n // 2, n // 2])
    # a time on 2026-06-21 near 22:00 UT with the Sun 1-3° east of north
    jds = float(julian_date(2026, 6, 21, 21, 0, 0.0)) + np.arange(0, 3 * 60) / 1440.0
    eph = compute_ephemeris(jds)
    az = np.asarray(source_direction(eph, "sun", lat, lon, 0.0).azimuth_deg)
    k = int(np.argmax((az > 1.0) & (az < 3.0)))
    assert 1.0 < az[k] < 3.0
    sun = source_direction(eph.at(k), "sun", lat, lon, 0.0)
    gamma = Proj(CRS("EPSG:32634")).get_factors(lon, lat).meridian_convergence
    assert float(sun.azimuth_deg) - gamma < 0 < float(sun.altitude_deg)
    scene = resolve_scene("undeger2009", {"terrain.shadows": True, "terrain.shadow_method": "sweep",
                                          "moon.enabled": False, "stars.enabled": False})
    channels, *_ = _timestep(dem, scene, float(jds[k]))
    got = channels["sun.shadow"] == 1
    ref = ray_march_shadow(z, dx_m=30.0, dy_m=30.0, azimuth_deg=float(sun.azimuth_deg) - gamma % 360.0,
                           altitude_deg=float(sun.altitude_deg)) == 1
    assert ref.sum() > 100
    assert (got != ref).sum() / ref.sum() < 0.08


def test_the_stage_table_counts_every_skipped_starlight():
    dem = _dem(np.full((6, 7), 300.0), lat=46.0, lon=8.0)  # level ground: the Sun on every cell
    noons = np.array([float(julian_date(2026, 6, d, 11, 0, 0.0)) for d in (20, 21, 22)])
    lit = light_dem(dem, resolve_scene("undeger2009", {"skip_negligible": True, "twilight.enabled": True}), noons)
    assert all("stars" in dict(tp.skipped) for tp in lit.plan.timesteps)
    assert lit.stages.skipped["light.stars"] == 3


# ----------------------------------------------------------------------------------------------
# what reaches the cells: shadows zero the direct light only, the sky at twilight, the given
# extinction, and the stages that run (the user's third ask: unneeded stages are not run)
# ----------------------------------------------------------------------------------------------
def test_a_cast_shadow_zeroes_the_direct_light_and_nothing_else():
    from test_engine_rules import WINTER_NOON, _tower_utm

    dem = _tower_utm()
    base = {"moon.enabled": False, "stars.enabled": False, "twilight.enabled": True, "terrain.shadow_method": "sweep"}
    shaded, *_ = _timestep(dem, resolve_scene("undeger2009", {**base, "terrain.shadows": True}), WINTER_NOON)
    open_, *_ = _timestep(dem, resolve_scene("undeger2009", {**base, "terrain.shadows": False}), WINTER_NOON)
    sh = shaded["sun.shadow"] == 1
    assert sh.sum() > 100 and (~sh).sum() > 100
    assert np.all(shaded["sun.lux"][sh] == 0)
    np.testing.assert_array_equal(shaded["sun.lux"][~sh], open_["sun.lux"][~sh])
    np.testing.assert_array_equal(shaded["sky.lux"], open_["sky.lux"])  # the sky still reaches the shade
    assert np.all(shaded["total.lux"][sh] > 0)
    assert set(np.unique(shaded["sun.shadow"])) <= {0.0, 1.0}


@pytest.mark.parametrize("hour, sun, parallax", [(20.2, True, False), (20.6, True, False), (2.5, True, True),
                                                (11.0, False, False), (11.0, False, True), (23.0, False, False)])
def test_level_ground_gets_the_point_chain_s_light_at_twilight(hour, sun, parallax):
    # 46.5°N 8°E around the June solstice: civil and nautical dusk and a pre-dawn with the Sun;
    # the Moon's own sky alone (the Sun disabled) as it rises (-0.9°) and once up (2.7°)
    from geoillum.pipeline.point import evaluate

    z = np.full((5, 6), 400.0)
    dem = _dem(z, lat=46.5, lon=8.0)
    day = 22 if hour < 3 else 21
    jd = float(julian_date(2026, 6, day, int(hour), int(round((hour % 1) * 60)), 0.0))
    scene = resolve_scene("undeger2009", {"twilight.enabled": True, "twilight.model": "circular171",
                                          "skip_negligible": False, "sun.enabled": sun, "moon.parallax": parallax})
    channels, terrain, tp = _timestep(dem, scene, jd)
    assert ("sun.sky" if sun else "moon.sky") in tp.diffuse
    geom = cell_geometry(dem)
    lat = float(np.asarray(np.broadcast_to(geom["lat_deg"].values, z.shape))[2, 3])
    lon = float(np.asarray(np.broadcast_to(geom["lon_deg"].values, z.shape))[2, 3])
    ref = evaluate(scene, np.array([jd]), np.array([lat]), np.array([lon]), np.array([400.0]))
    assert not sun or float(ref["sun.altitude_deg"][0]) < 0  # the Sun is down: this is the sky's light
    np.testing.assert_allclose(channels["total.lux"][2, 3], ref["total_horizontal_lux"][0], rtol=2e-5)


def test_a_given_extinction_coefficient_is_the_one_used():
    dem = _dem(np.full((4, 5), 200.0), lat=46.0, lon=8.0)
    noon = float(julian_date(2026, 12, 21, 11, 30, 0.0))
    scene = resolve_scene("undeger2009", {"moon.enabled": False, "stars.enabled": False})
    own, terrain, tp = _timestep(dem, scene, noon)
    eph = compute_ephemeris(np.array([noon])).at(0)
    c = compile_scene(scene).atmosphere.extinction_coefficient()
    same, _ = engine.light_timestep(terrain, scene, eph, tp, engine.Stages(), extinction_coefficient=c)
    clear, _ = engine.light_timestep(terrain, scene, eph, tp, engine.Stages(), extinction_coefficient=0.0)
    np.testing.assert_array_equal(same["sun.lux"], own["sun.lux"])
    d = engine.directions(terrain, eph, "sun", scene)
    top = compile_scene(scene).stage("sun").light(eph, d, 0.0, compile_scene(scene).atmosphere)  # no atmosphere: the light above it, on each cell's normal
    assert np.all(clear["sun.lux"] > 1.2 * own["sun.lux"])
    np.testing.assert_allclose(clear["sun.lux"], np.asarray(top.normal_lux) * np.asarray(
        surface.cos_incidence(terrain.normal, top.enu)), rtol=1e-5)


def test_only_the_stages_a_timestep_needs_run():
    dem = _dem(np.full((6, 6), 300.0), lat=46.0, lon=8.0)
    times = np.array([float(julian_date(2026, 6, 21, h, 0, 0.0)) for h in (11, 23)])  # noon, night
    scene = resolve_scene("undeger2009", {"twilight.enabled": True, "terrain.shadows": True,
                                          "terrain.shadow_method": "sweep", "skip_negligible": False})
    lit = light_dem(dem, scene, times)
    plans = lit.plan.timesteps
    calls = lit.stages.calls
    sun_up = sum("sun" in tp.sources for tp in plans)
    moon_up = sum("moon" in tp.sources for tp in plans)
    assert sun_up == 1
    assert calls["directions.sun"] == calls["light.sun"] == calls["shadows.sun"] == sun_up
    assert calls.get("shadows.moon", 0) == calls.get("light.moon", 0) == moon_up
    assert calls["light.sky"] == sum(bool(tp.diffuse) for tp in plans) > 0
    assert calls["light.stars"] == sum("stars" in tp.sources for tp in plans)
    assert calls["total"] == len(plans)
    # and without twilight no sky stage runs at all
    lit = light_dem(dem, resolve_scene("undeger2009", {"twilight.enabled": False}), times)
    assert "light.sky" not in lit.stages.calls


@pytest.mark.parametrize("sky_view", [False, True])
def test_the_twilight_sky_on_a_tilted_plane_and_in_a_trench(sky_view):
    # the sky term is diffuse: a plane tilted by S gets (1 + cos S)/2 of the horizontal value, and
    # the floor of a V trench with walls at beta only its sky view, cos beta (with terrain.sky_view)
    from geoillum.pipeline.point import evaluate

    from test_engine_rules import _plane

    jd = float(julian_date(2026, 6, 21, 17, 35, 0.0))  # civil dusk at 10°E, 0.5°N
    scene = resolve_scene("undeger2009", {"twilight.enabled": True, "twilight.model": "circular171",
                                          "skip_negligible": False, "stars.enabled": False, "moon.enabled": False,
                                          "terrain.sky_view": sky_view})
    def horizontal_sky(dem):  # the point chain at every cell [lx]
        geom = cell_geometry(dem)
        lat = np.broadcast_to(geom["lat_deg"].values, dem.shape).ravel()
        lon = np.broadcast_to(geom["lon_deg"].values, dem.shape).ravel()
        el = np.asarray(dem.values, dtype=np.float64).ravel()
        out = evaluate(scene, np.full(lat.size, jd), lat, lon, el)["total_horizontal_lux"]
        return np.asarray(out).reshape(dem.shape)

    s = 25.0
    plane = _plane(s)
    tilted, terrain, tp = _timestep(plane, scene, jd)
    assert tp.diffuse == ("sun.sky",) and tp.sources == ()
    sky_h = horizontal_sky(plane)
    assert sky_h.min() > 1.0
    inner = (slice(10, 31), slice(10, 31))
    want = (1.0 + np.cos(np.radians(s))) / 2.0
    np.testing.assert_allclose((tilted["sky.lux"] / sky_h)[inner], want, rtol=0, atol=0.02 if sky_view else 1e-5)
    np.testing.assert_array_equal(tilted["total.lux"], tilted["sky.lux"])
    if sky_view:
        beta, cell, ny, nx = 30.0, 30.0, 121, 81
        x = (np.arange(nx) - nx // 2) * cell
        z = np.broadcast_to(np.abs(x)[None, :] * np.tan(np.radians(beta)) + 100.0, (ny, nx))
        dem = make_dem(z, west_deg=10.0, north_deg=0.5, dx_deg=cell / 111320.0, dy_deg=cell / 110574.0)
        trench, *_ = _timestep(dem, scene, jd)
        floor = (trench["sky.lux"] / horizontal_sky(dem))[ny // 2, nx // 2]
        assert floor == pytest.approx(np.cos(np.radians(beta)), abs=0.01)
