"""Measured characterisation of a swimmer for planning: everything comes from simulations.

:func:`characterize` simulates a swimmer under the paper's translation input
``u_trans = B0 (1, r sin wt)`` (paper eq. 13) and measures, once:

* the **limit cycle** reached from a straight swimmer (the stroboscopic map contracts with the
  Floquet multiplier, 0.0603 in the paper, section IV-C) and the **steady speed** ``v`` [m/s] of
  the centroid on it (per-period displacement / T), with the direction of the net motion relative
  to the constant component of the field (``heading_offset``, 0 by symmetry for ``m_n = 0``);
* the **wiggle** of the centroid about its steady straight line within one period, which defines
  the *guide point* ``g(t) = c(t) - R_phi w(t mod T)`` that moves exactly along a straight line on
  the limit cycle;
* the **transient after a switch**: when the field is turned by ``a`` at the instant ``s`` (phase
  ``p = (s mod T) / T``, the programs keep the global time as in eq. 14), the guide point settles
  on a new straight line. Its offset from where a swimmer that turned instantly would be,
  ``delta(a, p) = (along, cross)`` [m] in the new direction of motion, is what is lost/gained
  along the new leg and sideways; measured on a grid of angles and phases (rows are computed on
  demand and cached) and interpolated, or measured exactly for a given state
  (:meth:`Characterization.transient_from_state`);
* the **rotating-field response** (arcs and turn in place, ``R_{Omega t} u_trans``): the largest
  rotation rate ``Omega_max`` the swimmer still follows (bisection on the step-out), and for rates
  up to ``follow_rate = follow_safety * Omega_max`` the radius ``R(Omega)`` of the circle the
  centroid describes, the lag of the direction of motion behind the field and the arc speed.
  ``min_radius`` is the smallest radius reached for ``|Omega| <= follow_rate``; the kinematic
  estimate ``v / Omega_max`` is reported too.

All quantities are SI (m, s, rad, T).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..fields.program import FieldProgram, classic, switched
from ..model.kinematics import link_points
from ..model.swimmer import Swimmer
from ..simulate.api import Dop853, Dopri5, Scipy, simulate, simulate_batch
from ._geometry import rot, wrap_angle

__all__ = ["Characterization", "RotationResponse", "characterize", "DEFAULT_METHOD"]

#: integrator used for planning and prediction (compiled)
DEFAULT_METHOD = Dop853(rtol=1e-10, atol=1e-12)

_CACHE: dict = {}


def _centroid(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Length-weighted centroid ``(..., 2)`` [m] of states ``(..., N+2)``."""
    p = link_points(q, lengths)
    mid = 0.5 * (p[..., 1:, :] + p[..., :-1, :])
    w = lengths / lengths.sum()
    return np.einsum("...nk,n->...k", mid, w)


@dataclass(frozen=True)
class RotationResponse:
    """Steady response to a rotating field ``R_{Omega t} u_trans`` (measured).

    Attributes
    ----------
    rates : (M,) array [rad/s]
        Rotation rates, sorted, both signs, ``|rates| <= follow_rate``.
    radius : (M,) array [m]
        Radius of the circle described by the centroid (stroboscopic chords).
    lag : (M,) array [rad]
        Direction of motion minus field direction (minus ``heading_offset``) in steady state.
    arc_speed : (M,) array [m/s]
        ``radius * |rate|``.
    max_rate : float [rad/s]
        Step-out rate: the largest rate (positive direction) the body still follows.
    follow_rate : float [rad/s]
        ``follow_safety * max_rate``: the largest rate used by planners and controllers.
    """

    rates: np.ndarray
    radius: np.ndarray
    lag: np.ndarray
    arc_speed: np.ndarray
    max_rate: float
    max_rate_cw: float
    follow_rate: float

    def curvature(self) -> np.ndarray:
        """Signed curvature ``sign(rate) / radius`` [1/m] of the table rows."""
        return np.sign(self.rates) / self.radius


