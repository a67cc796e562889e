"""Figures for :mod:`magswim.analysis` and :mod:`magswim.design` results (matplotlib).

Every function takes a result object, draws on ``ax`` (a new figure when None) and returns the
matplotlib ``Figure``; nothing is shown or saved here.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "plot_limit_cycles",
    "plot_basins",
    "plot_stability_scan",
    "plot_branch",
    "plot_design_heatmap",
    "plot_stability_map",
    "plot_response",
    "plot_selectivity",
    "plot_hydro_comparison",
]


def _ax(ax, figsize=(5.5, 4.5)):
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, constrained_layout=True)
        return fig, ax
    return ax.figure, ax


def plot_limit_cycles(portrait, ax=None, wrap: bool = False, paper_loop=None):
    """The paper's "limit cycles from different initial orientations" figure.

    Parameters
    ----------
    portrait : :class:`magswim.analysis.Portrait`
    wrap : bool
        Reduce the angles to ``[-pi, pi)`` (breaks lines at the wrap).
    paper_loop : (a1, phi1, a2, phi2), optional
        Also draw the paper's red loop ``a_i sin(wt + phi_i)`` (dashed).
    """
    fig, ax = _ax(ax)
    th = portrait.theta
    if wrap:
        th = np.mod(th + np.pi, 2 * np.pi) - np.pi
    for k in range(th.shape[0]):
        ax.plot(th[k, :, 0], th[k, :, 1], lw=0.8, color="0.45", alpha=0.8)
        ax.plot(th[k, 0, 0], th[k, 0, 1], "o", ms=3.5, color="0.2")
    orb = portrait.orbit_theta
    ax.plot(orb[:, 0], orb[:, 1], color="red", lw=2.2, label="limit cycle")
    if paper_loop is not None:
        a1, p1, a2, p2 = paper_loop
        wt = np.linspace(0, 2 * np.pi, 200)
        ax.plot(a1 * np.sin(wt + p1), a2 * np.sin(wt + p2), "--", color="k", lw=1.2,
                label="paper's red loop")
    mu = np.abs(portrait.orbit.multipliers)
    ax.set_title("multipliers " + ", ".join(f"{m:.3g}" for m in mu), fontsize=9)
    ax.set_xlabel(r"$\theta_1$ [rad]")
    ax.set_ylabel(r"$\theta_2$ [rad]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right", fontsize=8)
    return fig


def plot_basins(result, ax=None):
    """Basin map: one colour per (orbit reached, whole turns picked up by each link).

    Parameters
    ----------
    result : :class:`magswim.analysis.BasinResult`
    """
    import matplotlib.patches as mpatches
    from matplotlib.colors import ListedColormap

    fig, ax = _ax(ax)
    a1, a2 = result.axes
    lab = result.label.reshape(-1)
    lift = result.lift.reshape(lab.size, -1)
    keys = sorted({(int(a), tuple(int(x) for x in b)) for a, b in zip(lab, lift, strict=True)})
    index = {k: i for i, k in enumerate(keys)}
    img = np.array([index[(int(a), tuple(int(x) for x in b))] for a, b in zip(lab, lift,
                                                                               strict=True)])
    img = img.reshape(result.label.shape)
    palette = ["#1f77b4", "#2ca02c", "#ff7f0e", "#d62728", "#9467bd", "#8c564b", "#e377c2",
               "#17becf", "#bcbd22", "#7f7f7f"]
    colors = ["#dddddd" if k[0] == -1 else "#555555" if k[0] == -2 else palette[i % len(palette)]
              for i, k in enumerate(keys)]
    ext = [a1[0], a1[-1], a2[0], a2[-1]]
    ax.imshow(img.T, origin="lower", extent=ext, cmap=ListedColormap(colors), aspect="auto",
              interpolation="nearest", vmin=-0.5, vmax=len(keys) - 0.5)
    for o in result.orbits:
        ax.plot(*o.theta[:2], "k*", ms=10)
    handles = []
    for k, c in zip(keys, colors, strict=True):
        share = float(np.mean(img == index[k]))
        name = ("unsettled" if k[0] == -1 else "failed (e.g. folded beyond the model's range)"
                if k[0] == -2 else f"orbit {k[0]}, turns {list(k[1])}")
        handles.append(mpatches.Patch(color=c, label=f"{name} ({100 * share:.1f} %)"))
    ax.legend(handles=handles, fontsize=7, loc="upper right")
    ax.set_xlabel(r"$\theta_1(0)$ [rad]")
    ax.set_ylabel(r"$\theta_2(0)$ [rad]")
    ax.set_title(f"basins after {result.periods} periods", fontsize=9)
    return fig


#: axis labels in the paper's notation for the scanned / continued parameters
PARAMETER_LABELS = {
    "magnetoviscous": r"$Mn_1$, magneto-viscous number of link 1 [-]",
    "Mn": r"$Mn$, magneto-viscous number [-]",
    "Mn_1": r"$Mn_1$, magneto-viscous number of link 1 [-]",
    "frequency": r"frequency $\omega / 2\pi$ [Hz]",
    "magnetization_ratio": r"$c_2 / c_1$ [-]",
    "omega": r"$\omega$ [rad/s]",
    "b0": r"$B_0$ [T]",
}

# one marker per link / multiplier, so that equal curves stay visible on top of each other
_MARKERS = ("o", "s", "^", "D", "v", "P")


def _parameter_label(parameter: str, units: str) -> str:
    if parameter in PARAMETER_LABELS:
        return PARAMETER_LABELS[parameter]
    return f"{parameter} [{units}]" if units else parameter


def plot_stability_scan(scan, ax=None, logx: bool = False):
    """Moduli of the multipliers along the scanned parameter, with the transitions marked.

    Multipliers below the integrator's resolution (:attr:`StabilityScan.resolution`, the shaded
    band) are not eigenvalues one can read: the one recovered from Liouville's formula is drawn
    with a white diamond, and those only known to be below the resolution are drawn *at* the
    resolution as downward triangles (upper bounds), never as data.
    """
    fig, ax = _ax(ax)
    v = np.asarray(scan.values, dtype=float)
    mu = np.abs(scan.multipliers)
    res = np.asarray(scan.resolution, dtype=float)
    ok = np.asarray(scan.resolved, dtype=bool)
    lio = np.asarray(scan.from_liouville, dtype=bool)
    n = mu.shape[1]
    for k in range(n):
        col = f"C{k}"
        mk = _MARKERS[k % len(_MARKERS)]
        known = ok[:, k] & (mu[:, k] > 0)
        ax.semilogy(v, np.where(known, mu[:, k], np.nan), "-", marker=mk, ms=6 - 1.5 * (k > 0),
                    mfc=col if k == 0 else "white", color=col, lw=1.2, zorder=3 + k,
                    label=rf"$|\mu_{k + 1}|$")
        if np.any(lio[:, k]):
            ax.semilogy(v[lio[:, k]], mu[lio[:, k], k], "D", ms=4, mfc="white", mec="k",
                        mew=0.8, ls="none", zorder=6,
                        label=(rf"$|\mu_{k + 1}|$ from Liouville: "
                               r"$e^{\int \mathrm{tr}\, Df\, dt} / \mu_1$")
                        if n == 2 and k == 1 else rf"$|\mu_{k + 1}|$ from Liouville's formula")
        bad = ~ok[:, k] & np.isfinite(res)
        if np.any(bad):
            # nested sizes: several multipliers below the resolution at one value stay visible
            ax.semilogy(v[bad], res[bad], "v", ms=10 - 4 * min(k, 1), mfc="none", mec=col,
                        mew=1.3, ls="none", zorder=6 + k,
                        label=rf"$|\mu_{k + 1}|$ < resolution (drawn at it)")
    if np.any(np.isfinite(res)):
        lo = min(np.nanmin(res), np.nanmin(np.where(ok & (mu > 0), mu, np.nan), initial=np.inf))
        floor = 10 ** np.floor(np.log10(lo) - 0.5)
        ax.fill_between(v, floor, res, color="0.88", zorder=1, lw=0,
                        label="below the integrator's resolution")
        ax.set_ylim(bottom=floor)
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    for t in scan.transitions:
        ax.axvline(t.estimate, color="r", lw=0.8, ls="--")
        ax.text(t.estimate, 1.2, t.kind, rotation=90, fontsize=7, color="r", va="bottom")
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(_parameter_label(scan.parameter, scan.units))
    ax.set_ylabel(r"Floquet multiplier modulus $|\mu|$")
    ax.legend(fontsize=7, loc="lower left")
    return fig


def plot_branch(branch, axes=None):
    """A continued branch of periodic orbits: each link's angle at the section (top) and the
    largest multiplier modulus (bottom) against the parameter; stable parts solid, unstable
    dashed, folds marked. Links are told apart by marker and width as well as colour (equal links
    share one angle: the first is drawn wide underneath, the others narrow on top)."""
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(5.5, 6), sharex=True, constrained_layout=True)
    fig = axes[0].figure
    v = branch.values
    st = branch.stable
    rho = branch.spectral_radius
    n = branch.theta.shape[1]
    every = max(1, len(v) // 15)
    for k in range(n):
        for mask, ls in ((st, "-"), (~st, "--")):
            axes[0].plot(v, np.where(mask, branch.theta[:, k], np.nan), ls, color=f"C{k}",
                         lw=max(1.0, 3.6 - 2.2 * k), marker=_MARKERS[k % len(_MARKERS)],
                         ms=max(3.0, 10.0 - 5.0 * k), mfc="none" if k == 0 else f"C{k}",
                         mew=1.5 if k == 0 else 1.0,
                         markevery=every, zorder=2 + k,
                         label=rf"$\theta_{k + 1}$" if ls == "-" else None)
    for mask, ls, lab in ((st, "-", "stable"), (~st, "--", "unstable")):
        axes[1].semilogy(v, np.where(mask, rho, np.nan), ls, color="k", label=lab)
    axes[1].axhline(1.0, color="k", lw=0.8, ls=":")
    for f in branch.folds:
        for ax in axes:
            ax.axvline(f.value, color="r", lw=0.8, ls="--")
        axes[1].text(f.value, 1.2, f"fold {f.value:.4g}", rotation=90, fontsize=7, color="r",
                     va="bottom")
    axes[0].set_ylabel("orbit angle at the section [rad]")
    axes[1].set_ylabel(r"max $|\mu|$ (Floquet multiplier)")
    axes[1].set_xlabel(_parameter_label(branch.parameter, branch.units))
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    return fig


def plot_design_heatmap(sweep, ax=None):
    """Heat map of the per-cycle ``|x|`` over ``(c1, c2)`` with the constraint, the optimum and
    the paper's choice."""
    fig, ax = _ax(ax, (6, 6))
    c1, c2 = sweep.c1, sweep.c2
    by_eff = getattr(sweep, "objective", "speed") == "efficiency"
    if by_eff:
        im = ax.pcolormesh(c1, c2, 100 * sweep.efficiency.T, shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label=r"Lighthill efficiency $\eta$ of the last cycle [%]")
    else:
        im = ax.pcolormesh(c1, c2, np.abs(sweep.dx).T, shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label=r"steady $|\Delta x|$ per cycle [$L_1$]")
    if sweep.max_ratio is not None:
        x = np.linspace(max(c1.min(), 1e-9), c1.max(), 50)
        for r in (sweep.max_ratio, 1.0 / sweep.max_ratio):
            ax.plot(x, r * x, "w--", lw=1)
        ax.text(c1.max() / sweep.max_ratio * 0.8, c1.max() * 0.8, f"c2/c1 = {sweep.max_ratio:g}",
                color="w", fontsize=8, rotation=0)
    g = sweep.best_grid
    extra = ""
    if by_eff:
        i, j = int(np.argmin(np.abs(c1 - g.c1))), int(np.argmin(np.abs(c2 - g.c2)))
        extra = rf", $\eta$ = {100 * sweep.efficiency[i, j]:.3g} %"
    ax.plot(g.c1, g.c2, "ws", mfc="none", ms=8,
            label=rf"grid best ({g.c1:.3f}, {g.c2:.3f}): $|\Delta x|$ = {abs(g.dx):.3f} $L_1$"
                  + extra)
    if sweep.optimum is not None:
        o = sweep.optimum
        ax.plot(o.c1, o.c2, "r*", ms=12, label=rf"optimum ({o.c1:.3f}, {o.c2:.3f}): "
                                              rf"$|\Delta x|$ = {abs(o.dx):.3f} $L_1$")
    p = sweep.paper
    ax.plot(p["c1"], p["c2"], "o", color="orange", ms=8,
            label=(f"paper's swimmer ({p['c1']:.3f}, {p['c2']:.3f}): $c_2/c_1$ = 2 (paper), "
                   rf"$c_1$ fitted (ours); $|\Delta x|$ = {abs(p['dx']):.3f} $L_1$"))
    ax.set_xlim(c1.min(), c1.max())
    ax.set_ylim(c2.min(), c2.max())
    ax.set_xlabel(r"$c_1 = Mn_{t,1}$, tangential magneto-viscous number of link 1 [-]")
    ax.set_ylabel(r"$c_2 = Mn_{t,2}$ [-]")
    # below the axes: inside, it would hide cells of the map
    # (grey frame: the grid-best marker is white)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), facecolor="0.7",
              framealpha=1.0)
    return fig


