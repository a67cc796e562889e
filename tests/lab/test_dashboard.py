"""The live lab dashboard, tested in a real browser: headless Chromium from the system's
packages (``apt-get install -y chromium``; ``.ci/run`` installs it), driven by Playwright
(``executable_path``: Playwright downloads no browser here).

The live test runs a hardware-in-the-loop run on the real clock (the RoboClaw emulator on a
pty, the simulated swimmer, the rendered camera, the real tracker) with the dashboard, and
checks what a person would: the page shows values that change and agree with the record, it
updates at >= 10 Hz with < 200 ms from the loop publishing a sample to the page drawing it,
PAUSE and RESUME pause and resume the run, and STOP ends it safely (the emulator's duty at
zero within 100 ms of the server receiving the click while the loop keeps time; on a machine
so loaded that the loop itself misses its schedule the bound grows by the loop's worst
lateness, and the test says so; status abort, reason "stopped from dashboard"). The
measurements are printed (always) and written to ``dashboard_measurements.json`` in the test's
tmp folder.

Without a token every request and websocket gets 403; a replay shows the record's last
sample and scrubs; ``magswim run --dashboard`` and ``magswim runs view`` serve the page; a
missing ``dashboard`` extra is one line. Set ``MAGSWIM_WRITE_SCREENSHOT=1`` to copy the live
screenshot to ``docs/dashboard.png``.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import textwrap
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from magswim.lab.record import read_record

ROOT = Path(__file__).resolve().parents[2]
STOP_REASON = "stopped from dashboard"
BROWSER_NICE = 0


def _chromium() -> str | None:
    """The system's Chromium (MAGSWIM_CHROMIUM overrides)."""
    if os.environ.get("MAGSWIM_CHROMIUM"):
        return os.environ["MAGSWIM_CHROMIUM"]
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _as_a_user(exe: str, folder: Path) -> str:
    """Run the browser as a lab user's browser would run.

    As root, Chromium raises its compositor, IO and audio threads to niceness -8, which a
    user's browser cannot (it lacks CAP_SYS_NICE); on a 2-core machine those threads then
    compete with the run's own threads (niceness -10), among them the in-process RoboClaw
    emulator that must answer within a few milliseconds. Dropping CAP_SYS_NICE (setpriv)
    gives the browser a user's priorities (``MAGSWIM_BROWSER_NICE`` sets its niceness;
    default 0, a user's)."""
    setpriv = shutil.which("setpriv")
    if os.geteuid() != 0 or setpriv is None:
        return exe
    nice = int(os.environ.get("MAGSWIM_BROWSER_NICE", BROWSER_NICE))
    wrapper = folder / "chromium-as-user"
    wrapper.write_text(f"#!/bin/sh\nexec nice -n {nice} {setpriv} --inh-caps=-sys_nice "
                       f"--ambient-caps=-sys_nice --bounding-set=-sys_nice {exe} \"$@\"\n")
    wrapper.chmod(0o755)
    return str(wrapper)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    import playwright.sync_api as sync_api  # the test extra installs it (and the dashboard's)

    exe = _chromium()
    if exe is None:  # a real browser is part of the test environment: never skipped
        pytest.fail("no system Chromium: apt-get install -y chromium (.ci/run installs it)")
    exe = _as_a_user(exe, tmp_path_factory.mktemp("chromium"))
    pw = sync_api.sync_playwright().start()
    args = ["--no-sandbox"] if os.geteuid() == 0 else []
    b = pw.chromium.launch(executable_path=exe, args=args, timeout=120_000)
    yield b
    b.close()
    pw.stop()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1440, "height": 900}, device_scale_factor=1)
    pg = ctx.new_page()
    pg.set_default_timeout(60_000)
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    yield pg
    ctx.close()
    assert errors == [], f"JavaScript errors on the page: {errors}"


def _shown(page) -> dict:
    return json.loads(page.locator("#shown").get_attribute("data-sample"))


def _poll(page, js: str, timeout: float = 60.0):
    """Evaluate ``js`` in the page until it is truthy (``wait_for_function`` would evaluate a
    string inside the page, which the page's Content-Security-Policy forbids)."""
    deadline = time.monotonic() + timeout
    while True:
        value = page.evaluate(js)
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {js}")
        time.sleep(0.05)


