"""``facecast decode``: a binary FAP bitstream (.fba) to an ASCII .fap file."""

from __future__ import annotations

import argparse

from facecast.cli.common import registry, say


def run(args: argparse.Namespace) -> int:
    """Decode a binary FAP bitstream to an ASCII .fap file."""
    from facecast.codec.fap_text import write_fap

    seq = registry().load(args.input, "fba", reader="decode", hint={"fap": "encode"})
    write_fap(seq, args.output)
    say(f"wrote {args.output}  ({seq.n_frames} frames at {seq.fps:g} fps, "
        f"{len(seq.active_faps())} FAPs)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``decode`` subcommand."""
    p = sub.add_parser("decode", help="decode an .fba bitstream to a .fap file",
                       description="Decode a binary MPEG-4 FAP bitstream (.fba) to ASCII .fap.")
    p.add_argument("input", metavar="IN.fba")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap")
    p.set_defaults(func=run)
