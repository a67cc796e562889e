"""Pure protocol tests of magswim.lab.roboclaw: CRC, packet bytes, validation, loop://."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from magswim.lab._crc import append_crc, crc16_ccitt
from magswim.lab.clock import VirtualClock
from magswim.lab.roboclaw import (
    EVENT_KINDS,
    STATUS_ERROR_MASK,
    STATUS_STOP_MASK,
    CoilDriver,
    CoilLimits,
    Command,
    LinkStats,
    RoboClaw,
    RoboClawConnectionError,
    RoboClawProtocolError,
    RoboClawTimeout,
    StatusFlag,
    build_read_request,
    build_write_packet,
    decode_status,
    packet_duty_m1,
    packet_duty_m1m2,
    packet_duty_m2,
    packet_set_serial_timeout,
)


def reference_crc(data: bytes) -> int:
    """Bit-by-bit CRC16-CCITT/XMODEM, written independently of the table version."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


# ----------------------------------------------------------------------------- CRC


def test_crc_roboclaw_vector_from_issue_spec() -> None:
    # cite: issue spec -- duty M1 = 16384 at address 0x80 -> CRC 0x5632
    assert crc16_ccitt(bytes([0x80, 0x20, 0x40, 0x00])) == 0x5632


def test_crc_xmodem_check_value() -> None:
    assert crc16_ccitt(b"123456789") == 0x31C3


def test_crc_empty_is_initial_value() -> None:
    assert crc16_ccitt(b"") == 0x0000


@given(st.binary(max_size=64))
def test_crc_matches_bitwise_reference(data: bytes) -> None:
    assert crc16_ccitt(data) == reference_crc(data)


@given(st.binary(max_size=64))
def test_crc_of_packet_with_appended_crc_is_zero(data: bytes) -> None:
    # Property of a non-reflected CRC with zero init and no final XOR.
    assert crc16_ccitt(append_crc(data)) == 0


@given(st.binary(max_size=32), st.binary(max_size=32))
def test_crc_incremental(a: bytes, b: bytes) -> None:
    assert crc16_ccitt(b, crc16_ccitt(a)) == crc16_ccitt(a + b)


# ----------------------------------------------------------------------------- packets


def test_duty_m1_packet_exact_bytes() -> None:
    assert packet_duty_m1(0x80, 16384) == bytes.fromhex("80 20 40 00 56 32")


@pytest.mark.parametrize(
    ("packet", "body"),
    [
        (packet_duty_m2(0x80, 16384), "80 21 40 00"),
        (packet_duty_m1(0x80, -1), "80 20 ff ff"),
        (packet_duty_m1(0x81, 32767), "81 20 7f ff"),
        (packet_duty_m1(0x80, -32767), "80 20 80 01"),
        (packet_duty_m1m2(0x80, 0, 0), "80 22 00 00 00 00"),
        (packet_duty_m1m2(0x87, 16384, -16384), "87 22 40 00 c0 00"),
        (packet_set_serial_timeout(0x80, 0.4), "80 0e 04"),
        (packet_set_serial_timeout(0x80, 0.0), "80 0e 00"),
        (packet_set_serial_timeout(0x80, 25.5), "80 0e ff"),
    ],
)
def test_write_packets_exact_bytes(packet: bytes, body: str) -> None:
    expected = bytes.fromhex(body)
    assert packet == expected + reference_crc(expected).to_bytes(2, "big")


@pytest.mark.parametrize(
    ("command", "number"),
    [
        (Command.READ_SERIAL_TIMEOUT, 15),
        (Command.READ_FIRMWARE_VERSION, 21),
        (Command.READ_MAIN_BATTERY_VOLTAGE, 24),
        (Command.READ_MOTOR_CURRENTS, 49),
        (Command.READ_STATUS, 90),
    ],
)
def test_read_requests_have_no_crc(command: Command, number: int) -> None:
    assert build_read_request(0x80, command) == bytes([0x80, number])


