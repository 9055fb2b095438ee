"""Surface normals, slope and aspect in each cell's own east-north-up frame.

Gradients are taken on the grid with true ground spacing (:func:`cell_geometry`: geodesic per
row on geographic grids, grid spacing / scale factor on projected grids), then rotated by the
grid convergence from grid axes into true east/north.

Methods (``method=``): ``"horn"`` (Horn 1981, Proc. IEEE 69(1):14-47, doi:10.1109/PROC.1981.11918;
3x3 weights 1-2-1) and ``"zevenbergen_thorne"`` (Zevenbergen & Thorne 1987, Earth Surf. Process.
Landforms 12:47-56, doi:10.1002/esp.3290120107; the 4-neighbour central difference).

Edges and nodata: each row (column) difference is a central difference where both neighbours
are valid, a one-sided difference from the centre where only one is, and is left out where
neither is; the Horn weights are renormalised over the differences available.  A valid cell
therefore always gets a finite normal (a lone cell is flat); a nodata cell stays NaN.  Inside
the grid, away from nodata, this is exactly Horn / Zevenbergen-Thorne.  A cell whose ground
spacing is 0 (a row at +-90 deg) gets the local vertical.

The stencil never reaches beyond one cell, so tiles with a 1-cell NaN-padded halo reproduce the
whole-grid result exactly.  The kernel (numba, parallel over rows in chunks of ``ROW_CHUNK``
taken dynamically) reads float32 DEMs as they are and computes in float64: a branch-free
stencil pass, a fix-up pass for edges/nodata (only the two edge cells of a row whose window
holds no nodata), and a SIMD-friendly pass for the normal, slope and aspect (one division for
1/|n|, tan(slope/2) and the aspect quotient; atan from a polynomial, max error 6.6e-10 rad).
"""
from __future__ import annotations

import numba
import numpy as np
import xarray as xr
from numba import njit, prange

from ..errors import InputError

#: method name -> kernel code (one registry; aliases included)
NORMAL_METHODS = {"horn": 0, "horn1981": 0,
                  "zevenbergen_thorne": 1, "zevenbergenthorne": 1, "zevenbergenthorne1987": 1,
                  "zt": 1}
_RAD2DEG = 180.0 / np.pi
OUTPUT_VARS = ("normal_east", "normal_north", "normal_up", "slope_deg", "aspect_deg")
#: rows per scheduling chunk of the kernel (threads take chunks as they finish: on a shared
#: machine a thread whose core is busy does not hold up the others)
ROW_CHUNK = 16


@njit(cache=True, inline="always", error_model="numpy")
def _diff3(lo, mid, hi, h):
    """Derivative over a +-1 step ``h`` [m]: central, else one-sided from ``mid``, else NaN."""
    if not np.isnan(lo) and not np.isnan(hi):
        return (hi - lo) / (2.0 * h)
    if not np.isnan(mid):
        if not np.isnan(hi):
            return (hi - mid) / h
        if not np.isnan(lo):
            return (mid - lo) / h
    return np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _combine(dm, d0, dp, method):
    """Horn: 1-2-1 weighted mean of the available differences; ZT: the centre one."""
    if method == 1 and not np.isnan(d0):
        return d0
    num = 0.0
    wsum = 0.0
    if not np.isnan(dm):
        num += dm
        wsum += 1.0
    if not np.isnan(dp):
        num += dp
        wsum += 1.0
    if method == 0 and not np.isnan(d0):
        num += 2.0 * d0
        wsum += 2.0
    if wsum == 0.0:
        return 0.0
    return num / wsum


@njit(cache=True, inline="always", error_model="numpy")
def _sp(a, i, j):
    """Spacing at (i, j) from an array of shape (ny, nx) or (ny, 1) (per row)."""
    return a[i, j] if a.shape[1] != 1 else a[i, 0]


