"""One decision for a face and its animation: the mesh AQoS joined with the FAP stream's.

The FDP stream's AQoS (one decision pin ``MESH_LEVEL``, look-up tables ``TRIANGLES_MESH``,
``VERTICES_MESH``, ``BYTES_MESH``, ``ERROR_MESH``, ``HAUSDORFF_MESH`` over it) and the FAP
stream's (``LOA_<region>``, ``FPS``, ``BITRATE``, ``COST``, ``QUALITY`` ...) become one AQoS:
their pins and modules side by side, plus four stack functions that relate them to the
device (``JOINT_TERMS``):

* ``RENDER_RATE`` = TRIANGLES_MESH x FPS, the triangles drawn per second;
* ``STARTUP`` = BYTES_MESH x 8 / BANDWIDTH, the seconds the face takes to arrive before the
  animation starts (the mesh is sent once, so it is a start-up delay, not a share of the
  bitrate: amortising it over the clip would make it weigh on a short clip and vanish on a
  long one, while the user waits the same);
* ``ERROR_PX`` = ERROR_MESH x FACE_PIXELS, the level's mean geometric error (relative to the
  face's bounding-box diagonal) in pixels, the face's diagonal shown across the display's
  shorter side;
* ``VISIBLE_ERROR`` = max(ERROR_PX, DISPLAY_TOLERANCE): below half a pixel a finer mesh looks
  the same, so it buys nothing.

The joint UCD (facecast/schemas/ucd/joint.xml) limits them and orders the goals. The optimiser
is the generic one (``decision.decide``): a mesh level is one more pin and table.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from facecast.adaptation import decision as dec
from facecast.adaptation.didl import DigitalItem, ItemDecision, Stream, resolve_ref
from facecast.errors import FileLocatedError

__all__ = ["DISPLAY_TOLERANCE", "FACE_FPS", "JOINT_TERMS", "MESH_PIN", "MESH_TABLES", "AdaptedItem",
           "JointDecision", "JointError", "adapt_item", "adapt_parts", "face_decide", "face_ucd",
           "item_aqos", "join_aqos", "joint_aqos", "joint_decide", "joint_ucd", "trade_lines"]

#: The mesh AQoS's decision pin and its look-up tables' outputs (the fdpstream contract).
MESH_PIN = "MESH_LEVEL"
MESH_TABLES = ("TRIANGLES_MESH", "VERTICES_MESH", "BYTES_MESH", "ERROR_MESH", "HAUSDORFF_MESH")
#: A geometric error the display cannot show, in pixels.
DISPLAY_TOLERANCE = 0.5
#: The stack functions that join the two AQoS to the device: (output, unit, program).
JOINT_TERMS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("RENDER_RATE", "triangles/s", ("TRIANGLES_MESH", "FPS", "mul")),
    ("STARTUP", "s", ("BYTES_MESH", "8", "mul", "BANDWIDTH", "div")),
    ("ERROR_PX", "px", ("ERROR_MESH", "FACE_PIXELS", "mul")),
    ("VISIBLE_ERROR", "px", ("ERROR_PX", f"{DISPLAY_TOLERANCE:g}", "max")),
)
#: The frame rate a face adapted alone is assumed to be animated at (MPEG-4's usual 25 fps).
FACE_FPS = 25.0
_JOINT_INPUTS = ("BANDWIDTH", "FACE_PIXELS", "TRIANGLE_RATE", "STARTUP_DELAY")


class JointError(FileLocatedError):
    """AQoS descriptions that cannot be joined, or an item that cannot be adapted."""


def join_aqos(*parts: dec.Aqos) -> dec.Aqos:
    """The pins and modules of several AQoS side by side (inputs may be shared)."""
    pins: dict[str, dec.Pin] = {}
    modules: list = []
    for part in parts:
        for pin in part.pins.values():
            seen = pins.get(pin.id)
            if seen is not None and not (seen.kind == pin.kind == "input"):
                raise JointError(f"the pin {pin.id} is in two of the AQoS joined: they cannot "
                                 "be decided together")
            pins[pin.id] = pin
        modules += part.modules
    return dec.Aqos(pins, modules, {})


def joint_aqos(animation: dec.Aqos, mesh: dec.Aqos) -> dec.Aqos:
    """The FAP stream's AQoS and the mesh AQoS joined, with the joint terms (JOINT_TERMS)."""
    if MESH_PIN not in mesh.pins or mesh.pins[MESH_PIN].kind != "decision":
        raise JointError(f"the face's AQoS has no decision pin {MESH_PIN}")
    missing = [t for t in ("TRIANGLES_MESH", "BYTES_MESH", "ERROR_MESH") if t not in mesh.pins]
    if missing:
        raise JointError(f"the face's AQoS has no {', '.join(missing)}")
    if "FPS" not in animation.pins:
        raise JointError("the animation's AQoS has no decision pin FPS")
    joined = join_aqos(animation, mesh)
    for name in _JOINT_INPUTS:
        joined.pins.setdefault(name, dec.Pin(name, "input"))
    for output, unit, program in JOINT_TERMS:
        if output in joined.pins:
            raise JointError(f"the pin {output} is the joint decision's own: an AQoS may not "
                             "declare it")
        joined.pins[output] = dec.Pin(output, "output", unit=unit)
        joined.modules.append(dec.StackFunction(output, program))
    return joined


