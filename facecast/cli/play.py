"""``facecast play``: an animation on a face in a window, in real time; or, with ``--live``,
a live item of a ``facecast serve`` as its segments arrive."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import face_with_tables, parse_size, read_animation, say
from facecast.errors import FacecastError, OptionError

__all__ = ["LIVE_CONTEXT", "register", "run"]

_DESCRIPTION = ("Play an animation (.fap or .fba) on a face definition in a window; with "
                "--live, ANIM is a live item's URL (http://HOST:PORT/live/NAME or "
                ".../items/NAME) and the window plays its segments as they arrive.")
#: The context a live item is played for when --context is not given: a 3D-capable profile.
LIVE_CONTEXT = "pc"


def _live_context(text: str) -> str | bytes:
    """A profile name as it is, a UED file as its bytes."""
    from facecast.adaptation.context import PROFILES

    if text in PROFILES:
        return text
    path = Path(text)
    if path.is_file():
        try:
            return path.read_bytes()
        except OSError as exc:
            raise FacecastError(f"{text}: cannot read the UED ({exc.strerror})") from None
    raise OptionError("context", f"give a device profile ({', '.join(PROFILES)}) or a UED "
                      "file", text)


def _live_segments(url: str, context: str | bytes, timeout: float):
    """The live item's segments, decoded, numbered by their first source frame."""
    import numpy as np

    from facecast.adaptation.live_client import iter_live
    from facecast.codec.fba import decode_fba

    for seg in iter_live(url, context, timeout=timeout):
        seq = decode_fba(seg.data, f"{url} (segment {seg.index})")
        seq.frame_numbers = seg.first_frame + np.arange(seq.n_frames, dtype=np.int64)
        yield seq


def run(args: argparse.Namespace) -> int:
    """Play an animation (.fap or .fba) on a face definition in a window."""
    from facecast.player.window import LiveFeed, WindowPlayer, display_available, load_pygame

    width, height = parse_size(args.size)
    if args.context is not None and not args.live:
        raise OptionError("context", "goes with --live", args.context)
    if args.live and not args.animation.startswith(("http://", "https://")):
        raise OptionError("live", "give the live item's URL (http://HOST:PORT/live/NAME)",
                          args.animation)
    context = _live_context(args.context or LIVE_CONTEXT) if args.live else None
    if not display_available():
        raise FacecastError("no display to open a window on (DISPLAY is not set): use "
                            "'facecast render' to write the frames to a video or PNGs")
    load_pygame()  # before any work: a missing extra is the first thing to say (no banner)
    face = face_with_tables(args.face, announce=False)
    if args.live:
        from facecast.model.fap_sequence import FapSequence

        player = WindowPlayer(face, FapSequence.zeros(1, fps=args.fps or 25.0), width, height,
                              args.view, fps=args.fps)
        say("keys: space pause/play, v view, q quit (live: the frames as they arrive)")
        feed = LiveFeed(_live_segments(args.animation, context, args.timeout))
        player.run_live(feed, max_seconds=args.seconds)
        say(f"{feed.shown} frames of {feed.segments} segments shown"
            + ("; the live item ended" if feed.ended else ""))
        return 0
    seq = read_animation(args.animation)
    player = WindowPlayer(face, seq, width, height, args.view, loop=not args.no_loop,
                          fps=args.fps)
    say("keys: space play/pause, left/right step (shift: 10), home/end, l loop, v view, q quit")
    player.run(max_seconds=args.seconds)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``play`` subcommand."""
    p = sub.add_parser("play", help="play an animation on a face in a window (real time)",
                       description=_DESCRIPTION)
    p.add_argument("animation", metavar="ANIM",
                   help="a .fap or .fba animation (with --live: a live item's URL)")
    p.add_argument("--face", required=True, metavar="FACE.xml", help="face definition")
    p.add_argument("--size", default="640x480", metavar="WxH", help="window size")
    p.add_argument("--view", choices=("frontal", "three-quarter", "three-quarter-right"),
                   default="frontal", help="the first view (V in the window shows the next)")
    p.add_argument("--fps", type=float, help="play at this rate (default: the animation's)")
    p.add_argument("--no-loop", action="store_true", help="stop at the last frame")
    p.add_argument("--seconds", type=float, help="close the window after this many seconds")
    p.add_argument("--live", action="store_true",
                   help="ANIM is a live item of 'facecast serve': play it as it arrives")
    p.add_argument("--context", metavar="PROFILE",
                   help=f"with --live: a device profile or a UED file (default {LIVE_CONTEXT})")
    p.add_argument("--timeout", type=float, default=30.0, metavar="S",
                   help="with --live: give up when nothing comes for S seconds (default 30)")
    p.set_defaults(func=run)
