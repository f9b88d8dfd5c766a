"""``facecast fetch``: a stream adapted to a device profile or UED, from an adaptation server."""

from __future__ import annotations

import argparse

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
    p.add_argument("--timeout", type=float, default=30.0, metavar="SECONDS",
                   help="give up after this long (default 30)")
    add_quiet(p)
    p.set_defaults(func=run)
