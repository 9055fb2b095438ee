"""The run's side outputs, fed one timestep at a time: GIS exports, previews, progress.

Split out of :mod:`geoillum.pipeline.job`, which drives them; nothing here decides what to compute.
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

def read_back(path):
    """Channels of a finished timestep part (a resumed run feeds them to the summary/exports)."""
    from ..io.exr import open_stack

    ds = open_stack(path)
    return {k: np.asarray(ds[k].values[0]) for k in ds.data_vars if "time" in ds[k].dims}


from ..io.exr import HALF_MAX, fit_pixel_types as pixel_types  # noqa: E402,F401  (the writers' own rule)


class GisExports:
    """NetCDF / Zarr appenders and GeoTIFFs, fed one timestep at a time."""

    def __init__(self, cfg, georef, terrain, attrs):
        from ..io import gis

        out = cfg.output
        self.items = []
        self.geotiff_dir = None
        base = pathlib.Path(out.path)
        static = {"elevation": terrain.elevation_m, "slope_deg": terrain.slope_deg, "aspect_deg": terrain.aspect_deg}
        if getattr(terrain, "sky_view", None) is not None:
            static["sky_view"] = terrain.sky_view
        gattrs = {k.replace("geoillum:", "geoillum_"): v for k, v in attrs.items()}
        if out.netcdf:
            p = base.with_suffix(".nc") if out.netcdf is True else pathlib.Path(out.netcdf)
            self.items.append(gis.NetCDFAppender(p, georef=georef, static=static, attrs=gattrs))
        if out.zarr:
            p = base.with_suffix(".zarr") if out.zarr is True else pathlib.Path(out.zarr)
            self.items.append(gis.ZarrAppender(p, georef=georef, static=static, attrs=gattrs))
        if out.geotiff:
            self.geotiff_dir = base.with_name(base.stem + "_geotiff") if out.geotiff is True else pathlib.Path(out.geotiff)
            self.geotiff_dir.mkdir(parents=True, exist_ok=True)
        self.georef = georef
        self.owner = {k: v for k, v in gattrs.items() if k in ("geoillum_config", "geoillum_fingerprint",
                                                                "geoillum_version")}
        self.stem = base.stem
        self.written = []

    @property
    def active(self):
        return bool(self.items) or self.geotiff_dir is not None

    def append(self, name, channels, tp):
        if not self.active:
            return
        coords = {k: v for k, v in tp.centre.items()}
        coords["julian_date"] = tp.jd
        for it in self.items:
            it.append(np.datetime64(name.rstrip("Z")), channels, coords)
        if self.geotiff_dir is not None:
            from ..io import gis
            from ..io.exr import file_token_for_part

            for layer, arr in channels.items():
                p = self.geotiff_dir / f"{self.stem}_{layer}_{file_token_for_part(name)}.tif"
                gis.write_geotiff(p, arr, georef=self.georef, tags={"time": name, "layer": layer, **self.owner})
                self.written.append(str(p))

    def add_summary(self, channels):
        """The night summary's layers (``summary.<layer>``, (y, x)) in every export."""
        if not self.active:
            return
        layers = {f"summary.{k}": v for k, v in channels.items()}
        for it in self.items:
            it.add_static(layers)
        if self.geotiff_dir is not None:
            from ..io import gis

            for layer, arr in layers.items():
                p = self.geotiff_dir / f"{self.stem}_{layer}.tif"
                gis.write_geotiff(p, arr, georef=self.georef, tags={"layer": layer, **self.owner})
                self.written.append(str(p))

    def abort(self):
        """Remove the exports' temp files (an interrupted run leaves no partial output)."""
        for it in self.items:
            getattr(it, "abort", lambda: None)()

    def close(self):
        out = []
        try:
            for it in self.items:
                out.append(str(it.close()))
        except BaseException:
            self.abort()  # the exports not closed yet leave no temp file (a closed one has none)
            raise
        if self.geotiff_dir is not None:
            out.append(str(self.geotiff_dir))
        return out


def _local_time(time_utc: str, timezone) -> str:
    """`` (14:00 CEST)`` beside a UTC time when the config names a timezone, else ``""``."""
    if not timezone:
        return ""
    import datetime as _dt

    utc = _dt.datetime.fromisoformat(time_utc.replace("Z", "+00:00"))
    try:
        import zoneinfo

        local = utc.astimezone(zoneinfo.ZoneInfo(str(timezone)))
    except (ValueError, KeyError, ImportError, zoneinfo.ZoneInfoNotFoundError):
        from ..config.times import timezone_offset_h

        local = utc + _dt.timedelta(hours=timezone_offset_h(str(timezone), utc.replace(tzinfo=None)))
        return f" ({local:%H:%M} local)"
    return f" ({local:%H:%M} {local.tzname()})"


