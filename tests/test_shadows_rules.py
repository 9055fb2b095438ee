"""The public shadow API's rules, stated one at a time (issue 13: what the mutation run found untested).

References: closed-form geometry (a wall's shadow on a curved Earth, the halo's own formula at
its edges), and the documented equivalences between the public functions (``shadow_sweep`` is
``horizon_along`` compared with the altitude; ``apply_shadow_from_horizons`` is
``shadow_from_horizons`` applied to a channel).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from geoillum.errors import InputError
from geoillum.terrain.shadows import (
    EARTH_RADIUS_M,
    SHADOW_NODATA,
    apply_shadow_from_horizons,
    horizon_along,
    horizon_angles,
    shadow_from_horizons,
    shadow_halo_cells,
    shadow_sweep,
    sky_view_factor,
)


def _rough(shape, seed, scale=3.0):
    rng = np.random.default_rng(seed)
    return np.cumsum(np.cumsum(rng.normal(0.0, 1.0, shape), 0), 1) * scale


# ----------------------------------------------------------------------------------------------
# horizon_along is the horizon shadow_sweep compares with (same near field, same line anchoring)
# ----------------------------------------------------------------------------------------------
def _sweep_brackets(z, h, **kw):
    """shadow_sweep just below and just above each cell's horizon ``h`` [rad] (per-cell altitude)."""
    eps = 1e-7  # [deg]: far below any change a different near field or anchoring makes
    hdeg = np.degrees(h.astype(np.float64))
    below = shadow_sweep(z, altitude_deg=np.clip(hdeg - eps, -90.0, 90.0), **kw)
    above = shadow_sweep(z, altitude_deg=np.clip(hdeg + eps, -90.0, 90.0), **kw)
    return below, above


@pytest.mark.parametrize("near_cells", [2, 40])
@pytest.mark.parametrize("azimuth_deg", [37.0, 200.0])
def test_horizon_along_is_the_horizon_shadow_sweep_uses(near_cells, azimuth_deg):
    z = _rough((44, 52), seed=5)
    z[10, 17] = np.nan
    kw = dict(dx_m=25.0, dy_m=30.0, azimuth_deg=azimuth_deg, near_cells=near_cells, index_origin=(5, 9))
    h = horizon_along(z, **kw)
    below, above = _sweep_brackets(z, h, **kw)
    seen = np.isfinite(h) & (h > -0.5 * math.pi + 1e-6)  # cells that see terrain that way
    assert seen.sum() > 0.5 * z.size
    assert np.all(below[seen] == 1), "shadow_sweep's horizon lies below horizon_along's"
    assert np.all(above[np.isfinite(h)] == 0), "shadow_sweep's horizon lies above horizon_along's"
    assert below[10, 17] == above[10, 17] == SHADOW_NODATA
    # the knobs matter on this DEM: another near field is another horizon, and so is another
    # anchoring of the far field's lines where the near field is short
    other = horizon_along(z, **{**kw, "near_cells": 42 - near_cells})
    assert np.nanmax(np.abs(other - h)) > 1e-4
    if near_cells < 10:
        moved = horizon_along(z, **{**kw, "index_origin": (0, 0)})
        assert np.nanmax(np.abs(moved - h)) > 1e-4


def test_horizon_along_rejects_a_non_finite_azimuth():
    with pytest.raises(InputError, match="azimuth_deg must be finite"):
        horizon_along(np.zeros((5, 5)), dx_m=10.0, dy_m=10.0, azimuth_deg=float("nan"))


# ----------------------------------------------------------------------------------------------
# a wall 20 km away: Earth curvature and the search distance decide the shadow (closed form)
# ----------------------------------------------------------------------------------------------
WALL_M, DY_M, ALT_DEG = 100.0, 100.0, 0.25


def _wall_grid(rows=240):
    z = np.zeros((rows, 5))
    z[0, :] = WALL_M  # the northern edge row; the Sun due north, low
    return z


def _wall_shadow_rows(curvature, max_distance_m=None, rows=240):
    """Closed form: row r (at d = r dy south of the wall) is shadowed iff H - c d²/2R > d tan(alt)."""
    d = np.arange(rows) * DY_M
    drop = d * d / (2.0 * EARTH_RADIUS_M) if curvature else 0.0
    shadow = (WALL_M - drop) > d * math.tan(math.radians(ALT_DEG))
    if max_distance_m is not None:
        shadow &= d <= max_distance_m
    shadow[0] = False  # the wall's own row sees open sky
    return shadow, d


