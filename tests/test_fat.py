"""Automatic FAT and deformation engine on the default face, against the standard's rules."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from facecast.animation.engine import Deformer
from facecast.animation.fat import build_fat, fit_sphere
from facecast.animation.high_level import default_expressions, default_visemes
from facecast.animation.influence import edge_graph
from facecast.codec.face_xml import read_face, write_face
from facecast.codec.fap_text import read_fap
from facecast.model.default_face import default_face
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4 import FAPS, fap
from facecast.mpeg4.interpolation import LEFT_RIGHT_PAIRS
from tests.faces import animated_default_face
from tests.foreign_face import build_foreign_face
from tests.meshcheck import mirror_pairs

EYELIDS = (19, 20, 21, 22)
#: The upper eyelid FAPs, their lid's points (the one the FAP names and the outer one that
#: closes with it) and the brow points of the same side.
UPPER_LIDS = {19: (("3.1", "3.13"), ("4.1", "4.3", "4.5")),
              20: (("3.2", "3.14"), ("4.2", "4.4", "4.6"))}


@pytest.fixture(scope="module")
def face() -> FaceModel:
    animated, report = animated_default_face(10_000)
    assert not report.skipped, report.skipped
    return animated


@pytest.fixture(scope="module")
def deformer(face) -> Deformer:
    return Deformer(face)


@pytest.fixture(scope="module")
def fine() -> FaceModel:
    """The default face at 100k triangles, with its automatic tables."""
    animated, _ = build_fat(default_face(triangles=100_000))
    return animated


@pytest.fixture(scope="module")
def foreign() -> FaceModel:
    """The face of tests/foreign_face.py (made without facecast), with its automatic tables."""
    made = build_foreign_face()
    meshes = [Mesh("skin", made.skin_vertices, made.skin_faces),
              *(Mesh(name, v, f) for name, (v, f) in made.eyes.items())]
    points = {fp: FeaturePointBinding(mesh, vertex) for fp, (mesh, vertex) in made.points.items()}
    animated, _ = build_fat(FaceModel(meshes, points))
    return animated


def _one(number: int, value: float) -> np.ndarray:
    v = np.zeros(68)
    v[number - 1] = value
    return v


def _skin(deformer: Deformer, positions: np.ndarray) -> np.ndarray:
    return positions[deformer.slices["skin"]]


def _fp_row(face: FaceModel, deformer: Deformer, fp: str) -> int:
    b = face.feature_points[fp]
    return deformer.slices[b.mesh].start + b.vertex


def test_tables_cover_every_low_level_fap(face):
    assert {t.fap for t in face.tables} == set(range(3, 69))
    assert all(t.origin == "auto" for t in face.tables)
    assert len(face.visemes) == 14 and len(face.expressions) == 6


@pytest.mark.parametrize("value", [-300.0, 150.0])
def test_fap_moves_its_feature_point_by_value_times_fapu(face, deformer, value):
    units = face.fapu.per_fap()
    checked = 0
    for f in FAPS[2:]:
        if f.motion != "translation":
            continue
        if f.bidirectional is False and value < 0:
            continue
        row = _fp_row(face, deformer, f.feature_points[0])
        moved = deformer.deform(_one(f.number, value))[row] - deformer.neutral[row]
        expected = value * units[f.index] * f.direction
        along = moved @ f.direction
        assert along == pytest.approx(value * units[f.index], rel=0.01), f"FAP {f.number}"
        if f.number not in EYELIDS:  # eyelids follow the eyeball: their path is an arc
            assert np.linalg.norm(moved - expected) <= 0.01 * np.linalg.norm(expected), \
                f"FAP {f.number}"
        checked += 1
    assert checked >= 50


def test_unidirectional_fap_ignores_negative_values(face, deformer):
    assert np.array_equal(deformer.deform(_one(3, -200)), deformer.neutral)


def test_zero_faps_give_the_neutral_face_exactly(face, deformer):
    neutral = np.concatenate([m.vertices for m in face.meshes.values()])
    assert np.array_equal(deformer.deform(np.zeros(68)), neutral)
    assert np.array_equal(deformer.deform_batch(np.zeros((3, 68)))[2], neutral)


@pytest.mark.parametrize("number", [33, 12, 5, 39, 31, 61])
def test_influence_decays_with_surface_distance(face, deformer, number):
    f = fap(number)
    skin = face.meshes["skin"]
    fp_vertex = face.feature_points[f.feature_points[0]].vertex
    dist, pred = dijkstra(edge_graph(skin.vertices, skin.faces), indices=[fp_vertex],
                          return_predecessors=True)
    dist, pred = dist[0], pred[0]
    moved = np.linalg.norm(_skin(deformer, deformer.deform(_one(number, 200)))
                           - skin.vertices, axis=1)
    peak = moved[fp_vertex]
    assert peak > 0 and moved.max() == pytest.approx(peak)
    # Along every shortest surface path from the feature point the motion never grows ...
    on_path = pred >= 0
    assert np.all(moved[on_path] <= moved[pred[on_path]] + 1e-15)
    # ... it falls off with distance, and it ends: a region of influence, not the whole head.
    radius = dist[moved > 0].max()
    assert radius < 0.5 * dist[np.isfinite(dist)].max()
    near = dist < 0.25 * radius
    far = (dist > 0.75 * radius) & (moved > 0)
    assert moved[near].mean() > 1.5 * moved[far].mean()
    assert np.all(moved[dist > radius] == 0)


@pytest.mark.parametrize("number,lid,other,eye", [(19, "3.1", "3.3", "left_eye"),
                                                  (22, "3.4", "3.2", "right_eye")])
def test_eyelids_slide_over_the_eyeball(face, deformer, number, lid, other, eye):
    skin = face.meshes["skin"].vertices
    centre, radius = fit_sphere(face.meshes[eye].vertices)
    full = 1024.0 * abs(face.feature_point_position(lid)[1]
                        - face.feature_point_position(other)[1]) / (1024 * face.fapu.IRISD)
    for value in (256.0, 512.0, full):
        moved = _skin(deformer, deformer.deform(_one(number, value)))
        changed = np.flatnonzero(np.abs(moved - skin).sum(axis=1) > 0)
        # no lid vertex sinks into the eyeball
        assert np.linalg.norm(moved[changed] - centre, axis=1).min() > radius
    # at the full value the lid's feature point reaches the other lid's height
    row = face.feature_points[lid].vertex
    assert moved[row, 1] == pytest.approx(face.feature_point_position(other)[1], abs=1e-9)
    # each vertex turns about the eyeball's horizontal axis, by less the further it is from
    # the lid's points (the inner one the FAP names, and the outer one that closes with it)
    from facecast.animation.fat import EYELID_OUTER

    half = _skin(deformer, deformer.deform(_one(number, 512.0)))
    rel0, rel1 = (skin - centre)[:, 1:], (half - centre)[:, 1:]
    turn = np.abs(np.arctan2(rel1[:, 0], rel1[:, 1]) - np.arctan2(rel0[:, 0], rel0[:, 1]))
    mesh = face.meshes["skin"]
    if number not in EYELID_OUTER:  # a lower lid: one point
        dist, pred = dijkstra(edge_graph(mesh.vertices, mesh.faces), indices=[row],
                              return_predecessors=True)
        on_path = pred[0] >= 0
        assert np.all(turn[on_path] <= turn[pred[0][on_path]] + 1e-12)
        return
    sources = [row, face.feature_points[EYELID_OUTER[number]].vertex]
    dist, pred, _ = dijkstra(edge_graph(mesh.vertices, mesh.faces), indices=sources,
                             return_predecessors=True, min_only=True)
    on_path = pred >= 0
    assert np.all(turn[on_path] <= turn[pred[on_path]] + 1e-12)
    # the whole lid closes: the outer point travels as far as the inner one
    outer = sources[1]
    assert abs(half[outer, 1] - skin[outer, 1]) > 0.8 * abs(half[row, 1] - skin[row, 1])


def _brow_drag(face: FaceModel, number: int) -> tuple[float, int]:
    """How far the skin near the brow moves when the upper lid of FAP ``number`` closes fully
    (1024 IRISD units: the lid meets the lower one), as a share of the lid feature point's
    travel, and how many vertices were looked at. "Near the brow": within a quarter of the
    brow-to-lid distance of a brow point of the lid's side, that distance being the straight
    line from the brow point to the nearer of the lid's two points (3.1 and 3.13 for the left
    lid, 3.2 and 3.14 for the right one)."""
    d = Deformer(face)
    skin = face.meshes["skin"].vertices
    moved = _skin(d, d.deform(_one(number, 1024.0)))
    travel = np.linalg.norm(moved - skin, axis=1)
    lids, brows = UPPER_LIDS[number]
    lid_travel = travel[face.feature_points[lids[0]].vertex]
    worst, looked = 0.0, 0
    for brow in brows:
        at = face.feature_point_position(brow)
        to_lid = min(np.linalg.norm(at - face.feature_point_position(lid)) for lid in lids)
        near = np.linalg.norm(skin - at, axis=1) < 0.25 * to_lid
        worst = max(worst, float(travel[near].max()) / lid_travel)
        looked += int(near.sum())
    return worst, looked


@pytest.mark.parametrize("number", sorted(UPPER_LIDS))
@pytest.mark.parametrize("which", ["default 10k", "default 100k", "foreign"])
def test_a_blink_leaves_the_brows_still(face, fine, foreign, number, which):
    """A closing eyelid used to drag the skin at the brows along (its weights, raised to close
    the whole lid, leaked up to them): up to 88 % of the lid's travel at 10k triangles, 102 %
    at 100k, 119 % on the foreign face."""
    model = {"default 10k": face, "default 100k": fine, "foreign": foreign}[which]
    worst, looked = _brow_drag(model, number)
    assert looked >= 3
    assert worst < 0.10, f"the brows move {worst:.0%} of the lid's travel"


@pytest.mark.parametrize("which", ["default 10k", "default 100k"])
def test_the_brows_look_the_same_at_full_blink(face, fine, which):
    """Picture test: a close-up of the left brow, rendered open and at full blink by the 3D
    player, differs little in the discs of the brow check above (the brow's own pixels; their
    shading may change a little with the stretched skin below them). Before, the blink folded
    the brow into V shapes: 27 levels of 255 on average at 10k triangles, 12 at 100k."""
    from facecast.player.camera import Camera
    from facecast.player.render3d import Renderer

    model = {"default 10k": face, "default 100k": fine}[which]
    lids, brows = UPPER_LIDS[19]
    at = np.array([model.feature_point_position(fp) for fp in (*brows, lids[0])])
    centre, distance, size = at.mean(axis=0), 0.4, (320, 240)
    camera = Camera(centre + [0.0, 0.0, distance], centre, fov_y_deg=6.0,
                    width=size[0], height=size[1])
    renderer = Renderer(model, *size, camera)
    d = Deformer(model)
    still, blink = (renderer.render(d.deform(_one(19, value))).astype(int)
                    for value in (0.0, 1024.0))
    xy, _ = renderer.camera.project(at[:3])
    per_metre = renderer.camera.focal / distance
    yy, xx = np.mgrid[0:size[1], 0:size[0]] + 0.5
    disc = np.zeros(yy.shape, dtype=bool)
    for (x, y), brow in zip(xy, brows, strict=True):
        to_lid = min(np.linalg.norm(model.feature_point_position(brow)
                                    - model.feature_point_position(lid)) for lid in lids)
        disc |= np.hypot(xx - x, yy - y) < 0.25 * to_lid * per_metre
    change = np.abs(blink - still).max(axis=2)[disc]
    assert disc.sum() > 1000
    assert change.mean() < 3.0, f"the brow's pixels change by {change.mean():.1f} on average"


def test_jaw_opens_the_mouth_and_keeps_the_upper_face_still(face, deformer):
    upper, lower = _upper_and_lower_lip(face)
    skin = face.meshes["skin"].vertices
    moved = _skin(deformer, deformer.deform(_one(3, 500))) - skin
    drop = 500 * face.fapu.MNS
    half_width = abs(face.feature_point_position("8.3")[0])
    mid = np.abs(skin[lower, 0]) < 0.3 * half_width
    assert np.allclose(moved[lower[mid], 1], -drop, rtol=0.05)  # the lower lip goes with it
    # The upper lip stays, but near the corners, which the jaw pulls half-way down.
    away = np.abs(skin[upper, 0]) < 0.6 * half_width
    assert np.abs(moved[upper[away]]).max() < 0.05 * drop
    # The nose and everything from the lower eyelids up stay still; the cheeks may stretch.
    nose = ((skin[:, 1] > face.feature_point_position("9.15")[1])
            & (np.abs(skin[:, 0]) < face.feature_point_position("9.1")[0]))
    upper_face = skin[:, 1] > face.feature_point_position("3.3")[1]
    assert np.abs(moved[nose | upper_face]).max() == 0


def _upper_and_lower_lip(face: FaceModel) -> tuple[np.ndarray, np.ndarray]:
    """Skin vertices of the upper and lower lip: near the mouth, nearer (along the surface)
    to the upper or the lower inner lip midpoint."""
    skin = face.meshes["skin"]
    graph = edge_graph(skin.vertices, skin.faces)
    fp = face.feature_points
    d_up, d_low = dijkstra(graph, indices=[fp["2.2"].vertex, fp["2.3"].vertex])
    mouth = face.feature_point_position("2.2")
    half_width = abs(face.feature_point_position("8.3")[0])
    v = skin.vertices
    facing = skin.vertex_normals[:, 2] > 0.3  # the outer surface, not the mouth cavity
    near = ((np.abs(v[:, 0]) < 0.8 * half_width) & (np.abs(v[:, 1] - mouth[1]) < 0.012)
            & (v[:, 2] > mouth[2] - 0.01) & facing)
    return np.flatnonzero(near & (d_up < d_low)), np.flatnonzero(near & (d_low < d_up))


def test_closed_mouth_lower_lip_faps_leave_the_upper_lip_still(face, deformer):
    upper, lower = _upper_and_lower_lip(face)
    assert len(upper) > 20 and len(lower) > 20
    skin = face.meshes["skin"].vertices
    for number, still in ((5, upper), (10, upper), (11, upper), (52, upper), (57, upper),
                          (58, upper), (4, lower), (8, lower), (9, lower), (51, lower),
                          (55, lower), (56, lower)):
        f = fap(number)
        moved = _skin(deformer, deformer.deform(_one(number, 300))) - skin
        fp_motion = np.linalg.norm(moved[face.feature_points[f.feature_points[0]].vertex])
        worst = np.linalg.norm(moved[still], axis=1).max()
        assert worst < 0.05 * fp_motion, f"FAP {number}: {worst / fp_motion:.1%}"


def test_mirrored_faps_deform_symmetrically(face, deformer):
    rng = np.random.default_rng(3)
    values = np.zeros(68)
    lefts = {a for a, _ in LEFT_RIGHT_PAIRS}
    for f in FAPS[2:]:
        x_motion = f.direction is not None and abs(f.direction[0]) > 0.5
        midline = f.number not in lefts and all(f.number != b for _, b in LEFT_RIGHT_PAIRS)
        if midline and not x_motion and f.motion == "translation":
            values[f.index] = rng.uniform(-200, 200) if f.bidirectional else rng.uniform(0, 200)
    for a, b in LEFT_RIGHT_PAIRS:
        if a in (23, 24):  # eyeball yaw is parallel: mirrored gaze is not a pair of equal values
            continue
        values[a - 1] = values[b - 1] = rng.uniform(0, 200)
    skin = face.meshes["skin"]
    mirror = mirror_pairs(skin.vertices, skin.faces)
    moved = _skin(deformer, deformer.deform(values))
    assert np.abs(moved[mirror] * [-1, 1, 1] - moved).max() < 1e-9
    left = deformer.deform(values)[deformer.slices["left_eye"]]
    right = deformer.deform(values)[deformer.slices["right_eye"]]
    assert np.abs(np.sort(left * [-1, 1, 1], axis=0) - np.sort(right, axis=0)).max() < 1e-9


@pytest.mark.parametrize("number,mesh,pupil", [(23, "left_eye", "3.5"), (26, "right_eye", "3.6")])
def test_eyeballs_rotate_rigidly_by_the_fap_angle(face, deformer, number, mesh, pupil):
    value = 20_000  # 0.2 rad
    eye = face.meshes[mesh].vertices
    centre, _ = fit_sphere(eye)
    moved = deformer.deform(_one(number, value))[deformer.slices[mesh]]
    pair = np.linalg.norm(eye[:, None] - eye[None], axis=2)
    pair_moved = np.linalg.norm(moved[:, None] - moved[None], axis=2)
    assert np.abs(pair - pair_moved).max() < 1e-12
    p = face.feature_points[pupil].vertex
    a, b = eye[p] - centre, moved[p] - centre
    angle = np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b))
    assert angle == pytest.approx(value * 1e-5, abs=1e-6)
    f = fap(number)
    axis = np.cross(a, b)
    assert axis @ f.direction > 0  # turns the right way about the FAP's axis
    assert np.array_equal(deformer.deform(_one(number, value))[deformer.slices["skin"]],
                          face.meshes["skin"].vertices)


def test_jaw_carries_lower_teeth_and_head_turns_everything(face, deformer):
    units = face.fapu
    moved = deformer.deform(_one(3, 400))
    teeth = deformer.slices["lower_teeth"]
    offset = moved[teeth] - deformer.neutral[teeth]
    assert np.allclose(offset, [0, -400 * units.MNS, 0])
    upper = deformer.slices["upper_teeth"]
    assert np.array_equal(moved[upper], deformer.neutral[upper])
    yawed = deformer.deform(_one(49, 30_000))
    pivot = face.feature_point_position("7.1")
    for s in deformer.slices.values():
        before = deformer.neutral[s] - pivot
        after = yawed[s] - pivot
        assert np.allclose(np.linalg.norm(before, axis=1), np.linalg.norm(after, axis=1))
    nose = _fp_row(face, deformer, "9.3")
    assert yawed[nose, 0] > deformer.neutral[nose, 0]  # yaw turns the nose to the face's left


def test_pupil_dilation_grows_the_pupil(face, deformer):
    eye = face.meshes["left_eye"].vertices
    moved = deformer.deform(_one(29, 200))[deformer.slices["left_eye"]]
    change = np.linalg.norm(moved - eye, axis=1)
    assert change.max() == pytest.approx(200 * face.fapu.IRISD / 2, rel=1e-6)
    assert change[face.feature_points["3.5"].vertex] == 0  # the pupil centre stays


def test_every_real_file_plays_in_a_sane_box(face, deformer, xface_files):
    lo, hi = face.bounds
    size = float((hi - lo).max())
    for path in xface_files:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            seq = read_fap(path)
        frames = deformer.deform_batch(deformer.effective_values(seq))
        assert np.all(np.isfinite(frames))
        assert frames.min(axis=(0, 1)).min() >= (lo - 0.1 * size).min()
        assert np.all(frames.min(axis=(0, 1)) >= lo - 0.1 * size), path.name
        assert np.all(frames.max(axis=(0, 1)) <= hi + 0.1 * size), path.name
        skin = frames[:, deformer.slices["skin"]]
        assert np.abs(skin - face.meshes["skin"].vertices).max() < 0.06, path.name


def test_piecewise_linear_intervals_follow_the_integral_rule():
    base = default_face(triangles=1_000)
    disp = np.array([[[1.0, 0, 0], [0, 2.0, 0], [0, 0, 3.0]]])  # one vertex, 3 intervals
    table = FaceDefTable(33, meshes=[FaceDefMesh("skin", [-100.0, 0.0, 50.0, 200.0], [7],
                                                 disp)], origin="user")
    face = FaceModel(base.meshes.values(), base.feature_points, [table])
    d = Deformer(face)
    row = d.slices["skin"].start + 7
    expect = {
        -150.0: [-150.0, 0, 0],  # the first interval extends below its border
        -50.0: [-50.0, 0, 0],
        25.0: [0, 50.0, 0],
        100.0: [0, 100.0, 150.0],  # 50 units at 2.0, then 50 at 3.0
        300.0: [0, 100.0, 750.0],  # the last interval extends past its border
    }
    for value, offset in expect.items():
        got = d.deform(_one(33, value))[row] - d.neutral[row]
        assert np.allclose(got, offset), value


def test_user_table_overrides_the_automatic_one(tmp_path):
    base = default_face(triangles=1_000)
    user = FaceDefTable(33, meshes=[FaceDefMesh("skin", [-1000.0, 1000.0], [0],
                                                [[[0.0, 1e-5, 0.0]]])], origin="user")
    face = FaceModel(base.meshes.values(), base.feature_points, [user])
    animated, report = build_fat(face)
    assert 33 in report.kept_user and 33 not in report.built
    assert [t.origin for t in animated.tables_for(33)] == ["user"]
    path = tmp_path / "face.xml"
    write_face(animated, path)
    again = read_face(path)
    d = Deformer(again)
    moved = d.deform(_one(33, 100)) - d.neutral
    assert np.allclose(moved[d.slices["skin"].start], [0, 1e-3, 0])
    assert np.count_nonzero(np.abs(moved).sum(axis=1)) == 1
    rebuilt, _ = build_fat(again)  # rebuilding keeps the hand-tuned entry
    assert [t.origin for t in rebuilt.tables_for(33)] == ["user"]


def test_tables_survive_the_face_definition_file(face, deformer, tmp_path):
    path = tmp_path / "animated.xml"
    write_face(face, path)
    d = Deformer(read_face(path))
    values = np.random.default_rng(5).normal(0, 150, (4, 68))
    values[:, :2] = 0
    assert np.array_equal(d.deform_batch(values), deformer.deform_batch(values))


def test_single_and_batched_paths_agree(deformer):
    values = np.random.default_rng(9).normal(0, 200, (20, 68))
    values[:, :2] = 0
    batch = deformer.deform_batch(values)
    for k in (0, 7, 19):
        assert np.allclose(batch[k], deformer.deform(values[k]), atol=1e-15)


def test_high_level_faps_expand_through_the_definitions(face, deformer):
    seq = FapSequence.zeros(2, active=())
    seq.mask[:, :2] = True
    seq.visemes[0] = [10, 1, 63, 0]  # all of viseme 10 (A:)
    seq.visemes[1] = [10, 1, 21, 0]  # a third of 10, two thirds of 1 (p, b, m)
    seq.expressions[0] = [1, 63, 0, 0, 0, 0]  # full joy
    seq.expressions[1] = [6, 31, 2, 63, 0, 0]  # half surprise plus full sadness
    seq = FapSequence(seq.values, seq.mask, visemes=seq.visemes, expressions=seq.expressions)
    got = deformer.deform_batch(deformer.effective_values(seq))
    vis, exp = default_visemes(), default_expressions()

    def low(defs: dict[int, float], scale: float) -> np.ndarray:
        v = np.zeros(68)
        for number, value in defs.items():
            v[number - 1] += scale * value
        return v

    first = low(vis[10], 1.0) + low(exp[1], 1.0)
    second = low(vis[10], 21 / 63) + low(vis[1], 42 / 63) + low(exp[6], 31 / 63) + low(exp[2],
                                                                                        1.0)
    assert np.allclose(got[0], deformer.deform(first))
    assert np.allclose(got[1], deformer.deform(second))


def test_user_table_on_one_mesh_keeps_the_automatic_entries_on_others(face):
    skin_only = FaceDefTable(3, meshes=[FaceDefMesh("skin", [0.0, 1000.0], [0],
                                                    [[[0.0, -1e-5, 0.0]]])], origin="user")
    tuned = FaceModel(face.meshes.values(), face.feature_points, [*face.tables, skin_only],
                      visemes=face.visemes, expressions=face.expressions)
    d = Deformer(tuned)
    moved = d.deform(_one(3, 400)) - d.neutral
    skin = moved[d.slices["skin"]]
    assert np.count_nonzero(np.abs(skin).sum(axis=1)) == 1  # the user's entry alone
    teeth = moved[d.slices["lower_teeth"]]
    assert np.allclose(teeth, [0, -400 * face.fapu.MNS, 0])  # the teeth still follow the jaw


def test_fap1_and_fap2_tables_are_driven_by_the_blend_and_intensity(face):
    row = 5
    viseme = FaceDefTable(1, meshes=[FaceDefMesh("skin", [0.0, 63.0], [row],
                                                 [[[0.0, 0.0, 1e-4]]])], high_level_select=4,
                          origin="user")
    joy = FaceDefTable(2, meshes=[FaceDefMesh("skin", [0.0, 63.0], [row],
                                              [[[1e-4, 0.0, 0.0]]])], high_level_select=1,
                       origin="user")
    tuned = FaceModel(face.meshes.values(), face.feature_points, [*face.tables, viseme, joy])
    d = Deformer(tuned)
    seq = FapSequence.zeros(3, active=())
    seq.mask[:, :2] = True
    seq.visemes[:] = [[4, 0, 63, 0], [4, 0, 21, 0], [0, 4, 21, 0]]
    seq.expressions[:] = [[1, 63, 0, 0, 0, 0], [0, 0, 1, 30, 0, 0], [0, 0, 0, 0, 0, 0]]
    seq = FapSequence(seq.values, seq.mask, visemes=seq.visemes, expressions=seq.expressions)
    moved = d.deform_batch(d.effective_values(seq))[:, d.slices["skin"].start + row]
    offset = moved - d.neutral[d.slices["skin"].start + row]
    assert np.allclose(offset[:, 2], [63e-4, 21e-4, 42e-4])  # viseme 4's share of the blend
    assert np.allclose(offset[:, 0], [63e-4, 30e-4, 0.0])  # joy's intensity, either slot


def test_a_fine_mesh_does_not_tear_when_the_jaw_opens(fine):
    """At 100k triangles the jaw's region used to end in a one-edge jump from the lip corners
    across the cheeks, which folded 210 skin triangles over; its weights are now smoothed over
    a share of the mouth width, whatever the resolution."""
    d = Deformer(fine)
    skin = fine.meshes["skin"]
    f = skin.faces
    moved = d.mesh_positions(d.deform(_one(3, 500)))["skin"]

    def normals(p):
        return np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])

    n0, n1 = normals(skin.vertices), normals(moved)
    cos = (n0 * n1).sum(axis=1) / np.maximum(
        np.linalg.norm(n0, axis=1) * np.linalg.norm(n1, axis=1), 1e-30)
    assert (cos < 0).sum() == 0  # no triangle folds over
    assert (cos < 0.5).sum() <= 20  # and hardly any turns by more than 60 degrees
