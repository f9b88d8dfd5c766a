"""``facecast adapt``: a scalable FAP stream adapted to a device's context (MPEG-21 DIA)."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import (
    add_quiet,
    aqos_path_for,
    check_outputs,
    no_stdio,
    output,
    print_json,
)
from facecast.errors import FacecastError


def run(args: argparse.Namespace) -> int:
    """Adapt a scalable FAP stream to a device's context (MPEG-21 DIA)."""
    no_stdio(args.output)
    no_stdio(args.gbsd_out, option="--gbsd-out")
    from facecast.adaptation.engine import PlainStreamError

    try:
        return _adapt(args)
    except PlainStreamError as exc:
        raise FacecastError(f"{exc} (facecast encode --scalable)") from None


def _adapt(args: argparse.Namespace) -> int:
    say = output(args, data_on_stdout=args.json).say  # none with --quiet
    from facecast.adaptation.context import read_context
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.engine import adapt, parse_fps, parse_loa, unconstrained_context
    from facecast.fileio import write_bytes_atomic

    fps = parse_fps(args.fps) if args.fps is not None else None
    if args.context is None and args.loa is None and args.fps is None:
        raise FacecastError("give the device's --context (a UED file or a profile), or choose "
                            "with --loa or --fps")
    loa = parse_loa(args.loa) if args.loa else None
    source, gbsd_path = Path(args.input), Path(args.gbsd)
    check_outputs([args.output] + ([args.gbsd_out] if args.gbsd_out else []),
                  [args.input, args.gbsd] + ([args.aqos] if args.aqos else []))
    # without a context nothing limits the choice: it is the overrides alone
    context = read_context(args.context) if args.context else unconstrained_context()
    data, gbsd = source.read_bytes(), gbsd_path.read_bytes()
    aqos_file = Path(args.aqos) if args.aqos else aqos_path_for(source)
    aqos = aqos_from_xml(aqos_file.read_bytes(), aqos_file) if aqos_file.is_file() else None
    if aqos is None and args.aqos:
        raise FacecastError(f"{aqos_file}: no such file")
    result = adapt(data, gbsd, context, aqos=aqos, loa=loa, fps=fps,
                   stylesheet=args.stylesheet, bitstream_uri=Path(args.output).name,
                   path=source, gbsd_path=gbsd_path)
    if aqos is None:
        say(f"note: no {aqos_file.name} beside the stream: its AQoS was measured now")
    if args.explain and not args.json:
        say(*result.decision.explanation)
    write_bytes_atomic(args.output, result.bitstream)
    if args.gbsd_out:
        write_bytes_atomic(args.gbsd_out, result.gbsd)
    duration = float(result.aqos.attributes.get("duration", "0") or 0)
    rate = len(result.bitstream) * 8 / duration / 1000 if duration > 0 else 0.0
    chosen = ", ".join(f"{k} {v}" for k, v in result.summary().items())
    say(f"wrote {args.output}  ({len(result.bitstream)} of {len(data)} bytes, "
        f"{rate:.2f} kbit/s; {context.name}: {chosen}"
        f"{'' if result.decision.feasible else '; no choice met every limit'})")
    if args.gbsd_out:
        say(f"wrote {args.gbsd_out}  (the adapted stream's gBSD)")
    if args.json:
        print_json(decision_facts(result, context.name, args, len(data)))
    return 0


def decision_facts(result, context: str, args: argparse.Namespace, size: int) -> dict:
    """The decision (and with --explain its explanation) as JSON values, for scripts."""
    from facecast.codec.describe import finite

    decision = result.decision
    facts = {"input": args.input, "output": args.output, "context": context,
             "chosen": result.summary(), "feasible": bool(decision.feasible),
             "values": {k: finite(v) for k, v in decision.values.items()},
             "outputs": {k: finite(v) for k, v in decision.outputs.items()},
             "bytes": len(result.bitstream), "input_bytes": size}
    if args.explain:
        facts["explanation"] = list(decision.explanation)
    return facts


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``adapt`` subcommand."""
    p = sub.add_parser("adapt", help="adapt a scalable .fba stream to a device (MPEG-21 DIA)",
                       description=run.__doc__)
    p.add_argument("input", help="the scalable .fba stream")
    p.add_argument("--gbsd", required=True, help="its gBSD (written by facecast encode --gbsd)")
    p.add_argument("--context",
                   help="a UED file or a profile: pc, laptop, pda, phone-svg, thin-link "
                   "(not needed with --loa or --fps)")
    p.add_argument("-o", "--output", required=True, help="the adapted .fba stream")
    p.add_argument("--gbsd-out", help="also write the adapted stream's gBSD")
    p.add_argument("--explain", action="store_true",
                   help="print the candidates the decision rejected and why")
    p.add_argument("--json", action="store_true", help="print the decision (with --explain, "
                   "its explanation too) as one JSON object; progress lines go to standard error")
    p.add_argument("--loa", help="override: a level (high, medium, low, verylow) or per region, "
                   "e.g. jaw=high,eyes=low")
    p.add_argument("--fps", help="override: the frame rate, full or half (the stream's or "
                   "half of it), or in frames/s such as 12.5")
    p.add_argument("--aqos", help="the stream's AQoS (default: STEM.aqos.xml beside it)")
    p.add_argument("--stylesheet", help="an XSLT of your own instead of the packaged one")
    add_quiet(p)
    p.set_defaults(func=run)
