"""Checks that a change keeps facecast's outputs byte for byte: the demo and the own vectors.

    python tools/check_outputs.py snapshot DIR     # run the demo and make the vectors into DIR
    python tools/check_outputs.py compare DIR1 DIR2

Videos are compared by their decoded frames: the WebM muxer writes a fresh segment id each run.
``snapshot`` runs ``python -m facecast demo`` and ``tools/make_vectors.py --out`` from the checkout
this script sits in, and writes DIR/manifest.txt (SHA-256 and size of every file). ``compare``
prints the files that differ, are missing or are new, and exits 1 if any. Take a snapshot on the
commit before a refactoring and one after it.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def video_digest(path: Path) -> str:
    """SHA-256 of a video's decoded frames, and their count."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    digest, count = hashlib.sha256(), 0
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        digest.update(frame.tobytes())
        count += 1
    capture.release()
    return f"{digest.hexdigest()} {count}f"


def manifest(folder: Path) -> dict[str, str]:
    """SHA-256 and size of every file below a folder (decoded frames for videos), by path."""
    out = {}
    for path in sorted(p for p in folder.rglob("*") if p.is_file() and p.name != "manifest.txt"):
        if path.suffix in (".mp4", ".webm"):
            entry = video_digest(path)
        else:
            data = path.read_bytes()
            entry = f"{hashlib.sha256(data).hexdigest()} {len(data)}"
        out[path.relative_to(folder).as_posix()] = entry
    return out


def snapshot(folder: Path) -> None:
    """Write the demo and the vectors into a folder, with its manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    run = dict(cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    subprocess.run([sys.executable, "-m", "facecast", "demo", "--out", str(folder / "demo")], **run)
    subprocess.run([sys.executable, str(ROOT / "tools" / "make_vectors.py"), "--out",
                    str(folder / "vectors")], **run)
    lines = [f"{name} {entry}" for name, entry in manifest(folder).items()]
    (folder / "manifest.txt").write_text("\n".join(lines) + "\n")
    print(f"{len(lines)} files in {folder}")


def read_manifest(folder: Path) -> dict[str, str]:
    """A snapshot's manifest as written by snapshot()."""
    rows = (line.split(" ", 1) for line in (folder / "manifest.txt").read_text().splitlines())
    return {name: entry for name, entry in rows}


def compare(a: Path, b: Path) -> int:
    """Print the differences between two snapshots; 1 if there are any."""
    old, new = read_manifest(a), read_manifest(b)
    bad = 0
    for name in sorted(old.keys() | new.keys()):
        if name not in new:
            print(f"missing  {name}")
        elif name not in old:
            print(f"new      {name}")
        elif old[name] != new[name]:
            print(f"differs  {name}  ({old[name].split()[1]} -> {new[name].split()[1]})")
        else:
            continue
        bad += 1
    both = old.keys() & new.keys()
    same = sum(1 for n in both if old[n] == new[n])
    print(f"{same} files identical, {bad} differ, missing or new")
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("snapshot").add_argument("folder", type=Path)
    p = sub.add_parser("compare")
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    args = parser.parse_args()
    if args.what == "snapshot":
        snapshot(args.folder)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
