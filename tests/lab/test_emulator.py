"""The RoboClaw emulator at byte level: raw bytes through its pty, no driver involved."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator

import pytest
import serial

from magswim.lab.clock import VirtualClock
from magswim.lab.emulator import (
    STATUS_E_STOP,
    STATUS_SERIAL_TIMEOUT,
    RoboClawEmulator,
    _parse_estop_at,
    _parse_faults,
    main,
)
from magswim.lab.roboclaw import RoboClaw, StatusFlag


def crc(data: bytes) -> int:
    """Independent bitwise CRC16-CCITT/XMODEM."""
    value = 0
    for byte in data:
        value ^= byte << 8
        for _ in range(8):
            value = (((value << 1) ^ 0x1021) if value & 0x8000 else (value << 1)) & 0xFFFF
    return value


def signed(body: str) -> bytes:
    data = bytes.fromhex(body)
    return data + crc(data).to_bytes(2, "big")


@pytest.fixture
def raw(emulator: RoboClawEmulator) -> Iterator[serial.SerialBase]:
    assert emulator.port is not None
    ser = serial.serial_for_url(emulator.port, baudrate=115200, timeout=0.05)
    yield ser
    ser.close()


def exchange(ser: serial.SerialBase, data: bytes, n_reply: int) -> bytes:
    ser.reset_input_buffer()
    ser.write(data)
    return ser.read(n_reply)


# ----------------------------------------------------------------------------- parsing


def test_write_is_acknowledged(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    assert exchange(raw, bytes.fromhex("80 20 40 00 56 32"), 2) == b"\xff"
    assert emulator.duty_raw == (16384, 0)


def test_packet_fed_byte_by_byte() -> None:
    # A long inter-byte timeout so that scheduling delays on a busy machine cannot make
    # the 2 ms gaps look like a timeout; the 10 ms default is tested below.
    packet = signed("80 22 10 00 f0 00")
    with RoboClawEmulator(inter_byte_timeout=0.2) as emu:
        assert emu.port is not None
        with serial.serial_for_url(emu.port, timeout=0.2) as ser:
            for byte in packet:
                ser.write(bytes([byte]))
                time.sleep(0.002)
            assert ser.read(2) == b"\xff"
        assert emu.duty_raw == (0x1000, -0x1000)
        assert emu.received[0].raw == packet


def test_back_to_back_packets(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    stream = signed("80 20 00 10") + signed("80 21 00 20") + bytes.fromhex("80 0f")
    reply = exchange(raw, stream, 5)
    assert reply[:2] == b"\xff\xff"
    assert reply[2:] == signed("80 0f 00")[2:]
    assert emulator.duty_raw == (16, 32)


def test_inter_byte_timeout_discards_partial_packet(
    emulator: RoboClawEmulator, raw: serial.SerialBase
) -> None:
    packet = bytes.fromhex("80 20 40 00 56 32")
    raw.reset_input_buffer()
    raw.write(packet[:3])
    time.sleep(0.03)
    raw.write(packet[3:])
    assert raw.read(1) == b""
    assert emulator.partial_discards == 1
    assert emulator.duty_raw == (0, 0)
    assert emulator.received == []
    assert exchange(raw, packet, 1) == b"\xff"  # a whole packet later is fine


def test_bad_crc_gets_silence(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    assert exchange(raw, bytes.fromhex("80 20 40 00 56 33"), 1) == b""
    assert emulator.crc_errors == 1
    assert emulator.received == []
    assert emulator.duty_raw == (0, 0)
    assert exchange(raw, bytes.fromhex("80 20 40 00 56 32"), 1) == b"\xff"


def test_unsupported_command_gets_silence(
    emulator: RoboClawEmulator, raw: serial.SerialBase
) -> None:
    assert exchange(raw, signed("80 23 00 00 00 10"), 1) == b""  # 35: speed M1
    assert emulator.ignored_packets == 1
    assert emulator.received == []
    assert exchange(raw, bytes.fromhex("80 18"), 4) == signed("80 18 00 f0")[2:]


def test_other_address_gets_silence(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    assert exchange(raw, signed("81 20 40 00"), 1) == b""
    assert emulator.received == []
    assert emulator.duty_raw == (0, 0)


def test_other_emulator_address() -> None:
    with RoboClawEmulator(address=0x85) as emu:
        assert emu.port is not None
        with serial.serial_for_url(emu.port, timeout=0.05) as ser:
            assert exchange(ser, signed("85 21 00 05"), 1) == b"\xff"
            assert exchange(ser, signed("80 21 00 05"), 1) == b""
        assert emu.duty_raw == (0, 5)


# ----------------------------------------------------------------------------- replies


def test_read_reply_crc_covers_request_and_data(
    emulator: RoboClawEmulator, raw: serial.SerialBase
) -> None:
    reply = exchange(raw, bytes.fromhex("80 5a"), 6)
    assert reply == bytes.fromhex("00 00 00 00") + crc(bytes.fromhex("80 5a 00 00 00 00")).to_bytes(
        2, "big"
    )


def test_firmware_reply_is_nul_terminated(raw: serial.SerialBase) -> None:
    reply = exchange(raw, bytes.fromhex("80 15"), 60)
    text, tail = reply[:-2], reply[-2:]
    assert text == b"USB Roboclaw 2x15a v4.2.8 (magswim emulator)\n\x00"
    assert int.from_bytes(tail, "big") == crc(b"\x80\x15" + text)


def test_negative_duty_gives_negative_current_counts(
    emulator: RoboClawEmulator, raw: serial.SerialBase
) -> None:
    assert exchange(raw, signed("80 22 c0 00 40 00"), 1) == b"\xff"  # -16384, +16384
    time.sleep(0.03)  # >> tau = 2.5 ms
    reply = exchange(raw, bytes.fromhex("80 31"), 6)
    m1 = int.from_bytes(reply[0:2], "big", signed=True)
    m2 = int.from_bytes(reply[2:4], "big", signed=True)
    expected = round(16384 / 32767 * 24.0 / 2.0 / 0.01)  # 600 counts = 6 A
    assert (m1, m2) == (-expected, expected)


def test_current_counts_saturate_at_int16() -> None:
    with RoboClawEmulator(resistance=0.01, inductance=1e-6) as emu:
        assert emu.port is not None
        with serial.serial_for_url(emu.port, timeout=0.05) as ser:
            exchange(ser, signed("80 20 7f ff"), 1)
            time.sleep(0.005)
            reply = exchange(ser, bytes.fromhex("80 31"), 6)
    assert int.from_bytes(reply[0:2], "big", signed=True) == 32767


def test_rl_physics_exact_exponential(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    model = emulator.models[0]
    assert model.time_constant == pytest.approx(2.5e-3)
    assert exchange(raw, signed("80 20 7f ff"), 1) == b"\xff"
    t_step = emulator.received[-1].time
    for _ in range(5):
        a = time.monotonic()
        i1, i2 = emulator.currents()
        b = time.monotonic()
        lo = 12.0 * (1 - math.exp(-(a - t_step) / model.time_constant))
        hi = 12.0 * (1 - math.exp(-(b - t_step) / model.time_constant))
        assert lo - 1e-9 <= i1 <= hi + 1e-9
        assert i2 == 0.0
        time.sleep(0.001)


def test_received_record_has_timestamps(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    t0 = time.monotonic()
    exchange(raw, signed("80 20 00 01"), 1)
    exchange(raw, bytes.fromhex("80 18"), 4)
    t1 = time.monotonic()
    record = emulator.received
    assert [r.command for r in record] == [32, 24]
    assert t0 <= record[0].time <= record[1].time <= t1
    assert record[0].data == b"\x00\x01" and record[1].data == b""
    emulator.clear_record()
    assert emulator.received == []


# ----------------------------------------------------------------------------- serial timeout


def test_serial_timeout_stop_sets_status_bit(
    emulator: RoboClawEmulator, raw: serial.SerialBase, wait_until
) -> None:
    assert exchange(raw, signed("80 0e 01"), 1) == b"\xff"  # 100 ms
    assert exchange(raw, signed("80 22 10 00 10 00"), 1) == b"\xff"
    t_last = emulator.last_valid_time
    wait_until(lambda: emulator.duty_raw == (0, 0), 5.0, "serial-timeout stop")
    # The stop is dated at the controller's own time, last valid packet + timeout, however
    # late the service thread noticed it: exact to rounding even on a loaded machine.
    assert emulator.timeout_stops[0] - t_last == pytest.approx(0.1, rel=0, abs=1e-9)
    assert emulator.timeout_stops[0] - emulator.last_valid_time >= 0.1
    assert emulator.status & STATUS_SERIAL_TIMEOUT
    reply = exchange(raw, bytes.fromhex("80 5a"), 6)
    assert int.from_bytes(reply[:4], "big") == STATUS_SERIAL_TIMEOUT


def test_serial_timeout_still_runs_after_disconnect(
    emulator: RoboClawEmulator, raw: serial.SerialBase, wait_until
) -> None:
    exchange(raw, signed("80 0e 01"), 1)
    exchange(raw, signed("80 22 10 00 10 00"), 1)
    emulator.disconnect()
    with pytest.raises(serial.SerialException):
        raw.write(b"\x80\x5a")
        raw.read(6)
    assert emulator.is_running
    wait_until(lambda: emulator.duty_raw == (0, 0), 0.5, "serial-timeout stop")


# ----------------------------------------------------------------------------- fault injection


def test_drop_and_corrupt_counters(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    emulator.drop_replies(1)
    assert exchange(raw, bytes.fromhex("80 18"), 4) == b""
    emulator.corrupt_replies(1)
    reply = exchange(raw, bytes.fromhex("80 18"), 4)
    assert reply[0] == 0x00 ^ 0xFF and reply[1:] == signed("80 18 00 f0")[3:]
    assert exchange(raw, bytes.fromhex("80 18"), 4) == signed("80 18 00 f0")[2:]
    assert (emulator.dropped_replies, emulator.corrupted_replies) == (1, 1)
    assert [r.command for r in emulator.received] == [24, 24, 24]  # all were executed


def test_silent_emulator_ignores_input(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    emulator.go_silent()
    assert exchange(raw, signed("80 20 40 00"), 1) == b""
    assert emulator.duty_raw == (0, 0)
    assert emulator.received == []
    emulator.resume()
    assert exchange(raw, signed("80 20 40 00"), 1) == b"\xff"


@pytest.mark.parametrize("n", [-1, 1.5, True])
def test_fault_counts_validated(emulator: RoboClawEmulator, n: object) -> None:
    with pytest.raises(ValueError, match="n="):
        emulator.drop_replies(n)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- lifecycle


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"resistance": 0.0}, "resistance"),
        ({"inductance": -1e-3}, "inductance"),
        ({"resistance": (1.0, 2.0, 3.0)}, "resistance"),
        ({"firmware": "x" * 47}, "firmware"),
        ({"address": 0x88}, "address"),
        ({"serial_timeout": 30.0}, "serial_timeout"),
    ],
)
def test_emulator_parameters_validated(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        RoboClawEmulator(**kwargs)


def test_per_channel_models() -> None:
    emu = RoboClawEmulator(resistance=(1.0, 4.0), inductance=(1e-3, 8e-3))
    assert [m.time_constant for m in emu.models] == [pytest.approx(1e-3), pytest.approx(2e-3)]


def test_start_stop() -> None:
    emu = RoboClawEmulator()
    emu.stop()  # before start: harmless
    port = emu.start()
    assert port.startswith("/dev/") and emu.is_running
    with pytest.raises(RuntimeError, match="already started"):
        emu.start()
    emu.stop()
    emu.stop()
    assert not emu.is_running


def test_main_rejects_bad_arguments(capsys) -> None:
    assert main(["--address", "0x10"]) == 2
    assert "address" in capsys.readouterr().err


def test_main_serves_until_ctrl_c() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "magswim.lab.emulator", "--battery-voltage", "12.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/")
        with RoboClaw(port, baudrate=115200, timeout_margin=0.05) as link:
            assert link.read_main_battery_voltage() == pytest.approx(12.5)
            link.duty_m1m2(100, -100)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "duty M1" not in err  # stderr is a pipe, not a terminal: no status line
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# ----------------------------------------------------------------------------- helpers (new)

V_BATT = 24.0
REPLY_24 = signed("80 18 00 f0")[2:]  # battery voltage 24.0 V: data + CRC
REPLY_15_OFF = signed("80 0f 00")[2:]  # serial timeout 0


def read_status_word(ser: serial.SerialBase) -> int:
    """Command 90 over the pty: the 32-bit status word, CRC checked."""
    reply = exchange(ser, bytes.fromhex("80 5a"), 6)
    assert len(reply) == 6, reply
    assert int.from_bytes(reply[4:], "big") == crc(b"\x80\x5a" + reply[:4])
    return int.from_bytes(reply[:4], "big")


def rl_closed_form(i0: float, duty_raw: int, r: float, l_: float, dt: float) -> float:
    """R-L circuit driven by a step of ``duty * V``: ``I_inf + (I0 - I_inf) exp(-dt R / L)``."""
    i_inf = duty_raw / 32767 * V_BATT / r
    return i_inf + (i0 - i_inf) * math.exp(-dt * r / l_)


def struct_counts(reply: bytes) -> tuple[int, int]:
    """Command 49 reply -> the two signed current counts (10 mA)."""
    assert len(reply) == 6
    return (
        int.from_bytes(reply[0:2], "big", signed=True),
        int.from_bytes(reply[2:4], "big", signed=True),
    )


def open_raw(emu: RoboClawEmulator, timeout: float = 0.5) -> serial.SerialBase:
    assert emu.port is not None
    return serial.serial_for_url(emu.port, baudrate=115200, timeout=timeout)


# ----------------------------------------------------------------------------- clock


def test_rl_physics_closed_form_on_virtual_clock() -> None:
    r, l_ = (2.0, 3.0), (5e-3, 8e-3)
    clock = VirtualClock(start=1.0)
    with RoboClawEmulator(resistance=r, inductance=l_, clock=clock) as emu, open_raw(emu) as ser:
        assert exchange(ser, signed("80 22 7f ff c0 00"), 1) == b"\xff"  # +32767, -16384
        assert emu.received[-1].time == 1.0  # packet dated by the emulator's clock
        dt1 = 2.0**-9  # binary fractions: the clock's sums are exact
        clock.advance(dt1)
        expected1 = [
            rl_closed_form(0.0, d, r[k], l_[k], dt1) for k, d in enumerate((32767, -16384))
        ]
        assert emu.currents() == pytest.approx(expected1, rel=1e-12, abs=0)
        # command 49 over the pty reports the same currents, quantised to 10 mA
        reply = exchange(ser, bytes.fromhex("80 31"), 6)
        counts = struct_counts(reply)
        assert counts == tuple(round(i / 0.01) for i in expected1)
        # a new duty at t1 starts a new exponential from the current reached there
        assert exchange(ser, signed("80 22 e0 00 60 00"), 1) == b"\xff"  # -8192, +24576
        dt2 = 3 * 2.0**-10
        clock.advance(dt2)
        expected2 = [
            rl_closed_form(expected1[k], d, r[k], l_[k], dt2) for k, d in enumerate((-8192, 24576))
        ]
        assert emu.currents() == pytest.approx(expected2, rel=1e-12, abs=0)


@pytest.mark.parametrize(("start", "units"), [(1.0, 5), (10.0, 1)])
def test_serial_timeout_on_virtual_clock_is_logical(start: float, units: int) -> None:
    # L/R = 0.25 s so the decay from the stop is visible seconds later
    clock = VirtualClock(start=start)
    timeout = units / 10
    with RoboClawEmulator(inductance=0.5, clock=clock) as emu, open_raw(emu) as ser:
        assert exchange(ser, signed(f"80 0e {units:02x}"), 1) == b"\xff"
        assert exchange(ser, signed("80 22 40 00 c0 00"), 1) == b"\xff"  # +16384, -16384
        last = emu.last_valid_time
        assert last == start
        clock.sleep_until(start + 0.9 * timeout)
        assert emu.duty_raw == (16384, -16384) and emu.timeout_stops == []
        clock.sleep_until(start + 3.0)  # far past the timeout; nobody looked in between
        # the service thread answers command 90: it has applied the stop by then
        assert read_status_word(ser) & STATUS_SERIAL_TIMEOUT
        stop = emu.timeout_stops[-1]
        if start + timeout - start == timeout:  # the float sum is exact
            assert stop == last + timeout
        else:  # the sum rounds down: the stop is the next float, so that stop - last >= timeout
            assert stop == math.nextafter(last + timeout, math.inf)
        assert stop - last >= timeout
        assert emu.duty_raw == (0, 0)
        # the R-L decay started at the stop, not when it was noticed
        i_stop = rl_closed_form(0.0, 16384, 2.0, 0.5, stop - start)
        i_now = rl_closed_form(i_stop, 0, 2.0, 0.5, start + 3.0 - stop)
        assert emu.currents() == pytest.approx((i_now, -i_now), rel=1e-12, abs=0)
        assert emu.counters()["timeout_stops"] == 1


# ----------------------------------------------------------------------------- E-stop


def test_estop_zeroes_outputs_and_ignores_duty(
    emulator: RoboClawEmulator, raw: serial.SerialBase
) -> None:
    assert STATUS_E_STOP == StatusFlag.E_STOP
    assert exchange(raw, signed("80 22 40 00 c0 00"), 1) == b"\xff"
    assert emulator.duty_raw == (16384, -16384)
    emulator.estop()
    assert emulator.estopped and emulator.duty_raw == (0, 0)
    assert len(emulator.estop_times) == 1
    assert read_status_word(raw) == StatusFlag.E_STOP
    # duty commands are acknowledged, as the controller does, but change nothing
    assert exchange(raw, signed("80 22 7f ff 7f ff"), 1) == b"\xff"
    assert exchange(raw, signed("80 20 7f ff"), 1) == b"\xff"
    assert [r.command for r in emulator.received[-2:]] == [34, 32]
    assert emulator.duty_raw == (0, 0)
    time.sleep(0.05)  # >= 20 tau: a coil still driven would sit at 12 A
    i1, i2 = emulator.currents()
    assert abs(i1) < 1e-6 and abs(i2) < 1e-6
    assert struct_counts(exchange(raw, bytes.fromhex("80 31"), 6)) == (0, 0)
    emulator.estop()  # already latched: no second latch
    assert emulator.counters()["estops"] == 1
    emulator.release_estop()
    assert not emulator.estopped
    assert read_status_word(raw) == 0
    assert emulator.duty_raw == (0, 0)  # outputs stay off until the next duty command
    assert exchange(raw, signed("80 22 10 00 f0 00"), 1) == b"\xff"
    assert emulator.duty_raw == (0x1000, -0x1000)


def test_fake_estop_bit_is_not_a_latch(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    emulator.set_status_bits(StatusFlag.E_STOP)  # only the reported word
    assert exchange(raw, signed("80 20 10 00"), 1) == b"\xff"
    assert emulator.duty_raw == (0x1000, 0) and not emulator.estopped
    emulator.clear_status_bits(StatusFlag.E_STOP)
    emulator.estop()
    emulator.clear_status_bits(StatusFlag.E_STOP)  # does not release a real latch
    assert read_status_word(raw) == StatusFlag.E_STOP


def test_schedule_estop_fires_when_the_virtual_clock_reaches_it() -> None:
    clock = VirtualClock(start=10.0)
    with RoboClawEmulator(inductance=0.5, clock=clock) as emu, open_raw(emu) as ser:
        assert exchange(ser, signed("80 22 7f ff 7f ff"), 1) == b"\xff"  # I_inf = 12 A
        emu.schedule_estop(10.5)
        clock.sleep_until(10.5 - 2.0**-20)
        assert read_status_word(ser) == 0  # the service thread: not yet
        assert not emu.estopped and emu.duty_raw == (32767, 32767)
        clock.sleep_until(10.5)
        assert read_status_word(ser) == StatusFlag.E_STOP  # exactly at the time
        assert emu.estop_times == [10.5]
        clock.sleep_until(11.0)
        i_at = rl_closed_form(0.0, 32767, 2.0, 0.5, 0.5)
        i_now = rl_closed_form(i_at, 0, 2.0, 0.5, 0.5)
        assert emu.currents() == pytest.approx((i_now, i_now), rel=1e-12, abs=0)
        # seen late, a scheduled E-stop still takes effect at its own time
        emu.release_estop()
        assert exchange(ser, signed("80 22 7f ff 00 00"), 1) == b"\xff"  # at 11.0
        emu.schedule_estop(11.25)
        clock.sleep_until(12.0)
        i1, i2 = emu.currents()  # first observation after 11.25
        i_at = rl_closed_form(i_now, 32767, 2.0, 0.5, 0.25)
        assert (i1, i2) == pytest.approx(
            (rl_closed_form(i_at, 0, 2.0, 0.5, 0.75), rl_closed_form(i_now, 0, 2.0, 0.5, 1.0)),
            rel=1e-12,
            abs=0,
        )
        assert emu.estop_times == [10.5, 11.25]
        emu.schedule_estop(None)  # nothing pending: harmless
        emu.release_estop()
        emu.schedule_estop(11.0)  # in the past: latches at once
        assert emu.estop_times[-1] == 12.0


@pytest.mark.parametrize("at", [math.nan, math.inf, "1"])
def test_schedule_estop_validated(emulator: RoboClawEmulator, at: object) -> None:
    with pytest.raises(ValueError, match="at="):
        emulator.schedule_estop(at)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- delays, garbage


def test_delayed_reply_arrives_late_and_in_order(
    emulator: RoboClawEmulator, wait_until: Callable[..., float]
) -> None:
    delay = 0.5
    with open_raw(emulator, timeout=10.0) as ser:
        emulator.delay_replies(1, seconds=delay)
        t_send = time.monotonic()
        ser.write(bytes.fromhex("80 18"))
        wait_until(lambda: emulator.packets_received == 1, 10.0, "first packet parsed")
        ser.write(bytes.fromhex("80 0f"))  # sent while the first reply waits
        wait_until(lambda: emulator.packets_received == 2, 10.0, "second packet parsed")
        first = ser.read(4)
        t_first = time.monotonic()
        second = ser.read(3)
    assert first == REPLY_24 and second == REPLY_15_OFF  # in order: the second queued behind
    # Lower bounds only (robust under load): the reply cannot come before its due time.
    assert t_first - t_send >= delay
    rec = emulator.received
    # The parser was not blocked: the second packet was executed before the first reply's due
    # time (0.5 s of slack for the test to send it; a real-time bound, but a very loose one).
    assert rec[1].time - rec[0].time < delay
    assert emulator.delayed_replies == 1
    assert emulator.faults == [(0, "delay")]
    assert emulator.pending_replies == 0


def test_garbage_precedes_the_reply_and_is_counted(
    emulator: RoboClawEmulator, raw: serial.SerialBase
) -> None:
    emulator.inject_garbage(3)
    reply = exchange(raw, bytes.fromhex("80 18"), 7)
    assert len(reply) == 7 and reply[3:] == REPLY_24
    assert emulator.garbage_bytes == 3
    assert emulator.faults == [(0, "garbage")]
    assert exchange(raw, bytes.fromhex("80 18"), 5) == REPLY_24  # one-shot: clean again
    # garbage pending when a reply is dropped goes out before the next written reply
    emulator.drop_replies(1)
    emulator.inject_garbage(2)
    assert exchange(raw, bytes.fromhex("80 18"), 4) == b""
    assert exchange(raw, bytes.fromhex("80 18"), 7)[2:] == REPLY_24
    assert emulator.counters()["garbage_bytes"] == 5


def garbage_from(seed: int) -> bytes:
    with RoboClawEmulator(seed=seed) as emu, open_raw(emu) as ser:
        emu.inject_garbage(16)
        return exchange(ser, bytes.fromhex("80 18"), 20)[:16]


def test_garbage_bytes_follow_the_seed() -> None:
    assert garbage_from(5) == garbage_from(5)
    assert garbage_from(5) != garbage_from(6)


N_FAULTY = 400
RATES = {"drop": 0.1, "delay": 0.1, "corrupt": 0.1, "garbage": 0.1}


def run_faulty(seed: int, wait_until: Callable[..., float]) -> tuple[bytes, list, dict]:
    """400 read packets (command 24) through an emulator with random faults."""
    # a long inter-byte timeout: all 800 bytes are sent at once, and a loaded machine must not
    # make a packet split across two reads look like a partial packet
    with RoboClawEmulator(seed=seed, inter_byte_timeout=0.5) as emu:
        emu.set_fault_rates(**RATES, delay_s=0.002)
        with open_raw(emu, timeout=10.0) as ser:
            ser.write(bytes.fromhex("80 18") * N_FAULTY)
            wait_until(
                lambda: emu.packets_received == N_FAULTY and emu.pending_replies == 0,
                30.0,
                "all packets answered",
            )
            counters = emu.counters()
            n_bytes = 4 * (N_FAULTY - counters["dropped_replies"]) + counters["garbage_bytes"]
            stream = ser.read(n_bytes)
            assert len(stream) == n_bytes
            ser.timeout = 0.05
            assert ser.read(1) == b""  # nothing more
        return stream, emu.faults, counters


def test_seeded_fault_rates_reproduce_and_match_their_rates(
    wait_until: Callable[..., float],
) -> None:
    stream, faults, counters = run_faulty(7, wait_until)
    assert run_faulty(7, wait_until)[:2] == (stream, faults)  # same seed: same faults, bytes
    assert run_faulty(8, wait_until)[1] != faults
    assert counters["replies"] == counters["packets_received"] == N_FAULTY
    by_kind = {kind: [i for i, k in faults if k == kind] for kind in RATES}
    assert len(by_kind["drop"]) == counters["dropped_replies"]
    assert len(by_kind["delay"]) == counters["delayed_replies"]
    assert len(by_kind["corrupt"]) == counters["corrupted_replies"]
    assert len(by_kind["garbage"]) == counters["garbage_bytes"]  # one byte per garbage fault
    # Each count is binomial: drops over all N replies, the others over the replies not
    # dropped (n).  Bound: |k - n p| <= 5 sqrt(n p (1 - p)) -- for n = 400, p = 0.1 that is
    # 40 +- 30; a 5-sigma band fails with probability < 1e-6 per count (normal approximation).
    n_sent = N_FAULTY - len(by_kind["drop"])
    for kind, p in RATES.items():
        n = N_FAULTY if kind == "drop" else n_sent
        assert abs(len(by_kind[kind]) - n * p) <= 5 * math.sqrt(n * p * (1 - p)), kind
    # The wire matches the fault record, reply by reply.
    dropped, garbage, corrupt = (set(by_kind[k]) for k in ("drop", "garbage", "corrupt"))
    pos = 0
    for index in range(N_FAULTY):
        if index in dropped:
            continue
        pos += index in garbage
        expected = bytes((REPLY_24[0] ^ 0xFF,)) + REPLY_24[1:] if index in corrupt else REPLY_24
        assert stream[pos : pos + 4] == expected, index
        pos += 4
    assert pos == len(stream)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"drop": 1.5}, "drop=1.5 is out of range; allowed range is 0..1"),
        ({"delay": -0.1}, "delay=-0.1 is out of range; allowed range is 0..1"),
        ({"corrupt": math.nan}, "corrupt=nan is out of range"),
        ({"garbage": "0.1"}, "garbage='0.1' is out of range"),
        ({"delay_s": -1.0}, "delay_s=-1.0 is out of range; allowed range is 0..10 s"),
    ],
)
def test_fault_rates_validated(emulator: RoboClawEmulator, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        emulator.set_fault_rates(**kwargs)
    assert emulator.fault_rates == {
        "drop": 0.0,
        "delay": 0.0,
        "corrupt": 0.0,
        "garbage": 0.0,
        "delay_s": 0.03,
    }


def test_one_shot_fault_arguments_validated(emulator: RoboClawEmulator) -> None:
    with pytest.raises(ValueError, match="seconds="):
        emulator.delay_replies(1, seconds=-0.1)
    with pytest.raises(ValueError, match="n_bytes="):
        emulator.inject_garbage(-1)
    with pytest.raises(ValueError, match="seed="):
        RoboClawEmulator(seed=1.5)  # type: ignore[arg-type]


def test_counters_gathers_every_counter(emulator: RoboClawEmulator, raw: serial.SerialBase) -> None:
    emulator.drop_replies(1)
    exchange(raw, bytes.fromhex("80 18"), 4)
    exchange(raw, bytes.fromhex("80 20 40 00 56 33"), 1)  # bad CRC
    assert emulator.counters() == {
        "packets_received": 1,
        "replies": 1,
        "crc_errors": 1,
        "partial_discards": 0,
        "ignored_packets": 0,
        "dropped_replies": 1,
        "corrupted_replies": 0,
        "delayed_replies": 0,
        "garbage_bytes": 0,
        "timeout_stops": 0,
        "estops": 0,
    }
    emulator.clear_record()
    assert emulator.received == [] and emulator.packets_received == 1


# ----------------------------------------------------------------------------- CLI


def test_cli_option_values_parse() -> None:
    assert _parse_faults(["drop:0.02"]) == {"drop": 0.02}
    for text in ("delay:30ms:0.01", "delay:0.03s:0.01", "delay:0.03:0.01"):
        assert _parse_faults([text]) == {"delay": 0.01, "delay_s": pytest.approx(0.03)}
    assert _parse_faults(["delay:0.01"]) == {"delay": 0.01}  # default delay
    assert _parse_faults(["corrupt:0.01", "garbage:1"]) == {"corrupt": 0.01, "garbage": 1.0}
    assert [_parse_estop_at(t) for t in ("2", "2s", "500ms", "0.25s")] == [2.0, 2.0, 0.5, 0.25]


BAD_ARGUMENTS = [
    (
        ["--fault", "drop:2"],
        "--fault 'drop:2': probability 2 is out of range; allowed range is 0..1",
    ),
    (["--fault", "delay:30ms:-0.5"], "probability -0.5 is out of range; allowed range is 0..1"),
    (["--fault", "corrupt:often"], "--fault 'corrupt:often': probability 'often' is not a number"),
    (["--fault", "delay:soon:0.1"], "delay 'soon' is not a duration (e.g. 30ms, 0.03s)"),
    (["--fault", "delay:20s:0.1"], "delay 20 s is out of range; allowed range is 0..10 s"),
    (["--fault", "jitter:0.1"], "unknown fault 'jitter'; allowed faults are drop, delay,"),
    (["--fault", "garbage"], "--fault 'garbage': expected garbage:PROBABILITY"),
    (["--fault", "drop:0.1:0.2"], "expected drop:PROBABILITY"),
    (["--fault", "drop:0.1", "--fault", "drop:0.2"], "'drop' is given more than once"),
    (["--estop-at", "later"], "--estop-at 'later': not a duration (e.g. 2, 2s, 500ms)"),
    (["--estop-at=-1s"], "--estop-at '-1s': -1 s is out of range; allowed range is >= 0 s"),
]


@pytest.mark.parametrize(("argv", "message"), BAD_ARGUMENTS)
def test_main_rejects_bad_fault_and_estop_values(argv: list, message: str, capsys) -> None:
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""  # exits before the pty is opened: no port printed
    assert err.startswith("magswim lab emulate: error: ") and err.count("\n") == 1
    assert message in err
    if argv == ["--fault", "drop:2"]:
        assert err == f"magswim lab emulate: error: {message}\n"


def test_magswim_lab_emulate_passes_bad_values_through() -> None:
    from click.testing import CliRunner

    from magswim.cli import main as cli_main

    result = CliRunner().invoke(cli_main, ["lab", "emulate", "--fault", "drop:2"])
    assert result.exit_code == 2
    assert result.stderr == f"magswim lab emulate: error: {BAD_ARGUMENTS[0][1]}\n"


class _Drain(threading.Thread):
    """Collects a pipe's bytes in the background (stderr carries bare carriage returns)."""

    def __init__(self, fd: int) -> None:
        super().__init__(daemon=True)
        self.fd = fd
        self.data = bytearray()
        self.lock = threading.Lock()

    def run(self) -> None:
        while chunk := os.read(self.fd, 4096):
            with self.lock:
                self.data += chunk

    def text(self) -> bytes:
        with self.lock:
            return bytes(self.data)