@njit(cache=True, inline="always", error_model="numpy")
def _at(z, i, j, ny, nx):
    """z[i, j] as float64, NaN outside the grid."""
    return np.float64(z[i, j]) if 0 <= i < ny and 0 <= j < nx else np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _general(z, dx, dy, i, j, ny, nx, method):
    """Gradients along +column and +row [m/m] where the 3x3 window is cut by edges or nodata."""
    nan = np.nan
    c = _at(z, i, j, ny, nx)
    hx = _sp(dx, i, j)
    hy = _sp(dy, i, j)
    w = _at(z, i, j - 1, ny, nx)
    e = _at(z, i, j + 1, ny, nx)
    n_ = _at(z, i - 1, j, ny, nx)
    s = _at(z, i + 1, j, ny, nx)
    # d/d(+column) from rows i-1, i, i+1 (each row with its own spacing)
    d0 = _diff3(w, c, e, hx)
    dm = nan
    dp = nan
    if i > 0 and _sp(dx, i - 1, j) > 0.0:
        dm = _diff3(_at(z, i - 1, j - 1, ny, nx), n_, _at(z, i - 1, j + 1, ny, nx),
                    _sp(dx, i - 1, j))
    if i < ny - 1 and _sp(dx, i + 1, j) > 0.0:
        dp = _diff3(_at(z, i + 1, j - 1, ny, nx), s, _at(z, i + 1, j + 1, ny, nx),
                    _sp(dx, i + 1, j))
    gc = _combine(dm, d0, dp, method)
    # d/d(+row) from columns j-1, j, j+1
    e0 = _diff3(n_, c, s, hy)
    em = nan
    ep = nan
    if j > 0:
        em = _diff3(_at(z, i - 1, j - 1, ny, nx), w, _at(z, i + 1, j - 1, ny, nx), hy)
    if j < nx - 1:
        ep = _diff3(_at(z, i - 1, j + 1, ny, nx), e, _at(z, i + 1, j + 1, ny, nx), hy)
    gr = _combine(em, e0, ep, method)
    return gc, gr


#: atan(t) ~ t * P(t^2) on [0, 1]: least-squares fit (degree 10 in t^2) on 4001 Chebyshev
#: nodes, max error 3.3e-10 rad (2e-8 deg); written out so that the kernel vectorises (SIMD)
_ATAN_P = (0.9999999998550919, -0.3333332653157893, 0.19999672582053749, -0.1427991223013614,
           0.11058914951536424, -0.08814009216618997, 0.0674864995380616, -0.04479253461719616,
           0.022628736840210377, -0.007360222765785925, 0.0011222893222210576)
#: fast-math flags that keep NaN/inf semantics (nodata must stay NaN)
_FASTMATH = {"nsz", "arcp", "contract", "reassoc"}


@njit(cache=True, inline="always", fastmath=_FASTMATH, error_model="numpy")
def _atan01(t):
    """atan(t) [rad] for t in [0, 1] (branch-free polynomial)."""
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10 = _ATAN_P
    u = t * t
    p = ((((((((((c10 * u + c9) * u + c8) * u + c7) * u + c6) * u + c5) * u + c4) * u + c3) * u
             + c2) * u + c1) * u + c0)
    return t * p


@njit(cache=True, inline="always", fastmath=_FASTMATH, error_model="numpy")
def _atan2_reduced(t, y, x):
    """atan2(y, x) [rad] given ``t = min(|x|, |y|) / max(|x|, |y|)`` (octant selects)."""
    a = _atan01(t)
    a = 0.5 * np.pi - a if abs(y) > abs(x) else a
    a = np.pi - a if x < 0.0 else a
    return -a if y < 0.0 else a


@njit(cache=True, inline="always", error_model="numpy")
def _fixup(z, dx, dy, i, j, ny, nx, method, gcol, grow):
    """Pass 2 for cell (i, j): nodata, degenerate spacing, edge or cut window."""
    if np.isnan(z[i, j]):
        gcol[j] = np.nan
        grow[j] = np.nan
    elif not (_sp(dx, i, j) > 0.0) or not (_sp(dy, i, j) > 0.0):  # pole: local vertical
        gcol[j] = 0.0
        grow[j] = 0.0
    elif (i == 0 or i == ny - 1 or j == 0 or j == nx - 1
          or not (abs(gcol[j]) < np.inf) or not (abs(grow[j]) < np.inf)):
        gcol[j], grow[j] = _general(z, dx, dy, i, j, ny, nx, method)


