"""facecast.geometry.lod.scalable_face: a multiresolution face (chapter 12.4.2) built from the
default face and from a face facecast did not make (tests/foreign_face.py, at two sizes).

Checked against the chapter's rules, on every level: every feature point is on a vertex of the
level at its exact place; each level is manifold where the input was (no edge used by more
than two triangles), with no triangle turned against the surface; the triangle counts are
those asked; the clusters give each level as a vertex prefix and a few face blocks; colours
and texture coordinates follow their vertices; and the FAT extracted for a level by prefix
selection deforms the level like a FAT built directly on it (the standard's test motions:
open jaw, stretch the lip corners, raise the brows, close the eyelids). The coarse levels have
positions of their own (optimal placement): the same vertices moved, feature points exactly in
place, border vertices on the finest outline, and a smaller error than the same levels in
place."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

import tests.foreign_face as ff
from facecast.animation.engine import Deformer
from facecast.animation.fat import build_fat
from facecast.errors import FacecastError
from facecast.geometry.distance import point_to_surface, sample_surface, symmetric_distance
from facecast.geometry.lod import level_distances, scalable_face
from facecast.model.default_face import default_face
from facecast.model.face_model import FaceModel, FeaturePointBinding, Mesh

#: The standard's test motions (FAP number: value in FAPU), each a separate pose.
TEST_POSES = {
    "open_jaw": {3: 800.0},
    "stretch_corners": {6: 300.0, 7: 300.0},
    "raise_brows": {31: 200.0, 32: 200.0, 33: 200.0, 34: 200.0, 35: 200.0, 36: 200.0},
    "close_eyelids": {19: 1024.0, 20: 1024.0},
}
#: Allowed mean vertex error (over the level's vertices) of the extracted FAT against the
#: direct one, as a share of the pose's largest vertex motion.
FAT_TOLERANCE = 0.02
#: Allowed shortfall or excess of a level's triangles against the count asked.
COUNT_TOLERANCE = 0.03


@contextmanager
def _foreign_grid(rings: int, columns: int, mouth_half_columns: int):
    saved = ff.RINGS, ff.COLUMNS, ff.MOUTH_HALF_COLUMNS
    ff.RINGS, ff.COLUMNS, ff.MOUTH_HALF_COLUMNS = rings, columns, mouth_half_columns
    try:
        yield
    finally:
        ff.RINGS, ff.COLUMNS, ff.MOUTH_HALF_COLUMNS = saved


def _foreign_model(rings: int, columns: int, mouth_half_columns: int) -> FaceModel:
    with _foreign_grid(rings, columns, mouth_half_columns):
        foreign = ff.build_foreign_face()
    meshes = [Mesh("skin", foreign.skin_vertices, foreign.skin_faces)]
    meshes += [Mesh(name, v, f) for name, (v, f) in foreign.eyes.items()]
    points = {fp: FeaturePointBinding(mesh, vertex) for fp, (mesh, vertex)
              in foreign.points.items()}
    return FaceModel(meshes, points, name="foreign")


def _coloured_default(triangles: int) -> FaceModel:
    """The default face with colours and UVs made from each vertex's place (so a vertex's
    colour tells where it was)."""
    face = default_face(triangles)
    lo, hi = face.bounds
    meshes = []
    for mesh in face.meshes.values():
        rel = (mesh.vertices - lo) / (hi - lo)
        meshes.append(Mesh(mesh.name, mesh.vertices, mesh.faces, colors=rel,
                           uv=rel[:, :2] * 2.0 - 0.5))
    return FaceModel(meshes, face.feature_points, face.tables, name=face.name)


CASES = {
    # name: (input face builder, levels)
    "default": (lambda: _coloured_default(10_000), (1200, 4000, 8000)),
    "foreign": (lambda: _foreign_model(ff.RINGS, ff.COLUMNS, ff.MOUTH_HALF_COLUMNS),
                (1000, 3000)),
    "foreign_fine": (lambda: _foreign_model(95, 176, 8), (1500, 6000)),
}


@pytest.fixture(scope="module")
def built():
    """Each case's (name, face, levels, scalable face), built once for the module
    (``placement``: as ``scalable_face`` takes it)."""
    cache, faces = {}, {}

    def get(name: str, placement: str = "optimal"):
        if (name, placement) not in cache:
            make, levels = CASES[name]
            if name not in faces:
                faces[name] = make()
            face = faces[name]
            cache[name, placement] = (name, face, levels, scalable_face(face, levels,
                                                                        placement=placement))
        return cache[name, placement]
    return get


@pytest.fixture(scope="module", params=list(CASES))
def case(request, built):
    return built(request.param)


def _edge_counts(faces: np.ndarray) -> np.ndarray:
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


def test_triangle_counts_are_those_asked(case):
    _, face, levels, sf = case
    assert sf.n_levels == len(levels)
    finest = min(levels[-1], face.n_faces)
    for level, asked in enumerate(levels[:-1]):
        got = sf.n_triangles(level)
        assert abs(got - asked) <= COUNT_TOLERANCE * asked, (level, got, asked)
    assert abs(sf.face.n_faces - finest) <= COUNT_TOLERANCE * finest
    counts = [sf.n_triangles(level) for level in range(sf.n_levels)]
    assert counts == sorted(counts) and len(set(counts)) == len(counts)


def test_feature_points_survive_at_their_places(case):
    _, face, _, sf = case
    assert set(sf.face.feature_points) == set(face.feature_points)
    for level in range(sf.n_levels):
        lf = sf.level(level)
        for fp, b in face.feature_points.items():
            got = lf.feature_points[fp]
            assert got.mesh == b.mesh
            assert np.array_equal(lf.meshes[b.mesh].vertices[got.vertex],
                                  face.meshes[b.mesh].vertices[b.vertex]), (level, fp)
            used_before = np.isin(b.vertex, face.meshes[b.mesh].faces)
            assert np.isin(got.vertex, lf.meshes[b.mesh].faces) == used_before, (level, fp)
        # feature points on distinct vertices stay distinct (the two lips of the slit)
        assert len({(p.mesh, p.vertex) for p in lf.feature_points.values()}) == len(
            {(p.mesh, p.vertex) for p in face.feature_points.values()})


def test_levels_are_manifold_and_unflipped(case):
    _, face, _, sf = case
    for level in range(sf.n_levels):
        lf = sf.level(level)
        for name, mesh in lf.meshes.items():
            if _edge_counts(face.meshes[name].faces).max() <= 2:
                assert _edge_counts(mesh.faces).max() <= 2, (level, name)
            # no triangle twice, none degenerate
            key = np.sort(mesh.faces, axis=1)
            assert len(np.unique(key, axis=0)) == len(key)
            assert (key[:, 0] != key[:, 1]).all() and (key[:, 1] != key[:, 2]).all()
            # each new triangle, at the level's positions, faces the side of the input
            # surface at its corners (some input triangles, inside the mouth slit, do not:
            # those are left as they are); which input vertex a level vertex is, the
            # nearest input place to its finest position tells
            where = sf.face.meshes[name].vertices[:mesh.n_vertices]
            normals = _input_normals(face.meshes[name], where)
            v = mesh.vertices[mesh.faces]
            n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
            side = np.einsum("ij,ij->i", n, normals[mesh.faces].sum(axis=1))
            new = ~_is_input_triangle(face.meshes[name], where, mesh.faces)
            assert (side[new] > 0).all(), (level, name, int((side[new] <= 0).sum()))
            assert (np.linalg.norm(n, axis=1) > 0).all(), (level, name)


def _places(original: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The input's distinct places: the number of each input vertex's, of each given
    vertex's (the nearest: placement moves a vertex a little from the input vertex it is),
    and their count."""
    places, at_input = np.unique(original, axis=0, return_inverse=True)
    _, at_level = cKDTree(places).query(vertices)
    return at_input.ravel(), np.asarray(at_level, dtype=np.int64), len(places)