def plot_stability_map(smap, ax=None, mark=None):
    """Heat map of the leading Floquet multiplier over ``(Mn_1, c2/c1)``
    (:class:`magswim.design.StabilityMap`), cells that do not follow the field in grey, the
    step-out boundary drawn; ``mark = (Mn_1, ratio, label)`` puts a marker on one swimmer."""
    from matplotlib.colors import LogNorm

    fig, ax = _ax(ax, (6.5, 5))
    mn, ratio = smap.magnetoviscous, smap.magnetization_ratio
    rho = np.where(smap.converged, smap.spectral_radius, np.nan)
    # below the integrator's resolution a multiplier is only an upper bound: drawn at it
    floor = np.where(np.isfinite(smap.resolution), smap.resolution, 0.0)
    shown = np.where(np.isfinite(rho), np.clip(np.maximum(rho, floor), 1e-12, None), np.nan)
    finite = shown[np.isfinite(shown)]
    lo = max(1e-12, float(finite.min())) if finite.size else 1e-12
    hi = max(1.0, float(finite.max())) if finite.size else 1.0
    im = ax.pcolormesh(mn, ratio, shown.T, shading="nearest", cmap="viridis_r",
                       norm=LogNorm(vmin=lo, vmax=hi))
    fig.colorbar(im, ax=ax, label=r"leading Floquet multiplier $|\mu_1|$ per period (at least "
                 "the integrator's resolution)")
    off = ~smap.following
    extra = []
    if np.any(off):
        from matplotlib.colors import ListedColormap
        from matplotlib.patches import Patch

        ax.pcolormesh(mn, ratio, np.ma.masked_where(~off, off).T.astype(float),
                      shading="nearest", cmap=ListedColormap(["0.8"]), vmin=0, vmax=1)
        extra.append(Patch(color="0.8", label="does not follow the field (no stable 1:1 "
                           "orbit)"))
    so = smap.step_out()
    if np.any(np.isfinite(so)):
        ax.plot(so, ratio, "r.-", lw=1, label=r"step-out: follows for $Mn_1 \geq$ this")
    if mark is not None:
        ax.plot(mark[0], mark[1], "o", color="orange", ms=8, label=mark[2])
    ax.set_xscale("log")
    ax.set_xlim(mn.min(), mn.max())
    ax.set_ylim(ratio.min(), ratio.max())
    ax.set_xlabel(r"$Mn_1 = c_1$, magneto-viscous number of link 1 [-]")
    ax.set_ylabel(r"magnetisation ratio $c_2 / c_1$ [-]")
    model = smap.hydro if smap.info.get("cargo_radius_L") is None else (
        f"{smap.hydro}, cargo {smap.info['cargo_radius_L']:g} $L_1$ at the "
        f"{smap.info['cargo_end']}")
    ax.set_title(f"{smap.field} field, {model}", fontsize=9)
    handles = extra + ax.get_legend_handles_labels()[0]
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13),
                  facecolor="0.85", framealpha=1.0)
    return fig


