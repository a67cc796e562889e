"""Integration methods: strategy objects that own their work, and the one registry of names.

A method is a small frozen object, validated on construction, that integrates a packed
:class:`Problem` (one swimmer) with :meth:`Method.solve` and a :class:`BatchProblem` (many) with
:meth:`Method.solve_batch`; :func:`magswim.simulate.simulate` and
:func:`magswim.simulate.simulate_batch` build the problem and call the method, nothing else.

* :class:`Dop853` - compiled adaptive Dormand-Prince 8(5,3), the default of ``simulate``; in
  batches it runs blocks of similar samples in lockstep, vectorised (:mod:`._lanes`).
* :class:`Dopri5` - compiled adaptive Dormand-Prince 5(4) (the default of ``simulate_batch``).
* :class:`RK4` - compiled fixed-step classical Runge-Kutta.
* :class:`Scipy` - ``scipy.integrate.solve_ivp`` on the compiled right-hand side; user events
  and the stiff methods (``Radau``, ``BDF``, ``LSODA``) for stiff elastic chains.
* :class:`Radau5` - compiled stiff Radau IIA of order 5 (:mod:`._radau`) with the exact
  Jacobian and O(N) Newton solves through the chain's mechanics: the method for stiff elastic
  chains.

The three compiled methods are one Runge-Kutta core (:mod:`._core`) with three tableaus
(:mod:`._tableau`).

Names (the Python API, the TOML configuration and the CLI use this registry): ``dop853``,
``dopri5``, ``rk4``, ``scipy:DOP853``, ``scipy:RK45``, ``scipy:RK23``, ``scipy:Radau``,
``scipy:BDF``, ``scipy:LSODA``, ``radau5`` (:data:`METHOD_NAMES`); any other name is refused
with the list of these.

Absolute tolerances: the position components are scaled by the first link's length, so
``atol`` is in "link lengths" for ``x, y`` and in radians for the angles.
"""

from __future__ import annotations

import difflib
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._validate import require_choice, require_int, require_range
from . import _lanes, _radau
from . import kernels as I
from ._core import STATUS_MESSAGES, STATUS_OK
from ._tableau import DOP853 as _DOP853_TABLEAU
from ._tableau import DOPRI5 as _DOPRI5_TABLEAU
from ._tableau import RK4 as _RK4_TABLEAU
from ._tableau import Tableau

__all__ = [
    "METHOD_NAMES",
    "RK4",
    "BatchProblem",
    "Dop853",
    "Dopri5",
    "ExplicitRK",
    "IntegrationError",
    "Method",
    "Problem",
    "Radau5",
    "Scipy",
    "canonical_method_name",
    "method_from_name",
    "resolve_method",
]


class IntegrationError(RuntimeError):
    """The integrator failed (too many steps, step size underflow, non-finite state)."""


RADAU_STATUS_MESSAGES = {
    _radau.STATUS_SINGULAR: "singular Newton matrix (five times in a row, halving the step)",
}
"""Words for the status codes that only :class:`Radau5` returns (beside ``STATUS_MESSAGES``)."""


def status_message(status: int) -> str:
    """Words for a compiled integrator's status code."""
    msg = STATUS_MESSAGES.get(int(status)) or RADAU_STATUS_MESSAGES.get(int(status),
                                                                        f"status {status}")
    if int(status) == I.STATUS_MAX_STEPS:
        msg += (" (raise max_steps; a stiff problem such as an elastic chain needs a stiff "
                "method: radau5 or scipy:Radau)")
    return msg


