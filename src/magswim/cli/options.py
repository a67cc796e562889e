"""The options shared by the commands that work on the paper's swimmer, and what they give.

``--mn``, ``--ratio``, ``--b0-mt`` and ``--freq-hz`` (:func:`_paper_swimmer_opts`) and the
model options ``--hydro``, ``--wall-gap-mm`` and ``--cargo-radius-mm`` (:func:`_model_opts`);
:func:`_paper_setup` checks them and builds the swimmer and its field, :func:`_with_model` gives
a swimmer the model and cargo (as the ``[swimmer]`` config keys of the same names would).
"""

from __future__ import annotations

import math
from typing import Any

import click

from .checks import _command_path, _number, _warn

_B0_RANGE: dict[str, Any] = {"gt": 0, "le": 1000, "unit": "mT"}
_FREQ_RANGE: dict[str, Any] = {"gt": 0, "le": 1e4, "unit": "Hz"}


def _paper_swimmer_opts(f):
    f = click.option("--mn", "mn", type=float, default=0.1, show_default=True,
                     help="Magneto-viscous number of link 1 at --b0-mt and --freq-hz.")(f)
    f = click.option("--ratio", "ratio", type=float, default=2.0, show_default=True,
                     help="Magnetisation ratio c2/c1.")(f)
    f = click.option("--b0-mt", "b0_mT", type=float, default=3.0, show_default=True,
                     help="Field amplitude B0 [mT].")(f)
    f = click.option("--freq-hz", "freq_Hz", type=float, default=1.0, show_default=True,
                     help="Forcing frequency [Hz].")(f)
    return _model_opts(f)


def _model_opts(f):
    """``--hydro``, ``--wall-gap-mm`` and ``--cargo-radius-mm`` for a command that works on
    the paper's swimmer (:func:`_paper_setup` applies them)."""
    f = click.option("--hydro", "hydro", type=click.Choice(["rft", "sbt"]), default="rft",
                     show_default=True,
                     help="Hydrodynamics: rft (the paper's, drag ratio 1/2) or sbt (nonlocal "
                          "slender body, links 0.25 mm in radius).")(f)
    f = click.option("--wall-gap-mm", "wall_gap_mm", type=float, default=None,
                     help="A plane wall this far below the centreline plane [mm].")(f)
    f = click.option("--cargo-radius-mm", "cargo_radius_mm", type=float, default=None,
                     help="Tow a spherical cargo of this radius [mm] at the tail, in "
                          "(0, 100].")(f)
    return f


def _mn_warning(mn: float, b0_mT: float, freq_Hz: float, freq_flag: str = "--freq-hz") -> None:
    """Warn when Mn_1 (held fixed) at a field or frequency other than the paper's 3 mT, 1 Hz
    changes the magnetisation."""
    factor = freq_Hz / (b0_mT / 3.0)
    if abs(factor - 1.0) > 1e-9:
        _warn(_command_path(), f"--mn {mn:g} is Mn_1 at --b0-mt {b0_mT:g} and {freq_flag} "
                               f"{freq_Hz:g}, so the magnetisation is {factor:.4g}x that of "
                               f"the swimmer with Mn_1 = {mn:g} at 3 mT, 1 Hz")


def _paper_setup(mn, ratio, b0_mT, freq_Hz, hydro="rft", wall_gap_mm=None,
                 cargo_radius_mm=None):
    """The paper's swimmer and field from the shared options; ``--hydro``, ``--wall-gap-mm``
    and ``--cargo-radius-mm`` give it the model and cargo the ``[swimmer]`` config keys of the
    same names would (:meth:`magswim.config.SwimmerConfig.with_hydrodynamics`)."""
    from ..fields import classic
    from ..presets import paper_swimmer

    _number("--mn", mn, gt=0)
    _number("--ratio", ratio, ge=0)
    _number("--b0-mt", b0_mT, **_B0_RANGE)
    _number("--freq-hz", freq_Hz, **_FREQ_RANGE)
    _check_model_opts(wall_gap_mm, cargo_radius_mm)
    _mn_warning(mn, b0_mT, freq_Hz)
    w = 2 * math.pi * freq_Hz
    sw = paper_swimmer(magnetoviscous=mn, magnetization_ratio=ratio, b0=b0_mT * 1e-3, omega=w)
    return _with_model(sw, hydro, wall_gap_mm, cargo_radius_mm), classic(b0_mT * 1e-3, w)


def _check_model_opts(wall_gap_mm, cargo_radius_mm) -> None:
    if wall_gap_mm is not None:
        _number("--wall-gap-mm", wall_gap_mm, gt=0, le=1e4)
    if cargo_radius_mm is not None:
        _number("--cargo-radius-mm", cargo_radius_mm, gt=0, le=100)


def _with_model(sw, hydro="rft", wall_gap_mm=None, cargo_radius_mm=None):
    """``sw`` (links of the paper's radius) with the model and cargo of :func:`_model_opts`, as
    the ``[swimmer]`` config keys of the same names would give it
    (:meth:`magswim.config.SwimmerConfig.with_hydrodynamics`)."""
    from ..config import SwimmerConfig
    from ..presets import PAPER

    sec = SwimmerConfig(hydrodynamics=hydro, wall_gap_mm=wall_gap_mm,
                        cargo_radius_mm=cargo_radius_mm)
    return sec.with_hydrodynamics(sw, PAPER.link_radius)
