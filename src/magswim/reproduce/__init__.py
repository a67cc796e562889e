"""``magswim reproduce``: regenerate the paper's figures and numbers, side by side with the paper.

Each section is a function ``section(ctx) -> Section`` that computes with the library, writes its
figures into the output folder and returns the numbers it compared. The report (HTML with the
figures inline, and the same as Markdown) lists every figure with its parameters and a table of
paper-vs-ours values. ``quick=True`` shortens every computation (for CI) without changing what
is computed.

The package, in three parts:

* :mod:`.report`: the report's model: a row of the table (:class:`Comparison`, made by
  :func:`row`: values, the paper's number, differences, basis, how, note), :class:`Figure`,
  :class:`Section`, the bases of agreement (:data:`BASES`) and the tolerances behind the
  generated conclusions (:data:`TOLERANCES`); :mod:`.writing` writes ``numbers.json``,
  ``report.md`` and ``report.html`` from it;
* :mod:`.sections`: the sections, grouped by the paper's sections, in the report's order
  (:data:`SECTIONS`);
* :mod:`.context`: the :class:`Context` a section computes in;
* :mod:`.scheduler`: running the sections in turn or shared among processes by their cost
  (:data:`SECTION_COST`), progress, and :func:`run_reproduction`, the entry point that
  ``magswim reproduce`` calls.

Every public name is importable from here.
"""

from __future__ import annotations

from .context import Context
from .report import BASES, TOLERANCES, Comparison, Figure, Section
from .report import row as row
from .scheduler import SECTION_COST as SECTION_COST
from .scheduler import run_reproduction
from .sections import SECTIONS
from .sections import section_design as section_design
from .sections import section_floquet as section_floquet
from .sections import section_geometry as section_geometry
from .sections import section_hydrodynamics as section_hydrodynamics
from .sections import section_limit_cycles as section_limit_cycles
from .sections import section_trajectories as section_trajectories
from .sections import section_translation as section_translation
from .sections import section_turning as section_turning

# the other public names above (``name as name``) are re-exported beside these
__all__ = ["Comparison", "Figure", "Section", "Context", "run_reproduction", "SECTIONS",
           "BASES", "TOLERANCES"]