# ------------------------------------------------------------------------------ problems
@dataclass(frozen=True)
class Problem:
    """One swimmer packed for the kernels (C-contiguous, writable float64 arrays).

    Attributes
    ----------
    q0 : (n,) initial state ``(x, y, theta_1..theta_N)`` [m, rad], ``n = N + 2``
    stops : (S,) increasing stop times [s] (saved times, period boundaries, switches)
    save : (S,) bool, which stops are returned
    switch : (S,) bool, the stops where the field switches (a discontinuity)
    par : (7, N) packed swimmer parameters (:meth:`magswim.model.Swimmer.packed`)
    terms : (K, TERM_WIDTH) field term table; tab_t : (M,) [s]; tab_b : (M, 2) [T]
    atol : (n,) absolute tolerance per component [m, rad]
    events : list of callables ``event(t, q) -> float`` (scipy methods only), or None
    """

    q0: np.ndarray
    stops: np.ndarray
    save: np.ndarray
    switch: np.ndarray
    par: np.ndarray
    terms: np.ndarray
    tab_t: np.ndarray
    tab_b: np.ndarray
    atol: np.ndarray
    events: Callable | Sequence[Callable] | None = None

    @property
    def n_saved(self) -> int:
        return int(self.save.sum())

    def restricted(self, i0: int, i1: int, q0: np.ndarray) -> Problem:
        """The problem on the stops ``i0..i1`` from the state ``q0``, saving (also) its first
        and last stops."""
        save = self.save[i0:i1 + 1].copy()
        save[0] = save[-1] = True
        return Problem(q0, self.stops[i0:i1 + 1].copy(), save, self.switch[i0:i1 + 1].copy(),
                       self.par, self.terms, self.tab_t, self.tab_b, self.atol, self.events)


@dataclass(frozen=True)
class BatchProblem:
    """A batch packed for the kernels; the stop grid is shared.

    Attributes
    ----------
    q0 : (B, n) [m, rad]; par : (B, 7, N); terms : (B, K, TERM_WIDTH)
    stops, save, switch, tab_t, tab_b, atol : as :class:`Problem`
    shared_field : bool, every sample has the same field program
    field_amplitude : (B,) bound of each sample's ``|u|`` [T]
    field_frequency : (B,) each sample's largest angular frequency [rad/s]
    """

    q0: np.ndarray
    stops: np.ndarray
    save: np.ndarray
    switch: np.ndarray
    par: np.ndarray
    terms: np.ndarray
    tab_t: np.ndarray
    tab_b: np.ndarray
    atol: np.ndarray
    shared_field: bool
    field_amplitude: np.ndarray
    field_frequency: np.ndarray

    @property
    def size(self) -> int:
        return int(self.q0.shape[0])

    @property
    def n_saved(self) -> int:
        return int(self.save.sum())

    def take(self, idx: np.ndarray) -> BatchProblem:
        """The samples ``idx`` as a batch of their own."""
        c = np.ascontiguousarray
        return BatchProblem(c(self.q0[idx]), self.stops, self.save, self.switch, c(self.par[idx]),
                            c(self.terms[idx]), self.tab_t, self.tab_b, self.atol,
                            self.shared_field, self.field_amplitude[idx],
                            self.field_frequency[idx])

    def sample(self, i: int) -> Problem:
        return Problem(self.q0[i].copy(), self.stops, self.save, self.switch, self.par[i],
                       self.terms[i], self.tab_t, self.tab_b, self.atol)

    def empty_result(self) -> tuple[np.ndarray, np.ndarray]:
        """``out (B, n_saved, n)`` and ``stats (B, 4)`` (status, n_fev, n_accepted,
        n_rejected) to fill."""
        return (np.empty((self.size, self.n_saved, self.q0.shape[1])),
                np.zeros((self.size, 4), dtype=np.int64))