def plot_response(curve, ax=None, hz: bool = True):
    """Mean speed (and per-cycle displacement) against frequency or amplitude."""
    fig, ax = _ax(ax)
    x = curve.values / (2 * np.pi) if (hz and curve.parameter == "omega") else curve.values
    unit = "Hz" if (hz and curve.parameter == "omega") else (
        "rad/s" if curve.parameter == "omega" else "T")
    ax.plot(x, curve.speed * 1e3, ".-", label="mean speed")
    ax.set_xscale("log")
    ax.set_xlabel(f"{'frequency' if curve.parameter == 'omega' else 'B0'} [{unit}]")
    ax.set_ylabel("mean speed [mm/s]")
    conv = (1 / (2 * np.pi)) if (hz and curve.parameter == "omega") else 1.0
    if np.isfinite(curve.best):
        ax.axvline(curve.best * conv, color="g", ls="--", lw=0.8)
        ax.text(curve.best * conv, np.nanmax(curve.speed) * 1e3, " best", color="g", fontsize=8)
    if curve.step_out is not None:
        ax.axvline(curve.step_out * conv, color="r", ls="--", lw=0.8)
        ax.text(curve.step_out * conv, 0, " step-out", color="r", fontsize=8, rotation=90)
    if curve.cutoff is not None:
        ax.axvline(curve.cutoff * conv, color="0.5", ls=":", lw=0.8)
    ax2 = ax.twinx()
    ax2.plot(x, curve.per_cycle * 1e3, "--", color="0.5", lw=0.8)
    ax2.set_ylabel("per-cycle displacement [mm]", color="0.4")
    return fig


