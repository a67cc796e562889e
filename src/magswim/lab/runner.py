"""Experiment runner: a field schedule (or a controller) -> coils -> RoboClaw, camera -> tracker,
in real time, with a run record that cannot lie.

The loop
--------
Each control period ``k`` starts at ``t0 + k T`` on the run's :class:`~magswim.lab.clock.Clock`
(its lateness is recorded), takes the latest tracked pose, asks the suspenders, computes the
field (open-loop schedule or closed-loop controller), converts it to duties, commands them,
reads the coil currents and, every ``timing.status_every`` periods, the controller's status
word, and queues one sample for the record. Nothing in the loop waits for the disk (the
recorder writes from its own thread) or, in real time, for the camera: acquisition and
tracking run on a :class:`CameraWorker` thread that hands over the latest estimate with the
frame's device time stamp and arrival time (frames replaced before the loop took them are
counted as dropped).

On a :class:`~magswim.lab.clock.VirtualClock` (tests, ``[run] clock = "virtual"`` with
hardware in the loop) the loop sleeps no real time: every period is exactly ``T`` long, the
camera is read in the loop itself, and the results do not depend on the machine's load.

Before the coils are armed
--------------------------
:meth:`Experiment.precheck` refuses, before any file or byte, a waveform beyond the coil limits
and a link timing the control period cannot meet (:func:`~magswim.lab.timing.derive_timing`).
:meth:`Experiment.run` then opens the record (refusing one that already holds a run), runs the
warm-up callables (compiled kernels, the tracker's first frame), starts the camera thread and
waits for its first frame, and only then connects and arms the driver.

Stopping
--------
* E-stop, over-temperature, voltage or driver-fault bits in the status word -> status ``fail``
  with the decoded bits as the reason;
* over-current, a driver fault (the link failed ``max_consecutive_failures`` transactions in a
  row, the host heartbeat was lost) or any other exception -> ``fail``;
* Ctrl-C (SIGINT), SIGTERM, :meth:`Experiment.request_stop` -> ``abort``;
* tracking lost for longer than ``suspender.lost_after_s`` -> the coils go to zero and the run
  pauses (``paused`` samples, ``suspend`` event); tracking back within
  ``suspender.resume_within_s`` -> ``resume``; else ``abort``.

Whatever the ending, the driver is commanded to zero duty and the stop document records whether
the controller acknowledged it (``safe``), the link-health counts and the loop lateness. A
SIGKILL leaves a record that reads as ``incomplete``; the controller's own serial timeout (set on
connect) stops the coils. The record format is described in :mod:`magswim.lab.record`.

Hardware in the loop
--------------------
:class:`SimulatedRig` stands in for the lab at its own boundaries: a byte-level RoboClaw
emulator on a pty (driven by the real :class:`~magswim.lab.roboclaw.CoilDriver`), a simulated
swimmer that swims in the field made by the emulator's coil currents, and a camera that renders
that swimmer for the real tracker; all on one clock.
"""

from __future__ import annotations

import copy
import math
import signal
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..fields.program import FieldProgram
from ..model.swimmer import Swimmer
from ..simulate.api import Dop853, simulate
from .clock import Clock, VirtualClock, as_clock
from .coils import CoilSystem
from .record import RunLog, RunRecorder, list_runs, read_record, read_runs
from .timing import LinkTiming

if TYPE_CHECKING:
    from .camera import RenderedCamera
    from .emulator import RoboClawEmulator

__all__ = [
    "FieldDriver",
    "RunRecorder",
    "RunLog",
    "read_record",
    "read_runs",
    "list_runs",
    "Experiment",
    "ExperimentResult",
    "CameraWorker",
    "TrackingSuspender",
    "SimulatedRig",
    "Plant",
    "EXIT_CODES",
]

#: Exit codes of ``magswim run`` by run status (2 is a configuration error).
EXIT_CODES = {"success": 0, "fail": 1, "abort": 130}


class FieldDriver(Protocol):
    """What the runner needs from a coil driver (``CoilDriver`` implements it)."""

    def connect(self) -> str: ...

    def arm(self, limits: Any) -> None: ...

    def set_duty(self, dx: float, dy: float) -> None: ...

    def read_currents(self) -> tuple[float, float]: ...

    def safe(self) -> bool: ...

    def close(self) -> None: ...


class Controller(Protocol):
    """A closed-loop controller: ``update(t, pose) -> (Bx, By)`` [T] (pose may be None)."""

    def update(self, t: float, pose: np.ndarray | None) -> np.ndarray: ...


