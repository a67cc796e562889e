"""Validated run configurations (pydantic), shared by the CLI (TOML files, flags) and Python.

A TOML file for ``magswim simulate --config run.toml`` (every key optional; a ``preset`` gives the
defaults, lab units as named; ``examples/configs/run.toml`` is a commented example)::

    preset = "paper-translation"

    [swimmer]                      # either the paper form ...
    magnetoviscous = 0.1           # Mn_1, at the run's B0 and frequency unless mn_b0_mT and
    magnetization_ratio = 2.0      # c2 / c1                   mn_freq_Hz say where
    # mn_b0_mT = 3.0               # the field and frequency at which magnetoviscous is Mn_1
    # mn_freq_Hz = 1.0             # (then the magnetisation stays put when the field changes)
    # ... or an explicit chain (lab units)
    # lengths_mm = [5, 5]
    # radius_mm = 0.25
    # magnetization_A_per_m = 1.35e5
    # m_t = [1, 2]
    # m_n = [0, 0]
    # viscosity_Pa_s = 1.41
    # drag_ratio = 0.5             # overrides slender-body xi_t / xi_n
    # stiffness_uNm_per_rad = 0

    [field]
    kind = "classic"               # classic | csv
    b0_mT = 3.0
    freq_Hz = 1.0
    ratio = 1.0                    # oscillating / constant
    rotate_deg = 0.0               # fixed rotation R_alpha
    rotation_rate_deg_s = 0.0      # slow rotation R_{w_slow t} (turn in place)
    csv = ""                       # kind = "csv": columns t [s], Bx [T], By [T]

    [run]
    periods = 10                   # forcing periods (1 / freq_Hz each); or
    # duration_s = 10.0            # the run length in seconds (not both)
    method = "dop853"              # dop853 | dopri5 | rk4 | radau5 | scipy:DOP853 | scipy:RK45 |
                                   # scipy:Radau | scipy:BDF | scipy:LSODA (METHOD_NAMES)
    rtol = 1e-10
    atol = 1e-12
    points_per_period = 200        # output points per forcing period

Every number must be finite. With the paper form of the swimmer, ``magnetoviscous`` fixes the
dimensionless group ``Mn_1`` at the field and frequency given by ``mn_b0_mT``/``mn_freq_Hz``, or
by default at the run's own: then a different ``b0_mT`` or ``freq_Hz`` changes the
magnetisation (not ``Mn_1``), and :meth:`SimulationConfig.warnings` says so.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .fields.program import FieldProgram, classic, sampled_from_csv
from .model.swimmer import Swimmer
from .presets import PAPER, get_preset, paper_swimmer

if TYPE_CHECKING:
    from pydantic_core import ErrorDetails

__all__ = ["SwimmerConfig", "FieldConfig", "RunConfig", "SimulationConfig", "ResolvedRun",
           "load_config", "forcing_period"]

_PAPER_FREQ_HZ = PAPER.omega / (2 * math.pi)

# What the [swimmer] paper-form keys and the [field] keys start from for each preset: a dict of
# defaults, or None where the preset's swimmer (or field) cannot be described by those keys (the
# keys are then refused rather than silently replacing it). Presets not listed here: the plain
# defaults of SwimmerConfig and FieldConfig.
_PRESET_DEFAULTS: dict[str, tuple[dict | None, dict | None]] = {
    "paper-translation": ({}, {}),
    "paper-equal": ({"magnetization_ratio": 1.0}, {}),
    "paper-turn": ({}, {"rotation_rate_deg_s": math.degrees(PAPER.omega
                                                          * PAPER.omega_slow_factor)}),
    "paper-rectangle": ({}, None),
    "elastic-chain": (None, {"b0_mT": 5.0, "freq_Hz": 2.0}),
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class SwimmerConfig(_Strict):
    """Swimmer section: the paper form (``magnetoviscous``, ``magnetization_ratio``) or an
    explicit chain in lab units."""

    magnetoviscous: float | None = Field(None, gt=0, description="Mn_1 (paper form)")
    magnetization_ratio: float | None = Field(None, ge=0, description="c2/c1 (paper form)")
    mn_b0_mT: float | None = Field(None, gt=0, le=1000,
                                   description="field amplitude at which magnetoviscous holds")
    mn_freq_Hz: float | None = Field(None, gt=0, le=1e4,
                                     description="frequency at which magnetoviscous holds")
    lengths_mm: list[float] | None = Field(None, min_length=2)
    radius_mm: float | list[float] | None = None
    magnetization_A_per_m: float | None = Field(None, ge=0)
    m_t: list[float] | None = None
    m_n: float | list[float] = 0.0
    viscosity_Pa_s: float = Field(1.41, gt=0)
    drag_ratio: float | None = Field(None, gt=0)
    stiffness_uNm_per_rad: float | list[float] = 0.0
    hydrodynamics: Literal["rft", "sbt"] = Field(
        "rft", description="rft: resistive force theory; sbt: nonlocal slender body")
    wall_gap_mm: float | None = Field(None, gt=0, description="a wall this far below the "
                                      "centreline plane (either model)")
    cargo_radius_mm: float | None = Field(None, gt=0, le=100, description="a spherical cargo "
                                          "of this radius at one end (either model)")
    cargo_end: Literal["tail", "head"] = Field(
        "tail", description="the cargo beyond the last link (tail) or before the first (head)")

    def with_hydrodynamics(self, sw: Swimmer, default_radius: float | None) -> Swimmer:
        """``sw`` with the section's hydrodynamic model (:mod:`magswim.hydro`): unchanged for
        ``rft`` without a wall; ``sbt`` a :class:`magswim.hydro.SlenderBody` swimmer; ``rft``
        with a wall the wall-corrected RFT coefficients. Needs the links' radius: ``radius_mm``
        or ``default_radius`` [m] (the paper's swimmer's). ``cargo_radius_mm`` adds a
        :class:`magswim.hydro.Cargo` at ``cargo_end`` in the section's fluid (and wall)."""
        cargo = None
        if self.cargo_radius_mm is not None:
            from .hydro import Cargo

            cargo = Cargo(self.cargo_radius_mm * 1e-3, float(self.viscosity_Pa_s),
                          self.cargo_end)
        if self.hydrodynamics == "rft" and self.wall_gap_mm is None:
            return sw if cargo is None else sw.replace(cargo=cargo)
        from .hydro import RFT, SlenderBody, Wall

        if self.radius_mm is not None:
            radius = np.asarray(self.radius_mm, dtype=float) * 1e-3
        elif default_radius is not None:
            radius = np.asarray(default_radius, dtype=float)
        else:
            raise ValueError("swimmer.radius_mm is needed with swimmer.hydrodynamics = "
                             f"{self.hydrodynamics!r} or swimmer.wall_gap_mm (the models take "
                             "the links' radius)")
        wall = Wall(self.wall_gap_mm * 1e-3) if self.wall_gap_mm is not None else None
        mu = float(self.viscosity_Pa_s)
        model: SlenderBody | RFT
        if self.hydrodynamics == "sbt":
            r = float(radius) if radius.ndim == 0 else tuple(radius.tolist())
            model = SlenderBody(mu, r, wall=wall)
        else:
            model = RFT.from_slender_body(mu, sw.lengths / radius, wall=wall, radius=radius)
        return Swimmer(lengths=sw.lengths, volumes=sw.volumes, magnetization=sw.magnetization,
                       m_t=sw.m_t, m_n=sw.m_n, stiffness=sw.stiffness,
                       rest_angles=sw.rest_angles, hydrodynamics=model, cargo=cargo)

    @model_validator(mode="after")
    def _check(self):
        explicit = self.lengths_mm is not None
        if explicit:
            missing = [k for k in ("radius_mm", "magnetization_A_per_m", "m_t")
                       if getattr(self, k) is None]
            if missing:
                raise ValueError(f"an explicit swimmer needs {missing} as well as lengths_mm")
            if len(self.m_t) != len(self.lengths_mm):
                raise ValueError(
                    f"m_t must have one entry per link ({len(self.lengths_mm)}), "
                    f"got {len(self.m_t)}"
                )
            paper_keys = [k for k in ("magnetoviscous", "magnetization_ratio", "mn_b0_mT",
                                      "mn_freq_Hz") if getattr(self, k) is not None]
            if paper_keys:
                raise ValueError(f"{paper_keys} belong to the paper form of the swimmer; an "
                                 f"explicit chain (lengths_mm) is given by its magnetisation")
        return self

    @property
    def paper_form(self) -> bool:
        """Whether the keys describe the paper's two-link swimmer by its groups."""
        return self.lengths_mm is None and (
            self.magnetoviscous is not None or self.magnetization_ratio is not None
            or self.mn_b0_mT is not None or self.mn_freq_Hz is not None)

    def mn_reference(self, b0: float, omega: float) -> tuple[float, float]:
        """``(B0 [T], omega [rad/s])`` at which ``magnetoviscous`` is Mn_1: ``mn_b0_mT`` and
        ``mn_freq_Hz`` where given, else the run's ``b0`` and ``omega``."""
        b = self.mn_b0_mT * 1e-3 if self.mn_b0_mT is not None else b0
        w = 2 * math.pi * self.mn_freq_Hz if self.mn_freq_Hz is not None else omega
        return b, w

    def build(self, b0: float, omega: float, base: Swimmer | None,
              defaults: dict | None = None) -> Swimmer:
        """The swimmer under a forcing ``(b0 [T], omega [rad/s])``.

        ``base`` (a preset's swimmer) is returned when no swimmer key is set; ``defaults``
        fills the paper-form keys left unset (a preset's ``magnetization_ratio``, say).
        """
        if self.lengths_mm is not None:
            return Swimmer.from_lab_units(
                self.lengths_mm, self.radius_mm, self.magnetization_A_per_m, self.m_t, self.m_n,
                viscosity_Pa_s=self.viscosity_Pa_s, drag_ratio=self.drag_ratio,
                stiffness_uNm_per_rad=self.stiffness_uNm_per_rad,
            )
        if self.paper_form or base is None:
            d = defaults or {}
            mn = self.magnetoviscous if self.magnetoviscous is not None else d.get(
                "magnetoviscous", PAPER.magnetoviscous)
            ratio = self.magnetization_ratio if self.magnetization_ratio is not None else \
                d.get("magnetization_ratio", PAPER.magnetization_ratio)
            b_ref, w_ref = self.mn_reference(b0, omega)
            return paper_swimmer(
                magnetoviscous=mn, magnetization_ratio=ratio, m_n=self.m_n,
                drag_ratio=self.drag_ratio or PAPER.drag_ratio, b0=b_ref, omega=w_ref,
            )
        return base


