"""Swimming efficiency over a cycle: dissipated power, Lighthill efficiency, cost of transport.

At low Reynolds number the power the fluid dissipates equals, at every instant, the power the
external generalised forces put in (the quasi-static balance ``R(theta) z = Q``, so
``z . R z = Q . z``): with the generalised velocity ``z = (p_1_dot, theta_dot_1..N)`` and
``Q = (0, 0, tau_1 + s_1, ..., tau_N + s_N)`` (a uniform field exerts no net force; each link
gets the magnetic couple ``tau_i = V_i (M_i x B)_z`` and the joint springs' generalised force
``s = -dU/dtheta``),

    P(t) = sum_i (tau_i + s_i) theta_dot_i            [W]

whatever the hydrodynamic model. Over one cycle of period ``T``:

* ``mean_power = (1/T) int_0^T P dt`` (the spring part averages to zero on a periodic orbit);
* ``U = Delta p / T``, the mean velocity of the reference point (any material point gives the
  same mean velocity on a periodic orbit);
* ``tow_power = U . Rbar U`` with ``Rbar = (1/T) int_0^T R_pp(theta(t)) dt``, the cycle average
  of the translational resistance of the chain (the force to drag the swimmer rigidly, in its
  instantaneous shape, at ``U``); for resistive force theory ``R_pp = sum_i L_i (xi_t t_i t_i^T +
  xi_n n_i n_i^T)``;
* the **Lighthill efficiency** ``eta = tow_power / mean_power`` (Lighthill 1952; Childress,
  *Mechanics of swimming and flying*, 1981, ch. 3), dimensionless, invariant under the
  swimmer's dimensionless scaling (a run twice as fast has four times the power and the tow
  power);
* the **energy per body length** ``E_cycle / (|Delta p| / L_total)`` [J]: the energy spent per
  body length travelled (``inf`` for a swimmer that does not move: less than ``1e-12`` body
  lengths per cycle).

The integrals use the trapezoidal rule on a uniform grid of the cycle (spectrally accurate for
a smooth periodic integrand), with the states on that grid from the trajectory's dense output
and the velocities from the model (exact, not differenced).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validate import require_int
from ..model.kinematics import rhs
from ..model.swimmer import Swimmer
from ..simulate.trajectory import Trajectory

__all__ = ["Efficiency", "efficiency", "generalized_forces", "translational_resistance"]


@dataclass(frozen=True)
class Efficiency:
    """Power and efficiency of one cycle (module docstring for the definitions).

    Attributes
    ----------
    t0 : float, start of the cycle [s]
    period : float, ``T`` [s]
    mean_power : float, mean dissipated power [W]
    energy_per_cycle : float, ``mean_power * T`` [J]
    displacement : (2,) array, of the reference point over the cycle [m]
    mean_velocity : (2,) array, ``displacement / T`` [m/s]
    mean_speed : float [m/s]
    tow_power : float, power to drag the swimmer rigidly at its mean velocity [W]
    lighthill_efficiency : float, ``tow_power / mean_power`` [-]
    body_length : float, total length of the chain [m]
    energy_per_body_length : float [J]
    """

    t0: float
    period: float
    mean_power: float
    energy_per_cycle: float
    displacement: np.ndarray
    mean_velocity: np.ndarray
    mean_speed: float
    tow_power: float
    lighthill_efficiency: float
    body_length: float
    energy_per_body_length: float

    def to_dict(self) -> dict:
        """Plain numbers with their units in the keys."""
        return {
            "t0_s": self.t0, "period_s": self.period, "mean_power_W": self.mean_power,
            "energy_per_cycle_J": self.energy_per_cycle,
            "displacement_m": self.displacement.tolist(),
            "mean_velocity_m_s": self.mean_velocity.tolist(), "mean_speed_m_s": self.mean_speed,
            "tow_power_W": self.tow_power, "lighthill_efficiency": self.lighthill_efficiency,
            "body_length_m": self.body_length,
            "energy_per_body_length_J": self.energy_per_body_length,
        }


def generalized_forces(theta, u, swimmer: Swimmer) -> np.ndarray:
    """The external generalised forces on the link angles: magnetic couples plus springs.

    Parameters
    ----------
    theta : (..., N) array [rad]
    u : (..., 2) array, the field ``(Bx, By)`` [T]
    swimmer : Swimmer (a single parameter set)

    Returns
    -------
    (..., N) array [N m]: ``tau_i + s_i`` (the position components of ``Q`` are zero).
    """
    return swimmer.torques(theta, u)


def translational_resistance(theta, swimmer: Swimmer) -> np.ndarray:
    """``R_pp (..., 2, 2)`` [N s/m]: force to drag the chain rigidly, in its shape ``theta``,
    per unit velocity: by resistive force theory (``sum_i L_i (xi_t t t^T + xi_n n n^T)``), or
    for a swimmer that goes the model's way (a nonlocal model, a cargo) the translational block
    of its resistance (the cargo included): the two-link table that ``simulate`` integrates
    (:func:`magswim.simulate.dynamics.two_link_table`) for N = 2, else
    :meth:`magswim.model.Swimmer.resistance`."""
    if not swimmer.is_local:
        if swimmer.n_links == 2:
            from ..simulate.dynamics import two_link_table

            return two_link_table(swimmer).resistance(theta)[..., :2, :2]
        return swimmer.resistance(theta)[..., :2, :2]
    th = np.asarray(theta, float)
    L = swimmer.lengths
    xt, xn = swimmer.xi_t * L, swimmer.xi_n * L
    c, s = np.cos(th), np.sin(th)
    r = np.empty((*th.shape[:-1], 2, 2))
    r[..., 0, 0] = (xt * c * c + xn * s * s).sum(-1)
    r[..., 0, 1] = r[..., 1, 0] = ((xt - xn) * c * s).sum(-1)
    r[..., 1, 1] = (xt * s * s + xn * c * c).sum(-1)
    return r


def efficiency(trajectory: Trajectory, period: float | None = None, *, cycle: int = -1,
               points: int = 512,
               resistance: Callable[[np.ndarray], np.ndarray] | None = None) -> Efficiency:
    """Power and efficiency of one cycle of a simulated motion.

    Parameters
    ----------
    trajectory : Trajectory
        A single swimmer's motion spanning at least one full period (saved period boundaries,
        as :func:`magswim.simulate.simulate` saves them for a periodic field).
    period : float, optional
        ``T`` [s]; default the field's period.
    cycle : int
        Which full cycle (``-1``: the last, usually the steady one).
    points : int
        Uniform quadrature points per cycle, 16..100000.
    resistance : callable, optional
        ``theta (M, N) -> R_pp (M, 2, 2)`` [N s/m] of another hydrodynamic model; default the
        swimmer's own: resistive force theory with its coefficients
        (:func:`translational_resistance`), or the position block of
        :func:`magswim.hydro.chain_resistance` for a nonlocal swimmer.

    Returns
    -------
    Efficiency
    """
    if not isinstance(trajectory, Trajectory):
        raise ValueError(f"trajectory must be a Trajectory, got {type(trajectory).__name__}")
    sw = trajectory.swimmer
    if sw.batch_shape:
        raise ValueError("efficiency takes a single swimmer's trajectory")
    require_int("points", points, ge=16, le=100_000)
    idx = trajectory.period_indices(period)
    if len(idx) < 2:
        raise ValueError("the trajectory spans less than one full period")
    n_cycles = len(idx) - 1
    if not -n_cycles <= cycle < n_cycles:
        raise ValueError(f"cycle must be in [{-n_cycles}, {n_cycles - 1}] (the trajectory has "
                         f"{n_cycles} full cycles), got {cycle}")
    k = cycle % n_cycles
    t0, t1 = float(trajectory.t[idx[k]]), float(trajectory.t[idx[k + 1]])
    T = t1 - t0
    t = t0 + T * np.arange(points) / points  # the periodic trapezoidal rule
    q = trajectory.at(t)
    u = trajectory.field(t)
    th = q[:, 2:]
    if sw.is_local:
        theta_dot = rhs(th, u, sw)[:, 2:]
    else:  # the swimmer's own (nonlocal) hydrodynamics
        from ..simulate.dynamics import velocity

        theta_dot = velocity(th, u, sw)[:, 2:]
    power = np.einsum("mi,mi->m", generalized_forces(th, u, sw), theta_dot)
    mean_power = float(power.mean())
    disp = trajectory.q[idx[k + 1], :2] - trajectory.q[idx[k], :2]
    U = disp / T
    if resistance is not None:
        Rpp = np.asarray(resistance(th), float)
    else:
        Rpp = translational_resistance(th, sw)  # the swimmer's model, with its cargo
    if Rpp.shape != (points, 2, 2):
        raise ValueError(f"resistance must return shape ({points}, 2, 2), got {Rpp.shape}")
    tow = float(U @ Rpp.mean(0) @ U)
    length = float(sw.total_length)
    dist = float(np.hypot(*disp)) / length
    moved = dist > 1e-12  # below: rounding of a swimmer that does not move
    return Efficiency(
        t0=t0, period=T, mean_power=mean_power, energy_per_cycle=mean_power * T,
        displacement=disp, mean_velocity=U, mean_speed=float(np.hypot(*U)), tow_power=tow,
        lighthill_efficiency=tow / mean_power if mean_power > 0 else math.nan,
        body_length=length,
        energy_per_body_length=mean_power * T / dist if moved else math.inf)
