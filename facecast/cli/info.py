"""``facecast info``: describe any file facecast reads or writes."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import registry, say
from facecast.codec.formats import article
from facecast.errors import FacecastError


def run(args: argparse.Namespace) -> int:
    """Describe a file facecast reads or writes, recognised by its content (then its name)."""
    path = Path(args.file)
    fmt = registry().identify(path)
    if fmt is None:
        raise FacecastError(f"{path}: not a file facecast knows (info describes "
                            f"{described_kinds()})")
    if fmt.describe is None:
        raise FacecastError(f"{path} is {article(fmt.title)}, which facecast does not read "
                            f"(info describes {described_kinds()})")
    say(*fmt.describe(path))
    return 0


def described_kinds() -> str:
    """The formats info can describe, for an error message."""
    return ", ".join(f.title for f in registry().formats if f.describe is not None)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``info`` subcommand."""
    p = sub.add_parser("info", help="describe a .fap, .fba, gBSD or face definition file",
                       description="Describe a .fap animation, an .fba bitstream, its gBSD "
                       "(.gbsd.xml), a face definition, a mesh, an AQoS, a UED or a UCD, "
                       "recognised by its content (then its name).")
    p.add_argument("file", help="a .fap, .fba, .gbsd.xml, face definition .xml, mesh, "
                   ".aqos.xml, UED or UCD file")
    p.set_defaults(func=run)