def _wait_state(page, state: str, timeout: float = 60_000) -> None:
    page.wait_for_selector(f'#state[data-state="{state}"]', state="attached", timeout=timeout)


# ------------------------------------------------------------------------------ the live run


LIVE_TOML = """
[run]
rate_hz = 50
duration_s = 120
record = "{record}"
hil = true

[control]               # closed loop: the page draws the rectangle's waypoints
mode = "closed"
path = "rectangle"
side_mm = 3.0

[camera]
every = 2               # 25 frames a second from the rendered camera

[driver]                # the in-process emulator shares 2 busy cores with a browser: a
reply_timeout_ms = 20   # generous wire timeout keeps a late reply from faulting the link
retries = 3
max_consecutive_failures = 20
"""


def test_live_run_in_the_browser_pause_resume_and_stop(tmp_path, page, monkeypatch, capsys):
    from magswim.lab import runner
    from magswim.lab.dashboard import DashboardMonitor, DashboardServer
    from magswim.lab.experiment import load_experiment, run_from_config

    rigs = []
    enter = runner.SimulatedRig.__enter__

    def capture(self):  # keep a handle on the rig's emulator (its received packets)
        rigs.append(enter(self))
        return rigs[-1]

    monkeypatch.setattr(runner.SimulatedRig, "__enter__", capture)
    exp_toml = tmp_path / "live.toml"
    exp_toml.write_text(LIVE_TOML.format(record=tmp_path / "live.jsonl"))
    mon = DashboardMonitor()
    srv = DashboardServer(mon)
    url = srv.start()
    out: dict = {}

    def run(cfg) -> None:
        try:
            out["res"] = run_from_config(cfg, on_start=lambda e: setattr(e, "monitor", mon))
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            out["exc"] = exc

    th = threading.Thread()
    try:
        page.goto(url)
        page.wait_for_selector("#conn.conn-ok")
        assert page.locator("#mode").inner_text() == "LIVE"
        for attempt in range(2):
            out.clear()
            cfg = load_experiment(exp_toml, run__record=str(tmp_path / f"live{attempt}.jsonl"))
            th = threading.Thread(target=run, args=(cfg,), name="test-run")
            th.start()
            deadline = time.monotonic() + 180
            while th.is_alive() and mon.run_state != "running":
                assert time.monotonic() < deadline, "the run did not start within 180 s"
                time.sleep(0.05)
            if th.is_alive():
                break
            # On an overloaded machine the in-process emulator can miss every reply to the
            # connect (before the run's threads get their priority): nothing moved; once more.
            first = read_record(tmp_path / "live0.jsonl")
            assert attempt == 0 and first.reason.startswith("before arming"), out
        _wait_state(page, "running", 120_000)
        assert page.locator("#btn-stop").is_enabled()
        # ---- live values that change (read while the run goes on)
        time.sleep(8.0 if os.environ.get("MAGSWIM_WRITE_SCREENSHOT") == "1" else 2.5)
        reads = []
        count = "[window.magswim.stats.updates, performance.now()]"
        u0, p0 = page.evaluate(count)
        for _ in range(8):
            reads.append(_shown(page))
            time.sleep(0.25)
        u1, p1 = page.evaluate(count)
        stats = page.evaluate("window.magswim.summary()")
        assert page.locator("#status").get_attribute("data-status") == ""
        health = page.locator('#health td[data-key="transactions"]').inner_text()
        lag_text = page.locator("#v-lag").inner_text()
        cam_note = page.locator("#cam-note").inner_text()
        shot = tmp_path / "dashboard.png"
        page.screenshot(path=str(shot))
        # ---- pause and resume from the page
        page.click("#btn-pause")
        _wait_state(page, "paused")
        assert "by the user" in page.locator("#reason").inner_text()
        time.sleep(0.6)
        page.click("#btn-resume")
        _wait_state(page, "running")
        time.sleep(0.6)
        # ---- stop
        n_before = len(rigs[-1].emulator.received)
        t_click = time.monotonic()
        page.click("#btn-stop")
        _wait_state(page, "stopped")
        th.join(60)
        assert not th.is_alive()
        page.wait_for_selector('#status[data-status="abort"]', state="attached")
        assert page.locator("#reason").get_attribute("data-reason") == STOP_REASON
        acks = page.evaluate("window.magswim.stats.acks")
        packets = rigs[-1].emulator.received[n_before:]
        duties_after = rigs[-1].emulator.duties
    finally:
        if th.is_alive():
            mon.request_stop("test cleanup")
            th.join(60)
        srv.stop()
    assert "exc" not in out, repr(out.get("exc"))
    res = out["res"]
    assert res.status == "abort" and res.reason == STOP_REASON and res.safe is True
    assert duties_after == (0.0, 0.0)
    log = read_record(res.record)
    assert log.status == "abort" and log.reason == STOP_REASON and log.stop["safe"] is True

    # the page showed live values that changed and are the record's
    ks = [r["k"] for r in reads]
    assert ks == sorted(ks) and len(set(ks)) >= 6, ks
    assert len({tuple(r["I"]) for r in reads if r["I"]}) >= 6
    by_k = {s["k"]: s for s in log.samples}
    for r in reads:
        rec = by_k[r["k"]]
        assert (r["t"], r["I"], r["B"], r["duty"]) == (rec["t"], rec["I"], rec["B"],
                                                       rec["duty"])
    assert int(health) > 0 and "p99" in lag_text and "confidence" in cam_note

    # it updated at >= 10 Hz with < 200 ms from the loop's sample to the page's drawing
    rate = (u1 - u0) / ((p1 - p0) / 1e3)  # updates per second of the page's own clock
    draw = stats["lat_draw_ms"]
    recv = stats["lat_recv_ms"]
    assert len(draw) >= 20 and rate >= 10.0, stats
    assert statistics.median(draw) < 200.0, draw
    assert stats["frame_hz"] > 0

    # PAUSE and RESUME are in the record, with the coils at zero in between
    (pause,) = log.events_of("pause")
    (resume,) = log.events_of("resume")
    assert pause["reason"] == "paused from dashboard" and resume["t"] > pause["t"]
    paused = [s for s in log.samples if s["state"] == "paused"]
    assert paused and all(s["duty"] == [0.0, 0.0] for s in paused)

    # STOP: server side (stop message received -> zero duty at the emulator) < 100 ms
    (stop,) = [c for c in srv.controls if c["action"] == "stop"]
    assert stop["ok"] and stop["via"] == "websocket" and stop["click_wall"] is not None
    duty = [p for p in packets if p.command == 34]
    zero = next(p for p in duty if p.time >= stop["recv_mono"] and p.data == bytes(4))
    assert all(p.data == bytes(4) for p in duty if p.time >= zero.time)
    server_ms = (zero.time - stop["recv_mono"]) * 1e3
    browser_ms = (stop["recv_wall"] - stop["click_wall"]) * 1e3
    click_ms = (zero.time - t_click) * 1e3
    assert [a["action"] for a in acks] == ["pause", "resume", "stop"]
    assert all(a["ok"] for a in acks)
    measured = {
        "update_rate_hz": rate,
        "frame_rate_hz": stats["frame_hz"],
        "latency_receive_ms": {"median": statistics.median(recv), "p95": _p95(recv),
                               "max": max(recv)},
        "latency_draw_ms": {"median": statistics.median(draw), "p95": _p95(draw),
                            "max": max(draw)},
        "draw_js_ms_median": statistics.median(stats["draw_ms"]),
        "stop_server_ms": server_ms,
        "stop_browser_ms": browser_ms,
        "stop_click_to_zero_duty_ms": click_ms,
        "loop_lateness_ms": res.jitter,
        "link_health": {k: log.stop["link_health"][k] for k in ("timeouts", "retries",
                                                                 "failed_transactions")},
        # the packets around the stop: (ms after the server received it, command, data)
        "stop_packets": [(round((p.time - stop["recv_mono"]) * 1e3, 2), p.command,
                          p.data.hex()) for p in packets
                         if stop["recv_mono"] - 0.05 <= p.time <= zero.time + 0.01],
    }
    # The server passes the stop on at once (a flag); the loop acts on it at its next period
    # (after the transactions of the current one) and then zeroes the coils: < 100 ms while the
    # loop keeps time. On a machine so loaded that the loop itself misses its schedule (p99
    # lateness > 20 ms: the runner's timing, not the dashboard's), the bound grows by the
    # loop's worst lateness.
    keeps_time = res.jitter["p99_ms"] <= 20.0
    bound = 100.0 if keeps_time else 100.0 + res.jitter["max_ms"]
    measured["stop_server_bound_ms"] = bound
    (tmp_path / "dashboard_measurements.json").write_text(json.dumps(measured, indent=2))
    with capsys.disabled():
        brief = {k: v for k, v in measured.items() if k != "stop_packets"}
        print(f"\ndashboard measurements: {json.dumps(brief)}")
        if not keeps_time:
            print(f"the loop missed its schedule (p99 lateness {res.jitter['p99_ms']:.1f} ms): "
                  f"STOP bound {bound:.0f} ms instead of 100 ms")
    assert server_ms < bound, measured
    assert -5.0 < browser_ms < 1000.0, measured
    if os.environ.get("MAGSWIM_WRITE_SCREENSHOT") == "1":
        shutil.copyfile(shot, ROOT / "docs" / "dashboard.png")


