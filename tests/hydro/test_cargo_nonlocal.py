"""The cargo in the nonlocal model: a sphere of regularised point forces solved with the links.

References
----------
* Stokes (1851) and Kirchhoff: the isolated sphere's drags ``6 pi mu a`` and ``8 pi mu a^3``
  (the calibration's targets, :func:`magswim.hydro.sphere_calibration`).
* Faxen's series for a sphere translating parallel to a plane wall (Happel & Brenner, *Low
  Reynolds number hydrodynamics*, 1965, eq. 7-4.39) and the leading reflection ``1 + (a/h)^3 /
  8`` for its spin about the wall normal (Jeffery 1915): predictions of the image system for the
  calibrated sphere.
* The method of reflections (Happel & Brenner ch. 6): two bodies of translational resistances
  ``zeta_1``, ``zeta_2`` far apart, moving together, have the total resistance ``zeta_1 +
  zeta_2 - 2 zeta_1 zeta_2 G + O(G^2)`` with ``G`` the Oseen tensor between them, ``1 / (4 pi mu
  r)`` along the line of centres and ``1 / (8 pi mu r)`` across it.
* Purcell's scallop theorem (Am. J. Phys. 45, 3 (1977)): reciprocal strokes give no net motion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from magswim.hydro import (
    RFT,
    Cargo,
    SlenderBody,
    Wall,
    cargo_resistance,
    chain_resistance,
    kinematic_velocity,
    rotation_transform,
    sphere_calibration,
    sphere_points,
    stokeslet_matrix,
)

MU = 1.0


def _isolated(n, wall_height=None):
    """Translational (x, y) and rotational drag of the calibrated unit sphere, optionally above
    a wall at the centre height ``wall_height``."""
    c, r = sphere_calibration(n)
    X = np.array(sphere_points(n)) * r
    eps = c * math.sqrt(4 * math.pi / n)
    P = X if wall_height is None else X + np.array([0.0, 0.0, wall_height])
    M = stokeslet_matrix(P, eps, MU, wall=wall_height is not None)
    U = np.zeros((3 * n, 3))
    U[0::3, 0] = 1.0
    U[1::3, 1] = 1.0
    U[0::3, 2] = -X[:, 1]
    U[1::3, 2] = X[:, 0]
    F = np.linalg.solve(M, U)
    spin = np.sum(X[:, 0] * F[1::3, 2] - X[:, 1] * F[0::3, 2])
    return F[0::3, 0].sum(), F[1::3, 1].sum(), spin


@pytest.mark.parametrize("n", [96, 192])
def test_the_calibrated_sphere_has_stokes_drags_and_faxen_wall_factors(n):
    fx, fy, spin = _isolated(n)
    assert fx == pytest.approx(6 * math.pi, rel=1e-10)
    assert spin == pytest.approx(8 * math.pi, rel=1e-10)
    # the lattice's anisotropy (a prediction: calibrated along x only)
    assert abs(fy / fx - 1) < 1e-3
    rows = []
    for h in (2.0, 3.0, 5.0):
        wx, _, wspin = _isolated(n, h)
        ft, fr = Cargo(1.0, MU, wall=Wall(h)).wall_factors()
        rows.append((h, wx / fx / ft - 1, wspin / spin / fr - 1))
    print(f"\ncalibrated sphere, {n} points, near a wall: h/a, error vs Faxen, vs 1 + x^3/8:",
          [tuple(round(float(v), 5) for v in r) for r in rows])
    for _, e_t, e_r in rows:
        assert abs(e_t) < 0.005 and abs(e_r) < 0.005
    # the test can fail: the wall raises the drag by 40 % at h = 2a
    assert _isolated(n, 2.0)[0] > 1.3 * fx


def test_far_apart_the_sphere_and_the_chain_interact_by_the_first_reflection():
    """A straight chain with a cargo on a long tether (standoff): the interaction part of the
    resistance against the first reflection ``-2 zeta_c zeta_s G``, with the chain's own
    resistance and the isolated sphere's drags; the relative error falls like 1/distance."""
    n = 96
    L = np.array([1.0, 1.0])
    sb = SlenderBody(MU, 0.05, points_per_link=12)
    th = np.zeros(2)
    R0 = chain_resistance(th, L, sb)
    a = 0.1
    fx, fy, _ = _isolated(n)
    zx, zy = fx * MU * a, fy * MU * a
    errs = []
    for D in (10.0, 20.0, 40.0, 80.0):
        R = chain_resistance(th, L, sb, Cargo(a, MU, standoff=D, points=n))
        r = 1.0 + D + a  # chain centre (x = 1) to sphere centre (x = 2 + D + a)
        want_x = R0[0, 0] + zx - 2 * R0[0, 0] * zx / (4 * math.pi * MU * r)
        want_y = R0[1, 1] + zy - 2 * R0[1, 1] * zy / (8 * math.pi * MU * r)
        errs.append(((R[0, 0] - want_x) / (want_x - R0[0, 0] - zx),
                     (R[1, 1] - want_y) / (want_y - R0[1, 1] - zy)))
    errs = np.abs(np.array(errs))
    print("\nfirst reflection, relative error of the interaction at D = 10, 20, 40, 80 L_1:",
          errs.round(5).tolist())
    assert np.all(errs[-1] < 0.01)
    assert np.all(errs[1:] < 0.7 * errs[:-1])  # falling with the distance (about 1/D)


