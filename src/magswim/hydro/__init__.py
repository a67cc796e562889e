"""Hydrodynamics of planar chains of slender links beyond resistive force theory.

Strategy objects (:mod:`magswim.hydro.models`): :class:`RFT` (local drag), :class:`SlenderBody`
(nonlocal: regularised Stokeslets on the link centrelines with the links' mutual interaction) and
:class:`Wall` (a plane wall parallel to the swimming plane, for either model). Kernels
(:mod:`magswim.hydro.stokeslets`, :mod:`magswim.hydro.chain`): the regularised Stokeslet matrix
with and without the wall image system, the generalised resistance ``R`` of an N-link chain, the
velocity ``R^{-1} Q`` and the body-frame form. Tabulation (:mod:`magswim.hydro.tabulate`): the
two-link resistance as a Chebyshev interpolant in the joint angle. Cargo
(:mod:`magswim.hydro.cargo`): a sphere at one end of the chain (``chain_resistance(...,
cargo=Cargo(radius, viscosity))``): a Stokes sphere with RFT, regularised point forces that
interact with the links in the nonlocal model.

This layer sits just above magswim's base: it imports nothing else from magswim.
:class:`magswim.model.Swimmer` takes its models (``hydrodynamics=``) and a cargo (``cargo=``).
"""

from .cargo import (
    Cargo,
    cargo_map,
    cargo_resistance,
    resolve_cargo,
    sphere_calibration,
    sphere_points,
)
from .chain import (
    body_frame_resistance,
    chain_resistance,
    chain_velocity,
    joint_spring_torques,
    kinematic_velocity,
    panel_forces,
    rotation_transform,
    to_world,
)
from .models import (
    BLOB_FACTOR,
    RFT,
    HydroModel,
    SlenderBody,
    Wall,
    slender_body_coefficients,
    wall_coefficients,
)
from .stokeslets import stokeslet_matrix
from .tabulate import TwoLinkTable, table_velocity, tabulate_two_link

__all__ = [
    "BLOB_FACTOR",
    "Cargo",
    "cargo_map",
    "cargo_resistance",
    "resolve_cargo",
    "sphere_calibration",
    "sphere_points",
    "RFT",
    "HydroModel",
    "SlenderBody",
    "TwoLinkTable",
    "Wall",
    "body_frame_resistance",
    "chain_resistance",
    "chain_velocity",
    "joint_spring_torques",
    "kinematic_velocity",
    "panel_forces",
    "rotation_transform",
    "slender_body_coefficients",
    "stokeslet_matrix",
    "table_velocity",
    "tabulate_two_link",
    "to_world",
    "wall_coefficients",
]