class FieldConfig(_Strict):
    """Field section (lab units)."""

    kind: Literal["classic", "csv"] = "classic"
    b0_mT: float = Field(PAPER.b0 * 1e3, gt=0, le=1000)
    freq_Hz: float = Field(_PAPER_FREQ_HZ, gt=0, le=1e4)
    ratio: float = Field(1.0, ge=0)
    rotate_deg: float = 0.0
    rotation_rate_deg_s: float = 0.0
    csv: str = ""

    @property
    def b0(self) -> float:
        return self.b0_mT * 1e-3

    @property
    def omega(self) -> float:
        return 2 * math.pi * self.freq_Hz

    def build(self) -> FieldProgram:
        if self.kind == "csv":
            if not self.csv:
                raise ValueError("field.csv must name a file when field.kind = 'csv'")
            prog = sampled_from_csv(self.csv)
        else:
            prog = classic(self.b0, self.omega, ratio=self.ratio)
        if self.rotate_deg:
            prog = prog.rotated(math.radians(self.rotate_deg))
        if self.rotation_rate_deg_s:
            prog = prog.rotating(math.radians(self.rotation_rate_deg_s))
        return prog


class RunConfig(_Strict):
    """Run section: the length in forcing periods (``periods``) or in seconds
    (``duration_s``), not both; neither: the preset's own length, else 10 periods."""

    periods: float | None = Field(None, gt=0, le=1e6)
    duration_s: float | None = Field(None, gt=0, le=1e7)
    method: str = "dop853"
    rtol: float = Field(1e-10, gt=0, lt=1)
    atol: float = Field(1e-12, gt=0)
    points_per_period: int = Field(200, ge=2, le=100000)

    @field_validator("method")
    @classmethod
    def _method_name(cls, v: str) -> str:
        # the integrators' one registry of names (magswim.simulate.METHOD_NAMES)
        from .simulate.methods import canonical_method_name

        return canonical_method_name(v)

    @model_validator(mode="after")
    def _one_length(self):
        if self.periods is not None and self.duration_s is not None:
            raise ValueError(f"give run.periods ({self.periods:g}) or run.duration_s "
                             f"({self.duration_s:g} s), not both")
        return self


