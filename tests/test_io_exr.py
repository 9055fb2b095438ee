"""EXR stacks: round trips, GDAL georeferencing convention, half/float, atomicity, summary.

References nobody here wrote: the official ``OpenEXR`` package reads the headers back
(attribute types and values), GDAL's ``gdalinfo`` reads the georeferencing where its
EXR driver is built, and the summary is checked against a direct numpy computation.
"""
from __future__ import annotations

import importlib.util
import json
import os
import pathlib
import shutil
import subprocess
import warnings

import numpy as np
import pytest

from geoillum.errors import InputError, OutputError
from geoillum.io import exr, exr_assemble
from geoillum.io.atomic import atomic_path
from geoillum.io.exr import ExrStackWriter, Georef, NightSummary, open_stack, write_part_file

OpenEXR = pytest.importorskip("OpenEXR")
pyproj = pytest.importorskip("pyproj")

ROOT = pathlib.Path(__file__).resolve().parents[1]
HALF_REL_ERR = 2.0**-11  # binary16: 11-bit significand, round to nearest
NY, NX = 5, 7  # not square: catches x/y swaps
GT = (345000.0, 30.0, 0.0, 5105000.0, 0.0, -25.0)  # x0, dx, rx, y0, ry, dy (GDAL order)
JD0 = 2461389.4166666665  # 2026-12-14T22:00Z; a float32 would lose ~0.1 d
TIMES = ["2026-12-14T22:00:00", "2026-12-14T23:30:00"]


@pytest.fixture(scope="module")
def wkt():
    return pyproj.CRS.from_epsg(32632).to_wkt()


@pytest.fixture(scope="module")
def georef(wkt):
    return Georef(wkt, GT, NX, NY)


def _layers(rng, k):
    total = rng.random((NY, NX)) * 0.2 * (k + 1)
    total[0, 0] = np.nan  # nodata
    return {"total.lux": total, "sun.lux": np.zeros((NY, NX)), "moon.lux": total * 0.9,
            "luminance": total / np.pi, "sun.shadow": (rng.random((NY, NX)) > 0.5).astype(float)}


@pytest.fixture(scope="module")
def stack_inputs():
    rng = np.random.default_rng(42)
    terrain = {"elevation": 1000 + 2000 * rng.random((NY, NX)), "slope_deg": 60 * rng.random((NY, NX)),
               "aspect_deg": 360 * rng.random((NY, NX))}
    steps = []
    for k, t in enumerate(TIMES):
        steps.append((t, _layers(rng, k), {"geoillum:julian_date": JD0 + k * 1.5 / 24,
                                           "geoillum:sun_altitude_deg": -40.25 - k,
                                           "geoillum:moon_fraction": 0.5 + 0.125 * k}))
    return terrain, steps


def _write_stack(path, georef, stack_inputs, layout="multipart", **kw):
    terrain, steps = stack_inputs
    summary = NightSummary()
    common = {"geoillum:scene": json.dumps({"dem": "alps.tif", "moon": True}), "geoillum:version": "0.1.0"}
    with ExrStackWriter(path, georef=georef, layout=layout, attributes=common, **kw) as w:
        w.add_terrain(terrain)
        for t, layers, attrs in steps:
            w.add_timestep(np.datetime64(t), layers, attrs)
            summary.add(layers["total.lux"], 1.5)
        w.add_summary(summary)
    return w, summary


@pytest.fixture(scope="module")
def multipart(tmp_path_factory, georef, stack_inputs):
    path = tmp_path_factory.mktemp("mp") / "alps.exr"
    _, summary = _write_stack(path, georef, stack_inputs)
    return path, summary


