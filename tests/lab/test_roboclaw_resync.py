"""A link that resynchronises: late, garbled and stray replies from a scripted raw pty peer.

The peer is not the emulator: it is a small controller written here, on a raw pty opened with
:func:`os.openpty`.  A thread reads the request bytes the link really writes to the slave
side and writes chosen reply bytes to the master side at chosen times, so every case below
runs real bytes through a real tty.  Replies leave the peer in order (a reply is never sent
before the replies to earlier packets), as from a real controller behind a USB adapter.

Timing is only ever asserted loosely (generous deadlines); the assertions are on logical
quantities -- counters, events, states, the bytes the peer saw -- so the tests also pass on a
saturated machine.  To keep them deterministic there (at least +-25 ms of scheduling jitter of
either thread), the order of events a test relies on is never left to a short fixed delay:

* a reply that must come after the link's retry waits for the retry packet (``Reply.after``),
  a reply that must come after the command has returned waits for :meth:`RawPeer.release`;
* the link's reply timeout :data:`T` is long (a prompt reply is never late by accident, and a
  reply released by an event lands far inside the window it targets);
* before a test relies on stale input being found by the link's next transaction it waits
  until the bytes have reached the link's input queue (:meth:`RawPeer.settle`): a pty delivers
  the bytes written to its master asynchronously (the kernel pushes them to the slave's line
  discipline from a worker thread), so "the peer has written them" is not enough -- on a loaded
  machine the push was measured to lag by up to ~30 ms.
"""

from __future__ import annotations

import fcntl
import os
import select
import struct
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from types import TracebackType

import pytest

from magswim.lab.clock import VirtualClock
from magswim.lab.emulator import RoboClawEmulator
from magswim.lab.roboclaw import (
    CoilDriver,
    CoilLimits,
    CoilState,
    RoboClaw,
    RoboClawConnectionError,
    RoboClawProtocolError,
    RoboClawTimeout,
)

BAUD = 115200
# The links' explicit reply timeout in these tests, seconds: generous, so that on a loaded
# machine a prompt reply is never late by accident (the late ones are late on purpose), and
# long against scheduling jitter wherever a reply is placed relative to it: on a shared,
# saturated machine one thread was measured to stall for over 100 ms now and then, far more
# than the +-25 ms these tests are meant to stand.  Well below LATE_REPLY_WINDOW (1 s): a late
# ACK here arrives at most about 2 T after its attempt.
T = 0.3
LIMITS = CoilLimits(max_duty=0.6, max_current=10.0)
ZERO_BOTH = bytes.fromhex("80 22 00 00 00 00")


