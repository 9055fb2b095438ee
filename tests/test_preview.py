"""Previews (geoillum.io.preview, `geoillum preview`): offscreen pyvista pictures.

The pictures are checked for what a person would see: the right size, not blank (many
colours, contrast), a colour bar that runs through its colours, and a picture that changes
when the illuminance changes.
"""
from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
PIL_Image = pytest.importorskip("PIL.Image")

import geoillum  # noqa: E402
from geoillum.errors import InputError, OutputError  # noqa: E402
from geoillum.io import preview as pr  # noqa: E402
from geoillum.io import preview_stack as ps  # noqa: E402

WINDOW = (640, 480)
#: a picture is "not blank" above these
MIN_COLOURS = 20
MIN_STD = 10.0
#: mean absolute difference [0-255] over the terrain region that counts as "changed"
MIN_CHANGE = 3.0


def _hill(nx=80, ny=60, dx_m=30.0):
    """Gaussian hill (projected metres) and its Lambert-cosine illuminance for a Sun."""
    x = (np.arange(nx) - nx / 2) * dx_m
    y = (np.arange(ny)[::-1] - ny / 2) * dx_m  # north-up rows
    xx, yy = np.meshgrid(x, y)
    z = 400.0 + 600.0 * np.exp(-(xx**2 + yy**2) / (2 * (0.22 * nx * dx_m) ** 2))
    return x, y, z


def _lambert_lux(x, y, z, sun_enu, e_lux=1.0e5):
    dzdy, dzdx = np.gradient(z, y, x)
    n = np.stack([-dzdx, -dzdy, np.ones_like(z)])
    n /= np.linalg.norm(n, axis=0)
    cos = np.tensordot(np.asarray(sun_enu), n, axes=1)
    return e_lux * np.clip(cos, 0.0, None)  # 0 lux on the far side (floored in log10)


def _rgb(path):
    with PIL_Image.open(path) as im:
        return np.asarray(im.convert("RGB")).astype(np.float64)


def _n_colours(a):
    return np.unique(a.reshape(-1, 3).astype(np.uint8), axis=0).shape[0]


def _assert_terrain_drawn(a):
    """The middle of the picture holds the terrain: many colours, and rows that vary
    (the background gradient is uniform along each row)."""
    h, w = a.shape[:2]
    mid = a[int(0.3 * h):int(0.85 * h), int(0.15 * w):int(0.8 * w)]
    assert _n_colours(mid) >= MIN_COLOURS
    assert mid.mean(axis=2).std(axis=1).mean() > 2 * MIN_STD


def _render(tmp_path, name, lux=None, sun=(0.6, -0.5, 0.62), moon=None, z=None, **kw):
    x, y, hill = _hill()
    z = hill if z is None else z
    sun_enu = tuple(np.asarray(sun) / np.linalg.norm(sun))
    if lux is None:
        lux = _lambert_lux(x, y, z, sun_enu)
    return pr.render_preview(
        z, lux, x=x, y=y, crs_is_geographic=False, lat0_deg=46.0, sun_enu=sun_enu,
        moon_enu=moon, title="hill 2026-06-21 06:00 UTC | Sun alt +40.0°",
        path=tmp_path / name, window_size=WINDOW, **kw)


def test_render_preview_is_not_blank(tmp_path):
    out = _render(tmp_path, "hill.png")
    assert out == tmp_path / "hill.png" and out.is_file()
    a = _rgb(out)
    assert a.shape == (WINDOW[1], WINDOW[0], 3)
    assert _n_colours(a) >= MIN_COLOURS
    assert a.std() > MIN_STD
    _assert_terrain_drawn(a)
    # no temp file left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hill.png"]


def test_colour_bar_runs_through_its_colours(tmp_path):
    a = _rgb(_render(tmp_path, "hill.png"))
    w, h = WINDOW
    # the bar sits right of the terrain, x in about [0.88, 0.93] w, 0.16 to 0.78 h from the
    # bottom: find the column of that region that is brightest at the top, darkest at the
    # bottom (the background gradient and the tick labels are not)
    band = a[int(0.25 * h):int(0.81 * h), int(0.85 * w):int(0.95 * w)]
    lum = band.mean(axis=2)
    n10 = lum.shape[0] // 10
    drop = lum[:n10].mean(axis=0) - lum[-n10:].mean(axis=0)
    j = int(np.argmax(drop))
    col, lcol = band[:, j], lum[:, j]
    assert drop[j] > 150.0  # from pale yellow (inferno top) to near black
    assert _n_colours(col[None]) >= MIN_COLOURS
    # brightness falls monotonically down the bar (a colour ramp, not terrain or text)
    smooth = np.convolve(lcol, np.ones(5) / 5, mode="valid")
    assert np.mean(np.diff(smooth) <= 0.5) > 0.9


