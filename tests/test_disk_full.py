"""A disk that fills up (issue 12): a clear error naming the path and the space needed, nothing partial
left, and a rerun (once there is room) that resumes and gives the same bits.

Real full disks: each test mounts its own small tmpfs (root with CAP_SYS_ADMIN; skipped with the
reason otherwise), fills it to the byte with a filler file where it needs to, and unmounts it in
the fixture's teardown.  The writers' libraries report a full disk each in their own way
(OpenImageIO returns False without errno, or nothing at all when the last flush fails; netCDF4
raises RuntimeError("NetCDF: HDF error"); GDAL "Write failed", or nothing when the failure is at
close): every one must end as an OutputError naming the file.
"""
from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import textwrap

import numpy as np
import pytest

import geoillum
from geoillum.pipeline import job
from geoillum.cli import main
from geoillum.config import load_config
from geoillum.errors import OutputError
from badfiles import assert_same_pixels

PAGE = 4096
N = 160  # a 160×160 float32 raster of noise: ~100 kB per channel, incompressible


class Disk:
    """A tmpfs at ``path``: :meth:`resize` it, or :meth:`leave_free` exactly so many bytes."""

    def __init__(self, path: pathlib.Path):
        self.path = path
        self.filler = path / "filler"

    def free(self) -> int:
        st = os.statvfs(self.path)
        return st.f_bavail * st.f_frsize

    def resize(self, size: int) -> None:
        _mount(["-o", f"remount,size={_pages(size)}", str(self.path)])

    def leave_free(self, n: int) -> None:
        """Grow or shrink the filler file until exactly ``n`` bytes (a multiple of a page) are free."""
        if self.filler.exists():
            self.filler.unlink()
        with open(self.filler, "wb") as f:
            f.write(b"\0" * (self.free() - n))
        assert self.free() == n

    def files(self) -> list[str]:
        """Everything on the disk but the filler (hidden files included)."""
        return sorted(str(p.relative_to(self.path)) for p in self.path.rglob("*") if p != self.filler)


def _pages(n: int) -> int:
    return -(-int(n) // PAGE) * PAGE


def _mount(args) -> subprocess.CompletedProcess:
    return subprocess.run(["mount", *args], capture_output=True, text=True)


@pytest.fixture
def disk(tmp_path):
    """A 4 MB tmpfs of this test's own, unmounted afterwards."""
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and the mount command (a real full disk)")
    d = tmp_path / "disk"
    d.mkdir()
    r = _mount(["-t", "tmpfs", "-o", f"size={4 << 20}", "tmpfs", str(d)])
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()}): a container without CAP_SYS_ADMIN?")
    try:
        yield Disk(d)
    finally:
        if subprocess.run(["umount", str(d)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(d)], capture_output=True)  # a file still open: detach it


# ------------------------------------------------------------------------------ each writer
def _georef():
    from pyproj import CRS

    from geoillum.io.georef import Georef

    return Georef(crs_wkt=CRS.from_epsg(4326).to_wkt(), geotransform=(8.0, 1e-3, 0.0, 46.0, 0.0, -1e-3),
                  width=N, height=N)


def _noise(k=3, seed=0):
    rng = np.random.default_rng(seed)
    return {f"c{i}": rng.random((N, N)).astype(np.float32) for i in range(k)}


def _exr_part(path, scratch):
    from geoillum.io.exr import write_part_file

    write_part_file(path, "terrain", _noise(), georef=_georef())


def _parts(folder):
    from geoillum.io.exr import write_part_file

    folder.mkdir(exist_ok=True)
    return [write_part_file(folder / f"p{i}.exr", f"p{i}", _noise(seed=i), georef=_georef()) for i in range(2)]


def _assemble_raw(path, scratch):  # the parts on a normal disk, the stack on the full one
    from geoillum.io.exr import assemble_multipart

    assemble_multipart(path, _parts(scratch / "parts"))


def _assemble_oiio(path, scratch):  # another compression: each part decoded and re-encoded by OpenImageIO
    from geoillum.io.exr import assemble_multipart

    assemble_multipart(path, _parts(scratch / "parts"), compression="piz")


