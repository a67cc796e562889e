"""``magswim design``: magnetisation design (paper, section IV-C) on the dimensionless swimmer:
the (c1, c2) sweep and the stability map over (Mn_1, c2/c1), with their shared model, store and
scheduler options (:func:`_design_model_opts`)."""

from __future__ import annotations

import math

import click

from .boundary import CONTEXT, _Group
from .checks import _integer, _number, _show
from .outputs import _check_writable, _Outputs, _savefig, _write_json
from .running import _work

_DESIGN_MODEL_OPTS = [
    click.option("--hydro", type=click.Choice(["rft", "sbt"]), default="rft",
                 show_default=True,
                 help="Resistive force theory (drag ratio 1/2, the paper's) or nonlocal slender "
                      "body (links L/a = 20; each cell on its own, about 4 ms a sweep cell of "
                      "12 periods)."),
    click.option("--wall-gap", type=float, default=None,
                 help="With --hydro sbt: a plane wall this far below the swimming plane, in "
                      "link lengths (> 0.05, the links' radius)."),
    click.option("--cargo-radius", type=float, default=None,
                 help="Every cell carries a spherical cargo of this radius, in link lengths (0 "
                      "to 10; at most half of --wall-gap). With rft a Stokes sphere, the links' "
                      "drag that of slender links L/a = 20 in the same fluid."),
    click.option("--cargo-end", type=click.Choice(["tail", "head"]), default="tail",
                 show_default=True, help="Where the cargo sits (with --cargo-radius)."),
    click.option("--store", default=None,
                 help="zarr store (a folder): resumable, each chunk written once; an "
                      "interrupted run resumes from it."),
    click.option("--scheduler", default=None,
                 help="Run on Dask: 'local' (LocalCluster) or tcp://HOST:PORT."),
]


def _design_model_opts(f):
    """``--hydro``, ``--wall-gap``, ``--cargo-radius``, ``--cargo-end``, ``--store`` and
    ``--scheduler`` of the dimensionless design commands (lengths in link lengths), checked by
    :func:`_check_design_model`."""
    for opt in reversed(_DESIGN_MODEL_OPTS):
        f = opt(f)
    return f


def _check_design_model(hydro, wall_gap, cargo_radius, store, scheduler) -> None:
    """:func:`_design_model_opts`' values, one line each, before any work."""
    if wall_gap is not None:
        if hydro != "sbt":
            raise ValueError(f"--wall-gap needs --hydro sbt (with rft at the drag ratio 1/2 a "
                             f"wall only rescales time here), got --hydro {hydro}")
        _number("--wall-gap", wall_gap, gt=0.05, le=1e4)
    if cargo_radius is not None:
        _number("--cargo-radius", cargo_radius, gt=0, le=10)
        if wall_gap is not None and wall_gap < 2 * cargo_radius:
            raise ValueError(f"--wall-gap must be >= 2 x --cargo-radius = {2 * cargo_radius:g} "
                             f"(the sphere well above the wall), got {_show(wall_gap)}")
    if store is not None:
        _check_writable(store, "--store")
    if scheduler is not None and not (scheduler in ("local", "processes", "serial")
                                      or scheduler.startswith("tcp://")):
        raise ValueError(f"--scheduler must be 'local' or tcp://HOST:PORT, got {scheduler!r}")


@click.group("design", cls=_Group, context_settings=CONTEXT)
def design_group() -> None:
    """Magnetisation design (paper, section IV-C): the (c1, c2) sweep and the stability map
    over (Mn_1, c2/c1)."""


@design_group.command("sweep", context_settings=CONTEXT)
@click.option("--n", "n", type=int, default=40, show_default=True,
              help="Grid points per axis (2 to 1000).")
@click.option("--c-max", type=float, default=1.0, show_default=True,
              help="Largest magneto-viscous number c_i on the grid (> 0.02, at most 100).")
@click.option("--max-ratio", type=float, default=2.0, show_default=True,
              help="Fabrication limit on c2/c1 (the paper: 2), >= 1; 0 for none.")
@click.option("--periods", type=int, default=20, show_default=True,
              help="Forcing periods per cell (2 to 10000).")
@click.option("--objective", type=click.Choice(["speed", "efficiency"]), default="speed",
              show_default=True,
              help="Maximise the per-cycle displacement, or the Lighthill efficiency.")
