"""The fuzz harnesses (fuzz/): each one runs under atheris for a short budget with no finding,
and the harness contract holds (only the documented error type may escape, a slow call is a
finding). Long runs are documented in docs/reliability.md."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from facecast.errors import FacecastError
from fuzz.runner import Escaped, SlowCall, harness
from fuzz.support import SETUP_ENV
from fuzz.targets import TARGETS, Target

ROOT = Path(__file__).resolve().parents[1]
#: seconds each harness fuzzes here (CI runs them all: see docs/reliability.md)
BUDGET = 2


def _fake(limit: float = 1.0) -> Target:
    return Target("fake", "a test target", lambda: None, limit)


def test_only_the_documented_error_may_escape():
    def refuse(data: bytes) -> None:
        raise FacecastError("bad input")

    def crash(data: bytes) -> None:
        raise IndexError("index 9 is out of bounds")

    harness(_fake(), refuse)(b"x")
    with pytest.raises(Escaped, match="IndexError escaped"):
        harness(_fake(), crash)(b"x")


def test_a_call_slower_than_its_limit_twice_is_a_finding():
    calls = []

    def slow(data: bytes) -> None:
        calls.append(data)
        time.sleep(0.05)

    with pytest.raises(SlowCall, match="limit 0.001 s"):
        harness(_fake(0.001), slow)(b"abc")
    assert len(calls) == 2  # timed again before it counts (a first call may compile a kernel)


def test_every_target_is_listed_with_its_limit():
    out = subprocess.run([sys.executable, "-m", "fuzz", "--list"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    for name, target in TARGETS.items():
        assert re.search(rf"^{re.escape(name)} +{target.limit:g} s/call", out, re.M), name


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    pytest.importorskip("atheris", reason="atheris (the test extra) is not installed")
    folder = tmp_path_factory.mktemp("fuzz")
    env = {**os.environ, SETUP_ENV: str(folder / "setup")}
    subprocess.run([sys.executable, "-m", "fuzz.seeds", str(folder / "seeds")], cwd=ROOT,
                   env=env, check=True, capture_output=True)
    return folder, env


@pytest.mark.parametrize("name", list(TARGETS))
def test_the_harness_runs_without_a_finding(prepared, name):
    folder, env = prepared
    proc = subprocess.run([sys.executable, "-m", "fuzz", name, "--seconds", str(BUDGET),
                           "--seed", "1",  # the same mutations on every run: a finding repeats
                           "--shallow", "--no-generated", "--seeds", str(folder / "seeds" / name),
                           "--corpus", str(folder / "corpus" / name),
                           "--artifacts", str(folder / "artifacts")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = re.search(r"Done (\d+) runs", proc.stderr)
    assert runs and int(runs.group(1)) > 0, proc.stderr[-3000:]
