"""``magswim.sweeps.map``: labelled results, per-task regions, resume, worker recovery, errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from magswim import sweeps
from magswim.sweeps import SweepError

from . import _cells

TESTS_DIR = Path(__file__).resolve().parents[1]
A = np.arange(6.0)
B = np.linspace(0.0, 1.0, 5)
COORDS = {"a": A, "b": B}
BACKENDS = ["npz"] + (["zarr"] if sweeps.have_zarr() else [])


def _expected():
    g1, g2 = np.meshgrid(A, B, indexing="ij")
    return g1**2 + g2, np.stack([g1, g2, g1 * g2], -1)


def _arr(res, name):
    return np.asarray(res[name])


def test_serial_map_is_labelled_and_exact():
    res = sweeps.map(_cells.poly, COORDS, static={"scale": 2.0}, scheduler="serial", chunks=2)
    s, v = _expected()
    np.testing.assert_array_equal(_arr(res, "s"), 2.0 * s)
    np.testing.assert_array_equal(_arr(res, "v"), v)
    np.testing.assert_array_equal(_arr(res, "z"), A[:, None] + 1j * B[None, :])
    assert np.all(_arr(res, "cell_done"))
    if hasattr(res, "dims") and hasattr(res, "sel"):  # xarray
        assert res["s"].dims == ("a", "b")
        assert res["v"].dims == ("a", "b", "v_dim0")
        assert float(res["s"].sel(a=3.0, b=0.5)) == pytest.approx(2.0 * (9 + 0.5))


@pytest.mark.parametrize("backend", BACKENDS)
def test_store_roundtrip_and_progress(tmp_path, backend):
    calls = []
    store = tmp_path / f"sweep.{backend}"
    res = sweeps.map(_cells.poly, COORDS, store=store, backend=backend, scheduler="serial",
                     chunks={"a": 4, "b": 2}, progress=lambda d, t: calls.append((d, t)))
    assert calls[0] == (0, 30) and calls[-1] == (30, 30)
    assert all(x[0] <= y[0] for x, y in zip(calls, calls[1:], strict=False))
    # a rerun finds everything done and computes nothing
    calls2 = []
    res2 = sweeps.map(_cells.poly, COORDS, store=store, backend=backend, scheduler="serial",
                      chunks={"a": 4, "b": 2}, progress=lambda d, t: calls2.append((d, t)))
    assert calls2 == [(30, 30)]
    for k in ("s", "v", "z"):
        np.testing.assert_array_equal(_arr(res2, k), _arr(res, k))
    if backend == "zarr":
        import xarray as xr

        ds = xr.open_zarr(store)
        assert ds["s"].dims == ("a", "b") and bool(ds["cell_done"].all())


_KILL_SCRIPT = textwrap.dedent("""
    import sys
    from magswim import sweeps
    from sweeps import _cells
    import numpy as np
    sweeps.map(_cells.logged, {"a": np.arange(6.0), "b": np.linspace(0.0, 1.0, 5)},
               static={"log_dir": sys.argv[1], "delay": 0.1}, store=sys.argv[2],
               backend=sys.argv[3], scheduler="serial", chunks={"a": 1, "b": 2},
               outputs={"s": "float64", "v": {"dims": ["k"], "shape": [3]}})
