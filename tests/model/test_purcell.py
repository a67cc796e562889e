"""Purcell's three-link swimmer in the internally actuated (kinematic) mode.

These tests drive :func:`magswim.model.kinematics.kinematic_velocity` with prescribed joint-angle
gaits of Purcell's swimmer (E. M. Purcell, "Life at low Reynolds number", Am. J. Phys. 45, 3-11,
1977): links ``(l1, l0, l1)`` (arm, body, arm), joint angles ``alpha_1 = theta_2 - theta_1`` and
``alpha_2 = theta_3 - theta_2``, resistive-force drag ``xi_t`` (along) and ``xi_n`` (across).

Reference values
----------------
Published and reproduced here: the *reversal of the direction of motion* for large square strokes
(Becker, Koehler & Stone 2003, numerically; Wiezel & Or 2016, from their next-order correction
terms), in :func:`test_square_gait_reverses_direction_at_large_amplitude`; with equal links and
``xi_n = 2 xi_t`` it happens at ``eps = 2.016`` rad, below the ``2 pi / 3`` where the arms of the
U shape touch.

No published *number* for this model could be retrieved and reproduced with certainty (the full
texts of the RFT studies by Becker, Koehler & Stone, J. Fluid Mech. 490, 15-35, 2003, and Wiezel
& Or, arXiv:1603.02268, 2016, were not available), so the reference is a closed form derived by
hand for this test, in the small-amplitude framework of Shapere & Wilczek (J. Fluid Mech. 198,
557-585, 1989): for a small closed loop in the joint-angle plane the net rigid motion is, to
second order, the curvature of the connection at the straight shape times the signed area the
loop encloses.

Derivation (frame on the midpoint of the body link, x along it; straight shape ``alpha = 0``).
The body velocity ``(u, v, w)`` solves the total force and torque balance of RFT and is linear in
the joint rates, ``(u, v, w) = B(alpha) alpha_dot``. With ``L = l0 + 2 l1``, at ``alpha = 0``

* ``u = 0`` (the mirror ``y -> -y`` flips ``alpha_dot`` but not the axial rate),
* ``v_1 = v_2 = -l1**2 / (2 L)`` (lateral force balance),
* ``w_1 = -w_2 = l1**2 (3 l0 + 4 l1) / L**3`` (torque balance, body rotational drag
  ``xi_n L**3 / 12``).

To first order in ``alpha`` the axial rate gives the curl
``du_2/dalpha_1 - du_1/dalpha_2 = -l1**3 [2 l0**2 (xi_n - xi_t) + 3 l0 l1 xi_n + 4 l1**2 xi_t]
/ (xi_t L**4)``, and the se(2) Lie bracket of the two zeroth-order columns adds
``v_1 w_2 - v_2 w_1 = l1**4 (3 l0 + 4 l1) / L**4``. Their sum is the curvature

    K = -(xi_n / xi_t - 1) * l0 * l1**3 * (2 l0 + 3 l1) / (l0 + 2 l1)**4      [m / rad**2]

so a loop enclosing area ``A`` (counter-clockwise in the ``(alpha_1, alpha_2)`` plane) moves the
swimmer by ``dx = K A`` along the straight shape's axis. The next correction is ``O(eps**4)``, not
``O(eps**3)``: every odd-order term of ``dx`` changes sign under ``alpha -> -alpha`` while the
mirror keeps ``dx``, and the ``y`` and rotation curvatures vanish at ``alpha = 0`` for the same
reason (their leading terms are ``O(eps**3)``). For Purcell's equal links and the slender-body
ratio ``xi_n / xi_t = 2``, ``K = -5/81 l1`` per rad**2 (``-5/243`` of the total length); ``K = 0``
for isotropic drag, which cannot translate the centroid at all (tested below).

Tolerances: the closed form is exact, so the comparison is limited only by the remainder of
``dx / (K A)``, even in ``eps`` (``1 + a eps**2 + b eps**4 + ...``, by the mirror argument above),
and by the ODE tolerance (``rtol = 1e-12``, ~1e-13 in the ratio). One Richardson step over
``eps = 0.1, 0.05`` leaves the ``eps**4`` term, up to 3.7e-6 relative: within 3x of the ``1e-5``
tolerance. A second step with ``eps = 0.025`` removes it; the test estimates what is left from
the two one-step values (``|k_1 - k_0| / 15``, observed <= 2.4e-7, asserted below ``1e-6``) and
keeps ``1e-5``, 10x that bound. Symmetry checks use ``1e-10`` (observed residuals ~1e-14).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from magswim.model import Swimmer
from magswim.model.kinematics import kinematic_velocity

SCALE = 1e-3  # link length scale [m]
DRAG = 1e-3  # tangential drag per unit length [Pa s]


def _swimmer(l0: float, l1: float, xi_t: float, xi_n: float, l3: float | None = None) -> Swimmer:
    return Swimmer(
        lengths=[l1, l0, l1 if l3 is None else l3],
        volumes=0.0,
        magnetization=0.0,
        m_t=0.0,
        m_n=0.0,
        xi_t=xi_t,
        xi_n=xi_n,
        stiffness=0.0,
    )


def purcell_curvature(l0: float, l1: float, xi_t: float, xi_n: float) -> float:
    """Net axial displacement per unit enclosed joint-angle area at the straight shape [m/rad^2]
    (closed form derived in the module docstring)."""
    return -(xi_n / xi_t - 1.0) * l0 * l1**3 * (2.0 * l0 + 3.0 * l1) / (l0 + 2.0 * l1) ** 4


def _run_gait(swimmer: Swimmer, corners, q0) -> np.ndarray:
    """Drive the joints along straight legs between ``corners`` (one unit of time per leg).

    Integrates ``(x, y, theta_1)`` with the returned rates; ``theta_2, theta_3`` follow from the
    prescribed joint angles. Returns the final ``(x, y, theta_1)``.
    """
    corners = np.asarray(corners, dtype=float)
    z = np.asarray(q0, dtype=float)
    ell = float(np.max(swimmer.lengths))
    atol = np.array([1e-14 * ell, 1e-14 * ell, 1e-14])
    for a_start, a_end in zip(corners[:-1], corners[1:], strict=True):
        rate = a_end - a_start

        def f(t, zz, a_start=a_start, rate=rate):
            al = a_start + rate * t
            theta = zz[2] + np.array([0.0, al[0], al[0] + al[1]])
            return kinematic_velocity(theta, rate, swimmer)[:3]

        sol = solve_ivp(f, (0.0, 1.0), z, method="DOP853", rtol=1e-12, atol=atol)
        assert sol.success, sol.message
        z = sol.y[:, -1]
    return z


def _corner_square(eps: float, sign: float = 1.0, ccw: bool = True):
    """Square of side ``eps`` with a corner at the straight shape."""
    pts = [(0.0, 0.0), (eps, 0.0), (eps, eps), (0.0, eps), (0.0, 0.0)]
    if not ccw:
        pts = pts[::-1]
    return [(sign * a, sign * b) for a, b in pts]


def _centred_square(eps: float):
    """Counter-clockwise square ``[-eps, eps]^2`` starting at the U-shaped corner ``(eps, eps)``."""
    return [(eps, eps), (-eps, eps), (-eps, -eps), (eps, -eps), (eps, eps)]


def _se2_compose(g, h) -> np.ndarray:
    """``g * h`` for ``(x, y, theta)`` group elements."""
    c, s = np.cos(g[2]), np.sin(g[2])
    return np.array([g[0] + c * h[0] - s * h[1], g[1] + s * h[0] + c * h[1], g[2] + h[2]])


# ---------------------------------------------------------------- instantaneous balance


def _rft_residual(theta, q_dot, swimmer: Swimmer) -> tuple[np.ndarray, float, float]:
    """Total RFT force and torque (about the origin) for the motion ``q_dot``, by Gauss quadrature
    of ``f = -xi_t (V.t) t - xi_n (V.n) n`` along each link, independent of the module's sums."""
    L = swimmer.lengths
    xt, xn = swimmer.xi_t, swimmer.xi_n
    th_dot = q_dot[2:]
    gx, gw = np.polynomial.legendre.leggauss(3)
    p = np.zeros(2)
    v = np.array(q_dot[:2], dtype=float)
    force = np.zeros(2)
    torque = 0.0
    for j in range(len(L)):
        t = np.array([np.cos(theta[j]), np.sin(theta[j])])
        n = np.array([-t[1], t[0]])
        for xq, wq in zip(gx, gw, strict=True):
            sig = 0.5 * (xq + 1.0) * L[j]
            r = p + sig * t
            V = v + sig * th_dot[j] * n
            fd = -(xt[j] * (V @ t) * t + xn[j] * (V @ n) * n) * 0.5 * wq * L[j]
            force += fd
            torque += r[0] * fd[1] - r[1] * fd[0]
        p = p + L[j] * t
        v = v + L[j] * th_dot[j] * n
    return force, torque, p


