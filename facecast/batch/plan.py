"""The task graph of a batch: one task per file per step (and per profile), with the
outputs each writes (relative to the output folder) and the tasks it waits for."""

from __future__ import annotations

from dataclasses import dataclass, field

from facecast.batch.catalogue import Animation, Catalogue, Face

__all__ = ["PREVIEW_KINDS", "Options", "Task", "build_plan", "item_name", "preview_kind"]

#: What a preview is, by the rendering modes a profile lists (first match): an MP4 of the 3D
#: renderer, an MP4 of the warped 2D portrait, an animated SVG.
PREVIEW_KINDS = (("3d", "mp4-3d"), ("2d", "mp4-2d"), ("svg", "svg"))


@dataclass(frozen=True)
class Options:
    """The choices of a batch that change its outputs."""

    profiles: tuple[str, ...] = ("pc", "phone-svg")
    render: bool = False
    preview_size: tuple[int, int] = (320, 240)
    levels: str | None = None          # a face definition's triangle counts; None: 10/40/100 %
    placement: str = "optimal"
    segment_frames: int = 500

    def params(self, step: str) -> tuple[tuple[str, str], ...]:
        """The options a step's outputs depend on, as (name, value) pairs."""
        if step in ("encode-plain", "encode-scalable"):
            return (("segment_frames", str(self.segment_frames)),)
        if step == "lod":
            return (("levels", self.levels or "10%,40%,100%"), ("placement", self.placement))
        if step == "preview":
            return (("size", f"{self.preview_size[0]}x{self.preview_size[1]}"),)
        return ()


@dataclass(frozen=True)
class Task:
    """One unit of work: ``step`` on the catalogue files ``inputs`` (absolute paths; the
    manifest hashes them), reading ``reads`` and writing ``outputs`` (both relative to the
    output folder), after the tasks ``deps``."""

    key: str
    step: str
    source: str                      # the input as the manifest names it
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    deps: tuple[str, ...] = ()
    reads: tuple[str, ...] = ()
    profile: str | None = None
    params: tuple[tuple[str, str], ...] = field(default=())
    face_source: str | None = None   # the face's input name, for a task that uses one


def item_name(animation: Animation) -> str:
    """The Digital Item of an animation and its face: at the top of the output folder (the
    one folder above both streams), named by the animation's key."""
    return animation.key.replace("/", ".") + ".didl.xml"


def preview_kind(profile: str) -> str:
    """The preview a profile gets, by the rendering modes its UED lists."""
    from facecast.adaptation.context import read_context

    modes = read_context(profile).rendering
    for mode, kind in PREVIEW_KINDS:
        if not modes or mode in modes:
            return kind
    return "mp4-3d"


def _stem(key: str) -> str:
    return key.rsplit("/", 1)[-1]


def _face_tasks(face: Face, options: Options, alone: bool) -> list[Task]:
    stem = _stem(face.key)
    base = f"{face.key}/{stem}"
    lod = Task(f"lod {face.shown}", "lod", face.shown, (str(face.path),),
               (f"{base}.fdp", f"{base}.gbsd.xml", f"{base}.aqos.xml"),
               params=options.params("lod"))
    tasks = [lod]
    if alone:  # a face no animation goes with is adapted on its own
        for profile in options.profiles:
            tasks.append(Task(f"adapt {profile} {face.shown}", "adapt-face", face.shown,
                              (str(face.path),), (f"{face.key}/{profile}/{stem}.fdp",),
                              deps=(lod.key,), reads=lod.outputs, profile=profile,
                              params=lod.params))
    return tasks


def _animation_tasks(anim: Animation, options: Options,
                     lods: dict[str, Task]) -> list[Task]:
    stem = _stem(anim.key)
    base = f"{anim.key}/{stem}"
    inputs = (str(anim.path),)
    plain = Task(f"encode-plain {anim.shown}", "encode-plain", anim.shown, inputs,
                 (f"{base}.plain.fba", f"{base}.plain.gbsd.xml"),
                 params=options.params("encode-plain"))
    scalable = Task(f"encode-scalable {anim.shown}", "encode-scalable", anim.shown, inputs,
                    (f"{base}.fba", f"{base}.gbsd.xml", f"{base}.aqos.xml"),
                    params=options.params("encode-scalable"))
    tasks = [plain, scalable]
    face = anim.face
    package = None
    if face is not None:
        lod = lods[face.key]
        package = Task(f"package {anim.shown}", "package", anim.shown,
                       inputs + (str(face.path),), (item_name(anim),),
                       deps=(scalable.key, lod.key), reads=scalable.outputs + lod.outputs,
                       params=scalable.params + lod.params, face_source=face.shown)
        tasks.append(package)
    for profile in options.profiles:
        folder = f"{anim.key}/{profile}"
        if package is None:
            adapt = Task(f"adapt {profile} {anim.shown}", "adapt", anim.shown, inputs,
                         (f"{folder}/{stem}.fba", f"{folder}/{stem}.gbsd.xml"),
                         deps=(scalable.key,), reads=scalable.outputs, profile=profile,
                         params=scalable.params)
        else:
            face_stem = _stem(face.key)
            adapt = Task(f"adapt {profile} {anim.shown}", "adapt-item", anim.shown,
                         package.inputs,
                         (f"{folder}/{face_stem}.fdp", f"{folder}/{stem}.fba",
                          f"{folder}/{stem}.gbsd.xml", f"{folder}/{stem}.didl.xml"),
                         deps=(package.key,), reads=package.outputs, profile=profile,
                         params=package.params, face_source=face.shown)
        tasks.append(adapt)
        if options.render:
            kind = preview_kind(profile)
            suffix = ".svg" if kind == "svg" else ".mp4"
            preview_params = options.params("preview") + (("kind", kind),)
            if package is not None:
                tasks.append(Task(f"preview {profile} {anim.shown}", "preview", anim.shown,
                                  package.inputs, (f"{folder}/{stem}{suffix}",),
                                  deps=(adapt.key,), reads=adapt.outputs, profile=profile,
                                  params=package.params + preview_params,
                                  face_source=face.shown))
            else:  # on the built-in default face
                tasks.append(Task(f"preview {profile} {anim.shown}", "preview-default",
                                  anim.shown, inputs, (f"{folder}/{stem}{suffix}",),
                                  deps=(adapt.key,), reads=adapt.outputs, profile=profile,
                                  params=scalable.params + preview_params))
    return tasks


def build_plan(catalogue: Catalogue, options: Options) -> list[Task]:
    """Every task of a batch, each after the tasks it depends on: the faces' lod first, then
    per animation its encodes, its Digital Item (with a face), its adaptations per profile
    and (``render``) their previews, on the animation's face or else the built-in one."""
    used = {a.face.key for a in catalogue.animations if a.face is not None}
    tasks: list[Task] = []
    lods: dict[str, Task] = {}
    for face in catalogue.faces:
        made = _face_tasks(face, options, alone=face.key not in used)
        lods[face.key] = made[0]
        tasks += made
    for anim in catalogue.animations:
        tasks += _animation_tasks(anim, options, lods)
    return tasks
