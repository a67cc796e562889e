"""Radau5, the compiled stiff integrator (``magswim.simulate._radau``): its tableau (Radau IIA's
closed form, the order conditions, the eigen-transformation), order 5 on the one-link swimmer's
closed form, the complex-step Jacobian (central differences, the analytic derivative) and the
force-balance connection it uses for the positions, the 40-link elastic filament against scipy's
Radau, stops and switches, batches against single runs, the registry and bad input.

References: E. Hairer & G. Wanner, *Solving ODEs II* (2nd ed. 1996), sec. IV.5 table 5.6
(Radau IIA, order 5) and IV.8 (the transformation, the error estimate's constants of RADAU5);
the closed form of a magnetic rod turning towards a constant field (:func:`_one_link`, checked
against the kernel's right-hand side); scipy's Radau at rtol 1e-12 for the filament."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim.fields import classic, constant, harmonic, switched
from magswim.fields.kernels import eval_field
from magswim.model import Swimmer, connection
from magswim.presets import magnetic_filament, paper_swimmer
from magswim.simulate import (
    METHOD_NAMES,
    IntegrationError,
    Radau5,
    Scipy,
    method_from_name,
    simulate,
    simulate_batch,
)
from magswim.simulate import _radau as R
from magswim.simulate import kernels as I
from magswim.simulate.methods import status_message

S6 = math.sqrt(6.0)


def _arrays(sw, u):
    c = np.ascontiguousarray
    return c(sw.packed()), c(u.terms), *(c(a) for a in u.tables)


# ------------------------------------------------------------------ the method's constants
def test_the_tableau_is_radau_iia_of_order_5_and_its_transformation_decouples():
    tb = R.tableau()
    a_closed = np.array([
        [(88 - 7 * S6) / 360, (296 - 169 * S6) / 1800, (-2 + 3 * S6) / 225],
        [(296 + 169 * S6) / 1800, (88 + 7 * S6) / 360, (-2 - 3 * S6) / 225],
        [(16 - S6) / 36, (16 + S6) / 36, 1 / 9]])  # Hairer & Wanner, table IV.5.6
    np.testing.assert_allclose(tb["a"], a_closed, rtol=0, atol=1e-15)
    np.testing.assert_allclose(tb["c"], [(4 - S6) / 10, (4 + S6) / 10, 1.0], rtol=0, atol=0)
    c, b = tb["c"], tb["b"]
    # B(5) and C(3): order 2s - 1 = 5 for the collocation method
    for k in range(1, 6):
        assert abs(b @ c ** (k - 1) - 1 / k) < 1e-15, k
    for k in range(1, 4):
        np.testing.assert_allclose(tb["a"] @ c ** (k - 1), c ** k / k, rtol=0, atol=1e-15)
    # the eigenvalues of A^-1 are the roots of z^3 - 9 z^2 + 36 z - 60 (the denominator of the
    # (2, 3)-Pade stability function), and T block-diagonalises A^-1
    for z in (tb["gamma"], tb["alpha"] + 1j * tb["beta"]):
        assert abs(z ** 3 - 9 * z ** 2 + 36 * z - 60) < 1e-12
    lam = np.array([[tb["gamma"], 0, 0], [0, tb["alpha"], tb["beta"]],
                    [0, -tb["beta"], tb["alpha"]]])
    np.testing.assert_allclose(tb["ti"] @ np.linalg.inv(tb["a"]) @ tb["t"], lam, rtol=0,
                               atol=1e-13)
    np.testing.assert_allclose(tb["ti"] @ tb["t"], np.eye(3), rtol=0, atol=1e-14)
    # the error estimate's weights: RADAU5's DD1..DD3
    np.testing.assert_allclose(tb["dd"], [-(13 + 7 * S6) / 3, (-13 + 7 * S6) / 3, -1 / 3],
                               rtol=1e-13)
    # the kernels read the same numbers
    assert (R.GAM, R.ALP, R.BET) == (tb["gamma"], tb["alpha"], tb["beta"])
    assert (R.DD1, R.DD2, R.DD3) == tuple(tb["dd"])
    assert R.T32 == 1.0 and R.T33 == 0.0


# ------------------------------------------------------------------ the one-link swimmer
def _one_link():
    """A single magnetised link (the compiled core takes N = 1; ``Swimmer`` wants N >= 2) in
    a constant field at angle ``phi``: it turns about its centre,
    ``theta_dot = -k sin(theta - phi)`` with ``k = mu B / (xi_n L^3 / 12)``, so
    ``tan((theta - phi)/2) = tan((theta0 - phi)/2) exp(-k t)``."""
    par = np.ascontiguousarray(paper_swimmer().packed()[:, :1])
    b0, phi = 3e-3, 0.7
    u = constant(b0 * math.cos(phi), b0 * math.sin(phi))
    terms, (tt, tb) = np.ascontiguousarray(u.terms), u.tables
    L, xin, mu = par[0, 0], par[2, 0], par[3, 0]
    k = mu * b0 / (xin * L ** 3 / 12)
    return par, terms, np.ascontiguousarray(tt), np.ascontiguousarray(tb), L, k, phi


def _closed_form(t, q0, L, k, phi):
    th = phi + 2 * np.arctan(np.tan((q0[2] - phi) / 2) * np.exp(-k * t))
    cx, cy = q0[0] + L / 2 * math.cos(q0[2]), q0[1] + L / 2 * math.sin(q0[2])
    return np.array([cx - L / 2 * math.cos(th), cy - L / 2 * math.sin(th), th])


def _run_core(q0, stops, rtol, atol, h0, par, terms, tt, tb, ctl=None):
    save = np.zeros(len(stops), dtype=bool)
    save[[0, -1]] = True
    switch = np.zeros(len(stops), dtype=bool)
    switch[-1] = True
    out = np.empty((2, q0.shape[0]))
    st = R.radau_solve(q0, stops, save, switch, par, terms, tt, tb, rtol, atol, h0, 10 ** 6,
                       R.controls() if ctl is None else ctl, out)
    return out[-1], st


def test_the_one_link_closed_form_is_the_kernels_motion():
    # the formula the next tests compare with is the compiled right-hand side's
    par, terms, tt, tb, L, k, phi = _one_link()
    for th in (0.3, -2.0, 2.9):
        f = I.rhs_single(0.0, np.array([0.0, 0.0, th]), par, terms, tt, tb)
        rate = -k * math.sin(th - phi)
        np.testing.assert_allclose(f, [L / 2 * math.sin(th) * rate, -L / 2 * math.cos(th) * rate,
                                       rate], rtol=1e-13, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize("amplitude", [0.01, -2.0])
def test_fixed_steps_converge_at_order_5(amplitude):
    # stops every T/m and a loose tolerance: every step is one gap, none rejected, so the error
    # at T is the method's global error with step T/m; it falls as m**-5 (a nearly linear
    # problem, and a strongly nonlinear one: theta - phi from -2 rad to -0.04 rad). The Newton
    # iterations are run to convergence (fnewt): at this tolerance they would stop after one
    # iteration, whose error (the extrapolated guess's, contracted once) is of order 4.
    par, terms, tt, tb, L, k, phi = _one_link()
    T = 4.0 / k
    q0 = np.array([0.0, 0.0, phi + amplitude])
    exact = _closed_form(T, q0, L, k, phi)
    errs = []
    for m in (16, 32, 64):
        q, st = _run_core(q0, np.linspace(0.0, T, m + 1), 0.1, np.full(3, 1e-3), T / m, par,
                          terms, tt, tb, R.controls(fnewt=1e-12, nit=30))
        assert st[0] == 0 and st[2] == m and st[3] == 0, st
        errs.append(abs(q[2] - exact[2]))
    slopes = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((slopes > 4.6) & (slopes < 5.5)), (errs, slopes)


def test_the_one_link_closed_form_at_tolerances_down_to_1e_10():
    par, terms, tt, tb, L, k, phi = _one_link()
    T = 6.0 / k
    q0 = np.array([0.0, 0.0, phi - 2.5])
    exact = _closed_form(T, q0, L, k, phi)
    stops = np.array([0.0, T / 3, T])
    errs = []
    for rtol in (1e-4, 1e-7, 1e-10):
        atol = np.array([rtol * 1e-3 * L, rtol * 1e-3 * L, rtol * 1e-3])
        q, st = _run_core(q0, stops, rtol, atol, 0.0, par, terms, tt, tb)
        assert st[0] == 0
        # angle (relative to its total turn) and positions (relative to the link length)
        e = max(abs(q[2] - exact[2]) / 2.5, np.abs(q[:2] - exact[:2]).max() / L)
        assert e < 30 * rtol, (rtol, e)  # the tolerance is about the error achieved
        errs.append(e)
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-8, errs


# ------------------------------------------------------------------ the Jacobian, the connection
def _bent_filament(n):
    sw = magnetic_filament(n)
    u = classic(5e-3, 2 * math.pi)
    rng = np.random.default_rng(3)
    y = np.concatenate([[1e-4, -2e-4], 0.4 * np.cumsum(rng.standard_normal(n)) / math.sqrt(n)])
    return sw, u, y


def _jac_cs(t, y, par, terms, tt, tb):
    n = par.shape[1]
    jac = np.zeros((n + 2, n))
    R.jac_cs(t, y, par, terms, tt, tb, np.empty(n, complex), np.empty((n, 4), complex),
             np.empty(n, complex), np.empty(n + 2, complex), jac)
    return jac


def test_the_complex_step_jacobian_is_the_limit_of_central_differences():
    sw, u, y = _bent_filament(40)
    par, terms, tt, tb = _arrays(sw, u)
    t = 0.13  # the field is on and oblique
    jac = _jac_cs(t, y, par, terms, tt, tb)

    def central(h):
        out = np.empty_like(jac)
        for k in range(jac.shape[1]):
            yp, ym = y.copy(), y.copy()
            yp[2 + k] += h
            ym[2 + k] -= h
            out[:, k] = (I.rhs_single(t, yp, par, terms, tt, tb)
                         - I.rhs_single(t, ym, par, terms, tt, tb)) / (2 * h)
        return out

    scale = np.abs(jac).max(axis=1, keepdims=True)  # per row: the position rows are [m/s]
    d3, d4, d6 = (np.abs(central(h) - jac) / scale for h in (1e-3, 1e-4, 1e-6))
    assert d6.max() < 1e-6, d6.max()
    # second-order truncation error towards the complex step (no step error of its own)
    assert d3.max() / d4.max() > 50, (d3.max(), d4.max())
    np.testing.assert_array_equal(jac, _jac_cs(t, y, par, terms, tt, tb))
    # nothing depends on x, y: the columns the kernel leaves out are exactly zero
    shifted = y.copy()
    shifted[:2] += (3e-3, -5e-3)
    np.testing.assert_array_equal(I.rhs_single(t, shifted, par, terms, tt, tb),
                                  I.rhs_single(t, y, par, terms, tt, tb))


def test_the_complex_step_jacobian_is_exact_on_the_one_link_swimmer():
    par, terms, tt, tb, L, k, phi = _one_link()
    for th in (0.3, -1.1, 2.5):
        jac = _jac_cs(0.0, np.array([0.0, 0.0, th]), par, terms, tt, tb)[:, 0]
        analytic = np.array([-L / 2 * k * math.sin(2 * th - phi),
                             L / 2 * k * math.cos(2 * th - phi), -k * math.cos(th - phi)])
        np.testing.assert_allclose(jac, analytic, rtol=1e-13, atol=1e-13 * np.abs(analytic).max())


def _chain_shift_solve(y, f, par, bx, by, sig, r):
    n = par.shape[1]
    base = np.empty((n, R.CB_SIZE))
    assert R.chain_linearise(y, f, par, bx, by, base) == 0
    dt = type(sig)
    fac = np.empty((n, R.CF_SIZE), dt)
    assert R.chain_factor(base, sig, fac) == 0
    x = np.array(r, dtype=dt)
    R.chain_solve(fac, x, np.empty(n, dt))
    return x


@pytest.mark.parametrize("n", [2, 3, 40, 200])
def test_the_chain_solve_is_the_dense_solve_of_the_complex_step_jacobian(n):
    # two independent routes to (sigma - J)^-1 r: the O(N) articulated sweep of the analytically
    # linearised balance, and LU of the complex-step Jacobian through the model kernel; at the
    # shifts of steps from 1e-6 to 0.1 periods, real (gamma / h) and complex ((alpha - i beta)
    # / h), on a bent filament in an oblique field
    sw, u, y = _bent_filament(n)
    par, terms, tt, tb = _arrays(sw, u)
    t = 0.13
    bx, by = (float(b) for b in u(t))
    f = I.rhs_single(t, y, par, terms, tt, tb)
    jac = _jac_cs(t, y, par, terms, tt, tb)[2:]
    rng = np.random.default_rng(11)
    fwd = 0.0
    bwd = 0.0
    for h in (1e-6, 1e-3, 2e-2, 1e-1):
        for sig in (R.GAM / h, complex(R.ALP, -R.BET) / h):
            r = rng.standard_normal(n) + (1j * rng.standard_normal(n) if isinstance(sig, complex)
                                          else 0.0)
            m = sig * np.eye(n) - jac
            dense = np.linalg.solve(m, r)
            chain = _chain_shift_solve(y, f, par, bx, by, sig, r)
            fwd = max(fwd, np.abs(chain - dense).max() / np.abs(dense).max())
            # backward error: the residual in the dense matrix's scale
            bwd = max(bwd, np.abs(m @ chain - r).max() / (np.abs(m).max() * np.abs(chain).max()))
    if n <= 3:
        assert fwd < 1e-13 and bwd < 1e-14, (fwd, bwd)
    else:
        # rounding grows along the chain (the sweep does not pivot), most at long steps (the
        # worst measured: 2e-11 of the matrix at N = 200, h = 0.1 periods); a simplified Newton
        # iteration needs nothing near that
        assert fwd < 1e-8 and bwd < 1e-9, (fwd, bwd)


def test_the_chain_solve_is_exact_on_the_one_link_swimmer():
    # one link: J = -k cos(theta - phi) (the closed form of the one-link swimmer), so
    # (sigma - J)^-1 r = r / (sigma + k cos(theta - phi))
    par, terms, tt, tb, L, k, phi = _one_link()
    for th in (0.3, -1.1, 2.5):
        y = np.array([0.0, 0.0, th])
        f = I.rhs_single(0.0, y, par, terms, tt, tb)
        bx, by = eval_field(terms, tt, tb, 0.0)
        for sig in (3.0 * k, complex(2.0, -1.5) * k):
            x = _chain_shift_solve(y, f, par, bx, by, sig, [1.0])
            np.testing.assert_allclose(x[0], 1.0 / (sig + k * math.cos(th - phi)), rtol=1e-13)


@pytest.mark.parametrize("n", [8, 40])
def test_the_chain_and_dense_newton_solves_take_the_same_steps(n):
    # the same controls on both paths: the same exact Jacobian, so the same steps, Jacobians
    # and factorisations, and the same motion to rounding
    sw = magnetic_filament(n)
    par, terms, tt, tb = _arrays(sw, classic(5e-3, 2 * math.pi))
    stops = np.array([0.0, 0.5, 1.0])
    save = np.ones(3, bool)
    switch = np.zeros(3, bool)
    atol = np.full(n + 2, 1e-9)
    outs, stats = [], []
    for dense in (False, True):
        out = np.empty((3, n + 2))
        stats.append(R.radau_solve(np.zeros(n + 2), stops, save, switch, par, terms, tt, tb,
                                   1e-6, atol, 0.0, 100_000, R.controls(dense=dense, thet=0.3,
                                                                        keep=2.0), out))
        outs.append(out)
    assert stats[0] == stats[1] and stats[0][0] == R.STATUS_OK
    assert _chain_error(outs[0], outs[1], float(sw.lengths[0])) < 1e-10


@pytest.mark.parametrize("n", [2, 40])
def test_the_positions_follow_the_angles_through_the_force_balance(n):
    # x_dot = C(theta) theta_dot, the swimmer's connection: the compiled one (used for the
    # positions' stage increments) against the kernel's own velocities and the model's C
    sw, u, y = _bent_filament(n)
    par, terms, tt, tb = _arrays(sw, u)
    f = I.rhs_single(0.13, y, par, terms, tt, tb)
    vx, vy = R.connection_apply(y, par, np.ascontiguousarray(f[2:]))
    np.testing.assert_allclose([vx, vy], f[:2], rtol=1e-12, atol=1e-12 * np.abs(f[:2]).max())
    w = np.random.default_rng(5).standard_normal(n)
    np.testing.assert_allclose(R.connection_apply(y, par, w), connection(y[2:], sw) @ w,
                               rtol=1e-12)


# ------------------------------------------------------------------ the stiff elastic chain
def _chain_error(q, ref, length):
    return max(np.abs(q[:, 2:] - ref[:, 2:]).max(), np.abs(q[:, :2] - ref[:, :2]).max() / length)


@pytest.fixture(scope="module")
def filament40():
    sw = magnetic_filament(40)
    u = classic(5e-3, 2 * math.pi)  # period 1 s
    ts = np.linspace(0.0, 1.0, 5)
    ref = simulate(sw, u, (0, 1.0), np.zeros(42), method=Scipy("Radau", rtol=1e-12, atol=1e-14),
                   save_at=ts)
    return sw, u, ts, ref


@pytest.mark.slow
@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_the_40_link_filament_agrees_with_scipy_radau(filament40, rtol):
    # one period from rest (the stiff transient included: the bending modes relax at up to
    # ~1e7 /s); angles [rad] and positions [link lengths] within ten times the tolerance
    sw, u, ts, ref = filament40
    r = simulate(sw, u, (0, 1.0), np.zeros(42), method=Radau5(rtol=rtol, atol=rtol * 1e-3),
                 save_at=ts)
    e = _chain_error(r.q, ref.q, float(sw.lengths[0]))
    assert e < 10 * rtol, e
    assert r.info["method"] == "radau5" and r.info["n_jac"] >= 1 and r.info["n_lu"] >= 1
    assert r.info["n_accepted"] < 1000  # the explicit core needs ~1e6 steps here


def test_the_default_radau5_on_the_default_output_grid(filament40):
    sw, u, ts, ref = filament40
    r = simulate(sw, u, (0, 1.0), np.zeros(42), method="radau5")
    assert r.q.shape == (201, 42)
    idx = np.searchsorted(r.t, ts)
    np.testing.assert_allclose(r.t[idx], ts, rtol=0, atol=1e-15)
    assert _chain_error(r.q[idx], ref.q, float(sw.lengths[0])) < 1e-5


# ------------------------------------------------------------------ stops and switches
def test_a_switch_mid_run_equals_the_two_pieces():
    sw = magnetic_filament(8)
    u = classic(5e-3, 2 * math.pi)
    ts = 0.37
    prog = switched([u, u.rotated(1.2)], [0.0, ts, 1.0])
    m = Radau5(rtol=1e-9, atol=1e-12)
    q0 = np.zeros(10)
    whole = simulate(sw, prog, (0, 1.0), q0, method=m, save_at=[0.0, ts, 1.0])
    a = simulate(sw, u, (0, ts), q0, method=m, save_at=[0.0, ts])
    b = simulate(sw, u.rotated(1.2), (ts, 1.0), a.q[-1], method=m, save_at=[ts, 1.0])
    length = float(sw.lengths[0])
    # the first piece is the same integration, step for step
    np.testing.assert_array_equal(whole.q[1], a.q[-1])
    assert _chain_error(whole.q[2:], b.q[-1:], length) < 1e-8
    ref = simulate(sw, prog, (0, 1.0), q0, method=Scipy("Radau", rtol=1e-12, atol=1e-14),
                   save_at=[0.0, ts, 1.0])
    assert _chain_error(whole.q, ref.q, length) < 1e-8
    # the switch matters: the field that stays on ends far away
    on = simulate(sw, u, (0, 1.0), q0, method=m, save_at=[0.0, ts, 1.0])
    assert _chain_error(on.q[2:], whole.q[2:], length) > 1e-2


@pytest.mark.parametrize("linear", ["chain", "dense"])
def test_nothing_that_assumes_smoothness_crosses_a_switch(linear):
    # the same field in 20 windows: every window edge is a switch, after which the Jacobian, the
    # factorisations and the Newton guess start afresh; the motion is the field's that stays on
    sw = magnetic_filament(8)
    u = classic(5e-3, 2 * math.pi)
    times = np.linspace(0.0, 1.0, 21)
    m = Radau5(rtol=1e-7, atol=1e-10, linear=linear)
    a = simulate(sw, switched([u] * 20, times), (0, 1.0), np.zeros(10), method=m, save_at=times)
    b = simulate(sw, u, (0, 1.0), np.zeros(10), method=m, save_at=times)
    assert a.info["n_jac"] >= 20 and a.info["n_lu"] >= 20
    if linear == "dense":
        # the dense path keeps its costly Jacobian for many steps; the chain's is renewed
        # after nearly every step anyway (contraction above 0.01)
        assert b.info["n_jac"] < 20
    assert _chain_error(a.q, b.q, float(sw.lengths[0])) < 1e-6


def test_a_term_that_ends_with_the_run_is_seen_by_the_last_step():
    # the field switches off exactly at t1: the last step's stages with c = 1 see the field
    # before it, so the run equals the one on the field that stays on
    sw = magnetic_filament(6)
    u = classic(5e-3, 2 * math.pi)
    save = [0.0, 0.5, 1.0]
    a = simulate(sw, u.windowed(0.0, 1.0), (0, 1.0), np.zeros(8), method=Radau5(), save_at=save)
    b = simulate(sw, u, (0, 1.0), np.zeros(8), method=Radau5(), save_at=save)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-13)


# ------------------------------------------------------------------ batches
def _rotating(b0, omega):
    return harmonic(omega, cos=(b0, 0.0), sin=(0.0, b0))


@pytest.mark.parametrize("case", ["anti-aligned filament", "paper swimmer, rotating field"])
def test_the_chain_path_where_magnetic_torques_destabilise_and_on_passive_joints(case):
    # links that start against a constant field (d tau / d theta > 0: the link terms of the
    # chain's sweep lower its pivots) and the paper's passive two-link swimmer in a rotating
    # field; both paths against scipy's Radau at rtol 1e-12, within 100 times rtol
    if case == "anti-aligned filament":
        sw = magnetic_filament(12)
        u = constant(5e-3, 1e-4)
        q0 = np.pi + 0.01 * np.sin(np.arange(14.0))
        q0[:2] = 0.0
        t1 = 1.0
    else:
        sw = paper_swimmer()
        u = _rotating(5e-3, 2 * math.pi)
        q0 = np.zeros(4)
        t1 = 2.0
    ref = simulate(sw, u, (0, t1), q0, method=Scipy("Radau", rtol=1e-12, atol=1e-15),
                   save_at=[0.0, t1])
    length = float(sw.lengths.sum())
    for linear in ("chain", "dense"):
        r = simulate(sw, u, (0, t1), q0, method=Radau5(rtol=1e-8, atol=1e-11, linear=linear),
                     save_at=[0.0, t1])
        assert _chain_error(r.q, ref.q, length) < 1e-6, (linear, _chain_error(r.q, ref.q, length))
    # large motions: the anti-aligned links turn over, the paper's swimmer follows the rotation
    assert np.abs(r.q[-1, 2:] - q0[2:]).max() > 1.0


@pytest.mark.slow
def test_a_batch_equals_the_single_runs():
    sws = [magnetic_filament(6, sperm_number=sp, magnetoviscous=mn)
           for sp, mn in ((3.0, 1.0), (4.0, 0.5), (2.0, 2.0))]
    u = classic(5e-3, 2 * math.pi)
    m = Radau5(rtol=1e-7, atol=1e-10)
    save = [0.0, 0.25, 1.0]
    many = simulate_batch(Swimmer.stack(sws), u, (0, 1.0), np.zeros(8), method=m, save_at=save)
    assert many.stats.shape == (3, 4) and np.all(many.stats[:, 0] == 0)
    for i, s in enumerate(sws):
        one = simulate(s, u, (0, 1.0), np.zeros(8), method=m, save_at=save)
        np.testing.assert_array_equal(many.q[i], one.q)
        assert list(many.stats[i, 1:]) == [one.info["n_fev"], one.info["n_accepted"],
                                           one.info["n_rejected"]]
    # progress chunks (one sample each) give the same result
    seen = []
    again = simulate_batch(Swimmer.stack(sws), u, (0, 1.0), np.zeros(8), method=m, save_at=save,
                           progress=lambda d, t: seen.append((d, t)))
    np.testing.assert_array_equal(again.q, many.q)
    assert seen[0] == (0, 3) and seen[-1] == (3, 3)


# ------------------------------------------------------------------ the registry, failures, input
def test_radau5_is_in_the_registry():
    assert "radau5" in METHOD_NAMES
    m = method_from_name("radau5", rtol=1e-8, atol=1e-11)
    assert isinstance(m, Radau5) and m.name == "radau5" and (m.rtol, m.atol) == (1e-8, 1e-11)
    assert method_from_name("radau5") == Radau5()
    assert Radau5().describe() == {"rtol": 1e-6, "atol": 1e-9, "max_steps": 1_000_000,
                                   "first_step": 0.0, "linear": "chain", "method": "radau5"}


def test_failures_are_reported():
    sw = magnetic_filament(10)
    u = classic(5e-3, 2 * math.pi)
    with pytest.raises(IntegrationError, match=r"maximum number of steps reached \(raise "
                                               r"max_steps\)"):
        simulate(sw, u, (0, 1.0), np.zeros(12), method=Radau5(max_steps=5))
    with pytest.raises(IntegrationError, match=r"2 of 2 samples failed.*maximum number"):
        simulate_batch(Swimmer.stack([sw, sw]), u, (0, 1.0), np.zeros(12),
                       method=Radau5(max_steps=5))
    assert "singular" in status_message(R.STATUS_SINGULAR)


@pytest.mark.parametrize("kw, name", [
    ({"rtol": 0.0}, "rtol"), ({"rtol": 1.0}, "rtol"), ({"rtol": math.nan}, "rtol"),
    ({"atol": 0.0}, "atol"), ({"atol": -1e-9}, "atol"), ({"max_steps": 0}, "max_steps"),
    ({"max_steps": 2.5}, "max_steps"), ({"first_step": -1.0}, "first_step"),
    ({"first_step": math.nan}, "first_step"), ({"linear": "lu"}, "linear"),
])
def test_bad_input_is_one_clear_error_naming_the_parameter(kw, name):
    with pytest.raises(ValueError, match=f"^{name} must") as exc:
        Radau5(**kw)
    assert "\n" not in str(exc.value)
    if set(kw) <= {"rtol", "atol"}:  # the registry's settings (TOML, CLI) take the same path
        with pytest.raises(ValueError, match=f"^{name} must"):
            method_from_name("radau5", **kw)
