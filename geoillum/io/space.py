"""A write that failed: one :class:`~geoillum.errors.OutputError` naming the path, and, when the
disk is full, how much free space a run still needs.

Writers report a failed write in different ways: Python's ``open``/``write`` and Zarr raise
``OSError(ENOSPC)``; OpenImageIO returns False with ``"Failed OpenEXR write"`` (no errno);
netCDF4 raises ``RuntimeError("NetCDF: HDF error")``; rasterio raises ``RasterioIOError("Write
failed")``.  :func:`write_error` turns any of them into an ``OutputError`` that names the file
and, when the device holding it is (nearly) full, says so with the free space left; it marks
the error ``no_space`` so that :func:`needs_space` can add, for a whole run, the space the run
still needs (:func:`run_space_error`).
"""
from __future__ import annotations

import errno as _errno
import pathlib
import shutil

from ..errors import OutputError

__all__ = ["write_error", "needs_space", "free_bytes", "human_bytes", "run_space_error"]

#: errno values that mean "the disk (or the user's quota) is full"
NO_SPACE_ERRNOS = {_errno.ENOSPC, getattr(_errno, "EDQUOT", _errno.ENOSPC)}
#: a failed write without ENOSPC (OpenImageIO and GDAL give no errno, netCDF4 gives EACCES) is
#: taken for a full disk when less than this is free, or less than the write needed [bytes]
NEARLY_FULL_BYTES = 1 << 20


def free_bytes(path) -> int | None:
    """Bytes free to this user on the device holding ``path`` (its nearest existing folder)."""
    p = pathlib.Path(path).absolute()
    for q in (p, *p.parents):
        if q.exists():
            try:
                return shutil.disk_usage(q if q.is_dir() else q.parent).free
            except OSError:
                return None
    return None


def human_bytes(n: float) -> str:
    """``1234567`` -> ``'1.2 MB'`` (powers of 1000, as ``df -H``)."""
    n = float(n)
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"  # pragma: no cover


def _errno_of(exc) -> int | None:
    while exc is not None:
        if isinstance(exc, OSError) and exc.errno:
            return exc.errno
        exc = exc.__cause__ or exc.__context__
    return None


def write_error(path, what: str, cause, *, needed_bytes: int = 0) -> OutputError:
    """The :class:`OutputError` for a failed write of ``path`` (a ``what``: "EXR", "NetCDF"...).

    ``cause``: the exception or the writer's error text.  Call it while the temp file is
    still on disk (before it is removed), so that the free space it reports is what the
    write ran into.  ``needed_bytes``: about how much the write needed (for writers that give
    no errno).  The error has ``path``, ``no_space`` and ``free_bytes`` attributes.
    """
    path = pathlib.Path(path)
    text = str(cause).strip() or type(cause).__name__
    code = _errno_of(cause) if isinstance(cause, BaseException) else None
    free = free_bytes(path.parent)
    # the errno alone is not enough: netCDF4 says EACCES when HDF5 cannot write on a full disk
    full = code in NO_SPACE_ERRNOS or (free is not None and free < max(int(needed_bytes), NEARLY_FULL_BYTES))
    msg = f"cannot write {what} {str(path)!r}: {text}"
    if full:
        msg += (f" (no space left on the device holding {str(path.parent)!r}: "
                f"{human_bytes(free or 0)} free)")
    err = OutputError(msg)
    err.errno = code or (_errno.ENOSPC if full else None)
    err.path, err.no_space, err.free_bytes = str(path), bool(full), free
    return err


def needs_space(exc) -> bool:
    """True for an :class:`OutputError` of a full disk (from :func:`write_error`)."""
    return isinstance(exc, OutputError) and bool(getattr(exc, "no_space", False))


def _sizes(files) -> list[int]:
    out = []
    for f in files:
        try:
            out.append(f.stat().st_size)
        except OSError:
            pass
    return out


def run_space_error(exc: OutputError, *, cache, part_paths, n_timesteps: int, n_done: int, stack: bool,
                    exports: int, out_path, part_bound: int = 0) -> OutputError:
    """``exc`` (a full disk) restated for a whole run: the free space it still needs, and how to resume.

    Estimate: one finished timestep part × the timesteps left (+ the assembled stack, a copy of
    every part, when ``stack``) (+ one part per timestep for each of ``exports`` GIS exports,
    rewritten from the start by a rerun).  Before any part is finished, ``part_bound`` (a part's
    uncompressed size) stands for one part, and the estimate is an upper bound.

    Parameters
    ----------
    cache : path — where the finished parts are kept.
    part_paths : iterable of paths — the finished timestep parts (their sizes give the estimate).
    n_timesteps, n_done : int — timesteps in the run, and those with a finished part.
    stack : bool — the parts are assembled into one stack at the end (multipart layout).
    exports : int — NetCDF / Zarr / GeoTIFF exports written beside the stack.
    out_path : path — the run's output (``output.path``).
    part_bound : int — bytes of one timestep part, uncompressed [bytes].
    """
    sizes = sorted(_sizes(part_paths))
    measured = bool(sizes)
    part = sizes[len(sizes) // 2] if measured else int(part_bound)
    left = max(0, int(n_timesteps) - int(n_done))
    free = free_bytes(pathlib.Path(out_path).parent)
    folder = str(pathlib.Path(out_path).parent)
    each = human_bytes(part) if measured else f"≤ {human_bytes(part)} (uncompressed; none finished yet)"
    terms = [f"{left} timestep part(s) left × {each}"]
    need = left * part
    if stack:
        stack_b = sum(sizes) + left * part
        terms.append(f"the assembled stack ≈ {human_bytes(stack_b)}")
        need += stack_b
    if exports:
        exp_b = exports * n_timesteps * part
        terms.append(f"{exports} export(s) ≈ {human_bytes(exp_b)}")
        need += exp_b
    estimate = (f"{'about' if measured else 'at most about'} {human_bytes(need)} free ({' + '.join(terms)}), "
                f"{human_bytes(free or 0)} free now")
    msg = (f"the disk is full: {exc}. This run needs {estimate} in {folder!r}. Nothing partial was left; "
           f"{int(n_done)} of {int(n_timesteps)} timestep(s) are finished and kept in {str(cache)!r}: free some "
           "space (or choose an output.path on a larger disk) and run the same command again to resume")
    err = OutputError(msg)
    err.errno = _errno.ENOSPC
    err.path, err.no_space, err.free_bytes = getattr(exc, "path", None), True, free
    return err
