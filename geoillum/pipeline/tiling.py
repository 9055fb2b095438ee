"""Chunk and halo geometry for tiled runs (issue 7): pure index arithmetic, no I/O.

A grid of ``(ny, nx)`` cells is cut into chunks on a lattice anchored at cell ``(0, 0)``:
chunk ``(i, j)`` holds rows ``[i c, min((i + 1) c, ny))`` and the matching columns.  A
chunk is read with a halo (clipped at the DEM edge, where the in-process run's edge rule
applies unchanged):

* normals: 1 cell (the 3×3 stencil);
* horizons (``terrain.shadow_method: sectors`` and sky view): the search distance ``D``
  in cells plus :data:`HORIZON_HALO_MARGIN_CELLS` for the bilinear sampling of the lines.

Horizons on blocks
------------------
The sweep-line horizon kernel's floating-point result at a cell depends slightly (≈1e-7
rad) on the extent of the array it is given (the lines' column offsets are accumulated
from the array's first row, and their mean step is the array's).  So that a tiled run
equals an in-process run *bit for bit*, both compute horizons on the same global block
lattice: square blocks anchored at cell ``(0, 0)`` whose side (:func:`horizon_block_cells`)
is fixed by the run alone — at least :data:`HORIZON_BLOCK_CELLS` and
:data:`HORIZON_BLOCK_HALOS` halos, so that a block's halo costs at most 2.25× its cells —
each computed from the block plus its halo with the sweep anchored at the block's global
index (:func:`horizon_angles_blocked`).  A DEM that fits in one block is computed exactly
as before (one call on the whole array, origin ``(0, 0)``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: smallest side of the global horizon block lattice [cells]
HORIZON_BLOCK_CELLS = 512
#: a horizon block is at least this many halos wide, so the halo costs ≤ (1 + 2/4)² = 2.25×
HORIZON_BLOCK_HALOS = 4
#: block sides are rounded up to a multiple of this [cells]
HORIZON_BLOCK_ROUND = 256
#: extra halo cells for the horizon kernel's bilinear sampling beyond D [cells]
HORIZON_HALO_MARGIN_CELLS = 2
#: halo of the normal stencil [cells]
NORMALS_HALO_CELLS = 1


@dataclass(frozen=True)
class Window:
    """Rows ``[r0, r1)`` and columns ``[c0, c1)`` of a grid (frozen, like rasterio's)."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def shape(self):
        return (self.r1 - self.r0, self.c1 - self.c0)

    @property
    def slices(self):
        return (slice(self.r0, self.r1), slice(self.c0, self.c1))

    def grow(self, halo: int, shape) -> "Window":
        """This window plus ``halo`` cells on every side, clipped to a grid of ``shape``."""
        ny, nx = shape
        return Window(max(0, self.r0 - halo), min(ny, self.r1 + halo),
                      max(0, self.c0 - halo), min(nx, self.c1 + halo))

    def within(self, outer: "Window"):
        """Slices of this window inside the array of ``outer`` (which must contain it)."""
        return (slice(self.r0 - outer.r0, self.r1 - outer.r0), slice(self.c0 - outer.c0, self.c1 - outer.c0))

    def intersect(self, other: "Window") -> "Window | None":
        r0, r1 = max(self.r0, other.r0), min(self.r1, other.r1)
        c0, c1 = max(self.c0, other.c0), min(self.c1, other.c1)
        return Window(r0, r1, c0, c1) if r0 < r1 and c0 < c1 else None


@dataclass(frozen=True)
class Chunk:
    """One chunk of the lattice: its index, core window and the window read with its halo."""

    index: int
    row: int
    col: int
    core: Window
    read: Window  #: core + halo, clipped to the grid

    @property
    def name(self):
        return f"r{self.row:04d}c{self.col:04d}"


def chunk_windows(shape, size: int) -> list[Window]:
    """Core windows of the lattice of ``size``-cell chunks anchored at ``(0, 0)`` (row-major)."""
    ny, nx = (int(v) for v in shape)
    size = int(size)
    if size < 1:
        raise ValueError(f"chunk size must be >= 1 cell, got {size!r}")
    return [Window(r, min(r + size, ny), c, min(c + size, nx))
            for r in range(0, ny, size) for c in range(0, nx, size)]


def chunk_grid(shape, size: int, halo: int) -> list[Chunk]:
    """The chunks of a grid: cores on the ``size`` lattice, each read with ``halo`` cells."""
    nx = int(shape[1])
    ncol = max(1, math.ceil(nx / int(size)))
    return [Chunk(index=k, row=k // ncol, col=k % ncol, core=w, read=w.grow(int(halo), shape))
            for k, w in enumerate(chunk_windows(shape, size))]


def horizon_halo_cells(max_distance_m: float, *, dx_rows_m, dy_m: float) -> int:
    """Halo of the horizon kernel: ``D`` over the smallest spacing, plus the sampling margin [cells].

    A row on a pole (a geographic cell centre at ±90°) has no east-west spacing: its cells are
    one point, so it sets no step (the next smallest, the rows beside it, does).
    """
    dx = np.asarray(dx_rows_m, dtype=np.float64)
    dx = dx[dx > 0.0]
    step = min(float(np.min(dx)) if dx.size else math.inf, float(dy_m))
    return int(math.ceil(float(max_distance_m) / step)) + HORIZON_HALO_MARGIN_CELLS


def horizon_block_cells(halo_cells: int) -> int:
    """Side of the horizon block lattice for a horizon halo [cells] (module constants read at call time)."""
    want = HORIZON_BLOCK_HALOS * int(halo_cells)
    r = max(1, int(HORIZON_BLOCK_ROUND))
    return max(int(HORIZON_BLOCK_CELLS), -(-want // r) * r if want > 0 else 0)


def horizon_angles_blocked(read, shape, window: Window, *, dx_rows_m, dy_m: float, n_sectors: int,
                           max_distance_m: float, block: int | None = None) -> np.ndarray:
    """Sector horizons of the cells of ``window``, computed on the global block lattice.

    Parameters
    ----------
    read : callable ``(Window) -> ndarray`` — float32 elevation [m] of a window of the whole grid.
    shape : (int, int) — the whole grid's ``(ny, nx)``.
    window : Window — the cells wanted (a chunk core, or the whole grid).
    dx_rows_m : ndarray (ny,) or float — east-west spacing per row of the *whole* grid [m].
    dy_m : float — north-south spacing [m].
    n_sectors, max_distance_m — as :func:`geoillum.terrain.shadows.horizon_angles` [-, m].
    block : int — block side [cells]; default :func:`horizon_block_cells` of the halo.

    Returns
    -------
    numpy.ndarray (K, *window.shape) float32 — horizon angles [rad], identical whatever the
    window (every cell's value comes from its own block).
    """
    from ..terrain import shadows as sh

    ny, nx = (int(v) for v in shape)
    dx = np.asarray(dx_rows_m, dtype=np.float64)
    halo = horizon_halo_cells(max_distance_m, dx_rows_m=dx, dy_m=dy_m)
    block = horizon_block_cells(halo) if block is None else int(block)
    whole = Window(0, ny, 0, nx)
    if ny <= block and nx <= block:  # one block: the whole grid, as an unblocked run
        z = read(whole)
        hz = sh.horizon_angles(z, dx_m=dx if dx.ndim == 0 else dx, dy_m=dy_m, n_sectors=n_sectors,
                               max_distance_m=max_distance_m)
        return np.ascontiguousarray(hz[(slice(None),) + window.slices])
    out = np.empty((int(n_sectors),) + window.shape, dtype=np.float32)
    for b in chunk_windows(shape, block):
        part = b.intersect(window)
        if part is None:
            continue
        rd = b.grow(halo, shape)
        z = read(rd)
        d = dx if dx.ndim == 0 else dx[rd.r0:rd.r1]
        hz = sh.horizon_angles(z, dx_m=d, dy_m=dy_m, n_sectors=n_sectors, max_distance_m=max_distance_m,
                               index_origin=(rd.r0, rd.c0))
        out[(slice(None),) + part.within(window)] = hz[(slice(None),) + part.within(rd)]
    return out
