"""``facecast face2d``: the 2D face (warped portrait) of a face definition, with its layer
images."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import add_quiet, face_with_tables, no_stdio, note, output, parse_size
from facecast.player.size import DEFAULT_SIZE

__all__ = ["register", "run"]


def run(args: argparse.Namespace) -> int:
    """Build the 2D face of a face definition and write it with its layer images."""
    say = output(args).say  # progress lines: none with --quiet
    no_stdio(args.output)
    from facecast.player.face2d_build import build_face2d
    from facecast.player.face2d_io import write_face2d

    size = getattr(args, "size", None)
    width, height = parse_size(size, "size") if size else DEFAULT_SIZE
    face = face_with_tables(args.face, level=getattr(args, "level", None))
    face2d = build_face2d(face, width, height)
    write_face2d(face2d, args.output)
    meshes = face2d.face.meshes.values()
    n_v = sum(m.n_vertices for m in meshes)
    n_f = sum(m.n_faces for m in meshes)
    stem = Path(args.output).stem
    say(f"wrote {args.output}  ({width}x{height}, {len(face2d.face.meshes)} meshes, {n_v} "
        f"vertices, {n_f} triangles, {len(face2d.face.feature_points)} feature points, 2D "
        f"tables for {len(face2d.faps())} FAPs; layers "
        + ", ".join(f"{stem}.{r}.png" for r in face2d.images) + ")")
    by_reason: dict[str, list[int]] = {}
    for number, why in face2d.dropped.items():
        by_reason.setdefault(why, []).append(number)
    for why, numbers in by_reason.items():
        note(f"no 2D table for FAP {', '.join(map(str, numbers))}: {why}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``face2d`` subcommand."""
    p = sub.add_parser("face2d", help="build the 2D face (warped portrait) of a face definition",
                       description="Pre-render a face definition's frontal neutral portrait "
                       "and build its 2D face: the visible feature points and vertices as a "
                       "deformable 2D mesh, the teeth and tongue layer, and the 2D animation "
                       "table. Writes FACE2D.xml and FACE2D.*.png beside it.")
    p.add_argument("face", metavar="FACE.xml", help="a face definition (tables are built "
                   "automatically when it has none)")
    p.add_argument("-o", "--output", required=True, metavar="FACE2D.xml")
    p.add_argument("--size", default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}", metavar="WxH",
                   help="portrait size in pixels (default 640x480)")
    p.add_argument("--level", metavar="N",
                   help="with a .fdp face: the level to use, by index (0 is the coarsest) or "
                   "triangle count (default: the finest)")
    add_quiet(p)
    p.set_defaults(func=run)