""")


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
def test_sweep_killed_with_sigkill_resumes_to_the_same_result(tmp_path, backend):
    """SIGKILL the sweeping process mid-run; the rerun computes only the missing chunks and
    equals an uninterrupted sweep cell for cell."""
    log1 = tmp_path / "log1"
    log1.mkdir()
    store = tmp_path / f"killed.{backend}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR),
                                                         os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", _KILL_SCRIPT, str(log1), str(store), backend],
                            env=env, cwd=str(TESTS_DIR), stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while len(list(log1.iterdir())) < 4 and time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"sweep process ended early: {proc.stderr.read().decode()}")
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    n_chunks = 6 * 3
    started = len(list(log1.iterdir()))
    assert 4 <= started < n_chunks
    # what the store says is finished right now
    outputs = {"s": "float64", "v": {"dims": ["k"], "shape": [3]}}
    log2 = tmp_path / "log2"
    log2.mkdir()
    static = {"log_dir": str(log2), "delay": 0.1}
    with pytest.raises(ValueError, match="holds a different sweep"):
        # the static parameters are part of the identity: a changed log_dir is refused
        sweeps.map(_cells.logged, COORDS, static=static, store=store, backend=backend,
                   scheduler="serial", chunks={"a": 1, "b": 2}, outputs=outputs)
    static = {"log_dir": str(log1), "delay": 0.1}
    before = len(list(log1.iterdir()))
    res = sweeps.map(_cells.logged, COORDS, static=static, store=store, backend=backend,
                     scheduler="serial", chunks={"a": 1, "b": 2}, outputs=outputs)
    resumed = len(list(log1.iterdir())) - before
    assert 0 < resumed <= n_chunks - (started - 1)  # at most the unfinished + the one killed
    ref = sweeps.map(_cells.logged, COORDS, static={"log_dir": str(log2)}, scheduler="serial",
                     chunks={"a": 1, "b": 2}, outputs=outputs)
    for k in ("s", "v"):
        np.testing.assert_array_equal(_arr(res, k), _arr(ref, k))
    assert np.all(_arr(res, "cell_done"))


def test_interrupted_by_an_error_keeps_finished_cells_and_resumes(tmp_path):
    log = tmp_path / "log"
    log.mkdir()
    flag = tmp_path / "fail"
    flag.write_text("1")
    store = tmp_path / "err.npz"
    kw = dict(static={"log_dir": str(log), "fail_flag": str(flag)}, store=store, backend="npz",
              scheduler="serial", chunks={"a": 1, "b": 5})
    with pytest.raises(SweepError, match=r"chunk \(2, 0\) \(a=2\.0, b=0\.0\.\.1\.0\)"):
        sweeps.map(_cells.logged, COORDS, **kw)
    assert len(list((store / "chunks").iterdir())) == 2  # a = 0 and a = 1 are kept
    flag.unlink()
    n0 = len(list(log.iterdir()))
    res = sweeps.map(_cells.logged, COORDS, **kw)
    assert len(list(log.iterdir())) - n0 == 4  # only a = 2..5 recomputed
    np.testing.assert_array_equal(_arr(res, "s"), _expected()[0])


@pytest.mark.parametrize("backend", BACKENDS[-1:])
def test_killed_worker_process_is_replaced(tmp_path, monkeypatch, backend):
    """A worker that dies (os._exit) on its first try of two chunks: the pool is rebuilt and
    the sweep completes with the right values."""
    crash = tmp_path / "crash"
    crash.mkdir()
    (crash / "crash").write_text("1_0\n2_1\n")
    monkeypatch.setenv("MAGSWIM_SWEEP_TEST_CRASH_DIR", str(crash))
    store = tmp_path / f"crash.{backend}"
    res = sweeps.map(_cells.poly, COORDS, store=store, backend=backend, scheduler="processes",
                     max_workers=2, chunks={"a": 2, "b": 3},
                     outputs={"s": "float64", "v": {"dims": ["k"], "shape": [3]},
                              "z": "complex128"})
    assert (crash / "crashed-1_0").exists() and (crash / "crashed-2_1").exists()
    s, v = _expected()
    np.testing.assert_array_equal(_arr(res, "s"), s)
    np.testing.assert_array_equal(_arr(res, "v"), v)
    assert np.all(_arr(res, "cell_done"))


def test_worker_that_always_dies_gives_up_with_a_clear_error(tmp_path):
    with pytest.raises(SweepError, match=r"worker processes died 1 times .* retries=0"):
        sweeps.map(_cells.always_crash, {"a": [1.0, 2.0]}, scheduler="processes",
                   max_workers=1, retries=0, outputs={"x": "float64"}, chunks=1)


def test_bad_input_fails_early_and_leaves_results_intact(tmp_path):
    store = tmp_path / "good.npz"
    sweeps.map(_cells.poly, COORDS, store=store, backend="npz", scheduler="serial", chunks=3)
    files = sorted(p.name for p in (store / "chunks").iterdir())
    stamp = {p: p.stat().st_mtime_ns for p in (store / "chunks").iterdir()}
    with pytest.raises(ValueError, match=r"coords\['b'\] must be a non-empty 1-D array, got "
                                         r"shape \(0,\)"):
        sweeps.map(_cells.poly, {"a": A, "b": []}, store=store, scheduler="serial")
    with pytest.raises(ValueError, match=r"coords must be a non-empty mapping"):
        sweeps.map(_cells.poly, {}, scheduler="serial")
    with pytest.raises(ValueError, match=r"chunks\['a'\] must be an integer >= 1, got 0"):
        sweeps.map(_cells.poly, COORDS, chunks={"a": 0}, store=store)
    with pytest.raises(ValueError, match=r"scheduler must be one of .*got 'udp://x:1'"):
        sweeps.map(_cells.poly, COORDS, scheduler="udp://x:1", store=store)
    with pytest.raises(ValueError, match=r"tcp://HOST:PORT.*got 'tcp://nohost'"):
        sweeps.map(_cells.poly, COORDS, scheduler="tcp://nohost", store=store)
    with pytest.raises(ValueError, match=r"holds a different sweep \(coordinate 'a'"):
        sweeps.map(_cells.poly, {"a": A + 1, "b": B}, store=store, backend="npz",
                   scheduler="serial", chunks=3)
    with pytest.raises(ValueError, match=r"max_workers must be an integer >= 1, got 0"):
        sweeps.map(_cells.poly, COORDS, max_workers=0)
    with pytest.raises(ValueError, match=r"coords\['a'\] must not repeat values"):
        sweeps.map(_cells.poly, {"a": [1.0, 1.0]}, scheduler="serial")
    (tmp_path / "plain").write_text("x")
    with pytest.raises(ValueError, match=r"exists and is not a magswim sweep store"):
        sweeps.map(_cells.poly, COORDS, store=tmp_path / "plain", scheduler="serial")
    assert sorted(p.name for p in (store / "chunks").iterdir()) == files
    assert {p: p.stat().st_mtime_ns for p in (store / "chunks").iterdir()} == stamp


@pytest.mark.slow
def test_unreachable_scheduler_is_a_value_error(tmp_path):
    # the test environment has the cluster extra (dask.distributed)
    store = tmp_path / "s.npz"
    tic = time.monotonic()
    with pytest.raises(ValueError, match=r"scheduler 'tcp://127\.0\.0\.1:9' is unreachable"):
        sweeps.map(_cells.poly, COORDS, scheduler="tcp://127.0.0.1:9", store=store,
                   connect_timeout=2.0)
    assert time.monotonic() - tic < 30
    assert not store.exists()


def test_dask_local_cluster_matches_serial(tmp_path):
    store = tmp_path / "dask.npz"
    res = sweeps.map(_cells.poly, COORDS, store=store, backend="npz", scheduler="local",
                     max_workers=2, chunks={"a": 3, "b": 5},
                     outputs={"s": "float64", "v": {"dims": ["k"], "shape": [3]},
                              "z": "complex128"})
    s, v = _expected()
    np.testing.assert_array_equal(_arr(res, "s"), s)
    np.testing.assert_array_equal(_arr(res, "v"), v)


@pytest.mark.slow
def test_real_tcp_scheduler_with_a_separate_worker_process(tmp_path):
    """A Dask scheduler and a worker started as their own processes (as on a cluster), reached
    only through its ``tcp://`` address; the result equals the serial one."""
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(TESTS_DIR.parent), os.environ.get("PYTHONPATH", "")])}
    procs = [subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1",
             "--nthreads", "1", "--no-dashboard", "--local-directory", str(tmp_path / "w")],
            env=env, cwd=str(TESTS_DIR.parent), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        store = tmp_path / "tcp.npz"
        res = sweeps.map(_cells.poly, COORDS, store=store, backend="npz", scheduler=address,
                         chunks={"a": 2, "b": 5}, connect_timeout=30.0,
                         outputs={"s": "float64", "v": {"dims": ["k"], "shape": [3]},
                                  "z": "complex128"})
        s, v = _expected()
        np.testing.assert_array_equal(_arr(res, "s"), s)
        np.testing.assert_array_equal(_arr(res, "v"), v)
        assert np.all(_arr(res, "cell_done"))
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs[::-1]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