def test_multipart_roundtrip_pixels_times_georef(multipart, georef, stack_inputs, wkt):
    path, summary = multipart
    terrain, steps = stack_inputs
    assert sorted(p.name for p in path.parent.iterdir()) == ["alps.exr"]  # no temp, no cache left
    ds = open_stack(path)
    np.testing.assert_array_equal(ds["time"].values, np.array(TIMES, dtype="datetime64[ns]"))
    assert ds["total.lux"].dims == ("time", "y", "x")
    for k, (_, layers, attrs) in enumerate(steps):
        for name, arr in layers.items():
            np.testing.assert_array_equal(ds[name].values[k], arr.astype(np.float32))
        assert ds["julian_date"].values[k] == attrs["geoillum:julian_date"]  # exact double
        assert ds["sun_altitude_deg"].values[k] == attrs["geoillum:sun_altitude_deg"]
        assert ds["moon_fraction"].values[k] == attrs["geoillum:moon_fraction"]
    for name, arr in terrain.items():
        assert ds[name].dims == ("y", "x")
        np.testing.assert_array_equal(ds[name].values, arr.astype(np.float32))
    for name, arr in summary.channels().items():
        np.testing.assert_array_equal(ds[f"summary.{name}"].values, arr)
    assert json.loads(ds["summary.total.lux.min"].attrs["thresholds_lux"]) == [0.001, 0.01, 0.1]
    # cell centres from the geotransform, computed here independently
    np.testing.assert_array_equal(ds["x"].values, 345000.0 + 30.0 * (np.arange(NX) + 0.5))
    np.testing.assert_array_equal(ds["y"].values, 5105000.0 - 25.0 * (np.arange(NY) + 0.5))
    sr = ds["spatial_ref"].attrs
    assert sr["crs_wkt"] == wkt
    assert [float(v) for v in sr["GeoTransform"].split()] == list(GT)
    assert ds["total.lux"].attrs["grid_mapping"] == "spatial_ref"
    assert json.loads(ds.attrs["scene"]) == {"dem": "alps.tif", "moon": True}
    assert ds.attrs["version"] == "0.1.0"
    assert Georef.from_dataset(ds) == georef


def test_openexr_reads_gdal_georef_as_m33d_and_double(multipart, wkt):
    path, _ = multipart
    f = OpenEXR.File(str(path), header_only=True)
    names = [p.name() for p in f.parts]
    assert names == ["terrain", "2026-12-14T22:00:00Z", "2026-12-14T23:30:00Z", "summary"]
    expected = np.array([[30.0, 0.0, 345000.0], [0.0, -25.0, 5105000.0], [0.0, 0.0, 1.0]])
    for k, part in enumerate(f.parts):
        h = part.header
        m = h["gdal:geoTransform"]
        assert isinstance(m, np.ndarray) and m.dtype == np.float64 and m.shape == (3, 3)
        np.testing.assert_array_equal(m, expected)
        assert h["gdal:crsWkt"] == wkt
        assert h["geoillum:version"] == "0.1.0"
        if 1 <= k <= 2:
            jd = np.asarray(h["geoillum:julian_date"], dtype=np.float64).ravel()[0]
            assert jd == JD0 + (k - 1) * 1.5 / 24  # exact: written as an EXR double
            assert h["geoillum:time"] == names[k]
    # a rotated geotransform pins the place of every coefficient in the matrix
    rot = Georef(wkt, (345000.0, 30.0, 0.5, 5105000.0, -0.25, -25.0), NX, NY)
    p = write_part_file(path.parent / "rotated.exr", "terrain", {"e": np.ones((NY, NX))}, georef=rot)
    m = OpenEXR.File(str(p), header_only=True).header()["gdal:geoTransform"]
    np.testing.assert_array_equal(m, [[30.0, 0.5, 345000.0], [-0.25, -25.0, 5105000.0], [0.0, 0.0, 1.0]])
    with pytest.raises(InputError, match="rotated"):
        open_stack(p)
    p.unlink()
    # the raw header names the attribute types (independent of any Python binding)
    raw = path.read_bytes()[:65536]
    assert raw.count(b"gdal:geoTransform\0m33d\0" + (72).to_bytes(4, "little")) == 4
    assert raw.count(b"geoillum:julian_date\0double\0" + (8).to_bytes(4, "little")) == 2


def _gdal_has_exr() -> bool:
    gdalinfo = shutil.which("gdalinfo") or ("/usr/bin/gdalinfo" if os.path.exists("/usr/bin/gdalinfo") else None)
    if not gdalinfo:
        return False
    out = subprocess.run([gdalinfo, "--formats"], capture_output=True, text=True, timeout=60).stdout
    return any(line.strip().startswith("EXR") for line in out.splitlines())


