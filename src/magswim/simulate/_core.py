"""The explicit Runge-Kutta core: one tableau-driven driver for every compiled method.

:func:`rk_drive` integrates ``y' = f(t, y)`` through a list of *stops* with any explicit
tableau of :mod:`magswim.simulate._tableau` (packed into ``tab``, ``ctl``): adaptive steps with
an embedded error estimate (Dormand-Prince 5(4), 8(5,3)) or fixed steps (RK4). It is inlined
(``inline="always"``) into one small compiled entry point per *system* (the swimmer:
:func:`magswim.simulate.kernels.solve`; the swimmer with its variational equations:
:func:`magswim.analysis._variational.solve_aug`), which passes its right-hand side as two
functions of ``(sys, t, y, dy)``: ``f``, inlined into the stage loop, and ``f_call``, the same
function compiled on its own, for the two evaluations before the first step. ``sys`` is a tuple
of the system's arrays and scratch space. The tableau is a run-time argument, so one compiled
entry serves every method.

What the driver does, once for all methods:

* **Stops.** Steps are clipped to land exactly on every stop (requested output times, period
  boundaries, field discontinuities): a step that would end within 1 % of a stop, or beyond it,
  ends on it (:func:`clip_step`). Fixed-step methods take ``ceil(gap / dt)`` equal steps between
  consecutive stops.
* **Switches.** ``switch[s]`` marks a stop where the right-hand side may jump. The stages of
  the step that ends there with node ``c = 1`` are evaluated at ``nextafter(t_stop, -inf)``, on
  the old side of the jump, and the derivative at the stop is evaluated anew for the next step
  (:func:`stage_time`); elsewhere an FSAL method reuses its last stage.
* **Step control.** The standard controller of Hairer, Norsett & Wanner (*Solving ODEs I*,
  sec. II.4): ``h_new = h * min(fac_max, max(fac_min, safety * err**(-1/(q+1))))``
  (:func:`next_step`); a step that was clipped to a stop does not shrink the step the controller
  had chosen unless its error asks for it. Failures return a status: too many steps, step-size
  underflow (``h < 1e-14 max(1, |t|)``), non-finite error norm.
* **Starting step.** Hairer's heuristic (*Solving ODEs I*, sec. II.4, one Euler probe) with
  the first stop interval as its unit of time, so that it scales with the problem:
  :func:`probe_step`, :func:`starting_step`.
* **Error norm.** Over the first ``n_err`` components with scale ``atol_i + rtol max(|y_i|,
  |y_new_i|)``: root mean square (:func:`err_rms`) or DOP853's combination of its 5th- and
  3rd-order estimates (:func:`err_853`).

Dense output is not needed: the outputs are stops, integrated to exactly. The helpers are shared
with the lockstep kernel (:mod:`magswim.simulate._lanes`), which differs only where its
vectorisation needs it. Compilation follows :mod:`magswim._jit` (everything here is
inlined into its caller).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._jit import INLINE
from ._tableau import (
    CTL_FAC_MAX,
    CTL_FAC_MIN,
    CTL_FIXED,
    CTL_FSAL,
    CTL_NORM,
    CTL_ORDER,
    CTL_SAFETY,
    NORM_DOP853,
    TAB_B,
    TAB_C,
    TAB_E,
    TAB_E3,
)

STATUS_OK = 0
STATUS_MAX_STEPS = 1
STATUS_STEP_TOO_SMALL = 2
STATUS_NONFINITE = 3

STATUS_MESSAGES = {
    STATUS_MAX_STEPS: "maximum number of steps reached",
    STATUS_STEP_TOO_SMALL: "step size underflow",
    STATUS_NONFINITE: "non-finite error estimate (state blew up)",
}


@njit(**INLINE)
def clip_step(t, h, t_target):
    """The step to take from ``t`` [s]: ``h``, or the rest of the way to the stop ``t_target``
    when ``h`` would land within 1 % of it or beyond it; returns ``(step, last)``."""
    if t + 1.01 * h >= t_target:
        return t_target - t, True
    return h, False


@njit(**INLINE)
def stage_time(t, hs, c, last, switch, t_target):
    """Time of a stage with node ``c`` in the step ``[t, t + hs]``: ``t + c hs``, except that a
    stage at the end (``c == 1``) of a step that ends on a switching stop is evaluated just
    before it (the right-hand side is continuous on ``[t, t_target)``)."""
    if last and switch and c == 1.0:
        return np.nextafter(t_target, -np.inf)
    return t + c * hs


@njit(**INLINE)
def next_step(h, hs, err, accepted, last, expo, fac_min, fac_max, safety):
    """Step-size controller: the next step after a step ``hs`` with error norm ``err``
    (``expo = -1 / (q + 1)``). After a clipped last step before a stop (``last``) the step the
    controller had chosen (``h``) is kept unless the error asks for a smaller one."""
    if not accepted:
        return hs * max(fac_min, safety * err ** expo)
    fac = safety * err ** expo if err > 0 else fac_max
    fac = min(fac_max, max(fac_min, fac))
    if not last:
        return hs * fac
    return max(h, hs * fac) if fac > 1.0 else min(h, hs * fac)


@njit(**INLINE)
def probe_step(d0, d1, tau):
    """Hairer's first guess ``h0 = 0.01 ||y0|| / ||f(t0, y0)||`` from the scaled norms
    ``d0 = ||y0||``, ``d1 = ||f0||``; ``1e-6 tau`` when either is tiny (Hairer: ``1e-6``)."""
    return 1e-6 * tau if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1


@njit(**INLINE)
def starting_step(h0, d1, d2, order, tau):
    """The starting step ``min(100 h0, h1)`` from the probe ``h0`` (Hairer, *Solving ODEs I*,
    sec. II.4), where ``d2 = ||f(t0 + h0, y0 + h0 f0) - f0|| / h0`` estimates ``||y''||``.

    ``h1`` makes the leading error term ``h1**(q+1) ||y^(q+1)||`` about 0.01 (in tolerance
    units) with Hairer's estimate ``||y^(q+1)|| ~ max(||y'||, ||y''||)``, which takes for
    granted that the unit of time is the problem's time scale. Here the unit is ``tau`` (the
    first stop interval, the scale the caller asked for): ``h1 = tau (0.01 / max(d1 tau,
    d2 tau**2))**(1/(q+1))``. The starting step then scales with the problem: a problem run
    twice as fast (every rate doubled, the times halved) takes bit for bit the same steps at half
    the size. Both derivatives tiny: Hairer's cautious ``max(1e-6 tau, 1e-3 h0)``."""
    dm = max(d1 * tau, d2 * tau * tau)
    h1 = max(1e-6 * tau, h0 * 1e-3) if dm <= 1e-15 else tau * (0.01 / dm) ** (
        1.0 / (order + 1))
    return min(100.0 * h0, h1)


