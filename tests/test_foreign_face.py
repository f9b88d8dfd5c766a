"""The automatic FAT on a face facecast did not make (tests/foreign_face.py builds it).

The face comes as another tool would deliver it: one GLB scene with named nodes, or a skin OBJ
with eye PLYs, and a feature point file (text or JSON). Everything goes through the real
``facecast`` command, then the standard's rules are checked on the result with the Python API.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh
from scipy.sparse.csgraph import dijkstra

from facecast.animation.engine import Deformer
from facecast.codec.face_xml import read_face
from facecast.codec.fap_text import write_fap
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4 import FAPS, NUM_FAPS, fap
from tests.conftest import run_here
from tests.foreign_face import ForeignFace, build_foreign_face, write_files

#: FAP value used to probe the tables (in FAPU; well inside every FAP's range).
PROBE = 200.0
#: The lip FAPs that must leave the other lip alone while the mouth is closed.
LOWER_LIP_FAPS = (5, 10, 11, 52, 57, 58)
UPPER_LIP_FAPS = (4, 8, 9, 51, 55, 56)
EYELID_FAPS = (19, 20, 21, 22)
#: Width of the surface-distance bins of the decay test, and the slack allowed between
#: neighbouring bins (a fraction of the feature point's own motion): the bins of a coarse mesh
#: hold different vertices in different directions, an influence that comes back does not fit.
DECAY_BIN = 0.01
DECAY_SLACK = 0.02


# ---------------------------------------------------------------------- helpers
def run(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """The real facecast command."""
    return subprocess.run([sys.executable, "-m", "facecast", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def assert_clean_error(result: subprocess.CompletedProcess, *names: str,
                       output: Path | None = None) -> str:
    """Exit code 2, one stderr line that names each given file (and line), no traceback, and
    no output file (nor a temporary file beside it) left behind."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("facecast: error: "), line
    assert "<input>" not in line, f"the message does not say which file is wrong: {line}"
    for name in names:
        assert line.count(name) == 1, f"expected {name!r} once in: {line}"
    if output is not None:
        assert not output.exists(), f"{output} was left behind"
        assert not list(output.parent.glob(f".{output.name}.*")), "a temporary file was left"
    return line


def values(**faps: float) -> np.ndarray:
    """68 FAP values with the given ones set (keys 'f3' etc.)."""
    out = np.zeros(NUM_FAPS)
    for key, value in faps.items():
        out[int(key[1:]) - 1] = value
    return out


def one_fap(number: int, value: float = PROBE) -> np.ndarray:
    return values(**{f"f{number}": value})


def row_of(deformer: Deformer, face, fp: str) -> int:
    """The row of a feature point in the deformer's concatenated positions."""
    binding = face.feature_points[fp]
    return deformer.slices[binding.mesh].start + binding.vertex


