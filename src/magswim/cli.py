"""The ``magswim`` command line: a thin skin over the Python API (parse, validate, call, write).

Every command validates its input before any work starts and writes its outputs (figures, CSV,
JSON) into ``--out``. ``magswim COMMAND --help`` documents each one.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import click
import numpy as np

from . import __version__
from ._json import json_default

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


class _ValueErrorGroup(click.Group):
    """Turn ValueError from the library into a clean CLI error (exit code 2)."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except ValueError as exc:
            raise click.UsageError(str(exc), ctx=ctx) from None


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, default=json_default))




@click.group(cls=_ValueErrorGroup, context_settings=CONTEXT)
@click.version_option(__version__, prog_name="magswim")
def main() -> None:
    """magswim: design, simulate and drive ferromagnetic low-Reynolds-number swimmers.

    Units on the command line are lab units (mm, mT, Hz, Pa s, A/m); the Python API is SI.
    """


@main.command("presets", context_settings=CONTEXT)
def presets_cmd() -> None:
    """List the named scenarios usable with ``simulate --preset``."""
    from .presets import PRESETS, get_preset

    for name in PRESETS:
        click.echo(f"{name:20s} {get_preset(name).description}")


@main.command("simulate", context_settings=CONTEXT)
@click.option("--preset", default=None, help="Named scenario (see `magswim presets`); "
              "default paper-translation when no --config is given.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="TOML file with [swimmer], [field] and [run] sections "
              "(see magswim.config for every key).")
@click.option("--periods", type=float, default=None, help="Number of forcing periods to run.")
@click.option("--b0-mt", "b0_mT", type=float, default=None, help="Field amplitude B0 [mT].")
@click.option("--freq-hz", "freq_Hz", type=float, default=None, help="Forcing frequency [Hz].")
@click.option("--rotate-deg", type=float, default=None, help="Fixed field rotation [deg].")
@click.option("--rotation-rate-deg-s", type=float, default=None,
              help="Slow field rotation rate [deg/s] (turn in place).")
@click.option("--mn", "magnetoviscous", type=float, default=None,
              help="Magneto-viscous number of link 1 (paper form of the swimmer).")
@click.option("--ratio", "magnetization_ratio", type=float, default=None,
              help="Magnetisation ratio c2/c1 (paper form).")
@click.option("--method", type=click.Choice(["scipy", "dopri5", "Radau", "BDF", "LSODA", "rk4"]),
              default=None, help="Integrator (default scipy DOP853, rtol 1e-10).")
@click.option("--rtol", type=float, default=None, help="Relative tolerance.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out",
              show_default=True, help="Output folder.")
@click.option("--animate", "animate_path", default=None,
              help="Also write an animation: a file name ending in .mp4 or .gif (inside --out).")
@click.option("--frames", type=int, default=200, show_default=True,
              help="Frames in the animation (the trajectory is resampled).")
@click.option("--snapshots", type=int, default=8, show_default=True,
              help="Swimmer outlines in the path plot.")
def simulate_cmd(preset, config_path, periods, b0_mT, freq_Hz, rotate_deg, rotation_rate_deg_s,
                 magnetoviscous, magnetization_ratio, method, rtol, out_dir, animate_path,
                 frames, snapshots) -> None:
    """Simulate a swimmer; write path.png, states.png, trajectory.csv/.npz and summary.json.

    Example: ``magswim simulate --preset paper-translation --periods 20 --animate swim.mp4``
    """
    from .config import load_config
    from .simulate import simulate

    if preset is None and config_path is None:
        preset = "paper-translation"
    if snapshots < 1:
        raise ValueError(f"snapshots must be >= 1, got {snapshots}")
    if not 2 <= frames <= 10000:
        raise ValueError(f"frames must be in [2, 10000], got {frames}")
    if animate_path is not None and Path(animate_path).suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--animate must end in .mp4 or .gif, got {animate_path!r}")
    cfg = load_config(
        config_path, preset=preset, run__periods=periods, field__b0_mT=b0_mT,
        field__freq_Hz=freq_Hz, field__rotate_deg=rotate_deg,
        field__rotation_rate_deg_s=rotation_rate_deg_s, swimmer__magnetoviscous=magnetoviscous,
        swimmer__magnetization_ratio=magnetization_ratio, run__method=method, run__rtol=rtol,
    )
    sw, prog, t_span, q0, meth = cfg.resolve()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task("simulating", total=1.0)
        traj = simulate(sw, prog, t_span, q0, method=meth,
                        points_per_period=cfg.run.points_per_period,
                        progress=lambda f: bar.update(task, completed=f))

    from .plotting.trajectory import animate, plot_path, plot_states

    fig = plot_path(traj, snapshots=snapshots)
    fig.savefig(out / "path.png", dpi=130)
    fig = plot_states(traj)
    fig.savefig(out / "states.png", dpi=110)
    traj.to_csv(out / "trajectory.csv")
    traj.save(out / "trajectory.npz")
    summary = {
        "magswim_version": __version__,
        "config": cfg.model_dump(),
        "swimmer": sw.to_dict(),
        "groups": sw.groups(cfg.field.b0, cfg.field.omega).as_dict(),
        "field": prog.label,
        "t_span_s": list(t_span),
        "final_state": traj.q[-1].tolist(),
        "net_displacement_mm": ((traj.q[-1, :2] - traj.q[0, :2]) * 1e3).tolist(),
        "info": {k: v for k, v in traj.info.items() if k != "t_events"},
    }
    if prog.period:
        try:
            d = traj.per_period_displacement()
            summary["last_period_displacement_mm"] = (d[-1] * 1e3).tolist()
            summary["mean_speed_mm_s"] = float(np.hypot(*d[-1]) * 1e3 / prog.period)
        except ValueError:
            pass
    _write_json(out / "summary.json", summary)
    written = ["path.png", "states.png", "trajectory.csv", "trajectory.npz", "summary.json"]
    if animate_path:
        animate(traj, out / Path(animate_path).name, max_frames=frames)
        written.append(Path(animate_path).name)
    click.echo(f"net displacement {summary['net_displacement_mm'][0]:+.4f}, "
               f"{summary['net_displacement_mm'][1]:+.4f} mm over {t_span[1]:.3g} s")
    if "last_period_displacement_mm" in summary:
        dx, dy = summary["last_period_displacement_mm"]
        click.echo(f"last period: ({dx:+.5f}, {dy:+.5f}) mm, speed "
                   f"{summary['mean_speed_mm_s']:.4f} mm/s")
    click.echo(f"wrote {', '.join(written)} to {out}")


