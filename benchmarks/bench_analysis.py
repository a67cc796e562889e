"""Benchmarks of :mod:`magswim.analysis` and :mod:`magswim.design` against in-process baselines.

Run ``python benchmarks/bench_analysis.py`` (``--quick`` for a smaller sweep). Targets (2 cores):

* Floquet multipliers of the paper's swimmer at one point: < 20 ms (transient, Newton with the
  variational Jacobian, first-harmonic fit). Baseline: the textbook route with
  ``scipy.integrate.solve_ivp`` (transient, then Newton with a forward-difference Jacobian of
  ``S``: N + 1 integrations per iteration) at the same tolerances.
* A 100 x 100 ``(c1, c2)`` sweep of 20 periods: < 30 s. Baseline: a serial ``solve_ivp`` loop
  over a subset of cells at the same tolerance, extrapolated to the grid.
* A 25 x 16 stability map over (Mn_1, c2/c1) in a rotating field (no target): against a loop
  of single Floquet solves at the same tolerances on a subset of its cells, extrapolated, with
  the largest difference of the spectral radius there.
* Continuation of the rotating-field locked orbit through its step-out fold (no target; it is
  reported with the fold's error against the closed form and against independent Floquet solves
  at the same parameter values, which reach only the stable half of the branch).

The baselines are measured in the same process, so the ratios hold whatever the machine's load.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp


def _median_time(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def bench_floquet(repeat: int = 20) -> dict:
    from magswim.analysis import floquet
    from magswim.fields import classic
    from magswim.presets import PAPER, paper_swimmer
    from magswim.simulate.kernels import rhs_single

    sw = paper_swimmer()
    fld = classic(PAPER.b0, PAPER.omega)
    floquet(sw, fld)  # compile / load the cache
    t_ours = _median_time(lambda: floquet(sw, fld), repeat)
    r = floquet(sw, fld)

    par = np.ascontiguousarray(sw.packed())
    terms = np.ascontiguousarray(fld.terms)
    tab_t, tab_b = (np.ascontiguousarray(a) for a in fld.tables)
    T = fld.period

    def fun(t, th):
        y = np.concatenate([[0.0, 0.0], th])
        return rhs_single(t, y, par, terms, tab_t, tab_b)[2:]

    def S(th, periods=1):
        return solve_ivp(fun, (0.0, periods * T), th, method="DOP853", rtol=1e-11,
                         atol=1e-13).y[:, -1]

    def baseline():
        th = S(np.zeros(2), periods=5)
        for _ in range(10):
            base = S(th)
            J = np.empty((2, 2))
            for k in range(2):
                e = np.zeros(2)
                e[k] = 1e-6
                J[:, k] = (S(th + e) - base) / 1e-6
            F = base - th
            th = th - np.linalg.solve(J - np.eye(2), F)
            if np.max(np.abs(F)) < 1e-9:
                break
        return np.linalg.eigvals(J)

    S(np.zeros(2))
    t_base = _median_time(baseline, max(3, repeat // 5))
    mu_base = np.sort(np.abs(baseline()))[::-1]
    return {"ours_s": t_ours, "baseline_s": t_base, "speedup": t_base / t_ours,
            "multipliers": np.abs(r.multipliers).tolist(), "baseline_multipliers":
            mu_base.tolist()}


def bench_design_sweep(n: int = 100, periods: int = 20, subset: int = 12) -> dict:
    from magswim.design import magnetization_cells, sweep_magnetizations
    from magswim.model import Swimmer
    from magswim.simulate.kernels import rhs_single

    c = np.linspace(0.02, 1.0, n)
    magnetization_cells(np.array([0.1]), np.array([0.2]), periods=2)  # compile
    t = time.perf_counter()
    res = sweep_magnetizations(c, c, periods=periods, refine=False)
    t_ours = time.perf_counter() - t

    # baseline: serial solve_ivp (RK45, same rtol) on a random subset of cells
    rng = np.random.default_rng(0)
    cells = rng.integers(0, n, size=(subset, 2))
    from magswim.fields import classic

    fld = classic(1.0, 1.0)
    terms = np.ascontiguousarray(fld.terms)
    tab_t, tab_b = (np.ascontiguousarray(a) for a in fld.tables)
    T = 2 * math.pi
    errs = []
    t = time.perf_counter()
    for i, j in cells:
        sw = Swimmer.from_groups(magnetoviscous_t=[c[i], c[j]], drag_ratio=0.5)
        par = np.ascontiguousarray(sw.packed())
        sol = solve_ivp(lambda tt, y, par=par: rhs_single(tt, y, par, terms, tab_t, tab_b),
                        (0.0, periods * T), np.zeros(4), method="RK45", rtol=1e-6, atol=1e-9,
                        t_eval=[(periods - 1) * T, periods * T])
        dx = sol.y[0, 1] - sol.y[0, 0]
        errs.append(abs(dx - res.dx[i, j]))
    t_sub = time.perf_counter() - t
    t_base = t_sub / subset * n * n

    # the same grid with every cell integrated on its own (the cells of a flat array; the
    # sweep's grid runs in lockstep tiles of 4 x 4 cells), and both against a tight reference
    g1, g2 = np.meshgrid(c, c, indexing="ij")
    magnetization_cells(g1.ravel()[:3], g2.ravel()[:3], periods=2)  # compile
    t = time.perf_counter()
    alone = magnetization_cells(g1.ravel(), g2.ravel(), periods=periods)
    t_alone = time.perf_counter() - t
    pick = rng.choice(n * n, size=4 * subset, replace=False)
    tight = magnetization_cells(g1.ravel()[pick], g2.ravel()[pick], periods=periods,
                                rtol=1e-11, atol=1e-14)
    scale = float(np.abs(tight["dx"]).max())
    err_tiles = float(np.abs(res.dx.ravel()[pick] - tight["dx"]).max()) / scale
    err_alone = float(np.abs(alone["dx"][pick] - tight["dx"]).max()) / scale
    return {"grid": f"{n}x{n}", "periods": periods, "ours_s": t_ours,
            "baseline_extrapolated_s": t_base, "speedup": t_base / t_ours,
            "max_abs_dx_difference_vs_baseline": float(max(errs)),
            "per_cell_s": t_alone, "lockstep_tiles_speedup_vs_per_cell": t_alone / t_ours,
            "dx_error_lockstep_tiles": err_tiles, "dx_error_per_cell": err_alone,
            "best_grid": res.best_grid.to_dict()}


def bench_stability_map(subset: int = 40) -> dict:
    from magswim.analysis import floquet, harmonic_rotating
    from magswim.design import stability_map
    from magswim.model import Swimmer

    mn, ratio = np.geomspace(0.02, 2.0, 25), np.linspace(0.25, 4.0, 16)
    stability_map(mn[:2], ratio[:2], field="rotating")  # compile / load the cache
    t = time.perf_counter()
    m = stability_map(mn, ratio, field="rotating")
    t_ours = time.perf_counter() - t
    fld = harmonic_rotating(1.0, 1.0)
    rng = np.random.default_rng(1)
    cells = [divmod(int(k), ratio.size) for k in rng.choice(mn.size * ratio.size, subset,
                                                               replace=False)]
    diff = 0.0
    t = time.perf_counter()
    for i, j in cells:
        sw = Swimmer.from_groups(magnetoviscous_t=[mn[i], ratio[j] * mn[i]])
        r = floquet(sw, fld, transient_periods=200, harmonics=False)
        if r.converged and m.converged[i, j]:
            diff = max(diff, abs(r.spectral_radius - m.spectral_radius[i, j]))
    t_loop = (time.perf_counter() - t) / subset * mn.size * ratio.size
    return {"ours_s": t_ours, "loop_extrapolated_s": t_loop, "speedup": t_loop / t_ours,
            "following": int(m.following.sum()), "cells": int(m.following.size),
            "max_spectral_radius_difference": diff, "subset": subset}


def bench_continuation(points: int = 24) -> dict:
    """Follow the rod's locked orbit in a rotating field from Mn = 0.6 through the step-out fold
    (closed form Mn = 1/3); baseline: a natural-parameter scan of independent Floquet solves at
    the same parameter values (which finds only the stable half and nothing past the fold)."""
    from magswim.analysis import continue_orbit, floquet
    from magswim.fields import harmonic
    from magswim.model import Swimmer

    rot = harmonic(1.0, cos=(1.0, 0.0), sin=(0.0, 1.0))

    def rod(mn):
        return Swimmer.from_groups(magnetoviscous_t=[mn, mn], drag_ratio=0.5), rot

    continue_orbit(rod, 0.6, bounds=(0.2, 0.6), max_points=4)  # warm-up (compilation)
    tic = time.perf_counter()
    br = continue_orbit(rod, 0.6, bounds=(0.2, 0.6), max_points=points)
    t_ours = time.perf_counter() - tic
    tic = time.perf_counter()
    found = 0
    for v, th in zip(br.values, br.theta, strict=True):
        r = floquet(*rod(float(v)), harmonics=False)
        d = (r.theta - th + np.pi) % (2 * np.pi) - np.pi
        found += bool(r.converged and np.max(np.abs(d)) < 1e-6)
    t_scan = time.perf_counter() - tic
    return {"points": len(br), "ours_s": t_ours, "scan_s": t_scan, "scan_same_orbit": found,
            "fold": br.folds[0].value if br.folds else float("nan"),
            "unstable_points": int(np.count_nonzero(~br.stable)),
            "max_multiplier": float(br.spectral_radius.max())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="40 x 40 sweep instead of 100 x 100")
    args = ap.parse_args(argv)
    try:
        import numba

        threads = numba.get_num_threads()
    except Exception:  # pragma: no cover
        threads = -1
    print(f"cores: {os.cpu_count()}, numba threads: {threads}, python {sys.version.split()[0]}")
    f = bench_floquet()
    print(f"Floquet at one point (paper swimmer): {1e3 * f['ours_s']:.2f} ms "
          f"(target < 20 ms); solve_ivp + finite-difference Newton baseline "
          f"{1e3 * f['baseline_s']:.1f} ms -> {f['speedup']:.1f}x")
    print(f"  multipliers ours {np.round(f['multipliers'], 7).tolist()}, baseline "
          f"{np.round(f['baseline_multipliers'], 7).tolist()}")
    n = 40 if args.quick else 100
    d = bench_design_sweep(n=n)
    print(f"(c1, c2) sweep {d['grid']} x {d['periods']} periods: {d['ours_s']:.2f} s "
          f"(target < 30 s for 100 x 100); serial solve_ivp baseline extrapolated "
          f"{d['baseline_extrapolated_s']:.1f} s -> {d['speedup']:.1f}x; "
          f"max |dx| difference {d['max_abs_dx_difference_vs_baseline']:.2e} L")
    print(f"  lockstep tiles of 4 x 4 cells vs every cell on its own (same process, rtol 1e-6): "
          f"{d['ours_s']:.2f} s vs {d['per_cell_s']:.2f} s -> "
          f"x{d['lockstep_tiles_speedup_vs_per_cell']:.2f}; dx error against rtol 1e-11 "
          f"(relative to the largest |dx|): {d['dx_error_lockstep_tiles']:.1e} vs "
          f"{d['dx_error_per_cell']:.1e}")
    sm = bench_stability_map(subset=15 if args.quick else 40)
    print(f"stability map 25 x 16 (Mn_1, c2/c1), rotating field: {sm['ours_s']:.2f} s "
          f"({sm['following']} of {sm['cells']} cells follow); a loop of single floquet() "
          f"solves extrapolated from {sm['subset']} cells {sm['loop_extrapolated_s']:.1f} s -> "
          f"x{sm['speedup']:.1f}; max spectral-radius difference there "
          f"{sm['max_spectral_radius_difference']:.1e}")
    c = bench_continuation()
    print(f"continuation through the step-out fold: {c['points']} points in {c['ours_s']:.2f} s "
          f"(fold at Mn = {c['fold']:.10f}, closed form 1/3, error {abs(c['fold'] - 1 / 3):.1e}; "
          f"{c['unstable_points']} points on the unstable branch, multipliers to "
          f"{c['max_multiplier']:.1e}); independent Floquet solves at the same values "
          f"{c['scan_s']:.2f} s (x{c['scan_s'] / c['ours_s']:.2f}) reach the branch's orbit at "
          f"{c['scan_same_orbit']} of {c['points']} values (the stable ones only)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
