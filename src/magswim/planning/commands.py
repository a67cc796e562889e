"""Entry points for the command line (``magswim plan ...``, ``magswim track``).

Each function validates its input, runs the planner or the harness and returns a result object
with ``to_dict()`` (JSON-able, SI). Lengths are SI metres here; the CLI converts lab units.

* ``magswim plan rectangle --side 5mm`` -> :func:`plan_rectangle_cmd`
* ``magswim plan arc --radius 3mm``     -> :func:`plan_arc_cmd`
* ``magswim plan turn``                 -> :func:`plan_turn_cmd`
* ``magswim plan path FILE``            -> :func:`plan_path_file` (CSV of ``x_mm, y_mm``)
* ``magswim track --closed-loop``       -> :func:`track`
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ._geometry import ReferencePath, validate_points
from .characterize import Characterization
from .harness import (
    Plant,
    TrackingComparison,
    TrackingResult,
    compare_loops,
    run_closed_loop,
    run_open_loop,
)
from .planner import (
    Plan,
    default_character,
    plan_arc,
    plan_path,
    plan_rectangle,
    plan_turn,
    plan_waypoints,
)

__all__ = [
    "load_waypoints_csv",
    "plan_rectangle_cmd",
    "plan_arc_cmd",
    "plan_turn_cmd",
    "plan_path_file",
    "track",
]


def load_waypoints_csv(path: str | Path) -> np.ndarray:
    """Read waypoints from a CSV with columns ``x_mm, y_mm`` (header line and ``#`` comments
    optional); returns ``(K, 2)`` [m], validated."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"path {str(p)!r} does not exist")
    rows: list[list[float]] = []
    for lineno, line in enumerate(p.read_text().splitlines(), 1):
        s = line.split("#", 1)[0].strip()
        if not s:
            continue
        parts = [v.strip() for v in s.replace(";", ",").split(",") if v.strip()]
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            if not rows and lineno <= 2:  # a header line
                continue
            raise ValueError(f"{p}:{lineno}: expected two numbers x_mm, y_mm, got {s!r}") \
                from None
        if len(vals) < 2:
            raise ValueError(f"{p}:{lineno}: expected two numbers x_mm, y_mm, got {s!r}")
        rows.append(vals[:2])
    if not rows:
        raise ValueError(f"{p}: no waypoints found (expected rows x_mm, y_mm)")
    return validate_points(f"waypoints in {p.name}", np.asarray(rows) * 1e-3)


def plan_rectangle_cmd(side: float = 5e-3, height: float | None = None, *,
                       character: Characterization | None = None, **kwargs) -> Plan:
    """``magswim plan rectangle --side 5mm``: the paper's rectangle (eq. 14), ``side`` [m]."""
    return plan_rectangle(side, height, character=character, **kwargs)


def plan_arc_cmd(radius: float = 3e-3, sweep: float = math.pi / 2, *,
                 character: Characterization | None = None, **kwargs) -> Plan:
    """``magswim plan arc --radius 3mm``: an arc of ``radius`` [m], ``sweep`` [rad]."""
    return plan_arc(radius, sweep, character=character, **kwargs)


def plan_turn_cmd(angle: float = math.pi, *, w_slow: float | None = None,
                  character: Characterization | None = None, **kwargs) -> Plan:
    """``magswim plan turn``: turn in place by ``angle`` [rad] at ``w_slow`` (default w/10)."""
    return plan_turn(angle, w_slow=w_slow, character=character, **kwargs)


def plan_path_file(path: str | Path, *, corner_radius: float = 0.0,
                   character: Characterization | None = None, **kwargs) -> Plan:
    """``magswim plan path FILE``: waypoints from a CSV of ``x_mm, y_mm``; sharp corners
    (switches) unless ``corner_radius`` [m] > 0 rounds them."""
    pts = load_waypoints_csv(path)
    return plan_waypoints(pts, corner_radius, character=character, **kwargs)


def track(reference=None, *, closed_loop: bool = True, compare: bool = False,
          plant: Plant | None = None, side: float = 5e-3,
          character: Characterization | None = None, control_period: float | None = None,
          **controller_kwargs) -> TrackingResult | TrackingComparison:
    """``magswim track [--closed-loop]``: follow ``reference`` (default: a ``side`` [m]
    square) on a mismatched ``plant`` (default :meth:`Plant.mismatched`).

    Returns the closed-loop :class:`TrackingResult` (``closed_loop=True``), the open-loop one
    (the plan's schedule played on the plant), or both in a :class:`TrackingComparison`
    (``compare=True``).
    """
    ch = default_character() if character is None else character
    pl = Plant.mismatched() if plant is None else plant
    if reference is None:
        plan = plan_rectangle(side, character=ch)
    elif isinstance(reference, Plan):
        plan = reference
    else:
        ref = reference if isinstance(reference, ReferencePath) else \
            ReferencePath.polyline(reference)
        plan = plan_path(ref, character=ch)
    if compare:
        return compare_loops(plan, pl, control_period=control_period, **controller_kwargs)
    if closed_loop:
        return run_closed_loop(plan.reference, pl, character=ch, q0=plan.q0,
                               t0=plan.schedule.t0, control_period=control_period,
                               **controller_kwargs)
    return run_open_loop(plan, pl)
