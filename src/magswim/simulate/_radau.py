"""A compiled stiff integrator: the 3-stage Radau IIA method of order 5 (numba, plain arrays).

The implicit Runge-Kutta method of E. Hairer & G. Wanner, *Solving Ordinary Differential
Equations II* (2nd ed., Springer 1996), sec. IV.8, organised as their code ``RADAU5``, written
for the swimmer's system ``q_dot = f(t, q)`` (:func:`magswim.simulate.kernels.solve`'s right-hand
side) and integrating through the same *stops* as :func:`magswim.simulate._core.rk_drive`:

* **Method.** Collocation at the Radau IIA nodes ``c = ((4 - sqrt 6)/10, (4 + sqrt 6)/10, 1)``;
  the stage increments ``Z = (Y_i - y)`` solve ``Z = h (A x I) F(Z)``; the new state is
  ``y + Z_3`` (stiffly accurate, L-stable). :func:`tableau` derives ``A`` from the collocation
  conditions and the transformation below from the eigen-decomposition of ``A^-1`` (one real
  eigenvalue ``gamma``, one complex pair ``alpha +- i beta``); the tests check them against the
  closed forms of Hairer & Wanner.
* **Newton.** Simplified Newton iterations on ``W = (T^-1 x I) Z``, which decouple into one real
  system ``(gamma/h - J) dW_1 = r_1`` and one complex system ``((alpha - i beta)/h - J)
  (dW_2 + i dW_3) = r_2 + i r_3``; both LU factorisations are kept while ``J`` and ``h`` are
  (Hairer's rules, settings of :func:`controls`: a step ratio in ``[1, keep]`` keeps the step
  and the factorisations; ``J`` is recomputed after an accepted step only when the Newton
  contraction exceeded ``thet``, and after a Newton failure with an old ``J``). Convergence
  test, contraction estimate and the predicted-divergence step reduction as in ``RADAU5``; the
  starting guess extrapolates the last step's collocation polynomial. From a zero guess (the
  first step, after a switch) at least three iterations are made: the first correction is the
  whole increment, and a contraction estimated from it lets a tolerance-sized Newton error
  through.
* **Structure.** The right-hand side depends on ``t`` and the angles only, so ``J`` is stored as
  its ``(N+2, N)`` angle columns, the Newton iterations run on the ``N`` angles (``N x N``
  factorisations), and ``x, y`` are not iterated at all. After convergence their stage
  increments follow from the collocation equations through the swimmer's force balance,
  ``x_dot = C(theta) theta_dot`` (:func:`connection_apply`, the connection of
  :func:`magswim.model.connection`): ``Z_xy = h A (C(Y) K)`` with the angles' stage derivatives
  ``K = (h A)^-1 Z_theta``. The plain quadrature ``h A F_xy(Y)`` would multiply the stiff modes'
  leftover Newton error by ``h |lambda|`` (``F_xy`` depends on the angles through the
  stiffness), and iterating ``x, y`` with the angles confuses the contraction estimate the same
  way. The error estimate's ``x, y`` follow from its angles through ``C`` too (:func:`_estimate`;
  a back-substitution with ``J_xy`` of an older Jacobian makes the step size collapse).
* **Error estimate.** Hairer's embedded 3rd-order estimate filtered through the real matrix,
  ``err = (gamma/h - J)^-1 (f(t, y) + (d_1 Z_1 + d_2 Z_2 + d_3 Z_3)/h)`` over the whole state,
  with the second solve (``f`` at ``y + err``) for stiff components after a rejected (or the
  first) step. The tolerances are mapped as in ``RADAU5`` (``rtol' = 0.1 rtol**(2/3)``,
  ``atol' = atol rtol' / rtol``) so that the requested ``rtol`` is about the error achieved.
* **Step control.** ``h_new = h / max(1/fac_max, min(1/fac_min, err**(1/4) / fac))`` with the
  safety factor ``fac`` lowered after many Newton iterations, and (``pred``) the predictive
  controller of Gustafsson (Hairer & Wanner IV.8, eq. 8.25), the smaller of the two steps.
  The starting step is :mod:`._core`'s heuristic for an order-3 estimate.
* **Jacobian and linear solves.** The Newton matrices ``sigma - J`` (``sigma = gamma/h`` and
  ``(alpha - i beta)/h``) are solved through the chain's structure, in O(N) (default):
  :func:`chain_linearise` linearises the quasi-static balance in the angles at ``(t, y)``
  (exactly: the links' resistances turning with their angles, the moment arms of the joint
  forces, the magnetic torques' derivatives, the joints' transport and the springs), and with
  ``delta = (w_hat + r) / sigma`` the system ``(sigma - J) delta = r`` becomes that
  balance for the rate perturbations ``w_hat`` with the springs acting as joint dampers ``k /
  sigma`` and the link terms as extra resistances. A tip-to-base articulated sweep of 3x3
  matrices factorises it (:func:`chain_factor`, one per shift) and two O(N) sweeps solve it
  (:func:`chain_solve`). The Jacobian is the exact one, not an approximation: its solves equal
  the dense ones of the complex-step Jacobian to 1e-12 (tests). Being cheap, the Jacobian is
  recomputed after a step whose Newton contraction exceeded 0.01 and the factorisations
  renewed for step ratios beyond 1.2 (``RADAU5``'s rules). ``controls(dense=True)`` takes the
  dense path instead: the complex step (Squire & Trapp 1998) through the model's own kernel
  :func:`magswim.model.kernels.rhs_into` (compiled for complex angles), ``J[:, k] = Im f(theta +
  i 1e-30 e_k) / 1e-30``, N complex sweeps (O(N^2)), and LU factorisations with partial
  pivoting (O(N^3), stored transposed so that the solves are contiguous ``axpy`` loops).
* **Cost.** Chain path: a Jacobian, a factorisation pair and a Newton iteration (3 sweeps and
  two solves) are all O(N). Dense path: O(N^2), O(N^3) and O(N^2).
* **Stops and switches** as :func:`magswim.simulate._core.rk_drive`: steps end exactly on every
  stop (:func:`magswim.simulate._core.clip_step`); at a switch the stages with ``c = 1`` of the
  step ending there are evaluated at ``nextafter(t_stop, -inf)``
  (:func:`magswim.simulate._core.stage_time`), and nothing that assumes smoothness crosses it:
  the Newton starting guess restarts from zero, the Jacobian and the factorisations are
  recomputed, and the predictive controller and the Newton contraction estimate restart.

Entry points: :func:`radau_solve` (one swimmer) and :func:`radau_solve_batch` (``prange``).
Compilation follows :mod:`magswim._jit` (``KERNEL`` entries; the LU helpers and the chain's
factorisation and solve are compiled once for real and once for complex shifts, the kernel's
right-hand side once for complex angles).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .._jit import KERNEL, PARALLEL
from ..fields.kernels import eval_field
from ..model.kernels import ROW_K, ROW_L, ROW_MUN, ROW_MUT, ROW_XIN, ROW_XIT, rhs_into
from ._core import (
    STATUS_MAX_STEPS,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_STEP_TOO_SMALL,
    clip_step,
    probe_step,
    stage_time,
    starting_step,
)
from .kernels import swimmer_rhs_call, swimmer_system

__all__ = ["CB_SIZE", "CF_SIZE", "CSTEP", "RC_DENSE", "RC_FAC_MAX", "RC_FAC_MIN", "RC_FNEWT",
           "RC_KEEP", "RC_NIT", "RC_PRED", "RC_SAFETY", "RC_SIZE", "RC_THET", "STATUS_MAX_STEPS",
           "STATUS_NONFINITE", "STATUS_OK", "STATUS_SINGULAR", "STATUS_STEP_TOO_SMALL",
           "chain_factor", "chain_linearise", "chain_solve", "connection_apply", "controls",
           "jac_cs",
           "lu_factor", "lu_solve_t", "radau_solve", "radau_solve_batch", "tableau"]

STATUS_SINGULAR = 4
"""Status: the Newton matrix was exactly singular five times in a row (halving the step)."""

CSTEP = 1e-30
"""The complex step of the Jacobian (any value far below ``sqrt(eps)`` gives the same)."""

UROUND = 1e-16

# ------------------------------------------------------------------------------ controls
RC_THET, RC_SAFETY, RC_FAC_MIN, RC_FAC_MAX, RC_PRED, RC_NIT, RC_KEEP, RC_FNEWT, RC_DENSE = range(9)
RC_SIZE = 9


def controls(thet: float | None = None, safety: float = 0.9, fac_min: float = 0.2,
             fac_max: float = 8.0, pred: bool = True, nit: int = 7, keep: float | None = None,
             fnewt: float = 0.0, dense: bool = False) -> np.ndarray:
    """The controller's settings as the packed array the kernels read, ``(RC_SIZE,)`` float.

    Parameters
    ----------
    thet : float, optional
        Recompute the Jacobian after an accepted step whose Newton contraction rate exceeded
        ``thet`` (``RADAU5``'s ``WORK(3)``, 0.001 there; Hairer recommends 0.1 "when Jacobian
        evaluations are costly"). Default 0.01 for the chain's O(N) solve and 0.3 for the dense
        one (a dense Jacobian costs N complex right-hand sides and forces two O(N^3)
        factorisations): the fastest of the values tried (0.001 to 0.3) on elastic filaments of
        10 to 200 links.
    safety : float
        Safety factor of the step-size controller.
    fac_min, fac_max : float
        Bounds of the step ratio ``h_new / h``.
    pred : bool
        Gustafsson's predictive controller (else the classical one).
    nit : int
        Newton iterations allowed per step.
    keep : float, optional
        Keep the step (and the factorisations) when the controller asks for a ratio in
        ``[1, keep]`` and the Jacobian is kept (``RADAU5``'s ``QUOT2``, 1.2 there). Default 1.2
        for the chain's solve, 2.0 for the dense one (whose factorisations cost more).
    fnewt : float
        The Newton iterations stop when their predicted remaining error is below ``fnewt`` (in
        units of the internal tolerances; ``RADAU5``'s ``WORK(4)``); 0 takes ``RADAU5``'s
        default ``max(10 eps / rtol', min(0.03, sqrt(rtol')))``. Smaller is slower and safer.
    dense : bool
        Solve the Newton systems with the dense complex-step Jacobian and LU factors
        (:func:`jac_cs`, :func:`lu_factor`; O(N^2) and O(N^3)) instead of the chain's O(N)
        linearised balance (:func:`chain_linearise`, :func:`chain_factor`, :func:`chain_solve`).
        Both Jacobians are exact: the steps are the same, to rounding.
    """
    if thet is None:
        thet = 0.3 if dense else 0.01
    if keep is None:
        keep = 2.0 if dense else 1.2
    c = np.empty(RC_SIZE)
    c[RC_THET] = thet
    c[RC_SAFETY] = safety
    c[RC_FAC_MIN] = fac_min
    c[RC_FAC_MAX] = fac_max
    c[RC_PRED] = 1.0 if pred else 0.0
    c[RC_NIT] = nit
    c[RC_KEEP] = keep
    c[RC_FNEWT] = fnewt
    c[RC_DENSE] = 1.0 if dense else 0.0
    return c


# ------------------------------------------------------------------------------ the method
def tableau() -> dict:
    """Radau IIA (3 stages, order 5) and its transformation, derived in double precision.

    The nodes are the zeros of ``x**2 (x - 1)**3``'s second derivative; ``A`` solves the
    collocation conditions ``sum_j a_ij c_j**(k-1) = c_i**k / k`` (``k = 1..3``); ``b`` is
    ``A``'s last row. ``T`` has the eigenvector of ``A^-1``'s real eigenvalue ``gamma`` and the
    real and imaginary parts of that of ``alpha + i beta`` as columns, scaled so that the last
    row is ``(1, 1, 0)``; then ``T^-1 A^-1 T = [[gamma, 0, 0], [0, alpha, beta], [0, -beta,
    alpha]]``. The embedded 3rd-order formula ``y0 + h (gamma0 f(t0, y0) + sum_i bh_i f(Y_i))``
    (``gamma0 = 1 / gamma``) takes ``bh`` from the order conditions ``sum bh = 1 - gamma0``,
    ``sum bh c = 1/2``, ``sum bh c**2 = 1/3``, and the error weights on the increments are
    ``dd = gamma (bh - b)^T A^-1``.

    Returns
    -------
    dict with ``c (3,)``, ``a (3, 3)``, ``b (3,)``, ``t (3, 3)``, ``ti (3, 3)``, ``gamma``,
    ``alpha``, ``beta`` (floats), ``lam (3, 3)`` (``T^-1 A^-1 T``), ``dd (3,)``.
    """
    s6 = math.sqrt(6.0)
    c = np.array([(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0])
    v = np.vander(c, 3, increasing=True)  # v[j, k] = c_j**k
    rhs = np.array([[ci ** (k + 1) / (k + 1) for k in range(3)] for ci in c])
    a = np.linalg.solve(v.T, rhs.T).T  # a @ v = rhs
    b = a[2].copy()
    ainv = np.linalg.inv(a)
    w, vec = np.linalg.eig(ainv)
    ir = int(np.argmin(np.abs(w.imag)))
    ic = int(np.argmax(w.imag))
    vr = np.real(vec[:, ir])
    vc = vec[:, ic] / vec[2, ic]  # last entry 1 + 0i
    t = np.stack([vr / vr[2], vc.real, vc.imag], axis=1)
    t[2] = (1.0, 1.0, 0.0)  # so they are, to rounding
    ti = np.linalg.inv(t)
    lam = ti @ ainv @ t
    gamma = float(lam[0, 0])
    alpha = float(0.5 * (lam[1, 1] + lam[2, 2]))
    beta = float(0.5 * (lam[1, 2] - lam[2, 1]))
    bh = np.linalg.solve(v.T, np.array([1.0 - 1.0 / gamma, 0.5, 1.0 / 3.0]))
    dd = gamma * ((bh - b) @ ainv)
    return {"c": c, "a": a, "b": b, "t": t, "ti": ti, "gamma": gamma, "alpha": alpha,
            "beta": beta, "lam": lam, "dd": dd}


_TB = tableau()
C1, C2 = float(_TB["c"][0]), float(_TB["c"][1])
GAM, ALP, BET = _TB["gamma"], _TB["alpha"], _TB["beta"]
(T11, T12, T13), (T21, T22, T23), (T31, T32, T33) = (tuple(float(x) for x in r)
                                                     for r in _TB["t"])
(TI11, TI12, TI13), (TI21, TI22, TI23), (TI31, TI32, TI33) = (tuple(float(x) for x in r)
                                                              for r in _TB["ti"])
(A11, A12, A13), (A21, A22, A23), (A31, A32, A33) = (tuple(float(x) for x in r)
                                                     for r in _TB["a"])
AI = np.linalg.inv(_TB["a"])  # read as a compile-time constant
DD1, DD2, DD3 = (float(x) for x in _TB["dd"])
# the extrapolation polynomial's nodes (relative to the end of the step, in units of the step)
C1M1, C2M1, C1MC2 = C1 - 1.0, C2 - 1.0, C1 - C2


# ------------------------------------------------------------------------------ linear algebra
@njit(**KERNEL)
def lu_factor(a, piv):
    """LU factorisation with partial pivoting, in place: ``P a = L U`` (``L`` unit lower, below
    the diagonal; ``U`` on and above it). ``a (n, n)`` float or complex, ``piv (n,)`` int64
    receives the row swapped with row ``k`` at step ``k``. Returns 0, or ``k + 1`` when column
    ``k`` has no nonzero pivot (singular)."""
    n = a.shape[0]
    for k in range(n):
        p = k
        amax = abs(a[k, k].real) + abs(a[k, k].imag)
        for i in range(k + 1, n):
            v = abs(a[i, k].real) + abs(a[i, k].imag)
            if v > amax:
                amax = v
                p = i
        piv[k] = p
        if amax == 0.0:
            return k + 1
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            m = a[i, k] * inv
            a[i, k] = m
            for j in range(k + 1, n):
                a[i, j] -= m * a[k, j]
    return 0


@njit(**KERNEL)
def lu_solve_t(lu, piv, x):
    """Solve ``a x = r`` in place (``x (n,)`` holds ``r`` on entry) from the factors of the
    *transpose*, ``lu, piv = lu_factor(a.T)`` (``P a^T = L U``, so ``a = U^T L^T P``).

    Both triangular solves then run down rows of ``lu`` (contiguous ``axpy`` updates, which
    vectorise without reassociation; the row-oriented solve is a chain of dot products). The
    pivoting is by columns of ``a`` (as stable as by rows of ``a^T``).
    """
    n = lu.shape[0]
    for j in range(n):
        yj = x[j] / lu[j, j]
        x[j] = yj
        for i in range(j + 1, n):
            x[i] -= lu[j, i] * yj
    for j in range(n - 1, -1, -1):
        zj = x[j]
        for i in range(j):
            x[i] -= lu[j, i] * zj
    for k in range(n - 1, -1, -1):
        p = piv[k]
        if p != k:
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp


@njit(**KERNEL)
def _factor(jac, fac1, facc, e1, p1, e2, p2):
    """The angle blocks of ``fac1 - J`` (real) and ``facc - J`` (complex), transposed and
    factorised (for :func:`lu_solve_t`); 0, or nonzero when one is singular."""
    n = e1.shape[0]
    for i in range(n):
        for j in range(n):
            e1[j, i] = -jac[2 + i, j]
            e2[j, i] = -jac[2 + i, j]
        e1[i, i] += fac1
        e2[i, i] += facc
    s1 = lu_factor(e1, p1)
    s2 = lu_factor(e2, p2)
    return s1 + s2


@njit(**KERNEL)
def _estimate(dense, e1, p1, fr, sr, hs, par, y, D, v, xt):
    """The error estimate ``v <- (gamma/h - J)^-1 v`` for the whole state (``v (N+2,)`` holds
    ``f + D`` on entry, ``D = (d_1 Z_1 + d_2 Z_2 + d_3 Z_3) / h``): the angles by the real
    factors, ``x, y`` through the force balance, ``v_xy = C(y) (v_theta - h D_theta / gamma) +
    h D_xy / gamma`` (``xt (N,)`` scratch).

    This is the back-substitution ``v_xy = (r_xy + J_xy v_theta) h / gamma`` with ``J_xy
    v_theta = C J_theta v_theta`` (up to ``dC/dtheta``, which does not carry the stiffness) and
    ``f_xy = C f_theta``. Written with ``J_xy`` itself, a Jacobian a few steps old, the stiff
    modes' off-equilibrium part of ``f`` (their tolerance-level error times ``lambda``) leaks
    into ``v_xy`` multiplied by ``h |lambda|`` and the staleness of ``J_xy``, and the step size
    collapses; with ``C`` at the current angles it cancels.
    """
    n = xt.shape[0]
    if dense:
        lu_solve_t(e1, p1, v[2:])
    else:
        chain_solve(fr, v[2:], sr)
    for j in range(n):
        xt[j] = v[2 + j] - D[2 + j] * hs / GAM
    vx, vy = connection_apply(y, par, xt)
    v[0] = vx + D[0] * hs / GAM
    v[1] = vy + D[1] * hs / GAM


@njit(**KERNEL)
def _solve_angles(dense, e1, p1, e2, p2, fr, fc, sr, sc, R, xc):
    """The Newton corrections of the angles, in place on ``R (3, N+2)`` (rows: the transformed
    stages; columns ``2..``): ``R[0] <- (fac1 - J)^-1 R[0]`` and ``R[1] + i R[2] <- (facc -
    J)^-1 (R[1] + i R[2])`` on the angle block (``xc (N,)`` complex scratch), by the dense
    factors (``e1, p1, e2, p2``) or the chain's (``fr, fc``; ``sr, sc`` scratch)."""
    n = xc.shape[0]
    if dense:
        lu_solve_t(e1, p1, R[0, 2:])
    else:
        chain_solve(fr, R[0, 2:], sr)
    for j in range(n):
        xc[j] = R[1, 2 + j] + 1j * R[2, 2 + j]
    if dense:
        lu_solve_t(e2, p2, xc)
    else:
        chain_solve(fc, xc, sc)
    for j in range(n):
        R[1, 2 + j] = xc[j].real
        R[2, 2 + j] = xc[j].imag


@njit(**KERNEL)
def _stages(sys, t, hs, last, sw, t_target, y, Z, yt, F):
    """``F[k] = f(t_k, y + Z[k])`` at the three nodes (the last one on the old side of a switch
    that ends the step, :func:`magswim.simulate._core.stage_time`)."""
    n = y.shape[0]
    for k in range(3):
        for i in range(n):
            yt[i] = y[i] + Z[k, i]
        swimmer_rhs_call(sys, stage_time(t, hs, (C1, C2, 1.0)[k], last, sw, t_target), yt, F[k])


@njit(**KERNEL)
def _residual(F, W, hs, R):
    """The transformed Newton right-hand sides of the angles, ``R = (T^-1 x I) F - h^-1
    (Lambda x I) W`` (``R, F, W (3, N+2)``, angle columns only)."""
    ih = 1.0 / hs
    for i in range(2, F.shape[1]):
        a1 = TI11 * F[0, i] + TI12 * F[1, i] + TI13 * F[2, i]
        a2 = TI21 * F[0, i] + TI22 * F[1, i] + TI23 * F[2, i]
        a3 = TI31 * F[0, i] + TI32 * F[1, i] + TI33 * F[2, i]
        R[0, i] = a1 - GAM * ih * W[0, i]
        R[1, i] = a2 - (ALP * W[1, i] + BET * W[2, i]) * ih
        R[2, i] = a3 - (ALP * W[2, i] - BET * W[1, i]) * ih


@njit(**KERNEL)
def _update(W, Z, R):
    """Apply the Newton correction ``R`` (transformed, angle columns): ``W += R``, ``R <- (T x
    I) R`` (the correction of the stage increments) and ``Z += R``."""
    for i in range(2, W.shape[1]):
        W[0, i] += R[0, i]
        W[1, i] += R[1, i]
        W[2, i] += R[2, i]
        d1 = T11 * R[0, i] + T12 * R[1, i] + T13 * R[2, i]
        d2 = T21 * R[0, i] + T22 * R[1, i] + T23 * R[2, i]
        d3 = T31 * R[0, i] + T32 * R[1, i] + T33 * R[2, i]
        R[0, i] = d1
        R[1, i] = d2
        R[2, i] = d3
        Z[0, i] += d1
        Z[1, i] += d2
        Z[2, i] += d3


@njit(**KERNEL)
def connection_apply(y, par, w):
    """The reference point's velocity ``p_dot = C(theta) w`` [m/s] for angle rates ``w (N,)``
    [rad/s] at the angles ``y[2:]``: the swimmer's total force balance alone (it is free and
    force-free; the field exerts torques only), O(N).

    Resistive force theory as :func:`magswim.model.connection`: with ``v_j = p_dot + sum_{i<j}
    L_i n_i w_i`` the velocity of joint ``j``, ``sum_j [R_j v_j + xi_n,j L_j^2/2 n_j w_j] = 0``
    (``R_j = L_j (xi_t,j t_j t_j^T + xi_n,j n_j n_j^T)``). Returns ``(vx, vy)``.
    """
    n = w.shape[0]
    s00 = 0.0
    s01 = 0.0
    s11 = 0.0
    fx = 0.0
    fy = 0.0
    for i in range(n - 1, -1, -1):
        L = par[ROW_L, i]
        xt = par[ROW_XIT, i] * L
        xn = par[ROW_XIN, i] * L
        c = math.cos(y[2 + i])
        s = math.sin(y[2 + i])
        # the force of the rate w_i: on link i itself and, through the joint, on links > i
        ax = 0.5 * xn * L * (-s) + L * (s00 * (-s) + s01 * c)
        ay = 0.5 * xn * L * c + L * (s01 * (-s) + s11 * c)
        fx += ax * w[i]
        fy += ay * w[i]
        s00 += xt * c * c + xn * s * s
        s01 += (xt - xn) * c * s
        s11 += xt * s * s + xn * c * c
    det = s00 * s11 - s01 * s01
    return -(s11 * fx - s01 * fy) / det, -(s00 * fy - s01 * fx) / det


# ------------------------------------------------------------------------- the chain's Newton solve
# Per-link quantities of the linearised balance at the Jacobian's point (columns of ``base``)
(CB_R00, CB_R01, CB_R11, CB_RW0, CB_RW1, CB_RWW, CB_M0, CB_M1, CB_M2, CB_G0, CB_G1, CB_XS,
 CB_XC, CB_K, CB_VX, CB_VY) = range(16)
CB_SIZE = 16
# ... and of its factorisation for one shift sigma (columns of ``fac``; link 0 keeps the inverse
# of the whole body's 3x3 matrix in CF_AB.. and 1 / sigma in CF_D)
(CF_AB, CF_AC, CF_AR, CF_ID, CF_D, CF_X0, CF_X1, CF_M0, CF_M1, CF_M2, CF_G0, CF_G1, CF_XS,
 CF_XC) = (0, 9, 12, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25)
CF_SIZE = 26


@njit(**KERNEL)
def chain_linearise(y, f, par, bx, by, base):
    """The chain's balance linearised in the angles at the state ``y (N+2,)`` with rates ``f =
    q_dot(t, y) (N+2,)`` and field ``(bx, by)`` [T]: per-link terms ``base (N, CB_SIZE)`` from
    which :func:`chain_factor` and :func:`chain_solve` solve ``(sigma - J) delta = r`` for the
    *exact* angle Jacobian ``J = d theta_dot / d theta`` in O(N). Returns 0, or 1 when a term is
    not finite.

    The balance of link ``j`` about its proximal joint ``p_j``, with ``nu_j = (v_j, w_j)`` its
    motion there and ``Phi_j`` the wrench its parent applies through the joint, is ``R_j nu_j =
    tau_j e_3 + Phi_j - X_{j+1}^T Phi_{j+1}`` (``R_j`` the RFT resistance, ``tau_j`` the
    magnetic and spring torques, ``X_{j+1}`` the rigid transport to ``p_{j+1}``), with ``nu_{j+1}
    = X_{j+1} nu_j + e_3 s_{j+1}`` and the joint passing force only. Perturbing the angles by
    ``delta`` changes, link by link, ``R_j``'s orientation (``-R_j' nu_j delta_j``), the moment
    arm of the distal joint's force (``L_j (t_j . F_{j+1}) delta_j``), the magnetic torque
    (``d tau_j / d theta_j delta_j``), the transport ``X_{j+1}`` (``-L_j w_j t_j delta_j``) and
    the springs (``k (delta_{j+1} - delta_j)``, a torque on the joint's relative angle). These
    are the columns: ``R_j`` (``CB_R00..CB_RWW``), ``m_j`` (``CB_M0..2``, the link's own terms),
    ``g_j`` (``CB_G0, CB_G1``, the transport's), ``X_j``'s arm ``L_{j-1} n_{j-1}`` (``CB_XS,
    CB_XC``), the spring ``k_{j-1}`` (``CB_K``) and the joint velocity ``v_j`` (``CB_VX, CB_VY``).
    """
    n = f.shape[0] - 2
    # joint velocities (forward), then the forces through the joints (backward)
    vx = f[0]
    vy = f[1]
    for j in range(n):
        if j > 0:
            L = par[ROW_L, j - 1]
            w = f[1 + j]
            vx -= L * w * math.sin(y[1 + j])
            vy += L * w * math.cos(y[1 + j])
        base[j, CB_VX] = vx
        base[j, CB_VY] = vy
    fx = 0.0  # force of link j on link j + 1 (zero beyond the tip)
    fy = 0.0
    for j in range(n - 1, -1, -1):
        L = par[ROW_L, j]
        xt = par[ROW_XIT, j] * L
        xn = par[ROW_XIN, j] * L
        c = math.cos(y[2 + j])
        s = math.sin(y[2 + j])
        w = f[2 + j]
        vx = base[j, CB_VX]
        vy = base[j, CB_VY]
        r00 = xt * c * c + xn * s * s
        r01 = (xt - xn) * c * s
        r11 = xt * s * s + xn * c * c
        rw0 = -0.5 * xn * L * s
        rw1 = 0.5 * xn * L * c
        base[j, CB_R00] = r00
        base[j, CB_R01] = r01
        base[j, CB_R11] = r11
        base[j, CB_RW0] = rw0
        base[j, CB_RW1] = rw1
        base[j, CB_RWW] = xn * L * L * (1.0 / 3.0)
        # R_j' nu_j: R_ff' = (xt - xn) (n t^T + t n^T), rfw' = -xn L/2 t
        q = xt - xn
        d00 = -2.0 * q * c * s
        d01 = q * (c * c - s * s)
        d11 = 2.0 * q * c * s
        rt0 = -0.5 * xn * L * c
        rt1 = -0.5 * xn * L * s
        mt = par[ROW_MUT, j]
        mn = par[ROW_MUN, j]
        dtau = (-mt * c + mn * s) * bx + (-mt * s - mn * c) * by
        base[j, CB_M0] = -(d00 * vx + d01 * vy + rt0 * w)
        base[j, CB_M1] = -(d01 * vx + d11 * vy + rt1 * w)
        base[j, CB_M2] = -(rt0 * vx + rt1 * vy) + L * (c * fx + s * fy) + dtau
        # the force through joint j: the distal one plus link j's own drag
        fx += r00 * vx + r01 * vy + rw0 * w
        fy += r01 * vx + r11 * vy + rw1 * w
        if j > 0:
            Lp = par[ROW_L, j - 1]
            cp = math.cos(y[1 + j])
            sp = math.sin(y[1 + j])
            wp = f[1 + j]
            base[j, CB_G0] = -Lp * wp * cp
            base[j, CB_G1] = -Lp * wp * sp
            base[j, CB_XS] = -Lp * sp
            base[j, CB_XC] = Lp * cp
            base[j, CB_K] = par[ROW_K, j - 1]
        else:
            base[j, CB_G0] = 0.0
            base[j, CB_G1] = 0.0
            base[j, CB_XS] = 0.0
            base[j, CB_XC] = 0.0
            base[j, CB_K] = 0.0
    for j in range(n):
        for k in range(CB_SIZE):
            if not math.isfinite(base[j, k]):
                return 1
    return 0


@njit(**KERNEL)
def chain_factor(base, sig, fac):
    """Factorise ``sigma - J`` (``sig`` real or complex, ``fac (N, CF_SIZE)`` of its type) from
    :func:`chain_linearise`'s ``base``: a tip-to-base articulated sweep of 3x3 matrices, O(N).
    Returns 0, or ``j + 1`` when the pivot of joint ``j`` (or the whole body's matrix) is zero.

    With ``delta = (w_hat + r) / sigma`` the Newton system is the linearised balance for the
    rate perturbations ``w_hat`` in which the link's own terms act like a rotational resistance
    ``R~_j = R_j - m_j e_3^T / sigma``, the transport's like ``X~_j = X_j + g_j e_3^T / sigma``
    and the springs like joint dampers ``d_j = k_{j-1} / sigma``. The sub-chain from link ``j``
    needs the wrench ``A_j nu_j + beta_j`` at its joint, ``A_j = R~_j + X_{j+1}^T Abar_{j+1}
    X~_{j+1}``; eliminating the joint rate, ``Abar_j = A_j - A_j e_3 e_3^T A_j / D_j`` with the
    pivot ``D_j = e_3^T A_j e_3 + d_j``; the free base solves ``A_0 nu_0 = -beta_0``.
    """
    n = base.shape[0]
    isg = 1.0 / sig
    # X_{j+1}^T Abar_{j+1} X~_{j+1} of the child, carried to its parent
    q00 = q01 = q02 = q10 = q11 = q12 = q20 = q21 = q22 = 0.0 * isg
    for j in range(n - 1, -1, -1):
        m0 = base[j, CB_M0] * isg
        m1 = base[j, CB_M1] * isg
        m2 = base[j, CB_M2] * isg
        fac[j, CF_M0] = m0
        fac[j, CF_M1] = m1
        fac[j, CF_M2] = m2
        rw0 = base[j, CB_RW0]
        rw1 = base[j, CB_RW1]
        a00 = base[j, CB_R00] + q00
        a01 = base[j, CB_R01] + q01
        a02 = rw0 - m0 + q02
        a10 = base[j, CB_R01] + q10
        a11 = base[j, CB_R11] + q11
        a12 = rw1 - m1 + q12
        a20 = rw0 + q20
        a21 = rw1 + q21
        a22 = base[j, CB_RWW] - m2 + q22
        if j > 0:
            d = base[j, CB_K] * isg
            D = a22 + d
            if D == 0.0:
                return j + 1
            iD = 1.0 / D
            fac[j, CF_AC] = a02
            fac[j, CF_AC + 1] = a12
            fac[j, CF_AC + 2] = a22
            fac[j, CF_AR] = a20
            fac[j, CF_AR + 1] = a21
            fac[j, CF_AR + 2] = a22
            fac[j, CF_ID] = iD
            fac[j, CF_D] = d
            # Abar = A - A e3 e3^T A / D
            b00 = a00 - a02 * a20 * iD
            b01 = a01 - a02 * a21 * iD
            b02 = a02 - a02 * a22 * iD
            b10 = a10 - a12 * a20 * iD
            b11 = a11 - a12 * a21 * iD
            b12 = a12 - a12 * a22 * iD
            b20 = a20 - a22 * a20 * iD
            b21 = a21 - a22 * a21 * iD
            b22 = a22 - a22 * a22 * iD
            fac[j, CF_AB] = b00
            fac[j, CF_AB + 1] = b01
            fac[j, CF_AB + 2] = b02
            fac[j, CF_AB + 3] = b10
            fac[j, CF_AB + 4] = b11
            fac[j, CF_AB + 5] = b12
            fac[j, CF_AB + 6] = b20
            fac[j, CF_AB + 7] = b21
            fac[j, CF_AB + 8] = b22
            xs = base[j, CB_XS]
            xc = base[j, CB_XC]
            x0 = xs + base[j, CB_G0] * isg
            x1 = xc + base[j, CB_G1] * isg
            fac[j, CF_X0] = x0
            fac[j, CF_X1] = x1
            fac[j, CF_G0] = base[j, CB_G0] * isg
            fac[j, CF_G1] = base[j, CB_G1] * isg
            fac[j, CF_XS] = xs
            fac[j, CF_XC] = xc
            # P = Abar X~ (X~ = I + (x0, x1, 0) e3^T), then Q = X^T P (X^T adds xs, xc rows)
            p02 = b00 * x0 + b01 * x1 + b02
            p12 = b10 * x0 + b11 * x1 + b12
            p22 = b20 * x0 + b21 * x1 + b22
            q00 = b00
            q01 = b01
            q02 = p02
            q10 = b10
            q11 = b11
            q12 = p12
            q20 = xs * b00 + xc * b10 + b20
            q21 = xs * b01 + xc * b11 + b21
            q22 = xs * p02 + xc * p12 + p22
        else:
            # the whole body: A_0^-1 by cofactors
            c00 = a11 * a22 - a12 * a21
            c01 = a02 * a21 - a01 * a22
            c02 = a01 * a12 - a02 * a11
            det = a00 * c00 + a10 * c01 + a20 * c02
            if det == 0.0:
                return 1
            idet = 1.0 / det
            fac[0, CF_AB] = c00 * idet
            fac[0, CF_AB + 1] = c01 * idet
            fac[0, CF_AB + 2] = c02 * idet
            fac[0, CF_AB + 3] = (a12 * a20 - a10 * a22) * idet
            fac[0, CF_AB + 4] = (a00 * a22 - a02 * a20) * idet
            fac[0, CF_AB + 5] = (a02 * a10 - a00 * a12) * idet
            fac[0, CF_AB + 6] = (a10 * a21 - a11 * a20) * idet
            fac[0, CF_AB + 7] = (a01 * a20 - a00 * a21) * idet
            fac[0, CF_AB + 8] = (a00 * a11 - a01 * a10) * idet
            fac[0, CF_D] = isg
    return 0


@njit(**KERNEL)
def chain_solve(fac, r, sc):
    """Solve ``(sigma - J) delta = r`` in place (``r (N,)``, of ``fac``'s type) from
    :func:`chain_factor`'s ``fac``; ``sc (N,)`` scratch of the same type. Two O(N) sweeps: tip to
    base for the sub-chains' wrench offsets ``beta_j``, base to tip for the rates ``w_hat``."""
    n = fac.shape[0]
    isg = fac[0, CF_D]
    # tip to base: beta_j = -m_j r_j + X_{j+1}^T betabar_{j+1}
    e0 = e1 = e2 = 0.0 * isg
    for j in range(n - 1, 0, -1):
        rj = r[j]
        rp = r[j - 1]
        b0 = e0 - fac[j, CF_M0] * rj
        b1 = e1 - fac[j, CF_M1] * rj
        b2 = e2 - fac[j, CF_M2] * rj
        sc[j] = b2
        k0 = fac[j, CF_G0] * rp
        k1 = fac[j, CF_G1] * rp
        qq = (b2 + fac[j, CF_D] * (rj - rp)) * fac[j, CF_ID]
        t0 = fac[j, CF_AB] * k0 + fac[j, CF_AB + 1] * k1 + b0 - fac[j, CF_AC] * qq
        t1 = fac[j, CF_AB + 3] * k0 + fac[j, CF_AB + 4] * k1 + b1 - fac[j, CF_AC + 1] * qq
        t2 = fac[j, CF_AB + 6] * k0 + fac[j, CF_AB + 7] * k1 + b2 - fac[j, CF_AC + 2] * qq
        e0 = t0
        e1 = t1
        e2 = fac[j, CF_XS] * t0 + fac[j, CF_XC] * t1 + t2
    b0 = e0 - fac[0, CF_M0] * r[0]
    b1 = e1 - fac[0, CF_M1] * r[0]
    b2 = e2 - fac[0, CF_M2] * r[0]
    n0 = -(fac[0, CF_AB] * b0 + fac[0, CF_AB + 1] * b1 + fac[0, CF_AB + 2] * b2)
    n1 = -(fac[0, CF_AB + 3] * b0 + fac[0, CF_AB + 4] * b1 + fac[0, CF_AB + 5] * b2)
    n2 = -(fac[0, CF_AB + 6] * b0 + fac[0, CF_AB + 7] * b1 + fac[0, CF_AB + 8] * b2)
    sc[0] = n2
    # base to tip: the joint rates, then the links' rates
    for j in range(1, n):
        rp = r[j - 1]
        p0 = n0 + fac[j, CF_X0] * n2 + fac[j, CF_G0] * rp
        p1 = n1 + fac[j, CF_X1] * n2 + fac[j, CF_G1] * rp
        sh = -(fac[j, CF_AR] * p0 + fac[j, CF_AR + 1] * p1 + fac[j, CF_AR + 2] * n2 + sc[j]
               + fac[j, CF_D] * (r[j] - rp)) * fac[j, CF_ID]
        n0 = p0
        n1 = p1
        n2 = n2 + sh
        sc[j] = n2
    for j in range(n):
        r[j] = (sc[j] + r[j]) * isg


# ------------------------------------------------------------------------------ the Jacobian
@njit(**KERNEL)
def jac_cs(t, y, par, terms, tab_t, tab_b, thc, ac, bc, outc, jac):
    """Jacobian ``d q_dot / d theta`` ``(N+2, N)`` at ``(t, y)`` by the complex step through
    :func:`magswim.model.kernels.rhs_into` (the ``x, y`` columns of ``d q_dot / d q`` are zero).

    ``y (N+2,)`` [m, rad]; ``thc (N,)``, ``ac (N, 4)``, ``bc (N,)``, ``outc (N+2,)`` complex
    scratch; ``jac`` receives ``[1/s, m/(s rad)]``.
    """
    n = thc.shape[0]
    bx, by = eval_field(terms, tab_t, tab_b, t)
    for j in range(n):
        thc[j] = y[2 + j]
    for k in range(n):
        thc[k] = y[2 + k] + 1j * CSTEP
        rhs_into(thc, par, bx, by, ac, bc, outc)
        thc[k] = y[2 + k]
        for i in range(n + 2):
            jac[i, k] = outc[i].imag * (1.0 / CSTEP)


# ------------------------------------------------------------------------------ the driver
@njit(**KERNEL)
def radau_solve(y0, t_stops, save, switch, par, terms, tab_t, tab_b, rtol, atol, h0, max_steps,
                ctl, out):
    """Integrate one swimmer through the stops with Radau IIA of order 5 (module docstring).

    Parameters
    ----------
    y0 : (N+2,) initial state ``(x, y, theta)`` at ``t_stops[0]`` [m, rad]
    t_stops : (S,) strictly increasing stop times [s]
    save : (S,) bool, the stops written to ``out`` (in order)
    switch : (S,) bool, the stops where the right-hand side may jump
    par : (7, N) packed swimmer; terms : (K, TERM_WIDTH); tab_t : (M,) [s]; tab_b : (M, 2) [T]
    rtol : float; atol : (N+2,) absolute tolerances [m, rad] (both mapped as ``RADAU5``)
    h0 : first step [s] (<= 0 picks one)
    max_steps : int, attempted steps allowed
    ctl : (RC_SIZE,) controller settings (:func:`controls`)
    out : (n_saved, N+2), receives the saved states

    Returns
    -------
    status, n_fev, n_accepted, n_rejected, n_jac, n_lu : int
        ``n_fev`` counts real right-hand sides (a Jacobian costs N complex ones more);
        ``n_rejected`` counts error-test failures and Newton failures; ``n_lu`` pairs of
        factorisations.
    """
    n = y0.shape[0]
    N = n - 2
    thet = ctl[RC_THET]
    safety = ctl[RC_SAFETY]
    facr = 1.0 / ctl[RC_FAC_MAX]
    facl = 1.0 / ctl[RC_FAC_MIN]
    pred = ctl[RC_PRED] != 0.0
    nit = int(ctl[RC_NIT])
    keep = ctl[RC_KEEP]
    dense = ctl[RC_DENSE] != 0.0
    cfac = safety * (1 + 2 * nit)
    # RADAU5's tolerances: the error estimate is of order 3, the method of order 5
    rt = 0.1 * rtol ** (2.0 / 3.0)
    at = np.empty(n)
    for i in range(n):
        at[i] = atol[i] * rt / rtol
    fnewt = ctl[RC_FNEWT]
    if fnewt <= 0.0:
        fnewt = max(10.0 * UROUND / rt, min(0.03, math.sqrt(rt)))

    sys = swimmer_system(par, terms, tab_t, tab_b)
    y = y0.copy()
    f0 = np.empty(n)
    yt = np.empty(n)
    scal = np.empty(n)
    Z = np.zeros((3, n))
    W = np.zeros((3, n))
    F = np.empty((3, n))
    R = np.empty((3, n))
    cont = np.zeros((3, n))
    ev = np.empty(n)
    xt = np.empty(N)
    xc = np.empty(N, dtype=np.complex128)
    # the dense path: the complex-step Jacobian and LU factors; else the chain's O(N) terms
    nd = N if dense else 1
    jac = np.zeros((n, nd))
    e1 = np.empty((nd, nd))
    e2 = np.empty((nd, nd), dtype=np.complex128)
    p1 = np.empty(nd, dtype=np.int64)
    p2 = np.empty(nd, dtype=np.int64)
    thc = np.empty(N, dtype=np.complex128)
    ac = np.empty((N, 4), dtype=np.complex128)
    bc = np.empty(N, dtype=np.complex128)
    outc = np.empty(n, dtype=np.complex128)
    base = np.empty((N, CB_SIZE))
    fr = np.empty((N, CF_SIZE))
    fc = np.empty((N, CF_SIZE), dtype=np.complex128)
    s_r = np.empty(N)
    s_c = np.empty(N, dtype=np.complex128)

    n_stops = t_stops.shape[0]
    t = t_stops[0]
    isave = 0
    if save[0]:
        out[0, :] = y
        isave = 1
    nfev = 0
    nacc = 0
    nrej = 0
    njac = 0
    nlu = 0
    span = t_stops[n_stops - 1] - t
    if span <= 0.0:
        return STATUS_OK, nfev, nacc, nrej, njac, nlu
    swimmer_rhs_call(sys, t, y, f0)
    nfev += 1
    h = h0
    if h <= 0.0:
        # Hairer's starting step (as rk_drive) for the order-3 error estimate
        d0 = 0.0
        d1 = 0.0
        for i in range(n):
            sc = at[i] + rt * abs(y[i])
            d0 += (y[i] / sc) ** 2
            d1 += (f0[i] / sc) ** 2
        d0 = math.sqrt(d0 / n)
        d1 = math.sqrt(d1 / n)
        tau = t_stops[1] - t
        h = min(probe_step(d0, d1, tau), span)
        for i in range(n):
            yt[i] = y[i] + h * f0[i]
        swimmer_rhs_call(sys, t + h, yt, F[0])
        nfev += 1
        d2 = 0.0
        for i in range(n):
            sc = at[i] + rt * abs(y[i])
            d2 += ((F[0, i] - f0[i]) / sc) ** 2
        h = min(starting_step(h, d1, math.sqrt(d2 / n) / h, 3, tau), span)

    need_jac = True  # J is to be (re)computed at (t, y) before the next attempt
    jac_fresh = False  # J was computed at the current (t, y)
    h_lu = 0.0  # the step the factorisations are for (0: none valid)
    fac1 = 0.0
    facc = 0.0 + 0.0j
    have_cont = False  # the last accepted step's polynomial may seed the Newton iterations
    h_old = 0.0
    first = True
    reject = False
    faccon = 1.0
    theta = thet
    have_gus = False
    hacc = 0.0
    erracc = 0.0
    nsing = 0
    steps = 0
    for s in range(1, n_stops):
        t_target = t_stops[s]
        sw = switch[s]
        while t < t_target:
            if steps >= max_steps:
                return STATUS_MAX_STEPS, nfev, nacc, nrej, njac, nlu
            steps += 1
            hs, last = clip_step(t, h, t_target)
            if hs < 1e-14 * max(1.0, abs(t)):
                return STATUS_STEP_TOO_SMALL, nfev, nacc, nrej, njac, nlu
            if need_jac:
                njac += 1
                need_jac = False
                jac_fresh = True
                h_lu = 0.0
                if dense:
                    jac_cs(t, y, par, terms, tab_t, tab_b, thc, ac, bc, outc, jac)
                    for i in range(n):
                        for j in range(N):
                            if not math.isfinite(jac[i, j]):
                                return STATUS_NONFINITE, nfev, nacc, nrej, njac, nlu
                else:
                    bx, by = eval_field(terms, tab_t, tab_b, t)
                    if chain_linearise(y, f0, par, bx, by, base) != 0:
                        return STATUS_NONFINITE, nfev, nacc, nrej, njac, nlu
            # factorisations for this step, unless the valid ones are for it (to rounding)
            if h_lu <= 0.0 or abs(hs - h_lu) > 1e-6 * h_lu:
                fac1 = GAM / hs
                facc = (ALP - 1j * BET) / hs
                nlu += 1
                if dense:
                    sing = _factor(jac, fac1, facc, e1, p1, e2, p2)
                else:
                    sing = chain_factor(base, fac1, fr) + chain_factor(base, facc, fc)
                if sing != 0:
                    nsing += 1
                    if nsing >= 5:
                        return STATUS_SINGULAR, nfev, nacc, nrej, njac, nlu
                    h_lu = 0.0
                    h = 0.5 * hs
                    reject = True
                    continue
                h_lu = hs
                nsing = 0
            for i in range(n):
                scal[i] = at[i] + rt * abs(y[i])
            # starting guess: the last step's collocation polynomial, extrapolated
            if have_cont:
                r = hs / h_old
                for k in range(3):
                    sg = (C1, C2, 1.0)[k] * r
                    for i in range(n):
                        Z[k, i] = sg * (cont[0, i] + (sg - C2M1) * (cont[1, i]
                                                                    + (sg - C1M1) * cont[2, i]))
            else:
                for k in range(3):
                    for i in range(n):
                        Z[k, i] = 0.0
            for i in range(n):
                W[0, i] = TI11 * Z[0, i] + TI12 * Z[1, i] + TI13 * Z[2, i]
                W[1, i] = TI21 * Z[0, i] + TI22 * Z[1, i] + TI23 * Z[2, i]
                W[2, i] = TI31 * Z[0, i] + TI32 * Z[1, i] + TI33 * Z[2, i]
            # simplified Newton iterations
            faccon = max(faccon, UROUND) ** 0.8
            theta = thet
            newt = 0
            dynold = 0.0
            thqold = 0.0
            ok = False
            hfail = 0.5 * hs
            while newt < nit:
                _stages(sys, t, hs, last, sw, t_target, y, Z, yt, F)
                nfev += 3
                _residual(F, W, hs, R)
                _solve_angles(dense, e1, p1, e2, p2, fr, fc, s_r, s_c, R, xc)
                newt += 1
                dyno = 0.0
                for i in range(2, n):
                    dyno += (R[0, i] ** 2 + R[1, i] ** 2 + R[2, i] ** 2) / scal[i] ** 2
                dyno = math.sqrt(dyno / (3 * N))
                if not math.isfinite(dyno):
                    break
                if 1 < newt < nit:
                    thq = dyno / dynold
                    theta = thq if newt == 2 else math.sqrt(thq * thqold)
                    thqold = thq
                    if theta < 0.99:
                        faccon = theta / (1.0 - theta)
                        dyth = faccon * dyno * theta ** (nit - 1 - newt) / fnewt
                        if dyth >= 1.0:
                            # predicted not to converge within nit iterations
                            qnewt = max(1e-4, min(20.0, dyth))
                            hfail = hs * 0.8 * qnewt ** (-1.0 / (4.0 + nit - 1 - newt))
                            break
                    else:
                        break
                dynold = max(dyno, UROUND)
                _update(W, Z, R)
                # from a zero guess the first correction is the whole increment and the
                # contraction estimated from it is far too optimistic: at least three then
                if faccon * dyno <= fnewt and (have_cont or newt >= 3):
                    ok = True
                    break
            if ok:
                # x, y: not iterated (nothing depends on them). Their stage increments follow
                # from the collocation equations through the force balance, x_dot = C(theta)
                # theta_dot: Z_xy = h A (C(Y) K) with the angles' stage derivatives K = (h A)^-1
                # Z_theta. (The plain quadrature h A F_xy(Y) would multiply the stiff modes'
                # leftover Newton error by h |lambda|: F_xy depends on the angles through the
                # stiffness.)
                for k in range(3):
                    for i in range(2, n):
                        yt[i] = y[i] + Z[k, i]
                        F[k, i] = AI[k, 0] * Z[0, i] + AI[k, 1] * Z[1, i] + AI[k, 2] * Z[2, i]
                    gx, gy = connection_apply(yt, par, F[k, 2:])
                    R[k, 0] = gx
                    R[k, 1] = gy
                for r in range(2):
                    Z[0, r] = A11 * R[0, r] + A12 * R[1, r] + A13 * R[2, r]
                    Z[1, r] = A21 * R[0, r] + A22 * R[1, r] + A23 * R[2, r]
                    Z[2, r] = A31 * R[0, r] + A32 * R[1, r] + A33 * R[2, r]
            if not ok:
                # Newton failed or is predicted to: a smaller step, a new J unless it is fresh
                nrej += 1
                h = hfail
                reject = True
                if not jac_fresh:
                    need_jac = True
                continue
            # error estimate (with the second solve for stiff components when needed)
            ih = 1.0 / hs
            for i in range(n):
                F[0, i] = (DD1 * Z[0, i] + DD2 * Z[1, i] + DD3 * Z[2, i]) * ih
                ev[i] = F[0, i] + f0[i]
            _estimate(dense, e1, p1, fr, s_r, hs, par, y, F[0], ev, xt)
            err = 0.0
            for i in range(n):
                err += (ev[i] / scal[i]) ** 2
            err = max(math.sqrt(err / n), 1e-10)
            if err >= 1.0 and (first or reject):
                for i in range(n):
                    yt[i] = y[i] + ev[i]
                swimmer_rhs_call(sys, t, yt, F[1])
                nfev += 1
                for i in range(n):
                    ev[i] = F[1, i] + F[0, i]
                _estimate(dense, e1, p1, fr, s_r, hs, par, y, F[0], ev, xt)
                err = 0.0
                for i in range(n):
                    err += (ev[i] / scal[i]) ** 2
                err = max(math.sqrt(err / n), 1e-10)
            if not math.isfinite(err):
                return STATUS_NONFINITE, nfev, nacc, nrej, njac, nlu
            fac = min(safety, cfac / (newt + 2 * nit))
            quot = max(facr, min(facl, err ** 0.25 / fac))
            hnew = hs / quot
            if err < 1.0:
                if pred:
                    # Gustafsson's predictive controller
                    if have_gus:
                        facgus = (hacc / hs) * (err * err / erracc) ** 0.25 / safety
                        facgus = max(facr, min(facl, facgus))
                        quot = max(quot, facgus)
                        hnew = hs / quot
                    have_gus = True
                    hacc = hs
                    erracc = max(1e-2, err)
                nacc += 1
                first = False
                # the step's collocation polynomial (divided differences) for the next guess
                for i in range(n):
                    z1 = Z[0, i]
                    z2 = Z[1, i]
                    z3 = Z[2, i]
                    d1 = (z2 - z3) / C2M1
                    ak = (z1 - z2) / C1MC2
                    a3 = (ak - z1 / C1) / C2
                    d2 = (ak - d1) / C1M1
                    cont[0, i] = d1
                    cont[1, i] = d2
                    cont[2, i] = d2 - a3
                    y[i] += z3
                have_cont = True
                h_old = hs
                t = t_target if last else t + hs
                swimmer_rhs_call(sys, t, y, f0)
                nfev += 1
                if reject:
                    hnew = min(hnew, hs)
                reject = False
                jac_fresh = False
                need_jac = theta > thet
                if last:
                    # a step clipped to a stop keeps the controller's step unless its error
                    # asks for a smaller one (as rk_drive)
                    h = max(h, hnew) if hnew > hs else min(h, hnew)
                else:
                    h = hnew
                    if not need_jac and 1.0 <= h / hs <= keep:
                        h = hs  # keep the step and the factorisations
            else:
                nrej += 1
                reject = True
                h = 0.1 * hs if first else hnew
                if not jac_fresh:
                    need_jac = True
        if sw:
            # the right-hand side may jump here: nothing that assumes smoothness crosses it
            have_cont = False
            need_jac = True
            h_lu = 0.0
            have_gus = False
            faccon = 1.0
        if save[s]:
            out[isave, :] = y
            isave += 1
    return STATUS_OK, nfev, nacc, nrej, njac, nlu


@njit(**PARALLEL)
def radau_solve_batch(y0, t_stops, save, switch, par, terms, tab_t, tab_b, rtol, atol, h0,
                      max_steps, ctl, out, stats):
    """:func:`radau_solve` over a batch in parallel: ``y0 (B, N+2)``, ``par (B, 7, N)``,
    ``terms (B, K, TERM_WIDTH)``, ``out (B, n_saved, N+2)``, ``stats (B, 6)`` int64 (status,
    n_fev, n_accepted, n_rejected, n_jac, n_lu); the stop grid is shared."""
    for i in prange(y0.shape[0]):
        st, nf, na, nr, nj, nl = radau_solve(y0[i], t_stops, save, switch, par[i], terms[i],
                                             tab_t, tab_b, rtol, atol, h0, max_steps, ctl,
                                             out[i])
        stats[i, 0] = st
        stats[i, 1] = nf
        stats[i, 2] = na
        stats[i, 3] = nr
        stats[i, 4] = nj
        stats[i, 5] = nl
