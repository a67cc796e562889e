"""A live lab dashboard in the browser: ``magswim run ... --dashboard`` and ``magswim runs view``.

What it shows
-------------
One page (``dashboard_static/``: plain HTML, JavaScript and canvas drawing, no remote asset)
for a live run and for a finished record: the newest camera frame with the tracked pose drawn
over it (links, joints, head, confidence); the measured path in millimetres (the centroid of
the tracked links, as the closed-loop controller steers it) with, for a closed-loop run, the
waypoints from the configuration (an open-loop run has no planned path on the page: the
open-loop prediction is not published by the run); the field vector and both coil currents
against time; the run state (precheck, armed, running, paused by the tracking suspender or by
the user, stopped) with its reason and status; the link-health counters; the loop lateness;
the dashboard's own update rate and latency. STOP, PAUSE and RESUME buttons forward to the
run through its :class:`~magswim.lab.monitor.RunMonitor`; a replay (and a live run once it
stopped) has a slider to scrub through time.

How it keeps out of the loop's way
----------------------------------
The control loop only publishes into the monitor (a reference or a bounded append; nothing
waits). :class:`DashboardServer` runs uvicorn (Starlette, websockets) on a background thread
with its own event loop: a drain task takes the monitor's documents every 10 ms, encodes each
once into JSON (small messages, so the interpreter lock is never held for long), keeps a
bounded history and wakes one sender task per browser; the newest camera frame is JPEG-encoded
at most ``frame_hz`` times a second in a worker thread of that event loop (OpenCV releases the
interpreter lock). A slow browser only delays its own sender (it gets the documents it missed
in its next, bigger message, and only the newest frame); a closed one is forgotten.

Security
--------
The server binds to 127.0.0.1 by default and every request (page, scripts, API, websocket)
must carry the run's random token (:func:`secrets.token_urlsafe`, ``?token=...`` in the URL
printed at start, or an ``X-Magswim-Token`` header); anything else gets 403. Another host
needs ``allow_remote=True`` and prints a warning (plain HTTP: the token crosses the network
unencrypted).

Protocol (websocket ``/ws``)
----------------------------
Server to browser: ``hello`` (mode, run information), ``update`` messages (``docs``: the
monitor's sample, event and state documents, each stamped with the server's drain time
``srv``; samples from a :class:`DashboardMonitor` also carry the loop's wall time ``wall``;
``snapshot``: state, reason, status, link health, counters; ``history: true`` while catching
up), ``history_end``, ``ack`` (a request's result), and binary frame messages (4-byte
big-endian header length, JSON header with the pose in pixels, JPEG bytes). Browser to
server: ``{"type": "stop" | "pause" | "resume", "click_wall": <s>}``. The same requests are
``POST /api/stop`` (``pause``, ``resume``); ``GET /api/snapshot`` returns the snapshot.

This module imports Starlette and uvicorn only when a server starts, so ``import magswim``
and ``magswim run`` without ``--dashboard`` work without the ``dashboard`` extra.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import importlib
import ipaddress
import json
import math
import secrets
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qs

from .._json import json_default
from .monitor import RunMonitor

if TYPE_CHECKING:
    import uvicorn

    from .record import RunLog

__all__ = ["DashboardMonitor", "DashboardServer", "DashboardExtraMissing", "require_extra",
           "is_loopback", "run_info", "STOP_REASON", "PAUSE_REASON", "EXTRA_MODULES"]

#: The reason a STOP from the dashboard gives the run (recorded in its stop document).
STOP_REASON = "stopped from dashboard"
#: The reason a PAUSE from the dashboard gives the run.
PAUSE_REASON = "paused from dashboard"
#: Modules of the ``dashboard`` extra and the packages that provide them.
EXTRA_MODULES = {"starlette": "starlette", "uvicorn": "uvicorn", "websockets": "websockets"}

_STATIC = ("index.html", "app.js", "style.css")
#: A browser that has not taken one message in this long is dropped [s].
_SEND_TIMEOUT_S = 15.0
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8"}
_HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": ("default-src 'self'; img-src 'self' blob: data:; "
                                "connect-src 'self'; style-src 'self'; script-src 'self'; "
                                "frame-ancestors 'none'; base-uri 'none'; form-action 'none'"),
}


class DashboardExtraMissing(ImportError):
    """The ``dashboard`` extra is not installed (the message names the missing module)."""


def require_extra() -> None:
    """Import the ``dashboard`` extra's modules or raise :class:`DashboardExtraMissing`.

    Raises
    ------
    DashboardExtraMissing
        With a one-line message naming the missing module and ``pip install
        'magswim[dashboard]'``.
    """
    for mod, pkg in EXTRA_MODULES.items():
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            raise DashboardExtraMissing(
                f"the dashboard needs the 'dashboard' extra (missing module {mod!r} from "
                f"{pkg}): pip install 'magswim[dashboard]'", name=mod) from exc


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is a loopback address."""
    h = host.strip().strip("[]")
    if h.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


