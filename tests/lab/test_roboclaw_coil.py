"""CoilDriver state machine against the pty emulator: limits, heartbeat, faults."""

from __future__ import annotations

import math
import time

import pytest

from magswim.lab.emulator import RoboClawEmulator
from magswim.lab.roboclaw import (
    STATUS_STOP_MASK,
    CoilDriver,
    CoilDriverError,
    CoilLimits,
    CoilOvercurrentError,
    CoilState,
    CoilStateError,
    RoboClawConnectionError,
    RoboClawCRCError,
    RoboClawError,
    RoboClawProtocolError,
    RoboClawTimeout,
    StatusFlag,
    decode_status,
)

BAUD = 115200
MARGIN = 0.2
CONTROL_PERIOD = 0.020
LIMITS = CoilLimits(max_duty=0.6, max_current=10.0)
ZERO_BOTH = bytes.fromhex("80 22 00 00 00 00")


def make_driver(emulator: RoboClawEmulator, **kwargs) -> CoilDriver:
    assert emulator.port is not None
    options = {
        "baudrate": BAUD,
        "timeout_margin": MARGIN,
        "controller_timeout": 0.3,
        "host_timeout": 0.1,
    }
    options.update(kwargs)
    return CoilDriver(emulator.port, **options)


def last_is_zero_both(emulator: RoboClawEmulator) -> bool:
    return emulator.received[-1].raw[:6] == ZERO_BOTH


# ----------------------------------------------------------------------------- lifecycle


def test_connect_programs_timeout_and_reads_firmware(emulator: RoboClawEmulator) -> None:
    driver = make_driver(emulator, controller_timeout=0.5)
    assert driver.state is CoilState.DISCONNECTED
    firmware = driver.connect()
    try:
        assert firmware == driver.firmware == "USB Roboclaw 2x15a v4.2.8 (magswim emulator)"
        assert driver.state is CoilState.IDLE
        assert emulator.serial_timeout == pytest.approx(0.5)
        assert [r.command for r in emulator.received] == [34, 14, 15, 21]
        assert emulator.received[0].raw[:6] == ZERO_BOTH
        with pytest.raises(CoilStateError, match="connect"):
            driver.connect()
    finally:
        driver.close()
    assert driver.state is CoilState.DISCONNECTED
    assert not driver.link.is_open


def test_connect_failure_leaves_driver_disconnected(emulator: RoboClawEmulator) -> None:
    emulator.go_silent()
    driver = make_driver(emulator)
    with pytest.raises(RoboClawTimeout):
        driver.connect()
    assert driver.state is CoilState.DISCONNECTED
    assert not driver.link.is_open


def test_arm_run_safe(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(LIMITS)
    assert coils.state is CoilState.ARMED and coils.limits == LIMITS
    coils.set_duty(0.25, -0.5)
    assert coils.state is CoilState.RUNNING
    assert emulator.duty_raw == (round(0.25 * 32767), round(-0.5 * 32767))
    assert coils.duty == (0.25, -0.5)
    assert coils.safe() is True
    assert coils.state is CoilState.IDLE and coils.limits is None
    assert emulator.duty_raw == (0, 0)
    assert last_is_zero_both(emulator)


def test_read_currents_in_amperes(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.5, -0.25)
    time.sleep(0.03)  # 12 tau
    ix, iy = coils.read_currents()
    assert ix == pytest.approx(0.5 * 24 / 2, abs=0.02)
    assert iy == pytest.approx(-0.25 * 24 / 2, abs=0.02)


def test_state_guards(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    before = emulator.received
    with pytest.raises(CoilStateError, match="set_duty.*'idle'"):
        coils.set_duty(0.1, 0.1)
    assert emulator.received == before
    disconnected = make_driver(emulator)
    with pytest.raises(CoilStateError):
        disconnected.read_currents()
    with pytest.raises(CoilStateError):
        disconnected.arm(LIMITS)


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("dx", "dy", "error"),
    [
        (0.61, 0.0, ValueError),
        (0.0, -0.7, ValueError),
        (1.5, 0.0, ValueError),
        (math.nan, 0.0, ValueError),
        (0.0, math.inf, ValueError),
        ("0.1", 0.0, TypeError),
    ],
)
def test_set_duty_validated_before_any_byte(
    emulator: RoboClawEmulator, coils: CoilDriver, dx: float, dy: float, error: type
) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.1, 0.1)
    before = emulator.received
    with pytest.raises(error, match="dx|dy"):
        coils.set_duty(dx, dy)
    time.sleep(0.005)
    assert emulator.received == before
    assert coils.state is CoilState.RUNNING  # a rejected value is not a fault
    assert emulator.duty_raw == (round(0.1 * 32767),) * 2