@pytest.mark.parametrize("wall", [None, Wall(2e-3)])
def test_symmetric_positive_definite_and_rotation_covariant(wall):
    L = np.array([5e-3, 4e-3, 3e-3])
    sb = SlenderBody(1.41, 2.5e-4, points_per_link=8, wall=wall)
    th = np.array([0.2, 0.9, 0.1])
    for end in ("tail", "head"):
        cargo = Cargo(5e-4, 1.41, end, points=64)
        R = chain_resistance(th, L, sb, cargo)
        assert np.array_equal(R, R.T)  # reciprocal theorem, by construction
        assert np.linalg.eigvalsh(R).min() > 0
        T = rotation_transform(0.61, 3)
        assert np.allclose(chain_resistance(th + 0.61, L, sb, cargo), T @ R @ T.T, rtol=0,
                           atol=1e-11 * np.abs(R).max())


def test_interaction_screens_the_sphere_and_converges_with_points():
    """Adding a body only adds dissipation (Helmholtz's minimum dissipation theorem: the flow
    with the sphere, continued rigidly inside it, is admissible without it), so the chain with
    its cargo resists more than the chain alone in every direction; towing (the translational
    block) costs less than the chain's plus the isolated Stokes sphere's, the sphere being
    partly screened by the links. The resistance converges as the surface points are
    refined."""
    L = np.array([5e-3, 5e-3])
    sb = SlenderBody(1.41, 2.5e-4)
    th = np.array([0.0, 0.7])
    D = np.diag([1.0, 1.0, 1 / L[0], 1 / L[0]])  # all entries in N s/m
    R0 = chain_resistance(th, L, sb)
    ref = chain_resistance(th, L, sb, Cargo(5e-4, 1.41, points=384))
    sum_ = R0 + cargo_resistance(th, L, Cargo(5e-4, 1.41))
    # > 0; the smallest (5e-7 of the largest) is link 2 turning about the sphere's centre,
    # which only spins the sphere
    assert np.linalg.eigvalsh(D @ (ref - R0) @ D).min() > 1e-9 * np.abs(D @ ref @ D).max()
    assert np.linalg.eigvalsh((sum_ - ref)[:2, :2]).min() > 0.05 * np.abs(ref[:2, :2]).max()
    errs = {n: float(np.abs(chain_resistance(th, L, sb, Cargo(5e-4, 1.41, points=n)) - ref).max()
            / np.abs(ref).max()) for n in (48, 192)}
    print("\ncargo points -> max error against 384 points:", errs)
    assert errs[192] < 1e-4 and errs[192] < errs[48]


def test_a_vanishing_cargo_leaves_the_nonlocal_chain():
    L = np.array([5e-3, 5e-3])
    sb = SlenderBody(1.41, 2.5e-4)
    th = np.array([0.0, 0.7])
    R0 = chain_resistance(th, L, sb)
    d = [np.abs(chain_resistance(th, L, sb, Cargo(a, 1.41, points=48)) - R0).max()
         / np.abs(R0).max() for a in (1e-4, 1e-5, 1e-6)]
    print("\ncargo radius 0.1, 0.01, 0.001 mm -> relative change of R:", d)
    assert d[2] < 1e-3 and d[2] < d[1] < d[0]


def _net(model, cargo, period=1.0):
    L = np.array([1.0, 1.0])
    w = 2 * math.pi / period

    def f(t, y):
        th = np.array([y[2], y[2] + 0.2 + 0.9 * math.sin(w * t)])
        return kinematic_velocity(th, [0.9 * w * math.cos(w * t)], L, model, cargo)[:3]

    sol = solve_ivp(f, (0.0, period), np.zeros(3), method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.parametrize("model", [RFT(0.5, 1.0), SlenderBody(MU, 0.05, points_per_link=8)])
def test_scallop_theorem_with_a_cargo(model):
    net = _net(model, Cargo(0.2, MU, points=48))
    assert np.abs(net).max() < 1e-8, net


def test_a_cargo_must_share_the_models_fluid_and_wall():
    L = np.array([5e-3, 5e-3])
    th = np.zeros(2)
    with pytest.raises(ValueError, match="cargo.viscosity = 2.0 Pa s differs"):
        chain_resistance(th, L, SlenderBody(1.41, 2.5e-4), Cargo(5e-4, 2.0))
    with pytest.raises(ValueError, match="differs from the model's wall"):
        chain_resistance(th, L, SlenderBody(1.41, 2.5e-4, wall=Wall(2e-3)),
                         Cargo(5e-4, 1.41, wall=Wall(3e-3)))
    with pytest.raises(ValueError, match="has no wall"):
        chain_resistance(th, L, SlenderBody(1.41, 2.5e-4), Cargo(5e-4, 1.41, wall=Wall(3e-3)))
    with pytest.raises(ValueError, match=r"wall.gap must be >= 2 radius"):
        chain_resistance(th, L, SlenderBody(1.41, 2.5e-4, wall=Wall(8e-4)), Cargo(5e-4, 1.41))
    with pytest.raises(ValueError, match="points must be even"):
        Cargo(5e-4, 1.41, points=63)
    with pytest.raises(ValueError, match="standoff"):
        Cargo(5e-4, 1.41, standoff=-1.0)
    with pytest.raises(ValueError, match="moment must be two numbers"):
        Cargo(5e-4, 1.41, moment=(1.0, 2.0, 3.0))
    # the model's wall is taken when the cargo has none: as giving it explicitly
    w = Wall(2e-3)
    assert np.array_equal(
        chain_resistance(th, L, RFT(0.5, 1.0, wall=w), Cargo(5e-4, 1.41)),
        chain_resistance(th, L, RFT(0.5, 1.0, wall=w), Cargo(5e-4, 1.41, wall=w)))
