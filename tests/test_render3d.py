"""The offscreen 3D player: pictures checked against independent references (cv2 polygon
fills of the projected mesh), depth order, the fill rule, shading, clipping, and output."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.animation.fat import build_fat
from facecast.cli.render import register as add_render_parser
from facecast.errors import FacecastError, OptionError
from facecast.model.default_face import default_face
from facecast.player import raster
from facecast.player.camera import Camera, frontal, three_quarter
from facecast.player.raster import rasterize, shade, vertex_normals
from facecast.player.render3d import Renderer, mesh_is_closed_outward, render_animation
from facecast.player.video import frame_name, write_png_frames, write_video
from tests.faces import animated_default_face

GREEN = (0, 255, 0)  # a background no face colour takes
INNER_LIP = ("2.5", "2.7", "2.2", "2.6", "2.4", "2.8", "2.3", "2.9")  # around the contour


@pytest.fixture(scope="module")
def face():
    return default_face(10_000)


@pytest.fixture(scope="module")
def animated(face):
    return build_fat(face)[0]


@pytest.fixture(scope="module")
def deformer(animated):
    return Deformer(animated)


def _cv_points(xy: np.ndarray) -> np.ndarray:
    """Our pixel coordinates (centres at +0.5) as cv2 fixed-point (centres at integers)."""
    return np.round((xy - 0.5) * 256).astype(np.int32)


def reference_silhouette(face, camera: Camera, positions: dict | None = None) -> np.ndarray:
    """Union of every projected triangle, filled by OpenCV (not by our rasterizer)."""
    mask = np.zeros((camera.height, camera.width), np.uint8)
    for name, mesh in face.meshes.items():
        v = mesh.vertices if positions is None else positions[name]
        xy, depth = camera.project(v)
        assert np.all(depth > camera.near)
        pts = _cv_points(xy)[mesh.faces]
        for tri in pts:
            cv2.fillConvexPoly(mask, tri, 1, cv2.LINE_8, 8)
    return mask.astype(bool)


def _boundary(mask: np.ndarray) -> np.ndarray:
    m = mask.astype(np.uint8)
    return (m - cv2.erode(m, np.ones((3, 3), np.uint8))).astype(bool)


def _max_boundary_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric Hausdorff distance (pixels) between the boundaries of two masks."""
    ba, bb = _boundary(a), _boundary(b)
    da = cv2.distanceTransform((~bb).astype(np.uint8), cv2.DIST_L2, 5)
    db = cv2.distanceTransform((~ba).astype(np.uint8), cv2.DIST_L2, 5)
    return float(max(da[ba].max(), db[bb].max()))


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def _painted(image: np.ndarray, background=GREEN) -> np.ndarray:
    return np.any(image != np.array(background, np.uint8), axis=2)


# ------------------------------------------------------------------------------- camera
def test_camera_projects_with_pixel_centres_and_y_down():
    cam = Camera([0, 0, 1], [0, 0, 0], fov_y_deg=90, width=4, height=2)
    xy, depth = cam.project(np.array([[0, 0, 0], [0.5, 0.5, 0], [0, 0, 2]]))
    assert np.allclose(xy[0], [2.0, 1.0])  # the optical axis: the image centre
    assert np.allclose(xy[1], [2.5, 0.5])  # up in the world is up (smaller y) in the image
    assert np.allclose(depth, [1.0, 1.0, -1.0])
    assert np.all(np.isnan(xy[2]))  # behind the camera


