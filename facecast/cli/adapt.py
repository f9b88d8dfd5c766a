"""``facecast adapt``: a scalable FAP stream, a .fdp face stream or a Digital Item adapted to
a device's context (MPEG-21 DIA)."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import (
    add_quiet,
    aqos_path_for,
    check_outputs,
    no_stdio,
    output,
    print_json,
    registry,
)
from facecast.errors import FacecastError


def run(args: argparse.Namespace) -> int:
    """Adapt a scalable FAP stream, or a Digital Item (a face and its animation, with one
    decision), to a device's context (MPEG-21 DIA)."""
    no_stdio(args.output)
    if _is_item(args.input):
        return _adapt_item(args)
    if _is_face(args.input):
        return _adapt_face(args)
    if args.gbsd is None:
        raise FacecastError("--gbsd is required for an .fba stream (a Digital Item names "
                            "its gBSDs itself)")
    if args.level is not None:
        raise FacecastError("--level chooses a Digital Item's mesh level; an .fba stream has "
                            "none")
    no_stdio(args.gbsd_out, option="--gbsd-out")
    from facecast.adaptation.engine import PlainStreamError

    try:
        return _adapt(args)
    except PlainStreamError as exc:
        raise FacecastError(f"{exc} (facecast encode --scalable)") from None


def _adapt(args: argparse.Namespace) -> int:
    say = output(args, data_on_stdout=args.json).say  # none with --quiet
    from facecast.adaptation.context import read_context
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.engine import adapt, parse_fps, parse_loa, unconstrained_context
    from facecast.fileio import write_all_atomic

    fps = parse_fps(args.fps) if args.fps is not None else None
    if args.context is None and args.loa is None and args.fps is None:
        raise FacecastError("give the device's --context (a UED file or a profile), or choose "
                            "with --loa or --fps")
    loa = parse_loa(args.loa) if args.loa else None
    source, gbsd_path = Path(args.input), Path(args.gbsd)
    check_outputs([args.output] + ([args.gbsd_out] if args.gbsd_out else []),
                  [args.input, args.gbsd] + ([args.aqos] if args.aqos else []))
    # without a context nothing limits the choice: it is the overrides alone
    context = read_context(args.context) if args.context else unconstrained_context()
    data, gbsd = source.read_bytes(), gbsd_path.read_bytes()
    aqos_file = Path(args.aqos) if args.aqos else aqos_path_for(source)
    aqos = aqos_from_xml(aqos_file.read_bytes(), aqos_file) if aqos_file.is_file() else None
    if aqos is None and args.aqos:
        raise FacecastError(f"{aqos_file}: no such file")
    result = adapt(data, gbsd, context, aqos=aqos, loa=loa, fps=fps,
                   stylesheet=args.stylesheet, bitstream_uri=Path(args.output).name,
                   path=source, gbsd_path=gbsd_path)
    if aqos is None:
        say(f"note: no {aqos_file.name} beside the stream: its AQoS was measured now")
    if args.explain and not args.json:
        say(*result.decision.explanation)
    write_all_atomic({args.output: result.bitstream,
                      **({args.gbsd_out: result.gbsd} if args.gbsd_out else {})})
    duration = float(result.aqos.attributes.get("duration", "0") or 0)
    rate = len(result.bitstream) * 8 / duration / 1000 if duration > 0 else 0.0
    chosen = ", ".join(f"{k} {v}" for k, v in result.summary().items())
    say(f"wrote {args.output}  ({len(result.bitstream)} of {len(data)} bytes, "
        f"{rate:.2f} kbit/s; {context.name}: {chosen}"
        f"{'' if result.decision.feasible else '; no choice met every limit'})")
    if args.gbsd_out:
        say(f"wrote {args.gbsd_out}  (the adapted stream's gBSD)")
    if args.json:
        print_json(decision_facts(result, context.name, args, len(data)))
    return 0


def _is_item(name: str) -> bool:
    """Whether the input is a Digital Item (by content, else by name)."""
    from facecast.adaptation.didl import DIDL_SUFFIX

    if name.lower().endswith(DIDL_SUFFIX):
        return True
    try:
        found = registry().identify(name)
    except OSError:
        return False
    return found is not None and found.name == "didl"


def _is_face(name: str) -> bool:
    """Whether the input is a .fdp face stream (by content)."""
    try:
        found = registry().identify(name)
    except OSError:
        return False
    return found is not None and found.name == "fdp"


