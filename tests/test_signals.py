"""SIGTERM and SIGHUP stop ``geoillum run`` like Ctrl-C (issue 12): the same cleanup runs (no temp file
left, hidden ones included), the CLI says "interrupted; complete outputs were kept, rerun to resume"
and exits 128 + the signal number, and a rerun resumes to the same bits.

The signals are real: sent to a ``geoillum run`` subprocess (to the process, or to its whole
process group as a batch system or a closed terminal does) at an observable moment — while a temp
file is being written — found by polling the files, never by sleeping for a guessed time.
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import geoillum
from geoillum.pipeline import engine, job
from geoillum.cli import main
from geoillum.cli.signals import Terminated, terminate_as_interrupt
from geoillum.config import load_config

GEOILLUM = pathlib.Path(sys.executable).with_name("geoillum")
MESSAGE = "geoillum run: interrupted; complete outputs were kept, rerun to resume"
#: 37 night timesteps on a 120×120 crop: ~40 ms each, the run is still going when it is stopped
MANY = "{start: 2026-09-22T00:00:00Z, end: 2026-09-22T12:00:00Z, step: 20min}"
N_MANY = 37
FEW = "[2026-09-22T00:00:00Z, 2026-09-22T01:00:00Z, 2026-09-22T02:00:00Z, 2026-09-22T03:00:00Z]"
WAIT_S = 900.0  # for an observable event on a busy machine (a fresh numba cache compiles first)


def _config(folder: pathlib.Path, times=MANY, extra="") -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "run.yaml"
    p.write_text(textwrap.dedent(f"""\
        dem: {{path: builtin:jacksboro, bbox: [-84.3, 36.55, -84.2, 36.65]}}
        times: {times}
        scene: {{preset: planning}}
        output:
          path: out/stack.exr
        """) + extra)
    return p


def _temps(folder: pathlib.Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if ".tmp" in p.name)


def _pixels(path):
    ds = geoillum.open_stack(path)
    return {k: np.asarray(ds[k].values) for k in ds.data_vars}


def _assert_same_pixels(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture
def terminal_signals():
    """SIGINT, SIGTERM and SIGHUP at a terminal's dispositions for the test, restored after: a
    test process started in the background by a script inherits SIGINT ignored (and Python
    then leaves it so), and geoillum keeps an inherited ignore (see the nohup test)."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    for s, h in saved.items():
        if h == signal.SIG_IGN:
            signal.signal(s, signal.default_int_handler if s == signal.SIGINT else signal.SIG_DFL)
    yield
    for s, h in saved.items():
        signal.signal(s, h)


def _stop_when(proc, ready, sig, *, group=False):
    """Poll until ``ready()`` (or fail if the run ends first), then send ``sig``; return (rc, stderr)."""
    t0 = time.monotonic()
    while not ready():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the run ended (rc {proc.returncode}) before it could be stopped:\n{err[-2000:]}")
        if time.monotonic() - t0 > WAIT_S:
            proc.kill()
            pytest.fail(f"nothing to stop at after {WAIT_S:.0f} s")
        time.sleep(0.002)
    if group:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=WAIT_S)
    return proc.returncode, err


def test_sigterm_mid_write_exits_143_leaves_no_temp_and_the_rerun_resumes_bit_identical(tmp_path, capsys):
    ref = tmp_path / "ref"
    job.run_job(load_config(_config(ref)), progress=False)
    cfg = _config(tmp_path / "run")
    proc = subprocess.Popen([str(GEOILLUM), "run", str(cfg), "--no-progress"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = tmp_path / "run" / "out"

    def writing_a_timestep():  # a timestep part is finished and the next one's temp file is on disk
        return out.is_dir() and any(out.glob(".stack.exr.*.parts/stack_*Z.exr")) \
            and any(out.glob(".stack.exr.*.parts/.*.tmp-*.exr"))

    rc, err = _stop_when(proc, writing_a_timestep, signal.SIGTERM)
    assert rc == 143, err
    assert MESSAGE in err and "Traceback" not in err, err
    assert _temps(tmp_path) == []  # hidden temp files included
    assert not (out / "stack.exr").exists()
    done = len(list(out.glob(".stack.exr.*.parts/stack_*Z.exr")))
    assert 1 <= done < N_MANY
    assert main(["run", str(cfg), "--no-progress"]) == 0
    assert f"{N_MANY - done} timestep(s) computed, {done} resumed" in capsys.readouterr().out
    _assert_same_pixels(_pixels(out / "stack.exr"), _pixels(ref / "out" / "stack.exr"))


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)],
                         ids=["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_signal_in_process_unwinds_like_ctrl_c_and_main_restores_the_handlers(tmp_path, monkeypatch, capsys,
                                                                                terminal_signals, sig, code):
    cfg = _config(tmp_path, times=FEW)
    real, calls = engine.light_timestep, {"n": 0}

    def signalled_at_the_third(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            os.kill(os.getpid(), sig)  # delivered to this (the main) thread at the next bytecode
        return real(*a, **k)

    monkeypatch.setattr(job, "light_timestep", signalled_at_the_third)
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)}
    assert main(["run", str(cfg), "--no-progress"]) == code
    assert MESSAGE in capsys.readouterr().err
    assert {s: signal.getsignal(s) for s in before} == before
    assert _temps(tmp_path) == [] and not (tmp_path / "out" / "stack.exr").exists()
    monkeypatch.setattr(job, "light_timestep", real)
    assert main(["run", str(cfg), "--no-progress"]) == 0
    assert "2 timestep(s) computed, 2 resumed" in capsys.readouterr().out


