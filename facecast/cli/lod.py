"""``facecast lod``: a face definition to a scalable .fdp stream (with its gBSD and AQoS), or
one level of a .fdp stream back to a plain face definition."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import (
    STDIO,
    add_quiet,
    aqos_path_for,
    check_outputs,
    input_source,
    no_stdio,
    output,
    registry,
    shown,
    write_output,
    write_outputs,
)
from facecast.errors import FacecastError, OptionError


def parse_levels(text: str) -> list[int]:
    """--levels 1000,5000,20000: triangle counts, as increasing integers."""
    try:
        counts = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        counts = []
    if not counts or any(c <= 0 for c in counts):
        raise OptionError("levels", "expected triangle counts above 0 separated by commas, "
                          "such as 1000,5000,20000", text)
    if len(set(counts)) != len(counts):
        raise OptionError("levels", "a triangle count is given twice", text)
    if len(counts) > 255:
        raise OptionError("levels", "a .fdp stream holds at most 255 levels", text)
    return sorted(counts)


def _build(args: argparse.Namespace, source, say) -> int:
    """FACE.xml --levels ... -o FACE.fdp: simplify, encode, describe, write."""
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.codec.fdp import fdp_gbsd, write_fdp

    if args.level is not None:
        raise OptionError("level", "picks a level of a .fdp input; with a face definition "
                          "give --levels", args.level)
    counts = parse_levels(args.levels)
    no_stdio(args.output, args.gbsd)
    target = Path(args.output)
    aqos_path = aqos_path_for(target)
    check_outputs([args.output, aqos_path] + ([args.gbsd] if args.gbsd else []), [args.input])
    face = registry().load(source, "face", reader="lod",
                           hint={"fdp": "lod FACE.fdp --level N -o FACE.xml"})
    try:
        from facecast.geometry.lod import measure_levels, scalable_face
    except ImportError:
        raise FacecastError("lod FACE.xml: this build has no multiresolution simplifier "
                            "(facecast.geometry.lod) yet") from None
    scalable = measure_levels(scalable_face(face, counts, placement=args.placement
                                            or "optimal"))
    data, units = write_fdp(scalable)
    gbsd = fdp_gbsd(units, target.name) if args.gbsd else None
    aqos = aqos_to_xml(mesh_aqos(data, args.output))
    write_outputs({args.output: data, **({args.gbsd: gbsd} if gbsd is not None else {}),
                   aqos_path: aqos})  # all or none
    levels = ", ".join(f"{scalable.n_triangles(k):,}" for k in range(scalable.n_levels))
    say(f"wrote {args.output}  ({len(data):,} bytes, {scalable.n_levels} levels: {levels} "
        "triangles)")
    if gbsd is not None:
        say(f"wrote {args.gbsd}  (gBSD, {len(units)} units)")
    say(f"wrote {aqos_path}  (AQoS: MESH_LEVEL 0..{scalable.n_levels - 1})")
    return 0


def _extract(args: argparse.Namespace, source, say) -> int:
    """FACE.fdp --level N -o FACE.xml: one level as a plain face definition."""
    from facecast.codec.face_xml import face_to_xml
    from facecast.codec.fdp.levels import choose_level

    if args.levels is not None:
        raise OptionError("levels", "builds a .fdp stream from a face definition; to take a "
                          "level of a .fdp give --level", args.levels)
    if args.placement is not None:
        raise OptionError("placement", "places the levels a face definition is simplified to "
                          "(with --levels); a .fdp stream's levels are already placed",
                          args.placement)
    check_outputs([args.output], [args.input])
    scalable = registry().load(source, "fdp", reader="lod")
    level = choose_level(scalable, args.level)
    face = scalable.level(level)
    write_output(args.output, face_to_xml(face))
    say(f"wrote {shown(args.output)}  (level {level} of {scalable.n_levels}: "
        f"{face.n_faces:,} triangles, {face.n_vertices:,} vertices, "
        f"{len(face.feature_points)} feature points, tables for "
        f"{len({t.fap for t in face.tables})} FAPs)")
    return 0


def run(args: argparse.Namespace) -> int:
    """Build a .fdp stream from a face definition, or take a level of one as a face."""
    say = output(args, data_on_stdout=args.output == STDIO).say
    source = input_source(args.input)
    found = registry().identify(source)
    if found is not None and found.name == "fdp":
        return _extract(args, source, say)
    if args.levels is None:
        raise FacecastError("lod FACE.xml needs --levels (triangle counts such as "
                            "1000,5000,20000)")
    return _build(args, source, say)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``lod`` subcommand."""
    p = sub.add_parser("lod", help="build a multiresolution .fdp face, or take a level",
                       description="FACE.xml --levels 1000,5000,20000 -o FACE.fdp: simplify "
                       "the face to those triangle counts (feature points and the FAT kept) "
                       "and write the scalable .fdp stream, its gBSD (--gbsd) and its AQoS "
                       "beside it (FACE.aqos.xml). FACE.fdp --level N -o FACE.xml: write one "
                       "level (by index, 0 the coarsest, or by triangle count) as a plain "
                       "face definition.")
    p.add_argument("input", metavar="FACE.xml|FACE.fdp",
                   help="a face definition, or a .fdp stream (-: standard input)")
    p.add_argument("--levels", metavar="N,N,...",
                   help="triangle counts of the levels, coarse to fine (with FACE.xml)")
    p.add_argument("--level", metavar="N",
                   help="with FACE.fdp: the level, by index or triangle count (default: the "
                   "finest)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="FACE.fdp (with --levels) or FACE.xml (with --level; -: standard "
                   "output)")
    p.add_argument("--placement", choices=("optimal", "inplace"), default=None,
                   help="with --levels: give each coarse level positions of its own fitted to "
                   "the finest surface (optimal, the default; a small block per level in the "
                   "stream) or keep every level's vertices where the finest has them (inplace)")
    p.add_argument("--gbsd", metavar="FACE.gbsd.xml",
                   help="also write the stream's gBSD (with --levels)")
    add_quiet(p)
    p.set_defaults(func=run)
