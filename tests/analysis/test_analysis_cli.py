"""`magswim stability|basins|design sweep|response|selectivity` write figures and the numbers the
Python API returns."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from magswim import analysis
from magswim.cli import main
from magswim.fields import classic
from magswim.presets import PAPER, paper_swimmer


@pytest.mark.slow
def test_stability_matches_api(tmp_path):
    r = CliRunner().invoke(main, ["stability", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "stability.json").read_text())
    res = analysis.floquet(paper_swimmer(), classic(PAPER.b0, PAPER.omega))
    np.testing.assert_allclose(d["floquet"]["multipliers_abs"], np.abs(res.multipliers),
                               rtol=1e-6)
    assert d["paper"]["paper"] == pytest.approx(list(PAPER.floquet_multipliers))


@pytest.mark.slow
@pytest.mark.parametrize("args, files", [
    (["basins", "--n", "5", "--periods", "15"], ["basins.png", "limit_cycles.png"]),
    (["design", "sweep", "--n", "5", "--periods", "8"], ["design_sweep.png"]),
    (["response", "--n", "4"], ["response_frequency.png"]),
    (["selectivity", "--n", "3"], ["selectivity.png"]),
])
def test_commands_write_their_files(tmp_path, args, files):
    r = CliRunner().invoke(main, [*args, "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    for f in files:
        assert (tmp_path / f).stat().st_size > 1000


@pytest.mark.parametrize("args, msg", [
    (["stability", "--mn", "-1"], "mn must be > 0"),
    (["basins", "--n", "1"], "n must be in"),
    (["response", "--min", "5", "--max", "1"], "min < max"),
])
def test_bad_input(tmp_path, args, msg):
    r = CliRunner().invoke(main, [*args, "--out", str(tmp_path)])
    assert r.exit_code == 2 and msg in r.output


def test_continue_matches_api_and_finds_the_step_out_fold(tmp_path):
    r = CliRunner().invoke(main, ["continue", "--points", "14", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "branch.png").stat().st_size > 1000
    d = json.loads((tmp_path / "branch.json").read_text())
    assert len(d["folds"]) == 1 and d["folds"][0]["value"] == pytest.approx(1 / 3, abs=1e-8)
    # the same branch through the Python API
    from magswim.fields import harmonic
    from magswim.model import Swimmer

    rot = harmonic(1.0, cos=(1.0, 0.0), sin=(0.0, 1.0))
    br = analysis.continue_orbit(
        lambda mn: (Swimmer.from_groups(magnetoviscous_t=[mn, mn], drag_ratio=0.5), rot), 0.6,
        bounds=(0.05, 2.0), direction=-1, max_points=14)
    np.testing.assert_allclose(d["values"], br.values, rtol=1e-12)
    r = CliRunner().invoke(main, ["continue", "--lo", "0.7", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "need 0 < lo <= start <= hi" in r.output


def test_continue_in_frequency_finds_the_rod_step_out_frequency(tmp_path):
    """Equal links (--ratio 1) turn as a rod: Mn_1 scales as 1 / f, so the locked orbit folds
    where 3 Mn_1(f) = 1, i.e. at f = 3 Mn_1(1 Hz) x 1 Hz = 0.3 Hz for --mn 0.1."""
    r = CliRunner().invoke(main, ["continue", "--parameter", "freq", "--points", "16",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "branch.json").read_text())
    assert d["parameter"] == "frequency" and d["units"] == "Hz"
    assert len(d["folds"]) == 1 and d["folds"][0]["value"] == pytest.approx(0.3, rel=1e-6)
    assert d["stable"][0] and not d["stable"][-1]
