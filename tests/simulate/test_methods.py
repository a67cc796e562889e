"""Integration methods: the one registry of names (Python API, TOML configuration, CLI), methods
that integrate single problems and batches themselves, the compiled default of ``simulate``
(its accuracy against tight references, next to scipy's DOP853 that was the default before),
the switch rule at the end of the run, progress chunks whose edges are not saved, the exact
time-scaling of the step-size selection, and the numba flag policy of the kernels."""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

from magswim.fields import classic, constant, sampled, switched
from magswim.model import Swimmer
from magswim.presets import PAPER, magnetic_filament, paper_swimmer
from magswim.simulate import (
    DEFAULT_METHOD,
    METHOD_NAMES,
    RK4,
    Dop853,
    Dopri5,
    ExplicitRK,
    IntegrationError,
    Method,
    Radau5,
    Scipy,
    canonical_method_name,
    method_from_name,
    simulate,
    simulate_batch,
)

W = PAPER.omega
TP = 2 * math.pi / W
B0 = PAPER.b0
L = PAPER.link_length


def _err(q, ref, length):
    """Largest error over a trajectory: angles [rad] and positions in link lengths."""
    return max(np.abs(q[:, 2:] - ref[:, 2:]).max(), np.abs(q[:, :2] - ref[:, :2]).max() / length)


# ------------------------------------------------------------------ the registry
def test_registry_names_and_their_methods():
    assert METHOD_NAMES == ("dop853", "dopri5", "rk4", "scipy:DOP853", "scipy:RK45",
                            "scipy:RK23", "scipy:Radau", "scipy:BDF", "scipy:LSODA", "radau5")
    kinds = {"dop853": Dop853, "dopri5": Dopri5, "rk4": RK4, "radau5": Radau5}
    for name in METHOD_NAMES:
        m = method_from_name(name, rtol=1e-9, atol=1e-11, dt=1e-3)
        assert isinstance(m, Method) and m.name == name
        assert isinstance(m, kinds.get(name, Scipy))
        if name != "rk4":
            assert (m.rtol, m.atol) == (1e-9, 1e-11)
    assert method_from_name("scipy:Radau").method == "Radau"
    # the compiled methods are one core with different tableaus, not subclasses of each other
    assert isinstance(Dop853(), ExplicitRK) and not isinstance(Dop853(), Dopri5)
    assert Dop853().tableau.name == "dop853" and Dopri5().tableau.name == "dopri5"
    with pytest.raises(TypeError, match="has no tableau"):
        ExplicitRK()


@pytest.mark.parametrize("name", ["scipy", "DOP853", "Radau", "BDF", "LSODA", "RK45", "RK23",
                                  "dop853-numba", "DOPRI5", "Dopri5", "Scipy"])
def test_names_outside_the_registry_are_refused_with_the_list(name):
    listed = re.escape(f"method must be one of {', '.join(METHOD_NAMES)}; got {name!r}")
    with pytest.raises(ValueError, match=listed) as exc:
        canonical_method_name(name)
    assert "\n" not in str(exc.value)
    with pytest.raises(ValueError, match=listed):
        method_from_name(name)


