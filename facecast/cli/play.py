"""``facecast play``: an animation on a face in a window, in real time."""

from __future__ import annotations

import argparse

from facecast.cli.common import face_with_tables, parse_size, read_animation, say
from facecast.errors import FacecastError

__all__ = ["register", "run"]

_DESCRIPTION = "Play an animation (.fap or .fba) on a face definition in a window."


def run(args: argparse.Namespace) -> int:
    """Play an animation (.fap or .fba) on a face definition in a window."""
    from facecast.player.window import WindowPlayer, display_available, load_pygame

    width, height = parse_size(args.size)
    if not display_available():
        raise FacecastError("no display to open a window on (DISPLAY is not set): use "
                            "'facecast render' to write the frames to a video or PNGs")
    load_pygame()  # before any work: a missing extra is the first thing to say (no banner)
    seq = read_animation(args.animation)
    face = face_with_tables(args.face, announce=False)
    player = WindowPlayer(face, seq, width, height, args.view, loop=not args.no_loop,
                          fps=args.fps)
    say("keys: space play/pause, left/right step (shift: 10), home/end, l loop, v view, q quit")
    player.run(max_seconds=args.seconds)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``play`` subcommand."""
    p = sub.add_parser("play", help="play an animation on a face in a window (real time)",
                       description=_DESCRIPTION)
    p.add_argument("animation", metavar="ANIM", help="a .fap or .fba animation")
    p.add_argument("--face", required=True, metavar="FACE.xml", help="face definition")
    p.add_argument("--size", default="640x480", metavar="WxH", help="window size")
    p.add_argument("--view", choices=("frontal", "three-quarter", "three-quarter-right"),
                   default="frontal", help="the first view (V in the window shows the next)")
    p.add_argument("--fps", type=float, help="play at this rate (default: the animation's)")
    p.add_argument("--no-loop", action="store_true", help="stop at the last frame")
    p.add_argument("--seconds", type=float, help="close the window after this many seconds")
    p.set_defaults(func=run)
