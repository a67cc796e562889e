"""Byte-level emulator of a RoboClaw driving two Helmholtz coils, served on a pty.

The emulator opens a pseudo-terminal pair with :func:`os.openpty`, keeps the master
side and serves the RoboClaw packet-serial protocol on it from a background thread.
The driver opens the slave side by name (``RoboClawEmulator.start()`` returns it), e.g.
``RoboClaw(port).open()``, exactly as it would open ``/dev/ttyACM0``.

Behaviour, following the RoboClaw user manual:

* Bytes are parsed one at a time.  A partial packet is discarded when more than
  ``inter_byte_timeout`` (10 ms) passes between two bytes.
* Packets are framed, checked and answered as :mod:`magswim.lab.roboclaw.protocol`
  describes: a bad CRC gets no reply at all, a good write is executed and acknowledged.
* Unsupported commands and packets for another address get silence; the rest of such a
  packet is skipped up to the next inter-byte gap.
* Serial timeout (command 14, units of 100 ms, 0 = off): when no valid packet has
  arrived for that long, both duties are set to 0 and :data:`STATUS_SERIAL_TIMEOUT` is
  set in the status word until the next duty command.  The stop happens at the
  controller's own time, ``last_valid + timeout``, however late the service thread
  notices it: the duties are zero from that instant (the R-L decay starts there) and
  :attr:`RoboClawEmulator.timeout_stops` records that instant.
* E-stop (:meth:`RoboClawEmulator.estop`, or :meth:`~RoboClawEmulator.schedule_estop`
  for a given clock time): both outputs go to zero at once and :data:`STATUS_E_STOP`
  (``StatusFlag.E_STOP``) is set in the status word.  While it is latched, duty commands
  are acknowledged, as the real controller does, but have no effect.
  :meth:`~RoboClawEmulator.release_estop` clears it; the outputs stay at zero until the
  next duty command.

Supported commands: 14, 15, 21, 24, 32, 33, 34, 49 and 90.  Command numbers, data
lengths, scales and status bits come from :mod:`magswim.lab.roboclaw.protocol`, the
module the driver uses, so the two can not disagree (importing it needs no pyserial).

Clock: everything that is *experiment* time -- the coil physics, the serial timeout,
the timestamps of received packets, the E-stop schedule -- reads one
:class:`~magswim.lab.clock.Clock` (default: the monotonic wall clock).  On a
:class:`~magswim.lab.clock.VirtualClock` a test moves time itself, so the physics and
the timeout stop are exact whatever the machine's load.  Wire timing -- the inter-byte
gap and the delay of delayed replies -- is not experiment time and stays on
``time.monotonic``.

Physics: each channel is an R-L coil fed by the H-bridge,
``dI/dt = (duty * V_batt - R * I) / L``, advanced with the exact exponential solution
``I(t0 + dt) = I_inf + (I(t0) - I_inf) exp(-dt R / L)``, ``I_inf = duty V_batt / R``,
over elapsed clock time whenever the duty changes or a current is read.  Command 49
reports each current in the protocol's signed counts, saturating at the int16 limits.

Fault injection (thread-safe, usable while the driver runs):

* one-shot: :meth:`~RoboClawEmulator.drop_replies`,
  :meth:`~RoboClawEmulator.corrupt_replies`, :meth:`~RoboClawEmulator.delay_replies`
  (replies written later, without blocking the parser; later replies queue behind),
  :meth:`~RoboClawEmulator.inject_garbage` (random bytes before the next reply),
  :meth:`~RoboClawEmulator.go_silent` / :meth:`~RoboClawEmulator.resume`,
  :meth:`~RoboClawEmulator.disconnect`, and :meth:`~RoboClawEmulator.set_status_bits` /
  :meth:`~RoboClawEmulator.clear_status_bits` for controller error flags;
* random: :meth:`~RoboClawEmulator.set_fault_rates` gives per-reply probabilities of a
  drop, a delay, a corruption and a garbage byte, drawn from ``random.Random(seed)``:
  four draws per reply, whether or not a fault results, so a seeded run with the same
  packets has the same fault sequence (:attr:`~RoboClawEmulator.faults`).

Counters of every fault are attributes and are gathered by
:meth:`~RoboClawEmulator.counters`.  Every valid packet received is recorded in
:attr:`~RoboClawEmulator.received` with its clock time.

``main()`` is the entry point of ``magswim lab emulate``: it prints the port path first
on stdout and serves until Ctrl-C (exit status 0).  Options besides the electrical
model: ``--fault drop:P``, ``--fault delay:DURATION:P`` (``30ms``, ``0.03s``; default
30 ms), ``--fault corrupt:P``, ``--fault garbage:P`` (repeatable, one per kind),
``--estop-at T`` (E-stop ``T`` seconds after start: ``2``, ``2s``, ``500ms``),
``--seed N``, and ``--status`` / ``--no-status``: a one-line live status on stderr
(duties, currents, status word, packets, fault counters), refreshed at 5 Hz, shown by
default only when stderr is a terminal.  A bad value prints one line
``magswim lab emulate: error: ...`` and exits with status 2 before the pty is opened.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import re
import select
import struct
import sys
import threading
import time
import tty
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import TextIO

from ._crc import crc16_ccitt
from .clock import Clock, as_clock
from .roboclaw.protocol import (
    ACK,
    ADDRESS_MAX,
    ADDRESS_MIN,
    CURRENT_LSB,
    DUTY_MAX,
    FIRMWARE_MAX_BYTES,
    INTER_BYTE_TIMEOUT,
    READ_DATA_BYTES,
    SERIAL_TIMEOUT_LSB,
    SERIAL_TIMEOUT_MAX,
    VOLTAGE_LSB,
    WRITE_DATA_BYTES,
    Command,
    StatusFlag,
)

__all__ = [
    "CoilModel",
    "ReceivedCommand",
    "RoboClawEmulator",
    "STATUS_E_STOP",
    "STATUS_SERIAL_TIMEOUT",
    "main",
]

STATUS_SERIAL_TIMEOUT = 0x4000_0000
"""Status bit the emulator sets after a serial-timeout stop.