def joint_ucd() -> dec.Ucd:
    """The UCD shipped in facecast/schemas/ucd/joint.xml."""
    item = resources.files("facecast.schemas").joinpath("ucd", "joint.xml")
    return dec.ucd_from_xml(item.read_bytes(), "facecast/schemas/ucd/joint.xml")


def face_ucd() -> dec.Ucd:
    """The UCD shipped in facecast/schemas/ucd/face.xml (a face adapted alone)."""
    item = resources.files("facecast.schemas").joinpath("ucd", "face.xml")
    return dec.ucd_from_xml(item.read_bytes(), "facecast/schemas/ucd/face.xml")


@dataclass
class JointDecision:
    """The joint AQoS, the inputs the context bound and the optimiser's choice."""

    aqos: dec.Aqos
    ucd: dec.Ucd
    inputs: dict[str, float]
    decision: dec.Decision

    def summary(self) -> dict[str, str]:
        """The chosen mesh level, level per region and frame rate, by name."""
        from facecast.mpeg4.loa import ADAPTABLE, REGIONS

        values = self.decision.values
        out = {"mesh_level": f"{values[MESH_PIN]:g}"}
        if "TRIANGLES_MESH" in self.decision.outputs:
            out["triangles"] = f"{self.decision.outputs['TRIANGLES_MESH']:g}"
        for r in ADAPTABLE:
            pin = f"LOA_{REGIONS[r]}"
            if pin in values:
                out[REGIONS[r]] = self.decision.label(self.aqos, pin)
        out["fps"] = f"{values['FPS']:g}"
        return out

    @property
    def face_only(self) -> bool:
        """Whether the decision is the face's alone (no animation stream in it)."""
        return "BITRATE" not in self.aqos.pins


def joint_decide(animation: dec.Aqos, mesh: dec.Aqos, context, *, ucd: dec.Ucd | None = None,
                 fixed: Mapping[str, float] | None = None) -> JointDecision:
    """The mesh level, the LoA per region and the frame rate chosen together for a context."""
    from facecast.adaptation.engine import context_inputs

    aqos = joint_aqos(animation, mesh)
    ucd = ucd or joint_ucd()
    inputs = context_inputs(context)
    choice = dec.decide(aqos, ucd, inputs, dict(fixed or {}))
    outputs = dict(choice.outputs)
    env, _ = dec.evaluate(aqos, inputs, choice.values)
    for pin in aqos.pins.values():  # the tables' outputs too, at the choice
        if pin.kind == "output" and pin.id not in outputs:
            outputs[pin.id] = float(env[pin.id][0])
    for name in MESH_TABLES:
        if name in env and name not in outputs:
            outputs[name] = float(env[name][0])
    choice.outputs = outputs
    return JointDecision(aqos, ucd, inputs, choice)