def test_presets_fit_the_face_and_turn_toward_its_left(face):
    for cam in (frontal(face, 640, 480), three_quarter(face, 640, 480)):
        corners = np.array([[face.bounds[i, 0], face.bounds[j, 1], face.bounds[k, 2]]
                            for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        xy, depth = cam.project(corners)
        assert np.all(depth > cam.near) and np.all(depth < cam.far)
        assert np.all((xy >= 0) & (xy <= [640, 480]))
        assert (xy[:, 1].max() - xy[:, 1].min() > 0.8 * 480
                or xy[:, 0].max() - xy[:, 0].min() > 0.8 * 640)  # fills the frame
    left, right = three_quarter(face, side="left"), three_quarter(face, side="right")
    assert left.eye[0] > 0 > right.eye[0]  # +x is the face's left
    assert left.eye[1] > frontal(face).eye[1]  # slightly from above
    with pytest.raises(FacecastError):
        three_quarter(face, side="up")
    with pytest.raises(FacecastError):
        Camera([0, 0, 1], [0, 0, 1])


# ------------------------------------------------------------------------------- silhouette
@pytest.mark.parametrize("view", ["frontal", "three-quarter"])
def test_silhouette_matches_projected_triangles(face, view):
    renderer = Renderer(face, 640, 480, view, background=GREEN)
    image = renderer.render()
    painted = _painted(image)
    assert np.array_equal(painted, renderer.coverage())
    reference = reference_silhouette(face, renderer.camera)
    assert _iou(painted, reference) > 0.97
    assert _max_boundary_distance(painted, reference) <= 2.0


def test_silhouette_of_a_turned_and_talking_head(animated, deformer):
    values = np.zeros(68)
    values[[2, 48, 47]] = [300, 20_000, -8_000]  # open_jaw, head_yaw, head_pitch
    pos = deformer.deform(values)
    renderer = Renderer(animated, 320, 240, "three-quarter", background=GREEN)
    painted = _painted(renderer.render(pos))
    reference = reference_silhouette(animated, renderer.camera, deformer.mesh_positions(pos))
    assert _iou(painted, reference) > 0.97
    assert _max_boundary_distance(painted, reference) <= 2.0  # no hole: the sockets follow


def test_open_meshes_are_drawn_two_sided():
    from facecast.model.face_model import FaceModel, Mesh

    sheet = Mesh("skin", np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float),
                 np.array([[0, 1, 2], [0, 2, 3]]))  # no colours: grey
    face = FaceModel([sheet], {})
    assert not mesh_is_closed_outward(sheet)
    front = Renderer(face, 32, 32, Camera([0, 0, 5], [0, 0, 0], fov_y_deg=25),
                     background=GREEN)
    back = Renderer(face, 32, 32, Camera([0, 0, -5], [0, 0, 0], fov_y_deg=25),
                    background=GREEN)
    assert not front.cull.any()
    a, b = front.render(), back.render()
    assert _painted(a).mean() > 0.5 and np.array_equal(_painted(a), _painted(b)[:, ::-1])
    assert a[16, 16].min() > 150 and b[16, 16].min() > 150  # lit from either side


def test_frontal_and_three_quarter_differ(face):
    a = Renderer(face, 320, 240, "frontal").render()
    b = Renderer(face, 320, 240, "three-quarter").render()
    c = Renderer(face, 320, 240, "three-quarter-right").render()
    assert np.mean(np.any(a != b, axis=2)) > 0.1
    assert np.mean(np.any(b != c, axis=2)) > 0.1


# ------------------------------------------------------------------------------- depth
def _two_triangles():
    near_tri = np.array([[-0.5, -0.5, 0.0], [0.5, -0.5, 0.0], [0.0, 0.5, 0.0]])
    far_tri = near_tri * [1.2, 1.2, 1.0] + [0.1, 0.0, -0.3]
    vertices = np.concatenate([near_tri, far_tri])
    colours = np.array([[1, 0, 0]] * 3 + [[0, 0, 1]] * 3, float)
    return vertices, colours


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_nearer_triangle_wins_in_either_order(order):
    cam = Camera([0, 0, 2], [0, 0, 0], fov_y_deg=60, width=64, height=64, near=0.1)
    vertices, colours = _two_triangles()
    tris = np.array([[0, 1, 2], [3, 4, 5]])[list(order)]
    image, depth = rasterize(cam, vertices, tris, colours, background=GREEN)
    centre = image[32, 32]
    assert tuple(centre) == (255, 0, 0)
    assert depth[32, 32] == pytest.approx(1 / 2.0, rel=1e-5)
    # drawn in two calls sharing the z-buffer, far one last
    image, depth = rasterize(cam, vertices, tris[[0]], colours, background=GREEN)
    rasterize(cam, vertices, tris[[1]], colours, image=image, depth=depth)
    assert tuple(image[32, 32]) == (255, 0, 0)
    assert (image[:, :, 2] == 255).any()  # the far triangle shows where it is not hidden


def test_equal_depth_keeps_the_first_triangle():
    cam = Camera([0, 0, 2], [0, 0, 0], fov_y_deg=60, width=32, height=32)
    v = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0, 0.5, 0]] * 2, float)
    colours = np.array([[1, 0, 0]] * 3 + [[0, 1, 0]] * 3, float)
    image, _ = rasterize(cam, v, np.array([[0, 1, 2], [3, 4, 5]]), colours)
    assert tuple(image[16, 16]) == (255, 0, 0)  # strict depth test