@main.group("geometry", context_settings=CONTEXT)
def geometry_group() -> None:
    """Geometric control (paper, section IV A-C): curl J, loops, control synthesis, loop search."""


@geometry_group.command("curl", context_settings=CONTEXT)
@click.option("--n", "n", type=int, default=361, show_default=True, help="Grid points per axis.")
@click.option("--loops", default="red,black", show_default=True,
              help="Comma-separated loops to overlay (red, black, or files).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/geometry",
              show_default=True)
def geometry_curl_cmd(n, loops, out_dir) -> None:
    """curl J of the paper's swimmer over [-pi, 2pi]^2 with loops (curl.png, curl.json)."""
    from .geometry import body_frame_curl, curl_map, default_swimmer, resolve_loop
    from .plotting.geometry import plot_body_frame_curl, plot_curl

    if not 11 <= n <= 2001:
        raise ValueError(f"n must be in [11, 2001], got {n}")
    names = [x.strip() for x in loops.split(",") if x.strip()]
    lps = [(name, resolve_loop(name)) for name in names]
    grid = curl_map(n=n)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plot_curl(grid, lps).savefig(out / "curl.png", dpi=130)
    _write_json(out / "curl.json", grid.to_dict(include_arrays=False))
    body = body_frame_curl(default_swimmer()[0])
    plot_body_frame_curl(body).savefig(out / "curl_body.png", dpi=130)
    _write_json(out / "curl_body.json", body.to_dict())
    click.echo(f"wrote curl.png, curl_body.png, curl.json and curl_body.json to {out}")


@geometry_group.command("synthesize", context_settings=CONTEXT)
@click.option("--loop", "loop", default="red", show_default=True,
              help="red, black, or a CSV/JSON file of theta1, theta2 samples over one cycle.")
@click.option("--cutoff", type=float, default=1.0, show_default=True,
              help="Low-pass cutoff (harmonics kept) of the paper's filtering.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/geometry",
              show_default=True)
def geometry_synthesize_cmd(loop, cutoff, out_dir) -> None:
    """Field u = H^-1 theta_dot for a loop: singular crossings, filtered input, Stokes vs
    simulated displacement (synthesize_LOOP.png/.json)."""
    from .geometry import synthesize_loop
    from .plotting.geometry import plot_control, plot_loop_report

    rep = synthesize_loop(loop, cutoff=cutoff)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(loop).stem if loop not in ("red", "black") else loop
    plot_loop_report(rep).savefig(out / f"synthesize_{stem}.png", dpi=120)
    plot_control(rep.synthesis).savefig(out / f"control_{stem}.png", dpi=120)
    d = rep.to_dict()
    _write_json(out / f"synthesize_{stem}.json", d)
    click.echo(f"wrote synthesize_{stem}.png, control_{stem}.png and synthesize_{stem}.json "
               f"to {out}")


@geometry_group.command("search", context_settings=CONTEXT)
@click.option("--direction", default="x", show_default=True,
              help="Wanted displacement direction: x, y, -x, an angle in degrees like 30deg, "
                   "or a vector 'dx,dy'.")
@click.option("--modes", "n_modes", type=int, default=0, show_default=True,
              help="Extra Fourier modes beyond the ellipse.")
