"""Where each DEM cell is: latitude/longitude, ground spacing, grid convergence, scale factor.

* Geographic grids: ground spacing per row from GeographicLib geodesics on the CRS's ellipsoid
  (WGS84 for EPSG:4326) - ``dx_m`` (east-west, shrinks with latitude) and ``dy_m``
  (north-south), both shape ``(ny,)``.  Grid axes are east and north: convergence 0, scale 1.
* Projected grids: latitude/longitude through pyproj, and PROJ's ``get_factors`` (meridian
  convergence, meridional/parallel scale) on a coarse lattice, interpolated bilinearly.
  ``dx_m = |a| / k`` and ``dy_m = |e| / k`` per cell, shape ``(ny, nx)``.

``convergence_deg`` is the clockwise angle from grid north to true north (the grid azimuth of
true north; the negative of PROJ's ``meridian_convergence``): a direction with grid azimuth
``b`` has true azimuth ``b - convergence_deg``.

Earth curvature for shadow work: :func:`radii_of_curvature_m`, :func:`radius_of_curvature_m`,
:func:`curvature_drop_m`.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

#: WGS84 semi-major axis [m] and flattening
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
#: cells above which PROJ factors are computed on a coarse lattice and interpolated
FACTORS_FULL_MAX_CELLS = 512 * 512
FACTORS_COARSE_NODES = 256
#: rows on which GeographicLib is evaluated exactly (the rest follow the closed-form shape)
GEODESIC_EXACT_ROWS = 64
#: exact rows tried first; all GEODESIC_EXACT_ROWS are used unless linear interpolation of the
#: geodesic/closed-form ratio between these few is estimated to err by < GEODESIC_INTERP_TOL
#: (relative; GeographicLib's own rounding on cell-sized lines is ~1e-11, the tests ask 1e-9)
GEODESIC_FIRST_ROWS = 5
GEODESIC_INTERP_TOL = 1e-10


def ellipsoid_of(crs) -> tuple[float, float]:
    """(semi-major axis [m], flattening) of a CRS's ellipsoid (WGS84 when it names none)."""
    ell = crs.ellipsoid
    if ell is None:
        return WGS84_A_M, WGS84_F
    inv_f = ell.inverse_flattening
    return float(ell.semi_major_metre), (0.0 if not inv_f else 1.0 / float(inv_f))


