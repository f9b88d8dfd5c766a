"""``facecast serve``: the items of a folder over HTTP, adapted to each client's context."""

from __future__ import annotations

import argparse
import logging

from facecast.cli.common import face_with_tables
from facecast.errors import FacecastError


def _ready(url: str) -> None:
    print(f"facecast: serving on {url}  (Ctrl-C to stop)", flush=True)


def run(args: argparse.Namespace) -> int:
    """Serve the items of a folder, adapted to each client's context."""
    from facecast.web.app import serve

    if not 0 <= args.port <= 65535:
        raise FacecastError(f"--port {args.port}: use 0..65535")
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    face = face_with_tables(args.face) if args.face else None
    serve(args.root, host=args.host, port=args.port, on_ready=_ready, face=face,
          max_body=args.max_body, timeout=args.timeout, cache_items=args.cache_items,
          workers=args.workers)
    print("facecast: server stopped", flush=True)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand."""
    p = sub.add_parser("serve", help="serve content items adapted to each client (HTTP)",
                       description="Serve the scalable streams of a folder (NAME.fba, "
                       "NAME.gbsd.xml, optional NAME.aqos.xml) over HTTP, adapted by the "
                       "MPEG-21 DIA engine to each client's device profile or UED; /player is "
                       "a browser player of them (glTF with three.js, or animated SVG).")
    p.add_argument("--root", required=True, metavar="DIR", help="the content folder")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default "
                   "127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; 0: any free)")
    p.add_argument("--max-body", type=int, default=256 * 1024, metavar="BYTES",
                   help="largest UED body accepted (default 262144)")
    p.add_argument("--timeout", type=float, default=20.0, metavar="SECONDS",
                   help="longest a request may take before 503 (default 20)")
    p.add_argument("--cache-items", type=int, default=64, metavar="N",
                   help="adapted variants kept in memory (default 64; 0: none)")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="adaptation threads (default 2)")
    p.add_argument("--face", metavar="FACE", help="the face the player shows FAP-stream items "
                   "on (a face definition or .fdp; default: the built-in face at 2,000 "
                   "triangles); Digital Items bring their own")
    p.set_defaults(func=run)
