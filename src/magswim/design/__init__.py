"""Design of swimmers and fields: the optimal magnetisation distribution (``(c1, c2)`` sweep
with refinement), the stability map over ``(Mn_1, c2/c1)``, frequency / amplitude response,
and selectivity between two swimmers."""

from .magnetization import (
    PAPER_RATIO,
    MagnetizationSweep,
    Optimum,
    feasible,
    magnetization_cells,
    paper_choice,
    paper_fit,
    refine_optimum,
    steady_displacement,
    sweep_magnetizations,
)
from .response import (
    ResponseCurve,
    Selectivity,
    amplitude_response,
    frequency_response,
    rotating,
    selectivity,
)
from .stability_map import StabilityMap, stability_map

__all__ = [
    "PAPER_RATIO",
    "MagnetizationSweep",
    "Optimum",
    "ResponseCurve",
    "Selectivity",
    "StabilityMap",
    "amplitude_response",
    "feasible",
    "frequency_response",
    "magnetization_cells",
    "paper_choice",
    "paper_fit",
    "refine_optimum",
    "rotating",
    "selectivity",
    "stability_map",
    "steady_displacement",
    "sweep_magnetizations",
]


def __getattr__(name: str):
    # PAPER_CHOICE = (Mn_1, 2 Mn_1) is computed (our red-loop fit) on first access, not pasted
    if name == "PAPER_CHOICE":
        return paper_choice()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