def test_unknown_names_are_refused_with_the_list_and_a_suggestion():
    with pytest.raises(ValueError, match=r"method must be one of dop853, dopri5, rk4, "
                                         r"scipy:DOP853.*got 'dop835'; did you mean 'dop853'"):
        canonical_method_name("dop835")
    with pytest.raises(ValueError, match="did you mean 'scipy:Radau'"):
        canonical_method_name("scipy:radau")
    with pytest.raises(ValueError, match=r"'rk4' is fixed-step: it needs its step"):
        method_from_name("rk4")
    with pytest.raises(ValueError, match="method must be Dop853"):
        simulate(paper_swimmer(), classic(B0, W), (0, TP), np.zeros(4), method=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a registry name gives no warning
        for name in METHOD_NAMES:
            assert canonical_method_name(name) == name


def test_names_work_in_simulate_and_simulate_batch():
    sw = paper_swimmer()
    u = classic(B0, W)
    a = simulate(sw, u, (0, TP), np.zeros(4), method="dopri5", save_at=[0, TP])
    b = simulate(sw, u, (0, TP), np.zeros(4), method=Dopri5(), save_at=[0, TP])
    np.testing.assert_array_equal(a.q, b.q)
    assert a.info["method"] == "dopri5" and a.info["rtol"] == 1e-10
    c = simulate_batch(Swimmer.stack([sw, sw]), u, (0, TP), np.zeros(4), method="dop853",
                       save_at=[0, TP])
    assert c.info["method"] == "dop853" and c.info["lockstep"] is True
    d = simulate(sw, u, (0, TP), np.zeros(4), method="scipy:DOP853", save_at=[0, TP])
    assert d.info["method"] == "scipy:DOP853"
    np.testing.assert_allclose(d.q, a.q, rtol=0, atol=1e-8)


def test_config_and_cli_use_the_registry():
    from click.testing import CliRunner

    from magswim import cli
    from magswim.config import RunConfig, load_config

    assert RunConfig().method == "dop853"
    for name in METHOD_NAMES:
        assert RunConfig(method=name).method == name
        assert name in " ".join(_simulate_option("--method").help.split())
    with pytest.raises(ValueError, match="method must be one of dop853.*got 'Radau'"):
        RunConfig(method="Radau")
    with pytest.raises(ValueError, match="run.method.*did you mean 'dopri5'"):
        load_config(None, run__method="dopri4")
    run = load_config(None, preset="paper-translation", run__method="scipy:BDF",
                      run__rtol=1e-8).resolve_run()
    assert isinstance(run.method, Scipy) and run.method.method == "BDF"
    assert run.method.rtol == 1e-8
    assert isinstance(load_config(None, run__method="rk4").resolve_run().method, RK4)
    # the CLI's --method: registry names; any other name is one line, exit code 2
    opt = _simulate_option("--method")
    ctx = cli.main.make_context("magswim", ["simulate", "--help"], resilient_parsing=True)
    assert opt.type.convert("scipy:LSODA", opt, ctx) == "scipy:LSODA"
    r = CliRunner().invoke(cli.main, ["simulate", "--method", "dop835", "--periods", "1"])
    assert r.exit_code != 0 and "did you mean 'dop853'" in r.output
    r = CliRunner().invoke(cli.main, ["simulate", "--method", "scipy", "--periods", "1"])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert f"method must be one of {', '.join(METHOD_NAMES)}; got 'scipy'" in lines[0]


def _simulate_option(flag: str):
    from magswim import cli

    cmd = cli.main.get_command(None, "simulate")
    return next(p for p in cmd.params if flag in getattr(p, "opts", ()))


# ------------------------------------------------------------------ methods own their work
def test_every_method_integrates_single_problems_and_batches():
    sws = [paper_swimmer(magnetoviscous=m) for m in (0.1, 0.3)]
    u = classic(B0, W)
    ts = [0, TP, 2 * TP]
    refs = [simulate(s, u, (0, 2 * TP), np.zeros(4), method=Scipy(rtol=1e-13, atol=1e-15),
                     save_at=ts).q for s in sws]
    for m in (Dop853(), Dop853(lockstep=False), Dopri5(), RK4(TP / 400), Scipy(),
              Scipy("Radau", rtol=1e-10, atol=1e-12)):
        one = simulate(sws[1], u, (0, 2 * TP), np.zeros(4), method=m, save_at=ts)
        many = simulate_batch(Swimmer.stack(sws), u, (0, 2 * TP), np.zeros(4), method=m,
                              save_at=ts)
        tol = 1e-8 if not isinstance(m, RK4) else 1e-7
        assert _err(one.q, refs[1], L) < tol, m
        for i in range(2):
            assert _err(many.q[i], refs[i], L) < tol, m
        assert many.stats.shape == (2, 4) and np.all(many.stats[:, 0] == 0)


def test_batch_failures_are_named():
    sws = Swimmer.stack([paper_swimmer()] * 3)
    with pytest.raises(IntegrationError, match=r"3 of 3 samples failed \(first: index 0, "
                                               r"maximum number of steps"):
        simulate_batch(sws, classic(B0, W), (0, TP), np.zeros(4), method=Dopri5(max_steps=5))


# ------------------------------------------------------------------ the default
def _default_scenarios():
    u = classic(B0, W)
    tt = np.linspace(0, TP, 33)
    wave = sampled(tt, np.stack([np.full_like(tt, B0), B0 * np.sin(W * tt) ** 3], -1),
                   periodic=True)
    chain = Swimmer(lengths=[L] * 3, volumes=paper_swimmer().volumes[0],
                    magnetization=paper_swimmer().magnetization, m_t=[1.0, 2.0, 0.5],
                    m_n=[0.0, 0.2, 0.0], xi_t=paper_swimmer().xi_t[0],
                    xi_n=paper_swimmer().xi_n[0], stiffness=[1e-9, 2e-9])
    return {
        "paper, 10 periods from rest": (paper_swimmer(), u, 10 * TP, np.zeros(4), None),
        "paper, period ends only": (paper_swimmer(), u, 10 * TP, np.zeros(4), [0, 10 * TP]),
        "switched and turned field": (paper_swimmer(),
                                      switched([u, u.rotated(1.2), u], [0, 1.5 * TP, 3.2 * TP,
                                                                        5 * TP]),
                                      5 * TP, np.array([0.0, 0.0, 0.4, -0.3]), None),
        "three elastic links": (chain, u.rotating(0.3), 4 * TP, np.zeros(5), None),
        "sampled waveform + constant": (paper_swimmer(), wave + constant(0.0, 0.3 * B0),
                                        3 * TP, np.zeros(4), None),
    }


@pytest.mark.slow
@pytest.mark.parametrize("case", list(_default_scenarios()))
def test_the_compiled_default_is_as_accurate_as_the_scipy_default_it_replaced(case):
    """simulate()'s default is Dop853(rtol=1e-10, atol=1e-12). Against a tight reference
    (scipy's Radau at rtol 1e-13, an implicit method of another family) it is at least as
    accurate as scipy's DOP853 at rtol 1e-10 (the default before), on the default output grid
    (where both land on 200 stops a period) and with the period ends only."""
    sw, u, t1, q0, save = _default_scenarios()[case]
    assert DEFAULT_METHOD == Dop853(rtol=1e-10, atol=1e-12)
    new = simulate(sw, u, (0, t1), q0, save_at=save)
    assert new.info["method"] == "dop853"
    old = simulate(sw, u, (0, t1), q0, method=Scipy("DOP853", rtol=1e-10, atol=1e-12),
                   save_at=new.t)
    ref = simulate(sw, u, (0, t1), q0, method=Scipy("Radau", rtol=1e-13, atol=1e-15),
                   save_at=new.t)
    length = float(sw.lengths[0])
    e_new, e_old = _err(new.q, ref.q, length), _err(old.q, ref.q, length)
    # sampled waveforms have kinks between the stops (both methods lose their order there)
    bound = 2e-7 if "sampled" in case else 2e-9
    assert e_new <= max(1.5 * e_old, 1e-11) and e_new < bound, (e_new, e_old)


# ------------------------------------------------------------------ stops and switches
def test_a_term_that_ends_with_the_run_is_seen_by_the_last_step():
    # the field switches off exactly at t1: the last step integrates the field before it (as
    # every stop that is a switch), so the result equals the run on the field that stays on
    sw = paper_swimmer()
    u = classic(B0, W)
    ends = u.windowed(0.0, 2 * TP)
    for m in (Dop853(), Dopri5(), RK4(TP / 300)):
        a = simulate(sw, ends, (0, 2 * TP), np.zeros(4), method=m, save_at=[0, TP, 2 * TP])
        b = simulate(sw, u, (0, 2 * TP), np.zeros(4), method=m, save_at=[0, TP, 2 * TP])
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-13)


