"""Terrain once per run: the DEM of a config (:func:`load_dem`), its geometry, normals and the
horizons and sky view the scene's terrain plan asks for (:func:`prepare_terrain`), and the coarse
grid the plan bounds altitudes with (:func:`coarse_grid`)."""
from __future__ import annotations

import numpy as np

from ..errors import DEMError
from .engine import PreparedTerrain, Stages, coarse_index
from .stages import as_pipeline


def load_dem(spec, *, crs=None, bbox=None):
    """Open the DEM of a config: a path, a list of tiles, a glob, or ``builtin:jacksboro``."""
    from ..terrain.sample import is_builtin, open_builtin

    if is_builtin(spec) or (isinstance(spec, (list, tuple)) and len(spec) == 1 and is_builtin(spec[0])):
        dem = open_builtin(spec if isinstance(spec, str) else spec[0])
        if bbox is not None:
            from ..terrain.readers import crop_bbox

            dem = crop_bbox(dem, bbox)
        return dem
    from ..terrain import open_dem

    return open_dem(spec, crs=crs, bbox=bbox)


def prepare_terrain(dem, scene, stages: Stages, *, geometry=None, k_norm=1.0) -> PreparedTerrain:
    """Geometry, normals and (when the scene's terrain plan asks) horizons and sky view of a DEM —
    once per run.  ``scene``: a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`."""
    from ..terrain import cell_geometry, normals

    tp = as_pipeline(scene).terrain
    with stages("terrain.geometry"):
        geom = geometry if geometry is not None else cell_geometry(dem)
    with stages("terrain.normals"):
        nrm = normals(dem, method=tp.normals_method, geometry=geom)
    elev = np.asarray(dem.values, dtype=np.float32)
    valid = np.isfinite(elev)
    if not valid.any():
        raise DEMError(f"{dem.attrs.get('source', 'DEM')}: every cell is nodata; nothing to light")
    lat = np.asarray(geom["lat_deg"].values)
    lon = np.asarray(geom["lon_deg"].values)
    if int(geom.attrs.get("geographic", 0)):
        lat, lon = lat[:, :1].copy(), lon[:1, :].copy()  # separable: trig per row / per column
    dx = np.asarray(geom["dx_m"].values)
    dy = np.asarray(geom["dy_m"].values)
    ny, nx = elev.shape
    conv = np.asarray(geom["convergence_deg"].values)
    t = PreparedTerrain(
        elevation_m=elev, valid=valid, lat_deg=lat, lon_deg=lon,
        normal=tuple(np.asarray(nrm[k].values, dtype=np.float32) for k in ("normal_east", "normal_north", "normal_up")),
        slope_deg=np.asarray(nrm["slope_deg"].values, dtype=np.float32),
        aspect_deg=np.asarray(nrm["aspect_deg"].values, dtype=np.float32),
        centre_lat_deg=float(np.broadcast_to(geom["lat_deg"].values, (ny, nx))[ny // 2, nx // 2]),
        centre_lon_deg=float(np.broadcast_to(geom["lon_deg"].values, (ny, nx))[ny // 2, nx // 2]),
        convergence_deg=conv if np.ptp(conv) > 1e-6 else float(conv.flat[0]),
        dx_m=dx, dy_m=float(np.mean(dy)), k_norm=k_norm,
    )
    if tp.horizons:
        from ..terrain import shadows as sh
        from .tiling import Window, horizon_angles_blocked

        with stages("terrain.horizons"):
            # on the global block lattice of geoillum.pipeline.tiling, so that tiled runs are bit-identical
            t.horizons = horizon_angles_blocked(lambda w: elev[w.slices], elev.shape, Window(0, ny, 0, nx),
                                                dx_rows_m=row_dx_m(dx, ny), dy_m=t.dy_m,
                                                n_sectors=tp.sectors, max_distance_m=tp.max_distance_m)
        if tp.sky_view:
            with stages("terrain.sky_view"):
                t.sky_view = sh.sky_view_factor(t.horizons, slope_deg=t.slope_deg, aspect_deg=t.aspect_deg)
    if tp.shadows:
        t.dx_m = row_dx_m(dx, ny)
    return t


def row_dx_m(dx, ny):
    """Per-row east-west spacing for the shadow kernels (mean over a row on projected grids) [m].

    A geographic row whose cell centres lie on a pole has no east-west spacing (its cells are
    one point); the kernels need one, so it gets the mean width of such a cell over its
    half-cell cap, a quarter of the next row's spacing (R·Δλ·Δφ/4 against R·Δλ·Δφ).
    """
    dx = np.asarray(dx, dtype=np.float64)
    if dx.ndim == 0:
        return float(dx)
    rows = dx if dx.ndim == 1 else dx.mean(axis=1)
    pole = ~(rows > 0.0)
    if pole.any() and (~pole).any():
        rows = np.where(pole, 0.25 * float(np.min(rows[~pole])), rows)
    return rows


def coarse_grid(geom, ny, nx, n=9):
    """A coarse grid of cell centres and its half-diagonal [deg of arc]: no cell is farther than that
    from its nearest node (the plan's bound, :func:`geoillum.pipeline.plan.tile_altitude_bounds`).

    The nodes are every ``max(1, (cells − 1) // (n − 1))``-th row and column plus the last
    (edges included): from ``min(cells, n)`` to ``2n − 2`` a side (every cell while a side has
    fewer than ``2n − 1`` cells)."""
    ri, ci = coarse_index(ny, max(1, (ny - 1) // (n - 1))), coarse_index(nx, max(1, (nx - 1) // (n - 1)))
    lat = np.broadcast_to(geom["lat_deg"].values, (ny, nx))[np.ix_(ri, ci)]
    lon = np.broadcast_to(geom["lon_deg"].values, (ny, nx))[np.ix_(ri, ci)]
    half = 0.0
    if lat.shape[0] > 1 and lat.shape[1] > 1:
        diag = _arc_deg(lat[:-1, :-1], lon[:-1, :-1], lat[1:, 1:], lon[1:, 1:])
        anti = _arc_deg(lat[1:, :-1], lon[1:, :-1], lat[:-1, 1:], lon[:-1, 1:])
        half = 0.5 * float(max(diag.max(), anti.max()))
    elif lat.size > 1:
        half = 0.5 * float(_arc_deg(lat.ravel()[:-1], lon.ravel()[:-1], lat.ravel()[1:], lon.ravel()[1:]).max())
    if int(geom.attrs.get("geographic", 0)) and lat.size > 1:
        # a lat/lon cell is no parallelogram near a pole: its equatorward row bulges, and a cell
        # there can lie beyond half the diagonal from every node (9 % on a polar cap).  Bound the
        # arc to the corner nearest in latitude and in longitude instead: hav ≤ sin²(Δφ/4) +
        # cos²φ_eq·sin²(Δλ/4), φ_eq the row of the two nearer the equator.
        p = np.radians(lat[:, 0])
        p0, p1 = (p[:-1], p[1:]) if p.size > 1 else (p, p)
        c_eq = np.where(p0 * p1 <= 0.0, 1.0, np.cos(np.minimum(np.abs(p0), np.abs(p1))))  # 1 across the equator
        dl = np.radians(np.abs((np.diff(lon[0, :]) + 180.0) % 360.0 - 180.0)) if lon.shape[1] > 1 else np.zeros(1)
        hav = np.sin(np.abs(p1 - p0) / 4)[:, None] ** 2 + (c_eq[:, None] * np.sin(dl / 4)[None, :]) ** 2
        half = max(half, float(np.degrees(2 * np.arcsin(np.sqrt(np.clip(hav.max(), 0, 1))))))
    return lat, lon, half


def _arc_deg(lat1, lon1, lat2, lon2):
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dl = np.radians(lon2 - lon1)
    h = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return np.degrees(2 * np.arcsin(np.sqrt(np.clip(h, 0, 1))))
