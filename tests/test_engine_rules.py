"""The raster engine's rules, one at a time (issue 13): where directions are evaluated, which
source gets the lunar parallax, starlight and airglow on tilted and shaded cells, nodata.

References: the per-cell direction of :func:`geoillum.astro.ephemeris.source_direction` in float64
(itself validated against DE421 in ``test_ephemeris_de421.py``), the isotropic-sky view of an
infinite tilted plane, (1 + cos S) / 2 (Dozier & Marks 1990), and Eq. 20 with the zenith.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.pipeline import engine
from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.pipeline.engine import Stages, light_timestep
from geoillum.astro.ephemeris import compute_ephemeris, source_direction
from geoillum.pipeline.job import prepare_terrain
from geoillum.config.scene import resolve_scene
from geoillum.terrain import cell_geometry
from geoillum.astro.timescale import julian_date

JD = float(julian_date(2026, 3, 4, 21, 30, 0.0))  # the Moon well up over Europe, the Sun down


def _dem(z, lat=60.0, lon=10.0, cell_deg=1.0 / 1200):
    return make_dem(z, west_deg=lon, north_deg=lat, dx_deg=cell_deg, dy_deg=cell_deg)


def _rough(shape, seed):
    rng = np.random.default_rng(seed)
    return np.cumsum(np.cumsum(rng.normal(0.0, 1.0, shape), 0), 1) * 4.0 + 500.0


def _terrain(dem, scene):
    return prepare_terrain(dem, scene, Stages())


def _eph(jd=JD, scene=None):
    return compute_ephemeris(np.array([jd]), delta_t=bool(scene and scene["delta_t"])).at(0)


def _reference(dem, eph, source, scene):
    """float64 per-cell directions from the cell-centre coordinates (the ephemeris' own API)."""
    geom = cell_geometry(dem)
    ny, nx = dem.shape
    lat = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    return source_direction(eph, source, lat, lon, np.asarray(dem.values, dtype=np.float64),
                            parallax=scene["moon.parallax"] and source == "moon", refraction=scene["refraction"])


# ----------------------------------------------------------------------------------------------
# directions: coarse grid, per tile, parallax for the Moon only
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("parallax", [True, False])
def test_coarse_grid_is_exact_at_its_nodes_and_close_between(parallax):
    dem = _dem(_rough((37, 45), seed=1))  # 36 and 44 are not multiples of the step: last node extra
    scene = resolve_scene("undeger2009", {"directions": "coarse_grid", "directions_grid_step": 8,
                                          "moon.parallax": parallax, "refraction": "bennett"})
    terrain, eph = _terrain(dem, scene), _eph()
    rows = np.r_[0:37:8, 36]
    cols = np.r_[0:45:8, 44]
    node = np.ix_(rows, cols)
    for source in ("sun", "moon"):
        got = engine.directions(terrain, eph, source, scene)
        ref = _reference(dem, eph, source, scene)
        for name in ("altitude_deg", "true_altitude_deg", "azimuth_deg"):
            g, r = np.asarray(getattr(got, name)), np.asarray(getattr(ref, name))
            assert g.shape == (37, 45), name
            np.testing.assert_allclose(g[node], r[node], rtol=0, atol=1e-9, err_msg=f"{source} {name} at nodes")
            # between nodes: linear in the direction vector over 8 cells (240 m) of a smooth field
            np.testing.assert_allclose(g, r, rtol=0, atol=2e-5, err_msg=f"{source} {name} between nodes")
            off = np.ones((37, 45), dtype=bool)
            off[node] = False
            assert np.abs(g - r)[off].max() > 0 or name == "azimuth_deg" and source == "sun"
        np.testing.assert_allclose(np.sqrt(np.sum(np.asarray(got.enu) ** 2, axis=0)), 1.0, rtol=0, atol=1e-12)
        if source == "moon" and parallax:  # topocentric distance per cell, interpolated like the rest
            assert np.shape(got.distance_km) == (37, 45)
            np.testing.assert_allclose(got.distance_km[node], ref.distance_km[node], rtol=1e-12)
            # between nodes the cell's own elevation is not seen: off by at most the relief [km]
            relief_km = float(np.ptp(dem.values)) / 1000.0
            assert np.abs(got.distance_km - ref.distance_km).max() <= relief_km
        elif source == "moon":  # geocentric: one distance for the tile
            assert np.ndim(got.distance_km) == 0 and got.distance_km == pytest.approx(eph.moon_distance_km, rel=1e-15)
        else:
            assert got.distance_km is None


def test_coarse_grid_of_a_single_row_or_column():
    scene = resolve_scene("undeger2009", {"directions": "coarse_grid", "directions_grid_step": 4})
    eph = _eph()
    for shape in ((1, 9), (9, 1), (1, 1)):
        dem = _dem(_rough(shape, seed=2))
        got = engine.directions(_terrain(dem, scene), eph, "moon", scene)
        ref = _reference(dem, eph, "moon", scene)
        # every cell of a 1-cell-wide strip is on a node row or column; between nodes along it, linear
        np.testing.assert_allclose(got.altitude_deg, ref.altitude_deg, rtol=0, atol=2e-5, err_msg=str(shape))
        assert np.shape(got.altitude_deg) == shape


def test_per_tile_directions_are_the_tile_centre_s_at_sea_level():
    dem = _dem(_rough((21, 30), seed=3))
    scene = resolve_scene("undeger2009", {"directions": "per_tile", "moon.parallax": True})
    terrain, eph = _terrain(dem, scene), _eph()
    geom = cell_geometry(dem)
    lat_c = float(np.broadcast_to(geom["lat_deg"].values, dem.shape)[10, 15])
    lon_c = float(np.broadcast_to(geom["lon_deg"].values, dem.shape)[10, 15])
    for source in ("sun", "moon"):
        got = engine.directions(terrain, eph, source, scene)
        ref = source_direction(eph, source, lat_c, lon_c, 0.0, parallax=source == "moon")
        np.testing.assert_allclose(np.asarray(got.altitude_deg), float(ref.altitude_deg), rtol=0, atol=1e-12)


def test_the_lunar_parallax_option_moves_the_moon_only():
    dem = _dem(_rough((12, 14), seed=4))
    eph = _eph()
    with_p = resolve_scene("undeger2009", {"moon.parallax": True})
    without = resolve_scene("undeger2009", {"moon.parallax": False})
    t = _terrain(dem, with_p)
    sun_p, sun_0 = engine.directions(t, eph, "sun", with_p), engine.directions(t, eph, "sun", without)
    np.testing.assert_array_equal(np.asarray(sun_p.altitude_deg), np.asarray(sun_0.altitude_deg))
    moon_p, moon_0 = engine.directions(t, eph, "moon", with_p), engine.directions(t, eph, "moon", without)
    # the topocentric Moon is lower by up to ~0.95° cos(alt) (the horizontal parallax)
    drop = np.asarray(moon_0.altitude_deg, dtype=np.float64) - np.asarray(moon_p.altitude_deg, dtype=np.float64)
    assert 0.3 < drop.min() <= drop.max() < 1.0


# ----------------------------------------------------------------------------------------------
# light_timestep: starlight and airglow on tilted cells, with and without the sky view; nodata
# ----------------------------------------------------------------------------------------------
def _timestep(dem, scene, jd=JD):
    """The engine's own channels of one timestep, planned as a run plans it (the harness), but
    straight from ``light_timestep``: the harness masks nodata itself, and the nodata rule here is
    the engine's."""
    lit = light_dem(dem, scene, np.array([jd]))
    tp = lit.plan.timesteps[0]
    eph = compute_ephemeris(np.array([jd]), delta_t=scene["delta_t"]).at(0)
    channels, _ = light_timestep(lit.terrain, scene, eph, tp, Stages())
    return channels, lit.terrain, tp


def _plane(slope_deg, shape=(41, 41), cell_m=30.0):
    """A plane rising to the north at ``slope_deg`` on a ~30 m grid near the equator (no horizon)."""
    y = (shape[0] - 1 - np.arange(shape[0]))[:, None] * cell_m
    z = np.broadcast_to(np.tan(np.radians(slope_deg)) * y + 100.0, shape)
    return make_dem(z, west_deg=10.0, north_deg=0.5, dx_deg=cell_m / 111320.0, dy_deg=cell_m / 110574.0)


NOON_DARK = float(julian_date(2026, 3, 4, 23, 0, 0.0))  # night at 10°E, 0.5°N


@pytest.mark.parametrize("sky_view", [False, True])
@pytest.mark.parametrize("stars_model", ["undeger2009", "airglow"])
def test_starlight_on_a_tilted_plane(sky_view, stars_model):
    s = 20.0
    scene = resolve_scene("undeger2009", {"stars.model": stars_model, "terrain.sky_view": sky_view,
                                          "moon.enabled": False, "sun.enabled": False, "skip_negligible": False})
    tilted, terrain, tp = _timestep(_plane(s), scene, NOON_DARK)
    flat, flat_terrain, _ = _timestep(_plane(0.0), scene, NOON_DARK)
    assert "stars" in tp.sources
    inner = (slice(10, 31), slice(10, 31))  # away from the edges (their sky view sees the grid end)
    e_flat = float(np.median(flat["stars.lux"][inner]))
    assert e_flat > 0
    ratio = tilted["stars.lux"][inner] / e_flat
    cos_s = np.cos(np.radians(s))
    if stars_model == "airglow" or sky_view:
        # diffuse: the isotropic sky an infinite tilted plane sees, (1 + cos S) / 2, with the sky view;
        # without it the diffuse rule weights the horizontal value by the same (1 + cos S) / 2
        want = (1.0 + cos_s) / 2.0
        tol = 0.02 if sky_view else 1e-5  # the sky view is a 32-sector sum over a finite grid
    else:
        want, tol = cos_s, 1e-5  # Eq. 20 with the zenith direction: cos θ = the normal's up component
    np.testing.assert_allclose(ratio, want, rtol=0, atol=tol)


def test_nodata_cells_are_nan_in_every_channel():
    z = _rough((16, 18), seed=5)
    z[3, 4] = np.nan
    z[10, 0:3] = np.nan
    scene = resolve_scene("undeger2009", {"terrain.shadows": True, "terrain.sky_view": True,
                                          "skip_negligible": False})
    noon = float(julian_date(2026, 6, 21, 11, 0, 0.0))
    channels, terrain, _ = _timestep(_dem(z, lat=46.0, lon=8.0), scene, noon)
    assert {"sun.lux", "sun.shadow", "total.lux", "luminance"} <= set(channels)
    bad = ~np.isfinite(z)
    for name, v in channels.items():
        assert v.dtype == np.float32 and v.shape == z.shape, name
        assert np.all(np.isnan(v[bad])), name
        assert np.all(np.isfinite(v[~bad])), name


@pytest.mark.parametrize("stars_model", ["undeger2009", "airglow"])
def test_starlight_on_a_valley_floor_is_cut_by_its_sky_view(stars_model):
    # the floor of an infinite V trench with walls at beta sees the isotropic sky fraction
    # (1/2pi) ∫ cos² h(φ) dφ with tan h = tan beta |sin φ|, which is cos beta
    beta, cell = 30.0, 30.0
    ny, nx = 121, 81
    x = (np.arange(nx) - nx // 2) * cell
    z = np.broadcast_to(np.abs(x)[None, :] * np.tan(np.radians(beta)) + 100.0, (ny, nx))
    dem = make_dem(z, west_deg=10.0, north_deg=0.5, dx_deg=cell / 111320.0, dy_deg=cell / 110574.0)
    base = {"stars.model": stars_model, "moon.enabled": False, "sun.enabled": False, "skip_negligible": False}
    seen, *_ = _timestep(dem, resolve_scene("undeger2009", {**base, "terrain.sky_view": True}), NOON_DARK)
    open_sky, *_ = _timestep(_plane(0.0), resolve_scene("undeger2009", base), NOON_DARK)
    floor = seen["stars.lux"][ny // 2, nx // 2]
    e_open = float(np.median(open_sky["stars.lux"]))
    assert floor / e_open == pytest.approx(np.cos(np.radians(beta)), abs=0.01)


# ----------------------------------------------------------------------------------------------
# cast shadows: along the true azimuth turned onto the grid, searched as far as the scene says
# ----------------------------------------------------------------------------------------------
WINTER_NOON = float(julian_date(2026, 12, 21, 11, 30, 0.0))  # low Sun in the south-southwest


def _tower_utm(height_m=600.0, n=120, cell=30.0, half_width=2):
    """A tower on flat ground on a UTM 32N grid at 14.5°E (5.5° from the central meridian)."""
    from pyproj import Transformer

    x0, y0 = Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(14.5, 46.5)
    z = np.full((n, n), 400.0)
    z[n - 12:n - 8, n // 2 - half_width:n // 2 + half_width] += height_m  # near the south edge, the shadow runs north
    return make_dem(z, west_deg=x0, north_deg=y0, dx_deg=cell, dy_deg=cell, crs="EPSG:32632")


@pytest.mark.parametrize("method", ["sweep", "sectors"])
def test_shadows_fall_along_the_true_azimuth_on_a_projected_grid(method):
    from pyproj import CRS, Proj

    from geoillum.accuracy.raymarch import ray_march_shadow

    # sector horizons interpolate between sector centres: a tower as wide as the shadow is long
    dem = _tower_utm(half_width=2 if method == "sweep" else 25)
    scene = resolve_scene("undeger2009", {"terrain.shadows": True, "terrain.shadow_method": method,
                                          "terrain.sectors": 64, "moon.enabled": False, "stars.enabled": False})
    channels, terrain, _ = _timestep(dem, scene, WINTER_NOON)
    got = channels["sun.shadow"] == 1
    # reference: the Sun's true direction at the centre, turned onto grid azimuth with PROJ's own
    # meridian convergence (grid azimuth = true azimuth - PROJ's convergence), then a ray march
    lat, lon = terrain.centre_lat_deg, terrain.centre_lon_deg
    sun = source_direction(_eph(WINTER_NOON), "sun", lat, lon, 0.0)
    gamma = Proj(CRS("EPSG:32632")).get_factors(lon, lat).meridian_convergence
    assert 3.5 < gamma < 4.5
    z = np.asarray(dem.values, dtype=np.float64)
    ref = ray_march_shadow(z, dx_m=30.0, dy_m=30.0, azimuth_deg=float(sun.azimuth_deg) - gamma,
                           altitude_deg=float(sun.altitude_deg)) == 1
    wrong = ray_march_shadow(z, dx_m=30.0, dy_m=30.0, azimuth_deg=float(sun.azimuth_deg) + gamma,
                             altitude_deg=float(sun.altitude_deg)) == 1
    assert ref.sum() > 150  # a long shadow: 600 m / tan(~20°) ≈ 1.6 km, 55 cells
    miss = (got != ref).sum() / ref.sum()
    assert miss < 0.08, miss
    assert (got != wrong).sum() / ref.sum() > 2 * miss + 0.05  # the sign of the convergence shows


@pytest.mark.parametrize("method", ["sweep", "sectors"])
def test_shadows_reach_no_farther_than_the_search_distance(method):
    dem = _tower_utm(half_width=2 if method == "sweep" else 25)
    common = {"terrain.shadows": True, "terrain.shadow_method": method, "terrain.sectors": 64,
              "moon.enabled": False, "stars.enabled": False}
    far, *_ = _timestep(dem, resolve_scene("undeger2009", {**common, "terrain.max_distance_km": 20.0}), WINTER_NOON)
    near, *_ = _timestep(dem, resolve_scene("undeger2009", {**common, "terrain.max_distance_km": 0.6}), WINTER_NOON)
    rows, cols = np.nonzero(far["sun.shadow"] == 1)
    tr, tc = np.nonzero(np.asarray(dem.values) > 500.0)  # the tower's cells
    dist_m = np.sqrt((rows[:, None] - tr[None, :]) ** 2 + (cols[:, None] - tc[None, :]) ** 2).min(axis=1) * 30.0
    assert dist_m.max() > 1200.0
    beyond = dist_m > 0.6e3 + 2 * 30.0  # two cells of slack for the sampling
    assert beyond.sum() > 50 and np.all(near["sun.shadow"][rows[beyond], cols[beyond]] == 0)
    inside = (dist_m < 0.6e3 - 2 * 30.0) & (dist_m > 0)
    assert inside.sum() > 50 and np.mean(near["sun.shadow"][rows[inside], cols[inside]] == 1) > 0.97
