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
from facecast.errors import FacecastError, OptionError
from facecast.player.size import DEFAULT_SIZE
from facecast.player.video import (
    CODECS,
    VIDEO_SUFFIXES,
    VideoSettings,
    video_settings,
    write_png_frames,
    write_video,
)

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


def _face2d(path: str | os.PathLike, width: int, height: int, level: str | None = None):
    """A 2D face file as it is, or a face definition turned into its 2D face (width x
    height; its animation tables built first when it has none)."""
    from facecast.player.face2d_build import build_face2d

    found = registry().identify(path)
    if found is not None and found.name == "face2d":
        return registry().load(path, "face2d")
    return build_face2d(face_with_tables(path, level=level), width or DEFAULT_SIZE[0],
                        height or DEFAULT_SIZE[1])


def _crf(value: str | None) -> int | None:
    """The --crf value as an integer (None when not given)."""
    if value is None:
        return None
    try:
        return int(value)
    except ValueError:
        raise OptionError("crf", "give a whole number (lower is better quality)",
                          value) from None


def _output(args: argparse.Namespace, width: int, height: int) -> VideoSettings | None:
    """A video output's settings (None for PNG frames), every option checked before any
    rendering."""
    kind = output_kind(args.output)
    codec, crf = getattr(args, "codec", None), _crf(getattr(args, "crf", None))
    if kind == "png":
        for name, value in (("codec", codec), ("crf", crf)):
            if value is not None:
                raise OptionError(name, "applies to a video file (.mp4, .webm), not to a "
                                  "folder of PNG frames", str(value))
        return None
    settings = video_settings(args.output, codec, crf)
    settings.check_size(width, height)
    return settings


def _audio(args: argparse.Namespace, settings: VideoSettings | None):
    """The --audio clip, checked before any rendering: a readable sound, for a video file."""
    audio = getattr(args, "audio", None)
    if audio is None:
        return None
    if settings is None:
        raise OptionError("audio", "applies to a video file (.mp4, .webm), not to a folder "
                          "of PNG frames", str(audio))
    from facecast.player.video import probe_audio

    probe_audio(audio)  # an unreadable or silent file stops here, before the rendering
    return audio


def _write(frames, output, settings: VideoSettings | None, fps: float, audio=None) -> int:
    """Write the frames as a video (settings given) or PNG frames; returns their number."""
    if settings is not None:
        return write_video(frames, output, fps, settings.codec.name, settings.crf, audio)
    return write_png_frames(frames, output)


def _what(settings: VideoSettings | None, audio=None) -> str:
    """'PNG frames', or the video's codec and quality (and its sound track)."""
    if settings is None:
        return "PNG frames"
    if audio is None:
        return settings.describe()
    from facecast.player.video import AUDIO_CODECS

    sound = "AAC" if AUDIO_CODECS[settings.container][0] == "aac" else "Opus"
    return f"{settings.describe()}, {sound} audio from {audio}"


def _run_2d(args: argparse.Namespace) -> int:
    say = output(args).say  # progress lines: none with --quiet
    from facecast.player.warp2d import render_animation

    width, height = parse_size(getattr(args, "size", None) or "640x480")
    settings = _output(args, width, height)
    audio = _audio(args, settings)
    seq = _animation(args)
    face2d = _face2d(args.face, width, height, getattr(args, "level", None))
    count = _write(render_animation(face2d, seq, width, height), args.output, settings,
                   seq.fps, audio)
    say(f"wrote {args.output}  ({_what(settings, audio)}: {count} frames, {width}x{height}, "
        f"{seq.fps:g} fps, 2D warped portrait)")
    return 0


def run(args: argparse.Namespace) -> int:
    """Render an animation (.fap or .fba) on a face definition to an MP4 video or PNG frames.

    args: animation, face, output, size ('640x480'), fps (None: the animation's), view, mode,
    codec and crf (None: the container's default codec at its default quality), audio (None,
    or a sound file that becomes the video's sound track).
    """
    say = output(args).say  # progress lines: none with --quiet
    if getattr(args, "mode", "3d") == "2d":
        view = getattr(args, "view", None) or "frontal"
        if view != "frontal":  # the portrait is drawn from the front: say so, not ignore it
            raise FacecastError(f"--view {view}: --mode 2d warps a frontal portrait and has no "
                                f"other view (use --mode 3d for the {view} view)")
        return _run_2d(args)
    from facecast.player.render3d import render_animation

    width, height = parse_size(getattr(args, "size", None) or "640x480")
    view = getattr(args, "view", None) or "frontal"
    settings = _output(args, width, height)
    audio = _audio(args, settings)
    seq = _animation(args)
    face = face_with_tables(args.face, level=getattr(args, "level", None))
    count = _write(render_animation(face, seq, width, height, view), args.output, settings,
                   seq.fps, audio)
    say(f"wrote {args.output}  ({_what(settings, audio)}: {count} frames, {width}x{height}, "
        f"{seq.fps:g} fps, {view} view)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand."""
    p = sub.add_parser("render", help="render an animation on a face to MP4 or PNG frames",
                       description="Render a .fap or .fba animation on a face definition "
                       "offscreen (software renderer, no GPU) to a video (H.264 MP4 or VP9 "
                       "WebM, which browsers play) or a folder of PNG frames (any size). "
                       "H.264 needs an even width and height; VP9, VP8 and MPEG-4 Part 2 "
                       "write any size.")
    p.add_argument("animation", metavar="ANIM", help="a .fap or .fba animation")
    p.add_argument("--face", required=True, metavar="FACE.xml", help="face definition (or a "
                   ".fdp stream)")
    p.add_argument("--level", metavar="N",
                   help="with a .fdp face: the level to use, by index (0 is the coarsest) or "
                   "triangle count (default: the finest)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.mp4|DIR",
                   help="an .mp4 (.m4v, .mov) or .webm file, or a folder for "
                   "frame_00000.png ...")
    p.add_argument("--size", default="640x480", metavar="WxH",
                   help="picture size (default 640x480; H.264 needs an even width and "
                   "height, the other codecs and PNG frames take any)")
    p.add_argument("--fps", type=float, metavar="N",
                   help="frame rate of the output; the animation is resampled to it "
                   "(default: the animation's own)")
    p.add_argument("--view", choices=("frontal", "three-quarter", "three-quarter-right"),
                   default="frontal", help="camera (default frontal; 3d mode only)")
    p.add_argument("--mode", choices=("3d", "2d"), default="3d",
                   help="3d: the software renderer; 2d: the warped portrait for weak devices "
                   "(FACE may also be a 2D face file from facecast face2d)")
    p.add_argument("--codec", metavar="NAME",
                   help="video codec: h264 (default) or mpeg4 for .mp4, vp9 (default) or vp8 "
                   "for .webm")
    p.add_argument("--crf", metavar="N",
                   help="video quality, lower is better and bigger: "
                   + "; ".join(f"{c.name} {c.crf_range[0]}-{c.crf_range[1]} (default "
                               f"{c.default_crf})" for c in CODECS.values())
                   + " (for mpeg4, its fixed quantiser)")
    p.add_argument("--audio", metavar="FILE.wav",
                   help="a sound file (WAV, or anything FFmpeg reads) to put in the video as "
                   "its sound track: AAC in .mp4, Opus in .webm (the speech of facecast "
                   "lipsync or say)")
    add_quiet(p)
    p.set_defaults(func=run)
