"""``output.tiles`` (issue 7): per-tile stacks written by the workers, bit-identical to in-process tiles.

The references are in-process runs of the same config (``geoillum.pipeline.job.run_job``): the tiled one
(the whole grid computed at once and cut into tiles) and the single stack.  Chunks = tiles =
horizon blocks are tiny (16×16 on a 64×80 crop of a real DEM), so most cells sit next to a seam.
Tiles are read back with the ``OpenEXR`` package (a reader geoillum does not use to write).
"""
from __future__ import annotations

import json
import pathlib
import re
import textwrap
import time

import numpy as np
import pytest

import geoillum
from geoillum import distributed
from geoillum.pipeline import job, tiling
from geoillum.cli import main
from geoillum.config import load_config
from geoillum.errors import InputError
from geoillum.io.tiles import TILE_ATTR, open_mosaic

from conftest import WORKERS_WAIT_S

pytest.importorskip("distributed")
OpenEXR = pytest.importorskip("OpenEXR")

SIDE = 16
NY, NX = 64, 80
N_TILES = (NY // SIDE) * (NX // SIDE)
TIMES = "[2026-06-21T05:00:00Z, 2026-06-21T12:00:00Z, 2026-06-21T22:00:00Z]"  # low sun, noon, moon
SCENE = "{preset: undeger2009, terrain: {shadows: true, sky_view: true, sectors: 8, max_distance_km: 0.6}}"
OUT = ("  summary: true\n  layers: [sun.lux, moon.lux, stars.lux, total.lux, luminance, sun.shadow, moon.shadow,"
       " sky_view]\n")
TILES = f"  tiles: {{side_cells: {SIDE}}}\n"


@pytest.fixture(scope="module")
def crop_tif(tmp_path_factory, shared_dem):
    """A 64×80 GeoTIFF cut from N46E008 (steep Alpine relief, geographic grid, per-row dx)."""
    rasterio = pytest.importorskip("rasterio")
    from rasterio.windows import Window

    out = tmp_path_factory.mktemp("dem") / "crop.tif"
    with rasterio.open(shared_dem("N46E008.tif")) as src:
        win = Window(610, 480, NX, NY)
        prof = {**src.profile, "height": NY, "width": NX, "transform": src.window_transform(win),
                "driver": "GTiff", "tiled": False}
        prof.pop("blockxsize", None)
        prof.pop("blockysize", None)
        with rasterio.open(out, "w", **prof) as dst:
            dst.write(src.read(1, window=win), 1)
    return out


@pytest.fixture(scope="module")
def small_blocks():
    """Horizon blocks as small as the tiles: every tile seam is a horizon block seam."""
    mp = pytest.MonkeyPatch()
    mp.setattr(tiling, "HORIZON_BLOCK_CELLS", SIDE)
    mp.setattr(tiling, "HORIZON_BLOCK_HALOS", 0)
    yield
    mp.undo()


def _cfg(folder: pathlib.Path, dem, *, extra=OUT + TILES, times=TIMES, scene=SCENE):
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "run.yaml"
    p.write_text(textwrap.dedent(f"""\
        dem: {dem}
        times: {times}
        scene: {scene}
        output:
          path: {folder / "out" / "stack.exr"}
        """) + extra)
    return p


def _tile_files(folder):
    return sorted(pathlib.Path(folder).glob("r*_c*.exr"))


def _read_tile(path):
    """[(part name, header without the write date, {channel: float32 pixels})] via the OpenEXR package."""
    f = OpenEXR.File(str(path))
    out = []
    for p in f.parts:
        h = {k: v for k, v in p.header.items() if k not in ("capDate", "chunkCount")}
        out.append((p.name(), h, {k: np.array(c.pixels) for k, c in p.channels.items()}))
    return out


def _same(a, b):
    """Header values: arrays (m33d, windows), tuples/lists of them, OpenEXR objects (by their repr)."""
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if type(a).__eq__ is object.__eq__:  # OpenEXR.Channel has no equality
        return repr(a) == repr(b)
    return a == b


def _assert_same_tiles(a_folder, b_folder):
    fa, fb = _tile_files(a_folder), _tile_files(b_folder)
    assert [f.name for f in fa] == [f.name for f in fb] and len(fa) == N_TILES
    for x, y in zip(fa, fb):
        ta, tb = _read_tile(x), _read_tile(y)
        assert [p[0] for p in ta] == [p[0] for p in tb], x.name
        for (name, ha, ca), (_, hb, cb) in zip(ta, tb):
            # each run's own config file (which the fingerprint covers); one config per run here
            ha, hb = ({k: v for k, v in h.items() if k not in ("geoillum:config", "geoillum:fingerprint")}
                      for h in (ha, hb))
            assert sorted(ha) == sorted(hb) and all(_same(ha[k], hb[k]) for k in ha), (x.name, name)
            assert sorted(ca) == sorted(cb), (x.name, name)
            bad = [k for k in ca if ca[k].dtype != cb[k].dtype or not np.array_equal(ca[k].view(np.uint8),
                                                                                      cb[k].view(np.uint8))]
            assert not bad, f"{x.name} part {name}: channels differ bit-wise: {bad}"


@pytest.fixture(scope="module")
def runs(tmp_path_factory, crop_tif, client, small_blocks):
    """In-process single stack, in-process tiles, and tiles on a LocalCluster of 2 (same config)."""
    root = tmp_path_factory.mktemp("runs")
    single = load_config(_cfg(root / "single", crop_tif, extra=OUT))
    job.run_job(single, progress=False)
    inproc = load_config(_cfg(root / "inproc", crop_tif))
    s_in = job.run_job(inproc, progress=False)
    dist = load_config(_cfg(root / "dist", crop_tif))
    s_d = distributed.run_distributed(dist, scheduler=client, batch=2, progress=False)
    return {"single": single, "inproc": inproc, "dist": dist, "s_in": s_in, "s_d": s_d}


def _folder(cfg):
    return pathlib.Path(cfg.output.path).with_name("stack_tiles")


# ------------------------------------------------------------------------------ same answer
def test_two_workers_write_the_tiles_bit_identical_to_in_process(runs):
    _assert_same_tiles(_folder(runs["inproc"]), _folder(runs["dist"]))
    s = runs["s_d"]
    assert s.tasks["chunks"] == N_TILES and s.tasks["tiles_computed"] == N_TILES
    assert s.tasks["light_computed"] == N_TILES * 2 and s.tasks["terrain_computed"] == N_TILES
    assert len(s.computed) == 3 and not s.resumed
    assert not pathlib.Path(runs["dist"].output.path).exists()  # no single stack in tile mode
    hidden = [p.name for p in _folder(runs["dist"]).iterdir() if p.name.startswith(".")]
    assert not hidden, hidden  # part folders and temp files are gone
    assert not list(pathlib.Path(runs["dist"].output.path).parent.glob(".*.parts"))  # run cache removed


def test_the_mosaic_of_the_tiles_is_the_single_stack(runs):
    """Cut, per-tile night summary and attributes: the tiles put together are the one-stack run."""
    a = open_mosaic(_folder(runs["dist"]) / "manifest.json")
    b = geoillum.open_stack(runs["single"].output.path)
    assert sorted(a.data_vars) == sorted(b.data_vars)
    assert {"sky_view", "sun.shadow", "summary.total.lux.mean"} <= set(a.data_vars)
    assert np.nansum(a["sun.shadow"].values) > 0  # real shadows
    for k in a.data_vars:
        assert np.array_equal(a[k].values.view(np.uint32), b[k].values.view(np.uint32)), k
    assert np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    assert a.spatial_ref.attrs == b.spatial_ref.attrs
    for k in ("scene", "version"):  # not config and fingerprint: each run has its own config file
        assert a.attrs[k] == b.attrs[k]


# ------------------------------------------------------------------------------ georeferencing
def test_each_tile_carries_its_windows_georeferencing(runs, crop_tif):
    import rasterio
    from affine import Affine

    with rasterio.open(crop_tif) as src:
        whole, wkt = src.transform, src.crs.to_wkt()
    folder = _folder(runs["dist"])
    m = json.loads((folder / "manifest.json").read_text())
    assert m["grid"]["rows"] == NY and m["grid"]["cols"] == NX and m["tile_side_cells"] == SIDE
    assert m["parts"][0] == "terrain" and m["parts"][-1] == "summary" and len(m["timesteps"]) == 3
    cover = np.zeros((NY, NX), int)
    for t in m["tiles"]:
        w = t["window"]
        r0, c0 = (int(v) for v in re.fullmatch(r"r(\d+)_c(\d+)", t["name"]).groups())
        assert (r0, c0) == (w["row0"], w["col0"]) and t["file"] == t["name"] + ".exr"
        cover[w["row0"]:w["row1"], w["col0"]:w["col1"]] += 1
        tr = whole * Affine.translation(w["col0"], w["row0"])
        want = np.array([[tr.a, tr.b, tr.c], [tr.d, tr.e, tr.f], [0.0, 0.0, 1.0]])
        assert np.allclose(t["geotransform_gdal"], [tr.c, tr.a, tr.b, tr.f, tr.d, tr.e], rtol=0, atol=1e-12)
        f = OpenEXR.File(str(folder / t["file"]))
        assert [p.name() for p in f.parts] == m["parts"]
        for p in f.parts:
            h = p.header
            m33 = np.asarray(h["gdal:geoTransform"])
            assert m33.dtype == np.float64 and m33.shape == (3, 3)
            assert np.allclose(m33, want, rtol=0, atol=1e-12), (t["name"], p.name())
            (x0, y0), (x1, y1) = h["dataWindow"]
            assert (y1 - y0 + 1, x1 - x0 + 1) == (w["row1"] - w["row0"], w["col1"] - w["col0"])
            assert json.loads(h[TILE_ATTR])["row0"] == w["row0"] and json.loads(h[TILE_ATTR])["col1"] == w["col1"]
        assert _crs_equal(f.parts[0].header["gdal:crsWkt"], wkt)
    assert (cover == 1).all()  # every cell in exactly one tile


def _crs_equal(a, b):
    import pyproj

    return pyproj.CRS.from_wkt(a) == pyproj.CRS.from_wkt(b)


# ------------------------------------------------------------------------------ faults and resume
def test_a_worker_killed_mid_run_loses_no_tile(tmp_path, crop_tif, client, runs, small_blocks):
    cfg = load_config(_cfg(tmp_path / "dist", crop_tif))
    marker = tmp_path / "killed.pid"
    s = distributed.run_distributed(cfg, scheduler=client, batch=1, progress=False,
                                    _kill_once=(str(marker), "r0001c0002"))
    assert marker.exists()  # a worker process did die (os._exit) in a light task
    _assert_same_tiles(_folder(runs["inproc"]), _folder(cfg))
    assert s.tasks["light_computed"] + s.tasks["light_reused"] == N_TILES * 3


def _idle(client, timeout=WORKERS_WAIT_S):
    """Wait until no worker runs a task (the cancelled ones of a killed client finish their file)."""
    t0 = time.monotonic()
    while any(client.processing().values()):
        assert time.monotonic() - t0 < timeout, f"the workers still run tasks after {timeout:.0f} s"
        time.sleep(0.1)


def test_a_killed_client_leaves_only_whole_tiles_and_a_rerun_reuses_them(tmp_path, crop_tif, client, runs,
                                                                         small_blocks, monkeypatch):
    from geoillum.distributed.tiles import TileRun

    cfg = load_config(_cfg(tmp_path / "dist", crop_tif))
    seen = []

    def dies_after_three_tiles(self, kind, name):
        if kind == "tile":
            seen.append(name)
            if len(seen) == 3:
                raise KeyboardInterrupt  # the client is killed with 3 tiles finished

    monkeypatch.setattr(TileRun, "_done", dies_after_three_tiles)
    with pytest.raises(KeyboardInterrupt):
        distributed.run_distributed(cfg, scheduler=client, batch=2, progress=False)
    _idle(client)
    folder = _folder(cfg)
    assert not (folder / "manifest.json").exists()
    stacks = {s.path.name: s for s in job.start_job(cfg, job.Stages()).tiles.stacks()}
    done = _tile_files(folder)
    assert len(done) >= 3 and all(stacks[f.name].finished() for f in done)  # whole tiles only
    assert not [p for p in folder.iterdir() if ".tmp-" in p.name]  # no temp file left
    before = {f.name: f.stat().st_mtime_ns for f in done}
    monkeypatch.undo()
    s = distributed.run_distributed(cfg, scheduler=client, batch=2, progress=False)
    assert s.tasks["tiles_reused"] >= 3 and s.tasks["tiles_computed"] == N_TILES - s.tasks["tiles_reused"]
    assert {f: (folder / f).stat().st_mtime_ns for f in before} == before  # finished tiles not rewritten
    _assert_same_tiles(_folder(runs["inproc"]), folder)
    again = distributed.run_distributed(cfg, scheduler=client, batch=2, progress=False)
    assert again.up_to_date and again.tasks["tiles_computed"] == 0


def test_in_process_tiles_resume_and_a_new_lattice_replaces_the_old_tiles(tmp_path, crop_tif, small_blocks,
                                                                          monkeypatch):
    from geoillum.io.tiles import TiledStackWriter

    cfg = load_config(_cfg(tmp_path / "a", crop_tif))
    real = TiledStackWriter.add_timestep

    def dies_at_second(self, name, channels, attributes=None):
        if name == "2026-06-21T12:00:00Z":
            raise KeyboardInterrupt
        return real(self, name, channels, attributes)

    monkeypatch.setattr(TiledStackWriter, "add_timestep", dies_at_second)
    with pytest.raises(KeyboardInterrupt):
        job.run_job(cfg, progress=False)
    assert not _tile_files(_folder(cfg))  # no tile is assembled before its last part
    monkeypatch.undo()
    s = job.run_job(cfg, progress=False)
    assert len(s.resumed) == 1 and len(s.computed) == 2 and s.tiles["tiles"] == N_TILES
    assert job.run_job(cfg, progress=False).up_to_date
    # another tile side: old tiles are removed, the manifest lists only the new ones
    cfg32 = load_config(_cfg(tmp_path / "a", crop_tif, extra=OUT + "  tiles: {side_cells: 32}\n"))
    job.run_job(cfg32, progress=False)
    names = [f.name for f in _tile_files(_folder(cfg32))]
    assert names == [f"r0000{r:02d}_c0000{c:02d}.exr" for r in (0, 32) for c in (0, 32, 64)]
    m = json.loads((_folder(cfg32) / "manifest.json").read_text())
    assert [t["file"] for t in m["tiles"]] == names
    ref = geoillum.open_stack(_single(tmp_path, crop_tif))
    mos = open_mosaic(_folder(cfg32))
    assert all(np.array_equal(mos[k].values, ref[k].values, equal_nan=True) for k in ref.data_vars)


def _single(tmp_path, crop_tif):
    cfg = load_config(_cfg(tmp_path / "single", crop_tif, extra=OUT))
    job.run_job(cfg, progress=False)
    return cfg.output.path


# ------------------------------------------------------------------------------ workers, options
def test_local_cluster_workers_are_warm_before_the_first_task(client):
    # the fixture waited for both workers (a worker killed earlier in this module is a new,
    # warmed-up process once it is back): this asserts what each one holds, not when it came
    got = client.run(lambda dask_worker: (getattr(dask_worker, "geoillum_warm_up_s", None),
                                          sorted(m for m in __import__("sys").modules
                                                 if m in ("geoillum.pipeline.engine", "geoillum.terrain.shadows",
                                                          "geoillum.io.tiles", "OpenImageIO"))))
    assert len(got) == 2
    for warm_s, mods in got.values():
        assert warm_s is not None and warm_s > 0
        assert mods == ["OpenImageIO", "geoillum.io.tiles", "geoillum.pipeline.engine", "geoillum.terrain.shadows"]


@pytest.mark.parametrize("tiles, key", [
    ("  tiles: {side_cells: 8}\n", "output.tiles.side_cells"),
    ("  tiles: sometimes\n", "output.tiles"),
    ("  tiles: {enabled: true, side: 64}\n", "output.tiles.side"),
    ("  tiles: true\n  netcdf: true\n", "output.netcdf"),
    ("  tiles: true\n  previews: true\n", "output.previews"),
    ("  tiles: true\n  layout: per-timestep\n", "output.layout"),
])
def test_a_bad_tiles_option_exits_2_naming_the_key(tmp_path, crop_tif, capsys, tiles, key):
    p = _cfg(tmp_path, crop_tif, extra=tiles)
    assert main(["run", str(p), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"- {key} (line" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing was run


def test_tiles_true_uses_one_tile_per_horizon_block(tmp_path, crop_tif, monkeypatch):
    monkeypatch.setattr(tiling, "HORIZON_BLOCK_CELLS", 512)  # the shipped lattice (not small_blocks')
    monkeypatch.setattr(tiling, "HORIZON_BLOCK_HALOS", 4)
    cfg = load_config(_cfg(tmp_path, crop_tif, extra="  tiles: true\n", scene="{preset: undeger2009}",
                           times="[2026-06-21T12:00:00Z]"))
    js = job.start_job(cfg, job.Stages())
    assert js.tiles.side == tiling.horizon_block_cells(
        tiling.horizon_halo_cells(20000.0, dx_rows_m=job.row_dx_m(js.geom["dx_m"].values, NY),
                                  dy_m=float(np.mean(js.geom["dy_m"].values))))
    assert js.tiles.windows == [(0, NY, 0, NX)]  # 512 > the crop: one tile


def test_a_chunk_other_than_the_tile_side_is_refused(tmp_path, crop_tif, client):
    cfg = load_config(_cfg(tmp_path, crop_tif))
    with pytest.raises(InputError, match="side_cells"):
        distributed.run_distributed(cfg, scheduler=client, chunk=24, progress=False)