def _netcdf(path, scratch):
    from geoillum.io.gis import NetCDFAppender

    with NetCDFAppender(path, georef=_georef(), static={"elevation": _noise(1)["c0"]}) as app:
        for k in range(3):
            app.append(np.datetime64("2026-12-14T22:00") + k, _noise(2, seed=k))


def _zarr(path, scratch):
    from geoillum.io.gis import ZarrAppender

    with ZarrAppender(path, georef=_georef(), static={"elevation": _noise(1)["c0"]}) as app:
        for k in range(3):
            app.append(np.datetime64("2026-12-14T22:00") + k, _noise(2, seed=k))


def _geotiff(path, scratch):
    from geoillum.io.gis import write_geotiff

    write_geotiff(path, _noise(1)["c0"], georef=_georef())


def _npz(path, scratch):
    from geoillum.distributed.tasks import save_npz

    save_npz(path, {**_noise(), "__done__": np.ones(1)})


WRITERS = {"exr part": (_exr_part, "a.exr"), "exr stack (chunks copied)": (_assemble_raw, "s.exr"),
           "exr stack (re-encoded)": (_assemble_oiio, "s.exr"), "netcdf": (_netcdf, "a.nc"),
           "zarr": (_zarr, "a.zarr"), "geotiff": (_geotiff, "a.tif"), "distributed run-cache npz": (_npz, "a.npz")}


def _size(p: pathlib.Path) -> int:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) if p.is_dir() else p.stat().st_size


