"""Horizon angles and sky-view factor (issue 5): analytic cases, search distance, curvature."""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.terrain.shadows import EARTH_RADIUS_M, horizon_along, horizon_angles, sky_view_factor

from conftest import DEG

RAD = math.pi / 180.0
ANGLE_TOL = 1e-4 * DEG  # float32 output
SVF_TOL = 2e-3


def test_layout_sector_azimuths():
    # a wall north of the cell is seen in sector 0 only, east in sector K/4, ...
    z = np.zeros((41, 41))
    z[5, 20] = 100.0  # north
    z[20, 35] = 100.0  # east
    hz = horizon_angles(z, dx_m=10.0, dy_m=10.0, n_sectors=8, max_distance_m=None, curvature=False)
    assert hz.shape == (8, 41, 41) and hz.dtype == np.float32
    assert hz[0, 20, 20] == pytest.approx(math.atan(100.0 / 150.0), abs=ANGLE_TOL * RAD)
    assert hz[2, 20, 20] == pytest.approx(math.atan(100.0 / 150.0), abs=ANGLE_TOL * RAD)
    assert hz[4, 20, 20] == 0.0 and hz[6, 20, 20] == 0.0  # flat south and west


def test_wall_and_cone_horizons_exact():
    # cone of height H: from a plain cell at distance r the apex is at atan(H / r)
    n, cell, hgt, r0 = 161, 10.0, 300.0, 400.0
    yy, xx = np.mgrid[0:n, 0:n]
    c = n // 2
    z = np.maximum(0.0, hgt * (1 - np.hypot(yy - c, xx - c) * cell / r0))
    hz = horizon_angles(z, dx_m=cell, dy_m=cell, n_sectors=8, max_distance_m=None, curvature=False)
    for k, (di, dj) in enumerate([(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)]):
        # cell 60 steps away from the apex, looking back at it along sector k
        i, j = c + 60 * di, c + 60 * dj
        r = 60 * cell * math.hypot(di, dj)
        assert hz[k, i, j] == pytest.approx(math.atan(hgt / r), abs=ANGLE_TOL * RAD), k


def test_curvature_drop():
    # a 1000 m peak 50 km east (100 m cells): apparent horizon atan((h - d^2/2R) / d)
    z = np.zeros((3, 520))
    z[:, 510] = 1000.0
    d = 500 * 100.0
    h = horizon_along(z, dx_m=100.0, dy_m=100.0, azimuth_deg=90.0)
    assert h[1, 10] == pytest.approx(math.atan((1000.0 - d * d / (2 * EARTH_RADIUS_M)) / d), rel=1e-5)
    hf = horizon_along(z, dx_m=100.0, dy_m=100.0, azimuth_deg=90.0, curvature=False)
    assert hf[1, 10] == pytest.approx(math.atan(1000.0 / d), rel=1e-5)
    # a flat sea: negative horizon with curvature, exactly 0 without
    flat = np.zeros((30, 30))
    hc = horizon_angles(flat, dx_m=90.0, dy_m=90.0, n_sectors=16)
    assert np.all(hc[:, 5:-5, 5:-5] < 0) and np.all(hc[:, 5:-5, 5:-5] > -1e-4)
    assert np.all(horizon_angles(flat, dx_m=90.0, dy_m=90.0, n_sectors=16, curvature=False)[:, 5:-5, 5:-5] == 0)


@pytest.mark.parametrize("dmax", [1000.0, 2500.0, 7000.0, None])
def test_search_distance_matches_brute_force(dmax):
    # along a row (azimuth 90) the horizon is a 1-D maximum: check the D window exactly
    rng = np.random.default_rng(7)
    n = 400
    prof = np.cumsum(rng.normal(0, 8.0, n)) + 300 * np.sin(np.arange(n) / 23.0)
    z = np.tile(prof, (3, 1))
    cell = 30.0
    h = horizon_along(z, dx_m=cell, dy_m=cell, azimuth_deg=90.0, max_distance_m=dmax, curvature=False)[1]
    lim = np.inf if dmax is None else dmax
    ref = np.full(n, -np.pi / 2)
    for i in range(n):
        d = (np.arange(i + 1, n) - i) * cell
        ok = d <= lim + 1e-6
        if ok.any():
            ref[i] = math.atan(np.max((prof[i + 1:][ok] - prof[i]) / d[ok]))
    np.testing.assert_allclose(h, ref, atol=ANGLE_TOL * RAD)


