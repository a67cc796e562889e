"""Lab figures: turning time against magnetisation (the paper's calibration figure)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..lab.calibration import TurningTest, turning_time  # noqa: E402

__all__ = ["plot_turning_time", "plot_run"]


def plot_turning_time(test: TurningTest | None = None, h_range: tuple[float, float] = (2e4, 3e5),
                      measured_h=None, measured_t=None, simulated=None):
    """Turning time [s] against magnetisation [A/m]: closed form, optional simulated points
    ``simulated = (h, t)`` and measured points ``(measured_h, measured_t)``. Returns a Figure."""
    test = test or TurningTest()
    h = np.geomspace(*h_range, 200)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    ax.plot(h, turning_time(h, test), "-", label=r"model $t = C/h$")
    if simulated is not None:
        ax.plot(simulated[0], simulated[1], "o", mfc="none", label="N-link simulation")
    if measured_h is not None and measured_t is not None:
        ax.plot(measured_h, measured_t, "s", color="tab:red", label="measured")
    ax.set_xlabel("magnetisation h [A/m]")
    ax.set_ylabel(f"time to turn from {np.degrees(test.psi0):.0f} to "
                  f"{np.degrees(test.psi_end):.0f} deg [s]")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"turning-time test: l = {test.length * 1e3:.3g} mm, B = {test.b * 1e3:.3g} mT, "
                 rf"$\xi_n$ = {test.xi_n:.3g} Pa s", fontsize=9)
    return fig


def plot_run(log, path=None):
    """A run record at a glance: the tracked path, the field and both coil currents against
    time, with the run's status, suspender pauses and events marked.

    Parameters
    ----------
    log : magswim.lab.record.RunLog
        A run read back with :func:`~magswim.lab.record.read_record`.
    path : str or Path, optional
        Write a PNG there.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = log.array("t")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), layout="constrained")
    ax = axes[0]
    if log.samples and any(s.get("pose") for s in log.samples):
        pose = log.array("pose")
        ok = ~np.isnan(pose[:, 0])
        ax.plot(pose[ok, 0] * 1e3, pose[ok, 1] * 1e3, ".-", ms=2, lw=0.8,
                label="tracked link-1 end")
        if ok.any():
            ax.plot(pose[ok, 0][0] * 1e3, pose[ok, 1][0] * 1e3, "go", label="start")
            ax.plot(pose[ok, 0][-1] * 1e3, pose[ok, 1][-1] * 1e3, "rs", label="end")
        ax.legend(fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.text(0.5, 0.5, "no tracked poses", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="path (camera)")
    B = log.array("B") if log.samples else np.zeros((0, 2))
    cur = log.array("I") if log.samples else np.zeros((0, 2))
    if B.ndim == 2 and B.shape[0]:
        axes[1].plot(t, B[:, 0] * 1e3, label="$B_x$")
        axes[1].plot(t, B[:, 1] * 1e3, "--", label="$B_y$")
    axes[1].set(xlabel="t [s]", ylabel="B [mT]", title="commanded field")
    if cur.ndim == 2 and cur.shape[0]:
        axes[2].plot(t, cur[:, 0], label="$I_x$")
        axes[2].plot(t, cur[:, 1], "--", label="$I_y$")
    axes[2].set(xlabel="t [s]", ylabel="I [A]", title="measured coil currents")
    for a in axes[1:]:
        paused = [s.get("state") == "paused" for s in log.samples]
        if any(paused):
            a.fill_between(t, 0, 1, where=paused, color="0.85", transform=a.get_xaxis_transform(),
                           label="paused (suspender)")
        for e in log.events:
            if e.get("kind") in ("status_fault", "suspend_abort", "tracking_lost"):
                a.axvline(e.get("t", 0.0), color="r", lw=0.8, alpha=0.6)
        a.legend(fontsize=8)
    fig.suptitle(f"run {log.run_id}: {log.status}" + (f" ({log.reason})" if log.reason else ""),
                 fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
