"""``facecast batch``: every animation (and face) of a catalogue folder encoded, adapted to
device profiles and previewed, as tasks on Dask (local worker processes or a cluster)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from facecast.cli.common import add_quiet, note, output, parse_size
from facecast.errors import FacecastError, OptionError

__all__ = ["register", "run"]


def _profiles(text: str) -> tuple[str, ...]:
    """--profiles pc,phone-svg: shipped profile names (or UED files), each once."""
    from facecast.adaptation.context import PROFILES, read_context

    names = tuple(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    if not names:
        raise OptionError("profiles", f"give profile names separated by commas, from "
                          f"{', '.join(PROFILES)}", text)
    for name in names:
        if name not in PROFILES:
            raise OptionError("profiles", f"{name} is no profile; the known ones are "
                              f"{', '.join(PROFILES)}", text)
        read_context(name)
    return names


def _check_folders(catalogue: Path, out: Path) -> None:
    """Refuse an output folder inside the catalogue (a rerun would take its streams as
    inputs) or a catalogue inside the output folder."""
    cat, dest = catalogue.resolve(), out.resolve()
    if dest == cat or cat in dest.parents:
        raise FacecastError(f"-o {out}: is inside the catalogue {catalogue}; its streams "
                            "would be taken as inputs: give a folder outside it")
    if dest in cat.parents:
        raise FacecastError(f"-o {out}: holds the catalogue {catalogue}; give a folder "
                            "outside it")
    if out.exists() and not out.is_dir():
        raise FacecastError(f"-o {out}: is a file; give the folder the batch writes into")


def run(args: argparse.Namespace) -> int:
    """Encode, adapt and preview a catalogue as Dask tasks, with a resumable manifest."""
    from facecast.batch.catalogue import scan
    from facecast.batch.plan import Options, build_plan
    from facecast.batch.runner import run_batch

    say = output(args).say
    if args.workers < 1:
        raise OptionError("workers", "give 1 or more worker processes", str(args.workers))
    if args.scheduler is not None and args.workers_given:
        raise FacecastError("--workers counts the local cluster's processes; with "
                            "--scheduler the cluster has its own workers")
    profiles = _profiles(args.profiles)
    size = parse_size(args.preview_size, "--preview-size")
    if any(v % 2 for v in size):
        raise OptionError("preview_size", "an MP4 (H.264) preview needs an even width and "
                          "height", args.preview_size)
    catalogue_dir, out = Path(args.catalogue), Path(args.output)
    if not catalogue_dir.is_dir():
        raise FacecastError(f"{catalogue_dir}: no such folder (the catalogue)")
    _check_folders(catalogue_dir, out)
    if args.face is not None and not Path(args.face).is_file():
        raise FacecastError(f"--face {args.face}: no such file")
    catalogue = scan(catalogue_dir, args.face)
    options = Options(profiles=profiles, render=args.render, preview_size=size,
                      levels=args.levels, placement=args.placement,
                      segment_frames=args.segment_frames)
    if args.levels is not None:
        from facecast.batch.steps import face_levels

        try:
            face_levels(args.levels, 1_000_000)
        except FacecastError as exc:
            raise OptionError("levels", str(exc).split(": ", 1)[-1], args.levels) from None
    from facecast.codec.fba.syntax import EncodeOptions, EncoderOptionError

    try:  # checked once here, not failed in every encode task
        EncodeOptions(segment_frames=args.segment_frames)
    except EncoderOptionError as exc:
        raise FacecastError(exc.worded("--segment-frames")) from None
    tasks = build_plan(catalogue, options)
    if args.render and any(a.face is None for a in catalogue.animations):
        note("previews are drawn on an animation's face: animations without one (no "
             "faces/STEM.xml, no --face) get none")
    where = args.scheduler or f"{args.workers} local worker process" + \
        ("es" if args.workers > 1 else "")
    say(f"{len(catalogue.animations)} animations, {len(catalogue.faces)} faces, "
        f"{len(profiles)} profiles: {len(tasks)} tasks on {where}")
    bar = None

    def started(total: int, skipped: int) -> None:
        nonlocal bar
        if not args.quiet:
            from tqdm import tqdm

            bar = tqdm(total=total, initial=skipped, unit="task", file=sys.stderr,
                       desc="batch", dynamic_ncols=True)

    def done(rows: list[dict]) -> None:
        if bar is not None:
            bar.update(1)

    try:
        summary = run_batch(tasks, out, workers=args.workers, scheduler=args.scheduler,
                            on_done=done, on_start=started)
    finally:
        if bar is not None:
            bar.close()
    for line in summary.failures[:20]:
        print(f"facecast: failed: {line}", file=sys.stderr)
    if len(summary.failures) > 20:
        print(f"facecast: ... and {len(summary.failures) - 20} more failed tasks (see "
              f"{os.path.join(args.output, 'manifest.csv')})", file=sys.stderr)
    state = "interrupted" if summary.interrupted else "done"
    say(f"{state}: {summary.ok} tasks made, {summary.skipped} skipped (made before, "
        f"unchanged), {summary.failed} failed; manifest in {out / 'manifest.csv'}")
    return summary.exit_status


class _Workers(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        namespace.workers_given = True


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``batch`` subcommand."""
    from facecast.adaptation.context import PROFILES

    p = sub.add_parser("batch", help="encode, adapt and preview a catalogue on Dask",
                       description="For every .fap and .fba animation in CATALOGUE_DIR (and "
                       "every face in its faces/ folder): encode it plain and scalable with "
                       "gBSD and AQoS, adapt it to each profile (with its face: as a Digital "
                       "Item, one decision for both) and with --render write previews. The "
                       "tasks run on Dask: a local cluster of --workers processes, or the "
                       "cluster at --scheduler. OUT_DIR/manifest.jsonl and manifest.csv list "
                       "every output; a rerun skips what is made and unchanged. Exit status "
                       "0: every task done; 1: a task failed (see the manifest); 130: "
                       "interrupted.")
    p.add_argument("catalogue", metavar="CATALOGUE_DIR",
                   help="the folder of animations (any depth) and faces (faces/STEM.xml or "
                   ".fdp, going with the animations named STEM)")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR",
                   help="the folder the outputs and the manifest go to (outside the "
                   "catalogue)")
    p.add_argument("--profiles", default="pc,phone-svg", metavar="NAME,...",
                   help=f"device profiles to adapt to, from {', '.join(PROFILES)} "
                   "(default pc,phone-svg)")
    p.add_argument("--render", action="store_true",
                   help="also write a preview per profile of each animation with a face: MP4 "
                   "(3D, or the 2D portrait) or an animated SVG, as the profile renders")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (tcp://HOST:PORT); its workers must see "
                   "the catalogue and OUT_DIR at the same paths")
    p.add_argument("--workers", type=int, default=1, action=_Workers, metavar="N",
                   help="worker processes of the local cluster (one thread each; default 1)")
    p.set_defaults(workers_given=False)
    p.add_argument("--face", metavar="FACE.xml|FACE.fdp",
                   help="the face of every animation that has none of its own in faces/")
    p.add_argument("--levels", metavar="N,...|P%,...",
                   help="a face definition's levels: triangle counts, or shares of its own "
                   "(default 10%%,40%%,100%%)")
    p.add_argument("--placement", choices=("optimal", "inplace"), default="optimal",
                   help="how the coarse levels of a face are placed (as facecast lod)")
    p.add_argument("--segment-frames", type=int, default=500, metavar="N",
                   help="frames per segment of a scalable stream and per gBSD unit of a "
                   "plain one (default 500)")
    p.add_argument("--preview-size", default="320x240", metavar="WxH",
                   help="the previews' picture size (default 320x240; even, for H.264)")
    add_quiet(p)
    p.set_defaults(func=run)
