"""The CLI's one error boundary: bad input, failures, --debug, Ctrl-C and atomic outputs.

* bad input: one line naming the option, the value and the allowed range, exit code 2, before
  any progress bar or file;
* a failure while running: one line, exit code 1; ``--debug`` (global or per command) prints
  the traceback;
* Ctrl-C (SIGINT to a real ``magswim`` process on a terminal): exit code 130 well within a
  generous bound, no output file, no temporary file, no process left behind;
* outputs are renamed into place only once all of them are complete.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

import magswim.cli.running as cli_running
from magswim.cli import main
from magswim.cli.analysis import _branch_end
from magswim.cli.outputs import _Outputs

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _lines(text: str) -> list[str]:
    return [x for x in text.splitlines() if x.strip()]


# ----------------------------------------------------------------------------- bad input
# (command line, command path in the message, the expected message)
BAD_INPUTS = [
    (["simulate", "--b0-mt", "nan"], "magswim simulate",
     "--b0-mt must be in (0, 1000], got nan"),
    (["simulate", "--b0-mt", "-5"], "magswim simulate", "--b0-mt must be in (0, 1000], got -5.0"),
    (["simulate", "--ratio", "inf"], "magswim simulate",
     "--ratio must be >= 0 and finite, got inf"),
    (["simulate", "--periods", "-1"], "magswim simulate", "--periods must be in (0, 1e6]"),
    (["simulate", "--periods", "3", "--duration", "2"], "magswim simulate",
     "--periods (3) and --duration (2 s) exclude each other"),
    (["simulate", "--duration", "inf"], "magswim simulate",
     "--duration must be in (0, 1e7], got inf"),
    (["simulate", "--rtol", "nan"], "magswim simulate", "--rtol must be in (0, 1), got nan"),
    (["simulate", "--frames", "1"], "magswim simulate", "--frames must be in [2, 10000], got 1"),
    (["simulate", "--animate", "x.avi"], "magswim simulate",
     "--animate must end in .mp4 or .gif, got 'x.avi'"),
    (["simulate", "--preset", "nope"], "magswim simulate", "preset must be one of"),
    (["simulate", "--preset", "paper-rectangle", "--b0-mt", "5"], "magswim simulate",
     "cannot be changed by --b0-mt"),
    (["simulate", "--preset", "elastic-chain", "--mn", "0.2"], "magswim simulate",
     "preset 'elastic-chain' has 10 links"),
    # click's own wording, which changed in 8.2.x
    (["simulate", "--nope"], "magswim simulate", ("No such option '--nope'",
                                                  "No such option: --nope")),
    (["design", "sweep", "--max-ratio", "-1"], "magswim design sweep",
     "--max-ratio must be 0 (no limit) or >= 1 and finite, got -1.0"),
    (["design", "sweep", "--c-max", "nan"], "magswim design sweep",
     "--c-max must be in (0.02, 100], got nan"),
    (["design", "sweep", "--n", "1"], "magswim design sweep", "--n must be in [2, 1000], got 1"),
    (["design", "sweep", "--periods", "1"], "magswim design sweep",
     "--periods must be in [2, 10000], got 1"),
    (["design", "sweep", "--scheduler", "bogus"], "magswim design sweep",
     "--scheduler must be 'local' or tcp://HOST:PORT, got 'bogus'"),
    (["response", "--max", "inf"], "magswim response", "--max must be in (0, 10000] Hz, got inf"),
    (["response", "--kind", "amplitude", "--min", "-1"], "magswim response",
     "--min must be in (0, 1000] mT, got -1.0"),
    (["response", "--min", "5", "--max", "1"], "magswim response", "need 0 < min < max"),
    (["stability", "--ratio", "inf"], "magswim stability",
     "--ratio must be >= 0 and finite, got inf"),
    (["stability", "--freq-hz", "inf"], "magswim stability",
     "--freq-hz must be in (0, 10000] Hz, got inf"),
    (["stability", "--mn", "-5"], "magswim stability", "--mn must be > 0 and finite, got -5.0"),
    (["basins", "--n", "abc"], "magswim basins", "Invalid value for '--n': 'abc'"),
    (["basins", "--periods", "1"], "magswim basins", "--periods must be in [2, 100000], got 1"),
    (["continue", "--start", "nan"], "magswim continue",
     "--start must be > 0 and finite, got nan"),
    (["continue", "--points", "1"], "magswim continue", "--points must be in [2, 10000], got 1"),
    (["continue", "--parameter", "freq", "--hi", "1e9"], "magswim continue",
     "--hi must be in (0, 10000] Hz, got 1000000000.0"),
    (["selectivity", "--mn-a", "nan"], "magswim selectivity",
     "--mn-a must be > 0 and finite, got nan"),
    (["plan", "arc", "--sweep-deg", "nan"], "magswim plan arc",
     "--sweep-deg must be in [-360, 360] deg, got nan"),
    (["plan", "arc", "--sweep-deg", "0"], "magswim plan arc", "--sweep-deg must be non-zero"),
    (["plan", "turn", "--angle-deg", "1e6"], "magswim plan turn",
     "--angle-deg must be in [-720, 720] deg, got 1000000.0"),
    (["plan", "rectangle", "--export-rate", "nan"], "magswim plan rectangle",
     "--export-rate must be in [1, 100000] Hz, got nan"),
    (["plan", "rectangle", "--side", "0mm"], "magswim plan rectangle",
     "'0mm' must be a positive length"),
    (["plan", "path", "missing.csv"], "magswim plan path", "WAYPOINTS: path 'missing.csv'"),
    (["geometry", "search", "--direction", "30"], "magswim geometry search",
     "--direction '30' has no unit: write 30deg for degrees or 30rad for radians"),
    (["geometry", "search", "--direction", "up"], "magswim geometry search",
     "--direction must be x, y, -x, -y, an angle with its unit"),
    (["geometry", "search", "--direction", "0,0"], "magswim geometry search",
     "--direction vector must be two finite numbers, not both zero"),
    (["geometry", "search", "--modes", "20"], "magswim geometry search",
     "--modes must be in [0, 8], got 20"),
    (["geometry", "synthesize", "--cutoff", "-5"], "magswim geometry synthesize",
     "--cutoff must be in [1, 100], got -5.0"),
    (["geometry", "curl", "--loops", "red,nope"], "magswim geometry curl",
     "--loops: loop must be"),
    (["nosuch"], "magswim", "No such command 'nosuch'"),
]


@pytest.mark.parametrize("args, where, message", BAD_INPUTS,
                         ids=[" ".join(a) for a, _, _ in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2_before_any_work(tmp_path, monkeypatch, args, where,
                                                      message):
    def no_bar(*a, **k):
        raise AssertionError("a progress bar was started for bad input")

    monkeypatch.setattr(cli_running, "_progress_bar", no_bar)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    extra = [] if args == ["nosuch"] else ["--out", str(out)]
    r = CliRunner().invoke(main, [*args, *extra])
    lines = _lines(r.output)
    assert r.exit_code == 2, r.output
    assert len(lines) == 1, r.output
    alternatives = message if isinstance(message, tuple) else (message,)
    assert lines[0].startswith(f"{where}: "), r.output
    assert any(m in lines[0] for m in alternatives), r.output
    assert "np.float64" not in r.output and "Traceback" not in r.output
    assert "Warning" not in r.output  # e.g. numpy's RuntimeWarning for --max inf
    assert not out.exists()  # nothing written, not even the folder


def test_unwritable_store_and_out_are_bad_input(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--store",
                                  str(blocker / "s.zarr"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "--store" in r.output and "is a file" in r.output, r.output
    assert len(_lines(r.output)) == 1 and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["geometry", "curl", "--n", "11", "--out", str(blocker)])
    assert r.exit_code == 2 and "'--out'" in r.output and "is a file" in r.output, r.output
    assert len(_lines(r.output)) == 1
    r = CliRunner().invoke(main, ["geometry", "curl", "--n", "11", "--out",
                                  str(blocker / "sub")])
    assert r.exit_code == 2 and "--out" in r.output and "is a file" in r.output, r.output
    assert blocker.read_text() == "x"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_store_in_proc_is_one_line_not_a_traceback(tmp_path):
    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--store", "/proc/nope.zarr",
                                  "--out", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert _lines(r.output) == [
        "magswim design sweep: --store '/proc/nope.zarr' cannot be written "
        "('/proc': No such file or directory)"] or "cannot be written" in r.output
    assert "Traceback" not in r.output and not (tmp_path / "o").exists()


def test_debug_shows_the_traceback_of_bad_input():
    r = CliRunner().invoke(main, ["--debug", "design", "sweep", "--max-ratio", "-1"])
    assert r.exit_code == 2 and "Traceback" in r.output and "--max-ratio" in r.output


# ----------------------------------------------------------------------------- failures
def _boom(*args, **kwargs):
    raise RuntimeError("the solver exploded\nsecond line")


@pytest.mark.parametrize("debug", [[], ["--debug"], "global"])
def test_runtime_failure_is_one_line_exit_1(tmp_path, monkeypatch, debug):
    monkeypatch.setattr("magswim.design.sweep_magnetizations", _boom)
    out = tmp_path / "out"
    args = ["design", "sweep", "--n", "3", "--out", str(out)]
    args = ["--debug", *args] if debug == "global" else [*args, *debug]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 1, r.output
    if debug:
        assert "Traceback" in r.output and "_boom" in r.output
        assert _lines(r.output)[-1] == ("magswim design sweep: failed: RuntimeError: the solver "
                                        "exploded")
    else:
        assert _lines(r.output) == ["magswim design sweep: failed: RuntimeError: the solver "
                                    "exploded (--debug shows the traceback)"]
    assert not out.exists()


@pytest.mark.parametrize("during_run, code, words", [
    (True, 1, "magswim design sweep: failed: TableRangeError: the links folded"),
    (False, 2, "magswim design sweep: the links folded"),
])
def test_links_folding_mid_run_is_a_failure_not_bad_input(tmp_path, monkeypatch, during_run,
                                                          code, words):
    # TableRangeError is a ValueError (a start beyond the table is bad input) and an
    # IntegrationError (reached during the run): only the first is exit 2
    from magswim.simulate.dynamics import TableRangeError

    def folds(*args, **kwargs):
        raise TableRangeError("the links folded", during_run=during_run)

    monkeypatch.setattr("magswim.design.sweep_magnetizations", folds)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--out", str(out)])
    assert r.exit_code == code and _lines(r.output)[0].startswith(words), r.output
    assert not out.exists()
    # the flag survives the way back from a process pool's worker
    import pickle

    back = pickle.loads(pickle.dumps(TableRangeError("x", during_run=during_run)))
    assert back.during_run is during_run and str(back) == "x"


def test_a_failure_while_writing_leaves_no_partial_outputs(tmp_path, monkeypatch):
    # the first figure is written, the second fails: neither appears, nor any temporary file;
    # an existing output from an earlier run is left as it was
    out = tmp_path / "out"
    out.mkdir()
    (out / "path.png").write_text("earlier run")
    monkeypatch.setattr("magswim.plotting.trajectory.plot_states", _boom)
    r = CliRunner().invoke(main, ["simulate", "--periods", "1", "--out", str(out)])
    assert r.exit_code == 1 and "the solver exploded" in r.output, r.output
    assert sorted(os.listdir(out)) == ["path.png"]
    assert (out / "path.png").read_text() == "earlier run"
    fresh = tmp_path / "new" / "deeper"
    r = CliRunner().invoke(main, ["simulate", "--periods", "1", "--out", str(fresh)])
    assert r.exit_code == 1 and not (tmp_path / "new").exists()


def test_outputs_are_renamed_into_place_at_the_end(tmp_path):
    outs = _Outputs(tmp_path / "a" / "b")
    assert not (tmp_path / "a").exists()  # nothing is created before the first output
    with outs:
        p = outs.path("x.json")
        p.write_text("{}")
        assert p.parent == tmp_path / "a" / "b" and p.name.startswith(".x.partial-")
        assert p.suffix == ".json" and not (tmp_path / "a" / "b" / "x.json").exists()
    assert os.listdir(tmp_path / "a" / "b") == ["x.json"]
    with pytest.raises(KeyboardInterrupt), _Outputs(tmp_path / "c") as outs:
        outs.path("y.png").write_text("half")
        raise KeyboardInterrupt
    assert not (tmp_path / "c").exists()


def test_keyboard_interrupt_inside_a_command_exits_130_in_process(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("magswim.design.sweep_magnetizations", interrupted)
    r = CliRunner().invoke(main, ["design", "sweep", "--n", "3", "--out", str(tmp_path / "o")])
    assert r.exit_code == 130
    assert _lines(r.output) == ["magswim design sweep: interrupted (Ctrl-C); unfinished outputs "
                                "removed"]
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- Ctrl-C
def _start_on_a_terminal(args, cwd):
    import pty

    master, slave = pty.openpty()
    env = dict(os.environ, TERM="xterm", COLUMNS="120")
    proc = subprocess.Popen([sys.executable, "-m", "magswim.cli", *args], stdin=slave,
                            stdout=slave, stderr=slave, env=env, cwd=cwd,
                            start_new_session=True)
    os.close(slave)
    return proc, master


def _read(master, buf: bytearray, timeout: float) -> None:
    import select

    r, _, _ = select.select([master], [], [], timeout)
    if r:
        try:
            buf += os.read(master, 65536)
        except OSError:
            pass


def _alive_in_group(pgid: int) -> list[int]:
    """Processes of the process group that are still running (zombies, dead but not reaped by
    a container's init, do not count)."""
    alive = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(d))
    return alive


