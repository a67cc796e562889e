"""Synthetic top-view video of a simulated planar N-link swimmer.

The images imitate a camera looking down on a glycerin dish: a dark swimmer on a
light background, optionally with optical blur, sensor noise, uneven lighting and
dark distractors (dust, bubbles, debris).  Ground truth (pose and joint pixel
positions) is returned with the frames so that trackers can be tested.

Conventions
-----------
World coordinates ``(x, y)`` are in metres with ``y`` pointing *up*; image
coordinates ``(u, v)`` are in pixels with ``u`` to the right, ``v`` *down*, and
integer values at pixel centres (the OpenCV convention)::

    u = origin_u + px_per_m * x
    v = origin_v - px_per_m * y

so a world angle ``theta`` appears in the image as ``-theta``.  A pose is the
vector ``(x, y, theta_1, ..., theta_N)`` where ``(x, y)`` is the free end of
link 1 and link ``i`` spans from joint ``p_i`` to
``p_{i+1} = p_i + L_i (cos theta_i, sin theta_i)``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "RenderTruth",
    "joint_positions",
    "random_distractors",
    "render_frames",
    "world_to_pixel",
    "write_video",
]

_SHIFT = 4  # fractional bits for sub-pixel OpenCV drawing
_ONE = 1 << _SHIFT


def joint_positions(poses: ArrayLike, lengths: ArrayLike) -> NDArray[np.float64]:
    """Joint positions of N-link chains.

    Parameters
    ----------
    poses : array_like, shape (..., 2 + N)
        ``(x, y, theta_1, ..., theta_N)`` in metres and radians.
    lengths : array_like, shape (N,)
        Link lengths [m].

    Returns
    -------
    ndarray, shape (..., N + 1, 2)
        Joint positions ``p_1 .. p_{N+1}`` [m]; ``p_1`` is the free end of link 1.
    """
    poses = np.asarray(poses, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    n = lengths.shape[0]
    if poses.shape[-1] != 2 + n:
        raise ValueError(
            f"poses has last dimension {poses.shape[-1]}, expected 2 + N = {2 + n} "
            f"for N = {n} links"
        )
    th = poses[..., 2:]
    steps = np.stack([np.cos(th), np.sin(th)], axis=-1) * lengths[:, None]
    start = poses[..., None, :2]
    return np.concatenate([start, start + np.cumsum(steps, axis=-2)], axis=-2)


def world_to_pixel(
    xy: ArrayLike, px_per_m: float, origin_px: tuple[float, float]
) -> NDArray[np.float64]:
    """Map world points [m] to image coordinates [px] (y up -> v down).

    Parameters
    ----------
    xy : array_like, shape (..., 2)
        World coordinates [m].
    px_per_m : float
        Scale [px/m].
    origin_px : tuple of float
        Image position ``(u, v)`` [px] of the world origin.

    Returns
    -------
    ndarray, shape (..., 2)
        Image coordinates ``(u, v)`` [px].
    """
    xy = np.asarray(xy, dtype=float)
    out = np.empty_like(xy)
    out[..., 0] = origin_px[0] + px_per_m * xy[..., 0]
    out[..., 1] = origin_px[1] - px_per_m * xy[..., 1]
    return out


@dataclass(frozen=True)
class RenderTruth:
    """Ground truth for rendered frames.

    Attributes
    ----------
    poses : ndarray, shape (T, 2 + N)
        Poses ``(x, y, theta_1..theta_N)`` [m, rad].
    joints_m : ndarray, shape (T, N + 1, 2)
        Joint positions in world coordinates [m].
    joints_px : ndarray, shape (T, N + 1, 2)
        Joint positions in image coordinates ``(u, v)`` [px].
    in_view : ndarray of bool, shape (T,)
        True where the whole swimmer (including its thickness) is inside the frame.
    distractors_px : ndarray, shape (K, 3)
        Distractor discs ``(u, v, radius)`` [px].
    width_px : float
        Drawn link thickness [px].
    px_per_m : float
        Scale [px/m].
    origin_px : tuple of float
        Image position of the world origin [px].
    """

    poses: NDArray[np.float64]
    joints_m: NDArray[np.float64]
    joints_px: NDArray[np.float64]
    in_view: NDArray[np.bool_]
    distractors_px: NDArray[np.float64]
    width_px: float
    px_per_m: float
    origin_px: tuple[float, float]


def _lighting(
    size: tuple[int, int], amplitude: float, rng: np.random.Generator
) -> NDArray[np.float32]:
    """Smooth multiplicative illumination field, shape (H, W), mean about 1."""
    w, h = size
    if amplitude <= 0:
        return np.ones((h, w), np.float32)
    u = (np.arange(w, dtype=np.float32) - (w - 1) / 2) / max(w, h)
    v = (np.arange(h, dtype=np.float32) - (h - 1) / 2) / max(w, h)
    ang = rng.uniform(0, 2 * np.pi)
    cu, cv_ = rng.uniform(-0.15, 0.15, size=2)
    grad = np.cos(ang) * u[None, :] + np.sin(ang) * v[:, None]  # in [-0.5, 0.5]
    vign = (u[None, :] - cu) ** 2 + (v[:, None] - cv_) ** 2  # in [0, ~0.5]
    field = 1.0 + amplitude * (1.2 * grad - 1.6 * (vign - vign.mean()))
    return np.clip(field, 0.05, None).astype(np.float32)


def _draw_chain(
    mask: NDArray[np.float32],
    joints_px: NDArray[np.float64],
    width_px: float,
    supersample: int,
) -> bool:
    """Draw one chain into ``mask`` (values in [0, 1]); return True if fully in view."""
    h, w = mask.shape
    r = 0.5 * width_px + 2.0
    lo = np.floor(joints_px.min(axis=0) - r).astype(int)
    hi = np.ceil(joints_px.max(axis=0) + r).astype(int) + 1
    in_view = bool(lo[0] >= 0 and lo[1] >= 0 and hi[0] <= w and hi[1] <= h)
    u0, v0 = max(lo[0], 0), max(lo[1], 0)
    u1, v1 = min(hi[0], w), min(hi[1], h)
    if u1 <= u0 or v1 <= v0:
        return in_view
    # draw in an un-clipped, supersampled patch, then area-average it down
    ss = supersample
    pw, ph = hi[0] - lo[0], hi[1] - lo[1]
    patch = np.zeros((ph * ss, pw * ss), np.uint8)
    pts = ((joints_px - lo) + 0.5) * ss - 0.5
    fixed = np.round(pts * _ONE).astype(np.int64)
    thick = max(1, round(width_px * ss))
    for a, b in zip(fixed[:-1], fixed[1:], strict=True):
        cv2.line(
            patch, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 255, thick, cv2.LINE_AA, _SHIFT
        )
    if ss > 1:
        patch = cv2.resize(patch, (pw, ph), interpolation=cv2.INTER_AREA)
    sub = patch[v0 - lo[1] : v1 - lo[1], u0 - lo[0] : u1 - lo[0]].astype(np.float32) / 255.0
    np.maximum(mask[v0:v1, u0:u1], sub, out=mask[v0:v1, u0:u1])
    return in_view


def random_distractors(
    n: int,
    size: tuple[int, int],
    avoid_px: ArrayLike,
    width_px: float,
    seed: int | np.random.Generator | None = None,
    margin_px: float = 6.0,
) -> NDArray[np.float64]:
    """Random dark discs placed away from a region the swimmer visits.

    Parameters
    ----------
    n : int
        Number of discs.
    size : tuple of int
        Frame size ``(W, H)`` [px].
    avoid_px : array_like, shape (..., 2)
        Image points ``(u, v)`` [px] (e.g. all joint positions of a trajectory);
        discs stay outside their bounding box grown by ``margin_px``.
    width_px : float
        Swimmer thickness [px]; disc radii are drawn from ``[1, 2.5 * width_px]``.
    seed : int or numpy Generator, optional
    margin_px : float, default 6
        Extra clearance around the avoided box [px].

    Returns
    -------
    ndarray, shape (K, 3)
        Discs ``(u, v, radius)`` [px]; ``K < n`` if the frame is too crowded.
    """
    if n < 0:
        raise ValueError(f"distractors = {n} must be >= 0")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    pts = np.asarray(avoid_px, dtype=float).reshape(-1, 2)
    lo = pts.min(axis=0) - margin_px
    hi = pts.max(axis=0) + margin_px
    w, h = size
    out: list[tuple[float, float, float]] = []
    tries = 0
    while len(out) < n and tries < 1000 * max(n, 1):
        tries += 1
        r = float(rng.uniform(1.0, 2.5 * max(width_px, 1.0)))
        u, v = float(rng.uniform(r, w - r)), float(rng.uniform(r, h - r))
        if (lo[0] - r <= u <= hi[0] + r) and (lo[1] - r <= v <= hi[1] + r):
            continue
        out.append((u, v, r))
    return np.asarray(out, dtype=float).reshape(-1, 3)


_GAINS = np.array([0.93, 1.0, 1.06], np.float32)  # slightly bluish dish in BGR


@dataclass
class Scene:
    """The static part of a rendered video (dish, lighting, distractors) and the drawing of one
    frame of the swimmer over it; :func:`render_frames` and
    :class:`~magswim.lab.camera.RenderedCamera` share it, the camera building it only once."""

    static: NDArray[np.float32]
    base: NDArray[np.float32]
    scale: NDArray[np.float32]
    discs: NDArray[np.float64]
    width_px: float
    blur: float
    supersample: int

    @classmethod
    def build(cls, size, width_px, blur, uneven_lighting, distractors, joints_px, rng,
              background=210.0, foreground=50.0, supersample=4) -> Scene:
        w, h = int(size[0]), int(size[1])
        illum = _lighting((w, h), float(uneven_lighting), rng)
        if isinstance(distractors, (int, np.integer)):
            pad = 0.5 * width_px + 3 * blur + 2
            discs = random_distractors(int(distractors), (w, h), joints_px, width_px, rng, pad)
        else:
            discs = np.asarray(distractors, dtype=float)
            if discs.ndim != 2 or discs.shape[1] != 3:
                raise ValueError(
                    f"distractors must be an int or an array of shape (K, 3), got {discs.shape}"
                )
        static = np.zeros((h, w), np.float32)
        for u, v, r in discs:
            patch = np.zeros((h, w), np.uint8)
            cv2.circle(
                patch,
                (round(u * _ONE), round(v * _ONE)),
                max(1, round(r * _ONE)),
                255,
                -1,
                cv2.LINE_AA,
                _SHIFT,
            )
            np.maximum(static, patch.astype(np.float32) / 255.0, out=static)
        depth = float(background - foreground)
        base = (illum * float(background)).astype(np.float32)
        scale = (illum * depth).astype(np.float32)
        return cls(static, base, scale, discs, float(width_px), float(blur), int(supersample))

    def clean(self, joints_px: NDArray[np.float64],
              color: bool = False) -> tuple[NDArray[np.float32], bool]:
        """The noise-free image (float32 grey levels, (H, W) or (H, W, 3)) of the chain with
        joints ``joints_px`` (N+1, 2) [px], and whether it is fully in view."""
        mask = self.static.copy()
        in_view = _draw_chain(mask, joints_px, self.width_px, self.supersample)
        if self.blur > 0:
            mask = cast(NDArray[np.float32], cv2.GaussianBlur(mask, (0, 0), self.blur))
        img = self.base - self.scale * mask
        if color:
            img = img[:, :, None] * _GAINS
        return img, in_view


def render_frames(
    poses: ArrayLike,
    lengths: ArrayLike,
    width: float,
    px_per_m: float,
    size: tuple[int, int] = (640, 480),
    origin_px: tuple[float, float] | None = None,
    blur: float = 1.0,
    noise_sigma: float = 3.0,
    uneven_lighting: float = 0.0,
    distractors: int | ArrayLike = 0,
    seed: int | None = None,
    *,
    color: bool = False,
    background: float = 210.0,
    foreground: float = 50.0,
    supersample: int = 4,
) -> tuple[NDArray[np.uint8], RenderTruth]:
    """Render top-view frames of an N-link swimmer.

    Parameters
    ----------
    poses : array_like, shape (T, 2 + N) or (2 + N,)
        Poses ``(x, y, theta_1..theta_N)`` [m, rad]; a single pose gives T = 1.
    lengths : array_like, shape (N,)
        Link lengths [m].
    width : float
        Link thickness [m].  Links are drawn as capsules (round caps).
    px_per_m : float
        Image scale [px/m].
    size : tuple of int, default (640, 480)
        Frame size ``(width, height)`` [px].
    origin_px : tuple of float, optional
        Image position ``(u, v)`` [px] of the world origin; default the frame
        centre ``((W - 1) / 2, (H - 1) / 2)``.
    blur : float, default 1.0
        Standard deviation of the Gaussian optical blur [px]; 0 disables it.
    noise_sigma : float, default 3.0
        Standard deviation of additive Gaussian sensor noise [grey levels].
    uneven_lighting : float, default 0.0
        Relative amplitude of a smooth illumination gradient plus vignette
        (0.3 means roughly +-30 %).
    distractors : int or array_like, shape (K, 3), default 0
        Number of random dark discs placed away from the swimmer's path, or
        explicit discs ``(u, v, radius)`` [px].  Distractors are static.
    seed : int, optional
        Seed for the lighting, distractor and noise random numbers.
    color : bool, default False
        Return BGR frames (shape (T, H, W, 3)) instead of grayscale.
    background, foreground : float
        Grey level of the dish and of the swimmer under unit illumination.
    supersample : int, default 4
        Supersampling factor for anti-aliased drawing.

    Returns
    -------
    frames : ndarray of uint8, shape (T, H, W) or (T, H, W, 3)
        Rendered frames (dark swimmer on light background).
    truth : RenderTruth
        Ground truth poses and joint positions.
    """
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim != 1 or lengths.size < 1 or np.any(lengths <= 0):
        raise ValueError(f"lengths must be a 1-D array of positive values [m], got {lengths!r}")
    if width <= 0 or px_per_m <= 0:
        raise ValueError(f"width = {width} m and px_per_m = {px_per_m} must both be > 0")
    if supersample < 1:
        raise ValueError(f"supersample = {supersample} must be >= 1")
    w, h = int(size[0]), int(size[1])
    if origin_px is None:
        origin_px = ((w - 1) / 2.0, (h - 1) / 2.0)
    origin_px = (float(origin_px[0]), float(origin_px[1]))
    rng = np.random.default_rng(seed)

    joints_m = joint_positions(poses, lengths)  # (T, N+1, 2)
    joints_px = world_to_pixel(joints_m, px_per_m, origin_px)
    width_px = float(width * px_per_m)
    scene = Scene.build((w, h), width_px, blur, uneven_lighting, distractors, joints_px, rng,
                        background, foreground, supersample)

    n_frames = poses.shape[0]
    shape = (n_frames, h, w, 3) if color else (n_frames, h, w)
    frames = np.empty(shape, np.uint8)
    in_view = np.empty(n_frames, bool)
    for k in range(n_frames):
        img, in_view[k] = scene.clean(joints_px[k], color)
        if noise_sigma > 0:
            img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(noise_sigma)
        np.clip(img, 0, 255, out=img)
        frames[k] = (img + 0.5).astype(np.uint8)
    discs = scene.discs

    truth = RenderTruth(
        poses=poses,
        joints_m=joints_m,
        joints_px=joints_px,
        in_view=in_view,
        distractors_px=discs,
        width_px=width_px,
        px_per_m=float(px_per_m),
        origin_px=origin_px,
    )
    return frames, truth


def write_video(
    path: str | PathLike[str],
    frames: ArrayLike | Sequence[NDArray[np.uint8]],
    fps: float,
) -> None:
    """Write frames to an MJPG-encoded AVI file with OpenCV.

    Parameters
    ----------
    path : str or path-like
        Output file (``.avi``).
    frames : array_like of uint8, shape (T, H, W) or (T, H, W, 3)
        Grayscale or BGR frames; all must have the same size.
    fps : float
        Frame rate [1/s].

    Raises
    ------
    ValueError
        If there are no frames or ``fps`` is not positive.
    OSError
        If OpenCV cannot open the writer.
    """
    if fps <= 0:
        raise ValueError(f"fps = {fps} must be > 0")
    seq = list(cast("Iterable[ArrayLike]", frames))  # frames along the first axis
    if not seq:
        raise ValueError("frames is empty: nothing to write")
    first = np.asarray(seq[0])
    h, w = first.shape[:2]
    is_color = first.ndim == 3
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter.fourcc(*"MJPG"), float(fps), (w, h), isColor=is_color
    )
    if not writer.isOpened():
        raise OSError(f"OpenCV could not open an MJPG AVI writer for {str(path)!r}")
    try:
        for i, f in enumerate(seq):
            f = np.ascontiguousarray(f, dtype=np.uint8)
            if f.shape[:2] != (h, w) or (f.ndim == 3) != is_color:
                raise ValueError(f"frame {i} has shape {f.shape}, expected {first.shape}")
            writer.write(f)
    finally:
        writer.release()