def plot_selectivity(sel, ax=None):
    """``log10(speed_a / speed_b)`` over ``(frequency, B0)`` with the best cells marked."""
    fig, ax = _ax(ax)
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.log10(sel.ratio)
    lr = np.where(np.isfinite(lr), lr, np.nan)
    im = ax.pcolormesh(sel.omegas / (2 * np.pi), sel.b0s * 1e3, lr.T, shading="nearest",
                       cmap="coolwarm")
    fig.colorbar(im, ax=ax, label="log10(speed a / speed b)")
    if sel.best:
        ax.plot(sel.best["omega"] / (2 * np.pi), sel.best["b0"] * 1e3, "k*", ms=12,
                label=f"a moves, b held: ratio {sel.best['ratio']:.3g}")
    if sel.reverse:
        ax.plot(sel.reverse["omega"] / (2 * np.pi), sel.reverse["b0"] * 1e3, "kx", ms=10,
                label=f"b moves, a held: ratio {sel.reverse['ratio']:.3g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("B0 [mT]")
    ax.legend(fontsize=7)
    return fig


def plot_hydro_comparison(cmp):
    """Displacement per cycle and the rectangle's closure error against the wall gap, beside the
    free-space models (:func:`magswim.analysis.hydro_compare.compare_hydrodynamics`)."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    g = cmp.gaps / cmp.radius
    styles = {"rft-paper": ("tab:gray", "--"), "rft-sbt": ("tab:orange", "-."),
              "sbt": ("tab:blue", ":")}
    wall_disp = np.array([r.displacement for r in cmp.wall]) * 1e3
    wall_close = np.array([r.rectangle_closure for r in cmp.wall]) * 1e3
    for ax, y, key, label in ((axes[0], wall_disp, "displacement",
                               "steady displacement per cycle [mm]"),
                              (axes[1], wall_close, "rectangle_closure",
                               "rectangle closure error [mm]")):
        ax.plot(g, y, "o-", color="tab:blue", label="slender body above a wall")
        for name, r in cmp.free.items():
            c, ls = styles.get(name, ("k", "-"))
            ax.axhline(getattr(r, key) * 1e3, color=c, ls=ls, lw=1.2, label=r.description)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # labels on the decades only
        ax.set_xlabel("centreline height above the wall, gap / link radius [-]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    if cmp.gap_10_percent is not None:
        axes[0].axvline(cmp.gap_10_percent / cmp.radius, color="tab:red", lw=0.8)
        axes[0].text(cmp.gap_10_percent / cmp.radius, axes[0].get_ylim()[0],
                     " 10 % change", color="tab:red", fontsize=8, va="bottom")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"The paper's swimmer beyond RFT (links L = 5 mm, a = {cmp.radius * 1e3:.3g} mm,"
                 f" mu = {cmp.viscosity:.3g} Pa s; B0 = 3 mT, 1 Hz)", fontsize=10)
    return fig