@pytest.mark.parametrize("writer", list(WRITERS))
@pytest.mark.parametrize("room", ["none", "all but the last page"])
def test_a_writer_on_a_full_disk_raises_an_output_error_naming_the_file_and_leaves_nothing(tmp_path, disk, writer,
                                                                                          room):
    """``all but the last page``: the write fails only in its last flush, which OpenImageIO (EXR)
    and GDAL (GeoTIFF) do not report: the file is checked before it may take the final name."""
    write, name = WRITERS[writer]
    (tmp_path / "normal").mkdir()
    write(tmp_path / "normal" / name, tmp_path)  # the size it takes on a normal disk
    size = _size(tmp_path / "normal" / name)
    out = disk.path / "out"
    out.mkdir()
    old = out / name
    if old.suffix != ".zarr":
        old.write_bytes(b"the previous output")  # a full disk must not replace it
    disk.leave_free(0 if room == "none" else size // PAGE * PAGE)
    with pytest.raises(OutputError) as err:
        write(out / name, tmp_path)
    msg = str(err.value)
    assert repr(str(out / name)) in msg, msg  # names the final path, not the temp file
    assert "no space left on the device" in msg and "B free" in msg, msg
    assert err.value.no_space and err.value.path == str(out / name)
    left = disk.files()
    assert left == (["out", f"out/{name}"] if old.suffix != ".zarr" else ["out"]), left  # no temp file
    if old.suffix != ".zarr":
        assert old.read_bytes() == b"the previous output"


# ------------------------------------------------------------------------------ a whole run
TIMES = "{start: 2026-09-22T00:00:00Z, end: 2026-09-22T04:00:00Z, step: 10min}"  # 25 night timesteps


def _config(folder: pathlib.Path, out: pathlib.Path, times=TIMES) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "run.yaml"
    p.write_text(textwrap.dedent(f"""\
        dem: {{path: builtin:jacksboro, bbox: [-84.3, 36.55, -84.2, 36.65]}}
        times: {times}
        scene: {{preset: planning}}
        output:
          path: {out}
        """))
    return p


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same run on a normal folder: its stack, and the size of that stack."""
    d = tmp_path_factory.mktemp("reference")
    cfg = load_config(_config(d, d / "out" / "stack.exr"))
    job.run_job(cfg, progress=False)
    return d / "out" / "stack.exr"


def test_a_disk_full_mid_run_names_the_part_and_the_space_needed_and_the_rerun_resumes(tmp_path, disk, reference,
                                                                                      capsys):
    stack_b = reference.stat().st_size
    disk.resize(stack_b // 2)  # room for about half of the timestep parts
    out = disk.path / "out" / "stack.exr"
    cfg = _config(tmp_path / "cfg", out)
    assert main(["run", str(cfg), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "this is a bug" not in err
    assert "geoillum run: error: the disk is full: cannot write EXR" in err, err
    assert "/out/.stack.exr." in err and ".parts/stack_2026-09-22T" in err  # the part it was writing
    assert "This run needs about" in err and "timestep part(s) left ×" in err and "free now" in err, err
    assert "run the same command again to resume" in err
    assert not out.exists()  # no partial stack
    assert not [f for f in disk.files() if ".tmp" in f], disk.files()
    cache = next((disk.path / "out").glob(".stack.exr.*.parts"))
    done = sorted(cache.glob("stack_*Z.exr"))
    assert 3 <= len(done) < 25, done  # the disk filled part way through
    disk.resize(3 * stack_b)
    assert main(["run", str(cfg), "--no-progress"]) == 0
    got = capsys.readouterr().out
    assert f"{25 - len(done)} timestep(s) computed, {len(done)} resumed" in got, got
    assert_same_pixels(out, reference)


def test_a_disk_full_while_the_stack_is_assembled_keeps_the_old_stack_and_every_part(tmp_path, disk, reference,
                                                                                    capsys):
    out = disk.path / "out" / "stack.exr"
    cfg = _config(tmp_path / "cfg", out, times="[2026-09-22T00:00:00Z, 2026-09-22T02:00:00Z]")
    disk.resize(8 << 20)
    assert main(["run", str(cfg), "--no-progress"]) == 0  # an earlier run's stack: two timesteps
    old = out.read_bytes()
    cfg = _config(tmp_path / "cfg", out)  # the same config, now 25 timesteps
    # room for the old stack and every part of the new run, not for the new stack beside them
    disk.resize(len(old) + reference.stat().st_size * 3 // 2)
    capsys.readouterr()
    assert main(["run", str(cfg), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"the disk is full: cannot write EXR {str(out)!r}" in err, err  # the stack, by its final name
    assert "0 timestep part(s) left" in err and "25 of 25 timestep(s) are finished" in err, err
    assert out.read_bytes() == old  # not replaced
    assert not [f for f in disk.files() if ".tmp" in f], disk.files()
    disk.resize(4 * reference.stat().st_size)
    assert main(["run", str(cfg), "--no-progress"]) == 0
    assert "0 timestep(s) computed, 25 resumed" in capsys.readouterr().out
    assert_same_pixels(out, reference)


def test_a_run_that_starts_on_a_full_disk_says_so_before_any_part(tmp_path, disk, reference, capsys):
    out = disk.path / "out" / "stack.exr"
    out.parent.mkdir()
    cfg = _config(tmp_path / "cfg", out)
    disk.leave_free(0)  # not a byte: the lock file's note and the terrain part cannot be written
    assert main(["run", str(cfg), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "this is a bug" not in err, err
    assert "the disk is full: cannot write EXR" in err and "stack_terrain.exr" in err, err
    assert "needs at most about" in err and "25 timestep part(s) left × ≤" in err and "uncompressed" in err, err
    assert not [f for f in disk.files() if ".tmp" in f or f.endswith(".exr")], disk.files()
    disk.filler.unlink()
    disk.resize(3 * reference.stat().st_size)
    assert main(["run", str(cfg), "--no-progress"]) == 0
    assert_same_pixels(out, reference)


def test_the_tiles_manifest_on_a_full_disk_is_an_output_error_and_the_old_one_stays(tmp_path, disk):
    out = disk.path / "out" / "stack.exr"
    p = _config(tmp_path / "cfg", out, times="[2026-09-22T00:00:00Z]")
    p.write_text(p.read_text() + "  tiles: {side_cells: 60}\n")
    cfg = load_config(p)
    job.run_job(cfg, progress=False)
    manifest = out.with_name("stack_tiles") / "manifest.json"
    old = manifest.read_bytes()
    js = job.start_job(cfg, job.Stages())
    try:
        disk.leave_free(0)
        with pytest.raises(OutputError) as err:
            js.tiles.write_manifest(version=geoillum.__version__, stack_path=out)
    finally:
        js.release()
    assert repr(str(manifest)) in str(err.value) and err.value.no_space, str(err.value)
    assert manifest.read_bytes() == old and not [f for f in disk.files() if ".tmp" in f]
