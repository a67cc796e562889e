"""Floquet multipliers along a parameter, and where the 1:1 response is lost.

:func:`stability_scan` solves the periodic orbit at each value of a parameter (one batched
:func:`floquet_batch` call, each point started from a transient) and :func:`find_transitions`
reads the events between consecutive values:

* ``"fold"``: a real multiplier crosses +1 (saddle-node of the orbit),
* ``"flip"``: a real multiplier crosses -1 (period doubling),
* ``"torus"``: a complex pair crosses the unit circle (Neimark-Sacker),
* ``"step-out"`` (``"step-in"`` the reverse): the swimmer stops *following* the field, i.e. no
  stable 1:1 periodic orbit with the field's winding is found any more: Newton does not converge
  (quasi-periodic response), the orbit found winds differently (for a rotating field: the
  swimmer no longer turns once per field period), or it is not stable.

The crossing value is estimated by linear interpolation of ``|mu|_max - 1`` (or of the rotation
number) between the two grid values. The ``scan_*`` helpers build the swimmers and fields for the
usual parameters: ``Mn_1``, the magnetisation ratio ``c2 / c1``, the frequency and the field
amplitude.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .._validate import as_float_array, require_finite, require_range
from ..fields.program import FieldProgram, classic
from ..model.swimmer import Swimmer
from .floquet import FloquetBatch, floquet_batch
from .groups import check_hydro, group_swimmers, is_single

__all__ = [
    "Transition",
    "StabilityScan",
    "stability_scan",
    "find_transitions",
    "field_winding",
    "scan_magnetoviscous",
    "scan_magnetization_ratio",
    "scan_frequency",
    "scan_amplitude",
    "multiplier_cells",
    "harmonic_rotating",
]


@dataclass(frozen=True)
class Transition:
    """An event between two consecutive parameter values.

    Attributes
    ----------
    kind : str
        ``"fold"``, ``"flip"``, ``"torus"``, ``"step-out"``, ``"step-in"`` (module
        docstring).
    between : (float, float)
        The parameter values bracketing it.
    estimate : float
        Interpolated parameter value.
    detail : str
    """

    kind: str
    between: tuple
    estimate: float
    detail: str = ""

    def to_dict(self) -> dict:
        return {"kind": self.kind, "between": [float(v) for v in self.between],
                "estimate": float(self.estimate), "detail": self.detail}


@dataclass(frozen=True, eq=False)
class StabilityScan:
    """Multipliers along one parameter.

    Attributes
    ----------
    parameter : str
    values : (M,) array
    units : str
    result : FloquetBatch
        Orbits and multipliers (leading axis M).
    transitions : list of Transition
    """

    parameter: str
    values: np.ndarray
    units: str
    result: FloquetBatch
    transitions: list

    @property
    def multipliers(self) -> np.ndarray:
        return self.result.multipliers

    @property
    def spectral_radius(self) -> np.ndarray:
        return self.result.spectral_radius

    @property
    def stable(self) -> np.ndarray:
        return self.result.stable

    @property
    def resolution(self) -> np.ndarray:
        """``(M,)``: modulus below which an eigenvalue of the monodromy is not resolved by the
        integrator (:mod:`magswim.analysis.floquet`); plot multipliers clipped at it."""
        res = self.result.resolution
        return np.full(len(self.values), np.nan) if res is None else np.asarray(res)

    @property
    def resolved(self) -> np.ndarray:
        """``(M, N)`` bool: False where ``|mu|`` is only known to be below :attr:`resolution`."""
        return self.result.resolved

    @property
    def from_liouville(self) -> np.ndarray:
        """``(M, N)`` bool: the multiplier comes from Liouville's formula ``exp(int tr Df dt) /
        prod(others)`` (below the resolution of the eigenvalues)."""
        lio = self.result.from_liouville
        return np.zeros(self.multipliers.shape, dtype=bool) if lio is None else lio

    def first(self, *kinds: str) -> Transition | None:
        """The first transition of one of ``kinds`` (all kinds when none given)."""
        for t in self.transitions:
            if not kinds or t.kind in kinds:
                return t
        return None

    def to_dict(self) -> dict:
        return {"parameter": self.parameter, "units": self.units,
                "values": self.values.tolist(), "result": self.result.to_dict(),
                "transitions": [t.to_dict() for t in self.transitions]}


def _interp_zero(x0, x1, f0, f1) -> float:
    if not (np.isfinite(f0) and np.isfinite(f1)) or f1 == f0:
        return float(0.5 * (x0 + x1))
    return float(x0 + (x1 - x0) * (-f0) / (f1 - f0))


def find_transitions(values, res: FloquetBatch, expected_winding=None,
                     tol: float = 1e-6) -> list[Transition]:
    """Events between consecutive entries of a scan (module docstring).

    Parameters
    ----------
    values : (M,) array, increasing
    res : FloquetBatch with M entries
    expected_winding : (N,) ints, optional
        Winding of the 1:1 response (see :func:`field_winding`); default the winding at the
        first stable converged value.
    tol : float
        Multipliers within ``tol`` of the unit circle count as neutral (not following).

    Notes
    -----
    The swimmer *follows* the field at a value when a periodic orbit was found there, it is
    stable with ``|mu|_max < 1 - tol``, and its winding is ``expected_winding``. ``"step-out"``
    marks following -> not following in the order of ``values`` and ``"step-in"`` the reverse;
    ``"fold"``, ``"flip"`` and ``"torus"`` mark a multiplier crossing the unit circle between
    two converged orbits.
    """
    v = np.asarray(values, dtype=float)
    out: list[Transition] = []
    conv = np.asarray(res.converged)
    rho = np.where(conv, res.spectral_radius, np.nan)
    rot = np.asarray(res.rotation, dtype=float)
    wind = np.asarray(res.winding)
    stable = conv & (np.nan_to_num(rho, nan=np.inf) < 1.0 - tol)
    if expected_winding is None and np.any(stable):
        expected_winding = wind[np.argmax(stable)]
    if expected_winding is None:
        following = np.zeros(len(v), dtype=bool)
        exp_w = None
    else:
        exp_w = np.broadcast_to(np.asarray(expected_winding), wind.shape[1:])
        following = stable & np.all(wind == exp_w, axis=1)
    for i in range(len(v) - 1):
        a, b = v[i], v[i + 1]
        if conv[i] and conv[i + 1]:
            ra, rb = rho[i] - 1.0, rho[i + 1] - 1.0
            if abs(ra) > tol and abs(rb) > tol and np.sign(ra) != np.sign(rb):
                j = i if ra > 0 else i + 1  # the side where the crossing multiplier is outside
                mu = res.multipliers[j][0]
                if abs(mu.imag) > 1e-9 * max(1.0, abs(mu)):
                    kind = "torus"
                elif mu.real < 0:
                    kind = "flip"
                else:
                    kind = "fold"
                way = "loses" if ra < 0 else "gains"
                out.append(Transition(kind, (a, b), _interp_zero(a, b, ra, rb),
                                      f"orbit {way} stability (|mu|max {rho[i]:.4g} -> "
                                      f"{rho[i + 1]:.4g})"))
        if following[i] != following[i + 1]:
            j = i + 1 if following[i] else i  # the side that does not follow
            if not conv[j]:
                why = "no 1:1 periodic orbit found"
            elif exp_w is not None and not np.all(wind[j] == exp_w):
                why = f"orbit winding {wind[j].tolist()} instead of {exp_w.tolist()}"
            else:
                why = f"orbit not stable (|mu|max {rho[j]:.4g})"
            est = 0.5 * (a + b)
            if exp_w is not None and np.all(np.isfinite(rot[[i, i + 1]])):
                # where the mean rotation per period of the transient leaves the expected one
                f0 = np.max(np.abs(rot[i] - exp_w)) - 0.5
                f1 = np.max(np.abs(rot[i + 1] - exp_w)) - 0.5
                if np.sign(f0) != np.sign(f1):
                    est = float(np.clip(_interp_zero(a, b, f0, f1), min(a, b), max(a, b)))
            kind = "step-out" if following[i] else "step-in"
            out.append(Transition(kind, (a, b), est,
                                  f"{why}; mean rotation {np.round(rot[i], 3).tolist()} -> "
                                  f"{np.round(rot[i + 1], 3).tolist()} turns per period"))
    return out


def field_winding(field: FieldProgram, period: float | None = None, samples: int = 512) -> int:
    """Turns of the field direction ``atan2(By, Bx)`` over one period (0 for the paper's
    ``B0 (1, sin wt)``, 1 for a counter-clockwise rotating field); the winding of the 1:1
    response of every link."""
    T = field.period if period is None else period
    if not T:
        raise ValueError(f"field {field.label!r} has no period")
    b = field(np.linspace(0.0, T, samples + 1))
    ang = np.unwrap(np.arctan2(b[:, 1], b[:, 0]))
    return int(np.round((ang[-1] - ang[0]) / (2 * np.pi)))


def stability_scan(
    parameter: str,
    values,
    build: Callable[[np.ndarray], tuple[Swimmer, FieldProgram | Sequence[FieldProgram]]],
    *,
    units: str = "",
    expected_winding=None,
    **floquet_kwargs,
) -> StabilityScan:
    """Multipliers of the periodic orbit along ``values`` of a parameter.

    Parameters
    ----------
    parameter : str
        Name for the result.
    values : (M,) array, strictly increasing
    build : callable
        ``build(values) -> (swimmers, fields)``: a swimmer batch of shape ``(M,)`` (or one, or
        a list of M single swimmers: those with a hydrodynamic model or a cargo, which do not
        batch) and one field (or M).
    units : str
    expected_winding : (N,) ints, optional
        The 1:1 response's winding (default: :func:`field_winding` of the first field for every
        link).
    **floquet_kwargs
        Passed to :func:`floquet_batch` (``transient_periods``, ``tol``, ...).
    """
    v = as_float_array("values", values, ndim_min=1)
    require_finite("values", v)
    if v.ndim != 1 or v.size < 1:
        raise ValueError(f"values must be a non-empty 1-D array, got shape {v.shape}")
    if v.size > 1 and np.any(np.diff(v) <= 0):
        raise ValueError("values must be strictly increasing")
    sw, fields = build(v)
    floquet_kwargs.setdefault("transient_periods", 200)
    floquet_kwargs.setdefault("harmonics", False)
    res = floquet_batch(sw, fields, **floquet_kwargs)
    if expected_winding is None:
        f0 = fields if isinstance(fields, FieldProgram) else fields[0]
        expected_winding = np.full(res.theta.shape[1], field_winding(f0, float(res.period[0])))
    return StabilityScan(parameter, v, units, res, find_transitions(v, res, expected_winding))


def _mn_swimmers(mn, ratio, drag_ratio):
    mn = np.asarray(mn, dtype=float)
    ratio = np.broadcast_to(np.asarray(ratio, dtype=float), mn.shape)
    return Swimmer.from_groups(magnetoviscous_t=np.stack([mn, ratio * mn], -1),
                               drag_ratio=drag_ratio)


def scan_magnetoviscous(values, *, magnetization_ratio: float = 2.0, drag_ratio: float = 0.5,
                        field: FieldProgram | None = None, **kw) -> StabilityScan:
    """Along ``Mn_1`` (dimensionless swimmer ``Swimmer.from_groups``; field default
    ``classic(1, 1)``: ``B0 = omega = 1``, period ``2 pi``)."""
    require_range("values", values, gt=0.0)
    fld = classic(1.0, 1.0) if field is None else field
    return stability_scan("magnetoviscous", values,
                          lambda v: (_mn_swimmers(v, magnetization_ratio, drag_ratio), fld),
                          units="-", **kw)


def scan_magnetization_ratio(values, *, magnetoviscous: float = 0.1, drag_ratio: float = 0.5,
                             field: FieldProgram | None = None, **kw) -> StabilityScan:
    """Along ``c2 / c1`` at fixed ``Mn_1`` (dimensionless swimmer, ``classic(1, 1)``)."""
    fld = classic(1.0, 1.0) if field is None else field
    return stability_scan(
        "magnetization_ratio", values,
        lambda v: (_mn_swimmers(np.full(v.shape, magnetoviscous), v, drag_ratio), fld),
        units="-", **kw)


def scan_frequency(swimmer: Swimmer, omegas, *, b0: float,
                   field_factory: Callable[[float, float], FieldProgram] = classic,
                   **kw) -> StabilityScan:
    """Along the angular frequency ``omega`` [rad/s] of ``field_factory(b0, omega)`` for one SI
    swimmer (the paper's: ``magswim.presets.paper_swimmer()``, ``b0 = 3e-3``)."""
    require_range("omegas", omegas, gt=0.0)
    require_range("b0", b0, gt=0.0)
    return stability_scan("omega", omegas,
                          lambda v: (swimmer, [field_factory(b0, float(w)) for w in v]),
                          units="rad/s", **kw)


def scan_amplitude(swimmer: Swimmer, b0s, *, omega: float,
                   field_factory: Callable[[float, float], FieldProgram] = classic,
                   **kw) -> StabilityScan:
    """Along the field amplitude ``B0`` [T] of ``field_factory(B0, omega)``."""
    require_range("b0s", b0s, gt=0.0)
    require_range("omega", omega, gt=0.0)
    return stability_scan("b0", b0s,
                          lambda v: (swimmer, [field_factory(float(b), omega) for b in v]),
                          units="T", **kw)


def multiplier_cells(magnetoviscous, magnetization_ratio, *, drag_ratio: float = 0.5,
                     field: str = "classic", transient_periods: int = 200, hydro: str = "rft",
                     wall_gap: float | None = None, cargo_radius: float | None = None,
                     cargo_end: str = "tail") -> dict:
    """Floquet multipliers over arrays of ``Mn_1`` and ``c2 / c1`` (any equal shape): the cell
    function of a 2-D stability map with :func:`magswim.sweeps.map` (module-level, picklable).

    Parameters
    ----------
    magnetoviscous, magnetization_ratio : arrays of one shape
    drag_ratio : float
    field : ``"classic"`` (``(1, sin t)``) or ``"rotating"`` (``(cos t, sin t)``), in units of
        ``B0`` and ``1 / omega``
    transient_periods : int
    hydro, wall_gap, cargo_radius, cargo_end
        ``"rft"`` (at ``drag_ratio``) or ``"sbt"``: nonlocal slender-body links, ``Mn_1`` in
        units of their own slender-body drag, optionally above a wall ``wall_gap`` [L_1]
        (``"sbt"`` only); either with a spherical cargo of ``cargo_radius`` [L_1] (with RFT a
        Stokes sphere, the links' drag then sized as slender links':
        :mod:`magswim.analysis.groups`, as the design sweep's); nonlocal swimmers and any with
        a cargo are solved one after another; one whose links fold onto each other (beyond
        its two-link table) is a cell without an orbit (not converged, NaN multipliers).

    Returns
    -------
    dict
        ``abs_mu (..., 2)``, ``spectral_radius``, ``converged``, ``stable`` and ``following``
        (stable with the field's winding) of the input shape, ``winding (..., 2)``,
        ``resolution`` (the modulus below which an eigenvalue is not resolved) and ``resolved
        (..., 2)`` (False: ``abs_mu`` is only an upper bound; multipliers below the resolution
        come from Liouville's formula where one alone is, see :mod:`magswim.analysis.floquet`).
    """
    if field not in ("classic", "rotating"):
        raise ValueError(f"field must be 'classic' or 'rotating', got {field!r}")
    check_hydro(hydro, wall_gap, cargo_radius, cargo_end)
    mn = np.asarray(magnetoviscous, dtype=float)
    ratio = np.asarray(magnetization_ratio, dtype=float)
    shape = np.broadcast_shapes(mn.shape, ratio.shape)
    mn, ratio = np.broadcast_to(mn, shape).ravel(), np.broadcast_to(ratio, shape).ravel()
    fld = classic(1.0, 1.0) if field == "classic" else harmonic_rotating(1.0, 1.0)
    sw = (group_swimmers(mn, ratio * mn, hydro=hydro, drag_ratio=drag_ratio, wall_gap=wall_gap,
                         cargo_radius=cargo_radius, cargo_end=cargo_end)
          if is_single(hydro, cargo_radius) else _mn_swimmers(mn, ratio, drag_ratio))
    # a single swimmer whose links fold beyond its table is a cell without an orbit
    res = floquet_batch(sw, fld, transient_periods=transient_periods, harmonics=False,
                        on_failure="nan")
    kexp = field_winding(fld)
    follow = res.stable & np.all(res.winding == kexp, axis=1) & (res.spectral_radius < 1 - 1e-6)
    return {
        "abs_mu": np.abs(res.multipliers).reshape(*shape, -1),
        "spectral_radius": res.spectral_radius.reshape(shape),
        "converged": res.converged.reshape(shape),
        "stable": res.stable.reshape(shape),
        "following": follow.reshape(shape),
        "winding": res.winding.reshape(*shape, -1),
        "resolution": np.asarray(res.resolution, dtype=float).reshape(shape),
        "resolved": res.resolved.reshape(*shape, -1),
    }


def harmonic_rotating(b0: float, omega: float) -> FieldProgram:
    """``B0 (cos wt, sin wt)`` [T], a counter-clockwise rotating field."""
    from ..fields.program import harmonic

    return harmonic(omega, cos=(b0, 0.0), sin=(0.0, b0))
