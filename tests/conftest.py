"""Shared fixtures: the paper's swimmer and random swimmers for property tests."""

from __future__ import annotations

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
