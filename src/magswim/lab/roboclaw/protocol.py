"""The RoboClaw packet-serial protocol: command numbers, framing, scales, status bits.

Pure data and pure functions (no I/O, no pyserial): what goes on the wire and what comes
back, as used by the link (:mod:`magswim.lab.roboclaw.link`), the coil driver
(:mod:`magswim.lab.roboclaw.coil`) and the emulator (:mod:`magswim.lab.emulator`).

Protocol summary (BasicMicro "RoboClaw Series User Manual", sections "Packet Serial"
and "Advanced Packet Serial"):

* A packet is ``[address, command, data..., crc_hi, crc_lo]``; the address is
  ``0x80..0x87``.  The CRC is CRC16-CCITT/XMODEM (polynomial 0x1021, initial value 0,
  no reflection, no final XOR) over address, command and data, sent big-endian.
  Multi-byte values are big-endian.
* A *write* command is acknowledged with exactly one ``0xFF`` byte (:data:`ACK`).
* A *read* command is sent as ``[address, command]`` without CRC; the reply is
  ``[data..., crc_hi, crc_lo]`` where the CRC covers the two sent bytes followed by the
  reply data.
* A packet with a bad CRC is ignored by the controller: it simply does not answer.  The
  controller also discards a partial packet when more than 10 ms pass between bytes
  (:data:`INTER_BYTE_TIMEOUT`).

Commands implemented (number, reply; data lengths in :data:`WRITE_DATA_BYTES` and
:data:`READ_DATA_BYTES`):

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

Scales: duty counts ``-32767..+32767`` for ``-1..+1`` (:data:`DUTY_MAX`), current
:data:`CURRENT_LSB` = 10 mA per count, battery voltage :data:`VOLTAGE_LSB` = 0.1 V per
count, serial timeout :data:`SERIAL_TIMEOUT_LSB` = 100 ms per count.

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
Controller status (command 90)
    :data:`STATUS_STOP_MASK` selects the error bits that mean "stop the run" (E-stop,
    over-temperature, main-voltage-high, logic-voltage, driver-fault and current
    errors); :func:`decode_status` names the set bits.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Mapping
from types import MappingProxyType

from .._crc import append_crc
from ._checks import check_int, check_real

__all__ = [
    "ACK",
    "ADDRESS_MAX",
    "ADDRESS_MIN",
    "BITS_PER_BYTE",
    "CURRENT_LSB",
    "Command",
    "DUTY_MAX",
    "FIRMWARE_MAX_BYTES",
    "INTER_BYTE_TIMEOUT",
    "READ_DATA_BYTES",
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


WRITE_DATA_BYTES: Mapping[int, int] = MappingProxyType(
    {
        Command.SET_SERIAL_TIMEOUT: 1,
        Command.DUTY_M1: 2,
        Command.DUTY_M2: 2,
        Command.DUTY_M1M2: 4,
    }
)
"""Data bytes of each write command, between the command byte and the CRC."""

READ_DATA_BYTES: Mapping[int, int | None] = MappingProxyType(
    {
        Command.READ_SERIAL_TIMEOUT: 1,
        Command.READ_FIRMWARE_VERSION: None,
        Command.READ_MAIN_BATTERY_VOLTAGE: 2,
        Command.READ_MOTOR_CURRENTS: 4,
        Command.READ_STATUS: 4,
    }
)
"""Data bytes of each read command's reply, CRC excluded.

``None`` for the firmware version: NUL-terminated text of at most
:data:`FIRMWARE_MAX_BYTES` bytes."""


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
    word = check_int("word", word, 0, 0xFFFF_FFFF)
    mask = check_int("mask", mask, 0, 0xFFFF_FFFF)
    bits = word & mask
    return [_STATUS_NAMES.get(1 << k, f"{1 << k:#010x}") for k in range(32) if bits & (1 << k)]


# --------------------------------------------------------------------------- packets


def _check_address(address: object) -> int:
    return check_int("address", address, ADDRESS_MIN, ADDRESS_MAX, hexfmt=True)


def _check_duty(name: str, duty: object) -> int:
    return check_int(name, duty, -DUTY_MAX, DUTY_MAX)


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
    command = check_int("command", command, 0, 255)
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
    command = check_int("command", command, 0, 255)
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
    seconds = check_real("seconds", seconds, 0.0, SERIAL_TIMEOUT_MAX, unit=" s")
    value = round(seconds / SERIAL_TIMEOUT_LSB)
    return build_write_packet(address, Command.SET_SERIAL_TIMEOUT, bytes((value,)))
