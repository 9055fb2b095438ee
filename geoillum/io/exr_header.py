"""The OpenEXR header, read and patched without OpenImageIO.

:func:`read_exr_headers` parses every part header of an EXR file and decodes its
attributes (``m33d`` as a 3x3 float64 array, ``double`` as float, ``chlist`` as
``[(name, pixel type)]``).  The write side of the *m33d route* (see :mod:`geoillum.io.exr`)
lives here too: :func:`set_attributes` puts attributes on an OpenImageIO spec, writing each
double-precision one as a placeholder string of the same encoded size, and
:func:`patch_doubles` overwrites those placeholders in place with the double attributes.
"""
from __future__ import annotations

import dataclasses
import json
import mmap
import os
import pathlib
import struct
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError, OutputError

__all__ = ["read_exr_headers"]

_MAGIC = b"\x76\x2f\x31\x01"
_MULTIPART_FLAG = 0x1000
_PLACEHOLDER = b"geoillum-double-placeholder-"


@dataclasses.dataclass
class HeaderAttr:
    type: str
    value: object
    type_offset: int  # file offset of the type name
    size: int  # value size [bytes]


def _decode(typ: str, raw: bytes):
    if typ == "string":
        return raw.decode("utf-8", "replace")
    if typ == "int":
        return struct.unpack("<i", raw)[0]
    if typ == "float":
        return struct.unpack("<f", raw)[0]
    if typ == "double":
        return struct.unpack("<d", raw)[0]
    if typ in ("m33d", "m33f", "m44d", "m44f"):
        n = int(typ[1])
        return np.frombuffer(raw, dtype="<f8" if typ.endswith("d") else "<f4").reshape(n, n).copy()
    if typ in ("v2i", "v2f", "v2d", "v3i", "v3f", "v3d"):
        code = {"i": "i", "f": "f", "d": "d"}[typ[-1]]
        return struct.unpack("<" + code * int(typ[1]), raw)
    if typ in ("box2i", "box2f"):
        return struct.unpack("<4" + typ[-1], raw)
    if typ in ("compression", "lineOrder", "envmap", "deepImageState"):
        return raw[0]
    if typ == "chlist":
        chans, pos = [], 0
        while pos < len(raw) and raw[pos] != 0:
            end = raw.index(b"\0", pos)
            name = raw[pos:end].decode("utf-8", "replace")
            ptype = struct.unpack_from("<i", raw, end + 1)[0]
            chans.append((name, {0: "uint", 1: "half", 2: "float"}.get(ptype, str(ptype))))
            pos = end + 1 + 16
        return chans
    if typ == "stringvector":
        out, pos = [], 0
        while pos + 4 <= len(raw):
            n = struct.unpack_from("<i", raw, pos)[0]
            out.append(raw[pos + 4 : pos + 4 + n].decode("utf-8", "replace"))
            pos += 4 + n
        return out
    return bytes(raw)


def _parse_headers(buf, path) -> tuple[list[dict[str, HeaderAttr]], int]:
    """Parse every part header of an EXR in ``buf``; return (headers, flags)."""
    return _parse_headers_end(buf, path)[:2]


def _parse_headers_end(buf, path) -> tuple[list[dict[str, HeaderAttr]], int, int]:
    """(headers, flags, offset of the first offset table) of the EXR in ``buf``."""
    if len(buf) < 8 or bytes(buf[:4]) != _MAGIC:
        raise InputError(f"{str(path)!r} is not an OpenEXR file (bad magic number): re-run the step that wrote it")
    flags = struct.unpack_from("<I", buf, 4)[0] & ~0xFF
    pos, headers = 8, []

    def cstr(p):
        end = buf.find(b"\0", p, min(len(buf), p + 256))
        if end < 0:
            raise InputError(f"{str(path)!r} is a truncated or corrupt OpenEXR file (bad header at byte {p})")
        return bytes(buf[p:end]).decode("latin-1"), end + 1

    while True:
        header: dict[str, HeaderAttr] = {}
        while True:
            name, pos = cstr(pos)
            if not name:
                break
            type_offset = pos
            typ, pos = cstr(pos)
            if pos + 4 > len(buf):
                raise InputError(f"{str(path)!r} is a truncated OpenEXR file (header cut at byte {pos})")
            size = struct.unpack_from("<i", buf, pos)[0]
            pos += 4
            if size < 0 or pos + size > len(buf):
                raise InputError(f"{str(path)!r} is a truncated or corrupt OpenEXR file (attribute {name!r})")
            header[name] = HeaderAttr(typ, _decode(typ, bytes(buf[pos : pos + size])), type_offset, size)
            pos += size
        headers.append(header)
        if not flags & _MULTIPART_FLAG:
            break
        if pos >= len(buf):
            raise InputError(f"{str(path)!r} is a truncated OpenEXR file (multi-part header list)")
        if buf[pos] == 0:  # empty header: end of the header list
            pos += 1
            break
    if not headers or "channels" not in headers[0]:
        raise InputError(f"{str(path)!r} is a corrupt OpenEXR file (no channel list)")
    return headers, flags, pos