def forcing_period(prog: FieldProgram) -> float | None:
    """The forcing period of a field program.

    Its period once slow rotations (turn in place) and switching windows (a rectangle's sides)
    are taken out: ``R(w_slow t) B0 (1, sin wt)`` has the forcing period ``2 pi / w``, not the
    rotation's ``2 pi / w_slow``.

    Parameters
    ----------
    prog : FieldProgram

    Returns
    -------
    float or None
        The period [s]; None for a field without one (a constant, a non-periodic table).
    """
    return prog.forcing_period


@dataclass(frozen=True)
class ResolvedRun:
    """Everything :func:`magswim.simulate.simulate` needs for a configuration, and the numbers
    the CLI reports (see :meth:`SimulationConfig.resolve_run`)."""

    swimmer: Swimmer
    field: FieldProgram
    t_span: tuple[float, float]
    q0: np.ndarray
    method: Any
    forcing_period: float | None
    periods: float | None
    save_at: np.ndarray
    field_config: FieldConfig
    warnings: list[str] = dataclasses.field(default_factory=list)


class SimulationConfig(_Strict):
    """A whole ``magswim simulate`` run."""

    preset: str | None = None
    swimmer: SwimmerConfig = SwimmerConfig()
    field: FieldConfig = FieldConfig()
    run: RunConfig = RunConfig()

    def resolve(self):
        """Build ``(swimmer, field, t_span, q0, method)``; raises ValueError on bad values."""
        r = self.resolve_run()
        return r.swimmer, r.field, r.t_span, r.q0, r.method

    def resolve_run(self, names: dict[str, str] | None = None) -> ResolvedRun:
        """Build the run: swimmer, field, time span (``periods`` forcing periods, or
        ``duration_s``), output times (``points_per_period`` per forcing period, the period
        boundaries among them), method and warnings.

        ``names`` maps dotted keys to the names used in warnings (``{"field.b0_mT": "--b0-mt"}``).

        Raises
        ------
        ValueError
            Unknown preset, keys the preset cannot take, a field without a forcing period
            while ``run.periods`` counts them.
        """
        from .simulate.methods import method_from_name

        nm = names or {}
        sc = None
        sw_defaults: dict | None = {}
        fld_defaults: dict | None = {}
        if self.preset is not None:
            sc = get_preset(self.preset)
            sw_defaults, fld_defaults = _PRESET_DEFAULTS.get(self.preset, ({}, {}))
        field_keys = self.field.model_fields_set
        if sc is not None and not field_keys:
            prog = sc.field
            fld = FieldConfig(**(fld_defaults or {}))
        else:
            if sc is not None and fld_defaults is None:
                keys = ", ".join(nm.get(f"field.{k}", f"field.{k}") for k in sorted(field_keys))
                raise ValueError(f"preset {self.preset!r} has a switched field program that "
                                 f"cannot be changed by {keys} (use 'magswim plan rectangle' "
                                 f"for other rectangles)")
            fld = FieldConfig.model_validate({**(fld_defaults or {}),
                                              **self.field.model_dump(include=field_keys)})
            prog = fld.build()
        s = self.swimmer
        if sc is not None and sw_defaults is None and s.paper_form:
            given = [k for k in ("magnetoviscous", "magnetization_ratio", "mn_b0_mT",
                                 "mn_freq_Hz") if getattr(s, k) is not None]
            raise ValueError(
                f"{', '.join(nm.get(f'swimmer.{k}', f'swimmer.{k}') for k in given)}: the "
                f"paper form describes the paper's two-link swimmer, but preset "
                f"{self.preset!r} has {sc.swimmer.n_links} links; give an explicit chain "
                f"(swimmer.lengths_mm, ...)")
        base = sc.swimmer if sc is not None else None
        sw = s.build(fld.b0, fld.omega, base, sw_defaults)
        paperish = s.lengths_mm is None and (self.preset is None or
                                            self.preset.startswith("paper"))
        sw = s.with_hydrodynamics(sw, PAPER.link_radius if paperish else None)
        warnings = []
        if s.lengths_mm is None and (s.paper_form or base is None):
            w = _magnetization_warning(s, fld, nm, sw_defaults or {})
            if w:
                warnings.append(w)
        T = forcing_period(prog)
        r = self.run
        if r.duration_s is not None:
            t1 = float(r.duration_s)
            periods = t1 / T if T else None
        else:
            if T is None:
                raise ValueError(
                    f"{nm.get('run.periods', 'run.periods')} counts forcing periods, but this "
                    f"field has none: give the run length in seconds "
                    f"({nm.get('run.duration_s', 'run.duration_s')})")
            if r.periods is not None:
                periods = float(r.periods)
            elif sc is not None and (fs := forcing_period(sc.field)):
                periods = round((sc.t_span[1] - sc.t_span[0]) / fs, 9)
            else:
                periods = 10.0
            t1 = periods * T
        t_span = (0.0, float(t1))
        q0 = np.array(sc.q0, dtype=float) if (sc is not None and sw is base) else \
            np.zeros(sw.n_state)
        step = (T if T else t1 / 10.0) / r.points_per_period
        method = method_from_name(r.method, rtol=r.rtol, atol=r.atol, dt=step / 4)
        return ResolvedRun(sw, prog, t_span, q0, method, T, periods,
                           output_times(t_span, step), fld, warnings)

    def warnings(self, names: dict[str, str] | None = None) -> list[str]:
        """Warnings about this configuration (one line each), e.g. a magneto-viscous number
        held fixed while the field or frequency changes the magnetisation."""
        return self.resolve_run(names).warnings


