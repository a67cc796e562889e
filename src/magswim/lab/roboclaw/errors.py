"""Exceptions of the RoboClaw link and of the coil driver.

Two families: :class:`RoboClawError` and its subclasses are link failures (no answer,
garbage, bad CRC, a dead port) raised by :class:`~magswim.lab.roboclaw.link.RoboClaw`
after all retries; :class:`CoilDriverError` and its subclasses are refusals and faults of
:class:`~magswim.lab.roboclaw.coil.CoilDriver` that are not link errors (wrong state,
over-current, an error status).
"""

from __future__ import annotations

__all__ = [
    "CoilDriverError",
    "CoilOvercurrentError",
    "CoilStateError",
    "RoboClawCRCError",
    "RoboClawConnectionError",
    "RoboClawError",
    "RoboClawProtocolError",
    "RoboClawTimeout",
]


class RoboClawError(Exception):
    """Base class of every link-level RoboClaw failure."""


class RoboClawTimeout(RoboClawError):
    """The controller did not answer (or answered too little) after all retries."""


class RoboClawProtocolError(RoboClawError):
    """The controller answered something the protocol does not allow.

    Raised when every attempt of a write command got garbage where its ``0xFF``
    acknowledgement was expected (see "Bad acknowledgement and resynchronisation" in
    :mod:`magswim.lab.roboclaw.link`), or when a read-back does not match what was written.
    """


class RoboClawCRCError(RoboClawProtocolError):
    """Every reply to a read failed its CRC check (after all retries)."""


class RoboClawConnectionError(RoboClawError):
    """The serial port is not open, could not be opened, or failed (e.g. unplugged)."""


class CoilDriverError(RuntimeError):
    """Base class of the coil driver's failures that are not link errors.

    Raised by :class:`~magswim.lab.roboclaw.coil.CoilDriver`.
    """


class CoilStateError(CoilDriverError):
    """The operation is not allowed in the driver's current state.

    See :class:`~magswim.lab.roboclaw.coil.CoilState`.
    """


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
