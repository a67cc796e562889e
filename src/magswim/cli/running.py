"""Running a command's work: a worker thread, a progress bar, Ctrl-C seen at once.

:func:`_work` runs the computation of a command in a worker thread while the main thread waits
in short steps, draws the progress bar (:func:`_progress_bar`, from the first progress report
on) and so sees Ctrl-C at once; the worker is told to stop at its next report and otherwise
abandoned (:class:`magswim.cli.boundary._State` remembers it; it ends with the process).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from .boundary import _Interrupted, _State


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
