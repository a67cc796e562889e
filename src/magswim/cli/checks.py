"""Input checks shared by the commands: numbers and integers within their ranges, the
``--animate`` file name, and one-line warnings naming the command.

A check raises ValueError with a message naming the option, its allowed range and the value as
typed (``--b0-mt must be in (0, 1000] mT, got nan``); the error boundary prints it as one line,
exit code 2, before any work.
"""

from __future__ import annotations

import math
from pathlib import Path

import click


def _show(value) -> str:
    """A value in a message as the user typed it (``-5.0``, ``nan``; not ``np.float64(...)``)."""
    if isinstance(value, float):
        return repr(value)
    item = getattr(value, "item", None)
    return repr(item() if callable(item) else value)


def _number(option: str, value: float, *, gt=None, ge=None, lt=None, le=None,
            unit: str = "") -> float:
    """``value`` if it is finite and within the bounds, else ValueError such as
    ``--b0-mt must be in (0, 1000] mT, got nan``."""
    from ..config import range_text

    v = float(value)
    ok = math.isfinite(v) and (gt is None or v > gt) and (ge is None or v >= ge) and \
        (lt is None or v < lt) and (le is None or v <= le)
    if not ok:
        raise ValueError(f"{option} must be {range_text(gt, ge, lt, le, unit=unit)}, "
                         f"got {_show(v)}")
    return v


def _integer(option: str, value: int, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` if ``lo <= value <= hi``, else ValueError like ``--n must be in [2, 400]``."""
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        rule = f"in [{lo}, {hi}]" if lo is not None and hi is not None else (
            f">= {lo}" if lo is not None else f"<= {hi}")
        raise ValueError(f"{option} must be {rule}, got {value}")
    return value


def _animation_name(option: str, name: str | None) -> str | None:
    """The file name of ``--animate`` (inside ``--out``), checked for its suffix."""
    if name is None:
        return None
    if Path(name).suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"{option} must end in .mp4 or .gif, got {name!r}")
    return Path(name).name


def _warn(ctx_path: str, text: str) -> None:
    click.echo(f"{ctx_path}: warning: {text}", err=True)


def _command_path() -> str:
    ctx = click.get_current_context(silent=True)
    return ctx.command_path if ctx is not None else "magswim"