def _adapt_face(args: argparse.Namespace) -> int:
    """A .fdp face stream alone cut to the mesh level the context allows."""
    say = output(args, data_on_stdout=args.json).say
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.joint import FACE_FPS, face_decide, trade_lines
    from facecast.adaptation.mesh import adapt_fdp, mesh_aqos
    from facecast.fileio import write_all_atomic

    for option in ("loa", "stylesheet"):
        if getattr(args, option) is not None:
            raise FacecastError(f"--{option}: a .fdp face stream has no levels of "
                                "articulation and is cut by the packaged stylesheet; "
                                "choose its mesh level with --context or --level")
    fps = FACE_FPS
    if args.fps is not None:
        try:
            fps = float(args.fps)
        except ValueError:
            fps = float("nan")
        if not (fps == fps and 0 < fps < float("inf")):
            raise FacecastError(f"--fps {args.fps}: for a face alone, the frame rate it will "
                                "be animated at, in frames/s such as 25")
    if args.context is None and args.level is None:
        raise FacecastError("give the device's --context (a UED file or a profile), or "
                            "choose the mesh level with --level")
    no_stdio(args.gbsd_out, option="--gbsd-out")
    source = Path(args.input)
    gbsd_path = Path(args.gbsd) if args.gbsd else source.with_name(source.stem + ".gbsd.xml")
    if not gbsd_path.is_file():
        raise FacecastError(f"{gbsd_path}: no such file (the face stream's gBSD: give it with "
                            "--gbsd, or write it with facecast lod --gbsd)")
    aqos_file = Path(args.aqos) if args.aqos else aqos_path_for(source)
    if args.aqos and not aqos_file.is_file():
        raise FacecastError(f"{aqos_file}: no such file")
    check_outputs([args.output] + ([args.gbsd_out] if args.gbsd_out else []),
                  [args.input, gbsd_path] + ([aqos_file] if aqos_file.is_file() else []))
    data = source.read_bytes()
    aqos = (aqos_from_xml(aqos_file.read_bytes(), aqos_file) if aqos_file.is_file()
            else mesh_aqos(data, source))
    context = read_context_or_none(args.context)
    if context is None:  # --level alone: nothing limits the choice
        from facecast.adaptation.engine import unconstrained_context

        context = unconstrained_context()
    joint = face_decide(aqos, context, fps=fps, level=args.level)
    level = int(joint.decision.values["MESH_LEVEL"])
    cut, cut_gbsd = adapt_fdp(data, gbsd_path.read_bytes(), level, path=source,
                              gbsd_path=gbsd_path)
    if args.explain and not args.json:
        say(*trade_lines(joint))
    write_all_atomic({args.output: cut, **({args.gbsd_out: cut_gbsd} if args.gbsd_out else {})})
    chosen = ", ".join(f"{k} {v}" for k, v in joint.summary().items())
    say(f"wrote {args.output}  ({len(cut):,} of {len(data):,} bytes; {context.name}: {chosen}"
        f"{'' if joint.decision.feasible else '; no level met every limit'})")
    if args.gbsd_out:
        say(f"wrote {args.gbsd_out}  (the cut stream's gBSD)")
    if args.json:
        from facecast.codec.describe import finite

        decision = joint.decision
        facts = {"input": args.input, "output": args.output, "context": context.name,
                 "chosen": joint.summary(), "feasible": bool(decision.feasible),
                 "values": {k: finite(v) for k, v in decision.values.items()},
                 "outputs": {k: finite(v) for k, v in decision.outputs.items()},
                 "bytes": len(cut), "input_bytes": len(data)}
        if args.explain:
            facts["explanation"] = trade_lines(joint)
        print_json(facts)
    return 0