@njit(**INLINE)
def err_rms(e, n, hs):
    """Root-mean-square error norm from ``e = sum_i (w_i / sc_i)**2`` of the estimate's weights
    ``w = sum_j e_j k_j`` (the estimate is ``hs w``) over ``n`` components."""
    return abs(hs) * math.sqrt(e / n)


@njit(**INLINE)
def err_853(e5, e3, n, hs):
    """DOP853's error norm (Hairer's ``dop853.f``): ``|h| e5 / sqrt(n (e5 + 0.01 e3))`` from the
    scaled sums of squares of the 5th- and 3rd-order estimates' weights."""
    den = e5 + 0.01 * e3
    return abs(hs) * e5 / math.sqrt(den * n) if den > 0.0 else 0.0


@njit(**INLINE)
def rk_drive(f, f_call, sys, tab, ctl, y0, t_stops, save, switch, rtol, atol, n_err, h0,
             max_steps, out):
    """Integrate ``y' = f(sys, t, y)`` from ``t_stops[0]`` through every stop.

    Parameters
    ----------
    f, f_call : the right-hand side ``(sys, t, y (n,), dy (n,)) -> None``, inlined / called
    sys : tuple, the system's arrays and scratch (read by ``f`` only)
    tab : (s + 4, s) float, ctl : (CTL_SIZE,) float
        The packed tableau and controller (:meth:`magswim.simulate._tableau.Tableau.packed`).
    y0 : (n,) initial state at ``t_stops[0]``
    t_stops : (S,) strictly increasing stop times [s]
    save : (S,) bool, the stops written to ``out`` (in order)
    switch : (S,) bool, the stops where the right-hand side may jump
    rtol : float; atol : (n,) absolute tolerances (state units)
    n_err : the error norm (and the starting step) use components ``0..n_err-1``
    h0 : first step [s] (adaptive; <= 0 picks one), or the step ``dt`` of a fixed-step method
    max_steps : int, attempted steps allowed
    out : (n_saved, n), receives the saved states

    Returns
    -------
    status, n_fev, n_accepted, n_rejected : int
    """
    n = y0.shape[0]
    ns = tab.shape[1]
    fixed = ctl[CTL_FIXED] != 0.0
    fsal = ctl[CTL_FSAL] != 0.0
    dop853_norm = ctl[CTL_NORM] == NORM_DOP853
    safety = ctl[CTL_SAFETY]
    fac_min = ctl[CTL_FAC_MIN]
    fac_max = ctl[CTL_FAC_MAX]
    q = ctl[CTL_ORDER]
    expo = -1.0 / (q + 1.0)
    y = y0.copy()
    K = np.empty((ns, n))
    yt = np.empty(n)
    yn = np.empty(n)
    w = np.empty(n)
    w3 = np.empty(n)
    n_stops = t_stops.shape[0]
    t = t_stops[0]
    isave = 0
    if save[0]:
        out[0, :] = y
        isave = 1
    nfev = 0
    nacc = 0
    nrej = 0
    span = t_stops[n_stops - 1] - t
    if span <= 0.0:
        return STATUS_OK, nfev, nacc, nrej
    f_call(sys, t, y, K[0])
    nfev += 1
    h = h0
    if not fixed and h <= 0.0:
        d0 = 0.0
        d1 = 0.0
        for i in range(n_err):
            sc = atol[i] + rtol * abs(y[i])
            d0 += (y[i] / sc) ** 2
            d1 += (K[0, i] / sc) ** 2
        d0 = math.sqrt(d0 / n_err)
        d1 = math.sqrt(d1 / n_err)
        tau = t_stops[1] - t  # the unit of time of the starting-step heuristic
        h = min(probe_step(d0, d1, tau), span)
        for i in range(n):
            yt[i] = y[i] + h * K[0, i]
        f_call(sys, t + h, yt, K[1])
        nfev += 1
        d2 = 0.0
        for i in range(n_err):
            sc = atol[i] + rtol * abs(y[i])
            d2 += ((K[1, i] - K[0, i]) / sc) ** 2
        h = min(starting_step(h, d1, math.sqrt(d2 / n_err) / h, q, tau), span)
    have_k0 = True  # K[0] holds f at the current (t, y)
    steps = 0
    for s in range(1, n_stops):
        t_target = t_stops[s]
        sw = switch[s]
        # fixed steps: m equal substeps of the gap, their start times from the gap's start
        t_base = t
        m = max(1, int(math.ceil((t_target - t) / h0 - 1e-9))) if fixed else 1
        h_fixed = (t_target - t) / m
        j = 0
        while t < t_target:
            if steps >= max_steps:
                return STATUS_MAX_STEPS, nfev, nacc, nrej
            steps += 1
            if fixed:
                hs = h_fixed
                last = j == m - 1
            else:
                hs, last = clip_step(t, h, t_target)
                if hs < 1e-14 * max(1.0, abs(t)):
                    return STATUS_STEP_TOO_SMALL, nfev, nacc, nrej
            st0 = 1 if have_k0 else 0
            for st in range(st0, ns):
                # stage state y + hs sum_j a_sj k_j, over the nonzero coefficients
                for i in range(n):
                    yt[i] = y[i]
                for jj in range(st):
                    cf = hs * tab[st, jj]
                    if cf != 0.0:
                        for i in range(n):
                            yt[i] += cf * K[jj, i]
                f(sys, stage_time(t, hs, tab[ns + TAB_C, st], last, sw, t_target), yt, K[st])
            nfev += ns - st0
            have_k0 = True
            # the new state and the error estimates' weights, one component at a time
            for i in range(n):
                sb = 0.0
                se = 0.0
                s3 = 0.0
                for jj in range(ns):
                    kv = K[jj, i]
                    sb += tab[ns + TAB_B, jj] * kv
                    se += tab[ns + TAB_E, jj] * kv
                    s3 += tab[ns + TAB_E3, jj] * kv
                yn[i] = y[i] + hs * sb
                w[i] = se
                w3[i] = s3
            err = 0.0
            if not fixed:
                e = 0.0
                e3 = 0.0
                for i in range(n_err):
                    sc = atol[i] + rtol * max(abs(y[i]), abs(yn[i]))
                    e += (w[i] / sc) ** 2
                    e3 += (w3[i] / sc) ** 2
                err = err_853(e, e3, n_err, hs) if dop853_norm else err_rms(e, n_err, hs)
                if not math.isfinite(err):
                    return STATUS_NONFINITE, nfev, nacc, nrej
            if err <= 1.0:
                nacc += 1
                if last:
                    t = t_target
                elif fixed:
                    t = t_base + (j + 1) * h_fixed
                else:
                    t = t + hs
                j += 1
                for i in range(n):
                    y[i] = yn[i]
                if fsal:
                    for i in range(n):
                        K[0, i] = K[ns - 1, i]
                else:
                    have_k0 = False
                if not fixed:
                    h = next_step(h, hs, err, True, last, expo, fac_min, fac_max, safety)
            else:
                nrej += 1
                h = next_step(h, hs, err, False, last, expo, fac_min, fac_max, safety)
        if sw:
            # the right-hand side may jump here: its value at the stop is evaluated anew
            have_k0 = False
        if save[s]:
            out[isave, :] = y
            isave += 1
    return STATUS_OK, nfev, nacc, nrej
