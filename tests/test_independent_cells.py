"""The raster engine, cell by cell, against the paper's equations written out here.

The older raster-vs-point check (test_accuracy.py, flat ground) runs geoillum's own chain on
both sides, so a wiring bug they share passes.  Here nothing on the reference side is
geoillum's: for every interior cell of a real DEM file (tests/synthetic_dems.py: a geographic
tile at 60.5°N, a UTM tile 4.5° east of its central meridian, where grid north is 4° off true
north), at several instants,

* the **normal** is Horn's 3×3 stencil (1-2-1 weights; each row's and column's own spacing)
  taken with ground distances and azimuths from pyproj.Geod between the neighbouring cell
  centres, so the grid's true-north rotation comes from geodesics, not from PROJ's factors;
* the **Sun and Moon directions**, the Moon's **distance** and **phase angle** come from JPL
  DE421 through Skyfield (apparent places; topocentric for the Sun and for the Moon with
  parallax on, the geocentric direction where the paper has no parallax);
* the light follows MODEL-NOTES: Eq. 9/10 (day of year N), Eq. 11–13 (Moon, C = 0.072), Eq. 14
  (stars at the zenith), Eq. 15 with Table 1 / Eq. 16, or Eq. 17–19 with Eq. 18, Eq. 20
  (Lambert), Eq. 21 (luminance, K = 1).

Tolerance: the model's own ephemeris is only as good as MODEL-NOTES says (Sun 0.017°, Moon
0.17° — tests/test_ephemeris_de421.py holds 0.02° / 0.2°; phase angle 0.19°; distance 0.5 %).
So each reference value is an interval: the light for every source direction within that many
degrees of DE421's (|Δ cos θ| ≤ δ and |Δα| ≤ δ for a turn of δ rad) and every phase and
distance within theirs, widened by float32 rounding.  The interval is narrow (≈ 0.1 % for the
Sun) next to what a wiring bug does (a sign, a swapped axis, a convergence the wrong way, the
wrong row's spacing: percent to tens of percent).
"""
from __future__ import annotations

import datetime as _dt
import math
import warnings

import numpy as np
import pyproj
import pytest

import synthetic_dems as sd
from geoillum.accuracy.harness import light_dem
from geoillum.config.scene import resolve_scene
from geoillum.terrain import open_dem

skyfield_api = pytest.importorskip("skyfield.api")
skyfield_data = pytest.importorskip("skyfield_data")
from skyfield import almanac  # noqa: E402

GEOD = pyproj.Geod(ellps="WGS84")
SUN_DIR_DEG = 0.02  #: paper Sun vs DE421 apparent (MODEL-NOTES 0.017°)
MOON_DIR_DEG = 0.20  #: paper Moon vs DE421, geocentric or topocentric with parallax (MODEL-NOTES 0.17°)
PHASE_DEG = 0.19  #: Sun + Moon direction accuracy (tests/test_ephemeris_de421.PHASE_MAX)
MOON_DISTANCE_REL = 0.005  #: Eq. 5's truncated parallax series vs DE421 (test_ephemeris_de421)
F32_REL = 1e-6  #: float32 rasters and float32 per-cell direction products (3e-6°)
ARCSEC = 1.0 / 3600.0

# ------------------------------------------------------------------ the paper, written out
E_SC, ECC = 127500.0, 0.01672  # Eq. 9 [lux], [-]
R_MOON_KM = 1737.4
E_STARS_TOA = 0.00022 / math.exp(-0.21)  # Eq. 14 = 0.0002714 lux


def julian_date(iso: str) -> float:
    t = _dt.datetime.fromisoformat(iso.replace("Z", "+00:00"))
    return 2440587.5 + t.timestamp() / 86400.0  # JD of 1970-01-01T00:00Z + days


def day_of_year(iso: str) -> float:
    """N of Eq. 9/10: 1.0 at 00:00 UTC on 1 January, a real number."""
    t = _dt.datetime.fromisoformat(iso.replace("Z", "+00:00"))
    return 1.0 + (t - _dt.datetime(t.year, 1, 1, tzinfo=_dt.timezone.utc)).total_seconds() / 86400.0


def sun_toa(n_day, model):
    c = math.cos(2 * math.pi * (n_day - 2) / 365.2)
    if model == "eq9":
        return E_SC * (1 + ECC * c) ** 2 / (1 - ECC ** 2)
    return E_SC * (1 + 0.034 * c)  # Eq. 10


def _f(x):
    x = np.clip(x, 1e-4, np.pi - 1e-4)
    return 1 - np.sin(x / 2) * np.tan(x / 2) * np.log(1 / np.tan(x / 4))