def test_progress_chunks_carry_the_state_over_unsaved_stops():
    # save_at given: the switch at 1.5 T is a stop that is not saved, and a chunk edge (three
    # chunks: 0, 1.5 T, 2.5 T, 4 T); the state must carry over it (a regression of the chunked
    # integration, which restarted such a chunk from the state before)
    sw = paper_swimmer()
    u = switched([classic(B0, W), classic(B0, W).rotated(0.7)], [0, 1.5 * TP, 4 * TP])
    save = [0.0, 2.5 * TP, 4 * TP]
    seen = []
    a = simulate(sw, u, (0, 4 * TP), np.zeros(4), save_at=save, progress=seen.append)
    b = simulate(sw, u, (0, 4 * TP), np.zeros(4), save_at=save)
    assert len(seen) == 3 and seen[-1] == pytest.approx(1.0)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)


def test_step_selection_scales_exactly_with_the_time_scale():
    # the dynamics depend on B0 and omega through B0 / omega only; doubling both runs the same
    # motion twice as fast. The starting step, the controller and the stops all scale with
    # time, so the compiled methods take the same steps at half the size: equal to rounding
    sw = paper_swimmer()
    for m in (Dop853(), Dopri5(rtol=1e-8, atol=1e-10)):
        a = simulate(sw, classic(B0, W), (0, 3 * TP), np.zeros(4), method=m)
        b = simulate(sw, classic(2 * B0, 2 * W), (0, 1.5 * TP), np.zeros(4), method=m)
        np.testing.assert_array_equal(b.t * 2, a.t)
        np.testing.assert_array_equal(b.q, a.q)
        assert b.info["n_fev"] == a.info["n_fev"]


def test_the_stiff_chain_still_needs_an_implicit_method():
    # the explicit core reports its failure instead of crawling: a clear message naming the way
    sw = magnetic_filament(12)
    with pytest.raises(IntegrationError, match="needs a stiff method: radau5 or scipy:Radau"):
        simulate(sw, classic(5e-3, 2 * np.pi), (0, 0.5), np.zeros(14),
                 method=Dopri5(max_steps=2000))


# ------------------------------------------------------------------ numba flag policy
def _dispatchers(module):
    from numba.core.registry import CPUDispatcher

    return {k: v for k, v in vars(module).items()
            if isinstance(v, CPUDispatcher) and v.py_func.__module__ == module.__name__}


def test_every_compiled_function_follows_the_one_flag_policy():
    from numba.core.caching import NullCache

    from magswim import _jit
    from magswim.analysis import _variational
    from magswim.fields import kernels as _kernel
    from magswim.simulate import _core, _lanes, _radau
    from magswim.simulate import kernels as _integrators

    seen = 0
    for mod in (_kernel, _core, _integrators, _lanes, _radau, _variational):
        for name, d in _dispatchers(mod).items():
            opts = d.targetoptions
            if opts.get("inline") == "always":
                # inlined: compiled with the caller's options, so it declares none
                assert "fastmath" not in opts and "error_model" not in opts, name
            else:
                assert opts.get("fastmath") == set(_jit.FASTMATH), name
                assert opts.get("error_model") == "numpy", name
                assert not isinstance(d._cache, NullCache), name  # cache=True
            seen += 1
    assert seen > 25
    assert not {"reassoc", "afn", "nnan", "ninf"} & set(_jit.FASTMATH)
