"""The default DEM that ships with the project's dependencies: USGS data inside matplotlib.

``builtin:jacksboro`` is matplotlib's ``jacksboro_fault_dem.npz``: 344×403 int16 elevations
[m] on a 3″ grid near 36.6°N 84.2°W (Jacksboro fault, Tennessee).  Its ``ymin``/``ymax``
are stored reversed (``ymin`` holds the northern edge); the edges are cell edges
(403·dx = xmax − xmin), so the grid is area-registered, with row 0 in the north.
"""
from __future__ import annotations

import pathlib

import numpy as np
import xarray as xr

from ..errors import DEMError

BUILTIN = ("builtin:jacksboro",)


def is_builtin(spec) -> bool:
    return isinstance(spec, str) and spec.startswith("builtin:")


def builtin_path(spec: str) -> str:
    """The file behind a built-in DEM (what a run reads, so that no output may replace it)."""
    if spec != "builtin:jacksboro":
        raise DEMError(f"unknown built-in DEM {spec!r}; available: {', '.join(BUILTIN)}")
    import matplotlib

    return str(pathlib.Path(matplotlib.get_data_path()) / "sample_data" / "jacksboro_fault_dem.npz")


def open_builtin(spec: str) -> xr.DataArray:
    """Open a built-in sample DEM as a geoillum DEM DataArray (see CONTRIBUTING.md)."""
    if spec != "builtin:jacksboro":
        raise DEMError(f"unknown built-in DEM {spec!r}; available: {', '.join(BUILTIN)}")
    from matplotlib import cbook
    from pyproj import CRS

    d = cbook.get_sample_data("jacksboro_fault_dem.npz")
    elev = np.asarray(d["elevation"], dtype=np.float32)
    dx, dy = float(d["dx"]), float(d["dy"])
    west, east = float(d["xmin"]), float(d["xmax"])
    north, south = max(float(d["ymin"]), float(d["ymax"])), min(float(d["ymin"]), float(d["ymax"]))
    ny, nx = elev.shape
    if abs((east - west) / dx - nx) > 1e-6 or abs((north - south) / dy - ny) > 1e-6:
        raise DEMError("builtin:jacksboro: the sample's extent does not match its shape; matplotlib changed it")
    x = west + dx * (np.arange(nx) + 0.5)
    y = north - dy * (np.arange(ny) + 0.5)
    wkt = CRS.from_epsg(4326).to_wkt()
    transform = (dx, 0.0, west, 0.0, -dy, north)
    gt = f"{west} {dx} 0 {north} 0 {-dy}"
    da = xr.DataArray(elev, dims=("y", "x"), coords={"y": y, "x": x}, name="elevation")
    da = da.assign_coords(spatial_ref=xr.DataArray(0, attrs={"crs_wkt": wkt, "spatial_ref": wkt, "GeoTransform": gt}))
    da.attrs.update(crs_wkt=wkt, transform=transform, registration="area", source=spec, nodata=np.nan,
                    units="m", long_name="elevation")
    return da