def test_command_numbers() -> None:
    assert (Command.DUTY_M1, Command.DUTY_M2, Command.DUTY_M1M2) == (32, 33, 34)
    assert (Command.SET_SERIAL_TIMEOUT, Command.READ_SERIAL_TIMEOUT) == (14, 15)


def test_status_flag_decodes_32_bit_word() -> None:
    flags = StatusFlag(0x0200_0041)
    assert StatusFlag.E_STOP in flags
    assert StatusFlag.M1_DRIVER_FAULT in flags
    assert StatusFlag.POSITION_ERROR_LIMIT_WARNING in flags
    assert StatusFlag.M2_DRIVER_FAULT not in flags


def test_decode_status_names_set_bits() -> None:
    assert decode_status(0) == []
    assert decode_status(0x0200_0041) == [
        "E_STOP",
        "M1_DRIVER_FAULT",
        "POSITION_ERROR_LIMIT_WARNING",
    ]
    # A bit the manual's table does not define is named by its mask.
    assert decode_status(0x4000_0002) == ["TEMPERATURE_ERROR", "0x40000000"]
    assert decode_status(0x0008_1100, STATUS_STOP_MASK) == ["M1_CURRENT_ERROR"]
    every = decode_status(0xFFFF_FFFF)
    assert len(every) == 32 and every[0] == "E_STOP" and every[-1] == "0x80000000"


@pytest.mark.parametrize("word", [-1, 2**32])
def test_decode_status_validates(word: int) -> None:
    with pytest.raises(ValueError, match=r"word=.*0\.\.4294967295"):
        decode_status(word)


def test_status_stop_mask_follows_the_manual() -> None:
    # RoboClaw user manual, command 90 (firmware 4.2+): the error bits that stop the motors,
    # except the closed-loop speed/position errors; no warning bit.
    stop = [
        ("E_STOP", 0x0000_0001),
        ("TEMPERATURE_ERROR", 0x0000_0002),
        ("TEMPERATURE2_ERROR", 0x0000_0004),
        ("MAIN_VOLTAGE_HIGH_ERROR", 0x0000_0008),
        ("LOGIC_VOLTAGE_HIGH_ERROR", 0x0000_0010),
        ("LOGIC_VOLTAGE_LOW_ERROR", 0x0000_0020),
        ("M1_DRIVER_FAULT", 0x0000_0040),
        ("M2_DRIVER_FAULT", 0x0000_0080),
        ("M1_CURRENT_ERROR", 0x0000_1000),
        ("M2_CURRENT_ERROR", 0x0000_2000),
    ]
    for name, bit in stop:
        assert StatusFlag[name] == bit
    assert STATUS_STOP_MASK == sum(bit for _, bit in stop) == 0x0000_30FF
    assert STATUS_STOP_MASK & ~STATUS_ERROR_MASK == 0
    for warning in (
        StatusFlag.M1_OVERCURRENT_WARNING,
        StatusFlag.MAIN_VOLTAGE_LOW_WARNING,
        StatusFlag.TEMPERATURE_WARNING,
        StatusFlag.M1_SPEED_ERROR,
        StatusFlag.M2_POSITION_ERROR,
    ):
        assert not STATUS_STOP_MASK & warning


def test_link_stats_as_dict() -> None:
    stats = LinkStats(late_replies=2, garbage_bytes=1)
    d = stats.as_dict()
    assert d["late_replies"] == 2 and d["garbage_bytes"] == 1 and d["transactions"] == 0
    assert set(d) >= {
        "discarded_bytes",
        "late_replies",
        "garbage_bytes",
        "failed_transactions",
        "consecutive_failures",
        "callback_errors",
    }
    assert all(isinstance(v, int) for v in d.values())


