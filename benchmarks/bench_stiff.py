"""Stiff elastic chains: the compiled Radau IIA (``Radau5``) against scipy's stiff methods at
equal measured accuracy, and how its cost grows with the number of links.

1. The 40-link magnetic filament (:func:`magswim.presets.magnetic_filament`, bending modes
   relaxing at up to ~1e7 /s) over one field period from rest. A tight reference (scipy's
   Radau at rtol 1e-13) is checked against ``Radau5`` at rtol 1e-12. For each of scipy's
   Radau, BDF, LSODA (:class:`magswim.simulate.Scipy`: the compiled right-hand side and a
   compiled finite-difference Jacobian), ``Radau5`` (the chain's O(N) Newton solves, the
   default) and ``Radau5-dense`` (``linear="dense"``: complex-step Jacobian and LU, the
   baseline of the structured solve), the loosest rtol of a half-decade grid (``atol = 1e-3
   rtol``) is found at which the final state's error, and that one grid point tighter, is at
   most ``TARGET``: angles relative to their largest value, positions relative to the
   filament's length. Each method is timed there (median of repeats, after a warm-up run that
   compiles). Target: ``Radau5`` at least 10 times faster than the fastest scipy method.
2. A scaling table, N = 2 ... 200 links, at the tolerances found for N = 40: ``Radau5``'s time
   per period and per step (and its Jacobians and factorisations), ``Radau5-dense``'s time,
   the fastest scipy method's time (where one run takes less than ~20 s), and the cost of the
   parts on both paths: a Jacobian (chain: one O(N) linearisation; dense: N complex sweeps,
   O(N^2)), a pair of factorisations (O(N) / O(N^3)), a Newton iteration (3 sweeps and two
   solves, O(N) / O(N^2)).

Run: ``python benchmarks/bench_stiff.py [--quick]`` (or ``python benchmarks/run.py``).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from magswim.fields import classic
from magswim.presets import magnetic_filament
from magswim.simulate import IntegrationError, Radau5, Scipy, simulate
from magswim.simulate import _radau as R
from magswim.simulate import kernels as I

TARGET = 1e-6
OMEGA = 2 * math.pi  # the field's period is 1 s
B0 = 5e-3
GRID = [10.0 ** (-k / 2) for k in range(6, 23)]  # rtol 1e-3 ... 1e-11
SCIPY = ("Radau", "BDF", "LSODA")


def _method(name: str, rtol: float):
    if name == "Radau5":
        return Radau5(rtol=rtol, atol=1e-3 * rtol)
    if name == "Radau5-dense":
        return Radau5(rtol=rtol, atol=1e-3 * rtol, linear="dense")
    return Scipy(name, rtol=rtol, atol=1e-3 * rtol)


def _problem(n: int):
    return magnetic_filament(n), classic(B0, OMEGA), np.zeros(n + 2)


def _run(n: int, m, problem=None):
    sw, u, q0 = problem or _problem(n)
    t0 = time.perf_counter()
    r = simulate(sw, u, (0.0, 1.0), q0, method=m, save_at=[0.0, 1.0])
    return r, time.perf_counter() - t0


def _error(q, ref, sw) -> float:
    """Largest error of a final state: angles relative to the largest reference angle, positions
    relative to the filament's length."""
    e_th = np.abs(q[2:] - ref[2:]).max() / np.abs(ref[2:]).max()
    e_xy = np.abs(q[:2] - ref[:2]).max() / float(sw.lengths.sum())
    return float(max(e_th, e_xy))


def _median_time(fn, repeat: int) -> float:
    fn()  # warm-up (compilation, caches)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def _loosest(name, n, problem, ref, grid):
    """The loosest rtol of ``grid`` at which the error, and the next tighter one's, is at most
    TARGET: ``(rtol, error, result)`` or ``None``."""
    sw = problem[0]
    errs = []
    for rtol in grid:
        r, _ = _run(n, _method(name, rtol), problem)
        errs.append((rtol, _error(r.q[-1], ref, sw), r))
        if len(errs) >= 2 and errs[-2][1] <= TARGET and errs[-1][1] <= TARGET:
            return errs[-2]
    return errs[-1] if errs and errs[-1][1] <= TARGET else None