@pytest.mark.parametrize("per_link_drag", [False, True])
def test_kinematic_velocity_balances_rft_force_and_torque(per_link_drag):
    rng = np.random.default_rng(1977)
    for _ in range(20):
        l0, l1 = rng.uniform(0.3, 2.0, size=2) * SCALE
        if per_link_drag:
            xi_t = rng.uniform(0.5, 1.5, size=3) * DRAG
            xi_n = xi_t * rng.uniform(1.2, 2.5, size=3)
        else:
            xi_t = DRAG
            xi_n = DRAG * rng.uniform(1.2, 2.5)
        sw = _swimmer(l0, l1, xi_t, xi_n)
        theta = rng.uniform(-np.pi, np.pi) + np.cumsum(np.r_[0.0, rng.uniform(-2.5, 2.5, 2)])
        alpha_dot = rng.normal(size=2)
        qd = kinematic_velocity(theta, alpha_dot, sw)
        assert qd.shape == (5,)
        # the prescribed joint rates are reproduced
        np.testing.assert_allclose(np.diff(qd[2:]), alpha_dot, rtol=0, atol=1e-12)
        force, torque, _ = _rft_residual(theta, qd, sw)
        # scale: the force on one arm swung at the prescribed rate
        f_scale = float(np.max(xi_n)) * l1**2 * np.max(np.abs(alpha_dot))
        assert np.max(np.abs(force)) < 1e-12 * f_scale
        assert abs(torque) < 1e-12 * f_scale * (2 * l1 + l0)