@click.option("--starts", "n_starts", type=int, default=8, show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/geometry",
              show_default=True)
def geometry_search_cmd(direction, n_modes, n_starts, out_dir) -> None:
    """Loops that maximise displacement per cycle along a direction, |u| bounded
    (search.png, search.json)."""
    from .geometry import curl_map, search
    from .plotting.geometry import plot_curl

    if n_modes < 0 or n_starts < 1:
        raise ValueError(f"modes must be >= 0 and starts >= 1, got {n_modes}, {n_starts}")
    res = search(direction, n_modes=n_modes, n_starts=n_starts)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plot_curl(curl_map(n=241), [("best", res.loop)]).savefig(out / "search.png", dpi=120)
    _write_json(out / "search.json", res.to_dict())
    click.echo(f"wrote search.png and search.json to {out}")


def _cell_progress():
    """A rich progress bar for sweeps: cells done / total, rate, elapsed and time left."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("cells"),
        TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TimeRemainingColumn(),
    )


def _out(out_dir) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _savefig(fig_or_ax, path: Path) -> None:
    """Save a Figure, or the figure of an Axes (the analysis plots return Axes)."""
    fig = fig_or_ax if hasattr(fig_or_ax, "savefig") else fig_or_ax.figure
    fig.savefig(path, dpi=120)


def _paper_swimmer_opts(f):
    f = click.option("--mn", "mn", type=float, default=0.1, show_default=True,
                     help="Magneto-viscous number of link 1 at B0 and the frequency.")(f)
    f = click.option("--ratio", "ratio", type=float, default=2.0, show_default=True,
                     help="Magnetisation ratio c2/c1.")(f)
    f = click.option("--b0-mt", "b0_mT", type=float, default=3.0, show_default=True,
                     help="Field amplitude B0 [mT].")(f)
    f = click.option("--freq-hz", "freq_Hz", type=float, default=1.0, show_default=True,
                     help="Forcing frequency [Hz].")(f)
    return f


def _paper_setup(mn, ratio, b0_mT, freq_Hz):
    from .fields import classic
    from .presets import paper_swimmer

    for name, v in (("mn", mn), ("b0-mt", b0_mT), ("freq-hz", freq_Hz)):
        if not (v > 0 and np.isfinite(v)):
            raise ValueError(f"{name} must be > 0, got {v}")
    if not ratio >= 0:
        raise ValueError(f"ratio must be >= 0, got {ratio}")
    w = 2 * np.pi * freq_Hz
    sw = paper_swimmer(magnetoviscous=mn, magnetization_ratio=ratio, b0=b0_mT * 1e-3, omega=w)
    return sw, classic(b0_mT * 1e-3, w)


@main.command("stability", context_settings=CONTEXT)
@_paper_swimmer_opts
@click.option("--scan", type=click.Choice(["none", "mn", "ratio", "freq"]), default="none",
              show_default=True, help="Also scan the multipliers along a parameter.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/stability", show_default=True)
def stability_cmd(mn, ratio, b0_mT, freq_Hz, scan, out_dir) -> None:
    """Periodic orbit (fixed point of the stroboscopic map), Floquet multipliers and the
    harmonics of each link; with the paper's defaults, the fit to the red loop and the
    comparison with the paper's multipliers (stability.json, scan.png)."""
    from . import analysis
    from .plotting.analysis import plot_stability_scan

    sw, u = _paper_setup(mn, ratio, b0_mT, freq_Hz)
    out = _out(out_dir)
    res = analysis.floquet(sw, u)
    data = {"floquet": res.to_dict()}
    if (mn, ratio, b0_mT, freq_Hz) == (0.1, 2.0, 3.0, 1.0):
        data["paper"] = analysis.compare_with_paper()
    if scan != "none":
        if scan == "mn":
            sc = analysis.scan_magnetoviscous(np.geomspace(0.02, 2.0, 25),
                                              magnetization_ratio=ratio)
        elif scan == "ratio":
            sc = analysis.scan_magnetization_ratio(np.linspace(0.0, 4.0, 25), magnetoviscous=mn)
        else:
            sc = analysis.scan_frequency(sw, 2 * np.pi * np.geomspace(0.1, 10, 25),
                                         b0=b0_mT * 1e-3)
        _savefig(plot_stability_scan(sc, logx=scan != "ratio"), out / f"scan_{scan}.png")
        data["scan"] = sc.to_dict()
    _write_json(out / "stability.json", data)
    fd = data["floquet"]
    mus = ", ".join(f"{m:.4g}" for m in fd["multipliers_abs"])
    click.echo(f"|Floquet multipliers| = {mus} ({fd['classification']}); wrote stability.json "
               f"to {out}")


@main.command("continue", context_settings=CONTEXT)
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
              help="Branch points at most.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/continue", show_default=True)