def crc16(data: bytes) -> int:
    """Bit-by-bit CRC16-CCITT/XMODEM, independent of the package's table version."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


# ----------------------------------------------------------------------------- the raw peer


@dataclass
class Reply:
    """How the peer answers one packet.

    Attributes
    ----------
    delay : float
        Seconds after the packet's arrival before the reply may leave.
    after : int
        The reply also waits until this many further packets have arrived (0: no wait).
    hold : bool
        The reply also waits for :meth:`RawPeer.release`.
    silent : bool
        No reply at all (the packet is still executed: the reply is lost).
    prefix, suffix : bytes
        Bytes sent just before / after the normal reply, in the same write.
    """

    delay: float = 0.0
    after: int = 0
    hold: bool = False
    silent: bool = False
    prefix: bytes = b""
    suffix: bytes = b""


@dataclass
class _Pending:
    data: bytes
    acks: int  # acknowledgements in data (0xFF bytes that are not read-reply data)
    due: float
    after_count: int  # len(packets) must reach this
    hold: bool


class RawPeer:
    """A scripted RoboClaw on a raw pty (address 0x80, duty/serial-timeout writes, reads)."""

    WRITE_DATA = {14: 1, 32: 2, 33: 2, 34: 4}
    READS = frozenset({15, 21, 24, 49, 90})
    FIRMWARE = b"raw pty peer v1\n\x00"

    def __init__(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._lock = threading.Lock()
        self._released = threading.Event()
        self._stop = threading.Event()
        self._script: deque[Reply] = deque()
        self._pending: deque[_Pending] = deque()
        self._buf = bytearray()
        self.packets: list[tuple[float, bytes]] = []
        self.writes: list[tuple[float, bytes]] = []
        self._acks_written = 0
        self.status = 0
        self.currents = (0, 0)  # counts of 10 mA
        self.serial_timeout = 0
        self.duty = (0, 0)
        self._thread = threading.Thread(target=self._serve, name="RawPeer", daemon=True)
        self._thread.start()

    # -- scripting
    def next(self, *replies: Reply) -> None:
        """Answer the next packets as given (afterwards: prompt, normal replies)."""
        with self._lock:
            self._script.extend(replies)

    def silent(self, n: int) -> None:
        """Answer none of the next ``n`` packets."""
        self.next(*[Reply(silent=True)] * n)

    def release(self) -> None:
        """Let held replies go."""
        self._released.set()

    def wait_idle(self, n_packets: int = 0, timeout: float = 5.0) -> None:
        """Wait until ``n_packets`` packets have arrived and every reply has been written.

        ``n_packets`` is what the link sent (``link.stats.attempts``): a reply the peer has not
        even scheduled yet is not pending either.  Generous deadline.
        """
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                if len(self.packets) >= n_packets and not self._pending:
                    return
            if time.monotonic() > deadline:
                pytest.fail(
                    f"peer still has replies pending (or fewer than {n_packets} packets) "
                    f"after {timeout} s"
                )
            time.sleep(0.001)

    def waiting(self) -> int:
        """Bytes delivered to the link's input queue and not read yet (FIONREAD of the slave)."""
        raw = fcntl.ioctl(self._slave, termios.FIONREAD, b"\0\0\0\0")
        return int(struct.unpack("i", raw)[0])

    def settle(self, n_packets: int, stale: int = 0, timeout: float = 5.0) -> None:
        """Wait until the link, now idle, will find ``stale`` bytes waiting at its next command.

        First :meth:`wait_idle` for the ``n_packets`` the link sent, then until ``stale`` bytes
        have reached the link's input queue: the pty pushes written bytes to the slave side
        asynchronously, so they may still be on their way after :meth:`wait_idle`.
        """
        self.wait_idle(n_packets, timeout)
        deadline = time.monotonic() + timeout
        while self.waiting() < stale:
            if time.monotonic() > deadline:
                pytest.fail(f"{stale} byte(s) not delivered to the link after {timeout} s")
            time.sleep(0.001)
        assert self.waiting() == stale

    def written(self) -> list[bytes]:
        """The peer's writes so far, one entry per burst."""
        with self._lock:
            return [data for _, data in self.writes]

    @property
    def acks_written(self) -> int:
        """Acknowledgement bytes (``0xFF`` answering a write) written so far."""
        with self._lock:
            return self._acks_written

    @property
    def commands(self) -> list[int]:
        with self._lock:
            return [packet[1] for _, packet in self.packets]

    # -- serving
    def _reply_for(self, packet: bytes) -> bytes:
        command = packet[1]
        if command in self.WRITE_DATA:
            data = packet[2:-2]
            if command == 14:
                self.serial_timeout = data[0]
            elif command == 32:
                self.duty = (struct.unpack(">h", data)[0], self.duty[1])
            elif command == 33:
                self.duty = (self.duty[0], struct.unpack(">h", data)[0])
            elif command == 34:
                self.duty = struct.unpack(">hh", data)
            return b"\xff"
        if command == 15:
            data = bytes((self.serial_timeout,))
        elif command == 21:
            data = self.FIRMWARE
        elif command == 24:
            data = struct.pack(">H", 240)
        elif command == 49:
            data = struct.pack(">hh", *self.currents)
        else:  # 90
            data = struct.pack(">I", self.status)
        return data + crc16(packet + data).to_bytes(2, "big")

    def _parse(self, now: float) -> None:
        buf = self._buf
        while len(buf) >= 2:
            if buf[0] != 0x80:
                del buf[0]
                continue
            command = buf[1]
            if command in self.READS:
                size = 2
            elif command in self.WRITE_DATA:
                size = 2 + self.WRITE_DATA[command] + 2
            else:
                del buf[0]
                continue
            if len(buf) < size:
                return
            packet = bytes(buf[:size])
            del buf[:size]
            if size > 2:
                assert crc16(packet[:-2]) == int.from_bytes(packet[-2:], "big")
            self.packets.append((now, packet))
            reply = self._script.popleft() if self._script else Reply()
            data = self._reply_for(packet)  # executes a write
            if reply.silent:
                continue
            extra = reply.prefix + reply.suffix
            acks = (1 if command in self.WRITE_DATA else 0) + extra.count(0xFF)
            self._pending.append(
                _Pending(
                    reply.prefix + data + reply.suffix,
                    acks,
                    now + reply.delay,
                    len(self.packets) + reply.after,
                    reply.hold,
                )
            )

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.0005)
            chunk = b""
            if ready:
                try:
                    chunk = os.read(self._master, 1024)
                except (BlockingIOError, InterruptedError):
                    chunk = b""
                except OSError:
                    return
            now = time.monotonic()
            with self._lock:
                self._buf.extend(chunk)
                self._parse(now)
                out = b""
                acks = 0
                while self._pending:  # in order: nothing overtakes an earlier reply
                    head = self._pending[0]
                    if (
                        now < head.due
                        or len(self.packets) < head.after_count
                        or (head.hold and not self._released.is_set())
                    ):
                        break
                    done = self._pending.popleft()
                    out += done.data
                    acks += done.acks
                if out:
                    os.write(self._master, out)  # one write: the bytes arrive together
                    self.writes.append((time.monotonic(), out))
                    self._acks_written += acks

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> RawPeer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class Events:
    """An ``on_event`` callback that records ``(kind, data)``."""

    def __init__(self) -> None:
        self.log: list[tuple[str, dict]] = []

    def __call__(self, kind: str, **data: object) -> None:
        self.log.append((kind, data))

    def kinds(self) -> list[str]:
        return [kind for kind, _ in self.log]

    def of(self, kind: str) -> list[dict]:
        return [data for k, data in self.log if k == kind]

    def clear(self) -> None:
        self.log.clear()


