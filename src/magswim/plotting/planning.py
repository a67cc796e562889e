"""Plots of plans and tracking runs (matplotlib; consumes :mod:`magswim.planning` results).

* :func:`plot_plan` - reference path vs predicted centroid path, switching points, swimmer
  snapshots at their true positions and the field direction along the way, plus the field
  components against time.
* :func:`plot_tracking` - open and/or closed loop on a plant: paths and cross-track error.
* :func:`plot_characterization` - the measured transient offsets and rotating-field response.
* :func:`animate_plan` - MP4/GIF through :func:`magswim.plotting.trajectory.animate`.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.kinematics import link_points  # noqa: E402
from ..planning.characterize import Characterization  # noqa: E402
from ..planning.harness import TrackingComparison, TrackingResult  # noqa: E402
from ..planning.planner import Plan  # noqa: E402
from ..simulate.trajectory import Trajectory  # noqa: E402
from .trajectory import animate  # noqa: E402

__all__ = ["plot_plan", "plot_tracking", "plot_characterization", "animate_plan",
           "plan_trajectory"]

_MM = 1e3


def _draw_reference(ax, ref, **kw):
    P = getattr(ref, "samples", None)
    P = ref.points if P is None else P
    style = {"color": "0.55", "lw": 1.5, "ls": "--", "label": "reference"}
    style.update(kw)
    if len(P) == 1:
        ax.plot(P[0, 0] * _MM, P[0, 1] * _MM, "+", ms=12, color=style["color"],
                label=style["label"])
    else:
        ax.plot(P[:, 0] * _MM, P[:, 1] * _MM, **style)
    if ref.kind in ("polyline", "waypoints"):
        # above the paths drawn later (they would hide the corners otherwise)
        ax.plot(ref.corners[:, 0] * _MM, ref.corners[:, 1] * _MM, "s", ms=6, mfc="none",
                mew=1.5, color="0.2", label="corners", zorder=6)


def _draw_snapshots(ax, q, lengths, n, alpha=0.35):
    idx = np.linspace(0, len(q) - 1, max(1, n)).astype(int)
    for k, i in enumerate(idx):
        pts = link_points(q[i], lengths) * _MM
        ax.plot(pts[:, 0], pts[:, 1], "-", color="tab:purple", lw=2.0, alpha=alpha,
                solid_capstyle="round", label="swimmer" if k == 0 else None)
        ax.plot(pts[1:-1, 0], pts[1:-1, 1], "o", ms=2, color="k", alpha=alpha)


def plot_plan(plan: Plan, snapshots: int = 6, arrows: int = 16, title: str | None = None):
    """Reference vs predicted path, swimmer snapshots and field vectors of a :class:`Plan`.

    Parameters
    ----------
    plan : Plan
    snapshots : int
        Swimmer outlines drawn at evenly spaced times (true positions; the swimmer is long
        compared with small paths, so they are drawn translucent).
    arrows : int
        Field-direction arrows (constant component) along the predicted path.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    tr = plan.trajectory
    c = tr.centroid() * _MM
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.0, 8.5), constrained_layout=True,
                                  gridspec_kw={"height_ratios": [2.2, 1]})
    _draw_snapshots(ax, tr.q, tr.swimmer.lengths, snapshots)
    _draw_reference(ax, plan.reference)
    ax.plot(c[:, 0], c[:, 1], "-", color="tab:blue", lw=1.4, label="predicted centroid")
    ax.plot(c[0, 0], c[0, 1], "o", color="tab:green", label="start")
    ax.plot(c[-1, 0], c[-1, 1], "D", color="tab:red", ms=5, label="end")
    st = plan.switch_times
    if st.size:
        idx = np.searchsorted(tr.t, st)
        ax.plot(c[idx, 0], c[idx, 1], "x", color="tab:red", ms=8, mew=2,
                label="switching instants")
    if arrows:
        ta = np.linspace(plan.schedule.t0, plan.schedule.t_end, arrows + 2)[1:-1]
        ang = plan.schedule.angle_at(ta)
        pos = np.column_stack([np.interp(ta, tr.t, c[:, 0]), np.interp(ta, tr.t, c[:, 1])])
        span = max(np.ptp(c[:, 0]), np.ptp(c[:, 1]), 1.0)
        L = 0.08 * span
        ax.quiver(pos[:, 0], pos[:, 1], L * np.cos(ang), L * np.sin(ang), angles="xy",
                  scale_units="xy", scale=1, color="tab:orange", width=0.004,
                  label="field (constant part)")
    m = plan.metrics
    ax.set_title(title or (f"{plan.kind}: max cross-track {m.max_cross_track * _MM:.3f} mm, "
                           f"RMS {m.rms_cross_track * _MM:.3f} mm, arrival "
                           f"{m.arrival_error * _MM:.3f} mm, {m.total_time:.1f} s"), fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax2.plot(tr.t, tr.u[:, 0] * 1e3, lw=0.8, label="Bx")
    ax2.plot(tr.t, tr.u[:, 1] * 1e3, lw=0.8, label="By")
    for s in st:
        ax2.axvline(s, color="tab:red", lw=0.8, ls=":")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("field [mT]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, loc="upper right")
    return fig


def plot_tracking(result: TrackingResult | TrackingComparison, title: str | None = None):
    """Paths and cross-track error of a tracking run or an open/closed comparison.

    Returns
    -------
    matplotlib.figure.Figure
    """
    runs = [result.open, result.closed] if isinstance(result, TrackingComparison) else [result]
    colors = {"open": "tab:red", "closed": "tab:blue"}
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.0, 8.0), constrained_layout=True,
                                  gridspec_kw={"height_ratios": [2, 1]})
    _draw_reference(ax, runs[0].reference)
    for r in runs:
        col = colors.get(r.mode, "k")
        m = r.metrics
        lab = (f"{r.mode} loop: max {m.max_cross_track * _MM:.3f} mm, RMS "
               f"{m.rms_cross_track * _MM:.3f} mm, arrival {m.arrival_error * _MM:.3f} mm")
        ax.plot(r.centroid[:, 0] * _MM, r.centroid[:, 1] * _MM, "-", color=col, lw=1.3,
                label=lab)
        if len(r.measurements):
            ax.plot(r.measurements[:, 0] * _MM, r.measurements[:, 1] * _MM, ".", ms=2,
                    color=col, alpha=0.4)
        ax2.plot(r.t, r.reference.distance(r.centroid) * _MM, color=col, lw=1.0,
                 label=f"{r.mode} loop")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    import textwrap

    desc = runs[0].plant.description or "plant"
    ax.set_title(title or "\n".join(textwrap.wrap(f"tracking on the plant: {desc}", 90)),
                 fontsize=8)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("cross-track error [mm]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    return fig


def plot_characterization(character: Characterization, angles=(math.pi / 4, math.pi / 2)):
    """The measured transient offsets against the switching phase and the rotating-field
    response (radius and lag against the rotation rate). Returns a Figure."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10.0, 4.0), constrained_layout=True)
    ph = np.linspace(0, 1, 65)
    for a in angles:
        v = np.array([character.transient(a, p) for p in ph]) * _MM
        ax.plot(ph, v[:, 0], "-", label=f"along, turn {math.degrees(a):.0f} deg")
        ax.plot(ph, v[:, 1], "--", label=f"cross, turn {math.degrees(a):.0f} deg")
    ax.set_xlabel("phase of the switch (t mod T) / T")
    ax.set_ylabel("transient offset [mm]")
    ax.set_title(f"steady speed {character.speed * _MM:.4f} mm/s", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    r = character.rotation
    ax2.plot(r.rates, r.radius * _MM, "o-", ms=3, label="radius [mm]")
    ax2.plot(r.rates, np.degrees(r.lag) / 10, "s-", ms=3, label="lag [10 deg]")
    ax2.axvline(r.follow_rate, color="0.5", ls=":")
    ax2.axvline(-r.follow_rate, color="0.5", ls=":")
    ax2.set_xlabel("field rotation rate [rad/s]")
    ax2.set_title(f"min radius {character.min_radius * _MM:.3f} mm, step-out "
                  f"{character.max_rate:.3f} rad/s", fontsize=9)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    return fig


def plan_trajectory(obj: Plan | TrackingResult) -> Trajectory:
    """A :class:`~magswim.simulate.Trajectory` of a plan (predicted) or tracking run (true,
    drift included), for :func:`magswim.plotting.trajectory.animate`."""
    if isinstance(obj, Plan):
        return obj.trajectory
    if isinstance(obj, TrackingResult):
        f = obj.field
        assert f is not None  # run_open_loop / run_closed_loop record the field
        return Trajectory(t=obj.t, q=obj.q, u=f(obj.t), swimmer=obj.plant.swimmer, field=f,
                          info={"mode": obj.mode})
    raise ValueError(f"obj must be a Plan or a TrackingResult, got {type(obj).__name__}")


def animate_plan(obj: Plan | TrackingResult, path: str | Path, **kwargs) -> Path:
    """Animate a plan or a tracking run (``.mp4`` or ``.gif``) with
    :func:`magswim.plotting.trajectory.animate`; keyword arguments go to it."""
    return animate(plan_trajectory(obj), path, **kwargs)