class _Stop(Exception):
    """Raised in the control loop when a stop was requested (signal, dashboard, suspender)."""


class _StatusFault(Exception):
    """The controller's status word reports a condition that stops the run."""


# ------------------------------------------------------------------------------ camera thread


@dataclass
class FrameEstimate:
    """A tracked frame handed from the camera thread to the loop."""

    seq: int
    estimate: Any
    frame_t: float
    arrival_t: float
    frame: Any = None


class CameraWorker:
    """Camera acquisition and tracking on their own thread; the loop takes the latest result.

    Parameters
    ----------
    camera : Camera
        ``read() -> (frame, t)``.
    tracker : Tracker
        ``update(frame, t) -> Pose``.
    clock : Clock
        Stamps each frame's arrival.
    min_interval : float
        Shortest time between two acquisitions [s] (paces a source that could run unbounded,
        e.g. a rendered camera), >= 0.

    Attributes
    ----------
    frames, dropped, errors : int
        Frames tracked; frames replaced before the loop took them; exceptions in the camera
        or the tracker (the thread carries on; the last one is kept in ``last_error``).
    """

    def __init__(self, camera, tracker, clock: Clock, min_interval: float = 0.0):
        self.camera = camera
        self.tracker = tracker
        self.clock = clock
        self.min_interval = float(min_interval)
        self.frames = 0
        self.dropped = 0
        self.errors = 0
        self.exhausted = False
        self.last_error: BaseException | None = None
        self._latest: FrameEstimate | None = None
        self._taken = 0
        self._lock = threading.Lock()
        self._first = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="CameraWorker", daemon=True)

    def start(self) -> CameraWorker:
        self._thread.start()
        return self

    def wait_first(self, timeout: float) -> bool:
        """Block until the first frame is tracked (or the source failed); True if one was."""
        self._first.wait(timeout)
        return self._latest is not None

    def _run(self) -> None:
        import time as _time

        while not self._stop.is_set():
            t_start = _time.monotonic()
            try:
                frame, ft = self.camera.read()
                if frame is None:
                    self.exhausted = True
                    self._first.set()
                    return
                est = self.tracker.update(frame, ft)
            except Exception as exc:  # keep acquiring; the loop sees stale frames
                self.errors += 1
                self.last_error = exc
                self._first.set()
                self._stop.wait(max(self.min_interval, 0.01))
                continue
            arrival = self.clock.now()
            with self._lock:
                self.frames += 1
                if self._latest is not None and self._latest.seq > self._taken:
                    self.dropped += 1
                self._latest = FrameEstimate(self.frames, est, float(ft), arrival, frame)
            self._first.set()
            left = self.min_interval - (_time.monotonic() - t_start)
            if left > 0:
                self._stop.wait(left)

    def take(self) -> FrameEstimate | None:
        """The newest estimate if the loop has not taken it yet, else None."""
        with self._lock:
            est = self._latest
            if est is None or est.seq <= self._taken:
                return None
            self._taken = est.seq
            return est

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def stats(self) -> dict:
        return {"frames": self.frames, "dropped": self.dropped, "errors": self.errors,
                "exhausted": self.exhausted}


# ------------------------------------------------------------------------------ suspenders


@dataclass
class TrackingSuspender:
    """Bluesky-style suspender on tracking loss.

    Parameters
    ----------
    lost_after_s : float
        Tracking lost for longer than this [s] -> coils to zero, run paused.
    resume_within_s : float
        Once paused, tracking must come back within this [s], else the run aborts.
    """

    lost_after_s: float = 1.0
    resume_within_s: float = 3.0

    def __post_init__(self):
        for name in ("lost_after_s", "resume_within_s"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and 0 < v <= 3600):
                raise ValueError(f"{name} = {v!r} s is out of range; allowed range is "
                                 f"(0, 3600] s")
        self.reset()

    def reset(self) -> None:
        self.paused = False
        self._lost_since: float | None = None
        self._paused_at: float | None = None

    def update(self, t: float, tracked: bool) -> str | None:
        """Advance with one observation at loop time ``t`` [s]; returns ``"suspend"``,
        ``"resume"``, ``"abort"`` or None (no change)."""
        if tracked:
            self._lost_since = None
            if self.paused:
                self.paused = False
                self._paused_at = None
                return "resume"
            return None
        if self._lost_since is None:
            self._lost_since = t
        if not self.paused and t - self._lost_since > self.lost_after_s:
            self.paused = True
            self._paused_at = t
            return "suspend"
        if self.paused and self._paused_at is not None and \
                t - self._paused_at > self.resume_within_s:
            return "abort"
        return None


