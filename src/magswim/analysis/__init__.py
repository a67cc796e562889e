"""Stability analysis of the swimmer's steady response to periodic fields.

* :mod:`.floquet` - stroboscopic map, periodic orbits by Newton with the variational Jacobian,
  Floquet multipliers and their classification, first-harmonic fits;
* :mod:`.basins` - basins of attraction over initial orientations, phase portraits;
* :mod:`.continuation` - pseudo-arclength continuation of orbits through folds;
* :mod:`.stability` - multipliers along a parameter, loss of stability and step-out;
* :mod:`.paper` - fit of the paper's unstated parameters to its red loop, multipliers compared;
* :mod:`.efficiency` - dissipated power, Lighthill efficiency and energy per body length of a
  cycle.
"""

from .basins import BasinResult, Portrait, basins, phase_portrait, torus_distance
from .continuation import Branch, Fold, continue_orbit
from .efficiency import Efficiency, efficiency
from .floquet import (
    FloquetBatch,
    FloquetError,
    FloquetResult,
    Harmonics,
    classify_multipliers,
    fit_harmonics,
    floquet,
    floquet_batch,
    stroboscopic_map,
)
from .groups import group_swimmers, slender_group_swimmers
from .paper import LoopFit, compare_with_paper, finite_difference_multipliers, fit_red_loop
from .stability import (
    StabilityScan,
    Transition,
    field_winding,
    find_transitions,
    harmonic_rotating,
    multiplier_cells,
    scan_amplitude,
    scan_frequency,
    scan_magnetization_ratio,
    scan_magnetoviscous,
    stability_scan,
)

__all__ = [
    "BasinResult",
    "Efficiency",
    "efficiency",
    "Branch",
    "Fold",
    "continue_orbit",
    "FloquetBatch",
    "FloquetError",
    "FloquetResult",
    "Harmonics",
    "LoopFit",
    "Portrait",
    "StabilityScan",
    "Transition",
    "basins",
    "classify_multipliers",
    "compare_with_paper",
    "field_winding",
    "find_transitions",
    "finite_difference_multipliers",
    "fit_harmonics",
    "fit_red_loop",
    "harmonic_rotating",
    "multiplier_cells",
    "floquet",
    "floquet_batch",
    "phase_portrait",
    "scan_amplitude",
    "slender_group_swimmers",
    "group_swimmers",
    "scan_frequency",
    "scan_magnetization_ratio",
    "scan_magnetoviscous",
    "stability_scan",
    "stroboscopic_map",
    "torus_distance",
]
