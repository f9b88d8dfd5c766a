"""The README's Python example runs as written, in a fresh interpreter and an empty folder, and
the face file it writes is the whole FDP: meshes, feature points and animation tables."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def python_blocks(markdown: str, section: str) -> list[str]:
    """The ```python blocks of one '## ' section of a Markdown text."""
    match = re.search(rf"^## {re.escape(section)}\n(.*?)(?=^## |\Z)", markdown, re.M | re.S)
    assert match, f"README.md has no '## {section}' section"
    return re.findall(r"^```python\n(.*?)^```", match.group(1), re.M | re.S)


def test_the_python_example_runs_and_writes_a_face_with_its_tables(tmp_path):
    blocks = python_blocks(README.read_text(encoding="utf-8"), "In Python")
    assert len(blocks) == 1
    script = tmp_path / "example.py"
    script.write_text(blocks[0], encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "open_jaw" in done.stdout

    from facecast.codec.face_xml import read_face
    from facecast.codec.fap_text import read_fap

    face = read_face(tmp_path / "face.xml")
    assert len(face.feature_points) == 84
    assert face.tables, "face.xml holds no animation tables: the example wrote it before build_fat"
    assert {t.fap for t in face.tables} >= {3}, "no table for open_jaw, which jaw.fap moves"
    assert read_fap(tmp_path / "jaw.fap").n_frames == 50
