"""The stability map over (Mn_1, c2/c1) (design.stability_map, magswim design stability)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from magswim.design import StabilityMap, stability_map


def test_equal_links_step_out_like_a_rigid_rod():
    """Closed form. Two equal, equally magnetised links stay straight and turn as one rod of
    length 2 L: rotational drag xi_n (2L)^3 / 12 = (2/3) xi_n L^3 about its centre, moment 2 m.
    Its lag psi behind a field turning at omega obeys psi' = omega - 3 Mn_1 omega sin(psi), so
    it follows (a stable fixed point) exactly while Mn_1 > 1/3, and then the orbit's
    multiplier is exp(-2 pi sqrt(9 Mn_1^2 - 1)) per period."""
    mn = np.array([0.25, 0.3, 0.32, 0.345, 0.36, 0.5])
    m = stability_map(mn, [1.0], field="rotating")
    np.testing.assert_array_equal(m.following[:, 0], mn > 1 / 3)
    assert m.step_out()[0] == 0.345
    near = mn > 1 / 3
    want = np.exp(-2 * math.pi * np.sqrt(9 * mn[near] ** 2 - 1))
    np.testing.assert_allclose(m.spectral_radius[near, 0], want, rtol=1e-5)
    assert np.all(m.converged[near, 0])


def test_cells_equal_a_single_floquet_and_the_classic_field_always_follows():
    """Two methods: the map's batched cells against analysis.floquet of each swimmer alone;
    the paper's field (1, sin t) does not turn, so every orbit found follows it."""
    from magswim.analysis import floquet
    from magswim.fields import classic
    from magswim.model import Swimmer

    mn, ratio = np.array([0.05, 0.2, 0.8]), np.array([0.5, 2.0])
    m = stability_map(mn, ratio)
    assert m.following.all() and m.field == "classic" and m.hydro == "rft"
    for i, j in ((0, 1), (1, 0), (2, 1)):
        sw = Swimmer.from_groups(magnetoviscous_t=[mn[i], ratio[j] * mn[i]])
        one = floquet(sw, classic(1.0, 1.0), transient_periods=200, harmonics=False)
        assert m.spectral_radius[i, j] == pytest.approx(one.spectral_radius, rel=1e-6)
    # a larger magneto-viscous number (stronger magnet) relaxes faster
    assert np.all(np.diff(m.spectral_radius, axis=0) < 0)
    d = m.to_dict()
    assert d["field"] == "classic" and np.shape(d["abs_mu"]) == (3, 2, 2)


def test_stored_map_equals_the_in_memory_one_and_carries_its_model(tmp_path):
    mn, ratio = np.array([0.1, 0.4, 1.0]), np.array([1.5, 3.0])
    kw = {"field": "rotating", "cargo_radius": 0.05, "cargo_end": "head"}
    mem = stability_map(mn, ratio, **kw)
    seen = []
    st = stability_map(mn, ratio, store=tmp_path / "m.npz", scheduler="serial", chunks=1,
                       progress=lambda d, t: seen.append((d, t)), **kw)
    for k in ("spectral_radius", "abs_mu", "converged", "stable", "following"):
        np.testing.assert_array_equal(getattr(st, k), getattr(mem, k), err_msg=k)
    assert seen[-1] == (6, 6)
    assert st.info["cargo_radius_L"] == 0.05 and st.info["cargo_end"] == "head"
    # the cargo enters the cells: their multipliers differ from the free swimmers' by far more
    # than the integration error
    free = stability_map(mn, ratio, field="rotating")
    both = mem.following & free.following
    assert np.any(both)
    assert np.max(np.abs(np.log(mem.spectral_radius[both] / free.spectral_radius[both]))) > 1


@pytest.mark.parametrize("kwargs, words", [
    ({"magnetoviscous": [0.1, -0.2]}, "magnetoviscous must be > 0"),
    ({"magnetoviscous": [0.1, 0.1]}, "magnetoviscous must not repeat"),
    ({"magnetization_ratio": [[1.0]]}, "magnetization_ratio must be a non-empty 1-D array"),
    ({"field": "square"}, "field must be one of"),
    ({"transient_periods": 0}, "transient_periods must be"),
    ({"drag_ratio": 0.0}, "drag_ratio must be > 0"),
    ({"wall_gap": 1.0}, "wall_gap is for hydro='sbt'"),
    ({"hydro": "sbt", "cargo_radius": 0.1, "wall_gap": 0.15}, "wall_gap must be >= 2"),
    ({"progress": 3}, "progress must be callable"),
])
def test_bad_input_is_refused_in_one_line(kwargs, words, tmp_path):
    store = tmp_path / "never"
    with pytest.raises(ValueError, match=words):
        stability_map(store=store, scheduler="serial", **kwargs)
    assert not store.exists()


def test_cli_equals_the_python_api(tmp_path):
    from magswim.cli import main

    args = ["design", "stability", "--field", "rotating", "--mn-min", "0.1", "--mn-max", "1",
            "--n-mn", "3", "--ratio-min", "1", "--ratio-max", "2", "--n-ratio", "2"]
    r = CliRunner().invoke(main, [*args, "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "stability_map.png").stat().st_size > 0
    d = json.loads((tmp_path / "stability_map.json").read_text())
    want = stability_map(np.geomspace(0.1, 1, 3), np.linspace(1, 2, 2), field="rotating")
    np.testing.assert_allclose(d["spectral_radius"], want.spectral_radius, rtol=1e-12)
    assert d["following"] == want.following.tolist()
    assert f"{int(want.following.sum())} of 6 cells follow the rotating field" in r.output
    for bad, words in ((["--mn-min", "0"], "--mn-min must be in (0, 1000]"),
                       (["--mn-min", "1", "--mn-max", "0.5"], "--mn-max must be in (1, 1000]"),
                       (["--n-ratio", "1"], "--n-ratio must be in [2, 400]"),
                       (["--wall-gap", "1"], "--wall-gap needs --hydro sbt"),
                       (["--cargo-radius", "20"], "--cargo-radius must be in (0, 10]")):
        b = CliRunner().invoke(main, ["design", "stability", *bad, "--out",
                                      str(tmp_path / "x")])
        assert b.exit_code == 2 and words in b.output, b.output
        assert not (tmp_path / "x").exists()


def test_plot_greys_the_cells_that_do_not_follow():
    from magswim.plotting.analysis import plot_stability_map

    m = stability_map(np.array([0.1, 0.5]), np.array([1.0, 2.0]), field="rotating")
    assert isinstance(m, StabilityMap) and (~m.following).any() and m.following.any()
    fig = plot_stability_map(m, mark=(0.1, 2.0, "paper"))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels[0].startswith("does not follow the field") and "paper" in labels
    assert fig.axes[0].get_xscale() == "log"


def test_nonlocal_map_marks_folding_cells_without_an_orbit():
    """Slender-body links one link length above a wall: a weak magnet steps out of the rotating
    field and folds its links beyond the two-link table; that cell has no orbit (not converged,
    NaN), the map goes on, and the strong magnet's cell follows."""
    m = stability_map([0.02, 0.4], [2.0], field="rotating", hydro="sbt", wall_gap=1.0)
    assert m.converged.tolist() == [[False], [True]] and m.following.tolist() == [[False], [True]]
    assert np.isnan(m.spectral_radius[0, 0]) and 0 < m.spectral_radius[1, 0] < 1
    assert m.info["wall_gap_L"] == 1.0 and m.hydro == "sbt"