def test_event_kinds_listed() -> None:
    assert set(EVENT_KINDS) >= {
        "retry",
        "crc_error",
        "reply_timeout",
        "discarded_bytes",
        "late_reply",
        "garbage",
        "transaction_failed",
    }


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize("address", [0x7F, 0x88, 0, 255])
def test_address_out_of_range(address: int) -> None:
    with pytest.raises(ValueError, match=r"address=0x[0-9a-f]+.*0x80\.\.0x87") as info:
        RoboClaw("loop://", address=address)
    assert f"{address:#04x}" in str(info.value)
    with pytest.raises(ValueError, match="address"):
        build_write_packet(address, 32)


@pytest.mark.parametrize("address", range(0x80, 0x88))
def test_address_in_range(address: int) -> None:
    assert RoboClaw("loop://", address=address).address == address


def test_address_wrong_type() -> None:
    with pytest.raises(TypeError, match="address"):
        RoboClaw("loop://", address="0x80")  # type: ignore[arg-type]


@pytest.mark.parametrize("duty", [32768, -32768, 40000, -100000])
def test_duty_out_of_range(duty: int) -> None:
    with pytest.raises(ValueError, match=rf"duty={duty} .*-32767\.\.32767"):
        packet_duty_m1(0x80, duty)
    with pytest.raises(ValueError, match=rf"duty_m2={duty} "):
        packet_duty_m1m2(0x80, 0, duty)


