"""Limit cycle stability (paper sec. IV-D): the Floquet multipliers at our red-loop fit of Mn_1
beside the paper's two values, with a scan of the multipliers against Mn_1."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ...presets import PAPER
from ..report import TOLERANCES, Figure, Section, row
from ._common import _field_text, _fit, _rel

if TYPE_CHECKING:
    from ..context import Context


def _floquet_figure(ctx: Context, fit, loose):
    """Multipliers against Mn_1 (c2/c1 = 2) with the paper's values and ours at the fit."""
    from ...analysis import scan_magnetoviscous
    from ...plotting.analysis import plot_stability_scan

    n = 12 if ctx.quick else 40
    v = np.geomspace(0.03, 0.6, n)
    sc = scan_magnetoviscous(v, magnetization_ratio=PAPER.magnetization_ratio,
                             drag_ratio=fit.drag_ratio)
    fig = plot_stability_scan(sc, logx=True)
    fig.set_size_inches(6.8, 5.6)
    ax = fig.axes[0]
    mn = float(fit.magnetoviscous)
    mu = np.abs(fit.orbit.multipliers)
    p1, p2 = PAPER.floquet_multipliers
    ax.axvline(mn, color="0.4", lw=0.8, ls=":", zorder=1)
    for val, col, k in ((p1, "C0", 1), (p2, "C1", 2)):
        ax.axhline(val, color=col, lw=0.9, ls="--", zorder=1)
        ax.text(v[-1], val * 2.0, rf"paper: $\mu_{k}$ = {val:g}", color=col, fontsize=7,
                ha="right", va="bottom")
    ax.plot([mn, mn], [p1, p2], "*", ms=13, mfc="gold", mec="k", zorder=8,
            label="the paper's values, at our $Mn_1$ (it states none)")
    ax.plot([mn, mn], mu[:2], "o", ms=9, mfc="none", mec="k", mew=1.5, zorder=8,
            label=rf"ours at the red-loop fit $Mn_1$ = {mn:.4f}")
    if loose is not None:
        # drawn beside the fit: on the log scale it sits a factor ~3 above the paper's star
        ax.plot([mn * 1.15], [loose[1]], "X", ms=8, color="tab:red", zorder=8,
                label=r"$\mu_2$ by finite differences at ode45-like tolerances (at the fit, "
                      "drawn to its right)")
    ax.set_xlim(v[0] * 0.9, v[-1] * 1.1)
    ax.set_ylim(1e-30, 5.0)
    ticks = [t for t in (0.03, 0.05, 0.1, 0.2, 0.3, 0.5) if v[0] <= t <= v[-1]]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.legend(fontsize=6.5, loc="lower left", framealpha=0.9)
    ax.set_title("Floquet multipliers of the stroboscopic map\nunder "
                 f"{_field_text()}\n" + r"$c_2/c_1$ = 2, $\xi_t/\xi_n$ = 1/2, "
                 f"{n} values of $Mn_1$", fontsize=9)
    f = ctx.savefig(fig, "floquet_multipliers.png")
    mu_scan = np.abs(sc.multipliers)
    ok = sc.resolved
    star = None
    m2 = np.where(ok[:, 1], mu_scan[:, 1], np.nan)
    good = np.isfinite(m2)
    if good.sum() >= 2 and np.nanmin(m2) < p2 < np.nanmax(m2):
        # mu_2 falls with Mn_1: interpolate log mu_2 against log Mn_1
        lm, l2 = np.log(v[good])[::-1], np.log(m2[good])[::-1]
        x = float(np.exp(np.interp(math.log(p2), l2, lm)))
        y1 = float(np.exp(np.interp(math.log(x), np.log(v), np.log(mu_scan[:, 0]))))
        star = (x, y1)
    return f, sc, star


