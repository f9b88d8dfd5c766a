"""Digital Items (MPEG-21 DIDL), the UED's geometry extension and the joint decision of a face's
mesh level with its animation's levels of articulation and frame rate."""

from __future__ import annotations

import itertools
import math
import os

import numpy as np
import pytest
from lxml import etree

from facecast.adaptation.context import PROFILES, context_from_xml, read_context
from facecast.adaptation.decision import Aqos, LookUpTable, Pin
from facecast.adaptation.didl import (
    DIDL_NS,
    MIME_TYPES,
    DigitalItem,
    DigitalItemError,
    ItemDecision,
    Stream,
    item_from_xml,
    item_to_xml,
    resolve_ref,
)
from facecast.adaptation.engine import context_inputs
from facecast.adaptation.joint import DISPLAY_TOLERANCE, JointError, joint_aqos, joint_decide
from facecast.cli import main
from facecast.mpeg4.loa import ADAPTABLE, REGIONS
from facecast.xml_safety import load_schema

ITEM = DigitalItem("talk", (
    Stream("face", "face.fdp", MIME_TYPES["face"], "face.gbsd.xml", "face.aqos.xml"),
    Stream("animation", "clips/anim.fba", MIME_TYPES["animation"], "clips/anim.gbsd.xml")))


# ---------------------------------------------------------------------------- the document
def test_round_trip_and_the_subset_schema():
    data = item_to_xml(ITEM)
    assert item_from_xml(data) == ITEM
    root = etree.fromstring(data)
    assert root.tag == f"{{{DIDL_NS}}}DIDL"
    assert load_schema("facecast.schemas", "didl.xsd").validate(root)
    # DIDL's model: Item / Component / Resource(ref, mimeType), descriptions as Descriptors
    ns = {"didl": DIDL_NS}
    refs = root.xpath("//didl:Component/didl:Resource/@ref", namespaces=ns)
    assert set(refs) == {"face.fdp", "face.gbsd.xml", "face.aqos.xml", "clips/anim.fba",
                         "clips/anim.gbsd.xml"}
    assert root.xpath("count(didl:Item/didl:Component)", namespaces=ns) == 2
    adapted = DigitalItem("talk", ITEM.streams, ItemDecision(
        "pda", True, (("MESH_LEVEL", 1.0, ""), ("LOA_jaw", 2.0, "medium"), ("FPS", 12.5, "half"))))
    assert item_from_xml(item_to_xml(adapted)) == adapted


def _doc(body: str) -> bytes:
    return (f'<didl:DIDL xmlns:didl="{DIDL_NS}" xmlns:facecast="urn:facecast:2026:didl">'
            f'<didl:Item>{body}</didl:Item></didl:DIDL>').encode()


FACE = ('<didl:Component facecast:role="face"><didl:Resource mimeType="x/y" ref="{ref}"/>'
        '</didl:Component>')


@pytest.mark.parametrize("body, words", [
    ('<didl:Component facecast:role="face"><didl:Resource ref="f.fdp"/></didl:Component>',
     "mimeType"),
    ('<didl:Component facecast:role="mouth"><didl:Resource mimeType="x" ref="f"/>'
     '</didl:Component>', "role"),
    ('<didl:Component><didl:Resource mimeType="x" ref="f"/></didl:Component>', "facecast:role"),
    ('<didl:Container/>', "Container"),
    ('', "no stream"),
    (FACE.format(ref="../secret.fdp"), ".."),
    (FACE.format(ref="/etc/passwd"), "absolute"),
    (FACE.format(ref="http://example.com/f.fdp"), "URL"),
    (FACE.format(ref="a.fdp") + FACE.format(ref="b.fdp"), "two face streams"),
])
def test_invalid_items_are_refused_with_the_reason(body, words):
    with pytest.raises(DigitalItemError, match=words) as info:
        item_from_xml(_doc(body), "bad.didl.xml")
    assert info.value.path == "bad.didl.xml"


@pytest.mark.parametrize("data", [
    b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;'
    b'&a;&a;&a;">]><didl:DIDL xmlns:didl="urn:mpeg:mpeg21:2002:02-DIDL-NS"><didl:Item>&b;'
    b'</didl:Item></didl:DIDL>',
    b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
    b'<didl:DIDL xmlns:didl="urn:mpeg:mpeg21:2002:02-DIDL-NS"><didl:Item>&x;</didl:Item>'
    b'</didl:DIDL>',
    b'<didl:DIDL xmlns:didl="urn:mpeg:mpeg21:2002:02-DIDL-NS"><didl:Item>',
    b'<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"/>',
])
def test_hostile_or_foreign_xml_is_refused(data):
    with pytest.raises(DigitalItemError):
        item_from_xml(data, "evil.didl.xml")


