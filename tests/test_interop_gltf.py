"""glTF export: the .glb parses (trimesh, pygltflib, the Khronos validator where node has it),
and a glTF evaluation of the file (morph targets, then the node hierarchy, as the glTF 2.0
specification defines them) gives the engine's vertices at the frames."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.errors import FacecastError
from facecast.interop.gltf import export_gltf
from facecast.model.default_face import default_face
from facecast.model.demo_animation import demo_animation
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.model.fap_sequence import FapSequence
from tests.conftest import all_faps_sequence
from tests.faces import animated_default_face

#: Where the Khronos glTF validator (npm package gltf-validator) may be: FACECAST_GLTF_VALIDATOR
#: names its package folder, or `npm install --prefix /opt/gltfv gltf-validator` put it there.
VALIDATOR_PREFIX = Path("/opt/gltfv/node_modules/gltf-validator")

_COMPONENTS = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


# ------------------------------------------------------------------ a glTF reader of our own
def read_glb(data: bytes) -> tuple[dict, bytes]:
    """The JSON and BIN chunks of a .glb, checking the container's framing."""
    magic, version, length = struct.unpack_from("<III", data)
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    n_json, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A and n_json % 4 == 0
    doc = json.loads(data[20:20 + n_json])
    rest = data[20 + n_json:]
    binary = b""
    if rest:
        n_bin, kind = struct.unpack_from("<II", rest)
        assert kind == 0x004E4942 and n_bin % 4 == 0
        binary = rest[8:8 + n_bin]
    return doc, binary


def accessor(doc: dict, binary: bytes, index: int) -> np.ndarray:
    """An accessor's items (count x width, or count), sparse substitution included."""
    acc = doc["accessors"][index]
    dtype = np.dtype(_COMPONENTS[acc["componentType"]])
    width = _WIDTH[acc["type"]]
    count = acc["count"]

    def view_array(view_index: int, offset: int, dt: np.dtype, n: int) -> np.ndarray:
        view = doc["bufferViews"][view_index]
        start = view.get("byteOffset", 0) + offset
        assert start + n * dt.itemsize <= view.get("byteOffset", 0) + view["byteLength"]
        return np.frombuffer(binary, dt, n, start)

    if "bufferView" in acc:
        out = view_array(acc["bufferView"], acc.get("byteOffset", 0), dtype,
                         count * width).astype(np.float64)
    else:
        out = np.zeros(count * width)
    out = out.reshape(count, width)
    if "sparse" in acc:
        sp = acc["sparse"]
        idx = view_array(sp["indices"]["bufferView"], sp["indices"].get("byteOffset", 0),
                         np.dtype(_COMPONENTS[sp["indices"]["componentType"]]), sp["count"])
        assert np.all(np.diff(idx.astype(np.int64)) > 0)
        vals = view_array(sp["values"]["bufferView"], sp["values"].get("byteOffset", 0),
                          dtype, sp["count"] * width)
        out[idx] = vals.reshape(-1, width)
    return out[:, 0] if width == 1 else out


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def evaluate(doc: dict, binary: bytes, frame: int) -> dict[str, np.ndarray]:
    """World positions of each mesh node's vertices at keyframe ``frame`` of animation 0:
    base + sum weight x target in the mesh's space, then the node matrices T R S from the
    root down (glTF 2.0, sections 3.5 and 3.7.2.2)."""
    nodes = doc["nodes"]
    trs = [{"translation": np.array(n.get("translation", [0, 0, 0]), float),
            "rotation": np.array(n.get("rotation", [0, 0, 0, 1]), float),
            "scale": np.array(n.get("scale", [1, 1, 1]), float),
            "weights": None} for n in nodes]
    for anim in doc.get("animations", []):
        for ch in anim["channels"]:
            sampler = anim["samplers"][ch["sampler"]]
            times = accessor(doc, binary, sampler["input"])
            out = accessor(doc, binary, sampler["output"])
            node, path = ch["target"]["node"], ch["target"]["path"]
            if path == "weights":
                out = out.reshape(len(times), -1)
            trs[node][path] = out[frame]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}

    def world(i: int) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = quat_matrix(trs[i]["rotation"]) * trs[i]["scale"][None, :]
        m[:3, 3] = trs[i]["translation"]
        return world(parent[i]) @ m if i in parent else m

    result = {}
    for i, n in enumerate(nodes):
        if "mesh" not in n:
            continue
        mesh = doc["meshes"][n["mesh"]]
        prim = mesh["primitives"][0]
        p = accessor(doc, binary, prim["attributes"]["POSITION"])
        weights = trs[i]["weights"]
        if weights is None:
            weights = np.array(n.get("weights", mesh.get("weights", [])), float)
        for w, target in zip(weights, prim.get("targets", []), strict=True):
            if w:
                p = p + w * accessor(doc, binary, target["POSITION"])
        m = world(i)
        result[n["name"]] = p @ m[:3, :3].T + m[:3, 3]
    return result


