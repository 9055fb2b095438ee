"""Bad arguments to :func:`geoillum.normals` get an InputError that names what is wrong and how
to fix it (the project's rule for user errors), found by issue 13's mutation run."""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.accuracy.harness import make_dem
from geoillum.errors import InputError
from geoillum.terrain import cell_geometry, normals


def _dem(ny=5, nx=6):
    return make_dem(np.arange(ny * nx, dtype=float).reshape(ny, nx), west_deg=8.0, north_deg=46.0)


def test_a_plain_array_is_refused_with_its_type_named():
    with pytest.raises(InputError, match=r"dem must be an xarray.DataArray with dims \('y', 'x'\) from "
                                         r"geoillum.open_dem, got ndarray None; use DataArray.transpose"):
        normals(np.zeros((4, 4)))


def test_transposed_dims_are_refused_with_the_dims_named():
    dem = _dem().transpose("x", "y")
    with pytest.raises(InputError, match=r"got DataArray \('x', 'y'\); use DataArray.transpose\('y', 'x'\)"):
        normals(dem)


def test_a_geometry_of_another_dem_is_refused_with_both_shapes():
    geom = cell_geometry(_dem(4, 6))
    with pytest.raises(InputError, match=r"geometry has shape \(4, 6\), dem has \(5, 6\); compute it with "
                                         r"cell_geometry\(dem\) for this DEM"):
        normals(_dem(5, 6), geometry=geom)
