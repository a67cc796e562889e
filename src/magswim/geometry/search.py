"""Loop search: the elliptical (optionally Fourier-perturbed) loop that swims farthest along a
wanted direction per cycle, with bounded field.

Problem (``d`` the wanted unit direction, ``d_perp`` its normal)::

    maximise    D(p) . d        D(p) = oint_{gamma_p} J dtheta    (displacement per cycle)
    subject to  D(p) . d_perp = 0
                |u(t)| <= u_max  on the loop, u = H^{-1} theta_d_dot at frequency omega
                the loop does not meet the singular set of H (where |u| is unbounded)

over ``p = (c_1, c_2, a, b, tilt, alpha_2, beta_2, ...)``, ``theta(s) = c + a cos s e_1(tilt) +
b sin s e_2(tilt) + sum_{k>=2} alpha_k cos ks + beta_k sin ks``. The gradient of the objective
and of the equality constraint is exact, from the curl (first variation of a line integral) ::

    dD/dp_i = oint curl J(theta(s)) (dtheta/dp_i x theta'(s)) ds

The field bound is imposed at the quadrature points (its gradient uses ``dH/dtheta`` by central
differences), then the best start is polished with four times as many points; the distance from
the singular set enters as one smooth aggregate constraint.
Several random starts are run with :func:`scipy.optimize.minimize` (SLSQP).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from .._validate import require_int, require_range
from ..model.kinematics import H_matrix
from ..model.swimmer import Swimmer
from .connection import J_and_curl
from .control import moment_determinant
from .loops import Loop

__all__ = ["search_loops", "LoopSearchResult", "parse_direction", "reference_field"]


def reference_field(swimmer: Swimmer, omega: float, magnetoviscous: float = 0.1) -> float:
    """The field amplitude ``B0`` [T] at which link 1 has magneto-viscous number
    ``Mn_1 = |mu_1| B0 / (xi_n1 L_1^3 omega)`` (default 0.1, the paper's swimmer at 3 mT)."""
    if not isinstance(swimmer, Swimmer) or swimmer.batch_shape:
        raise ValueError("reference_field needs a single Swimmer")
    w = float(require_range("omega", omega, gt=0.0))
    mn = float(require_range("magnetoviscous", magnetoviscous, gt=0.0))
    mu1 = math.hypot(float(swimmer.moments_t[0]), float(swimmer.moments_n[0]))
    if mu1 == 0:
        raise ValueError("link 1 has no magnetic moment: give the field amplitude explicitly")
    return mn * float(swimmer.xi_n[0]) * float(swimmer.lengths[0]) ** 3 * w / mu1


_NAMED_DIRECTIONS = {"x": (1.0, 0.0), "+x": (1.0, 0.0), "-x": (-1.0, 0.0), "y": (0.0, 1.0),
                     "+y": (0.0, 1.0), "-y": (0.0, -1.0)}
_ANGLE_UNITS = (("degrees", math.pi / 180), ("degree", math.pi / 180), ("deg", math.pi / 180),
                ("\u00b0", math.pi / 180), ("radians", 1.0), ("rad", 1.0))


def _unit_vector(name: str, a: float) -> np.ndarray:
    if not math.isfinite(a):
        raise ValueError(f"{name} angle must be finite, got {a}")
    return np.array([math.cos(a), math.sin(a)])


def _parse_direction_text(text: str, name: str, unitless: str) -> np.ndarray:
    key = text.strip().lower()
    if key in _NAMED_DIRECTIONS:
        return np.array(_NAMED_DIRECTIONS[key])
    forms = (f"{name} must be x, y, -x, -y, an angle with its unit (30deg, 0.5rad) or a "
             f"vector dx,dy; got {text!r}")
    if "," in key:
        parts = [p.strip() for p in key.strip("()[] ").split(",")]
        try:
            vec = np.array([float(p) for p in parts])
        except ValueError:
            raise ValueError(forms) from None
        if vec.shape != (2,) or not np.all(np.isfinite(vec)) or not np.any(vec):
            raise ValueError(f"{name} vector must be two finite numbers, not both zero; got "
                             f"{text!r}")
        return vec / np.linalg.norm(vec)
    for unit, scale in _ANGLE_UNITS:
        if key.endswith(unit):
            try:
                return _unit_vector(name, float(key[: -len(unit)]) * scale)
            except ValueError as exc:
                if "finite" in str(exc):
                    raise
                raise ValueError(forms) from None
    try:
        a = float(key)
    except ValueError:
        raise ValueError(forms) from None
    if not math.isfinite(a):
        raise ValueError(f"{name} angle must be finite, got {text!r}")
    if unitless != "rad":
        raise ValueError(f"{name} {text!r} has no unit: write {text.strip()}deg for degrees "
                         f"or {text.strip()}rad for radians")
    return _unit_vector(name, a)


def parse_direction(direction, *, unitless: str = "rad", name: str = "direction") -> np.ndarray:
    """A unit 2-vector from a name, an angle or a vector.

    Parameters
    ----------
    direction : str, float or (2,) array-like
        ``"x"``, ``"+x"``, ``"-x"``, ``"y"``, ``"+y"``, ``"-y"``; an angle with its unit as text,
        ``"30deg"``, ``"30°"``, ``"0.5rad"``; a vector as text, ``"dx,dy"`` (also in brackets);
        a number, an angle [rad]; or a (2,) vector (any non-zero length).
    unitless : {"rad", "error"}
        How text holding a bare number (``"30"``) is read: as radians, like a number (the
        default), or refused with a message asking for the unit (the command line, where a
        bare 30 is easily meant as degrees).
    name : str
        Named in error messages (``"--direction"`` on the command line).

    Returns
    -------
    numpy.ndarray
        ``(2,)`` unit vector.

    Raises
    ------
    ValueError
        Anything else: an unknown name, a non-finite angle, a zero or malformed vector.
    """
    if unitless not in ("rad", "error"):
        raise ValueError(f"unitless must be 'rad' or 'error', got {unitless!r}")
    if isinstance(direction, str):
        return _parse_direction_text(direction, name, unitless)
    arr = np.asarray(direction, dtype=float)
    if arr.ndim == 0:
        return _unit_vector(name, float(arr))
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) == 0:
        raise ValueError(f"{name} must be a non-zero finite 2-vector, got {direction!r}")
    return arr / np.linalg.norm(arr)


