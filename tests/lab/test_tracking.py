"""Tests for magswim.lab.tracking and magswim.lab.camera on rendered swimmer video.

Scene (``demo_trajectory``): a two-link swimmer, links 4 mm long and 0.6 mm thick,
``theta_1 = 0.35 sin(w t - 1.817) + psi``, ``theta_2 = 0.53 sin(w t - 0.7186) + psi``
(w = 2 pi rad/s, heading drift psi = 0.25 rad/s), translating 16 mm x 6 mm over 4 s,
filmed at 30 frames/s, 640 x 480 px, 10 px/mm, with Gaussian blur (sigma 1.2 px),
noise (sigma 4 grey levels), +-30 % uneven lighting and 3 dark distractor discs.

Error budget.  Measured on this scene (120 frames): head position RMS 0.0072 mm
(0.07 px), max 0.018 mm; link angles RMS 0.0011 rad, max 0.0050 rad.  After an MJPG
AVI round trip: 0.0074 mm and 0.0011 rad RMS.  Three links (same conditions, colour
frames): 0.0068 mm and 0.0011 rad RMS.  The asserted budgets leave about 3x margin:

* position of the head ``(x, y)``: RMS < 0.02 mm (0.2 px), max < 0.05 mm;
* link angles: RMS < 0.004 rad, max < 0.015 rad;
* AVI round trip: RMS < 0.03 mm and < 0.006 rad.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest

from magswim.lab.camera import Camera, RenderedCamera, VideoCamera, iter_frames
from magswim.lab.render import RenderTruth, render_frames, write_video
from magswim.lab.tracking import (
    PixelCalibration,
    Pose,
    Tracker,
    annotate,
    demo_trajectory,
    static_background,
    track_camera,
    track_frames,
    write_annotated_video,
)
from magswim.lab.tracking.segmentation import _hist_stats

SCALE = 1e4  # px/m
FPS = 30.0
RENDER = dict(blur=1.2, noise_sigma=4.0, uneven_lighting=0.3)

POS_RMS, POS_MAX = 0.02e-3, 0.05e-3  # m
ANG_RMS, ANG_MAX = 0.004, 0.015  # rad


@pytest.fixture(scope="module")
def scene() -> tuple[np.ndarray, np.ndarray, float, np.ndarray, RenderTruth]:
    poses, lengths, width = demo_trajectory(120, FPS)
    frames, truth = render_frames(poses, lengths, width, SCALE, distractors=3, seed=0, **RENDER)
    return poses, lengths, width, frames, truth


def _errors(est: list[Pose], poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    arr = np.array([p.as_array() for p in est])
    return np.linalg.norm(arr[:, :2] - poses[:, :2], axis=1), np.abs(arr[:, 2:] - poses[:, 2:])


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def test_tracks_rendered_trajectory_within_budget(scene) -> None:
    poses, lengths, width, frames, truth = scene
    cal = PixelCalibration(SCALE, truth.origin_px)
    tracker = Tracker(lengths, width, cal, head_hint=poses[0, :2])
    est = track_frames(frames, tracker, timestamps=np.arange(len(frames)) / FPS)
    assert not any(p.lost for p in est)
    assert min(p.confidence for p in est) > 0.8
    assert est[3].timestamp == pytest.approx(3 / FPS)
    pos, ang = _errors(est, poses)
    assert _rms(pos) < POS_RMS and pos.max() < POS_MAX
    assert _rms(ang) < ANG_RMS and ang.max() < ANG_MAX
    # joints agree with the kinematics of the estimated pose, in both unit systems
    joints = np.array([p.joints for p in est])
    np.testing.assert_allclose(joints, truth.joints_m, atol=3 * POS_MAX)
    np.testing.assert_allclose(est[0].joint, est[0].joints[1:2])
    np.testing.assert_allclose(cal.to_px(est[0].joints), est[0].joints_px, atol=1e-9)


def test_full_frame_mode_and_thresholds_agree(scene) -> None:
    poses, lengths, width, frames, truth = scene
    cal = PixelCalibration(SCALE, truth.origin_px)
    for kw in (
        dict(use_roi=False),
        dict(threshold="adaptive"),
        dict(threshold=60.0),
        dict(smooth_px=0.0),
    ):
        tracker = Tracker(lengths, width, cal, initial_pose=poses[0], **kw)
        est = track_frames(frames[:40], tracker)
        assert not any(p.lost for p in est), kw
        pos, ang = _errors(est, poses[:40])
        assert _rms(pos) < POS_RMS and _rms(ang) < ANG_RMS, kw


def test_head_tail_from_hint_and_continuity(scene) -> None:
    poses, lengths, width, frames, truth = scene
    cal = PixelCalibration(SCALE, truth.origin_px)
    tail = truth.joints_m[0, -1]
    flipped = Tracker(lengths, width, cal, head_hint=tail)
    first = flipped.update(frames[0])
    np.testing.assert_allclose([first.x, first.y], tail, atol=POS_MAX)
    reversed_angles = poses[0, 2:][::-1] + np.pi
    d = np.angle(np.exp(1j * (first.thetas - reversed_angles)))
    assert np.all(np.abs(d) < ANG_MAX)
    # with a correct hint, the direction is then kept by temporal continuity, also
    # across a lost frame (the last good pose is the reference on re-acquisition)
    tracker = Tracker(lengths, width, cal, head_hint=poses[0, :2])
    empty = np.full_like(frames[0], 200)
    seq = [*frames[:30], empty, *frames[31:60]]
    est = track_frames(seq, tracker)
    assert est[30].lost
    good = [i for i in range(60) if i != 30]
    pos, ang = _errors([est[i] for i in good], poses[good])
    assert pos.max() < POS_MAX and ang.max() < ANG_MAX


def test_picks_swimmer_over_equal_area_distractor() -> None:
    poses, lengths, width = demo_trajectory(1, FPS)
    disc = [[80.0, 400.0, 13.5]]  # area close to the swimmer's, round
    frames, truth = render_frames(poses, lengths, width, SCALE, distractors=disc, seed=4, **RENDER)
    tracker = Tracker(lengths, width, PixelCalibration(SCALE, truth.origin_px))
    p = tracker.update(frames[0])
    assert not p.lost
    head_or_tail = np.min(np.linalg.norm(truth.joints_m[0, [0, -1]] - [p.x, p.y], axis=1))
    assert head_or_tail < POS_MAX  # no hint: direction arbitrary, but on the swimmer


def test_does_not_fold_onto_a_lone_distractor(scene) -> None:
    poses, lengths, width, frames, truth = scene
    disc_only, _ = render_frames(
        np.array([1.0, 1.0, 0.0, 0.0]),
        lengths,
        width,
        SCALE,
        distractors=[[200.0, 200.0, 13.5]],
        seed=0,
        **RENDER,
    )  # a round blob of the swimmer's area, no swimmer
    p = Tracker(lengths, width, PixelCalibration(SCALE, truth.origin_px)).update(disc_only[0])
    assert p.lost


def test_static_background_option(scene) -> None:
    poses, lengths, width, frames, truth = scene
    bg = static_background(frames)
    assert bg.shape == (480, 640) and bg.dtype == np.uint8
    for u, v, _ in truth.distractors_px:  # static distractors are part of the background
        assert abs(int(bg[round(v), round(u)]) - int(frames[0][round(v), round(u)])) < 20
    cal = PixelCalibration(SCALE, truth.origin_px)
    tracker = Tracker(lengths, width, cal, head_hint=poses[0, :2], background=bg)
    est = track_frames(frames[:40], tracker)
    assert not any(p.lost for p in est)
    pos, ang = _errors(est, poses[:40])
    assert _rms(pos) < POS_RMS and _rms(ang) < ANG_RMS
    with pytest.raises(ValueError, match="background"):
        tracker.update(frames[0][:100])


def test_reports_loss_for_empty_frame(scene) -> None:
    poses, lengths, width, frames, truth = scene
    tracker = Tracker(lengths, width, PixelCalibration(SCALE, truth.origin_px))
    blank, _ = render_frames(
        np.array([1.0, 1.0, 0.0, 0.0]), lengths, width, SCALE, seed=9, **RENDER
    )  # swimmer 1 m away: only background, lighting and noise
    p = tracker.update(blank[0])
    assert p.lost and p.confidence == 0.0
    assert "no blob" in p.reason
    assert np.all(np.isnan(p.as_array())) and np.all(np.isnan(p.joints_px))
    assert annotate(blank[0], p).shape == (480, 640, 3)


def test_reports_loss_when_leaving_view(scene) -> None:
    poses, lengths, width, frames, truth = scene
    cal = PixelCalibration(SCALE, truth.origin_px)
    # swims right, out of the frame: head 15 mm .. 40 mm from the centre (frame edge: 32 mm)
    n = 16
    out = np.column_stack(
        [np.linspace(15e-3, 40e-3, n), np.zeros(n), np.full(n, 0.1), np.full(n, -0.1)]
    )
    clip, t_out = render_frames(out, lengths, width, SCALE, seed=2, **RENDER)
    tracker = Tracker(lengths, width, cal, initial_pose=out[0])
    est = track_frames(clip, tracker)
    assert 3 <= np.count_nonzero(t_out.in_view) < n
    for p, visible in zip(est, t_out.in_view, strict=True):
        if visible:
            assert not p.lost
        else:
            assert p.lost, "a swimmer partly outside the frame must be reported lost"
    partial = [p.reason for p, v in zip(est, t_out.in_view, strict=True) if not v]
    assert any("leaving the view" in r for r in partial)
    assert est[-1].lost  # completely gone


def test_reports_loss_when_blob_area_is_off(scene) -> None:
    poses, lengths, width, frames, truth = scene
    fat, _ = render_frames(poses[0], lengths, 4 * width, SCALE, seed=1, **RENDER)
    tracker = Tracker(lengths, width, PixelCalibration(SCALE, truth.origin_px))
    p = tracker.update(fat[0])
    assert p.lost and "area" in p.reason


def test_avi_round_trip_still_tracks(scene, tmp_path: Path) -> None:
    poses, lengths, width, frames, truth = scene
    path = tmp_path / "swim.avi"
    write_video(path, frames[:60], FPS)
    cal = PixelCalibration(SCALE, truth.origin_px)
    with VideoCamera(path) as cam:
        assert isinstance(cam, Camera)
        assert cam.frame_count == 60
        tracker = Tracker(lengths, width, cal, initial_pose=poses[0])
        annotated = tmp_path / "annotated.avi"
        est = track_camera(cam, tracker, annotated_path=annotated, fps=FPS)
    assert len(est) == 60 and not any(p.lost for p in est)
    np.testing.assert_allclose([p.timestamp for p in est], np.arange(60) / FPS, atol=1e-6)
    pos, ang = _errors(est, poses[:60])
    assert _rms(pos) < 0.03e-3 and _rms(ang) < 0.006
    cap = cv2.VideoCapture(str(annotated))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 60
    ok, f = cap.read()
    cap.release()
    assert ok and f.shape == (480, 640, 3)
    # red centre line drawn on the swimmer
    assert np.any((f[:, :, 2] > 150) & (f[:, :, 1] < 100))


def test_three_links_and_color_frames() -> None:
    poses, lengths, width = demo_trajectory(45, FPS, n_links=3)
    frames, truth = render_frames(
        poses, lengths, width, SCALE, distractors=3, seed=5, color=True, **RENDER
    )
    tracker = Tracker(lengths, width, PixelCalibration(SCALE, truth.origin_px))
    tracker.reset(head_hint=poses[0, :2])
    est = track_frames(frames, tracker)
    assert not any(p.lost for p in est)
    pos, ang = _errors(est, poses)
    assert _rms(pos) < POS_RMS and _rms(ang) < ANG_RMS


def test_rendered_camera_with_live_pose_source(tmp_path: Path) -> None:
    lengths, width = np.array([4e-3, 4e-3]), 0.6e-3

    def pose_at(t: float) -> np.ndarray:  # stands in for a running simulation
        return np.array([-5e-3 + 2e-3 * t, 1e-3, 0.3 * np.sin(6 * t), -0.3 * np.sin(6 * t)])

    cam = RenderedCamera(
        pose_at, lengths, width, SCALE, fps=FPS, max_frames=20, distractors=2, seed=3, **RENDER
    )
    tracker = Tracker(lengths, width, PixelCalibration(SCALE), initial_pose=pose_at(0.0))
    est = [tracker.update(f, t) for f, t in iter_frames(cam)]
    assert len(est) == 20 and len(cam.truth) == 20
    assert cam.read()[0] is None
    true = np.array([tr.poses[0] for tr in cam.truth])
    np.testing.assert_allclose(true[5], pose_at(5 / FPS))
    pos, ang = _errors(est, true)
    assert pos.max() < POS_MAX and ang.max() < ANG_MAX
    # distractors are static across frames
    np.testing.assert_array_equal(cam.truth[0].distractors_px, cam.truth[-1].distractors_px)
    # a pose sequence is served at 1 / fps spacing, then exhausted
    seq = RenderedCamera(np.array([pose_at(0.0), pose_at(0.1)]), lengths, width, SCALE)
    (f0, t0), (f1, t1) = seq.read(), seq.read()
    assert f0 is not None and f1 is not None and (t0, t1) == (0.0, 1 / 30)
    assert seq.read()[0] is None
    write_annotated_video(tmp_path / "a.avi", [f0, f1], est[:2], FPS)
    assert (tmp_path / "a.avi").stat().st_size > 0


# --- robustness to sensor noise and optical blur ---------------------------------------------
# Requirement (lab camera, 8-bit frames): at least 95 % of the frames kept with a head error
# below 0.1 mm (1 px at 10 px/mm, a tenth of the 6 px link width) for noise sigma up to
# 15 grey levels and blur up to 2.5 px, and monotone in noise: the kept fraction never rises
# and the head error never falls as the noise grows.  The noise levels of one blur share
# their random numbers (RenderedCamera draws frame i's noise from the same seeded stream and
# scales it by sigma), so the cells differ only in the noise amplitude.  "Never falls" allows
# NOISE_TIE_M = 0.01 mm (0.1 px, a tenth of the budget): at sigma 0 the error is the
# rendering / pixel-discretisation bias (up to 0.010 mm), which weak noise dithers and can
# lower (by up to 4 um, measured over 6 seeds); the defect this guards against (all frames
# dropped at sigma 10 but kept at 6) is a step of 100 % in the kept fraction, which is
# compared exactly.  Measured with the fix (kept fraction / max head error [mm]), 24 frames
# per cell:
#
#   blur [px] \ sigma    0            3            6            10           15
#   0.0                1.00/0.005   1.00/0.004   1.00/0.005   1.00/0.007   1.00/0.008
#   1.0                1.00/0.007   1.00/0.007   1.00/0.009   1.00/0.011   1.00/0.014
#   2.0                1.00/0.007   1.00/0.009   1.00/0.012   1.00/0.012   1.00/0.022
#   2.5                1.00/0.010   1.00/0.012   1.00/0.010   1.00/0.017   1.00/0.018
#
# Before the fix the sigma = 10 and 15 cells at blur 2 and 2.5 px kept no frame ("blob area
# far off expected", about twice the expected 628 px^2: noise pixels joined the blob).
NOISE_SIGMAS = (0.0, 3.0, 6.0, 10.0, 15.0)  # grey levels
BLURS = (0.0, 1.0, 2.0, 2.5)  # px
KEPT_MIN = 0.95
HEAD_MAX_M = 0.1e-3
NOISE_TIE_M = 0.01e-3


def _swim_poses(n: int) -> np.ndarray:
    """A swimmer turning once around while beating: all headings, relative angles +-1.2 rad.

    Two 5 mm links; the head circles 3 mm around (-2, 1) mm.  Consecutive frames differ by
    0.26 rad of heading and up to 0.9 rad of relative angle, so both the region-of-interest
    path and the full-frame re-acquisition are exercised.
    """
    s = np.arange(n) / n
    psi = 0.4 + 2 * np.pi * s  # heading [rad]
    rel = 1.2 * np.sin(2 * np.pi * 3 * s + 0.5)  # theta_2 - theta_1 [rad]
    th1 = psi - 0.5 * rel
    x = -2e-3 + 3e-3 * np.cos(psi)
    y = 1e-3 + 3e-3 * np.sin(psi)
    return np.column_stack([x, y, th1, th1 + rel])


def _noise_blur_grid(n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Kept fraction and max head error [m] per (blur, noise) cell, against render truth."""
    lengths, width = np.array([5e-3, 5e-3]), 0.6e-3
    poses = _swim_poses(n_frames)
    origin = (320.0, 240.0)  # as the runner's SimulatedRig
    kept = np.zeros((len(BLURS), len(NOISE_SIGMAS)))
    head = np.zeros_like(kept)
    for i, blur in enumerate(BLURS):
        for j, sigma in enumerate(NOISE_SIGMAS):
            cam = RenderedCamera(
                poses, lengths, width, SCALE, size=(640, 480), origin_px=origin,
                blur=blur, noise_sigma=sigma, seed=21,
            )  # fmt: skip
            tracker = Tracker(
                lengths, width, PixelCalibration(SCALE, origin), head_hint=poses[0, :2]
            )
            est = [tracker.update(f, t) for f, t in iter_frames(cam)]
            truth = np.array([tr.joints_m[0, 0] for tr in cam.truth])  # rendered head [m]
            good = np.array([not p.lost for p in est])
            kept[i, j] = good.mean()
            xy = np.array([[p.x, p.y] for p in est])[good]
            head[i, j] = np.linalg.norm(xy - truth[good], axis=1).max() if good.any() else np.inf
    return kept, head


