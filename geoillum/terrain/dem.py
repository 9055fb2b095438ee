"""The DEM object every reader returns (``CONTRIBUTING.md``'s DEM convention): :func:`build_dem`
assembles an ``xarray.DataArray`` with dims ``(y, x)``, cell-centre coordinates, elevations in
metres (:func:`vertical_factor`), attrs ``crs_wkt``, ``transform``, ``registration``, ``source``,
``nodata`` and a rioxarray-style ``spatial_ref`` coordinate."""
from __future__ import annotations

import numpy as np
import xarray as xr

from ..errors import DEMError

#: vertical unit spellings (lower case) -> metres per unit
VERTICAL_UNITS_M = {
    "m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
    "ft": 0.3048, "foot": 0.3048, "feet": 0.3048, "international foot": 0.3048,
    "us survey foot": 1200.0 / 3937.0, "us_survey_foot": 1200.0 / 3937.0,
    "us-ft": 1200.0 / 3937.0, "ftus": 1200.0 / 3937.0, "foot_us": 1200.0 / 3937.0,
    "us foot": 1200.0 / 3937.0, "survey foot": 1200.0 / 3937.0,
    "km": 1000.0, "kilometre": 1000.0, "kilometer": 1000.0,
    "cm": 0.01, "centimetre": 0.01, "centimeter": 0.01, "dm": 0.1, "mm": 0.001,
}


def vertical_factor(unit, source: str) -> float:
    """Metres per declared vertical unit; ``None``/empty means metres."""
    if unit is None or str(unit).strip() == "":
        return 1.0
    key = str(unit).strip().lower().replace("  ", " ")
    if key in VERTICAL_UNITS_M:
        return VERTICAL_UNITS_M[key]
    raise DEMError(f"{source!r} declares vertical unit {unit!r}, which geoillum cannot convert to "
                   f"metres; known units: {sorted(set(VERTICAL_UNITS_M))!r}. Convert the "
                   f"elevations to metres (gdal_calc.py) or fix the band's unit metadata")


def build_dem(z, *, transform, crs, registration, source, nodata, vertical_unit=None,
              check_empty=True) -> xr.DataArray:
    """Assemble the terrain ``DataArray`` from an elevation array and its georeferencing.

    ``z`` is converted to metres from ``vertical_unit``; nodata must already be NaN.
    """
    import pyproj

    try:
        crs_obj = pyproj.CRS.from_user_input(crs)
    except pyproj.exceptions.CRSError as exc:
        raise DEMError(f"{source!r}: CRS {str(crs)[:80]!r} is not understood ({exc}); pass "
                       f"crs=\"EPSG:<code>\" or a WKT string") from None
    a, b, c, d, e, f = (float(v) for v in transform)
    if b != 0.0 or d != 0.0:
        raise DEMError(f"{source!r}: rotated or sheared geotransform (b={b}, d={d}) is not "
                       f"supported; warp it north-up first (gdalwarp)")
    if check_empty and not np.isfinite(z).any():
        raise DEMError(f"{source!r}: every cell is nodata; check the nodata value or pick a "
                       f"tile that covers land")
    k = vertical_factor(vertical_unit, source)
    if k != 1.0:
        z = z * np.asarray(k, dtype=z.dtype)
    if crs_obj.is_vertical or (crs_obj.sub_crs_list and len(crs_obj.sub_crs_list) > 1):
        for sub in crs_obj.sub_crs_list[1:]:
            unit = sub.axis_info[0].unit_name if sub.axis_info else "metre"
            kv = vertical_factor(unit, source)
            if kv != 1.0 and k == 1.0:
                z = z * np.asarray(kv, dtype=z.dtype)
                k = kv
        crs_obj = crs_obj.sub_crs_list[0]
    ny, nx = z.shape
    x = c + a * (np.arange(nx) + 0.5)
    y = f + e * (np.arange(ny) + 0.5)
    wkt = crs_obj.to_wkt()
    spatial_ref = xr.Variable((), 0, attrs={
        "crs_wkt": wkt, "spatial_ref": wkt,
        "GeoTransform": " ".join(repr(v) for v in (c, a, b, f, d, e))})
    da = xr.DataArray(
        z, dims=("y", "x"), name="elevation_m",
        coords={"y": ("y", y), "x": ("x", x), "spatial_ref": spatial_ref},
        attrs={"crs_wkt": wkt, "transform": (a, b, c, d, e, f), "registration": registration,
               "source": source, "nodata": nodata if nodata is not None else np.nan,
               "units": "m", "vertical_unit": str(vertical_unit or "m"),
               "vertical_to_m": k, "grid_mapping": "spatial_ref"})
    return da
