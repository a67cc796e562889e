"""Shared fixtures: the paper's swimmer and random swimmers for property tests; under
pytest-xdist, the compile cache is warmed once before the workers start."""

from __future__ import annotations

import sys
import time

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from magswim.model import Swimmer
from magswim.presets import PAPER, paper_swimmer


@pytest.fixture
def paper():
    """The paper's two-link swimmer (SI) and its forcing (B0 [T], omega [rad/s])."""
    return paper_swimmer(), PAPER.b0, PAPER.omega


def random_swimmer(rng: np.random.Generator, n: int, springs: bool = True) -> Swimmer:
    """A generic chain: unequal links, anisotropic unequal drag, tangential and normal moments."""
    return Swimmer(
        lengths=rng.uniform(0.5, 2.0, n),
        volumes=rng.uniform(0.5, 1.0, n),
        magnetization=2.0,
        m_t=rng.normal(size=n),
        m_n=rng.normal(size=n),
        xi_t=rng.uniform(0.3, 1.0, n),
        xi_n=rng.uniform(1.0, 2.0, n),
        stiffness=rng.uniform(0.0, 3.0, n - 1) if springs else 0.0,
        rest_angles=rng.normal(size=n - 1) if springs else 0.0,
    )


def pytest_collection_modifyitems(config, items):
    """Tests marked ``hardware`` need a real RoboClaw: they run only with MAGSWIM_HARDWARE=1
    and are otherwise deselected (reported as deselected, never as passed or skipped)."""
    import os

    if os.environ.get("MAGSWIM_HARDWARE") == "1":
        return
    keep = [it for it in items if it.get_closest_marker("hardware") is None]
    gone = [it for it in items if it.get_closest_marker("hardware") is not None]
    if gone:
        config.hook.pytest_deselected(items=gone)
        items[:] = keep


def pytest_configure(config):
    """Under pytest-xdist (``-n N``), compile every kernel once, in the controlling process and on
    every core (:func:`magswim.warmup.warmup`), before the workers start: they then load the
    machine code from numba's cache instead of each compiling the same kernels. A warm cache
    costs a few seconds here; a run without ``-n`` compiles on first use as before."""
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    if config.option.collectonly:
        return
    from magswim.warmup import warmup

    t0 = time.perf_counter()
    compiled = sum(task.kernels for task in warmup())
    print(f"compile cache warmed for the workers: {compiled} kernel(s) compiled in "
          f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