class _Problem:
    # set by the caller before the problem is solved
    alpha21: float
    sign: float

    def __init__(self, swimmer, d, omega, u_max, n_modes, n, margin):
        self.sw = swimmer
        self.d = d
        self.dp = np.array([-d[1], d[0]])
        self.w = omega
        self.u_max = u_max
        self.K = n_modes
        self.n = n
        self.margin = margin
        self.s = 2 * np.pi * np.arange(n) / n
        self.cs = np.cos(self.s)
        self.sn = np.sin(self.s)
        k = np.arange(2, 2 + n_modes)
        self.ck = np.cos(np.outer(self.s, k))  # (n, K)
        self.sk = np.sin(np.outer(self.s, k))
        self.kk = k
        self.L1 = float(swimmer.lengths[0])
        self.n_eval = 0
        self._cache_key = None

    @property
    def n_par(self):
        return 5 + 4 * self.K

    def curve(self, p):
        """Loop points, tangents and their parameter derivatives at the quadrature phases."""
        c = p[0:2]
        a, b, tl = p[2], p[3], p[4]
        e1 = np.array([math.cos(tl), math.sin(tl)])
        e2 = np.array([-math.sin(tl), math.cos(tl)])
        cs, sn = self.cs, self.sn
        th = c + np.outer(a * cs, e1) + np.outer(b * sn, e2)
        dth = np.outer(-a * sn, e1) + np.outer(b * cs, e2)
        # d theta / d p and d theta' / d p : (n, 2, P)
        dp = np.zeros((self.n, 2, self.n_par))
        ddp = np.zeros((self.n, 2, self.n_par))
        dp[:, 0, 0] = 1.0
        dp[:, 1, 1] = 1.0
        dp[:, :, 2] = np.outer(cs, e1)
        ddp[:, :, 2] = np.outer(-sn, e1)
        dp[:, :, 3] = np.outer(sn, e2)
        ddp[:, :, 3] = np.outer(cs, e2)
        dp[:, :, 4] = np.outer(a * cs, e2) - np.outer(b * sn, e1)
        ddp[:, :, 4] = np.outer(-a * sn, e2) - np.outer(b * cs, e1)
        if self.K:
            al = p[5:5 + 2 * self.K].reshape(self.K, 2)
            be = p[5 + 2 * self.K:].reshape(self.K, 2)
            th = th + self.ck @ al + self.sk @ be
            dck = self.sk * -self.kk
            dsk = self.ck * self.kk
            dth = dth + dck @ al + dsk @ be
            for j in range(self.K):
                for r in range(2):
                    ia = 5 + 2 * j + r
                    ib = 5 + 2 * self.K + 2 * j + r
                    dp[:, r, ia] = self.ck[:, j]
                    dp[:, r, ib] = self.sk[:, j]
                    ddp[:, r, ia] = dck[:, j]
                    ddp[:, r, ib] = dsk[:, j]
        return th, dth, dp, ddp

    def evaluate(self, p):
        """Displacement, field bound and singular-set margin with their parameter gradients.

        The displacement gradient is exact (curl J); the field's uses ``dH/dtheta`` by central
        differences of H (step 1e-6 rad).
        """
        key = p.tobytes()
        if key == self._cache_key:
            return self._cache
        self.n_eval += 1
        th, dth, dp, ddp = self.curve(p)
        Jm, cu = J_and_curl(th, self.sw)
        h = 2 * np.pi / self.n
        D = np.einsum("nij,nj->i", Jm, dth) * h
        cross = dp[:, 0, :] * dth[:, 1, None] - dp[:, 1, :] * dth[:, 0, None]  # (n, P)
        dD = np.einsum("ni,np->ip", cu, cross) * h  # (2, P)
        # field u = H^-1 w theta' and its gradient
        eps = 1e-6
        stack = np.concatenate([th[None], th[None] + [[[eps, 0.0]]], th[None] - [[[eps, 0.0]]],
                                th[None] + [[[0.0, eps]]], th[None] - [[[0.0, eps]]]])
        Hs = H_matrix(stack, self.sw)
        H0 = Hs[0]
        dH = np.stack([(Hs[1] - Hs[2]) / (2 * eps), (Hs[3] - Hs[4]) / (2 * eps)], -1)  # (n,2,2,k)
        with np.errstate(divide="ignore", invalid="ignore"):
            Hinv = np.linalg.inv(H0)
        v = self.w * dth
        u = np.einsum("nij,nj->ni", Hinv, v)
        dHdp = np.einsum("nijk,nkp->nijp", dH, dp)
        du = np.einsum("nij,njp->nip", Hinv,
                       self.w * ddp - np.einsum("njlp,nl->njp", dHdp, u))
        um2 = self.u_max**2
        g_u = 1.0 - np.sum(u * u, axis=1) / um2
        dg_u = -2.0 * np.einsum("ni,nip->np", u, du) / um2
        delta = th[:, 1] - th[:, 0] + self.alpha21
        gs = self.sign * np.sin(delta) - self.margin
        dgs = (self.sign * np.cos(delta))[:, None] * (dp[:, 1, :] - dp[:, 0, :])
        # one smooth, conservative aggregate (Kreisselmeier-Steinhauser) for the singular-set
        # margin: <= min(gs); keeps the SLSQP subproblem small
        rho = 50.0
        m0 = gs.min()
        e = np.exp(-rho * (gs - m0))
        g_s = np.array([m0 - np.log(e.sum()) / rho])
        dg_s = ((e / e.sum()) @ dgs)[None, :]
        g = np.concatenate([g_u, g_s])
        dg = np.concatenate([dg_u, dg_s])
        bad = ~np.isfinite(g)
        if np.any(bad):
            g[bad] = -1e6
            dg[bad] = 0.0
        self._cache_key = key
        self._cache = (D, dD, g, dg, u)
        return self._cache

    def objective(self, p):
        D, dD = self.evaluate(p)[:2]
        return -float(D @ self.d) / self.L1, -(self.d @ dD) / self.L1

    def eq(self, p):
        D = self.evaluate(p)[0]
        return np.array([float(D @ self.dp) / self.L1])

    def eq_jac(self, p):
        dD = self.evaluate(p)[1]
        return (self.dp @ dD)[None, :] / self.L1

    def ineq(self, p):
        return self.evaluate(p)[2]

    def ineq_jac(self, p):
        return self.evaluate(p)[3]

    def max_field(self, p):
        u = self.evaluate(p)[4]
        return float(np.max(np.linalg.norm(u, axis=1)))


