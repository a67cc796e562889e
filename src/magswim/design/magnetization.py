"""Optimal magnetisation distribution ``(c1, c2)`` of the two-link swimmer (paper sec. IV-D).

Normalisation
-------------
``c_i`` is the *tangential magneto-viscous number of link i*,

    c_i = Mn_t,i = V_i h m_t,i B0 / (xi_n1 L_1^3 omega),

i.e. the paper's ``m_t^i`` measured in units of ``xi_n1 L_1^3 omega / (V h B0)`` (magnetic over
viscous torque at the forcing frequency). The swimmer is otherwise the paper's: equal links,
``xi_t / xi_n = 1/2``, ``m_n = 0``, passive joint, driven by ``(1, sin t)`` in units of ``B0`` and
``1/omega``. Displacements are in link lengths ``L_1`` per period. The paper's swimmer is
``(c1, c2) = (Mn_1, 2 Mn_1)`` (:func:`paper_choice`), where the two numbers have different
sources:

* ``c2 / c1 = 2`` is **the paper's own value** (:data:`PAPER_RATIO`; Grover et al., section
  "Optimal Swimmer": the fabrication limit on the magnetisation ratio, at which the optimum sits);
* ``Mn_1`` is **ours**: the paper does not state the magnetisation, the viscosity or the link
  thickness, so ``c1 = Mn_1`` is fitted to the paper's red loop by
  :func:`magswim.analysis.paper.fit_red_loop` (computed on first use and cached, never pasted).

The objective is the *steady* per-cycle displacement along ``X_w``, ``|x(t + T) - x(t)|`` on the
attracting periodic orbit, estimated in the brute-force sweep by the last of ``periods`` simulated
periods from ``q(0) = 0`` (one :func:`magswim.simulate.simulate_batch` call over the grid, in
lockstep tiles of 4 x 4 neighbouring cells: :func:`tile_order`, :func:`tile_chunks`) and
computed exactly (Newton on the stroboscopic map) in the local refinement.

Symmetries: ``(c1, c2) -> (-c1, -c2)`` turns the motion by pi (same ``|x|``), and swapping the
links ``(c1, c2) -> (c2, c1)`` reverses the swimmer (same ``|x|``), so the quadrant
``c1, c2 > 0`` with ``c2 >= c1`` holds everything for same-sign magnetisations; opposite signs
swim far less (``|x| < 1e-3`` L at ``c2 = -2 c1``). The feasible set of the paper's fabrication
constraint is ``1/r <= c2 / c1 <= r`` with ``r = max_ratio = 2``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize

from .._validate import (
    as_float_array,
    require_choice,
    require_finite,
    require_int,
    require_range,
)
from ..analysis.floquet import floquet_batch
from ..analysis.groups import (
    CARGO_RADIUS_MAX,
    HYDRO_MODELS,
    SBT_ASPECT_RATIO,
    check_hydro,
    group_swimmers,
    is_single,
)
from ..fields.program import classic
from ..model.swimmer import Swimmer
from ..simulate import Dop853, simulate_batch

__all__ = [
    "MagnetizationSweep",
    "Optimum",
    "sweep_magnetizations",
    "refine_optimum",
    "steady_displacement",
    "magnetization_cells",
    "PAPER_RATIO",
    "paper_choice",
    "paper_fit",
    "CARGO_RADIUS_MAX",
    "HYDRO_MODELS",
    "SBT_ASPECT_RATIO",
    "TILE",
    "tile_chunks",
    "tile_order",
]

TWO_PI = 2.0 * math.pi
#: ``c2 / c1`` of the paper's swimmer: the paper's own value (Grover et al., section "Optimal
#: Swimmer": the fabrication limit, chosen because ``|dx|`` keeps growing with the ratio)
PAPER_RATIO = 2.0


@functools.lru_cache(maxsize=1)
def paper_fit():
    """Our fit of ``Mn_1`` to the paper's red loop at the paper's ``c2 / c1 =``
    :data:`PAPER_RATIO` (:func:`magswim.analysis.paper.fit_red_loop` with its defaults; computed
    once per process and cached). Returns the :class:`~magswim.analysis.paper.LoopFit`."""
    from ..analysis.paper import fit_red_loop

    return fit_red_loop(magnetization_ratio=PAPER_RATIO)


def paper_choice() -> tuple[float, float]:
    """``(c1, c2)`` of the paper's swimmer in this normalisation (module docstring):
    ``c1 = Mn_1`` from :func:`paper_fit` (ours, fitted; the paper does not state it) and
    ``c2 = PAPER_RATIO * c1`` (the paper's ratio)."""
    c1 = float(paper_fit().magnetoviscous)
    return c1, PAPER_RATIO * c1


def __getattr__(name: str):
    # ``PAPER_CHOICE`` is computed on first access
    if name == "PAPER_CHOICE":
        return paper_choice()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _swimmers(c1, c2, drag_ratio: float) -> Swimmer:
    c = np.stack([np.asarray(c1, float).reshape(-1), np.asarray(c2, float).reshape(-1)], -1)
    return Swimmer.from_groups(magnetoviscous_t=c, drag_ratio=drag_ratio)


def _check_axis(name: str, v) -> np.ndarray:
    a = as_float_array(name, v, ndim_min=1)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array of magneto-viscous numbers, got "
                         f"shape {a.shape}")
    require_finite(name, a)
    return a


