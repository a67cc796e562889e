"""The (c1, c2) design sweep through ``sweeps.map``: same numbers as the in-process batch, and a
rerun on the store computes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from magswim.design import sweep_magnetizations


@pytest.mark.slow
@pytest.mark.parametrize("scheduler", ["serial", "processes"])
def test_design_sweep_on_a_store_equals_the_in_memory_sweep(tmp_path, scheduler):
    # 6 x 9 cells in lockstep tiles of 4 x 4; the chunks asked for (2, 5) are aligned with the
    # tiles (4, 8: four chunks), so every cell shares its block with the same cells as in the
    # in-memory sweep and the numbers are the same to rounding
    c1 = np.linspace(0.1, 0.5, 6)
    c2 = np.linspace(0.1, 0.6, 9)
    ref = sweep_magnetizations(c1, c2, periods=4, refine=False)
    seen = []
    got = sweep_magnetizations(c1, c2, periods=4, refine=False, store=tmp_path / "d",
                               scheduler=scheduler, max_workers=2, chunks={"c1": 2, "c2": 5},
                               progress=lambda d, t: seen.append(d))
    np.testing.assert_allclose(got.dx, ref.dx, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(got.residual, ref.residual, rtol=1e-9, atol=1e-15)
    assert seen[0] == 0 and seen[-1] == 54 and len(seen) == 5
    seen.clear()
    again = sweep_magnetizations(c1, c2, periods=4, refine=False, store=tmp_path / "d",
                                 scheduler="serial", chunks={"c1": 2, "c2": 5},
                                 progress=lambda d, t: seen.append(d))
    assert seen == [54]
    np.testing.assert_array_equal(again.dx, got.dx)
    # a bad ratio fails before touching the finished store
    with pytest.raises(ValueError, match=r"max_ratio must be >= 1, got 0.9"):
        sweep_magnetizations(c1, c2, periods=4, max_ratio=0.9, store=tmp_path / "d")
    np.testing.assert_array_equal(
        sweep_magnetizations(c1, c2, periods=4, refine=False, store=tmp_path / "d",
                             scheduler="serial", chunks={"c1": 2, "c2": 5}).dx, got.dx)


def test_stability_map_through_sweeps(tmp_path):
    """A 2-D (Mn_1, c2/c1) map of multipliers, stored; c2/c1 = 0 is neutral (multiplier 1)."""
    from magswim import sweeps
    from magswim.analysis import multiplier_cells

    ds = sweeps.map(multiplier_cells, {"magnetoviscous": [0.05, 0.2],
                                       "magnetization_ratio": [0.0, 1.0, 2.0]},
                    static={"transient_periods": 100}, store=tmp_path / "stab.npz",
                    backend="npz", scheduler="serial")
    rho = np.asarray(ds["spectral_radius"])
    assert rho.shape == (2, 3)
    np.testing.assert_allclose(rho[:, 0], 1.0, atol=1e-6)
    assert np.all(np.asarray(ds["following"])[:, 1:])
    assert not np.any(np.asarray(ds["following"])[:, 0])
    assert np.asarray(ds["abs_mu"]).shape == (2, 3, 2)


def test_stability_map_of_nonlocal_swimmers_through_sweeps(tmp_path):
    """multiplier_cells with hydro='sbt' (the design sweep's nonlocal swimmers, one after
    another) through a stored sweep: c2/c1 = 0 stays neutral (a free link), and the leading
    multiplier is the contraction that a simulation measures: a small kick off the periodic
    orbit shrinks by |mu_1| per period (the second multiplier is ~1000 times smaller)."""
    from magswim import sweeps
    from magswim.analysis import floquet, multiplier_cells, slender_group_swimmers
    from magswim.fields import classic
    from magswim.simulate import Dop853, simulate

    ds = sweeps.map(multiplier_cells, {"magnetoviscous": [0.1, 0.3],
                                       "magnetization_ratio": [0.0, 2.0]},
                    static={"transient_periods": 100, "hydro": "sbt", "wall_gap": 1.0},
                    store=tmp_path / "sbt.npz", backend="npz", scheduler="serial")
    rho = np.asarray(ds["spectral_radius"])
    assert rho.shape == (2, 2)
    np.testing.assert_allclose(rho[:, 0], 1.0, atol=1e-6)
    assert np.all(np.asarray(ds["following"])[:, 1])
    # the simulated contraction near the orbit of (Mn_1, c2/c1) = (0.1, 2)
    sw = slender_group_swimmers([0.1], [0.2], wall_gap=1.0)[0]
    u = classic(1.0, 1.0)
    orbit = floquet(sw, u, harmonics=False)
    T = 2 * np.pi
    q0 = np.concatenate([[0.0, 0.0], orbit.theta + 1e-4])
    tr = simulate(sw, u, (0, 3 * T), q0, method=Dop853(rtol=1e-12, atol=1e-14),
                  save_at=T * np.arange(4))
    dev = [np.abs(tr.q[k, 2:] - orbit.theta - 2 * np.pi * k * orbit.winding).max()
           for k in range(4)]
    measured = dev[3] / dev[2]
    assert measured == pytest.approx(rho[0, 1], rel=1e-5), (measured, rho[0, 1])
    with pytest.raises(ValueError, match="wall_gap is for hydro='sbt'"):
        multiplier_cells(0.1, 2.0, cargo_radius=0.1, wall_gap=1.0)


@pytest.mark.slow
def test_multiplier_cells_of_rft_swimmers_with_a_cargo():
    """The stability map's cells with a Stokes sphere under RFT (analysis.groups): the leading
    multiplier equals central differences of an independent model's period map
    (tests/design/_rft_cargo.py) at the tail and the head; a vanishing sphere gives the
    cargo-free RFT batch's multipliers; a tail sphere of 0.1 L_1 weakens the contraction."""
    from magswim.analysis import multiplier_cells

    from ..design import _rft_cargo as independent

    for a, end in ((0.1, "tail"), (0.05, "head")):
        r = multiplier_cells(np.array([0.25]), np.array([2.0]), cargo_radius=a, cargo_end=end)
        want = independent.leading_multiplier([0.25, 0.5], a, end)
        assert r["abs_mu"][0, 0] == pytest.approx(want, rel=1e-5), (a, end)
        assert r["converged"][0] and r["stable"][0]
    free = multiplier_cells(np.array([0.25, 0.1]), np.array([2.0, 2.0]))
    tiny = multiplier_cells(np.array([0.25, 0.1]), np.array([2.0, 2.0]), cargo_radius=1e-9)
    np.testing.assert_allclose(tiny["abs_mu"][:, 0], free["abs_mu"][:, 0], rtol=1e-5)
    big = multiplier_cells(np.array([0.25]), np.array([2.0]), cargo_radius=0.1)
    assert big["spectral_radius"][0] > 10 * free["spectral_radius"][0]