def edge_graph(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """Undirected edge graph of a mesh weighted by edge length (built here, not facecast's)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    n = len(vertices)
    g = sp.coo_matrix((np.maximum(length, 1e-12), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return g.maximum(g.T)


def expected_fapu(foreign: ForeignFace) -> dict[str, float]:
    """FAPU of the foreign face per mpeg4-fba.md section 2, computed from our own points."""
    def pos(fp):
        mesh, vertex = foreign.points[fp]
        verts = foreign.skin_vertices if mesh == "skin" else foreign.eyes[mesh][0]
        return verts[vertex]

    pupil_y = (pos("3.5")[1] + pos("3.6")[1]) / 2
    return {
        "IRISD": (abs(pos("3.1")[1] - pos("3.3")[1]) + abs(pos("3.2")[1] - pos("3.4")[1]))
        / 2 / 1024,
        "ES": abs(pos("3.5")[0] - pos("3.6")[0]) / 1024,
        "ENS": abs(pupil_y - pos("9.15")[1]) / 1024,
        "MNS": abs(pos("9.15")[1] - pos("2.2")[1]) / 1024,
        "MW": abs(pos("8.3")[0] - pos("8.4")[0]) / 1024,
    }


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def foreign() -> ForeignFace:
    return build_foreign_face()


@pytest.fixture(scope="module")
def built(foreign, tmp_path_factory) -> dict:
    """Both deliveries of the face written to files and run through `facecast fat`."""
    folder = tmp_path_factory.mktemp("foreign_face")
    files = write_files(foreign, folder)
    variants = {
        "glb": ([files["glb"]], files["points_txt"]),
        "obj+ply": ([files["obj"], files["left_ply"], files["right_ply"]], files["points_json"]),
    }
    results = {}
    for key, (meshes, points) in variants.items():
        out = folder / f"face_{key.replace('+', '_')}.xml"
        results[key] = (run("fat", *meshes, "--points", points, "-o", out), out)
    return {"folder": folder, "files": files, "fat": results}


@pytest.fixture(scope="module")
def face_path(built) -> Path:
    result, path = built["fat"]["glb"]
    assert result.returncode == 0, result.stderr
    return path


@pytest.fixture(scope="module")
def face(face_path):
    return read_face(face_path)


@pytest.fixture(scope="module")
def deformer(face) -> Deformer:
    return Deformer(face)


# ---------------------------------------------------------------------- 1. facecast fat, info
@pytest.mark.parametrize("variant", ["glb", "obj+ply"])
def test_fat_builds_the_face_from_foreign_files(built, foreign, variant):
    result, path = built["fat"][variant]
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    assert path.exists() and "wrote" in result.stdout
    face = read_face(path)
    # The meshes are the files' meshes, by name, vertex order and triangles kept.
    assert set(face.meshes) == {"skin", "left_eye", "right_eye"}
    sources = {"skin": (foreign.skin_vertices, foreign.skin_faces), **foreign.eyes}
    for name, (v, f) in sources.items():
        np.testing.assert_allclose(face.meshes[name].vertices, v, atol=1e-6)
        assert np.array_equal(face.meshes[name].faces, f)
    assert {fp: (b.mesh, b.vertex) for fp, b in face.feature_points.items()} == foreign.points
    # FAPU as the standard defines them on these points.
    units = face.fapu.as_dict()
    for name, value in expected_fapu(foreign).items():
        assert units[name] == pytest.approx(value, rel=1e-5), name
    # Tables for every FAP whose feature point / mesh the face has (no tongue: 43-47 missing).
    built_faps = {t.fap for t in face.tables}
    assert built_faps == set(range(3, 69)) - {43, 44, 45, 46, 47}


@pytest.mark.parametrize("variant", ["glb", "obj+ply"])
def test_info_reports_meshes_and_tables(built, foreign, variant):
    _, path = built["fat"][variant]
    result = run("info", path)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    face = read_face(path)
    for name, mesh in face.meshes.items():
        assert any(line.split()[:3] == [name, str(mesh.n_vertices), "vertices"]
                   for line in out.splitlines()), f"{name} missing from:\n{out}"
    assert f"total:     {face.n_vertices} vertices" in out
    assert f"feature points: {len(foreign.points)} of 84" in out
    n_faps = len({t.fap for t in face.tables})
    assert f"animation tables: {n_faps} FAPs" in out
    assert "MNS=" in out and "MW=" in out


def test_both_deliveries_animate_alike(built):
    """The GLB scene and the OBJ + PLY files of one face give the same animation."""
    faces = {}
    for key in ("glb", "obj+ply"):
        result, path = built["fat"][key]
        assert result.returncode == 0, result.stderr
        faces[key] = read_face(path)
    frame = values(f3=300, f4=-100, f12=150, f33=200, f53=120, f23=5000, f63=80, f19=400)
    poses = {}
    for key, f in faces.items():
        d = Deformer(f)
        poses[key] = d.mesh_positions(d.deform(frame))
    for name in ("skin", "left_eye", "right_eye"):
        np.testing.assert_allclose(poses["glb"][name], poses["obj+ply"][name], atol=1e-6,
                                   err_msg=name)


# ---------------------------------------------------------------------- 2. the standard's rules
def test_fap_moves_its_feature_point_by_value_times_fapu(face, deformer):
    """Every translation FAP moves its feature point by value x FAPU along its direction."""
    units = face.fapu.per_fap()
    checked, wrong = [], []
    for f in FAPS[2:]:
        if f.motion != "translation" or f.number in EYELID_FAPS:
            continue
        fp = f.feature_points[0]
        if fp not in face.feature_points:
            continue
        for value in (PROBE, -PROBE / 2 if f.bidirectional else PROBE / 2):
            row = row_of(deformer, face, fp)
            moved = deformer.deform(one_fap(f.number, value))[row] - deformer.neutral[row]
            expected = value * units[f.index] * f.direction
            err = np.linalg.norm(moved - expected) / np.linalg.norm(expected)
            if err > 0.01:
                wrong.append(f"FAP {f.number} ({fp}) at {value:g}: moved {moved}, "
                             f"expected {expected}")
        checked.append(f.number)
    # Lip, jaw, chin, brow, cheek, nose, ear and eyeball-thrust FAPs are all bound here.
    assert set(checked) >= {3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 27, 28,
                            *range(31, 43), *range(51, 69)}
    assert not wrong, "\n".join(wrong)


def test_eyelid_faps_move_the_lid_by_value_times_irisd(face, deformer):
    """Eyelids follow the eyeball (an arc), their vertical motion is value x IRISD."""
    units = face.fapu.per_fap()
    for number in EYELID_FAPS:
        f = fap(number)
        row = row_of(deformer, face, f.feature_points[0])
        for value in (300.0, 1024.0, -300.0):
            moved = deformer.deform(one_fap(number, value))[row] - deformer.neutral[row]
            expected = value * units[f.index] * f.direction[1]
            assert moved[1] == pytest.approx(expected, rel=0.01), (number, value)
            assert abs(moved[0]) < 0.01 * abs(expected), (number, value)


def test_closed_lips_move_independently(foreign, face, deformer):
    """Across the closed mouth slit, one lip's FAPs leave the other lip (nearly) still."""
    units = face.fapu.per_fap()
    skin = deformer.slices["skin"]
    neutral = deformer.neutral[skin]
    problems = []
    for numbers, other, label in ((LOWER_LIP_FAPS, foreign.upper_lip, "upper"),
                                  (UPPER_LIP_FAPS, foreign.lower_lip, "lower")):
        for number in numbers:
            motion = PROBE * units[number - 1]
            moved = np.linalg.norm(deformer.deform(one_fap(number))[skin][other] - neutral[other],
                                   axis=1) / motion
            if moved.max() >= 0.05:
                k = int(np.argmax(moved))
                problems.append(f"FAP {number} moves {label}-lip vertex {other[k]} "
                                f"(x={neutral[other[k], 0]:.4f}) by {moved[k]:.1%} of its "
                                "feature point's motion")
    # Opening the jaw takes the lower lip along and leaves the upper lip's middle.
    pose = deformer.deform(one_fap(3, 400))
    drop = 400 * units[2]
    for fp, share in (("2.2", 0.0), ("8.1", 0.0), ("2.3", 1.0), ("8.2", 1.0)):
        row = row_of(deformer, face, fp)
        dy = pose[row, 1] - deformer.neutral[row, 1]
        if abs(dy + share * drop) > 0.05 * drop:
            problems.append(f"FAP 3 moves {fp} by {dy / drop:.2f} x the jaw drop, not {share}")
    assert not problems, "\n".join(problems)


def test_influence_decays_with_surface_distance(face, deformer):
    """The displacement of a single-point FAP, binned by shortest-path distance along the
    skin's edges from its feature point, does not grow from bin to bin and is zero in the far
    half of the head."""
    skin = face.meshes["skin"]
    rows = deformer.slices["skin"]
    graph = edge_graph(skin.vertices, skin.faces)
    units = face.fapu.per_fap()
    problems = []
    for f in FAPS[2:]:
        fp = f.feature_points[0] if f.feature_points else None
        if (f.motion != "translation" or f.number in (3, 14, 15, *EYELID_FAPS)
                or face.feature_points.get(fp) is None
                or face.feature_points[fp].mesh != "skin"):
            continue
        source = face.feature_points[fp].vertex
        dist = dijkstra(graph, directed=False, indices=source)
        motion = np.linalg.norm(deformer.deform(one_fap(f.number))[rows] - skin.vertices,
                                axis=1) / (PROBE * units[f.index])
        assert motion[source] == pytest.approx(1.0, rel=1e-6)
        bins = np.floor(dist / DECAY_BIN).astype(int)
        peak = np.zeros(bins.max() + 1)
        np.maximum.at(peak, bins, motion)
        rise = np.flatnonzero(np.diff(peak) > DECAY_SLACK)
        if len(rise):
            k = int(rise[0]) + 1
            problems.append(f"FAP {f.number} ({fp}): peak motion {peak[k - 1]:.3f} at "
                            f"{(k - 1) * DECAY_BIN:.2f}-{k * DECAY_BIN:.2f} then {peak[k]:.3f} "
                            f"at {k * DECAY_BIN:.2f}-{(k + 1) * DECAY_BIN:.2f}")
        far = dist > dist.max() / 2
        if motion[far].max() > 0:
            k = int(np.flatnonzero(far)[np.argmax(motion[far])])
            problems.append(f"FAP {f.number} ({fp}) moves vertex {k} at {skin.vertices[k]}, "
                            f"{dist[k]:.3f} away along the surface, by {motion[k]:.1%}")
    assert not problems, "\n".join(problems)


def test_zero_faps_give_the_neutral_face_exactly(face, deformer):
    neutral = np.concatenate([m.vertices for m in face.meshes.values()])
    assert np.array_equal(deformer.deform(np.zeros(NUM_FAPS)), neutral)
    seq = FapSequence.zeros(3)  # every low-level FAP present, all 0
    frames = deformer.deform_batch(deformer.effective_values(seq))
    assert all(np.array_equal(frame, neutral) for frame in frames)
    # A pose and back: nothing is left over.
    deformer.deform(values(f3=500, f33=300, f23=10000))
    assert np.array_equal(deformer.deform(np.zeros(NUM_FAPS)), neutral)


@pytest.mark.parametrize(("number", "eye", "axis"), [(23, "left_eye", "yaw"),
                                                      (24, "right_eye", "yaw"),
                                                      (25, "left_eye", "pitch"),
                                                      (26, "right_eye", "pitch")])
def test_eyeballs_rotate_rigidly_by_the_fap_angle(foreign, face, deformer, number, eye, axis):
    value = 20000.0  # 0.2 rad
    rows = deformer.slices[eye]
    before = deformer.neutral[rows]
    after = deformer.deform(one_fap(number, value))[rows]
    # Rigid: pairwise distances kept.
    d0 = np.linalg.norm(before[:, None] - before[None], axis=2)
    d1 = np.linalg.norm(after[:, None] - after[None], axis=2)
    assert np.abs(d1 - d0).max() < 1e-9
    # The pupil turns about the eye's centre by value x 1e-5 rad.
    centre = foreign.eye_centres[eye]
    pupil = face.feature_points["3.5" if eye == "left_eye" else "3.6"].vertex
    a, b = before[pupil] - centre, after[pupil] - centre
    angle = np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))
    assert abs(angle - value * 1e-5) < 1e-6
    # Positive yaw looks to the face's left (+x), positive pitch looks down (-y).
    step = after[pupil] - before[pupil]
    if axis == "yaw":
        assert step[0] > 0 and abs(step[1]) < 1e-9
    else:
        assert step[1] < 0 and abs(step[0]) < 1e-9
    # The other eye and the skin stay put.
    other = deformer.slices["right_eye" if eye == "left_eye" else "left_eye"]
    pose = deformer.deform(one_fap(number, value))
    assert np.array_equal(pose[other], deformer.neutral[other])
    assert np.array_equal(pose[deformer.slices["skin"]], deformer.neutral[deformer.slices["skin"]])


