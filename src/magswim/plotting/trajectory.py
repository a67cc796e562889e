"""Plots and animations of simulated trajectories (matplotlib; consumes result objects)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..simulate.trajectory import Trajectory  # noqa: E402

__all__ = ["plot_path", "plot_states", "animate"]

_LINK_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]


def _draw_swimmer(ax, pts_mm, alpha=1.0, lw=3.0):
    n = pts_mm.shape[0] - 1
    for i in range(n):
        ax.plot(pts_mm[i:i + 2, 0], pts_mm[i:i + 2, 1], "-", lw=lw, alpha=alpha,
                color=_LINK_COLORS[i % len(_LINK_COLORS)] if n <= 6 else "0.2",
                solid_capstyle="round")
    ax.plot(pts_mm[1:-1, 0], pts_mm[1:-1, 1], "o", ms=2.5, color="k", alpha=alpha)


def plot_path(traj: Trajectory, snapshots: int = 8, title: str | None = None,
              show_field: bool = True, columns: int | None = None):
    """Path of the swimmer and snapshots of its shape.

    Top panel: the paths of the free end of link 1 and of the centroid (true positions).
    Bottom panel: ``snapshots`` outlines at evenly spaced times, each in its own cell of a grid
    (``columns`` per row) centred on the swimmer's centroid at that instant, so that the swimmer
    fills its cell whatever the distance travelled; each cell is labelled with its time and the
    centroid's true position, a scale bar gives the length, and an arrow shows the field
    direction at that instant.

    Parameters
    ----------
    traj : Trajectory
    snapshots : int
        Number of swimmer outlines drawn.
    title : str, optional
        Title of the top panel (default: the field's label and the time span).
    show_field : bool
        Draw the field direction at the snapshots.
    columns : int, optional
        Snapshots per row (default: 4, or fewer snapshots).

    Returns
    -------
    matplotlib.figure.Figure
    """
    pts = traj.points() * 1e3
    cen = traj.centroid() * 1e3
    n_snap = max(1, int(snapshots))
    ncol = max(1, min(n_snap, 4 if columns is None else int(columns)))
    nrow = -(-n_snap // ncol)
    length = float(traj.swimmer.total_length) * 1e3
    cell_w, cell_h = 1.3 * length, 1.4 * length
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(7.5, 4.2 + 1.9 * nrow), constrained_layout=True,
        gridspec_kw={"height_ratios": [4.2, 1.9 * nrow]})
    ax.plot(pts[:, 0, 0], pts[:, 0, 1], "-", color="0.6", lw=1.0, label="free end of link 1")
    ax.plot(cen[:, 0], cen[:, 1], "-", color="k", lw=1.5, label="centroid")
    ax.plot(cen[0, 0], cen[0, 1], "o", color="tab:green", label="start", zorder=4)
    ax.plot(cen[-1, 0], cen[-1, 1], "s", color="tab:red", label="end", zorder=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{traj.field.label}, t = {traj.t[0]:.3g}..{traj.t[-1]:.3g} s",
                 fontsize=9)
    idx = np.linspace(0, len(traj.t) - 1, n_snap).astype(int)
    for k, i in enumerate(idx):
        row, col = divmod(k, ncol)
        c0 = np.array([(col + 0.5) * cell_w, -(row + 0.57) * cell_h])
        shape = pts[i] - cen[i] + c0
        _draw_swimmer(ax2, shape)
        ax2.plot(shape[0, 0], shape[0, 1], "o", ms=3.5, mfc="white", mec="k", zorder=4)
        ax2.text(col * cell_w + 0.03 * cell_w, -row * cell_h - 0.03 * cell_h,
                 f"t = {traj.t[i]:.2f} s\ncentroid ({cen[i, 0]:.1f}, {cen[i, 1]:.1f}) mm",
                 ha="left", va="top", fontsize=6.5, zorder=1)
        if show_field:
            b = traj.u[i]
            nb = np.hypot(*b)
            if nb > 0:
                d = 0.18 * length * b / nb
                x0 = c0 + np.array([0.3 * cell_w, -0.3 * cell_h])
                ax2.annotate("", xy=(x0[0] + d[0], x0[1] + d[1]), xytext=(x0[0], x0[1]),
                             arrowprops={"arrowstyle": "->", "color": "tab:orange", "lw": 1.5})
    for r in range(1, nrow):
        ax2.axhline(-r * cell_h, color="0.8", lw=0.6)
    for c in range(1, ncol):
        ax2.axvline(c * cell_w, color="0.8", lw=0.6)
    # scale bar: one link length
    L1 = float(traj.swimmer.lengths[0]) * 1e3
    y_bar = -nrow * cell_h + 0.06 * cell_h
    ax2.plot([0.04 * cell_w, 0.04 * cell_w + L1], [y_bar, y_bar], "k-", lw=2)
    ax2.text(0.04 * cell_w + 0.5 * L1, y_bar + 0.02 * cell_h, f"{L1:g} mm", ha="center",
             va="bottom", fontsize=7)
    ax2.set_xlim(0, ncol * cell_w)
    ax2.set_ylim(-nrow * cell_h, 0)
    ax2.set_aspect("equal", adjustable="box")
    ax2.set_xticks([])
    ax2.set_yticks([])
    names = ("blue", "red", "green", "purple", "orange", "brown")
    links = ", ".join(f"link {i + 1} {names[i]}" for i in range(traj.swimmer.n_links)) \
        if traj.swimmer.n_links <= 3 else "links in order"
    ax2.set_title(f"snapshots, each centred on the swimmer's centroid\n({links}; white dot: free "
                  "end of link 1; orange arrow: field direction)", fontsize=9)
    return fig


def plot_states(traj: Trajectory, title: str | None = None):
    """Angles, position and field against time (three stacked panels). Returns a Figure."""
    fig, axs = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True, constrained_layout=True)
    styles = ("-", "--", "-.", ":")
    for i in range(traj.swimmer.n_links):
        axs[0].plot(traj.t, traj.theta[:, i], styles[i % len(styles)],
                    label=rf"$\theta_{{{i + 1}}}$")
    axs[0].set_ylabel("angle [rad]")
    axs[0].legend(fontsize=8, ncol=min(4, traj.swimmer.n_links), loc="upper right")
    axs[1].plot(traj.t, traj.q[:, 0] * 1e3, "-", label="x (free end of link 1)")
    axs[1].plot(traj.t, traj.q[:, 1] * 1e3, "--", label="y")
    axs[1].set_ylabel("position [mm]")
    axs[1].legend(fontsize=8, loc="upper left")
    axs[2].plot(traj.t, traj.u[:, 0] * 1e3, "-", label=r"$B_x$")
    axs[2].plot(traj.t, traj.u[:, 1] * 1e3, "--", label=r"$B_y$")
    axs[2].set_ylabel("field [mT]")
    axs[2].set_xlabel("t [s]")
    axs[2].legend(fontsize=8, loc="upper right")
    for ax in axs:
        ax.grid(alpha=0.3)
    if title:
        axs[0].set_title(title, fontsize=9)
    return fig


def animate(traj: Trajectory, path: str | Path, fps: int = 25, max_frames: int = 400,
            dpi: int = 100) -> Path:
    """Write an MP4 (ffmpeg from imageio-ffmpeg) or GIF (Pillow) animation of the swimmer.

    Parameters
    ----------
    traj : Trajectory
    path : output file; the suffix (``.mp4`` or ``.gif``) picks the writer.
    fps : frames per second.
    max_frames : the trajectory is resampled (dense output) to at most this many frames.
    """
    from matplotlib import animation

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"path must end in .mp4 or .gif, got {str(p)!r}")
    n = int(min(max_frames, max(2, len(traj.t))))
    ts = np.linspace(traj.t[0], traj.t[-1], n)
    q = traj.at(ts)
    from ..model.kinematics import link_points

    pts = link_points(q, traj.swimmer.lengths) * 1e3
    lo = pts.reshape(-1, 2).min(axis=0)
    hi = pts.reshape(-1, 2).max(axis=0)
    pad = 0.1 * (hi - lo).max() + 0.5
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=dpi)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(alpha=0.3)
    (trail,) = ax.plot([], [], "-", color="0.6", lw=1)
    (body,) = ax.plot([], [], "-o", color="tab:blue", lw=3, ms=3)
    txt = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=9)
    u = traj.field(ts)

    def update(k):
        trail.set_data(pts[: k + 1, 0, 0], pts[: k + 1, 0, 1])
        body.set_data(pts[k, :, 0], pts[k, :, 1])
        txt.set_text(f"t = {ts[k]:.2f} s   B = ({u[k, 0] * 1e3:.2f}, {u[k, 1] * 1e3:.2f}) mT")
        return trail, body, txt

    anim = animation.FuncAnimation(fig, update, frames=n, blit=True)
    writer: animation.AbstractMovieWriter
    if suffix == ".mp4":
        import imageio_ffmpeg

        plt.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = animation.FFMpegWriter(fps=fps, codec="libx264",
                                        extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    anim.save(str(p), writer=writer)
    plt.close(fig)
    return p
