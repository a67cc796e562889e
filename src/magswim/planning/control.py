"""Closed-loop control: integral line-of-sight guidance that commands the field direction.

The swimmer swims along the constant component of the field (plus the measured
``heading_offset``) at its steady speed, after a transient that settles in a few periods. The
controller therefore commands the *direction of the constant component* (optionally amplitude
and frequency) and leaves the stroke itself to the oscillating component, as the paper's
primitives do. Its guidance law is integral line-of-sight (ILOS; Fossen, *Handbook of Marine
Craft Hydrodynamics and Motion Control*, 2nd ed., 2021, sec. 12.4; Borhaug, Pavlov & Pettersen,
CDC 2008): on the active segment with direction ``gamma`` and left normal ``n``, cross-track
error ``e`` and world-frame integral ``Z = int e n dt``,

    chi_d = gamma - sat(atan((e + Z.n / T_i) / Delta), chi_max),

with look-ahead ``Delta`` [m], integral time ``T_i`` [s] and saturation ``chi_max`` [rad]; the
commanded field angle is ``chi_d - heading_offset``, rate-limited to ``rate_limit`` [rad/s].
Keeping the integral as a world vector makes it learn a uniform drift once for every segment
(the crab correction needed on a segment is linear in ``drift . n``).

Small-angle closed-loop dynamics of the cross-track error on a straight segment with a cross
flow ``U`` are ``e'' + (v/Delta) e' + v/(Delta T_i) e = 0`` (integral removes the steady offset
``Delta U / v`` of plain LOS); ``T_i = 4 Delta / v`` makes them critically damped, the default.

Control period
--------------
The model the planner uses is period-averaged (one stroke per period T moves the swimmer
``v T``); the field direction can change at any instant, and the slowest loop dynamics are the
look-ahead time ``Delta / v`` (~3 T with the default ``Delta = 3 v T``) and the swimmer's turning
transient (Floquet multiplier ~0.06 per period). The default control period ``T/4`` adds a
zero-order-hold delay of only ``T/8`` (a period ``T`` adds ``T/2``, which costs phase margin once
the camera latency grows), samples the centroid's in-stroke wiggle (~0.06 mm, small against
``Delta``) at four phases, and leaves a 30 Hz camera time for processing; much faster rates
(50 Hz) only chase the wiggle and re-trigger switching transients.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..fields.program import FieldProgram, classic
from ._geometry import ReferencePath

__all__ = ["FieldCommand", "LOSController"]


@dataclass(frozen=True)
class FieldCommand:
    """What the controller asks the coils for.

    Attributes
    ----------
    heading : float
        Direction of the constant component of the field [rad].
    amplitude : float
        ``B0`` [T]; 0 switches the field off (the swimmer stops: the dynamics are driftless).
    omega : float
        Angular frequency of the oscillating component [rad/s].
    ratio : float
        Oscillating over constant amplitude.
    """

    heading: float
    amplitude: float
    omega: float
    ratio: float = 1.0

    def vector(self, t: float, phase: float = 0.0) -> np.ndarray:
        """Field ``(Bx, By)`` [T] at global time ``t`` [s]."""
        s = self.ratio * math.sin(self.omega * t + phase)
        c, sn = math.cos(self.heading), math.sin(self.heading)
        return self.amplitude * np.array([c - sn * s, sn + c * s])

    def field(self, t_start: float = -math.inf, t_end: float = math.inf,
              phase: float = 0.0) -> FieldProgram:
        """The command as a FieldProgram ``R_heading B0 (1, ratio sin(omega t + phase))``,
        active on ``[t_start, t_end)`` (zero field if ``amplitude == 0``)."""
        if self.amplitude <= 0.0:
            from ..fields.program import zero

            return zero()
        f = classic(self.amplitude, self.omega, self.ratio, phase).rotated(self.heading)
        if math.isinf(t_start) and math.isinf(t_end):
            return f
        return f.windowed(t_start, t_end)

    def to_dict(self) -> dict:
        return {"heading_rad": self.heading, "amplitude_T": self.amplitude,
                "omega_rad_s": self.omega, "ratio": self.ratio}


def _los_polyline(path) -> np.ndarray:
    if isinstance(path, ReferencePath):
        pts = [path.segments[0].start]
        for s in path.segments:
            if s.is_line:
                pts.append(s.end)
            else:
                n = max(2, int(math.ceil(abs(s.curvature) * s.length / math.radians(5))) + 1)
                pts.extend(s.sample(n)[1:])
        return np.array(pts)
    from ._geometry import validate_points

    return validate_points("path", path)


class LOSController:
    """Integral line-of-sight path following with saturation and a heading-rate limit.

    Parameters
    ----------
    path : (K, 2) array [m] or ReferencePath
        The reference polyline (arcs of a ReferencePath are sampled every 5 deg).
    speed : float
        Nominal steady speed [m/s] (sets defaults and the latency prediction).
    b0, omega : float
        Commanded amplitude [T] and angular frequency [rad/s].
    lookahead : float, optional
        ``Delta`` [m]; default ``3 v T``.
    max_correction : float
        Saturation of the LOS correction angle [rad] (default 60 deg).
    rate_limit : float, optional
        Largest change of the commanded heading [rad/s]; default ``omega / 4``. Use at most the
        rotation rate the swimmer follows (:attr:`Characterization.follow_rate`).
    heading_offset : float
        Direction of motion minus field direction [rad] (measured; 0 for the paper's swimmer).
    integral_time : float, optional
        ``T_i`` [s]; default ``4 Delta / v`` (critical damping); ``math.inf`` disables it.
    turn_radius : float, optional
        Radius [m] the swimmer turns on at the rate limit; sets how early the controller
        switches to the next segment (``turn_radius * tan(|turn| / 2)``). Default
        ``v / rate_limit``.
    arrive_radius : float, optional
        The controller is done when the (predicted) centroid passes the end of the last
        segment or comes within this distance [m] of it; default ``v T / 4``.
    latency : float
        Known measurement latency [s]; the pose is predicted forward by ``latency`` along the
        last command at the nominal speed.
    ratio : float
        Oscillating over constant amplitude of the commanded field.
    """

    def __init__(self, path, *, speed: float, b0: float, omega: float,
                 lookahead: float | None = None, max_correction: float = math.radians(60),
                 rate_limit: float | None = None, heading_offset: float = 0.0,
                 integral_time: float | None = None, turn_radius: float | None = None,
                 arrive_radius: float | None = None, latency: float = 0.0, ratio: float = 1.0):
        pts = _los_polyline(path)
        for name, v in (("speed", speed), ("b0", b0), ("omega", omega)):
            if not (math.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f"{name} = {v!r} is outside the allowed range (0, inf)")
        self.speed = float(speed)
        self.b0 = float(b0)
        self.omega = float(omega)
        self.ratio = float(ratio)
        T = 2 * math.pi / self.omega
        self.lookahead = 3 * self.speed * T if lookahead is None else float(lookahead)
        if not (self.lookahead > 0 and math.isfinite(self.lookahead)):
            raise ValueError(f"lookahead = {lookahead!r} m is outside the allowed range "
                             "(0, inf) m")
        if not (0 < max_correction <= math.pi / 2):
            raise ValueError(f"max_correction = {max_correction!r} rad is outside the allowed "
                             "range (0, pi/2] rad")
        self.max_correction = float(max_correction)
        self.rate_limit = self.omega / 4 if rate_limit is None else float(rate_limit)
        if not self.rate_limit > 0:
            raise ValueError(f"rate_limit = {rate_limit!r} rad/s is outside the allowed range "
                             "(0, inf) rad/s")
        self.heading_offset = float(heading_offset)
        self.integral_time = (4 * self.lookahead / self.speed if integral_time is None
                              else float(integral_time))
        if not self.integral_time > 0:
            raise ValueError(f"integral_time = {integral_time!r} s is outside the allowed range "
                             "(0, inf] s")
        self.turn_radius = (self.speed / self.rate_limit if turn_radius is None
                            else float(turn_radius))
        self.arrive_radius = self.speed * T / 4 if arrive_radius is None else float(arrive_radius)
        if latency < 0 or not math.isfinite(latency):
            raise ValueError(f"latency = {latency!r} s is outside the allowed range [0, inf) s")
        self.latency = float(latency)
        # segment geometry as plain floats (update() must stay far below 1 ms)
        self._P = [(float(x), float(y)) for x, y in pts]
        segs = []
        for (x0, y0), (x1, y1) in zip(self._P[:-1], self._P[1:], strict=True):
            dx, dy = x1 - x0, y1 - y0
            L = math.hypot(dx, dy)
            segs.append((x0, y0, dx / L, dy / L, L, math.atan2(dy, dx)))
        self._segs = segs
        # how early to switch to the next segment: tangent-arc anticipation of the turn
        self._switch = []
        for k in range(len(segs) - 1):
            a = (segs[k + 1][5] - segs[k][5] + math.pi) % (2 * math.pi) - math.pi
            d = self.turn_radius * math.tan(min(abs(a), math.radians(170)) / 2)
            self._switch.append(min(d, 0.5 * segs[k][4], 0.5 * segs[k + 1][4]))
        self._switch.append(0.0)
        self.reset()

    @classmethod
    def from_character(cls, path, character, **kwargs) -> LOSController:
        """Defaults from a :class:`~magswim.planning.characterize.Characterization`: speed,
        field, heading offset, rate limit = ``follow_rate`` and the turn radius measured at
        that rate."""
        kw = {
            "speed": character.speed, "b0": character.b0, "omega": character.omega,
            "ratio": character.ratio, "heading_offset": character.heading_offset,
        }
        kw.update(kwargs)
        if "rate_limit" not in kwargs:
            kw["rate_limit"] = character.follow_rate
        if "turn_radius" not in kwargs:
            kw["turn_radius"] = character.radius_for_rate(kw["rate_limit"]) \
                if kw["rate_limit"] <= character.follow_rate else None
        return cls(path, **kw)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the state (segment, integral, last command)."""
        self.segment = 0
        self.done = False
        self._zx = 0.0
        self._zy = 0.0
        self._t_prev: float | None = None
        self._psi: float | None = None
        self.cross_track = 0.0
        self.along_track = 0.0

    @property
    def integral(self) -> np.ndarray:
        """World-frame integral ``Z = int e n dt`` [m s]."""
        return np.array([self._zx, self._zy])

    # ------------------------------------------------------------------ law
    def update(self, t: float, measured_pose: Sequence[float]) -> FieldCommand:
        """One control step.

        Parameters
        ----------
        t : float
            Time of the measurement [s].
        measured_pose : sequence
            ``(x, y)`` or ``(x, y, heading)`` of the centroid [m, rad]; only the position is
            used.

        Returns
        -------
        FieldCommand
            Field angle, amplitude (0 once the end is reached) and frequency.
        """
        x = float(measured_pose[0])
        y = float(measured_pose[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"measured_pose = {measured_pose!r} must be finite (x, y) in m")
        t = float(t)
        dt = 0.0 if self._t_prev is None else max(0.0, t - self._t_prev)
        self._t_prev = t
        if self.latency and self._psi is not None:
            chi = self._psi + self.heading_offset
            x += self.speed * self.latency * math.cos(chi)
            y += self.speed * self.latency * math.sin(chi)
        segs = self._segs
        k = self.segment
        while True:
            x0, y0, tx, ty, L, gam = segs[k]
            s = (x - x0) * tx + (y - y0) * ty
            if k < len(segs) - 1 and s >= L - self._switch[k]:
                k += 1
                continue
            break
        self.segment = k
        e = -(x - x0) * ty + (y - y0) * tx  # > 0 left of the segment
        self.cross_track = e
        self.along_track = s
        if k == len(segs) - 1 and (s >= L or math.hypot(x - x0 - L * tx, y - y0 - L * ty)
                                   <= self.arrive_radius):
            self.done = True
        # ILOS with the integral kept as a world vector
        nx, ny = -ty, tx
        zi = (self._zx * nx + self._zy * ny) / self.integral_time \
            if math.isfinite(self.integral_time) else 0.0
        corr = -math.atan((e + zi) / self.lookahead)
        sat = abs(corr) >= self.max_correction
        if sat:
            corr = math.copysign(self.max_correction, corr)
        psi_d = gam + corr - self.heading_offset
        if self._psi is None:
            psi = psi_d
            limited = False
        else:
            diff = (psi_d - self._psi + math.pi) % (2 * math.pi) - math.pi
            step = self.rate_limit * dt
            limited = abs(diff) > step
            psi = self._psi + (math.copysign(step, diff) if limited else diff)
        self._psi = psi
        if not (sat or limited) and dt > 0 and math.isfinite(self.integral_time):
            self._zx += e * nx * dt
            self._zy += e * ny * dt
            # anti-windup: the integral alone never asks for more than Delta of offset
            zmax = self.integral_time * self.lookahead
            zn = math.hypot(self._zx, self._zy)
            if zn > zmax:
                self._zx *= zmax / zn
                self._zy *= zmax / zn
        amp = 0.0 if self.done else self.b0
        return FieldCommand(psi, amp, self.omega, self.ratio)

    def to_dict(self) -> dict:
        return {
            "lookahead_m": self.lookahead, "max_correction_rad": self.max_correction,
            "rate_limit_rad_s": self.rate_limit, "integral_time_s": self.integral_time,
            "turn_radius_m": self.turn_radius, "arrive_radius_m": self.arrive_radius,
            "latency_s": self.latency, "heading_offset_rad": self.heading_offset,
            "speed_m_s": self.speed, "b0_T": self.b0, "omega_rad_s": self.omega,
            "n_segments": len(self._segs),
        }
