"""Georef's own rules against GDAL's geotransform convention, written out here (issue 13's
mutation survivors): a 1 × 1 raster is a raster; a geotransform with either rotation term is
refused where 1-D coordinates are asked for; the EXR header's 3 × 3 matrix maps each term to its
GDAL place, rotations included."""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.errors import InputError
from geoillum.io.georef import Georef

WKT = 'GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563]],PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433]]'


def test_a_single_cell_raster_is_valid_and_zero_cells_are_not():
    g = Georef(WKT, (10.0, 0.5, 0.0, 50.0, 0.0, -0.5), 1, 1)
    assert g.x_coords().tolist() == [10.25] and g.y_coords().tolist() == [49.75]
    for w, h in ((0, 1), (1, 0), (-1, 3)):
        with pytest.raises(InputError, match="width and height must be >= 1"):
            Georef(WKT, (10.0, 0.5, 0.0, 50.0, 0.0, -0.5), w, h)


@pytest.mark.parametrize("rx, ry", [(0.1, 0.0), (0.0, 0.1), (0.1, -0.1)])
def test_either_rotation_term_is_refused_for_1d_coordinates(rx, ry):
    g = Georef(WKT, (10.0, 0.5, rx, 50.0, ry, -0.5), 4, 3)
    for coords in (g.x_coords, g.y_coords):
        with pytest.raises(InputError, match=r"is rotated \(rx, ry != 0\).*gdalwarp"):
            coords()


def test_the_3x3_matrix_maps_to_gdal_order_rotations_included():
    """m = [[dx, rx, x0], [ry, dy, y0], [0, 0, 1]] (X = x0 + col·dx + row·rx, Y = y0 + col·ry + row·dy)."""
    m = np.array([[0.5, 0.01, 10.0], [0.02, -0.5, 50.0], [0.0, 0.0, 1.0]], dtype=np.float32)
    g = Georef.from_m33(WKT, m, 4, 3)
    assert g.geotransform == (10.0, 0.5, pytest.approx(0.01), 50.0, pytest.approx(0.02), -0.5)
    assert all(isinstance(v, float) for v in g.geotransform)
    back = Georef.from_m33(WKT, g.m33(), 4, 3)
    assert back.geotransform == g.geotransform and g.m33().dtype == np.float64