def test_nose_tip_shows_skin_not_the_back_of_the_head(face):
    culled = Renderer(face, 640, 480, background=GREEN)
    twosided = Renderer(face, 640, 480, background=GREEN, cull=False)
    assert culled.cull.all() and not twosided.cull.any()
    a, b = culled.render(), twosided.render()
    nose = face.feature_point_position("9.3")
    xy, depth = twosided.camera.project(nose[None])
    i, j = np.floor(xy[0]).astype(int)
    assert 1.0 / twosided.depth[j, i] == pytest.approx(depth[0], abs=0.004)
    back = face.meshes["skin"].vertices[:, 2].min()
    assert 1.0 / twosided.depth[j, i] < depth[0] + (nose[2] - back) / 2
    assert tuple(a[j, i]) == tuple(b[j, i])
    # without culling, every back face is hidden by the z-buffer: the same picture
    assert np.mean(np.any(a != b, axis=2)) < 0.002


def test_eyes_show_through_the_eye_holes(face):
    renderer = Renderer(face, 640, 480, background=GREEN)
    renderer.render()
    for fp, mesh in (("3.5", "left_eye"), ("3.6", "right_eye")):  # the pupils
        pupil = face.feature_point_position(fp)
        assert face.feature_points[fp].mesh == mesh
        xy, depth = renderer.camera.project(pupil[None])
        i, j = np.floor(xy[0]).astype(int)
        assert 1.0 / renderer.depth[j, i] == pytest.approx(depth[0], abs=0.002)
        assert renderer.image[j, i].max() < 90  # a dark pupil, not skin


# ------------------------------------------------------------------------------- animation
def _inner_lip_mask(animated, deformer, positions, camera) -> np.ndarray:
    parts = deformer.mesh_positions(positions)
    pts = np.array([parts[animated.feature_points[fp].mesh][animated.feature_points[fp].vertex]
                    for fp in INNER_LIP])
    xy, _ = camera.project(pts)
    mask = np.zeros((camera.height, camera.width), np.uint8)
    cv2.fillPoly(mask, [_cv_points(xy)], 1, cv2.LINE_8, 8)
    return cv2.erode(mask, np.ones((3, 3), np.uint8)).astype(bool)


def test_open_jaw_shows_the_dark_mouth_inside_the_lips(animated, deformer):
    renderer = Renderer(animated, 640, 480)
    values = np.zeros(68)
    values[2] = 400  # open_jaw
    neutral = renderer.render(deformer.mesh_positions(deformer.neutral))
    opened = renderer.render(deformer.mesh_positions(deformer.deform(values)))
    inside = _inner_lip_mask(animated, deformer, deformer.deform(values), renderer.camera)
    assert inside.sum() > 150
    assert not _inner_lip_mask(animated, deformer, deformer.neutral, renderer.camera).any()
    changed = np.abs(neutral.astype(int) - opened).max(axis=2) > 20
    assert changed[inside].mean() > 0.8
    lum0 = neutral.mean(axis=2)[inside]
    lum1 = opened.mean(axis=2)[inside]
    assert lum1.mean() < lum0.mean() - 25
    assert (lum1 < 60).mean() > 0.4  # the mouth cavity, tongue in shadow
    assert (lum1 > 150).any()  # the upper teeth show under the lip
    # the rest of the face barely moves: the upper head is unchanged
    assert np.array_equal(neutral[:200], opened[:200])


