"""Stroboscopic map, variational equations and Floquet multipliers.

References: the monodromy matrix of the variational equation equals the Jacobian of the
stroboscopic (Poincare) map (Parker & Chua, *Practical Numerical Algorithms for Chaotic Systems*,
1989, sec. 5.2; Granados, "Notes on Floquet theory", the paper's ref.), and Liouville's formula
``det Phi(T) = exp(int_0^T tr Df dt)`` (Hartman, *Ordinary Differential Equations*, ch. IV).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

from magswim.analysis import _variational as V
from magswim.analysis import (
    classify_multipliers,
    fit_harmonics,
    floquet,
    stroboscopic_map,
)
from magswim.fields import classic, constant, fourier, harmonic
from magswim.model import Swimmer
from magswim.model.kinematics import rhs
from magswim.presets import paper_swimmer

FIELD = classic(3e-3, 2 * np.pi)


@pytest.fixture(scope="module")
def paper():
    return paper_swimmer(magnetoviscous=0.1)


@pytest.fixture(scope="module")
def chain():
    """A 3-link elastic chain (springs: non-zero drift) with a normal magnetisation."""
    return Swimmer.from_groups(magnetoviscous_t=[0.4, 0.1, 0.25], magnetoviscous_n=[0.0, 0.1, 0.0],
                               length_ratio=[1.0, 0.8, 1.2], elastoviscous=[0.3, 0.5],
                               rest_angles=[0.1, -0.2])


def _theta_dot(swimmer, field):
    def f(t, th):
        return rhs(th, field(t), swimmer)[2:]

    return f


def _S_reference(swimmer, field, theta, period):
    """S(theta) by scipy's DOP853 on the model's public right-hand side (independent of the
    compiled integrators and of the variational kernels)."""
    sol = solve_ivp(_theta_dot(swimmer, field), (0.0, period), theta, method="DOP853",
                    rtol=1e-13, atol=1e-14)
    return sol.y[:, -1]


def _fd_jacobian(swimmer, field, theta, period, h=3e-3):
    """DS(theta) by central differences of the reference map, Richardson-extrapolated from the
    steps h/2 and h: (4 D(h/2) - D(h)) / 3, truncation O(h^4). The map's noise at rtol 1e-13 is
    ~1e-15, so a large step keeps the rounding part (~1e-15 / h) small: measured against the
    variational monodromy at rtol 1e-13, and by redoing it with h/2 and 2h, the entries'
    error is <= 8e-13 for the four maps below (a plain central difference with h = 1e-4 was
    off by 1e-11 to 1.2e-10)."""
    n = theta.size

    def central(step):
        J = np.empty((n, n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = step
            J[:, k] = (_S_reference(swimmer, field, theta + e, period)
                       - _S_reference(swimmer, field, theta - e, period)) / (2 * step)
        return J

    return (4 * central(h / 2) - central(h)) / 3


def test_generic_rhs_matches_the_dense_reference(chain):
    # the kernel the variational equations differentiate, for real angles, against the
    # independent dense (N+2) x (N+2) solve of the same balance
    from magswim.model import mobility_dense

    rng = np.random.default_rng(1)
    for sw in (chain, paper_swimmer()):
        par = np.ascontiguousarray(sw.packed())
        n = sw.n_links
        for _ in range(5):
            th = rng.uniform(-3, 3, n)
            bx, by = rng.normal(size=2)
            o2 = np.empty(n + 2)
            V.rhs_generic(th, par, bx, by, np.zeros((n, 4)), np.zeros(n), o2)
            G, d = mobility_dense(th, sw)
            ref = G @ np.array([bx, by]) + d
            np.testing.assert_allclose(o2, ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())


def test_complex_step_jacobian_matches_central_differences(chain):
    par = np.ascontiguousarray(chain.packed())
    th = np.array([0.3, -0.4, 1.1])
    u = np.array([0.7, -0.2])
    n = 3
    qd, jac = np.empty(n + 2), np.empty((n + 2, n))
    V.rhs_and_jacobian(th, par, u[0], u[1], np.empty(n, complex), np.empty((n, 4), complex),
                       np.empty(n, complex), np.empty(n + 2, complex), qd, jac)
    np.testing.assert_allclose(qd, rhs(th, u, chain), rtol=1e-13, atol=1e-15)

    def central(h):
        return np.stack([(rhs(th + h * e, u, chain) - rhs(th - h * e, u, chain)) / (2 * h)
                         for e in np.eye(n)], axis=-1)

    # a plain central difference with h = 1e-6 carries rounding eps |f| / h ~ 4e-9 (|f| ~ 7),
    # as large as the tolerance; Richardson from h = 5e-4, 1e-3 (truncation O(h^4), rounding
    # ~1e-12) and its error bounded by the same extrapolation from the steps 1e-3, 2e-3
    # (measured 1.2e-11; 8e-12 against the complex-step Jacobian)
    fd = (4 * central(5e-4) - central(1e-3)) / 3
    err = np.abs(fd - (4 * central(1e-3) - central(2e-3)) / 3).max()
    assert err < 1e-10  # >= 30x below the tolerance's atol (3e-9)
    np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-9 * np.abs(jac).max())


def test_paper_multipliers_match_finite_differences_of_S(paper):
    r = floquet(paper, FIELD)
    assert r.converged and r.stable and r.classification == "stable node"
    assert r.residual < 1e-9
    J = _fd_jacobian(paper, FIELD, r.theta, 1.0)
    # J's entries to <= 8e-13 (_fd_jacobian); the code's to atol + rtol |Phi| ~ 1e-12
    np.testing.assert_allclose(r.monodromy, J, atol=1e-9)
    mu_fd = np.sort(np.abs(np.linalg.eigvals(J)))[::-1]
    # relative, since mu_2 = 7.6e-6: J's error moves mu_2 by <= 6e-8 relative (measured with
    # h/2, h, 2h; a plain h = 1e-4 difference was off by 8e-7), mu_1 by 2e-11; the code's
    # mu_2 moves by 1.5e-10 from rtol 1e-11 to 1e-13
    np.testing.assert_allclose(np.abs(r.multipliers), mu_fd, rtol=1e-6)
    assert r.resolved.all() and not r.from_liouville.any()  # both are eigenvalues here
    # the orbit is a fixed point of the independent map too
    np.testing.assert_allclose(_S_reference(paper, FIELD, r.theta, 1.0), r.theta, atol=1e-9)


def test_map_jacobian_matches_finite_differences_with_drift(chain):
    """Away from any fixed point, a spring chain and a two-harmonic field."""
    fld = fourier(1.3, [[[0.5, 0.0], [0, 0]], [[0.2, 0.1], [0.0, 1.0]], [[0.0, 0.3], [0.1, 0]]])
    T = fld.period
    th0 = np.array([0.2, -0.5, 0.9])
    thT, jac = stroboscopic_map(chain, fld, th0, jacobian=True)
    np.testing.assert_allclose(thT, _S_reference(chain, fld, th0, T), atol=1e-9)
    J = _fd_jacobian(chain, fld, th0, T)
    # J to <= 6e-13 on entries up to 0.17 (_fd_jacobian; h = 1e-4 alone was off by 1.2e-10);
    # the code's jac moves by 1e-13 from rtol 1e-11 to 1e-13
    np.testing.assert_allclose(jac, J, atol=1e-9)
    mu, mu_fd = np.linalg.eigvals(jac), np.linalg.eigvals(J)
    # eigenvalues 0.41, 6.5e-7 and one at round-off (~1e-17): J's error moves them by
    # <= 4e-13 (h = 1e-4 alone: 1.8e-10)
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(mu_fd), atol=1e-9)


def test_liouville_product_of_multipliers(paper, chain):
    """prod(mu) = det DS = exp(int tr Df dt), the trace integrated independently: trajectory by
    scipy's DOP853 on the public rhs, trace by central differences, Simpson's rule."""
    for sw, fld in ((paper, FIELD), (chain, classic(1.0, 20.0))):
        r = floquet(sw, fld)
        T = r.period
        ts = np.linspace(0.0, T, 4001)
        sol = solve_ivp(_theta_dot(sw, fld), (0.0, T), r.theta, method="DOP853", rtol=1e-12,
                        atol=1e-13, t_eval=ts)
        th, u = sol.y.T, fld(ts)
        n = sw.n_links
        h = 1e-6
        trace = np.zeros(ts.size)
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            trace += (rhs(th + e, u, sw)[:, 2 + k] - rhs(th - e, u, sw)[:, 2 + k]) / (2 * h)
        integral = simpson(trace, x=ts)
        assert r.converged
        prod = np.prod(r.multipliers).real
        assert prod > 1e-7  # well above the rounding level (~1e-13) of the monodromy entries
        assert math.log(prod) == pytest.approx(integral, rel=1e-6, abs=1e-6)
        assert r.log_det == pytest.approx(integral, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("mn", [0.3, 0.52])
def test_multiplier_below_the_resolution_comes_from_liouville(mn):
    """A strongly contracting orbit (Mn_1 = 0.3, 0.52, c2/c1 = 2): mu_2 (~1e-17, ~1e-31) is
    below what the eigenvalues of the computed monodromy resolve (on the `magswim stability
    --scan mn` grid they gave 0.0 at Mn_1 = 0.43 and -6.6e-24 at 0.52), so it comes from
    Liouville's formula. Reference: mu_1 by central
    differences of scipy's map and exp(int tr Df dt) with the trace by central differences of
    the public rhs along scipy's orbit, Simpson's rule."""
    sw = Swimmer.from_groups(magnetoviscous_t=[mn, 2 * mn], drag_ratio=0.5)
    fld = classic(1.0, 1.0)
    r = floquet(sw, fld)
    assert r.converged and r.stable and r.classification == "stable node"
    T = 2 * np.pi
    assert r.from_liouville.tolist() == [False, True] and r.resolved.all()
    assert abs(r.multipliers[1]) < r.resolution < abs(r.multipliers[0])
    assert r.multipliers[1].real > 0  # det Phi = exp(...) > 0 and mu_1 > 0
    J = _fd_jacobian(sw, fld, r.theta, T)
    mu1 = np.max(np.abs(np.linalg.eigvals(J)))
    # mu_1 = 1.6e-4 and 2.4e-7 against J's absolute error (<= 8e-13, _fd_jacobian): measured
    # with h/2, h, 2h 1e-9 and 1.2e-6 relative (a plain h = 1e-4 difference: 3e-8 and 1.3e-5,
    # within 10x of the tolerances); the code's entries to atol + rtol |Phi| ~ 1e-13
    assert abs(r.multipliers[0]) == pytest.approx(mu1, rel=1e-7 if mn < 0.4 else 1e-4)
    ts = np.linspace(0.0, T, 4001)
    sol = solve_ivp(_theta_dot(sw, fld), (0.0, T), r.theta, method="DOP853", rtol=1e-13,
                    atol=1e-15, t_eval=ts)
    th, u = sol.y.T, fld(ts)

    def trace(h):
        return sum((rhs(th + h * e, u, sw)[:, 2 + k] - rhs(th - h * e, u, sw)[:, 2 + k])
                   / (2 * h) for k, e in enumerate(np.eye(2)))

    # the trace by Richardson from h = 5e-4, 1e-3 (a plain h = 1e-6 difference's rounding put
    # log det off by 4e-10 and 1e-9, within 10x of the tolerance): log det ~ -48 and -87 to
    # <= 3e-12 (measured with h/2 and 2h; Simpson on 2000 intervals moves it by 3e-13). The
    # code's log_det is a state of its integration, to ~rtol |log det| ~ 1e-9 (measured
    # 8e-12, 1.4e-11): the product likewise, relative
    log_det = simpson((4 * trace(5e-4) - trace(1e-3)) / 3, x=ts)
    assert r.log_det == pytest.approx(log_det, abs=1e-8)
    assert np.prod(r.multipliers).real == pytest.approx(math.exp(log_det), rel=1e-8)
    d = r.to_dict()
    assert d["from_liouville"] == [False, True] and d["resolution"] == r.resolution


def test_unresolved_multipliers_are_flagged_not_reported():
    """At Mn_1 = 2 both multipliers (~1e-26 and ~1e-124) are below the integrator's
    resolution (atol 1e-13 on the monodromy's entries): only their product is known
    (Liouville), so both are flagged as upper bounds."""
    sw = Swimmer.from_groups(magnetoviscous_t=[2.0, 4.0], drag_ratio=0.5)
    r = floquet(sw, classic(1.0, 1.0))
    assert r.converged and r.stable
    assert not r.resolved.any() and not r.from_liouville.any()
    assert np.all(np.abs(r.multipliers) < r.resolution)
    assert r.resolution == pytest.approx(1e-13, rel=1e-3)  # atol: ||Phi|| ~ 1e-26


@pytest.mark.parametrize("alpha", [0.7, -2.4, np.pi / 2])
def test_fixed_point_rotates_with_the_field(paper, alpha):
    """Rotating the field by alpha rotates every link by alpha (the model is isotropic)."""
    # Newton to 1e-12 rather than its default 1e-9: at the default the orbits stop up to 1e-9
    # from the fixed point (measured 8.5e-10 at alpha = pi / 2, 2.5e-10 L in displacement),
    # within 10x of the tolerances; at 1e-12 they agree to the integration's ~1e-12
    r0 = floquet(paper, FIELD, tol=1e-12)
    r1 = floquet(paper, FIELD.rotated(alpha), theta_guess=r0.theta + alpha, tol=1e-12)
    d = np.mod(r1.theta - r0.theta - alpha + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0.0, atol=1e-8)
    np.testing.assert_allclose(np.abs(r1.multipliers), np.abs(r0.multipliers), rtol=1e-6,
                               atol=1e-10)
    c, s = math.cos(alpha), math.sin(alpha)
    np.testing.assert_allclose(r1.displacement, [[c, -s], [s, c]] @ r0.displacement,
                               atol=1e-9 * paper.lengths[0])


def test_rotating_field_rigid_rotation_is_exact():
    """Two equal links in a rotating field turn as a straight rod about the joint: the
    distal link's torque balance about the joint, mu B sin(lag) = xi_n L^3 omega / 3, gives
    sin(lag) = 1 / (3 Mn) (Mn = mu B / (xi_n L^3 omega))."""
    mn = 0.5
    sw = Swimmer.from_groups(magnetoviscous_t=[mn, mn])
    rot = harmonic(1.0, cos=(1.0, 0.0), sin=(0.0, 1.0))
    r = floquet(sw, rot)
    assert r.converged and r.stable
    np.testing.assert_array_equal(r.winding, [1, 1])
    lag = math.asin(1.0 / (3 * mn))
    np.testing.assert_allclose(r.theta, [-lag, -lag], atol=1e-8)
    # the joint does not move: the swimmer spins in place
    np.testing.assert_allclose(r.displacement, 0.0, atol=1e-9)


def test_harmonic_fit_recovers_a_sinusoid():
    T = 2.0
    t = np.arange(64) * T / 64
    th = np.stack([0.3 + 0.35 * np.sin(np.pi * t - 1.817), 0.53 * np.sin(np.pi * t - 0.7186)],
                  -1)
    h = fit_harmonics(t, th, T)
    np.testing.assert_allclose(h.amplitude, [0.35, 0.53], atol=1e-12)
    np.testing.assert_allclose(h.phase, [-1.817, -0.7186], atol=1e-12)
    np.testing.assert_allclose(h.offset, [0.3, 0.0], atol=1e-12)
    np.testing.assert_allclose(h.distortion, 0.0, atol=1e-10)
    np.testing.assert_allclose(h.evaluate(t), th, atol=1e-12)


def test_paper_orbit_harmonics(paper):
    r = floquet(paper, FIELD)
    h = r.harmonics
    # the paper's red loop 0.35 sin(wt - 1.817), 0.53 sin(wt - 0.7186) (Mn_1 = 0.1 is close)
    np.testing.assert_allclose(h.amplitude, [0.35, 0.53], atol=0.01)
    np.testing.assert_allclose(h.phase, [-1.817, -0.7186], atol=0.02)
    assert r.winding.tolist() == [0, 0]
    d = r.to_dict()
    assert d["classification"] == "stable node" and len(d["multipliers_abs"]) == 2
    assert r.displacement[0] > 0 and abs(r.displacement[1]) < 1e-12


@pytest.mark.parametrize(
    ("mu", "name"),
    [
        ([0.5, 0.1], "stable node"),
        ([0.5 + 0.2j, 0.5 - 0.2j], "stable focus"),
        ([-0.5, 0.1], "stable flip node"),
        ([2.0, 0.1], "saddle"),
        ([-2.0, 0.1], "flip saddle"),
        ([2.0, 3.0], "unstable node"),
        ([1.5 + 1j, 1.5 - 1j], "unstable focus"),
        ([1.0, 0.1], "non-hyperbolic"),
        ([np.nan, 0.1], "undetermined"),
        ([0.3, -1e-20], "stable node"),
    ],
)
def test_classification(mu, name):
    assert classify_multipliers(mu) == name


def test_bad_input_fails_early(paper):
    with pytest.raises(ValueError, match=r"period must be > 0, got 0\.0"):
        floquet(paper, FIELD, period=0.0)
    with pytest.raises(ValueError, match=r"period must be a positive integer multiple"):
        floquet(paper, FIELD, period=1.5)
    with pytest.raises(ValueError, match=r"has no period"):
        floquet(paper, constant(1e-3, 0.0))
    with pytest.raises(ValueError, match=r"theta_guess must have N = 2"):
        floquet(paper, FIELD, theta_guess=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"periods must be >= 1"):
        stroboscopic_map(paper, FIELD, [0.0, 0.0], periods=0)
    with pytest.raises(ValueError, match=r"rtol must be > 0"):
        floquet(paper, FIELD, rtol=0.0)
    with pytest.raises(ValueError, match=r"field must be a FieldProgram"):
        floquet(paper, "classic")


def test_the_finite_difference_route_of_nonlocal_swimmers_agrees_with_the_variational_one():
    """Nonlocal swimmers get their monodromy by central differences of simulated periods and
    ``log_det`` from the model's velocity (no variational equations). Run on the paper's RFT
    swimmer, that route must give the variational equations' orbit, multipliers (the small one
    through Liouville) and log det."""
    from magswim.analysis.floquet import _floquet_nonlocal
    from magswim.presets import PAPER, paper_swimmer

    sw, u = paper_swimmer(), classic(PAPER.b0, PAPER.omega)
    var = floquet(sw, u)
    fd = _floquet_nonlocal(sw, u)
    assert fd.converged and fd.classification == var.classification
    assert np.allclose(fd.theta, var.theta, atol=1e-8)
    assert fd.multipliers[0].real == pytest.approx(var.multipliers[0].real, rel=1e-6)
    assert fd.log_det == pytest.approx(var.log_det, rel=1e-8)
    assert fd.from_liouville[1] and fd.multipliers[1].real == pytest.approx(
        var.multipliers[1].real, rel=1e-5)
    assert np.allclose(fd.displacement, var.displacement, rtol=1e-8, atol=1e-15)


def test_floquet_of_a_slender_body_swimmer_is_its_simulated_limit_cycle():
    from magswim.hydro import SlenderBody
    from magswim.presets import PAPER, paper_swimmer
    from magswim.simulate import simulate

    b = paper_swimmer()
    sw = Swimmer(lengths=b.lengths, volumes=b.volumes, magnetization=b.magnetization,
                 m_t=b.m_t, m_n=b.m_n,
                 hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius))
    u = classic(PAPER.b0, PAPER.omega)
    r = floquet(sw, u)
    tr = simulate(sw, u, (0, 40.0), np.zeros(4))
    assert r.converged and r.stable
    assert r.displacement[0] == pytest.approx(tr.per_period_displacement()[-1][0], rel=1e-7)
    assert 0 < abs(r.multipliers[1]) < abs(r.multipliers[0]) < 1
    # the transient's blocks do not change the orbit
    r3 = floquet(sw, u, transient_block=3)
    assert np.allclose(r3.theta, r.theta, atol=1e-8)
    with pytest.raises(TypeError):
        floquet(sw, u, transient_blocks=3)


def test_floquet_batch_of_swimmers_that_go_the_models_way():
    """A nonlocal swimmer under several fields: floquet_batch is floquet per field. An RFT
    swimmer with a vanishing cargo (the model way: central differences of simulated periods)
    against the same swimmer without it (compiled variational equations): orbit, multipliers
    (the small one through Liouville) and displacement agree."""
    from magswim.analysis import floquet_batch
    from magswim.hydro import Cargo, SlenderBody
    from magswim.presets import PAPER, paper_swimmer

    sb = paper_swimmer().replace(hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius))
    fields = [classic(PAPER.b0, PAPER.omega), classic(PAPER.b0, 1.5 * PAPER.omega)]
    rb = floquet_batch(sb, fields)
    assert len(rb) == 2 and rb.converged.all()
    for i, f in enumerate(fields):
        one = floquet(sb, f)
        assert np.allclose(rb.theta[i], one.theta, atol=1e-12)
        assert np.allclose(rb.multipliers[i], one.multipliers, atol=1e-12)
        assert rb[i].harmonics is not None
    assert not np.allclose(rb.displacement[0], rb.displacement[1])
    plain = paper_swimmer()
    tiny = plain.replace(cargo=Cargo(1e-15, PAPER.viscosity))
    var = floquet_batch(plain, fields)
    fd = floquet_batch(tiny, fields)
    assert np.allclose(fd.theta, var.theta, atol=1e-8)
    np.testing.assert_allclose(fd.multipliers.real, var.multipliers.real, rtol=1e-5)
    np.testing.assert_allclose(fd.displacement, var.displacement, rtol=1e-7,
                               atol=1e-12 * PAPER.link_length)


def test_floquet_batch_takes_a_list_of_single_swimmers():
    # local swimmers in a list are stacked (the same numbers as the stacked batch); swimmers
    # that go the model's way (here a vanishing cargo: RFT to 1e-12 m) are solved in turn and
    # agree with the compiled batch; bad lists are refused in one line
    from magswim.analysis import floquet_batch
    from magswim.hydro import Cargo
    from magswim.presets import paper_swimmer

    f = classic(3e-3, 2 * np.pi)
    sws = [paper_swimmer(magnetoviscous=m) for m in (0.05, 0.1, 0.3)]
    stacked = floquet_batch(Swimmer.stack(sws), f, harmonics=False)
    listed = floquet_batch(sws, f, harmonics=False)
    np.testing.assert_array_equal(listed.multipliers, stacked.multipliers)
    tiny = [s.replace(cargo=Cargo(1e-12, 1e-3, "tail")) for s in sws]
    assert not tiny[0].is_local
    model_way = floquet_batch(tiny, f, harmonics=False)
    np.testing.assert_allclose(np.abs(model_way.multipliers), np.abs(stacked.multipliers),
                               rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(model_way.displacement, stacked.displacement, rtol=1e-6,
                               atol=1e-12)  # [m]; dy vanishes (rounding)
    for bad, words in (([], "must not be an empty"), ([sws[0], 3], r"swimmers\[1\] must be"),
                       ([Swimmer.stack(sws)], r"swimmers\[0\] must be a single"),
                       (5, "must be a Swimmer or a sequence")):
        with pytest.raises(ValueError, match=words):
            floquet_batch(bad, f)
    with pytest.raises(ValueError, match="batch sizes differ"):
        floquet_batch(tiny[:2], [f, f, f], harmonics=False)


def test_floquet_batch_marks_a_sample_whose_links_fold():
    """A nonlocal swimmer that steps out of a rotating field folds its links beyond its
    two-link table: floquet_batch raises TableRangeError by default; with on_failure="nan"
    that sample is returned unconverged (NaN orbit and multipliers, the reason in its
    classification) and the other samples are those of a run without it."""
    from magswim.analysis import floquet_batch, harmonic_rotating, slender_group_swimmers
    from magswim.simulate.dynamics import TableRangeError

    fld = harmonic_rotating(1.0, 1.0)
    fold, ok = slender_group_swimmers([0.02, 0.4], [0.005, 0.8], wall_gap=1.0)
    kw = {"transient_periods": 200, "harmonics": False}
    with pytest.raises(TableRangeError, match="outside the two-link table's range"):
        floquet_batch([fold, ok], fld, **kw)
    res = floquet_batch([fold, ok], fld, on_failure="nan", **kw)
    assert not res.converged[0] and not res.stable[0]
    assert np.all(np.isnan(res.multipliers[0])) and np.all(np.isnan(res.theta[0]))
    assert res.classification[0].startswith("failed: the joint angle")
    alone = floquet_batch([ok], fld, **kw)
    assert res.converged[1] and alone.converged[0]
    np.testing.assert_array_equal(res.multipliers[1], alone.multipliers[0])
    with pytest.raises(ValueError, match="on_failure must be one of"):
        floquet_batch([ok], fld, on_failure="skip", **kw)
