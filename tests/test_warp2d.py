"""The warped 2D player (issue 6, part 2): its frames follow the 3D renderer's, its file
round-trips, its references stay in their folder.

The reference is the 3D renderer with the same frontal camera: the 2D face is built from
the default face at 320x240 and both players are given the same FAP values. Positions are
compared through the feature points (the 2D table holds the projected 3D motion, exact at
every interval border, so they agree to a small fraction of a pixel), pixels through the
mean absolute difference, and the mouth through the pixels inside the inner lip contour.
"""

from __future__ import annotations

import argparse
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from lxml import etree

from facecast.animation.engine import Deformer
from facecast.cli.face2d import register as add_face2d_parser
from facecast.cli.render import run as cmd_render_2d
from facecast.errors import FacecastError, FaceDefinitionError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.fapu import AU_RADIANS
from facecast.player.face2d import (
    DRAW_ORDER,
    FACE2D_NAMESPACE,
    Face2D,
    build_face2d,
    face2d_from_xml,
    face2d_to_xml,
    face2d_xml_schema,
    read_face2d,
    write_face2d,
)
from facecast.player.render3d import Renderer
from facecast.player.warp2d import Warp2DPlayer, render_animation
from tests.faces import animated_default_face

W, H = 320, 240
#: The feature points of the mouth and eyelid FAPs compared between 2D and 3D.
POINTS = ("2.2", "2.3", "2.4", "2.5", "3.1", "3.2", "3.3", "3.4", "8.1", "8.2")
#: The inner lip contour, around the mouth.
INNER_LIP = ("2.4", "2.6", "2.2", "2.7", "2.5", "2.9", "2.3", "2.8")
#: Mouth and eyelid FAP values (FAPU) the 2D frames must follow.
CASES = {
    "open_jaw": {3: 600},
    "lips_apart": {4: -150, 5: -250},  # upper lip up, lower lip down
    "eyelids": {19: 500, 20: 500, 21: 250, 22: 250},
    "lip_corners": {12: 250, 13: 250},
    "speech": {3: 400, 4: 60, 5: -80, 12: 150, 13: 150, 19: 300, 20: 300},
}
#: The FAPs of the default face that move only along the viewing axis (the z criterion).
Z_DROPPED = {14, 16, 17, 27, 28}


def _values(setting: dict[int, float]) -> np.ndarray:
    v = np.zeros(68)
    for fap, value in setting.items():
        v[fap - 1] = value
    return v


@pytest.fixture(scope="module")
def face3d():
    face, _ = animated_default_face()
    return face


@pytest.fixture(scope="module")
def face2d(face3d) -> Face2D:
    return build_face2d(face3d, W, H)


@pytest.fixture(scope="module")
def player(face2d) -> Warp2DPlayer:
    return Warp2DPlayer(face2d)


@pytest.fixture(scope="module")
def reference(face3d):
    """The 3D side: deformer and renderer (frontal, same size)."""
    return Deformer(face3d), Renderer(face3d, W, H, "frontal")


def _render3d(reference, values):
    deformer, renderer = reference
    positions = deformer.deform(values)
    return renderer.render(positions), deformer.mesh_positions(positions)


def _projected(reference, parts, face3d, fp):
    _, renderer = reference
    b = face3d.feature_points[fp]
    xy, _ = renderer.camera.project(parts[b.mesh][b.vertex][None])
    return xy[0]


def _face_mask(neutral: np.ndarray) -> np.ndarray:
    from facecast.player.render3d import DEFAULT_BACKGROUND

    return np.any(neutral != np.array(DEFAULT_BACKGROUND, np.uint8), axis=2)


# ---------------------------------------------------------------------------------------------
# the neutral frame, the layers, the structure


