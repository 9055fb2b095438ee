"""Offscreen 3-D previews of illuminated terrain (pyvista), contact sheets and animated GIFs.

A preview is a picture for a person, not a data product: the terrain drawn in 3-D with a
vertical exaggeration, coloured by ``log10`` of the illuminance, with a labelled colour bar,
arrows from the terrain centre toward the Sun and the Moon, and a title (time, source
altitudes).  Everything renders offscreen (``pyvista.Plotter(off_screen=True)``); no display
is needed.

Display choices (documented, not physics):

* Geographic grids (lon/lat in degrees) are converted to local metres with an equirectangular
  approximation, ``east = (lon - lon0) cos(lat0) 111 320 m``, ``north = (lat - lat0) 110 540 m``,
  so that the vertical exaggeration is a true ratio.  Projected grids are used as they are
  (assumed metres), centred on the grid centre.
* Grids larger than ``max_cells`` are decimated by a common integer stride in x and y.
* Nodata: a cell whose elevation is NaN at any corner is *hidden* (a hole in the surface);
  a cell with a valid elevation but a NaN illuminance is drawn *grey*.
* Illuminance is clipped below at ``lux_floor`` (default 1e-4 lux, darker than a moonless
  overcast night) before ``log10``, so 0 lux (cast shadow, night) takes the darkest colour.
* A source arrow (gold Sun, light blue Moon, labelled with the altitude) starts above the
  terrain centre and is drawn only when the source is given and above the horizon (ENU
  up > 0).  A source given but below the horizon gets no arrow; instead a line of dark grey
  text in the upper-left corner, under the title, says so with its altitude
  (``Moon below the horizon (altitude -12.3°)``).  The arrow shows the true direction (the
  unit vector, not stretched by the vertical exaggeration).
* One colour range serves all frames of :func:`preview_stack` (whole decades of lux), so
  frames compare; :func:`render_preview` alone uses its frame's range unless given ``clim``.
* The camera looks from the south-south-west (azimuth 200°), 40° above the horizon; text
  uses DejaVu Sans (shipped with matplotlib): VTK's built-in font draws "[" as "(".  VTK
  drops "|" in any font, so a "|" in a title is shown as a middle dot.

This module holds :func:`render_preview` and its helpers; contact sheets and GIFs live in
:mod:`geoillum.io.preview_sheet`, previews of a finished stack in
:mod:`geoillum.io.preview_stack` (which imports this module).

pyvista (and VTK) are imported lazily, so importing this module (and the CLI) stays light.
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from ..errors import InputError
from .preview_sheet import atomic_save, ttf_font_path, animated_gif, contact_sheet, png_info

__all__ = ["render_preview", "enu_from_altaz", "stride_for", "log_lux", "auto_clim", "contact_sheet",
           "animated_gif"]

#: metres per degree of latitude / of longitude at the equator (display approximation)
M_PER_DEG_LAT = 110_540.0
M_PER_DEG_LON = 111_320.0
#: default illuminance floor before log10 [lux]
LUX_FLOOR = 1e-4
#: colour bar title
COLORBAR_TITLE = "log10 illuminance [lux]"
#: one colour scale for every frame of a run: 0.1 mlx (a moonless overcast night) to 100 klx
#: (the Sun high in a clear sky) [log10 lux]; a darker scene can never look brighter
RUN_CLIM = (-4.0, 5.0)
#: reference levels marked on the colour bar [lux] (USNO Circular 171; the AMS Glossary)
REFERENCE_LEVELS_LUX = {"sunlight": 1.0e5, "civil twilight": 3.4, "full Moon": 0.25, "quarter Moon": 0.01,
                        "starlight": 7.0e-4}
#: colours of the source arrows
SUN_COLOR = "#ffc21a"   # gold
MOON_COLOR = "#a8d8ff"  # light blue
BELOW_COLOR = "#3a4150"  # the "below the horizon" note
TEXT_COLOR = "#101318"  # title and colour bar, on the light upper background
NAN_COLOR = "#808080"
BACKGROUND = ("#56637a", "#a3adbf")  # bottom, top (gradient): mid-tones, so both black
# (shadow, night) and pale yellow (sunlit) terrain stand out
CMAP = "inferno"
#: camera azimuth (from north, clockwise) and elevation above the horizon [deg]
CAMERA_AZIMUTH_DEG = 200.0
CAMERA_ELEVATION_DEG = 40.0
CAMERA_ZOOM = 1.25


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _save_png(img: np.ndarray, path, owner=None) -> pathlib.Path:
    from PIL import Image

    im = Image.fromarray(np.ascontiguousarray(img))
    return atomic_save(path, lambda tmp: im.save(tmp, format="PNG", optimize=False, pnginfo=png_info(owner)))


def enu_from_altaz(altitude_deg, azimuth_deg) -> tuple[float, float, float] | None:
    """ENU unit vector of a source from its altitude and azimuth.

    Parameters
    ----------
    altitude_deg : float — altitude above the horizon [deg]
    azimuth_deg : float — azimuth, clockwise from north [deg]

    Returns
    -------
    (east, north, up) : tuple of float, or None when either angle is NaN/None.
    """
    if altitude_deg is None or azimuth_deg is None:
        return None
    alt, az = float(altitude_deg), float(azimuth_deg)
    if not (math.isfinite(alt) and math.isfinite(az)):
        return None
    a, z = math.radians(alt), math.radians(az)
    return (math.cos(a) * math.sin(z), math.cos(a) * math.cos(z), math.sin(a))


def stride_for(ny: int, nx: int, max_cells: int) -> int:
    """Smallest integer stride s with ceil(ny/s) * ceil(nx/s) <= max_cells."""
    if max_cells < 4:
        raise InputError(f"max_cells must be at least 4, got {max_cells!r}")
    s = max(1, int(math.floor(math.sqrt(ny * nx / max_cells))))
    while math.ceil(ny / s) * math.ceil(nx / s) > max_cells:
        s += 1
    return s


def log_lux(lux, *, lux_floor: float = LUX_FLOOR) -> np.ndarray:
    """``log10(max(lux, lux_floor))`` as float64, NaN kept NaN.

    Parameters
    ----------
    lux : array_like — illuminance [lux]
    lux_floor : float — floor [lux], > 0
    """
    lux = np.asarray(lux, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.log10(np.where(np.isnan(lux), np.nan, np.maximum(lux, lux_floor)))


def auto_clim(log_values, *, pad: float = 0.5, decades: bool = True) -> tuple[float, float]:
    """Colour range (lo, hi) of finite log10 lux values.

    Parameters
    ----------
    log_values : array_like — log10 illuminance [log10 lux]; NaN ignored
    pad : float — half-width used when all values are equal [log10 lux]
    decades : bool — widen the range outward to whole decades (integer bounds), so the
        colour bar ticks fall on 10^n lux
    """
    v = np.asarray(log_values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return (math.log10(LUX_FLOOR), 0.0)
    lo, hi = float(v.min()), float(v.max())
    if hi - lo < 1e-6:
        lo, hi = lo - pad, hi + pad
    if decades:
        lo, hi = float(math.floor(lo + 1e-9)), float(math.ceil(hi - 1e-9))
        if hi <= lo:
            hi = lo + 1.0
    return (lo, hi)


def _source_name_alt(enu) -> float:
    e, n, u = (float(c) for c in enu)
    norm = math.sqrt(e * e + n * n + u * u)
    if not math.isfinite(norm) or norm == 0.0:
        raise InputError(f"a source ENU vector must be finite and non-zero, got {tuple(enu)!r}")
    return math.degrees(math.asin(max(-1.0, min(1.0, u / norm))))


# --------------------------------------------------------------------------------------------
# one preview
# --------------------------------------------------------------------------------------------
def render_preview(elevation_m: np.ndarray, lux: np.ndarray, *, x: np.ndarray, y: np.ndarray,
                   crs_is_geographic: bool, lat0_deg: float, sun_enu=None, moon_enu=None,
                   title: str, path, vertical_exaggeration: float = 2.0,
                   window_size=(1280, 960), max_cells: int = 400_000,
                   clim: tuple[float, float] | None = None,
                   lux_floor: float = LUX_FLOOR, owner=None) -> pathlib.Path:
    """Render one offscreen 3-D preview of illuminated terrain to a PNG.

    Parameters
    ----------
    elevation_m : ndarray (ny, nx) — elevation [m], NaN = nodata (cell hidden)
    lux : ndarray (ny, nx) — illuminance [lux]; 0 allowed (floored), NaN drawn grey
    x : ndarray (nx,) — cell-centre x coordinates in the CRS [deg or m]
    y : ndarray (ny,) — cell-centre y coordinates in the CRS [deg or m]
    crs_is_geographic : bool — True when x/y are longitude/latitude [deg]
    lat0_deg : float — reference latitude for the degree -> metre conversion [deg]
    sun_enu, moon_enu : (east, north, up) or None — unit vector toward the source; None = not
        drawn; up <= 0 = below the horizon (no arrow, a grey note instead)
    title : str — title text (time, source altitudes...)
    path : path-like — PNG to write (atomically)
    vertical_exaggeration : float — vertical scale factor (> 0)
    window_size : (width, height) — picture size [px]
    max_cells : int — decimate (common stride) larger grids to at most this many points
    clim : (lo, hi) or None — colour range in log10 lux; None = this frame's range.  Pass
        one range for all frames of a run so their colours compare.
    lux_floor : float — illuminance floor before log10 [lux]
    owner : mapping, optional — the run's ownership record, stored as PNG text chunks

    Returns
    -------
    pathlib.Path — the PNG written.
    """
    elev, lux, x, y = _checked_inputs(elevation_m, lux, x, y, vertical_exaggeration, lux_floor)
    width, height = (int(v) for v in window_size)
    if width < 64 or height < 64:
        raise InputError(f"window_size must be at least (64, 64) pixels, got {window_size!r}")
    valid = np.isfinite(elev)
    # -- decimate
    s = stride_for(*elev.shape, max_cells)
    if s > 1:
        elev, lux, x, y, valid = elev[::s, ::s], lux[::s, ::s], x[::s], y[::s], valid[::s, ::s]
    east, north = _local_metres(x, y, crs_is_geographic, lat0_deg)
    zmin = float(np.nanmin(elev))
    zdisp = np.where(valid, elev - zmin, 0.0) * float(vertical_exaggeration)
    scal = log_lux(lux, lux_floor=lux_floor)
    lo, hi = auto_clim(scal) if clim is None else (float(clim[0]), float(clim[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise InputError(f"clim must be two finite numbers lo < hi (log10 lux), got {clim!r}")

    import pyvista as pv

    grid = _surface_mesh(east, north, zdisp, scal, valid)
    extent = float(max(np.ptp(east), np.ptp(north), 1.0))
    zmax = float(zdisp[valid].max())
    font = ttf_font_path()
    f = min(width / 1280.0, height / 960.0) ** 0.6  # text scales (gently) with the picture

    def fs(points: float) -> int:
        return max(6, int(round(points * f)))

    title = str(title).replace("|", "\u00b7")  # VTK's text renderer drops "|" in any font
    # shrink a long title to fit the width (DejaVu Sans: about 1.3 px per point per glyph)
    title_fs = max(6, min(fs(14), int(0.96 * width / (1.3 * max(len(title), 1)))))
    p = pv.Plotter(off_screen=True, window_size=(width, height))
    try:
        p.set_background(BACKGROUND[0], top=BACKGROUND[1])
        p.add_mesh(grid, scalars="log_lux", cmap=CMAP, clim=(lo, hi), nan_color=NAN_COLOR,
                   smooth_shading=True, ambient=0.35, diffuse=0.75, specular=0.0,
                   show_scalar_bar=False, annotations=_reference_marks(lo, hi))
        _colour_bar(p, lo, hi, width, height, fs, font)
        notes = _draw_sources(p, (("Sun", sun_enu, SUN_COLOR), ("Moon", moon_enu, MOON_COLOR)),
                              np.array([0.0, 0.0, zmax + 0.02 * extent]), extent, fs, font)
        _north_and_scale(p, east, north, zmax, fs, font)
        if notes:  # upper left, under the title
            p.add_text("\n".join(notes), font_size=fs(11), color=BELOW_COLOR, font_file=font,
                       position=(int(12 * f), int(height - (56 + 22 * len(notes)) * f)))
        p.add_text(title, position="upper_edge", font_size=title_fs, color=TEXT_COLOR, font_file=font)
        scale_note = f"1:{s} decimated, " if s > 1 else ""
        p.add_text(f"{scale_note}vertical x{vertical_exaggeration:g}", position="lower_right",
                   font_size=fs(9), color="#e8ecf2", font_file=font)
        _place_camera(p, extent, zmax)
        img = p.screenshot(return_img=True, transparent_background=False)
    finally:
        p.close()
    return _save_png(img, path, owner)


def _reference_marks(lo, hi) -> dict:
    """The colour bar's reference levels inside [lo, hi] (log10 lux): {value: label}."""
    return {math.log10(v): f"{name} {_lux_text(v)}" for name, v in REFERENCE_LEVELS_LUX.items()
            if lo <= math.log10(v) <= hi}


