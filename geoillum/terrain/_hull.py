"""Upper convex hulls along one sweep line (see :mod:`geoillum.terrain.horizons`).

Points are ``(s, w)``: along-line distance [m] and curvature-reduced elevation [m], ``s``
strictly increasing with the index. The curved-earth tangent slope [-] from an observer
``o`` to a point ``u`` is ``(w_u - w_o) / (s_u - s_o) + s_o / R`` looking toward increasing
``s`` and ``(w_u - w_o) / (s_o - s_u) - s_o / R`` looking back, so the largest one is a
tangent to the upper hull of the points in the window either way.

:func:`pass_down` builds every block's suffix hull once and answers from it both the
queries that look up (toward increasing index) within a block and those that look down
into it from the next block; run on a line and on its mirror image it gives both
directions of the line. :func:`far_line` is the one-direction sweep (a suffix hull per
block, the next block's prefix hull built lazily, only as far as a query needs). Numba
kernels on plain arrays, no I/O.
"""
from __future__ import annotations

import numpy as np
from numba import njit

CHUNK = 16  # samples per run in the bounded direct scan


@njit(cache=True, inline="always", error_model="numpy")
def _is_tangent(hs, hw, n, rev, so, wo, k, sg):
    """True when vertex k's outgoing edge does not rise above the line from the observer.

    Vertex k, counted from the observer's side, is hs[n-1-k] when ``rev`` else hs[k];
    ``sg`` = 1 for an observer left of the hull, -1 for one right of it (the positions
    mirrored, s -> -s)."""
    if k >= n - 1:
        return True
    if rev:
        a = n - 1 - k
        b = a - 1
    else:
        a = k
        b = k + 1
    # edge(a->b) <= slope(o->a)  <=>  (wb-wa)(sa-so) <= (wa-wo)(sb-sa)
    return (hw[b] - hw[a]) * (sg * (hs[a] - so)) <= (hw[a] - wo) * (sg * (hs[b] - hs[a]))


@njit(cache=True, inline="always", error_model="numpy")
def _tangent(hs, hw, n, rev, so, wo, sg):
    """Largest slope (w - wo) / (sg (s - so)) from (so, wo) to the n hull vertices, the
    observer left (``sg`` = 1) or right (``sg`` = -1) of all of them.

    The predicate "edge k does not rise above the observer's line to vertex k" is
    monotone along an upper hull; galloping from the near end, then bisection, finds the
    first vertex where it holds (hulls here are small and the tangent point near: ~2.5
    tests per query on real DEMs).
    """
    lo = 0
    step = 1
    hi = 0
    while not _is_tangent(hs, hw, n, rev, so, wo, hi, sg):
        lo = hi + 1
        hi = hi + step
        step *= 2
        if hi >= n - 1:
            hi = n - 1
            break
    while lo < hi:
        mid = (lo + hi) // 2
        if _is_tangent(hs, hw, n, rev, so, wo, mid, sg):
            hi = mid
        else:
            lo = mid + 1
    k = n - 1 - lo if rev else lo
    return (hw[k] - wo) / (sg * (hs[k] - so))


@njit(cache=True, inline="always", error_model="numpy")
def _push_left(hs, hw, top, su, wu):
    """Push (su, wu), left of every vertex, on a stack hull (top = leftmost); new top."""
    while top >= 2:
        a = top - 1
        b = top - 2
        # drop a if it is not above the segment (u -> b)
        if (hw[a] - wu) * (hs[b] - su) <= (hw[b] - wu) * (hs[a] - su):
            top -= 1
        else:
            break
    hs[top] = su
    hw[top] = wu
    return top + 1


@njit(cache=True, inline="always", error_model="numpy")
def _scan_down(S, W, V, cmax, o, k, klo, lim, t, dlong):
    """max(t, largest (W_u - W_o) / (S_o - S_u) over valid u = k, k-1, ... >= klo with
    S_u >= lim), skipping runs of CHUNK samples whose highest sample (``cmax``) cannot
    beat the best so far (a conservative bound: the result is unchanged)."""
    so = S[o]
    wo = W[o]
    while k >= klo and S[k] >= lim:
        kc = k // CHUNK
        kstart = kc * CHUNK
        cm = cmax[kc] - wo
        if cm <= t * (so - S[k] if cm >= 0.0 else dlong):
            k = kstart - 1
            continue
        if kstart < klo:
            kstart = klo
        while k >= kstart and S[k] >= lim:
            if V[k]:
                d = so - S[k]
                if W[k] - wo > t * d:
                    tk = (W[k] - wo) / d
                    if tk > t:
                        t = tk
            k -= 1
    return t


