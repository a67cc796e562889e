"""The ``magswim`` command line: a thin skin over the Python API (parse, validate, call, write).

Every command keeps one contract, kept by one error boundary (:class:`_Command`):

* bad input: one line naming the option, the value and the allowed range, exit code 2, before
  any progress bar is drawn or any file is written;
* a failure while running: one line, exit code 1; ``magswim --debug COMMAND ...`` (or the
  command's own ``--debug``) prints the traceback as well;
* Ctrl-C: the command stops within about a second, removes the outputs it had not finished and
  exits with code 130. The work runs in a worker thread (:func:`_work`) while the main thread
  waits, draws the progress bar and sees Ctrl-C at once (the batched compiled kernels release the
  interpreter; a single trajectory is integrated in short segments). The abandoned worker ends
  with the process. A Ctrl-C or SIGTERM that arrives after the command finished (its outputs
  in place, the interpreter cleaning up) keeps the command's own exit code
  (:func:`_end_quietly`);
* outputs are written under temporary names in ``--out`` and renamed to their final names once
  all of them are complete (:class:`_Outputs`).

``magswim COMMAND --help`` documents each command.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from . import __version__
from ._json import json_default

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
_DEBUG_KEY = "magswim.debug"


# ------------------------------------------------------------------------ the error boundary
class _State:
    """Process-wide CLI state: whether this process is the ``magswim`` program itself (so it
    may end at once after Ctrl-C, leaving abandoned workers behind) and those workers."""

    toplevel = False
    interrupted = False
    cause = "Ctrl-C"  # what interrupted the command: Ctrl-C (SIGINT) or SIGTERM
    abandoned: list[threading.Thread] = []
    finished: int | None = None  # the exit code, once the command is over


def _on_sigterm(signum, frame) -> None:
    """SIGTERM ends a command as Ctrl-C does (exit 130, unfinished outputs removed)."""
    _State.cause = "SIGTERM"
    raise KeyboardInterrupt


def _end_quietly(code: int) -> None:
    """The command is over and its outputs are in place: a Ctrl-C or SIGTERM during the
    interpreter's clean-up must not turn its exit code into a death by signal.

    Until the ``atexit`` callbacks have run, a signal ends the process at once with ``code``
    (after stopping any child process left, as the skipped callbacks would); from then on
    (the interpreter resets Python-level handlers to the default action before it frees its
    modules, so a signal would kill the process) both signals are ignored.
    """
    def finished(signum, frame):
        _stop_children()  # what the skipped clean-up would have ended (pool workers)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)

    _State.finished = code
    signal.signal(signal.SIGINT, finished)
    signal.signal(signal.SIGTERM, finished)


def _ignore_late_signals() -> None:
    """The last ``atexit`` callback of a finished command: see :func:`_end_quietly`."""
    if _State.finished is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


atexit.register(_ignore_late_signals)  # registered on import: it runs after later modules' own


class _Interrupted(BaseException):
    """Raised inside a worker whose command was interrupted (at its next progress report)."""


def _debug(ctx: click.Context | None) -> bool:
    return bool(ctx is not None and ctx.meta.get(_DEBUG_KEY))


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _print_traceback(exc: BaseException) -> None:
    import traceback

    traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)


def _stop_children() -> None:
    """Kill the processes this command started (process pools, ffmpeg), when this process is
    the ``magswim`` program: they would otherwise finish their current task first."""
    if not _State.toplevel:
        return
    me = os.getpid()
    children: dict[int, list[int]] = {}
    try:
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            try:
                with open(f"/proc/{d}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(d))
    except OSError:  # no /proc: the multiprocessing children at least
        import multiprocessing

        for p in multiprocessing.active_children():
            p.kill()
        return
    todo, found = [me], []
    while todo:
        for c in children.get(todo.pop(), []):
            found.append(c)
            todo.append(c)
    for pid in found:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _plain(text: str | None) -> str | None:
    """Help text without reST inline markup: ``x`` and `x` are shown as 'x'."""
    if not text:
        return text
    import re

    return re.sub(r"`([^`]+)`", r"'\1'", re.sub(r"``([^`]+)``", r"'\1'", text))


class _InputError(click.ClickException):
    """Bad input found by a command: one line, exit code 2."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, ctx: click.Context | None = None):
        super().__init__(message)
        self.ctx = ctx