def _input_normals(original: Mesh, vertices: np.ndarray) -> np.ndarray:
    """The input mesh's unit vertex normal at each of the given vertices (the area-weighted
    normals of coincident input vertices, the two lips of a slit, are summed)."""
    at_input, at_level, n_places = _places(original.vertices, vertices)
    v = original.vertices[original.faces]
    area_normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    summed = np.zeros((n_places, 3))
    for k in range(3):
        np.add.at(summed, at_input[original.faces[:, k]], area_normals)
    summed /= np.maximum(np.linalg.norm(summed, axis=1, keepdims=True), 1e-300)
    return summed[at_level]


def _is_input_triangle(original: Mesh, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Whether each triangle joins the places of one of the input's triangles."""
    at_input, at_level, n_places = _places(original.vertices, vertices)

    def keys(t):
        t = np.sort(t, axis=1)
        return (t[:, 0] * n_places + t[:, 1]) * n_places + t[:, 2]
    return np.isin(keys(at_level[faces]), keys(at_input[original.faces]))


def test_borders_stay_borders(case):
    """Mesh borders (eye holes, mouth slit) keep their outline: every border edge of a level
    joins two vertices that were on a border of the finest level, and an outline never closes
    (each level has as many separate border loops as the finest)."""
    _, _, _, sf = case
    for name, mesh in sf.face.meshes.items():
        full = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        border = np.zeros(mesh.n_vertices, dtype=bool)
        border[full.edges[trimesh.grouping.group_rows(full.edges_sorted, require_count=1)]
               .ravel()] = True
        n_loops = _border_loops(mesh.faces)
        for level in range(sf.n_levels):
            faces = sf.levels[name].level_faces(level)
            t = trimesh.Trimesh(mesh.vertices, faces, process=False)
            edges = t.edges[trimesh.grouping.group_rows(t.edges_sorted, require_count=1)]
            assert border[edges].all(), (name, level)
            assert _border_loops(faces) == n_loops, (name, level)


def _border_loops(faces: np.ndarray) -> int:
    """Number of connected chains of border edges."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    edges = u[c == 1]
    if not len(edges):
        return 0
    nodes, inv = np.unique(edges, return_inverse=True)
    inv = inv.reshape(-1, 2)
    graph = sp.coo_matrix((np.ones(len(inv)), (inv[:, 0], inv[:, 1])),
                          shape=(len(nodes), len(nodes)))
    return int(connected_components(graph, directed=False)[0])


def test_levels_are_prefixes_and_few_blocks(case):
    _, _, _, sf = case
    for name, lv in sf.levels.items():
        for level in range(sf.n_levels):
            assert len(lv.blocks[level]) <= 3 * level + 1, (name, level)
        assert len(lv.blocks[0]) == 1 and lv.blocks[0][0, 0] == 0  # the coarsest: a prefix
        # every row of the shared list is used by some level, none twice within one level
        used = np.concatenate([lv.level_rows(level) for level in range(sf.n_levels)])
        assert set(used.tolist()) == set(range(len(lv.faces)))
        for level in range(sf.n_levels):
            rows = lv.level_rows(level)
            assert len(np.unique(rows)) == len(rows)
        # feature points lead the vertex order
        fps = sorted({b.vertex for b in sf.face.feature_points.values() if b.mesh == name})
        assert fps == list(range(len(fps)))


def test_finest_level_is_the_face(case):
    _, _, _, sf = case
    top = sf.level(sf.n_levels - 1)
    for name, mesh in sf.face.meshes.items():
        assert top.meshes[name].equals(mesh)
    assert top.feature_points == sf.face.feature_points
    assert len(top.tables) == len(sf.face.tables)
    for a, b in zip(top.tables, sf.face.tables, strict=True):
        assert a.fap == b.fap and len(a.meshes) == len(b.meshes)
        for x, y in zip(a.meshes, b.meshes, strict=True):
            assert np.array_equal(x.coord_index, y.coord_index)
            assert np.array_equal(x.displacements, y.displacements)
    assert sf.errors[-1] == 0


def test_colours_and_uvs_follow_their_vertices(built):
    """The default case carries colours and UVs (the foreign faces have none), made from each
    input vertex's place: every vertex of the finest level has exactly the colour and UV of
    one input vertex, one near it (placement moves a vertex a little from the input vertex it
    is), and a level's are the prefix's."""
    name, face, _, sf = built("default")
    lo, hi = face.bounds
    size = float(np.linalg.norm(hi - lo))
    for mesh in sf.face.meshes.values():
        source = face.meshes[mesh.name]
        rows = {tuple(c): i for i, c in enumerate(source.colors.tolist())}
        which = np.array([rows.get(tuple(c), -1) for c in mesh.colors.tolist()])
        assert (which >= 0).all(), mesh.name  # carried, not blended
        assert np.array_equal(mesh.uv, source.uv[which])
        moved = np.linalg.norm(mesh.vertices - source.vertices[which], axis=1)
        assert moved.max() < 0.01 * size, (mesh.name, moved.max() / size)
    coarse = sf.level(0)
    for name, mesh in coarse.meshes.items():
        full = sf.face.meshes[name]
        assert np.array_equal(mesh.colors, full.colors[:mesh.n_vertices])
        assert np.array_equal(mesh.uv, full.uv[:mesh.n_vertices])


def test_errors_grow_toward_the_coarse_levels(case):
    """errors[l] is the mean distance between level and finest surface over the face's size;
    the distances are checked here against a brute-force search over every triangle."""
    _, _, _, sf = case
    assert np.all(np.diff(sf.errors) < 0) and sf.errors[0] < 0.02
    size = float(np.linalg.norm(np.ptp(sf.face.bounds, axis=0)))
    full = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False)
                                     for m in sf.face.meshes.values()])
    coarse = sf.level(0)
    level = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False)
                                      for m in coarse.meshes.values()])
    points = sample_surface(np.asarray(full.vertices), np.asarray(full.faces), 300, seed=3)
    exact = _brute_force_distance(points, np.asarray(level.vertices)[level.faces])
    lv, lf = np.asarray(level.vertices), np.asarray(level.faces)
    proven = point_to_surface(points, lv, lf, exact=True)
    bad = ~np.isclose(proven, exact, rtol=1e-6, atol=1e-9 * size)
    assert not bad.any(), (proven[bad], exact[bad])
    fast = point_to_surface(points, lv, lf)  # never shorter, and its mean within 5 %
    assert (fast >= proven - 1e-12).all() and fast.mean() <= 1.05 * proven.mean()
    assert exact.mean() / size < 2.5 * sf.errors[0]
    mean, hausdorff = level_distances(sf)
    assert mean[-1] == hausdorff[-1] == 0
    assert np.array_equal(mean, sf.errors) and np.all(hausdorff[:-1] > mean[:-1])


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(np.einsum("...j,...j->...", p - a, ab)
                / np.maximum(np.einsum("...j,...j->...", ab, ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _brute_force_distance(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance from each point to every triangle: to the plane where the foot falls inside
    (barycentric test), else to the nearest edge; the smallest."""
    p = points[:, None, :]
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    n = np.cross(b - a, c - a)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    h = np.einsum("...j,...j->...", p - a, n)
    foot = p - h[..., None] * n
    inside = np.ones(h.shape, dtype=bool)
    for x, y in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("...j,...j->...", np.cross(y - x, foot - x), n) >= 0
    edges = np.minimum.reduce([_segment_distance(p, a, b), _segment_distance(p, b, c),
                               _segment_distance(p, c, a)])
    return np.where(inside, np.abs(h), edges).min(axis=1)


def _pose(number_values: dict[int, float]) -> np.ndarray:
    v = np.zeros(68)
    for number, value in number_values.items():
        v[number - 1] = value
    return v


@pytest.mark.parametrize("name", ["default", "foreign"])  # the finer foreign face: too slow
def test_extracted_fat_deforms_like_a_direct_one(built, name):
    _, _, _, sf = built(name)
    for level in range(sf.n_levels - 1):
        extracted = sf.level(level)
        bare = FaceModel(extracted.meshes.values(), extracted.feature_points,
                         name=extracted.name)
        direct = build_fat(bare)[0]
        a, b = Deformer(extracted), Deformer(direct)
        rest = a.deform(np.zeros(68))
        for pose, faps in TEST_POSES.items():
            values = _pose(faps)
            pa, pb = a.deform(values), b.deform(values)
            motion = np.linalg.norm(pb - rest, axis=1)
            err = np.linalg.norm(pa - pb, axis=1).mean()
            assert motion.max() > 0, pose
            assert err < FAT_TOLERANCE * motion.max(), (level, pose, err / motion.max())


def test_coarse_levels_have_their_own_positions_and_the_finest_is_in_place(case):
    """Optimal placement moves the vertices of the coarse levels (not the finest), and keeps
    every move within the reach of the region a vertex stands for (a share of the face)."""
    _, _, _, sf = case
    size = float(np.linalg.norm(np.ptp(sf.face.bounds, axis=0)))
    for name, lv in sf.levels.items():
        assert lv.positions[-1] is None, name
        for level in range(sf.n_levels - 1):
            n = int(lv.vertex_counts[level])
            if n == lv.vertex_counts[-1]:
                continue  # a mesh no collapse touched at this level
            moved = np.linalg.norm(lv.positions[level] - sf.face.meshes[name].vertices[:n],
                                   axis=1)
            assert moved.max() > 0 and moved.max() < 0.05 * size, (name, level)


def test_border_vertices_stay_on_the_finest_outline(case):
    """A border vertex of a level lies on the finest level's border edges (the eye holes and
    the mouth slit keep their outline), wherever placement moved it."""
    _, _, _, sf = case
    size = float(np.linalg.norm(np.ptp(sf.face.bounds, axis=0)))
    for name, mesh in sf.face.meshes.items():
        e = np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]],
                                    mesh.faces[:, [2, 0]]]), axis=1)
        u, c = np.unique(e, axis=0, return_counts=True)
        edges = u[c == 1]
        if not len(edges):
            continue
        a, b = mesh.vertices[edges[:, 0]], mesh.vertices[edges[:, 1]]
        for level in range(sf.n_levels - 1):
            lm = sf.level_mesh(name, level)
            on = np.unique(edges[np.isin(edges, np.arange(lm.n_vertices)).all(axis=1)])
            d = _segment_distance(lm.vertices[on][:, None, :], a[None], b[None]).min(axis=1)
            assert d.max() < 1e-9 * size, (name, level, d.max() / size)


