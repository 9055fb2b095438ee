"""The plan's coarse grid (:func:`geoillum.pipeline.job.coarse_grid`): the ≤ 9×9 cell centres on which
the plan evaluates the Sun and the Moon, and the half-diagonal that bounds how far any cell is
from its nearest node (what :func:`geoillum.pipeline.plan.tile_altitude_bounds` widens the altitudes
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
from geoillum.pipeline.job import coarse_grid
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
    "one_row_of_two": (1, 2, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.5, dy_deg=0.5)),
    "two_rows": (2, 7, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.3, dy_deg=0.2)),
    "two_columns": (7, 2, dict(west_deg=8.0, north_deg=46.5, dx_deg=0.3, dy_deg=0.2)),
    "global_two_by_two": (2, 2, dict(west_deg=-180.0, north_deg=90.0, dx_deg=180.0, dy_deg=90.0)),
    # two cells 180° of longitude apart at ±0.67°: the diagonals are antipodes whose haversine
    # rounds to 1 + 2⁻⁵² (its square root rounds to 1: the arc is 180°, not NaN)
    "global_antipodes": (2, 2, dict(west_deg=-180.0, north_deg=1.34, dx_deg=180.0, dy_deg=1.34)),
    # found by a random search over lat/lon grids, where the lat/lon box bound is what holds:
    # its latitude term (a bound on one row alone, or with sin³, misses a cell here)
    "south_cap_narrow_rows": (25, 19, dict(west_deg=-61.93275319860673, north_deg=-87.19219633059593,
                                           dx_deg=9.473684210526315, dy_deg=0.11460423140424794)),
    "wide_southern_band": (36, 54, dict(west_deg=-180.0, north_deg=-9.27985546459935, dx_deg=6.666666666666667,
                                        dy_deg=1.4062145733267422)),
    # rows on both sides of the equator, nodes 2° apart along them: the lat/lon box bound takes
    # cos 0 = 1 across the equator, and is no looser there than half the node spacing
    "equator": (6, 40, dict(west_deg=10.0, north_deg=0.3, dx_deg=0.5, dy_deg=0.1)),
    "utm_one_row_of_two": (1, 2, dict(west_deg=440_000.0, north_deg=5_150_000.0, dx_deg=3000.0, dy_deg=3000.0,
                                      crs="EPSG:32632")),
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
    else:  # every cell is a node: the bound is then half the longest diagonal of a cell quad
        assert half > 0.0  # (or of a step along a single row or column), and no more
        lat2, lon2 = np.asarray(lat2, float), np.asarray(lon2, float)
        if ny > 1 and nx > 1:
            quads = [((lat2[:-1, :-1], lon2[:-1, :-1]), (lat2[1:, 1:], lon2[1:, 1:])),
                     ((lat2[1:, :-1], lon2[1:, :-1]), (lat2[:-1, 1:], lon2[:-1, 1:]))]
        else:
            a, o = lat2.ravel(), lon2.ravel()
            quads = [((a[:-1], o[:-1]), (a[1:], o[1:]))]
        longest = max(float(np.max(_angle_deg(*p, *q))) for p, q in quads)
        # on lat/lon grids the lat/lon box bound (see coarse_grid) is up to ~1 % above half the
        # diagonal; on a global 2 × 2 grid it is the box's own (its diagonal is 180°)
        assert half <= 0.5 * longest * 1.01 or "global" in name, (name, half, longest)
    assert np.isfinite(half), name


def _angle_deg(lat1, lon1, lat2, lon2):
    """Angle between the local verticals of two places [deg] (from the dot product and the
    cross product: exact at 0° and at 180°)."""
    a, b = _vertical(lat1, lon1), _vertical(lat2, lon2)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


def _geometry(ny, nx):
    """What coarse_grid reads of cell_geometry's output, for a UTM-like (not geographic) grid."""
    import xarray as xr

    lat = 40.0 + 0.01 * np.arange(ny)[:, None] + np.zeros((1, nx))
    lon = 8.0 + 0.01 * np.arange(nx)[None, :] + np.zeros((ny, 1))
    return xr.Dataset({"lat_deg": (("y", "x"), lat), "lon_deg": (("y", "x"), lon)}, attrs={"geographic": 0})


def test_nodes_per_side_stay_between_n_and_2n_minus_2_evenly_spaced():
    """For every side from 1 to 80 cells: min(cells, 9) to min(cells, 16) nodes, the first and
    the last cell among them, evenly spaced but for the last step (which may be shorter): the
    plan's cost is bounded ((2n − 2)² nodes) and its resolution does not fall below n a side."""
    for cells in range(1, 81):
        for ny, nx in ((cells, 3), (3, cells)):
            geom = _geometry(ny, nx)
            lat, lon, _ = coarse_grid(geom, ny, nx)
            rows = np.rint((lat[:, 0] - 40.0) / 0.01).astype(int)
            cols = np.rint((lon[0, :] - 8.0) / 0.01).astype(int)
            for idx, n in ((rows, ny), (cols, nx)):
                assert min(n, N_MAX) <= idx.size <= min(n, 2 * N_MAX - 2), (ny, nx, idx)
                assert idx[0] == 0 and idx[-1] == n - 1, (ny, nx, idx)
                steps = np.diff(idx)
                if steps.size:
                    assert np.all(steps[:-1] == steps[0]) and 0 < steps[-1] <= steps[0], (ny, nx, idx)


def test_arc_between_antipodes_is_180_degrees():
    """The haversine of two antipodes rounds to 1 + 2⁻⁵² at many latitudes (71 of 2001 from −89°
    to 89°; never more, and its square root rounds to 1): the arc is 180° (within the
    haversine's 2e-6° conditioning there), not NaN — a global 2 × 2 grid's diagonal is one."""
    from geoillum.pipeline.prepare import _arc_deg

    lat = np.linspace(-89.0, 89.0, 2001)
    arc = _arc_deg(lat, 0.0, -lat, 180.0)
    # (haversine is ill-conditioned there: 2e-6° short, inside the plan's 0.05° margin)
    assert np.all(np.abs(arc - 180.0) < 1e-5), lat[~(np.abs(arc - 180.0) < 1e-5)][:5]
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-90, 90, (2, 500)), rng.uniform(-180, 180, (2, 500))
    np.testing.assert_allclose(_arc_deg(a[0], b[0], a[1], b[1]), _angle_deg(a[0], b[0], a[1], b[1]), atol=1e-9)