class _Command(click.Command):
    """A command inside the shared error boundary, with a ``--debug`` flag.

    ValueError (bad input) -> one line, exit 2; any other exception -> one line, exit 1;
    KeyboardInterrupt -> one line, exit 130 (after the command removed its unfinished outputs).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.help, self.short_help = _plain(self.help), _plain(self.short_help)
        for p in self.params:
            if isinstance(p, click.Option):
                p.help = _plain(p.help)
        own = any(p.name == "debug" for p in self.params)
        if not own and not self.context_settings.get("ignore_unknown_options"):
            self.params.append(click.Option(
                ["--debug"], is_flag=True, default=False, expose_value=False, is_eager=True,
                callback=_set_debug, help="Print the traceback of a failure."))

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (click.ClickException, click.exceptions.Exit, click.Abort):
            raise
        except KeyboardInterrupt as exc:
            _State.interrupted = True
            _stop_children()
            if _debug(ctx):
                _print_traceback(exc)
            click.echo(f"{ctx.command_path}: interrupted ({_State.cause}); unfinished outputs "
                       "removed", err=True)
            raise SystemExit(EXIT_INTERRUPTED) from None
        except ValueError as exc:
            if not getattr(exc, "during_run", False):  # (a swimmer folding mid-run is no input)
                if _debug(ctx):
                    _print_traceback(exc)
                raise _InputError(_one_line(exc), ctx) from None
            self._failed(ctx, exc)
        except Exception as exc:  # noqa: BLE001 - the one error boundary of the CLI
            self._failed(ctx, exc)

    @staticmethod
    def _failed(ctx: click.Context, exc: BaseException):
        """A failure while running: one line, exit code 1."""
        if _debug(ctx):
            _print_traceback(exc)
        text = str(exc).strip()
        first = text.splitlines()[0] if text else ""
        hint = "" if _debug(ctx) else " (--debug shows the traceback)"
        click.echo(f"{ctx.command_path}: failed: {type(exc).__name__}"
                   f"{': ' + first if first else ''}{hint}", err=True)
        raise SystemExit(EXIT_FAILED) from None


def _set_debug(ctx: click.Context, param, value) -> None:
    if value:
        ctx.meta[_DEBUG_KEY] = True


class _Group(click.Group):
    """The ``magswim`` group: subcommands are :class:`_Command` (subgroups :class:`_Group`),
    and every error ends in one line on stderr."""

    command_class = _Command
    group_class = type

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.help, self.short_help = _plain(self.help), _plain(self.short_help)

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True,
             **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        _State.toplevel = args is None
        if _State.toplevel and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, _on_sigterm)
        prog_name = prog_name or "magswim"  # also under python -m magswim.cli
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else 0
        except click.exceptions.NoArgsIsHelpError as exc:
            exc.show()
            code = exc.exit_code
        except click.ClickException as exc:
            where = exc.ctx.command_path if getattr(exc, "ctx", None) else (
                prog_name or "magswim")
            hint = f" (see '{where} -h')" if isinstance(exc, click.UsageError) else ""
            click.echo(f"{where}: {_one_line(exc.format_message())}{hint}", err=True)
            code = exc.exit_code
        except click.Abort:  # Ctrl-C outside a command (while parsing)
            click.echo(f"{prog_name or 'magswim'}: interrupted ({_State.cause})", err=True)
            code = EXIT_INTERRUPTED
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if exc.code is not None and not isinstance(exc.code, int):
                click.echo(str(exc.code), err=True)
        if _State.toplevel and (_State.interrupted or
                                any(t.is_alive() for t in _State.abandoned)):
            # interrupted (a worker may still be inside compiled code): end now, without the
            # interpreter's clean-up of its modules (about a second); the outputs are cleaned
            if _State.interrupted:
                _stop_children()  # again: a pool may have replaced the workers killed before
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        if _State.toplevel and threading.current_thread() is threading.main_thread():
            _end_quietly(code)
        sys.exit(code)


# ------------------------------------------------------------------------ running the work
def _progress_bar(kind: str, unit: str):
    """A rich progress bar on stderr: ``kind`` "fraction" (percent) or "count" (done / total
    ``unit`` and the rate)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    cols: list = [TextColumn("[bold]{task.description}"), BarColumn()]
    if kind == "count":
        cols += [MofNCompleteColumn(), TextColumn(unit), TextColumn("{task.fields[rate]}")]
    else:
        cols += [TaskProgressColumn()]
    cols += [TimeElapsedColumn(), TimeRemainingColumn()]
    return Progress(*cols, console=Console(stderr=True), transient=True)


