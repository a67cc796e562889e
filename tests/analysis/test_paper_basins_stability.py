"""The paper's red loop and multipliers (Grover et al., sec. IV-D/E), basins of attraction,
and multipliers along parameters (loss of stability, step-out)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

from magswim.analysis import (
    basins,
    compare_with_paper,
    field_winding,
    fit_red_loop,
    phase_portrait,
    scan_frequency,
    scan_magnetization_ratio,
    scan_magnetoviscous,
    torus_distance,
)
from magswim.fields import classic, harmonic
from magswim.model.kinematics import rhs
from magswim.presets import PAPER, paper_swimmer

FIELD = classic(PAPER.b0, PAPER.omega)
ROT = harmonic(1.0, cos=(1.0, 0.0), sin=(0.0, 1.0))


@pytest.fixture(scope="module")
def fit():
    return fit_red_loop()


def _scipy_harmonics(mn, periods=12, samples=256):
    """Steady first harmonics of the SI paper swimmer at Mn_1 = mn by scipy DOP853 on the public
    rhs from rest, the field B0 (1, sin wt) written out, a sin(wt + phi) by least squares (an
    independent route: not the library's variational integrator, Newton or DFT fit)."""
    sw = paper_swimmer(magnetoviscous=mn)
    T = 2 * math.pi / PAPER.omega

    def f(t, q):
        return rhs(q[2:], [PAPER.b0, PAPER.b0 * math.sin(PAPER.omega * t)], sw)

    sol = solve_ivp(f, (0.0, periods * T), np.zeros(4), method="DOP853", rtol=1e-11,
                    atol=1e-14, dense_output=True)
    t = (periods - 1) * T + np.arange(samples) * T / samples
    M = np.column_stack([np.ones_like(t), np.cos(PAPER.omega * t), np.sin(PAPER.omega * t)])
    c = np.linalg.lstsq(M, sol.sol(t)[2:].T, rcond=None)[0]
    return np.hypot(c[1], c[2]), np.arctan2(c[1], c[2])


def test_red_loop_fit(fit):
    """The fit's orbit is the steady orbit (scipy, independently), and the fitted Mn_1 is a
    least-squares minimum of the phasor residual against the paper's loop 0.35 sin(wt - 1.817),
    0.53 sin(wt - 0.7186): the residual, recomputed by scipy, grows on either side."""
    amp, ph = _scipy_harmonics(fit.magnetoviscous)
    # both integrations at <= 1e-11 tolerances, 11 periods of contraction by 0.06: measured
    # 1e-12 rad
    np.testing.assert_allclose(fit.amplitude, amp, atol=1e-10)
    np.testing.assert_allclose(fit.phase, ph, atol=1e-10)
    zp = np.array([0.35 * np.exp(-1.817j), 0.53 * np.exp(-0.7186j)])  # the paper's numbers
    z = amp * np.exp(1j * ph) - zp
    np.testing.assert_allclose(fit.residual, np.concatenate([z.real, z.imag]), atol=1e-10)

    def F(mn):
        a, p = _scipy_harmonics(mn)
        return float(np.sum(np.abs(a * np.exp(1j * p) - zp) ** 2))

    f0 = float(np.sum(np.abs(z) ** 2))
    # a 0.1 % step changes F by ~F'' h^2 ~ 1e-9 against F's accuracy ~1e-12
    assert F(fit.magnetoviscous * 0.999) > f0 and F(fit.magnetoviscous * 1.001) > f0
    # the paper's loop to the stated tolerance (0.01 rad in amplitude, 0.02 rad in phase)
    np.testing.assert_allclose(amp, [0.35, 0.53], atol=0.01)
    np.testing.assert_allclose(ph, [-1.817, -0.7186], atol=0.02)


def test_paper_choice_is_computed_not_pasted(fit):
    """design.PAPER_CHOICE = (Mn_1, 2 Mn_1): Mn_1 our red-loop fit (to every digit, so it moves
    with the fit), c2/c1 = 2 the paper's own value (section "Optimal Swimmer")."""
    from magswim import design
    from magswim.design import magnetization

    c1, c2 = design.PAPER_CHOICE
    assert c1 == fit.magnetoviscous  # not a rounded copy (it was 0.0997)
    assert c2 / c1 == 2.0 == design.PAPER_RATIO
    assert magnetization.PAPER_CHOICE == design.paper_choice() == (c1, c2)
    with pytest.raises(AttributeError, match="no attribute 'PAPER_CHOICES'"):
        _ = design.PAPER_CHOICES


def test_multipliers_at_the_fit_against_the_paper(fit):
    """The dominant multiplier agrees with the paper's 0.0603 to 1 %; the small one is ten times
    smaller than the paper's 8.3e-5 and is not resolved by ode45-default numerics (see
    magswim.analysis.paper)."""
    mu = np.abs(fit.multipliers)
    assert mu[0] == pytest.approx(0.0603, rel=0.01)  # the paper's, to its stated 1 %
    # mu_2 against Liouville's formula with the trace of Df integrated independently (scipy
    # orbit, central differences of the public rhs, Simpson): mu_1 mu_2 = exp(int tr Df dt)
    sw = paper_swimmer(magnetoviscous=fit.magnetoviscous)
    T = 2 * math.pi / PAPER.omega
    ts = np.linspace(0.0, T, 2001)

    def f(t, th):
        return rhs(th, [PAPER.b0, PAPER.b0 * math.sin(PAPER.omega * t)], sw)[2:]

    x = solve_ivp(f, (0.0, T), fit.orbit.theta, method="DOP853", rtol=1e-13, atol=1e-15,
                  t_eval=ts).y.T
    d = 1e-6
    tr = [sum((f(t, xi + d * e)[k] - f(t, xi - d * e)[k]) / (2 * d) for k, e in
              enumerate(np.eye(2))) for t, xi in zip(ts, x, strict=True)]
    # log det ~ -14.6 to ~1e-10 by Simpson on 2000 intervals: mu_2 to ~1e-9 (measured 3e-10)
    assert mu[1] == pytest.approx(math.exp(simpson(tr, x=ts)) / mu[0], rel=3e-9)
    cmp = compare_with_paper(fit)
    loose = cmp["finite_difference_ode45_defaults"]
    assert loose[0] == pytest.approx(mu[0], rel=1e-3)  # robust
    assert loose[1] > 10 * mu[1]  # integration-error level


def test_drag_ratio_fit_is_not_better_conditioned():
    f2 = fit_red_loop(fit_drag_ratio=True)
    f1 = fit_red_loop()
    assert np.linalg.norm(f2.residual) <= np.linalg.norm(f1.residual) + 1e-9
    assert 0.05 <= f2.drag_ratio <= 2.0


def test_fit_rejects_bad_targets():
    with pytest.raises(ValueError, match="target must be 4 finite numbers"):
        fit_red_loop((0.35, -1.8))
    with pytest.raises(ValueError, match=r"target amplitudes must be > 0"):
        fit_red_loop((-0.35, -1.8, 0.53, -0.7))
    with pytest.raises(ValueError, match=r"drag_ratio must be in \[0.05, 2\]"):
        fit_red_loop(drag_ratio=5.0)


def test_whole_square_converges_to_one_cycle():
    """The paper: "all these flows converge to the same limit cycle" from initial orientations
    off by up to pi."""
    b = basins(paper_swimmer(), FIELD, n=9, periods=30)
    assert len(b.orbits) == 1
    assert b.fraction(0) == 1.0
    o = b.orbits[0]
    assert o.stable and o.winding.tolist() == [0, 0]
    # starting on the orbit's own neighbourhood picks up no turns; the corners must turn
    centre = (4, 4)
    assert b.lift[centre].tolist() == [0, 0]
    assert np.any(b.lift != 0)
    # end points are on the orbit modulo the lifts
    end = b.final.reshape(-1, 2) - 2 * np.pi * b.lift.reshape(-1, 2)
    assert np.max(torus_distance(end, o.theta)) < 1e-6
    assert set(b.to_dict()["fractions"]) == {0}


def test_basins_identify_a_rotating_orbit():
    """In a rotating field both links wind once per period; lifts are counted beyond that."""
    from magswim.model import Swimmer

    sw = Swimmer.from_groups(magnetoviscous_t=[0.5, 0.5])
    b = basins(sw, ROT, n=5, periods=25)
    assert len(b.orbits) == 1 and b.orbits[0].winding.tolist() == [1, 1]
    assert b.fraction(-1) == 0.0


def test_phase_portrait():
    p = phase_portrait(paper_swimmer(), FIELD, periods=4, points_per_period=20)
    assert p.theta.shape == (12, 81, 2)
    # the trajectories end on the cycle
    assert np.max(torus_distance(p.theta[:, -1], p.orbit.theta)) < 1e-3
    np.testing.assert_allclose(p.orbit_theta[0], p.orbit_theta[-1], atol=1e-8)


def test_basins_bad_input():
    with pytest.raises(ValueError, match=r"periods must be >= 2"):
        basins(paper_swimmer(), FIELD, periods=1)
    with pytest.raises(ValueError, match=r"limits must be"):
        basins(paper_swimmer(), FIELD, limits=((1, -1), (0, 1)))
    with pytest.raises(ValueError, match=r"has no period"):
        basins(paper_swimmer(), FIELD.windowed(0.0, 5.0))


def test_step_in_of_rotating_field_at_mn_one_third():
    """Equal links turn as a rod about the joint; sin(lag) = 1 / (3 Mn) has a solution only for
    Mn >= 1/3: below it the swimmer cannot follow the rotating field. Closed form below it: the
    lag psi obeys psi' = 1 - 3 Mn sin(psi) (unit field rate), it slips at the mean rate
    sqrt(1 - 9 Mn^2), so the rod turns 1 - sqrt(1 - 9 Mn^2) times per field period."""
    s = scan_magnetoviscous([0.28, 0.31, 0.345, 0.38], magnetization_ratio=1.0, field=ROT)
    t = s.first("step-in", "step-out")
    assert t is not None and t.kind == "step-in"
    assert t.between[0] < 1 / 3 < t.between[1]
    assert s.transitions == [t]
    # below 1/3 the rod (theta1 = theta2) has no 1:1 periodic orbit and none is stable: the
    # response is quasi-periodic and the swimmer turns less than once per period (the closed
    # form above). Off the rod a bent 1:1 orbit can exist (at Mn = 0.31, scipy on the model's
    # rhs confirms one with theta1 - theta2 = -0.56 rad and both |mu| = 1), and whether Newton
    # reaches it depends on its path, so on the machine's rounding: a converged cell must be
    # that bent orbit, never the rod's
    for k in (0, 1):
        assert not s.stable[k]
        if s.result.converged[k]:
            bend = s.result.theta[k, 0] - s.result.theta[k, 1]
            assert abs(math.remainder(bend, 2 * math.pi)) > 0.1
    for k, mn in enumerate((0.28, 0.31)):
        turns = 1.0 - math.sqrt(1.0 - 9.0 * mn**2)  # 0.457 and 0.632
        # the transient's mean over its last block of 5 periods, which holds 2.7 and 3.2 slip
        # cycles: a partial cycle leaves up to ~1/(2 * 5) of a turn (measured 0.02)
        np.testing.assert_allclose(s.result.rotation[k], turns, atol=0.05)
    # above it: the stable 1:1 orbit, turning once per period, lagging by asin(1 / (3 Mn))
    assert s.stable[2] and s.stable[3]
    assert s.result.winding[2:].tolist() == [[1, 1], [1, 1]]


def test_multipliers_along_mn_classic_field():
    """Under B0 (1, sin wt) the cycle stays stable; it contracts faster as Mn grows."""
    v = np.geomspace(0.02, 2.0, 9)
    s = scan_magnetoviscous(v)
    assert np.all(s.stable)
    assert s.transitions == []
    assert np.all(np.diff(s.spectral_radius) < 0)
    assert s.to_dict()["parameter"] == "magnetoviscous"


def test_unmagnetised_second_link_is_neutral():
    """c2 = 0: nothing holds link 2's angle (passive joint, no spring): a multiplier 1."""
    s = scan_magnetization_ratio([-1.0, 0.0, 1.0, 2.0])
    assert s.spectral_radius[1] == pytest.approx(1.0, abs=1e-6)
    kinds = [t.kind for t in s.transitions]
    assert kinds == ["step-out", "step-in"]


def test_frequency_scan_of_the_paper_swimmer_rotating_field():
    sw = paper_swimmer()

    def rotating(b0, w):
        return harmonic(w, cos=(b0, 0.0), sin=(0.0, b0))

    s = scan_frequency(sw, 2 * np.pi * np.array([0.3, 0.45, 0.7, 1.0]), b0=PAPER.b0,
                       field_factory=rotating)
    t = s.first("step-out")
    assert t is not None and 0.45 * 2 * np.pi <= t.estimate <= 0.7 * 2 * np.pi
    assert field_winding(rotating(1.0, 1.0)) == 1 and field_winding(FIELD) == 0


def test_scan_bad_input():
    with pytest.raises(ValueError, match=r"values must be > 0"):
        scan_magnetoviscous([-0.1, 0.2])
    with pytest.raises(ValueError, match=r"strictly increasing"):
        scan_magnetoviscous([0.2, 0.1])
    with pytest.raises(ValueError, match=r"omegas must be > 0"):
        scan_frequency(paper_swimmer(), [0.0, 1.0], b0=1e-3)


def test_fit_is_reported_in_paper_units(fit):
    """The fitted number is the paper's group Mn_1 = V h m_t,1 B0 / (xi_n L^3 w) of the SI
    swimmer it fitted (computed here from that swimmer's SI parameters), and the dimensionless
    swimmer with those groups under (1, sin t) has the SI swimmer's multipliers (time scaled by
    1/w: the stroboscopic maps are the same)."""
    from magswim.analysis import floquet
    from magswim.model import Swimmer

    sw = paper_swimmer(magnetoviscous=fit.magnetoviscous)
    L, V, xi_n = sw.lengths[0], sw.volumes[0], sw.xi_n[0]
    mn = V * sw.magnetization * sw.m_t[0] * PAPER.b0 / (xi_n * L**3 * PAPER.omega)
    assert mn == pytest.approx(fit.magnetoviscous, rel=1e-13)
    assert sw.m_t[1] / sw.m_t[0] == 2.0 and sw.xi_t[0] / sw.xi_n[0] == pytest.approx(0.5)
    dimless = Swimmer.from_groups(magnetoviscous_t=[mn, 2 * mn], drag_ratio=0.5)
    r = floquet(dimless, classic(1.0, 1.0))
    # both at rtol 1e-11 on the same scaled problem (measured agreement 2e-12), but each only
    # as accurate as that rtol: mu_2 (7.6e-6) moves by 1.5e-10 relative, as much as the old
    # rtol 1e-10, from rtol 1e-11 to 1e-13. That integration error, estimated here on the
    # dimensionless swimmer, times 10 is added to each multiplier's tolerance (mu_1: ~2e-12)
    tight = floquet(dimless, classic(1.0, 1.0), rtol=1e-13, atol=1e-16, harmonics=False)
    err = np.abs(np.abs(r.multipliers) - np.abs(tight.multipliers))
    np.testing.assert_array_less(np.abs(np.abs(r.multipliers) - np.abs(fit.multipliers)),
                                 1e-10 * np.abs(fit.multipliers) + 10 * err)
