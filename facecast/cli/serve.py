"""``facecast serve``: the items of a folder over HTTP, adapted to each client's context."""

from __future__ import annotations

import argparse
import logging
import re

from facecast.cli.common import face_with_tables
from facecast.errors import FacecastError

_SIZE = re.compile(r"([0-9]+)\s*([kmgt]?)i?b?", re.IGNORECASE)
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def cache_size(text: str) -> int:
    """--cache-size: a number of bytes, optionally with K, M, G or T (powers of 1024)."""
    found = _SIZE.fullmatch(text.strip())
    if not found or int(found.group(1)) <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive number of bytes, such as "
                                         "1000000000 or 512M")
    return int(found.group(1)) * _UNITS[found.group(2).lower()]


def run(args: argparse.Namespace) -> int:
    """Serve the items of a folder, adapted to each client's context."""
    if not 0 <= args.port <= 65535:
        raise FacecastError(f"--port {args.port}: use 0..65535")
    for option, value in (("--workers", args.workers), ("--threads", args.threads)):
        if value < 1:
            raise FacecastError(f"{option} {value}: use 1 or more")
    if not 0 < args.header_timeout < float("inf"):
        raise FacecastError(f"--header-timeout {args.header_timeout:g}: give a positive number "
                            "of seconds")
    if args.cache_items < 0:
        raise FacecastError(f"--cache-items {args.cache_items}: use 0 or more")
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    face = face_with_tables(args.face) if args.face else None
    limits = {"max_body": args.max_body, "timeout": args.timeout,
              "cache_items": args.cache_items, "threads": args.threads,
              "cache_dir": args.cache_dir, "cache_size": args.cache_size}
    if args.workers == 1:
        from facecast.web.app import serve

        def ready(url: str) -> None:
            print(f"facecast: serving on {url}  (Ctrl-C to stop)", flush=True)

        serve(args.root, host=args.host, port=args.port, on_ready=ready, face=face,
              header_timeout=args.header_timeout, **limits)
    else:
        from facecast.web.workers import serve_workers

        def ready(url: str) -> None:
            print(f"facecast: serving on {url}  ({args.workers} worker processes; Ctrl-C to "
                  "stop)", flush=True)

        serve_workers(args.root, host=args.host, port=args.port, workers=args.workers,
                      on_ready=ready, face=face, header_timeout=args.header_timeout, **limits)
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
    p.add_argument("--header-timeout", type=float, default=30.0, metavar="SECONDS",
                   help="close a connection that has not sent a complete request header for "
                   "this long: an idle keep-alive one or a client dribbling its header "
                   "(default 30)")
    p.add_argument("--cache-items", type=int, default=64, metavar="N",
                   help="adapted variants kept in memory by each process (default 64; 0: none)")
    p.add_argument("--cache-dir", metavar="DIR", help="keep adapted variants on disk in DIR, "
                   "shared by every process and machine given the same DIR (default: memory "
                   "only with one worker; a temporary folder the workers share with several)")
    p.add_argument("--cache-size", type=cache_size, default=1 << 30, metavar="BYTES",
                   help="the most the disk cache holds, least recently used out (default 1G; "
                   "K, M, G suffixes are powers of 1024)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="worker processes on the one port (gunicorn; default 1)")
    p.add_argument("--threads", type=int, default=2, metavar="N",
                   help="adaptation threads in each process (default 2)")
    p.add_argument("--face", metavar="FACE", help="the face the player shows FAP-stream items "
                   "on (a face definition or .fdp; default: the built-in face at 2,000 "
                   "triangles); Digital Items bring their own")
    p.set_defaults(func=run)
