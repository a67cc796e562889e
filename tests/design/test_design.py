"""Magnetisation sweep, frequency / amplitude response and selectivity (paper sec. IV-D and the
conclusions' "selectively respond to specific frequencies")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magswim.design import (
    amplitude_response,
    feasible,
    frequency_response,
    magnetization_cells,
    refine_optimum,
    rotating,
    selectivity,
    steady_displacement,
    sweep_magnetizations,
)
from magswim.model import Swimmer
from magswim.presets import PAPER, paper_swimmer


@pytest.fixture(scope="module")
def small_sweep():
    c = np.linspace(0.05, 0.6, 8)
    return sweep_magnetizations(c, c, periods=20)


def test_sweep_optimum_sits_on_the_ratio_constraint(small_sweep):
    s = small_sweep
    assert s.dx.shape == (8, 8) and np.all(np.isfinite(s.dx))
    assert np.nanmax(s.residual) < 1e-3  # transients have settled after 20 periods
    o = s.optimum
    assert o is not None and o.success
    # |dx| grows with c2/c1 (the paper: "arbitrarily large c2/c1 is not feasible"), so the
    # constrained optimum is on c2/c1 = 2
    # exchange-symmetric partners tie; the grid's pick is in the paper's labelling
    assert abs(s.best_grid.c2) >= abs(s.best_grid.c1)
    assert o.on_constraint and o.ratio == pytest.approx(2.0, rel=1e-4)
    assert abs(o.dx) >= abs(s.best_grid.dx) - 1e-6
    assert 0.15 < o.c1 < 0.35 and 0.16 < abs(o.dx) < 0.19
    # the paper's swimmer (Mn_1 ~ 0.1) swims, but less than the optimum
    assert 0.08 < abs(s.paper["dx"]) < abs(o.dx)
    assert not np.any(s.feasible & (s.c2[None, :] > 2.0001 * s.c1[:, None]))


def test_transient_estimate_matches_the_exact_steady_state(small_sweep):
    s = small_sweep
    i, j = 4, 6
    exact = steady_displacement(s.c1[i], s.c2[j])
    assert s.dx[i, j] == pytest.approx(exact[0], rel=1e-4, abs=1e-7)


def test_link_exchange_and_sign_symmetries():
    """Swapping the links reverses the swimmer (same |dx|); flipping every moment is the field
    turned by pi (dx -> -dx)."""
    c1 = np.array([0.1, 0.3, 0.2])
    c2 = np.array([0.2, 0.15, 0.5])
    d = steady_displacement(c1, c2)
    d_swap = steady_displacement(c2, c1)
    d_neg = steady_displacement(-c1, -c2)
    np.testing.assert_allclose(np.abs(d_swap[:, 0]), np.abs(d[:, 0]), rtol=1e-6)
    np.testing.assert_allclose(d_neg, -d, rtol=1e-6, atol=1e-10)
    # equal links: no net motion
    np.testing.assert_allclose(steady_displacement([0.3], [0.3]), 0.0, atol=1e-9)


def test_cells_are_vectorised_over_any_shape():
    g1, g2 = np.meshgrid([0.1, 0.2], [0.2, 0.4, 0.6], indexing="ij")
    out = magnetization_cells(g1, g2, periods=3)
    assert out["dx"].shape == (2, 3)
    one = magnetization_cells(np.array([0.2]), np.array([0.6]), periods=3)
    # a grid's cells share lockstep tiles (steps accepted when all 16 pass the error test), a
    # lone cell runs on its own: equal at the tolerance's level (rtol 1e-6), not to rounding
    assert one["dx"][0] == pytest.approx(out["dx"][1, 2], rel=1e-5)
    assert one["dx"][0] != out["dx"][1, 2]


def test_grid_cells_in_lockstep_tiles_agree_with_cells_on_their_own():
    # 7 x 6 cells: four 4 x 4 tiles, three of them partial (padded with copies); every cell
    # within the tolerance of the same cell integrated alone, and of a tight reference
    c1 = np.linspace(0.05, 0.9, 7)
    c2 = np.linspace(0.1, 0.8, 6)
    g1, g2 = np.meshgrid(c1, c2, indexing="ij")
    grid = magnetization_cells(g1, g2, periods=4)
    alone = magnetization_cells(g1.ravel(), g2.ravel(), periods=4)
    tight = magnetization_cells(g1.ravel(), g2.ravel(), periods=4, rtol=1e-11, atol=1e-14)
    scale = np.abs(tight["dx"]).max()
    assert np.abs(grid["dx"].ravel() - tight["dx"]).max() < 1e-5 * scale
    assert np.abs(alone["dx"] - tight["dx"]).max() < 1e-5 * scale
    np.testing.assert_allclose(grid["efficiency"].ravel(), tight["efficiency"], rtol=1e-4)


def test_tiles_are_whole_blocks_and_chunks_follow_them():
    from magswim.design.magnetization import TILE, tile_chunks, tile_order
    from magswim.simulate import Dop853

    order, first = tile_order((6, 5))
    lanes = Dop853.LANES
    assert TILE * TILE == lanes and order.size == 4 * lanes  # tiles 4x4, 4x1, 2x4, 2x1
    np.testing.assert_array_equal(order[first], np.arange(30))  # every cell once, in place
    i, j = np.unravel_index(order, (6, 5))
    for blk in range(4):
        sl = slice(blk * lanes, (blk + 1) * lanes)
        assert np.ptp(i[sl] // TILE) == 0 and np.ptp(j[sl] // TILE) == 0  # one tile a block
    assert tile_chunks({"c1": 2, "c2": 5}, (9, 9)) == {"c1": 4, "c2": 8}
    assert tile_chunks(3, (9, 9)) == {"c1": 4, "c2": 4}
    assert tile_chunks(None, (50, 50), max_workers=2) == {"c1": 8, "c2": 50}
    assert tile_chunks({"c1": 0}, (9, 9)) == {"c1": 0}  # refused by sweeps.map, in its words


def test_feasible_set():
    assert feasible(1.0, 2.0, 2.0) and feasible(2.0, 1.0, 2.0)
    assert not feasible(1.0, 2.5, 2.0) and not feasible(1.0, -1.0, 2.0)
    assert feasible(1.0, 100.0, None)


def test_sweep_bad_input():
    with pytest.raises(ValueError, match=r"max_ratio must be >= 1, got 0.5"):
        sweep_magnetizations([0.1, 0.2], [0.1, 0.2], max_ratio=0.5)
    with pytest.raises(ValueError, match=r"c1 must be a non-empty 1-D array"):
        sweep_magnetizations([], [0.1])
    with pytest.raises(ValueError, match=r"no grid cell satisfies the ratio constraint"):
        sweep_magnetizations([0.1], [0.5, 0.6])
    with pytest.raises(ValueError, match=r"periods must be >= 2"):
        sweep_magnetizations([0.1], [0.1], periods=1)
    with pytest.raises(ValueError, match=r"refine_optimum needs c1, c2 > 0"):
        refine_optimum(-0.1, 0.2)


def test_dimensionless_scaling_of_the_response():
    """The dynamics depend on B0 and omega only through Mn ~ B0 / omega: doubling both leaves
    the per-cycle displacement unchanged and doubles the speed."""
    sw = paper_swimmer()
    w = 2 * np.pi * np.array([0.5, 1.0, 2.0])
    r1 = frequency_response(sw, w, b0=PAPER.b0, refine=False, transient_periods=60)
    r2 = frequency_response(sw, 2 * w, b0=2 * PAPER.b0, refine=False, transient_periods=60)
    np.testing.assert_allclose(r2.displacement, r1.displacement, rtol=1e-6, atol=1e-15)
    np.testing.assert_allclose(r2.speed, 2 * r1.speed, rtol=1e-6)
    a = amplitude_response(sw, [PAPER.b0], omega=2 * np.pi, refine=False, transient_periods=60)
    assert a.speed[0] == pytest.approx(r1.speed[1], rel=1e-6)


def test_paper_swimmer_frequency_response():
    sw = paper_swimmer()
    r = frequency_response(sw, 2 * np.pi * np.geomspace(0.25, 8, 11), b0=PAPER.b0)
    assert np.all(r.following) and r.step_out is None
    # speed-maximising frequency near the paper's 1 Hz; the speed halves a few Hz above it
    assert 0.6 < r.best / (2 * np.pi) < 1.5
    assert r.best_speed >= np.nanmax(r.speed) - 1e-15
    assert r.cutoff is not None and r.cutoff > r.best
    assert r.to_dict()["step_out"] is None


def test_rotating_field_step_out_frequency():
    """Equal links in a rotating field step out at Mn = 1/3, i.e. omega = 3 mu B / (xi_n L^3)."""
    sw = Swimmer.from_groups(magnetoviscous_t=[1.0, 1.0])  # Mn = 1 at omega = 1, B0 = 1
    w = np.array([1.0, 2.0, 2.8, 3.2, 4.0, 5.0])
    r = frequency_response(sw, w, b0=1.0, field_factory=rotating, refine=False)
    assert r.step_out is not None and 2.8 <= r.step_out <= 3.2
    assert np.all(r.following[:3]) and not np.any(r.following[4:])


def test_selectivity_between_two_magnetisations():
    """A weakly and a strongly magnetised swimmer (h ratio 4): at high Mn the strong one
    follows the field quasi-statically and barely swims, so a field exists that moves the weak
    one much faster than the strong one, and the reverse."""
    a = paper_swimmer(magnetoviscous=0.1)
    b = paper_swimmer(magnetoviscous=0.4)
    sel = selectivity(a, b, 2 * np.pi * np.geomspace(0.3, 10, 6), [1e-3, 3e-3, 1e-2],
                      transient_periods=80)
    assert sel.speed_a.shape == (6, 3)
    assert sel.best and sel.best["ratio"] > 1.5
    assert sel.reverse and sel.reverse["ratio"] > 1.5
    assert sel.best["speed_a"] >= sel.min_speed
    assert math.isfinite(sel.to_dict()["best"]["ratio"])


def test_response_bad_input():
    sw = paper_swimmer()
    with pytest.raises(ValueError, match=r"omegas must be > 0"):
        frequency_response(sw, [0.0, 1.0], b0=1e-3)
    with pytest.raises(ValueError, match=r"b0 must be > 0"):
        frequency_response(sw, [1.0, 2.0], b0=0.0)
    with pytest.raises(ValueError, match=r"omegas must be a non-empty 1-D array"):
        frequency_response(sw, [], b0=1e-3)
    with pytest.raises(ValueError, match=r"min_fraction must be in \(0, 1\]"):
        selectivity(sw, sw, [1.0], [1e-3], min_fraction=0.0)


def test_cells_efficiency_equals_the_analysis_of_a_simulated_cycle():
    """The sweep's Lighthill efficiency (states on the saved grid of the last period) against
    :func:`magswim.analysis.efficiency` of a separate ``simulate`` run (dense output, another
    tolerance): two routes to the same number."""
    from magswim.analysis import efficiency
    from magswim.design.magnetization import magnetization_cells
    from magswim.fields import classic
    from magswim.model import Swimmer
    from magswim.simulate import Dop853, simulate

    c1, c2 = np.array([0.3, 0.1]), np.array([0.6, 0.45])
    cells = magnetization_cells(c1, c2, rtol=1e-10, atol=1e-12)
    for i in range(2):
        sw = Swimmer.from_groups(magnetoviscous_t=np.array([c1[i], c2[i]]), drag_ratio=0.5)
        tr = simulate(sw, classic(1.0, 1.0), (0, 20 * 2 * np.pi), np.zeros(4),
                      method=Dop853(rtol=1e-11, atol=1e-13))
        e = efficiency(tr)
        assert cells["efficiency"][i] == pytest.approx(e.lighthill_efficiency, rel=1e-7)
        assert cells["dx"][i] == pytest.approx(e.displacement[0] / sw.lengths[0], rel=1e-7)


def test_sweep_by_efficiency_picks_the_most_efficient_feasible_cell():
    from magswim.design import sweep_magnetizations

    g = np.linspace(0.05, 1.0, 9)
    res = sweep_magnetizations(g, g, objective="efficiency", refine=False)
    eff = np.where(res.feasible, res.efficiency, -np.inf)
    i = int(np.argmin(np.abs(g - res.best_grid.c1)))
    j = int(np.argmin(np.abs(g - res.best_grid.c2)))
    # the best value; of an exchange-symmetric pair (same efficiency) the paper's labelling
    assert eff[i, j] == pytest.approx(eff.max(), rel=1e-6) and res.best_grid.c2 >= res.best_grid.c1
    assert res.objective == "efficiency" and res.optimum is None
    by_speed = sweep_magnetizations(g, g, refine=False)
    assert np.array_equal(by_speed.efficiency, res.efficiency)  # one computation, two choices
    assert abs(by_speed.best_grid.dx) >= abs(res.best_grid.dx)
    with pytest.raises(ValueError, match="objective"):
        sweep_magnetizations(g, g, objective="fastest")


def test_cli_design_sweep_by_efficiency(tmp_path):
    import json

    from click.testing import CliRunner

    from magswim.cli import main

    r = CliRunner().invoke(main, ["design", "sweep", "--n", "5", "--periods", "6",
                                  "--objective", "efficiency", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "design_sweep.json").read_text())
    assert d["objective"] == "efficiency" and d["optimum"] is None
    bad = CliRunner().invoke(main, ["design", "sweep", "--objective", "fastest"])
    assert bad.exit_code == 2 and "--objective" in bad.output


def test_nonlocal_cells_are_in_their_own_normalisation_and_match_the_steady_state():
    """The "sbt" sweep: each cell's swimmer has the magneto-viscous numbers (c1, c2) in units
    of its own slender-body normal drag (Swimmer.groups), its transient estimate approaches
    the exact steady state (Newton on the stroboscopic map by central differences), and its
    efficiency is that of analysis.efficiency on a separate simulate run."""
    from magswim.analysis import efficiency, slender_group_swimmers
    from magswim.fields import classic
    from magswim.simulate import Dop853, simulate

    c1, c2 = np.array([0.3, 0.2]), np.array([0.6, 0.25])
    for sw, a, b in zip(slender_group_swimmers(c1, c2), c1, c2, strict=True):
        assert not sw.is_local
        np.testing.assert_allclose(sw.groups(1.0, 1.0).magnetoviscous_t, [a, b], rtol=1e-12)
    cells = magnetization_cells(c1, c2, periods=30, rtol=1e-10, atol=1e-12, hydro="sbt")
    exact = steady_displacement(c1, c2, hydro="sbt")
    np.testing.assert_allclose(cells["dx"], exact[:, 0], rtol=1e-4)
    assert np.all(cells["residual"] < 1e-4)
    rft = magnetization_cells(c1, c2, periods=30, rtol=1e-10, atol=1e-12)
    assert np.all(np.abs(cells["dx"]) < 0.8 * np.abs(rft["dx"]))  # the links' interaction
    sw = slender_group_swimmers(c1[:1], c2[:1])[0]
    tr = simulate(sw, classic(1.0, 1.0), (0, 30 * 2 * np.pi), np.zeros(4),
                  method=Dop853(rtol=1e-11, atol=1e-13))
    assert cells["efficiency"][0] == pytest.approx(efficiency(tr).lighthill_efficiency,
                                                   rel=1e-6)


def test_cli_design_sweep_with_nonlocal_hydrodynamics(tmp_path):
    import json

    from click.testing import CliRunner

    from magswim.cli import main

    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--periods", "5", "--hydro",
                                  "sbt", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "design_sweep.json").read_text())
    g = np.linspace(0.02, 1.0, 3)
    want = sweep_magnetizations(g, g, periods=5, hydro="sbt")
    assert d["hydro"] == "sbt"
    np.testing.assert_allclose(d["dx"], want.dx, rtol=1e-12)
    bad = CliRunner().invoke(main, ["design", "sweep", "--hydro", "bem"])
    assert bad.exit_code == 2 and "--hydro" in bad.output
    for args, words in ((["--wall-gap", "0.1"], "--wall-gap needs --hydro sbt"),
                        (["--hydro", "sbt", "--wall-gap", "0.01"], "--wall-gap must be")):
        bad = CliRunner().invoke(main, ["design", "sweep", *args, "--out", str(tmp_path / "x")])
        assert bad.exit_code == 2 and words in bad.output, bad.output
        assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="hydro must be one of"):
        sweep_magnetizations(g, g, hydro="bem")


def test_nonlocal_sweep_above_a_wall():
    """Equal links cannot swim above a wall either (the exchange symmetry survives a wall
    parallel to the plane); a far wall (gap 40 L, the image flow decaying like gap^-3) changes
    nothing within 1e-3; at the paper's magnetisation a wall two link radii below (0.1 L) takes
    about 38 % off, as the SI comparison of the report finds for the same swimmer through
    another path (analysis.hydro_compare, simulate in SI units); a stronger swimmer gains."""
    from magswim.design import paper_choice

    assert np.abs(steady_displacement(0.1, 0.1, hydro="sbt", wall_gap=0.1)).max() < 1e-9
    pc = paper_choice()
    ratio = (steady_displacement(*pc, hydro="sbt", wall_gap=0.1)[0]
             / steady_displacement(*pc, hydro="sbt")[0])
    assert 0.55 < ratio < 0.7
    free = steady_displacement(0.25, 0.5, hydro="sbt")[0]
    far = steady_displacement(0.25, 0.5, hydro="sbt", wall_gap=40.0)[0]
    assert far == pytest.approx(free, rel=1e-3)
    assert abs(steady_displacement(0.25, 0.5, hydro="sbt", wall_gap=0.1)[0]) > abs(free)
    with pytest.raises(ValueError, match="wall_gap is for hydro='sbt'"):
        sweep_magnetizations([0.1, 0.2], [0.1, 0.2], wall_gap=0.1)
    with pytest.raises(ValueError, match="wall_gap must be > 0.05"):
        steady_displacement(0.1, 0.2, hydro="sbt", wall_gap=0.01)


@pytest.mark.slow
def test_nonlocal_cells_with_a_cargo():
    """The "sbt" sweep with a spherical cargo (in L_1, interacting with the links): as the
    sphere shrinks the cells approach the cargo-free ones, the gap closing like the radius
    squared while the sphere is smaller than the links' radius (0.05 L): touching the link's
    end it sits in the flow that moves with the link, the relative velocity at its centre ~ a
    times the shear there, so its force ~ mu a^2 (not Stokes's 6 pi mu a of a free sphere);
    at the tail (link 2, the strong one) a cargo slows the swimmer, more the larger it is, and
    reverses it near a = 0.2; at the head (the weak link's free end) a small one speeds it up
    (extra drag there lowers link 1's effective magneto-viscous number: the ratio c2/c1 goes
    past the fabrication limit towards the faster unconstrained optimum), a large one slows it.
    RFT with a Stokes sphere on the same links (another hydrodynamic description, no
    interaction) shows the same signs. The transient estimate approaches the exact steady state
    (Newton on the stroboscopic map), and the efficiency is that of analysis.efficiency on a
    separate simulate run."""
    from magswim.analysis import efficiency, slender_group_swimmers
    from magswim.fields import classic
    from magswim.hydro import RFT, Cargo
    from magswim.simulate import Dop853, simulate

    c1, c2 = np.array([0.25]), np.array([0.5])
    kw = {"periods": 30, "rtol": 1e-10, "atol": 1e-12, "hydro": "sbt"}
    free = magnetization_cells(c1, c2, **kw)["dx"][0]
    dx = {a: magnetization_cells(c1, c2, cargo_radius=a, **kw)["dx"][0]
          for a in (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)}
    gaps = [free - dx[a] for a in (0.005, 0.01, 0.02)]
    assert all(g > 0 for g in gaps)
    assert 3.2 < gaps[1] / gaps[0] < 5.0 and 3.2 < gaps[2] / gaps[1] < 5.0, gaps  # 2^2
    assert free > dx[0.02] > dx[0.05] > dx[0.1] > 0 > dx[0.2]
    head = {a: magnetization_cells(c1, c2, cargo_radius=a, cargo_end="head", **kw)["dx"][0]
            for a in (0.05, 0.2)}
    assert head[0.05] > 1.05 * free and 0 < head[0.2] < free
    sb = slender_group_swimmers(c1, c2)[0]
    rft = sb.replace(hydrodynamics=RFT(float(sb.xi_t[0]), float(sb.xi_n[0])))
    T = 2 * np.pi

    def rft_dx(a, end):
        s = rft if a is None else rft.replace(cargo=Cargo(a, 1.0, end))
        tr = simulate(s, classic(1.0, 1.0), (0, 30 * T), np.zeros(4),
                      method=Dop853(rtol=1e-9, atol=1e-12), save_at=[29 * T, 30 * T])
        return tr.q[-1, 0] - tr.q[-2, 0]

    r_free = rft_dx(None, "tail")
    assert r_free > rft_dx(0.1, "tail") > 0 > rft_dx(0.2, "tail")
    assert rft_dx(0.05, "head") > 1.05 * r_free and 0 < rft_dx(0.2, "head") < r_free
    cells = magnetization_cells(c1, c2, cargo_radius=0.1, **kw)
    exact = steady_displacement(c1, c2, hydro="sbt", cargo_radius=0.1)
    np.testing.assert_allclose(cells["dx"], exact[:, 0], rtol=1e-4)
    sw = slender_group_swimmers(c1, c2, cargo_radius=0.1)[0]
    assert sw.cargo is not None and sw.cargo.radius == 0.1 and sw.cargo.end == "tail"
    tr = simulate(sw, classic(1.0, 1.0), (0, 30 * 2 * np.pi), np.zeros(4),
                  method=Dop853(rtol=1e-11, atol=1e-13))
    assert cells["efficiency"][0] == pytest.approx(efficiency(tr).lighthill_efficiency,
                                                   rel=1e-6)
    # refused in one line, before any work
    for kwargs, words in (({"cargo_radius": 0.1, "wall_gap": 1.0}, "wall_gap is for hydro='sbt'"),
                          ({"hydro": "sbt", "cargo_radius": 0.0}, "cargo_radius must be > 0"),
                          ({"hydro": "sbt", "cargo_radius": 11.0}, "cargo_radius must be"),
                          ({"hydro": "sbt", "cargo_radius": 0.1, "cargo_end": "middle"},
                           "cargo_end must be one of"),
                          ({"hydro": "sbt", "cargo_radius": 0.1, "wall_gap": 0.15},
                           "wall_gap must be >= 2 cargo_radius = 0.2")):
        with pytest.raises(ValueError, match=words):
            sweep_magnetizations([0.1, 0.2], [0.1, 0.2], **kwargs)


def test_rft_cells_with_a_cargo():
    """RFT cells carrying a Stokes sphere (the links' drag that of slender links L/a = 20 in
    the sphere's fluid, analysis.groups): the exact steady displacement equals an independent
    model (resistance assembled by quadrature from the kinematics, scipy's DOP853:
    tests/design/_rft_cargo.py) at the tail and the head; the transient cells approach it; as
    the sphere vanishes the cells become the cargo-free RFT batch, the loss growing linearly in
    the radius (a free Stokes sphere's drag 6 pi mu a, unlike the interacting sphere's a^2 of
    the "sbt" cells); a tail cargo slows the swimmer, more the larger it is."""
    from . import _rft_cargo as independent

    c1, c2 = np.array([0.25]), np.array([0.5])
    for a, end in ((0.1, "tail"), (0.05, "head")):
        want = independent.steady([0.25, 0.5], a, end)[0][0]
        exact = steady_displacement(c1, c2, cargo_radius=a, cargo_end=end)[0, 0]
        assert exact == pytest.approx(want, rel=1e-8, abs=1e-12), (a, end)
        cells = magnetization_cells(c1, c2, periods=30, rtol=1e-10, atol=1e-12, cargo_radius=a,
                                    cargo_end=end)
        assert cells["dx"][0] == pytest.approx(want, rel=1e-6), (a, end)
        assert cells["residual"][0] < 1e-8
    free = steady_displacement(0.25, 0.5)[0]
    gaps = [free - steady_displacement(0.25, 0.5, cargo_radius=a)[0] for a in (1e-3, 2e-3, 4e-3)]
    assert 1.98 < gaps[1] / gaps[0] < 2.02 and 1.98 < gaps[2] / gaps[1] < 2.02, gaps
    tiny = magnetization_cells(c1, c2, periods=30, rtol=1e-10, atol=1e-12, cargo_radius=1e-9)
    batch = magnetization_cells(c1, c2, periods=30, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(tiny["dx"], batch["dx"], rtol=1e-7)
    tail = [magnetization_cells(c1, c2, periods=30, cargo_radius=a)["dx"][0]
            for a in (0.02, 0.05, 0.1)]
    assert free > tail[0] > tail[1] > tail[2] > 0, tail
    # a sweep grid goes cell by cell (single swimmers), whatever its shape
    g = np.array([0.2, 0.4])
    sw = sweep_magnetizations(g, g, periods=6, refine=False, cargo_radius=0.1)
    one = magnetization_cells(np.array([0.2]), np.array([0.4]), periods=6, cargo_radius=0.1)
    assert sw.dx[0, 1] == pytest.approx(one["dx"][0], rel=1e-12)
    assert sw.info["cargo_radius_L"] == 0.1 and sw.hydro == "rft"


def test_cli_design_sweep_with_a_cargo(tmp_path):
    import json

    from click.testing import CliRunner

    from magswim.cli import main

    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--periods", "5", "--hydro",
                                  "sbt", "--cargo-radius", "0.1", "--cargo-end", "head",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "design_sweep.json").read_text())
    g = np.linspace(0.02, 1.0, 3)
    want = sweep_magnetizations(g, g, periods=5, hydro="sbt", cargo_radius=0.1,
                                cargo_end="head")
    np.testing.assert_allclose(d["dx"], want.dx, rtol=1e-12)
    assert d["info"]["cargo_radius_L"] == 0.1 and d["info"]["cargo_end"] == "head"
    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--periods", "5",
                                  "--cargo-radius", "0.1", "--out", str(tmp_path / "rft")])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "rft" / "design_sweep.json").read_text())
    want = sweep_magnetizations(g, g, periods=5, cargo_radius=0.1)
    np.testing.assert_allclose(d["dx"], want.dx, rtol=1e-12)
    assert d["hydro"] == "rft" and d["info"]["cargo_radius_L"] == 0.1
    for args, words in ((["--cargo-radius", "0.1", "--wall-gap", "1"],
                         "--wall-gap needs --hydro sbt"),
                        (["--cargo-radius", "-0.1"], "--cargo-radius must be"),
                        (["--hydro", "sbt", "--cargo-radius", "0"], "--cargo-radius must be"),
                        (["--hydro", "sbt", "--cargo-radius", "0.1", "--wall-gap", "0.15"],
                         "--wall-gap must be >= 2 x --cargo-radius = 0.2")):
        bad = CliRunner().invoke(main, ["design", "sweep", *args, "--out", str(tmp_path / "x")])
        assert bad.exit_code == 2 and words in bad.output, bad.output
        assert not (tmp_path / "x").exists()
