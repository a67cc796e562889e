"""Tabulated resistance of a two-link chain: Chebyshev interpolation in the joint angle.

In the frame of link 1 the resistance of a two-link chain depends on the joint angle
``phi = theta_2 - theta_1`` alone (:func:`magswim.hydro.chain.body_frame_resistance`; with a wall
also on the gap, fixed by the model). We interpolate the scaled matrix ``D R_body D``,
``D = diag(L_1, L_1, 1, 1)`` (all entries then in [N m s]), entry by entry in Chebyshev
polynomials of ``x = phi / phi_max`` on ``[-phi_max, phi_max]``, sampled at the Chebyshev-Lobatto
points ``x_j = cos(pi j / n)``. The degree ``n`` doubles (the Lobatto sets are nested, so every
direct evaluation is reused) until the interpolant of degree ``n`` agrees with direct evaluations
at the ``n`` midpoints ``cos(pi (j + 1/2) / n)`` (the next level's new nodes) and at 24 random
angles, all *off* the nodes of degree ``n``, to ``tol`` relative to ``max |D R D|``; that measured
maximum is reported as :attr:`TwoLinkTable.max_error`. ``R(phi)`` is analytic (the quadrature
rules depend on the chain's topology only), so the error falls geometrically in ``n``.

Why not the whole circle: at ``phi -> +-pi`` the second link folds back onto the first, the
links overlap, the slender-body resistance grows without bound and its Galerkin matrix becomes
singular, so the default range stops at ``0.9 pi`` (the far ends then 0.31 link lengths apart).
For RFT, which has no such limit, any ``phi_max <= pi`` works.

Evaluation (:meth:`TwoLinkTable.velocity`) is one compiled loop over the batch: Clenshaw's
recurrence for the 10 distinct entries, the 4x4 Cholesky solve in the body frame, and the
rotation of the translational velocity to the world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit
from scipy.fft import dct

from .._jit import INLINE, KERNEL
from .._validate import as_float_array, require_finite, require_int, require_range
from .cargo import Cargo, resolve_cargo
from .chain import (
    _check_lengths,
    _check_model,
    body_frame_resistance,
    rotation_transform,
    to_world,
)
from .models import RFT, SlenderBody

__all__ = ["TwoLinkTable", "tabulate_two_link"]

_IU = np.triu_indices(4)  # the 10 distinct entries of a symmetric 4x4 matrix


@njit(**KERNEL)
def _clenshaw_many(coef, x, out):
    """``out[b, e] = sum_k coef[k, e] T_k(x[b])`` for ``coef (n+1, E)``, ``x (B,)``."""
    nk, ne = coef.shape
    for b in range(x.shape[0]):
        xx = x[b]
        for e in range(ne):
            b1 = 0.0
            b2 = 0.0
            for k in range(nk - 1, 0, -1):
                tmp = 2.0 * xx * b1 - b2 + coef[k, e]
                b2 = b1
                b1 = tmp
            out[b, e] = xx * b1 - b2 + coef[0, e]


@njit(**INLINE)
def table_velocity(coef, x, c1, s1, L1, tq1, tq2, acc, a, out):
    """``q_dot = R^{-1} (0, 0, tq1, tq2)`` of a two-link chain from its table, for one state;
    compiled code only (inlined into its caller: :meth:`TwoLinkTable.velocity_into` and the
    compiled integrator of :mod:`magswim.simulate.nonlocal_path`).

    Parameters
    ----------
    coef : (n+1, 10) :attr:`TwoLinkTable.coefficients`
    x : float, ``phi / phi_max`` in ``[-1, 1]`` (``phi = theta_2 - theta_1``)
    c1, s1 : float, ``cos`` and ``sin`` of ``theta_1``
    L1 : float, the length of link 1 [m] (the table's scaling ``D = diag(L1, L1, 1, 1)``)
    tq1, tq2 : float, the generalised forces on the angles [N m]
    acc : (3, 10) scratch; a : (4, 4) scratch
    out : (4,) receives ``(x_dot [m/s], y_dot [m/s], theta_dot_1, theta_dot_2 [rad/s])``

    Clenshaw's recurrence for the 10 entries side by side (``acc[0] = b_{k+1}``, ``acc[1] =
    b_{k+2}``), the symmetric matrix ``D R_body D`` from its upper triangle (the row-major order
    of ``numpy.triu_indices(4)``), its Cholesky factor ``G`` in the lower triangle of ``a``,
    the forward and backward solves for ``w`` (in ``acc[2, :4]``), and ``z = D w`` with the
    translation rotated by ``theta_1`` to the world frame.
    """
    x2 = x + x
    for e in range(10):
        acc[0, e] = 0.0
        acc[1, e] = 0.0
    for k in range(coef.shape[0] - 1, 0, -1):
        for e in range(10):
            nxt = x2 * acc[0, e] - acc[1, e] + coef[k, e]
            acc[1, e] = acc[0, e]
            acc[0, e] = nxt
    e = 0
    for i in range(4):
        for j in range(i, 4):
            v = x * acc[0, e] - acc[1, e] + coef[0, e]
            a[i, j] = v
            a[j, i] = v
            e += 1
    for j in range(4):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, 4):
            v = a[i, j]
            for k in range(j):
                v -= a[i, k] * a[j, k]
            a[i, j] = v / d
    w = acc[2]
    for i in range(4):
        v = tq1 if i == 2 else (tq2 if i == 3 else 0.0)
        for k in range(i):
            v -= a[i, k] * w[k]
        w[i] = v / a[i, i]
    for i in range(3, -1, -1):
        v = w[i]
        for k in range(i + 1, 4):
            v -= a[k, i] * w[k]
        w[i] = v / a[i, i]
    vx = L1 * w[0]
    vy = L1 * w[1]
    out[0] = c1 * vx - s1 * vy
    out[1] = s1 * vx + c1 * vy
    out[2] = w[2]
    out[3] = w[3]


@njit(**KERNEL)
def _velocity_many(coef, inv_phi_max, L1, theta, tau, out):
    """Batched ``q_dot = R^{-1} (0, 0, tau)`` from the table (:func:`table_velocity`)."""
    acc = np.empty((3, 10))
    a = np.empty((4, 4))
    for b in range(theta.shape[0]):
        th1 = theta[b, 0]
        table_velocity(coef, (theta[b, 1] - th1) * inv_phi_max, math.cos(th1), math.sin(th1),
                       L1, tau[b, 0], tau[b, 1], acc, a, out[b])


def _cheb_coefficients(values: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients from values at the Lobatto points ``cos(pi j / n)``, j = 0..n
    (``values (n+1, E)``), by the type-I DCT."""
    n = values.shape[0] - 1
    c = dct(values, type=1, axis=0) / n
    c[0] *= 0.5
    c[-1] *= 0.5
    return c


