"""Far field of the horizon sweep (see :mod:`geoillum.terrain.horizons` for the method):
lines along one azimuth (and, on request, the opposite one), sampled once, swept with the
upper convex hulls of :mod:`._hull`.

Numba kernels on plain arrays, no I/O. ``atan_kernel`` (Cephes, within 1 ulp of libm) vectorises
where ``math.atan`` does not.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from ._hull import CHUNK, chunk_max, far_line, pass_down

EARTH_RADIUS_M = 6371008.8  # IUGG mean Earth radius [m]
NEG_HALF_PI = -0.5 * math.pi
LINE_GROUP = 16  # neighbouring lines sampled together by the sweep (memory order)
# work handed to the threads at a time (dynamic scheduling keeps both cores busy when
# the work per item is uneven or a core is shared): line groups
SWEEP_CHUNK = 2


# --------------------------------------------------------------------------------------
# arctangent that LLVM can vectorise (Cephes atan: rational approximation after range
# reduction; within 1 ulp of libm's atan, exact at 0, +-pi/2 at +-inf, NaN passes)
# --------------------------------------------------------------------------------------
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17


@njit(cache=True, inline="always", error_model="numpy")
def atan_kernel(x):
    ax = abs(x)
    big = ax > _T3P8
    mid = ax > 0.66
    xr = -1.0 / ax if big else ((ax - 1.0) / (ax + 1.0) if mid else ax)
    y0 = 0.5 * math.pi if big else (0.25 * math.pi if mid else 0.0)
    mb = _MOREBITS if big else (0.5 * _MOREBITS if mid else 0.0)
    z = xr * xr
    p = ((((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z - 7.500855792314704667340e1) * z
          - 1.228866684490136173410e2) * z - 6.485021904942025371773e1)
    q = (((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z + 4.328810604912902668951e2) * z
          + 4.853903996359136964868e2) * z + 1.945506571482613964425e2)
    r = y0 + (xr + (xr * z * p / q + mb))
    return r if x > 0.0 else (-r if x < 0.0 else x)


@njit(cache=True, inline="always", error_model="numpy")
def line_position(x, n1):
    """``(inside, j0, f)``: a line point at fractional column x of a row of n1 cells lies
    between cells j0 and j0 + 1, at fraction f. The one rule the sweep samples lines by and
    :func:`geoillum.terrain._nearfield._far_cell` finds them by."""
    if x < -1e-9 or x > n1 - 1 + 1e-9:
        return False, 0, 0.0
    j0 = int(math.floor(x))
    if j0 < 0:
        j0 = 0
    f = x - j0
    if j0 >= n1 - 1:
        j0 = n1 - 1
        f = 0.0
    return True, j0, f


@njit(cache=True, inline="always", error_model="numpy")
def _line_sample(zc, i, x, n1):
    """Elevation of frame row i at fractional column x: linear between the two cells, the
    nearer valid one next to nodata, NaN outside the row or on nodata."""
    inside, j0, f = line_position(x, n1)
    if not inside:
        return np.nan
    za = np.float64(zc[i, j0])  # float32 frames: arithmetic in float64
    if f > 0.0:
        zb = np.float64(zc[i, j0 + 1])
        if math.isfinite(za) and math.isfinite(zb):
            return za + f * (zb - za)
        return za if f < 0.5 else zb
    return za


@njit(cache=True, inline="always", error_model="numpy")
def _line_angles(best, S, V, s_off, cr, ia, ilo, ihi, ib, H):
    """H[ia:ib+1] = the line points' horizon angles [rad]: atan(best + (S - s_off) / R) where
    a tangent exists, NaN elsewhere (``cr`` = 1/R, or 0 without curvature)."""
    # slices indexed from 0: no negative-index wraparound, so LLVM vectorises the atan
    m = ihi + 1 - ilo
    bs = best[ilo:ihi + 1]
    Ss = S[ilo:ihi + 1]
    Vs = V[ilo:ihi + 1]
    Hs = H[ilo:ihi + 1]
    for p in range(m):
        a = atan_kernel(bs[p] + (Ss[p] - s_off) * cr)
        Hs[p] = a if Vs[p] & (bs[p] != -np.inf) else np.nan
    for i in range(ia, ilo):
        H[i] = np.nan
    for i in range(ihi + 1, ib + 1):
        H[i] = np.nan


def _sweep_work(n0, cache=None):
    """Per-thread work arrays of :func:`_sweep_range` for frames of ``n0`` steps (allocated
    once, reused by every azimuth: fresh pages cost more than the arithmetic on them)."""
    nt = numba.get_num_threads()
    key = ("sweep_work", n0, nt)
    if cache is not None and key in cache:
        return cache[key]
    g = LINE_GROUP
    nc = n0 // CHUNK + 1
    work = (np.empty((nt, g, n0)), np.empty((nt, g, n0)), np.empty((nt, g, n0), dtype=np.bool_),
            np.empty((nt, g, n0), dtype=np.float32), np.empty((nt, 3, n0)), np.empty((nt, n0), dtype=np.int64),
            np.empty((nt, nc)), np.empty((nt, n0 + 2)), np.empty((nt, n0, g)),
            # both directions at once: the mirrored line, the passes' results, its F rows
            np.empty((nt, 7, n0)), np.empty((nt, n0), dtype=np.bool_), np.empty((nt, n0), dtype=np.int64),
            np.empty((nt, nc)), np.empty((nt, n0 + 2)), np.empty((nt, g, n0), dtype=np.float32))
    if cache is not None:
        cache[key] = work
    return work


def sweep_lines(zc, c, sp0, sp1, max_dist, inv_r, curvature, near, buf=None, cache=None, both=False):
    """Sweep all lines of one azimuth in the canonical frame (and of the opposite one).

    zc : (n0, n1) float64 — elevation, "ahead" (the look direction) = increasing axis 0.
    c : (n0,) float64 — lateral position (axis-1 index) of line 0 at step i.
    sp0 : (n1,) float64 — spacing along axis 0 as a function of the axis-1 index [m].
    sp1 : (n0,) float64 — spacing along axis 1 as a function of the axis-0 index [m].
    max_dist : float — search distance [m] (inf = unlimited).

    buf : 1-D float32 work array reused between calls (grown as needed), or None.
    cache : dict that keeps the per-thread work arrays between calls, or None.

    both : also the opposite direction (toward decreasing axis 0) from the same lines: each
        block's hulls are built once for the two (:func:`._hull.pass_down` on the line and
        on its mirror image).

    Returns ``(F, lmin)``: F (n0, nlines) float32 — far-field horizon angle [rad] of line
    ``lmin + l`` at step i (NaN where the line sample is invalid or sees no terrain; left
    unwritten where the line is outside the grid, which :func:`._nearfield.combine_near_far` never reads).
    With ``both``, ``(F, Fb, lmin)``: ``Fb[k]`` is the opposite direction's at step ``n0 - 1 - k``
    (the row order of the reversed frame).
    """
    n0, n1 = zc.shape
    lmin = int(math.floor(-float(c.max()))) - 1
    lmax = int(math.ceil(n1 - 1 - float(c.min()))) + 1
    size = n0 * (lmax - lmin + 1)
    nf = 2 if both else 1
    if buf is not None and buf.size >= nf * size:
        F = buf[:size].reshape(n0, lmax - lmin + 1)
        Fb = buf[size:2 * size].reshape(n0, lmax - lmin + 1) if both else F[:1]
    else:
        F = np.empty((n0, lmax - lmin + 1), dtype=np.float32)
        Fb = np.empty_like(F) if both else F[:1]
    with numba.parallel_chunksize(SWEEP_CHUNK):  # dynamic: line groups differ in length
        _sweep_range(zc, c, sp0, sp1, max_dist, inv_r, curvature, F, Fb, bool(both), lmin, lmax, near,
                     _sweep_work(n0, cache))
    return (F, Fb, lmin) if both else (F, lmin)


@njit(parallel=True, cache=True, error_model="numpy")
def _sweep_range(zc, c, sp0, sp1, max_dist, inv_r, curvature, F, Fb, both, lmin, lmax, near, work):
    n0, n1 = zc.shape
    Sw, Ww, Vw, Hw, Rw, Bw, Cw, Mw, Zw, Xw, Vmw, Bmw, Cmw, Mmw, Hbw = work
    cr = inv_r if curvature else 0.0
    half_inv_r = 0.5 * inv_r
    finite_d = math.isfinite(max_dist)
    nlines = lmax - lmin + 1
    const_sp0 = True
    for j in range(1, n1):
        if sp0[j] != sp0[0]:
            const_sp0 = False
            break
    s_common = np.zeros(n0)  # along-line distance, the same for every line when sp0 is constant
    for i in range(1, n0):
        lat = (c[i] - c[i - 1]) * 0.5 * (sp1[i] + sp1[i - 1])
        s_common[i] = s_common[i - 1] + math.sqrt(sp0[0] * sp0[0] + lat * lat)
    b_common = np.zeros(n0, dtype=np.int64)  # block index of s_common
    if finite_d:
        for i in range(n0):
            b_common[i] = int(s_common[i] / max_dist)
    nblk_common = b_common[n0 - 1] + 2
    # lines are handled in groups of LINE_GROUP neighbours, sampled row by row (the
    # grid is read in memory order), each then swept on its own
    ngroups = (nlines + LINE_GROUP - 1) // LINE_GROUP
    for gi in prange(ngroups):
        l0g = gi * LINE_GROUP
        ng = min(LINE_GROUP, nlines - l0g)
        # ---- samples along the lines (linear interpolation across axis 1); the work arrays
        # belong to this thread
        tid = numba.get_thread_id()
        Sg = Sw[tid]
        Wg = Ww[tid]
        Vg = Vw[tid]
        Hg = Hw[tid]
        sg = np.zeros(ng)
        # per-line work arrays, shared by the lines of the group (reset per line)
        best = Rw[tid, 0]
        hs = Rw[tid, 1]
        hw = Rw[tid, 2]
        Bl = Bw[tid]
        cmax = Cw[tid]
        bmax_l = Mw[tid]
        Zg = Zw[tid]  # (n0, LINE_GROUP): row i of the group's lines, contiguous (SIMD)
        Sm = Xw[tid, 0]  # the mirrored line (both directions)
        Wm = Xw[tid, 1]
        oA = Xw[tid, 2]
        cA = Xw[tid, 3]
        oM = Xw[tid, 4]
        cM = Xw[tid, 5]
        best_m = Xw[tid, 6]
        Vm = Vmw[tid]
        Bm = Bmw[tid]
        cmax_m = Cmw[tid]
        bmax_m = Mmw[tid]
        Hb = Hbw[tid]
        l0 = lmin + l0g
        # rows where some line of the group crosses the grid (c is monotone: an interval);
        # the lines are NaN elsewhere
        ia = n0
        ib = -1
        for i in range(n0):
            if (l0 + ng - 1) + c[i] >= -1e-9 and l0 + c[i] <= n1 - 1 + 1e-9:
                if ia == n0:
                    ia = i
                ib = i
        if not const_sp0:  # along-line distance, per line (spacing varies across the frame)
            for i in range(n0):
                for g in range(ng):
                    if i > 0:
                        xm = (l0 + g) + 0.5 * (c[i] + c[i - 1])
                        if xm <= 0.0:
                            a0 = sp0[0]
                        elif xm >= n1 - 1:
                            a0 = sp0[n1 - 1]
                        else:
                            jm = int(xm)
                            fm = xm - jm
                            a0 = sp0[jm] + fm * (sp0[jm + 1] - sp0[jm])
                        lat = (c[i] - c[i - 1]) * 0.5 * (sp1[i] + sp1[i - 1])
                        sg[g] = sg[g] + math.sqrt(a0 * a0 + lat * lat)
                    Sg[g, i] = sg[g]
        for i in range(ia, ib + 1):
            ci = c[i]
            zr = Zg[i]
            if l0 + ci >= 0.0 and (l0 + ng - 1) + ci < n1 - 1:
                # every line of the group between two cells of this row: branch-free
                for g in range(ng):
                    x = (l0 + g) + ci
                    j0 = int(x)
                    f = x - j0
                    za = np.float64(zc[i, j0])  # float32 frames: arithmetic in float64
                    zr[g] = za + f * (np.float64(zc[i, j0 + 1]) - za)
                for g in range(ng):
                    if not math.isfinite(zr[g]):  # next to nodata: the rule below
                        zr[g] = _line_sample(zc, i, (l0 + g) + ci, n1)
            else:
                for g in range(ng):
                    zr[g] = _line_sample(zc, i, (l0 + g) + ci, n1)
        for g in range(ng):
            S = s_common if const_sp0 else Sg[g]
            W = Wg[g]
            V = Vg[g]
            nvalid = 0
            ilo = n0
            ihi = -1
            for i in range(ia, ib + 1):
                z = Zg[i, g]
                ok = math.isfinite(z)
                V[i] = ok
                if ok:
                    s = S[i]
                    W[i] = z - s * s * half_inv_r if curvature else z
                    nvalid += 1
                    if ilo == n0:
                        ilo = i
                    ihi = i
                else:
                    W[i] = -np.inf
            if nvalid == 0:
                for i in range(ia, ib + 1):
                    Hg[g, i] = np.nan
                    Hb[g, n0 - 1 - i] = np.nan
                continue
            # ---- ahead = increasing index
            if const_sp0:
                B = b_common
                nblk = nblk_common
            else:
                B = Bl
                for i in range(n0):
                    B[i] = int(S[i] / max_dist) if finite_d else 0
                nblk = B[n0 - 1] + 2
            if not both:
                far_line(S, W, V, ilo, ihi, B, nblk, finite_d, max_dist, near, best, hs, hw, cmax, bmax_l)
                _line_angles(best, S, V, 0.0, cr, ia, ilo, ihi, ib, Hg[g])
                continue
            # ---- both directions: the line and its mirror image (s -> -s, index k = n0-1-i,
            # blocks numbered from the other end); w = z - s²/2R is the same on both, and the
            # opposite direction's angle is atan(best - s/R) (its s is -s)
            klo = n0 - 1 - ihi
            khi = n0 - 1 - ilo
            btop = B[n0 - 1]
            for k in range(klo, khi + 1):
                i = n0 - 1 - k
                Sm[k] = -S[i]
                Wm[k] = W[i]
                Vm[k] = V[i]
                Bm[k] = btop - B[i]
            oA[ilo:ihi + 1] = -np.inf
            cA[ilo:ihi + 1] = -np.inf
            oM[klo:khi + 1] = -np.inf
            cM[klo:khi + 1] = -np.inf
            bmaxm = bmax_m[:btop + 1] if btop + 1 <= bmax_m.shape[0] else np.empty(btop + 1)
            if finite_d:
                chunk_max(W, ilo, ihi, cmax)
                chunk_max(Wm, klo, khi, cmax_m)
                bmaxm[:] = -np.inf
                for k in range(klo, khi + 1):
                    if Wm[k] > bmaxm[Bm[k]]:
                        bmaxm[Bm[k]] = Wm[k]
            # look up along the line (own) and down into each block (cross, for the mirror);
            # then the mirror, its look-down queries bounded by the first pass's results
            pass_down(S, W, V, B, ilo, ihi, near, max_dist, oA, cA, oA, False, cmax, bmaxm, hs, hw)
            pass_down(Sm, Wm, Vm, Bm, klo, khi, near, max_dist, oM, cM, oA, True, cmax_m, bmaxm, hs, hw)
            for i in range(ilo, ihi + 1):
                best[i] = max(oA[i], cM[n0 - 1 - i])
            for k in range(klo, khi + 1):
                best_m[k] = max(oM[k], cA[n0 - 1 - k])
            _line_angles(best, S, V, 0.0, cr, ia, ilo, ihi, ib, Hg[g])
            _line_angles(best_m, Sm, Vm, 0.0, cr, n0 - 1 - ib, klo, khi, n0 - 1 - ia, Hb[g])
        # rows outside [ia, ib] are left as they are: no line of the group crosses the grid
        # there, and combine_near_far reads a line only where it does
        for i in range(ia, ib + 1):
            Fr = F[i, l0g:l0g + ng]
            for g in range(ng):
                Fr[g] = Hg[g, i]
        if both:
            for k in range(n0 - 1 - ib, n0 - ia):
                Fr = Fb[k, l0g:l0g + ng]
                for g in range(ng):
                    Fr[g] = Hb[g, k]
