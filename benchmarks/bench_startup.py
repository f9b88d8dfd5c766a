"""Prints what a user waits for at the command line: `facecast info` on a small .fba, and the
first and the warm `facecast svg`, each in a fresh interpreter (as a user runs them).

Issue 11 measured 1.1 s for `info` on a 1 KB .fba and 11 s for the first `svg`. Printed:
- `python -c pass` and `python -c "import numpy, numba"`, the floor any kernel-using command
  pays, and the heavy libraries `info X.fba` loads;
- `info` on a small .fba (best of --repeat, warm numba cache), and with a cold cache;
- `svg` on a small face (--triangles) and a short clip (--seconds), first with a cold numba
  cache (a fresh NUMBA_CACHE_DIR: every kernel compiles, the note "compiling (first run only)"
  shows) and then warm (the same folder: kernels load from the cache).
Run: python benchmarks/bench_startup.py [--repeat 5] [--triangles 1000] [--seconds 1]
[--repo CHECKOUT]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The checkout whose command is timed (--repo times another, e.g. an older commit's tree).
REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "scipy", "numba", "lxml", "cv2", "av", "aiohttp", "pygame", "bitstring")


def run(argv: list[str], cache: Path | None, cwd: Path, repo: Path = REPO) -> tuple[float, str]:
    """Wall-clock seconds of one command in a fresh interpreter, and its standard error."""
    env = dict(os.environ, PYTHONPATH=str(repo))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env,
                          cwd=cwd, check=True)
    return time.perf_counter() - t0, done.stderr


def best(argv: list[str], cache: Path | None, cwd: Path, repeat: int, repo: Path = REPO) -> float:
    """The shortest of ``repeat`` runs."""
    return min(run(argv, cache, cwd, repo)[0] for _ in range(repeat))


def loaded_libraries(argv: list[str], cache: Path, cwd: Path, repo: Path = REPO) -> list[str]:
    """The heavy libraries a command imports."""
    code = ("import runpy, sys, io, contextlib\n"
            f"sys.argv = ['facecast', *{argv!r}]\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        runpy.run_module('facecast', run_name='__main__')\n"
            "    except SystemExit:\n        pass\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    env = dict(os.environ, PYTHONPATH=str(repo), NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=cwd, check=True).stdout
    return out.split()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--triangles", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repo", type=Path, default=REPO, help="the checkout to time")
    args = ap.parse_args()
    repo = args.repo.resolve()

    from facecast.animation.fat import build_fat
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.codec.fba import write_fba
    from facecast.model.default_face import default_face
    from facecast.model.demo_animation import demo_animation

    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        work = Path(tmp)
        clip = demo_animation(seconds=args.seconds)
        write_fap(clip, work / "anim.fap")
        write_fba(demo_animation(seconds=1.0), work / "small.fba")
        face, _ = build_fat(default_face(triangles=args.triangles))
        write_face(face, work / "face.xml")
        size = (work / "small.fba").stat().st_size
        warm_cache = work / "cache-warm"
        run(["-m", "facecast", "info", "small.fba"], warm_cache, work, repo)  # fill the cache

        def row(label: str, seconds: float, extra: str = "") -> None:
            print(f"{label:<52} {seconds:6.2f} s  {extra}".rstrip())

        def with_note(stderr: str) -> str:
            return "(said 'compiling')" if "compiling" in stderr else "(no note)"

        row("python -c pass", best(["-c", "pass"], None, work, args.repeat))
        row("python -c 'import numpy, numba'",
            best(["-c", "import numpy, numba"], None, work, args.repeat))
        info = ["-m", "facecast", "info", "small.fba"]
        loads = " ".join(loaded_libraries(info[2:], warm_cache, work, repo))
        row(f"info on a {size} B .fba, warm cache (best of {args.repeat})",
            best(info, warm_cache, work, args.repeat, repo), f"(loads {loads})")
        seconds, said = run(info, work / "cache-info-cold", work, repo)
        row(f"info on a {size} B .fba, cold cache", seconds, with_note(said))

        svg = ["-m", "facecast", "svg", "anim.fap", "--face", "face.xml", "-o", "out.svg"]
        what = f"svg, {args.triangles} triangles, {args.seconds:g} s clip"
        cache = work / "cache-svg"
        seconds, said = run(svg, cache, work, repo)
        row(f"{what}, first (cold cache)", seconds, with_note(said))
        seconds, said = run(svg, cache, work, repo)
        row(f"{what}, warm cache", seconds, with_note(said))

if __name__ == "__main__":
    main()
