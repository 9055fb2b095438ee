"""The accuracy study (``geoillum accuracy``) and test harnesses.

:func:`run_study` measures every accuracy knob of :mod:`geoillum.config.options` against a reference
nobody here wrote, beside its time; :func:`write_report` writes the Markdown report and the
plot.  :func:`light_dem` / :func:`make_dem` (``harness``) light an in-memory DEM with the
raster engine.
"""
from .common import Row, Skipped  # noqa: F401
from .harness import light_dem, make_dem  # noqa: F401
from .study import FAMILIES, Study, markdown, run_study, write_report  # noqa: F401

__all__ = ["run_study", "write_report", "markdown", "Study", "Row", "Skipped", "FAMILIES", "light_dem", "make_dem"]
