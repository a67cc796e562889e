"""The question the paper left open: do the links' interaction and the wall change its swimmer?

:func:`compare_hydrodynamics` runs the paper's two-link swimmer (its links, magnetisation and
field, :mod:`magswim.presets`) under four hydrodynamic models of :mod:`magswim.hydro`:

* ``rft-paper``: resistive force theory with the paper's drag ratio ``xi_t / xi_n = 1/2``
  (the model of the paper and of the rest of magswim);
* ``rft-sbt``: resistive force theory with the slender-body coefficients of the links' aspect
  ratio (``xi_t / xi_n`` about 0.6 at ``L/a = 20``);
* ``sbt``: nonlocal slender-body hydrodynamics (the links' mutual interaction), free space;
* ``sbt-wall``: the same above a plane wall, for each centreline height ``gap`` (a swimmer
  resting on the bottom of its dish has ``gap`` about one radius);

and reports, for each: the steady displacement per cycle [m], the limit cycle's first
harmonics (amplitude [rad] and phase of each angle), the Floquet multipliers of the
stroboscopic map (by central differences of simulated periods, an independent route from the
variational equations of :mod:`magswim.analysis.floquet`, which are RFT-only), and the closure
error of the paper's rectangle (the distance [m] from the start to the end of the four sides,
paper eq. 14); for the wall, the gap at which the wall changes the speed by 10 %.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_float_array, require_int, require_range
from ..fields.program import classic
from ..hydro import SlenderBody, Wall, slender_body_coefficients
from ..model.swimmer import Swimmer
from ..presets import PAPER, get_preset, paper_swimmer
from ..simulate import Dop853, simulate
from .floquet import fit_harmonics

__all__ = ["CargoSweep", "HydroComparison", "ModelResult", "compare_hydrodynamics",
           "towing_speeds"]


@dataclass(frozen=True)
class ModelResult:
    """One hydrodynamic model's predictions for the paper's swimmer.

    Attributes
    ----------
    name : str
    description : str
    displacement : float, steady displacement per cycle along the swimming direction [m]
    amplitude : (2,) array, first-harmonic amplitude of theta_1, theta_2 [rad]
    phase : (2,) array, their phases [rad]
    multipliers : (2,) array, Floquet multipliers, largest modulus first (complex -> modulus)
    rectangle_closure : float, distance from the start to the end of the rectangle (the chain's
        centroid) [m]
    rectangle_side : float, the mean side length of that rectangle [m]
    gap : float or None, the wall's distance to the centreline plane [m]
    """

    name: str
    description: str
    displacement: float
    amplitude: np.ndarray
    phase: np.ndarray
    multipliers: np.ndarray
    rectangle_closure: float
    rectangle_side: float
    gap: float | None = None

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description,
                "displacement_m": self.displacement, "amplitude_rad": self.amplitude.tolist(),
                "phase_rad": self.phase.tolist(), "multipliers": self.multipliers.tolist(),
                "rectangle_closure_m": self.rectangle_closure,
                "rectangle_side_m": self.rectangle_side, "gap_m": self.gap}


@dataclass(frozen=True)
class HydroComparison:
    """:func:`compare_hydrodynamics`'s results.

    Attributes
    ----------
    radius : float, link radius [m]
    viscosity : float [Pa s]
    free : dict of name -> ModelResult, the three free-space models
    wall : list of ModelResult, ``sbt-wall`` at each gap (increasing)
    gap_10_percent : float or None
        The largest gap [m] at which the wall changes the speed by 10 % from the free-space
        slender-body value (log-linear interpolation between the computed gaps; None if the
        change stays below 10 % or above it over the whole range).
    info : dict, periods and tolerances used
    """

    radius: float
    viscosity: float
    free: dict
    wall: list
    gap_10_percent: float | None
    info: dict = field(default_factory=dict)

    @property
    def gaps(self) -> np.ndarray:
        return np.array([r.gap for r in self.wall])

    def to_dict(self) -> dict:
        return {"radius_m": self.radius, "viscosity_Pa_s": self.viscosity,
                "free": {k: v.to_dict() for k, v in self.free.items()},
                "wall": [r.to_dict() for r in self.wall],
                "gap_10_percent_m": self.gap_10_percent, "info": dict(self.info)}


def _swimmer(hydro) -> Swimmer:
    base = paper_swimmer()
    if hydro is None:
        return base
    return Swimmer(lengths=base.lengths, volumes=base.volumes, magnetization=base.magnetization,
                   m_t=base.m_t, m_n=base.m_n, stiffness=0.0, hydrodynamics=hydro)


def _period_map(sw: Swimmer, theta, T: float, method) -> np.ndarray:
    u = classic(PAPER.b0, PAPER.omega)
    q0 = np.concatenate([[0.0, 0.0], theta])
    return simulate(sw, u, (0.0, T), q0, method=method, save_at=[0.0, T]).q[-1, 2:]


def _one(name: str, description: str, sw: Swimmer, *, transient: int, side_periods: int,
         rtol: float, gap: float | None = None) -> ModelResult:
    method = Dop853(rtol=rtol, atol=rtol * 1e-2)
    u = classic(PAPER.b0, PAPER.omega)
    T = u.period
    assert T is not None  # classic() is periodic
    tr = simulate(sw, u, (0.0, transient * T), np.zeros(4), method=method,
                  points_per_period=64)
    disp = tr.per_period_displacement(T)[-1]
    idx = tr.period_indices(T)
    last = slice(idx[-2], idx[-1] + 1)
    h = fit_harmonics(tr.t[last], tr.theta[last], T)
    theta_star = tr.theta[-1]
    # Floquet multipliers: central differences of the stroboscopic map about the orbit
    step = 1e-6
    cols = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = step
        cols.append((_period_map(sw, theta_star + e, T, method)
                     - _period_map(sw, theta_star - e, T, method)) / (2 * step))
    mu = np.linalg.eigvals(np.stack(cols, -1))
    mu = mu[np.argsort(-np.abs(mu))]
    mult = np.where(np.abs(mu.imag) > 1e-12 * np.abs(mu), np.abs(mu), mu.real)
    rect = get_preset("paper-rectangle", periods_per_side=side_periods)
    rt = simulate(sw, rect.field, rect.t_span, rect.q0, method=method, points_per_period=16)
    # the corners: the chain's centroid where the field turns (period boundaries, saved)
    at = np.searchsorted(rt.t, [k * side_periods * T for k in range(5)])
    corners = rt.centroid()[np.minimum(at, len(rt.t) - 1)]
    sides = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    return ModelResult(name, description, float(np.hypot(*disp)), np.asarray(h.amplitude),
                       np.asarray(h.phase), mult, float(np.linalg.norm(corners[-1] - corners[0])),
                       float(sides.mean()), gap)


def compare_hydrodynamics(gaps=None, *, radius: float = PAPER.link_radius,
                          viscosity: float = PAPER.viscosity, points_per_link: int = 16,
                          transient: int = 30, side_periods: int = 10, rtol: float = 1e-9,
                          progress=None) -> HydroComparison:
    """Run the comparison of the module docstring.

    Parameters
    ----------
    gaps : (G,) array, optional
        Centreline heights above the wall [m], each > ``1.5 radius`` (default 8 values from
        ``2 radius`` to ``4 L`` on a log scale).
    radius : float
        Link radius ``a`` [m] (the paper's 0.25 mm: ``L/a = 20``).
    viscosity : float
        [Pa s] (the paper's glycerin).
    points_per_link : int
        Panels per link of the slender-body model.
    transient : int
        Periods run before measuring (from rest), >= 4.
    side_periods : int
        Periods per side of the rectangle (the paper: 10).
    rtol : float
        Integrator tolerance.
    progress : callable, optional
        ``progress(done, total)`` after each model.
    """
    L = PAPER.link_length
    a = float(require_range("radius", radius, gt=0.0, lt=L / 4))
    mu = float(require_range("viscosity", viscosity, gt=0.0, finite=True))
    require_int("transient", transient, ge=4)
    require_int("side_periods", side_periods, ge=1)
    if gaps is None:
        gaps = np.geomspace(2 * a, 4 * L, 8)
    g = np.sort(as_float_array("gaps", gaps, ndim_min=1))
    require_range("gaps", g, gt=1.5 * a, finite=True)
    xt, xn = slender_body_coefficients(mu, L / a)
    from ..hydro import RFT

    runs = [
        ("rft-paper", "RFT, the paper's drag ratio 1/2", _swimmer(None), None),
        ("rft-sbt", f"RFT, slender-body coefficients at L/a = {L / a:.3g}",
         _swimmer(RFT(xi_t=float(xt), xi_n=float(xn))), None),
        ("sbt", "slender body (links interacting), free space",
         _swimmer(SlenderBody(mu, a, points_per_link=points_per_link)), None),
    ] + [(f"sbt-wall {gi * 1e3:.3g} mm", f"slender body above a wall, gap {gi * 1e3:.3g} mm",
          _swimmer(SlenderBody(mu, a, points_per_link=points_per_link, wall=Wall(float(gi)))),
          float(gi)) for gi in g]
    out = []
    for i, (name, desc, sw, gap) in enumerate(runs):
        out.append(_one(name, desc, sw, transient=transient, side_periods=side_periods,
                        rtol=rtol, gap=gap))
        if progress is not None:
            progress(i + 1, len(runs))
    free = {r.name: r for r in out[:3]}
    wall = out[3:]
    ref = free["sbt"].displacement
    change = np.array([r.displacement / ref - 1.0 for r in wall])
    g10 = None
    big = np.abs(change) >= 0.1
    if big.any() and not big.all():
        k = int(np.nonzero(big)[0].max())  # the last gap with a >= 10 % change
        if k + 1 < len(wall):
            g0, g1 = wall[k].gap, wall[k + 1].gap
            assert g0 is not None and g1 is not None  # the wall models have their gaps
            x0, x1 = math.log(g0), math.log(g1)
            c0, c1 = abs(change[k]), abs(change[k + 1])
            g10 = float(math.exp(x0 + (0.1 - c0) * (x1 - x0) / (c1 - c0)))
    return HydroComparison(a, mu, free, wall, g10,
                           {"transient_periods": transient, "side_periods": side_periods,
                            "rtol": rtol, "points_per_link": points_per_link})


@dataclass(frozen=True)
class CargoSweep:
    """Towing speed of the paper's swimmer against the radius of a spherical cargo.

    Attributes
    ----------
    radii : (K,) array [m]
    speed : (K,) array, steady speed over the last period [m/s]
    free_speed : float, the speed without cargo [m/s]
    model : str, ``"rft-paper"`` or ``"sbt"``
    end : str, where the cargo sits (``"tail"`` or ``"head"``)
    """

    radii: np.ndarray
    speed: np.ndarray
    free_speed: float
    model: str
    end: str

    def to_dict(self) -> dict:
        return {"radii_m": self.radii.tolist(), "speed_m_s": self.speed.tolist(),
                "free_speed_m_s": self.free_speed, "model": self.model, "end": self.end}


def towing_speeds(radii, *, model: str = "rft-paper", end: str = "tail", periods: int = 12,
                  rtol: float = 1e-9, points: int = 192,
                  progress: Callable[[float], None] | None = None) -> CargoSweep:
    """Steady speed of the paper's swimmer towing a sphere (:class:`magswim.hydro.Cargo`) of
    each radius at one end, in the paper's RFT (a Stokes sphere without interaction) or the
    nonlocal slender-body model (the sphere's regularised point forces interacting with the
    links), see :mod:`magswim.hydro.cargo`.

    The swimmer ``paper_swimmer().replace(hydrodynamics=..., cargo=Cargo(a, ...))`` is
    integrated by :func:`magswim.simulate.simulate` (the two-link table of the chain with its
    cargo, compiled) from rest over ``periods`` periods of ``B0 (1, sin wt)``; the speed is that
    of the last period.

    Parameters
    ----------
    radii : (K,) array [m], each > 0
    model : {"rft-paper", "sbt"}
    end : {"tail", "head"}
    periods : int, >= 3
    rtol : float, the integrator's relative tolerance, in [1e-13, 1e-3]
    points : int, the sphere's surface points in the nonlocal model (:class:`Cargo`)
    progress : callable, optional
        Called with the fraction done after each radius.
    """
    from .._validate import require_choice
    from ..hydro import RFT, Cargo

    r = as_float_array("radii", radii, ndim_min=1)
    require_range("radii", r, gt=0.0, finite=True)
    require_choice("model", model, ("rft-paper", "sbt"))
    require_int("periods", periods, ge=3)
    require_range("rtol", rtol, ge=1e-13, le=1e-3)
    sw = paper_swimmer()
    hyd = (RFT(xi_t=tuple(sw.xi_t), xi_n=tuple(sw.xi_n)) if model == "rft-paper"
           else SlenderBody(PAPER.viscosity, PAPER.link_radius))
    u = classic(PAPER.b0, PAPER.omega)
    T = u.period
    method = Dop853(rtol=rtol, atol=rtol * 1e-4 * float(sw.lengths[0]))

    def speed(cargo):
        tr = simulate(sw.replace(hydrodynamics=hyd, cargo=cargo), u, (0.0, periods * T),
                      np.zeros(4), method=method, save_at=[(periods - 1) * T, periods * T])
        return float(np.hypot(*(tr.q[1, :2] - tr.q[0, :2]))) / T

    free = speed(None)
    speeds = []
    for i, a in enumerate(r):
        speeds.append(speed(Cargo(float(a), PAPER.viscosity, end, points=points)))
        if progress is not None:
            progress((i + 1) / r.size)
    return CargoSweep(r, np.array(speeds), free, model, end)
