"""BasicMicro RoboClaw packet-serial link and the Helmholtz-coil driver built on it.

magswim drives two pairs of Helmholtz coils through one RoboClaw: channel M1 feeds the
X coil pair and M2 the Y coil pair.  The package is split by idea, bottom-up:

:mod:`~magswim.lab.roboclaw.protocol`
    The packet-serial protocol as data and pure functions: command numbers
    (:class:`Command`), CRC framing of packets, data and reply lengths, the duty, current,
    voltage and timeout scales, and the status bits (:class:`StatusFlag`,
    :data:`STATUS_STOP_MASK`, :func:`decode_status`).  Needs no pyserial; the emulator
    (:mod:`magswim.lab.emulator`) serves the same facts.
:mod:`~magswim.lab.roboclaw.errors`
    The exceptions: link failures (:class:`RoboClawError` and subclasses) and coil-driver
    failures (:class:`CoilDriverError` and subclasses).
:mod:`~magswim.lab.roboclaw.events`
    What the link reports: event kinds (:data:`EVENT_KINDS`) and counters
    (:class:`LinkStats`).
:mod:`~magswim.lab.roboclaw.link`
    :class:`RoboClaw`, the byte-level resynchronising link (a thin, strictly validated
    subset of the RoboClaw command set) on :func:`serial.serial_for_url`, so that device
    names, ``spy://`` tracing URLs and ``loop://`` all work: transactions, reply timeouts,
    retries, resynchronisation after late or garbled replies.
:mod:`~magswim.lab.roboclaw.coil`
    :class:`CoilDriver`, the state machine the rest of the package uses (the
    *FieldDriver* role): SI units (amperes, seconds), duties as fractions in ``-1..1``,
    explicit states, limits that are checked before any byte is written, a host heartbeat
    and a safe stop on every error.

Every public name is importable from here (``from magswim.lab.roboclaw import
CoilDriver``).  The names of :mod:`~magswim.lab.roboclaw.link` and
:mod:`~magswim.lab.roboclaw.coil` are loaded on first use, so that importing the protocol
(as the emulator does) does not import pyserial; without pyserial, using one of them
raises the ``ImportError`` of ``import serial``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .errors import (
    CoilDriverError,
    CoilOvercurrentError,
    CoilStateError,
    RoboClawConnectionError,
    RoboClawCRCError,
    RoboClawError,
    RoboClawProtocolError,
    RoboClawTimeout,
)
from .events import EVENT_KINDS, EventCallback, LinkStats
from .protocol import (
    ACK,
    ADDRESS_MAX,
    ADDRESS_MIN,
    BITS_PER_BYTE,
    CURRENT_LSB,
    DUTY_MAX,
    FIRMWARE_MAX_BYTES,
    INTER_BYTE_TIMEOUT,
    READ_DATA_BYTES,
    SERIAL_TIMEOUT_LSB,
    SERIAL_TIMEOUT_MAX,
    STATUS_ERROR_MASK,
    STATUS_STOP_MASK,
    VOLTAGE_LSB,
    WRITE_DATA_BYTES,
    Command,
    StatusFlag,
    build_read_request,
    build_write_packet,
    decode_status,
    packet_duty_m1,
    packet_duty_m1m2,
    packet_duty_m2,
    packet_set_serial_timeout,
)

if TYPE_CHECKING:  # the lazily loaded names (see _LAZY), for type checkers
    from .coil import MAX_CONSECUTIVE_FAILURES_RANGE, CoilDriver, CoilLimits, CoilState
    from .link import LATE_REPLY_WINDOW, REPLY_TIMEOUT_RANGE, RoboClaw

__all__ = [
    "ACK",
    "ADDRESS_MAX",
    "ADDRESS_MIN",
    "BITS_PER_BYTE",
    "CURRENT_LSB",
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
    "READ_DATA_BYTES",
    "REPLY_TIMEOUT_RANGE",
    "RoboClaw",
    "RoboClawCRCError",
    "RoboClawConnectionError",
    "RoboClawError",
    "RoboClawProtocolError",
    "RoboClawTimeout",
    "SERIAL_TIMEOUT_LSB",
    "SERIAL_TIMEOUT_MAX",
    "STATUS_ERROR_MASK",
    "STATUS_STOP_MASK",
    "StatusFlag",
    "VOLTAGE_LSB",
    "WRITE_DATA_BYTES",
    "build_read_request",
    "build_write_packet",
    "decode_status",
    "packet_duty_m1",
    "packet_duty_m1m2",
    "packet_duty_m2",
    "packet_set_serial_timeout",
]

_LAZY = {
    "LATE_REPLY_WINDOW": "link",
    "REPLY_TIMEOUT_RANGE": "link",
    "RoboClaw": "link",
    "CoilDriver": "coil",
    "CoilLimits": "coil",
    "CoilState": "coil",
    "MAX_CONSECUTIVE_FAILURES_RANGE": "coil",
}
"""Public names of the modules that need pyserial -> the module that defines them."""


def __getattr__(name: str) -> object:
    """Load a name of :mod:`.link` or :mod:`.coil` on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