def test_isotropic_drag_keeps_the_centroid_fixed():
    """With ``xi_t = xi_n`` the total force is ``-xi * d/dt (integral of r ds)``, so the
    length-weighted centroid of the chain cannot move, whatever the shape change."""
    rng = np.random.default_rng(3)
    l0, l1 = 0.8 * SCALE, 1.1 * SCALE
    sw = _swimmer(l0, l1, DRAG, DRAG)
    L = np.array([l1, l0, l1])
    for _ in range(10):
        theta = rng.uniform(-np.pi, np.pi) + np.cumsum(np.r_[0.0, rng.uniform(-2.0, 2.0, 2)])
        alpha_dot = rng.normal(size=2)
        qd = kinematic_velocity(theta, alpha_dot, sw)
        n = np.stack([-np.sin(theta), np.cos(theta)], -1)
        v_joint = qd[:2] + np.concatenate(
            [np.zeros((1, 2)), np.cumsum(L[:, None] * qd[2:, None] * n, axis=0)]
        )
        v_centroid = (L[:, None] * 0.5 * (v_joint[:-1] + v_joint[1:])).sum(0) / L.sum()
        speed = np.max(np.abs(v_joint))
        assert speed > 0.1 * l1  # the shape does move
        assert np.max(np.abs(v_centroid)) < 1e-12 * speed


# ---------------------------------------------------------------- small-amplitude closed form


