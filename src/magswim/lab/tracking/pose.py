"""The tracker's coordinates and result: pixel <-> world mapping and one frame's pose.

* :class:`PixelCalibration` - scale [px/m], origin [px] and y flip of a top-view camera:
  world ``(x, y)`` [m], shape (..., 2) <-> image ``(u, v)`` [px], shape (..., 2), the
  convention of :mod:`magswim.lab.render`.
* :class:`Pose` - the estimate for one frame: head ``(x, y)`` [m], link angles
  ``theta_1..theta_N`` [rad], joints in world [m] and image [px] coordinates, confidence in
  [0, 1], or ``lost=True`` with a reason (coordinates NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magswim.lab.render import world_to_pixel

__all__ = ["PixelCalibration", "Pose"]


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