def test_gdal_reads_exr_georeferencing(tmp_path, georef, stack_inputs):
    """GDAL's own EXR driver reads gdal:geoTransform / gdal:crsWkt (where it is built)."""
    rasterio = pytest.importorskip("rasterio")
    path = tmp_path / "one.exr"
    _, steps = stack_inputs
    write_part_file(path, "2026-12-14T22:00:00Z", steps[0][1], georef=georef)
    with rasterio.Env() as env:
        rio_exr = "EXR" in env.drivers()
    if rio_exr:
        with rasterio.open(path) as src:
            assert src.transform.to_gdal() == GT
            assert src.crs == rasterio.crs.CRS.from_wkt(georef.crs_wkt)
        return
    if not _gdal_has_exr():
        pytest.skip("neither rasterio's bundled GDAL nor /usr/bin/gdalinfo has the EXR driver (libopenexr)")
    info = json.loads(subprocess.run(["gdalinfo", "-json", str(path)], capture_output=True, text=True,
                                     check=True, timeout=60).stdout)
    assert tuple(info["geoTransform"]) == GT
    assert pyproj.CRS.from_wkt(info["coordinateSystem"]["wkt"]) == pyproj.CRS.from_wkt(georef.crs_wkt)


def test_no_part_carries_the_time_it_was_written(multipart, tmp_path, georef, stack_inputs):
    """OpenImageIO stamps an EXR with its write time (capDate) unless told not to: then two runs
    of one config a second apart differ in bytes, and "the rerun is bit-identical" fails by the
    clock.  Neither the parts nor the stack assembled from them carry one, in either layout."""
    path, _ = multipart
    _write_stack(tmp_path / "steps.exr", georef, stack_inputs, layout="per-timestep")
    files = [path] + sorted(tmp_path.glob("steps*.exr"))
    assert len(files) > 2
    for f in files:
        for part in OpenEXR.File(str(f), header_only=True).parts:
            assert "capDate" not in part.header and "utcOffset" not in part.header, (f.name, part.name())


def test_per_timestep_layout_matches_multipart(tmp_path, georef, stack_inputs, multipart):
    folder = tmp_path / "pt"
    folder.mkdir()
    w, _ = _write_stack(folder / "alps.exr", georef, stack_inputs, layout="per-timestep")
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["alps_2026-12-14T22-00-00Z.exr", "alps_2026-12-14T23-30-00Z.exr",
                     "alps_summary.exr", "alps_terrain.exr"]
    ref = open_stack(multipart[0])
    for src in (folder, str(folder / "alps_*.exr"), folder / "alps.exr"):
        ds = open_stack(src)
        assert sorted(ds.data_vars) == sorted(ref.data_vars)
        for name in ref.data_vars:
            np.testing.assert_array_equal(ds[name].values, ref[name].values)
        np.testing.assert_array_equal(ds["time"].values, ref["time"].values)
        np.testing.assert_array_equal(ds["julian_date"].values, ref["julian_date"].values)
    f = OpenEXR.File(str(folder / "alps_2026-12-14T22-00-00Z.exr"), header_only=True)
    assert f.header()["gdal:geoTransform"].dtype == np.float64


