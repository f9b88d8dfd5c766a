"""``facecast info``: describe any file facecast reads or writes, for people or as JSON."""

from __future__ import annotations

import argparse
import sys

from facecast.cli.common import STDIO, error_text, input_source, print_json, registry, say
from facecast.codec.formats import STREAM_NAME


def run(args: argparse.Namespace) -> int:
    """Describe files facecast reads or writes, recognised by their content (then their
    name): one block each (or one JSON object a line); a file that cannot be described is
    reported and the others still described (exit 2 if any failed)."""
    if args.files.count(STDIO) > 1:
        say_error("standard input (-) can be given once")
        return 2
    failed = False
    described = 0
    for name in args.files:
        try:
            _, facts = registry().describe(input_source(name), reader="info")
            lines = None if args.json else registry().lines(facts)
        except BrokenPipeError:
            raise
        except Exception as exc:
            text = error_text(exc)
            if text is None:
                raise
            failed = True
            say_error(text)
            if args.json:
                print_json({"file": STREAM_NAME if name == STDIO else name, "error": text})
            continue
        if args.json:
            print_json(facts)
        else:
            say(*([""] if described else []), *lines)
        described += 1
    return 2 if failed else 0


def say_error(text: str) -> None:
    """One error line on standard error; the command goes on with the next file."""
    print(f"facecast: error: {text}", file=sys.stderr)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``info`` subcommand."""
    p = sub.add_parser("info", help="describe .fap, .fba, gBSD, face definition and other files",
                       description="Describe .fap animations, .fba bitstreams (quantiser, intra "
                       "frames, plane start codes, segments, layers), gBSDs (.gbsd.xml), face "
                       "definitions, 2D faces, meshes, AQoS, UED and UCD files, Digital "
                       "Items (.didl.xml: streams, mesh levels, AQoS pins), recognised by "
                       "their content (then their name). Several files give one block each, "
                       "separated by a blank line; a file that cannot be described is reported "
                       "on standard error, the others are still described, and the exit code "
                       "is 2.")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="a .fap, .fba, .gbsd.xml, face definition .xml, 2D face .xml, mesh, "
                   ".aqos.xml, UED, UCD or Digital Item (.didl.xml) file; - reads standard "
                   "input")
    p.add_argument("--json", action="store_true",
                   help="one JSON object per file and line, for scripts (a file that cannot "
                   "be described gives {\"file\": ..., \"error\": ...})")
    p.set_defaults(func=run)