@dataclass(frozen=True, eq=False)
class TwoLinkTable:
    """Chebyshev table of a two-link chain's body-frame resistance (module docstring).

    Attributes
    ----------
    lengths : (2,) array
        Link lengths [m].
    model : RFT or SlenderBody
        The hydrodynamic model tabulated.
    cargo : Cargo or None
        The sphere tabulated with the chain (with the model's wall), if any.
    phi_max : float
        Half-width of the tabulated joint-angle range [rad]: ``|theta_2 - theta_1| <= phi_max``.
    degree : int
        Chebyshev degree ``n`` (``n + 1`` direct evaluations).
    coefficients : (n+1, 10) array
        Coefficients of the 10 distinct entries of ``D R_body D`` [N m s].
    max_error : float
        Measured maximum error of the table, relative to ``max |D R D|``, at ``n + 24`` angles
        off the nodes.
    tol : float
        The requested tolerance.
    n_evaluations : int
        Direct resistance evaluations spent building the table.
    """

    lengths: np.ndarray
    model: RFT | SlenderBody
    cargo: Cargo | None
    phi_max: float
    degree: int
    coefficients: np.ndarray
    max_error: float
    tol: float
    n_evaluations: int

    def _phi(self, phi: npt.ArrayLike) -> np.ndarray:
        ph = as_float_array("phi", phi)
        require_finite("phi", ph)
        if np.any(np.abs(ph) > self.phi_max * (1.0 + 1e-12)):
            bad = ph.reshape(-1)[int(np.argmax(np.abs(ph.reshape(-1)) > self.phi_max))]
            raise ValueError(f"phi (theta_2 - theta_1) must lie in [-phi_max, phi_max] = "
                             f"[{-self.phi_max:.6g}, {self.phi_max:.6g}] rad (the tabulated "
                             f"range), got {float(bad)!r}")
        return ph

    def joint_angle(self, theta: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``(phi, inside)`` for absolute angles ``theta (..., 2)`` [rad]: the joint angle
        ``theta_2 - theta_1`` modulo ``2 pi`` in ``[-pi, pi)`` and whether it lies in the
        tabulated range ``|phi| <= phi_max`` (up to rounding), each of shape ``(...)``."""
        th = np.asarray(theta, dtype=float)
        d = th[..., 1] - th[..., 0]
        phi = d - 2.0 * math.pi * np.floor(d / (2.0 * math.pi) + 0.5)
        return phi, np.abs(phi) <= self.phi_max * (1.0 + 1e-12)

    def resistance_body(self, phi: npt.ArrayLike) -> np.ndarray:
        """``R_body`` at joint angles ``phi (...)`` [rad]; returns ``(..., 4, 4)`` (SI, as
        :func:`magswim.hydro.chain_resistance`)."""
        ph = self._phi(phi)
        x = np.ascontiguousarray(ph.reshape(-1) / self.phi_max)
        vals = np.empty((x.size, 10))
        _clenshaw_many(self.coefficients, x, vals)
        R = np.empty((x.size, 4, 4))
        R[:, _IU[0], _IU[1]] = vals
        R[:, _IU[1], _IU[0]] = vals
        L1 = float(self.lengths[0])
        d = np.array([1.0 / L1, 1.0 / L1, 1.0, 1.0])
        R *= d[None, :, None] * d[None, None, :]
        return R.reshape(*ph.shape, 4, 4)

    def resistance(self, theta: npt.ArrayLike) -> np.ndarray:
        """World-frame ``R`` at absolute angles ``theta (..., 2)`` [rad] (the joint angle taken
        modulo ``2 pi``, :meth:`joint_angle`); ``(..., 4, 4)``."""
        th = as_float_array("theta", theta, ndim_min=1)
        if th.shape[-1] != 2:
            raise ValueError(f"theta must have 2 angles along its last axis, got {th.shape}")
        return to_world(self.resistance_body(self.joint_angle(th)[0]), th[..., 0])

    def resistance_derivatives(self, theta: npt.ArrayLike
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World-frame ``R`` and its exact derivatives ``dR/dtheta_1``, ``dR/dtheta_2`` at
        absolute angles ``theta (..., 2)`` [rad] (the joint angle modulo ``2 pi``), each
        ``(..., 4, 4)`` (SI; per radian).

        ``R(theta) = T(theta_1) R_body(phi) T(theta_1)^T`` with ``phi = theta_2 - theta_1``:
        ``dR/dtheta_2 = T R_body' T^T`` and ``dR/dtheta_1 = T' R_body T^T + T R_body T'^T -
        T R_body' T^T``, with ``R_body'`` from the Chebyshev series differentiated term by term
        (exact for the interpolant; its error against the model's derivative is that of the
        table's, amplified by about the degree).
        """
        th = as_float_array("theta", theta, ndim_min=1)
        if th.shape[-1] != 2:
            raise ValueError(f"theta must have 2 angles along its last axis, got {th.shape}")
        ph = self._phi(self.joint_angle(th)[0])
        x = ph.reshape(-1) / self.phi_max
        d = np.array([1.0 / float(self.lengths[0])] * 2 + [1.0, 1.0])

        def unpack(vals):  # (10, M) upper triangles -> (M, 4, 4), unscaled by D
            R = np.empty((vals.shape[1], 4, 4))
            R[:, _IU[0], _IU[1]] = vals.T
            R[:, _IU[1], _IU[0]] = vals.T
            return R * d[None, :, None] * d[None, None, :]

        cheb = np.polynomial.chebyshev
        Rb = unpack(cheb.chebval(x, self.coefficients))
        dRb = unpack(cheb.chebval(x, cheb.chebder(self.coefficients, axis=0))) / self.phi_max
        c1 = th[..., 0].reshape(-1)
        T = rotation_transform(c1, 2)
        dT = np.zeros_like(T)
        dT[:, 0, 0] = -np.sin(c1)
        dT[:, 0, 1] = -np.cos(c1)
        dT[:, 1, 0] = np.cos(c1)
        dT[:, 1, 1] = -np.sin(c1)
        Tt, dTt = np.swapaxes(T, -1, -2), np.swapaxes(dT, -1, -2)
        R = T @ Rb @ Tt
        dR2 = T @ dRb @ Tt
        dR1 = dT @ Rb @ Tt + T @ Rb @ dTt - dR2
        shape = (*th.shape[:-1], 4, 4)
        return R.reshape(shape), dR1.reshape(shape), dR2.reshape(shape)

    def velocity(self, theta: npt.ArrayLike, torques: npt.ArrayLike) -> np.ndarray:
        """``q_dot = R^{-1} (0, 0, tau_1, tau_2)`` from the table.

        Parameters
        ----------
        theta : (..., 2) array
            Absolute link angles [rad]; ``|theta_2 - theta_1| <= phi_max``.
        torques : (..., 2) array
            Generalised forces on the angles [N m] (couples plus any spring terms).

        Returns
        -------
        (..., 4) array
            ``(x_dot, y_dot, theta_dot_1, theta_dot_2)`` [m/s, rad/s].
        """
        th = as_float_array("theta", theta, ndim_min=1)
        tq = as_float_array("torques", torques, ndim_min=1)
        if th.shape[-1] != 2 or tq.shape[-1] != 2:
            raise ValueError(f"theta and torques must have 2 entries along their last axis, "
                             f"got shapes {th.shape} and {tq.shape}")
        require_finite("torques", tq)
        self._phi(th[..., 1] - th[..., 0])
        shape = np.broadcast_shapes(th.shape[:-1], tq.shape[:-1])
        th2 = np.ascontiguousarray(np.broadcast_to(th, (*shape, 2)).reshape(-1, 2))
        tq2 = np.ascontiguousarray(np.broadcast_to(tq, (*shape, 2)).reshape(-1, 2))
        out = np.empty((th2.shape[0], 4))
        self.velocity_into(th2, tq2, out)
        return out.reshape(*shape, 4)

    def velocity_into(self, theta: np.ndarray, torques: np.ndarray, out: np.ndarray) -> None:
        """Unchecked fast path of :meth:`velocity`: ``theta``, ``torques`` ``(B, 2)`` and
        ``out`` ``(B, 4)`` C-contiguous float arrays; angles must be in range."""
        _velocity_many(self.coefficients, 1.0 / self.phi_max, float(self.lengths[0]), theta,
                       torques, out)


def tabulate_two_link(lengths: npt.ArrayLike, model: RFT | SlenderBody,
                      cargo: Cargo | None = None, *, phi_max: float = 0.9 * math.pi,
                      tol: float = 1e-8, max_degree: int = 512, seed: int = 0) -> TwoLinkTable:
    """Tabulate a two-link chain's body-frame resistance (module docstring).

    Parameters
    ----------
    lengths : (2,) array
        Link lengths [m].
    model : RFT or SlenderBody
    cargo : Cargo, optional
        A sphere at one end, tabulated with the chain (:func:`magswim.hydro.chain_resistance`).
    phi_max : float
        Half-width of the joint-angle range [rad], in ``(0, pi]``.
    tol : float
        Target maximum error relative to ``max |D R D|``, in ``[1e-14, 1e-2]``.
    max_degree : int
        Largest Chebyshev degree tried (a power of two times 8 is reached by doubling), 8..4096.
    seed : int
        Seed of the 24 random check angles.

    Returns
    -------
    TwoLinkTable

    Raises
    ------
    ValueError
        If the tolerance is not met at ``max_degree`` (the message gives the error reached).
    """
    _check_model(model)
    L = _check_lengths(lengths)
    if L.size != 2:
        raise ValueError(f"lengths must have 2 entries (a two-link chain), got {L.size}")
    pm = float(require_range("phi_max", phi_max, gt=0.0, le=math.pi, finite=True))
    tl = float(require_range("tol", tol, ge=1e-14, le=1e-2))
    nmax = require_int("max_degree", max_degree, ge=8, le=4096)
    if cargo is not None:
        cargo = resolve_cargo(model, cargo)
    L1 = float(L[0])
    d = np.array([L1, L1, 1.0, 1.0])

    def direct(x: np.ndarray) -> np.ndarray:
        R = body_frame_resistance((pm * x)[:, None], L, model, cargo)
        return (R * d[None, :, None] * d[None, None, :])[:, _IU[0], _IU[1]]

    rng = np.random.default_rng(seed)
    x_rand = rng.uniform(-1.0, 1.0, 24)
    v_rand = direct(x_rand)
    n = 8
    vals = direct(np.cos(np.pi * np.arange(n + 1) / n))
    n_eval = vals.shape[0] + x_rand.size
    while True:
        coef = _cheb_coefficients(vals)
        x_mid = np.cos(np.pi * (np.arange(n) + 0.5) / n)
        v_mid = direct(x_mid)
        n_eval += x_mid.size
        scale = max(np.abs(vals).max(), np.abs(v_mid).max(), np.abs(v_rand).max())
        x_chk = np.concatenate([x_mid, x_rand])
        v_chk = np.concatenate([v_mid, v_rand])
        approx = np.empty_like(v_chk)
        _clenshaw_many(np.ascontiguousarray(coef), np.ascontiguousarray(x_chk), approx)
        err = float(np.abs(approx - v_chk).max() / scale)
        if err <= tl:
            break
        if 2 * n > nmax:
            raise ValueError(f"tol = {tl:g} not reached with max_degree = {nmax} (error "
                             f"{err:.3g} at degree {n}); raise max_degree or lower phi_max")
        # the midpoints are the new Lobatto nodes of degree 2n: interleave
        new = np.empty((2 * n + 1, vals.shape[1]))
        new[0::2] = vals
        new[1::2] = v_mid
        vals = new
        n *= 2
    return TwoLinkTable(lengths=L.copy(), model=model, cargo=cargo, phi_max=pm, degree=n,
                        coefficients=np.ascontiguousarray(coef), max_error=err, tol=tl,
                        n_evaluations=n_eval)