def _assert_nothing_left_running(pgid: int) -> None:
    if not Path("/proc").is_dir():
        return
    deadline = time.monotonic() + 5.0
    while _alive_in_group(pgid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive_in_group(pgid)


# long commands, each interrupted once its progress bar is on the terminal (and a little later)
INTERRUPTED = [
    ["design", "sweep", "--n", "200"],  # 40,000 cells in compiled tiles (about 10 s here)
    ["simulate", "--periods", "20000", "--method", "dopri5"],  # compiled, single trajectory
    ["simulate", "--periods", "5000", "--method", "scipy:DOP853"],  # scipy's DOP853
    ["continue", "--points", "2000"],  # short: its 27-point branch takes about 1 s compiled
    ["reproduce"],
]
#: seconds between the bar's appearance and the signal: "well inside the computation" (the
#: continuation's whole branch can take less than a second once its kernels are compiled)
SIGNAL_DELAY = {"continue": 0.1}


def _signal_once_the_bar_is_drawn(tmp_path, args, sig):
    """Start ``magswim ARGS --out OUT`` on a terminal, send ``sig`` a second after its progress
    bar appears; returns ``(process, terminal text, latency [s], OUT)``."""
    out = tmp_path / "out"
    proc, master = _start_on_a_terminal([*args, "--out", str(out)], tmp_path)
    buf = bytearray()
    try:
        deadline = time.monotonic() + 180  # imports and first compilations on a busy machine
        while time.monotonic() < deadline and proc.poll() is None:
            _read(master, buf, 0.1)
            if b"\x1b[" in buf and (b"%" in buf or b"/" in buf):  # the progress bar is drawn
                break
        assert proc.poll() is None, f"finished before it could be interrupted: {bytes(buf)!r}"
        end = time.monotonic() + SIGNAL_DELAY.get(args[0], 1.0)  # inside the computation
        while time.monotonic() < end:
            _read(master, buf, 0.05)
        t0 = time.monotonic()
        proc.send_signal(sig)
        while proc.poll() is None and time.monotonic() - t0 < 30:
            _read(master, buf, 0.01)
        latency = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    return proc, bytes(buf).decode(errors="replace"), latency, out


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX terminal and signals")
@pytest.mark.parametrize("args", INTERRUPTED, ids=[" ".join(a) for a in INTERRUPTED])
def test_ctrl_c_stops_within_the_bound_and_leaves_nothing(tmp_path, args):
    proc, text, latency, out = _signal_once_the_bar_is_drawn(tmp_path, args, signal.SIGINT)
    print(f"Ctrl-C latency of magswim {' '.join(args)}: {latency:.3f} s")
    assert proc.returncode == 130, text[-2000:]
    assert latency < 10.0, f"{latency:.1f} s"  # measured well under 1 s (see the report)
    assert "interrupted (Ctrl-C); unfinished outputs removed" in text
    assert "Traceback" not in text
    assert not out.exists(), sorted(p.name for p in out.rglob("*"))
    _assert_nothing_left_running(proc.pid)  # no process pool, no ffmpeg


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX terminal and signals")
@pytest.mark.parametrize("args", [["design", "sweep", "--n", "200"], ["reproduce"]],
                         ids=["design sweep", "reproduce"])
def test_sigterm_stops_like_ctrl_c(tmp_path, args):
    proc, text, latency, out = _signal_once_the_bar_is_drawn(tmp_path, args, signal.SIGTERM)
    assert proc.returncode == 130, text[-2000:]
    assert latency < 10.0, f"{latency:.1f} s"
    assert "interrupted (SIGTERM); unfinished outputs removed" in text
    assert "Traceback" not in text
    assert not out.exists(), sorted(p.name for p in out.rglob("*"))
    _assert_nothing_left_running(proc.pid)


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX terminal and signals")
def test_ctrl_c_of_a_stored_sweep_kills_its_workers_and_the_store_resumes(tmp_path):
    out, store = tmp_path / "out", tmp_path / "s.zarr"
    # 1,600 cells over 160 periods: several seconds of work on two cores, so the signal lands
    # while chunks are still being computed (a sweep that finishes first would exit 0 and
    # prove nothing; the test then fails on the check below instead of on the exit code)
    args = ["design", "sweep", "--n", "40", "--periods", "160", "--store", str(store)]
    proc, master = _start_on_a_terminal([*args, "--out", str(out)], tmp_path)
    buf = bytearray()
    written = re.compile(rb"[1-9][0-9]*/1600")  # the bar counts a first written chunk
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            _read(master, buf, 0.05)
            if written.search(buf):
                break
        assert proc.poll() is None and b"wrote" not in buf, bytes(buf)[-2000:]
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        latency = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    print(f"Ctrl-C latency of a stored sweep (process pool): {latency:.3f} s")
    assert proc.returncode == 130 and latency < 10.0
    assert not out.exists()
    _assert_nothing_left_running(proc.pid)  # the pool's workers were stopped too
    r = CliRunner().invoke(main, [*args, "--out", str(out)])  # resumes and completes
    assert r.exit_code == 0, r.output
    assert json.loads((out / "design_sweep.json").read_text())


#: ``magswim presets`` in a child process whose clean-up receives a signal: during the
#: ``atexit`` callbacks (``late=False``) or while the interpreter frees its modules, after it
#: has reset the Python-level signal handlers (``late=True``, an object whose ``__del__`` runs
#: then)
_SIGNAL_AT_EXIT = """
import atexit, os, signal, sys, time
from magswim.cli import main
SIG = getattr(signal, sys.argv[1])

def send():
    os.kill(os.getpid(), SIG)
    time.sleep(3)
    sys.stderr.write("cleanup went on\\n")

class Late:
    def __del__(self):
        send()

if sys.argv[2] == "late":
    late = Late()
else:
    atexit.register(send)
sys.argv = ["magswim", "presets"]
main()
"""


@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("when", ["atexit", "late"])
def test_a_signal_after_the_command_finished_keeps_its_exit_code(sig, when):
    """A Ctrl-C that arrives once the outputs are written ends the process with the command's
    own code 0: not a death by signal (-2), not a KeyboardInterrupt traceback."""
    r = subprocess.run([sys.executable, "-c", _SIGNAL_AT_EXIT, sig, when],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    assert "paper-translation" in r.stdout, r.stdout  # the command ran and printed its list
    assert "Traceback" not in r.stderr and "KeyboardInterrupt" not in r.stderr, r.stderr
    # during atexit the signal ends the process at once; later it is ignored
    assert ("cleanup went on" in r.stderr) == (when == "late"), r.stderr


# ----------------------------------------------------------------------------- defects
def test_direction_accepts_degrees_and_vectors(tmp_path):
    from magswim.geometry.search import parse_direction

    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    for text in ("30deg", "30°", f"{math.radians(30)!r}rad", f"{c},{s}", f"({2 * c}, {2 * s})"):
        assert parse_direction(text, unitless="error") == pytest.approx([c, s]), text
    assert parse_direction("0.5") == pytest.approx([math.cos(0.5), math.sin(0.5)])  # Python API
    r = CliRunner().invoke(main, ["geometry", "search", "--direction", "30deg", "--starts", "2",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    d = json.loads((tmp_path / "search.json").read_text())["direction"]
    assert d == pytest.approx([c, s])


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_periods_are_forcing_periods_for_every_preset(tmp_path):
    # paper-turn: the field turns once in 10 s, but --periods counts the 1 s forcing periods
    r = CliRunner().invoke(main, ["simulate", "--preset", "paper-turn", "--periods", "3",
                                  "--out", str(tmp_path / "t")])
    assert r.exit_code == 0, r.output
    s = _summary(tmp_path / "t")
    assert s["t_span_s"] == [0.0, 3.0] and s["forcing_period_s"] == pytest.approx(1.0)
    assert s["mean_speed_mm_s"] > 0.1  # measured over the last forcing period, not a turn
    npz = __import__("numpy").load(tmp_path / "t" / "trajectory.npz")
    assert len(npz["t"]) == 3 * 200 + 1  # points_per_period per forcing period
    r = CliRunner().invoke(main, ["simulate", "--preset", "elastic-chain", "--periods", "2",
                                  "--out", str(tmp_path / "e")])
    assert r.exit_code == 0 and _summary(tmp_path / "e")["t_span_s"] == [0.0, 1.0]  # 2 Hz
    r = CliRunner().invoke(main, ["simulate", "--preset", "paper-turn", "--duration", "2.5",
                                  "--out", str(tmp_path / "d")])
    assert r.exit_code == 0 and _summary(tmp_path / "d")["t_span_s"] == [0.0, 2.5]
    # a changed amplitude keeps the preset's slow rotation (and frequency)
    r = CliRunner().invoke(main, ["simulate", "--preset", "paper-turn", "--b0-mt", "4",
                                  "--periods", "1", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0 and "R(" in _summary(tmp_path / "b")["field"]


def test_forcing_period_ignores_slow_rotation_and_switching():
    from magswim.config import forcing_period
    from magswim.fields import classic, constant
    from magswim.presets import get_preset

    expected = {"paper-translation": 1.0, "paper-turn": 1.0, "paper-rectangle": 1.0,
                "elastic-chain": 0.5}
    for name, T in expected.items():
        assert forcing_period(get_preset(name).field) == pytest.approx(T), name
    u = classic(3e-3, 4 * math.pi).rotating(0.3).rotated(1.0)
    assert u.period is None or u.period > 1.0  # the rotation's, or none at all
    assert forcing_period(u) == pytest.approx(0.5)
    assert forcing_period(constant(1e-3)) is None


def test_few_frames_per_forcing_period_are_warned(tmp_path):
    r = CliRunner().invoke(main, ["simulate", "--periods", "12", "--animate", "a.gif",
                                  "--frames", "6", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert ("warning: --frames 6 over 12 forcing periods is 0.5 frames per period: the "
            "animation aliases the stroke; use --frames 144") in r.output
    assert (tmp_path / "a.gif").stat().st_size > 100


def test_fixed_mn_with_a_changed_field_warns_and_the_reference_keys_keep_the_magnetisation(
        tmp_path):
    base = "[run]\nperiods = 4\n"
    cfgs = {"held": base + "[swimmer]\nmagnetoviscous = 0.1\n",
            "ref": base + "[swimmer]\nmagnetoviscous = 0.1\nmn_b0_mT = 3\nmn_freq_Hz = 1\n"}
    res = {}
    for name, text in cfgs.items():
        p = tmp_path / f"{name}.toml"
        p.write_text(text)
        r = CliRunner().invoke(main, ["simulate", "--config", str(p), "--b0-mt", "5",
                                      "--freq-hz", "2", "--out", str(tmp_path / name)])
        assert r.exit_code == 0, r.output
        res[name] = (r.output, _summary(tmp_path / name))
    out, s = res["held"]
    assert ("warning: swimmer.magnetoviscous = 0.1 is held at this run's 5 mT, 2 Hz, so the "
            "magnetisation is 1.2x that of the same swimmer at 3 mT, 1 Hz") in out
    assert s["groups"]["magnetoviscous_t"][0] == pytest.approx(0.1)
    out, s_ref = res["ref"]
    assert "warning" not in out
    # the paper's swimmer in a 5 mT, 2 Hz field: Mn_1 = 0.1 x (5/3) / 2
    assert s_ref["groups"]["magnetoviscous_t"][0] == pytest.approx(0.1 * 5 / 3 / 2)
    r = CliRunner().invoke(main, ["simulate", "--preset", "paper-translation", "--b0-mt", "5",
                                  "--freq-hz", "2", "--periods", "4",
                                  "--out", str(tmp_path / "preset")])
    assert r.exit_code == 0 and "warning" not in r.output
    assert _summary(tmp_path / "preset")["final_state"] == pytest.approx(s_ref["final_state"],
                                                                         rel=1e-9, abs=1e-15)
    r = CliRunner().invoke(main, ["simulate", "--mn", "0.1", "--b0-mt", "5", "--periods", "1",
                                  "--out", str(tmp_path / "flag")])
    assert r.exit_code == 0 and "warning: --mn = 0.1 is held at this run's 5 mT" in r.output


def test_paper_form_commands_warn_about_the_magnetisation(tmp_path):
    r = CliRunner().invoke(main, ["stability", "--b0-mt", "6", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "warning: --mn 0.1 is Mn_1 at --b0-mt 6 and --freq-hz 1, so the magnetisation is " \
           "0.5x that of the swimmer with Mn_1 = 0.1 at 3 mT, 1 Hz" in r.output
    r = CliRunner().invoke(main, ["stability", "--out", str(tmp_path)])
    assert r.exit_code == 0 and "warning" not in r.output


def test_help_is_plain_text_and_names_the_real_files():
    def walk(cmd, path):
        yield cmd, path
        for name, sub in getattr(cmd, "commands", {}).items():
            yield from walk(sub, [*path, name])

    for _cmd, path in walk(main, []):
        if path == ["lab", "emulate"]:  # its help is the emulator's own
            continue
        r = CliRunner().invoke(main, [*path, "--help"])
        assert r.exit_code == 0 and "`" not in r.output, (path, r.output)
    r = CliRunner().invoke(main, ["stability", "--help"])
    assert "scan_PARAM.png" in r.output and "scan.png" not in r.output


def test_continue_reports_why_the_branch_ended_without_calling_it_a_failure(tmp_path):
    from types import SimpleNamespace

    import numpy as np

    br = SimpleNamespace(values=np.array([0.6, 0.32]),
                         message="corrector failed with ds < ds_min = 1e-06")
    text = _branch_end(br, "Mn_1", "-", 40, 0.05, 2.0)
    assert "failed" not in text and text.startswith("the branch ends at Mn_1 = 0.32")
    r = CliRunner().invoke(main, ["continue", "--points", "6", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "stopped after --points 6" in r.output and "failed" not in r.output


# ----------------------------------------------------------------------------- shipped files
def test_shipped_run_config_simulates(tmp_path):
    from magswim.config import load_config

    path = ROOT / "examples" / "configs" / "run.toml"
    cfg = load_config(path)
    run = cfg.resolve_run()
    assert run.periods > 0 and run.forcing_period == pytest.approx(1 / cfg.field.freq_Hz)
    r = CliRunner().invoke(main, ["simulate", "--config", str(path), "--periods", "2",
                                  "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert _summary(tmp_path)["t_span_s"] == [0.0, pytest.approx(2 * run.forcing_period)]


def test_readme_lists_every_command_and_the_python_versions():
    text = README.read_text()

    def walk(cmd, path):
        if isinstance(cmd, click.Group):
            for name, sub in cmd.commands.items():
                yield from walk(sub, [*path, name])
        else:
            yield " ".join(path)

    missing = [p for p in walk(main, []) if f"magswim {p}" not in text]
    assert not missing, missing
    assert "3.11" in text and "3.12" in text
    assert 'pip install -e .' in text or "pip install -q -e ." in text  # without the lab extra
