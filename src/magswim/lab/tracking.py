"""Top-view tracking of planar N-link swimmers in camera frames.

Pipeline per frame (:meth:`Tracker.update`):

1. Grayscale; denoise with a Gaussian of ``smooth_px`` (a quarter of the link
   width by default: sensor noise drops ~5x, a 6 px wide link barely widens);
   flat-field by a background estimate (area-downsample by 8, grey dilation
   that erases thin dark objects, bilinear upsample), giving a "darkness"
   image ``d = background - gray`` that is insensitive to smooth, uneven
   lighting.  A static background image (:func:`static_background`) may be
   given instead.
2. Threshold ``d`` (Otsu by default, or adaptive mean, or a fixed level),
   never below a noise floor (median + ``noise_floor_sigmas`` x the noise of
   ``d``).  The noise is the MAD of the *signed* difference; ``d`` itself is
   saturated at 0, which hides half of the noise distribution.
3. Blobs = external contours of the mask.  Candidates have a half-contrast
   area (pixels at least half as dark as the blob's 90th percentile: the
   area inside the half-maximum line, nearly blur-invariant, see
   :class:`_Blob`) within ``area_range`` of the expected area; the pick
   minimises the area and elongation mismatch plus the distance to the
   predicted (or last known) position in body lengths.
4. A chain model with the known link lengths is fitted to the blob's pixels
   by Gauss-Newton: the cost is the darkness-weighted (darkness of the
   unsmoothed frame) squared distance of every
   pixel to the chain's centre polyline (the swimmer is the set of points within
   ``width / 2`` of that polyline).  This is a per-link line fit with shared
   joints and works for any N; pixels are re-assigned to the nearest link at
   every iteration and pixels farther than ``width / 2 + 2 px`` are ignored.
5. Head/tail: the fit starts from the previous pose (constant-velocity
   prediction; temporal continuity).  On (re)acquisition the blob is split
   along its principal axis for a start, and of the two directions the one
   closest to the last good pose, or else to the user's hint, is kept.
6. Confidence = (fraction of the model centre line on the blob) x (fraction
   of the blob weight explained by the model) x (area agreement).  The tracker
   reports ``lost=True`` with a ``reason`` instead of guessing when there is no
   blob, when the blob area is far off, when the blob touches the frame border
   (swimmer leaving the view), when the fit is folded beyond
   ``max_joint_angle`` or when the confidence is below ``min_confidence``.

When the previous frame was tracked, only a region of interest around the
predicted pose is processed (about 1.5 ms CPU per 640x480 frame; full-frame
acquisition about 3 ms); :func:`benchmark_tracking` measures it.  On the
renderer's frames (6 px wide links, 10 px/mm) the head stays within 0.03 mm
up to noise sigma 15 grey levels and blur 2.5 px (tests/lab/test_tracking.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import TYPE_CHECKING, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from magswim.lab.render import world_to_pixel, write_video

if TYPE_CHECKING:  # pragma: no cover
    from magswim.lab.camera import Camera

__all__ = [
    "PixelCalibration",
    "Pose",
    "Tracker",
    "annotate",
    "benchmark_tracking",
    "demo_trajectory",
    "static_background",
    "track_camera",
    "track_frames",
    "write_annotated_video",
]

_BG_FACTOR = 8  # background-estimate downsampling factor [px]
_MAX_MASK_AREA = 10.0  # blobs above this x expected area are not examined further
_TWO_PI = 2.0 * math.pi


# ----------------------------------------------------------------------------------------------
# calibration
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PixelCalibration:
    """Pixel <-> world mapping of a top-view camera (scale, origin, y flip).

    ``u = origin_u + px_per_m * x`` and ``v = origin_v - px_per_m * y``: world
    ``y`` points up, image ``v`` points down, integer pixel coordinates are pixel
    centres.  This is the convention of :mod:`magswim.lab.render`.

    Parameters
    ----------
    px_per_m : float
        Scale [px/m] (10 px/mm is ``1e4``).
    origin_px : tuple of float, default (319.5, 239.5)
        Image position ``(u, v)`` [px] of the world origin.
    """

    px_per_m: float
    origin_px: tuple[float, float] = (319.5, 239.5)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.px_per_m) and self.px_per_m > 0):
            raise ValueError(f"px_per_m = {self.px_per_m!r} must be finite and > 0 [px/m]")
        object.__setattr__(self, "origin_px", (float(self.origin_px[0]), float(self.origin_px[1])))

    @property
    def px_per_mm(self) -> float:
        """Scale [px/mm]."""
        return self.px_per_m * 1e-3

    @property
    def mm_per_px(self) -> float:
        """Inverse scale [mm/px]."""
        return 1e3 / self.px_per_m

    @classmethod
    def from_points(
        cls,
        p1_px: ArrayLike,
        p2_px: ArrayLike,
        distance_m: float,
        origin_px: tuple[float, float] = (319.5, 239.5),
    ) -> PixelCalibration:
        """Calibrate the scale from two image points a known distance apart.

        Parameters
        ----------
        p1_px, p2_px : array_like, shape (2,)
            Image points ``(u, v)`` [px], e.g. two ruler marks.
        distance_m : float
            Their true distance [m].
        origin_px : tuple of float
            Image position of the world origin [px].
        """
        d = float(np.hypot(*(np.asarray(p2_px, float) - np.asarray(p1_px, float))))
        if distance_m <= 0 or d <= 0:
            raise ValueError(
                f"need distinct points and distance_m > 0, got {d} px and {distance_m} m"
            )
        return cls(px_per_m=d / distance_m, origin_px=origin_px)

    def to_px(self, xy: ArrayLike) -> NDArray[np.float64]:
        """World ``(x, y)`` [m], shape (..., 2) -> image ``(u, v)`` [px], shape (..., 2)."""
        return world_to_pixel(xy, self.px_per_m, self.origin_px)

    def to_world(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Image ``(u, v)`` [px], shape (..., 2) -> world ``(x, y)`` [m], shape (..., 2)."""
        uv = np.asarray(uv, dtype=float)
        out = np.empty_like(uv)
        out[..., 0] = (uv[..., 0] - self.origin_px[0]) / self.px_per_m
        out[..., 1] = (self.origin_px[1] - uv[..., 1]) / self.px_per_m
        return out