def _check_ratio(max_ratio):
    if max_ratio is None:
        return None
    r = float(require_range("max_ratio", max_ratio, ge=1.0))
    if not math.isfinite(r):
        raise ValueError(f"max_ratio must be a finite number >= 1, got {max_ratio!r}")
    return r


def feasible(c1, c2, max_ratio: float | None) -> np.ndarray:
    """``1/r <= c2/c1 <= r`` with same signs (all True when ``max_ratio`` is None)."""
    c1 = np.asarray(c1, float)
    c2 = np.asarray(c2, float)
    if max_ratio is None:
        return np.ones(np.broadcast_shapes(c1.shape, c2.shape), dtype=bool)
    same = c1 * c2 > 0
    a1, a2 = np.abs(c1), np.abs(c2)
    return same & (a2 <= max_ratio * a1 * (1 + 1e-12)) & (a1 <= max_ratio * a2 * (1 + 1e-12))


def magnetization_cells(c1, c2, *, drag_ratio: float = 0.5, periods: int = 20,
                        rtol: float = 1e-6, atol: float = 1e-9, hydro: str = "rft",
                        wall_gap: float | None = None, cargo_radius: float | None = None,
                        cargo_end: str = "tail") -> dict:
    """Transient per-cycle displacement for arrays ``c1, c2`` of any (equal) shape.

    One ``simulate_batch`` call from ``q(0) = 0`` (``hydro="rft"``), or one ``simulate`` per
    cell through the shared two-link table (``hydro="sbt"``, :data:`HYDRO_MODELS`;
    ``drag_ratio`` is then unused, ``wall_gap`` [L_1] puts a wall below the plane; with either
    model ``cargo_radius`` [L_1] puts a spherical cargo at ``cargo_end``, ``"tail"`` or
    ``"head"``, and each cell is simulated on its own: :func:`magswim.analysis.group_swimmers`);
    also the sweep cell function of :func:`sweep_magnetizations` (module-level, so picklable
    for :func:`magswim.sweeps.map`).

    Returns
    -------
    dict of arrays of ``c1.shape``
        ``dx``, ``dy`` [L_1] over the last period, ``residual`` [rad] the last stroboscopic
        step of the angles (how far from steady), ``first_dx`` [L_1] the paper's objective
        ``x(T)`` over the first period, ``efficiency`` the Lighthill efficiency of the last
        period (:mod:`magswim.analysis.efficiency`, :data:`EFFICIENCY_POINTS` points).
    """
    c1 = np.asarray(c1, float)
    c2 = np.asarray(c2, float)
    shape = np.broadcast_shapes(c1.shape, c2.shape)
    c1, c2 = np.broadcast_to(c1, shape), np.broadcast_to(c2, shape)
    n = int(np.prod(shape))
    check_hydro(hydro, wall_gap, cargo_radius, cargo_end)
    if is_single(hydro, cargo_radius):
        return _single_cells(group_swimmers(c1, c2, hydro=hydro, drag_ratio=drag_ratio,
                                            wall_gap=wall_gap, cargo_radius=cargo_radius,
                                            cargo_end=cargo_end), shape, periods, rtol, atol)
    T = TWO_PI
    # the last period on a uniform grid too: the periodic trapezoidal rule of the efficiency
    bounds, grid, save = _cell_grids(periods)
    u = classic(1.0, 1.0)
    if len(shape) == 2:
        # a grid: lockstep blocks of whole tiles of neighbouring cells (tile_order), each padded
        # with copies of its first cell; a cell's value depends on its tile only, so a sweep
        # chunked along tile boundaries equals the in-memory one (sweep_magnetizations aligns
        # its chunks)
        order, first = tile_order(shape)
        method = Dop853(rtol=rtol, atol=atol, blocks="given")
    else:
        # a few cells (refinement, single points): each on its own. Batches of >= 2 with a
        # writable (B, 4) start keep simulate_batch on one compiled specialisation (numba
        # specialises on read-only arrays, which a batch of 1 produces)
        order = np.arange(max(n, 2)) % n
        first = np.arange(n)
        method = Dop853(rtol=rtol, atol=atol, lockstep=False)
    sw = _swimmers(c1.ravel()[order], c2.ravel()[order], drag_ratio)
    tr = simulate_batch(sw, u, (0.0, periods * T), np.zeros((order.size, 4)), method=method,
                        save_at=save)
    idx = np.searchsorted(tr.t, bounds)
    q = tr.q[first][:, idx]
    last = q[:, -1] - q[:, -2]
    th_step = last[:, 2:]
    res = np.max(np.abs(th_step - TWO_PI * np.round(th_step / TWO_PI)), axis=1)
    eff = _lighthill(tr.q[first][:, np.searchsorted(tr.t, grid)], u(grid), sw[first],
                     last[:, :2], T)
    return {
        "dx": last[:, 0].reshape(shape),
        "dy": last[:, 1].reshape(shape),
        "residual": res.reshape(shape),
        "first_dx": (q[:, 1, 0] - q[:, 0, 0]).reshape(shape),
        "efficiency": eff.reshape(shape),
    }


