"""``magswim reproduce --quick`` runs end to end, and every number it reports is recomputed here
by an independent route: scipy's ``solve_ivp`` on the model's public right-hand side (not the
library's compiled integrators, field programs or Newton solver), finite differences and
Liouville's formula for the multipliers, the red-loop fit redone from the paper's four numbers,
the dense reference solve of the force balance for the loop displacements, closed forms where the
physics has one. Each reference names its source; no test compares the report with the code path
that produced it.
"""

from __future__ import annotations

import json
import math
import re
from functools import partial

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import quad, simpson, solve_ivp
from scipy.optimize import brentq, minimize

from magswim.cli import main
from magswim.geometry import black_loop
from magswim.model import Swimmer
from magswim.model.kinematics import mobility_dense, rhs
from magswim.presets import PAPER, paper_swimmer

B0, W = PAPER.b0, PAPER.omega  # the paper: 30 G, 2 pi rad/s
T = 2 * math.pi / W
RED = PAPER.red_loop  # the paper: theta1 = 0.35 sin(wt - 1.817), theta2 = 0.53 sin(wt - 0.7186)
KEYS = {"quantity", "value", "unit", "paper_value", "paper_unit", "relative_difference",
        "absolute_difference", "basis", "how", "figure", "note", "paper", "ours"}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep")
    r = CliRunner().invoke(main, ["reproduce", "--quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out, json.loads((out / "numbers.json").read_text())


def _row(numbers, quantity):
    for sec in numbers["sections"].values():
        for row in sec["rows"]:
            if row["quantity"] == quantity:
                return row
    raise KeyError(quantity)


def _section(numbers, start):
    (sec,) = [v for k, v in numbers["sections"].items() if k.startswith(start)]
    return sec


# ------------------------------------------------------------------ independent machinery
def _classic(t):
    """The paper's field B0 (1, sin wt) [T], written out (not a FieldProgram)."""
    return np.array([B0, B0 * math.sin(W * t)])


def _ivp(swimmer, field, t_span, q0, rtol=1e-11, atol=1e-14, **kw):
    """scipy DOP853 on the model's public rhs, positions and angles together."""
    return solve_ivp(lambda t, q: rhs(q[2:], field(t), swimmer), t_span, q0, method="DOP853",
                     rtol=rtol, atol=atol, **kw)


def _theta_map(swimmer, field, period, rtol=1e-13):
    def f(t, th):
        return rhs(th, field(t), swimmer)[2:]

    def S(th):
        return solve_ivp(f, (0.0, period), th, method="DOP853", rtol=rtol, atol=1e-15).y[:, -1]

    return f, S


def _unit_field(t):
    """classic(1, 1) written out: (1, sin t), period 2 pi (the dimensionless swimmer's)."""
    return np.array([1.0, math.sin(t)])


def _lstsq_harmonics(t, theta, omega):
    """theta_i ~ c_i + A_i cos(w t) + B_i sin(w t) by least squares (not the DFT mean of the
    report): amplitude hypot(A, B), phase atan2(A, B) of a sin(w t + phi)."""
    M = np.column_stack([np.ones_like(t), np.cos(omega * t), np.sin(omega * t)])
    coef = np.linalg.lstsq(M, theta, rcond=None)[0]
    return np.hypot(coef[1], coef[2]), np.arctan2(coef[1], coef[2])


def _steady_harmonics(mn, periods=12, samples=256):
    """Steady first harmonics of the SI paper swimmer at Mn_1 = mn, by scipy from rest."""
    sw = paper_swimmer(magnetoviscous=mn)
    sol = _ivp(sw, _classic, (0.0, periods * T), np.zeros(4), rtol=1e-11, dense_output=True)
    t = (periods - 1) * T + np.arange(samples) * T / samples
    return _lstsq_harmonics(t, sol.sol(t)[2:].T, W)


def _centroid(q, lengths):
    """Length-weighted centre of the links' midpoints from q = (x, y, theta...)."""
    L = np.asarray(lengths, dtype=float)
    th = q[2:]
    seg = L[:, None] * np.stack([np.cos(th), np.sin(th)], -1)
    pts = np.vstack([np.zeros(2), np.cumsum(seg, axis=0)]) + q[:2]
    mid = 0.5 * (pts[1:] + pts[:-1])
    return (L[:, None] * mid).sum(axis=0) / L.sum()


# ------------------------------------------------------------------ the report itself
@pytest.mark.slow
def test_report_files_rows_units_and_figure_links(report):
    out, numbers = report
    html = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    assert "magswim reproduce --quick" in md
    assert "| quantity | paper | ours | difference | basis | note | figure |" in md
    figures = [f for sec in numbers["sections"].values() for f in sec["figures"]]
    assert "floquet_multipliers.png" in figures  # the Floquet section has its figure
    # every figure inline once, with the anchor the table links to
    assert html.count("data:image/png;base64,") == len(figures) == len(set(figures))
    for f in figures:
        assert (out / f).stat().st_size > 10_000
        anchor = "fig-" + f[:-4].replace("_", "-")
        assert f"id='{anchor}'" in html
    rows = [r for sec in numbers["sections"].values() for r in sec["rows"]]
    assert len(rows) >= 23
    for sec in numbers["sections"].values():
        assert sec["rows"], "every section compares at least one number"
    for r in rows:
        assert set(r) == KEYS, r["quantity"]
        assert r["basis"] in numbers["meta"]["bases"]
        assert r["how"] and r["note"], r["quantity"]
        assert r["figure"] in figures, r["quantity"]
        assert f"href='#fig-{r['figure'][:-4].replace('_', '-')}'" in html
        # the unit in the label is the unit of the value
        m = re.search(r"\[([^\]]+)\]$", r["quantity"])
        if m and m.group(1) in ("mm", "rad", "L1"):
            assert r["unit"] == m.group(1), r["quantity"]
        # a relative difference on every row with a non-zero paper number; (ours - paper) /
        # paper, recomputed from the two stored numbers
        p = r["paper_value"]
        if isinstance(p, int | float) and not isinstance(p, bool):
            if p != 0:
                assert r["relative_difference"] == pytest.approx((r["value"] - p) / p,
                                                                 rel=1e-12)
            else:
                assert r["absolute_difference"] == pytest.approx(r["value"], abs=1e-300)
        else:
            assert r["relative_difference"] is None
    # rows that agree by construction say so
    for q in ("theta1 amplitude [rad]", "theta1 phase [rad]", "theta2 amplitude [rad]",
              "theta2 phase [rad]", "turning time vs magnetisation: exponent of t ~ h^k"):
        assert _row(numbers, q)["basis"] == "by construction", q


def test_values_are_in_the_unit_the_label_states(report):
    """[mm] rows hold millimetres: the translation speed is 0.57 mm per period (0.566 mm from
    the characterisation test of magswim.planning, 5.7e-4 m), not 5.7e-4."""
    _, numbers = report
    d = _row(numbers, "displacement per period [mm]")
    assert d["unit"] == "mm" and 0.5 < d["value"] < 0.6
    sides = _row(numbers, "rectangle side lengths [mm]")["value"]
    assert all(1.0 < v < 3.0 for v in sides)  # 4 periods of ~0.57 mm: ~2 mm
    stokes, simulated = _row(numbers, "red loop: displacement per cycle, Stokes vs simulated "
                                      "[L1]")["value"]
    assert 0.05 < stokes < 0.2 and 0.05 < simulated < 0.2  # link lengths, not metres


def test_notes_follow_the_numbers(report):
    """A conclusion is printed only when the numbers support it: the design note speaks of the
    limit only as far as the grid resolves it, the stability note only with both multipliers
    below 1."""
    _, numbers = report
    des = _section(numbers, "Optimal magnetisation")
    r = _row(numbers, "optimal ratio c2/c1 (within the fabrication limit 2)")
    assert not des["numbers"]["refined"]  # quick mode: grid only
    assert "quick mode" in r["note"] and "to the grid step" in r["note"]
    assert "sits on the limit" not in r["note"]
    mu = _row(numbers, "limit cycle: largest |multiplier|")
    assert mu["value"] < 1 and "both multipliers < 1" in mu["note"]
    m1 = _row(numbers, "Floquet multiplier 1")
    assert f"{100 * m1['relative_difference']:+.2f} %" in m1["note"]


# ------------------------------------------------------------------ translation (Figs. 4, 7a)
def test_translation_rows_by_scipy(report):
    """The steady orbit and speed of the paper's swimmer (Mn_1 = 0.1) by scipy DOP853 on the
    public rhs with the field written out, harmonics by least squares."""
    _, numbers = report
    sw = paper_swimmer()
    n = 12
    sol = _ivp(sw, _classic, (0.0, n * T), np.zeros(4), dense_output=True)
    t = (n - 1) * T + np.arange(256) * T / 256
    amp, ph = _lstsq_harmonics(t, sol.sol(t)[2:].T, W)
    # both integrations at <= 1e-10 tolerances, 11 periods of contraction by 0.06 (4e-14):
    # measured agreement 1e-12 rad
    for k in range(2):
        assert _row(numbers, f"theta{k + 1} amplitude [rad]")["value"] == pytest.approx(
            amp[k], abs=1e-10)
        assert _row(numbers, f"theta{k + 1} phase [rad]")["value"] == pytest.approx(
            ph[k], abs=1e-10)
    # the paper's red loop, to the fit's tolerance (agreement by construction: Mn_1 = 0.1 is
    # the rounded fit): 0.01 rad in amplitude, 0.02 rad in phase
    np.testing.assert_allclose(amp, [RED[0], RED[2]], atol=0.01)
    np.testing.assert_allclose(ph, [RED[1], RED[3]], atol=0.02)
    d = sol.sol(n * T)[:2] - sol.sol((n - 1) * T)[:2]
    row = _row(numbers, "displacement per period [mm]")
    assert row["value"] == pytest.approx(d[0] * 1e3, rel=1e-9)  # measured 3e-12
    # +X_w: m_n = 0 and the mirror symmetry y -> -y, t -> t + T/2 leave no y drift
    assert d[0] > 0 and abs(d[1] / d[0]) < 1e-9
    assert abs(_row(numbers, "direction of translation [rad]")["value"]) < 1e-9


# ------------------------------------------------------------------ limit cycles (Fig. 6)
def test_limit_cycle_fraction_recounted_by_other_integrators(report):
    """The report's count (simulate_batch, lockstep Dop853) redone on the whole grid by the
    stroboscopic map's own Dormand-Prince integrator (analysis.stroboscopic_map), against the
    cycle's point found by iterating scipy's map; the grid's corners and an edge start, where
    the flows must turn a link by 2 pi, once more by scipy."""
    from magswim.analysis import stroboscopic_map
    from magswim.fields import classic

    _, numbers = report
    sec = _section(numbers, "Limit cycles")
    row = _row(numbers, "initial orientations reaching the cycle (mod 2 pi) [fraction]")
    n, periods = sec["numbers"]["grid"], sec["numbers"]["periods"]
    g = np.linspace(-np.pi, np.pi, n, endpoint=False) + np.pi / n
    th1, th2 = np.meshgrid(g, g)
    starts = np.column_stack([th1.ravel(), th2.ravel()])
    sw = paper_swimmer()
    f, S = _theta_map(sw, _classic, T, rtol=1e-10)
    star = np.zeros(2)
    for _ in range(14):  # contraction 0.06 per period: 14 periods to 1e-16
        star = S(star)

    def gap(th):
        return np.abs(np.mod(th - star + np.pi, 2 * np.pi) - np.pi).max(axis=-1)

    ends = stroboscopic_map(sw, classic(B0, W), starts, periods=periods, rtol=1e-9,
                            atol=1e-12)
    reached = gap(ends) < 1e-4  # the report's criterion
    assert row["value"] == reached.mean() == 1.0
    assert row["ours"] == f"{reached.sum()}/{reached.size}"
    for th0 in ([g[0], g[0]], [g[-1], g[-1]], [g[0], g[n // 2]]):
        th = solve_ivp(f, (0.0, periods * T), th0, method="DOP853", rtol=1e-9,
                       atol=1e-12).y[:, -1]
        assert gap(th) < 1e-4, th0


# ------------------------------------------------------------------ Floquet (sec. IV-D)
def test_fit_redone_from_the_loop_numbers(report):
    """The red-loop fit redone: the phasor residual sum(|a e^{i phi} - a_p e^{i phi_p}|^2) of
    scipy's steady orbit, against the paper's four numbers, is stationary at the reported Mn_1
    (a parabola through three independent evaluations has its vertex there)."""
    _, numbers = report
    mn = _row(numbers, "fitted Mn_1 (red loop)")["value"]
    zp = np.array([RED[0] * np.exp(1j * RED[1]), RED[2] * np.exp(1j * RED[3])])

    def F(m):
        a, p = _steady_harmonics(m)
        return float(np.sum(np.abs(a * np.exp(1j * p) - zp) ** 2))

    f0 = F(mn)

    def parabola(h):
        """Curvature, values and vertex of the parabola through F at mn (1 -+ h) and mn."""
        fs = np.array([F(mn * (1 - h)), f0, F(mn * (1 + h))])
        c2, c1, _ = np.polyfit(mn * np.array([-h, 0.0, h]), fs, 2)
        return c2, fs, mn - c1 / (2 * c2)

    c2, fs, v1 = parabola(1e-3)
    assert c2 > 0 and fs[1] < fs[0] and fs[1] < fs[2]  # a minimum
    # the vertex of a parabola through +-h is off a smooth minimum by ~0.3 h^2 (the cubic
    # term; measured 3e-5, 2.7e-6, 3e-7 at h = 1e-2, 3e-3, 1e-3: within 10x of the tolerance),
    # so it is Richardson-extrapolated from h = 1e-3 and 2e-3: the extrapolation moves by 3e-12
    # relative from the steps (5e-4, 1e-3) to (1e-3, 2e-3) (the residuals are exact to ~1e-12).
    # least_squares stops within its xtol 1e-8 |log Mn_1| ~ 2e-8 (measured 6.6e-9)
    vertex = (4 * v1 - parabola(2e-3)[2]) / 3
    assert vertex == pytest.approx(mn, rel=2e-6)
    assert math.sqrt(fs[1]) == pytest.approx(float(re.search(
        r"residual ([0-9.]+) rad", _row(numbers, "fitted Mn_1 (red loop)")["note"]).group(1)),
        abs=1e-4)  # the note's residual (printed to 4 decimals)


@pytest.fixture(scope="module")
def fd_multipliers(report):
    """Multipliers at the report's Mn_1 by central differences of the stroboscopic map S
    (scipy, rtol 1e-13) about its fixed point (found by iterating S), and mu_2 from Liouville's
    formula det DS = exp(int tr Df dt) with the trace by central differences of the public rhs
    and Simpson's rule. Both differences are Richardson-extrapolated from the steps h/2 and h
    (truncation O(h^4)) with a step large enough that rounding stays small: DS with h = 3e-3
    (the map's noise ~1e-15 / h), the trace with d = 1e-3 (eps |f| / d)."""
    _, numbers = report
    mn = _row(numbers, "fitted Mn_1 (red loop)")["value"]
    sw = paper_swimmer(magnetoviscous=mn)
    f, S = _theta_map(sw, _classic, T)
    th = solve_ivp(f, (0.0, 12 * T), np.zeros(2), method="DOP853", rtol=1e-11,
                   atol=1e-14).y[:, -1]
    for _ in range(2):
        th = S(th)

    def central(h):
        return np.column_stack([(S(th + h * e) - S(th - h * e)) / (2 * h) for e in np.eye(2)])

    J = (4 * central(1.5e-3) - central(3e-3)) / 3
    mu = np.sort(np.linalg.eigvals(J).real)[::-1]
    ts = np.linspace(0.0, T, 2001)
    x = solve_ivp(f, (0.0, T), th, method="DOP853", rtol=1e-13, atol=1e-15, t_eval=ts).y.T

    def trace(d):
        return np.array([sum((f(t, xi + d * e)[k] - f(t, xi - d * e)[k]) / (2 * d)
                             for k, e in enumerate(np.eye(2)))
                         for t, xi in zip(ts, x, strict=True)])

    log_det = simpson((4 * trace(5e-4) - trace(1e-3)) / 3, x=ts)
    return mu, math.exp(log_det) / mu[0]


def test_multipliers_by_finite_difference_monodromy(report, fd_multipliers):
    _, numbers = report
    mu, mu2_liouville = fd_multipliers
    m1 = _row(numbers, "Floquet multiplier 1")
    m2 = _row(numbers, "Floquet multiplier 2")
    # the reference's error, measured against the variational monodromy at rtol 1e-13 and by
    # redoing the extrapolation with h/2 and 2h: <= 1e-11 relative on mu_1 and 3e-8 on mu_2
    # (7.9e-6; a plain h = 1e-4 difference was off by 5e-10 and 1.6e-7, within 10x of these
    # tolerances); the report's own (rtol 1e-11): 2e-13 and 1.5e-10
    assert m1["value"] == pytest.approx(mu[0], rel=3e-9)
    assert m2["value"] == pytest.approx(mu[1], rel=1e-6)
    # Liouville: log det (-14.6) to <= 5e-12 (d/2 and 2d; Simpson on 1000 intervals moves it
    # by 2e-13; the plain d = 1e-6 difference was off by 1.6e-10), so mu_2 to ~1e-11 relative
    # against the report's 1.5e-10
    assert m2["value"] == pytest.approx(mu2_liouville, rel=3e-9)
    # the relative differences against the paper's {0.0603, 0.000083147}, from these values
    assert m1["relative_difference"] == pytest.approx((mu[0] - 0.0603) / 0.0603, rel=1e-6)
    assert m2["relative_difference"] == pytest.approx((mu[1] - 8.3147e-5) / 8.3147e-5,
                                                      rel=1e-6)
    # stated tolerance against the paper's dominant multiplier 0.0603: 2 %
    assert abs(mu[0] - 0.0603) / 0.0603 < 0.02
    # the small one is ten times smaller than the paper's
    assert 8 < 8.3147e-5 / mu[1] < 13
    row = _row(numbers, "limit cycle: largest |multiplier|")
    assert row["value"] == pytest.approx(mu[0], rel=3e-9) and mu[0] < 1


def _central_jacobian(S, x, h):
    """Central differences of the map ``S`` at ``x`` with step ``h`` (truncation O(h^2))."""
    return np.column_stack([(S(x + h * e) - S(x - h * e)) / (2 * h) for e in np.eye(len(x))])


def _central_trace(f, ts, x, d):
    """``tr Df`` of ``f(t, x)`` along the samples ``(ts, x)`` by central differences, step ``d``."""
    return np.array([sum((f(t, xi + d * e)[k] - f(t, xi - d * e)[k]) / (2 * d)
                         for k, e in enumerate(np.eye(len(xi))))
                     for t, xi in zip(ts, x, strict=True)])


def _richardson(D, h):
    """Richardson's extrapolation of a central difference ``D(h)`` from ``h`` and ``2 h``
    (truncation O(h^4)), and the same extrapolation from ``2 h`` and ``4 h``, whose O(h^4) error
    is 16 times larger: their distance bounds the first one's truncation error."""
    d1, d2, d4 = D(h), D(2 * h), D(4 * h)
    r1, r2 = (4 * d1 - d2) / 3, (4 * d2 - d4) / 3
    return r1, r2


def test_floquet_figure_scan_by_finite_differences(report):
    """Two points of the figure's scan recomputed on the dimensionless swimmer (its multipliers
    are the SI swimmer's at the same Mn_1): mu_1 by Richardson-extrapolated central differences
    of scipy's map, and mu_1 mu_2 against Liouville's det DS = exp(int tr Df dt) integrated
    independently - at Mn_1 ~ 0.05 (both multipliers eigenvalues) and ~ 0.35, where
    mu_2 ~ 5e-21 lies far below what any eigen-solve of the monodromy resolves and the report
    takes it from Liouville. Each tolerance is the reference's own error, estimated here, times 10,
    plus the report's integration bound."""
    _, numbers = report
    scan = _section(numbers, "Limit cycle stability")["numbers"]["scan"]
    v = np.array(scan["magnetoviscous"])
    mus = np.array(scan["abs_mu"])
    ok = np.array(scan["resolved"])
    i_lo = int(np.argmin(np.abs(v - 0.05)))
    i_hi = int(np.argmin(np.abs(v - 0.34)))
    # the report's multipliers and log det are states of floquet_batch's variational solve at its
    # defaults rtol 1e-11, atol 1e-13: each to within 10 (atol + rtol |value|)
    rtol, atol = 1e-11, 1e-13
    for i in (i_lo, i_hi):
        sw = Swimmer.from_groups(magnetoviscous_t=[v[i], 2 * v[i]], drag_ratio=0.5)
        f, S = _theta_map(sw, _unit_field, 2 * math.pi)
        _, S_loose = _theta_map(sw, _unit_field, 2 * math.pi, rtol=1e-12)
        th = solve_ivp(f, (0.0, 40 * math.pi), np.zeros(2), method="DOP853", rtol=1e-11,
                       atol=1e-14).y[:, -1]
        for _ in range(2):
            th = S(th)
        assert ok[i].all()

        # mu_1: h = 1e-2, where the map's rounding and step noise (~1e-15 rad) over h stays
        # ~1e-9 of mu_1 ~ 4e-5 (at h = 1e-4 it is ~1e-7: the reference then depended on the
        # machine). Error = truncation (two extrapolations) + integration (the map at rtol 1e-12
        # against 1e-13); measured 2e-9 relative at both points.
        def mu_of(J):
            return float(np.max(np.abs(np.linalg.eigvals(J))))

        h = 1e-2
        r1, r2 = _richardson(partial(_central_jacobian, S, th), h)
        mu1 = mu_of(r1)
        r_loose = (4 * _central_jacobian(S_loose, th, h)
                   - _central_jacobian(S_loose, th, 2 * h)) / 3
        err_mu1 = abs(mu_of(r2) - mu1) + abs(mu_of(r_loose) - mu1)
        assert abs(mus[i, 0] - mu1) <= 10 * err_mu1 + 10 * (atol + rtol * mu1)

        # log det: tr Df by extrapolated central differences (d = 1e-4: truncation ~1e-16,
        # rounding ~1e-12 per sample), Simpson on 2000 intervals against 1000 (error O(n^-4))
        ts = np.linspace(0.0, 2 * math.pi, 2001)
        x = solve_ivp(f, (0.0, 2 * math.pi), th, method="DOP853", rtol=1e-13, atol=1e-15,
                      t_eval=ts).y.T
        tr1, tr2 = _richardson(partial(_central_trace, f, ts, x), 1e-4)
        log_det = simpson(tr1, x=ts)
        err_log_det = (abs(simpson(tr2, x=ts) - log_det)
                       + abs(simpson(tr1[::2], x=ts[::2]) - log_det))
        ours = math.log(mus[i, 0] * mus[i, 1])
        assert abs(ours - log_det) <= 10 * err_log_det + 10 * (atol + rtol * abs(log_det))


# ------------------------------------------------------------------ design (sec. IV-C)
def test_design_ratio_by_brute_small_sweep(report):
    """The reported grid optimum recomputed by a small brute sweep with scipy: the transient
    |dx| of the last of `periods` periods from q(0) = 0 (the sweep's objective), on the reported
    cell and its feasible neighbours, in units of L1 (Swimmer.from_groups, field (1, sin t))."""
    _, numbers = report
    sec = _section(numbers, "Optimal magnetisation")["numbers"]
    opt, grid, periods = sec["optimum"], np.array(sec["grid"]), sec["periods"]
    i = int(np.argmin(np.abs(grid - opt["c1"])))
    j = int(np.argmin(np.abs(grid - opt["c2"])))

    def dx(c1, c2):
        sw = Swimmer.from_groups(magnetoviscous_t=[c1, c2], drag_ratio=0.5)
        sol = _ivp(sw, _unit_field, (0.0, periods * 2 * math.pi),
                   np.zeros(4), rtol=1e-10, atol=1e-13, dense_output=True)
        a, b = sol.sol([(periods - 1) * 2 * math.pi, periods * 2 * math.pi]).T
        return abs(b[0] - a[0]) / sw.lengths[0]

    best = dx(grid[i], grid[j])
    # the sweep integrates at rtol 1e-6 (lockstep off); measured agreement 1.5e-9 L1
    assert best == pytest.approx(abs(opt["dx"]), abs=2e-8)
    neighbours = [(i - 1, j), (i + 1, j), (i, j - 1), (i + 1, j + 1), (i - 1, j - 1)]
    for a, b in neighbours:
        c1, c2 = grid[a], grid[b]
        if 0.5 <= c2 / c1 <= 2.0:
            assert dx(c1, c2) < best, (c1, c2)
    # the cell above it (ratio > 2) swims further: the limit, not a maximum, stops the optimum
    assert grid[j + 1] / grid[i] > 2.0 and dx(grid[i], grid[j + 1]) > best
    assert _row(numbers, "optimal ratio c2/c1 (within the fabrication limit 2)")["value"] == \
        pytest.approx(grid[j] / grid[i], rel=1e-12)


# ------------------------------------------------------------------ geometry (Figs. 3-5)
def _red(s):
    return np.stack([RED[0] * np.sin(s + RED[1]), RED[2] * np.sin(s + RED[3])], -1)


def _loop_displacement(points):
    """oint J dtheta on a periodic sampling of a loop (trapezoid, spectrally accurate), with
    J = P H^-1 from the dense (N+2) x (N+2) reference solve of the force balance and the
    tangent from the FFT of the samples."""
    m = len(points)
    k = np.fft.fftfreq(m, d=1.0 / m)
    dth = np.fft.ifft(1j * k[:, None] * np.fft.fft(points, axis=0), axis=0).real
    G, _ = mobility_dense(points, paper_swimmer())
    P, H = G[:, :2], G[:, 2:]
    J = np.einsum("mij,mjk->mik", P, np.linalg.inv(H))
    return np.einsum("mij,mj->i", J, dth) * (2 * math.pi / m)


def test_loop_displacements_by_a_dense_line_integral(report):
    _, numbers = report
    L = paper_swimmer().lengths[0]
    m = 4096
    s = (np.arange(m) + 0.3) * 2 * math.pi / m  # off the samples where theta1 = theta2
    red = _loop_displacement(_red(s))
    black = _loop_displacement(black_loop().samples(m))
    for q, d in (("red loop: displacement per cycle, Stokes vs simulated [L1]", red),
                 ("black loop: displacement per cycle, Stokes vs simulated [L1]", black)):
        stokes, simulated = _row(numbers, q)["value"]
        # spectral quadrature of a smooth periodic integrand against the report's area
        # integral of curl J (measured 1e-15) and its simulation (measured 1.3e-10)
        assert stokes == pytest.approx(d[0] / L, rel=1e-11), q
        assert simulated == pytest.approx(d[0] / L, rel=1e-9), q
    # the black loop swims along X_w (the paper): no y component, to round-off
    assert abs(black[1] / black[0]) < 1e-9
    ang = _row(numbers, "black loop: direction of translation [rad]")["value"]
    assert ang == pytest.approx(math.atan2(0.0, black[0]), abs=1e-9)


def test_red_loop_crossings_from_the_paper_formula(report):
    """The red loop meets the singular set of H (moments parallel: theta1 = theta2 mod pi for
    m_n = 0) where sin(theta2 - theta1) changes sign: counted on the paper's formula."""
    _, numbers = report
    s = np.linspace(0.0, 2 * math.pi, 20001)
    d = np.sin(np.diff(_red(s), axis=-1)[:, 0])
    roots = [brentq(lambda x: math.sin(float(np.diff(_red(x))[0])), s[i], s[i + 1])
             for i in np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]]
    assert _row(numbers, "red loop: singular crossings per cycle")["value"] == len(roots) == 2
    times = _section(numbers, "Geometric control")["numbers"]["red"]["crossing_times_s"]
    np.testing.assert_allclose(sorted(times), sorted(np.array(roots) / W), atol=1e-9)


def test_red_loop_classic_fit_by_principal_value_quadrature(report):
    """The first harmonic of u = H^-1 theta_d_dot along the red loop, by adaptive quadrature with
    the poles at the crossings taken as Cauchy principal values (QUADPACK's weight 'cauchy'),
    with H from the dense reference solve; then the distance to the best a (1, sin(wt + phi)) by
    a numerical minimisation over (a, phi)."""
    _, numbers = report
    sw = paper_swimmer()

    def u(s):  # field [T] at phase s = w t of the loop
        th = _red(s)
        thd = W * np.array([RED[0] * math.cos(s + RED[1]), RED[2] * math.cos(s + RED[3])])
        G, _ = mobility_dense(th, sw)
        return np.linalg.solve(G[2:], thd)

    r0, r1 = sorted(brentq(lambda x: math.sin(float(np.diff(_red(x))[0])), a, b)
                    for a, b in ((-0.5, 0.5), (2.6, 3.6)))
    a_ = 0.2  # principal-value windows [r - a_, r + 0.7 a_] (asymmetric: r is not a node)
    # one period starting at the first window (the integrand is periodic)
    edges = [r0 - a_, r0 + 0.7 * a_, r1 - a_, r1 + 0.7 * a_, r0 - a_ + 2 * math.pi]
    poles = [r0, None, r1, None]
    coef = np.zeros((3, 2))  # rows: mean, cos, sin coefficients; columns Bx, By
    for row_k, basis in enumerate((lambda s: 1.0, math.cos, math.sin)):
        for comp in range(2):
            total = 0.0
            for lo, hi, r in zip(edges[:-1], edges[1:], poles, strict=True):
                if r is not None:
                    total += quad(lambda s, r=r, b=basis, c=comp: b(s) * u(s)[c] * (s - r), lo,
                                  hi, weight="cauchy", wvar=r, limit=200, epsabs=1e-14)[0]
                else:
                    total += quad(lambda s, b=basis, c=comp: b(s) * u(s)[c], lo, hi,
                                  limit=200, epsabs=1e-14)[0]
            coef[row_k, comp] = total / (math.pi if row_k else 2 * math.pi)
    s = np.linspace(0.0, 2 * math.pi, 2048, endpoint=False)
    uf = coef[0] + np.cos(s)[:, None] * coef[1] + np.sin(s)[:, None] * coef[2]
    norm = math.sqrt(np.mean(np.sum(uf**2, axis=1)))

    def dist(p, v):
        c = np.column_stack([np.ones_like(s), np.sin(s + p[1])]) * p[0]
        return math.sqrt(np.mean(np.sum((v - c) ** 2, axis=1)))

    best = minimize(lambda p: dist(p, uf), [uf[:, 0].mean(), 0.0], method="Nelder-Mead",
                    options={"xatol": 1e-12, "fatol": 1e-16, "maxiter": 4000})
    row = _row(numbers, "red loop: treated input, relative L2 distance to the best a (1, "
                        "sin(wt + phi)), before normalisation")
    # adaptive quadrature to epsabs 1e-14 against the report's principal-value FFT with 1024
    # samples (spectrally accurate): measured 6e-10 on the distance, 2e-10 rad on phi, 4e-11
    # on the ratio
    assert row["value"] == pytest.approx(best.fun / norm, rel=1e-8)
    cf = _section(numbers, "Geometric control")["numbers"]["red"]["classic_fit"]
    assert math.remainder(cf["phase_rad"] - best.x[1], 2 * math.pi) == pytest.approx(0.0,
                                                                                     abs=1e-8)
    assert cf["ratio"] == pytest.approx(math.hypot(*coef[1:, 1]) / abs(coef[0, 0]), rel=1e-9)
    # after normalising each component by its amplitude (the paper's treatment) the input is
    # (1, sin(wt + phi)): the first harmonic of Bx and the mean of By vanish by symmetry
    un = uf / np.abs(uf).max(axis=0)
    best_n = minimize(lambda p: dist(p, un), [1.0, best.x[1]], method="Nelder-Mead",
                      options={"xatol": 1e-12, "fatol": 1e-16, "maxiter": 4000})
    assert best_n.fun / math.sqrt(np.mean(np.sum(un**2, axis=1))) < 1e-6
    norm_row = _row(numbers, "red loop: treated input after the paper's per-component "
                             "normalisation vs (1, sin(wt + phi)) [relative L2 distance]")
    assert norm_row["value"] < 1e-6 and norm_row["basis"] == "by construction"


# ------------------------------------------------------------------ trajectories (Fig. 8)
def test_rectangle_and_turn_in_place_by_scipy(report):
    """Eq. 14 written out: u = R(k pi/2) B0 (1, sin wt) on [t_k, t_k+1), integrated piecewise
    (restarting at each switch) by scipy; the turn in place under R(w t / 10) B0 (1, sin wt)."""
    _, numbers = report
    sec = _section(numbers, "Rectangle")["numbers"]
    per_side, n_turn = sec["periods_per_side"], sec["turn_periods"]
    sw = paper_swimmer()
    L = sw.lengths

    def rot(a, v):
        c, s = math.cos(a), math.sin(a)
        return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])

    q = np.zeros(4)
    corners = [_centroid(q, L)]
    for k in range(4):
        t0, t1 = k * per_side * T, (k + 1) * per_side * T
        q = _ivp(sw, lambda t, k=k: rot(k * math.pi / 2, _classic(t)), (t0, t1), q,
                 rtol=1e-11, atol=1e-14).y[:, -1]
        corners.append(_centroid(q, L))
    corners = np.array(corners)
    sides = np.linalg.norm(np.diff(corners, axis=0), axis=1) * 1e3
    # the report's Dop853 stops on the switches, where it reads the centroid: measured
    # agreement 2e-12 on the sides, 8e-12 on the closure
    np.testing.assert_allclose(_row(numbers, "rectangle side lengths [mm]")["value"], sides,
                               rtol=1e-10)
    closure = np.linalg.norm(corners[-1] - corners[0]) * 1e3
    assert _row(numbers, "rectangle closure error [mm]")["value"] == pytest.approx(closure,
                                                                                   rel=1e-10)
    w_slow = W * PAPER.omega_slow_factor
    ts = np.linspace(0.0, n_turn * T, 40 * n_turn + 1)
    sol = _ivp(sw, lambda t: rot(w_slow * t, _classic(t)), (0.0, n_turn * T), np.zeros(4),
               rtol=1e-11, atol=1e-14, t_eval=ts)
    heading = np.unwrap(sol.y[2:].mean(axis=0))
    assert _row(numbers, "turn in place: heading change [rad]")["value"] == pytest.approx(
        heading[-1] - heading[0], rel=1e-11)  # measured 2e-14


def test_planned_square_by_scipy(report):
    """The planned square's field re-simulated by scipy (restarting at its discontinuities); the
    worst of the switch-instant and arrival errors against the square's corners."""
    from magswim.planning import plan_rectangle

    _, numbers = report
    plan = plan_rectangle(5e-3)
    sw, fld = plan.trajectory.swimmer, plan.field
    t_end = float(plan.schedule.t_end)
    cuts = sorted({0.0, t_end, *map(float, fld.breakpoints(0.0, t_end)),
                   *map(float, plan.switch_times)})
    q = np.asarray(plan.q0, dtype=float)
    at = {}
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        q = _ivp(sw, fld, (a, b), q, rtol=1e-11, atol=1e-14).y[:, -1]
        at[b] = _centroid(q, sw.lengths)
    corners = np.asarray(plan.reference.corners)
    errs = [np.linalg.norm(at[float(t)] - c) for t, c in zip(plan.switch_times, corners[1:-1],
                                                             strict=False)]
    errs.append(np.linalg.norm(at[cuts[-1]] - corners[-1]))
    row = _row(numbers, "planned 5 mm square: worst corner error [mm]")
    # 5.8e-2 mm from paths of ~20 mm integrated to 1e-10: measured 1.4e-10 relative
    assert row["value"] == pytest.approx(max(errs) * 1e3, rel=1e-8)


# ------------------------------------------------------------------ turning time (Fig. 9)
def test_turning_times_against_the_closed_form(report):
    """A link of length l turning about its centre in RFT: rotational drag xi_n l^3 / 12 against
    the torque V h B sin(psi), so t = xi_n l^3 ln(tan(psi0/2) / tan(psi1/2)) / (12 V h B), written
    out here from the test's conditions (5 mm, r = 0.25 mm, xi_n = 5.07 Pa s, 3 mT, 90 -> 5 deg)."""
    _, numbers = report
    sec = _section(numbers, "Turning time")["numbers"]
    h = np.array(sec["magnetization_A_per_m"])
    l, r, xi_n, B = 5e-3, 0.25e-3, 5.07, 3e-3
    V = math.pi * r**2 * l
    closed = xi_n * l**3 * math.log(math.tan(math.pi / 4) / math.tan(math.radians(2.5))) / (
        12 * V * h * B)
    # the N-link simulation at rtol 1e-11 with a root find on its dense output: measured
    # 7.7e-10 (the same at every h: the time scales exactly as 1/h)
    np.testing.assert_allclose(sec["turning_time_s"], closed, rtol=3e-9)
    row = _row(numbers, "turning time vs magnetisation: exponent of t ~ h^k")
    assert row["value"] == pytest.approx(-1.0, abs=1e-8)


@pytest.mark.slow
def test_one_process_and_two_give_the_same_report(report, tmp_path):
    """The sections are shared among processes (``jobs``); the numbers do not depend on it."""
    from magswim.reproduce import run_reproduction

    _, two = report
    one = run_reproduction(tmp_path, quick=True, jobs=1)
    for title, sec in two["sections"].items():
        assert one["sections"][title]["rows"] == sec["rows"], title
        assert one["sections"][title]["figures"] == sec["figures"], title
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(
        p.name for p in report[0].glob("*.png"))
    with pytest.raises(ValueError, match="jobs"):
        run_reproduction(tmp_path / "x", quick=True, jobs=0)