def bench_equal_accuracy(report, quick: bool):
    n = 40
    problem = _problem(n)
    sw = problem[0]
    ref_r, t_ref = _run(n, Scipy("Radau", rtol=1e-13, atol=1e-16), problem)
    ref = ref_r.q[-1]
    own, _ = _run(n, Radau5(rtol=1e-12, atol=1e-15), problem)
    agree = _error(own.q[-1], ref, sw)
    report(f"N = {n}, one period from rest: reference scipy Radau rtol 1e-13 ({t_ref:.1f} s); "
           f"Radau5 at rtol 1e-12 agrees to {agree:.1e}")
    report(f"  reference agreement <= 1e-9 (20x below the target's scale): "
           f"{'PASS' if agree <= 1e-9 else 'FAIL'}")
    grid = GRID[::2] if quick else GRID
    rows = {}
    for name in (*SCIPY, "Radau5-dense", "Radau5"):
        found = _loosest(name, n, problem, ref, grid)
        if found is None:
            report(f"  {name:7s} no rtol of the grid reaches {TARGET:.0e}")
            continue
        rtol, err, r = found
        m = _method(name, rtol)
        reps = 3 if name in ("Radau", "BDF") else (5 if quick else 15)
        t = _median_time(lambda m=m: _run(n, m, problem), reps)
        rows[name] = (rtol, err, t, r.info)
    base = min((v[2] for k, v in rows.items() if k in SCIPY), default=math.nan)
    best = min((k for k in rows if k in SCIPY), key=lambda k: rows[k][2], default="-")
    report(f"  {'method':12s} {'rtol':>7s} {'error':>8s} {'time':>10s} {'n_fev':>6s}  "
           f"speed-up vs {best}")
    for name, (rtol, err, t, info) in rows.items():
        extra = (f"  ({info['n_accepted']} steps, {info['n_rejected']} rejected, "
                 f"{info['n_jac']} Jacobians, {info['n_lu']} LU pairs)"
                 if name.startswith("Radau5") else "")
        report(f"  {name:12s} {rtol:7.0e} {err:8.1e} {t * 1e3:8.2f} ms {info['n_fev']:6d}  "
               f"x{base / t:6.2f}{extra}")
    if "Radau5" in rows and "Radau5-dense" in rows:
        report(f"  Radau5 (chain's O(N) Newton solves) vs Radau5-dense (complex-step Jacobian, "
               f"LU): x{rows['Radau5-dense'][2] / rows['Radau5'][2]:.2f}")
    if "Radau5" in rows:
        sp = base / rows["Radau5"][2]
        report(f"  target Radau5 >= 10x the fastest scipy method ({best}) at error <= "
               f"{TARGET:.0e}: x{sp:.2f} {'PASS' if sp >= 10 else 'FAIL'}")
    else:
        report("  target Radau5 >= 10x the fastest scipy method: FAIL (no tolerance found)")
    return {k: v[0] for k, v in rows.items()}, best


def _parts(n: int, reps: int):
    """Time [s] of Radau5's parts at N links, the chain's path and the dense one: a Jacobian, a
    factorisation pair, one Newton iteration (3 right-hand sides and the two solves)."""
    sw, u, _ = _problem(n)
    c = np.ascontiguousarray
    par, terms, tt, tb = c(sw.packed()), c(u.terms), *(c(a) for a in u.tables)
    y = np.concatenate([[0.0, 0.0], 0.3 * np.sin(np.linspace(0, 3, n))])
    jac = np.zeros((n + 2, n))
    scratch = (np.empty(n, complex), np.empty((n, 4), complex), np.empty(n, complex),
               np.empty(n + 2, complex))
    e1, e2 = np.empty((n, n)), np.empty((n, n), complex)
    p1, p2 = np.empty(n, np.int64), np.empty(n, np.int64)
    sys_ = I.swimmer_system(par, terms, tt, tb)
    Z, F, W, Rr = (np.zeros((3, n + 2)) for _ in range(4))
    yt, xc = np.empty(n + 2), np.empty(n, complex)
    f0 = I.rhs_single(0.1, y, par, terms, tt, tb)
    bx, by = (float(b) for b in u(0.1))
    base = np.empty((n, R.CB_SIZE))
    fr, fc = np.empty((n, R.CF_SIZE)), np.empty((n, R.CF_SIZE), complex)
    sr, sc = np.empty(n), np.empty(n, complex)

    def jacobian(dense):
        if dense:
            R.jac_cs(0.1, y, par, terms, tt, tb, *scratch, jac)
        else:
            R.chain_linearise(y, f0, par, bx, by, base)

    def factor(dense):
        if dense:
            R._factor(jac, 1e3, 1e3 - 1e3j, e1, p1, e2, p2)
        else:
            R.chain_factor(base, 1e3, fr)
            R.chain_factor(base, 1e3 - 1e3j, fc)

    def newton(dense):
        R._stages(sys_, 0.1, 1e-3, False, False, 1.0, y, Z, yt, F)
        R._residual(F, W, 1e-3, Rr)
        R._solve_angles(dense, e1, p1, e2, p2, fr, fc, sr, sc, Rr, xc)

    for dense in (False, True):
        jacobian(dense)
        factor(dense)
    return tuple(_median_time(lambda f=f, d=d: f(d), reps) for d in (False, True)
                 for f in (jacobian, factor, newton))


