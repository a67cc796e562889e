"""Tracking speed and accuracy: :class:`~magswim.lab.tracking.Tracker` on the rendered demo scene.

The scene is :func:`~magswim.lab.tracking.demo_trajectory` (two links of 4 mm, 0.6 mm thick)
rendered at 640x480 px, 10 px/mm, blur 1.2 px, noise 4 grey levels, +-30 % uneven lighting and
3 dark distractors (rendering is not timed). Tracking around the previous pose (the tracker's
region of interest) is timed against a baseline measured in the same process: full-frame
acquisition without a prior on every frame (the tracker reset before each frame). OpenCV runs
on one thread; CPU time is the number that counts on a loaded machine.

Targets: >= 300 frames/s of CPU time on one core (``bench_lab.py`` times the same tracker
against full-frame tracking with the previous pose), and the accuracy budgets of
``tests/lab/test_tracking.py`` on the demo scene: head position RMS < 0.02 mm, link angles RMS
< 0.004 rad, no frame lost.

Run: ``python benchmarks/bench_tracking.py [--quick]`` (or ``python benchmarks/run.py`` for all
benchmarks).
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from magswim.lab.render import render_frames
from magswim.lab.tracking import PixelCalibration, Tracker, demo_trajectory

CPU_FPS_TARGET = 300.0  # frames/s of CPU time on one core
POS_RMS, ANG_RMS = 0.02e-3, 0.004  # m, rad (tests/lab/test_tracking.py)


def benchmark_tracking(
    n_frames: int = 300,
    size: tuple[int, int] = (640, 480),
    px_per_m: float = 1e4,
    single_thread: bool = True,
    seed: int = 0,
) -> dict[str, float]:
    """Render the :func:`demo_trajectory` scene, then time :meth:`Tracker.update` on it.

    Rendering is not timed.  Both wall-clock and process CPU time are measured (CPU
    time is the better number on a loaded machine; with ``single_thread`` it is the
    cost on one core).

    Parameters
    ----------
    n_frames : int, default 300
    size : tuple of int, default (640, 480)
        Frame size ``(W, H)`` [px].
    px_per_m : float, default 1e4 (10 px/mm)
    single_thread : bool, default True
        Run OpenCV on one thread while timing (restored afterwards).
    seed : int, default 0

    Returns
    -------
    dict
        ``fps`` and ``cpu_fps`` [1/s] for tracking (ROI after the first frame),
        ``acquire_cpu_fps`` [1/s] for full-frame acquisition without a prior on
        every frame, ``ms_per_frame`` [ms] (wall), ``position_rms_m`` [m],
        ``angle_rms_rad`` [rad] and ``lost`` (number of lost frames).
    """
    poses, lengths, width = demo_trajectory(n_frames, 30.0)
    frames, truth = render_frames(
        poses,
        lengths,
        width,
        px_per_m,
        size=size,
        blur=1.2,
        noise_sigma=4.0,
        uneven_lighting=0.3,
        distractors=3,
        seed=seed,
    )
    cal = PixelCalibration(px_per_m, truth.origin_px)
    tracker = Tracker(lengths, width, cal, initial_pose=poses[0])
    cold = Tracker(lengths, width, cal, head_hint=poses[0, :2])
    old = cv2.getNumThreads()
    if single_thread:
        cv2.setNumThreads(1)
    try:
        for f in frames[:3]:  # warm-up (imports, allocations)
            cold.update(f)
        t0, c0 = time.perf_counter(), time.process_time()
        est = [tracker.update(f) for f in frames]
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        c1 = time.process_time()
        for f in frames:
            cold.reset(head_hint=poses[0, :2])
            cold.update(f)
        dc_acq = time.process_time() - c1
    finally:
        cv2.setNumThreads(old)
    arr = np.array([p.as_array() for p in est])
    good = ~np.array([p.lost for p in est])
    err_xy = np.linalg.norm(arr[good, :2] - poses[good, :2], axis=1)
    err_th = arr[good, 2:] - poses[good, 2:]
    return {
        "fps": n_frames / dt,
        "cpu_fps": n_frames / max(dc, 1e-9),
        "acquire_cpu_fps": n_frames / max(dc_acq, 1e-9),
        "ms_per_frame": 1e3 * dt / n_frames,
        "position_rms_m": float(np.sqrt(np.mean(err_xy**2))),
        "angle_rms_rad": float(np.sqrt(np.mean(err_th**2))),
        "lost": float(np.count_nonzero(~good)),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    n = 100 if args.quick else 300
    s = benchmark_tracking(n_frames=n)
    base = s["acquire_cpu_fps"]
    print(f"tracking 640x480 | {'full-frame acquisition, no prior':34s} {base:6.0f} fps CPU "
          f"({1e3 / base:.2f} ms/frame)")
    print(f"tracking 640x480 | {'around previous pose':34s} {s['cpu_fps']:6.0f} fps CPU "
          f"({1e3 / s['cpu_fps']:.2f} ms/frame; {s['fps']:.0f} fps wall)  "
          f"x{s['cpu_fps'] / base:.2f}")
    print(f"accuracy ({n} frames) | head RMS {1e3 * s['position_rms_m']:.4f} mm, link angles "
          f"RMS {s['angle_rms_rad']:.4f} rad, {s['lost']:.0f} lost")
    fast = s["cpu_fps"] >= CPU_FPS_TARGET
    print(f"  target >= {CPU_FPS_TARGET:.0f} fps on one core: {'PASS' if fast else 'FAIL'} "
          f"({s['cpu_fps']:.0f} fps, CPU time)")
    accurate = (s["lost"] == 0 and s["position_rms_m"] < POS_RMS
                and s["angle_rms_rad"] < ANG_RMS)
    print(f"  target head RMS < {1e3 * POS_RMS:g} mm, angles RMS < {ANG_RMS:g} rad, no frame "
          f"lost: {'PASS' if accurate else 'FAIL'}")
    return 0 if fast and accurate else 1


if __name__ == "__main__":
    raise SystemExit(main())
