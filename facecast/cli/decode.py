"""``facecast decode``: a binary FAP bitstream (.fba) to an ASCII .fap file."""

from __future__ import annotations

import argparse

from facecast.cli.common import (
    STDIO,
    add_quiet,
    check_outputs,
    input_source,
    output,
    registry,
    shown,
    write_output,
)
from facecast.errors import OptionError


def run(args: argparse.Namespace) -> int:
    """Decode a binary FAP bitstream to an ASCII .fap file."""
    from facecast.codec.fap_text import format_fap

    out = output(args, data_on_stdout=args.output == STDIO)
    check_outputs([args.output], [args.input])
    loaded = registry().load(input_source(args.input), "fba", "fdp", reader="decode",
                             hint={"fap": "encode"})
    if hasattr(loaded, "n_levels"):  # a .fdp stream: a level as a face definition
        from facecast.codec.face_xml import face_to_xml
        from facecast.codec.fdp.levels import choose_level

        level = choose_level(loaded, args.level)
        face = loaded.level(level)
        write_output(args.output, face_to_xml(face))
        out.say(f"wrote {shown(args.output)}  (face definition, level {level} of "
                f"{loaded.n_levels}: {face.n_faces} triangles, {face.n_vertices} vertices)")
        return 0
    if args.level is not None:
        raise OptionError("level", "picks a level of a .fdp stream; an .fba bitstream has "
                          "none", args.level)
    seq = loaded
    write_output(args.output, format_fap(seq).encode("utf-8"))
    out.say(f"wrote {shown(args.output)}  ({seq.n_frames} frames at {seq.fps:g} fps, "
            f"{len(seq.active_faps())} FAPs)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``decode`` subcommand."""
    p = sub.add_parser("decode", help="decode an .fba bitstream to a .fap file",
                       description="Decode a binary MPEG-4 FAP bitstream (.fba) to ASCII .fap. "
                       "- as IN.fba reads standard input, as OUT.fap writes standard output; "
                       "the progress line then goes to standard error.")
    p.add_argument("input", metavar="IN.fba", help="the bitstream (-: standard input); or a "
                   ".fdp stream, decoded to a face definition XML")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap",
                   help="the animation (-: standard output); for a .fdp stream, OUT.xml")
    p.add_argument("--level", metavar="N",
                   help="with a .fdp stream: the level, by index (0 is the coarsest) or "
                   "triangle count (default: the finest)")
    add_quiet(p)
    p.set_defaults(func=run)
