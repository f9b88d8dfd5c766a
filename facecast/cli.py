"""The ``facecast`` command."""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import facecast
from facecast.errors import FacecastError
from facecast.mpeg4.faps import FAPS, GROUP_NAMES
from facecast.mpeg4.visemes import EXPRESSION_FIELD_MAX, VISEME_FIELD_MAX


def _print(*lines: str) -> None:
    for line in lines:
        print(line)


# ---------------------------------------------------------------------- info
_FBA_STARTS = (b"\x00\x00\x01\xba", b"\x00\x00\x01\x01")


def _sniff(path: Path) -> str:
    """The kind of file: 'fap', 'fba' or 'face'."""
    suffix = path.suffix.lower()
    if suffix == ".fap":
        return "fap"
    try:
        with path.open("rb") as handle:
            head = handle.read(4096)
    except OSError as exc:
        raise FacecastError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if suffix == ".fba" or head.startswith(_FBA_STARTS):
        return "fba"
    if head.lstrip().startswith(b"<") or suffix == ".xml":
        return "gbsd" if b"gBSD" in head else "face"
    return "fap"


def _info_fap(path: Path) -> list[str]:
    from facecast.codec.fap_text import read_fap

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", facecast.FapFormatWarning)
        seq = read_fap(path)
    out = [
        f"file:      {path}",
        "kind:      ASCII FAP file",
        f"version:   {seq.version}",
        f"name:      {seq.name}",
        f"fps:       {seq.fps:g}",
        f"frames:    {seq.n_frames}",
        f"duration:  {seq.duration:.3f} s",
    ]
    out += [f"warning:   {w.message}" for w in caught]
    active = set(seq.active_faps().tolist())
    out.append(f"active FAPs: {len(active)} of 68")
    for group, gname in GROUP_NAMES.items():
        members = [f.number for f in FAPS if f.group == group]
        on = [n for n in members if n in active]
        out.append(f"  group {group:2d} {gname:<36s} {len(on):2d}/{len(members):<2d} "
                   + (" ".join(map(str, on)) if on else "-"))
    if active:
        out.append("  fap  name                      unit   frames        min        max")
    for number in sorted(active):
        f = FAPS[number - 1]
        present = seq.mask[:, number - 1]
        if number == 1:
            col = seq.visemes[present]
            lo = f"v{col[:, 0].min()}/{col[:, 1].min()}"
            hi = f"v{col[:, 0].max()}/{col[:, 1].max()}"
        elif number == 2:
            col = seq.expressions[present]
            lo = f"e{col[:, 0].min()}/{col[:, 2].min()}"
            hi = f"e{col[:, 0].max()}/{col[:, 2].max()}"
        else:
            col = seq.values[present, number - 1]
            lo, hi = f"{col.min():g}", f"{col.max():g}"
        out.append(f"  {number:3d}  {f.name:<25s} {f.fapu or '-':<6s} {int(present.sum()):6d} "
                   f"{lo:>10s} {hi:>10s}")
    return out


def _info_fba(path: Path) -> list[str]:
    from facecast.codec.fba import read_fba
    from facecast.codec.fba.decoder import stream_coding
    from facecast.codec.fba.scalable import MAGIC, scalable_layers

    seq = read_fba(path)
    size = path.stat().st_size
    with path.open("rb") as handle:
        head = handle.read(4096)
    coding = {"arithmetic": "predictive (arithmetic)", "scalable": "predictive (arithmetic)",
              "dct": "DCT (facecast's DCT profile)"}[stream_coding(path.read_bytes(), path)]
    if head.startswith(MAGIC):
        layers = scalable_layers(head)
        if any(lay.coding for lay in layers):
            coding = "DCT (facecast's DCT profile) in the low-level layers, FAP 1/2 predictive"
        layout = (f"{len(layers)} (scalable layout: "
                  + " ".join(lay.marker.replace(" ", "/") for lay in layers) + ")")
    else:
        layout = "1 (plain layout)"
    duration = seq.duration
    rate = size * 8 / duration / 1000 if duration > 0 else 0.0
    active = seq.active_faps()
    return [
        f"file:      {path}",
        "kind:      MPEG-4 FAP bitstream (FBA, face only)",
        f"coding:    {coding}",
        f"fps:       {seq.fps:g}",
        f"frames:    {seq.n_frames}",
        f"duration:  {duration:.3f} s",
        f"size:      {size} bytes",
        f"bitrate:   {rate:.3f} kbit/s",
        f"active FAPs: {len(active)} of 68 ({' '.join(map(str, active)) or '-'})",
        f"layers:    {layout}",
    ]


