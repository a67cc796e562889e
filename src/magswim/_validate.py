"""Input validation helpers shared by the whole package.

Every public entry point validates its input before doing any work, and the errors name the
parameter, the offending value and the allowed range, e.g.::

    ValueError: lengths must be > 0 (finite), got -0.001 at index 1
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _fmt(value: Any) -> str:
    """A value for an error message, as Python prints it (``-5.0``, not ``np.float64(-5.0)``)."""
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - anything that is not array-like is shown by repr
        return repr(value)
    if arr.dtype == object:
        return repr(value)
    if arr.ndim == 0:
        return repr(arr.item())
    if arr.size > 8:
        return f"array of shape {arr.shape}"
    return np.array2string(arr, precision=6, separator=", ")


def as_float_array(name: str, value: Any, *, ndim_min: int = 0) -> np.ndarray:
    """Convert ``value`` to a float64 array or raise a ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if arr.ndim < ndim_min:
        raise ValueError(f"{name} must have at least {ndim_min} dimension(s), got {_fmt(arr)}")
    return arr


def require_finite(name: str, arr: np.ndarray) -> np.ndarray:
    """Raise if any entry of ``arr`` is NaN or infinite."""
    bad = ~np.isfinite(arr)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{name} must be finite (no NaN or inf), got {_fmt(arr[idx] if idx else arr)}"
            + (f" at index {idx if len(idx) > 1 else idx[0]}" if idx else "")
        )
    return arr


def require_range(
    name: str,
    value: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    finite: bool = False,
) -> np.ndarray:
    """Check that every entry of ``value`` lies in the given (open or closed) range.

    Parameters
    ----------
    name : str
        Named in the error message.
    value : float or array-like
    gt, ge, lt, le : float, optional
        Bounds (``>``, ``>=``, ``<``, ``<=``).
    finite : bool
        Also refuse infinities (NaN always fails).

    Returns
    -------
    numpy.ndarray
        The value as a float array.
    """
    arr = as_float_array(name, value)
    ok = np.ones(arr.shape, dtype=bool)
    parts = []
    if gt is not None:
        ok &= arr > gt
        parts.append(f"> {gt:g}")
    if ge is not None:
        ok &= arr >= ge
        parts.append(f">= {ge:g}")
    if lt is not None:
        ok &= arr < lt
        parts.append(f"< {lt:g}")
    if le is not None:
        ok &= arr <= le
        parts.append(f"<= {le:g}")
    if finite or not (gt is not None or lt is not None or ge is not None or le is not None):
        ok &= np.isfinite(arr)
        if parts:
            parts.append("finite")
    ok &= ~np.isnan(arr)
    if not np.all(ok):
        idx = tuple(int(i) for i in np.argwhere(~ok)[0])
        where = f" at index {idx if len(idx) > 1 else idx[0]}" if idx else ""
        bad = _fmt(arr[idx] if idx else arr)
        raise ValueError(f"{name} must be {' and '.join(parts) or 'finite'}, got {bad}{where}")
    return arr


def require_int(name: str, value: Any, *, ge: int | None = None, le: int | None = None) -> int:
    """Check an integer parameter and its range."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {_fmt(value)}")
    v = int(value)
    if ge is not None and v < ge:
        raise ValueError(f"{name} must be >= {ge}, got {v}")
    if le is not None and v > le:
        raise ValueError(f"{name} must be <= {le}, got {v}")
    return v


def require_choice(name: str, value: Any, choices: list[str] | tuple[str, ...]) -> str:
    """Check a string parameter against its allowed choices."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got "
                         f"{_fmt(value)}")
    return value
