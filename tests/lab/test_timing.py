"""Link timing derived from the baud rate and the control period; configurations the period
cannot meet are refused with one line naming the setting."""

from __future__ import annotations

import pytest

from magswim.lab.experiment import load_experiment
from magswim.lab.roboclaw import BITS_PER_BYTE, INTER_BYTE_TIMEOUT
from magswim.lab.timing import COMMANDS_PER_PERIOD, LONGEST_REPLY, derive_timing


def test_default_timing_at_50_hz_follows_the_documented_rules():
    tm = derive_timing(50.0, 38400)
    wire = LONGEST_REPLY * BITS_PER_BYTE / 38400  # 6 bytes at 10 bits per byte
    assert tm.period_s == pytest.approx(0.02, rel=1e-15)
    assert tm.reply_timeout_s == pytest.approx(wire + 0.005, rel=1e-12)  # margin T/4 = 5 ms
    worst = COMMANDS_PER_PERIOD * 3 * (tm.reply_timeout_s + INTER_BYTE_TIMEOUT + 0.001)
    assert tm.worst_period_s == pytest.approx(worst, rel=1e-12)
    assert tm.host_heartbeat_s == pytest.approx(2 * (0.02 + worst), rel=1e-12)
    assert tm.status_every == 10  # 5 Hz status at 50 Hz
    # a healthy loop and a loop whose period is spent on retries never trip the heartbeat
    assert tm.host_heartbeat_s >= max(2 * tm.period_s, tm.period_s + tm.worst_period_s)


def test_margin_is_clipped_between_4_and_10_ms():
    wire = LONGEST_REPLY * BITS_PER_BYTE / 115200
    assert derive_timing(500.0, 115200).reply_timeout_s == pytest.approx(wire + 0.004)
    assert derive_timing(10.0, 115200).reply_timeout_s == pytest.approx(wire + 0.010)


def test_ten_hz_is_accepted_with_a_derived_heartbeat():
    # formerly: a fixed 0.1 s heartbeat equal to the 0.1 s period faulted at once
    tm = derive_timing(10.0, 38400)
    assert tm.host_heartbeat_s >= 2 * tm.period_s


def test_heartbeat_shorter_than_the_period_allows_is_refused():
    with pytest.raises(ValueError, match=r"driver\.host_heartbeat_s = 0\.1 s is too short"):
        derive_timing(10.0, 38400, host_heartbeat_s=0.1)


def test_period_longer_than_the_controller_timeout_is_refused():
    with pytest.raises(
        ValueError,
        match=r"run\.rate_hz = 3 Hz is too slow for "
        r"driver\.controller_timeout_s = 0\.4 s",
    ):
        derive_timing(3.0, 38400)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"reply_timeout_ms": 1.0}, r"driver\.reply_timeout_ms = 1\.0 is out of range"),
        ({"retries": 11}, r"driver\.retries = 11 is out of range; allowed range is 0\.\.10"),
        ({"status_hz": 1.0}, r"driver\.status_hz = 1\.0 is out of range"),
        ({"max_consecutive_failures": 0}, r"driver\.max_consecutive_failures = 0 is out of range"),
    ],
)
def test_bad_settings_name_the_setting(kw, match):
    with pytest.raises(ValueError, match=match):
        derive_timing(50.0, 38400, **kw)


def test_config_with_period_longer_than_heartbeat_is_refused_on_load(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text("[run]\nrate_hz = 10\nhil = true\n[driver]\nhost_heartbeat_s = 0.1\n")
    with pytest.raises(ValueError, match="host_heartbeat_s"):
        load_experiment(p)
    p.write_text(
        "[run]\nrate_hz = 10\nhil = true\n[driver]\nhost_heartbeat_s = 0.5\n"
        "reply_timeout_ms = 8\nretries = 1\nstatus_hz = 2\n"
    )
    cfg = load_experiment(p)
    assert cfg.timing().host_heartbeat_s == 0.5 and cfg.timing().status_every == 5


def test_host_timeout_key_is_now_host_heartbeat(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text("[driver]\nhost_timeout_s = 0.2\n")
    with pytest.raises(ValueError, match="host_timeout_s"):
        load_experiment(p)
