"""``facecast export``: an animation (.fap or .fba) as ARKit blendshape weights, in a Live Link
Face CSV or an ARKit weights JSON."""

from __future__ import annotations

import argparse

from facecast.cli.common import (
    add_quiet,
    check_outputs,
    input_source,
    note,
    output,
    read_animation,
    shown,
    write_output,
)
from facecast.errors import OptionError

SUFFIX_FORMATS = {".csv": "livelink", ".json": "arkit"}


def run(args: argparse.Namespace) -> int:
    """Write an animation as blendshape weights."""
    from facecast.interop.arkit import format_arkit_json, round_trip, take_from_sequence
    from facecast.interop.livelink import format_livelink
    from facecast.mpeg4.faps import GROUP_NAMES

    out = output(args, data_on_stdout=args.output == "-")
    check_outputs([args.output], [args.input])
    fmt = args.format
    if fmt is None:
        suffix = "." + args.output.rsplit(".", 1)[-1].lower() if "." in args.output else ""
        fmt = SUFFIX_FORMATS.get(suffix)
        if fmt is None:
            raise OptionError("format", "is needed: the output's suffix is neither .csv "
                              "(livelink) nor .json (arkit)")
    seq = read_animation(input_source(args.input), reader="export")
    if args.face:
        from facecast.cli.import_ import faces_missing

        missing = faces_missing(args.face, seq)
        if missing:
            note(f"{args.face} has no animation table for FAP "
                 f"{', '.join(str(f) for f in missing)}")
    take = take_from_sequence(seq)
    text = format_livelink(take) if fmt == "livelink" else format_arkit_json(take)
    write_output(args.output, text.encode("utf-8"))
    out.say(f"wrote {shown(args.output)}  ({seq.n_frames} frames at {seq.fps:g} fps as "
            f"{'a Live Link Face CSV' if fmt == 'livelink' else 'ARKit weights JSON'})")
    if not args.quiet and seq.n_frames:
        trip = round_trip(seq.values, seq.mask, weights=take.weights)
        for group, residual in trip.residual_by_group.items():
            size = trip.input_by_group[group]
            if size > 0:
                out.say(f"  group {group:2d} {GROUP_NAMES[group]:36s} RMS {size:9.1f} FAPU, "
                        f"not expressed by the 52 shapes {residual:9.1f}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export`` subcommand."""
    p = sub.add_parser("export", help="write an animation as ARKit blendshape weights",
                       description="Write an animation (.fap or .fba) as the 52 ARKit "
                       "blendshape weights that best give its FAPs (bounded least squares "
                       "through facecast's ARKit table), with the head and eye rotations: a "
                       "Live Link Face CSV its importers read, or an ARKit weights JSON "
                       "(docs/interop.md). Prints per FAP group what the shapes cannot "
                       "express.")
    p.add_argument("input", metavar="ANIM", help="the animation, .fap or .fba (-: standard "
                   "input)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.csv|OUT.json",
                   help="the weights (-: standard output, then name --format)")
    p.add_argument("--format", choices=("livelink", "arkit"),
                   help="livelink (CSV) or arkit (JSON); default: from the output's suffix")
    p.add_argument("--face", metavar="FACE.xml",
                   help="a face definition: say which of the animation's FAPs it cannot show")
    add_quiet(p)
    p.set_defaults(func=run)
