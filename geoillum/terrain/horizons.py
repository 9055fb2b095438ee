"""Numba kernels: terrain horizon angles, exact sweep shadows, sky-view factor.

All kernels work on plain numpy arrays (no georeferencing): ``elevation_m`` is a
``(ny, nx)`` grid, row 0 is the *north* edge (up the array), columns run east.
Azimuths are clockwise from *grid* north. NaN elevation is nodata: it neither casts
nor receives (its horizon is NaN).

Method (one azimuth at a time)
------------------------------
*Far field.* The grid is covered by parallel lines along the azimuth, one cell apart,
stepping one row (steep azimuths) or one column (flat azimuths) at a time. Along each
line the terrain is sampled by linear interpolation between the two cells the line
passes between, and the line is swept from its far end (in the look direction)
backwards, keeping the upper convex hull of the samples already passed; the horizon of
each line point (its own interpolated elevation) is the tangent from it to that hull
(galloping + binary search). A cell takes the far-field horizons of the two lines that
bracket it, weighted linearly by its distance to each (exact for planar terrain).
Cost: O(n log h) per azimuth, h the hull size.

*Near field.* The first ``near`` steps are marched exactly from the cell centre itself
(its own elevation), sampling the DEM bilinearly, in ``SUB_STEPS`` sub-steps per row for
the first ``sub_rows`` rows: close to the cell the lateral offset of a line would
dominate the error, far away it does not. The horizon is the larger of the two.

Earth curvature: terrain at horizontal distance ``d`` drops by ``d² / (2 R)``. With
``w = z - s² / (2 R)`` (``s`` the along-line distance from a fixed origin) the
curved-earth slope from observer ``o`` to point ``p`` is

.. math:: \\frac{z_p - z_o - (s_p - s_o)^2 / 2R}{s_p - s_o}
          = \\frac{w_p - w_o}{s_p - s_o} + \\frac{s_o}{R},

so the convex hull in ``(s, w)`` still gives the exact maximum.

Search distance ``D``: the line is cut into blocks of length ``D``; the far-field points
within ``(s_o, s_o + D]`` are the rest of the observer's own block (a hull built
backwards) plus a prefix of the next block (a hull built forwards, scanned directly for
the last ``near`` observers of a block); the horizon is the larger of the two tangents.
This is exact for the window, whatever the block placement. A next-block query is
skipped when no sample of that block could beat the own-block tangent (an upper bound
from the block's highest sample), and the direct scans skip runs of ``CHUNK`` samples
the same way; both bounds are conservative, so the result is unchanged.

Beyond the grid (and beyond ``D``) the sky is open: a cell that sees no terrain in a
direction gets horizon -pi/2.

Performance layout: the far-field horizon of every line point goes to one (steps x lines)
float32 table (no scatter); :func:`combine_near_far` locates each cell's two bracketing line
points exactly as the sweep placed them and, row by row, marches the near field for all
interior cells of the row in one branch-free (SIMD) pass, redoing only row ends and
samples that touch nodata. Lines are sampled in groups of ``LINE_GROUP`` neighbours,
row by row, so the grid is read in memory order. float32 DEMs keep float32 frames
(every sample is promoted to float64 before any arithmetic: identical results, half the
memory). ``atan_kernel`` (Cephes, within 1 ulp of libm) vectorises where ``math.atan`` does not.

Per-row east-west spacing (geographic grids): on steep lines the column shift per row
is ``dy tan(az) / dx[row]`` (constant grid azimuth, a rhumb line on the local plane);
on flat lines the row shift per column uses the mean ``dx`` and the along-line step
uses the ``dx`` of the row the line is in.

Opposite azimuths (the sector precompute's k and k + K/2) share one sweep: the same lines,
sampled once, and each block's hulls built once — a suffix hull answers the queries that
look up the line within the block and those that look down into it from the next block, and
the same pass on the mirrored line (s -> -s) gives the prefix hulls
(:func:`horizon_tangent_pair`; ~13 % less sweep time than two sweeps).

Modules: :mod:`._sweep` (far field: line sampling, the sweep driver), :mod:`._hull` (hull
passes along one line), :mod:`._nearfield` (near field, assembly, frames); this one sets up
the geometry and holds the per-cell kernels.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from ._nearfield import COMBINE_CHUNK, combine_near_far, frame_of_lines, nodata_spans
from ._sweep import EARTH_RADIUS_M, sweep_lines  # noqa: F401 (EARTH_RADIUS_M: public here)

SHADOW_NODATA = np.uint8(255)  # flag for nodata cells in uint8 shadow rasters
SUB_ROWS = 2  # rows next to the cell sampled in sub-steps (bilinear)
SUB_STEPS = 8  # sub-steps per row there (exact sweep)
SECTOR_SUB_STEPS = 4  # the same for the sector precompute
NEAR_CELLS = 8  # steps marched exactly from each cell centre before the hull takes over


def as_dx_rows(dx_m, ny):
    dx = np.asarray(dx_m, dtype=np.float64)
    if dx.ndim == 0:
        return np.full(ny, float(dx))
    if dx.shape != (ny,):
        raise ValueError(f"dx_m must be a scalar or a per-row array of shape ({ny},), got {dx.shape}")
    return dx.copy()


def _frame_of(z, flat, flip, cache):
    """The sweep frame (cached): z (steep) or z.T (flat), rows reversed when ``flip``;
    float32 DEMs keep float32 frames (exact: all arithmetic is float64).  A read-only DEM is
    copied: the kernels take writeable arrays only, so that numba compiles one specialisation
    (a read-only array is another type: a second compile of every kernel, minutes on a fresh
    clone)."""
    fdt = np.float32 if z.dtype == np.float32 else np.float64
    key = ("flat" if flat else "steep", bool(flip))
    if key not in cache:
        if not flat and not flip and z.dtype == fdt and z.flags.c_contiguous and z.flags.writeable:
            cache[key] = z
        else:
            cache[key] = np.empty(z.shape[::-1] if flat else z.shape, dtype=fdt)
            src = np.ascontiguousarray(z, dtype=fdt)
            frame_of_lines(src if src.flags.writeable else src.copy(), bool(flat), bool(flip), cache[key])
    skey = ("spans",) + key
    if skey not in cache:
        cache[skey] = nodata_spans(cache[key])
    return cache[key], cache[skey]


def _lines(z, dx_rows, dy, azimuth_deg, origin):
    """Sweep geometry of one azimuth: ``(flat, flip, c, sp0, sp1, step_lat)`` (see sweep_lines)."""
    row0, col0 = int(origin[0]), int(origin[1])
    ny, nx = z.shape
    az = math.radians(azimuth_deg % 360.0)
    sa, ca = math.sin(az), math.cos(az)
    if abs(sa) < 1e-15:
        sa = 0.0
    if abs(ca) < 1e-15:
        ca = 0.0
    dx_ref = float(np.mean(dx_rows))
    steep = abs(ca) / dy >= abs(sa) / dx_ref
    if steep:
        # step along rows; ahead = north (decreasing row) when cos > 0
        flip = ca > 0
        dxs = np.ascontiguousarray(dx_rows[::-1] if flip else dx_rows)
        east_per_step = dy * sa / abs(ca)  # [m]
        inv_dx = 1.0 / dxs
        c = np.zeros(ny)
        c[1:] = np.cumsum(east_per_step * 0.5 * (inv_dx[1:] + inv_dx[:-1]))
        # anchor: global step index of step 0 (steps run north when flipped)
        k0 = -(row0 + ny - 1) if flip else row0
        c += (c[-1] / (ny - 1) if ny > 1 else 0.0) * k0 - col0
        sp0 = np.full(nx, float(dy))
        sp1 = dxs
        step_lat = np.full(nx, dy / abs(ca))  # step length along the lines [m]
    else:
        # step along columns; ahead = east (increasing column) when sin > 0
        flip = sa < 0
        g = -dx_ref * ca / (abs(sa) * dy)  # row shift per column step
        k0 = -(col0 + nx - 1) if flip else col0
        c = g * (np.arange(nx, dtype=np.float64) + k0) - row0
        sp0 = np.ascontiguousarray(dx_rows, dtype=np.float64)
        sp1 = np.full(nx, float(dy))
        step_lat = np.hypot(np.asarray(dx_rows, dtype=np.float64), g * dy)  # ~dx/|sin az| [m]
    return not steep, bool(flip), c, sp0, sp1, step_lat


def _check_out(out, shape):
    """``out`` is None or a C-contiguous float32 array of ``shape`` (the kernels write into it)."""
    if out is not None and not (out.shape == shape and out.dtype == np.float32 and out.flags.c_contiguous):
        raise ValueError(f"out must be a C-contiguous float32 array of shape {shape}, got "
                         f"{out.dtype} {out.shape}")


def _fbuf(cache, n0, n1, tables=1):
    need = tables * n0 * (n0 + n1 + 3)  # the most lines a frame needs
    if cache.get("fbuf") is None or cache["fbuf"].size < need:
        cache["fbuf"] = np.empty(need, dtype=np.float32)
    return cache["fbuf"]


def horizon_tangent_frame(z, dx_rows, dy, azimuth_deg, max_dist, curvature, earth_radius_m, near=NEAR_CELLS,
                          sub_rows=SUB_ROWS, origin=(0, 0), sub_steps=SUB_STEPS, cache=None, out=None):
    """Horizon angle [rad] of every cell toward one azimuth; (ny, nx) float32.

    ``out``: an optional C-contiguous (ny, nx) float32 array to write the result into (returned).
    ``cache``: a dict shared by calls on the same grid (frames, work arrays).

    ``origin`` = (row, col) of ``z[0, 0]`` in a larger grid: the sweep lines are anchored
    on that grid, so a tile (with its halo) gives the same result as the whole DEM
    (exactly for a scalar ``dx``; per-row ``dx`` anchors with the tile's mean step).
    """
    if cache is None:
        cache = {}
    _check_out(out, z.shape)
    flat, flip, c, sp0, sp1, step_lat = _lines(z, dx_rows, dy, azimuth_deg, origin)
    zc, spans = _frame_of(z, flat, flip, cache)
    n0, n1 = zc.shape
    inv_r = 1.0 / earth_radius_m
    F, lmin = sweep_lines(zc, c, sp0, sp1, float(max_dist), inv_r, bool(curvature), int(near),
                           buf=_fbuf(cache, n0, n1), cache=cache)
    if out is None:
        out = np.empty(z.shape, dtype=np.float32)
    with numba.parallel_chunksize(COMBINE_CHUNK):
        combine_near_far(F, lmin, zc, c, step_lat, float(max_dist), inv_r, bool(curvature), int(near), int(sub_rows),
                 int(sub_steps), out, flat, flip, *spans)
    return out


def horizon_tangent_pair(z, dx_rows, dy, azimuth_deg, max_dist, curvature, earth_radius_m, near=NEAR_CELLS,
                         sub_rows=SUB_ROWS, origin=(0, 0), sub_steps=SUB_STEPS, cache=None, out=None,
                         out_opposite=None):
    """Horizon angles [rad] toward ``azimuth_deg`` and toward ``azimuth_deg + 180°`` at once.

    Both directions use the same sweep lines (one of them swept in reverse): the lines are
    sampled once and each block's convex hulls built once for the two; each direction gets
    its own exact near field. Arguments as :func:`horizon_tangent_frame`; returns
    ``(out, out_opposite)``, each (ny, nx) float32. The line family is the one of the
    direction that looks toward increasing frame rows; the other equals
    :func:`horizon_tangent_frame`'s result up to rounding.
    """
    if cache is None:
        cache = {}
    kw = dict(near=near, sub_rows=sub_rows, origin=origin, sub_steps=sub_steps, cache=cache)
    _check_out(out, z.shape)
    _check_out(out_opposite, z.shape)
    flat, flip, c, sp0, sp1, step_lat = _lines(z, dx_rows, dy, azimuth_deg, origin)
    if flip:  # sweep in the unflipped frame: the lines of the opposite azimuth
        flat2, flip2, c, sp0, sp1, step_lat = _lines(z, dx_rows, dy, azimuth_deg + 180.0, origin)
        if flat2 != flat or flip2:  # rounding put the two in different line families (45°)
            return (horizon_tangent_frame(z, dx_rows, dy, azimuth_deg, max_dist, curvature, earth_radius_m,
                                          out=out, **kw),
                    horizon_tangent_frame(z, dx_rows, dy, azimuth_deg + 180.0, max_dist, curvature,
                                          earth_radius_m, out=out_opposite, **kw))
    zf, spans_f = _frame_of(z, flat, False, cache)
    zr, spans_r = _frame_of(z, flat, True, cache)
    n0, n1 = zf.shape
    inv_r = 1.0 / earth_radius_m
    F, Fb, lmin = sweep_lines(zf, c, sp0, sp1, float(max_dist), inv_r, bool(curvature), int(near),
                               buf=_fbuf(cache, n0, n1, 2), cache=cache, both=True)
    c_r = np.ascontiguousarray(c[::-1])
    res = [np.empty(z.shape, dtype=np.float32) if out is None else out,
           np.empty(z.shape, dtype=np.float32) if out_opposite is None else out_opposite]
    # the unflipped sweep looks toward increasing frame rows
    ahead, behind = (res[1], res[0]) if flip else (res[0], res[1])
    with numba.parallel_chunksize(COMBINE_CHUNK):
        combine_near_far(F, lmin, zf, c, step_lat, float(max_dist), inv_r, bool(curvature), int(near), int(sub_rows),
                 int(sub_steps), ahead, flat, False, *spans_f)
        combine_near_far(Fb, lmin, zr, c_r, step_lat, float(max_dist), inv_r, bool(curvature), int(near), int(sub_rows),
                 int(sub_steps), behind, flat, True, *spans_r)
    return res[0], res[1]


# --------------------------------------------------------------------------------------
# per-cell kernels used by shadows.py
# --------------------------------------------------------------------------------------
@njit(inline="always", cache=True)
def is_shadowed(horizon_rad, altitude_rad):
    """THE shadow rule: a cell is in shadow when its horizon toward the source is strictly above
    the source (light grazing along the horizon lights it)."""
    return horizon_rad > altitude_rad


@njit(inline="always", cache=True)
def horizon_between(h0, h1, f):
    """The horizon between two sector horizons, a fraction ``f`` of the way from ``h0`` to ``h1``."""
    return h0 + f * (h1 - h0)


@njit(parallel=True, cache=True)
def shadow_from_horizons_kernel(hz, az_deg, alt_rad, out):
    """Interpolate horizons between sector centres and compare with the altitude.

    hz : (K, ny, nx) float32 [rad]; az_deg, alt_rad : (ny, nx) float64.
    out : (ny, nx) uint8 — 1 shadow, 0 lit, 255 nodata.
    """
    k, ny, nx = hz.shape
    step = 360.0 / k
    for i in prange(ny):
        for j in range(nx):
            u = (az_deg[i, j] % 360.0) / step
            k0 = int(math.floor(u))
            f = u - k0
            k0 = k0 % k
            k1 = (k0 + 1) % k
            h0 = hz[k0, i, j]
            h1 = hz[k1, i, j]
            alt = alt_rad[i, j]
            if not (math.isfinite(h0) and math.isfinite(h1)) or not math.isfinite(alt):
                out[i, j] = 255
                continue
            out[i, j] = 1 if is_shadowed(horizon_between(h0, h1, f), alt) else 0


@njit(parallel=True, cache=True)
def shadow_from_two_planes(h0p, h1p, f, alt_rad, out):
    """Scalar direction fast path: shadow = h0 + f (h1 - h0) > alt, 255 on nodata."""
    ny, nx = h0p.shape
    for i in prange(ny):
        for j in range(nx):
            h0 = h0p[i, j]
            h1 = h1p[i, j]
            if math.isnan(h0) or math.isnan(h1):
                out[i, j] = 255
            else:
                out[i, j] = 1 if is_shadowed(horizon_between(h0, h1, f), alt_rad) else 0


@njit(parallel=True, cache=True)
def darken_from_two_planes(values, h0p, h1p, f, alt_rad, out):
    """Fused: out = shadow flag, and values set to 0 where shadowed (NaN on nodata)."""
    ny, nx = h0p.shape
    for i in prange(ny):
        for j in range(nx):
            h0 = h0p[i, j]
            h1 = h1p[i, j]
            if math.isnan(h0) or math.isnan(h1):
                out[i, j] = 255
                values[i, j] = np.nan
            elif is_shadowed(horizon_between(h0, h1, f), alt_rad):
                out[i, j] = 1
                values[i, j] = 0.0
            else:
                out[i, j] = 0


@njit(parallel=True, cache=True)
def compare_kernel(h, alt_rad, out):
    """shadow = horizon > altitude; 255 where the horizon or altitude is NaN."""
    ny, nx = h.shape
    for i in prange(ny):
        for j in range(nx):
            a = alt_rad[i, j]
            hv = h[i, j]
            if not (math.isfinite(hv) and math.isfinite(a)):
                out[i, j] = 255
            else:
                out[i, j] = 1 if is_shadowed(hv, a) else 0


@njit(parallel=True, cache=True)
def sky_view_kernel(hz, slope_rad, aspect_rad, use_slope, out):
    """Sky-view factor from K sector horizons (see shadows.sky_view_factor)."""
    k, ny, nx = hz.shape
    dphi = 2.0 * math.pi / k
    for i in prange(ny):
        for j in range(nx):
            acc = 0.0
            bad = False
            sl = 0.0
            asp = 0.0
            cs = 1.0
            ss = 0.0
            tsl = 0.0
            if use_slope:
                sl = slope_rad[i, j]
                asp = aspect_rad[i, j]
                if not (math.isfinite(sl) and math.isfinite(asp)):
                    bad = True
                cs = math.cos(sl)
                ss = math.sin(sl)
                tsl = math.tan(sl)
            for q in range(k):
                h = hz[q, i, j]
                if not math.isfinite(h):
                    bad = True
                    break
                if h < 0.0:
                    h = 0.0
                if use_slope:
                    phi = q * dphi
                    cd = math.cos(phi - asp)
                    hp = math.atan(-tsl * cd)  # the tilted plane's own horizon
                    if hp > h:
                        h = hp
                    zen = 0.5 * math.pi - h
                    sz = math.sin(zen)
                    acc += cs * sz * sz + ss * cd * (zen - sz * math.cos(zen))
                else:
                    ch = math.cos(h)
                    acc += ch * ch
            out[i, j] = np.nan if bad else acc / k
