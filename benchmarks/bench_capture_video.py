"""Prints how well video capture recovers a known animation, and how fast it tracks.

The built-in face plays the capture truth (tests/test_capture_loop.py: jaw, lip corners,
blinks, brows, head roll; the nod and turn left out, as a frontal video cannot measure them)
with a gaze added (eyeball yaw 23/24 and pitch 25/26, as tests/test_capture_video_pupils.py),
rendered by the 3D player at 640x480, 60 fps, 300 frames, to an H.264 video, plain and with
green dots at the feature points of the default dot layout; both are captured back.
Printed: the correlation per FAP and the RMSE (FAPU, and as a share of the FAP's peak);
targets: dots >= 0.95 per FAP, marker-less >= 0.8 for the jaw, lip corners, eyelids,
brows and eyeballs (dots do not see the eyeballs); then the tracking speed (frames per
second, decoding included; target >= 30), by the clock and per CPU second (the figure a
loaded machine does not distort). Last, the dot video again with its rigid (stab) dots
popped and slid and two dots left out for a while (tests/test_capture_video_dots.py): the
hiccups, slides and gaps found against those injected, and the RMSE per FAP (share of its
peak) with --hiccups/--slides fix and off.
Run: python benchmarks/bench_capture_video.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from facecast.capture.video.capture import capture_video  # noqa: E402
from facecast.capture.video.dots import DEFAULT_LAYOUT  # noqa: E402
from facecast.capture.video.source import open_video  # noqa: E402
from facecast.model.fap_sequence import FapSequence  # noqa: E402
from facecast.player.video import write_video  # noqa: E402
from tests.test_capture_video import VIDEO_TRUTH, render_truth, video_truth  # noqa: E402
from tests.test_capture_video_dots import V_GAPS, V_HICCUP, V_SLIDES, render_spoilt  # noqa: E402

SIZE = (640, 480)
EYEBALLS = (23, 24, 25, 26)
TARGETS = {"markerless": (0.8, (3, 6, 7, 12, 13, 19, 20, 31, 32, 35, 36, *EYEBALLS)),
           "dots": (0.95, VIDEO_TRUTH)}
PRINTED = {"markerless": tuple(sorted(VIDEO_TRUTH + EYEBALLS)), "dots": VIDEO_TRUTH}


def gaze_truth() -> FapSequence:
    """The video truth (60 fps) with a parallel gaze: yaw 0.22 rad, pitch 0.14 rad sweeps."""
    seq = video_truth(step=1)
    t = np.arange(seq.n_frames) / seq.fps
    ramp = np.clip((t - 0.5) / 0.3, 0, 1)
    v = seq.values.copy()
    v[:, [22, 23]] = (22000 * np.sin(2 * np.pi * t / 2.0) * ramp)[:, None]
    v[:, [24, 25]] = (14000 * np.sin(2 * np.pi * t / 1.4 + 1.0) * ramp)[:, None]
    return FapSequence(v, fps=seq.fps, name="video truth with gaze")


def main() -> None:
    truth = gaze_truth()
    with tempfile.TemporaryDirectory() as tmp:
        paths = {"markerless": Path(tmp) / "plain.mp4", "dots": Path(tmp) / "dots.mp4"}
        write_video(render_truth(truth, SIZE), paths["markerless"], truth.fps)
        write_video(render_truth(truth, SIZE, DEFAULT_LAYOUT.all), paths["dots"], truth.fps)
        for mode, path in paths.items():
            start, cpu = time.perf_counter(), time.process_time()
            got = capture_video(open_video(path), markers=mode == "dots")
            seconds = time.perf_counter() - start
            cpu = time.process_time() - cpu
            seq = got.sequence
            floor, targeted = TARGETS[mode]
            print(f"\n{mode}: {seq.n_frames} frames {SIZE[0]}x{SIZE[1]}, "
                  f"{seq.n_frames / seconds:.1f} frames/s tracked (target >= 30; "
                  f"{seq.n_frames / cpu:.1f} per CPU second, all threads), "
                  f"{int(got.lost.sum())} frames lost")
            print(f"  {'FAP':>4} {'present':>8} {'corr':>7} {'RMSE':>8} {'/peak':>7}  target")
            for f in PRINTED[mode]:
                ok = seq.mask[:, f - 1]
                a, b = truth.values[ok, f - 1], seq.values[ok, f - 1]
                corr = np.corrcoef(a, b)[0, 1] if ok.sum() > 2 else float("nan")
                rmse = np.sqrt(np.mean((a - b) ** 2)) if ok.any() else float("nan")
                peak = np.abs(truth.values[:, f - 1]).max()
                mark = (("met" if corr >= floor else "MISSED") + f" (>= {floor})"
                        if f in targeted else "")
                print(f"  {f:>4} {int(ok.sum()):>8} {corr:>7.3f} {rmse:>8.1f} "
                      f"{rmse / peak:>7.1%}  {mark}")

        spoilt(truth, Path(tmp) / "spoilt.mp4")


def rmse_share(truth, seq) -> np.ndarray:
    """RMSE per VIDEO_TRUTH FAP over the frames it is present, as a share of its peak."""
    out = []
    for f in VIDEO_TRUTH:
        ok = seq.mask[:, f - 1]
        d = seq.values[ok, f - 1] - truth.values[ok, f - 1]
        out.append(np.sqrt(np.mean(d ** 2)) / np.abs(truth.values[:, f - 1]).max())
    return np.array(out)


def spoilt(truth, path: Path) -> None:
    """The dot video with its stab dots spoilt: what is found, and fix against off."""
    from facecast.capture.video.detect2d import summary_lines

    write_video(render_spoilt(truth, SIZE), path, truth.fps)
    print(f"\nspoilt dots: injected a hiccup in frames {V_HICCUP[0]}..{V_HICCUP[1]}, "
          + ", ".join(f"{k} in {a}..{b}" for k, a, b, _ in V_SLIDES) + ", gaps "
          + ", ".join(f"{fp} {a}..{b}" for fp, a, b in V_GAPS))
    shares = {}
    for mode in ("fix", "off"):
        got = capture_video(open_video(path), markers=True, hiccups=mode, slides=mode)
        shares[mode] = rmse_share(truth, got.sequence)
        if mode == "fix":
            for line in summary_lines(got.events, got.gaps, got.fapu.ES * 1024, mode, mode):
                print("  " + line)
    print(f"  {'FAP':>4} {'fix':>7} {'off':>7}   RMSE / peak")
    for k, f in enumerate(VIDEO_TRUTH):
        print(f"  {f:>4} {shares['fix'][k]:>7.1%} {shares['off'][k]:>7.1%}")
    print(f"  mean {shares['fix'].mean():>7.1%} {shares['off'].mean():>7.1%}")


if __name__ == "__main__":
    main()
