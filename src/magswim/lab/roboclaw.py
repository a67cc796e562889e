"""BasicMicro RoboClaw packet-serial link and the Helmholtz-coil driver built on it.

magswim drives two pairs of Helmholtz coils through one RoboClaw: channel M1 feeds the
X coil pair and M2 the Y coil pair.  This module has two layers:

:class:`RoboClaw`
    The byte-level packet-serial link (a thin, strictly validated subset of the
    RoboClaw command set), opened with :func:`serial.serial_for_url` so that device
    names, ``spy://`` tracing URLs and ``loop://`` all work.
:class:`CoilDriver`
    The state machine the rest of the package uses (the *FieldDriver* role): SI units
    (amperes, seconds), duties as fractions in ``-1..1``, explicit states, limits that are
    checked before any byte is written, a host heartbeat and a safe stop on every error.

Protocol summary (BasicMicro "RoboClaw Series User Manual", sections "Packet Serial"
and "Advanced Packet Serial"):

* A packet is ``[address, command, data..., crc_hi, crc_lo]``; the address is
  ``0x80..0x87``.  The CRC is CRC16-CCITT/XMODEM (polynomial 0x1021, initial value 0,
  no reflection, no final XOR) over address, command and data, sent big-endian.
  Multi-byte values are big-endian.
* A *write* command is acknowledged with exactly one ``0xFF`` byte.
* A *read* command is sent as ``[address, command]`` without CRC; the reply is
  ``[data..., crc_hi, crc_lo]`` where the CRC covers the two sent bytes followed by the
  reply data.
* A packet with a bad CRC is ignored by the controller: it simply does not answer.  The
  controller also discards a partial packet when more than 10 ms pass between bytes.

Commands implemented (number, reply):

==== ============================== =================================================
 14  set serial timeout             1 data byte, units of 100 ms (0 disables); ack
 15  read serial timeout            1 byte, units of 100 ms
 21  read firmware version          NUL-terminated text (ends ``"\\n\\0"``), <= 48 bytes
 24  read main battery voltage      unsigned 16-bit, units of 0.1 V
 32  drive M1 with signed duty      signed 16-bit duty; ack
 33  drive M2 with signed duty      signed 16-bit duty; ack
 34  drive M1 and M2, signed duty   two signed 16-bit duties; ack
 49  read motor currents            two 16-bit values, units of 10 mA
 90  read status                    32-bit status word (see below)
==== ============================== =================================================

Choices documented here
-----------------------
Duty range
    The manual gives ``-32768..+32767``; we only accept the symmetric range
    ``-32767..+32767`` so that ``+1`` and ``-1`` map to equal magnitudes.
Status width (command 90)
    Older manuals list a 16-bit status word (and even show it as one byte); current
    firmware (4.2 and later; the manual's newer table runs up to bit mask 0x02000000)
    returns a 32-bit word.  We read **4 bytes**; see :class:`StatusFlag`.  With older
    16-bit firmware the read fails with a CRC/timeout error rather than mis-decoding.
Current sign (command 49)
    The manual only says "10 mA increments".  We decode each value as a
    two's-complement **signed** 16-bit integer: positive current is the direction driven
    by a positive duty, negative current flows in a coil driven with negative duty.  For
    the non-negative currents older firmware reports, signed and unsigned decoding agree
    up to 327.67 A, beyond any RoboClaw rating.
Bad acknowledgement and resynchronisation
    The link resynchronises instead of giving up: a USB controller answers late now and
    then, and a corrupted byte is a line fault, not a reason to stop the rig.

    * Before every attempt the link reads and discards whatever input is waiting (the
      stale tail of an earlier reply, a late acknowledgement), counting the bytes
      (``discarded_bytes``), so a late reply is never taken for the reply to the next
      request.
    * Each write attempt whose ``0xFF`` was not seen (silence or garbage) is remembered
      for :data:`LATE_REPLY_WINDOW` seconds.  ``0xFF`` bytes that such attempts explain
      are *late acknowledgements* (``late_replies``), not errors: the command was
      executed, and every write command here is idempotent (duty, serial timeout).  They
      are accepted right after the acknowledgement of a retry, or discarded as stale
      input at the start of the next attempt or transaction.
    * A byte other than ``0xFF`` where an acknowledgement is expected, or ``0xFF`` bytes
      that no earlier attempt explains, are garbage (``garbage_bytes``): the attempt
      counts as failed and is retried.  Only when every attempt fails does the command
      raise (:class:`RoboClawProtocolError` if the last attempt got garbage).
    * A read reply that fails its CRC is followed by a drain of the line (until
      :data:`INTER_BYTE_TIMEOUT` of silence) before the retry.  The CRC covers the
      request's address and command byte, so a late reply to a different read can not
      pass for the reply to this one.

    Silence, garbage and CRC mismatches are retried ``retries`` times.  Every retry and
    resynchronisation step is counted in :class:`LinkStats` and reported to the optional
    ``on_event`` callback (see :data:`EVENT_KINDS`).
Controller status (command 90)
    :data:`STATUS_STOP_MASK` selects the error bits that mean "stop the run" (E-stop,
    over-temperature, main-voltage-high, logic-voltage, driver-fault and current
    errors); :func:`decode_status` names the set bits.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
import numbers
import struct
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import serial

from ._crc import append_crc, crc16_ccitt
from .clock import Clock, as_clock

try:  # termios.error (tcsetattr, tcflush on a hung-up pty) is not an OSError.
    import termios

    _TERMIOS_ERRORS: tuple[type[BaseException], ...] = (termios.error,)
except ImportError:  # pragma: no cover - non-POSIX
    _TERMIOS_ERRORS = ()

__all__ = [
    "ACK",
    "ADDRESS_MAX",
    "ADDRESS_MIN",
    "BITS_PER_BYTE",
    "CoilDriver",
    "CoilDriverError",
    "CoilLimits",
    "CoilOvercurrentError",
    "CoilState",
    "CoilStateError",
    "Command",
    "DUTY_MAX",
    "EVENT_KINDS",
    "EventCallback",
    "FIRMWARE_MAX_BYTES",
    "INTER_BYTE_TIMEOUT",
    "LATE_REPLY_WINDOW",
    "LinkStats",
    "MAX_CONSECUTIVE_FAILURES_RANGE",
    "REPLY_TIMEOUT_RANGE",
    "RoboClaw",
    "RoboClawCRCError",
    "RoboClawConnectionError",
    "RoboClawError",
    "RoboClawProtocolError",
    "RoboClawTimeout",
    "STATUS_ERROR_MASK",
    "STATUS_STOP_MASK",
    "SERIAL_TIMEOUT_MAX",
    "StatusFlag",
    "build_read_request",
    "build_write_packet",
    "decode_status",
    "packet_duty_m1",
    "packet_duty_m1m2",
    "packet_duty_m2",
    "packet_set_serial_timeout",
]

# --------------------------------------------------------------------------- constants

ADDRESS_MIN = 0x80
"""Lowest packet-serial address (128)."""
ADDRESS_MAX = 0x87
"""Highest packet-serial address (135)."""
DUTY_MAX = 32767
"""Full-scale duty value; accepted duties are ``-DUTY_MAX..+DUTY_MAX``."""
ACK = 0xFF
"""The single byte a RoboClaw sends to acknowledge a write command."""
FIRMWARE_MAX_BYTES = 48
"""Longest firmware-version string (including its ``"\\n\\0"`` terminator)."""
INTER_BYTE_TIMEOUT = 0.010
"""Seconds of line silence after which the controller discards a partial packet."""
SERIAL_TIMEOUT_MAX = 25.5
"""Longest serial timeout the controller supports, seconds (255 x 100 ms)."""
BITS_PER_BYTE = 10
"""Bits on the wire per byte (start + 8 data + stop), used to scale read timeouts."""
CURRENT_LSB = 0.01
"""Amperes per count of the motor-current reply (10 mA)."""
VOLTAGE_LSB = 0.1
"""Volts per count of the battery-voltage reply (0.1 V)."""
SERIAL_TIMEOUT_LSB = 0.1
"""Seconds per count of the serial-timeout setting (100 ms)."""
LATE_REPLY_WINDOW = 1.0
"""Seconds an unanswered write attempt may still be acknowledged late.

