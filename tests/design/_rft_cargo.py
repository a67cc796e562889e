"""An independent model of the group-built RFT swimmer with a spherical cargo, for tests.

Two links of length 1 with RFT drag ``xi_n = 4 pi / (ln 20 + 1/2)`` (slender links of aspect
ratio 20 in a fluid of viscosity 1; ``xi_t = drag_ratio xi_n``), moments ``c_i xi_n`` along
their tangents under ``B = (1, sin t)``, and a Stokes sphere of radius ``a`` (``6 pi a``,
``8 pi a^3``) touching the tail (beyond link 2) or the head (before link 1). The generalised
resistance in ``z = (p_1, theta_1, theta_2)`` (``p_1`` the head end of link 1) is assembled
here by Gauss-Legendre quadrature of ``E^T K E`` along the links plus the sphere's rigid-body
map, from the kinematics alone (none of magswim's resistance, table or cargo code), and
``z_dot = R^{-1} (0, 0, tau)`` is integrated with scipy's DOP853.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

XI_N = 4.0 * math.pi / (math.log(20.0) + 0.5)
_X, _W = np.polynomial.legendre.leggauss(3)  # exact for the quadratic integrands
T = 2.0 * math.pi


def resistance(theta, a: float, end: str, drag_ratio: float = 0.5) -> np.ndarray:
    """The 4x4 generalised resistance at ``theta (2,)`` with a sphere of radius ``a`` (0: none)."""
    t = np.array([[math.cos(x), math.sin(x)] for x in theta])
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    R = np.zeros((4, 4))
    for i in range(2):
        K = XI_N * (drag_ratio * np.outer(t[i], t[i]) + np.outer(n[i], n[i]))
        for x, w in zip(_X, _W, strict=True):
            s = 0.5 * (x + 1.0)  # arc length along link i, in [0, 1]
            E = np.zeros((2, 4))
            E[:, :2] = np.eye(2)
            if i == 0:
                E[:, 2] = s * n[0]
            else:
                E[:, 2], E[:, 3] = n[0], s * n[1]
            R += 0.5 * w * E.T @ K @ E
    if a > 0:
        J = np.zeros((3, 4))  # (centre velocity, spin) of the sphere
        J[:2, :2] = np.eye(2)
        if end == "tail":
            J[:2, 2], J[:2, 3], J[2, 3] = n[0], (1.0 + a) * n[1], 1.0
        else:
            J[:2, 2], J[2, 2] = -a * n[0], 1.0
        R += J.T @ np.diag([6 * math.pi * a, 6 * math.pi * a, 8 * math.pi * a**3]) @ J
    return R


def rhs(c, a: float, end: str, drag_ratio: float = 0.5):
    """``f(t, z)`` of magneto-viscous numbers ``c (2,)``."""
    mu = XI_N * np.asarray(c, float)

    def f(t, z):
        th = z[2:]
        tau = mu * (np.cos(th) * math.sin(t) - np.sin(th))
        return np.linalg.solve(resistance(th, a, end, drag_ratio), np.r_[0.0, 0.0, tau])

    return f


def period(f, z0, t0: float) -> np.ndarray:
    """The state one period after ``z0`` at ``t0``."""
    return solve_ivp(f, (t0, t0 + T), z0, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]


def steady(c, a: float, end: str, periods: int = 15):
    """``(displacement (2,) over a period on the orbit, state after periods, f)``: the orbit's
    multipliers are small (about 1e-2 here), so 15 periods from rest reach it to rounding."""
    f = rhs(c, a, end)
    z = solve_ivp(f, (0.0, periods * T), np.zeros(4), method="DOP853", rtol=1e-11,
                  atol=1e-13).y[:, -1]
    return period(f, z, periods * T)[:2] - z[:2], z, f


def leading_multiplier(c, a: float, end: str, h: float = 1e-6) -> float:
    """Largest modulus of the eigenvalues of the angles' period map, by central differences."""
    _, z, f = steady(c, a, end)
    t0 = 15 * T
    jac = np.empty((2, 2))
    for j in range(2):
        e = np.zeros(4)
        e[2 + j] = h
        jac[:, j] = (period(f, z + e, t0)[2:] - period(f, z - e, t0)[2:]) / (2 * h)
    return float(np.max(np.abs(np.linalg.eigvals(jac))))