# ------------------------------------------------------------------------------ the monitor


class DashboardMonitor(RunMonitor):
    """A :class:`~magswim.lab.monitor.RunMonitor` that stamps what the dashboard measures.

    Each sample gets the loop's wall time ``wall`` (:func:`time.time`, when the loop published
    it, after the coil currents were read): the browser measures its latency against it. The
    newest frame is also kept as one tuple ``latest_view = (frame, t, pose, wall)`` so that a
    reader never pairs a frame with another frame's pose. A stop requested before the run
    attached (during configuration) is passed on when it attaches: the loop then stops before
    its first period commands anything.

    Parameters
    ----------
    maxlen : int
        As for :class:`~magswim.lab.monitor.RunMonitor`.
    """

    def __init__(self, maxlen: int = 2048):
        super().__init__(maxlen)
        self.latest_view: tuple | None = None
        self._pending_stop: str | None = None

    def sample(self, doc: dict) -> None:
        """Publish a sample, stamped with the wall time ``wall`` [s]."""
        doc["wall"] = time.time()
        super().sample(doc)

    def frame(self, frame: Any, t: float, pose: Any = None) -> None:
        """Keep the newest frame with its pose as one tuple (and as the base class does)."""
        self.latest_view = (frame, float(t), pose, time.time())
        super().frame(frame, t, pose)

    def attach(self, experiment: Any, run_id: str | None = None,
               start: dict | None = None) -> None:
        """As the base class; a stop requested before is passed on now."""
        super().attach(experiment, run_id, start)
        pending, self._pending_stop = self._pending_stop, None
        if pending is not None:
            experiment.request_stop(pending)

    def request_stop(self, reason: str = STOP_REASON) -> bool:
        """Stop the run (or, before it attached, as soon as it attaches); True if taken."""
        if self._experiment is None:
            self._pending_stop = reason
            return True
        return super().request_stop(reason)


# ------------------------------------------------------------------------------ helpers


def _dumps(obj: Any) -> str:
    """Compact JSON; non-finite numbers become null (JSON has no NaN)."""
    try:
        return json.dumps(obj, separators=(",", ":"), allow_nan=False, default=json_default)
    except ValueError:
        return json.dumps(_finite(obj), separators=(",", ":"), allow_nan=False,
                          default=json_default)


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _finite(obj.tolist())
    return obj