def _info_gbsd(path: Path) -> list[str]:
    from collections import Counter

    from facecast.codec.gbsd import GBSD_NS, GBSD_NS_2003
    from facecast.xml_safety import parse_xml_bytes

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FacecastError(f"{path}: cannot read: {exc.strerror or exc}") from None
    root = parse_xml_bytes(data, path, what="gBSD").getroot()
    units = [el for ns in (GBSD_NS, GBSD_NS_2003) for el in root.iter(f"{{{ns}}}gBSDUnit")]
    params = [el for ns in (GBSD_NS, GBSD_NS_2003) for el in root.iter(f"{{{ns}}}Parameter")]
    if not units:
        raise FacecastError(f"{path}: no gBSDUnit: this is not a gBSD")
    desc = next((el for el in root.iter() if el.get("addressUnit")), root)
    labels = Counter(u.get("syntacticalLabel") or "-" for u in units)
    layers = sorted({" ".join(t for t in (u.get("marker") or "").split() if t[0] in "RLT")
                     for u in units if (u.get("marker") or "").startswith("R")})
    covered = sum(int(u.get("length") or 0) for u in units
                  if u.getparent() is desc and u.get("length"))
    out = [
        f"file:      {path}",
        "kind:      MPEG-21 DIA gBSD (generic bitstream syntax description)",
        f"stream:    {desc.get('bitstreamURI') or '-'}",
        f"address:   {desc.get('addressUnit')}, {desc.get('addressMode') or 'Absolute'}",
        f"units:     {len(units)} ({covered} {desc.get('addressUnit') or 'byte'}s described)",
    ]
    out += [f"  {count:5d}  {label}" for label, count in labels.most_common()]
    out.append("parameters: " + ", ".join(f"{p.get('name')}={''.join(p.itertext()).strip()}"
                                          for p in params))
    out.append(f"layers:    {len(layers)}" + (f" ({', '.join(layers)})" if layers else ""))
    return out


def _info_face(path: Path) -> list[str]:
    from facecast.codec.face_xml import read_face

    face = read_face(path)
    out = [
        f"file:      {path}",
        "kind:      face definition (FDP)",
        f"name:      {face.name}",
        f"meshes:    {len(face.meshes)}",
    ]
    for mesh in face.meshes.values():
        extra = []
        if mesh.colors is not None:
            extra.append("colours")
        if mesh.uv is not None:
            extra.append("uv")
        if mesh.texture:
            extra.append(f"texture {mesh.texture}")
        out.append(f"  {mesh.name:<12s} {mesh.n_vertices:8d} vertices {mesh.n_faces:8d} triangles"
                   + (f"  ({', '.join(extra)})" if extra else ""))
    out.append(f"total:     {face.n_vertices} vertices, {face.n_faces} triangles")
    out.append(f"feature points: {len(face.feature_points)} of 84"
               + (f" (missing: {' '.join(face.missing_feature_points())})"
                  if face.missing_feature_points() else ""))
    try:
        units = face.fapu.as_dict()
        out.append("FAPU:      " + "  ".join(f"{k}={v:.6g}" for k, v in units.items()))
    except FacecastError as exc:
        out.append(f"FAPU:      not computable ({exc})")
    n_mesh = sum(len(t.meshes) for t in face.tables)
    n_tr = sum(len(t.transforms) for t in face.tables)
    faps = sorted({t.fap for t in face.tables})
    out.append(f"animation tables: {len(faps)} FAPs, {n_mesh} FaceDefMesh, "
               f"{n_tr} FaceDefTransform entries")
    if face.visemes or face.expressions:
        out.append(f"high-level definitions: {len(face.visemes)} visemes, "
                   f"{len(face.expressions)} expressions")
    return out


def cmd_info(args: argparse.Namespace) -> int:
    """Describe a .fap or face definition file."""
    path = Path(args.file)
    if not path.exists():
        raise FacecastError(f"{path}: no such file")
    kind = _sniff(path)
    show = {"fap": _info_fap, "fba": _info_fba, "face": _info_face, "gbsd": _info_gbsd}[kind]
    _print(*show(path))
    return 0