def test_duty_float_rejected() -> None:
    with pytest.raises(TypeError, match="duty"):
        packet_duty_m1(0x80, 0.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("seconds", [-0.1, 25.6, math.nan, math.inf])
def test_serial_timeout_out_of_range(seconds: float) -> None:
    with pytest.raises(ValueError, match=r"seconds=.*0\.0\.\.25\.5 s"):
        packet_set_serial_timeout(0x80, seconds)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"retries": -1}, "retries"),
        ({"baudrate": 0}, "baudrate"),
        ({"timeout_margin": -0.01}, "timeout_margin"),
    ],
)
def test_link_parameters_validated(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        RoboClaw("loop://", **kwargs)


@pytest.mark.parametrize("value", [0.0, 0.0005, -0.02, 10.5, math.nan, math.inf])
@pytest.mark.parametrize("cls", [RoboClaw, CoilDriver])
def test_reply_timeout_validated(cls: type, value: float) -> None:
    with pytest.raises(
        ValueError,
        match=r"reply_timeout=.* s is out of range; allowed range is "
        r"0\.001\.\.10\.0 s",
    ) as info:
        cls("loop://", reply_timeout=value)
    assert repr(float(value)) in str(info.value)


@pytest.mark.parametrize("cls", [RoboClaw, CoilDriver])
def test_reply_timeout_type_checked(cls: type) -> None:
    with pytest.raises(TypeError, match="reply_timeout"):
        cls("loop://", reply_timeout="0.02")


def test_explicit_reply_timeout_is_used_for_every_reply() -> None:
    link = RoboClaw("loop://", baudrate=9600, timeout_margin=0.5, reply_timeout=0.015)
    assert link.fixed_reply_timeout == 0.015
    assert link.reply_timeout(1) == link.reply_timeout(50) == 0.015
    assert RoboClaw("loop://").fixed_reply_timeout is None


@pytest.mark.parametrize("value", [0, -1, 101, 1000])
def test_max_consecutive_failures_range(value: int) -> None:
    with pytest.raises(
        ValueError,
        match=rf"max_consecutive_failures={value} is out of range; allowed range is 1\.\.100",
    ):
        CoilDriver("loop://", max_consecutive_failures=value)


@pytest.mark.parametrize("value", [2.0, True, "3", None])
def test_max_consecutive_failures_type(value: object) -> None:
    with pytest.raises(TypeError, match="max_consecutive_failures"):
        CoilDriver("loop://", max_consecutive_failures=value)  # type: ignore[arg-type]


def test_driver_options_accepted() -> None:
    clock = VirtualClock()
    driver = CoilDriver("loop://", max_consecutive_failures=1, reply_timeout=0.01, clock=clock)
    assert driver.max_consecutive_failures == 1 and driver.clock is clock
    assert driver.link.fixed_reply_timeout == 0.01
    assert CoilDriver("loop://").max_consecutive_failures == 3
    with pytest.raises(TypeError, match="clock"):
        CoilDriver("loop://", clock=object())  # type: ignore[arg-type]


def test_on_event_must_be_callable() -> None:
    with pytest.raises(TypeError, match="on_event"):
        RoboClaw("loop://", on_event=42)  # type: ignore[arg-type]
    link = RoboClaw("loop://")
    assert link.on_event is None
    link.on_event = print
    assert link.on_event is print
    with pytest.raises(TypeError, match="on_event"):
        link.on_event = "print"  # type: ignore[assignment]
    link.on_event = None
    driver = CoilDriver("loop://")
    driver.on_event = print
    assert driver.link.on_event is print


def test_reply_timeout_scales_with_baud() -> None:
    slow = RoboClaw("loop://", baudrate=9600, timeout_margin=0.01)
    fast = RoboClaw("loop://", baudrate=115200, timeout_margin=0.01)
    assert slow.reply_timeout(6) == pytest.approx(6 * 10 / 9600 + 0.01)
    assert fast.reply_timeout(6) == pytest.approx(6 * 10 / 115200 + 0.01)
    assert slow.reply_timeout(50) > slow.reply_timeout(6) > fast.reply_timeout(6)


def test_closed_link_validates_first_then_refuses() -> None:
    link = RoboClaw("loop://")
    with pytest.raises(ValueError):
        link.duty_m1(99999)
    with pytest.raises(RoboClawConnectionError, match="not open"):
        link.duty_m1(0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"max_duty": 0.0, "max_current": 1.0}, "max_duty"),
        ({"max_duty": 1.5, "max_current": 1.0}, "max_duty"),
        ({"max_duty": math.nan, "max_current": 1.0}, "max_duty"),
        ({"max_duty": 0.5, "max_current": 0.0}, "max_current"),
        ({"max_duty": 0.5, "max_current": -2.0}, "max_current"),
        ({"max_duty": 0.5, "max_current": math.inf}, "max_current"),
    ],
)
def test_coil_limits_validated(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        CoilLimits(**kwargs)


@pytest.mark.parametrize("timeout", [0.2, 0.29, 0.51, 1.0])
def test_controller_timeout_range(timeout: float) -> None:
    with pytest.raises(ValueError, match=r"controller_timeout=.*0\.3\.\.0\.5"):
        CoilDriver("loop://", controller_timeout=timeout)


# ----------------------------------------------------------------------------- loop://


def test_loopback_echo_is_a_bad_acknowledgement() -> None:
    # On loop:// the first byte read back is our own address byte, 0x80 -- not 0xFF.
    with RoboClaw("loop://", timeout_margin=0.005, retries=2) as link:
        with pytest.raises(RoboClawProtocolError, match="expected 0xFF, got 0x80"):
            link.duty_m1(0)
        # A bad acknowledgement is garbage: counted and retried, then the command fails.
        assert link.stats.attempts == 3 and link.stats.retries == 2
        assert link.stats.garbage_bytes == 3
        # Before attempts 2 and 3 the rest of the previous 6-byte echo was discarded.
        assert link.stats.discarded_bytes == 2 * 5
        assert link.stats.late_replies == 0
        assert link.stats.failed_transactions == 1


def test_loopback_read_times_out_after_retries() -> None:
    # A read request is 2 bytes; the 6-byte reply never completes on loop://.
    with RoboClaw("loop://", timeout_margin=0.005, retries=2) as link:
        with pytest.raises(RoboClawTimeout, match="READ_MOTOR_CURRENTS") as info:
            link.read_currents()
        assert link.stats.attempts == 3
        assert link.stats.retries == 2
        assert link.stats.timeouts == 3
        assert any("3 attempt" in note for note in info.value.__notes__)


def test_open_failure_is_a_connection_error(tmp_path) -> None:
    with pytest.raises(RoboClawConnectionError, match="cannot open"):
        RoboClaw(str(tmp_path / "no-such-tty")).open()
