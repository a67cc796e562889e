"""Segmentation: camera frame -> darkness image, binary mask and candidate blobs (OpenCV).

The swimmer is dark on a light background (a bright one is inverted first by the tracker).
Images are uint8 arrays, shape (H, W) or (H, W, 3) BGR; pixel coordinates ``(u, v)`` [px]
are column and row; darkness and thresholds are in grey levels.

* :func:`_to_gray` - frame -> gray (H, W) uint8.
* :func:`_background` - per-frame background estimate that erases thin dark objects;
  :func:`static_background` - the per-pixel median of a frame sequence instead.
* :func:`_segment` - region -> darkness ``background - gray`` (denoised and raw) and a
  foreground mask (Otsu, adaptive or fixed threshold above a noise floor), with the robust
  background level and noise from :func:`_hist_stats`.
* :func:`_regions` - mask -> external contours and their pixel areas [px^2].
* :class:`_Blob` - one region's pixels and its half-contrast area [px^2];
  :func:`_shape_stats` - a contour's centroid [px] and elongation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, cast

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["static_background"]

_BG_FACTOR = 8  # background-estimate downsampling factor [px]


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
    return cast(NDArray[np.uint8], frame)  # 8-bit after the conversions above


def _background(gray: NDArray[np.uint8], width_px: float) -> NDArray[np.uint8]:
    """Smooth background estimate that erases dark objects thinner than ~2 x 8 px."""
    h, w = gray.shape
    sw, sh = max(1, -(-w // _BG_FACTOR)), max(1, -(-h // _BG_FACTOR))
    small = cv2.resize(gray, (sw, sh), interpolation=cv2.INTER_AREA)
    k = 2 * max(1, math.ceil(width_px / _BG_FACTOR)) + 1
    small = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
    small = cv2.blur(small, (3, 3))
    return cast(NDArray[np.uint8], cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR))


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


def _hist256(a: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Histogram of a uint8 array, shape (256,) [counts per grey level]."""
    a = np.ascontiguousarray(a)
    return cv2.calcHist([a], [0], None, [256], [0, 256]).ravel().astype(float)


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


def _segment(
    g: NDArray[np.uint8],
    static_bg: NDArray[np.uint8] | None,
    *,
    width_px: float,
    smooth_px: float,
    threshold: Literal["otsu", "adaptive"] | float,
    min_contrast: float,
    noise_floor_sigmas: float,
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8], str]:
    """Denoised and raw darkness images and binary mask of a region.

    Parameters
    ----------
    g : ndarray of uint8, shape (h, w)
        Gray region (dark swimmer on light background).
    static_bg : ndarray of uint8, shape (h, w), or None
        The same region of the (smoothed) static background; None estimates the background
        from ``g`` (:func:`_background`).
    width_px : float
        Link thickness [px].
    smooth_px : float
        Standard deviation of the denoising Gaussian [px]; 0 disables it.
    threshold : {'otsu', 'adaptive'} or float
        Otsu's level of the darkness, adaptive mean thresholding of the gray region, or a
        fixed darkness level [grey levels].
    min_contrast : float
        Minimum darkness of the swimmer above the background level [grey levels].
    noise_floor_sigmas : float
        The threshold never goes below the background level plus this many noise standard
        deviations.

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
    if smooth_px > 0:
        k = 2 * math.ceil(2.0 * smooth_px) + 1  # kernel truncated at 2 sigma
        g = cast(NDArray[np.uint8], cv2.GaussianBlur(g, (k, k), smooth_px))
    if static_bg is not None:
        bg = static_bg
    else:
        bg = _background(g, width_px)
    # OpenCV keeps the inputs' 8-bit depth (saturating); its stubs return a generic image
    d = cast(NDArray[np.uint8], cv2.subtract(bg, g))
    d_raw = cast(NDArray[np.uint8], cv2.subtract(bg, g_raw)) if g_raw is not g else d
    step = 1 if d.size <= 65536 else 2  # subsample big regions for the statistics
    sub = (slice(None, None, step), slice(None, None, step))
    hist_d = _hist256(d[sub])
    hist_l = _hist256(cast(NDArray[np.uint8], cv2.subtract(g[sub], bg[sub])))
    med, sigma, otsu = _hist_stats(hist_d, hist_l)
    dmax = float(d.max())
    if dmax - med < min_contrast:
        why = f"no blob: darkest pixel {dmax - med:.1f} < min_contrast {min_contrast}"
        return d, d_raw, np.zeros_like(d), why
    floor = med + max(noise_floor_sigmas * sigma, 0.5 * min_contrast)
    mask: NDArray[np.uint8]
    if threshold == "adaptive":
        block = 2 * int(2.0 * width_px + 8) + 1
        mask = cast(NDArray[np.uint8], cv2.adaptiveThreshold(
            g, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, block, floor - med
        ))
    else:
        t = otsu if threshold == "otsu" else float(threshold)
        _, thr = cv2.threshold(d, max(t, floor), 1, cv2.THRESH_BINARY)
        mask = cast(NDArray[np.uint8], thr)
    return d, d_raw, mask, ""


def _regions(mask: NDArray[np.uint8]) -> tuple[Sequence[NDArray], NDArray[np.float64]]:
    """External contours of a binary mask and the pixel count of each region.

    Parameters
    ----------
    mask : ndarray of uint8, shape (h, w)
        1 on the foreground.

    Returns
    -------
    contours : sequence of ndarray, each (K, 1, 2) int
        OpenCV contours ``(u, v)`` [px] (every boundary pixel).
    areas : ndarray, shape (len(contours),)
        Pixel count of the region each contour bounds [px^2].
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    # pixel count of a region whose boundary pixels are the contour (Pick's theorem)
    areas = np.array([cv2.contourArea(c) + 0.5 * len(c) + 1.0 for c in contours])
    return contours, areas


@dataclass(frozen=True, eq=False)
class _Blob:
    """Pixels of one connected dark region and its half-contrast area.

    The area used for the plausibility check is the number of the region's pixels
    at least half as dark as its 90th-percentile darkness (the area inside the
    half-maximum iso-line).  For a swimmer of width ``w`` behind a Gaussian blur
    of ``sigma_eff`` (optics plus the tracker's own smoothing) the half-maximum
    width exceeds ``w`` by 3 % at ``sigma_eff = w / 4``, 7 % at ``0.3 w`` and 35 %
    at ``0.48 w`` (2.9 px for 6 px), whereas the area above the Otsu level, about
    a third of the peak, grows by ``~ perimeter x sigma_eff``.  Faint noise pixels
    attached to the region do not count either.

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