@dataclass(frozen=True, eq=False)
class LoopSearchResult:
    """Best loop found by :func:`search_loops`.

    Attributes
    ----------
    loop : Loop
    direction : (2,) unit vector
    displacement : (2,) array [m]
        Per cycle (line integral of ``J``, checked by Stokes in ``info``).
    along, perpendicular : float [m]
        Components along ``direction`` and its normal.
    max_field : float [T]
        ``max |u|`` over the loop at ``omega`` (checked on 4097 phases).
    u_max : float [T]
    omega : float [rad/s]
    params : (P,) array
        ``(c_1, c_2, a, b, tilt, alpha_2.., beta_2..)``.
    starts : list of dict
        One entry per start: final objective, constraint values, success flag.
    elapsed_s : float
    """

    loop: Loop
    direction: np.ndarray
    displacement: np.ndarray
    along: float
    perpendicular: float
    max_field: float
    u_max: float
    omega: float
    params: np.ndarray
    starts: list
    elapsed_s: float
    length_scale: float
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "loop": self.loop.to_dict(), "direction": self.direction.tolist(),
            "displacement_m": self.displacement.tolist(), "along_m": self.along,
            "perpendicular_m": self.perpendicular,
            "along_over_L1": self.along / self.length_scale, "max_field_T": self.max_field,
            "u_max_T": self.u_max, "omega_rad_s": self.omega, "params": self.params.tolist(),
            "starts": self.starts, "elapsed_s": self.elapsed_s, **self.info,
        }


