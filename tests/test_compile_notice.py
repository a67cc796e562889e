"""The first run says that it compiles kernels (one line, then one per kernel, on stderr), and a
run that finds every kernel in the cache says nothing."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import numba
import pytest
from numba.core import event

from magswim._compile import CompileNotice


def test_notice_announces_real_compiles_and_not_cached_calls():
    out = io.StringIO()
    notice = CompileNotice(out, prefix=__name__)

    class Listener(event.Listener):
        def on_start(self, ev):
            notice.on_start(ev)

        def on_end(self, ev):
            notice.on_end(ev)

    listener = Listener()
    event.register("numba:compile", listener)
    try:
        @numba.njit
        def inner(x):
            return 2.0 * x

        @numba.njit
        def outer(x):
            return inner(x) + 1.0

        assert outer(1.0) == 3.0  # compiles outer, and inner inside it
        lines = out.getvalue().splitlines()
        assert lines[0].startswith("magswim: compiling kernels (first run only")
        assert len(lines) == 2 and "compiled" in lines[1] and ".outer in" in lines[1]
        assert notice.count == 2  # both kernels counted, one progress line for the pair
        assert outer(2.0) == 5.0  # already compiled: no event, no line
        assert len(out.getvalue().splitlines()) == 2 and notice.count == 2
    finally:
        event.unregister("numba:compile", listener)


def test_other_packages_compiles_are_not_announced():
    out = io.StringIO()
    notice = CompileNotice(out, prefix="magswim.")
    listener_cls = type("L", (event.Listener,), {"on_start": lambda s, e: notice.on_start(e),
                                                  "on_end": lambda s, e: notice.on_end(e)})
    listener = listener_cls()
    event.register("numba:compile", listener)
    try:
        @numba.njit
        def f(x):
            return x + 1

        assert f(1) == 2
        assert out.getvalue() == "" and notice.count == 0
    finally:
        event.unregister("numba:compile", listener)


@pytest.mark.slow
def test_cli_first_run_with_an_empty_cache_says_it_compiles(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "magswim.cli", "simulate", "--preset", "paper-translation",
           "--periods", "1", "--out", str(tmp_path / "out")]
    if not (tmp_path / "cache").exists():
        (tmp_path / "cache").mkdir()
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    assert "magswim: compiling kernels (first run only" in first.stderr
    assert "magswim:   compiled magswim." in first.stderr
    second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    assert "compiling kernels" not in second.stderr  # everything came from the cache
