"""``facecast capture markers``: optical marker data (C3D, TRC or CSV) to .fap files."""

from __future__ import annotations

import argparse

from facecast.cli.common import add_quiet, check_outputs, input_source, output, registry

#: Progress steps of each take: read, then solve's steps.
STEPS = ("read", "stabilised", "neutral", "detected", "filled", "measured")


def _float(option: str, text: str) -> float:
    from facecast.errors import OptionError

    try:
        return float(text)
    except ValueError:
        raise OptionError(option, "expected a number", text) from None


def run_markers(args: argparse.Namespace) -> int:
    """Optical marker data to FAPs, written as .fap files (one a take)."""
    from facecast.capture.formats import MARKER_FORMATS, load_markers
    from facecast.capture.marker_map import read_marker_map
    from facecast.capture.markers import unit_scale
    from facecast.capture.progress import progress
    from facecast.capture.solve import check_mode, parse_neutral, solve
    from facecast.capture.takes import take_names
    from facecast.codec.fap_text import format_fap
    from facecast.errors import FacecastError, OptionError
    from facecast.fileio import write_all_atomic

    say = output(args).say
    files = list(args.files)
    if len(files) > 1 and args.output == "-":
        raise FacecastError("several takes write a file each: give -o a file name, not -")
    outputs = take_names(args.output, files)
    logs = take_names(args.log, files) if args.log else []
    extra = [x for x in (args.points_out, args.report) if x]
    check_outputs(outputs + logs + extra, files + [args.map])
    if args.units:
        unit_scale(args.units)
    neutral = parse_neutral(args.neutral) if args.neutral else None
    check_mode("hiccups", args.hiccups)
    check_mode("slides", args.slides)
    hz = _float("filter", args.filter) if args.filter is not None else None
    if hz is not None and not hz > 0:
        raise OptionError("filter", "the cut-off must be above 0", args.filter)
    max_gap = _float("max-gap", args.max_gap)
    if not max_gap >= 0:
        raise OptionError("max-gap", "expected 0 (no filling) or more seconds", args.max_gap)
    map_source = input_source(args.map)
    mapping = read_marker_map(map_source.data(), map_source.name)
    captures = []
    with progress(total=len(files) * len(STEPS), desc="capture markers", unit="step",
                  enabled=not args.quiet) as bar:
        for k, name in enumerate(files):
            source = input_source(name)
            fmt = registry().expect(source, *MARKER_FORMATS, reader="capture markers")
            data = load_markers(source, fmt.name, args.units)
            bar.update(1)
            master = captures[0] if k > 0 and not args.no_delta else None
            captures.append(solve(
                data, mapping, neutral=neutral if k == 0 else None, max_gap_seconds=max_gap,
                name=args.name, stabilise=not args.no_stabilise, hiccups=args.hiccups,
                slides=args.slides, filter_hz=hz, master=master,
                step=lambda _: bar.update(1)))  # warnings: one line each
    from facecast.capture.marker_report import frame_log, summary_lines

    files_out: dict = {}
    said: list[str] = []
    for k, (got, out) in enumerate(zip(captures, outputs, strict=True)):
        files_out[out] = format_fap(got.sequence)
        head = (f"wrote {out}  ({got.sequence.n_frames} frames at {got.sequence.fps:g} fps, "
                f"{len(got.faps)} FAPs from {len(mapping.points)} face and "
                f"{len(mapping.stab)} stabilisation markers)")
        lines = summary_lines(got)[1:]
        if not args.neutral or k > 0:
            lines[0] += " (the stillest stretch near the median pose)"
        if k > 0 and got.delta is not None:
            lines.append(f"FAPU and neutral: the master's ({files[0]})")
        said += [head, *("  " + line for line in lines)]
        if logs:
            files_out[logs[k]] = frame_log(got)
            said.append(f"wrote {logs[k]}  (one row a frame)")
    write_all_atomic(files_out)  # every take and its log, or none
    say(*said)
    if args.points_out:
        from facecast.capture.points_out import write_neutral_face_points

        got = captures[0]
        mesh = write_neutral_face_points(got.neutral_points, args.points_out)
        say(f"wrote {args.points_out} and {mesh}  (the neutral's {len(got.neutral_points)} "
            f"feature points: facecast fat {mesh} --points {args.points_out})")
    if args.report:
        from facecast.capture.marker_report import marker_report
        from facecast.capture.report import write_report

        steps = [f"steps: stabilisation {'off' if args.no_stabilise else 'on'}, hiccups "
                 f"{args.hiccups}, slides {args.slides}, gaps up to {max_gap:g} s filled, "
                 f"filter {'off' if hz is None else f'{hz:g} Hz'}"
                 + (f", delta onto {files[0]}" if len(files) > 1 and not args.no_delta else "")]
        write_report(marker_report(captures, files, extra=steps), args.report)
        say(f"wrote {args.report}")
    return 0