def _plain_units(data: bytes, frames_per_unit: int) -> list:
    """gBSD units of a plain stream written with plane start codes: the object header, then
    one unit per run of frames (found at their byte-aligned plane start codes)."""
    from facecast.codec.gbsd import Unit

    starts, at = [], data.find(b"\x00\x00\x01\xbb")
    while at >= 0:
        starts.append(at)
        at = data.find(b"\x00\x00\x01\xbb", at + 4)
    end = data.rfind(b"\x00\x00\x01\xb1")
    end = end if end > 0 else len(data)
    # A frame's start code is preceded by the previous frame's stuffing: units cut there.
    units = [Unit(":FBA:ObjectStart", 0, starts[0] if starts else end, "header")]
    for i in range(0, len(starts), frames_per_unit):
        lo = starts[i]
        hi = starts[i + frames_per_unit] if i + frames_per_unit < len(starts) else end
        units.append(Unit(":FBA:Frames", lo, hi - lo, f"F{i}"))
    units.append(Unit(":FBA:End", end, len(data) - end, "end"))
    return units


def cmd_encode(args: argparse.Namespace) -> int:
    """Encode a .fap animation as a binary MPEG-4 FAP bitstream, with its gBSD."""
    from facecast.codec.fap_text import read_fap
    from facecast.codec.fba.encoder import encode_fba
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.fileio import write_bytes_atomic

    if not 1 <= args.quant <= 31:
        raise FacecastError(f"--quant {args.quant}: fap_quant is 1..31")
    if args.intra < 0:
        raise FacecastError(f"--intra {args.intra}: the intra period must be 0 or more")
    if args.scalable and not (2 <= args.segment_frames <= 65534 and args.segment_frames % 2 == 0):
        raise FacecastError(f"--segment-frames {args.segment_frames}: the scalable layout "
                            "needs an even number from 2 to 65534")
    outputs = [args.output] + ([args.gbsd] if args.gbsd else [])
    if args.scalable and args.gbsd:
        outputs.append(aqos_path_for(Path(args.output)))
    check_outputs(outputs, [args.input])
    seq = read_fap(args.input)
    if args.scalable:
        data, units = encode_scalable(seq, fap_quant=args.quant,
                                      segment_frames=args.segment_frames, coding=args.coding)
    else:
        data = encode_fba(seq, fap_quant=args.quant, intra_period=args.intra,
                          plane_start_codes=bool(args.gbsd), coding=args.coding)
        units = _plain_units(data, args.segment_frames) if args.gbsd else []
    gbsd = gbsd_bytes(units, bitstream_uri=Path(args.output).name) if args.gbsd else None
    aqos = None
    if args.scalable and args.gbsd:
        from facecast.adaptation.aqos import compute_aqos
        from facecast.adaptation.decision import aqos_to_xml

        aqos = aqos_to_xml(compute_aqos(data, args.output))
    write_bytes_atomic(args.output, data)
    rate = len(data) * 8 / seq.duration / 1000 if seq.duration > 0 else 0.0
    _print(f"wrote {args.output}  ({seq.n_frames} frames, {len(data)} bytes, {rate:.2f} kbit/s"
           f"{', scalable' if args.scalable else ''})")
    if gbsd is not None:
        write_bytes_atomic(args.gbsd, gbsd)
        _print(f"wrote {args.gbsd}  ({len(units)} units, {len(gbsd)} bytes)")
    if aqos is not None:
        aqos_path = aqos_path_for(Path(args.output))
        write_bytes_atomic(aqos_path, aqos)
        _print(f"wrote {aqos_path}  (AQoS: bitrate, cost and quality per LoA and frame rate)")
    return 0


def check_outputs(outputs: list, inputs: list) -> None:
    """Refuse, before anything is written, outputs that are folders, that name one file twice,
    or that would overwrite an input."""
    seen: dict[Path, str] = {}
    for name in inputs:
        seen[Path(name).resolve()] = f"the input {name}"
    for name in outputs:
        path = Path(name)
        if path.is_dir():
            raise FacecastError(f"{name}: is a folder; expected a file to write")
        key = path.resolve()
        if key in seen:
            raise FacecastError(f"{name}: is also {seen[key]}; give each output its own file")
        seen[key] = f"the output {name}"


