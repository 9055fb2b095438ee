"""geoillum: natural light (Sun, Moon, stars) on terrain rasters.

Implements the illumination model of Undeger, "Modeling Daytime and Night Illumination",
read as fixed by ``MODEL-NOTES.md`` (preset ``undeger2009``), plus named beyond-paper options.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import ConfigError, DEMError, GeoillumError, InputError, OutputError  # noqa: F401


#: the public API: name -> (module, attribute), imported on first use so `import geoillum` stays light
_LAZY = {
    "julian_date": ("astro.timescale", "julian_date"),
    "illuminate_point": ("pipeline.point", "illuminate_point"),
    "open_dem": ("terrain", "open_dem"),
    "normals": ("terrain", "normals"),
    "open_stack": ("io.exr", "open_stack"),
}
__all__ = sorted([*_LAZY, "ConfigError", "DEMError", "GeoillumError", "InputError", "OutputError", "__version__"])


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(f".{mod}", __name__), attr)
    raise AttributeError(f"module 'geoillum' has no attribute {name!r}")


def __dir__():  # the public API, not the module's own imports
    return list(__all__)
