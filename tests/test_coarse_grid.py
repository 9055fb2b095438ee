"""The plan's coarse grid (:func:`geoillum.job.coarse_grid`): the ≤ 9×9 cell centres on which
the plan evaluates the Sun and the Moon, and the half-diagonal that bounds how far any cell is
from its nearest node (what :func:`geoillum.plan.tile_altitude_bounds` widens the altitudes
by).  Checked by brute force on every cell, with the angle between local verticals (unit
vectors, not the haversine of the code), on grids from one cell to 61 a side: geographic at
mid-latitude, across the antimeridian, a polar cap with its pole row, UTM and polar
stereographic.  The bound must hold and must not be loose (a 10× half-diagonal would make the
plan keep sources that no cell sees).
"""
from __future__ import annotations

import numpy as np
import pytest

from geoillum.accuracy.harness import make_dem
from geoillum.job import coarse_grid
from geoillum.terrain import cell_geometry

N_MAX = 9  #: nodes a side at most (coarse_grid's default)


def _vertical(lat_deg, lon_deg):
    p, l = np.radians(lat_deg), np.radians(lon_deg)
    return np.stack([np.cos(p) * np.cos(l), np.cos(p) * np.sin(l), np.sin(p)], axis=-1)


def _nearest_node_deg(cell_lat, cell_lon, node_lat, node_lon):
    """Angle from each cell to its nearest node [deg], by brute force (from the chord)."""
    c = _vertical(np.ravel(cell_lat), np.ravel(cell_lon))
    n = _vertical(np.ravel(node_lat), np.ravel(node_lon))
    chord = np.sqrt(np.min(np.sum((c[:, None, :] - n[None, :, :]) ** 2, axis=2), axis=1))
    return np.degrees(2.0 * np.arcsin(np.minimum(chord / 2.0, 1.0)))


GRIDS = {  # name: (ny, nx, make_dem kwargs)
    "one_cell": (1, 1, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.01, dy_deg=0.01)),
    "one_row": (1, 30, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.01, dy_deg=0.01)),
    "one_column": (25, 1, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.01, dy_deg=0.01)),
    "two_by_two": (2, 2, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.5, dy_deg=0.5)),
    "small": (5, 7, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.2, dy_deg=0.1)),
    "stride_not_dividing": (38, 61, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.05, dy_deg=0.04)),
    "antimeridian": (20, 40, dict(west_deg=179.0, north_deg=-16.0, dx_deg=0.05, dy_deg=0.05)),
    "polar_cap": (20, 36, dict(west_deg=-180.0, north_deg=90.0 + 0.25, dx_deg=10.0, dy_deg=0.5)),
    "south_cap_edge": (17, 40, dict(west_deg=-180.0, north_deg=-90.0 + 17 * 0.4, dx_deg=9.0, dy_deg=0.4)),
    "utm": (33, 29, dict(west_deg=440_000.0, north_deg=5_150_000.0, dx_deg=3000.0, dy_deg=3000.0, crs="EPSG:32632")),
    "polar_stereographic": (30, 30, dict(west_deg=-450_000.0, north_deg=450_000.0, dx_deg=30_000.0,
                                         dy_deg=30_000.0, crs="EPSG:3031")),
}


@pytest.mark.parametrize("name", list(GRIDS))
def test_every_cell_is_within_the_half_diagonal_of_a_node_and_the_bound_is_tight(name):
    ny, nx, kw = GRIDS[name]
    dem = make_dem(np.zeros((ny, nx)), source=name, **kw)
    geom = cell_geometry(dem)
    lat2 = np.broadcast_to(geom["lat_deg"].values, (ny, nx))
    lon2 = np.broadcast_to(geom["lon_deg"].values, (ny, nx))
    lat, lon, half = coarse_grid(geom, ny, nx)
    # the nodes: cell centres, from min(cells, 9) to 16 a side, the tile's four corner cells among them
    assert lat.shape == lon.shape
    for cells, nodes in zip((ny, nx), lat.shape):
        assert min(cells, N_MAX) <= nodes <= min(cells, 2 * N_MAX - 2), (name, lat.shape)
    for (i, j), (ci, cj) in {(0, 0): (0, 0), (0, -1): (0, nx - 1), (-1, 0): (ny - 1, 0),
                             (-1, -1): (ny - 1, nx - 1)}.items():
        assert (lat[i, j], lon[i, j]) == (lat2[ci, cj], lon2[ci, cj]), name
    far = _nearest_node_deg(lat2, lon2, lat, lon)
    assert far.max() <= half * (1 + 1e-9) + 1e-12, (name, far.max(), half)
    if ny * nx == 1:
        assert half == 0.0
    elif lat.size < ny * nx:  # cells between nodes: the bound is not loose (at most ~1.5x the
        # farthest cell's distance; 2.5x on a polar cap, whose rows bulge between the nodes)
        assert far.max() > 0.0
        loose = 2.5 if "cap" in name else 1.6
        assert half <= loose * far.max(), (name, half, far.max())
    else:  # every cell is a node: the bound is then that of a grid one cell apart
        assert half > 0.0