def run_info(start: dict | None) -> dict:
    """What the page needs to know about a run, from its start document (or the monitor's).

    Parameters
    ----------
    start : dict or None
        A record's start document or :attr:`RunMonitor.start_doc` (``config``, ``rate_hz``,
        ``duration_s``, ``calibration``).

    Returns
    -------
    dict
        ``rate_hz``, ``duration_s``, ``control`` (``open`` or ``closed``), ``px_per_mm`` and
        ``origin_px`` (camera calibration, or None), ``lengths_m`` (link lengths from the
        configuration's swimmer, or None) and ``waypoints_m`` (closed loop: the path the
        controller follows, as ``run_from_config`` builds it; else None), ``planned`` (a
        sentence on what the page shows as the planned path).
    """
    start = start or {}
    cfg = start.get("config") or {}
    cal = start.get("calibration") or {}
    cam = cal.get("camera") or {}
    ctl = (cfg.get("control") or {}) if isinstance(cfg, dict) else {}
    info: dict[str, Any] = {
        "rate_hz": start.get("rate_hz", cfg.get("rate_hz") if isinstance(cfg, dict) else None),
        "duration_s": start.get("duration_s",
                                cfg.get("duration_s") if isinstance(cfg, dict) else None),
        "control": ctl.get("mode", "open"),
        "px_per_mm": cam.get("px_per_mm"),
        "origin_px": cam.get("origin_px"),
        "lengths_m": None,
        "waypoints_m": None,
        "planned": "open loop: the prediction is not published; measured path only",
    }
    try:
        from .experiment import ExperimentConfig

        sections = {k: v for k, v in cfg.items() if k in ExperimentConfig.model_fields}
        if "swimmer" in sections or "field" in sections:
            ec = ExperimentConfig.model_validate(sections)
            sw = ec.swimmer.build(ec.field.b0, ec.field.omega, None)
            lengths = [float(x) for x in sw.lengths]
            info["lengths_m"] = lengths
            if ec.control.mode == "closed":
                from ..planning import load_waypoints_csv, rectangle_points

                if ec.control.path == "rectangle":
                    path = rectangle_points(ec.control.side_mm * 1e-3,
                                            start=(sum(lengths) / 2, 0.0))
                else:
                    path = load_waypoints_csv(ec.control.path)
                info["waypoints_m"] = [[float(x), float(y)] for x, y in path]
                info["planned"] = "closed loop: the waypoints the controller follows"
    except Exception:  # noqa: BLE001 - the page falls back to the tracked point's path
        pass
    if info["control"] == "closed" and info["waypoints_m"] is None:
        info["planned"] = "closed loop: waypoints not available"
    return _finite(info)


def _pose_overlay(pose: Any) -> dict | None:
    """The tracked pose in pixels for the overlay (None without a tracker result)."""
    if pose is None:
        return None
    try:
        joints = [[float(u), float(v)] for u, v in pose.joints_px]
    except (AttributeError, TypeError, ValueError):
        joints = []
    return _finite({"joints_px": joints, "conf": float(getattr(pose, "confidence", 0.0)),
                    "lost": bool(getattr(pose, "lost", False)),
                    "reason": str(getattr(pose, "reason", ""))})


def _encode_image(frame: Any, quality: int) -> tuple[bytes, str]:
    """JPEG (OpenCV) or, without OpenCV, PNG (zlib) bytes of a frame; and the MIME type."""
    import numpy as np

    a = np.asarray(frame)
    if a.dtype != np.uint8:
        a = np.clip(a, 0, 255).astype(np.uint8)
    try:
        import cv2

        ok, buf = cv2.imencode(".jpg", a, [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)])
        if ok:
            return buf.tobytes(), "image/jpeg"
    except ImportError:
        pass
    return _png(a), "image/png"


def _png(a: Any) -> bytes:
    import zlib

    import numpy as np

    if a.ndim == 3 and a.shape[2] == 3:
        a, ctype = np.ascontiguousarray(a[:, :, ::-1]), 2  # BGR (OpenCV order) -> RGB
    else:
        a, ctype = np.ascontiguousarray(a if a.ndim == 2 else a[:, :, 0]), 0
    h, w = a.shape[:2]
    raw = b"".join(b"\x00" + a[i].tobytes() for i in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 1)) + chunk(b"IEND", b""))


@dataclass(eq=False)
class _Client:
    """One connected browser (its sender's state)."""

    wake: asyncio.Event
    acks: collections.deque = field(default_factory=collections.deque)
    sent: int = 0
    peer: str = ""


# ------------------------------------------------------------------------------ the server


