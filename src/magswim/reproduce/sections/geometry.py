"""Geometric control (paper Figs. 3, 4, 5): curl J of the paper's swimmer with the red and black
loops, the control input synthesised along the red loop (eq. 13) and the translation under the
field synthesised from the black loop (eq. 11)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..report import TOLERANCES, Figure, Section, row
from ._common import _rel

if TYPE_CHECKING:
    from ..context import Context


def section_geometry(ctx: Context) -> Section:
    from ...geometry import black_loop, classic_fit, curl_map, red_loop, synthesize_loop
    from ...plotting.geometry import plot_control, plot_curl, plot_loop_report

    n = 121 if ctx.quick else 361
    grid = curl_map(n=n)
    fig = plot_curl(grid, [("red loop", red_loop()), ("black loop", black_loop())])
    fig.suptitle(r"height functions curl $J$ of the paper's swimmer ($\xi_t/\xi_n$ = 1/2; $J$ "
                 "does not depend on the magnetisation) with the red and black loops")
    f_curl = ctx.savefig(fig, "curl_J.png")
    periods = 6 if ctx.quick else 10
    red = synthesize_loop("red", periods=periods)
    black = synthesize_loop("black", periods=periods)
    f_ctrl = ctx.savefig(plot_control(red.synthesis), "control_red.png")
    f_black = ctx.savefig(plot_loop_report(black), "translation_black.png")
    s = Section("Geometric control: curl J, the red and black loops (paper Figs. 3, 4, 5)")
    L = float(red.swimmer.lengths[0])
    s.figures += [
        Figure(f_curl, f"x and y components of curl J over [-pi, 2pi]^2 ({n}x{n} grid, exact "
                       "derivatives) for the paper's swimmer (xi_t/xi_n = 1/2; J does not depend "
                       "on the magnetisation), red loop 0.35 sin(wt - 1.817), 0.53 sin(wt - "
                       "0.7186), black ellipse about (5pi/4, 3pi/4); dashed: theta1 = theta2."),
        Figure(f_ctrl, "Control input u = H^-1 theta_d_dot along the red loop (eq. 13) before and "
                       "after the paper's treatment (low-pass filter keeping the first "
                       "harmonic, normalised by amplitude), with its best (1, sin(wt + phi)) fit; "
                       "B0 = 3 mT, w = 2 pi rad/s."),
        Figure(f_black, "Translation under the field synthesised from the black loop (eq. 11): "
                        "trajectory and orbit in (theta1, theta2)."),
    ]
    rd, bd = red.displacement, black.displacement
    cross = red.synthesis.crossings
    cf_norm = red.synthesis.classic
    cf = classic_fit(red.synthesis.coefficients_filtered)
    tol_m, tol_x = TOLERANCES["methods_rel"], TOLERANCES["exact"]
    how_syn = (f"geometry.synthesize_loop('red', periods={periods}) (paper_swimmer(), w = 2 pi, "
               "n_samples=1024, cutoff=1, treatment='pv')")

    def methods_note(d):
        r = _rel(d.simulated[0], d.stokes[0])
        return (f"relative difference {r:.1e}: " +
                (f"the two methods agree within {tol_m:g}" if r < tol_m else
                 f"the two methods DISAGREE beyond {tol_m:g}"))

    b_ratio = abs(bd.stokes[1] / bd.stokes[0])
    b_angle = float(math.atan2(bd.stokes[1], bd.stokes[0]))
    s.rows += [
        row("red loop: singular crossings per cycle", float(len(cross)), "",
            paper="discontinuity at theta1 = theta2", basis="qualitative", fmt=".0f",
            how=how_syn + ".synthesis.crossings: roots of det H along the loop",
            figure=f_ctrl,
            note=(f"u = H^-1 theta_d_dot has a pole at each crossing (t = "
                  f"{', '.join(f'{c.t:.4f}' for c in cross)} s): the paper's discontinuity"
                  if cross else "no crossing: the paper's discontinuity is NOT reproduced")),
        row("red loop: treated input, relative L2 distance to the best a (1, sin(wt + phi)), "
            "before normalisation", float(cf.distance), "", basis="ours", fmt=".4f",
            how=how_syn + "; geometry.classic_fit of the first-harmonic (principal-value) "
                          "coefficients", figure=f_ctrl,
            note=(f"By/Bx amplitude ratio {cf.ratio:.4f} (1 for the classic input), phi = "
                  f"{cf.phase:.4f} rad")),
        row("red loop: treated input after the paper's per-component normalisation vs "
            "(1, sin(wt + phi)) [relative L2 distance]", float(cf_norm.distance), "",
            paper=0.0, paper_text="matches exactly (0)", basis="by construction", fmt=".1e",
            how=how_syn + ".synthesis.classic", figure=f_ctrl,
            note=(f"by the red loop's symmetry the first harmonic of Bx and the mean of By "
                  f"vanish, so normalising each component by its amplitude gives (1, sin(wt + "
                  f"phi)) exactly: distance {cf_norm.distance:.1e} " +
                  (f"< {tol_x:g}" if cf_norm.distance < tol_x else f"> {tol_x:g}: NOT exact"))),
        row("red loop: displacement per cycle, Stokes vs simulated [L1]",
            [float(rd.stokes[0] / L), float(rd.simulated[0] / L)], "L1", basis="ours",
            fmt=".6f", how=how_syn + ".displacement: area integral of curl J (Stokes) and the "
                                     "full dynamics under u = H^-1 theta_d_dot (simulated)",
            figure=f_curl, note=methods_note(rd)),
        row("black loop: direction of translation [rad]", b_angle, "rad",
            paper="along X_w (no sign given)", basis="qualitative", fmt=".3g",
            ours=f"{'+' if bd.stokes[0] > 0 else '-'}X_w ({b_angle:.4f} rad)",
            how=f"atan2 of the Stokes displacement of geometry.synthesize_loop('black', "
                f"periods={periods})", figure=f_black,
            note=(f"along X_w as in the paper: |y/x| = {b_ratio:.1e} < {TOLERANCES['direction']:g}"
                  f" (sign {'+' if bd.stokes[0] > 0 else '-'}; the paper gives none)"
                  if b_ratio < TOLERANCES["direction"] else
                  f"NOT along X_w: |y/x| = {b_ratio:.1e}")),
        row("black loop: displacement per cycle, Stokes vs simulated [L1]",
            [float(bd.stokes[0] / L), float(bd.simulated[0] / L)], "L1", basis="ours",
            fmt=".6f", how=f"geometry.synthesize_loop('black', periods={periods}).displacement",
            figure=f_black, note=methods_note(bd)),
    ]
    s.numbers = {"red": {"stokes_m": rd.stokes.tolist(), "simulated_m": rd.simulated.tolist(),
                         "line_m": rd.line.tolist(),
                         "crossing_times_s": [float(c.t) for c in cross],
                         "classic_fit": {"distance": float(cf.distance),
                                         "ratio": float(cf.ratio), "phase_rad": float(cf.phase),
                                         "normalised_distance": float(cf_norm.distance)}},
                 "black": {"stokes_m": bd.stokes.tolist(), "simulated_m": bd.simulated.tolist(),
                           "line_m": bd.line.tolist()},
                 "link_length_m": L}
    return s