def engine_positions(face: FaceModel, seq: FapSequence, frames: list[int]) -> dict:
    """The engine's vertices of each mesh at some frames."""
    deformer = Deformer(face)
    values = deformer.effective_values(seq)[frames]
    out = deformer.deform_batch(values)
    return [deformer.mesh_positions(frame) for frame in out]


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def face() -> FaceModel:
    return animated_default_face(5_000)[0]


@pytest.fixture(scope="module")
def demo() -> FapSequence:
    return demo_animation()


@pytest.fixture(scope="module")
def morph(face, demo) -> bytes:
    return export_gltf(demo, face, "morph")


@pytest.fixture(scope="module")
def baked(face, demo) -> bytes:
    return export_gltf(demo, face, "baked")


def size_of(face: FaceModel) -> float:
    """The face's size: the diagonal of its bounding box."""
    return float(np.linalg.norm(np.subtract(*face.bounds[::-1])))


# ------------------------------------------------------------------ tests
#: Demo frames: neutral, the smile, the jaw open, eyebrows, the nod, the gaze shift, a blink.
DEMO_FRAMES = [0, 30, 57, 65, 88, 108, 22, 72]


def test_morph_matches_the_engine_on_the_demo(face, demo, morph):
    doc, binary = read_glb(morph)
    expected = engine_positions(face, demo, DEMO_FRAMES)
    tol = 1e-4 * size_of(face)
    for k, frame in enumerate(DEMO_FRAMES):
        got = evaluate(doc, binary, frame)
        assert set(got) == set(face.meshes)
        for name, p in got.items():
            err = np.abs(p - expected[k][name]).max()
            assert err <= tol, f"frame {frame}, mesh {name}: {err:.3g} > {tol:.3g}"


def test_the_demo_moves_the_file(face, demo, morph):
    """A file that did not move would match the neutral frames only: the jaw, the nod and
    the gaze move vertices by 20 times the tolerance and more."""
    doc, binary = read_glb(morph)
    neutral = evaluate(doc, binary, 0)
    for frame, mesh in ((57, "skin"), (88, "upper_teeth"), (108, "left_eye")):
        moved = np.abs(evaluate(doc, binary, frame)[mesh] - neutral[mesh]).max()
        assert moved > 20 * 1e-4 * size_of(face), (frame, mesh)


def test_morph_matches_every_fap_and_the_high_level_ones(face):
    """Every FAP, visemes and expressions, eyelids past their first interval, a FAP that
    comes and goes: the engine's vertices at the frames."""
    seq = all_faps_sequence(n=90)
    doc, binary = read_glb(export_gltf(seq, face, "morph"))
    frames = [5, 33, 61, 75, 89]
    expected = engine_positions(face, seq, frames)
    tol = 1e-4 * size_of(face)
    for k, frame in enumerate(frames):
        for name, p in evaluate(doc, binary, frame).items():
            assert np.abs(p - expected[k][name]).max() <= tol, (frame, name)


