"""The front door: :func:`simulate` (one swimmer) and :func:`simulate_batch` (many at once).

Both pack the swimmer, the field and the time grid into a problem and hand it to the method,
which integrates it (:mod:`magswim.simulate.methods`: :class:`Dop853`, the default of
``simulate``; :class:`Dopri5`, the default of ``simulate_batch``; :class:`RK4`; :class:`Scipy`).
A method is given as an object or by its registry name (:data:`METHOD_NAMES`: ``"dop853"``,
``"dopri5"``, ``"rk4"``, ``"scipy:DOP853"``, ``"scipy:Radau"``, ...).

Absolute tolerances: the position components are scaled by the first link's length, so
``atol`` is in "link lengths" for ``x, y`` and in radians for the angles.

Hydrodynamics: swimmers with resistive force theory (``Swimmer.hydrodynamics`` None or an
:class:`magswim.hydro.RFT`) take the compiled RFT paths above; :func:`simulate` hands a swimmer
with ``hydrodynamics=SlenderBody(...)`` to :func:`magswim.simulate.nonlocal_path.simulate_nonlocal`
(two-link table and compiled ``Dop853``/``Dopri5`` for N = 2, ``Scipy`` methods for any N), and
:func:`simulate_batch` refuses such swimmers.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from .._validate import require_choice, require_int
from ..fields.program import FieldProgram, stack_tables
from ..model.swimmer import Swimmer
from ._chunks import in_chunks
from ._problem import (
    DEFAULT_BATCH_METHOD,
    DEFAULT_METHOD,
    check_q0,
    kernel_array,
    result,
    shared_grid,
    stops_and_atol,
)
from .methods import (
    METHOD_NAMES,
    RK4,
    BatchProblem,
    Dop853,
    Dopri5,
    IntegrationError,
    Method,
    Problem,
    Radau5,
    Scipy,
    resolve_method,
)
from .trajectory import BatchTrajectory, Trajectory

__all__ = ["METHOD_NAMES", "Scipy", "Dopri5", "Dop853", "RK4", "Radau5", "Method", "simulate",
           "simulate_batch", "IntegrationError"]

def simulate(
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
    """Integrate one swimmer under a field program.

    Parameters
    ----------
    swimmer : Swimmer
        A single parameter set (``batch_shape == ()``); use :func:`simulate_batch` for many.
        With ``hydrodynamics=SlenderBody(...)`` the call goes to
        :func:`magswim.simulate.nonlocal_path.simulate_nonlocal` (methods ``Dop853``/``Dopri5`` for
        N = 2 through the tabulated resistance, ``Scipy`` for any N; the others are refused).
    field : FieldProgram
        ``u(t)`` [T].
    t_span : (t0, t1) [s]
    q0 : (N+2,) initial state ``(x, y, theta_1..theta_N)`` [m, rad]
    method : Method or str, optional
        A method object (:class:`Dop853`, :class:`Dopri5`, :class:`RK4`, :class:`Scipy`) or a
        registry name (:data:`METHOD_NAMES`). Default :data:`DEFAULT_METHOD`, the compiled
        ``Dop853(rtol=1e-10, atol=1e-12)``.
    save_at : (M,) array, optional
        Output times [s]; by default ``points_per_period`` per field period (or 1001 points),
        which include the period boundaries ``t0 + k T``. The period boundaries and the field's
        switching times are always integrated to exactly (steps end on them).
    events : callable or list, optional
        ``event(t, q) -> float`` as in ``solve_ivp`` (Scipy methods only); their times are in
        ``info["t_events"]``.
    progress : callable, optional
        ``progress(fraction_done)``, called after each of up to 100 chunks (the CLI draws a
        progress bar with it); chunking does not change the result beyond the adaptive
        methods' restart of the step size at chunk edges.

    Returns
    -------
    Trajectory
        ``t (M,)`` [s], ``q (M, N+2)`` [m, rad], ``u (M, 2)`` [T]; ``info`` holds the method's
        name and parameters and its counts (``n_fev``, ...).
    """
    if not isinstance(swimmer, Swimmer):
        raise ValueError(f"swimmer must be a Swimmer, got {type(swimmer).__name__}")
    if not swimmer.is_local:
        # nonlocal hydrodynamics (SlenderBody): the model's own path, magswim.simulate.nonlocal_path
        from .nonlocal_path import simulate_nonlocal

        return simulate_nonlocal(swimmer, field, t_span, q0, method=method, save_at=save_at,
                                 points_per_period=points_per_period, events=events,
                                 progress=progress)
    if swimmer.batch_shape:
        raise ValueError(
            f"simulate() takes one swimmer; got batch_shape {swimmer.batch_shape} "
            "(use simulate_batch)"
        )
    if not isinstance(field, FieldProgram):
        raise ValueError(f"field must be a FieldProgram, got {type(field).__name__}")
    m = resolve_method(method, DEFAULT_METHOD)
    require_int("points_per_period", points_per_period, ge=2)
    q = check_q0(q0, swimmer.n_links)
    if events is not None and not m.supports_events:
        raise ValueError("events are supported with Scipy methods only")
    stops, save_mask, switch_mask, atol_vec = stops_and_atol(
        swimmer, field, t_span, save_at, points_per_period, m)
    # writable C-contiguous copies: the compiled kernels then see one type signature whatever
    # the caller passed (read-only views would trigger extra compilations)
    tab_t, tab_b = field.tables
    problem = Problem(q, stops, save_mask, switch_mask, kernel_array(swimmer.packed()),
                      kernel_array(field.terms), kernel_array(tab_t), kernel_array(tab_b),
                      atol_vec, events)
    info: dict = m.describe()
    tic = time.perf_counter()
    if progress is None:
        out, stats = m.solve(problem)
    else:
        # integrate in chunks of stops (the state carries over exactly), reporting progress
        out, stats = in_chunks(lambda y, i0, i1, _: m.solve(problem.restricted(i0, i1, y)), q,
                               save_mask, progress)
    info.update(stats)
    info["wall_s"] = time.perf_counter() - tic
    return result(out, stops[save_mask], swimmer, field, info)


def simulate_batch(
    swimmers: Swimmer,
    fields: FieldProgram | Sequence[FieldProgram],
    t_span: Sequence[float],
    q0,
    *,
    method: Method | str | None = None,
    save_at=None,
    points_per_period: int = 50,
    progress: Callable[[int, int], None] | None = None,
    on_failure: str = "raise",
) -> BatchTrajectory:
    """Integrate many parameter sets (and optionally many fields) at once, in compiled code.

    Parameters
    ----------
    swimmers : Swimmer
        With ``batch_shape == (B,)`` (see :meth:`Swimmer.stack`), or a single swimmer when
        ``fields`` is a list or ``q0`` has B rows. A swimmer that goes the model's way
        (:attr:`magswim.model.Swimmer.is_local` False: a ``SlenderBody`` model or a cargo; it is
        single) runs its B (field, initial state) samples one after another through
        :func:`magswim.simulate.nonlocal_path.simulate_nonlocal` (its methods: ``method`` None
        picks that path's default, the compiled two-link table for N = 2); ``stats`` then holds
        -1 for counts the method does not report.
    fields : FieldProgram or list of B FieldProgram
        A shared program, or one per sample (each compiled to the same number of terms after
        padding).
    t_span, save_at, points_per_period : as :func:`simulate` (the time grid is shared).
    q0 : (N+2,) or (B, N+2) initial states (B initial states with one shared swimmer and field
        is a batch too, e.g. a grid of initial orientations).
    method : Method or str, optional
        :data:`DEFAULT_BATCH_METHOD` (compiled ``Dopri5()``, each sample on its own), Dop853
        (lockstep blocks unless ``lockstep=False``; the fastest for large batches), RK4, or
        Scipy (the samples one after another), or a registry name.
    progress : callable ``(samples_done, total)``, optional
        Called as the batch runs, which it then does in about 20 chunks of whole lockstep
        blocks: the results are the same as without it.
    on_failure : {"raise", "nan"}
        A failed sample raises :class:`IntegrationError` (the default), or its states are NaN
        and its status (``stats[:, 0]``) non-zero, the others kept (e.g. a scan in which some
        samples step out and fold beyond a nonlocal model's range; the model-way samples'
        messages are in ``info["failures"]``, status :data:`STATUS_MODEL_FAILED`).

    Returns
    -------
    BatchTrajectory
        ``t (M,)`` [s], ``q (B, M, N+2)`` [m, rad], ``stats (B, 4)`` (status, n_fev,
        n_accepted, n_rejected; a lockstep sample reports its block's counts).
    """
    if not isinstance(swimmers, Swimmer):
        raise ValueError(f"swimmers must be a Swimmer, got {type(swimmers).__name__}")
    require_choice("on_failure", on_failure, ("raise", "nan"))
    if len(swimmers.batch_shape) > 1:
        raise ValueError(f"swimmers must have a 1-D batch, got batch_shape {swimmers.batch_shape}")
    flist = [fields] if isinstance(fields, FieldProgram) else list(fields)
    if not flist:
        raise ValueError("fields must be a FieldProgram or a non-empty list of them")
    for i, f in enumerate(flist):
        if not isinstance(f, FieldProgram):
            raise ValueError(f"fields[{i}] must be a FieldProgram, got {type(f).__name__}")
    nb_sw = swimmers.batch_shape[0] if swimmers.batch_shape else 1
    q0_arr = np.asarray(q0, dtype=float)
    nb_q = q0_arr.shape[0] if q0_arr.ndim == 2 else 1
    B = max(nb_sw, len(flist), nb_q)
    if nb_sw not in (1, B) or len(flist) not in (1, B) or nb_q not in (1, B):
        raise ValueError(f"batch sizes differ: {nb_sw} swimmers, {len(flist)} fields and "
                         f"{nb_q} initial states")
    if not swimmers.is_local:
        return _batch_model_way(swimmers, flist, t_span, q0, B, method, save_at,
                                points_per_period, progress, on_failure)
    m = resolve_method(method, DEFAULT_BATCH_METHOD)
    # shared time grid: period boundaries when every field has the same period, and every
    # field's switching times
    stops, save_mask, switch_mask = shared_grid(flist, t_span, save_at, points_per_period)
    n_links = swimmers.n_links
    q = check_q0(q0, n_links, B)
    par = kernel_array(np.broadcast_to(swimmers.packed(), (B, 7, n_links)))
    terms, tab_t, tab_b = stack_tables(flist, B)
    n = n_links + 2
    atol_vec = np.full(n, m.atol_value)
    atol_vec[:2] *= float(np.min(swimmers.lengths[..., 0]))
    amp = np.broadcast_to(np.array([f.amplitude_bound for f in flist]), (B,)).copy()
    freq = np.broadcast_to(np.array([f.max_frequency for f in flist]), (B,)).copy()
    problem = BatchProblem(q, stops, save_mask, switch_mask, par, terms, tab_t, tab_b, atol_vec,
                           len(flist) == 1, amp, freq)
    tic = time.perf_counter()
    out, stats = m.solve_batch(problem, progress)
    bad = np.nonzero(stats[:, 0] != 0)[0]
    if bad.size and on_failure == "nan":
        out[bad] = np.nan
    elif bad.size:
        from .methods import status_message

        raise IntegrationError(
            f"{bad.size} of {B} samples failed (first: index {bad[0]}, "
            f"{status_message(int(stats[bad[0], 0]))})"
        )
    info = {**m.describe(), "wall_s": time.perf_counter() - tic}
    return BatchTrajectory(t=stops[save_mask], q=out, swimmers=swimmers, fields=flist,
                           stats=stats, info=info)


#: ``stats[:, 0]`` of a model-way sample (:func:`simulate_batch` of a nonlocal or cargo swimmer)
#: that failed with ``on_failure="nan"`` (its message is in ``info["failures"]``).
STATUS_MODEL_FAILED = 10


def _batch_model_way(swimmer: Swimmer, flist: list, t_span, q0, B: int, method, save_at,
                     points_per_period: int, progress, on_failure: str) -> BatchTrajectory:
    """:func:`simulate_batch` of a swimmer that goes the model's way (a nonlocal model or a
    cargo; single by construction): the B (field, initial state) samples one after another
    through :func:`magswim.simulate.nonlocal_path.simulate_nonlocal` on the shared output times (for
    N = 2 every sample reuses the swimmer's one two-link table)."""
    from .nonlocal_path import simulate_nonlocal

    stops, save_mask, _ = shared_grid(flist, t_span, save_at, points_per_period)
    q = check_q0(q0, swimmer.n_links, B)
    t_out = stops[save_mask]
    out = np.empty((B, t_out.size, swimmer.n_links + 2))
    stats = np.zeros((B, 4), dtype=np.int64)
    tic = time.perf_counter()
    info: dict = {}
    failures: dict = {}
    for i in range(B):
        f = flist[i] if len(flist) > 1 else flist[0]
        try:
            tr = simulate_nonlocal(swimmer, f, t_span, q[i], method=method, save_at=t_out)
        except IntegrationError as exc:
            if on_failure == "raise":  # the same kind (a start beyond the table: ValueError)
                raise type(exc)(f"sample {i} of {B} failed: {exc}") from None
            out[i] = np.nan
            stats[i] = (STATUS_MODEL_FAILED, -1, -1, -1)
            failures[i] = str(exc)
        else:
            out[i] = tr.q
            info = tr.info
            stats[i] = (0, info.get("n_fev", -1), info.get("n_accepted", -1),
                        info.get("n_rejected", -1))
        if progress is not None:
            progress(i + 1, B)
    info = {k: v for k, v in info.items()
            if k not in ("n_fev", "n_accepted", "n_rejected", "wall_s", "t_events")}
    info["wall_s"] = time.perf_counter() - tic
    info["batch_path"] = "samples one after another (the swimmer's model)"
    if failures:
        info["failures"] = failures
    return BatchTrajectory(t=t_out, q=out, swimmers=swimmer, fields=flist, stats=stats,
                           info=info)