# ---------------------------------------------------------------------- 3. facecast pose
def test_pose_with_fap_settings_writes_the_moved_face(face_path, face, deformer, tmp_path):
    out = tmp_path / "pose.obj"
    result = run("pose", face_path, "--fap", "3=400", "--fap", "53=200", "-o", out)
    assert result.returncode == 0, result.stderr
    loaded = trimesh.load(out, process=False, maintain_order=True, force="mesh")
    assert len(loaded.vertices) == sum(m.n_vertices for m in face.meshes.values())
    pos = np.asarray(loaded.vertices)  # the meshes one after the other, in the face's order
    units = face.fapu.as_dict()
    for fp, expected in (("2.1", [0, -400 * units["MNS"], 0]),
                         ("2.3", [0, -400 * units["MNS"], 0]),
                         ("8.3", [200 * units["MW"], -0.5 * 400 * units["MNS"], 0])):
        row = row_of(deformer, face, fp)
        np.testing.assert_allclose(pos[row] - deformer.neutral[row], expected,
                                   atol=0.01 * 400 * units["MNS"], err_msg=fp)
    np.testing.assert_allclose(pos, deformer.deform(values(f3=400, f53=200)), atol=1e-6)


def test_pose_of_an_animation_frame(face_path, deformer, tmp_path):
    frames = np.zeros((4, NUM_FAPS))
    frames[:, 2] = [0, 100, 350, 600]  # open_jaw
    frames[:, 32] = [0, 50, -120, 10]  # raise_l_m_eyebrow
    frames[:, 22] = [0, 0, 8000, 0]  # yaw_l_eyeball
    mask = np.zeros_like(frames, dtype=bool)
    mask[:, [2, 32, 22]] = True
    anim = tmp_path / "anim.fap"
    write_fap(FapSequence(frames, mask, 25.0, "foreign"), anim)
    out = tmp_path / "pose.ply"
    result = run("pose", face_path, anim, "--frame", "2", "-o", out)
    assert result.returncode == 0, result.stderr
    loaded = trimesh.load(out, process=False, maintain_order=True, force="mesh")
    np.testing.assert_allclose(loaded.vertices, deformer.deform(frames[2]), atol=1e-6)
    assert not np.allclose(loaded.vertices, deformer.neutral)