def test_assembly_copies_compressed_chunks_and_equals_reencoding(tmp_path, georef, stack_inputs, monkeypatch):
    """The raw multi-part assembly (no decode) against OpenImageIO's re-encoding, read by OpenEXR."""
    (tmp_path / "parts").mkdir()
    w, _ = _write_stack(tmp_path / "parts" / "alps.exr", georef, stack_inputs, layout="per-timestep")
    parts = [w._parts[n] for n in w.ordered_parts()]
    raw = exr.assemble_multipart(tmp_path / "raw.exr", parts)
    assert exr_assemble.assemble_raw(tmp_path / "direct.exr", parts, w.ordered_parts())  # these parts go the raw way
    assert (tmp_path / "direct.exr").read_bytes() == raw.read_bytes()
    assert raw.read_bytes()[8:].count(b"geoillum-double-placeholder") == 0
    chunks = {p.name: p.read_bytes() for p in parts}  # every compressed chunk appears verbatim
    body = raw.read_bytes()
    for name, blob in chunks.items():
        tail = blob[-64:]  # the end of the last chunk of each part file
        assert tail in body, name
    calls = []
    monkeypatch.setattr(exr_assemble, "assemble_raw", lambda *a: calls.append(a) or False)  # force the OIIO path
    oiio_path = exr.assemble_multipart(tmp_path / "oiio.exr", parts)
    assert len(calls) == 1
    a, b = OpenEXR.File(str(raw)), OpenEXR.File(str(oiio_path))
    assert [p.name() for p in a.parts] == [p.name() for p in b.parts] == w.ordered_parts()
    for pa, pb in zip(a.parts, b.parts):
        ha, hb = pa.header, pb.header
        assert ha["type"] == hb["type"] and ha["chunkCount"] == hb["chunkCount"]
        assert np.array_equal(ha["gdal:geoTransform"], hb["gdal:geoTransform"])
        assert ha["gdal:geoTransform"].dtype == np.float64
        for k in ha:
            if k.startswith("geoillum:"):
                assert ha[k] == hb[k], k
        assert sorted(pa.channels) == sorted(pb.channels)
        for c in pa.channels:
            np.testing.assert_array_equal(pa.channels[c].pixels, pb.channels[c].pixels)
    ra, rb = open_stack(raw), open_stack(oiio_path)
    for name in ra.data_vars:
        np.testing.assert_array_equal(ra[name].values, rb[name].values)


def test_half_vs_float_size_and_error(tmp_path, georef):
    rng = np.random.default_rng(7)
    big = Georef(georef.crs_wkt, GT, 300, 200)
    # normal half range only (>= 2**-14): relative error bound holds there
    chans = {f"c{i}.lux": 10.0 ** rng.uniform(-4, 4.8, (200, 300)) for i in range(3)}
    pf = write_part_file(tmp_path / "f.exr", "terrain", chans, georef=big, pixel_type="float")
    ph = write_part_file(tmp_path / "h.exr", "terrain", chans, georef=big, pixel_type="half")
    assert ph.stat().st_size < 0.6 * pf.stat().st_size
    types = {c: t for c, t in exr.read_exr_headers(ph)[0]["channels"]}
    assert set(types.values()) == {"half"}
    dh, df = open_stack(ph), open_stack(pf)
    for name, arr in chans.items():
        np.testing.assert_array_equal(df[name].values, arr.astype(np.float32))
        rel = np.abs(dh[name].values.astype(np.float64) - arr) / arr
        assert rel.max() <= HALF_REL_ERR * (1 + 1e-6)
        assert rel.max() > 2.0**-13  # it really is half, not float
    # half cannot hold daylight illuminance: refused with the fix, nothing written
    with pytest.raises(InputError, match="half-float maximum"):
        write_part_file(tmp_path / "day.exr", "terrain", {"sun.lux": np.full((200, 300), 1.1e5)},
                        georef=big, pixel_type="half")
    assert not (tmp_path / "day.exr").exists()
    # per-channel types
    p = write_part_file(tmp_path / "mix.exr", "terrain", {"sun.lux": np.full((200, 300), 1.1e5),
                                                          "moon.lux": np.full((200, 300), 0.25)},
                        georef=big, pixel_type={"moon.lux": "half", "sun.lux": "float"})
    assert dict(exr.read_exr_headers(p)[0]["channels"]) == {"moon.lux": "half", "sun.lux": "float"}
    assert open_stack(p)["sun.lux"].values.max() == np.float32(1.1e5)


def test_attribute_types_survive(tmp_path, georef):
    attrs = {"geoillum:n_rays": 64, "geoillum:f32": np.float32(0.1), "geoillum:f64": 0.1,
             "geoillum:big": 2**40, "geoillum:list": [1, 2], "geoillum:name": "x" * 300}
    p = write_part_file(tmp_path / "a.exr", "terrain", {"elevation": np.ones((NY, NX))}, georef=georef,
                        attributes=attrs)
    h = OpenEXR.File(str(p), header_only=True).header()
    assert h["geoillum:n_rays"] == 64 and isinstance(h["geoillum:n_rays"], int)
    assert np.asarray(h["geoillum:f64"]).ravel()[0] == 0.1
    assert np.float32(np.asarray(h["geoillum:f32"]).ravel()[0]) == np.float32(0.1)
    assert np.asarray(h["geoillum:big"]).ravel()[0] == 2.0**40
    assert json.loads(h["geoillum:list"]) == [1, 2]
    assert h["geoillum:name"] == "x" * 300
    raw = {k: v for k, v in exr.read_exr_headers(p)[0].items()}
    assert raw["geoillum:f64"] == 0.1 and raw["geoillum:f32"] == np.float32(0.1)