class DashboardServer:
    """The dashboard's web server, on a background thread with its own event loop.

    Give ``monitor`` for a live run, or ``record`` for a replay.

    Parameters
    ----------
    monitor : RunMonitor, optional
        The live run's monitor (a :class:`DashboardMonitor` adds the latency stamps).
    record : str, Path or RunLog, optional
        A finished (or killed) run to replay.
    host : str
        Address to bind; default loopback.
    port : int
        TCP port (0: any free port; :attr:`port` says which).
    allow_remote : bool
        Needed for a ``host`` that is not loopback (a warning is printed).
    token : str, optional
        Default :func:`secrets.token_urlsafe` (32 bytes).
    update_hz : float
        Most update messages per second to one browser, (0, 100].
    frame_hz : float
        Most camera frames per second encoded (and sent), (0, 60].
    jpeg_quality : int
        1..100.
    history : int
        Documents kept for a browser that connects later (a live run; >= 100).
    replay_samples : int
        Most samples a replay sends (a longer record is thinned evenly, its last sample
        kept; the page says so); >= 100.
    warn : callable, optional
        ``warn(line)`` for the remote-access warning (default: standard error).

    Raises
    ------
    ValueError
        A non-loopback host without ``allow_remote``; neither or both of ``monitor`` and
        ``record``; a parameter out of range.
    """

    def __init__(self, monitor: RunMonitor | None = None, record: str | Path | RunLog | None = None,
                 *, host: str = "127.0.0.1",
                 port: int = 0, allow_remote: bool = False, token: str | None = None,
                 update_hz: float = 20.0, frame_hz: float = 10.0, jpeg_quality: int = 80,
                 history: int = 100_000, replay_samples: int = 200_000,
                 warn: Callable[[str], None] | None = None):
        if (monitor is None) == (record is None):
            raise ValueError("give exactly one of monitor (a live run) or record (a replay)")
        if not is_loopback(host) and not allow_remote:
            raise ValueError(f"host {host!r} is not a loopback address: the dashboard can "
                             f"stop and pause the run, so serving it to other machines needs "
                             f"--allow-remote (allow_remote=True)")
        if not (0 <= int(port) <= 65535):
            raise ValueError(f"port = {port!r} is out of range; allowed range is 0..65535")
        for name, v, hi in (("update_hz", update_hz, 100.0), ("frame_hz", frame_hz, 60.0)):
            if not (math.isfinite(float(v)) and 0 < float(v) <= hi):
                raise ValueError(f"{name} = {v!r} is out of range; allowed range is (0, {hi:g}]")
        if not (1 <= int(jpeg_quality) <= 100):
            raise ValueError(f"jpeg_quality = {jpeg_quality!r}; allowed range is 1..100")
        if int(history) < 100:
            raise ValueError(f"history = {history!r}; must be >= 100")
        if int(replay_samples) < 100:
            raise ValueError(f"replay_samples = {replay_samples!r}; must be >= 100")
        self.monitor = monitor
        self.mode = "live" if monitor is not None else "replay"
        self.host = host
        self.port = int(port)
        self.allow_remote = bool(allow_remote)
        self.token = token or secrets.token_urlsafe(32)
        self.update_hz = float(update_hz)
        self.frame_hz = float(frame_hz)
        self.jpeg_quality = int(jpeg_quality)
        self._warn = warn or (lambda line: print(line, file=sys.stderr, flush=True))
        #: Every stop, pause and resume request received: ``action``, ``ok``, ``detail``,
        #: ``via``, ``recv_wall`` (time.time), ``recv_mono`` (time.monotonic), ``click_wall``
        #: (the browser's wall time of the click, when it sent one).
        self.controls: list[dict] = []
        self.frames_encoded = 0
        self.encode_s = 0.0
        self.messages_sent = 0
        self.replay_samples = int(replay_samples)
        self._docs: collections.deque = collections.deque(
            maxlen=int(history) if monitor is not None else None)
        self._seq = 0
        self._clients: set[_Client] = set()
        self._frame: tuple[int, bytes] | None = None
        self._frame_t: float | None = None
        self._frame_last = 0.0
        self._info: dict = {}
        self._info_version = 0
        self._run_id: str | None = None
        self._closing = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self._static = {name: (resources.files("magswim.lab") / "dashboard_static" / name)
                        .read_text(encoding="utf-8") for name in _STATIC}
        self._replay: RunLog | None = None
        if record is not None:
            self._load_record(record)

    # ------------------------------------------------------------------ public
    @property
    def url(self) -> str:
        """The page's address with the token (valid once started)."""
        host = self.host
        if host in ("0.0.0.0", "::", ""):
            host = socket.gethostname()
        elif ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/?token={self.token}"

    @property
    def running(self) -> bool:
        """Whether the server thread is serving."""
        return self._thread is not None and self._thread.is_alive()

    def start(self, timeout: float = 30.0) -> str:
        """Bind, start serving on a background thread and return :attr:`url`.

        Raises
        ------
        DashboardExtraMissing
            Without the ``dashboard`` extra.
        OSError
            If the address cannot be bound.
        RuntimeError
            If the server did not start within ``timeout`` s.
        """
        if self.running:
            return self.url
        require_extra()
        import uvicorn

        if not is_loopback(self.host):
            self._warn(f"WARNING: the dashboard listens on {self.host} (not loopback): anyone "
                       f"who can reach port {self.port or 'the port'} and has the URL's token "
                       f"can stop and pause the run, and the page is plain HTTP (not "
                       f"encrypted)")
        fam, kind, proto, _, addr = socket.getaddrinfo(self.host, self.port,
                                                       type=socket.SOCK_STREAM)[0]
        sock = socket.socket(fam, kind, proto)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(addr)
            sock.listen(64)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        self.port = int(sock.getsockname()[1])
        ws = "websockets-sansio" if "websockets-sansio" in _ws_protocols() else "auto"
        config = uvicorn.Config(self._app(), log_level="warning", access_log=False,
                                lifespan="on", ws=ws, timeout_graceful_shutdown=1,
                                ws_ping_interval=None)
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [sock]},
                                        name="magswim-dashboard", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"the dashboard server did not start within {timeout:g} s")
            time.sleep(0.01)
        return self.url

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving (idempotent); open pages see the connection close."""
        self._closing = True
        if self._server is not None:
            self._server.should_exit = True
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._wake_all)
        if self._thread is not None:
            self._thread.join(timeout)
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def wait(self, poll: float = 0.5) -> None:
        """Block until the server stops (``runs view`` serves until Ctrl-C)."""
        while self.running:
            assert self._thread is not None  # running means started
            self._thread.join(poll)

    def __enter__(self) -> DashboardServer:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def snapshot(self) -> dict:
        """State, reason, status, link health and counters (what each update carries)."""
        if self.mode == "replay":
            log = self._replay
            assert log is not None  # a replay loads its record in __init__
            stop = log.stop or {}
            return {"mode": "replay", "run": log.run_id, "state": "stopped",
                    "reason": log.reason, "status": log.status,
                    "link_health": stop.get("link_health", {}), "jitter": stop.get("jitter", {}),
                    "clients": len(self._clients), "docs": len(self._docs)}
        m = self.monitor
        assert m is not None  # live mode: __init__ requires the monitor
        return {"mode": "live", "run": m.run_id, "state": m.run_state, "reason": m.reason,
                "status": m.status, "link_health": dict(m.link_health),
                "dropped": m.dropped, "published": m.published, "frame_t": m.latest_frame_t,
                "clients": len(self._clients), "docs": len(self._docs),
                "frames_encoded": self.frames_encoded}

    # ------------------------------------------------------------------ replay
    def _load_record(self, record: str | Path | RunLog) -> None:
        from .record import RunLog, read_record

        log = record if isinstance(record, RunLog) else read_record(record)
        if log.start is None and not log.samples:
            raise ValueError(f"record {str(getattr(log, 'path', record))!r} holds no run")
        self._replay = log
        self._run_id = log.run_id
        self._info = run_info(log.start)
        self._info_version = 1
        samples = log.samples
        stride = math.ceil(len(samples) / self.replay_samples) if samples else 1
        if stride > 1:
            samples = samples[::stride] + ([samples[-1]] if (len(samples) - 1) % stride else [])
            self._info["thinned"] = stride
            self._info["planned"] = (f"{self._info['planned']}; every {stride}th of "
                                     f"{len(log.samples)} samples shown")
        self._push({"type": "state", "state": "armed", "reason": "", "status": None,
                    "time": (log.start or {}).get("time")})
        for doc in sorted([*samples, *log.events], key=lambda d: (
                float(d.get("t") or 0.0), 0 if d.get("type") == "event" else 1)):
            self._push({k: v for k, v in doc.items() if k != "run"})
        stop = log.stop or {}
        self._push({"type": "state", "state": "stopped", "reason": log.reason,
                    "status": log.status, "time": stop.get("time")})

    # ------------------------------------------------------------------ event-loop side
    def _push(self, doc: dict) -> None:
        self._seq += 1
        self._docs.append((self._seq, _dumps(doc)))

    def _wake_all(self) -> None:
        for c in self._clients:
            c.wake.set()

    def _drain_once(self) -> bool:
        m = self.monitor
        assert m is not None  # drained in live mode only
        if m.run_id != self._run_id and m.run_id is not None:
            self._run_id = m.run_id
            self._info = run_info(m.start_doc)
            self._info_version += 1
        docs = m.drain()
        now = time.time()
        for doc in docs:
            doc["srv"] = now
            self._push(doc)
        return bool(docs)

    def _current_view(self) -> tuple | None:
        m = self.monitor
        assert m is not None  # frames come from a live run only
        view = getattr(m, "latest_view", None)
        if view is not None:
            return view
        t = m.latest_frame_t
        frame, pose = m.latest_frame, m.latest_pose
        if t is None or frame is None or m.latest_frame_t != t:
            return None
        return frame, t, pose, None

    async def _maybe_frame(self) -> bool:
        if not self._clients:  # nobody looks: encode nothing
            return False
        view = self._current_view()
        if view is None:
            return False
        frame, t, pose, wall = view
        now = time.monotonic()
        if t == self._frame_t or now - self._frame_last < 1.0 / self.frame_hz:
            return False
        self._frame_t, self._frame_last = t, now
        t0 = time.perf_counter()
        data, mime = await asyncio.to_thread(_encode_image, frame, self.jpeg_quality)
        self.encode_s += time.perf_counter() - t0
        self.frames_encoded += 1
        shape = getattr(frame, "shape", (0, 0))
        header = _dumps({"type": "frame", "t": t, "wall": wall, "encoded": time.time(),
                         "mime": mime, "w": int(shape[1]), "h": int(shape[0]),
                         "pose": _pose_overlay(pose)}).encode()
        self._frame = (self.frames_encoded, struct.pack(">I", len(header)) + header + data)
        return True

    async def _drain_loop(self) -> None:
        while not self._closing:
            try:
                new = self._drain_once()
                new = await self._maybe_frame() or new
            except Exception as exc:  # noqa: BLE001 - a bad document must not stop the view
                self._push({"type": "event", "kind": "dashboard.error", "t": None,
                            "error": f"{type(exc).__name__}: {exc}"})
                new = True
            if new:
                self._wake_all()
            await asyncio.sleep(0.01)

    def _hello(self) -> str:
        return _dumps({"type": "hello", "mode": self.mode, "run": self._run_id,
                       "info": self._info, "update_hz": self.update_hz,
                       "frame_hz": self.frame_hz, "server_time": time.time(),
                       "stop_reason": STOP_REASON})

    def _update(self, docs: list[str], history: bool = False, gap: bool = False,
                info: bool = False) -> str:
        parts = ['{"type":"update","docs":[', ",".join(docs), '],"snapshot":',
                 _dumps(self.snapshot()), ',"sent":', repr(time.time())]
        if history:
            parts.append(',"history":true')
        if gap:
            parts.append(',"gap":true')
        if info:
            parts.extend([',"run":', _dumps(self._run_id), ',"info":', _dumps(self._info)])
        parts.append("}")
        return "".join(parts)

    def _since(self, cursor: int, limit: int) -> tuple[list[str], int, bool]:
        """Documents after ``cursor`` (at most ``limit``), the new cursor, and whether some
        were already gone from the history."""
        dq = self._docs
        if not dq or dq[-1][0] <= cursor:
            return [], cursor, False
        first = dq[0][0]
        gap = cursor + 1 < first
        start = max(cursor + 1, first) - first
        stop = min(len(dq), start + limit)
        out = [dq[i][1] for i in range(start, stop)]
        return out, dq[stop - 1][0], gap

    def _control(self, action: str, via: str, click_wall=None) -> dict:
        recv_wall, recv_mono = time.time(), time.monotonic()
        ok, detail = False, ""
        if self.mode == "replay":
            detail = "a replay has nothing to control"
        else:
            m = self.monitor
            assert m is not None  # live mode: __init__ requires the monitor
            if m.run_state == "stopped":
                detail = f"the run already stopped ({m.status})"
            elif action == "stop":
                ok = m.request_stop(STOP_REASON)
                detail = STOP_REASON if ok else "no run attached"
            elif action == "pause":
                ok = m.request_pause(PAUSE_REASON)
                detail = PAUSE_REASON if ok else "no run attached yet"
            elif action == "resume":
                ok = m.request_resume()
                detail = "resume requested" if ok else "no run attached yet"
            else:
                detail = f"unknown action {action!r}"
        rec = {"action": action, "ok": bool(ok), "detail": detail, "via": via,
               "recv_wall": recv_wall, "recv_mono": recv_mono,
               "click_wall": float(click_wall) if isinstance(click_wall, int | float) else None}
        self.controls.append(rec)
        return rec

    async def _sender(self, ws: Any, client: _Client) -> None:
        loop = asyncio.get_running_loop()

        async def send_text(text: str) -> None:
            await asyncio.wait_for(ws.send_text(text), _SEND_TIMEOUT_S)

        await send_text(self._hello())
        live = self.mode == "live"
        chunk = 200 if live else 2000
        cursor = 0
        while True:  # catch up on the history in small messages
            docs, cursor, gap = self._since(cursor, chunk)
            if not docs:
                break
            await send_text(self._update(docs, history=True, gap=gap))
            await asyncio.sleep(0)
        await send_text('{"type":"history_end"}')
        info_sent = self._info_version
        frame_sent = self._frame[0] if self._frame is not None and not live else -1
        min_gap = 1.0 / self.update_hz
        last = 0.0
        while not self._closing:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(client.wake.wait(), 0.5)
            client.wake.clear()
            while client.acks:
                await send_text(client.acks.popleft())
            if self._closing:
                break
            wait = last + min_gap - loop.time()
            if wait > 0:
                await asyncio.sleep(wait)
                while client.acks:
                    await send_text(client.acks.popleft())
            docs, cursor, gap = self._since(cursor, 2000)
            info = info_sent != self._info_version
            info_sent = self._info_version
            await send_text(self._update(docs, gap=gap, info=info))
            client.sent += 1
            self.messages_sent += 1
            frame = self._frame
            if frame is not None and frame[0] != frame_sent:
                frame_sent = frame[0]
                await asyncio.wait_for(ws.send_bytes(frame[1]), _SEND_TIMEOUT_S)
            last = loop.time()
            if self._docs and self._docs[-1][0] > cursor:
                client.wake.set()  # more than one message's worth waiting

    async def _receiver(self, ws: Any, client: _Client) -> None:
        while True:
            text = await ws.receive_text()
            try:
                msg = json.loads(text)
            except ValueError:
                continue
            if not isinstance(msg, dict):
                continue
            action = msg.get("type")
            if action in ("stop", "pause", "resume"):
                res = self._control(action, "websocket", msg.get("click_wall"))
                client.acks.append(_dumps({"type": "ack", **res}))
                client.wake.set()

    def _app(self) -> Any:
        """The ASGI application: routes behind the token gate."""
        from starlette.applications import Starlette
        from starlette.requests import Request
        from starlette.responses import JSONResponse, PlainTextResponse, Response
        from starlette.routing import Route, WebSocketRoute
        from starlette.websockets import WebSocket, WebSocketDisconnect

        token = self.token

        async def page(request: Request) -> Response:
            html = self._static["index.html"].replace("__MAGSWIM_TOKEN__", token)
            return Response(html, media_type=_TYPES[".html"], headers=_HEADERS)

        async def static(request: Request) -> Response:
            name = request.path_params["name"]
            if name not in self._static or name == "index.html":
                return PlainTextResponse("not found", status_code=404, headers=_HEADERS)
            return Response(self._static[name], media_type=_TYPES[Path(name).suffix],
                            headers=_HEADERS)

        async def snapshot(request: Request) -> Response:
            return JSONResponse(_finite(self.snapshot()), headers=_HEADERS)

        async def control(request: Request) -> Response:
            action = request.path_params["action"]
            if action not in ("stop", "pause", "resume"):
                return PlainTextResponse("not found", status_code=404, headers=_HEADERS)
            res = self._control(action, "http")
            return JSONResponse(res, headers=_HEADERS)

        async def ws_endpoint(websocket: WebSocket) -> None:
            await websocket.accept()
            client = _Client(asyncio.Event(), peer=str(websocket.client))
            self._clients.add(client)
            tasks = [asyncio.create_task(self._sender(websocket, client)),
                     asyncio.create_task(self._receiver(websocket, client))]
            try:
                await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            finally:
                self._clients.discard(client)
                for t in tasks:
                    t.cancel()
                for t in tasks:
                    with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect,
                                             Exception):
                        await t
                with contextlib.suppress(Exception):
                    await websocket.close()

        @contextlib.asynccontextmanager
        async def lifespan(app):
            self._loop = asyncio.get_running_loop()
            drain = (asyncio.create_task(self._drain_loop()) if self.mode == "live" else None)
            try:
                yield
            finally:
                self._closing = True
                self._wake_all()
                if drain is not None:
                    drain.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await drain

        routes = [Route("/", page), Route("/static/{name}", static),
                  Route("/api/snapshot", snapshot), Route("/api/{action}", control,
                                                          methods=["POST"]),
                  WebSocketRoute("/ws", ws_endpoint)]
        app = Starlette(routes=routes, lifespan=lifespan)
        return _TokenGate(app, token)


def _ws_protocols() -> dict:
    try:
        from uvicorn.config import WS_PROTOCOLS
    except ImportError:  # pragma: no cover - an older uvicorn
        return {}
    return dict(WS_PROTOCOLS)


class _TokenGate:
    """ASGI middleware: a request or websocket without the right token gets 403."""

    def __init__(self, app: Any, token: str):
        self.app = app
        self._token = token.encode()

    def _ok(self, scope: dict) -> bool:
        q = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        given = [v.encode() for v in q.get("token", [])]
        given += [v for k, v in scope.get("headers", []) if k == b"x-magswim-token"]
        return any(secrets.compare_digest(g, self._token) for g in given)

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        kind = scope["type"]
        if kind in ("http", "websocket") and not self._ok(scope):
            if kind == "http":
                body = b"403 Forbidden: this dashboard needs the token from its URL\n"
                await send({"type": "http.response.start", "status": 403,
                            "headers": [(b"content-type", b"text/plain; charset=utf-8"),
                                        (b"content-length", str(len(body)).encode()),
                                        (b"cache-control", b"no-store")]})
                await send({"type": "http.response.body", "body": body})
            else:
                await receive()  # websocket.connect
                await send({"type": "websocket.close", "code": 1008})  # -> HTTP 403
            return
        await self.app(scope, receive, send)
