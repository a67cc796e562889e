"""``magswim simulate``: one run of a swimmer from a preset, a TOML configuration and flags;
the path and state plots, the trajectory (CSV, npz), a summary and optionally an animation.

A single trajectory is integrated in short segments (:func:`_simulate_in_segments`) so that
Ctrl-C is seen within about a second.
"""

from __future__ import annotations

import math
import time

import click

from .. import __version__
from .boundary import CONTEXT, _Command
from .checks import _animation_name, _command_path, _integer, _warn
from .outputs import _Outputs, _savefig, _write_json
from .running import _work

_SIMULATE_FLAGS = {
    "preset": "--preset", "run.periods": "--periods", "run.duration_s": "--duration",
    "field.b0_mT": "--b0-mt", "field.freq_Hz": "--freq-hz", "field.rotate_deg": "--rotate-deg",
    "field.rotation_rate_deg_s": "--rotation-rate-deg-s",
    "swimmer.magnetoviscous": "--mn", "swimmer.magnetization_ratio": "--ratio",
    "run.method": "--method", "run.rtol": "--rtol",
    "swimmer.hydrodynamics": "--hydro", "swimmer.wall_gap_mm": "--wall-gap-mm",
    "swimmer.cargo_radius_mm": "--cargo-radius-mm", "swimmer.cargo_end": "--cargo-end",
}


def _simulate_in_segments(run, progress, target_s: float = 0.1):
    """Integrate ``run`` (a :class:`magswim.config.ResolvedRun`) in segments of its output
    times, each about ``target_s`` of computing, so that a stop request is seen between them
    (a compiled integrator holds the interpreter for a whole call). The state carries over
    exactly; the adaptive methods restart their step size at the segment edges."""
    import numpy as np

    from ..simulate import simulate
    from ..simulate.trajectory import Trajectory

    save = run.save_at
    n = len(save) - 1
    params = set(vars(run.method)) | {"method"}
    ts: list[np.ndarray] = []
    qs: list[np.ndarray] = []
    info: dict = {}
    y = np.array(run.q0, dtype=float)
    i0, step, segments = 0, max(2, int(round(n / max(run.periods or 1.0, 1.0)))), 0
    while i0 < n:
        i1 = min(n, i0 + step)
        tic = time.perf_counter()
        tr = simulate(run.swimmer, run.field, (float(save[i0]), float(save[i1])), y,
                      method=run.method, save_at=save[i0:i1 + 1])
        wall = time.perf_counter() - tic
        ts.append(tr.t if not ts else tr.t[1:])
        qs.append(tr.q if not qs else tr.q[1:])
        for k, v in tr.info.items():
            summed = isinstance(v, int | float) and not isinstance(v, bool) and k not in params
            info[k] = info[k] + v if (summed and k in info) else info.get(k, v)
        y = np.array(tr.q[-1], dtype=float)
        i0 = i1
        segments += 1
        progress(i0 / n, 1.0)
        grow = target_s / max(wall, 1e-4)
        step = max(1, min(int(step * min(grow, 4.0)), n))  # at most 4x longer each time
    t = np.concatenate(ts)
    info["segments"] = segments
    return Trajectory(t=t, q=np.concatenate(qs), u=run.field(t), swimmer=run.swimmer,
                      field=run.field, info=info)


