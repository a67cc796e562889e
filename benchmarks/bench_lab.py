"""Lab speed: tracking frames per second at 640x480 on one core, the jitter of the 50 Hz
control loop against the emulated RoboClaw (hardware in the loop, camera off and on), and a
real-time HIL run on a busy machine.

Baselines in the same process: full-frame re-acquisition (tracking without the previous pose)
for the tracker, and a bare ``time.sleep`` loop for the jitter.

``bench_busy_hil``: a 60 s (``--quick``: 10 s) HIL run at 50 Hz with the rendered camera
every period (camera and tracker on their own thread), while two busy-loop processes keep both
cores saturated. Targets: p99 loop lateness < 5 ms, no heartbeat loss, no link fault.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from magswim.fields import classic
from magswim.lab.coils import CoilSystem, HelmholtzPair
from magswim.lab.render import render_frames
from magswim.lab.roboclaw import CoilDriver, CoilLimits
from magswim.lab.runner import Experiment, SimulatedRig
from magswim.lab.tracking import PixelCalibration, Tracker, demo_trajectory
from magswim.presets import PAPER, paper_swimmer


def bench_tracking(report, n=300):
    cv2.setNumThreads(1)
    poses, lengths, width = demo_trajectory(n, 30.0)
    frames, truth = render_frames(poses, lengths, width, 1e4, distractors=3, seed=0, blur=1.2,
                                  noise_sigma=4.0, uneven_lighting=0.3)
    cal = PixelCalibration(1e4, truth.origin_px)

    def run(use_roi):
        tr = Tracker(lengths, width, cal, head_hint=poses[0, :2], use_roi=use_roi)
        t0 = time.perf_counter()
        c0 = time.process_time()
        for f in frames:
            tr.update(f)
        return n / (time.perf_counter() - t0), n / (time.process_time() - c0)

    base = run(False)
    ours = run(True)
    report(f"tracking 640x480 | full-frame each frame  {base[0]:7.0f} fps wall "
           f"({base[1]:5.0f} fps CPU)")
    report(f"tracking 640x480 | around previous pose   {ours[0]:7.0f} fps wall "
           f"({ours[1]:5.0f} fps CPU)  x{ours[0] / base[0]:.2f}")
    report(f"  target >= 300 fps on one core: {'PASS' if ours[1] >= 300 else 'FAIL'} (CPU time)")


def bench_jitter(report, duration=4.0):
    def sleep_loop():
        lags = []
        t0 = time.monotonic()
        for k in range(int(duration * 50)):
            target = t0 + k / 50
            while (now := time.monotonic()) < target:
                time.sleep(min(target - now, 0.002) if target - now > 0.0005 else 0)
            lags.append(now - target)
        return np.array(lags) * 1e3

    base = sleep_loop()
    report(f"50 Hz loop | bare sleep loop          mean {base.mean():.3f} ms, p99 "
           f"{np.percentile(base, 99):.3f} ms, max {base.max():.3f} ms")
    mk = dict(radius=0.05, turns=200, wire_resistance=2.0, inductance=5e-3)
    coils = CoilSystem(HelmholtzPair(axis="x", **mk), HelmholtzPair(axis="y", **mk), 24.0, 3.0)
    sw = paper_swimmer()
    for every, label in ((0, "driver only"), (5, "driver + camera/5")):
        with SimulatedRig(sw, coils) as rig, tempfile.TemporaryDirectory() as d:
            cam = rig.camera if every else None
            tracker = (Tracker(sw.lengths, rig.width, PixelCalibration(1e4, (320, 240)),
                               head_hint=(0, 0)) if every else None)
            res = Experiment(coils, CoilDriver(rig.driver_url), CoilLimits(0.9, 3.0), 50,
                             duration, Path(d) / "r.jsonl",
                             field_program=classic(PAPER.b0, PAPER.omega), camera=cam,
                             tracker=tracker, camera_every=max(every, 1)).run()
        j = res.jitter
        report(f"50 Hz loop | HIL, {label:18s} mean {j['mean_ms']:.3f} ms, p99 "
               f"{j['p99_ms']:.3f} ms, max {j['max_ms']:.3f} ms")
        if every == 0:
            report(f"  target jitter < 2 ms (p99): {'PASS' if j['p99_ms'] < 2 else 'FAIL'}")


def bench_busy_hil(report, duration=60.0, busy=2):
    """Real-time HIL at 50 Hz, rendered camera every period, ``busy`` busy loops running.

    The camera sees 107 x 80 mm (6 px/mm): the paper's swimmer swims about 34 mm in 60 s from
    the centre and stays in view."""
    import subprocess
    import sys

    from magswim.lab.experiment import load_experiment, run_from_config
    from magswim.lab.record import read_record

    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
    try:
        with tempfile.TemporaryDirectory() as d:
            cfg = load_experiment(None, run__hil=True, run__rate_hz=50.0,
                                  run__duration_s=duration, run__record=str(Path(d) / "r.jsonl"),
                                  camera__every=1, camera__px_per_mm=6.0)
            status, reason, err = "?", "", None
            try:
                res = run_from_config(cfg)
                status, reason = res.status, res.reason
            except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
                err = exc
                status, reason = "fail", f"{type(exc).__name__}: {exc}"
            log = read_record(Path(d) / "r.jsonl")
    finally:
        for p in procs:
            p.kill()
            p.wait()
    stop = log.stop or {}
    j = stop.get("jitter", {})
    health = stop.get("link_health", {})
    cam = stop.get("camera", {})
    heartbeat = "heartbeat" in reason
    report(f"busy HIL   | {duration:g} s at 50 Hz, camera every period, {busy} busy loops: "
           f"{status}; {len(log.samples)} periods; lateness mean {j.get('mean_ms', 0):.3f} ms, "
           f"p99 {j.get('p99_ms', float('nan')):.3f} ms, max {j.get('max_ms', 0):.3f} ms, "
           f"late periods {j.get('late_periods', '?')}")
    report(f"  link: {', '.join(f'{k} {v}' for k, v in health.items())}")
    report(f"  camera thread: {', '.join(f'{k} {v}' for k, v in cam.items())}")
    ok = (status == "success" and j.get("p99_ms", 1e9) < 5.0 and not heartbeat)
    report(f"  target p99 lateness < 5 ms, no heartbeat loss, no link fault: "
           f"{'PASS' if ok else 'FAIL'}" + (f" ({reason})" if reason else ""))
    if err is not None:
        report(f"  error: {err!r}")
    return ok


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--only", choices=["tracking", "jitter", "busy"], default=None)
    args = p.parse_args(argv)
    ok = True
    if args.only in (None, "tracking"):
        bench_tracking(print, n=100 if args.quick else 300)
    if args.only in (None, "jitter"):
        bench_jitter(print, duration=1.0 if args.quick else 4.0)
    if args.only in (None, "busy"):
        ok = bench_busy_hil(print, duration=10.0 if args.quick else 60.0)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
