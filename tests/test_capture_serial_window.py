"""``capture serial --window`` under Xvfb: the window shows each live frame as the renderer
draws it, each FAP held until it comes again. Skips where Xvfb is absent."""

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
from facecast.capture.serial.protocol import FapFrame
from facecast.cli.capture_serial import LiveWindow
from facecast.player.render3d import Renderer

w = LiveWindow(sys.argv[1], 25.0)
first = FapFrame()
first.mask[2] = True
first.values[2] = 600.0          # jaw open
w.last = -1.0
w.show(0, first)
second = FapFrame()
second.mask[3] = True
second.values[3] = -200.0        # the upper lip only: the jaw is held
w.last = -1.0
w.show(1, second)
screen = w.player.screen_pixels()
values = np.zeros(68); values[2] = 600.0; values[3] = -200.0
renderer = Renderer(w.player.face, 640, 480, "frontal")
ref = renderer.render(w.player.deformer.deform(values))
body = (slice(40, 480), slice(0, 640))
neutral = renderer.render(w.player.deformer.deform(np.zeros(68)))
out = {"matches": bool(np.array_equal(screen[body], ref[body])),
       "moved": bool(np.any(screen[body] != neutral[body])),
       "held": w.held.values[0, 2:4].tolist()}
w.close()
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def display():
    with virtual_display(range(70, 86)) as name:
        yield name


def test_live_window_shows_held_frames(display, tmp_path):
    from facecast.codec.face_xml import write_face

    face, _ = animated_default_face(1000)
    write_face(face, tmp_path / "face.xml")
    env = dict(os.environ, DISPLAY=display, SDL_VIDEODRIVER="x11", SDL_AUDIODRIVER="dummy")
    result = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "face.xml")],
                            capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out == {"matches": True, "moved": True, "held": [600.0, -200.0]}