def test_normals_follow_the_deformation(animated, deformer):
    renderer = Renderer(animated, 64, 48)
    renderer.render(deformer.neutral)
    n0 = renderer.normals.copy()
    skin = animated.meshes["skin"]
    assert np.allclose(n0[renderer.slices["skin"]], skin.vertex_normals, atol=1e-9)
    values = np.zeros(68)
    values[2] = 400
    pos = deformer.deform(values)
    renderer.render(pos)
    n1 = renderer.normals
    moved = np.linalg.norm(pos - deformer.neutral, axis=1) > 1e-4
    assert moved.sum() > 50
    turned = np.linalg.norm(n1 - n0, axis=1) > 1e-3
    assert turned[moved].mean() > 0.5
    assert np.allclose(n1, vertex_normals(pos, renderer.faces))
    assert np.all(np.isfinite(n1)) and np.all(np.isfinite(renderer.lit))
    lengths = np.linalg.norm(n1, axis=1)
    used = np.zeros(len(pos), bool)
    used[renderer.faces.ravel()] = True
    assert np.allclose(lengths[used], 1.0)
    assert np.all(lengths[~used] == 0.0)  # 7.1 and 11.5 sit on vertices of no triangle


def test_render_accepts_a_dict_a_flat_array_and_rejects_bad_input(animated, deformer):
    renderer = Renderer(animated, 80, 60)
    values = np.zeros(68)
    values[2] = 300
    pos = deformer.deform(values)
    a = renderer.render(deformer.mesh_positions(pos))
    b = renderer.render(pos)
    assert np.array_equal(a, b)
    assert np.array_equal(renderer.render(), renderer.render(deformer.neutral))
    bad = pos.copy()
    bad[5] = np.nan
    with pytest.raises(FacecastError):
        renderer.render(bad)
    with pytest.raises(FacecastError):
        renderer.render(pos[:-1])
    with pytest.raises(FacecastError):
        renderer.render({"skin": pos[:3]})
    with pytest.raises(FacecastError):
        Renderer(animated, 0, 10)
    with pytest.raises(FacecastError):
        Renderer(animated, view="profile")


