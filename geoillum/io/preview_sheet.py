"""Pictures to files: atomic PNG/GIF saving, contact sheets and animated GIFs (Pillow).

:func:`contact_sheet` tiles preview PNGs into one picture with captions;
:func:`animated_gif` loops them.  Both are re-exported by :mod:`geoillum.io.preview`.
"""
from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence

from ..errors import InputError, OutputError

__all__ = ["contact_sheet", "animated_gif"]


def png_info(owner=None):
    """PNG text chunks of every geoillum picture: ``geoillum:version`` and the run's ownership
    record (``geoillum:config``, ``geoillum:fingerprint``: :mod:`geoillum.io.safety`)."""
    from PIL.PngImagePlugin import PngInfo

    from .. import __version__

    info = PngInfo()
    info.add_text("Software", f"geoillum {__version__}")
    info.add_text("geoillum:version", __version__)
    for k, v in (owner or {}).items():
        info.add_text(str(k), str(v))
    return info


def atomic_save(path, save) -> pathlib.Path:
    """Create ``path``'s folder if needed, then ``save(tmp)`` through :func:`atomic_path`."""
    from .atomic import atomic_path

    path = pathlib.Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the preview folder {str(path.parent)!r}: "
                          f"{exc.strerror or exc}; choose another output folder") from exc
    with atomic_path(path) as tmp:
        try:
            save(str(tmp))
        except OSError as exc:  # a full disk: ENOSPC
            from .space import write_error

            raise write_error(path, "picture", exc) from exc
    return path


def ttf_font_path() -> str | None:
    """A TrueType font with all ASCII glyphs (VTK's embedded Arial draws "[" as "(" and
    drops "|"): DejaVu Sans, shipped with matplotlib; None (VTK default) if absent."""
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        return None
    f = pathlib.Path(matplotlib.__file__).parent / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(f) if f.is_file() else None



def _load_rgb(pngs):
    from PIL import Image

    if not pngs:
        raise InputError("no pictures given: pass at least one PNG")
    ims = []
    for p in pngs:
        try:
            with Image.open(p) as im:
                ims.append(im.convert("RGB"))
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read picture {str(p)!r}: {exc}") from exc
    return ims


def contact_sheet(pngs: Sequence, path, *, columns: int | None = None,
                  labels: Sequence[str] | None = None, label: Sequence[str] | None = None,
                  scale: float = 1.0, background=(86, 99, 122), owner=None) -> pathlib.Path:
    """Tile pictures into one PNG, row by row.

    Parameters
    ----------
    pngs : sequence of path — pictures, all tiled at the size of the first (resized if not)
    path : path-like — PNG to write (atomically)
    columns : int or None — tiles per row; None = ceil(sqrt(n))
    labels : sequence of str or None — one caption per tile, drawn in its bottom-left corner
        (``label`` is accepted as an alias)
    scale : float — tile scale factor (0.5 = half-size tiles)
    background : RGB — colour of empty tiles

    Returns
    -------
    pathlib.Path — the sheet written; its size is (columns * w, rows * h) for tiles w x h.
    """
    from PIL import Image, ImageDraw

    if labels is None:
        labels = label
    ims = _load_rgb(list(pngs))
    n = len(ims)
    if labels is not None and len(labels) != n:
        raise InputError(f"labels must have one entry per picture ({n}), got {len(labels)}")
    if columns is None:
        columns = int(math.ceil(math.sqrt(n)))
    if int(columns) < 1:
        raise InputError(f"columns must be >= 1, got {columns!r}")
    if not (scale > 0):
        raise InputError(f"scale must be > 0, got {scale!r}")
    columns = min(int(columns), n)
    rows = int(math.ceil(n / columns))
    w = max(1, int(round(ims[0].width * scale)))
    h = max(1, int(round(ims[0].height * scale)))
    sheet = Image.new("RGB", (columns * w, rows * h), tuple(background))
    draw = ImageDraw.Draw(sheet)
    font = None
    if labels is not None:
        from PIL import ImageFont

        size = max(10, int(round(h / 40)))
        try:
            font = ImageFont.truetype(ttf_font_path() or "DejaVuSans.ttf", size)
        except OSError:
            font = ImageFont.load_default()
    for i, im in enumerate(ims):
        if im.size != (w, h):
            im = im.resize((w, h), Image.LANCZOS)
        r, c = divmod(i, columns)
        sheet.paste(im, (c * w, r * h))
        if labels is not None and labels[i]:
            text = str(labels[i])
            box = draw.textbbox((0, 0), text, font=font)
            pad = max(3, (box[3] - box[1]) // 4)
            xy = (c * w + 2 * pad - box[0], (r + 1) * h - 2 * pad - box[3])  # bottom-left
            box = draw.textbbox(xy, text, font=font)
            draw.rectangle((box[0] - pad, box[1] - pad, box[2] + pad, box[3] + pad), fill=(0, 0, 0))
            draw.text(xy, text, fill=(255, 255, 255), font=font)
    return atomic_save(path, lambda tmp: sheet.save(tmp, format="PNG", pnginfo=png_info(owner)))


def animated_gif(pngs: Sequence, path, fps: float = 2.0, *, scale: float = 1.0) -> pathlib.Path:
    """Write the pictures as a looping animated GIF.

    Parameters
    ----------
    pngs : sequence of path — frames, in order (resized to the first frame's size)
    path : path-like — GIF to write (atomically)
    fps : float — frames per second (> 0)
    scale : float — frame scale factor
    """
    from PIL import Image

    from .. import __version__

    if not (fps > 0):
        raise InputError(f"fps must be > 0, got {fps!r}")
    ims = _load_rgb(list(pngs))
    w = max(1, int(round(ims[0].width * scale)))
    h = max(1, int(round(ims[0].height * scale)))
    frames = [(im if im.size == (w, h) else im.resize((w, h), Image.LANCZOS))
              .quantize(colors=256, method=Image.Quantize.MEDIANCUT) for im in ims]
    duration = int(round(1000.0 / fps))
    return atomic_save(path, lambda tmp: frames[0].save(
        tmp, format="GIF", save_all=True, append_images=frames[1:], duration=duration,
        loop=0, disposal=1, comment=f"geoillum {__version__}".encode()))
