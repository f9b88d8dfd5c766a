"""What the facecast commands share: output lines, output checks, sizes, reading inputs."""

from __future__ import annotations

import os
import sys
from functools import cache
from pathlib import Path

from facecast.adaptation.formats import ADAPTATION_FORMATS
from facecast.codec.formats import CODEC_FORMATS, FormatRegistry
from facecast.errors import FacecastError
from facecast.player.formats import PLAYER_FORMATS

__all__ = ["aqos_path_for", "check_outputs", "face_with_tables", "note", "parse_size",
           "read_animation", "registry", "resampled", "say"]



def say(*lines: str) -> None:
    """Print lines on standard output."""
    for line in lines:
        print(line)


def note(text: str) -> None:
    """Print a note ("note: TEXT") on standard error."""
    print(f"note: {text}", file=sys.stderr)


@cache
def registry() -> FormatRegistry:
    """Every file format the commands know: the codec's, the adaptation's and the players'."""
    return FormatRegistry(CODEC_FORMATS + ADAPTATION_FORMATS + PLAYER_FORMATS)


def check_outputs(outputs: list, inputs: list) -> None:
    """Refuse, before anything is written, outputs that are folders, that name one file twice,
    or that would overwrite an input."""
    seen: dict[Path, str] = {}
    for name in inputs:
        seen[Path(name).resolve()] = f"the input {name}"
    for name in outputs:
        path = Path(name)
        if path.is_dir():
            raise FacecastError(f"{name}: is a folder; expected a file to write")
        key = path.resolve()
        if key in seen:
            raise FacecastError(f"{name}: is also {seen[key]}; give each output its own file")
        seen[key] = f"the output {name}"


def aqos_path_for(stream: Path) -> Path:
    """Where the AQoS of a stream lives: beside it, STEM.aqos.xml."""
    return stream.with_name(stream.stem + ".aqos.xml")


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """WIDTHxHEIGHT, such as 640x480, as (width, height); errors name ``option``."""
    from facecast.player.size import parse_size as parse_picture_size

    return parse_picture_size(text, option)


def read_animation(path: str | os.PathLike, reader: str | None = None):
    """A FapSequence from an ASCII .fap file or a binary .fba bitstream, recognised by the
    registry (content first, name second); any other file is named for what it is."""
    return registry().load(path, "fap", "fba", reader=reader)


def face_with_tables(path: str | os.PathLike, *, announce: bool = True):
    """The face definition at ``path``, with animation tables built if it has none (and a
    note saying so unless ``announce`` is false); another kind of file is named for what it
    is."""
    from facecast.animation.fat import build_fat

    face = registry().load(path, "face", hint={"face2d": "render --mode 2d"})
    if not face.tables:
        face, _ = build_fat(face)
        if announce:
            note(f"{path} has no animation tables; built them automatically")
    return face


def resampled(seq, fps: float | None, option: str = "--fps"):
    """The animation at ``fps`` (None: as it is), refusing rates and lengths no picture stream
    needs; errors name ``option``."""
    import math

    from facecast.player.video import MAX_FPS, MAX_FRAMES

    if fps is None:
        return seq
    fps = float(fps)
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise FacecastError(f"{option} {fps:g}: must be a frame rate above 0 and at most "
                            f"{MAX_FPS:g}")
    if abs(fps - seq.fps) <= 1e-9:
        return seq
    frames = round(seq.n_frames * fps / seq.fps)
    if frames > MAX_FRAMES:
        raise FacecastError(f"{option} {fps:g}: the animation would become {frames:,} frames "
                            f"(at most {MAX_FRAMES:,})")
    return seq.resample(fps)