def test_changing_lux_changes_picture(tmp_path):
    clim = (-4.0, 5.0)
    a = _rgb(_render(tmp_path, "east.png", sun=(0.6, -0.2, 0.6), clim=clim))
    b = _rgb(_render(tmp_path, "west.png", sun=(-0.6, -0.2, 0.6), clim=clim))
    x, y, z = _hill()
    flat = _rgb(_render(tmp_path, "flat.png", lux=np.full_like(z, 100.0), clim=clim))
    w, h = WINDOW
    region = (slice(int(0.2 * h), int(0.9 * h)), slice(int(0.05 * w), int(0.8 * w)))
    assert np.abs(a[region] - b[region]).mean() > MIN_CHANGE
    assert np.abs(a[region] - flat[region]).mean() > MIN_CHANGE
    # the same input gives the same picture (the test above is not noise)
    a2 = _rgb(_render(tmp_path, "east2.png", sun=(0.6, -0.2, 0.6), clim=clim))
    assert np.abs(a[region] - a2[region]).mean() < 0.5


def test_nodata_and_zero_lux_and_sources(tmp_path):
    x, y, z = _hill()
    z = z.copy()
    z[10:25, 5:30] = np.nan            # nodata elevation: hidden
    lux = _lambert_lux(x, y, np.nan_to_num(z, nan=400.0), (0.5, 0.5, 0.707))
    lux[30:40, 40:60] = np.nan        # nodata lux: grey
    lux[:, :10] = 0.0                 # 0 lux: floored, no -inf
    moon_below = pr.enu_from_altaz(-12.0, 250.0)
    a = _rgb(_render(tmp_path, "nan.png", lux=lux, moon=moon_below, z=z))
    assert _n_colours(a) >= MIN_COLOURS
    _assert_terrain_drawn(a)
    b = _rgb(_render(tmp_path, "nan_nomoon.png", lux=lux, moon=None, z=z))
    # the below-horizon note is drawn top-left, under the title
    w, h = WINDOW
    note = (slice(int(0.05 * h), int(0.2 * h)), slice(0, int(0.45 * w)))
    assert np.abs(a[note] - b[note]).mean() > 0.5
    # a Moon above the horizon adds an arrow
    c = _rgb(_render(tmp_path, "moon_up.png", lux=lux, moon=pr.enu_from_altaz(45.0, 250.0), z=z))
    assert np.abs(c - b).mean() > 0.3


def test_nodata_cells_are_hidden(tmp_path, monkeypatch):
    """Seen from straight above, a nodata block is a hole: the background shows through."""
    monkeypatch.setattr(pr, "CAMERA_AZIMUTH_DEG", 180.0)
    monkeypatch.setattr(pr, "CAMERA_ELEVATION_DEG", 89.0)
    x, y, z = _hill()
    lux = np.full_like(z, 1.0e5)  # all pale yellow
    full = _rgb(_render(tmp_path, "full.png", lux=lux, sun=(0, 0, 1), clim=(-4.0, 5.0)))
    zh = z.copy()
    zh[5:25, 5:35] = np.nan  # away from the summit, so the framing does not change
    hole = _rgb(_render(tmp_path, "hole.png", lux=lux, sun=(0, 0, 1), clim=(-4.0, 5.0), z=zh))
    changed = np.abs(hole - full).mean(axis=2) > 40.0
    # the hole (20 x 30 of 60 x 80 cells, 12.5 %, less its rim) shows the blue-grey background
    frac = changed.mean() / (np.abs(full - full[5, 5]).mean(axis=2) > 40.0).mean()
    assert 0.04 < frac < 0.2
    bg = hole[changed]
    assert (bg[:, 2] > bg[:, 0]).mean() > 0.9  # bluish, not the yellow terrain


