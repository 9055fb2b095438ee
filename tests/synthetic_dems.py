"""Small DEM files made in the tests (no ../shared needed): what a user's fresh clone can test.

Each writer puts a real file of one format on disk with georeferencing chosen here, so a test
knows every cell's true position without asking geoillum:

* :func:`write_geotiff` — any CRS, any transform (rasterio); :func:`geographic_tile` at a high
  latitude, :func:`utm_tile` far from its zone's central meridian (grid convergence ≠ 0);
* :func:`write_hgt` — an SRTM tile written byte for byte: big-endian int16, 1201 or 3601 rows,
  point registration (``N46E008`` covers 46..47°N, 8..9°E with cell centres on the edges),
  −32768 voids; :func:`write_hgt_zip` zips one;
* :func:`write_esri_ascii` — an ESRI ASCII grid, with or without a ``.prj`` (WKT1_ESRI);
* :func:`write_dted` — DTED level 1 through GDAL's DTED driver (``None`` if it cannot write).

:func:`terrain` makes a rough surface (every aspect, slopes up to ~40° on 3″ cells).
"""
from __future__ import annotations

import pathlib
import zipfile

import numpy as np

HGT_VOID = -32768


def terrain(ny: int, nx: int, *, seed: int = 0, base_m: float = 800.0, relief_m: float = 60.0) -> np.ndarray:
    """A reproducible rough surface [m], float32 (ny, nx): two waves, a tilt and noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:ny, 0:nx].astype(np.float64)
    z = (base_m + relief_m * np.sin(xx / 2.3) * np.cos(yy / 3.1) + 4.0 * xx - 2.5 * yy
         + rng.normal(0.0, relief_m / 6.0, (ny, nx)))
    return z.astype(np.float32)


def write_geotiff(path, z, *, transform, crs, nodata=None, area_or_point=None) -> pathlib.Path:
    """A single-band GeoTIFF; ``transform`` is (a, b, c, d, e, f) (rasterio / affine order)."""
    import rasterio
    from affine import Affine

    z = np.asarray(z)
    path = pathlib.Path(path)
    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0], count=1,
                       dtype=z.dtype, crs=crs, transform=Affine(*transform), nodata=nodata) as ds:
        ds.write(z, 1)
        if area_or_point:
            ds.update_tags(AREA_OR_POINT=area_or_point)
    return path


def geographic_tile(path, z, *, west_deg, north_deg, cell_deg=3.0 / 3600.0, nodata=None):
    """A WGS84 GeoTIFF with square cells of ``cell_deg``; (west, north) is the outer corner."""
    return write_geotiff(path, z, transform=(cell_deg, 0.0, west_deg, 0.0, -cell_deg, north_deg),
                         crs="EPSG:4326", nodata=nodata)


def utm_origin(epsg: int, lon_deg: float, lat_deg: float) -> tuple[float, float]:
    """Easting, northing [m] of a place in a UTM CRS (pyproj), to place a tile."""
    import pyproj

    tr = pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    return tr.transform(lon_deg, lat_deg)


def utm_tile(path, z, *, epsg=32632, lon_deg=13.5, lat_deg=62.0, cell_m=50.0, nodata=None):
    """A UTM GeoTIFF whose NW corner is at (lon, lat) rounded to the cell size (zone 32N's
    central meridian is 9°E: at 13.5°E, 62°N the grid convergence is about 4°)."""
    e0, n0 = utm_origin(epsg, lon_deg, lat_deg)
    e0, n0 = round(e0 / cell_m) * cell_m, round(n0 / cell_m) * cell_m
    return write_geotiff(path, z, transform=(cell_m, 0.0, e0, 0.0, -cell_m, n0), crs=f"EPSG:{epsg}",
                         nodata=nodata)


def hgt_name(lat_sw: int, lon_sw: int, suffix: str = ".hgt") -> str:
    """SRTM tile name of a south-west corner: (46, 8) -> ``N46E008.hgt``."""
    return f"{'N' if lat_sw >= 0 else 'S'}{abs(lat_sw):02d}{'E' if lon_sw >= 0 else 'W'}{abs(lon_sw):03d}{suffix}"


def hgt_values(n: int, *, seed: int = 0, voids: int = 5) -> np.ndarray:
    """int16 (n, n) elevations for an SRTM tile, with ``voids`` cells set to −32768."""
    rng = np.random.default_rng(seed)
    i, j = np.mgrid[0:n, 0:n]
    z = (1000 + 3 * i - 2 * j + (i * j) % 97 + rng.integers(0, 5, (n, n))).astype(np.int16)
    if voids:
        z[rng.integers(1, n - 1, voids), rng.integers(1, n - 1, voids)] = HGT_VOID
    return z


def write_hgt(folder, lat_sw: int, lon_sw: int, z, *, suffix=".hgt") -> pathlib.Path:
    """Raw SRTM bytes: row 0 is the north edge, big-endian int16, no header."""
    z = np.asarray(z, dtype=np.int16)
    assert z.shape in ((1201, 1201), (3601, 3601)), z.shape
    p = pathlib.Path(folder) / hgt_name(lat_sw, lon_sw, suffix)
    p.write_bytes(z.astype(">i2").tobytes())
    return p


def write_hgt_zip(folder, lat_sw: int, lon_sw: int, z) -> pathlib.Path:
    """``N46E008.hgt.zip`` holding ``N46E008.hgt`` (as USGS/NASA distribute them)."""
    name = hgt_name(lat_sw, lon_sw)
    p = pathlib.Path(folder) / (name + ".zip")
    with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(name, np.asarray(z, dtype=np.int16).astype(">i2").tobytes())
    return p


def write_esri_ascii(path, z, *, xll, yll, cellsize, nodata=-9999.0, centre=False, prj_crs=None) -> pathlib.Path:
    """An ESRI ASCII grid (``xllcorner``/``yllcorner``, or ``xllcenter`` with ``centre=True``) and,
    with ``prj_crs``, a ``.prj`` beside it in WKT1_ESRI."""
    z = np.asarray(z, dtype=np.float64)
    path = pathlib.Path(path)
    key = "center" if centre else "corner"
    head = (f"ncols {z.shape[1]}\nnrows {z.shape[0]}\nxll{key} {xll!r}\nyll{key} {yll!r}\n"
            f"cellsize {cellsize!r}\nNODATA_value {nodata!r}\n")
    body = "\n".join(" ".join(repr(float(v)) if np.isfinite(v) else repr(nodata) for v in row) for row in z)
    path.write_text(head + body + "\n", encoding="ascii")
    if prj_crs is not None:
        import pyproj

        path.with_suffix(".prj").write_text(pyproj.CRS.from_user_input(prj_crs).to_wkt("WKT1_ESRI"))
    return path


def write_dted(folder, lat_sw: int, lon_sw: int, z) -> pathlib.Path | None:
    """DTED level 1 (1201×1201 below 50° latitude) by GDAL's CreateCopy; None if GDAL refuses."""
    import rasterio
    from rasterio.io import MemoryFile
    from rasterio.shutil import copy as rio_copy

    z = np.asarray(z, dtype=np.int16)
    n = z.shape[0]
    step = 1.0 / (n - 1)
    p = pathlib.Path(folder) / f"{'n' if lat_sw >= 0 else 's'}{abs(lat_sw):02d}_{'e' if lon_sw >= 0 else 'w'}{abs(lon_sw):03d}.dt1"
    try:
        with MemoryFile() as mem:
            with mem.open(driver="GTiff", width=z.shape[1], height=n, count=1, dtype="int16", crs="EPSG:4326",
                          transform=rasterio.Affine(step, 0, lon_sw - step / 2, 0, -step, lat_sw + 1 + step / 2),
                          nodata=-32767) as ds:
                ds.write(z, 1)
                ds.update_tags(AREA_OR_POINT="Point")
            with mem.open() as src:
                rio_copy(src, str(p), driver="DTED")
    except Exception:  # noqa: BLE001 - a GDAL without a DTED writer
        return None
    return p
