"""The Helmholtz-coil driver on one RoboClaw: M1 feeds the X coil pair, M2 the Y pair.

:class:`CoilDriver` is the state machine the rest of the package uses (the *FieldDriver*
role) on top of a :class:`~magswim.lab.roboclaw.link.RoboClaw` link: SI units (amperes,
seconds), duties as fractions in ``-1..1`` (sent as ``round(d * 32767)``), explicit
states (:class:`CoilState`), limits (:class:`CoilLimits`: ``|duty|`` and ``|current|``
per channel) that are checked before any byte is written, a host heartbeat watched by a
daemon thread, the controller's own serial timeout as a second guard, and a safe stop
(duty 0 on both coils) on every error.

Safe states: :meth:`CoilDriver.safe` commands duty 0 and returns to ``IDLE`` (or to
``FAULT`` when the controller does not acknowledge).  The driver faults -- duty 0 first,
then ``FAULT`` -- on a port failure, over-current, an error status bit while arming, a
lost host heartbeat, an exception inside its ``with`` block, or
``max_consecutive_failures`` failed link transactions in a row; only
:meth:`CoilDriver.reset_fault` leaves ``FAULT``.
"""

from __future__ import annotations

import enum
import threading
from dataclasses import dataclass
from types import TracebackType

from ..clock import Clock, as_clock
from ._checks import check_int, check_real
from .errors import (
    CoilDriverError,
    CoilOvercurrentError,
    CoilStateError,
    RoboClawConnectionError,
    RoboClawError,
    RoboClawProtocolError,
)
from .events import EventCallback
from .link import RoboClaw
from .protocol import ADDRESS_MIN, DUTY_MAX, STATUS_ERROR_MASK, StatusFlag

__all__ = [
    "CoilDriver",
    "CoilLimits",
    "CoilState",
    "MAX_CONSECUTIVE_FAILURES_RANGE",
]

MAX_CONSECUTIVE_FAILURES_RANGE = (1, 100)
"""Allowed ``max_consecutive_failures`` of :class:`CoilDriver`."""


class CoilState(enum.Enum):
    """States of :class:`CoilDriver`.

    ``DISCONNECTED`` -> :meth:`~CoilDriver.connect` -> ``IDLE`` -> :meth:`~CoilDriver.arm`
    -> ``ARMED`` -> :meth:`~CoilDriver.set_duty` -> ``RUNNING``.  :meth:`~CoilDriver.safe`
    returns to ``IDLE``; ``max_consecutive_failures`` failed link transactions in a row, a
    port failure, over-current, a lost host heartbeat or an exception in a ``with`` block
    go to ``FAULT``, which only :meth:`~CoilDriver.reset_fault` leaves.
    """

    DISCONNECTED = "disconnected"
    IDLE = "idle"
    ARMED = "armed"
    RUNNING = "running"
    FAULT = "fault"