def aqos_path_for(stream: Path) -> Path:
    """Where the AQoS of a stream lives: beside it, STEM.aqos.xml."""
    return stream.with_name(stream.stem + ".aqos.xml")


# ---------------------------------------------------------------------- adapt
def cmd_adapt(args: argparse.Namespace) -> int:
    """Adapt a scalable FAP stream to a device's context (MPEG-21 DIA)."""
    from facecast.adaptation.context import read_context
    from facecast.adaptation.engine import adapt, parse_loa
    from facecast.fileio import write_bytes_atomic

    if args.fps is not None and not args.fps > 0:
        raise FacecastError(f"--fps {args.fps:g}: a frame rate must be positive")
    from facecast.adaptation.decision import aqos_from_xml

    loa = parse_loa(args.loa) if args.loa else None
    source, gbsd_path = Path(args.input), Path(args.gbsd)
    check_outputs([args.output] + ([args.gbsd_out] if args.gbsd_out else []),
                  [args.input, args.gbsd] + ([args.aqos] if args.aqos else []))
    context = read_context(args.context)
    data, gbsd = source.read_bytes(), gbsd_path.read_bytes()
    aqos_file = Path(args.aqos) if args.aqos else aqos_path_for(source)
    aqos = aqos_from_xml(aqos_file.read_bytes(), aqos_file) if aqos_file.is_file() else None
    if aqos is None and args.aqos:
        raise FacecastError(f"{aqos_file}: no such file")
    result = adapt(data, gbsd, context, aqos=aqos, loa=loa, fps=args.fps,
                   stylesheet=args.stylesheet, bitstream_uri=Path(args.output).name,
                   path=source, gbsd_path=gbsd_path)
    if aqos is None:
        _print(f"note: no {aqos_file.name} beside the stream: its AQoS was measured now")
    if args.explain:
        _print(*result.decision.explanation)
    write_bytes_atomic(args.output, result.bitstream)
    if args.gbsd_out:
        write_bytes_atomic(args.gbsd_out, result.gbsd)
    duration = float(result.aqos.attributes.get("duration", "0") or 0)
    rate = len(result.bitstream) * 8 / duration / 1000 if duration > 0 else 0.0
    chosen = ", ".join(f"{k} {v}" for k, v in result.summary().items())
    _print(f"wrote {args.output}  ({len(result.bitstream)} of {len(data)} bytes, "
           f"{rate:.2f} kbit/s; {context.name}: {chosen}"
           f"{'' if result.decision.feasible else '; no choice met every limit'})")
    if args.gbsd_out:
        _print(f"wrote {args.gbsd_out}  (the adapted stream's gBSD)")
    return 0


def cmd_decode(args: argparse.Namespace) -> int:
    """Decode a binary FAP bitstream to an ASCII .fap file."""
    from facecast.codec.fap_text import write_fap
    from facecast.codec.fba import read_fba

    seq = read_fba(args.input)
    write_fap(seq, args.output)
    _print(f"wrote {args.output}  ({seq.n_frames} frames at {seq.fps:g} fps, "
           f"{len(seq.active_faps())} FAPs)")
    return 0


# ---------------------------------------------------------------------- fat, pose
def cmd_fat(args: argparse.Namespace) -> int:
    """Build a face definition with automatic animation tables from meshes and feature points."""
    from facecast.animation.fat import build_fat
    from facecast.codec.face_xml import write_face
    from facecast.codec.feature_point_file import read_feature_points
    from facecast.codec.mesh_files import MeshFileError, load_meshes
    from facecast.model.face_model import FaceModel

    meshes = []
    for name in args.mesh:
        try:
            meshes += load_meshes(name)
        except MeshFileError as exc:
            raise FacecastError(f"{name}: {exc}") from None
    names = [m.name for m in meshes]
    skin = args.skin or ("skin" if "skin" in names else
                         max(meshes, key=lambda m: m.n_faces).name)
    if skin not in names:
        raise FacecastError(f"--skin {skin!r}: the meshes are {', '.join(names)}")
    points = read_feature_points(args.points, default_mesh=skin,
                                 meshes={m.name: m.n_vertices for m in meshes})
    face = FaceModel(meshes, points, name=args.name or Path(args.mesh[0]).stem)
    try:
        _ = face.fapu
    except FacecastError as exc:
        raise FacecastError(f"{args.points}: {exc} (bind it in the feature point file)"
                            ) from None
    face, report = build_fat(face)
    write_face(face, args.output)
    _print(f"wrote {args.output}  ({len(face.meshes)} meshes, {face.n_vertices} vertices, "
           f"{len(face.feature_points)} feature points, tables for {len(report.built)} FAPs)")
    for fap, why in sorted(report.skipped.items()):
        print(f"note: no table for FAP {fap}: {why}", file=sys.stderr)
    return 0


