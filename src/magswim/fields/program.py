"""Field programs ``u(t) = (Bx(t), By(t))`` [T]: small immutable, composable, vectorised in ``t``.

Examples
--------
The paper's translation input ``B0 (1, sin wt)`` at 3 mT and 1 Hz, turned by 90 degrees, and the
turn-in-place input ``R_{w_slow t} u_trans``::

    >>> from magswim.fields import classic
    >>> u = classic(b0=3e-3, omega=2 * np.pi)
    >>> u_up = u.rotated(np.pi / 2)
    >>> u_turn = u.rotating(2 * np.pi / 10)

Every program evaluates as ``u(t)`` for ``t`` of any shape and returns ``(*t.shape, 2)``. Programs
compile to term tables (:mod:`magswim.fields.kernels`) that the compiled integrators evaluate.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np

from .._validate import as_float_array, require_finite, require_range
from . import kernels as K
from .kernels import Term

__all__ = [
    "FieldProgram",
    "Term",
    "stack_tables",
    "constant",
    "harmonic",
    "classic",
    "fourier",
    "sampled",
    "switched",
    "zero",
]


class FieldProgram:
    """An immutable field program (a sum of rotated, scaled, windowed terms).

    Build programs with the module's constructors (:func:`constant`, :func:`classic`,
    :func:`sampled`, ...) and combine them with ``+``, ``*`` (by a number), :meth:`rotated`,
    :meth:`rotating`, :meth:`shifted`, :meth:`windowed` and :func:`switched`.
    """

    __slots__ = ("_terms", "_tab_t", "_tab_b", "_label")
    _terms: np.ndarray
    _tab_t: np.ndarray
    _tab_b: np.ndarray
    _label: str

    def __init__(self, terms: np.ndarray, tab_t: np.ndarray, tab_b: np.ndarray, label: str = ""):
        terms = np.array(terms, dtype=float).reshape(-1, K.TERM_WIDTH)
        tab_t = np.array(tab_t, dtype=float).reshape(-1)
        tab_b = np.array(tab_b, dtype=float).reshape(-1, 2)
        for arr in (terms, tab_t, tab_b):
            arr.setflags(write=False)
        object.__setattr__(self, "_terms", terms)
        object.__setattr__(self, "_tab_t", tab_t)
        object.__setattr__(self, "_tab_b", tab_b)
        object.__setattr__(self, "_label", label)

    def __setattr__(self, name, value):
        raise AttributeError("FieldProgram is immutable")

    # ------------------------------------------------------------------ data
    @property
    def terms(self) -> np.ndarray:
        """Term table ``(K, TERM_WIDTH)`` (read-only), columns named by :class:`Term`."""
        return self._terms

    @property
    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """Shared sample tables ``(t (M,), B (M, 2))`` of sampled terms."""
        return self._tab_t, self._tab_b

    @property
    def label(self) -> str:
        return self._label or f"FieldProgram({len(self._terms)} terms)"

    def __repr__(self) -> str:
        per = self.period
        return f"<{self.label}; period={per:.6g} s>" if per else f"<{self.label}>"

    # ------------------------------------------------------------------ evaluation
    def __call__(self, t) -> np.ndarray:
        """Field at times ``t`` [s] (any shape); returns ``(*t.shape, 2)`` [T]."""
        tt = as_float_array("t", t)
        require_finite("t", tt)
        flat = np.ascontiguousarray(tt.reshape(-1))
        out = np.empty((flat.size, 2))
        K.eval_field_many(self._terms, self._tab_t, self._tab_b, flat, out)
        return out.reshape(*tt.shape, 2)

    # ------------------------------------------------------------------ algebra
    def __add__(self, other: FieldProgram) -> FieldProgram:
        if not isinstance(other, FieldProgram):
            return NotImplemented
        o = other._terms.copy()
        o[:, Term.OFFSET] += len(self._tab_t)
        return FieldProgram(
            np.concatenate([self._terms, o]),
            np.concatenate([self._tab_t, other._tab_t]),
            np.concatenate([self._tab_b, other._tab_b]),
            f"{self.label} + {other.label}",
        )

    def __mul__(self, factor: float) -> FieldProgram:
        f = float(require_range("factor", factor))
        terms = self._terms.copy()
        terms[:, Term.SCALE] *= f
        return FieldProgram(terms, self._tab_t, self._tab_b, f"{f:g} * ({self.label})")

    __rmul__ = __mul__

    def __neg__(self) -> FieldProgram:
        return self * -1.0

    def __sub__(self, other: FieldProgram) -> FieldProgram:
        return self + (-other)

    def rotated(self, angle: float) -> FieldProgram:
        """The field turned by a fixed angle [rad]: ``R_angle u(t)``."""
        a = float(require_range("angle", angle))
        terms = self._terms.copy()
        terms[:, Term.ALPHA0] += a
        return FieldProgram(terms, self._tab_t, self._tab_b, f"R({a:.4g}) {self.label}")

    def rotating(self, rate: float, angle0: float = 0.0) -> FieldProgram:
        """The field turned by a time-varying angle: ``R_{angle0 + rate t} u(t)`` (rate [rad/s])."""
        r = float(require_range("rate", rate))
        a0 = float(require_range("angle0", angle0))
        terms = self._terms.copy()
        terms[:, Term.ALPHA0] += a0
        terms[:, Term.ALPHA_RATE] += r
        return FieldProgram(terms, self._tab_t, self._tab_b, f"R({a0:.4g}+{r:.4g}t) {self.label}")

    def shifted(self, delay: float) -> FieldProgram:
        """The same program delayed by ``delay`` [s]: ``u(t - delay)``."""
        d = float(require_range("delay", delay))
        terms = self._terms.copy()
        terms[:, _WINDOW] += d
        # rotation angle alpha0 + rate (t - d)
        terms[:, Term.ALPHA0] -= terms[:, Term.ALPHA_RATE] * d
        # harmonic: A cos(w(t-d)) + C sin(w(t-d)) = A' cos(wt) + C' sin(wt)
        w = terms[:, Term.OMEGA]
        cd, sd = np.cos(w * d), np.sin(w * d)
        A = terms[:, _A].copy()
        C = terms[:, _C].copy()
        harm = terms[:, Term.KIND] == K.KIND_HARMONIC
        terms[np.ix_(harm, _A)] = (A * cd[:, None] - C * sd[:, None])[harm]
        terms[np.ix_(harm, _C)] = (A * sd[:, None] + C * cd[:, None])[harm]
        terms[~harm, Term.T_SHIFT] += d
        return FieldProgram(terms, self._tab_t, self._tab_b, f"{self.label} delayed {d:g} s")

    def windowed(self, t_start: float = -math.inf, t_end: float = math.inf) -> FieldProgram:
        """The program switched on for ``t_start <= t < t_end`` only (zero outside)."""
        t0 = float(t_start)
        t1 = float(t_end)
        if not (t0 < t1) or math.isnan(t0) or math.isnan(t1):
            raise ValueError(f"window must satisfy t_start < t_end, got [{t0}, {t1})")
        terms = self._terms.copy()
        terms[:, Term.T_START] = np.maximum(terms[:, Term.T_START], t0)
        terms[:, Term.T_END] = np.minimum(terms[:, Term.T_END], t1)
        return FieldProgram(terms, self._tab_t, self._tab_b, self.label)

    # ------------------------------------------------------------------ structure
    def switch_times(self, t0: float = -math.inf, t1: float = math.inf) -> np.ndarray:
        """Times in ``(t0, t1)`` [s] where a term switches on or off: the program's
        discontinuities in time, sorted (the integrators stop on them). ``(P,)`` float."""
        b = self._terms[:, _WINDOW].ravel()
        b = b[np.isfinite(b) & (b > t0) & (b < t1)]
        return np.unique(b)

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Alias of :meth:`switch_times`."""
        return self.switch_times(t0, t1)

    @property
    def max_frequency(self) -> float:
        """The largest angular frequency in the program [rad/s] (0 for a constant field): per
        term, the harmonic's ``omega`` (for a periodic sampled term the table's fundamental
        ``2 pi / span``) plus the term's rotation rate ``|alpha_rate|`` (a rotation
        ``R(rate t)`` shifts the frequencies by ``+- rate``); the maximum over the terms. The
        higher harmonics of a sampled waveform are not counted."""
        best = 0.0
        for row in self._terms:
            kind = int(row[Term.KIND])
            w = 0.0
            if kind == K.KIND_HARMONIC and np.any(row[_AC] != 0):
                w = abs(row[Term.OMEGA])
            elif kind == K.KIND_SAMPLED_PERIODIC:
                w = 2 * np.pi / self._span(row)
            best = max(best, w + abs(row[Term.ALPHA_RATE]))
        return float(best)

    @property
    def amplitude_bound(self) -> float:
        """An upper bound of ``|u(t)|`` over all times [T]: the sum over the terms of
        ``|scale|`` times the term's own bound (``|A| + |C| + |D|`` for a harmonic, the largest
        ``|B|`` among its samples for a sampled term); rotations and windows do not raise it."""
        total = 0.0
        for row in self._terms:
            if int(row[Term.KIND]) == K.KIND_HARMONIC:
                amp = sum(float(np.hypot(*row[cols])) for cols in (_A, _C, _D))
            else:
                off, ln = int(row[Term.OFFSET]), int(row[Term.LENGTH])
                samples = self._tab_b[off:off + ln]
                amp = float(np.hypot(samples[:, 0], samples[:, 1]).max()) if ln else 0.0
            total += abs(row[Term.SCALE]) * amp
        return float(total)

    def _span(self, row: np.ndarray) -> float:
        off, ln = int(row[Term.OFFSET]), int(row[Term.LENGTH])
        return float(self._tab_t[off + ln - 1] - self._tab_t[off])

    @property
    def frequencies(self) -> list[float] | None:
        """Angular frequencies [rad/s] present, or None if the program is not quasi-periodic
        (windowed or non-periodic sampled terms)."""
        ws = []
        for row in self._terms:
            if np.isfinite(row[Term.T_START]) or np.isfinite(row[Term.T_END]):
                return None
            kind = int(row[Term.KIND])
            if kind == K.KIND_SAMPLED:
                off, ln = int(row[Term.OFFSET]), int(row[Term.LENGTH])
                if ln > 1 and np.ptp(self._tab_b[off:off + ln], axis=0).max() > 0:
                    return None
            elif kind == K.KIND_SAMPLED_PERIODIC:
                ws.append(2 * np.pi / self._span(row))
            elif row[Term.OMEGA] != 0 and np.any(row[_AC] != 0):
                ws.append(abs(row[Term.OMEGA]))
            if row[Term.ALPHA_RATE] != 0:
                ws.append(abs(row[Term.ALPHA_RATE]))
        return ws

    @property
    def period(self) -> float | None:
        """Fundamental period [s] if all frequencies are rational multiples of one, else None
        (also None for a constant field)."""
        ws = self.frequencies
        if not ws:
            return None
        wmin = min(ws)
        ratios = [Fraction(w / wmin).limit_denominator(1000) for w in ws]
        if any(abs(float(r) - w / wmin) > 1e-9 * max(1.0, w / wmin) for r, w in zip(ratios, ws,
                                                                                    strict=True)):
            return None
        den = math.lcm(*(r.denominator for r in ratios))
        nums = [int(r * den) for r in ratios]
        g = math.gcd(*nums)
        base = wmin * g / den
        return 2 * np.pi / base

    @property
    def forcing_period(self) -> float | None:
        """The period [s] of the program once its switching windows and rotations are taken
        out (None without one): ``R(w_slow t) B0 (1, sin wt)`` and a schedule of rotated
        copies of it (a rectangle's sides) have the forcing period ``2 pi / w``."""
        terms = self._terms.copy()
        terms[:, Term.T_START], terms[:, Term.T_END] = -math.inf, math.inf
        terms[:, Term.ALPHA0], terms[:, Term.ALPHA_RATE] = 0.0, 0.0
        return FieldProgram(terms, self._tab_t, self._tab_b).period

    def to_dict(self) -> dict:
        """Plain-Python description (term table and samples) for saving with results."""
        return {
            "label": self._label,
            "terms": self._terms.tolist(),
            "tab_t": self._tab_t.tolist(),
            "tab_b": self._tab_b.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> FieldProgram:
        """Inverse of :meth:`to_dict`."""
        terms = np.asarray(d["terms"], dtype=float).reshape(-1, K.TERM_WIDTH)
        return cls(terms, np.asarray(d["tab_t"], float), np.asarray(d["tab_b"], float),
                   d.get("label", ""))


# column groups of the term table
_WINDOW = [Term.T_START, Term.T_END]
_A = [Term.A_X, Term.A_Y]
_C = [Term.C_X, Term.C_Y]
_D = [Term.D_X, Term.D_Y]
_AC = _A + _C


def _row(kind: int = K.KIND_HARMONIC, scale: float = 1.0, omega: float = 0.0, offset: int = 0,
         length: int = 0, A=(0.0, 0.0), C=(0.0, 0.0), D=(0.0, 0.0)) -> np.ndarray:
    """One term, always active, unrotated: ``(TERM_WIDTH,)``."""
    r = np.zeros(K.TERM_WIDTH)
    r[Term.T_START], r[Term.T_END] = -math.inf, math.inf
    r[Term.KIND], r[Term.SCALE], r[Term.OMEGA] = kind, scale, omega
    r[Term.OFFSET], r[Term.LENGTH] = offset, length
    r[_A], r[_C], r[_D] = A, C, D
    return r


def _vec2(name: str, v) -> np.ndarray:
    arr = as_float_array(name, v)
    require_finite(name, arr)
    if arr.shape != (2,):
        raise ValueError(f"{name} must be a 2-vector (Bx, By) in tesla, got shape {arr.shape}")
    return arr


def zero() -> FieldProgram:
    """No field."""
    return FieldProgram(np.zeros((0, K.TERM_WIDTH)), *K.empty_tables(), "0")


def constant(bx: float, by: float = 0.0) -> FieldProgram:
    """A constant field ``(bx, by)`` [T]."""
    d = _vec2("field", [bx, by])
    return FieldProgram(_row(D=d)[None], *K.empty_tables(), f"const({bx:.3g}, {by:.3g}) T")


def harmonic(omega: float, cos=(0.0, 0.0), sin=(0.0, 0.0)) -> FieldProgram:
    """``cos * cos(omega t) + sin * sin(omega t)`` with 2-vector amplitudes [T], omega [rad/s]."""
    w = float(require_range("omega", omega, gt=0.0))
    return FieldProgram(
        _row(omega=w, A=_vec2("cos", cos), C=_vec2("sin", sin))[None], *K.empty_tables(),
        f"harmonic(w={w:.4g})",
    )


def classic(b0: float, omega: float, ratio: float = 1.0, phase: float = 0.0) -> FieldProgram:
    """The paper's input ``B0 (1, ratio sin(omega t + phase))`` (eq. 13 with the amplitude ``B0``).

    Parameters
    ----------
    b0 : float
        Amplitude [T] (the paper's experiments: 30 G = 3e-3 T).
    omega : float
        Angular frequency [rad/s] (the paper: 2 pi).
    ratio : float
        Oscillating over constant component (1 in the paper).
    phase : float
        Phase of the oscillation [rad].
    """
    b = float(require_range("b0", b0, gt=0.0))
    w = float(require_range("omega", omega, gt=0.0))
    r = float(require_range("ratio", ratio))
    p = float(require_range("phase", phase))
    # one harmonic row with a constant part (one term for the compiled evaluator)
    row = _row(omega=w, A=(0.0, b * r * math.sin(p)), C=(0.0, b * r * math.cos(p)), D=(b, 0.0))
    return FieldProgram(row[None], *K.empty_tables(), f"{b:.3g} T (1, {r:g} sin({w:.4g} t))")


def fourier(omega: float, coefficients) -> FieldProgram:
    """A Fourier series ``sum_k a_k cos(k w t) + b_k sin(k w t)`` (k = 0 is the mean).

    Parameters
    ----------
    omega : float
        Fundamental angular frequency [rad/s].
    coefficients : (K, 2, 2) array
        ``coefficients[k] = [[a_kx, a_ky], [b_kx, b_ky]]`` [T]; for ``k = 0`` only ``a_0`` counts.
    """
    w = float(require_range("omega", omega, gt=0.0))
    c = as_float_array("coefficients", coefficients)
    require_finite("coefficients", c)
    if c.ndim != 3 or c.shape[1:] != (2, 2) or c.shape[0] < 1:
        raise ValueError(f"coefficients must have shape (K, 2, 2) with K >= 1, got {c.shape}")
    rows = [_row(D=c[0, 0])]
    for k in range(1, c.shape[0]):
        rows.append(_row(omega=k * w, A=c[k, 0], C=c[k, 1]))
    return FieldProgram(np.array(rows), *K.empty_tables(), f"fourier(w={w:.4g}, K={c.shape[0]})")


def sampled(t, b, periodic: bool = False) -> FieldProgram:
    """A sampled waveform, linearly interpolated (held at the ends unless ``periodic``).

    Parameters
    ----------
    t : (M,) array [s], strictly increasing
    b : (M, 2) array [T]
    periodic : bool
        Repeat the samples with period ``t[-1] - t[0]`` (the last sample should equal the first).
    """
    tt = as_float_array("t", t, ndim_min=1)
    require_finite("t", tt)
    bb = as_float_array("b", b)
    require_finite("b", bb)
    if tt.ndim != 1 or tt.size < 1:
        raise ValueError(f"t must be a non-empty 1-D array of sample times, got shape {tt.shape}")
    if bb.shape != (tt.size, 2):
        raise ValueError(f"b must have shape (M, 2) = ({tt.size}, 2) to match t, got {bb.shape}")
    if tt.size > 1 and np.any(np.diff(tt) <= 0):
        i = int(np.argmax(np.diff(tt) <= 0))
        raise ValueError(f"t must be strictly increasing, got t[{i}]={tt[i]} >= t[{i+1}]={tt[i+1]}")
    if periodic and tt.size < 2:
        raise ValueError("a periodic sampled field needs at least 2 samples")
    kind = K.KIND_SAMPLED_PERIODIC if periodic else K.KIND_SAMPLED
    row = _row(kind=kind, offset=0, length=tt.size)
    label = f"sampled({tt.size} pts{', periodic' if periodic else ''})"
    return FieldProgram(row[None], tt, bb, label)


def sampled_from_csv(path: str | Path, periodic: bool = False) -> FieldProgram:
    """Read a waveform CSV with columns ``t, Bx, By`` (SI; header line optional)."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"path {str(p)!r} does not exist")
    data = np.genfromtxt(p, delimiter=",", comments="#")
    if data.ndim == 2 and np.isnan(data[0]).all():
        data = data[1:]
    if data.ndim != 2 or data.shape[1] < 3:
        raise ValueError(f"{p}: expected columns t, Bx, By; got shape {data.shape}")
    return sampled(data[:, 0], data[:, 1:3], periodic=periodic)


def switched(programs: list[FieldProgram], times) -> FieldProgram:
    """Piecewise program: ``programs[i]`` is active for ``times[i] <= t < times[i+1]``.

    ``times`` has ``len(programs) + 1`` entries (use ``-inf`` / ``inf`` for open ends), strictly
    increasing. The programs keep the global time ``t`` (as in the paper's eq. 14).
    """
    tt = as_float_array("times", times, ndim_min=1)
    if len(programs) < 1:
        raise ValueError("programs must be a non-empty list of FieldProgram")
    if tt.shape != (len(programs) + 1,):
        raise ValueError(
            f"times must have len(programs) + 1 = {len(programs) + 1} entries, got {tt.shape}"
        )
    if np.any(np.isnan(tt)) or np.any(np.diff(tt) <= 0):
        raise ValueError(f"times must be strictly increasing, got {tt.tolist()}")
    out = zero()
    for i, p in enumerate(programs):
        if not isinstance(p, FieldProgram):
            raise ValueError(f"programs[{i}] must be a FieldProgram, got {type(p).__name__}")
        out = out + p.windowed(tt[i], tt[i + 1])
    return FieldProgram(out.terms, *out.tables, f"switched({len(programs)} pieces)")


def stack_tables(programs: list[FieldProgram], batch: int):
    """Term tables of several programs stacked for the batched kernels.

    Returns ``terms (batch, K, TERM_WIDTH)`` (programs padded with never-active rows to the
    longest; one program is shared by the whole batch), and the concatenated sample tables
    ``tab_t (M,)``, ``tab_b (M, 2)`` with each program's offsets shifted. All arrays are
    writable and C-contiguous.
    """
    kmax = max(1, max(len(f.terms) for f in programs))
    terms = np.zeros((len(programs), kmax, K.TERM_WIDTH))
    terms[:, :, Term.T_START] = np.inf  # padding rows are never active
    tabs_t, tabs_b, off = [], [], 0
    for i, f in enumerate(programs):
        tt = f.terms.copy()
        tt[:, Term.OFFSET] += off
        terms[i, : len(tt)] = tt
        tabs_t.append(f.tables[0])
        tabs_b.append(f.tables[1])
        off += len(f.tables[0])
    terms = np.array(np.broadcast_to(terms, (batch, kmax, K.TERM_WIDTH)), order="C")
    tab_t = np.array(np.concatenate(tabs_t), order="C") if off else np.zeros(0)
    tab_b = np.array(np.concatenate(tabs_b), order="C") if off else np.zeros((0, 2))
    return terms, tab_t, tab_b
