"""What each step of a batch makes: the library's encoders, simplifier, packager, adapters and
players composed, returning the files to write and the decision that chose them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from facecast.codec.formats import CODEC_FORMATS, FormatRegistry, Source
from facecast.errors import FacecastError

__all__ = ["PREVIEW_TRIANGLES", "STEPS", "Made", "StepInput", "face_levels"]

#: The triangles of the built-in default face that animations without a face are previewed on
#: (as the browser player shows plain streams)
PREVIEW_TRIANGLES = 2000


@dataclass
class StepInput:
    """What a step works on: the catalogue files' bytes (by absolute path, each with the name
    messages give it), the output folder, the files it writes (absolute) and its options."""

    sources: list[Source]
    out_dir: Path
    reads: list[Path]
    outputs: list[Path]
    profile: str | None
    params: dict[str, str]


@dataclass
class Made:
    """A step's result: the files to write (absolute path -> bytes; all or none), the files
    it wrote itself (a video) and the decision (the adaptation summary), if any."""

    files: dict[Path, bytes] = field(default_factory=dict)
    written: list[Path] = field(default_factory=list)
    decision: dict | None = None


def _codec_formats() -> FormatRegistry:
    return FormatRegistry(CODEC_FORMATS)


def _animation(source: Source):
    seq = _codec_formats().load(source, "fap", "fba", reader="batch")
    if seq.n_frames == 0:
        raise FacecastError(f"{source.name}: the animation has no frame to encode")
    return seq


def _options(job: StepInput, scalable: bool):
    from facecast.codec.fba.syntax import EncodeOptions, EncoderOptionError

    try:
        return EncodeOptions(plane_start_codes=True,
                             segment_frames=int(job.params["segment_frames"]) if scalable
                             else 500)
    except EncoderOptionError as exc:
        raise FacecastError(exc.worded("segment_frames")) from None


def encode_plain(job: StepInput) -> Made:
    """The plain stream with plane start codes and its gBSD (units of segment_frames)."""
    from facecast.codec.fba.codings import coding_named
    from facecast.codec.fba.plain import plain_units
    from facecast.codec.gbsd import gbsd_bytes

    seq = _animation(job.sources[0])
    options = _options(job, scalable=False)
    data = coding_named(options.coding).encode(seq, options)
    units = plain_units(data, int(job.params["segment_frames"]))
    stream, gbsd = job.outputs
    return Made({stream: data, gbsd: gbsd_bytes(units, bitstream_uri=stream.name)})


def encode_scalable(job: StepInput) -> Made:
    """The scalable stream, its gBSD and its AQoS."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.codec.fba.scalable import write_scalable
    from facecast.codec.gbsd import gbsd_bytes

    seq = _animation(job.sources[0])
    data, units = write_scalable(seq, _options(job, scalable=True))
    stream, gbsd, aqos = job.outputs
    return Made({stream: data, gbsd: gbsd_bytes(units, bitstream_uri=stream.name),
                 aqos: aqos_to_xml(compute_aqos(data, stream))})


def face_levels(text: str, n_triangles: int) -> list[int]:
    """Triangle counts from "N,N,..." (counts) or "P%,P%,..." (shares of the face's own)."""
    counts = set()
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            count = (round(n_triangles * float(part[:-1]) / 100) if part.endswith("%")
                     else int(part))
        except ValueError:
            raise FacecastError(f"levels {text}: expected triangle counts (1000,5000) or "
                                "shares of the face (10%,40%,100%)") from None
        if count <= 0:
            raise FacecastError(f"levels {text}: {part} is no triangle count above 0")
        counts.add(min(count, n_triangles))
    if not counts:
        raise FacecastError(f"levels {text}: no level given")
    return sorted(counts)


def lod(job: StepInput) -> Made:
    """The face as a scalable .fdp stream with its gBSD and AQoS (a .fdp face: rewritten with
    them as it is)."""
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.codec.fdp import fdp_gbsd, write_fdp

    source = job.sources[0]
    found = _codec_formats().identify(source)
    if found is not None and found.name == "fdp":
        scalable = _codec_formats().load(source, "fdp", reader="batch")
    else:
        from facecast.geometry.lod import measure_levels, scalable_face

        face = _codec_formats().load(source, "face", reader="batch")
        counts = face_levels(job.params["levels"], face.n_faces)
        scalable = measure_levels(scalable_face(face, counts,
                                                placement=job.params["placement"]))
    data, units = write_fdp(scalable)
    stream, gbsd, aqos = job.outputs
    return Made({stream: data, gbsd: fdp_gbsd(units, stream.name),
                 aqos: aqos_to_xml(mesh_aqos(data, stream))})


def _summary(summary: Mapping[str, str], feasible: bool) -> dict:
    return {**summary, "feasible": bool(feasible)}


