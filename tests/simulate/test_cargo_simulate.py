"""Swimmers that tow a cargo (``Swimmer(cargo=Cargo(...))``), simulated the model's way.

References, independent of the code under test: scipy's ``solve_ivp`` (DOP853) of
:func:`magswim.hydro.chain_velocity` with the cargo, evaluated directly (no table), with the
magnetic couples written out here; the statement that a moment fixed in a link's frame acts as
the link's own; the kinematic (shape-rate) route :func:`magswim.hydro.kinematic_velocity` for
the connection ``J``; the minimum dissipation theorem (a cargo only adds resistance).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from magswim import hydro
from magswim.analysis import efficiency
from magswim.fields.program import classic
from magswim.geometry import J
from magswim.model import Swimmer
from magswim.presets import PAPER, paper_swimmer
from magswim.simulate import load_trajectory, simulate, simulate_batch

T = 2 * math.pi / PAPER.omega
FIELD = classic(PAPER.b0, PAPER.omega)
MU = PAPER.viscosity
SB = hydro.SlenderBody(MU, PAPER.link_radius)


def _couples(th, t, sw, extra_t=0.0):
    bx, by = PAPER.b0, PAPER.b0 * math.sin(PAPER.omega * t)
    c, s = np.cos(th), np.sin(th)
    mt = sw.moments_t + extra_t
    return mt * (c * by - s * bx) - sw.moments_n * (c * bx + s * by)


def _direct(sw, model, cargo, t_end, q0, rtol=1e-11, extra_t=0.0):
    def f(t, y):
        return hydro.chain_velocity(y[2:], sw.lengths, _couples(y[2:], t, sw, extra_t), model,
                                    cargo)

    sol = solve_ivp(f, (0.0, t_end), q0, method="DOP853", rtol=rtol, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


def _rft(sw):
    return hydro.RFT(tuple(sw.xi_t.tolist()), tuple(sw.xi_n.tolist()))


@pytest.mark.parametrize("end", ["tail", "head"])
def test_rft_swimmer_with_cargo_against_direct_integration(end):
    plain = paper_swimmer()
    cargo = hydro.Cargo(3e-4, MU, end)
    sw = plain.replace(cargo=cargo)
    assert not sw.is_local and plain.is_local
    tr = simulate(sw, FIELD, (0.0, 3 * T), np.zeros(4))
    assert tr.info["hydro_path"] == "two-link table, compiled"
    assert "cargo=Cargo(radius=0.0003" in tr.info["hydrodynamics"]
    ref = _direct(plain, _rft(plain), cargo, 3 * T, np.zeros(4))
    travelled = np.hypot(*ref[:2])
    assert travelled > 0.05 * PAPER.link_length
    assert np.abs(tr.q[-1, :2] - ref[:2]).max() <= 1e-7 * travelled
    assert np.abs(tr.q[-1, 2:] - ref[2:]).max() <= 1e-7 * np.abs(ref[2:]).max()
    # the test can fail: the free swimmer goes elsewhere
    free = simulate(plain, FIELD, (0.0, 3 * T), np.zeros(4))
    assert np.abs(free.q[-1, :2] - ref[:2]).max() > 0.1 * travelled


@pytest.mark.slow
def test_nonlocal_swimmer_with_an_interacting_cargo_against_direct_integration():
    cargo = hydro.Cargo(3e-4, MU, points=48)
    plain = paper_swimmer()
    sw = plain.replace(hydrodynamics=SB, cargo=cargo)
    tr = simulate(sw, FIELD, (0.0, 0.5 * T), np.zeros(4))
    assert tr.info["hydro_table"]["max_error"] <= 1e-10
    ref = _direct(plain, SB, cargo, 0.5 * T, np.zeros(4), rtol=1e-10)
    scale = np.hypot(*ref[:2])
    assert np.abs(tr.q[-1, :2] - ref[:2]).max() <= 1e-6 * scale
    assert np.abs(tr.q[-1, 2:] - ref[2:]).max() <= 1e-6 * np.abs(ref[2:]).max()


def test_a_magnetised_cargo_acts_as_its_links_own_moment():
    plain = paper_swimmer()
    extra = 0.4 * float(plain.moments_t[-1])
    sw = plain.replace(cargo=hydro.Cargo(3e-4, MU, moment=(extra, 0.0)))
    tr = simulate(sw, FIELD, (0.0, 2 * T), np.zeros(4))
    # the same cargo without moment on a swimmer whose last link carries the extra moment
    m_t = plain.m_t.copy()
    m_t[-1] += extra / float(plain.volumes[-1] * plain.magnetization)
    twin = plain.replace(m_t=m_t, cargo=hydro.Cargo(3e-4, MU))
    tw = simulate(twin, FIELD, (0.0, 2 * T), np.zeros(4))
    np.testing.assert_allclose(tr.q, tw.q, rtol=0, atol=1e-12 * PAPER.link_length)
    ref = _direct(plain, _rft(plain), hydro.Cargo(3e-4, MU), 2 * T, np.zeros(4),
                  extra_t=np.array([0.0, extra]))
    assert np.abs(tr.q[-1, :2] - ref[:2]).max() <= 1e-7 * np.hypot(*ref[:2])


def test_three_links_with_cargo_through_scipy():
    p = paper_swimmer()
    L = PAPER.link_length
    plain = Swimmer(lengths=[L] * 3, volumes=float(p.volumes[0]), magnetization=p.magnetization,
                    m_t=[1.0, 2.0, 0.5], m_n=0.0, xi_t=float(p.xi_t[0]), xi_n=float(p.xi_n[0]))
    cargo = hydro.Cargo(2e-4, MU, "head")
    sw = plain.replace(cargo=cargo)
    q0 = np.array([0.0, 0.0, 0.1, -0.1, 0.2])
    t_end = 0.3 * T
    tr = simulate(sw, FIELD, (0.0, t_end), q0, method="scipy:DOP853", save_at=[0.0, t_end])
    assert tr.info["hydro_path"] == "direct resistance per evaluation, scipy"
    ref = _direct(plain, _rft(plain), cargo, t_end, q0)
    moved = np.abs(ref[:2] - q0[:2]).max()
    assert moved > 0.005 * L
    assert np.abs(tr.q[-1, :2] - ref[:2]).max() <= 1e-6 * moved
    assert np.abs(tr.q[-1, 2:] - ref[2:]).max() <= 1e-6 * np.abs(ref[2:] - q0[2:]).max()


def test_the_connection_of_a_cargo_swimmer_agrees_with_the_shape_rate_route():
    sw = paper_swimmer().replace(cargo=hydro.Cargo(4e-4, MU))
    model = _rft(sw)
    rng = np.random.default_rng(5)
    th = np.stack([rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)], -1)
    Jm = J(th, sw)
    for i in range(6):
        # theta_dot = (1, 1) + e_2 alpha_dot: the body turning as a whole and the joint bending
        qd = hydro.kinematic_velocity(th[i], [1.0], sw.lengths, model, sw.cargo)
        np.testing.assert_allclose(Jm[i] @ qd[2:], qd[:2], rtol=1e-10,
                                   atol=1e-12 * float(sw.lengths[0]))


def test_efficiency_counts_the_cargo():
    plain = paper_swimmer()
    sw = plain.replace(cargo=hydro.Cargo(5e-4, MU))
    tr = simulate(sw, FIELD, (0.0, 8 * T), np.zeros(4))
    eff = efficiency(tr)
    # towing the chain alone at the same mean velocity costs less (minimum dissipation)
    th = tr.at(eff.t0 + eff.period * np.arange(64) / 64)[:, 2:]
    chain_only = plain.replace().resistance(th)[:, :2, :2].mean(0)
    U = eff.mean_velocity
    assert eff.tow_power > 1.05 * float(U @ chain_only @ U)
    assert 0 < eff.lighthill_efficiency < 0.05


def test_cargo_swimmers_are_single_and_checked():
    plain = paper_swimmer()
    sw = plain.replace(cargo=hydro.Cargo(3e-4, MU))
    with pytest.raises(ValueError, match="'radau5' is not available"):
        simulate_batch(sw, FIELD, (0.0, T), np.zeros((2, 4)), method="radau5")
    with pytest.raises(ValueError, match="packed"):
        sw.packed()
    with pytest.raises(ValueError, match="cannot be batched"):
        Swimmer.stack([sw, sw])
    with pytest.raises(ValueError, match="cargo must be a single parameter set"):
        Swimmer.stack([plain, plain]).replace(cargo=hydro.Cargo(3e-4, MU))
    with pytest.raises(ValueError, match="cargo.viscosity = 2.0 Pa s differs"):
        plain.replace(hydrodynamics=SB, cargo=hydro.Cargo(3e-4, 2.0))
    with pytest.raises(ValueError, match="cargo must be a Cargo or None"):
        plain.replace(cargo=0.3)


def test_cargo_survives_dicts_and_saved_trajectories(tmp_path):
    cargo = hydro.Cargo(3e-4, MU, "head", standoff=1e-4, moment=(1e-6, -2e-7), points=64)
    sw = paper_swimmer().replace(hydrodynamics=SB, cargo=cargo)
    back = Swimmer.from_dict(sw.to_dict())
    assert back.cargo == cargo and back.hydrodynamics == SB
    tr = simulate(paper_swimmer().replace(cargo=cargo), FIELD, (0.0, 0.1 * T), np.zeros(4))
    loaded = load_trajectory(tr.save(tmp_path / "t.npz"))
    assert loaded.swimmer.cargo == cargo
    np.testing.assert_array_equal(loaded.q, tr.q)
    np.testing.assert_allclose(loaded.q_dot, tr.q_dot, rtol=0, atol=0)
