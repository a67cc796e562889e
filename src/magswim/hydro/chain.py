"""Generalised resistance of a planar chain of N rigid slender links.

Conventions (those of :mod:`magswim.model`)
-------------------------------------------
State ``q = (x, y, theta_1..theta_N)``: ``(x, y)`` is the free end ``p_1`` of link 1, ``theta_i``
the absolute angle of link ``i``; link ``i`` runs from ``p_i`` to ``p_{i+1} = p_i + L_i t_i``,
``t = (cos, sin)``, ``n = (-sin, cos)``. The generalised velocity is ``z = q_dot =
(p1_dot, theta_dot)``; the point at arclength ``s`` of link ``j`` moves at

    v(s) = E_j(s) z = p1_dot + sum_{i<j} L_i n_i theta_dot_i + s n_j theta_dot_j.

The generalised force conjugate to ``z`` (power = ``Q . z``) of a pure couple ``tau_i`` on link
``i`` is ``Q_theta_i = tau_i`` (uniform fields exert no net force, so ``Q_p = 0``); joint springs
``U`` add ``-dU/dtheta`` (:func:`joint_spring_torques`). The quasi-static Stokes balance is

    R(theta) z = Q,     R = generalised resistance, (N+2) x (N+2), symmetric positive definite

(the reciprocal theorem: ``z^T R z`` is the dissipated power).

RFT
---
``R = sum_j int_0^{L_j} E_j^T (xi_t t t^T + xi_n n n^T) E_j ds``, integrated exactly
(two-point Gauss-Legendre per link: the integrand is quadratic in ``s``).

Slender body: regularised Stokeslets on the centrelines, Galerkin form
-------------------------------------------------------------------
The force density on the fluid along the links is piecewise constant on ``P`` equal panels per
link, ``f = sum_k F_k chi_k(s)``. The no-slip condition is imposed in the Galerkin (weak) sense,
``int chi_k (u - v) ds = 0`` for every panel, with ``u`` the velocity of the regularised line
(:mod:`magswim.hydro.stokeslets`): ``M F = B z``, ``M_kl = int_k int_l K / (8 pi mu)``,
``B_k = int_k E ds = h_k E(s_mid,k)``. The generalised force of the fluid on the chain is
``-int E^T f ds = -B^T F``, so

    R = B^T M^{-1} B = C^T C,    C = L^{-1} B,  M = L L^T (Cholesky)

which is symmetric positive definite *by construction* (``M`` is, see
:mod:`magswim.hydro.stokeslets`); no symmetrisation is applied anywhere. Near a wall the three
force components are unknowns and the points are held in their plane (``v_z = 0``): the normal
forces are those that keep the swimmer in its plane. In free space the out-of-plane component
decouples exactly and only the in-plane ``2P`` unknowns per link are solved for.

Blob size (our derivation). For a straight line of regularised Stokeslets with density ``f``,
the velocity on the line at distances ``A, B >> eps`` from its ends is
``8 pi mu u = [2 ln(4AB/eps^2)] f_t t + [ln(4AB/eps^2) + 2] f_n n + (nonlocal part)``, from
``int dr / r_eps = asinh`` and ``int eps^2 dr / r_eps^3 = 2``. Keller & Rubinow's slender-body
operator for a body of local radius ``a`` (J. Fluid Mech. 75, 705 (1976); Johnson, J. Fluid Mech.
99, 411 (1980)) has the same nonlocal part and the local part
``[2 ln(4AB/a^2) - 2] f_t t + [ln(4AB/a^2) + 1] f_n n``. Both directions match for the single
choice ``eps^2 = e a^2``, i.e. ``eps = e^{1/2} a`` (:data:`magswim.hydro.models.BLOB_FACTOR`).
The regularised line then differs from slender-body theory by ``O(eps^2 / l^2)`` locally, ``l``
the distance to the ends (the blob's own ``O(eps^2)`` corrections), besides slender-body theory's
own ``O(a/L)`` errors near the ends. With the spheroid profile each panel takes the geometric
mean of ``e a(s)^2`` over the panel (the operator depends on ``ln a``), a pair of panels uses
``(eps_k^2 + eps_l^2) / 2``. The errors against exact solutions (``tests/hydro``) are tabulated
in ``docs/architecture.md`` (Measured errors).

Frames
------
Rotating the whole chain by ``c`` about the normal of the plane (which keeps a wall parallel to
the plane unchanged) transforms ``R(theta + c) = T(c) R(theta) T(c)^T`` with
``T(c) = blockdiag(rot(c), I_N)``: ``R`` depends on the relative angles (and the gap) only.
:func:`body_frame_resistance` gives ``R`` in the frame of link 1 (``theta_1 = 0``) as a function
of the joint angles ``alpha_i = theta_{i+1} - theta_i``; :func:`to_world` rotates it back.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import numpy.typing as npt
from scipy.linalg import cho_factor, cho_solve, lapack

from .._validate import as_float_array, require_finite, require_range
from .cargo import Cargo, cargo_resistance, resolve_cargo, sphere_calibration, sphere_points
from .models import RFT, SlenderBody
from .stokeslets import (
    FAR_ORDER,
    IMAGE_MAX_PIECES,
    IMAGE_ORDER,
    JOINT_ORDER,
    NEAR_ORDER,
    NEAR_RANGE,
    panel_matrix,
    panel_point_matrix,
    point_matrix,
)

__all__ = [
    "body_frame_resistance",
    "chain_resistance",
    "chain_velocity",
    "joint_spring_torques",
    "kinematic_velocity",
    "panel_forces",
    "rotation_transform",
    "to_world",
]


#: Panels may not be shorter than ``eps / MIN_PANEL_OVER_BLOB_INV`` (conditioning, see
#: :func:`_check_slender`).
MIN_PANEL_OVER_BLOB_INV = 6.0


def _gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


_GAUSS = {n: _gauss01(n) for n in (2, 3, 4, 5, 6, 8, 10, 12, 16)}


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    if n not in _GAUSS:
        _GAUSS[n] = _gauss01(n)
    return _GAUSS[n]


# ------------------------------------------------------------------ validation
def _check_model(model) -> None:
    if not isinstance(model, RFT | SlenderBody):
        raise ValueError(f"model must be an RFT or a SlenderBody, got {type(model).__name__}")


def _check_lengths(lengths) -> np.ndarray:
    L = as_float_array("lengths", lengths, ndim_min=1)
    if L.ndim != 1:
        raise ValueError(f"lengths must be a 1-D array of N link lengths, got shape {L.shape}")
    require_range("lengths", L, gt=0.0, finite=True)
    return L


def _check_theta(theta, n: int, name: str = "theta") -> np.ndarray:
    th = as_float_array(name, theta, ndim_min=1)
    require_finite(name, th)
    if th.shape[-1] != n:
        raise ValueError(f"{name} must have N = {n} angles along its last axis (one per link, "
                         f"as lengths), got shape {th.shape}")
    return th


def _check_slender(lengths: np.ndarray, model: SlenderBody) -> np.ndarray:
    a = model.radii(lengths.size)
    ratio = lengths / a
    if np.any(ratio < 4.0):
        i = int(np.argmax(ratio < 4.0))
        raise ValueError(f"lengths / radius must be >= 4 (slender links), got "
                         f"{float(ratio[i])!r} at index {i}")
    # the Galerkin matrix of the smooth regularised kernel gets ill-conditioned like
    # exp(c eps / h) once the panels are shorter than the blob: cond(M) ~ 1e8 at h = eps / 5
    pmax = np.floor(MIN_PANEL_OVER_BLOB_INV * ratio / model.blob_factor).astype(int)
    if np.any(model.points_per_link > pmax):
        i = int(np.argmin(pmax))
        raise ValueError(f"points_per_link must be <= {int(pmax[i])} for link {i} (L / a = "
                         f"{ratio[i]:.4g}): panels shorter than eps / {MIN_PANEL_OVER_BLOB_INV:g}"
                         f" = blob_factor * radius / {MIN_PANEL_OVER_BLOB_INV:g} make the "
                         f"Galerkin matrix numerically singular; got {model.points_per_link}")
    return a


# ------------------------------------------------------------------ RFT
def _rft_resistance(th: np.ndarray, L: np.ndarray, xit: np.ndarray, xin: np.ndarray
                    ) -> np.ndarray:
    """Exact RFT resistance for a batch ``th (B, N)``; returns ``(B, N+2, N+2)``."""
    nb, n = th.shape
    m = n + 2
    c, s = np.cos(th), np.sin(th)
    t = np.stack([c, s], -1)  # (B, N, 2)
    nn = np.stack([-s, c], -1)
    K = (xit[None, :, None, None] * t[..., :, None] * t[..., None, :]
         + xin[None, :, None, None] * nn[..., :, None] * nn[..., None, :])  # (B, N, 2, 2)
    R = np.zeros((nb, m, m))
    gx, gw = _gauss(2)
    # columns of E that do not depend on s: p1_dot and the proximal links' rotation
    base = np.zeros((nb, n, 2, m))
    base[:, :, 0, 0] = 1.0
    base[:, :, 1, 1] = 1.0
    for j in range(1, n):
        base[:, j, :, 2:2 + j] = (L[None, :j, None] * nn[:, :j, :]).transpose(0, 2, 1)
    for x, w in zip(gx, gw, strict=True):
        E = base.copy()
        for j in range(n):
            E[:, j, :, 2 + j] = (x * L[j]) * nn[:, j]
        KE = K @ E  # (B, N, 2, m)
        R += np.einsum("bjai,bjak->bik", E, KE * (w * L)[None, :, None, None])
    return R


# ------------------------------------------------------------------ slender body
def _panel_eps2(model: SlenderBody, L: np.ndarray, a: np.ndarray, P: int) -> np.ndarray:
    """``eps_k^2`` [m^2] of every panel, ``(N, P)``."""
    bf2 = model.blob_factor ** 2
    if model.profile == "cylinder":
        return np.repeat((bf2 * a * a)[:, None], P, axis=1)
    # spheroid: a(s)^2 = a0^2 4 s (L - s) / L^2; geometric mean over each panel
    edges = np.linspace(0.0, 1.0, P + 1)  # in units of L

    def mean_log(lo, hi):  # mean of ln(x) over [lo, hi], x >= 0
        def F(x):
            return np.where(x > 0.0, x * np.log(np.where(x > 0.0, x, 1.0)) - x, 0.0)
        return (F(hi) - F(lo)) / (hi - lo)

    ml = mean_log(edges[:-1], edges[1:]) + mean_log(1.0 - edges[1:], 1.0 - edges[:-1])
    return bf2 * (4.0 * a * a)[:, None] * np.exp(ml)[None, :]


def _slender_setup(L: np.ndarray, model: SlenderBody):
    """Angle-independent panel data (validated): lengths, eps^2, link index, joint flags,
    mid-arclengths and the near-image quadrature rule."""
    n = L.size
    P = model.points_per_link
    a = _check_slender(L, model)
    hl = np.repeat(L / P, P)
    e2 = _panel_eps2(model, L, a, P).reshape(-1)
    link = np.repeat(np.arange(n), P).astype(np.int64)
    joint_next = np.zeros(n * P, dtype=np.bool_)
    joint_next[P - 1:n * P - 1:P] = True
    smid = ((np.arange(P) + 0.5)[None, :] * (L / P)[:, None]).reshape(-1)
    img = _image_rule(model, L) if model.wall is not None else _gauss(2)
    return hl, e2, link, joint_next, smid, img


def _image_rule(model: SlenderBody, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss rule on [0, 1] for the near wall images: pieces of length <= 2 gap."""
    assert model.wall is not None  # called for a model with a wall only
    h = float(np.max(L)) / model.points_per_link
    pieces = max(1, math.ceil(h / (2.0 * model.wall.gap) - 1e-12))
    if pieces > IMAGE_MAX_PIECES:
        need = math.ceil(float(np.max(L)) / (2.0 * IMAGE_MAX_PIECES * model.wall.gap))
        raise ValueError(f"points_per_link must be >= {need} for wall.gap = {model.wall.gap!r} "
                         f"m (the wall images are resolved on panels of length <= "
                         f"{2 * IMAGE_MAX_PIECES} gap; the longest link is {float(np.max(L))!r}"
                         f" m), got {model.points_per_link}")
    g, w = _gauss(IMAGE_ORDER)
    x = ((np.arange(pieces)[:, None] + g[None, :]) / pieces).reshape(-1)
    return x, np.tile(w / pieces, pieces)


