"""``facecast capture video``: a video file or a camera to a .fap file (OpenCV only)."""

from __future__ import annotations

import argparse

from facecast.cli.common import add_quiet, check_outputs, input_source, output
from facecast.errors import OptionError

DESCRIPTION = (
    "Track a face in a video (or a camera) and turn its motion into FAPs, with OpenCV only "
    "(no model download). THE PERFORMER MUST START NEUTRAL, facing the camera: the first "
    "frame finds the face (the OpenCV wheel's Haar cascade), sets up the features and "
    "measures the FAPU every FAP is normalised by. Marker-less: the mouth's edge profile "
    "along the nose-to-chin line, lip corners, eyelids, eyeballs (FAP 23-26) and brows, "
    "head roll; with --markers, "
    "painted green dots on the feature points of a dot layout. Head yaw and pitch are not "
    "measured (FAP 48, 49 absent). Frames where tracking is lost leave their FAPs absent. "
    "Ctrl-C stops a capture (a camera's, or a file's before its end): the camera is released "
    "and the frames so far are written (.fap and --report) and kept, exit status 0; stopped "
    "before the first frame, nothing is written and the exit status is 130, the shell's for "
    "an interrupt (nothing was done). A second Ctrl-C aborts at once, writing nothing. "
    "With --markers, as for marker files: hiccups and slides of the face against the rigid "
    "dots are found (and fixed), and short gaps filled. docs/capture-video.md tells the "
    "method.")


def build_report(got, source_name: str, checks: list[str] | None = None):
    """The --report page of a video capture (``checks``: the dot checks' summary lines)."""
    import numpy as np

    from facecast.capture.report import Plot, Report

    checks = checks or []
    seq = got.sequence
    t = np.arange(seq.n_frames) / seq.fps
    spans = []
    lost = got.lost
    edges = np.diff(np.concatenate(([0], lost.astype(np.int8), [0])))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        spans.append((a / seq.fps, b / seq.fps, "lost"))
    for e in got.events:
        spans.append((e.first / seq.fps, (e.last + 1) / seq.fps, e.kind.replace("-", " ")))
    for g in got.gaps:
        spans.append((g.first / seq.fps, (g.last + 1) / seq.fps, "gap"))
    plots = [Plot("tracking confidence", t, {"confidence": got.confidence}, "0..1", spans)]
    if got.pose is not None:
        from facecast.capture.video.detect2d import COMPONENTS

        for ks in ((0, 1), (2, 3)):
            series = {}
            for k in ks:
                comp, unit = COMPONENTS[k][:2]
                series[f"{comp} ({unit})"] = got.pose[:, k]
                series[f"{comp}, running median"] = got.pose_smooth[:, k]
            plots.append(Plot("the face against the stab dots: " + ", ".join(
                f"{COMPONENTS[k][0]} ({COMPONENTS[k][1]})" for k in ks), t, series,
                " / ".join(COMPONENTS[k][1] for k in ks), spans))
    for title, fps_ in (("mouth and chin (pixels, first frame's geometry, y down)",
                         ("2.1", "8.1", "8.2", "2.4", "2.5")),
                        ("eyelids and brows (pixels, y down)",
                         ("3.1", "3.2", "4.1", "4.2", "4.5", "4.6"))):
        series = {f"{fp} y": got.tracks[fp][:, 1] for fp in fps_ if fp in got.tracks}
        if series:
            plots.append(Plot(title, t, series, "pixels", spans))
    groups = {"jaw and lips": (3, 4, 5, 6, 7, 12, 13), "eyelids": (19, 20, 21, 22),
              "eyeballs (AU)": (23, 24, 25, 26),
              "brows": (31, 32, 33, 34, 35, 36), "head roll": (50,)}
    for title, numbers in groups.items():
        series = {}
        for n in numbers:
            if n in got.faps:
                v = seq.values[:, n - 1].copy()
                v[~seq.mask[:, n - 1]] = np.nan
                series[f"FAP {n}"] = v
        if series:
            plots.append(Plot(f"recovered FAPs: {title}", t, series, "FAPU", spans))
    fapu = got.fapu.as_dict()
    rows = [[k, f"{v * 1024:.1f}"] for k, v in fapu.items() if k != "AU"]
    summary = [f"{seq.n_frames} frames at {seq.fps:g} fps, {got.size[0]}x{got.size[1]}, "
               f"mode {got.mode}",
               f"face on the first frame at x={got.box[0]} y={got.box[1]} "
               f"{got.box[2]}x{got.box[3]}",
               f"{int(lost.sum())} frames lost; FAPs measured: "
               + " ".join(str(n) for n in got.faps), *got.notes, *checks]
    return Report("facecast capture video", source_name, summary, plots,
                  [("FAPU of the first frame (pixels, x 1024)", ["FAPU", "pixels"], rows)])


