"""A spherical cargo rigidly attached to one end of the chain.

The sphere (radius ``a``) sits on the axis of the end link, ``d = standoff`` beyond its end (0:
touching it): beyond the distal end of link N (``end="tail"``, centre ``p_{N+1} + (a + d)
t_N``) or before the free end of link 1 (``end="head"``, centre ``p_1 - (a + d) t_1``), and
turns with that link. Its generalised velocity map ``J_c`` takes ``z = (p1_dot, theta_dot)`` to
the sphere's centre velocity and spin::

    tail:  v_c = p1_dot + sum_{i<N} L_i n_i theta_dot_i + (L_N + a + d) n_N theta_dot_N,
           w_c = theta_dot_N
    head:  v_c = p1_dot - (a + d) n_1 theta_dot_1,   w_c = theta_dot_1

Two hydrodynamic descriptions, chosen by the chain's model (:func:`magswim.hydro.chain_resistance`):

* **With resistive force theory** (:class:`magswim.hydro.RFT`) the cargo adds ``J_c^T R_s J_c``
  to the chain's generalised resistance, ``R_s = diag(f_t 6 pi mu a, f_t 6 pi mu a, f_r 8 pi mu
  a^3)`` (Stokes 1851: translation; Kirchhoff: rotation), a Stokes sphere without hydrodynamic
  interaction with the links (the resistive-force-theory picture) (:func:`cargo_resistance`).
  Next to a plane wall parallel to the swimming plane, the sphere's centre at the height ``h``
  of the plane:

  - translation parallel to the wall, Faxen's series (Happel & Brenner, *Low Reynolds number
    hydrodynamics*, 1965, eq. 7-4.39): ``f_t = 1 / (1 - 9/16 x + 1/8 x^3 - 45/256 x^4 - 1/16
    x^5)``, ``x = a / h``;
  - rotation about the wall normal, leading order of the reflection series (Jeffery 1915;
    Happel & Brenner sec. 7-4): ``f_r = 1 + x^3 / 8``.

  Both need ``h >= 2a`` here (within about 1 % of the exact results there, see Brenner 1961
  and Goldman, Cox & Brenner 1967).
* **With the nonlocal model** (:class:`magswim.hydro.SlenderBody`) the sphere is ``points``
  regularised point forces on its surface (the method of regularised Stokeslets, Cortez, Fauci
  & Medovikov 2005), solved together with the links' panels, so the sphere and the links
  interact (and both with the wall's images). The point set is a Fibonacci lattice on the upper
  hemisphere and its mirror image in the swimming plane (so that in free space the panels'
  out-of-plane forces vanish exactly, as without cargo), fixed in the frame of the link it is
  attached to. Its blob ``eps = c h_s`` (``h_s = (4 pi a^2 / points)^{1/2}`` the mean spacing)
  and the radius ``r a`` it sits on are calibrated once per ``points`` so that the isolated
  sphere's free-space drags are exactly Stokes's ``6 pi mu a`` and Kirchhoff's ``8 pi mu a^3``
  (:func:`sphere_calibration`; this removes the method's known O(eps) shift of the effective
  radius). Its wall corrections and its interaction with the links are then predictions
  (tested against Faxen's series and the method of reflections).

In both, the wall is the chain model's (``RFT(..., wall=...)`` records one,
``SlenderBody(..., wall=...)`` resolves it); a cargo's own ``wall`` must be None or the same.
A magnetised cargo (``moment``, fixed in the frame of its link) adds its couple ``(mu_c x
B)_z`` to that link's torque (:meth:`Cargo.moment_on_link`; :class:`magswim.model.Swimmer` does
this for a swimmer with ``cargo=``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from .._validate import (
    as_float_array,
    require_choice,
    require_finite,
    require_int,
    require_range,
)
from .models import RFT, SlenderBody, Wall

__all__ = ["Cargo", "cargo_map", "cargo_resistance", "resolve_cargo", "sphere_calibration",
           "sphere_points"]


@dataclass(frozen=True)
class Cargo:
    """A sphere at one end of the chain (module docstring).

    Parameters
    ----------
    radius : float
        ``a`` [m], > 0.
    viscosity : float
        ``mu`` [Pa s], > 0 (with a :class:`magswim.hydro.SlenderBody` chain it must be the
        model's).
    end : {"tail", "head"}
        Beyond the distal end of link N, or before the free end of link 1.
    wall : Wall or None
        A plane wall parallel to the swimming plane ``wall.gap`` below the sphere's centre;
        ``wall.gap >= 2 radius``. None takes the chain model's wall (if any).
    standoff : float
        ``d`` [m], >= 0: the gap along the link's axis between the link's end and the sphere
        (0: touching; a tethered cargo further out).
    moment : (float, float)
        The cargo's magnetic moment [A m^2] in the frame of its link, ``(mu_t, mu_n)`` along the
        link's tangent and normal (0 for a non-magnetic cargo).
    points : int
        Surface points of the sphere in the nonlocal model, even, 16..2000 (unused with RFT).
    """

    radius: float
    viscosity: float
    end: str = "tail"
    wall: Wall | None = None
    standoff: float = 0.0
    moment: tuple[float, float] = (0.0, 0.0)
    points: int = 192

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius",
                           float(require_range("radius", self.radius, gt=0.0, finite=True)))
        object.__setattr__(self, "viscosity", float(require_range(
            "viscosity", self.viscosity, gt=0.0, finite=True)))
        require_choice("end", self.end, ("tail", "head"))
        if self.wall is not None:
            if not isinstance(self.wall, Wall):
                raise ValueError(f"wall must be a Wall or None, got {type(self.wall).__name__}")
            _check_gap(self.wall, self.radius)
        object.__setattr__(self, "standoff", float(require_range(
            "standoff", self.standoff, ge=0.0, finite=True)))
        mom = as_float_array("moment", self.moment)
        if mom.shape != (2,):
            raise ValueError(f"moment must be two numbers (mu_t, mu_n) [A m^2], got shape "
                             f"{mom.shape}")
        require_finite("moment", mom)
        object.__setattr__(self, "moment", (float(mom[0]), float(mom[1])))
        pts = require_int("points", self.points, ge=16, le=2000)
        if pts % 2:
            raise ValueError(f"points must be even (a hemisphere and its mirror image), got "
                             f"{pts}")
        object.__setattr__(self, "points", pts)

    @property
    def arm(self) -> float:
        """``a + d`` [m]: the distance from the link's end to the sphere's centre."""
        return self.radius + self.standoff

    def wall_factors(self) -> tuple[float, float]:
        """``(f_t, f_r)``: the wall's factors on the translational and rotational drag (1 in
        free space)."""
        if self.wall is None:
            return 1.0, 1.0
        x = self.radius / self.wall.gap
        ft = 1.0 / (1.0 - 9.0 / 16.0 * x + x**3 / 8.0 - 45.0 / 256.0 * x**4 - x**5 / 16.0)
        return ft, 1.0 + x**3 / 8.0

    def body_resistance(self) -> np.ndarray:
        """``R_s (3, 3)``: ``diag(6 pi mu a f_t, 6 pi mu a f_t, 8 pi mu a^3 f_r)`` [N s/m, N s/m,
        N m s] for ``(v_x, v_y, w)``."""
        ft, fr = self.wall_factors()
        a, mu = self.radius, self.viscosity
        return np.diag([6 * np.pi * mu * a * ft, 6 * np.pi * mu * a * ft,
                        8 * np.pi * mu * a**3 * fr])

    def link(self, n_links: int) -> int:
        """Index of the link the cargo is attached to (``N - 1`` for the tail, 0 for the
        head)."""
        return n_links - 1 if self.end == "tail" else 0

    def moment_on_link(self, n_links: int) -> tuple[np.ndarray, np.ndarray]:
        """The cargo's moment as per-link additions ``(mu_t (N,), mu_n (N,))`` [A m^2] (zero
        except on its link): a moment fixed in a link's frame acts exactly as the link's own."""
        mt, mn = np.zeros(n_links), np.zeros(n_links)
        mt[self.link(n_links)] = self.moment[0]
        mn[self.link(n_links)] = self.moment[1]
        return mt, mn

    def to_dict(self) -> dict:
        """Plain-Python dict (SI), inverse :meth:`from_dict`."""
        return {"radius": self.radius, "viscosity": self.viscosity, "end": self.end,
                "wall": None if self.wall is None else {"gap": float(self.wall.gap)},
                "standoff": self.standoff, "moment": list(self.moment), "points": self.points}

    @classmethod
    def from_dict(cls, d: dict) -> Cargo:
        """Inverse of :meth:`to_dict`."""
        if not isinstance(d, dict):
            raise ValueError(f"cargo must be a dict as Cargo.to_dict writes it, got {d!r}")
        kw = dict(d)
        w = kw.pop("wall", None)
        try:
            return cls(**kw, wall=None if w is None else Wall(**w))
        except TypeError as exc:
            raise ValueError(f"cargo dict {d!r} does not describe a Cargo: {exc}") from None


def _check_gap(wall: Wall, radius: float) -> None:
    if wall.gap < 2.0 * radius:
        raise ValueError(f"wall.gap must be >= 2 radius = {2 * radius!r} m for a cargo (its "
                         f"wall corrections: Faxen's series, or the sphere's surface points "
                         f"well above the wall), got {wall.gap!r}")


def resolve_cargo(model: RFT | SlenderBody, cargo: Cargo) -> Cargo:
    """The cargo with the chain model's wall (module docstring), checked against the model:
    its viscosity (for a SlenderBody) and its wall must agree."""
    if not isinstance(cargo, Cargo):
        raise ValueError(f"cargo must be a Cargo or None, got {type(cargo).__name__}")
    if isinstance(model, SlenderBody) and not math.isclose(cargo.viscosity, model.viscosity,
                                                           rel_tol=1e-12):
        raise ValueError(f"cargo.viscosity = {cargo.viscosity!r} Pa s differs from the model's "
                         f"viscosity {model.viscosity!r} Pa s (one fluid)")
    if model.wall is None:
        if cargo.wall is not None and isinstance(model, SlenderBody):
            raise ValueError(f"cargo.wall = {cargo.wall!r} but the SlenderBody model has no wall "
                             "(give the wall to the model: SlenderBody(..., wall=Wall(gap)))")
        return cargo
    if cargo.wall is not None and cargo.wall != model.wall:
        raise ValueError(f"cargo.wall = {cargo.wall!r} differs from the model's wall "
                         f"{model.wall!r} (one wall; leave cargo.wall None to take the model's)")
    _check_gap(model.wall, cargo.radius)
    return replace(cargo, wall=model.wall)


def _theta(theta, n_links: int) -> np.ndarray:
    th = as_float_array("theta", theta, ndim_min=1)
    require_finite("theta", th)
    if th.shape[-1] != n_links:
        raise ValueError(f"theta must have N = {n_links} angles along its last axis (as many as "
                         f"lengths), got shape {th.shape}")
    return th


def cargo_map(theta: npt.ArrayLike, lengths: npt.ArrayLike, cargo: Cargo) -> np.ndarray:
    """``J_c (..., 3, N+2)``: from ``z = (p1_dot, theta_dot)`` to the cargo's centre velocity
    [m/s] and spin [rad/s]."""
    if not isinstance(cargo, Cargo):
        raise ValueError(f"cargo must be a Cargo, got {type(cargo).__name__}")
    L = as_float_array("lengths", lengths, ndim_min=1)
    require_range("lengths", L, gt=0.0, finite=True)
    n = L.size
    th = _theta(theta, n)
    nx, ny = -np.sin(th), np.cos(th)
    J = np.zeros((*th.shape[:-1], 3, n + 2))
    J[..., 0, 0] = J[..., 1, 1] = 1.0
    a = cargo.arm
    if cargo.end == "tail":
        arm = L.copy()
        arm[-1] += a
        J[..., 0, 2:] = arm * nx
        J[..., 1, 2:] = arm * ny
        J[..., 2, 2 + n - 1] = 1.0
    else:
        J[..., 0, 2] = -a * nx[..., 0]
        J[..., 1, 2] = -a * ny[..., 0]
        J[..., 2, 2] = 1.0
    return J


def cargo_resistance(theta: npt.ArrayLike, lengths: npt.ArrayLike, cargo: Cargo) -> np.ndarray:
    """The Stokes sphere's share ``J_c^T R_s J_c (..., N+2, N+2)`` of the generalised resistance
    (units as :func:`magswim.hydro.chain_resistance`; no interaction with the links, the RFT
    picture); symmetric positive semi-definite."""
    C = np.sqrt(np.diag(cargo.body_resistance()))[:, None] * cargo_map(theta, lengths, cargo)
    return np.swapaxes(C, -1, -2) @ C  # C^T C: symmetric by construction


# ---------------------------------------------------------------------- the nonlocal sphere
@functools.lru_cache(maxsize=16)
def _unit_points(n: int) -> np.ndarray:
    m = n // 2
    i = np.arange(m) + 0.5
    z = i / m  # a Fibonacci lattice on the upper hemisphere (equal areas)
    az = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    up = np.stack([r * np.cos(az), r * np.sin(az), z], -1)
    out = np.concatenate([up, up * np.array([1.0, 1.0, -1.0])])
    out.setflags(write=False)
    return out


def sphere_points(points: int) -> np.ndarray:
    """The unit sphere's surface points ``(points, 3)`` used for a cargo in the nonlocal model:
    a Fibonacci lattice on the upper hemisphere (``z > 0``) followed by its mirror image."""
    n = require_int("points", points, ge=16, le=2000)
    if n % 2:
        raise ValueError(f"points must be even, got {n}")
    return _unit_points(n)


def _isolated_drags(n: int, c: float, r: float) -> tuple[float, float]:
    """Translational and rotational drag of the isolated unit sphere of ``n`` regularised
    Stokeslets on radius ``r`` with blob ``c`` times the spacing, over Stokes's and Kirchhoff's
    (``6 pi``, ``8 pi``; mu = 1), minus 1."""
    from .stokeslets import stokeslet_matrix

    X = _unit_points(n) * r
    M = stokeslet_matrix(X, c * math.sqrt(4.0 * math.pi / n), 1.0)
    U = np.zeros((3 * n, 2))
    U[0::3, 0] = 1.0  # translation along x
    U[0::3, 1] = -X[:, 1]  # rotation about z
    U[1::3, 1] = X[:, 0]
    F = np.linalg.solve(M, U)
    torque = np.sum(X[:, 0] * F[1::3, 1] - X[:, 1] * F[0::3, 1])
    return F[0::3, 0].sum() / (6.0 * math.pi) - 1.0, torque / (8.0 * math.pi) - 1.0


@functools.lru_cache(maxsize=16)
def _calibration(n: int) -> tuple[float, float]:
    from scipy.optimize import fsolve

    sol, _, ier, msg = fsolve(lambda p: _isolated_drags(n, p[0], p[1]), [0.45, 0.97],
                              xtol=1e-13, full_output=True)
    if ier != 1 or max(abs(v) for v in _isolated_drags(n, *sol)) > 1e-10:
        raise RuntimeError(f"the sphere's calibration with {n} points failed: {msg}")
    return float(sol[0]), float(sol[1])


def sphere_calibration(points: int) -> tuple[float, float]:
    """``(c, r)``: the nonlocal sphere's blob over its mean point spacing and the radius of its
    points over the sphere's, ``eps = c (4 pi a^2 / points)^{1/2}`` and points on the sphere of
    radius ``r a``, fitted (once per ``points``) so that the isolated sphere of regularised
    Stokeslets has exactly Stokes's translational drag ``6 pi mu a`` and Kirchhoff's rotational
    drag ``8 pi mu a^3`` in free space (to 1e-10). With one parameter only (``r = 1``) the
    rotational drag is off by 2 % at 192 points and converges slowly (about ``points^-0.3``)."""
    sphere_points(points)
    return _calibration(int(points))