def _work(fn: Callable[[Callable], Any], label: str, *, kind: str = "fraction",
          unit: str = "") -> Any:
    """Run ``fn(progress)`` in a worker thread and return its result (or raise its exception).

    The main thread waits in short steps, so Ctrl-C (a KeyboardInterrupt in the main thread)
    stops the command at once; the worker is told to stop at its next progress report and is
    otherwise abandoned (it ends with the process). The progress bar is drawn from the first
    report on, so errors found before any work (the library's own validation) come first.

    ``progress(done, total=None, description=None)``: counts or a fraction (``total`` 1).
    """
    state: dict = {"done": None, "total": None, "desc": None}
    box: dict = {}
    cancel = threading.Event()
    finished = threading.Event()

    def progress(done, total=None, description=None):
        if cancel.is_set():
            raise _Interrupted
        state["done"], state["total"] = done, total if total is not None else state["total"]
        if description is not None:
            state["desc"] = description

    def run():
        try:
            box["result"] = fn(progress)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            box["error"] = exc
        finally:
            finished.set()

    worker = threading.Thread(target=run, name=f"magswim {label}", daemon=True)
    bar = task = None
    tic = time.monotonic()
    worker.start()
    try:
        while not finished.wait(0.1):
            if state["done"] is None:
                continue
            if bar is None:
                bar = _progress_bar(kind, unit)
                bar.start()
                task = bar.add_task(label, total=state["total"] or 1.0, rate="")
            done = state["done"]
            rate = f"{done / max(time.monotonic() - tic, 1e-9):,.0f} {unit}/s" if unit else ""
            bar.update(task, completed=done, total=state["total"] or 1.0,
                       description=state["desc"] or label, rate=rate)
    except BaseException:
        cancel.set()
        _State.abandoned.append(worker)
        raise
    finally:
        if bar is not None:
            bar.stop()
    if "error" in box:
        raise box["error"]
    return box["result"]