@njit(cache=True, inline="always", error_model="numpy")
def chunk_max(W, ilo, ihi, cmax):
    """cmax[c] = the highest W of samples c*CHUNK .. c*CHUNK+CHUNK-1 (-inf marks invalid)."""
    for kc in range(ilo // CHUNK, ihi // CHUNK + 1):
        a = max(kc * CHUNK, ilo)
        b = min(kc * CHUNK + CHUNK, ihi + 1)
        m = -np.inf
        for k in range(a, b):
            if W[k] > m:
                m = W[k]
        cmax[kc] = m


@njit(cache=True, inline="always", error_model="numpy")  # inlined: ~1.6x faster than a call
def pass_down(S, W, V, B, ilo, ihi, near, max_dist, own, cross, lb, lb_on, cmax, bmax, hs, hw):
    """Sweep one line toward decreasing index, keeping the current block's suffix hull.

    S, W, V, B : along-line distance [m] (increasing), curvature-reduced elevation [m]
    (-inf where invalid), validity, block index (blocks of length D = ``max_dist``, one
    block when D is infinite); valid samples lie in ilo..ihi.

    own[i] = largest (W_u - W_i) / (S_u - S_i) over valid u >= i + near + 1 in i's own
    block (looking up; -inf when none). cross[o] = max(cross[o], largest (W_u - W_o) /
    (S_o - S_u) over valid u <= o - near - 1 in the block before o's with S_u >= S_o - D)
    (looking down: with the mirrored pass's own queries this is the whole window). Where
    the window is a suffix of that block it is a hull query, else (the first ``near``
    observers of a block) a bounded direct scan.

    lb_on: skip a hull query that cannot beat ``lb[n - 1 - o]`` (a lower bound of o's
    final result), from the block's highest sample ``bmax``; cmax: chunk maxima of W.
    """
    n = S.shape[0]
    dlong = max_dist * (1.0 + 1e-9)
    top = 0
    cur = -1
    blk_end = -1
    oc = -1  # pending look-down observers of the block above, answered from this hull
    oc_lo = 0
    for p in range(ihi, ilo - 2, -1):  # p = ilo - 1 only answers the last pending queries
        b = B[p] if p >= ilo else -2
        # queries whose window excludes p (all of them when p starts a new block)
        sp = S[p] if b == cur else -np.inf
        while oc >= oc_lo and sp < S[oc] - max_dist:
            oc = _cross_query(S, W, V, oc, top, hs, hw, cross, lb, lb_on, n, bmax[cur], S[blk_end], dlong)
        if p < ilo:
            break
        if b != cur:
            top = 0
            oc = -1
            if cur == b + 1:
                # observers of block cur = [p + 1, blk_end]: the first `near` ones scan
                # directly (their window stops short of this block's end), the rest wait
                for o in range(p + 1, min(p + 1 + near, blk_end + 1)):
                    if V[o]:
                        cross[o] = _scan_down(S, W, V, cmax, o, o - near - 1, ilo, S[o] - max_dist, cross[o], dlong)
                oc = blk_end
                oc_lo = p + 1 + near
                while oc >= oc_lo and S[p] < S[oc] - max_dist:
                    oc -= 1  # even this block's last point is out of their window: nothing here
            cur = b
            blk_end = p
        if V[p]:
            top = _push_left(hs, hw, top, S[p], W[p])
        i = p - near - 1
        if i >= ilo and top > 0 and V[i] and B[i] == b:
            own[i] = _tangent(hs, hw, top, True, S[i], W[i], 1.0)


@njit(cache=True, inline="always", error_model="numpy")
def _cross_query(S, W, V, o, top, hs, hw, cross, lb, lb_on, n, wmax, s_end, dlong):
    """cross[o] = max(cross[o], look-down tangent from o to the stack hull); returns o - 1."""
    if top > 0 and V[o]:
        wo = W[o]
        skip = False
        if lb_on:
            num = wmax - wo
            den = S[o] - s_end if num >= 0.0 else dlong
            skip = den > 0.0 and num <= lb[n - 1 - o] * den
        if not skip:
            t = _tangent(hs, hw, top, False, S[o], wo, -1.0)
            if t > cross[o]:
                cross[o] = t
    return o - 1


@njit(cache=True, error_model="numpy")  # called per line: not inlined (compile time)
def far_line(S, W, V, ilo, ihi, B, nblk, finite_d, max_dist, near, best, hs, hw, cmax, bmax_l):
    """Far-field tangent slope of every point of one line toward increasing index.

    S, W, V : along-line distance [m], curvature-reduced elevation w [m], validity; B, nblk :
    block index of each sample (blocks of length D) and their count. Fills ``best[ilo:ihi+1]``
    with max (w_u - w_i)/(S_u - S_i) over valid u >= i + near + 1 within (S_i, S_i + D]
    (-inf: none). ``hs``, ``hw``, ``cmax``, ``bmax_l``: work arrays.
    """
    n0 = S.shape[0]
    best[ilo:ihi + 1] = -np.inf
    # the highest valid sample of each block (bounds the tangent into the next block)
    if nblk <= bmax_l.shape[0]:
        bmax = bmax_l[:nblk]
    else:
        bmax = np.empty(nblk)
    bmax[:] = -np.inf
    cmax[:] = -np.inf
    if finite_d:
        for i in range(ilo, ihi + 1):
            if V[i]:
                if W[i] > bmax[B[i]]:
                    bmax[B[i]] = W[i]
                if W[i] > cmax[i // CHUNK]:
                    cmax[i // CHUNK] = W[i]
    # ---- far field: samples u >= i + near + 1 only (the near field is marched exactly
    # from each cell centre by combine_near_far), within (S_i, S_i + D]. Blocks of length D
    # keyed on the observer i. Pass A: from u to the end of i's block, hull built
    # backwards (stack, top = leftmost), tangent by galloping search.
    top = 0
    cur_blk = -1
    for i in range(ihi, ilo - 1, -1):
        u = i + near + 1
        if u > ihi:
            continue  # nothing valid ahead yet (the hull is still empty)
        if finite_d:
            blk = B[i]
            if blk != cur_blk:
                top = 0
                cur_blk = blk
            if B[u] != blk:
                continue  # u already in the next block: pass B covers it
        if V[u]:
            top = _push_left(hs, hw, top, S[u], W[u])
        if top > 0 and V[i]:
            best[i] = _tangent(hs, hw, top, True, S[i], W[i], 1.0)
    # ---- pass B: the next block's prefix up to S_i + D, hull built forwards (lazily,
    # only as far as a query needs); where u lies past the next block's start (the
    # last `near` observers of a block) the window is scanned directly. A query is
    # skipped when the next block's highest sample cannot beat the pass-A tangent.
    if finite_d:
        top = 0
        cur_blk = -1
        p = 0
        ps = 0
        wnext = -np.inf
        dlong = max_dist * (1.0 + 1e-9)
        for i in range(ilo, ihi + 1):
            u = i + near + 1
            if u > ihi:
                break
            blk = B[i]
            if blk != cur_blk:
                top = 0
                cur_blk = blk
                lim0 = (blk + 1) * max_dist
                if ps < i:
                    ps = i
                while ps < n0 and S[ps] < lim0:
                    ps += 1
                p = ps
                wnext = bmax[blk + 1]
            if not V[i] or ps > ihi:
                continue
            # upper bound of any tangent into the next block (its points are at least
            # S[ps] - S[i] and at most D away)
            num = wnext - W[i]
            den = S[ps] - S[i] if num >= 0.0 else dlong
            if den > 0.0 and num <= best[i] * den:  # num / den <= best, without the division
                continue
            lim = S[i] + max_dist
            if u > ps:
                # scanned directly, skipping runs of CHUNK samples whose highest sample
                # cannot beat the best tangent so far
                k = u
                t = best[i]
                si = S[i]
                wi = W[i]
                while k <= ihi and S[k] <= lim:
                    kc = k // CHUNK
                    cm = cmax[kc] - wi
                    kend = (kc + 1) * CHUNK
                    dk = S[k] - si
                    if cm <= t * (dk if cm >= 0.0 else dlong):
                        k = kend
                        continue
                    if kend > ihi + 1:
                        kend = ihi + 1
                    while k < kend and S[k] <= lim:
                        if V[k]:
                            dk = S[k] - si
                            if W[k] - wi > t * dk:
                                tk = (W[k] - wi) / dk
                                if tk > t:
                                    t = tk
                        k += 1
                if t > best[i]:
                    best[i] = t
                continue
            while p <= ihi and S[p] <= lim:
                if V[p]:
                    sp_ = S[p]
                    wp_ = W[p]
                    while top >= 2:
                        a = top - 1
                        b = top - 2
                        if (hw[a] - hw[b]) * (sp_ - hs[b]) <= (wp_ - hw[b]) * (hs[a] - hs[b]):
                            top -= 1
                        else:
                            break
                    hs[top] = sp_
                    hw[top] = wp_
                    top += 1
                p += 1
            if top > 0:
                t = _tangent(hs, hw, top, False, S[i], W[i], 1.0)
                if t > best[i]:
                    best[i] = t
