"""The run-wide rule of conftest.py: on CI no test may skip (issue 17, section 5)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _run(folder: Path, ci: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           str(folder)], capture_output=True, text=True, timeout=300,
                          cwd=folder, env=env)


def test_a_skip_fails_on_ci_and_only_there(tmp_path):
    shutil.copy(REPO / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_pictures.py").write_text(
        "import pytest\n"
        "def test_needs_chromium():\n"
        "    pytest.skip('Chromium is not installed')\n"
        "def test_plain():\n"
        "    pass\n"
        "@pytest.mark.xfail(reason='known')\n"
        "def test_known():\n"
        "    assert False\n")
    local = _run(tmp_path, None)
    assert local.returncode == 0, local.stdout
    assert "1 skipped" in local.stdout and "1 xfailed" in local.stdout
    ci = _run(tmp_path, "true")
    assert ci.returncode != 0
    assert "test_needs_chromium skipped on CI" in ci.stdout
    assert "Chromium is not installed" in ci.stdout
    assert "1 failed, 1 passed, 1 xfailed" in ci.stdout  # an expected failure is no skip
    assert _run(tmp_path, "false").returncode == 0


def test_a_module_skipped_as_it_is_collected_fails_on_ci(tmp_path):
    shutil.copy(REPO / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_window.py").write_text(
        "import pytest\n"
        "pytest.importorskip('a_module_that_is_not_there')\n"
        "def test_window():\n"
        "    pass\n")
    (tmp_path / "test_plain.py").write_text("def test_plain():\n    pass\n")
    assert _run(tmp_path, None).returncode == 0
    ci = _run(tmp_path, "true")
    assert ci.returncode != 0 and "test_window.py skipped on CI" in ci.stdout