def moon_toa(phi, tau_km):
    """Eq. 11–13 (MODEL-NOTES: clamped φ, C = 0.072 the Moon's albedo, τ in km)."""
    phi = np.clip(phi, 1e-4, np.pi - 1e-4)
    phi_d = np.degrees(phi)
    o_ef = np.where(phi_d <= 7, 1.27 - 0.045 * (np.abs(phi_d) - 1), 1.0)
    return 683 * (2 / 3) * o_ef * 0.072 * (R_MOON_KM / tau_km) ** 2 * (0.095 * _f(np.pi - phi) + 1300 * _f(phi))


def extinction_coefficient(scene):
    if scene["atmosphere.model"] == "simple":
        return {"clear": 0.21, "partly-cloudy": 0.80}[scene["atmosphere.sky"]]  # Table 1
    vr = scene["atmosphere.visibility_km"]
    to = 0.26 * math.log10(vr + 0.5) / math.log10(4)  # Eq. 19
    tt = 2 ** (-2.3 * math.log(to)) if to > 0.03 else 2 ** (-2.3 * math.log(0.03))
    turb = max(tt, 1.75)
    return (0.04608 * turb - 0.04586) * 0.555 ** -1.3 + 0.008735 * 0.555 ** -4.08 + 0.02975  # Eq. 17


def transmission(alt_rad, scene, c):
    """exp(−C m) (Eq. 15) with Eq. 16 (simple) or Eq. 18 (turbidity); 0 at or below the horizon."""
    a = np.asarray(alt_rad, dtype=np.float64)
    up = a > 0
    s = np.sin(np.where(up, a, 1.0))
    if scene["atmosphere.model"] == "simple":
        m = 1.0 / s  # Eq. 16
    else:
        m = 1.0 / (s + 0.15 * (np.degrees(np.where(up, a, 1.0)) + 3.885) ** -1.253)  # Eq. 18 (α_deg > −1)
    return np.where(up, np.exp(-c * m), 0.0)


# ------------------------------------------------------------------ normals, by Horn, from geodesics
def horn_normals(lon, lat, z):
    """Unit normals (east, north, up) of the interior cells, shape (3, ny-2, nx-2)."""
    z = np.asarray(z, dtype=np.float64)
    ny, nx = z.shape

    def dist_az(i0, j0, i1, j1):  # from cells (i0, j0) to (i1, j1): distance, azimuth at the midpoint
        az12, az21, s = GEOD.inv(lon[i0, j0], lat[i0, j0], lon[i1, j1], lat[i1, j1])
        mid = np.degrees(np.angle(np.exp(1j * np.radians(az12)) + np.exp(1j * np.radians(az21 + 180.0))))
        return s, mid

    I, J = np.mgrid[1:ny - 1, 1:nx - 1]
    gx = 0.0
    for di, w in ((-1, 1.0), (0, 2.0), (1, 1.0)):  # d z / d(grid +x), each row with its own spacing
        s, _ = dist_az(I + di, J - 1, I + di, J + 1)
        gx = gx + w * (z[I + di, J + 1] - z[I + di, J - 1]) / s
    gx = gx / 4.0
    gy = 0.0
    for dj, w in ((-1, 1.0), (0, 2.0), (1, 1.0)):  # d z / d(grid north = row − 1)
        s, _ = dist_az(I + 1, J + dj, I - 1, J + dj)
        gy = gy + w * (z[I - 1, J + dj] - z[I + 1, J + dj]) / s
    gy = gy / 4.0
    _, ax = dist_az(I, J - 1, I, J + 1)  # true azimuths of the grid axes at the cell
    _, ay = dist_az(I + 1, J, I - 1, J)
    ax, ay = np.radians(ax), np.radians(ay)
    # dz/ds along azimuth A = g_e sin A + g_n cos A, for both axes: solve for (g_e, g_n)
    det = np.sin(ax) * np.cos(ay) - np.cos(ax) * np.sin(ay)
    ge = (gx * np.cos(ay) - gy * np.cos(ax)) / det
    gn = (gy * np.sin(ax) - gx * np.sin(ay)) / det
    n = np.stack([-ge, -gn, np.ones_like(ge)])
    return n / np.linalg.norm(n, axis=0)


# ------------------------------------------------------------------ DE421
@pytest.fixture(scope="module")
def de421():
    with warnings.catch_warnings():  # "finals2000A.all has expired": the built-in ΔT is used
        warnings.simplefilter("ignore")
        load = skyfield_api.Loader(skyfield_data.get_skyfield_data_path())
        eph = load("de421.bsp")
        ts = load.timescale(builtin=True)
    return eph, ts


