"""``facecast svg``: an animation on a face as an animated SVG, or a Gouraud-shaded still of
one frame."""

from __future__ import annotations

import argparse

from facecast.cli.common import (
    add_quiet,
    face_with_tables,
    no_stdio,
    note,
    output,
    parse_size,
    read_animation,
)
from facecast.errors import FacecastError
from facecast.player.camera import VIEWS
from facecast.player.size import DEFAULT_SIZE

__all__ = ["register", "run"]


def run(args: argparse.Namespace) -> int:
    """Write an animation on a face as an animated SVG (or, with --gouraud-frame, a
    Gouraud-shaded still of one frame)."""
    say = output(args).say  # progress lines: none with --quiet
    no_stdio(args.output)
    no_stdio(getattr(args, "raw", None), option="--raw")
    from facecast.fileio import write_all_atomic, write_text_atomic
    from facecast.player.svg import animated_svg, gouraud_svg

    size = parse_size(args.size, "--size")
    seq = read_animation(args.animation)
    if seq.n_frames == 0:
        raise FacecastError(f"{args.animation}: the animation has no frame")
    frame = args.gouraud_frame
    if frame is not None and not -seq.n_frames <= frame < seq.n_frames:
        raise FacecastError(f"--gouraud-frame {frame}: {args.animation} has frames "
                            f"0..{seq.n_frames - 1}")
    if args.triangles is not None and args.triangles < 1:
        raise FacecastError(f"--triangles {args.triangles}: must be at least 1")
    face = face_with_tables(args.face, level=getattr(args, "level", None))
    if args.triangles is not None and args.triangles < face.n_faces:
        from facecast.geometry.simplify import simplify_face

        before = face.n_faces
        face = simplify_face(face, args.triangles)
        say(f"simplified {args.face} from {before} to {face.n_faces} triangles")
        if face.n_faces > 1.1 * args.triangles:
            note(f"--triangles {args.triangles}: {face.n_faces} is as few as this face goes "
                 "with its feature points, eye holes and mouth slit kept")
    elif args.triangles is not None:
        note(f"--triangles {args.triangles}: {args.face} has {face.n_faces} triangles already; "
             "it is drawn as it is")
    if frame is not None:
        text = gouraud_svg(face, seq, frame, size, view=args.view)
        write_text_atomic(args.output, text)
        say(f"wrote {args.output}  (Gouraud still of frame {frame % seq.n_frames}, "
            f"{size[0]}x{size[1]}, {len(text.encode()) / 1000:,.1f} KB)")
        return 0
    result = animated_svg(face, seq, size, view=args.view, raw=True)
    write_all_atomic({args.output: result.text,
                      **({args.raw: result.raw_text} if args.raw else {})})
    say(f"wrote {args.output}  ({size[0]}x{size[1]}, optimised)")
    if args.raw:
        say(f"wrote {args.raw}  (raw)")
    say(result.summary())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``svg`` subcommand."""
    p = sub.add_parser("svg", help="write an animation on a face as an animated SVG",
                       description="Write a .fap or .fba animation on a face as an animated, "
                       "flat-shaded SVG (SMIL), printing its raw and optimised sizes; or, "
                       "with --gouraud-frame, a Gouraud-shaded SVG still of one frame.")
    p.add_argument("animation", metavar="ANIM", help="the animation (.fap or .fba)")
    p.add_argument("--face", required=True, metavar="FACE.xml", help="the face definition "
                   "(or a .fdp stream)")
    p.add_argument("--level", metavar="N",
                   help="with a .fdp face: the level to use, by index (0 is the coarsest) or "
                   "triangle count (default: the finest)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.svg")
    p.add_argument("--size", default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}", metavar="WxH",
                   help="picture size in pixels (default %(default)s)")
    p.add_argument("--view", default="frontal", choices=VIEWS, help="camera (default frontal)")
    p.add_argument("--gouraud-frame", type=int, metavar="N",
                   help="write a Gouraud-shaded still of frame N instead of the animation")
    p.add_argument("--raw", metavar="RAW.svg", help="also write the unoptimised SVG")
    p.add_argument("--triangles", type=int, metavar="N",
                   help="simplify the face to about N triangles first (feature points stay "
                   "on vertices, the animation tables are carried over); the size of the SVG "
                   "grows with the triangles shown")
    add_quiet(p)
    p.set_defaults(func=run)
