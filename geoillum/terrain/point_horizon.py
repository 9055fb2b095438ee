"""The terrain horizon seen from one point: the elevation angle of the highest terrain in each
true azimuth (for terrain-aware rise and set times, :mod:`geoillum.astro.almanac`).

Each azimuth is walked along the geodesic from the point (GeographicLib through pyproj's
``Geod``, on the DEM's own ellipsoid) in steps of half a cell; the DEM is sampled bilinearly
at each step (in its own CRS), the ground falls below the point's tangent plane by the Earth's
curvature (:func:`geoillum.terrain.geometry.curvature_drop_m`, no terrestrial refraction), and
the horizon is the largest elevation angle.  The walk stops at ``max_distance_m`` or at the
DEM's edge; nodata samples (a lake, a void) hide nothing.  Beyond the walk the Earth itself
stands: no horizon is lower than the sea-level horizon's dip below the eye,
−acos(R / (R + h)).  Pure: it reads the DEM ``DataArray`` it is given.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from ..errors import InputError
from .geometry import curvature_drop_m, ellipsoid_of, radius_of_curvature_m


def _bilinear(z, fr, fc):
    """``z`` at fractional (row, col) indices; NaN outside the grid or next to nodata."""
    ny, nx = z.shape
    r0, c0 = np.floor(fr).astype(int), np.floor(fc).astype(int)
    ok = (r0 >= 0) & (c0 >= 0) & (r0 + 1 < ny) & (c0 + 1 < nx)
    r0c, c0c = np.clip(r0, 0, ny - 2), np.clip(c0, 0, nx - 2)
    tr, tc = fr - r0c, fc - c0c
    v = (z[r0c, c0c] * (1 - tr) * (1 - tc) + z[r0c + 1, c0c] * tr * (1 - tc)
         + z[r0c, c0c + 1] * (1 - tr) * tc + z[r0c + 1, c0c + 1] * tr * tc)
    return np.where(ok, v, np.nan)


def horizon_profile_deg(dem: xr.DataArray, latitude_deg: float, longitude_deg: float, *,
                        azimuths_deg=None, max_distance_m: float = 20000.0, observer_height_m: float = 0.0):
    """Terrain horizon angles around a point.

    Parameters
    ----------
    dem : xarray.DataArray — from :func:`geoillum.open_dem`
    latitude_deg, longitude_deg : float — the point [deg]
    azimuths_deg : array_like, optional — true azimuths [deg] (default every 1°)
    max_distance_m : float — how far to look [m]
    observer_height_m : float — eye height above the ground at the point [m]

    Returns
    -------
    (azimuths_deg, horizon_deg) — ndarrays; horizon angles above the point's tangent plane [deg]
    (at least the sea-level horizon's dip)
    """
    import pyproj

    crs = pyproj.CRS.from_wkt(dem.attrs["crs_wkt"])
    a, _, c, _, e, f = dem.attrs["transform"]
    z = np.asarray(dem.values, dtype=np.float64)
    az = np.arange(0.0, 360.0, 1.0) if azimuths_deg is None else np.asarray(azimuths_deg, dtype=np.float64)
    to_dem = pyproj.Transformer.from_crs(crs.geodetic_crs, crs, always_xy=True)

    def index(lon, lat):
        x, y = to_dem.transform(lon, lat)
        return (np.asarray(y) - f) / e - 0.5, (np.asarray(x) - c) / a - 0.5

    z0 = float(_bilinear(z, *(np.atleast_1d(v) for v in index(longitude_deg, latitude_deg)))[0])
    if not np.isfinite(z0):
        raise InputError(f"the point ({latitude_deg:g}, {longitude_deg:g}) is outside {dem.attrs.get('source')!r} "
                         f"or on nodata; give a place inside the DEM")
    a_m, flattening = ellipsoid_of(crs)  # (a sphere: flattening 0)
    geod = pyproj.Geod(a=a_m, f=flattening)
    from .geometry import cell_geometry

    g = cell_geometry(dem)
    dx, dy = np.asarray(g["dx_m"].values), np.asarray(g["dy_m"].values)
    step = 0.5 * float(min(np.nanmin(dx[dx > 0]), np.nanmin(dy)))  # half a cell [m]
    dist = np.arange(step, float(max_distance_m) + step, step)
    horizon = np.full(az.shape, -90.0)
    for k, azk in enumerate(az):
        lon2, lat2, _ = geod.fwd(np.full(dist.size, longitude_deg), np.full(dist.size, latitude_deg),
                                 np.full(dist.size, azk), dist)
        fr, fc = index(lon2, lat2)
        outside = np.nonzero((fr < 0) | (fc < 0) | (fr > z.shape[0] - 1) | (fc > z.shape[1] - 1))[0]
        n = outside[0] if outside.size else dist.size  # stop at the DEM's edge
        zz = _bilinear(z, fr[:n], fc[:n])
        ok = np.isfinite(zz)  # nodata (a lake, a void) hides nothing: skipped
        if not ok.any():
            continue
        rise = zz[ok] - (z0 + observer_height_m) - curvature_drop_m(dist[:n][ok], lat_deg=latitude_deg, azimuth_deg=azk)
        horizon[k] = float(np.degrees(np.max(np.arctan2(rise, dist[:n][ok]))))
    # beyond the search the Earth itself: at least the sea-level horizon's dip below the eye
    r = radius_of_curvature_m(latitude_deg, az)
    dip = np.degrees(np.arccos(r / (r + max(z0 + observer_height_m, 0.0))))
    return az, np.maximum(horizon, -dip)