@pytest.mark.parametrize(
    ("l0", "l1", "xi_t", "xi_n"),
    [
        (1.0, 1.0, 1.0, 2.0),  # Purcell's equal links, slender-body drag ratio 2
        (0.5, 1.0, 1.0, 2.0),  # short body
        (2.0, 1.0, 1.0, 1.7),  # long body, weaker anisotropy
        (1.0, 0.3, 1.0, 2.0),  # short arms
        (1.0, 1.0, 1.0, 1.2),  # nearly isotropic drag
    ],
)
def test_small_square_gait_matches_closed_form_curvature(l0, l1, xi_t, xi_n):
    sw = _swimmer(l0 * SCALE, l1 * SCALE, xi_t * DRAG, xi_n * DRAG)
    K = purcell_curvature(l0 * SCALE, l1 * SCALE, xi_t * DRAG, xi_n * DRAG)
    ratio, dy, dth = {}, {}, {}
    for eps in (0.1, 0.05, 0.025):
        x, y, th = _run_gait(sw, _corner_square(eps), (0.0, 0.0, 0.0))
        ratio[eps] = x / (K * eps**2)  # enclosed area eps**2, counter-clockwise
        dy[eps], dth[eps] = y, th
    # the relative remainder a eps^2 + b eps^4 + ... (even in eps, module docstring): one
    # Richardson step removes the eps^2 term (k_0 keeps up to 3.7e-6 of eps^4 here, k_1 16x
    # less), a second one the eps^4 term; |k_1 - k_0| / 15 is k_1's eps^4 remainder (observed
    # <= 2.4e-7), a conservative bound on k_extrap's; the tolerance is 10x the asserted bound
    k0 = (4.0 * ratio[0.05] - ratio[0.1]) / 3.0
    k1 = (4.0 * ratio[0.025] - ratio[0.05]) / 3.0
    assert abs(k1 - k0) / 15.0 < 1e-6
    k_extrap = (16.0 * k1 - k0) / 15.0
    assert k_extrap == pytest.approx(1.0, rel=1e-5)
    assert ratio[0.05] == pytest.approx(1.0, rel=2e-3)
    # lateral drift and rotation start at third order: halving eps divides them by 8
    assert dy[0.1] / dy[0.05] == pytest.approx(8.0, rel=0.05)
    assert dth[0.1] / dth[0.05] == pytest.approx(8.0, rel=0.05)


def test_purcell_equal_links_value_and_convergence_order():
    """Equal links, ``xi_n = 2 xi_t``: ``dx / A -> K = -5/81 l1``, with a relative error that
    falls as ``eps**2`` (absolute remainder ``O(eps**4)``); a wrong curvature would leave a
    constant relative error instead."""
    l1 = SCALE
    sw = _swimmer(l1, l1, DRAG, 2.0 * DRAG)
    K = purcell_curvature(l1, l1, DRAG, 2.0 * DRAG)
    assert K == pytest.approx(-5.0 / 81.0 * l1, rel=1e-15)
    err = {}
    for eps in (0.2, 0.1, 0.05):
        x, _, _ = _run_gait(sw, _corner_square(eps), (0.0, 0.0, 0.0))
        err[eps] = x / (K * eps**2) - 1.0
    assert abs(err[0.05]) < 3e-4
    assert err[0.2] / err[0.1] == pytest.approx(4.0, rel=0.1)
    assert err[0.1] / err[0.05] == pytest.approx(4.0, rel=0.05)
    # the centred square [-eps, eps]^2 (area 4 eps^2) obeys the same leading order
    eps = 0.05
    x, y, th = _run_gait(sw, _centred_square(eps), (0.0, 0.0, -eps))
    assert x / (4.0 * K * eps**2) == pytest.approx(1.0, rel=2e-3)


# ---------------------------------------------------------------- symmetries of the gait


def test_reciprocal_stroke_gives_no_net_motion():
    """Retracing the same path in joint space (the scallop theorem) returns the swimmer to its
    start, even for large strokes; the matching loop of the same size does move it."""
    sw = _swimmer(SCALE, SCALE, DRAG, 2.0 * DRAG)
    eps = 0.7
    q0 = (0.3 * SCALE, -0.2 * SCALE, 0.4)
    there_and_back = [(0.0, 0.0), (eps, 0.0), (eps, eps), (eps, 0.0), (0.0, 0.0)]
    z = _run_gait(sw, there_and_back, q0)
    np.testing.assert_allclose(z[:2], q0[:2], rtol=0, atol=1e-10 * SCALE)
    assert z[2] == pytest.approx(q0[2], abs=1e-10)
    z_loop = _run_gait(sw, _corner_square(eps), q0)
    assert np.hypot(*(z_loop[:2] - q0[:2])) > 1e-2 * SCALE


def test_reversed_loop_inverts_the_net_motion():
    """Running the loop backwards gives the inverse rigid motion: ``g_cw * g_ccw = identity``
    (a large, non-symmetric loop, so the net rotation is not zero)."""
    sw = _swimmer(0.7 * SCALE, SCALE, DRAG, 2.0 * DRAG)
    eps = 0.6
    g_ccw = _run_gait(sw, _corner_square(eps), (0.0, 0.0, 0.0))
    g_cw = _run_gait(sw, _corner_square(eps, ccw=False), (0.0, 0.0, 0.0))
    assert abs(g_ccw[2]) > 1e-3
    assert np.hypot(g_ccw[0], g_ccw[1]) > 1e-2 * SCALE
    ident = _se2_compose(g_cw, g_ccw)
    np.testing.assert_allclose(ident[:2], 0.0, rtol=0, atol=1e-10 * SCALE)
    assert ident[2] == pytest.approx(0.0, abs=1e-10)


