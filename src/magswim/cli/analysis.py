"""The analysis commands on the paper's swimmer: ``stability`` (periodic orbit, Floquet
multipliers, scans), ``continue`` (pseudo-arclength continuation of the orbit), ``basins``
(basins of attraction, limit cycles), ``response`` (against frequency or amplitude) and
``selectivity`` (fields that move one swimmer and hold another)."""

from __future__ import annotations

import math
from typing import Any

import click

from .boundary import CONTEXT, _Command
from .checks import _integer, _number
from .options import (
    _B0_RANGE,
    _FREQ_RANGE,
    _mn_warning,
    _paper_setup,
    _paper_swimmer_opts,
    _with_model,
)
from .outputs import _Outputs, _savefig, _write_json
from .running import _work


@click.command("stability", cls=_Command, context_settings=CONTEXT)
@_paper_swimmer_opts
@click.option("--scan", type=click.Choice(["none", "mn", "ratio", "freq"]), default="none",
              show_default=True, help="Also scan the multipliers along a parameter.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/stability", show_default=True)
def stability_cmd(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm, scan,
                  out_dir) -> None:
    """Periodic orbit (fixed point of the stroboscopic map), Floquet multipliers and the
    harmonics of each link; with the paper's defaults, the fit to the red loop and the
    comparison with the paper's multipliers (stability.json; with --scan PARAM also
    scan_PARAM.png)."""
    import numpy as np

    from .. import analysis
    from ..plotting.analysis import plot_stability_scan

    sw, u = _paper_setup(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm)
    outs = _Outputs(out_dir)

    def family(mns, ratios):
        # the paper's swimmer at each (Mn_1, c2/c1) with the model and cargo, in SI at the
        # command's field (a model has its own scales: no dimensionless batch for it)
        from ..presets import paper_swimmer

        w = 2 * math.pi * freq_Hz
        a_s, r_s = np.broadcast_arrays(np.asarray(mns, float), np.asarray(ratios, float))
        return [_with_model(paper_swimmer(magnetoviscous=float(a), magnetization_ratio=float(r),
                                          b0=b0_mT * 1e-3, omega=w),
                            hydro, wall_gap_mm, cargo_radius_mm)
                for a, r in zip(a_s, r_s, strict=True)]

    def compute(progress):
        data = {"floquet": analysis.floquet(sw, u).to_dict()}
        if (mn, ratio, b0_mT, freq_Hz) == (0.1, 2.0, 3.0, 1.0) and sw.is_local:
            data["paper"] = analysis.compare_with_paper()
        sc = None
        if scan == "mn" and sw.is_local:
            sc = analysis.scan_magnetoviscous(np.geomspace(0.02, 2.0, 25),
                                              magnetization_ratio=ratio)
        elif scan == "mn":
            sc = analysis.stability_scan("magnetoviscous", np.geomspace(0.02, 2.0, 25),
                                         lambda v: (family(v, ratio), u), units="-")
        elif scan == "ratio" and sw.is_local:
            sc = analysis.scan_magnetization_ratio(np.linspace(0.0, 4.0, 25), magnetoviscous=mn)
        elif scan == "ratio":
            sc = analysis.stability_scan("magnetization_ratio", np.linspace(0.0, 4.0, 25),
                                         lambda v: (family(mn, v), u), units="-")
        elif scan == "freq":
            sc = analysis.scan_frequency(sw, 2 * np.pi * np.geomspace(0.1, 10, 25),
                                         b0=b0_mT * 1e-3)
        if sc is not None:
            data["scan"] = sc.to_dict()
        return data, sc

    data, sc = _work(compute, "stability")
    with outs:
        if sc is not None:
            _savefig(plot_stability_scan(sc, logx=scan != "ratio"), outs.path(f"scan_{scan}.png"))
        _write_json(outs.path("stability.json"), data)
    fd = data["floquet"]
    mus = ", ".join(f"{m:.4g}" for m in fd["multipliers_abs"])
    click.echo(f"|Floquet multipliers| = {mus} ({fd['classification']}); wrote "
               f"{', '.join(outs.names)} to {outs.dir}")


def _branch_end(br, parameter: str, units: str, points: int, lo: float, hi: float) -> str:
    """Why the continuation stopped, in the command's terms (none of these is a failure)."""
    last = f"{parameter} = {br.values[-1]:.6g}{' ' + units if units != '-' else ''}"
    msg = br.message
    if msg.startswith("reached max_points"):
        return f"stopped after --points {points} at {last}"
    if "left bounds" in msg:
        return f"reached the end of [--lo, --hi] = [{lo:g}, {hi:g}] at {last}"
    if msg.startswith("corrector failed"):
        return (f"the branch ends at {last}: no next point converged down to the smallest "
                f"step ({msg.split('ds_min', 1)[-1].strip(' =')})")
    return msg


