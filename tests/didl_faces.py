"""Test helpers for Digital Items: a small scalable face made by hand (nested quadric
simplifications of the built-in face, until geometry's own collapse order lands) and a
scalable FAP stream, written with their gBSDs and AQoS as the encoders write them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceModel,
    FeaturePointBinding,
    Mesh,
)
from facecast.model.scalable_face import MeshLevels, ScalableFace


def hand_scalable(face: FaceModel, fractions=(0.1, 0.4)) -> ScalableFace:
    """Levels made by simplifying each mesh to the given fractions of its triangles in turn
    (each from the one above, so their vertices nest), then the face itself; vertices are put
    in level order, the coarse levels keep the original positions of the vertices they keep."""
    from facecast.adaptation.mesh import level_distances
    from facecast.geometry.simplify import simplify_mesh

    pinned: dict[str, list[int]] = {name: [] for name in face.meshes}
    for b in face.feature_points.values():
        pinned[b.mesh].append(b.vertex)
    meshes, levels, maps = [], {}, {}
    for name, mesh in face.meshes.items():
        chain = [np.arange(mesh.n_vertices)]  # original indices kept by each level, fine first
        faces_by_level = [mesh.faces]
        current = mesh
        for frac in sorted(fractions, reverse=True):
            target = max(int(mesh.n_faces * frac), 8)
            s = simplify_mesh(current, target, pinned=np.searchsorted(chain[-1], pinned[name]))
            chain.append(chain[-1][s.kept])
            faces_by_level.append(chain[-1][s.mesh.faces])  # in original indices
            current = Mesh(name, mesh.vertices[chain[-1]], s.mesh.faces)
        chain, faces_by_level = chain[::-1], faces_by_level[::-1]  # coarse first
        order = list(chain[0])
        seen = set(order)
        for kept in chain[1:]:
            extra = [int(v) for v in kept if int(v) not in seen]
            order += extra
            seen.update(extra)
        order = np.asarray(order, np.int64)
        new = np.empty(mesh.n_vertices, np.int64)
        new[order] = np.arange(mesh.n_vertices)
        maps[name] = new
        rows = [new[f] for f in faces_by_level]
        starts = np.cumsum([0] + [len(r) for r in rows])
        counts = [len(k) for k in chain]
        meshes.append(Mesh(name, mesh.vertices[order], rows[-1],
                           colors=None if mesh.colors is None else mesh.colors[order],
                           uv=None if mesh.uv is None else mesh.uv[order], texture=mesh.texture))
        levels[name] = MeshLevels(np.concatenate(rows), counts,
                                  [[[starts[k], starts[k + 1]]] for k in range(len(rows))])
    points = {fp: FeaturePointBinding(b.mesh, int(maps[b.mesh][b.vertex]))
              for fp, b in face.feature_points.items()}
    tables = [FaceDefTable(t.fap, [FaceDefMesh(e.mesh, e.interval_borders,
                                               maps[e.mesh][e.coord_index], e.displacements)
                                   for e in t.meshes], list(t.transforms),
                           t.high_level_select, t.origin) for t in face.tables]
    full = FaceModel(meshes, points, tables, face.visemes, face.expressions, name=face.name)
    scalable = ScalableFace(full, levels)
    scalable.errors = level_distances(scalable)[0]
    return scalable


def write_streams(folder: Path, triangles: int = 5000, frames: int = 100) -> tuple[Path, Path]:
    """FACE.fdp and ANIM.fba in ``folder``, each with its gBSD and AQoS beside it."""
    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.animation.fat import build_fat
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.fdp import fdp_gbsd, write_fdp
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.model.default_face import default_face
    from tests.conftest import all_faps_sequence

    face = default_face(triangles)
    if not face.tables:
        face, _ = build_fat(face)
    data, units = write_fdp(hand_scalable(face))
    fdp = folder / "face.fdp"
    fdp.write_bytes(data)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    (folder / "face.aqos.xml").write_bytes(aqos_to_xml(mesh_aqos(data)))
    seq = all_faps_sequence(frames)
    data, units = encode_scalable(seq, segment_frames=50)
    fba = folder / "anim.fba"
    fba.write_bytes(data)
    (folder / "anim.gbsd.xml").write_bytes(gbsd_bytes(units))
    (folder / "anim.aqos.xml").write_bytes(aqos_to_xml(compute_aqos(data)))
    return fdp, fba
