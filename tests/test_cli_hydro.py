"""The hydrodynamics on the command line and in configurations: ``magswim simulate --hydro
--wall-gap-mm --cargo-radius-mm``, ``[swimmer] hydrodynamics / wall_gap_mm / cargo_radius_mm``
and ``magswim hydro compare``; the CLI and the Python API give the same numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from magswim.cli import main
from magswim.config import load_config
from magswim.fields import classic
from magswim.hydro import Cargo, SlenderBody, Wall
from magswim.model import Swimmer
from magswim.presets import PAPER, paper_swimmer
from magswim.simulate import simulate


def _sbt(wall=None):
    b = paper_swimmer()
    return Swimmer(lengths=b.lengths, volumes=b.volumes, magnetization=b.magnetization,
                   m_t=b.m_t, m_n=b.m_n,
                   hydrodynamics=SlenderBody(PAPER.viscosity, PAPER.link_radius, wall=wall))


@pytest.mark.parametrize("args, wall", [(["--hydro", "sbt"], None),
                                        (["--hydro", "sbt", "--wall-gap-mm", "0.5"], 0.5e-3)])
def test_simulate_with_a_model_equals_the_python_api(tmp_path, args, wall):
    r = CliRunner().invoke(main, ["simulate", "--periods", "3", *args, "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    got = json.loads((tmp_path / "summary.json").read_text())["last_period_displacement_mm"]
    tr = simulate(_sbt(Wall(wall) if wall else None), classic(PAPER.b0, PAPER.omega), (0, 3.0),
                  np.zeros(4))
    assert np.allclose(got, tr.per_period_displacement()[-1] * 1e3, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("args, model", [([], None), (["--hydro", "sbt", "--cargo-end", "head"],
                                                     "sbt")])
def test_simulate_with_a_cargo_equals_the_python_api(tmp_path, args, model):
    r = CliRunner().invoke(main, ["simulate", "--periods", "3", "--cargo-radius-mm", "0.3",
                                  *args, "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    got = json.loads((tmp_path / "summary.json").read_text())["last_period_displacement_mm"]
    end = "head" if model else "tail"
    sw = (_sbt() if model else paper_swimmer()).replace(cargo=Cargo(0.3e-3, PAPER.viscosity,
                                                                    end))
    tr = simulate(sw, classic(PAPER.b0, PAPER.omega), (0, 3.0), np.zeros(4))
    assert np.allclose(got, tr.per_period_displacement()[-1] * 1e3, rtol=1e-9, atol=1e-12)
    # the test can fail: without the cargo the swimmer goes farther
    free = simulate(sw.replace(cargo=None), classic(PAPER.b0, PAPER.omega), (0, 3.0),
                    np.zeros(4))
    assert np.hypot(*free.per_period_displacement()[-1]) * 1e3 > 1.1 * np.hypot(*got)


def test_config_keys_build_the_model():
    run = load_config(None, swimmer__hydrodynamics="sbt", swimmer__wall_gap_mm=2.0).resolve_run()
    m = run.swimmer.hydrodynamics
    assert isinstance(m, SlenderBody) and m.wall == Wall(2e-3)
    rft_wall = load_config(None, swimmer__wall_gap_mm=2.0).resolve_run().swimmer
    assert rft_wall.is_local and rft_wall.hydrodynamics.wall == Wall(2e-3)
    # the wall-corrected RFT coefficients (Katz, Blake & Paveri-Fontana) of a = 0.25 mm
    assert rft_wall.xi_n[0] == pytest.approx(4 * np.pi * PAPER.viscosity / np.log(2 * 8.0))
    towing = load_config(None, swimmer__cargo_radius_mm=0.4, swimmer__wall_gap_mm=2.0,
                         swimmer__cargo_end="head").resolve_run().swimmer
    assert towing.cargo == Cargo(0.4e-3, PAPER.viscosity, "head")
    assert not towing.is_local and towing.hydrodynamics.wall == Wall(2e-3)


@pytest.mark.parametrize("args, words", [
    (["simulate", "--hydro", "sbt", "--wall-gap-mm", "-1"], "--wall-gap-mm must be > 0"),
    (["simulate", "--hydro", "fluid"], "--hydro"),
    (["simulate", "--cargo-radius-mm", "0"], "--cargo-radius-mm must be in (0, 100], got 0.0"),
    (["simulate", "--cargo-radius-mm", "1", "--wall-gap-mm", "1.5"],
     "wall.gap must be >= 2 radius"),
    (["simulate", "--cargo-end", "middle"], "--cargo-end"),
    (["simulate", "--preset", "elastic-chain", "--hydro", "sbt"], "radius_mm is needed"),
    (["hydro", "compare", "--gaps", "1"], "--gaps must be in [2, 40], got 1"),
])
def test_bad_hydro_input_is_one_line_before_any_work(tmp_path, args, words):
    r = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert words in r.output
    assert not (tmp_path / "o").exists()


def test_hydro_compare_writes_its_table_and_figure(tmp_path):
    r = CliRunner().invoke(main, ["hydro", "compare", "--gaps", "2", "--periods", "6",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "hydro_compare.json").read_text())
    assert set(d["free"]) == {"rft-paper", "rft-sbt", "sbt"} and len(d["wall"]) == 2
    assert (tmp_path / "hydro_compare.png").stat().st_size > 10_000
    assert "mm per cycle" in r.output


def test_hydro_cargo_equals_the_python_api(tmp_path):
    from magswim.analysis.hydro_compare import towing_speeds

    r = CliRunner().invoke(main, ["hydro", "cargo", "--radii-mm", "0.2", "--periods", "5",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "cargo.json").read_text())
    want = towing_speeds([0.2e-3], periods=5)
    assert d["speed_m_s"] == pytest.approx(want.speed.tolist(), rel=1e-12)
    for bad in ("0", "x", "20"):
        b = CliRunner().invoke(main, ["hydro", "cargo", "--radii-mm", bad,
                                      "--out", str(tmp_path / "b")])
        assert b.exit_code == 2 and "--radii-mm" in b.output
        assert not (tmp_path / "b").exists()


def test_analysis_commands_take_the_model_and_equal_the_python_api(tmp_path):
    from magswim.analysis import floquet

    r = CliRunner().invoke(main, ["stability", "--hydro", "sbt", "--out", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    got = json.loads((tmp_path / "s" / "stability.json").read_text())["floquet"]
    want = floquet(_sbt(), classic(PAPER.b0, PAPER.omega))
    np.testing.assert_allclose(got["displacement"], want.displacement, rtol=1e-12)
    assert "paper" not in json.loads((tmp_path / "s" / "stability.json").read_text())
    r = CliRunner().invoke(main, ["basins", "--hydro", "sbt", "--n", "4", "--periods", "10",
                                  "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["response", "--cargo-radius-mm", "0.3", "--n", "3",
                                  "--out", str(tmp_path / "r")])
    assert r.exit_code == 0, r.output
    for args, words in ((["stability", "--hydro", "sbt", "--wall-gap-mm", "nan", "--scan", "mn"],
                         "--wall-gap-mm must be"),
                        (["basins", "--cargo-radius-mm", "-1"], "--cargo-radius-mm must be"),
                        (["response", "--wall-gap-mm", "0"], "--wall-gap-mm must be")):
        b = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "x")])
        assert b.exit_code == 2 and words in b.output, b.output
        assert not (tmp_path / "x").exists()


def test_plan_takes_the_model_and_equals_the_python_api(tmp_path):
    from magswim.planning import characterize, plan_rectangle

    r = CliRunner().invoke(main, ["plan", "rectangle", "--side", "3mm", "--hydro", "sbt",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    got = json.loads((tmp_path / "rectangle.json").read_text())["metrics"]
    ch = characterize(_sbt(), PAPER.b0, PAPER.omega)
    want = plan_rectangle(3e-3, character=ch).to_dict()["metrics"]
    assert got["max_cross_track_m"] == pytest.approx(want["max_cross_track_m"], rel=1e-9)
    plain = CliRunner().invoke(main, ["plan", "rectangle", "--side", "3mm", "--out",
                                      str(tmp_path / "p")])
    assert plain.exit_code == 0
    other = json.loads((tmp_path / "p" / "rectangle.json").read_text())["metrics"]
    assert other["max_cross_track_m"] != pytest.approx(got["max_cross_track_m"], rel=1e-3)
    bad = CliRunner().invoke(main, ["plan", "turn", "--cargo-radius-mm", "0",
                                    "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "--cargo-radius-mm must be" in bad.output
    assert not (tmp_path / "x").exists()


def _radius(scan: dict) -> np.ndarray:
    res = scan["result"]
    mu = np.asarray(res["multipliers_real"]) + 1j * np.asarray(res["multipliers_imag"])
    return np.abs(mu).max(axis=1)


def test_stability_scans_over_groups_with_a_model(tmp_path):
    """--scan mn|ratio with a model or a cargo: the paper's swimmer at each value in SI, with
    its model. With a vanishing cargo (1e-12 m, the model's way) the ratio scan is the
    dimensionless RFT batch's (another route: groups, compiled, batched); with slender-body
    hydrodynamics the multipliers differ from RFT's and the scan still finds a stable band."""
    from magswim.analysis import scan_magnetization_ratio, scan_magnetoviscous

    r = CliRunner().invoke(main, ["stability", "--cargo-radius-mm", "1e-9", "--scan", "ratio",
                                  "--out", str(tmp_path / "c")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "c" / "scan_ratio.png").exists()
    got = json.loads((tmp_path / "c" / "stability.json").read_text())["scan"]
    want = scan_magnetization_ratio(np.linspace(0.0, 4.0, 25), magnetoviscous=0.1)
    np.testing.assert_allclose(got["values"], want.values, rtol=0, atol=0)
    np.testing.assert_allclose(_radius(got), np.abs(want.result.multipliers).max(axis=1),
                               rtol=1e-6, atol=1e-9)
    r = CliRunner().invoke(main, ["stability", "--hydro", "sbt", "--scan", "mn", "--out",
                                  str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    sbt = json.loads((tmp_path / "s" / "stability.json").read_text())["scan"]
    rft = scan_magnetoviscous(np.geomspace(0.02, 2.0, 25), magnetization_ratio=2.0)
    mu_sbt = _radius(sbt)
    mu_rft = np.abs(rft.result.multipliers).max(axis=1)
    assert np.all(np.isfinite(mu_sbt)) and np.any(mu_sbt < 0.5)
    assert np.abs(mu_sbt - mu_rft).max() > 1e-2  # the links' interaction shows
