"""``facecast fetch``: a stream adapted to a device profile or UED, from an adaptation server."""

from __future__ import annotations

import argparse
import sys

from facecast.cli.common import add_quiet, output


def decision_text(decision: dict) -> str:
    """The server's decision as 'region=level, ..., N fps'."""
    parts = [f"{k}={v}" for k, v in decision.items() if k not in ("fps", "triangles")]
    if "fps" in decision:
        parts.append(f"{decision['fps']} fps")
    return ", ".join(parts) or "no decision"


def run(args: argparse.Namespace) -> int:
    """Fetch a stream adapted to a device profile or UED from an adaptation server."""
    say = output(args).say  # progress lines: none with --quiet
    from facecast.adaptation.client import fetch_to_file
    from facecast.adaptation.engine import parse_fps

    fps = parse_fps(args.fps) if args.fps is not None else None
    if args.live:
        return run_live(args)
    if args.face is None:
        size, decision = fetch_to_file(args.url, args.context, args.output, loa=args.loa,
                                       fps=fps, timeout=args.timeout)
        say(f"wrote {args.output}  ({size} bytes; {decision_text(decision)})")
        return 0
    from facecast.adaptation.client import fetch_item
    from facecast.cli.common import check_outputs, no_stdio
    from facecast.fileio import write_all_atomic

    no_stdio(args.face, option="--face")
    check_outputs([args.output, args.face], [])
    face, animation, decision = fetch_item(args.url, args.context, loa=args.loa, fps=fps,
                                           timeout=args.timeout)
    write_all_atomic({args.face: face, args.output: animation})
    say(f"wrote {args.face}  ({len(face):,} bytes: the face at mesh level "
        f"{decision.get('mesh_level', '?')}, {decision.get('triangles', '?')} triangles)",
        f"wrote {args.output}  ({len(animation):,} bytes; {decision_text(decision)})")
    return 0


def run_live(args: argparse.Namespace) -> int:
    """Subscribe to a live item and write its frames as they arrive (a valid .fba whenever
    the command stops: the live writer rewrites the end code after every frame)."""
    from pathlib import Path

    from facecast.adaptation.live_client import iter_live
    from facecast.cli.common import check_outputs, no_stdio
    from facecast.codec.fba.codings import decode_fba
    from facecast.codec.fba.live import LiveEncoder, LiveFbaWriter
    from facecast.errors import FacecastError

    say = output(args).say
    if args.face is not None or args.loa is not None or args.fps is not None:
        raise FacecastError("--live takes --context only (no --face, --loa or --fps): the "
                            "server decides from the context")
    no_stdio(args.output, option="-o")
    if Path(args.output).suffix.lower() != ".fba":
        raise FacecastError(f"{args.output}: --live writes a .fba stream")
    check_outputs([args.output], [])
    context = args.context
    if Path(context).is_file():
        context = Path(context).read_bytes()  # a UED file
    LiveEncoder.warm_up()
    say(f"subscribing to {args.url} (an item not publishing yet is waited for up to "
        f"{args.timeout:g} s)")
    sys.stdout.flush()  # a script waiting on this line sees it now
    subscription = iter_live(args.url, context, timeout=args.timeout, wait=True)
    writer = None
    segments = frames = 0
    try:
        for seg in subscription:
            decoded = decode_fba(seg.data, f"segment {seg.index}")
            if writer is None:
                writer = LiveFbaWriter(args.output, seg.source_fps or seg.fps)
                say(f"live: {decision_text(seg.decision)}; writing {args.output} "
                    "(Ctrl-C stops)")
            step = round((seg.source_fps or seg.fps) / seg.fps)
            for k in range(decoded.n_frames):
                writer.write_frame(decoded.values[k], decoded.mask[k],
                                   seg.first_frame + k * step, decoded.visemes[k],
                                   decoded.expressions[k])
            segments += 1
            frames += decoded.n_frames
    except KeyboardInterrupt:
        pass
    finally:
        subscription.close()
        if writer is not None:
            writer.close()
    if writer is None:
        raise FacecastError(f"{args.url}: the live item ended before a segment arrived")
    say(f"wrote {args.output}  ({frames} frames from {segments} segments; "
        f"{subscription.skipped} segments skipped by the server)")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``fetch`` subcommand."""
    p = sub.add_parser("fetch", help="fetch a stream adapted to a device from a server",
                       description="Fetch an item from a facecast adaptation server (facecast "
                       "serve), adapted to a device profile or to a UED file.")
    p.add_argument("url", metavar="URL", help="the item's address, such as "
                   "http://127.0.0.1:8080/items/NAME")
    p.add_argument("--context", required=True, metavar="CONTEXT",
                   help="a device profile name or the path of a UED file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fba")
    p.add_argument("--face", metavar="OUT.fdp", help="for a Digital Item: also write its face, "
                   "cut to the mesh level of the same decision")
    p.add_argument("--loa", help="level of articulation: LEVEL or REGION=LEVEL,...")
    p.add_argument("--fps", help="the frame rate, full or half (the stream's or half of it), "
                   "or in frames/s such as 12.5")
    p.add_argument("--live", action="store_true",
                   help="subscribe to a live item (URL .../live/NAME or .../items/NAME) and "
                   "write its frames as they arrive, a valid .fba whenever it stops")
    p.add_argument("--timeout", type=float, default=30.0, metavar="SECONDS",
                   help="give up after this long (default 30)")
    add_quiet(p)
    p.set_defaults(func=run)