@pytest.mark.parametrize("name", ["default", "foreign"])
def test_optimal_placement_beats_in_place(built, name):
    """Each level's mean distance to the input surface (both ways) is smaller with positions
    of its own than in place, at the same triangle counts: by 15 % at least on the coarse
    levels, and at all on the finest when the input was reduced to it (most of its triangles
    are the input's own there). The fast search is used: it is never shorter than the proven
    one, and its mean within 5 % of it (test_errors_grow_toward_the_coarse_levels), so the
    coarse levels' margin holds for the proven distances too."""
    _, face, _, placed = built(name)
    _, _, _, flat = built(name, "inplace")
    ref = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False)
                                    for m in face.meshes.values()])
    size = float(np.linalg.norm(np.ptp(face.bounds, axis=0)))
    for level in range(placed.n_levels):
        assert placed.n_triangles(level) == flat.n_triangles(level)
        errors = []
        for made in (placed, flat):
            lf = made.level(level)
            soup = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces,
                                                             process=False)
                                             for m in lf.meshes.values()])
            errors.append(symmetric_distance(np.asarray(soup.vertices), np.asarray(soup.faces),
                                             np.asarray(ref.vertices), np.asarray(ref.faces),
                                             count=5000)[0] / size)
        if level < placed.n_levels - 1:
            assert errors[0] < 0.85 * errors[1], (level, errors)
        elif face.n_faces > placed.face.n_faces:
            assert errors[0] < errors[1], (level, errors)
        else:
            assert errors[0] == errors[1] == 0  # the input itself