def test_morph_structure(face, morph, demo):
    doc, binary = read_glb(morph)
    names = [n["name"] for n in doc["nodes"]]
    assert "head" in names
    head = doc["nodes"][names.index("head")]
    # the head turns about feature point 7.1, the engine's pivot
    assert np.allclose(head["translation"], face.feature_point_position("7.1"), atol=1e-6)
    skin = next(m for m in doc["meshes"] if m["name"] == "skin")
    assert "open_jaw" in skin["extras"]["targetNames"]
    prim = skin["primitives"][0]
    assert len(prim["targets"]) == len(skin["extras"]["targetNames"])
    assert {"POSITION", "COLOR_0", "TEXCOORD_0"} <= set(prim["attributes"])
    colours = accessor(doc, binary, prim["attributes"]["COLOR_0"])
    # COLOR_0 is linear (glTF 2.0, 3.7.2.1); the face's colours are sRGB: IEC 61966-2-1
    srgb = face.meshes["skin"].colors
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    assert np.allclose(colours, linear, atol=1e-6)
    uv = accessor(doc, binary, prim["attributes"]["TEXCOORD_0"])
    assert np.allclose(uv[:, 0], face.meshes["skin"].uv[:, 0], atol=1e-6)
    assert np.allclose(uv[:, 1], 1.0 - face.meshes["skin"].uv[:, 1], atol=1e-6)
    anim = doc["animations"][0]
    times = accessor(doc, binary, anim["samplers"][0]["input"])
    assert len(times) == demo.n_frames
    assert np.allclose(times, np.arange(demo.n_frames) / demo.fps, atol=1e-6)
    assert all(s["interpolation"] == "LINEAR" for s in anim["samplers"])
    paths = {c["target"]["path"] for c in anim["channels"]}
    assert {"weights", "rotation"} <= paths
    # one weight sampler per mesh
    weight_nodes = [c["target"]["node"] for c in anim["channels"]
                    if c["target"]["path"] == "weights"]
    assert len(weight_nodes) == len(set(weight_nodes))


def test_baked_is_the_engine_to_float32(face, demo, baked):
    doc, binary = read_glb(baked)
    frames = [0, 22, 57, 88, 108, demo.n_frames - 1]
    expected = engine_positions(face, demo, frames)
    for k, frame in enumerate(frames):
        got = evaluate(doc, binary, frame)
        for name, p in got.items():
            want = expected[k][name]
            # float32 storage: the neutral position plus the offset, each rounded once
            assert np.abs(p - want).max() <= 4 * np.finfo(np.float32).eps * (
                np.abs(want).max() + 1e-3), (frame, name)
    assert all(len(n.get("children", [])) == 0 for n in doc["nodes"])


