"""The observer's place on the ellipsoid, lunar parallax, refraction of a direction, and the
azimuth field, against references written outside geoillum (issue 13).

* :func:`geoillum.astro.coordinates.observer_offset_enu_km` against PROJ (``pyproj``, EPSG:4979 →
  EPSG:4978 geodetic → Earth-centred Cartesian on WGS84), rotated into the local
  east-north-up axes by the textbook rotation written out here: to 1 mm.
* :func:`geoillum.astro.coordinates.topocentric`: a body at a known Earth-centred position (the
  Moon's distance, and a near one at 7000 km where parallax is tens of degrees) seen from an
  observer that PROJ places: direction and distance of body − observer, to 1e-12.
* :func:`geoillum.astro.coordinates.refract_enu`: the refracted vector is a unit vector with the
  azimuth kept and the altitude raised by the refraction of Bennett's formula (as written out
  in tests/test_apparent_altitude.py), for vectors that rounding leaves a hair longer than 1
  (straight up and down).
* :func:`geoillum.astro.ephemeris.source_direction`'s ``altitude_deg`` / ``azimuth_deg`` fields (the
  DE421 tests compare its vector): rebuilt into a direction, within the Sun's and the Moon's
  DE421 tolerances of Skyfield's apparent alt/az (tests/data/de421_reference.npz); and the
  default is geocentric (no parallax), which DE421's geocentric Moon tells from topocentric.
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.astro.coordinates import observer_offset_enu_km, refract_enu, topocentric
from geoillum.astro.ephemeris import compute_ephemeris, source_direction

pyproj = pytest.importorskip("pyproj")

from test_apparent_altitude import bennett_deg  # noqa: E402  (Bennett's formula, written out there)
from test_ephemeris_de421 import ref  # noqa: E402,F401  (the DE421 reference file, as a fixture)

MM_KM = 1e-6  #: 1 mm [km]
F32_UNIT_ATOL = 2.0 * float(np.spacing(np.float32(1.0)))  #: two float32 ulps of 1 (2.4e-7) [-]
SUN_MAX_DEG = 0.02  #: tests/test_ephemeris_de421.py SUN_MAX
MOON_TOPO_MAX_DEG = 0.25  #: above test_ephemeris_de421's p99 of 0.20° (a max over 2000 places)
LATS = [-90.0, -89.99, -60.0, -23.4, 0.0, 12.5, 45.0, 71.3, 89.99, 90.0]
HEIGHTS_M = [-430.0, 0.0, 1234.5, 8848.0]


def ecef_km(lat_deg, lon_deg, h_m):
    t = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    lon, lat, h = (np.ascontiguousarray(a, dtype=float) for a in np.broadcast_arrays(lon_deg, lat_deg, h_m))
    x, y, z = t.transform(lon, lat, h)
    return np.stack([np.asarray(x), np.asarray(y), np.asarray(z)]) / 1000.0


def to_enu(vec, lat_deg, lon_deg):
    """Earth-centred Cartesian components → local (east, north, up) at a geodetic place."""
    p, l = np.radians(lat_deg), np.radians(lon_deg)
    x, y, z = vec
    e = -np.sin(l) * x + np.cos(l) * y
    n = -np.sin(p) * np.cos(l) * x - np.sin(p) * np.sin(l) * y + np.cos(p) * z
    u = np.cos(p) * np.cos(l) * x + np.cos(p) * np.sin(l) * y + np.sin(p) * z
    return np.stack([e, n, u])


@pytest.mark.parametrize("lon", [-179.5, 0.0, 33.3, 151.2])
def test_observer_offset_is_the_wgs84_position_in_local_axes(lon):
    lat, h = np.meshgrid(LATS, HEIGHTS_M, indexing="ij")
    want = to_enu(ecef_km(lat, lon, h), lat, lon)
    got = observer_offset_enu_km(lat, h)
    np.testing.assert_allclose(got, want, rtol=0, atol=MM_KM)
    # and what the numbers mean: the geocentre off the vertical by up to ~21 km at 45°
    assert np.abs(got[1]).max() > 21.0 and np.abs(got[1][[0, -1]]).max() < MM_KM


@pytest.mark.parametrize("distance_km", [384400.0, 7000.0])
def test_topocentric_is_the_direction_of_body_minus_observer(distance_km):
    rng = np.random.default_rng(40)
    n = 400
    lat = rng.uniform(-90.0, 90.0, n)
    lat[:4] = [90.0, -90.0, 0.0, 45.0]
    lon = rng.uniform(-180.0, 180.0, n)
    h = rng.uniform(-400.0, 9000.0, n)
    body_dir = rng.normal(size=(3, n))
    body_dir /= np.linalg.norm(body_dir, axis=0)
    body = body_dir * distance_km  # Earth-centred position of the body [km]
    obs = ecef_km(lat, lon, h)
    rel = body - obs
    want_dist = np.linalg.norm(rel, axis=0)
    want = to_enu(rel / want_dist, lat, lon)
    geo = to_enu(body_dir, lat, lon)  # the geocentric direction, in the observer's axes
    got, got_dist = topocentric(tuple(geo), np.full(n, distance_km), lat, h)
    np.testing.assert_allclose(np.stack(got), want, rtol=0, atol=1e-12 * distance_km / 7000.0 + 1e-12)
    np.testing.assert_allclose(got_dist, want_dist, rtol=1e-12)
    # the parallax is not small here: up to ~1° for the Moon, tens of degrees at 7000 km
    sep = np.degrees(np.arccos(np.clip(np.sum(np.stack(got) * geo, axis=0), -1, 1)))
    assert sep.max() > (0.9 if distance_km > 1e5 else 30.0)


def test_refract_enu_keeps_the_azimuth_and_a_unit_vector_and_raises_by_the_refraction():
    rng = np.random.default_rng(7)
    alt = np.concatenate([rng.uniform(-0.99, 89.0, 300), [0.0, 5.0, 30.0]])
    az = np.concatenate([rng.uniform(0.0, 360.0, 300), [0.0, 90.0, 225.0]])
    a, z = np.radians(alt), np.radians(az)
    enu = (np.cos(a) * np.sin(z), np.cos(a) * np.cos(z), np.sin(a))
    (e, n, u), alt_app = refract_enu(enu, model="bennett")
    np.testing.assert_allclose(e * e + n * n + u * u, 1.0, atol=1e-12)
    dz = (np.degrees(np.arctan2(e, n)) - az + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(dz, 0.0, atol=1e-9)
    np.testing.assert_allclose(alt_app, alt + bennett_deg(alt), atol=1e-6)
    np.testing.assert_allclose(np.degrees(np.arcsin(u)), alt_app, atol=1e-9)
    assert np.all(alt_app - alt > 0.0)  # raised, by more than a minute of arc below 40°
    assert np.all((alt_app - alt)[alt < 40.0] > 1.0 / 60.0)


def test_vectors_a_hair_longer_than_one_stay_finite():
    """Normalised vectors can come out an ulp longer than 1: straight up and straight down."""
    one = np.nextafter(1.0, 2.0)
    enu = (np.array([0.0, 0.0]), np.array([0.0, 0.0]), np.array([one, -one]))
    (e, n, u), alt_app = refract_enu(enu, model="bennett")
    assert np.all(np.isfinite(alt_app)) and np.all(np.isfinite(u))
    assert alt_app[0] == pytest.approx(90.0, abs=1e-9) and alt_app[1] == pytest.approx(-90.0, abs=1e-9)


def _sep_deg(alt1, az1, alt2, az2):
    a1, a2, z1, z2 = map(np.radians, (alt1, alt2, az1, az2))
    c = np.sin(a1) * np.sin(a2) + np.cos(a1) * np.cos(a2) * np.cos(z1 - z2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def test_altitude_and_azimuth_fields_point_where_de421_does(ref):
    eph = compute_ephemeris(ref["jd_ut1"])
    sun = source_direction(eph, "sun", ref["lat"], ref["lon"], ref["elevation_m"])
    s = _sep_deg(sun.altitude_deg, sun.azimuth_deg, ref["sun_alt_app"], ref["sun_az_app"])
    assert s.max() <= SUN_MAX_DEG, s.max()
    assert np.all((sun.azimuth_deg >= 0.0) & (sun.azimuth_deg < 360.0))
    moon = source_direction(eph, "moon", ref["lat"], ref["lon"], ref["elevation_m"], parallax=True)
    keys = [k for k in ref if k.startswith("moon_alt")]
    alt_key = "moon_alt_app" if "moon_alt_app" in ref else keys[0]
    az_key = alt_key.replace("alt", "az")
    m = _sep_deg(moon.altitude_deg, moon.azimuth_deg, ref[alt_key], ref[az_key])
    assert np.percentile(m, 99) <= 0.20 and m.max() <= MOON_TOPO_MAX_DEG, (np.percentile(m, 99), m.max())
    # the sample spans all quadrants, so a swapped atan2 argument cannot pass
    assert np.histogram(sun.azimuth_deg, bins=4, range=(0, 360))[0].min() > len(s) // 10


def test_the_default_direction_is_geocentric(ref):
    """``parallax`` is off unless asked: the Moon's default direction matches DE421's geocentric
    one, and parallax moves it by the ~0.9° median horizontal parallax."""
    eph = compute_ephemeris(ref["jd_ut1"])
    default = source_direction(eph, "moon", ref["lat"], ref["lon"], ref["elevation_m"])
    topo = source_direction(eph, "moon", ref["lat"], ref["lon"], ref["elevation_m"], parallax=True)
    moved = _sep_deg(default.altitude_deg, default.azimuth_deg, topo.altitude_deg, topo.azimuth_deg)
    assert np.median(moved) > 0.5
    assert np.allclose(default.distance_km, eph.moon_distance_km)


def test_enu_to_altaz_is_the_altitude_and_the_clockwise_azimuth_of_the_vector():
    """Altitude = asin(up) of a unit vector, azimuth = atan2(east, north) in [0, 360), at any length."""
    from geoillum.astro.coordinates import enu_to_altaz

    rng = np.random.default_rng(11)
    alt = rng.uniform(-90.0, 90.0, 500)
    az = rng.uniform(0.0, 360.0, 500)
    a, z = np.radians(alt), np.radians(az)
    scale = rng.uniform(0.1, 10.0, 500)  # the direction does not depend on the length
    enu = (scale * np.cos(a) * np.sin(z), scale * np.cos(a) * np.cos(z), scale * np.sin(a))
    got_alt, got_az = enu_to_altaz(enu)
    np.testing.assert_allclose(got_alt, alt, atol=1e-9)
    np.testing.assert_allclose((got_az - az + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
    assert np.all((got_az >= 0.0) & (got_az < 360.0))


def test_local_sky_is_source_direction_for_both_with_the_same_options(ref):
    """local_sky passes the place, the elevation and the options on: parallax from 0 and 8 km up."""
    from geoillum.astro.ephemeris import local_sky

    eph = compute_ephemeris(ref["jd_ut1"][:200])
    lat, lon = ref["lat"][:200], ref["lon"][:200]
    for kw in ({}, {"parallax": True}, {"parallax": True, "refraction": "bennett"}):
        for h in (0.0, 8000.0):
            sky = local_sky(eph, lat, lon, h, **kw)
            for name in ("sun", "moon"):
                want = source_direction(eph, name, lat, lon, h, **kw)
                got = getattr(sky, name)
                np.testing.assert_array_equal(got.altitude_deg, want.altitude_deg, err_msg=f"{name} {kw} {h}")
                np.testing.assert_array_equal(got.azimuth_deg, want.azimuth_deg, err_msg=f"{name} {kw} {h}")
    # and the elevation does move the Moon when parallax is on (by ~h/τ = 8/384400 rad ≈ 0.001°)
    lo = local_sky(eph, lat, lon, 0.0, parallax=True).moon.altitude_deg
    hi = local_sky(eph, lat, lon, 8000.0, parallax=True).moon.altitude_deg
    assert np.abs(hi - lo).max() > 5e-4


def test_the_defaults_are_sea_level_and_bennett():
    """Omitted elevation is 0 m (the WGS84 ellipsoid, PROJ's h = 0); omitted refraction model is Bennett's."""
    from geoillum.astro.coordinates import refraction_deg
    from geoillum.astro.ephemeris import local_sky

    lat = np.array(LATS)
    want = to_enu(ecef_km(lat, 10.0, 0.0), lat, 10.0)
    np.testing.assert_allclose(observer_offset_enu_km(lat), want, rtol=0, atol=MM_KM)
    body = np.array([[0.3], [0.4], [np.sqrt(1 - 0.25)]]) * np.ones((3, lat.size)) * 384400.0
    rel = body - ecef_km(lat, 10.0, 0.0)
    geo = to_enu(body / 384400.0, lat, 10.0)
    got, dist = topocentric(tuple(geo), np.full(lat.size, 384400.0), lat)
    np.testing.assert_allclose(dist, np.linalg.norm(rel, axis=0), rtol=1e-13)
    h = np.linspace(-0.9, 80.0, 50)
    np.testing.assert_allclose(refraction_deg(h), bennett_deg(h), atol=1e-6)
    eph = compute_ephemeris(np.linspace(2451545.0, 2451575.0, lat.size))
    for kw in ({"parallax": True}, {}):
        d0 = source_direction(eph, "moon", lat, 10.0, **kw)
        d1 = source_direction(eph, "moon", lat, 10.0, 0.0, **kw)
        np.testing.assert_array_equal(d0.altitude_deg, d1.altitude_deg)
        np.testing.assert_array_equal(local_sky(eph, lat, 10.0, **kw).moon.altitude_deg, d1.altitude_deg)


def test_enu_array_stacks_the_broadcast_components():
    from geoillum.astro.coordinates import enu_array

    e, n, u = np.array([[1.0], [2.0]]), np.array([3.0, 4.0, 5.0]), np.float64(6.0)
    got = enu_array((e, n, u))
    assert got.shape == (3, 2, 3)
    np.testing.assert_array_equal(got[0], np.broadcast_to(e, (2, 3)))
    np.testing.assert_array_equal(got[1], np.broadcast_to(n, (2, 3)))
    np.testing.assert_array_equal(got[2], np.full((2, 3), 6.0))


def test_parallax_in_source_direction_is_body_minus_observer_by_proj():
    """source_direction(parallax=True) for the Moon: its geocentric direction times its distance,
    less the observer that PROJ places (EPSG:4979 → 4978), seen in the local axes (to 1e-10)."""
    rng = np.random.default_rng(3)
    n = 300
    jd = rng.uniform(2433282.5, 2469807.5, n)
    lat = rng.uniform(-89.0, 89.0, n)
    lat[:3] = [60.0, -45.0, 0.0]
    lon = rng.uniform(-180.0, 180.0, n)
    h = rng.uniform(0.0, 8000.0, n)
    eph = compute_ephemeris(jd)
    geo = np.stack(source_direction(eph, "moon", lat, lon, h).enu)
    p, l = np.radians(lat), np.radians(lon)
    # local (e, n, u) → Earth-centred: the transpose of to_enu's rotation
    x = -np.sin(l) * geo[0] - np.sin(p) * np.cos(l) * geo[1] + np.cos(p) * np.cos(l) * geo[2]
    y = np.cos(l) * geo[0] - np.sin(p) * np.sin(l) * geo[1] + np.cos(p) * np.sin(l) * geo[2]
    z = np.cos(p) * geo[1] + np.sin(p) * geo[2]
    rel = np.stack([x, y, z]) * eph.moon_distance_km - ecef_km(lat, lon, h)
    dist = np.linalg.norm(rel, axis=0)
    want = to_enu(rel / dist, lat, lon)
    topo = source_direction(eph, "moon", lat, lon, h, parallax=True)
    np.testing.assert_allclose(np.stack(topo.enu), want, rtol=0, atol=1e-10)
    np.testing.assert_allclose(topo.distance_km, dist, rtol=1e-12)


def test_the_sun_has_no_distance_and_azimuth_false_skips_it():
    eph = compute_ephemeris(np.array([2451545.0, 2460000.0]))
    sun = source_direction(eph, "sun", 45.0, 7.0)
    assert sun.distance_km is None
    assert source_direction(eph, "moon", 45.0, 7.0).distance_km is not None
    assert source_direction(eph, "sun", 45.0, 7.0, azimuth=False).azimuth_deg is None
    assert sun.azimuth_deg is not None


def test_float32_directions_keep_float32_products_within_their_precision():
    """dtype=np.float32 (raster layers): the per-cell unit vector in float32, within two float32 ulps of 1 of float64."""
    eph = compute_ephemeris(np.array([2451545.3]))
    lat = np.linspace(-80.0, 80.0, 9)[:, None]
    lon = np.linspace(-170.0, 170.0, 7)[None, :]
    d32 = source_direction(eph, "sun", lat, lon, dtype=np.float32)
    d64 = source_direction(eph, "sun", lat, lon)
    assert all(np.asarray(c).dtype == np.float32 for c in d32.enu)
    for a, b in zip(d32.enu, d64.enu):
        np.testing.assert_allclose(np.broadcast_to(a, (9, 7)), np.broadcast_to(b, (9, 7)), rtol=0, atol=F32_UNIT_ATOL)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_a_source_at_the_nadir_or_the_zenith_has_a_finite_altitude(dtype):
    """The up component of a source straight below or above rounds to ±(1 + an ulp) at most places
    (in float64 and in float32): the altitude is still ±90°, not NaN."""
    import dataclasses

    lat = np.linspace(-89.9, 89.9, 2001)
    base = compute_ephemeris(np.full(lat.size, 2451545.0))
    for dec, want in ((-lat, -90.0), (lat, 90.0)):
        ra = np.full(lat.size, np.pi if want < 0 else 0.0)  # hour angle 180° (nadir) or 0° (zenith) at GMST 0, lon 0
        eph = dataclasses.replace(base, sun_ra_rad=ra, sun_dec_rad=np.radians(dec), gmst_rad=np.zeros(lat.size))
        d = source_direction(eph, "sun", lat, 0.0, dtype=dtype)
        assert np.abs(np.asarray(d.enu[2], dtype=np.float64)).max() > 1.0  # the case this guards
        assert np.all(np.isfinite(d.altitude_deg)) and np.all(np.isfinite(d.true_altitude_deg))
        np.testing.assert_allclose(d.altitude_deg, want, atol=0.05)
