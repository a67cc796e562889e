"""The resynchronising packet-serial link to one RoboClaw (transport, retries, resync).

:class:`RoboClaw` sends the packets of :mod:`magswim.lab.roboclaw.protocol` over a port
opened with :func:`serial.serial_for_url` (so device names, ``spy://`` tracing URLs and
``loop://`` all work) and turns replies into SI values: duties as raw counts
``-32767..32767``, currents in amperes, voltages in volts, timeouts in seconds.  One
transaction at a time; every transaction is retried on silence, garbage or a bad CRC,
counted in :class:`LinkStats` and reported to an optional ``on_event`` callback
(:data:`EVENT_KINDS`).  The exceptions of a failed transaction (:class:`RoboClawError`
and its subclasses) live here too.

Reply timeout of one attempt: ``n_bytes * 10 / baudrate + timeout_margin`` seconds for a
reply of ``n_bytes`` bytes (CRC included), or a fixed ``reply_timeout``; wire timing uses
``time.monotonic``.

Bad acknowledgement and resynchronisation
-----------------------------------------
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
  :data:`~magswim.lab.roboclaw.protocol.INTER_BYTE_TIMEOUT` of silence) before the
  retry.  The CRC covers the request's address and command byte, so a late reply to a
  different read can not pass for the reply to this one.

Silence, garbage and CRC mismatches are retried ``retries`` times.  Every retry and
resynchronisation step is counted in :class:`LinkStats` and reported to the optional
``on_event`` callback (see :data:`EVENT_KINDS`).
"""

from __future__ import annotations

import collections
import math
import struct
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType

import serial

from .._crc import crc16_ccitt
from ._checks import check_int, check_real
from .errors import (
    RoboClawConnectionError,
    RoboClawCRCError,
    RoboClawError,
    RoboClawProtocolError,
    RoboClawTimeout,
)
from .events import EventCallback, LinkStats
from .protocol import (
    ACK,
    ADDRESS_MIN,
    BITS_PER_BYTE,
    CURRENT_LSB,
    FIRMWARE_MAX_BYTES,
    INTER_BYTE_TIMEOUT,
    READ_DATA_BYTES,
    SERIAL_TIMEOUT_LSB,
    VOLTAGE_LSB,
    Command,
    _check_address,
    build_read_request,
    build_write_packet,
    packet_duty_m1,
    packet_duty_m1m2,
    packet_duty_m2,
    packet_set_serial_timeout,
)

try:  # termios.error (tcsetattr, tcflush on a hung-up pty) is not an OSError.
    import termios

    _TERMIOS_ERRORS: tuple[type[BaseException], ...] = (termios.error,)
except ImportError:  # pragma: no cover - non-POSIX
    _TERMIOS_ERRORS = ()

__all__ = ["LATE_REPLY_WINDOW", "REPLY_TIMEOUT_RANGE", "RoboClaw"]

# --------------------------------------------------------------------------- constants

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


def _check_reply_timeout(reply_timeout: object) -> float | None:
    if reply_timeout is None:
        return None
    lo, hi = REPLY_TIMEOUT_RANGE
    return check_real("reply_timeout", reply_timeout, lo, hi, unit=" s")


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
        self._baudrate = check_int("baudrate", baudrate, 50, 10_000_000)
        self._retries = check_int("retries", retries, 0, 10)
        self._margin = check_real("timeout_margin", timeout_margin, 0.0, 10.0, unit=" s")
        self._write_timeout = check_real("write_timeout", write_timeout, 0.001, 60.0, unit=" s")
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
        n_bytes = check_int("n_bytes", n_bytes, 0, 4096)

        def receive(ser: serial.SerialBase) -> bytes | None:
            self._set_timeout(ser, self.reply_timeout(n_bytes + 2))
            raw = ser.read(n_bytes + 2)
            if len(raw) < n_bytes + 2:
                self._no_reply(command, raw, f"{n_bytes + 2} bytes")
                return None
            return self._check_read_reply(ser, command, request, raw)

        return self._transact(command, request, receive)

    def _read_fixed(self, command: Command) -> bytes:
        """:meth:`read_command` for a fixed-length reply (its length: :data:`READ_DATA_BYTES`)."""
        n_bytes = READ_DATA_BYTES[command]
        assert n_bytes is not None  # the firmware version (variable) has its own reader
        return self.read_command(command, n_bytes)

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
        (value,) = self._read_fixed(Command.READ_SERIAL_TIMEOUT)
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
        (value,) = struct.unpack(">H", self._read_fixed(Command.READ_MAIN_BATTERY_VOLTAGE))
        return round(value * VOLTAGE_LSB, 1)

    def read_currents(self) -> tuple[float, float]:
        """Command 49: read both motor currents.

        Returns
        -------
        tuple of float
            ``(i_m1, i_m2)`` in amperes, resolution 10 mA, signed (see "Current sign" in
            :mod:`magswim.lab.roboclaw.protocol`).
        """
        m1, m2 = struct.unpack(">hh", self._read_fixed(Command.READ_MOTOR_CURRENTS))
        return round(m1 * CURRENT_LSB, 2), round(m2 * CURRENT_LSB, 2)

    def read_status(self) -> int:
        """Command 90: read the 32-bit status word.

        Returns
        -------
        int
            Status bits; compare with :class:`StatusFlag` (``StatusFlag(value)`` decodes).
        """
        (value,) = struct.unpack(">I", self._read_fixed(Command.READ_STATUS))
        return value
