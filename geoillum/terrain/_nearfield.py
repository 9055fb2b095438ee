"""Near field and assembly of the horizon sweep (see :mod:`geoillum.terrain.horizons`):
each cell's exact march over its first steps, combined with the far field of the two sweep
lines that bracket it; plus the sweep frames (transposed / flipped copies of the DEM).

Numba kernels on plain arrays, no I/O.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ._sweep import NEG_HALF_PI, atan_kernel, line_position

COMBINE_CHUNK = 1  # rows blocks handed to a thread at a time (dynamic scheduling)
COMBINE_ROWS = 16  # rows per work item of combine_near_far


@njit(cache=True, inline="always", error_model="numpy")
def _bilinear(zc, r, x, io, jo):
    """Bilinear sample of zc at fractional (r, x); next to nodata the nearest valid cell,
    unless that is the observer's own cell (io, jo): NaN then (a void next to a cell must
    not hand it its own elevation as terrain, a false flat horizon)."""
    n0, n1 = zc.shape
    r0 = int(math.floor(r))
    x0 = int(math.floor(x))
    if r0 >= n0 - 1:
        r0 = n0 - 1
    if x0 >= n1 - 1:
        x0 = n1 - 1
    if r0 < 0:
        r0 = 0
    if x0 < 0:
        x0 = 0
    fr = r - r0
    fx = x - x0
    r1 = r0 + 1 if r0 + 1 < n0 else r0
    x1 = x0 + 1 if x0 + 1 < n1 else x0
    z00 = np.float64(zc[r0, x0])
    z01 = np.float64(zc[r0, x1])
    z10 = np.float64(zc[r1, x0])
    z11 = np.float64(zc[r1, x1])
    v = (z00 * (1 - fr) * (1 - fx) + z01 * (1 - fr) * fx + z10 * fr * (1 - fx) + z11 * fr * fx)
    if math.isfinite(v):
        return v
    rn = r0 if fr < 0.5 else r1
    xn = x0 if fx < 0.5 else x1
    if rn == io and xn == jo:
        return np.nan
    return np.float64(zc[rn, xn])


@njit(cache=True, inline="always", error_model="numpy")
def _near_sample(zc, rk, fr, x, n1, io, jo):
    """The near-field sample at row rk + fr, column x for the observer at (io, jo) (bilinear;
    nearest valid next to nodata, see :func:`_bilinear`)."""
    x0 = int(x) if x >= 0.0 else 0
    if x0 >= n1 - 1:
        x0 = n1 - 1
    fx = x - x0
    x1 = x0 + 1 if x0 + 1 < n1 else x0
    r1 = rk + 1 if fr > 0.0 else rk
    z00 = np.float64(zc[rk, x0])
    z01 = np.float64(zc[rk, x1])
    z10 = np.float64(zc[r1, x0])
    z11 = np.float64(zc[r1, x1])
    z = (z00 + fx * (z01 - z00)) * (1.0 - fr) + (z10 + fx * (z11 - z10)) * fr
    if not math.isfinite(z):
        z = _bilinear(zc, rk + fr, x, io, jo)
    return z


@njit(cache=True, inline="always", error_model="numpy")
def _near_max(zc, rk, fr, x, n1, io, jo, zo, d, cv, tbest):
    """max(tbest, tangent [-] from a cell at elevation zo to the near-field sample at row
    rk + fr, column x, d metres away, curvature drop d² cv); tbest where the sample is nodata."""
    z = _near_sample(zc, rk, fr, x, n1, io, jo)
    if not math.isfinite(z):
        return tbest
    tt = (z - np.float64(zo) - d * d * cv) / d
    return tt if tt > tbest else tbest


@njit(cache=True)
def nodata_spans(zc):
    """Runs of non-finite cells per row of zc, CSR style: row r holds [a[k], b[k]) for
    k in ptr[r]:ptr[r+1]."""
    n0, n1 = zc.shape
    cnt = 0
    for i in range(n0):
        prev = True
        for j in range(n1):
            ok = math.isfinite(zc[i, j])
            if not ok and prev:
                cnt += 1
            prev = ok
    ptr = np.zeros(n0 + 1, dtype=np.int64)
    sa = np.empty(cnt, dtype=np.int64)
    sb = np.empty(cnt, dtype=np.int64)
    k = 0
    for i in range(n0):
        j = 0
        while j < n1:
            if math.isfinite(zc[i, j]):
                j += 1
                continue
            sa[k] = j
            while j < n1 and not math.isfinite(zc[i, j]):
                j += 1
            sb[k] = j
            k += 1
        ptr[i + 1] = k
    return ptr, sa, sb


@njit(cache=True, inline="always", error_model="numpy")
def _far_cell(F, ci, lmin, n1, j):  # F: one row (nlines,)
    """Far-field horizon of cell j in a row: the weighted mean of the two line points that
    bracket it (line l at column x = l + ci gives 1 - frac(x) to floor(x), frac(x) to the
    next cell), -pi/2 when neither sees terrain. Generic (edge) version."""
    nl = F.shape[0]
    l0 = j - int(math.floor(ci)) - lmin
    wa = 0.0
    va = 0.0
    wb = 0.0
    vb = 0.0
    for li in range(l0 - 2, l0 + 2):
        if li < 0 or li >= nl:
            continue
        inside, j0, f = line_position((li + lmin) + ci, n1)
        if not inside:
            continue
        v = F[li]
        if v != v:
            continue
        if j0 == j and 1.0 - f > 1e-9:
            wa = 1.0 - f
            va = v
        if j0 + 1 == j and f > 1e-9:
            wb = f
            vb = v
    ws = wa + wb
    if ws > 1e-9:
        return (wa * va + wb * vb) / ws
    return NEG_HALF_PI


@njit(parallel=True, cache=True, error_model="numpy")
def combine_near_far(F, lmin, zc, c, step_lat, max_dist, inv_r, curvature, near, sub_rows, sub_steps, out, flat, flip,
             span_ptr, span_a, span_b):
    """Horizon angle [rad] per cell: max(exact near field, interpolated far field).

    Near field: the first ``near`` steps marched from the cell centre itself (its own
    elevation), sampling each step's row linearly (bilinear between rows for sub-steps);
    far field: the weighted mean of the far-field horizons of the two lines bracketing the
    cell. The result goes to ``out`` (ny, nx) in the grid's orientation: frame cell (i, j)
    is out[i', j] (steep) or out[j, i'] (flat), i' = n0 - 1 - i when ``flip``. Row by row:
    for each near-field offset the interior cells of the row take the
    same fractional offsets (one vectorised pass); the row ends and samples touching
    nodata (``span_*``, from :func:`nodata_spans`) are redone cell by cell.
    """
    n0, n1 = zc.shape
    nsub = min(near, sub_rows) * sub_steps
    ntot = nsub + max(near - sub_rows, 0)
    q_t = np.empty(ntot)
    for q in range(ntot):
        q_t[q] = (q + 1) / sub_steps if q < nsub else float(q - nsub + 1 + sub_rows)
    q_row = np.empty(ntot, dtype=np.int64)
    q_fr = np.empty(ntot)
    for q in range(ntot):
        q_row[q] = int(math.floor(q_t[q]))
        q_fr[q] = q_t[q] - q_row[q]
    half_inv_r = 0.5 * inv_r
    cv = half_inv_r if curvature else 0.0
    nq_j = np.zeros(n1, dtype=np.int64)
    for j in range(n1):
        for q in range(ntot):
            if q_t[q] * step_lat[j] <= max_dist:
                nq_j[j] = q + 1
    nq_min = ntot
    for j in range(n1):
        if nq_j[j] < nq_min:
            nq_min = nq_j[j]
    inv_d = np.empty((ntot, n1))
    corr = np.empty((ntot, n1))
    for q in range(ntot):
        for j in range(n1):
            d = q_t[q] * step_lat[j]
            inv_d[q, j] = 1.0 / d
            corr[q, j] = d * d * cv
    nrb = (n0 + COMBINE_ROWS - 1) // COMBINE_ROWS
    for rb in prange(nrb):  # blocks of rows share the work arrays
        _combine_rows(np.int64(rb), F, lmin, zc, c, step_lat, cv, out, flat, flip, span_ptr, span_a, span_b, ntot,
                      q_t, q_row, q_fr, nq_j, nq_min, inv_d, corr)


@njit(cache=True, error_model="numpy")
def _combine_rows(rb, F, lmin, zc, c, step_lat, cv, out, flat, flip, span_ptr, span_a, span_b, ntot, q_t, q_row, q_fr,
                  nq_j, nq_min, inv_d, corr):
    """Rows ``rb * COMBINE_ROWS ...`` of :func:`combine_near_far` (the body of its parallel loop).

    Compiled on its own, so that numba's parallel passes see a one-call loop: their cost grows
    with the loop body, and the split cuts the first compile without changing a result.
    """
    n0, n1 = zc.shape
    tb = np.empty(n1)
    ta = np.empty(n1)
    hrow = np.empty(n1)
    for i in range(rb * COMBINE_ROWS, min(rb * COMBINE_ROWS + COMBINE_ROWS, n0)):
        tb[:] = -np.inf
        dci = c[i + 1] - c[i] if i + 1 < n0 else 0.0
        zo_row = zc[i]
        for q in range(ntot):
            rk = i + q_row[q]
            fr = q_fr[q]
            if rk > n0 - 1 or (rk == n0 - 1 and fr > 0.0):
                break
            t = q_t[q]
            off = t * dci
            k = int(math.floor(off))
            fx = off - k
            r1 = rk + 1 if fr > 0.0 else rk
            # interior: x0 = j + k in [0, n1 - 2]
            ja = -k if k < 0 else 0
            jb = n1 - 1 - k
            if jb > n1:
                jb = n1
            if q >= nq_min or jb <= ja:
                ja = 0
                jb = 0
            m = jb - ja
            if m > 0:
                a0 = zc[rk, ja + k:jb + k]
                a1 = zc[rk, ja + k + 1:jb + k + 1]
                zo = zo_row[ja:jb]
                iq = inv_d[q, ja:jb]  # 1 / distance and curvature drop of sample q [1/m], [m]
                cq = corr[q, ja:jb]
                tv = tb[ja:jb]
                if fr > 0.0:
                    b0 = zc[r1, ja + k:jb + k]
                    b1 = zc[r1, ja + k + 1:jb + k + 1]
                    w0 = 1.0 - fr
                    for p in range(m):
                        p0 = np.float64(a0[p])
                        q0 = np.float64(b0[p])
                        z = (p0 + fx * (np.float64(a1[p]) - p0)) * w0 + (q0 + fx * (np.float64(b1[p]) - q0)) * fr
                        tt = (z - np.float64(zo[p]) - cq[p]) * iq[p]
                        v = tv[p]
                        tv[p] = tt if tt > v else v
                else:
                    for p in range(m):
                        p0 = np.float64(a0[p])
                        z = p0 + fx * (np.float64(a1[p]) - p0)
                        tt = (z - np.float64(zo[p]) - cq[p]) * iq[p]
                        v = tv[p]
                        tv[p] = tt if tt > v else v
                # samples touching nodata: redo with the nearest-valid rule
                for rr in (rk, r1):
                    for s in range(span_ptr[rr], span_ptr[rr + 1]):
                        j_lo = span_a[s] - 1 - k
                        j_hi = span_b[s] - k
                        if j_lo < ja:
                            j_lo = ja
                        if j_hi > jb:
                            j_hi = jb
                        for j in range(j_lo, j_hi):
                            if not math.isfinite(zo_row[j]):
                                continue  # a nodata cell: NaN whatever it sees
                            tb[j] = _near_max(zc, rk, fr, j + off, n1, i, j, zo_row[j], t * step_lat[j], cv, tb[j])
                    if r1 == rk:
                        break
            # the rest of the row, cell by cell
            for part in range(2):
                if m > 0:
                    j_lo, j_hi = (0, ja) if part == 0 else (jb, n1)
                else:
                    if part == 1:
                        break
                    j_lo, j_hi = 0, n1
                for j in range(j_lo, j_hi):
                    if q >= nq_j[j]:
                        continue
                    x = j + off
                    if x < -1e-9 or x > n1 - 1 + 1e-9:
                        continue
                    tb[j] = _near_max(zc, rk, fr, x, n1, i, j, zo_row[j], t * step_lat[j], cv, tb[j])
        # far field + near field
        for j in range(n1):
            ta[j] = atan_kernel(tb[j])
        ci = c[i]
        kc = int(math.floor(ci))
        Fi = F[i]
        nl = Fi.shape[0]
        io = np.int64(n0 - 1 - i) if flip else np.int64(i)
        # interior cells in one branch-free pass: the line just left of (or at) the cell
        # and the one before it, located exactly as the sweep located them (cells where
        # rounding moves a line across a cell edge are flagged and redone below)
        ja = 1 if 1 > kc + lmin + 1 else kc + lmin + 1  # 1 <= la
        jz = n1 - 1 if n1 - 1 < nl + kc + lmin else nl + kc + lmin  # la < nl
        # (slices indexed from 0 and bitwise logic: no wraparound or branches, so it vectorises)
        m = jz - ja
        if m > 0:
            la0 = ja - kc - lmin
            Fa = Fi[la0:la0 + m]
            Fb = Fi[la0 - 1:la0 - 1 + m]
            tas = ta[ja:jz]
            tbs = tb[ja:jz]
            hrs = hrow[ja:jz]
            for p in range(m):
                la = (ja + p) - kc
                xa = la + ci
                xb = (la - 1) + ci
                fj = np.float64(ja + p)
                okj = (math.floor(xa) == fj) & (math.floor(xb) == fj - 1.0)
                wa = 1.0 - (xa - fj)
                wb = xb - (fj - 1.0)
                va = np.float64(Fa[p])
                vb = np.float64(Fb[p])
                ua = (wa > 1e-9) & (va == va)
                ub = (wb > 1e-9) & (vb == vb)
                wa = wa if ua else 0.0
                wb = wb if ub else 0.0
                num = wa * (va if ua else 0.0) + wb * (vb if ub else 0.0)
                ws = wa + wb
                hf = num / (ws if ws > 1e-9 else 1.0)
                h = hf if ws > 1e-9 else NEG_HALF_PI
                hn = tas[p]
                h = hn if (tbs[p] > -np.inf) & (hn > h) else h
                hrs[p] = h if okj else np.inf
        for j in range(n1):
            zo = zo_row[j]
            if not math.isfinite(zo):
                h = np.nan
            elif ja <= j < jz and hrow[j] != np.inf:
                h = hrow[j]
            else:
                h = _far_cell(Fi, ci, lmin, n1, j)
                tbest = tb[j]
                if tbest > -np.inf:
                    hn = ta[j]
                    if hn > h:
                        h = hn
            if flat:
                out[j, io] = h
            else:
                out[io, j] = h


@njit(parallel=True, cache=True)
def frame_of_lines(z, flat, flip, out):
    """out = z (steep) or z.T (flat), rows reversed when ``flip``: a sweep frame, float64."""
    n0, n1 = out.shape
    tb = 32
    nb0 = (n0 + tb - 1) // tb
    for b0 in prange(nb0):
        i0 = b0 * tb
        i1 = min(i0 + tb, n0)
        for j0 in range(0, n1, tb):
            j1 = min(j0 + tb, n1)
            for i in range(i0, i1):
                ii = n0 - 1 - i if flip else i
                for j in range(j0, j1):
                    out[i, j] = z[j, ii] if flat else z[ii, j]