class Previews:
    def __init__(self, cfg, terrain, dem, plan, owner=None):
        self.cfg = cfg
        self.owner = dict(owner or {})  #: PNG text chunks: geoillum:config, geoillum:fingerprint
        pv = cfg.output.previews
        base = pathlib.Path(cfg.output.path)
        self.dir = base.with_name(base.stem + "_previews")
        self.dir.mkdir(parents=True, exist_ok=True)
        self.terrain = terrain
        self.x = np.asarray(dem["x"].values)
        self.y = np.asarray(dem["y"].values)
        from pyproj import CRS

        self.geographic = CRS.from_wkt(dem.attrs["crs_wkt"]).is_geographic
        self.want = None if pv.times in (None, "all") else nearest_steps(pv.times, plan)
        self.pngs, self.labels = [], []
        self.exaggeration = pv.vertical_exaggeration
        self.contact = pv.contact_sheet
        self.timezone = cfg.times.get("timezone") if isinstance(cfg.times, dict) else None

    def add(self, tp, channels):
        from ..astro.coordinates import altaz_to_enu
        from ..io.preview import RUN_CLIM, render_preview

        if self.want is not None and tp.index not in self.want:
            return
        c = tp.centre
        sun = tuple(altaz_to_enu(c["sun_altitude_deg"], c["sun_azimuth_deg"]).tolist())
        moon = tuple(altaz_to_enu(c["moon_altitude_deg"], c["moon_azimuth_deg"]).tolist())
        title = (f"{tp.time_utc}{_local_time(tp.time_utc, self.timezone)}   Sun {c['sun_altitude_deg']:+.1f}°   "
                 f"Moon {c['moon_altitude_deg']:+.1f}° ({100 * c['moon_fraction']:.0f}% lit)")
        p = self.dir / f"{tp.time_utc.replace(':', '-')}.png"
        render_preview(self.terrain.elevation_m, channels["total.lux"], x=self.x, y=self.y,
                       crs_is_geographic=self.geographic, lat0_deg=self.terrain.centre_lat_deg,
                       sun_enu=sun, moon_enu=moon, title=title, path=p, vertical_exaggeration=self.exaggeration,
                       owner=self.owner, clim=RUN_CLIM)  # one scale for the run: darker never looks brighter
        self.pngs.append(p)
        self.labels.append(tp.time_utc)

    def close(self):
        from ..io.preview import contact_sheet

        out = [str(p) for p in self.pngs]
        if self.contact and len(self.pngs) > 1:
            out.append(str(contact_sheet(self.pngs, self.dir / "contact_sheet.png", labels=self.labels,
                                           owner=self.owner)))
        return out


#: a one-time run matches a preview time within this much (as ``geoillum preview`` matches a
#: one-time stack); a longer run, within half its first/last step beyond its first/last time [s]
ONE_TIME_TOLERANCE_S = 3600.0


def check_preview_times(cfg, jd) -> None:
    """Refuse ``output.previews.times`` naming an instant more than half a step from every
    timestep of the run (ConfigError naming the key, its YAML line and the run's first/last time).

    Any instant between the first and the last time is within half a step of one; beyond them
    the half step is the first or the last step.  Called where the times are resolved, before
    any terrain work.
    """
    from ..errors import ConfigError
    from ..astro.timescale import jd_to_iso

    pv = cfg.output.previews
    if not pv.enabled or pv.times in (None, "all") or np.size(jd) == 0:
        return
    jd = np.unique(np.asarray(jd, dtype=np.float64))
    one = ONE_TIME_TOLERANCE_S / 86400.0
    lo = jd[0] - ((jd[1] - jd[0]) / 2.0 if jd.size > 1 else one)
    hi = jd[-1] + ((jd[-1] - jd[-2]) / 2.0 if jd.size > 1 else one)
    span = f"the run's {jd.size} times go from {jd_to_iso(jd[0])} to {jd_to_iso(jd[-1])}"
    problems = []
    for i, text in enumerate(pv.times):
        want = _preview_jd(text)
        if not lo - 1e-9 <= want <= hi + 1e-9:
            where = cfg._where("output", "previews", "times", str(i)) or cfg._where("output", "previews", "times")
            problems.append(f"output.previews.times.{i}{where}: {text} is not a time of this run ({span}); "
                            "pick one of the run's times or drop it")
    if problems:
        raise ConfigError(f"{cfg.config_path}: output.previews.times names times the run does not have",
                          problems=problems)


def _preview_jd(text) -> float:
    from ..astro.timescale import parse_instant

    return parse_instant(str(text), what="output.previews.times", warn=False)


def nearest_steps(times, plan) -> set:
    """Timestep indices nearest to each requested preview time (a night's steps start at sunset)."""
    from ..astro.timescale import parse_instant

    jd = np.array([t.jd for t in plan.timesteps])
    if jd.size == 0:
        return set()
    out = set()
    for t in times:
        out.add(int(np.argmin(np.abs(jd - parse_instant(str(t), what="output.previews.times")))))
    return out


class Progress:
    """A one-line progress bar with ETA (stderr), silent when not a terminal and disabled."""

    def __init__(self, n, stream, enabled=True):
        self.n, self.i, self.stream, self.enabled = n, 0, stream, enabled and n > 0
        self.t0 = time.perf_counter()

    def step(self, label):
        self.i += 1
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        eta = el / self.i * (self.n - self.i)
        w = 30
        fill = int(w * self.i / self.n)
        self.stream.write(f"\r[{'#' * fill}{'.' * (w - fill)}] {self.i}/{self.n} {label}  "
                          f"elapsed {el:5.1f}s  ETA {eta:5.1f}s")
        self.stream.flush()

    def done(self):
        if self.enabled:
            self.stream.write("\n")
