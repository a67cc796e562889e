"""What the RoboClaw link reports about itself: event kinds and counters.

:data:`EVENT_KINDS` names the events a :class:`~magswim.lab.roboclaw.link.RoboClaw` link
(and the :class:`~magswim.lab.roboclaw.coil.CoilDriver` on it) passes to an ``on_event``
callback, with the data each carries; :class:`LinkStats` counts the same steps (retries,
timeouts, CRC errors, discarded, late and garbage bytes, failed transactions) for run logs
and tests.  Plain data: no I/O.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["EVENT_KINDS", "EventCallback", "LinkStats"]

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
