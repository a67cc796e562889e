"""Run records: one run, one record, written so that a crash cannot make it lie.

A record is a JSON Lines file; every document names its run (``"run"``: the run id). The
documents follow Bluesky's run model:

* ``start`` - run id, wall-clock time, magswim version, host, clock kind, the fully resolved
  configuration and the calibrations (coils, camera);
* ``descriptor`` - every recorded per-sample quantity with its unit, dtype and shape;
* ``sample`` - one per control period (Bluesky's *event* document);
* ``event`` - occurrences: link retries and timeouts, tracking loss, suspender pauses and
  resumes, status-word faults;
* ``stop`` - status ``success | abort | fail``, reason, whether the coils were confirmed safe,
  link-health counts, loop lateness, sample count.

A record without a stop document reads as ``incomplete`` (a killed or crashed run).

Durability: each document is written and flushed to the operating system as it is recorded
(a line into the page cache); a background thread ``fsync``\\ s the file at least every
``fsync_interval`` (0.5 s), and the start and stop documents are fsync'ed at once, so the
control loop never waits for the disk. A killed process loses nothing it recorded; a power cut
(or a kernel crash) loses at most the last ``fsync_interval`` of samples, and a cut-off last
line is skipped on reading.

One run, one record: :class:`RunRecorder` refuses a file that already holds anything; given a
directory it writes ``<dir>/<run id>.jsonl``. :func:`read_runs` returns every run of a file
separately (a file may hold several); :func:`read_record` insists on exactly one.
"""

from __future__ import annotations

import json
import math
import os
import platform
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._json import json_default

__all__ = ["RunRecorder", "RunLog", "read_record", "read_runs", "new_run_id", "SCHEMA",
           "DATA_KEYS", "STATUSES"]

SCHEMA = 2
STATUSES = ("success", "abort", "fail", "incomplete")

#: Units, dtypes and shapes of the per-sample quantities (``N`` links).
DATA_KEYS = {
    "k": {"unit": "1", "dtype": "integer", "shape": [], "doc": "control period index"},
    "t": {"unit": "s", "dtype": "number", "shape": [], "doc": "time since the loop started"},
    "lag": {"unit": "s", "dtype": "number", "shape": [],
            "doc": "lateness of the period's start against its schedule"},
    "state": {"unit": "", "dtype": "string", "shape": [], "doc": "running | paused"},
    "B": {"unit": "T", "dtype": "number", "shape": [2], "doc": "commanded field (Bx, By)"},
    "duty": {"unit": "1", "dtype": "number", "shape": [2], "doc": "commanded duty (M1, M2)"},
    "I": {"unit": "A", "dtype": "number", "shape": [2],
          "doc": "measured coil currents (X, Y); null when the read failed"},
    "pose": {"unit": "m, m, rad...", "dtype": "number", "shape": ["2 + N"],
             "doc": "tracked (x, y, theta_1..theta_N); null when lost or no camera"},
    "conf": {"unit": "1", "dtype": "number", "shape": [], "doc": "tracking confidence"},
    "frame_t": {"unit": "s", "dtype": "number", "shape": [],
                "doc": "camera time stamp of the frame behind pose"},
    "frame_age": {"unit": "s", "dtype": "number", "shape": [],
                  "doc": "loop time minus the frame's arrival time"},
}


