"""`magswim plan ...` and `magswim track` write figures, JSON and waveforms matching the API."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from magswim.cli import main
from magswim.fields import sampled_from_csv
from magswim.planning import plan_rectangle_cmd


def test_plan_rectangle_matches_api_and_exports_waveform(tmp_path):
    r = CliRunner().invoke(main, ["plan", "rectangle", "--side", "0.5cm", "--export-rate", "50",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "rectangle.json").read_text())
    api = plan_rectangle_cmd(5e-3).to_dict()
    assert d["metrics"]["max_corner_error_m"] == pytest.approx(
        api["metrics"]["max_corner_error_m"], rel=1e-6)
    w = sampled_from_csv(tmp_path / "rectangle_waveform.csv")
    t = np.linspace(1.0, 30.0, 7)
    plan = plan_rectangle_cmd(5e-3)
    assert np.abs(w(t) - plan.field(t)).max() < 0.05 * np.abs(plan.field(t)).max()


def test_other_plans_and_track(tmp_path):
    wp = tmp_path / "wp.csv"
    wp.write_text("x_mm,y_mm\n0,0\n3,0\n3,2\n")
    for args in (["plan", "arc", "--radius", "3mm"], ["plan", "turn"],
                 ["plan", "path", str(wp)], ["track", "--compare"]):
        r = CliRunner().invoke(main, [*args, "--out", str(tmp_path)])
        assert r.exit_code == 0, (args, r.output)
    d = json.loads((tmp_path / "track.json").read_text())
    assert (d["closed_loop"]["metrics"]["rms_cross_track_m"]
            < d["open_loop"]["metrics"]["rms_cross_track_m"])


@pytest.mark.parametrize("args, msg", [
    (["plan", "rectangle", "--side", "-5mm"], "positive length"),
    (["plan", "rectangle", "--side", "five"], "not a length"),
    (["plan", "arc", "--radius", "10um"], "radius"),
])
def test_bad_plans(tmp_path, args, msg):
    r = CliRunner().invoke(main, [*args, "--out", str(tmp_path)])
    assert r.exit_code == 2 and msg in r.output, r.output


def test_track_on_a_plant_with_nonlocal_hydrodynamics(tmp_path):
    # the plant (not the planner, which keeps the paper's RFT model) above a wall with slender-
    # body hydrodynamics: the numbers are the Python API's on the same plant, and the feedback
    # still beats the open-loop plan
    from magswim.config import SwimmerConfig
    from magswim.planning import Plant, track
    from magswim.presets import PAPER

    r = CliRunner().invoke(main, ["track", "--compare", "--hydro", "sbt", "--wall-gap-mm",
                                  "0.5", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "track.json").read_text())
    base = Plant.mismatched()
    sw = SwimmerConfig(hydrodynamics="sbt", wall_gap_mm=0.5).with_hydrodynamics(
        base.swimmer, PAPER.link_radius)
    want = track(compare=True, plant=Plant.mismatched(swimmer=sw)).to_dict()
    for k in ("open_loop", "closed_loop"):
        assert d[k]["metrics"]["max_cross_track_m"] == pytest.approx(
            want[k]["metrics"]["max_cross_track_m"], rel=1e-9)
    assert (d["closed_loop"]["metrics"]["rms_cross_track_m"]
            < 0.5 * d["open_loop"]["metrics"]["rms_cross_track_m"])
    assert "SlenderBody" in json.dumps(d)
    bad = CliRunner().invoke(main, ["track", "--hydro", "sbt", "--wall-gap-mm", "-1", "--out",
                                    str(tmp_path / "x")])
    assert bad.exit_code == 2 and "--wall-gap-mm must be" in bad.output, bad.output
    assert not (tmp_path / "x").exists()
