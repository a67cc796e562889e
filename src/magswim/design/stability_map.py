"""Stability map: the Floquet multipliers of the periodic orbit over a grid of magneto-viscous
number ``Mn_1`` and magnetisation ratio ``c2 / c1``, a design chart of which magnetisations
give a stable limit cycle that follows the field.

Every cell is the dimensionless two-link swimmer of :meth:`magswim.model.Swimmer.from_groups`
(``L_1 = 1``, ``B0 = omega = 1``, ``c_1 = Mn_1``, ``c_2 = ratio Mn_1``) under the paper's field
``(1, sin t)`` (``"classic"``) or a rotating one ``(cos t, sin t)`` (``"rotating"``), in the
model of :mod:`magswim.analysis.groups` (RFT at ``drag_ratio``, or nonlocal slender-body links,
optionally above a wall and with a spherical cargo, the design sweep's swimmers). The cell
function is :func:`magswim.analysis.multiplier_cells`; the grid runs in this process, or
through :func:`magswim.sweeps.map` (resumable store, process pool or Dask) when given a
``store`` or a ``scheduler``.

What the map shows: under the classic field every orbit follows (the field does not turn) and
the spectral radius says how fast a disturbance dies out per period; under a rotating field
the swimmer steps out where the magnetic torque cannot keep up with the drag. Two equal links
(``c2 / c1 = 1``) move as one straight rod, of rotational drag ``xi_n (2 L)^3 / 12`` and moment
``2 m``, so they follow exactly while ``Mn_1 > 1/3`` (a closed form the tests use).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from .._validate import as_float_array, require_choice, require_finite, require_int, require_range
from ..analysis.groups import check_hydro
from ..analysis.stability import multiplier_cells

__all__ = ["StabilityMap", "stability_map"]

#: the fields of a stability map, in units of ``B0`` and ``1 / omega``
MAP_FIELDS = ("classic", "rotating")
_OUTPUTS = {"abs_mu": {"dtype": "float64", "shape": (2,), "dims": ("multiplier",)},
            "spectral_radius": {"dtype": "float64"}, "converged": {"dtype": "bool"},
            "stable": {"dtype": "bool"}, "following": {"dtype": "bool"},
            "resolution": {"dtype": "float64"}}


@dataclasses.dataclass(frozen=True, eq=False)
class StabilityMap:
    """Floquet multipliers over ``(Mn_1, c2 / c1)``.

    Attributes
    ----------
    magnetoviscous : (n1,) array
        ``Mn_1 = c_1``, the first axis [-].
    magnetization_ratio : (n2,) array
        ``c2 / c1``, the second axis [-].
    spectral_radius : (n1, n2) array
        Largest multiplier modulus of the orbit the transient reached [-] (< 1: stable).
    abs_mu : (n1, n2, 2) array
        Both multiplier moduli, largest first [-].
    converged, stable, following : (n1, n2) bool arrays
        An orbit was found; it is stable; it is stable and turns with the field (1:1). A cell
        whose links fold onto each other (a nonlocal model's table range) has no orbit.
    resolution : (n1, n2) array
        The modulus below which a multiplier is not resolved by the integrator [-]
        (:mod:`magswim.analysis.floquet`): smaller values are upper bounds.
    field : str
        ``"classic"`` or ``"rotating"`` (:data:`MAP_FIELDS`).
    hydro : str
        ``"rft"`` or ``"sbt"`` (:data:`magswim.analysis.groups.HYDRO_MODELS`).
    info : dict
        ``drag_ratio``, ``transient_periods``, ``wall_gap_L``, ``cargo_radius_L``,
        ``cargo_end`` (lengths in ``L_1``).
    """

    magnetoviscous: np.ndarray
    magnetization_ratio: np.ndarray
    spectral_radius: np.ndarray
    abs_mu: np.ndarray
    converged: np.ndarray
    stable: np.ndarray
    following: np.ndarray
    resolution: np.ndarray
    field: str = "classic"
    hydro: str = "rft"
    info: dict = dataclasses.field(default_factory=dict)

    def step_out(self) -> np.ndarray:
        """``(n2,)``: for each ratio, the smallest ``Mn_1`` of the grid from which every larger
        one follows the field [-] (NaN where the top of the grid does not follow)."""
        out = np.full(self.magnetization_ratio.size, np.nan)
        for j in range(out.size):
            col = self.following[:, j]
            if col[-1]:
                bad = np.flatnonzero(~col)
                out[j] = self.magnetoviscous[0 if bad.size == 0 else bad[-1] + 1]
        return out

    def to_dict(self) -> dict:
        return {
            "normalisation": "Mn_1 = c_1 = V_1 h m_t,1 B0 / (xi_n1 L1^3 omega); ratio = c2 / c1",
            "magnetoviscous": self.magnetoviscous.tolist(),
            "magnetization_ratio": self.magnetization_ratio.tolist(),
            "spectral_radius": self.spectral_radius.tolist(), "abs_mu": self.abs_mu.tolist(),
            "converged": self.converged.tolist(), "stable": self.stable.tolist(),
            "following": self.following.tolist(), "resolution": self.resolution.tolist(),
            "step_out": self.step_out().tolist(),
            "field": self.field, "hydro": self.hydro, "info": dict(self.info),
        }


def _axis(name: str, v, default) -> np.ndarray:
    if v is None:
        return default
    a = as_float_array(name, v, ndim_min=1)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {a.shape}")
    require_finite(name, a)
    require_range(name, a, gt=0.0)
    if np.unique(a).size != a.size:
        raise ValueError(f"{name} must not repeat values, got {a.tolist()}")
    return a


def stability_map(
    magnetoviscous=None,
    magnetization_ratio=None,
    *,
    field: str = "classic",
    drag_ratio: float = 0.5,
    transient_periods: int = 200,
    hydro: str = "rft",
    wall_gap: float | None = None,
    cargo_radius: float | None = None,
    cargo_end: str = "tail",
    store=None,
    scheduler=None,
    chunks=None,
    max_workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> StabilityMap:
    """Floquet multipliers of the periodic orbit over a ``(Mn_1, c2 / c1)`` grid.

    Parameters
    ----------
    magnetoviscous : (n1,) array, optional
        ``Mn_1`` values, > 0 (default ``geomspace(0.02, 2, 25)``).
    magnetization_ratio : (n2,) array, optional
        ``c2 / c1`` values, > 0 (default ``linspace(0.25, 4, 16)``).
    field : {"classic", "rotating"}
        ``(1, sin t)`` (the paper's) or ``(cos t, sin t)``.
    drag_ratio : float
        ``xi_t / xi_n`` of the RFT links (> 0; unused with ``"sbt"``).
    transient_periods : int
        Periods simulated towards the orbit before Newton (>= 1).
    hydro, wall_gap, cargo_radius, cargo_end
        The model, as :func:`magswim.design.sweep_magnetizations`: ``"rft"`` or ``"sbt"``, a
        wall ``wall_gap`` [L_1] below the plane (``"sbt"`` only), a spherical cargo of
        ``cargo_radius`` [L_1] at ``cargo_end`` (either model).
    store, scheduler, chunks, max_workers
        With ``store`` (or a ``scheduler``) the grid runs through :func:`magswim.sweeps.map`
        (resumable, zarr or npz); otherwise in this process, a few rows of cells at a time.
    progress : callable ``(cells_done, total)``, optional

    Returns
    -------
    StabilityMap
    """
    mn = _axis("magnetoviscous", magnetoviscous, np.geomspace(0.02, 2.0, 25))
    ratio = _axis("magnetization_ratio", magnetization_ratio, np.linspace(0.25, 4.0, 16))
    require_choice("field", field, MAP_FIELDS)
    require_range("drag_ratio", drag_ratio, gt=0.0, finite=True)
    require_int("transient_periods", transient_periods, ge=1)
    check_hydro(hydro, wall_gap, cargo_radius, cargo_end)
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be callable(done, total), got {progress!r}")
    static: dict[str, Any] = {"drag_ratio": float(drag_ratio), "field": field,
                              "transient_periods": int(transient_periods), "hydro": hydro}
    for k, v in (("wall_gap", wall_gap), ("cargo_radius", cargo_radius)):
        if v is not None:  # (only then: the stores of maps without them stay valid)
            static[k] = float(v)
    if cargo_radius is not None:
        static["cargo_end"] = cargo_end
    total = mn.size * ratio.size
    if store is not None or scheduler is not None:
        from .. import sweeps

        ds = sweeps.map(multiplier_cells, {"magnetoviscous": mn, "magnetization_ratio": ratio},
                        static=static, store=store, scheduler=scheduler, chunks=chunks,
                        max_workers=max_workers, progress=progress,
                        outputs=_OUTPUTS)
        out = {k: np.asarray(ds[k]) for k in _OUTPUTS}
    else:
        g1, g2 = np.meshgrid(mn, ratio, indexing="ij")
        rows = max(1, -(-mn.size // 20))  # about 20 progress reports
        parts = []
        if progress is not None:
            progress(0, total)
        for i in range(0, mn.size, rows):
            parts.append(multiplier_cells(g1[i:i + rows], g2[i:i + rows], **static))
            if progress is not None:
                progress(min(i + rows, mn.size) * ratio.size, total)
        out = {k: np.concatenate([p[k] for p in parts], axis=0) for k in _OUTPUTS}
    return StabilityMap(
        magnetoviscous=mn, magnetization_ratio=ratio,
        spectral_radius=np.asarray(out["spectral_radius"], float),
        abs_mu=np.asarray(out["abs_mu"], float), converged=np.asarray(out["converged"], bool),
        stable=np.asarray(out["stable"], bool), following=np.asarray(out["following"], bool),
        resolution=np.asarray(out["resolution"], float), field=field, hydro=hydro,
        info={"drag_ratio": float(drag_ratio), "transient_periods": int(transient_periods),
              "wall_gap_L": None if wall_gap is None else float(wall_gap),
              "cargo_radius_L": None if cargo_radius is None else float(cargo_radius),
              "cargo_end": None if cargo_radius is None else cargo_end},
    )
