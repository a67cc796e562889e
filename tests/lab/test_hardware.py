"""Tests against a real RoboClaw (opt-in: ``MAGSWIM_HARDWARE=1 MAGSWIM_ROBOCLAW=/dev/ttyACM0
pytest -m hardware tests/lab``). Without ``MAGSWIM_HARDWARE=1`` they are deselected at
collection (tests/conftest.py), not skipped: no CI machine has a controller."""

from __future__ import annotations

import os
import time

import pytest

from magswim.lab.roboclaw import STATUS_ERROR_MASK, CoilDriver, CoilLimits

pytestmark = pytest.mark.hardware


def _port() -> str:
    return os.environ.get("MAGSWIM_ROBOCLAW", "/dev/ttyACM0")


def test_real_controller_connects_and_reads_back_its_serial_timeout():
    with CoilDriver(_port(), controller_timeout=0.4) as drv:
        assert drv.firmware and "Roboclaw" in drv.firmware.replace("RoboClaw", "Roboclaw")
        assert drv.link.read_serial_timeout() == pytest.approx(0.4)
        assert drv.read_status() & STATUS_ERROR_MASK == 0


def test_real_coils_small_duty_then_safe():
    with CoilDriver(_port(), controller_timeout=0.4) as drv:
        drv.arm(CoilLimits(max_duty=0.1, max_current=0.5))
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end:
            drv.set_duty(0.05, -0.05)
            ix, iy = drv.read_currents()
            assert abs(ix) <= 0.5 and abs(iy) <= 0.5
            time.sleep(0.02)
        assert drv.safe()
        assert drv.duty == (0.0, 0.0)