# ------------------------------------------------------------------------ outputs
def _probe_writable(folder: Path) -> str | None:
    """None if a file can be created in the existing ``folder``, else the reason."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".magswim-probe-"):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def _check_writable(path: str | os.PathLike, option: str, *, folder: bool = True) -> Path:
    """Refuse (ValueError naming ``option``) an output folder (or file) that cannot be written,
    without creating anything."""
    p = Path(path)
    if p.exists():
        if folder and not p.is_dir():
            raise ValueError(f"{option} {str(p)!r} is not a folder")
        if not folder and p.is_dir():
            raise ValueError(f"{option} {str(p)!r} is a folder")
        target = p if p.is_dir() else p.parent
    else:
        target = p.absolute().parent
        while not target.exists() and target != target.parent:
            target = target.parent
        if not target.is_dir():
            raise ValueError(f"{option} {str(p)!r} cannot be created: {str(target)!r} is a file")
    why = _probe_writable(target)
    if why is not None:
        raise ValueError(f"{option} {str(p)!r} cannot be written ({str(target)!r}: {why})")
    return p


class _Outputs:
    """The output files of one command.

    :meth:`path` gives a temporary name (hidden, same folder and suffix) for each output; on a
    clean exit from the ``with`` block all are renamed to their final names, on an error or
    Ctrl-C they are removed, with the folders this command created (if empty). Nothing is
    created before the first :meth:`path`.
    """

    def __init__(self, out_dir: str | os.PathLike, option: str = "--out"):
        self.dir = _check_writable(out_dir, option)
        self._staged: list[tuple[Path, Path]] = []
        self._created: list[Path] = []

    def folder(self) -> Path:
        """The output folder, created (with its missing parents) if need be."""
        if not self.dir.exists():
            d = self.dir
            while not d.exists():
                self._created.append(d)
                d = d.parent
            self.dir.mkdir(parents=True, exist_ok=True)
        return self.dir

    def path(self, name: str) -> Path:
        """The temporary path for output ``name``; write the file there."""
        final = self.folder() / name
        tmp = self.dir / f".{final.stem}.partial-{os.getpid()}-{len(self._staged)}{final.suffix}"
        self._staged.append((tmp, final))
        return tmp

    @property
    def names(self) -> list[str]:
        return [final.name for _, final in self._staged]

    def __enter__(self) -> _Outputs:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            self.commit()
        else:
            self.discard()
        return False

    def commit(self) -> None:
        """Rename every output to its final name (Ctrl-C held back meanwhile)."""
        main_thread = threading.current_thread() is threading.main_thread()
        block = main_thread and hasattr(signal, "pthread_sigmask")
        if block:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            for tmp, final in self._staged:
                if tmp.exists():
                    tmp.replace(final)
        finally:
            if block:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def discard(self) -> None:
        """Remove the temporary files and the (empty) folders created for them."""
        for tmp, _ in self._staged:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        for d in self._created:
            try:
                d.rmdir()
            except OSError:
                pass


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=2, default=json_default))


def _savefig(fig_or_ax, path: Path, dpi: int = 120) -> None:
    """Save a Figure, or the figure of an Axes (the analysis plots return Axes), and close it."""
    import matplotlib.pyplot as plt

    fig = fig_or_ax if hasattr(fig_or_ax, "savefig") else fig_or_ax.figure
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


# ------------------------------------------------------------------------ input checks
def _show(value) -> str:
    """A value in a message as the user typed it (``-5.0``, ``nan``; not ``np.float64(...)``)."""
    if isinstance(value, float):
        return repr(value)
    item = getattr(value, "item", None)
    return repr(item() if callable(item) else value)


def _number(option: str, value: float, *, gt=None, ge=None, lt=None, le=None,
            unit: str = "") -> float:
    """``value`` if it is finite and within the bounds, else ValueError such as
    ``--b0-mt must be in (0, 1000] mT, got nan``."""
    from .config import range_text

    v = float(value)
    ok = math.isfinite(v) and (gt is None or v > gt) and (ge is None or v >= ge) and \
        (lt is None or v < lt) and (le is None or v <= le)
    if not ok:
        raise ValueError(f"{option} must be {range_text(gt, ge, lt, le, unit=unit)}, "
                         f"got {_show(v)}")
    return v


def _integer(option: str, value: int, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` if ``lo <= value <= hi``, else ValueError like ``--n must be in [2, 400]``."""
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        rule = f"in [{lo}, {hi}]" if lo is not None and hi is not None else (
            f">= {lo}" if lo is not None else f"<= {hi}")
        raise ValueError(f"{option} must be {rule}, got {value}")
    return value


def _animation_name(option: str, name: str | None) -> str | None:
    """The file name of ``--animate`` (inside ``--out``), checked for its suffix."""
    if name is None:
        return None
    if Path(name).suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"{option} must end in .mp4 or .gif, got {name!r}")
    return Path(name).name