def _rows_far_from_edges(expected, margin=2):
    """Rows at least ``margin`` rows from any change of the expected answer (grid sampling aside)."""
    edges = np.nonzero(np.diff(expected.astype(int)))[0]
    ok = np.ones(expected.size, dtype=bool)
    ok[:3] = False
    for e in edges:
        ok[max(e - margin, 0):e + margin + 2] = False
    return ok


def test_sweep_bends_the_earth_by_default():
    z = _wall_grid()
    got = shadow_sweep(z, dx_m=100.0, dy_m=DY_M, azimuth_deg=0.0, altitude_deg=ALT_DEG)[:, 2] == 1
    curved, _ = _wall_shadow_rows(True)
    flat, _ = _wall_shadow_rows(False)
    ok = _rows_far_from_edges(curved) & _rows_far_from_edges(flat)
    assert (curved != flat)[ok].sum() > 40  # rows 177..228: lit on the curved Earth only
    np.testing.assert_array_equal(got[ok], curved[ok])
    flat_got = shadow_sweep(z, dx_m=100.0, dy_m=DY_M, azimuth_deg=0.0, altitude_deg=ALT_DEG,
                            curvature=False)[:, 2] == 1
    np.testing.assert_array_equal(flat_got[ok], flat[ok])


def test_sweep_stops_at_max_distance():
    z = _wall_grid()
    got = shadow_sweep(z, dx_m=100.0, dy_m=DY_M, azimuth_deg=0.0, altitude_deg=ALT_DEG,
                       max_distance_m=15000.0)[:, 2] == 1
    capped, _ = _wall_shadow_rows(True, max_distance_m=15000.0)
    uncapped, _ = _wall_shadow_rows(True)
    ok = _rows_far_from_edges(capped) & _rows_far_from_edges(uncapped)
    assert (capped != uncapped)[ok].sum() > 15  # rows 152..172: the wall is beyond the search
    np.testing.assert_array_equal(got[ok], capped[ok])


# ----------------------------------------------------------------------------------------------
# apply_shadow_from_horizons: the shadow raster of shadow_from_horizons, applied to a channel
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sector_horizons():
    z = _rough((40, 46), seed=8)
    z[7, 30] = np.nan
    return horizon_angles(z, dx_m=20.0, dy_m=20.0, n_sectors=16)


@pytest.mark.parametrize("azimuth_deg", [100.0, 700.0, -20.0, 359.9, 360.0])
def test_fused_apply_wraps_the_azimuth_like_the_raster(sector_horizons, azimuth_deg):
    hz = sector_horizons
    alt = float(np.degrees(np.nanmedian(hz)))  # half the cells in shadow, many near the edge
    lux = np.full(hz.shape[1:], 5.0, dtype=np.float32)
    sh = apply_shadow_from_horizons(lux, hz, azimuth_deg=azimuth_deg, altitude_deg=alt)
    ref = shadow_from_horizons(hz, azimuth_deg=azimuth_deg % 360.0, altitude_deg=alt)
    assert sh.dtype == np.uint8
    np.testing.assert_array_equal(sh, ref)
    assert 0.05 * sh.size < (sh == 1).sum() < 0.95 * sh.size


@pytest.mark.parametrize("which", ["azimuth", "altitude"])
def test_fused_apply_with_per_cell_directions(sector_horizons, which):
    hz = sector_horizons
    shape = hz.shape[1:]
    rng = np.random.default_rng(2)
    alt_med = float(np.degrees(np.nanmedian(hz)))
    if which == "azimuth":  # an array of azimuths, one altitude
        az, alt = rng.uniform(0.0, 360.0, shape), alt_med
    else:
        az, alt = 250.0, alt_med + rng.uniform(-3.0, 3.0, shape)
    lux = rng.uniform(1.0, 2.0, shape).astype(np.float32)
    before = lux.copy()
    sh = apply_shadow_from_horizons(lux, hz, azimuth_deg=az, altitude_deg=alt)
    np.testing.assert_array_equal(sh, shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt))
    assert 0 < (sh == 1).sum() < sh.size
    assert np.all(lux[sh == 1] == 0)
    np.testing.assert_array_equal(lux[sh == 0], before[sh == 0])
    assert sh[7, 30] == SHADOW_NODATA and np.isnan(lux[7, 30])