def _parse_fap_setting(text: str) -> tuple[int, float]:
    from facecast.mpeg4.faps import fap

    key, sep, value = text.partition("=")
    if not sep:
        raise FacecastError(f"--fap {text!r}: expected NUMBER=VALUE, such as 3=400")
    try:
        f = fap(key)
    except FacecastError as exc:
        raise FacecastError(f"--fap {text!r}: {exc}") from None
    if f.is_high_level:
        raise FacecastError(f"--fap {text!r}: FAP 1 and 2 are set with --viseme and "
                            "--expression")
    try:
        number = float(value)
    except ValueError:
        raise FacecastError(f"--fap {text!r}: {value!r} is not a number") from None
    if not math.isfinite(number):
        raise FacecastError(f"--fap {text!r}: the value must be finite")
    return f.number, number


def _int_fields(text: str, option: str, maxima: tuple[int, ...]) -> list[int]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(maxima) or not all(p.isascii() and p.isdigit() for p in parts):
        raise FacecastError(f"{option} {text!r}: expected {len(maxima)} whole numbers "
                            "separated by commas")
    values = [int(p) for p in parts]
    for value, top in zip(values, maxima, strict=True):
        if value > top:
            raise FacecastError(f"{option} {text!r}: {value} is above {top} "
                                f"(limits {', '.join(map(str, maxima))})")
    return values


def cmd_pose(args: argparse.Namespace) -> int:
    """Write the face deformed by FAP values or by one frame of an animation."""
    from facecast.animation.engine import Deformer
    from facecast.animation.fat import build_fat
    from facecast.codec.face_xml import read_face
    from facecast.codec.mesh_files import save_meshes
    from facecast.model.face_model import Mesh
    from facecast.model.fap_sequence import FapSequence

    face = read_face(args.face)
    if not face.tables:
        face, _ = build_fat(face)
        print(f"note: {args.face} has no animation tables; built them automatically",
              file=sys.stderr)
    if args.animation:
        seq = _read_animation(Path(args.animation))
        if not -seq.n_frames <= args.frame < seq.n_frames:
            raise FacecastError(f"--frame {args.frame}: {args.animation} has frames "
                                f"0..{seq.n_frames - 1}")
        seq = seq[args.frame]
    else:
        if args.frame:
            raise FacecastError("--frame needs an animation file")
        seq = FapSequence.zeros(1, active=())
    for setting in args.fap or ():
        number, value = _parse_fap_setting(setting)
        seq.values[0, number - 1] = value
        seq.mask[0, number - 1] = True
    if args.viseme:
        seq.visemes[0] = _int_fields(args.viseme, "--viseme", VISEME_FIELD_MAX[:3]) + [0]
        seq.mask[0, 0] = True
    if args.expression:
        seq.expressions[0] = _int_fields(args.expression, "--expression",
                                         EXPRESSION_FIELD_MAX[:4]) + [0, 0]
        seq.mask[0, 1] = True
    seq = FapSequence(seq.values, seq.mask, seq.fps, seq.name, visemes=seq.visemes,
                      expressions=seq.expressions)
    deformer = Deformer(face)
    positions = deformer.deform_batch(deformer.effective_values(seq))[0]
    parts = deformer.mesh_positions(positions)
    meshes = [Mesh(name, parts[name], m.faces, colors=m.colors)
              for name, m in face.meshes.items()]
    save_meshes(meshes, args.output)
    active = ", ".join(str(n) for n in seq.active_faps()) or "none"
    _print(f"wrote {args.output}  (FAPs {active})")
    return 0


def _read_animation(path: Path):
    from facecast.codec.fap_text import read_fap

    if not path.exists():
        raise FacecastError(f"{path}: no such file")
    return read_fap(path)


