"""Top-view tracking of planar N-link swimmers in camera frames.

Pipeline per frame (:meth:`Tracker.update`), module by module:

1. (:mod:`.segmentation`) Grayscale; denoise with a Gaussian of ``smooth_px`` (a quarter of
   the link width by default: sensor noise drops ~5x, a 6 px wide link barely widens);
   flat-field by a background estimate (area-downsample by 8, grey dilation that erases thin
   dark objects, bilinear upsample), giving a "darkness" image ``d = background - gray`` that
   is insensitive to smooth, uneven lighting.  A static background image
   (:func:`static_background`) may be given instead.
2. (:mod:`.segmentation`) Threshold ``d`` (Otsu by default, or adaptive mean, or a fixed
   level), never below a noise floor (median + ``noise_floor_sigmas`` x the noise of ``d``).
   The noise is the MAD of the *signed* difference; ``d`` itself is saturated at 0, which
   hides half of the noise distribution.
3. (:mod:`.segmentation`, :mod:`.tracker`) Blobs = external contours of the mask.
   Candidates have a half-contrast area (pixels at least half as dark as the blob's 90th
   percentile: the area inside the half-maximum line, nearly blur-invariant, see
   :class:`.segmentation._Blob`) within ``area_range`` of the expected area; the pick
   minimises the area and elongation mismatch plus the distance to the predicted (or last
   known) position in body lengths.
4. (:mod:`.chain`) A chain model with the known link lengths is fitted to the blob's pixels
   by Gauss-Newton: the cost is the darkness-weighted (darkness of the unsmoothed frame)
   squared distance of every pixel to the chain's centre polyline (the swimmer is the set of
   points within ``width / 2`` of that polyline).  This is a per-link line fit with shared
   joints and works for any N; pixels are re-assigned to the nearest link at every iteration
   and pixels farther than ``width / 2 + 2 px`` are ignored.
5. (:mod:`.tracker`) Head/tail: the fit starts from the previous pose (constant-velocity
   prediction; temporal continuity).  On (re)acquisition the blob is split along its
   principal axis for a start, and of the two directions the one closest to the last good
   pose, or else to the user's hint, is kept.
6. (:mod:`.tracker`) Confidence = (fraction of the model centre line on the blob) x
   (fraction of the blob weight explained by the model) x (area agreement).  The tracker
   reports ``lost=True`` with a ``reason`` instead of guessing when there is no blob, when
   the blob area is far off, when the blob touches the frame border (swimmer leaving the
   view), when the fit is folded beyond ``max_joint_angle`` or when the confidence is below
   ``min_confidence``.

When the previous frame was tracked, only a region of interest around the predicted pose is
processed (``benchmarks/bench_tracking.py`` measures it against full-frame acquisition).  On
the renderer's frames (6 px wide links, 10 px/mm) the head stays within 0.03 mm up to noise
sigma 15 grey levels and blur 2.5 px (tests/lab/test_tracking.py).

Modules
-------
* :mod:`.pose` - :class:`PixelCalibration` (pixel <-> world mapping) and :class:`Pose` (one
  frame's result).
* :mod:`.segmentation` - frame -> darkness image, binary mask and blobs;
  :func:`static_background`.
* :mod:`.chain` - the N-link chain model in pixel coordinates and its Gauss-Newton fit to a
  blob's pixels.
* :mod:`.tracker` - :class:`Tracker` (state over frames, blob choice, head/tail, confidence),
  :func:`track_frames` and :func:`track_camera`.
* :mod:`.overlay` - :func:`annotate` and :func:`write_annotated_video`.
* :mod:`.scene` - :func:`demo_trajectory`, the synthetic test scene.
"""

from __future__ import annotations

from magswim.lab.tracking.overlay import annotate, write_annotated_video
from magswim.lab.tracking.pose import PixelCalibration, Pose
from magswim.lab.tracking.scene import demo_trajectory
from magswim.lab.tracking.segmentation import static_background
from magswim.lab.tracking.tracker import Tracker, track_camera, track_frames

__all__ = [
    "PixelCalibration",
    "Pose",
    "Tracker",
    "annotate",
    "demo_trajectory",
    "static_background",
    "track_camera",
    "track_frames",
    "write_annotated_video",
]