def test_fused_apply_input_errors(sector_horizons):
    hz = sector_horizons
    lux = np.ones(hz.shape[1:], dtype=np.float32)
    with pytest.raises(InputError, match="horizons must be a float32"):
        apply_shadow_from_horizons(lux, hz.astype(np.float64), azimuth_deg=0.0, altitude_deg=5.0)
    with pytest.raises(InputError, match="horizons must be a float32"):
        apply_shadow_from_horizons(lux, hz[0], azimuth_deg=0.0, altitude_deg=5.0)
    with pytest.raises(InputError, match=r"values must have shape \(40, 46\), got \(40, 45\)"):
        apply_shadow_from_horizons(lux[:, :45], hz, azimuth_deg=0.0, altitude_deg=5.0)


# ----------------------------------------------------------------------------------------------
# sky_view_factor
# ----------------------------------------------------------------------------------------------
def test_sky_view_is_float32_and_of_the_float32_horizons():
    rng = np.random.default_rng(4)
    hz64 = rng.uniform(-0.3, 1.2, (12, 30, 40))  # float64 horizons [rad]
    for kw in ({}, dict(slope_deg=rng.uniform(0, 40, (30, 40)), aspect_deg=rng.uniform(0, 360, (30, 40)))):
        v = sky_view_factor(hz64, **kw)
        assert v.dtype == np.float32
        np.testing.assert_array_equal(v, sky_view_factor(hz64.astype(np.float32), **kw))
    # horizontal cells: the mean of cos² max(h, 0) (the docstring's formula), in float64
    ref = np.mean(np.cos(np.maximum(hz64.astype(np.float32).astype(np.float64), 0.0)) ** 2, axis=0)
    np.testing.assert_allclose(sky_view_factor(hz64), ref, rtol=1e-6)


def test_sky_view_input_errors():
    hz = np.zeros((8, 4, 5), dtype=np.float32)
    with pytest.raises(InputError, match=r"horizons must be \(n_sectors, ny, nx\)"):
        sky_view_factor(hz[0])
    with pytest.raises(InputError, match="slope_deg and aspect_deg must be given together"):
        sky_view_factor(hz, slope_deg=np.zeros((4, 5)))
    with pytest.raises(InputError, match=r"^slope_deg must be a scalar or an array of shape \(4, 5\)"):
        sky_view_factor(hz, slope_deg=np.zeros((4, 4)), aspect_deg=np.zeros((4, 5)))
    with pytest.raises(InputError, match=r"^aspect_deg must be a scalar or an array of shape \(4, 5\)"):
        sky_view_factor(hz, slope_deg=np.zeros((4, 5)), aspect_deg=np.zeros((5, 5)))


# ----------------------------------------------------------------------------------------------
# shadow_halo_cells at the edges of its arguments' ranges
# ----------------------------------------------------------------------------------------------
def _halo(**kw):
    base = dict(relief_m=1000.0, min_altitude_deg=10.0, cell_size_m=10.0, max_distance_m=None)
    return shadow_halo_cells(**{**base, **kw})


def test_halo_accepts_the_edges_of_its_ranges():
    flat_d = lambda h, a: h / math.tan(math.radians(a))  # noqa: E731  [m]
    assert _halo(relief_m=0.0, min_altitude_deg=-1.0, curvature=False) == 0  # no relief, no shadow
    assert _halo(relief_m=0.5, curvature=False) == math.ceil(flat_d(0.5, 10.0) / 10.0)
    assert _halo(relief_m=1.0, curvature=False) == math.ceil(flat_d(1.0, 10.0) / 10.0) > 0
    assert _halo(cell_size_m=0.5, curvature=False) == math.ceil(flat_d(1000.0, 10.0) / 0.5)
    assert _halo(min_altitude_deg=90.0, curvature=False) == 0  # the zenith casts no shadow
    # at -90 deg the shadow reaches as far as the Earth's curvature allows: R (sqrt(t² + 2h/R) - t), t < 0
    t = math.tan(math.radians(-90.0))
    d = EARTH_RADIUS_M * (math.sqrt(t * t + 2 * 1000.0 / EARTH_RADIUS_M) - t)
    assert _halo(min_altitude_deg=-90.0, max_distance_m=5e5) == math.ceil(min(d, 5e5) / 10.0) == 50000


