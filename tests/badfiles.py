"""Inputs for the bad-input tests, made in the tests (no copies of ../shared): DEMs, broken
DEMs, configs, and the sha256 of every file in a folder."""
from __future__ import annotations

import hashlib
import os
import pathlib
import textwrap

import numpy as np

N = 24  # cells a side: small enough that a run takes well under a second after the JIT


def make_dem(path: pathlib.Path, *, lat0=46.5, lon0=8.0, n=N, value=None, cell_deg=3.0 / 3600.0) -> pathlib.Path:
    """A geographic GeoTIFF DEM (a smooth hill, 3″ cells unless ``cell_deg``) written with rasterio;
    (lat0, lon0) is its north-west corner [deg]."""
    import rasterio
    from affine import Affine

    d = cell_deg
    yy, xx = np.mgrid[0:n, 0:n]
    z = 1500.0 + 300.0 * np.exp(-((xx - n / 2) ** 2 + (yy - n / 2) ** 2) / (n * n / 8.0))
    if value is not None:
        z = np.full((n, n), value)
    with rasterio.open(path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                       crs="EPSG:4326", transform=Affine(d, 0.0, lon0, 0.0, -d, lat0), nodata=-9999.0) as ds:
        ds.write(z.astype(np.float32), 1)
    return path


def write_cfg(folder: pathlib.Path, name: str = "run.yaml", *, dem: str = "dem.tif", output: str = "",
              scene: str = "{preset: undeger2009}", times: str = "[2026-06-21T10:00:00Z, 2026-06-21T22:00:00Z]"):
    text = f"dem: {dem}\ntimes: {times}\nscene: {scene}\noutput:\n" + textwrap.indent(
        textwrap.dedent(output).strip("\n") or "path: out/stack.exr", "  ") + "\n"
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


def digests(folder: pathlib.Path) -> dict[str, str]:
    """sha256 of every file under ``folder`` (hidden ones included)."""
    out = {}
    for root, _dirs, files in os.walk(folder):
        for f in files:
            p = pathlib.Path(root) / f
            out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def stack_pixels(path) -> dict:
    """Every variable of a stack (:func:`geoillum.open_stack`) as a numpy array."""
    import geoillum

    ds = geoillum.open_stack(path)
    return {k: np.asarray(ds[k].values) for k in ds.data_vars}


def assert_same_pixels(a, b) -> None:
    """Two stacks hold the same variables, bit for bit (NaN payloads included)."""
    pa, pb = stack_pixels(a), stack_pixels(b)
    assert pa.keys() == pb.keys()
    for k in pa:
        va, vb = pa[k], pb[k]
        assert va.dtype == vb.dtype and np.array_equal(va.view(np.uint8), vb.view(np.uint8)), k
