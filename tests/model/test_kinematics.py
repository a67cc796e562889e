"""The quasi-static balance: O(N) sweep against an independent dense solve, the connection,
singularity of H, and batching.

Tiers: independent methods (sweep vs dense quadrature assembly; J = P H^-1 vs the force-balance
connection), closed forms (rigid straight rod), and published statements (paper, sec. IV-B: H is
singular exactly on theta1 = theta2 when m_n = 0).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from magswim.model import (
    H_matrix,
    Swimmer,
    connection,
    connection_J,
    kinematic_velocity,
    link_points,
    mobility,
    mobility_dense,
    rhs,
)
from magswim.presets import paper_swimmer

from ..conftest import random_swimmer


@pytest.mark.parametrize("n", [2, 3, 5, 12])
def test_sweep_matches_dense_solve(n):
    # independent method: explicit Gauss quadrature of RFT and a dense (N+2)x(N+2) solve
    rng = np.random.default_rng(n)
    sw = random_swimmer(rng, n)
    th = rng.normal(size=(7, n)) * 2.0
    G, d = mobility(th, sw)
    Gd, dd = mobility_dense(th, sw)
    np.testing.assert_allclose(G, Gd, rtol=0, atol=1e-11 * np.abs(Gd).max())
    np.testing.assert_allclose(d, dd, rtol=0, atol=1e-11 * np.abs(dd).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6))
def test_sweep_matches_dense_property(seed, n):
    rng = np.random.default_rng(seed)
    sw = random_swimmer(rng, n)
    th = rng.uniform(-np.pi, np.pi, size=(3, n))
    G, d = mobility(th, sw)
    Gd, dd = mobility_dense(th, sw)
    assert np.abs(G - Gd).max() <= 1e-10 * max(1.0, np.abs(Gd).max())
    assert np.abs(d - dd).max() <= 1e-10 * max(1.0, np.abs(dd).max())


def test_balance_residuals_vanish():
    # the solution must satisfy the force balance: p_dot = C theta_dot with C from the force
    # integrals alone (an independent formula), for any field and with springs
    rng = np.random.default_rng(1)
    sw = random_swimmer(rng, 6)
    th = rng.normal(size=(4, 6))
    qd = rhs(th, rng.normal(size=(4, 2)), sw)
    C = connection(th, sw)
    np.testing.assert_allclose(qd[..., :2], np.einsum("bij,bj->bi", C, qd[..., 2:]), atol=1e-12)


def test_J_equals_connection_and_is_independent_of_magnetisation():
    # paper eq. 8: J = P H^-1; by the force balance it is the hydrodynamic connection, so it
    # cannot depend on m
    rng = np.random.default_rng(2)
    th = rng.uniform(-np.pi, np.pi, size=(50, 2))
    th = th[np.abs(np.sin((th[:, 0] - th[:, 1]) / 2)) > 0.05]
    Js = []
    for mt, mn in [([1, 2], 0.0), ([1, 1], 0.0), ([0.3, -2.0], [0.5, 0.1]), ([2, 5], [1, 0])]:
        sw = paper_swimmer().replace(m_t=mt, m_n=mn)
        J = connection_J(th, sw)
        np.testing.assert_allclose(J, connection(th, sw), rtol=1e-9, atol=1e-15)
        Js.append(J)
    for J in Js[1:]:
        np.testing.assert_allclose(J, Js[0], rtol=1e-8, atol=1e-15)


def test_H_singular_exactly_on_theta1_eq_theta2_when_m_n_zero():
    # paper sec. IV-A: the straightened configuration makes H singular when m_n = 0
    sw = paper_swimmer()
    a = np.linspace(-np.pi, np.pi, 13)
    H_on = H_matrix(np.stack([a, a], -1), sw)
    scale = np.abs(H_on).max()
    assert np.abs(np.linalg.det(H_on)).max() < 1e-12 * scale**2
    off = np.stack([a, a + 0.3], -1)
    assert np.abs(np.linalg.det(H_matrix(off, sw))).min() > 1e-4 * scale**2
    # with a normal component the straight configuration is no longer singular
    sw_n = sw.replace(m_n=[0.4, -0.2])
    assert np.abs(np.linalg.det(H_matrix(np.stack([a, a], -1), sw_n))).min() > 1e-3 * scale**2


def test_straight_rod_closed_form():
    # closed form: a straight rod of two equal halves (length L each, moment mu each) rotates
    # rigidly about its centre at w = 3 mu B sin(phi - theta) / (xi_n L^3)
    L, mu, B, xin = 2.0, 0.7, 1.3, 1.5
    sw = Swimmer(lengths=[L, L], volumes=1.0, magnetization=mu, m_t=1.0, m_n=0.0, xi_t=0.5,
                 xi_n=xin)
    theta = np.array([0.4, 0.4])
    phi = 1.1
    qd = rhs(theta, B * np.array([np.cos(phi), np.sin(phi)]), sw)
    w = 3 * mu * B * np.sin(phi - 0.4) / (xin * L**3)
    np.testing.assert_allclose(qd[2:], [w, w], rtol=1e-13)
    # the centre p_1 + L t stays put: x_dot = -L w n
    np.testing.assert_allclose(qd[:2], -L * w * np.array([-np.sin(0.4), np.cos(0.4)]),
                               rtol=1e-12)


@pytest.mark.parametrize("k", [1e2, 1e3, 1e4])
def test_stiff_chain_converges_to_rigid_rod(k):
    # convergence: N elastic links with stiffness k -> rigid rod of length N L with moment
    # N mu, rotating about its centre at w = N mu B sin / (xi_n (N L)^3 / 12)
    n, L, mu, B = 6, 1.0, 1.0, 1.0
    sw = Swimmer(lengths=np.full(n, L), volumes=1.0, magnetization=mu, m_t=1.0, m_n=0.0,
                 xi_t=0.5, xi_n=1.0, stiffness=k)
    qd = rhs(np.zeros(n), [0.0, B], sw)  # field perpendicular to the rod
    w_rigid = n * mu * B / ((n * L) ** 3 / 12)
    # straight configuration, no bending yet: springs exert nothing, so the joint rates differ
    # from rigid at first; after relaxing under the springs the chain turns rigidly: check the
    # spring-dominated quasi-steady rate by integrating briefly
    from magswim.fields import constant
    from magswim.simulate import Scipy, simulate

    tr = simulate(sw, constant(0.0, B), (0.0, 20.0 / k), np.zeros(n + 2),
                  method=Scipy("Radau", rtol=1e-9, atol=1e-12), save_at=[0.0, 20.0 / k])
    qd = rhs(tr.theta[-1], [0.0, B], sw)
    rel = np.abs(qd[2:] - w_rigid).max() / w_rigid
    # measured rel * k^2 = 28.42, 28.49, 28.50 at k = 1e2, 1e3, 1e4: the deviation from the
    # rigid rate is second order in the compliance 1/k (a first-order error, or a rate that
    # does not converge, fails this at every k)
    assert rel < 35.0 / k**2


def test_batched_parameters_and_configurations_broadcast():
    rng = np.random.default_rng(3)
    sws = [random_swimmer(rng, 3) for _ in range(4)]
    batch = Swimmer.stack(sws)
    th = rng.normal(size=(4, 3))
    G, d = mobility(th, batch)
    for i, s in enumerate(sws):
        Gi, di = mobility(th[i], s)
        np.testing.assert_allclose(G[i], Gi, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(d[i], di, rtol=1e-14, atol=1e-15)
    # configurations (5, 4, 3) against the (4,) parameter batch
    th2 = rng.normal(size=(5, 4, 3))
    assert mobility(th2, batch)[0].shape == (5, 4, 5, 2)
    # a large batch takes the parallel kernel and must agree
    big = rng.normal(size=(5000, 3))
    Gb, _ = mobility(big, sws[0])
    np.testing.assert_allclose(Gb[:10], mobility(big[:10], sws[0])[0], rtol=1e-14)


def test_kinematic_mode_consistency_with_magnetic_mode():
    # independent check of the reconstruction equation: feeding the joint rates produced by the
    # magnetic model back into the kinematic mode must reproduce the magnetic model's body
    # motion (both satisfy the same total force and torque balance... only when the external
    # torque has zero total: use a pure couple-free case: isotropic links, field along the rod)
    rng = np.random.default_rng(4)
    sw = random_swimmer(rng, 4, springs=True)
    th = rng.normal(size=(6, 4))
    # with zero field, the motion is driven by the springs (internal torques): the kinematic
    # mode with the spring-driven joint rates must give the same rigid motion
    qd = rhs(th, np.zeros((6, 2)), sw)
    alpha_dot = np.diff(qd[..., 2:], axis=-1)
    qk = kinematic_velocity(th, alpha_dot, sw)
    np.testing.assert_allclose(qk, qd, rtol=1e-9, atol=1e-12 * np.abs(qd).max())


def test_link_points():
    q = np.array([1.0, 2.0, 0.0, np.pi / 2])
    pts = link_points(q, [1.0, 2.0])
    np.testing.assert_allclose(pts, [[1, 2], [2, 2], [2, 4]], atol=1e-15)


@pytest.mark.parametrize(
    "theta, message",
    [
        (np.zeros(3), "theta must have N = 2"),
        ([np.nan, 0.0], "theta must be finite"),
        ([np.inf, 0.0], "theta must be finite"),
    ],
)
def test_bad_configurations(theta, message):
    with pytest.raises(ValueError, match=message):
        mobility(theta, paper_swimmer())


def test_bad_field_and_J_for_three_links():
    sw = paper_swimmer()
    with pytest.raises(ValueError, match="u must be finite"):
        rhs([0.0, 0.1], [np.nan, 0.0], sw)
    with pytest.raises(ValueError, match="u must have 2 components"):
        rhs([0.0, 0.1], [1.0, 0.0, 0.0], sw)
    sw3 = Swimmer(lengths=[1, 1, 1], volumes=1, magnetization=1, m_t=1, m_n=0, xi_t=0.5, xi_n=1)
    with pytest.raises(ValueError, match="N = 2 links"):
        connection_J(np.zeros(3), sw3)
