"""Stroboscopic map, periodic orbits and their Floquet multipliers.

For a field of period ``T`` the orientation dynamics ``theta_dot = H(theta) u(t) + drift(theta)``
(paper eq. 7b; positions do not feed back) define the stroboscopic (Poincare) map

    S : theta(t0) -> theta(t0 + T).

A steady 1:1 response of the swimmer is a closed orbit on the torus ``(theta mod 2 pi)^N``: a
point with ``S(theta*) = theta* + 2 pi k`` for an integer *winding* vector ``k`` (``k = 0`` for the
paper's ``B0 (1, sin wt)``, ``k = (1, .., 1)`` for a swimmer following a rotating field). Its
Floquet multipliers are the eigenvalues of the monodromy matrix ``DS(theta*)``, obtained here from
the variational equations integrated with an exact (complex-step) Jacobian
(:mod:`magswim.analysis._variational`), and the orbit is found by Newton's method on
``S(theta) - theta - 2 pi k`` with that same Jacobian (Parker & Chua, *Practical Numerical
Algorithms for Chaotic Systems*, Springer 1989, ch. 5; the approach the paper cites as Granados,
"Notes on Floquet theory", 2016).

Resolution of the multipliers
-----------------------------
The integrator controls each entry of the monodromy ``Phi`` to ``atol + rtol |Phi_ij|`` and the
eigen-solve adds round-off of order ``eps ||Phi||``, so an eigenvalue of modulus below

    resolution = atol + max(rtol, 64 eps) ||Phi||_2

is not resolved by the eigenvalues of ``Phi`` (for a strongly contracting orbit the small
multiplier of the computed ``Phi`` is round-off: it can come out as 0, or negative). Liouville's
formula ``prod mu = det Phi = exp(int_t0^{t0+T} tr Df dt)`` recovers it: the integral
(``log_det``) is a state of the same integration, accurate to the relative tolerance *in the
exponent*, so when exactly one multiplier is below the resolution it is replaced by
``exp(log_det) / prod(others)`` (flagged in ``from_liouville``); when several are, only their
product is known and they are flagged as not resolved (``resolved``), to be shown as upper
bounds.

Everything is batched: :func:`floquet_batch` solves B (swimmer, field) pairs at once in compiled
parallel code; :func:`floquet` is the single-point front end.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from .._validate import require_choice, require_int, require_range
from ..fields.program import FieldProgram
from ..model.swimmer import Swimmer
from . import _variational as V
from ._pack import Packed, check_theta, pack, wrap_angle

__all__ = [
    "Harmonics",
    "FloquetResult",
    "FloquetBatch",
    "stroboscopic_map",
    "floquet",
    "floquet_batch",
    "classify_multipliers",
    "fit_harmonics",
]

TWO_PI = 2.0 * math.pi
#: batches at least this large run on numba's thread pool, smaller ones on the calling thread
PARALLEL_MIN = 8


class FloquetError(RuntimeError):
    """The integration of the variational equations failed."""


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class Harmonics:
    """First-harmonic fit of each link's steady oscillation,
    ``theta_i(t) ~ offset_i + amplitude_i sin(omega t + phase_i) + 2 pi k_i (t - t0) / T``.

    Attributes
    ----------
    amplitude : (N,) array [rad], >= 0
    phase : (N,) array [rad] in ``(-pi, pi]`` (the paper writes ``0.35 sin(wt - 1.817)``: phase
        -1.817)
    offset : (N,) array [rad] (mean angle over the period)
    omega : float [rad/s] (``2 pi / T``)
    distortion : (N,) array [-] rms of what the first harmonic leaves over the rms of the
        oscillation (0 for a pure sinusoid)
    """

    amplitude: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    omega: float
    distortion: np.ndarray

    def to_dict(self) -> dict:
        return {
            "amplitude": np.asarray(self.amplitude).tolist(),
            "phase": np.asarray(self.phase).tolist(),
            "offset": np.asarray(self.offset).tolist(),
            "omega": float(self.omega),
            "distortion": np.asarray(self.distortion).tolist(),
        }

    def evaluate(self, t) -> np.ndarray:
        """The fitted first harmonic at times ``t`` [s]: ``(*t.shape, N)`` [rad]."""
        tt = np.asarray(t, dtype=float)[..., None]
        return self.offset + self.amplitude * np.sin(self.omega * tt + self.phase)


@dataclass(frozen=True, eq=False)
class FloquetResult:
    """A periodic orbit of the stroboscopic map and its stability.

    Attributes
    ----------
    theta : (N,) array [rad]
        Point of the orbit at the section time ``t0``, reduced to ``[-pi, pi)``.
    winding : (N,) int array
        ``S(theta) = theta + 2 pi winding``.
    t0, period : float [s]
        Section time and period ``T`` of the map.
    monodromy : (N, N) array
        ``DS(theta)`` from the variational equations.
    multipliers : (N,) complex array
        Eigenvalues of ``monodromy``, by decreasing modulus.
    classification : str
        See :func:`classify_multipliers`.
    stable : bool
        All multipliers inside the unit circle, none on it (not "non-hyperbolic"), and
        ``converged``.
    converged : bool
        Newton reached ``|S(theta) - theta - 2 pi k|_inf < tol``.
    residual : float [rad]
        That norm at ``theta``.
    iterations : int
        Newton iterations.
    log_det : float
        ``int_t0^{t0+T} tr Df dt`` (so ``prod multipliers = exp(log_det)``, Liouville).
    displacement : (2,) array [m]
        Displacement of the reference point (free end of link 1) over one period on the orbit.
    harmonics : Harmonics or None
    resolution : float
        Modulus below which an eigenvalue of ``monodromy`` is not resolved (module docstring).
    from_liouville : (N,) bool array
        The multiplier was below ``resolution`` and comes from Liouville's formula,
        ``exp(log_det) / prod(others)``.
    """

    theta: np.ndarray
    winding: np.ndarray
    t0: float
    period: float
    monodromy: np.ndarray
    multipliers: np.ndarray
    classification: str
    stable: bool
    converged: bool
    residual: float
    iterations: int
    log_det: float
    displacement: np.ndarray
    harmonics: Harmonics | None = None
    info: dict = field(default_factory=dict)
    resolution: float = math.nan
    from_liouville: np.ndarray | None = None

    @property
    def resolved(self) -> np.ndarray:
        """``(N,)`` bool: the multiplier is known (an eigenvalue above ``resolution``, or the one
        recovered from Liouville's formula); False marks an upper bound ``|mu| < resolution``."""
        return _resolved(self.multipliers, self.resolution, self.from_liouville)

    @property
    def exponents(self) -> np.ndarray:
        """Floquet exponents ``log(multiplier) / T`` [1/s] (complex, principal branch)."""
        with np.errstate(divide="ignore"):
            return np.log(self.multipliers.astype(complex)) / self.period

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.multipliers)))

    @property
    def mean_velocity(self) -> np.ndarray:
        """Mean velocity over a period on the orbit, ``displacement / T`` [m/s]."""
        return self.displacement / self.period

    def to_dict(self) -> dict:
        mu = np.asarray(self.multipliers, dtype=complex)
        return {
            "theta": np.asarray(self.theta).tolist(),
            "winding": np.asarray(self.winding).astype(int).tolist(),
            "t0": float(self.t0),
            "period": float(self.period),
            "monodromy": np.asarray(self.monodromy).tolist(),
            "multipliers_real": mu.real.tolist(),
            "multipliers_imag": mu.imag.tolist(),
            "multipliers_abs": np.abs(mu).tolist(),
            "classification": self.classification,
            "stable": bool(self.stable),
            "converged": bool(self.converged),
            "residual": float(self.residual),
            "iterations": int(self.iterations),
            "log_det": float(self.log_det),
            "displacement": np.asarray(self.displacement).tolist(),
            "mean_velocity": np.asarray(self.mean_velocity).tolist(),
            "harmonics": self.harmonics.to_dict() if self.harmonics is not None else None,
            "info": dict(self.info),
            "resolution": float(self.resolution),
            "from_liouville": _flags(self.from_liouville, mu.shape).tolist(),
            "resolved": self.resolved.tolist(),
        }