def test_render_animation_yields_one_picture_per_frame(animated):
    from facecast.model.fap_sequence import FapSequence

    seq = FapSequence.zeros(4, active=(3,))
    seq.values[:, 2] = [0, 150, 300, 450]
    frames = list(render_animation(animated, seq, 96, 72))
    assert len(frames) == 4
    assert all(f.shape == (72, 96, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[3])
    assert frames[0] is not frames[1]  # each frame is its own array


# ------------------------------------------------------------------------------- buffers
def test_one_pixel_and_large_buffers(face):
    tiny = Renderer(face, 1, 1, background=GREEN).render()
    assert tiny.shape == (1, 1, 3)
    assert tuple(tiny[0, 0]) != GREEN  # the centre of the box is on the face
    big = Renderer(face, 2000, 2000, background=GREEN)
    image = big.render()
    assert image.shape == (2000, 2000, 3)
    reference = reference_silhouette(face, big.camera)
    assert _iou(_painted(image), reference) > 0.99


def test_no_nan_anywhere(face):
    renderer = Renderer(face, 160, 120, "three-quarter")
    renderer.render()
    for arr in (renderer.normals, renderer.lit, renderer.depth):
        assert np.all(np.isfinite(arr))


# ------------------------------------------------------------------------------- fill rule
def _draw_fixed(xy_pixels: np.ndarray, tris: np.ndarray, w: int, h: int):
    """Rasterize with vertices given directly in pixels (no camera), one mask per triangle."""
    n = len(xy_pixels)
    xy = np.round(np.asarray(xy_pixels) * raster.SUBPIXEL).astype(np.int32)
    iz = np.ones(n)
    state = np.zeros(n, np.uint8)
    col = np.full((n, 3), 200.0, np.float32)
    masks = []
    for tri in tris:
        image = np.zeros(w * h * 3, np.uint8)
        depth = np.zeros(w * h, np.float32)
        raster.draw_triangles(np.asarray([tri], np.int32), np.zeros(1, np.uint8),
                              np.zeros((n, 3)), np.eye(3), np.zeros(3), xy, iz, state, col,
                              1.0, 0.0, 0.0, 0.01, w, h, image, depth)
        masks.append((depth > 0).reshape(h, w))
    return masks


def test_shared_edges_are_drawn_exactly_once():
    rng = np.random.default_rng(3)
    # a fan of triangles around a centre, vertices on pixel centres and random points
    centre = np.array([[20.5, 20.5]])
    angles = np.sort(rng.uniform(0, 2 * np.pi, 11))
    ring = 20.5 + np.stack([np.cos(angles), np.sin(angles)], 1) * rng.uniform(8, 18, (11, 1))
    ring[::2] = np.floor(ring[::2]) + 0.5  # half of the vertices exactly on pixel centres
    pts = np.concatenate([centre, ring])
    tris = np.array([[0, 1 + k, 1 + (k + 1) % 11] for k in range(11)])
    masks = _draw_fixed(pts, tris, 41, 41)
    count = np.sum(masks, axis=0)
    assert count.max() == 1  # no pixel twice
    union = np.zeros((41, 41), np.uint8)
    cv2.fillPoly(union, [_cv_points(ring)], 1, cv2.LINE_8, 8)
    inner = cv2.erode(union, np.ones((3, 3), np.uint8)).astype(bool)
    assert count[inner].min() == 1  # no gap inside the polygon


def test_top_left_rule_on_axis_aligned_edges():
    # a 4 x 4 pixel square with corners on pixel corners: pixel centres never on an edge
    square = np.array([[2, 2], [6, 2], [6, 6], [2, 6]], float)
    masks = _draw_fixed(square, np.array([[0, 2, 1], [0, 3, 2]]), 10, 10)
    both = masks[0] | masks[1]
    assert both.sum() == 16 and not (masks[0] & masks[1]).any()
    # shifted by half a pixel, the edges run through pixel centres: the top and left edges
    # are drawn, the bottom and right ones are not, so the square still covers 16 pixels
    masks = _draw_fixed(square + 0.5, np.array([[0, 2, 1], [0, 3, 2]]), 10, 10)
    both = masks[0] | masks[1]
    assert both.sum() == 16 and not (masks[0] & masks[1]).any()
    rows, cols = np.nonzero(both)
    assert rows.min() == 2 and rows.max() == 5 and cols.min() == 2 and cols.max() == 5


# ------------------------------------------------------------------------------- shading
def test_gouraud_shading_is_smooth_and_perspective_correct():
    cam = Camera([0, 0, 1], [0, 0, 0], fov_y_deg=90, width=200, height=200, near=0.01)
    v = np.array([[-0.9, -0.9, 0], [0.9, -0.9, 0], [0, 0.9, 0]])
    colours = np.eye(3)
    image, _ = rasterize(cam, v, np.array([[0, 1, 2]]), colours)
    inside = image.sum(axis=2) > 0
    inner = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    img = image.astype(int)
    dx = np.abs(np.diff(img, axis=1)).max(axis=2)
    dy = np.abs(np.diff(img, axis=0)).max(axis=2)
    assert dx[inner[:, 1:] & inner[:, :-1]].max() <= 3
    assert dy[inner[1:] & inner[:-1]].max() <= 3
    xy, _ = cam.project(v.mean(axis=0, keepdims=True))
    i, j = np.floor(xy[0]).astype(int)
    assert np.allclose(image[j, i], 85, atol=3)  # the centroid mixes the three equally
    assert len(np.unique(image[inner].reshape(-1, 3), axis=0)) > 1000
    # a triangle receding in depth: the colour at the 3D midpoint of an edge is the mean
    v = np.array([[-0.5, -0.3, 0.5], [0.5, -0.3, -3.0], [0.0, 0.5, 0.0]])
    colours = np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]], float)
    image, _ = rasterize(cam, v, np.array([[0, 1, 2]]), colours)
    probe = v[0] * 0.5 + v[1] * 0.5 + (v[2] - v[0]) * 0.02  # just inside the edge
    xy, _ = cam.project(probe[None])
    i, j = np.floor(xy[0]).astype(int)
    r, g, b = image[j, i].astype(int)
    assert abs(r - b) <= 12 and g < 20  # affine interpolation would be far from r == b


