"""Overlays: a tracking estimate drawn on its frame, and annotated videos (OpenCV).

* :func:`annotate` - frame (H, W) or (H, W, 3) uint8 + :class:`~.pose.Pose` -> BGR image
  (H, W, 3) uint8 with the fitted centre line, joints and head at the pose's
  ``joints_px`` [px], and the confidence (or the loss reason) and time [s] as text.
* :func:`write_annotated_video` - the annotated frames as an MJPG AVI at ``fps`` [1/s].
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from os import PathLike
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from magswim.lab.render import write_video
from magswim.lab.tracking.pose import Pose

__all__ = ["annotate", "write_annotated_video"]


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
    img: NDArray[np.uint8]
    if frame.ndim == 2:
        img = cast(NDArray[np.uint8], cv2.cvtColor(frame.astype(np.uint8), cv2.COLOR_GRAY2BGR))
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