def _warn(ctx_path: str, text: str) -> None:
    click.echo(f"{ctx_path}: warning: {text}", err=True)


def _command_path() -> str:
    ctx = click.get_current_context(silent=True)
    return ctx.command_path if ctx is not None else "magswim"


# ------------------------------------------------------------------------ the group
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
    from ._compile import announce_compiles

    announce_compiles()


@main.command("presets", context_settings=CONTEXT)
def presets_cmd() -> None:
    """List the named scenarios usable with 'magswim simulate --preset'."""
    from .presets import PRESETS, get_preset

    for name in PRESETS:
        click.echo(f"{name:20s} {get_preset(name).description}")


@main.command("warmup", context_settings=CONTEXT)
@click.option("--jobs", type=int, default=None,
              help="Worker processes, 1-64 [default: every core].")
def warmup_cmd(jobs) -> None:
    """Compile every numerical kernel now (a fresh install's first runs then start at once).

    The kernels go to numba's on-disk cache (NUMBA_CACHE_DIR, else the package's __pycache__
    folders); a second warmup finds them there and compiles nothing. One line per task.
    """
    from .warmup import TASKS, warmup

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

    from .simulate import simulate
    from .simulate.trajectory import Trajectory

    save = run.save_at
    n = len(save) - 1
    params = set(vars(run.method)) | {"method"}
    ts, qs, info = [], [], {}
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
    names of the Python API and the TOML configuration); an earlier spelling is taken with a
    warning that names the new one."""

    name = "method"

    def convert(self, value, param, ctx):
        import warnings

        from .simulate.methods import canonical_method_name

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                name = canonical_method_name(value)
            except ValueError as exc:
                self.fail(str(exc), param, ctx)
        for w in caught:
            _warn(_command_path(), str(w.message))
        return name


@main.command("simulate", context_settings=CONTEXT)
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

    from .config import load_config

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

    from .plotting.trajectory import animate, plot_path, plot_states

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
            from .analysis.efficiency import efficiency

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


@main.group("geometry", context_settings=CONTEXT)
def geometry_group() -> None:
    """Geometric control (paper, section IV A-C): curl J, loops, control synthesis, loop search."""


def _loops_option(text: str) -> list:
    from .geometry import resolve_loop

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
    from .geometry import body_frame_curl, curl_map, default_swimmer
    from .plotting.geometry import plot_body_frame_curl, plot_curl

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
    from .geometry import resolve_loop, synthesize_loop
    from .plotting.geometry import plot_control, plot_loop_report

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
    from .geometry import curl_map, search
    from .geometry.search import parse_direction
    from .plotting.geometry import plot_curl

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


# ------------------------------------------------------------------------ analysis
_B0_RANGE = {"gt": 0, "le": 1000, "unit": "mT"}
_FREQ_RANGE = {"gt": 0, "le": 1e4, "unit": "Hz"}


def _paper_swimmer_opts(f):
    f = click.option("--mn", "mn", type=float, default=0.1, show_default=True,
                     help="Magneto-viscous number of link 1 at --b0-mt and --freq-hz.")(f)
    f = click.option("--ratio", "ratio", type=float, default=2.0, show_default=True,
                     help="Magnetisation ratio c2/c1.")(f)
    f = click.option("--b0-mt", "b0_mT", type=float, default=3.0, show_default=True,
                     help="Field amplitude B0 [mT].")(f)
    f = click.option("--freq-hz", "freq_Hz", type=float, default=1.0, show_default=True,
                     help="Forcing frequency [Hz].")(f)
    return _model_opts(f)


def _model_opts(f):
    """``--hydro``, ``--wall-gap-mm`` and ``--cargo-radius-mm`` for a command that works on
    the paper's swimmer (:func:`_paper_setup` applies them)."""
    f = click.option("--hydro", "hydro", type=click.Choice(["rft", "sbt"]), default="rft",
                     show_default=True,
                     help="Hydrodynamics: rft (the paper's, drag ratio 1/2) or sbt (nonlocal "
                          "slender body, links 0.25 mm in radius).")(f)
    f = click.option("--wall-gap-mm", "wall_gap_mm", type=float, default=None,
                     help="A plane wall this far below the centreline plane [mm].")(f)
    f = click.option("--cargo-radius-mm", "cargo_radius_mm", type=float, default=None,
                     help="Tow a spherical cargo of this radius [mm] at the tail, in "
                          "(0, 100].")(f)
    return f