def _magnetization_warning(s: SwimmerConfig, fld: FieldConfig, nm: dict,
                           defaults: dict) -> str | None:
    """The warning for a paper-form swimmer whose Mn_1 is held at a run field that differs
    from the paper's 3 mT, 1 Hz (None when the magnetisation is the paper form's own)."""
    if s.mn_b0_mT is not None or s.mn_freq_Hz is not None:
        return None
    factor = (fld.freq_Hz / _PAPER_FREQ_HZ) / (fld.b0_mT / (PAPER.b0 * 1e3))
    if abs(factor - 1.0) < 1e-9:
        return None
    mn = s.magnetoviscous if s.magnetoviscous is not None else defaults.get(
        "magnetoviscous", PAPER.magnetoviscous)
    key = nm.get("swimmer.magnetoviscous", "swimmer.magnetoviscous")
    what = f"{key} = {mn:g}" if s.magnetoviscous is not None else f"Mn_1 = {mn:g} (the default)"
    return (f"{what} is held at this run's {fld.b0_mT:g} mT, {fld.freq_Hz:g} Hz, so the "
            f"magnetisation is {factor:.4g}x that of the same swimmer at "
            f"{PAPER.b0 * 1e3:g} mT, {_PAPER_FREQ_HZ:g} Hz; to keep the magnetisation and let "
            f"Mn_1 follow the field, set swimmer.mn_b0_mT = {PAPER.b0 * 1e3:g} and "
            f"swimmer.mn_freq_Hz = {_PAPER_FREQ_HZ:g}")


