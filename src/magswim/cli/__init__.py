"""The ``magswim`` command line: a thin skin over the Python API (parse, validate, call, write).

Every command keeps one contract, kept by one error boundary
(:class:`magswim.cli.boundary._Command`):

* bad input: one line naming the option, the value and the allowed range, exit code 2, before
  any progress bar is drawn or any file is written;
* a failure while running: one line, exit code 1; ``magswim --debug COMMAND ...`` (or the
  command's own ``--debug``) prints the traceback as well;
* Ctrl-C: the command stops within about a second, removes the outputs it had not finished and
  exits with code 130. The work runs in a worker thread (:func:`magswim.cli.running._work`)
  while the main thread waits, draws the progress bar and sees Ctrl-C at once (the batched
  compiled kernels release the interpreter; a single trajectory is integrated in short
  segments). The abandoned worker ends with the process. A Ctrl-C or SIGTERM that arrives after
  the command finished (its outputs in place, the interpreter cleaning up) keeps the command's
  own exit code (:func:`magswim.cli.boundary._end_quietly`);
* outputs are written under temporary names in ``--out`` and renamed to their final names once
  all of them are complete (:class:`magswim.cli.outputs._Outputs`).

``magswim COMMAND --help`` documents each command.

This module is the ``magswim`` group itself (:func:`main`, the console script) with its
commands, one module per command group: :mod:`.package` (presets, warmup, reproduce),
:mod:`.simulate`, :mod:`.geometry`, :mod:`.analysis` (stability, continue, basins, response,
selectivity), :mod:`.design`, :mod:`.planning` (plan, track), :mod:`.lab` (lab, run, runs) and
:mod:`.hydro`. They share :mod:`.boundary` (the error and signal boundary), :mod:`.running`
(the worker thread and progress bar), :mod:`.outputs`, :mod:`.checks` (input checks) and
:mod:`.options` (the paper's swimmer's options).
"""

from __future__ import annotations

import click

from .. import __version__
from . import analysis, design, geometry, hydro, lab, package, planning, simulate
from .boundary import CONTEXT, _Group, _set_debug

__all__ = ["main"]


@click.group("magswim", cls=_Group, context_settings=CONTEXT)
@click.version_option(__version__, prog_name="magswim")
@click.option("--debug", is_flag=True, default=False, expose_value=False, is_eager=True,
              callback=_set_debug, help="Print the traceback of any failure.")
def main() -> None:
    """magswim: design, simulate and drive ferromagnetic low-Reynolds-number swimmers.

    Units on the command line are lab units (mm, mT, Hz, Pa s, A/m); the Python API is SI.

    Exit codes: 0 success, 1 a failure while running, 2 bad input (nothing ran, nothing was
    written), 130 interrupted (Ctrl-C; unfinished outputs removed).

    The first run after an install compiles the numerical kernels (cached for later runs); a
    line on stderr says so, and one line per compiled kernel shows the progress. 'magswim
    warmup' compiles them all at once, on every core.
    """
    from .._compile import announce_compiles

    announce_compiles()


for _cmd in (package.presets_cmd, package.warmup_cmd, simulate.simulate_cmd,
             geometry.geometry_group, analysis.stability_cmd, analysis.continue_cmd,
             analysis.basins_cmd, design.design_group, analysis.response_cmd,
             analysis.selectivity_cmd, planning.plan_group, planning.track_cmd, lab.lab_group,
             lab.run_cmd, lab.runs_group, hydro.hydro_group, package.reproduce_cmd):
    main.add_command(_cmd)  # the order of registration ('magswim --help' sorts them)
del _cmd
