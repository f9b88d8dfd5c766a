"""The note "compiling (first run only)": said when numba really compiles for a second, never
when the kernels come from numba's cache, and without importing numba for commands that need
none of it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from facecast.cli.compiling import NOTE, CompileClock, compile_note

REPO = Path(__file__).resolve().parents[1]


def facecast(*args: str, cache: Path) -> subprocess.CompletedProcess:
    """Run the command in a fresh interpreter with its own numba cache folder."""
    env = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_CACHE_DIR=str(cache))
    return subprocess.run([sys.executable, "-m", "facecast", *args], capture_output=True,
                          text=True, env=env, cwd=cache.parent, timeout=600)


def test_clock_says_once_after_the_delay_and_only_while_compiling():
    said: list[float] = []
    clock = CompileClock(lambda: said.append(time.monotonic()), delay=0.2)
    clock.start()
    clock.end()  # a short compile: not worth a word
    time.sleep(0.4)
    assert not said
    clock.start()
    clock.start()  # a kernel compiles the kernel it calls
    time.sleep(0.5)
    clock.end()
    clock.end()
    clock.start()
    time.sleep(0.4)
    clock.end()
    assert len(said) == 1 and clock.said


def test_numba_compile_events_drive_the_clock_but_cached_calls_do_not():
    from numba import njit

    @njit  # a fresh function, never cached: its first call is a real compile
    def triangle(n):
        total = 0
        for i in range(n):
            total += i
        return total

    with compile_note(say=lambda: None, delay=60.0) as clock:
        assert triangle(10) == 45
        after_compile = clock.spent
        assert triangle(11) == 55
        assert clock.spent == after_compile
    assert after_compile > 0


def test_the_note_does_not_import_numba():
    code = ("import sys\nfrom facecast.cli.compiling import compile_note\n"
            "with compile_note():\n    pass\nprint('numba' in sys.modules)")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True).stdout
    assert out.strip() == "False"


def test_svg_says_compiling_with_a_cold_cache_and_not_with_a_warm_one(tmp_path):
    from facecast.animation.fat import build_fat
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.model.default_face import default_face
    from facecast.model.demo_animation import demo_animation

    face, _ = build_fat(default_face(triangles=1000))
    write_face(face, tmp_path / "face.xml")
    write_fap(demo_animation(seconds=0.2), tmp_path / "anim.fap")
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    args = ("svg", "anim.fap", "--face", "face.xml", "-o", "out.svg")
    cold = facecast(*args, cache=cache)
    assert cold.returncode == 0, cold.stderr
    assert f"note: {NOTE}" in cold.stderr.splitlines()
    assert any(cache.rglob("*.nbi")), "numba wrote no cache index into NUMBA_CACHE_DIR"
    warm = facecast(*args, cache=cache)
    assert warm.returncode == 0, warm.stderr
    assert NOTE not in warm.stderr
    assert (tmp_path / "out.svg").stat().st_size > 0