@dataclass(frozen=True)
class CoilLimits:
    """Limits a :class:`CoilDriver` enforces while armed.

    Parameters
    ----------
    max_duty : float
        Largest allowed ``|duty|`` per channel, a fraction in ``(0, 1]``.
    max_current : float
        Largest allowed ``|current|`` per coil, amperes, in ``(0, 327.67]``.  A reading
        above it makes the driver go safe and fault.

    Raises
    ------
    ValueError
        If a limit is out of range or not finite.
    """

    max_duty: float
    max_current: float

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check both limits; raise ``ValueError`` naming the bad one."""
        duty = check_real("max_duty", self.max_duty, 0.0, 1.0)
        if duty <= 0.0:
            raise ValueError(f"max_duty={duty!r} is out of range; allowed range is (0, 1]")
        current = check_real("max_current", self.max_current, 0.0, 327.67, unit=" A")
        if current <= 0.0:
            raise ValueError(
                f"max_current={current!r} A is out of range; allowed range is (0, 327.67] A"
            )


_CONTROLLER_TIMEOUT_RANGE = (0.3, 0.5)


class CoilDriver:
    """Helmholtz-coil driver: RoboClaw M1 = X coil pair, M2 = Y coil pair.

    Parameters
    ----------
    url : str
        Serial URL of the controller (see :class:`RoboClaw`).
    address, baudrate, retries, timeout_margin, reply_timeout, on_event
        Passed to :class:`RoboClaw`.  ``on_event`` also receives ``"fault"`` events
        (with ``reason``) from the driver.
    controller_timeout : float, optional
        Serial timeout programmed into the controller by :meth:`connect`, seconds, in
        ``[0.3, 0.5]`` (default 0.4 s; the device resolution is 100 ms).  If the host stops
        sending valid packets for this long the controller itself stops both coils, which
        covers a crashed or frozen host process.
    host_timeout : float or None, optional
        Host heartbeat, seconds of ``clock`` time (default 0.1 s = five 20 ms control
        periods).  A daemon watchdog thread commands duty 0 and faults the driver when it
        is ``RUNNING`` and neither :meth:`set_duty` nor :meth:`heartbeat` has been called
        for this long.  ``None`` disables the watchdog thread (the controller timeout still
        applies).
    max_consecutive_failures : int, optional
        Failed link transactions in a row (commands whose every attempt failed) after
        which the driver faults, ``1..100`` (default 3).  Below it a failed
        :meth:`set_duty`, :meth:`heartbeat`, :meth:`read_currents` or :meth:`read_status`
        re-raises the :class:`RoboClawError` and leaves the state as it was; a successful
        transaction resets the count.  ``1`` faults on the first failure.
    clock : Clock or None, optional
        Clock of experiment time (:mod:`magswim.lab.clock`); the host heartbeat's age is
        measured on it (default: the shared monotonic clock).  With a
        :class:`~magswim.lab.clock.VirtualClock` the watchdog still polls in real time
        but compares virtual ages.  Wire timeouts always use ``time.monotonic``.

    Notes
    -----
    Heartbeat design: the watchdog is a daemon thread (started by :meth:`connect`,
    stopped by :meth:`close`) rather than a method the loop must remember to call,
    because a hung control loop cannot call anything.  The control loop proves it is
    alive by calling :meth:`set_duty` every period, or :meth:`heartbeat` when the duty
    does not change; :meth:`heartbeat` re-sends the last duty so the controller's own
    serial timeout is fed as well.  A call that fails on the link still proves the host
    alive; if a :meth:`set_duty` from ``ARMED`` fails, its duty may nevertheless be in
    force, so the watchdog then watches ``ARMED`` too.

    Which failures fault: port errors (:class:`RoboClawConnectionError`: a disconnected
    device) and over-current at once; other link failures after
    ``max_consecutive_failures`` in a row (so one late or garbled reply does not stop a
    run); any link failure in :meth:`arm`.

    Use as a context manager::

        with CoilDriver("/dev/ttyACM0") as coils:
            coils.arm(CoilLimits(max_duty=0.5, max_current=3.0))
            coils.set_duty(0.2, -0.1)

    ``__exit__`` always calls :meth:`safe` (duty 0 on both coils); on an exception inside
    the block the driver faults first.  If ``__enter__`` connected, ``__exit__`` also
    closes the port.  All methods are thread-safe.
    """

    def __init__(
        self,
        url: str,
        *,
        address: int = ADDRESS_MIN,
        baudrate: int = 38400,
        retries: int = 2,
        timeout_margin: float = 0.02,
        controller_timeout: float = 0.4,
        host_timeout: float | None = 0.1,
        reply_timeout: float | None = None,
        max_consecutive_failures: int = 3,
        clock: Clock | None = None,
        on_event: EventCallback | None = None,
    ) -> None:
        lo, hi = _CONTROLLER_TIMEOUT_RANGE
        self._controller_timeout = round(
            check_real("controller_timeout", controller_timeout, lo, hi, unit=" s"), 1
        )
        if host_timeout is None:
            self._host_timeout: float | None = None
        else:
            self._host_timeout = check_real("host_timeout", host_timeout, 0.005, 10.0, unit=" s")
        nlo, nhi = MAX_CONSECUTIVE_FAILURES_RANGE
        self._max_failures = check_int(
            "max_consecutive_failures", max_consecutive_failures, nlo, nhi
        )
        self._clock = as_clock(clock)
        self._link = RoboClaw(
            url,
            address=address,
            baudrate=baudrate,
            retries=retries,
            timeout_margin=timeout_margin,
            reply_timeout=reply_timeout,
            on_event=on_event,
        )
        self._lock = threading.RLock()
        self._state = CoilState.DISCONNECTED
        self._limits: CoilLimits | None = None
        self._duty = (0.0, 0.0)
        self._fault_reason: str | None = None
        self._firmware: str | None = None
        self._last_host = self._clock.now()
        self._maybe_driving = False  # a set_duty from ARMED failed: its duty may be in force
        self._link_errors = 0
        self._tolerated_failures = 0
        self._faults = 0
        self._watchdog: threading.Thread | None = None
        self._watchdog_stop = threading.Event()
        self._owns_connection = False

    # ------------------------------------------------------------------ properties
    @property
    def state(self) -> CoilState:
        """Current :class:`CoilState`."""
        return self._state

    @property
    def link(self) -> RoboClaw:
        """The underlying :class:`RoboClaw` link."""
        return self._link

    @property
    def limits(self) -> CoilLimits | None:
        """Limits in force while armed, else ``None``."""
        return self._limits

    @property
    def duty(self) -> tuple[float, float]:
        """Last duty pair acknowledged by the controller, fractions ``(dx, dy)``."""
        return self._duty

    @property
    def fault_reason(self) -> str | None:
        """Why the driver is in ``FAULT`` (``None`` otherwise)."""
        return self._fault_reason

    @property
    def firmware(self) -> str | None:
        """Firmware version read by :meth:`connect`."""
        return self._firmware

    @property
    def controller_timeout(self) -> float:
        """Serial timeout programmed into the controller, seconds."""
        return self._controller_timeout

    @property
    def host_timeout(self) -> float | None:
        """Host heartbeat timeout, seconds of :attr:`clock` time (``None``: no watchdog)."""
        return self._host_timeout

    @property
    def max_consecutive_failures(self) -> int:
        """Failed transactions in a row after which the driver faults."""
        return self._max_failures

    @property
    def clock(self) -> Clock:
        """The clock the host heartbeat is measured on."""
        return self._clock

    @property
    def on_event(self) -> EventCallback | None:
        """The link's event callback (see :data:`EVENT_KINDS`); settable."""
        return self._link.on_event

    @on_event.setter
    def on_event(self, callback: EventCallback | None) -> None:
        self._link.on_event = callback

    def link_health(self) -> dict[str, int | str | None]:
        """Counters of the link and of the driver, for run logs.

        Returns
        -------
        dict
            The :class:`LinkStats` counters (:meth:`LinkStats.as_dict`) plus
            ``driver_link_errors`` (driver operations that raised a link error),
            ``driver_tolerated_failures`` (of those, the ones that did not fault),
            ``driver_faults`` (times the driver went to ``FAULT``),
            ``max_consecutive_failures``, ``state`` (the :class:`CoilState` value) and
            ``fault_reason``.  JSON-serialisable.
        """
        with self._lock:
            health: dict[str, int | str | None] = dict(self._link.stats.as_dict())
            health.update(
                driver_link_errors=self._link_errors,
                driver_tolerated_failures=self._tolerated_failures,
                driver_faults=self._faults,
                max_consecutive_failures=self._max_failures,
                state=self._state.value,
                fault_reason=self._fault_reason,
            )
            return health

    # ------------------------------------------------------------------ helpers
    def _require(self, *states: CoilState, action: str) -> None:
        if self._state not in states:
            allowed = ", ".join(s.value for s in states)
            hint = ""
            if self._state is CoilState.FAULT:
                hint = f" (fault: {self._fault_reason}; call reset_fault() then arm())"
            raise CoilStateError(
                f"cannot {action} in state {self._state.value!r}{hint}; allowed in: {allowed}"
            )

    def _zero(self) -> bool:
        """Command duty 0 on both coils; return whether the controller acknowledged."""
        try:
            self._link.duty_m1m2(0, 0)
        except RoboClawError:
            return False
        self._duty = (0.0, 0.0)
        self._maybe_driving = False
        return True

    def _fault(self, reason: str) -> None:
        # Stop first, then publish FAULT: whoever sees FAULT knows the stop was attempted.
        ok = self._zero()
        self._limits = None
        self._maybe_driving = False
        self._fault_reason = reason if ok else f"{reason}; duty 0 NOT acknowledged"
        self._state = CoilState.FAULT
        self._faults += 1
        self._link._emit("fault", reason=self._fault_reason)

    def _link_failed(self, action: str, exc: RoboClawError) -> None:
        self._fault(f"{action} failed: {type(exc).__name__}: {exc}")
        exc.add_note(f"CoilDriver went to state 'fault' ({self._fault_reason})")

    def _link_error(self, action: str, exc: RoboClawError) -> None:
        """Fault, or tolerate ``exc`` while fewer than the allowed failures are in a row."""
        self._link_errors += 1
        if self._state is CoilState.FAULT:
            return
        run = self._link.stats.consecutive_failures
        if isinstance(exc, RoboClawConnectionError) or run >= self._max_failures:
            self._link_failed(action, exc)
            return
        self._tolerated_failures += 1
        exc.add_note(
            f"CoilDriver stays in state {self._state.value!r}: {run} of "
            f"{self._max_failures} consecutive failed transactions before a fault"
        )

    # ------------------------------------------------------------------ lifecycle
    def connect(self) -> str:
        """Open the link, stop both coils, program the serial timeout, read firmware.

        Returns
        -------
        str
            The firmware version string.

        Raises
        ------
        CoilStateError
            If not ``DISCONNECTED``.
        RoboClawError
            If the controller cannot be reached; the driver stays ``DISCONNECTED``.
        """
        with self._lock:
            self._require(CoilState.DISCONNECTED, action="connect")
            try:
                self._link.open()
                self._link.duty_m1m2(0, 0)
                self._link.set_serial_timeout(self._controller_timeout)
                readback = self._link.read_serial_timeout()
                if abs(readback - self._controller_timeout) > 1e-9:
                    raise RoboClawProtocolError(
                        f"serial timeout read back as {readback} s, "
                        f"expected {self._controller_timeout} s"
                    )
                self._firmware = self._link.read_firmware_version()
            except BaseException:
                self._link.close()
                raise
            self._duty = (0.0, 0.0)
            self._limits = None
            self._fault_reason = None
            self._maybe_driving = False
            self._state = CoilState.IDLE
            self._start_watchdog()
            return self._firmware

    def close(self) -> None:
        """Go safe (best effort), stop the watchdog and close the port (idempotent)."""
        self._stop_watchdog()
        with self._lock:
            if self._state is not CoilState.DISCONNECTED:
                self.safe()
            self._link.close()
            self._state = CoilState.DISCONNECTED
            self._limits = None

    def arm(self, limits: CoilLimits) -> None:
        """Validate ``limits``, check the controller status and arm.

        Parameters
        ----------
        limits : CoilLimits
            Duty and current limits enforced until the next :meth:`safe` or fault.

        Raises
        ------
        TypeError, ValueError
            If ``limits`` is not a valid :class:`CoilLimits` (checked before any I/O).
        CoilStateError
            Unless ``IDLE`` or ``ARMED`` (after a fault call :meth:`reset_fault` first).
        CoilDriverError
            If the controller reports an error status bit (the driver faults).
        RoboClawError
            On a link failure (the driver faults: arming needs a working link).
        """
        if not isinstance(limits, CoilLimits):
            raise TypeError(f"limits must be a CoilLimits, got {type(limits).__name__}")
        limits.validate()
        with self._lock:
            self._require(CoilState.IDLE, CoilState.ARMED, action="arm")
            try:
                status = self._link.read_status()
                self._link.duty_m1m2(0, 0)
            except RoboClawError as exc:
                self._link_errors += 1
                self._link_failed("arm", exc)
                raise
            if status & STATUS_ERROR_MASK:
                flags = StatusFlag(status & STATUS_ERROR_MASK)
                self._fault(f"controller reports error status {status:#010x} ({flags!r})")
                raise CoilDriverError(f"cannot arm: {self._fault_reason}")
            self._duty = (0.0, 0.0)
            self._limits = limits
            self._maybe_driving = False
            self._last_host = self._clock.now()
            self._state = CoilState.ARMED

    def reset_fault(self) -> None:
        """Leave ``FAULT`` for ``IDLE`` after confirming duty 0 with the controller.

        Raises
        ------
        CoilStateError
            If not in ``FAULT``.
        RoboClawError
            If the controller does not acknowledge duty 0 (the driver stays in ``FAULT``;
            after a disconnect, :meth:`close` and :meth:`connect` again).
        """
        with self._lock:
            self._require(CoilState.FAULT, action="reset_fault")
            self._link.duty_m1m2(0, 0)
            self._duty = (0.0, 0.0)
            self._fault_reason = None
            self._limits = None
            self._maybe_driving = False
            self._state = CoilState.IDLE

    def safe(self) -> bool:
        """Command duty 0 on both coils (command 34 with zeros) and disarm.

        Goes to ``IDLE`` if the controller acknowledges, else to ``FAULT``; a driver
        already in ``FAULT`` stays there.  Never raises for link errors, so it is safe
        to call from ``finally`` blocks.

        Returns
        -------
        bool
            Whether the controller acknowledged duty 0 (``False`` when disconnected).
        """
        with self._lock:
            if self._state is CoilState.DISCONNECTED:
                return False
            ok = self._zero()
            self._limits = None
            if self._state is not CoilState.FAULT:
                if ok:
                    self._state = CoilState.IDLE
                else:
                    self._state = CoilState.FAULT
                    self._fault_reason = "safe(): duty 0 NOT acknowledged"
                    self._faults += 1
                    self._link._emit("fault", reason=self._fault_reason)
            return ok

    def __enter__(self) -> CoilDriver:
        with self._lock:
            if self._state is CoilState.DISCONNECTED:
                self.connect()
                self._owns_connection = True
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            with self._lock:
                if exc_type is not None and self._state in (CoilState.ARMED, CoilState.RUNNING):
                    self._fault(f"exception inside 'with' block: {exc_type.__name__}: {exc}")
                self.safe()
        finally:
            if self._owns_connection:
                self._owns_connection = False
                self.close()

    # ------------------------------------------------------------------ control
    def set_duty(self, dx: float, dy: float) -> None:
        """Command the duty of the X (M1) and Y (M2) coils.

        Parameters
        ----------
        dx, dy : float
            Duty fractions; ``|d| <= limits.max_duty`` (at most 1).  Sent as
            ``round(d * 32767)`` with command 34.

        Raises
        ------
        TypeError, ValueError
            If a duty is not a finite number within the limits (nothing is written).
        CoilStateError
            Unless ``ARMED`` or ``RUNNING``.
        RoboClawError
            On a link failure.  The driver faults on a port error or once
            ``max_consecutive_failures`` transactions in a row have failed; below that it
            stays in its state (``duty`` keeps the last acknowledged pair) and the caller
            may go on.
        """
        fx = check_real("dx", dx, -1.0, 1.0)
        fy = check_real("dy", dy, -1.0, 1.0)
        with self._lock:
            self._require(CoilState.ARMED, CoilState.RUNNING, action="set_duty")
            limits = self._limits
            assert limits is not None
            for name, value in (("dx", fx), ("dy", fy)):
                if abs(value) > limits.max_duty:
                    raise ValueError(
                        f"{name}={value!r} exceeds the armed limit; allowed range is "
                        f"{-limits.max_duty!r}..{limits.max_duty!r}"
                    )
            raw_x, raw_y = round(fx * DUTY_MAX), round(fy * DUTY_MAX)
            try:
                self._link.duty_m1m2(raw_x, raw_y)
            except RoboClawError as exc:
                if self._state is CoilState.ARMED:
                    self._maybe_driving = True
                self._last_host = self._clock.now()
                self._link_error("set_duty", exc)
                raise
            self._duty = (fx, fy)
            self._last_host = self._clock.now()
            self._maybe_driving = False
            self._state = CoilState.RUNNING

    def heartbeat(self) -> None:
        """Tell the watchdog the host is alive; re-send the last duty.

        Call once per control period when :meth:`set_duty` is not called.  In ``IDLE``
        it does nothing; in ``ARMED``/``RUNNING`` it re-sends the current duty (feeding
        the controller's serial timeout too).

        Raises
        ------
        CoilStateError
            In ``FAULT`` or ``DISCONNECTED``.
        RoboClawError
            On a link failure (the driver faults as described in :meth:`set_duty`).
        """
        with self._lock:
            self._require(CoilState.IDLE, CoilState.ARMED, CoilState.RUNNING, action="heartbeat")
            if self._state is CoilState.IDLE:
                return
            fx, fy = self._duty
            try:
                self._link.duty_m1m2(round(fx * DUTY_MAX), round(fy * DUTY_MAX))
            except RoboClawError as exc:
                self._last_host = self._clock.now()
                self._link_error("heartbeat", exc)
                raise
            self._last_host = self._clock.now()

    def read_currents(self) -> tuple[float, float]:
        """Read the X and Y coil currents.

        Returns
        -------
        tuple of float
            ``(i_x, i_y)`` in amperes (10 mA resolution).

        Raises
        ------
        CoilStateError
            If ``DISCONNECTED``.
        CoilOvercurrentError
            If armed and a current exceeds ``limits.max_current`` (the driver faults).
        RoboClawError
            On a link failure (the driver faults as described in :meth:`set_duty`).
        """
        with self._lock:
            self._require(
                CoilState.IDLE,
                CoilState.ARMED,
                CoilState.RUNNING,
                CoilState.FAULT,
                action="read_currents",
            )
            try:
                currents = self._link.read_currents()
            except RoboClawError as exc:
                self._link_error("read_currents", exc)
                raise
            limits = self._limits
            if (
                self._state in (CoilState.ARMED, CoilState.RUNNING)
                and limits is not None
                and max(abs(currents[0]), abs(currents[1])) > limits.max_current
            ):
                self._fault(
                    f"over-current: measured ({currents[0]:.2f}, {currents[1]:.2f}) A, "
                    f"limit {limits.max_current} A"
                )
                raise CoilOvercurrentError(str(self._fault_reason), currents=currents)
            return currents

    def read_status(self) -> int:
        """Read the controller's 32-bit status word (command 90).

        The driver does not act on the bits: callers classify them with
        :data:`STATUS_STOP_MASK` and name them with :func:`decode_status`.

        Returns
        -------
        int
            The status word (``0`` = normal); see :class:`StatusFlag`.

        Raises
        ------
        CoilStateError
            If ``DISCONNECTED``.
        RoboClawError
            On a link failure (the driver faults as described in :meth:`set_duty`).
        """
        with self._lock:
            self._require(
                CoilState.IDLE,
                CoilState.ARMED,
                CoilState.RUNNING,
                CoilState.FAULT,
                action="read_status",
            )
            try:
                return self._link.read_status()
            except RoboClawError as exc:
                self._link_error("read_status", exc)
                raise

    # ------------------------------------------------------------------ watchdog
    def _start_watchdog(self) -> None:
        if self._host_timeout is None or self._watchdog is not None:
            return
        self._watchdog_stop = threading.Event()
        self._watchdog = threading.Thread(
            target=self._watchdog_loop,
            args=(self._watchdog_stop, self._host_timeout),
            name=f"CoilDriver-watchdog({self._link.url})",
            daemon=True,
        )
        self._watchdog.start()

    def _stop_watchdog(self) -> None:
        thread, self._watchdog = self._watchdog, None
        self._watchdog_stop.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join()

    def _watchdog_loop(self, stop: threading.Event, host_timeout: float) -> None:
        # Polls in real time; the age is measured on the driver's clock (maybe virtual).
        period = max(0.002, host_timeout / 5.0)
        while not stop.wait(period):
            with self._lock:
                if stop.is_set():
                    return
                age = self._clock.now() - self._last_host
                driving = self._state is CoilState.RUNNING or (
                    self._state is CoilState.ARMED and self._maybe_driving
                )
                if driving and age > host_timeout:
                    self._fault(
                        f"host heartbeat lost: no set_duty()/heartbeat() for {age:.3f} s "
                        f"(host_timeout {host_timeout} s)"
                    )
