"""Optimal magnetisation (paper sec. IV-C): the steady displacement per cycle over a grid of the
links' magneto-viscous numbers, and where its optimum lies against the fabrication limit
c2/c1 = 2."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..report import TOLERANCES, Figure, Section, row

if TYPE_CHECKING:
    from ..context import Context


def section_design(ctx: Context) -> Section:
    from ...design import sweep_magnetizations
    from ...plotting.analysis import plot_design_heatmap

    n = 12 if ctx.quick else 50
    periods = 10 if ctx.quick else 20
    grid = np.linspace(0.02, 1.0, n)
    res = sweep_magnetizations(grid, grid, max_ratio=2.0, periods=periods,
                               refine=not ctx.quick)
    fig = plot_design_heatmap(res)
    fig.axes[0].set_title(r"steady $|\Delta x|$ per cycle under $B_0(1, \sin\omega t)$; "
                          r"fabrication limit $1/2 \leq c_2/c_1 \leq 2$", fontsize=9)
    f = ctx.savefig(fig, "magnetization_sweep.png")
    opt = res.optimum or res.best_grid
    ratio = float(opt.c2 / opt.c1)
    i = int(np.argmin(np.abs(res.c1 - res.best_grid.c1)))
    j = int(np.argmin(np.abs(res.c2 - res.best_grid.c2)))
    col = np.abs(res.dx[i])
    feas = res.feasible[i]
    if res.optimum is not None:
        on = bool(res.optimum.on_constraint)
        basis_txt = (f"refined optimum (SLSQP on the exact steady |dx|): ratio {ratio:.4f}, " +
                     (f"on the limit (|log(ratio/2)| < {TOLERANCES['ratio_on_limit_log']:g})"
                      if on else "an interior optimum, NOT on the limit"))
    else:
        nxt = res.c2[j + 1] / res.c1[i] if j + 1 < len(res.c2) else math.inf
        on = j + 1 >= len(res.c2) or not feas[j + 1]
        basis_txt = (f"quick mode: best cell of the {n}x{n} grid, no refinement; " +
                     (f"the next cell up in c2 (ratio {nxt:.3f}) is infeasible, so the best cell "
                      f"is on the limit to the grid step {grid[1] - grid[0]:.3f}" if on else
                      "NOT on the limit at grid resolution"))
    idx = np.arange(col.size)
    upper = res.c2 >= res.c1[i]  # |dx| vanishes at c2 = c1 (equal links) and grows both ways
    inside = col[feas & upper & (idx <= j)]
    beyond = col[upper & (idx >= j)]
    grows = bool(inside.size >= 2 and np.all(np.diff(inside) > 0))
    keeps = bool(beyond.size >= 2 and np.all(np.diff(beyond) > 0))
    grow_txt = (f"; along c1 = {res.c1[i]:.3f}, |dx| "
                + ("grows with c2 from c2 = c1 up to the best cell" if grows else
                   "does NOT grow monotonically with c2 from c2 = c1 up to the best cell")
                + ("" if beyond.size < 2 else
                   (" and keeps growing beyond it (infeasible cells): the fabrication limit is "
                    "what stops it" if keeps else ", but not beyond it")))
    s = Section("Optimal magnetisation (paper sec. IV-C)")
    s.figures.append(Figure(f, f"Steady |x| per cycle (in L1) under B0 (1, sin wt) over a "
                               f"{n}x{n} grid of tangential magneto-viscous numbers (c1, c2), "
                               f"{periods} periods from q(0) = 0, last period measured; dashed: "
                               "the fabrication limit c2/c1 = 2 (and 1/2); star: optimum; "
                               "circle: the paper's swimmer (c2/c1 = 2 the paper's, c1 = Mn_1 our "
                               "fit)."))
    s.rows.append(row(
        "optimal ratio c2/c1 (within the fabrication limit 2)", ratio, "", paper=2.0,
        basis="comparison", fmt=".4f", paper_fmt="g",
        how=(f"design.sweep_magnetizations(linspace(0.02, 1, {n}) x 2, max_ratio=2, "
             f"periods={periods}, refine={not ctx.quick}): |dx| over the last period from "
             "q(0) = 0 (simulate_batch, Dop853 rtol=1e-6)"), figure=f,
        note=basis_txt + grow_txt))
    s.numbers = {"optimum": opt.to_dict(), "ratio": ratio, "grid": grid.tolist(),
                 "periods": periods, "refined": res.optimum is not None,
                 "on_limit": bool(on), "paper": res.paper}
    return s