def test_halo_below_the_horizon_on_a_flat_earth_needs_a_cap():
    for alt in (0.0, -1.0):
        with pytest.raises(InputError, match="give max_distance_m"):
            _halo(min_altitude_deg=alt, curvature=False)
        assert _halo(min_altitude_deg=alt, curvature=False, max_distance_m=2500.0) == 250


@pytest.mark.parametrize("kw, name", [
    (dict(relief_m=-0.1), "relief_m must be >= 0"),
    (dict(relief_m=float("nan")), "relief_m must be >= 0"),
    (dict(cell_size_m=0.0), "cell_size_m must be > 0"),
    (dict(min_altitude_deg=-90.5), r"min_altitude_deg must be within \[-90, 90\]"),
    (dict(min_altitude_deg=90.5), r"min_altitude_deg must be within \[-90, 90\]"),
])
def test_halo_rejects_out_of_range_arguments(kw, name):
    with pytest.raises(InputError, match=name):
        _halo(**kw)


# ----------------------------------------------------------------------------------------------
# shadow_from_horizons: one rule whatever form the direction comes in
# ----------------------------------------------------------------------------------------------
def test_raster_rule_is_the_same_for_scalar_and_per_cell_directions(sector_horizons):
    hz = sector_horizons
    shape = hz.shape[1:]
    alt = float(np.degrees(np.nanmedian(hz)))
    for az in (100.0, 700.0, -20.0, 359.9):
        scalar = shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt)
        assert scalar.dtype == np.uint8
        np.testing.assert_array_equal(scalar, shadow_from_horizons(hz, azimuth_deg=az % 360.0, altitude_deg=alt))
        for kw in (dict(azimuth_deg=np.full(shape, az), altitude_deg=alt),
                   dict(azimuth_deg=az, altitude_deg=np.full(shape, alt)),
                   dict(azimuth_deg=np.full(shape, az), altitude_deg=np.full(shape, alt))):
            per_cell = shadow_from_horizons(hz, **kw)
            assert per_cell.dtype == np.uint8
            np.testing.assert_array_equal(per_cell, scalar)
        assert 0 < (scalar == 1).sum() < scalar.size


def test_raster_of_an_undefined_direction_is_nodata(sector_horizons):
    hz = sector_horizons
    for az, alt in ((float("nan"), 10.0), (10.0, float("nan")), (float("inf"), 10.0)):
        sh = shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt)
        assert sh.dtype == np.uint8 and np.all(sh == SHADOW_NODATA)


def test_raster_of_float64_horizons_is_that_of_their_float32_values():
    # the product is float32 horizons: a float64 array is rounded to them first, so a source
    # just above a cell's float32 horizon lights it whatever the extra float64 digits say
    rng = np.random.default_rng(9)
    hz64 = rng.uniform(-0.2, 0.9, (8, 30, 40))
    h32 = hz64[0].astype(np.float32).astype(np.float64)
    just_above = np.degrees(h32) + 1e-12  # [deg] at sector 0's centre (azimuth 0: no interpolation)
    sh = shadow_from_horizons(hz64, azimuth_deg=np.zeros((30, 40)), altitude_deg=just_above)
    assert sh.dtype == np.uint8 and np.all(sh == 0)
    assert np.sum(hz64[0] > np.radians(just_above)) > 100  # the float64 digits would shadow these


def test_raster_input_errors(sector_horizons):
    hz = sector_horizons
    with pytest.raises(InputError, match=r"horizons must be \(n_sectors, ny, nx\)"):
        shadow_from_horizons(hz[0], azimuth_deg=0.0, altitude_deg=5.0)
    with pytest.raises(InputError, match=r"^azimuth_deg must be a scalar or an array of shape \(40, 46\)"):
        shadow_from_horizons(hz, azimuth_deg=np.zeros((40, 45)), altitude_deg=5.0)
    with pytest.raises(InputError, match=r"^altitude_deg must be a scalar or an array of shape \(40, 46\)"):
        shadow_from_horizons(hz, azimuth_deg=0.0, altitude_deg=np.zeros((3, 46)))


