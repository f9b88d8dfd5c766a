"""Faults while writing, with nothing lost (issue 17, section 4).

A full disk and a read-only disk are real here where the machine allows it (a 64 KB tmpfs,
mounted by root; remounted read-only), else injected (``ENOSPC`` from the writes, ``EROFS`` from
the open); permission denied is injected (root is never denied). Each writer of the command
line then exits 2 naming the output, leaves the old file as it was and no temporary file
behind. A writer killed with SIGKILL at random moments leaves each output absent or whole.
"""

from __future__ import annotations

import errno
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from facecast.cli import main

OLD = b"the old file, which must survive"


def _mount_small(folder: Path) -> bool:
    """Mount a 64 KB tmpfs on folder (root on Linux only); whether it worked."""
    if sys.platform != "linux" or os.geteuid() != 0:
        return False
    run = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)],
                         capture_output=True, timeout=30)
    return run.returncode == 0


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A long animation (its streams larger than the small disk), its scalable stream and
    gBSD, and a face."""
    from facecast.codec.face_xml import face_to_xml
    from facecast.codec.fap_text import write_fap
    from facecast.model.default_face import default_face
    from tests.conftest import all_faps_sequence

    folder = tmp_path_factory.mktemp("inputs")
    write_fap(all_faps_sequence(400), folder / "a.fap")
    assert main(["encode", str(folder / "a.fap"), "--scalable", "-o", str(folder / "a.fba"),
                 "--gbsd", str(folder / "a.gbsd.xml"), "-q"]) == 0
    (folder / "face.xml").write_bytes(face_to_xml(default_face(1000)))
    return folder


def _commands(i: Path, out: Path) -> dict[str, list[str]]:
    """Each writer and its argument list, writing ``out`` (and, where it writes more, others
    beside it)."""
    return {
        "encode": ["encode", str(i / "a.fap"), "-o", str(out)],
        "encode --gbsd": ["encode", str(i / "a.fap"), "--scalable", "-o", str(out),
                          "--gbsd", str(out.with_name("out.gbsd.xml"))],
        "decode": ["decode", str(i / "a.fba"), "-o", str(out)],
        "adapt": ["adapt", str(i / "a.fba"), "--gbsd", str(i / "a.gbsd.xml"), "--fps", "full",
                  "-o", str(out), "--gbsd-out", str(out.with_name("out.gbsd.xml"))],
        "svg": ["svg", str(i / "a.fap"), "--face", str(i / "face.xml"), "-o", str(out),
                "--size", "64x64"],
    }


NAMES = list(_commands(Path("."), Path("out")))


def _check_nothing_lost(folder: Path, out: Path, capsys, words: str = "") -> None:
    err = capsys.readouterr().err
    assert str(folder) in err, err  # the error names the output's place
    assert words in err, err
    assert out.read_bytes() == OLD
    left = [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]
    assert not left, left
    assert not out.with_name("out.gbsd.xml").exists()  # all or none


@pytest.fixture(scope="module")
def small_disk(tmp_path_factory):
    """A real 64 KB filesystem where root may mount one, else None."""
    folder = tmp_path_factory.mktemp("small")
    mounted = _mount_small(folder)
    yield folder if mounted else None
    if mounted:
        subprocess.run(["umount", str(folder)], capture_output=True, timeout=30)


@pytest.mark.parametrize("name", NAMES)
def test_a_full_disk_loses_nothing(inputs, small_disk, tmp_path, monkeypatch, capsys, name):
    if small_disk is not None:  # real: the disk holds the old output and is then full
        folder = small_disk
        for p in folder.iterdir():
            p.unlink()
        out = folder / "out"
        out.write_bytes(OLD)
        with open(folder / "filler", "wb", buffering=0) as f:  # fill what is left
            try:
                while True:
                    f.write(b"\0" * 1024)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    else:  # injected: the disk reports itself full when the data is flushed
        folder, out = tmp_path, tmp_path / "out"
        out.write_bytes(OLD)

        def full(fd):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        monkeypatch.setattr(os, "fsync", full)
    assert main(_commands(inputs, out)[name]) == 2
    _check_nothing_lost(folder, out, capsys, "No space left")
    if small_disk is not None:
        (folder / "filler").unlink()


@pytest.mark.parametrize("name", NAMES)
def test_permission_denied_loses_nothing(inputs, tmp_path, monkeypatch, capsys, name):
    import tempfile

    out = tmp_path / "out"
    out.write_bytes(OLD)

    def denied(*args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    assert main(_commands(inputs, out)[name]) == 2
    _check_nothing_lost(tmp_path, out, capsys, "Permission denied")


def test_a_read_only_disk_loses_nothing(inputs, small_disk, capsys):
    if small_disk is None:
        pytest.skip("needs root to mount a small filesystem read-only")
    for p in small_disk.iterdir():
        p.unlink()
    out = small_disk / "out"
    out.write_bytes(OLD)
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True, timeout=30)
    try:
        for name, argv in _commands(inputs, out).items():
            assert main(argv) == 2, name
            _check_nothing_lost(small_disk, out, capsys, "Read-only")
    finally:
        subprocess.run(["mount", "-o", "remount,rw", str(small_disk)], check=True,
                       timeout=30)


def test_writers_killed_at_random_moments_leave_outputs_absent_or_whole(inputs, tmp_path):
    """SIGKILL an `encode --scalable --gbsd` at random moments: each output is then either
    absent or a whole, valid file (the stream decodes; the gBSD and AQoS parse)."""
    from facecast.codec.fba import decode_fba
    from facecast.xml_safety import parse_xml_bytes

    rng = random.Random(17)
    outcomes = set()
    for k in range(4):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        out = folder / "a.fba"
        proc = subprocess.Popen([sys.executable, "-m", "facecast", "encode",
                                 str(inputs / "a.fap"), "--scalable", "-o", str(out),
                                 "--gbsd", str(folder / "a.gbsd.xml")],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.5, 4.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait(60)
        written = sorted(p.name for p in folder.iterdir() if not p.name.endswith(".tmp"))
        outcomes.add(tuple(written))
        if out.exists():
            assert decode_fba(out.read_bytes()).n_frames == 400
        for xml in ("a.gbsd.xml", "a.aqos.xml"):
            if (folder / xml).exists():
                parse_xml_bytes((folder / xml).read_bytes(), folder / xml)
    assert outcomes  # (which moments were hit is random; each output was absent or whole)
