"""``facecast import``: another tool's face capture (Live Link Face CSV, MediaPipe blendshapes,
OpenFace 2.0 CSV) to a .fap (or .fba) animation."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from facecast.cli.common import (
    add_quiet,
    animation_bytes,
    check_outputs,
    no_stdio,
    note,
    output,
    shown,
    write_output,
)
from facecast.errors import FacecastError

NAME = "import"


def faces_missing(face_path: str | os.PathLike, seq) -> list[int]:
    """The FAPs an animation moves that the face at ``face_path`` has no table for."""
    from facecast.cli.common import face_with_tables

    face = face_with_tables(face_path)
    has = {t.fap for t in face.tables}
    return [int(f) for f in seq.active_faps() if f > 2 and int(f) not in has]


def run(args: argparse.Namespace) -> int:
    """Convert another tool's capture file to FAPs."""
    from facecast.interop import IMPORT_FORMATS, detect_format, read_foreign

    no_stdio(args.input, option="FILE")
    out = output(args, data_on_stdout=args.output == "-")
    check_outputs([args.output], [args.input])
    data = Path(args.input).read_bytes()
    fmt = args.format or detect_format(data[:65536])
    if fmt is None:
        raise FacecastError(f"{args.input}: not a file facecast import knows (Live Link Face "
                            "CSV, MediaPipe blendshapes JSON or CSV, OpenFace CSV); name it "
                            f"with --format {'|'.join(IMPORT_FORMATS)}")
    seq = read_foreign(data, args.input, fmt)
    if args.face:
        missing = faces_missing(args.face, seq)
        if missing:
            note(f"{args.face} has no animation table for FAP "
                 f"{', '.join(str(f) for f in missing)}: those FAPs will not move it")
    write_output(args.output, animation_bytes(seq, args.output))
    out.say(f"wrote {shown(args.output)}  ({seq.n_frames} frames at {seq.fps:g} fps from "
            f"{fmt}, {len(seq.active_faps())} FAPs)")
    return 0




def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``import`` subcommand."""
    p = sub.add_parser(NAME, help="read a Live Link, MediaPipe or OpenFace capture",
                       description="Convert another tool's face capture to an MPEG-4 "
                       "animation: a Live Link Face CSV (ARKit blendshapes and head/eye "
                       "rotations), MediaPipe Face Landmarker blendshapes saved as JSON or "
                       "CSV, or an OpenFace 2.0 CSV (action units, head pose, gaze). The "
                       "blendshapes map to FAPs through facecast's ARKit table "
                       "(docs/interop.md).")
    p.add_argument("input", metavar="FILE", help="the capture file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap",
                   help="the animation: .fap text, or an .fba bitstream by its suffix "
                   "(-: .fap on standard output)")
    p.add_argument("--format", choices=("livelink", "mediapipe", "openface"),
                   help="the file's format (default: recognised from its content)")
    p.add_argument("--face", metavar="FACE.xml",
                   help="a face definition: say which of the animation's FAPs it cannot show")
    add_quiet(p)
    p.set_defaults(func=run)