# ----------------------------------------------------------------------------------------------
# result
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Pose:
    """Tracking result for one frame.

    Attributes
    ----------
    x, y : float
        Free end of link 1 [m] (NaN when lost).
    thetas : ndarray, shape (N,)
        Absolute link angles [rad], counter-clockwise from world +x (NaN when lost).
    joints : ndarray, shape (N + 1, 2)
        Joint positions ``p_1 .. p_{N+1}`` [m] (NaN when lost).
    joints_px : ndarray, shape (N + 1, 2)
        Joint positions in image coordinates ``(u, v)`` [px] (NaN when lost).
    confidence : float
        In [0, 1]; 0 when lost for lack of a blob.
    lost : bool
        True when no trustworthy estimate exists for this frame.
    reason : str
        Why the frame was lost ('' when tracked).
    timestamp : float or None
        Frame time [s] as given to :meth:`Tracker.update`.
    area_px : float
        Half-contrast area of the selected blob [px^2] (0 when none): its pixels
        at least half as dark as its 90th-percentile darkness.
    rms_px : float
        RMS distance of blob pixels to the fitted centre line [px].
    """

    x: float
    y: float
    thetas: NDArray[np.float64]
    joints: NDArray[np.float64]
    joints_px: NDArray[np.float64]
    confidence: float
    lost: bool
    reason: str = ""
    timestamp: float | None = None
    area_px: float = 0.0
    rms_px: float = float("nan")

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return int(self.thetas.shape[0])

    @property
    def joint(self) -> NDArray[np.float64]:
        """Interior joint positions ``p_2 .. p_N`` [m], shape (N - 1, 2)."""
        return self.joints[1:-1]

    def as_array(self) -> NDArray[np.float64]:
        """Pose vector ``(x, y, theta_1..theta_N)`` [m, rad], shape (2 + N,)."""
        return np.concatenate([[self.x, self.y], self.thetas])

    @classmethod
    def lost_result(
        cls,
        n_links: int,
        reason: str,
        timestamp: float | None = None,
        confidence: float = 0.0,
        area_px: float = 0.0,
    ) -> Pose:
        """A lost result (all coordinates NaN)."""
        nan = float("nan")
        return cls(
            x=nan,
            y=nan,
            thetas=np.full(n_links, nan),
            joints=np.full((n_links + 1, 2), nan),
            joints_px=np.full((n_links + 1, 2), nan),
            confidence=float(confidence),
            lost=True,
            reason=reason,
            timestamp=timestamp,
            area_px=float(area_px),
        )