# ----------------------------------------------------------------------------------------------
# the paired sector sweep where opposite azimuths fall in different line families
# ----------------------------------------------------------------------------------------------
def _tie_spacing(z, dy, origin=(0, 0)):
    """An east-west spacing dx = dy tan 30° (or a float neighbour: the mean of dx rounds) at which
    some 30°-multiple azimuth q sits at a line-family tie that the paired sweep must fall back on
    (flipped lines whose opposite azimuth rounds into the other family); returns (dx, [q, ...])."""
    from geoillum.terrain.horizons import _lines

    def ties(dx):
        dxr = np.full(z.shape[0], dx)
        out = []
        for q in range(12):
            flat, flip = _lines(z, dxr, dy, 30.0 * q, origin)[:2]
            if flip and _lines(z, dxr, dy, 30.0 * q + 180.0, origin)[:2] != (flat, False):
                out.append(q)
        return out

    d0 = dy * math.tan(math.radians(30.0))
    ulp = np.spacing(d0)
    for dx in (d0 + k * ulp for k in (0, -1, 1, -2, 2, -3, 3)):
        if ties(dx):
            return float(dx), ties(dx)
    raise AssertionError("no sector of this grid is at a line-family tie (the case the tie tests are for)")


def test_paired_sectors_at_a_line_family_tie_equal_single_sweeps():
    # cells with dx = dy tan 30°: the 30° and 210° sectors sit exactly on the boundary between
    # row-stepping and column-stepping lines, and rounding puts the two in different families
    from geoillum.terrain.horizons import horizon_tangent_frame, horizon_tangent_pair
    from geoillum.terrain.shadows import SECTOR_NEAR_CELLS, SECTOR_SUB_STEPS

    z = _rough((50, 60), seed=12)
    dy = 30.0
    dx, ties = _tie_spacing(z, dy)
    dxr = np.full(z.shape[0], dx)
    kw = dict(near=SECTOR_NEAR_CELLS, sub_rows=1, sub_steps=SECTOR_SUB_STEPS)
    single = [horizon_tangent_frame(z, dxr, dy, 30.0 * q, 1500.0, True, EARTH_RADIUS_M, **kw) for q in range(12)]
    hz = horizon_angles(z, dx_m=dx, dy_m=dy, n_sectors=12, max_distance_m=1500.0)
    for q in range(12):
        np.testing.assert_allclose(hz[q], single[q], atol=2e-6, rtol=0, err_msg=f"sector {q}")
    # the pair asked directly at every tie (also the azimuths past 180° that the sectors never ask)
    for q in ties:
        a, b = horizon_tangent_pair(z, dxr, dy, 30.0 * q, 1500.0, True, EARTH_RADIUS_M, **kw)
        np.testing.assert_allclose(a, single[q], atol=2e-6, rtol=0, err_msg=f"pair at {30 * q} deg")
        np.testing.assert_allclose(b, single[(q + 6) % 12], atol=2e-6, rtol=0, err_msg=f"pair at {30 * q} deg")


def test_kernels_refuse_an_out_array_they_cannot_write_into():
    from geoillum.terrain.horizons import horizon_tangent_frame, horizon_tangent_pair

    z = _rough((20, 24), seed=1)
    args = (z, np.full(20, 10.0), 10.0, 0.0, 500.0, True, EARTH_RADIUS_M)
    for bad in (np.empty((20, 24)), np.empty((24, 20), dtype=np.float32).T, np.empty((20, 23), dtype=np.float32)):
        with pytest.raises(ValueError, match="out must be a C-contiguous float32 array of shape"):
            horizon_tangent_frame(*args, out=bad)
        with pytest.raises(ValueError, match="out must be a C-contiguous float32 array of shape"):
            horizon_tangent_pair(*args, out_opposite=bad)
    good = np.empty((20, 24), dtype=np.float32)
    assert horizon_tangent_frame(*args, out=good) is good


# ----------------------------------------------------------------------------------------------
# horizon_angles: defaults, odd sector counts, tiles
# ----------------------------------------------------------------------------------------------
def test_sector_defaults_are_16_sectors_searched_to_20_km():
    # a wall 20 km +- 0.5 m north of two cells: the nearer one sees it, the farther one does not
    z = np.zeros((202, 3))
    z[0, :] = 500.0
    dy = 20000.5 / 201  # row 201 is 20 000.5 m from the wall, row 200 is 19 901 m
    hz = horizon_angles(z, dx_m=100.0, dy_m=dy)
    assert hz.shape == (16, 202, 3)
    north = hz[0, :, 1]
    assert north[200] > 0.02 and north[201] < 0.0  # the wall, and then only the curved ground nearby


