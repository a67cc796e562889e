"""Equations of motion of the swimmer: ``q_dot = G(theta, m) u + drift(theta)``.

For the spring-less swimmer the dynamics are driftless and split (paper, eqs. 6-7) into
``p_dot = P(theta) u`` (rows of ``G`` for ``x, y``) and ``theta_dot = H(theta) u`` (rows for the
angles). The hydrodynamic connection ``p_dot = C(theta) theta_dot`` follows from the force balance
alone; for N = 2 it equals ``J = P H^{-1}`` and so cannot depend on the magnetisation.

Every function takes configurations ``theta`` of shape ``(..., N)`` and a :class:`Swimmer` whose
parameters may themselves be batched; the batch shapes broadcast.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_float_array, require_finite
from . import kernels
from .swimmer import Swimmer

__all__ = [
    "mobility",
    "G_matrix",
    "P_matrix",
    "H_matrix",
    "drift",
    "rhs",
    "connection",
    "connection_J",
    "link_points",
    "mobility_dense",
    "kinematic_velocity",
]

_PARALLEL_MIN = 4096


def _angles(theta, swimmer: Swimmer) -> np.ndarray:
    """``theta (..., N)`` validated against the swimmer."""
    if not isinstance(swimmer, Swimmer):
        raise ValueError(f"swimmer must be a Swimmer, got {type(swimmer).__name__}")
    th = as_float_array("theta", theta, ndim_min=1)
    require_finite("theta", th)
    n = swimmer.n_links
    if th.shape[-1] != n:
        raise ValueError(
            f"theta must have N = {n} angles along its last axis, got shape {th.shape}"
        )
    return th


def _prepare(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    th = _angles(theta, swimmer)
    n = swimmer.n_links
    par = swimmer.packed()
    try:
        batch = np.broadcast_shapes(th.shape[:-1], par.shape[:-2])
    except ValueError as exc:
        raise ValueError(
            f"theta batch shape {th.shape[:-1]} does not broadcast with the swimmer's "
            f"{par.shape[:-2]}"
        ) from exc
    th = np.array(np.broadcast_to(th, (*batch, n)).reshape(-1, n), order="C", copy=True)
    par = np.broadcast_to(par, (*batch, kernels.NPAR, n)).reshape(-1, kernels.NPAR, n)
    par = np.array(par, order="C", copy=True)
    return th, par, batch


def mobility(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """``G`` and drift in one tip-to-base sweep per configuration.

    Parameters
    ----------
    theta : (..., N) array [rad]
    swimmer : Swimmer (parameters may be batched; shapes broadcast)

    Returns
    -------
    G : (..., N+2, 2) array
        Columns per tesla of ``Bx`` and ``By``: rows ``x, y`` in [m/(s T)], angle rows in
        [rad/(s T)].
    drift : (..., N+2) array
        Velocity due to the joint springs alone [m/s, rad/s] (zero for passive joints).

    Notes
    -----
    A swimmer that goes the model's way (:attr:`magswim.model.Swimmer.is_local` False: a
    ``SlenderBody`` model or a cargo) gets ``G = R^{-1} [0; D]`` and the drift ``R^{-1} [0;
    s]`` from its resistance :meth:`magswim.model.Swimmer.resistance` (a dense solve per
    configuration; ``D`` the couples per tesla, ``s`` the springs' torques).
    """
    if isinstance(swimmer, Swimmer) and not swimmer.is_local:
        return _mobility_model(theta, swimmer)
    th, par, batch = _prepare(theta, swimmer)
    n = swimmer.n_links
    out = np.empty((th.shape[0], n + 2, 3))
    if th.shape[0] >= _PARALLEL_MIN:
        kernels.mobility_many_parallel(th, par, out)
    else:
        kernels.mobility_many(th, par, out)
    out = out.reshape(*batch, n + 2, 3)
    return out[..., :2], out[..., 2]


def _mobility_model(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mobility` from the swimmer's own resistance (model and cargo)."""
    th = _angles(theta, swimmer)
    n = swimmer.n_links
    R = swimmer.resistance(th)
    mt, mn = swimmer.field_moments
    c, s = np.cos(th), np.sin(th)
    Q = np.zeros((*th.shape[:-1], n + 2, 3))
    Q[..., 2:, 0] = -mt * s - mn * c  # torque per tesla of Bx
    Q[..., 2:, 1] = mt * c - mn * s  # ... and of By
    Q[..., 2:, 2] = swimmer.torques(th, np.zeros(2))  # the springs
    out = np.linalg.solve(R, Q)
    return out[..., :2], out[..., 2]


def G_matrix(theta, swimmer: Swimmer) -> np.ndarray:
    """Control matrix ``G(theta, m)``, shape ``(..., N+2, 2)`` (see :func:`mobility`)."""
    return mobility(theta, swimmer)[0]


def P_matrix(theta, swimmer: Swimmer) -> np.ndarray:
    """Position rows of ``G``: ``p_dot = P u``, shape ``(..., 2, 2)`` [m/(s T)]."""
    return G_matrix(theta, swimmer)[..., :2, :]


def H_matrix(theta, swimmer: Swimmer) -> np.ndarray:
    """Orientation rows of ``G``: ``theta_dot = H u``, shape ``(..., N, 2)`` [rad/(s T)]."""
    return G_matrix(theta, swimmer)[..., 2:, :]


def drift(theta, swimmer: Swimmer) -> np.ndarray:
    """Spring-driven velocity, shape ``(..., N+2)``."""
    return mobility(theta, swimmer)[1]


def rhs(theta, u, swimmer: Swimmer) -> np.ndarray:
    """``q_dot = G u + drift`` for fields ``u`` of shape ``(..., 2)`` [T]; returns ``(..., N+2)``.
    """
    uu = as_float_array("u", u, ndim_min=1)
    require_finite("u", uu)
    if uu.shape[-1] != 2:
        raise ValueError(f"u must have 2 components (Bx, By) along its last axis, got {uu.shape}")
    G, d = mobility(theta, swimmer)
    return np.einsum("...ij,...j->...i", G, uu) + d


def connection(theta, swimmer: Swimmer) -> np.ndarray:
    """Hydrodynamic connection ``C(theta)``: ``p_dot = C theta_dot`` from the force balance alone.

    Computed directly from the RFT force integrals (independent of the sweep used for ``G``):
    with ``v_j = p_dot + sum_{i<j} L_i n_i theta_dot_i`` the velocity of joint ``p_j``, the total
    force ``-sum_j [R_FF,j v_j + xi_n,j L_j^2/2 n_j theta_dot_j] = 0`` gives
    ``C = -(sum_j R_FF,j)^{-1} [xi_n,i L_i^2/2 n_i + (sum_{j>i} R_FF,j) L_i n_i]``.

    Returns
    -------
    C : (..., 2, N) array [m/rad]
    """
    th, par, batch = _prepare(theta, swimmer)
    L = par[:, kernels.ROW_L]
    xt = par[:, kernels.ROW_XIT] * L
    xn = par[:, kernels.ROW_XIN] * L
    c, s = np.cos(th), np.sin(th)
    t = np.stack([c, s], -1)  # (B, N, 2)
    nn = np.stack([-s, c], -1)
    R = xt[..., None, None] * t[..., :, None] * t[..., None, :] + xn[..., None, None] * (
        nn[..., :, None] * nn[..., None, :]
    )  # (B, N, 2, 2)
    total = R.sum(axis=1)
    suffix = np.cumsum(R[:, ::-1], axis=1)[:, ::-1]  # sum_{j>=i}
    after = suffix - R  # sum_{j>i}
    col = (xn * L * 0.5)[..., None] * nn + L[..., None] * np.einsum("bnij,bnj->bni", after, nn)
    C = -np.linalg.solve(total[:, None], col[..., None])[..., 0]  # (B, N, 2)
    return np.swapaxes(C, -1, -2).reshape(*batch, 2, swimmer.n_links)


def connection_J(theta, swimmer: Swimmer) -> np.ndarray:
    """``J = P H^{-1}`` for a two-link swimmer (paper, eq. 8c), shape ``(..., 2, 2)`` [m/rad].

    Raises
    ------
    ValueError
        For N != 2 (``H`` is N x 2 and not invertible; use :func:`connection`).
    """
    if swimmer.n_links != 2:
        raise ValueError(
            f"connection_J needs N = 2 links (H is N x 2 = {swimmer.n_links} x 2 and cannot be "
            "inverted); use connection() for the force-balance connection"
        )
    G = G_matrix(theta, swimmer)
    return G[..., :2, :] @ np.linalg.inv(G[..., 2:, :])


def link_points(q, lengths) -> np.ndarray:
    """End points of the links: ``p_1 .. p_{N+1}``.

    Parameters
    ----------
    q : (..., N+2) array
        States ``(x, y, theta_1..theta_N)`` [m, rad].
    lengths : (..., N) array [m]

    Returns
    -------
    (..., N+1, 2) array [m]
        ``p_1`` is the free end of link 1, ``p_{N+1}`` the free end of link N.
    """
    q = np.asarray(q, dtype=float)
    L = np.asarray(lengths, dtype=float)
    th = q[..., 2:]
    seg = L[..., None] * np.stack([np.cos(th), np.sin(th)], -1)
    pts = np.concatenate([np.zeros_like(seg[..., :1, :]), np.cumsum(seg, axis=-2)], axis=-2)
    return pts + q[..., None, :2]


def mobility_dense(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """Reference solution of the same balance by a dense ``(N+2) x (N+2)`` solve.

    An independent implementation (explicit RFT quadrature of every link, explicit torque
    transports between points) for tests and for checking the O(N) sweep; O(N^2) to assemble and
    O(N^3) to solve. Same returns as :func:`mobility`.
    """
    th, par, batch = _prepare(theta, swimmer)
    nb, n = th.shape
    m = n + 2
    L = par[:, kernels.ROW_L]
    xit, xin = par[:, kernels.ROW_XIT], par[:, kernels.ROW_XIN]
    mut, mun = par[:, kernels.ROW_MUT], par[:, kernels.ROW_MUN]
    c, s = np.cos(th), np.sin(th)
    t = np.stack([c, s], -1)
    nn = np.stack([-s, c], -1)
    # joint positions relative to p_0 (B, N+1, 2)
    pts = np.concatenate([np.zeros((nb, 1, 2)), np.cumsum(L[..., None] * t, axis=1)], axis=1)
    # Gauss-Legendre quadrature of the RFT force density along each link (exact for the linear
    # velocity field; 4 points are more than enough)
    gx, gw = np.polynomial.legendre.leggauss(4)
    A = np.zeros((nb, m, m))
    # velocity of a point at arclength sigma on link j: V = E @ z with z = (vx, vy, w_0..)
    for j in range(n):
        for xq, wq in zip(gx, gw, strict=True):
            sig = 0.5 * (xq + 1.0) * L[:, j]
            wgt = 0.5 * wq * L[:, j]
            pos = pts[:, j] + sig[:, None] * t[:, j]
            E = np.zeros((nb, 2, m))
            E[:, 0, 0] = 1.0
            E[:, 1, 1] = 1.0
            for i in range(j):
                E[:, :, 2 + i] = L[:, i, None] * nn[:, i]
            E[:, :, 2 + j] = sig[:, None] * nn[:, j]
            tt = t[:, j]
            ntt = nn[:, j]
            Rloc = xit[:, j, None, None] * tt[:, :, None] * tt[:, None, :] + xin[
                :, j, None, None
            ] * (ntt[:, :, None] * ntt[:, None, :])
            f = -wgt[:, None, None] * (Rloc @ E)  # force on this element per unit z (B, 2, m)
            A[:, 0:2] += f
            # torque about p_0 and about each joint p_k with k <= j
            for k in range(j + 1):
                r = pos - pts[:, k]
                tq = r[:, 0, None] * f[:, 1] - r[:, 1, None] * f[:, 0]
                A[:, 2 + k] += tq
    # right-hand sides: external magnetic torque and springs
    rhs_ = np.zeros((nb, m, 3))
    tx = -mut * s - mun * c
    ty = mut * c - mun * s
    for k in range(n):
        rhs_[:, 2 + k, 0] = -tx[:, k:].sum(axis=1)
        rhs_[:, 2 + k, 1] = -ty[:, k:].sum(axis=1)
        if k >= 1:
            rhs_[:, 2 + k, 2] = par[:, kernels.ROW_K, k - 1] * (
                th[:, k] - th[:, k - 1] - par[:, kernels.ROW_REST, k - 1]
            )
    sol = np.linalg.solve(A, rhs_)
    sol = sol.reshape(*batch, m, 3)
    return sol[..., :2], sol[..., 2]


def kinematic_velocity(theta, alpha_dot, swimmer: Swimmer) -> np.ndarray:
    """Internally actuated (kinematic) mode: body motion for prescribed joint-angle rates.

    The joint angles ``alpha_k = theta_{k+1} - theta_k`` are driven at rates ``alpha_dot``; the
    rigid motion follows from the total force and torque balance alone (no magnetic torque, no
    springs). This is the reconstruction equation ``xi = -A(alpha) alpha_dot`` of geometric
    mechanics.

    Parameters
    ----------
    theta : (..., N) array [rad]
    alpha_dot : (..., N-1) array [rad/s]
    swimmer : Swimmer (only lengths and drag are used)

    Returns
    -------
    q_dot : (..., N+2) array
        ``(x_dot, y_dot, theta_dot_1..theta_dot_N)`` in the world frame.
    """
    th, par, batch = _prepare(theta, swimmer)
    nb, n = th.shape
    ad = as_float_array("alpha_dot", alpha_dot, ndim_min=1)
    require_finite("alpha_dot", ad)
    if ad.shape[-1] != n - 1:
        raise ValueError(f"alpha_dot must have N-1 = {n - 1} entries, got shape {ad.shape}")
    ad = np.broadcast_to(ad, (*batch, n - 1)).reshape(nb, n - 1)
    # theta_dot_j = w0 + sum_{i<j} alpha_dot_i. Total force and torque (about p_0) are affine in
    # z = (vx, vy, w0): assemble the 3x3 system link by link and solve it.
    L = par[:, kernels.ROW_L]
    xt = par[:, kernels.ROW_XIT] * L
    xn = par[:, kernels.ROW_XIN] * L
    c, s = np.cos(th), np.sin(th)
    t = np.stack([c, s], -1)
    nn = np.stack([-s, c], -1)
    pts = np.concatenate([np.zeros((nb, 1, 2)), np.cumsum(L[..., None] * t, axis=1)], axis=1)
    # rates as affine functions of z: w_j = w0 + a_j, v_j = v0 + w0 * sum_{i<j} L_i n_i + b_j
    wa = np.concatenate([np.zeros((nb, 1)), np.cumsum(ad, axis=1)], axis=1)  # (B, N)
    Mz = np.zeros((nb, 3, 3))
    rz = np.zeros((nb, 3))
    for j in range(n):
        Ln = np.zeros((nb, 2))
        bj = np.zeros((nb, 2))
        for i in range(j):
            Ln += L[:, i, None] * nn[:, i]
            bj += L[:, i, None] * nn[:, i] * wa[:, i, None]
        tt, ntt = t[:, j], nn[:, j]
        Rff = xt[:, j, None, None] * tt[:, :, None] * tt[:, None, :] + xn[:, j, None, None] * (
            ntt[:, :, None] * ntt[:, None, :]
        )
        rfw = (xn[:, j] * L[:, j] * 0.5)[:, None] * ntt
        rww = xn[:, j] * L[:, j] ** 2 / 3.0
        # force coefficients on (vx, vy, w0) and constant part
        Fz = np.zeros((nb, 2, 3))
        Fz[:, :, 0:2] = -Rff
        Fz[:, :, 2] = -(Rff @ Ln[..., None])[..., 0] - rfw
        F0 = -(Rff @ bj[..., None])[..., 0] - rfw * wa[:, j, None]
        Tz = np.zeros((nb, 3))
        Tz[:, 0:2] = -rfw
        Tz[:, 2] = -(rfw * Ln).sum(-1) - rww
        T0 = -(rfw * bj).sum(-1) - rww * wa[:, j]
        r = pts[:, j]
        Mz[:, 0:2] += Fz
        rz[:, 0:2] += F0
        Mz[:, 2] += Tz + r[:, 0, None] * Fz[:, 1] - r[:, 1, None] * Fz[:, 0]
        rz[:, 2] += T0 + r[:, 0] * F0[:, 1] - r[:, 1] * F0[:, 0]
    z = np.linalg.solve(Mz, -rz[..., None])[..., 0]
    qd = np.empty((nb, n + 2))
    qd[:, 0:2] = z[:, 0:2]
    qd[:, 2:] = z[:, 2, None] + wa
    return qd.reshape(*batch, n + 2)