A ``0xFF`` that arrives later than this after the attempt it would answer is not credited
as a late acknowledgement (it is still discarded as stale input)."""
_DRAIN_MAX_BYTES = 65536
"""Most bytes one drain reads (a babbling line can not hold the link forever)."""
_DRAIN_MAX_TIME = 0.25
"""Longest a drain of the line after a bad reply may take, seconds."""
REPLY_TIMEOUT_RANGE = (0.001, 10.0)
"""Allowed explicit ``reply_timeout``, seconds."""
MAX_CONSECUTIVE_FAILURES_RANGE = (1, 100)
"""Allowed ``max_consecutive_failures`` of :class:`CoilDriver`."""

EVENT_KINDS = (
    "retry",
    "reply_timeout",
    "crc_error",
    "garbage",
    "discarded_bytes",
    "late_reply",
    "port_error",
    "transaction_failed",
    "fault",
)
"""Event kinds passed to an ``on_event`` callback.

Every event carries ``command`` (the command's name, e.g. ``"DUTY_M1M2"``) except
``"fault"``, which :class:`CoilDriver` emits with ``reason`` when it faults.  Other data:

``retry``
    ``attempt`` (number of the attempt about to be sent, 2 for the first retry), ``why``
    (kind of the previous failure: ``"reply_timeout"``, ``"crc_error"``, ``"garbage"`` or
    ``"port_error"``), ``error`` (its message).
``reply_timeout``
    ``attempt``, ``got`` (bytes received), ``expected`` (text), ``timeout`` (s).
``crc_error``
    ``attempt``, ``received`` and ``computed`` (the two CRC values).
``garbage``
    ``attempt``, ``n`` (bytes), ``data`` (hex).
``discarded_bytes``
    ``attempt``, ``n`` (bytes), ``late`` (how many were late acknowledgements),
    ``where`` (``"stale input"`` or ``"drain after bad reply"``), ``data`` (hex, first
    32 bytes).
``late_reply``
    ``attempt``, ``n`` (acknowledgements), ``where`` (``"stale input"`` or
    ``"after acknowledgement"``).
``port_error``
    ``attempt``, ``error``.
``transaction_failed``
    ``attempts``, ``why``, ``error``, ``consecutive_failures``.
"""

EventCallback = Callable[..., Any]
"""Type of an ``on_event`` callback: ``on_event(kind: str, **data) -> None``."""


class Command(enum.IntEnum):
    """Packet-serial command numbers used by magswim."""

    SET_SERIAL_TIMEOUT = 14
    READ_SERIAL_TIMEOUT = 15
    READ_FIRMWARE_VERSION = 21
    READ_MAIN_BATTERY_VOLTAGE = 24
    DUTY_M1 = 32
    DUTY_M2 = 33
    DUTY_M1M2 = 34
    READ_MOTOR_CURRENTS = 49
    READ_STATUS = 90


class StatusFlag(enum.IntFlag):
    """Bits of the 32-bit status word returned by command 90 (current firmware).

    Bits ``0x000001..0x002000`` are errors (the controller stops the motors), bits from
    ``0x010000`` up are warnings or informational.  Bits not listed here (for example the
    emulator's serial-timeout bit, ``0x40000000``) are kept when decoding.
    """

    NORMAL = 0
    E_STOP = 0x0000_0001
    TEMPERATURE_ERROR = 0x0000_0002
    TEMPERATURE2_ERROR = 0x0000_0004
    MAIN_VOLTAGE_HIGH_ERROR = 0x0000_0008
    LOGIC_VOLTAGE_HIGH_ERROR = 0x0000_0010
    LOGIC_VOLTAGE_LOW_ERROR = 0x0000_0020
    M1_DRIVER_FAULT = 0x0000_0040
    M2_DRIVER_FAULT = 0x0000_0080
    M1_SPEED_ERROR = 0x0000_0100
    M2_SPEED_ERROR = 0x0000_0200
    M1_POSITION_ERROR = 0x0000_0400
    M2_POSITION_ERROR = 0x0000_0800
    M1_CURRENT_ERROR = 0x0000_1000
    M2_CURRENT_ERROR = 0x0000_2000
    M1_OVERCURRENT_WARNING = 0x0001_0000
    M2_OVERCURRENT_WARNING = 0x0002_0000
    MAIN_VOLTAGE_HIGH_WARNING = 0x0004_0000
    MAIN_VOLTAGE_LOW_WARNING = 0x0008_0000
    TEMPERATURE_WARNING = 0x0010_0000
    TEMPERATURE2_WARNING = 0x0020_0000
    S4_TRIGGERED = 0x0040_0000
    S5_TRIGGERED = 0x0080_0000
    SPEED_ERROR_LIMIT_WARNING = 0x0100_0000
    POSITION_ERROR_LIMIT_WARNING = 0x0200_0000


STATUS_ERROR_MASK = 0x0000_FFFF
"""Status bits that are errors; :meth:`CoilDriver.arm` refuses to arm while any is set."""

STATUS_STOP_MASK = int(
    StatusFlag.E_STOP
    | StatusFlag.TEMPERATURE_ERROR
    | StatusFlag.TEMPERATURE2_ERROR
    | StatusFlag.MAIN_VOLTAGE_HIGH_ERROR
    | StatusFlag.LOGIC_VOLTAGE_HIGH_ERROR
    | StatusFlag.LOGIC_VOLTAGE_LOW_ERROR
    | StatusFlag.M1_DRIVER_FAULT
    | StatusFlag.M2_DRIVER_FAULT
    | StatusFlag.M1_CURRENT_ERROR
    | StatusFlag.M2_CURRENT_ERROR
)
"""Status bits that mean "stop the run" (``0x000030FF``).

From the status table of command 90 in the RoboClaw Series User Manual (firmware 4.2 and
later): E-Stop ``0x000001``, Temperature Error ``0x000002``, Temperature 2 Error
``0x000004``, Main Voltage High Error ``0x000008``, Logic Voltage High Error ``0x000010``,
Logic Voltage Low Error ``0x000020``, M1/M2 Driver Fault Error ``0x000040``/``0x000080``,
M1/M2 Current Error ``0x001000``/``0x002000``.  With any of these the controller has
stopped (or will not drive) the coils, so a run's data are no longer what was commanded.

Not included: the speed and position errors (``0x000100..0x000800``, closed-loop velocity
and position modes, which magswim does not use; they are still in
:data:`STATUS_ERROR_MASK`, so :meth:`CoilDriver.arm` refuses them) and every warning bit
from ``0x010000`` up.  The manual has no main-voltage-*low* error bit: a low battery is
only the warning ``MAIN_VOLTAGE_LOW_WARNING`` (``0x080000``), which callers may log.
"""

_STATUS_NAMES = {int(flag): str(flag.name) for flag in StatusFlag if int(flag)}


def decode_status(word: int, mask: int = 0xFFFF_FFFF) -> list[str]:
    """Name the bits set in a command-90 status word.

    Parameters
    ----------
    word : int
        Status word, ``0..0xFFFFFFFF`` (as returned by :meth:`RoboClaw.read_status`).
    mask : int, optional
        Only bits set in ``mask`` are named (default all 32); e.g.
        ``decode_status(word, STATUS_STOP_MASK)`` lists the reasons to stop a run.

    Returns
    -------
    list of str
        :class:`StatusFlag` member names, lowest bit first; a bit the table does not
        define is named by its hex mask, e.g. ``"0x40000000"``.  Empty for a normal
        status.

    Raises
    ------
    TypeError, ValueError
        If ``word`` or ``mask`` is not an integer in ``0..0xFFFFFFFF``.
    """
    word = _check_int("word", word, 0, 0xFFFF_FFFF)
    mask = _check_int("mask", mask, 0, 0xFFFF_FFFF)
    bits = word & mask
    return [_STATUS_NAMES.get(1 << k, f"{1 << k:#010x}") for k in range(32) if bits & (1 << k)]


# --------------------------------------------------------------------------- exceptions


class RoboClawError(Exception):
    """Base class of every link-level RoboClaw failure."""


class RoboClawTimeout(RoboClawError):
    """The controller did not answer (or answered too little) after all retries."""


class RoboClawProtocolError(RoboClawError):
    """The controller answered something the protocol does not allow.

    Raised when every attempt of a write command got garbage where its ``0xFF``
    acknowledgement was expected (see "Bad acknowledgement and resynchronisation" in the
    module notes), or when a read-back does not match what was written.
    """


class RoboClawCRCError(RoboClawProtocolError):
    """Every reply to a read failed its CRC check (after all retries)."""


class RoboClawConnectionError(RoboClawError):
    """The serial port is not open, could not be opened, or failed (e.g. unplugged)."""


class CoilDriverError(RuntimeError):
    """Base class of :class:`CoilDriver` failures that are not link errors."""


class CoilStateError(CoilDriverError):
    """The operation is not allowed in the driver's current :class:`CoilState`."""


class CoilOvercurrentError(CoilDriverError):
    """A measured coil current exceeded ``CoilLimits.max_current``; the driver faulted.

    Parameters
    ----------
    message : str
        What was measured against which limit.
    currents : tuple of float or None, optional
        The measured ``(i_x, i_y)``, amperes, kept as :attr:`currents` for run logs.
    """

    def __init__(self, message: str, currents: tuple[float, float] | None = None) -> None:
        super().__init__(message)
        self.currents = currents


# --------------------------------------------------------------------------- validation


def _check_int(name: str, value: object, lo: int, hi: int, *, hexfmt: bool = False) -> int:
    """Return ``value`` as int after checking its type and the range ``lo..hi``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    ivalue = int(value)
    if not lo <= ivalue <= hi:
        if hexfmt:
            raise ValueError(
                f"{name}={ivalue:#04x} is out of range; allowed range is {lo:#04x}..{hi:#04x}"
            )
        raise ValueError(f"{name}={ivalue} is out of range; allowed range is {lo}..{hi}")
    return ivalue


def _check_real(name: str, value: object, lo: float, hi: float, *, unit: str = "") -> float:
    """Return ``value`` as a finite float in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    fvalue = float(value)
    if not math.isfinite(fvalue) or not lo <= fvalue <= hi:
        raise ValueError(
            f"{name}={fvalue!r}{unit} is out of range; allowed range is {lo!r}..{hi!r}{unit}"
        )
    return fvalue


def _check_reply_timeout(reply_timeout: object) -> float | None:
    if reply_timeout is None:
        return None
    lo, hi = REPLY_TIMEOUT_RANGE
    return _check_real("reply_timeout", reply_timeout, lo, hi, unit=" s")


def _check_address(address: object) -> int:
    return _check_int("address", address, ADDRESS_MIN, ADDRESS_MAX, hexfmt=True)


def _check_duty(name: str, duty: object) -> int:
    return _check_int(name, duty, -DUTY_MAX, DUTY_MAX)


# --------------------------------------------------------------------------- packets


def build_write_packet(address: int, command: int, payload: bytes = b"") -> bytes:
    """Build a complete write packet ``[address, command, payload..., crc_hi, crc_lo]``.

    Parameters
    ----------
    address : int
        Controller address, ``0x80..0x87``.
    command : int
        Command number, ``0..255``.
    payload : bytes, optional
        Big-endian data bytes of the command.

    Returns
    -------
    bytes
        The packet with its CRC16 appended (big-endian).

    Raises
    ------
    ValueError
        If ``address`` or ``command`` is out of range.
    """
    address = _check_address(address)
    command = _check_int("command", command, 0, 255)
    return append_crc(bytes((address, command)) + bytes(payload))


def build_read_request(address: int, command: int) -> bytes:
    """Build the two-byte request ``[address, command]`` of a read command (no CRC).

    Parameters
    ----------
    address : int
        Controller address, ``0x80..0x87``.
    command : int
        Command number, ``0..255``.

    Returns
    -------
    bytes
        ``bytes([address, command])``.
    """
    address = _check_address(address)
    command = _check_int("command", command, 0, 255)
    return bytes((address, command))


def packet_duty_m1(address: int, duty: int) -> bytes:
    """Packet for command 32 (drive M1 with a signed duty, ``-32767..32767``)."""
    duty = _check_duty("duty", duty)
    return build_write_packet(address, Command.DUTY_M1, struct.pack(">h", duty))


def packet_duty_m2(address: int, duty: int) -> bytes:
    """Packet for command 33 (drive M2 with a signed duty, ``-32767..32767``)."""
    duty = _check_duty("duty", duty)
    return build_write_packet(address, Command.DUTY_M2, struct.pack(">h", duty))


def packet_duty_m1m2(address: int, duty_m1: int, duty_m2: int) -> bytes:
    """Packet for command 34 (drive M1 and M2 with signed duties, ``-32767..32767``)."""
    duty_m1 = _check_duty("duty_m1", duty_m1)
    duty_m2 = _check_duty("duty_m2", duty_m2)
    return build_write_packet(address, Command.DUTY_M1M2, struct.pack(">hh", duty_m1, duty_m2))


def packet_set_serial_timeout(address: int, seconds: float) -> bytes:
    """Packet for command 14 (set serial timeout).

    Parameters
    ----------
    address : int
        Controller address, ``0x80..0x87``.
    seconds : float
        Timeout in seconds, ``0..25.5``; rounded to the nearest 100 ms.  ``0`` disables
        the controller's serial timeout.

    Returns
    -------
    bytes
        ``[address, 14, round(seconds / 0.1), crc_hi, crc_lo]``.
    """
    seconds = _check_real("seconds", seconds, 0.0, SERIAL_TIMEOUT_MAX, unit=" s")
    value = round(seconds / SERIAL_TIMEOUT_LSB)
    return build_write_packet(address, Command.SET_SERIAL_TIMEOUT, bytes((value,)))


# --------------------------------------------------------------------------- link


@dataclass
class LinkStats:
    """Counters of a :class:`RoboClaw` link (for diagnostics, run logs and tests).

    Attributes
    ----------
    transactions : int
        Commands completed successfully.
    attempts : int
        Packets sent, retries included.
    retries : int
        Attempts beyond the first of a command.
    timeouts : int
        Attempts that got no (or a too short) reply in time.
    crc_errors : int
        Read replies whose CRC did not match.
    port_errors : int
        Attempts that failed with a serial-port error.
    discarded_bytes : int
        Bytes read and thrown away: stale input found before an attempt, and the line
        drained after a reply that failed its CRC.
    late_replies : int
        Late acknowledgements recognised: ``0xFF`` bytes explained by an earlier write
        attempt whose acknowledgement had not been seen (whether they were accepted right
        after an acknowledgement or discarded as stale input, where they also count in
        ``discarded_bytes``).
    garbage_bytes : int
        Bytes that were neither a valid acknowledgement nor a late one where an
        acknowledgement was expected; each makes its attempt fail.
    failed_transactions : int
        Commands whose every attempt failed (the command raised).
    consecutive_failures : int
        Failed transactions since the last successful one (the current run).
    callback_errors : int
        Exceptions raised by the ``on_event`` callback (swallowed).
    """

    transactions: int = 0
    attempts: int = 0
    retries: int = 0
    timeouts: int = 0
    crc_errors: int = 0
    port_errors: int = 0
    discarded_bytes: int = 0
    late_replies: int = 0
    garbage_bytes: int = 0
    failed_transactions: int = 0
    consecutive_failures: int = 0
    callback_errors: int = 0

    def as_dict(self) -> dict[str, int]:
        """Return the counters as a plain ``{name: count}`` dict (JSON-serialisable)."""
        return dataclasses.asdict(self)


_PORT_ERRORS: tuple[type[BaseException], ...] = (serial.SerialException, OSError) + (
    _TERMIOS_ERRORS
)


def _hex(data: bytes, limit: int = 32) -> str:
    text = data[:limit].hex(" ")
    return text + " ..." if len(data) > limit else text


class RoboClaw:
    """Packet-serial link to one RoboClaw controller.

    Parameters
    ----------
    url : str
        Anything :func:`serial.serial_for_url` accepts: a device (``/dev/ttyACM0``, a pty
        such as ``/dev/pts/5``), ``spy:///dev/ttyACM0?file=trace.txt``, ``loop://``.
    address : int, optional
        Controller address, ``0x80..0x87`` (default ``0x80``).
    baudrate : int, optional
        Line rate in bit/s (default 38400, the RoboClaw factory setting).  Used to scale
        the reply timeout.
    retries : int, optional
        Extra attempts after a silent, garbled or CRC-failed reply (default 2, so three
        packets in all).  ``0..10``.
    timeout_margin : float, optional
        Seconds added to the wire time of the expected reply to get the read timeout
        (default 0.02 s): ``timeout = n_bytes * 10 / baudrate + timeout_margin``.  Unused
        when ``reply_timeout`` is given.
    write_timeout : float, optional
        Seconds a write may block before it counts as a port failure (default 0.5 s).
    reply_timeout : float or None, optional
        Explicit reply timeout, seconds, ``0.001..10``: the time one attempt waits for its
        whole reply, whatever its length (default ``None``: scale with the reply, see
        ``timeout_margin``).  Make it longer than the wire time of the longest reply
        (50 bytes for the firmware version: 13 ms at 38400 bit/s).
    on_event : callable or None, optional
        ``on_event(kind, **data)``, called for every retry, timeout, CRC error, garbage,
        discarded or late byte, port error and failed transaction (see
        :data:`EVENT_KINDS`).  It runs on the calling thread with the link's lock held, so
        it must be quick and must not use the link.  Exceptions it raises are swallowed
        and counted in ``stats.callback_errors``.  Settable later via :attr:`on_event`.

    Notes
    -----
    Before a retry the link waits until at least :data:`INTER_BYTE_TIMEOUT` (+1 ms) has
    passed since its last byte, so that the controller has dropped any partial packet.
    Before every attempt it discards (and counts) the input waiting; see "Bad
    acknowledgement and resynchronisation" in the module notes for late and garbled
    replies.  Wire timing uses ``time.monotonic``.  All methods are thread-safe (one
    transaction at a time).
    """

    def __init__(
        self,
        url: str,
        *,
        address: int = ADDRESS_MIN,
        baudrate: int = 38400,
        retries: int = 2,
        timeout_margin: float = 0.02,
        write_timeout: float = 0.5,
        reply_timeout: float | None = None,
        on_event: EventCallback | None = None,
    ) -> None:
        if not isinstance(url, str) or not url:
            raise TypeError(f"url must be a non-empty string, got {url!r}")
        self._url = url
        self._address = _check_address(address)
        self._baudrate = _check_int("baudrate", baudrate, 50, 10_000_000)
        self._retries = _check_int("retries", retries, 0, 10)
        self._margin = _check_real("timeout_margin", timeout_margin, 0.0, 10.0, unit=" s")
        self._write_timeout = _check_real("write_timeout", write_timeout, 0.001, 60.0, unit=" s")
        self._fixed_timeout = _check_reply_timeout(reply_timeout)
        self._on_event: EventCallback | None = None
        self.on_event = on_event
        self._serial: serial.SerialBase | None = None
        self._current_timeout: float | None = None
        self._last_tx = -math.inf
        self._lock = threading.RLock()
        self._why: RoboClawError | None = None
        self._why_kind = ""
        self._command = ""
        self._attempt = 0
        # Send times (time.monotonic) of write attempts whose 0xFF has not been seen.
        self._unanswered: collections.deque[float] = collections.deque()
        self.stats = LinkStats()

    # ------------------------------------------------------------------ properties
    @property
    def url(self) -> str:
        """The serial URL this link opens."""
        return self._url

    @property
    def address(self) -> int:
        """Controller address (``0x80..0x87``)."""
        return self._address

    @property
    def baudrate(self) -> int:
        """Line rate, bit/s."""
        return self._baudrate

    @property
    def retries(self) -> int:
        """Extra attempts after a silent, garbled or CRC-failed reply."""
        return self._retries

    @property
    def timeout_margin(self) -> float:
        """Seconds added to the reply's wire time to form the read timeout."""
        return self._margin

    @property
    def fixed_reply_timeout(self) -> float | None:
        """The explicit ``reply_timeout``, seconds (``None``: scaled with the reply)."""
        return self._fixed_timeout

    @property
    def on_event(self) -> EventCallback | None:
        """The event callback (see :data:`EVENT_KINDS`), or ``None``; settable."""
        return self._on_event

    @on_event.setter
    def on_event(self, callback: EventCallback | None) -> None:
        if callback is not None and not callable(callback):
            raise TypeError(f"on_event must be callable or None, got {callback!r}")
        self._on_event = callback

    @property
    def is_open(self) -> bool:
        """Whether the serial port is open."""
        return self._serial is not None and bool(self._serial.is_open)

    def reply_timeout(self, n_bytes: int) -> float:
        """Read timeout of one attempt for a reply of ``n_bytes`` bytes, seconds.

        Parameters
        ----------
        n_bytes : int
            Bytes expected, CRC included.

        Returns
        -------
        float
            The explicit ``reply_timeout`` if one was given, else
            ``n_bytes * 10 / baudrate + timeout_margin``.
        """
        if self._fixed_timeout is not None:
            return self._fixed_timeout
        return n_bytes * BITS_PER_BYTE / self._baudrate + self._margin

    # ------------------------------------------------------------------ open / close
    def open(self) -> RoboClaw:
        """Open the serial port.

        Returns
        -------
        RoboClaw
            ``self``, so ``link = RoboClaw(url).open()`` works.

        Raises
        ------
        RoboClawConnectionError
            If the port cannot be opened.
        """
        with self._lock:
            if self.is_open:
                return self
            try:
                self._serial = serial.serial_for_url(
                    self._url,
                    baudrate=self._baudrate,
                    timeout=self.reply_timeout(1),
                    write_timeout=self._write_timeout,
                )
            except _PORT_ERRORS as exc:
                self._serial = None
                raise RoboClawConnectionError(f"cannot open {self._url!r}: {exc}") from exc
            self._current_timeout = self.reply_timeout(1)
            return self

    def close(self) -> None:
        """Close the serial port (idempotent; never raises for a dead port)."""
        with self._lock:
            ser, self._serial = self._serial, None
            if ser is not None:
                try:
                    ser.close()
                except _PORT_ERRORS:
                    pass
                # pyserial's spy:// handler opens its ?file= trace but never closes it.
                trace = getattr(getattr(ser, "formatter", None), "output", None)
                if trace is not None and trace not in (sys.stdout, sys.stderr):
                    try:
                        trace.close()
                    except (OSError, AttributeError):
                        pass

    def __enter__(self) -> RoboClaw:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "open" if self.is_open else "closed"
        return f"RoboClaw({self._url!r}, address={self._address:#04x}, {state})"

    # ------------------------------------------------------------------ transactions
    def _require_port(self) -> serial.SerialBase:
        if self._serial is None or not self._serial.is_open:
            raise RoboClawConnectionError(f"serial port {self._url!r} is not open")
        return self._serial

    def _set_timeout(self, ser: serial.SerialBase, timeout: float) -> None:
        # Changing the timeout reconfigures the tty; only do it when it changes.
        if self._current_timeout != timeout:
            ser.timeout = timeout
            self._current_timeout = timeout

    def _wait_inter_byte_gap(self) -> None:
        remaining = self._last_tx + INTER_BYTE_TIMEOUT + 0.001 - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)

    @staticmethod
    def _command_name(command: int) -> str:
        try:
            return Command(command).name
        except ValueError:
            return f"COMMAND_{command}"

    def _describe(self, command: int) -> str:
        try:
            name = Command(command).name
        except ValueError:
            name = "command"
        return f"{name} ({command}) at address {self._address:#04x} on {self._url!r}"

    def _emit(self, kind: str, **data: object) -> None:
        """Call the event callback; never let it break the link."""
        callback = self._on_event
        if callback is None:
            return
        try:
            callback(kind, **data)
        except Exception:  # noqa: BLE001 - a diagnostics hook must not stop the rig
            self.stats.callback_errors += 1

    def _fail(self, kind: str, error: RoboClawError) -> None:
        """Record why the current attempt failed (``receive`` then returns ``None``)."""
        self._why_kind = kind
        self._why = error

    # ---- reading what is on the line
    def _read_waiting(self, ser: serial.SerialBase, limit: int = _DRAIN_MAX_BYTES) -> bytes:
        """Read the bytes already waiting (``in_waiting`` then ``read``), without blocking."""
        data = b""
        while len(data) < limit:
            n = ser.in_waiting
            if not n:
                break
            chunk = ser.read(min(n, limit - len(data)))
            if not chunk:
                break
            data += chunk
        return data

    def _live_unanswered(self) -> int:
        """Number of recent write attempts whose acknowledgement has not been seen."""
        horizon = time.monotonic() - LATE_REPLY_WINDOW
        while self._unanswered and self._unanswered[0] < horizon:
            self._unanswered.popleft()
        return len(self._unanswered)

    def _credit_late_acks(self, data: bytes) -> int:
        """Count ``data`` as late acknowledgements if unanswered attempts explain it all."""
        if not data or data.count(ACK) != len(data) or len(data) > self._live_unanswered():
            return 0
        for _ in range(len(data)):
            self._unanswered.popleft()
        self.stats.late_replies += len(data)
        return len(data)

    def _discard(self, data: bytes, where: str) -> None:
        if not data:
            return
        self.stats.discarded_bytes += len(data)
        late = self._credit_late_acks(data)
        self._emit(
            "discarded_bytes",
            command=self._command,
            attempt=self._attempt,
            n=len(data),
            late=late,
            where=where,
            data=_hex(data),
        )
        if late:
            self._emit(
                "late_reply", command=self._command, attempt=self._attempt, n=late, where=where
            )

    def _drain_line(self, ser: serial.SerialBase) -> None:
        """Read and discard input until the line has been quiet for the inter-byte gap."""
        data = b""
        start = time.monotonic()
        quiet_since = start
        while len(data) < _DRAIN_MAX_BYTES:
            chunk = self._read_waiting(ser, _DRAIN_MAX_BYTES - len(data))
            now = time.monotonic()
            if chunk:
                data += chunk
                quiet_since = now
            elif now - quiet_since >= INTER_BYTE_TIMEOUT or now - start >= _DRAIN_MAX_TIME:
                break
            else:
                time.sleep(0.0005)
        self._discard(data, "drain after bad reply")

    # ---- the retry loop
    def _transact(
        self,
        command: int,
        packet: bytes,
        receive: Callable[[serial.SerialBase], bytes | None],
    ) -> bytes:
        """Send ``packet`` and return what ``receive`` accepts, with retries.

        ``receive`` returns the validated reply, or ``None`` for "no valid reply, retry"
        (it records why with :meth:`_fail`).  Before each attempt the waiting input is
        discarded and counted.
        """
        with self._lock:
            ser = self._require_port()
            self._command = self._command_name(command)
            last: RoboClawError | None = None
            for attempt in range(self._retries + 1):
                self._attempt = attempt + 1
                if attempt:
                    self.stats.retries += 1
                    self._emit(
                        "retry",
                        command=self._command,
                        attempt=self._attempt,
                        why=self._why_kind,
                        error=str(last),
                    )
                    self._wait_inter_byte_gap()
                self.stats.attempts += 1
                self._why = None
                self._why_kind = ""
                try:
                    self._discard(self._read_waiting(ser), "stale input")
                    ser.write(packet)
                    self._last_tx = time.monotonic()
                    reply = receive(ser)
                except _PORT_ERRORS as exc:
                    self.stats.port_errors += 1
                    error = RoboClawConnectionError(
                        f"serial port failed during {self._describe(command)}: {exc}"
                    )
                    error.__cause__ = exc
                    self._fail("port_error", error)
                    self._emit(
                        "port_error", command=self._command, attempt=self._attempt, error=str(exc)
                    )
                    last = error
                    continue
                if reply is not None:
                    self.stats.transactions += 1
                    self.stats.consecutive_failures = 0
                    return reply
                last = self._why
            assert last is not None
            self.stats.failed_transactions += 1
            self.stats.consecutive_failures += 1
            last.add_note(f"gave up after {self._retries + 1} attempt(s)")
            self._emit(
                "transaction_failed",
                command=self._command,
                attempts=self._retries + 1,
                why=self._why_kind,
                error=str(last),
                consecutive_failures=self.stats.consecutive_failures,
            )
            raise last

    def _no_reply(self, command: int, got: bytes, expected: str) -> None:
        self.stats.timeouts += 1
        self._fail(
            "reply_timeout",
            RoboClawTimeout(
                f"no complete reply to {self._describe(command)}: expected {expected}, "
                f"got {len(got)} byte(s) {got.hex(' ') or '(none)'} within "
                f"{self._current_timeout:.4f} s"
            ),
        )
        self._emit(
            "reply_timeout",
            command=self._command,
            attempt=self._attempt,
            got=len(got),
            expected=expected,
            timeout=self._current_timeout,
        )

    def _garbage(self, data: bytes, error: RoboClawProtocolError, *, ack_seen: bool) -> None:
        self.stats.garbage_bytes += len(data)
        if not ack_seen:  # the attempt's own acknowledgement may still follow the garbage
            self._unanswered.append(self._last_tx)
        self._fail("garbage", error)
        self._emit(
            "garbage", command=self._command, attempt=self._attempt, n=len(data), data=_hex(data)
        )

    def write_command(self, command: int, payload: bytes = b"") -> None:
        """Send a write command and wait for its ``0xFF`` acknowledgement.

        Parameters
        ----------
        command : int
            Command number.
        payload : bytes, optional
            Data bytes (big-endian), without CRC.

        Raises
        ------
        RoboClawTimeout
            The last of ``retries + 1`` attempts got no acknowledgement.
        RoboClawProtocolError
            The last attempt got garbage instead of a single ``0xFF`` (earlier garbled
            attempts are retried).
        RoboClawConnectionError
            The port is closed or failed.

        Notes
        -----
        Only use it for idempotent commands: a retried command may have been executed
        already (its acknowledgement was late or garbled).
        """
        packet = build_write_packet(self._address, command, payload)
        self._send_write(command, packet)

    def _send_write(self, command: int, packet: bytes) -> None:
        def receive(ser: serial.SerialBase) -> bytes | None:
            self._set_timeout(ser, self.reply_timeout(1))
            ack = ser.read(1)
            if not ack:
                self._unanswered.append(self._last_tx)
                self._no_reply(command, ack, "acknowledgement 0xFF")
                return None
            if ack[0] != ACK:
                self._garbage(
                    ack,
                    RoboClawProtocolError(
                        f"bad acknowledgement to {self._describe(command)}: expected 0xFF, "
                        f"got {ack[0]:#04x}"
                    ),
                    ack_seen=False,
                )
                return None
            extra = self._read_waiting(ser)
            if extra:
                late = self._credit_late_acks(extra)
                if not late:
                    self._garbage(
                        extra,
                        RoboClawProtocolError(
                            f"acknowledgement to {self._describe(command)} was followed by "
                            f"{len(extra)} unexpected byte(s) {_hex(extra)}; expected one 0xFF "
                            "(plus late acknowledgements of earlier attempts)"
                        ),
                        ack_seen=True,
                    )
                    return None
                self._emit(
                    "late_reply",
                    command=self._command,
                    attempt=self._attempt,
                    n=late,
                    where="after acknowledgement",
                )
            return ack

        self._transact(command, packet, receive)

    def _check_crc(self, command: int, request: bytes, raw: bytes) -> bytes | None:
        body, got = raw[:-2], int.from_bytes(raw[-2:], "big")
        want = crc16_ccitt(request + body)
        if got != want:
            self.stats.crc_errors += 1
            self._fail(
                "crc_error",
                RoboClawCRCError(
                    f"CRC mismatch in reply to {self._describe(command)}: received "
                    f"{got:#06x}, computed {want:#06x} over {(request + body).hex(' ')}"
                ),
            )
            self._emit(
                "crc_error",
                command=self._command,
                attempt=self._attempt,
                received=got,
                computed=want,
            )
            return None
        return body

    def _check_read_reply(
        self, ser: serial.SerialBase, command: int, request: bytes, raw: bytes
    ) -> bytes | None:
        """CRC-check a complete read reply; after a mismatch drain the line."""
        body = self._check_crc(command, request, raw)
        if body is None:
            # The reply was misaligned (a late byte ahead of it) or corrupted: whatever
            # still arrives belongs to no request.
            self._drain_line(ser)
        return body

    def read_command(self, command: int, n_bytes: int) -> bytes:
        """Send a read command and return its ``n_bytes`` data bytes (CRC verified).

        Parameters
        ----------
        command : int
            Command number.
        n_bytes : int
            Data bytes in the reply, CRC excluded.

        Returns
        -------
        bytes
            The reply data, without its CRC.

        Raises
        ------
        RoboClawTimeout
            The last attempt got no complete reply.
        RoboClawCRCError
            The last attempt's reply failed its CRC check.
        RoboClawConnectionError
            The port is closed or failed.
        """
        request = build_read_request(self._address, command)
        n_bytes = _check_int("n_bytes", n_bytes, 0, 4096)

        def receive(ser: serial.SerialBase) -> bytes | None:
            self._set_timeout(ser, self.reply_timeout(n_bytes + 2))
            raw = ser.read(n_bytes + 2)
            if len(raw) < n_bytes + 2:
                self._no_reply(command, raw, f"{n_bytes + 2} bytes")
                return None
            return self._check_read_reply(ser, command, request, raw)

        return self._transact(command, request, receive)

    # ------------------------------------------------------------------ commands
    def duty_m1(self, duty: int) -> None:
        """Command 32: drive M1 (X coil) with a signed duty.

        Parameters
        ----------
        duty : int
            ``-32767..32767`` (full scale = +-100 %).

        Raises
        ------
        ValueError
            If ``duty`` is out of range (nothing is written).
        """
        self._send_write(Command.DUTY_M1, packet_duty_m1(self._address, duty))

    def duty_m2(self, duty: int) -> None:
        """Command 33: drive M2 (Y coil) with a signed duty, ``-32767..32767``."""
        self._send_write(Command.DUTY_M2, packet_duty_m2(self._address, duty))

    def duty_m1m2(self, duty_m1: int, duty_m2: int) -> None:
        """Command 34: drive M1 and M2 with signed duties in one packet.

        Parameters
        ----------
        duty_m1, duty_m2 : int
            ``-32767..32767`` each.

        Raises
        ------
        ValueError
            If either duty is out of range (nothing is written).
        """
        self._send_write(Command.DUTY_M1M2, packet_duty_m1m2(self._address, duty_m1, duty_m2))

    def set_serial_timeout(self, seconds: float) -> None:
        """Command 14: set the controller's serial timeout.

        If no valid packet arrives for this long the controller stops both motors.

        Parameters
        ----------
        seconds : float
            ``0..25.5`` s, rounded to 100 ms; ``0`` disables the timeout.
        """
        packet = packet_set_serial_timeout(self._address, seconds)
        self._send_write(Command.SET_SERIAL_TIMEOUT, packet)

    def read_serial_timeout(self) -> float:
        """Command 15: read the controller's serial timeout.

        Returns
        -------
        float
            Timeout in seconds (multiple of 0.1 s; 0 = disabled).
        """
        (value,) = self.read_command(Command.READ_SERIAL_TIMEOUT, 1)
        return round(value * SERIAL_TIMEOUT_LSB, 1)

    def read_firmware_version(self) -> str:
        """Command 21: read the firmware version string.

        Returns
        -------
        str
            The text without its ``"\\n\\0"`` terminator, e.g. ``"USB Roboclaw 2x15a v4.2.8"``.

        Raises
        ------
        RoboClawTimeout
            No NUL-terminated string of at most 48 bytes plus CRC arrived.
        RoboClawCRCError
            The CRC (over address, command and the string with its terminator) failed.
        """
        command = int(Command.READ_FIRMWARE_VERSION)
        request = build_read_request(self._address, command)

        def receive(ser: serial.SerialBase) -> bytes | None:
            self._set_timeout(ser, self.reply_timeout(FIRMWARE_MAX_BYTES + 2))
            text = ser.read_until(b"\x00", FIRMWARE_MAX_BYTES)
            if not text.endswith(b"\x00"):
                self._no_reply(command, text, f"a NUL-terminated string <= {FIRMWARE_MAX_BYTES}")
                return None
            crc = ser.read(2)
            if len(crc) < 2:
                self._no_reply(command, text + crc, "2 CRC bytes after the string")
                return None
            return self._check_read_reply(ser, command, request, text + crc)

        body = self._transact(command, request, receive)
        return body.rstrip(b"\x00").rstrip(b"\n").decode("ascii", errors="replace")

    def read_main_battery_voltage(self) -> float:
        """Command 24: read the main battery voltage.

        Returns
        -------
        float
            Volts (resolution 0.1 V).
        """
        (value,) = struct.unpack(">H", self.read_command(Command.READ_MAIN_BATTERY_VOLTAGE, 2))
        return round(value * VOLTAGE_LSB, 1)

    def read_currents(self) -> tuple[float, float]:
        """Command 49: read both motor currents.

        Returns
        -------
        tuple of float
            ``(i_m1, i_m2)`` in amperes, resolution 10 mA, signed (see module notes).
        """
        m1, m2 = struct.unpack(">hh", self.read_command(Command.READ_MOTOR_CURRENTS, 4))
        return round(m1 * CURRENT_LSB, 2), round(m2 * CURRENT_LSB, 2)

    def read_status(self) -> int:
        """Command 90: read the 32-bit status word.

        Returns
        -------
        int
            Status bits; compare with :class:`StatusFlag` (``StatusFlag(value)`` decodes).
        """
        (value,) = struct.unpack(">I", self.read_command(Command.READ_STATUS, 4))
        return value


# --------------------------------------------------------------------------- coil driver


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
        duty = _check_real("max_duty", self.max_duty, 0.0, 1.0)
        if duty <= 0.0:
            raise ValueError(f"max_duty={duty!r} is out of range; allowed range is (0, 1]")
        current = _check_real("max_current", self.max_current, 0.0, 327.67, unit=" A")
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
            _check_real("controller_timeout", controller_timeout, lo, hi, unit=" s"), 1
        )
        if host_timeout is None:
            self._host_timeout: float | None = None
        else:
            self._host_timeout = _check_real("host_timeout", host_timeout, 0.005, 10.0, unit=" s")
        nlo, nhi = MAX_CONSECUTIVE_FAILURES_RANGE
        self._max_failures = _check_int(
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
        fx = _check_real("dx", dx, -1.0, 1.0)
        fy = _check_real("dy", dy, -1.0, 1.0)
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