def test_geographic_grid_is_decimated(tmp_path):
    nx, ny = 500, 400
    lon = 8.0 + (np.arange(nx) + 0.5) / 1200.0
    lat = 47.0 - (np.arange(ny) + 0.5) / 1200.0
    xx, yy = np.meshgrid(lon - lon.mean(), lat - lat.mean())
    z = 1500.0 + 800.0 * np.cos(xx * 40.0) * np.cos(yy * 55.0)
    sun = pr.enu_from_altaz(30.0, 135.0)
    lux = 1e5 * np.clip(np.cos(xx * 40.0 + 1.0), 0, None) + 1.0
    assert pr.stride_for(ny, nx, 20_000) == 4
    assert math.ceil(ny / 4) * math.ceil(nx / 4) <= 20_000
    out = pr.render_preview(z, lux, x=lon, y=lat, crs_is_geographic=True, lat0_deg=46.8,
                            sun_enu=sun, moon_enu=None, title="geo", path=tmp_path / "g.png",
                            window_size=WINDOW, max_cells=20_000)
    a = _rgb(out)
    assert _n_colours(a) >= MIN_COLOURS and a.std() > MIN_STD
    _assert_terrain_drawn(a)


def test_helpers():
    assert pr.enu_from_altaz(0.0, 90.0) == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    assert pr.enu_from_altaz(90.0, 0.0) == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)
    assert pr.enu_from_altaz(30.0, 180.0) == pytest.approx(
        (0.0, -math.cos(math.radians(30)), 0.5), abs=1e-12)
    assert pr.enu_from_altaz(float("nan"), 10.0) is None
    v = pr.log_lux(np.array([0.0, 1e-9, 1.0, 1e5, np.nan]))
    assert v[:4] == pytest.approx([-4.0, -4.0, 0.0, 5.0])
    assert np.isnan(v[4])
    assert pr.auto_clim(np.array([2.0, 2.0]), decades=False) == (1.5, 2.5)
    assert pr.auto_clim(np.array([2.0, 2.0])) == (1.0, 3.0)
    assert pr.auto_clim(np.array([-4.0, 3.2, np.nan])) == (-4.0, 4.0)
    assert pr.stride_for(1201, 1201, 400_000) == 2
    assert pr.stride_for(10, 10, 400_000) == 1


def test_bad_inputs(tmp_path):
    x, y, z = _hill()
    lux = np.ones_like(z)
    kw = dict(x=x, y=y, crs_is_geographic=False, lat0_deg=0.0, title="t", window_size=WINDOW)
    with pytest.raises(InputError, match="lux must have the shape"):
        pr.render_preview(z, lux[:-1], path=tmp_path / "a.png", **kw)
    with pytest.raises(InputError, match="all nodata"):
        pr.render_preview(np.full_like(z, np.nan), lux, path=tmp_path / "a.png", **kw)
    with pytest.raises(InputError, match="x must have"):
        pr.render_preview(z, lux, path=tmp_path / "a.png", **{**kw, "x": x[:-1]})
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError):
        pr.render_preview(z, lux, path=blocker / "a.png", **kw)


def _tiles(tmp_path, n, size=(64, 48)):
    paths = []
    for i in range(n):
        p = tmp_path / f"tile{i}.png"
        PIL_Image.fromarray(np.full((size[1], size[0], 3), 20 * i, np.uint8)).save(p)
        paths.append(p)
    return paths


def test_contact_sheet_is_a_grid(tmp_path):
    tiles = _tiles(tmp_path, 5)
    s = pr.contact_sheet(tiles, tmp_path / "sheet.png", columns=3, labels=list("abcde"))
    with PIL_Image.open(s) as im:
        assert im.size == (3 * 64, 2 * 48)
    a = _rgb(s)
    # tile 4 sits in row 1, column 1; away from its label it keeps its colour
    assert a[48 + 5, 64 + 50] == pytest.approx([80, 80, 80])
    assert a[5, 64 + 5] == pytest.approx([20, 20, 20])
    s2 = pr.contact_sheet(tiles, tmp_path / "sheet2.png")  # default: ceil(sqrt(5)) = 3 columns
    with PIL_Image.open(s2) as im:
        assert im.size == (3 * 64, 2 * 48)
    s3 = pr.contact_sheet(tiles[:4], tmp_path / "sheet3.png", scale=0.5, label=list("abcd"))
    with PIL_Image.open(s3) as im:
        assert im.size == (2 * 32, 2 * 24)
    with pytest.raises(InputError, match="one entry per picture"):
        pr.contact_sheet(tiles, tmp_path / "x.png", labels=["a"])
    with pytest.raises(InputError):
        pr.contact_sheet([], tmp_path / "x.png")


