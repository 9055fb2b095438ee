"""Brute-force reference shadows: march a ray from every cell centre (the study's reference).

The tests import it too (through ``tests/raymarch.py``). A deliberately simple algorithm:
step along the source azimuth in small fixed metric steps, sample the DEM bilinearly (nearest
valid cell next to nodata) and compare the curved-earth elevation angle of every sample with
the source altitude.  No hull, no sectors, no interpolation between sweep lines.
"""
from __future__ import annotations

import numpy as np

EARTH_RADIUS_M = 6371008.8  #: IUGG mean Earth radius [m]


def _sample(z, r, c):
    ny, nx = z.shape
    r0 = np.clip(np.floor(r).astype(np.int64), 0, ny - 2 if ny > 1 else 0)
    c0 = np.clip(np.floor(c).astype(np.int64), 0, nx - 2 if nx > 1 else 0)
    fr, fc = r - r0, c - c0
    r1, c1 = np.minimum(r0 + 1, ny - 1), np.minimum(c0 + 1, nx - 1)
    val = (z[r0, c0] * (1 - fr) * (1 - fc) + z[r0, c1] * (1 - fr) * fc
           + z[r1, c0] * fr * (1 - fc) + z[r1, c1] * fr * fc)
    bad = ~np.isfinite(val)
    if bad.any():
        val[bad] = z[np.clip(np.rint(r[bad]).astype(np.int64), 0, ny - 1),
                     np.clip(np.rint(c[bad]).astype(np.int64), 0, nx - 1)]
    return val


def ray_march_shadow(z, *, dx_m, dy_m, azimuth_deg, altitude_deg, max_distance_m=None, curvature=True,
                     step_cells=0.25, earth_radius_m=EARTH_RADIUS_M):
    """Reference shadow mask (1 shadow, 0 lit, 255 nodata) by ray marching.

    Parameters
    ----------
    z : array_like (ny, nx) — elevation [m], NaN nodata, row 0 north
    dx_m : float or array_like (ny,) — east-west spacing per row [m]
    dy_m : float — north-south spacing [m]
    azimuth_deg, altitude_deg : float — source direction, clockwise from grid north [deg]
    max_distance_m : float or None — search distance [m]
    step_cells : float — march step as a fraction of the smallest spacing [-]
    """
    z = np.asarray(z, dtype=np.float64)
    ny, nx = z.shape
    dx_rows = np.broadcast_to(np.asarray(dx_m, dtype=np.float64), (ny,)).copy()
    dy = float(dy_m)
    az = np.radians(azimuth_deg)
    sa, ca = np.sin(az), np.cos(az)
    tan_alt = np.tan(np.radians(altitude_deg))
    step = step_cells * min(dy, dx_rows.min())
    dmax = np.inf if max_distance_m is None else float(max_distance_m)
    zmax = np.nanmax(z)
    rr, cc = np.meshgrid(np.arange(ny, dtype=np.float64), np.arange(nx, dtype=np.float64), indexing="ij")
    z0, r, c = z.ravel().copy(), rr.ravel().copy(), cc.ravel().copy()
    shadow = np.zeros(z0.size, dtype=bool)
    idx = np.nonzero(np.isfinite(z0))[0]
    d = 0.0
    while idx.size:
        d += step
        if d > dmax:
            break
        r[idx] -= step * ca / dy
        rows = np.clip(r[idx], 0, ny - 1)
        c[idx] += step * sa / np.interp(rows, np.arange(ny), dx_rows)
        inside = (r[idx] >= -1e-9) & (r[idx] <= ny - 1 + 1e-9) & (c[idx] >= -1e-9) & (c[idx] <= nx - 1 + 1e-9)
        idx = idx[inside]
        if not idx.size:
            break
        zs = _sample(z, r[idx], c[idx])
        drop = d * d / (2.0 * earth_radius_m) if curvature else 0.0
        hit = np.isfinite(zs) & ((zs - drop - z0[idx]) > d * tan_alt)
        shadow[idx[hit]] = True
        idx = idx[~hit & ((zmax - drop - z0[idx]) > d * tan_alt)]
    out = shadow.astype(np.uint8).reshape(ny, nx)
    out[~np.isfinite(z)] = 255
    return out