def search_loops(
    swimmer: Swimmer,
    direction="x",
    omega: float = 2 * math.pi,
    u_max: float | None = None,
    *,
    n_starts: int = 8,
    n_modes: int = 0,
    n_points: int = 64,
    seed: int = 0,
    max_iter: int = 200,
    margin: float = 0.05,
    max_axis: float = 1.5,
) -> LoopSearchResult:
    """Search ellipse (+ Fourier) loops maximising displacement per cycle along ``direction``.

    Parameters
    ----------
    swimmer : Swimmer (N = 2, single)
    direction : str, float or (2,) vector
        As :func:`parse_direction`: ``"x"``, ``"-y"``, ``"30deg"``, ``"1,1"``, an angle [rad].
    omega : float [rad/s]
        Cycle frequency; the field bound refers to it (``u`` scales with ``omega``).
    u_max : float [T], optional
        Bound on ``|u(t)|``; default the peak of the classic input ``B0 (1, sin wt)``,
        ``sqrt(2) B0``, with ``B0`` the field at which link 1 has the magneto-viscous number
        0.1 at ``omega`` (for the paper's swimmer at ``omega = 2 pi``: 3 mT).
    n_starts : int
        Random starts (each a feasible loop in a random band between singular lines).
    n_modes : int
        Extra harmonics ``k = 2 .. n_modes + 1`` on top of the ellipse.
    n_points : int
        Quadrature points on the loop (objective and field bound).
    seed : int
    max_iter : int
        SLSQP iterations per start.
    margin : float
        Keep ``sin`` of the moment angle difference above this (distance from the singular set).
    max_axis : float [rad]
        Upper bound on the semi-axes and the extra coefficients' reach.

    Returns
    -------
    LoopSearchResult
    """
    # scipy's SLSQP solves tiny LAPACK problems per iteration: a multi-threaded BLAS only adds
    # hand-off cost
    with threadpool_limits(limits=1, user_api="blas"):
        return _search(swimmer, direction, omega, u_max, n_starts, n_modes, n_points, seed,
                       max_iter, margin, max_axis)