def test_neutral_frame_is_the_portrait(face2d, player, reference):
    from facecast.player.face2d import eyeball_footprint

    _, renderer = reference
    neutral3d = renderer.render(None)
    assert np.array_equal(face2d.portrait, neutral3d)
    neutral = player.render(None)
    assert np.array_equal(player.render(np.zeros(68)), neutral)
    # the neutral frame is the portrait, but on the eyeballs, which keep their own picture
    # (the 3D renderer's dark lid crevice would move with the gaze): a few pixels there
    eyes = eyeball_footprint(face2d, ["left_eye", "right_eye"])
    differs = np.any(neutral != face2d.portrait, axis=2)
    assert not (differs & ~eyes).any()
    assert differs.sum() < 0.002 * differs.size
    # every layer that shows at rest agrees with the portrait there, off the eyeballs
    shown = player.layer_map()
    for k, role in enumerate(player.layers):
        where = (shown == k) & ~eyes
        assert np.array_equal(face2d.images[role][where], face2d.portrait[where])
    assert (shown == player.layers.index("interior")).sum() > 50


def test_the_2d_face_is_flat_layered_and_drawn_in_order(face2d, face3d):
    names = list(face2d.face.meshes)
    assert names == [n for n in DRAW_ORDER if n in names]
    assert {"frame", "mouth", "skin", "left_eye", "right_eye", "lower_teeth"} <= set(names)
    assert set(face2d.images) == {"portrait", "interior", "jaw"}
    for mesh in face2d.face.meshes.values():
        assert np.all(mesh.vertices[:, 2] == 0)
        np.testing.assert_allclose(mesh.uv * [W, H], mesh.vertices[:, :2], atol=1e-9)
    assert face2d.face.meshes["skin"].texture == "portrait"
    assert face2d.face.meshes["lower_teeth"].texture == "jaw"
    assert face2d.face.meshes["left_eye"].texture == "interior"
    # only visible vertices: far fewer than the 3D skin; the frame reaches the image corners
    assert face2d.face.meshes["skin"].n_vertices < 0.7 * face3d.meshes["skin"].n_vertices
    frame = face2d.face.meshes["frame"].vertices[:, :2]
    for corner in ([0, 0], [W, 0], [0, H], [W, H]):
        assert np.any(np.all(frame == corner, axis=1))
    # the visible feature points are bound, hidden ones (tongue, back of the head) are not
    points = face2d.face.feature_points
    assert set(POINTS) | {"3.5", "3.6", "9.15"} <= set(points)
    assert not {"6.1", "7.1", "11.6"} & set(points)
    # the whole picture is covered at rest: the skin's slit is closed, the frame meets it
    assert (Warp2DPlayer(face2d).layer_map() >= 0).mean() > 0.99


