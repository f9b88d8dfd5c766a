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


def run(args: argparse.Namespace) -> int:
    """Decode a binary FAP bitstream to an ASCII .fap file."""
    from facecast.codec.fap_text import format_fap

    out = output(args, data_on_stdout=args.output == STDIO)
    check_outputs([args.output], [args.input])
    seq = registry().load(input_source(args.input), "fba", reader="decode",
                          hint={"fap": "encode"})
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
    p.add_argument("input", metavar="IN.fba", help="the bitstream (-: standard input)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap",
                   help="the animation (-: standard output)")
    add_quiet(p)
    p.set_defaults(func=run)