def run_video(args: argparse.Namespace) -> int:
    """A video or a camera to FAPs, written as a .fap file."""
    import os
    import sys

    import numpy as np

    # FFmpeg's own messages (a file that is not a video) would add lines to the one-line
    # error; the user's setting wins
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

    from facecast.capture.progress import progress
    from facecast.capture.video.capture import capture_video
    from facecast.capture.video.dots import read_dot_layout
    from facecast.capture.video.source import CaptureStopped, open_video, stop_on_interrupt
    from facecast.codec.fap_text import format_fap
    from facecast.fileio import write_all_atomic

    say = output(args).say
    if (args.file is None) == (args.camera is None):
        raise OptionError("camera", "give a video FILE or --camera N (one of them)")
    if args.layout and not args.markers:
        raise OptionError("layout", "is for --markers (painted dots)")
    for option in ("hiccups", "slides", "max_gap"):
        if getattr(args, option) is not None and not args.markers:
            raise OptionError(option.replace("_", "-"), "is for --markers (painted dots)")
    dot_options = {}
    if args.markers:
        from facecast.capture.solve import check_mode

        dot_options["hiccups"] = check_mode("hiccups", args.hiccups or "fix")
        dot_options["slides"] = check_mode("slides", args.slides or "fix")
        if args.max_gap is not None:
            try:
                seconds = float(args.max_gap)
            except ValueError:
                seconds = float("nan")
            if not seconds >= 0:
                raise OptionError("max-gap", "expected 0 (no filling) or more seconds",
                                  args.max_gap)
            dot_options["max_gap_seconds"] = seconds
    if args.frames is not None and args.frames < 1:
        raise OptionError("frames", "must be at least 1", str(args.frames))
    inputs = [args.file] if args.file else []
    outputs = [args.output] + ([args.report] if args.report else [])
    check_outputs(outputs, inputs + ([args.layout] if args.layout else []))
    layout = None
    if args.layout:
        src = input_source(args.layout)
        layout = read_dot_layout(src.data().decode("utf-8", "replace"), src.name)
    source = open_video(args.file, args.camera)
    with stop_on_interrupt() as stop, progress(total=args.frames or source.n_frames,
                                               desc="tracking", unit="frame",
                                               enabled=not args.quiet) as bar:
        say(f"tracking {source.name} (Ctrl-C stops and keeps the frames so far)")
        sys.stdout.flush()
        try:
            got = capture_video(source, markers=args.markers, layout=layout, bar=bar,
                                name=args.name or "facecast capture video",
                                limit=args.frames, stop=stop,
                                **dot_options)
        except CaptureStopped:
            print("facecast: stopped by Ctrl-C before the first frame: nothing written",
                  file=sys.stderr)
            return 130
    if stop.is_set():
        say(f"stopped by Ctrl-C: kept the {got.sequence.n_frames} frames captured so far")
    seq = got.sequence
    checks = []
    if args.markers:
        from facecast.capture.video.detect2d import summary_lines

        checks = summary_lines(got.events, got.gaps, got.fapu.ES * 1024,
                               dot_options["hiccups"], dot_options["slides"])
    report = build_report(got, source.name, checks) if args.report else None
    text = format_fap(seq)
    if report is not None:
        from facecast.capture.report import report_html

        html = report_html(report)
    write_all_atomic({args.output: text, **({args.report: html} if report is not None else {})})
    say(f"wrote {args.output}  ({seq.n_frames} frames at {seq.fps:g} fps, {len(got.faps)} "
        f"FAPs, {got.mode}; FAPU from frame 0)",
        f"  tracking lost in {int(got.lost.sum())} frames (their FAPs absent); confidence "
        f"median {float(np.median(got.confidence)):.2f}", *("  " + line for line in checks))
    if report is not None:
        say(f"wrote {args.report}")
    return 0


def register(kinds: argparse._SubParsersAction) -> None:
    """Add ``capture video``."""
    v = kinds.add_parser("video", help="a video file or a camera to a .fap file (OpenCV)",
                         description=DESCRIPTION)
    v.add_argument("file", metavar="FILE", nargs="?",
                   help="a video file (anything OpenCV reads: .mp4, .webm, .avi, ...)")
    v.add_argument("--camera", type=int, metavar="N", help="a camera by index instead of a file")
    v.add_argument("-o", "--output", required=True, metavar="OUT.fap")
    v.add_argument("--markers", action="store_true",
                   help="track painted green dots on feature points (see --layout) instead "
                   "of marker-less features")
    v.add_argument("--layout", metavar="LAYOUT",
                   help="with --markers: the dotted feature points, one a line ('FP' or 'FP "
                   "stab' for the rigid ones; default: docs/capture-video.md's layout)")
    v.add_argument("--hiccups", metavar="MODE",
                   help="with --markers: fix (default), report or off: pops of the whole face "
                   "against the rigid dots over a few frames (bad rigid dots)")
    v.add_argument("--slides", metavar="MODE",
                   help="with --markers: fix (default), report or off: the whole face drifting "
                   "against the rigid dots (left/right, up/down, twist, size; the nods cannot "
                   "be seen)")
    v.add_argument("--max-gap", metavar="SECONDS",
                   help="with --markers: longest gap of a dot filled by interpolation "
                   "(default 0.1; 0: none)")
    v.add_argument("--report", metavar="REPORT.html",
                   help="also write an HTML page with the tracks, confidence and FAP curves")
    v.add_argument("--frames", type=int, metavar="N",
                   help="read at most N frames (a camera runs until stopped otherwise)")
    v.add_argument("--name", help="name of the animation (default: facecast capture video)")
    add_quiet(v)
    v.set_defaults(func=run_video)
