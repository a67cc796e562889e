"""``magswim warmup`` compiles every kernel that the main job uses, in worker processes."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from click.testing import CliRunner

from magswim.cli import main
from magswim.warmup import TASKS, warmup


def _run(args, env, timeout=900):
    return subprocess.run([sys.executable, "-m", "magswim.cli", *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_warmup_leaves_nothing_for_the_main_job_to_compile(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"}
    first = _run(["warmup", "--jobs", "2"], env)
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    assert lines[0] == f"magswim warmup: {len(TASKS)} tasks on 2 workers"
    assert sum(f"] {name} " in ln for ln in lines for name in TASKS) == len(TASKS)
    compiled = int(lines[-1].split(" kernels compiled")[0].rsplit(" ", 1)[1])
    assert compiled >= 20  # an empty cache: the kernels really were compiled here
    # the README's main job (quick form) then compiles nothing ...
    job = _run(["reproduce", "--quick", "--out", str(tmp_path / "rep")], env)
    assert job.returncode == 0, job.stderr
    assert "compiling kernels" not in job.stderr, job.stderr
    # ... and a second warmup finds everything in the cache
    again = _run(["warmup", "--jobs", "1"], env)
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines()[-1].endswith(" 0 kernels compiled")
    assert again.stdout.count("already compiled (cached)") == len(TASKS)


@pytest.mark.parametrize("args, words", [
    (["warmup", "--jobs", "0"], "--jobs must be in [1, 64], got 0"),
    (["warmup", "--jobs", "100"], "--jobs must be in [1, 64], got 100"),
    (["reproduce", "--jobs", "0"], "--jobs must be in [1, 64], got 0"),
])
def test_bad_jobs_are_refused_in_one_line(args, words):
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2
    assert words in res.output
    assert "tasks on" not in res.output and "sections" not in res.output  # before any work


def test_the_python_api_validates_its_arguments():
    with pytest.raises(ValueError, match="tasks must be among batch, variational"):
        warmup(1, tasks=["nonsense"])
    with pytest.raises(ValueError, match="jobs"):
        warmup(0)