def _search(swimmer, direction, omega, u_max, n_starts, n_modes, n_points, seed, max_iter,
            margin, max_axis) -> LoopSearchResult:
    if not isinstance(swimmer, Swimmer) or swimmer.n_links != 2 or swimmer.batch_shape:
        raise ValueError("search_loops needs a single two-link Swimmer")
    d = parse_direction(direction)
    w = float(require_range("omega", omega, gt=0.0))
    require_int("n_starts", n_starts, ge=1)
    require_int("n_modes", n_modes, ge=0, le=8)
    require_int("n_points", n_points, ge=16)
    require_int("max_iter", max_iter, ge=1)
    require_range("margin", margin, ge=0.0, lt=1.0)
    require_range("max_axis", max_axis, gt=0.0)
    if n_points < 4 * (n_modes + 2):
        raise ValueError(f"n_points = {n_points} is too few for n_modes = {n_modes}")
    if u_max is None:
        u_max = math.sqrt(2.0) * reference_field(swimmer, w)
    um = float(require_range("u_max", u_max, gt=0.0))
    tic = time.perf_counter()
    prob = _Problem(swimmer, d, w, um, n_modes, n_points, margin)
    mt, mn = swimmer.moments_t, swimmer.moments_n
    mag = np.hypot(mt, mn)
    al = np.arctan2(mn, mt)
    if np.any(mag == 0):
        raise ValueError("both links must be magnetised for the inversion u = H^-1 theta_dot")
    prob.alpha21 = float(al[1] - al[0])
    offset = float(al[0] - al[1])  # singular where theta_2 - theta_1 = offset (mod pi)
    rng = np.random.default_rng(seed)
    P = prob.n_par
    lo = np.full(P, -np.inf)
    hi = np.full(P, np.inf)
    lo[0:2], hi[0:2] = -math.pi, 3 * math.pi
    lo[2], hi[2] = 0.01, max_axis
    lo[3], hi[3] = -max_axis, max_axis
    lo[4], hi[4] = -2 * math.pi, 2 * math.pi
    lo[5:], hi[5:] = -0.5 * max_axis, 0.5 * max_axis
    # bounds as linear inequality rows: scipy's SLSQP is much slower with many constraints
    # *and* bounds than with the bounds folded into the constraints
    eye = np.eye(P)
    box_fun = lambda p: np.concatenate([p - lo, hi - p])  # noqa: E731
    box_jac = np.concatenate([eye, -eye])
    starts = []
    best = None
    for i in range(n_starts):
        # a random band between singular lines and a small loop in its middle
        c1 = rng.uniform(0, 2 * math.pi)
        band = rng.integers(0, 2)
        c2 = c1 + offset + (band + 0.5) * math.pi + rng.uniform(-0.3, 0.3)
        p0 = np.zeros(P)
        p0[0:2] = (c1, c2 % (2 * math.pi))
        p0[2] = rng.uniform(0.1, 0.4)
        p0[3] = rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.3)
        p0[4] = rng.uniform(-math.pi, math.pi)
        prob.sign = 1.0 if moment_determinant(p0[0:2], swimmer) >= 0 else -1.0
        for _ in range(30):  # shrink until feasible
            if np.all(prob.ineq(p0) >= 0):
                break
            p0[2:4] *= 0.7
            p0[5:] *= 0.7
        # rotation covariance, D(theta + beta (1, 1)) = R(beta) D(theta): turn the start so that
        # it already swims along d (the field bound and the singular set are invariant)
        D0 = prob.evaluate(p0)[0]
        beta = math.atan2(d[1], d[0]) - math.atan2(D0[1], D0[0])
        p0[0:2] += beta
        p0[0:2] = p0[0:2] % (2 * math.pi)  # curl J and the singular set are 2 pi periodic
        cons = [
            {"type": "eq", "fun": prob.eq, "jac": prob.eq_jac},
            {"type": "ineq", "fun": prob.ineq, "jac": prob.ineq_jac},
            {"type": "ineq", "fun": box_fun, "jac": lambda p: box_jac},
        ]
        res = minimize(lambda p: prob.objective(p), p0, jac=True, method="SLSQP",
                       constraints=cons, options={"maxiter": max_iter, "ftol": 1e-12})
        p = res.x
        D = prob.evaluate(p)[0]
        g = prob.ineq(p)
        feasible = bool(np.min(g) >= -1e-7 and abs(prob.eq(p)[0]) <= 1e-7 * max(
            1.0, abs(float(D @ d)) / prob.L1))
        entry = {"start": i, "along_over_L1": float(D @ d) / prob.L1,
                 "perp_over_L1": float(D @ prob.dp) / prob.L1, "feasible": feasible,
                 "success": bool(res.success), "n_iter": int(res.nit),
                 "min_ineq": float(np.min(g)), "params": p.tolist()}
        starts.append(entry)
        if feasible and (best is None or float(D @ d) > best[0]):
            best = (float(D @ d), p.copy(), prob.sign)
    if best is None:
        raise RuntimeError(
            f"no feasible loop found in {n_starts} starts (u_max = {um:.3g} T may be too small); "
            f"start summaries: {starts}"
        )
    # polish: the field bound was imposed at n_points phases only; re-solve from the best point
    # with four times as many (the bound then holds between them to ~1e-4 relative)
    p = best[1]
    fine = _Problem(swimmer, d, w, um, n_modes, 4 * n_points, margin)
    fine.alpha21, fine.sign = prob.alpha21, best[2]
    res = minimize(lambda q: fine.objective(q), p, jac=True, method="SLSQP",
                   constraints=[{"type": "eq", "fun": fine.eq, "jac": fine.eq_jac},
                                {"type": "ineq", "fun": fine.ineq, "jac": fine.ineq_jac},
                                {"type": "ineq", "fun": box_fun, "jac": lambda q: box_jac}],
                   options={"maxiter": max_iter, "ftol": 1e-12})
    polished = bool(np.min(fine.ineq(res.x)) >= -1e-9 and abs(fine.eq(res.x)[0]) <= 1e-9)
    if polished:
        p = res.x
    loop = _params_to_loop(p, n_modes, label=f"search {np.round(d, 4).tolist()}")
    from .control import loop_control
    from .displacement import line_integral, stokes_integral

    Dl = line_integral(loop, swimmer, n=256)
    Ds = stokes_integral(loop, swimmer, n=256)
    tt = np.linspace(0.0, 2 * math.pi / w, 4097)
    umax_fine = float(np.max(np.linalg.norm(loop_control(loop, swimmer, w, tt), axis=1)))
    elapsed = time.perf_counter() - tic
    return LoopSearchResult(
        loop, d, Dl, float(Dl @ d), float(Dl @ prob.dp), umax_fine, um, w, p, starts,
        elapsed, prob.L1,
        {"stokes_m": Ds.tolist(), "n_evaluations": prob.n_eval + fine.n_eval,
         "polished": polished, "max_field_at_constraint_points_T": fine.max_field(p)},
    )


def _params_to_loop(p: np.ndarray, n_modes: int, label: str = "") -> Loop:
    c = p[0:2]
    a, b, tl = p[2], p[3], p[4]
    e1 = np.array([math.cos(tl), math.sin(tl)])
    e2 = np.array([-math.sin(tl), math.cos(tl)])
    cos_c = np.zeros((1 + n_modes, 2))
    sin_c = np.zeros((1 + n_modes, 2))
    cos_c[0] = a * e1
    sin_c[0] = b * e2
    if n_modes:
        cos_c[1:] = p[5:5 + 2 * n_modes].reshape(n_modes, 2)
        sin_c[1:] = p[5 + 2 * n_modes:].reshape(n_modes, 2)
    return Loop(c, cos_c, sin_c, label)
