"""Dimensionless swimmers of the nonlocal model or with a cargo, built from groups: one
definition for the design sweep (:mod:`magswim.design`) and the stability maps
(:func:`multiplier_cells`).

The RFT analyses build swimmers from dimensionless groups
(:meth:`magswim.model.Swimmer.from_groups`: ``L_1 = 1``, ``B0 = omega = 1``, the magneto-viscous
numbers ``c_i``). :func:`slender_group_swimmers` does the same for nonlocal slender-body
hydrodynamics (:class:`magswim.hydro.SlenderBody`): links of aspect ratio
:data:`SBT_ASPECT_RATIO` in a fluid of viscosity 1, ``c_i`` in units of the links' own
free-space slender-body normal drag, optionally above a wall and carrying a spherical cargo.
:func:`group_swimmers` also builds RFT swimmers with a cargo: a sphere needs the fluid's
viscosity, which the RFT groups do not fix, so these links are given the drag of the same
slender links (``xi_n = 4 pi mu / (ln(L/a) + 1/2)`` at ``L / a =`` :data:`SBT_ASPECT_RATIO`,
``mu = 1``; ``xi_t = drag_ratio xi_n``) and the sphere the links' viscosity: ``c_i`` in units
of that ``xi_n``, the Stokes sphere at its end (no interaction with the links, RFT's own
locality). As the radius vanishes the cells become the cargo-free RFT ones.
:func:`check_hydro` checks those options, one line each.
"""

from __future__ import annotations

import numpy as np

from .._validate import require_choice, require_range
from ..model.swimmer import Swimmer

__all__ = ["CARGO_RADIUS_MAX", "HYDRO_MODELS", "SBT_ASPECT_RATIO", "check_hydro",
           "group_swimmers", "is_single", "slender_group_swimmers"]

#: Hydrodynamic models of the group-built analyses: ``"rft"`` (the paper's, at ``drag_ratio``)
#: and ``"sbt"`` (nonlocal slender body, :class:`magswim.hydro.SlenderBody`, links of aspect ratio
#: :data:`SBT_ASPECT_RATIO`; ``c_i`` then refers to the links' free-space slender-body normal
#: drag ``4 pi mu / (ln(L/a) + 1/2)``).
HYDRO_MODELS = ("rft", "sbt")
#: the largest cargo radius of the group-built swimmers [L_1]
CARGO_RADIUS_MAX = 10.0
#: ``L / a`` of the links of the ``"sbt"`` swimmers (and of the slender links whose drag sizes
#: the RFT swimmers' cargo): the paper's swimmer's (5 mm / 0.25 mm).
SBT_ASPECT_RATIO = 20.0


def slender_group_swimmers(c1, c2, wall_gap: float | None = None,
                           cargo_radius: float | None = None,
                           cargo_end: str = "tail") -> list[Swimmer]:
    """One nonlocal swimmer per cell ``(c1, c2)`` (arrays of one size; they share one two-link
    table: same links, model and cargo), in the units of
    :meth:`magswim.model.Swimmer.from_groups` (``L_1 = 1``, ``mu = 1``, ``B0 = omega = 1``),
    above a wall ``wall_gap`` [L_1] below the swimming plane if given (``c_i`` still in units of
    the free-space slender-body drag), carrying an unmagnetised sphere of ``cargo_radius``
    [L_1] at ``cargo_end`` if given (:class:`magswim.hydro.Cargo`, touching the end link,
    interacting with the links and the wall)."""
    from ..hydro import Cargo, SlenderBody, Wall, slender_body_coefficients

    model = SlenderBody(1.0, 1.0 / SBT_ASPECT_RATIO,
                        wall=None if wall_gap is None else Wall(wall_gap))
    cargo = None if cargo_radius is None else Cargo(float(cargo_radius), 1.0, cargo_end)
    xi_n = float(slender_body_coefficients(1.0, SBT_ASPECT_RATIO)[1])
    return [Swimmer.from_groups(magnetoviscous_t=[a, b], xi_n=xi_n).replace(
        hydrodynamics=model, cargo=cargo)
        for a, b in zip(np.asarray(c1, float).reshape(-1), np.asarray(c2, float).reshape(-1),
                        strict=True)]


def is_single(hydro: str, cargo_radius: float | None = None) -> bool:
    """Whether the group-built cells of ``hydro`` with ``cargo_radius`` are single swimmers
    (:func:`group_swimmers`, solved one after another): nonlocal ones and any with a cargo."""
    return hydro == "sbt" or cargo_radius is not None


def group_swimmers(c1, c2, *, hydro: str = "sbt", drag_ratio: float = 0.5,
                   wall_gap: float | None = None, cargo_radius: float | None = None,
                   cargo_end: str = "tail") -> list[Swimmer]:
    """The single swimmers of the cells ``(c1, c2)`` (arrays of one size) where
    :func:`is_single`: :func:`slender_group_swimmers` for ``hydro="sbt"`` (``drag_ratio``
    unused), and for ``hydro="rft"`` RFT links at ``drag_ratio`` carrying a Stokes sphere of
    ``cargo_radius`` [L_1] at ``cargo_end`` (module docstring: the links' drag that of slender
    links of aspect ratio :data:`SBT_ASPECT_RATIO` in a fluid of viscosity 1, the sphere's
    ``6 pi a``, ``8 pi a^3``). Check the options first (:func:`check_hydro`)."""
    if hydro == "sbt":
        return slender_group_swimmers(c1, c2, wall_gap, cargo_radius, cargo_end)
    if cargo_radius is None:
        raise ValueError("group_swimmers: RFT cells without a cargo are one batch "
                         "(Swimmer.from_groups), not single swimmers")
    from ..hydro import Cargo, slender_body_coefficients

    cargo = Cargo(float(cargo_radius), 1.0, cargo_end)
    xi_n = float(slender_body_coefficients(1.0, SBT_ASPECT_RATIO)[1])
    return [Swimmer.from_groups(magnetoviscous_t=[a, b], drag_ratio=drag_ratio,
                                xi_n=xi_n).replace(cargo=cargo)
            for a, b in zip(np.asarray(c1, float).reshape(-1), np.asarray(c2, float).reshape(-1),
                            strict=True)]


def check_hydro(hydro: str, wall_gap=None, cargo_radius=None, cargo_end: str = "tail") -> None:
    """``hydro`` (:data:`HYDRO_MODELS`), ``wall_gap`` [L_1] (``"sbt"`` only), ``cargo_radius``
    [L_1] (either model) and ``cargo_end``: ValueError naming the parameter, its value and its
    range."""
    require_choice("hydro", hydro, HYDRO_MODELS)
    if wall_gap is not None:
        if hydro != "sbt":
            raise ValueError(f"wall_gap is for hydro='sbt' (with RFT at a fixed drag ratio a "
                             f"wall only rescales time in these units), got hydro={hydro!r}")
        require_range("wall_gap", wall_gap, gt=1.0 / SBT_ASPECT_RATIO, finite=True)
    require_choice("cargo_end", cargo_end, ("tail", "head"))
    if cargo_radius is not None:
        a = float(require_range("cargo_radius", cargo_radius, gt=0.0, le=CARGO_RADIUS_MAX,
                                finite=True))
        if wall_gap is not None and float(wall_gap) < 2.0 * a:
            raise ValueError(f"wall_gap must be >= 2 cargo_radius = {2.0 * a:g} L_1 (the "
                             f"sphere well above the wall), got {float(wall_gap):g}")
