"""Inputs a stranger may send, found by mutation (issue 17, section 0): each gets a clear error
naming the file and place, in linear time, never a traceback or a hang."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from facecast.cli import main
from facecast.codec.fap_text import HEADER_LIMIT, parse_fap
from facecast.codec.formats import looks_like_fap
from facecast.errors import FacecastError

#: A bound on a subprocess that must finish: hung readers took minutes (or never ended).
HANG = 120


def _facecast(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "facecast", *args], capture_output=True,
                          text=True, timeout=HANG, cwd=cwd)


# ---------------------------------------------------------------------------- .fap header
def test_a_header_of_blanks_is_refused_by_its_length(tmp_path):
    """'2.1 x' + a megabyte of blanks + '25 2 9 9' made the header's regular expression
    backtrack for ever; it is refused by its length, with the line."""
    bad = tmp_path / "blanks.fap"
    bad.write_bytes(b"2.1 x" + b" " * 1_000_000 + b"25 2 9 9\n")
    with pytest.raises(FacecastError, match=rf"blanks.fap:1: .*at most {HEADER_LIMIT:,}"):
        parse_fap(bad.read_bytes(), bad)
    run = _facecast("info", str(bad), cwd=tmp_path)
    assert run.returncode == 2 and "Traceback" not in run.stderr


def test_a_header_just_under_the_limit_still_reads():
    name = "x" * (HEADER_LIMIT - 40)
    text = f"2.1 {name}  25 1\n" + "0 0 1 " + "0 " * 65 + "\n0 300\n"
    seq = parse_fap(text)
    assert seq.name == name and seq.fps == 25 and seq.n_frames == 1


def test_the_sniffer_reads_a_blank_filled_head_in_linear_time(tmp_path):
    """The sniffer sees 8 KB: blanks between the fields still make a FAP header."""
    head = b"2.1 x" + b" " * 8000 + b"25 2 9 9"
    assert looks_like_fap(head)
    assert looks_like_fap(b"2.1 my face 25 100\n")
    assert not looks_like_fap(b"2.1 25 100\n")  # a header names its animation
    assert not looks_like_fap(b" " * 8192)


def test_a_file_with_carriage_returns_alone_reads_as_lines():
    """Old Mac line ends (CR alone) made one long first line."""
    text = "2.1 cr 25 1\r" + "0 0 1 " + "0 " * 65 + "\r0 300\r"
    seq = parse_fap(text.encode())
    assert seq.n_frames == 1 and seq.values[0, 2] == 300


# ---------------------------------------------------------------------------- gBSD numbers
@pytest.fixture(scope="module")
def scalable(tmp_path_factory):
    from facecast.codec.fap_text import write_fap
    from tests.conftest import all_faps_sequence

    folder = tmp_path_factory.mktemp("gbsd")
    write_fap(all_faps_sequence(30), folder / "a.fap")
    assert main(["encode", str(folder / "a.fap"), "--scalable", "-o", str(folder / "a.fba"),
                 "--gbsd", str(folder / "a.gbsd.xml"), "-q"]) == 0
    return folder


@pytest.mark.parametrize("attr", ["length", "start"])
def test_a_gbsd_number_of_5000_digits_is_an_error_not_a_traceback(scalable, tmp_path, attr):
    text = (scalable / "a.gbsd.xml").read_text()
    if f'{attr}="' not in text:
        text = text.replace('length="', f'{attr}="0" length="', 1)
    bad = tmp_path / "bad.gbsd.xml"
    bad.write_text(re.sub(rf'{attr}="\d+"', f'{attr}="{"9" * 5000}"', text, count=1))
    out = tmp_path / "out.fba"
    run = _facecast("adapt", str(scalable / "a.fba"), "--gbsd", str(bad), "--context", "pda",
                    "-o", str(out), cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr
    assert re.search(rf"bad\.gbsd\.xml:\d+: .*{attr} has 5,000 digits", run.stderr)
    assert len(run.stderr) < 1000  # the number is not echoed back
    assert not out.exists()


# ---------------------------------------------------------------------------- numba's cache
def test_a_user_who_can_write_neither_home_nor_package_still_runs(tmp_path):
    """numba finds no cache locator (the package folder and the home not writable: here its
    locators are limited to the one a NUMBA_CACHE_DIR would give, and none is given): the
    commands still run, caching in this user's private folder of the temporary directory."""
    import os

    from facecast.codec.fap_text import write_fap
    from tests.conftest import all_faps_sequence

    write_fap(all_faps_sequence(5), tmp_path / "a.fap")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(NUMBA_CACHE_LOCATOR_CLASSES="UserProvidedCacheLocator", TMPDIR=str(tmp_path))
    run = subprocess.run([sys.executable, "-m", "facecast", "info", str(tmp_path / "a.fap")],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
    assert "no locator available" not in run.stderr
    folder = tmp_path / f"facecast-numba-{os.getuid()}"
    assert folder.is_dir() and (folder.stat().st_mode & 0o777) == 0o700
    assert any(folder.rglob("*.nbi"))  # numba's cache index: the kernels were cached there


def test_a_cache_folder_others_can_write_is_never_used(tmp_path, monkeypatch):
    import os
    import tempfile

    from facecast.jit import cache_folder

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    assert cache_folder() == str(tmp_path / f"facecast-numba-{os.getuid()}")
    (tmp_path / f"facecast-numba-{os.getuid()}").chmod(0o777)  # a stranger could plant code
    assert cache_folder() is None
    (tmp_path / f"facecast-numba-{os.getuid()}").rmdir()
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    (tmp_path / f"facecast-numba-{os.getuid()}").symlink_to(tmp_path / "elsewhere")
    assert cache_folder() is None


# ---------------------------------------------------------------------------- several outputs
@pytest.fixture()
def not_a_folder(tmp_path):
    """A path that cannot be written: its folder is a file."""
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    return blocker / "out"


def _left(folder) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.name.endswith(".tmp"))