def _flags(flags, shape) -> np.ndarray:
    return np.zeros(shape, dtype=bool) if flags is None else np.asarray(flags, dtype=bool)


def _resolved(mu, resolution, from_liouville) -> np.ndarray:
    m = np.abs(np.asarray(mu, dtype=complex))
    lio = _flags(from_liouville, m.shape)
    res = np.asarray(resolution, dtype=float)
    if res.ndim:
        res = res[..., None]
    with np.errstate(invalid="ignore"):
        above = np.where(np.isnan(res), True, m >= res)
    return np.isfinite(m) & (above | lio)


@dataclass(frozen=True, eq=False)
class FloquetBatch:
    """:class:`FloquetResult` for B (swimmer, field) pairs, as arrays (leading axis B).

    Attributes: ``theta (B, N)``, ``winding (B, N)``, ``period (B,)``, ``monodromy (B, N, N)``,
    ``multipliers (B, N)`` complex, ``classification`` list of B str, ``stable``, ``converged``
    ``(B,)`` bool, ``residual (B,)``, ``iterations (B,)``, ``log_det (B,)``, ``displacement
    (B, 2)`` [m], ``amplitude, phase, offset, distortion (B, N)`` (NaN where not computed),
    ``rotation (B, N)`` mean winding per period observed over the transient (NaN without one),
    ``resolution (B,)`` and ``from_liouville (B, N)`` (see :class:`FloquetResult` and the module
    docstring).
    """

    theta: np.ndarray
    winding: np.ndarray
    t0: float
    period: np.ndarray
    monodromy: np.ndarray
    multipliers: np.ndarray
    classification: list
    stable: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    log_det: np.ndarray
    displacement: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    distortion: np.ndarray
    rotation: np.ndarray
    resolution: np.ndarray | None = None
    from_liouville: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.theta.shape[0])

    @property
    def spectral_radius(self) -> np.ndarray:
        return np.max(np.abs(self.multipliers), axis=-1)

    @property
    def resolved(self) -> np.ndarray:
        """``(B, N)`` bool (see :attr:`FloquetResult.resolved`)."""
        res = np.full(len(self), np.nan) if self.resolution is None else self.resolution
        return _resolved(self.multipliers, res, self.from_liouville)

    def __getitem__(self, i: int) -> FloquetResult:
        h = None
        if np.all(np.isfinite(self.amplitude[i])):
            h = Harmonics(self.amplitude[i], self.phase[i], self.offset[i],
                          TWO_PI / float(self.period[i]), self.distortion[i])
        return FloquetResult(
            theta=self.theta[i], winding=self.winding[i], t0=self.t0,
            period=float(self.period[i]), monodromy=self.monodromy[i],
            multipliers=self.multipliers[i], classification=self.classification[i],
            stable=bool(self.stable[i]), converged=bool(self.converged[i]),
            residual=float(self.residual[i]), iterations=int(self.iterations[i]),
            log_det=float(self.log_det[i]), displacement=self.displacement[i], harmonics=h,
            info={"rotation": self.rotation[i].tolist()},
            resolution=math.nan if self.resolution is None else float(self.resolution[i]),
            from_liouville=None if self.from_liouville is None else self.from_liouville[i],
        )

    def to_dict(self) -> dict:
        mu = np.asarray(self.multipliers, dtype=complex)
        out = {k: np.asarray(getattr(self, k)).tolist() for k in (
            "theta", "winding", "period", "monodromy", "stable", "converged", "residual",
            "iterations", "log_det", "displacement", "amplitude", "phase", "offset",
            "distortion", "rotation")}
        res = np.full(len(self), np.nan) if self.resolution is None else self.resolution
        out.update(t0=float(self.t0), classification=list(self.classification),
                   multipliers_real=mu.real.tolist(), multipliers_imag=mu.imag.tolist(),
                   resolution=np.asarray(res, dtype=float).tolist(),
                   from_liouville=_flags(self.from_liouville, mu.shape).tolist(),
                   resolved=self.resolved.tolist())
        return out