@pytest.fixture
def peer() -> Iterator[RawPeer]:
    with RawPeer() as p:
        yield p


def open_link(peer: RawPeer, **kwargs) -> RoboClaw:
    options = {"baudrate": BAUD, "reply_timeout": T}
    options.update(kwargs)
    return RoboClaw(peer.port, **options).open()


def open_driver(peer: RawPeer, **kwargs) -> CoilDriver:
    options = {
        "baudrate": BAUD,
        "reply_timeout": T,
        "controller_timeout": 0.5,
        "host_timeout": None,  # the watchdog is tested on a virtual clock below
    }
    options.update(kwargs)
    driver = CoilDriver(peer.port, **options)
    driver.connect()
    return driver


# ----------------------------------------------------------------------------- late ACKs


def test_late_ack_after_the_reply_timeout_is_accepted(peer: RawPeer) -> None:
    events = Events()
    link = open_link(peer, on_event=events)
    try:
        # The ACK of attempt 1 is held until the retry packet has arrived -- so it is late:
        # the link has given up on attempt 1 and sent attempt 2 -- and leaves with the retry's
        # own ACK, T before attempt 2 times out.  (Event-ordered: no race left.)
        peer.next(Reply(after=1))
        link.duty_m1m2(1000, -1000)  # on today's code: "followed by 1 unexpected byte(s)"
        assert peer.duty == (1000, -1000)
        assert peer.written() == [b"\xff\xff"]  # both ACKs in one burst, after the retry
        stats = link.stats
        assert peer.commands == [34, 34] and peer.acks_written == 2
        assert stats.timeouts == 1 and stats.retries == 1
        assert stats.late_replies == 1  # one of the two ACKs answered attempt 1
        assert stats.garbage_bytes == 0 and stats.failed_transactions == 0
        assert stats.transactions == 1 and stats.consecutive_failures == 0
        peer.settle(stats.attempts)  # nothing left over ...
        assert link.read_status() == 0  # ... to confuse the next command
        assert stats.discarded_bytes == 0 and stats.crc_errors == 0
        assert events.of("retry")[0]["why"] == "reply_timeout"
        (late,) = events.of("late_reply")
        assert late["command"] == "DUTY_M1M2" and late["where"] == "after acknowledgement"
        assert late["attempt"] == 2 and late["n"] == 1
        assert "transaction_failed" not in events.kinds()
    finally:
        link.close()


