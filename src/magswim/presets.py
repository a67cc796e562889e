"""Named scenarios: a swimmer, a field program, a time span and an initial state.

The paper's swimmer (Grover et al., section III-V): two equal links of a 1 cm swimmer, RFT drag
ratio ``xi_t / xi_n = 1/2``, tangential magnetisation ratio ``c2 / c1 = 2``, ``m_n = 0``, driven by
``B0 (1, sin wt)`` with ``B0 = 30 G`` and ``w = 2 pi rad/s`` in glycerin. The paper does not state
the magnetisation itself; we set it through the magneto-viscous number of link 1,
``Mn_1 = V h c_1 B0 / (xi_n L^3 w) = 0.1``, which reproduces the paper's red loop
``0.35 sin(wt - 1.817), 0.53 sin(wt - 0.7186)`` as the steady orbit to within 0.01 in amplitude
and 0.02 rad in phase (``magswim.analysis.fit_red_loop`` fits it: ``Mn_1 = 0.0997``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .fields.program import FieldProgram, classic, switched
from .model.drag import slender_body_drag
from .model.swimmer import Swimmer

__all__ = ["Scenario", "PRESETS", "get_preset", "paper_swimmer", "magnetic_filament", "PAPER"]


@dataclass(frozen=True)
class PaperConditions:
    """The paper's stated and inferred conditions (SI)."""

    link_length: float = 5e-3  # [m], two links of a 1 cm swimmer
    link_radius: float = 0.25e-3  # [m] (not stated; sets volume and slender-body drag)
    viscosity: float = 1.41  # [Pa s], glycerin at 20 C
    drag_ratio: float = 0.5  # xi_t / xi_n
    magnetization_ratio: float = 2.0  # c2 / c1
    b0: float = 3e-3  # [T] (30 G)
    omega: float = 2 * math.pi  # [rad/s]
    magnetoviscous: float = 0.1  # Mn_1 (inferred, see module docstring)
    omega_slow_factor: float = 0.1  # turn in place: w_slow = w / 10
    red_loop: tuple = (0.35, -1.817, 0.53, -0.7186)  # amplitude, phase of theta1, theta2
    floquet_multipliers: tuple = (0.0603, 0.000083147)


PAPER = PaperConditions()


def paper_swimmer(
    magnetoviscous: float = PAPER.magnetoviscous,
    magnetization_ratio: float = PAPER.magnetization_ratio,
    m_n=0.0,
    drag_ratio: float = PAPER.drag_ratio,
    b0: float = PAPER.b0,
    omega: float = PAPER.omega,
) -> Swimmer:
    """The paper's two-link swimmer in SI units.

    The magnetisation ``h`` is chosen so that link 1 has the magneto-viscous number
    ``magnetoviscous`` under a forcing ``(b0, omega)``; link 2 has ``magnetization_ratio`` times
    link 1's tangential magnetisation (``m_t = (1, ratio)``).
    """
    L = PAPER.link_length
    r = PAPER.link_radius
    _, xi_n_link = slender_body_drag(PAPER.viscosity, L / r)
    xi_n = float(xi_n_link)
    vol = math.pi * r**2 * L
    h = float(magnetoviscous) * xi_n * L**3 * omega / (vol * b0)
    return Swimmer(
        lengths=[L, L], volumes=[vol, vol], magnetization=h,
        m_t=[1.0, float(magnetization_ratio)], m_n=m_n,
        xi_t=drag_ratio * xi_n, xi_n=xi_n, stiffness=0.0,
    )


@dataclass(frozen=True)
class Scenario:
    """Everything :func:`magswim.simulate.simulate` needs, with a description."""

    name: str
    description: str
    swimmer: Swimmer
    field: FieldProgram
    t_span: tuple[float, float]
    q0: np.ndarray
    extras: dict = dataclasses.field(default_factory=dict)


def _translation(periods: int = 10) -> Scenario:
    sw = paper_swimmer()
    T = 2 * math.pi / PAPER.omega
    return Scenario(
        "paper-translation",
        "Paper's two-link swimmer (c2/c1 = 2, xi_t/xi_n = 1/2, Mn_1 = 0.1) under "
        "B0 (1, sin wt), B0 = 3 mT, w = 2 pi rad/s: translation along X_w",
        sw, classic(PAPER.b0, PAPER.omega), (0.0, periods * T), np.zeros(4),
    )


def _equal(periods: int = 10) -> Scenario:
    sw = paper_swimmer(magnetization_ratio=1.0)
    T = 2 * math.pi / PAPER.omega
    return Scenario(
        "paper-equal",
        "Two equal, equally magnetised links (c2/c1 = 1) under B0 (1, sin wt): no net motion "
        "by the exchange symmetry of the links",
        sw, classic(PAPER.b0, PAPER.omega), (0.0, periods * T), np.zeros(4),
    )