def adapt_animation(job: StepInput) -> Made:
    """The scalable stream adapted to the profile alone (no face): the stream and its gBSD."""
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.engine import adapt

    stream, gbsd, aqos = job.reads
    out, out_gbsd = job.outputs
    result = adapt(stream.read_bytes(), gbsd.read_bytes(), job.profile,
                   aqos=aqos_from_xml(aqos.read_bytes(), aqos), bitstream_uri=out.name,
                   path=stream, gbsd_path=gbsd)
    return Made({out: result.bitstream, out_gbsd: result.gbsd},
                decision=_summary(result.summary(), result.decision.feasible))


def adapt_face(job: StepInput) -> Made:
    """A face no animation goes with, cut to the mesh level the profile allows."""
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.joint import face_decide
    from facecast.adaptation.mesh import adapt_fdp

    stream, gbsd, aqos = job.reads
    (out,) = job.outputs
    joint = face_decide(aqos_from_xml(aqos.read_bytes(), aqos), job.profile)
    cut, _ = adapt_fdp(stream.read_bytes(), gbsd.read_bytes(),
                       int(joint.decision.values["MESH_LEVEL"]), path=stream, gbsd_path=gbsd)
    return Made({out: cut}, decision=_summary(joint.summary(), joint.decision.feasible))


def package(job: StepInput) -> Made:
    """The Digital Item of the animation's scalable stream and its face's .fdp stream."""
    from facecast.adaptation.didl import item_to_xml, package_item

    stream = job.reads[0]
    face = job.reads[3]
    (out,) = job.outputs
    item = package_item(out, face, stream)
    return Made({out: item_to_xml(item)})


def adapt_item(job: StepInput) -> Made:
    """The Digital Item adapted with one decision: the face cut, the animation adapted, the
    animation's gBSD and the adapted item."""
    from facecast.adaptation.didl import item_to_xml, read_item
    from facecast.adaptation.joint import adapt_item as adapt_joint

    (item_path,) = job.reads
    face, anim, anim_gbsd, out_item = job.outputs
    item = read_item(item_path)
    result = adapt_joint(item, item_path.parent, job.profile, item_path=item_path,
                         animation_name=anim.name)
    adapted = result.item(item.id, {"face": face.name, "animation": anim.name,
                                    "animation_gbsd": anim_gbsd.name})
    return Made({face: result.face, anim: result.animation, anim_gbsd: result.animation_gbsd,
                 out_item: item_to_xml(adapted)},
                decision=_summary(result.summary(), result.joint.decision.feasible))


def _face_for_preview(path: Path):
    """The finest level of the adapted face, with animation tables (built if it has none)."""
    from facecast.animation.fat import build_fat

    scalable = _codec_formats().load(Source.file(path), "fdp", reader="batch")
    face = scalable.level(scalable.n_levels - 1)
    if not face.tables:
        face, _ = build_fat(face)
    return face


def preview(job: StepInput) -> Made:
    """The adapted animation on the adapted face as the profile shows it: an MP4 of the 3D
    renderer or of the 2D portrait, or an animated SVG."""
    return _render_preview(_face_for_preview(job.reads[0]), job.reads[1], job)


def preview_default(job: StepInput) -> Made:
    """The adapted animation (of an animation without a face) as the profile shows it, on the
    built-in default face at PREVIEW_TRIANGLES triangles."""
    from facecast.animation.fat import build_fat
    from facecast.model.default_face import default_face

    face, _ = build_fat(default_face(triangles=PREVIEW_TRIANGLES))
    return _render_preview(face, job.reads[0], job)


def _render_preview(face, anim_path: Path, job: StepInput) -> Made:
    from facecast.codec.fba.codings import decode_fba

    (out,) = job.outputs
    seq = decode_fba(anim_path.read_bytes(), anim_path)
    width, height = (int(v) for v in job.params["size"].split("x"))
    kind = job.params["kind"]
    if kind == "svg":
        from facecast.player.svg import animated_svg

        text = animated_svg(face, seq, (width, height), raw=False).text
        return Made({out: text.encode("utf-8")})
    from facecast.player.video import write_video

    if kind == "mp4-2d":
        from facecast.player.face2d_build import build_face2d
        from facecast.player.warp2d import render_animation

        frames = render_animation(build_face2d(face, width, height), seq, width, height)
    else:
        from facecast.player.render3d import render_animation

        frames = render_animation(face, seq, width, height)
    write_video(frames, out, seq.fps)  # atomic itself (checked, then renamed into place)
    return Made(written=[out])


#: The function of each step.
STEPS: dict[str, Callable[[StepInput], Made]] = {
    "encode-plain": encode_plain,
    "encode-scalable": encode_scalable,
    "lod": lod,
    "adapt": adapt_animation,
    "adapt-face": adapt_face,
    "package": package,
    "adapt-item": adapt_item,
    "preview": preview,
    "preview-default": preview_default,
}