def test_noise_and_blur_grid_meets_requirement_and_is_monotone_in_noise() -> None:
    kept, head = _noise_blur_grid(24)
    table = "\n".join(
        f"blur {b}: " + "  ".join(f"{k:.2f}/{1e3 * e:.3f}mm" for k, e in zip(kr, er, strict=True))
        for b, kr, er in zip(BLURS, kept, head, strict=True)
    )
    assert np.all(kept >= KEPT_MIN), table
    assert np.all(head < HEAD_MAX_M), table
    for i in range(len(BLURS)):
        for j in range(len(NOISE_SIGMAS) - 1):
            for k in range(j + 1, len(NOISE_SIGMAS)):
                assert kept[i, k] <= kept[i, j], table
                assert head[i, j] <= head[i, k] + NOISE_TIE_M, table


def test_noise_estimate_sees_through_the_saturated_darkness_image() -> None:
    """Root cause of the noise defect: the noise was measured on ``max(bg - gray, 0)``."""
    rng = np.random.default_rng(0)
    for sigma in (2.0, 10.0, 15.0):
        diff = np.round(1.5 + sigma * rng.standard_normal(200_000)).astype(int)  # bg - gray
        dark = np.bincount(np.clip(diff, 0, 255), minlength=256)
        light = np.bincount(np.clip(-diff, 0, 255), minlength=256)
        med, est, _ = _hist_stats(dark, light)
        assert abs(med - 1.5) <= 1.0
        assert est == pytest.approx(sigma, rel=0.1, abs=0.75)