def continue_cmd(parameter, field_kind, ratio, mn_ref, b0_mT, start, lo, hi, points,
                 out_dir) -> None:
    """Follow a periodic orbit along Mn_1 or the frequency by pseudo-arclength continuation,
    through folds (step-out) and on along the unstable branch (branch.png, branch.json). The
    branch starts towards the step-out: down in Mn_1, up in frequency. Python API:
    magswim.analysis.continue_orbit."""
    from . import analysis
    from .fields import classic, harmonic
    from .model import Swimmer
    from .plotting.analysis import plot_branch
    from .presets import paper_swimmer

    if not (np.isfinite(ratio) and ratio >= 0):
        raise ValueError(f"ratio must be >= 0, got {ratio}")
    d_start, d_lo, d_hi = (0.6, 0.05, 2.0) if parameter == "mn" else (0.1, 0.01, 10.0)
    start = d_start if start is None else start
    lo = d_lo if lo is None else lo
    hi = d_hi if hi is None else hi
    if not 0 < lo <= start <= hi:
        raise ValueError(f"need 0 < lo <= start <= hi, got lo={lo}, start={start}, hi={hi}")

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
        for nm, v in (("mn", mn_ref), ("b0-mt", b0_mT)):
            if not (v > 0 and np.isfinite(v)):
                raise ValueError(f"{nm} must be > 0, got {v}")
        b0 = b0_mT * 1e-3
        sw = paper_swimmer(magnetoviscous=mn_ref, magnetization_ratio=ratio, b0=b0,
                           omega=2 * np.pi)

        def make(f_hz):
            return sw, field(b0, 2 * np.pi * f_hz)

        name, units, direction = "frequency", "Hz", +1
    out = _out(out_dir)
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task("continuation (points)", total=points)
        br = analysis.continue_orbit(
            make, start, parameter=name, units=units, bounds=(lo, hi), direction=direction,
            max_points=points,
            progress=lambda done, total: bar.update(task, completed=done, total=total))
    _savefig(plot_branch(br), out / "branch.png")
    _write_json(out / "branch.json", br.to_dict())
    folds = ", ".join(f"{f.value:.6g}" for f in br.folds) or "none"
    click.echo(f"{len(br)} points, folds at {name} = {folds} {units} ({br.message}); wrote "
               f"branch.png and branch.json to {out}")


@main.command("basins", context_settings=CONTEXT)
@_paper_swimmer_opts
@click.option("--n", "n", type=int, default=21, show_default=True,
              help="Initial orientations per axis over [-pi, pi]^2.")
