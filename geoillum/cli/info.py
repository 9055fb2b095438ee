"""``geoillum info DEM [--json]``: size, CRS, bounds, pixel size, registration, nodata, elevations."""
from __future__ import annotations

import json


def add_parser(subparsers):
    p = subparsers.add_parser(
        "info", help="describe a DEM (size, CRS, bounds, pixel size, nodata, elevation range)",
        description="Describe a DEM as geoillum reads it (nodata as NaN, elevations in metres).")
    p.add_argument("dem", nargs="+", metavar="DEM",
                   help="DEM file, several adjacent tiles, or a quoted glob ('tiles/*.hgt')")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--crs", default=None,
                   help="CRS for a DEM that has none (an .asc without .prj), e.g. EPSG:4326")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..terrain import dem_info, open_dem

    src = args.dem[0] if len(args.dem) == 1 else list(args.dem)
    crs = _user_crs(args.crs)
    dem = open_dem(src, crs=args.crs, check_size=False)  # describe even a 1×1 file
    if crs is not None and not crs.equals(dem.attrs["crs_wkt"]):
        from ..errors import warn

        warn(f"--crs {args.crs} is ignored: {dem.attrs.get('source')!r} declares its own CRS "
             "(--crs is for a DEM that has none)")
    info = dem_info(dem)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    import pyproj

    crs = pyproj.CRS.from_wkt(info["crs_wkt"])
    px = info["pixel_size"]
    left, bottom, right, top = info["bounds"]
    lines = [
        f"DEM:          {info['source']}",
        f"size:         {info['width']} x {info['height']} cells",
        f"CRS:          {crs.name}" + (f" (EPSG:{info['epsg']})" if info["epsg"] else ""),
        f"bounds:       left {left:.8f}, bottom {bottom:.8f}, right {right:.8f}, top {top:.8f}",
        f"pixel size:   {px['x']:.10g} x {px['y']:.10g} (CRS units); "
        f"{px['x_deg']:.8g} x {px['y_deg']:.8g} deg; {px['x_m']:.3f} x {px['y_m']:.3f} m "
        f"(ground, centre cell)",
        f"registration: {info['registration']}",
        f"nodata cells: {info['nodata_count']}",
        f"elevation:    {info['min_m']:.3f} .. {info['max_m']:.3f} m",
    ]
    print("\n".join(lines))
    return 0


def _user_crs(text):
    """The pyproj CRS of ``--crs`` (None when not given); InputError naming --crs when not understood."""
    if text is None:
        return None
    import pyproj

    from ..errors import InputError

    try:
        return pyproj.CRS.from_user_input(text)
    except pyproj.exceptions.CRSError:
        raise InputError(f"--crs {text!r} is not a CRS pyproj understands; write e.g. EPSG:4326 or EPSG:32632") from None