#: Levels of the geometrically graded rule on the panel that touches a cargo (pieces
#: ``[2^-j-1, 2^-j]`` of the panel towards the contact, NEAR_ORDER Gauss points each).
CARGO_GRADED_LEVELS = 12
#: Pieces of the composite rule on the other panels of the cargo's link within NEAR_RANGE
#: panels of it.
CARGO_NEAR_PIECES = 4


def _cargo_setup(L: np.ndarray, model: SlenderBody, cargo: Cargo):
    """:func:`_cargo_setup_cached` for an array of lengths."""
    return _cargo_setup_cached(tuple(float(v) for v in L), model, cargo)


@functools.lru_cache(maxsize=8)
def _cargo_setup_cached(lengths: tuple, model: SlenderBody, cargo: Cargo):
    """Angle-independent data of the nonlocal sphere: its points in the frame of its link
    (relative to the link's end, ``(S, 3)`` [m]), their ``eps^2`` [m^2], the panels' rules for
    the coupling (:func:`magswim.hydro.stokeslets.panel_point_matrix`) and the lower Cholesky
    factor of the sphere's own block ``M_ss`` (``3S x 3S``); cached (factorising ``M_ss``
    costs several direct evaluations), arrays read-only."""
    L = np.array(lengths)
    n = L.size
    P = model.points_per_link
    c, r = sphere_calibration(cargo.points)
    a = cargo.radius
    X = np.array(sphere_points(cargo.points)) * (r * a)
    X[:, 0] += cargo.arm if cargo.end == "tail" else -cargo.arm
    e2s = (c * math.sqrt(4.0 * math.pi / cargo.points) * a) ** 2
    g, w = _gauss(NEAR_ORDER)
    rules_q, rules_w = [g], [w]  # 0: plain Gauss
    pc = CARGO_NEAR_PIECES
    rules_q.append(((np.arange(pc)[:, None] + g[None, :]) / pc).reshape(-1))  # 1: composite
    rules_w.append(np.tile(w / pc, pc))
    edges = np.concatenate([[0.0], 0.5 ** np.arange(CARGO_GRADED_LEVELS, -1, -1)])
    lo, hi = edges[:-1], edges[1:]
    gq = (lo[:, None] + (hi - lo)[:, None] * g[None, :]).reshape(-1)  # graded towards s = 0
    gw = ((hi - lo)[:, None] * w[None, :]).reshape(-1)
    rules_q += [gq, 1.0 - gq]  # 2: towards the start, 3: towards the end
    rules_w += [gw, gw]
    rule = np.zeros(n * P, dtype=np.int64)
    j = cargo.link(n)
    if cargo.end == "tail":
        near = np.arange(max(j * P, (j + 1) * P - 1 - NEAR_RANGE), (j + 1) * P - 1)
        rule[near] = 1
        rule[(j + 1) * P - 1] = 3
    else:
        near = np.arange(1, min(P, 1 + NEAR_RANGE))
        rule[near] = 1
        rule[0] = 2
    q = max(len(v) for v in rules_q)
    rq = np.zeros((len(rules_q), q))
    rw = np.zeros((len(rules_q), q))
    for i, (a_q, a_w) in enumerate(zip(rules_q, rules_w, strict=True)):
        rq[i, :len(a_q)] = a_q
        rw[i, :len(a_w)] = a_w
    rn = np.array([len(v) for v in rules_q], dtype=np.int64)
    # the sphere's own block, in the frame of its link: constant (the kernel, with or without
    # the wall, is invariant under in-plane translations and rotations about the normal)
    z0 = model.wall.gap if model.wall is not None else 0.0
    Mss = np.empty((3 * X.shape[0], 3 * X.shape[0]))
    point_matrix(X + np.array([0.0, 0.0, z0]), e2s, model.wall is not None, Mss)
    Mss *= 1.0 / (8.0 * math.pi * model.viscosity)
    out = (X, e2s, rule, rn, rq, rw, _cholesky(Mss))
    for arr in out:
        if isinstance(arr, np.ndarray):
            arr.setflags(write=False)
    return out


