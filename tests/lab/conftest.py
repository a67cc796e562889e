"""Fixtures for the RoboClaw link / emulator tests: real bytes through a real pty."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator

import pytest

from magswim.lab.emulator import RoboClawEmulator
from magswim.lab.roboclaw import CoilDriver, RoboClaw

if not sys.platform.startswith(("linux", "darwin")):  # pragma: no cover
    pytest.skip("pty-based tests need a POSIX system", allow_module_level=True)

BAUD = 115200
# Generous reply margin (200 ms): the emulator thread shares the interpreter with the test,
# and CI reruns these tests with both cores saturated (a 30 ms margin was exceeded there).
MARGIN = 0.2
CONTROLLER_TIMEOUT = 0.3


@pytest.fixture
def emulator() -> Iterator[RoboClawEmulator]:
    emu = RoboClawEmulator()
    emu.start()
    yield emu
    emu.stop()


@pytest.fixture
def link(emulator: RoboClawEmulator) -> Iterator[RoboClaw]:
    assert emulator.port is not None
    rc = RoboClaw(emulator.port, baudrate=BAUD, timeout_margin=MARGIN).open()
    yield rc
    rc.close()


@pytest.fixture
def coils(emulator: RoboClawEmulator) -> Iterator[CoilDriver]:
    assert emulator.port is not None
    driver = CoilDriver(
        emulator.port,
        baudrate=BAUD,
        timeout_margin=MARGIN,
        controller_timeout=CONTROLLER_TIMEOUT,
        host_timeout=0.1,
    )
    driver.connect()
    yield driver
    driver.close()


@pytest.fixture
def wait_until() -> Callable[..., float]:
    """Poll ``predicate`` every ms; return the time it became true, fail on timeout."""

    def _wait(predicate: Callable[[], bool], timeout: float, what: str = "condition") -> float:
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return time.monotonic()
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout} s waiting for {what}")
            time.sleep(0.001)

    return _wait
