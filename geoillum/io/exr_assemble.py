"""Writing EXR files through OpenImageIO safely (the writer checked before a rename, a full
disk reported) and assembling single-part files into one multi-part EXR
(:func:`assemble_multipart`: the compressed chunks copied as they are, or re-encoded)."""
from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError, OutputError
from .atomic import atomic_path
from .exr_header import HeaderAttr, assemble_raw, incomplete, patch_doubles, read_header_attrs, set_attributes
from .part_names import PART_ATTR
from .space import write_error

COMPRESSIONS = ("none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab")
NO_WRITE_TIME = ""  #: the DateTime attribute written: none, so that the same run writes the same bytes


def check_choice(name, value, choices):
    if value not in choices:
        raise InputError(f"{name} must be one of {list(choices)!r}, got {value!r}")


def finish_exr(out, tmp, final, needed_bytes) -> None:
    """Close OpenImageIO's writer and make sure the whole file reached the disk.

    OpenImageIO reports a failed write by returning False (no exception, no errno), and a
    failed last flush not at all: on a full disk ``close()`` can return True with the file
    cut short.  So the file is checked (every chunk inside it) before it may be renamed.
    """
    ok = out.close()
    why = None if ok else (out.geterror() or "OpenImageIO could not finish the file")
    if why is None:
        try:
            why = incomplete(tmp)
        except InputError as exc:
            why = str(exc)
    if why is not None:
        raise write_error(final, "EXR", f"the file was not written completely ({why})", needed_bytes=needed_bytes)


def exr_output(tmp, final):
    """An OpenImageIO EXR writer for the temp file ``tmp`` of ``final``."""
    import OpenImageIO as oiio

    out = oiio.ImageOutput.create(str(tmp))
    if out is None:
        raise OutputError(f"OpenImageIO cannot create an EXR writer for {str(final)!r}: {oiio.geterror()}")
    return out


def _attrs_for_rewrite(header: Mapping[str, HeaderAttr]) -> dict[str, object]:
    """The caller-visible attributes of a part header (what assembly must carry over)."""
    skip = {
        "channels", "compression", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
        "screenWindowCenter", "screenWindowWidth", "name", "type", "chunkCount", "tiles", "version",
    }
    out = {}
    for k, a in header.items():
        if k in skip or k.startswith("oiio:"):
            continue
        if a.type == "float":
            out[k] = np.float32(a.value)
        elif a.type in ("string", "int", "double", "m33d"):
            out[k] = a.value
    return out


_COMPRESSION_CODES = {0: "none", 1: "rle", 2: "zips", 3: "zip", 4: "piz", 5: "pxr24", 6: "b44", 7: "b44a", 8: "dwaa", 9: "dwab"}


class _NotRaw(Exception):
    """A part is not a single-part scanline EXR: assemble by re-encoding instead."""


def assemble_multipart(path, part_files: Sequence, *, compression: str | None = None) -> pathlib.Path:
    """Assemble single-part EXR files into one multi-part EXR, one part in memory at a time.

    Part order, names, channels, pixel types and header attributes (double and m33d
    included) are those of ``part_files``; ``compression`` (default: each part's own).
    Atomic: temp file + rename.  When every part keeps its own compression, the compressed
    chunks are copied as they are (:func:`geoillum.io.exr_header.assemble_raw`: no decode, no
    re-encode); otherwise each part is decoded and re-encoded through OpenImageIO.
    """
    part_files = [pathlib.Path(p) for p in part_files]
    if not part_files:
        raise InputError("assemble_multipart needs at least one part file")
    if compression is None and _assemble_raw(path, part_files):
        return pathlib.Path(path)
    specs, patches = zip(*(_part_spec(pf, compression) for pf in part_files))
    return _assemble_reencoded(pathlib.Path(path), part_files, list(specs), list(patches))


def _assemble_raw(path, part_files) -> bool:
    """Copy the parts' compressed chunks into ``path`` as they are; False when a part is not a
    single-part scanline EXR (then nothing is written)."""
    heads = [read_header_attrs(pf)[0] for pf in part_files]
    names = [h[PART_ATTR].value if PART_ATTR in h else h.get("name", HeaderAttr("", pf.stem, 0, 0)).value
             for h, pf in zip(heads, part_files)]
    if len(set(names)) != len(names):
        raise InputError(f"part names must be unique in a multi-part EXR, got {names!r}")
    try:
        with atomic_path(path) as tmp:
            try:
                if not assemble_raw(tmp, part_files, names):
                    raise _NotRaw  # atomic_path removes the temp file
            except OSError as exc:  # a full disk: ENOSPC from write() or close()
                raise write_error(path, "EXR", exc) from exc
        return True
    except _NotRaw:
        return False


def _part_spec(pf, compression):
    """The OpenImageIO spec of one part of the assembled file, and its header patch."""
    import OpenImageIO as oiio

    (header, *_rest) = read_header_attrs(pf)
    inp = oiio.ImageInput.open(str(pf))
    if inp is None:
        raise InputError(f"cannot read EXR part file {str(pf)!r}: {oiio.geterror()}")
    try:
        src = inp.spec()
    finally:
        inp.close()
    spec = oiio.ImageSpec(src.width, src.height, src.nchannels, src.format)
    spec.channelnames = src.channelnames
    if len(set(str(t) for t in src.channelformats)) > 1:
        spec.channelformats = src.channelformats
    comp = compression or _COMPRESSION_CODES.get(header["compression"].value, "zip")
    check_choice("compression", comp, COMPRESSIONS)
    spec.attribute("compression", comp)
    name = header[PART_ATTR].value if PART_ATTR in header else header.get("name", HeaderAttr("", pf.stem, 0, 0)).value
    spec.attribute("oiio:subimagename", name)
    spec.attribute("DateTime", NO_WRITE_TIME)
    return spec, set_attributes(spec, _attrs_for_rewrite(header))


def _assemble_reencoded(final, part_files, specs, patches):
    """Write the parts into ``final`` through OpenImageIO (decoded and re-encoded where needed)."""
    import OpenImageIO as oiio

    names = [s.getattribute("oiio:subimagename") for s in specs]
    if len(set(names)) != len(names):
        raise InputError(f"part names must be unique in a multi-part EXR, got {names!r}")
    needed = sum(pf.stat().st_size for pf in part_files)
    with atomic_path(final) as tmp:
        out = exr_output(tmp, final)
        try:
            if not out.open(str(tmp), specs):
                raise write_error(final, "EXR", out.geterror(), needed_bytes=needed)
            for i, (pf, spec) in enumerate(zip(part_files, specs)):
                if i and not out.open(str(tmp), spec, "AppendSubimage"):
                    raise write_error(final, "EXR", f"cannot append part {names[i]!r}: {out.geterror()}",
                                      needed_bytes=needed)
                inp = oiio.ImageInput.open(str(pf))
                try:
                    # copy_image moves the compressed chunks as they are when the part's
                    # layout and compression match (no decode/encode); otherwise it decodes
                    # and re-encodes this one part.
                    if not out.copy_image(inp):
                        raise write_error(final, "EXR", f"cannot copy part {str(pf)!r}: {out.geterror()}",
                                          needed_bytes=needed)
                finally:
                    inp.close()
        except BaseException:
            out.close()
            raise
        finish_exr(out, tmp, final, needed)
        patch_doubles(tmp, patches)
    return final
