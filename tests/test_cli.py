"""The command line mirrors the Python API: same numbers, clean errors, files written."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from magswim.cli import main
from magswim.presets import get_preset
from magswim.simulate import load_trajectory, simulate


@pytest.mark.slow
def test_simulate_preset_writes_files_matching_the_api(tmp_path):
    r = CliRunner().invoke(main, ["simulate", "--preset", "paper-translation", "--periods", "3",
                                  "--out", str(tmp_path), "--animate", "a.gif",
                                  "--frames", "12"])
    assert r.exit_code == 0, r.output
    for name in ("path.png", "states.png", "trajectory.csv", "trajectory.npz", "summary.json",
                 "a.gif"):
        assert (tmp_path / name).stat().st_size > 100, name
    summary = json.loads((tmp_path / "summary.json").read_text())
    sc = get_preset("paper-translation")
    api = simulate(sc.swimmer, sc.field, (0.0, 3.0), sc.q0)
    np.testing.assert_allclose(summary["final_state"], api.q[-1], rtol=1e-9, atol=1e-14)
    back = load_trajectory(tmp_path / "trajectory.npz")
    np.testing.assert_allclose(back.q[-1], api.q[-1], rtol=1e-9, atol=1e-14)
    assert summary["groups"]["magnetoviscous_t"] == [0.1, 0.2] or np.allclose(
        summary["groups"]["magnetoviscous_t"], [0.1, 0.2])


def test_simulate_with_toml_config_and_overrides(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text(
        "[swimmer]\nlengths_mm = [4, 4, 4]\nradius_mm = 0.2\nmagnetization_A_per_m = 8e4\n"
        "m_t = [1, 0.5, 2]\ndrag_ratio = 0.5\n[field]\nb0_mT = 5\nfreq_Hz = 2\n"
        "[run]\nperiods = 2\nmethod = 'dopri5'\n"
    )
    r = CliRunner().invoke(main, ["simulate", "--config", str(cfg), "--rotate-deg", "90",
                                  "--out", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(s["final_state"]) == 5
    assert s["config"]["field"]["rotate_deg"] == 90.0


def test_bad_input_gives_clear_errors(tmp_path):
    runner = CliRunner()
    r = runner.invoke(main, ["simulate", "--preset", "nope", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "preset must be one of" in r.output
    r = runner.invoke(main, ["simulate", "--b0-mt", "-1", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "--b0-mt must be in (0, 1000], got -1.0" in r.output
    r = runner.invoke(main, ["simulate", "--animate", "x.avi", "--out", str(tmp_path)])
    assert r.exit_code == 2 and ".mp4 or .gif" in r.output
    bad = tmp_path / "bad.toml"
    bad.write_text("[swimmer]\nlengths_mm = [4, 4]\n")
    r = runner.invoke(main, ["simulate", "--config", str(bad), "--out", str(tmp_path)])
    assert r.exit_code == 2 and "radius_mm" in r.output
    assert not (tmp_path / "summary.json").exists()  # nothing ran


def test_help_documents_commands():
    r = CliRunner().invoke(main, ["--help"])
    assert r.exit_code == 0 and "simulate" in r.output and "presets" in r.output
    r = CliRunner().invoke(main, ["presets"])
    assert "paper-rectangle" in r.output
