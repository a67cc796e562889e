"""Argument checks shared by the RoboClaw protocol, link and coil driver.

Each check returns the value converted (``int`` or finite ``float``) or raises with one
message format for the whole package: ``"<name>=<value> is out of range; allowed range is
<lo>..<hi>"`` (``ValueError``) or ``"<name> must be ..."`` (``TypeError``).  Booleans are
refused where numbers are expected.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["check_int", "check_real"]


def check_int(name: str, value: object, lo: int, hi: int, *, hexfmt: bool = False) -> int:
    """Return ``value`` as int after checking its type and the range ``lo..hi``.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : object
        The value to check; any :class:`numbers.Integral` except ``bool``.
    lo, hi : int
        Inclusive bounds.
    hexfmt : bool, optional
        Write the value and the bounds in hex (``0x80``) in the message.

    Returns
    -------
    int
        ``int(value)``.

    Raises
    ------
    TypeError
        If ``value`` is not an integer.
    ValueError
        If it is outside ``lo..hi``.
    """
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


def check_real(name: str, value: object, lo: float, hi: float, *, unit: str = "") -> float:
    """Return ``value`` as a finite float in ``[lo, hi]``.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : object
        The value to check; any :class:`numbers.Real` except ``bool``.
    lo, hi : float
        Inclusive bounds.
    unit : str, optional
        Unit appended to the numbers in the message, e.g. ``" s"``.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    TypeError
        If ``value`` is not a real number.
    ValueError
        If it is not finite or outside ``[lo, hi]``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    fvalue = float(value)
    if not math.isfinite(fvalue) or not lo <= fvalue <= hi:
        raise ValueError(
            f"{name}={fvalue!r}{unit} is out of range; allowed range is {lo!r}..{hi!r}{unit}"
        )
    return fvalue
