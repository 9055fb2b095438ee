"""Part names of an EXR stack: ``terrain``, ``summary`` and one UTC time per timestep.

A timestep part is named by its UTC time, ISO 8601 with ``Z`` (``2026-12-14T22:00:00Z``);
file names use :func:`file_token_for_part` (colons become ``-``).  Readers take times from
part names (the ``geoillum:part`` attribute, :data:`PART_ATTR`), never from file names.
"""
from __future__ import annotations

import pathlib

import numpy as np

__all__ = ["TERRAIN_PART", "SUMMARY_PART", "PART_ATTR", "part_name_for_time", "time_from_part_name",
           "file_token_for_part"]

TERRAIN_PART = "terrain"
SUMMARY_PART = "summary"
#: the attribute the single-part files also carry, so a part keeps its name in any layout
PART_ATTR = "geoillum:part"
#: the config file an output was written for (the file-safety rule, :mod:`geoillum.io.safety`)
OWNER_ATTR = "geoillum:config"


def part_name_for_time(time) -> str:
    """Part name of a timestep: its UTC time, ISO 8601 with ``Z`` (``2026-12-14T22:00:00Z``).

    Whole seconds unless the time has a fractional second (then microseconds).
    """
    t = np.datetime64(_naive_utc(time), "us")
    if t.astype("int64") % 1_000_000 == 0:
        return str(t.astype("datetime64[s]")) + "Z"
    return str(t) + "Z"


def _naive_utc(time):
    if isinstance(time, str) and time.endswith("Z"):
        return time[:-1]
    if hasattr(time, "tzinfo") and getattr(time, "tzinfo", None) is not None:
        import datetime as _dt

        return time.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    return time


def time_from_part_name(name: str) -> np.datetime64 | None:
    """``np.datetime64[ns]`` (UTC) of a timestep part name, or None for other parts."""
    if not name.endswith("Z"):
        return None
    try:
        return np.datetime64(name[:-1], "ns")
    except ValueError:
        return None


def file_token_for_part(name: str) -> str:
    """File-name-safe form of a part name: colons become ``-`` (``2026-12-14T22-00-00Z``)."""
    return name.replace(":", "-")


def tiles_folder(out_path) -> pathlib.Path:
    """``outputs/alps.exr`` -> ``outputs/alps_tiles``."""
    p = pathlib.Path(out_path)
    return p.with_name(p.stem + "_tiles")
