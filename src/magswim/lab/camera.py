"""Frame sources for the tracker: real cameras, video files and rendered simulations.

Every source implements the :class:`Camera` protocol, ``read() -> (frame, t)``,
where ``frame`` is a uint8 image of shape (H, W) or (H, W, 3) (BGR), or ``None``
once the source is exhausted, and ``t`` is the frame time in seconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from os import PathLike
from typing import Any, Protocol, cast, runtime_checkable

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from magswim.lab.render import (
    RenderTruth,
    Scene,
    joint_positions,
    random_distractors,
    world_to_pixel,
)

__all__ = ["Camera", "RenderedCamera", "VideoCamera", "iter_frames"]


@runtime_checkable
class Camera(Protocol):
    """Anything that yields timestamped frames."""

    def read(self) -> tuple[NDArray[np.uint8] | None, float]:
        """Next frame (uint8, (H, W) or (H, W, 3) BGR; ``None`` when exhausted) and time [s]."""
        ...


def iter_frames(
    camera: Camera, max_frames: int | None = None
) -> Iterator[tuple[NDArray[np.uint8], float]]:
    """Iterate ``(frame, t)`` pairs until the camera is exhausted or ``max_frames``."""
    count = 0
    while max_frames is None or count < max_frames:
        frame, t = camera.read()
        if frame is None:
            return
        count += 1
        yield frame, t


class VideoCamera:
    """A camera device or video file read through ``cv2.VideoCapture``.

    Parameters
    ----------
    source : int or str or path-like
        Device index (e.g. ``0``) or video file path.
    grayscale : bool, default False
        Convert frames to single-channel uint8.
    size : tuple of int, optional
        Requested capture size ``(W, H)`` [px] for devices.
    fps : float, optional
        Requested device frame rate [1/s].

    Notes
    -----
    Timestamps are the container's presentation time (``CAP_PROP_POS_MSEC``) for
    files and ``time.monotonic()`` at capture for devices.

    Raises
    ------
    OSError
        If the source cannot be opened.
    """

    def __init__(
        self,
        source: int | str | PathLike[str],
        grayscale: bool = False,
        size: tuple[int, int] | None = None,
        fps: float | None = None,
    ) -> None:
        self.is_file = not isinstance(source, int)
        self.source = source if isinstance(source, int) else str(source)
        self.grayscale = grayscale
        self._cap = cv2.VideoCapture(self.source)
        if not self._cap.isOpened():
            raise OSError(f"cv2.VideoCapture could not open {self.source!r}")
        if size is not None:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, float(size[0]))
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, float(size[1]))
        if fps is not None:
            self._cap.set(cv2.CAP_PROP_FPS, float(fps))
        self._t0 = time.monotonic()

    @property
    def fps(self) -> float:
        """Nominal frame rate reported by OpenCV [1/s] (0 if unknown)."""
        return float(self._cap.get(cv2.CAP_PROP_FPS))

    @property
    def frame_count(self) -> int:
        """Number of frames of a file (-1 or 0 if unknown)."""
        return int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))

    def read(self) -> tuple[NDArray[np.uint8] | None, float]:
        """Grab the next frame; ``(None, t)`` at end of file or on a read error."""
        ok, frame = self._cap.read()
        # after read(), POS_MSEC is the presentation time of the frame just decoded
        t = (
            float(self._cap.get(cv2.CAP_PROP_POS_MSEC)) * 1e-3
            if self.is_file
            else time.monotonic() - self._t0
        )
        if not ok or frame is None:
            return None, t
        if self.grayscale and frame.ndim == 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        return cast(NDArray[np.uint8], frame), t  # VideoCapture decodes 8-bit frames

    def release(self) -> None:
        """Close the device or file."""
        self._cap.release()

    def __enter__(self) -> VideoCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


class RenderedCamera:
    """A simulated camera serving frames rendered by :func:`render_frames`.

    Parameters
    ----------
    poses : array_like, shape (T, 2 + N), or callable
        Pose sequence ``(x, y, theta_1..theta_N)`` [m, rad], served one per
        ``read()`` at ``t = i / fps``; or a callable ``pose_fn(t) -> (2 + N,)``
        queried at the current time (hardware-in-the-loop: the pose comes from a
        running simulation).  With a callable, the time is
        ``clock() - clock()_at_start`` unless ``fps`` is given, in which case
        frames are spaced ``1 / fps`` apart in simulated time.
    lengths : array_like, shape (N,)
        Link lengths [m].
    width : float
        Link thickness [m].
    px_per_m : float
        Image scale [px/m].
    fps : float, optional
        Frame rate [1/s]; default 30 for a sequence, real time for a callable.
    max_frames : int, optional
        Stop (return ``None``) after this many frames (callable sources).
    clock : callable, default time.monotonic
        Time source [s] for real-time callable sources.
    **render_kwargs
        Passed to :func:`render_frames` (``size``, ``origin_px``, ``blur``,
        ``noise_sigma``, ``uneven_lighting``, ``distractors``, ``color``...).
        ``seed`` seeds the lighting, distractors and per-frame noise.

    Attributes
    ----------
    truth : list of RenderTruth
        Ground truth of every frame served so far.
    """

    def __init__(
        self,
        poses: ArrayLike | Callable[[float], ArrayLike],
        lengths: ArrayLike,
        width: float,
        px_per_m: float,
        fps: float | None = None,
        max_frames: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        **render_kwargs: Any,
    ) -> None:
        self.lengths = np.asarray(lengths, dtype=float)
        self.width = float(width)
        self.px_per_m = float(px_per_m)
        self._fn: Callable[[float], ArrayLike] | None
        if callable(poses):
            self._fn = poses
            self._poses = None
        else:
            self._fn = None
            self._poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if fps is not None and fps <= 0:
            raise ValueError(f"fps = {fps} must be > 0")
        self.fps = fps if fps is not None else (None if self._fn is not None else 30.0)
        self.max_frames = max_frames
        self._clock = clock
        self._t0 = clock()
        seed = render_kwargs.pop("seed", None)
        self._seed_seq = np.random.SeedSequence(seed)
        # lighting and distractors fixed for the whole "video"
        self._static_seed = int(self._seed_seq.generate_state(1)[0])
        self._kwargs = render_kwargs
        distractors = render_kwargs.get("distractors", 0)
        if isinstance(distractors, (int, np.integer)) and distractors > 0:
            # place the discs once, away from the whole known path (or the first pose)
            if self._poses is not None:
                path = self._poses
            else:
                assert self._fn is not None  # no pose sequence: a callable source
                path = np.asarray(self._fn(0.0), float)
            size = render_kwargs.get("size", (640, 480))
            origin = render_kwargs.get("origin_px") or ((size[0] - 1) / 2.0, (size[1] - 1) / 2.0)
            joints = world_to_pixel(joint_positions(path, self.lengths), self.px_per_m, origin)
            self._kwargs["distractors"] = random_distractors(
                int(distractors), size, joints, self.width * self.px_per_m, self._static_seed
            )
        self._i = 0
        self._scene: Scene | None = None
        self.truth: list[RenderTruth] = []

    def read(self) -> tuple[NDArray[np.uint8] | None, float]:
        """Render and return the next frame and its time [s] (``None`` when exhausted)."""
        if self.max_frames is not None and self._i >= self.max_frames:
            return None, self._time()
        if self._poses is not None:
            if self._i >= self._poses.shape[0]:
                return None, self._time()
            pose = self._poses[self._i]
            t = self._time()
        else:
            t = self._time()
            assert self._fn is not None
            pose = np.asarray(self._fn(t), dtype=float)
        frame, truth = self._render(pose)
        self._i += 1
        self.truth.append(truth)
        return frame, t

    def _time(self) -> float:
        if self.fps is not None:
            return self._i / self.fps
        return self._clock() - self._t0

    def _render(self, pose: NDArray[np.float64]) -> tuple[NDArray[np.uint8], RenderTruth]:
        # the static scene is built once (from the fixed seed, as render_frames would build
        # it); the per-frame noise comes from OpenCV's generator seeded per frame, which runs
        # without holding the interpreter lock (a camera thread must not stall the control
        # loop)
        kw = self._kwargs
        size = kw.get("size", (640, 480))
        w, h = int(size[0]), int(size[1])
        origin = kw.get("origin_px") or ((w - 1) / 2.0, (h - 1) / 2.0)
        origin = (float(origin[0]), float(origin[1]))
        poses = np.asarray(pose, dtype=float)[None, :]
        joints_m = joint_positions(poses, self.lengths)
        joints_px = world_to_pixel(joints_m, self.px_per_m, origin)
        width_px = self.width * self.px_per_m
        if self._scene is None:
            blur = float(kw.get("blur", 1.0))
            self._scene = Scene.build(
                (w, h), width_px, blur, float(kw.get("uneven_lighting", 0.0)),
                kw.get("distractors", 0), joints_px[0],
                np.random.default_rng(self._static_seed),
                float(kw.get("background", 210.0)), float(kw.get("foreground", 50.0)),
                int(kw.get("supersample", 4)),
            )
        img, in_view = self._scene.clean(joints_px[0], bool(kw.get("color", False)))
        noise_sigma = float(kw.get("noise_sigma", 3.0))
        if noise_sigma > 0:
            seed = int(np.random.SeedSequence([self._static_seed, self._i]).generate_state(1)[0])
            cv2.setRNGSeed(seed & 0x7FFF_FFFF)
            noise = np.empty_like(img)
            # the cv2 stubs type mean and stddev as arrays; OpenCV takes scalars too
            cv2.randn(noise, 0.0, noise_sigma)  # type: ignore[call-overload]
            img = cast(NDArray[np.float32], cv2.add(img, noise))  # float32 + float32
        # round and saturate to 0..255 (the cv2 stubs type src2 as an array; a scalar works)
        frame = cast(NDArray[np.uint8],
                     cv2.convertScaleAbs(cv2.max(img, 0.0)))  # type: ignore[call-overload]
        truth = RenderTruth(poses=poses, joints_m=joints_m, joints_px=joints_px,
                            in_view=np.array([in_view]), distractors_px=self._scene.discs,
                            width_px=float(width_px), px_per_m=self.px_per_m, origin_px=origin)
        return frame, truth
