"""The connection ``J(theta)`` of the two-link swimmer and its exact curl (paper, eqs. 8-10).

For a spring-less swimmer the force balance alone gives ``p_dot = C(theta) theta_dot`` (see
:func:`magswim.model.kinematics.connection`); for N = 2 and invertible ``H`` this is the paper's
``J = P H^{-1}`` (eq. 8c), so ``J`` does not depend on the magnetisation. With RFT resistances
per link (``c_t = xi_t L``, ``c_n = xi_n L`` [Pa s m]) ::

    R_j = c_n,j I + (c_t,j - c_n,j) t_j t_j^T               (2 x 2, depends on theta_j only)
    dR_j/dtheta_j = (c_t,j - c_n,j) (n_j t_j^T + t_j n_j^T)
    A = sum_j R_j,    b_i = (c_n,i L_i / 2) n_i + L_i (sum_{j>i} R_j) n_i,    C_i = -A^{-1} b_i

and, from ``d(A^{-1}) = -A^{-1} dA A^{-1}``, the exact derivatives ::

    dC_i/dtheta_k = -A^{-1} (dR_k C_i + db_i/dtheta_k)
    db_i/dtheta_k = delta_ik (-(c_n,i L_i / 2) t_i - L_i S_i t_i) + [k > i] L_i dR_k n_i

with ``S_i = sum_{j>i} R_j``. For N = 2 the curl (the paper's height function, eq. 10) is ::

    curl J = dJ_{.,2}/dtheta_1 - dJ_{.,1}/dtheta_2 = -A^{-1} [dR_1 J_2 - dR_2 (J_1 + L_1 n_1)]

Everything here is closed form and vectorised over arbitrary grids and parameter batches; no
finite differences are used (they appear only in the tests and the benchmark baseline).

Units: ``J`` [m/rad] (the swimmer's length unit per radian), ``curl J`` [m/rad^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import as_float_array, require_finite, require_int
from ..model.swimmer import Swimmer

__all__ = [
    "J",
    "curl_J",
    "J_and_curl",
    "connection_derivative",
    "CurlGrid",
    "curl_grid",
]


def _link_params(theta, swimmer: Swimmer, n_required: int | None = None):
    """Validate ``theta`` and return it with the per-link parameters broadcast to one batch.

    Returns
    -------
    th : (*batch, N) array [rad]
    L, ct, cn : (*batch, N) arrays: lengths [m], integrated drags ``xi L`` [Pa s m]
    batch : tuple
    """
    if not isinstance(swimmer, Swimmer):
        raise ValueError(f"swimmer must be a Swimmer, got {type(swimmer).__name__}")
    if not swimmer.is_local:
        raise ValueError(f"the closed-form connection supports resistive force theory only; "
                         f"this swimmer has hydrodynamics={swimmer.hydrodynamics!r} (its "
                         f"resistance: magswim.hydro.chain_resistance)")
    n = swimmer.n_links
    if n_required is not None and n != n_required:
        raise ValueError(
            f"this function needs a swimmer with N = {n_required} links, got N = {n} "
            "(use connection_derivative() for the general N-link connection)"
        )
    th = as_float_array("theta", theta, ndim_min=1)
    require_finite("theta", th)
    if th.shape[-1] != n:
        raise ValueError(
            f"theta must have N = {n} angles along its last axis, got shape {th.shape}"
        )
    L = np.asarray(swimmer.lengths, dtype=float)
    xt = np.asarray(swimmer.xi_t, dtype=float)
    xn = np.asarray(swimmer.xi_n, dtype=float)
    try:
        batch = np.broadcast_shapes(th.shape[:-1], L.shape[:-1], xt.shape[:-1], xn.shape[:-1])
    except ValueError as exc:
        raise ValueError(
            f"theta batch shape {th.shape[:-1]} does not broadcast with the swimmer's "
            f"{swimmer.batch_shape}"
        ) from exc
    return th, L, xt * L, xn * L, tuple(batch)


def _j2_core(th1, th2, L1, L2, ct1, ct2, cn1, cn2, *, want_curl: bool):
    """Closed-form J (and curl J) for N = 2 on broadcastable arrays (no validation)."""
    c1, s1 = np.cos(th1), np.sin(th1)
    c2, s2 = np.cos(th2), np.sin(th2)
    d1 = ct1 - cn1
    d2 = ct2 - cn2
    # A = R_1 + R_2 with R_j = cn_j I + d_j t_j t_j^T; explicit symmetric 2x2 inverse
    cn = cn1 + cn2
    a00 = cn + d1 * c1 * c1 + d2 * c2 * c2
    a01 = d1 * c1 * s1 + d2 * c2 * s2
    a11 = cn + d1 * s1 * s1 + d2 * s2 * s2
    det = a00 * a11 - a01 * a01
    i00 = a11 / det
    i01 = -a01 / det
    i11 = a00 / det
    # b_2 = (cn2 L2 / 2) n_2 ;  b_1 = (cn1 L1 / 2) n_1 + L1 R_2 n_1,
    # R_2 n_1 = cn2 n_1 + d2 t_2 (t_2 . n_1)
    h2 = 0.5 * cn2 * L2
    b2x = -h2 * s2
    b2y = h2 * c2
    g1 = 0.5 * cn1 * L1 + L1 * cn2
    t2n1 = s2 * c1 - c2 * s1  # sin(theta2 - theta1)
    b1x = -g1 * s1 + L1 * d2 * c2 * t2n1
    b1y = g1 * c1 + L1 * d2 * s2 * t2n1
    j1x = -(i00 * b1x + i01 * b1y)
    j1y = -(i01 * b1x + i11 * b1y)
    j2x = -(i00 * b2x + i01 * b2y)
    j2y = -(i01 * b2x + i11 * b2y)
    if not want_curl:
        return j1x, j1y, j2x, j2y, None, None
    # dR_j = d_j [[-sin 2th, cos 2th], [cos 2th, sin 2th]]
    s21, c21 = 2.0 * s1 * c1, c1 * c1 - s1 * s1
    s22, c22 = 2.0 * s2 * c2, c2 * c2 - s2 * s2
    wx = j1x - L1 * s1  # J_1 + L1 n_1
    wy = j1y + L1 * c1
    vx = d1 * (-s21 * j2x + c21 * j2y) - d2 * (-s22 * wx + c22 * wy)
    vy = d1 * (c21 * j2x + s21 * j2y) - d2 * (c22 * wx + s22 * wy)
    cx = -(i00 * vx + i01 * vy)
    cy = -(i01 * vx + i11 * vy)
    return j1x, j1y, j2x, j2y, cx, cy


def _split2(theta, swimmer) -> tuple[tuple[np.ndarray, ...], tuple[int, ...]]:
    th, L, ct, cn, batch = _link_params(theta, swimmer, n_required=2)
    return (th[..., 0], th[..., 1], L[..., 0], L[..., 1], ct[..., 0], ct[..., 1], cn[..., 0],
            cn[..., 1]), batch


def J_and_curl(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """``J(theta)`` and ``curl J(theta)`` of a two-link swimmer, in closed form.

    Parameters
    ----------
    theta : (..., 2) array [rad]
        Link angles ``(theta_1, theta_2)``; any leading shape (grids, batches).
    swimmer : Swimmer
        N = 2; its parameters may be batched (shapes broadcast with ``theta``'s). Only lengths
        and drag coefficients enter (``J`` is independent of the magnetisation).

    Returns
    -------
    J : (..., 2, 2) array [m/rad]
        ``p_dot = J theta_dot``; rows ``x, y``, columns ``theta_1, theta_2``.
    curl : (..., 2) array [m/rad^2]
        ``dJ_{.,2}/dtheta_1 - dJ_{.,1}/dtheta_2`` for the ``x`` and ``y`` rows.

    A swimmer that goes the model's way (``Swimmer(hydrodynamics=SlenderBody(...))`` or with a
    cargo) gets ``J`` and its exact ``curl J`` from its two-link table (the resistance
    ``simulate`` integrates; NaN where the links fold beyond the table's range).
    """
    if isinstance(swimmer, Swimmer) and not swimmer.is_local:
        return _J_and_curl_nonlocal(theta, swimmer)
    args, batch = _split2(theta, swimmer)
    j1x, j1y, j2x, j2y, cx, cy = _j2_core(*args, want_curl=True)
    Jm = np.empty((*batch, 2, 2))
    Jm[..., 0, 0], Jm[..., 1, 0], Jm[..., 0, 1], Jm[..., 1, 1] = j1x, j1y, j2x, j2y
    curl = np.empty((*batch, 2))
    curl[..., 0], curl[..., 1] = cx, cy
    return Jm, curl


def _J_and_curl_nonlocal(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """:func:`J_and_curl` of a two-link swimmer that goes the model's way (a nonlocal model, a
    cargo): from the swimmer's two-link table (:func:`magswim.simulate.dynamics.two_link_table`,
    the resistance ``simulate`` integrates), ``J = -R_pp^-1 R_ptheta`` and its exact derivatives
    ``dJ/dtheta_k = -R_pp^-1 (dR_ptheta/dtheta_k + dR_pp/dtheta_k J)`` from the table's
    differentiated Chebyshev series (:meth:`magswim.hydro.TwoLinkTable.resistance_derivatives`).
    Where the joint angle (modulo 2 pi) is beyond the table's range (a nonlocal swimmer folded
    onto itself) ``J`` and ``curl J`` are NaN."""
    from ..simulate.dynamics import two_link_table

    if swimmer.n_links != 2:
        raise ValueError(f"this function needs a swimmer with N = 2 links, got N = "
                         f"{swimmer.n_links}")
    th = as_float_array("theta", theta, ndim_min=1)
    require_finite("theta", th)
    if th.shape[-1] != 2:
        raise ValueError(f"theta must have 2 angles along its last axis, got shape {th.shape}")
    flat = th.reshape(-1, 2)
    table = two_link_table(swimmer)
    phi, ok = table.joint_angle(flat)
    Jm = np.full((flat.shape[0], 2, 2), np.nan)
    curl = np.full((flat.shape[0], 2), np.nan)
    if np.any(ok):
        R, dR1, dR2 = table.resistance_derivatives(flat[ok])
        Rpp = R[:, :2, :2]
        Jo = -np.linalg.solve(Rpp, R[:, :2, 2:])
        dJ1 = -np.linalg.solve(Rpp, dR1[:, :2, 2:] + dR1[:, :2, :2] @ Jo)
        dJ2 = -np.linalg.solve(Rpp, dR2[:, :2, 2:] + dR2[:, :2, :2] @ Jo)
        Jm[ok] = Jo
        curl[ok] = dJ1[:, :, 1] - dJ2[:, :, 0]
    return Jm.reshape(*th.shape[:-1], 2, 2), curl.reshape(*th.shape[:-1], 2)


def J(theta, swimmer: Swimmer) -> np.ndarray:
    """The connection ``J(theta)`` of a two-link swimmer, shape ``(..., 2, 2)`` [m/rad].

    Equal to ``P H^{-1}`` wherever ``H`` is invertible (paper, eq. 8c) and to the force-balance
    connection :func:`magswim.model.kinematics.connection` everywhere (it stays finite on the
    singular lines of ``H``). See :func:`J_and_curl` for the parameters.
    """
    if isinstance(swimmer, Swimmer) and not swimmer.is_local:
        return _J_and_curl_nonlocal(theta, swimmer)[0]
    args, batch = _split2(theta, swimmer)
    j1x, j1y, j2x, j2y, _, _ = _j2_core(*args, want_curl=False)
    Jm = np.empty((*batch, 2, 2))
    Jm[..., 0, 0], Jm[..., 1, 0], Jm[..., 0, 1], Jm[..., 1, 1] = j1x, j1y, j2x, j2y
    return Jm


def curl_J(theta, swimmer: Swimmer) -> np.ndarray:
    """Exact ``curl J = dJ_{.,2}/dtheta_1 - dJ_{.,1}/dtheta_2``, shape ``(..., 2)`` [m/rad^2].

    Component 0 is the ``x`` row (height function for ``X_w`` displacement), component 1 the
    ``y`` row. See :func:`J_and_curl` for the parameters.
    """
    return J_and_curl(theta, swimmer)[1]


def connection_derivative(theta, swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    """Force-balance connection ``C(theta)`` of an N-link swimmer and its exact Jacobian.

    Parameters
    ----------
    theta : (..., N) array [rad]
    swimmer : Swimmer (any N >= 2; parameters may be batched)

    Returns
    -------
    C : (..., 2, N) array [m/rad]
        ``p_dot = C theta_dot`` (for N = 2, ``C = J``).
    dC : (..., 2, N, N) array [m/rad^2]
        ``dC[..., r, i, k] = d C[..., r, i] / d theta_k``. The curvature of the connection in the
        ``(theta_i, theta_k)`` plane is ``dC[..., :, k, i] - dC[..., :, i, k]``.
    """
    th, L, ct, cn, batch = _link_params(theta, swimmer)
    n = th.shape[-1]
    th = np.broadcast_to(th, (*batch, n))
    L, ct, cn = (np.broadcast_to(a, (*batch, n)) for a in (L, ct, cn))
    c, s = np.cos(th), np.sin(th)
    t = np.stack([c, s], -1)  # (..., N, 2)
    nn = np.stack([-s, c], -1)
    d = (ct - cn)[..., None, None]
    eye = np.eye(2)
    R = cn[..., None, None] * eye + d * t[..., :, None] * t[..., None, :]  # (..., N, 2, 2)
    dR = d * (nn[..., :, None] * t[..., None, :] + t[..., :, None] * nn[..., None, :])
    A = R.sum(axis=-3)
    Ainv = np.linalg.inv(A)  # (..., 2, 2), A is symmetric positive definite
    suffix = np.cumsum(R[..., ::-1, :, :], axis=-3)[..., ::-1, :, :]
    S = suffix - R  # sum_{j > i}
    half = 0.5 * cn * L  # (..., N)
    b = half[..., None] * nn + L[..., None] * np.einsum("...nij,...nj->...ni", S, nn)
    Ci = -np.einsum("...ij,...nj->...ni", Ainv, b)  # (..., N, 2): column i
    # db[..., i, k, :]
    db = np.zeros((*batch, n, n, 2))
    diag = -half[..., None] * t - L[..., None] * np.einsum("...nij,...nj->...ni", S, t)
    idx = np.arange(n)
    db[..., idx, idx, :] = diag
    # k > i : L_i dR_k n_i
    dRn = np.einsum("...kab,...ib->...ika", dR, nn)  # (..., i, k, 2)
    upper = np.triu(np.ones((n, n), dtype=bool), k=1)  # [i, k] with k > i
    db = db + np.where(upper[..., None], L[..., :, None, None] * dRn, 0.0)
    term = np.einsum("...kab,...ib->...ika", dR, Ci) + db  # (..., i, k, 2)
    dCi = -np.einsum("...ab,...ikb->...ika", Ainv, term)
    C = np.swapaxes(Ci, -1, -2)  # (..., 2, N)
    dC = np.moveaxis(dCi, -1, -3)  # (..., 2, N, N)
    return C, dC


@dataclass(frozen=True, eq=False)
class CurlGrid:
    """``curl J`` sampled on a regular grid of ``(theta_1, theta_2)`` (the paper's Fig. 3).

    Attributes
    ----------
    theta1 : (n1,) array [rad]
    theta2 : (n2,) array [rad]
    curl : (n2, n1, 2) array [m/rad^2]
        ``curl[j, i] = curl J(theta1[i], theta2[j])`` (image layout: rows are ``theta_2``).
    J : (n2, n1, 2, 2) array [m/rad] or None
    length_scale : float [m]
        ``L_1`` of the swimmer, to make values dimensionless (``curl / length_scale``).
    """

    theta1: np.ndarray
    theta2: np.ndarray
    curl: np.ndarray
    J: np.ndarray | None
    length_scale: float

    @property
    def vmax(self) -> float:
        """Largest ``|curl J|`` over both components (a shared symmetric colour scale)."""
        return float(np.max(np.abs(self.curl)))

    def to_dict(self, include_arrays: bool = True) -> dict:
        """Plain-Python summary (and, by default, the arrays) for JSON."""
        out = {
            "theta1_range": [float(self.theta1[0]), float(self.theta1[-1]), len(self.theta1)],
            "theta2_range": [float(self.theta2[0]), float(self.theta2[-1]), len(self.theta2)],
            "length_scale_m": self.length_scale,
            "curl_x_min": float(self.curl[..., 0].min()),
            "curl_x_max": float(self.curl[..., 0].max()),
            "curl_y_min": float(self.curl[..., 1].min()),
            "curl_y_max": float(self.curl[..., 1].max()),
            "units": "m/rad^2",
        }
        if include_arrays:
            out["theta1"] = self.theta1.tolist()
            out["theta2"] = self.theta2.tolist()
            out["curl_x"] = self.curl[..., 0].tolist()
            out["curl_y"] = self.curl[..., 1].tolist()
        return out


def curl_grid(
    swimmer: Swimmer,
    n: int = 361,
    lim: tuple[float, float] = (-math.pi, 2 * math.pi),
    with_J: bool = False,
) -> CurlGrid:
    """``curl J`` on an ``n x n`` grid over ``lim x lim`` (default the paper's [-pi, 2 pi]^2).

    Parameters
    ----------
    swimmer : Swimmer (N = 2, single parameter set)
    n : int, >= 2
    lim : (lo, hi) [rad]
    with_J : bool
        Also keep ``J`` on the grid.
    """
    require_int("n", n, ge=2)
    lo, hi = (float(v) for v in lim)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"lim must be a finite (lo, hi) with hi > lo, got {lim!r}")
    if not isinstance(swimmer, Swimmer) or swimmer.batch_shape:
        raise ValueError("curl_grid needs a single Swimmer (batch_shape ())")
    g = np.linspace(lo, hi, n)
    T1, T2 = np.meshgrid(g, g)
    theta = np.stack([T1, T2], -1)
    Jm, curl = J_and_curl(theta, swimmer)
    return CurlGrid(g, g.copy(), curl, Jm if with_J else None, float(swimmer.lengths[0]))


@dataclass(frozen=True)
class BodyFrameCurl:
    """``curl J`` in the frame of link 1 as a function of the relative angle (shape).

    By rotation covariance ``curl J(theta_1 + a, theta_2 + a) = R(a) curl J(theta_1, theta_2)``,
    so ``R(-theta_1) curl J(theta_1, theta_1 + alpha)`` depends on ``alpha = theta_2 - theta_1``
    alone: the body-frame height function.

    Attributes
    ----------
    alpha : (n,) array [rad]
    curl : (n, 2) array [m/rad^2]
        Components along link 1's tangent and normal.
    length_scale : float [m]
    """

    alpha: np.ndarray
    curl: np.ndarray
    length_scale: float

    def to_dict(self) -> dict:
        return {"alpha_rad": self.alpha.tolist(), "curl_body_m_per_rad2": self.curl.tolist(),
                "length_scale_m": self.length_scale}


def body_frame_curl(swimmer: Swimmer, alpha=None, n: int = 721) -> BodyFrameCurl:
    """Body-frame height function ``R(-theta_1) curl J(theta_1, theta_1 + alpha)``.

    Parameters
    ----------
    swimmer : Swimmer (two links)
    alpha : (n,) array [rad], optional
        Relative angles; default ``n`` points on ``[-pi, pi]``.
    """
    if swimmer.n_links != 2:
        raise ValueError(f"body_frame_curl needs N = 2 links, got N = {swimmer.n_links}")
    a = np.linspace(-np.pi, np.pi, int(n)) if alpha is None else np.asarray(alpha, dtype=float)
    if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)):
        raise ValueError(f"alpha must be a non-empty finite 1-D array, got shape {a.shape}")
    th = np.stack([np.zeros_like(a), a], axis=-1)  # theta_1 = 0: the world frame is link 1's
    return BodyFrameCurl(a, curl_J(th, swimmer), float(swimmer.lengths[0]))
