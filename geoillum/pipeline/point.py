"""The illumination chain at points: :func:`illuminate_point` → ``xarray.Dataset``.

The query a mission planner runs before a night operation: where are the Sun and the Moon,
how much light does each deliver on a horizontal plane, and what is the total.
"""
from __future__ import annotations

import datetime as _dt

import numpy as np
import xarray as xr

from dataclasses import dataclass

from ..astro.ephemeris import Ephemeris, LocalSky, compute_ephemeris, local_sky, warn_unvalidated_dates
from ..errors import InputError, warn
from ..astro.moon import bright_limb_side
from . import Atmosphere, as_pipeline
from ..config.scene import resolve_scene
from ..astro.timescale import datetime64_to_jd, datetime_to_jd, jd_to_datetime64, jd_to_iso, parse_instant

#: the variables of a point result, in output order (the `geoillum point --json` keys)
POINT_KEYS = (
    "time_utc", "julian_date",
    "sun.altitude_deg", "sun.azimuth_deg", "sun.distance_au", "sun.extraterrestrial_lux",
    "sun.normal_lux", "sun.horizontal_lux",
    "moon.altitude_deg", "moon.azimuth_deg", "moon.distance_km", "moon.phase_angle_deg",
    "moon.illuminated_fraction", "moon.bright_limb", "moon.extraterrestrial_lux", "moon.normal_lux",
    "moon.horizontal_lux",
    "stars.extraterrestrial_lux", "stars.normal_lux", "stars.horizontal_lux",
    "sky.horizontal_lux",
    "total_horizontal_lux",
)


def to_julian_dates(times) -> np.ndarray:
    """ISO strings, datetime64, datetimes or Julian dates (floats) → float64 JD (UT) [d]."""
    arr = np.asarray(times)
    if arr.dtype.kind == "M":
        return datetime64_to_jd(arr)
    if arr.dtype.kind == "f" and arr.dtype.itemsize < 8:
        raise InputError(f"times: Julian dates must be float64 ({arr.dtype} resolves only ~0.25 day near "
                         "JD 2.46e6); pass float64, ISO strings or datetime64")
    if arr.dtype.kind in "fiu":
        return arr.astype(np.float64)
    flat = [
        datetime_to_jd(t) if isinstance(t, _dt.datetime) else parse_instant(str(t), what="time")
        for t in arr.ravel()
    ]
    return np.asarray(flat, dtype=np.float64).reshape(arr.shape)


def _check_places(lat, lon, elev):
    lat = np.asarray(lat, dtype=np.float64)
    lon = np.asarray(lon, dtype=np.float64)
    elev = np.asarray(elev, dtype=np.float64)
    if not np.all(np.isfinite(lat)) or np.any(np.abs(lat) > 90.0):
        bad = lat[~(np.abs(lat) <= 90.0)].ravel()[0]
        raise InputError(f"latitude must be within [-90, 90] degrees, got {bad!r}")
    lon = east_longitude_deg(lon, what="longitude")
    if not np.all(np.isfinite(elev)) or np.any(elev < -12000) or np.any(elev > 100000):
        raise InputError("elevation_m must be a finite height in metres within [-12000, 100000]")
    return lat, lon, elev


def check_longitude_deg(lon, *, what: str = "longitude") -> None:
    """Refuse a longitude outside [-180, 360] [deg] (InputError naming ``what`` and the value)."""
    lon = np.asarray(lon, dtype=np.float64)
    bad = ~((lon >= -180.0) & (lon <= 360.0))  # NaN is bad too
    if np.any(bad):
        raise InputError(f"{what} must be an east longitude within [-180, 180] (or 0..360), got "
                         f"{float(lon[bad].ravel()[0])!r}; check the value and its sign")


def east_longitude_deg(lon, *, what: str = "longitude") -> np.ndarray:
    """Longitudes [deg] in [-180, 180]: (180, 360] is read in the 0–360° convention, with one warning.

    Raises :class:`InputError` outside [-180, 360] (see :func:`check_longitude_deg`).
    """
    lon = np.asarray(lon, dtype=np.float64)
    check_longitude_deg(lon, what=what)
    east = lon > 180.0
    if not np.any(east):
        return lon
    first = float(lon[east].ravel()[0])
    more = int(np.count_nonzero(east)) - 1
    warn(f"{what} {first:g} read as {first - 360.0:g} (0–360° convention)"
         + (f", and {more} more value(s) above 180 likewise" if more else ""))
    return np.where(east, lon - 360.0, lon)


@dataclass
class PointContext:
    """What a stage's :meth:`~geoillum.pipeline.LightStage.point` sees: places and instants."""

    eph: Ephemeris
    sky: LocalSky  #: both sources' directions at the points
    shape: tuple
    c: float  #: extinction coefficient of Eq. 15
    atmosphere: Atmosphere
    out: dict
    total: np.ndarray  #: horizontal lux summed so far