@pytest.mark.slow
def test_late_ack_sweep_across_the_timeout_never_faults(peer: RawPeer) -> None:
    # 20 trials with the ACK of a duty command from prompt to late.  A dense band leaves the
    # peer T - 5 ms .. T + 10 ms after the command arrived, and T -+ T / 4 on either side of
    # it: there the outcome is a real race, left to the scheduler on purpose: the ACK may beat
    # the timeout, or land at the end of attempt 1's read, in the retry's stale-input read,
    # just before or after the retry is written, or with the retry's own ACK.  Wherever each
    # falls, the driver must take it in its stride.  (On today's code: RoboClawProtocolError
    # on every late one.)  Which of those trials are retried is not asserted; given the link's
    # own account of each trial, every ACK is accounted for exactly.  The two ends are ordered
    # by events, not by timing: a prompt ACK (never retried), and an ACK held until the retry
    # packet has arrived (late for certain, retried exactly once).
    band = [T - T / 4] + [T + 0.001 * k for k in range(-5, 11)] + [T + T / 4]
    scripts = [Reply()] + [Reply(delay=delay) for delay in band] + [Reply(after=1)]
    assert len(scripts) == 20
    expected_retries = {0: 0, len(scripts) - 1: 1}
    events = Events()
    driver = open_driver(peer, retries=3, on_event=events)
    try:
        driver.arm(LIMITS)
        stats = driver.link.stats
        writes_ok = 3  # connect: duty 0, serial timeout; arm: duty 0
        retried = 0
        for k, script in enumerate(scripts):
            mark = len(events.log)
            acks_before = peer.acks_written
            peer.next(script)
            duty = 0.01 * (k + 1)
            driver.set_duty(duty, -duty)
            writes_ok += 1
            assert driver.state is CoilState.RUNNING
            assert peer.duty == (round(duty * 32767), round(-duty * 32767))
            trial = events.log[mark:]
            allowed = {"reply_timeout", "retry", "discarded_bytes", "late_reply"}
            assert {kind for kind, _ in trial} <= allowed, trial
            retries = [data for kind, data in trial if kind == "retry"]
            assert all(r["why"] == "reply_timeout" for r in retries)
            if k in expected_retries:
                assert len(retries) == expected_retries[k], (script, trial)
            # every attempt was answered: attempt 1 (late or not) as scripted, a retry promptly
            peer.wait_idle(stats.attempts)
            assert peer.acks_written - acks_before == 1 + len(retries)
            # One ACK completed the command; each other one is a late ACK of a timed-out
            # attempt, credited during the command (before a retry or right after its ACK)
            # or still waiting, to be discarded at the next command.
            taken_late = sum(data["n"] for kind, data in trial if kind == "late_reply")
            stale = len(retries) - taken_late
            assert 0 <= stale <= len(retries)
            peer.settle(stats.attempts, stale)
            mark = len(events.log)
            assert driver.read_status() == 0
            if stale:
                assert [kind for kind, _ in events.log[mark:]] == ["discarded_bytes", "late_reply"]
                (discard,) = events.of("discarded_bytes")[-1:]
                assert discard["n"] == stale and discard["late"] == stale
                assert discard["where"] == "stale input" and discard["command"] == "READ_STATUS"
            else:
                assert events.log[mark:] == []
            retried += len(retries)
        assert retried >= 1  # at least the last trial
        assert stats.failed_transactions == 0 and stats.garbage_bytes == 0
        assert stats.crc_errors == 0
        # Only the sweep's ACKs were ever late, every timed-out attempt was retried and every
        # ACK was either the acknowledgement of a command or a recognised late one.
        assert stats.timeouts == stats.retries == retried
        assert stats.late_replies == retried
        assert peer.acks_written == writes_ok + retried
        assert "fault" not in events.kinds()
    finally:
        driver.close()