def test_pixel_calibration() -> None:
    cal = PixelCalibration.from_points((10.0, 20.0), (40.0, 60.0), 5e-3, origin_px=(0.0, 0.0))
    assert cal.px_per_m == pytest.approx(1e4)
    assert cal.px_per_mm == pytest.approx(10.0) and cal.mm_per_px == pytest.approx(0.1)
    xy = np.array([[1e-3, -2e-3], [0.0, 3e-3]])
    np.testing.assert_allclose(cal.to_world(cal.to_px(xy)), xy)
    with pytest.raises(ValueError, match="px_per_m"):
        PixelCalibration(0.0)


def test_tracker_validation() -> None:
    cal = PixelCalibration(SCALE)
    with pytest.raises(ValueError, match="lengths"):
        Tracker([], 1e-3, cal)
    with pytest.raises(ValueError, match="threshold"):
        Tracker([1e-3], 1e-3, cal, threshold="magic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="initial_pose"):
        Tracker([1e-3, 1e-3], 1e-3, cal, initial_pose=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="smooth_px"):
        Tracker([1e-3], 1e-3, cal, smooth_px=-1.0)
    with pytest.raises(ValueError, match="noise_floor_sigmas"):
        Tracker([1e-3], 1e-3, cal, noise_floor_sigmas=float("nan"))


def _benchmark_tracking(**kwargs):
    """``benchmark_tracking`` of ``benchmarks/bench_tracking.py`` (loaded by path)."""
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_tracking.py"
    spec = importlib.util.spec_from_file_location("bench_tracking", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.benchmark_tracking(**kwargs)


def test_benchmark_path_runs() -> None:
    stats = _benchmark_tracking(n_frames=20)
    assert stats["lost"] == 0 and stats["fps"] > 0
    assert stats["position_rms_m"] < POS_RMS and stats["angle_rms_rad"] < ANG_RMS