def new_run_id() -> str:
    """A sortable, unique run id: UTC time stamp and 8 random hex digits."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + uuid.uuid4().hex[:8]


def host_info() -> dict:
    """Host, platform and Python of this process."""
    return {"hostname": socket.gethostname(), "platform": platform.platform(),
            "python": sys.version.split()[0], "pid": os.getpid()}


def resolve_record_path(path: str | Path, run_id: str) -> Path:
    """Where the run ``run_id`` records: ``path`` itself, or ``path/<run_id>.jsonl`` when
    ``path`` is a directory, ends with a separator or has no suffix (``runs``).

    Raises
    ------
    ValueError
        If the file already holds data (one run, one record).
    """
    p = Path(path)
    if p.is_dir() or str(path).endswith(("/", os.sep)) or not p.suffix:
        p = p / f"{run_id}.jsonl"
    if p.exists() and p.stat().st_size > 0:
        raise ValueError(f"record {str(p)!r} already holds a run; one run, one record: give a "
                         f"new file name or a directory (each run then gets its own file)")
    return p


class RunRecorder:
    """Writer of one run record (see the module docstring).

    Parameters
    ----------
    path : str or Path
        A new (or empty) file, or a directory.
    run_id : str, optional
        Default :func:`new_run_id`.
    fsync_interval : float
        Longest time between two ``fsync`` calls [s], (0, 10].
    threaded : bool
        ``fsync`` from a background thread (default); ``False`` fsyncs in the caller when
        the interval has passed.

    Raises
    ------
    ValueError
        Before anything is created, if the file already holds a run or the interval is out of
        range; ``OSError`` if it cannot be created.

    Notes
    -----
    Each document is written and flushed to the operating system by the caller (tens of
    microseconds: a line of JSON into the page cache), so a killed process loses nothing it
    recorded; only the ``fsync`` (which waits for the disk) runs on the background thread.
    """

    def __init__(self, path: str | Path, run_id: str | None = None,
                 fsync_interval: float = 0.5, threaded: bool = True):
        if not (0 < float(fsync_interval) <= 10):
            raise ValueError(f"fsync_interval={fsync_interval!r} s is out of range; allowed "
                             f"range is (0, 10] s")
        self.run_id = run_id or new_run_id()
        self.path = resolve_record_path(path, self.run_id)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "x" if not self.path.exists() else "w",  # noqa: SIM115
                       encoding="utf-8")
        self._interval = float(fsync_interval)
        self._last_sync = time.monotonic()
        self.closed = False
        self.n_samples = 0
        self.n_events = 0
        self.write_errors = 0
        self.fsyncs = 0
        self._lock = threading.Lock()
        self._dirty = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self._syncer, name="RunRecorder-fsync",
                                            daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ writing
    def _fsync(self) -> None:
        try:
            os.fsync(self._f.fileno())
            self.fsyncs += 1
        except (OSError, ValueError):
            self.write_errors += 1
        self._last_sync = time.monotonic()

    def _syncer(self) -> None:
        while not self._stop.wait(self._interval / 2):
            if self._dirty and time.monotonic() - self._last_sync >= self._interval / 2:
                self._dirty = False
                self._fsync()

    def _put(self, doc: dict, sync: bool = False) -> None:
        if self.closed:
            return
        doc = {"type": doc.pop("type"), "run": self.run_id, **doc}
        line = json.dumps(doc, default=json_default, allow_nan=False) + "\n"
        with self._lock:
            try:
                self._f.write(line)
                self._f.flush()
            except (OSError, ValueError):
                self.write_errors += 1
                if sync:
                    raise
                return
            self._dirty = True
        if sync or (self._thread is None
                    and time.monotonic() - self._last_sync >= self._interval):
            self._dirty = False
            self._fsync()

    def start(self, config: dict, **info) -> None:
        """Write the start document (synchronously, fsync'ed)."""
        from .. import __version__

        self._put({"type": "start", "time": time.time(), "schema": SCHEMA,
                   "version": __version__, "host": host_info(), "config": config, **info},
                  sync=True)

    def descriptor(self, data_keys: dict | None = None, **info) -> None:
        """Write the descriptor document: each per-sample quantity with unit and dtype."""
        self._put({"type": "descriptor", "data_keys": data_keys or DATA_KEYS, **info},
                  sync=True)

    def sample(self, **data) -> None:
        self.n_samples += 1
        self._put({"type": "sample", **data})

    def event(self, kind: str, t: float, **data) -> None:
        self.n_events += 1
        self._put({"type": "event", "kind": kind, "t": t, **data})

    def stop(self, status: str, reason: str = "", **data) -> None:
        """Write the stop document (after every queued document), fsync and close."""
        if self.closed:
            return
        if status not in STATUSES[:3]:
            raise ValueError(f"status={status!r}; allowed: {STATUSES[:3]}")
        self._put({"type": "stop", "time": time.time(), "status": status, "reason": reason,
                   "n_samples": self.n_samples, "n_events": self.n_events, **data}, sync=True)
        self.close()

    def close(self) -> None:
        """Flush, fsync and close the file (idempotent)."""
        if self.closed:
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self.closed = True
        try:
            self._f.flush()
        except (OSError, ValueError):
            self.write_errors += 1
        self._fsync()
        self._f.close()


# ------------------------------------------------------------------------------ reading


@dataclass
class RunLog:
    """One run read back from a record.

    Attributes
    ----------
    start, descriptor, stop : dict or None
        The documents (``stop`` is ``None`` for a run that did not finish).
    samples, events : list of dict
    truncated_lines : int
        Lines of the file that could not be parsed (a line cut off by a crash).
    path : Path or None
    """

    start: dict | None
    samples: list[dict]
    events: list[dict]
    stop: dict | None
    truncated_lines: int = 0
    descriptor: dict | None = None
    path: Path | None = None
    run_id: str | None = field(default=None)

    @property
    def status(self) -> str:
        """``success``, ``abort``, ``fail``, or ``incomplete`` (no stop document)."""
        return self.stop["status"] if self.stop else "incomplete"

    @property
    def reason(self) -> str:
        if self.stop is None:
            return "no stop document: the run was killed or crashed"
        return self.stop.get("reason", "")

    @property
    def duration(self) -> float:
        """Loop time of the last sample [s] (0 without samples)."""
        return float(self.samples[-1].get("t", 0.0)) if self.samples else 0.0

    def array(self, key: str) -> np.ndarray:
        """Stack a per-sample quantity (``t``, ``B``, ``duty``, ``I``, ``pose``...); missing
        values (a lost pose, a failed current read) are NaN."""
        vals = [s.get(key) for s in self.samples]
        n = next((len(v) for v in vals if isinstance(v, list)), None)
        if n is not None:
            vals = [v if isinstance(v, list) else [math.nan] * n for v in vals]
        else:
            vals = [math.nan if v is None else v for v in vals]
        return np.asarray(vals, dtype=float)

    def events_of(self, kind: str) -> list[dict]:
        return [e for e in self.events if e.get("kind") == kind]

    def summary(self) -> dict:
        """Status, reason, duration, counts and link health in one dict."""
        stop = self.stop or {}
        kinds: dict[str, int] = {}
        for e in self.events:
            kinds[e.get("kind", "?")] = kinds.get(e.get("kind", "?"), 0) + 1
        return {"run": self.run_id, "path": str(self.path) if self.path else None,
                "status": self.status, "reason": self.reason, "duration_s": self.duration,
                "samples": len(self.samples), "events": kinds,
                "safe": stop.get("safe"), "link_health": stop.get("link_health", {}),
                "lateness": stop.get("jitter", {}),
                "started": (self.start or {}).get("time"),
                "truncated_lines": self.truncated_lines}


def read_runs(path: str | Path) -> list[RunLog]:
    """Every run in a record file, each separately, in the order they started.

    Documents are grouped by their ``run`` id; documents without one are grouped by the start
    document that precedes them. A last line cut off by a crash is skipped and counted in
    ``truncated_lines``.
    """
    p = Path(path)
    if not p.exists():
        raise ValueError(f"run record {str(p)!r} does not exist")
    if p.is_dir():
        raise ValueError(f"run record {str(p)!r} is a directory; use list_runs() or "
                         f"`magswim runs list`")
    runs: dict[str, RunLog] = {}
    order: list[str] = []
    current: str | None = None
    anon = 0
    bad = 0
    with open(p, encoding="utf-8", errors="replace") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                doc = json.loads(line)
            except json.JSONDecodeError:
                bad += 1
                continue
            if not isinstance(doc, dict):
                bad += 1
                continue
            kind = doc.get("type")
            rid = doc.get("run")
            if rid is None:
                if kind == "start" or current is None:
                    anon += 1
                    current = f"(run {anon} of {p.name})"
                rid = current
            elif kind == "start":
                current = rid
            if rid not in runs:
                runs[rid] = RunLog(None, [], [], None, 0, None, p, rid)
                order.append(rid)
            log = runs[rid]
            if kind == "start":
                log.start = doc
            elif kind == "descriptor":
                log.descriptor = doc
            elif kind == "sample":
                log.samples.append(doc)
            elif kind == "event":
                log.events.append(doc)
            elif kind == "stop":
                log.stop = doc
    out = [runs[r] for r in order]
    if out:
        out[-1].truncated_lines = bad
    return out


def read_record(path: str | Path) -> RunLog:
    """Read a record that holds one run (see :func:`read_runs` for files with several).

    Raises
    ------
    ValueError
        If the file is missing, holds no run, or holds several runs.
    """
    runs = read_runs(path)
    if not runs:
        return RunLog(None, [], [], None, 0, None, Path(path), None)
    if len(runs) > 1:
        ids = ", ".join(r.run_id or "?" for r in runs)
        raise ValueError(f"record {str(path)!r} holds {len(runs)} runs ({ids}); read them "
                         f"separately with read_runs() or `magswim runs show`")
    return runs[0]


def list_runs(path: str | Path) -> list[RunLog]:
    """Every run in a record file or in the ``*.jsonl`` files of a directory."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{str(p)!r} does not exist")
    if p.is_dir():
        out: list[RunLog] = []
        for f in sorted(p.glob("*.jsonl")):
            out.extend(read_runs(f))
        return out
    return read_runs(p)
