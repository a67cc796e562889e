"""Hydrodynamics beyond RFT (magswim.hydro): tabulation, tabulated evaluation, direct evaluation.

Targets (each printed with PASS or FAIL):

* tabulating the paper's two-link swimmer (5 mm links, radius 0.25 mm) in the SlenderBody
  model (16 panels per link, tolerance 1e-8, ``|phi| <= 0.9 pi``) takes < 2 s (also printed:
  with a wall, and with a cargo whose 192 surface points interact with the links);
* evaluating the tabulated resistance and solving for the velocity, batched over many joint
  angles, costs within 3x of magswim's RFT kernel doing the same (``magswim.model.rhs``, the
  compiled O(N) sweep, per call on the same batch);
* one direct (untabulated) right-hand side of a 10-link SlenderBody chain with 16 panels per
  link takes < 5 ms.

Every time is the best of several runs after a warm-up call (compilation excluded), with ratios
against baselines measured in the same process, with BLAS limited to one thread. Run
``python benchmarks/bench_hydro.py [--quick]`` (or ``python benchmarks/run.py``).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from _timing import best_of
from threadpoolctl import threadpool_limits

from magswim.hydro import (
    RFT,
    Cargo,
    SlenderBody,
    Wall,
    chain_velocity,
    joint_spring_torques,
    tabulate_two_link,
)
from magswim.model import kernels, rhs
from magswim.presets import PAPER, magnetic_filament, paper_swimmer


def _torques(theta, sw, u):
    mt, mn = sw.moments_t, sw.moments_n
    c, s = np.cos(theta), np.sin(theta)
    return (-mt * s - mn * c) * u[..., :1] + (mt * c - mn * s) * u[..., 1:]


def bench_tabulation(report, quick: bool):
    sw = paper_swimmer()
    rep = 2 if quick else 5
    rows = []
    sb = SlenderBody(PAPER.viscosity, PAPER.link_radius)
    for name, model, cargo in (
        ("RFT (paper)", RFT(tuple(sw.xi_t), tuple(sw.xi_n)), None),
        ("SlenderBody", sb, None),
        ("SlenderBody + wall (gap 2a)", SlenderBody(PAPER.viscosity, PAPER.link_radius,
                                                    wall=Wall(2 * PAPER.link_radius)), None),
        # the sphere's 192 regularised point forces solved with the 32 panels
        ("SlenderBody + cargo a = 0.25 mm", sb, Cargo(2.5e-4, PAPER.viscosity)),
    ):
        tab = tabulate_two_link(sw.lengths, model, cargo)
        t = best_of(lambda model=model, cargo=cargo: tabulate_two_link(sw.lengths, model, cargo),
                    repeat=rep if cargo is None else 2)
        rows.append((name, t, tab))
    base = rows[0][1]
    for name, t, tab in rows:
        report(f"tabulate two links | {name:31s} {t * 1e3:8.1f} ms  degree {tab.degree:3d}  "
               f"max error {tab.max_error:.1e}  ({tab.n_evaluations} direct evaluations, "
               f"x{t / base:.1f} of RFT)")
    t_sb, tab_sb = rows[1][1], rows[1][2]
    ok = t_sb < 2.0 and tab_sb.max_error <= 1e-8
    report(f"  target SlenderBody tabulation < 2 s at error <= 1e-8: {t_sb:.3f} s "
           f"{'PASS' if ok else 'FAIL'}")
    return tab_sb


def bench_tabulated_evaluation(report, tab, quick: bool):
    sw = paper_swimmer()
    n = 2000 if quick else 20_000
    rng = np.random.default_rng(0)
    th = np.empty((n, 2))
    th[:, 0] = rng.uniform(-math.pi, math.pi, n)
    th[:, 1] = th[:, 0] + rng.uniform(-tab.phi_max, tab.phi_max, n)
    u = rng.normal(size=(n, 2)) * PAPER.b0
    tq = _torques(th, sw, u)
    # accuracy of the table path against the direct model on a subset
    sub = slice(0, 50)
    direct = chain_velocity(th[sub], sw.lengths, tq[sub], tab.model)
    err = np.abs(tab.velocity(th[sub], tq[sub]) - direct).max() / np.abs(direct).max()
    par = np.ascontiguousarray(np.broadcast_to(sw.packed(), (n, kernels.NPAR, 2)))
    out3 = np.empty((n, 4, 3))
    out = np.empty((n, 4))
    thc, tqc = np.ascontiguousarray(th), np.ascontiguousarray(tq)
    rep = 5 if quick else 20
    t_rft = best_of(lambda: rhs(th, u, sw), repeat=rep)
    t_rft_raw = best_of(lambda: kernels.mobility_many(thc, par, out3), repeat=rep)
    t_tab = best_of(lambda: tab.velocity(th, tq), repeat=rep)
    t_tab_raw = best_of(lambda: tab.velocity_into(thc, tqc, out), repeat=rep)
    report(f"batch of {n} joint angles | RFT magswim.model.rhs (public)      "
           f"{t_rft / n * 1e9:7.1f} ns per sample")
    report(f"batch of {n} joint angles | RFT kernels.mobility_many (raw)     "
           f"{t_rft_raw / n * 1e9:7.1f} ns per sample")
    report(f"batch of {n} joint angles | SlenderBody table .velocity         "
           f"{t_tab / n * 1e9:7.1f} ns per sample  x{t_tab / t_rft:.2f} of RFT rhs  "
           f"(error vs direct {err:.1e})")
    report(f"batch of {n} joint angles | SlenderBody table .velocity_into    "
           f"{t_tab_raw / n * 1e9:7.1f} ns per sample  x{t_tab_raw / t_rft_raw:.2f} of the raw "
           f"RFT kernel")
    ratio = t_tab / t_rft
    ok = ratio <= 3.0 and err <= 1e-6
    report(f"  target tabulated evaluation + solve within 3x of RFT: x{ratio:.2f} "
           f"{'PASS' if ok else 'FAIL'}")


def bench_direct(report, quick: bool):
    n = 10
    fil = magnetic_filament(n)  # 4 mm filament, radius 20 um, 10 links of 0.4 mm
    L = fil.lengths
    a = 4e-3 / 200.0
    rng = np.random.default_rng(1)
    th = np.cumsum(rng.uniform(-0.3, 0.3, n))
    u = np.array([3e-3, 1e-3])
    tq = _torques(th, fil, u) + joint_spring_torques(th, fil.stiffness, fil.rest_angles)
    rep = 5 if quick else 20
    rows = [
        ("RFT, magswim.model.rhs", best_of(lambda: rhs(th, u, fil), repeat=rep)),
        ("RFT, hydro.chain_velocity", best_of(
            lambda: chain_velocity(th, L, tq, RFT(tuple(fil.xi_t), tuple(fil.xi_n))),
            repeat=rep)),
    ]
    sb = SlenderBody(1.0, a, 16)
    t_sb = best_of(lambda: chain_velocity(th, L, tq, sb), repeat=rep)
    rows.append(("SlenderBody, 16 panels/link", t_sb))
    sbw = SlenderBody(1.0, a, 16, wall=Wall(3 * a))
    rows.append(("SlenderBody + wall, 16 panels/link",
                 best_of(lambda: chain_velocity(th, L, tq, sbw), repeat=max(2, rep // 4))))
    base = rows[0][1]
    for name, t in rows:
        report(f"direct RHS, N = 10 | {name:36s} {t * 1e3:8.3f} ms  x{t / base:8.1f}")
    ok = t_sb < 5e-3
    report(f"  target SlenderBody N = 10 x 16 points direct RHS < 5 ms: {t_sb * 1e3:.2f} ms "
           f"{'PASS' if ok else 'FAIL'}")


def bench_one_period(report):
    """One period of the paper's swimmer through ``simulate`` (compiled Dop853 at rtol 1e-10,
    from rest, the end state only): SlenderBody (the tabulated path) against RFT. The two are
    checked first against an independent scipy integration of each model's generalised
    velocity (``hydro.chain_velocity``), so the timed runs are at a known accuracy."""
    from scipy.integrate import solve_ivp

    from magswim.fields import classic
    from magswim.hydro import RFT, SlenderBody, chain_velocity
    from magswim.model import Swimmer
    from magswim.simulate import Dop853, simulate

    base = paper_swimmer()
    u = classic(PAPER.b0, PAPER.omega)
    T = 2 * math.pi / PAPER.omega
    models = {"RFT (paper)": (base, RFT(xi_t=tuple(base.xi_t), xi_n=tuple(base.xi_n))),
              "SlenderBody (table)": None}
    sb_model = SlenderBody(PAPER.viscosity, PAPER.link_radius)
    sb = Swimmer(lengths=base.lengths, volumes=base.volumes, magnetization=base.magnetization,
                 m_t=base.m_t, m_n=base.m_n, hydrodynamics=sb_model)
    models["SlenderBody (table)"] = (sb, sb_model)
    m = Dop853(rtol=1e-10, atol=1e-12)
    times = {}
    for name, (sw, model) in models.items():
        def run(sw=sw):
            return simulate(sw, u, (0, T), np.zeros(4), method=m, save_at=[0, T]).q[-1]

        def f(t, q, model=model, sw=sw):
            return chain_velocity(q[2:], sw.lengths, _torques(q[2:], sw, u(t)), model)

        ref = solve_ivp(f, (0, T), np.zeros(4), method="DOP853", rtol=1e-12,
                        atol=1e-16).y[:, -1]
        q = run()
        err = max(np.abs(q[2:] - ref[2:]).max(), np.abs(q[:2] - ref[:2]).max() / 5e-3)
        times[name] = best_of(run, repeat=20)
        report(f"one period, paper's swimmer | {name:22s} {times[name] * 1e3:7.3f} ms  error "
               f"{err:.1e} (against scipy on hydro.chain_velocity)")
    ratio = times["SlenderBody (table)"] / times["RFT (paper)"]
    report(f"  target one SlenderBody period within 3x of RFT: x{ratio:.2f} "
           f"{'PASS' if ratio <= 3 else 'FAIL'}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="smaller batches, fewer repeats")
    args = p.parse_args(argv)
    report = print
    # one BLAS thread: the dense factorisations here are small (<= 480 x 480), and a
    # multi-threaded OpenBLAS stalls badly when the machine's cores are shared
    with threadpool_limits(limits=1, user_api="blas"):
        report("(BLAS limited to 1 thread)")
        tab = bench_tabulation(report, args.quick)
        bench_tabulated_evaluation(report, tab, args.quick)
        bench_direct(report, args.quick)
    bench_one_period(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