# ---------------------------------------------------------------------------- helpers
def classify_multipliers(multipliers, tol: float = 1e-6) -> str:
    """Name the type of a fixed point of the map from its multipliers.

    * ``"stable node"`` / ``"unstable node"``: all real positive, all inside / outside;
    * ``"stable focus"`` / ``"unstable focus"``: a complex pair, all inside / outside;
    * ``"stable flip node"`` / ``"unstable flip node"``: a negative real one (the orbit
      alternates sides each period), all inside / outside;
    * ``"saddle"`` (``"flip saddle"`` with a negative one): some inside, some outside;
    * ``"non-hyperbolic"``: a multiplier on the unit circle within ``tol`` (bifurcation point);
    * ``"undetermined"``: non-finite multipliers.
    """
    mu = np.asarray(multipliers, dtype=complex).reshape(-1)
    if not np.all(np.isfinite(mu)):
        return "undetermined"
    mag = np.abs(mu)
    if np.any(np.abs(mag - 1.0) < tol):
        return "non-hyperbolic"
    real = np.abs(mu.imag) <= tol * np.maximum(1.0, mag)
    tiny = mag < 1e-10  # at the level of the integration error: sign and phase meaningless
    complex_pair = bool(np.any(~real & ~tiny))
    negative = bool(np.any(real & ~tiny & (mu.real < 0)))
    inside = int(np.sum(mag < 1.0))
    if inside in (0, mu.size):
        side = "stable" if inside else "unstable"
        kind = "focus" if complex_pair else ("flip node" if negative else "node")
        return f"{side} {kind}"
    return "flip saddle" if negative else "saddle"


