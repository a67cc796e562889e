"""Planar reference paths for planning and tracking: validation, segments, distances.

A :class:`ReferencePath` is an ordered list of straight and circular segments (SI, metres and
radians) plus a dense polyline of the same curve used for error metrics and for the
line-of-sight controller. Paths come from polylines (:meth:`ReferencePath.polyline`), from
waypoints with rounded corners (:meth:`ReferencePath.waypoints`), from a single arc
(:meth:`ReferencePath.arc`) or from a parametric curve (:meth:`ReferencePath.curve`).

Every constructor validates its input and raises ``ValueError`` naming the parameter, the
offending value and the allowed range (empty, NaN, repeated consecutive points, doubling back).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Segment",
    "ReferencePath",
    "validate_points",
    "wrap_angle",
    "rot",
    "polyline_distance",
    "segment_distance",
]

#: consecutive points closer than this [m] are "repeated" (the path would overlap itself)
MIN_SPACING = 1e-9
#: a turn closer than this [rad] to pi doubles the path back on itself
MAX_TURN = math.pi - 1e-3


def wrap_angle(a):
    """Wrap angles [rad] into ``(-pi, pi]`` (float or array)."""
    w = np.mod(np.asarray(a, dtype=float) + math.pi, 2 * math.pi) - math.pi
    w = np.where(w == -math.pi, math.pi, w)
    return float(w) if np.ndim(w) == 0 else w


def rot(a: float) -> np.ndarray:
    """2-D rotation matrix ``R_a``, shape ``(2, 2)``."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def validate_points(name: str, points, *, min_points: int = 2) -> np.ndarray:
    """Check a waypoint list and return it as a float array of shape ``(K, 2)`` [m].

    Raises
    ------
    ValueError
        If the list is empty or too short, not ``(K, 2)``, contains NaN/inf, repeats a point
        consecutively (a zero-length leg: the path overlaps itself) or doubles back (a turn of
        pi between consecutive legs).
    """
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric (K, 2) points in metres, got {points!r}") from exc
    if p.size == 0:
        raise ValueError(f"{name} is empty; it needs at least {min_points} points (K >= "
                         f"{min_points}) of shape (K, 2) in metres")
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (K, 2) (x, y in metres), got shape {p.shape}")
    if p.shape[0] < min_points:
        raise ValueError(f"{name} has {p.shape[0]} point(s); the allowed range is K >= "
                         f"{min_points}")
    bad = ~np.isfinite(p)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"{name}[{i}, {j}] = {float(p[i, j])!r} is not finite; coordinates "
                         "must be finite numbers (no NaN or inf) in metres")
    d = np.hypot(*np.diff(p, axis=0).T)
    if np.any(d <= MIN_SPACING):
        i = int(np.argmax(d <= MIN_SPACING))
        raise ValueError(
            f"{name}[{i}] and {name}[{i + 1}] repeat the point ({p[i, 0]:.6g}, {p[i, 1]:.6g}) m "
            f"(distance {d[i]:.3g} m): repeated consecutive points make the path "
            f"self-overlapping; consecutive points must be > {MIN_SPACING:g} m apart"
        )
    if p.shape[0] >= 3:
        ang = np.arctan2(*np.diff(p, axis=0)[:, ::-1].T)
        turn = np.abs(wrap_angle(np.diff(ang)))
        if np.any(turn > MAX_TURN):
            i = int(np.argmax(turn > MAX_TURN))
            raise ValueError(
                f"{name}[{i + 1}] = ({p[i + 1, 0]:.6g}, {p[i + 1, 1]:.6g}) m turns the path by "
                f"{math.degrees(turn[i]):.4g} deg: the path doubles back on itself "
                f"(self-overlapping); turns must be < {math.degrees(MAX_TURN):.4g} deg "
                "(insert an intermediate waypoint)"
            )
    return p


@dataclass(frozen=True)
class Segment:
    """One piece of a reference path: a straight line (``curvature == 0``) or a circular arc.

    Attributes
    ----------
    start, end : (2,) arrays [m]
    heading : float
        Tangent angle at the start [rad].
    length : float
        Arc length [m].
    curvature : float
        Signed curvature [1/m]; > 0 turns counter-clockwise, 0 is a straight line.
    """

    start: np.ndarray
    end: np.ndarray
    heading: float
    length: float
    curvature: float = 0.0

    @property
    def end_heading(self) -> float:
        """Tangent angle at the end [rad] (not wrapped)."""
        return self.heading + self.curvature * self.length

    @property
    def is_line(self) -> bool:
        return self.curvature == 0.0

    def sample(self, n: int) -> np.ndarray:
        """``n >= 2`` points along the segment, shape ``(n, 2)`` [m], ends included."""
        s = np.linspace(0.0, self.length, n)
        if self.is_line:
            e = np.array([math.cos(self.heading), math.sin(self.heading)])
            return self.start + s[:, None] * e
        k = self.curvature
        th = self.heading + k * s
        x = self.start[0] + (np.sin(th) - math.sin(self.heading)) / k
        y = self.start[1] - (np.cos(th) - math.cos(self.heading)) / k
        return np.column_stack([x, y])


