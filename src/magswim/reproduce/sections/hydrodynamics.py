"""Beyond resistive force theory (the question the paper left open): the paper's swimmer with the
links' hydrodynamic interaction (nonlocal slender body) and above a wall, against RFT."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...presets import PAPER
from ..report import Figure, Section, row

if TYPE_CHECKING:
    from ..context import Context


def section_hydrodynamics(ctx: Context) -> Section:
    """The question the paper left open: RFT against the links' interaction and the wall."""
    from ...analysis.hydro_compare import compare_hydrodynamics
    from ...plotting.analysis import plot_hydro_comparison

    a, L = PAPER.link_radius, PAPER.link_length
    gaps = np.geomspace(2 * a, 4 * L, 4 if ctx.quick else 8)
    cmp = compare_hydrodynamics(gaps, transient=12 if ctx.quick else 30,
                                side_periods=10)
    f = ctx.savefig(plot_hydro_comparison(cmp), "hydrodynamics.png")
    s = Section("Beyond resistive force theory: the links' interaction and the wall")
    s.figures.append(Figure(f, "Steady displacement per cycle and the rectangle's closure error "
                               "of the paper's swimmer against the wall gap (slender body above "
                               "a wall), beside the free-space models: RFT with the paper's drag "
                               "ratio 1/2, RFT with the links' slender-body coefficients, and the "
                               "nonlocal slender-body model."))
    free, wall = cmp.free, cmp.wall
    how = (f"analysis.compare_hydrodynamics(gaps = {gaps.size} values in [2a, 4L], a = "
           f"{a * 1e3:.3g} mm): simulate() of the paper's swimmer with Swimmer(hydrodynamics=...),"
           f" {cmp.info['transient_periods']} periods from rest")
    rft, sbt = free["rft-paper"], free["sbt"]
    s.rows.append(row(
        "displacement per cycle, nonlocal slender body (free space)", sbt.displacement * 1e3,
        "mm", basis="ours", how=how, figure=f, fmt=".4f",
        note=(f"{sbt.displacement / rft.displacement:.2f} of RFT with the paper's drag ratio "
              f"({rft.displacement * 1e3:.4f} mm) and "
              f"{sbt.displacement / free['rft-sbt'].displacement:.2f}"
              f" of RFT with the links' own slender-body coefficients "
              f"({free['rft-sbt'].displacement * 1e3:.4f} mm): the drag ratio explains most of "
              f"the difference, the links' interaction the rest")))
    s.rows.append(row(
        "dominant Floquet multiplier, slender body (free space)", float(sbt.multipliers[0]), "",
        paper=PAPER.floquet_multipliers[0], basis="ours", how=how + "; central differences of"
        " the stroboscopic map", figure=f,
        note=(f"RFT (paper's ratio) by the same route: {rft.multipliers[0]:.4f}; the paper's "
              "number is an RFT computation, so this row shows how far the model moves it")))
    near = wall[0]
    change = near.displacement / sbt.displacement - 1.0
    s.rows.append(row(
        f"wall at gap {near.gap * 1e3:.3g} mm (= 2 radii): change of the displacement per cycle",
        change * 100, "%", basis="ours", how=how, figure=f, fmt=".3g",
        note=("a swimmer resting on the dish's bottom" + (
            f"; the wall changes the speed by 10 % at a gap of {cmp.gap_10_percent * 1e3:.3g} mm"
            f" ({cmp.gap_10_percent / a:.3g} radii)" if cmp.gap_10_percent else
            "; the change stays on one side of 10 % over the gaps computed"))))
    rel_free = sbt.rectangle_closure / sbt.rectangle_side
    rel_wall = near.rectangle_closure / near.rectangle_side
    verdict = ("larger" if rel_wall > 1.1 * rel_free else
               "smaller" if rel_wall < rel_free / 1.1 else "about the same")
    s.rows.append(row(
        "rectangle closure error / side, slender body: near the wall (free space)",
        rel_wall, "", basis="ours", how=how + "; paper eq. 14 with 10 periods per side, the "
        "chain's centroid at the switching times", figure=f, fmt=".3f",
        note=(f"free space {rel_free:.3f}, RFT (paper's ratio) "
              f"{rft.rectangle_closure / rft.rectangle_side:.3f}: near the wall the closure "
              f"error is {verdict} (within 10 % counts as the same); the wall "
              + ("adds to" if verdict == "larger" else "does not explain")
              + " the rectangle's drift in this model (the swimmer is held in its plane)")))
    s.numbers = cmp.to_dict()
    return s