def test_encode_writes_its_outputs_all_or_none(scalable, tmp_path, not_a_folder):
    ok = tmp_path / "ok.fba"
    assert main(["encode", str(scalable / "a.fap"), "-o", str(ok), "--gbsd",
                 f"{not_a_folder}.gbsd.xml"]) == 2
    assert not ok.exists() and not _left(tmp_path)


def test_adapt_writes_its_outputs_all_or_none(scalable, tmp_path, not_a_folder):
    ok = tmp_path / "ok.fba"
    ok.write_bytes(b"the old file")
    assert main(["adapt", str(scalable / "a.fba"), "--gbsd", str(scalable / "a.gbsd.xml"),
                 "--context", "pda", "-o", str(ok), "--gbsd-out",
                 f"{not_a_folder}.gbsd.xml"]) == 2
    assert ok.read_bytes() == b"the old file" and not _left(tmp_path)


def test_svg_writes_its_outputs_all_or_none(scalable, tmp_path, not_a_folder):
    from facecast.codec.face_xml import face_to_xml
    from facecast.model.default_face import default_face

    face = tmp_path / "face.xml"
    data = face_to_xml(default_face(1000))
    face.write_bytes(data if isinstance(data, bytes) else data.encode())
    ok = tmp_path / "ok.svg"
    assert main(["svg", str(scalable / "a.fap"), "--face", str(face), "-o", str(ok), "--raw",
                 f"{not_a_folder}.svg", "--size", "64x64"]) == 2
    assert not ok.exists() and not _left(tmp_path)


def test_a_writer_killed_mid_write_leaves_nothing_the_next_writer_keeps(tmp_path):
    """kill -9 while a temporary file is open: the next write of the same output removes the
    dead writer's leftover (a live writer's is left alone)."""
    import os
    import signal

    from facecast.fileio import temp_prefix, write_bytes_atomic

    target = tmp_path / "out.fba"
    child = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\n"
        "from facecast.fileio import atomic_output\n"
        f"with atomic_output({str(target)!r}, 'wb') as f:\n"
        "    f.write(b'x' * 1000); f.flush(); print('writing', flush=True); time.sleep(600)\n")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "writing"
        assert len(_left(tmp_path)) == 1
        os.kill(child.pid, signal.SIGKILL)
        child.wait(60)
    finally:
        if child.poll() is None:
            child.kill()
    assert not target.exists() and len(_left(tmp_path)) == 1  # the leftover
    mine = tmp_path / (temp_prefix(target) + "busy.tmp")  # a writer that is still running
    mine.write_bytes(b"")
    write_bytes_atomic(target, b"complete")
    assert target.read_bytes() == b"complete"
    assert _left(tmp_path) == [mine.name]


def test_every_kernel_compiles_through_facecast_jit():
    """A module decorating with numba's own njit would fail again for such a user."""
    import ast
    from pathlib import Path

    package = Path(__file__).resolve().parents[1] / "facecast"
    direct = []
    for path in package.rglob("*.py"):
        if path.name == "jit.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "numba":
                direct += [f"{path.relative_to(package)}:{node.lineno}" for a in node.names
                           if a.name in ("njit", "jit")]
            if isinstance(node, ast.Attribute) and node.attr in ("njit", "jit") and \
                    isinstance(node.value, ast.Name) and node.value.id == "numba":
                direct.append(f"{path.relative_to(package)}:{node.lineno}")
    assert not direct, f"use facecast.jit.njit: {direct}"
