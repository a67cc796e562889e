"""``simulate_batch`` and the mobility of swimmers that go the model's way (a nonlocal
``SlenderBody`` model or a cargo).

References: the same swimmer integrated one field at a time by ``simulate`` (the batch must
be the same runs on the shared grid); the compiled RFT O(N) mobility sweep
(:mod:`magswim.model.kernels`) against the dense resistance solve of the model way, on an RFT
swimmer whose cargo is too small to matter (1e-15 m: 1e-12 of the chain's drag); the two-link
table's velocity (:func:`magswim.simulate.dynamics.velocity`) for a nonlocal swimmer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim import hydro
from magswim.fields.program import classic, constant
from magswim.model import kinematics as K
from magswim.presets import PAPER, paper_swimmer
from magswim.simulate import Dop853, IntegrationError, dynamics, simulate, simulate_batch
from magswim.simulate.api import STATUS_MODEL_FAILED

SB = hydro.SlenderBody(PAPER.viscosity, PAPER.link_radius)
T = 2 * math.pi / PAPER.omega


def test_a_nonlocal_batch_is_its_samples_run_one_by_one():
    sw = paper_swimmer().replace(hydrodynamics=SB)
    fields = [classic(PAPER.b0, w) for w in (0.5 * PAPER.omega, PAPER.omega, 1.5 * PAPER.omega)]
    seen = []
    bt = simulate_batch(sw, fields, (0.0, 2 * T), np.zeros(4),
                        progress=lambda d, n: seen.append((d, n)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    assert bt.q.shape == (3, bt.t.size, 4) and bt.info["hydro_path"] == "two-link table, compiled"
    for i, f in enumerate(fields):
        tr = simulate(sw, f, (0.0, 2 * T), np.zeros(4), save_at=bt.t)
        np.testing.assert_array_equal(bt.q[i], tr.q)
    # many initial states under one field
    q0 = np.array([[0, 0, 0.0, 0.0], [0, 0, 0.5, -0.3]])
    bq = simulate_batch(sw, fields[1], (0.0, T), q0)
    assert not np.allclose(bq.q[0, -1], bq.q[1, -1])
    np.testing.assert_array_equal(bq[1].q, simulate(sw, fields[1], (0.0, T), q0[1],
                                                    save_at=bq.t).q)


def test_a_failed_sample_raises_or_is_marked():
    # antiparallel moments fold the swimmer under a field along x (link 1 turns to pi, link 2
    # to 0) beyond the table's 0.9 pi; without a field (the first sample) nothing moves
    b = paper_swimmer()
    sw = b.replace(m_t=b.m_t * np.array([-1.0, 1.0]), hydrodynamics=SB)
    q0 = np.array([0, 0, 2.5, 0.0])
    f = [constant(0.0, 0.0), constant(PAPER.b0, 0.0)]
    with pytest.raises(IntegrationError, match="sample 1 of 2 failed: the joint angle"):
        simulate_batch(sw, f, (0.0, T), q0)
    bt = simulate_batch(sw, f, (0.0, T), q0, on_failure="nan")
    assert np.all(np.isfinite(bt.q[0])) and np.all(np.isnan(bt.q[1]))
    assert bt.stats[1, 0] == STATUS_MODEL_FAILED and bt.stats[0, 0] == 0
    assert "outside the two-link table's range" in bt.info["failures"][1]
    # the compiled RFT path marks the same way: a step budget only the slow field meets
    fields = [constant(PAPER.b0, 0.0), classic(PAPER.b0, 20 * PAPER.omega)]
    m = Dop853(max_steps=400, lockstep=False)  # the constant field takes 206 steps, the other 719
    with pytest.raises(IntegrationError, match="1 of 2 samples failed"):
        simulate_batch(paper_swimmer(), fields, (0.0, 2 * T), np.zeros(4), method=m)
    bt = simulate_batch(paper_swimmer(), fields, (0.0, 2 * T), np.zeros(4), method=m,
                        on_failure="nan")
    assert np.all(np.isfinite(bt.q[0])) and np.all(np.isnan(bt.q[1])) and bt.stats[1, 0] != 0
    with pytest.raises(ValueError, match="on_failure must be one of"):
        simulate_batch(paper_swimmer(), fields, (0.0, T), np.zeros(4), on_failure="skip")


def _angles(rng, n=24):
    th = rng.uniform(-2.0, 2.0, (n, 2))
    th[:, 1] = th[:, 0] + rng.uniform(-2.5, 2.5, n)
    return th


def test_the_model_way_mobility_reproduces_the_rft_kernel():
    base = paper_swimmer(m_n=[0.3, -0.2]).replace(stiffness=1e-7, rest_angles=0.2)
    tiny = base.replace(cargo=hydro.Cargo(1e-15, PAPER.viscosity))
    assert not tiny.is_local
    th = _angles(np.random.default_rng(0))
    G0, d0 = K.mobility(th, base)
    G1, d1 = K.mobility(th, tiny)
    np.testing.assert_allclose(G1, G0, rtol=0, atol=1e-10 * np.abs(G0).max())
    np.testing.assert_allclose(d1, d0, rtol=0, atol=1e-10 * np.abs(d0).max())
    # the test can fail: a real cargo changes the mobility
    G2, _ = K.mobility(th, base.replace(cargo=hydro.Cargo(3e-4, PAPER.viscosity)))
    assert np.abs(G2 - G0).max() > 0.05 * np.abs(G0).max()


def test_nonlocal_mobility_matches_the_tables_velocity():
    sw = paper_swimmer(m_n=[0.3, -0.2]).replace(hydrodynamics=SB, stiffness=1e-7)
    rng = np.random.default_rng(1)
    th = _angles(rng)
    u = rng.normal(size=(th.shape[0], 2)) * PAPER.b0
    v = dynamics.velocity(th, u, sw)
    np.testing.assert_allclose(K.rhs(th, u, sw), v, rtol=0, atol=1e-9 * np.abs(v).max())
    H = K.H_matrix(th, sw)
    assert H.shape == (th.shape[0], 2, 2)
