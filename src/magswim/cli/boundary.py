"""The CLI's one error and signal boundary: how every ``magswim`` command ends.

:class:`_Group` (the ``magswim`` group and its subgroups) and :class:`_Command` (every command)
turn whatever a command raises into one line on stderr and an exit code: bad input (a
ValueError, a click usage error) exit 2, a failure while running exit 1, Ctrl-C or SIGTERM exit
130 (after stopping the processes the command started). ``--debug`` (global or per command)
adds the traceback. When the ``magswim`` program itself runs, SIGTERM is handled as Ctrl-C and,
once the command is over, a late Ctrl-C or SIGTERM keeps the command's exit code
(:func:`_end_quietly`). :class:`_State` is the process-wide state the boundary and the worker
thread of :func:`magswim.cli.running._work` share.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading

import click

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
_DEBUG_KEY = "magswim.debug"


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


def _one_line(text: object) -> str:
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