def _lux_text(v: float) -> str:
    """1e5 -> '100 klx', 3.4 -> '3.4 lx', 7e-4 -> '0.7 mlx'."""
    for scale, unit in ((1e3, "klx"), (1.0, "lx"), (1e-3, "mlx")):
        if v >= scale:
            return f"{v / scale:g} {unit}"
    return f"{v * 1e6:g} µlx"


def _checked_inputs(elevation_m, lux, x, y, vertical_exaggeration, lux_floor):
    """The arrays of :func:`render_preview` as float64, or an InputError naming the argument."""
    elev = np.asarray(elevation_m, dtype=np.float64)
    lux = np.asarray(lux, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if elev.ndim != 2 or elev.shape[0] < 2 or elev.shape[1] < 2:
        raise InputError(f"elevation_m must be a 2-D (ny, nx) array with ny, nx >= 2, "
                         f"got shape {elev.shape!r}")
    if lux.shape != elev.shape:
        raise InputError(f"lux must have the shape of elevation_m {elev.shape!r}, "
                         f"got {lux.shape!r}")
    ny, nx = elev.shape
    if x.shape != (nx,) or y.shape != (ny,):
        raise InputError(f"x must have {nx} and y {ny} values (elevation_m is {elev.shape!r}), "
                         f"got x {x.shape!r}, y {y.shape!r}")
    if not (np.isfinite(vertical_exaggeration) and vertical_exaggeration > 0):
        raise InputError(f"vertical_exaggeration must be > 0, got {vertical_exaggeration!r}")
    if not (lux_floor > 0):
        raise InputError(f"lux_floor must be > 0 lux, got {lux_floor!r}")
    if not np.isfinite(elev).any():
        raise InputError("elevation_m is all nodata (NaN); nothing to preview")
    return elev, lux, x, y


def _local_metres(x, y, crs_is_geographic, lat0_deg):
    """Cell-centre east/north offsets from the grid's centre [m]."""
    if crs_is_geographic:
        lon0 = 0.5 * (x.min() + x.max())
        latc = 0.5 * (y.min() + y.max())
        east = (x - lon0) * math.cos(math.radians(float(lat0_deg))) * M_PER_DEG_LON
        north = (y - latc) * M_PER_DEG_LAT
    else:
        east = x - 0.5 * (x.min() + x.max())
        north = y - 0.5 * (y.min() + y.max())
    return east, north


def _surface_mesh(east, north, zdisp, scal, valid):
    """The terrain surface with ``log_lux`` per point; cells with a nodata corner dropped."""
    import pyvista as pv

    ee, nn = np.meshgrid(east, north)  # (ny, nx), indexing xy
    grid = pv.StructuredGrid(ee, nn, zdisp)
    # the grid's points follow Fortran order of the (ny, nx) arrays
    grid.point_data["log_lux"] = scal.ravel(order="F")
    grid.point_data["valid"] = valid.ravel(order="F").astype(np.float64)
    if not valid.all():
        # drop the cells with a nodata corner (ghost-cell hiding is lost by smooth shading)
        cvalid = np.asarray(grid.point_data_to_cell_data().cell_data["valid"])
        grid.cell_data["keep"] = (cvalid > 0.999).astype(np.uint8)
        grid = grid.extract_cells(np.flatnonzero(grid.cell_data["keep"]))
    try:
        return grid.extract_surface(pass_pointid=False, pass_cellid=False, algorithm="geometry")
    except TypeError:  # pyvista < 0.47 has no `algorithm`
        return grid.extract_surface(pass_pointid=False, pass_cellid=False)


def _colour_bar(p, lo, hi, width, height, fs, font):
    """The one colour scale, log10 lux; its title drawn as separate text in a font that has "["."""
    span = hi - lo
    if abs(span - round(span)) < 1e-9 and abs(lo - round(lo)) < 1e-9 and 1 <= span <= 10:
        n_labels, fmt = int(round(span)) + 1, "%.0f"  # one tick per decade
    else:
        n_labels, fmt = 6, "%.1f"
    p.add_scalar_bar(title="", vertical=True, n_labels=n_labels, fmt=fmt,
                     position_x=0.885, position_y=0.16, width=0.05, height=0.62,
                     label_font_size=max(8, fs(16)), color=TEXT_COLOR, bold=False)
    cb = p.add_text(COLORBAR_TITLE, position=(width - 14, int(0.80 * height)),
                    font_size=fs(11), color=TEXT_COLOR, font_file=font)
    cb.GetTextProperty().SetJustificationToRight()


def _draw_sources(p, sources, start, extent, fs, font) -> list:
    """An arrow toward each source above the horizon; a note for each below it (returned)."""
    import pyvista as pv

    notes = []
    for name, enu, color in sources:
        if enu is None:
            continue
        alt = _source_name_alt(enu)
        if alt <= 0.0:
            notes.append(f"{name} below the horizon (altitude {alt:+.1f}°)")
            continue
        d = np.asarray(enu, dtype=np.float64)
        d = d / np.linalg.norm(d)
        length = 0.32 * extent
        arrow = pv.Arrow(start=start, direction=d, scale=length, tip_length=0.18,
                         tip_radius=0.05, shaft_radius=0.018, tip_resolution=24,
                         shaft_resolution=24)
        p.add_mesh(arrow, color=color, ambient=0.45, diffuse=0.6, specular=0.2)
        tip = start + d * length * 1.04
        p.add_point_labels(tip[None, :], [f"{name}  {alt:.1f}°"], font_size=fs(20),
                           font_file=font,
                           text_color=color, shape_color="#1d2330", shape_opacity=0.6,
                           show_points=False, always_visible=True, bold=True)
    return notes


def _north_and_scale(p, east, north, zmax, fs, font):
    """A north arrow (grid north) at the far-left corner and a scale bar along the near edge, on
    the terrain's top level, with their labels."""
    import pyvista as pv

    w, h = float(np.ptp(east)), float(np.ptp(north))
    x0, y0, z = float(east.min()), float(north.min()), zmax * 1.02
    length = 0.15 * h
    arrow = pv.Arrow(start=(x0 + 0.05 * w, y0 + 0.75 * h, z), direction=(0.0, 1.0, 0.0), scale=length,
                     tip_length=0.3, tip_radius=0.08, shaft_radius=0.025)
    p.add_mesh(arrow, color="white")
    p.add_point_labels(np.array([[x0 + 0.05 * w, y0 + 0.75 * h + 1.1 * length, z]]), ["N"], font_size=fs(16),
                       font_file=font, text_color="white", shape_opacity=0.0, show_points=False,
                       always_visible=True, bold=True)
    bar = 10 ** math.floor(math.log10(max(0.25 * w, 1.0)))  # a round length, about a quarter of the width [m]
    bar *= 5 if 5 * bar <= 0.4 * w else 2 if 2 * bar <= 0.4 * w else 1
    start = np.array([x0 + 0.05 * w, y0 - 0.04 * h, z])
    p.add_mesh(pv.Line(start, start + np.array([bar, 0.0, 0.0])), color="white", line_width=5)
    label = f"{bar / 1000:g} km" if bar >= 1000 else f"{bar:g} m"
    p.add_point_labels(np.array([start + np.array([0.5 * bar, -0.05 * h, 0.0])]), [label], font_size=fs(14),
                       font_file=font, text_color="white", shape_opacity=0.0, show_points=False,
                       always_visible=True)


def _place_camera(p, extent, zmax):
    """From the south-south-west, looking down ~40°; the picture centre shifted left so that the
    colour bar does not cover the terrain."""
    focal = np.array([0.0, 0.0, 0.5 * zmax])
    az, el = math.radians(CAMERA_AZIMUTH_DEG), math.radians(CAMERA_ELEVATION_DEG)
    pos = focal + 2.0 * extent * np.array([math.cos(el) * math.sin(az),
                                           math.cos(el) * math.cos(az), math.sin(el)])
    # view-up: the zenith, or (looking almost straight down) away from the camera
    up = (0.0, 0.0, 1.0) if el < math.radians(80.0) else (-math.sin(az), -math.cos(az), 0.0)
    p.camera_position = [tuple(pos), tuple(focal), up]
    p.reset_camera()
    p.camera.zoom(CAMERA_ZOOM)
    p.camera.SetWindowCenter(0.12, -0.15)
    p.reset_camera_clipping_range()
