"""``facecast render``: an animation on a face, rendered offscreen to a video or PNG frames,
by the 3D software renderer or (``--mode 2d``) the warped 2D player."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from facecast.cli.common import (
    add_quiet,
    face_with_tables,
    output,
    parse_size,
    read_animation,
    registry,
    resampled,
)
from facecast.errors import FacecastError
from facecast.player.size import DEFAULT_SIZE
from facecast.player.video import VIDEO_SUFFIXES, write_png_frames, write_video

__all__ = ["output_kind", "register", "run"]


def output_kind(path: str | os.PathLike) -> str:
    """'video' for an .mp4 (.m4v, .mov, .webm) path, 'png' for a folder (an existing one, or
    a name without a suffix)."""
    path = Path(path)
    if path.suffix.lower() in VIDEO_SUFFIXES and not path.is_dir():
        return "video"
    if path.is_dir() or not path.suffix:
        if path.exists() and not path.is_dir():
            raise FacecastError(f"{path}: -o must be a video file ({', '.join(VIDEO_SUFFIXES)}) "
                                "or a folder for PNG frames")
        return "png"
    raise FacecastError(f"{path}: -o must be a video file ({', '.join(VIDEO_SUFFIXES)}) or a "
                        f"folder for PNG frames (not {path.suffix})")


def _animation(args: argparse.Namespace):
    """The animation to render, at the requested frame rate."""
    seq = read_animation(args.animation)
    if seq.n_frames == 0:
        raise FacecastError(f"{args.animation}: the animation has no frame")
    return resampled(seq, getattr(args, "fps", None))


def _face2d(path: str | os.PathLike, width: int, height: int):
    """A 2D face file as it is, or a face definition turned into its 2D face (width x
    height; its animation tables built first when it has none)."""
    from facecast.player.face2d_build import build_face2d

    found = registry().identify(path)
    if found is not None and found.name == "face2d":
        return registry().load(path, "face2d")
    return build_face2d(face_with_tables(path), width or DEFAULT_SIZE[0],
                        height or DEFAULT_SIZE[1])


def _write(frames, output, kind: str, fps: float) -> int:
    """Write the frames as a video or PNG frames; returns their number."""
    if kind == "video":
        return write_video(frames, output, fps)
    return write_png_frames(frames, output)


def _run_2d(args: argparse.Namespace) -> int:
    say = output(args).say  # progress lines: none with --quiet
    from facecast.player.warp2d import render_animation

    width, height = parse_size(getattr(args, "size", None) or "640x480")
    kind = output_kind(args.output)
    seq = _animation(args)
    face2d = _face2d(args.face, width, height)
    count = _write(render_animation(face2d, seq, width, height), args.output, kind, seq.fps)
    what = "video" if kind == "video" else "PNG frames"
    say(f"wrote {args.output}  ({what}: {count} frames, {width}x{height}, {seq.fps:g} fps, "
        "2D warped portrait)")
    return 0


def run(args: argparse.Namespace) -> int:
    """Render an animation (.fap or .fba) on a face definition to an MP4 video or PNG frames.

    args: animation, face, output, size ('640x480'), fps (None: the animation's), view, mode.
    """
    say = output(args).say  # progress lines: none with --quiet
    if getattr(args, "mode", "3d") == "2d":
        return _run_2d(args)
    from facecast.player.render3d import render_animation

    width, height = parse_size(getattr(args, "size", None) or "640x480")
    view = getattr(args, "view", None) or "frontal"
    kind = output_kind(args.output)
    seq = _animation(args)
    face = face_with_tables(args.face)
    count = _write(render_animation(face, seq, width, height, view), args.output, kind, seq.fps)
    what = "video" if kind == "video" else "PNG frames"
    say(f"wrote {args.output}  ({what}: {count} frames, {width}x{height}, {seq.fps:g} fps, "
        f"{view} view)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand."""
    p = sub.add_parser("render", help="render an animation on a face to MP4 or PNG frames",
                       description="Render a .fap or .fba animation on a face definition "
                       "offscreen (software renderer, no GPU) to an MP4 video or a folder "
                       "of PNG frames.")
    p.add_argument("animation", metavar="ANIM", help="a .fap or .fba animation")
    p.add_argument("--face", required=True, metavar="FACE.xml", help="face definition")
    p.add_argument("-o", "--output", required=True, metavar="OUT.mp4|DIR",
                   help="an .mp4 file, or a folder for frame_00000.png ...")
    p.add_argument("--size", default="640x480", metavar="WxH",
                   help="picture size (default 640x480)")
    p.add_argument("--fps", type=float, metavar="N",
                   help="frame rate of the output; the animation is resampled to it "
                   "(default: the animation's own)")
    p.add_argument("--view", choices=("frontal", "three-quarter", "three-quarter-right"),
                   default="frontal", help="camera (default frontal; 3d mode only)")
    p.add_argument("--mode", choices=("3d", "2d"), default="3d",
                   help="3d: the software renderer; 2d: the warped portrait for weak devices "
                   "(FACE may also be a 2D face file from facecast face2d)")
    add_quiet(p)
    p.set_defaults(func=run)