def test_late_ack_after_the_transaction_is_discarded_at_the_next(peer: RawPeer) -> None:
    events = Events()
    link = open_link(peer, on_event=events)
    try:
        # Attempt 1's ACK comes late, during attempt 2: it is held until the retry packet has
        # arrived, and then leaves at once, T before attempt 2 would time out; it completes the
        # command.  Attempt 2's own ACK is held until the command has returned.
        peer.next(Reply(after=1), Reply(hold=True))
        link.duty_m1(500)
        assert link.stats.retries == 1 and link.stats.late_replies == 0
        assert peer.acks_written == 1 and peer.commands == [32, 32]
        peer.release()
        peer.settle(link.stats.attempts, stale=1)  # the stray ACK waits for the link
        peer.status = 0x0000_0020
        events.clear()
        assert link.read_status() == 0x0000_0020  # not confused by the stray 0xFF
        stats = link.stats
        assert stats.discarded_bytes == 1 and stats.late_replies == 1
        assert stats.retries == 1 and stats.crc_errors == 0 and stats.failed_transactions == 0
        assert events.kinds() == ["discarded_bytes", "late_reply"]
        (discard,) = events.of("discarded_bytes")
        assert discard["n"] == 1 and discard["late"] == 1 and discard["where"] == "stale input"
        assert discard["command"] == "READ_STATUS"
    finally:
        link.close()


def test_late_ack_arriving_just_before_the_next_ack_is_accepted(peer: RawPeer) -> None:
    link = open_link(peer)
    try:
        # As above (attempt 1's ACK held until the retry has arrived), but attempt 2's ACK is
        # held until the *next* command has arrived and leaves with its ACK, in one burst:
        # 0xFF 0xFF where that command expects one 0xFF.
        peer.next(Reply(after=1), Reply(after=1))
        link.duty_m1(500)
        link.duty_m1(600)  # on today's code: "followed by 1 unexpected byte(s)"
        assert peer.duty == (600, 0) and peer.commands == [32, 32, 32]
        assert peer.written() == [b"\xff", b"\xff\xff"]
        stats = link.stats
        assert stats.retries == 1 and stats.late_replies == 1
        assert stats.garbage_bytes == 0 and stats.failed_transactions == 0
        assert stats.discarded_bytes == 0 and stats.transactions == 2
    finally:
        link.close()


# ----------------------------------------------------------------------------- garbage


def test_garbage_byte_before_an_ack_is_retried_and_counted(peer: RawPeer) -> None:
    events = Events()
    link = open_link(peer, on_event=events)
    try:
        peer.next(Reply(prefix=b"\x00"))  # 0x00 0xFF in one burst
        link.duty_m2(-700)
        stats = link.stats
        assert peer.commands == [33, 33]
        assert peer.written() == [b"\x00\xff", b"\xff"]
        assert stats.garbage_bytes == 1 and stats.retries == 1 and stats.timeouts == 0
        # The 0xFF behind the garbage acknowledged attempt 1; it was discarded before
        # attempt 2 and recognised as late.
        assert stats.discarded_bytes == 1 and stats.late_replies == 1
        assert stats.failed_transactions == 0
        (garbage,) = events.of("garbage")
        assert garbage["data"] == "00" and garbage["attempt"] == 1
        assert events.of("retry")[0]["why"] == "garbage"
    finally:
        link.close()


def test_unexplained_extra_ack_is_garbage(peer: RawPeer) -> None:
    link = open_link(peer)
    try:
        # 0xFF 0xFF to a first attempt: no earlier attempt explains the second byte.
        peer.next(Reply(suffix=b"\xff"))
        link.duty_m1(1)
        stats = link.stats
        assert stats.garbage_bytes == 1 and stats.retries == 1 and stats.late_replies == 0
        assert stats.failed_transactions == 0
    finally:
        link.close()


def test_garbled_acks_on_every_attempt_fail_the_transaction_only(peer: RawPeer) -> None:
    events = Events()
    driver = open_driver(peer, retries=1, on_event=events)
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.1, 0.1)
        peer.next(Reply(prefix=b"\x5a"), Reply(prefix=b"\x5a"))
        with pytest.raises(RoboClawProtocolError, match="expected 0xFF, got 0x5a"):
            driver.set_duty(0.2, 0.2)
        assert driver.state is CoilState.RUNNING and driver.duty == (0.1, 0.1)
        driver.set_duty(0.2, 0.2)
        assert driver.link.stats.consecutive_failures == 0
        assert driver.link.stats.garbage_bytes == 2
    finally:
        driver.close()


# ----------------------------------------------------------------------------- late read replies