def to_lonlat(crs, x, y):
    """Projected ``x, y`` [CRS units] -> ``lon, lat`` [deg] on the CRS's own datum."""
    import pyproj

    tr = pyproj.Transformer.from_crs(crs, crs.geodetic_crs, always_xy=True)
    lon, lat = tr.transform(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    return np.asarray(lon), np.asarray(lat)


def wrap_lon(lon_deg):
    """Longitude wrapped to [-180, 180) [deg]."""
    return (np.asarray(lon_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0


def _geodesic_row_spacing_exact(lat, dlon, half, a_m, f):
    from geographiclib.geodesic import Geodesic

    geod = Geodesic(a_m, f)
    dist = Geodesic.DISTANCE
    dx = np.empty(lat.shape)
    dy = np.empty(lat.shape)
    for k, phi in enumerate(lat):
        phi = min(90.0, max(-90.0, float(phi)))
        dx[k] = 0.0 if abs(phi) == 90.0 else geod.Inverse(phi, 0.0, phi, dlon, dist)["s12"]
        lo, hi = max(-90.0, phi - half), min(90.0, phi + half)
        dy[k] = geod.Inverse(lo, 0.0, hi, 0.0, dist)["s12"] * (2 * half / (hi - lo))
    return dx, dy


def _linear_interp_error(x, *ys):
    """Estimated max error of linear interpolation through ``(x, y)``: h^2 / 8 * max |y''|."""
    h = np.diff(x)
    err = 0.0
    for y in ys:
        slope = np.diff(y) / h
        curv = 2.0 * np.abs(np.diff(slope)) / (h[1:] + h[:-1])  # |y''| from divided differences
        err = max(err, float(curv.max()) * float(h.max()) ** 2 / 8.0)
    return err


def geodesic_row_spacing_m(lat_deg, dlon_deg, dlat_deg, *, a_m=WGS84_A_M, f=WGS84_F,
                           exact_rows=GEODESIC_EXACT_ROWS):
    """Ground spacing of a geographic grid per row, from GeographicLib geodesics.

    GeographicLib's ``Inverse`` is evaluated on up to ``exact_rows`` rows spread over the
    latitude range; between them the spacing follows the closed-form small-arc shape
    (``N cos(lat) dlon``, ``M dlat``) scaled by the geodesic/closed-form ratio, which varies so
    slowly with latitude that interpolating it linearly costs < 1e-10 relative (checked against
    GeographicLib on every row in tests/test_geometry_rules.py).  The ratio
    departs from 1 by about (cell size [rad])^2, so on fine grids a few exact rows
    (``GEODESIC_FIRST_ROWS``) already do: they are kept when the interpolation error, estimated
    from the ratio's second divided differences (h²/8·max|y''|), is below ``GEODESIC_INTERP_TOL``;
    else ``exact_rows`` rows are, under the same test; else (coarse cells, ≳ 0.5°) every row is
    evaluated exactly.

    Parameters
    ----------
    lat_deg : array_like — latitude of each row's cell centres [deg]
    dlon_deg, dlat_deg : float — cell size in longitude and latitude [deg]
    a_m, f : float — ellipsoid semi-major axis [m] and flattening

    Returns
    -------
    dx_m : ndarray — geodesic distance between cell centres one column apart along the row [m]
        (0 on a row at +-90 deg)
    dy_m : ndarray — geodesic distance between ``lat - dlat/2`` and ``lat + dlat/2`` on a
        meridian [m] (the row-to-row step centred on the row; clipped at the poles)
    """
    # (a latitude past a pole is clipped onto it where the rows are evaluated exactly)
    lat = np.asarray(lat_deg, dtype=np.float64).ravel()
    dlon, half = abs(float(dlon_deg)), abs(float(dlat_deg)) / 2
    inner = np.abs(lat) < 90.0 - 2 * half  # rows whose spacing has the small-arc shape
    if lat.size <= exact_rows or inner.sum() < 3:  # (an interpolation needs 3 nodes to check)
        dx, dy = _geodesic_row_spacing_exact(lat, dlon, half, a_m, f)
        return dx.reshape(np.shape(lat_deg)), dy.reshape(np.shape(lat_deg))
    rho, nu = radii_of_curvature_m(lat, a_m=a_m, f=f)
    shape_dx = nu * np.cos(np.radians(lat)) * np.radians(dlon)
    shape_dy = rho * np.radians(2 * half)
    li = np.sort(lat[inner])

    def ratios(n_rows):
        pick = np.unique(np.linspace(0, li.size - 1, n_rows).round().astype(int))
        ex_dx, ex_dy = _geodesic_row_spacing_exact(li[pick], dlon, half, a_m, f)
        r_pick, n_pick = radii_of_curvature_m(li[pick], a_m=a_m, f=f)
        return (li[pick], ex_dx / (n_pick * np.cos(np.radians(li[pick])) * np.radians(dlon)),
                ex_dy / (r_pick * np.radians(2 * half)))

    nodes, ratio_dx, ratio_dy = ratios(min(GEODESIC_FIRST_ROWS, exact_rows))
    if nodes.size < 3 or _linear_interp_error(nodes, ratio_dx, ratio_dy) > GEODESIC_INTERP_TOL:
        nodes, ratio_dx, ratio_dy = ratios(exact_rows)
        if _linear_interp_error(nodes, ratio_dx, ratio_dy) > GEODESIC_INTERP_TOL:
            # coarse cells (the ratio curves by ~cell²): every row exactly, ~20 µs a row
            dx, dy = _geodesic_row_spacing_exact(lat, dlon, half, a_m, f)
            return dx.reshape(np.shape(lat_deg)), dy.reshape(np.shape(lat_deg))
    dx = shape_dx * np.interp(lat, nodes, ratio_dx)
    dy = shape_dy * np.interp(lat, nodes, ratio_dy)
    if (~inner).any():  # rows at or next to a pole: evaluate exactly
        dx[~inner], dy[~inner] = _geodesic_row_spacing_exact(lat[~inner], dlon, half, a_m, f)
    return dx.reshape(np.shape(lat_deg)), dy.reshape(np.shape(lat_deg))


def _bilinear(coarse, rows, cols, ny, nx):
    """Interpolate ``coarse`` sampled at integer ``rows`` x ``cols`` onto the full grid."""
    r, c = np.arange(ny), np.arange(nx)
    ir = np.clip(np.searchsorted(rows, r, side="right") - 1, 0, len(rows) - 2) if len(rows) > 1 \
        else np.zeros(ny, int)
    ic = np.clip(np.searchsorted(cols, c, side="right") - 1, 0, len(cols) - 2) if len(cols) > 1 \
        else np.zeros(nx, int)
    tr = ((r - rows[ir]) / np.maximum(rows[np.minimum(ir + 1, len(rows) - 1)] - rows[ir], 1))
    tc = ((c - cols[ic]) / np.maximum(cols[np.minimum(ic + 1, len(cols) - 1)] - cols[ic], 1))
    ir1, ic1 = np.minimum(ir + 1, len(rows) - 1), np.minimum(ic + 1, len(cols) - 1)
    top = coarse[ir][:, ic] * (1 - tc) + coarse[ir][:, ic1] * tc
    bot = coarse[ir1][:, ic] * (1 - tc) + coarse[ir1][:, ic1] * tc
    return top * (1 - tr[:, None]) + bot * tr[:, None]


def projection_factors(crs, x, y, *, full_max_cells=FACTORS_FULL_MAX_CELLS):
    """Grid convergence and scale factors of a projected grid, per cell.

    Parameters
    ----------
    crs : pyproj.CRS — a projected CRS
    x, y : ndarray — 1-D cell-centre coordinates [CRS units]

    Returns
    -------
    dict of 2-D ndarrays — ``convergence_deg`` (clockwise from grid north to true north),
        ``scale_factor`` (sqrt of meridional x parallel scale), ``meridional_scale``,
        ``parallel_scale``.
    """
    import pyproj

    ny, nx = len(y), len(x)
    if ny * nx <= full_max_cells:
        rows, cols = np.arange(ny), np.arange(nx)
    else:
        rows = np.unique(np.r_[np.linspace(0, ny - 1, min(ny, FACTORS_COARSE_NODES)).round()]
                         .astype(int))
        cols = np.unique(np.r_[np.linspace(0, nx - 1, min(nx, FACTORS_COARSE_NODES)).round()]
                         .astype(int))
    xx, yy = np.meshgrid(x[cols], y[rows])
    lon, lat = to_lonlat(crs, xx, yy)
    fac = pyproj.Proj(crs).get_factors(lon, lat)
    conv = -np.asarray(fac.meridian_convergence, dtype=np.float64)
    h = np.asarray(fac.meridional_scale, dtype=np.float64)
    k = np.asarray(fac.parallel_scale, dtype=np.float64)
    out = {"convergence_deg": conv, "meridional_scale": h, "parallel_scale": k}
    for key, val in out.items():  # a pole or an invalid point: no rotation, unit scale
        out[key] = np.where(np.isfinite(val), val, 0.0 if key == "convergence_deg" else 1.0)
    if len(rows) != ny or len(cols) != nx:
        # unwrap convergence before interpolating (it can jump by 360 near a pole)
        out["convergence_deg"] = np.degrees(np.unwrap(np.unwrap(
            np.radians(out["convergence_deg"]), axis=0), axis=1))
        out = {key: _bilinear(val, rows, cols, ny, nx) for key, val in out.items()}
    out["scale_factor"] = np.sqrt(out["meridional_scale"] * out["parallel_scale"])
    return out


def cell_geometry(dem: xr.DataArray) -> xr.Dataset:
    """Per-cell position and ground spacing of a DEM from :func:`geoillum.open_dem`.

    Returns
    -------
    xarray.Dataset with
        ``lat_deg``, ``lon_deg`` (y, x) float64 — cell-centre latitude, longitude wrapped to
        [-180, 180) [deg]; ``convergence_deg`` (y, x) — clockwise angle from grid north to true
        north [deg]; ``scale_factor`` (y, x) — projection point scale [1];
        ``dx_m``, ``dy_m`` — ground spacing between cell centres along the grid's columns and
        rows [m], dims ``(y,)`` on geographic grids, ``(y, x)`` on projected grids (both
        broadcast against ``(y, x)``).
        Attrs: ``crs_wkt``, ``geographic`` (0/1), ``x_sign``/``y_sign`` (direction of +column /
        +row in grid east / grid north), ``a_m``, ``f`` (ellipsoid).
        On geographic grids the 2-D variables are read-only broadcast views.
    """
    import pyproj

    crs = pyproj.CRS.from_wkt(dem.attrs["crs_wkt"])
    a, _, _, _, e, _ = dem.attrs["transform"]
    x = np.asarray(dem["x"].values, dtype=np.float64)
    y = np.asarray(dem["y"].values, dtype=np.float64)
    ny, nx = len(y), len(x)
    a_m, f = ellipsoid_of(crs)
    coords = {"y": dem["y"], "x": dem["x"]}
    attrs = {"crs_wkt": dem.attrs["crs_wkt"], "geographic": int(crs.is_geographic),
             "x_sign": float(np.sign(a)), "y_sign": float(np.sign(e)),
             "a_m": a_m, "f": f,
             "convergence_convention": "clockwise from grid north to true north "
                                       "(= -PROJ meridian_convergence)"}
    if crs.is_geographic:
        if np.any(np.abs(y) > 90.0 + 1e-9):
            from ..errors import DEMError

            raise DEMError(f"{dem.attrs.get('source')!r}: latitudes beyond +-90 deg "
                           f"({y.min():.4f} .. {y.max():.4f}); check the georeferencing")
        lat_row = np.clip(y, -90.0, 90.0)
        dx, dy = geodesic_row_spacing_m(lat_row, a, e, a_m=a_m, f=f)
        shape = (ny, nx)
        data = {
            "lat_deg": (("y", "x"), np.broadcast_to(lat_row[:, None], shape)),
            "lon_deg": (("y", "x"), np.broadcast_to(wrap_lon(x)[None, :], shape)),
            "convergence_deg": (("y", "x"), np.broadcast_to(np.zeros(1), shape)),
            "scale_factor": (("y", "x"), np.broadcast_to(np.ones(1), shape)),
            "dx_m": (("y",), dx), "dy_m": (("y",), dy),
        }
    else:
        xx, yy = np.meshgrid(x, y)
        lon, lat = to_lonlat(crs, xx, yy)
        fac = projection_factors(crs, x, y)
        k = fac["scale_factor"]
        unit = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
        data = {
            "lat_deg": (("y", "x"), lat), "lon_deg": (("y", "x"), wrap_lon(lon)),
            "convergence_deg": (("y", "x"), fac["convergence_deg"]),
            "scale_factor": (("y", "x"), k),
            "dx_m": (("y", "x"), abs(a) * unit / k), "dy_m": (("y", "x"), abs(e) * unit / k),
        }
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    ds["dx_m"].attrs["units"] = ds["dy_m"].attrs["units"] = "m"
    return ds


def radii_of_curvature_m(lat_deg, *, a_m=WGS84_A_M, f=WGS84_F):
    """Meridional and prime-vertical radii of curvature of the ellipsoid.

    Parameters
    ----------
    lat_deg : array_like — geodetic latitude [deg]

    Returns
    -------
    (rho_m, nu_m) : ndarrays — meridional radius M and prime-vertical radius N [m]
    """
    e2 = f * (2 - f)
    s2 = np.sin(np.radians(np.asarray(lat_deg, dtype=np.float64))) ** 2
    w = np.sqrt(1 - e2 * s2)
    return a_m * (1 - e2) / w**3, a_m / w


def radius_of_curvature_m(lat_deg, azimuth_deg=None, *, a_m=WGS84_A_M, f=WGS84_F):
    """Radius of curvature of the WGS84 ellipsoid at a latitude.

    Parameters
    ----------
    lat_deg : array_like — geodetic latitude [deg]
    azimuth_deg : array_like, optional — direction of the section, clockwise from north [deg]
        (Euler's formula 1/R = cos^2(az)/M + sin^2(az)/N); omitted: the Gaussian mean sqrt(M N)

    Returns
    -------
    ndarray — radius of curvature [m]
    """
    rho, nu = radii_of_curvature_m(lat_deg, a_m=a_m, f=f)
    if azimuth_deg is None:
        return np.sqrt(rho * nu)
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    return 1.0 / (np.cos(az) ** 2 / rho + np.sin(az) ** 2 / nu)


def curvature_drop_m(distance_m, *, lat_deg=0.0, azimuth_deg=None, refraction_coefficient=0.0,
                     radius_m=None):
    """How far the ground falls below a horizontal tangent line over a distance.

    ``drop = sqrt(R_eff^2 + d^2) - R_eff`` with ``R_eff = R / (1 - k)`` (``k`` the refraction
    coefficient, about 0.13 for visible light near the ground; 0 for geometry only);
    ``drop ~ d^2 / (2 R_eff)``.

    Parameters
    ----------
    distance_m : array_like — horizontal distance along the tangent [m]
    lat_deg : array_like — latitude where the radius is taken [deg]
    azimuth_deg : array_like, optional — direction of the line [deg]; see
        :func:`radius_of_curvature_m`
    refraction_coefficient : float — terrestrial refraction coefficient k [1]
    radius_m : array_like, optional — use this radius instead of the WGS84 one [m]

    Returns
    -------
    ndarray — drop [m]
    """
    r = radius_of_curvature_m(lat_deg, azimuth_deg) if radius_m is None else np.asarray(radius_m)
    r_eff = r / (1.0 - refraction_coefficient)
    d = np.asarray(distance_m, dtype=np.float64)
    return np.hypot(r_eff, d) - r_eff
