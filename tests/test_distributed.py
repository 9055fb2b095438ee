"""Tiled runs on dask.distributed (issue 7): bit-identical to in-process runs, seams, faults, resume.

The reference is always the in-process run of the same config (``geoillum.pipeline.job.run_job``);
the chunks are tiny (16×16 on a 64×80 crop of a real DEM), so most cells sit next to a seam.
"""
from __future__ import annotations

import pathlib
import textwrap

import numpy as np
import pytest

import geoillum
from geoillum import distributed
from geoillum.pipeline import job, tiling
from geoillum.cli import main
from geoillum.config import load_config
from geoillum.errors import InputError

pytest.importorskip("distributed")

CHUNK = 16
TIMES = "[2026-06-21T05:00:00Z, 2026-06-21T12:00:00Z, 2026-06-21T22:00:00Z]"  # low sun, noon, moon
SCENE = "{preset: undeger2009, terrain: {shadows: true, sky_view: true, sectors: 8, max_distance_km: 0.6}}"


@pytest.fixture(scope="module")
def crop_tif(tmp_path_factory, shared_dem):
    """A 64×80 GeoTIFF cut from N46E008 (steep Alpine relief, geographic grid, per-row dx)."""
    rasterio = pytest.importorskip("rasterio")
    from rasterio.windows import Window

    out = tmp_path_factory.mktemp("dem") / "crop.tif"
    with rasterio.open(shared_dem("N46E008.tif")) as src:
        win = Window(600, 500, 80, 64)
        z = src.read(1, window=win)
        prof = {**src.profile, "height": 64, "width": 80, "transform": src.window_transform(win),
                "driver": "GTiff", "tiled": False}
        prof.pop("blockxsize", None)
        prof.pop("blockysize", None)
        with rasterio.open(out, "w", **prof) as dst:
            dst.write(z, 1)
    return out


def _cfg(folder: pathlib.Path, dem, *, scene=SCENE, times=TIMES, name="stack.exr", extra=""):
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "run.yaml"
    p.write_text(textwrap.dedent(f"""\
        dem: {dem}
        times: {times}
        scene: {scene}
        output:
          path: {folder / "out" / name}
        """) + extra)
    return p


def _pixels(path):
    ds = geoillum.open_stack(path)
    return {k: np.asarray(ds[k].values) for k in ds.data_vars}, dict(ds.attrs)


def _assert_identical(a_path, b_path):
    (a, aa), (b, ba) = _pixels(a_path), _pixels(b_path)
    assert sorted(a) == sorted(b)
    bad = [k for k in a if not np.array_equal(a[k].view(np.uint32) if a[k].dtype == np.float32 else a[k],
                                              b[k].view(np.uint32) if b[k].dtype == np.float32 else b[k])]
    assert not bad, f"layers differ: {bad}"
    # the stack's own path, and its config file's (which the fingerprint covers): one config per run here
    for k in ("source", "config", "fingerprint"):
        aa.pop(k), ba.pop(k)
    assert aa == ba  # same scene, version, per-part headers
    return a


def _reference(tmp_path, dem, **kw):
    cfg = load_config(_cfg(tmp_path / "inproc", dem, **kw))
    job.run_job(cfg, progress=False)
    return cfg.output.path


# ------------------------------------------------------------------------------ geometry
def test_chunk_grid_covers_every_cell_once_and_halos_clip_at_the_edge():
    chunks = tiling.chunk_grid((64, 80), 16, 3)
    count = np.zeros((64, 80), int)
    for ch in chunks:
        count[ch.core.slices] += 1
        assert ch.read.r0 == max(0, ch.core.r0 - 3) and ch.read.c1 == min(80, ch.core.c1 + 3)
    assert (count == 1).all() and len(chunks) == 4 * 5
    ragged = tiling.chunk_grid((50, 33), 16, 1)
    assert ragged[-1].core == tiling.Window(48, 50, 32, 33)