def evaluate(scene, jd, lat, lon, elev):
    """The whole chain at broadcast (time, place) arrays → dict of 1-D/N-D arrays (POINT_KEYS).

    ``scene`` is a Scene or its compiled :class:`~geoillum.pipeline.Pipeline`: its light stages
    run on the points, the direct terms first, then the diffuse (sky light) ones.
    """
    pipeline = as_pipeline(scene)
    eph = compute_ephemeris(jd, delta_t=pipeline.delta_t)
    d = pipeline.directions
    sky = local_sky(eph, lat, lon, elev, parallax=d.moon_parallax, refraction=d.refraction)
    shape = np.broadcast_shapes(np.shape(jd), np.shape(lat))
    pt = PointContext(eph, sky, shape, pipeline.atmosphere.extinction_coefficient(), pipeline.atmosphere,
                      out={}, total=np.zeros(shape))
    every = pipeline.every
    for stage in [s for s in every if not s.diffuse] + [s for s in every if s.diffuse]:
        stage.point(pt)
    out, total = pt.out, pt.total
    out.setdefault("sky.horizontal_lux", np.zeros(shape))  # no sky stage: no sky light
    out["total_horizontal_lux"] = total
    out["sun.altitude_deg"], out["sun.azimuth_deg"] = sky.sun.altitude_deg, sky.sun.azimuth_deg
    out["moon.altitude_deg"], out["moon.azimuth_deg"] = sky.moon.altitude_deg, sky.moon.azimuth_deg
    out["sun.distance_au"] = eph.sun_distance_au
    out["moon.distance_km"] = sky.moon.distance_km
    out["moon.phase_angle_deg"] = np.degrees(eph.phase_angle_rad)
    out["moon.illuminated_fraction"] = eph.illuminated_fraction
    out["moon.bright_limb"] = np.where(bright_limb_side(sky.sun.azimuth_deg, sky.moon.azimuth_deg), "right", "left")
    out["julian_date"] = jd
    return {k: np.broadcast_to(np.asarray(v), shape) for k, v in out.items()}


def illuminate_point(times, lat, lon, *, elevation_m=0.0, preset: str = "undeger2009", options=None) -> xr.Dataset:
    """Illumination at points and times, the whole chain of the paper.

    Parameters
    ----------
    times : str, datetime, numpy.datetime64, float (Julian date) or an array of them — UTC
    lat, lon : array_like — geodetic latitude [deg], east longitude [deg]
    elevation_m : array_like — height above the ellipsoid/sea level [m] (parallax only)
    preset : str — ``"undeger2009"`` (the paper) or ``"planning"``
    options : dict — dotted scene keys overriding the preset, e.g. ``{"moon.parallax": True}``

    Returns
    -------
    xarray.Dataset with one variable per key of :data:`POINT_KEYS` (degrees, lux, km, au),
    along dim ``time`` when the place is a scalar, ``sample`` otherwise.
    """
    jd = to_julian_dates(times)
    warn_unvalidated_dates(jd, what="times")
    return illuminate_jd(jd, lat, lon, elevation_m=elevation_m, preset=preset, options=options)


def illuminate_jd(jd, lat, lon, *, elevation_m=0.0, preset: str = "undeger2009", options=None) -> xr.Dataset:
    """:func:`illuminate_point` at float64 Julian dates (UT) [d], without the date-range warning
    (a caller that computes in chunks warns once for all of them)."""
    from ..config.options import PRESETS

    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    scene = resolve_scene(preset, options or {})
    jd = np.asarray(jd, dtype=np.float64)
    lat, lon, elev = _check_places(lat, lon, elevation_m)
    scalar_place = lat.ndim == 0 and lon.ndim == 0 and elev.ndim == 0
    jd, lat, lon, elev = np.broadcast_arrays(jd, lat, lon, elev)
    shape = jd.shape
    jd1, lat1, lon1, el1 = (a.reshape(-1) for a in (jd, lat, lon, elev))
    res = evaluate(scene, jd1, lat1, lon1, el1)
    dim = "time" if scalar_place else "sample"
    data = {k: ((dim,), np.ascontiguousarray(v)) for k, v in res.items()}
    data["time_utc"] = ((dim,), np.array([jd_to_iso(j) for j in jd1]))
    ds = xr.Dataset(data, coords={dim: jd_to_datetime64(jd1) if scalar_place else np.arange(jd1.size),
                                  "latitude_deg": ((dim,), lat1), "longitude_deg": ((dim,), lon1),
                                  "elevation_m": ((dim,), el1)})
    ds.attrs.update(preset=scene.preset, scene=scene.to_json())
    if len(shape) != 1:
        ds.attrs["broadcast_shape"] = list(shape)
    _units(ds)
    return ds


def _units(ds):
    for k in ds.data_vars:
        if k.endswith("_lux"):
            ds[k].attrs["units"] = "lx"
        elif k.endswith("_deg"):
            ds[k].attrs["units"] = "degree"
        elif k.endswith("_km"):
            ds[k].attrs["units"] = "km"
        elif k.endswith("_au"):
            ds[k].attrs["units"] = "au"
    ds["julian_date"].attrs["units"] = "d (UT)"
