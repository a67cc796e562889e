"""The report's model: rows of the paper-vs-ours table, figures, sections, and what they mean.

A section of :mod:`magswim.reproduce` returns a :class:`Section`: its title and text, its
:class:`Figure` s and the rows it compared. Every row (:class:`Comparison`, made by :func:`row`;
one entry of ``numbers.json``) carries

* ``value`` in ``unit`` (the unit its label states) and the paper's number in ``paper_unit``
  (``paper_value``: a number, the paper's words where it gives none, or None where it says
  nothing), with ``relative_difference = (value - paper_value) / paper_value`` on every row with a
  (non-zero) paper number and ``absolute_difference`` where the paper's number is 0;
* ``basis``: one of :data:`BASES`: ``"comparison"`` (an independent computation against the
  paper's number), ``"by construction"`` (it agrees because a parameter was fitted to it, or by an
  identity of the model: no evidence), ``"qualitative"`` (the paper states the result in words) or
  ``"ours"`` (the paper gives no number);
* ``how``: the function and parameters that computed it, and ``figure``: the figure it belongs to;
* ``note``: generated from the numbers - a conclusion is printed only when the numbers support
  it, with the tolerance used (:data:`TOLERANCES`).

Writing the report from these objects is :mod:`magswim.reproduce.writing`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

#: what a row's agreement with the paper means
BASES = {
    "comparison": "an independent computation compared with the paper's number",
    "by construction": "agrees because a parameter was fitted to it or by an identity of the "
                       "model: not evidence",
    "qualitative": "the paper states the result in words; ours is the number behind it",
    "ours": "the paper gives no number (our result, or a consistency check of our methods)",
}

#: tolerances behind the generated conclusions
TOLERANCES = {
    "theta_amplitude_rad": 0.01,   # red loop amplitudes, fit residual scale
    "theta_phase_rad": 0.02,       # red loop phases
    "multiplier_1_rel": 0.02,      # dominant Floquet multiplier against 0.0603
    "converged_rad": 1e-4,         # an orbit has reached the cycle (mod 2 pi)
    "direction": 1e-9,             # |dy/dx| below this: along X_w
    "methods_rel": 1e-6,           # two of our methods agree
    "exact": 1e-6,                 # "matches exactly"
    "ratio_on_limit_log": 1e-6,    # refined optimum on the ratio constraint (log ratio)
}


@dataclass(frozen=True)
class Comparison:
    """One row of the paper-vs-ours table (module docstring)."""

    quantity: str
    value: float | list | None
    unit: str
    paper_value: float | list | str | None
    paper_unit: str
    relative_difference: float | list | None
    absolute_difference: float | list | None
    basis: str
    how: str
    figure: str | None
    note: str
    paper: str  # display of paper_value
    ours: str   # display of value

    def to_dict(self) -> dict:
        return asdict(self)


def _num(x) -> bool:
    return isinstance(x, int | float | np.floating | np.integer) and not isinstance(x, bool)


def _differences(value, paper):
    """``(relative, absolute)`` differences for numeric paper values (elementwise for lists)."""
    if paper is None or isinstance(paper, str) or value is None:
        return None, None
    if isinstance(paper, list | tuple):
        pairs = [_differences(v, p) for v, p in zip(value, paper, strict=True)]
        rel = [r for r, _ in pairs]
        ab = [a for _, a in pairs]
        return (None if all(r is None for r in rel) else rel,
                None if all(a is None for a in ab) else ab)
    v, p = float(value), float(paper)
    if p == 0.0:
        return None, v - p
    return (v - p) / p, None


def _fmt(x, spec: str) -> str:
    if x is None:
        return "not stated"
    if isinstance(x, str):
        return x
    if isinstance(x, list | tuple):
        return ", ".join(_fmt(v, spec) for v in x)
    return format(float(x), spec)


def row(quantity: str, value, unit: str, *, paper=None, paper_unit: str | None = None,
        basis: str, how: str, figure: str | None, note: str = "", fmt: str = ".4g",
        paper_fmt: str | None = None, ours: str | None = None,
        paper_text: str | None = None) -> Comparison:
    """A :class:`Comparison` with its differences and display strings computed."""
    if basis not in BASES:
        raise ValueError(f"basis must be one of {sorted(BASES)}, got {basis!r}")
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if _num(value):
        value = float(value)
    rel, ab = _differences(value, paper)
    p_unit = unit if paper_unit is None else paper_unit
    if paper_text is None:
        paper_text = _fmt(paper, paper_fmt or fmt)
        if p_unit and paper is not None and not isinstance(paper, str):
            paper_text += f" {p_unit}"
    if ours is None:
        ours = _fmt(value, fmt) + (f" {unit}" if unit and value is not None else "")
    return Comparison(
        quantity=quantity, value=value, unit=unit, paper_value=paper, paper_unit=p_unit,
        relative_difference=rel, absolute_difference=ab, basis=basis, how=how, figure=figure,
        note=note, paper=paper_text, ours=ours)


@dataclass(frozen=True)
class Figure:
    """A figure of the report: its file (relative to the output folder) and caption."""

    path: str
    caption: str


@dataclass
class Section:
    """One section of the report: title, text, figures, table rows and its machine-readable
    numbers."""

    title: str
    text: str = ""
    figures: list[Figure] = field(default_factory=list)
    rows: list[Comparison] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)