def unit_normals(p: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of a triangle mesh (zero where no triangle is)."""
    v = p[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    acc = np.zeros_like(p)
    for k in range(3):
        np.add.at(acc, faces[:, k], n)
    return acc / np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-300)


def file_normals(doc: dict, binary: bytes, mesh_name: str, frame: int) -> np.ndarray:
    """A mesh's NORMAL at a keyframe in its own space: base + sum weight x target."""
    node = next(i for i, n in enumerate(doc["nodes"]) if n["name"] == mesh_name)
    mesh = doc["meshes"][doc["nodes"][node]["mesh"]]
    prim = mesh["primitives"][0]
    n = accessor(doc, binary, prim["attributes"]["NORMAL"])
    anim = doc["animations"][0]
    channel = next(c for c in anim["channels"] if c["target"] == {"node": node,
                                                                  "path": "weights"})
    w = accessor(doc, binary, anim["samplers"][channel["sampler"]]["output"])
    w = w.reshape(-1, len(prim["targets"]))[frame]
    for wk, target in zip(w, prim["targets"], strict=True):
        if wk:
            n = n + wk * accessor(doc, binary, target["NORMAL"])
    return n


def test_normals_follow_the_deformation(face, demo, morph, baked):
    """Baked: the engine's normals at the frame (to float32); morph: within a few degrees
    (normals blend linearly between a target's ends) where the jaw opens and the face smiles."""
    skin = face.meshes["skin"]
    used = np.zeros(skin.n_vertices, bool)
    used[skin.faces.ravel()] = True
    for frame in (30, 57):
        want = unit_normals(engine_positions(face, demo, [frame])[0]["skin"], skin.faces)
        doc, binary = read_glb(baked)
        got = file_normals(doc, binary, "skin", frame)
        assert np.abs(got - want)[used].max() < 1e-5
        doc, binary = read_glb(morph)
        got = file_normals(doc, binary, "skin", frame)
        got /= np.linalg.norm(got, axis=1, keepdims=True)
        angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", got, want), -1, 1)))[used]
        assert np.percentile(angle, 99) < 3.0 and angle.max() < 20.0, (frame, angle.max())


def test_trimesh_reads_both(morph, baked, face):
    import io

    import trimesh

    for data in (morph, baked):
        scene = trimesh.load(io.BytesIO(data), file_type="glb")
        assert isinstance(scene, trimesh.Scene)
        assert sum(len(g.faces) for g in scene.geometry.values()) == face.n_faces
        skin = next(g for name, g in scene.geometry.items() if name.startswith("skin"))
        assert np.allclose(skin.vertices, face.meshes["skin"].vertices, atol=1e-6)


def test_pygltflib_reads_both(morph, face, demo):
    pygltflib = pytest.importorskip("pygltflib", reason="pygltflib (the test extra) reads "
                                    "the .glb back")
    short = export_gltf(demo[50:56], face, "baked")  # pygltflib is slow on many accessors
    for name, data in (("morph", morph), ("baked", short)):
        gltf = pygltflib.GLTF2.load_from_bytes(data)
        assert len(gltf.meshes) == len(face.meshes)
        assert gltf.animations and gltf.animations[0].channels
        assert len(gltf.binary_blob()) == gltf.buffers[0].byteLength
        assert gltf.asset.version == "2.0", name


def validator_path() -> Path | None:
    """The gltf-validator npm package folder: FACECAST_GLTF_VALIDATOR, else /opt/gltfv."""
    env = os.environ.get("FACECAST_GLTF_VALIDATOR")
    for where in ([Path(env)] if env else []) + [VALIDATOR_PREFIX]:
        if (where / "index.js").is_file():
            return where
    return None


_VALIDATE = """
const v = require(process.argv[1]);
const fs = require('fs');
(async () => {
  const out = {};
  for (const path of process.argv.slice(2)) {
    const r = await v.validateBytes(new Uint8Array(fs.readFileSync(path)), {maxIssues: 100});
    out[path] = r.issues;
  }
  process.stdout.write(JSON.stringify(out));
})().catch(e => { process.stderr.write(String(e)); process.exit(1); });
"""


def test_khronos_validator_finds_no_error(request, tmp_path):
    node = shutil.which("node")
    package = validator_path()
    if node is None or package is None:
        pytest.skip("the Khronos glTF validator needs node and the npm package gltf-validator "
                    "(npm install --prefix /opt/gltfv gltf-validator, or set "
                    "FACECAST_GLTF_VALIDATOR to its folder)")
    paths = []
    for mode in ("morph", "baked", "arkit", "textured"):
        paths.append(tmp_path / f"{mode}.glb")
        paths[-1].write_bytes(request.getfixturevalue(mode))
    run = subprocess.run([node, "-e", _VALIDATE, str(package), *map(str, paths)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    for path, issues in json.loads(run.stdout).items():
        errors = [m for m in issues["messages"] if m["severity"] == 0]
        assert issues["numErrors"] == 0, (path, errors)
        warnings = [m for m in issues["messages"] if m["severity"] == 1]
        assert issues["numWarnings"] == 0, (path, warnings)


def _box_face() -> FaceModel:
    """A small face with hand-made tables: a two-interval FaceDefMesh, and on one mesh a
    translation, a scale about a centre and two rotations (a user FAT)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], float)
    skin = Mesh("skin", v, [[0, 1, 2], [1, 3, 2]])
    part = Mesh("part", v * 0.2 + [0.3, 0.3, 0.2], [[0, 1, 2]])
    tables = [
        FaceDefTable(4, meshes=[FaceDefMesh("skin", [-100, 0, 50, 200], [1, 3],
                                            [[[0, 1e-3, 0], [0, 2e-3, 0], [1e-3, 0, 0]],
                                             [[0, 0, 1e-3], [0, 0, -1e-3], [0, 0, 0]]])]),
        FaceDefTable(27, transforms=[FaceDefTransform("part", "translation",
                                                      translation=[1e-4, 0, 2e-4])]),
        FaceDefTable(29, transforms=[FaceDefTransform("part", "scale", scale=[1e-3, 0, 0],
                                                      center=[0.3, 0.3, 0.2])]),
        FaceDefTable(23, transforms=[FaceDefTransform("part", "rotation",
                                                      rotation=[0, 1, 0, 1e-5],
                                                      center=[0.4, 0.4, 0.2])]),
        FaceDefTable(25, transforms=[FaceDefTransform("part", "rotation",
                                                      rotation=[1, 0, 0, 1e-5],
                                                      center=[0.4, 0.4, 0.2])]),
        FaceDefTable(48, transforms=[FaceDefTransform(m, "rotation", rotation=[1, 0, 0, 1e-5],
                                                      center=[0.5, 0.5, -1])
                                     for m in ("skin", "part")]),
    ]
    return FaceModel([skin, part], {"2.2": FeaturePointBinding("skin", 1)}, tables,
                     name="box")


@pytest.fixture(scope="module")
def png(tmp_path_factory) -> Path:
    import cv2

    where = tmp_path_factory.mktemp("texture")
    picture = np.zeros((8, 16, 3), np.uint8)
    picture[:4] = (0, 0, 255)  # red on top (OpenCV writes BGR)
    ok, data = cv2.imencode(".png", picture)
    assert ok
    (where / "skin.png").write_bytes(data.tobytes())
    return where / "skin.png"


@pytest.fixture(scope="module")
def textured(png) -> bytes:
    face = _box_face()
    skin = face.meshes["skin"]
    skin.uv = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
    skin.texture = png.name
    seq = FapSequence(np.zeros((3, 68)), np.ones((3, 68), bool), 25.0, "still")
    return export_gltf(seq, face, texture_root=png.parent)


def test_the_texture_is_embedded(textured, png):
    doc, binary = read_glb(textured)
    skin = next(m for m in doc["meshes"] if m["name"] == "skin")
    material = doc["materials"][skin["primitives"][0]["material"]]
    texture = doc["textures"][material["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
    image = doc["images"][texture["source"]]
    assert image["mimeType"] == "image/png"
    view = doc["bufferViews"][image["bufferView"]]
    start = view.get("byteOffset", 0)
    assert binary[start:start + view["byteLength"]] == png.read_bytes()
    uv = accessor(doc, binary, skin["primitives"][0]["attributes"]["TEXCOORD_0"])
    assert np.allclose(uv, [[0, 1], [1, 1], [0, 0], [1, 0]])  # v = 0 is the image's top
    part = next(m for m in doc["meshes"] if m["name"] == "part")
    assert "baseColorTexture" not in doc["materials"][part["primitives"][0]["material"]][
        "pbrMetallicRoughness"]


def test_a_hand_made_rig_matches_the_engine():
    face = _box_face()
    n = 7
    values = np.zeros((n, 68))
    values[:, 3] = [-150, -60, 0, 30, 80, 260, 120]
    values[:, 26] = np.linspace(-500, 900, n)
    values[:, 28] = np.linspace(0, 300, n)
    values[:, 22] = np.linspace(-30000, 40000, n)
    values[:, 24] = np.linspace(20000, -10000, n)
    values[:, 47] = np.linspace(0, 30000, n)
    seq = FapSequence(values, np.ones((n, 68), bool), 10.0, "box")
    doc, binary = read_glb(export_gltf(seq, face, "morph"))
    expected = engine_positions(face, seq, list(range(n)))
    for frame in range(n):
        for name, p in evaluate(doc, binary, frame).items():
            assert np.abs(p - expected[frame][name]).max() < 1e-6, (frame, name)
    # three intervals, none across 0: three targets
    skin = next(m for m in doc["meshes"] if m["name"] == "skin")
    assert len(skin["primitives"][0]["targets"]) == 3


def test_bad_requests_are_refused(face, demo):
    with pytest.raises(FacecastError, match="mode"):
        export_gltf(demo, face, "wireframe")
    with pytest.raises(FacecastError, match="blendshapes"):
        export_gltf(demo, face, "morph", blendshapes="faceware")
    with pytest.raises(FacecastError, match="no frame"):
        export_gltf(demo[:0], face)
    with pytest.raises(FacecastError, match="animation tables"):
        export_gltf(demo, default_face(500))


# ------------------------------------------------------------------ the command
@pytest.fixture(scope="module")
def files(face, demo, tmp_path_factory) -> dict[str, Path]:
    from facecast.codec.face_xml import face_to_xml
    from facecast.codec.fap_text import format_fap

    where = tmp_path_factory.mktemp("gltf")
    (where / "face.xml").write_bytes(face_to_xml(face))
    (where / "demo.fap").write_text(format_fap(demo[40:60]))
    return {"face": where / "face.xml", "anim": where / "demo.fap", "dir": where}


def test_command_writes_what_the_library_gives(files, face, demo, capsys):
    from facecast.cli import main

    out = files["dir"] / "out.glb"
    assert main(["gltf", str(files["anim"]), "--face", str(files["face"]), "-o", str(out),
                 "--mode", "baked"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    doc, binary = read_glb(out.read_bytes())
    expected = engine_positions(face, demo, [40 + 17])
    got = evaluate(doc, binary, 17)
    for name, p in got.items():
        assert np.abs(p - expected[0][name]).max() < 1e-4 * size_of(face)


def test_command_refuses_bad_input_in_one_line(files, capsys):
    from facecast.cli import main

    bad = files["dir"] / "bad.fap"
    bad.write_text("2.1 demo 25 5\n1 0 0\n")  # a FAP header, then a truncated mask line
    out = files["dir"] / "never.glb"
    assert main(["gltf", str(bad), "--face", str(files["face"]), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and err[0].startswith("facecast: error:")
    assert not out.exists()
    assert main(["gltf", str(files["anim"]), "--face", str(files["anim"]), "-o",
                 str(out)]) == 2
    assert "face definition" in capsys.readouterr().err
    assert main(["gltf", str(files["anim"]), "-o", str(out), "--level", "1"]) == 2
    assert "--level" in capsys.readouterr().err
    assert not out.exists()


# ------------------------------------------------------------------ ARKit blendshapes
@pytest.fixture(scope="module")
def arkit(face, demo) -> bytes:
    return export_gltf(demo, face, "morph", "arkit")


def test_arkit_targets_are_named_and_move_the_right_points(face, arkit):
    from facecast.interop.arkit import ARKIT_NAMES

    doc, binary = read_glb(arkit)
    skin = next(m for m in doc["meshes"] if m["name"] == "skin")
    assert tuple(skin["extras"]["targetNames"]) == ARKIT_NAMES
    targets = skin["primitives"][0]["targets"]
    assert len(targets) == 52

    def offset(shape: str, fp: str) -> np.ndarray:
        binding = face.feature_points[fp]
        assert binding.mesh == "skin"
        return accessor(doc, binary, targets[ARKIT_NAMES.index(shape)]["POSITION"])[
            binding.vertex]

    mw = face.fapu.MW * 1024  # the mouth width
    assert offset("jawOpen", "2.1")[1] < -0.05 * mw  # the chin goes down
    # the face's left upper eyelid (3.1) closes: down
    assert offset("eyeBlinkLeft", "3.1")[1] < -0.3 * face.fapu.IRISD * 1024
    assert abs(offset("eyeBlinkLeft", "3.2")[1]) < 1e-9  # the right one stays
    assert offset("mouthSmileLeft", "8.3")[1] > 0.02 * mw  # the left lip corner rises
    assert offset("mouthSmileLeft", "8.3")[0] > 0  # ... and goes out to the face's left (+x)
    assert abs(offset("mouthSmileLeft", "8.4")[1]) < 1e-9


def test_arkit_weights_drive_the_engines_shapes(face, demo, arkit):
    """Weights in [0, 1] from the mapping; the file at a frame is the engine at the FAPs
    those weights give (the head from the stream's FAP 48-50): exactly on the skin, where
    the tables are linear, and within 0.2 % of the face's size on the eyeballs, whose turn a
    morph target follows along the chord."""
    from facecast.interop.arkit import faps_from_weights

    doc, binary = read_glb(arkit)
    anim = doc["animations"][0]
    deformer = Deformer(face)
    skin = next(i for i, n in enumerate(doc["nodes"]) if n["name"] == "skin")
    channel = next(c for c in anim["channels"] if c["target"] == {"node": skin,
                                                                  "path": "weights"})
    weights = accessor(doc, binary, anim["samplers"][channel["sampler"]]["output"])
    weights = weights.reshape(demo.n_frames, 52)
    assert weights.min() >= 0 and weights.max() <= 1 and weights.max() > 0.5
    for frame in (30, 57, 88, 108):
        faps = faps_from_weights(weights[frame])[0]
        faps[47:50] = demo.values[frame, 47:50]
        want = deformer.mesh_positions(deformer.deform(faps))
        for name, p in evaluate(doc, binary, frame).items():
            tol = (2e-3 if name.endswith("_eye") else 1e-4) * size_of(face)
            assert np.abs(p - want[name]).max() <= tol, (frame, name)
