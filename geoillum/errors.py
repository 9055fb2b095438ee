"""One exception root for geoillum.

Every error a *user* can cause (bad argument, bad file, bad config) derives from
:class:`GeoillumError`.  The CLI turns these into one clear message and exit code 2,
without a traceback.  Each subclass also subclasses the matching built-in, so callers of
the Python API can catch ``ValueError`` or ``OSError`` as usual (after rasterio).
Messages name the argument, file or key path, and say how to fix it.

What geoillum accepts but has to assume (a 0–360° longitude, a date outside the validated
range) is said with :func:`warn`, a :class:`GeoillumWarning` that the CLI prints as one line
``geoillum CMD: warning: MESSAGE``.
"""
from __future__ import annotations


class GeoillumError(Exception):
    """Root of all user-facing geoillum errors."""


class InputError(GeoillumError, ValueError):
    """A bad argument value (latitude out of range, unknown model name, bad time...)."""


class DEMError(GeoillumError, OSError):
    """A DEM file that cannot be read or used (missing, truncated, no CRS, all nodata...)."""


class ConfigError(GeoillumError, ValueError):
    """A configuration file with one or more problems; ``problems`` lists them all."""

    def __init__(self, message: str, problems: list[str] | None = None):
        self.problems = list(problems or [])
        if self.problems:
            message = message + "\n" + "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(message)


class OutputError(GeoillumError, OSError):
    """An output that cannot be written (unwritable folder, disk full...)."""


class GeoillumWarning(UserWarning):
    """Something geoillum accepted but had to assume (the CLI prints it as one line)."""


def warn(message: str) -> None:
    """Issue a :class:`GeoillumWarning`: say what was accepted and what was assumed."""
    import warnings

    warnings.warn(message, GeoillumWarning, stacklevel=2)
