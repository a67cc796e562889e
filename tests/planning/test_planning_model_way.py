"""Planning and the closed loop for swimmers that go the model's way (a nonlocal SlenderBody
model, a cargo).

References: the swimmer's steady speed from its periodic orbit (``floquet``: Newton on the
stroboscopic map by central differences, an independent route from the characterisation's
long simulation); the closed loop against the open loop on the same plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim.analysis import floquet
from magswim.fields import classic
from magswim.hydro import Cargo, SlenderBody
from magswim.planning import Plant, characterize, compare_loops, plan_rectangle
from magswim.presets import PAPER, paper_swimmer


@pytest.mark.parametrize("kind", ["sbt", "cargo"])
def test_characterize_plan_and_close_the_loop(kind):
    base = paper_swimmer()
    sw = (base.replace(hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius))
          if kind == "sbt" else base.replace(cargo=Cargo(2.5e-4, PAPER.viscosity)))
    ch = characterize(sw, PAPER.b0, PAPER.omega)
    orbit = floquet(sw, classic(PAPER.b0, PAPER.omega))
    T = 2 * math.pi / PAPER.omega
    assert ch.speed == pytest.approx(np.hypot(*orbit.displacement) / T, rel=1e-6)
    assert ch.speed < 0.5 * characterize(base, PAPER.b0, PAPER.omega).speed
    # the rotating-field scan: a nonlocal swimmer that steps out may fold beyond its model's
    # range, which counts as not following
    assert 0 < ch.min_radius < 5e-3
    plan = plan_rectangle(3e-3, character=ch)
    cmp = compare_loops(plan, Plant(sw))
    assert cmp.open.metrics.max_cross_track == pytest.approx(plan.metrics.max_cross_track)
    assert cmp.closed.metrics.max_cross_track < 0.7 * cmp.open.metrics.max_cross_track
    assert cmp.closed.metrics.arrival_error < 3e-4