def section_floquet(ctx: Context) -> Section:
    from ...analysis import compare_with_paper

    fit = _fit()
    cmp = compare_with_paper(fit, loose=True)
    ours, paper = cmp["ours"], cmp["paper"]
    loose = cmp.get("finite_difference_ode45_defaults")
    orbit = fit.orbit
    mu = np.asarray(orbit.multipliers)
    res = float(orbit.resolution)
    from_l = np.asarray(orbit.from_liouville if orbit.from_liouville is not None
                        else np.zeros(mu.size, bool))
    liou = math.exp(orbit.log_det) / float(mu[0].real)
    f, sc, star = _floquet_figure(ctx, fit, loose)
    s = Section("Limit cycle stability: Floquet multipliers (paper sec. IV-D)")
    s.text = ("The paper does not state the magneto-viscous number; we fit Mn_1 (c2/c1 = 2, "
              "xi_t/xi_n = 1/2) to its red loop and compute the multipliers of the stroboscopic "
              "map at the fit from the variational equations.")
    s.figures.append(Figure(f, "Floquet multipliers |mu_1| > |mu_2| of the steady orbit under "
                               "B0 (1, sin wt) against Mn_1 (c2/c1 = 2, xi_t/xi_n = 1/2; the "
                               "dimensionless swimmer, whose multipliers are those of the SI "
                               "swimmer at the same Mn_1), with the paper's two values (dashed, "
                               "and stars at our fitted Mn_1, since the paper states none), ours "
                               "at the fit (circles) and mu_2 by finite differences at ode45-like "
                               "tolerances (cross). Shaded: below the resolution of the "
                               "eigenvalues; white diamonds: from Liouville's formula."))
    how_fit = ("analysis.fit_red_loop(target=(0.35, -1.817, 0.53, -0.7186), "
               "magnetization_ratio=2, drag_ratio=0.5) (cached: design.paper_fit): least squares "
               "on the first-harmonic phasors of the steady orbit (analysis.floquet, "
               "rtol=1e-11)")
    how_mu = (f"analysis.floquet(paper_swimmer(magnetoviscous={fit.magnetoviscous:.6g}), "
              "classic(3e-3, 2 pi)) at the fit: eigenvalues of the monodromy from the "
              "variational equations (rtol=1e-11, atol=1e-13)")
    tol1 = TOLERANCES["multiplier_1_rel"]
    rel1 = (ours[0] - paper[0]) / paper[0]
    if from_l[1]:
        src2 = (f"below the eigenvalues' resolution {res:.0e}: from Liouville's formula "
                f"exp(int tr Df dt) / mu_1")
    else:
        src2 = (f"an eigenvalue, resolved (|mu_2| = {ours[1]:.2e} > resolution {res:.0e}); "
                f"Liouville's exp(int tr Df dt) / mu_1 = {liou:.5e} agrees to "
                f"{_rel(liou, ours[1]):.0e}")
    note2 = f"{src2}; {paper[1] / ours[1]:.1f} times smaller than the paper's"
    if loose is not None:
        ratio = loose[1] / paper[1]
        note2 += (f"; finite differences at ode45-like tolerances (1e-3/1e-6) give "
                  f"{loose[1]:.1e}, " +
                  ("of the size of the paper's value: it is likely below its computation's "
                   "resolution" if 1 / 3 < ratio < 3 else
                   f"{ratio:.1f} times the paper's value"))
    if star is not None:
        note2 += (f"; the paper's mu_2 would need Mn_1 ~ {star[0]:.3f}, where mu_1 = "
                  f"{star[1]:.3f} (scan of the figure)")
    stable = max(ours) < 1.0
    s.rows += [
        row("fitted Mn_1 (red loop)", float(fit.magnetoviscous), "", basis="ours",
            fmt=".5f", how=how_fit, figure=f,
            note=(f"the paper states no magnetisation; residual "
                  f"{float(np.linalg.norm(fit.residual)):.4f} rad on the phasors, amplitudes "
                  f"{fit.amplitude[0]:.4f}, {fit.amplitude[1]:.4f} rad and phases "
                  f"{fit.phase[0]:.4f}, {fit.phase[1]:.4f} rad at the fit")),
        row("Floquet multiplier 1", float(ours[0]), "", paper=float(paper[0]), basis="comparison",
            fmt=".5f", paper_fmt="g", how=how_mu, figure=f,
            note=(f"{100 * rel1:+.2f} %: {'within' if abs(rel1) <= tol1 else 'OUTSIDE'} the "
                  f"{100 * tol1:g} % tolerance")),
        row("Floquet multiplier 2", float(ours[1]), "", paper=float(paper[1]),
            basis="comparison", fmt=".4e", paper_fmt="g", how=how_mu, figure=f, note=note2),
        row("limit cycle: largest |multiplier|", float(max(ours)), "",
            paper="locally asymptotically stable", basis="qualitative",
            ours=f"{orbit.classification} (max |mu| = {max(ours):.4f})", how=how_mu, figure=f,
            note=("both multipliers < 1: locally asymptotically stable, as in the paper"
                  if stable else "a multiplier >= 1: NOT stable")),
    ]
    cmp["resolution"] = res
    cmp["from_liouville"] = from_l.tolist()
    cmp["liouville_mu2"] = liou
    cmp["scan"] = {"magnetoviscous": sc.values.tolist(),
                   "abs_mu": np.abs(sc.multipliers).tolist(),
                   "resolved": sc.resolved.tolist(), "resolution": sc.resolution.tolist()}
    if star is not None:
        cmp["paper_mu2_at"] = {"magnetoviscous": star[0], "mu1": star[1]}
    s.numbers = cmp
    return s
