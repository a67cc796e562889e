"""Running the report: the sections' sharing among processes, and the entry point.

:func:`run_reproduction` (what ``magswim reproduce`` calls) runs every section of
:data:`~magswim.reproduce.sections.SECTIONS`, each with a fresh :class:`Context`: in turn in the
calling process, or shared among ``jobs`` processes by their measured cost
(:data:`SECTION_COST`; the calling process takes the costliest group, spawned workers the
others), reporting progress as sections finish. Every section computes the same numbers in
whichever process it runs. It then writes the report
(:func:`magswim.reproduce.writing.write_report`).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from .context import Context
from .report import BASES, TOLERANCES, Section
from .sections import SECTIONS
from .writing import write_report

#: warm wall time of each section [s] in a full report: how the sections are shared among
#: processes
SECTION_COST = {"section_geometry": 3.3, "section_design": 3.1, "section_translation": 1.2,
                "section_trajectories": 0.9, "section_floquet": 0.7,
                "section_limit_cycles": 0.6, "section_turning": 0.3,
                "section_hydrodynamics": 3.5}


def _share(names: list[str], jobs: int) -> list[list[str]]:
    """The sections in ``jobs`` groups of about equal cost (longest first into the cheapest
    group); group 0, the costliest, runs in the calling process."""
    groups: list[list[str]] = [[] for _ in range(jobs)]
    cost = [0.0] * jobs
    for n in sorted(names, key=lambda n: -SECTION_COST.get(n, 1.0)):
        k = min(range(jobs), key=cost.__getitem__)
        groups[k].append(n)
        cost[k] += SECTION_COST.get(n, 1.0)
    order = sorted(range(jobs), key=lambda k: -cost[k])
    return [groups[k] for k in order if groups[k]]


def _run_sections(names: list[str], out: str, quick: bool) -> list[tuple[str, Section, float]]:
    """Run the named sections in this process (a worker of :func:`run_reproduction`)."""
    import matplotlib

    matplotlib.use("Agg")
    by_name = {fn.__name__: fn for fn in SECTIONS}
    ctx = Context(out=Path(out), quick=quick)
    done = []
    for n in names:
        tic = time.perf_counter()
        done.append((n, by_name[n](ctx), time.perf_counter() - tic))
    return done


def run_reproduction(out_dir: str | Path = "magswim-out/reproduce", quick: bool = False,
                     progress: Callable[[int, int, str], None] | None = None,
                     command: str = "", jobs: int | None = None) -> dict:
    """Run every section and write ``report.html``, ``report.md`` and ``numbers.json``.

    Parameters
    ----------
    out_dir : folder for the report and its figures
    quick : shorter runs and coarser grids (a smoke test of the whole report)
    progress : ``progress(done, total, name)`` before the work and as sections finish
    command : the command line recorded in the report
    jobs : processes, 1..64 (default 2 where the machine has 2 cores or more): the sections
        are shared among them by their cost (:data:`SECTION_COST`); every section computes
        the same numbers in whichever process it runs.

    Returns the machine-readable numbers (also in ``numbers.json``).
    """
    from .._validate import require_int

    if jobs is None:
        jobs = min(2, os.cpu_count() or 1)
    jobs = require_int("jobs", jobs, ge=1, le=64)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = [fn.__name__ for fn in SECTIONS]
    groups = _share(names, min(jobs, len(names)))
    results: dict[str, Section] = {}
    timings = {}

    def record(rows):
        for n, sec, dt in rows:
            results[n] = sec
            timings[n] = dt
            if progress:
                progress(len(results), len(names), n)

    if progress:
        progress(0, len(names), names[0])
    if len(groups) == 1:
        for n in groups[0]:
            record(_run_sections([n], str(out), quick))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=len(groups) - 1,
                                 mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(_run_sections, g, str(out), quick) for g in groups[1:]]
            for n in groups[0]:
                record(_run_sections([n], str(out), quick))
                for f in [f for f in futures if f.done()]:
                    futures.remove(f)
                    record(f.result())
            for f in futures:
                record(f.result())
    sections = [results[n] for n in names]
    if progress:
        progress(len(names), len(names), "report")
    meta = {"magswim_version": __version__, "python": sys.version.split()[0],
            "platform": platform.platform(), "command": command or "magswim reproduce",
            "quick": quick, "timings_s": timings, "bases": BASES, "tolerances": TOLERANCES}
    return write_report(out, sections, meta)
