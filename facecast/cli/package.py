"""``facecast package``: an MPEG-21 Digital Item (DIDL) of a face and its animation."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import add_quiet, check_outputs, no_stdio, note, output, registry
from facecast.errors import FacecastError


def run(args: argparse.Namespace) -> int:
    """Write a Digital Item holding a face's FDP stream (.fdp) and a scalable FAP stream
    (.fba), each with the gBSD (STEM.gbsd.xml) and AQoS (STEM.aqos.xml) found beside it;
    the references are relative to the item, which lies in the streams' folder (or above)."""
    from facecast.adaptation.didl import DIDL_SUFFIX, item_to_xml, package_item
    from facecast.fileio import write_bytes_atomic

    say = output(args).say
    no_stdio(args.output, args.face, args.animation)
    if not args.output.lower().endswith(DIDL_SUFFIX):
        raise FacecastError(f"-o {args.output}: a Digital Item's name ends in {DIDL_SUFFIX}")
    check_outputs([args.output], [args.face, args.animation])
    face, animation = Path(args.face), Path(args.animation)
    for file, role in ((face, "face"), (animation, "animation")):
        if not file.is_file():
            raise FacecastError(f"{file}: no such file (the {role} stream)")
    found = registry().identify(animation)
    if found is None or found.name != "fba":
        what = "not a file facecast knows" if found is None else f"a {found.title}"
        raise FacecastError(f"{animation} is {what}; package takes a scalable .fba stream "
                            "(facecast encode --scalable --gbsd) as the animation")
    found = registry().identify(face)
    if "fdp" in registry() and (found is None or found.name != "fdp"):
        what = "not a file facecast knows" if found is None else f"a {found.title}"
        raise FacecastError(f"{face} is {what}; package takes an .fdp stream (facecast lod) "
                            "as the face")
    if "fdp" not in registry() and face.suffix.lower() != ".fdp":
        raise FacecastError(f"{face}: package takes an .fdp stream (facecast lod) as the face")
    item = package_item(args.output, face, animation, args.id)
    for stream in item.streams:
        file = face if stream.role == "face" else animation
        stem = file.name[: -len(file.suffix)]
        if stream.gbsd is None:
            raise FacecastError(f"{file}: no {stem}.gbsd.xml beside it; the {stream.role} "
                                "stream cannot be adapted without its gBSD")
        if stream.aqos is None:
            note(f"no {stem}.aqos.xml beside {file}: adapt will measure the {stream.role}'s "
                 "AQoS each time")
    write_bytes_atomic(args.output, item_to_xml(item))
    parts = ", ".join(ref for s in item.streams for ref in s.refs().values())
    say(f"wrote {args.output}  (Digital Item {item.id}: {parts})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``package`` subcommand."""
    p = sub.add_parser("package", help="a Digital Item of a face and its animation",
                       description=run.__doc__)
    p.add_argument("face", help="the face's FDP stream (.fdp, from facecast lod)")
    p.add_argument("animation", help="the scalable FAP stream (.fba, from facecast encode "
                   "--scalable --gbsd)")
    p.add_argument("-o", "--output", required=True, help="the Digital Item (ITEM.didl.xml)")
    p.add_argument("--id", help="the item's identifier (default: the output's name)")
    add_quiet(p)
    p.set_defaults(func=run)