def test_animated_gif(tmp_path):
    tiles = _tiles(tmp_path, 3)
    g = pr.animated_gif(tiles, tmp_path / "anim.gif", fps=4)
    with PIL_Image.open(g) as im:
        assert im.n_frames == 3 and im.size == (64, 48)
        assert im.info.get("duration") == 250


def _synthetic_stack(n_times=3, nx=40, ny=30):
    import xarray as xr

    x, y, z = _hill(nx, ny)
    lon = 8.0 + (np.arange(nx) + 0.5) / 1200.0
    lat = 46.5 - (np.arange(ny) + 0.5) / 1200.0
    times = np.array(["2026-06-21T06:00", "2026-06-21T12:00", "2026-06-21T22:00"],
                     dtype="datetime64[ns]")[:n_times]
    sun_alt = np.array([20.0, 66.0, -15.0])[:n_times]
    sun_az = np.array([80.0, 180.0, 320.0])[:n_times]
    moon_alt = np.array([-5.0, 10.0, 35.0])[:n_times]
    moon_az = np.array([200.0, 240.0, 150.0])[:n_times]
    lux = np.stack([_lambert_lux(x, y, z, pr.enu_from_altaz(a, b)) if a > 0   # Sun
                    else _lambert_lux(x, y, z, pr.enu_from_altaz(ma, mb), e_lux=0.1)  # Moon
                    for a, b, ma, mb in zip(sun_alt, sun_az, moon_alt, moon_az)])
    from pyproj import CRS

    ds = xr.Dataset(
        {"total.lux": (("time", "y", "x"), lux.astype(np.float32)),
         "elevation": (("y", "x"), z.astype(np.float32))},
        coords={"time": times, "x": lon, "y": lat,
                "sun_altitude_deg": ("time", sun_alt), "sun_azimuth_deg": ("time", sun_az),
                "moon_altitude_deg": ("time", moon_alt), "moon_azimuth_deg": ("time", moon_az),
                "spatial_ref": ((), 0, {"crs_wkt": CRS.from_epsg(4326).to_wkt()})},
        attrs={"name": "synth"})
    return ds


