"""Live view of a run: what the control loop publishes for a dashboard, and what a dashboard may
ask of the run, without the loop ever waiting.

The loop calls :meth:`RunMonitor.state`, :meth:`RunMonitor.sample`, :meth:`RunMonitor.event`
and :meth:`RunMonitor.frame`; each stores a reference or appends to a bounded queue and
returns (a full queue drops the document and counts it in ``dropped``). A consumer (the
dashboard's server thread) drains :meth:`RunMonitor.drain` and reads :meth:`RunMonitor.snapshot`
at its own pace; a slow or absent consumer changes nothing in the loop's timing.

Requests go the other way through the :class:`~magswim.lab.runner.Experiment` the monitor is
attached to: :meth:`RunMonitor.request_stop`, :meth:`RunMonitor.request_pause`,
:meth:`RunMonitor.request_resume` (each only sets a flag the loop reads at its next period).
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any

__all__ = ["RunMonitor", "RUN_STATES"]

#: States a run goes through (``paused``: by a suspender or a pause request).
RUN_STATES = ("idle", "precheck", "armed", "running", "paused", "stopped")


class RunMonitor:
    """Bounded, non-blocking publication of a run's state.

    Parameters
    ----------
    maxlen : int
        Documents kept for the consumer before new ones are dropped (>= 1).
    """

    def __init__(self, maxlen: int = 512):
        if int(maxlen) < 1:
            raise ValueError(f"maxlen = {maxlen!r} must be >= 1")
        self.maxlen = int(maxlen)
        self._q: collections.deque = collections.deque()
        self.dropped = 0
        self.published = 0
        self.run_state = "idle"
        self.reason = ""
        self.status: str | None = None
        self.run_id: str | None = None
        self.start_doc: dict | None = None
        self.latest_sample: dict | None = None
        self.latest_frame: Any = None
        self.latest_frame_t: float | None = None
        self.latest_pose: Any = None
        self.link_health: dict = {}
        self._experiment = None
        self._changed = threading.Event()

    # ------------------------------------------------------------------ loop side (never waits)
    def _push(self, doc: dict) -> None:
        if len(self._q) >= self.maxlen:
            self.dropped += 1
        else:
            self._q.append(doc)
            self.published += 1
        self._changed.set()

    def attach(self, experiment, run_id: str | None = None, start: dict | None = None) -> None:
        """Called by the run when it starts: the experiment to forward requests to."""
        self._experiment = experiment
        self.run_id = run_id
        self.start_doc = start

    def state(self, state: str, reason: str = "", status: str | None = None) -> None:
        if state not in RUN_STATES:
            raise ValueError(f"state={state!r}; allowed: {RUN_STATES}")
        self.run_state, self.reason = state, reason
        if status is not None:
            self.status = status
        self._push({"type": "state", "state": state, "reason": reason, "status": status,
                    "time": time.time()})

    def sample(self, doc: dict) -> None:
        self.latest_sample = doc
        self._push({"type": "sample", **doc})

    def event(self, kind: str, t: float, **data) -> None:
        self._push({"type": "event", "kind": kind, "t": t, **data})

    def frame(self, frame, t: float, pose=None) -> None:
        """Keep a reference to the newest frame (no copy, no encoding in the loop)."""
        self.latest_frame, self.latest_frame_t, self.latest_pose = frame, t, pose
        self._changed.set()

    def health(self, health: dict) -> None:
        self.link_health = dict(health)

    # ------------------------------------------------------------------ consumer side
    def drain(self, max_items: int | None = None) -> list[dict]:
        """Take the documents published since the last call (oldest first)."""
        out: list[dict] = []
        while self._q and (max_items is None or len(out) < max_items):
            out.append(self._q.popleft())
        self._changed.clear()
        return out

    def wait(self, timeout: float) -> bool:
        """Block the *consumer* until something was published (or ``timeout`` s)."""
        return self._changed.wait(timeout)

    def snapshot(self) -> dict:
        """The newest state, sample and counters in one dict."""
        return {"run": self.run_id, "state": self.run_state, "reason": self.reason,
                "status": self.status, "sample": self.latest_sample,
                "frame_t": self.latest_frame_t, "dropped": self.dropped,
                "published": self.published, "link_health": self.link_health}

    # ------------------------------------------------------------------ requests
    def request_stop(self, reason: str = "stopped from dashboard") -> bool:
        exp = self._experiment
        if exp is None:
            return False
        exp.request_stop(reason)
        return True

    def request_pause(self, reason: str = "paused from dashboard") -> bool:
        exp = self._experiment
        if exp is None:
            return False
        exp.request_pause(reason)
        return True

    def request_resume(self) -> bool:
        exp = self._experiment
        if exp is None:
            return False
        exp.request_resume()
        return True
