"""Where a raster lies: :class:`Georef`, its CRS and GDAL geotransform.

Used by every writer and reader of :mod:`geoillum.io` (EXR stacks, NetCDF, Zarr, GeoTIFF).
In an EXR part the geotransform is stored as GDAL's EXR driver reads it: ``gdal:crsWkt``
(string) and ``gdal:geoTransform``, an ``m33d`` matrix ``[[dx, rx, x0], [ry, dy, y0],
[0, 0, 1]]`` (see :meth:`Georef.m33` and :mod:`geoillum.io.exr`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError

__all__ = ["Georef"]


@dataclasses.dataclass(frozen=True)
class Georef:
    """Where a raster lies: CRS and GDAL geotransform of the pixel-corner grid.

    Parameters
    ----------
    crs_wkt : str
        The CRS as WKT.
    geotransform : tuple of 6 float
        GDAL order ``(x0, dx, rx, y0, ry, dy)``: ``X = x0 + col*dx + row*rx``,
        ``Y = y0 + col*ry + row*dy`` at pixel corners [CRS units].
    width, height : int
        Raster size [cells] (``nx``, ``ny``).
    """

    crs_wkt: str
    geotransform: tuple[float, float, float, float, float, float]
    width: int
    height: int

    def __post_init__(self):
        gt = tuple(float(v) for v in self.geotransform)
        if len(gt) != 6 or not all(math.isfinite(v) for v in gt):
            raise InputError(f"geotransform must be 6 finite numbers (x0, dx, rx, y0, ry, dy), got {self.geotransform!r}")
        object.__setattr__(self, "geotransform", gt)
        if int(self.width) < 1 or int(self.height) < 1:
            raise InputError(f"width and height must be >= 1, got {self.width!r} x {self.height!r}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def from_dem(cls, dem) -> "Georef":
        """Georef of a DEM ``DataArray`` (house convention: attrs ``crs_wkt``, ``transform``).

        ``transform`` is rasterio/affine order ``(a, b, c, d, e, f)``; GDAL order is
        ``(c, a, b, f, d, e)``.
        """
        try:
            wkt = dem.attrs["crs_wkt"]
            a, b, c, d, e, f = (float(v) for v in tuple(dem.attrs["transform"])[:6])
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                "DEM needs attrs 'crs_wkt' (str) and 'transform' (6 numbers, affine order a..f) "
                f"as returned by geoillum.open_dem: {exc}"
            ) from exc
        ny, nx = dem.sizes["y"], dem.sizes["x"]
        return cls(str(wkt), (c, a, b, f, d, e), nx, ny)

    @classmethod
    def from_dataset(cls, ds) -> "Georef":
        """Georef of a Dataset/DataArray with a ``spatial_ref`` coordinate (``crs_wkt``, ``GeoTransform``)."""
        try:
            sr = ds["spatial_ref"].attrs
            wkt = sr.get("crs_wkt") or sr["spatial_ref"]
            gt = tuple(float(v) for v in str(sr["GeoTransform"]).split())
        except (KeyError, ValueError) as exc:
            raise InputError(
                "dataset needs a 'spatial_ref' coordinate with 'crs_wkt' and 'GeoTransform' attrs "
                f"(as made by geoillum.open_stack or open_dem): {exc}"
            ) from exc
        return cls(wkt, gt, ds.sizes["x"], ds.sizes["y"])

    @property
    def affine(self) -> tuple[float, float, float, float, float, float]:
        """The same transform in rasterio/affine order ``(a, b, c, d, e, f)``."""
        x0, dx, rx, y0, ry, dy = self.geotransform
        return (dx, rx, x0, ry, dy, y0)

    def m33(self) -> np.ndarray:
        """GDAL EXR's ``gdal:geoTransform`` matrix ``[[dx, rx, x0], [ry, dy, y0], [0, 0, 1]]``."""
        x0, dx, rx, y0, ry, dy = self.geotransform
        return np.array([[dx, rx, x0], [ry, dy, y0], [0.0, 0.0, 1.0]], dtype=np.float64)

    @classmethod
    def from_m33(cls, crs_wkt: str, m33, width: int, height: int) -> "Georef":
        m = np.asarray(m33, dtype=np.float64).reshape(3, 3)
        return cls(crs_wkt, (m[0, 2], m[0, 0], m[0, 1], m[1, 2], m[1, 0], m[1, 1]), width, height)

    def window(self, row0: int, col0: int, height: int, width: int) -> "Georef":
        """The georef of the ``height`` x ``width`` cells whose first cell is ``(row0, col0)``.

        The same arithmetic as rasterio's ``transform * Affine.translation(col0, row0)``:
        the window's corner is the grid's pixel-corner point ``(col0, row0)`` [CRS units].
        """
        x0, dx, rx, y0, ry, dy = self.geotransform
        r, c = int(row0), int(col0)
        return Georef(self.crs_wkt, (x0 + c * dx + r * rx, dx, rx, y0 + c * ry + r * dy, ry, dy),
                      int(width), int(height))

    def _require_north_up(self):
        if self.geotransform[2] != 0.0 or self.geotransform[4] != 0.0:
            raise InputError(
                f"geotransform {self.geotransform!r} is rotated (rx, ry != 0): it has no 1-D x/y "
                "coordinates; warp the DEM to a north-up grid first (gdalwarp)"
            )

    def x_coords(self) -> np.ndarray:
        """Cell-centre x of each column [CRS units] (north-up grids only)."""
        self._require_north_up()
        x0, dx = self.geotransform[:2]
        return x0 + (np.arange(self.width) + 0.5) * dx

    def y_coords(self) -> np.ndarray:
        """Cell-centre y of each row [CRS units] (north-up grids only)."""
        self._require_north_up()
        y0, dy = self.geotransform[3], self.geotransform[5]
        return y0 + (np.arange(self.height) + 0.5) * dy

    def gdal_geotransform_str(self) -> str:
        """Space-separated geotransform, the ``GeoTransform`` attribute GDAL/rioxarray read."""
        return " ".join(repr(v) for v in self.geotransform)
