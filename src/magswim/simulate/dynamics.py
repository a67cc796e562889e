"""The swimmer's own dynamics outside the compiled RFT kernels: ``q_dot`` of a single swimmer
under its hydrodynamics and cargo (:func:`velocity`), its generalised forces
(:func:`link_torques`), and the two-link tables those use (:func:`two_link_table`, cached).

The equations of motion are the quasi-static balance of :mod:`magswim.hydro.chain`,

    q_dot = R(theta)^{-1} (0, 0, tau(theta, B(t))),

with ``R`` the swimmer's resistance under its model with its cargo
(:meth:`magswim.model.Swimmer.resistance`) and the generalised forces ``tau_i = mu_t,i (c_i B_y
- s_i B_x) - mu_n,i (c_i B_x + s_i B_y)`` [N m] (the magnetic couples, ``mu = V h m``
:attr:`magswim.model.Swimmer.moments_t`, ``_n``, plus a magnetised cargo's moment on its link)
plus the joint springs ``-dU/dtheta`` (:meth:`magswim.model.Swimmer.torques`).

For N = 2 the resistance is tabulated once per ``(lengths, model, cargo)``
(:func:`magswim.hydro.tabulate_two_link` at ``tol =`` :data:`TABLE_TOL` on
``|theta_2 - theta_1| <=`` :data:`TABLE_PHI_MAX`; :data:`CACHE_SIZE` tables are kept, least
recently used dropped first); for N > 2 it is assembled and solved at every evaluation
(:func:`magswim.hydro.chain_velocity`). A joint angle beyond a table's range is a
:class:`TableRangeError`. :mod:`magswim.simulate.nonlocal_path` integrates these swimmers.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict

import numpy as np
from threadpoolctl import threadpool_limits

from ..hydro import RFT, TwoLinkTable, chain_velocity, tabulate_two_link
from ..model.kinematics import rhs as rft_rhs
from ..model.swimmer import Swimmer
from .methods import IntegrationError

__all__ = ["CACHE_SIZE", "TABLE_PHI_MAX", "TABLE_TOL", "TableRangeError", "check_single",
           "clear_table_cache", "describe", "link_torques", "range_message", "two_link_table",
           "velocity"]

TABLE_TOL = 1e-10
"""Tolerance of the two-link tables (relative to ``max |D R D|``; the table reports the error it
reached, usually far below: 1.3e-13 for the paper's swimmer at degree 64)."""
TABLE_PHI_MAX = 0.9 * math.pi
"""Half-width [rad] of the tabulated joint-angle range of nonlocal models (the default of
``tabulate_two_link``); RFT tables (a cargo swimmer's) cover the whole circle, ``pi``."""
CACHE_SIZE = 32
"""Tables kept (least recently used dropped first)."""

_TWO_PI = 2.0 * math.pi
_TABLES: OrderedDict = OrderedDict()


def describe(swimmer: Swimmer) -> str:
    """The swimmer's hydrodynamics in words (:meth:`magswim.model.Swimmer.describe_hydrodynamics`):
    the model's repr, or RFT with its coefficients, and the cargo if any."""
    return swimmer.describe_hydrodynamics()


def check_single(swimmer: Swimmer) -> None:
    """Refuse anything but a single swimmer (``batch_shape ()``), in one line."""
    if not isinstance(swimmer, Swimmer):
        raise ValueError(f"swimmer must be a Swimmer, got {type(swimmer).__name__}")
    if swimmer.batch_shape:
        raise ValueError(f"a single swimmer (batch_shape ()) is needed, got batch_shape "
                         f"{swimmer.batch_shape}")


def two_link_table(swimmer: Swimmer) -> TwoLinkTable:
    """The two-link table of a single two-link swimmer's hydrodynamics (cached).

    Parameters
    ----------
    swimmer : Swimmer
        ``N = 2``, ``batch_shape == ()``, any ``hydrodynamics`` (None tabulates its RFT) and
        any cargo (tabulated with the chain).

    Returns
    -------
    TwoLinkTable
        :func:`magswim.hydro.tabulate_two_link` at :data:`TABLE_TOL` and
        :data:`TABLE_PHI_MAX`, built on the first call for these lengths, this model and this
        cargo and reused afterwards.
    """
    check_single(swimmer)
    if swimmer.n_links != 2:
        raise ValueError(f"the two-link table needs N = 2 links, got N = {swimmer.n_links}")
    model = swimmer.hydro_model
    cargo = swimmer.cargo
    if cargo is not None:  # the resistance does not depend on the cargo's moment
        cargo = dataclasses.replace(cargo, moment=(0.0, 0.0))
    # RFT has no folding limit (no interaction between the links): the whole circle
    phi_max = math.pi if isinstance(model, RFT) else TABLE_PHI_MAX
    key = (tuple(float(v) for v in swimmer.lengths), model, cargo, phi_max, TABLE_TOL)
    table = _TABLES.get(key)
    if table is None:
        with threadpool_limits(limits=1, user_api="blas"):  # small matrices
            table = tabulate_two_link(swimmer.lengths, model, cargo, phi_max=phi_max,
                                      tol=TABLE_TOL)
        _TABLES[key] = table
        while len(_TABLES) > CACHE_SIZE:
            _TABLES.popitem(last=False)
    else:
        _TABLES.move_to_end(key)
    return table


def clear_table_cache() -> None:
    """Forget every cached two-link table."""
    _TABLES.clear()


def link_torques(theta, u, swimmer: Swimmer) -> np.ndarray:
    """Generalised forces on the angles, ``(..., N)`` [N m]: magnetic couples (the cargo's
    included) plus joint springs, :meth:`magswim.model.Swimmer.torques` (``theta (..., N)``
    [rad], ``u (..., 2)`` [T])."""
    return swimmer.torques(theta, u)


class TableRangeError(IntegrationError, ValueError):
    """A joint angle outside the two-link table's range: in the initial state (bad input, so a
    ValueError) or reached during the run (the links fold onto each other; an
    :class:`IntegrationError`, which ``simulate_batch(..., on_failure="nan")`` marks).
    ``during_run`` tells the two apart."""

    def __init__(self, message: str, during_run: bool = True):
        super().__init__(message)
        self.during_run = bool(during_run)

    def __reduce__(self):  # keeps ``during_run`` through a process pool
        return type(self), (str(self), self.during_run)


def range_message(phi: float, t: float | None, table: TwoLinkTable) -> str:
    when = "" if t is None else f" at t = {t:.9g} s"
    return (f"the joint angle theta_2 - theta_1 = {phi:.6g} rad (modulo 2 pi){when} is outside "
            f"the two-link table's range [-{table.phi_max:.6g}, {table.phi_max:.6g}] rad "
            f"(|theta_2 - theta_1| <= {table.phi_max / math.pi:.3g} pi; the links fold onto "
            "each other beyond it)")


def velocity(theta, u, swimmer: Swimmer) -> np.ndarray:
    """``q_dot`` of a single swimmer under its own hydrodynamics.

    Parameters
    ----------
    theta : (..., N) array
        Absolute link angles [rad].
    u : (..., 2) array
        Field [T].
    swimmer : Swimmer
        A single parameter set with any ``hydrodynamics``: RFT swimmers use
        :func:`magswim.model.kinematics.rhs`, nonlocal ones the two-link table (N = 2, as
        :func:`simulate_nonlocal`) or :func:`magswim.hydro.chain_velocity` (N > 2).

    Returns
    -------
    (..., N+2) array
        ``(x_dot [m/s], y_dot [m/s], theta_dot_1..N [rad/s])``.
    """
    check_single(swimmer)
    if swimmer.is_local:
        return rft_rhs(theta, u, swimmer)
    th = np.asarray(theta, dtype=float)
    tq = link_torques(th, u, swimmer)
    th, tq = np.broadcast_arrays(th, tq)
    if swimmer.n_links != 2:
        with threadpool_limits(limits=1, user_api="blas"):
            return chain_velocity(th, swimmer.lengths, tq, swimmer.hydro_model, swimmer.cargo)
    table = two_link_table(swimmer)
    phi, inside = table.joint_angle(th)
    bad = ~inside
    if np.any(bad):
        raise ValueError(range_message(float(phi[bad].reshape(-1)[0]), None, table))
    th2 = np.stack([th[..., 0], th[..., 0] + phi], axis=-1)
    return table.velocity(th2, tq)