class Characterization:
    """Measured planning data of one swimmer under ``B0 (1, ratio sin wt)``.

    Use :func:`characterize` (cached) rather than the constructor.

    Parameters
    ----------
    swimmer : Swimmer
        A single swimmer (the planner's model).
    b0 : float
        Field amplitude [T].
    omega : float
        Angular frequency [rad/s].
    ratio : float
        Oscillating over constant amplitude (1 in the paper).
    method : Dop853, Dopri5 or Scipy
        Integrator for the measurements and predictions (default compiled Dop853 at
        rtol 1e-10); the batched tables always use a compiled method.
    n_phase : int
        Phases per period of the transient table.
    settle_periods : int
        Periods simulated after a switch before the offset is read (the residual change over the
        last period is recorded in ``transient_residual``).
    follow_safety : float
        ``follow_rate = follow_safety * max_rate`` (0 < safety <= 1).
    table_max_angle : float
        Turns up to this angle [rad] are interpolated from the table; larger turns (where the
        swimmer turns one way or the other depending on the phase, a discontinuous dependence)
        are measured exactly at their phase.
    """

    def __init__(self, swimmer: Swimmer, b0: float, omega: float, *, ratio: float = 1.0,
                 method: Dopri5 | Scipy | None = None, n_phase: int = 32, settle_periods: int = 8,
                 follow_safety: float = 0.5, table_max_angle: float = 2 * math.pi / 3,
                 angle_step: float = math.pi / 24):
        if not isinstance(swimmer, Swimmer) or swimmer.batch_shape:
            raise ValueError("swimmer must be a single Swimmer (batch_shape ())")
        for name, v in (("b0", b0), ("omega", omega)):
            if not (math.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f"{name} = {v!r} is outside the allowed range (0, inf)")
        if not (0 < follow_safety <= 1):
            raise ValueError(f"follow_safety = {follow_safety!r} is outside the allowed range "
                             "(0, 1]")
        if int(n_phase) < 4:
            raise ValueError(f"n_phase = {n_phase!r} is outside the allowed range >= 4")
        if int(settle_periods) < 2:
            raise ValueError(f"settle_periods = {settle_periods!r} is outside the allowed "
                             "range >= 2")
        self.swimmer = swimmer
        self.b0 = float(b0)
        self.omega = float(omega)
        self.ratio = float(ratio)
        self.period = 2 * math.pi / self.omega
        self.method = method if method is not None else DEFAULT_METHOD
        # simulate_batch runs compiled methods only: a Scipy method is used for the single
        # simulations (limit cycle, exact transients, predictions) and the compiled default for
        # the batched tables
        self.batch_method = self.method if isinstance(self.method, Dopri5) else DEFAULT_METHOD
        self.n_phase = int(n_phase)
        self.settle_periods = int(settle_periods)
        self.follow_safety = float(follow_safety)
        self.table_max_angle = float(table_max_angle)
        self.angle_step = float(angle_step)
        self.u = classic(self.b0, self.omega, self.ratio)
        self._rows: dict[int, np.ndarray] = {}
        self._exact: dict[tuple, np.ndarray] = {}
        self._rotation: RotationResponse | None = None
        self.transient_residual = 0.0
        self._measure_limit_cycle()

    # ------------------------------------------------------------------ helpers
    def centroid(self, q) -> np.ndarray:
        """Centroid ``(..., 2)`` [m] of states ``(..., N+2)``."""
        return _centroid(np.asarray(q, dtype=float), self.swimmer.lengths)

    def field(self, angle: float = 0.0) -> FieldProgram:
        """The translation input turned by ``angle`` [rad]: ``R_angle u_trans(t)``."""
        return self.u.rotated(angle) if angle else self.u

    def phase(self, t) -> np.ndarray | float:
        """Phase ``(t mod T) / T`` in ``[0, 1)`` of the oscillation at global time ``t``."""
        p = np.mod(np.asarray(t, dtype=float) / self.period, 1.0)
        return float(p) if np.ndim(p) == 0 else p

    def wiggle(self, t, angle: float = 0.0) -> np.ndarray:
        """Centroid minus guide point on the limit cycle at time ``t`` for a field turned by
        ``angle``: ``R_angle w(phase)``, shape ``(..., 2)`` [m]."""
        ph = np.asarray(self.phase(t)) * self._nw
        w = np.stack([np.interp(ph, np.arange(self._nw + 1), self._wig[:, k]) for k in (0, 1)],
                     axis=-1)
        return w @ rot(angle).T

    def straight_state(self, centroid, heading: float) -> np.ndarray:
        """A straight swimmer with all links at ``heading`` [rad] and its centroid at
        ``centroid`` [m]: state ``(N+2,)``."""
        n = self.swimmer.n_links
        q = np.zeros(n + 2)
        q[2:] = heading
        q[:2] = np.asarray(centroid, dtype=float) - self.centroid(q)
        return q

    def cycle_state(self, centroid, angle: float) -> np.ndarray:
        """The limit-cycle state at phase 0 for a field turned by ``angle``, centroid at
        ``centroid`` [m] (the swimmer after it has settled; t must be a multiple of T)."""
        q = self._q_cycle.copy()
        q[2:] += angle
        q[:2] = 0.0
        q[:2] = np.asarray(centroid, dtype=float) - self.centroid(q)
        return q

    # ------------------------------------------------------------------ limit cycle
    def _measure_limit_cycle(self) -> None:
        sw, T = self.swimmer, self.period
        n_warm = 40
        q0 = np.zeros(sw.n_state)
        tr = simulate(sw, self.u, (0.0, n_warm * T), q0, method=self.method,
                      save_at=np.arange(n_warm + 1) * T)
        th = tr.q[:, 2:]
        dth = np.abs(np.diff(th, axis=0)).max(axis=1)
        if not dth[-1] < 1e-8:
            raise ValueError(
                f"the swimmer does not settle on a limit cycle under {self.u.label} within "
                f"{n_warm} periods (last change {dth[-1]:.3g} rad per period); planning needs "
                "a stable limit cycle"
            )
        # contraction per period (dominant Floquet multiplier) from the geometric decay
        good = (dth[1:] > 1e-9) & (dth[:-1] > 1e-9)
        ratios = dth[1:][good] / dth[:-1][good]
        self.multiplier = float(np.median(ratios[-5:])) if ratios.size else 0.0
        self.startup_periods = int(np.argmax(dth < 1e-6)) + 1
        q = tr.q[-1].copy()
        q[:2] = 0.0
        self._q_cycle = q
        self._nw = 256
        ts = np.linspace(0.0, T, self._nw + 1)
        one = simulate(sw, self.u, (0.0, T), q, method=self.method, save_at=ts)
        c = self.centroid(one.q)
        vvec = (c[-1] - c[0]) / T
        self.velocity = vvec
        self.speed = float(np.hypot(*vvec))
        if not self.speed * T > 1e-9 * float(sw.total_length):
            raise ValueError(
                f"the swimmer does not translate under the translation input (steady "
                f"displacement {self.speed * T:.3g} m per period, below 1e-9 body lengths); "
                "nothing can be planned"
            )
        self.heading_offset = float(math.atan2(vvec[1], vvec[0]))
        w = c - c[0] - np.outer(ts, vvec)
        w -= w[:-1].mean(axis=0)
        # express the wiggle in the frame of the motion direction rotated back to the field frame
        self._wig = w
        self.wiggle_amplitude = float(np.hypot(*w.T).max())
        self.cycle_theta = one.q[:, 2:]

    # ------------------------------------------------------------------ transients
    def _angle_index(self, a: float) -> int:
        return int(round(a / self.angle_step))

    def _row(self, k: int) -> np.ndarray:
        """Transient offsets ``(n_phase, 2)`` for the grid angle ``k * angle_step``."""
        if k not in self._rows:
            a = k * self.angle_step
            self._rows[k] = self._measure_batch(np.full(self.n_phase, a),
                                                np.arange(self.n_phase) / self.n_phase)
        return self._rows[k]

    def _measure_batch(self, angles: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """Switch from ``u`` to ``R_a u`` at ``t = p T`` on the limit cycle; offsets (B, 2)."""
        T, N = self.period, self.settle_periods
        t_end = (N + 1) * T
        fields = [switched([self.u, self.u.rotated(float(a))], [-math.inf, float(p) * T,
                                                                  math.inf])
                  for a, p in zip(angles, phases, strict=True)]
        bt = simulate_batch(self.swimmer, fields, (0.0, t_end), self._q_cycle,
                            method=self.batch_method, save_at=np.array([0.0, t_end - T, t_end]))
        c = self.centroid(bt.q)  # (B, 3, 2)
        g0 = c[0, 0] - self._wig[0]
        out = np.empty((len(angles), 2))
        resid = 0.0
        for i, (a, p) in enumerate(zip(angles, phases, strict=True)):
            s = p * T
            chi = a + self.heading_offset
            e = np.array([math.cos(chi), math.sin(chi)])
            gs = g0 + self.velocity * s
            wig_end = self._wig[0] @ rot(a).T
            d_end = c[i, 2] - wig_end - gs - self.speed * (t_end - s) * e
            d_prev = c[i, 1] - wig_end - gs - self.speed * (t_end - T - s) * e
            out[i] = rot(-chi) @ d_end
            resid = max(resid, float(np.hypot(*(d_end - d_prev))))
        self.transient_residual = max(self.transient_residual, resid)
        return out

    def transient(self, angle: float, phase: float, *, exact: bool = False) -> np.ndarray:
        """Offset ``(along, cross)`` [m] of the settled guide point after the field turns by
        ``angle`` [rad] at oscillation phase ``phase`` (in [0, 1)), relative to an instant turn,
        in the frame of the new direction of motion.

        Interpolated (bilinear, periodic in phase) from the measured table for
        ``|angle| <= table_max_angle``; measured exactly at ``(angle, phase)`` otherwise or with
        ``exact=True``. The swimmer is assumed on its limit cycle before the switch.
        """
        a = float(wrap_angle(angle))
        p = float(np.mod(phase, 1.0))
        if exact or abs(a) > self.table_max_angle:
            key = (round(a, 12), round(p, 12))
            if key not in self._exact:
                self._exact[key] = self._measure_batch(np.array([a]), np.array([p]))[0]
            return self._exact[key].copy()
        x = a / self.angle_step
        k0 = math.floor(x)
        fa = x - k0
        y = p * self.n_phase
        j0 = math.floor(y) % self.n_phase
        j1 = (j0 + 1) % self.n_phase
        fp = y - math.floor(y)
        out = np.zeros(2)
        for k, wa in ((k0, 1.0 - fa), (k0 + 1, fa)):
            if wa == 0.0:
                continue
            r = self._row(k)
            out += wa * ((1.0 - fp) * r[j0] + fp * r[j1])
        return out

    def transient_from_state(self, q, t_switch: float, angle: float) -> tuple[np.ndarray, dict]:
        """Measure the settling of an arbitrary state under ``R_angle u_trans`` from
        ``t_switch``.

        Returns
        -------
        offset : (2,) array [m]
            ``(along, cross)`` of the settled guide point relative to the centroid at
            ``t_switch`` minus ``v (t - t_switch)`` along the new direction of motion, in that
            direction's frame.
        info : dict
            ``q_end``, ``t_end`` of the simulation.
        """
        T = self.period
        t_end = (math.floor(t_switch / T + 1e-9) + 1 + self.settle_periods) * T
        q = np.asarray(q, dtype=float)
        tr = simulate(self.swimmer, self.field(angle), (t_switch, t_end), q,
                      method=self.method, save_at=np.array([t_switch, t_end]))
        chi = angle + self.heading_offset
        e = np.array([math.cos(chi), math.sin(chi)])
        c0 = self.centroid(q)
        g_end = self.centroid(tr.q[-1]) - self._wig[0] @ rot(angle).T
        d = g_end - c0 - self.speed * (t_end - t_switch) * e
        return rot(-chi) @ d, {"q_end": tr.q[-1], "t_end": t_end}

    def transient_table(self, angles=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The measured table: ``(angles (A,), phases (P,), offsets (A, P, 2))`` [rad, -, m]."""
        if angles is None:
            n = int(math.floor(self.table_max_angle / self.angle_step))
            ks = list(range(-n, n + 1))
        else:
            ks = sorted({self._angle_index(float(a)) for a in np.atleast_1d(angles)})
        missing = [k for k in ks if k not in self._rows]
        if missing:
            ang = np.repeat(np.array(missing) * self.angle_step, self.n_phase)
            ph = np.tile(np.arange(self.n_phase) / self.n_phase, len(missing))
            vals = self._measure_batch(ang, ph).reshape(len(missing), self.n_phase, 2)
            for k, v in zip(missing, vals, strict=True):
                self._rows[k] = v
        return (np.array(ks) * self.angle_step, np.arange(self.n_phase) / self.n_phase,
                np.stack([self._rows[k] for k in ks]))

    # ------------------------------------------------------------------ rotating fields
    def _follows(self, rates: np.ndarray, periods: int = 40) -> np.ndarray:
        """Whether the body follows ``R_{rate t} u`` (mean body rate within 2 % of ``rate``)."""
        T = self.period
        n_sub = 16
        ts = np.linspace(0.0, periods * T, periods * n_sub + 1)
        fields = [self.u.rotating(float(r)) for r in rates]
        # a sample that fails (a nonlocal swimmer stepping out can fold beyond its model's
        # range) does not follow: its states are NaN
        bt = simulate_batch(self.swimmer, fields, (0.0, periods * T), self._q_cycle,
                            method=self.batch_method, save_at=ts, on_failure="nan")
        th = np.unwrap(bt.q[:, :, 2], axis=1)
        h = len(ts) // 2
        body = (th[:, -1] - th[:, h]) / (ts[-1] - ts[h])
        return np.abs(body - rates) <= 0.02 * np.abs(rates)  # False where NaN

    def _step_out(self, sign: float) -> float:
        scan = sign * self.omega * 0.02 * 1.3 ** np.arange(20)
        ok = self._follows(scan)
        if ok.all():
            return float(abs(scan[-1]))
        k = int(np.argmax(~ok))
        if k == 0:
            raise ValueError(
                f"the swimmer does not follow a field rotating at {abs(scan[0]):.3g} rad/s; "
                "arcs and turns cannot be planned for it"
            )
        lo, hi = abs(scan[k - 1]), abs(scan[k])
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            if self._follows(np.array([sign * mid]))[0]:
                lo = mid
            else:
                hi = mid
        return float(lo)

    @property
    def rotation(self) -> RotationResponse:
        """The measured :class:`RotationResponse` (computed on first use)."""
        if self._rotation is None:
            self._rotation = self._measure_rotation()
        return self._rotation

    def _measure_rotation(self, n_rates: int = 16, periods: int = 30,
                          n_sub: int = 32) -> RotationResponse:
        T = self.period
        max_ccw = self._step_out(1.0)
        max_cw = self._step_out(-1.0)
        follow = self.follow_safety * min(max_ccw, max_cw)
        pos = follow * np.arange(1, n_rates + 1) / n_rates
        rates = np.concatenate([-pos[::-1], pos])
        fields = [self.u.rotating(float(r)) for r in rates]
        k0 = periods - 10
        ts = np.linspace(k0 * T, periods * T, 10 * n_sub + 1)
        bt = simulate_batch(self.swimmer, fields, (0.0, periods * T), self._q_cycle,
                            method=self.batch_method, save_at=np.concatenate([[0.0], ts]))
        c = self.centroid(bt.q[:, 1:])  # (B, M, 2)
        # all stroboscopic circles (one per phase) share the centre: fit it to phase 0
        strobe = c[:, ::n_sub]
        radius = np.empty(len(rates))
        lag = np.empty(len(rates))
        for i, r in enumerate(rates):
            z = strobe[i]
            A = np.column_stack([2 * z, np.ones(len(z))])
            sol = np.linalg.lstsq(A, (z**2).sum(axis=1), rcond=None)[0]
            centre = sol[:2]
            # period-averaged centroid (trapezoid over one period) and its tangent direction
            w = np.ones(n_sub + 1)
            w[[0, -1]] = 0.5
            w /= n_sub
            cbar = np.stack([np.convolve(c[i, :, k], w, mode="valid") for k in (0, 1)], -1)
            tm = ts[n_sub // 2: len(ts) - n_sub // 2]
            rel = cbar - centre
            # radius of the path itself, averaged over all phases (the period average of a
            # circular motion lies inside the circle, by sinc(rate T / 2))
            radius[i] = float(np.hypot(*(c[i] - centre).T).mean())
            tang = np.arctan2(rel[:, 1], rel[:, 0]) + math.copysign(math.pi / 2, r)
            dev = tang - (r * tm + self.heading_offset)
            lag[i] = float(np.angle(np.exp(1j * dev).mean()))
        return RotationResponse(
            rates=rates, radius=radius, lag=lag, arc_speed=radius * np.abs(rates),
            max_rate=max_ccw, max_rate_cw=max_cw, follow_rate=follow,
        )

    @property
    def max_rate(self) -> float:
        """Step-out rotation rate [rad/s] (the smaller of both directions)."""
        r = self.rotation
        return min(r.max_rate, r.max_rate_cw)

    @property
    def follow_rate(self) -> float:
        """Largest field rotation rate [rad/s] the planners and controllers use."""
        return self.rotation.follow_rate

    @property
    def min_radius(self) -> float:
        """Smallest turn radius [m] the swimmer follows (rotation rates up to
        ``follow_rate``, both directions)."""
        r = self.rotation
        ccw = r.radius[r.rates > 0].min()
        cw = r.radius[r.rates < 0].min()
        return float(max(ccw, cw))

    @property
    def kinematic_min_radius(self) -> float:
        """``v / max_rate`` [m]: the estimate from the steady speed and the step-out rate."""
        return self.speed / self.max_rate

    def _interp(self, name: str):
        """Monotone cubic (PCHIP) interpolants of the rotation table, with the exact values at
        rate 0 (curvature 0, lag 0, straight speed)."""
        cache = self.__dict__.setdefault("_interp_cache", {})
        if name not in cache:
            r = self.rotation
            n = len(r.rates) // 2
            rates = np.concatenate([r.rates[:n], [0.0], r.rates[n:]])
            curv = np.concatenate([r.curvature()[:n], [0.0], r.curvature()[n:]])
            if name == "rate_of_curvature":
                order = np.argsort(curv)
                cache[name] = PchipInterpolator(curv[order], rates[order], extrapolate=False)
            elif name == "curvature_of_rate":
                cache[name] = PchipInterpolator(rates, curv, extrapolate=False)
            elif name == "lag":
                cache[name] = PchipInterpolator(
                    rates, np.concatenate([r.lag[:n], [0.0], r.lag[n:]]), extrapolate=False)
            elif name == "speed":
                cache[name] = PchipInterpolator(
                    rates, np.concatenate([r.arc_speed[:n], [self.speed], r.arc_speed[n:]]),
                    extrapolate=False)
        return cache[name]

    def _check_rate(self, rate: float) -> float:
        w = float(rate)
        if not abs(w) <= self.follow_rate * (1 + 1e-9):
            raise ValueError(
                f"rate = {rate!r} rad/s is outside the allowed range |rate| <= "
                f"{self.follow_rate:.4g} rad/s (the swimmer steps out at {self.max_rate:.4g} "
                "rad/s)"
            )
        return float(np.clip(w, -self.follow_rate, self.follow_rate))

    def rate_for_curvature(self, curvature: float) -> float:
        """Field rotation rate [rad/s] whose steady circle has the signed ``curvature``
        [1/m] (> 0 counter-clockwise), from the measured table (monotone cubic interpolation
        in curvature; nominally ``speed * curvature``).

        Raises
        ------
        ValueError
            If the radius ``1/|curvature|`` is below :attr:`min_radius`.
        """
        k = float(curvature)
        if k == 0.0:
            return 0.0
        r = self.rotation
        kmax = r.curvature()
        lo, hi = float(kmax.min()), float(kmax.max())
        if not (lo * (1 + 1e-9) <= k <= hi * (1 + 1e-9)):
            raise ValueError(
                f"turn radius {1 / abs(k):.6g} m is below what the swimmer can follow: the "
                f"allowed range is radius >= {self.min_radius:.6g} m (rotation rates up to "
                f"{r.follow_rate:.4g} rad/s, step-out at {self.max_rate:.4g} rad/s)"
            )
        return float(self._interp("rate_of_curvature")(np.clip(k, lo, hi)))

    def lag_for_rate(self, rate: float) -> float:
        """Steady lag [rad] of the direction of motion behind a field rotating at ``rate``
        [rad/s] (phase-averaged; negative for counter-clockwise rotation)."""
        return float(self._interp("lag")(self._check_rate(rate)))

    def radius_for_rate(self, rate: float) -> float:
        """Radius [m] of the steady circle for a field rotating at ``rate`` [rad/s] (inf for
        0)."""
        w = self._check_rate(rate)
        if w == 0.0:
            return math.inf
        return float(1.0 / abs(self._interp("curvature_of_rate")(w)))

    def speed_for_rate(self, rate: float) -> float:
        """Steady speed [m/s] of the centroid along its circle for a field rotating at
        ``rate`` (``speed`` for 0)."""
        return float(self._interp("speed")(self._check_rate(rate)))

    # ------------------------------------------------------------------ output
    def to_dict(self, rotation: bool = True) -> dict:
        """JSON-able summary (SI)."""
        out: dict[str, Any] = {
            "b0_T": self.b0,
            "omega_rad_s": self.omega,
            "period_s": self.period,
            "speed_m_s": self.speed,
            "displacement_per_period_m": self.speed * self.period,
            "heading_offset_rad": self.heading_offset,
            "floquet_multiplier": self.multiplier,
            "startup_periods": self.startup_periods,
            "wiggle_amplitude_m": self.wiggle_amplitude,
            "settle_periods": self.settle_periods,
            "transient_residual_m": self.transient_residual,
        }
        for a in (math.pi / 2, -math.pi / 2):
            ph = np.arange(8) / 8
            vals = np.array([self.transient(a, p) for p in ph])
            out[f"transient_{'ccw' if a > 0 else 'cw'}_90deg_m"] = {
                "phases": ph.tolist(), "along": vals[:, 0].tolist(),
                "cross": vals[:, 1].tolist(),
            }
        if rotation:
            r = self.rotation
            out.update({
                "max_rate_rad_s": self.max_rate,
                "follow_rate_rad_s": self.follow_rate,
                "min_radius_m": self.min_radius,
                "kinematic_min_radius_m": self.kinematic_min_radius,
                "rotation_rates_rad_s": r.rates.tolist(),
                "rotation_radius_m": r.radius.tolist(),
                "rotation_lag_rad": r.lag.tolist(),
            })
        return out


def characterize(swimmer: Swimmer, b0: float, omega: float, **kwargs) -> Characterization:
    """The (cached) :class:`Characterization` of ``swimmer`` under ``B0 (1, sin wt)``.

    The cache key is the swimmer's parameters, the forcing and the keyword options, so the
    measurements run once per process for each model.
    """
    key = (repr(sorted(swimmer.to_dict().items())), float(b0), float(omega),
           repr(sorted(kwargs.items())))
    ch = _CACHE.get(key)
    if ch is None:
        ch = Characterization(swimmer, b0, omega, **kwargs)
        _CACHE[key] = ch
    return ch
