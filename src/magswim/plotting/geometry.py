"""Figures for :mod:`magswim.geometry`: height functions (curl J) with loops, control inputs,
loop trajectories.

Every function builds a :class:`matplotlib.figure.Figure` directly (no pyplot state, safe with
the Agg backend and in threads) and returns it; save it with ``fig.savefig(path)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from matplotlib.figure import Figure

from ..geometry.connection import BodyFrameCurl, CurlGrid
from ..geometry.control import Synthesis
from ..geometry.loops import Loop

__all__ = ["plot_curl", "plot_body_frame_curl", "plot_control", "plot_loop_report",
           "singular_lines"]

_LOOP_COLORS = ("red", "black", "tab:green", "tab:purple", "tab:orange", "tab:cyan")


def singular_lines(lo: float, hi: float, offset: float = 0.0,
                   folded: bool = False) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """Segments of ``theta_2 = theta_1 + offset + 2 pi k`` (and ``+ pi`` if ``folded``) inside
    ``[lo, hi]^2``, as ``(theta_1 (2,), theta_2 (2,), straight)`` [rad]; ``straight`` is False
    for the folded lines."""
    step = math.pi if folded else 2 * math.pi
    out = []
    kmin = math.floor((lo - hi - offset) / step) - 1
    kmax = math.ceil((hi - lo - offset) / step) + 1
    for k in range(kmin, kmax + 1):
        c = offset + k * step
        a = max(lo, lo - c)
        b = min(hi, hi - c)
        if b > a:
            straight = (not folded) or k % 2 == 0
            out.append((np.array([a, b]), np.array([a + c, b + c]), straight))
    return out


def _loop_points(item) -> tuple[str, np.ndarray]:
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
        label, obj = item
    else:
        label, obj = (item.label if isinstance(item, Loop) else ""), item
    if isinstance(obj, Loop):
        pts = obj.samples(400)
    else:
        pts = np.asarray(obj, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"a loop must be a Loop or an (M, 2) array, got shape {pts.shape}")
    return label, pts


def plot_curl(
    grid: CurlGrid,
    loops: Iterable = (),
    *,
    normalize: bool = True,
    singular: bool = True,
    folded: bool = False,
    singular_offset: float = 0.0,
    cmap: str = "RdBu_r",
    figsize: tuple[float, float] = (11.0, 4.8),
) -> Figure:
    """Height functions ``curl J`` (x and y rows) with loops overlaid (paper, Fig. 3).

    Parameters
    ----------
    grid : CurlGrid
        From :func:`magswim.geometry.curl_grid` / :func:`magswim.geometry.curl_map`.
    loops : iterable of Loop, ``(M, 2)`` arrays or ``(label, loop)`` pairs
        Drawn on both panels with an arrow showing the direction of travel.
    normalize : bool
        Show ``curl J / L_1`` [1/rad^2] instead of [m/rad^2].
    singular : bool
        Draw the singular line ``theta_1 = theta_2 (mod 2 pi)`` of ``H`` (dashed white/black).
    folded : bool
        Also draw ``theta_1 = theta_2 + pi`` (singular too when ``m_n = 0``).
    singular_offset : float [rad]
        Draw ``theta_2 = theta_1 + offset`` instead (for magnetisations with ``m_n != 0``).
    cmap : str
        A diverging colour map; both panels share one symmetric scale ``[-v, v]``.
    """
    if not isinstance(grid, CurlGrid):
        raise ValueError(f"grid must be a CurlGrid, got {type(grid).__name__}")
    scale = grid.length_scale if normalize else 1.0
    data = grid.curl / scale
    vmax = float(np.max(np.abs(data))) or 1.0
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    ext = (grid.theta1[0], grid.theta1[-1], grid.theta2[0], grid.theta2[-1])
    items = [_loop_points(it) for it in loops]
    im = None
    for k, (ax, name) in enumerate(zip(axes, ("x", "y"), strict=True)):
        im = ax.imshow(data[..., k], origin="lower", extent=ext, cmap=cmap, vmin=-vmax,
                       vmax=vmax, aspect="equal", interpolation="nearest")
        ax.set_title(f"curl J, {name} component")
        ax.set_xlabel(r"$\theta_1$ [rad]")
        if k == 0:
            ax.set_ylabel(r"$\theta_2$ [rad]")
        if singular:
            lo, hi = min(ext[0], ext[2]), max(ext[1], ext[3])
            first = True
            for a, b, straight in singular_lines(lo, hi, singular_offset, folded):
                ax.plot(a, b, color="k", lw=1.0, ls="--" if straight else ":",
                        label=(r"singular $\theta_1=\theta_2$" if first and straight else None))
                first = first and not straight
        for i, (label, pts) in enumerate(items):
            col = _LOOP_COLORS[i % len(_LOOP_COLORS)]
            closed = np.vstack([pts, pts[:1]])
            ax.plot(closed[:, 0], closed[:, 1], color=col, lw=1.8, label=label or None)
            j = len(pts) // 8
            ax.annotate("", xy=pts[j + 1], xytext=pts[j],
                        arrowprops={"arrowstyle": "->", "color": col, "lw": 1.5})
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
    if items or singular:
        axes[0].legend(loc="upper left", fontsize=7, framealpha=0.8)
    assert im is not None  # both panels drew their image
    cb = fig.colorbar(im, ax=list(axes), shrink=0.9)
    cb.set_label(r"curl J / $L_1$ [1/rad$^2$]" if normalize else r"curl J [m/rad$^2$]")
    return fig


def plot_control(
    synthesis: Synthesis,
    *,
    clip: float | None = None,
    figsize: tuple[float, float] = (8.0, 7.0),
) -> Figure:
    """Control input of a loop: ``Bx, By`` vs ``t`` before and after the treatment (paper,
    Fig. 4), and the normalised series against its best classic fit ``a (1, sin(wt + phi))``.

    Parameters
    ----------
    synthesis : Synthesis
    clip : float [T], optional
        Display range of the raw input (its poles are clipped); default five times the filtered
        amplitude.
    """
    if not isinstance(synthesis, Synthesis):
        raise ValueError(f"synthesis must be a Synthesis, got {type(synthesis).__name__}")
    s = synthesis
    t = s.t
    uf = s.u_filtered()
    lim = clip if clip is not None else 5.0 * float(np.max(np.abs(uf)) or 1.0)
    raw = np.clip(s.u_raw, -lim, lim)
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for k, name in enumerate(("B_x", "B_y")):
        ax = axes[k]
        ax.plot(t, raw[:, k] * 1e3, color="0.6", lw=1.0,
                label=r"raw $H^{-1}\dot\theta_d$ (clipped)")
        how = ("principal value at the poles" if s.treatment == "pv"
               else "interpolated over the poles")
        ax.plot(t, uf[:, k] * 1e3, color="tab:blue", lw=1.8,
                label=rf"treated: harmonics $k \leq$ {s.cutoff:g} ({how})")
        for c in s.crossings:
            ax.axvline(c.t, color="tab:red", lw=0.8, ls=":")
        ax.set_ylabel(f"${name}$ [mT]")
        ax.set_ylim(-1.05 * lim * 1e3, 1.05 * lim * 1e3)
    axes[0].legend(fontsize=7, loc="upper right")
    ax = axes[2]
    un = s.u_normalized()
    fit = s.classic
    ph = s.omega * t + fit.phase
    # the treated input and its classic fit can coincide (the red loop: distance ~1e-8): the
    # treated series is drawn wide and pale, the fit narrow, dashed and with markers on top
    ax.plot(t, un[:, 0], color="tab:blue", lw=3.5, alpha=0.45, zorder=2,
            label=r"$B_x$ treated, normalised")
    ax.plot(t, un[:, 1], color="tab:orange", lw=3.5, alpha=0.45, zorder=2,
            label=r"$B_y$ treated, normalised")
    every = max(1, len(t) // 24)
    ax.plot(t, np.full_like(t, fit.scale), color="navy", ls="--", lw=1.0, marker="o", ms=3,
            markevery=every, zorder=3, label=rf"fit $a$ = {fit.scale:.3g}")
    ax.plot(t, fit.scale * np.sin(ph), color="darkred", ls="--", lw=1.0, marker="s", ms=3,
            markevery=(every // 2, every), zorder=3,
            label=rf"fit $a \sin(\omega t + \varphi)$, $\varphi$ = {fit.phase:.3f} rad "
                  f"(distance {fit.distance:.2g})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normalised [-]")
    ax.legend(fontsize=7, loc="lower left", ncol=2)
    fig.suptitle(rf"control for loop '{s.loop.label}': $u = H^{{-1}}\dot\theta_d$ (eq. 13), "
                 rf"{len(s.crossings)} singular crossing(s) (dotted); fit $a(1, \sin(\omega t + "
                 r"\varphi))$")
    return fig


def plot_loop_report(report, figsize: tuple[float, float] = (11.0, 4.5)) -> Figure:
    """Trajectories of a :class:`magswim.geometry.LoopReport`: the swimmer's reference point in
    the plane (units of ``L_1``) under the inverted, treated and classic inputs, and the orbits in
    ``(theta_1, theta_2)`` against the desired loop."""
    from ..geometry.reports import LoopReport

    if not isinstance(report, LoopReport):
        raise ValueError(f"report must be a LoopReport, got {type(report).__name__}")
    L1 = float(report.swimmer.lengths[0])
    fig = Figure(figsize=figsize, layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    sim = report.displacement.simulation
    runs = []
    if sim is not None:
        runs.append((r"inverted control $u = H^{-1}\dot\theta_d$", sim.q, "tab:red", "-"))
    for run, col, ls in ((report.treated, "tab:blue", "--"), (report.classic, "tab:green", "-.")):
        if run is not None:
            runs.append((f"{run.label} input", run.trajectory.q, col, ls))
    pts = report.loop.samples(400)
    closed = np.vstack([pts, pts[:1]])
    # the runs can coincide (the orbit under the inverted control lies on the desired loop; the
    # treated and the classic inputs of the red loop are the same field to 1e-8): each run is
    # drawn narrower than the one before and on top of it (the first wide and pale), and the
    # desired loop narrow and dashed on top of all, so that every curve stays visible
    n = len(runs)
    for k, (label, q, col, ls) in enumerate(runs):
        last = k == n - 1 and n > 1
        lw = 1.3 if last else 5.0 - 2.0 * k
        alpha = 1.0 if last else 0.4
        ax1.plot(q[:, 0] / L1, q[:, 1] / L1, color=col, lw=lw * 0.8, alpha=alpha,
                 ls=ls if last else "-", zorder=2 + k, solid_capstyle="round", label=label)
        ax2.plot(q[:, 2], q[:, 3], color=col, lw=lw, alpha=alpha, ls="-", zorder=2 + k,
                 solid_capstyle="round", label=f"orbit, {label}")
    ax2.plot(closed[:, 0], closed[:, 1], color="k", lw=1.0, ls="--", label="desired loop",
             zorder=10)
    ax1.set_xlabel(r"$x / L_1$")
    ax1.set_ylabel(r"$y / L_1$")
    ax1.set_title("path of the free end of link 1", fontsize=9)
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.legend(fontsize=7)
    ax2.set_xlabel(r"$\theta_1$ [rad]")
    ax2.set_ylabel(r"$\theta_2$ [rad]")
    ax2.set_title(r"orbits in $(\theta_1, \theta_2)$", fontsize=9)
    ax2.legend(fontsize=7)
    d = report.stokes_per_cycle / L1
    fig.suptitle(f"loop '{report.name}': Stokes displacement per cycle "
                 rf"$\Delta x$ = {d[0]:.4g} $L_1$, $\Delta y$ = {d[1]:.2g} $L_1$")
    return fig


def plot_body_frame_curl(body: BodyFrameCurl, figsize: tuple[float, float] = (7.0, 4.0)) -> Figure:
    """Body-frame height function against the relative angle ``alpha = theta_2 - theta_1``:
    the components of ``curl J / L_1`` along link 1's tangent and normal, with the singular
    shapes ``alpha = 0`` (straight) and ``alpha = +-pi`` (folded) marked."""
    fig = Figure(figsize=figsize, constrained_layout=True)
    ax = fig.add_subplot(1, 1, 1)
    c = body.curl / body.length_scale
    ax.plot(body.alpha, c[:, 0], label="along link 1 (t)")
    ax.plot(body.alpha, c[:, 1], label="across link 1 (n)")
    for a in (0.0, -math.pi, math.pi):
        ax.axvline(a, color="0.5", ls="--", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel(r"relative angle $\alpha = \theta_2 - \theta_1$ [rad]")
    ax.set_ylabel(r"body-frame curl J / $L_1$ [1/rad$^2$]")
    ax.set_title("height function in the frame of link 1 (depends on the shape only)",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig
