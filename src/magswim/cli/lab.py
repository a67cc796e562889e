"""The lab commands: ``magswim lab emulate`` (the RoboClaw emulator), ``magswim run`` (an
experiment in real time, optionally with the live dashboard) and ``magswim runs list|show|plot|
view`` (the run records).

``magswim run`` keeps its own error boundary (its own ``--debug``, one line naming the cause and
the record, exit codes 0, 1, 2 and 130), and a missing ``lab`` extra is one line naming the
package to install (:func:`_lab_import_error`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import click

from .._json import json_default
from .boundary import CONTEXT, _Command, _Group


@click.group("lab", cls=_Group, context_settings=CONTEXT)
def lab_group() -> None:
    """Hardware: the RoboClaw emulator (and, with real hardware, the drivers)."""


@lab_group.command("emulate", context_settings={"ignore_unknown_options": True,
                                              "help_option_names": []})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def lab_emulate_cmd(args) -> None:
    """Start the byte-level RoboClaw emulator on a pty and print its port (Ctrl-C stops it).
    Options are the emulator's own (``magswim lab emulate --help``)."""
    from ..lab.emulator import main as emulator_main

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


@click.command("run", cls=_Command, context_settings=CONTEXT)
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
        from ..lab.experiment import load_experiment, run_from_config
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
            from ..lab.dashboard import DashboardMonitor, DashboardServer, require_extra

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
    holder: dict[str, Any] = {}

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


@click.group("runs", cls=_Group, context_settings=CONTEXT)
def runs_group() -> None:
    """Run records: list, show and plot what `magswim run` recorded."""


def _read_runs_or_exit(path) -> list:
    from ..lab.record import list_runs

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
    from ..plotting.lab import plot_run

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
        from ..lab.dashboard import DashboardServer, require_extra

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