# ------------------------------------------------------------------------------ the runner


@dataclass
class ExperimentResult:
    status: str
    record: Path
    n_samples: int
    jitter: dict
    reason: str = ""
    run_id: str = ""
    safe: bool | None = None
    link_health: dict = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        """0 success, 1 fail, 130 abort (see :data:`EXIT_CODES`)."""
        return EXIT_CODES.get(self.status, 1)

    def to_dict(self) -> dict:
        return {"status": self.status, "record": str(self.record), "n_samples": self.n_samples,
                "jitter": self.jitter, "reason": self.reason, "run_id": self.run_id,
                "safe": self.safe, "link_health": self.link_health}


def _is_fault(driver) -> bool:
    state = getattr(driver, "state", None)
    return getattr(state, "value", state) == "fault"


@dataclass
class Experiment:
    """One real-time run.

    Parameters
    ----------
    coils : CoilSystem
        Field <-> current <-> duty conversion and limits.
    driver : FieldDriver
        E.g. :class:`~magswim.lab.roboclaw.CoilDriver` (real controller or the emulator).
    limits : object
        Passed to ``driver.arm`` (``CoilLimits``).
    rate_hz : float
        Control rate [Hz], (0, 1000].
    duration : float
        Run length [s], > 0.
    record : str or Path
        A new file, or a directory (the run then records into ``<dir>/<run id>.jsonl``).
    field_program : FieldProgram, optional
        Open-loop schedule ``u(t)``.
    controller : Controller, optional
        Closed loop: ``update(t, pose) -> B`` each period (instead of ``field_program``).
    camera, tracker : optional
        ``camera.read() -> (frame, t)``; ``tracker.update(frame, t) -> Pose``.
    camera_every : int
        Camera period in control periods (in the loop on a virtual clock; the pace of the
        camera thread in real time).
    config : dict
        The resolved configuration, written into the record's start document.
    on_tick : callable, optional
        ``on_tick(k, t)`` after each period (in the loop's thread).
    clock : Clock, optional
        Default the monotonic clock (real time).
    timing : LinkTiming, optional
        The link timing (``status_every`` is taken from it; default: status every
        ``max(1, rate_hz // 5)`` periods).
    suspender : TrackingSuspender, optional
        Pause on tracking loss (needs a camera and a tracker).
    warmup : sequence of callables
        Run before the driver is armed (compile kernels, prime the tracker).
    calibration : dict
        Calibrations written into the start document (coils, camera).
    camera_thread : bool, optional
        Acquire and track on a thread (default: on a real clock only).
    first_frame_timeout : float
        Longest wait for the camera thread's first frame before arming [s].
    priority : int or None
        On a real clock, the niceness (-20..19) the run's threads get for the run (Linux;
        negative values need CAP_SYS_NICE: without it the run goes on at normal priority and
        says so in an event). ``None`` leaves priorities alone.
    realtime_priority : int or None
        On a real clock, the loop thread runs under ``SCHED_FIFO`` at this priority (1..99;
        Linux, needs CAP_SYS_NICE; otherwise an event says it was not obtained). It wakes
        ahead of every ordinary process, so the loop keeps time on a saturated machine. The
        loop sleeps between periods, and the kernel's real-time throttling
        (``sched_rt_runtime_us``) bounds what a runaway loop could take. ``None``: off.
    monitor : RunMonitor, optional
        A live view (:class:`~magswim.lab.monitor.RunMonitor`): the loop publishes its state,
        samples, events and the newest camera frame into it without waiting, and it forwards
        stop, pause and resume requests.
    switch_interval : float or None
        On a real clock, the interpreter's thread switch interval during the run [s]
        (``sys.setswitchinterval``; default 0.5 ms so that a camera thread holding the
        interpreter lock delays the loop by at most that).
    """

    coils: CoilSystem
    driver: FieldDriver
    limits: Any
    rate_hz: float
    duration: float
    record: str | Path
    field_program: FieldProgram | None = None
    controller: Controller | None = None
    camera: Any = None
    tracker: Any = None
    camera_every: int = 1
    config: dict = field(default_factory=dict)
    on_tick: Callable[[int, float], None] | None = None
    clock: Clock | None = None
    timing: LinkTiming | None = None
    suspender: TrackingSuspender | None = None
    warmup: Sequence[Callable[[], Any]] = ()
    calibration: dict = field(default_factory=dict)
    camera_thread: bool | None = None
    first_frame_timeout: float = 30.0
    priority: int | None = -10
    realtime_priority: int | None = 10
    switch_interval: float | None = 0.0005
    monitor: Any = None

    def __post_init__(self):
        if not (0 < float(self.rate_hz) <= 1000):
            raise ValueError(f"rate_hz must be in (0, 1000] Hz, got {self.rate_hz}")
        if not (float(self.duration) > 0 and math.isfinite(float(self.duration))):
            raise ValueError(f"duration must be > 0 s (finite), got {self.duration}")
        if (self.field_program is None) == (self.controller is None):
            raise ValueError("give exactly one of field_program (open loop) or controller")
        if int(self.camera_every) < 1:
            raise ValueError(f"camera_every must be >= 1, got {self.camera_every}")
        if self.suspender is not None and (self.camera is None or self.tracker is None):
            raise ValueError("a tracking suspender needs a camera and a tracker")
        if self.priority is not None and not (-20 <= int(self.priority) <= 19):
            raise ValueError(f"priority = {self.priority!r} is out of range; allowed range is "
                             f"-20..19 (niceness)")
        if self.realtime_priority is not None and not (1 <= int(self.realtime_priority) <= 99):
            raise ValueError(f"realtime_priority = {self.realtime_priority!r} is out of range; "
                             f"allowed range is 1..99 (SCHED_FIFO)")
        if self.switch_interval is not None and not (1e-6 <= self.switch_interval <= 0.1):
            raise ValueError(f"switch_interval = {self.switch_interval!r} s is out of range; "
                             f"allowed range is 1e-6..0.1 s")
        self._clock = as_clock(self.clock)
        self._stop_request = threading.Event()
        self._stop_reason = ""
        self._pause_request = threading.Event()
        self._pause_reason = ""
        self.record_path: Path | None = None

    # ------------------------------------------------------------------ control
    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask the loop to stop safely at its next period (status ``abort``); thread-safe."""
        self._stop_reason = reason
        self._stop_request.set()

    def request_pause(self, reason: str = "pause requested") -> None:
        """Coils to zero from the next period until :meth:`request_resume` (state
        ``paused``; the run's time and schedule go on); thread-safe."""
        self._pause_reason = reason
        self._pause_request.set()

    def request_resume(self) -> None:
        """Undo :meth:`request_pause` at the next period; thread-safe."""
        self._pause_request.clear()

    def precheck(self) -> None:
        """Refuse a waveform that breaks a coil limit, before anything moves (open loop: the
        whole schedule at the control rate; closed loop: the largest field the controller may
        command, ``controller.max_field`` if it has one)."""
        dt = 1.0 / self.rate_hz
        t = np.arange(0.0, self.duration + 0.5 * dt, dt)
        if self.field_program is not None:
            self.coils.check_waveform(t, self.field_program(t))
        else:
            bmax = float(getattr(self.controller, "max_field", 0.0))
            if bmax > 0:
                lim = np.abs(self.coils.max_field)
                if np.any(bmax > lim):
                    raise ValueError(f"controller max_field {bmax:.4g} T exceeds the coils' "
                                     f"static limit {lim.min():.4g} T")
        if self.timing is not None and abs(self.timing.period_s - dt) > 1e-12:
            raise ValueError(f"timing.period_s = {self.timing.period_s} s does not match "
                             f"rate_hz = {self.rate_hz} Hz")

    # ------------------------------------------------------------------ run
    def run(self) -> ExperimentResult:
        """Run. Always leaves the driver commanded to zero and the record closed.

        Raises
        ------
        ValueError
            From :meth:`precheck`, or if the record already holds a run (before anything is
            written or moved).
        Exception
            A fault during the run is re-raised after the record is closed with ``fail``.
        """
        self.precheck()
        clock = self._clock
        dt = 1.0 / self.rate_hz
        rec = RunRecorder(self.record)
        self.record_path = rec.path
        self.run_id = rec.run_id
        threaded_camera = (self.camera_thread if self.camera_thread is not None
                           else not clock.virtual) and self.camera is not None
        rec.start({**self.config, "rate_hz": self.rate_hz, "duration_s": self.duration},
                  clock="virtual" if clock.virtual else "monotonic",
                  rate_hz=self.rate_hz, duration_s=self.duration,
                  timing=self.timing.to_dict() if self.timing else None,
                  calibration=self.calibration,
                  camera={"present": self.camera is not None, "threaded": threaded_camera,
                          "every": self.camera_every})
        rec.descriptor()
        t0 = clock.now()
        mon = self.monitor
        if mon is not None:
            mon.attach(self, rec.run_id, {"config": self.config, "rate_hz": self.rate_hz,
                                          "duration_s": self.duration,
                                          "calibration": self.calibration})
            mon.state("precheck")

        def link_event(kind: str, **data) -> None:
            rec.event(f"link.{kind}", clock.now() - t0, **data)
            if mon is not None:
                mon.event(f"link.{kind}", clock.now() - t0, **data)

        link = getattr(self.driver, "link", None)
        if link is not None and hasattr(link, "on_event"):
            try:
                link.on_event = link_event
            except AttributeError:
                pass

        old = {}

        def handler(signum, frame):
            self.request_stop(f"stopped by {signal.Signals(signum).name}")

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM,):
                old[sig] = signal.signal(sig, handler)
        lags: list[float] = []
        status, reason = "success", ""
        worker: CameraWorker | None = None
        state = "precheck"
        try:
            for fn in self.warmup:
                fn()
            if threaded_camera:
                worker = CameraWorker(self.camera, self.tracker, clock,
                                      min_interval=0.9 * self.camera_every * dt).start()
                if not worker.wait_first(self.first_frame_timeout):
                    raise RuntimeError(
                        f"camera gave no tracked frame within {self.first_frame_timeout:g} s "
                        f"before arming ({worker.last_error or 'source exhausted'})")
            self.driver.connect()
            self.driver.arm(self.limits)
            state = "running"
            rec.event("armed", 0.0)
            if mon is not None:
                mon.state("armed")
            real = not clock.virtual
            with _realtime(self.priority if real else None,
                           self.realtime_priority if real else None,
                           self.switch_interval if real else None, rec):
                self._loop(rec, clock, dt, lags, worker)
        except (KeyboardInterrupt, _Stop) as exc:
            status = "abort"
            reason = (str(exc) if isinstance(exc, _Stop) else "stopped by Ctrl-C (SIGINT)")
        except Exception as exc:  # any fault: record it, go safe, re-raise after closing
            status = "fail"
            reason = f"{type(exc).__name__}: {exc}"
            if state == "precheck":
                reason = f"before arming: {reason}"
            res = self._finish(rec, status, reason, lags, worker)
            exc.add_note(f"run {res.status}; record {res.record}")
            raise
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)
        return self._finish(rec, status, reason, lags, worker)

    def _loop(self, rec: RunRecorder, clock: Clock, dt: float, lags: list[float],
              worker: CameraWorker | None) -> None:
        from .roboclaw import CoilOvercurrentError, RoboClawError

        status_every = self.timing.status_every if self.timing else max(1,
                                                                         int(self.rate_hz // 5))
        stop_mask = _stop_mask()
        pose = conf = frame_t = frame_age = None
        tracked_before = None
        susp = self.suspender
        if susp is not None:
            susp.reset()
        mon = self.monitor
        shown = None
        manual = False
        t0 = clock.now()
        n_steps = int(round(self.duration * self.rate_hz))
        for k in range(n_steps + 1):
            target = t0 + k * dt
            now = clock.sleep_until(target)
            if self._stop_request.is_set():
                raise _Stop(self._stop_reason or "stop requested")
            t = now - t0
            lag = now - target
            lags.append(lag)
            # -- camera
            new = None
            if worker is not None:
                fe = worker.take()
                if fe is not None:
                    new = fe.estimate
                    frame_t, frame_age = fe.frame_t, clock.now() - fe.arrival_t
                    if mon is not None:
                        mon.frame(fe.frame, fe.frame_t, fe.estimate)
            elif self.camera is not None and k % self.camera_every == 0:
                frame, ft = self.camera.read()
                if frame is not None and self.tracker is not None:
                    new = self.tracker.update(frame, t)
                    frame_t, frame_age = float(ft), 0.0
                    if mon is not None:
                        mon.frame(frame, float(ft), new)
            if new is not None:
                if new.lost:
                    if tracked_before is not False:
                        rec.event("tracking_lost", t, reason=new.reason)
                    pose, conf = None, 0.0
                    tracked_before = False
                else:
                    if tracked_before is False:
                        rec.event("tracking_regained", t)
                    pose, conf = new.as_array(), float(new.confidence)
                    tracked_before = True
            # -- suspenders
            if susp is not None and (new is not None or susp.paused):
                action = susp.update(t, pose is not None)
                if action == "suspend":
                    rec.event("suspend", t, reason=f"tracking lost for more than "
                                                    f"{susp.lost_after_s:g} s")
                elif action == "resume":
                    rec.event("resume", t)
                elif action == "abort":
                    rec.event("suspend_abort", t)
                    raise _Stop(f"tracking lost: not regained within {susp.resume_within_s:g} s "
                                f"of the pause")
            if self._pause_request.is_set() != manual:
                manual = not manual
                rec.event("pause" if manual else "resume", t,
                          reason=self._pause_reason if manual else "resume requested")
                if mon is not None:
                    mon.event("pause" if manual else "resume", t)
            paused = (susp is not None and susp.paused) or manual
            if mon is not None and shown != paused:
                shown = paused
                mon.state("paused" if paused else "running",
                          "tracking lost" if paused and not manual else
                          (self._pause_reason if manual else ""))
            # -- field and coils
            if paused:
                B = np.zeros(2)
            elif self.controller is not None:
                B = np.asarray(self.controller.update(t, pose), dtype=float)
            else:
                assert self.field_program is not None  # open loop (checked in __post_init__)
                B = self.field_program(t)
            duty = self.coils.duty_for_field(B)
            current = None
            try:
                self.driver.set_duty(float(duty[0]), float(duty[1]))
            except RoboClawError:
                if _is_fault(self.driver):
                    raise
            try:
                current = self.driver.read_currents()
            except CoilOvercurrentError as exc:
                rec.sample(k=k, t=t, lag=lag, state="running", B=B, duty=duty,
                           I=getattr(exc, "currents", None), pose=pose, conf=conf,
                           frame_t=frame_t, frame_age=frame_age)
                raise
            except RoboClawError:
                if _is_fault(self.driver):
                    raise
            if k % status_every == 0 and hasattr(self.driver, "read_status"):
                try:
                    word = int(self.driver.read_status())
                except RoboClawError:
                    if _is_fault(self.driver):
                        raise
                    word = 0
                if word & stop_mask:
                    rec.sample(k=k, t=t, lag=lag, state="paused" if paused else "running",
                               B=B, duty=duty, I=current, pose=pose, conf=conf,
                               frame_t=frame_t, frame_age=frame_age)
                    names = _status_names(word & stop_mask)
                    rec.event("status_fault", t, status=word, flags=names)
                    raise _StatusFault(f"controller status {word:#010x}: {', '.join(names)}")
            rec.sample(k=k, t=t, lag=lag, state="paused" if paused else "running", B=B,
                       duty=duty, I=current, pose=pose, conf=conf, frame_t=frame_t,
                       frame_age=frame_age)
            if mon is not None:
                mon.sample({"k": k, "t": t, "lag": lag, "state": "paused" if paused else
                            "running", "B": [float(B[0]), float(B[1])],
                            "duty": [float(duty[0]), float(duty[1])],
                            "I": None if current is None else [float(current[0]),
                                                               float(current[1])],
                            "pose": None if pose is None else [float(x) for x in pose],
                            "conf": conf, "frame_age": frame_age})
                if k % 10 == 0 and hasattr(self.driver, "link_health"):
                    try:
                        mon.health(self.driver.link_health())
                    except Exception:  # noqa: BLE001 - diagnostics only
                        pass
            if self.on_tick is not None:
                self.on_tick(k, t)

    def _finish(self, rec: RunRecorder, status: str, reason: str, lags: list[float],
                worker: CameraWorker | None) -> ExperimentResult:
        safe_ok = False
        health: dict = {}
        try:
            try:  # coils to zero first, then wait for the camera thread
                safe_ok = bool(self.driver.safe())
            finally:
                if worker is not None:
                    worker.stop()
                fn = getattr(self.driver, "link_health", None)
                if fn is not None:
                    try:
                        health = dict(fn())
                    except Exception:  # noqa: BLE001 - diagnostics only
                        health = {}
                self.driver.close()
        finally:
            jit = _jitter(lags, 1.0 / self.rate_hz)
            extra = {"camera": worker.stats()} if worker is not None else {}
            rec.stop(status, reason, safe=safe_ok, jitter=jit, link_health=health,
                     exit_code=EXIT_CODES.get(status, 1), **extra)
            if self.monitor is not None:
                self.monitor.health(health)
                self.monitor.state("stopped", reason, status=status)
        return ExperimentResult(status, rec.path, len(lags), jit, reason, rec.run_id,
                                safe_ok, health)


class _realtime:
    """Raise the niceness of this process's threads and shorten the interpreter's switch
    interval for the duration of the loop; restore both afterwards."""

    def __init__(self, priority: int | None, fifo: int | None, switch: float | None,
                 rec: RunRecorder):
        self.priority, self.fifo, self.switch, self.rec = priority, fifo, switch, rec
        self._old: dict[int, int] = {}
        self._old_switch: float | None = None
        self._old_sched: tuple[int, int] | None = None

    def __enter__(self):
        import os
        import sys

        if self.switch is not None:
            self._old_switch = sys.getswitchinterval()
            sys.setswitchinterval(self.switch)
        if self.fifo is not None:
            if hasattr(os, "sched_setscheduler"):
                try:
                    old = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(self.fifo)))
                    self._old_sched = old
                    self.rec.event("realtime", 0.0, policy="SCHED_FIFO", priority=self.fifo,
                                   obtained=True)
                except OSError as exc:
                    self.rec.event("realtime", 0.0, policy="SCHED_FIFO", priority=self.fifo,
                                   obtained=False, reason=f"{type(exc).__name__}: {exc}")
            else:
                self.rec.event("realtime", 0.0, policy="SCHED_FIFO", obtained=False,
                               reason="not available on this system")
        if self.priority is None or not hasattr(os, "setpriority"):
            return self
        try:
            tids = [int(x) for x in os.listdir("/proc/self/task")]
        except OSError:
            tids = [0]
        denied = None
        for tid in tids:
            try:
                old = os.getpriority(os.PRIO_PROCESS, tid)
                os.setpriority(os.PRIO_PROCESS, tid, int(self.priority))
                self._old[tid] = old
            except OSError as exc:
                denied = exc
        if denied is not None:
            self.rec.event("priority", 0.0, requested=int(self.priority), obtained=False,
                           reason=f"{type(denied).__name__}: {denied} (normal priority)")
        else:
            self.rec.event("priority", 0.0, requested=int(self.priority), obtained=True,
                           threads=len(self._old))
        return self

    def __exit__(self, *exc):
        import os
        import sys

        if self._old_sched is not None:
            try:
                os.sched_setscheduler(0, self._old_sched[0], os.sched_param(self._old_sched[1]))
            except OSError:
                pass
        for tid, old in self._old.items():
            try:
                os.setpriority(os.PRIO_PROCESS, tid, old)
            except OSError:
                pass
        if self._old_switch is not None:
            sys.setswitchinterval(self._old_switch)
        return False