def face_decide(mesh: dec.Aqos, context, *, fps: float = FACE_FPS, level: int | None = None,
                ucd: dec.Ucd | None = None) -> JointDecision:
    """The mesh level of a face adapted alone, for a context, animated at ``fps``."""
    from facecast.adaptation.engine import OverrideError

    if not (math.isfinite(fps) and fps > 0):
        raise OverrideError("fps", "the face's frame rate must be a number above 0", str(fps))
    rate = dec.Aqos({"FPS": dec.Pin("FPS", "decision", (float(fps),), unit="fps")}, [], {})
    fixed = {}
    if level is not None:
        pin = mesh.pins.get(MESH_PIN)
        if pin is None or float(level) not in pin.values:
            levels = ", ".join(pin.label(v) for v in pin.values) if pin else "none"
            raise OverrideError("level", f"the face has the levels {levels}", str(level))
        fixed[MESH_PIN] = float(level)
    if isinstance(context, str | bytes | os.PathLike):
        from facecast.adaptation.context import read_context

        context = read_context(context)
    return joint_decide(rate, mesh, context, ucd=ucd or face_ucd(), fixed=fixed)


def _amount(value: float, unit: str = "") -> str:
    if math.isinf(value):
        return "unlimited"
    text = f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"
    return f"{text} {unit}".rstrip()


def _limit_values(joint: JointDecision, pin: dec.Pin) -> dict[str, list[str]]:
    """Per limit, the values of a decision pin it allows, every other pin held at the choice."""
    aqos = joint.aqos
    names = [f"LIMIT_{k}" for k in range(len(joint.ucd.limits))]
    probe = dec.Aqos({**aqos.pins, **{n: dec.Pin(n, "output") for n in names}},
                     [*aqos.modules, *(dec.StackFunction(n, lim.program)
                                       for n, lim in zip(names, joint.ucd.limits, strict=True))])
    held = {k: v for k, v in joint.decision.values.items() if k != pin.id}
    env, _ = dec.evaluate(probe, joint.inputs, held)
    out = {}
    for name, lim in zip(names, joint.ucd.limits, strict=True):
        holds = [bool(v == v and v != 0) for v in env[name]]  # NaN never meets a limit
        ok = {float(v) for v, good in zip(env[pin.id], holds, strict=True) if good}
        out[lim.name] = [pin.label(v) for v in pin.values if v in ok]
    return out


