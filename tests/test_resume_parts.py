"""Resume from a part cache that holds a bad file (issue 12): a part cut short (a copy that stopped)
or a part of another run put there by hand is found, said and computed again — never reused,
never a crash; and a stack cut short is not taken for a finished one.
"""
from __future__ import annotations

import pathlib
import shutil
import textwrap

import numpy as np
import pytest

import geoillum
from geoillum.pipeline import engine, job
from geoillum.config import load_config
from geoillum.errors import GeoillumWarning
from geoillum.io.exr_header import incomplete
from badfiles import assert_same_pixels

TIMES = "[2026-09-22T00:00:00Z, 2026-09-22T01:00:00Z, 2026-09-22T02:00:00Z, 2026-09-22T03:00:00Z]"


def _config(folder: pathlib.Path, scene="{preset: planning}") -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "run.yaml"
    p.write_text(textwrap.dedent(f"""\
        dem: {{path: builtin:jacksboro, bbox: [-84.3, 36.55, -84.2, 36.65]}}
        times: {TIMES}
        scene: {scene}
        output:
          path: out/stack.exr
        """))
    return p


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("reference")
    job.run_job(load_config(_config(d)), progress=False)
    return d / "out" / "stack.exr"


def _interrupted(folder, monkeypatch, scene="{preset: planning}", after=3):
    """A run stopped (Ctrl-C) after ``after`` timesteps: their parts are in the cache."""
    cfg = _config(folder, scene)
    real, calls = engine.light_timestep, {"n": 0}

    def stop(*a, **k):
        calls["n"] += 1
        if calls["n"] > after:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(job, "light_timestep", stop)
    with pytest.raises(KeyboardInterrupt):
        job.run_job(load_config(cfg), progress=False)
    monkeypatch.setattr(job, "light_timestep", real)
    return cfg, next((folder / "out").glob(".stack.exr.*.parts"))


def test_a_truncated_part_and_a_part_of_another_run_are_computed_again(tmp_path, monkeypatch, reference):
    cfg, cache = _interrupted(tmp_path / "run", monkeypatch)
    parts = sorted(cache.glob("stack_2026-*.exr"))
    assert len(parts) == 3
    cut, foreign, good = parts
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size * 2 // 3])  # a copy that stopped: header intact
    # the same part (same name, same time) of a run with another scene, copied in by hand
    _, other = _interrupted(tmp_path / "other", monkeypatch, scene="{preset: planning, moon: {enabled: false}}")
    shutil.copyfile(other / foreign.name, foreign)
    with pytest.warns(GeoillumWarning) as seen:
        s = job.run_job(load_config(cfg), progress=False)
    said = [str(w.message) for w in seen]
    assert any(cut.name in m and "truncated part file" in m and "computing part" in m for m in said), said
    assert any(foreign.name in m and "a part of another run (fingerprint" in m for m in said), said
    assert sum(cut.name in m for m in said) == 1  # said once, though the run asks twice
    assert s.resumed == ["2026-09-22T02:00:00Z"] and good.name.endswith("02-00-00Z.exr")
    assert s.computed == ["2026-09-22T00:00:00Z", "2026-09-22T01:00:00Z", "2026-09-22T03:00:00Z"]
    assert_same_pixels(tmp_path / "run" / "out" / "stack.exr", reference)


def test_a_stack_cut_short_is_not_up_to_date_and_is_written_again(tmp_path, reference):
    cfg = load_config(_config(tmp_path))
    job.run_job(cfg, progress=False)
    out = tmp_path / "out" / "stack.exr"
    assert job.run_job(cfg, progress=False).up_to_date
    out.write_bytes(out.read_bytes()[:-1000])  # the last chunk cut: the headers still read
    assert geoillum.io.exr.read_exr_headers(out)
    assert "beyond the file's" in incomplete(out)
    s = job.run_job(cfg, progress=False)
    assert not s.up_to_date and len(s.computed) == 4
    assert incomplete(out) is None
    assert_same_pixels(out, reference)