def _mn_warning(mn: float, b0_mT: float, freq_Hz: float, freq_flag: str = "--freq-hz") -> None:
    """Warn when Mn_1 (held fixed) at a field or frequency other than the paper's 3 mT, 1 Hz
    changes the magnetisation."""
    factor = freq_Hz / (b0_mT / 3.0)
    if abs(factor - 1.0) > 1e-9:
        _warn(_command_path(), f"--mn {mn:g} is Mn_1 at --b0-mt {b0_mT:g} and {freq_flag} "
                               f"{freq_Hz:g}, so the magnetisation is {factor:.4g}x that of "
                               f"the swimmer with Mn_1 = {mn:g} at 3 mT, 1 Hz")


def _paper_setup(mn, ratio, b0_mT, freq_Hz, hydro="rft", wall_gap_mm=None,
                 cargo_radius_mm=None):
    """The paper's swimmer and field from the shared options; ``--hydro``, ``--wall-gap-mm``
    and ``--cargo-radius-mm`` give it the model and cargo the ``[swimmer]`` config keys of the
    same names would (:meth:`magswim.config.SwimmerConfig.with_hydrodynamics`)."""
    from .fields import classic
    from .presets import paper_swimmer

    _number("--mn", mn, gt=0)
    _number("--ratio", ratio, ge=0)
    _number("--b0-mt", b0_mT, **_B0_RANGE)
    _number("--freq-hz", freq_Hz, **_FREQ_RANGE)
    _check_model_opts(wall_gap_mm, cargo_radius_mm)
    _mn_warning(mn, b0_mT, freq_Hz)
    w = 2 * math.pi * freq_Hz
    sw = paper_swimmer(magnetoviscous=mn, magnetization_ratio=ratio, b0=b0_mT * 1e-3, omega=w)
    return _with_model(sw, hydro, wall_gap_mm, cargo_radius_mm), classic(b0_mT * 1e-3, w)


def _check_model_opts(wall_gap_mm, cargo_radius_mm) -> None:
    if wall_gap_mm is not None:
        _number("--wall-gap-mm", wall_gap_mm, gt=0, le=1e4)
    if cargo_radius_mm is not None:
        _number("--cargo-radius-mm", cargo_radius_mm, gt=0, le=100)


def _with_model(sw, hydro="rft", wall_gap_mm=None, cargo_radius_mm=None):
    """``sw`` (links of the paper's radius) with the model and cargo of :func:`_model_opts`, as
    the ``[swimmer]`` config keys of the same names would give it
    (:meth:`magswim.config.SwimmerConfig.with_hydrodynamics`)."""
    from .config import SwimmerConfig
    from .presets import PAPER

    sec = SwimmerConfig(hydrodynamics=hydro, wall_gap_mm=wall_gap_mm,
                        cargo_radius_mm=cargo_radius_mm)
    return sec.with_hydrodynamics(sw, PAPER.link_radius)


@main.command("stability", context_settings=CONTEXT)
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

    from . import analysis
    from .plotting.analysis import plot_stability_scan

    sw, u = _paper_setup(mn, ratio, b0_mT, freq_Hz, hydro, wall_gap_mm, cargo_radius_mm)
    outs = _Outputs(out_dir)

    def family(mns, ratios):
        # the paper's swimmer at each (Mn_1, c2/c1) with the model and cargo, in SI at the
        # command's field (a model has its own scales: no dimensionless batch for it)
        from .presets import paper_swimmer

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
              help="Branch points at most (2 to 10000).")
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

    _number("--ratio", ratio, ge=0)
    _integer("--points", points, 2, 10000)
    d_start, d_lo, d_hi = (0.6, 0.05, 2.0) if parameter == "mn" else (0.1, 0.01, 10.0)
    start = d_start if start is None else start
    lo = d_lo if lo is None else lo
    hi = d_hi if hi is None else hi
    for name, v in (("--start", start), ("--lo", lo), ("--hi", hi)):
        _number(name, v, gt=0, **({"le": 1e4, "unit": "Hz"} if parameter == "freq" else {}))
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