# ----------------------------------------------------------------------------- atomicity
def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("exc", [RuntimeError("disk on fire"), KeyboardInterrupt()])
def test_atomic_path_exception_leaves_nothing(tmp_path, exc):
    final = tmp_path / "out.exr"
    with pytest.raises(type(exc)):
        with atomic_path(final) as tmp:
            assert tmp.parent == tmp_path and tmp.name.startswith(".") and tmp.suffix == ".exr"
            tmp.write_bytes(b"half written")
            raise exc
    assert _listing(tmp_path) == []
    final.write_bytes(b"previous good file")
    with pytest.raises(type(exc)):
        with atomic_path(final) as tmp:
            tmp.write_bytes(b"half written")
            raise exc
    assert _listing(tmp_path) == ["out.exr"] and final.read_bytes() == b"previous good file"
    with atomic_path(final) as tmp:
        tmp.write_bytes(b"new")
    assert _listing(tmp_path) == ["out.exr"] and final.read_bytes() == b"new"


def test_write_part_file_failure_mid_write(tmp_path, georef, monkeypatch):
    final = tmp_path / "t.exr"
    chans = {"elevation": np.ones((NY, NX))}
    write_part_file(final, "terrain", chans, georef=georef)
    before = final.read_bytes()

    def boom(*a, **k):  # fails after OpenImageIO wrote the pixels, before the rename
        raise KeyboardInterrupt

    monkeypatch.setattr(exr, "patch_doubles", boom)
    with pytest.raises(KeyboardInterrupt):
        write_part_file(final, "terrain", {"elevation": np.zeros((NY, NX))}, georef=georef)
    assert _listing(tmp_path) == ["t.exr"] and final.read_bytes() == before


def test_stack_writer_failure_keeps_cache_and_resumes(tmp_path, georef, stack_inputs):
    terrain, steps = stack_inputs
    final = tmp_path / "alps.exr"
    with pytest.raises(RuntimeError):
        with ExrStackWriter(final, georef=georef) as w:
            w.add_terrain(terrain)
            w.add_timestep(steps[0][0], steps[0][1], steps[0][2])
            raise RuntimeError("killed")
    assert not final.exists()
    w2 = ExrStackWriter(final, georef=georef)
    assert w2.has_part("terrain") and w2.has_part("2026-12-14T22:00:00Z")
    assert not w2.has_part("2026-12-14T23:30:00Z")
    w2.add_timestep(steps[1][0], steps[1][1], steps[1][2])
    w2.close()
    assert _listing(tmp_path) == ["alps.exr"]
    ds = open_stack(final)
    assert ds.sizes["time"] == 2
    np.testing.assert_array_equal(ds["total.lux"].values[1], steps[1][1]["total.lux"].astype(np.float32))


def test_unwritable_or_missing_folder(tmp_path, georef):
    with pytest.raises(OutputError, match="does not exist"):
        write_part_file(tmp_path / "nope" / "a.exr", "terrain", {"e": np.ones((NY, NX))}, georef=georef)
    if os.geteuid() == 0:
        pytest.skip("running as root: permissions do not stop writes")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="not writable") as info:
            write_part_file(ro / "a.exr", "terrain", {"e": np.ones((NY, NX))}, georef=georef)
        assert str(ro) in str(info.value)
    finally:
        ro.chmod(0o700)


def test_missing_and_corrupt_files_name_the_file(tmp_path, georef):
    missing = tmp_path / "missing.exr"
    with pytest.raises(InputError, match="missing"):
        open_stack(missing)
    garbage = tmp_path / "garbage.exr"
    garbage.write_bytes(b"not an exr at all" * 10)
    with pytest.raises(InputError, match="garbage.exr"):
        open_stack(garbage)
    good = write_part_file(tmp_path / "good.exr", "terrain", {"e": np.ones((NY, NX))}, georef=georef)
    data = good.read_bytes()
    for cut, name in ((200, "cut_header.exr"), (len(data) - 40, "cut_pixels.exr")):
        bad = tmp_path / name
        bad.write_bytes(data[:cut])
        with pytest.raises(InputError, match=name):
            open_stack(bad)
    empty = tmp_path / "empty.exr"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty.exr"):
        open_stack(empty)


