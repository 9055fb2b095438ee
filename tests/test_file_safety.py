"""The file-safety rule (issue 12): geoillum replaces only what it wrote, for the same config,
and never an input — refused before any work, exit 2, the key and the path named, every byte
of every file in the folder unchanged.  The DEMs are made here (no ../shared needed)."""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys

import pytest

from geoillum.cli import main

from badfiles import digests, make_dem, write_cfg


def refused(capsys, folder, argv, *needles):
    """Run the CLI; assert exit 2, each needle in stderr, no traceback, no file touched."""
    before = digests(folder)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err
    assert digests(folder) == before
    return err


@pytest.fixture()
def site(tmp_path):
    make_dem(tmp_path / "dem.tif")
    return tmp_path


def run_ok(cfg, capsys):
    code = main(["run", str(cfg), "--no-progress"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return out.out


# ----------------------------------------------------------------------------- inputs
@pytest.mark.parametrize("key, value, what", [
    ("netcdf", "dem.tif", "the DEM of this run"),
    ("netcdf", "run.yaml", "the config file of this run"),
    ("zarr", "dem.tif", "the DEM of this run"),
    ("geotiff", "dem.tif", "is a file, not a folder"),  # config validation already says so
])
def test_an_export_onto_an_input_is_refused(site, capsys, key, value, what):
    cfg = write_cfg(site, output=f"path: out/stack.exr\n{key}: {value}\noverwrite: true")
    refused(capsys, site, ["run", str(cfg)], f"output.{key} (line", what)
    assert not (site / "out").exists()


def test_the_stack_onto_the_albedo_raster_is_refused_even_with_overwrite(site, capsys):
    make_dem(site / "albedo.exr.tif", value=0.3)
    (site / "albedo.exr").symlink_to(site / "albedo.exr.tif")  # the same file under another name
    cfg = write_cfg(site, scene="{preset: undeger2009, surface: {albedo: albedo.exr.tif}}",
                    output="path: albedo.exr\noverwrite: true")
    refused(capsys, site, ["run", str(cfg)], "output.path (line", "the albedo raster")


def test_a_zarr_store_holding_the_dem_is_refused(site, capsys):
    store = site / "store.zarr"
    store.mkdir()
    make_dem(store / "dem.tif")
    cfg = write_cfg(site, dem="store.zarr/dem.tif", output="path: out/stack.exr\nzarr: store.zarr\noverwrite: true")
    refused(capsys, site, ["run", str(cfg)], "output.zarr", "a folder that holds the DEM")


def test_a_gdal_sidecar_of_the_dem_is_an_input(tmp_path, capsys):
    """An ESRI ASCII grid's .prj is read with it: an export onto it is refused."""
    (tmp_path / "dem.asc").write_text("ncols 4\nnrows 4\nxllcorner 8\nyllcorner 46\ncellsize 0.001\n"
                                      "NODATA_value -9999\n" + "1 2 3 4\n" * 4)
    from pyproj import CRS

    (tmp_path / "dem.prj").write_text(CRS.from_epsg(4326).to_wkt("WKT1_ESRI"))
    cfg = write_cfg(tmp_path, dem="dem.asc", output="path: out/stack.exr\nnetcdf: dem.prj")
    refused(capsys, tmp_path, ["run", str(cfg)], "output.netcdf", "the DEM of this run")


# ----------------------------------------------------------------------------- foreign files
def test_an_exr_another_tool_wrote_is_not_replaced(site, capsys):
    import OpenImageIO as oiio

    (site / "out").mkdir()
    buf = oiio.ImageBuf(oiio.ImageSpec(8, 8, 3, "float"))
    assert buf.write(str(site / "out" / "stack.exr"))
    cfg = write_cfg(site, output="path: out/stack.exr\noverwrite: true")
    refused(capsys, site, ["run", str(cfg)], "output.path (line", "is not a geoillum EXR output",
            "without geoillum metadata")


@pytest.mark.parametrize("key, name, make", [
    ("zarr", "out.zarr", lambda p: make_dem(p)),                       # a GeoTIFF named like a store
    ("zarr", "out.zarr", lambda p: (p.mkdir(), (p / "notes.txt").write_text("mine"))),  # a user folder
    ("netcdf", "out.nc", lambda p: p.write_bytes(b"CDF\x01 not really")),
    ("netcdf", "out.nc", lambda p: p.mkdir()),
    ("path", "out.exr", lambda p: p.write_text("my notes")),
])
def test_a_foreign_file_at_an_export_path_is_not_replaced(site, capsys, key, name, make):
    make(site / name)
    cfg = write_cfg(site, output=f"path: stack.exr\n{key}: {name}" if key != "path" else f"path: {name}")
    refused(capsys, site, ["run", str(cfg)], f"output.{key} (line", "geoillum replaces only its own outputs")


def test_a_user_file_in_the_geotiff_folder_with_a_geoillum_name_is_kept(site, capsys):
    gt = site / "gt"
    gt.mkdir()
    make_dem(gt / "stack_total.lux_2026-06-21T10-00-00Z.tif")  # the user's own GeoTIFF, no geoillum tags
    cfg = write_cfg(site, output="path: out/stack.exr\ngeotiff: gt")
    refused(capsys, site, ["run", str(cfg)], "output.geotiff (line", "stack_total.lux_2026-06-21T10-00-00Z.tif")


def test_a_user_picture_in_the_previews_folder_is_kept(site, capsys):
    pv = site / "out" / "stack_previews"
    pv.mkdir(parents=True)
    from PIL import Image

    Image.new("RGB", (4, 4)).save(pv / "2026-06-21T10-00-00Z.png")
    cfg = write_cfg(site, output="path: out/stack.exr\npreviews: true")
    refused(capsys, site, ["run", str(cfg)], "output.previews (line", "is not a geoillum picture")


# ----------------------------------------------------------------------------- other configs
def test_another_configs_stack_is_never_replaced(site, capsys):
    a = write_cfg(site, "a.yaml", output="path: out/stack.exr\nnetcdf: true")
    run_ok(a, capsys)
    b = write_cfg(site, "b.yaml", output="path: out/stack.exr", times="[2026-06-21T12:00:00Z]")
    err = refused(capsys, site, ["run", str(b)], "output.path (line", f"for the config {str(a)!r}")
    assert str(b) in err
    b.write_text(b.read_text() + "  overwrite: true\n")
    refused(capsys, site, ["run", str(b)], "output.path (line")
    c = write_cfg(site, "c.yaml", output="path: out/other.exr\nnetcdf: out/stack.nc")  # a's NetCDF
    refused(capsys, site, ["run", str(c)], "output.netcdf (line", f"for the config {str(a)!r}")


def test_the_same_config_changed_recomputes_and_says_so(site, capsys):
    cfg = write_cfg(site, output="path: out/stack.exr")
    first = run_ok(cfg, capsys)
    assert "created the output folder" in first
    again = run_ok(cfg, capsys)
    assert "up to date" in again
    cfg.write_text(cfg.read_text().replace("preset: undeger2009", "preset: planning"))
    changed = run_ok(cfg, capsys)
    assert "written by this config with other settings" in changed
    import geoillum

    scene = geoillum.open_stack(site / "out" / "stack.exr").attrs["scene"]
    assert '"preset": "planning"' in scene


def test_outputs_record_the_config_that_wrote_them(site, capsys):
    from geoillum.io import safety

    cfg = write_cfg(site, output="path: out/stack.exr\nnetcdf: true\nzarr: true\ngeotiff: true")
    run_ok(cfg, capsys)
    me = str(cfg.resolve())
    for kind, p in [("exr", site / "out/stack.exr"), ("netcdf", site / "out/stack.nc"),
                    ("zarr", site / "out/stack.zarr"),
                    ("geotiff", next((site / "out/stack_geotiff").glob("*.tif")))]:
        own = safety.owner_of(safety.Target("k", p, kind))
        assert own.geoillum and own.config == me, (kind, own)


# ----------------------------------------------------------------------------- folders
def test_no_new_folder_at_the_filesystem_root(site, capsys):
    cfg = write_cfg(site, output="path: /nonexistent_geoillum_dir/sub/out.exr")
    refused(capsys, site, ["run", str(cfg)], "output.path", "/nonexistent_geoillum_dir", "filesystem root")
    assert not pathlib.Path("/nonexistent_geoillum_dir").exists()


def test_an_uncreatable_folder_is_an_error_naming_the_key(site, capsys):
    cfg = write_cfg(site, output="path: /proc/geoillum_no/out.exr")
    refused(capsys, site, ["run", str(cfg)], "output.path", "/proc/geoillum_no", "cannot create the folder")


def test_a_file_where_the_geotiff_folder_goes_is_refused(site, capsys):
    (site / "gt").write_text("a file, not a folder")
    cfg = write_cfg(site, output="path: out/stack.exr\ngeotiff: gt")
    refused(capsys, site, ["run", str(cfg)], "output.geotiff (line", "not a folder")


# ----------------------------------------------------------------------------- one run at a time
def test_a_second_run_on_the_same_outputs_is_refused_while_the_first_holds_them(site, capsys):
    from geoillum.config import load_config
    from geoillum.io import safety

    cfg = write_cfg(site, output="path: out/stack.exr")
    (site / "out").mkdir()
    lock = safety.RunLock(load_config(cfg)).acquire()
    try:
        err = refused(capsys, site, ["run", str(cfg)], "another geoillum run", f"(process {os.getpid()})")
        assert ".stack.exr.lock" in err
    finally:
        lock.release()
    assert not list((site / "out").glob(".*.lock"))
    run_ok(cfg, capsys)  # released: the run goes ahead


def test_a_killed_run_leaves_no_stuck_lock(site, capsys):
    cfg = write_cfg(site, output="path: out/stack.exr")
    (site / "out").mkdir()
    code = ("import sys, time; from geoillum.config import load_config; from geoillum.io import safety; "
            "safety.RunLock(load_config(sys.argv[1])).acquire(); print('locked', flush=True); time.sleep(600)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(cfg)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        refused(capsys, site, ["run", str(cfg)], "another geoillum run")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        proc.kill()
    assert (site / "out" / ".stack.exr.lock").exists()  # the dead run's file stays, its flock is gone
    run_ok(cfg, capsys)
    assert not (site / "out" / ".stack.exr.lock").exists()


# ----------------------------------------------------------------------------- geoillum preview
def test_preview_does_not_replace_a_foreign_picture(site, capsys):
    cfg = write_cfg(site, output="path: out/stack.exr", times="[2026-06-21T10:00:00Z]")
    run_ok(cfg, capsys)
    pv = site / "pics"
    pv.mkdir()
    from PIL import Image

    Image.new("RGB", (4, 4)).save(pv / "stack_20260621T100000Z.png")
    mine = [p.name for p in pv.iterdir()]
    err = refused(capsys, site, ["preview", str(site / "out" / "stack.exr"), "--out", str(pv)], "--out")
    assert "is not a geoillum picture" in err and mine[0] in err
