"""The measured characterisation: steady speed, Floquet contraction, transients, rotating fields.

Sources: Grover et al., "Trajectory Generation for Millimeter Scale Ferromagnetic Swimmers"
(section IV-C: the limit cycle is independent of the initial orientation; Floquet multipliers
{0.0603, 0.000083}); the project brief (0.566 mm per period under classic(3 mT, 2 pi)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim.fields import classic
from magswim.planning import Characterization
from magswim.presets import PAPER, paper_swimmer
from magswim.simulate import Scipy, simulate


def test_steady_speed_matches_an_independent_simulation(character):
    """On the limit cycle every body point moves by the same displacement per period; start far
    from the cycle (theta = (1, -0.5), paper IV-C: the cycle does not depend on it) and use the
    scipy integrator on the free end of link 1. Brief: about 0.566 mm per period."""
    sw = paper_swimmer()
    T = 2 * math.pi / PAPER.omega
    tr = simulate(sw, classic(PAPER.b0, PAPER.omega), (0, 30 * T), np.array([0, 0, 1.0, -0.5]),
                  method=Scipy(rtol=1e-11, atol=1e-13))
    d = tr.per_period_displacement()[-1]
    assert np.hypot(*d) == pytest.approx(character.speed * T, rel=1e-7)
    assert character.speed * T == pytest.approx(0.566e-3, rel=2e-3)
    assert abs(character.heading_offset) < 1e-9  # m_n = 0: mirror symmetry, no y drift


def test_contraction_is_the_papers_floquet_multiplier(character):
    """The stroboscopic map contracts by the dominant Floquet multiplier, 0.0603 in the paper
    (our Mn_1 = 0.1 is the red-loop fit, 0.09966 (magswim.design.paper_fit), rounded; at 0.1 the
    multiplier is 0.0598: allow the 2 % the reproduction report states for it)."""
    assert character.multiplier == pytest.approx(PAPER.floquet_multipliers[0], rel=0.02)
    assert character.startup_periods <= 8
    assert character.transient_residual < 1e-9  # offsets read after settle_periods


def test_zero_turn_has_zero_transient(character):
    """Turning the field by 0 changes nothing: the offset is 0 at every phase (to rounding)."""
    for p in (0.0, 0.3, 0.77):
        assert np.abs(character.transient(0.0, p, exact=True)).max() < 1e-12


def test_transient_mirror_symmetry(character):
    """Mirror y -> -y maps u = (1, sin wt) to (1, -sin wt) = u(t + T/2) and the m_n = 0
    swimmer to itself, so a turn by -a at phase p + 1/2 is the mirror image of a turn by +a at
    phase p: delta(-a, p + 1/2) = (along, -cross)(a, p). Exact, so to integration accuracy."""
    for a, p in ((math.pi / 2, 0.1), (0.6, 0.35), (2.5, 0.8)):
        d1 = character.transient(a, p, exact=True)
        d2 = character.transient(-a, p + 0.5, exact=True)
        np.testing.assert_allclose(d2, [d1[0], -d1[1]], atol=1e-9)


def test_transient_table_interpolates_the_exact_measurement(character):
    """Bilinear interpolation of the measured table agrees with a direct measurement at
    off-grid (angle, phase) to 10 um (a 90 deg turn moves the swimmer ~0.4 mm sideways)."""
    worst = 0.0
    for a in (math.pi / 2 + 0.07, -math.pi / 2 - 0.03, 1.1):
        for p in (0.013, 0.41, 0.66, 0.97):
            worst = max(worst, np.abs(character.transient(a, p) -
                                      character.transient(a, p, exact=True)).max())
    assert worst < 10e-6
    assert np.abs(character.transient(math.pi / 2, 0.0)).max() > 0.2e-3  # it matters


def test_slow_rotation_radius_tends_to_speed_over_rate(character):
    """As Omega -> 0 the circle's radius -> v / Omega (closed form of a swimmer that keeps its
    straight speed); the smallest measured rate (~0.1 rad/s) is within 2 %."""
    r = character.rotation
    i = int(np.argmin(np.abs(r.rates)))
    assert r.radius[i] == pytest.approx(character.speed / abs(r.rates[i]), rel=0.02)
    # the response is mirror symmetric (m_n = 0): same radius, opposite lag for -Omega. The
    # mirror shifts the sampling by half a period, so the discrete phase averages (n_sub = 32
    # samples a period) differ at +-Omega by their error, first order in 1/n_sub (it halves
    # when n_sub doubles). Richardson extrapolation of the measurements at 32 and 64 samples
    # removes it; bound: twice (both sides) the largest change of that extrapolation from the
    # one of 16 and 32 samples (at second order 3x its remaining error). Measured: raw 4e-5
    # of the radius and 1.1e-4 rad of lag; extrapolated 9e-11 m (bound 4.6e-10 m) and
    # 1.3e-7 rad (bound 6.1e-6 rad)
    coarse, fine = (character._measure_rotation(n_sub=n) for n in (16, 64))
    assert np.array_equal(coarse.rates, r.rates) and np.array_equal(fine.rates, r.rates)
    for name, sign in (("radius", 1.0), ("lag", -1.0)):
        v16, v32, v64 = (getattr(x, name) for x in (coarse, r, fine))
        rich = 2 * v64 - v32
        bound = 2 * np.abs(rich - (2 * v32 - v16)).max()
        assert np.abs(rich - sign * rich[::-1]).max() <= bound, name


def test_step_out_rate_and_minimum_radius(character):
    """The body follows a field rotating just below the measured step-out rate and does not
    follow one 10 % above it; the minimum radius (rates <= follow_rate) is above the
    kinematic estimate v / Omega_max."""
    wmax = character.max_rate
    ok = character._follows(np.array([0.97 * wmax, 1.1 * wmax, -0.97 * wmax, -1.1 * wmax]))
    assert ok.tolist() == [True, False, True, False]
    assert 1.0 < wmax < 10.0  # ~3.16 rad/s for the paper's swimmer
    assert character.follow_rate == pytest.approx(character.follow_safety * wmax)
    assert character.min_radius > character.kinematic_min_radius
    assert 0.3e-3 < character.min_radius < 1.0e-3


def test_rate_for_curvature_inverts_the_table_and_rejects_tight_turns(character):
    for rad in (0.8e-3, 3e-3):
        w = character.rate_for_curvature(1 / rad)
        assert character.radius_for_rate(w) == pytest.approx(rad, rel=1e-4)
    assert character.rate_for_curvature(0.0) == 0.0
    with pytest.raises(ValueError, match=r"radius .* below .*allowed range is radius >="):
        character.rate_for_curvature(1 / (0.5 * character.min_radius))


def test_bad_characterisation_inputs():
    sw = paper_swimmer()
    with pytest.raises(ValueError, match="b0"):
        Characterization(sw, -1.0, 1.0)
    with pytest.raises(ValueError, match="follow_safety"):
        Characterization(sw, 3e-3, 2 * math.pi, follow_safety=1.5)
    # equal links (c2/c1 = 1) do not translate (exchange symmetry): nothing to plan
    with pytest.raises(ValueError, match="does not translate"):
        Characterization(paper_swimmer(magnetization_ratio=1.0), 3e-3, 2 * math.pi)


def test_to_dict_is_json(character):
    import json

    d = json.loads(json.dumps(character.to_dict()))
    assert d["speed_m_s"] == pytest.approx(character.speed)
    assert d["min_radius_m"] == pytest.approx(character.min_radius)


def test_guide_point_moves_on_a_straight_line(character):
    """Definition check: on the limit cycle (field turned by a), the centroid minus the measured
    wiggle R_a w(phase) moves exactly as g0 + v t e_a; sampled at off-grid times the only
    error is the wiggle table's linear interpolation (256 samples per period: < 0.2 um)."""
    a = 0.9
    q0 = character.cycle_state((1e-3, 2e-3), a)
    np.testing.assert_allclose(character.centroid(q0), [1e-3, 2e-3], atol=1e-15)
    T = character.period
    ts = np.linspace(0, 3 * T, 37) + 0.0123
    ts[0] = 0.0
    tr = simulate(character.swimmer, character.field(a), (0, ts[-1]), q0,
                  method=character.method, save_at=ts)
    g = tr.centroid() - character.wiggle(tr.t, a)
    e = np.array([math.cos(a), math.sin(a)])
    expect = g[0] + np.outer(tr.t, character.speed * e)
    assert np.abs(g - expect).max() < 0.2e-6
    assert character.wiggle_amplitude == pytest.approx(0.057e-3, rel=0.05)