def trade_lines(joint: JointDecision) -> list[str]:
    """The trade for people: what each limit allowed, the choice, and the display rule."""
    aqos, choice, inputs = joint.aqos, joint.decision, joint.inputs
    out: list[str] = []
    o = choice.outputs
    mesh_pin = aqos.pins[MESH_PIN]
    level = choice.values[MESH_PIN]
    chosen = (f"chosen: mesh level {mesh_pin.label(level)} of "
              f"{', '.join(mesh_pin.label(v) for v in mesh_pin.values)} "
              f"({_amount(o.get('TRIANGLES_MESH', math.nan))} triangles, "
              f"{_amount(o.get('BYTES_MESH', math.nan), 'bytes')}, error "
              f"{o.get('ERROR_PX', math.nan):.2f} px)")
    drawing = (f"drawing {_amount(o.get('RENDER_RATE', math.nan), 'triangles/s')} of "
               f"{_amount(inputs['TRIANGLE_RATE'], 'triangles/s')}; the face arrives in "
               f"{o.get('STARTUP', math.nan):.3g} s of {inputs['STARTUP_DELAY']:g} s")
    if joint.face_only:
        out.append(f"{chosen}, animated at {choice.values['FPS']:g} fps")
        out.append(f"  {drawing}")
    else:
        out.append(f"{chosen}, fps {choice.values['FPS']:g}, LoA "
                   + ", ".join(f"{p.id.removeprefix('LOA_')} {p.label(choice.values[p.id])}"
                               for p in aqos.decision_pins() if p.id.startswith("LOA_")))
        out.append(f"  animation {_amount(o.get('BITRATE', math.nan), 'bit/s')} of "
                   f"{_amount(inputs['BANDWIDTH'], 'bit/s')}; decoding "
                   f"{_amount(o.get('COST', math.nan), 'FAP values/s')} of "
                   f"{_amount(inputs['PROCESSING_BUDGET'], 'FAP values/s')}; {drawing}")
    classes = dec.value_classes(aqos, joint.ucd)
    out.append("what each limit allows, the other choices held:")
    free = []
    for pin in aqos.decision_pins():
        if len(set(classes[pin.id])) == 1:
            continue
        parts = [f"{name} {' '.join(allowed) or 'none'}"
                 for name, allowed in _limit_values(joint, pin).items()
                 if len(allowed) != len(pin.values)]
        if parts:
            out.append(f"  {pin.id:<14s} " + "; ".join(parts))
        else:
            free.append(pin.id)
    if free:
        out.append(f"  {', '.join(free)}: every value")
    env, _ = dec.evaluate(aqos, inputs, {k: v for k, v in choice.values.items()
                                         if k != MESH_PIN})
    errors = [float(e) for e in env["ERROR_PX"]]
    levels = [mesh_pin.label(float(v)) for v in env[MESH_PIN]]
    useful = [lv for lv, e in zip(levels, errors, strict=True) if e <= DISPLAY_TOLERANCE]
    out.append(f"display: the face across {inputs['FACE_PIXELS']:g} px; mean error per level "
               + ", ".join(f"{lv}: {e:.2f} px" for lv, e in sorted(zip(levels, errors,
                                                                         strict=True)))
               + (f"; within {DISPLAY_TOLERANCE:g} px, which the display cannot show: "
                  f"level {' '.join(sorted(useful))} (of those, the fewest bytes is best)"
                  if useful
                  else f"; no level is within {DISPLAY_TOLERANCE:g} px"))
    return out + list(choice.explanation)


# ---------------------------------------------------------------------------- items
@dataclass
class AdaptedItem:
    """The adapted streams of an item and the joint decision that made them."""

    face: bytes
    animation: bytes
    animation_gbsd: bytes
    joint: JointDecision
    context: str

    def summary(self) -> dict[str, str]:
        """The choice by name (mesh level, triangles, LoA per region, fps)."""
        return self.joint.summary()

    def item(self, item_id: str, refs: Mapping[str, str]) -> DigitalItem:
        """The adapted item, its parts at ``refs`` ('face', 'animation', 'animation_gbsd')."""
        from facecast.adaptation.didl import MIME_TYPES

        aqos, values = self.joint.aqos, self.joint.decision.values
        choices = tuple((p.id, values[p.id], p.labels[p.values.index(values[p.id])]
                         if p.labels else "") for p in aqos.decision_pins())
        return DigitalItem(item_id, (
            Stream("face", refs["face"], MIME_TYPES["face"]),
            Stream("animation", refs["animation"], MIME_TYPES["animation"],
                   gbsd=refs.get("animation_gbsd"))),
            ItemDecision(self.context, bool(self.joint.decision.feasible), choices))


def _read(base: Path, ref: str | None, what: str, item_path) -> tuple[bytes, Path]:
    if ref is None:
        raise JointError(f"the item gives no {what}", item_path)
    file = resolve_ref(base, ref, item_path)
    try:
        return file.read_bytes(), file
    except OSError as exc:
        raise JointError(f"{ref}: cannot read ({exc.strerror or exc})", item_path) from None