@pytest.mark.parametrize("name", ["default", "foreign"])
def test_placement_keeps_the_worst_distance_of_the_same_vertices_in_place(built, name):
    """Per mesh and coarse level, the placed level's Hausdorff distance to the finest mesh
    (both ways, proven nearest triangles, points of its own) is no larger than that of the
    same triangles with their vertices in place: placement never takes a level's worst
    point farther (the fit's far corners go back, ``placement._guard``). 10 % slack: the
    guard bounds the distance on its own sample points, this test samples others."""
    _, _, _, sf = built(name)
    for mesh_name, lv in sf.levels.items():
        fine = sf.face.meshes[mesh_name]
        for level in range(sf.n_levels - 1):
            if not lv.placed(level):
                continue
            faces = lv.level_faces(level)
            n = int(lv.vertex_counts[level])
            placed = symmetric_distance(lv.positions[level], faces, fine.vertices,
                                        fine.faces, count=4000, exact=True)[1]
            in_place = symmetric_distance(fine.vertices[:n], faces, fine.vertices,
                                          fine.faces, count=4000, exact=True)[1]
            assert placed <= 1.1 * in_place, (mesh_name, level, placed, in_place)


#: Each coarse level's Hausdorff and mean distance to the finest level (over the face's size,
#: both ways, proven nearest triangles, 10,000 samples) before the Hausdorff pass of the
#: placement (``placement.HAUSDORFF_ROUNDS`` = 0; measured on commit 33939d9), and the share
#: of it the pass must reach: (Hausdorff, mean, share).
BEFORE_THE_PASS = {("default", 0): (0.00627, 0.000645, 0.92),
                   ("default", 1): (0.00318, 0.000130, 0.97),
                   ("foreign", 0): (0.00486, 0.000473, 0.92)}


