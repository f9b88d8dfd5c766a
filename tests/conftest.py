"""Shared fixtures: where the real files of other toolkits live (read in place, never copied)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def run_here(capsys, *args) -> subprocess.CompletedProcess:
    """The facecast command run by ``facecast.cli.main`` in this process, reported as
    ``subprocess.run`` reports a child (exit code, what it printed); for checks where a
    separate process is not the point."""
    from facecast.cli import main

    capsys.readouterr()
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    said = capsys.readouterr()
    return subprocess.CompletedProcess(["facecast", *map(str, args)], code, said.out, said.err)


def shared_path(*parts: str) -> Path:
    """A path under ../shared, skipping the test with a clear reason when it is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent: the shared data folder is not beside this checkout")
    return path


@pytest.fixture
def xface_files() -> list[Path]:
    """The real Xface .fap files."""
    files = sorted(shared_path("data", "fap", "xface").glob("*.fap"))
    assert len(files) == 8, "expected the 8 Xface .fap files described in shared/data/README.md"
    return files


def all_faps_sequence(n: int = 201, seed: int = 7, gap: bool = True):
    """Every FAP moving (smooth random motion), FAP 1 and FAP 2 too; with ``gap`` FAP 21 is
    absent for 30 frames part-way (a FAP that comes and goes)."""
    import numpy as np

    from facecast.model.fap_sequence import FapSequence

    rng = np.random.default_rng(seed)
    t = np.arange(n)
    values = np.zeros((n, 68))
    for f in range(2, 68):
        values[:, f] = np.round(rng.uniform(20, 400) * np.sin(t * rng.uniform(0.03, 0.4)
                                                              + rng.uniform(0, 6)))
    mask = np.ones((n, 68), dtype=bool)
    if gap:
        mask[60:90, 20] = False
    vis = np.stack([(t // 9) % 15, (t // 9 + 3) % 15, (t * 5) % 64, t % 2], axis=1)
    ex = np.stack([(t // 30) % 7, 63 - t % 64, (t // 45) % 7, t % 64, 0 * t, 0 * t], axis=1)
    return FapSequence(np.where(mask, values, 0.0), mask, 25.0, "all", visemes=vis,
                       expressions=ex)



@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """``facecast demo`` with its defaults, run once as a command: its output folder and the
    finished process (exit code, what it printed), for the tests that only read them."""
    out = tmp_path_factory.mktemp("demo") / "demo"
    result = subprocess.run([sys.executable, "-m", "facecast", "demo", "--out", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return out, result
