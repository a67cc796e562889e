"""The report's sections, one function ``section(ctx) -> Section`` for each part of the paper.

Each computes with the library, writes its figures into the context's output folder
(:meth:`~magswim.reproduce.scheduler.Context.savefig`) and returns the numbers it compared
(:class:`~magswim.reproduce.report.Section`). :data:`SECTIONS` lists them in the report's order.
The modules group them by the paper's sections: :mod:`.geometry` (Figs. 3-5), :mod:`.swimming`
(Figs. 4, 6, 7a), :mod:`.stability` (sec. IV-D), :mod:`.design` (sec. IV-C),
:mod:`.experiments` (Figs. 8, 9) and :mod:`.hydrodynamics` (beyond the paper); :mod:`._common`
holds what they share.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .design import section_design
from .experiments import section_trajectories, section_turning
from .geometry import section_geometry
from .hydrodynamics import section_hydrodynamics
from .stability import section_floquet
from .swimming import section_limit_cycles, section_translation

if TYPE_CHECKING:
    from ..context import Context
    from ..report import Section

__all__ = ["SECTIONS", "section_design", "section_floquet", "section_geometry",
           "section_hydrodynamics", "section_limit_cycles", "section_trajectories",
           "section_translation", "section_turning"]

SECTIONS: list[Callable[[Context], Section]] = [
    section_geometry,
    section_translation,
    section_limit_cycles,
    section_floquet,
    section_design,
    section_trajectories,
    section_turning,
    section_hydrodynamics,
]
