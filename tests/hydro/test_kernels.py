"""Kernels of magswim.hydro: the regularised Stokeslet, its wall image system and the Galerkin
panel integrals.

Tiers: closed forms (Cortez, Fauci & Medovikov 2005, eq. 10; Blake 1971's singular image tensor,
implemented here independently with finite-difference derivatives; the Lorentz/Faxen self-image
mobility of a point force next to a wall), properties that a wrong kernel breaks (no-slip on the
wall, zero divergence, reciprocity, positive definiteness), and independent quadrature of the
panel integrals (scipy's adaptive ``quad``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from magswim.hydro import SlenderBody, Wall, chain_resistance, stokeslet_matrix
from magswim.hydro.stokeslets import _direct_add, _image_add, panel_matrix

RNG = np.random.default_rng(20240601)


def kernel(x, y, eps, wall):
    """Full 8 pi mu-scaled kernel K(x, y) (velocity at x per unit force at y)."""
    blk = np.zeros((3, 3))
    _direct_add(x[0] - y[0], x[1] - y[1], x[2] - y[2], eps * eps, 1.0, blk)
    if wall:
        _image_add(x[0], x[1], x[2], y[0], y[1], y[2], eps * eps, 1.0, blk)
    return blk


def cortez(x, y, eps):
    """Cortez, Fauci & Medovikov (2005), eq. 10, written out independently."""
    r = np.asarray(x, float) - np.asarray(y, float)
    r2 = r @ r
    return ((r2 + 2 * eps**2) * np.eye(3) + np.outer(r, r)) / (r2 + eps**2) ** 1.5


def blake(x, y, dh=1e-5):
    """Blake (1971), eq. 16: the singular Stokeslet above a no-slip wall z = 0 (8 pi mu
    scaled), derivative of the bracket by central differences (independent of our algebra)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    h = y[2]
    ystar = y * np.array([1.0, 1.0, -1.0])

    def S(v):
        n = np.linalg.norm(v)
        return np.eye(3) / n + np.outer(v, v) / n**3

    def bracket(R):  # h R_i / R^3 - (delta_i3 / R + R_i R_3 / R^3), as a vector in i
        n = np.linalg.norm(R)
        return h * R / n**3 - (np.eye(3)[2] / n + R * R[2] / n**3)

    R = x - ystar
    G = S(x - y) - S(R)
    D = np.diag([1.0, 1.0, -1.0])
    for k in range(3):
        e = np.zeros(3)
        e[k] = dh
        dk = (bracket(R + e) - bracket(R - e)) / (2 * dh)  # d/dR_k of the bracket (vector in i)
        for j in range(3):
            G[:, j] += 2 * h * D[j, k] * dk
    return G


def test_free_kernel_is_cortez_fauci_medovikov():
    for _ in range(5):
        x, y = RNG.normal(size=3), RNG.normal(size=3)
        eps = RNG.uniform(0.01, 1.0)
        np.testing.assert_allclose(kernel(x, y, eps, False), cortez(x, y, eps), rtol=1e-13,
                                   atol=0)
    # and the public matrix carries the 1/(8 pi mu) and the point-by-point layout
    pts = RNG.uniform(0.5, 1.5, (4, 3))
    M = stokeslet_matrix(pts, 0.2, 2.0)
    np.testing.assert_allclose(M[3:6, 6:9], cortez(pts[1], pts[2], 0.2) / (16 * math.pi),
                               rtol=1e-13)


def test_wall_kernel_is_blake_as_eps_vanishes():
    for _ in range(5):
        x = RNG.uniform(-1, 1, 3)
        x[2] = RNG.uniform(0.2, 2.0)
        y = RNG.uniform(-1, 1, 3)
        y[2] = RNG.uniform(0.2, 2.0)
        ref = blake(x, y)
        np.testing.assert_allclose(kernel(x, y, 0.0, True), ref, rtol=0,
                                   atol=1e-8 * np.abs(ref).max())
        # regularisation error is O(eps^2) away from the point
        err = [np.abs(kernel(x, y, e, True) - ref).max() for e in (1e-2, 5e-3)]
        assert 3.0 < err[0] / err[1] < 5.0


