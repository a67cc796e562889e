"""Start-up: what a fresh install and a fresh process pay before the first result.

* import + one simulation in a fresh process with a warm kernel cache (target < 1 s), against
  ``import numpy`` alone in a fresh process (the floor);
* ``simulate()`` of one period against its compiled kernel called directly on prepared arrays
  (target: within 2x);
* a fresh install's main job: ``magswim reproduce`` with ``NUMBA_CACHE_DIR`` pointed at an empty
  folder, compile included (target < 60 s on a quiet 2-core machine; with ``--busy``, two busy
  loops on the cores, < 180 s), against the same command with the cache then warm;
* ``magswim warmup`` from an empty cache, and the main job after it.

Run: ``python benchmarks/bench_start.py [--quick] [--busy]`` (``--quick`` uses
``reproduce --quick``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import best_of

PY = sys.executable


def _fresh(code: str, env=None, repeat: int = 3) -> float:
    """Median wall time [s] of ``python -c code`` in fresh processes."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([PY, "-c", code], check=True, env=env, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_fresh_process(report):
    code = ("import numpy as np\nfrom magswim.presets import get_preset\n"
            "from magswim.simulate import simulate\n"
            "s = get_preset('paper-translation', periods=1)\n"
            "simulate(s.swimmer, s.field, s.t_span, s.q0)\n")
    subprocess.run([PY, "-c", code], check=True, capture_output=True)  # warm the cache
    t_np = _fresh("import numpy")
    t_ms = _fresh(code)
    report(f"fresh process | import numpy                      {t_np:7.3f} s")
    report(f"fresh process | import magswim + one simulate()    {t_ms:7.3f} s  "
           f"(x{t_ms / t_np:.1f} of import numpy)")
    report(f"  target < 1 s: {'PASS' if t_ms < 1.0 else 'FAIL'}")


def bench_lean_path(report):
    from magswim.presets import get_preset
    from magswim.simulate import Dop853, kernels, simulate
    from magswim.simulate._problem import time_grid

    s = get_preset("paper-translation", periods=1)
    sw, f, ts, q0 = s.swimmer, s.field, s.t_span, np.asarray(s.q0, float)
    stops, save, switch = time_grid(ts, None, f.period, f.switch_times(*ts), 200, 1001)
    par = np.ascontiguousarray(sw.packed())
    terms = np.ascontiguousarray(f.terms)
    tt, tb = (np.ascontiguousarray(a) for a in f.tables)
    atol = np.full(4, 1e-12)
    atol[:2] *= sw.lengths[0]
    tab, ctl = Dop853.tableau.packed()
    out = np.empty((int(save.sum()), 4))

    def kernel():
        kernels.solve(tab, ctl, q0.copy(), stops, save, switch, par, terms, tt, tb, 1e-10,
                      atol, 0.0, 10**7, out)

    def api():
        simulate(sw, f, ts, q0)

    kernel()
    assert np.allclose(simulate(sw, f, ts, q0).q, out, rtol=0, atol=1e-15)  # same work
    t_k = best_of(kernel, repeat=30)
    t_a = best_of(api, repeat=30)
    report(f"one period, 200 outputs | kernels.solve on prepared arrays {t_k * 1e3:7.3f} ms")
    report(f"one period, 200 outputs | simulate() (validation, grid, result) {t_a * 1e3:7.3f} ms"
           f"  (x{t_a / t_k:.2f} of the kernel)")
    report(f"  target simulate() within 2x of its kernel: {'PASS' if t_a <= 2 * t_k else 'FAIL'}")


def _magswim(args, cache: str, out: Path) -> tuple[float, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    res = subprocess.run([PY, "-m", "magswim.cli", *args], env=env, capture_output=True,
                         text=True, cwd=out)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"magswim {' '.join(args)} failed: {res.stderr[-2000:]}")
    return dt, res.stderr


def bench_fresh_install(report, quick: bool, busy: bool):
    job = ["reproduce", "--quick"] if quick else ["reproduce"]
    name = " ".join(job)
    load = "two busy loops on the cores" if busy else "quiet machine"
    limit = 180.0 if busy else 60.0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        c1, c2 = tmp / "cache1", tmp / "cache2"
        c1.mkdir()
        c2.mkdir()
        t_cold, err = _magswim([*job, "--out", "r1"], str(c1), tmp)
        n_comp = err.count("magswim:   compiled ")
        t_warm, _ = _magswim([*job, "--out", "r2"], str(c1), tmp)
        t_wu, _ = _magswim(["warmup"], str(c2), tmp)
        t_after, err2 = _magswim([*job, "--out", "r3"], str(c2), tmp)
    report(f"fresh install ({load}) | magswim {name}, empty cache  {t_cold:7.1f} s "
           f"({n_comp} compile lines)")
    report(f"fresh install ({load}) | magswim {name}, warm cache   {t_warm:7.1f} s "
           f"(compiling costs {t_cold - t_warm:.1f} s, x{t_cold / t_warm:.1f})")
    report(f"fresh install ({load}) | magswim warmup, empty cache   {t_wu:7.1f} s; then "
           f"{name} {t_after:.1f} s ({err2.count('compiled ')} compiles)")
    report(f"  target fresh {name} < {limit:.0f} s ({load}): "
           f"{'PASS' if t_cold < limit else 'FAIL'}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="reproduce --quick as the main job")
    p.add_argument("--busy", action="store_true",
                   help="two busy loops on the cores during the fresh-install runs")
    args = p.parse_args(argv)
    report = print
    bench_fresh_process(report)
    bench_lean_path(report)
    loops = []
    if args.busy:
        loops = [subprocess.Popen([PY, "-c", "while True: pass"]) for _ in range(2)]
    try:
        bench_fresh_install(report, args.quick, args.busy)
    finally:
        for pr in loops:
            pr.kill()
            pr.wait()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