def test_preview_stack_from_dataset(tmp_path):
    ds = _synthetic_stack()
    out = ps.preview_stack(ds, tmp_path / "prev",
                           times=["2026-06-21T06:10Z", "2026-06-21T22:00:00+00:00"],
                           window_size=WINDOW)
    names = [p.name for p in out]
    assert names == ["synth_20260621T060000Z.png", "synth_20260621T220000Z.png",
                     "synth_contact_sheet.png"]
    for p in out[:2]:
        a = _rgb(p)
        assert a.shape == (WINDOW[1], WINDOW[0], 3) and _n_colours(a) >= MIN_COLOURS
        _assert_terrain_drawn(a)
    with PIL_Image.open(out[2]) as im:  # 2 tiles, half size, side by side
        assert im.size == (2 * WINDOW[0] // 2, WINDOW[1] // 2)
    # day (1e5 lux) and night (0.1 lux) frames share one colour range: same colour bar
    w, h = WINDOW
    bars = [_rgb(p)[int(0.2 * h):int(0.85 * h), int(0.86 * w):] for p in out[:2]]
    assert np.abs(bars[0] - bars[1]).mean() < 0.2  # per-frame ranges differ by ~0.7
    gif = ps.preview_stack(ds, tmp_path / "gif", window_size=(128, 96), gif=True)
    assert [p.suffix for p in gif] == [".png"] * 3 + [".png", ".gif"]
    with pytest.raises(InputError, match=r"available times: 2026-06-21T06:00:00Z, "
                                         r"2026-06-21T12:00:00Z, 2026-06-21T22:00:00Z"):
        ps.preview_stack(ds, tmp_path / "prev", times=["2026-06-25T00:00Z"], window_size=WINDOW)
    with pytest.raises(InputError, match="not an ISO 8601"):
        ps.preview_stack(ds, tmp_path / "prev", times=["noon"], window_size=WINDOW)
    with pytest.raises(InputError, match="no 'nope.lux' variable"):
        ps.preview_stack(ds, tmp_path / "prev", lux_var="nope.lux")


def test_select_times_nearest():
    st = np.array(["2026-01-01T00:00", "2026-01-01T01:00", "2026-01-01T03:00"], "datetime64[ns]")
    assert ps.select_times(st, None) == [0, 1, 2]
    got = ps.select_times(st, ["2026-01-01T00:29Z", "2026-01-01T02:50", "2026-01-01T00:00"])
    assert got == [0, 2]
    # tolerance is half the smallest spacing (30 min)
    with pytest.raises(InputError, match="available times"):
        ps.select_times(st, ["2026-01-01T03:31Z"])
    # an offset is converted to UTC
    assert ps.select_times(st, ["2026-01-01T02:00+01:00"]) == [1]


def test_cli_preview(tmp_path, monkeypatch, capsys):
    from geoillum.cli import build_parser, main

    args = build_parser().parse_args(
        ["preview", "s.exr", "--time", "2026-06-21T12:00Z", "--time", "2026-06-21T06:00Z",
         "--exaggeration", "3"])
    assert args.times == ["2026-06-21T12:00Z", "2026-06-21T06:00Z"]
    assert args.exaggeration == 3.0 and args.out is None
    assert args.func.__module__ == "geoillum.cli.preview"

    ds = _synthetic_stack(n_times=2)
    stack = tmp_path / "alps.exr"
    stack.write_bytes(b"")
    seen = []

    def fake_open_stack(path):
        seen.append(pathlib.Path(path))
        return ds

    monkeypatch.setattr(geoillum, "open_stack", fake_open_stack, raising=False)
    rc = main(["preview", str(stack), "--time", "2026-06-21T12:00Z"])
    assert rc == 0 and seen == [stack]
    outdir = tmp_path / "alps_previews"
    assert [p.name for p in outdir.iterdir()] == ["alps_20260621T120000Z.png"]
    assert str(outdir / "alps_20260621T120000Z.png") in capsys.readouterr().out
    rc = main(["preview", str(stack), "--time", "2027-01-01T00:00Z"])
    assert rc == 2
    assert "available times: 2026-06-21T06:00:00Z, 2026-06-21T12:00:00Z" in capsys.readouterr().err


def test_real_dem_preview(tmp_path, shared_dem):
    rasterio = pytest.importorskip("rasterio")
    path = shared_dem("N46E008.tif")
    col0, row0, nx, ny = 300, 300, 400, 300  # a 400 x 300 crop of the Alps
    with rasterio.open(path) as src:
        z = src.read(1, window=rasterio.windows.Window(col0, row0, nx, ny)).astype(np.float64)
        if src.nodata is not None:
            z[z == src.nodata] = np.nan
        t = src.transform
    lon = t.c + t.a * (col0 + np.arange(nx) + 0.5)
    lat = t.f + t.e * (row0 + np.arange(ny) + 0.5)
    lat0 = float(lat.mean())
    dx = abs(t.a) * math.cos(math.radians(lat0)) * pr.M_PER_DEG_LON
    dy = abs(t.e) * pr.M_PER_DEG_LAT
    dzdy, dzdx = np.gradient(z, -dy, dx)
    n = np.stack([-dzdx, -dzdy, np.ones_like(z)])
    n /= np.linalg.norm(n, axis=0)
    sun = pr.enu_from_altaz(30.0, 135.0)
    lux = 1e5 * np.clip(np.tensordot(np.asarray(sun), n, axes=1), 0, None)
    out = pr.render_preview(z, lux, x=lon, y=lat, crs_is_geographic=True, lat0_deg=lat0,
                            sun_enu=sun, moon_enu=pr.enu_from_altaz(20.0, 250.0),
                            title="N46E008 crop | Sun alt +30.0° | Moon alt +20.0°",
                            path=tmp_path / "n46.png", window_size=WINDOW)
    a = _rgb(out)
    assert a.shape == (WINDOW[1], WINDOW[0], 3)
    assert _n_colours(a) >= 200 and a.std() > MIN_STD
    _assert_terrain_drawn(a)
