"""Prints the speed of ``facecast say``'s synthesis: text in, FAPs out (the text's phonemes and
their timing, speech, one expression, eyes and head, mixed into one FapSequence), as times
real time (seconds of animation made per second of wall-clock time), without audio (phonemes
from the text, not espeak-ng).

Target (issue 13): at least 500x real time. Run: python benchmarks/bench_synthesis_say.py

The warm figures leave out what a process does once: importing facecast and numpy and reading
the CMU pronouncing dictionary (a warm-up sentence is said first). The cold figure is that
first call too, in a fresh Python process: import, dictionary and the passage. The CPU figure
is the same call's CPU time in this process (on a shared machine the wall clock also counts
the time other work held the cores). Writing the FAPs to a file (.fap text or bitstream) is
the codec's, not timed here.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from facecast.synthesis.talk import talking_face  # noqa: E402
from facecast.synthesis.text_phonemes import text_phonemes  # noqa: E402

TEXT = ("The north wind and the sun were disputing which was the stronger, when a traveler "
        "came along wrapped in a warm cloak. They agreed that the one who first succeeded in "
        "making the traveler take his cloak off should be considered stronger than the "
        "other. Then the north wind blew as hard as he could, but the more he blew the more "
        "closely did the traveler fold his cloak around him; and at last the north wind gave "
        "up the attempt. Then the sun shined out warmly, and immediately the traveler took "
        "off his cloak. And so the north wind was obliged to confess that the sun was the "
        "stronger of the two.")
EMOTIONS = "joy:0.5@1-6"
REPEAT = 7

#: Run in a fresh process: import, the first call (dictionary load included), its seconds.
COLD = f"""
import sys, time
t0 = time.perf_counter()
sys.path.insert(0, {str(ROOT)!r})
from facecast.synthesis.talk import talking_face
talk = talking_face({TEXT!r}, emotions={EMOTIONS!r}, seed=1)
print(time.perf_counter() - t0, talk.sequence.duration)
"""


def timed(fn, repeat: int) -> tuple[float, float]:
    """The shortest wall-clock and the shortest CPU time, in seconds, of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def main() -> None:
    talking_face("Warm up.", emotions="joy:0.5@0", seed=1)  # imports, dictionary: once
    seconds = talking_face(TEXT, emotions=EMOTIONS, seed=1).sequence.duration
    for label, fps in (("25 fps", 25.0), ("60 fps", 60.0)):
        wall, cpu = timed(lambda fps=fps: talking_face(TEXT, fps=fps, emotions=EMOTIONS,
                                                       seed=1), REPEAT)
        print(f"say, {seconds:.1f} s of speech + joy + eyes + head at {label}: {wall * 1000:.0f}"
              f" ms = {seconds / wall:,.0f}x real time (target >= 500x); CPU {cpu * 1000:.0f} ms"
              f" = {seconds / cpu:,.0f}x")
    wall, _ = timed(lambda: text_phonemes(TEXT), REPEAT)
    print(f"  of which text to phonemes: {wall * 1000:.1f} ms")
    done = subprocess.run([sys.executable, "-c", COLD], capture_output=True, text=True,
                          check=True)
    cold, length = (float(v) for v in done.stdout.split())
    print(f"cold, in a fresh process (import, CMU dictionary, then the passage at 25 fps): "
          f"{cold:.2f} s = {length / cold:,.0f}x real time")


if __name__ == "__main__":
    main()