@pytest.mark.parametrize("shape", ["rough", "convex"])
@pytest.mark.parametrize("dmax,curv", [(1500.0, False), (4000.0, True), (None, True)])
def test_opposite_sectors_match_brute_force_both_ways(dmax, curv, shape):
    # horizon_angles sweeps sectors k and k + K/2 together (one set of hulls per block, the
    # line and its mirror image); along a row both are 1-D maxima over the D window, with
    # nodata samples excluded: check east and west exactly, over many blocks of length D.
    # On the convex profile the farthest sample in the window is the horizon, so a window
    # edge off by one sample shows (D = 4 km is not a multiple of the 30 m step: the block
    # ends fall at varying offsets)
    rng = np.random.default_rng(11)
    n, cell = 900, 30.0
    if shape == "rough":
        prof = np.cumsum(rng.normal(0, 8.0, n)) + 300 * np.sin(np.arange(n) / 23.0)
    else:
        prof = 0.05 * (np.arange(n) - n / 2.0) ** 2
    prof[rng.random(n) < 0.02] = np.nan
    z = np.tile(prof, (3, 1))
    hz = horizon_angles(z, dx_m=cell, dy_m=cell, n_sectors=4, max_distance_m=dmax, curvature=curv)
    lim = np.inf if dmax is None else dmax
    drop = 0.5 / EARTH_RADIUS_M if curv else 0.0
    for k, sign in ((1, 1), (3, -1)):  # east, west
        ref = np.full(n, -np.pi / 2)
        for i in range(n):
            if np.isnan(prof[i]):
                ref[i] = np.nan
                continue
            u = np.arange(i + 1, n) if sign > 0 else np.arange(0, i)
            d = np.abs(u - i) * cell
            ok = (d <= lim + 1e-6) & np.isfinite(prof[u])
            if ok.any():
                ref[i] = math.atan(np.max((prof[u][ok] - prof[i] - d[ok] ** 2 * drop) / d[ok]))
        # (the near field's sub-steps between the first two cells see the terrain in between,
        # whose curvature drop is smaller than the next cell's: up to cell / 2R higher)
        np.testing.assert_allclose(hz[k, 1], ref, atol=ANGLE_TOL * RAD + cell * drop, err_msg=f"sector {k}")


@pytest.mark.parametrize("dx_rows", [False, True])
def test_paired_sweep_matches_single_direction_sweeps(shared_dem, dx_rows):
    # every sector from the paired sweep equals the one-direction sweep at its azimuth
    # (the path the ray-march tests validate), to float32 rounding, on real terrain
    import rasterio

    from geoillum.terrain.horizons import horizon_tangent_frame
    from geoillum.terrain.shadows import SECTOR_NEAR_CELLS, SECTOR_SUB_STEPS

    with rasterio.open(shared_dem("N46E008.tif")) as ds:
        z = ds.read(1, window=((300, 520), (600, 860))).astype(np.float64)
    dx = np.linspace(62.0, 66.0, z.shape[0]) if dx_rows else 64.0
    k, dmax = 16, 5000.0
    hz = horizon_angles(z, dx_m=dx, dy_m=92.6, n_sectors=k, max_distance_m=dmax)
    dxr = np.broadcast_to(np.asarray(dx, dtype=float), (z.shape[0],)).copy()
    for q in range(k):
        one = horizon_tangent_frame(z, dxr, 92.6, 360.0 * q / k, dmax, True, EARTH_RADIUS_M,
                                    near=SECTOR_NEAR_CELLS, sub_rows=1, sub_steps=SECTOR_SUB_STEPS)
        np.testing.assert_allclose(hz[q], one, atol=2e-6, rtol=0, err_msg=f"sector {q}")


def test_odd_sector_count_matches_paired_sectors():
    # odd K has no opposite sectors: each is swept alone; north (sector 0) must equal the
    # paired sweep's north from an even K, and K = 5's 72° must equal K = 10's sector 2
    rng = np.random.default_rng(5)
    z = np.cumsum(np.cumsum(rng.normal(0, 3.0, (90, 110)), axis=0), axis=1)
    odd = horizon_angles(z, dx_m=30.0, dy_m=30.0, n_sectors=5, max_distance_m=1200.0)
    even = horizon_angles(z, dx_m=30.0, dy_m=30.0, n_sectors=10, max_distance_m=1200.0)
    assert odd.shape == (5, 90, 110)
    np.testing.assert_allclose(odd[0], even[0], atol=2e-6, rtol=0)
    np.testing.assert_allclose(odd[1], even[2], atol=2e-6, rtol=0)