def test_shade_lambert_ambient_and_specular():
    v = np.zeros((3, 3))
    normals = np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]])
    colours = np.full((3, 3), 0.5)
    lit = shade(v, np.zeros((0, 3), int), colours, normals, [0, 0, 1], ambient=0.2)
    assert np.allclose(lit[0], 0.5 * 1.0)  # facing the light: ambient + diffuse (0.8)
    assert np.allclose(lit[1], 0.5 * 0.2)  # facing away: ambient only
    assert np.allclose(lit[2], 0.5 * 0.2)  # grazing
    two = shade(v, np.zeros((0, 3), int), colours, normals, [0, 0, 1], 0.2, two_sided=True)
    assert np.allclose(two[1], 0.5)
    spec = shade(v, np.zeros((0, 3), int), colours, normals, [0, 0, 1], 0.2, specular=0.3,
                 view_dir=[0, 0, 1])
    assert np.allclose(spec[0], 0.8) and np.allclose(spec[1], 0.1)
    # normals None: recomputed from the triangles
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    lit = shade(tri, np.array([[0, 1, 2]]), None, None, [0, 0, 1], ambient=0.25)
    assert np.allclose(lit, 0.8)
    assert np.all(np.isfinite(lit))


def test_meshes_of_the_default_face_are_culled():
    face = default_face(1_000)
    assert all(mesh_is_closed_outward(m) for m in face.meshes.values())
    skin = face.meshes["skin"]
    from facecast.model.face_model import Mesh

    flipped = Mesh("skin", skin.vertices, skin.faces[:, ::-1], colors=skin.colors)
    assert not mesh_is_closed_outward(flipped)


# ------------------------------------------------------------------------------- clipping
def test_triangles_crossing_the_near_plane_are_clipped():
    cam = Camera([0, 0, 0], [0, 0, -1], fov_y_deg=90, width=64, height=64, near=0.5,
                 far=100)
    # a floor triangle running from in front of the camera to behind it
    v = np.array([[-3, -1, -10], [3, -1, -10], [0, -1, 5]], float)
    image, depth = rasterize(cam, v, np.array([[0, 1, 2]]), np.ones((3, 3)))
    drawn = depth > 1 / 100
    assert drawn.sum() > 100
    assert drawn[-1].any() and not drawn[:30].any()  # the floor, below the horizon
    assert depth.max() <= 1 / 0.5 + 1e-6  # nothing nearer than the near plane
    # wholly behind the camera: nothing
    image, depth = rasterize(cam, v * [1, 1, -1] + [0, 0, 20], np.array([[0, 1, 2]]),
                             np.ones((3, 3)))
    assert not (depth > 1 / 100).any()


# ------------------------------------------------------------------------------- output
def _frames(face, n=6, size=(96, 64)):
    renderer = Renderer(face, *size)
    base = renderer.render()
    out = []
    for k in range(n):
        frame = base.copy()
        frame[:8, :8 + 8 * k] = (255, 255, 255)  # a growing bar: frames differ
        out.append(frame)
    return out


def test_write_video_reads_back(face, tmp_path):
    frames = _frames(face)
    path = tmp_path / "sub" / "out.mp4"
    assert write_video(frames, path, 12.5) == len(frames)
    cap = cv2.VideoCapture(str(path))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(12.5, rel=1e-3)
    decoded = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        decoded.append(frame[:, :, ::-1])
    cap.release()
    assert len(decoded) == len(frames)
    for a, b in zip(frames, decoded, strict=True):
        assert a.shape == b.shape
        assert np.abs(a.astype(int) - b).mean() < 6
    assert [p.name for p in path.parent.iterdir()] == ["out.mp4"]  # no temporary left


