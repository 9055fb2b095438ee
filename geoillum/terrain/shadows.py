"""Cast shadows and sky view for the Sun and the Moon (issue 5): the public API.

Two methods, an accuracy knob (``terrain.shadows`` method):

``"horizons"``
    :func:`horizon_angles` once per DEM for ``n_sectors`` azimuths up to ``max_distance_m``,
    then :func:`shadow_from_horizons` per timestep and per source (linear interpolation of
    the horizon angle between the two neighbouring sector centres). Cheap per timestep.
``"sweep"``
    :func:`shadow_sweep` per timestep and source: the same line sweep along the exact
    source azimuth, unlimited distance by default. Exact up to the sampling of the DEM.

Conventions: ``elevation_m`` is ``(ny, nx)``, row 0 north, azimuth clockwise from grid
north [deg], altitude is the source's *apparent* altitude [deg] (the caller applies
refraction). Earth curvature lowers terrain at distance ``d`` by ``d² / (2 R)``.
Nodata (NaN elevation) neither casts nor receives: horizons are NaN there and shadow
rasters hold :data:`SHADOW_NODATA` (255). Terrain beyond the array edge is open sky:
pass a halo of :func:`shadow_halo_cells` cells from neighbouring tiles to include it.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from .horizons import (EARTH_RADIUS_M, SECTOR_SUB_STEPS, SHADOW_NODATA, compare_kernel, horizon_tangent_frame, horizon_tangent_pair, shadow_from_horizons_kernel, shadow_from_two_planes, darken_from_two_planes, sky_view_kernel, as_dx_rows)

SECTOR_NEAR_CELLS = 4  # default exact near field of horizon_angles [steps]
SWEEP_NEAR_CELLS = 32  # default exact near field of shadow_sweep / horizon_along [steps]

__all__ = [
    "EARTH_RADIUS_M",
    "SHADOW_NODATA",
    "horizon_angles",
    "horizon_along",
    "shadow_from_horizons",
    "apply_shadow_from_horizons",
    "shadow_sweep",
    "sky_view_factor",
    "shadow_halo_cells",
]


def _check_grid(elevation_m, dx_m, dy_m):
    z = np.asarray(elevation_m)
    if z.dtype != np.float32:  # float32 DEMs stay float32 (the kernels compute in float64)
        z = z.astype(np.float64, copy=False)
    if z.ndim != 2:
        raise InputError(f"elevation_m must be a 2-D (ny, nx) array, got shape {z.shape!r}")
    ny, nx = z.shape
    try:
        dx = as_dx_rows(dx_m, ny)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if not np.all(np.isfinite(dx)) or np.any(dx <= 0):
        raise InputError("dx_m must be finite and > 0 [m] (scalar or per row)")
    dy = float(dy_m)
    if not math.isfinite(dy) or dy <= 0:
        raise InputError(f"dy_m must be finite and > 0 [m], got {dy_m!r}")
    return z, dx, dy


def _check_distance(max_distance_m):
    if max_distance_m is None:
        return math.inf
    d = float(max_distance_m)
    if not d > 0:
        raise InputError(f"max_distance_m must be > 0 [m] or None (unlimited), got {max_distance_m!r}")
    return d


def horizon_along(elevation_m, *, dx_m, dy_m, azimuth_deg, max_distance_m=None, curvature=True,
                  earth_radius_m=EARTH_RADIUS_M, near_cells=SWEEP_NEAR_CELLS, index_origin=(0, 0)):
    """Horizon elevation angle of every cell toward one azimuth.

    Parameters
    ----------
    elevation_m : array_like (ny, nx) — elevation [m], NaN = nodata; row 0 is north.
    dx_m : float or array_like (ny,) — east-west cell spacing [m] (per row on geographic grids).
    dy_m : float — north-south cell spacing [m].
    azimuth_deg : float — look direction, clockwise from grid north [deg].
    max_distance_m : float or None — search distance [m]; None = to the array edge.
    curvature : bool — lower terrain at distance d by d²/(2R).
    earth_radius_m : float — R [m].
    near_cells : int — steps marched exactly from the cell centre (bilinear sub-steps).
    index_origin : (int, int) — (row, col) of ``elevation_m[0, 0]`` in the whole DEM.

    Returns
    -------
    numpy.ndarray (ny, nx) float32 — horizon angle [rad]; -pi/2 where no terrain is seen
    (open sky); NaN on nodata.
    """
    z, dx, dy = _check_grid(elevation_m, dx_m, dy_m)
    d = _check_distance(max_distance_m)
    az = float(azimuth_deg)
    if not math.isfinite(az):
        raise InputError(f"azimuth_deg must be finite, got {azimuth_deg!r}")
    return horizon_tangent_frame(z, dx, dy, az, d, curvature, float(earth_radius_m), near=int(near_cells),
                                 sub_rows=int(near_cells), origin=index_origin)


def horizon_angles(elevation_m, *, dx_m, dy_m, n_sectors=16, max_distance_m=20000.0, curvature=True,
                   earth_radius_m=EARTH_RADIUS_M, near_cells=SECTOR_NEAR_CELLS, index_origin=(0, 0)):
    """Horizon angles for ``n_sectors`` azimuth sectors, precomputed once per DEM.

    Sector ``k`` is centred on azimuth ``360° k / K`` clockwise from grid north; its value is
    the horizon along that central azimuth (as GRASS ``r.horizon``), searched up to
    ``max_distance_m``.

    Parameters
    ----------
    elevation_m : array_like (ny, nx) — elevation [m], NaN = nodata; row 0 is north.
    dx_m : float or array_like (ny,) — east-west spacing [m], scalar or per row.
    dy_m : float — north-south spacing [m].
    n_sectors : int — K, number of azimuth sectors (>= 4).
    max_distance_m : float or None — search distance D [m]; None = unlimited.
    curvature : bool — Earth curvature drop d²/(2R).
    earth_radius_m : float — R [m].
    near_cells : int — steps marched exactly from each cell centre (bilinear, first row in
        sub-steps) before the convex-hull far field takes over; more is slower, more exact.
    index_origin : (int, int) — (row, col) of ``elevation_m[0, 0]`` in the whole DEM: anchors the
        sweep lines so that a tile with its halo reproduces the whole-DEM result.

    Returns
    -------
    numpy.ndarray (K, ny, nx) float32 — horizon elevation angle [rad], -pi/2 for open sky,
    NaN on nodata.
    """
    z, dx, dy = _check_grid(elevation_m, dx_m, dy_m)
    d = _check_distance(max_distance_m)
    k = int(n_sectors)
    if k != n_sectors or k < 4:
        raise InputError(f"n_sectors must be an integer >= 4, got {n_sectors!r}")
    out = np.empty((k,) + z.shape, dtype=np.float32)
    cache = {}  # the four sweep frames of the DEM and the work arrays, shared by the sectors
    kw = dict(near=int(near_cells), sub_rows=1, origin=index_origin, sub_steps=SECTOR_SUB_STEPS, cache=cache)
    if k % 2 == 0:  # opposite sectors share their sweep lines and hulls
        half = k // 2
        for q in range(half):
            horizon_tangent_pair(z, dx, dy, 360.0 * q / k, d, curvature, float(earth_radius_m), out=out[q],
                                 out_opposite=out[q + half], **kw)
    else:
        for q in range(k):
            horizon_tangent_frame(z, dx, dy, 360.0 * q / k, d, curvature, float(earth_radius_m), out=out[q], **kw)
    return out


def _field(value, shape, name):
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        return np.full(shape, float(a))
    if a.shape != shape:
        raise InputError(f"{name} must be a scalar or an array of shape {shape}, got {a.shape}")
    return np.ascontiguousarray(a)


def _check_altitude(alt):
    finite = alt[np.isfinite(alt)]
    if finite.size and (finite.min() < -90.0 or finite.max() > 90.0):
        raise InputError("altitude_deg must be within [-90, 90] (apparent altitude), got "
                         f"[{finite.min()!r}, {finite.max()!r}]")


def shadow_from_horizons(horizons, *, azimuth_deg, altitude_deg):
    """Cast shadow from precomputed sector horizons (method ``"horizons"``).

    The horizon toward the source is interpolated linearly (in angle) between the two
    sector centres around ``azimuth_deg``; the cell is in shadow when that horizon is
    strictly above the source: ``h(az) > altitude``.

    Parameters
    ----------
    horizons : numpy.ndarray (K, ny, nx) — from :func:`horizon_angles` [rad].
    azimuth_deg : float or array_like (ny, nx) — source azimuth [deg], clockwise from grid north.
    altitude_deg : float or array_like (ny, nx) — apparent source altitude [deg].

    Returns
    -------
    numpy.ndarray (ny, nx) uint8 — 1 shadow, 0 lit, 255 nodata (or NaN direction).
    """
    hz = np.asarray(horizons)
    if hz.ndim != 3:
        raise InputError(f"horizons must be (n_sectors, ny, nx), got shape {hz.shape!r}")
    if hz.dtype != np.float32:
        hz = hz.astype(np.float32)
    shape = hz.shape[1:]
    out = np.empty(shape, dtype=np.uint8)
    if np.ndim(azimuth_deg) == 0 and np.ndim(altitude_deg) == 0:
        # one direction per tile: interpolate between two planes only
        alt = float(altitude_deg)
        _check_altitude(np.array([alt]))
        az = float(azimuth_deg)
        if not (math.isfinite(az) and math.isfinite(alt)):
            out[:] = SHADOW_NODATA
            return out
        k = hz.shape[0]
        u = (az % 360.0) / (360.0 / k)
        k0 = int(math.floor(u))
        f = u - k0
        k0 %= k
        shadow_from_two_planes(hz[k0], hz[(k0 + 1) % k], f, math.radians(alt), out)
        return out
    az = _field(azimuth_deg, shape, "azimuth_deg")
    alt = _field(altitude_deg, shape, "altitude_deg")
    _check_altitude(alt)
    shadow_from_horizons_kernel(np.ascontiguousarray(hz), az, np.radians(alt), out)
    return out


def apply_shadow_from_horizons(values, horizons, *, azimuth_deg, altitude_deg):
    """Fused per-timestep step: zero ``values`` (e.g. a lux channel) in place where shadowed.

    Same rule as :func:`shadow_from_horizons` for one direction per tile (scalar azimuth and
    altitude), in one pass over the grid; nodata cells become NaN.

    Parameters
    ----------
    values : numpy.ndarray (ny, nx) float32 or float64 — modified in place [any unit].
    horizons : numpy.ndarray (K, ny, nx) float32 — from :func:`horizon_angles` [rad].
    azimuth_deg, altitude_deg : float — source direction [deg] (apparent altitude).

    Returns
    -------
    numpy.ndarray (ny, nx) uint8 — the shadow raster (1 shadow, 0 lit, 255 nodata).
    """
    hz = np.asarray(horizons)
    if hz.ndim != 3 or hz.dtype != np.float32:
        raise InputError("horizons must be a float32 (n_sectors, ny, nx) array from horizon_angles")
    if values.shape != hz.shape[1:]:
        raise InputError(f"values must have shape {hz.shape[1:]}, got {values.shape}")
    if np.ndim(azimuth_deg) or np.ndim(altitude_deg):
        sh = shadow_from_horizons(hz, azimuth_deg=azimuth_deg, altitude_deg=altitude_deg)
        values[sh == 1] = 0
        values[sh == SHADOW_NODATA] = np.nan
        return sh
    alt = float(altitude_deg)
    _check_altitude(np.array([alt]))
    k = hz.shape[0]
    u = (float(azimuth_deg) % 360.0) / (360.0 / k)
    k0 = int(math.floor(u))
    out = np.empty(hz.shape[1:], dtype=np.uint8)
    darken_from_two_planes(values, hz[k0 % k], hz[(k0 + 1) % k], u - k0, math.radians(alt), out)
    return out


def _circular_mean_deg(az):
    a = np.radians(az[np.isfinite(az)])
    if a.size == 0:
        raise InputError("azimuth_deg has no finite value")
    return math.degrees(math.atan2(np.sin(a).mean(), np.cos(a).mean())) % 360.0


def shadow_sweep(elevation_m, *, dx_m, dy_m, azimuth_deg, altitude_deg, max_distance_m=None, curvature=True,
                 earth_radius_m=EARTH_RADIUS_M, near_cells=SWEEP_NEAR_CELLS, index_origin=(0, 0)):
    """Exact per-timestep cast shadow: one line sweep along the source azimuth (method ``"sweep"``).

    Parameters
    ----------
    elevation_m : array_like (ny, nx) — elevation [m], NaN = nodata.
    dx_m : float or array_like (ny,) — east-west spacing [m].
    dy_m : float — north-south spacing [m].
    azimuth_deg : float or array_like (ny, nx) — source azimuth [deg]; the sweep uses one azimuth
        per call, the circular mean of an array (the spread over a tile is tiny).
    altitude_deg : float or array_like (ny, nx) — apparent source altitude [deg], per cell allowed.
    max_distance_m : float or None — search distance [m]; None = to the array edge.
    curvature : bool — Earth curvature drop d²/(2R).
    earth_radius_m : float — R [m].
    near_cells : int — steps marched exactly (bilinear, 4 sub-steps per row) from each cell
        centre before the convex-hull far field takes over.
    index_origin : (int, int) — (row, col) of ``elevation_m[0, 0]`` in the whole DEM: anchors the
        sweep lines so that a tile with its halo reproduces the whole-DEM result.

    Returns
    -------
    numpy.ndarray (ny, nx) uint8 — 1 shadow, 0 lit, 255 nodata.
    """
    z, dx, dy = _check_grid(elevation_m, dx_m, dy_m)
    d = _check_distance(max_distance_m)
    alt = _field(altitude_deg, z.shape, "altitude_deg")
    _check_altitude(alt)
    az_arr = np.asarray(azimuth_deg, dtype=np.float64)
    az = float(az_arr) if az_arr.ndim == 0 else _circular_mean_deg(az_arr)
    if not math.isfinite(az):
        raise InputError(f"azimuth_deg must be finite, got {azimuth_deg!r}")
    out = np.empty(z.shape, dtype=np.uint8)
    if np.all(alt[np.isfinite(alt)] >= 90.0):
        # zenith: no terrain can rise above 90 deg
        out[:] = 0
        out[~np.isfinite(z) | ~np.isfinite(alt)] = SHADOW_NODATA
        return out
    h = horizon_tangent_frame(z, dx, dy, az, d, curvature, float(earth_radius_m), near=int(near_cells),
                              sub_rows=int(near_cells), origin=index_origin)
    compare_kernel(np.ascontiguousarray(h), np.radians(alt), out)
    return out


def sky_view_factor(horizons, *, slope_deg=None, aspect_deg=None):
    """Sky-view factor: the fraction of diffuse (isotropic) sky light a cell receives.

    Horizontal cell (``slope_deg`` None), with horizons clipped at 0:

    .. math:: V = \\frac{1}{K} \\sum_k \\cos^2 \\max(h_k, 0)

    Tilted cell, slope ``S`` facing aspect ``A`` (after Dozier & Marks 1990), with
    the effective horizon ``h'_k = max(h_k, 0, h^p_k)``, ``tan h^p_k = -tan S cos(φ_k - A)`` the
    plane's own horizon, and zenith angle ``H_k = π/2 - h'_k``:

    .. math:: V = \\frac{1}{K} \\sum_k \\left[\\cos S \\sin^2 H_k +
              \\sin S \\cos(φ_k - A) (H_k - \\sin H_k \\cos H_k)\\right]

    which gives 1 on a flat plane and (1 + cos S)/2 on an infinite tilted plane.

    Parameters
    ----------
    horizons : numpy.ndarray (K, ny, nx) — horizon angles [rad] from :func:`horizon_angles`.
    slope_deg : array_like (ny, nx) or None — surface slope [deg].
    aspect_deg : array_like (ny, nx) or None — downslope azimuth [deg], clockwise from grid north.

    Returns
    -------
    numpy.ndarray (ny, nx) float32 — sky-view factor in [0, 1]; NaN on nodata.
    """
    hz = np.asarray(horizons)
    if hz.ndim != 3:
        raise InputError(f"horizons must be (n_sectors, ny, nx), got shape {hz.shape!r}")
    hz = np.ascontiguousarray(hz, dtype=np.float32)
    shape = hz.shape[1:]
    use_slope = slope_deg is not None
    if use_slope != (aspect_deg is not None):
        raise InputError("slope_deg and aspect_deg must be given together (or neither)")
    if use_slope:
        sl = np.radians(_field(slope_deg, shape, "slope_deg"))
        asp = np.radians(_field(aspect_deg, shape, "aspect_deg"))
    else:
        sl = np.zeros((1, 1))
        asp = np.zeros((1, 1))
    out = np.empty(shape, dtype=np.float32)
    sky_view_kernel(hz, sl, asp, use_slope, out)
    return out


def shadow_halo_cells(*, relief_m, min_altitude_deg, cell_size_m, max_distance_m, curvature=True,
                      earth_radius_m=EARTH_RADIUS_M):
    """Longest possible cast shadow, in cells: the halo a tile needs from its neighbours.

    A peak ``relief_m`` above a cell shadows it at apparent altitude ``a`` while
    ``relief - d²/(2R) > d tan a``, i.e. up to ``d = R (sqrt(tan² a + 2 relief / R) - tan a)``
    (flat earth: ``relief / tan a``), capped at ``max_distance_m``.

    Parameters
    ----------
    relief_m : float — highest minus lowest elevation of the DEM (or tile plus neighbours) [m].
    min_altitude_deg : float — lowest apparent source altitude that will be shadowed [deg].
    cell_size_m : float — smallest cell spacing [m].
    max_distance_m : float or None — search distance [m] (None = no cap).
    curvature : bool — account for Earth curvature.
    earth_radius_m : float — R [m].

    Returns
    -------
    int — halo width [cells].
    """
    h = float(relief_m)
    if not h >= 0:
        raise InputError(f"relief_m must be >= 0 [m], got {relief_m!r}")
    cs = float(cell_size_m)
    if not cs > 0:
        raise InputError(f"cell_size_m must be > 0 [m], got {cell_size_m!r}")
    a = float(min_altitude_deg)
    if not -90.0 <= a <= 90.0:
        raise InputError(f"min_altitude_deg must be within [-90, 90], got {min_altitude_deg!r}")
    cap = math.inf if max_distance_m is None else float(max_distance_m)
    if h == 0 or a >= 90.0:
        return 0
    t = math.tan(math.radians(a))
    if curvature:
        r = float(earth_radius_m)
        d = r * (math.sqrt(t * t + 2.0 * h / r) - t)
    else:
        d = h / t if t > 0 else math.inf
    d = min(d, cap)
    if not math.isfinite(d):
        raise InputError("the shadow is unbounded (altitude <= 0 without curvature): give max_distance_m")
    return int(math.ceil(d / cs))