def test_nodata_horizon_is_nan_and_does_not_cast():
    z = np.zeros((30, 30))
    z[10, 10] = np.nan
    z[5, 20] = np.nan
    hz = horizon_angles(z, dx_m=10.0, dy_m=10.0, n_sectors=16, curvature=False)
    assert np.isnan(hz[:, 10, 10]).all()
    assert np.all(hz[:, 20, 20] == 0.0)  # the void neither raises nor lowers the horizon
    assert np.isnan(sky_view_factor(hz)[10, 10])


def test_sky_view_flat_plane_is_one():
    z = np.full((40, 40), 123.0)
    for curvature in (True, False):
        hz = horizon_angles(z, dx_m=30.0, dy_m=30.0, n_sectors=16, curvature=curvature)
        np.testing.assert_array_equal(sky_view_factor(hz), 1.0)


@pytest.mark.parametrize("beta_deg", [10.0, 30.0, 50.0])
def test_sky_view_v_valley_closed_form(beta_deg):
    # infinite symmetric V valley, side slope beta: horizon atan(tan(beta) |cos psi|) and
    # V = (1/2pi) int dpsi / (1 + tan^2 beta cos^2 psi) = cos(beta) at the bottom
    ny, nx, cell = 201, 201, 10.0
    c = nx // 2
    z = np.tile(np.abs(np.arange(nx) - c) * cell * math.tan(beta_deg * RAD), (ny, 1))
    hz = horizon_angles(z, dx_m=cell, dy_m=cell, n_sectors=72, max_distance_m=None, curvature=False)
    v = sky_view_factor(hz)
    assert v[ny // 2, c] == pytest.approx(math.cos(beta_deg * RAD), abs=SVF_TOL)
    # and the horizons themselves
    psi = np.radians(np.arange(72) * 5.0)
    expect = np.arctan(math.tan(beta_deg * RAD) * np.abs(np.sin(psi)))
    np.testing.assert_allclose(hz[:, ny // 2, c], expect, atol=0.3 * DEG * RAD)


def test_sky_view_tilted_plane():
    # open horizon, tilted surface: the sky seen above the horizontal is (1 + cos S) / 2
    k = 360
    hz = np.zeros((k, 1, 3), dtype=np.float32)
    slope = np.array([[0.0, 20.0, 60.0]])
    aspect = np.array([[0.0, 135.0, 270.0]])
    v = sky_view_factor(hz, slope_deg=slope, aspect_deg=aspect)
    np.testing.assert_allclose(v[0], (1 + np.cos(np.radians(slope[0]))) / 2, atol=1e-4)
    # a horizontal cell with slope 0 equals the horizontal formula
    hz2 = np.full((16, 1, 1), 0.3, dtype=np.float32)
    assert sky_view_factor(hz2, slope_deg=np.zeros((1, 1)), aspect_deg=np.zeros((1, 1)))[0, 0] == \
        pytest.approx(math.cos(0.3) ** 2, abs=1e-6)


def test_per_row_dx_matches_scaled_grid():
    # a grid whose dx shrinks with row is handled per row: a tower's east horizon follows dx[row]
    ny, nx = 10, 200
    dx = np.linspace(50.0, 20.0, ny)
    z = np.zeros((ny, nx))
    z[:, 150] = 500.0
    h = horizon_along(z, dx_m=dx, dy_m=90.0, azimuth_deg=90.0, curvature=False)
    for i in range(ny):
        assert h[i, 50] == pytest.approx(math.atan(500.0 / (100 * dx[i])), abs=ANGLE_TOL * RAD)


def test_float32_dem_gives_the_float64_result():
    # float32 DEMs are swept in float32 frames; every sample is promoted before arithmetic
    rng = np.random.default_rng(11)
    z = (np.cumsum(np.cumsum(rng.normal(0, 1, (90, 70)), 0), 1) * 3.0).astype(np.float32)
    z[20:24, 30:33] = np.nan
    dx = np.linspace(40.0, 30.0, 90)
    for dmax in (800.0, None):
        h32 = horizon_angles(z, dx_m=dx, dy_m=30.0, n_sectors=16, max_distance_m=dmax)
        h64 = horizon_angles(z.astype(np.float64), dx_m=dx, dy_m=30.0, n_sectors=16, max_distance_m=dmax)
        np.testing.assert_array_equal(h32, h64)
    a32 = horizon_along(z, dx_m=30.0, dy_m=30.0, azimuth_deg=123.0, max_distance_m=900.0)
    a64 = horizon_along(z.astype(np.float64), dx_m=30.0, dy_m=30.0, azimuth_deg=123.0, max_distance_m=900.0)
    np.testing.assert_array_equal(a32, a64)
