"""``facecast pose``: the face deformed by FAP values or by one frame of an animation."""

from __future__ import annotations

import argparse
import math

from facecast.cli.common import add_quiet, face_with_tables, no_stdio, output, read_animation
from facecast.errors import FacecastError
from facecast.mpeg4.visemes import EXPRESSION_FIELD_MAX, VISEME_FIELD_MAX


def _parse_fap_setting(text: str) -> tuple[int, float]:
    import difflib

    from facecast.mpeg4.faps import FAPS, fap

    key, sep, value = text.partition("=")
    if not sep:
        raise FacecastError(f"--fap {text!r}: expected NUMBER=VALUE, such as 3=400")
    try:
        f = fap(key)
    except FacecastError as exc:
        names = [g.name for g in FAPS]
        close = difflib.get_close_matches(key.strip().lower(), names, n=2, cutoff=0.6)
        hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
        raise FacecastError(f"--fap {text!r}: {exc}{hint}") from None
    if f.is_high_level:
        raise FacecastError(f"--fap {text!r}: FAP 1 and 2 are set with --viseme and "
                            "--expression")
    try:
        number = float(value)
    except ValueError:
        raise FacecastError(f"--fap {text!r}: {value!r} is not a number") from None
    if not math.isfinite(number):
        raise FacecastError(f"--fap {text!r}: the value must be finite")
    return f.number, number


def _int_fields(text: str, option: str, maxima: tuple[int, ...]) -> list[int]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(maxima) or not all(p.isascii() and p.isdigit() for p in parts):
        raise FacecastError(f"{option} {text!r}: expected {len(maxima)} whole numbers "
                            "separated by commas")
    values = [int(p) for p in parts]
    for value, top in zip(values, maxima, strict=True):
        if value > top:
            raise FacecastError(f"{option} {text!r}: {value} is above {top} "
                                f"(limits {', '.join(map(str, maxima))})")
    return values


def run(args: argparse.Namespace) -> int:
    """Write the face deformed by FAP values or by one frame of an animation."""
    say = output(args).say  # progress lines: none with --quiet
    no_stdio(args.output)
    from facecast.animation.engine import Deformer
    from facecast.codec.mesh_files import save_meshes
    from facecast.model.face_model import Mesh
    from facecast.model.fap_sequence import FapSequence

    face = face_with_tables(args.face)
    posed = ""
    if args.animation:
        seq = read_animation(args.animation)
        frame = 0 if args.frame is None else args.frame
        if not -seq.n_frames <= frame < seq.n_frames:
            raise FacecastError(f"--frame {frame}: {args.animation} has frames "
                                f"0..{seq.n_frames - 1}")
        posed = (f"frame {frame % seq.n_frames} of {seq.n_frames}"
                 + (" (no --frame given)" if args.frame is None else "") + "; ")
        seq = seq[frame]
    else:
        if args.frame is not None:
            raise FacecastError("--frame needs an animation file")
        seq = FapSequence.zeros(1, active=())
    for setting in args.fap or ():
        number, value = _parse_fap_setting(setting)
        seq.values[0, number - 1] = value
        seq.mask[0, number - 1] = True
    if args.viseme:
        seq.visemes[0] = _int_fields(args.viseme, "--viseme", VISEME_FIELD_MAX[:3]) + [0]
        seq.mask[0, 0] = True
    if args.expression:
        seq.expressions[0] = _int_fields(args.expression, "--expression",
                                         EXPRESSION_FIELD_MAX[:4]) + [0, 0]
        seq.mask[0, 1] = True
    seq = FapSequence(seq.values, seq.mask, seq.fps, seq.name, visemes=seq.visemes,
                      expressions=seq.expressions)
    deformer = Deformer(face)
    positions = deformer.deform_batch(deformer.effective_values(seq))[0]
    parts = deformer.mesh_positions(positions)
    meshes = [Mesh(name, parts[name], m.faces, colors=m.colors)
              for name, m in face.meshes.items()]
    save_meshes(meshes, args.output)
    active = ", ".join(str(n) for n in seq.active_faps()) or "none"
    say(f"wrote {args.output}  ({posed}FAPs {active})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``pose`` subcommand."""
    p = sub.add_parser("pose", help="write the face deformed by FAP values or a frame",
                       description="Deform a face definition by FAP values (--fap) or by one "
                       "frame of an animation and write the meshes (OBJ, PLY or GLB).")
    p.add_argument("face", metavar="FACE.xml")
    p.add_argument("animation", nargs="?", metavar="ANIM.fap")
    p.add_argument("--frame", type=int, help="frame index in ANIM (from 0; default 0)")
    p.add_argument("--fap", action="append", metavar="N=VALUE",
                   help="set FAP N (number or name) to VALUE in FAPU; repeatable")
    p.add_argument("--viseme", metavar="V1,V2,BLEND", help="FAP 1: two visemes and a blend")
    p.add_argument("--expression", metavar="E1,I1,E2,I2",
                   help="FAP 2: two expressions with intensities")
    p.add_argument("-o", "--output", required=True, metavar="POSE.obj")
    add_quiet(p)
    p.set_defaults(func=run)