def _slender_matrices(th: np.ndarray, L: np.ndarray, model: SlenderBody, setup=None):
    """Galerkin matrix ``M`` [1/(Pa s)] (velocity [m/s] times panel length per force density
    [N/m]) and ``B`` [m] (panel-integrated kinematic map) of one chain ``th (N,)``, and the
    panels' geometry ``(A, T, joints, z0)`` (start points, directions, joint positions, the
    plane's height)."""
    n = L.size
    P = model.points_per_link
    hl, e2, link, joint_next, smid, (gi, wi) = (setup if setup is not None
                                                 else _slender_setup(L, model))
    c, s = np.cos(th), np.sin(th)
    t = np.stack([c, s], -1)
    nn = np.stack([-s, c], -1)
    joints = np.concatenate([np.zeros((1, 2)), np.cumsum(L[:, None] * t, axis=0)], axis=0)
    start = (joints[:-1, None, :] + np.arange(P)[None, :, None] * (L / P)[:, None, None]
             * t[:, None, :]).reshape(-1, 2)
    wall = model.wall is not None
    z0 = model.wall.gap if model.wall is not None else 0.0
    A = np.empty((n * P, 3))
    A[:, :2] = start
    A[:, 2] = z0
    T = np.zeros((n * P, 3))
    T[:, :2] = np.repeat(t, P, axis=0)
    dim = 3 if wall else 2
    M = np.empty((dim * n * P, dim * n * P))
    gn, wn = _gauss(NEAR_ORDER)
    gf, wf = _gauss(FAR_ORDER)
    gif, wif = _gauss(IMAGE_ORDER)
    gj, wj = _gauss(JOINT_ORDER)
    panel_matrix(A, T, hl, e2, link, joint_next, wall, dim, gn, wn, gf, wf, gi, wi, gif, wif,
                 gj, wj, NEAR_RANGE, M)
    M *= 1.0 / (8.0 * math.pi * model.viscosity)
    # B: (dim nP, N+2); rows of panel k (link j): h_k [I2, L_i n_i (i<j), s_mid n_j]
    m = n + 2
    Bk = np.zeros((n * P, dim, m))
    Bk[:, 0, 0] = 1.0
    Bk[:, 1, 1] = 1.0
    for j in range(n):
        rows = slice(j * P, (j + 1) * P)
        for i in range(j):
            Bk[rows, :2, 2 + i] = L[i] * nn[i]
        Bk[rows, :2, 2 + j] = smid[rows, None] * nn[j]
    Bk *= hl[:, None, None]
    return M, Bk.reshape(dim * n * P, m), (A, T, joints, z0)


