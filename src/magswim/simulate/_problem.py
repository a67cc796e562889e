"""What every run of :mod:`magswim.simulate` starts and ends with: the default methods, the grid
of stops (output times, period boundaries, the field's switching times), the checked initial
state, the scaled absolute tolerances, the kernels' array form, and the checked result.

The front door (:mod:`magswim.simulate.api`) and the model's path
(:mod:`magswim.simulate.nonlocal_path`) both build their problems from these.
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_float_array, require_finite
from ..fields.program import FieldProgram
from ..model.swimmer import Swimmer
from .methods import Dop853, Dopri5, IntegrationError, Method
from .trajectory import Trajectory

DEFAULT_METHOD = Dop853()
"""The default of :func:`simulate`: compiled DOP853 at ``rtol = 1e-10``, ``atol = 1e-12``."""
DEFAULT_BATCH_METHOD = Dopri5()
"""The default of :func:`simulate_batch`: compiled Dormand-Prince 5(4), each sample on its
own, at ``rtol = 1e-10``, ``atol = 1e-12``."""


def time_grid(t_span, save_at, period, switches, points_per_period: int, n_default: int):
    """Stops for the integrators (saved times, period boundaries, the field's switches), the
    mask of stops that are saved (the requested times and the period boundaries) and the mask of
    stops that are switches: ``(stops (S,), save (S,) bool, switch (S,) bool)``."""
    ts = as_float_array("t_span", t_span)
    if ts.shape != (2,):
        raise ValueError(f"t_span must be (t0, t1), got shape {ts.shape}")
    require_finite("t_span", ts)
    t0, t1 = float(ts[0]), float(ts[1])
    if not t1 > t0:
        raise ValueError(f"t_span must satisfy t1 > t0, got ({t0}, {t1})")
    if save_at is None:
        if period:
            n = max(2, int(math.ceil((t1 - t0) / period * points_per_period)) + 1)
        else:
            n = n_default
        save = np.linspace(t0, t1, n)
    else:
        save = as_float_array("save_at", save_at, ndim_min=1)
        require_finite("save_at", save)
        if save.ndim != 1 or np.any(np.diff(save) <= 0):
            raise ValueError("save_at must be a strictly increasing 1-D array of times")
        if save[0] < t0 - 1e-12 or save[-1] > t1 + 1e-12:
            raise ValueError(f"save_at must lie within t_span ({t0}, {t1}), got "
                             f"[{save[0]}, {save[-1]}]")
    wanted = save
    bounds = np.zeros(0)
    if period:
        k = np.arange(0, math.floor((t1 - t0) / period + 1e-9) + 1)
        bounds = t0 + k * period
        if save_at is None:
            wanted = np.concatenate([save, bounds])
    bps = np.asarray(switches, dtype=float).reshape(-1)
    bps = bps[(bps > t0) & (bps < t1)]
    stops = np.unique(np.concatenate([[t0, t1], wanted, bounds, bps]))
    stops = stops[(stops >= t0) & (stops <= t1)]
    keep = np.concatenate([[True], np.diff(stops) > 1e-12 * max(1.0, abs(t1))])
    stops = stops[keep]
    idx = np.clip(np.searchsorted(stops, wanted), 0, len(stops) - 1)
    idx_l = np.clip(idx - 1, 0, len(stops) - 1)
    best = np.where(np.abs(stops[idx_l] - wanted) < np.abs(stops[idx] - wanted), idx_l, idx)
    save_mask = np.zeros(stops.shape, dtype=bool)
    save_mask[best] = True
    # a switch merged with a nearby stop (within the 1e-12 above) marks that stop; the last
    # stop counts as one (a term may end there: the last step sees the field before it)
    switch_mask = np.zeros(stops.shape, dtype=bool)
    if bps.size:
        near = np.abs(stops[:, None] - bps[None, :]) <= 1e-12 * np.maximum(1.0, np.abs(stops))[
            :, None]
        switch_mask = near.any(axis=1)
    switch_mask[-1] = True
    return stops, save_mask, switch_mask


def kernel_array(a) -> np.ndarray:
    """A writable, C-contiguous float64 copy for the compiled kernels."""
    return np.array(a, dtype=float, order="C", copy=True)


def check_q0(q0, n_links: int, batch: int | None = None) -> np.ndarray:
    q = as_float_array("q0", q0, ndim_min=1)
    require_finite("q0", q)
    if q.shape[-1] != n_links + 2:
        raise ValueError(
            f"q0 must have N+2 = {n_links + 2} entries (x, y, theta_1..theta_N), got {q.shape}"
        )
    if batch is None:
        if q.ndim != 1:
            raise ValueError(f"q0 must be a 1-D state for simulate(), got shape {q.shape}")
        return q.copy()
    q = np.broadcast_to(q, (batch, n_links + 2)) if q.ndim == 1 else q
    if q.shape != (batch, n_links + 2):
        raise ValueError(f"q0 must have shape ({batch}, {n_links + 2}) or ({n_links + 2},), "
                         f"got {q.shape}")
    return np.array(q, dtype=float, order="C")  # writable copy (one numba signature)


def stops_and_atol(swimmer: Swimmer, field: FieldProgram, t_span, save_at,
                    points_per_period: int, m: Method):
    """The stop grid of one swimmer's run (:func:`time_grid` with the field's period and
    switches) and the scaled absolute tolerances: ``(stops, save, switch, atol (N+2,))``."""
    ts_ = as_float_array("t_span", t_span)
    stops, save_mask, switch_mask = time_grid(
        t_span, save_at, field.period,
        field.switch_times(*ts_) if ts_.shape == (2,) else [], points_per_period, 1001,
    )
    atol_vec = np.full(swimmer.n_links + 2, m.atol_value)
    atol_vec[:2] *= swimmer.lengths[0]
    return stops, save_mask, switch_mask, atol_vec


def result(out: np.ndarray, t_out: np.ndarray, swimmer: Swimmer, field: FieldProgram,
                info: dict) -> Trajectory:
    """The result of a run, refused when the state blew up."""
    if not np.all(np.isfinite(out)):
        raise IntegrationError("non-finite state: check the field and swimmer parameters")
    return Trajectory(t=t_out, q=out, u=field(t_out), swimmer=swimmer, field=field, info=info)


def shared_grid(flist: list, t_span, save_at, points_per_period: int):
    """The batch's shared time grid: period boundaries when every field has the same period,
    and every field's switching times."""
    ts_ = as_float_array("t_span", t_span)
    periods = {f.period for f in flist}
    period = periods.pop() if len(periods) == 1 else None
    sws: np.ndarray | list = (np.concatenate([f.switch_times(*ts_) for f in flist])
                              if ts_.shape == (2,) else [])
    return time_grid(t_span, save_at, period, sws, points_per_period, 201)