@click.option("--periods", type=int, default=40, show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/basins", show_default=True)
def basins_cmd(mn, ratio, b0_mT, freq_Hz, n, periods, out_dir) -> None:
    """Basins of attraction and the limit-cycle figure (basins.png, limit_cycles.png,
    basins.json)."""
    from . import analysis
    from .plotting.analysis import plot_basins, plot_limit_cycles
    from .presets import PAPER

    if not 2 <= n <= 400 or periods < 2:
        raise ValueError(f"n must be in [2, 400] and periods >= 2, got {n}, {periods}")
    sw, u = _paper_setup(mn, ratio, b0_mT, freq_Hz)
    out = _out(out_dir)
    res = analysis.basins(sw, u, n=n, periods=periods)
    _savefig(plot_basins(res), out / "basins.png")
    _savefig(plot_limit_cycles(analysis.phase_portrait(sw, u), paper_loop=PAPER.red_loop),
             out / "limit_cycles.png")
    _write_json(out / "basins.json", res.to_dict())
    click.echo(f"wrote basins.png, limit_cycles.png and basins.json to {out}")


@main.group("design", context_settings=CONTEXT)
def design_group() -> None:
    """Magnetisation design (paper, section IV-C)."""


@design_group.command("sweep", context_settings=CONTEXT)
@click.option("--n", "n", type=int, default=40, show_default=True, help="Grid points per axis.")
@click.option("--c-max", type=float, default=1.0, show_default=True,
              help="Largest magneto-viscous number c_i on the grid.")
@click.option("--max-ratio", type=float, default=2.0, show_default=True,
              help="Fabrication limit on c2/c1 (the paper: 2); 0 for none.")
@click.option("--periods", type=int, default=20, show_default=True)
@click.option("--store", default=None, help="zarr store: resumable, each chunk written once.")
@click.option("--scheduler", default=None,
              help="Run on Dask: 'local' (LocalCluster) or tcp://HOST:PORT.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/design", show_default=True)
def design_sweep_cmd(n, c_max, max_ratio, periods, store, scheduler, out_dir) -> None:
    """Brute-force (c1, c2) sweep of the steady per-cycle displacement under (1, sin wt), with
    local refinement (design_sweep.png, design_sweep.json)."""
    from .design import sweep_magnetizations
    from .plotting.analysis import plot_design_heatmap

    if not 2 <= n <= 1000 or not c_max > 0.02:
        raise ValueError(f"n must be in [2, 1000] and c-max > 0.02, got {n}, {c_max}")
    grid = np.linspace(0.02, c_max, n)
    out = _out(out_dir)
    with _cell_progress() as bar:
        task = bar.add_task("sweep", total=n * n, rate="")
        tic = time.monotonic()

        def progress(done, total):
            rate = done / max(time.monotonic() - tic, 1e-9)
            bar.update(task, completed=done, total=total, rate=f"{rate:,.0f} cells/s")

        res = sweep_magnetizations(grid, grid, max_ratio=max_ratio or None, periods=periods,
                                   store=store, scheduler=scheduler, progress=progress)
    _savefig(plot_design_heatmap(res), out / "design_sweep.png")
    _write_json(out / "design_sweep.json", res.to_dict())
    click.echo(f"wrote design_sweep.png and design_sweep.json to {out}")


@main.command("response", context_settings=CONTEXT)
@_paper_swimmer_opts
@click.option("--kind", type=click.Choice(["frequency", "amplitude"]), default="frequency",
              show_default=True)
@click.option("--min", "vmin", type=float, default=None, help="Lowest Hz (or mT).")
@click.option("--max", "vmax", type=float, default=None, help="Highest Hz (or mT).")
@click.option("--n", "n", type=int, default=30, show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/response", show_default=True)
def response_cmd(mn, ratio, b0_mT, freq_Hz, kind, vmin, vmax, n, out_dir) -> None:
    """Per-cycle displacement and mean speed against frequency or amplitude; the best value and
    the step-out (response.png, response.json)."""
    from .design import amplitude_response, frequency_response
    from .plotting.analysis import plot_response

    sw, _ = _paper_setup(mn, ratio, b0_mT, freq_Hz)
    lo = vmin if vmin is not None else (0.1 if kind == "frequency" else 0.5)
    hi = vmax if vmax is not None else (10.0 if kind == "frequency" else 30.0)
    if not 0 < lo < hi or n < 3:
        raise ValueError(f"need 0 < min < max and n >= 3, got min={lo}, max={hi}, n={n}")
    vals = np.geomspace(lo, hi, n)
    if kind == "frequency":
        curve = frequency_response(sw, 2 * np.pi * vals, b0=b0_mT * 1e-3)
    else:
        curve = amplitude_response(sw, vals * 1e-3, omega=2 * np.pi * freq_Hz)
    out = _out(out_dir)
    _savefig(plot_response(curve), out / f"response_{kind}.png")
    _write_json(out / f"response_{kind}.json", curve.to_dict())
    click.echo(f"wrote response_{kind}.png and .json to {out}")


@main.command("selectivity", context_settings=CONTEXT)
@click.option("--mn-a", type=float, default=0.1, show_default=True,
              help="Mn_1 of swimmer A at 3 mT, 1 Hz.")
@click.option("--mn-b", type=float, default=0.4, show_default=True,
              help="Mn_1 of swimmer B at 3 mT, 1 Hz.")
@click.option("--n", "n", type=int, default=12, show_default=True, help="Grid per axis.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/selectivity", show_default=True)
def selectivity_cmd(mn_a, mn_b, n, out_dir) -> None:
    """Fields (frequency, amplitude) that move one swimmer and hold the other
    (selectivity.png, selectivity.json)."""
    from .design import selectivity
    from .plotting.analysis import plot_selectivity
    from .presets import paper_swimmer

    if not (mn_a > 0 and mn_b > 0) or n < 3:
        raise ValueError(f"mn-a and mn-b must be > 0 and n >= 3, got {mn_a}, {mn_b}, {n}")
    a = paper_swimmer(magnetoviscous=mn_a)
    b = paper_swimmer(magnetoviscous=mn_b)
    res = selectivity(a, b, 2 * np.pi * np.geomspace(0.2, 20, n), np.geomspace(0.5e-3, 20e-3, n))
    out = _out(out_dir)
    _savefig(plot_selectivity(res), out / "selectivity.png")
    _write_json(out / "selectivity.json", res.to_dict())
    click.echo(f"wrote selectivity.png and selectivity.json to {out}")


class _Length(click.ParamType):
    """A length with an optional unit: ``5mm``, ``0.5cm``, ``5e-3m``, ``300um``; bare numbers are
    millimetres. Converts to metres."""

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
        if not (v > 0 and np.isfinite(v)):
            self.fail(f"{value!r} must be a positive length", param, ctx)
        return v


LENGTH = _Length()


def _plan_outputs(plan, out: Path, stem: str, export_rate: float | None, animate_path) -> list:
    from .planning import export_csv
    from .plotting.planning import animate_plan, plot_plan

    plot_plan(plan).savefig(out / f"{stem}.png", dpi=120)
    _write_json(out / f"{stem}.json", plan.to_dict())
    written = [f"{stem}.png", f"{stem}.json"]
    if export_rate:
        export_csv(plan, out / f"{stem}_waveform.csv", export_rate)
        written.append(f"{stem}_waveform.csv")
    if animate_path:
        animate_plan(plan, out / Path(animate_path).name, max_frames=150)
        written.append(Path(animate_path).name)
    return written


def _plan_options(f):
    f = click.option("--export-rate", type=float, default=None,
                     help="Also write the field schedule as CSV (t, Bx, By) at this sample "
                          "rate [Hz] for the coil driver.")(f)
    f = click.option("--animate", "animate_path", default=None,
                     help="Also write an animation (.mp4 or .gif).")(f)
    f = click.option("--out", "out_dir", type=click.Path(file_okay=False),
                     default="magswim-out/plan", show_default=True)(f)
    return f


@main.group("plan", context_settings=CONTEXT)
def plan_group() -> None:
    """Trajectory planning (paper, section V): field schedules for paths in the workspace, with the
    predicted trajectory and tracking-error metrics (paper's swimmer, 3 mT, 1 Hz)."""


def _finish_plan(plan, out_dir, stem, export_rate, animate_path):
    if export_rate is not None and not 1 <= export_rate <= 1e5:
        raise ValueError(f"export-rate must be in [1, 1e5] Hz, got {export_rate}")
    out = _out(out_dir)
    written = _plan_outputs(plan, out, stem, export_rate, animate_path)
    m = plan.to_dict()["metrics"]
    click.echo(f"max cross-track {m['max_cross_track_m'] * 1e3:.3f} mm, RMS "
               f"{m['rms_cross_track_m'] * 1e3:.3f} mm, arrival error "
               f"{m['arrival_error_m'] * 1e3:.3f} mm, time {m['total_time_s']:.1f} s")
    click.echo(f"wrote {', '.join(written)} to {out}")


@plan_group.command("rectangle", context_settings=CONTEXT)
@click.option("--side", type=LENGTH, default="5mm", show_default=True, help="Side length.")
@click.option("--height", type=LENGTH, default=None, help="Other side (default: a square).")
@_plan_options
def plan_rectangle_cli(side, height, out_dir, animate_path, export_rate) -> None:
    """A rectangle by turning the field by pi/2 at planned switching times (eq. 14)."""
    from .planning import plan_rectangle_cmd

    _finish_plan(plan_rectangle_cmd(side, height), out_dir, "rectangle", export_rate,
                 animate_path)


@plan_group.command("arc", context_settings=CONTEXT)
@click.option("--radius", type=LENGTH, default="3mm", show_default=True)
@click.option("--sweep-deg", type=float, default=90.0, show_default=True)
@_plan_options
def plan_arc_cli(radius, sweep_deg, out_dir, animate_path, export_rate) -> None:
    """An arc of a circle by a slowly rotating field."""
    from .planning import plan_arc_cmd

    _finish_plan(plan_arc_cmd(radius, np.radians(sweep_deg)), out_dir, "arc", export_rate,
                 animate_path)


@plan_group.command("turn", context_settings=CONTEXT)
@click.option("--angle-deg", type=float, default=180.0, show_default=True)
@_plan_options
def plan_turn_cli(angle_deg, out_dir, animate_path, export_rate) -> None:
    """Turn in place: u_rot = R_(w_slow t) u_trans with w_slow = w/10."""
    from .planning import plan_turn_cmd

    _finish_plan(plan_turn_cmd(np.radians(angle_deg)), out_dir, "turn", export_rate,
                 animate_path)


@plan_group.command("path", context_settings=CONTEXT)
@click.argument("waypoints", type=click.Path(dir_okay=False))
@click.option("--corner-radius", type=LENGTH, default=None,
              help="Round the corners with arcs of this radius (default: sharp switches).")
@_plan_options
def plan_path_cli(waypoints, corner_radius, out_dir, animate_path, export_rate) -> None:
    """A path through waypoints from a CSV of x_mm, y_mm."""
    from .planning import plan_path_file

    _finish_plan(plan_path_file(waypoints, corner_radius=corner_radius or 0.0), out_dir, "path",
                 export_rate, animate_path)


@main.command("track", context_settings=CONTEXT)
@click.option("--closed-loop/--open-loop", default=True, show_default=True,
              help="Line-of-sight feedback each quarter period, or the open-loop plan.")
@click.option("--compare", is_flag=True, help="Run both and report the two errors.")
@click.option("--side", type=LENGTH, default="5mm", show_default=True,
              help="Side of the square reference.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/track", show_default=True)
def track_cmd(closed_loop, compare, side, out_dir) -> None:
    """Follow a square with a swimmer whose magnetisation, drag and field calibration differ
    from the planner's model, under drift, noise and latency (track.png, track.json)."""
    from .planning import track
    from .plotting.planning import plot_tracking

    res = track(closed_loop=closed_loop, compare=compare, side=side)
    out = _out(out_dir)
    plot_tracking(res).savefig(out / "track.png", dpi=120)
    d = res.to_dict()
    _write_json(out / "track.json", d)
    for name, r in ((k, d[k]) for k in ("open_loop", "closed_loop") if k in d):
        m = r.get("metrics", r)
        if "max_cross_track_m" in m:
            click.echo(f"{name}: max cross-track {m['max_cross_track_m'] * 1e3:.3f} mm, RMS "
                       f"{m['rms_cross_track_m'] * 1e3:.3f} mm")
    click.echo(f"wrote track.png and track.json to {out}")


@main.group("lab", context_settings=CONTEXT)
def lab_group() -> None:
    """Hardware: the RoboClaw emulator (and, with real hardware, the drivers)."""


@lab_group.command("emulate", context_settings={"ignore_unknown_options": True,
                                              "help_option_names": []})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def lab_emulate_cmd(args) -> None:
    """Start the byte-level RoboClaw emulator on a pty and print its port (Ctrl-C stops it).
    Options are the emulator's own (``magswim lab emulate --help``)."""
    from .lab.emulator import main as emulator_main

    raise SystemExit(emulator_main(list(args)))


_LAB_MODULES = {"serial": "pyserial", "cv2": "opencv-python-headless", "magpylib": "magpylib"}


def _lab_import_error(exc: ImportError) -> str | None:
    """The one-line message for a missing ``lab`` extra (None if ``exc`` is something else)."""
    name = (exc.name or "").split(".")[0]
    if name in _LAB_MODULES:
        return (f"this command needs the 'lab' extra (missing module {name!r} from "
                f"{_LAB_MODULES[name]}): pip install 'magswim[lab]'")
    return None


def _fail(msg: str, code: int) -> None:
    click.echo(f"magswim run: {msg}", err=True)
    raise SystemExit(code)


@main.command("run", context_settings=CONTEXT)
@click.argument("experiment", type=click.Path(dir_okay=False), required=False)
@click.option("--hil", is_flag=True, default=None,
              help="Hardware in the loop: RoboClaw emulator, simulated swimmer and camera.")
@click.option("--virtual-clock", is_flag=True, default=False,
              help="With --hil: simulated time (every period exactly 1/rate_hz, whatever the "
                   "machine's load).")
@click.option("--duration", type=float, default=None, help="Run length [s].")
@click.option("--record", type=click.Path(), default=None,
              help="Run record: a new .jsonl file, or a directory (one file per run).")
@click.option("--debug", is_flag=True, default=False, help="Show the traceback of a failure.")
def run_cmd(experiment, hil, virtual_clock, duration, record, debug) -> None:
    """Run an experiment (TOML; examples/configs/experiment.toml) in real time: field schedule
    or controller -> coils -> RoboClaw, camera -> tracker, with a run record.

    Exit codes: 0 success, 1 the run failed (fault, E-stop, over-current, lost link), 2 the
    configuration or the command line is wrong (nothing ran), 130 aborted (Ctrl-C, SIGTERM,
    tracking not regained). Every failure ends in one line naming the cause and the record.
    """
    import traceback

    try:
        from .lab.experiment import load_experiment, run_from_config
    except ImportError as exc:
        msg = _lab_import_error(exc)
        if msg is None or debug:
            raise
        _fail(msg, 2)
    try:
        cfg = load_experiment(experiment, run__hil=hil, run__duration_s=duration,
                              run__record=record,
                              run__clock="virtual" if virtual_clock else None)
    except ImportError as exc:
        msg = _lab_import_error(exc)
        if msg is None or debug:
            raise
        _fail(msg, 2)
    except ValueError as exc:
        if debug:
            traceback.print_exc()
        _fail(f"configuration error: {exc}", 2)
    holder = {}
    try:
        res = run_from_config(cfg, on_start=lambda e: holder.setdefault("exp", e))
    except KeyboardInterrupt:  # Ctrl-C before the loop took over (warm-up, connect)
        _fail("aborted by Ctrl-C before the run started", 130)
    except ImportError as exc:
        msg = _lab_import_error(exc)
        if msg is None or debug:
            raise
        _fail(msg, 2)
    except Exception as exc:  # noqa: BLE001 - the one error boundary of `magswim run`
        if debug:
            traceback.print_exc()
        exp = holder.get("exp")
        where = getattr(exp, "record_path", None)
        if where is None and isinstance(exc, ValueError):
            _fail(f"configuration error: {exc}", 2)
        first = str(exc).splitlines()[0] if str(exc) else ""
        _fail(f"run fail: {type(exc).__name__}: {first}; record {where or '(none written)'}",
              1)
    j = res.jitter
    line = (f"run {res.status}: {res.n_samples} periods at {cfg.run.rate_hz:g} Hz, lateness "
            f"p99 {j.get('p99_ms', float('nan')):.3f} ms, max {j.get('max_ms', float('nan')):.3f}"
            f" ms; record {res.record}")
    if res.status == "success":
        click.echo(line)
        return
    _fail(f"{line}; reason: {res.reason}", res.exit_code)


@main.group("runs", context_settings=CONTEXT)
def runs_group() -> None:
    """Run records: list, show and plot what `magswim run` recorded."""


def _read_runs_or_exit(path) -> list:
    from .lab.record import list_runs

    try:
        return list_runs(path)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="RECORD") from None


@runs_group.command("list", context_settings=CONTEXT)
@click.argument("path", type=click.Path())
def runs_list_cmd(path) -> None:
    """One line per run in a record file or a directory of records."""
    runs = _read_runs_or_exit(path)
    if not runs:
        click.echo(f"no runs in {path}")
        return
    for r in runs:
        s = r.summary()
        started = (time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(s["started"]))
                   if s["started"] else "?")
        click.echo(f"{s['run'] or '?':<28} {started}  {s['status']:<10} "
                   f"{s['duration_s']:8.2f} s {s['samples']:7d} samples  {s['path']}")