def test_arm_validates_limits_before_any_byte(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    before = emulator.received
    bad = CoilLimits(max_duty=0.5, max_current=1.0)
    object.__setattr__(bad, "max_duty", 2.0)  # sneak past __post_init__
    with pytest.raises(ValueError, match="max_duty"):
        coils.arm(bad)
    with pytest.raises(TypeError, match="CoilLimits"):
        coils.arm({"max_duty": 0.5, "max_current": 1.0})  # type: ignore[arg-type]
    assert emulator.received == before
    assert coils.state is CoilState.IDLE


def test_duty_exactly_at_limit_is_allowed(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(CoilLimits(max_duty=1.0, max_current=20.0))
    coils.set_duty(1.0, -1.0)
    assert emulator.duty_raw == (32767, -32767)


# ----------------------------------------------------------------------------- faults


def test_overcurrent_faults_and_stops(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(CoilLimits(max_duty=0.6, max_current=2.0))
    coils.set_duty(0.5, 0.0)  # 6 A steady state
    time.sleep(0.03)
    with pytest.raises(CoilOvercurrentError, match="over-current") as info:
        coils.read_currents()
    assert info.value.currents is not None and info.value.currents[0] > 2.0
    assert coils.state is CoilState.FAULT
    assert emulator.duty_raw == (0, 0) and last_is_zero_both(emulator)


def test_rearm_after_fault_must_be_explicit(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.2, 0.2)
    n = coils.max_consecutive_failures
    emulator.drop_replies(3 * n)  # every attempt of n transactions in a row
    for _ in range(n):
        with pytest.raises(RoboClawTimeout):
            coils.set_duty(0.3, 0.3)
    assert coils.state is CoilState.FAULT
    with pytest.raises(CoilStateError, match="reset_fault"):
        coils.arm(LIMITS)
    with pytest.raises(CoilStateError):
        coils.set_duty(0.1, 0.1)
    assert coils.safe() is True
    assert coils.state is CoilState.FAULT  # safe() does not clear a fault
    coils.reset_fault()
    assert coils.state is CoilState.IDLE and coils.fault_reason is None
    with pytest.raises(CoilStateError):
        coils.set_duty(0.1, 0.1)  # still needs arm()
    coils.arm(LIMITS)
    coils.set_duty(0.1, 0.1)
    assert coils.state is CoilState.RUNNING


def test_dropped_reply_is_retried_transparently(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    coils.arm(LIMITS)
    emulator.drop_replies(2)  # = retries
    coils.set_duty(0.2, -0.2)
    assert coils.state is CoilState.RUNNING
    assert coils.link.stats.retries == 2
    assert emulator.duty_raw == (round(0.2 * 32767), round(-0.2 * 32767))


def test_dropped_replies_fault_and_go_safe(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.2, 0.2)
    retries_before = coils.link.stats.retries
    assert coils.max_consecutive_failures == 3  # the default
    emulator.drop_replies(3 * 3)
    for k in (1, 2):  # failed transactions below the limit: raised, but no fault
        with pytest.raises(RoboClawTimeout, match="DUTY_M1M2") as info:
            coils.set_duty(0.3, 0.3)
        assert coils.state is CoilState.RUNNING
        assert coils.duty == (0.2, 0.2)  # the last acknowledged duty
        assert coils.link.stats.consecutive_failures == k
        assert f"{k} of 3 consecutive" in " ".join(info.value.__notes__)
    with pytest.raises(RoboClawTimeout, match="DUTY_M1M2") as info:
        coils.set_duty(0.3, 0.3)
    assert coils.link.stats.retries - retries_before == 3 * 2
    assert coils.state is CoilState.FAULT
    assert "fault" in " ".join(info.value.__notes__)
    # the safe stop that followed got through
    assert emulator.duty_raw == (0, 0) and last_is_zero_both(emulator)
    health = coils.link_health()
    assert health["failed_transactions"] == 3 and health["consecutive_failures"] == 0
    assert health["driver_tolerated_failures"] == 2 and health["driver_faults"] == 1
    assert health["state"] == "fault"


@pytest.mark.slow
def test_success_resets_the_failure_count(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.2, 0.2)
    for _ in range(3):  # 2 failures, 1 success, 2 failures, ...: never 3 in a row
        emulator.drop_replies(3 * 2)
        for _ in range(2):
            with pytest.raises(RoboClawTimeout):
                coils.set_duty(0.3, 0.3)
        coils.set_duty(0.25, 0.25)
        assert coils.link.stats.consecutive_failures == 0
    assert coils.state is CoilState.RUNNING
    assert coils.link.stats.failed_transactions == 6
    assert emulator.duty_raw == (round(0.25 * 32767),) * 2


def test_strict_driver_faults_on_first_failure(emulator: RoboClawEmulator) -> None:
    driver = make_driver(emulator, max_consecutive_failures=1)
    driver.connect()
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.2, 0.2)
        emulator.drop_replies(3)
        with pytest.raises(RoboClawTimeout):
            driver.heartbeat()
        assert driver.state is CoilState.FAULT
        assert emulator.duty_raw == (0, 0)
    finally:
        driver.close()


def test_corrupted_ack_is_retried_not_a_fault(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.2, 0.2)
    emulator.corrupt_replies(1)
    coils.set_duty(0.3, 0.3)  # garbled ACK: retried, and the retry is acknowledged
    assert coils.state is CoilState.RUNNING
    assert coils.link.stats.garbage_bytes == 1 and coils.link.stats.retries == 1
    assert emulator.duty_raw == (round(0.3 * 32767),) * 2


def test_corrupted_acks_fault_after_consecutive_failures(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.2, 0.2)
    emulator.corrupt_replies(3 * 3)
    for _ in range(2):
        with pytest.raises(RoboClawProtocolError, match="expected 0xFF, got 0x00"):
            coils.set_duty(0.3, 0.3)
        assert coils.state is CoilState.RUNNING
    with pytest.raises(RoboClawProtocolError, match="expected 0xFF, got 0x00"):
        coils.set_duty(0.3, 0.3)
    assert coils.state is CoilState.FAULT
    assert coils.link.stats.garbage_bytes == 9
    assert emulator.duty_raw == (0, 0) and last_is_zero_both(emulator)


def test_corrupted_replies_are_retried_then_fault(emulator: RoboClawEmulator) -> None:
    # read_currents() does not feed the host heartbeat, and nine garbled replies with their
    # resynchronisations take about 0.1 s here, the host_timeout of the shared fixture: the
    # host watchdog (tested on its own below) is off here, so only the failure count decides
    coils = make_driver(emulator, host_timeout=None)
    coils.connect()
    try:
        coils.arm(LIMITS)
        coils.set_duty(0.2, 0.2)
        n_before = len(emulator.received)
        emulator.corrupt_replies(3 * 3)
        for _ in range(2):
            with pytest.raises(RoboClawCRCError):
                coils.read_currents()
            assert coils.state is CoilState.RUNNING
        with pytest.raises(RoboClawCRCError):
            coils.read_currents()
        commands = [r.command for r in emulator.received[n_before:]]
        assert commands == [49] * 9 + [34]  # 3 x three attempts, then the safe stop
        assert coils.state is CoilState.FAULT
        assert coils.link.stats.crc_errors == 9
        assert emulator.duty_raw == (0, 0)
    finally:
        coils.close()


@pytest.mark.slow
@pytest.mark.parametrize("failures", [1, 3])
@pytest.mark.parametrize("fault", ["silence", "disconnect"])
def test_lost_controller_ends_at_zero_within_period_plus_timeout(
    emulator: RoboClawEmulator, fault: str, failures: int, wait_until
) -> None:
    expected_error = RoboClawTimeout if fault == "silence" else RoboClawConnectionError
    # A port error faults at once; silence after `failures` failed transactions in a row.
    expected_errors = failures if fault == "silence" else 1
    coils = make_driver(emulator, max_consecutive_failures=failures)
    coils.connect()
    try:
        coils.arm(LIMITS)
        t_inject = math.nan
        errors: list[RoboClawError] = []
        for k in range(50):  # a 20 ms control loop that goes on until the driver faults
            if k == 5:
                t_inject = time.monotonic()
                emulator.go_silent() if fault == "silence" else emulator.disconnect()
            try:
                coils.set_duty(0.3, -0.3)
            except RoboClawError as exc:
                errors.append(exc)
                if coils.state is CoilState.FAULT:
                    break
            time.sleep(CONTROL_PERIOD)
        assert len(errors) == expected_errors
        assert all(isinstance(error, expected_error) for error in errors)
        assert coils.state is CoilState.FAULT
        assert coils.link.stats.retries >= 2  # it retried before giving up
        assert "NOT acknowledged" in (coils.fault_reason or "")
        wait_until(lambda: emulator.duty_raw == (0, 0), 10.0, "controller stop")
        # The driver could not reach the controller, so the controller's own serial timeout
        # stopped the coils -- within that timeout of the last valid packet, which came
        # before the fault, however long the driver went on retrying (the emulator's stop
        # time is its timer's, not when its thread noticed).
        t_stop = emulator.timeout_stops[-1]
        assert t_stop - emulator.last_valid_time >= coils.controller_timeout
        assert t_stop - t_inject <= coils.controller_timeout + 1e-9
    finally:
        coils.close()


# ----------------------------------------------------------------------------- heartbeat


def test_host_heartbeat_lost_commands_zero(
    emulator: RoboClawEmulator, coils: CoilDriver, wait_until
) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.3, 0.3)
    t_last = time.monotonic()
    time.sleep(0.05)
    assert coils.state is CoilState.RUNNING  # 50 ms < host_timeout
    t_fault = wait_until(lambda: coils.state is CoilState.FAULT, 1.0, "watchdog")
    # host_timeout + one watchdog period (20 ms) + scheduling slack on a loaded machine
    assert 0.1 <= t_fault - t_last <= 0.1 + 0.02 + 0.08
    assert "heartbeat" in (coils.fault_reason or "")
    assert emulator.duty_raw == (0, 0) and last_is_zero_both(emulator)
    assert emulator.timeout_stops == []  # the host stopped the coils, not the controller


def test_heartbeat_keeps_host_and_controller_alive(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    coils.arm(LIMITS)
    coils.set_duty(0.3, -0.3)
    start = time.monotonic()
    while time.monotonic() - start < 0.45:  # > host_timeout and > controller_timeout
        time.sleep(CONTROL_PERIOD)
        coils.heartbeat()
    assert coils.state is CoilState.RUNNING
    assert emulator.duty_raw == (round(0.3 * 32767), round(-0.3 * 32767))
    assert emulator.timeout_stops == []


def test_watchdog_disabled(emulator: RoboClawEmulator) -> None:
    driver = make_driver(emulator, host_timeout=None)
    driver.connect()
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.2, 0.2)
        time.sleep(0.15)
        assert driver.state is CoilState.RUNNING
    finally:
        driver.close()
    assert emulator.duty_raw == (0, 0)


# ----------------------------------------------------------------------------- context manager


def test_context_manager_goes_safe_on_exception(emulator: RoboClawEmulator) -> None:
    driver = make_driver(emulator)
    with pytest.raises(KeyError):
        with driver as coils:
            coils.arm(LIMITS)
            coils.set_duty(0.4, 0.4)
            assert emulator.duty_raw != (0, 0)
            raise KeyError("control loop bug")
    assert emulator.duty_raw == (0, 0) and last_is_zero_both(emulator)
    assert driver.state is CoilState.DISCONNECTED


def test_context_manager_goes_safe_on_normal_exit(emulator: RoboClawEmulator) -> None:
    with make_driver(emulator) as coils:
        coils.arm(LIMITS)
        coils.set_duty(-0.4, 0.4)
    assert emulator.duty_raw == (0, 0) and last_is_zero_both(emulator)


def test_context_manager_on_connected_driver_faults_on_exception(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    coils.arm(LIMITS)
    with pytest.raises(ZeroDivisionError):
        with coils:
            coils.set_duty(0.2, 0.2)
            _ = 1 / 0
    assert coils.state is CoilState.FAULT  # still connected: re-arming is explicit
    assert "ZeroDivisionError" in (coils.fault_reason or "")
    assert emulator.duty_raw == (0, 0)


def test_arm_refuses_on_controller_error_status(
    emulator: RoboClawEmulator, coils: CoilDriver
) -> None:
    emulator.set_status_bits(StatusFlag.M1_OVERCURRENT_WARNING)  # a warning: arming is fine
    coils.arm(LIMITS)
    assert coils.state is CoilState.ARMED
    emulator.set_status_bits(StatusFlag.E_STOP)
    with pytest.raises(CoilDriverError, match="E_STOP"):
        coils.arm(LIMITS)
    assert coils.state is CoilState.FAULT
    emulator.clear_status_bits(StatusFlag.E_STOP)
    coils.reset_fault()
    coils.arm(LIMITS)
    assert coils.state is CoilState.ARMED


# ----------------------------------------------------------------------------- status, health


def test_read_status_reports_without_acting(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    assert coils.read_status() == 0  # allowed in IDLE
    coils.arm(LIMITS)
    coils.set_duty(0.2, 0.2)
    emulator.set_status_bits(StatusFlag.TEMPERATURE_WARNING)
    word = coils.read_status()
    assert word == StatusFlag.TEMPERATURE_WARNING and not word & STATUS_STOP_MASK
    emulator.set_status_bits(StatusFlag.E_STOP)
    word = coils.read_status()
    assert decode_status(word) == ["E_STOP", "TEMPERATURE_WARNING"]
    assert decode_status(word, STATUS_STOP_MASK) == ["E_STOP"]
    assert coils.state is CoilState.RUNNING  # the caller decides what a stop bit means
    coils.safe()
    emulator.clear_status_bits(StatusFlag.E_STOP | StatusFlag.TEMPERATURE_WARNING)
    assert coils.read_status() == 0


def test_read_status_state_guard(emulator: RoboClawEmulator) -> None:
    with pytest.raises(CoilStateError, match="read_status"):
        make_driver(emulator).read_status()


def test_read_status_failures_count_like_other_commands(emulator: RoboClawEmulator) -> None:
    # without the host watchdog: a read does not feed the heartbeat (see above)
    coils = make_driver(emulator, host_timeout=None)
    coils.connect()
    try:
        coils.arm(LIMITS)
        coils.set_duty(0.2, 0.2)
        emulator.corrupt_replies(3)
        with pytest.raises(RoboClawCRCError):
            coils.read_status()
        assert coils.state is CoilState.RUNNING
        assert coils.link.stats.consecutive_failures == 1
        assert coils.read_status() == 0
        assert coils.link.stats.consecutive_failures == 0
    finally:
        coils.close()


def test_link_health(emulator: RoboClawEmulator, coils: CoilDriver) -> None:
    emulator.drop_replies(1)
    coils.arm(LIMITS)
    health = coils.link_health()
    assert health["retries"] == 1 and health["timeouts"] == 1
    assert health["failed_transactions"] == 0 and health["consecutive_failures"] == 0
    assert health["state"] == "armed" and health["fault_reason"] is None
    assert health["max_consecutive_failures"] == 3
    assert health["driver_link_errors"] == 0 and health["driver_faults"] == 0
    assert set(coils.link.stats.as_dict()) <= set(health)


def test_events_reach_the_caller(emulator: RoboClawEmulator) -> None:
    events: list[tuple[str, dict]] = []
    driver = make_driver(emulator, on_event=lambda kind, **data: events.append((kind, data)))
    driver.connect()
    try:
        driver.arm(LIMITS)
        emulator.drop_replies(1)
        driver.set_duty(0.1, 0.1)
        assert [kind for kind, _ in events] == ["reply_timeout", "retry"]
        assert events[1][1]["command"] == "DUTY_M1M2" and events[1][1]["attempt"] == 2
    finally:
        driver.close()