def test_a_reference_never_leaves_the_items_folder(tmp_path):
    (tmp_path / "outside.fdp").write_bytes(b"x")
    folder = tmp_path / "item"
    folder.mkdir()
    (folder / "face.fdp").write_bytes(b"x")
    os.symlink(tmp_path / "outside.fdp", folder / "link.fdp")
    os.mkdir(folder / "dir.fdp")
    assert resolve_ref(folder, "face.fdp") == (folder / "face.fdp").resolve()
    for ref, words in (("link.fdp", "outside"), ("dir.fdp", "regular"),
                       ("missing.fdp", "no such"), ("../outside.fdp", "..")):
        with pytest.raises(DigitalItemError, match=words):
            resolve_ref(folder, ref)


# ---------------------------------------------------------------------------- the UED extension
def test_profiles_carry_a_rendering_budget_and_differ():
    rates = {p: read_context(p).triangle_rate for p in PROFILES}
    assert all(0 < r < math.inf for r in rates.values())
    assert rates["phone-svg"] < rates["pc"] and rates["pda"] < rates["laptop"] < rates["pc"]
    pins = read_context("pda").inputs()
    assert pins["TRIANGLE_RATE"] == 18000.0 and pins["FACE_PIXELS"] == 240.0
    assert pins["STARTUP_DELAY"] == 10.0
    assert read_context("thin-link").startup_delay == 120.0


def _ued(rendering: str, preferences: str = "") -> bytes:
    return f"""<DIA xmlns="urn:mpeg:mpeg21:2003:01-DIA-NS"
     xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xmlns:facecast="urn:facecast:2026:dia-extensions">
  <Description xsi:type="UsageEnvironmentType">
    <UsageEnvironmentProperty xsi:type="TerminalsType"><Terminal>
      <TerminalCapability xsi:type="facecast:FaceRenderingType" {rendering}/>
    </Terminal></UsageEnvironmentProperty>
    <UsageEnvironmentProperty xsi:type="UsersType"><User>
      <UserCharacteristic xsi:type="PresentationPreferencesType">{preferences}
      </UserCharacteristic></User></UsageEnvironmentProperty>
  </Description></DIA>""".encode()


def test_ued_extension_values_are_read_and_checked():
    ctx = context_from_xml(_ued('triangleRate="2500.5"',
                                "<facecast:StartupDelay>3.5</facecast:StartupDelay>"))
    assert ctx.triangle_rate == 2500.5 and ctx.startup_delay == 3.5
    assert ctx.inputs()["FACE_PIXELS"] > 0  # no display: a finite default
    plain = context_from_xml(_ued('renderingModes="3d"'))
    assert plain.triangle_rate == math.inf and plain.startup_delay == 10.0
    from facecast.adaptation.context import ContextError

    for bad in ('triangleRate="0"', 'triangleRate="INF"', 'triangleRate="-5"'):
        with pytest.raises(ContextError, match="triangleRate"):
            context_from_xml(_ued(bad))
    with pytest.raises(ContextError):
        context_from_xml(_ued("", "<facecast:StartupDelay>NaN</facecast:StartupDelay>"))


# ---------------------------------------------------------------------------- the joint decision
TRIANGLES = np.array([400.0, 1600.0, 6400.0, 25600.0])
BYTES = TRIANGLES * 10
ERRORS = np.array([0.02, 0.006, 0.0015, 0.0])


def hand_mesh_aqos(triangles=TRIANGLES, nbytes=BYTES, errors=ERRORS) -> Aqos:
    n = len(triangles)
    pins = {"MESH_LEVEL": Pin("MESH_LEVEL", "decision", tuple(float(k) for k in range(n)))}
    for name in ("TRIANGLES_MESH", "VERTICES_MESH", "BYTES_MESH", "ERROR_MESH",
                 "HAUSDORFF_MESH"):
        pins[name] = Pin(name, "output")
    table = LookUpTable("mesh", ("MESH_LEVEL",), {
        "TRIANGLES_MESH": np.asarray(triangles, float), "VERTICES_MESH": triangles / 2,
        "BYTES_MESH": np.asarray(nbytes, float), "ERROR_MESH": np.asarray(errors, float),
        "HAUSDORFF_MESH": np.asarray(errors, float) * 3})
    return Aqos(pins, [table], {})


