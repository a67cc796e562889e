"""The Butcher tableaus written out in :mod:`magswim.simulate._tableau`: Butcher's order
conditions in exact arithmetic, and the tableaus against scipy's public integrators.

References: the order conditions ``b . Phi(t) = 1 / gamma(t)`` over the rooted trees ``t``
(J. C. Butcher; Hairer, Norsett & Wanner, *Solving ODEs I*, sec. II.2, theorem 2.13; 1, 1, 2, 4,
9, 20, 48, 115, 286 trees of orders 1..9); scipy's ``solve_ivp`` methods ``DOP853`` (Hairer's
``dop853.f`` coefficients) and ``RK45`` (Dormand-Prince 5(4)).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cache

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from magswim.fields import classic
from magswim.presets import PAPER, paper_swimmer
from magswim.simulate import kernels as I
from magswim.simulate._tableau import CTL_FIXED, DOP853, DOPRI5, RK4

# ------------------------------------------------------------------ rooted trees (test-only)
# a tree is the sorted tuple of its subtrees; the single node is ()


def _canon(children) -> tuple:
    return tuple(sorted(children))


def _grow(tree: tuple):
    """Every tree made from ``tree`` by attaching one new leaf to one of its nodes."""
    yield _canon((*tree, ()))
    for i, child in enumerate(tree):
        rest = tree[:i] + tree[i + 1:]
        for g in _grow(child):
            yield _canon((*rest, g))


@cache
def trees(order: int) -> frozenset:
    if order == 1:
        return frozenset({()})
    return frozenset(g for t in trees(order - 1) for g in _grow(t))


def _size(t: tuple) -> int:
    return 1 + sum(_size(c) for c in t)


def _gamma(t: tuple) -> int:
    return _size(t) * math.prod(_gamma(c) for c in t)


def _phi(tab, t: tuple) -> list:
    """Elementary weights ``Phi_i(t)`` over the stages (exact)."""
    s = tab.stages
    out = [Fraction(1)] * s
    for c in t:
        pc = _phi(tab, c)
        out = [out[i] * sum(tab.a[i][j] * pc[j] for j in range(s)) for i in range(s)]
    return out


def _weights_on(tab, w, order: int) -> list:
    """``w . Phi(t) - 1/gamma(t)`` (if ``w`` is the weights ``b``) or ``w . Phi(t)`` (an error
    estimate) for every tree of the given order."""
    return [sum(wi * p for wi, p in zip(w, _phi(tab, t), strict=True)) for t in trees(order)]


def test_the_tree_enumeration_counts_butchers_trees():
    assert [len(trees(k)) for k in range(1, 10)] == [1, 1, 2, 4, 9, 20, 48, 115, 286]


@pytest.mark.parametrize("tab, tol", [(DOPRI5, 0), (RK4, 0), (DOP853, Fraction(1, 10**25))],
                         ids=["dopri5", "rk4", "dop853"])
def test_order_conditions_hold_exactly_to_the_claimed_order_and_fail_beyond(tab, tol):
    s = tab.stages
    # the nodes are the row sums of A
    for i in range(s):
        assert abs(sum(tab.a[i]) - tab.c[i]) <= tol
    for p in range(1, tab.order + 1):
        res = [w - Fraction(1, _gamma(t)) for w, t in
               zip(_weights_on(tab, tab.b, p), trees(p), strict=True)]
        assert max(abs(r) for r in res) <= tol, (tab.name, p)
    # and not beyond: some condition of order p + 1 fails by far more than rounding
    res = [w - Fraction(1, _gamma(t)) for w, t in
           zip(_weights_on(tab, tab.b, tab.order + 1), trees(tab.order + 1), strict=True)]
    assert max(abs(r) for r in res) > Fraction(1, 10**8)


@pytest.mark.parametrize("tab", [DOPRI5, DOP853], ids=["dopri5", "dop853"])
def test_embedded_error_estimates_vanish_to_their_orders(tab):
    tol = Fraction(0) if tab is DOPRI5 else Fraction(1, 10**25)
    for e, p_hat in zip((tab.e, tab.e3), tab.error_orders, strict=False):
        for p in range(1, p_hat + 1):
            assert max(abs(v) for v in _weights_on(tab, e, p)) <= tol, (tab.name, p)
        # an estimate of the error: nonzero on some tree of the next order
        assert max(abs(v) for v in _weights_on(tab, e, p_hat + 1)) > Fraction(1, 10**8)


def test_packed_layout_fsal_and_adaptivity():
    assert DOPRI5.fsal and not DOP853.fsal and not RK4.fsal
    assert DOPRI5.adaptive and DOP853.adaptive and not RK4.adaptive
    tab, ctl = DOP853.packed()
    assert tab.shape == (16, 12) and not tab.flags.writeable
    np.testing.assert_array_equal(tab[:12], np.array(DOP853.a, dtype=float))
    assert ctl[CTL_FIXED] == 0.0 and RK4.packed()[1][CTL_FIXED] == 1.0


def _fixed(tab):
    """The packed tableau run with fixed steps (the error estimate ignored)."""
    t, c = tab.packed()
    c = c.copy()
    c[CTL_FIXED] = 1.0
    return t, c


@pytest.mark.slow
@pytest.mark.parametrize("tab, scipy_method", [(DOP853, "DOP853"), (DOPRI5, "RK45")],
                         ids=["dop853", "dopri5"])
def test_fixed_steps_reproduce_scipys_public_integrator(tab, scipy_method):
    """With the step forced to ``h`` (``first_step = max_step = h`` and tolerances so loose
    that no step is rejected) scipy's solve_ivp takes the same steps as the core in fixed-step
    mode: the same tableau gives the same numbers to rounding."""
    sw = paper_swimmer()
    u = classic(PAPER.b0, PAPER.omega)
    par = np.ascontiguousarray(sw.packed())
    terms = np.array(u.terms)
    tt, tb = (np.array(a) for a in u.tables)
    T, m = 2 * math.pi / PAPER.omega, 64
    h = T / m
    q0 = np.array([0.0, 0.0, 0.3, -0.4])
    ref = solve_ivp(lambda t, y: I.rhs_single(t, y, par, terms, tt, tb), (0.0, T), q0,
                    method=scipy_method, first_step=h, max_step=h, rtol=1e3, atol=1e3)
    assert ref.success and abs(len(ref.t) - 1 - m) <= 1
    t_tab, ctl = _fixed(tab)
    out = np.empty((2, 4))
    st, nf, na, _ = I.solve(t_tab, ctl, q0, np.array([0.0, T]), np.ones(2, bool),
                            np.ones(2, bool), par, terms, tt, tb, 0.0, np.zeros(4), h,
                            10**6, out)
    assert st == 0 and na == m
    np.testing.assert_allclose(out[-1], ref.y[:, -1], rtol=0, atol=2e-14)
    # a perturbed tableau is told apart (the comparison can fail)
    bad = t_tab.copy()
    bad[tab.stages, 0] *= 1 + 1e-9
    st, *_ = I.solve(bad, ctl, q0, np.array([0.0, T]), np.ones(2, bool), np.ones(2, bool),
                     par, terms, tt, tb, 0.0, np.zeros(4), h, 10**6, out)
    assert np.abs(out[-1] - ref.y[:, -1]).max() > 1e-12


def test_rk4_fixed_steps_match_a_plain_numpy_rk4():
    sw = paper_swimmer()
    u = classic(PAPER.b0, PAPER.omega)
    par = np.ascontiguousarray(sw.packed())
    terms = np.array(u.terms)
    tt, tb = (np.array(a) for a in u.tables)

    def f(t, y):
        return I.rhs_single(t, y, par, terms, tt, tb)

    h, m = 0.5 / 40, 40
    y = np.array([0.0, 0.0, 0.3, -0.4])
    q0 = y.copy()
    for j in range(m):  # the textbook loop (Kutta 1901)
        t = j * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    tab, ctl = RK4.packed()
    out = np.empty((2, 4))
    I.solve(tab, ctl, q0, np.array([0.0, 0.5]), np.ones(2, bool), np.zeros(2, bool), par, terms,
            tt, tb, 0.0, np.zeros(4), h, 10**6, out)
    np.testing.assert_allclose(out[-1], y, rtol=0, atol=1e-14)