def output_times(t_span: tuple[float, float], step: float) -> np.ndarray:
    """Output times ``t0, t0 + step, ...`` up to ``t1``, which is included.

    Parameters
    ----------
    t_span : (t0, t1) [s]
    step : float [s]
        With ``step = T / n`` the forcing-period boundaries ``t0 + k T`` are among the times.

    Returns
    -------
    numpy.ndarray
        Increasing times [s].
    """
    t0, t1 = float(t_span[0]), float(t_span[1])
    n = int(math.floor((t1 - t0) / step + 1e-9))
    t = t0 + np.arange(n + 1) * step
    if t1 - t[-1] > 1e-9 * step:
        return np.append(t, t1)
    t[-1] = t1
    return t


def read_toml(path: str | Path | None, what: str = "config") -> dict:
    """Parse a TOML file (``{}`` for None); ValueError naming the file if missing or invalid."""
    if path is None:
        return {}
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{what} {str(p)!r} does not exist")
    if not p.is_file():
        raise ValueError(f"{what} {str(p)!r} is not a file")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{what} {str(p)!r} is not valid TOML: {exc}") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{what} {str(p)!r} cannot be read: {exc}") from exc


def apply_overrides(data: dict, overrides: dict) -> dict:
    """Set dotted overrides (``section__key=value``; None values are skipped) into ``data``."""
    for key, value in overrides.items():
        if value is None:
            continue
        *parents, last = key.split("__")
        d = data
        for part in parents:
            d = d.setdefault(part, {})
        d[last] = value
    return data