def _adapt_item(args: argparse.Namespace) -> int:
    """A Digital Item adapted with one decision: both streams and the adapted item in -o."""
    say = output(args, data_on_stdout=args.json).say
    from facecast.adaptation.didl import DIDL_SUFFIX, item_to_xml, read_item
    from facecast.adaptation.engine import parse_fps, parse_loa, unconstrained_context
    from facecast.adaptation.joint import adapt_item, trade_lines
    from facecast.fileio import write_all_atomic

    for option in ("gbsd", "gbsd_out", "aqos", "stylesheet"):
        if getattr(args, option) is not None:
            raise FacecastError(f"--{option.replace('_', '-')}: a Digital Item names its "
                                "streams' descriptions itself; -o is the folder it is "
                                "adapted into")
    if args.context is None and args.loa is None and args.fps is None and args.level is None:
        raise FacecastError("give the device's --context (a UED file or a profile), or choose "
                            "with --loa, --fps or --level")
    source = Path(args.input)
    item = read_item(source)
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise FacecastError(f"-o {outdir}: is a file; for a Digital Item -o names the folder "
                            "the adapted item is written into")
    names = {"face": Path(item.stream("face").ref).name if item.stream("face") else "face.fdp",
             "animation": (Path(item.stream("animation").ref).name
                           if item.stream("animation") else "animation.fba")}
    stem = names["animation"][: -len(Path(names["animation"]).suffix) or None]
    names["animation_gbsd"] = f"{stem}.gbsd.xml"
    item_name = source.name if source.name.lower().endswith(DIDL_SUFFIX) \
        else source.stem + DIDL_SUFFIX
    targets = [outdir / n for n in (*names.values(), item_name)]
    inputs = [source] + [source.parent / ref for s in item.streams for ref in s.refs().values()]
    check_outputs(targets, inputs)
    context = read_context_or_none(args.context) or unconstrained_context()
    loa = parse_loa(args.loa) if args.loa else None
    fps = parse_fps(args.fps) if args.fps is not None else None
    result = adapt_item(item, source.parent, context, loa=loa, fps=fps, level=args.level,
                        item_path=source, animation_name=names["animation"])
    adapted = result.item(item.id, names)
    if args.explain and not args.json:
        say(*trade_lines(result.joint))
    outdir.mkdir(parents=True, exist_ok=True)
    write_all_atomic({outdir / names["face"]: result.face,
                      outdir / names["animation"]: result.animation,
                      outdir / names["animation_gbsd"]: result.animation_gbsd,
                      outdir / item_name: item_to_xml(adapted)})
    chosen = ", ".join(f"{k} {v}" for k, v in result.summary().items())
    say(f"wrote {outdir / item_name}  ({context.name}: {chosen}"
        f"{'' if result.joint.decision.feasible else '; no choice met every limit'})",
        f"  {names['face']} {len(result.face):,} bytes, {names['animation']} "
        f"{len(result.animation):,} bytes, {names['animation_gbsd']}")
    if args.json:
        from facecast.codec.describe import finite

        decision = result.joint.decision
        facts = {"input": args.input, "output": str(outdir / item_name),
                 "context": context.name, "chosen": result.summary(),
                 "feasible": bool(decision.feasible),
                 "values": {k: finite(v) for k, v in decision.values.items()},
                 "outputs": {k: finite(v) for k, v in decision.outputs.items()},
                 "bytes": {"face": len(result.face), "animation": len(result.animation)}}
        if args.explain:
            facts["explanation"] = trade_lines(result.joint)
        print_json(facts)
    return 0


def read_context_or_none(name: str | None):
    """The context a --context names, or None without one."""
    from facecast.adaptation.context import read_context

    return read_context(name) if name else None


def decision_facts(result, context: str, args: argparse.Namespace, size: int) -> dict:
    """The decision (and with --explain its explanation) as JSON values, for scripts."""
    from facecast.codec.describe import finite

    decision = result.decision
    facts = {"input": args.input, "output": args.output, "context": context,
             "chosen": result.summary(), "feasible": bool(decision.feasible),
             "values": {k: finite(v) for k, v in decision.values.items()},
             "outputs": {k: finite(v) for k, v in decision.outputs.items()},
             "bytes": len(result.bitstream), "input_bytes": size}
    if args.explain:
        facts["explanation"] = list(decision.explanation)
    return facts


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``adapt`` subcommand."""
    p = sub.add_parser("adapt", help="adapt an .fba stream or a Digital Item to a device",
                       description=run.__doc__)
    p.add_argument("input", help="the scalable .fba stream, a .fdp face stream (from facecast "
                   "lod), or a Digital Item (ITEM.didl.xml, from facecast package)")
    p.add_argument("--gbsd", help="the stream's gBSD (written by facecast encode --gbsd or lod "
                   "--gbsd); required for an .fba stream; for a .fdp, STEM.gbsd.xml beside it "
                   "by default")
    p.add_argument("--context",
                   help="a UED file or a profile: pc, laptop, pda, phone-svg, thin-link "
                   "(not needed with --loa or --fps)")
    p.add_argument("-o", "--output", required=True, help="the adapted .fba stream; for a "
                   "Digital Item, the folder that receives both adapted streams, the "
                   "animation's gBSD and the adapted item")
    p.add_argument("--level", type=int, help="override (Digital Item or .fdp): the face's "
                   "mesh level (0 is the coarsest)")
    p.add_argument("--gbsd-out", help="also write the adapted stream's gBSD")
    p.add_argument("--explain", action="store_true",
                   help="print the candidates the decision rejected and why")
    p.add_argument("--json", action="store_true", help="print the decision (with --explain, "
                   "its explanation too) as one JSON object; progress lines go to standard error")
    p.add_argument("--loa", help="override: a level (high, medium, low, verylow) or per region, "
                   "e.g. jaw=high,eyes=low")
    p.add_argument("--fps", help="override: the frame rate, full or half (the stream's or "
                   "half of it), or in frames/s such as 12.5; for a .fdp alone, the rate the "
                   "face will be animated at (default 25), which sets its triangles/s")
    p.add_argument("--aqos", help="the stream's AQoS (default: STEM.aqos.xml beside it)")
    p.add_argument("--stylesheet", help="an XSLT of your own instead of the packaged one")
    add_quiet(p)
    p.set_defaults(func=run)
