"""``magswim hydro``: hydrodynamics beyond resistive force theory: the paper's swimmer under
RFT, slender body and slender body above a wall (``compare``), and towing a spherical cargo
(``cargo``)."""

from __future__ import annotations

import math

import click

from .boundary import CONTEXT, _Group
from .checks import _integer
from .outputs import _Outputs, _savefig, _write_json
from .running import _work


@click.group("hydro", cls=_Group, context_settings=CONTEXT)
def hydro_group() -> None:
    """Hydrodynamics beyond resistive force theory (slender body, the wall)."""


@hydro_group.command("compare", context_settings=CONTEXT)
@click.option("--gaps", "n_gaps", type=int, default=8, show_default=True,
              help="Wall gaps, log-spaced from 2 link radii to 4 link lengths (2 to 40).")
@click.option("--periods", type=int, default=30, show_default=True,
              help="Periods from rest before measuring (4 to 1000).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/hydro", show_default=True)
def hydro_compare_cmd(n_gaps, periods, out_dir) -> None:
    """The paper's swimmer under RFT (the paper's drag ratio, and slender-body coefficients),
    nonlocal slender body and slender body above a wall: displacement per cycle, limit cycle,
    multipliers and the rectangle's closure error against the gap (hydro_compare.png,
    hydro_compare.json)."""
    import numpy as np

    from ..analysis.hydro_compare import compare_hydrodynamics
    from ..plotting.analysis import plot_hydro_comparison
    from ..presets import PAPER

    _integer("--gaps", n_gaps, 2, 40)
    _integer("--periods", periods, 4, 1000)
    a, L = PAPER.link_radius, PAPER.link_length
    gaps = np.geomspace(2 * a, 4 * L, n_gaps)
    outs = _Outputs(out_dir)
    cmp = _work(lambda progress: compare_hydrodynamics(gaps, transient=periods,
                                                       progress=progress),
                "comparing", kind="count", unit="models")
    with outs:
        _savefig(plot_hydro_comparison(cmp), outs.path("hydro_compare.png"))
        _write_json(outs.path("hydro_compare.json"), cmp.to_dict())
    for name, r in cmp.free.items():
        click.echo(f"{name:10s} {r.displacement * 1e3:.4f} mm per cycle, multiplier "
                   f"{r.multipliers[0]:.4g}, rectangle closure {r.rectangle_closure * 1e3:.3f} mm")
    near = cmp.wall[0]
    g10 = (f"{cmp.gap_10_percent * 1e3:.3g} mm" if cmp.gap_10_percent
           else "no gap computed")
    click.echo(f"wall at {near.gap * 1e3:.3g} mm: {near.displacement * 1e3:.4f} mm per cycle "
               f"({near.displacement / cmp.free['sbt'].displacement - 1:+.1%}); 10 % change at "
               f"{g10}")
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")


@hydro_group.command("cargo", context_settings=CONTEXT)
@click.option("--radii-mm", "radii", default="0.1,0.25,0.5,1,2", show_default=True,
              help="Cargo radii [mm], comma-separated, each in (0, 10].")
@click.option("--model", type=click.Choice(["rft-paper", "sbt"]), default="rft-paper",
              show_default=True, help="RFT with the paper's drag ratio, or nonlocal slender body.")
@click.option("--end", type=click.Choice(["tail", "head"]), default="tail", show_default=True,
              help="Where the sphere sits: beyond link 2, or before the free end of link 1.")
@click.option("--periods", type=int, default=12, show_default=True,
              help="Periods from rest (3 to 1000); the last one is measured.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False),
              default="magswim-out/hydro", show_default=True)
def hydro_cargo_cmd(radii, model, end, periods, out_dir) -> None:
    """Towing speed of the paper's swimmer against the radius of a spherical cargo at one end
    (cargo.png, cargo.json)."""
    import matplotlib.pyplot as plt
    import numpy as np

    from ..analysis.hydro_compare import towing_speeds

    try:
        r_mm = [float(x) for x in radii.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--radii-mm must be comma-separated numbers in mm, got {radii!r}"
                         ) from None
    if not r_mm or any(not (0 < x <= 10) or not math.isfinite(x) for x in r_mm):
        raise ValueError(f"--radii-mm must be numbers in (0, 10] mm, got {radii!r}")
    _integer("--periods", periods, 3, 1000)
    outs = _Outputs(out_dir)
    res = _work(lambda progress: towing_speeds(np.array(r_mm) * 1e-3, model=model, end=end,
                                               periods=periods), "towing")
    fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
    ax.plot(res.radii * 1e3, res.speed * 1e3, "o-", label=f"with a {end} cargo")
    ax.axhline(res.free_speed * 1e3, color="0.5", ls="--", label="no cargo")
    ax.set(xlabel="cargo radius a [mm]", ylabel="steady speed [mm/s]",
           title=f"The paper's swimmer towing a sphere ({model}; links 5 mm, 3 mT, 1 Hz)")
    ax.title.set_fontsize(9)
    ax.set_xscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    with outs:
        _savefig(fig, outs.path("cargo.png"))
        _write_json(outs.path("cargo.json"), res.to_dict())
    click.echo(f"no cargo: {res.free_speed * 1e3:.4f} mm/s; " + ", ".join(
        f"a = {a * 1e3:g} mm: {v * 1e3:.4f} mm/s" for a, v in zip(res.radii, res.speed,
                                                                   strict=True)))
    click.echo(f"wrote {', '.join(outs.names)} to {outs.dir}")
