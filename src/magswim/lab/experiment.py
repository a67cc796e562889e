"""``magswim run experiment.toml``: a validated experiment configuration wired to the runner.

Example ``experiment.toml`` (lab units; every section optional except where noted)::

    [run]
    rate_hz = 50            # control rate
    duration_s = 10
    record = "runs"         # a directory (one <run id>.jsonl per run) or a new .jsonl file
    hil = true              # hardware in the loop: emulator + simulated swimmer + camera
    clock = "real"          # "virtual" (HIL only): simulated time, independent of the load
    priority = -10          # niceness of the run's threads (needs CAP_SYS_NICE; else normal)
    realtime_priority = 10  # SCHED_FIFO priority of the control loop (Linux, CAP_SYS_NICE);
                            # 0 = ordinary scheduling

    [field]                 # as for `magswim simulate`
    b0_mT = 3.0
    freq_Hz = 1.0

    [swimmer]               # the swimmer (HIL plant and tracker lengths)
    magnetoviscous = 0.1
    magnetization_ratio = 2.0

    [driver]                # ignored in HIL mode except the limits
    url = "/dev/ttyACM0"    # any pyserial URL, e.g. spy:///dev/ttyACM0 to trace bytes
    address = 128           # 0x80
    baudrate = 38400
    max_duty = 0.9
    max_current_A = 3.0
    controller_timeout_s = 0.4   # the controller's own serial timeout (0.3..0.5 s)
    # reply_timeout_ms = 6.6     # one attempt's reply timeout; derived from baud and rate
    retries = 2                  # extra attempts per transaction
    # host_heartbeat_s = 0.36    # host watchdog; derived from the rate and the retries
    status_hz = 5                # status word (E-stop, over-temperature...) reads per second
    max_consecutive_failures = 3 # failed transactions in a row that fault the driver

    [coils]
    radius_m = 0.05
    turns = 200
    resistance_ohm = 2.0
    inductance_H = 0.005
    supply_V = 24.0

    [control]
    mode = "open"           # "open": play [field]; "closed": line-of-sight path following
    path = "rectangle"      # closed loop: "rectangle" (side_mm, from the start) or a CSV of
    side_mm = 5.0           #   x_mm, y_mm waypoints
    period_fraction = 0.25  # control update every this fraction of the forcing period

    [camera]
    source = "simulated"    # "simulated" (HIL), "none", a device index like "0", or a video
    px_per_mm = 10.0
    every = 2               # read a frame every this many control periods
    width_mm = 0.6          # link thickness for the tracker

    [suspend]               # tracking-loss suspender (runs with a camera)
    enabled = true
    lost_after_s = 1.0      # tracking lost this long: coils to zero, run paused
    resume_within_s = 5.0   # tracking back within this: resume; else abort

The link timing is derived and checked by :func:`magswim.lab.timing.derive_timing`: a
configuration whose control period cannot meet it is refused before anything runs. Shipped
examples: ``examples/configs/experiment*.toml``.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..config import FieldConfig, SwimmerConfig, apply_overrides, read_toml, validate

if TYPE_CHECKING:
    from ..fields.program import FieldProgram
    from .camera import Camera

__all__ = ["ExperimentConfig", "ClosedLoopField", "load_experiment", "run_from_config"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RunSection(_Strict):
    rate_hz: float = Field(50.0, gt=0, le=1000)
    duration_s: float = Field(10.0, gt=0, le=86400)
    record: str = "runs"
    hil: bool = False
    clock: Literal["real", "virtual"] = "real"
    priority: int | None = Field(-10, ge=-20, le=19)
    realtime_priority: int = Field(10, ge=0, le=99)


class DriverSection(_Strict):
    url: str = ""
    address: int = Field(0x80, ge=0x80, le=0x87)
    baudrate: int = Field(38400, ge=2400, le=460800)
    max_duty: float = Field(0.9, gt=0, le=1)
    max_current_A: float = Field(3.0, gt=0, le=300)
    controller_timeout_s: float = Field(0.4, ge=0.3, le=0.5)
    reply_timeout_ms: float | None = Field(None, gt=0, le=1000)
    retries: int = Field(2, ge=0, le=10)
    host_heartbeat_s: float | None = Field(None, gt=0, le=10)
    status_hz: float = Field(5.0, ge=2, le=1000)
    max_consecutive_failures: int = Field(3, ge=1, le=100)


class CoilSection(_Strict):
    radius_m: float = Field(0.05, gt=0, le=2)
    turns: int = Field(200, ge=1, le=100000)
    resistance_ohm: float = Field(2.0, gt=0)
    inductance_H: float = Field(5e-3, ge=0)
    supply_V: float = Field(24.0, gt=0, le=100)


class CameraSection(_Strict):
    source: str = "simulated"
    px_per_mm: float = Field(10.0, gt=0)
    every: int = Field(2, ge=1, le=1000)
    width_mm: float = Field(0.6, gt=0)


class SuspendSection(_Strict):
    enabled: bool = True
    lost_after_s: float = Field(1.0, gt=0, le=3600)
    resume_within_s: float = Field(5.0, gt=0, le=3600)


class ControlSection(_Strict):
    mode: str = Field("open", pattern="^(open|closed)$")
    path: str = "rectangle"
    side_mm: float = Field(5.0, gt=0, le=1000)
    period_fraction: float = Field(0.25, gt=0, le=10)


class ClosedLoopField:
    """Adapter from a planning controller (``update(t, centroid) -> FieldCommand``) to the
    runner's controller interface (``update(t, pose) -> B``).

    The pose from the tracker is ``(x, y, theta_1..theta_N)``; the controller steers the
    centroid. It is updated every ``control_period`` [s] when a pose is available and the last
    command is held in between (and while tracking is lost); before the first pose the field is
    zero.
    """

    def __init__(self, controller, lengths, control_period: float):
        self.controller = controller
        self.lengths = np.asarray(lengths, dtype=float)
        if not control_period > 0:
            raise ValueError(f"control_period must be > 0 s, got {control_period}")
        self.control_period = float(control_period)
        self._cmd = None
        self._t_last: float | None = None

    @property
    def max_field(self) -> float:
        """Largest field magnitude the controller can command [T]."""
        return float(self.controller.b0 * np.hypot(1.0, self.controller.ratio))

    def centroid(self, pose) -> np.ndarray:
        from ..model.kinematics import link_points

        pts = link_points(np.asarray(pose, dtype=float), self.lengths)
        mid = 0.5 * (pts[1:] + pts[:-1])
        return (mid * self.lengths[:, None]).sum(axis=0) / self.lengths.sum()

    def update(self, t: float, pose) -> np.ndarray:
        due = self._t_last is None or t - self._t_last >= self.control_period - 1e-9
        if pose is not None and due:
            self._cmd = self.controller.update(t, self.centroid(pose))
            self._t_last = t
        if self._cmd is None:
            return np.zeros(2)
        return self._cmd.vector(t)


class ExperimentConfig(_Strict):
    run: RunSection = RunSection()
    field: FieldConfig = FieldConfig()
    swimmer: SwimmerConfig = SwimmerConfig()
    driver: DriverSection = DriverSection()
    coils: CoilSection = CoilSection()
    camera: CameraSection = CameraSection()
    control: ControlSection = ControlSection()
    suspend: SuspendSection = SuspendSection()

    def timing(self):
        """The run's :class:`~magswim.lab.timing.LinkTiming` (ValueError if the control period
        cannot meet it)."""
        from .timing import derive_timing

        d = self.driver
        return derive_timing(self.run.rate_hz, d.baudrate, reply_timeout_ms=d.reply_timeout_ms,
                             retries=d.retries, host_heartbeat_s=d.host_heartbeat_s,
                             controller_timeout_s=d.controller_timeout_s, status_hz=d.status_hz,
                             max_consecutive_failures=d.max_consecutive_failures)

    def check(self) -> ExperimentConfig:
        """Cross-section checks (link timing, camera source vs HIL, clock); returns self."""
        self.timing()
        if self.run.clock == "virtual" and not self.run.hil:
            raise ValueError("run.clock = 'virtual' needs run.hil = true (real hardware keeps "
                             "real time)")
        if self.run.hil and self.camera.source not in ("simulated", "none"):
            raise ValueError(f"camera.source must be 'simulated' or 'none' in HIL mode, got "
                             f"{self.camera.source!r}")
        if not self.run.hil:
            if not self.driver.url:
                raise ValueError("driver.url must name the controller's serial port (or set "
                                 "run.hil = true)")
            src = self.camera.source
            if src == "simulated":
                raise ValueError("camera.source 'simulated' needs run.hil = true (or use "
                                 "'none', a device index or a video file)")
            if src != "none" and not src.isdigit() and not Path(src).is_file():
                raise ValueError(f"camera.source = {src!r}: no such video file (give 'none', "
                                 f"a device index like '0', or an existing video file)")
        return self


def load_experiment(path: str | Path | None = None, **overrides) -> ExperimentConfig:
    """Read and validate an experiment TOML (dotted overrides like ``run__hil=True``).

    Raises
    ------
    ValueError
        One message naming each offending key, its value and the rule, before anything runs.
    """
    data = apply_overrides(read_toml(path, "experiment file"), overrides)
    return validate(ExperimentConfig, data, "experiment").check()


def run_from_config(cfg: ExperimentConfig, on_tick=None, on_start=None):
    """Build coils, driver, camera and tracker from ``cfg`` and run.

    Parameters
    ----------
    cfg : ExperimentConfig
    on_tick : callable, optional
        ``on_tick(k, t)`` after every control period.
    on_start : callable, optional
        ``on_start(experiment)`` once it is built, before it runs (e.g. to keep a handle for
        :meth:`~magswim.lab.runner.Experiment.request_stop`).

    Returns
    -------
    ExperimentResult
    """
    from .clock import VirtualClock, as_clock
    from .coils import CoilSystem, HelmholtzPair
    from .roboclaw import CoilDriver, CoilLimits
    from .runner import Experiment, SimulatedRig, TrackingSuspender
    from .tracking import PixelCalibration, Tracker

    cfg.check()
    timing = cfg.timing()
    c = cfg.coils
    mk: dict[str, Any] = dict(radius=c.radius_m, turns=c.turns, wire_resistance=c.resistance_ohm,
                              inductance=c.inductance_H)
    coils = CoilSystem(HelmholtzPair(axis="x", **mk), HelmholtzPair(axis="y", **mk),
                       supply_voltage=c.supply_V, max_current=cfg.driver.max_current_A,
                       max_duty=cfg.driver.max_duty)
    prog: FieldProgram | None = cfg.field.build()
    sw = cfg.swimmer.build(cfg.field.b0, cfg.field.omega, None)
    limits = CoilLimits(cfg.driver.max_duty, cfg.driver.max_current_A)
    px = cfg.camera.px_per_mm * 1e3
    width = cfg.camera.width_mm * 1e-3
    config = cfg.model_dump()
    origin = (320.0, 240.0)
    calibration = {
        "coils": {ax: {"field_per_amp_T_per_A": float(p.center_field_per_amp),
                       "resistance_ohm": p.wire_resistance, "inductance_H": p.inductance,
                       "radius_m": p.radius, "turns": p.turns}
                  for ax, p in (("x", coils.x), ("y", coils.y))},
        "supply_V": c.supply_V,
        "camera": {"px_per_mm": cfg.camera.px_per_mm, "origin_px": list(origin),
                   "width_mm": cfg.camera.width_mm},
    }

    controller = None
    if cfg.control.mode == "closed":
        from ..planning import LOSController, characterize, load_waypoints_csv, rectangle_points

        ch = characterize(sw, cfg.field.b0, cfg.field.omega)
        lengths = np.asarray(sw.lengths)
        start = np.array([lengths.sum() / 2, 0.0])  # centroid of the straight start pose
        if cfg.control.path == "rectangle":
            path = rectangle_points(cfg.control.side_mm * 1e-3, start=start)
        else:
            path = load_waypoints_csv(cfg.control.path)
        los = LOSController.from_character(path, ch)
        controller = ClosedLoopField(los, lengths, cfg.control.period_fraction
                                     * 2 * np.pi / cfg.field.omega)
        prog = None

    def make(url, camera, clock, warmup=()):
        tracker = None
        if camera is not None:
            tracker = Tracker(sw.lengths, width, PixelCalibration(px, origin),
                              head_hint=(0.0, 0.0))
        # on a virtual clock nothing waits in real time: a generous wire timeout keeps a
        # loaded machine from failing transactions
        reply = max(timing.reply_timeout_s, 0.25) if clock.virtual else timing.reply_timeout_s
        driver = CoilDriver(url, address=cfg.driver.address, baudrate=cfg.driver.baudrate,
                            controller_timeout=cfg.driver.controller_timeout_s,
                            retries=timing.retries, reply_timeout=reply,
                            host_timeout=timing.host_heartbeat_s,
                            max_consecutive_failures=timing.max_consecutive_failures,
                            clock=clock)
        suspender = None
        if camera is not None and cfg.suspend.enabled:
            suspender = TrackingSuspender(cfg.suspend.lost_after_s, cfg.suspend.resume_within_s)
        exp = Experiment(coils=coils, driver=driver, limits=limits, rate_hz=cfg.run.rate_hz,
                         duration=cfg.run.duration_s, record=cfg.run.record,
                         field_program=prog, controller=controller, camera=camera,
                         tracker=tracker, camera_every=cfg.camera.every, config=config,
                         on_tick=on_tick, clock=clock, timing=timing, suspender=suspender,
                         warmup=[partial(fn, tracker) for fn in warmup],
                         calibration=calibration, priority=cfg.run.priority,
                         realtime_priority=cfg.run.realtime_priority or None)
        if on_start is not None:
            on_start(exp)
        return exp

    camera: Camera | None
    if cfg.run.hil:
        clock = VirtualClock() if cfg.run.clock == "virtual" else as_clock(None)
        with SimulatedRig(sw, coils, px_per_m=px, width=width, clock=clock) as rig:
            camera = rig.camera if cfg.camera.source == "simulated" else None
            return make(rig.driver_url, camera, clock, warmup=[rig.warmup]).run()
    camera = None
    if cfg.camera.source != "none":
        from .camera import VideoCamera

        src = int(cfg.camera.source) if cfg.camera.source.isdigit() else cfg.camera.source
        camera = VideoCamera(src)
    return make(cfg.driver.url, camera, as_clock(None)).run()