def _one_run(record, run_id):
    runs = _read_runs_or_exit(record)
    if run_id is not None:
        runs = [r for r in runs if r.run_id == run_id]
    if not runs:
        raise click.BadParameter(f"no run {'with id ' + repr(run_id) + ' ' if run_id else ''}"
                                 f"in {record!r}", param_hint="RECORD")
    return runs


@runs_group.command("show", context_settings=CONTEXT)
@click.argument("record", type=click.Path())
@click.option("--run", "run_id", default=None, help="Run id (a file may hold several).")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable summary.")
def runs_show_cmd(record, run_id, as_json) -> None:
    """Status, reason, duration, samples, events and link health of each run in RECORD."""
    for r in _one_run(record, run_id):
        s = r.summary()
        if as_json:
            click.echo(json.dumps(s, default=json_default))
            continue
        click.echo(f"run {s['run']}  ({s['path']})")
        click.echo(f"  status    {s['status']}" + (f": {s['reason']}" if s["reason"] else ""))
        click.echo(f"  duration  {s['duration_s']:.3f} s, {s['samples']} samples, coils "
                   f"confirmed safe: {s['safe']}")
        lat = s["lateness"]
        if lat:
            click.echo(f"  lateness  mean {lat.get('mean_ms', 0):.3f} ms, p99 "
                       f"{lat.get('p99_ms', 0):.3f} ms, max {lat.get('max_ms', 0):.3f} ms")
        ev = ", ".join(f"{k} x{n}" for k, n in sorted(s["events"].items())) or "none"
        click.echo(f"  events    {ev}")
        lh = ", ".join(f"{k} {v}" for k, v in s["link_health"].items()) or "not recorded"
        click.echo(f"  link      {lh}")
        if s["truncated_lines"]:
            click.echo(f"  {s['truncated_lines']} line(s) cut off (killed while writing)")