#: cells per side of a lockstep tile of a 2-D sweep grid (``TILE**2 == Dop853.LANES``)
TILE = 4


def tile_order(shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The batch order of :func:`magnetization_cells`'s lockstep blocks for a 2-D grid of
    cells of ``shape``: ``TILE x TILE`` tiles from index ``(0, 0)`` (partial tiles at the far
    edges), each in row-major order and padded to ``Dop853.LANES`` entries with copies of its
    first cell (a copy leaves its block's steps unchanged).

    Returns
    -------
    order : (B,) int64
        Flat cell index of each batch entry (``B`` a multiple of ``Dop853.LANES``).
    first : (n,) int64
        The batch entry that holds each flat cell.
    """
    lanes = Dop853.LANES
    n1, n2 = shape
    i, j = np.unravel_index(np.arange(n1 * n2), shape)
    key = np.lexsort((j, i, j // TILE, i // TILE))  # by tile, then row-major inside
    tile = (i // TILE)[key] * (-(-n2 // TILE)) + (j // TILE)[key]
    groups = np.split(key, np.flatnonzero(np.diff(tile)) + 1)
    order = np.full(len(groups) * lanes, -1, dtype=np.int64)
    first = np.empty(n1 * n2, dtype=np.int64)
    for k, g in enumerate(groups):
        order[k * lanes:(k + 1) * lanes] = g[0]
        order[k * lanes:k * lanes + g.size] = g
        first[g] = k * lanes + np.arange(g.size)
    return order, first


def tile_chunks(chunks, shape: tuple, max_workers: int | None = None) -> dict:
    """:func:`magnetization_cells`'s sweep chunks, aligned with its lockstep tiles.

    ``chunks`` as :func:`magswim.sweeps.map` takes it (None, an int, or a mapping
    ``{"c1": n1, "c2": n2}``) for a grid of ``shape``; every valid size is rounded up to a
    multiple of :data:`TILE` (an axis left out is one chunk), so that no tile straddles two
    chunks and a chunked sweep equals the in-memory one cell for cell. None: whole ``c2`` rows,
    about four chunks per worker (as :func:`magswim.sweeps.map`'s default). Invalid values are
    passed on unchanged, for :func:`magswim.sweeps.map` to refuse in its words.
    """
    import os

    def up(c):
        if isinstance(c, bool) or not isinstance(c, int | np.integer) or c < 1:
            return c
        return int(TILE * -(-int(c) // TILE))

    n1, n2 = shape
    if chunks is None:
        workers = max_workers if isinstance(max_workers, int) and max_workers >= 1 else (
            os.cpu_count() or 1)
        rows = max(1, round(n1 / (4 * workers)))
        return {"c1": up(rows), "c2": n2}
    if isinstance(chunks, int | np.integer) and not isinstance(chunks, bool):
        return {"c1": up(chunks), "c2": up(chunks)}
    if isinstance(chunks, dict):
        return {k: up(v) for k, v in chunks.items()}
    return chunks


def _cell_grids(periods: int):
    """Period boundaries and the last period's uniform grid (the efficiency's trapezoidal
    rule), their union the saved times."""
    T = TWO_PI
    bounds = T * np.arange(periods + 1)
    grid = (periods - 1) * T + T * np.arange(EFFICIENCY_POINTS) / EFFICIENCY_POINTS
    return bounds, grid, np.union1d(bounds, grid)


def _single_cells(swimmers: list[Swimmer], shape, periods: int, rtol: float,
                  atol: float) -> dict:
    """:func:`magnetization_cells` of single swimmers (nonlocal or with a cargo,
    :func:`magswim.analysis.group_swimmers`): each cell simulated on its own through its
    two-link table (the same value whatever the chunking)."""
    from ..simulate import simulate

    bounds, grid, save = _cell_grids(periods)
    u = classic(1.0, 1.0)
    m = Dop853(rtol=rtol, atol=atol)
    out = {k: np.empty(len(swimmers)) for k in _CELL_OUTPUTS}
    for k, sw in enumerate(swimmers):
        tr = simulate(sw, u, (0.0, periods * TWO_PI), np.zeros(4), method=m, save_at=save)
        q = tr.q[np.searchsorted(tr.t, bounds)]
        last = q[-1] - q[-2]
        step = last[2:]
        out["dx"][k], out["dy"][k] = last[0], last[1]
        out["residual"][k] = np.max(np.abs(step - TWO_PI * np.round(step / TWO_PI)))
        out["first_dx"][k] = q[1, 0] - q[0, 0]
        out["efficiency"][k] = _lighthill(tr.q[None, np.searchsorted(tr.t, grid)], u(grid), sw,
                                          last[None, :2], TWO_PI)[0]
    return {k: v.reshape(shape) for k, v in out.items()}


_CELL_OUTPUTS = ("dx", "dy", "residual", "first_dx", "efficiency")

#: uniform points of the last period for the efficiency integrals of :func:`magnetization_cells`
EFFICIENCY_POINTS = 64


def _lighthill(q, u, sw: Swimmer, disp, T: float) -> np.ndarray:
    """Lighthill efficiency (:mod:`magswim.analysis.efficiency`) of each cell's last period from
    its states ``q (B, M, 4)`` on a uniform grid of the period, the field ``u (M, 2)`` there, the
    cells' swimmers ``(B,)`` and displacements ``disp (B, 2)``."""
    from ..analysis.efficiency import generalized_forces, translational_resistance
    from ..model.kinematics import rhs
    from ..simulate.dynamics import velocity

    th = np.swapaxes(q[..., 2:], 0, 1)  # (M, B, 2): grid first, so the swimmers broadcast
    uu = np.broadcast_to(u[:, None, :], (*th.shape[:2], 2))
    q_dot = rhs if sw.is_local else velocity  # a nonlocal cell: its table, as simulated
    power = np.einsum("mbi,mbi->mb", generalized_forces(th, uu, sw),
                      q_dot(th, uu, sw)[..., 2:]).mean(0)
    U = disp / T
    tow = np.einsum("bi,bij,bj->b", U, translational_resistance(th, sw).mean(0), U)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(power > 0, tow / power, np.nan)


def steady_displacement(c1, c2, *, drag_ratio: float = 0.5, transient_periods: int = 60,
                        tol: float = 1e-10, hydro: str = "rft",
                        wall_gap: float | None = None, cargo_radius: float | None = None,
                        cargo_end: str = "tail") -> np.ndarray:
    """Exact steady per-cycle displacement ``(..., 2)`` [L_1] on the periodic orbit (Newton on
    the stroboscopic map), for arrays ``c1, c2``; NaN where no orbit converged. ``hydro``: as
    :func:`magnetization_cells`."""
    c1 = np.asarray(c1, float)
    c2 = np.asarray(c2, float)
    shape = np.broadcast_shapes(c1.shape, c2.shape)
    check_hydro(hydro, wall_gap, cargo_radius, cargo_end)
    kw: dict[str, Any] = {"transient_periods": transient_periods, "tol": tol,
                          "harmonics": False, "rtol": 1e-10, "atol": 1e-12}
    b1, b2 = np.broadcast_to(c1, shape), np.broadcast_to(c2, shape)
    sw: Swimmer | list[Swimmer]
    if is_single(hydro, cargo_radius):  # one swimmer per cell, solved in turn (no batching)
        sw = group_swimmers(b1, b2, hydro=hydro, drag_ratio=drag_ratio, wall_gap=wall_gap,
                            cargo_radius=cargo_radius, cargo_end=cargo_end)
    else:
        sw = _swimmers(b1, b2, drag_ratio)
    r = floquet_batch(sw, classic(1.0, 1.0), **kw)
    d = np.where(r.converged[:, None], r.displacement, np.nan)
    return d.reshape(*shape, 2)


@dataclass(frozen=True)
class Optimum:
    """A (refined) optimum of the magnetisation sweep.

    Attributes
    ----------
    c1, c2 : float
        Magneto-viscous numbers (module docstring).
    dx : float [L_1]
        Steady per-cycle displacement along ``X_w`` (signed).
    ratio : float
        ``c2 / c1``.
    on_constraint : bool
        The ratio constraint is active.
    success : bool
    message : str
    n_evaluations : int
    """

    c1: float
    c2: float
    dx: float
    ratio: float
    on_constraint: bool
    success: bool = True
    message: str = ""
    n_evaluations: int = 0

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True, eq=False)
class MagnetizationSweep:
    """Brute-force sweep over ``(c1, c2)`` and its refined optimum.

    Attributes
    ----------
    c1 : (n1,) array, c2 : (n2,) array
        Grid axes (magneto-viscous numbers).
    dx, dy : (n1, n2) arrays [L_1]
        Per-cycle displacement over the last simulated period.
    residual : (n1, n2) array [rad]
        Last stroboscopic step (transient not settled where large).
    first_dx : (n1, n2) array [L_1]
        Displacement over the first period from ``q(0) = 0`` (the paper's literal objective).
    feasible : (n1, n2) bool array
        Ratio constraint satisfied.
    max_ratio : float or None
    best_grid : Optimum
        Best feasible grid cell.
    optimum : Optimum or None
        Local refinement from ``best_grid``.
    paper : dict
        ``c1, c2, dx`` at the paper's choice (:func:`paper_choice`: ``c2 / c1 = 2`` the paper's,
        ``c1 = Mn_1`` our fit to its red loop).
    periods : int
    drag_ratio : float
    efficiency : (n1, n2) array
        Lighthill efficiency of the last simulated period (dimensionless).
    objective : str
        What ``best_grid`` maximises: ``"speed"`` (``|dx|``) or ``"efficiency"``.
    hydro : str
        The hydrodynamic model (:data:`HYDRO_MODELS`): ``"rft"`` at ``drag_ratio`` or
        ``"sbt"`` (nonlocal; ``drag_ratio`` unused).
    """

    c1: np.ndarray
    c2: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    residual: np.ndarray
    first_dx: np.ndarray
    feasible: np.ndarray
    max_ratio: float | None
    best_grid: Optimum
    optimum: Optimum | None
    paper: dict
    periods: int
    drag_ratio: float
    info: dict = field(default_factory=dict)
    efficiency: np.ndarray | None = None
    objective: str = "speed"
    hydro: str = "rft"

    def to_dict(self) -> dict:
        return {
            "normalisation": "c_i = V_i h m_t,i B0 / (xi_n1 L1^3 omega); dx in L1 per period",
            "c1": self.c1.tolist(), "c2": self.c2.tolist(), "dx": self.dx.tolist(),
            "dy": self.dy.tolist(), "residual": self.residual.tolist(),
            "first_dx": self.first_dx.tolist(), "feasible": self.feasible.tolist(),
            "max_ratio": self.max_ratio, "best_grid": self.best_grid.to_dict(),
            "optimum": self.optimum.to_dict() if self.optimum else None, "paper": self.paper,
            "periods": self.periods, "drag_ratio": self.drag_ratio, "info": dict(self.info),
            "efficiency": None if self.efficiency is None else self.efficiency.tolist(),
            "objective": self.objective, "hydro": self.hydro,
        }

    def to_dataset(self):
        """As an ``xarray.Dataset`` (needs xarray)."""
        import xarray as xr

        dv = {k: (("c1", "c2"), getattr(self, k)) for k in
              ("dx", "dy", "residual", "first_dx", "feasible", "efficiency")
              if getattr(self, k) is not None}
        return xr.Dataset(dv, coords={"c1": self.c1, "c2": self.c2},
                          attrs={"max_ratio": -1.0 if self.max_ratio is None else self.max_ratio,
                                 "periods": self.periods, "drag_ratio": self.drag_ratio,
                                 "objective": self.objective, "hydro": self.hydro})


def refine_optimum(
    c1: float,
    c2: float,
    *,
    max_ratio: float | None = 2.0,
    bounds=((1e-3, 10.0), (1e-3, 10.0)),
    drag_ratio: float = 0.5,
    hydro: str = "rft",
    wall_gap: float | None = None,
    cargo_radius: float | None = None,
    cargo_end: str = "tail",
) -> Optimum:
    """Maximise the exact steady ``|dx|`` from a start ``(c1, c2)`` (``scipy.optimize``, SLSQP,
    with the linear ratio constraints ``c2 <= r c1`` and ``c1 <= r c2``). ``hydro``,
    ``wall_gap``, ``cargo_radius``, ``cargo_end``: as :func:`magnetization_cells`.

    Works in ``log c`` (the response spans decades); positive ``c`` only (use the symmetries in
    the module docstring for other signs).
    """
    r = _check_ratio(max_ratio)
    b = as_float_array("bounds", bounds)
    if b.shape != (2, 2) or np.any(b[:, 0] <= 0) or np.any(b[:, 1] <= b[:, 0]):
        raise ValueError(f"bounds must be ((lo1, hi1), (lo2, hi2)) with 0 < lo < hi, got "
                         f"{b.tolist()}")
    if not (c1 > 0 and c2 > 0):
        raise ValueError(f"refine_optimum needs c1, c2 > 0, got ({c1!r}, {c2!r})")
    count = [0]

    def f(z):
        count[0] += 1
        d = steady_displacement(math.exp(z[0]), math.exp(z[1]), drag_ratio=drag_ratio,
                                hydro=hydro, wall_gap=wall_gap, cargo_radius=cargo_radius,
                                cargo_end=cargo_end)
        v = abs(float(d[0]))
        return -v if math.isfinite(v) else 0.0

    cons = []
    if r is not None:
        lr = math.log(r)
        cons = [{"type": "ineq", "fun": lambda z: lr - (z[1] - z[0])},
                {"type": "ineq", "fun": lambda z: lr - (z[0] - z[1])}]
    z0 = np.log(np.clip([c1, c2], b[:, 0], b[:, 1]))
    sol = minimize(f, z0, method="SLSQP", bounds=np.log(b), constraints=cons,
                   options={"ftol": 1e-10, "eps": 1e-5, "maxiter": 100})
    x1, x2 = (float(v) for v in np.exp(sol.x))
    d = float(steady_displacement(x1, x2, drag_ratio=drag_ratio, hydro=hydro,
                                  wall_gap=wall_gap, cargo_radius=cargo_radius,
                                  cargo_end=cargo_end)[0])
    ratio = x2 / x1
    active = r is not None and (abs(math.log(ratio)) >= math.log(r) - 1e-6)
    return Optimum(x1, x2, d, ratio, bool(active), bool(sol.success), str(sol.message),
                   count[0] + 1)


def sweep_magnetizations(
    c1=None,
    c2=None,
    *,
    max_ratio: float | None = 2.0,
    periods: int = 20,
    drag_ratio: float = 0.5,
    refine: bool = True,
    objective: str = "speed",
    hydro: str = "rft",
    wall_gap: float | None = None,
    cargo_radius: float | None = None,
    cargo_end: str = "tail",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    store=None,
    scheduler=None,
    chunks=None,
    max_workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MagnetizationSweep:
    """Brute-force ``(c1, c2)`` sweep of the steady per-cycle displacement, then refinement.

    Parameters
    ----------
    c1, c2 : (n,) arrays, optional
        Grid axes of magneto-viscous numbers (default ``linspace(0.02, 1, 50)`` each).
    max_ratio : float >= 1 or None
        Fabrication constraint ``1/r <= c2/c1 <= r`` (the paper: 2); None for no constraint.
    periods : int >= 2
        Periods simulated from ``q(0) = 0``; the last one is measured.
    drag_ratio : float
        ``xi_t / xi_n``.
    refine : bool
        Refine the best feasible cell with :func:`refine_optimum` (positive ``c`` only; for the
        ``"speed"`` objective).
    objective : {"speed", "efficiency"}
        What the best cell maximises: ``|dx|`` per cycle (the paper's), or the Lighthill
        efficiency of the last period (:mod:`magswim.analysis.efficiency`).
    hydro : {"rft", "sbt"}
        Resistive force theory at ``drag_ratio`` (the paper's), or nonlocal slender-body
        hydrodynamics (:data:`HYDRO_MODELS`: links of aspect ratio :data:`SBT_ASPECT_RATIO`,
        each cell simulated on its own through the shared two-link table).
    wall_gap : float, optional
        A wall this far below the swimming plane [L_1] (``hydro="sbt"`` only; > the links'
        radius ``1 / SBT_ASPECT_RATIO``).
    cargo_radius : float, optional
        Every cell carries an unmagnetised spherical cargo of this radius [L_1] (in ``(0,
        CARGO_RADIUS_MAX]``, and at most half of ``wall_gap``), touching the end link at
        ``cargo_end`` (:class:`magswim.hydro.Cargo`; one shared table, built once). With ``"sbt"``
        it interacts with the links and the wall; with ``"rft"`` it is a Stokes sphere and the
        links get the drag of slender links of aspect ratio :data:`SBT_ASPECT_RATIO` in its fluid
        (:func:`magswim.analysis.group_swimmers`), each cell simulated on its own.
    cargo_end : {"tail", "head"}
        Beyond link 2 (``"tail"``) or before link 1 (``"head"``).
    rtol, atol : float
        Integrator tolerances of the sweep.
    store, scheduler, chunks, max_workers, progress
        With ``store`` (or a ``scheduler``) the grid runs through :func:`magswim.sweeps.map`
        (resumable, zarr or npz; see there); otherwise one in-process ``simulate_batch`` call.
        ``progress(done, total)`` is called with cell counts.

    Returns
    -------
    MagnetizationSweep
    """
    c1 = np.linspace(0.02, 1.0, 50) if c1 is None else _check_axis("c1", c1)
    c2 = np.linspace(0.02, 1.0, 50) if c2 is None else _check_axis("c2", c2)
    r = _check_ratio(max_ratio)
    require_choice("objective", objective, ("speed", "efficiency"))
    check_hydro(hydro, wall_gap, cargo_radius, cargo_end)
    require_int("periods", periods, ge=2)
    require_range("drag_ratio", drag_ratio, gt=0.0)
    require_range("rtol", rtol, gt=0.0, lt=1.0)
    require_range("atol", atol, gt=0.0)
    feas = feasible(c1[:, None], c2[None, :], r)
    if not np.any(feas):
        raise ValueError(f"no grid cell satisfies the ratio constraint 1/{r:g} <= c2/c1 <= {r:g}"
                         f" (c1 in [{c1.min():g}, {c1.max():g}], c2 in [{c2.min():g}, "
                         f"{c2.max():g}])")
    static: dict[str, Any] = {"drag_ratio": float(drag_ratio), "periods": int(periods),
                              "rtol": float(rtol), "atol": float(atol), "hydro": hydro,
                              "wall_gap": None if wall_gap is None else float(wall_gap)}
    if cargo_radius is not None:  # (only then: stores of sweeps without a cargo stay valid)
        static.update(cargo_radius=float(cargo_radius), cargo_end=cargo_end)
    nonlocal_kw: dict[str, Any] = {"wall_gap": wall_gap, "cargo_radius": cargo_radius,
                                   "cargo_end": cargo_end}
    if store is not None or scheduler is not None:
        from .. import sweeps

        ds = sweeps.map(magnetization_cells, {"c1": c1, "c2": c2}, static=static, store=store,
                        scheduler=scheduler, chunks=tile_chunks(chunks, (c1.size, c2.size),
                                                                max_workers),
                        max_workers=max_workers,
                        progress=progress,
                        outputs={k: "float64" for k in _CELL_OUTPUTS})
        out = {k: np.asarray(ds[k]) for k in _CELL_OUTPUTS}
    else:
        g1, g2 = np.meshgrid(c1, c2, indexing="ij")
        if progress is not None:
            progress(0, g1.size)
        out = magnetization_cells(g1, g2, **static)
        if progress is not None:
            progress(g1.size, g1.size)
    value = np.abs(out["dx"]) if objective == "speed" else out["efficiency"]
    score = np.where(feas & np.isfinite(value), value, -np.inf)
    # exchanging the links maps (c1, c2) to (c2, c1) with dx -> -dx, so on a symmetric grid the
    # best cells come in pairs that tie up to the integration error: report the one in the
    # paper's labelling (|c2| >= |c1|, link 2 the stronger) instead of letting rounding choose
    a1, a2 = np.meshgrid(np.abs(c1), np.abs(c2), indexing="ij")
    near = np.isfinite(score) & (score >= score.max() * (1.0 - 1e-6))
    canon = near & (a2 >= a1)
    score = np.where(canon if canon.any() else near, score, -np.inf)
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    bc1, bc2 = float(c1[i]), float(c2[j])
    best = Optimum(bc1, bc2, float(out["dx"][i, j]), bc2 / bc1 if bc1 else math.inf,
                   bool(r is not None and feas[i, j] and (
                       abs(bc2) >= r * abs(bc1) * (1 - 1e-9) or
                       abs(bc1) >= r * abs(bc2) * (1 - 1e-9))), True, "grid", int(feas.sum()))
    opt = None
    if refine and objective == "speed" and bc1 > 0 and bc2 > 0:
        lo = max(1e-3, 0.5 * min(c1[c1 > 0].min(), c2[c2 > 0].min()))
        hi = 2.0 * max(c1.max(), c2.max())
        opt = refine_optimum(bc1, bc2, max_ratio=r, bounds=((lo, hi), (lo, hi)),
                             drag_ratio=drag_ratio, hydro=hydro, **nonlocal_kw)
    pc1, pc2 = paper_choice()
    pd = float(steady_displacement(pc1, pc2, drag_ratio=drag_ratio, hydro=hydro,
                                   **nonlocal_kw)[0])
    return MagnetizationSweep(
        c1=c1, c2=c2, dx=out["dx"], dy=out["dy"], residual=out["residual"],
        first_dx=out["first_dx"], feasible=feas, max_ratio=r, best_grid=best, optimum=opt,
        paper={"c1": pc1, "c2": pc2, "dx": pd}, periods=int(periods),
        drag_ratio=float(drag_ratio),
        info={"rtol": rtol, "atol": atol, "wall_gap_L": None if wall_gap is None
              else float(wall_gap), "cargo_radius_L": None if cargo_radius is None
              else float(cargo_radius), "cargo_end": None if cargo_radius is None
              else cargo_end},
        efficiency=out["efficiency"], objective=objective, hydro=hydro,
    )