@pytest.mark.parametrize("name", ["default", "foreign"])
def test_hausdorff_pass_brings_the_farthest_points_nearer(built, name):
    """The placed coarse levels' worst distance to the finest level (both ways, the whole
    face) falls below what the same face reached before the Hausdorff pass (by 8 % on the
    levels of fewest triangles, 3 % on the default face's middle one; the pass took it by
    18, 11 and 26 %), while the mean distance stays within 5 % of what it was."""
    _, _, _, sf = built(name)
    fine = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False)
                                     for m in sf.face.meshes.values()])
    size = float(np.linalg.norm(np.ptp(sf.face.bounds, axis=0)))
    for level in range(sf.n_levels - 1):
        hausdorff, mean, share = BEFORE_THE_PASS[name, level]
        lf = sf.level(level)
        soup = trimesh.util.concatenate([trimesh.Trimesh(m.vertices, m.faces, process=False)
                                         for m in lf.meshes.values()])
        m, h = symmetric_distance(np.asarray(soup.vertices), np.asarray(soup.faces),
                                  np.asarray(fine.vertices), np.asarray(fine.faces),
                                  count=10_000, exact=True)
        assert h / size <= share * hausdorff, (level, h / size, hausdorff)
        assert m / size <= 1.05 * mean, (level, m / size, mean)


