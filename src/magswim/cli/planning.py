"""Trajectory planning and tracking (paper, section V): ``magswim plan rectangle|arc|turn|path``
(field schedules with the predicted trajectory, metrics, CSV waveform, animation) and ``magswim
track`` (open- or closed-loop tracking of a square by a mismatched swimmer). Lengths take a unit
(:data:`LENGTH`)."""

from __future__ import annotations

import math
from collections.abc import Callable

import click

from .boundary import CONTEXT, _Command, _Group
from .checks import _animation_name, _number
from .options import _check_model_opts, _model_opts, _paper_setup, _with_model
from .outputs import _Outputs, _savefig, _write_json
from .running import _work


class _Length(click.ParamType):
    """A length with an optional unit: 5mm, 0.5cm, 5e-3m, 300um; bare numbers are millimetres.
    Converts to metres."""

    name = "length"
    _units = {"um": 1e-6, "mm": 1e-3, "cm": 1e-2, "m": 1.0}

    def convert(self, value, param, ctx):
        if isinstance(value, float):
            return value
        text = str(value).strip().lower()
        for unit in ("um", "mm", "cm", "m"):
            if text.endswith(unit):
                num, scale = text[: -len(unit)], self._units[unit]
                break
        else:
            num, scale = text, 1e-3
        try:
            v = float(num) * scale
        except ValueError:
            self.fail(f"{value!r} is not a length like 5mm, 0.5cm or 300um", param, ctx)
        if not (v > 0 and math.isfinite(v)):
            self.fail(f"{value!r} must be a positive length", param, ctx)
        return v


LENGTH = _Length()


def _plan_outputs(plan, outs: _Outputs, stem: str, export_rate: float | None,
                  anim: str | None) -> None:
    from ..planning import export_csv
    from ..plotting.planning import animate_plan, plot_plan

    _savefig(plot_plan(plan), outs.path(f"{stem}.png"))
    _write_json(outs.path(f"{stem}.json"), plan.to_dict())
    if export_rate:
        export_csv(plan, outs.path(f"{stem}_waveform.csv"), export_rate)
    if anim:
        animate_plan(plan, outs.path(anim), max_frames=150)


def _plan_options(f):
    f = click.option("--export-rate", type=float, default=None,
                     help="Also write the field schedule as CSV (t, Bx, By) at this sample "
                          "rate [Hz, 1 to 1e5] for the coil driver.")(f)
    f = click.option("--animate", "animate_path", default=None,
                     help="Also write an animation (.mp4 or .gif).")(f)
    f = click.option("--out", "out_dir", type=click.Path(file_okay=False),
                     default="magswim-out/plan", show_default=True)(f)
    return _model_opts(f)  # planned from that swimmer's own characterisation


@click.group("plan", cls=_Group, context_settings=CONTEXT)
def plan_group() -> None:
    """Trajectory planning (paper, section V): field schedules for paths in the workspace, with the
    predicted trajectory and tracking-error metrics (paper's swimmer, 3 mT, 1 Hz)."""


def _run_plan(make: Callable, out_dir, stem, export_rate, animate_path, hydro="rft",
              wall_gap_mm=None, cargo_radius_mm=None) -> None:
    """Check the common options, plan (``make(character)``: None for the paper's swimmer, else
    the characterisation of the paper's swimmer with the ``--hydro`` model, wall and cargo)
    and write the outputs."""
    if export_rate is not None:
        _number("--export-rate", export_rate, ge=1, le=1e5, unit="Hz")
    anim = _animation_name("--animate", animate_path)
    sw = None
    if hydro != "rft" or wall_gap_mm is not None or cargo_radius_mm is not None:
        from ..presets import PAPER

        sw, _ = _paper_setup(PAPER.magnetoviscous, PAPER.magnetization_ratio, PAPER.b0 * 1e3,
                             PAPER.omega / (2 * math.pi), hydro, wall_gap_mm, cargo_radius_mm)
    outs = _Outputs(out_dir)

    def plan_it(p):
        from ..planning import default_character

        return make(None if sw is None else default_character(sw))

    plan = _work(plan_it, "planning")
    with outs:
        _plan_outputs(plan, outs, stem, export_rate, anim)
    m = plan.to_dict()["metrics"]
    click.echo(f"max cross-track {m['max_cross_track_m'] * 1e3:.3f} mm, RMS "
               f"{m['rms_cross_track_m'] * 1e3:.3f} mm, arrival error "
               f"{m['arrival_error_m'] * 1e3:.3f} mm, time {m['total_time_s']:.1f} s")
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@plan_group.command("rectangle", context_settings=CONTEXT)
@click.option("--side", type=LENGTH, default="5mm", show_default=True, help="Side length.")
@click.option("--height", type=LENGTH, default=None, help="Other side (default: a square).")
@_plan_options
def plan_rectangle_cli(side, height, out_dir, animate_path, export_rate, hydro, wall_gap_mm,
                       cargo_radius_mm) -> None:
    """A rectangle by turning the field by pi/2 at planned switching times (eq. 14)."""
    from ..planning import plan_rectangle_cmd

    _run_plan(lambda ch: plan_rectangle_cmd(side, height, character=ch), out_dir, "rectangle",
              export_rate, animate_path, hydro, wall_gap_mm, cargo_radius_mm)