def sky_reference(de421, jd, lat, lon, elev, *, parallax):
    """DE421 at cells (1-D arrays) at one UT1 instant: Sun and Moon ENU unit vectors, the Moon's
    distance [km] (topocentric with parallax, else geocentric) and the phase angle [rad]."""
    eph, ts = de421
    t = ts.ut1_jd(np.full(lat.shape, jd))
    place = skyfield_api.wgs84.latlon(lat, lon, elevation_m=elev)
    obs = (eph["earth"] + place).at(t)

    def enu(pos):
        north, east, up = pos.frame_xyz(place).au
        v = np.stack([east, north, up])
        return v / np.linalg.norm(v, axis=0)

    sun = enu(obs.observe(eph["sun"]).apparent())
    if parallax:
        m = obs.observe(eph["moon"]).apparent()
    else:
        m = eph["earth"].at(t).observe(eph["moon"]).apparent()  # geocentric, turned into the local axes
    phase = almanac.phase_angle(eph, "moon", ts.ut1_jd(jd)).radians
    return sun, enu(m), m.distance().km, float(phase)


def reference_intervals(scene, de421, iso, lat, lon, elev, normal):
    """(lo, hi) per source and for the total, for cells given as 1-D arrays; ``normal`` (3, n)."""
    jd, n_day = julian_date(iso), day_of_year(iso)
    c = extinction_coefficient(scene)
    sun, moon, dist, phase = sky_reference(de421, jd, lat, lon, elev, parallax=scene["moon.parallax"])
    out = {}
    for name, u, delta_deg, toa in (
        ("sun", sun, SUN_DIR_DEG, None), ("moon", moon, MOON_DIR_DEG, None)):
        d = math.radians(delta_deg)
        alt = np.arcsin(np.clip(u[2], -1, 1))
        cos_t = np.sum(normal * u, axis=0)  # Eq. 20
        if name == "sun":
            e_lo = e_hi = sun_toa(n_day, scene["sun.distance"])
        else:
            dp, dr = math.radians(PHASE_DEG), MOON_DISTANCE_REL
            grid = [moon_toa(phase + a, dist * (1 + b)) for a in (-dp, 0, dp) for b in (-dr, 0, dr)]
            e_lo, e_hi = np.min(grid, axis=0), np.max(grid, axis=0)
        lo = e_lo * transmission(alt - d, scene, c) * np.maximum(cos_t - d, 0.0)
        hi = e_hi * transmission(alt + d, scene, c) * np.maximum(cos_t + d, 0.0)
        out[name] = (lo, hi, alt)
    # Eq. 14: a source at the zenith through the same atmosphere; MODEL-NOTES says "air mass 1",
    # Eq. 18 gives 0.9995 there: both readings are accepted
    t_zen = transmission(np.full(lat.shape, math.pi / 2), scene, c)
    t_one = math.exp(-c)
    up = np.maximum(normal[2], 0.0)
    out["stars"] = (E_STARS_TOA * np.minimum(t_zen, t_one) * up, E_STARS_TOA * np.maximum(t_zen, t_one) * up, None)
    out["total"] = (sum(out[k][0] for k in ("sun", "moon", "stars")), sum(out[k][1] for k in ("sun", "moon", "stars")),
                    None)
    return out


def _inside(got, lo, hi, what):
    lo_ok = got >= lo * (1 - F32_REL) - 1e-12
    hi_ok = got <= hi * (1 + F32_REL) + 1e-12
    bad = ~(lo_ok & hi_ok)
    assert not bad.any(), f"{what}: {np.count_nonzero(bad)} cells outside, e.g. got {got[bad][:3]} " \
                          f"not in [{lo[bad][:3]}, {hi[bad][:3]}]"


CASES = {
    # geographic 3" tile at 60.5°N, the paper preset (Table 1, Eq. 16, Eq. 9, geocentric Moon)
    "geographic-undeger2009": dict(
        kind="geographic", options={"skip_negligible": False},
        times=["2026-05-22T14:00:00Z", "2026-03-24T10:00:00Z", "2026-03-26T21:00:00Z"]),
    # UTM 50 m tile at 62°N, 13.5°E (zone 32: convergence −4°): Eq. 17–19 + Eq. 18, Eq. 10, parallax
    "utm-turbidity-parallax": dict(
        kind="utm", options={"skip_negligible": False, "atmosphere.model": "turbidity",
                             "atmosphere.visibility_km": 10.0, "sun.distance": "eq10", "moon.parallax": True},
        times=["2026-05-22T14:00:00Z", "2026-06-09T07:00:00Z", "2026-01-29T20:00:00Z"]),
}