def _stop_mask() -> int:
    from . import roboclaw

    return int(getattr(roboclaw, "STATUS_STOP_MASK", roboclaw.STATUS_ERROR_MASK))


def _status_names(bits: int) -> list[str]:
    from .roboclaw import StatusFlag

    names = [f.name for f in StatusFlag if f.value and bits & f.value and f.name]
    rest = bits & ~sum(f.value for f in StatusFlag)
    if rest:
        names.append(f"{rest:#010x}")
    return names


def _jitter(lags: list[float], dt: float) -> dict:
    if not lags:
        return {}
    a = np.asarray(lags)
    return {"mean_ms": float(a.mean() * 1e3), "p99_ms": float(np.percentile(a, 99) * 1e3),
            "max_ms": float(a.max() * 1e3), "period_ms": dt * 1e3,
            "late_periods": int(np.sum(a > dt))}


# ------------------------------------------------------------------------------ simulated rig


class Plant:
    """A simulated swimmer swimming in the field of the (emulated) coils, advanced on demand.

    ``pose(t)`` integrates the full model from the last query time to ``t`` [s] holding the
    field read from ``field_source()`` (zero-order hold), and returns
    ``(x, y, theta_1..theta_N)`` [m, m, rad].
    """

    def __init__(self, swimmer: Swimmer, field_source: Callable[[], np.ndarray],
                 q0=None, offset=(0.0, 0.0)):
        from ..fields.program import constant

        self._constant = constant
        self.swimmer = swimmer
        self.field_source = field_source
        self.q = np.zeros(swimmer.n_state) if q0 is None else np.asarray(q0, dtype=float).copy()
        self.q[:2] += offset
        self.t = 0.0
        self.history: list[tuple[float, np.ndarray]] = [(0.0, self.q.copy())]
        self._lock = threading.Lock()

    def _advance(self, q, t_from: float, t_to: float, b) -> np.ndarray:
        tr = simulate(self.swimmer, self._constant(float(b[0]), float(b[1])), (t_from, t_to), q,
                      method=Dop853(rtol=1e-7, atol=1e-9), save_at=[t_from, t_to])
        return tr.q[-1].copy()

    def warmup(self) -> None:
        """Compile the integrator on a copy of the state (the plant does not move)."""
        self._advance(self.q.copy(), 0.0, 1e-3, np.array([1e-3, 0.0]))

    def pose(self, t: float) -> np.ndarray:
        with self._lock:
            if t > self.t:
                b = np.asarray(self.field_source(), dtype=float)
                self.q = self._advance(self.q, self.t, t, b)
                self.t = t
                self.history.append((t, self.q.copy()))
            return self.q.copy()