def test_a_repeated_sigterm_does_not_cut_the_cleanup_short():
    cleaned = []
    with terminate_as_interrupt():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # not reached: the handler raises at once
        except Terminated as exc:
            assert exc.signum == signal.SIGTERM
            os.kill(os.getpid(), signal.SIGTERM)  # impatience: a second kill while cleaning up
            cleaned.append(True)
    assert cleaned == [True]


TILES = "  tiles: {side_cells: 60}\n"  # 4 tiles


def test_sigterm_to_a_distributed_run_and_its_workers_leaves_no_temp_and_the_tiles_resume(tmp_path):
    """Stopped as a batch system stops a job: SIGTERM to the whole process group, the local
    cluster's worker processes included, while a worker writes a part; workers run no cleanup,
    so the client removes what they left once its own cluster is closed."""
    pytest.importorskip("distributed")
    from geoillum.io.tiles import open_mosaic

    ref = tmp_path / "ref"
    job.run_job(load_config(_config(ref, extra=TILES)), progress=False)
    cfg = _config(tmp_path / "run", extra=TILES)
    proc = subprocess.Popen([str(GEOILLUM), "run", str(cfg), "--no-progress", "--scheduler", "local:2"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    tiles = tmp_path / "run" / "out" / "stack_tiles"

    def a_tile_done_and_a_worker_writing():
        return tiles.is_dir() and any(tiles.glob("r*_c*.exr")) and any(tiles.glob(".*.parts/.*.tmp-*.exr"))

    rc, err = _stop_when(proc, a_tile_done_and_a_worker_writing, signal.SIGTERM, group=True)
    assert rc == 143, err
    assert MESSAGE in err and "Traceback" not in err, err
    assert _temps(tmp_path) == []
    assert not (tiles / "manifest.json").exists()
    finished = {p.name: p.stat().st_mtime_ns for p in tiles.glob("r*_c*.exr")}
    s = job.run_job(load_config(cfg), progress=False)  # resumed in process
    assert s.tiles["reused"] == len(finished) >= 1
    assert {n: (tiles / n).stat().st_mtime_ns for n in finished} == finished  # not rewritten
    a, b = open_mosaic(tiles), open_mosaic(ref / "out" / "stack_tiles")
    _assert_same_pixels({k: a[k].values for k in a.data_vars}, {k: b[k].values for k in b.data_vars})


def test_a_signal_ignored_by_whoever_started_the_run_stays_ignored(tmp_path):
    """``nohup geoillum run …``: SIGHUP (the terminal closing) was ignored when the run started,
    so it does not stop the run, which finishes and exits 0; SIGTERM still stops it (143)."""
    cfg = _config(tmp_path)
    start = ("import os, signal, sys\n"
             "signal.signal(signal.SIGHUP, signal.SIG_IGN)\n"  # what nohup does
             "signal.signal(signal.SIGTERM, signal.SIG_DFL)\n"
             "os.execv(sys.argv[1], sys.argv[1:])")
    proc = subprocess.Popen([sys.executable, "-c", start, str(GEOILLUM), "run", str(cfg), "--no-progress"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = tmp_path / "out"
    rc, err = _stop_when(proc, lambda: out.is_dir() and any(out.glob(".stack.exr.*.parts/stack_*Z.exr")),
                         signal.SIGHUP)
    assert rc == 0, err
    assert (out / "stack.exr").is_file() and "interrupted" not in err
