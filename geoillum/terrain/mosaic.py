"""Mosaic adjacent DEM tiles into one grid (longitudes unwrapped across the antimeridian)."""
from __future__ import annotations

import numpy as np
import xarray as xr

from ..errors import DEMError

#: alignment tolerance, as a fraction of a cell
ALIGN_TOL_CELLS = 1e-3


def mosaic(tiles: list[xr.DataArray]) -> xr.DataArray:
    """Paste adjacent tiles on one common grid; NaN where no tile covers a cell.

    Tiles must share the CRS and the cell size, lie on one lattice, and form one connected
    group (edges touching or overlapping).  Overlapping cells (the shared first/last rows of
    point-registered SRTM tiles) take the first tile's valid value.  On geographic grids a set
    of tiles that straddles +-180 deg is unwrapped, so that x runs continuously past 180.
    """
    import pyproj

    from .dem import build_dem

    first = tiles[0]
    names = [t.attrs["source"] for t in tiles]
    crs0 = pyproj.CRS.from_wkt(first.attrs["crs_wkt"])
    a, _, _, _, e, _ = first.attrs["transform"]
    boxes = []
    for t, name in zip(tiles, names):
        ta, _, tc, _, te, tf = t.attrs["transform"]
        if not pyproj.CRS.from_wkt(t.attrs["crs_wkt"]).equals(crs0, ignore_axis_order=True):
            raise DEMError(f"{name!r} has a different CRS from {names[0]!r}; reproject the tiles "
                           f"to one CRS (gdalwarp -t_srs) before mosaicking")
        if not (np.isclose(ta, a, rtol=1e-9, atol=0) and np.isclose(te, e, rtol=1e-9, atol=0)):
            raise DEMError(f"{name!r} has cell size ({ta}, {te}), {names[0]!r} has ({a}, {e}); "
                           f"resample the tiles to one cell size before mosaicking")
        if t.attrs["registration"] != first.attrs["registration"]:
            raise DEMError(f"{name!r} is {t.attrs['registration']}-registered but {names[0]!r} is "
                           f"{first.attrs['registration']}-registered; mosaic like with like")
        ny, nx = t.shape
        boxes.append([tc, tc + ta * nx, tf + te * ny, tf])  # left, right, bottom, top (a>0,e<0)
    boxes = np.array(boxes)
    if crs0.is_geographic:
        left, right = boxes[:, 0], boxes[:, 1]
        if right.max() - left.min() > 180.0:  # straddles the antimeridian: unwrap the west part
            centre = (left + right) / 2
            boxes[centre < 0, :2] += 360.0
    _check_connected(boxes, abs(a), abs(e), names)
    left, top = boxes[:, 0].min(), boxes[:, 3].max()
    nx = int(round((boxes[:, 1].max() - left) / abs(a)))
    ny = int(round((top - boxes[:, 2].min()) / abs(e)))
    z = np.full((ny, nx), np.nan, dtype=np.result_type(*[t.dtype for t in tiles]))
    for t, box, name in zip(tiles, boxes, names):
        cx, cy = (box[0] - left) / abs(a), (top - box[3]) / abs(e)
        j0, i0 = int(round(cx)), int(round(cy))
        if abs(cx - j0) > ALIGN_TOL_CELLS or abs(cy - i0) > ALIGN_TOL_CELLS:
            raise DEMError(f"{name!r} is not on the same cell lattice as {names[0]!r} (offset "
                           f"{cx - j0:+.4f}, {cy - i0:+.4f} cells); resample it to align")
        dst = z[i0:i0 + t.shape[0], j0:j0 + t.shape[1]]
        src = t.values
        fill = np.isnan(dst) & ~np.isnan(src)
        dst[fill] = src[fill]
    transform = (abs(a), 0.0, left, 0.0, -abs(e), top)
    units = {t.attrs.get("vertical_unit") for t in tiles}
    dem = build_dem(z, transform=transform, crs=first.attrs["crs_wkt"],
                    registration=first.attrs["registration"], source=";".join(names),
                    nodata=first.attrs.get("nodata"), vertical_unit="m")
    dem.attrs["vertical_unit"] = "/".join(sorted(str(u) for u in units))
    dem.attrs["tiles"] = tuple(names)
    return dem


def _check_connected(boxes, px, py, names):
    """Every tile must touch or overlap another, in one group (tolerance half a cell)."""
    n = len(boxes)
    tol_x, tol_y = 0.5 * px, 0.5 * py

    def touches(i, j):
        bi, bj = boxes[i], boxes[j]
        gap_x = max(bi[0], bj[0]) - min(bi[1], bj[1])
        gap_y = max(bi[2], bj[2]) - min(bi[3], bj[3])
        # share an edge (or overlap): no gap in one axis and at least touching in the other
        return (gap_x <= tol_x and gap_y < -tol_y) or (gap_y <= tol_y and gap_x < -tol_x)

    group, frontier = {0}, [0]
    while frontier:
        i = frontier.pop()
        for j in range(n):
            if j not in group and touches(i, j):
                group.add(j)
                frontier.append(j)
    if len(group) != n:
        lost = [names[k] for k in range(n) if k not in group]
        raise DEMError(f"tiles {lost!r} are not adjacent to {names[0]!r} (no shared edge); "
                       f"mosaic only neighbouring tiles, or open them separately")