@click.command("continue", cls=_Command, context_settings=CONTEXT)
@click.option("--parameter", type=click.Choice(["mn", "freq"]), default="mn", show_default=True,
              help="mn: Mn_1 of the dimensionless swimmer (unit field and frequency); freq: the "
                   "forcing frequency [Hz] of the paper's SI swimmer.")
@click.option("--field", "field_kind", type=click.Choice(["rotating", "classic"]),
              default="rotating", show_default=True,
              help="Rotating (cos wt, sin wt) or the paper's (1, sin wt), times B0.")
@click.option("--ratio", type=float, default=1.0, show_default=True,
              help="Magnetisation ratio c2/c1.")
@click.option("--mn", "mn_ref", type=float, default=0.1, show_default=True,
              help="With --parameter freq: Mn_1 of the SI swimmer at B0 and 1 Hz.")
@click.option("--b0-mt", "b0_mT", type=float, default=3.0, show_default=True,
              help="With --parameter freq: field amplitude B0 [mT].")
@click.option("--start", type=float, default=None,
              help="Where the branch starts, on a stable orbit [default: Mn_1 = 0.6, or 0.1 Hz].")
@click.option("--lo", type=float, default=None,
              help="Stop below this [default: 0.05, or 0.01 Hz].")
@click.option("--hi", type=float, default=None, help="Stop above this [default: 2, or 10 Hz].")
@click.option("--points", type=int, default=40, show_default=True,
              help="Branch points at most (2 to 10000).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/continue", show_default=True)
def continue_cmd(parameter, field_kind, ratio, mn_ref, b0_mT, start, lo, hi, points,
                 out_dir) -> None:
    """Follow a periodic orbit along Mn_1 or the frequency by pseudo-arclength continuation,
    through folds (step-out) and on along the unstable branch (branch.png, branch.json). The
    branch starts towards the step-out: down in Mn_1, up in frequency. Python API:
    magswim.analysis.continue_orbit."""
    from .. import analysis
    from ..fields import classic, harmonic
    from ..model import Swimmer
    from ..plotting.analysis import plot_branch
    from ..presets import paper_swimmer

    _number("--ratio", ratio, ge=0)
    _integer("--points", points, 2, 10000)
    d_start, d_lo, d_hi = (0.6, 0.05, 2.0) if parameter == "mn" else (0.1, 0.01, 10.0)
    start = d_start if start is None else start
    lo = d_lo if lo is None else lo
    hi = d_hi if hi is None else hi
    freq_bounds: dict[str, Any] = {"le": 1e4, "unit": "Hz"} if parameter == "freq" else {}
    for name, v in (("--start", start), ("--lo", lo), ("--hi", hi)):
        _number(name, v, gt=0, **freq_bounds)
    if not 0 < lo <= start <= hi:
        raise ValueError(f"--lo, --start, --hi: need 0 < lo <= start <= hi, got lo={lo:g}, "
                         f"start={start:g}, hi={hi:g}")

    def field(b0, w):
        if field_kind == "rotating":
            return harmonic(w, cos=(b0, 0.0), sin=(0.0, b0))
        return classic(b0, w)

    if parameter == "mn":
        u = field(1.0, 1.0)

        def make(mn):
            return Swimmer.from_groups(magnetoviscous_t=[mn, ratio * mn], drag_ratio=0.5), u

        name, units, direction = "Mn_1", "-", -1
    else:
        _number("--mn", mn_ref, gt=0)
        _number("--b0-mt", b0_mT, **_B0_RANGE)
        _mn_warning(mn_ref, b0_mT, 1.0, freq_flag="a frequency of")
        b0 = b0_mT * 1e-3
        sw = paper_swimmer(magnetoviscous=mn_ref, magnetization_ratio=ratio, b0=b0,
                           omega=2 * math.pi)

        def make(f_hz):
            return sw, field(b0, 2 * math.pi * f_hz)

        name, units, direction = "frequency", "Hz", +1
    outs = _Outputs(out_dir)
    br = _work(lambda progress: analysis.continue_orbit(
        make, start, parameter=name, units=units, bounds=(lo, hi), direction=direction,
        max_points=points, progress=progress), "continuation", kind="count", unit="points")
    with outs:
        _savefig(plot_branch(br), outs.path("branch.png"))
        _write_json(outs.path("branch.json"), br.to_dict())
    folds = ", ".join(f"{f.value:.6g}" for f in br.folds) or "none"
    unit = f" {units}" if units != "-" else ""
    click.echo(f"{len(br)} points, folds at {name} = {folds}{unit}; "
               f"{_branch_end(br, name, units, points, lo, hi)}")
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@click.command("basins", cls=_Command, context_settings=CONTEXT)
@_paper_swimmer_opts
@click.option("--n", "n", type=int, default=21, show_default=True,
              help="Initial orientations per axis over [-pi, pi]^2 (2 to 400).")