class _MethodName(click.ParamType):
    """``--method``: a name of the integrators' registry (``magswim.simulate.METHOD_NAMES``, the
    names of the Python API and the TOML configuration)."""

    name = "method"

    def convert(self, value, param, ctx):
        from ..simulate.methods import canonical_method_name

        try:
            return canonical_method_name(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


@click.command("simulate", cls=_Command, context_settings=CONTEXT)
@click.option("--preset", default=None, help="Named scenario (see 'magswim presets'); "
              "default paper-translation when no --config is given.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="TOML file with [swimmer], [field] and [run] sections "
              "(examples/configs/run.toml; magswim.config documents every key).")
@click.option("--periods", type=float, default=None,
              help="Run length in forcing periods (1/frequency each) [default: the preset's "
                   "own length, else 10].")
@click.option("--duration", type=float, default=None,
              help="Run length in seconds (instead of --periods).")
@click.option("--b0-mt", "b0_mT", type=float, default=None, help="Field amplitude B0 [mT].")
@click.option("--freq-hz", "freq_Hz", type=float, default=None, help="Forcing frequency [Hz].")
@click.option("--rotate-deg", type=float, default=None, help="Fixed field rotation [deg].")
@click.option("--rotation-rate-deg-s", type=float, default=None,
              help="Slow field rotation rate [deg/s] (turn in place).")
@click.option("--mn", "magnetoviscous", type=float, default=None,
              help="Magneto-viscous number of link 1 (paper form of the swimmer), held at this "
                   "run's field and frequency.")
@click.option("--ratio", "magnetization_ratio", type=float, default=None,
              help="Magnetisation ratio c2/c1 (paper form).")
@click.option("--method", type=_MethodName(), default=None,
              help="Integrator: dop853 (the default; rtol 1e-10), dopri5, rk4, radau5 (compiled, "
                   "stiff: elastic chains), scipy:DOP853, scipy:RK45, scipy:RK23, scipy:Radau, "
                   "scipy:BDF or scipy:LSODA.")
@click.option("--rtol", type=float, default=None, help="Relative tolerance.")
@click.option("--hydro", "hydro", type=click.Choice(["rft", "sbt"]), default=None,
              help="Hydrodynamics: rft (resistive force theory, the default) or sbt (nonlocal "
                   "slender body: the links' interaction).")
@click.option("--wall-gap-mm", type=float, default=None,
              help="A plane wall this far below the centreline plane [mm] (either model).")
@click.option("--cargo-radius-mm", type=float, default=None,
              help="Tow a spherical cargo of this radius [mm], in (0, 100] (either model: a "
                   "Stokes sphere with rft, interacting with the links with sbt).")
@click.option("--cargo-end", type=click.Choice(["tail", "head"]), default=None,
              help="Where the cargo sits: beyond the last link (tail, the default) or before "
                   "the free end of link 1 (head).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out",
              show_default=True, help="Output folder.")
@click.option("--animate", "animate_path", default=None,
              help="Also write an animation: a file name ending in .mp4 or .gif (inside --out).")
@click.option("--frames", type=int, default=200, show_default=True,
              help="Frames in the animation (the trajectory is resampled).")
@click.option("--snapshots", type=int, default=8, show_default=True,
              help="Swimmer outlines in the path plot.")
def simulate_cmd(preset, config_path, periods, duration, b0_mT, freq_Hz, rotate_deg,
                 rotation_rate_deg_s, magnetoviscous, magnetization_ratio, method, rtol, hydro,
                 wall_gap_mm, cargo_radius_mm, cargo_end, out_dir, animate_path, frames,
                 snapshots) -> None:
    """Simulate a swimmer; write path.png, states.png, trajectory.csv/.npz and summary.json.

    Example: magswim simulate --preset paper-translation --periods 20 --animate swim.mp4
    """
    import numpy as np

    from ..config import load_config

    if preset is None and config_path is None:
        preset = "paper-translation"
    _integer("--snapshots", snapshots, 1)
    _integer("--frames", frames, 2, 10000)
    anim = _animation_name("--animate", animate_path)
    if periods is not None and duration is not None:
        raise ValueError(f"--periods ({periods:g}) and --duration ({duration:g} s) exclude each "
                         f"other: give one")
    outs = _Outputs(out_dir)
    given = {"preset": preset, "run.periods": periods, "run.duration_s": duration,
             "field.b0_mT": b0_mT, "field.freq_Hz": freq_Hz, "field.rotate_deg": rotate_deg,
             "field.rotation_rate_deg_s": rotation_rate_deg_s,
             "swimmer.magnetoviscous": magnetoviscous,
             "swimmer.magnetization_ratio": magnetization_ratio, "run.method": method,
             "run.rtol": rtol, "swimmer.hydrodynamics": hydro,
             "swimmer.wall_gap_mm": wall_gap_mm, "swimmer.cargo_radius_mm": cargo_radius_mm,
             "swimmer.cargo_end": cargo_end}
    # messages name the flag for a value given on the command line, the key for one from a file
    flags = {k: _SIMULATE_FLAGS[k] for k, v in given.items() if v is not None}
    cfg = load_config(config_path, names=flags,
                      **{k.replace(".", "__"): v for k, v in given.items()})
    run = cfg.resolve_run(flags)
    where = _command_path()
    for w in run.warnings:
        _warn(where, w)
    T = run.forcing_period
    if anim and T and run.periods and frames / run.periods < 8:
        _warn(where, f"--frames {frames} over {run.periods:g} forcing periods is "
                     f"{frames / run.periods:.2g} frames per period: the animation aliases the "
                     f"stroke; use --frames {min(10000, int(math.ceil(12 * run.periods)))} or "
                     f"a shorter run")
    traj = _work(lambda progress: _simulate_in_segments(run, progress), "simulating")

    from ..plotting.trajectory import animate, plot_path, plot_states

    sw, t_span = run.swimmer, run.t_span
    fc = run.field_config
    summary = {
        "magswim_version": __version__,
        "config": cfg.model_dump(),
        "swimmer": sw.to_dict(),
        "groups": sw.groups(fc.b0, fc.omega).as_dict(),
        "field": run.field.label,
        "t_span_s": list(t_span),
        "forcing_period_s": T,
        "periods": run.periods,
        "final_state": traj.q[-1].tolist(),
        "net_displacement_mm": ((traj.q[-1, :2] - traj.q[0, :2]) * 1e3).tolist(),
        "info": {k: v for k, v in traj.info.items() if k != "t_events"},
        "warnings": run.warnings,
    }
    if T:
        idx = traj.period_indices(T)
        if len(idx) >= 2:
            # the reference point (free end of link 1) and the centroid over the last forcing
            # period: equal for a steady translation, the centroid's is the swimming when the
            # body also turns
            d = np.diff(traj.q[idx[-2:], :2], axis=0)[0]
            dc = np.diff(traj.centroid()[idx[-2:]], axis=0)[0]
            summary["last_period_displacement_mm"] = (d * 1e3).tolist()
            summary["last_period_centroid_displacement_mm"] = (dc * 1e3).tolist()
            summary["mean_speed_mm_s"] = float(np.hypot(*dc) * 1e3 / T)
            from ..analysis.efficiency import efficiency

            summary["last_period_efficiency"] = efficiency(traj, T).to_dict()
    with outs:
        _savefig(plot_path(traj, snapshots=snapshots), outs.path("path.png"), dpi=130)
        _savefig(plot_states(traj), outs.path("states.png"), dpi=110)
        traj.to_csv(outs.path("trajectory.csv"))
        traj.save(outs.path("trajectory.npz"))
        _write_json(outs.path("summary.json"), summary)
        if anim:
            animate(traj, outs.path(anim), max_frames=frames)
    click.echo(f"net displacement {summary['net_displacement_mm'][0]:+.4f}, "
               f"{summary['net_displacement_mm'][1]:+.4f} mm over {t_span[1]:.3g} s"
               + (f" ({run.periods:.4g} forcing periods of {T:.4g} s)" if T else ""))
    if "last_period_displacement_mm" in summary:
        dx, dy = summary["last_period_displacement_mm"]
        click.echo(f"last forcing period: ({dx:+.5f}, {dy:+.5f}) mm, centroid speed "
                   f"{summary['mean_speed_mm_s']:.4f} mm/s")
        e = summary["last_period_efficiency"]
        click.echo(f"last forcing period: mean power {e['mean_power_W'] * 1e9:.4g} nW, "
                   f"Lighthill efficiency {e['lighthill_efficiency'] * 100:.3g} %, energy per "
                   f"body length {e['energy_per_body_length_J'] * 1e9:.4g} nJ")
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")