@njit(parallel=True, cache=True, fastmath=_FASTMATH, error_model="numpy")
def _normals_kernel(z, dx, dy, cosg, sing, rotate, xs, ys, method, ne, nn, nu, slope, aspect):
    ny, nx = z.shape
    nan = np.nan
    per_row = dx.shape[1] == 1 and dy.shape[1] == 1  # spacing per row (geographic grids)
    for i in prange(ny):
        gcol = np.empty(nx)
        grow = np.empty(nx)
        # pass 1: the plain stencil on interior cells (NaN where the window is incomplete);
        # chk sums the gradients and the centre elevations: finite <=> no nodata, no inf
        chk = nan
        if 0 < i < ny - 1:
            chk = 0.0
            if per_row:
                rn = 0.125 / dx[i - 1, 0]
                r0 = 0.25 / dx[i, 0]
                rs = 0.125 / dx[i + 1, 0]
                ry = 0.125 / dy[i, 0]
                if method == 0:  # Horn: each row with its own spacing
                    for j in range(1, nx - 1):
                        za = np.float64(z[i - 1, j - 1])
                        zb = np.float64(z[i - 1, j])
                        zc = np.float64(z[i - 1, j + 1])
                        zd = np.float64(z[i, j - 1])
                        zf = np.float64(z[i, j + 1])
                        zg = np.float64(z[i + 1, j - 1])
                        zh = np.float64(z[i + 1, j])
                        zk = np.float64(z[i + 1, j + 1])
                        gcol[j] = (zc - za) * rn + (zf - zd) * r0 + (zk - zg) * rs
                        grow[j] = ((zg - za) + 2.0 * (zh - zb) + (zk - zc)) * ry
                else:  # Zevenbergen-Thorne
                    for j in range(1, nx - 1):
                        gcol[j] = (np.float64(z[i, j + 1]) - np.float64(z[i, j - 1])) * (2.0 * r0)
                        grow[j] = (np.float64(z[i + 1, j]) - np.float64(z[i - 1, j])) * (4.0 * ry)
                for j in range(1, nx - 1):
                    chk += gcol[j] + grow[j] + z[i, j]
            else:  # spacing per cell (projected grids)
                for j in range(1, nx - 1):
                    za = np.float64(z[i - 1, j - 1])
                    zb = np.float64(z[i - 1, j])
                    zc = np.float64(z[i - 1, j + 1])
                    zd = np.float64(z[i, j - 1])
                    zf = np.float64(z[i, j + 1])
                    zg = np.float64(z[i + 1, j - 1])
                    zh = np.float64(z[i + 1, j])
                    zk = np.float64(z[i + 1, j + 1])
                    hx = _sp(dx, i, j)
                    hy = _sp(dy, i, j)
                    if method == 0:
                        gcol[j] = ((zc - za) / _sp(dx, i - 1, j) + 2.0 * (zf - zd) / hx
                                   + (zk - zg) / _sp(dx, i + 1, j)) * 0.125
                        grow[j] = ((zg - za) + 2.0 * (zh - zb) + (zk - zc)) / (8.0 * hy)
                    else:
                        gcol[j] = (zf - zd) / (2.0 * hx)
                        grow[j] = (zh - zb) / (2.0 * hy)
                chk = nan  # spacing may vary along the row: check every cell
        # pass 2: nodata, degenerate cells, edges and cells beside nodata; a clean row of a
        # per-row grid (finite chk, positive spacing) needs only its two edge cells
        clean = per_row and abs(chk) < np.inf and dx[i, 0] > 0.0 and dy[i, 0] > 0.0
        for k in range(min(nx, 2) if clean else nx):
            j = k * (nx - 1) if clean else k  # clean: j = 0, nx - 1
            _fixup(z, dx, dy, i, j, ny, nx, method, gcol, grow)
        # pass 3: grid axes -> true east/north, normal, slope, aspect (branch-free, SIMD)
        for j in range(nx):
            ge = gcol[j] * xs  # dz/d(grid east) [m/m]
            gn = grow[j] * ys  # dz/d(grid north) [m/m]
            if rotate:
                cg = cosg[i, j]
                sg = sing[i, j]
                t = ge * cg - gn * sg
                gn = ge * sg + gn * cg
                ge = t
            g2 = ge * ge + gn * gn
            s = np.sqrt(1.0 + g2)  # 1 / normal_up
            mx = max(abs(ge), abs(gn))
            mn = min(abs(ge), abs(gn))
            mx = mx if mx > 0.0 else 1.0  # flat: aspect quotient 0
            # one division for three quotients: 1/s, tan(slope/2) = g/(1+s), mn/mx
            r = 1.0 / (s * (1.0 + s) * mx)
            inv = (1.0 + s) * mx * r
            half = np.sqrt(g2) * s * mx * r
            ne[i, j] = -ge * inv
            nn[i, j] = -gn * inv
            nu[i, j] = inv
            sl = 2.0 * _atan01(half) * _RAD2DEG  # slope = atan(|grad z|) by the half angle
            # downslope azimuth atan2(-ge, -gn), clockwise from north
            a = _atan2_reduced(mn * s * (1.0 + s) * r, -ge, -gn) * _RAD2DEG
            a = a + 360.0 if a < 0.0 else a
            a = 0.0 if g2 == 0.0 else a
            bad = np.isnan(g2)  # min/max drop NaN: restore nodata explicitly
            slope[i, j] = nan if bad else sl
            aspect[i, j] = nan if bad else a


