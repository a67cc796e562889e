"""Control synthesis by inversion: ``u = H^{-1}(theta_d) theta_d_dot`` (paper, eqs. 8a and 12).

* :func:`inverse_field` - the pointwise inversion for a two-link swimmer (``ValueError`` for
  N != 2, where ``H`` is N x 2); :func:`least_squares_field` - the least-squares field for any N
  with its residual.
* :func:`loop_control` - ``u(t)`` for a loop ``theta_d(t) = loop(omega t)``.
* :func:`singular_crossings` - every time the loop crosses the singular set of ``H`` and the
  strength of the resulting pole of ``u``.
* :func:`synthesize` - the paper's treatment (section IV-A): low-pass filter, interpolate over the
  singularities, normalise by amplitude, fit a short Fourier series and compare it with the
  classic input ``(1, sin wt)``.

Singular set
------------
``H = M^{-1} D`` with ``M`` the (positive definite) rotational resistance of the chain and
``D`` the 2 x 2 magnetic torque matrix whose row ``j`` is ``mu_t,j n_j - mu_n,j t_j`` (torque on
link ``j`` per unit ``Bx``, ``By``). Hence ``det H = 0`` exactly where the two moments are
parallel: ``sin(theta_2 + alpha_2 - theta_1 - alpha_1) = 0`` with ``alpha_j = atan2(mu_n,j,
mu_t,j)``. For ``m_n = 0`` this is the straight configuration ``theta_1 = theta_2 (mod 2 pi)``
(the paper's singular line) and the folded one ``theta_1 = theta_2 + pi (mod 2 pi)``. Near a
transversal crossing at ``t*`` the inverted field has a simple pole,
``u(t) ~ r / (t - t*) + u_reg(t*)``, directed along the null vector of ``H`` (a field along the
links, which exerts no torque there); the pole flips sign across ``t*`` (the paper's
"discontinuity").

Units: fields [T], times [s], angles [rad], residues [T s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .._validate import as_float_array, require_choice, require_finite, require_int, require_range
from ..fields.program import FieldProgram, fourier
from ..model import kinematics as K
from ..model.swimmer import Swimmer
from .loops import Loop

__all__ = [
    "inverse_field",
    "least_squares_field",
    "LeastSquaresField",
    "loop_control",
    "moment_determinant",
    "singular_crossings",
    "SingularCrossing",
    "synthesize",
    "Synthesis",
    "classic_fit",
    "ClassicFit",
]


def _check_swimmer(swimmer) -> Swimmer:
    if not isinstance(swimmer, Swimmer):
        raise ValueError(f"swimmer must be a Swimmer, got {type(swimmer).__name__}")
    return swimmer


def inverse_field(theta, theta_dot, swimmer: Swimmer) -> np.ndarray:
    """``u = H^{-1}(theta) theta_dot`` for a two-link swimmer (paper, eq. 8a).

    Parameters
    ----------
    theta : (..., 2) array [rad]
    theta_dot : (..., 2) array [rad/s]
    swimmer : Swimmer with N = 2

    Returns
    -------
    u : (..., 2) array [T]
        ``inf``/``nan`` exactly where ``H`` is singular (see :func:`singular_crossings`).

    Raises
    ------
    ValueError
        For N != 2: ``H`` is N x 2 and cannot be inverted (use :func:`least_squares_field`).
    """
    _check_swimmer(swimmer)
    if swimmer.n_links != 2:
        raise ValueError(
            f"H is N x 2 = {swimmer.n_links} x 2 for an N = {swimmer.n_links}-link swimmer and "
            "cannot be inverted: only two field components drive N > 2 angles. Use "
            "least_squares_field() for the best field in the least-squares sense."
        )
    td = as_float_array("theta_dot", theta_dot, ndim_min=1)
    require_finite("theta_dot", td)
    if td.shape[-1] != 2:
        raise ValueError(f"theta_dot must have 2 components along its last axis, got {td.shape}")
    H = K.H_matrix(theta, swimmer)
    h00, h01, h10, h11 = H[..., 0, 0], H[..., 0, 1], H[..., 1, 0], H[..., 1, 1]
    det = h00 * h11 - h01 * h10
    with np.errstate(divide="ignore", invalid="ignore"):
        u0 = (h11 * td[..., 0] - h01 * td[..., 1]) / det
        u1 = (-h10 * td[..., 0] + h00 * td[..., 1]) / det
    return np.stack([u0, u1], -1)


@dataclass(frozen=True, eq=False)
class LeastSquaresField:
    """Result of :func:`least_squares_field`.

    Attributes
    ----------
    u : (..., 2) array [T]
        Minimum-norm least-squares solution of ``H u = theta_dot`` at each point.
    residual : (...,) array [rad/s]
        ``|H u - theta_dot|``.
    relative_residual : (...,) array
        ``residual / |theta_dot|`` (0 where ``theta_dot = 0``).
    rank : (...,) int array
        Numerical rank of ``H`` (2 generically, 1 on singular configurations).
    """

    u: np.ndarray
    residual: np.ndarray
    relative_residual: np.ndarray
    rank: np.ndarray

    def to_dict(self) -> dict:
        return {"u": self.u.tolist(), "residual": self.residual.tolist(),
                "relative_residual": self.relative_residual.tolist(),
                "rank": self.rank.tolist(), "max_relative_residual":
                float(np.max(self.relative_residual)) if self.relative_residual.size else 0.0}


def least_squares_field(theta, theta_dot, swimmer: Swimmer,
                        rcond: float = 1e-12) -> LeastSquaresField:
    """Least-squares field for any N: ``u = argmin |H(theta) u - theta_dot|`` at each point.

    For N > 2 only a two-dimensional family of shape velocities is reachable; the residual says
    how far ``theta_dot`` is from it. Computed for all points at once from the SVD of ``H``
    (the same minimum-norm solution as ``np.linalg.lstsq`` point by point, tested).

    Parameters
    ----------
    theta : (..., N) array [rad]
    theta_dot : (..., N) array [rad/s]
    swimmer : Swimmer (any N >= 2)
    rcond : float
        Singular values below ``rcond * s_max`` count as zero.
    """
    _check_swimmer(swimmer)
    require_range("rcond", rcond, ge=0.0, lt=1.0)
    n = swimmer.n_links
    td = as_float_array("theta_dot", theta_dot, ndim_min=1)
    require_finite("theta_dot", td)
    if td.shape[-1] != n:
        raise ValueError(f"theta_dot must have N = {n} components, got shape {td.shape}")
    H = K.H_matrix(theta, swimmer)  # (..., N, 2)
    batch = np.broadcast_shapes(H.shape[:-2], td.shape[:-1])
    H = np.broadcast_to(H, (*batch, n, 2))
    td = np.broadcast_to(td, (*batch, n))
    U, S, Vt = np.linalg.svd(H, full_matrices=False)  # U (..., N, 2), S (..., 2), Vt (..., 2, 2)
    smax = S[..., :1]
    keep = S > rcond * smax
    with np.errstate(divide="ignore", invalid="ignore"):
        sinv = np.where(keep, 1.0 / S, 0.0)
    coef = np.einsum("...ni,...n->...i", U, td) * sinv
    u = np.einsum("...ij,...i->...j", Vt, coef)
    res_vec = np.einsum("...nj,...j->...n", H, u) - td
    res = np.linalg.norm(res_vec, axis=-1)
    nt = np.linalg.norm(td, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(nt > 0, res / np.where(nt > 0, nt, 1.0), 0.0)
    return LeastSquaresField(u, res, rel, keep.sum(axis=-1))


def loop_control(loop: Loop, swimmer: Swimmer, omega: float, t) -> np.ndarray:
    """``u(t) = H^{-1}(theta_d(t)) theta_d_dot(t)`` for ``theta_d(t) = loop(omega t)``.

    Parameters
    ----------
    loop : Loop
    swimmer : Swimmer (N = 2)
    omega : float [rad/s]
        Angular frequency of the cycle (period ``2 pi / omega``).
    t : array [s], any shape

    Returns
    -------
    u : (*t.shape, 2) array [T]
    """
    w = float(require_range("omega", omega, gt=0.0))
    tt = as_float_array("t", t)
    s = w * tt
    return inverse_field(loop.theta(s), w * loop.dtheta(s), swimmer)


def _moment_angles(swimmer: Swimmer) -> tuple[np.ndarray, np.ndarray]:
    fmt, fmn = swimmer.field_moments  # with a magnetised cargo's on its link
    mt = np.broadcast_to(fmt, (*swimmer.batch_shape, swimmer.n_links))
    mn = np.broadcast_to(fmn, (*swimmer.batch_shape, swimmer.n_links))
    return np.hypot(mt, mn), np.arctan2(mn, mt)


def moment_determinant(theta, swimmer: Swimmer) -> np.ndarray:
    """``det D(theta) = |mu_1| |mu_2| sin(theta_2 + alpha_2 - theta_1 - alpha_1)`` [A^2 m^4].

    Has the sign of ``det H`` (``H = M^{-1} D`` with ``det M > 0``) and vanishes exactly on the
    singular set of ``H``. ``theta`` is ``(..., 2)``; returns ``(...)``.
    """
    _check_swimmer(swimmer)
    if swimmer.n_links != 2:
        raise ValueError(f"moment_determinant needs N = 2 links, got N = {swimmer.n_links}")
    th = as_float_array("theta", theta, ndim_min=1)
    require_finite("theta", th)
    if th.shape[-1] != 2:
        raise ValueError(f"theta must have 2 angles along its last axis, got shape {th.shape}")
    mag, al = _moment_angles(swimmer)
    return mag[..., 0] * mag[..., 1] * np.sin(th[..., 1] + al[..., 1] - th[..., 0] - al[..., 0])


@dataclass(frozen=True)
class SingularCrossing:
    """One crossing of the singular set of ``H`` by a desired loop.

    Attributes
    ----------
    t : float [s]
        Crossing time in ``[0, T)``.
    phase : float [rad]
        ``omega t``.
    theta : (2,) array [rad]
    kind : str
        ``"straight"`` (``theta_1 = theta_2 mod 2 pi``), ``"folded"`` (``theta_1 = theta_2 + pi``)
        or ``"parallel-moments"`` (other magnetisations).
    residue : (2,) array [T s]
        ``r = lim (t - t*) u(t)``: ``u ~ r / (t - t*)`` near the crossing.
    finite_part : (2,) array [T]
        ``lim [u(t) - r / (t - t*)]``.
    null_direction : (2,) array
        Unit field direction that exerts no torque at the crossing (along the links for
        ``m_n = 0``); the residue is parallel to it.
    jump : float [T]
        ``|u(t* + dt/2) - u(t* - dt/2)|`` for the synthesis sample spacing ``dt``: the size of
        the discontinuity as sampled (about ``4 |r| / dt``).
    dt : float [s]
        The spacing used for ``jump``.
    """

    t: float
    phase: float
    theta: np.ndarray
    kind: str
    residue: np.ndarray
    finite_part: np.ndarray
    null_direction: np.ndarray
    jump: float
    dt: float

    @property
    def residue_norm(self) -> float:
        """``|r|`` [T s]."""
        return float(np.linalg.norm(self.residue))

    @property
    def alignment(self) -> float:
        """``|cos|`` of the angle between the residue and :attr:`null_direction` (1 = parallel)."""
        n = self.residue_norm
        return float(abs(self.residue @ self.null_direction) / n) if n > 0 else 1.0

    def to_dict(self) -> dict:
        return {
            "t_s": self.t, "phase_rad": self.phase, "theta_rad": self.theta.tolist(),
            "kind": self.kind, "residue_T_s": self.residue.tolist(),
            "residue_norm_T_s": self.residue_norm, "finite_part_T": self.finite_part.tolist(),
            "null_direction": self.null_direction.tolist(), "alignment": self.alignment,
            "jump_T": self.jump, "jump_dt_s": self.dt,
        }


def singular_crossings(loop: Loop, swimmer: Swimmer, omega: float, *, n_scan: int = 4096,
                       dt: float | None = None) -> list[SingularCrossing]:
    """Every crossing of the singular set of ``H`` by ``theta_d(t) = loop(omega t)`` in one
    period, with the pole of the inverted field there.

    Parameters
    ----------
    loop : Loop
    swimmer : Swimmer (N = 2, both links magnetised)
    omega : float [rad/s]
    n_scan : int
        Phase samples used to bracket the roots of ``sin(theta_2 + alpha_2 - theta_1 -
        alpha_1)`` (each then refined by Brent's method to machine precision).
    dt : float [s], optional
        Sample spacing for :attr:`SingularCrossing.jump`; default ``T / 1024``.

    Returns
    -------
    list of SingularCrossing, ordered in time.
    """
    _check_swimmer(swimmer)
    if swimmer.n_links != 2 or swimmer.batch_shape:
        raise ValueError("singular_crossings needs a single two-link swimmer")
    w = float(require_range("omega", omega, gt=0.0))
    require_int("n_scan", n_scan, ge=16)
    T = 2 * math.pi / w
    dts = T / 1024 if dt is None else float(require_range("dt", dt, gt=0.0))
    mag, al = _moment_angles(swimmer)
    if np.any(mag == 0):
        raise ValueError("a link has no magnetic moment: H has rank <= 1 everywhere and the "
                         "inversion u = H^-1 theta_dot is impossible")
    a1, a2 = float(al[0]), float(al[1])

    def g(s):
        th = loop.theta(s)
        return np.sin(th[..., 1] + a2 - th[..., 0] - a1)

    s = 2 * np.pi * np.arange(n_scan + 1) / n_scan
    gv = g(s)
    out = []
    for i in range(n_scan):
        if gv[i] == 0.0:
            roots = [s[i]]
        elif gv[i] * gv[i + 1] < 0:
            roots = [brentq(lambda x: float(g(np.asarray(x))), s[i], s[i + 1], xtol=1e-15,
                            rtol=4 * np.finfo(float).eps)]
        else:
            continue
        for sr in roots:
            if sr >= 2 * np.pi:
                continue
            out.append(_crossing_at(loop, swimmer, w, float(sr), dts))
    return out


def _crossing_at(loop, swimmer, w, s_star, dt):
    t_star = s_star / w
    T = 2 * math.pi / w
    th = loop.theta(s_star)

    def u(t):
        return loop_control(loop, swimmer, w, np.asarray(t, float))

    def est(h):
        up, um = u(t_star + h), u(t_star - h)
        return 0.5 * h * (up - um), 0.5 * (up + um)

    h1 = 1e-3 * T
    r1, f1 = est(h1)
    r2, f2 = est(0.5 * h1)
    r = (4 * r2 - r1) / 3
    f = (4 * f2 - f1) / 3
    # null vector of H at the crossing (smallest right singular vector)
    Hs = K.H_matrix(th, swimmer)
    _, _, Vt = np.linalg.svd(Hs)
    nd = Vt[-1]
    if r @ nd < 0:
        nd = -nd
    d = (th[1] - th[0]) % (2 * math.pi)
    if min(d, 2 * math.pi - d) < 1e-8:
        kind = "straight"
    elif abs(d - math.pi) < 1e-8:
        kind = "folded"
    else:
        kind = "parallel-moments"
    jump = float(np.linalg.norm(u(t_star + 0.5 * dt) - u(t_star - 0.5 * dt)))
    return SingularCrossing(t_star, s_star, th, kind, r, f, nd, jump, dt)


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClassicFit:
    """Distance of a periodic field from the classic input ``a (1, sin(omega t + phi))``.

    Attributes
    ----------
    scale : float
        Best ``a`` (same unit as the field; negative means the field is reversed).
    phase : float [rad]
        Best ``phi``.
    distance : float
        ``min_{a, phi} ||u - a (1, sin(wt + phi))|| / ||u||`` (L2 over a period; 0 = identical
        up to scale and phase, 1 = orthogonal).
    ratio : float
        Oscillating over constant amplitude of the best fit ``(alpha, beta sin(wt + phi))``.
    shape_distance : float
        The relative L2 distance from that two-amplitude fit (ratio left free).
    """

    scale: float
    phase: float
    distance: float
    ratio: float
    shape_distance: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def classic_fit(coefficients) -> ClassicFit:
    """Fit ``a (1, sin(wt + phi))`` to a Fourier series in the :func:`magswim.fields.fourier`
    layout: ``coefficients`` ``(K, 2, 2)``, ``[k] = [[a_kx, a_ky], [b_kx, b_ky]]``.

    Closed form: with ``<.,.>`` the period mean, ``<u, c_phi> = a_0x + (a_1y sin phi +
    b_1y cos phi) / 2`` is maximised in magnitude by ``|a_0x| + rho_1 / 2``
    (``rho_1 = hypot(a_1y, b_1y)``) and ``||c_phi||^2 = 3/2``.
    """
    c = as_float_array("coefficients", coefficients)
    if c.ndim != 3 or c.shape[1:] != (2, 2) or c.shape[0] < 2:
        raise ValueError(f"coefficients must have shape (K, 2, 2) with K >= 2, got {c.shape}")
    a0 = c[0, 0]
    energy = float(a0 @ a0 + 0.5 * np.sum(c[1:] ** 2))
    if energy <= 0:
        raise ValueError("the field is identically zero")
    a1y, b1y = float(c[1, 0, 1]), float(c[1, 1, 1])
    rho = math.hypot(a1y, b1y)
    psi = math.atan2(a1y, b1y)  # a1y sin phi + b1y cos phi = rho cos(phi - psi)
    sgn = 1.0 if a0[0] >= 0 else -1.0
    phi = psi if sgn > 0 else psi + math.pi
    proj = abs(float(a0[0])) + 0.5 * rho
    scale = sgn * proj / 1.5
    dist = math.sqrt(max(0.0, 1.0 - proj**2 / (1.5 * energy)))
    shape_res = energy - float(a0[0]) ** 2 - 0.5 * rho**2
    ratio = rho / abs(float(a0[0])) if a0[0] != 0 else math.inf
    return ClassicFit(scale, float((phi + math.pi) % (2 * math.pi) - math.pi), dist, ratio,
                      math.sqrt(max(0.0, shape_res / energy)))


def _rfft_coeffs(samples: np.ndarray, kmax: int) -> np.ndarray:
    """Fourier coefficients (fields.fourier layout) of uniformly sampled periodic data."""
    m = len(samples)
    X = np.fft.rfft(samples, axis=0) / m
    out = np.zeros((kmax + 1, 2, 2))
    out[0, 0] = X[0].real
    k = min(kmax, len(X) - 1)
    out[1:k + 1, 0] = 2 * X[1:k + 1].real
    out[1:k + 1, 1] = -2 * X[1:k + 1].imag
    return out


def _eval_coeffs(coeffs: np.ndarray, s: np.ndarray) -> np.ndarray:
    k = np.arange(1, coeffs.shape[0])
    ks = s[..., None] * k
    return coeffs[0, 0] + np.cos(ks) @ coeffs[1:, 0] + np.sin(ks) @ coeffs[1:, 1]


@dataclass(frozen=True, eq=False)
class Synthesis:
    """Control synthesised for a loop, before and after the paper's treatment.

    Attributes
    ----------
    loop : Loop
    omega : float [rad/s]
    t : (M,) array [s]
        Sample times ``(j + 1/2) T / M`` over one period.
    u_raw : (M, 2) array [T]
        ``H^{-1}(theta_d) theta_d_dot`` at ``t`` (with poles at the crossings).
    crossings : list of SingularCrossing
    treatment : str
        ``"pv"`` or ``"interpolate"`` (see :func:`synthesize`).
    cutoff : float
        Low-pass cutoff in harmonics of ``omega`` (harmonics ``k <= cutoff`` are kept).
    coefficients_filtered : (K+1, 2, 2) array [T]
        Filtered field in the :func:`magswim.fields.fourier` layout (before normalisation).
    normalization : (2,) array [T]
        Divisors applied to ``Bx`` and ``By``.
    coefficients : (K+1, 2, 2) array [-]
        Normalised short Fourier series (``K = floor(cutoff)``).
    classic : ClassicFit
        Distance of the normalised series from ``(1, sin(wt))`` up to scale and phase.
    raw_spectrum_tail : float
        For loops without crossings: largest raw harmonic above the cutoff relative to the
        largest harmonic (what filtering threw away).
    """

    loop: Loop
    omega: float
    t: np.ndarray
    u_raw: np.ndarray
    crossings: list
    treatment: str
    cutoff: float
    coefficients_filtered: np.ndarray
    normalization: np.ndarray
    coefficients: np.ndarray
    classic: ClassicFit
    raw_spectrum_tail: float
    info: dict = field(default_factory=dict)

    @property
    def period(self) -> float:
        return 2 * math.pi / self.omega

    def u_filtered(self, t=None) -> np.ndarray:
        """Filtered (un-normalised) field [T] at ``t`` (default the sample times)."""
        tt = self.t if t is None else np.asarray(t, float)
        return _eval_coeffs(self.coefficients_filtered, self.omega * tt)

    def u_normalized(self, t=None) -> np.ndarray:
        """Normalised field (dimensionless, unit amplitude per component) at ``t``."""
        tt = self.t if t is None else np.asarray(t, float)
        return _eval_coeffs(self.coefficients, self.omega * tt)

    def field(self, amplitude: float | None = None) -> FieldProgram:
        """The treated input as a :func:`magswim.fields.fourier` program [T].

        ``amplitude`` [T] scales the normalised series (e.g. the experiment's ``B0``); with
        ``None`` the filtered, un-normalised field is returned.
        """
        if amplitude is None:
            return fourier(self.omega, self.coefficients_filtered)
        a = float(require_range("amplitude", amplitude, gt=0.0))
        return fourier(self.omega, self.coefficients * a)

    def to_dict(self, include_samples: bool = False) -> dict:
        out = {
            "loop": self.loop.to_dict(), "omega_rad_s": self.omega, "period_s": self.period,
            "n_samples": len(self.t), "treatment": self.treatment, "cutoff_harmonic": self.cutoff,
            "crossings": [c.to_dict() for c in self.crossings],
            "coefficients_filtered_T": self.coefficients_filtered.tolist(),
            "normalization_T": self.normalization.tolist(),
            "coefficients_normalized": self.coefficients.tolist(),
            "classic_fit": self.classic.to_dict(),
            "raw_spectrum_tail": self.raw_spectrum_tail,
            "max_abs_u_raw_T": float(np.max(np.abs(self.u_raw))),
            **self.info,
        }
        if include_samples:
            out["t_s"] = self.t.tolist()
            out["u_raw_T"] = self.u_raw.tolist()
            out["u_filtered_T"] = self.u_filtered().tolist()
        return out


def synthesize(
    loop: Loop,
    swimmer: Swimmer,
    omega: float,
    *,
    n_samples: int = 1024,
    cutoff: float = 1.0,
    treatment: str = "pv",
    window: float = 0.02,
    normalize: str = "component",
) -> Synthesis:
    """Synthesise ``u = H^{-1} theta_d_dot`` for a loop and apply the paper's treatment.

    Steps (paper, section IV-A): sample ``u`` over one period, remove the singularities,
    low-pass filter (keep harmonics ``k <= cutoff``), normalise by amplitude, fit a short Fourier
    series (the filtered series itself: it has ``floor(cutoff)`` harmonics) and compare it with
    ``(1, sin wt)``.

    Parameters
    ----------
    loop : Loop
        Desired loop, ``theta_d(t) = loop(omega t)``.
    swimmer : Swimmer (N = 2)
    omega : float [rad/s]
    n_samples : int
        Samples per period (at ``(j + 1/2) T / M``).
    cutoff : float, > 0
        Low-pass cutoff in harmonics of ``omega``.
    treatment : {"pv", "interpolate"}
        How the poles are removed before filtering. ``"pv"`` (default): the principal-value
        spectrum, exact - each pole ``rho / (s - s*)`` (phase ``s = omega t``) is subtracted as
        ``rho cot((s - s*)/2) / 2``, whose PV Fourier series ``rho sum_k sin(k (s - s*))`` is
        added back analytically, so the remainder is smooth and its FFT spectrally accurate.
        ``"interpolate"``: samples within ``window * T`` of a crossing are dropped and replaced by
        a periodic cubic spline through the others, then filtered (what a lab would do).
    window : float
        Half-width of the dropped interval as a fraction of the period (``"interpolate"``).
    normalize : {"component", "global", "none"}
        ``"component"``: ``Bx`` and ``By`` each divided by their own amplitude (peak ``|.|``
        over a period), as in the paper; ``"global"``: both by ``max |u|``.

    Returns
    -------
    Synthesis
    """
    _check_swimmer(swimmer)
    if swimmer.n_links != 2:
        inverse_field(np.zeros(swimmer.n_links), np.zeros(swimmer.n_links), swimmer)  # raises
    if not isinstance(loop, Loop):
        raise ValueError(f"loop must be a Loop, got {type(loop).__name__}")
    w = float(require_range("omega", omega, gt=0.0))
    m = require_int("n_samples", n_samples, ge=16)
    kc = float(require_range("cutoff", cutoff, gt=0.0))
    K_keep = int(math.floor(kc))
    if K_keep < 1:
        raise ValueError(f"cutoff must keep at least the first harmonic (>= 1), got {cutoff}")
    if 2 * K_keep + 1 > m:
        raise ValueError(f"n_samples = {m} is too few for cutoff {cutoff}")
    require_choice("treatment", treatment, ("pv", "interpolate"))
    require_range("window", window, gt=0.0, lt=0.25)
    require_choice("normalize", normalize, ("component", "global", "none"))
    T = 2 * math.pi / w
    dt = T / m
    t = (np.arange(m) + 0.5) * dt
    s = w * t
    u_raw = loop_control(loop, swimmer, w, t)
    crossings = singular_crossings(loop, swimmer, w, dt=dt)
    info: dict = {}
    if not crossings:
        full = _rfft_coeffs(u_raw, (m - 1) // 2)
        # the samples sit at s_j = w (j + 1/2) dt: undo the half-sample shift
        coeffs_all = _shift_coeffs(full, -0.5 * w * dt)
        mag = np.abs(coeffs_all[1:]).max(axis=(1, 2))
        tail = float(mag[K_keep:].max() / mag.max()) if len(mag) > K_keep else 0.0
        coeffs = coeffs_all[:K_keep + 1]
    elif treatment == "pv":
        rho = [w * c.residue for c in crossings]
        sc = [c.phase for c in crossings]
        pole = np.zeros_like(u_raw)
        for r, s0 in zip(rho, sc, strict=True):
            pole += 0.5 * r / np.tan(0.5 * (s - s0))[:, None]
        smooth = u_raw - pole
        coeffs = _shift_coeffs(_rfft_coeffs(smooth, (m - 1) // 2), -0.5 * w * dt)[:K_keep + 1]
        k = np.arange(1, K_keep + 1)
        for r, s0 in zip(rho, sc, strict=True):
            coeffs[1:, 0] += -np.sin(k * s0)[:, None] * r
            coeffs[1:, 1] += np.cos(k * s0)[:, None] * r
        tail = math.nan
        sm = _rfft_coeffs(smooth, (m - 1) // 2)
        mags = np.abs(sm[1:]).max(axis=(1, 2))
        info["pv_remainder_spectrum_tail"] = float(mags[-len(mags) // 4:].max() / mags.max())
    else:
        from scipy.interpolate import CubicSpline

        mask = np.ones(m, dtype=bool)
        for c in crossings:
            d = np.abs((t - c.t + 0.5 * T) % T - 0.5 * T)
            mask &= d > window * T
        if mask.sum() < 8:
            raise ValueError("window removes almost all samples; make it smaller")
        tk = t[mask]
        uk = u_raw[mask]
        tk = np.concatenate([tk, [tk[0] + T]])
        uk = np.concatenate([uk, uk[:1]])
        sp = CubicSpline(tk, uk, bc_type="periodic")
        tt = tk[0] + ((t - tk[0]) % T)
        filled = sp(tt)
        coeffs = _shift_coeffs(_rfft_coeffs(filled, (m - 1) // 2), -0.5 * w * dt)[:K_keep + 1]
        tail = math.nan
        info["n_dropped"] = int((~mask).sum())
    # amplitude normalisation on a fine grid of the filtered series
    sf = 2 * np.pi * np.arange(4096) / 4096
    uf = _eval_coeffs(coeffs, sf)
    if normalize == "component":
        norm = np.abs(uf).max(axis=0)
    elif normalize == "global":
        norm = np.full(2, np.linalg.norm(uf, axis=1).max())
    else:
        norm = np.ones(2)
    norm = np.where(norm > 0, norm, 1.0)
    cn = coeffs / norm
    return Synthesis(loop, w, t, u_raw, crossings, treatment, kc, coeffs, norm, cn,
                     classic_fit(cn), tail, info)


def _shift_coeffs(c: np.ndarray, ds: float) -> np.ndarray:
    """Coefficients of ``f(s + ds)`` given those of ``f(s)`` (fields.fourier layout)."""
    out = c.copy()
    k = np.arange(1, c.shape[0])[:, None]
    ck, sk = np.cos(k * ds), np.sin(k * ds)
    a, b = c[1:, 0], c[1:, 1]
    # a cos(k(s+ds)) + b sin(k(s+ds)) = (a ck + b sk) cos ks + (b ck - a sk) sin ks
    out[1:, 0] = a * ck + b * sk
    out[1:, 1] = b * ck - a * sk
    return out