def _turn(periods: int = 10) -> Scenario:
    sw = paper_swimmer()
    T = 2 * math.pi / PAPER.omega
    w_slow = PAPER.omega * PAPER.omega_slow_factor
    return Scenario(
        "paper-turn",
        "Turn in place: u_rot = R_{w_slow t} B0 (1, sin wt) with w_slow = w/10 (paper, sec. V-D)",
        sw, classic(PAPER.b0, PAPER.omega).rotating(w_slow), (0.0, periods * T), np.zeros(4),
    )


def _rectangle(periods_per_side: int = 10) -> Scenario:
    sw = paper_swimmer()
    T = 2 * math.pi / PAPER.omega
    u = classic(PAPER.b0, PAPER.omega)
    times = [k * periods_per_side * T for k in range(5)]
    prog = switched([u.rotated(k * math.pi / 2) for k in range(4)], times)
    return Scenario(
        "paper-rectangle",
        "Rectangle: the field's constant and oscillating parts turn by pi/2 at t_1..t_3 "
        f"(paper eq. 14), {periods_per_side} periods per side",
        sw, prog, (0.0, times[-1]), np.zeros(4),
    )


def _elastic_chain(n_links: int = 10, periods: int = 5) -> Scenario:
    L = 1e-3
    r = 0.05e-3
    xi_t, xi_n = slender_body_drag(1.0, L / r)
    vol = math.pi * r**2 * L
    omega = 2 * math.pi * 2.0
    b0 = 5e-3
    torque = float(xi_n) * L**3 * omega
    # head link magnetised (Mn = 1), the rest passive, elasto-viscous number 2
    mt = np.zeros(n_links)
    mt[0] = 1.0
    h = torque / (vol * b0)
    sw = Swimmer(
        lengths=np.full(n_links, L), volumes=np.full(n_links, vol), magnetization=h, m_t=mt,
        m_n=0.0, xi_t=float(xi_t), xi_n=float(xi_n), stiffness=2.0 * torque,
    )
    T = 2 * math.pi / omega
    return Scenario(
        "elastic-chain",
        f"{n_links}-link elastic tail behind a magnetic head (Mn = 1, elasto-viscous number 2) "
        "under B0 (1, sin wt), 5 mT, 2 Hz",
        sw, classic(b0, omega), (0.0, periods * T), np.zeros(n_links + 2),
    )


def magnetic_filament(
    n_links: int = 40,
    sperm_number: float = 3.0,
    magnetoviscous: float = 1.0,
    total_length: float = 4e-3,
    viscosity: float = 1.0,
    b0: float = 5e-3,
    omega: float = 2 * math.pi,
) -> Swimmer:
    """An elastic magnetic filament discretised into ``n_links`` equal links (the stiff case).

    A rod of length ``total_length`` [m] and bending stiffness ``EI`` becomes joint springs
    ``k = EI / l`` with ``l = total_length / n_links``; ``EI`` follows from the sperm number
    ``Sp = total_length (xi_n omega / EI)^(1/4)``. Only the first (head) link is magnetised, with
    magneto-viscous number ``magnetoviscous`` referred to the whole filament
    (``mu B0 / (xi_n total_length^3 omega)``). The fastest bending mode relaxes at about
    ``omega (n_links / Sp)^4``, so the system gets stiff like ``N^4``.
    """
    n = int(n_links)
    if n < 2:
        raise ValueError(f"n_links must be >= 2, got {n_links}")
    ell = total_length / n
    radius = total_length / 200.0
    xi_t_link, xi_n_link = slender_body_drag(viscosity, total_length / radius)
    xi_t, xi_n = float(xi_t_link), float(xi_n_link)
    ei = xi_n * omega * (total_length / sperm_number) ** 4
    vol = math.pi * radius**2 * ell
    mu = magnetoviscous * xi_n * total_length**3 * omega / b0
    mt = np.zeros(n)
    mt[0] = 1.0
    return Swimmer(
        lengths=np.full(n, ell), volumes=np.full(n, vol), magnetization=mu / vol, m_t=mt,
        m_n=0.0, xi_t=xi_t, xi_n=xi_n, stiffness=ei / ell,
    )


PRESETS = {
    "paper-translation": _translation,
    "paper-equal": _equal,
    "paper-turn": _turn,
    "paper-rectangle": _rectangle,
    "elastic-chain": _elastic_chain,
}


def get_preset(name: str, **kwargs) -> Scenario:
    """Build a named :class:`Scenario` (``PRESETS`` lists the names)."""
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    return PRESETS[name](**kwargs)
