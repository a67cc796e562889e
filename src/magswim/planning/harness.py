"""Simulation harness: open and closed loop against a "true" swimmer that differs from the model.

The :class:`Plant` is the world the plan or controller meets: a swimmer whose magnetisation
ratio, magneto-viscous number or drag differ from the planner's model, coils whose field is
scaled by ``field_gain`` and turned by ``field_rotation`` (a calibration error), a uniform
background flow ``drift`` [m/s], and a camera with Gaussian position noise ``noise_std`` [m] and a
latency ``delay`` [s].

Drift: in resistive-force theory a uniform flow ``U`` only adds ``U`` to the velocity of every
point of a force- and torque-free body (drag depends on the velocity relative to the fluid, and
a uniform relative velocity shift changes neither the force nor the torque balance), and the
angle dynamics do not depend on position. The harness therefore integrates the core model
(which has no flow term) and adds the drift displacement ``U (t - t0)`` to ``x, y``; this is
exact, not an approximation.

:func:`run_closed_loop` runs the controller at a fixed control period (default ``T/4``, see
:mod:`magswim.planning.control`): each step measures the delayed, noisy centroid, calls
``controller.update`` and integrates the true swimmer under the commanded field (held for the
step) with the compiled integrator. :func:`run_open_loop` plays a plan's field schedule on the
plant. Both return a :class:`TrackingResult` with the same metrics as the plans.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..fields.program import FieldProgram, zero
from ..model.swimmer import Swimmer
from ..presets import PAPER, paper_swimmer
from ..simulate.api import simulate
from ._geometry import ReferencePath
from .characterize import Characterization
from .control import FieldCommand, LOSController
from .planner import Plan, TrackingMetrics, _plain, default_character, tracking_metrics

__all__ = [
    "Plant",
    "TrackingResult",
    "TrackingComparison",
    "run_open_loop",
    "run_closed_loop",
    "compare_loops",
]


@dataclass(frozen=True, eq=False)
class Plant:
    """The "true" world (see module docstring). SI units.

    Attributes
    ----------
    swimmer : Swimmer
    field_gain : float
        True over commanded field amplitude (> 0).
    field_rotation : float
        Angle [rad] by which the true field is turned from the commanded one.
    drift : (2,) tuple [m/s]
        Uniform background flow.
    noise_std : float
        Standard deviation [m] of the position measurement noise per axis.
    delay : float
        Measurement latency [s].
    seed : int
        Seed of the noise generator.
    """

    swimmer: Swimmer
    field_gain: float = 1.0
    field_rotation: float = 0.0
    drift: tuple = (0.0, 0.0)
    noise_std: float = 0.0
    delay: float = 0.0
    seed: int = 0
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.swimmer, Swimmer) or self.swimmer.batch_shape:
            raise ValueError("swimmer must be a single Swimmer")
        checks = (("field_gain", self.field_gain, 0.0, False),
                  ("noise_std", self.noise_std, 0.0, True), ("delay", self.delay, 0.0, True))
        for name, v, lo, closed in checks:
            v = float(v)
            ok = math.isfinite(v) and (v >= lo if closed else v > lo)
            if not ok:
                raise ValueError(f"{name} = {v!r} is outside the allowed range "
                                 f"{'[' if closed else '('}{lo:g}, inf)")
        d = np.asarray(self.drift, dtype=float)
        if d.shape != (2,) or not np.all(np.isfinite(d)):
            raise ValueError(f"drift = {self.drift!r} must be a finite (2,) velocity in m/s")
        if not math.isfinite(float(self.field_rotation)):
            raise ValueError(f"field_rotation = {self.field_rotation!r} rad must be finite")

    @classmethod
    def nominal(cls, swimmer: Swimmer | None = None) -> Plant:
        """No mismatch, no drift, perfect measurements (the planner's own world)."""
        return cls(swimmer if swimmer is not None else paper_swimmer(), description="nominal")

    @classmethod
    def mismatched(cls, **overrides) -> Plant:
        """The default mismatch scenario against the paper's model:

        * swimmer: ``c2/c1 = 1.7`` (model 2), ``Mn_1 = 0.09`` (model 0.1), ``xi_t/xi_n = 0.55``
          (model 0.5);
        * coils: field 5 % weak, axes turned by 3 deg;
        * drift (30, -20) um/s (about 6 % of the speed), noise 10 um, latency 0.1 s.
        """
        kw: dict[str, Any] = dict(
            swimmer=paper_swimmer(magnetoviscous=0.09, magnetization_ratio=1.7,
                                  drag_ratio=0.55),
            field_gain=0.95, field_rotation=math.radians(3.0), drift=(30e-6, -20e-6),
            noise_std=10e-6, delay=0.1, seed=1,
            description="c2/c1 1.7, Mn 0.09, drag ratio 0.55, field x0.95 turned 3 deg, "
                        "drift (30, -20) um/s, noise 10 um, delay 0.1 s",
        )
        kw.update(overrides)
        return cls(**kw)

    def true_field(self, program):
        """The field the swimmer feels for a commanded program."""
        f = program.rotated(self.field_rotation) if self.field_rotation else program
        return f * self.field_gain if self.field_gain != 1.0 else f

    def to_dict(self) -> dict:
        return {
            "swimmer": self.swimmer.to_dict(),
            "magnetization_ratio": float(self.swimmer.m_t[1] / self.swimmer.m_t[0]),
            "drag_ratio": float(self.swimmer.xi_t[0] / self.swimmer.xi_n[0]),
            "magnetoviscous": float(np.asarray(self.swimmer.groups(PAPER.b0, PAPER.omega)
                                               .magnetoviscous_t)[0]),
            "field_gain": self.field_gain, "field_rotation_rad": float(self.field_rotation),
            "drift_m_s": list(map(float, self.drift)), "noise_std_m": self.noise_std,
            "delay_s": self.delay, "seed": self.seed, "description": self.description,
        }


@dataclass(eq=False)
class TrackingResult:
    """A simulated run on a plant.

    Attributes
    ----------
    mode : ``"open"`` or ``"closed"``
    t : (M,) array [s]
    q : (M, N+2) array
        True states (drift included) [m, rad].
    centroid : (M, 2) array [m]
    reference : ReferencePath
    metrics : TrackingMetrics
    plant : Plant
    commands : (K, 4) array
        ``t, heading, amplitude, omega`` of each control step (closed loop).
    measurements : (K, 2) array [m]
    control_period : float or None [s]
    update_time_max, update_time_mean : float [s]
        Wall time of ``controller.update``.
    done : bool
        The controller reached the end (closed loop) / the schedule ran out (open loop).
    """

    mode: str
    t: np.ndarray
    q: np.ndarray
    centroid: np.ndarray
    reference: ReferencePath
    metrics: TrackingMetrics
    plant: Plant
    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    measurements: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    control_period: float | None = None
    update_time_max: float = 0.0
    update_time_mean: float = 0.0
    done: bool = True
    controller: dict = field(default_factory=dict)
    field: FieldProgram | None = None

    def to_dict(self, include_trajectory: bool = False) -> dict:
        out = {
            "mode": self.mode,
            "metrics": self.metrics.to_dict(),
            "reference": self.reference.to_dict(),
            "plant": {k: v for k, v in self.plant.to_dict().items() if k != "swimmer"},
            "control_period_s": self.control_period,
            "n_steps": int(len(self.commands)),
            "update_time_max_s": self.update_time_max,
            "update_time_mean_s": self.update_time_mean,
            "done": bool(self.done),
            "controller": _plain(self.controller),
        }
        if include_trajectory:
            out["trajectory"] = {"t_s": self.t.tolist(), "centroid_m": self.centroid.tolist()}
        return out


@dataclass(eq=False)
class TrackingComparison:
    """Open loop and closed loop on the same plant and reference."""

    open: TrackingResult
    closed: TrackingResult
    plan: Plan | None = None

    @property
    def improvement(self) -> dict:
        """Open-loop over closed-loop error ratios (> 1: closed loop is better)."""
        o, c = self.open.metrics, self.closed.metrics
        return {
            "max_cross_track": o.max_cross_track / max(c.max_cross_track, 1e-300),
            "rms_cross_track": o.rms_cross_track / max(c.rms_cross_track, 1e-300),
            "arrival_error": o.arrival_error / max(c.arrival_error, 1e-300),
        }

    def to_dict(self, include_trajectory: bool = False) -> dict:
        return {"open_loop": self.open.to_dict(include_trajectory),
                "closed_loop": self.closed.to_dict(include_trajectory),
                "improvement": self.improvement}


def _centroid(q: np.ndarray, swimmer: Swimmer) -> np.ndarray:
    from .characterize import _centroid as c

    return c(q, swimmer.lengths)


def run_open_loop(plan: Plan, plant: Plant, *, points_per_period: int = 50) -> TrackingResult:
    """Play ``plan``'s field schedule on ``plant`` from the plan's initial state."""
    ch = plan.character
    t0, t1 = plan.t_span
    T = ch.period
    n = max(2, int(math.ceil((t1 - t0) / T * points_per_period)) + 1)
    ts = np.union1d(np.linspace(t0, t1, n), plan.schedule.times)
    tr = simulate(plant.swimmer, plant.true_field(plan.field), (t0, t1), plan.q0,
                  method=ch.method, save_at=ts)
    q = tr.q.copy()
    q[:, :2] += np.outer(tr.t - t0, np.asarray(plant.drift, dtype=float))
    c = _centroid(q, plant.swimmer)
    sw_pts = None
    if plan.reference.kind == "polyline" and len(plan.schedule.times) > 2:
        sw_pts = c[np.searchsorted(tr.t, plan.switch_times)]
    m = tracking_metrics(plan.reference, tr.t, c, switch_points=sw_pts)
    return TrackingResult("open", tr.t, q, c, plan.reference, m, plant,
                          field=plant.true_field(plan.field))


def run_closed_loop(reference: ReferencePath | np.ndarray, plant: Plant, *,
                    character: Characterization | None = None,
                    controller: LOSController | None = None, q0=None, t0: float = 0.0,
                    control_period: float | None = None, t_max: float | None = None,
                    substeps: int = 8, **controller_kwargs) -> TrackingResult:
    """Run ``controller`` against ``plant`` until it reports ``done`` or ``t_max``.

    Parameters
    ----------
    reference : ReferencePath or (K, 2) array [m]
    plant : Plant
    character : Characterization, optional
        The planner's model (default: the paper's swimmer); sets the controller's defaults.
    controller : LOSController, optional
        Default ``LOSController.from_character(reference, character, **controller_kwargs)``.
    q0 : (N+2,) array, optional
        Initial true state; default a straight swimmer at the start along the first leg.
    control_period : float, optional
        [s], default ``T / 4``.
    t_max : float, optional
        Time limit [s]; default twice the nominal time ``length / speed`` plus 10 periods.
    substeps : int
        Saved states per control step (for the metrics).
    """
    ch = default_character() if character is None else character
    ref = reference if isinstance(reference, ReferencePath) else ReferencePath.polyline(reference)
    T = ch.period
    dt = T / 4 if control_period is None else float(control_period)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"control_period = {control_period!r} s is outside the allowed range "
                         "(0, inf) s")
    ctl = controller if controller is not None else LOSController.from_character(
        ref, ch, **controller_kwargs)
    ctl.reset()
    seg0 = ref.segments[0]
    q = ch.straight_state(ref.start, seg0.heading - ch.heading_offset) if q0 is None else \
        np.asarray(q0, dtype=float).copy()
    if t_max is None:
        t_max = t0 + 2 * ref.length / ch.speed + 10 * T
    drift = np.asarray(plant.drift, dtype=float)
    rng = np.random.default_rng(plant.seed)
    sw = plant.swimmer
    ts_all = [np.array([t0])]
    qs_all = [q[None].copy()]
    hist_t = [t0]
    c0 = _centroid(q, sw)
    hist_c = [c0.copy()]
    cmds = []
    meas = []
    upd = []
    pieces: list[FieldProgram] = []
    t = float(t0)
    method = ch.method
    phase = 0.0
    omega_prev = None
    while t < t_max - 1e-12:
        # measurement: delayed, noisy centroid (drift included)
        tm = t - plant.delay
        if tm <= hist_t[0]:
            cm = hist_c[0]
        else:
            ht = np.asarray(hist_t)
            hc = np.asarray(hist_c)
            cm = np.array([np.interp(tm, ht, hc[:, 0]), np.interp(tm, ht, hc[:, 1])])
        if plant.noise_std:
            cm = cm + rng.normal(0.0, plant.noise_std, 2)
        tic = time.perf_counter()
        cmd: FieldCommand = ctl.update(t, (float(cm[0]), float(cm[1])))
        upd.append(time.perf_counter() - tic)
        cmds.append((t, cmd.heading, cmd.amplitude, cmd.omega))
        meas.append(cm)
        if ctl.done:
            break
        # keep the oscillation phase continuous if the frequency changes
        if omega_prev is not None and cmd.omega != omega_prev:
            phase += (omega_prev - cmd.omega) * t
        omega_prev = cmd.omega
        t1 = min(t + dt, t_max)
        save = np.linspace(t, t1, substeps + 1)
        prog = plant.true_field(cmd.field(phase=phase))
        pieces.append(prog.windowed(t, t1) if len(prog.terms) else prog)
        tr = simulate(sw, prog, (t, t1), q, method=method, save_at=save)
        q = tr.q[-1].copy()
        qq = tr.q[1:].copy()
        qq[:, :2] += np.outer(tr.t[1:] - t0, drift)
        ts_all.append(tr.t[1:])
        qs_all.append(qq)
        cc = _centroid(qq, sw)
        hist_t.extend(tr.t[1:].tolist())
        hist_c.extend(cc)
        t = t1
    tt = np.concatenate(ts_all)
    qall = np.concatenate(qs_all)
    c = _centroid(qall, sw)
    m = tracking_metrics(ref, tt, c)
    upd_a = np.asarray(upd)
    return TrackingResult(
        "closed", tt, qall, c, ref, m, plant, commands=np.asarray(cmds),
        measurements=np.asarray(meas), control_period=dt,
        update_time_max=float(upd_a.max()) if upd_a.size else 0.0,
        update_time_mean=float(upd_a.mean()) if upd_a.size else 0.0, done=bool(ctl.done),
        controller=ctl.to_dict(), field=_concat(pieces),
    )


def _concat(pieces: list[FieldProgram]) -> FieldProgram:
    """Sum of windowed command programs (no sample tables) in one concatenation."""
    rows = [p.terms for p in pieces if len(p.terms)]
    if not rows:
        return zero()
    if any(len(p.tables[0]) for p in pieces):
        out = zero()
        for p in pieces:
            out = out + p
        return out
    z = zero()
    return FieldProgram(np.concatenate(rows), *z.tables, f"closed-loop commands "
                        f"({len(pieces)} steps)")


def compare_loops(plan: Plan, plant: Plant, **closed_kwargs) -> TrackingComparison:
    """Open loop (``plan``'s schedule) and closed loop (LOS on ``plan.reference``) on the
    same ``plant`` from the plan's initial state."""
    o = run_open_loop(plan, plant)
    closed_kwargs.setdefault("q0", plan.q0)
    closed_kwargs.setdefault("t0", plan.schedule.t0)
    c = run_closed_loop(plan.reference, plant, character=plan.character, **closed_kwargs)
    return TrackingComparison(o, c, plan)
