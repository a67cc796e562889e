"""Integrating swimmers the model's way: nonlocal hydrodynamics
(``Swimmer(hydrodynamics=SlenderBody(...))``) and swimmers with a cargo (``Swimmer(cargo=...)``,
any model), whose ``q_dot`` is :func:`magswim.simulate.dynamics.velocity`.

:func:`magswim.simulate.simulate` hands a swimmer whose :attr:`magswim.model.Swimmer.is_local`
is False to :func:`simulate_nonlocal` (RFT swimmers without cargo, with ``hydrodynamics`` None
or an :class:`magswim.hydro.RFT`, keep the compiled RFT paths).

Two paths
---------
**N = 2: the two-link table, compiled.** The resistance comes from the swimmer's table
(:func:`magswim.simulate.dynamics.two_link_table`) and the right-hand side is compiled: the
field (:func:`magswim.fields.kernels.eval_field`), the torques, the table's Chebyshev series
by Clenshaw's recurrence, a 4x4 Cholesky solve in the frame of link 1 and the rotation back,
all in one numba function that runs on the Runge-Kutta core
(:func:`magswim.simulate.kernels.rk_drive`) with the :class:`Dop853` or :class:`Dopri5` tableau.
The table's layout this relies on (from :class:`magswim.hydro.TwoLinkTable`'s public attributes
and :mod:`magswim.hydro.tabulate`'s documentation): ``coefficients (n+1, 10)`` are the Chebyshev
coefficients, in ``x = phi / phi_max`` with ``phi = theta_2 - theta_1``, of the 10 distinct
entries of ``D R_body D`` (``D = diag(L_1, L_1, 1, 1)``, ``R_body`` the resistance at
``theta_1 = 0``) in the row-major order of the upper triangle (``numpy.triu_indices(4)``:
``00 01 02 03 11 12 13 22 23 33``). With ``w`` solving ``(D R_body D) w = (0, 0, tau)`` the body
velocity is ``D w`` and its translational part is rotated by ``theta_1``. A test checks this
evaluation against :meth:`magswim.hydro.TwoLinkTable.velocity` to rounding. The joint angle is
taken modulo ``2 pi`` (into ``(-pi, pi]``); a stage beyond the tabulated range stops the run with
an :class:`IntegrationError` that names the angle, the time and the range (the links fold onto
each other there).

**Any N: scipy.** ``Scipy(...)`` methods integrate a Python right-hand side with
``scipy.integrate.solve_ivp`` segment by segment between the field's switches (as
:class:`magswim.simulate.Scipy` does for RFT; events supported): for N = 2 it evaluates the same
table (:meth:`magswim.hydro.TwoLinkTable.velocity_into`), for N > 2 the resistance directly at
every evaluation (:func:`magswim.hydro.chain_velocity`: a Galerkin matrix of ``2 N P`` unknowns,
``3 N P`` with a wall, assembled and factorised, ``P = points_per_link``, with BLAS held to one
thread on these small matrices).

Methods: ``Dop853`` (the default for N = 2) and ``Dopri5`` (N = 2 only), ``Scipy(...)`` for
any N (the default for N > 2 is ``Scipy("DOP853")``); RK4 and Radau5 are refused.
:func:`magswim.simulate.simulate_batch` refuses nonlocal swimmers (they cannot be batched).

The trajectory's ``info`` holds, besides the method's entries, ``"hydrodynamics"`` (the model's
repr), ``"hydro_path"`` and, for N = 2, ``"hydro_table"`` (degree, measured error, range, build
time).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from numba import njit
from threadpoolctl import threadpool_limits

from .._jit import INLINE, KERNEL
from .._validate import require_int
from ..fields.kernels import eval_field, eval_field_many
from ..fields.program import FieldProgram
from ..hydro import (
    RFT,
    SlenderBody,
    TwoLinkTable,
    chain_velocity,
    table_velocity,
)
from ..model.swimmer import Swimmer
from . import kernels as I
from ._chunks import in_chunks
from ._problem import DEFAULT_METHOD, check_q0, result, stops_and_atol
from .dynamics import (
    TableRangeError,
    check_single,
    describe,
    link_torques,
    range_message,
    two_link_table,
)
from .methods import (
    RK4,
    Dop853,
    Dopri5,
    ExplicitRK,
    IntegrationError,
    Method,
    Scipy,
    resolve_method,
)
from .methods import status_message as _status_message
from .trajectory import Trajectory

__all__ = ["simulate_nonlocal", "solve_two_link"]

_TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------------- compiled: N = 2
def _two_link(sys, t, y, dy):
    """``dy = q_dot(t, y)`` of a two-link swimmer from its table (module docstring).

    ``sys = (coef (n+1, 10), geo (4,) = (1/phi_max, L_1, k, rest), mom (2, 2) = (mu_t, mu_n) by
    link, terms, tab_t, tab_b, bad (3,), acc (3, 10), a (4, 4))``; ``bad`` records the first
    evaluation beyond the table (flag, joint angle [rad], time [s]), which returns NaN.
    """
    coef, geo, mom, terms, tab_t, tab_b, bad, acc, a = sys
    bx, by = eval_field(terms, tab_t, tab_b, t)
    th1 = y[2]
    th2 = y[3]
    c1 = math.cos(th1)
    s1 = math.sin(th1)
    c2 = math.cos(th2)
    s2 = math.sin(th2)
    spring = geo[2] * (th2 - th1 - geo[3])
    tq1 = mom[0, 0] * (c1 * by - s1 * bx) - mom[1, 0] * (c1 * bx + s1 * by) + spring
    tq2 = mom[0, 1] * (c2 * by - s2 * bx) - mom[1, 1] * (c2 * bx + s2 * by) - spring
    phi = th2 - th1
    phi -= 6.283185307179586 * math.floor(phi / 6.283185307179586 + 0.5)
    x = phi * geo[0]
    if not abs(x) <= 1.0 + 1e-12:  # beyond the table, or NaN
        if bad[0] == 0.0:
            bad[0] = 1.0
            bad[1] = phi
            bad[2] = t
        for i in range(dy.shape[0]):
            dy[i] = math.nan
        return
    table_velocity(coef, x, c1, s1, geo[1], tq1, tq2, acc, a, dy)


_two_link_rhs = njit(**INLINE)(_two_link)
_two_link_rhs_call = njit(**KERNEL)(_two_link)


@njit(**KERNEL)
def solve_two_link(tab, ctl, y0, t_stops, save, switch, coef, geo, mom, terms, tab_t, tab_b,
                   rtol, atol, h0, max_steps, out, bad):
    """Integrate a two-link swimmer from its table through the stops (compiled).

    Parameters
    ----------
    tab, ctl : the packed tableau (:meth:`magswim.simulate.kernels.Tableau.packed`)
    y0 : (4,) initial state [m, rad]
    t_stops : (S,) [s]; save, switch : (S,) bool (as :func:`magswim.simulate.kernels.rk_drive`)
    coef : (n+1, 10) the table's coefficients [N m s]
    geo : (4,) ``1 / phi_max`` [1/rad], ``L_1`` [m], stiffness [N m/rad], rest angle [rad]
    mom : (2, 2) magnetic moments [A m^2]: row 0 ``mu_t`` of links 1, 2, row 1 ``mu_n``
    terms, tab_t, tab_b : the field program's tables
    rtol : float; atol : (4,) [m, rad]; h0 : first step [s] (0 picks one); max_steps : int
    out : (n_saved, 4) receives the saved states
    bad : (3,) zeros on entry; ``(1, phi, t)`` if the run met a joint angle beyond the table

    Returns
    -------
    status, n_fev, n_accepted, n_rejected : int
    """
    sys = (coef, geo, mom, terms, tab_t, tab_b, bad, np.zeros((3, 10)), np.empty((4, 4)))
    return I.rk_drive(_two_link_rhs, _two_link_rhs_call, sys, tab, ctl, y0, t_stops, save,
                      switch, rtol, atol, y0.shape[0], h0, max_steps, out)


def _c(a) -> np.ndarray:
    return np.array(a, dtype=float, order="C", copy=True)


def _compiled_runner(m: ExplicitRK, swimmer: Swimmer, field: FieldProgram, table: TwoLinkTable,
                     atol: np.ndarray) -> Callable:
    tab, ctl = m.tableau.packed()
    coef = _c(table.coefficients)
    geo = np.array([1.0 / table.phi_max, float(table.lengths[0]),
                    float(swimmer.stiffness[0]), float(swimmer.rest_angles[0])])
    mom = _c(np.stack(swimmer.field_moments))  # the cargo's moment acts as its link's own
    terms = _c(field.terms)
    tab_t, tab_b = (_c(a) for a in field.tables)

    def run(q0, stops, save, switch):
        out = np.empty((int(save.sum()), 4))
        bad = np.zeros(3)
        st, nf, na, nr = solve_two_link(tab, ctl, _c(q0), _c(stops), save, switch, coef, geo,
                                        mom, terms, tab_t, tab_b, float(m.rtol), atol,
                                        float(m.first_step), int(m.max_steps), out, bad)
        if bad[0] != 0.0:
            raise TableRangeError(range_message(float(bad[1]), float(bad[2]), table))
        if st != I.STATUS_OK:
            raise IntegrationError(_status_message(st))
        return out, {"n_fev": int(nf), "n_accepted": int(na), "n_rejected": int(nr)}

    return run


# ---------------------------------------------------------------------- scipy: any N
def _scipy_runner(m: Scipy, swimmer: Swimmer, field: FieldProgram, table: TwoLinkTable | None,
                  atol: np.ndarray, events) -> Callable:
    from scipy.integrate import solve_ivp  # heavy import, only here (as methods.Scipy)

    model = swimmer.hydro_model
    cargo = swimmer.cargo
    L = swimmer.lengths
    n = swimmer.n_links
    bu = np.empty((1, 2))
    terms = field.terms
    tab_t, tab_b = field.tables
    ts = np.empty(1)
    th_buf = np.empty((1, 2))
    tq_buf = np.empty((1, 2))
    v_buf = np.empty((1, 4))

    def fun(t, y):
        ts[0] = t
        eval_field_many(terms, tab_t, tab_b, ts, bu)
        th = y[2:]
        tq = link_torques(th, bu[0], swimmer)
        if table is None:
            try:
                return chain_velocity(th, L, tq, model, cargo)
            except np.linalg.LinAlgError as exc:
                raise IntegrationError(f"the slender-body resistance failed at t = {t:.9g} s, "
                                       f"theta = {th.tolist()}: {exc}") from None
        phi = th[1] - th[0]
        phi -= _TWO_PI * math.floor(phi / _TWO_PI + 0.5)
        if not abs(phi) <= table.phi_max * (1.0 + 1e-12):
            raise TableRangeError(range_message(float(phi), float(t), table))
        th_buf[0, 0] = th[0]
        th_buf[0, 1] = th[0] + phi
        tq_buf[0] = tq
        table.velocity_into(th_buf, tq_buf, v_buf)
        return v_buf[0].copy()

    def run(q0, stops, save, switch):
        # the direct resistance factorises small dense matrices (2 N P unknowns): threaded BLAS
        # only adds contention there , so one thread
        with threadpool_limits(limits=1, user_api="blas"):
            return _segments(q0, stops, save, switch)

    def _segments(q0, stops, save, switch):
        last = len(stops) - 1
        edges = [0, *(int(i) + 1 for i in np.nonzero(switch[1:last])[0]), last]
        out = [np.array(q0, dtype=float)] if save[0] else []
        y = np.array(q0, dtype=float)
        nfev = 0
        t_events: list = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            ta, tb = stops[a], stops[b]
            t_end = np.nextafter(tb, -np.inf) if b < last else tb  # the field switches at tb
            sol = solve_ivp(fun, (ta, t_end), y, method=m.method, rtol=m.rtol, atol=atol,
                            max_step=m.max_step, dense_output=True, events=events)
            if sol.status < 0:
                raise IntegrationError(f"solve_ivp failed: {sol.message}")
            nfev += sol.nfev
            if events is not None:
                t_events.append([np.asarray(e).tolist() for e in sol.t_events])
            for i in range(a + 1, b):
                if save[i]:
                    out.append(sol.sol(stops[i]))
            y = sol.y[:, -1].copy()
            if save[b]:
                out.append(y.copy())
        return np.array(out).reshape(-1, n + 2), {"n_fev": int(nfev), "t_events": t_events}

    return run


# ---------------------------------------------------------------------- the front door
def _resolve(method, n_links: int) -> Method:
    default = DEFAULT_METHOD if n_links == 2 else Scipy("DOP853")
    m = resolve_method(method, default)
    if isinstance(m, Scipy):
        return m
    if isinstance(m, Dop853 | Dopri5):
        if n_links != 2:
            raise ValueError(
                f"method {m.name!r} needs the two-link table (N = 2) for nonlocal hydrodynamics; "
                f"this swimmer has N = {n_links} links: use a Scipy method (e.g. "
                "method='scipy:DOP853'), which evaluates the resistance directly")
        return m
    raise ValueError(
        f"method {m.name!r} is not available for nonlocal hydrodynamics (SlenderBody): use "
        "'dop853' or 'dopri5' (N = 2, compiled, through the two-link table) or a 'scipy:...' "
        "method (any N)" + (" (RK4 is fixed-step RFT only)" if isinstance(m, RK4) else ""))


def simulate_nonlocal(
    swimmer: Swimmer,
    field: FieldProgram,
    t_span: Sequence[float],
    q0,
    *,
    method: Method | str | None = None,
    save_at=None,
    points_per_period: int = 200,
    events: Callable | Sequence[Callable] | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Integrate one swimmer with nonlocal hydrodynamics (module docstring).

    Parameters are those of :func:`magswim.simulate.simulate`, which calls this for a swimmer
    with ``hydrodynamics=SlenderBody(...)``:

    Parameters
    ----------
    swimmer : Swimmer
        A single parameter set with a :class:`magswim.hydro.SlenderBody` model.
    field : FieldProgram
        ``u(t)`` [T].
    t_span : (t0, t1) [s]
    q0 : (N+2,) initial state [m, rad]
    method : Method or str, optional
        ``Dop853`` (default for N = 2) or ``Dopri5`` (N = 2), or a ``Scipy`` method (any N;
        ``Scipy("DOP853")`` is the default for N > 2).
    save_at, points_per_period, events, progress : as :func:`magswim.simulate.simulate`
        (``events`` with Scipy methods only).

    Returns
    -------
    Trajectory
        ``t (M,)`` [s], ``q (M, N+2)`` [m, rad], ``u (M, 2)`` [T]; ``info`` holds the method,
        its counts, ``wall_s``, ``"hydrodynamics"``, ``"hydro_path"`` and (N = 2)
        ``"hydro_table"``.

    Raises
    ------
    IntegrationError
        When the integrator fails, or a joint angle leaves the two-link table's range.
    """
    check_single(swimmer)
    if swimmer.is_local:
        raise ValueError("simulate_nonlocal takes a swimmer with nonlocal hydrodynamics "
                         "(SlenderBody) or a cargo; RFT swimmers without cargo go through "
                         "magswim.simulate.simulate")
    if not isinstance(swimmer.hydro_model, RFT | SlenderBody):
        raise ValueError(f"unsupported hydrodynamics {swimmer.hydrodynamics!r}")
    if not isinstance(field, FieldProgram):
        raise ValueError(f"field must be a FieldProgram, got {type(field).__name__}")
    n_links = swimmer.n_links
    m = _resolve(method, n_links)
    require_int("points_per_period", points_per_period, ge=2)
    q = check_q0(q0, n_links)
    if events is not None and not m.supports_events:
        raise ValueError("events are supported with Scipy methods only")
    if events is not None and callable(events):
        events = [events]
    stops, save_mask, switch_mask, atol = stops_and_atol(swimmer, field, t_span, save_at,
                                                          points_per_period, m)
    info: dict = m.describe()
    info["hydrodynamics"] = describe(swimmer)
    table = None
    if n_links == 2:
        tic = time.perf_counter()
        table = two_link_table(swimmer)
        info["hydro_table"] = {"degree": int(table.degree), "max_error": float(table.max_error),
                               "phi_max": float(table.phi_max), "tol": float(table.tol),
                               "n_evaluations": int(table.n_evaluations),
                               "lookup_s": time.perf_counter() - tic}
        phi0, inside = table.joint_angle(q[2:4])
        if not inside:
            raise TableRangeError("q0: " + range_message(float(phi0), None, table),
                                  during_run=False)
    if isinstance(m, Scipy):
        run = _scipy_runner(m, swimmer, field, table, atol, events)
        info["hydro_path"] = ("two-link table, scipy" if table is not None
                              else "direct resistance per evaluation, scipy")
    else:
        assert isinstance(m, ExplicitRK) and table is not None  # _resolve: Dop853/Dopri5, N = 2
        run = _compiled_runner(m, swimmer, field, table, atol)
        info["hydro_path"] = "two-link table, compiled"
    tic = time.perf_counter()
    if progress is None:
        out, stats = run(q, stops, save_mask, switch_mask)
    else:
        out, stats = in_chunks(
            lambda y, i0, i1, sub_save: run(y, stops[i0:i1 + 1].copy(), sub_save,
                                            switch_mask[i0:i1 + 1].copy()),
            q, save_mask, progress)
    info.update(stats)
    info["wall_s"] = time.perf_counter() - tic
    return result(out, stops[save_mask], swimmer, field, info)
