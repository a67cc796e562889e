"""Basins of attraction of the stroboscopic map over initial orientations, and phase portraits.

A grid of initial orientations ``theta(t0)`` is integrated for ``periods`` periods in one
:func:`magswim.simulate.simulate_batch` call. Each end point is reduced modulo ``2 pi`` and
clustered on the torus; every cluster is refined by Newton's method (:func:`floquet`) into a
periodic orbit, and each initial condition gets

* ``label``: the index of the orbit it reaches (-2: the integration failed, e.g. a nonlocal
  swimmer folding beyond its model's range; -1: the stroboscopic step had not settled,
  e.g. a start on the stable manifold of a saddle, or a non-1:1 response);
* ``lift``: the whole turns ``k`` it picked up on the way, beyond the orbit's own winding
  (``theta_end = theta* + 2 pi (winding * periods + lift)``): for the paper's field a link
  started at ``+-pi`` has to turn by about ``pi`` one way or the other to align with the field's
  constant part, which is the ``lift`` of +-1/2 turn rounded to the side it went.

This is the paper's figure "Limit cycles in (theta1, theta2) from different initial orientations"
(section IV-E) made quantitative.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_float_array, require_finite, require_int, require_range
from ..fields.program import FieldProgram
from ..model.swimmer import Swimmer
from ..simulate import Dop853, simulate_batch
from ._pack import broadcast_swimmer, field_period, pack, wrap_angle
from .floquet import FloquetResult, _run, floquet

__all__ = ["BasinResult", "Portrait", "basins", "phase_portrait", "torus_distance"]

TWO_PI = 2.0 * np.pi


def _batch_of(swimmer: Swimmer, batch: int) -> Swimmer:
    """The swimmer for a batch of ``batch`` starts: repeated for the compiled RFT kernels, or
    itself when it goes the model's way (a nonlocal model, a cargo; ``simulate_batch`` then runs
    the starts one after another)."""
    if isinstance(swimmer, Swimmer) and not swimmer.is_local:
        return swimmer
    return broadcast_swimmer(swimmer, batch)


def torus_distance(a, b) -> np.ndarray:
    """Max-norm distance between angle vectors on the torus ``(R / 2 pi Z)^N``; shapes broadcast
    over ``(..., N)``."""
    d = wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    return np.max(np.abs(d), axis=-1)


@dataclass(frozen=True, eq=False)
class BasinResult:
    """Where each initial orientation ends up.

    Attributes
    ----------
    axes : tuple of two (n,) arrays [rad]
        Grid of ``theta_1(t0)`` and ``theta_2(t0)`` (further links start at ``others``).
    theta0 : (n1, n2, N) array [rad]
    label : (n1, n2) int array
        Index into ``orbits``, -1 for an unsettled start, -2 for a failed one.
    lift : (n1, n2, N) int array
        Turns picked up (module docstring); 0 where ``label == -1``.
    final : (n1, n2, N) array [rad]
        Unwrapped angles after ``periods`` periods.
    step : (n1, n2) array [rad]
        ``|S(theta) - theta - 2 pi k|_inf`` over the last period (convergence indicator).
    orbits : list of FloquetResult
    periods : int
    t0 : float [s]
    """

    axes: tuple
    theta0: np.ndarray
    label: np.ndarray
    lift: np.ndarray
    final: np.ndarray
    step: np.ndarray
    orbits: list
    periods: int
    t0: float
    info: dict = field(default_factory=dict)

    def fraction(self, label: int = 0) -> float:
        """Share of the grid that reaches orbit ``label`` (-1: unsettled)."""
        return float(np.mean(self.label == label))

    def to_dict(self) -> dict:
        return {
            "axes": [np.asarray(a).tolist() for a in self.axes],
            "label": self.label.tolist(),
            "lift": self.lift.tolist(),
            "step": self.step.tolist(),
            "orbits": [o.to_dict() for o in self.orbits],
            "fractions": {int(k): self.fraction(int(k)) for k in np.unique(self.label)},
            "periods": int(self.periods),
            "t0": float(self.t0),
            "info": dict(self.info),
        }


def basins(
    swimmer: Swimmer,
    field: FieldProgram,
    *,
    n: int | tuple[int, int] = 41,
    limits=((-np.pi, np.pi), (-np.pi, np.pi)),
    others=0.0,
    periods: int = 40,
    t0: float = 0.0,
    settle_tol: float = 1e-3,
    cluster_tol: float = 1e-2,
    rtol: float = 1e-7,
    atol: float = 1e-9,
) -> BasinResult:
    """Map a grid of initial orientations to the periodic orbit each reaches.

    Parameters
    ----------
    swimmer : Swimmer
        One swimmer (N >= 2 links).
    field : FieldProgram
        A periodic field.
    n : int or (n1, n2)
        Grid points per axis (the axes include both limits).
    limits : ((lo1, hi1), (lo2, hi2)) [rad]
        Ranges of ``theta_1(t0)`` and ``theta_2(t0)`` (default ``[-pi, pi]^2``).
    others : float or (N-2,) [rad]
        Initial angles of links 3..N.
    periods : int
        Periods integrated.
    t0 : float [s]
        Start (section) time.
    settle_tol : float [rad]
        A start counts as settled when the last stroboscopic step is below this.
    cluster_tol : float [rad]
        End points closer than this on the torus belong to the same orbit.
    rtol, atol : float
        Tolerances of the batch integration.

    Returns
    -------
    BasinResult
    """
    if not isinstance(swimmer, Swimmer) or swimmer.batch_shape:
        raise ValueError("swimmer must be a single Swimmer (batch_shape ())")
    T = field_period(field)
    require_int("periods", periods, ge=2)
    nn = (n, n) if isinstance(n, int | np.integer) else tuple(n)
    if len(nn) != 2:
        raise ValueError(f"n must be an int or a pair of ints, got {n!r}")
    for axis, v in enumerate(nn):
        require_int(f"n[{axis}]", int(v) if isinstance(v, int | np.integer) else v, ge=2)
    lim = as_float_array("limits", limits)
    require_finite("limits", lim)
    if lim.shape != (2, 2) or np.any(lim[:, 1] <= lim[:, 0]):
        raise ValueError(f"limits must be ((lo1, hi1), (lo2, hi2)) with lo < hi, got "
                         f"{lim.tolist()}")
    require_range("settle_tol", settle_tol, gt=0.0)
    require_range("cluster_tol", cluster_tol, gt=0.0)
    N = swimmer.n_links
    a1 = np.linspace(lim[0, 0], lim[0, 1], int(nn[0]))
    a2 = np.linspace(lim[1, 0], lim[1, 1], int(nn[1]))
    g1, g2 = np.meshgrid(a1, a2, indexing="ij")
    th0 = np.zeros((*g1.shape, N))
    th0[..., 0] = g1
    th0[..., 1] = g2
    if N > 2:
        th0[..., 2:] = np.broadcast_to(as_float_array("others", others), (N - 2,))
    flat = th0.reshape(-1, N)
    B = flat.shape[0]
    q0 = np.zeros((B, N + 2))
    q0[:, 2:] = flat
    sw = _batch_of(swimmer, B)
    save = t0 + T * np.array([0.0, periods - 1, periods])
    # a start that leaves its model's range (a nonlocal swimmer folding, label -2) is marked
    traj = simulate_batch(sw, field, (t0, t0 + periods * T), q0,
                          method=Dop853(rtol=rtol, atol=atol), save_at=save,
                          on_failure="nan")
    q = traj.q
    ti = np.searchsorted(traj.t, save)
    last, prev = q[:, ti[2], 2:], q[:, ti[1], 2:]
    inc = last - prev
    k_orbit = np.round(inc / TWO_PI)
    step = np.max(np.abs(inc - TWO_PI * k_orbit), axis=1)
    settled = step < settle_tol
    # cluster the settled end points on the torus; refine each cluster with Newton
    orbits: list[FloquetResult] = []
    label = np.full(B, -1, dtype=np.int64)
    reps: list[np.ndarray] = []
    for i in np.nonzero(settled)[0]:
        if reps:
            d = torus_distance(np.array(reps), last[i])
            j = int(np.argmin(d))
            if d[j] < cluster_tol:
                label[i] = j
                continue
        reps.append(last[i].copy())
        label[i] = len(reps) - 1
    final_labels = np.full(B, -1, dtype=np.int64)
    final_labels[np.any(np.isnan(last), axis=1)] = -2
    for j, rep in enumerate(reps):
        members = np.nonzero(label == j)[0]
        r = floquet(swimmer, field, wrap_angle(rep), t0=t0, transient_periods=0,
                    winding=k_orbit[members[0]])
        # merge clusters that refine to the same orbit
        same = [m for m, o in enumerate(orbits)
                if torus_distance(o.theta, r.theta) < 1e-6 and np.array_equal(o.winding,
                                                                                 r.winding)]
        if same:
            final_labels[members] = same[0]
        else:
            orbits.append(r)
            final_labels[members] = len(orbits) - 1
    lift = np.zeros((B, N), dtype=np.int64)
    ok = final_labels >= 0
    if np.any(ok):
        star = np.array([o.theta for o in orbits])[final_labels[ok]]
        wind = np.array([o.winding for o in orbits])[final_labels[ok]]
        lift[ok] = np.round((last[ok] - star - TWO_PI * wind * periods) / TWO_PI).astype(np.int64)
    shape = g1.shape
    return BasinResult(
        axes=(a1, a2), theta0=th0, label=final_labels.reshape(shape),
        lift=lift.reshape(*shape, N), final=last.reshape(*shape, N),
        step=step.reshape(shape), orbits=orbits, periods=int(periods), t0=float(t0),
        info={"rtol": rtol, "atol": atol, "wall_s": traj.info.get("wall_s")},
    )


@dataclass(frozen=True, eq=False)
class Portrait:
    """Trajectories in orientation space converging on a periodic orbit.

    Attributes
    ----------
    t : (M,) array [s]
    theta : (K, M, N) array [rad]
        K trajectories (unwrapped).
    theta0 : (K, N) array [rad]
    orbit : FloquetResult
    orbit_t : (P,) array [s] and orbit_theta : (P, N) array [rad]
        One period of the orbit, sampled.
    """

    t: np.ndarray
    theta: np.ndarray
    theta0: np.ndarray
    orbit: FloquetResult
    orbit_t: np.ndarray
    orbit_theta: np.ndarray

    def to_dict(self) -> dict:
        return {"t": self.t.tolist(), "theta": self.theta.tolist(),
                "theta0": self.theta0.tolist(), "orbit": self.orbit.to_dict(),
                "orbit_t": self.orbit_t.tolist(), "orbit_theta": self.orbit_theta.tolist()}


def phase_portrait(
    swimmer: Swimmer,
    field: FieldProgram,
    theta0=None,
    *,
    periods: int = 8,
    points_per_period: int = 100,
    t0: float = 0.0,
) -> Portrait:
    """Trajectories from several initial orientations and the orbit they converge on.

    Parameters
    ----------
    theta0 : (K, N) array [rad], optional
        Starts (default: 12 points on a circle of radius 2.5 rad around the origin, as in the
        paper's figure). A start whose integration fails (a nonlocal swimmer folding beyond
        its model's range) has NaN angles.
    periods : int
        Periods integrated.
    points_per_period : int
        Output resolution.
    """
    if not isinstance(swimmer, Swimmer) or swimmer.batch_shape:
        raise ValueError("swimmer must be a single Swimmer (batch_shape ())")
    T = field_period(field)
    require_int("periods", periods, ge=1)
    require_int("points_per_period", points_per_period, ge=4)
    N = swimmer.n_links
    if theta0 is None:
        ang = np.linspace(0, TWO_PI, 12, endpoint=False)
        th = np.zeros((12, N))
        th[:, 0] = 2.5 * np.cos(ang)
        th[:, 1] = 2.5 * np.sin(ang)
    else:
        th = as_float_array("theta0", theta0, ndim_min=2)
        require_finite("theta0", th)
        if th.shape[-1] != N:
            raise ValueError(f"theta0 must be (K, {N}), got {th.shape}")
    K = th.shape[0]
    q0 = np.zeros((K, N + 2))
    q0[:, 2:] = th
    # a start that fails (a nonlocal swimmer folding beyond its model's range) is NaN
    traj = simulate_batch(_batch_of(swimmer, K), field, (t0, t0 + periods * T), q0,
                          method=Dop853(rtol=1e-9, atol=1e-11),
                          points_per_period=points_per_period, on_failure="nan")
    orb = floquet(swimmer, field, t0=t0)
    ts = t0 + np.linspace(0.0, T, points_per_period + 1)
    q1 = np.zeros((1, N + 2))
    q1[0, 2:] = orb.theta
    if swimmer.is_local:
        one = _run(pack(swimmer, field), q1, ts[None, :], 1e-10, 1e-12)[0]
    else:  # the model's way
        one = simulate_batch(swimmer, field, (ts[0], ts[-1]), q1[0], save_at=ts,
                             method=Dop853(rtol=1e-10, atol=1e-12)).q[0]
    return Portrait(traj.t, traj.q[:, :, 2:], th, orb, ts, one[:, 2:])