@main.command("basins", context_settings=CONTEXT)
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
    from . import analysis
    from .plotting.analysis import plot_basins, plot_limit_cycles
    from .presets import PAPER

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


# ------------------------------------------------------------------------ design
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


@main.group("design", context_settings=CONTEXT)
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

    from .design import sweep_magnetizations
    from .plotting.analysis import plot_design_heatmap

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

    from .design import stability_map
    from .plotting.analysis import plot_stability_map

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


@main.command("response", context_settings=CONTEXT)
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

    from .design import amplitude_response, frequency_response
    from .plotting.analysis import plot_response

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


@main.command("selectivity", context_settings=CONTEXT)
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

    from .design import selectivity
    from .plotting.analysis import plot_selectivity
    from .presets import paper_swimmer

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


# ------------------------------------------------------------------------ planning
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
    from .planning import export_csv
    from .plotting.planning import animate_plan, plot_plan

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


@main.group("plan", context_settings=CONTEXT)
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
        from .presets import PAPER

        sw, _ = _paper_setup(PAPER.magnetoviscous, PAPER.magnetization_ratio, PAPER.b0 * 1e3,
                             PAPER.omega / (2 * math.pi), hydro, wall_gap_mm, cargo_radius_mm)
    outs = _Outputs(out_dir)

    def plan_it(p):
        from .planning import default_character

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
    from .planning import plan_rectangle_cmd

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
    from .planning import plan_arc_cmd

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
    from .planning import plan_turn_cmd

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
    from .planning import load_waypoints_csv, plan_path_file

    try:
        load_waypoints_csv(waypoints)
    except ValueError as exc:
        raise ValueError(f"WAYPOINTS: {exc}") from None
    _run_plan(lambda ch: plan_path_file(waypoints, corner_radius=corner_radius or 0.0,
                                        character=ch), out_dir, "path", export_rate,
              animate_path, hydro, wall_gap_mm, cargo_radius_mm)


@main.command("track", context_settings=CONTEXT)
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
    from .planning import Plant, track
    from .plotting.planning import plot_tracking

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
@click.option("--dashboard", is_flag=True, default=False,
              help="Serve a live view of the run in the browser (camera, path, field, currents, "
                   "state; STOP, PAUSE, RESUME) at the URL printed at start (needs the "
                   "'dashboard' extra).")
@click.option("--host", default=None,
              help="With --dashboard: address to listen on (default 127.0.0.1; another host "
                   "needs --allow-remote).")
@click.option("--port", type=click.IntRange(0, 65535), default=None,
              help="With --dashboard: TCP port (default 0: any free port).")
@click.option("--allow-remote", is_flag=True, default=False,
              help="With --dashboard: allow a --host that is not loopback (other machines can "
                   "then reach the page; it stays token-protected, but plain HTTP).")
