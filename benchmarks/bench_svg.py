"""Prints the animated SVG exporter's figures on the default face at about 500 triangles and
the demo animation (5 s at 25 fps).

Target (issue 6): the optimised SVG at most 25 % of the raw one (the chapter's face, 484
polygons over 8.28 s: raw 5,684 KB, optimised 4,798 KB = 84 %, generated in 8 s; its
Gouraud still 610 KB in 3 s). Printed: the size per second of animation, raw and optimised,
and what each optimisation brings; the generation time; the Gouraud still; and the playback
frame rate of both SVGs in headless Chromium (requestAnimationFrame counted for a few
seconds while the SMIL animation runs; skipped, saying so, when Chromium is absent).
Run: python benchmarks/bench_svg.py [--triangles 500] [--size 640x480] [--seconds 4]
(numba compiles its kernels on the first run).
"""

from __future__ import annotations

import argparse
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

from timing import best_of

from facecast.animation.fat import build_fat
from facecast.model.default_face import default_face
from facecast.model.demo_animation import demo_animation
from facecast.player.size import parse_size
from facecast.player.svg import (
    animated_from_extraction,
    gouraud_from_extraction,
    optimised_svg,
    raw_svg,
)
from facecast.player.svg_extract import extract

TARGET = 0.25
CHAPTER = {"raw_kb": 5684, "optimised_kb": 4798, "seconds": 8.28, "polygons": 484,
           "generation_s": 8.0, "gouraud_kb": 610, "gouraud_s": 3.0}


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def playback_fps(browser: str, svg_text: str, size: tuple[int, int], seconds: float,
                 uncapped: bool) -> tuple[float, float, float] | None:
    """(frames per second, 95th percentile frame interval in ms, SVG seconds played per wall
    second) of an animated SVG playing in a headless Chromium page, or None on a timeout."""
    w, h = size
    page_text = (
        "<!DOCTYPE html><html><head><style>html,body{margin:0;overflow:hidden}</style></head>"
        f"<body>{svg_text[svg_text.index('<svg'):]}<script>"
        "const svg=document.querySelector('svg');let n=0,t0=0,s0=0,last=0;const gaps=[];"
        "function tick(t){if(!t0){t0=t;s0=svg.getCurrentTime();}else{gaps.push(t-last);}"
        f"last=t;n++;if(t-t0<{seconds * 1000:.0f}){{requestAnimationFrame(tick);return;}}"
        "gaps.sort((a,b)=>a-b);const p95=gaps[Math.floor(0.95*(gaps.length-1))];"
        "console.log('FACECAST_FPS '+((n-1)*1000/(t-t0)).toFixed(2)+' '+p95.toFixed(2)+' '+"
        "((svg.getCurrentTime()-s0)*1000/(t-t0)).toFixed(3));}"
        "window.addEventListener('load',()=>setTimeout(()=>requestAnimationFrame(tick),1000));"
        "</script></body></html>")
    # Chromium's helper processes may still write to the profile as it closes
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as tmp:
        page = Path(tmp) / "play.html"
        page.write_text(page_text, encoding="utf-8")
        args = [browser, "--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars",
                "--enable-logging=stderr", "--v=0", f"--window-size={w},{h}",
                f"--user-data-dir={tmp}/profile"]
        if uncapped:
            args += ["--disable-gpu-vsync", "--disable-frame-rate-limit"]
        proc = subprocess.Popen([*args, page.as_uri()], stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)
        lines: queue.Queue[str] = queue.Queue()
        reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stderr],
                                  daemon=True)
        reader.start()
        deadline = time.monotonic() + seconds + 60
        found = None
        try:
            while time.monotonic() < deadline and found is None:
                try:
                    line = lines.get(timeout=1.0)
                except queue.Empty:
                    if proc.poll() is not None:
                        break
                    continue
                if "FACECAST_FPS" in line:
                    tail = line.split("FACECAST_FPS", 1)[1].split('"')[0].split()
                    found = tuple(float(x) for x in tail[:3])
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--triangles", type=int, default=500)
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--seconds", type=float, default=4.0,
                        help="how long to measure playback in Chromium")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    size = parse_size(args.size, "--size")
    face, _ = build_fat(default_face(args.triangles))
    seq = demo_animation()
    extract(face, seq, size)  # compile the kernels
    result = animated_from_extraction(extract(face, seq, size))
    ext = result.extraction
    t_extract = best_of(lambda: extract(face, seq, size), args.repeat)
    t_generate = best_of(lambda: optimised_svg(ext), args.repeat)
    t_raw = best_of(lambda: raw_svg(ext), args.repeat)
    d = ext.duration
    n_mesh = sum(m.n_faces for m in face.meshes.values())

    def kb(n: int) -> str:
        return f"{n / 1000:9,.1f} KB  {n / 1000 / d:8,.1f} KB/s"

    print(f"default_face({args.triangles}): {n_mesh} triangles ({ext.n_triangles} with the "
          f"renderer's eye sockets), demo animation {ext.n_frames} frames at {ext.fps:g} fps "
          f"= {d:.2f} s, {size[0]}x{size[1]}, frontal view")
    print(f"  {result.n_shown} triangles shown in some frame, drawn by {result.n_paths} paths "
          f"({result.n_paths - result.n_shown} copies where the depth order reverses)")
    raw_b, opt_b = result.raw_bytes, result.optimised_bytes
    ratio = opt_b / raw_b
    verdict = "ok" if ratio <= TARGET else "MISSED"
    print(f"  raw SVG       {kb(raw_b)}   (every frame of every path, 1/100 pixel)")
    print(f"  optimised SVG {kb(opt_b)}   = {100 * ratio:.1f} % of raw "
          f"(target <= {100 * TARGET:.0f} %: {verdict}; chapter "
          f"{100 * CHAPTER['optimised_kb'] / CHAPTER['raw_kb']:.0f} %)")
    ch_rate = CHAPTER["raw_kb"] / CHAPTER["seconds"]
    print(f"  chapter's face ({CHAPTER['polygons']} polygons): raw {ch_rate:,.1f} KB/s, "
          f"optimised {CHAPTER['optimised_kb'] / CHAPTER['seconds']:,.1f} KB/s")
    print("  what each step brings (bytes, % of raw):")
    steps = [
        ("raw, only the paths ever shown", raw_svg(ext, shown_only=True)),
        ("  ... at 1/10 pixel", raw_svg(ext, shown_only=True, precision=1)),
        ("optimised, tolerance 0 (exactly static or linear runs)",
         optimised_svg(ext, tolerance=0.0, colour_tolerance=0.0)),
        ("optimised, 0.1 px / 1 level key frames (default)", result.text),
    ]
    for label, text in steps:
        n = len(text.encode())
        print(f"    {label:<50s} {n / 1000:9,.1f} KB  {100 * n / raw_b:5.1f} %")
    print(f"  generation: extraction {t_extract:.2f} s (deform, light, project, cull, order), "
          f"optimised SVG {t_generate:.2f} s, raw SVG {t_raw:.2f} s; total "
          f"{t_extract + t_generate:.2f} s (chapter {CHAPTER['generation_s']:g} s)")
    one = extract(face, seq[55], size)
    t_gouraud = best_of(lambda: gouraud_from_extraction(one, 0), args.repeat)
    still = gouraud_from_extraction(one, 0)
    print(f"  Gouraud still (frame 55): {len(still.encode()) / 1000:,.1f} KB, "
          f"{int(one.visible[0].sum())} triangles, {t_gouraud:.2f} s "
          f"(chapter {CHAPTER['gouraud_kb']} KB, {CHAPTER['gouraud_s']:g} s)")
    browser = chromium()
    if browser is None:
        print("  playback: skipped, Chromium is absent (apt-get install chromium)")
        return
    print(f"  playback in headless Chromium ({browser}, software rendering), "
          f"{args.seconds:g} s each:")
    for label, text in (("optimised", result.text), ("raw", result.raw_text)):
        for uncapped in (False, True):
            got = playback_fps(browser, text, size, args.seconds, uncapped)
            mode = "uncapped" if uncapped else "vsync 60 Hz"
            if got is None:
                print(f"    {label:<9s} {mode:<11s} no result (timeout)")
                continue
            fps, p95, speed = got
            print(f"    {label:<9s} {mode:<11s} {fps:6.1f} fps, 95 % of frames within "
                  f"{p95:5.1f} ms, animation clock {speed:.2f} x real time")


if __name__ == "__main__":
    main()
