"""The night summary of a stack: :class:`NightSummary`, per-cell layers of ``total.lux``.

Written as the ``summary`` part of an EXR stack (:meth:`geoillum.io.exr.ExrStackWriter.add_summary`).
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError

__all__ = ["NightSummary"]


class NightSummary:
    """Per-cell night-light layers accumulated one timestep at a time (memory O(cells)).

    For ``total.lux`` over the added timesteps: ``total.lux.min``, ``total.lux.mean``
    (weighted by each timestep's duration), ``total.lux.max``, and for each threshold
    ``t``: ``hours_below_{t}lux`` (``total.lux < t``) and ``hours_above_{t}lux``
    (``total.lux >= t``) [h].  A cell that is NaN at a timestep skips that timestep; a
    cell NaN at every timestep (nodata) is NaN in every layer.

    With ``windows`` (a run's summary), each :meth:`add` also gives the timestep's time and
    whether it is in the night's dark part (the Sun below −18° at the tile centre), and the
    summary adds ``{v}.dark_min``, ``{v}.dark_mean``, ``{v}.dark_max`` over the dark part only,
    and per threshold the darkest window — the longest run of consecutive timesteps below it:
    ``darkest_below_{t}lux.hours`` [h], ``.start_min`` and ``.end_min`` (the run's first and last
    timestep, minutes since the run's first timestep), NaN where never below.

    Parameters
    ----------
    thresholds_lux : sequence of float
        Illuminance thresholds [lux].
    windows : bool
        Also the dark-part statistics and the darkest windows (``add`` then needs ``time_min``
        and ``dark``).
    """

    def __init__(self, thresholds_lux: Sequence[float] = (0.001, 0.01, 0.1), *, variable: str = "total.lux",
                 windows: bool = False):
        th = tuple(float(t) for t in thresholds_lux)
        if not all(math.isfinite(t) for t in th):
            raise InputError(f"thresholds_lux must be finite numbers, got {thresholds_lux!r}")
        self.thresholds_lux = th
        self.variable = variable
        self.windows = bool(windows)
        self._n = 0
        self._shape = None

    def _init(self, shape):
        self._shape = shape
        self._min = np.full(shape, np.inf)
        self._max = np.full(shape, -np.inf)
        self._sum = np.zeros(shape)
        self._hours = np.zeros(shape)
        self._below = np.zeros((len(self.thresholds_lux),) + shape)
        if self.windows:
            k = (len(self.thresholds_lux),) + shape
            self._dmin, self._dmax = np.full(shape, np.inf), np.full(shape, -np.inf)
            self._dsum, self._dhours = np.zeros(shape), np.zeros(shape)
            self._run = {n: np.zeros(k) if n == "hours" else np.full(k, np.nan) for n in ("hours", "start", "end")}
            self._best = {n: np.zeros(k) if n == "hours" else np.full(k, np.nan) for n in ("hours", "start", "end")}

    def add(self, total_lux: np.ndarray, duration_h: float, *, time_min: float | None = None,
            dark: bool | None = None) -> None:
        """Add one timestep of ``total_lux`` (ny, nx) [lux] lasting ``duration_h`` [h], at
        ``time_min`` [min since the run's first timestep], ``dark``: in the night's dark part."""
        v = np.asarray(total_lux, dtype=np.float64)
        d = float(duration_h)
        if not (math.isfinite(d) and d >= 0):
            raise InputError(f"duration_h must be a finite number >= 0, got {duration_h!r}")
        if self._shape is None:
            self._init(v.shape)
        elif v.shape != self._shape:
            raise InputError(f"total_lux has shape {v.shape!r}, earlier timesteps had {self._shape!r}")
        ok = ~np.isnan(v)
        vz = np.where(ok, v, 0.0)
        np.minimum(self._min, np.where(ok, v, np.inf), out=self._min)
        np.maximum(self._max, np.where(ok, v, -np.inf), out=self._max)
        self._sum += vz * d
        self._hours += ok * d
        for i, t in enumerate(self.thresholds_lux):
            self._below[i] += (ok & (v < t)) * d
        if self.windows:
            if time_min is None or dark is None:
                raise InputError("a NightSummary with windows needs time_min and dark at every add()")
            self._add_windows(v, ok, d, float(time_min), bool(dark))
        self._n += 1

    def _add_windows(self, v, ok, d, t, dark):
        if dark:
            np.minimum(self._dmin, np.where(ok, v, np.inf), out=self._dmin)
            np.maximum(self._dmax, np.where(ok, v, -np.inf), out=self._dmax)
            self._dsum += np.where(ok, v, 0.0) * d
            self._dhours += ok * d
        run, best = self._run, self._best
        for i, thr in enumerate(self.thresholds_lux):
            below = ok & (v < thr)
            fresh = below & np.isnan(run["start"][i])  # a run of timesteps below begins here
            run["start"][i] = np.where(fresh, t, np.where(below, run["start"][i], np.nan))
            run["hours"][i] = np.where(below, run["hours"][i] + d, 0.0)
            run["end"][i] = np.where(below, t, np.nan)
            longer = below & (run["hours"][i] > best["hours"][i])
            for n in ("hours", "start", "end"):
                best[n][i] = np.where(longer, run[n][i], best[n][i])

    @staticmethod
    def _tname(t: float) -> str:
        return format(t, "g")

    def channel_names(self) -> list[str]:
        v = self.variable
        names = [f"{v}.min", f"{v}.mean", f"{v}.max"]
        for t in self.thresholds_lux:
            names += [f"hours_below_{self._tname(t)}lux", f"hours_above_{self._tname(t)}lux"]
        if self.windows:
            names += [f"{v}.dark_min", f"{v}.dark_mean", f"{v}.dark_max"]
            for t in self.thresholds_lux:
                names += [f"darkest_below_{self._tname(t)}lux.{n}" for n in ("hours", "start_min", "end_min")]
        return names

    def channels(self) -> dict[str, np.ndarray]:
        """The layers as float32 (ny, nx) arrays, keyed by channel name."""
        if self._shape is None:
            raise InputError("NightSummary has no timesteps: call add() at least once")
        seen = self._hours > 0
        # A cell seen only in zero-length timesteps still has min/max.
        seen_any = np.isfinite(self._min)
        nan = np.float32(np.nan)
        v = self.variable
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(seen, self._sum / np.where(seen, self._hours, 1.0), np.nan)
        out = {
            f"{v}.min": np.where(seen_any, self._min, nan).astype(np.float32),
            f"{v}.mean": mean.astype(np.float32),
            f"{v}.max": np.where(seen_any, self._max, nan).astype(np.float32),
        }
        for i, t in enumerate(self.thresholds_lux):
            below = self._below[i]
            out[f"hours_below_{self._tname(t)}lux"] = np.where(seen_any, below, nan).astype(np.float32)
            out[f"hours_above_{self._tname(t)}lux"] = np.where(seen_any, self._hours - below, nan).astype(np.float32)
        if self.windows:
            dark = self._dhours > 0
            with np.errstate(invalid="ignore", divide="ignore"):
                out[f"{v}.dark_min"] = np.where(dark, self._dmin, nan).astype(np.float32)
                out[f"{v}.dark_mean"] = np.where(dark, self._dsum / np.where(dark, self._dhours, 1.0), nan).astype(np.float32)
                out[f"{v}.dark_max"] = np.where(dark, self._dmax, nan).astype(np.float32)
            for i, t in enumerate(self.thresholds_lux):
                never = np.isnan(self._best["start"][i])
                name = f"darkest_below_{self._tname(t)}lux"
                out[f"{name}.hours"] = np.where(never, nan, self._best["hours"][i]).astype(np.float32)
                out[f"{name}.start_min"] = self._best["start"][i].astype(np.float32)
                out[f"{name}.end_min"] = self._best["end"][i].astype(np.float32)
        return out

    def attributes(self) -> dict[str, object]:
        """Header attributes of the summary part."""
        return {
            "geoillum:thresholds_lux": json.dumps(list(self.thresholds_lux)),
            "geoillum:summary_variable": self.variable,
            "geoillum:summary_timesteps": int(self._n),
            "geoillum:summary_hours": float(self._hours.max()) if self._shape is not None else 0.0,
        }