@runs_group.command("plot", context_settings=CONTEXT)
@click.argument("record", type=click.Path())
@click.option("--run", "run_id", default=None, help="Run id (a file may hold several).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="PNG to write (default: next to the record, <run id>.png).")
def runs_plot_cmd(record, run_id, out_path) -> None:
    """Path, field and coil currents against time (PNG) for each run in RECORD."""
    from .plotting.lab import plot_run

    runs = _one_run(record, run_id)
    if out_path is not None and len(runs) > 1:
        raise click.BadParameter(f"{record!r} holds {len(runs)} runs; choose one with --run",
                                 param_hint="--out")
    for r in runs:
        stem = "".join(c if c.isalnum() or c in "-_." else "_" for c in str(r.run_id))
        dest = Path(out_path) if out_path else Path(r.path).with_name(f"{stem}.png")
        tmp = dest.with_name(dest.name + ".part.png")
        plot_run(r, tmp)
        tmp.replace(dest)
        click.echo(f"wrote {dest}")


@main.command("reproduce", context_settings=CONTEXT)
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/reproduce",
              show_default=True, help="Output folder for figures and the report.")
@click.option("--quick", is_flag=True, help="Shorter runs (for CI); the same computations.")
def reproduce_cmd(out_dir, quick) -> None:
    """Regenerate the paper's figures and numbers with a report (report.html, report.md,
    numbers.json), side by side with the paper's values."""
    from rich.progress import Progress

    from .reproduce import run_reproduction

    cmd = "magswim reproduce" + (" --quick" if quick else "") + f" --out {out_dir}"
    with Progress(transient=True) as bar:
        task = bar.add_task("reproducing", total=1)

        def progress(i, n, name):
            bar.update(task, total=n, completed=i, description=name)

        numbers = run_reproduction(out_dir, quick=quick, progress=progress, command=cmd)
    n_rows = sum(len(s["rows"]) for s in numbers["sections"].values())
    click.echo(f"{len(numbers['sections'])} sections, {n_rows} compared values; wrote "
               f"report.html, report.md and numbers.json to {out_dir}")


if __name__ == "__main__":  # pragma: no cover
    main()