def register(kinds: argparse._SubParsersAction) -> None:
    """Add ``capture markers``."""
    m = kinds.add_parser(
        "markers", help="optical marker data (C3D, TRC, CSV) to a .fap file",
        description="Turn optical marker data (C3D, TRC or CSV) into FAPs: stabilise the "
        "markers on the rigid (stab) markers, take the head rotation (FAP 48-50) from the same "
        "fit, find and correct hiccups and slides of the face against them, fill short gaps "
        "(0.1 s), optionally low-pass the face markers, and measure each feature point's "
        "motion from the neutral frame in its FAPU. Several takes share the first one's "
        "neutral and FAPU (per-take delta) and are written OUT-STEM.fap each. "
        "docs/capture.md describes the marker map and each step.")
    m.add_argument("files", nargs="+", metavar="FILE",
                   help="marker data: .c3d, .trc or .csv; several: takes of one performer "
                   "and map, the first the master")
    m.add_argument("--map", required=True, metavar="MAP",
                   help="marker map: 'MARKER FEATURE_POINT', 'MARKER stab' or 'MARKER ignore' "
                   "lines (or JSON)")
    m.add_argument("-o", "--output", required=True, metavar="OUT.fap",
                   help="the .fap file; with several takes OUT-STEM.fap each (OUT-N-STEM.fap "
                   "when two takes share a name)")
    m.add_argument("--neutral", metavar="FRAME|A-B",
                   help="the neutral frame or frames (file frame numbers; several takes: the "
                   "first's, the others' are found; default: the stillest stretch near the "
                   "median pose)")
    m.add_argument("--units", metavar="UNIT",
                   help="the file's unit, mm, cm or m (default: from the file; CSV: mm)")
    m.add_argument("--filter", metavar="HZ",
                   help="low-pass the stabilised face markers at HZ (zero phase; never the "
                   "stabilisation markers; default: off)")
    m.add_argument("--hiccups", default="fix", metavar="MODE",
                   help="fix (default), report or off: pops of the whole face over a few "
                   "frames (unstable stabilisation markers)")
    m.add_argument("--slides", default="fix", metavar="MODE",
                   help="fix (default), report or off: the whole face drifting against the "
                   "stabilisation markers (six kinds)")
    m.add_argument("--max-gap", default="0.1", metavar="SECONDS",
                   help="longest gap filled by interpolation (default 0.1; 0: none)")
    m.add_argument("--no-stabilise", action="store_true",
                   help="take the markers as they are (the head is then left still)")
    m.add_argument("--no-delta", action="store_true",
                   help="several takes: each on its own neutral and FAPU")
    m.add_argument("--points-out", metavar="POINTS",
                   help="also write the (master's) neutral's feature points as a feature "
                   "point file (and a mesh beside it) that facecast fat reads")
    m.add_argument("--report", metavar="REPORT.html",
                   help="write a page of plots: trajectories, stabilisation residual, "
                   "hiccups, slides and gaps, the FAPs")
    m.add_argument("--log", metavar="FRAMES.csv",
                   help="write one CSV row a frame: residual, the face's pose, events, filled "
                   "and absent values (several takes: FRAMES-STEM.csv)")
    m.add_argument("--name", help="name of the animation (default: facecast capture)")
    add_quiet(m)
    m.set_defaults(func=run_markers)
