"""The :class:`Swimmer`: a planar chain of N >= 2 slender ferromagnetic links.

All parameters are SI in the public API. Every array parameter may carry leading batch dimensions
(a *batch of parameter sets*): ``lengths`` has shape ``(..., N)``, ``stiffness`` ``(..., N-1)`` and
so on, and the kernels evaluate the whole batch without a Python loop per sample.

Dimensionless groups
--------------------
With the first link as reference (length ``L_1``, normal drag ``xi_n1``) and a forcing of amplitude
``B0`` [T] at angular frequency ``omega`` [rad/s], the model depends only on

* ``drag_ratio``  ``xi_t,i / xi_n,i`` (1/2 for very slender links) and ``xi_n,i / xi_n1``;
* ``length_ratio`` ``L_i / L_1``;
* ``magnetoviscous_t`` and ``magnetoviscous_n``: ``Mn_i = V_i h m_i B0 / (xi_n1 L_1^3 omega)``,
  magnetic over viscous torque at the forcing frequency, per tangential and normal component;
* ``elastoviscous``: ``k_i / (xi_n1 L_1^3 omega)``, spring over viscous torque.

:meth:`Swimmer.groups` gives this view, :meth:`Swimmer.from_groups` builds a swimmer from it, and
the two are inverse to each other (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._validate import as_float_array, require_finite, require_range
from . import kernels
from .drag import slender_body_drag

if TYPE_CHECKING:  # the models are imported on first use (see _hydro)
    from numpy.typing import ArrayLike

    from ..hydro import RFT, Cargo, SlenderBody

__all__ = ["Swimmer", "DimensionlessGroups"]


def _broadcast_links(name: str, value, n: int, batch: tuple[int, ...] | None = None) -> np.ndarray:
    arr = as_float_array(name, value)
    require_finite(name, arr)
    if arr.ndim == 0:
        arr = np.full((n,), float(arr))
    if arr.shape[-1] != n:
        raise ValueError(f"{name} must have {n} entries along its last axis, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class DimensionlessGroups:
    """Dimensionless view of a swimmer under a forcing ``(B0, omega)``; arrays are ``(..., N)``.

    Attributes
    ----------
    drag_ratio : xi_t,i / xi_n,i
    normal_drag_ratio : xi_n,i / xi_n1
    length_ratio : L_i / L_1
    magnetoviscous_t, magnetoviscous_n : V_i h m_{t,n},i B0 / (xi_n1 L_1^3 omega)
    elastoviscous : (..., N-1) k_i / (xi_n1 L_1^3 omega)
    rest_angles : (..., N-1) rest values of theta_{i+1} - theta_i [rad]
    """

    drag_ratio: np.ndarray
    normal_drag_ratio: np.ndarray
    length_ratio: np.ndarray
    magnetoviscous_t: np.ndarray
    magnetoviscous_n: np.ndarray
    elastoviscous: np.ndarray
    rest_angles: np.ndarray

    @property
    def magnetization_ratio(self) -> np.ndarray:
        """Tangential magnetisation of each link over the first's, ``m_t,i / m_t,1``
        (the paper's ``c_i / c_1``)."""
        return self.magnetoviscous_t / self.magnetoviscous_t[..., :1]

    def as_dict(self) -> dict:
        out = {k: np.asarray(getattr(self, k)).tolist() for k in self.__dataclass_fields__}
        out["magnetization_ratio"] = np.asarray(self.magnetization_ratio).tolist()
        return out


@dataclass(frozen=True, eq=False)
class Swimmer:
    """A chain of N >= 2 rigid slender magnetised links joined by passive or elastic hinges.

    Parameters
    ----------
    lengths : (..., N) array [m]
        Link lengths ``L_i`` > 0.
    volumes : (..., N) array [m^3]
        Magnetic volume ``V_i`` >= 0 of each link.
    magnetization : float or (...,) array [A/m]
        Internal magnetisation magnitude ``h`` >= 0.
    m_t, m_n : (..., N) arrays [-]
        Dimensionless tangential and normal magnetisation components of each link in its body
        frame (the paper's ``m_t``, ``m_n``); the link's moment is ``V h (m_t t + m_n n)``.
    xi_t, xi_n : float or (..., N) arrays [Pa s], optional
        RFT drag per unit length along and across each link, > 0. Required when
        ``hydrodynamics`` is None; otherwise they follow from the model (see below).
    stiffness : float or (..., N-1) array [N m / rad]
        Torsional stiffness of each joint, >= 0 (0 is the paper's passive joint).
    rest_angles : float or (..., N-1) array [rad]
        Rest value of ``theta_{i+1} - theta_i`` for the springs.
    hydrodynamics : None, magswim.hydro.RFT or magswim.hydro.SlenderBody
        The hydrodynamic model (a strategy object of :mod:`magswim.hydro`):

        * ``None`` (default): resistive force theory with ``xi_t``, ``xi_n``.
        * ``RFT(xi_t, xi_n, wall=None)``: resistive force theory with the model's coefficients,
          which become the swimmer's ``xi_t``, ``xi_n`` (``(N,)`` arrays [Pa s]); giving
          different ``xi_t`` or ``xi_n`` as well is refused. A wall-corrected ``RFT`` is local
          too: every compiled RFT path handles it.
        * ``SlenderBody(viscosity, radius, ...)``: nonlocal slender-body hydrodynamics (the
          links' mutual interaction, optionally a wall). The RFT kernels do not apply:
          :meth:`packed` and everything built on it (:mod:`magswim.model.kinematics`,
          :func:`magswim.simulate.simulate_batch`, the analyses) refuse such a swimmer, and
          :func:`magswim.simulate.simulate` integrates it with the model
          (:mod:`magswim.simulate.nonlocal_path`). ``xi_t``, ``xi_n`` are then *reference* values
          used only as scales (:meth:`groups`, :meth:`viscous_time`): by default the local
          free-space slender-body coefficients of each link
          (:func:`magswim.hydro.slender_body_coefficients` at ``L_i / a_i``). Such a swimmer
          is a single parameter set (``batch_shape == ()``) and needs ``L_i / a_i >= 4``.
    cargo : None or magswim.hydro.Cargo
        A sphere attached to one end (:mod:`magswim.hydro.cargo`): with RFT a Stokes sphere
        without interaction, with ``SlenderBody`` regularised point forces that interact with
        the links; it takes the model's wall, and a magnetised cargo adds its couple to its
        link (:meth:`torques`). A swimmer with cargo is a single parameter set and goes the
        model's way (:attr:`is_local` is False: :func:`magswim.simulate.simulate` integrates it
        with the two-link table for N = 2, directly for N > 2).

    Notes
    -----
    State ``q = (x, y, theta_1, ..., theta_N)`` with ``(x, y)`` [m] the position of the **free
    end of link 1** and ``theta_i`` [rad] the absolute angle of link i to ``X_w``.
    """

    lengths: np.ndarray
    volumes: np.ndarray
    magnetization: np.ndarray
    m_t: np.ndarray
    m_n: np.ndarray
    if TYPE_CHECKING:  # never None once built: __post_init__ resolves them (from the model)
        xi_t: np.ndarray
        xi_n: np.ndarray
    else:
        xi_t: np.ndarray | None = None
        xi_n: np.ndarray | None = None
    stiffness: np.ndarray = field(default_factory=lambda: np.zeros(1))
    rest_angles: np.ndarray = field(default_factory=lambda: np.zeros(1))
    hydrodynamics: RFT | SlenderBody | None = None
    cargo: Cargo | None = None

    if TYPE_CHECKING:
        # the constructor the dataclass generates, as it is called: array-likes (and None for
        # the drag a model gives), which __post_init__ stores as validated float arrays
        def __init__(self, lengths: ArrayLike, volumes: ArrayLike, magnetization: ArrayLike,
                     m_t: ArrayLike, m_n: ArrayLike, xi_t: ArrayLike | None = None,
                     xi_n: ArrayLike | None = None, stiffness: ArrayLike = ...,
                     rest_angles: ArrayLike = ...,
                     hydrodynamics: RFT | SlenderBody | None = None,
                     cargo: Cargo | None = None) -> None: ...

    def __post_init__(self) -> None:
        lengths = as_float_array("lengths", self.lengths, ndim_min=1)
        require_finite("lengths", lengths)
        n = lengths.shape[-1]
        if n < 2:
            raise ValueError(f"lengths must describe N >= 2 links, got N = {n}")
        require_range("lengths", lengths, gt=0.0)
        vals = {
            "volumes": _broadcast_links("volumes", self.volumes, n),
            "m_t": _broadcast_links("m_t", self.m_t, n),
            "m_n": _broadcast_links("m_n", self.m_n, n),
        }
        vals["xi_t"], vals["xi_n"], xi_derived = _resolve_drag(
            self.hydrodynamics, lengths, self.xi_t, self.xi_n)
        require_range("volumes", vals["volumes"], ge=0.0)
        require_range("xi_t", vals["xi_t"], gt=0.0)
        require_range("xi_n", vals["xi_n"], gt=0.0)
        mag = as_float_array("magnetization", self.magnetization)
        require_finite("magnetization", mag)
        require_range("magnetization", mag, ge=0.0)
        k = as_float_array("stiffness", self.stiffness)
        require_finite("stiffness", k)
        if k.ndim == 0 or (k.shape == (1,) and n != 2):
            k = np.full((n - 1,), float(k.reshape(-1)[0]))
        if k.shape[-1] != n - 1:
            raise ValueError(f"stiffness must have N-1 = {n - 1} entries, got shape {k.shape}")
        require_range("stiffness", k, ge=0.0)
        rest = as_float_array("rest_angles", self.rest_angles)
        require_finite("rest_angles", rest)
        if rest.ndim == 0 or (rest.shape == (1,) and n != 2):
            rest = np.full((n - 1,), float(rest.reshape(-1)[0]))
        if rest.shape[-1] != n - 1:
            raise ValueError(f"rest_angles must have N-1 = {n - 1} entries, got shape {rest.shape}")
        try:
            batch = np.broadcast_shapes(
                lengths.shape[:-1],
                *(v.shape[:-1] for v in vals.values()),
                mag.shape,
                k.shape[:-1],
                rest.shape[:-1],
            )
        except ValueError as exc:
            raise ValueError(f"swimmer parameters have mismatched batch shapes: {exc}") from exc
        if batch and not _is_local(self.hydrodynamics):
            raise ValueError(
                f"a swimmer with hydrodynamics={self.hydrodynamics!r} must be a single parameter "
                f"set (batch_shape ()), got batch_shape {tuple(batch)}: build one swimmer per "
                "parameter set and simulate each with magswim.simulate.simulate")
        if self.cargo is not None:
            if batch:
                raise ValueError(
                    f"a swimmer with cargo must be a single parameter set (batch_shape ()), got "
                    f"batch_shape {tuple(batch)}: build one swimmer per parameter set")
            model = self.hydrodynamics
            if model is None:
                model = _hydro().RFT(tuple(vals["xi_t"].tolist()),
                                     tuple(vals["xi_n"].tolist()))
            _hydro().resolve_cargo(model, self.cargo)  # type and consistency with the model
        object.__setattr__(self, "lengths", lengths)
        for name, v in vals.items():
            object.__setattr__(self, name, v)
        object.__setattr__(self, "magnetization", mag)
        object.__setattr__(self, "stiffness", k)
        object.__setattr__(self, "rest_angles", rest)
        object.__setattr__(self, "_batch_shape", tuple(batch))
        object.__setattr__(self, "_xi_derived", xi_derived)
        for name in ("lengths", "volumes", "magnetization", "m_t", "m_n", "xi_t", "xi_n",
                     "stiffness", "rest_angles"):
            getattr(self, name).setflags(write=False)

    # ------------------------------------------------------------------ basic properties
    @property
    def n_links(self) -> int:
        """Number of links N."""
        return int(self.lengths.shape[-1])

    @property
    def n_state(self) -> int:
        """Size of the state vector, N + 2."""
        return self.n_links + 2

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading batch shape of the parameter set (``()`` for a single swimmer)."""
        return self._batch_shape  # type: ignore[attr-defined]

    @property
    def is_local(self) -> bool:
        """True when the compiled RFT kernels (:meth:`packed`) apply: resistive force theory
        (``hydrodynamics`` None or an :class:`magswim.hydro.RFT`) and no cargo. False for a
        :class:`magswim.hydro.SlenderBody` swimmer or one with a cargo (which go the model's
        way: :meth:`resistance`)."""
        return _is_local(self.hydrodynamics) and self.cargo is None

    @property
    def hydro_model(self) -> RFT | SlenderBody:
        """The hydrodynamic model in use: ``hydrodynamics``, or an :class:`magswim.hydro.RFT`
        of the swimmer's ``xi_t``, ``xi_n`` when it is None (single swimmers only)."""
        if self.hydrodynamics is not None:
            return self.hydrodynamics
        if self.batch_shape:
            raise ValueError(f"hydro_model needs a single swimmer (batch_shape ()), got "
                             f"batch_shape {self.batch_shape}")
        return _hydro().RFT(tuple(self.xi_t.tolist()), tuple(self.xi_n.tolist()))

    def describe_hydrodynamics(self) -> str:
        """The model and the cargo in words (for messages and records)."""
        words = ("RFT (the swimmer's xi_t, xi_n)" if self.hydrodynamics is None
                 else repr(self.hydrodynamics))
        return words if self.cargo is None else f"{words} with cargo={self.cargo!r}"

    def resistance(self, theta) -> np.ndarray:
        """Generalised resistance ``(..., N+2, N+2)`` of a single swimmer at the angles
        ``theta (..., N)`` [rad] under its model, with its cargo
        (:func:`magswim.hydro.chain_resistance`; units there)."""
        if self.batch_shape:
            raise ValueError(f"resistance needs a single swimmer (batch_shape ()), got "
                             f"batch_shape {self.batch_shape}")
        return _hydro().chain_resistance(theta, self.lengths, self.hydro_model, self.cargo)

    def torques(self, theta, u) -> np.ndarray:
        """Generalised forces on the link angles: magnetic couples, the cargo's couple and the
        joint springs.

        Parameters
        ----------
        theta : (..., N) array
            Absolute link angles [rad].
        u : (..., 2) array
            Field ``(B_x, B_y)`` [T] (shapes broadcast with ``theta``'s batch).

        Returns
        -------
        (..., N) array [N m]
            ``mu_t,i (c_i B_y - s_i B_x) - mu_n,i (c_i B_x + s_i B_y)`` (``mu`` the link's
            moment plus, on its link, the cargo's, :meth:`magswim.hydro.Cargo.moment_on_link`)
            plus ``k_j (theta_{j+1} - theta_j - rest_j)`` on link ``j`` and minus it on link
            ``j + 1``. The position components of the generalised force are zero (uniform
            fields exert no net force).
        """
        th = np.asarray(theta, dtype=float)
        b = np.asarray(u, dtype=float)
        c, s = np.cos(th), np.sin(th)
        bx, by = b[..., 0:1], b[..., 1:2]
        mt, mn = self.field_moments
        tq = np.array(mt * (c * by - s * bx) - mn * (c * bx + s * by), dtype=float)
        k = self.stiffness
        if np.any(k != 0.0):
            spring = k * (np.diff(th, axis=-1) - self.rest_angles)
            tq[..., :-1] += spring
            tq[..., 1:] -= spring
        return tq

    @property
    def moments_t(self) -> np.ndarray:
        """Tangential magnetic moment of each link ``V h m_t`` [A m^2], shape ``(..., N)``."""
        return self.volumes * self.magnetization[..., None] * self.m_t

    @property
    def moments_n(self) -> np.ndarray:
        """Normal magnetic moment of each link ``V h m_n`` [A m^2], shape ``(..., N)``."""
        return self.volumes * self.magnetization[..., None] * self.m_n

    @property
    def field_moments(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mu_t, mu_n)``, each ``(..., N)`` [A m^2]: the moments the field turns, per link in
        its frame: :attr:`moments_t`, :attr:`moments_n` plus a magnetised cargo's on its link
        (:meth:`magswim.hydro.Cargo.moment_on_link`)."""
        if self.cargo is None:
            return self.moments_t, self.moments_n
        ct, cn = self.cargo.moment_on_link(self.n_links)
        return self.moments_t + ct, self.moments_n + cn

    @property
    def total_length(self) -> np.ndarray:
        """Sum of link lengths [m]."""
        return self.lengths.sum(axis=-1)

    def packed(self) -> np.ndarray:
        """Parameters packed for the compiled RFT kernels, shape ``(*batch_shape, 7, N)``.

        Raises
        ------
        ValueError
            For a nonlocal swimmer (``hydrodynamics=SlenderBody(...)``): the packed RFT
            coefficients would describe a different fluid mechanics.
        """
        if not self.is_local:
            raise ValueError(
                "Swimmer.packed() (the compiled RFT kernels of magswim.model and everything built "
                "on them) supports resistive force theory only; this swimmer has "
                f"hydrodynamics={self.hydrodynamics!r} (integrate it with "
                "magswim.simulate.simulate, which uses the model; "
                "magswim.simulate.dynamics.velocity gives its q_dot)")
        n = self.n_links
        shape = (*self.batch_shape, kernels.NPAR, n)
        par = np.zeros(shape)
        par[..., kernels.ROW_L, :] = self.lengths
        par[..., kernels.ROW_XIT, :] = self.xi_t
        par[..., kernels.ROW_XIN, :] = self.xi_n
        par[..., kernels.ROW_MUT, :] = self.moments_t
        par[..., kernels.ROW_MUN, :] = self.moments_n
        par[..., kernels.ROW_K, : n - 1] = self.stiffness
        par[..., kernels.ROW_REST, : n - 1] = self.rest_angles
        return par

    def __getitem__(self, index) -> Swimmer:
        """Select from a batch of parameter sets (``swimmers[3]``, ``swimmers[:10]``)."""
        if not self.batch_shape:
            raise IndexError("a single swimmer (batch_shape ()) cannot be indexed")
        if not isinstance(index, tuple):
            index = (index,)
        b = self.batch_shape

        def sel(arr, trailing):
            full = np.broadcast_to(arr, (*b, *arr.shape[arr.ndim - trailing:]))
            return full[index]

        return Swimmer(
            lengths=sel(self.lengths, 1), volumes=sel(self.volumes, 1),
            magnetization=sel(self.magnetization, 0), m_t=sel(self.m_t, 1), m_n=sel(self.m_n, 1),
            xi_t=sel(self.xi_t, 1), xi_n=sel(self.xi_n, 1), stiffness=sel(self.stiffness, 1),
            rest_angles=sel(self.rest_angles, 1), hydrodynamics=self.hydrodynamics,
        )

    @staticmethod
    def stack(swimmers: list[Swimmer]) -> Swimmer:
        """Stack single swimmers with the same N into a batch of shape ``(len(swimmers),)``.

        The swimmers must share one ``hydrodynamics`` (None or one :class:`magswim.hydro.RFT`);
        nonlocal (``SlenderBody``) swimmers cannot be batched.
        """
        if not swimmers:
            raise ValueError("swimmers must be a non-empty list, got []")
        ns = {s.n_links for s in swimmers}
        if len(ns) != 1:
            raise ValueError(f"swimmers must all have the same number of links, got {sorted(ns)}")
        if any(s.batch_shape for s in swimmers):
            raise ValueError("Swimmer.stack takes single swimmers (batch_shape ())")
        if any(s.cargo is not None for s in swimmers):
            raise ValueError("swimmers with cargo cannot be batched (batch_shape () only): "
                             "simulate each with magswim.simulate.simulate")
        hyd = swimmers[0].hydrodynamics
        if any(s.hydrodynamics != hyd for s in swimmers[1:]):
            raise ValueError("Swimmer.stack needs one hydrodynamics model shared by all swimmers, "
                             f"got {sorted({repr(s.hydrodynamics) for s in swimmers})}")
        if not _is_local(hyd):
            raise ValueError(f"swimmers with hydrodynamics={hyd!r} cannot be batched "
                             "(batch_shape () only): simulate each with magswim.simulate.simulate")

        def st(name):
            return np.stack([np.asarray(getattr(s, name)) for s in swimmers])

        return Swimmer(**{name: st(name) for name in _ARRAY_FIELDS}, hydrodynamics=hyd)

    def replace(self, **changes) -> Swimmer:
        """A copy with some parameters changed (validated again).

        With a model (``hydrodynamics`` not None) the drag coefficients that came from the
        model follow it: ``replace(hydrodynamics=RFT(...))`` takes the new model's ``xi_t``,
        ``xi_n``, and ``replace(lengths=...)`` of a ``SlenderBody`` swimmer recomputes its
        reference coefficients. ``replace(hydrodynamics=None)`` keeps the current ``xi_t``,
        ``xi_n`` (for a ``SlenderBody`` swimmer, its local slender-body coefficients).
        """
        kw = {name: getattr(self, name) for name in Swimmer.__dataclass_fields__}
        unknown = set(changes) - set(kw)
        if unknown:
            raise ValueError(
                f"unknown swimmer parameter(s) {sorted(unknown)}; allowed: {sorted(kw)}"
            )
        new_model = changes.get("hydrodynamics", self.hydrodynamics)
        if new_model is not None and ("hydrodynamics" in changes
                                      or self._xi_derived):  # type: ignore[attr-defined]
            for name in ("xi_t", "xi_n"):
                if name not in changes:
                    kw[name] = None
        kw.update(changes)
        return Swimmer(**kw)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_lab_units(
        cls,
        lengths_mm,
        radius_mm,
        magnetization_A_per_m,
        m_t,
        m_n=0.0,
        viscosity_Pa_s: float = 1.41,
        stiffness_uNm_per_rad=0.0,
        drag_ratio: float | None = None,
    ) -> Swimmer:
        """Build a swimmer from lab units: millimetres, A/m, Pa s and micro-newton-metres.

        Parameters
        ----------
        lengths_mm : (N,) link lengths [mm].
        radius_mm : float or (N,) link radius [mm] (cylindrical links: ``V = pi r^2 L``; drag
            from slender-body theory with aspect ratio ``L/r``).
        magnetization_A_per_m : internal magnetisation ``h`` [A/m].
        m_t, m_n : per-link dimensionless magnetisation components.
        viscosity_Pa_s : fluid viscosity [Pa s] (glycerin at 20 C: 1.41).
        stiffness_uNm_per_rad : joint stiffness [uN m / rad].
        drag_ratio : if given, override slender-body theory's ``xi_t`` with ``drag_ratio * xi_n``
            (the paper uses 1/2).
        """
        L = require_range("lengths_mm", lengths_mm, gt=0.0) * 1e-3
        r = require_range("radius_mm", radius_mm, gt=0.0) * 1e-3
        r = np.broadcast_to(r, L.shape)
        xi_t, xi_n = slender_body_drag(viscosity_Pa_s, L / r)
        if drag_ratio is not None:
            require_range("drag_ratio", drag_ratio, gt=0.0)
            xi_t = drag_ratio * xi_n
        return cls(
            lengths=L, volumes=np.pi * r**2 * L, magnetization=magnetization_A_per_m,
            m_t=m_t, m_n=m_n, xi_t=xi_t, xi_n=xi_n,
            stiffness=np.asarray(stiffness_uNm_per_rad, dtype=float) * 1e-6,
        )

    @classmethod
    def from_groups(
        cls,
        magnetoviscous_t,
        magnetoviscous_n=0.0,
        *,
        length_ratio=1.0,
        drag_ratio=0.5,
        normal_drag_ratio=1.0,
        elastoviscous=0.0,
        rest_angles=0.0,
        n_links: int | None = None,
        length: float = 1.0,
        xi_n: float = 1.0,
        b0: float = 1.0,
        omega: float = 1.0,
    ) -> Swimmer:
        """Build a swimmer from dimensionless groups (module docstring) and reference scales.

        ``length`` [m] is ``L_1``, ``xi_n`` [Pa s] is ``xi_n1``; ``b0`` [T] and ``omega`` [rad/s]
        are the forcing scales the groups refer to. With the defaults (all 1) the SI values equal
        the dimensionless ones. Volumes are set to ``L_i^3`` and the magnetisation ``h`` to 1 so
        that ``m_t``, ``m_n`` carry the moments.
        """
        mvt = as_float_array("magnetoviscous_t", magnetoviscous_t, ndim_min=1)
        n = int(n_links or mvt.shape[-1])
        mvt = _broadcast_links("magnetoviscous_t", mvt, n)
        mvn = _broadcast_links("magnetoviscous_n", magnetoviscous_n, n)
        lr = _broadcast_links("length_ratio", length_ratio, n)
        require_range("length_ratio", lr, gt=0.0)
        dr = _broadcast_links("drag_ratio", drag_ratio, n)
        require_range("drag_ratio", dr, gt=0.0)
        ndr = _broadcast_links("normal_drag_ratio", normal_drag_ratio, n)
        require_range("normal_drag_ratio", ndr, gt=0.0)
        for name, v in (("length", length), ("xi_n", xi_n), ("b0", b0), ("omega", omega)):
            require_range(name, v, gt=0.0)
        torque_scale = xi_n * length**3 * omega  # [N m]
        lengths = lr * length
        vol = lengths**3
        return cls(
            lengths=lengths, volumes=vol, magnetization=1.0,
            m_t=mvt * torque_scale / (b0 * vol), m_n=mvn * torque_scale / (b0 * vol),
            xi_t=dr * ndr * xi_n, xi_n=ndr * xi_n,
            stiffness=np.asarray(elastoviscous, dtype=float) * torque_scale,
            rest_angles=rest_angles,
        )

    def groups(self, b0: float, omega: float) -> DimensionlessGroups:
        """The dimensionless groups of this swimmer under a forcing of amplitude ``b0`` [T] at
        angular frequency ``omega`` [rad/s]."""
        require_range("b0", b0, gt=0.0)
        require_range("omega", omega, gt=0.0)
        L1 = self.lengths[..., :1]
        xin1 = self.xi_n[..., :1]
        scale = xin1 * L1**3 * omega
        return DimensionlessGroups(
            drag_ratio=self.xi_t / self.xi_n,
            normal_drag_ratio=self.xi_n / xin1,
            length_ratio=self.lengths / L1,
            magnetoviscous_t=self.moments_t * b0 / scale,
            magnetoviscous_n=self.moments_n * b0 / scale,
            elastoviscous=self.stiffness / scale,
            rest_angles=np.broadcast_to(self.rest_angles, (*self.batch_shape, self.n_links - 1)),
        )

    def viscous_time(self, b0: float) -> np.ndarray:
        """Magnetic relaxation time of link 1 [s]: ``xi_n1 L_1^3 / (|mu_1| B0)`` (with
        ``hydrodynamics=SlenderBody(...)``, ``xi_n1`` is the reference coefficient, see the class
        docstring)."""
        require_range("b0", b0, gt=0.0)
        mu = np.hypot(self.moments_t[..., 0], self.moments_n[..., 0])
        with np.errstate(divide="ignore"):
            return self.xi_n[..., 0] * self.lengths[..., 0] ** 3 / (mu * b0)

    def to_dict(self) -> dict:
        """Plain-Python dict of every parameter (SI), for saving with results.

        A model adds the key ``"hydrodynamics"``: ``{"model": "RFT", "xi_t", "xi_n", "wall"}``
        or ``{"model": "SlenderBody", "viscosity", "radius", "points_per_link", "profile",
        "wall", "blob_factor"}`` with ``"wall"`` None or ``{"gap": ...}`` (SI); a cargo adds
        ``"cargo"`` (:meth:`magswim.hydro.Cargo.to_dict`); without either, neither key is
        present.
        """
        out = {name: np.asarray(getattr(self, name)).tolist() for name in _ARRAY_FIELDS}
        if self.hydrodynamics is not None:
            out["hydrodynamics"] = _model_to_dict(self.hydrodynamics)
        if self.cargo is not None:
            out["cargo"] = self.cargo.to_dict()
        return out

    @classmethod
    def from_dict(cls, d: dict) -> Swimmer:
        """Inverse of :meth:`to_dict` (dicts without ``"hydrodynamics"`` give RFT swimmers)."""
        hyd = d.get("hydrodynamics")
        cg = d.get("cargo")
        return cls(**{name: np.asarray(d[name], dtype=float) for name in _ARRAY_FIELDS},
                   hydrodynamics=None if hyd is None else _model_from_dict(hyd),
                   cargo=None if cg is None else _hydro().Cargo.from_dict(cg))

    def __repr__(self) -> str:
        b = f", batch_shape={self.batch_shape}" if self.batch_shape else ""
        mm = np.round(self.lengths * 1e3, 4).tolist()
        h = "" if self.hydrodynamics is None else f", hydrodynamics={self.hydrodynamics!r}"
        c = "" if self.cargo is None else f", cargo={self.cargo!r}"
        return f"Swimmer(N={self.n_links}{b}, lengths={mm} mm{h}{c})"


# ---------------------------------------------------------------------- hydrodynamics
_ARRAY_FIELDS = ("lengths", "volumes", "magnetization", "m_t", "m_n", "xi_t", "xi_n",
                 "stiffness", "rest_angles")


def _hydro():
    """:mod:`magswim.hydro`, imported on first use (it pulls in scipy.linalg and the Stokeslet
    kernels; a plain RFT swimmer never needs it)."""
    from .. import hydro

    return hydro


def _is_local(model) -> bool:
    """None or an RFT model (the compiled RFT kernels apply); the model is validated already."""
    return model is None or isinstance(model, _hydro().RFT)


def _check_model(model) -> None:
    hydro = _hydro()
    if not isinstance(model, hydro.RFT | hydro.SlenderBody):
        raise ValueError(
            "hydrodynamics must be None, a magswim.hydro.RFT or a magswim.hydro.SlenderBody, "
            f"got {type(model).__name__}" + (
                " (a Wall goes inside a model: RFT(..., wall=Wall(gap)) or "
                "SlenderBody(..., wall=Wall(gap)))" if isinstance(model, hydro.Wall) else ""))


def _resolve_drag(model, lengths: np.ndarray, xi_t, xi_n
                  ) -> tuple[np.ndarray, np.ndarray, bool]:
    """The swimmer's ``xi_t``, ``xi_n`` [Pa s] (validated ``(..., N)`` arrays) for a model and the
    given values, and whether they come from the model (class docstring)."""
    n = lengths.shape[-1]
    if model is None:
        if xi_t is None or xi_n is None:
            raise ValueError("xi_t and xi_n [Pa s] are required unless hydrodynamics gives the "
                             "drag (an magswim.hydro.RFT or SlenderBody model)")
        xt, xn = _broadcast_links("xi_t", xi_t, n), _broadcast_links("xi_n", xi_n, n)
        require_range("xi_t", xt, gt=0.0)
        require_range("xi_n", xn, gt=0.0)
        return xt, xn, False
    _check_model(model)
    hydro = _hydro()
    if isinstance(model, hydro.RFT):
        derived = model.coefficients(n)
    else:
        if lengths.ndim != 1:
            raise ValueError(f"a swimmer with hydrodynamics={model!r} must be a single parameter "
                             f"set (batch_shape ()), got lengths of shape {lengths.shape}")
        ratio = lengths / model.radii(n)
        if np.any(ratio < 4.0):
            i = int(np.argmax(ratio < 4.0))
            raise ValueError(f"lengths / radius must be >= 4 for SlenderBody hydrodynamics "
                             f"(slender links), got {float(ratio[i])!r} at link {i}")
        derived = hydro.slender_body_coefficients(model.viscosity, ratio)
    out = []
    from_model = True
    for name, given, d in (("xi_t", xi_t, derived[0]), ("xi_n", xi_n, derived[1])):
        if given is None:
            out.append(np.array(d, dtype=float))
            continue
        g = _broadcast_links(name, given, n)
        require_range(name, g, gt=0.0)
        same = np.array_equal(g, np.broadcast_to(d, g.shape))
        if isinstance(model, hydro.RFT) and not same:
            raise ValueError(f"{name} = {g.tolist()} conflicts with hydrodynamics={model!r}: give "
                             "the RFT coefficients once (in the model, or as xi_t, xi_n "
                             "without a model)")
        from_model = from_model and same
        out.append(g)
    return out[0], out[1], from_model


def _model_to_dict(model) -> dict:
    wall = None if model.wall is None else {"gap": float(model.wall.gap)}

    def num(v):
        return list(v) if isinstance(v, tuple) else float(v)

    if isinstance(model, _hydro().RFT):
        return {"model": "RFT", "xi_t": num(model.xi_t), "xi_n": num(model.xi_n), "wall": wall}
    return {"model": "SlenderBody", "viscosity": float(model.viscosity),
            "radius": num(model.radius), "points_per_link": int(model.points_per_link),
            "profile": str(model.profile), "wall": wall,
            "blob_factor": float(model.blob_factor)}


def _model_from_dict(d) -> RFT | SlenderBody:
    hydro = _hydro()
    if not isinstance(d, dict) or d.get("model") not in ("RFT", "SlenderBody"):
        raise ValueError("hydrodynamics must be a dict with 'model' 'RFT' or 'SlenderBody' (as "
                         f"Swimmer.to_dict writes it), got {d!r}")
    kw = {k: v for k, v in d.items() if k != "model"}
    w = kw.pop("wall", None)
    wall = None if w is None else hydro.Wall(**w)
    cls = hydro.RFT if d["model"] == "RFT" else hydro.SlenderBody
    try:
        return cls(**kw, wall=wall)
    except TypeError as exc:
        raise ValueError(f"hydrodynamics dict {d!r} does not describe a {d['model']}: {exc}"
                         ) from None