Emulator-specific: the manual's status table has no serial-timeout bit, so an unused
bit (outside the error mask ``0x0000FFFF``) was chosen.  Cleared by the next duty
command."""

STATUS_E_STOP = int(StatusFlag.E_STOP)
"""Status bit of a latched E-stop (the manual's ``E-Stop``, ``StatusFlag.E_STOP``)."""

_ACK = bytes((ACK,))
_VOLT_COUNTS = round(1 / VOLTAGE_LSB)
"""Counts per volt of the battery-voltage reply (10)."""
_TIMEOUT_COUNTS = round(1 / SERIAL_TIMEOUT_LSB)
"""Counts per second of the serial-timeout setting (10)."""
_VOLTAGE_MAX = 0xFFFF / _VOLT_COUNTS
"""Largest battery voltage an unsigned 16-bit reply can carry, volts (6553.5)."""
_FIRMWARE_MAX_CHARS = FIRMWARE_MAX_BYTES - 2
"""Longest firmware text, characters (its ``"\\n\\0"`` terminator excluded)."""

_DUTY_COMMANDS = frozenset({Command.DUTY_M1, Command.DUTY_M2, Command.DUTY_M1M2})
# Write commands: WRITE_DATA_BYTES (data bytes between the command byte and the CRC).
# Read commands: READ_DATA_BYTES; the request is [address, command] only.

_MAX_REPLY_DELAY = 10.0
"""Longest reply delay accepted, seconds."""

_FAULT_KINDS = ("drop", "delay", "corrupt", "garbage")
"""Kinds of reply fault, in the order they are drawn for each reply."""


@dataclass(frozen=True)
class CoilModel:
    """Electrical model of one coil pair.

    Parameters
    ----------
    resistance : float
        Series resistance, ohms (> 0).
    inductance : float
        Inductance, henries (> 0).
    """

    resistance: float = 2.0
    inductance: float = 5e-3

    def __post_init__(self) -> None:
        for name in ("resistance", "inductance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} is out of range; allowed range is > 0")

    @property
    def time_constant(self) -> float:
        """``L / R``, seconds."""
        return self.inductance / self.resistance


@dataclass(frozen=True)
class ReceivedCommand:
    """One valid packet the emulator received.

    Attributes
    ----------
    time : float
        Clock time (``clock.now()``, seconds) when the packet's last byte was read.
    address, command : int
        Packet address and command number.
    data : bytes
        Data bytes (CRC excluded).
    raw : bytes
        The whole packet as received (CRC included for writes).
    """

    time: float
    address: int
    command: int
    data: bytes
    raw: bytes


class _Channel:
    """R-L coil integrated exactly between events."""

    def __init__(self, model: CoilModel, t0: float) -> None:
        self.model = model
        self.current = 0.0
        self.duty = 0.0
        self.t = t0

    def advance(self, t: float, v_batt: float) -> float:
        dt = t - self.t
        if dt > 0:
            r, l_ = self.model.resistance, self.model.inductance
            i_inf = self.duty * v_batt / r
            self.current = i_inf + (self.current - i_inf) * math.exp(-dt * r / l_)
            self.t = t
        return self.current

    def set_duty(self, duty: float, t: float, v_batt: float) -> None:
        self.advance(t, v_batt)
        self.duty = duty


def _pair(name: str, value: float | Sequence[float]) -> tuple[float, float]:
    if isinstance(value, int | float):
        return float(value), float(value)
    values = tuple(float(v) for v in value)
    if len(values) != 2:
        raise ValueError(f"{name} must be a number or a pair (M1, M2), got {value!r}")
    return values[0], values[1]


class RoboClawEmulator:
    """RoboClaw emulator on a pty, served by a background thread.

    Parameters
    ----------
    address : int, optional
        Packet-serial address it answers to, ``0x80..0x87`` (default ``0x80``).
    resistance : float or (float, float), optional
        Coil resistance, ohms, for both channels or per channel (default 2 ohm).
    inductance : float or (float, float), optional
        Coil inductance, henries (default 5 mH).
    battery_voltage : float, optional
        Main battery voltage, volts (default 24 V).
    firmware : str, optional
        Version text returned by command 21 (ASCII, at most 46 characters; ``"\\n\\0"``
        is appended).
    serial_timeout : float, optional
        Initial serial timeout, seconds (default 0 = disabled, like a fresh controller).
    inter_byte_timeout : float, optional
        Gap that discards a partial packet, seconds of ``time.monotonic`` (default 0.010).
    poll_interval : float, optional
        Longest sleep of the service loop, seconds (default 0.001); bounds how late a
        serial-timeout stop or a scheduled E-stop (which happen at their own clock time)
        is noticed when nobody observes the emulator, and the lateness of delayed replies.
    clock : Clock, optional
        Clock of the physics, the serial timeout, packet timestamps and the E-stop
        schedule (default: the shared :class:`~magswim.lab.clock.MonotonicClock`).
    seed : int, optional
        Seed of the random fault draws and garbage bytes (default: unpredictable).

    Examples
    --------
    >>> emu = RoboClawEmulator()
    >>> port = emu.start()            # doctest: +SKIP
    >>> link = RoboClaw(port).open()  # doctest: +SKIP
    >>> emu.stop()                    # doctest: +SKIP
    """

    def __init__(
        self,
        *,
        address: int = ADDRESS_MIN,
        resistance: float | Sequence[float] = 2.0,
        inductance: float | Sequence[float] = 5e-3,
        battery_voltage: float = 24.0,
        firmware: str = "USB Roboclaw 2x15a v4.2.8 (magswim emulator)",
        serial_timeout: float = 0.0,
        inter_byte_timeout: float = INTER_BYTE_TIMEOUT,
        poll_interval: float = 0.001,
        clock: Clock | None = None,
        seed: int | None = None,
    ) -> None:
        if not (isinstance(address, int) and ADDRESS_MIN <= address <= ADDRESS_MAX):
            raise ValueError(
                f"address={address!r} is out of range; allowed range is "
                f"{ADDRESS_MIN:#04x}..{ADDRESS_MAX:#04x}"
            )
        rs, ls = _pair("resistance", resistance), _pair("inductance", inductance)
        self._models = (CoilModel(rs[0], ls[0]), CoilModel(rs[1], ls[1]))
        if not (math.isfinite(battery_voltage) and 0 <= battery_voltage <= _VOLTAGE_MAX):
            raise ValueError(
                f"battery_voltage={battery_voltage!r} is out of range; allowed range is "
                f"0..{_VOLTAGE_MAX}"
            )
        text = firmware.encode("ascii") + b"\n\x00"
        if len(text) > FIRMWARE_MAX_BYTES:
            raise ValueError(
                f"firmware text is {len(firmware)} characters; "
                f"at most {_FIRMWARE_MAX_CHARS} allowed"
            )
        if not 0 <= serial_timeout <= SERIAL_TIMEOUT_MAX:
            raise ValueError(
                f"serial_timeout={serial_timeout!r} is out of range; allowed range is "
                f"0..{SERIAL_TIMEOUT_MAX} s"
            )
        if not 0 < inter_byte_timeout < 1:
            raise ValueError(f"inter_byte_timeout={inter_byte_timeout!r} must be in (0, 1) s")
        if not 0 < poll_interval <= 0.1:
            raise ValueError(f"poll_interval={poll_interval!r} must be in (0, 0.1] s")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
            raise ValueError(f"seed={seed!r} must be an integer or None")
        self._address = address
        self._v_batt = float(battery_voltage)
        self._firmware = text
        self._ibt = float(inter_byte_timeout)
        self._poll = float(poll_interval)
        self._clock = as_clock(clock)
        self._seed = seed

        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._disconnect_req = threading.Event()
        self._disconnected = threading.Event()
        self._master: int | None = None
        self._slave: int | None = None
        self._port: str | None = None
        self._error: BaseException | None = None

        t0 = self._clock.now()
        self._started_at = t0
        self._channels = [_Channel(self._models[0], t0), _Channel(self._models[1], t0)]
        self._duty_raw = [0, 0]
        self._timeout_units = round(serial_timeout * _TIMEOUT_COUNTS)
        self._status = 0
        self._last_valid = t0
        self._timed_out = False
        self._received: list[ReceivedCommand] = []
        self._timeout_stops: list[float] = []
        # E-stop
        self._estop = False
        self._estop_at: float | None = None
        self._estop_times: list[float] = []
        # parser (wire time: time.monotonic)
        self._buf = bytearray()
        self._skipping = False
        self._last_byte_t = -math.inf
        # output queue of (due time.monotonic, bytes), written in order by the service loop
        self._out: deque[tuple[float, bytes]] = deque()
        # fault injection
        self._drop = 0
        self._corrupt = 0
        self._delay_n = 0
        self._delay_s = 0.0
        self._garbage = 0
        self._silent = False
        self._rates = {"drop": 0.0, "delay": 0.0, "corrupt": 0.0, "garbage": 0.0}
        self._rate_delay_s = 0.03
        rng = random.Random(seed)
        self._rng = rng  # fault draws: four per reply
        self._rng_bytes = random.Random(rng.getrandbits(64))  # garbage byte values
        self._faults: list[tuple[int, str]] = []
        self._replies = 0
        self._packets = 0
        # counters
        self.crc_errors = 0
        """Packets dropped for a bad CRC."""
        self.partial_discards = 0
        """Partial packets discarded by the inter-byte timeout."""
        self.ignored_packets = 0
        """Packets skipped for an unsupported command or another address."""
        self.dropped_replies = 0
        """Replies withheld (:meth:`drop_replies` or the random drop rate)."""
        self.corrupted_replies = 0
        """Replies altered (:meth:`corrupt_replies` or the random corruption rate)."""
        self.delayed_replies = 0
        """Replies written late (:meth:`delay_replies` or the random delay rate)."""
        self.garbage_bytes = 0
        """Random bytes written outside any reply (:meth:`inject_garbage` or the rate)."""

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> str:
        """Open the pty, start serving and return the slave device path.

        Returns
        -------
        str
            Path the driver should open, e.g. ``"/dev/pts/7"``.
        """
        if self._thread is not None:
            raise RuntimeError("emulator already started")
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes pass unchanged
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._port = os.ttyname(slave)
        with self._lock:
            now = self._clock.now()
            for channel in self._channels:
                channel.t = now
            self._last_valid = now
            self._started_at = now
        self._thread = threading.Thread(
            target=self._serve, name=f"RoboClawEmulator({self._port})", daemon=True
        )
        self._thread.start()
        return self._port

    def stop(self) -> None:
        """Stop serving and close the pty (idempotent)."""
        if self._thread is None:  # never started: nothing to stop, keep start() usable
            self._close_fds()
            return
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._close_fds()

    def __enter__(self) -> RoboClawEmulator:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    @property
    def port(self) -> str | None:
        """Slave device path (``None`` before :meth:`start`)."""
        return self._port

    @property
    def is_running(self) -> bool:
        """Whether the service thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def error(self) -> BaseException | None:
        """Exception that ended the service thread, if any."""
        return self._error

    @property
    def clock(self) -> Clock:
        """The clock of the physics, the serial timeout and the E-stop schedule."""
        return self._clock

    @property
    def started_at(self) -> float:
        """Clock time of :meth:`start` (of construction before that), seconds."""
        with self._lock:
            return self._started_at

    # ------------------------------------------------------------------ fault injection
    def drop_replies(self, n: int = 1) -> None:
        """Execute the next ``n`` valid packets but send no reply to them."""
        with self._lock:
            self._drop = _count("n", n)

    def corrupt_replies(self, n: int = 1) -> None:
        """Flip (XOR 0xFF) the first byte of the next ``n`` replies.

        An acknowledgement becomes ``0x00``; a read reply fails its CRC.
        """
        with self._lock:
            self._corrupt = _count("n", n)

    def delay_replies(self, n: int = 1, seconds: float = 0.03) -> None:
        """Write the next ``n`` replies ``seconds`` later than they would have been.

        The parser is not blocked: packets received meanwhile are executed and answered,
        their replies queued behind the delayed one, in order.

        Parameters
        ----------
        n : int, optional
            Number of replies to delay (>= 0; 0 cancels).
        seconds : float, optional
            Delay of each, seconds of ``time.monotonic`` (wire time), ``0..10``
            (default 0.03).
        """
        n = _count("n", n)
        seconds = _duration("seconds", seconds, _MAX_REPLY_DELAY)
        with self._lock:
            self._delay_n, self._delay_s = n, seconds

    def inject_garbage(self, n_bytes: int = 1) -> None:
        """Write ``n_bytes`` random bytes (not part of any reply) before the next reply.

        The bytes come from the seeded generator.  If the next reply is dropped, they go
        out before the next reply that is written.
        """
        with self._lock:
            self._garbage += _count("n_bytes", n_bytes)

    def set_fault_rates(
        self,
        drop: float = 0.0,
        delay: float = 0.0,
        delay_s: float = 0.03,
        corrupt: float = 0.0,
        garbage: float = 0.0,
    ) -> None:
        """Set per-reply fault probabilities (all 0 turns random faults off).

        For every reply four numbers are drawn from ``random.Random(seed)``, one per
        kind, whatever the rates: a dropped reply is neither delayed, corrupted nor
        preceded by garbage; otherwise each fault applies independently.  A garbage
        fault writes one random byte before the reply.

        Parameters
        ----------
        drop, delay, corrupt, garbage : float, optional
            Probabilities per reply, each in ``0..1``.
        delay_s : float, optional
            Delay of a randomly delayed reply, seconds, ``0..10`` (default 0.03).
        """
        rates = {"drop": drop, "delay": delay, "corrupt": corrupt, "garbage": garbage}
        for name, value in rates.items():
            rates[name] = _probability(name, value)
        delay_s = _duration("delay_s", delay_s, _MAX_REPLY_DELAY)
        with self._lock:
            self._rates = rates
            self._rate_delay_s = delay_s

    @property
    def fault_rates(self) -> dict[str, float]:
        """Per-reply fault probabilities in force, plus ``delay_s`` (seconds)."""
        with self._lock:
            return {**self._rates, "delay_s": self._rate_delay_s}

    @property
    def faults(self) -> list[tuple[int, str]]:
        """Copy of the fault record: ``(reply index, kind)``, oldest first.

        The reply index counts every reply the emulator produced (0 = first), dropped
        ones included; ``kind`` is one of ``"drop"``, ``"garbage"``, ``"corrupt"``,
        ``"delay"`` (several may share an index).  One-shot and random faults both
        appear.
        """
        with self._lock:
            return list(self._faults)

    def go_silent(self) -> None:
        """Stop answering entirely: every incoming byte is ignored (not executed).

        The serial timeout keeps running, so the duties drop to 0 once it expires.
        """
        with self._lock:
            self._silent = True
            self._buf.clear()

    def resume(self) -> None:
        """Undo :meth:`go_silent`."""
        with self._lock:
            self._silent = False

    def disconnect(self, timeout: float = 1.0) -> None:
        """Close the pty master, as if the USB cable were pulled.

        The driver's next read or write fails with a serial-port error.  The physics and
        the serial timeout keep running until :meth:`stop`; queued (delayed) replies are
        lost.

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait for the service thread to close the pty.
        """
        self._disconnect_req.set()
        if self.is_running:
            self._disconnected.wait(timeout)
        else:
            self._close_fds()

    def set_status_bits(self, bits: int) -> None:
        """OR ``bits`` into the status word (e.g. ``StatusFlag.E_STOP``) to fake an error.

        Only the reported word changes; for a real E-stop (outputs off) use
        :meth:`estop`.
        """
        with self._lock:
            self._status |= _status_bits(bits)

    def clear_status_bits(self, bits: int) -> None:
        """Clear ``bits`` in the status word (a latched :meth:`estop` stays latched)."""
        with self._lock:
            self._status &= ~_status_bits(bits)

    @property
    def is_disconnected(self) -> bool:
        """Whether :meth:`disconnect` has taken effect."""
        return self._disconnected.is_set()

    # ------------------------------------------------------------------ E-stop
    def estop(self) -> None:
        """Latch E-stop now: both outputs to zero, :data:`STATUS_E_STOP` set.

        While latched, duty commands are acknowledged but ignored.  No effect if already
        latched.
        """
        with self._lock:
            now = self._clock.now()
            self._check_events(now)
            self._latch_estop(now)

    def release_estop(self) -> None:
        """Clear a latched E-stop; the outputs stay at zero until the next duty command."""
        with self._lock:
            self._check_events(self._clock.now())
            self._estop = False

    def schedule_estop(self, at: float | None) -> None:
        """Latch E-stop when the clock reaches ``at``.

        The E-stop takes effect at clock time ``at`` exactly (the outputs are zero from
        then on), checked by the service loop and by every observation.  A time already
        passed latches at once.  Replaces a pending schedule; ``None`` cancels it.

        Parameters
        ----------
        at : float or None
            Clock time, seconds (same scale as ``clock.now()``).
        """
        if at is not None and not (isinstance(at, int | float) and math.isfinite(at)):
            raise ValueError(f"at={at!r} must be a finite clock time in seconds")
        with self._lock:
            now = self._clock.now()
            self._check_events(now)
            if at is not None and at <= now:
                self._estop_at = None
                self._latch_estop(now)
            else:
                self._estop_at = None if at is None else float(at)

    @property
    def estopped(self) -> bool:
        """Whether E-stop is latched now."""
        with self._lock:
            self._check_events(self._clock.now())
            return self._estop

    @property
    def estop_times(self) -> list[float]:
        """Clock time of each E-stop latch, seconds, oldest first."""
        with self._lock:
            self._check_events(self._clock.now())
            return list(self._estop_times)

    # ------------------------------------------------------------------ observation
    @property
    def received(self) -> list[ReceivedCommand]:
        """Copy of the record of valid packets received, oldest first."""
        with self._lock:
            return list(self._received)

    def clear_record(self) -> None:
        """Forget the record of received packets (the packet counter keeps counting)."""
        with self._lock:
            self._received.clear()

    @property
    def duty_raw(self) -> tuple[int, int]:
        """Duties in force, raw counts ``-32768..32767`` (M1, M2)."""
        with self._lock:
            self._check_events(self._clock.now())
            return self._duty_raw[0], self._duty_raw[1]

    @property
    def duties(self) -> tuple[float, float]:
        """Duties in force as fractions ``-1..1`` (M1, M2)."""
        m1, m2 = self.duty_raw
        return _fraction(m1), _fraction(m2)

    def currents(self) -> tuple[float, float]:
        """Coil currents at ``clock.now()``, amperes (M1, M2), unquantised."""
        with self._lock:
            now = self._clock.now()
            self._check_events(now)
            return (
                self._channels[0].advance(now, self._v_batt),
                self._channels[1].advance(now, self._v_batt),
            )

    @property
    def serial_timeout(self) -> float:
        """Serial timeout in force, seconds (0 = disabled)."""
        with self._lock:
            return self._timeout_units / _TIMEOUT_COUNTS

    @property
    def status(self) -> int:
        """Status word command 90 would return now."""
        with self._lock:
            self._check_events(self._clock.now())
            return self._status_word()

    @property
    def timeout_stops(self) -> list[float]:
        """Clock time of each serial-timeout stop (``last_valid + timeout``), oldest first.

        Each is the first float ``t`` with ``t - last_valid >= timeout``: the exact sum,
        or one unit in the last place above it where the sum rounds down.
        """
        with self._lock:
            self._check_events(self._clock.now())
            return list(self._timeout_stops)

    @property
    def last_valid_time(self) -> float:
        """Clock time of the last valid packet (or of :meth:`start`), seconds."""
        with self._lock:
            return self._last_valid

    @property
    def packets_received(self) -> int:
        """Number of valid packets received (not reset by :meth:`clear_record`)."""
        with self._lock:
            return self._packets

    @property
    def pending_replies(self) -> int:
        """Replies queued for writing (delayed, or behind a delayed one)."""
        with self._lock:
            return len(self._out)

    def counters(self) -> dict[str, int]:
        """All counters at once.

        Returns
        -------
        dict of str to int
            ``packets_received``, ``replies`` (produced, dropped ones included),
            ``crc_errors``, ``partial_discards``, ``ignored_packets``,
            ``dropped_replies``, ``corrupted_replies``, ``delayed_replies``,
            ``garbage_bytes``, ``timeout_stops`` and ``estops`` (latches).
        """
        with self._lock:
            self._check_events(self._clock.now())
            return {
                "packets_received": self._packets,
                "replies": self._replies,
                "crc_errors": self.crc_errors,
                "partial_discards": self.partial_discards,
                "ignored_packets": self.ignored_packets,
                "dropped_replies": self.dropped_replies,
                "corrupted_replies": self.corrupted_replies,
                "delayed_replies": self.delayed_replies,
                "garbage_bytes": self.garbage_bytes,
                "timeout_stops": len(self._timeout_stops),
                "estops": len(self._estop_times),
            }

    @property
    def models(self) -> tuple[CoilModel, CoilModel]:
        """Coil models of M1 and M2."""
        return self._models

    @property
    def battery_voltage(self) -> float:
        """Main battery voltage, volts."""
        return self._v_batt

    # ------------------------------------------------------------------ service loop
    def _close_fds(self) -> None:
        with self._lock:
            for fd in (self._master, self._slave):
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass
            self._master = self._slave = None
            self._out.clear()

    def _serve(self) -> None:
        try:
            while not self._stop.is_set():
                if self._disconnect_req.is_set() and not self._disconnected.is_set():
                    self._close_fds()
                    self._disconnected.set()
                master = self._master
                if master is None:
                    with self._lock:
                        self._check_events(self._clock.now())
                    self._stop.wait(self._poll)
                    continue
                wait = self._poll
                with self._lock:
                    if self._out:
                        wait = max(0.0, min(wait, self._out[0][0] - time.monotonic()))
                ready, _, _ = select.select([master], [], [], wait)
                chunk = b""
                if ready:
                    try:
                        chunk = os.read(master, 1024)
                    except (BlockingIOError, InterruptedError):
                        chunk = b""
                    except OSError:
                        # EIO: no process has the slave open (cannot happen while we hold
                        # our own slave fd, but be robust).
                        time.sleep(self._poll)
                        chunk = b""
                with self._lock:
                    now = self._clock.now()
                    wire = time.monotonic()
                    self._check_events(now)  # a stop due before these bytes comes first
                    for byte in chunk:
                        self._feed(byte, now, wire)
                    self._drain()
        except BaseException as exc:  # pragma: no cover - reported via .error
            self._error = exc
            raise
        finally:
            self._close_fds()

    def _timeout_deadline(self) -> float:
        """First float ``t`` with ``t - last_valid >= timeout``."""
        timeout = self._timeout_units / _TIMEOUT_COUNTS
        t = self._last_valid + timeout
        while t - self._last_valid < timeout:
            t = math.nextafter(t, math.inf)
        return t

    def _check_events(self, now: float) -> None:
        """Apply the serial-timeout stop and a scheduled E-stop due by ``now``, in order.

        Each takes effect at its own clock time, not at ``now``.
        """
        while True:
            t_timeout = math.inf
            if self._timeout_units and not self._timed_out:
                t_timeout = self._timeout_deadline()
            t_estop = math.inf if self._estop_at is None else self._estop_at
            if min(t_timeout, t_estop) > now:
                return
            if t_estop <= t_timeout:
                self._estop_at = None
                self._latch_estop(t_estop)
            else:
                self._timed_out = True
                self._zero_outputs(t_timeout)
                self._status |= STATUS_SERIAL_TIMEOUT
                self._timeout_stops.append(t_timeout)

    def _zero_outputs(self, t: float) -> None:
        for channel in self._channels:
            channel.set_duty(0.0, t, self._v_batt)
        self._duty_raw = [0, 0]

    def _latch_estop(self, t: float) -> None:
        if self._estop:
            return
        self._estop = True
        self._zero_outputs(t)
        self._estop_times.append(t)

    def _status_word(self) -> int:
        return self._status | (STATUS_E_STOP if self._estop else 0)

    def _feed(self, byte: int, t: float, wire: float) -> None:
        if self._silent:
            return
        if (self._buf or self._skipping) and wire - self._last_byte_t > self._ibt:
            if self._buf:
                self.partial_discards += 1
            self._buf.clear()
            self._skipping = False
        self._last_byte_t = wire
        if self._skipping:
            return
        buf = self._buf
        buf.append(byte)
        if buf[0] != self._address:
            self._ignore()
            return
        if len(buf) < 2:
            return
        command = buf[1]
        if command in READ_DATA_BYTES:
            raw = bytes(buf)
            buf.clear()
            self._accept(t, command, b"", raw)
            self._send(self._read_reply(command, t, raw))
        elif command in WRITE_DATA_BYTES:
            n_data = WRITE_DATA_BYTES[command]
            if len(buf) < 2 + n_data + 2:
                return
            raw = bytes(buf)
            buf.clear()
            body, crc = raw[:-2], int.from_bytes(raw[-2:], "big")
            if crc16_ccitt(body) != crc:
                self.crc_errors += 1
                return
            self._accept(t, command, body[2:], raw)
            self._execute_write(command, body[2:], t)
            self._send(_ACK)
        else:
            self._ignore()

    def _ignore(self) -> None:
        self.ignored_packets += 1
        self._buf.clear()
        self._skipping = True

    def _accept(self, t: float, command: int, data: bytes, raw: bytes) -> None:
        self._received.append(ReceivedCommand(t, self._address, command, data, raw))
        self._packets += 1
        self._last_valid = t
        self._timed_out = False

    def _set_duty(self, index: int, raw: int, t: float) -> None:
        self._duty_raw[index] = raw
        self._channels[index].set_duty(_fraction(raw), t, self._v_batt)

    def _execute_write(self, command: int, data: bytes, t: float) -> None:
        if command == Command.SET_SERIAL_TIMEOUT:
            self._timeout_units = data[0]
            return
        if command in _DUTY_COMMANDS and self._estop:
            return  # acknowledged, but the outputs stay off while E-stop is latched
        if command == Command.DUTY_M1:
            (m1,) = struct.unpack(">h", data)
            self._set_duty(0, m1, t)
        elif command == Command.DUTY_M2:
            (m2,) = struct.unpack(">h", data)
            self._set_duty(1, m2, t)
        elif command == Command.DUTY_M1M2:
            m1, m2 = struct.unpack(">hh", data)
            self._set_duty(0, m1, t)
            self._set_duty(1, m2, t)
        self._status &= ~STATUS_SERIAL_TIMEOUT

    def _read_reply(self, command: int, t: float, request: bytes) -> bytes:
        if command == Command.READ_MOTOR_CURRENTS:
            counts = []
            for channel in self._channels:
                amps = channel.advance(t, self._v_batt)
                counts.append(max(-32768, min(32767, round(amps / CURRENT_LSB))))
            data = struct.pack(">hh", *counts)
        elif command == Command.READ_MAIN_BATTERY_VOLTAGE:
            data = struct.pack(">H", round(self._v_batt * _VOLT_COUNTS))
        elif command == Command.READ_STATUS:
            data = struct.pack(">I", self._status_word())
        elif command == Command.READ_SERIAL_TIMEOUT:
            data = bytes((self._timeout_units,))
        else:  # Command.READ_FIRMWARE_VERSION
            data = self._firmware
        return data + crc16_ccitt(request + data).to_bytes(2, "big")

    def _send(self, reply: bytes) -> None:
        """Pass one reply through the fault stages and write or queue it."""
        index = self._replies
        self._replies += 1
        rates = self._rates
        u_drop, u_delay, u_corrupt, u_garbage = (self._rng.random() for _ in range(4))
        if self._drop > 0 or u_drop < rates["drop"]:
            if self._drop > 0:
                self._drop -= 1
            self.dropped_replies += 1
            self._faults.append((index, "drop"))
            return
        n_garbage = self._garbage + (1 if u_garbage < rates["garbage"] else 0)
        self._garbage = 0
        if n_garbage:
            self.garbage_bytes += n_garbage
            self._faults.append((index, "garbage"))
        if self._corrupt > 0 or u_corrupt < rates["corrupt"]:
            if self._corrupt > 0:
                self._corrupt -= 1
            self.corrupted_replies += 1
            self._faults.append((index, "corrupt"))
            reply = bytes((reply[0] ^ 0xFF,)) + reply[1:]
        delay = 0.0
        if self._delay_n > 0:
            self._delay_n -= 1
            delay = self._delay_s
        elif u_delay < rates["delay"]:
            delay = self._rate_delay_s
        if delay > 0:
            self.delayed_replies += 1
            self._faults.append((index, "delay"))
        garbage = self._rng_bytes.randbytes(n_garbage) if n_garbage else b""
        self._emit(garbage + reply, delay)

    def _emit(self, data: bytes, delay: float) -> None:
        if self._master is None:
            return
        due = time.monotonic() + delay
        if self._out:
            due = max(due, self._out[-1][0])  # in order, behind anything already queued
        if self._out or delay > 0:
            self._out.append((due, data))
        else:
            self._write(data)

    def _drain(self) -> None:
        out = self._out
        while out and out[0][0] <= time.monotonic():
            self._write(out.popleft()[1])

    def _write(self, data: bytes) -> None:
        master = self._master
        if master is None:
            return
        try:
            os.write(master, data)
        except OSError:
            pass  # nobody reading / buffer full: the reply is lost, as on a real line


def _fraction(raw: int) -> float:
    return max(-1.0, min(1.0, raw / DUTY_MAX))


def _status_bits(bits: int) -> int:
    value = int(bits)
    if not 0 <= value <= 0xFFFF_FFFF:
        raise ValueError(f"bits={bits!r} is out of range; allowed range is 0..0xFFFFFFFF")
    return value


def _count(name: str, n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise ValueError(f"{name}={n!r} is out of range; allowed range is >= 0 (integer)")
    return n


def _probability(name: str, p: float) -> float:
    if isinstance(p, bool) or not isinstance(p, int | float) or not 0 <= p <= 1:
        raise ValueError(f"{name}={p!r} is out of range; allowed range is 0..1")
    return float(p)


def _duration(name: str, seconds: float, maximum: float) -> float:
    if (
        isinstance(seconds, bool)
        or not isinstance(seconds, int | float)
        or not 0 <= seconds <= maximum
    ):
        raise ValueError(f"{name}={seconds!r} is out of range; allowed range is 0..{maximum:g} s")
    return float(seconds)


# --------------------------------------------------------------------------- CLI

_DURATION_RE = re.compile(
    r"\s*(?P<value>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(?P<unit>ms|s)?\s*"
)


class _UsageError(ValueError):
    """A bad command-line value; the message is the whole error line after ``error:``."""


def _parse_duration(text: str) -> float | None:
    """``"2"``, ``"2s"``, ``"500ms"``, ``"0.03s"`` -> seconds; ``None`` if not a duration."""
    match = _DURATION_RE.fullmatch(text)
    if match is None:
        return None
    value = float(match["value"])
    return value / 1000 if match["unit"] == "ms" else value


def _parse_faults(specs: Sequence[str]) -> dict[str, float]:
    """``--fault`` values -> keyword arguments of :meth:`RoboClawEmulator.set_fault_rates`.

    Raises
    ------
    _UsageError
        For an unknown kind, a malformed value, a kind given twice, or a probability or
        duration out of range.
    """
    rates: dict[str, float] = {}
    for spec in specs:
        where = f"--fault {spec!r}"
        kind, _, rest = spec.partition(":")
        kind = kind.strip().lower()
        if kind not in _FAULT_KINDS:
            raise _UsageError(
                f"{where}: unknown fault {kind!r}; allowed faults are " + ", ".join(_FAULT_KINDS)
            )
        if kind in rates:
            raise _UsageError(f"{where}: fault {kind!r} is given more than once")
        parts = rest.split(":") if rest else []
        usage = "DURATION:PROBABILITY or delay:PROBABILITY" if kind == "delay" else "PROBABILITY"
        if not 1 <= len(parts) <= (2 if kind == "delay" else 1):
            raise _UsageError(f"{where}: expected {kind}:{usage}")
        if len(parts) == 2:
            delay_s = _parse_duration(parts[0])
            if delay_s is None:
                raise _UsageError(
                    f"{where}: delay {parts[0]!r} is not a duration (e.g. 30ms, 0.03s)"
                )
            if not 0 <= delay_s <= _MAX_REPLY_DELAY:
                raise _UsageError(
                    f"{where}: delay {delay_s:g} s is out of range; allowed range is "
                    f"0..{_MAX_REPLY_DELAY:g} s"
                )
            rates["delay_s"] = delay_s
        try:
            p = float(parts[-1])
        except ValueError:
            raise _UsageError(f"{where}: probability {parts[-1]!r} is not a number") from None
        if not 0 <= p <= 1:
            raise _UsageError(f"{where}: probability {p:g} is out of range; allowed range is 0..1")
        rates[kind] = p
    return rates


def _parse_estop_at(text: str | None) -> float | None:
    if text is None:
        return None
    seconds = _parse_duration(text)
    if seconds is None:
        raise _UsageError(f"--estop-at {text!r}: not a duration (e.g. 2, 2s, 500ms)")
    if not (math.isfinite(seconds) and seconds >= 0):
        raise _UsageError(
            f"--estop-at {text!r}: {seconds:g} s is out of range; allowed range is >= 0 s"
        )
    return seconds


def _status_line(emulator: RoboClawEmulator) -> str:
    """One-line live status: duties, currents, status word, packets and fault counters."""
    m1, m2 = emulator.duties
    i1, i2 = emulator.currents()
    c = emulator.counters()
    line = (
        f"duty M1 {m1:+.3f} M2 {m2:+.3f} | I1 {i1:+7.3f} A I2 {i2:+7.3f} A | "
        f"status 0x{emulator.status:08X} | rx {c['packets_received']} | "
        f"drop {c['dropped_replies']} delay {c['delayed_replies']} "
        f"corrupt {c['corrupted_replies']} garbage {c['garbage_bytes']} B "
        f"crc-err {c['crc_errors']} timeout-stops {c['timeout_stops']}"
    )
    if emulator.estopped:
        line += " | E-STOP"
    return line


class _StatusWriter:
    """Rewrites one line on ``stream`` with a carriage return."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self._width = 0

    def write(self, line: str) -> None:
        pad = max(0, self._width - len(line))
        self._width = len(line)
        self._stream.write("\r" + line + " " * pad)
        self._stream.flush()

    def finish(self) -> None:
        if self._width:
            self._stream.write("\n")
            self._stream.flush()


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="magswim lab emulate",
        description="Serve an emulated RoboClaw (two R-L coils) on a pseudo-terminal. "
        "Prints the port path, then serves until Ctrl-C.",
    )
    parser.add_argument(
        "--address",
        type=lambda s: int(s, 0),
        default=ADDRESS_MIN,
        help=f"packet-serial address, {ADDRESS_MIN:#04x}..{ADDRESS_MAX:#04x} "
        f"(default {ADDRESS_MIN:#04x})",
    )
    parser.add_argument(
        "--resistance", type=float, default=2.0, help="coil resistance, ohm (default 2)"
    )
    parser.add_argument(
        "--inductance", type=float, default=5e-3, help="coil inductance, H (default 0.005)"
    )
    parser.add_argument(
        "--battery-voltage", type=float, default=24.0, help="main battery voltage, V (default 24)"
    )
    parser.add_argument(
        "--serial-timeout",
        type=float,
        default=0.0,
        help="initial serial timeout, s (default 0 = off)",
    )
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND:[DELAY:]P",
        help="random reply fault with probability P per reply (repeatable, one per kind): "
        "drop:P, delay:DURATION:P (e.g. delay:30ms:0.01; default 30 ms), corrupt:P, "
        "garbage:P (one random byte before the reply)",
    )
    parser.add_argument(
        "--estop-at",
        metavar="T",
        default=None,
        help="latch E-stop T after start (2, 2s, 500ms)",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed of the random faults (reproducible runs)"
    )
    parser.add_argument(
        "--status",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="live one-line status on stderr (default: only when stderr is a terminal)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the emulator from the command line (``magswim lab emulate``).

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 after Ctrl-C, 1 if the emulator stopped on an error, 2 for bad
        arguments (checked before the pty is opened).
    """
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        rates = _parse_faults(args.fault)
        estop_at = _parse_estop_at(args.estop_at)
        emulator = RoboClawEmulator(
            address=args.address,
            resistance=args.resistance,
            inductance=args.inductance,
            battery_voltage=args.battery_voltage,
            serial_timeout=args.serial_timeout,
            seed=args.seed,
        )
        emulator.set_fault_rates(**rates)
    except ValueError as exc:
        print(f"magswim lab emulate: error: {exc}", file=sys.stderr)
        return 2
    show_status = sys.stderr.isatty() if args.status is None else args.status
    status = _StatusWriter(sys.stderr)
    try:  # from here on Ctrl-C is a clean exit, however early it comes
        port = emulator.start()
        print(port, flush=True)
        if estop_at is not None:
            emulator.schedule_estop(emulator.started_at + estop_at)
        while emulator.is_running:
            emulator.clear_record()  # nobody reads it here: keep a long session's memory flat
            if show_status:
                status.write(_status_line(emulator))
            time.sleep(0.2)
    except KeyboardInterrupt:
        return 0
    finally:
        emulator.stop()
        if show_status:
            status.finish()
    print(f"magswim lab emulate: emulator stopped: {emulator.error!r}", file=sys.stderr)
    return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
