"""The run's side outputs, fed one timestep at a time: GIS exports, previews, progress.

Split out of :mod:`geoillum.job`, which drives them; nothing here decides what to compute.
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

def read_back(path):
    """Channels of a finished timestep part (a resumed run feeds them to the summary/exports)."""
    from .io.exr import open_stack

    ds = open_stack(path)
    return {k: np.asarray(ds[k].values[0]) for k in ds.data_vars if "time" in ds[k].dims}


from .io.exr import HALF_MAX, fit_pixel_types as pixel_types  # noqa: E402,F401  (the writers' own rule)


class GisExports:
    """NetCDF / Zarr appenders and GeoTIFFs, fed one timestep at a time."""

    def __init__(self, cfg, georef, terrain, attrs):
        from .io import gis

        out = cfg.output
        self.items = []
        self.geotiff_dir = None
        base = pathlib.Path(out.path)
        static = {"elevation": terrain.elevation_m, "slope_deg": terrain.slope_deg, "aspect_deg": terrain.aspect_deg}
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
            from .io import gis
            from .io.exr import file_token_for_part

            for layer, arr in channels.items():
                p = self.geotiff_dir / f"{self.stem}_{layer}_{file_token_for_part(name)}.tif"
                gis.write_geotiff(p, arr, georef=self.georef, tags={"time": name, "layer": layer, **self.owner})
                self.written.append(str(p))

    def abort(self):
        """Remove the exports' temp files (an interrupted run leaves no partial output)."""
        for it in self.items:
            getattr(it, "abort", lambda: None)()

    def close(self):
        out = [str(it.close()) for it in self.items]
        if self.geotiff_dir is not None:
            out.append(str(self.geotiff_dir))
        return out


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

    def add(self, tp, channels):
        from .coordinates import altaz_to_enu
        from .io.preview import render_preview

        if self.want is not None and tp.index not in self.want:
            return
        c = tp.centre
        sun = tuple(altaz_to_enu(c["sun_altitude_deg"], c["sun_azimuth_deg"]).tolist())
        moon = tuple(altaz_to_enu(c["moon_altitude_deg"], c["moon_azimuth_deg"]).tolist())
        title = (f"{tp.time_utc}   Sun {c['sun_altitude_deg']:+.1f}°   Moon {c['moon_altitude_deg']:+.1f}° "
                 f"({100 * c['moon_fraction']:.0f}% lit)")
        p = self.dir / f"{tp.time_utc.replace(':', '-')}.png"
        render_preview(self.terrain.elevation_m, channels["total.lux"], x=self.x, y=self.y,
                       crs_is_geographic=self.geographic, lat0_deg=self.terrain.centre_lat_deg,
                       sun_enu=sun, moon_enu=moon, title=title, path=p, vertical_exaggeration=self.exaggeration,
                       owner=self.owner)
        self.pngs.append(p)
        self.labels.append(tp.time_utc)

    def close(self):
        from .io.preview import contact_sheet

        out = [str(p) for p in self.pngs]
        if self.contact and len(self.pngs) > 1:
            out.append(str(contact_sheet(self.pngs, self.dir / "contact_sheet.png", labels=self.labels,
                                           owner=self.owner)))
        return out


def nearest_steps(times, plan) -> set:
    """Timestep indices nearest to each requested preview time (a night's steps start at sunset)."""
    from .timescale import parse_instant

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