def _line(p0: np.ndarray, p1: np.ndarray) -> Segment:
    d = p1 - p0
    return Segment(p0.copy(), p1.copy(), math.atan2(d[1], d[0]), float(np.hypot(*d)), 0.0)


def _arc_from(p0: np.ndarray, heading: float, radius: float, sweep: float) -> Segment:
    k = math.copysign(1.0 / radius, sweep)
    length = abs(sweep) * radius
    seg = Segment(p0.copy(), p0.copy(), heading, length, k)
    end = seg.sample(2)[-1]
    return Segment(p0.copy(), end, heading, length, k)


class ReferencePath:
    """A planar reference path made of straight and circular segments.

    Parameters
    ----------
    segments : list of Segment
        Consecutive segments (each starts where the previous ends).
    kind : str
        ``"polyline"``, ``"waypoints"``, ``"arc"``, ``"curve"`` or ``"point"`` (turn in place).
    corners : (K, 2) array, optional
        The defining vertices [m] (waypoints, or the segment ends).
    resolution : float
        Spacing [m] of the dense polyline used for metrics (default 20 um).
    """

    # set on a path sampled from a curve (:meth:`curve`) and on its transforms only
    samples: np.ndarray
    sample_min_radius: float

    def __init__(self, segments: Sequence[Segment], kind: str = "polyline",
                 corners: np.ndarray | None = None, resolution: float = 20e-6):
        if not segments and kind != "point":
            raise ValueError("segments must be a non-empty list of Segment")
        self.segments = list(segments)
        self.kind = kind
        if corners is None:
            corners = np.array([self.segments[0].start] + [s.end for s in self.segments])
        self.corners = np.asarray(corners, dtype=float)
        pts: list[np.ndarray] = []
        for s in self.segments:
            n = max(2, int(math.ceil(s.length / resolution)) + 1)
            q = s.sample(n)
            pts.append(q if not pts else q[1:])
        self.points = np.concatenate(pts) if pts else self.corners.copy()
        self.points.setflags(write=False)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def polyline(cls, points, name: str = "points") -> ReferencePath:
        """Straight legs between consecutive points (sharp corners, eq. 14 of the paper)."""
        p = validate_points(name, points)
        segs = [_line(p[i], p[i + 1]) for i in range(len(p) - 1)]
        return cls(segs, "polyline", p)

    @classmethod
    def waypoints(cls, points, corner_radius: float = 0.0, name: str = "waypoints"
                  ) -> ReferencePath:
        """Legs between waypoints with each interior corner rounded by a circular fillet of
        ``corner_radius`` [m] (0: sharp corners, the same as :meth:`polyline`).

        The fillet at a corner of turn angle ``a`` starts ``r tan(|a|/2)`` before the corner;
        that must fit in both adjacent legs (half of each at most), else ValueError.
        """
        p = validate_points(name, points)
        r = float(corner_radius)
        if not math.isfinite(r) or r < 0:
            raise ValueError(f"corner_radius = {corner_radius!r} m is outside the allowed range "
                             "[0, inf) m")
        if r == 0.0 or len(p) == 2:
            return cls([_line(p[i], p[i + 1]) for i in range(len(p) - 1)], "waypoints", p)
        d = np.diff(p, axis=0)
        lens = np.hypot(*d.T)
        ang = np.arctan2(d[:, 1], d[:, 0])
        turns = wrap_angle(np.diff(ang))  # (K-2,) turn at each interior corner
        cuts = r * np.tan(np.abs(turns) / 2)
        used = np.zeros(len(lens))
        used[:-1] += cuts
        used[1:] += cuts
        if np.any(used > lens * (1 + 1e-12)):
            j = int(np.argmax(used - lens))
            # largest radius that fits this leg: cuts scale linearly with r
            r_max = r * lens[j] / used[j]
            raise ValueError(
                f"corner_radius = {r:.6g} m is too large: the fillets need {used[j]:.6g} m of "
                f"leg {j} ({name}[{j}] -> {name}[{j + 1}], length {lens[j]:.6g} m); the "
                f"allowed range for this path is [0, {r_max:.6g}] m"
            )
        segs: list[Segment] = []
        cur = p[0].copy()
        for i in range(1, len(p) - 1):
            a = float(turns[i - 1])
            t_in = p[i] - cuts[i - 1] * d[i - 1] / lens[i - 1]
            if np.hypot(*(t_in - cur)) > 1e-12:
                segs.append(_line(cur, t_in))
            if abs(a) > 1e-12:
                arc = _arc_from(t_in, float(ang[i - 1]), r, a)
                segs.append(arc)
                cur = arc.end
            else:
                cur = t_in
        if np.hypot(*(p[-1] - cur)) > 1e-12:
            segs.append(_line(cur, p[-1]))
        return cls(segs, "waypoints", p)

    @classmethod
    def arc(cls, radius: float, sweep: float, start=(0.0, 0.0), heading: float = 0.0
            ) -> ReferencePath:
        """A circular arc of ``radius`` [m] sweeping ``sweep`` [rad] (> 0 counter-clockwise)
        from ``start`` [m] with initial tangent ``heading`` [rad]."""
        r = float(radius)
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"radius = {radius!r} m is outside the allowed range (0, inf) m")
        sw = float(sweep)
        if not (math.isfinite(sw) and 0 < abs(sw) <= 2 * math.pi):
            raise ValueError(f"sweep = {sweep!r} rad is outside the allowed range "
                             "0 < |sweep| <= 2 pi rad")
        p0 = np.asarray(start, dtype=float).reshape(2)
        seg = _arc_from(p0, float(heading), r, sw)
        return cls([seg], "arc", np.array([p0, seg.end]))

    @classmethod
    def curve(cls, func: Callable, s_range: tuple[float, float] = (0.0, 1.0),
              n_samples: int = 400, n_pieces: int | None = None, piece_length: float = 0.5e-3
              ) -> ReferencePath:
        """A parametric curve ``func(s) -> (x, y)`` [m] approximated by circular arcs.

        The curve is sampled at ``n_samples`` parameter values, its arc length and tangent angle
        are computed from the samples and it is split into ``n_pieces`` pieces of equal arc
        length (default: one per ``piece_length`` [m], at least 4); each piece becomes an arc
        with the piece's mean curvature, so the approximated path has a continuous tangent.

        ``func`` may be vectorised (called once with an array of ``s``) or scalar.
        """
        if not callable(func):
            raise ValueError(f"func must be a callable s -> (x, y), got {type(func).__name__}")
        s0, s1 = (float(v) for v in s_range)
        if not (math.isfinite(s0) and math.isfinite(s1) and s1 > s0):
            raise ValueError(f"s_range = {s_range!r} must be finite with s1 > s0")
        if int(n_samples) < 8:
            raise ValueError(f"n_samples = {n_samples!r} is outside the allowed range >= 8")
        s = np.linspace(s0, s1, int(n_samples))
        try:
            xy = np.asarray(func(s), dtype=float)
            if xy.shape == (2, s.size):
                xy = xy.T
            if xy.shape != (s.size, 2):
                raise ValueError
        except Exception:  # noqa: BLE001 - fall back to scalar calls
            xy = np.array([np.asarray(func(v), dtype=float).reshape(2) for v in s])
        pts = validate_points("curve samples", xy)
        d = np.diff(pts, axis=0)
        ds = np.hypot(*d.T)
        arc_len = np.concatenate([[0.0], np.cumsum(ds)])
        total = float(arc_len[-1])
        th_seg = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        # tangent at the samples (average of the adjacent chords, ends from the end chords)
        th = np.concatenate([[th_seg[0]], 0.5 * (th_seg[1:] + th_seg[:-1]), [th_seg[-1]]])
        npcs = int(n_pieces) if n_pieces else max(4, int(math.ceil(total / piece_length)))
        if npcs < 1:
            raise ValueError(f"n_pieces = {n_pieces!r} is outside the allowed range >= 1")
        sb = np.linspace(0.0, total, npcs + 1)
        thb = np.interp(sb, arc_len, th)
        segs = []
        cur = pts[0].copy()
        for i in range(npcs):
            L = sb[i + 1] - sb[i]
            dth = thb[i + 1] - thb[i]
            k = dth / L if abs(dth) > 1e-12 else 0.0
            seg = Segment(cur, cur, float(thb[i]), float(L), float(k))
            end = seg.sample(2)[-1]
            seg = Segment(cur.copy(), end, float(thb[i]), float(L), float(k))
            segs.append(seg)
            cur = end
        path = cls(segs, "curve", np.array([pts[0], pts[-1]]))
        path.samples = pts  # the curve itself (for metrics against the true curve)
        # radius of curvature of the samples themselves (turn between consecutive chords over
        # their mean length), so that a kink shorter than a piece is not averaged away
        if len(ds) >= 2:
            k_s = np.abs(np.diff(th_seg)) / (0.5 * (ds[1:] + ds[:-1]))
            path.sample_min_radius = float(1.0 / k_s.max()) if k_s.max() > 0 else math.inf
        return path

    @classmethod
    def point(cls, p=(0.0, 0.0)) -> ReferencePath:
        """A single point (the reference of a turn in place)."""
        c = np.asarray(p, dtype=float).reshape(1, 2)
        return cls([], "point", c)

    # ------------------------------------------------------------------ queries
    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(sum(s.length for s in self.segments))

    @property
    def start(self) -> np.ndarray:
        return self.corners[0]

    @property
    def end(self) -> np.ndarray:
        return self.corners[-1]

    @property
    def min_radius(self) -> float:
        """Smallest radius of curvature [m] of the arc segments (and, for a parametric curve,
        of its samples); inf for straight legs."""
        ks = [abs(s.curvature) for s in self.segments if s.curvature != 0.0]
        r = 1.0 / max(ks) if ks else math.inf
        return min(r, getattr(self, "sample_min_radius", math.inf))

    def distance(self, p) -> np.ndarray:
        """Distance [m] from points ``p`` ``(..., 2)`` to the path (the cross-track error).

        Exact for lines and arcs (minimum over the segments); for a parametric curve, the
        distance to the polyline through its samples (the curve itself, not its arc
        approximation).
        """
        ref = getattr(self, "samples", None)
        if ref is not None:
            return polyline_distance(ref, p)
        q = np.asarray(p, dtype=float)
        if not self.segments:
            return polyline_distance(self.corners[:1], q)
        shape = q.shape[:-1]
        q = q.reshape(-1, 2)
        d = np.full(len(q), np.inf)
        for s in self.segments:
            d = np.minimum(d, segment_distance(s, q))
        return d.reshape(shape)

    def transformed(self, angle: float, shift=(0.0, 0.0)) -> ReferencePath:
        """The path rotated by ``angle`` [rad] about the origin, then shifted by ``shift`` [m]."""
        R = rot(angle)
        sh = np.asarray(shift, dtype=float)
        segs = [Segment(R @ s.start + sh, R @ s.end + sh, s.heading + angle, s.length,
                        s.curvature) for s in self.segments]
        out = ReferencePath(segs, self.kind, self.corners @ R.T + sh) if segs else \
            ReferencePath.point(self.corners[0] @ R.T + sh)
        if hasattr(self, "samples"):
            out.samples = self.samples @ R.T + sh
        return out

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "corners_m": self.corners.tolist(),
            "length_m": self.length,
            "n_segments": len(self.segments),
            "min_radius_m": None if math.isinf(self.min_radius) else self.min_radius,
        }


