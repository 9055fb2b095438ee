"""Atomic outputs: write to a hidden temp path in the same folder, rename into place.

Every geoillum writer goes through :func:`atomic_path`, so a crash, a full disk or a
Ctrl-C never leaves a half-written file under the final name, and an existing file is
only replaced once its successor is complete.  The temp path keeps the final extension,
so format-sniffing writers (OpenImageIO, rasterio, xarray) pick the right format.
"""
from __future__ import annotations

import contextlib
import os
import pathlib
import re
import shutil
import uuid
from collections.abc import Iterator

from ..errors import OutputError

__all__ = ["atomic_path", "check_writable_folder", "temp_name", "remove_temps"]


def temp_name(final_path: pathlib.Path) -> pathlib.Path:
    """Return a hidden, unique temp path next to ``final_path`` with the same suffix(es).

    ``alps.exr`` -> ``.alps.tmp-1a2b3c4d.exr``; ``alps.zarr`` -> ``.alps.tmp-1a2b3c4d.zarr``.
    """
    final_path = pathlib.Path(final_path)
    suffix = "".join(final_path.suffixes[-1:])
    stem = final_path.name[: len(final_path.name) - len(suffix)] if suffix else final_path.name
    return final_path.with_name(f".{stem}.tmp-{uuid.uuid4().hex[:8]}{suffix}")


#: names of the temp files geoillum writers use: :func:`temp_name` (and its ``.old`` aside),
#: and the run-cache files of a distributed run (``.terrain_r0000c0000.npz.1234.tmp``)
_TEMP_RE = re.compile(r"^\..+\.tmp-[0-9a-f]{8}(\.[^.]+)?(\.old)?$|^\..+\.tmp$")


def remove_temps(folder) -> list[pathlib.Path]:
    """Remove the temp files and folders that killed writers left anywhere under ``folder``.

    Only for folders no live process writes in any more (a distributed run calls it once its
    own local cluster is closed: a worker killed by a signal runs no cleanup).  Returns what
    was removed.
    """
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        return []
    found = [p for p in folder.rglob(".*") if _TEMP_RE.match(p.name)]
    found = [p for p in found if not any(q in p.parents for q in found)]  # a temp folder's content goes with it
    for p in found:
        remove_path(p)
    return found


def check_writable_folder(folder: pathlib.Path) -> None:
    """Raise :class:`OutputError` unless ``folder`` exists, is a folder and is writable."""
    folder = pathlib.Path(folder)
    if not folder.exists():
        raise OutputError(
            f"output folder {str(folder)!r} does not exist: create it first "
            f"(mkdir -p {str(folder)!r}) or choose another output path"
        )
    if not folder.is_dir():
        raise OutputError(f"output folder {str(folder)!r} is not a folder: choose another output path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(
            f"output folder {str(folder)!r} is not writable: fix its permissions "
            f"(chmod u+w {str(folder)!r}) or choose another output folder"
        )


def remove_path(path: pathlib.Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def replace_path(tmp: pathlib.Path, final: pathlib.Path) -> None:
    """Move ``tmp`` onto ``final``; a folder (Zarr store) replaces an old folder too."""
    if tmp.is_dir() and final.exists():
        # rename(2) cannot replace a non-empty folder: move the old one aside first.
        old = temp_name(final)
        old = old.with_name(old.name + ".old")
        os.replace(final, old)
        try:
            os.replace(tmp, final)
        except BaseException:
            os.replace(old, final)
            raise
        remove_path(old)
    else:
        os.replace(tmp, final)


@contextlib.contextmanager
def atomic_path(final_path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Yield a temp path next to ``final_path``; rename it into place on success.

    On any exception (``KeyboardInterrupt`` included) the temp file or folder is removed
    and ``final_path`` is left as it was.  A writer that produced nothing leaves nothing.

    Parameters
    ----------
    final_path : path-like
        Where the output must end up.  Its folder must exist and be writable.

    Raises
    ------
    OutputError
        The folder is missing or not writable, or the rename failed.
    """
    final = pathlib.Path(final_path)
    folder = final.parent if str(final.parent) else pathlib.Path(".")
    check_writable_folder(folder)
    tmp = temp_name(final)
    try:
        yield tmp
        if not tmp.exists():
            raise OutputError(f"writer produced no output for {str(final)!r} (temp {str(tmp)!r} missing)")
        try:
            replace_path(tmp, final)
        except OSError as exc:
            raise OutputError(f"cannot move {str(tmp)!r} into place as {str(final)!r}: {exc}") from exc
    except BaseException:
        remove_path(tmp)
        raise
