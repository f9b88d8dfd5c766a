"""The README's screenshot of the browser player (docs/images/player.png), made with the
shipped code: a content root holding the demo as a Digital Item (the default face as a
scalable .fdp of three levels and the demo clip as a scalable FAP stream, packaged as
`facecast package` does), served by facecast.web's app on the loopback, the player page
opened in headless Chromium with a profile picked, paused at a moment of the clip. Nothing is
retouched but the PNG's colours, cut to 6 bits a channel when the file would exceed 200 KB.

It also prints, per device profile, what the page gets: the decision (mesh level, triangles,
frame rate), what it plays and the size and first-request time of the glTF or SVG.

Usage: python tools/player_screenshot.py [--out docs/images/player.png] [--profile pc]
                                         [--at SECONDS] [--triangles N]
Needs Debian's chromium and the server extra (aiohttp).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import cv2
import numpy as np

from facecast.adaptation.context import PROFILES
from facecast.cli import main as facecast_main
from facecast.web.app import make_app
from facecast.web.browser import Chromium, find_chromium

LIMIT = 200_000  # bytes of the PNG


def content_root(folder: Path, triangles: int) -> None:
    """The demo as the Digital Item 'demo' in folder (face, animation, gBSDs, AQoS)."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.fdp import fdp_gbsd, write_fdp
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.geometry.lod import scalable_face
    from facecast.model.default_face import default_face
    from facecast.model.demo_animation import demo_animation

    data, units = write_fdp(scalable_face(default_face(triangles),
                                          [triangles // 10, triangles * 2 // 5, triangles]))
    (folder / "face.fdp").write_bytes(data)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    (folder / "face.aqos.xml").write_bytes(aqos_to_xml(mesh_aqos(data)))
    anim = demo_animation()
    data, units = encode_scalable(anim, segment_frames=anim.n_frames + anim.n_frames % 2)
    (folder / "anim.fba").write_bytes(data)
    (folder / "anim.gbsd.xml").write_bytes(gbsd_bytes(units, bitstream_uri="anim.fba"))
    (folder / "anim.aqos.xml").write_bytes(aqos_to_xml(compute_aqos(data)))
    if facecast_main(["package", str(folder / "face.fdp"), str(folder / "anim.fba"), "-o",
                      str(folder / "demo.didl.xml"), "-q"]) != 0:
        raise SystemExit("facecast package failed")


class Server:
    """facecast.web's app on 127.0.0.1 (any free port) in a thread of its own."""

    def __init__(self, root: Path) -> None:
        from aiohttp import web

        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        app = make_app(root, timeout=600.0)

        async def start():
            runner = web.AppRunner(app, handle_signals=False)
            await runner.setup()
            await web.TCPSite(runner, "127.0.0.1", 0).start()
            return runner

        self.runner = asyncio.run_coroutine_threadsafe(start(), self.loop).result(120)
        self.url = f"http://127.0.0.1:{self.runner.addresses[0][1]}"

    def close(self) -> None:
        asyncio.run_coroutine_threadsafe(self.runner.cleanup(), self.loop).result(120)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(120)


def fetch(url: str) -> tuple[bytes, float]:
    t0 = time.perf_counter()
    with urllib.request.urlopen(url, timeout=600) as r:
        return r.read(), time.perf_counter() - t0


def figures(url: str) -> None:
    """What the page gets for each profile, printed as a table."""
    print(f"{'profile':10} {'plays':5} {'mesh level':>10} {'triangles':>9} {'fps':>5} "
          f"{'decision s':>10} {'file':>10} {'first s':>8} {'again s':>8}")
    for profile in PROFILES:
        body, t_decision = fetch(f"{url}/items/demo/decision?profile={profile}")
        d = json.loads(body)
        kind = d["player"]
        data, first = fetch(f"{url}/items/demo/{kind}?profile={profile}")
        _, again = fetch(f"{url}/items/demo/{kind}?profile={profile}")
        chosen = d["decision"]
        print(f"{profile:10} {kind:5} {chosen.get('mesh_level', '-'):>10} "
              f"{chosen.get('triangles', '-'):>9} {chosen['fps']:>5} {t_decision:10.2f} "
              f"{len(data) / 1000:8,.0f}kB {first:8.2f} {again:8.3f}")


def small_png(picture: np.ndarray, limit: int = LIMIT) -> bytes:
    """PNG bytes of an RGB picture, its colours cut to 6 then 5 bits if it exceeds limit."""
    bgr = np.ascontiguousarray(picture[:, :, ::-1])
    for bits in (8, 6, 5):
        step = 1 << (8 - bits)
        cut = bgr if bits == 8 else (bgr // step) * step + step // 2
        ok, png = cv2.imencode(".png", cut, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        if ok and len(png) <= limit:
            return png.tobytes()
    return png.tobytes()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/images/player.png")
    parser.add_argument("--profile", default="pc", choices=PROFILES)
    parser.add_argument("--at", type=float, default=2.6, metavar="SECONDS",
                        help="the moment of the clip shown (default 2.6: jaw open, brows up)")
    parser.add_argument("--triangles", type=int, default=4000)
    args = parser.parse_args(argv)
    if find_chromium() is None:
        print("player_screenshot: Chromium is absent (apt-get install chromium)",
              file=sys.stderr)
        return 2
    from facecast.fileio import write_bytes_atomic

    with tempfile.TemporaryDirectory(prefix="facecast-player-") as tmp:
        root = Path(tmp)
        content_root(root, args.triangles)
        server = Server(root)
        try:
            figures(server.url)
            with Chromium(width=1000, height=670, timeout=600) as browser:
                browser.open(f"{server.url}/player?item=demo&profile={args.profile}"
                             f"&t={args.at}")
                state = browser.evaluate("facecastPlayer.ready()", timeout=600)
                if state["status"] != "playing":
                    print(f"player_screenshot: the page says {state['error']}",
                          file=sys.stderr)
                    return 1
                browser.evaluate(f"facecastPlayer.seek({args.at})")
                shot = browser.screenshot()
        finally:
            server.close()
    picture = cv2.imdecode(np.frombuffer(shot, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    png = small_png(picture)
    write_bytes_atomic(Path(args.out), png)
    print(f"wrote {args.out} ({len(png) / 1000:.0f} kB, {picture.shape[1]}x"
          f"{picture.shape[0]}, {args.profile} at {args.at:g} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
