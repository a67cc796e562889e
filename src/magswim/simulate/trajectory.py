"""Simulation results as data: :class:`Trajectory` and :class:`BatchTrajectory`."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._json import jsonable
from ..fields.program import FieldProgram
from ..model.kinematics import link_points, rhs
from ..model.swimmer import Swimmer

__all__ = ["Trajectory", "BatchTrajectory", "load_trajectory"]

_FORMAT = "magswim-trajectory-1"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One simulated motion.

    Attributes
    ----------
    t : (M,) array [s]
        Output times.
    q : (M, N+2) array
        States ``(x, y, theta_1..theta_N)`` [m, rad]; ``(x, y)`` is the free end of link 1.
    u : (M, 2) array [T]
        Field at the output times.
    swimmer : Swimmer
    field : FieldProgram
    info : dict
        Method, tolerances and integrator statistics.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    swimmer: Swimmer
    field: FieldProgram
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def position(self) -> np.ndarray:
        """``(M, 2)`` position of the free end of link 1 [m]."""
        return self.q[:, :2]

    @property
    def theta(self) -> np.ndarray:
        """``(M, N)`` absolute link angles [rad]."""
        return self.q[:, 2:]

    @property
    def q_dot(self) -> np.ndarray:
        """``(M, N+2)`` velocities from the swimmer's model at the output times (exact, not
        differenced; a nonlocal swimmer's from :func:`magswim.simulate.dynamics.velocity`)."""
        if not self.swimmer.is_local:
            from .dynamics import velocity

            return velocity(self.theta, self.u, self.swimmer)
        return rhs(self.theta, self.u, self.swimmer)

    def points(self) -> np.ndarray:
        """``(M, N+1, 2)`` link end points [m] (``[:, 0]`` free end of link 1, then joints)."""
        return link_points(self.q, self.swimmer.lengths)

    def centroid(self) -> np.ndarray:
        """``(M, 2)`` length-weighted centre of the chain [m]."""
        p = self.points()
        mid = 0.5 * (p[:, 1:] + p[:, :-1])
        w = self.swimmer.lengths / self.swimmer.lengths.sum()
        return np.einsum("mnk,n->mk", mid, w)

    def at(self, t) -> np.ndarray:
        """Dense output: states at arbitrary times in ``[t[0], t[-1]]`` by cubic Hermite
        interpolation between output points, using the model's exact derivatives there
        (error O(h^4) in the output spacing). Returns ``(*t.shape, N+2)``."""
        tt = np.asarray(t, dtype=float)
        if np.any(tt < self.t[0] - 1e-12) or np.any(tt > self.t[-1] + 1e-12):
            raise ValueError(
                f"t must lie in [{self.t[0]}, {self.t[-1]}], got range "
                f"[{tt.min()}, {tt.max()}]"
            )
        flat = tt.reshape(-1)
        i = np.clip(np.searchsorted(self.t, flat, side="right") - 1, 0, len(self.t) - 2)
        h = self.t[i + 1] - self.t[i]
        s = ((flat - self.t[i]) / h)[:, None]
        qd = self.q_dot
        y0, y1, d0, d1 = self.q[i], self.q[i + 1], qd[i] * h[:, None], qd[i + 1] * h[:, None]
        h00 = 2 * s**3 - 3 * s**2 + 1
        h10 = s**3 - 2 * s**2 + s
        h01 = -2 * s**3 + 3 * s**2
        h11 = s**3 - s**2
        out = h00 * y0 + h10 * d0 + h01 * y1 + h11 * d1
        return out.reshape(*tt.shape, self.q.shape[1])

    def period_indices(self, period: float | None = None) -> np.ndarray:
        """Indices of the output times that fall on ``t[0] + k T``."""
        T = period if period is not None else self.field.period
        if not T:
            raise ValueError("period must be given: the field program has no period")
        k = (self.t - self.t[0]) / T
        return np.nonzero(np.abs(k - np.round(k)) < 1e-9 * max(1.0, k.max()))[0]

    def per_period_displacement(self, period: float | None = None) -> np.ndarray:
        """``(K, 2)`` displacement of the reference point over each full period [m].

        The simulation saves the period boundaries whenever the field is periodic, so these are
        exact integrator outputs, not interpolations.
        """
        idx = self.period_indices(period)
        if len(idx) < 2:
            raise ValueError("the trajectory spans less than one full period")
        return np.diff(self.q[idx, :2], axis=0)

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t, x, y, theta_1.., Bx, By`` (SI) with a header line."""
        p = Path(path)
        n = self.swimmer.n_links
        header = ",".join(["t_s", "x_m", "y_m", *[f"theta{i + 1}_rad" for i in range(n)],
                           "Bx_T", "By_T"])
        np.savetxt(p, np.column_stack([self.t, self.q, self.u]), delimiter=",", header=header,
                   comments="", fmt="%.12g")
        return p

    def save(self, path: str | Path) -> Path:
        """Save to ``.npz`` with every parameter (swimmer, field, method) embedded as JSON."""
        p = Path(path)
        meta = {
            "format": _FORMAT,
            "swimmer": self.swimmer.to_dict(),
            "field": self.field.to_dict(),
            "info": jsonable(self.info),
        }
        np.savez_compressed(p, t=self.t, q=self.q, u=self.u, meta=np.array(json.dumps(meta)))
        return p if p.suffix == ".npz" else p.with_suffix(p.suffix + ".npz")


def load_trajectory(path: str | Path) -> Trajectory:
    """Load a :class:`Trajectory` written by :meth:`Trajectory.save`."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"path {str(p)!r} does not exist")
    with np.load(p, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if meta.get("format") != _FORMAT:
            raise ValueError(f"{p}: not a magswim trajectory (format {meta.get('format')!r})")
        return Trajectory(
            t=z["t"], q=z["q"], u=z["u"], swimmer=Swimmer.from_dict(meta["swimmer"]),
            field=FieldProgram.from_dict(meta["field"]), info=meta["info"],
        )


@dataclass(frozen=True, eq=False)
class BatchTrajectory:
    """Many motions on a shared time grid.

    Attributes
    ----------
    t : (M,) array [s]
    q : (B, M, N+2) array [m, rad]
    swimmers : Swimmer with ``batch_shape == (B,)`` (or a single swimmer shared by all)
    fields : list of FieldProgram (length 1 if shared)
    stats : (B, 4) int array - status, RHS evaluations, accepted and rejected steps (with a
        lockstep ``Dop853``, the counts of the sample's block)
    info : dict
    """

    t: np.ndarray
    q: np.ndarray
    swimmers: Swimmer
    fields: list
    stats: np.ndarray
    info: dict = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return self.q.shape[0]

    def __getitem__(self, i: int) -> Trajectory:
        sw = self.swimmers[i] if self.swimmers.batch_shape else self.swimmers
        fp = self.fields[i] if len(self.fields) > 1 else self.fields[0]
        return Trajectory(t=self.t, q=self.q[i], u=fp(self.t), swimmer=sw, field=fp,
                          info={**self.info, "stats": self.stats[i].tolist()})

    def per_period_displacement(self, period: float) -> np.ndarray:
        """``(B, K, 2)`` displacement over each period [m]; the period boundaries must be among
        the output times."""
        k = (self.t - self.t[0]) / period
        idx = np.nonzero(np.abs(k - np.round(k)) < 1e-9 * max(1.0, k.max()))[0]
        if len(idx) < 2:
            raise ValueError("the batch spans less than one full period")
        return np.diff(self.q[:, idx, :2], axis=1)
