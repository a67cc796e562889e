"""RoboClaw link against the pty emulator: round trips, physics, timeouts, faults."""

from __future__ import annotations

import math
import time

import pytest

from magswim.lab.emulator import STATUS_SERIAL_TIMEOUT, RoboClawEmulator
from magswim.lab.roboclaw import (
    RoboClaw,
    RoboClawConnectionError,
    RoboClawCRCError,
    RoboClawProtocolError,
    RoboClawTimeout,
)

BAUD = 115200
MARGIN = 0.2

# ----------------------------------------------------------------------------- round trips


def test_duty_m1_exact_bytes_on_the_wire(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    link.duty_m1(16384)
    last = emulator.received[-1]
    assert last.raw == bytes.fromhex("80 20 40 00 56 32")
    assert (last.address, last.command, last.data) == (0x80, 32, b"\x40\x00")
    assert emulator.duty_raw == (16384, 0)


def test_duty_m2_and_both(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    link.duty_m2(-1234)
    assert emulator.duty_raw == (0, -1234)
    link.duty_m1m2(32767, -32767)
    assert emulator.duty_raw == (32767, -32767)
    assert emulator.duties == (1.0, -1.0)
    assert emulator.received[-1].raw[:6] == bytes.fromhex("80 22 7f ff 80 01")
    link.duty_m1m2(0, 0)
    assert emulator.duty_raw == (0, 0)


def test_serial_timeout_round_trip(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    assert link.read_serial_timeout() == 0.0
    link.set_serial_timeout(0.4)
    assert emulator.serial_timeout == pytest.approx(0.4)
    assert link.read_serial_timeout() == pytest.approx(0.4)
    assert emulator.received[-2].raw[:3] == bytes.fromhex("80 0e 04")
    link.set_serial_timeout(0)
    assert link.read_serial_timeout() == 0.0


def test_firmware_version_round_trip(link: RoboClaw) -> None:
    assert link.read_firmware_version() == "USB Roboclaw 2x15a v4.2.8 (magswim emulator)"


def test_firmware_and_battery_custom_values() -> None:
    with RoboClawEmulator(firmware="RoboClaw 2x7A v4.1.34", battery_voltage=12.3) as emu:
        assert emu.port is not None
        with RoboClaw(emu.port, baudrate=BAUD, timeout_margin=MARGIN) as link:
            assert link.read_firmware_version() == "RoboClaw 2x7A v4.1.34"
            assert link.read_main_battery_voltage() == pytest.approx(12.3)


def test_battery_voltage(link: RoboClaw) -> None:
    assert link.read_main_battery_voltage() == pytest.approx(24.0)


def test_status_normal(link: RoboClaw) -> None:
    assert link.read_status() == 0


def test_currents_zero_at_rest(link: RoboClaw) -> None:
    assert link.read_currents() == (0.0, 0.0)


def test_spy_url_traces_exact_bytes(emulator: RoboClawEmulator, tmp_path) -> None:
    trace = tmp_path / "trace.txt"
    url = f"spy://{emulator.port}?file={trace}"
    with RoboClaw(url, baudrate=BAUD, timeout_margin=MARGIN) as link:
        link.duty_m1(16384)
    text = trace.read_text()
    assert "TX" in text and "80 20 40 00 56 32" in text
    assert "RX" in text and "FF" in text


# ----------------------------------------------------------------------------- physics


def test_current_rises_with_rl_time_constant() -> None:
    r, ind, v = 2.0, 0.1, 24.0  # tau = L/R = 50 ms
    tau = ind / r
    raw = 16384
    i_inf = raw / 32767 * v / r  # ~6 A

    def closed_form(t: float) -> float:
        return i_inf * (1.0 - math.exp(-max(t, 0.0) / tau))

    with RoboClawEmulator(resistance=r, inductance=ind, battery_voltage=v) as emu:
        assert emu.port is not None
        with RoboClaw(emu.port, baudrate=BAUD, timeout_margin=MARGIN) as link:
            t0 = time.monotonic()
            link.duty_m1m2(raw, -raw)
            t1 = time.monotonic()
            samples = []
            # until a read is sent after 5 tau (a read that a busy machine delays cannot end
            # the loop early: the last one's request follows the 5 tau mark)
            while True:
                ra = time.monotonic()
                i1, i2 = link.read_currents()
                rb = time.monotonic()
                samples.append((ra, rb, i1, i2))
                if ra - t1 >= 5 * tau:
                    break
                time.sleep(0.003)

    assert len(samples) >= 5
    quant = 0.006  # 10 mA counts, rounded to nearest
    for ra, rb, i1, i2 in samples:
        # The step happened between t0 and t1, the sample between ra and rb: the
        # elapsed time lies in [ra - t1, rb - t0]; I(t) is monotonic.
        lo, hi = closed_form(ra - t1), closed_form(rb - t0)
        assert lo - quant <= i1 <= hi + quant
        assert -hi - quant <= i2 <= -lo + quant
    # It really is a transient, not an instant step ...
    assert samples[0][2] < 0.5 * i_inf
    # ... it approaches V*d/R ...
    assert samples[-1][2] == pytest.approx(i_inf, rel=0.05)
    # ... with time constant L/R (estimated from mid-rise samples).
    estimates = [
        (0.5 * (ra + rb) - 0.5 * (t0 + t1)) / -math.log(1.0 - i1 / i_inf)
        for ra, rb, i1, _ in samples
        if 0.2 < i1 / i_inf < 0.9
    ]
    assert estimates
    estimates.sort()
    assert estimates[len(estimates) // 2] == pytest.approx(tau, rel=0.25)  # median


def test_current_decays_after_duty_zero(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    tau = emulator.models[0].time_constant  # 2.5 ms
    link.duty_m1(32767)
    time.sleep(10 * tau)
    assert link.read_currents()[0] == pytest.approx(12.0, abs=0.02)
    link.duty_m1(0)
    time.sleep(10 * tau)
    assert link.read_currents()[0] == pytest.approx(0.0, abs=0.02)


# ----------------------------------------------------------------------------- serial timeout


def test_serial_timeout_stops_coils_when_host_goes_quiet(
    emulator: RoboClawEmulator, link: RoboClaw, wait_until
) -> None:
    link.set_serial_timeout(0.3)
    link.duty_m1m2(8000, -8000)
    t_last = emulator.received[-1].time
    time.sleep(max(0.0, t_last + 0.2 - time.monotonic()))
    assert emulator.duty_raw == (8000, -8000)  # not yet
    wait_until(lambda: emulator.duty_raw == (0, 0), 1.0, "serial-timeout stop")
    stop = emulator.timeout_stops[-1]
    assert 0.3 <= stop - t_last <= 0.3 + 0.03
    assert link.read_status() & STATUS_SERIAL_TIMEOUT
    link.duty_m1(100)
    assert not link.read_status() & STATUS_SERIAL_TIMEOUT
    assert emulator.duty_raw == (100, 0)


def test_any_valid_packet_feeds_the_serial_timeout(
    emulator: RoboClawEmulator, link: RoboClaw
) -> None:
    link.set_serial_timeout(0.3)
    link.duty_m1m2(5000, 5000)
    start = time.monotonic()
    while time.monotonic() - start < 0.5:
        time.sleep(0.1)
        link.read_status()
        assert emulator.duty_raw == (5000, 5000)
    assert emulator.timeout_stops == []


def test_serial_timeout_zero_disables(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    link.set_serial_timeout(0.1)
    link.set_serial_timeout(0.0)
    link.duty_m1(5000)
    time.sleep(0.15)
    assert emulator.duty_raw == (5000, 0)
    assert emulator.timeout_stops == []


# ----------------------------------------------------------------------------- faults


def test_dropped_reply_is_retried(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    emulator.drop_replies(1)
    link.duty_m1(16384)
    assert link.stats.retries == 1 and link.stats.timeouts == 1
    duty_packets = [r for r in emulator.received if r.command == 32]
    assert [r.raw for r in duty_packets] == [bytes.fromhex("80 20 40 00 56 32")] * 2


def test_dropped_replies_beyond_retries_time_out(
    emulator: RoboClawEmulator, link: RoboClaw
) -> None:
    emulator.drop_replies(3)
    t = time.monotonic()
    with pytest.raises(RoboClawTimeout, match="DUTY_M1 \\(32\\)"):
        link.duty_m1(1)
    elapsed = time.monotonic() - t
    assert len(emulator.received) == 3
    assert elapsed >= 3 * link.reply_timeout(1)
    link.duty_m1(2)  # the link recovers once replies come back
    assert emulator.duty_raw == (2, 0)


def test_corrupted_ack_is_retried_and_counted(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    # A garbled acknowledgement is a line fault: the attempt fails and is retried.
    emulator.corrupt_replies(1)
    link.duty_m2(7)
    assert emulator.duty_raw == (0, 7)
    assert [r.command for r in emulator.received] == [33, 33]
    assert link.stats.garbage_bytes == 1
    assert link.stats.retries == 1 and link.stats.attempts == 2
    assert link.stats.failed_transactions == 0 and link.stats.consecutive_failures == 0


def test_corrupted_acks_beyond_retries_are_a_protocol_error(
    emulator: RoboClawEmulator, link: RoboClaw
) -> None:
    emulator.corrupt_replies(3)
    with pytest.raises(RoboClawProtocolError, match="expected 0xFF, got 0x00") as info:
        link.duty_m2(7)
    assert any("3 attempt" in note for note in info.value.__notes__)
    assert link.stats.attempts == 3 and link.stats.garbage_bytes == 3
    assert link.stats.failed_transactions == 1 and link.stats.consecutive_failures == 1
    link.duty_m2(8)  # the line is clean again: the next command goes through
    assert emulator.duty_raw == (0, 8)
    assert link.stats.consecutive_failures == 0 and link.stats.failed_transactions == 1


def test_corrupted_read_reply_is_retried(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    emulator.corrupt_replies(1)
    assert link.read_main_battery_voltage() == pytest.approx(24.0)
    assert link.stats.crc_errors == 1 and link.stats.retries == 1


def test_corrupted_read_replies_beyond_retries(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    emulator.corrupt_replies(3)
    with pytest.raises(RoboClawCRCError, match="CRC mismatch"):
        link.read_currents()
    assert [r.command for r in emulator.received] == [49, 49, 49]


def test_silence_times_out(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    before = emulator.received
    emulator.go_silent()
    with pytest.raises(RoboClawTimeout):
        link.read_status()
    assert emulator.received == before
    emulator.resume()
    assert link.read_status() == 0


@pytest.mark.parametrize("baud", [2400, 115200])
def test_silence_timeout_scales_with_baud(emulator: RoboClawEmulator, baud: int) -> None:
    assert emulator.port is not None
    with RoboClaw(emulator.port, baudrate=baud, timeout_margin=0.01, retries=2) as link:
        emulator.go_silent()
        t = time.monotonic()
        with pytest.raises(RoboClawTimeout):
            link.read_currents()
        elapsed = time.monotonic() - t
    expected = 3 * (6 * 10 / baud + 0.01)
    assert expected <= elapsed <= expected + 0.06


def test_disconnect_is_a_connection_error(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    emulator.disconnect()
    assert emulator.is_disconnected
    with pytest.raises(RoboClawConnectionError, match="serial port failed"):
        link.duty_m1(0)
    assert link.stats.port_errors == 3  # retried, then gave up


def test_validation_errors_write_nothing(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    link.read_status()
    before = emulator.received
    attempts = link.stats.attempts
    with pytest.raises(ValueError):
        link.duty_m1(32768)
    with pytest.raises(ValueError):
        link.duty_m1m2(0, -40000)
    with pytest.raises(ValueError):
        link.set_serial_timeout(26.0)
    with pytest.raises(TypeError):
        link.duty_m2(0.5)  # type: ignore[arg-type]
    time.sleep(0.02)
    assert emulator.received == before
    assert link.stats.attempts == attempts


# ----------------------------------------------------------------------------- resync, events


def test_explicit_reply_timeout(emulator: RoboClawEmulator) -> None:
    assert emulator.port is not None
    with RoboClaw(emulator.port, baudrate=BAUD, reply_timeout=0.04, retries=1) as link:
        assert link.read_firmware_version().startswith("USB Roboclaw")
        emulator.go_silent()
        before = link.stats.timeouts  # (a loaded machine may have retried the read above)
        t = time.monotonic()
        with pytest.raises(RoboClawTimeout, match="within 0.0400 s"):
            link.read_currents()
        assert time.monotonic() - t >= 2 * 0.04
        assert link.stats.timeouts - before == 2


def test_callback_exceptions_are_swallowed(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    seen: list[str] = []

    def callback(kind: str, **data: object) -> None:
        seen.append(kind)
        raise ValueError("bug in a logger")

    link.on_event = callback
    emulator.corrupt_replies(1)
    assert link.read_main_battery_voltage() == pytest.approx(24.0)
    assert seen == ["crc_error", "retry"]
    assert link.stats.callback_errors == 2


def test_crc_failure_drains_the_line(emulator: RoboClawEmulator, link: RoboClaw) -> None:
    emulator.corrupt_replies(1)
    assert link.read_status() == 0
    # The whole corrupted reply was read (6 bytes) and failed its CRC; nothing was left to
    # drain, nothing was discarded as stale before the retry.
    assert link.stats.crc_errors == 1 and link.stats.discarded_bytes == 0
    assert link.stats.retries == 1