def test_odd_sector_counts_sweep_every_azimuth():
    from geoillum.terrain.horizons import horizon_tangent_frame
    from geoillum.terrain.shadows import SECTOR_NEAR_CELLS, SECTOR_SUB_STEPS

    z = _rough((40, 44), seed=3)
    dxr = np.full(40, 25.0)
    for k in (9, 15):  # odd, and one a multiple of 3 (no pairing rule may take either)
        hz = horizon_angles(z, dx_m=25.0, dy_m=25.0, n_sectors=k, max_distance_m=800.0)
        for q in range(k):
            one = horizon_tangent_frame(z, dxr, 25.0, 360.0 * q / k, 800.0, True, EARTH_RADIUS_M,
                                        near=SECTOR_NEAR_CELLS, sub_rows=1, sub_steps=SECTOR_SUB_STEPS)
            np.testing.assert_allclose(hz[q], one, atol=2e-6, rtol=0, err_msg=f"K={k} sector {q}")


def test_sector_tiles_with_a_halo_equal_the_whole_dem():
    z = _rough((60, 64), seed=6)
    kw = dict(dx_m=30.0, dy_m=25.0, n_sectors=12, max_distance_m=300.0)
    whole = horizon_angles(z, **kw)
    halo = 13  # > 300 m / 25 m
    for r0, c0 in ((0, 0), (20, 24), (40, 40)):
        a0, b0 = max(r0 - halo, 0), max(c0 - halo, 0)
        part = horizon_angles(z[a0:r0 + 20 + halo, b0:c0 + 24 + halo], index_origin=(a0, b0), **kw)
        np.testing.assert_array_equal(part[:, r0 - a0:r0 - a0 + 20, c0 - b0:c0 - b0 + 24],
                                      whole[:, r0:r0 + 20, c0:c0 + 24])


# ----------------------------------------------------------------------------------------------
# the precision of per-cell directions is the caller's (no narrowing of float32 inputs)
# ----------------------------------------------------------------------------------------------
def test_float32_altitudes_are_compared_as_given(sector_horizons):
    hz = sector_horizons
    h0 = hz[0].astype(np.float64)
    alt32 = np.nan_to_num(np.degrees(h0), nan=10.0).astype(np.float32)  # at each cell's own horizon
    az = np.zeros(h0.shape)  # sector 0's centre: the horizon is hz[0] itself
    got = shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt32)
    ref = shadow_from_horizons(hz, azimuth_deg=az, altitude_deg=alt32.astype(np.float64))
    np.testing.assert_array_equal(got, ref)
    assert 0 < (ref == 1).sum() < ref.size  # the cells sit at the edge either way


# ----------------------------------------------------------------------------------------------
# shadow_sweep with per-cell directions, at the zenith, and its errors
# ----------------------------------------------------------------------------------------------
def test_sweep_takes_the_circular_mean_of_per_cell_azimuths():
    z = _rough((36, 40), seed=10)
    kw = dict(dx_m=20.0, dy_m=20.0, altitude_deg=float(np.degrees(0.1)))
    ref = shadow_sweep(z, azimuth_deg=0.0, **kw)
    az = np.where(np.arange(40)[None, :] % 2 == 0, 358.0, 2.0) * np.ones((36, 1))  # around north
    got = shadow_sweep(z, azimuth_deg=az, **kw)
    assert got.dtype == np.uint8
    np.testing.assert_array_equal(got, ref)
    south = shadow_sweep(z, azimuth_deg=180.0, **kw)  # what an arithmetic mean would give
    assert (south != ref).sum() > 0.05 * ref.size


def test_sweep_of_float32_azimuths_uses_their_float64_mean():
    z = _rough((36, 40), seed=10)
    rng = np.random.default_rng(0)
    az32 = rng.uniform(30.0, 40.0, z.shape).astype(np.float32)
    mean64 = math.degrees(math.atan2(np.sin(np.radians(az32.astype(np.float64))).mean(),
                                     np.cos(np.radians(az32.astype(np.float64))).mean()))
    h = horizon_along(z, dx_m=20.0, dy_m=20.0, azimuth_deg=mean64)
    below, above = _sweep_brackets(z, h, dx_m=20.0, dy_m=20.0, azimuth_deg=az32)
    seen = np.isfinite(h) & (h > -0.5 * math.pi + 1e-6)
    assert np.all(below[seen] == 1) and np.all(above[np.isfinite(h)] == 0)


