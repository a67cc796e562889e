"""Clocks for the lab: the wall clock a real run keeps, and a virtual clock for tests.

Everything in the lab that measures *experiment* time (the runner's control loop, the
driver's host heartbeat, the emulator's coil physics and serial timeout, the simulated
swimmer, the rendered camera) reads one :class:`Clock`. A real run uses
:class:`MonotonicClock`; a hardware-in-the-loop test uses :class:`VirtualClock`, on which
time advances by exactly one control period per loop iteration whatever the machine's load,
so the test's results are the same on a quiet and on a saturated machine.

Wire timing (a reply's timeout on the serial line, the controller's 10 ms inter-byte gap) is
not experiment time: it stays on ``time.monotonic`` in both modes.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "MonotonicClock", "VirtualClock", "as_clock"]


@runtime_checkable
class Clock(Protocol):
    """What the lab needs of a clock.

    ``now()`` returns seconds on a monotonic scale (its origin is arbitrary);
    ``sleep_until(t)`` returns once ``now() >= t`` and returns ``now()`` then;
    ``virtual`` says whether time is simulated.
    """

    virtual: bool

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> float: ...


class MonotonicClock:
    """The real clock: ``time.monotonic()``, with a sleep that wakes close to its target.

    ``sleep_until`` sleeps in the OS until ``spin`` seconds before the target, then polls
    ``time.monotonic`` (without sleeping) for the last stretch: on a loaded machine an OS
    sleep can overshoot by the scheduler's quantum; the final poll keeps the lateness down to
    the time the thread waits for a core.
    """

    virtual = False

    def __init__(self, spin: float = 0.002):
        if not 0 <= spin <= 0.01:
            raise ValueError(f"spin={spin!r} s is out of range; allowed range is 0..0.01 s")
        self._spin = float(spin)

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> float:
        while True:
            now = time.monotonic()
            left = t - now
            if left <= 0:
                return now
            if left > self._spin:
                time.sleep(left - self._spin)
            else:
                time.sleep(0)


class VirtualClock:
    """Simulated time: ``now()`` only moves when someone sleeps (or calls :meth:`advance`).

    ``sleep_until(t)`` sets the time to ``t`` (if later) and returns at once, so a control loop
    that sleeps until its next period runs as fast as the machine allows while every timed
    quantity (heartbeat ages, coil currents, the swimmer's motion) sees exact periods.
    Thread-safe.

    Parameters
    ----------
    start : float, optional
        Initial time, seconds (default 0).
    """

    virtual = True

    def __init__(self, start: float = 0.0):
        self._t = float(start)
        self._lock = threading.Lock()

    def now(self) -> float:
        with self._lock:
            return self._t

    def sleep_until(self, t: float) -> float:
        with self._lock:
            if t > self._t:
                self._t = float(t)
            return self._t

    def advance(self, dt: float) -> float:
        """Move time forward by ``dt`` >= 0 seconds; return the new time."""
        if not dt >= 0:
            raise ValueError(f"dt={dt!r} s must be >= 0")
        with self._lock:
            self._t += float(dt)
            return self._t


_DEFAULT = MonotonicClock()


def as_clock(clock: Clock | None) -> Clock:
    """``clock``, or the shared :class:`MonotonicClock` when ``None``."""
    if clock is None:
        return _DEFAULT
    if not isinstance(clock, Clock):
        raise TypeError(f"clock must have now(), sleep_until() and virtual, got {clock!r}")
    return clock