def test_write_video_odd_size_and_errors(face, tmp_path):
    import av

    frames = _frames(face, 3, (33, 21))
    with pytest.raises(OptionError, match="33x21: H.264 video needs an even width and height"):
        write_video(frames, tmp_path / "odd.mp4", 25)  # refused, never padded behind one's back
    path = tmp_path / "odd.webm"
    write_video(frames, path, 25)  # VP9 writes any size: exactly the frames' size
    with av.open(str(path)) as video:
        decoded = [f.to_ndarray(format="rgb24") for f in video.decode(video=0)]
    assert len(decoded) == 3 and decoded[0].shape == (21, 33, 3)
    frames = _frames(face, 3)

    def broken():
        yield frames[0]
        raise FacecastError("render failed")

    target = tmp_path / "broken.mp4"
    with pytest.raises(FacecastError, match="render failed"):
        write_video(broken(), target, 25)
    assert not target.exists()
    with pytest.raises(FacecastError):
        write_video([frames[0], frames[0][:-2]], target, 25)  # sizes differ
    with pytest.raises(FacecastError):
        write_video([], target, 25)
    with pytest.raises(FacecastError):
        write_video(frames, tmp_path / "out.avi", 25)
    with pytest.raises(FacecastError):
        write_video(frames, target, 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["odd.webm"]


def test_write_png_frames_atomically(face, tmp_path):
    frames = _frames(face, 5)
    folder = tmp_path / "frames"
    assert write_png_frames(frames, folder) == 5
    names = sorted(p.name for p in folder.iterdir())
    assert names == [frame_name(k) for k in range(5)] == [f"frame_0000{k}.png" for k in range(5)]
    for k, frame in enumerate(frames):
        assert np.array_equal(cv2.imread(str(folder / frame_name(k)))[:, :, ::-1], frame)
    # again, shorter, into the existing folder: stale frames go, other files stay
    (folder / "notes.txt").write_text("keep")
    assert write_png_frames(frames[:2][::-1], folder) == 2
    assert sorted(p.name for p in folder.iterdir()) == [frame_name(0), frame_name(1),
                                                        "notes.txt"]
    assert np.array_equal(cv2.imread(str(folder / frame_name(0)))[:, :, ::-1], frames[1])

    def broken():
        yield frames[0]
        raise FacecastError("render failed")

    fresh = tmp_path / "fresh"
    with pytest.raises(FacecastError):
        write_png_frames(broken(), fresh)
    assert not fresh.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]  # no temporary left
    (tmp_path / "file").write_text("x")
    with pytest.raises(FacecastError):
        write_png_frames(frames, tmp_path / "file")


def test_render_command(tmp_path):
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    face, _ = animated_default_face(1_000)
    write_face(face, tmp_path / "face.xml")
    seq = FapSequence.zeros(5, fps=10.0, active=(3,))
    seq.values[:, 2] = np.linspace(0, 400, 5)
    write_fap(seq, tmp_path / "jaw.fap")
    parser = argparse.ArgumentParser()
    add_render_parser(parser.add_subparsers())

    def run(*argv):
        args = parser.parse_args(["render", str(tmp_path / "jaw.fap"), "--face",
                                  str(tmp_path / "face.xml"), *argv])
        return args.func(args)

    assert run("-o", str(tmp_path / "out.mp4"), "--size", "64x48") == 0
    cap = cv2.VideoCapture(str(tmp_path / "out.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
    assert cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 64
    cap.release()
    assert run("-o", str(tmp_path / "pngs"), "--size", "40x30", "--fps", "20",
               "--view", "three-quarter") == 0
    pngs = sorted((tmp_path / "pngs").iterdir())
    assert len(pngs) == 10  # resampled from 10 to 20 fps
    first, last = (cv2.imread(str(p)) for p in (pngs[0], pngs[-1]))
    assert first.shape == (30, 40, 3) and not np.array_equal(first, last)
    for bad in (["-o", str(tmp_path / "x.gif")], ["-o", str(tmp_path / "y.mp4"), "--size",
                                                  "64by48"]):
        with pytest.raises(FacecastError):
            run(*bad)