def test_bad_levels_are_refused():
    face = _foreign_model(ff.RINGS, ff.COLUMNS, ff.MOUTH_HALF_COLUMNS)
    for levels in ([], [0, 100], [2000, 1000], [1000, 1000], [1.5]):
        with pytest.raises(FacecastError, match="level"):
            scalable_face(face, levels)
    with pytest.raises(FacecastError, match="placement"):
        scalable_face(face, [500, 1000], placement="somewhere")


def test_compiled_quadrics_match_the_plane_sums():
    """mesh_quadrics (one compiled pass) equals the numpy sums of the face planes and the
    border constraint planes, and finds the border vertices edge use counts give."""
    from facecast.geometry.quadrics import (
        border_quadrics,
        edge_use,
        face_quadrics,
        mesh_quadrics,
        quadric_error,
    )

    face = _foreign_model(ff.RINGS, ff.COLUMNS, ff.MOUTH_HALF_COLUMNS)
    skin = face.meshes["skin"]
    q, border, crowded = mesh_quadrics(skin.vertices, skin.faces)
    want = face_quadrics(skin.vertices, skin.faces) + border_quadrics(skin.vertices, skin.faces)
    assert np.allclose(q, want, rtol=1e-9, atol=1e-18)
    edges, count = edge_use(skin.faces)
    assert set(np.flatnonzero(border)) == set(edges[count == 1].ravel().tolist())
    assert not crowded.any()
    # a vertex lies on its own triangles' planes: the face part of its error is zero there
    assert np.allclose(quadric_error(face_quadrics(skin.vertices, skin.faces), skin.vertices),
                       0, atol=1e-15)
