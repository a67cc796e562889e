"""``simulate`` with the swimmer's hydrodynamics (:mod:`magswim.simulate.nonlocal_path`).

References, all independent of the code under test:

* a plain swimmer with the same RFT coefficients (an ``RFT`` model must give bit-identical
  trajectories through every compiled path);
* scipy's ``solve_ivp`` (DOP853, ``rtol = 1e-11``) of :func:`magswim.hydro.chain_velocity`
  evaluated directly (no table), with the magnetic couples and springs written out here;
* :meth:`magswim.hydro.TwoLinkTable.velocity` (the compiled right-hand side re-implements its
  evaluation);
* physics: a wall far away changes nothing (the in-plane image flow decays like ``gap**-3``),
  and two identical, identically magnetised links cannot swim (scallop theorem / exchange
  symmetry) whatever the hydrodynamics.

The paper's swimmer (:func:`magswim.presets.paper_swimmer`: links 5 mm long) gets the radius
0.25 mm and the viscosity 1.41 Pa s (glycerin) of :data:`magswim.presets.PAPER`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from magswim import hydro
from magswim.fields.program import classic, constant
from magswim.model import Swimmer
from magswim.presets import PAPER, get_preset, paper_swimmer
from magswim.simulate import (
    RK4,
    Dop853,
    Dopri5,
    IntegrationError,
    Radau5,
    Scipy,
    dynamics,
    load_trajectory,
    nonlocal_path,
    simulate,
    simulate_batch,
)

SB = hydro.SlenderBody(PAPER.viscosity, PAPER.link_radius)
T = 2 * math.pi / PAPER.omega
FIELD = classic(PAPER.b0, PAPER.omega)


def _sb(sw=None, model=SB):
    return (sw or paper_swimmer()).replace(hydrodynamics=model)


def _torques(th, t, sw, k=0.0, rest=0.0):
    """Couples of the field B0 (1, sin wt) on links with moments mu_t, mu_n, plus springs."""
    bx, by = PAPER.b0, PAPER.b0 * math.sin(PAPER.omega * t)
    c, s = np.cos(th), np.sin(th)
    tq = sw.moments_t * (c * by - s * bx) - sw.moments_n * (c * bx + s * by)
    return tq + hydro.joint_spring_torques(th, k, rest)


def _direct(sw, model, t_end, q0, k=0.0, rest=0.0):
    def f(t, y):
        return hydro.chain_velocity(y[2:], sw.lengths, _torques(y[2:], t, sw, k, rest), model)

    sol = solve_ivp(f, (0.0, t_end), q0, method="DOP853", rtol=1e-11, atol=1e-13)
    assert sol.success
    return sol.y[:, -1]


# ------------------------------------------------------------------ (a) RFT models
def test_rft_model_gives_bit_identical_trajectories():
    plain = paper_swimmer()
    sw = plain.replace(hydrodynamics=hydro.RFT(tuple(plain.xi_t), tuple(plain.xi_n)))
    for method in (None, Dopri5(), RK4(dt=T / 100), Scipy("DOP853", rtol=1e-8)):
        a = simulate(plain, FIELD, (0.0, 2 * T), np.zeros(4), method=method)
        b = simulate(sw, FIELD, (0.0, 2 * T), np.zeros(4), method=method)
        assert np.array_equal(a.q, b.q), method
    ba = simulate_batch(Swimmer.stack([plain, plain]), FIELD, (0.0, T), np.zeros(4))
    bb = simulate_batch(Swimmer.stack([sw, sw]), FIELD, (0.0, T), np.zeros(4))
    assert np.array_equal(ba.q, bb.q)


# ------------------------------------------------------------------ (b) N = 2, table + compiled
@pytest.mark.slow
def test_two_link_slender_body_against_direct_integration():
    sw = _sb()
    tr = simulate(sw, FIELD, (0.0, 3 * T), np.zeros(4))
    assert tr.info["method"] == "dop853"
    assert tr.info["hydro_path"] == "two-link table, compiled"
    assert tr.info["hydrodynamics"] == repr(SB)
    assert tr.info["hydro_table"]["max_error"] <= dynamics.TABLE_TOL
    ref = _direct(sw, SB, 3 * T, np.zeros(4))
    L = PAPER.link_length
    # relative to the distance travelled (about 0.3 link lengths) and to the angles
    travelled = np.hypot(*ref[:2])
    assert travelled > 0.1 * L
    assert np.abs(tr.q[-1, :2] - ref[:2]).max() <= 1e-7 * travelled
    assert np.abs(tr.q[-1, 2:] - ref[2:]).max() <= 1e-7 * np.abs(ref[2:]).max()
    np.testing.assert_array_equal(tr.u, FIELD(tr.t))


def test_compiled_right_hand_side_matches_the_table():
    sw = _sb(paper_swimmer(m_n=[0.3, -0.2]))
    table = dynamics.two_link_table(sw)
    rng = np.random.default_rng(3)
    th = rng.uniform(-3.0, 3.0, (40, 2))
    th[:, 1] = th[:, 0] + rng.uniform(-2.7, 2.7, 40)
    B = rng.normal(size=(40, 2)) * PAPER.b0
    tq = dynamics.link_torques(th, B, sw)
    want = table.velocity(th, tq)
    geo = np.array([1.0 / table.phi_max, sw.lengths[0], 0.0, 0.0])
    mom = np.stack([sw.moments_t, sw.moments_n])
    dy = np.empty(4)
    for i in range(40):
        f = constant(*B[i])
        system = (table.coefficients, geo, mom, f.terms, *f.tables, np.zeros(3),
                  np.zeros((3, 10)), np.empty((4, 4)))
        nonlocal_path._two_link_rhs_call(system, 0.0, np.r_[0.0, 0.0, th[i]], dy)
        np.testing.assert_allclose(dy, want[i], rtol=0, atol=1e-13 * np.abs(want[i]).max())
    np.testing.assert_allclose(dynamics.velocity(th, B, sw), want, rtol=0, atol=0)


def test_springs_and_normal_moments_against_direct_integration():
    base = paper_swimmer(m_n=[0.2, -0.4])
    k = 0.3 * float(base.xi_n[0]) * PAPER.link_length**3 * PAPER.omega
    sw = _sb(base.replace(stiffness=k, rest_angles=0.2))
    q0 = np.array([0.0, 0.0, 0.3, -0.2])
    tr = simulate(sw, FIELD, (0.0, 0.3 * T), q0, method=Dopri5(rtol=1e-11))
    ref = _direct(sw, SB, 0.3 * T, q0, k=k, rest=0.2)
    L = PAPER.link_length
    np.testing.assert_allclose(tr.q[-1, :2], ref[:2], rtol=0, atol=1e-9 * L)
    np.testing.assert_allclose(tr.q[-1, 2:], ref[2:], rtol=0, atol=1e-9)


def test_scipy_path_with_the_table_matches_the_compiled_one():
    sw = _sb()
    a = simulate(sw, FIELD, (0.0, T), np.zeros(4))
    b = simulate(sw, FIELD, (0.0, T), np.zeros(4), method="scipy:DOP853")
    assert b.info["hydro_path"] == "two-link table, scipy"
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(b.q[:, :2], a.q[:, :2], rtol=0, atol=1e-9 * PAPER.link_length)
    np.testing.assert_allclose(b.q[:, 2:], a.q[:, 2:], rtol=0, atol=1e-9)


def test_progress_chunks_give_the_same_motion():
    sw = _sb()
    calls = []
    a = simulate(sw, FIELD, (0.0, T), np.zeros(4))
    b = simulate(sw, FIELD, (0.0, T), np.zeros(4), progress=calls.append)
    assert calls and calls[-1] == 1.0
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-9 * PAPER.link_length)


def test_the_table_is_cached_per_lengths_and_model():
    sw = _sb()
    t1 = dynamics.two_link_table(sw)
    assert dynamics.two_link_table(sw.replace(magnetization=2 * sw.magnetization)) is t1
    other = dynamics.two_link_table(_sb(model=hydro.SlenderBody(PAPER.viscosity, 0.2e-3)))
    assert other is not t1


# ------------------------------------------------------------------ (c) N = 3, scipy, direct
@pytest.mark.slow
def test_three_links_through_scipy_against_direct_integration():
    p = paper_swimmer()
    L = PAPER.link_length
    k = 0.5 * float(p.xi_n[0]) * L**3 * PAPER.omega
    sw = Swimmer(lengths=[L] * 3, volumes=float(p.volumes[0]), magnetization=p.magnetization,
                 m_t=[1.0, 2.0, 0.5], m_n=[0.0, 0.3, 0.0], stiffness=k, rest_angles=0.1,
                 hydrodynamics=SB)
    q0 = np.array([0.0, 0.0, 0.1, -0.1, 0.2])
    t_end = 0.3 * T
    tr = simulate(sw, FIELD, (0.0, t_end), q0, method=Scipy("DOP853", rtol=1e-9),
                  save_at=[0.0, t_end])
    assert tr.info["hydro_path"] == "direct resistance per evaluation, scipy"
    ref = _direct(sw, SB, t_end, q0, k=k, rest=0.1)
    moved = np.abs(ref[:2] - q0[:2]).max()
    assert moved > 0.005 * L
    assert np.abs(tr.q[-1, :2] - ref[:2]).max() <= 1e-7 * moved
    assert np.abs(tr.q[-1, 2:] - ref[2:]).max() <= 1e-7 * np.abs(ref[2:] - q0[2:]).max()


# ------------------------------------------------------------------ (d) a far wall
def test_far_wall_approaches_free_space():
    d_free = simulate(_sb(), FIELD, (0.0, 2 * T), np.zeros(4)).per_period_displacement()[-1]
    total = 2 * PAPER.link_length
    diffs = []
    for factor in (10.0, 100.0, 1000.0):
        model = hydro.SlenderBody(PAPER.viscosity, PAPER.link_radius,
                                  wall=hydro.Wall(factor * total))
        d = simulate(_sb(model=model), FIELD, (0.0, 2 * T),
                     np.zeros(4)).per_period_displacement()[-1]
        diffs.append(np.abs(d - d_free).max() / np.abs(d_free).max())
    assert diffs[-1] < 1e-8
    # decreasing, and like gap**-3 (the in-plane flow of a wall image system at distance h)
    for a, b in zip(diffs[:-1], diffs[1:], strict=True):
        assert 200.0 < a / b < 5000.0, diffs


# ------------------------------------------------------------------ (e) scallop theorem
def test_equal_links_do_not_swim_with_slender_body_hydrodynamics():
    sc = get_preset("paper-equal")
    eq = simulate(_sb(sc.swimmer), sc.field, sc.t_span, sc.q0).per_period_displacement()
    paper = simulate(_sb(), sc.field, sc.t_span, sc.q0).per_period_displacement()
    step_eq = np.hypot(*eq.T)
    step_paper = np.hypot(*paper[-1])
    assert step_paper > 0.02 * PAPER.link_length
    # the transient dies away and the steady orbit does not move the swimmer
    assert step_eq[-1] < 1e-5 * step_paper
    assert np.all(np.diff(step_eq[-5:]) < 0)


# ------------------------------------------------------------------ (f) refusals
def test_rft_only_paths_refuse_with_one_line():
    sw = _sb()
    # a batch runs its samples the model's way, with that path's methods only
    with pytest.raises(ValueError, match="'rk4' is not available for nonlocal"):
        simulate_batch(sw, [FIELD, FIELD], (0.0, T), np.zeros(4), method=RK4(dt=0.01))
    for method, word in ((RK4(dt=0.01), "'rk4' is not available"),
                         (Radau5(), "'radau5' is not available"), ("rk4", "'rk4'")):
        with pytest.raises(ValueError, match=word) as exc:
            simulate(sw, FIELD, (0.0, T), np.zeros(4), method=method)
        assert "\n" not in str(exc.value)
    sw3 = Swimmer(lengths=[5e-3] * 3, volumes=1e-9, magnetization=1.0, m_t=1.0, m_n=0.0,
                  hydrodynamics=SB)
    with pytest.raises(ValueError, match="needs the two-link table"):
        simulate(sw3, FIELD, (0.0, T), np.zeros(5), method=Dop853())
    with pytest.raises(ValueError, match="events are supported with Scipy methods only"):
        simulate(sw, FIELD, (0.0, T), np.zeros(4), events=lambda t, q: q[0])


def test_trajectory_q_dot_is_never_silently_rft():
    sw = _sb()
    tr = simulate(sw, FIELD, (0.0, 0.1 * T), np.zeros(4))
    want = dynamics.velocity(tr.theta, tr.u, sw)
    try:
        got = tr.q_dot
    except ValueError as exc:  # today: packed() refuses (trajectory.py uses the RFT rhs)
        assert "supports resistive force theory only" in str(exc)
    else:  # once Trajectory.q_dot uses the swimmer's hydrodynamics
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)


def test_joint_angle_beyond_the_table_is_reported():
    # link 1 aligns with the field, link 2 (moment reversed) against it: the joint angle runs
    # to pi, beyond the table's 0.9 pi
    base = paper_swimmer(magnetization_ratio=-1.0)
    sw = _sb(base)
    with pytest.raises(IntegrationError, match=r"joint angle theta_2 - theta_1 = .* rad "
                                               r"\(modulo 2 pi\) at t = .* outside the two-link "
                                               r"table's range \[-2\.82743, 2\.82743\]"):
        simulate(sw, constant(PAPER.b0, 0.0), (0.0, 20 * T), np.array([0.0, 0.0, 0.0, 0.5]))
    with pytest.raises(ValueError, match="q0: the joint angle"):
        simulate(sw, FIELD, (0.0, T), np.array([0.0, 0.0, 0.0, 3.0]))
    # modulo 2 pi: theta_2 - theta_1 = 2 pi - 0.5 is the joint angle -0.5
    a = simulate(sw, FIELD, (0.0, 0.2 * T), np.array([0.0, 0.0, 0.0, 2 * math.pi - 0.5]))
    b = simulate(sw, FIELD, (0.0, 0.2 * T), np.array([0.0, 0.0, 0.0, -0.5]))
    np.testing.assert_allclose(a.q[:, :3], b.q[:, :3], rtol=0, atol=1e-12)


def test_save_and_load_keep_the_model():
    tr = simulate(_sb(), FIELD, (0.0, 0.2 * T), np.zeros(4))
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = tr.save(Path(d) / "t.npz")
        back = load_trajectory(p)
    assert back.swimmer.hydrodynamics == SB
    assert back.info["hydrodynamics"] == repr(SB)
    np.testing.assert_array_equal(back.q, tr.q)


def test_events_with_the_scipy_path():
    def crossing(t, q):  # theta_1 passes -0.2 rad (it swings between about +-0.35)
        return q[2] + 0.2

    tr = simulate(_sb(), FIELD, (0.0, 2 * T), np.zeros(4), method="scipy:DOP853",
                  events=crossing)
    times = [t for seg in tr.info["t_events"] for t in seg[0]]
    assert len(times) >= 2
    # the compiled path, saving at the event times, finds theta_1 on the crossing there
    ref = simulate(_sb(), FIELD, (0.0, 2 * T), np.zeros(4), save_at=np.array(times))
    np.testing.assert_allclose(ref.q[:, 2], -0.2, rtol=0, atol=1e-8)
