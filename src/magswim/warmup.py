"""Compile every compiled kernel of magswim ahead of use: ``magswim warmup`` / :func:`warmup`.

numba compiles a kernel the first time it is called with a new type signature and keeps the
machine code in its on-disk cache (``NUMBA_CACHE_DIR``, else the package's ``__pycache__``
folders), so a fresh install pays once, at its first use of each kernel. :func:`warmup` pays it
up front and in parallel: each :data:`TASKS` entry exercises one family of kernels through the
public API with small problems (so the signatures are the ones real calls use), and the tasks
run in ``jobs`` worker processes (default: every core). A second warmup finds everything in the
cache and compiles nothing.

The CLI prints one line per finished task (its kernels compiled and their compile time);
:func:`warmup` returns the same as :class:`WarmupTask` rows.
"""

from __future__ import annotations

import io
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from ._validate import require_int

__all__ = ["TASKS", "WarmupTask", "warmup"]


def _paper():
    from .presets import get_preset

    sc = get_preset("paper-translation", periods=1)
    return sc.swimmer, sc.field, sc.t_span, sc.q0


def _task_model() -> None:
    """Tip-to-base mobility sweep (serial and parallel), the connection and its derivative."""
    from .geometry.connection import J_and_curl, connection_derivative
    from .model import kinematics

    sw, *_ = _paper()
    kinematics.mobility(np.zeros(2), sw)
    kinematics.mobility(np.zeros((4096, 2)), sw)
    kinematics.connection(np.zeros(2), sw)
    J_and_curl(np.zeros((8, 2)), sw)
    connection_derivative(np.zeros((8, 2)), sw)


def _task_simulate() -> None:
    """One swimmer: the Runge-Kutta core (every tableau shares one compiled entry) and the
    right-hand side and Jacobian that scipy's methods call."""
    from .fields import sampled
    from .simulate import RK4, simulate

    sw, field, (t0, t1), q0 = _paper()
    simulate(sw, field, (t0, t1), q0)
    simulate(sw, field, (t0, t1), q0, method=RK4(dt=(t1 - t0) / 50))
    simulate(sw, field, (t0, 0.1 * t1), q0, method="scipy:DOP853")
    simulate(sw, field, (t0, 0.1 * t1), q0, method="scipy:Radau")
    # a sampled-table field program goes through the same kernels with other data
    tt = np.linspace(t0, t1, 64)
    simulate(sw, sampled(tt, field(tt)), (t0, t1), q0)


def _task_batch() -> None:
    """Batches: every sample on its own (parallel) and the vectorised lockstep kernel."""
    from .model import Swimmer
    from .simulate import Dop853, Dopri5, simulate_batch

    sw, field, ts, q0 = _paper()
    many = Swimmer.stack([sw.replace(m_t=sw.m_t * (1.0 + 0.01 * i)) for i in range(20)])
    simulate_batch(many, field, ts, q0, method=Dopri5())
    simulate_batch(many, field, ts, q0, method=Dop853())
    simulate_batch(many, [field] * 20, ts, q0, method=Dop853())


def _task_variational() -> None:
    """The variational equations (Floquet multipliers, stroboscopic map), serial and batched."""
    from .analysis.floquet import floquet_batch
    from .model import Swimmer

    sw, field, _, _ = _paper()
    many = Swimmer.stack([sw.replace(m_t=sw.m_t * (1.0 + 0.01 * i)) for i in range(12)])
    floquet_batch(sw, field)
    floquet_batch(many, field)


def _task_stiff() -> None:
    """The compiled stiff method (elastic chains), single and batched."""
    from .model import Swimmer
    from .presets import get_preset
    from .simulate import Radau5, simulate, simulate_batch

    sc = get_preset("elastic-chain", n_links=4, periods=1)
    simulate(sc.swimmer, sc.field, sc.t_span, sc.q0, method=Radau5())
    many = Swimmer.stack([sc.swimmer] * 2)
    simulate_batch(many, sc.field, sc.t_span, sc.q0, method=Radau5())


