"""The RFT / slender-body / wall comparison for the paper's swimmer
(:mod:`magswim.analysis.hydro_compare`)."""

from __future__ import annotations

import numpy as np
import pytest

from magswim.analysis import floquet
from magswim.analysis.hydro_compare import compare_hydrodynamics
from magswim.fields import classic
from magswim.presets import PAPER, paper_swimmer


@pytest.fixture(scope="module")
def cmp():
    a, L = PAPER.link_radius, PAPER.link_length
    return compare_hydrodynamics([2 * a, 6 * a, 4 * L], transient=16, side_periods=3)


def test_the_rft_row_is_the_model_itself_and_its_multipliers_the_variational_ones(cmp):
    """The comparison's RFT entry against magswim's RFT swimmer through another route: the
    multipliers from the variational equations (Floquet), ours from central differences of
    simulated periods."""
    r = cmp.free["rft-paper"]
    f = floquet(paper_swimmer(), classic(PAPER.b0, PAPER.omega))
    assert r.multipliers[0] == pytest.approx(abs(f.multipliers[0]), rel=1e-4)
    assert r.displacement == pytest.approx(abs(f.displacement[0]), rel=1e-6)


def test_far_from_the_wall_the_wall_model_is_the_free_one_and_near_it_slows(cmp):
    free = cmp.free["sbt"].displacement
    far = cmp.wall[-1]
    assert far.gap == pytest.approx(4 * PAPER.link_length)
    assert far.displacement == pytest.approx(free, rel=0.02)
    assert cmp.wall[0].displacement < 0.9 * free  # two radii from the bottom: > 10 % slower
    # the 10 % gap lies between the computed gaps whose changes bracket 10 %
    ch = [abs(w.displacement / free - 1) for w in cmp.wall]
    assert cmp.gap_10_percent is not None
    k = max(i for i, c in enumerate(ch) if c >= 0.1)
    assert cmp.wall[k].gap <= cmp.gap_10_percent <= cmp.wall[k + 1].gap


def test_models_differ_as_the_drag_ratio_says(cmp):
    """RFT with the paper's ratio 1/2 swims about twice as far as with the links' own
    slender-body coefficients (ratio ~0.6-0.7 at L/a = 20); the nonlocal model is within 20 %
    of the latter (the links' interaction is a correction, not a new regime)."""
    rp, rs, sb = (cmp.free[k].displacement for k in ("rft-paper", "rft-sbt", "sbt"))
    assert 1.8 < rp / rs < 2.8
    assert abs(sb / rs - 1) < 0.2
    d = cmp.to_dict()
    assert set(d["free"]) == {"rft-paper", "rft-sbt", "sbt"} and len(d["wall"]) == 3


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="gaps"):
        compare_hydrodynamics([1e-4])
    with pytest.raises(ValueError, match="radius"):
        compare_hydrodynamics(radius=2e-3)
    with pytest.raises(ValueError, match="transient"):
        compare_hydrodynamics(transient=2)


def test_towing_speed_starts_at_the_free_swimmer_and_falls_with_the_cargo():
    """The towing speed (simulate: the compiled two-link table of the chain with its cargo)
    against scipy's DOP853 of the generalised velocity R^-1 Q written out here (another
    integrator and no table); small cargo slows the swimmer."""
    from scipy.integrate import solve_ivp

    from magswim.analysis.hydro_compare import towing_speeds
    from magswim.hydro import RFT, Cargo, chain_velocity

    c = towing_speeds([0.1e-3, 0.3e-3], periods=8)
    T = 2 * np.pi / PAPER.omega
    sw = paper_swimmer()
    model = RFT(tuple(sw.xi_t), tuple(sw.xi_n))

    def f(t, q, cargo):
        th = q[2:]
        bx, by = PAPER.b0, PAPER.b0 * np.sin(PAPER.omega * t)
        tq = sw.moments_t * (np.cos(th) * by - np.sin(th) * bx)
        return chain_velocity(th, sw.lengths, tq, model, cargo)

    for cargo, want in ((None, c.free_speed), (Cargo(0.1e-3, PAPER.viscosity), c.speed[0])):
        sol = solve_ivp(f, (0, 8 * T), np.zeros(4), method="DOP853", rtol=1e-11, atol=1e-13,
                        t_eval=[7 * T, 8 * T], args=(cargo,))
        assert want == pytest.approx(np.hypot(*(sol.y[:2, 1] - sol.y[:2, 0])) / T, rel=1e-6)
    assert c.free_speed > c.speed[0] > c.speed[1] > 0
    with pytest.raises(ValueError, match="radii"):
        towing_speeds([-1.0])
    with pytest.raises(ValueError, match="model"):
        towing_speeds([1e-4], model="stokesian")