def _show(value: Any) -> str:
    """A value for a message: numbers as Python prints them (no ``np.float64(...)``)."""
    if isinstance(value, bool | str) or value is None:
        return repr(value)
    if isinstance(value, int | float | np.integer | np.floating):
        v = value.item() if isinstance(value, np.generic) else value
        return repr(v)
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _fmt_bound(v: float) -> str:
    text = f"{v:g}"
    return text.replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def range_text(gt: float | None = None, ge: float | None = None, lt: float | None = None,
               le: float | None = None, unit: str = "") -> str:
    """The allowed range of a number as text for error messages.

    Parameters
    ----------
    gt, ge, lt, le : float, optional
        Bounds ``>``, ``>=``, ``<``, ``<=`` (None: absent).
    unit : str
        Appended to the bounds.

    Returns
    -------
    str
        ``'in (0, 1000] mT'``, ``'> 0 and finite'``, ``'finite'``, ...
    """
    u = f" {unit}" if unit else ""
    # the bound named in each else branch is not None there (one of the pair is given)
    lo = (f"({_fmt_bound(gt)}" if gt is not None else f"[{_fmt_bound(cast(float, ge))}") \
        if (gt is not None or ge is not None) else None
    hi = (f"{_fmt_bound(lt)})" if lt is not None else f"{_fmt_bound(cast(float, le))}]") \
        if (lt is not None or le is not None) else None
    if lo and hi:
        return f"in {lo}, {hi}{u}"
    if lo:
        return (f"> {_fmt_bound(gt)}" if gt is not None
                else f">= {_fmt_bound(cast(float, ge))}") + u + " and finite"
    if hi:
        return (f"< {_fmt_bound(lt)}" if lt is not None
                else f"<= {_fmt_bound(cast(float, le))}") + u + " and finite"
    return "finite" + (f" ({unit})" if unit else "")