# ---------------------------------------------------------------------- 4. bad input
@pytest.fixture
def bad(built, tmp_path) -> dict:
    """Paths of the good files, and a fresh folder for bad ones and outputs."""
    return {**built["files"], "tmp": tmp_path}


def _points_file(path: Path, foreign: ForeignFace, extra: str, at_line: int) -> Path:
    """The text feature point file with one extra line inserted at the given line number."""
    lines = [f"{fp} {v}" if m == "skin" else f"{fp} {m} {v}" for fp, (m, v) in
             foreign.points.items()]
    lines.insert(at_line - 1, extra)
    path.write_text("\n".join(lines) + "\n")
    return path


def test_unknown_feature_point_id(bad, foreign, capsys):
    points = _points_file(bad["tmp"] / "points.txt", foreign, "12.1 5", 7)
    out = bad["tmp"] / "face.xml"
    line = assert_clean_error(run_here(capsys, "fat", bad["glb"], "--points", points, "-o", out),
                              str(points), output=out)
    assert f"{points}:7" in line and "12.1" in line


@pytest.mark.parametrize("form", ["text", "json"])
def test_vertex_index_out_of_range(bad, foreign, form, capsys):
    n = len(foreign.skin_vertices)
    if form == "text":
        points = _points_file(bad["tmp"] / "points.txt", foreign, f"9.4 {n}", 5)
        fp = "9.4"
    else:
        points = bad["tmp"] / "points.json"
        points.write_text(f'{{\n "2.2": 10,\n "3.5": ["left_eye", 0],\n "2.1": {n + 7}\n}}\n')
        fp = "2.1"
    out = bad["tmp"] / "face.xml"
    line = assert_clean_error(run_here(capsys, "fat", bad["glb"], "--points", points, "-o", out),
                              str(points), output=out)
    assert fp in line and "skin" in line
    assert f"{points}:{5 if form == 'text' else 4}" in line


