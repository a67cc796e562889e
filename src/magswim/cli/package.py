"""The commands about the package as a whole: ``magswim presets`` (the named scenarios),
``magswim warmup`` (compile every numerical kernel now) and ``magswim reproduce`` (the paper's
figures and numbers with a report)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import click

from .boundary import CONTEXT, _Command
from .checks import _integer
from .outputs import _Outputs
from .running import _work


@click.command("presets", cls=_Command, context_settings=CONTEXT)
def presets_cmd() -> None:
    """List the named scenarios usable with 'magswim simulate --preset'."""
    from ..presets import PRESETS, get_preset

    for name in PRESETS:
        click.echo(f"{name:20s} {get_preset(name).description}")


@click.command("warmup", cls=_Command, context_settings=CONTEXT)
@click.option("--jobs", type=int, default=None,
              help="Worker processes, 1-64 [default: every core].")
def warmup_cmd(jobs) -> None:
    """Compile every numerical kernel now (a fresh install's first runs then start at once).

    The kernels go to numba's on-disk cache (NUMBA_CACHE_DIR, else the package's __pycache__
    folders); a second warmup finds them there and compiles nothing. One line per task.
    """
    from ..warmup import TASKS, warmup

    if jobs is not None:
        _integer("--jobs", jobs, 1, 64)
    n_jobs = min(jobs or (os.cpu_count() or 1), len(TASKS))
    click.echo(f"magswim warmup: {len(TASKS)} tasks on {n_jobs} worker"
               f"{'s' if n_jobs > 1 else ''}")
    tic = time.perf_counter()

    def show(task, done, total):
        what = (f"{task.kernels} kernels compiled in {task.compile_s:.1f} s" if task.kernels
                else "already compiled (cached)")
        click.echo(f"  [{done}/{total}] {task.name:12s} {what} ({task.what})")

    rows = warmup(n_jobs, progress=show)
    total = sum(r.kernels for r in rows)
    click.echo(f"magswim warmup: done in {time.perf_counter() - tic:.1f} s, {total} kernels "
               "compiled")


@click.command("reproduce", cls=_Command, context_settings=CONTEXT)
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="magswim-out/reproduce",
              show_default=True, help="Output folder for figures and the report.")
@click.option("--quick", is_flag=True, help="Shorter runs (for CI); the same computations.")
@click.option("--jobs", type=int, default=None,
              help="Processes sharing the sections, 1-64 [default: 2 on 2+ cores].")
def reproduce_cmd(out_dir, quick, jobs) -> None:
    """Regenerate the paper's figures and numbers with a report (report.html, report.md,
    numbers.json), side by side with the paper's values."""
    if jobs is not None:
        _integer("--jobs", jobs, 1, 64)
    import shutil
    import tempfile

    import matplotlib

    from ..reproduce import run_reproduction

    matplotlib.use("Agg")  # the figures are drawn in the worker thread, for files only
    outs = _Outputs(out_dir)
    cmd = "magswim reproduce" + (" --quick" if quick else "") + f" --out {out_dir}"
    # the report is written into a hidden folder inside --out and its files are moved to their
    # places at the end (the report refers to its figures by name, relative to itself)
    stage = Path(tempfile.mkdtemp(prefix=".reproduce-partial-", dir=outs.folder()))
    try:
        numbers = _work(lambda progress: run_reproduction(
            stage, quick=quick, command=cmd, jobs=jobs,
            progress=lambda i, n, name: progress(i, n, name)), "reproducing", kind="count",
            unit="sections")
        with outs:
            for f in sorted(stage.iterdir()):
                if f.is_file():
                    f.replace(outs.path(f.name))
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        outs.discard()
        raise
    shutil.rmtree(stage, ignore_errors=True)
    n_rows = sum(len(s["rows"]) for s in numbers["sections"].values())
    click.echo(f"{len(numbers['sections'])} sections, {n_rows} compared values; wrote "
               f"report.html, report.md and numbers.json to {outs.dir}")