def _map_file(path):
    path = pathlib.Path(path)
    if not path.is_file():
        raise InputError(f"EXR file {str(path)!r} does not exist: check the path or re-run the stack")
    fh = open(path, "rb")
    try:
        if os.fstat(fh.fileno()).st_size == 0:
            raise InputError(f"EXR file {str(path)!r} is empty: re-run the step that wrote it")
        return fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except BaseException:
        fh.close()
        raise


def read_exr_headers(path) -> list[dict[str, object]]:
    """Every part header of an EXR file as ``{attribute name: value}`` dicts.

    Values are decoded (``m33d`` as a 3x3 float64 array, ``double`` as float, ``chlist``
    as ``[(name, pixel type)]``).  Raises :class:`InputError` for a missing or corrupt file.
    """
    fh, mm = _map_file(path)
    try:
        headers, _ = _parse_headers(mm, path)
    finally:
        mm.close()
        fh.close()
    return [{k: a.value for k, a in h.items()} for h in headers]


def incomplete(path) -> str | None:
    """Why the scanline EXR at ``path`` is incomplete, or None when every pixel chunk is there.

    Cheap (the headers, the offset tables and 4-12 bytes per chunk; no pixel is decoded): a
    file cut short (a copy that stopped, a write whose last flush failed) has an offset
    table or a chunk that ends beyond the end of the file.  A tiled or deep file is not
    checked (geoillum writes neither).  A missing or unparsable file is an ``InputError``.
    """
    fh, mm = _map_file(path)
    try:
        headers, flags, pos = _parse_headers_end(mm, path)
        if flags & (_TILED_FLAG | _NON_IMAGE_FLAG):
            return None
        multi = bool(flags & _MULTIPART_FLAG)
        for i, h in enumerate(headers):
            if multi:
                if "chunkCount" not in h:
                    return f"part {i} has no chunkCount"
                n = int(h["chunkCount"].value)
            else:
                if "dataWindow" not in h or "compression" not in h or h["compression"].value not in _LINES_PER_CHUNK:
                    return None
                _, ymin, _, ymax = h["dataWindow"].value
                n = -(-(ymax - ymin + 1) // _LINES_PER_CHUNK[h["compression"].value])
            if pos + 8 * n > len(mm):
                return f"the offset table of part {i} ends at byte {pos + 8 * n}, beyond the file's {len(mm)}"
            head = 12 if multi else 8  # [part number,] y, data size
            for off in struct.unpack_from(f"<{n}Q", mm, pos):
                if off < pos or off + head > len(mm):
                    return f"a pixel chunk of part {i} starts at byte {off}, outside the file's {len(mm)}"
                size = struct.unpack_from("<i", mm, off + head - 4)[0]
                if size < 0 or off + head + size > len(mm):
                    return f"a pixel chunk of part {i} ends at byte {off + head + size}, beyond the file's {len(mm)}"
            pos += 8 * n
        return None
    finally:
        mm.close()
        fh.close()


def read_header_attrs(path) -> list[dict[str, HeaderAttr]]:
    fh, mm = _map_file(path)
    try:
        return _parse_headers(mm, path)[0]
    finally:
        mm.close()
        fh.close()


# ----------------------------------------------------------------------------- attributes
def _placeholder(n: int) -> str:
    return (_PLACEHOLDER * (n // len(_PLACEHOLDER) + 1))[:n].decode("ascii")


_DOUBLE_TYPES = {"double": 8, "m33d": 72}


def _placeholder_len(typ: str) -> int:
    # string attr: "string\0" + int32 + n   ==   typ\0 + int32 + value size
    return len(typ) + 1 + _DOUBLE_TYPES[typ] - len("string") - 1


def set_attributes(spec, attributes: Mapping[str, object]) -> dict[str, tuple[str, bytes]]:
    """Put ``attributes`` on an OIIO spec; return the double attributes left to patch."""
    import OpenImageIO as oiio

    patches: dict[str, tuple[str, bytes]] = {}
    for name, value in attributes.items():
        if value is None:
            continue
        if isinstance(value, np.ndarray) and value.shape == (3, 3) and value.dtype == np.float64:
            typ, raw = "m33d", np.ascontiguousarray(value, dtype="<f8").tobytes()
        elif isinstance(value, (bool, np.bool_)):
            spec.attribute(name, int(value))
            continue
        elif isinstance(value, (int, np.integer)):
            if -(2**31) <= int(value) < 2**31:
                spec.attribute(name, int(value))
                continue
            typ, raw = "double", struct.pack("<d", float(value))
        elif isinstance(value, np.float32):
            spec.attribute(name, oiio.TypeDesc("float"), float(value))
            continue
        elif isinstance(value, (float, np.floating)):
            typ, raw = "double", struct.pack("<d", float(value))
        elif isinstance(value, str):
            spec.attribute(name, value)
            continue
        elif isinstance(value, (list, tuple, dict)):
            spec.attribute(name, json.dumps(value))
            continue
        else:
            raise InputError(
                f"EXR attribute {name!r} has unsupported type {type(value).__name__}: "
                "use str, int, float, a list/dict (stored as JSON) or a 3x3 float64 array"
            )
        spec.attribute(name, _placeholder(_placeholder_len(typ)))
        patches[name] = (typ, raw)
    return patches


def patch_doubles(path, patches: Sequence[Mapping[str, tuple[str, bytes]]]) -> None:
    """Overwrite, in place, each placeholder string with its double attribute."""
    with open(path, "r+b") as fh:
        mm = mmap.mmap(fh.fileno(), 0)
        try:
            headers, _ = _parse_headers(mm, path)
            if len(headers) != len(patches):
                raise OutputError(f"{str(path)!r}: expected {len(patches)} parts, OpenImageIO wrote {len(headers)}")
            for header, todo in zip(headers, patches):
                for name, (typ, raw) in todo.items():
                    attr = header.get(name)
                    want = _placeholder(_placeholder_len(typ))
                    if attr is None or attr.type != "string" or attr.value != want:
                        raise OutputError(
                            f"{str(path)!r}: OpenImageIO did not write the placeholder for {name!r}; "
                            "cannot store the double attribute"
                        )
                    new = typ.encode("ascii") + b"\0" + struct.pack("<i", len(raw)) + raw
                    old_len = len("string") + 1 + 4 + attr.size
                    if len(new) != old_len:  # cannot happen with _placeholder_len; never shift bytes
                        raise OutputError(f"{str(path)!r}: placeholder size mismatch for {name!r}")
                    mm[attr.type_offset : attr.type_offset + old_len] = new
            mm.flush()
        finally:
            mm.close()


# ----------------------------------------------------------------------------- raw assembly
#: scanlines per chunk by compression code (none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa, dwab)
_LINES_PER_CHUNK = {0: 1, 1: 1, 2: 1, 3: 16, 4: 32, 5: 16, 6: 32, 7: 32, 8: 32, 9: 256}
_TILED_FLAG, _LONG_NAMES_FLAG, _NON_IMAGE_FLAG = 0x200, 0x400, 0x800


def _raw_attr(name: str, typ: str, raw: bytes) -> bytes:
    return name.encode("latin-1") + b"\0" + typ.encode("latin-1") + b"\0" + struct.pack("<i", len(raw)) + raw


def _scan_single_part(buf):
    """``(attrs, chunks)`` of a single-part scanline EXR: raw ``(name, type, bytes)`` attributes and
    ``(offset, length)`` of every chunk in offset-table order; None for any other kind of file."""
    if len(buf) < 8 or bytes(buf[:4]) != _MAGIC:
        return None
    version = struct.unpack_from("<I", buf, 4)[0]
    if version & 0xFF != 2 or version & (_TILED_FLAG | _NON_IMAGE_FLAG | _MULTIPART_FLAG):
        return None
    pos, attrs = 8, []
    while True:
        end = buf.find(b"\0", pos, pos + 256)
        if end < 0:
            return None
        name = bytes(buf[pos:end]).decode("latin-1")
        pos = end + 1
        if not name:
            break
        end = buf.find(b"\0", pos, pos + 256)
        if end < 0 or end + 5 > len(buf):
            return None
        typ = bytes(buf[pos:end]).decode("latin-1")
        size = struct.unpack_from("<i", buf, end + 1)[0]
        pos = end + 5
        if size < 0 or pos + size > len(buf):
            return None
        attrs.append((name, typ, bytes(buf[pos:pos + size])))
        pos += size
    got = {n: (t, r) for n, t, r in attrs}
    if "compression" not in got or "dataWindow" not in got or got["compression"][1][0] not in _LINES_PER_CHUNK:
        return None
    _, ymin, _, ymax = struct.unpack("<4i", got["dataWindow"][1])
    lines = _LINES_PER_CHUNK[got["compression"][1][0]]
    n = -(-(ymax - ymin + 1) // lines)
    if pos + 8 * n > len(buf):
        return None
    chunks = []
    for off in struct.unpack_from(f"<{n}Q", buf, pos):
        if off + 8 > len(buf):
            return None
        size = struct.unpack_from("<i", buf, off + 4)[0]
        if size < 0 or off + 8 + size > len(buf):
            return None
        chunks.append((off, 8 + size))
    return attrs, chunks


def assemble_raw(out_path, part_files: Sequence, names: Sequence[str]) -> bool:
    """Write single-part scanline EXRs as one multi-part EXR, copying their compressed chunks.

    Nothing is decoded: every attribute (the m33d and double ones included) and every pixel
    chunk is copied byte for byte; each part gets the ``name`` ``names[i]``, ``type:
    scanlineimage`` and ``chunkCount`` a multi-part file needs, and each chunk its part
    number (OpenEXR file layout, version 2 with the multi-part bit).  Returns False, writing
    nothing, when a file is not a single-part scanline EXR (the caller then re-encodes).
    """
    maps, scans = [], []
    try:
        for pf in part_files:
            fh = open(pf, "rb")
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
            fh.close()
            maps.append(mm)
            scan = _scan_single_part(mm)
            if scan is None:
                return False
            scans.append(scan)
        headers, long_names = [], False
        for (attrs, chunks), name in zip(scans, names):
            own = [(n, t, r) for n, t, r in attrs if n not in ("name", "type", "chunkCount")]
            own += [("name", "string", name.encode("utf-8")), ("type", "string", b"scanlineimage"),
                    ("chunkCount", "int", struct.pack("<i", len(chunks)))]
            own.sort(key=lambda a: a[0])
            long_names |= any(len(n) > 31 or len(t) > 31 for n, t, _ in own)
            headers.append(b"".join(_raw_attr(*a) for a in own) + b"\0")
        head = _MAGIC + struct.pack("<I", 2 | _MULTIPART_FLAG | (_LONG_NAMES_FLAG if long_names else 0))
        head += b"".join(headers) + b"\0"
        pos = len(head) + sum(8 * len(c) for _, c in scans)
        tables = []
        for _, chunks in scans:
            offs = []
            for _, length in chunks:
                offs.append(pos)
                pos += 4 + length
            tables.append(struct.pack(f"<{len(offs)}Q", *offs))
        with open(out_path, "wb") as f:
            f.write(head)
            for t in tables:
                f.write(t)
            for i, (mm, (_, chunks)) in enumerate(zip(maps, scans)):
                part = struct.pack("<i", i)
                for off, length in chunks:
                    f.write(part)
                    f.write(mm[off:off + length])
        return True
    finally:
        for mm in maps:
            mm.close()