def run_cmd(experiment, hil, virtual_clock, duration, record, debug, dashboard, host, port,
            allow_remote) -> None:
    """Run an experiment (TOML; examples/configs/experiment.toml) in real time: field schedule
    or controller -> coils -> RoboClaw, camera -> tracker, with a run record.

    With --dashboard a local web page shows the run live (the URL, with its access token, is
    printed at start; `magswim runs view RECORD` replays a record in the same page).

    Exit codes: 0 success, 1 the run failed (fault, E-stop, over-current, lost link), 2 the
    configuration or the command line is wrong (nothing ran), 130 aborted (Ctrl-C, SIGTERM,
    tracking not regained, STOP on the dashboard). Every failure ends in one line naming the
    cause and the record.
    """
    import traceback

    if not dashboard and (host is not None or port is not None or allow_remote):
        _fail("--host, --port and --allow-remote need --dashboard", 2)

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
    server = monitor = None
    if dashboard:
        try:
            from .lab.dashboard import DashboardMonitor, DashboardServer, require_extra

            require_extra()
        except ImportError as exc:
            if debug:
                raise
            _fail(str(exc).splitlines()[0], 2)
        monitor = DashboardMonitor()
        try:
            server = DashboardServer(monitor, host=host or "127.0.0.1", port=port or 0,
                                     allow_remote=allow_remote,
                                     warn=lambda line: click.echo(f"magswim run: {line}",
                                                                  err=True))
            url = server.start()
        except (ValueError, OSError, RuntimeError) as exc:
            if debug:
                traceback.print_exc()
            _fail(f"dashboard: {exc}", 2)
        click.echo(f"dashboard: {url}")
    holder = {}

    def on_start(exp) -> None:
        holder.setdefault("exp", exp)
        if monitor is not None:
            exp.monitor = monitor

    try:
        res = run_from_config(cfg, on_start=on_start)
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
    finally:
        if server is not None:  # let open pages take the final state, then stop serving
            time.sleep(1.0)
            server.stop()
    j = res.jitter
    line = (f"run {res.status}: {res.n_samples} periods at {cfg.run.rate_hz:g} Hz, lateness "
            f"p99 {j.get('p99_ms', float('nan')):.3f} ms, max {j.get('max_ms', float('nan')):.3f}"
            f" ms; record {res.record}")
    if server is not None:
        click.echo(f"dashboard closed; replay with: magswim runs view {res.record}")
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


@runs_group.command("view", context_settings=CONTEXT)
@click.argument("record", type=click.Path())
@click.option("--run", "run_id", default=None, help="Run id (a file may hold several).")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to listen on (another host than loopback needs --allow-remote).")
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True,
              help="TCP port (0: any free port).")
@click.option("--allow-remote", is_flag=True, default=False,
              help="Allow a --host that is not loopback (token-protected, plain HTTP).")
def runs_view_cmd(record, run_id, host, port, allow_remote) -> None:
    """Replay a run record in the browser: the live dashboard's page with a slider to scrub
    through time (the URL, with its access token, is printed; Ctrl-C stops serving). Needs the
    'dashboard' extra."""
    runs = _one_run(record, run_id)
    if len(runs) > 1:
        raise click.BadParameter(f"{record!r} holds {len(runs)} runs; choose one with --run",
                                 param_hint="RECORD")

    def fail(msg: str) -> None:
        click.echo(f"magswim runs view: {msg}", err=True)
        raise SystemExit(2)

    try:
        from .lab.dashboard import DashboardServer, require_extra

        require_extra()
    except ImportError as exc:
        fail(str(exc).splitlines()[0])
    try:
        server = DashboardServer(record=runs[0], host=host, port=port, allow_remote=allow_remote,
                                 warn=lambda line: click.echo(f"magswim runs view: {line}",
                                                              err=True))
        url = server.start()
    except (ValueError, OSError, RuntimeError) as exc:
        fail(f"dashboard: {exc}")
    click.echo(f"dashboard: {url}")
    click.echo(f"replaying run {runs[0].run_id} ({runs[0].status}); Ctrl-C stops serving")
    try:
        server.wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()



@main.group("hydro", context_settings=CONTEXT)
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

    from .analysis.hydro_compare import compare_hydrodynamics
    from .plotting.analysis import plot_hydro_comparison
    from .presets import PAPER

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

    from .analysis.hydro_compare import towing_speeds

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


@main.command("reproduce", context_settings=CONTEXT)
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

    from .reproduce import run_reproduction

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


if __name__ == "__main__":  # pragma: no cover
    main()