def test_late_read_reply_discarded_before_the_next_request(peer: RawPeer) -> None:
    link = open_link(peer, retries=0)
    try:
        peer.currents = (1234, -77)
        peer.next(Reply(hold=True))
        with pytest.raises(RoboClawTimeout):
            link.read_currents()
        peer.release()
        # the 6-byte reply to command 49 has reached the link before it sends command 90
        peer.settle(link.stats.attempts, stale=6)
        peer.status = 0x0000_0001
        assert link.read_status() == 0x0000_0001
        assert link.stats.discarded_bytes == 6 and link.stats.late_replies == 0
        assert link.stats.crc_errors == 0 and link.stats.retries == 0
        assert link.read_currents() == (12.34, -0.77)
    finally:
        link.close()


def test_late_read_reply_ahead_of_the_next_reply_fails_crc_and_is_drained(
    peer: RawPeer,
) -> None:
    link = open_link(peer, retries=1)
    try:
        peer.currents = (1234, -77)
        reply49 = struct.pack(">hh", 1234, -77)
        # The CRC covers the request: a reply to command 49 never passes for one to 90.
        assert crc16(bytes((0x80, 49)) + reply49) != crc16(bytes((0x80, 90)) + reply49)
        # Attempt 1 of command 49 is answered only once the next request (90) is in, in
        # one burst with that request's reply; attempt 2 is not answered.
        peer.next(Reply(after=2), Reply(silent=True))
        with pytest.raises(RoboClawTimeout):
            link.read_currents()
        peer.status = 0x0000_1000
        assert link.read_status() == 0x0000_1000
        stats = link.stats
        assert peer.commands == [49, 49, 90, 90]
        # the late reply to 49 left in one burst with the reply to 90's first attempt
        assert [len(data) for data in peer.written()] == [12, 6]
        assert stats.crc_errors == 1  # the late 49 reply read as the reply to 90
        assert stats.discarded_bytes == 6  # the real reply to 90, drained after it
        assert stats.failed_transactions == 1 and stats.consecutive_failures == 0
    finally:
        link.close()


# ----------------------------------------------------------------------------- N failures


FAILED_TRANSACTION = ["reply_timeout", "retry", "reply_timeout", "transaction_failed"]


def failure_events(events: Events) -> list[str]:
    return [k for k in events.kinds() if k in ("reply_timeout", "retry", "transaction_failed")]


@pytest.mark.parametrize("n", [2, 3])
def test_driver_survives_n_minus_1_failed_transactions(peer: RawPeer, n: int) -> None:
    events = Events()
    driver = open_driver(peer, retries=1, max_consecutive_failures=n)
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.2, 0.2)
        driver.on_event = events  # attached after construction
        before = driver.link_health()
        peer.silent(2 * (n - 1))  # every attempt of n - 1 transactions
        for k in range(1, n):
            with pytest.raises(RoboClawTimeout):
                driver.set_duty(0.3, 0.3)
            assert driver.state is CoilState.RUNNING
            assert driver.link.stats.consecutive_failures == k
        assert failure_events(events) == FAILED_TRANSACTION * (n - 1)
        assert [e["consecutive_failures"] for e in events.of("transaction_failed")] == list(
            range(1, n)
        )
        driver.set_duty(0.3, 0.3)
        assert driver.state is CoilState.RUNNING
        assert peer.duty == (round(0.3 * 32767),) * 2
        health = driver.link_health()
        assert health["failed_transactions"] - before["failed_transactions"] == n - 1
        assert health["timeouts"] - before["timeouts"] >= 2 * (n - 1)
        assert health["consecutive_failures"] == 0
        assert health["driver_tolerated_failures"] == n - 1 and health["driver_faults"] == 0
        assert health["driver_link_errors"] == n - 1
        assert "fault" not in events.kinds()
    finally:
        driver.close()


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 3])
def test_driver_faults_after_n_failed_transactions(peer: RawPeer, n: int) -> None:
    events = Events()
    driver = open_driver(peer, retries=1, max_consecutive_failures=n, on_event=events)
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.2, 0.2)
        events.clear()
        failed_before = driver.link.stats.failed_transactions
        peer.silent(2 * n)
        for _ in range(n - 1):
            with pytest.raises(RoboClawTimeout):
                driver.set_duty(0.3, 0.3)
            assert driver.state is CoilState.RUNNING
        with pytest.raises(RoboClawTimeout) as info:
            driver.set_duty(0.3, 0.3)
        assert driver.state is CoilState.FAULT
        assert "fault" in " ".join(info.value.__notes__)
        # The peer answers again: the safe stop that followed the fault got through.
        assert peer.packets[-1][1][:6] == ZERO_BOTH and peer.duty == (0, 0)
        assert "NOT acknowledged" not in (driver.fault_reason or "")
        assert "set_duty failed" in (driver.fault_reason or "")
        assert driver.link.stats.failed_transactions - failed_before == n
        assert failure_events(events)[: 4 * n] == FAILED_TRANSACTION * n
        assert [e["consecutive_failures"] for e in events.of("transaction_failed")] == list(
            range(1, n + 1)
        )
        assert events.kinds()[-1] == "fault" and events.kinds().count("fault") == 1
        assert events.of("fault")[0]["reason"] == driver.fault_reason
        health = driver.link_health()
        assert health["driver_faults"] == 1 and health["driver_tolerated_failures"] == n - 1
    finally:
        driver.close()


