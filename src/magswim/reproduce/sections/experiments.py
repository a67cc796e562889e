"""The paper's experiments: the open-loop rectangle (eq. 14), a planned square and the turn in
place (paper Fig. 8 b, c), and the turning time of one link against its magnetisation (paper
Fig. 9)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ...fields.program import classic, switched
from ...presets import PAPER, paper_swimmer
from ...simulate.api import Dop853, simulate
from ..report import TOLERANCES, Figure, Section, row

if TYPE_CHECKING:
    from ..context import Context


def _centroid_at(tr, times) -> np.ndarray:
    c = tr.centroid()
    idx = [int(np.argmin(np.abs(tr.t - tk))) for tk in times]
    return c[idx]


def section_trajectories(ctx: Context) -> Section:
    from ...plotting.trajectory import plot_path

    sw = paper_swimmer()
    u = classic(PAPER.b0, PAPER.omega)
    T = u.period
    assert T is not None  # classic() is periodic
    per_side = 4 if ctx.quick else 10
    times = [k * per_side * T for k in range(5)]
    rect = switched([u.rotated(k * math.pi / 2) for k in range(4)], times)
    tr_r = simulate(sw, rect, (0, times[-1]), np.zeros(4), method=Dop853())
    w_slow = PAPER.omega * PAPER.omega_slow_factor
    n_turn = 10 if ctx.quick else 20
    tr_t = simulate(sw, u.rotating(w_slow), (0, n_turn * T), np.zeros(4), method=Dop853())
    f1 = ctx.savefig(plot_path(tr_r, snapshots=8, title=(
        r"rectangle (eq. 14): $u = R_{k\pi/2}\, B_0 (1, \sin\omega t)$ on $[t_k, t_{k+1})$, "
        f"{per_side} periods per side\n$B_0$ = {PAPER.b0 * 1e3:.3g} mT, "
        r"$\omega$ = $2\pi$ rad/s")), "rectangle.png")
    f2 = ctx.savefig(plot_path(tr_t, snapshots=8, title=(
        r"turn in place: $u_{rot} = R_{\omega_{slow} t}\, B_0 (1, \sin\omega t)$, "
        r"$\omega_{slow} = \omega/10$" + f", {n_turn} periods\n$B_0$ = {PAPER.b0 * 1e3:.3g} mT, "
        r"$\omega$ = $2\pi$ rad/s")), "turn_in_place.png")
    corners = _centroid_at(tr_r, times)
    sides = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    closure = float(np.linalg.norm(corners[-1] - corners[0]))
    ct = tr_t.centroid()
    heading = np.unwrap(tr_t.theta.mean(axis=1))
    turned = float(heading[-1] - heading[0])
    field_turn = float(w_slow * n_turn * T)
    drift = float(np.linalg.norm(ct[-1] - ct[0]))
    from ...planning import plan_rectangle
    from ...plotting.planning import plot_plan

    plan = plan_rectangle(5e-3)
    pm = plan.to_dict()["metrics"]
    f3 = ctx.savefig(plot_plan(plan, title=(
        r"planned 5 mm square: $R_{\varphi_k}\, B_0 (1, \sin\omega t)$ with steered angles "
        rf"$\varphi_k$, $B_0$ = {PAPER.b0 * 1e3:.3g} mT, $\omega$ = $2\pi$ rad/s"
        f"\nworst corner error {pm['max_corner_error_m'] * 1e3:.3f} mm, max cross-track "
        f"{pm['max_cross_track_m'] * 1e3:.2f} mm, {pm['total_time_s']:.1f} s")),
        "rectangle_planned.png")
    s = Section("Rectangle and turn in place (paper Fig. 8 b, c; eqs. 14 and u_rot)")
    s.figures += [
        Figure(f1, f"Rectangle: u(t) = R_(k pi/2) B0 (1, sin wt) on [t_k, t_k+1), {per_side} "
                   f"periods per side, B0 = 3 mT, w = 2 pi rad/s."),
        Figure(f2, f"Turn in place: u_rot = R_(w_slow t) B0 (1, sin wt), w_slow = w/10, "
                   f"{n_turn} periods."),
        Figure(f3, "A planned 5 mm square: switching times t_1..t_3 from the simulated steady "
                   "speed and the measured transient after each pi/2 switch "
                   f"(t = {', '.join(f'{v:.2f}' for v in plan.switch_times)} s), the field "
                   "steered to hit the corners; B0 = 3 mT, w = 2 pi rad/s."),
    ]
    later = sides[1:]
    mean_side = float(sides.mean())
    closes = closure < TOLERANCES["methods_rel"] * mean_side
    how_r = (f"simulate(paper_swimmer(), switched([classic(3e-3, 2 pi).rotated(k pi/2)], t_k = k "
             f"{per_side} T), (0, {4 * per_side} T), q0 = 0, Dop853()); length-weighted "
             "centroid at t_k")
    s.rows += [
        row("rectangle side lengths [mm]", (sides * 1e3).tolist(), "mm", basis="ours",
            how=how_r, figure=f1, fmt=".3f",
            note=(f"the first side ({sides[0] * 1e3:.3f} mm) includes the start from rest; the "
                  f"other three agree to {np.ptp(later) * 1e3:.1e} mm")),
        row("rectangle closure error [mm]", closure * 1e3, "mm", paper="imperfect in experiment",
            basis="qualitative", how=how_r + "; |c(t_4) - c(t_0)|", figure=f1, fmt=".3f",
            note=(f"open loop, the transients after each switch included: the path ends "
                  f"{closure * 1e3:.2f} mm ({100 * closure / mean_side:.0f} % of a side) from "
                  "its start, so the open-loop rectangle does not close either"
                  if not closes else "the open-loop rectangle closes to "
                                     f"{TOLERANCES['methods_rel']:g} of a side")),
        row("planned 5 mm square: worst corner error [mm]", pm["max_corner_error_m"] * 1e3,
            "mm", basis="ours", fmt=".4f",
            how="planning.plan_rectangle(5e-3): switch times from the characterised steady "
                "speed and transients, simulated; max over the switch-instant errors and the "
                "arrival error", figure=f3,
            note=(f"switch times from the model; max cross-track "
                  f"{pm['max_cross_track_m'] * 1e3:.3f} mm, arrival "
                  f"{pm['arrival_error_m'] * 1e3:.4f} mm")),
        row("turn in place: heading change [rad]", turned, "rad", paper="continuous rotation",
            basis="qualitative", fmt=".3f",
            how=f"simulate(paper_swimmer(), classic(3e-3, 2 pi).rotating(2 pi/10), (0, {n_turn} "
                "T), q0 = 0, Dop853()); unwrapped mean link angle, last minus first",
            figure=f2,
            note=(f"the field turned by {field_turn:.3f} rad, the swimmer by {turned:.3f} rad "
                  f"({100 * turned / field_turn:.0f} %); centroid drift "
                  f"{drift * 1e3:.2f} mm")),
    ]
    s.numbers = {"periods_per_side": per_side, "turn_periods": n_turn,
                 "corners_m": corners.tolist(), "plan": pm}
    return s


def section_turning(ctx: Context) -> Section:
    from ...lab.calibration import TurningTest, simulate_turning
    from ...plotting.lab import plot_turning_time

    test = TurningTest()
    hs = np.geomspace(3e4, 3e5, 4 if ctx.quick else 8)
    ts = np.array([simulate_turning(h, test)[2] for h in hs])
    fig = plot_turning_time(test, simulated=(hs, ts))
    fig.axes[0].set_title(
        rf"turning-time test: link $l$ = {test.length * 1e3:.3g} mm, $B$ = {test.b * 1e3:.3g} "
        rf"mT, $\xi_n$ = {test.xi_n:.3g} Pa s, from {math.degrees(test.psi0):.0f} to "
        f"{math.degrees(test.psi_end):.0f} deg", fontsize=9)
    f = ctx.savefig(fig, "turning_time.png")
    slope = float(np.polyfit(np.log(hs), np.log(ts), 1)[0])
    closed = test.constant / hs
    dev = float(np.max(np.abs(ts / closed - 1.0)))
    s = Section("Turning time against magnetisation (paper Fig. 9)")
    s.figures.append(Figure(f, f"Time for a single {test.length * 1e3:.0f} mm link in glycerin "
                               f"(xi_n = {test.xi_n} Pa s) to turn from 90 to 5 degrees towards "
                               f"a {test.b * 1e3:.0f} mT field, against its magnetisation."))
    s.rows.append(row(
        "turning time vs magnetisation: exponent of t ~ h^k", slope, "",
        paper="inversely related", basis="by construction", ours=f"t ~ h^{slope:.4f}",
        how=f"lab.calibration.simulate_turning(h, TurningTest()) for h in geomspace(3e4, 3e5, "
            f"{hs.size}) A/m (N-link model, Dopri5 rtol=1e-11); numpy.polyfit(log h, log t, 1)",
        figure=f,
        note=(f"an identity of the model, not a comparison with the paper's measurements: the "
              f"turning rate is proportional to h, so t = C/h exactly (C = xi_n l^3 "
              f"ln(tan(psi0/2)/tan(psi_end/2)) / (12 V B) = {test.constant:.4g} s A/m); the "
              f"simulated times are within {dev:.1e} of C/h")))
    s.numbers = {"magnetization_A_per_m": hs.tolist(), "turning_time_s": ts.tolist(),
                 "closed_form_s": closed.tolist()}
    return s