def test_blocked_horizons_do_not_depend_on_the_window(crop_tif, monkeypatch):
    """Each cell's horizons come from its block: any window gets the same bits."""
    dem = job.load_dem(str(crop_tif))
    z = np.asarray(dem.values, dtype=np.float32)
    from geoillum.terrain import cell_geometry

    g = cell_geometry(dem)
    dx, dy = job.row_dx_m(np.asarray(g["dx_m"].values), 64), float(np.mean(g["dy_m"].values))
    kw = dict(dx_rows_m=dx, dy_m=dy, n_sectors=8, max_distance_m=600.0)
    read = lambda w: z[w.slices]  # noqa: E731
    # one block covering the DEM: exactly the unblocked kernel
    from geoillum.terrain import shadows as sh

    whole = tiling.horizon_angles_blocked(read, z.shape, tiling.Window(0, 64, 0, 80), block=512, **kw)
    assert np.array_equal(whole, sh.horizon_angles(z, dx_m=dx, dy_m=dy, n_sectors=8, max_distance_m=600.0),
                          equal_nan=True)
    full16 = tiling.horizon_angles_blocked(read, z.shape, tiling.Window(0, 64, 0, 80), block=16, **kw)
    for w in (tiling.Window(5, 37, 9, 61), tiling.Window(48, 64, 64, 80)):
        part = tiling.horizon_angles_blocked(read, z.shape, w, block=16, **kw)
        assert np.array_equal(part, full16[(slice(None),) + w.slices], equal_nan=True)
    # and the kernel itself is window-dependent: that is why there are blocks (the test can fail)
    sub = sh.horizon_angles(z[:40, :40], dx_m=dx[:40], dy_m=dy, n_sectors=8, max_distance_m=600.0)
    assert not np.array_equal(sub[:, :16, :16], whole[:, :16, :16])


# ------------------------------------------------------------------------------ same answer
def test_tiny_chunks_two_workers_bit_identical_with_seams(tmp_path, crop_tif, client, monkeypatch):
    """Shadows + sky view, horizon blocks as small as the chunks: every seam is a block seam."""
    monkeypatch.setattr(tiling, "HORIZON_BLOCK_CELLS", CHUNK)
    monkeypatch.setattr(tiling, "HORIZON_BLOCK_HALOS", 0)
    assert tiling.horizon_block_cells(12) == CHUNK
    ref = _reference(tmp_path, crop_tif)
    cfg = load_config(_cfg(tmp_path / "dist", crop_tif))
    s = distributed.run_distributed(cfg, scheduler=client, chunk=CHUNK, batch=2, progress=False)
    px = _assert_identical(ref, cfg.output.path)
    assert s.tasks["chunks"] == 20 and s.tasks["light_computed"] == 20 * 2 and s.tasks["terrain_computed"] == 20
    assert {"sun.shadow", "moon.shadow"} <= set(px) and np.nansum(px["sun.shadow"]) > 0  # real shadows
    assert len(client.scheduler_info()["workers"]) == 2
    assert not pathlib.Path(s.tasks["folder"]).exists()  # chunk files removed once the stack is written
    again = distributed.run_distributed(cfg, scheduler=client, chunk=CHUNK, batch=2, progress=False)
    assert getattr(again, "up_to_date", True) and again.tasks["light_computed"] == 0  # nothing resubmitted
    _assert_identical(ref, cfg.output.path)


def test_chunks_smaller_than_horizon_blocks_and_exports(tmp_path, crop_tif, client):
    """Default blocks (one per DEM here), ragged 24-cell chunks, NetCDF export and night summary."""
    assert tiling.horizon_block_cells(12) == 512  # > the 64×80 DEM: one block
    extra = "  netcdf: true\n  summary: {enabled: true}\n"
    ref = _reference(tmp_path, crop_tif, extra=extra)
    cfg = load_config(_cfg(tmp_path / "dist", crop_tif, extra=extra))
    distributed.run_distributed(cfg, scheduler=client, chunk=24, batch=3, progress=False)
    _assert_identical(ref, cfg.output.path)
    import xarray as xr

    with xr.open_dataset(pathlib.Path(ref).with_suffix(".nc")) as a, \
            xr.open_dataset(pathlib.Path(cfg.output.path).with_suffix(".nc")) as b:
        for k in a.data_vars:
            assert np.array_equal(a[k].values, b[k].values, equal_nan=True), k


