"""J and curl J of swimmers with nonlocal hydrodynamics (from the model's resistance)."""

from __future__ import annotations

import numpy as np
import pytest

from magswim.geometry import J, J_and_curl, curl_grid
from magswim.geometry.connection import _J_and_curl_nonlocal
from magswim.hydro import RFT, SlenderBody, kinematic_velocity
from magswim.model import Swimmer
from magswim.presets import PAPER, paper_swimmer


def _with(model):
    b = paper_swimmer()
    return Swimmer(lengths=b.lengths, volumes=b.volumes, magnetization=b.magnetization,
                   m_t=b.m_t, m_n=b.m_n, hydrodynamics=model)


def test_the_resistance_route_reproduces_the_closed_form_for_rft():
    """The route nonlocal swimmers take (J = -R_pp^-1 R_ptheta from the two-link table, curl J
    from the table's differentiated Chebyshev series), run on an RFT model, against the closed
    form (paper eq. 8c)."""
    b = paper_swimmer()
    sw = _with(RFT(xi_t=tuple(b.xi_t), xi_n=tuple(b.xi_n)))
    th = np.random.default_rng(1).uniform(-3, 3, (50, 2))
    j_exact, c_exact = J_and_curl(th, b)
    j_fd, c_fd = _J_and_curl_nonlocal(th, sw)
    assert np.allclose(j_fd, j_exact, rtol=0, atol=1e-12 * np.abs(j_exact).max())
    assert np.allclose(c_fd, c_exact, rtol=0, atol=1e-12 * np.abs(c_exact).max())


def test_nonlocal_curl_is_the_derivative_of_J_and_folded_shapes_are_nan():
    """curl J (the table's exact derivative) against central differences of J itself; J
    against the direct (untabulated) resistance; NaN where the links fold beyond 0.9 pi."""
    from magswim.hydro import chain_resistance

    sw = _with(SlenderBody(PAPER.viscosity, PAPER.link_radius))
    rng = np.random.default_rng(2)
    th = rng.uniform(-2.0, 2.0, (20, 2))
    th[:, 1] = th[:, 0] + rng.uniform(-2.5, 2.5, 20)
    Jm, curl = J_and_curl(th, sw)
    h = 1e-5
    e1, e2 = np.array([h, 0.0]), np.array([0.0, h])
    fd = ((J(th + e1, sw)[..., 1] - J(th - e1, sw)[..., 1])
          - (J(th + e2, sw)[..., 0] - J(th - e2, sw)[..., 0])) / (2 * h)
    np.testing.assert_allclose(curl, fd, rtol=0, atol=1e-7 * np.abs(curl).max())
    R = chain_resistance(th, sw.lengths, sw.hydrodynamics)
    direct = -np.linalg.solve(R[:, :2, :2], R[:, :2, 2:])
    np.testing.assert_allclose(Jm, direct, rtol=0, atol=1e-11 * np.abs(direct).max())
    folded = J_and_curl(np.array([[0.0, 2.9], [1.0, 1.0 - 3.0]]), sw)
    assert np.all(np.isnan(folded[0])) and np.all(np.isnan(folded[1]))
    g = curl_grid(sw, n=13)  # the paper's [-pi, 2 pi]^2 holds folded shapes too
    assert np.any(np.isnan(g.curl)) and np.any(np.isfinite(g.curl))


def test_slender_body_J_is_the_models_kinematic_velocity_and_curl_grid_runs():
    sw = _with(SlenderBody(PAPER.viscosity, PAPER.link_radius))
    th = np.array([0.3, 1.2])
    td = np.array([0.7, -0.4])
    qd = kinematic_velocity(th, [td[1] - td[0]], sw.lengths, sw.hydrodynamics)
    # kinematic_velocity also picks theta_1's rate (torque-free); J maps any theta_dot
    Jm = J(th, sw)
    assert np.allclose(Jm @ qd[2:], qd[:2], rtol=1e-10, atol=0)
    g = curl_grid(sw, n=9, lim=(-1.0, 1.0))
    assert g.curl.shape == (9, 9, 2) and np.all(np.isfinite(g.curl))
    with pytest.raises(ValueError, match="N = 2"):
        J(np.zeros(3), Swimmer(lengths=[1e-3] * 3, volumes=[1e-12] * 3, magnetization=1.0,
                               m_t=[1.0] * 3, m_n=0.0,
                               hydrodynamics=SlenderBody(1.0, 5e-5)))


def test_nonlocal_loop_displacement_three_ways():
    """For a SlenderBody swimmer driven around the paper's red loop by the inverted field
    u = H^-1 theta_dot (H from the model's resistance): the line integral of J (from the
    resistance), the Stokes integral of curl J (central differences) and the simulated
    displacement (the two-link table, compiled) agree."""
    from magswim.geometry import line_integral, red_loop, simulate_loop, stokes_integral

    sw = _with(SlenderBody(PAPER.viscosity, PAPER.link_radius))
    loop = red_loop()
    li = line_integral(loop, sw, n=128)
    si = stokes_integral(loop, sw, n=128, n_radial=20)
    sim = simulate_loop(loop, sw, PAPER.omega, rtol=1e-10, atol=1e-13)
    scale = abs(li[0])
    assert scale > 0.05 * PAPER.link_length  # it swims (0.35 mm per cycle)
    assert np.abs(si - li).max() < 1e-6 * scale
    assert np.abs(sim.displacement - li).max() < 1e-6 * scale
    assert sim.tracking_error < 1e-6
    # the test can fail: RFT at the paper's drag ratio goes 65 % farther
    assert line_integral(loop, paper_swimmer(), n=128)[0] > 1.5 * li[0]


def test_nonlocal_inversion_and_its_singular_set():
    from magswim.geometry.control import inverse_field, moment_determinant
    from magswim.model import kinematics as K

    sw = _with(SlenderBody(PAPER.viscosity, PAPER.link_radius))
    rng = np.random.default_rng(4)
    th = rng.uniform(-2.0, 2.0, (12, 2))
    th[:, 1] = th[:, 0] + rng.uniform(-2.0, 2.0, 12)
    td = rng.normal(size=(12, 2))
    u = inverse_field(th, td, sw)
    np.testing.assert_allclose(K.rhs(th, u, sw)[:, 2:], td, rtol=1e-9, atol=1e-12)
    # det H vanishes where the moments are parallel (the straight swimmer), as for RFT
    straight = np.array([[0.4, 0.4], [-1.0, -1.0]])
    H = K.H_matrix(straight, sw)
    assert np.abs(np.linalg.det(H)).max() < 1e-12 * np.abs(np.linalg.det(K.H_matrix(th, sw))).max()
    assert np.all(np.sign(np.linalg.det(K.H_matrix(th, sw))) == np.sign(
        moment_determinant(th, sw)))