@pytest.fixture(scope="module")
def fap_aqos():
    from facecast.adaptation.aqos import compute_aqos
    from facecast.codec.fba.scalable import encode_scalable
    from tests.conftest import all_faps_sequence

    data, _ = encode_scalable(all_faps_sequence(100), segment_frames=50)
    return compute_aqos(data)


def _lookup(aqos: Aqos, name: str, values: dict[str, float]) -> float:
    """A table output at a choice, read from the tables by hand."""
    for m in aqos.modules:
        if isinstance(m, LookUpTable) and name in m.contents:
            at = tuple(aqos.pins[a].values.index(values[a]) for a in m.axes)
            return float(m.contents[name][at])
    raise KeyError(name)


def _animation(aqos: Aqos, values: dict[str, float], kind: str) -> float:
    total = _lookup(aqos, f"{kind}_fixed", values)
    return total + sum(_lookup(aqos, f"{kind}_{REGIONS[r]}", values) for r in ADAPTABLE)


@pytest.mark.parametrize("profile", PROFILES)
def test_the_joint_choice_respects_every_limit(fap_aqos, profile):
    ctx = read_context(profile)
    joint = joint_decide(fap_aqos, hand_mesh_aqos(), ctx)
    v = joint.decision.values
    level = int(v["MESH_LEVEL"])
    inputs = context_inputs(ctx)
    # recomputed from the tables and the context, not from the decision's outputs
    bitrate = _animation(fap_aqos, v, "BITRATE")
    cost = _animation(fap_aqos, v, "COST")
    drawn = TRIANGLES[level] * v["FPS"]
    startup = BYTES[level] * 8 / inputs["BANDWIDTH"]
    checks = {"bandwidth": bitrate <= inputs["BANDWIDTH"],
              "processing": cost <= inputs["PROCESSING_BUDGET"],
              "rendering": drawn <= ctx.triangle_rate,
              "startup": startup <= ctx.startup_delay}
    if joint.decision.feasible:
        assert all(checks.values()), checks
    else:  # the fallback is the lowest point: the smallest value of every pin
        assert level == 0 and v["FPS"] == min(fap_aqos.pins["FPS"].values)
        assert all(v[f"LOA_{REGIONS[r]}"] == 0 for r in ADAPTABLE)
    assert joint.decision.outputs["RENDER_RATE"] == pytest.approx(drawn)


def test_no_feasible_combination_ranks_above_the_choice_on_the_pda(fap_aqos):
    """Brute force over the mesh levels and frame rates with the LoA held: the choice is the
    best feasible one by the UCD's goals (animation first, then the visible error, bytes)."""
    ctx = read_context("pda")
    joint = joint_decide(fap_aqos, hand_mesh_aqos(), ctx)
    v = joint.decision.values
    px = ctx.inputs()["FACE_PIXELS"]
    best = None
    for level, fps in itertools.product(range(4), fap_aqos.pins["FPS"].values):
        if TRIANGLES[level] * fps > ctx.triangle_rate or \
                _animation(fap_aqos, dict(v, FPS=fps), "COST") > ctx.processing_budget:
            continue
        # the same LoA: the full rate's quality is the higher one, so more fps ranks first
        key = (-fps, max(ERRORS[level] * px, DISPLAY_TOLERANCE), BYTES[level])
        best = min(best, (key, level, fps)) if best else (key, level, fps)
    assert (int(v["MESH_LEVEL"]), v["FPS"]) == best[1:]


def test_a_phone_gets_a_coarser_mesh_than_a_pc(fap_aqos):
    mesh = hand_mesh_aqos()
    levels = {p: joint_decide(fap_aqos, mesh, read_context(p)).decision.values["MESH_LEVEL"]
              for p in ("pc", "phone-svg", "pda")}
    assert levels["phone-svg"] < levels["pc"] and levels["pda"] < levels["pc"]


def test_a_mesh_finer_than_the_display_buys_nothing(fap_aqos):
    """Nothing limits the device but its 200-px display: levels whose error is under half a
    pixel there look the same, and the cheapest of them is chosen, not the finest."""
    ued = _ued('renderingModes="3d"').replace(
        b'<TerminalCapability xsi:type="facecast:FaceRenderingType"',
        b'<TerminalCapability xsi:type="DisplaysType"><Display><DisplayCapability>'
        b'<Mode><Resolution horizontal="200" vertical="300"/></Mode></DisplayCapability>'
        b'</Display></TerminalCapability><TerminalCapability '
        b'xsi:type="facecast:FaceRenderingType"')
    ctx = context_from_xml(ued)
    errors_px = ERRORS * 200
    expected = int(np.flatnonzero(errors_px <= DISPLAY_TOLERANCE)[0])  # level 2: 0.3 px
    assert expected == 2
    joint = joint_decide(fap_aqos, hand_mesh_aqos(), ctx)
    assert joint.decision.values["MESH_LEVEL"] == expected
    assert joint.decision.values["FPS"] == max(fap_aqos.pins["FPS"].values)