@click.option("--periods", type=int, default=40, show_default=True,
              help="Forcing periods simulated from each start (2 to 100000).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/basins", show_default=True)
def basins_cmd(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm, n, periods,
               out_dir) -> None:
    """Basins of attraction and the limit-cycle figure (basins.png, limit_cycles.png,
    basins.json)."""
    from .. import analysis
    from ..plotting.analysis import plot_basins, plot_limit_cycles
    from ..presets import PAPER

    _integer("--n", n, 2, 400)
    _integer("--periods", periods, 2, 100000)
    sw, u = _paper_setup(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm)
    outs = _Outputs(out_dir)
    res, portrait = _work(lambda p: (analysis.basins(sw, u, n=n, periods=periods),
                                     analysis.phase_portrait(sw, u)), "basins")
    with outs:
        _savefig(plot_basins(res), outs.path("basins.png"))
        _savefig(plot_limit_cycles(portrait, paper_loop=PAPER.red_loop),
                 outs.path("limit_cycles.png"))
        _write_json(outs.path("basins.json"), res.to_dict())
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@click.command("response", cls=_Command, context_settings=CONTEXT)
@_paper_swimmer_opts
@click.option("--kind", type=click.Choice(["frequency", "amplitude"]), default="frequency",
              show_default=True)
@click.option("--min", "vmin", type=float, default=None,
              help="Lowest Hz (or mT) [default: 0.1 Hz, or 0.5 mT].")
@click.option("--max", "vmax", type=float, default=None,
              help="Highest Hz (or mT) [default: 10 Hz, or 30 mT].")
@click.option("--n", "n", type=int, default=30, show_default=True,
              help="Values, log-spaced (3 to 10000).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/response", show_default=True)
def response_cmd(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm, kind, vmin,
                 vmax, n, out_dir) -> None:
    """Per-cycle displacement and mean speed against frequency or amplitude; the best value and
    the step-out (response_KIND.png, response_KIND.json)."""
    import numpy as np

    from ..design import amplitude_response, frequency_response
    from ..plotting.analysis import plot_response

    sw, _ = _paper_setup(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm)
    rng = _FREQ_RANGE if kind == "frequency" else _B0_RANGE
    lo = vmin if vmin is not None else (0.1 if kind == "frequency" else 0.5)
    hi = vmax if vmax is not None else (10.0 if kind == "frequency" else 30.0)
    _number("--min", lo, **rng)
    _number("--max", hi, **rng)
    _integer("--n", n, 3, 10000)
    if not lo < hi:
        raise ValueError(f"--min and --max: need 0 < min < max, got min={lo:g}, max={hi:g}")
    vals = np.geomspace(lo, hi, n)
    outs = _Outputs(out_dir)
    if kind == "frequency":
        curve = _work(lambda p: frequency_response(sw, 2 * np.pi * vals, b0=b0_mT * 1e-3),
                      "frequency response")
    else:
        curve = _work(lambda p: amplitude_response(sw, vals * 1e-3, omega=2 * np.pi * freq_Hz),
                      "amplitude response")
    with outs:
        _savefig(plot_response(curve), outs.path(f"response_{kind}.png"))
        _write_json(outs.path(f"response_{kind}.json"), curve.to_dict())
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@click.command("selectivity", cls=_Command, context_settings=CONTEXT)
@click.option("--mn-a", type=float, default=0.1, show_default=True,
              help="Mn_1 of swimmer A at 3 mT, 1 Hz.")
@click.option("--mn-b", type=float, default=0.4, show_default=True,
              help="Mn_1 of swimmer B at 3 mT, 1 Hz.")
@click.option("--n", "n", type=int, default=12, show_default=True,
              help="Grid per axis (3 to 400).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/selectivity", show_default=True)
def selectivity_cmd(mn_a, mn_b, n, out_dir) -> None:
    """Fields (frequency, amplitude) that move one swimmer and hold the other
    (selectivity.png, selectivity.json)."""
    import numpy as np

    from ..design import selectivity
    from ..plotting.analysis import plot_selectivity
    from ..presets import paper_swimmer

    _number("--mn-a", mn_a, gt=0)
    _number("--mn-b", mn_b, gt=0)
    _integer("--n", n, 3, 400)
    a = paper_swimmer(magnetoviscous=mn_a)
    b = paper_swimmer(magnetoviscous=mn_b)
    outs = _Outputs(out_dir)
    res = _work(lambda p: selectivity(a, b, 2 * np.pi * np.geomspace(0.2, 20, n),
                                      np.geomspace(0.5e-3, 20e-3, n)), "selectivity")
    with outs:
        _savefig(plot_selectivity(res), outs.path("selectivity.png"))
        _write_json(outs.path("selectivity.json"), res.to_dict())
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")