def test_numpy_positions_match_the_engine_on_the_2d_face(face2d, player):
    """The 2D face is itself a face definition: the engine deforms it like the player."""
    deformer = Deformer(face2d.face)
    rng = np.random.default_rng(1)
    for _ in range(5):
        v = np.zeros(68)
        for fap in rng.choice(face2d.faps(), size=8, replace=False):
            v[fap - 1] = rng.uniform(-300, 600)
        v[49] = rng.uniform(-20000, 20000)
        np.testing.assert_allclose(player.positions(v), deformer.deform(v)[:, :2],
                                   rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# the 2D frames follow the 3D ones


@pytest.mark.parametrize("case", sorted(CASES))
def test_feature_points_follow_the_3d_deformation(case, face3d, player, reference):
    values = _values(CASES[case])
    _, parts = _render3d(reference, values)
    points2d = player.feature_points(values)
    for fp in POINTS:
        err = np.linalg.norm(points2d[fp] - _projected(reference, parts, face3d, fp))
        assert err < 0.5, f"{case}: feature point {fp} is {err:.3f} px from the 3D one"
    neutral = player.feature_points()
    moved = max(np.linalg.norm(points2d[fp] - neutral[fp]) for fp in POINTS)
    assert moved > 1.0, f"{case}: nothing moved"


@pytest.mark.parametrize("case", sorted(CASES))
def test_frames_match_the_3d_frames(case, face2d, player, reference):
    """Mean absolute difference to the 3D frame, against the neutral portrait's.

    The 2D player keeps the neutral portrait's shading (it warps pixels; the 3D renderer
    relights every deformed triangle) and shows a flat cavity colour where the 3D renderer
    draws the inside of the mouth, so it cannot match exactly. It must explain most of the
    change: on the pixels the 3D frame changed (by more than 6 levels, grown by 2 px) its
    difference is at most 60 % of the neutral portrait's (measured 19-53 %), and over the
    whole face it stays below 1.5 grey levels (measured 0.3-1.2)."""
    values = _values(CASES[case])
    image3d, _ = _render3d(reference, values)
    image2d = player.render(values).astype(int)
    neutral = face2d.portrait.astype(int)
    changed = (np.abs(image3d.astype(int) - neutral).max(axis=2) > 6).astype(np.uint8)
    roi = cv2.dilate(changed, np.ones((5, 5), np.uint8)) > 0
    assert roi.sum() > 100
    mad_2d = np.abs(image2d - image3d)[roi].mean()
    mad_neutral = np.abs(neutral - image3d)[roi].mean()
    assert mad_2d < 0.6 * mad_neutral, (case, mad_2d, mad_neutral)
    face = _face_mask(face2d.portrait)
    assert np.abs(image2d - image3d)[face].mean() < 1.5


def test_the_mouth_opens_onto_the_teeth_and_tongue_layer(face3d, face2d, player, reference):
    values = _values({3: 700, 5: -100})
    image3d, parts = _render3d(reference, values)
    image2d = player.render(values)
    contour = np.array([player.feature_points(values)[fp] for fp in INNER_LIP])
    inside = np.zeros((H, W), np.uint8)
    cv2.fillPoly(inside, [np.round(contour * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
    inside = cv2.erode(inside, np.ones((3, 3), np.uint8)) > 0
    assert inside.sum() >= 30
    neutral = face2d.portrait.astype(int)
    for image in (image2d, image3d):
        change = np.abs(image.astype(int) - neutral).max(axis=2)[inside]
        assert change.mean() > 25 and (change > 10).mean() > 0.8
    # in 2D those pixels come from the layers behind the skin, and are dark like the 3D cavity
    player_layers = player.layer_map(player.positions(values))
    behind = [player.layers.index(r) for r in ("interior", "jaw")]
    assert np.isin(player_layers[inside], behind).mean() > 0.95
    assert abs(image2d[inside].mean() - image3d[inside].mean()) < 40
    # the 3D contour agrees with the 2D one
    contour3d = np.array([_projected(reference, parts, face3d, fp) for fp in INNER_LIP])
    assert np.abs(contour3d - contour).max() < 0.5


def test_eyelids_close_over_the_eyes(player, reference):
    """The band the upper lids sweep over (from the neutral to the moved lid centre) turns
    from eye to skin in both players. (Beyond about half closed, 500 units, the 3D frames
    show the eyeball poking through the lid, so the comparison stops below.)"""
    values = _values({19: 400, 20: 400})
    image3d, _ = _render3d(reference, values)
    image2d = player.render(values).astype(int)
    portrait = player.face2d.portrait.astype(int)
    before, after = player.feature_points(), player.feature_points(values)
    for lid in ("3.1", "3.2"):
        x = int(before[lid][0])
        band = (slice(int(np.ceil(before[lid][1])), int(np.floor(after[lid][1]))),
                slice(x - 1, x + 2))
        assert band[0].stop - band[0].start >= 2
        covered = np.abs(image2d[band] - portrait[band]).mean()
        assert covered > 20
        assert np.abs(image2d[band] - image3d[band]).mean() < \
            0.5 * np.abs(portrait[band] - image3d[band]).mean()


def test_eyeball_rotation_translates_the_iris(face3d, player, reference):
    values = _values({23: 25000, 25: -15000})  # left eye: look to the face's left and up
    _, parts = _render3d(reference, values)
    moved = player.feature_points(values)["3.5"]
    assert np.linalg.norm(moved - _projected(reference, parts, face3d, "3.5")) < 0.3
    assert np.linalg.norm(moved - player.feature_points()["3.5"]) > 1.0
    # the iris region moves rigidly: every left-eye vertex within the iris by the same vector
    sl = player.slices["left_eye"]
    delta = (player.positions(values) - player.neutral)[sl]
    pupil = player.face2d.face.feature_points["3.5"].vertex
    neutral = player.feature_points()
    iris_radius = 0.5 * abs(neutral["3.1"][1] - neutral["3.3"][1])  # IRISD0 / 2
    near = np.linalg.norm(player.neutral[sl] - player.neutral[sl][pupil], axis=1) \
        < 0.8 * iris_radius
    assert near.sum() >= 3
    np.testing.assert_allclose(delta[near], np.broadcast_to(delta[pupil], delta[near].shape),
                               atol=1e-9)


def test_head_roll_rotates_in_the_image_plane(face3d, face2d, player, reference):
    values = _values({50: 12000})  # 0.12 rad, tilting to the face's right
    angle = 12000 * AU_RADIANS
    _, parts = _render3d(reference, values)
    table = next(t for t in face2d.face.tables if t.fap == 50)
    assert {tr.mesh for tr in table.transforms} == set(face2d.face.meshes)
    pivot = table.transforms[0].center[:2]
    _, renderer = reference
    xy71, _ = renderer.camera.project(face3d.feature_point_position("7.1")[None])
    np.testing.assert_allclose(pivot, [xy71[0, 0], H - xy71[0, 1]], atol=1e-9)
    q = player.neutral - pivot
    c, s = np.cos(angle), np.sin(angle)
    expected = pivot + np.c_[c * q[:, 0] - s * q[:, 1], s * q[:, 0] + c * q[:, 1]]
    np.testing.assert_allclose(player.positions(values), expected, atol=1e-9)
    # counter-clockwise on screen: the top of the head goes to the viewer's left
    points = player.feature_points(values)
    assert points["11.1"][0] < player.feature_points()["11.1"][0] - 5
    for fp in ("2.2", "3.5", "3.6", "8.3", "11.1"):
        err = np.linalg.norm(points[fp] - _projected(reference, parts, face3d, fp))
        assert err < 1.0, (fp, err)


def test_dropped_faps_have_no_effect(face2d, player):
    dropped = face2d.dropped
    assert {43, 44, 45, 46, 47, 48, 49} <= set(dropped)
    z_dropped = {f for f, why in dropped.items() if "viewing axis" in why}
    assert z_dropped == Z_DROPPED
    assert not set(dropped) & set(face2d.faps())
    assert 50 in face2d.faps() and 3 in face2d.faps() and 19 in face2d.faps()
    for fap in sorted(set(dropped)):
        value = 20000 if fap in (47, 48, 49) else 500
        image = player.render(_values({fap: value}))
        assert np.array_equal(image, player.render(None)), f"FAP {fap} changed the picture"


def test_the_z_criterion(face3d):
    """|dz| > 2 |(dx, dy)|, summed over the visible moving vertices, drops a FAP: hand-tuned
    tables move the nose tip along (0.3, 0, 1) (ratio 3.3: dropped) and (1, 0, 1) (ratio 1:
    kept, its 2D table the projected x motion)."""
    from facecast.model.face_model import FaceDefMesh, FaceDefTable, FaceModel

    tip = face3d.feature_points["9.3"].vertex
    user = [FaceDefTable(fap, [FaceDefMesh("skin", [-1000.0, 1000.0], [tip],
                                           np.array([[direction]]) * 1e-5)], origin="user")
            for fap, direction in ((61, [0.3, 0.0, 1.0]), (62, [1.0, 0.0, 1.0]))]
    face = FaceModel(face3d.meshes.values(), face3d.feature_points, [*face3d.tables, *user],
                     visemes=face3d.visemes, expressions=face3d.expressions, name="z")
    small = build_face2d(face, 160, 120)
    assert 61 in small.dropped and "viewing axis" in small.dropped[61]
    assert 62 in small.faps() and 62 not in small.dropped
    entry = next(t for t in small.face.tables if t.fap == 62).meshes[0]
    assert entry.mesh == "skin" and len(entry.coord_index) == 1
    rate = entry.displacements[0, -1]
    assert rate[0] > 0 and abs(rate[1]) < 0.1 * rate[0] and rate[2] == 0
    lenient = build_face2d(face, 160, 120, z_dominance=5.0)
    assert 61 in lenient.faps()


def test_high_level_faps_and_sequences(face2d, player):
    seq = FapSequence.zeros(3, active=(1, 3))
    seq.values[1, 2] = 500
    seq.visemes[2] = [10, 0, 63, 0]  # viseme 10 (A:) at full blend: an open mouth
    frames = list(render_animation(face2d, seq))
    assert len(frames) == 3 and frames[0].shape == (H, W, 3)
    assert np.array_equal(frames[0], player.render(None))
    assert np.array_equal(frames[1], player.render(_values({3: 500})))
    assert not np.array_equal(frames[2], frames[0])
    assert np.array_equal(player.render(seq[1]), frames[1])
    assert np.array_equal(player.render({"open_jaw": 500}), frames[1])


def test_skipping_what_did_not_move_changes_no_pixel(face2d):
    """Static portrait triangles are skipped or copied (dirty tiles); drawing every triangle
    the slow way gives the same pictures."""
    fast, slow = Warp2DPlayer(face2d), Warp2DPlayer(face2d)
    slow._identity[:] = 0
    for setting in [*CASES.values(), {50: 9000}, {23: 20000, 29: 300, 31: 200},
                    {8: 120, 10: -90, 39: 200, 65: 300}]:
        values = _values(setting)
        assert np.array_equal(fast.render(values), slow.render(values)), setting


def test_scaled_output(face2d):
    small = Warp2DPlayer(face2d, 160, 120)
    image = small.render(None)
    assert image.shape == (120, 160, 3)
    expected = cv2.resize(face2d.portrait, (160, 120), interpolation=cv2.INTER_LINEAR)
    differ = np.abs(image.astype(int) - expected).max(axis=2)
    # the same bilinear resampling, but at the eyes' rims the eyeball's pixels blend with
    # the interior layer's instead of the lids'
    assert (differ > 2).sum() <= 20 and differ.mean() < 0.05
    big = Warp2DPlayer(face2d).feature_points(_values({3: 600}))
    half = small.feature_points(_values({3: 600}))
    np.testing.assert_allclose(half["2.3"], big["2.3"] / 2, atol=1e-9)


def test_bad_input_is_refused(player):
    with pytest.raises(FacecastError):
        player.render(np.zeros(5))
    with pytest.raises(FacecastError):
        player.render(np.full(68, np.nan))
    with pytest.raises(FacecastError):
        player.render(np.zeros((2, 68)))


# ---------------------------------------------------------------------------------------------
# the file


def test_face2d_xml_round_trips_losslessly(face2d, tmp_path):
    path = tmp_path / "face2d.xml"
    write_face2d(face2d, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "face2d.interior.png", "face2d.jaw.png", "face2d.portrait.png", "face2d.xml"]
    again = read_face2d(path)
    assert again.equals(face2d)
    assert again.dropped == face2d.dropped
    for role, image in face2d.images.items():
        assert np.array_equal(again.images[role], image)
    assert face2d_to_xml(again, "face2d") == path.read_bytes()
    values = _values({3: 500, 12: 200, 19: 600, 50: 8000})
    assert np.array_equal(Warp2DPlayer(again).render(values), Warp2DPlayer(face2d).render(values))
    # the file is valid against face2d.xsd, which imports face_definition.xsd
    root = etree.fromstring(path.read_bytes())
    assert face2d_xml_schema().validate(root)
    assert root.tag == f"{{{FACE2D_NAMESPACE}}}Face2D"
    inner = root.find("{urn:facecast:fdp:1}FaceDefinition")
    assert inner is not None
    skin = inner.find(".//{urn:facecast:fdp:1}Mesh[@name='skin']")
    assert skin.get("texture") == "face2d.portrait.png"


def _written(face2d, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "f.xml"
    write_face2d(face2d, path)
    return path


def _edit(path: Path, old: str, new: str) -> bytes:
    data = path.read_bytes().replace(old.encode(), new.encode())
    path.write_bytes(data)
    return data


def test_hostile_layer_paths_are_refused(face2d, tmp_path):
    folder = tmp_path / "in"
    _written(face2d, folder)
    shutil.copy(folder / "f.portrait.png", tmp_path / "outside.png")
    for k, (href, expect) in enumerate((("../outside.png", "'..'"),
                         ("/etc/passwd", "conform"),
                         ("C:/outside.png", "conform"),
                         ("sub\\x.png", "conform"),
                         ("./f.portrait.png", "'.'"),
                         ("missing.png", "does not exist"))):
        fresh = _written(face2d, tmp_path / f"case{k}")
        _edit(fresh, 'href="f.portrait.png"', f'href="{href}"')
        with pytest.raises(FaceDefinitionError, match=expect):
            read_face2d(fresh)
    # a symbolic link inside the folder that leads outside it
    if hasattr(os, "symlink"):
        link_dir = tmp_path / "link"
        linked = _written(face2d, link_dir)
        (link_dir / "f.portrait.png").unlink()
        os.symlink(tmp_path / "outside.png", link_dir / "f.portrait.png")
        with pytest.raises(FaceDefinitionError, match="outside"):
            read_face2d(linked)
    # a mesh texture outside the folder, or naming no layer
    for k, (texture, expect) in enumerate((("../outside.png", "'..'"), ("other.png", "Layer"))):
        fresh = _written(face2d, tmp_path / f"tex{k}")
        _edit(fresh, 'texture="f.interior.png"', f'texture="{texture}"')
        with pytest.raises(FaceDefinitionError, match=expect):
            read_face2d(fresh)


def test_broken_layer_images_are_refused(face2d, tmp_path):
    path = _written(face2d, tmp_path / "size")
    cv2.imwrite(str(tmp_path / "size" / "f.jaw.png"), np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(FaceDefinitionError, match="10x10"):
        read_face2d(path)
    path = _written(face2d, tmp_path / "fake")
    (tmp_path / "fake" / "f.jaw.png").write_bytes(b"not a png at all, just text" * 4)
    with pytest.raises(FaceDefinitionError, match="not a PNG"):
        read_face2d(path)
    path = _written(face2d, tmp_path / "grey")
    cv2.imwrite(str(tmp_path / "grey" / "f.jaw.png"), np.zeros((H, W), np.uint8))
    with pytest.raises(FaceDefinitionError, match="RGB"):
        read_face2d(path)


def test_malformed_face2d_files_are_refused(face2d, tmp_path):
    path = _written(face2d, tmp_path / "m")
    data = path.read_bytes()
    with pytest.raises(FaceDefinitionError, match="version"):
        face2d_from_xml(data.replace(b'version="1" width', b'version="2" width'), path)
    with pytest.raises(FaceDefinitionError, match="Face2D"):
        face2d_from_xml(b'<?xml version="1.0"?><FaceDefinition xmlns="urn:facecast:fdp:1"/>',
                        path)
    with pytest.raises(FaceDefinitionError, match="DOCTYPE"):
        face2d_from_xml(b'<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "b">]>'
                        + data.split(b"?>", 1)[1], path)
    # a mesh off the image plane is not a 2D face
    text = data.decode()
    start = text.index("<coord>", text.index('name="skin"')) + len("<coord>\n")
    end = text.index("\n", start)
    x, y, _ = text[start:end].split()
    bad = text[:start] + f"{x} {y} 1.0" + text[end:]
    with pytest.raises(FaceDefinitionError, match="z = 0"):
        face2d_from_xml(bad.encode(), path)
    # the embedded face definition's own errors keep their line in the 2D face file
    line = text[:start].count("\n") + 1
    bad = text[:start] + "1.0 nan 0.0" + text[end:]
    with pytest.raises(FaceDefinitionError) as info:
        face2d_from_xml(bad.encode(), path)
    assert info.value.line == line


# ---------------------------------------------------------------------------------------------
# command line


def test_cmd_face2d_and_render_2d(face3d, tmp_path, capsys):
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap

    face_path = tmp_path / "face.xml"
    write_face(face3d, face_path)
    parser = argparse.ArgumentParser()
    add_face2d_parser(parser.add_subparsers())
    out = tmp_path / "out" / "face2d.xml"
    args = parser.parse_args(["face2d", str(face_path), "-o", str(out), "--size", "160x120"])
    assert args.func(args) == 0
    assert "wrote" in capsys.readouterr().out
    face2d = read_face2d(out)
    assert (face2d.width, face2d.height) == (160, 120)
    seq = FapSequence.zeros(4, active=(3, 19))
    seq.values[1:, 2] = [200, 400, 600]
    seq.values[3, 18] = 800
    anim = tmp_path / "anim.fap"
    write_fap(seq, anim)
    for face_arg in (out, face_path):  # a 2D face file, or a face definition built on the fly
        frames = tmp_path / f"frames-{face_arg.stem}"
        ns = argparse.Namespace(animation=str(anim), face=str(face_arg), output=str(frames),
                                size="160x120", fps=None, mode="2d")
        assert cmd_render_2d(ns) == 0
        pngs = sorted(frames.glob("*.png"))
        assert len(pngs) == 4
        first = cv2.imread(str(pngs[0]))[:, :, ::-1]
        assert np.array_equal(first, Warp2DPlayer(face2d).render(None))
        last = cv2.imread(str(pngs[-1]))[:, :, ::-1]
        assert not np.array_equal(last, first)


def test_write_face2d_is_all_or_nothing(face2d, tmp_path):
    from facecast.errors import OutputError
    from facecast.player.face2d import write_face2d

    (tmp_path / "taken.xml").mkdir()
    with pytest.raises(OutputError, match="folder"):
        write_face2d(face2d, tmp_path / "taken.xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.xml"]  # no stray images
    write_face2d(face2d, tmp_path / "ok.xml")
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("ok")) == [
        "ok.interior.png", "ok.jaw.png", "ok.portrait.png", "ok.xml"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries


def test_absurd_frame_rates_are_clear_errors(face3d):
    from facecast.cli.common import resampled
    from facecast.errors import FacecastError, OptionError
    from facecast.player.window import WindowPlayer

    seq = FapSequence.zeros(125, fps=25, active=(3,))
    for fps in (1e9, float("inf"), 0.0, -5.0, float("nan")):
        with pytest.raises(FacecastError, match="--fps"):
            resampled(seq, fps)
        # the library names its parameter; the play command words it as --fps
        # (tests/test_cli.py, test_library_errors_are_worded_by_the_command)
        with pytest.raises(OptionError, match="^fps "):
            WindowPlayer(face3d, seq, 32, 24, fps=fps)
    assert resampled(seq, 50).n_frames == 250
