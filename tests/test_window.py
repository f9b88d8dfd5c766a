"""The window player under Xvfb: the window shows the software renderer's frames, and play,
pause, seek, loop and the frame counter behave. Skips where Xvfb is absent."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.faces import animated_default_face
from tests.xvfb import virtual_display

SCRIPT = r"""
import json, sys
import numpy as np
from facecast.animation.fat import build_fat
from facecast.model.default_face import default_face
from facecast.model.fap_sequence import FapSequence
from facecast.player.render3d import Renderer
from facecast.player.window import WindowPlayer

face, _ = build_fat(default_face(triangles=3000))
n = 50
seq = FapSequence.zeros(n, fps=25, active=[3])
seq.values[:, 2] = np.linspace(0, 600, n)
p = WindowPlayer(face, seq, 320, 240, loop=False)
p.open("facecast test")
out = {}
shown = p.draw()
screen = p.screen_pixels()
ref = Renderer(face, 320, 240, "frontal").render(p.deformer.deform(p._values[0]))
body = (slice(40, 240), slice(0, 320))  # below the counter text
out["window_matches_renderer"] = bool(np.array_equal(screen[body], ref[body]))
out["counter_drawn"] = bool(np.any(screen[:30] != ref[:30]))
p.advance(0.5)
out["after_half_second"] = p.state.frame
p.handle("space")
p.advance(1.0)
out["paused_frame"] = p.state.frame
p.handle("right"); p.handle("right", shift=True)
out["seeked"] = p.state.frame
p.draw()
moved = p.screen_pixels()
out["seek_changes_picture"] = bool(np.abs(moved[body].astype(int) - screen[body]).sum() > 0)
p.seek(45); p.handle("space"); p.advance(1.0)
out["no_loop_stops"] = [p.state.frame, p.state.playing]
p.handle("space"); p.advance(0.0)
out["replays_from_start"] = [p.state.frame, p.state.playing]
p.handle("end"); p.handle("space")
p.handle("l"); p.seek(49); p.state.playing = False; p.handle("space"); p.advance(0.2)
out["loop_wraps"] = p.state.frame
p.handle("v"); p.draw()
out["view"] = p.state.view
out["status"] = p.status()
import pygame
pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE, mod=0))
p.poll()
out["quit"] = p.state.quit
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def display():
    with virtual_display(range(87, 99)) as name:
        yield name


def test_the_window_shows_the_frames_and_obeys_the_keys(display):
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11", SDL_AUDIODRIVER="dummy")
    result = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                            env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["window_matches_renderer"] and out["counter_drawn"]
    assert out["after_half_second"] == 12  # 0.5 s at 25 fps
    assert out["paused_frame"] == 12
    assert out["seeked"] == 23 and out["seek_changes_picture"]
    assert out["no_loop_stops"] == [49, False]
    assert out["replays_from_start"] == [0, True]
    assert out["loop_wraps"] == 4  # playing again from the last frame, looping: 0.2 s later
    assert out["view"] == "three-quarter" and "frame" in out["status"] and out["quit"]


def test_no_display_is_a_clear_error(monkeypatch):
    from facecast.errors import FacecastError
    from facecast.player.window import display_available

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        assert not display_available()
        from facecast.model.fap_sequence import FapSequence
        from facecast.player.window import WindowPlayer

        face, _ = animated_default_face(1000)
        player = WindowPlayer(face, FapSequence.zeros(5, fps=25, active=[3]), 64, 48)
        with pytest.raises(FacecastError, match="facecast render"):
            player.open()


def test_play_shows_three_quarter_right_and_no_pygame_banner(display, tmp_path):
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    face, _ = animated_default_face(1000)
    write_face(face, tmp_path / "face.xml")
    write_fap(FapSequence.zeros(10, fps=25, active=[3]), tmp_path / "a.fap")
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11", SDL_AUDIODRIVER="dummy")
    env.pop("PYGAME_HIDE_SUPPORT_PROMPT", None)
    result = subprocess.run([sys.executable, "-m", "facecast", "play", str(tmp_path / "a.fap"),
                             "--face", str(tmp_path / "face.xml"), "--size", "160x120",
                             "--view", "three-quarter-right", "--seconds", "0.2"],
                            capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "pygame" not in (result.stdout + result.stderr).lower(), result.stdout
    assert result.stdout.startswith("keys:")


def test_the_v_key_steps_through_every_view_the_renderer_has():
    from facecast.errors import OptionError
    from facecast.model.fap_sequence import FapSequence
    from facecast.player.camera import VIEWS
    from facecast.player.window import WindowPlayer

    face, _ = animated_default_face(1000)
    seq = FapSequence.zeros(3, fps=25, active=[3])
    player = WindowPlayer(face, seq, 64, 48, view="three-quarter-right")
    right = player.frame_image()
    seen = [player.state.view]
    for _ in VIEWS:
        player.handle("v")
        seen.append(player.state.view)
    assert seen == ["three-quarter-right", "frontal", "three-quarter", "three-quarter-right"]
    frontal = WindowPlayer(face, seq, 64, 48).frame_image()
    assert right.shape == frontal.shape and (right != frontal).any()
    with pytest.raises(OptionError, match="the views are frontal, three-quarter, "
                                          "three-quarter-right"):
        WindowPlayer(face, seq, 64, 48, view="profile")
