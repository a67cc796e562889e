"""Experiment runner, end to end in hardware-in-the-loop mode: the real CoilDriver over a pty to
the byte-level RoboClaw emulator, a simulated swimmer in the emulated coils' field, a rendered
camera and the real tracker.

The in-process runs use a :class:`~magswim.lab.clock.VirtualClock` shared by the loop, the
driver's heartbeat, the emulator's coil physics and the rendered camera: every control period is
exactly 1/rate_hz, so the assertions hold on a saturated machine. Signals and kills run in a
subprocess against an emulator on the real clock (the controller's own serial timeout is real
time)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from magswim.fields import classic
from magswim.lab.clock import VirtualClock
from magswim.lab.coils import CoilSystem, HelmholtzPair
from magswim.lab.emulator import RoboClawEmulator
from magswim.lab.roboclaw import CoilDriver, CoilLimits, StatusFlag
from magswim.lab.runner import Experiment, SimulatedRig, TrackingSuspender, read_record
from magswim.lab.tracking import PixelCalibration, Tracker
from magswim.presets import PAPER, paper_swimmer


def coils() -> CoilSystem:
    mk = dict(radius=0.05, turns=200, wire_resistance=2.0, inductance=5e-3)
    return CoilSystem(
        HelmholtzPair(axis="x", **mk),
        HelmholtzPair(axis="y", **mk),
        supply_voltage=24.0,
        max_current=3.0,
    )


def virtual_driver(rig: SimulatedRig, **kw) -> CoilDriver:
    # nothing waits in real time on a virtual clock: a generous wire timeout
    return CoilDriver(rig.driver_url, clock=rig.clock, reply_timeout=0.5, **kw)


def hil_experiment(rig, record, duration=2.0, camera=True, **kw):
    sw = rig.swimmer
    tracker = (
        Tracker(sw.lengths, rig.width, PixelCalibration(1e4, (320, 240)), head_hint=(0.0, 0.0))
        if camera
        else None
    )
    return Experiment(
        coils=rig.coils,
        driver=kw.pop("driver", None) or virtual_driver(rig),
        limits=kw.pop("limits", CoilLimits(0.9, 3.0)),
        rate_hz=50,
        duration=duration,
        record=record,
        field_program=classic(PAPER.b0, PAPER.omega),
        camera=rig.camera if camera else None,
        tracker=tracker,
        camera_every=kw.pop("camera_every", 2),
        clock=rig.clock,
        warmup=[lambda: rig.warmup(tracker)],
        **kw,
    )


def rl_currents(duty, v_batt, r, ind, dt):
    """R-L closed form: the current at the start of period k, the duty of period k-1 applied
    over dt from the current at the start of period k-1 (exact exponential solution)."""
    out = np.zeros_like(duty)
    decay = np.exp(-dt * r / ind)
    for k in range(1, len(duty)):
        target = duty[k - 1] * v_batt / r
        out[k] = target + (out[k - 1] - target) * decay
    return out


def test_hardware_in_the_loop_run(tmp_path):
    sw = paper_swimmer()
    cs = coils()
    with SimulatedRig.virtual(sw, cs, px_per_m=1e4) as rig:
        exp = hil_experiment(rig, tmp_path / "run.jsonl", config={"test": "hil"})
        res = exp.run()
        plant_final = rig.plant.q.copy()
        rig_truth = list(rig.camera.truth)
        duties_after = rig.emulator.duties
    assert res.status == "success" and res.exit_code == 0
    log = read_record(res.record)
    assert log.status == "success" and log.start["config"]["test"] == "hil"
    assert log.start["clock"] == "virtual" and log.descriptor["data_keys"]["I"]["unit"] == "A"
    assert len(log.samples) == 101 and log.stop["safe"] is True
    assert duties_after == (0.0, 0.0)
    # on the virtual clock every period lasts exactly 20 ms
    t = log.array("t")
    np.testing.assert_allclose(np.diff(t), 0.02, rtol=0, atol=1e-12)
    assert np.all(log.array("lag") == 0.0)
    # the measured currents are the R-L closed form driven by the commanded duties, to the
    # controller's 10 mA resolution (command 49 reports counts of 10 mA)
    duty = log.array("duty")
    current = log.array("I")
    for ch in range(2):
        ref = rl_currents(duty[:, ch], 24.0, 2.0, 5e-3, 0.02)
        np.testing.assert_allclose(current[:, ch], ref, rtol=0, atol=0.005 + 1e-9)
    # the swimmer swam forwards in the emulated field, and the tracker saw it
    assert plant_final[0] > 0.3e-3
    poses = log.array("pose")[::2]  # the camera is read every second period
    ok = ~np.isnan(poses[:, 0])
    assert ok.mean() > 0.9
    # the tracked poses agree with the ground truth of the frames the camera rendered
    truth = np.array([tr.poses[0] for tr in rig_truth])
    assert len(truth) == ok.size
    err = np.hypot(*(poses[ok, :2] - truth[ok, :2]).T)
    assert err.max() < 0.05e-3
    assert np.abs(poses[ok, 2:] - truth[ok, 2:]).max() < 0.02


def test_hil_run_is_the_same_twice(tmp_path):
    # a virtual clock makes the run a function of its inputs alone (seeded camera noise)
    out = []
    for i in range(2):
        with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
            res = hil_experiment(rig, tmp_path / f"r{i}.jsonl", duration=1.0).run()
        log = read_record(res.record)
        out.append((log.array("I"), log.array("pose")))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_waveform_beyond_the_limits_is_refused_before_anything_moves(tmp_path):
    cs = coils()
    with RoboClawEmulator(resistance=2.0, inductance=5e-3) as emu:
        port = emu.port
        exp = Experiment(
            coils=cs,
            driver=CoilDriver(port),
            limits=CoilLimits(0.9, 3.0),
            rate_hz=50,
            duration=1.0,
            record=tmp_path / "r.jsonl",
            field_program=classic(0.5, 2 * np.pi),
        )  # 0.5 T: far too strong
        with pytest.raises(ValueError, match="current"):
            exp.run()
        assert emu.received == []
    assert not (tmp_path / "r.jsonl").exists()


def test_recording_over_a_finished_run_is_refused_before_anything_moves(tmp_path):
    rec = tmp_path / "r.jsonl"
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
        hil_experiment(rig, rec, duration=0.2, camera=False).run()
        before = rec.read_bytes()
        n_packets = len(rig.emulator.received)
        with pytest.raises(ValueError, match="already holds a run"):
            hil_experiment(rig, rec, duration=0.2, camera=False).run()
        assert len(rig.emulator.received) == n_packets  # no byte sent
    assert rec.read_bytes() == before
    assert read_record(rec).status == "success"


def test_bad_runner_parameters():
    cs = coils()
    u = classic(PAPER.b0, PAPER.omega)
    with pytest.raises(ValueError, match="rate_hz must be in"):
        Experiment(cs, None, None, rate_hz=0, duration=1, record="x", field_program=u)
    with pytest.raises(ValueError, match="duration must be > 0"):
        Experiment(cs, None, None, rate_hz=50, duration=-1, record="x", field_program=u)
    with pytest.raises(ValueError, match="exactly one of"):
        Experiment(cs, None, None, rate_hz=50, duration=1, record="x")
    with pytest.raises(ValueError, match="suspender needs a camera"):
        Experiment(
            cs,
            None,
            None,
            rate_hz=50,
            duration=1,
            record="x",
            field_program=u,
            suspender=TrackingSuspender(),
        )
    with pytest.raises(ValueError, match="lost_after_s"):
        TrackingSuspender(lost_after_s=-1)


def test_estop_during_a_run_stops_it_with_fail_and_the_reason(tmp_path):
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
        rig.emulator.schedule_estop(1.0)  # E-stop pressed 1 s into the run
        exp = hil_experiment(rig, tmp_path / "r.jsonl", duration=3.0, camera=False)
        with pytest.raises(Exception, match="E_STOP"):
            exp.run()
        duties = rig.emulator.duties
    log = read_record(tmp_path / "r.jsonl")
    assert log.status == "fail" and "E_STOP" in log.reason
    assert duties == (0.0, 0.0)
    (ev,) = log.events_of("status_fault")
    assert ev["status"] & int(StatusFlag.E_STOP)
    # the status word is read at 5 Hz: the run stops within one status period of the E-stop
    assert 1.0 <= log.samples[-1]["t"] <= 1.0 + 0.2 + 1e-9
    assert log.stop["safe"] is True and log.stop["exit_code"] == 1


def test_a_dropped_reply_is_retried_and_recorded(tmp_path):
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:

        def on_tick(k, t):
            if k == 10:
                rig.emulator.drop_replies(1)

        exp = hil_experiment(rig, tmp_path / "r.jsonl", duration=0.5, camera=False, on_tick=on_tick)
        res = exp.run()
    log = read_record(res.record)
    assert log.status == "success"
    assert [e["kind"] for e in log.events if e["kind"].startswith("link.")].count("link.retry") >= 1
    assert log.stop["link_health"]["retries"] >= 1
    assert log.stop["link_health"]["timeouts"] >= 1


def test_overcurrent_sample_is_written(tmp_path):
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
        exp = hil_experiment(
            rig, tmp_path / "r.jsonl", duration=1.0, camera=False, limits=CoilLimits(0.9, 0.2)
        )
        with pytest.raises(Exception, match="over-current"):
            exp.run()
    log = read_record(tmp_path / "r.jsonl")
    assert log.status == "fail"
    last = log.samples[-1]
    assert last["I"] is not None and max(abs(x) for x in last["I"]) > 0.2


class BlankingCamera:
    """The rig's camera with the swimmer out of view (an empty frame) in a time window: what a
    camera shows when the swimmer leaves the field of view."""

    def __init__(self, camera, clock, start, stop):
        self.camera, self.clock, self.start, self.stop = camera, clock, start, stop

    def read(self):
        frame, t = self.camera.read()
        if frame is not None and self.start <= self.clock.now() < self.stop:
            frame = np.full_like(frame, int(np.median(frame)))
        return frame, t


def test_tracking_loss_pauses_then_resumes(tmp_path):
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
        rig.camera = BlankingCamera(rig.camera, rig.clock, 0.5, 1.2)
        exp = hil_experiment(
            rig, tmp_path / "r.jsonl", duration=2.0, suspender=TrackingSuspender(0.2, 1.0)
        )
        res = exp.run()
    log = read_record(res.record)
    assert log.status == "success"
    kinds = [e["kind"] for e in log.events]
    assert "tracking_lost" in kinds and "suspend" in kinds and "resume" in kinds
    (sus,) = log.events_of("suspend")
    (resume,) = log.events_of("resume")
    assert 0.7 - 1e-9 <= sus["t"] <= 0.8 + 1e-9  # lost at 0.5 s, paused once > 0.2 s
    assert 1.2 - 1e-9 <= resume["t"] <= 1.3 + 1e-9
    paused = [s for s in log.samples if s["state"] == "paused"]
    assert paused and all(s["B"] == [0.0, 0.0] and s["duty"] == [0.0, 0.0] for s in paused)
    assert all(sus["t"] - 1e-9 <= s["t"] < resume["t"] for s in paused)


def test_tracking_not_regained_aborts(tmp_path):
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
        rig.camera = BlankingCamera(rig.camera, rig.clock, 0.3, 99.0)
        exp = hil_experiment(
            rig, tmp_path / "r.jsonl", duration=3.0, suspender=TrackingSuspender(0.2, 0.5)
        )
        res = exp.run()
        duties = rig.emulator.duties
    assert res.status == "abort" and res.exit_code == 130
    assert "not regained" in res.reason and duties == (0.0, 0.0)
    log = read_record(res.record)
    assert log.status == "abort" and log.events_of("suspend_abort")
    assert log.samples[-1]["t"] <= 0.3 + 0.2 + 0.5 + 0.1


SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    from magswim.fields import classic
    from magswim.lab.clock import VirtualClock
    from magswim.lab.coils import CoilSystem, HelmholtzPair
    from magswim.lab.roboclaw import CoilDriver, CoilLimits
    from magswim.lab.runner import Experiment
    mk = dict(radius=0.05, turns=200, wire_resistance=2.0, inductance=5e-3)
    cs = CoilSystem(HelmholtzPair(axis="x", **mk), HelmholtzPair(axis="y", **mk),
                    supply_voltage=24.0, max_current=3.0)
    clock = VirtualClock()
    ready = int(sys.argv[3])
    exp = Experiment(coils=cs, driver=CoilDriver(sys.argv[1], clock=clock, reply_timeout=0.5),
                     limits=CoilLimits(0.9, 3.0), rate_hz=50, duration=600.0,
                     record=sys.argv[2], field_program=classic(3e-3, 2 * np.pi), clock=clock,
                     on_tick=lambda k, t: print("tick", k, flush=True) if k == ready else None)
    res = exp.run()
    print("status", res.status, flush=True)
    sys.exit(res.exit_code)
""")