def fit_harmonics(t, theta, period: float, winding=None, t0: float | None = None) -> Harmonics:
    """First-harmonic fit of angles sampled uniformly over one period.

    Parameters
    ----------
    t : (M,) array [s]
        Uniform samples ``t0 + j T / M``, ``j = 0..M-1`` (the endpoint excluded).
    theta : (M, N) array [rad]
    period : float [s]
    winding : (N,) ints, optional
        Secular part ``2 pi k (t - t0) / T`` removed before the fit.
    t0 : float, optional
        Start of the period (default ``t[0]``).
    """
    tt = np.asarray(t, dtype=float)
    th = np.asarray(theta, dtype=float)
    t0 = float(tt[0]) if t0 is None else float(t0)
    if winding is not None:
        th = th - TWO_PI * np.asarray(winding, dtype=float) * ((tt - t0) / period)[:, None]
    w = TWO_PI / period
    M = tt.shape[0]
    c = th.mean(axis=0)
    A = 2.0 / M * np.einsum("m,mn->n", np.cos(w * tt), th)
    B = 2.0 / M * np.einsum("m,mn->n", np.sin(w * tt), th)
    amp = np.hypot(A, B)
    ph = np.arctan2(A, B)
    fit = c + amp * np.sin(w * tt[:, None] + ph)
    osc = np.sqrt(np.mean((th - c) ** 2, axis=0))
    res = np.sqrt(np.mean((th - fit) ** 2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        dist = np.where(osc > 0, res / osc, 0.0)
    return Harmonics(amp, ph, c, w, dist)


def _atol(pk: Packed, atol: float, n_aug: int) -> np.ndarray:
    a = np.full(n_aug, atol)
    a[:2] *= float(np.min(pk.lengths0))
    return a


def _run(pk: Packed, y0: np.ndarray, stops: np.ndarray, rtol: float, atol: float,
         max_steps: int = 2_000_000) -> np.ndarray:
    """Integrate (plain or augmented) states ``y0 (B, n)`` through ``stops (B, S)``; returns
    ``(B, S, n)``."""
    B, n = y0.shape
    out = np.empty((B, stops.shape[1], n))
    status = np.zeros((B, 2), dtype=np.int64)
    kernel = V.dopri5_aug_batch if B >= PARALLEL_MIN else V.dopri5_aug_serial
    kernel(np.ascontiguousarray(y0), np.ascontiguousarray(stops), pk.par, pk.terms,
                       pk.tab_t, pk.tab_b, float(rtol), _atol(pk, atol, n), int(max_steps), out,
                       status)
    bad = np.nonzero(status[:, 0] != V.STATUS_OK)[0]
    if bad.size:
        msg = {V.STATUS_MAX_STEPS: "too many steps", V.STATUS_STEP_TOO_SMALL: "step underflow",
               V.STATUS_NONFINITE: "non-finite state"}.get(int(status[bad[0], 0]), "failure")
        raise FloquetError(f"{bad.size} of {B} integrations failed (first: index {bad[0]}, "
                           f"{msg})")
    return out


def _validate_common(t0, rtol, atol):
    t0 = float(require_range("t0", t0))
    require_range("rtol", rtol, gt=0.0, lt=1.0)
    require_range("atol", atol, gt=0.0)
    return t0


def _liouville(mu: np.ndarray, mono: np.ndarray, log_det: np.ndarray, rtol: float,
               atol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Resolution of the eigenvalues of each monodromy and the small multiplier from Liouville's
    formula (module docstring). Returns ``(multipliers, resolution (B,), from_liouville (B, N))``;
    the multipliers are not re-sorted."""
    B, N = mu.shape
    mu = mu.copy()
    res = np.full(B, np.nan)
    lio = np.zeros((B, N), dtype=bool)
    ok = np.all(np.isfinite(mono), axis=(1, 2)) & np.isfinite(log_det) & np.all(
        np.isfinite(mu), axis=1)
    if not np.any(ok):
        return mu, res, lio
    norm = np.linalg.norm(mono[ok], ord=2, axis=(1, 2))
    res[ok] = atol + max(rtol, 64.0 * np.finfo(float).eps) * norm
    for b in np.nonzero(ok)[0]:
        below = np.abs(mu[b]) < res[b]
        if int(below.sum()) != 1:
            continue
        j = int(np.argmax(below))
        # the others are resolved; complex ones come in conjugate pairs of equal modulus (a
        # pair is never split by the threshold), so their product is real
        others = complex(np.prod(np.delete(mu[b], j))).real
        det = math.exp(float(log_det[b])) if log_det[b] > -745.0 else 0.0
        if others == 0.0 or det == 0.0:
            continue
        mu[b, j] = det / others
        lio[b, j] = True
    return mu, res, lio


# ---------------------------------------------------------------------------- the map
def stroboscopic_map(
    swimmer: Swimmer,
    field: FieldProgram,
    theta0,
    *,
    t0: float = 0.0,
    period: float | None = None,
    periods: int = 1,
    jacobian: bool = False,
    rtol: float = 1e-11,
    atol: float = 1e-13,
):
    """The stroboscopic map ``S^periods(theta0)``, optionally with its Jacobian.

    Parameters
    ----------
    swimmer : Swimmer
        Single or with ``batch_shape (B,)``.
    field : FieldProgram
        Periodic field (or pass ``period``).
    theta0 : (N,) or (B, N) array [rad]
        Angles at ``t0``.
    t0 : float [s]
        Section time.
    period : float [s], optional
        Period ``T`` (an integer multiple of the field's; default the field's).
    periods : int >= 1
        Number of periods to map over.
    jacobian : bool
        Also return ``D S^periods`` from the variational equations.
    rtol, atol : float
        Integrator tolerances (atol in rad for the angles).

    Returns
    -------
    theta_T : (N,) or (B, N) array [rad]
        Unwrapped angles at ``t0 + periods T``.
    jac : (N, N) or (B, N, N) array, only with ``jacobian=True``
    """
    t0 = _validate_common(t0, rtol, atol)
    require_int("periods", periods, ge=1)
    single = np.ndim(theta0) == 1 and not swimmer.batch_shape
    B = swimmer.batch_shape[0] if swimmer.batch_shape else (
        1 if np.ndim(theta0) == 1 else np.shape(theta0)[0])
    pk = pack(swimmer, field, batch=B, period=period)
    th = check_theta("theta0", theta0, pk.n_links, pk.size)
    stops = t0 + pk.period[:, None] * np.arange(periods + 1)[None, :]
    n = pk.n_links
    if jacobian:
        out = _run(pk, V.initial_state(th), stops, rtol, atol)[:, -1]
        thT = out[:, 2:n + 2]
        jac = out[:, n + 2:n + 2 + n * n].reshape(-1, n, n)
        return (thT[0], jac[0]) if single else (thT, jac)
    y0 = np.zeros((pk.size, n + 2))
    y0[:, 2:] = th
    thT = _run(pk, y0, stops, rtol, atol)[:, -1, 2:]
    return thT[0] if single else thT


# ---------------------------------------------------------------------------- Newton
def floquet_batch(
    swimmers: Swimmer | Sequence[Swimmer],
    fields: FieldProgram | Sequence[FieldProgram],
    theta_guess=None,
    *,
    t0: float = 0.0,
    period=None,
    winding=None,
    transient_periods: int = 40,
    tol: float = 1e-9,
    max_iter: int = 30,
    max_step: float = 0.5,
    rtol: float = 1e-11,
    atol: float = 1e-13,
    harmonics: bool = True,
    n_samples: int = 128,
    transient_tol: float = 1e-4,
    transient_block: int = 5,
    on_failure: str = "raise",
) -> FloquetBatch:
    """Periodic orbits and Floquet multipliers of B (swimmer, field) pairs at once.

    Parameters
    ----------
    swimmers : Swimmer or sequence of single Swimmers
        Single or ``batch_shape (B,)``; or a list of B single swimmers of one ``n_links``
        (stacked when all are local; else, for swimmers with a hydrodynamic model or a cargo,
        which do not batch, each pair is solved in turn).
    fields : FieldProgram or list of B
    theta_guess : (N,) or (B, N) array [rad], optional
        Start of the transient (default all zeros: links along ``X_w``).
    t0 : float [s]
        Section time.
    period : float or (B,) array [s], optional
        Period of the map (default: each field's period).
    winding : (N,) or (B, N) ints, optional
        Winding ``k`` of the orbit sought; default: read off the last transient period (or the
        first Newton evaluation when ``transient_periods == 0``).
    transient_periods : int >= 0
        At most this many periods are simulated before Newton (brings a point of a stable
        orbit's basin close to the orbit; set 0 with a good ``theta_guess`` to converge to
        unstable orbits). The transient runs in blocks of ``transient_block`` periods and stops
        early once the stroboscopic step ``|S(theta) - theta - 2 pi k|_inf`` is below
        ``transient_tol`` [rad].
    tol : float [rad]
        Newton stops when ``|S(theta) - theta - 2 pi k|_inf < tol``.
    max_iter : int
        Newton iterations at most.
    max_step : float [rad]
        Newton steps are scaled down to this infinity norm (a trust region).
    rtol, atol : float
        Integrator tolerances.
    harmonics : bool
        Fit the first harmonic of each link on the orbit (one more period, ``n_samples``
        points).
    on_failure : {"raise", "nan"}
        A model-way sample whose simulation fails (e.g. its links fold beyond the two-link
        table's range, :class:`magswim.simulate.dynamics.TableRangeError`) raises (the default),
        or is returned unconverged with NaN orbit and multipliers and ``classification``
        ``"failed: <the reason>"``, the others kept (the stability maps' cells). The compiled
        RFT batch does not fail this way.

    Returns
    -------
    FloquetBatch
    """
    require_choice("on_failure", on_failure, ("raise", "nan"))
    t0 = _validate_common(t0, rtol, atol)
    require_int("transient_periods", transient_periods, ge=0)
    require_int("max_iter", max_iter, ge=1)
    require_int("n_samples", n_samples, ge=8)
    require_range("tol", tol, gt=0.0)
    require_range("max_step", max_step, gt=0.0)
    require_range("transient_tol", transient_tol, gt=0.0)
    require_int("transient_block", transient_block, ge=1)
    if not isinstance(swimmers, Swimmer):
        swimmers = _swimmer_list(swimmers)
        if all(s.is_local for s in swimmers):
            swimmers = Swimmer.stack(swimmers) if len(swimmers) > 1 else swimmers[0]
    if not isinstance(swimmers, Swimmer) or not swimmers.is_local:
        return _floquet_batch_model_way(
            swimmers, fields, theta_guess, t0=t0, period=period, winding=winding,
            transient_periods=transient_periods, tol=tol, max_iter=max_iter, max_step=max_step,
            rtol=rtol, atol=atol, harmonics=harmonics, n_samples=n_samples,
            transient_tol=transient_tol, transient_block=transient_block, on_failure=on_failure)
    nsw = swimmers.batch_shape[0] if isinstance(swimmers, Swimmer) and swimmers.batch_shape \
        else 1
    nf = 1 if isinstance(fields, FieldProgram) else len(fields)
    ng = 1 if theta_guess is None or np.ndim(theta_guess) < 2 else np.shape(theta_guess)[0]
    B = max(nsw, nf, ng)
    pk = pack(swimmers, fields, batch=B, period=period)
    N = pk.n_links
    th = np.zeros((B, N)) if theta_guess is None else check_theta("theta_guess", theta_guess,
                                                                   N, B).copy()
    T = pk.period
    rotation = np.full((B, N), np.nan)
    n_transient = np.zeros(B, dtype=np.int64)
    if transient_periods:
        # blocks of periods until the stroboscopic step has settled (or the budget is spent)
        y = np.zeros((B, N + 2))
        y[:, 2:] = th
        todo = np.arange(B)
        t_start = np.full(B, t0)
        while todo.size:
            nb = int(min(transient_block, transient_periods - n_transient[todo].max()))
            if nb <= 0:
                break
            stops = t_start[todo, None] + T[todo, None] * np.arange(nb + 1)[None, :]
            traj = _run(pk.take(todo), y[todo], stops, min(1e-8, rtol * 1e3), atol * 1e3)
            strobe = traj[:, :, 2:]
            y[todo] = traj[:, -1]
            y[todo, :2] = 0.0
            n_transient[todo] += nb
            t_start[todo] = stops[:, -1]
            step = strobe[:, -1] - strobe[:, -2]
            rotation[todo] = (strobe[:, -1] - strobe[:, 0]) / (TWO_PI * nb)
            settled = np.max(np.abs(step - TWO_PI * np.round(step / TWO_PI)), axis=1)
            todo = todo[(settled > transient_tol) & (n_transient[todo] < transient_periods)]
        th = y[:, 2:].copy()
        # the section time is t0 + n T: the same phase of the field
    if winding is not None:
        k = np.broadcast_to(np.asarray(winding, dtype=float), (B, N)).copy()
        if np.any(k != np.round(k)):
            raise ValueError(f"winding must be integers, got {np.asarray(winding).tolist()}")
    elif transient_periods:
        k = np.round(rotation)
    else:
        k = None
    stops1 = t0 + T[:, None] * np.arange(2)[None, :]
    converged = np.zeros(B, dtype=bool)
    iters = np.zeros(B, dtype=np.int64)
    residual = np.full(B, np.inf)
    mono = np.full((B, N, N), np.nan)
    logdet = np.full(B, np.nan)
    disp = np.full((B, 2), np.nan)
    active = np.arange(B)
    eye = np.eye(N)
    for it in range(max_iter + 1):
        if active.size == 0:
            break
        sub = pk.take(active)
        out = _run(sub, V.initial_state(th[active]), stops1[active], rtol, atol)[:, -1]
        thT = out[:, 2:N + 2]
        Phi = out[:, N + 2:N + 2 + N * N].reshape(-1, N, N)
        if k is None:
            k = np.round((thT - th) / TWO_PI)
        F = thT - th[active] - TWO_PI * k[active]
        res = np.max(np.abs(F), axis=1)
        residual[active] = res
        mono[active] = Phi
        logdet[active] = out[:, -1]
        disp[active] = out[:, :2]
        iters[active] = it
        done = res < tol
        converged[active[done]] = True
        keep = ~done
        if it == max_iter or not np.any(keep):
            break
        A = Phi[keep] - eye
        try:
            delta = np.linalg.solve(A, -F[keep][..., None])[..., 0]
        except np.linalg.LinAlgError:
            delta = np.stack([np.linalg.lstsq(a, -f, rcond=None)[0]
                              for a, f in zip(A, F[keep], strict=True)])
        scale = np.maximum(1.0, np.max(np.abs(delta), axis=1) / max_step)
        idx = active[keep]
        th[idx] = th[idx] + delta / scale[:, None]
        active = idx
    k = k if k is not None else np.zeros((B, N))
    # reduce the section point to [-pi, pi)
    wrapped = wrap_angle(th)
    mu = np.linalg.eigvals(np.where(np.isfinite(mono), mono, 0.0)).astype(complex)
    mu[~np.all(np.isfinite(mono), axis=(1, 2))] = np.nan
    # multipliers below the integrator's resolution: from Liouville's formula (module docstring)
    mu, resolution, from_liouville = _liouville(mu, mono, logdet, rtol, atol)
    order = np.argsort(-np.abs(np.nan_to_num(mu, nan=-1.0)), axis=1)
    mu = np.take_along_axis(mu, order, axis=1)
    from_liouville = np.take_along_axis(from_liouville, order, axis=1)
    cls = [classify_multipliers(m) if c else "not converged" for m, c in zip(mu, converged,
                                                                                strict=True)]
    # asymptotically stable: every multiplier inside the unit circle, none on it (a
    # non-hyperbolic orbit, |mu| = 1 within the classification's tolerance, is neutral)
    stable = (converged & (np.nan_to_num(np.max(np.abs(mu), axis=1), nan=np.inf) < 1.0)
              & np.array([c != "non-hyperbolic" for c in cls], dtype=bool))
    amp = np.full((B, N), np.nan)
    ph = np.full((B, N), np.nan)
    off = np.full((B, N), np.nan)
    dist = np.full((B, N), np.nan)
    if harmonics and np.any(converged):
        idx = np.nonzero(converged)[0]
        sub = pk.take(idx)
        frac = np.arange(n_samples + 1) / n_samples
        stops = t0 + T[idx, None] * frac[None, :]
        y0 = np.zeros((idx.size, N + 2))
        y0[:, 2:] = wrapped[idx]
        traj = _run(sub, y0, stops, rtol, atol)
        for j, i in enumerate(idx):
            h = fit_harmonics(stops[j, :-1], traj[j, :-1, 2:], float(T[i]), k[i], t0)
            amp[i], ph[i], off[i], dist[i] = h.amplitude, h.phase, h.offset, h.distortion
    return FloquetBatch(
        theta=wrapped, winding=k.astype(np.int64), t0=t0, period=T.copy(), monodromy=mono,
        multipliers=mu, classification=cls, stable=stable, converged=converged,
        residual=residual, iterations=iters, log_det=logdet, displacement=disp, amplitude=amp,
        phase=ph, offset=off, distortion=dist, rotation=rotation, resolution=resolution,
        from_liouville=from_liouville,
    )


def floquet(
    swimmer: Swimmer,
    field: FieldProgram,
    theta_guess=None,
    **kwargs,
) -> FloquetResult:
    """Periodic orbit of the stroboscopic map of one swimmer and its Floquet multipliers.

    Same parameters as :func:`floquet_batch` (single swimmer, single field, ``theta_guess``
    ``(N,)``). A swimmer with nonlocal hydrodynamics (``Swimmer(hydrodynamics=SlenderBody(...))``)
    has no compiled variational equations: its monodromy comes from central differences of
    simulated periods and ``log_det`` from its model's velocity (tested against the variational
    route on the RFT swimmer: multipliers to 1e-6, the Liouville one to 1e-5).

    Examples
    --------
    >>> from magswim.presets import paper_swimmer
    >>> from magswim.fields import classic
    >>> r = floquet(paper_swimmer(), classic(3e-3, 2 * np.pi))
    >>> r.classification, np.abs(r.multipliers).round(4)          # doctest: +SKIP
    ('stable node', array([0.0593, 0.    ]))
    """
    if not isinstance(swimmer, Swimmer):
        raise ValueError(f"swimmer must be a Swimmer, got {type(swimmer).__name__}")
    if swimmer.batch_shape:
        raise ValueError(f"floquet() takes one swimmer, got batch_shape {swimmer.batch_shape} "
                         "(use floquet_batch)")
    if not isinstance(field, FieldProgram):
        raise ValueError(f"field must be a FieldProgram, got {type(field).__name__}")
    if theta_guess is not None and np.ndim(theta_guess) != 1:
        raise ValueError(f"theta_guess must be a 1-D array of N angles, got shape "
                         f"{np.shape(theta_guess)}")
    if not swimmer.is_local:
        return _floquet_nonlocal(swimmer, field, theta_guess, **kwargs)
    return floquet_batch(swimmer, field, theta_guess, **kwargs)[0]


#: central-difference step [rad] of the nonlocal swimmers' monodromy and trace
FD_STEP = 1e-6


def _swimmer_list(swimmers) -> list[Swimmer]:
    """A sequence of single swimmers of one ``n_links``, checked."""
    try:
        out = list(swimmers)
    except TypeError:
        raise ValueError(f"swimmers must be a Swimmer or a sequence of them, got "
                         f"{type(swimmers).__name__}") from None
    if not out:
        raise ValueError("swimmers must not be an empty sequence")
    for i, s in enumerate(out):
        if not isinstance(s, Swimmer) or s.batch_shape:
            raise ValueError(f"swimmers[{i}] must be a single Swimmer (batch_shape ()), got "
                             f"{type(s).__name__ if not isinstance(s, Swimmer) else s.batch_shape}")
    n = {s.n_links for s in out}
    if len(n) > 1:
        raise ValueError(f"swimmers must have one number of links, got {sorted(n)}")
    return out


def _floquet_batch_model_way(swimmers, fields, theta_guess, *, t0, period, winding,
                             on_failure: str = "raise", **kwargs) -> FloquetBatch:
    """:func:`floquet_batch` of swimmers that go the model's way (a nonlocal model or a cargo;
    single by construction, one or a list): :func:`_floquet_nonlocal` for each (swimmer, field,
    guess, period, winding) sample, stacked."""
    slist = [swimmers] if isinstance(swimmers, Swimmer) else list(swimmers)
    flist = [fields] if isinstance(fields, FieldProgram) else list(fields)
    if not flist or not all(isinstance(f, FieldProgram) for f in flist):
        raise ValueError("fields must be a FieldProgram or a non-empty list of them")
    n = slist[0].n_links
    ng = 1 if theta_guess is None or np.ndim(theta_guess) < 2 else np.shape(theta_guess)[0]
    B = max(len(flist), ng, len(slist))
    if len(flist) not in (1, B) or len(slist) not in (1, B) or ng not in (1, B):
        raise ValueError(f"batch sizes differ: {len(slist)} swimmers, {len(flist)} fields and "
                         f"{ng} theta guesses")
    guesses = (np.zeros((B, n)) if theta_guess is None
               else check_theta("theta_guess", theta_guess, n, B))
    periods = [None] * B if period is None else np.broadcast_to(
        np.asarray(period, dtype=float), (B,)).tolist()
    winds = [None] * B if winding is None else np.broadcast_to(
        np.asarray(winding), (B, n)).tolist()
    from ..simulate import IntegrationError

    def one(i):
        sw, fp = slist[i] if len(slist) > 1 else slist[0], flist[i] if len(flist) > 1 else flist[0]
        try:
            return _floquet_nonlocal(sw, fp, guesses[i], t0=t0, period=periods[i],
                                     winding=winds[i], **kwargs)
        except IntegrationError as exc:  # TableRangeError too: the links folded
            if on_failure == "raise":
                raise
            return _failed(n, t0, fp.period if periods[i] is None else periods[i], exc)

    res = [one(i) for i in range(B)]

    def col(name):
        return np.stack([getattr(r, name) for r in res])

    def harm(name):
        return np.stack([np.full(n, np.nan) if r.harmonics is None
                         else getattr(r.harmonics, name) for r in res])

    return FloquetBatch(
        theta=col("theta"), winding=col("winding").astype(np.int64), t0=float(res[0].t0),
        period=col("period").astype(float), monodromy=col("monodromy"),
        multipliers=col("multipliers"), classification=[r.classification for r in res],
        stable=col("stable"), converged=col("converged"), residual=col("residual"),
        iterations=col("iterations").astype(np.int64), log_det=col("log_det"),
        displacement=col("displacement"), amplitude=harm("amplitude"), phase=harm("phase"),
        offset=harm("offset"), distortion=harm("distortion"),
        rotation=np.stack([np.asarray(r.info["rotation"], float) for r in res]),
        resolution=col("resolution"), from_liouville=col("from_liouville"))


def _failed(n: int, t0: float, period, exc: Exception) -> FloquetResult:
    """An unconverged sample whose simulation failed: NaN orbit and multipliers."""
    nan = np.full(n, np.nan)
    return FloquetResult(
        theta=nan, winding=np.zeros(n, dtype=int), t0=float(t0),
        period=math.nan if period is None else float(period),
        monodromy=np.full((n, n), np.nan), multipliers=nan.astype(complex),
        classification=f"failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
        stable=False, converged=False, residual=math.inf, iterations=0, log_det=math.nan,
        displacement=np.full(2, np.nan), info={"rotation": nan.tolist()},
        from_liouville=np.zeros(n, dtype=bool))


def _floquet_nonlocal(swimmer: Swimmer, field: FieldProgram, theta_guess=None, *,
                      t0: float = 0.0, period=None, winding=None, transient_periods: int = 40,
                      tol: float = 1e-9, max_iter: int = 30, max_step: float = 0.5,
                      rtol: float = 1e-11, atol: float = 1e-13, harmonics: bool = True,
                      n_samples: int = 128, transient_tol: float = 1e-4,
                      transient_block: int = 5) -> FloquetResult:
    """:func:`floquet` for a swimmer with nonlocal hydrodynamics (``Swimmer(hydrodynamics=
    SlenderBody(...))``), whose variational equations are not compiled: the stroboscopic map
    ``S`` by :func:`magswim.simulate.simulate` (the swimmer's own model), its Jacobian by
    central differences (step :data:`FD_STEP`), Newton as for RFT swimmers, and ``log_det =
    int tr Df dt`` on the orbit from central differences of the model's velocity
    (:func:`magswim.simulate.dynamics.velocity`) with the periodic trapezoidal rule, so that a
    multiplier below the differences' resolution comes from Liouville's formula."""
    from ..simulate import Dop853, simulate
    from ..simulate.dynamics import velocity

    t0 = _validate_common(t0, rtol, atol)
    require_int("transient_periods", transient_periods, ge=0)
    require_int("max_iter", max_iter, ge=1)
    # (with no period given, a field without one makes float(None) raise a TypeError here)
    T = float(cast(float, field.period if period is None else period))
    if not T or not math.isfinite(T):
        raise ValueError("period must be given: the field program has no period")
    n = swimmer.n_links
    method = Dop853(rtol=rtol, atol=atol)

    def S(th):
        q0 = np.concatenate([[0.0, 0.0], th])
        return simulate(swimmer, field, (t0, t0 + T), q0, method=method,
                        save_at=[t0, t0 + T]).q[-1]

    th = np.zeros(n) if theta_guess is None else np.asarray(theta_guess, float).copy()
    rotation = np.full(n, np.nan)
    done = 0
    while done < transient_periods:  # blocks of periods until the stroboscopic step settles
        nb = min(transient_block, transient_periods - done)
        ts = t0 + T * np.arange(nb + 1)
        strobe = simulate(swimmer, field, (ts[0], ts[-1]), np.concatenate([[0.0, 0.0], th]),
                          method=method, save_at=ts).q[:, 2:]
        th = strobe[-1].copy()
        done += nb
        rotation = (strobe[-1] - strobe[0]) / (2 * np.pi * nb)
        step = strobe[-1] - strobe[-2]
        if np.max(np.abs(step - 2 * np.pi * np.round(step / (2 * np.pi)))) <= transient_tol:
            break
    k = (np.round((S(th)[2:] - th) / (2 * np.pi)) if winding is None
         else np.asarray(winding, float))
    it, res, converged = 0, math.inf, False
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported
        F = S(th)[2:] - th - 2 * np.pi * k
        res = float(np.max(np.abs(F)))
        if res < tol:
            converged = True
            break
        J = np.stack([(S(th + FD_STEP * e)[2:] - S(th - FD_STEP * e)[2:]) / (2 * FD_STEP)
                      for e in np.eye(n)], -1) - np.eye(n)
        step = np.linalg.solve(J, -F)
        big = float(np.max(np.abs(step)))
        th = th + (step * (max_step / big) if big > max_step else step)
    mono = np.stack([(S(th + FD_STEP * e)[2:] - S(th - FD_STEP * e)[2:]) / (2 * FD_STEP)
                     for e in np.eye(n)], -1)
    mu = np.linalg.eigvals(mono)
    mu = mu[np.argsort(-np.abs(mu))]
    # Liouville: log det DS = int_0^T tr(d theta_dot / d theta) dt on the orbit
    tt = t0 + T * np.arange(n_samples) / n_samples
    q0 = np.concatenate([[0.0, 0.0], th])
    tr = simulate(swimmer, field, (t0, t0 + T), q0, method=method, save_at=tt)
    u = field(tt)
    trace = np.zeros(n_samples)
    for i in range(n):
        e = np.zeros(n)
        e[i] = FD_STEP
        trace += (velocity(tr.theta + e, u, swimmer)[:, 2 + i]
                  - velocity(tr.theta - e, u, swimmer)[:, 2 + i]) / (2 * FD_STEP)
    log_det = float(trace.mean() * T)
    resolution = 1e3 * rtol / FD_STEP  # the differences' error on DS
    small = np.abs(mu) < resolution
    from_l = np.zeros(n, dtype=bool)
    if small.sum() == 1:
        j = int(np.nonzero(small)[0][0])
        others = np.prod(np.delete(mu, j))
        mu[j] = math.exp(log_det) / others.real if abs(others.imag) < 1e-14 else mu[j]
        from_l[j] = True
    disp = S(th)[:2]
    cls = classify_multipliers(mu)
    h = None
    if harmonics:
        h = fit_harmonics(tr.t, tr.theta, T, winding=k.astype(int), t0=t0)
    return FloquetResult(
        theta=(th + np.pi) % (2 * np.pi) - np.pi, winding=k.astype(int), t0=t0, period=T,
        monodromy=mono, multipliers=mu, classification=cls,
        stable=bool(converged and np.all(np.abs(mu) < 1) and cls != "non-hyperbolic"),
        converged=converged,
        residual=res, iterations=it, log_det=log_det, displacement=disp, harmonics=h,
        info={"method": "central differences of simulate() (nonlocal hydrodynamics)",
              "fd_step": FD_STEP, "hydrodynamics": swimmer.describe_hydrodynamics(),
              "rotation": rotation.tolist(), "transient_periods": done},
        resolution=resolution, from_liouville=from_l)
