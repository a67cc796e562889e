"""The lockstep (vectorised) batch integrator: its sine/cosine against numpy, its right-hand side
against the model's own kernel, its results against tight single-sample references and against
the per-sample integrator, and its fall-backs (angles out of range, a failing sample)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim.fields import classic, constant, sampled, switched
from magswim.model import Swimmer, rhs
from magswim.presets import PAPER, paper_swimmer
from magswim.simulate import (
    RK4,
    Dop853,
    Dopri5,
    IntegrationError,
    Scipy,
    _lanes,
    simulate,
    simulate_batch,
)

W = PAPER.omega
TP = 2 * math.pi / W
B0 = PAPER.b0
L = PAPER.link_length


def test_vectorised_sincos_matches_numpy_to_an_ulp():
    rng = np.random.default_rng(3)
    k = np.arange(-2000, 2001)
    x = np.concatenate([
        rng.uniform(-10, 10, 20000),
        rng.uniform(-1e7, 1e7, 20000) * rng.uniform(0, 1, 20000) ** 4,
        k * (math.pi / 4),  # octant boundaries, where the reduction switches quadrant
        k * (math.pi / 2) + 1e-9,
        [0.0, -0.0, 1e-300, 0.785398163397, 99_999_999.0, -99_999_999.0],
    ])
    s = np.empty_like(x)
    c = np.empty_like(x)
    _lanes.sincos_many(x, s, c)
    # numpy's (correctly rounded to < 1 ulp) values are the reference: |error| <= 2 ulp of 1
    assert np.abs(s - np.sin(x)).max() <= 4.5e-16
    assert np.abs(c - np.cos(x)).max() <= 4.5e-16


@pytest.mark.parametrize("n_links", [2, 3, 7])
def test_lockstep_rhs_equals_the_model_rhs(n_links):
    rng = np.random.default_rng(n_links)
    M = 37  # two full blocks of 16 and a partial one
    sws = [Swimmer(lengths=rng.uniform(0.5e-3, 2e-3, n_links),
                   volumes=rng.uniform(1e-11, 5e-11, n_links),
                   magnetization=rng.uniform(1e4, 1e5),
                   m_t=rng.uniform(-1, 1, n_links), m_n=rng.uniform(-1, 1, n_links),
                   xi_t=rng.uniform(0.5, 1.0, n_links), xi_n=rng.uniform(1.0, 2.0, n_links),
                   stiffness=rng.uniform(0, 1e-7, n_links - 1),
                   rest_angles=rng.uniform(-0.5, 0.5, n_links - 1)) for _ in range(M)]
    batch = Swimmer.stack(sws)
    q = np.concatenate([rng.uniform(-1e-3, 1e-3, (M, 2)), rng.uniform(-20, 20, (M, n_links))],
                       axis=1)
    b = rng.uniform(-5e-3, 5e-3, (M, 2))
    out = np.empty_like(q)
    _lanes.rhs_lanes(q, np.ascontiguousarray(batch.packed()), b, out)
    for i in range(M):
        ref = rhs(q[i, 2:], b[i], sws[i])  # the public, validated model (scalar sweep)
        scale = np.abs(ref).max()
        np.testing.assert_allclose(out[i], ref, rtol=0, atol=1e-12 * scale)


def _mixed_batch(rng, B, n_links=3):
    sws = []
    for _ in range(B):
        sws.append(Swimmer(lengths=rng.uniform(0.8, 1.2, n_links) * L,
                           volumes=np.full(n_links, paper_swimmer().volumes[0]),
                           magnetization=paper_swimmer().magnetization * rng.uniform(0.3, 3.0),
                           m_t=rng.uniform(0.5, 2.0, n_links), m_n=rng.uniform(-0.3, 0.3, n_links),
                           xi_t=paper_swimmer().xi_t[0], xi_n=paper_swimmer().xi_n[0],
                           stiffness=rng.uniform(0, 2e-9, n_links - 1)))
    return Swimmer.stack(sws), sws


def test_lockstep_batch_matches_tight_references_with_per_sample_fields():
    rng = np.random.default_rng(11)
    B = 21  # one full block and a partial one
    batch, sws = _mixed_batch(rng, B)
    t_end = 2 * TP
    ts = np.linspace(0, t_end, 9)
    tt = np.linspace(0, TP, 41)
    wave = sampled(tt, np.stack([np.full_like(tt, B0), B0 * np.sin(W * tt) ** 3], -1),
                   periodic=True)
    fields = []
    for i in range(B):
        u = classic(B0, W * rng.uniform(0.7, 1.3), ratio=rng.uniform(0.5, 1.5))
        kind = i % 3
        if kind == 1:  # a switch between two programs in mid-run (a stop of the shared grid)
            u = switched([u, u.rotated(0.8)], [0.0, 1.3 * TP, t_end])
        elif kind == 2:
            u = wave + constant(0.0, 0.2 * B0)
        fields.append(u)
    q0 = np.concatenate([np.zeros((B, 2)), rng.uniform(-0.5, 0.5, (B, 3))], axis=1)
    lock = simulate_batch(batch, fields, (0, t_end), q0, method=Dop853(rtol=1e-10, atol=1e-12),
                          save_at=ts)
    alone = simulate_batch(batch, fields, (0, t_end), q0,
                           method=Dop853(rtol=1e-10, atol=1e-12, lockstep=False), save_at=ts)
    assert lock.info["lockstep"] is True and alone.info["lockstep"] is False
    for i in range(B):
        ref = simulate(sws[i], fields[i], (0, t_end), q0[i],
                       method=Scipy(rtol=1e-13, atol=1e-15), save_at=ts).q
        # smooth fields: 20 rtol. The sampled waveform is piecewise linear: its kinks (not stops
        # of the grid) cost the 8th-order method its order there, and the error a kink leaves
        # depends on where the steps land around it, which rounding moves (measured 2.8e-8 with
        # numpy 2.4 / numba 0.68, 4.1e-8 with numpy 1.26 / numba 0.59): 1000 rtol
        tol = 1e-7 if i % 3 == 2 else 2e-9
        for got in (lock.q[i], alone.q[i]):
            np.testing.assert_allclose(got[:, 2:], ref[:, 2:], rtol=0, atol=tol)
            np.testing.assert_allclose(got[:, :2] / L, ref[:, :2] / L, rtol=0, atol=tol)
    # the block shares its steps: every sample of a block reports the block's counts
    assert len({tuple(r) for r in lock.stats[:, 1:]}) <= math.ceil(B / _lanes.LANES)


def test_an_easy_sample_keeps_its_accuracy_beside_a_stiff_one():
    # magneto-viscous numbers 100x apart in one block: the easy sample takes the stiff one's
    # (smaller) steps, so it is at least as accurate as the tolerance asks
    sws = [paper_swimmer(magnetoviscous=m) for m in (0.02, 2.0)]
    u = classic(B0, W)
    res = simulate_batch(Swimmer.stack(sws), u, (0, TP), np.zeros(4),
                         method=Dop853(rtol=1e-9, atol=1e-11), save_at=[0, TP])
    for i, s in enumerate(sws):
        ref = simulate(s, u, (0, TP), np.zeros(4), method=Scipy(rtol=1e-13, atol=1e-15),
                       save_at=[0, TP]).q[-1]
        assert np.abs(res.q[i, -1, 2:] - ref[2:]).max() < 1e-8
        assert np.abs(res.q[i, -1, :2] - ref[:2]).max() / L < 1e-8


def test_angles_beyond_the_vectorised_range_fall_back_to_the_per_sample_integrator():
    sws = [paper_swimmer(magnetoviscous=m) for m in np.linspace(0.1, 0.4, 20)]
    batch = Swimmer.stack(sws)
    q0 = np.zeros((20, 4))
    q0[3, 2:] = 1.5 * _lanes.ANGLE_LIMIT  # sample 3: a swimmer that has turned 2e7 times
    q0[3, 3] += 0.4
    u = classic(B0, W)
    m = Dop853(rtol=1e-9, atol=1e-11)
    lock = simulate_batch(batch, u, (0, TP), q0, method=m, save_at=[0, TP])
    alone = simulate_batch(batch, u, (0, TP), q0,
                           method=Dop853(rtol=1e-9, atol=1e-11, lockstep=False), save_at=[0, TP])
    # sample 3's block was re-run sample by sample: bit-for-bit the per-sample results
    redone = np.nonzero(np.all(lock.q == alone.q, axis=(1, 2)))[0]
    assert 3 in redone and len(redone) >= 1
    # and every sample is right (the others to the tolerance)
    np.testing.assert_allclose(lock.q[:, -1, 2:] - q0[:, 2:], alone.q[:, -1, 2:] - q0[:, 2:],
                               rtol=0, atol=1e-7)


def test_a_failing_sample_is_named_and_its_block_mates_are_rescued():
    # a tight step limit that the easy samples meet on their own but not in a block with a
    # stiff one: the block is re-run per sample and only the stiff sample fails
    mns = [0.05] * 10 + [3.0] + [0.05] * 5
    sws = [paper_swimmer(magnetoviscous=m) for m in mns]
    u = classic(B0, W)
    single = [simulate_batch(Swimmer.stack([s, s]), u, (0, TP), np.zeros(4),
                             method=Dop853(rtol=1e-10, atol=1e-12, lockstep=False)).stats[0, 2]
              for s in (sws[0], sws[10])]
    assert single[0] < single[1]
    limit = int(single[0]) + 2
    with pytest.raises(IntegrationError, match=r"1 of 16 samples failed \(first: index 10,"):
        simulate_batch(Swimmer.stack(sws), u, (0, TP), np.zeros(4),
                       method=Dop853(rtol=1e-10, atol=1e-12, max_steps=limit))


def test_bad_lockstep_flag():
    with pytest.raises(ValueError, match="lockstep must be True or False, got 'yes'"):
        Dop853(lockstep="yes")


def test_many_blocks_over_threads_agree_with_per_sample_runs():
    """200 samples (13 blocks, shuffled over the threads): every sample lands where the
    per-sample integrator puts it, to the tolerance; and the run is deterministic."""
    rng = np.random.default_rng(5)
    mns = rng.uniform(0.03, 0.6, 200)
    ratios = rng.uniform(0.5, 3.0, 200)
    batch = Swimmer.stack([paper_swimmer(magnetoviscous=m, magnetization_ratio=r)
                           for m, r in zip(mns, ratios, strict=True)])
    q0 = np.concatenate([np.zeros((200, 2)), rng.uniform(-1, 1, (200, 2))], axis=1)
    u = classic(B0, W)
    m = Dop853(rtol=1e-10, atol=1e-12)
    a = simulate_batch(batch, u, (0, 2 * TP), q0, method=m, save_at=[0, TP, 2 * TP])
    b = simulate_batch(batch, u, (0, 2 * TP), q0, method=Dop853(rtol=1e-10, atol=1e-12,
                                                                 lockstep=False),
                       save_at=[0, TP, 2 * TP])
    np.testing.assert_allclose(a.q[:, :, 2:], b.q[:, :, 2:], rtol=0, atol=2e-8)
    np.testing.assert_allclose(a.q[:, :, :2] / L, b.q[:, :, :2] / L, rtol=0, atol=2e-8)
    again = simulate_batch(batch, u, (0, 2 * TP), q0, method=m, save_at=[0, TP, 2 * TP])
    np.testing.assert_array_equal(again.q, a.q)


@pytest.mark.parametrize("method", [Dop853(rtol=1e-9, atol=1e-11),
                                    Dop853(rtol=1e-9, atol=1e-11, lockstep=False),
                                    Dopri5(rtol=1e-8, atol=1e-10), RK4(TP / 200)],
                         ids=["lockstep", "per-sample", "dopri5", "rk4"])
def test_progress_runs_in_chunks_with_the_same_results(method):
    rng = np.random.default_rng(2)
    B = 700  # 35 chunks of 16-sample blocks' multiples, the last partial
    batch = Swimmer.stack([paper_swimmer(magnetoviscous=m) for m in rng.uniform(0.05, 0.5, B)])
    u = classic(B0, W)
    calls = []
    a = simulate_batch(batch, u, (0, TP), np.zeros(4), method=method, save_at=[0, TP],
                       progress=lambda d, t: calls.append((d, t)))
    b = simulate_batch(batch, u, (0, TP), np.zeros(4), method=method, save_at=[0, TP])
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.stats, b.stats)
    assert calls[0] == (0, B) and calls[-1] == (B, B) and len(calls) > 10
    assert all(x[0] < y[0] for x, y in zip(calls, calls[1:], strict=False))
