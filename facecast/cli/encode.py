"""``facecast encode``: a .fap animation as a binary MPEG-4 FAP bitstream, with its gBSD."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import (
    STDIO,
    add_quiet,
    aqos_path_for,
    check_outputs,
    input_source,
    output,
    registry,
    shown,
    write_outputs,
)
from facecast.errors import FacecastError

#: The encoder's option names as this command's flags.
FLAGS = {"fap_quant": "--quant", "intra_period": "--intra", "segment_frames": "--segment-frames",
         "coding": "--coding"}


def run(args: argparse.Namespace) -> int:
    """Encode a .fap animation as a binary MPEG-4 FAP bitstream, with its gBSD."""
    from facecast.codec.fba.codings import coding_named
    from facecast.codec.fba.plain import plain_units
    from facecast.codec.fba.scalable import write_scalable
    from facecast.codec.fba.syntax import EncodeOptions, EncoderOptionError
    from facecast.codec.gbsd import gbsd_bytes

    out = output(args, data_on_stdout=STDIO in (args.output, args.gbsd))
    if args.scalable and args.intra:
        raise FacecastError(f"--intra {args.intra}: the scalable layout codes every segment "
                            "on its own (--segment-frames); --intra applies to the plain layout")
    try:  # the codec checks its options once; its names are this command's flags
        options = EncodeOptions(fap_quant=args.quant, intra_period=args.intra,
                                plane_start_codes=bool(args.gbsd), coding=args.coding,
                                segment_frames=args.segment_frames if args.scalable else 500)
    except EncoderOptionError as exc:
        raise FacecastError(exc.worded(FLAGS[exc.option])) from None
    outputs = [args.output] + ([args.gbsd] if args.gbsd else [])
    if args.scalable and args.gbsd:
        if args.output == STDIO:
            raise FacecastError("--scalable --gbsd writes the AQoS beside the stream "
                                "(STEM.aqos.xml): give -o a file name, not -")
        outputs.append(aqos_path_for(Path(args.output)))
    check_outputs(outputs, [args.input])
    seq = registry().load(input_source(args.input), "fap", reader="encode",
                          hint={"fba": "decode"})
    if seq.n_frames == 0:
        source = shown(args.input, "standard input")
        raise FacecastError(f"{source}: the animation has no frame to encode")
    if args.scalable:
        data, units = write_scalable(seq, options)
    else:
        data = coding_named(options.coding).encode(seq, options)
        units = plain_units(data, args.segment_frames) if args.gbsd else []
    uri = None if args.output == STDIO else Path(args.output).name
    gbsd = gbsd_bytes(units, bitstream_uri=uri) if args.gbsd else None
    aqos = None
    if args.scalable and args.gbsd:
        from facecast.adaptation.aqos import compute_aqos
        from facecast.adaptation.decision import aqos_to_xml

        aqos = aqos_to_xml(compute_aqos(data, args.output))
    files = {args.output: data}
    if gbsd is not None:
        files[args.gbsd] = gbsd
    if aqos is not None:
        files[aqos_path_for(Path(args.output))] = aqos
    write_outputs(files)  # all or none
    rate = len(data) * 8 / seq.duration / 1000 if seq.duration > 0 else 0.0
    out.say(f"wrote {shown(args.output)}  ({seq.n_frames} frames, {len(data)} bytes, "
            f"{rate:.2f} kbit/s{', scalable' if args.scalable else ''})")
    if gbsd is not None:
        out.say(f"wrote {shown(args.gbsd)}  ({len(units)} units, {len(gbsd)} bytes)")
    if aqos is not None:
        aqos_path = aqos_path_for(Path(args.output))
        out.say(f"wrote {aqos_path}  (AQoS: bitrate, cost and quality per LoA and frame rate)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``encode`` subcommand."""
    p = sub.add_parser("encode", help="encode a .fap file as an .fba bitstream (and its gBSD)",
                       description="Encode a .fap animation as a binary MPEG-4 FAP bitstream. "
                       "- as IN.fap reads standard input, as OUT.fba (or OUT.gbsd.xml) writes "
                       "standard output; the progress lines then go to standard error.")
    p.add_argument("input", metavar="IN.fap", help="the animation (-: standard input)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fba",
                   help="the bitstream (-: standard output)")
    p.add_argument("--gbsd", metavar="OUT.gbsd.xml",
                   help="also write the stream's gBSD. This changes a plain stream: a plane "
                   "start code (0x000001BB, after stuffing to a byte) goes before every frame "
                   "(every DCT segment), so the gBSD can cut it into units of "
                   "--segment-frames frames at byte boundaries; the stream grows (+37 %% on "
                   "the demo) and decodes to the same frames. A --scalable stream is "
                   "unchanged.")
    p.add_argument("--coding", choices=("arithmetic", "dct"), default="arithmetic")
    p.add_argument("--quant", type=int, default=1, help="fap_quant, the quantiser scale 1..31")
    p.add_argument("--intra", type=int, default=0,
                   help="an intra frame every N frames (0: the first only)")
    p.add_argument("--scalable", action="store_true",
                   help="the layout an adaptation node can trim by byte copying")
    p.add_argument("--segment-frames", type=int, default=500,
                   help="frames per segment (scalable) or per gBSD unit (plain)")
    add_quiet(p)
    p.set_defaults(func=run)
