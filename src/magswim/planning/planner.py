"""Open-loop planning: from a path to a field schedule, a predicted trajectory and its errors.

Algorithm (:func:`schedule_path`)
---------------------------------
The swimmer's position is its centroid ``c``; on the limit cycle the *guide point*
``g = c - R_phi w(phase)`` moves on a straight line at the measured steady speed ``v``
(:mod:`magswim.planning.characterize`). Each straight leg from a base point ``b`` to the target
corner ``W`` is flown with a constant field angle ``phi``; after the switch at ``s`` the guide point
settles on the line

    g(t) = b + R_chi (delta_along + v (t - s), delta_cross),     chi = phi + heading_offset,

where ``delta(a, phase(s))`` is the measured transient of the turn ``a`` of the field at that
phase. The leg's direction and duration solve ``g(s + d) = W``:

    chi = beta - asin(delta_cross / l),     d = (l cos(beta - chi) - delta_along) / v,

with ``l, beta`` the length and angle of ``W - b`` (fixed-point iteration, since ``delta``
depends on ``a = chi - heading_offset - phi_previous``). The switching times are then
``t_{i+1} = t_i + d_i`` (paper eq. 14 generalised to any polygon). With ``transients="table"``
the offsets come from the characterisation table (the swimmer is assumed settled at each
switch, ``b`` is the previous corner); with ``"exact"`` every leg's offset is measured from the
predicted state at its switching instant (``b`` is the predicted centroid), which also handles
legs too short to settle. The first leg always starts from the given initial state (measured
exactly). Arcs use a field rotating at the calibrated rate for their radius, led by the measured
steady lag.

The plan's trajectory is then *predicted* by simulating the planner's model under the schedule;
the metrics (cross-track error to the reference, corner and arrival errors) are measured on it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..model.swimmer import Swimmer
from ..presets import PAPER, paper_swimmer
from ..simulate.api import simulate
from ..simulate.trajectory import Trajectory
from ._geometry import ReferencePath, rot, wrap_angle
from .characterize import Characterization, characterize
from .primitives import Schedule, piecewise_field, rectangle_points, turn_schedule

__all__ = [
    "Plan",
    "TrackingMetrics",
    "tracking_metrics",
    "schedule_path",
    "predict",
    "default_character",
    "plan_path",
    "plan_polyline",
    "plan_waypoints",
    "plan_curve",
    "plan_translation",
    "plan_rectangle",
    "plan_arc",
    "plan_turn",
]

_TRANSIENTS = ("table", "exact")


def default_character(swimmer: Swimmer | None = None, b0: float | None = None,
                      omega: float | None = None, **kwargs) -> Characterization:
    """The cached characterisation of ``swimmer`` (default: the paper's swimmer at 3 mT, 1 Hz)."""
    return characterize(swimmer if swimmer is not None else paper_swimmer(),
                        PAPER.b0 if b0 is None else b0, PAPER.omega if omega is None else omega,
                        **kwargs)


# ---------------------------------------------------------------------------------- metrics
@dataclass(frozen=True)
class TrackingMetrics:
    """Errors of a (predicted or simulated) centroid path against its reference, SI.

    Attributes
    ----------
    max_cross_track, rms_cross_track : float [m]
        Largest and time-RMS distance from the centroid to the reference path.
    arrival_error : float [m]
        Distance from the final centroid to the path's end point.
    total_time : float [s]
    corner_errors : tuple of float [m]
        Closest approach of the centroid to each interior corner.
    switch_errors : tuple of float [m]
        Distance from the centroid at each switching instant to its corner (plans only).
    extra : dict
        Primitive-specific numbers (heading error of a turn, radius of an arc, ...).
    """

    max_cross_track: float
    rms_cross_track: float
    arrival_error: float
    total_time: float
    corner_errors: tuple = ()
    switch_errors: tuple = ()
    extra: dict = field(default_factory=dict)

    @property
    def max_corner_error(self) -> float:
        """Largest of the switch errors (or corner errors) and the arrival error [m]."""
        errs = list(self.switch_errors or self.corner_errors) + [self.arrival_error]
        return float(max(errs))

    def to_dict(self) -> dict:
        return {
            "max_cross_track_m": float(self.max_cross_track),
            "rms_cross_track_m": float(self.rms_cross_track),
            "arrival_error_m": float(self.arrival_error),
            "total_time_s": float(self.total_time),
            "corner_errors_m": [float(v) for v in self.corner_errors],
            "switch_errors_m": [float(v) for v in self.switch_errors],
            "max_corner_error_m": self.max_corner_error,
            **{k: _plain(v) for k, v in self.extra.items()},
        }


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def tracking_metrics(reference: ReferencePath, t, centroid, *, switch_times=None,
                     switch_points=None, t_end: float | None = None) -> TrackingMetrics:
    """Cross-track, corner and arrival errors of a centroid path ``(M, 2)`` [m] at times
    ``t`` ``(M,)`` [s] against ``reference``.

    The RMS is time-weighted (trapezoid rule), so it does not depend on the sampling.
    ``switch_times``/``switch_points`` give the centroid at the switching instants and the
    corners they should hit.
    """
    tt = np.asarray(t, dtype=float)
    c = np.asarray(centroid, dtype=float)
    e = reference.distance(c)
    if len(tt) > 1:
        w = np.zeros_like(tt)
        dt = np.diff(tt)
        w[:-1] += dt / 2
        w[1:] += dt / 2
        rms = float(np.sqrt((w * e**2).sum() / w.sum()))
    else:
        rms = float(e[0])
    corners = reference.corners[1:-1] if reference.kind in ("polyline", "waypoints") else \
        np.zeros((0, 2))
    cerr = tuple(float(np.hypot(*(c - p).T).min()) for p in corners)
    serr: tuple = ()
    if switch_points is not None and len(switch_points):
        serr = tuple(float(np.hypot(*(a - b))) for a, b in zip(switch_points, corners,
                                                             strict=False))
    arrival = float(np.hypot(*(c[-1] - reference.end)))
    total = float((tt[-1] if t_end is None else t_end) - tt[0])
    return TrackingMetrics(float(e.max()), rms, arrival, total, cerr, serr)


# ---------------------------------------------------------------------------------- plan
@dataclass(eq=False)
class Plan:
    """An open-loop plan: the field schedule, the predicted trajectory and its errors.

    Attributes
    ----------
    kind : str
        ``"polyline"``, ``"waypoints"``, ``"curve"``, ``"arc"``, ``"translation"``,
        ``"rectangle"`` or ``"turn"``.
    reference : ReferencePath
    schedule : Schedule
        Field angles, rates and switching times; ``schedule.field`` is the FieldProgram.
    trajectory : Trajectory
        The planner's model simulated under the schedule from ``q0``.
    metrics : TrackingMetrics
        Measured on ``trajectory`` against ``reference``.
    character : Characterization
    q0 : (N+2,) array
    options : dict
    """

    kind: str
    reference: ReferencePath
    schedule: Schedule
    trajectory: Trajectory
    metrics: TrackingMetrics
    character: Characterization
    q0: np.ndarray
    options: dict = field(default_factory=dict)

    @property
    def field(self):
        """The field schedule as a :class:`~magswim.fields.FieldProgram` [T]."""
        return self.schedule.field

    @property
    def switch_times(self) -> np.ndarray:
        return self.schedule.switch_times

    @property
    def total_time(self) -> float:
        return self.schedule.duration

    @property
    def t_span(self) -> tuple[float, float]:
        return self.schedule.t0, self.schedule.t_end

    def centroid(self) -> np.ndarray:
        """Predicted centroid path ``(M, 2)`` [m]."""
        return self.trajectory.centroid()

    def to_dict(self, include_trajectory: bool = False, include_field: bool = False) -> dict:
        """JSON-able summary (SI). The trajectory (t, centroid) and the field's term table are
        included on request."""
        sched = self.schedule.to_dict()
        if not include_field:
            sched.pop("field")
        out = {
            "kind": self.kind,
            "reference": self.reference.to_dict(),
            "schedule": sched,
            "metrics": self.metrics.to_dict(),
            "total_time_s": self.total_time,
            "q0": self.q0.tolist(),
            "options": _plain(self.options),
            "notes": _plain(self.schedule.notes),
            "swimmer": {
                "speed_m_s": self.character.speed,
                "period_s": self.character.period,
                "b0_T": self.character.b0,
                "omega_rad_s": self.character.omega,
            },
        }
        if include_trajectory:
            out["trajectory"] = {"t_s": self.trajectory.t.tolist(),
                                 "centroid_m": self.centroid().tolist()}
        return out


def predict(character: Characterization, schedule: Schedule, q0, *,
            points_per_period: int = 50, swimmer: Swimmer | None = None) -> Trajectory:
    """Simulate ``swimmer`` (default: the characterised model) under ``schedule`` from ``q0``;
    the saved times include every piece boundary."""
    T = character.period
    t0, t1 = schedule.t0, schedule.t_end
    n = max(2, int(math.ceil((t1 - t0) / T * points_per_period)) + 1)
    ts = np.union1d(np.linspace(t0, t1, n), schedule.times)
    return simulate(character.swimmer if swimmer is None else swimmer, schedule.field,
                    (t0, t1), q0, method=character.method, save_at=ts)


# ---------------------------------------------------------------------------------- core
def _check_transients(transients: str) -> str:
    if transients not in _TRANSIENTS:
        raise ValueError(f"transients = {transients!r} is not allowed; use one of "
                         f"{', '.join(map(repr, _TRANSIENTS))}")
    return transients


def _check_radius(character: Characterization, path: ReferencePath) -> None:
    rmin = path.min_radius
    if math.isfinite(rmin) and rmin < character.min_radius:
        raise ValueError(
            f"the path's radius of curvature {rmin:.6g} m is below what the swimmer can follow: "
            f"the allowed range is radius >= {character.min_radius:.6g} m (measured: steady "
            f"speed {character.speed:.4g} m/s, field rotation followed up to "
            f"{character.follow_rate:.4g} rad/s, step-out at {character.max_rate:.4g} rad/s)"
        )


def _default_q0(character: Characterization, path: ReferencePath) -> np.ndarray:
    seg = path.segments[0]
    return character.straight_state(path.start, seg.heading - character.heading_offset)


def _check_q0(character: Characterization, q0) -> np.ndarray:
    q = np.asarray(q0, dtype=float).reshape(-1)
    n = character.swimmer.n_state
    if q.shape != (n,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q0 must be a finite state of {n} entries (x, y, theta_1..), got "
                         f"{np.asarray(q0)!r}")
    return q


def schedule_path(character: Characterization, path: ReferencePath, q0=None, *,
                  t0: float = 0.0, transients: str = "table", compensate: bool = True,
                  steer: bool = True, max_iter: int = 12) -> Schedule:
    """Field schedule that flies ``path`` from ``q0`` (module docstring for the algorithm).

    Parameters
    ----------
    character : Characterization
    path : ReferencePath
    q0 : (N+2,) array, optional
        Initial state; default a straight swimmer on the path's start, along its first tangent.
    t0 : float
        Start time [s] (the oscillation runs in global time).
    transients : {"table", "exact"}
    compensate : bool
        False gives the naive plan (legs flown along their geometric direction for
        ``length / speed``), for comparison.
    steer : bool
        True (default) also turns each leg's field by ``-asin(delta_cross / l)`` so that the
        sideways part of the transient is cancelled; False keeps the field exactly along the
        sides (the paper's eq. 14, ``R_{k pi/2} u_trans`` for a rectangle) and compensates only
        the along-track part through the switching times.

    Raises
    ------
    ValueError
        If a leg is too short for the transient of its turn (it needs at least one period of
        steady swimming after the transient) or a curvature radius is below the minimum.
    """
    ch = character
    _check_transients(transients)
    _check_radius(ch, path)
    q = _default_q0(ch, path) if q0 is None else _check_q0(ch, q0)
    v, T, h = ch.speed, ch.period, ch.heading_offset
    exact = transients == "exact"
    t = float(t0)
    times = [t]
    angles: list[float] = []
    rates: list[float] = []
    kinds: list[str] = []
    offsets: list[list[float]] = []
    corrections: list[float] = []
    prev_angle = None
    prev_seg = None
    base = ch.centroid(q)
    for j, seg in enumerate(path.segments):
        if seg.is_line:
            sharp = prev_seg is None or abs(wrap_angle(seg.heading - prev_seg.end_heading)) > 1e-9
            target = seg.end
            if not compensate:
                chi = seg.heading
                d = seg.length / v
                delta = np.zeros(2)
            else:
                from_state = j == 0 or exact
                offset: Callable[[float], np.ndarray]
                if from_state:
                    base = ch.centroid(q)

                    def offset(chi, q=q, t=t):
                        return ch.transient_from_state(q, t, chi - h)[0]
                elif sharp:
                    base = seg.start

                    def offset(chi, t=t, pa=prev_angle):
                        return ch.transient(chi - h - pa, ch.phase(t))
                else:
                    base = seg.start

                    def offset(chi):
                        return np.zeros(2)
                D = target - base
                ell = float(np.hypot(*D))
                beta = math.atan2(D[1], D[0])
                if not steer:  # eq. 14 literally: field along the side, only the timing
                    beta = seg.heading
                    ell = float(D @ np.array([math.cos(beta), math.sin(beta)]))
                chi = beta
                for _ in range(max_iter if steer else 0):
                    delta = offset(chi)
                    s = float(np.clip(delta[1] / ell, -0.95, 0.95))
                    new = beta - math.asin(s)
                    done = abs(new - chi) < 1e-11
                    chi = new
                    if done:
                        break
                delta = offset(chi)
                d = (ell * math.cos(beta - chi) - delta[0]) / v
                if d < (T if sharp else 1e-9 * T):
                    need = delta[0] + v * T
                    turn = 0.0 if prev_angle is None else math.degrees(
                        wrap_angle(chi - h - prev_angle))
                    raise ValueError(
                        f"leg {j} (length {seg.length:.6g} m, after a turn of {turn:.4g} deg) is "
                        f"too short: the transient of the turn moves the swimmer "
                        f"{delta[0]:.4g} m along it and a leg needs one period of steady "
                        f"swimming ({v * T:.4g} m) more; allowed range: leg length >= "
                        f"{need:.4g} m"
                    )
            angle = chi - h
            times.append(t + d)
            angles.append(angle)
            rates.append(0.0)
            kinds.append("translate")
            offsets.append([float(delta[0]), float(delta[1])])
            corrections.append(float(wrap_angle(chi - seg.heading)))
            if exact or j == 0:
                tr = simulate(ch.swimmer, ch.field(angle), (t, t + d), q, method=ch.method,
                              save_at=np.array([t, t + d]))
                q = tr.q[-1].copy()
            prev_angle = angle
        else:
            k = seg.curvature
            rate = ch.rate_for_curvature(k)
            lag = ch.lag_for_rate(rate)
            angle = seg.heading - h - lag
            d = abs(k) * seg.length / abs(rate)
            times.append(t + d)
            angles.append(angle)
            rates.append(rate)
            kinds.append("arc")
            offsets.append([0.0, 0.0])
            corrections.append(float(-lag))
            if exact or j == 0:
                f = piecewise_field(ch, [t, t + d], [angle], [rate])
                tr = simulate(ch.swimmer, f, (t, t + d), q, method=ch.method,
                              save_at=np.array([t, t + d]))
                q = tr.q[-1].copy()
            prev_angle = angle + rate * d
        t = times[-1]
        prev_seg = seg
    times_a = np.array(times)
    ang = np.array(angles)
    rat = np.array(rates)
    notes = {"transient_offsets_m": offsets, "heading_corrections_rad": corrections,
             "transients": transients, "compensate": compensate, "steer": steer,
             "short_legs": [j for j, (a, b) in enumerate(zip(times_a[:-1], times_a[1:],
                                                             strict=True))
                            if b - a < 3 * T and kinds[j] == "translate"]}
    return Schedule(times_a, ang, rat, piecewise_field(ch, times_a, ang, rat), tuple(kinds),
                    notes)


def _finish(kind: str, character: Characterization, path: ReferencePath, schedule: Schedule,
            q0: np.ndarray, options: dict) -> Plan:
    traj = predict(character, schedule, q0)
    c = traj.centroid()
    sw_pts = None
    if path.kind in ("polyline",) and len(schedule.times) > 2:
        idx = np.searchsorted(traj.t, schedule.switch_times)
        sw_pts = c[idx]
    m = tracking_metrics(path, traj.t, c, switch_points=sw_pts)
    return Plan(kind, path, schedule, traj, m, character, q0, options)


def plan_path(path: ReferencePath, *, character: Characterization | None = None, q0=None,
              t0: float = 0.0, transients: str = "table", compensate: bool = True,
              steer: bool = True, kind: str | None = None) -> Plan:
    """Plan any :class:`ReferencePath` (lines and arcs) and predict it.

    Parameters
    ----------
    path : ReferencePath
    character : Characterization, optional
        Default: the paper's swimmer (:func:`default_character`).
    q0 : (N+2,) array, optional
        Initial state (default: straight swimmer at the start along the first tangent).
    t0 : float
        Start time [s].
    transients : {"table", "exact"}
        Transient offsets from the characterisation table or measured from the predicted state.
    compensate : bool
        Use the measured transients (True) or the naive ``length / speed`` plan (False).
    steer : bool
        Cancel the sideways transient by turning each leg's field slightly (True), or keep the
        field along the legs as in eq. 14 and compensate only the timing (False).
    kind : str, optional
        Label of the plan (default the path's kind).

    Returns
    -------
    Plan
    """
    ch = default_character() if character is None else character
    q = _default_q0(ch, path) if q0 is None else _check_q0(ch, q0)
    sched = schedule_path(ch, path, q, t0=t0, transients=transients, compensate=compensate,
                          steer=steer)
    return _finish(kind or path.kind, ch, path, sched, q,
                   {"transients": transients, "compensate": compensate, "steer": steer,
                    "t0": t0})


def plan_polyline(points, **kwargs) -> Plan:
    """Plan straight legs between waypoints with sharp corners (paper eq. 14: the constant and
    oscillating components turn together at the switching instants ``t_1..t_k``).

    Parameters
    ----------
    points : (K, 2) array [m]
        Corners, K >= 2; validated (no NaN, no repeated consecutive points, no doubling back).
    **kwargs
        As :func:`plan_path` (``character``, ``q0``, ``t0``, ``transients``, ``compensate``,
        ``steer``).

    Returns
    -------
    Plan
        ``metrics.switch_errors`` are the centroid's distances to the corners at the switching
        instants.
    """
    return plan_path(ReferencePath.polyline(points), **kwargs)


def plan_waypoints(points, corner_radius: float = 0.0, **kwargs) -> Plan:
    """Plan a path through ``points`` ``(K, 2)`` [m]; with ``corner_radius`` [m] > 0 every
    interior corner is rounded by a circular arc flown with a rotating field (radius >=
    the measured minimum), else the corners are sharp switches."""
    path = ReferencePath.waypoints(points, corner_radius)
    if corner_radius == 0.0:
        path = ReferencePath.polyline(points, name="waypoints")
    return plan_path(path, kind="waypoints", **kwargs)


def plan_curve(func: Callable, s_range: tuple[float, float] = (0.0, 1.0), *,
               n_samples: int = 400, piece_length: float = 0.5e-3, **kwargs) -> Plan:
    """Plan a parametric curve.

    The curve is approximated by arcs of constant curvature (one per ``piece_length``), each
    flown with a field rotating at the calibrated rate for its radius (continuous field angle,
    led by the measured lag). The metrics are measured against the curve itself.

    Parameters
    ----------
    func : callable
        ``func(s) -> (x, y)`` [m]; vectorised (``s`` an array, returns ``(M, 2)`` or
        ``(2, M)``) or scalar.
    s_range : (s0, s1)
        Parameter interval.
    n_samples : int
        Samples of the curve (arc length, tangent, curvature check).
    piece_length : float [m]
        Length of the constant-curvature pieces.
    **kwargs
        As :func:`plan_path`.

    Raises
    ------
    ValueError
        If the radius of curvature anywhere is below :attr:`Characterization.min_radius`, or
        the samples are not a valid path (NaN, repeated points).
    """
    path = ReferencePath.curve(func, s_range, n_samples=n_samples, piece_length=piece_length)
    return plan_path(path, kind="curve", **kwargs)


def plan_translation(distance: float, direction: float = 0.0, start=(0.0, 0.0),
                     **kwargs) -> Plan:
    """Translate the centroid by ``distance`` [m] along ``direction`` [rad] from ``start``."""
    d = float(distance)
    if not (math.isfinite(d) and d > 0):
        raise ValueError(f"distance = {distance!r} m is outside the allowed range (0, inf) m")
    p0 = np.asarray(start, dtype=float)
    pts = np.array([p0, p0 + d * np.array([math.cos(direction), math.sin(direction)])])
    return plan_path(ReferencePath.polyline(pts), kind="translation", **kwargs)


def plan_rectangle(width: float = 5e-3, height: float | None = None, *, start=(0.0, 0.0),
                   heading: float = 0.0, ccw: bool = True, **kwargs) -> Plan:
    """The paper's rectangle (eq. 14): four legs, the field turning by ~pi/2 at ``t_1..t_3``,
    switching times from the measured steady speed and transients.

    Parameters
    ----------
    width, height : float [m]
        Sides (default a 5 mm square).
    start : (2,) [m]
        First corner (and the end point).
    heading : float [rad]
        Direction of the first side.
    ccw : bool
        Turn counter-clockwise at the corners.
    **kwargs
        As :func:`plan_path`.

    Returns
    -------
    Plan
    """
    pts = rectangle_points(width, height, start, heading, ccw)
    return plan_path(ReferencePath.polyline(pts), kind="rectangle", **kwargs)


def plan_arc(radius: float = 3e-3, sweep: float = math.pi / 2, *, start=(0.0, 0.0),
             heading: float = 0.0, **kwargs) -> Plan:
    """An arc flown with a slowly rotating field ``R_{phi0 + Omega t} u_trans``.

    ``Omega`` is the rate whose measured steady circle has the requested radius (nominally
    ``speed / radius``; the swimmer speeds up on tight circles, so the calibrated rate is
    higher), and the field leads the tangent by the measured lag.

    Parameters
    ----------
    radius : float [m]
        >= :attr:`Characterization.min_radius` (else ValueError).
    sweep : float [rad]
        Swept angle, > 0 counter-clockwise, ``0 < |sweep| <= 2 pi``.
    start : (2,) [m]
    heading : float [rad]
        Initial tangent.
    **kwargs
        As :func:`plan_path`.

    Returns
    -------
    Plan
        ``metrics.extra`` holds ``radius_mean_m`` (about the reference centre),
        ``radius_fit_m`` (circle fitted to the centroid, sweeps >= pi), the calibrated and
        nominal rates and the lead angle.
    """
    path = ReferencePath.arc(radius, sweep, start, heading)
    ch = kwargs.get("character") or default_character()
    kwargs["character"] = ch
    plan = plan_path(path, kind="arc", **kwargs)
    # radius of the predicted centroid path about the reference centre, after the entry
    # transient (and a circle fitted to it when the arc is long enough to define one)
    seg = path.segments[0]
    centre = seg.start + np.array([-math.sin(seg.heading), math.cos(seg.heading)]) / \
        seg.curvature
    c = plan.centroid()
    tt = plan.trajectory.t
    n0 = int(np.searchsorted(tt, plan.schedule.t0 + ch.startup_periods * ch.period))
    z = c[n0:] if len(c) - n0 >= 5 else c
    r_mean = float(np.hypot(*(z - centre).T).mean())
    extra = {"radius_mean_m": r_mean, "radius_error_rel": r_mean / float(radius) - 1.0,
             "rate_rad_s": float(plan.schedule.rates[0]),
             "nominal_rate_rad_s": math.copysign(ch.speed / float(radius), sweep),
             "lead_angle_rad": float(-ch.lag_for_rate(plan.schedule.rates[0]))}
    if abs(sweep) >= math.pi and len(z) >= 5:
        A = np.column_stack([2 * z, np.ones(len(z))])
        sol = np.linalg.lstsq(A, (z**2).sum(axis=1), rcond=None)[0]
        extra["radius_fit_m"] = float(np.hypot(*(z - sol[:2]).T).mean())
        extra["centre_fit_m"] = sol[:2].tolist()
    plan.metrics = TrackingMetrics(**{**plan.metrics.__dict__,
                                      "extra": {**plan.metrics.extra, **extra}})
    return plan


def plan_turn(angle: float = math.pi, *, heading: float = 0.0, start=(0.0, 0.0),
              w_slow: float | None = None, hold_periods: int = 3,
              character: Characterization | None = None, q0=None, t0: float = 0.0) -> Plan:
    """Turn in place by ``angle`` [rad]: ``u_rot = R_{w_slow t} u_trans`` (default
    ``w_slow = omega / 10``), then ``hold_periods`` of translation at the new heading.

    The metrics: ``max_cross_track`` is the largest excursion of the centroid from ``start``
    while the field rotates, ``arrival_error`` its distance from ``start`` when the rotation
    ends; ``extra["heading_error_rad"]`` is the final direction of motion (last period of the
    hold) minus ``heading + angle``.
    """
    ch = default_character() if character is None else character
    p0 = np.asarray(start, dtype=float).reshape(2)
    if not np.all(np.isfinite(p0)):
        raise ValueError(f"start = {start!r} must be finite (x, y) in metres")
    if q0 is None:
        q = ch.straight_state(p0, heading)
    else:
        q = _check_q0(ch, q0)
    sched = turn_schedule(ch, angle, heading, t0, w_slow, hold_periods)
    traj = predict(ch, sched, q)
    c = traj.centroid()
    t_rot = sched.times[1]
    rot_mask = traj.t <= t_rot + 1e-12
    exc = np.hypot(*(c[rot_mask] - p0).T)
    path = ReferencePath.point(p0)
    dt = np.diff(traj.t[rot_mask])
    w = np.zeros(rot_mask.sum())
    w[:-1] += dt / 2
    w[1:] += dt / 2
    rms = float(np.sqrt((w * exc**2).sum() / w.sum()))
    extra: dict = {"w_slow_rad_s": sched.notes["w_slow_rad_s"],
                   "circle_radius_m": sched.notes["circle_radius_m"],
                   "rotation_time_s": float(t_rot - sched.t0)}
    if hold_periods:
        i1 = len(traj.t) - 1
        i0 = int(np.searchsorted(traj.t, traj.t[-1] - ch.period - 1e-12))
        dvec = c[i1] - c[i0]
        final = math.atan2(dvec[1], dvec[0]) - ch.heading_offset
        extra["final_heading_rad"] = final
        extra["heading_error_rad"] = float(wrap_angle(final - heading - angle))
    m = TrackingMetrics(float(exc.max()), rms, float(exc[-1]), float(sched.duration), (), (),
                        extra)
    return Plan("turn", path, sched, traj, m, ch, q,
                {"angle": angle, "heading": heading, "w_slow": w_slow, "t0": t0,
                 "hold_periods": hold_periods})


def rotate_state(q, angle: float) -> np.ndarray:
    """State ``q`` rotated by ``angle`` [rad] about the origin (positions and link angles)."""
    q = np.asarray(q, dtype=float).copy()
    q[:2] = rot(angle) @ q[:2]
    q[2:] += angle
    return q
