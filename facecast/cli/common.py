"""What the facecast commands share: output lines, output checks, sizes, reading inputs,
standard input and output (``-``)."""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from facecast.adaptation.formats import ADAPTATION_FORMATS
from facecast.codec.formats import CODEC_FORMATS, STREAM_NAME, FormatRegistry, Source
from facecast.errors import FacecastError, OptionError
from facecast.player.formats import PLAYER_FORMATS

__all__ = ["STDIO", "Output", "add_quiet", "aqos_path_for", "check_outputs", "error_text",
           "face_with_tables", "input_source", "no_stdio", "note", "output", "parse_size",
           "print_json", "read_animation", "registry", "resampled", "say", "scalable_level",
           "shown", "write_output"]

#: The file name that means standard input (as an input) or standard output (as an output).
STDIO = "-"


def shown(name: str | os.PathLike, stdio: str = "standard output") -> str:
    """A file's name in a message: ``stdio`` ("standard output", "standard input") for -."""
    return stdio if os.fspath(name) == STDIO else os.fspath(name)


@dataclass(frozen=True)
class Output:
    """Where a command's progress lines go: standard output; standard error when standard
    output carries the command's data (``-o -``) or its JSON; nowhere with ``--quiet``.
    Errors, warnings and notes always go to standard error."""

    quiet: bool = False
    to_stderr: bool = False

    def say(self, *lines: str) -> None:
        """Print progress lines (unless quiet)."""
        if self.quiet:
            return
        stream = sys.stderr if self.to_stderr else sys.stdout
        for line in lines:
            print(line, file=stream)


def output(args: argparse.Namespace, *, data_on_stdout: bool = False) -> Output:
    """The Output of a command's arguments (``--quiet``); ``data_on_stdout`` when the
    command writes its data or JSON on standard output, so progress goes to standard error."""
    return Output(quiet=bool(getattr(args, "quiet", False)), to_stderr=data_on_stdout)


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """Give a command that prints progress lines its ``-q``/``--quiet``."""
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print no progress lines (errors and warnings still go to "
                        "standard error)")


def say(*lines: str) -> None:
    """Print lines on standard output (a command without ``--quiet``)."""
    Output().say(*lines)


def print_json(value) -> None:
    """One JSON value on one line of standard output (what ``--json`` prints, quiet or not)."""
    import json

    print(json.dumps(value, allow_nan=False))


def error_text(exc: BaseException) -> str | None:
    """The one line ``facecast: error: ...`` says for an error a command stops on; None for
    an exception that is no such error (a bug, shown with its traceback)."""
    if isinstance(exc, OptionError):  # a library's parameter is this command's --option
        return exc.worded("--" + exc.option.replace("_", "-"))
    if isinstance(exc, FacecastError):
        return str(exc)
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return f"{where}{exc.strerror or exc}"
    return None


def input_source(name: str | os.PathLike) -> Source:
    """The input a command was given: standard input for ``-`` (read now), else the file."""
    if os.fspath(name) == STDIO:
        return Source.stream(sys.stdin.buffer.read(), STREAM_NAME)
    return Source.file(name)


def write_outputs(outputs: dict) -> None:
    """Write a command's outputs all or none (``{name: bytes}``; one may be ``-``, standard
    output, written once every file is in place)."""
    from facecast.fileio import write_all_atomic

    files = {k: v for k, v in outputs.items() if os.fspath(k) != STDIO}
    piped = [v for k, v in outputs.items() if os.fspath(k) == STDIO]
    if piped and sys.stdout.isatty():
        raise FacecastError("-o -: standard output is a terminal; redirect it to a file or "
                            "a pipe, or give -o a file name")
    write_all_atomic(files)
    for data in piped:
        write_output(STDIO, data)


def write_output(name: str | os.PathLike, data: bytes) -> None:
    """Write a command's output: to standard output (binary) for ``-``, else atomically to
    the file (a temporary file renamed into place)."""
    from facecast.fileio import write_bytes_atomic

    if os.fspath(name) == STDIO:
        if sys.stdout.isatty():
            raise FacecastError("-o -: standard output is a terminal; redirect it to a file or "
                                "a pipe, or give -o a file name")
        sys.stdout.flush()  # any text before the bytes stays before them
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
    else:
        write_bytes_atomic(name, data)


def animation_bytes(seq, name: str | os.PathLike) -> bytes:
    """An animation as the output ``name`` asks: an .fba bitstream for ``.fba``, else .fap
    text."""
    if os.fspath(name).lower().endswith(".fba"):
        from facecast.codec.fba import encode_fba

        return encode_fba(seq)
    from facecast.codec.fap_text import format_fap

    return format_fap(seq).encode("utf-8")


def no_stdio(*names: str | os.PathLike | None, option: str = "-o") -> None:
    """Refuse ``-`` for outputs a command writes only to files."""
    if any(name is not None and os.fspath(name) == STDIO for name in names):
        raise FacecastError(f"{option} -: this command writes files only; give a file name")


def note(text: str) -> None:
    """Print a note ("note: TEXT") on standard error."""
    print(f"note: {text}", file=sys.stderr)


@cache
def registry() -> FormatRegistry:
    """Every file format the commands know: the codec's, the adaptation's, the players',
    capture's and synthesis's (timed phonemes)."""
    from facecast.capture.formats import CAPTURE_FORMATS
    from facecast.synthesis.formats import SYNTHESIS_FORMATS

    return FormatRegistry(CODEC_FORMATS + ADAPTATION_FORMATS + PLAYER_FORMATS + CAPTURE_FORMATS
                          + SYNTHESIS_FORMATS)


def check_outputs(outputs: list, inputs: list) -> None:
    """Refuse, before anything is written, outputs that are folders, that name one file twice,
    or that would overwrite an input."""
    seen: dict[Path, str] = {}
    for name in inputs:
        if os.fspath(name) != STDIO:
            seen[Path(name).resolve()] = f"the input {name}"
    if sum(os.fspath(name) == STDIO for name in outputs) > 1:
        raise FacecastError("only one output can be standard output (-)")
    for name in outputs:
        if os.fspath(name) == STDIO:
            continue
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


def read_animation(path: str | os.PathLike | Source, reader: str | None = None):
    """A FapSequence from an ASCII .fap file or a binary .fba bitstream, recognised by the
    registry (content first, name second); any other file is named for what it is."""
    return registry().load(path, "fap", "fba", reader=reader)


def face_with_tables(path: str | os.PathLike, *, announce: bool = True,
                     level: str | int | None = None):
    """The face definition at ``path`` (a face definition, or one level of a .fdp stream:
    ``level`` by index or triangle count, None for the finest), with animation tables built
    if it has none (and a note saying so unless ``announce`` is false); another kind of file
    is named for what it is."""
    from facecast.animation.fat import build_fat

    face = scalable_level(path, level)
    if not face.tables:
        face, _ = build_fat(face)
        if announce:
            note(f"{path} has no animation tables; built them automatically")
    return face


def scalable_level(path: str | os.PathLike, level: str | int | None = None):
    """The face at ``path``: a face definition as it is, or a level of a .fdp stream (by
    index or triangle count, None for the finest); ``--level`` on any other face is refused."""
    from facecast.codec.fdp.levels import choose_level

    found = registry().identify(path)
    if found is not None and found.name == "fdp":
        loaded = registry().load(path, "fdp")
        return loaded.level(choose_level(loaded, level))
    loaded = registry().load(path, "face", hint={"face2d": "render --mode 2d"})
    if level is not None:
        raise OptionError("level", f"{path} is a face definition with one resolution; only a "
                          ".fdp stream has levels", str(level))
    return loaded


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