def test_main_estop_at_and_status_line(wait_until: Callable[..., float]) -> None:
    t_spawn = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "magswim.lab.emulator", "--estop-at", "1500ms", "--status"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert proc.stdout is not None and proc.stderr is not None
        drain = _Drain(proc.stderr.fileno())
        drain.start()
        port = proc.stdout.readline().decode().strip()
        assert port.startswith("/dev/")
        with serial.serial_for_url(port, baudrate=115200, timeout=1.0) as ser:
            deadline = time.monotonic() + 30.0  # generous: a loaded machine
            while True:
                status = read_status_word(ser)
                t_read = time.monotonic()
                if status & StatusFlag.E_STOP:
                    break
                assert t_read < deadline, "no E-stop within 30 s"
                time.sleep(0.02)
            # The emulator started after t_spawn, so a reply completed before t_spawn + 1.5 s
            # cannot report E-stop (robust: a lower bound).
            assert t_read >= t_spawn + 1.5
            # a duty command is acknowledged but has no effect: the currents stay zero
            assert exchange(ser, signed("80 22 40 00 40 00"), 1) == b"\xff"
            time.sleep(0.05)
            assert struct_counts(exchange(ser, bytes.fromhex("80 31"), 6)) == (0, 0)
        wait_until(lambda: b"E-STOP" in drain.text(), 30.0, "E-STOP in the status line")
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
        drain.join(timeout=10)
        err = drain.text().decode()
        assert err.count("\r") >= 2 and "\n" not in err.rstrip("\n")  # one line, rewritten
        assert "duty M1 +0.000 M2 +0.000" in err and "status 0x00000001" in err and "rx " in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