def _cholesky(M: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor (LAPACK ``dpotrf``; ``M`` symmetric, so ``M.T`` is its
    Fortran-ordered view and nothing is copied)."""
    low, info = lapack.dpotrf(M.T, lower=1, clean=0, overwrite_a=0)
    if info != 0:
        raise np.linalg.LinAlgError(
            f"the Galerkin matrix is not numerically positive definite (dpotrf info {info}): "
            "links crossing or folded onto each other, or panels much shorter than the blob")
    return low


def _slender_resistance(th: np.ndarray, L: np.ndarray, model: SlenderBody, setup=None,
                        cargo: Cargo | None = None, cargo_setup=None) -> np.ndarray:
    if cargo is not None:
        return _slender_cargo_resistance(th, L, model, setup, cargo, cargo_setup)
    M, B, _ = _slender_matrices(th, L, model, setup)
    low = _cholesky(M)
    C, info = lapack.dtrtrs(low, np.asfortranarray(B), lower=1)
    return C.T @ C


def _slender_cargo_resistance(th, L, model, setup, cargo, cargo_setup) -> np.ndarray:
    """The chain with its nonlocal sphere: the panels' unknowns and the sphere's ``3 S`` point
    forces in one symmetric system ``[[M_pp, M_ps], [M_ps^T, M_ss]] F = [B_p; B_s] z``,
    solved in the frame of the cargo's link (where ``M_ss = G_s G_s^T`` is fixed and factorised
    once) by the Schur complement: ``Y = G_s^-1 B_s``, ``W = G_s^-1 M_ps^T``, ``M_pp - W^T W =
    G G^T``, ``Z = G^-1 (B_p - W^T Y)`` and ``R = Y^T Y + Z^T Z`` (symmetric by construction),
    then rotated to the world frame (``R(theta) = T(c) R(theta - c) T(c)^T``)."""
    n = L.size
    if setup is None:
        setup = _slender_setup(L, model)
    X, e2s, rule, rn, rq, rw, Gs = (cargo_setup if cargo_setup is not None
                                    else _cargo_setup(L, model, cargo))
    j = cargo.link(n)
    c0 = float(th[j])
    thb = th - c0  # the cargo's link along x
    M, Bp, (A, T, joints, z0) = _slender_matrices(thb, L, model, setup)
    end = joints[-1] if cargo.end == "tail" else joints[0]
    pts = X + np.array([end[0], end[1], z0])
    ns = X.shape[0]
    wall = model.wall is not None
    Mps = np.empty((Bp.shape[0], 3 * ns))
    hl, e2 = setup[0], setup[1]
    panel_point_matrix(A, T, hl, e2, rule, rn, rq, rw, pts, e2s, wall, 3 if wall else 2, Mps)
    Mps *= 1.0 / (8.0 * math.pi * model.viscosity)
    # the points move with their link: v = v(link end) + theta_dot_j z x X
    m = n + 2
    Bs = np.zeros((ns, 3, m))
    Bs[:, 0, 0] = 1.0
    Bs[:, 1, 1] = 1.0
    if cargo.end == "tail":
        for i in range(n):
            Bs[:, 0, 2 + i] = -L[i] * math.sin(thb[i])
            Bs[:, 1, 2 + i] = L[i] * math.cos(thb[i])
    Bs[:, 0, 2 + j] -= X[:, 1]
    Bs[:, 1, 2 + j] += X[:, 0]
    Y, _ = lapack.dtrtrs(Gs, np.asfortranarray(Bs.reshape(3 * ns, m)), lower=1)
    W, _ = lapack.dtrtrs(Gs, np.asfortranarray(Mps.T), lower=1)
    G = _cholesky(M - W.T @ W)
    Z, _ = lapack.dtrtrs(G, np.asfortranarray(Bp - W.T @ Y), lower=1)
    rot = rotation_transform(c0, n).T  # right-multiplying by T^T rotates to the world frame
    Yw, Zw = Y @ rot, Z @ rot
    return Yw.T @ Yw + Zw.T @ Zw


# ------------------------------------------------------------------ public API
def chain_resistance(theta: npt.ArrayLike, lengths: npt.ArrayLike, model: RFT | SlenderBody,
                     cargo: Cargo | None = None) -> np.ndarray:
    """Generalised resistance matrix of the chain in the world frame.

    Parameters
    ----------
    theta : (..., N) array
        Absolute link angles [rad] (leading batch dimensions allowed).
    lengths : (N,) array
        Link lengths [m], > 0.
    model : RFT or SlenderBody
    cargo : Cargo, optional
        A sphere at one end (:mod:`magswim.hydro.cargo`): with RFT a Stokes sphere whose
        resistance is added, with a SlenderBody model regularised point forces on its surface
        solved with the panels (the sphere's interaction with the links and the wall). The
        cargo takes the model's wall (its own ``wall`` must be None or the same).

    Returns
    -------
    (..., N+2, N+2) array
        ``R`` with ``R z = Q`` for ``z = (p1_dot [m/s], theta_dot [rad/s])`` and ``Q = (force
        [N], torques [N m])``. Units: ``R_pp`` [N s/m], ``R_p theta`` [N s], ``R_theta theta``
        [N m s]. Symmetric positive definite.
    """
    _check_model(model)
    L = _check_lengths(lengths)
    th = _check_theta(theta, L.size)
    batch = th.shape[:-1]
    flat = th.reshape(-1, L.size)
    if cargo is not None:
        cargo = resolve_cargo(model, cargo)
    if isinstance(model, RFT):
        xit, xin = model.coefficients(L.size)
        out = _rft_resistance(flat, L, xit, xin)
        if cargo is not None:
            out = out + cargo_resistance(flat, L, cargo)
    else:
        setup = _slender_setup(L, model)
        cs = None if cargo is None else _cargo_setup(L, model, cargo)
        out = np.stack([_slender_resistance(flat[i], L, model, setup, cargo, cs)
                        for i in range(flat.shape[0])])
    return out.reshape(*batch, L.size + 2, L.size + 2)


def rotation_transform(angle: npt.ArrayLike, n_links: int) -> np.ndarray:
    """``T(c) = blockdiag(rot(c), I_N)``, shape ``(..., N+2, N+2)``: maps the generalised
    velocity of a chain rotated by ``-c`` to the world frame."""
    c = np.asarray(angle, dtype=float)
    T = np.zeros((*c.shape, n_links + 2, n_links + 2))
    T[..., 0, 0] = np.cos(c)
    T[..., 0, 1] = -np.sin(c)
    T[..., 1, 0] = np.sin(c)
    T[..., 1, 1] = np.cos(c)
    idx = np.arange(2, n_links + 2)
    T[..., idx, idx] = 1.0
    return T


def body_frame_resistance(alpha: npt.ArrayLike, lengths: npt.ArrayLike,
                          model: RFT | SlenderBody, cargo: Cargo | None = None) -> np.ndarray:
    """Resistance in the frame of link 1 as a function of the joint angles only.

    Parameters
    ----------
    alpha : (..., N-1) array
        Joint angles ``theta_{i+1} - theta_i`` [rad].
    lengths : (N,) array [m]
    model : RFT or SlenderBody
    cargo : Cargo, optional
        A sphere at one end (as :func:`chain_resistance`; it turns with its link, so the
        body-frame resistance still depends on the joint angles only).

    Returns
    -------
    (..., N+2, N+2) array
        ``R_body(alpha) = R(theta)`` at ``theta_1 = 0``; the world-frame resistance at any
        ``theta_1`` is ``to_world(R_body, theta_1)``.
    """
    L = _check_lengths(lengths)
    al = as_float_array("alpha", alpha)
    if al.ndim == 0:
        al = al[None]
    require_finite("alpha", al)
    if al.shape[-1] != L.size - 1:
        raise ValueError(f"alpha must have N-1 = {L.size - 1} joint angles along its last axis, "
                         f"got shape {al.shape}")
    th = np.concatenate([np.zeros((*al.shape[:-1], 1)), np.cumsum(al, axis=-1)], axis=-1)
    return chain_resistance(th, L, model, cargo)


def to_world(R_body: npt.ArrayLike, theta1: npt.ArrayLike) -> np.ndarray:
    """``T(theta_1) R_body T(theta_1)^T``: a body-frame resistance ``(..., N+2, N+2)`` in the
    world frame for the absolute angle ``theta_1`` [rad] of link 1 (shapes broadcast)."""
    Rb = np.asarray(R_body, dtype=float)
    T = rotation_transform(theta1, Rb.shape[-1] - 2)
    return T @ Rb @ np.swapaxes(T, -1, -2)


def joint_spring_torques(theta: npt.ArrayLike, stiffness: npt.ArrayLike,
                         rest: npt.ArrayLike = 0.0) -> np.ndarray:
    """Generalised forces ``-dU/dtheta`` of the joint springs ``U = sum_j k_j/2 (theta_{j+1} -
    theta_j - rest_j)^2``.

    Parameters
    ----------
    theta : (..., N) array [rad]
    stiffness : float or (N-1,) array [N m / rad], >= 0
    rest : float or (N-1,) array [rad]

    Returns
    -------
    (..., N) array [N m]
    """
    th = as_float_array("theta", theta, ndim_min=1)
    require_finite("theta", th)
    k = np.broadcast_to(require_range("stiffness", stiffness, ge=0.0, finite=True),
                        th.shape[-1] - 1)
    r = np.broadcast_to(require_range("rest", rest, finite=True), th.shape[-1] - 1)
    tq = k * (np.diff(th, axis=-1) - r)  # spring torque of each joint
    out = np.zeros(th.shape)
    out[..., :-1] += tq
    out[..., 1:] -= tq
    return out


def chain_velocity(theta: npt.ArrayLike, lengths: npt.ArrayLike, torques: npt.ArrayLike,
                   model: RFT | SlenderBody, cargo: Cargo | None = None) -> np.ndarray:
    """Generalised velocity ``q_dot = R^{-1} Q`` for given torques on the links.

    Parameters
    ----------
    theta : (..., N) array
        Absolute link angles [rad].
    lengths : (N,) array [m]
    torques : (..., N) array
        Generalised forces [N m] conjugate to the angles: the external couple on each link
        (e.g. magnetic, ``V (M x B)_z``) plus any spring terms (:func:`joint_spring_torques`);
        the net external force is zero.
    model : RFT or SlenderBody
    cargo : Cargo, optional
        A sphere at one end (a magnetised one: add its couple to its link's torque).

    Returns
    -------
    (..., N+2) array
        ``(x_dot [m/s], y_dot [m/s], theta_dot_1..N [rad/s])``.
    """
    R = chain_resistance(theta, lengths, model, cargo)
    n = R.shape[-1] - 2
    tq = _check_theta(torques, n, "torques")
    Q = np.zeros(np.broadcast_shapes(R.shape[:-1], (*tq.shape[:-1], n + 2)))
    Q[..., 2:] = tq
    return np.linalg.solve(R, Q[..., None])[..., 0]


def kinematic_velocity(theta: npt.ArrayLike, alpha_dot: npt.ArrayLike, lengths: npt.ArrayLike,
                       model: RFT | SlenderBody, cargo: Cargo | None = None) -> np.ndarray:
    """Body motion for prescribed joint rates (internally actuated chain, force- and torque-free).

    The shape rates ``alpha_dot = d/dt (theta_{i+1} - theta_i)`` are imposed; the rigid motion
    ``xi = (p1_dot, theta_dot_1)`` follows from zero net force and torque,
    ``A^T R (A xi + b) = 0`` with ``A`` the rigid-motion columns and ``b = (0, 0, 0,
    cumsum(alpha_dot))``.

    Parameters
    ----------
    theta : (N,) array [rad]
    alpha_dot : (N-1,) array [rad/s]
    lengths : (N,) array [m]
    model : RFT or SlenderBody
    cargo : Cargo, optional
        A sphere at one end (as :func:`chain_resistance`).

    Returns
    -------
    (N+2,) array
        ``q_dot`` in the world frame.
    """
    L = _check_lengths(lengths)
    th = _check_theta(theta, L.size)
    ad = as_float_array("alpha_dot", alpha_dot, ndim_min=1)
    require_finite("alpha_dot", ad)
    if ad.shape != (L.size - 1,) or th.ndim != 1:
        raise ValueError(f"kinematic_velocity takes one configuration: theta (N,) and alpha_dot "
                         f"(N-1,) = ({L.size - 1},), got shapes {th.shape} and {ad.shape}")
    R = chain_resistance(th, L, model, cargo)
    n = L.size
    A = np.zeros((n + 2, 3))
    A[0, 0] = A[1, 1] = 1.0
    A[2:, 2] = 1.0
    b = np.zeros(n + 2)
    b[3:] = np.cumsum(ad)
    xi = cho_solve(cho_factor(A.T @ R @ A), -(A.T @ (R @ b)))
    return A @ xi + b


def panel_forces(theta: npt.ArrayLike, lengths: npt.ArrayLike, velocity: npt.ArrayLike,
                 model: SlenderBody) -> np.ndarray:
    """Force density on the fluid [N/m] on each panel for a generalised velocity.

    Parameters
    ----------
    theta : (N,) array [rad]
    lengths : (N,) array [m]
    velocity : (N+2,) array
        ``z = (p1_dot, theta_dot)``.
    model : SlenderBody

    Returns
    -------
    (N, P, 3) array
        ``F_k`` per link and panel (the z-component is the wall's normal force; zero in free
        space). Their sum weighted by the panel lengths is the force on the fluid.
    """
    if not isinstance(model, SlenderBody):
        raise ValueError(f"model must be a SlenderBody, got {type(model).__name__}")
    L = _check_lengths(lengths)
    th = _check_theta(theta, L.size)
    z = as_float_array("velocity", velocity)
    if th.ndim != 1 or z.shape != (L.size + 2,):
        raise ValueError(f"theta must be (N,) and velocity (N+2,) = ({L.size + 2},), got "
                         f"{th.shape} and {z.shape}")
    M, B, _ = _slender_matrices(th, L, model)
    F = cho_solve((_cholesky(M), True), B @ z)
    dim = 3 if model.wall is not None else 2
    out = np.zeros((L.size, model.points_per_link, 3))
    out[..., :dim] = F.reshape(L.size, model.points_per_link, dim)
    return out
