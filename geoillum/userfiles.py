"""Reading the files a user names (a CSV, a config, a DEM), with the file named in every error.

An ``OSError`` or ``UnicodeDecodeError`` from a user's file is a user mistake, not a bug: it
becomes the caller's :mod:`geoillum.errors` class with the path and the fix.  A named pipe
(``<(...)``, ``/dev/stdin`` fed by ``|``) is read as a stream; when nothing has been written
to it after :data:`PIPE_WAIT_S` seconds a warning says that geoillum is waiting on it.
"""
from __future__ import annotations

import os
import select
import stat

from .errors import GeoillumError, InputError, warn

PIPE_WAIT_S = 5.0  #: wait this long for a writer on a named pipe before saying so [s]


def special_kind(path) -> str | None:
    """What ``path`` is when it exists and is neither a regular file nor a folder, else None."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return None


def read_text(path, *, what: str, kind: str = "file", error: type[GeoillumError] = InputError) -> str:
    """The UTF-8 text of a user's file (a BOM is dropped); ``what`` prefixes every message.

    Raises ``error`` naming the path: missing, a folder, unreadable, or not UTF-8 text.
    """
    shown = f"{os.fspath(path)!r}"
    if os.path.isdir(path):
        raise error(f"{what}: {shown} is a folder, not a {kind}; pass the {kind} itself")
    try:
        raw = _read_bytes(path, what=what)
    except FileNotFoundError:
        raise error(f"{what}: {shown}: no such {kind}; check the path") from None
    except OSError as exc:
        raise error(f"{what}: cannot read {shown}: {exc.strerror or exc}; check the path and "
                    "its permissions") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what}: {shown} is not a text {kind} (byte 0x{raw[exc.start]:02x} at offset "
                    f"{exc.start} is not UTF-8); pass a UTF-8 text {kind}") from None


def _read_bytes(path, *, what: str) -> bytes:
    if special_kind(path) != "a named pipe (FIFO)":
        with open(path, "rb") as fh:
            return fh.read()
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # does not block without a writer
    try:
        poller = select.poll()
        poller.register(fd, select.POLLIN)
        if not poller.poll(PIPE_WAIT_S * 1000.0):
            warn(f"{what}: {os.fspath(path)!r} is a named pipe and nothing has been written to it "
                 f"in {PIPE_WAIT_S:g} s; waiting for its writer (Ctrl-C to stop)")
            poller.poll()  # a read now would see end-of-file: no writer has opened it yet
        os.set_blocking(fd, True)
        chunks = []
        while chunk := os.read(fd, 1 << 20):
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)