def _chunks(total: int, unit: int, progress: Callable[[int, int], None] | None
            ) -> Iterator[tuple[int, int]]:
    """``(start, stop)`` ranges covering ``0..total``: one range without ``progress``, else about
    20 ranges of whole multiples of ``unit`` with ``progress(done, total)`` before the first and
    after each."""
    chunk = total if progress is None else max(unit, (total // 20) // unit * unit)
    if progress is not None:
        progress(0, total)
    for c0 in range(0, total, max(1, chunk)):
        c1 = min(total, c0 + chunk)
        yield c0, c1
        if progress is not None:
            progress(c1, total)


# ------------------------------------------------------------------------------ methods
class Method(ABC):
    """An integration strategy: validated on construction, integrates packed problems."""

    supports_events: ClassVar[bool] = False

    @property
    @abstractmethod
    def name(self) -> str:
        """The method's name in the registry (:data:`METHOD_NAMES`)."""

    @property
    def atol_value(self) -> float:
        """The absolute tolerance before scaling (0 for fixed-step methods)."""
        return float(getattr(self, "atol", 0.0))

    def describe(self) -> dict:
        """Name and parameters, for a trajectory's ``info``."""
        return {**vars(self), "method": self.name}

    @abstractmethod
    def solve(self, problem: Problem) -> tuple[np.ndarray, dict]:
        """Integrate one swimmer: ``(states (n_saved, n) [m, rad], statistics)``; raises
        :class:`IntegrationError` when the integrator fails."""

    @abstractmethod
    def solve_batch(self, problem: BatchProblem,
                    progress: Callable[[int, int], None] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate a batch: ``(states (B, n_saved, n), stats (B, 4))`` with stats columns
        status (0 ok), n_fev, n_accepted, n_rejected. The compiled methods report failed
        samples in ``stats`` (the caller raises); :class:`Scipy` raises on the first.
        ``progress(samples_done, total)`` is called as the batch runs."""


@dataclass(frozen=True)
class ExplicitRK(Method):
    """A compiled explicit Runge-Kutta method with step-size control: the core
    (:func:`magswim.simulate._core.rk_drive`) driven by the class's :attr:`tableau`.

    Parameters
    ----------
    rtol : float
        Relative tolerance, in (0, 1).
    atol : float
        Absolute tolerance (scaled per component, see the module docstring).
    max_steps : int
        Attempted steps allowed (per sample, or per lockstep block).
    first_step : float
        Initial step [s]; 0 picks one (Hairer's heuristic).
    """

    tableau: ClassVar[Tableau]

    rtol: float = 1e-10
    atol: float = 1e-12
    max_steps: int = 10_000_000
    first_step: float = 0.0

    def __post_init__(self):
        if not hasattr(type(self), "tableau"):
            raise TypeError(f"{type(self).__name__} has no tableau: use Dop853(...) or "
                            "Dopri5(...)")
        require_range("rtol", self.rtol, gt=0.0, lt=1.0)
        require_range("atol", self.atol, gt=0.0)
        require_int("max_steps", self.max_steps, ge=1)
        require_range("first_step", self.first_step, ge=0.0)

    @property
    def name(self) -> str:
        return self.tableau.name

    def _h0(self) -> float:
        return float(self.first_step)

    def _rtol(self) -> float:
        return float(self.rtol)

    def _max_steps(self) -> int:
        return int(self.max_steps)

    def solve(self, problem: Problem) -> tuple[np.ndarray, dict]:
        p = problem
        tab, ctl = self.tableau.packed()
        out = np.empty((p.n_saved, p.q0.shape[0]))
        st, nf, na, nr = I.solve(tab, ctl, p.q0, p.stops, p.save, p.switch, p.par, p.terms,
                                 p.tab_t, p.tab_b, self._rtol(), p.atol, self._h0(),
                                 self._max_steps(), out)
        if st != STATUS_OK:
            raise IntegrationError(status_message(st))
        return out, {"n_fev": int(nf), "n_accepted": int(na), "n_rejected": int(nr)}

    def solve_batch(self, problem, progress=None):
        p = problem
        tab, ctl = self.tableau.packed()
        out, stats = p.empty_result()
        for c0, c1 in _chunks(p.size, _lanes.LANES, progress):
            I.solve_batch(tab, ctl, p.q0[c0:c1], p.stops, p.save, p.switch, p.par[c0:c1],
                          p.terms[c0:c1], p.tab_t, p.tab_b, self._rtol(), p.atol, self._h0(),
                          self._max_steps(), out[c0:c1], stats[c0:c1])
        return out, stats


@dataclass(frozen=True)
class Dopri5(ExplicitRK):
    """Compiled adaptive Dormand-Prince 5(4) (FSAL): the default of
    :func:`magswim.simulate.simulate_batch`. Parameters as :class:`ExplicitRK`."""

    tableau: ClassVar[Tableau] = _DOPRI5_TABLEAU


@dataclass(frozen=True)
class Dop853(ExplicitRK):
    """Compiled adaptive Dormand-Prince 8(5,3): the default of :func:`magswim.simulate.simulate`
    and the fastest method at tight tolerances. Parameters as :class:`ExplicitRK`, and

    lockstep : bool
        Batches only: :func:`magswim.simulate.simulate_batch` advances blocks of up to
        ``magswim.simulate._lanes.LANES`` (16) samples of similar stiffness together, sharing the
        time steps, with the arithmetic vectorised across the block (several times faster). A
        step is accepted only when every sample in the block passes the error test, so each
        sample's error stays within the tolerance; its result then depends, at the tolerance
        level, on which samples share its block (``max_steps`` then counts the block's steps).
        ``lockstep=False`` integrates every sample on its own.
    blocks : {"stiffness", "given"}
        Who forms the lockstep blocks: ``"stiffness"`` (default) sorts the batch by a stiffness
        proxy and cuts it into blocks of ``LANES``; ``"given"`` takes the batch's own order,
        samples ``16 k .. 16 k + 15`` sharing a block, so that the caller decides which
        samples share a block (a sweep's tiles of neighbouring cells: a sample's result then
        depends on its tile only, not on the rest of the batch). A duplicated sample leaves its
        block's steps unchanged, so a short group can be padded with copies.
    """

    tableau: ClassVar[Tableau] = _DOP853_TABLEAU

    lockstep: bool = True
    blocks: str = "stiffness"

    BLOCKS: ClassVar[tuple[str, ...]] = ("stiffness", "given")
    LANES: ClassVar[int] = _lanes.LANES
    """Samples per lockstep block."""

    def __post_init__(self):
        super().__post_init__()
        if not isinstance(self.lockstep, bool):
            raise ValueError(f"lockstep must be True or False, got {self.lockstep!r}")
        require_choice("blocks", self.blocks, self.BLOCKS)

    def solve_batch(self, problem, progress=None):
        p = problem
        if not self.lockstep or p.size <= 1:
            return super().solve_batch(p, progress)
        out, stats = p.empty_result()
        if self.blocks == "given":
            order = np.arange(p.size, dtype=np.int64)
        else:
            order = _lockstep_order(p.par, p.field_amplitude, p.field_frequency, _lanes.LANES)
        for c0, c1 in _chunks(p.size, _lanes.LANES, progress):
            _lanes.dop853_lanes_batch(order[c0:c1], _lanes.LANES, p.q0, p.stops, p.save,
                                      p.switch, p.par, p.terms, p.shared_field, p.tab_t, p.tab_b,
                                      self._rtol(), p.atol, self._h0(), self._max_steps(), out,
                                      stats)
        # a block that stopped (angles beyond the vectorised sine's range, or one sample
        # failing): its samples again, each on its own, so that only the samples that fail
        # alone are reported
        redo = np.nonzero(stats[:, 0] != STATUS_OK)[0]
        if redo.size:
            out[redo], stats[redo] = super().solve_batch(p.take(redo))
        return out, stats


@dataclass(frozen=True)
class RK4(Method):
    """Compiled fixed-step classical Runge-Kutta with step ``dt`` [s] (or less: the gap between
    consecutive stops is divided into ``ceil(gap / dt)`` equal steps)."""

    tableau: ClassVar[Tableau] = _RK4_TABLEAU

    dt: float

    def __post_init__(self):
        require_range("dt", self.dt, gt=0.0)

    @property
    def name(self) -> str:
        return "rk4"

    def _run(self, p, batch: bool, out, stats=None, c=slice(None)):
        tab, ctl = self.tableau.packed()
        args = (float(self.dt), np.iinfo(np.int64).max)
        if batch:
            return I.solve_batch(tab, ctl, p.q0[c], p.stops, p.save, p.switch, p.par[c],
                                 p.terms[c], p.tab_t, p.tab_b, 0.0, p.atol, *args, out[c],
                                 stats[c])
        return I.solve(tab, ctl, p.q0, p.stops, p.save, p.switch, p.par, p.terms, p.tab_t,
                       p.tab_b, 0.0, p.atol, *args, out)

    def solve(self, problem):
        out = np.empty((problem.n_saved, problem.q0.shape[0]))
        _, nf, na, _ = self._run(problem, False, out)
        return out, {"n_fev": int(nf), "n_accepted": int(na)}

    def solve_batch(self, problem, progress=None):
        out, stats = problem.empty_result()
        for c0, c1 in _chunks(problem.size, _lanes.LANES, progress):
            self._run(problem, True, out, stats, slice(c0, c1))
        return out, stats


SCIPY_METHODS = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA")
_STIFF = ("Radau", "BDF", "LSODA")


@dataclass(frozen=True)
class Scipy(Method):
    """``scipy.integrate.solve_ivp`` on the compiled right-hand side (the same compiled function
    as the compiled methods'), segment by segment between the field's switches; saved stops
    inside a segment come from the method's dense output. The implicit methods get a compiled
    finite-difference Jacobian. Supports ``events``; batches are integrated one sample after
    another.

    Parameters
    ----------
    method : one of ``DOP853``, ``RK45``, ``RK23``, ``Radau``, ``BDF``, ``LSODA``
    rtol, atol : tolerances (``atol`` scaled as in the module docstring)
    max_step : largest step [s]
    """

    supports_events: ClassVar[bool] = True

    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-12
    max_step: float = math.inf

    def __post_init__(self):
        if self.method not in SCIPY_METHODS:
            raise ValueError(f"method must be one of {SCIPY_METHODS}, got {self.method!r}")
        require_range("rtol", self.rtol, gt=0.0, lt=1.0)
        require_range("atol", self.atol, gt=0.0)
        require_range("max_step", self.max_step, gt=0.0)

    @property
    def name(self) -> str:
        return f"scipy:{self.method}"

    def solve(self, problem):
        # imported here: scipy.integrate is slow to import, and only this method needs it
        # (``import magswim.simulate`` stays light)
        from scipy.integrate import solve_ivp

        p = problem
        par, terms, tab_t, tab_b = p.par, p.terms, p.tab_t, p.tab_b

        def fun(t, y):
            return I.rhs_single(t, y, par, terms, tab_t, tab_b)

        kw = {}
        if self.method in _STIFF:

            def jac(t, y):
                return I.jac_fd(t, y, par, terms, tab_t, tab_b)

            kw["jac"] = jac
        stops, save = p.stops, p.save
        last = len(stops) - 1
        edges = [0, *(int(i) + 1 for i in np.nonzero(p.switch[1:last])[0]), last]
        out = [p.q0.copy()] if save[0] else []
        y = p.q0.copy()
        nfev = 0
        t_events: list = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            ta, tb = stops[a], stops[b]
            # evaluate the field just inside the segment at its end (it switches at tb)
            t_end = np.nextafter(tb, -np.inf) if b < last else tb
            sol = solve_ivp(fun, (ta, t_end), y, method=self.method, rtol=self.rtol,
                            atol=p.atol, max_step=self.max_step, dense_output=True,
                            events=p.events, **kw)
            if sol.status < 0:
                raise IntegrationError(f"solve_ivp failed: {sol.message}")
            nfev += sol.nfev
            if p.events is not None:
                t_events.append([np.asarray(e).tolist() for e in sol.t_events])
            for i in range(a + 1, b):
                if save[i]:
                    out.append(sol.sol(stops[i]))
            y = sol.y[:, -1].copy()
            if save[b]:
                out.append(y.copy())
        return np.array(out), {"n_fev": int(nfev), "t_events": t_events}

    def solve_batch(self, problem, progress=None):
        out, stats = problem.empty_result()
        for c0, c1 in _chunks(problem.size, 1, progress):
            for i in range(c0, c1):
                try:
                    out[i], st = self.solve(problem.sample(i))
                except IntegrationError as exc:
                    raise IntegrationError(f"sample {i}: {exc}") from None
                stats[i, 1] = st["n_fev"]
        return out, stats


@dataclass(frozen=True)
class Radau5(Method):
    """Compiled stiff integrator: Radau IIA of order 5 (Hairer & Wanner's ``RADAU5``, see
    :mod:`magswim.simulate._radau`) with the exact Jacobian of the angles, its Newton systems
    solved through the chain's structure in O(N) per step. The method for stiff elastic chains
    (:func:`magswim.presets.magnetic_filament`), where the explicit methods need steps of the
    fastest bending mode's time scale (``~ N**-4``). Batches run in parallel, sample by sample.

    Parameters
    ----------
    rtol : float
        Relative tolerance, in (0, 1). Mapped as ``RADAU5`` does (``0.1 rtol**(2/3)`` for its
        order-3 error estimate), so that it is about the relative error achieved. The default
        ``1e-6`` suits a stiff solver, whose steps follow the slow motion; tighter tolerances
        cost comparatively few steps (on the elastic filaments, 100 times tighter about doubles
        them).
    atol : float
        Absolute tolerance (scaled per component as the module docstring says; default
        ``1e-9``: rad for the angles, link lengths for ``x, y``).
    max_steps : int
        Attempted steps allowed (accepted, rejected and Newton failures; default one million).
        A step costs O(N) (O(N**2) to O(N**3) with ``linear="dense"``), so this is a guard
        against a run that will not finish.
    first_step : float
        Initial step [s]; 0 picks one (Hairer's heuristic, as the explicit methods).
    linear : {"chain", "dense"}
        How the Newton systems are solved: ``"chain"`` (default) by the chain's linearised
        balance, a tip-to-base articulated sweep (O(N) per Jacobian, factorisation and solve);
        ``"dense"`` by the complex-step Jacobian through the model kernel and dense LU
        factorisations (O(N^2) and O(N^3)). Both Jacobians are exact, so the two take the same
        steps to rounding; the dense path is the reference and the benchmark's baseline.
    """

    rtol: float = 1e-6
    atol: float = 1e-9
    max_steps: int = 1_000_000
    first_step: float = 0.0
    linear: str = "chain"

    LINEAR: ClassVar[tuple[str, ...]] = ("chain", "dense")

    def __post_init__(self):
        require_range("rtol", self.rtol, gt=0.0, lt=1.0)
        require_range("atol", self.atol, gt=0.0)
        require_int("max_steps", self.max_steps, ge=1)
        require_range("first_step", self.first_step, ge=0.0)
        require_choice("linear", self.linear, self.LINEAR)

    def _controls(self) -> np.ndarray:
        return _radau.controls(dense=self.linear == "dense")

    @property
    def name(self) -> str:
        return "radau5"

    def solve(self, problem: Problem) -> tuple[np.ndarray, dict]:
        p = problem
        out = np.empty((p.n_saved, p.q0.shape[0]))
        st, nf, na, nr, nj, nl = _radau.radau_solve(
            p.q0, p.stops, p.save, p.switch, p.par, p.terms, p.tab_t, p.tab_b, float(self.rtol),
            p.atol, float(self.first_step), int(self.max_steps), self._controls(), out)
        if st != STATUS_OK:
            msg = status_message(st)
            if st == I.STATUS_MAX_STEPS:
                msg = STATUS_MESSAGES[st] + " (raise max_steps)"
            raise IntegrationError(msg)
        return out, {"n_fev": int(nf), "n_accepted": int(na), "n_rejected": int(nr),
                     "n_jac": int(nj), "n_lu": int(nl)}

    def solve_batch(self, problem, progress=None):
        p = problem
        out, stats = p.empty_result()
        full = np.zeros((p.size, 6), dtype=np.int64)
        for c0, c1 in _chunks(p.size, 1, progress):
            _radau.radau_solve_batch(p.q0[c0:c1], p.stops, p.save, p.switch, p.par[c0:c1],
                                     p.terms[c0:c1], p.tab_t, p.tab_b, float(self.rtol), p.atol,
                                     float(self.first_step), int(self.max_steps),
                                     self._controls(), out[c0:c1], full[c0:c1])
        stats[:] = full[:, :4]
        return out, stats


def _lockstep_order(par: np.ndarray, amplitude: np.ndarray, frequency: np.ndarray, lanes: int
                    ) -> np.ndarray:
    """Order of the samples for lockstep blocks: sorted by a stiffness proxy (the fastest
    magnetic or elastic relaxation rate plus the field's fastest frequency), so that samples in
    one block want similar steps; the full blocks are then shuffled (fixed seed) so that the
    threads' contiguous shares of blocks cost about the same.

    par : (B, 7, N) packed parameters; amplitude : (B,) bound of |u| [T]; frequency : (B,)
    [rad/s]. Returns (B,) int64, a permutation.
    """
    from ..model.kernels import ROW_K, ROW_L, ROW_MUN, ROW_MUT, ROW_XIN

    mu = np.hypot(par[:, ROW_MUT], par[:, ROW_MUN])
    drag = par[:, ROW_XIN] * par[:, ROW_L] ** 3
    k = np.concatenate([par[:, ROW_K, :-1], np.zeros_like(par[:, ROW_K, :1])], axis=-1)
    rate = ((mu * amplitude[:, None] + k) / drag).max(-1) + frequency
    order = np.argsort(rate, kind="stable")
    nb = order.shape[0]
    full = nb // lanes
    perm = np.random.default_rng(0).permutation(full)
    head = order[:full * lanes].reshape(full, lanes)[perm].ravel()
    return np.ascontiguousarray(np.concatenate([head, order[full * lanes:]]), dtype=np.int64)


# ------------------------------------------------------------------------------ registry
def _given(**kw) -> dict:
    return {k: v for k, v in kw.items() if v is not None}


def _rk4(rtol=None, atol=None, dt=None) -> RK4:
    if dt is None:
        raise ValueError("method 'rk4' is fixed-step: it needs its step, RK4(dt=...) [s]")
    return RK4(dt=dt)


_FACTORIES: dict[str, Callable[..., Method]] = {
    "dop853": lambda rtol=None, atol=None, dt=None: Dop853(**_given(rtol=rtol, atol=atol)),
    "dopri5": lambda rtol=None, atol=None, dt=None: Dopri5(**_given(rtol=rtol, atol=atol)),
    "rk4": _rk4,
    **{f"scipy:{m}": (lambda rtol=None, atol=None, dt=None, m=m:
                      Scipy(m, **_given(rtol=rtol, atol=atol))) for m in SCIPY_METHODS},
    "radau5": lambda rtol=None, atol=None, dt=None: Radau5(**_given(rtol=rtol, atol=atol)),
}

METHOD_NAMES: tuple[str, ...] = tuple(_FACTORIES)
"""Every method's name, as the Python API, the TOML configuration and the CLI spell it."""

def canonical_method_name(name: str) -> str:
    """The registry's spelling of a method name.

    A name of :data:`METHOD_NAMES` is returned as it is; anything else is a ValueError that
    lists the names (and the closest one).
    """
    if not isinstance(name, str):
        raise ValueError(f"method name must be a string, got {type(name).__name__}")
    if name in _FACTORIES:
        return name
    close = difflib.get_close_matches(name, METHOD_NAMES, n=1, cutoff=0.6) or [
        m for m in METHOD_NAMES if m.lower() == name.lower()]
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"method must be one of {', '.join(METHOD_NAMES)}; got {name!r}{hint}")


def method_from_name(name: str, *, rtol: float | None = None, atol: float | None = None,
                     dt: float | None = None) -> Method:
    """The method a registry name stands for, with the settings that apply to it (``rtol``,
    ``atol`` for the adaptive and scipy methods, the step ``dt`` [s] for ``rk4``; None keeps the
    method's default)."""
    key = canonical_method_name(name)
    return _FACTORIES[key](rtol=rtol, atol=atol, dt=dt)


def resolve_method(method: Method | str | None, default: Method) -> Method:
    """A method object from ``None`` (the ``default``), a :class:`Method` or a registry name."""
    if method is None:
        return default
    if isinstance(method, Method):
        return method
    if isinstance(method, str):
        return method_from_name(method)
    raise ValueError(
        f"method must be Dop853(...), Dopri5(...), RK4(dt), Scipy(...) or one of "
        f"{', '.join(METHOD_NAMES)}; got {method!r}")
