"""Regularised Stokeslets in free space and above a plane wall, and their Galerkin panel matrix.

Free space (Cortez, Fauci & Medovikov, Phys. Fluids 17, 031504 (2005), eq. 10, blob
``phi_eps(r) = 15 eps^4 / (8 pi (r^2 + eps^2)^{7/2})``): a force ``f`` [N] at ``y`` drives the
velocity at ``x``, with ``r = x - y`` and ``r_eps^2 = |r|^2 + eps^2``::

    u(x) = S_eps(r) f / (8 pi mu),   S_eps(r) = [(|r|^2 + 2 eps^2) I + r r^T] / r_eps^3

Wall ``z = 0`` (the fluid is ``z > 0``), source at height ``h = y_3``; image point
``y* = (y_1, y_2, -h)``, ``R = x - y*``, ``R_eps^2 = |R|^2 + eps^2``, ``D = diag(1, 1, -1)``.
The image system of Blake (Proc. Camb. Phil. Soc. 70, 303 (1971)) regularised as in Ainley,
Durkin, Embid, Boindala & Cortez (J. Comput. Phys. 227, 4600 (2008)): a regularised image
Stokeslet, a regularised Stokeslet doublet, a regularised potential dipole (blob
``psi_eps = 3 eps^2 / (4 pi r_eps^5)``, for which the dipole is exactly divergence-free) and a
regularised rotlet of strength O(eps^2) that cancels the last residue at the wall::

    8 pi mu u_i = [S_eps(r) - S_eps(R)]_ij f_j
        - 2h D_jj d/dR_j S_eps,i3(R) f_j                               (Stokeslet doublet)
        + 2h^2 D_jj [delta_ij (|R|^2 - 2 eps^2) - 3 R_i R_j] / R_eps^5 f_j   (potential dipole)
        + 6 eps^2 h D_jj [delta_ij R_3 - delta_i3 R_j] / R_eps^5 f_j         (rotlet)

with ``d/dR_j S_eps,i3 = [2 delta_i3 R_j + delta_ij R_3 + delta_3j R_i] / R_eps^3
- 3 [delta_i3 (|R|^2 + 2 eps^2) + R_i R_3] R_j / R_eps^5``. We derived this form ourselves
(symbolically) from Blake's system by regularising each image and adding the O(eps^2) rotlet;
the tests check its properties directly: the velocity vanishes *exactly* on the wall for every
``eps``, every term is divergence-free, at ``eps = 0`` it is Blake's tensor (the self-image
mobility ``-3/(4h)``, ``-3/(2h)`` of Lorentz/Faxen), and it is reciprocal,
``K_ij(x, y) = K_ji(y, x)`` for any two points above the wall, so Galerkin matrices built from it
are symmetric.

Galerkin panel matrix
---------------------
Each link carries ``P`` straight panels with a constant force density ``F_k`` [N/m] each; the
velocity is tested against the same piecewise-constant functions, so the matrix entries are the
double integrals ``M_kl = int_k int_l K(x, y) ds_y ds_x / (8 pi mu)``. ``M`` is symmetric by
construction: the kernel is reciprocal and every rule below is symmetric in the two panels, so
each pair ``(k, l)`` is computed once and ``M_lk = M_kl^T`` holds exactly (no symmetrisation).
Positive definiteness: for a uniform blob the exact Galerkin matrix of the free kernel is
positive definite (the blob's Fourier transform, proportional to ``(k eps)^2 K_2(k eps)``, is
positive); with the spheroid's per-pair blob, the quadrature and the images it is positive
definite in practice, which the Cholesky factorisation checks (it raises otherwise, e.g. for
links folded onto each other). The quadrature rules are chosen from the chain's topology only
(never from the geometry, so the matrix is an analytic function of the angles):

* same link (collinear panels): closed form. With ``r = s - s'`` along the link, the
  tangential and normal parts of ``S_eps`` are ``2 / r_eps`` and ``1 / r_eps + eps^2 / r_eps^3``,
  whose second antiderivatives are ``G_t(r) = 2 r asinh(r/eps) - 2 r_eps`` and
  ``G_n(r) = r asinh(r/eps)``; the double integral over ``[a, b] x [c, d]`` is
  ``G(b - c) - G(a - c) - G(b - d) + G(a - d)``;
* the two panels meeting at a joint: Duffy's transformation of the square into two triangles
  with the corner at the joint, graded ``u = tau^2`` towards the corner (``JOINT_ORDER`` squared
  nodes per triangle);
* other pairs on different links: Gauss-Legendre products of ``NEAR_ORDER`` squared nodes if the
  panels are at most ``NEAR_RANGE`` panels apart along the chain, ``FAR_ORDER`` squared beyond;
* the wall images (smooth on the scale ``2 gap``): for pairs at most ``NEAR_RANGE`` panels
  apart a composite rule, each panel cut into ``ceil(h / (2 gap))`` pieces (at most 4, which
  limits the panel length to ``8 gap``) of ``IMAGE_ORDER`` Gauss points; farther pairs
  ``IMAGE_ORDER`` Gauss points per panel.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from .._jit import INLINE, KERNEL
from .._validate import as_float_array, require_finite, require_range

__all__ = ["stokeslet_matrix", "NEAR_ORDER", "FAR_ORDER", "NEAR_RANGE", "JOINT_ORDER",
           "IMAGE_ORDER", "IMAGE_MAX_PIECES"]

NEAR_ORDER = 6
FAR_ORDER = 3
NEAR_RANGE = 4
JOINT_ORDER = 8
IMAGE_ORDER = 4
IMAGE_MAX_PIECES = 4


@njit(**INLINE)
def _direct_add(rx, ry, rz, e2, w, blk):
    """``blk += w S_eps(r)`` (free-space regularised Stokeslet, 8 pi mu scaled)."""
    r2 = rx * rx + ry * ry + rz * rz
    re2 = r2 + e2
    inv3 = 1.0 / (re2 * math.sqrt(re2))
    d = (r2 + 2.0 * e2) * inv3 * w
    c = inv3 * w
    blk[0, 0] += d + c * rx * rx
    blk[0, 1] += c * rx * ry
    blk[0, 2] += c * rx * rz
    blk[1, 0] += c * ry * rx
    blk[1, 1] += d + c * ry * ry
    blk[1, 2] += c * ry * rz
    blk[2, 0] += c * rz * rx
    blk[2, 1] += c * rz * ry
    blk[2, 2] += d + c * rz * rz


@njit(**INLINE)
def _image_add(x0, x1, x2, y0, y1, y2, e2, w, blk):
    """``blk += w K_image(x, y)``: the wall image part (module docstring) of the velocity at
    ``x`` due to a unit force at ``y``, wall ``z = 0``, 8 pi mu scaled."""
    h = y2
    R = (x0 - y0, x1 - y1, x2 + h)
    R2 = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    re2 = R2 + e2
    re = math.sqrt(re2)
    inv3 = 1.0 / (re2 * re)
    inv5 = inv3 / re2
    for i in range(3):
        di3 = 1.0 if i == 2 else 0.0
        for j in range(3):
            dij = 1.0 if i == j else 0.0
            d3j = 1.0 if j == 2 else 0.0
            sgn = -1.0 if j == 2 else 1.0
            stokes = (dij * (R2 + 2.0 * e2) + R[i] * R[j]) * inv3
            dbl = ((2.0 * di3 * R[j] + dij * R[2] + d3j * R[i]) * inv3
                   - 3.0 * (di3 * (R2 + 2.0 * e2) + R[i] * R[2]) * R[j] * inv5)
            dip = (dij * (R2 - 2.0 * e2) - 3.0 * R[i] * R[j]) * inv5
            rot = (dij * R[2] - di3 * R[j]) * inv5
            val = (-stokes + sgn * (-2.0 * h * dbl + 2.0 * h * h * dip + 6.0 * e2 * h * rot))
            blk[i, j] += w * val


@njit(**KERNEL)
def point_matrix(pts, e2, wall, out):
    """Point-force regularised Stokeslet matrix (8 pi mu scaled), ``out (3M, 3M)``:
    ``u_k = sum_l out[3k:3k+3, 3l:3l+3] f_l``. ``wall``: include the image system (wall z=0)."""
    m = pts.shape[0]
    blk = np.zeros((3, 3))
    for k in range(m):
        for l in range(k, m):
            blk[:, :] = 0.0
            _direct_add(pts[k, 0] - pts[l, 0], pts[k, 1] - pts[l, 1], pts[k, 2] - pts[l, 2],
                        e2, 1.0, blk)
            if wall:
                _image_add(pts[k, 0], pts[k, 1], pts[k, 2], pts[l, 0], pts[l, 1], pts[l, 2],
                           e2, 1.0, blk)
            for i in range(3):
                for j in range(3):
                    out[3 * k + i, 3 * l + j] = blk[i, j]
                    out[3 * l + j, 3 * k + i] = blk[i, j]


@njit(**INLINE)
def _g2n(r, eps):
    return r * math.asinh(r / eps)


@njit(**INLINE)
def _g2t(r, eps):
    return 2.0 * r * math.asinh(r / eps) - 2.0 * math.sqrt(r * r + eps * eps)


@njit(**INLINE)
def _collinear_add(hk, d0, hl, tx, ty, tz, e2, blk):
    """Exact double integral of ``S_eps`` over two collinear panels ``[0, hk]`` and
    ``[d0, d0 + hl]`` along the unit direction ``t``."""
    eps = math.sqrt(e2)
    a = 0.0
    b = hk
    c = d0
    d = d0 + hl
    i_n = _g2n(b - c, eps) - _g2n(a - c, eps) - _g2n(b - d, eps) + _g2n(a - d, eps)
    i_t = _g2t(b - c, eps) - _g2t(a - c, eps) - _g2t(b - d, eps) + _g2t(a - d, eps)
    t = (tx, ty, tz)
    for i in range(3):
        for j in range(3):
            dij = 1.0 if i == j else 0.0
            blk[i, j] += i_n * (dij - t[i] * t[j]) + i_t * t[i] * t[j]


@njit(**KERNEL)
def panel_matrix(A, T, hl, e2p, link, joint_next, wall, dim, gq_near, gw_near, gq_far, gw_far,
                 gq_img, gw_img, gq_imgf, gw_imgf, gq_j, gw_j, near_range, out):
    """Galerkin matrix of the panels (module docstring), 8 pi mu scaled.

    Parameters
    ----------
    A, T : (P, 3) float
        Start point [m] and unit direction of each panel (ordered along the chain).
    hl : (P,) float
        Panel lengths [m].
    e2p : (P,) float
        ``eps_k^2`` [m^2]; a pair uses ``(eps_k^2 + eps_l^2) / 2``.
    link : (P,) int
        Link of each panel.
    joint_next : (P,) bool
        Panel ``k`` ends at the joint where panel ``k+1`` starts (on the next link).
    wall : bool
        Add the wall images (wall at z = 0, panels above it).
    dim : int
        2: in-plane components only (free space, panels in one plane z = const: the out-of-plane
        force decouples exactly); 3: all components.
    gq_*, gw_* : float arrays
        Quadrature nodes and weights on [0, 1]: Gauss-Legendre for the near, far and joint
        rules; for the wall images a composite Gauss rule (``img``, pairs at most
        ``near_range`` panels apart) and a Gauss rule (``imgf``, pairs farther apart).
    near_range : int
    out : (dim P, dim P) float
    """
    p = A.shape[0]
    blk = np.zeros((3, 3))
    for k in range(p):
        for l in range(k, p):
            blk[:, :] = 0.0
            e2 = 0.5 * (e2p[k] + e2p[l])
            if link[k] == link[l]:
                d0 = ((A[l, 0] - A[k, 0]) * T[k, 0] + (A[l, 1] - A[k, 1]) * T[k, 1]
                      + (A[l, 2] - A[k, 2]) * T[k, 2])
                _collinear_add(hl[k], d0, hl[l], T[k, 0], T[k, 1], T[k, 2], e2, blk)
            elif l == k + 1 and joint_next[k]:
                # Duffy: x = J - u a, y = J + v b with J the joint, a = hk t_k, b = hl t_l;
                # K even, so K(x - y) = K(u a + v b). Triangles v = u w and u = v w, u = tau^2.
                ax = hl[k] * T[k, 0]
                ay = hl[k] * T[k, 1]
                az = hl[k] * T[k, 2]
                bx = hl[l] * T[l, 0]
                by = hl[l] * T[l, 1]
                bz = hl[l] * T[l, 2]
                scale = hl[k] * hl[l]
                for ia in range(gq_j.shape[0]):
                    tau = gq_j[ia]
                    u = tau * tau
                    wr = gw_j[ia] * 2.0 * tau * u * scale
                    for ib in range(gq_j.shape[0]):
                        w = gq_j[ib]
                        ww = wr * gw_j[ib]
                        _direct_add(u * (ax + w * bx), u * (ay + w * by), u * (az + w * bz),
                                    e2, ww, blk)
                        _direct_add(u * (w * ax + bx), u * (w * ay + by), u * (w * az + bz),
                                    e2, ww, blk)
            else:
                if l - k <= near_range:
                    gq = gq_near
                    gw = gw_near
                else:
                    gq = gq_far
                    gw = gw_far
                for ia in range(gq.shape[0]):
                    sa = gq[ia] * hl[k]
                    xa0 = A[k, 0] + sa * T[k, 0]
                    xa1 = A[k, 1] + sa * T[k, 1]
                    xa2 = A[k, 2] + sa * T[k, 2]
                    wa = gw[ia] * hl[k]
                    for ib in range(gq.shape[0]):
                        sb = gq[ib] * hl[l]
                        _direct_add(xa0 - A[l, 0] - sb * T[l, 0], xa1 - A[l, 1] - sb * T[l, 1],
                                    xa2 - A[l, 2] - sb * T[l, 2], e2, wa * gw[ib] * hl[l], blk)
            if wall:
                if l - k <= near_range:
                    gq = gq_img
                    gw = gw_img
                else:
                    gq = gq_imgf
                    gw = gw_imgf
                for ia in range(gq.shape[0]):
                    sa = gq[ia] * hl[k]
                    wa = gw[ia] * hl[k]
                    for ib in range(gq.shape[0]):
                        sb = gq[ib] * hl[l]
                        _image_add(A[k, 0] + sa * T[k, 0], A[k, 1] + sa * T[k, 1],
                                   A[k, 2] + sa * T[k, 2], A[l, 0] + sb * T[l, 0],
                                   A[l, 1] + sb * T[l, 1], A[l, 2] + sb * T[l, 2], e2,
                                   wa * gw[ib] * hl[l], blk)
            for i in range(dim):
                for j in range(dim):
                    out[dim * k + i, dim * l + j] = blk[i, j]
                    out[dim * l + j, dim * k + i] = blk[i, j]


@njit(**KERNEL)
def panel_point_matrix(A, T, hl, e2p, rule, rule_n, rule_q, rule_w, pts, e2s, wall, dim, out):
    """Coupling of the panels with regularised point forces (8 pi mu scaled), ``out (dim P,
    3 S)``: ``out[dim k + i, 3 p + j] = int_k K_ij(x(s), y_p) ds``, the panel-integrated velocity
    on panel ``k`` due to a unit force at point ``p`` (its transpose is the velocity at the
    point due to a unit force density on the panel: the kernel is reciprocal).

    Parameters
    ----------
    A, T, hl, e2p : panel start points [m], unit directions, lengths [m], ``eps_k^2`` [m^2]
        (as :func:`panel_matrix`); a pair uses ``(eps_k^2 + eps_s^2) / 2``.
    rule : (P,) int
        Quadrature rule of each panel (an index into the rows below), chosen from the chain's
        topology only.
    rule_n : (R,) int; rule_q, rule_w : (R, Q) float
        Nodes on [0, 1] and weights of each rule (the first ``rule_n[r]`` entries).
    pts : (S, 3) float
        The points [m]; with ``wall`` all above ``z = 0``.
    e2s : float
        The points' ``eps^2`` [m^2].
    wall : bool; dim : int (2 or 3, as :func:`panel_matrix`)
    out : (dim P, 3 S) float
    """
    npan = A.shape[0]
    m = pts.shape[0]
    blk = np.zeros((3, 3))
    for k in range(npan):
        r = rule[k]
        e2 = 0.5 * (e2p[k] + e2s)
        for p in range(m):
            blk[:, :] = 0.0
            for ia in range(rule_n[r]):
                sa = rule_q[r, ia] * hl[k]
                w = rule_w[r, ia] * hl[k]
                x0 = A[k, 0] + sa * T[k, 0]
                x1 = A[k, 1] + sa * T[k, 1]
                x2 = A[k, 2] + sa * T[k, 2]
                _direct_add(x0 - pts[p, 0], x1 - pts[p, 1], x2 - pts[p, 2], e2, w, blk)
                if wall:
                    _image_add(x0, x1, x2, pts[p, 0], pts[p, 1], pts[p, 2], e2, w, blk)
            for i in range(dim):
                for j in range(3):
                    out[dim * k + i, 3 * p + j] = blk[i, j]


def stokeslet_matrix(points: npt.ArrayLike, epsilon: float, viscosity: float, *,
                     wall: bool = False) -> np.ndarray:
    """Velocity matrix of ``M`` regularised point forces (method of regularised Stokeslets).

    Parameters
    ----------
    points : (M, 3) array
        Force (and velocity) points [m]. With ``wall=True`` the wall is the plane ``z = 0`` and
        every point must have ``z > 0``.
    epsilon : float
        Regularisation length ``eps`` [m], > 0 (``0`` gives the singular Stokeslet and is
        allowed only for distinct points; it is refused here).
    viscosity : float
        ``mu`` [Pa s], > 0.
    wall : bool
        Include the regularised image system of a no-slip wall at ``z = 0``.

    Returns
    -------
    (3M, 3M) array [m / (N s)]
        ``u = out @ f`` with ``f`` the point forces [N] on the fluid stacked point by point
        ``(f_1x, f_1y, f_1z, f_2x, ...)`` and ``u`` the velocities [m/s] at the points.
        Symmetric (the kernel is reciprocal, also with the wall).
    """
    pts = as_float_array("points", points)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 1:
        raise ValueError(f"points must have shape (M, 3) with M >= 1, got shape {pts.shape}")
    require_finite("points", pts)
    eps = float(require_range("epsilon", epsilon, gt=0.0, finite=True))
    mu = float(require_range("viscosity", viscosity, gt=0.0, finite=True))
    if wall and np.any(pts[:, 2] <= 0.0):
        i = int(np.argmax(pts[:, 2] <= 0.0))
        raise ValueError(f"points must lie above the wall (z > 0) with wall=True, got z = "
                         f"{float(pts[i, 2])!r} at index {i}")
    out = np.empty((3 * pts.shape[0], 3 * pts.shape[0]))
    point_matrix(np.ascontiguousarray(pts), eps * eps, bool(wall), out)
    out *= 1.0 / (8.0 * math.pi * mu)
    return out