def item_aqos(item: DigitalItem, base: str | os.PathLike, item_path=None
              ) -> dict[str, tuple[bytes, bytes, dec.Aqos]]:
    """Each stream's (bytes, gBSD bytes, AQoS) by role; a stream without an AQoS has it
    measured (compute_aqos, mesh_aqos)."""
    base = Path(base)
    out = {}
    for role in ("face", "animation"):
        stream = item.stream(role)
        if stream is None:
            raise JointError(f"the item holds no {role} stream: a joint decision needs both",
                             item_path)
        data, file = _read(base, stream.ref, f"{role} stream", item_path)
        gbsd, _ = _read(base, stream.gbsd, f"gBSD of the {role} stream", item_path)
        if stream.aqos is not None:
            text, aqos_file = _read(base, stream.aqos, f"AQoS of the {role} stream", item_path)
            aqos = dec.aqos_from_xml(text, aqos_file)
        elif role == "animation":
            from facecast.adaptation.aqos import compute_aqos

            aqos = compute_aqos(data, file)
        else:
            from facecast.adaptation.mesh import mesh_aqos

            aqos = mesh_aqos(data, file)
        described = aqos.attributes.get("bytes")
        if described is not None and described.isdigit() and int(described) != len(data):
            raise JointError(f"the {role} stream's AQoS describes {described} bytes and the "
                             f"stream has {len(data)}: it belongs to another stream", item_path)
        out[role] = (data, gbsd, aqos)
    return out


def adapt_item(item: DigitalItem, base: str | os.PathLike, context, *,
               ucd: dec.Ucd | None = None, loa=None, fps=None, level: int | None = None,
               item_path=None, animation_name: str | None = None) -> AdaptedItem:
    """Adapt both streams of an item to a context with one decision (overrides: loa, fps and
    the mesh level held)."""
    anim = item.stream("animation")
    return adapt_parts(item_aqos(item, base, item_path), context, ucd=ucd, loa=loa, fps=fps,
                       level=level, animation_name=animation_name,
                       animation_path=anim.ref if anim else None,
                       animation_gbsd_path=anim.gbsd if anim else None)


def adapt_parts(parts: Mapping[str, tuple[bytes, bytes, dec.Aqos]], context, *,
                ucd: dec.Ucd | None = None, loa=None, fps=None, level: int | None = None,
                animation_name: str | None = None, animation_path=None,
                animation_gbsd_path=None) -> AdaptedItem:
    """Adapt a face and an animation, each (bytes, gBSD, AQoS) as ``item_aqos`` gives them,
    with one decision: the FAP stream by the engine, the face cut by ``mesh.cut_fdp``."""
    from facecast.adaptation.engine import OverrideError, adapt, fixed_pins
    from facecast.adaptation.mesh import cut_fdp
    from facecast.mpeg4.loa import ADAPTABLE, REGIONS

    if isinstance(context, str | bytes | os.PathLike):
        from facecast.adaptation.context import read_context

        context = read_context(context)
    face_data, face_gbsd, mesh = parts["face"]
    anim_data, anim_gbsd, anim_aqos = parts["animation"]
    fixed = fixed_pins(anim_aqos, loa, fps)
    if level is not None:
        pin = mesh.pins.get(MESH_PIN)
        if pin is None or float(level) not in pin.values:
            levels = ", ".join(pin.label(v) for v in pin.values) if pin else "none"
            raise OverrideError("level", f"the face has the levels {levels}", str(level))
        fixed[MESH_PIN] = float(level)
    joint = joint_decide(anim_aqos, mesh, context, ucd=ucd, fixed=fixed)
    values = joint.decision.values
    chosen_loa = {REGIONS[r]: joint.decision.label(joint.aqos, f"LOA_{REGIONS[r]}")
                  for r in ADAPTABLE if f"LOA_{REGIONS[r]}" in values}
    animation = adapt(anim_data, anim_gbsd, context, aqos=anim_aqos, loa=chosen_loa,
                      fps=values["FPS"], bitstream_uri=animation_name, path=animation_path,
                      gbsd_path=animation_gbsd_path)
    face = cut_fdp(face_data, face_gbsd, int(values[MESH_PIN]))
    return AdaptedItem(face, animation.bitstream, animation.gbsd, joint,
                       getattr(context, "name", "context"))