@plan_group.command("arc", context_settings=CONTEXT)
@click.option("--radius", type=LENGTH, default="3mm", show_default=True)
@click.option("--sweep-deg", type=float, default=90.0, show_default=True,
              help="Swept angle [deg], 0 < |sweep| <= 360, > 0 counter-clockwise.")
@_plan_options
def plan_arc_cli(radius, sweep_deg, out_dir, animate_path, export_rate, hydro, wall_gap_mm,
                 cargo_radius_mm) -> None:
    """An arc of a circle by a slowly rotating field."""
    from ..planning import plan_arc_cmd

    s = _number("--sweep-deg", sweep_deg, ge=-360, le=360, unit="deg")
    if s == 0:
        raise ValueError("--sweep-deg must be non-zero (0 < |sweep| <= 360 deg), got 0.0")
    _run_plan(lambda ch: plan_arc_cmd(radius, math.radians(s), character=ch), out_dir, "arc",
              export_rate, animate_path, hydro, wall_gap_mm, cargo_radius_mm)


@plan_group.command("turn", context_settings=CONTEXT)
@click.option("--angle-deg", type=float, default=180.0, show_default=True,
              help="Turn [deg], 0 < |angle| <= 720, > 0 counter-clockwise.")
@_plan_options
def plan_turn_cli(angle_deg, out_dir, animate_path, export_rate, hydro, wall_gap_mm,
                  cargo_radius_mm) -> None:
    """Turn in place: u_rot = R_(w_slow t) u_trans with w_slow = w/10."""
    from ..planning import plan_turn_cmd

    a = _number("--angle-deg", angle_deg, ge=-720, le=720, unit="deg")
    if a == 0:
        raise ValueError("--angle-deg must be non-zero (0 < |angle| <= 720 deg), got 0.0")
    _run_plan(lambda ch: plan_turn_cmd(math.radians(a), character=ch), out_dir, "turn",
              export_rate, animate_path, hydro, wall_gap_mm, cargo_radius_mm)


@plan_group.command("path", context_settings=CONTEXT)
@click.argument("waypoints", type=click.Path(dir_okay=False))
@click.option("--corner-radius", type=LENGTH, default=None,
              help="Round the corners with arcs of this radius (default: sharp switches).")
@_plan_options
def plan_path_cli(waypoints, corner_radius, out_dir, animate_path, export_rate, hydro,
                  wall_gap_mm, cargo_radius_mm) -> None:
    """A path through waypoints from a CSV of x_mm, y_mm."""
    from ..planning import load_waypoints_csv, plan_path_file

    try:
        load_waypoints_csv(waypoints)
    except ValueError as exc:
        raise ValueError(f"WAYPOINTS: {exc}") from None
    _run_plan(lambda ch: plan_path_file(waypoints, corner_radius=corner_radius or 0.0,
                                        character=ch), out_dir, "path", export_rate,
              animate_path, hydro, wall_gap_mm, cargo_radius_mm)


@click.command("track", cls=_Command, context_settings=CONTEXT)
@click.option("--closed-loop/--open-loop", default=True, show_default=True,
              help="Line-of-sight feedback each quarter period, or the open-loop plan.")
@click.option("--compare", is_flag=True, help="Run both and report the two errors.")
@click.option("--side", type=LENGTH, default="5mm", show_default=True,
              help="Side of the square reference.")
@_model_opts
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/track", show_default=True)
def track_cmd(closed_loop, compare, side, hydro, wall_gap_mm, cargo_radius_mm, out_dir) -> None:
    """Follow a square with a swimmer whose magnetisation, drag and field calibration differ
    from the planner's model, under drift, noise and latency (track.png, track.json).
    --hydro, --wall-gap-mm and --cargo-radius-mm give that swimmer (the plant, not the
    planner, which keeps the paper's RFT model) the hydrodynamics and cargo."""
    from ..planning import Plant, track
    from ..plotting.planning import plot_tracking

    _check_model_opts(wall_gap_mm, cargo_radius_mm)
    base = Plant.mismatched()
    sw = _with_model(base.swimmer, hydro, wall_gap_mm, cargo_radius_mm)
    plant = base if sw is base.swimmer else Plant.mismatched(
        swimmer=sw, description=f"{base.description}; the swimmer's hydrodynamics: "
                                f"{sw.describe_hydrodynamics()}")
    outs = _Outputs(out_dir)
    res = _work(lambda p: track(closed_loop=closed_loop, compare=compare, side=side,
                                plant=plant), "tracking")
    d = res.to_dict()
    with outs:
        _savefig(plot_tracking(res), outs.path("track.png"))
        _write_json(outs.path("track.json"), d)
    for name, r in ((k, d[k]) for k in ("open_loop", "closed_loop") if k in d):
        m = r.get("metrics", r)
        if "max_cross_track_m" in m:
            click.echo(f"{name}: max cross-track {m['max_cross_track_m'] * 1e3:.3f} mm, RMS "
                       f"{m['rms_cross_track_m'] * 1e3:.3f} mm")
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")
