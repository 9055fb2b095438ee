"""Previews of a finished stack: :func:`preview_stack` and its time selection.

:func:`select_times` matches requested ISO 8601 times to the stack's timesteps;
:func:`preview_stack` renders one :func:`~geoillum.io.preview.render_preview` picture per
selected time with one shared colour range, then a contact sheet (and a GIF).  Re-exported
by :mod:`geoillum.io.preview`.
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from ..errors import InputError
from .preview import auto_clim, enu_from_altaz, log_lux, render_preview, stride_for
from .preview_sheet import animated_gif, contact_sheet

__all__ = ["preview_stack", "select_times", "parse_time_utc"]


def parse_time_utc(text) -> np.datetime64:
    """Parse an ISO 8601 time (UTC when no offset is given) to ``datetime64[ns]``.

    Raises
    ------
    InputError — the text is not an ISO 8601 time (:func:`geoillum.astro.timescale.parse_instant`).
    """
    import datetime as dt

    if isinstance(text, np.datetime64):
        return text.astype("datetime64[ns]")
    if isinstance(text, dt.datetime):
        t = text
    else:  # the one time parser, so `preview --time` words a bad time as `point --time` does
        from ..astro.timescale import jd_to_datetime64, parse_instant

        return jd_to_datetime64(parse_instant(str(text), what="--time")).astype("datetime64[ns]")
    if t.tzinfo is not None:
        t = t.astimezone(dt.timezone.utc).replace(tzinfo=None)
    return np.datetime64(t, "ns")


def _fmt_time(t) -> str:
    return np.datetime_as_string(np.datetime64(t, "s"), unit="s") + "Z"


def select_times(stack_times, times) -> list[int]:
    """Indices of the stack times nearest to each requested time (duplicates dropped).

    A request matches the nearest stack time when it lies within half the smallest spacing
    of the stack times (1 hour for a one-time stack); otherwise it is unknown.

    Raises
    ------
    InputError — a requested time matches no stack time (the message lists the available).
    """
    st = np.asarray(stack_times).astype("datetime64[ns]")
    if times is None:
        return list(range(st.size))
    if isinstance(times, (str, np.datetime64)):
        times = [times]
    stn = st.astype(np.int64)
    if st.size > 1:
        gaps = np.diff(np.sort(stn))
        gaps = gaps[gaps > 0]
        tol = int(gaps.min()) // 2 if gaps.size else 3_600_000_000_000
    else:
        tol = 3_600_000_000_000
    out = []
    for t in times:
        tn = parse_time_utc(t).astype(np.int64)
        i = int(np.argmin(np.abs(stn - tn)))
        if abs(int(stn[i]) - int(tn)) > tol:
            names = [_fmt_time(v) for v in st]
            if len(names) > 24:  # a long run: its first and last times
                names = names[:12] + [f"... ({len(names) - 24} more) ..."] + names[-12:]
            avail = ", ".join(names)
            raise InputError(f"time {str(t)!r} is not in the stack; available times: {avail}")
        if i not in out:
            out.append(i)
    return out


def _crs_info(ds) -> tuple[bool, float]:
    """(is_geographic, lat0_deg) of a stack, from its ``spatial_ref`` coordinate."""
    y = np.asarray(ds["y"].values, dtype=np.float64)
    x = np.asarray(ds["x"].values, dtype=np.float64)
    wkt = None
    if "spatial_ref" in ds.coords:
        wkt = ds["spatial_ref"].attrs.get("crs_wkt") or ds["spatial_ref"].attrs.get("spatial_ref")
    wkt = wkt or ds.attrs.get("crs_wkt")
    if wkt:
        from pyproj import CRS, Transformer

        crs = CRS.from_wkt(wkt)
        if crs.is_geographic:
            return True, float(0.5 * (y.min() + y.max()))
        try:
            tr = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
            _, lat = tr.transform(0.5 * (x.min() + x.max()), 0.5 * (y.min() + y.max()))
            return False, float(lat)
        except Exception:  # noqa: BLE001 - display only
            return False, 0.0
    # no CRS recorded: treat as degrees when the coordinates look like degrees
    geo = bool(np.all(np.abs(x) <= 360.0) and np.all(np.abs(y) <= 90.0)
               and np.ptp(x) < 20.0 and np.ptp(y) < 20.0)
    return geo, float(0.5 * (y.min() + y.max())) if geo else 0.0


def _coord_at(ds, name, i):
    if name not in ds.coords and name not in ds.variables:
        return None
    v = ds[name]
    if "time" in v.dims:
        v = v.isel(time=i)
    val = float(np.asarray(v.values, dtype=np.float64))
    return val if math.isfinite(val) else None


def preview_stack(stack, out_dir=None, *, times=None, vertical_exaggeration: float = 2.0,
                  lux_var: str = "total.lux", window_size=(1280, 960),
                  max_cells: int = 400_000, gif: bool = False,
                  sheet_scale: float = 0.5) -> list[pathlib.Path]:
    """Render one preview PNG per selected time of a finished stack, plus a contact sheet.

    Parameters
    ----------
    stack : path-like or xarray.Dataset — a stack (file, folder or glob, read with
        ``geoillum.open_stack``) or the
        Dataset itself: dims (time, y, x), variables ``total.lux`` (time, y, x) and
        ``elevation`` (y, x), per-time coords ``sun_altitude_deg``, ``sun_azimuth_deg``,
        ``moon_altitude_deg``, ``moon_azimuth_deg``, scalar coord ``spatial_ref`` (crs_wkt)
    out_dir : path-like or None — folder for the pictures; None = ``<stem>_previews/`` beside
        the stack (required when ``stack`` is a Dataset)
    times : sequence of str/datetime64 or None — ISO 8601 UTC times, each matched to the
        nearest stack time (see :func:`select_times`); None = all times
    vertical_exaggeration : float — vertical scale factor
    lux_var : str — illuminance variable to colour by
    gif : bool — also write ``<stem>_animation.gif`` (when more than one time)
    sheet_scale : float — tile scale of the contact sheet

    Returns
    -------
    list of pathlib.Path — the per-time PNGs in order, then (when more than one time was
    rendered) the contact sheet ``<stem>_contact_sheet.png``, then the GIF if asked for.
    One colour range (log10 lux) is shared by all frames so they compare.
    """
    ds, stem, out_dir = _open_for_previews(stack, out_dir)
    _check_preview_variables(ds, lux_var)
    st = np.asarray(ds["time"].values)
    idx = select_times(st, times)
    geo, lat0 = _crs_info(ds)
    elev = np.asarray(ds["elevation"].transpose("y", "x").values, dtype=np.float64)
    x = np.asarray(ds["x"].values, dtype=np.float64)
    y = np.asarray(ds["y"].values, dtype=np.float64)

    def frame(i, step=1):
        sl = slice(None, None, step)
        return np.asarray(ds[lux_var].isel(time=i, y=sl, x=sl).transpose("y", "x").values,
                          dtype=np.float64)

    lo, hi = _shared_clim(frame, idx, elev, stride_for(*elev.shape, max_cells))
    _check_picture_paths(out_dir, stem, [_fmt_time(st[i]) for i in idx], gif, stack=stack)
    pngs, labels = [], []
    for i in idx:
        sun_alt, sun_az = _coord_at(ds, "sun_altitude_deg", i), _coord_at(ds, "sun_azimuth_deg", i)
        moon_alt = _coord_at(ds, "moon_altitude_deg", i)
        moon_az = _coord_at(ds, "moon_azimuth_deg", i)
        tstr = _fmt_time(st[i])
        parts = [f"{stem}   {tstr[:-4].replace('T', ' ')} UTC"]
        if sun_alt is not None:
            parts.append(f"Sun alt {sun_alt:+.1f}°")
        if moon_alt is not None:
            parts.append(f"Moon alt {moon_alt:+.1f}°")
        pngs.append(render_preview(
            elev, frame(i), x=x, y=y, crs_is_geographic=geo, lat0_deg=lat0,
            sun_enu=enu_from_altaz(sun_alt, sun_az), moon_enu=enu_from_altaz(moon_alt, moon_az),
            title="  \u00b7  ".join(parts), path=out_dir / _png_name(stem, tstr),
            vertical_exaggeration=vertical_exaggeration, window_size=window_size, max_cells=max_cells,
            clim=(lo, hi)))
        labels.append(tstr)
    out = list(pngs)
    if len(pngs) > 1:
        out.append(contact_sheet(pngs, out_dir / f"{stem}_contact_sheet.png", labels=labels,
                                 scale=sheet_scale))
        if gif:
            out.append(animated_gif(pngs, out_dir / f"{stem}_animation.gif", fps=2,
                                    scale=sheet_scale))
    return out


def _open_for_previews(stack, out_dir):
    """(Dataset, stem, picture folder) of a stack path or Dataset."""
    import xarray as xr

    if isinstance(stack, xr.Dataset):
        if out_dir is None:
            raise InputError("out_dir is required when preview_stack is given a Dataset")
        return stack, str(stack.attrs.get("name") or "stack"), pathlib.Path(out_dir)
    from .. import open_stack  # (the public API: what a user, or a test, may replace)

    spath = pathlib.Path(stack)
    ds = open_stack(spath)  # a file, a folder or a glob; raises InputError when missing
    stem = spath.name[: -len(spath.suffix)] if spath.suffix else spath.name
    base = spath.parent
    if any(c in spath.name for c in "*?["):  # a glob of per-timestep files
        stem = spath.parent.name or "stack"
        base = spath.parent.parent
    return ds, stem, pathlib.Path(out_dir if out_dir is not None else base / f"{stem}_previews")


def _check_preview_variables(ds, lux_var):
    if lux_var not in ds.variables:
        have = sorted(str(v) for v in ds.data_vars)
        raise InputError(f"stack has no {lux_var!r} variable to preview; it has: {have}")
    if "elevation" not in ds.variables:
        raise InputError("stack has no 'elevation' variable; previews need the terrain "
                         "(rerun with the elevation channel written)")
    if "time" not in ds[lux_var].dims:
        raise InputError(f"{lux_var!r} has no 'time' dimension (dims {ds[lux_var].dims!r})")


def _shared_clim(frame, idx, elev, s):
    """One colour range for all frames, on the decimated grid that is drawn (one frame in
    memory at a time) [log10 lux]."""
    ok = np.isfinite(elev[::s, ::s])
    lo, hi = np.inf, -np.inf
    for i in idx:
        v = log_lux(frame(i, s)[ok])
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    return auto_clim(np.array([lo, hi]) if np.isfinite([lo, hi]).all() else np.array([]))


def _png_name(stem: str, tstr: str) -> str:
    return f"{stem}_{tstr.replace('-', '').replace(':', '')}.png"


def _check_picture_paths(out_dir, stem, tstrs, gif, *, stack) -> None:
    """The file-safety rule for ``geoillum preview``: refuse to replace a file that is not a
    geoillum picture (or is the stack itself), before anything is rendered."""
    from .safety import Target, check_foreign

    names = [(_png_name(stem, t), "png") for t in tstrs]
    if len(tstrs) > 1:
        names.append((f"{stem}_contact_sheet.png", "png"))
        if gif:
            names.append((f"{stem}_animation.gif", "gif"))
    targets = [Target("--out", out_dir, "folder")] + [Target("--out", out_dir / n, k) for n, k in names]
    inputs = [] if not isinstance(stack, (str, pathlib.Path)) else [("the stack", pathlib.Path(stack))]
    check_foreign(targets, inputs)
