"""Hard cases over the whole input domain, property-based (hypothesis), vectorised.

Cases per CI run (derandomized, so every run draws the same examples):

* ``test_point_batches``: 100 examples × 100 (time, place) pairs = **10 000** point cases —
  random scenes (preset × any subset of the option registry), times 1600–2500, places over
  the globe with poles, the antimeridian and wrapped longitudes mixed in.
* ``test_source_on_the_horizon``: 50 examples × 100 instants × Sun and Moon at +1e-9° and
  −1e-9° = **20 000** horizon cases.
* ``test_random_small_dems``: 150 examples × 3 timesteps of random small DEMs (flat, vertical
  steps, spikes, nodata holes, a single row or column, 1×1) anywhere, poles and the
  antimeridian included, through the raster engine with random scenes.
* ``test_rotation_invariance``: 40 examples × 4 Sun directions (lux and shadows).
* ``test_split_tile_mosaic_equals_whole``: 60 examples × 3 timesteps.

That is > 30 000 cases, in well under a minute on two cores.  Properties: no NaN or Inf in
any valid cell of any output; 0 ≤ lux ≤ the top-of-atmosphere value; 0 ≤ fraction ≤ 1;
a source 1e-9° above or below the horizon gives direct lux within float noise of 0 and a
continuous sky; rotating a DEM by 90° with the Sun rotated gives the rotated result; a tile
split in two and mosaicked gives the same pixels.  Failing examples found while writing
this suite are kept as plain tests in ``tests/regressions/``.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geoillum.light import surface, usno
from geoillum.pipeline import compile_scene
from geoillum.accuracy.harness import light_dem, make_dem
from geoillum.astro.ephemeris import SourceDirection, compute_ephemeris
from geoillum.config.options import OPTIONS, PRESETS
from geoillum.pipeline.point import POINT_KEYS, evaluate
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

JD_1600 = float(julian_date(1600, 1, 1))
JD_2500 = float(julian_date(2500, 12, 31))
BATCH = 100
FLOAT_NOISE_LUX = 1e-6  #: "within float noise of 0" for a source 1e-9° off the horizon [lux]
REL = 1e-9  #: relative slack on the TOA bounds (float64 rounding)
SKY_STEP_URBAN_DEX = 0.0015  #: documented Circular-171 day sky ↔ urban2013 table step at 0° (0.0012 dex)

_CI = dict(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))


def ci(max_examples):
    """CI settings: fixed examples (derandomize), no deadline, no example database."""
    return settings(max_examples=max_examples, **_CI)


def _option_strategy(opt, *, raster):
    if opt.kind == "bool":
        return st.booleans()
    if opt.kind == "choice":
        return st.sampled_from(opt.choices)
    if opt.key == "terrain.sectors":
        return st.sampled_from((4, 8, 12, 16) if raster else (4, 32, 128))
    if opt.key == "directions_grid_step":
        return st.integers(2, 8)
    if opt.key == "terrain.max_distance_km":
        return st.floats(0.01, 5.0)
    if opt.key == "atmosphere.visibility_km":
        return st.one_of(st.floats(1e-6, 1e4), st.sampled_from((1e-9, 0.5, 20.0, 1e9)))
    if opt.kind == "albedo":
        return st.floats(1e-6, 1.0)
    raise AssertionError(f"no strategy for option {opt.key!r} ({opt.kind}): extend _option_strategy")


def scenes(*, raster=False):
    opts = st.fixed_dictionaries({}, optional={k: _option_strategy(o, raster=raster) for k, o in OPTIONS.items()})
    return st.tuples(st.sampled_from(sorted(PRESETS)), opts)


def _places(rng, n):
    """n random (jd, lat, lon, elevation) with the hard places mixed in."""
    jd = rng.uniform(JD_1600, JD_2500, n)
    lat = np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    lon = rng.uniform(-540.0, 540.0, n)
    elev = rng.uniform(0.0, 8000.0, n)
    k = n // 10
    lat[:k] = rng.choice([90.0, -90.0, 89.999999, -89.999999], k)
    lon[k:2 * k] = rng.choice([180.0, -180.0, 180.0 - 1e-9, -180.0 + 1e-9, 540.0], k)
    elev[2 * k:3 * k] = 0.0
    return jd, lat, lon, elev


def _toa_bounds(res):
    sun_toa = np.maximum(res["sun.extraterrestrial_lux"], usno.SUN_CONSTANT_LUX)  # Circular 171's own scale
    return sun_toa, res["moon.extraterrestrial_lux"], res["stars.extraterrestrial_lux"]


def assert_point_physical(res, where):
    for k in POINT_KEYS:
        if k in ("time_utc", "moon.bright_limb") or k not in res:
            continue
        v = np.asarray(res[k], dtype=np.float64)
        assert np.all(np.isfinite(v)), (where, k, v[~np.isfinite(v)][:3])
    for k in (k for k in POINT_KEYS if k.endswith("_lux")):
        assert np.all(res[k] >= 0.0), (where, k)
    sun_toa, moon_toa, star_toa = _toa_bounds(res)
    assert np.all(res["sun.horizontal_lux"] <= res["sun.extraterrestrial_lux"] * (1 + REL) + 1e-12), where
    assert np.all(res["moon.horizontal_lux"] <= moon_toa * (1 + REL) + 1e-12), where
    assert np.all(res["total_horizontal_lux"] <= (sun_toa + moon_toa + star_toa) * (1 + REL) + 1e-3), where
    f = res["moon.illuminated_fraction"]
    assert np.all((f >= 0.0) & (f <= 1.0)), where
    for s in ("sun", "moon"):
        alt, az = res[f"{s}.altitude_deg"], res[f"{s}.azimuth_deg"]
        assert np.all(np.abs(alt) <= 90.0) and np.all((az >= 0.0) & (az < 360.0)), (where, s)


@ci(100)
@given(scene=scenes(), seed=st.integers(0, 2**32 - 1))
def test_point_batches(scene, seed):
    """100 examples × 100 (time, place) pairs = 10 000 cases of the point chain."""
    preset, options = scene
    sc = resolve_scene(preset, options)
    jd, lat, lon, elev = _places(np.random.default_rng(seed), BATCH)
    res = evaluate(sc, jd, lat, lon, elev)
    assert_point_physical(res, f"{preset} {options} seed={seed}")


def _at_altitude(alt_deg, az_deg, distance_km=None):
    a, z = np.radians(alt_deg), np.radians(az_deg)
    enu = (np.cos(a) * np.sin(z), np.cos(a) * np.cos(z), np.sin(a))
    alt = np.broadcast_to(np.asarray(alt_deg, dtype=np.float64), np.shape(az_deg))
    return SourceDirection(enu=enu, altitude_deg=alt, true_altitude_deg=alt, azimuth_deg=np.asarray(az_deg),
                           distance_km=distance_km)


@ci(50)
@given(scene=scenes(), seed=st.integers(0, 2**32 - 1))
def test_source_on_the_horizon(scene, seed):
    """50 examples × 100 instants × {Sun, Moon} × {+1e-9°, −1e-9°} = 20 000 cases.

    Direct light on a horizontal plane is within float noise of 0 on both sides; below, the
    transmitted beam is exactly 0 (never NaN); the sky light is continuous across 0°.
    """
    preset, options = scene
    sc = resolve_scene(preset, options)
    rng = np.random.default_rng(seed)
    eph = compute_ephemeris(rng.uniform(JD_1600, JD_2500, BATCH), delta_t=sc["delta_t"])
    az = rng.uniform(0.0, 360.0, BATCH)
    p = compile_scene(resolve_scene(preset, {**options, "sun.enabled": True, "moon.enabled": True}))  # both lit
    c = p.atmosphere.extinction_coefficient()
    sky = {}
    for side in (1e-9, -1e-9):
        sun_d = _at_altitude(np.full(BATCH, side), az)
        moon_d = _at_altitude(np.full(BATCH, side), az, eph.moon_distance_km)
        lights = tuple((s, p.stage(s).light(eph, d, c, p.atmosphere)) for s, d in (("sun", sun_d), ("moon", moon_d)))
        for name, light in lights:
            h = light.horizontal_lux
            assert np.all(np.isfinite(h)) and np.all(h >= 0.0) and np.all(h <= FLOAT_NOISE_LUX), (name, side, h.max())
            if side < 0:
                assert np.all(light.normal_lux == 0.0), (name, "below the horizon must be exactly 0")
        sky[side] = {f"{s}.sky": p.stage("sky").horizontal_lux(eph, s, d.altitude_deg)
                     for s, d in (("sun", sun_d), ("moon", moon_d))} if p.stage("sky") else {}
    for key in sky[1e-9]:
        up, down = np.asarray(sky[1e-9][key]), np.asarray(sky[-1e-9][key])
        assert np.all(np.isfinite(up)) and np.all(np.isfinite(down)) and np.all(up >= 0) and np.all(down >= 0)
        if key == "sun.sky" and sc["twilight.model"] == "urban2013":
            assert np.all(np.abs(np.log10(up / down)) <= SKY_STEP_URBAN_DEX), key
        else:
            np.testing.assert_allclose(up, down, rtol=1e-6, atol=FLOAT_NOISE_LUX, err_msg=key)


# ------------------------------------------------------------------------------ rasters
DEM_KINDS = ("flat", "step", "spike", "holes", "row", "column", "single", "rough")


def _small_dem(kind, rng):
    ny, nx = {"row": (1, int(rng.integers(2, 12))), "column": (int(rng.integers(2, 12)), 1),
              "single": (1, 1)}.get(kind, (int(rng.integers(2, 12)), int(rng.integers(2, 12))))
    z = np.full((ny, nx), float(rng.uniform(-400.0, 6000.0)))
    if kind == "step":
        z[:, nx // 2:] += rng.uniform(100.0, 3000.0)
        z[ny // 2:, :] += rng.uniform(0.0, 500.0)
    elif kind == "spike":
        z[rng.integers(ny), rng.integers(nx)] += rng.uniform(500.0, 8000.0)
    elif kind == "holes":
        z += rng.normal(0.0, 200.0, z.shape)
        z[rng.random(z.shape) < 0.3] = np.nan
        if not np.isfinite(z).any():
            z.flat[0] = 10.0
    elif kind == "rough":
        z += rng.normal(0.0, 300.0, z.shape).cumsum(axis=0)
    return z


@st.composite
def small_dems(draw):
    kind = draw(st.sampled_from(DEM_KINDS))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    z = _small_dem(kind, rng)
    cell = draw(st.sampled_from((1.0 / 3600, 1.0 / 1200, 1.0 / 120)))
    where = draw(st.sampled_from(("any", "north pole", "south pole", "antimeridian")))
    ny, nx = z.shape
    if where == "north pole":
        north, west = 90.0, float(rng.uniform(-180, 180))
    elif where == "south pole":
        north, west = -90.0 + ny * cell, float(rng.uniform(-180, 180))
    elif where == "antimeridian":
        north, west = float(rng.uniform(-80, 80)), 180.0 - cell * (nx // 2 + 0.5)
    else:
        north, west = float(rng.uniform(-89.0, 89.0)), float(rng.uniform(-180, 180))
    return kind, where, make_dem(z, west_deg=west, north_deg=north, dx_deg=cell, dy_deg=cell, source=f"{kind} {seed}")


def assert_raster_physical(lit, jd, where):
    ch = lit.channels
    valid = lit.terrain.valid
    for name, v in ch.items():
        assert np.all(np.isfinite(v[:, valid])), (where, name)
        assert np.all(np.isnan(v[:, ~valid])), (where, name, "nodata cells must stay NaN")
        assert np.all(v[:, valid] >= 0.0), (where, name, float(np.nanmin(v)))
        if name.endswith(".shadow"):
            assert np.all(v[:, valid] <= 1.0), (where, name)
    ny, nx = lit.terrain.shape
    lat = float(np.broadcast_to(lit.terrain.lat_deg, (ny, nx))[ny // 2, nx // 2])
    lon = float(np.broadcast_to(lit.terrain.lon_deg, (ny, nx))[ny // 2, nx // 2])
    pt = evaluate(lit.plan.scene, jd, np.full(jd.shape, lat), np.full(jd.shape, lon), np.zeros(jd.shape))
    sun_toa, moon_toa, star_toa = _toa_bounds(pt)
    moon_toa = moon_toa * 1.04  # topocentric distance: up to (1 + R_E/d)² brighter than geocentric
    f32 = 1 + 2.0 ** -22
    for t in range(jd.size):
        if "sun.lux" in ch:
            assert np.all(ch["sun.lux"][t][valid] <= pt["sun.extraterrestrial_lux"][t] * f32), where
        if "moon.lux" in ch:
            assert np.all(ch["moon.lux"][t][valid] <= moon_toa[t] * f32 + 1e-9), where
        assert np.all(ch["total.lux"][t][valid] <= (sun_toa[t] + moon_toa[t] + star_toa[t]) * f32 + 1e-3), where


@ci(150)
@given(dem=small_dems(), scene=scenes(raster=True), seed=st.integers(0, 2**32 - 1))
def test_random_small_dems(dem, scene, seed):
    """150 examples × 3 timesteps of random small DEMs through the raster engine."""
    kind, where, da = dem
    preset, options = scene
    options = {k: v for k, v in options.items() if k != "surface.albedo"}  # a raster path is not drawn
    sc = resolve_scene(preset, options)
    jd = np.sort(np.random.default_rng(seed).uniform(JD_1600, JD_2500, 3))
    lit = light_dem(da, sc, jd)
    assert_raster_physical(lit, jd, f"{kind} at {where}, {da.shape}, {preset} {options}, seed={seed}")


# ------------------------------------------------------------------------------ invariance
@ci(40)
@given(seed=st.integers(0, 2**32 - 1), k=st.sampled_from((8, 16, 32)),
       method=st.sampled_from(("horn", "zevenbergen_thorne")))
def test_rotation_invariance(seed, k, method):
    """Rotating a DEM 90° clockwise with the Sun's azimuth +90° rotates lux and shadows.

    Square cells on a local plane (no convergence).  Lux (normals + Eq. 20) at any azimuth;
    sector shadows at the axis and diagonal azimuths (0°, 45°, … where a sweep line runs
    through cell centres, so the two sweeps sample the same points).  Off those azimuths the
    sector horizons are not rotation-exact on rough terrain (see the report of issue 6).
    40 examples × 4 directions.
    """
    from geoillum.terrain import normals_array
    from geoillum.terrain.shadows import horizon_angles, shadow_from_horizons

    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 24))
    z = rng.normal(0.0, 40.0, (n, n)).cumsum(axis=0).cumsum(axis=1)
    cell = 30.0
    zr = np.rot90(z, k=-1)  # clockwise: the north edge becomes the east edge
    kw = dict(dx_m=cell, dy_m=cell, n_sectors=k, max_distance_m=None, curvature=False)
    hz, hzr = horizon_angles(z, **kw), horizon_angles(zr, **kw)
    nrm = normals_array(z, cell, cell, method=method, out_dtype=np.float64)[:3]
    nrmr = normals_array(zr, cell, cell, method=method, out_dtype=np.float64)[:3]

    def lit(normal, azimuth, alt):
        a, b = np.radians(alt), np.radians(azimuth)
        sun = (np.cos(a) * np.sin(b), np.cos(a) * np.cos(b), np.sin(a))
        return surface.lambert_lux(1e5, surface.cos_incidence(normal, sun))

    for q in range(4):
        alt = float(rng.uniform(2.0, 60.0))
        az = float(rng.uniform(0.0, 360.0))
        np.testing.assert_allclose(lit(nrmr, az + 90.0, alt), np.rot90(lit(nrm, az, alt), k=-1), rtol=1e-9, atol=1e-6)
        az = 45.0 * int(rng.integers(0, 8))
        s = shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt)
        sr = shadow_from_horizons(hzr, azimuth_deg=(az + 90.0) % 360.0, altitude_deg=alt)
        assert np.array_equal(sr, np.rot90(s, k=-1)), (az, alt, np.argwhere(sr != np.rot90(s, k=-1))[:5])


@ci(60)
@given(dem=small_dems(), scene=scenes(raster=True), seed=st.integers(0, 2**32 - 1))
def test_split_tile_mosaic_equals_whole(dem, scene, seed):
    """A tile split in two (1-cell halo for the normals) and mosaicked gives the same pixels.

    Per-cell directions and no cast shadows / sky view (their halo is the longest shadow,
    tested in tests/test_shadows.py); 60 examples × 3 timesteps.
    """
    kind, where, da = dem
    if da.shape[1] < 3:
        da = make_dem(np.tile(np.nan_to_num(da.values, nan=5.0), (1, 4)), west_deg=float(da.attrs["transform"][2]),
                      north_deg=float(da.attrs["transform"][5]), dx_deg=da.attrs["transform"][0],
                      dy_deg=-da.attrs["transform"][4])
    preset, options = scene
    options = {k: v for k, v in options.items() if k != "surface.albedo"}
    options.update({"directions": "per_cell", "terrain.shadows": False, "terrain.sky_view": False,
                    "skip_negligible": False})
    sc = resolve_scene(preset, options)
    jd = np.sort(np.random.default_rng(seed).uniform(JD_1600, JD_2500, 3))
    nx = da.shape[1]
    cut = int(np.random.default_rng(seed).integers(1, nx))
    whole = light_dem(da, sc, jd).channels
    left = light_dem(da.isel(x=slice(0, min(cut + 1, nx))), sc, jd).channels
    right_start = max(cut - 1, 0)
    right = light_dem(da.isel(x=slice(right_start, nx)), sc, jd).channels
    for name in ("total.lux", "luminance"):
        mosaic = np.concatenate([left[name][:, :, :cut], right[name][:, :, cut - right_start:]], axis=2)
        np.testing.assert_allclose(mosaic, whole[name], rtol=2e-7, atol=1e-30, err_msg=f"{name} {kind} {where}")
