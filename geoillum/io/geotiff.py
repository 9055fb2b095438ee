"""GeoTIFF exports: one float32, deflate-compressed GeoTIFF per layer (and timestep), atomic.

Re-exported by :mod:`geoillum.io.gis`.
"""
from __future__ import annotations

import pathlib
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, check_writable_folder
from .space import write_error
from .cf import check_layer, split_layer, units_for
from .georef import Georef
from .part_names import file_token_for_part, part_name_for_time

__all__ = ["write_geotiff", "write_geotiffs"]


def write_geotiff(path, array: np.ndarray, *, georef: Georef, tags: Mapping[str, str] | None = None) -> pathlib.Path:
    """Write one layer as a float32, deflate-compressed Cloud-Optimized GeoTIFF, nodata NaN, its
    units as a band tag (atomic)."""
    import rasterio
    from rasterio._err import CPLE_BaseError
    from rasterio.crs import CRS
    from rasterio.transform import Affine

    check_layer(pathlib.Path(path).name, array, georef)
    # a Cloud-Optimized GeoTIFF: tiled, overviews, the COG layout (GDAL's COG driver)
    profile = {
        "driver": "COG", "width": georef.width, "height": georef.height, "count": 1,
        "dtype": "float32", "crs": CRS.from_wkt(georef.crs_wkt), "transform": Affine(*georef.affine),
        "nodata": np.nan, "compress": "deflate", "predictor": 3, "blocksize": 256, "overviews": "auto",
    }
    final = pathlib.Path(path)
    with atomic_path(final) as tmp:
        try:
            with rasterio.open(tmp, "w", **profile) as dst:
                dst.write(np.asarray(array, dtype=np.float32), 1)
                if tags:
                    dst.update_tags(**{k: str(v) for k, v in tags.items()})
                units = units_for(str((tags or {}).get("layer", final.stem)))
                if units:
                    dst.update_tags(1, units=units)
                    dst.set_band_unit(1, units)  # GDAL's unit type (gdalinfo, QGIS)
        except (rasterio.errors.RasterioError, OSError, CPLE_BaseError) as exc:  # a full disk: "Write failed" or
            # (the COG driver, writing at close) "IO error writing tag data": no errno
            raise write_error(final, "GeoTIFF", exc, needed_bytes=4 * georef.width * georef.height) from exc
        why = _incomplete(tmp)
        if why is not None:
            raise write_error(final, "GeoTIFF", f"the file was not written completely ({why})",
                              needed_bytes=4 * georef.width * georef.height)
    return final


def _incomplete(path) -> str | None:
    """Why the GeoTIFF at ``path`` is cut short, or None when every block lies inside the file.

    GDAL reports a write that failed while the file is closed (its last flush on a full disk)
    nowhere: the file opens, but its last blocks end beyond the end of the file.  Cheap: the
    block offsets and sizes of the directory, no pixel decoded.
    """
    import rasterio

    size = pathlib.Path(path).stat().st_size
    try:
        with rasterio.open(path) as ds:
            for b in ds.indexes:
                for (row, col), _ in ds.block_windows(b):
                    off = ds.get_tag_item(f"BLOCK_OFFSET_{col}_{row}", "TIFF", bidx=b)
                    n = ds.get_tag_item(f"BLOCK_SIZE_{col}_{row}", "TIFF", bidx=b)
                    if off is None or n is None:
                        return f"block ({row}, {col}) of band {b} was not written"
                    if int(off) + int(n) > size:
                        return f"block ({row}, {col}) of band {b} ends at byte {int(off) + int(n)}, beyond the file's {size}"
    except rasterio.errors.RasterioError as exc:
        return str(exc)
    return None


def write_geotiffs(ds, folder, stem: str, *, layers: Iterable[str] | None = None) -> list[pathlib.Path]:
    """One GeoTIFF per layer and timestep: ``{stem}_{layer}_{time}.tif``; static layers ``{stem}_{layer}.tif``.

    ``time`` is the part name with ``:`` -> ``-`` (``2026-12-14T22-00-00Z``).
    """
    georef = Georef.from_dataset(ds)
    folder = pathlib.Path(folder)
    check_writable_folder(folder)
    timed, static, _ = split_layer(ds)
    wanted = list(layers) if layers is not None else timed + static
    unknown = [n for n in wanted if n not in ds.data_vars]
    if unknown:
        raise InputError(f"layers {unknown!r} are not in the dataset; choose from {sorted(ds.data_vars)!r}")
    out = []
    for name in wanted:
        u = units_for(name)
        if name in timed:
            for k, t in enumerate(ds["time"].values):
                tok = file_token_for_part(part_name_for_time(t))
                tags = {"layer": name, "time": part_name_for_time(t), **({"units": u} if u else {})}
                out.append(write_geotiff(folder / f"{stem}_{name}_{tok}.tif", ds[name].values[k],
                                         georef=georef, tags=tags))
        else:
            tags = {"layer": name, **({"units": u} if u else {})}
            out.append(write_geotiff(folder / f"{stem}_{name}.tif", ds[name].values, georef=georef, tags=tags))
    return out