# ---------------------------------------------------------------------- demo
def cmd_demo(args: argparse.Namespace) -> int:
    """Run the main job on the built-in default face."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.context import PROFILES
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.engine import adapt
    from facecast.animation.fat import build_fat
    from facecast.codec.face_xml import face_to_xml
    from facecast.codec.fap_text import format_fap
    from facecast.codec.fba.encoder import encode_fba
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.fileio import write_bytes_atomic, write_text_atomic
    from facecast.model.default_face import default_face
    from facecast.model.demo_animation import demo_animation
    from facecast.mpeg4.loa import ADAPTABLE, REGIONS

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise FacecastError(f"{out}: --out must be a folder, and this is a file")
    # The face, animation and streams are computed before the first file is written; the
    # pictures (videos, SVG) come last, each file written atomically.
    face, report = build_fat(default_face(triangles=args.triangles))
    face_xml = face_to_xml(face)
    anim = demo_animation()
    anim_text = format_fap(anim)
    plain = encode_fba(anim, plane_start_codes=True)
    scalable, scalable_units = encode_scalable(anim,
                                               segment_frames=anim.n_frames + anim.n_frames % 2)
    streams = [("demo", plain, _plain_units(plain, 25)),
               ("demo-scalable", scalable, scalable_units)]
    aqos = compute_aqos(scalable)
    scalable_gbsd = gbsd_bytes(scalable_units, bitstream_uri="demo-scalable.fba")
    adapted = [(profile, adapt(scalable, scalable_gbsd, profile, aqos=aqos,
                               bitstream_uri=f"demo-{profile}.fba")) for profile in PROFILES]
    face_path, anim_path = out / "face.xml", out / "demo.fap"
    write_bytes_atomic(face_path, face_xml)
    units = face.fapu
    entries = sum(len(m.coord_index) for t in face.tables for m in t.meshes)
    _print(f"wrote {face_path}  (default face: {face.n_vertices} vertices, {face.n_faces} "
           f"triangles, {len(face.feature_points)} feature points; MW0={units.MW:.4g}, "
           f"MNS0={units.MNS:.4g}; automatic tables for {len(report.built)} FAPs, "
           f"{entries} FaceDefMesh vertex entries)")
    write_text_atomic(anim_path, anim_text)
    _print(f"wrote {anim_path}  ({anim.n_frames} frames at {anim.fps:g} fps, "
           f"{len(anim.active_faps())} FAPs: smile, blinks, jaw, eyebrows, head nod, gaze)")
    for name, data, units in streams:
        write_bytes_atomic(out / f"{name}.fba", data)
        write_bytes_atomic(out / f"{name}.gbsd.xml",
                           gbsd_bytes(units, bitstream_uri=f"{name}.fba"))
        _print(f"wrote {out / (name + '.fba')} and {name}.gbsd.xml  ({len(data)} bytes, "
               f"{len(data) * 8 / anim.duration / 1000:.2f} kbit/s, {len(units)} gBSD units)")
    write_bytes_atomic(out / "demo-scalable.aqos.xml", aqos_to_xml(aqos))
    rows = [("profile", *(REGIONS[r] for r in ADAPTABLE), "fps", "bytes", "kbit/s")]
    for profile, result in adapted:
        write_bytes_atomic(out / f"demo-{profile}.fba", result.bitstream)
        summary = result.summary()
        rows.append((profile, *(summary[REGIONS[r]] for r in ADAPTABLE), summary["fps"],
                     str(len(result.bitstream)),
                     f"{len(result.bitstream) * 8 / anim.duration / 1000:.2f}"))
    _print(f"wrote demo-scalable.aqos.xml and demo-PROFILE.fba adapted from demo-scalable.fba "
           f"for each device profile ({', '.join(PROFILES)}):")
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        _print("  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)))
    _demo_players(out, face, anim)
    return 0


def _demo_players(out: Path, face, anim) -> None:
    """The demo's pictures: 3D and warped 2D videos, animated and Gouraud SVG, index.html."""
    from facecast.animation.fat import build_fat
    from facecast.fileio import write_text_atomic
    from facecast.model.default_face import default_face
    from facecast.player.face2d import build_face2d, write_face2d
    from facecast.player.render3d import render_animation
    from facecast.player.svg import animated_svg, gouraud_svg
    from facecast.player.video import write_video
    from facecast.player.warp2d import render_animation as render_2d

    frames = list(render_animation(face, anim, 640, 480, "frontal"))
    for name in ("demo.mp4", "demo.webm"):
        write_video(frames, out / name, anim.fps)
    _print(f"wrote {out / 'demo.mp4'} and demo.webm  (3D, software renderer: "
           f"{len(frames)} frames, 640x480)")
    face2d = build_face2d(face, 640, 480)
    write_face2d(face2d, out / "face-2d.xml")
    frames = list(render_2d(face2d, anim))
    for name in ("demo-2d.mp4", "demo-2d.webm"):
        write_video(frames, out / name, anim.fps)
    _print(f"wrote {out / 'face-2d.xml'} (the 2D face, with its portrait layers) and "
           f"demo-2d.mp4, demo-2d.webm  (warped 2D: {len(frames)} frames)")
    del frames
    small, _ = build_fat(default_face(triangles=500))
    svg = animated_svg(small, anim, (480, 360))
    write_text_atomic(out / "demo.svg", svg.text)
    _print(f"wrote {out / 'demo.svg'}  (animated SVG: {svg.summary()})")
    still = gouraud_svg(small, anim, anim.n_frames // 2, (480, 360))
    write_text_atomic(out / "demo-gouraud.svg", still)
    _print(f"wrote {out / 'demo-gouraud.svg'}  (Gouraud-shaded still of frame "
           f"{anim.n_frames // 2}, {len(still.encode()) / 1000:,.1f} KB)")
    write_text_atomic(out / "index.html", _DEMO_PAGE)
    _print(f"wrote {out / 'index.html'}  (the four side by side: open it in a browser)")


_DEMO_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>facecast demo</title>
<style>
body { font-family: sans-serif; background: #1c1f26; color: #ddd; margin: 1.5em; }
.row { display: flex; flex-wrap: wrap; gap: 1.2em; }
figure { margin: 0; } figcaption { margin-top: .4em; font-size: 90%; }
video, img, object { width: 480px; height: 360px; background: #262a32; display: block; }
a { color: #9cf; }
</style></head><body>
<h1>facecast demo</h1>
<p>The same 5-second animation (<code>demo.fap</code>) on the built-in face, four ways.</p>
<div class="row">
<figure><video src="demo.webm" autoplay loop muted playsinline></video>
<figcaption>3D, facecast's software renderer (<a href="demo.mp4">MP4</a>)</figcaption></figure>
<figure><video src="demo-2d.webm" autoplay loop muted playsinline></video>
<figcaption>Warped 2D portrait for weak devices (<a href="demo-2d.mp4">MP4</a>,
<a href="face-2d.xml">2D face</a>)</figcaption></figure>
<figure><object data="demo.svg" type="image/svg+xml"></object>
<figcaption>Animated SVG, about 500 triangles, flat-shaded per frame
(<a href="demo.svg">SVG</a>)</figcaption></figure>
<figure><object data="demo-gouraud.svg" type="image/svg+xml"></object>
<figcaption>Gouraud-shaded SVG still (<a href="demo-gouraud.svg">SVG</a>)</figcaption>
</figure>
</div></body></html>
"""


# ---------------------------------------------------------------------- parser
Command = Callable[[argparse.Namespace], int]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the facecast command and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="facecast",
        description="MPEG-4 face animation: FAP files, face definitions, codec and adaptation.")
    parser.add_argument("--version", action="version", version=f"facecast {facecast.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")

    p = sub.add_parser("info", help="describe a .fap, .fba, gBSD or face definition file",
                       description="Describe a .fap animation, an .fba bitstream, its gBSD "
                       "(.gbsd.xml) or a face definition file.")
    p.add_argument("file", help="a .fap, .fba, .gbsd.xml or face definition .xml file")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("encode", help="encode a .fap file as an .fba bitstream (and its gBSD)",
                       description="Encode a .fap animation as a binary MPEG-4 FAP bitstream.")
    p.add_argument("input", metavar="IN.fap")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fba")
    p.add_argument("--gbsd", metavar="OUT.gbsd.xml", help="also write the stream's gBSD")
    p.add_argument("--coding", choices=("arithmetic", "dct"), default="arithmetic")
    p.add_argument("--quant", type=int, default=1, help="fap_quant, the quantiser scale 1..31")
    p.add_argument("--intra", type=int, default=0,
                   help="an intra frame every N frames (0: the first only)")
    p.add_argument("--scalable", action="store_true",
                   help="the layout an adaptation node can trim by byte copying")
    p.add_argument("--segment-frames", type=int, default=500,
                   help="frames per segment (scalable) or per gBSD unit (plain)")
    p.set_defaults(func=cmd_encode)

    p = sub.add_parser("adapt", help="adapt a scalable .fba stream to a device (MPEG-21 DIA)",
                       description=cmd_adapt.__doc__)
    p.add_argument("input", help="the scalable .fba stream")
    p.add_argument("--gbsd", required=True, help="its gBSD (written by facecast encode --gbsd)")
    p.add_argument("--context", required=True,
                   help="a UED file or a profile: pc, laptop, pda, phone-svg, thin-link")
    p.add_argument("-o", "--output", required=True, help="the adapted .fba stream")
    p.add_argument("--gbsd-out", help="also write the adapted stream's gBSD")
    p.add_argument("--explain", action="store_true",
                   help="print the candidates the decision rejected and why")
    p.add_argument("--loa", help="override: a level (high, medium, low, verylow) or per region, "
                   "e.g. jaw=high,eyes=low")
    p.add_argument("--fps", type=float, help="override: the frame rate (full or half)")
    p.add_argument("--aqos", help="the stream's AQoS (default: STEM.aqos.xml beside it)")
    p.add_argument("--stylesheet", help="an XSLT of your own instead of the packaged one")
    p.set_defaults(func=cmd_adapt)

    p = sub.add_parser("decode", help="decode an .fba bitstream to a .fap file",
                       description="Decode a binary MPEG-4 FAP bitstream (.fba) to ASCII .fap.")
    p.add_argument("input", metavar="IN.fba")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fap")
    p.set_defaults(func=cmd_decode)

    p = sub.add_parser("fat", help="build a face definition with automatic animation tables",
                       description="Build a face definition (.xml) from meshes and a feature "
                       "point file, with animation tables computed from them.")
    p.add_argument("mesh", nargs="+", metavar="MESH",
                   help="mesh files (OBJ, PLY, glTF, GLB); scene nodes become named meshes")
    p.add_argument("--points", required=True, metavar="POINTS",
                   help="feature point file: 'ID [MESH] VERTEX' lines, or JSON")
    p.add_argument("-o", "--output", required=True, metavar="FACE.xml")
    p.add_argument("--skin", help="name of the skin mesh (default: 'skin', else the largest)")
    p.add_argument("--name", help="name of the face")
    p.set_defaults(func=cmd_fat)

    p = sub.add_parser("pose", help="write the face deformed by FAP values or a frame",
                       description="Deform a face definition by FAP values (--fap) or by one "
                       "frame of an animation and write the meshes (OBJ, PLY or GLB).")
    p.add_argument("face", metavar="FACE.xml")
    p.add_argument("animation", nargs="?", metavar="ANIM.fap")
    p.add_argument("--frame", type=int, default=0, help="frame index in ANIM (from 0)")
    p.add_argument("--fap", action="append", metavar="N=VALUE",
                   help="set FAP N (number or name) to VALUE in FAPU; repeatable")
    p.add_argument("--viseme", metavar="V1,V2,BLEND", help="FAP 1: two visemes and a blend")
    p.add_argument("--expression", metavar="E1,I1,E2,I2",
                   help="FAP 2: two expressions with intensities")
    p.add_argument("-o", "--output", required=True, metavar="POSE.obj")
    p.set_defaults(func=cmd_pose)

    p = sub.add_parser("demo", help="write the built-in face and a demo animation",
                       description="Run the main job on the built-in default face.")
    p.add_argument("--out", default="facecast-demo", help="output folder (default ./facecast-demo)")
    p.add_argument("--triangles", type=int, default=10_000,
                   help="resolution of the default face (default 10000)")
    p.set_defaults(func=cmd_demo)
    from facecast.adaptation.client import add_fetch_parser
    from facecast.adaptation.server import add_serve_parser
    from facecast.player.face2d import add_face2d_parser
    from facecast.player.svg import add_svg_parser
    from facecast.player.video import add_render_parser
    from facecast.player.window import add_play_parser

    add_render_parser(sub)
    add_play_parser(sub)
    add_face2d_parser(sub)
    add_svg_parser(sub)
    add_serve_parser(sub)
    add_fetch_parser(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings (a clamped value, a frame count that disagrees) as one line each."""
    print(f"facecast: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the facecast command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return int(args.func(args) or 0)
    except FacecastError as exc:
        print(f"facecast: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"facecast: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