def _field_info(model: type[BaseModel], loc: tuple):
    """The pydantic FieldInfo at ``loc`` (sections, then the key; list indices skipped)."""
    info = None
    m: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(m, "model_fields", None)
        if not fields or part not in fields:
            return None
        info = fields[part]
        ann = info.annotation
        m = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    return info


_RANGE_ERRORS = {"finite_number", "greater_than", "greater_than_equal", "less_than",
                 "less_than_equal"}


def _describe_error(model: type[BaseModel], e: ErrorDetails, names: dict[str, str]) -> str:
    loc = tuple(e["loc"])
    key = ".".join(str(x) for x in loc if not isinstance(x, int))
    idx = "".join(f"[{x}]" for x in loc if isinstance(x, int))
    shown = names.get(key, key) + idx
    kind = e.get("type", "")
    if kind in _RANGE_ERRORS:
        info = _field_info(model, loc)
        bounds: dict[str, Any] = {"gt": None, "ge": None, "lt": None, "le": None}
        for meta in getattr(info, "metadata", []) or []:
            for b in bounds:
                if getattr(meta, b, None) is not None:
                    bounds[b] = getattr(meta, b)
        return f"{shown} must be {range_text(**bounds)}, got {_show(e.get('input'))}"
    if kind == "extra_forbidden":
        parent = _field_info(model, loc[:-1]) if len(loc) > 1 else None
        sub = parent.annotation if parent is not None else model
        allowed = sorted(getattr(sub, "model_fields", {}) or {})
        return f"unknown key {shown}" + (f" (allowed: {', '.join(allowed)})" if allowed else "")
    if kind == "value_error":
        msg = str(e.get("ctx", {}).get("error", e.get("msg", "")))
        return f"{shown}: {msg}" if shown else msg
    return f"{shown}: {e['msg']} (got {_show(e.get('input'))})"


def validate(model: type[BaseModel], data: dict, what: str = "configuration",
             names: dict[str, str] | None = None):
    """``model.model_validate(data)`` with one ValueError listing every offending key, value and
    rule.

    Parameters
    ----------
    model : pydantic model class
    data : dict
    what : str
        Named in the message (``"invalid configuration: ..."``).
    names : dict, optional
        Dotted keys to the names shown instead (command-line flags: ``{"field.b0_mT":
        "--b0-mt"}``).

    Returns
    -------
    model instance

    Raises
    ------
    ValueError
        ``"invalid configuration: field.b0_mT must be in (0, 1000], got nan; ..."``.
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        msgs = [_describe_error(model, e, names or {}) for e in exc.errors()]
        raise ValueError(f"invalid {what}: " + "; ".join(msgs)) from None


def load_config(path: str | Path | None = None, *, names: dict[str, str] | None = None,
                **overrides) -> SimulationConfig:
    """Read a TOML file (optional) and apply dotted overrides such as ``field__b0_mT=5``.

    An override of the run length (``run__periods`` or ``run__duration_s``) replaces the other
    one from the file. ``names`` maps dotted keys to the names used in messages (the CLI passes
    its flags, ``{"field.b0_mT": "--b0-mt"}``).

    Raises
    ------
    ValueError
        With the offending key, value and the rule it broke.
    """
    data = read_toml(path, "config")
    run = data.get("run")
    if isinstance(run, dict):
        if overrides.get("run__duration_s") is not None and overrides.get("run__periods") is None:
            run.pop("periods", None)
        if overrides.get("run__periods") is not None and \
                overrides.get("run__duration_s") is None:
            run.pop("duration_s", None)
    data = apply_overrides(data, overrides)
    return validate(SimulationConfig, data, "configuration", names)
