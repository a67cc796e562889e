"""Steady swimming under B0 (1, sin wt): the translation of the paper's swimmer on its limit cycle
(paper Figs. 4 and 7a) and the limit cycle reached from a grid of initial orientations (paper
Fig. 6)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ...presets import PAPER
from ...simulate.api import Dop853, simulate_batch
from ..report import TOLERANCES, Figure, Section, row
from ._common import _FIELD_PLAIN, _field_text, _fit, _harmonics, _steady, _steady_periods, _wrap

if TYPE_CHECKING:
    from ..context import Context


def section_translation(ctx: Context) -> Section:
    from ...plotting.trajectory import plot_path, plot_states

    sw, u, T, tr = _steady(ctx)
    n = _steady_periods(ctx)
    last = tr.t >= tr.t[-1] - T - 1e-12
    h = _harmonics(tr.t[last][:-1], tr.theta[last][:-1], PAPER.omega)
    d = tr.per_period_displacement()[-1]
    mn = PAPER.magnetoviscous
    fit_mn = float(_fit().magnetoviscous)
    s = Section("Translation under B0 (1, sin wt) (paper Figs. 4 and 7a)")
    s.text = (f"Two equal links of {sw.lengths[0] * 1e3:.0f} mm, c2/c1 = 2, xi_t/xi_n = 1/2, "
              f"m_n = 0, Mn_1 = {mn:g}, {_FIELD_PLAIN}, started straight along X_w.")
    title = (f"translation under {_field_text()}\n$Mn_1$ = {mn:g}, $c_2/c_1$ = 2, "
             rf"$\xi_t/\xi_n$ = 1/2; t = 0-{tr.t[-1]:.0f} s")
    f1 = ctx.savefig(plot_path(tr, snapshots=8, title=title), "translation_path.png")
    f2 = ctx.savefig(plot_states(tr, title=title), "translation_states.png")
    s.figures += [Figure(f1, "Translation trajectory using B = B0 (1, sin wt): path of the "
                             "swimmer and snapshots; " + s.text),
                  Figure(f2, "Link angles, position and field against time; " + s.text)]
    pa = PAPER.red_loop
    how = (f"first harmonic a sin(w t + phi) (period mean of theta exp(-i w t)) over the last "
           f"of {n} periods of simulate(paper_swimmer(magnetoviscous={mn:g}), "
           f"classic({PAPER.b0:g}, 2 pi), (0, {n} T), q0 = 0, Dop853(rtol=1e-10, atol=1e-12), "
           "points_per_period=200)")
    construct = (f"by construction: Mn_1 = {mn:g} is our red-loop fit ({fit_mn:.4f}) rounded, "
                 "chosen to reproduce these four numbers")
    for link, (amp, ph) in enumerate(h):
        for kind, ours, paper, tol in (("amplitude", amp, pa[2 * link], "theta_amplitude_rad"),
                                       ("phase", ph, pa[2 * link + 1], "theta_phase_rad")):
            diff = _wrap(ours - paper) if kind == "phase" else ours - paper
            lim = TOLERANCES[tol]
            verdict = "within" if abs(diff) <= lim else "OUTSIDE"
            s.rows.append(row(
                f"theta{link + 1} {kind} [rad]", ours, "rad", paper=paper, basis="by construction",
                how=how, figure=f2, fmt=".4f", paper_fmt=".4g",
                note=f"{construct}; |difference| {abs(diff):.3g} rad, {verdict} the fit's "
                     f"{lim} rad"))
    dir_tol = TOLERANCES["direction"]
    angle = float(math.atan2(d[1], d[0]))
    plus = d[0] > 0 and abs(d[1] / d[0]) < dir_tol
    s.rows += [
        row("direction of translation [rad]", angle, "rad", paper=0.0, basis="qualitative",
            paper_text="+X_w (0 rad)",
            ours=f"{'+' if d[0] > 0 else '-'}X_w ({angle:.1e} rad)",
            how="atan2(dy, dx) of the last period's displacement of the run above",
            figure=f1,
            note=(f"+X_w as in the paper: |dy/dx| = {abs(d[1] / d[0]):.1e} < {dir_tol:g}" if plus
                  else f"NOT +X_w to {dir_tol:g}: dx = {d[0]:.3e} m, |dy/dx| = "
                       f"{abs(d[1] / d[0]):.1e}")),
        row("displacement per period [mm]", float(d[0] * 1e3), "mm", basis="ours",
            how="x(t + T) - x(t) of the free end of link 1 over the last period of the run "
                "above", figure=f1,
            note=f"steady (the last of {n} periods; the cycle contracts by the dominant "
                 f"multiplier ~0.06 per period), at Mn_1 = {mn:g}"),
    ]
    s.numbers = {"harmonics_rad": h, "displacement_per_period_m": d.tolist(), "periods": n,
                 "magnetoviscous": mn}
    return s


def section_limit_cycles(ctx: Context) -> Section:
    import matplotlib.pyplot as plt

    sw, u, T, tr = _steady(ctx)
    n = 6 if ctx.quick else 12
    g = np.linspace(-np.pi, np.pi, n, endpoint=False) + np.pi / n
    th1, th2 = np.meshgrid(g, g)
    q0 = np.zeros((th1.size, 4))
    q0[:, 2] = th1.ravel()
    q0[:, 3] = th2.ravel()
    periods = 10 if ctx.quick else 20
    batch = simulate_batch(sw, u, (0, periods * T), q0, method=Dop853(rtol=1e-8, atol=1e-10),
                           points_per_period=40)
    ref = tr.theta[-1]
    final = batch.q[:, -1, 2:]
    wrapped = np.mod(final - ref + np.pi, 2 * np.pi) - np.pi
    dist = np.abs(wrapped).max(axis=1)
    tol = TOLERANCES["converged_rad"]
    converged = dist < tol
    fig, ax = plt.subplots(figsize=(6, 5.8), constrained_layout=True)
    for i in range(len(batch)):
        th = batch.q[i, :, 2:]
        ax.plot(th[:, 0], th[:, 1], "-", lw=0.6, color="0.6",
                label="flows" if i == 0 else None)
        ax.plot(th[0, 0], th[0, 1], ".", color="0.3", ms=4,
                label=r"initial $(\theta_1(0), \theta_2(0))$" if i == 0 else None)
    last = tr.t >= tr.t[-1] - T
    cyc = tr.theta[last]
    k = np.round((cyc.mean(axis=0)) / (2 * np.pi))
    first = True
    for s1 in (-1, 0, 1):
        for s2 in (-1, 0, 1):
            ax.plot(cyc[:, 0] - 2 * np.pi * (k[0] - s1), cyc[:, 1] - 2 * np.pi * (k[1] - s2),
                    "r-", lw=2, zorder=5, label=r"limit cycle (and its $2\pi$ copies)"
                    if first else None)
            first = False
    ax.set_xlim(-2 * np.pi, 2 * np.pi)
    ax.set_ylim(-2 * np.pi, 2 * np.pi)
    ax.set_xlabel(r"$\theta_1$ [rad]")
    ax.set_ylabel(r"$\theta_2$ [rad]")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper left", framealpha=0.9)
    ax.set_title(f"orientation flows under {_field_text()}\nfrom a {n}x{n} grid of initial "
                 f"orientations, {periods} periods", fontsize=9)
    f = ctx.savefig(fig, "limit_cycles.png")
    s = Section("Limit cycles from many initial orientations (paper Fig. 6)")
    s.figures.append(Figure(f, f"Orientation flows from a {n}x{n} grid of initial orientations "
                               f"over [-pi, pi]^2 under B0 (1, sin wt), {periods} periods; red: "
                               "the limit cycle (modulo 2 pi)."))
    frac = float(converged.mean())
    k_ok, k_all = int(converged.sum()), int(converged.size)
    note = (f"consistent with the paper: all {k_all} orbits are within {tol:g} rad of the cycle "
            f"(mod 2 pi) after {periods} periods (worst {dist.max():.1e} rad)" if k_ok == k_all
            else f"{k_all - k_ok} of {k_all} orbits are not within {tol:g} rad of the cycle after "
                 f"{periods} periods (worst {dist.max():.1e} rad): not (yet) what the paper shows")
    s.rows.append(row(
        "initial orientations reaching the cycle (mod 2 pi) [fraction]", frac, "",
        paper="all converge", basis="qualitative", ours=f"{k_ok}/{k_all}",
        how=f"simulate_batch(paper_swimmer(), classic(3e-3, 2 pi), (0, {periods} T), {n}x{n} "
            "grid of (theta1, theta2) at the centres of [-pi, pi]^2 cells, Dop853(rtol=1e-8, "
            f"atol=1e-10)); max |wrap(theta(t_end) - theta_cycle)| < {tol:g} rad",
        figure=f, note=note))
    s.numbers = {"fraction_converged": frac, "grid": n, "periods": periods,
                 "max_distance_rad": float(dist.max())}
    return s
