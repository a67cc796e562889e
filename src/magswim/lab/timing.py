"""Link timing of a real-time run, derived from the baud rate and the control period.

One control period of :class:`~magswim.lab.runner.Experiment` sends a duty command (34, a
one-byte acknowledgement), reads the coil currents (49, 6 bytes) and, every few periods, the
status word (90, 6 bytes). Each transaction may be retried; a retry first waits out the
controller's 10 ms inter-byte gap. :func:`derive_timing` turns the control rate, the baud rate
and the optional settings of the ``[driver]`` section into a :class:`LinkTiming` and refuses a
combination the control period cannot meet, with one line that names the setting to change.

Rules (all times in seconds, ``T`` the control period):

* reply timeout (one attempt) = wire time of the longest reply + margin, margin
  ``clip(T / 4, 4 ms, 10 ms)`` unless set;
* the worst period ``W`` = every transaction of one period failing all its attempts:
  ``n_commands * (retries + 1) * (reply_timeout + 11 ms)``;
* host heartbeat (the driver's watchdog) defaults to ``max(0.1, 2 (T + W))``; it must be at
  least ``2 T`` and at least ``T + W``, so a healthy loop, or one whose period is spent on
  retries, never trips it;
* the controller's own serial timeout must exceed ``T + W`` (else it would stop the coils
  between two healthy periods);
* the status word is read at ``status_hz`` (>= 2 Hz, at most the control rate).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .roboclaw import BITS_PER_BYTE, INTER_BYTE_TIMEOUT

__all__ = ["LinkTiming", "derive_timing"]

#: Bytes of the longest reply the loop reads (currents or status: 4 data + 2 CRC).
LONGEST_REPLY = 6
#: Transactions in one control period in the worst case (duty, currents, status).
COMMANDS_PER_PERIOD = 3


@dataclass(frozen=True)
class LinkTiming:
    """Timing of the serial link for one run.

    Attributes
    ----------
    period_s : float
        Control period [s].
    reply_timeout_s : float
        Time one attempt waits for its reply [s].
    retries : int
        Extra attempts after a failed one.
    host_heartbeat_s : float
        The driver's watchdog: no duty command for this long faults the run [s].
    controller_timeout_s : float
        The controller's own serial timeout, programmed on connect [s].
    status_every : int
        Read the controller's status word every this many periods.
    max_consecutive_failures : int
        Failed transactions in a row that fault the driver.
    worst_period_s : float
        Time one period takes when every transaction in it fails all attempts [s].
    """

    period_s: float
    reply_timeout_s: float
    retries: int
    host_heartbeat_s: float
    controller_timeout_s: float
    status_every: int
    max_consecutive_failures: int
    worst_period_s: float

    def to_dict(self) -> dict:
        return asdict(self)


def _ms(s: float) -> str:
    return f"{s * 1e3:.1f} ms"


def derive_timing(rate_hz: float, baudrate: int, *, reply_timeout_ms: float | None = None,
                  retries: int = 2, host_heartbeat_s: float | None = None,
                  controller_timeout_s: float = 0.4, status_hz: float = 5.0,
                  max_consecutive_failures: int = 3) -> LinkTiming:
    """Derive and check the link timing of a run.

    Parameters
    ----------
    rate_hz : float
        Control rate [Hz].
    baudrate : int
        Serial line rate [bit/s].
    reply_timeout_ms : float, optional
        Reply timeout of one attempt [ms]; derived when ``None``.
    retries : int
        Extra attempts per transaction, 0..10.
    host_heartbeat_s : float, optional
        Driver watchdog [s]; derived when ``None``.
    controller_timeout_s : float
        Controller serial timeout [s].
    status_hz : float
        Status-word reads per second, >= 2 Hz.
    max_consecutive_failures : int
        Failed transactions in a row before the driver faults, 1..100.

    Returns
    -------
    LinkTiming

    Raises
    ------
    ValueError
        One line naming the setting, its value and what it must be.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"run.rate_hz = {rate_hz!r} is out of range; allowed range is > 0 Hz")
    period = 1.0 / float(rate_hz)
    if not (0 <= int(retries) <= 10):
        raise ValueError(f"driver.retries = {retries!r} is out of range; allowed range is 0..10")
    wire = LONGEST_REPLY * BITS_PER_BYTE / float(baudrate)
    if reply_timeout_ms is None:
        reply = wire + min(max(period / 4.0, 0.004), 0.010)
    else:
        reply = float(reply_timeout_ms) * 1e-3
        if not (math.isfinite(reply) and wire < reply <= 1.0):
            raise ValueError(
                f"driver.reply_timeout_ms = {reply_timeout_ms!r} is out of range; allowed range "
                f"is ({wire * 1e3:.2f}, 1000] ms (the wire time of a {LONGEST_REPLY}-byte reply "
                f"at {baudrate} bit/s is {wire * 1e3:.2f} ms)")
    worst = COMMANDS_PER_PERIOD * (int(retries) + 1) * (reply + INTER_BYTE_TIMEOUT + 0.001)
    if host_heartbeat_s is None:
        heartbeat = max(0.1, 2.0 * (period + worst))
    else:
        heartbeat = float(host_heartbeat_s)
        need = max(2.0 * period, period + worst)
        if not (math.isfinite(heartbeat) and heartbeat >= need):
            raise ValueError(
                f"driver.host_heartbeat_s = {host_heartbeat_s!r} s is too short for a control "
                f"period of {_ms(period)} (run.rate_hz = {rate_hz:g}) with a worst period of "
                f"{_ms(worst)} ({retries} retries of {_ms(reply)}): it must be >= {need:.3f} s; "
                f"raise host_heartbeat_s or run.rate_hz")
    if not controller_timeout_s > period + worst:
        raise ValueError(
            f"run.rate_hz = {rate_hz:g} Hz is too slow for driver.controller_timeout_s = "
            f"{controller_timeout_s:g} s: one control period ({_ms(period)}) plus a worst period "
            f"of retries ({_ms(worst)}) must be shorter than the controller's serial timeout, "
            f"else it stops the coils between two commands; raise run.rate_hz to >= "
            f"{1.0 / max(controller_timeout_s - worst, 1e-9):.1f} Hz or lower driver.retries / "
            f"driver.reply_timeout_ms")
    if not (math.isfinite(status_hz) and 2.0 <= status_hz):
        raise ValueError(f"driver.status_hz = {status_hz!r} is out of range; allowed range is "
                         f">= 2 Hz")
    status_every = max(1, int(math.floor(rate_hz / status_hz)))
    if not (1 <= int(max_consecutive_failures) <= 100):
        raise ValueError(f"driver.max_consecutive_failures = {max_consecutive_failures!r} is out "
                         f"of range; allowed range is 1..100")
    return LinkTiming(period, reply, int(retries), heartbeat, float(controller_timeout_s),
                      status_every, int(max_consecutive_failures), worst)