def _task_hydro() -> None:
    """Nonlocal hydrodynamics: the slender-body panel kernels, the two-link table and the
    compiled right-hand side that integrates it (free space and above a wall), and the
    cargo's point-force kernels."""
    from .hydro import Cargo, SlenderBody, Wall, chain_resistance
    from .model import Swimmer
    from .presets import PAPER
    from .simulate import simulate

    base, field, (t0, t1), q0 = _paper()
    for wall in (None, Wall(2 * PAPER.link_radius)):
        sw = Swimmer(lengths=base.lengths, volumes=base.volumes,
                     magnetization=base.magnetization, m_t=base.m_t, m_n=base.m_n,
                     hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius, wall=wall))
        simulate(sw, field, (t0, t1), q0)
        chain_resistance(q0[2:], base.lengths, sw.hydro_model,
                         Cargo(PAPER.link_radius, PAPER.viscosity, points=16))


def _task_fields() -> None:
    """The field evaluator on arrays of times."""
    sw, field, (t0, t1), _ = _paper()
    field(np.linspace(t0, t1, 16))
    field(0.5 * (t0 + t1))


@dataclass(frozen=True)
class WarmupTask:
    """One warmup task's outcome.

    Attributes
    ----------
    name : str
    what : str, the kernels it compiles
    kernels : int, kernels compiled (0: all were in the cache)
    compile_s : float, their compile time [s]
    wall_s : float, the task's wall time [s]
    """

    name: str
    what: str
    kernels: int
    compile_s: float
    wall_s: float


#: name -> (task, what it compiles); the most expensive first
TASKS: dict[str, tuple[Callable[[], None], str]] = {
    "batch": (_task_batch, "batches: parallel per-sample and vectorised lockstep integrators"),
    "variational": (_task_variational, "variational equations (Floquet, stroboscopic map)"),
    "simulate": (_task_simulate, "Runge-Kutta core; scipy's right-hand side and Jacobian"),
    "stiff": (_task_stiff, "compiled Radau IIA (radau5), single and batched"),
    "hydro": (_task_hydro, "slender-body panels, two-link table and right-hand side, cargo"),
    "model": (_task_model, "mobility sweep, connection and its derivative"),
    "fields": (_task_fields, "field evaluator"),
}


def _run_task(name: str) -> WarmupTask:
    """Run one task in this process, counting the kernels it compiles."""
    from ._compile import CompileNotice, watch_compiles

    fn, what = TASKS[name]
    notice = CompileNotice(io.StringIO())
    tic = time.perf_counter()
    with watch_compiles(notice):
        fn()
    return WarmupTask(name, what, notice.count, notice.seconds, time.perf_counter() - tic)


def warmup(jobs: int | None = None, *, tasks=None,
           progress: Callable[[WarmupTask, int, int], None] | None = None) -> list[WarmupTask]:
    """Compile every kernel (or those of ``tasks``) into numba's on-disk cache.

    Parameters
    ----------
    jobs : int, optional
        Worker processes, 1..64; default every core (``os.cpu_count()``), at most one per task.
        ``1`` runs the tasks in this process.
    tasks : list of str, optional
        Names from :data:`TASKS` (default all).
    progress : callable, optional
        ``progress(task, done, total)`` after each task.

    Returns
    -------
    list of WarmupTask, in the order they finished.
    """
    names = list(TASKS) if tasks is None else list(tasks)
    unknown = [n for n in names if n not in TASKS]
    if unknown:
        raise ValueError(f"tasks must be among {', '.join(TASKS)}; got {', '.join(unknown)}")
    if jobs is None:
        jobs = os.cpu_count() or 1
    jobs = require_int("jobs", jobs, ge=1, le=64)
    jobs = min(jobs, len(names))
    done: list[WarmupTask] = []
    if jobs == 1:
        for n in names:
            done.append(_run_task(n))
            if progress is not None:
                progress(done[-1], len(done), len(names))
        return done
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(_run_task, n) for n in names]
        for fut in as_completed(futures):
            done.append(fut.result())
            if progress is not None:
                progress(done[-1], len(done), len(names))
    return done