def test_sweep_at_the_zenith_lights_everything_but_nodata():
    z = _rough((20, 22), seed=2)
    z[4, 5] = np.nan
    alt = np.full(z.shape, 90.0)
    alt[9, 9] = np.nan
    sh = shadow_sweep(z, dx_m=10.0, dy_m=10.0, azimuth_deg=0.0, altitude_deg=alt)
    assert sh.dtype == np.uint8
    assert sh[4, 5] == sh[9, 9] == SHADOW_NODATA
    assert (sh == 0).sum() == sh.size - 2


def test_sweep_input_errors():
    z = np.zeros((6, 7))
    with pytest.raises(InputError, match="azimuth_deg must be finite"):
        shadow_sweep(z, dx_m=10.0, dy_m=10.0, azimuth_deg=float("inf"), altitude_deg=10.0)
    with pytest.raises(InputError, match=r"^altitude_deg must be a scalar or an array of shape \(6, 7\)"):
        shadow_sweep(z, dx_m=10.0, dy_m=10.0, azimuth_deg=0.0, altitude_deg=np.zeros((6, 6)))


@pytest.mark.parametrize("azimuth_deg", [0.0, 22.5, 90.0, 157.5, 200.0, 292.5])
def test_paired_sweep_asked_directly_returns_both_directions(azimuth_deg):
    # without out arrays the pair allocates its own two results: (toward az, toward az + 180°)
    from geoillum.terrain.horizons import horizon_tangent_frame, horizon_tangent_pair

    z = _rough((34, 41), seed=14)
    dxr = np.linspace(20.0, 24.0, 34)
    args = (z, dxr, 25.0)
    rest = (600.0, True, EARTH_RADIUS_M)
    a, b = horizon_tangent_pair(*args, azimuth_deg, *rest)
    assert a.dtype == b.dtype == np.float32 and a.shape == b.shape == z.shape
    np.testing.assert_allclose(a, horizon_tangent_frame(*args, azimuth_deg, *rest), atol=2e-6, rtol=0)
    np.testing.assert_allclose(b, horizon_tangent_frame(*args, azimuth_deg + 180.0, *rest), atol=2e-6, rtol=0)


# ----------------------------------------------------------------------------------------------
# the line geometry: azimuths past a turn, one- and two-row tiles, per-row spacing precision
# ----------------------------------------------------------------------------------------------
def test_sweep_azimuths_wrap_at_a_full_turn():
    z = _rough((30, 34), seed=15)
    kw = dict(dx_m=20.0, dy_m=26.0, altitude_deg=6.0)
    ref = shadow_sweep(z, azimuth_deg=340.0, **kw)
    assert 0 < (ref == 1).sum() < ref.size
    for az in (700.0, -20.0, 1060.0):
        np.testing.assert_array_equal(shadow_sweep(z, azimuth_deg=az, **kw), ref)
        np.testing.assert_array_equal(horizon_along(z, dx_m=20.0, dy_m=26.0, azimuth_deg=az),
                                      horizon_along(z, dx_m=20.0, dy_m=26.0, azimuth_deg=340.0))


@pytest.mark.parametrize("azimuth_deg", [0.0, 30.0, 150.0, 200.0])
def test_one_and_two_row_strips_get_finite_horizons(azimuth_deg):
    # a strip of rows cut from a DEM (with its row offset): a finite horizon at every cell, and
    # from a single row looking (nearly) north or south nothing but the row's own ground
    z = _rough((12, 40), seed=16)
    kw = dict(dx_m=20.0, dy_m=25.0, azimuth_deg=azimuth_deg)
    for r0, r1 in ((5, 6), (5, 7)):
        strip = horizon_along(z[r0:r1], index_origin=(r0, 3), **kw)
        assert strip.shape == (r1 - r0, 40) and np.all(np.isfinite(strip))
        if r1 - r0 == 1 and azimuth_deg in (0.0, 200.0):
            assert np.all(strip < 0.05)


def test_float32_row_spacings_are_used_as_given():
    z = _rough((30, 36), seed=17)
    dx32 = np.linspace(21.3, 23.9, 30).astype(np.float32)
    for az in (20.0, 75.0, 250.0):
        np.testing.assert_array_equal(horizon_along(z, dx_m=dx32, dy_m=25.0, azimuth_deg=az),
                                      horizon_along(z, dx_m=dx32.astype(np.float64), dy_m=25.0, azimuth_deg=az))