def segment_distance(seg: Segment, q: np.ndarray) -> np.ndarray:
    """Exact distance [m] from points ``q`` ``(M, 2)`` to a line or arc segment."""
    if seg.is_line:
        return polyline_distance(np.array([seg.start, seg.end]), q)
    k = seg.curvature
    nrm = np.array([-math.sin(seg.heading), math.cos(seg.heading)])
    c = seg.start + nrm / k
    r = 1.0 / abs(k)
    rel = q - c
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    phi0 = math.atan2(seg.start[1] - c[1], seg.start[0] - c[0])
    sweep = k * seg.length
    u = np.mod(math.copysign(1.0, sweep) * (phi - phi0), 2 * math.pi)
    on = u <= abs(sweep)
    d_arc = np.abs(np.hypot(rel[:, 0], rel[:, 1]) - r)
    d_end = np.minimum(np.hypot(*(q - seg.start).T), np.hypot(*(q - seg.end).T))
    return np.where(on, d_arc, d_end)


def polyline_distance(poly, p, chunk: int = 2048) -> np.ndarray:
    """Distance [m] from points ``p`` ``(..., 2)`` to the polyline ``poly`` ``(S+1, 2)``.

    Exact point-to-segment distances, minimised over the segments (vectorised, in chunks).
    A single-point "polyline" gives the distance to that point.
    """
    P = np.asarray(poly, dtype=float)
    q = np.asarray(p, dtype=float)
    shape = q.shape[:-1]
    q = q.reshape(-1, 2)
    if len(P) == 1:
        return np.hypot(*(q - P[0]).T).reshape(shape)
    a = P[:-1]
    ab = P[1:] - a
    L2 = np.maximum((ab**2).sum(1), 1e-300)
    out = np.empty(len(q))
    for i in range(0, len(q), chunk):
        qq = q[i:i + chunk, None, :]
        t = np.clip(((qq - a) * ab).sum(-1) / L2, 0.0, 1.0)
        d = qq - (a + t[..., None] * ab)
        out[i:i + chunk] = np.sqrt((d**2).sum(-1).min(axis=1))
    return out.reshape(shape)
