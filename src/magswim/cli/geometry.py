"""``magswim geometry``: geometric control (paper, section IV A-C): the curl J map with loops,
control synthesis for a loop, and the search for loops that swim along a direction."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .boundary import CONTEXT, _Group
from .checks import _integer, _number
from .outputs import _Outputs, _savefig, _write_json
from .running import _work


@click.group("geometry", cls=_Group, context_settings=CONTEXT)
def geometry_group() -> None:
    """Geometric control (paper, section IV A-C): curl J, loops, control synthesis, loop search."""


def _loops_option(text: str) -> list:
    from ..geometry import resolve_loop

    names = [x.strip() for x in text.split(",") if x.strip()]
    out = []
    for name in names:
        try:
            out.append((name, resolve_loop(name)))
        except ValueError as exc:
            raise ValueError(f"--loops: {exc}") from None
    return out


@geometry_group.command("curl", context_settings=CONTEXT)
@click.option("--n", "n", type=int, default=361, show_default=True, help="Grid points per axis.")
@click.option("--loops", default="red,black", show_default=True,
              help="Comma-separated loops to overlay (red, black, or files).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/geometry",
              show_default=True)
def geometry_curl_cmd(n, loops, out_dir) -> None:
    """curl J of the paper's swimmer over [-pi, 2pi]^2 with loops (curl.png, curl.json)."""
    from ..geometry import body_frame_curl, curl_map, default_swimmer
    from ..plotting.geometry import plot_body_frame_curl, plot_curl

    _integer("--n", n, 11, 2001)
    lps = _loops_option(loops)
    outs = _Outputs(out_dir)
    grid, body = _work(lambda p: (curl_map(n=n), body_frame_curl(default_swimmer()[0])),
                       "curl J")
    with outs:
        _savefig(plot_curl(grid, lps), outs.path("curl.png"), dpi=130)
        _write_json(outs.path("curl.json"), grid.to_dict(include_arrays=False))
        _savefig(plot_body_frame_curl(body), outs.path("curl_body.png"), dpi=130)
        _write_json(outs.path("curl_body.json"), body.to_dict())
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@geometry_group.command("synthesize", context_settings=CONTEXT)
@click.option("--loop", "loop", default="red", show_default=True,
              help="red, black, or a CSV/JSON file of theta1, theta2 samples over one cycle.")
@click.option("--cutoff", type=float, default=1.0, show_default=True,
              help="Low-pass cutoff (harmonics kept, 1 to 100) of the paper's filtering.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/geometry",
              show_default=True)
def geometry_synthesize_cmd(loop, cutoff, out_dir) -> None:
    """Field u = H^-1 theta_dot for a loop: singular crossings, filtered input, Stokes vs
    simulated displacement (synthesize_LOOP.png/.json, control_LOOP.png)."""
    from ..geometry import resolve_loop, synthesize_loop
    from ..plotting.geometry import plot_control, plot_loop_report

    _number("--cutoff", cutoff, ge=1, le=100)
    try:
        resolve_loop(loop)
    except ValueError as exc:
        raise ValueError(f"--loop: {exc}") from None
    outs = _Outputs(out_dir)
    rep = _work(lambda p: synthesize_loop(loop, cutoff=cutoff), "synthesis")
    stem = Path(loop).stem if loop not in ("red", "black") else loop
    with outs:
        _savefig(plot_loop_report(rep), outs.path(f"synthesize_{stem}.png"))
        _savefig(plot_control(rep.synthesis), outs.path(f"control_{stem}.png"))
        _write_json(outs.path(f"synthesize_{stem}.json"), rep.to_dict())
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@geometry_group.command("search", context_settings=CONTEXT)
@click.option("--direction", default="x", show_default=True,
              help="Wanted displacement direction: x, y, -x, -y, an angle with its unit like "
                   "30deg or 0.5rad, or a vector like 1,1.")
@click.option("--modes", "n_modes", type=int, default=0, show_default=True,
              help="Extra Fourier modes beyond the ellipse (0 to 8).")
@click.option("--starts", "n_starts", type=int, default=8, show_default=True,
              help="Random starts (1 to 1000).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/geometry",
              show_default=True)
def geometry_search_cmd(direction, n_modes, n_starts, out_dir) -> None:
    """Loops that maximise displacement per cycle along a direction, |u| bounded
    (search.png, search.json)."""
    from ..geometry import curl_map, search
    from ..geometry.search import parse_direction
    from ..plotting.geometry import plot_curl

    d = parse_direction(direction, unitless="error", name="--direction")
    _integer("--modes", n_modes, 0, 8)
    _integer("--starts", n_starts, 1, 1000)
    outs = _Outputs(out_dir)
    res, grid = _work(lambda p: (search(d, n_modes=n_modes, n_starts=n_starts),
                                 curl_map(n=241)), "loop search")
    with outs:
        _savefig(plot_curl(grid, [("best", res.loop)]), outs.path("search.png"))
        _write_json(outs.path("search.json"), res.to_dict())
    angle = math.degrees(math.atan2(d[1], d[0]))
    click.echo(f"direction {angle:.4g} deg: {res.along * 1e3:.4g} mm per cycle; wrote "
               f"{', '.join(outs.names)} to {outs.dir}")