def _start_run(tmp_path, port, ready):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    rec = tmp_path / "run.jsonl"
    proc = subprocess.Popen(
        [sys.executable, str(script), port, str(rec), str(ready)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    line = ""
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith("tick") or not line:
            break
    assert line.startswith("tick"), proc.stderr.read()
    return proc, rec


# random points of the run (seeded so a failure can be replayed)
POINTS = random.Random(11).sample(range(3, 200), 4)


@pytest.mark.parametrize("sig, ready", [(signal.SIGINT, POINTS[0]), (signal.SIGTERM, POINTS[1])])
def test_ctrl_c_and_sigterm_stop_safely(tmp_path, sig, ready):
    with RoboClawEmulator(resistance=2.0, inductance=5e-3) as emu:
        proc, rec = _start_run(tmp_path, emu.port, ready)
        os.kill(proc.pid, sig)
        out, err = proc.communicate(timeout=60)
        assert "status abort" in out, err
        assert proc.returncode == 130
        log = read_record(rec)
        assert log.status == "abort" and log.stop["safe"] is True
        assert signal.Signals(sig).name in log.reason or "Ctrl-C" in log.reason
        assert len(log.samples) >= ready
        assert emu.duties == (0.0, 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("ready", POINTS[2:])
def test_kill_leaves_a_readable_record_and_the_controller_stops(tmp_path, ready):
    with RoboClawEmulator(resistance=2.0, inductance=5e-3) as emu:
        proc, rec = _start_run(tmp_path, emu.port, ready)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        log = read_record(rec)
        assert log.status == "incomplete" and log.start is not None
        assert log.descriptor is not None
        # every sample the loop recorded before the kill is there (written to the OS at once;
        # on_tick(ready) runs after sample ready)
        assert len(log.samples) >= ready + 1
        # the controller's own serial timeout (0.4 s, programmed on connect) zeroes the coils
        # 0.4 s after the last valid packet (the emulator's timer, in its own time)
        deadline = time.monotonic() + 30.0
        while emu.duties != (0.0, 0.0) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert emu.duties == (0.0, 0.0)
        assert emu.timeout_stops[-1] - emu.last_valid_time == pytest.approx(0.4, abs=1e-9)


def test_controller_going_silent_fails_the_run_safely(tmp_path):
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:

        def on_tick(k, t):
            if k == 5:
                rig.emulator.go_silent()

        exp = hil_experiment(
            rig,
            tmp_path / "r.jsonl",
            duration=2.0,
            camera=False,
            on_tick=on_tick,
            driver=CoilDriver(rig.driver_url, clock=rig.clock, reply_timeout=0.05),
        )
        with pytest.raises(Exception, match="(?i)timeout|no reply|silent"):
            exp.run()
        log = read_record(tmp_path / "r.jsonl")
        assert log.status == "fail"
        # the driver faults after 3 failed transactions in a row (duty, currents, duty)
        assert 6 <= len(log.samples) <= 8
        assert log.stop["link_health"]["failed_transactions"] >= 3


# ------------------------------------------------------------------------------ the CLI


def _cli(args):
    from click.testing import CliRunner

    from magswim.cli import main

    return CliRunner().invoke(main, args)


def test_cli_run_hil(tmp_path):
    exp = tmp_path / "exp.toml"
    exp.write_text(
        "[run]\nrate_hz = 50\nduration_s = 1.0\nhil = true\nclock = 'virtual'\n"
        "[camera]\nevery = 5\n"
    )
    rec = tmp_path / "r.jsonl"
    r = _cli(["run", str(exp), "--record", str(rec)])
    assert r.exit_code == 0, r.output
    log = read_record(rec)
    assert log.status == "success" and len(log.samples) == 51
    assert log.start["config"]["run"]["hil"] is True
    assert log.start["calibration"]["camera"]["px_per_mm"] == 10.0
    assert log.start["timing"]["status_every"] == 10
    # a directory of records: one file per run
    d = tmp_path / "runs"
    for _ in range(2):
        assert _cli(["run", str(exp), "--record", str(d)]).exit_code == 0
    assert len(list(d.glob("*.jsonl"))) == 2
    r = _cli(["runs", "list", str(d)])
    assert r.exit_code == 0 and r.output.count("success") == 2
    r = _cli(["runs", "show", str(rec)])
    assert r.exit_code == 0 and "status    success" in r.output and "51 samples" in r.output
    r = _cli(["runs", "plot", str(rec), "--out", str(tmp_path / "r.png")])
    assert r.exit_code == 0 and (tmp_path / "r.png").stat().st_size > 10_000


BAD_RUNS = [
    ("[run]\nrate_hz = -5\n", [], 2, "rate_hz"),
    (
        "[run]\nrate_hz = 10\n[driver]\nhost_heartbeat_s = 0.1\nurl = '/dev/null'\n",
        [],
        2,
        "host_heartbeat_s",
    ),
    ("[driver]\nurl = '/nonexistent/ttyACM9'\n[camera]\nsource = 'none'\n", [], 1, "cannot open"),
    ("[driver]\nurl = '/etc/passwd'\n[camera]\nsource = 'none'\n", [], 1, "run fail"),
    (
        "[run]\nhil = true\nclock = 'virtual'\n[camera]\nsource = 'missing.mp4'\n",
        [],
        2,
        "camera.source",
    ),
    (
        "[driver]\nurl = '/dev/null'\n[camera]\nsource = '/nonexistent/video.mp4'\n",
        [],
        2,
        "no such video file",
    ),
]


@pytest.mark.parametrize("toml, extra, code, text", BAD_RUNS)
def test_cli_run_failures_end_in_one_line(tmp_path, toml, extra, code, text):
    exp = tmp_path / "exp.toml"
    exp.write_text(toml)
    r = _cli(["run", str(exp), "--record", str(tmp_path / "r.jsonl"), *extra])
    assert r.exit_code == code, r.output
    assert "Traceback" not in r.output
    lines = [x for x in r.output.splitlines() if x.strip()]
    assert len(lines) == 1 and text in lines[0], r.output
    if code == 1:
        assert "record" in lines[0]


def test_cli_run_unwritable_record_is_one_line(tmp_path):
    exp = tmp_path / "exp.toml"
    exp.write_text("[run]\nhil = true\nclock = 'virtual'\nduration_s = 0.2\n")
    r = _cli(["run", str(exp), "--record", "/proc/nope/r.jsonl"])
    assert r.exit_code in (1, 2) and "Traceback" not in r.output
    assert len([x for x in r.output.splitlines() if x.strip()]) == 1


def test_cli_run_debug_shows_the_traceback(tmp_path):
    exp = tmp_path / "exp.toml"
    exp.write_text("[driver]\nurl = '/nonexistent/ttyACM9'\n[camera]\nsource = 'none'\n")
    r = _cli(["run", str(exp), "--record", str(tmp_path / "r.jsonl"), "--debug"])
    assert r.exit_code != 0 and ("Traceback" in r.output or r.exc_info is not None)


def test_closed_loop_hil_run_follows_the_first_side(tmp_path):
    # closed loop through the whole lab chain: rendered camera -> tracker -> LOS controller ->
    # coils -> RoboClaw emulator -> simulated swimmer
    from magswim.lab.experiment import load_experiment, run_from_config

    exp = tmp_path / "exp.toml"
    exp.write_text(
        "[run]\nrate_hz = 50\nduration_s = 4.0\nhil = true\nclock = 'virtual'\n"
        f"record = '{tmp_path / 'cl.jsonl'}'\n"
        "[camera]\nevery = 5\n[control]\nmode = 'closed'\nside_mm = 3\n"
    )
    res = run_from_config(load_experiment(exp))
    assert res.status == "success"
    log = read_record(res.record)
    B = log.array("B")
    assert np.abs(B).max() > 1e-3  # the controller commanded the field
    heading = np.arctan2(B[:, 1], B[:, 0])
    on = np.abs(B).max(axis=1) > 0
    # first leg of the rectangle is along +x: the constant part of the field points there
    mean_dir = np.angle(np.mean(np.exp(1j * heading[on])))
    assert abs(mean_dir) < 0.3
    poses = log.array("pose")
    ok = ~np.isnan(poses[:, 0])
    assert poses[ok][-1, 0] - poses[ok][0, 0] > 1.0e-3  # swam ~0.57 mm/s for ~4 s
    assert log.start["config"]["control"]["mode"] == "closed"


def test_shipped_example_configs_load(tmp_path):
    from pathlib import Path

    from magswim.lab.experiment import load_experiment

    root = Path(__file__).resolve().parents[2] / "examples" / "configs"
    names = sorted(p.name for p in root.glob("experiment*.toml"))
    assert names == ["experiment.toml", "experiment_closed_loop.toml", "experiment_hardware.toml"]
    for name in names:
        cfg = load_experiment(root / name)
        json.dumps(cfg.model_dump())
        assert cfg.timing().host_heartbeat_s > cfg.timing().period_s
    assert load_experiment(root / "experiment_closed_loop.toml").control.mode == "closed"
    assert load_experiment(root / "experiment_hardware.toml").run.hil is False


def test_shipped_hil_config_runs(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "examples" / "configs"
    r = _cli(
        [
            "run",
            str(root / "experiment.toml"),
            "--virtual-clock",
            "--duration",
            "0.5",
            "--record",
            str(tmp_path / "r.jsonl"),
        ]
    )
    assert r.exit_code == 0, r.output
    assert read_record(tmp_path / "r.jsonl").status == "success"


def test_virtual_clock_refused_without_hil(tmp_path):
    from magswim.lab.experiment import load_experiment

    exp = tmp_path / "e.toml"
    exp.write_text("[run]\nclock = 'virtual'\n[driver]\nurl = '/dev/ttyACM0'\n")
    with pytest.raises(ValueError, match="needs run.hil"):
        load_experiment(exp)


def test_virtual_clock_advances_only_when_slept():
    c = VirtualClock()
    assert c.now() == 0.0
    assert c.sleep_until(0.5) == 0.5 and c.sleep_until(0.2) == 0.5
    assert c.advance(0.25) == 0.75
    with pytest.raises(ValueError):
        c.advance(-1)


def test_cli_run_without_the_lab_extra_names_the_extra(tmp_path):
    # a fresh interpreter in which pyserial cannot be imported (as without the 'lab' extra)
    exp = tmp_path / "exp.toml"
    exp.write_text("[run]\nhil = true\nclock = 'virtual'\nduration_s = 0.2\n")
    code = ("import sys; sys.modules['serial'] = None\n"
            "from magswim.cli import main\n"
            f"main(['run', {str(exp)!r}, '--record', {str(tmp_path / 'r.jsonl')!r}])\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "'lab' extra" in lines[0] and "pyserial" in lines[0]


def test_monitor_sees_the_run_and_its_requests_stop_and_pause_it(tmp_path):
    from magswim.lab.monitor import RunMonitor

    mon = RunMonitor(maxlen=20)  # small: a consumer that never drains loses documents
    with SimulatedRig.virtual(paper_swimmer(), coils()) as rig:
        def on_tick(k, t):
            if k == 10:
                mon.request_pause()
            elif k == 20:
                mon.request_resume()
            elif k == 30:
                mon.request_stop()

        exp = hil_experiment(rig, tmp_path / "r.jsonl", duration=2.0, monitor=mon,
                             on_tick=on_tick)
        res = exp.run()
        duties = rig.emulator.duties
    assert res.status == "abort" and res.reason == "stopped from dashboard"
    assert duties == (0.0, 0.0)
    log = read_record(res.record)
    states = [s["state"] for s in log.samples]
    assert states[11:21] == ["paused"] * 10 and states[10] == "running"
    assert states[21] == "running"
    assert all(s["duty"] == [0.0, 0.0] for s in log.samples[11:21])
    assert [e["kind"] for e in log.events if e["kind"] in ("pause", "resume")] == \
        ["pause", "resume"]
    # what the loop published: the newest sample is the record's last, the frame is there
    assert mon.latest_sample["k"] == log.samples[-1]["k"] == 30
    assert mon.latest_frame is not None and mon.latest_frame.shape == (480, 640)
    assert mon.run_state == "stopped" and mon.status == "abort"
    # 31 samples + 6 states + 2 events were offered; the queue kept 20 and counted the rest
    assert mon.published == 20 and mon.dropped == 19  # bounded: the loop never waited
    docs = mon.drain()
    assert len(docs) == 20 and docs[0] == {**docs[0], "type": "state", "state": "precheck"}