class SimulatedRig:
    """Emulated RoboClaw on a pty + simulated swimmer + rendered camera, behind the real
    interfaces (``CoilDriver`` over serial, ``Camera.read()``), all on one clock.

    Use as a context manager; ``driver_url`` is the emulator's pty, ``camera`` a
    :class:`~magswim.lab.camera.RenderedCamera` of the plant, ``clock`` the clock to give the
    :class:`Experiment` and the driver.

    Parameters
    ----------
    swimmer : Swimmer
    coils : CoilSystem
    px_per_m : float
        Camera scale [px/m].
    width : float
        Link thickness for the renderer [m].
    size : (int, int)
        Frame size [px].
    serial_timeout : float
        The emulator's initial serial timeout [s] (the driver programs its own on connect).
    render : dict, optional
        Renderer options (default blur 1 px, noise sigma 3, seed 0).
    clock : Clock, optional
        Default real time; a :class:`~magswim.lab.clock.VirtualClock` makes a run
        independent of the machine's load.
    emulator_options : dict, optional
        Extra keywords for :class:`~magswim.lab.emulator.RoboClawEmulator`.
    """

    def __init__(self, swimmer: Swimmer, coils: CoilSystem, px_per_m: float = 1e4,
                 width: float = 0.6e-3, size=(640, 480), serial_timeout: float = 0.0,
                 render: dict | None = None, clock: Clock | None = None,
                 emulator_options: dict | None = None):
        self.swimmer = swimmer
        self.coils = coils
        self.px_per_m = px_per_m
        self.width = width
        self.size = size
        self.serial_timeout = serial_timeout
        self.render = {"blur": 1.0, "noise_sigma": 3.0, "seed": 0, **(render or {})}
        self.clock = as_clock(clock)
        self.emulator_options = dict(emulator_options or {})
        self.emulator: RoboClawEmulator | None = None
        self.plant: Plant | None = None
        self.camera: RenderedCamera | None = None
        self.driver_url: str | None = None
        self._t0: float | None = None

    @classmethod
    def virtual(cls, swimmer: Swimmer, coils: CoilSystem, **kw) -> SimulatedRig:
        """A rig on a fresh :class:`~magswim.lab.clock.VirtualClock`."""
        return cls(swimmer, coils, clock=VirtualClock(), **kw)

    def __enter__(self) -> SimulatedRig:
        from .camera import RenderedCamera
        from .emulator import RoboClawEmulator

        opts = dict(self.emulator_options)
        if self.clock.virtual:
            opts.setdefault("clock", self.clock)
        self.emulator = RoboClawEmulator(
            resistance=(self.coils.x.wire_resistance, self.coils.y.wire_resistance),
            inductance=(self.coils.x.inductance, self.coils.y.inductance),
            battery_voltage=self.coils.supply_voltage, serial_timeout=self.serial_timeout,
            **opts,
        )
        self.driver_url = self.emulator.start()
        clock = self.clock
        self._t0 = clock.now()

        def field_now():
            return self.coils.field_for_currents(np.asarray(self.emulator.currents()))

        self.plant = Plant(self.swimmer, field_now)

        def pose_fn(t):
            return self.plant.pose(t)

        self.camera = RenderedCamera(pose_fn, self.swimmer.lengths, self.width, self.px_per_m,
                                     size=self.size, origin_px=(self.size[0] / 2,
                                                                self.size[1] / 2),
                                     clock=clock.now, **self.render)
        return self

    def warmup(self, tracker=None) -> None:
        """Compile the plant's integrator and prime OpenCV and a copy of ``tracker`` on a
        rendered frame of the start pose (nothing the run records is touched)."""
        from .render import render_frames

        assert self.plant is not None
        self.plant.warmup()
        if tracker is not None:
            kw = {k: v for k, v in self.render.items() if k != "seed"}
            frames, _ = render_frames(self.plant.q[None, :], self.swimmer.lengths, self.width,
                                      self.px_per_m, size=self.size,
                                      origin_px=(self.size[0] / 2, self.size[1] / 2), **kw)
            copy.deepcopy(tracker).update(frames[0], 0.0)

    def __exit__(self, *exc) -> None:
        if self.emulator is not None:
            self.emulator.stop()
