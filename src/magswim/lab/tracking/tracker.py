"""The tracker: an N-link swimmer followed over a stream of frames.

:class:`Tracker` keeps the state between frames (previous two poses for a constant-velocity
prediction, the last good pose and a head hint for head/tail) and, per frame
(:meth:`Tracker.update`): segments a region of interest around the prediction, or the whole
frame (:mod:`.segmentation`); picks the blob that matches the expected area [px^2],
elongation and position; fits the chain (:mod:`.chain`) from the prediction, or on
(re)acquisition from the blob's axis in both directions; scores the fit (confidence in
[0, 1]); and returns a :class:`~.pose.Pose` in world units (head ``(x, y)`` [m], angles
``theta_1..theta_N`` [rad], counter-clockwise from world +x), or a lost one with a reason.
Link lengths (N,) and width are given in metres and converted with a
:class:`~.pose.PixelCalibration`.

:func:`track_frames` runs a tracker over an array or iterable of frames, each (H, W) or
(H, W, 3) uint8; :func:`track_camera` over a camera's frames, optionally writing an
annotated video.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import TYPE_CHECKING, Literal, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from magswim.lab.render import write_video
from magswim.lab.tracking.chain import _chain_px, _fit_chain, _init_from_blob, _reverse_params
from magswim.lab.tracking.overlay import annotate
from magswim.lab.tracking.pose import PixelCalibration, Pose
from magswim.lab.tracking.segmentation import (
    _Blob,
    _regions,
    _segment,
    _shape_stats,
    _to_gray,
)

if TYPE_CHECKING:  # pragma: no cover
    from magswim.lab.camera import Camera

__all__ = ["Tracker", "track_camera", "track_frames"]

_MAX_MASK_AREA = 10.0  # blobs above this x expected area are not examined further
_TWO_PI = 2.0 * math.pi


@dataclass
class _State:
    params_px: NDArray[np.float64] | None = None  # previous frame (None after a loss)
    prev_params_px: NDArray[np.float64] | None = None  # frame before that (None after a loss)
    ref_params_px: NDArray[np.float64] | None = None  # last good pose or hint
    ref_thetas: NDArray[np.float64] | None = None
    head_hint_px: NDArray[np.float64] | None = None


class Tracker:
    """Track an N-link swimmer in a stream of frames.

    Parameters
    ----------
    lengths : array_like, shape (N,)
        Link lengths [m].
    width : float
        Link thickness [m].
    calibration : PixelCalibration
        Pixel <-> world mapping.
    threshold : {'otsu', 'adaptive'} or float, default 'otsu'
        Segmentation of the flat-fielded darkness image: Otsu's global level,
        OpenCV adaptive mean thresholding of the raw gray image, or a fixed
        darkness level [grey levels].
    initial_pose : array_like, shape (2 + N,), optional
        Approximate pose ``(x, y, theta_1..theta_N)`` [m, rad] in the first frame;
        resolves head/tail and seeds the fit.
    head_hint : array_like, shape (2,), optional
        Approximate world position [m] of the free end of link 1 (the "head"),
        used to resolve head/tail on the first frame if ``initial_pose`` is not
        given.  Without either hint the direction on the first frame is the one
        of lower fit cost (arbitrary for a symmetric swimmer).
    min_confidence : float, default 0.5
        Results below this confidence are reported lost.
    area_range : tuple of float, default (0.5, 2.0)
        Accepted half-contrast blob area (see ``Pose.area_px``) as a fraction of
        the expected area ``sum(L) w + pi w^2 / 4``.
    min_contrast : float, default 20.0
        Minimum darkness [grey levels] of the swimmer relative to the background.
    search_margin_px : float, optional
        Region-of-interest margin around the predicted pose [px]; default
        ``3 * width_px + 12``.
    use_roi : bool, default True
        Process only a region of interest when the previous frame was tracked.
    dark_on_light : bool, default True
        False for a bright swimmer on a dark background.
    max_iterations : int, default 20
        Gauss-Newton iteration cap per fit.
    max_joint_angle : float, default 2.5
        Largest plausible relative angle between consecutive links [rad]; a fit
        bent further (typically a chain folded onto a round distractor) is
        reported lost.
    background : ndarray of uint8, shape (H, W), optional
        Static background image (see :func:`~.segmentation.static_background`), used instead of
        the per-frame estimate; it also removes static dark distractors (dust,
        marks on the dish) that the swimmer might touch.  Frames must then be
        (H, W).  It is smoothed like the frames.
    smooth_px : float, optional
        Standard deviation [px] of the Gaussian that denoises frames before the
        segmentation (not the fit, which weights pixels by the raw darkness);
        default ``width_px / 4`` clipped to [0.5, 3] px; 0 disables it.
    noise_floor_sigmas : float, default 5.0
        The threshold never goes below the background level plus this many
        noise standard deviations of the (smoothed) darkness image.

    Notes
    -----
    Designed for swimmers at least ~3 px thick and ~15 px per link; thinner
    images blur into blobs whose thresholded area no longer matches the
    expected one, and the tracker then reports loss.
    """

    def __init__(
        self,
        lengths: ArrayLike,
        width: float,
        calibration: PixelCalibration,
        *,
        threshold: Literal["otsu", "adaptive"] | float = "otsu",
        initial_pose: ArrayLike | None = None,
        head_hint: ArrayLike | None = None,
        min_confidence: float = 0.5,
        area_range: tuple[float, float] = (0.5, 2.0),
        min_contrast: float = 20.0,
        search_margin_px: float | None = None,
        use_roi: bool = True,
        dark_on_light: bool = True,
        max_iterations: int = 20,
        max_joint_angle: float = 2.5,
        background: NDArray[np.uint8] | None = None,
        smooth_px: float | None = None,
        noise_floor_sigmas: float = 5.0,
    ) -> None:
        self.lengths = np.asarray(lengths, dtype=float)
        if self.lengths.ndim != 1 or self.lengths.size < 1 or np.any(self.lengths <= 0):
            raise ValueError(f"lengths must be 1-D and positive [m], got {self.lengths!r}")
        if width <= 0:
            raise ValueError(f"width = {width} m must be > 0")
        if not (isinstance(threshold, (int, float)) or threshold in ("otsu", "adaptive")):
            raise ValueError(f"threshold = {threshold!r}: use 'otsu', 'adaptive' or a number")
        if not 0.0 <= min_confidence <= 1.0:
            raise ValueError(f"min_confidence = {min_confidence} must be in [0, 1]")
        if not 0 < area_range[0] < 1 < area_range[1]:
            raise ValueError(f"area_range = {area_range} must satisfy 0 < lo < 1 < hi")
        self.n_links = int(self.lengths.size)
        self.width = float(width)
        self.calibration = calibration
        self.threshold = threshold
        self.min_confidence = float(min_confidence)
        self.area_range = (float(area_range[0]), float(area_range[1]))
        self.min_contrast = float(min_contrast)
        self.use_roi = bool(use_roi)
        self.dark_on_light = bool(dark_on_light)
        self.max_iterations = int(max_iterations)
        self.max_joint_angle = float(max_joint_angle)
        self.background = None if background is None else _to_gray(background)
        if self.background is not None and not self.dark_on_light:
            self.background = cast(NDArray[np.uint8], cv2.bitwise_not(self.background))
        s = calibration.px_per_m
        self.lengths_px = self.lengths * s
        self.width_px = self.width * s
        self.smooth_px = (
            min(max(0.25 * self.width_px, 0.5), 3.0) if smooth_px is None else float(smooth_px)
        )
        if not (math.isfinite(self.smooth_px) and self.smooth_px >= 0):
            raise ValueError(f"smooth_px = {smooth_px!r} must be finite and >= 0 [px]")
        self.noise_floor_sigmas = float(noise_floor_sigmas)
        if not (math.isfinite(self.noise_floor_sigmas) and self.noise_floor_sigmas >= 0):
            raise ValueError(f"noise_floor_sigmas = {noise_floor_sigmas!r} must be finite and >= 0")
        # the static background gets the same smoothing as the frames (else the sharp
        # edges of static dark marks leave rings of darkness in the difference)
        self._background_s = self.background
        if self.background is not None and self.smooth_px > 0:
            k = 2 * math.ceil(2.0 * self.smooth_px) + 1
            self._background_s = cast(NDArray[np.uint8],
                                      cv2.GaussianBlur(self.background, (k, k), self.smooth_px))
        self.search_margin_px = (
            3.0 * self.width_px + 12.0 if search_margin_px is None else float(search_margin_px)
        )
        wpx = self.width_px
        self.expected_area_px = float(self.lengths_px.sum() * wpx + math.pi * wpx * wpx / 4.0)
        self._state = _State()
        self.reset(initial_pose=initial_pose, head_hint=head_hint)

    # -- state -----------------------------------------------------------------------------
    def reset(
        self, initial_pose: ArrayLike | None = None, head_hint: ArrayLike | None = None
    ) -> None:
        """Forget the track; optionally give a new pose or head hint (world units)."""
        st = _State()
        if initial_pose is not None:
            pose = np.asarray(initial_pose, dtype=float)
            if pose.shape != (2 + self.n_links,):
                raise ValueError(
                    f"initial_pose has shape {pose.shape}, expected ({2 + self.n_links},)"
                )
            st.params_px = self._world_to_params(pose)
            st.ref_params_px = st.params_px.copy()
            st.ref_thetas = pose[2:].copy()
        if head_hint is not None:
            st.head_hint_px = self.calibration.to_px(np.asarray(head_hint, dtype=float))
        self._state = st

    def _world_to_params(self, pose: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate([self.calibration.to_px(pose[:2]), -pose[2:]])

    # -- main entry ------------------------------------------------------------------------
    def update(self, frame: NDArray, timestamp: float | None = None) -> Pose:
        """Track the swimmer in one frame.

        Parameters
        ----------
        frame : ndarray of uint8, shape (H, W) or (H, W, 3)
            Grayscale or BGR frame.
        timestamp : float, optional
            Frame time [s], copied into the result.

        Returns
        -------
        Pose
            The estimate, or a result with ``lost=True`` and a ``reason``.
        """
        gray = _to_gray(frame)
        if not self.dark_on_light:
            gray = cast(NDArray[np.uint8], cv2.bitwise_not(gray))
        if self.background is not None and self.background.shape != gray.shape:
            raise ValueError(
                f"frame is {gray.shape[::-1]} px but the background is "
                f"{self.background.shape[::-1]} px"
            )
        st = self._state
        prior = st.params_px
        if prior is not None and st.prev_params_px is not None:
            prior = 2.0 * prior - st.prev_params_px  # constant-velocity prediction
        pose = None
        if prior is not None and self.use_roi:
            roi = self._roi(prior, gray.shape)
            pose = self._process(gray, roi, prior, timestamp, in_roi=True)
        if pose is None or pose.lost:
            full = (0, 0, gray.shape[1], gray.shape[0])
            pose = self._process(gray, full, prior, timestamp, in_roi=False)
        assert pose is not None  # the full-frame pass always returns a result
        if pose.lost:
            st.params_px = None
            st.prev_params_px = None
        else:
            params = np.concatenate([pose.joints_px[0], -pose.thetas])
            st.prev_params_px = st.params_px
            st.params_px = params
            st.ref_params_px = params
            st.ref_thetas = pose.thetas.copy()
        return pose

    __call__ = update

    def _roi(
        self, params: NDArray[np.float64], shape: tuple[int, ...]
    ) -> tuple[int, int, int, int]:
        j = _chain_px(params, self.lengths_px)
        m = self.search_margin_px + 0.5 * self.width_px
        lo = np.floor(j.min(axis=0) - m).astype(int)
        hi = np.ceil(j.max(axis=0) + m).astype(int) + 1
        h, w = shape[:2]
        return max(lo[0], 0), max(lo[1], 0), min(hi[0], w), min(hi[1], h)

    def _segment(
        self, g: NDArray[np.uint8], roi: tuple[int, int, int, int]
    ) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8], str]:
        """Darkness images and mask of the region ``roi = (u0, v0, u1, v1)`` [px] of the
        frame, gray ``g`` (see :func:`.segmentation._segment`)."""
        static_bg = None
        if self._background_s is not None:
            u0, v0, u1, v1 = roi
            static_bg = self._background_s[v0:v1, u0:u1]
        return _segment(
            g,
            static_bg,
            width_px=self.width_px,
            smooth_px=self.smooth_px,
            threshold=self.threshold,
            min_contrast=self.min_contrast,
            noise_floor_sigmas=self.noise_floor_sigmas,
        )

    def _process(
        self,
        gray: NDArray[np.uint8],
        roi: tuple[int, int, int, int],
        prior: NDArray[np.float64] | None,
        timestamp: float | None,
        in_roi: bool,
    ) -> Pose | None:
        n = self.n_links

        def fail(reason: str, area: float = 0.0) -> Pose | None:
            # inside a ROI a failure only means "look at the whole frame"
            return None if in_roi else Pose.lost_result(n, reason, timestamp, area_px=area)

        u0, v0, u1, v1 = roi
        if u1 - u0 < 4 or v1 - v0 < 4:
            return fail("empty region")
        g = gray[v0:v1, u0:u1]
        d, d_raw, mask, why = self._segment(g, roi)
        if why:
            return fail(why)
        contours, areas = _regions(mask)
        a_exp = self.expected_area_px
        a_max = float(areas.max()) if areas.size else 0.0
        if a_max < 0.1 * a_exp:
            return fail(f"no blob: largest dark region {a_max:.0f} px^2 < 10 % of expected", a_max)
        h_full, w_full = gray.shape

        def cut_by_frame(rect: Sequence[int]) -> bool:
            x, y, bw, bh = rect
            return u0 + x <= 0 or v0 + y <= 0 or u0 + x + bw >= w_full or v0 + y + bh >= h_full

        lo, hi = self.area_range
        # plausibility by the half-contrast area (see _Blob), evaluated for every blob
        # large enough to be the swimmer and not so large that it cannot be
        evaluated = np.flatnonzero((areas >= lo * a_exp) & (areas <= _MAX_MASK_AREA * a_exp))
        blobs = {int(i): _Blob.of(contours[int(i)], mask, d) for i in evaluated}
        half = np.array([b.half_area for b in blobs.values()])
        cand = np.array([i for i, b in blobs.items() if lo * a_exp <= b.half_area <= hi * a_exp])
        if cand.size == 0:
            big = np.flatnonzero(areas >= 0.1 * a_exp)
            if any(cut_by_frame(cv2.boundingRect(contours[int(i)])) for i in big):
                return fail("swimmer leaving the view: blob cut by the frame border", a_max)
            a_off, kind = (float(half.max()), "half-contrast") if half.size else (a_max, "mask")
            return fail(
                f"blob area far off expected: largest {a_off:.0f} px^2 ({kind}) vs "
                f"{a_exp:.0f} px^2 expected (allowed x{lo}..x{hi})",
                a_off,
            )
        # score: mismatch of area and elongation (log ratios), plus the distance from the
        # predicted / last known position in body lengths
        shapes = [_shape_stats(contours[i]) for i in cand]
        el_exp = (self.lengths_px.sum() + self.width_px) / self.width_px
        el = np.array([e for _, e in shapes])
        cand_area = np.array([blobs[int(i)].half_area for i in cand])
        score = np.abs(np.log(cand_area / a_exp)) + np.abs(np.log(el / el_exp))
        ref = prior if prior is not None else self._state.ref_params_px
        if ref is not None:
            c_ref = _chain_px(ref, self.lengths_px).mean(axis=0) - (u0, v0)
            body = self.lengths_px.sum() + self.width_px
            score = score + np.array([np.hypot(*(c - c_ref)) for c, _ in shapes]) / body
        blob = blobs[int(cand[int(np.argmin(score))])]
        x, y, bw, bh = blob.rect
        if cut_by_frame(blob.rect):
            return Pose.lost_result(
                n,
                "swimmer leaving the view: blob cut by the frame border",
                timestamp,
                area_px=blob.half_area,
            )
        if in_roi and (x <= 0 or y <= 0 or x + bw >= u1 - u0 or y + bh >= v1 - v0):
            return None  # blob cut by the ROI: redo on the full frame
        raw = d_raw[y : y + bh, x : x + bw][blob.ys, blob.xs].astype(float)
        w = np.minimum(raw / max(float(np.percentile(raw, 90)), 1.0), 1.0)
        q = np.stack([blob.xs + (u0 + x), blob.ys + (v0 + y)], axis=1).astype(float)
        return self._fit_and_score(q, w, mask, (u0, v0), blob.half_area, prior, timestamp)

    def _fit_and_score(
        self,
        q: NDArray[np.float64],
        w: NDArray[np.float64],
        mask: NDArray[np.uint8],
        offset: tuple[int, int],
        area: float,
        prior: NDArray[np.float64] | None,
        timestamp: float | None,
    ) -> Pose:
        n = self.n_links
        lpx = self.lengths_px
        outlier = 0.5 * self.width_px + 2.0
        st = self._state
        fitted = None
        if prior is not None:
            fitted = _fit_chain(q, w, prior, lpx, outlier, self.max_iterations)
            if fitted[1] > 0.25 * self.width_px**2:  # rms > width / 2: the prior was no good
                fitted = None
        if fitted is None:
            fitted = self._acquire(q, w, outlier)
        params, cost, dist = fitted
        joints_px = _chain_px(params, lpx)

        # --- confidence -------------------------------------------------------------------
        h, w_img = mask.shape
        seg_len = np.linalg.norm(np.diff(joints_px, axis=0), axis=1)
        samples = [
            joints_px[i]
            + np.linspace(0, 1, max(2, int(seg_len[i])))[:, None]
            * (joints_px[i + 1] - joints_px[i])
            for i in range(n)
        ]
        pts = np.round(np.concatenate(samples) - offset).astype(int)
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < w_img) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        on = np.zeros(pts.shape[0], bool)
        on[inside] = mask[pts[inside, 1], pts[inside, 0]] > 0
        coverage = float(on.mean())
        explained = float(np.sum(w[dist <= outlier]) / max(np.sum(w), 1e-12))
        ratio = area / self.expected_area_px
        area_score = math.exp(-(math.log(ratio) ** 2) / (2 * 0.5**2))
        confidence = coverage * explained * area_score
        rms = math.sqrt(cost)

        thetas = -params[2:]
        if st.ref_thetas is not None:
            thetas = thetas + _TWO_PI * np.round((st.ref_thetas - thetas) / _TWO_PI)
        else:
            thetas = (thetas + math.pi) % _TWO_PI - math.pi
        joints_m = self.calibration.to_world(joints_px)
        bend = np.abs((np.diff(thetas) + math.pi) % _TWO_PI - math.pi)
        if bend.size and float(bend.max()) > self.max_joint_angle:
            return Pose.lost_result(
                n,
                f"implausible shape: joint angle {float(bend.max()):.2f} rad > "
                f"max_joint_angle {self.max_joint_angle:.2f} rad (chain folded onto a blob)",
                timestamp,
                confidence,
                area,
            )
        if confidence < self.min_confidence:
            reason = (
                f"low confidence {confidence:.2f} < {self.min_confidence:.2f} "
                f"(coverage {coverage:.2f}, explained {explained:.2f}, area ratio {ratio:.2f})"
            )
            return Pose.lost_result(n, reason, timestamp, confidence, area)
        return Pose(
            x=float(joints_m[0, 0]),
            y=float(joints_m[0, 1]),
            thetas=thetas,
            joints=joints_m,
            joints_px=joints_px,
            confidence=confidence,
            lost=False,
            reason="",
            timestamp=timestamp,
            area_px=float(area),
            rms_px=rms,
        )

    def _acquire(
        self, q: NDArray[np.float64], w: NDArray[np.float64], outlier: float
    ) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
        """Fit without a usable prior: blob-axis start, both directions, pick head/tail."""
        lpx = self.lengths_px
        init = _init_from_blob(q, w, lpx)
        fwd = _fit_chain(q, w, init, lpx, outlier, self.max_iterations)
        if np.allclose(lpx, lpx[::-1], rtol=1e-9):  # symmetric: same polyline reversed
            rev = (_reverse_params(fwd[0], lpx), fwd[1], fwd[2])
        else:
            rev = _fit_chain(q, w, _reverse_params(init, lpx), lpx, outlier, self.max_iterations)
        return rev if self._prefer_reversed(fwd[0], rev[0], fwd[1], rev[1]) else fwd

    def _prefer_reversed(
        self, fwd: NDArray[np.float64], rev: NDArray[np.float64], cost: float, rcost: float
    ) -> bool:
        """Head/tail decision on (re)acquisition."""
        st = self._state
        lpx = self.lengths_px
        if st.ref_params_px is not None:
            ref = _chain_px(st.ref_params_px, lpx)
            df = np.sum((_chain_px(fwd, lpx) - ref) ** 2)
            dr = np.sum((_chain_px(rev, lpx) - ref) ** 2)
            return bool(dr < df)
        if st.head_hint_px is not None:
            df = np.sum((fwd[:2] - st.head_hint_px) ** 2)
            dr = np.sum((rev[:2] - st.head_hint_px) ** 2)
            return bool(dr < df)
        return bool(rcost < cost * (1.0 - 1e-6))


def track_frames(
    frames: Iterable[NDArray], tracker: Tracker, timestamps: Sequence[float] | None = None
) -> list[Pose]:
    """Run ``tracker`` over frames.

    Parameters
    ----------
    frames : iterable of ndarray, each (H, W) or (H, W, 3) uint8
    tracker : Tracker
    timestamps : sequence of float, optional
        Frame times [s].

    Returns
    -------
    list of Pose
    """
    out = []
    for i, f in enumerate(frames):
        out.append(tracker.update(f, None if timestamps is None else float(timestamps[i])))
    return out


def track_camera(
    camera: Camera,
    tracker: Tracker,
    max_frames: int | None = None,
    annotated_path: str | PathLike[str] | None = None,
    fps: float = 30.0,
) -> list[Pose]:
    """Read frames from a camera until it runs out (or ``max_frames``) and track them.

    Parameters
    ----------
    camera : Camera
        Any object with ``read() -> (frame or None, timestamp [s])``.
    tracker : Tracker
    max_frames : int, optional
    annotated_path : str or path-like, optional
        If given, an annotated MJPG AVI is written there.
    fps : float, default 30
        Frame rate of the annotated video [1/s].

    Returns
    -------
    list of Pose
    """
    poses: list[Pose] = []
    shown: list[NDArray[np.uint8]] = []
    while max_frames is None or len(poses) < max_frames:
        frame, t = camera.read()
        if frame is None:
            break
        pose = tracker.update(frame, t)
        poses.append(pose)
        if annotated_path is not None:
            shown.append(annotate(frame, pose))
    if annotated_path is not None and shown:
        write_video(annotated_path, shown, fps)
    return poses