def _spacing(h, shape):
    """Spacing as a C-contiguous float64 array of shape (ny, 1) (per row) or (ny, nx)."""
    h = np.asarray(h, dtype=np.float64)
    ny, nx = shape
    if h.ndim == 1 and h.shape[0] == ny:
        h = h.reshape(ny, 1)
    if h.ndim <= 2 and (h.ndim < 2 or h.shape[1] == 1):
        return _rw(np.ascontiguousarray(np.broadcast_to(h.reshape(-1, 1) if h.ndim else h,
                                                        (ny, 1))))
    return _rw(np.ascontiguousarray(np.broadcast_to(h, shape)))


def _rw(a):
    """A writeable array (numba compiles read-only arrays as a separate signature)."""
    return a if a.flags.writeable else a.copy()


def method_code(method: str) -> int:
    key = str(method).strip().lower().replace("-", "_").replace(" ", "_")
    if key not in NORMAL_METHODS:
        raise InputError(f"method must be one of {sorted(NORMAL_METHODS)!r}, got {method!r}")
    return NORMAL_METHODS[key]


def normals_array(z, dx_m, dy_m, convergence_deg=0.0, *, x_sign=1.0, y_sign=-1.0,
                  method="horn", out_dtype=np.float32):
    """Normals, slope and aspect on plain ndarrays (the kernel behind :func:`normals`).

    Parameters
    ----------
    z : ndarray (ny, nx) — elevation [m], NaN for nodata (float32 is read as it is, other
        dtypes as float64; computed in float64)
    dx_m, dy_m : array_like — ground spacing between cell centres along +column / +row [m],
        broadcastable to ``(ny, nx)`` (e.g. shape ``(ny, 1)`` per row)
    convergence_deg : array_like — clockwise angle from grid north to true north [deg]
    x_sign, y_sign : float — +1 where +column points grid east / +row points grid north
        (``sign(a)`` and ``sign(e)`` of the transform; north-up grids have ``y_sign = -1``)
    method : str — a key of :data:`NORMAL_METHODS`

    Returns
    -------
    tuple of 5 ndarrays — normal_east, normal_north, normal_up [1], slope [deg], aspect [deg,
        clockwise from true north, downslope direction; 0 where flat]
    """
    code = method_code(method)
    z = np.asarray(z)
    # float32 DEMs are read as they are (the kernel computes in float64): no float64 copy
    z = _rw(np.ascontiguousarray(z, dtype=z.dtype if z.dtype == np.float32 else np.float64))
    shape = z.shape
    dx, dy = _spacing(dx_m, shape), _spacing(dy_m, shape)
    conv = np.radians(np.asarray(convergence_deg, dtype=np.float64))
    rotate = bool(np.any(conv != 0.0))
    if rotate:
        cosg = _rw(np.ascontiguousarray(np.broadcast_to(np.cos(conv), shape)))
        sing = _rw(np.ascontiguousarray(np.broadcast_to(np.sin(conv), shape)))
    else:
        cosg = sing = np.ones((1, 1))
    outs = tuple(np.empty(shape, dtype=out_dtype) for _ in OUTPUT_VARS)
    with numba.parallel_chunksize(ROW_CHUNK):  # dynamic: a thread on a busy core takes less
        _normals_kernel(z, dx, dy, cosg, sing, rotate, float(x_sign), float(y_sign), code, *outs)
    return outs