@_design_model_opts
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/design", show_default=True)
def design_sweep_cmd(n, c_max, max_ratio, periods, objective, hydro, wall_gap, cargo_radius,
                     cargo_end, store, scheduler, out_dir) -> None:
    """Brute-force (c1, c2) sweep of the steady per-cycle displacement and the Lighthill
    efficiency under (1, sin wt); the best cell by --objective, refined locally for speed
    (design_sweep.png, design_sweep.json)."""
    import numpy as np

    from ..design import sweep_magnetizations
    from ..plotting.analysis import plot_design_heatmap

    _integer("--n", n, 2, 1000)
    _number("--c-max", c_max, gt=0.02, le=100)
    mr = float(max_ratio)
    if not (mr == 0 or (math.isfinite(mr) and mr >= 1)):
        raise ValueError(f"--max-ratio must be 0 (no limit) or >= 1 and finite, got {_show(mr)}")
    _integer("--periods", periods, 2, 10000)
    _check_design_model(hydro, wall_gap, cargo_radius, store, scheduler)
    grid = np.linspace(0.02, c_max, n)
    outs = _Outputs(out_dir)
    res = _work(lambda progress: sweep_magnetizations(
        grid, grid, max_ratio=mr or None, periods=periods, objective=objective, hydro=hydro,
        wall_gap=wall_gap, cargo_radius=cargo_radius, cargo_end=cargo_end, store=store,
        scheduler=scheduler, progress=progress), "sweep",
        kind="count", unit="cells")
    with outs:
        _savefig(plot_design_heatmap(res), outs.path("design_sweep.png"))
        _write_json(outs.path("design_sweep.json"), res.to_dict())
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@design_group.command("stability", context_settings=CONTEXT)
@click.option("--field", "field_kind", type=click.Choice(["classic", "rotating"]),
              default="classic", show_default=True,
              help="The paper's (1, sin wt) or a rotating (cos wt, sin wt) field, times B0.")
@click.option("--mn-min", type=float, default=0.02, show_default=True,
              help="Smallest Mn_1 (> 0).")
@click.option("--mn-max", type=float, default=2.0, show_default=True,
              help="Largest Mn_1 (> --mn-min, at most 1000).")
@click.option("--n-mn", type=int, default=25, show_default=True,
              help="Mn_1 values, log-spaced (2 to 400).")
@click.option("--ratio-min", type=float, default=0.25, show_default=True,
              help="Smallest magnetisation ratio c2/c1 (> 0).")
@click.option("--ratio-max", type=float, default=4.0, show_default=True,
              help="Largest c2/c1 (> --ratio-min, at most 1000).")
@click.option("--n-ratio", type=int, default=16, show_default=True,
              help="c2/c1 values, evenly spaced (2 to 400).")
@click.option("--transient-periods", type=int, default=200, show_default=True,
              help="Periods simulated towards each orbit before Newton (1 to 100000).")
@_design_model_opts
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/design", show_default=True)
def design_stability_cmd(field_kind, mn_min, mn_max, n_mn, ratio_min, ratio_max, n_ratio,
                         transient_periods, hydro, wall_gap, cargo_radius, cargo_end, store,
                         scheduler, out_dir) -> None:
    """Stability map: Floquet multipliers of the periodic orbit over (Mn_1, c2/c1), which
    cells follow the field and where they step out (stability_map.png, stability_map.json)."""
    import numpy as np

    from ..design import stability_map
    from ..plotting.analysis import plot_stability_map

    _number("--mn-min", mn_min, gt=0, le=1000)
    _number("--mn-max", mn_max, gt=mn_min, le=1000)
    _integer("--n-mn", n_mn, 2, 400)
    _number("--ratio-min", ratio_min, gt=0, le=1000)
    _number("--ratio-max", ratio_max, gt=ratio_min, le=1000)
    _integer("--n-ratio", n_ratio, 2, 400)
    _integer("--transient-periods", transient_periods, 1, 100000)
    _check_design_model(hydro, wall_gap, cargo_radius, store, scheduler)
    mn = np.geomspace(mn_min, mn_max, n_mn)
    ratio = np.linspace(ratio_min, ratio_max, n_ratio)
    outs = _Outputs(out_dir)
    res = _work(lambda progress: stability_map(
        mn, ratio, field=field_kind, transient_periods=transient_periods, hydro=hydro,
        wall_gap=wall_gap, cargo_radius=cargo_radius, cargo_end=cargo_end, store=store,
        scheduler=scheduler, progress=progress), "stability map", kind="count", unit="cells")
    inside = bool(mn_min <= 0.1 <= mn_max and ratio_min <= 2.0 <= ratio_max)
    with outs:
        _savefig(plot_stability_map(res, mark=(0.1, 2.0, "the paper's swimmer (Mn_1 = 0.1, "
                                               "c2/c1 = 2)") if inside else None),
                 outs.path("stability_map.png"))
        _write_json(outs.path("stability_map.json"), res.to_dict())
    click.echo(f"{int(res.following.sum())} of {res.following.size} cells follow the "
               f"{field_kind} field; wrote {', '.join(outs.names)} to {outs.dir}")