def test_port_error_faults_at_once(peer: RawPeer) -> None:
    driver = open_driver(peer, max_consecutive_failures=100)
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.2, 0.2)
        peer.close()  # the device is gone: the pty is hung up
        with pytest.raises(RoboClawConnectionError, match="serial port failed"):
            driver.set_duty(0.3, 0.3)
        assert driver.state is CoilState.FAULT
        assert driver.link.stats.port_errors >= 3
    finally:
        driver.close()


# ----------------------------------------------------------------------------- event callback


def test_a_failing_callback_never_breaks_the_link(peer: RawPeer) -> None:
    calls: list[str] = []

    def broken(kind: str, **data: object) -> None:
        calls.append(kind)
        raise RuntimeError("callback bug")

    link = open_link(peer, on_event=broken)
    try:
        peer.next(Reply(silent=True))
        link.duty_m1(5)
        assert peer.duty == (5, 0) and peer.commands == [32, 32]
        assert calls == ["reply_timeout", "retry"]
        assert link.stats.callback_errors == 2
        assert link.stats.transactions == 1 and link.stats.failed_transactions == 0
    finally:
        link.close()


# ----------------------------------------------------------------------------- virtual clock


def virtual_driver(emulator: RoboClawEmulator, clock: VirtualClock) -> CoilDriver:
    assert emulator.port is not None
    driver = CoilDriver(
        emulator.port,
        baudrate=BAUD,
        timeout_margin=T,  # the emulator's replies are never late by accident either
        controller_timeout=0.5,
        host_timeout=0.1,
        clock=clock,
    )
    driver.connect()
    return driver


def test_watchdog_on_a_virtual_clock_faults_only_when_clock_time_passes(
    emulator: RoboClawEmulator, wait_until
) -> None:
    clock = VirtualClock(start=100.0)
    driver = virtual_driver(emulator, clock)
    try:
        assert driver.clock is clock
        driver.arm(LIMITS)
        driver.set_duty(0.3, 0.3)
        clock.advance(0.09)
        time.sleep(0.4)  # 4 host_timeouts of real time: 20 watchdog polls
        assert driver.state is CoilState.RUNNING
        n_before = len(emulator.received)
        clock.advance(0.02)  # 0.11 s of clock time since set_duty > host_timeout
        wait_until(lambda: driver.state is CoilState.FAULT, 5.0, "watchdog fault")
        assert "host heartbeat lost" in (driver.fault_reason or "")
        assert "for 0.110 s" in (driver.fault_reason or "")
        assert "NOT acknowledged" not in (driver.fault_reason or "")
        assert [r.raw[:6] for r in emulator.received[n_before:]] == [ZERO_BOTH]
    finally:
        driver.close()


def test_watchdog_on_a_virtual_clock_ignores_real_time(emulator: RoboClawEmulator) -> None:
    clock = VirtualClock()
    driver = virtual_driver(emulator, clock)
    try:
        driver.arm(LIMITS)
        driver.set_duty(0.3, -0.3)
        for _ in range(4):  # heartbeats 0.099 s apart on the clock, 0.15 s in real time
            clock.advance(0.099)
            time.sleep(0.15)
            assert driver.state is CoilState.RUNNING
            driver.heartbeat()
        clock.advance(0.099)
        time.sleep(0.3)
        assert driver.state is CoilState.RUNNING
        assert emulator.duty_raw == (round(0.3 * 32767), round(-0.3 * 32767))
    finally:
        driver.close()