def test_mirrored_loop_mirrors_the_net_motion():
    """``alpha -> -alpha`` is the reflection ``y -> -y`` of the straight swimmer:
    ``(dx, dy, dtheta) -> (dx, -dy, -dtheta)``."""
    sw = _swimmer(1.4 * SCALE, SCALE, DRAG, 1.8 * DRAG, l3=0.8 * SCALE)
    eps = 0.6
    g = _run_gait(sw, _corner_square(eps), (0.0, 0.0, 0.0))
    gm = _run_gait(sw, _corner_square(eps, sign=-1.0), (0.0, 0.0, 0.0))
    assert abs(g[1]) > 1e-3 * SCALE and abs(g[2]) > 1e-3
    np.testing.assert_allclose(gm, [g[0], -g[1], -g[2]], rtol=0, atol=1e-10 * SCALE)


@pytest.mark.parametrize("lengths", [(1.0, 1.0, 1.0), (1.3, 0.7, 1.3)])
@pytest.mark.parametrize("eps", [0.3, 0.8])
def test_symmetric_swimmer_centred_square_translates_along_its_axis(lengths, eps):
    """Symmetric swimmer, square ``[-eps, eps]^2`` started at the U shape ``(eps, eps)``: no net
    rotation (the loop is invariant under ``alpha -> -alpha``), and the net translation is along
    the body link (front-back symmetry of the U shape), at any amplitude."""
    l1, l0, _ = (s * SCALE for s in lengths)
    sw = _swimmer(l0, l1, DRAG, 2.0 * DRAG)
    x, y, th = _run_gait(sw, _centred_square(eps), (0.0, 0.0, -eps))  # body link along x
    assert th + eps == pytest.approx(0.0, abs=1e-10)
    assert abs(x) > 1e-2 * SCALE
    assert abs(y) < 1e-10 * SCALE


def test_asymmetric_swimmer_centred_square_drifts_sideways():
    """Control for the test above: with unequal arms the net rotation still vanishes (mirror
    symmetry of the loop holds for any chain) but the translation leaves the body axis."""
    sw = _swimmer(SCALE, SCALE, DRAG, 2.0 * DRAG, l3=0.6 * SCALE)
    eps = 0.8
    x, y, th = _run_gait(sw, _centred_square(eps), (0.0, 0.0, -eps))
    assert th + eps == pytest.approx(0.0, abs=1e-10)
    assert abs(y) > 1e-3 * SCALE
    assert abs(x) > 1e-2 * SCALE


@pytest.mark.slow
def test_square_gait_reverses_direction_at_large_amplitude():
    """Published qualitative result: for Purcell's square gait the direction of net motion
    reverses at large stroke amplitudes (found numerically by Becker, Koehler & Stone, J. Fluid
    Mech. 490, 15-35, 2003, and derived from the next-order correction terms by Wiezel & Or,
    arXiv:1603.02268, 2016, abstract). Equal links, ``xi_n = 2 xi_t``, centred square
    ``[-eps, eps]^2``: small squares move the swimmer the way the curvature ``K < 0`` says, and
    the reversal happens while the shape is still admissible, i.e. before the arm tips of the U
    shape ``(eps, eps)`` touch at ``eps = 2 pi / 3``."""
    l1 = SCALE
    sw = _swimmer(l1, l1, DRAG, 2.0 * DRAG)
    assert purcell_curvature(l1, l1, DRAG, 2.0 * DRAG) < 0

    def dx(eps):
        return _run_gait(sw, _centred_square(eps), (0.0, 0.0, -eps))[0]

    for eps in (0.3, 1.0, 1.6):
        assert dx(eps) < -1e-3 * l1
    touch = 2.0 * np.pi / 3.0
    assert dx(touch - 0.02) > 1e-2 * l1
    # one sign change in between (the reversal amplitude, ~2.016 rad here)
    eps_grid = np.linspace(1.6, touch - 0.02, 8)
    signs = np.sign([dx(e) for e in eps_grid])
    assert np.count_nonzero(np.diff(signs)) == 1