# ------------------------------------------------------------------------------ faults
def test_a_worker_killed_mid_run_loses_nothing(tmp_path, crop_tif, client):
    ref = _reference(tmp_path, crop_tif)
    cfg = load_config(_cfg(tmp_path / "dist", crop_tif))
    marker = tmp_path / "killed.pid"
    s = distributed.run_distributed(cfg, scheduler=client, chunk=CHUNK, batch=1, progress=False,
                                    _kill_once=(str(marker), "r0001c0002"))
    assert marker.exists()  # a worker process did die (os._exit) in a light task
    _assert_identical(ref, cfg.output.path)
    assert s.tasks["light_computed"] + s.tasks["light_reused"] == 20 * 3


def test_a_killed_client_resumes_at_the_task_level(tmp_path, crop_tif, client, monkeypatch):
    ref = _reference(tmp_path, crop_tif)
    cfg = load_config(_cfg(tmp_path / "dist", crop_tif))
    real = distributed.DaskBackend.timestep

    def dies_at_second(self, tp, stages):
        if tp.index == 1:
            raise KeyboardInterrupt  # the client is killed after writing timestep 0
        return real(self, tp, stages)

    monkeypatch.setattr(distributed.DaskBackend, "timestep", dies_at_second)
    with pytest.raises(KeyboardInterrupt):
        distributed.run_distributed(cfg, scheduler=client, chunk=CHUNK, batch=2, progress=False)
    assert not pathlib.Path(cfg.output.path).exists()  # no half-written stack
    monkeypatch.setattr(distributed.DaskBackend, "timestep", real)
    s = distributed.run_distributed(cfg, scheduler=client, chunk=CHUNK, batch=2, progress=False)
    assert s.resumed == [cfg_t for cfg_t in s.resumed] and len(s.resumed) == 1  # timestep 0's part kept
    assert s.tasks["terrain_reused"] == 20  # terrain of every chunk kept
    assert s.tasks["light_reused"] >= 20  # batch 0 (timesteps 0-1) finished before the kill
    _assert_identical(ref, cfg.output.path)


def test_failed_tasks_are_reported_by_name(tmp_path, crop_tif, client, monkeypatch):
    cfg = load_config(_cfg(tmp_path / "dist", crop_tif))

    def broken(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(distributed.tasks, "light_task", broken)  # pickled by reference: shipped as is
    with pytest.raises(geoillum.errors.GeoillumError, match=r"light task of chunk r0000c0000.*run the same command"):
        distributed.run_distributed(cfg, scheduler=client, chunk=32, batch=3, retries=1, progress=False)


# ------------------------------------------------------------------------------ CLI and refusals
def test_cli_scheduler_flag_runs_a_local_cluster(tmp_path, crop_tif):
    monkey_cfg = _cfg(tmp_path / "cli", crop_tif, scene="{preset: undeger2009}", times="[2026-06-21T12:00:00Z]")
    assert main(["run", str(monkey_cfg), "--scheduler", "local:1", "--no-progress"]) == 0
    ref = _reference(tmp_path, crop_tif, scene="{preset: undeger2009}", times="[2026-06-21T12:00:00Z]")
    _assert_identical(ref, tmp_path / "cli" / "out" / "stack.exr")


@pytest.mark.parametrize("bad", ["local:0", "localhost", "local:two"])
def test_bad_scheduler_names_the_fix(bad):
    with pytest.raises(InputError, match="local:N"):
        distributed.connect(bad)


def test_sweep_shadows_are_refused_on_a_scheduler(tmp_path, crop_tif, client):
    cfg = load_config(_cfg(tmp_path / "sweep", crop_tif,
                           scene="{preset: undeger2009, terrain: {shadows: true, shadow_method: sweep}}"))
    with pytest.raises(InputError, match="shadow_method"):
        distributed.run_distributed(cfg, scheduler=client, progress=False)