def test_self_image_mobility_is_lorentz_faxen():
    # image part of a point force's own velocity at height h (Lorentz 1907; Faxen; first
    # reflection of the sphere-wall mobility, 1 - 9a/16h parallel and 1 - 9a/8h normal):
    # 8 pi mu u_image = -(3/4h) f parallel, -(3/2h) f normal
    h = 0.7
    y = np.array([0.2, -0.1, h])
    blk = np.zeros((3, 3))
    _image_add(y[0], y[1], y[2], y[0], y[1], y[2], 0.0, 1.0, blk)
    np.testing.assert_allclose(blk, np.diag([-0.75, -0.75, -1.5]) / h, rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("eps", [0.0, 0.05, 0.4])
def test_wall_no_slip_is_exact(eps):
    # the regularised image system cancels the flow on z = 0 exactly, for every eps
    for _ in range(6):
        y = RNG.uniform(-1, 1, 3)
        y[2] = RNG.uniform(0.1, 2.0)
        x = RNG.uniform(-2, 2, 3)
        x[2] = 0.0
        K = kernel(x, y, eps, True)
        assert np.abs(K).max() <= 1e-14 * np.abs(kernel(x, y, eps, False)).max()
    # and fails if a term is dropped (the test can fail): the rotlet is O(eps^2)
    if eps > 0:
        blk = np.zeros((3, 3))
        _image_add(x[0], x[1], x[2], y[0], y[1], y[2], 0.0, 1.0, blk)  # eps = 0 images
        _direct_add(*(x - y), eps * eps, 1.0, blk)
        assert np.abs(blk).max() > 1e-6


def test_wall_kernel_is_divergence_free():
    d = 1e-5
    for _ in range(4):
        y = RNG.uniform(-1, 1, 3)
        y[2] = RNG.uniform(0.3, 1.0)
        x = RNG.uniform(-1, 1, 3)
        x[2] = RNG.uniform(0.3, 1.0)
        div = np.zeros(3)
        for i in range(3):
            e = np.zeros(3)
            e[i] = d
            div += (kernel(x + e, y, 0.2, True)[i] - kernel(x - e, y, 0.2, True)[i]) / (2 * d)
        assert np.abs(div).max() < 1e-7 * np.abs(kernel(x, y, 0.2, True)).max()


def test_kernels_are_reciprocal_and_positive_definite():
    # reciprocal theorem: K_ij(x, y) = K_ji(y, x), also with the regularised images and for
    # points at different heights; the point matrices are positive definite
    for _ in range(5):
        x = RNG.uniform(-1, 1, 3)
        y = RNG.uniform(-1, 1, 3)
        x[2], y[2] = RNG.uniform(0.1, 2.0, 2)
        for eps in (0.0, 0.1, 0.5):
            K1, K2 = kernel(x, y, eps, True), kernel(y, x, eps, True)
            assert np.abs(K1 - K2.T).max() <= 1e-14 * np.abs(K1).max()
    pts = RNG.uniform(0, 1, (40, 3)) + np.array([0, 0, 0.05])
    for wall in (False, True):
        M = stokeslet_matrix(pts, 0.05, 1.0, wall=wall)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def _panels_matrix(A, T, hl, e2, link, joint_next, wall=False, dim=3):
    from magswim.hydro.chain import _gauss

    out = np.empty((dim * len(hl), dim * len(hl)))
    g6, w6 = _gauss(6)
    g3, w3 = _gauss(3)
    g8, w8 = _gauss(8)
    g4, w4 = _gauss(4)
    panel_matrix(np.asarray(A, float), np.asarray(T, float), np.asarray(hl, float),
                 np.asarray(e2, float), np.asarray(link, np.int64),
                 np.asarray(joint_next, np.bool_), wall, dim, g6, w6, g3, w3, g4, w4, g4, w4,
                 g8, w8, 4, out)
    return out


def _dblquad_direct(x0, tx, hx, y0, ty, hy, eps):
    """Reference double integral of S_eps over two segments (scipy adaptive quad, nested)."""
    x0, tx, y0, ty = (np.asarray(v, float) for v in (x0, tx, y0, ty))
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(i, 3):
            def inner(s, i=i, j=j):
                x = x0 + s * tx
                return quad(lambda u: cortez(x, y0 + u * ty, eps)[i, j], 0, hy, limit=200,
                            epsabs=0, epsrel=1e-11)[0]
            out[i, j] = out[j, i] = quad(inner, 0, hx, limit=200, epsabs=0, epsrel=1e-10)[0]
    return out


def test_collinear_panels_closed_form():
    # same link: the closed-form double integral against adaptive quadrature
    t = np.array([math.cos(0.3), math.sin(0.3), 0.0])
    A = [[0, 0, 0], 0.1 * t, 0.55 * t]
    M = _panels_matrix(A, [t, t, t], [0.1, 0.45, 0.2], [0.03**2, 0.05**2, 0.02**2],
                       [0, 0, 0], [False] * 3)
    for k, l in ((0, 0), (0, 1), (1, 2), (0, 2)):
        eps = math.sqrt(0.5 * ([0.03, 0.05, 0.02][k] ** 2 + [0.03, 0.05, 0.02][l] ** 2))
        ref = _dblquad_direct(A[k], t, [0.1, 0.45, 0.2][k], A[l], t, [0.1, 0.45, 0.2][l], eps)
        np.testing.assert_allclose(M[3 * k:3 * k + 3, 3 * l:3 * l + 3], ref, rtol=0,
                                   atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("angle", [0.4, 2.0, 2.8])
def test_joint_and_near_panels_quadrature(angle):
    # different links: Duffy rule at the joint, Gauss products elsewhere, against adaptive
    # quadrature (relative accuracy 1e-3 for panels about 2 blobs long)
    t1 = np.array([1.0, 0.0, 0.0])
    t2 = np.array([math.cos(angle), math.sin(angle), 0.0])
    h, eps = 0.1, 0.05
    A = [[-2 * h, 0, 0], [-h, 0, 0], [0, 0, 0], h * t2]
    M = _panels_matrix(A, [t1, t1, t2, t2], [h] * 4, [eps**2] * 4, [0, 0, 1, 1],
                       [False, True, False, False])
    for k, l in ((1, 2), (0, 2), (1, 3), (0, 3)):
        ref = _dblquad_direct(A[k], [t1, t1, t2, t2][k], h, A[l], [t1, t1, t2, t2][l], h, eps)
        np.testing.assert_allclose(M[3 * k:3 * k + 3, 3 * l:3 * l + 3], ref, rtol=0,
                                   atol=1e-3 * np.abs(ref).max())


def test_straight_chain_equals_one_long_link():
    # cross-link quadrature (Duffy at the joint, Gauss beyond) against the closed form: two
    # collinear cylinder links = one link of twice the length with twice the panels
    mu, a = 1.3, 0.02
    two = chain_resistance([0.4, 0.4], [1.0, 1.0], SlenderBody(mu, a, 8, profile="cylinder"))
    one = chain_resistance([0.4], [2.0], SlenderBody(mu, a, 16, profile="cylinder"))
    rigid = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1.0]])  # theta_1 = theta_2
    np.testing.assert_allclose(rigid.T @ two @ rigid, one, rtol=0, atol=1e-6 * np.abs(one).max())


def test_galerkin_matrix_with_wall_is_symmetric_positive_definite():
    from magswim.hydro.chain import _slender_matrices

    m = SlenderBody(1.0, 0.04, 12, wall=Wall(0.1))
    M, _, _ = _slender_matrices(np.array([0.1, 1.2, -0.4]), np.array([1.0, 0.8, 1.1]), m)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
