"""Basins of a swimmer that goes the model's way (nonlocal hydrodynamics): the starts that
fold beyond the model's range are marked, the others reach the orbit ``floquet`` finds."""

from __future__ import annotations

import numpy as np
import pytest

from magswim.analysis import basins, floquet, phase_portrait
from magswim.fields import classic
from magswim.hydro import SlenderBody
from magswim.plotting.analysis import plot_basins
from magswim.presets import PAPER, paper_swimmer


@pytest.mark.slow
def test_nonlocal_basins_mark_folding_starts_and_find_the_orbit():
    sw = paper_swimmer().replace(hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius))
    u = classic(PAPER.b0, PAPER.omega)
    b = basins(sw, u, n=7, periods=30)
    labels = set(np.unique(b.label).tolist())
    assert labels <= {-2, -1, 0} and 0 in labels and -2 in labels
    assert b.fraction(0) > 0.5
    orbit = floquet(sw, u)
    assert len(b.orbits) == 1
    np.testing.assert_allclose(np.abs(b.orbits[0].multipliers), np.abs(orbit.multipliers),
                               rtol=1e-6)
    # the starts that failed are the ones whose joint angle reached the table's 0.9 pi: the
    # unfolded straight start (0, 0) is never among them
    i = int(np.argmin(np.abs(b.axes[0])))
    j = int(np.argmin(np.abs(b.axes[1])))
    assert b.label[i, j] == 0
    fig = plot_basins(b)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(t.startswith("failed") for t in texts)


def test_nonlocal_phase_portrait_keeps_the_starts_that_stay_in_range():
    sw = paper_swimmer().replace(hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius))
    u = classic(PAPER.b0, PAPER.omega)
    p = phase_portrait(sw, u, periods=4)
    failed = np.all(np.isnan(p.theta), axis=(1, 2))
    assert failed.any() and not failed.all()
    assert np.all(np.isfinite(p.theta[~failed]))
    # the orbit over one period closes on itself (the fixed point of the stroboscopic map)
    np.testing.assert_allclose(p.orbit_theta[-1] - 2 * np.pi * p.orbit.winding,
                               p.orbit_theta[0], atol=1e-8)