def _tile(tmp_path, kind):
    z = sd.terrain(10, 12, seed=21 if kind == "geographic" else 22)
    if kind == "geographic":
        d = 3.0 * ARCSEC
        path = sd.geographic_tile(tmp_path / "geo.tif", z, west_deg=10.5, north_deg=60.5, cell_deg=d)
        lon1 = 10.5 + d * (np.arange(12) + 0.5)
        lat1 = 60.5 - d * (np.arange(10) + 0.5)
        lon, lat = np.meshgrid(lon1, lat1)
    else:
        path = sd.utm_tile(tmp_path / "utm.tif", z, lon_deg=13.5, lat_deg=62.0, cell_m=50.0)
        import rasterio

        with rasterio.open(path) as src:
            tr = src.transform
        x = tr.c + tr.a * (np.arange(12) + 0.5)
        y = tr.f + tr.e * (np.arange(10) + 0.5)
        xx, yy = np.meshgrid(x, y)
        lon, lat = pyproj.Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True).transform(xx, yy)
    return path, z, lon, lat


@pytest.mark.parametrize("case", sorted(CASES))
def test_cells_match_the_paper_evaluated_independently(tmp_path, de421, case):
    spec = CASES[case]
    path, z, lon, lat = _tile(tmp_path, spec["kind"])
    scene = resolve_scene("undeger2009", spec["options"])
    jd = np.array([julian_date(t) for t in spec["times"]])
    lit = light_dem(open_dem(path), scene, jd)
    normal = horn_normals(lon, lat, z).reshape(3, -1)
    inner = (slice(1, -1), slice(1, -1))
    ilat, ilon, iz = (a[inner].ravel() for a in (lat, lon, z.astype(np.float64)))
    seen = {"sun": 0, "moon": 0}
    widths = []
    for k, iso in enumerate(spec["times"]):
        ref = reference_intervals(scene, de421, iso, ilat, ilon, iz, normal)
        for src in ("sun", "moon", "stars", "total"):
            channel = "total.lux" if src == "total" else f"{src}.lux"
            got = lit.channels[channel][k][inner].ravel().astype(np.float64)
            lo, hi, alt = ref[src]
            _inside(got, lo, hi, f"{case} {iso} {channel}")
            if src in seen and np.median(hi) > 0:
                seen[src] += 1
            if src == "sun" and np.min(alt) > math.radians(10):
                lit_cells = lo > 0
                widths.append(np.median(((hi - lo) / (hi + lo))[lit_cells]))
        lum = lit.channels["luminance"][k][inner].ravel().astype(np.float64)
        _inside(lum, ref["total"][0] / math.pi, ref["total"][1] / math.pi, f"{case} {iso} luminance")  # Eq. 21, K = 1
    assert seen["sun"] >= 2 and seen["moon"] >= 2, seen  # every source was really up and lit
    assert widths and max(widths) < 2e-3, widths  # and the Sun's reference is sharp (≈ 0.1 %)


def test_the_reference_normals_see_the_convergence(tmp_path):
    """On the UTM tile the geodesic Horn normals point 4° away from grid-axis normals, by the
    meridian convergence (spherical closed form tan γ = tan Δλ sin φ): the reference does not
    take the grid's axes for east and north."""
    path, z, lon, lat = _tile(tmp_path, "utm")
    n = horn_normals(lon, lat, z)
    z = z.astype(np.float64)
    g_x = ((z[:-2, 2:] + 2 * z[1:-1, 2:] + z[2:, 2:]) - (z[:-2, :-2] + 2 * z[1:-1, :-2] + z[2:, :-2])) / 8
    g_y = ((z[:-2, :-2] + 2 * z[:-2, 1:-1] + z[:-2, 2:]) - (z[2:, :-2] + 2 * z[2:, 1:-1] + z[2:, 2:])) / 8
    az_true = np.degrees(np.arctan2(n[0], n[1]))  # downslope (the normal leans that way), from true north
    az_grid = np.degrees(np.arctan2(-g_x, -g_y))  # downslope, clockwise from grid north
    turn = (az_true - az_grid + 180.0) % 360.0 - 180.0
    ilon, ilat = lon[1:-1, 1:-1], lat[1:-1, 1:-1]
    gamma = np.degrees(np.arctan(np.tan(np.radians(ilon - 9.0)) * np.sin(np.radians(ilat))))
    np.testing.assert_allclose(turn, gamma, rtol=0, atol=0.02)
    assert gamma.min() > 3.9