def normals(dem: xr.DataArray, *, method: str = "horn", geometry: xr.Dataset | None = None
            ) -> xr.Dataset:
    """Unit surface normals in true east-north-up, slope and aspect of a DEM.

    Parameters
    ----------
    dem : xarray.DataArray — from :func:`geoillum.open_dem` (elevation [m], NaN nodata)
    method : str — ``"horn"`` (default) or ``"zevenbergen_thorne"``
    geometry : xarray.Dataset, optional — from :func:`cell_geometry`; computed when omitted

    Returns
    -------
    xarray.Dataset — float32 ``normal_east``, ``normal_north``, ``normal_up`` [1],
        ``slope_deg`` [deg], ``aspect_deg`` [deg clockwise from true north, downslope
        direction, 0 where flat], with the DEM's coords (incl. ``spatial_ref``) and attrs.
    """
    from .geometry import cell_geometry

    code = method_code(method)
    if not isinstance(dem, xr.DataArray) or dem.dims != ("y", "x"):
        raise InputError(f"dem must be an xarray.DataArray with dims ('y', 'x') from "
                         f"geoillum.open_dem, got {type(dem).__name__} "
                         f"{getattr(dem, 'dims', None)!r}; use DataArray.transpose('y', 'x')")
    geom = cell_geometry(dem) if geometry is None else geometry
    if geom["lat_deg"].shape != dem.shape:
        raise InputError(f"geometry has shape {geom['lat_deg'].shape}, dem has {dem.shape}; "
                         f"compute it with cell_geometry(dem) for this DEM")
    ny = dem.shape[0]

    def _b(name):
        v = np.asarray(geom[name].values, dtype=np.float64)
        return v.reshape(ny, 1) if geom[name].dims == ("y",) else v

    conv = geom["convergence_deg"]
    if geom.attrs.get("geographic"):
        conv_arr = 0.0
    else:
        conv_arr = np.asarray(conv.values, dtype=np.float64)
    a, _, _, _, e, _ = dem.attrs["transform"]
    outs = normals_array(dem.values, _b("dx_m"), _b("dy_m"), conv_arr, x_sign=np.sign(a),
                         y_sign=np.sign(e), method=[k for k, v in NORMAL_METHODS.items()
                                                    if v == code][0])
    units = {"normal_east": "1", "normal_north": "1", "normal_up": "1", "slope_deg": "deg",
             "aspect_deg": "deg"}
    data = {name: xr.DataArray(arr, dims=("y", "x"), attrs={"units": units[name]})
            for name, arr in zip(OUTPUT_VARS, outs)}
    ds = xr.Dataset(data, coords=dem.coords,
                    attrs={**{k: v for k, v in dem.attrs.items() if k != "units"},
                           "normals_method": "horn1981" if code == 0 else "zevenbergenthorne1987",
                           "frame": "true east-north-up of each cell"})
    ds["aspect_deg"].attrs["convention"] = "clockwise from true north, downslope direction"
    return ds