def test_overrides_and_pins_that_cannot_be_joined(fap_aqos):
    joint = joint_decide(fap_aqos, hand_mesh_aqos(), read_context("pc"),
                         fixed={"MESH_LEVEL": 1.0})
    assert joint.decision.values["MESH_LEVEL"] == 1.0
    with pytest.raises(JointError, match="FPS"):
        joint_aqos(hand_mesh_aqos(), hand_mesh_aqos())
    with pytest.raises(JointError, match="MESH_LEVEL"):
        joint_aqos(fap_aqos, fap_aqos)


# ---------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def packaged(tmp_path_factory):
    from tests.didl_faces import write_streams

    folder = tmp_path_factory.mktemp("item")
    write_streams(folder)
    assert main(["package", str(folder / "face.fdp"), str(folder / "anim.fba"), "-o",
                 str(folder / "talk.didl.xml"), "-q"]) == 0
    return folder / "talk.didl.xml"


def _mode(profile: str) -> str:
    modes = read_context(profile).rendering
    return next(m for m in ("3d", "2d", "svg") if m in modes)


@pytest.mark.parametrize("profile", PROFILES)
def test_each_profiles_adapted_item_decodes_and_plays(packaged, tmp_path, profile):
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.didl import read_item
    from facecast.codec.fba.scalable import decode_scalable
    from facecast.codec.fdp import decode_fdp

    out = tmp_path / profile
    assert main(["adapt", str(packaged), "--context", profile, "-o", str(out), "-q"]) == 0
    item = read_item(out / "talk.didl.xml")
    assert item.decision is not None and item.decision.context == profile
    chosen = {pin: value for pin, value, _ in item.decision.choices}
    level = int(chosen["MESH_LEVEL"])
    mesh = aqos_from_xml((packaged.parent / "face.aqos.xml").read_bytes())
    cut = decode_fdp((out / item.stream("face").ref).read_bytes())
    whole = decode_fdp((packaged.parent / "face.fdp").read_bytes())
    assert cut.n_levels == level + 1
    face = cut.level(level)
    reference = whole.level(level)
    assert sum(m.n_faces for m in face.meshes.values()) == \
        _lookup(mesh, "TRIANGLES_MESH", {"MESH_LEVEL": float(level)})
    for name, m in face.meshes.items():
        assert np.array_equal(m.vertices, reference.meshes[name].vertices)
        assert np.array_equal(m.faces, reference.meshes[name].faces)
    seq = decode_scalable((out / item.stream("animation").ref).read_bytes())
    assert seq.fps == pytest.approx(chosen["FPS"])
    frame = seq.slice(10, 11) if hasattr(seq, "slice") else seq
    mode = _mode(profile)
    if mode == "3d":
        from facecast.player.render3d import render_animation

        picture = next(render_animation(face, frame, 64, 64))
        assert picture.shape == (64, 64, 3) and picture.std() > 1
    elif mode == "2d":
        from facecast.player.face2d import build_face2d
        from facecast.player.warp2d import Warp2DPlayer

        picture = Warp2DPlayer(build_face2d(face, 64, 64, supersample=2)).render(
            seq.values[10])
        assert picture.shape == (64, 64, 3) and picture.std() > 1
    else:
        from facecast.player.svg import gouraud_svg

        text = gouraud_svg(face, seq.values[:1], 0, (64, 64))
        svg = text if isinstance(text, str) else getattr(text, "svg", str(text))
        assert "<svg" in svg and svg.count("<path") + svg.count("<polygon") > 50


def test_adapt_explains_the_trade_and_info_describes_items(packaged, tmp_path, capsys):
    out = tmp_path / "pda"
    assert main(["adapt", str(packaged), "--context", "pda", "-o", str(out), "--explain"]) == 0
    text = capsys.readouterr().out
    assert "chosen: mesh level 0" in text and "rendering" in text and "display:" in text
    assert main(["info", str(packaged), str(out / "talk.didl.xml")]) == 0
    text = capsys.readouterr().out
    assert "MPEG-21 Digital Item" in text and "level 2:" in text and "MESH_LEVEL" in text
    assert "adapted:   for pda" in text
    # an output folder that is the item's own would overwrite the streams
    assert main(["adapt", str(packaged), "--context", "pc", "-o", str(packaged.parent)]) == 2
