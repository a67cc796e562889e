"""Compiled evaluation of field programs encoded as term tables.

A field program is a sum of *terms*; each term is a row of ``TERM_WIDTH`` floats whose columns
are named by :class:`Term` (the only place that knows the layout)::

    KIND        0 harmonic, 1 sampled (linear interpolation, held at the ends),
                2 sampled periodic (wraps over the table's span)
    T_START     active for t_start <= t < t_end (use -inf / inf)            [s]
    T_END                                                                   [s]
    SCALE       multiplies the whole term                                   [-]
    ALPHA0      rotation of the term by R(alpha0 + alpha_rate * t)          [rad]
    ALPHA_RATE                                                              [rad/s]
    OMEGA       angular frequency of the harmonic part                      [rad/s]
    A_X, A_Y    cos coefficient      harmonic:  A cos(omega t) + C sin(omega t) + D   [T]
    C_X, C_Y    sin coefficient                                             [T]
    D_X, D_Y    constant                                                    [T]
    OFFSET      first row of this term's samples in the shared table
    LENGTH      number of samples
    T_SHIFT     the samples are read at ``t - t_shift``                     [s]

so a term is ``scale * R(alpha0 + alpha_rate t) * v(t)`` on its window. Rotation, scaling,
switching, time shifts and sums all map term tables to term tables, so every composition of
:mod:`magswim.fields` objects compiles to the same evaluator. Code outside :mod:`magswim.fields`
asks :class:`magswim.fields.FieldProgram` (``switch_times``, ``max_frequency``,
``amplitude_bound``) instead of reading columns.

Compilation follows :mod:`magswim._jit`: :func:`eval_field` is inlined into its callers
(the integrators' right-hand sides), the rest are ``KERNEL`` entry points.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from .._jit import INLINE, KERNEL


class Term(IntEnum):
    """Column of a term table (``terms[:, Term.OMEGA]``)."""

    KIND = 0
    T_START = 1
    T_END = 2
    SCALE = 3
    ALPHA0 = 4
    ALPHA_RATE = 5
    OMEGA = 6
    A_X = 7
    A_Y = 8
    C_X = 9
    C_Y = 10
    D_X = 11
    D_Y = 12
    OFFSET = 13
    LENGTH = 14
    T_SHIFT = 15


TERM_WIDTH = len(Term)
# the columns as plain ints for the compiled kernels below (numba before 0.68 does not index an
# array with an IntEnum member)
(_KIND, _T_START, _T_END, _SCALE, _ALPHA0, _ALPHA_RATE, _OMEGA, _A_X, _A_Y, _C_X, _C_Y, _D_X, _D_Y,
 _OFFSET, _LENGTH, _T_SHIFT) = (int(c) for c in Term)
# values of the KIND column (plain ints: compiled code compares them with floats)
KIND_HARMONIC = 0
KIND_SAMPLED = 1
KIND_SAMPLED_PERIODIC = 2


@njit(**KERNEL)
def _interp(tab_t, tab_b, off, ln, tt, periodic):
    if ln == 1:
        return tab_b[off, 0], tab_b[off, 1]
    t0 = tab_t[off]
    t1 = tab_t[off + ln - 1]
    if periodic:
        span = t1 - t0
        tt = t0 + (tt - t0) - span * math.floor((tt - t0) / span)
    if tt <= t0:
        return tab_b[off, 0], tab_b[off, 1]
    if tt >= t1:
        return tab_b[off + ln - 1, 0], tab_b[off + ln - 1, 1]
    lo = 0
    hi = ln - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tab_t[off + mid] <= tt:
            lo = mid
        else:
            hi = mid
    ta = tab_t[off + lo]
    tb = tab_t[off + hi]
    w = (tt - ta) / (tb - ta)
    bx = tab_b[off + lo, 0] * (1.0 - w) + tab_b[off + hi, 0] * w
    by = tab_b[off + lo, 1] * (1.0 - w) + tab_b[off + hi, 1] * w
    return bx, by


@njit(**KERNEL)
def _sampled(terms, tab_t, tab_b, k, t):
    return _interp(tab_t, tab_b, int(terms[k, _OFFSET]), int(terms[k, _LENGTH]),
                   t - terms[k, _T_SHIFT], terms[k, _KIND] == KIND_SAMPLED_PERIODIC)


@njit(**INLINE)
def eval_field(terms, tab_t, tab_b, t):
    """Field ``(Bx, By)`` [T] at time ``t`` [s] for a term table ``terms (K, TERM_WIDTH)``."""
    bx = 0.0
    by = 0.0
    for k in range(terms.shape[0]):
        if t < terms[k, _T_START] or t >= terms[k, _T_END]:
            continue
        if terms[k, _KIND] == KIND_HARMONIC:
            w = terms[k, _OMEGA]
            cw = math.cos(w * t)
            sw = math.sin(w * t)
            vx = terms[k, _D_X] + terms[k, _A_X] * cw + terms[k, _C_X] * sw
            vy = terms[k, _D_Y] + terms[k, _A_Y] * cw + terms[k, _C_Y] * sw
        else:
            vx, vy = _sampled(terms, tab_t, tab_b, k, t)
        sc = terms[k, _SCALE]
        if terms[k, _ALPHA0] == 0.0 and terms[k, _ALPHA_RATE] == 0.0:
            bx += sc * vx
            by += sc * vy
        else:
            a = terms[k, _ALPHA0] + terms[k, _ALPHA_RATE] * t
            ca = math.cos(a)
            sa = math.sin(a)
            bx += sc * (ca * vx - sa * vy)
            by += sc * (sa * vx + ca * vy)
    return bx, by


@njit(**KERNEL)
def eval_field_many(terms, tab_t, tab_b, ts, out):
    """Evaluate at many times: ``ts (M,)`` [s] -> ``out (M, 2)`` [T]."""
    for i in range(ts.shape[0]):
        bx, by = eval_field(terms, tab_t, tab_b, ts[i])
        out[i, 0] = bx
        out[i, 1] = by


def empty_tables() -> tuple[np.ndarray, np.ndarray]:
    """Empty sample tables ``(t (0,), B (0, 2))`` for programs without sampled terms."""
    return np.zeros(0), np.zeros((0, 2))
