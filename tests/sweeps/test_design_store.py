"""The (c1, c2) design sweep through ``sweeps.map``: same numbers as the in-process batch, and a
rerun on the store computes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from magswim.design import sweep_magnetizations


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
