"""``facecast ttx``: a .fdp stream or an .fba bitstream as readable XML (.ttx), and back."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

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
from facecast.errors import FacecastError

_NAMES = {"fdp": "a .fdp stream", "fba": "an .fba bitstream"}


def _target(args: argparse.Namespace, suffix: str) -> str:
    """The output: -o, else the input's name with ``suffix``."""
    if args.output is not None:
        return args.output
    if os.fspath(args.input) == STDIO:
        raise FacecastError("-o: give an output file when the input is standard input")
    return os.fspath(Path(args.input).with_suffix(suffix))


def run(args: argparse.Namespace) -> int:
    """Dump a binary stream as XML, or compile a dump back to its stream."""
    from facecast.codec.ttx import KINDS, compile_ttx, dump_ttx

    source = input_source(args.input)
    found = registry().expect(source, "fdp", "fba", "ttx", reader="ttx")
    if found.name == "ttx":
        data, kind = compile_ttx(source.data(), source.name)
        target = _target(args, KINDS[kind][0])
        for other, (suffix, _xsd) in KINDS.items():
            if other != kind and os.fspath(target).lower().endswith(suffix):
                raise FacecastError(f"{target}: {source.name} is the dump of {_NAMES[kind]}, "
                                    f"not of {_NAMES[other]}")
        what = f"{len(data):,} bytes of {KINDS[kind][0]}"
    else:
        data = dump_ttx(source.data(), source.name)
        target = _target(args, ".ttx")
        what = f"{len(data):,} bytes of XML"
    out = output(args, data_on_stdout=target == STDIO)
    check_outputs([target], [args.input])
    write_output(target, data)
    out.say(f"wrote {shown(target)}  ({what})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``ttx`` subcommand."""
    p = sub.add_parser("ttx", help="a .fdp or .fba stream as XML (.ttx), and back, bit for bit",
                       description="Dump every field of a .fdp stream or an .fba bitstream as "
                       "readable XML (FILE.ttx: header fields by name, each block or frame "
                       "with its offset, arrays as their integer codes), or compile a .ttx "
                       "back to the stream; the round trip is bit-exact. The layout is in "
                       "docs/ttx.md.")
    p.add_argument("input", metavar="FILE", help="a .fdp, .fba or .ttx file (-: standard "
                   "input)")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="the output (-: standard output; default: FILE with the other "
                   "suffix, .ttx for a stream, .fdp or .fba for a dump)")
    add_quiet(p)
    p.set_defaults(func=run)