def test_a_stack_cut_inside_its_headers_is_refused_and_left_as_it_is(tmp_path):
    """Cut so short that not even its headers read, a stack can no longer be told from a
    foreign file: the rerun refuses the path (exit 2 from the CLI), names it and says what to
    do, and leaves the file byte for byte (so ``job._up_to_date`` never meets an unreadable stack)."""
    cfg = load_config(_config(tmp_path))
    job.run_job(cfg, progress=False)
    out = tmp_path / "out" / "stack.exr"
    out.write_bytes(out.read_bytes()[:200])
    before = out.read_bytes()
    with pytest.raises(geoillum.errors.OutputError, match=r"(?s)output\.path.*stack\.exr.*not a geoillum EXR output.*move it away"):
        job.run_job(cfg, progress=False)
    assert out.read_bytes() == before


def test_incomplete_finds_a_cut_or_a_zeroed_offset_table_in_single_and_multi_part_files(tmp_path, reference):
    from geoillum.io.exr import assemble_multipart, write_part_file
    from geoillum.io.georef import Georef

    g = Georef.from_dataset(geoillum.open_stack(reference))
    rng = np.random.default_rng(1)
    ch = {"a": rng.random((g.height, g.width)).astype(np.float32)}
    single = write_part_file(tmp_path / "p.exr", "terrain", ch, georef=g)
    multi = assemble_multipart(tmp_path / "m.exr", [single, write_part_file(tmp_path / "q.exr", "q", ch, georef=g)])
    for f in (single, multi, reference):
        assert incomplete(f) is None, f
        data = f.read_bytes()
        for cut in (len(data) - 1, len(data) // 2):
            (tmp_path / "cut.exr").write_bytes(data[:cut])
            assert incomplete(tmp_path / "cut.exr") is not None, (f.name, cut)
    # an offset table never filled in (a writer killed before its close): zeros
    from geoillum.io.exr_header import _parse_headers_end

    data = bytearray(single.read_bytes())
    _, _, pos = _parse_headers_end(bytes(data), single)
    data[pos:pos + 8] = bytes(8)
    (tmp_path / "zeros.exr").write_bytes(bytes(data))
    assert "outside the file" in incomplete(tmp_path / "zeros.exr")


def test_a_tile_cut_short_is_not_finished_and_is_written_again(tmp_path):
    from geoillum.io.tiles import open_mosaic

    ref, run = tmp_path / "ref", tmp_path / "run"
    for d in (ref, run):
        p = _config(d)
        p.write_text(p.read_text() + "  tiles: {side_cells: 60}\n")  # the crop in 60-cell tiles
        job.run_job(load_config(p), progress=False)
    tile = run / "out" / "stack_tiles" / "r000000_c000060.exr"
    tile.write_bytes(tile.read_bytes()[:-500])
    s = job.run_job(load_config(run / "run.yaml"), progress=False)
    assert not s.up_to_date and s.tiles["reused"] == s.tiles["tiles"] - 1  # the others stay as they are
    assert incomplete(tile) is None
    a, b = open_mosaic(run / "out" / "stack_tiles"), open_mosaic(ref / "out" / "stack_tiles")
    for k in b.data_vars:
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)


@pytest.mark.parametrize("side", ["netcdf", "geotiff", "previews"])
def test_a_finished_run_missing_a_side_output_makes_it_again(tmp_path, side):
    """A finished stack is "up to date" only with every output the config asks for: a deleted
    NetCDF, GeoTIFF folder or previews folder is made again on the rerun, from the same pixels."""
    import shutil

    from badfiles import make_dem, write_cfg
    from geoillum.config import load_config

    make_dem(tmp_path / "dem.tif", n=12)
    extra = {"netcdf": "netcdf: out/stack.nc", "geotiff": "geotiff: true",
             "previews": "previews: {times: [2026-06-21T10:00:00Z]}"}[side]
    cfg = write_cfg(tmp_path, output=f"path: out/stack.exr\n{extra}", times="[2026-06-21T10:00:00Z]")
    first = job.run_job(load_config(cfg), progress=False)
    assert first.computed
    made = {"netcdf": tmp_path / "out" / "stack.nc", "geotiff": tmp_path / "out" / "stack_geotiff",
            "previews": tmp_path / "out" / "stack_previews"}[side]
    assert made.exists(), sorted(p.name for p in (tmp_path / "out").iterdir())
    again = job.run_job(load_config(cfg), progress=False)
    assert again.up_to_date  # everything in place: nothing to do
    shutil.rmtree(made) if made.is_dir() else made.unlink()
    third = job.run_job(load_config(cfg), progress=False)
    assert not third.up_to_date and made.exists()
