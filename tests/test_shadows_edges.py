"""Edges of the shadow API's inputs and of the paired sweep (issue 13, the second mutation pass).

Companion of ``test_shadows_rules.py`` (kept apart so that the mutation run's earlier verdicts on
the functions that file reaches stay valid).  References as there: documented equivalences
between public functions and the rules in their docstrings.
"""
from __future__ import annotations


import numpy as np
import pytest

from geoillum.errors import InputError
from geoillum.terrain.horizons import horizon_tangent_frame, horizon_tangent_pair
from geoillum.terrain.shadows import (
    EARTH_RADIUS_M,
    horizon_along,
    horizon_angles,
    shadow_from_horizons,
    shadow_sweep,
)

from test_shadows_rules import _rough, _tie_spacing


def test_the_sweep_s_circular_mean_wraps_negative_means_into_a_turn():
    # 340° and 350° average to -15° by atan2, that is 345°
    z = _rough((30, 32), seed=21)
    kw = dict(dx_m=20.0, dy_m=20.0, altitude_deg=8.0)
    az = np.where(np.arange(32)[None, :] % 2 == 0, 340.0, 350.0) * np.ones((30, 1))
    ref = shadow_sweep(z, azimuth_deg=345.0, **kw)
    np.testing.assert_array_equal(shadow_sweep(z, azimuth_deg=az, **kw), ref)
    assert (shadow_sweep(z, azimuth_deg=346.0, **kw) != ref).any()  # a degree off shows on this DEM


def test_the_sweep_refuses_azimuths_with_no_finite_value():
    z = np.zeros((4, 5))
    with pytest.raises(InputError, match="azimuth_deg has no finite value"):
        shadow_sweep(z, dx_m=10.0, dy_m=10.0, azimuth_deg=np.full((4, 5), np.nan), altitude_deg=10.0)
    # one finite value is enough: it is the mean
    one = np.full((4, 5), np.nan)
    one[2, 3] = 90.0
    np.testing.assert_array_equal(shadow_sweep(z, dx_m=10.0, dy_m=10.0, azimuth_deg=one, altitude_deg=10.0),
                                  shadow_sweep(z, dx_m=10.0, dy_m=10.0, azimuth_deg=90.0, altitude_deg=10.0))


@pytest.mark.parametrize("dx, why", [
    (np.array([10.0, np.nan, 10.0, 10.0]), "a NaN spacing"),
    (np.array([10.0, 10.0, -10.0, 10.0]), "a negative spacing"),
    (np.array([10.0, 10.0, 0.0, 10.0]), "a zero spacing"),
    (-5.0, "a negative scalar"),
])
def test_the_grid_check_refuses_bad_row_spacings(dx, why):
    with pytest.raises(InputError, match=r"dx_m must be finite and > 0 \[m\]"):
        horizon_along(np.zeros((4, 6)), dx_m=dx, dy_m=10.0, azimuth_deg=0.0)


def test_the_grid_check_refuses_a_dem_that_is_not_2d():
    with pytest.raises(InputError, match=r"elevation_m must be a 2-D \(ny, nx\) array, got shape \(2, 3, 4\)"):
        shadow_sweep(np.zeros((2, 3, 4)), dx_m=10.0, dy_m=10.0, azimuth_deg=0.0, altitude_deg=5.0)


def test_altitudes_below_the_nadir_are_refused():
    hz = horizon_angles(_rough((12, 12), seed=3), dx_m=10.0, dy_m=10.0, n_sectors=8)
    for alt in (-90.5, np.full((12, 12), -90.2)):
        with pytest.raises(InputError, match=r"altitude_deg must be within \[-90, 90\]"):
            shadow_from_horizons(hz, azimuth_deg=0.0, altitude_deg=alt)
    assert shadow_from_horizons(hz, azimuth_deg=0.0, altitude_deg=-90.0).shape == (12, 12)  # the nadir is legal


def test_horizons_are_float32():
    z = _rough((14, 15), seed=4)
    assert horizon_along(z, dx_m=10.0, dy_m=10.0, azimuth_deg=30.0).dtype == np.float32
    assert horizon_tangent_frame(z, np.full(14, 10.0), 10.0, 30.0, 500.0, True, EARTH_RADIUS_M).dtype == np.float32


def test_the_pair_refuses_an_out_array_it_cannot_write_into():
    z = _rough((20, 24), seed=1)
    bad = np.empty((20, 24))  # float64
    with pytest.raises(ValueError, match="out must be a C-contiguous float32 array"):
        horizon_tangent_pair(z, np.full(20, 10.0), 10.0, 0.0, 500.0, True, EARTH_RADIUS_M, out=bad)


def test_the_pair_at_a_line_family_tie_keeps_every_knob():
    # as test_paired_sectors_at_a_line_family_tie_equal_single_sweeps, with knobs away from their
    # defaults (near field, sub-steps, anchoring): the two single sweeps the pair falls back to get them
    z = _rough((50, 60), seed=12)
    dy = 30.0
    dx, ties = _tie_spacing(z, dy, origin=(7, 3))
    dxr = np.full(z.shape[0], dx)
    kw = dict(near=1, sub_rows=1, sub_steps=2, origin=(7, 3))
    for q in ties:
        a, b = horizon_tangent_pair(z, dxr, dy, 30.0 * q, 900.0, True, EARTH_RADIUS_M, **kw)
        np.testing.assert_allclose(a, horizon_tangent_frame(z, dxr, dy, 30.0 * q, 900.0, True, EARTH_RADIUS_M, **kw),
                                   atol=2e-6, rtol=0)
        np.testing.assert_allclose(b, horizon_tangent_frame(z, dxr, dy, 30.0 * q + 180.0, 900.0, True,
                                                            EARTH_RADIUS_M, **kw), atol=2e-6, rtol=0)
        # and the knobs matter here: the defaults give other horizons
        a_default = horizon_tangent_frame(z, dxr, dy, 30.0 * q, 900.0, True, EARTH_RADIUS_M)
        assert np.abs(a_default - a).max() > 1e-4


def test_the_search_distance_must_be_positive():
    z = _rough((8, 9), seed=5)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(InputError, match=r"max_distance_m must be > 0 \[m\] or None \(unlimited\)"):
            horizon_angles(z, dx_m=10.0, dy_m=10.0, max_distance_m=bad)
    # half a metre is a search distance (shorter than a cell: no terrain in reach but the near field's)
    assert horizon_angles(z, dx_m=10.0, dy_m=10.0, n_sectors=4, max_distance_m=0.5).shape == (4, 8, 9)


@pytest.mark.parametrize("dy", [0.0, -30.0, float("nan"), float("inf")])
def test_the_grid_check_refuses_a_bad_row_spacing_north_south(dy):
    with pytest.raises(InputError, match=r"dy_m must be finite and > 0 \[m\]"):
        horizon_along(np.zeros((4, 6)), dx_m=10.0, dy_m=dy, azimuth_deg=0.0)


def test_a_sub_metre_grid_is_a_grid():
    z = _rough((10, 12), seed=6, scale=0.01)
    assert np.all(np.isfinite(horizon_along(z, dx_m=0.5, dy_m=0.25, azimuth_deg=45.0)))