# ----------------------------------------------------------------------------------------------
# chain model in pixel coordinates: params = (u0, v0, phi_1..phi_N), phi = image angle
# ----------------------------------------------------------------------------------------------
def _chain_px(params: NDArray[np.float64], lengths_px: NDArray[np.float64]) -> NDArray[np.float64]:
    """Joints (N+1, 2) [px] of the pixel-space chain."""
    phi = params[2:]
    steps = np.stack([np.cos(phi), np.sin(phi)], axis=1) * lengths_px[:, None]
    out = np.empty((phi.shape[0] + 1, 2))
    out[0] = params[:2]
    out[1:] = params[:2] + np.cumsum(steps, axis=0)
    return out


def _reverse_params(params: NDArray[np.float64], lengths_px: NDArray[np.float64]) -> NDArray:
    """Same polyline, traversed from the other end."""
    j = _chain_px(params, lengths_px)
    return np.concatenate([j[-1], params[:1:-1] + math.pi])


def _project(
    q: NDArray[np.float64], joints: NDArray[np.float64], lengths_px: NDArray[np.float64]
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
    """Nearest link k (M,), its parameter s in [0, 1] (M,) and residual q - c (M, 2)."""
    n = lengths_px.shape[0]
    qx, qy = q[:, 0], q[:, 1]
    m = qx.shape[0]
    s_all = np.empty((n, m))
    ex_all = np.empty((n, m))
    ey_all = np.empty((n, m))
    for i in range(n):
        ax, ay = joints[i]
        dx, dy = joints[i + 1] - joints[i]
        rx = qx - ax
        ry = qy - ay
        s = np.clip((rx * dx + ry * dy) * (1.0 / (lengths_px[i] ** 2)), 0.0, 1.0)
        s_all[i] = s
        ex_all[i] = rx - s * dx
        ey_all[i] = ry - s * dy
    if n == 1:
        k = np.zeros(m, dtype=np.intp)
        return k, s_all[0], np.stack([ex_all[0], ey_all[0]], axis=1)
    k = np.argmin(ex_all * ex_all + ey_all * ey_all, axis=0)
    idx = np.arange(m)
    return k, s_all[k, idx], np.stack([ex_all[k, idx], ey_all[k, idx]], axis=1)


def _fit_chain(
    q: NDArray[np.float64],
    w: NDArray[np.float64],
    init: NDArray[np.float64],
    lengths_px: NDArray[np.float64],
    outlier_px: float,
    max_iter: int,
    tol_px: float = 1e-3,
) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
    """Gauss-Newton fit of the chain centre line to weighted pixels.

    Interior pixels contribute their signed normal distance to their nearest link,
    pixels beyond a link end (round caps, convex side of joints) their 2-D offset
    from that end point.  With ``c(p)`` the closest centre-line point at fixed link
    parameter ``s``, ``dc/dphi_j = L_j n_j f_j`` where ``n_j`` is the normal of link
    ``j`` and ``f_j`` is 1 for links before the pixel's link, ``s`` for its own link
    and 0 after it.

    Parameters
    ----------
    q : ndarray, shape (M, 2)
        Pixel centres ``(u, v)`` [px].
    w : ndarray, shape (M,)
        Pixel weights.
    init : ndarray, shape (2 + N,)
        Start ``(u_1, v_1, phi_1..phi_N)`` [px, rad] (image angles).
    lengths_px : ndarray, shape (N,)
        Link lengths [px].
    outlier_px : float
        Pixels farther than this from the centre line are ignored after two
        iterations [px].
    max_iter : int
        Iteration cap.
    tol_px : float, default 1e-3
        Stop when no joint moves more than this [px].

    Returns
    -------
    params : ndarray, shape (2 + N,)
    cost : float
        Weighted mean squared distance [px^2].
    dist : ndarray, shape (M,)
        Final distance of every pixel to the centre line [px].
    """
    n = lengths_px.shape[0]
    p = init.astype(float).copy()
    m = q.shape[0]
    idx = np.arange(m)
    jn = np.arange(n)
    ltot = float(lengths_px.sum())
    for it in range(max_iter):
        joints = _chain_px(p, lengths_px)
        k, s, r2 = _project(q, joints, lengths_px)
        if it >= 2:
            dist = np.sqrt(r2[:, 0] ** 2 + r2[:, 1] ** 2)
            ww = np.where(dist > outlier_px, 0.0, w)
        else:
            ww = w
        phi = p[2:]
        nx, ny = -np.sin(phi), np.cos(phi)  # link normals (N,)
        f = (jn[None, :] < k[:, None]).astype(float)
        f[idx, k] = s
        f *= lengths_px
        jx = np.empty((m, 2 + n))
        jy = np.empty((m, 2 + n))
        jx[:, 0], jx[:, 1] = 1.0, 0.0
        jy[:, 0], jy[:, 1] = 0.0, 1.0
        jx[:, 2:] = f * nx
        jy[:, 2:] = f * ny
        interior = (s > 1e-9) & (s < 1.0 - 1e-9)
        nkx, nky = nx[k], ny[k]
        # row 0: interior -> -(n_k . J), end -> -J_x ; row 1: interior -> 0, end -> -J_y
        ci = interior[:, None]
        a0 = np.where(ci, -(nkx[:, None] * jx + nky[:, None] * jy), -jx)
        b0 = np.where(interior, nkx * r2[:, 0] + nky * r2[:, 1], r2[:, 0])
        end = ~interior
        a1 = -jy[end]
        b1 = r2[end, 1]
        w1 = ww[end]
        h = a0.T @ (ww[:, None] * a0) + a1.T @ (w1[:, None] * a1)
        g = a0.T @ (ww * b0) + a1.T @ (w1 * b1)
        h[np.diag_indices(2 + n)] *= 1.0 + 1e-6
        h[np.diag_indices(2 + n)] += 1e-9
        try:
            step = -np.linalg.solve(h, g)
        except np.linalg.LinAlgError:
            break
        # guard against wild steps from a poor start
        step[:2] = np.clip(step[:2], -5.0, 5.0)
        step[2:] = np.clip(step[2:], -0.3, 0.3)
        p += step
        if max(abs(step[0]), abs(step[1])) + ltot * float(np.max(np.abs(step[2:]))) < tol_px:
            break
    joints = _chain_px(p, lengths_px)
    k, s, r2 = _project(q, joints, lengths_px)
    dist = np.sqrt(r2[:, 0] ** 2 + r2[:, 1] ** 2)
    cost = float(np.sum(w * dist**2) / max(np.sum(w), 1e-12))
    return p, cost, dist


def _pca_line(
    q: NDArray[np.float64], w: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weighted centroid (2,) and principal direction (2,) of points."""
    ws = max(float(w.sum()), 1e-12)
    c = (w[:, None] * q).sum(axis=0) / ws
    dq = q - c
    cov = np.einsum("m,mi,mj->ij", w, dq, dq) / ws
    evals, evecs = np.linalg.eigh(cov)
    return c, evecs[:, -1]


def _init_from_blob(
    q: NDArray[np.float64], w: NDArray[np.float64], lengths_px: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Straight-ish chain initial guess: split the blob along its principal axis."""
    c, e1 = _pca_line(q, w)
    t = (q - c) @ e1
    tmin, tmax = float(t.min()), float(t.max())
    n = lengths_px.shape[0]
    edges = tmin + (tmax - tmin) * np.concatenate([[0.0], np.cumsum(lengths_px) / lengths_px.sum()])
    phis = np.empty(n)
    for i in range(n):
        sel = (t >= edges[i]) & (t <= edges[i + 1])
        d = e1
        if np.count_nonzero(sel) >= 3:
            _, d = _pca_line(q[sel], w[sel])
            if d @ e1 < 0:
                d = -d
        phis[i] = math.atan2(d[1], d[0])
    steps = np.stack([np.cos(phis), np.sin(phis)], axis=1) * lengths_px[:, None]
    rel_joints = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    mids = 0.5 * (rel_joints[:-1] + rel_joints[1:])
    start = c - (lengths_px[:, None] * mids).sum(axis=0) / lengths_px.sum()
    return np.concatenate([start, phis])


def _hist_stats(
    dark: NDArray[np.generic], light: NDArray[np.generic]
) -> tuple[float, float, float]:
    """Robust level, noise and Otsu level of the signed difference ``background - gray``.

    ``cv2.subtract`` saturates at 0, so the darkness image alone holds every pixel
    lighter than the background estimate in its bin 0; a median absolute deviation
    taken on it sees a half-clipped distribution and underestimates the noise (by
    about 5x at 10 grey levels of noise).  Here the signed histogram is rebuilt from
    the darkness and the lightness histograms.

    Parameters
    ----------
    dark : ndarray of int or float, shape (256,)
        Histogram of ``max(background - gray, 0)`` [counts per grey level].
    light : ndarray of int or float, shape (256,)
        Histogram of ``max(gray - background, 0)`` over the same pixels.

    Returns
    -------
    median : float
        Median of the signed difference [grey levels].
    sigma : float
        Noise standard deviation, ``1.4826 x`` the median absolute deviation
        [grey levels].
    otsu : float
        Otsu level of the darkness histogram [grey levels]; pixels with a larger
        darkness are foreground.
    """
    centre = float(dark[0]) - float(light[1:].sum())  # pixels exactly at the background
    signed = np.concatenate([light[:0:-1], [max(centre, 0.0)], dark[1:]]).astype(float)
    levels = np.arange(-255, 256, dtype=float)
    total = signed.sum()
    cdf = np.cumsum(signed)
    med = float(levels[min(int(np.searchsorted(cdf, 0.5 * total)), levels.size - 1)])
    dev = np.abs(levels - med)
    order = np.argsort(dev, kind="stable")
    k = min(int(np.searchsorted(np.cumsum(signed[order]), 0.5 * total)), levels.size - 1)
    sigma = 1.4826 * float(dev[order][k])
    # Otsu: maximise the between-class variance; pixels > t are foreground
    h = dark.astype(float)
    tot = h.sum()
    w0 = np.cumsum(h) / tot
    mu = np.cumsum(h * np.arange(256, dtype=float)) / tot
    with np.errstate(divide="ignore", invalid="ignore"):
        sb = (mu[-1] * w0 - mu) ** 2 / (w0 * (1.0 - w0))
    sb[~np.isfinite(sb)] = -1.0
    return med, sigma, float(np.argmax(sb))


def _hist256(a: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Histogram of a uint8 array, shape (256,) [counts per grey level]."""
    a = np.ascontiguousarray(a)
    return cv2.calcHist([a], [0], None, [256], [0, 256]).ravel().astype(float)


def _shape_stats(contour: NDArray) -> tuple[NDArray[np.float64], float]:
    """Centroid (2,) [px] and elongation sqrt(lambda_max / lambda_min) of a contour."""
    pts = contour.reshape(-1, 2).astype(float)
    mom = cv2.moments(contour)
    if mom["m00"] > 1.0:
        c = np.array([mom["m10"], mom["m01"]]) / mom["m00"]
        cov = np.array([[mom["mu20"], mom["mu11"]], [mom["mu11"], mom["mu02"]]]) / mom["m00"]
    else:  # degenerate (line-like) contour: use its points
        c = pts.mean(axis=0)
        cov = np.cov(pts.T) if pts.shape[0] > 2 else np.eye(2)
    ev = np.linalg.eigvalsh(cov)
    return c, float(math.sqrt(max(ev[1], 1e-6) / max(ev[0], 1e-6)))


def _to_gray(frame: NDArray) -> NDArray[np.uint8]:
    frame = np.asarray(frame)
    if frame.ndim == 3 and frame.shape[2] == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    elif frame.ndim == 3 and frame.shape[2] == 4:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGRA2GRAY)
    elif frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if frame.ndim != 2:
        raise ValueError(f"frame must be (H, W), (H, W, 3) or (H, W, 4), got {frame.shape}")
    if frame.dtype != np.uint8:
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    return frame


def _background(gray: NDArray[np.uint8], width_px: float) -> NDArray[np.uint8]:
    """Smooth background estimate that erases dark objects thinner than ~2 x 8 px."""
    h, w = gray.shape
    sw, sh = max(1, -(-w // _BG_FACTOR)), max(1, -(-h // _BG_FACTOR))
    small = cv2.resize(gray, (sw, sh), interpolation=cv2.INTER_AREA)
    k = 2 * max(1, math.ceil(width_px / _BG_FACTOR)) + 1
    small = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
    small = cv2.blur(small, (3, 3))
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


@dataclass(frozen=True, eq=False)
class _Blob:
    """Pixels of one connected dark region and its half-contrast area.

    The area used for the plausibility check is the number of the region's pixels
    at least half as dark as its 90th-percentile darkness (the area inside the
    half-maximum iso-line).  For a swimmer of width ``w`` behind a Gaussian blur
    of ``sigma_eff`` (optics plus the tracker's own smoothing) the half-maximum
    width exceeds ``w`` by 3 % at ``sigma_eff = w / 4``, 7 % at ``0.3 w`` and 35 %
    at ``0.48 w`` (2.9 px for 6 px), whereas the area above the Otsu level, about
    a third of the peak, grows by ``~ perimeter x sigma_eff`` (measured on
    rendered 6 px links, blur 0 -> 2.5 px: Otsu area 1.2 -> 1.6 x expected,
    half-contrast area 1.05 -> 1.4 x).  Faint noise pixels attached to the region
    do not count either.

    Attributes
    ----------
    rect : tuple of int
        Bounding box ``(x, y, w, h)`` [px] in the region of interest.
    xs, ys : ndarray of int, shape (M,)
        Mask pixels inside the contour, relative to ``rect``'s corner [px].
    contrast : float
        90th percentile of their darkness (at least 1) [grey levels].
    half_area : float
        Number of them at least ``contrast / 2`` dark [px^2].
    """

    rect: tuple[int, int, int, int]
    xs: NDArray[np.intp]
    ys: NDArray[np.intp]
    contrast: float
    half_area: float

    @classmethod
    def of(cls, contour: NDArray, mask: NDArray[np.uint8], d: NDArray[np.uint8]) -> _Blob:
        """Collect the mask pixels inside ``contour`` and their darkness in ``d``."""
        x, y, bw, bh = cv2.boundingRect(contour)
        sl = (slice(y, y + bh), slice(x, x + bw))
        local = np.zeros((bh, bw), np.uint8)
        cv2.drawContours(local, [contour], 0, 1, thickness=-1, offset=(-x, -y))
        ys, xs = np.nonzero(local & mask[sl])
        dvals = d[sl][ys, xs].astype(float)
        contrast = max(float(np.percentile(dvals, 90)), 1.0) if dvals.size else 1.0
        half = float(np.count_nonzero(dvals >= 0.5 * contrast))
        return cls((x, y, bw, bh), xs, ys, contrast, half)


# ----------------------------------------------------------------------------------------------
# tracker
# ----------------------------------------------------------------------------------------------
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
        the expected area ``sum(L) w + pi w^2 / 4``.  Measured ratio on rendered
        6 px wide links: 1.05-1.1 sharp, 1.1 at 1 px blur, 1.25 at 2 px, 1.4 at
        2.5 px.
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
        Static background image (see :func:`static_background`), used instead of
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
            self.background = cv2.bitwise_not(self.background)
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
            self._background_s = cv2.GaussianBlur(self.background, (k, k), self.smooth_px)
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
            gray = cv2.bitwise_not(gray)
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
        """Denoised and raw darkness images and binary mask of a region.

        Parameters
        ----------
        g : ndarray of uint8, shape (h, w)
            Gray region (dark swimmer on light background).
        roi : tuple of int
            ``(u0, v0, u1, v1)`` [px] of the region in the frame.

        Returns
        -------
        d : ndarray of uint8, shape (h, w)
            Darkness ``background - smoothed gray``, saturated at 0 [grey levels]:
            detection, threshold and areas.
        d_raw : ndarray of uint8, shape (h, w)
            Darkness ``background - gray`` of the unsmoothed region [grey levels]:
            the fit weights (the smoothing would add its blur to the fitted geometry).
        mask : ndarray of uint8, shape (h, w)
            1 on the foreground.
        reason : str
            Why nothing can be found ('' otherwise).
        """
        g_raw = g
        if self.smooth_px > 0:
            k = 2 * math.ceil(2.0 * self.smooth_px) + 1  # kernel truncated at 2 sigma
            g = cv2.GaussianBlur(g, (k, k), self.smooth_px)
        if self._background_s is not None:
            u0, v0, u1, v1 = roi
            bg = self._background_s[v0:v1, u0:u1]
        else:
            bg = _background(g, self.width_px)
        d = cv2.subtract(bg, g)
        d_raw = cv2.subtract(bg, g_raw) if g_raw is not g else d
        step = 1 if d.size <= 65536 else 2  # subsample big regions for the statistics
        sub = (slice(None, None, step), slice(None, None, step))
        hist_d = _hist256(d[sub])
        hist_l = _hist256(cv2.subtract(g[sub], bg[sub]))
        med, sigma, otsu = _hist_stats(hist_d, hist_l)
        dmax = float(d.max())
        if dmax - med < self.min_contrast:
            why = f"no blob: darkest pixel {dmax - med:.1f} < min_contrast {self.min_contrast}"
            return d, d_raw, np.zeros_like(d), why
        floor = med + max(self.noise_floor_sigmas * sigma, 0.5 * self.min_contrast)
        if self.threshold == "adaptive":
            block = 2 * int(2.0 * self.width_px + 8) + 1
            mask = cv2.adaptiveThreshold(
                g, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, block, floor - med
            )
        else:
            t = otsu if self.threshold == "otsu" else float(self.threshold)  # type: ignore[arg-type]
            _, mask = cv2.threshold(d, max(t, floor), 1, cv2.THRESH_BINARY)
        return d, d_raw, mask, ""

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
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        a_exp = self.expected_area_px
        # pixel count of a region whose boundary pixels are the contour (Pick's theorem)
        areas = np.array([cv2.contourArea(c) + 0.5 * len(c) + 1.0 for c in contours])
        a_max = float(areas.max()) if areas.size else 0.0
        if a_max < 0.1 * a_exp:
            return fail(f"no blob: largest dark region {a_max:.0f} px^2 < 10 % of expected", a_max)
        h_full, w_full = gray.shape

        def cut_by_frame(rect: tuple[int, int, int, int]) -> bool:
            x, y, bw, bh = rect
            return u0 + x <= 0 or v0 + y <= 0 or u0 + x + bw >= w_full or v0 + y + bh >= h_full

        lo, hi = self.area_range
        # plausibility by the half-contrast area (see _Blob), evaluated for every blob
        # large enough to be the swimmer and not so large that it cannot be
        evaluated = np.flatnonzero((areas >= lo * a_exp) & (areas <= _MAX_MASK_AREA * a_exp))
        blobs = {int(i): _Blob.of(contours[i], mask, d) for i in evaluated}
        half = np.array([b.half_area for b in blobs.values()])
        cand = np.array([i for i, b in blobs.items() if lo * a_exp <= b.half_area <= hi * a_exp])
        if cand.size == 0:
            big = np.flatnonzero(areas >= 0.1 * a_exp)
            if any(cut_by_frame(cv2.boundingRect(contours[i])) for i in big):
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


# ----------------------------------------------------------------------------------------------
# helpers: batch tracking, annotation, benchmark
# ----------------------------------------------------------------------------------------------
def static_background(
    frames: Iterable[NDArray] | NDArray, max_frames: int = 25
) -> NDArray[np.uint8]:
    """Static background image: the per-pixel median of up to ``max_frames`` frames.

    The frames are taken evenly from the sequence; the swimmer must move by more
    than its own width over them so that it vanishes from the median.

    Parameters
    ----------
    frames : iterable of ndarray, each (H, W) or (H, W, 3) uint8
    max_frames : int, default 25

    Returns
    -------
    ndarray of uint8, shape (H, W)
    """
    seq = list(frames)
    if not seq:
        raise ValueError("frames is empty: cannot estimate a background")
    idx = np.unique(np.linspace(0, len(seq) - 1, min(max_frames, len(seq))).round().astype(int))
    stack = np.stack([_to_gray(seq[i]) for i in idx])
    return np.median(stack, axis=0).round().astype(np.uint8)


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


def annotate(
    frame: NDArray,
    pose: Pose,
    color: tuple[int, int, int] = (0, 0, 255),
    thickness: int = 1,
) -> NDArray[np.uint8]:
    """Draw a tracking estimate on a copy of a frame.

    Parameters
    ----------
    frame : ndarray of uint8, shape (H, W) or (H, W, 3)
    pose : Pose
    color : tuple of int, default red
        BGR colour of the centre line.
    thickness : int, default 1
        Line thickness [px].

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        BGR image with the centre line, joints (yellow), head (green) and the
        confidence (or the loss reason) written in the corner.
    """
    frame = np.asarray(frame)
    if frame.ndim == 2:
        img = cv2.cvtColor(frame.astype(np.uint8), cv2.COLOR_GRAY2BGR)
    else:
        img = np.ascontiguousarray(frame[:, :, :3], dtype=np.uint8).copy()
    one = 16
    if pose.lost:
        text = f"LOST: {pose.reason}"[:80]
        cv2.putText(img, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 255), 1, cv2.LINE_AA)
        return img
    pts = np.round(pose.joints_px * one).astype(np.int32)
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, color, thickness, cv2.LINE_AA, 4)
    for p in pts[1:]:
        cv2.circle(img, (int(p[0]), int(p[1])), 2 * one, (0, 255, 255), 1, cv2.LINE_AA, 4)
    cv2.circle(img, (int(pts[0, 0]), int(pts[0, 1])), 3 * one, (0, 200, 0), -1, cv2.LINE_AA, 4)
    text = f"conf {pose.confidence:.2f}"
    if pose.timestamp is not None:
        text += f"  t={pose.timestamp:.3f}s"
    cv2.putText(img, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 160, 0), 1, cv2.LINE_AA)
    return img


def write_annotated_video(
    path: str | PathLike[str], frames: Iterable[NDArray], poses: Sequence[Pose], fps: float
) -> None:
    """Write ``annotate(frame, pose)`` for every frame as an MJPG AVI.

    Parameters
    ----------
    path : str or path-like
    frames : iterable of ndarray, each (H, W) or (H, W, 3) uint8
    poses : sequence of Pose, one per frame
    fps : float
        Frame rate [1/s].
    """
    write_video(path, [annotate(f, p) for f, p in zip(frames, poses, strict=True)], fps)


def demo_trajectory(
    n_frames: int = 120, fps: float = 30.0, n_links: int = 2
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """A translating, undulating test trajectory.

    For N = 2: ``theta_1 = 0.35 sin(w t - 1.817) + psi(t)``,
    ``theta_2 = 0.53 sin(w t - 0.7186) + psi(t)`` with ``w = 2 pi`` rad/s and a slow
    heading drift ``psi = 0.25 t``; the head moves from (-9, -3) mm at 4 mm/s
    along x and 1.5 mm/s along y.  Links are 4 mm long, 0.6 mm thick.

    Returns
    -------
    poses : ndarray, shape (n_frames, 2 + N) [m, rad]
    lengths : ndarray, shape (N,) [m]
    width : float [m]
    """
    t = np.arange(n_frames) / fps
    w = 2 * np.pi
    amps = np.array([0.35, 0.53, 0.45, 0.4, 0.35, 0.3])
    phases = np.array([-1.817, -0.7186, 0.4, 1.5, 2.6, 3.7])
    if not 1 <= n_links <= amps.size:
        raise ValueError(f"n_links = {n_links} must be in [1, {amps.size}]")
    psi = 0.25 * t
    th = amps[:n_links] * np.sin(w * t[:, None] + phases[:n_links]) + psi[:, None]
    x = -9e-3 + 4e-3 * t
    y = -3e-3 + 1.5e-3 * t
    lengths = np.full(n_links, 4e-3)
    return np.column_stack([x, y, th]), lengths, 0.6e-3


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
    from magswim.lab.render import render_frames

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
