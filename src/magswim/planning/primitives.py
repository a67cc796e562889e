"""Motion primitives as field schedules (paper, sections IV-D and V).

A :class:`Schedule` is a piecewise field program: on piece ``i`` (``times[i] <= t < times[i+1]``)
the field is the translation input turned by a (possibly time-varying) angle,

    u(t) = R_{angles[i] + rates[i] (t - times[i])} u_trans(t),    u_trans = B0 (1, sin wt),

in global time ``t`` like the paper's eq. 14. Constant angles give translation and the switched
rectangle/polyline input; a constant rate gives the slowly rotating field of turn in place
(``u_rot = R_{w_slow t} u_trans`` with ``w_slow = w/10``) and of arcs (rate = speed / radius,
calibrated on the measured response). Outside ``[times[0], times[-1])`` the field is zero and the
(driftless) swimmer stands still.

The switching times of translations, polylines and rectangles come from the measured steady speed
and the measured transient after each switch (:mod:`magswim.planning.characterize`); see
:func:`magswim.planning.planner.schedule_path` for the algorithm.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..fields.program import FieldProgram, zero
from .characterize import Characterization

__all__ = ["Schedule", "piecewise_field", "rectangle_points", "turn_schedule", "arc_rate"]


def piecewise_field(character: Characterization, times, angles, rates=None) -> FieldProgram:
    """``R_{angles[i] + rates[i] (t - times[i])} u_trans(t)`` on ``[times[i], times[i+1])``.

    Parameters
    ----------
    character : Characterization
        Supplies ``u_trans`` (amplitude, frequency, ratio).
    times : (P+1,) array [s], strictly increasing
    angles : (P,) array [rad]
        Field angle (direction of the constant component) at the start of each piece.
    rates : (P,) array [rad/s], optional
        Rotation rate of each piece (0: the paper's eq. 14).
    """
    tt = np.asarray(times, dtype=float).reshape(-1)
    aa = np.asarray(angles, dtype=float).reshape(-1)
    rr = np.zeros_like(aa) if rates is None else np.asarray(rates, dtype=float).reshape(-1)
    if tt.size != aa.size + 1 or rr.size != aa.size or aa.size == 0:
        raise ValueError(f"times must have len(angles) + 1 entries and rates len(angles); got "
                         f"{tt.size}, {aa.size}, {rr.size}")
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(aa)) and np.all(np.isfinite(rr))):
        raise ValueError("times, angles and rates must be finite")
    if np.any(np.diff(tt) <= 0):
        i = int(np.argmax(np.diff(tt) <= 0))
        raise ValueError(f"times must be strictly increasing, got times[{i}] = {tt[i]!r} >= "
                         f"times[{i + 1}] = {tt[i + 1]!r}")
    out = zero()
    u = character.u
    for i in range(aa.size):
        if rr[i] == 0.0:
            piece = u.rotated(float(aa[i])) if aa[i] else u
        else:
            piece = u.rotating(float(rr[i]), float(aa[i] - rr[i] * tt[i]))
        out = out + piece.windowed(float(tt[i]), float(tt[i + 1]))
    return FieldProgram(out.terms, *out.tables, f"schedule({aa.size} pieces)")


@dataclass(frozen=True, eq=False)
class Schedule:
    """A piecewise field schedule (see module docstring).

    Attributes
    ----------
    times : (P+1,) array [s]
        Piece boundaries; ``times[1:-1]`` are the switching instants ``t_1..t_k``.
    angles : (P,) array [rad]
        Field angle at the start of each piece.
    rates : (P,) array [rad/s]
        Field rotation rate of each piece.
    field : FieldProgram
        The program (zero outside ``[times[0], times[-1])``).
    kinds : tuple of str
        ``"translate"``, ``"arc"``, ``"turn"`` or ``"hold"`` for each piece.
    notes : dict
        Per-piece planning data (transient offsets, corrections) for reports.
    """

    times: np.ndarray
    angles: np.ndarray
    rates: np.ndarray
    field: FieldProgram
    kinds: tuple = ()
    notes: dict = dataclasses.field(default_factory=dict)

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def t_end(self) -> float:
        return float(self.times[-1])

    @property
    def duration(self) -> float:
        return self.t_end - self.t0

    @property
    def switch_times(self) -> np.ndarray:
        """Switching instants ``t_1..t_k`` [s] (interior piece boundaries)."""
        return self.times[1:-1].copy()

    def angle_at(self, t) -> np.ndarray:
        """Field angle [rad] at times ``t`` (NaN outside the schedule)."""
        tt = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.times, tt, side="right") - 1, 0, len(self.angles) - 1)
        a = self.angles[i] + self.rates[i] * (tt - self.times[i])
        return np.where((tt >= self.times[0]) & (tt < self.times[-1]), a, np.nan)

    def rotated(self, angle: float, character: Characterization) -> Schedule:
        """The same schedule with every field angle turned by ``angle`` [rad]."""
        ang = self.angles + angle
        return Schedule(self.times.copy(), ang, self.rates.copy(),
                        piecewise_field(character, self.times, ang, self.rates), self.kinds,
                        dict(self.notes))

    def to_dict(self) -> dict:
        return {
            "times_s": self.times.tolist(),
            "switch_times_s": self.switch_times.tolist(),
            "angles_rad": self.angles.tolist(),
            "rates_rad_s": self.rates.tolist(),
            "kinds": list(self.kinds),
            "duration_s": self.duration,
            "field": self.field.to_dict(),
        }


def rectangle_points(width: float, height: float | None = None, start=(0.0, 0.0),
                     heading: float = 0.0, ccw: bool = True) -> np.ndarray:
    """Corners of a closed rectangle, shape ``(5, 2)`` [m], first leg along ``heading`` [rad],
    turning counter-clockwise (``ccw``) by pi/2 at each corner like eq. 14."""
    w = float(width)
    h = w if height is None else float(height)
    for name, v in (("width", w), ("height", h)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r} m is outside the allowed range (0, inf) m")
    s = 1.0 if ccw else -1.0
    local = np.array([[0, 0], [w, 0], [w, s * h], [0, s * h], [0, 0]], dtype=float)
    c, sn = math.cos(heading), math.sin(heading)
    R = np.array([[c, -sn], [sn, c]])
    return local @ R.T + np.asarray(start, dtype=float)


def turn_schedule(character: Characterization, angle: float, heading: float = 0.0,
                  t0: float = 0.0, w_slow: float | None = None, hold_periods: int = 3
                  ) -> Schedule:
    """Turn in place: ``u_rot = R_{heading + w_slow (t - t0)} u_trans`` for
    ``|angle| / w_slow`` seconds (paper, section V-D), then ``hold_periods`` periods of
    translation at the final angle while the swimmer settles on its new heading.

    Parameters
    ----------
    angle : float
        Signed turn [rad] (> 0 counter-clockwise), ``0 < |angle| <= 4 pi``.
    heading : float
        Field angle at the start [rad].
    w_slow : float, optional
        Rotation rate [rad/s], default ``omega / 10`` (the paper's). Must not exceed the
        measured :attr:`Characterization.follow_rate`.
    """
    a = float(angle)
    if not (math.isfinite(a) and 0 < abs(a) <= 4 * math.pi):
        raise ValueError(f"angle = {angle!r} rad is outside the allowed range "
                         "0 < |angle| <= 4 pi rad")
    w = character.omega / 10 if w_slow is None else float(w_slow)
    fr = character.follow_rate
    if not (math.isfinite(w) and 0 < w <= fr):
        raise ValueError(
            f"w_slow = {w_slow!r} rad/s is outside the allowed range (0, {fr:.4g}] rad/s "
            f"(the swimmer steps out above {character.max_rate:.4g} rad/s; the planners use at "
            f"most {character.follow_safety:g} of it)"
        )
    if int(hold_periods) < 0:
        raise ValueError(f"hold_periods = {hold_periods!r} is outside the allowed range >= 0")
    rate = math.copysign(w, a)
    t1 = t0 + abs(a) / w
    times = [t0, t1]
    angles = [heading]
    rates = [rate]
    kinds = ["turn"]
    if hold_periods:
        times.append(t1 + int(hold_periods) * character.period)
        angles.append(heading + a)
        rates.append(0.0)
        kinds.append("hold")
    t_arr = np.array(times)
    a_arr = np.array(angles)
    r_arr = np.array(rates)
    notes = {"w_slow_rad_s": w, "turn_rad": a,
             "circle_radius_m": character.radius_for_rate(rate)}
    return Schedule(t_arr, a_arr, r_arr, piecewise_field(character, t_arr, a_arr, r_arr),
                    tuple(kinds), notes)


def arc_rate(character: Characterization, radius: float, sweep_sign: float = 1.0) -> float:
    """Field rotation rate [rad/s] for an arc of ``radius`` [m], calibrated on the measured
    steady circle (nominally ``speed / radius``); ValueError below the minimum radius."""
    r = float(radius)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"radius = {radius!r} m is outside the allowed range (0, inf) m")
    return character.rate_for_curvature(math.copysign(1.0 / r, sweep_sign))