def test_shape_mismatch_is_refused(tmp_path, georef):
    with pytest.raises(InputError, match="expected"):
        write_part_file(tmp_path / "a.exr", "terrain", {"e": np.ones((NX, NY))}, georef=georef)
    assert _listing(tmp_path) == []


def test_georef_from_dem_converts_affine_to_gdal_order(wkt):
    xr = pytest.importorskip("xarray")
    dem = xr.DataArray(np.zeros((NY, NX)), dims=("y", "x"),
                       attrs={"crs_wkt": wkt, "transform": (30.0, 0.0, 345000.0, 0.0, -25.0, 5105000.0)})
    g = Georef.from_dem(dem)
    assert g.geotransform == GT and (g.width, g.height) == (NX, NY)
    assert g.affine == (30.0, 0.0, 345000.0, 0.0, -25.0, 5105000.0)


# ----------------------------------------------------------------------------- summary
def test_night_summary_against_direct_numpy():
    rng = np.random.default_rng(3)
    nt, shape = 9, (6, 8)
    lux = 10.0 ** rng.uniform(-4, 0, (nt,) + shape)
    lux[rng.random((nt,) + shape) < 0.1] = np.nan  # sporadic gaps
    lux[:, 2, 3] = np.nan  # nodata cell: NaN at every timestep
    dur = rng.uniform(0.1, 2.0, nt)  # uneven durations [h]
    s = NightSummary(thresholds_lux=(0.001, 0.01, 0.1))
    for k in range(nt):
        s.add(lux[k], dur[k])
    ch = s.channels()
    ok = ~np.isnan(lux)
    w = dur[:, None, None] * ok
    with np.errstate(invalid="ignore"):
        mean = np.nansum(lux * dur[:, None, None], axis=0) / w.sum(axis=0)
    np.testing.assert_allclose(ch["total.lux.mean"], mean, rtol=1e-6)
    np.testing.assert_array_equal(ch["total.lux.min"], np.nanmin(np.where(ok, lux, np.inf), axis=0).astype(np.float32)
                                  * np.where(ok.any(0), 1, np.nan))
    for t in (0.001, 0.01, 0.1):
        below = (dur[:, None, None] * (ok & (lux < t))).sum(axis=0)
        above = (dur[:, None, None] * (ok & (lux >= t))).sum(axis=0)
        got_b, got_a = ch[f"hours_below_{t:g}lux"], ch[f"hours_above_{t:g}lux"]
        np.testing.assert_allclose(got_b[ok.any(0)], below[ok.any(0)], rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(got_a[ok.any(0)], above[ok.any(0)], rtol=1e-6, atol=1e-6)
    for v in ch.values():
        assert np.isnan(v[2, 3])  # nodata stays NaN
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the all-NaN nodata cell
        mx = np.nanmax(lux, axis=0)
    np.testing.assert_array_equal(ch["total.lux.max"][ok.any(0)], mx[ok.any(0)].astype(np.float32))
    assert json.loads(s.attributes()["geoillum:thresholds_lux"]) == [0.001, 0.01, 0.1]


def test_night_summary_rejects_bad_input():
    s = NightSummary()
    with pytest.raises(InputError, match="no timesteps"):
        s.channels()
    s.add(np.zeros((2, 2)), 1.0)
    with pytest.raises(InputError, match="shape"):
        s.add(np.zeros((3, 2)), 1.0)
    with pytest.raises(InputError, match="duration_h"):
        s.add(np.zeros((2, 2)), -1.0)


# ----------------------------------------------------------------------------- bench helper
def test_io_floor_helper(georef):
    spec = importlib.util.spec_from_file_location("bench_io_floor", ROOT / "bench" / "bench_io_floor.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    t = mod.oiio_write_floor_seconds({"total.lux": np.ones((NY, NX))}, georef, repeats=2)
    assert 0.0 < t and np.isfinite(t)  # seconds of a real write; how many depends on the machine's load