def bench_scaling(report, rtols: dict, best: str, quick: bool):
    ns = (2, 5, 10, 20, 40, 100) if quick else (2, 5, 10, 20, 40, 100, 200)
    rt = rtols.get("Radau5", 1e-5)
    rb = rtols.get(best)
    report(f"Scaling with N (one period from rest; Radau5 at rtol {rt:.0e}"
           + (f", {best} at rtol {rb:.0e}" if rb else "") + "; errors against Radau5 at "
           "rtol 1e-11):")
    report(f"  {'N':>4s} {'Radau5':>10s} {'per step':>10s} {'steps':>6s} {'J':>4s} {'LU':>4s} "
           f"{'error':>8s} | {'dense':>9s} | {best:>8s} {'error':>8s} {'ratio':>6s} | parts "
           f"chain / dense: {'Jacobian':>15s} {'factor pair':>15s} {'Newton it':>15s}")
    skip_scipy = False
    failures = []
    for n in ns:
        problem = _problem(n)
        sw = problem[0]
        ref, _ = _run(n, Radau5(rtol=1e-11, atol=1e-14), problem)
        m = _method("Radau5", rt)
        r, _ = _run(n, m, problem)
        reps = 1 if n >= 200 else (3 if n >= 40 else 7)
        t = _median_time(lambda m=m, p=problem, n=n: _run(n, m, p), reps)
        steps = r.info["n_accepted"] + r.info["n_rejected"]
        e = _error(r.q[-1], ref.q[-1], sw)
        cols = "      -        -       -"
        if rb and not skip_scipy:
            try:
                rs, ts = _run(n, _method(best, rb), problem)
            except IntegrationError as exc:
                cols = f"{'fails':>9s} {'':8s} {'':6s}"
                failures.append(f"N = {n}: {best} at rtol {rb:.0e}: {exc}")
            else:
                es = _error(rs.q[-1], ref.q[-1], sw)
                if ts < 20.0:
                    ts = min(ts, _run(n, _method(best, rb), problem)[1])
                cols = f"{ts * 1e3:6.0f} ms {es:8.1e} x{ts / t:5.1f}"
                skip_scipy = ts > 20.0
        md = _method("Radau5-dense", rt)
        td = _median_time(lambda m=md, p=problem, n=n: _run(n, m, p), reps)
        cj, cl, cn, dj, dl, dn = (x * 1e6 for x in _parts(n, 3 if n >= 100 else 20))
        report(f"  {n:4d} {t * 1e3:7.2f} ms {t / steps * 1e6:7.1f} us {steps:6d} "
               f"{r.info['n_jac']:4d} {r.info['n_lu']:4d} {e:8.1e} | {td * 1e3:6.1f} ms | "
               f"{cols} | {cj:6.1f} / {dj:6.1f} us {cl:6.1f} / {dl:6.1f} us "
               f"{cn:6.1f} / {dn:6.1f} us")
    for f in failures:
        report(f"  {f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true",
                   help="a coarser tolerance grid, fewer repeats, N up to 100")
    args = p.parse_args(argv)
    report = print
    rtols, best = bench_equal_accuracy(report, args.quick)
    bench_scaling(report, rtols, best, args.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