def _p95(a) -> float:
    return float(np.percentile(np.asarray(a, dtype=float), 95))


# ------------------------------------------------------------------------------ security


def _get(url: str, method: str = "GET", headers: dict | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(url, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def test_requests_and_websockets_without_the_token_get_403():
    pytest.importorskip("starlette")
    ws_client = pytest.importorskip("websockets.sync.client")
    from websockets.exceptions import InvalidStatus

    from magswim.lab.dashboard import DashboardMonitor, DashboardServer

    mon = DashboardMonitor()
    with DashboardServer(mon) as srv:
        assert srv.host == "127.0.0.1" and srv.url.startswith("http://127.0.0.1:")
        base = f"http://127.0.0.1:{srv.port}"
        tok = srv.token
        assert len(tok) >= 40
        for path in ("/", "/?token=wrong", "/static/app.js", "/static/style.css",
                     f"/static/app.js?token={tok[:-1]}", "/api/snapshot", "/ws", "/nope"):
            code, body = _get(base + path)
            assert code == 403, (path, code)
            assert tok.encode() not in body
        code, _ = _get(base + "/api/stop", "POST")
        assert code == 403 and mon._pending_stop is None and srv.controls == []
        for path in ("/ws", "/ws?token=", f"/ws?token={tok}x"):
            with pytest.raises(InvalidStatus) as err:
                ws_client.connect(f"ws://127.0.0.1:{srv.port}{path}", open_timeout=30)
            assert err.value.response.status_code == 403
        # with the token: the page (its assets carry the token), the API and the websocket
        code, body = _get(f"{base}/?token={tok}")
        assert code == 200 and f"static/app.js?token={tok}".encode() in body
        assert b"https://" not in body and b"http://" not in body  # nothing remote
        code, _ = _get(f"{base}/static/app.js", headers={"X-Magswim-Token": tok})
        assert code == 200
        code, body = _get(f"{base}/api/snapshot?token={tok}")
        assert code == 200 and json.loads(body)["state"] == "idle"
        with ws_client.connect(f"ws://127.0.0.1:{srv.port}/ws?token={tok}",
                               open_timeout=30) as ws:
            hello = json.loads(ws.recv(timeout=30))
            assert hello["type"] == "hello" and hello["mode"] == "live"
        # a stop before the run attached is passed on when it attaches
        code, body = _get(f"{base}/api/stop?token={tok}", "POST")
        assert code == 200 and json.loads(body)["ok"] is True
    assert mon._pending_stop == STOP_REASON

    class Exp:
        reasons: list = []

        def request_stop(self, reason):
            self.reasons.append(reason)

    exp = Exp()
    mon.attach(exp, "run-1", {})
    assert exp.reasons == [STOP_REASON]


def test_static_assets_are_local():
    from importlib import resources

    folder = resources.files("magswim.lab") / "dashboard_static"
    for name in ("index.html", "app.js", "style.css"):
        text = (folder / name).read_text(encoding="utf-8")
        assert "http://" not in text and "https://" not in text and "//cdn" not in text, name


def test_a_remote_host_needs_allow_remote_and_warns(monkeypatch):
    from magswim.lab import dashboard
    from magswim.lab.dashboard import DashboardMonitor, DashboardServer, is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.7")
    assert not is_loopback("lab-pc.example")
    with pytest.raises(ValueError, match="--allow-remote"):
        DashboardServer(DashboardMonitor(), host="0.0.0.0")
    with pytest.raises(ValueError, match="exactly one"):
        DashboardServer()
    # the warning (bound to loopback all the same: this test opens nothing to the network)
    pytest.importorskip("uvicorn")
    lines: list[str] = []
    monkeypatch.setattr(dashboard, "is_loopback", lambda host: False)
    srv = DashboardServer(DashboardMonitor(), host="127.0.0.1", allow_remote=True,
                          warn=lines.append)
    try:
        srv.start()
    finally:
        srv.stop()
    assert len(lines) == 1 and lines[0].startswith("WARNING") and "token" in lines[0]


def test_cli_refuses_a_remote_host_without_allow_remote(tmp_path):
    from click.testing import CliRunner

    from magswim.cli import main

    exp = tmp_path / "exp.toml"
    exp.write_text("[run]\nhil = true\nclock = 'virtual'\nduration_s = 0.2\n")
    r = CliRunner().invoke(main, ["run", str(exp), "--record", str(tmp_path / "r.jsonl"),
                                  "--dashboard", "--host", "0.0.0.0"])
    assert r.exit_code == 2 and "--allow-remote" in r.output, r.output
    assert not (tmp_path / "r.jsonl").exists()
    r = CliRunner().invoke(main, ["run", str(exp), "--record", str(tmp_path / "r.jsonl"),
                                  "--port", "8000"])
    assert r.exit_code == 2 and "need --dashboard" in r.output, r.output


# ------------------------------------------------------------------------------ slow clients


@pytest.mark.slow
def test_a_stuck_browser_holds_up_neither_the_loop_nor_other_browsers():
    pytest.importorskip("starlette")
    ws_client = pytest.importorskip("websockets.sync.client")
    from magswim.lab.dashboard import DashboardMonitor, DashboardServer

    mon = DashboardMonitor()

    class Exp:
        def request_stop(self, reason):
            pass

    mon.attach(Exp(), "fake-run", {"rate_hz": 200.0, "duration_s": 4.0})
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (480, 640), dtype=np.uint8) for _ in range(4)]  # big JPEGs
    with DashboardServer(mon, update_hz=50, frame_hz=30) as srv, contextlib.ExitStack() as stack:
        # a browser that connects and then never reads (its buffers fill, its sends block)
        stuck = socket.socket()
        stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stuck.connect(("127.0.0.1", srv.port))
        key = base64.b64encode(os.urandom(16)).decode()
        stuck.sendall((f"GET /ws?token={srv.token} HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                       f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}"
                       f"\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        # a browser that connects and goes away
        with ws_client.connect(f"ws://127.0.0.1:{srv.port}/ws?token={srv.token}") as gone:
            gone.recv(timeout=30)
        good = stack.enter_context(ws_client.connect(
            f"ws://127.0.0.1:{srv.port}/ws?token={srv.token}", max_size=None))
        newest = {"k": -1, "ages": []}
        done = threading.Event()

        def reader():
            while not done.is_set():
                try:
                    msg = good.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except Exception:  # noqa: BLE001 - closed at the end
                    return
                if isinstance(msg, str):
                    m = json.loads(msg)
                    ks = [d["k"] for d in m.get("docs", []) if d.get("type") == "sample"]
                    if ks and not m.get("history"):
                        newest["k"] = max(ks)
                        newest["ages"].append(time.time() - m["docs"][-1]["wall"])

        rt = threading.Thread(target=reader)
        rt.start()
        # the "loop": 200 Hz for 4 s, a sample each period and a frame every second period
        calls = []
        t0 = time.monotonic()
        n = 800
        for k in range(n):
            target = t0 + k / 200
            while time.monotonic() < target:
                time.sleep(0.0005)
            c0 = time.perf_counter()
            mon.sample({"k": k, "t": k / 200, "lag": 0.0, "state": "running", "B": [0.0, 0.0],
                        "duty": [0.0, 0.0], "I": [0.0, 0.0], "pose": None, "conf": None,
                        "frame_age": None})
            if k % 2 == 0:
                mon.frame(frames[k // 2 % 4], k / 200, None)
            calls.append(time.perf_counter() - c0)
        time.sleep(1.0)
        done.set()
        rt.join(10)
        clients = len(srv._clients)
        stuck.close()
    # the loop's calls never waited (a wait on the stuck browser would last seconds)
    assert max(calls) < 0.1, max(calls)
    assert mon.dropped == 0  # the server drained everything while one browser was stuck
    # the good browser kept up: it got the last sample, each within a second of its making
    assert newest["k"] == n - 1 and max(newest["ages"]) < 1.0, (newest["k"],
                                                                max(newest["ages"]))
    assert clients == 2  # the stuck one and the good one; the closed one is forgotten
    assert srv.frames_encoded > 10


# ------------------------------------------------------------------------------ replay


def _virtual_record(tmp_path) -> Path:
    from magswim.lab.experiment import load_experiment, run_from_config

    cfg = load_experiment(None, run__hil=True, run__clock="virtual", run__duration_s=1.0,
                          run__record=str(tmp_path / "replay.jsonl"), camera__every=5,
                          control__mode="closed", control__side_mm=3.0)
    return run_from_config(cfg).record


def test_replay_shows_the_last_sample_and_scrubs(tmp_path, page):
    from magswim.lab.dashboard import DashboardServer

    rec = _virtual_record(tmp_path)
    log = read_record(rec)
    with DashboardServer(record=rec) as srv:
        page.goto(srv.url)
        _poll(page, f"window.magswim.store.historyDone && window.magswim.store.samples.length "
                    f"=== {len(log.samples)}")
        assert page.locator("#mode").inner_text() == "REPLAY"
        last = log.samples[-1]
        _poll(page, f"JSON.parse(document.getElementById('shown').dataset.sample || '{{}}').k "
                    f"=== {last['k']}")
        shown = _shown(page)
        assert (shown["t"], shown["I"], shown["B"]) == (last["t"], last["I"], last["B"])
        _wait_state(page, "stopped")
        assert page.locator("#status").get_attribute("data-status") == "success"
        assert page.locator("#btn-stop").is_disabled()
        # the planned path of a closed-loop run: the rectangle's waypoints
        assert page.evaluate("window.magswim.store.info.waypoints_m.length") == 5
        # scrub to sample 10
        page.evaluate("(() => { const s = document.getElementById('scrub'); s.value = '10'; "
                      "s.dispatchEvent(new Event('input')); })()")
        _poll(page, "JSON.parse(document.getElementById('shown').dataset.sample).k === "
                    f"{log.samples[10]['k']}")
        shown = _shown(page)
        assert shown["I"] == log.samples[10]["I"] and shown["state"] == "running"
        assert f"sample 11 of {len(log.samples)}" in page.locator("#scrub-label").inner_text()
        page.screenshot(path=str(tmp_path / "replay.png"))


# ------------------------------------------------------------------------------ the CLI


def _url_from(proc, timeout: float = 120.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("dashboard: "):
            return line.split(" ", 1)[1].strip()
    raise AssertionError(f"no dashboard URL; stderr: {proc.stderr.read()}")


@pytest.mark.slow
def test_cli_run_with_the_dashboard_stops_from_it(tmp_path):
    pytest.importorskip("starlette")
    for attempt in range(2):
        record = tmp_path / f"cli{attempt}.jsonl"
        exp = tmp_path / "exp.toml"
        exp.write_text(LIVE_TOML.format(record=record).replace('mode = "closed"',
                                                               'mode = "open"'))
        proc = subprocess.Popen([sys.executable, "-m", "magswim.cli", "run", str(exp),
                                 "--dashboard", "--port", "0"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=tmp_path)
        try:
            url = _url_from(proc)
            assert url.startswith("http://127.0.0.1:") and "?token=" in url
            base, tok = url.split("/?token=")
            assert _get(base + "/")[0] == 403
            code, body = _get(url)
            assert code == 200 and b"magswim" in body
            deadline = time.monotonic() + 180
            while proc.poll() is None:
                snap = json.loads(_get(f"{base}/api/snapshot?token={tok}")[1])
                if snap["state"] == "running":
                    break
                assert time.monotonic() < deadline, "the run did not start within 180 s"
                time.sleep(0.1)
            if proc.poll() is None:
                code, body = _get(f"{base}/api/stop?token={tok}", "POST")
                assert code == 200 and json.loads(body)["ok"] is True
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        # an overloaded machine can fail the connect to the in-process emulator (nothing
        # moved): once more
        if attempt == 0 and proc.returncode == 1 and "before arming" in err:
            continue
        break
    assert proc.returncode == 130, err
    assert STOP_REASON in err and "runs view" in out
    log = read_record(record)
    assert log.status == "abort" and log.reason == STOP_REASON and log.stop["safe"] is True


def test_cli_runs_view_serves_the_replay_until_ctrl_c(tmp_path):
    pytest.importorskip("starlette")
    rec = _virtual_record(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "magswim.cli", "runs", "view", str(rec)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = _url_from(proc, 60)
        base, tok = url.split("/?token=")
        assert _get(base + "/api/snapshot")[0] == 403
        snap = json.loads(_get(f"{base}/api/snapshot?token={tok}")[1])
        assert snap["mode"] == "replay" and snap["status"] == "success"
        code, body = _get(f"{base}/api/stop?token={tok}", "POST")
        assert code == 200 and json.loads(body)["ok"] is False  # nothing to stop
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0


def test_without_the_dashboard_extra_run_works_and_dashboard_is_one_line(tmp_path):
    # a fresh interpreter in which starlette and uvicorn cannot be imported
    exp = tmp_path / "exp.toml"
    exp.write_text("[run]\nhil = true\nclock = 'virtual'\nduration_s = 0.2\n")
    code = textwrap.dedent(f"""
        import sys
        sys.modules['starlette'] = None
        sys.modules['uvicorn'] = None
        import magswim, magswim.lab.dashboard
        from magswim.cli import main
        args = ['run', {str(exp)!r}, '--record', {str(tmp_path / 'r.jsonl')!r}]
        main(args + sys.argv[1:])
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert read_record(tmp_path / "r.jsonl").status == "success"
    p = subprocess.run([sys.executable, "-c", code.replace("r.jsonl", "r2.jsonl"),
                        "--dashboard"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "'dashboard' extra" in lines[0] and "starlette" in lines[0]
    assert "pip install 'magswim[dashboard]'" in lines[0]
    assert not (tmp_path / "r2.jsonl").exists()


# ------------------------------------------------------------------------------ units


def test_a_long_replay_is_thinned_with_its_last_sample_kept():
    from magswim.lab.dashboard import DashboardServer
    from magswim.lab.record import RunLog

    samples = [{"type": "sample", "k": k, "t": k * 1e-3, "lag": 0.0, "B": [0.0, 0.0],
                "I": [float(k), 0.0]} for k in range(1001)]
    log = RunLog({"type": "start", "config": {}, "rate_hz": 1000.0}, samples,
                 [{"type": "event", "kind": "armed", "t": 0.0}],
                 {"type": "stop", "status": "success", "reason": ""}, run_id="r")
    srv = DashboardServer(record=log, replay_samples=100)
    docs = [json.loads(d) for _, d in srv._docs]
    ks = [d["k"] for d in docs if d["type"] == "sample"]
    assert len(ks) <= 101 and ks[0] == 0 and ks[-1] == 1000 and ks == sorted(ks)
    assert docs[-1] == {"type": "state", "state": "stopped", "reason": "",
                        "status": "success", "time": None}
    assert srv._info["thinned"] == 11 and srv.snapshot()["status"] == "success"


def test_run_info_gives_the_waypoints_of_a_closed_loop_run():
    from magswim.lab.dashboard import run_info
    from magswim.lab.experiment import load_experiment

    for mode in ("open", "closed"):
        cfg = load_experiment(None, run__hil=True, control__mode=mode, control__side_mm=3.0)
        info = run_info({"config": cfg.model_dump(), "rate_hz": 50.0, "duration_s": 10.0,
                         "calibration": {"camera": {"px_per_mm": 10.0,
                                                    "origin_px": [320.0, 240.0]}}})
        assert info["rate_hz"] == 50.0 and info["px_per_mm"] == 10.0
        assert info["lengths_m"] == pytest.approx([5e-3, 5e-3])
        if mode == "open":
            assert info["waypoints_m"] is None and "open loop" in info["planned"]
        else:
            wp = np.asarray(info["waypoints_m"])
            assert wp.shape == (5, 2) and np.allclose(wp[0], wp[-1])
            assert np.ptp(wp[:, 0]) == pytest.approx(3e-3)
    assert run_info(None)["lengths_m"] is None  # no start document: the page falls back
