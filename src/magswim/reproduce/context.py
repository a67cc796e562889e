"""The context a section of the report computes in (:class:`Context`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Context"]


@dataclass
class Context:
    """What a section computes in: the output folder for its figures, quick mode, and a cache
    (the paper's swimmer on its cycle) that the sections of one :func:`_run_sections` call
    share."""

    out: Path
    quick: bool
    cache: dict = field(default_factory=dict)

    def savefig(self, fig, name: str) -> str:
        import matplotlib.pyplot as plt

        path = self.out / name
        fig.savefig(path, dpi=90 if self.quick else 120)
        plt.close(fig)
        return name