def test_feature_point_on_a_mesh_the_face_lacks(bad, foreign, capsys):
    points = _points_file(bad["tmp"] / "points.txt", foreign, "6.1 tongue 3", 2)
    out = bad["tmp"] / "face.xml"
    line = assert_clean_error(run_here(capsys, "fat", bad["glb"], "--points", points, "-o", out),
                              str(points), output=out)
    assert f"{points}:2" in line and "tongue" in line


def test_malformed_json(bad, capsys):
    points = bad["tmp"] / "points.json"
    points.write_text('{\n "2.1": 10,\n "2.2": 11,\n}\n')
    out = bad["tmp"] / "face.xml"
    line = assert_clean_error(run_here(capsys, "fat", bad["glb"], "--points", points, "-o", out),
                              str(points), output=out)
    assert f"{points}:" in line


def test_missing_mesh_file(bad):
    missing = bad["tmp"] / "no_such_skin.obj"
    out = bad["tmp"] / "face.xml"
    assert_clean_error(run("fat", missing, bad["left_ply"], "--points", bad["points_txt"],
                           "-o", out), str(missing), output=out)


@pytest.mark.parametrize(("name", "content"), [
    ("garbage.glb", bytes(range(256)) * 8),
    ("garbage.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n" + b"\xff" * 50),
    ("garbage.obj", b"this is not\na mesh at all\n"),
])
def test_unreadable_mesh_file(bad, name, content, capsys):
    path = bad["tmp"] / name
    path.write_bytes(content)
    out = bad["tmp"] / "face.xml"
    meshes = {".glb": [path], ".ply": [bad["obj"], path],  # a bad eye beside a good skin
              ".obj": [path, bad["left_ply"], bad["right_ply"]]}[path.suffix]
    assert_clean_error(run_here(capsys, "fat", *meshes, "--points", bad["points_json"], "-o", out),
                       str(path), output=out)


def test_pose_rejects_an_unknown_fap(face_path, tmp_path, capsys):
    out = tmp_path / "pose.obj"
    line = assert_clean_error(run_here(capsys, "pose", face_path, "--fap", "99=1", "-o", out),
                              output=out)
    assert "99" in line


def test_pose_rejects_a_frame_past_the_end(face_path, tmp_path, capsys):
    anim = tmp_path / "anim.fap"
    write_fap(FapSequence.zeros(3, active=(3,)), anim)
    out = tmp_path / "pose.obj"
    line = assert_clean_error(run_here(capsys, "pose", face_path, anim, "--frame", "1000",
                                       "-o", out),
                              str(anim), output=out)
    assert "1000" in line
