"""Run records: one run, one record; runs never mixed on reading; documents complete."""

from __future__ import annotations

import json
import os
import time

import pytest

from magswim.lab.record import (
    DATA_KEYS,
    RunRecorder,
    list_runs,
    read_record,
    read_runs,
)


def _legacy_two_runs(p):
    # what the old recorder wrote when a run was appended to a finished one and then killed:
    # documents without run ids, a second start line, no second stop
    lines = [
        {"type": "start", "time": 1.0, "config": {"n": 1}},
        {"type": "sample", "k": 0, "t": 0.0},
        {"type": "sample", "k": 1, "t": 0.02},
        {"type": "stop", "time": 2.0, "status": "success", "reason": ""},
        {"type": "start", "time": 3.0, "config": {"n": 2}},
        {"type": "sample", "k": 0, "t": 0.0},
    ]
    p.write_text("".join(json.dumps(d) + "\n" for d in lines) + '{"type": "sam')


def test_a_finished_run_followed_by_a_killed_one_reads_as_two_runs(tmp_path):
    p = tmp_path / "old.jsonl"
    _legacy_two_runs(p)
    runs = read_runs(p)
    assert [r.status for r in runs] == ["success", "incomplete"]
    assert [len(r.samples) for r in runs] == [2, 1]
    assert runs[0].start["config"]["n"] == 1 and runs[1].start["config"]["n"] == 2
    assert runs[1].truncated_lines == 1
    with pytest.raises(ValueError, match="holds 2 runs"):
        read_record(p)


def test_recording_into_a_file_that_holds_a_run_is_refused(tmp_path):
    p = tmp_path / "r.jsonl"
    rec = RunRecorder(p)
    rec.start({})
    rec.stop("success")
    before = p.read_bytes()
    with pytest.raises(ValueError, match="already holds a run"):
        RunRecorder(p)
    assert p.read_bytes() == before  # nothing recorded is lost


def test_a_directory_gets_one_file_per_run(tmp_path):
    d = tmp_path / "runs"
    ids = []
    for status in ("success", "abort"):
        rec = RunRecorder(d)
        rec.start({"x": 1})
        rec.descriptor()
        rec.sample(k=0, t=0.0, B=[0.0, 1e-3])
        rec.stop(status, "because")
        ids.append(rec.run_id)
        assert rec.path == d / f"{rec.run_id}.jsonl"
    assert ids[0] != ids[1]
    runs = list_runs(d)
    assert sorted(r.run_id for r in runs) == sorted(ids)
    assert sorted(r.status for r in runs) == ["abort", "success"]


def test_documents_carry_run_id_version_host_and_units(tmp_path):
    from magswim import __version__

    rec = RunRecorder(tmp_path / "r.jsonl")
    rec.start({"a": 1}, clock="virtual", calibration={"coils": {}})
    rec.descriptor()
    rec.sample(k=0, t=0.0, I=None)
    rec.event("note", 0.0, text="hi")
    rec.stop("fail", "E_STOP", safe=True, link_health={"retries": 2})
    docs = [json.loads(x) for x in (tmp_path / "r.jsonl").read_text().splitlines()]
    assert [d["type"] for d in docs] == ["start", "descriptor", "sample", "event", "stop"]
    assert {d["run"] for d in docs} == {rec.run_id}
    start, desc, stop = docs[0], docs[1], docs[-1]
    assert start["version"] == __version__ and start["host"]["pid"] == os.getpid()
    assert start["clock"] == "virtual" and start["schema"] == 2
    assert desc["data_keys"]["I"]["unit"] == "A" and desc["data_keys"]["B"]["unit"] == "T"
    assert set(desc["data_keys"]) == set(DATA_KEYS)
    assert stop["status"] == "fail" and stop["n_samples"] == 1 and stop["n_events"] == 1
    log = read_record(tmp_path / "r.jsonl")
    assert log.summary()["link_health"] == {"retries": 2}
    assert log.array("I").shape == (1,)  # a failed read is NaN


def test_samples_reach_the_os_at_once_and_the_disk_within_the_fsync_interval(tmp_path):
    # each line is flushed to the operating system as it is recorded (another reader sees it
    # at once, and a killed process cannot lose it); the background thread fsyncs
    p = tmp_path / "r.jsonl"
    rec = RunRecorder(p, fsync_interval=0.2)
    rec.start({})
    n0 = rec.fsyncs  # the start document is fsync'ed at once
    assert n0 >= 1
    for k in range(50):
        rec.sample(k=k, t=0.02 * k)
        assert len(read_record(p).samples) == k + 1
    deadline = time.monotonic() + 30.0
    while rec.fsyncs == n0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.fsyncs > n0
    assert read_record(p).status == "incomplete"
    rec.stop("success")
    assert read_record(p).status == "success"


def test_bad_status_and_interval_are_refused(tmp_path):
    with pytest.raises(ValueError, match="fsync_interval"):
        RunRecorder(tmp_path / "a.jsonl", fsync_interval=0)
    assert not (tmp_path / "a.jsonl").exists()
    rec = RunRecorder(tmp_path / "b.jsonl")
    with pytest.raises(ValueError, match="status"):
        rec.stop("great")
    rec.close()
