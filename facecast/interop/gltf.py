"""An animation on a face as binary glTF 2.0 (.glb): morph targets and node rotations from
the face's animation tables, or the engine's vertices baked per frame.

Modes:

- ``morph``: each mesh carries one morph target per linear piece of its FaceDefMesh intervals
  (see ``facecast.interop.gltf_rig``); the FaceDefTransforms (jaw-carried parts, eyeballs,
  the head's FAP 48-50 about feature point 7.1) are chains of nodes; the animation is one
  weight channel per mesh and one rotation (translation, scale) channel per moving node,
  keyed at every frame with LINEAR interpolation. At the frames, base + sum of weight x target,
  then the nodes, is the engine's deformation exactly (to float32). Each target is the shape
  at the furthest the animation drives it (weights 0..1); its NORMAL change is the normals'
  there, so lighting is exact at a target's extreme and blended linearly between.
- ``baked``: each mesh carries one morph target per frame (the engine's vertices minus the
  neutral ones, stored sparse: only the vertices that move) and the weights are one-hot,
  LINEAR, so a player shows the engine's vertices (and their normals) at the frames and
  blends them linearly between. Nodes do not move.
- ``blendshapes="arkit"``: the meshes carry the 52 ARKit shapes, each the engine's deformation
  at that shape's FAP row, named as ARKit names them (``mesh.extras.targetNames``); the
  weights come from the mapping (least squares in [0, 1]); the head still turns as a node.

Absent FAPs are neutral (0), as the engine reads them (``Deformer.effective_values``). Times
are the frames' times in seconds from the sequence's frame rate, the first frame at 0.
Texture coordinates are flipped to glTF's (origin at the top left); a mesh's texture image,
found beside the face definition (``texture_root``), is embedded as its base colour texture.
"""

from __future__ import annotations

import mimetypes
from pathlib import Path

import numpy as np
import scipy.sparse as sp

import facecast
from facecast.animation.engine import HEAD_FAPS, N_COLUMNS, Deformer
from facecast.errors import FacecastError, OptionError
from facecast.interop.gltf_glb import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, Glb
from facecast.interop.gltf_rig import Rig, Step, engine_values
from facecast.model.face_model import FaceModel, Mesh
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS

__all__ = ["BLENDSHAPE_SETS", "MODES", "export_gltf", "vertex_normals"]

#: The export modes: morph targets from the FAT, or the engine's vertices per frame.
MODES: tuple[str, ...] = ("morph", "baked")
#: The named blendshape sets ``blendshapes`` may ask for.
BLENDSHAPE_SETS: tuple[str, ...] = ("arkit",)
#: Image types glTF 2.0 embeds without an extension.
_IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}


def export_gltf(seq: FapSequence, face: FaceModel, mode: str = "morph",
                blendshapes: str | None = None, *,
                texture_root: str | Path | None = None) -> bytes:
    """An animation on a face (with its animation tables) as the bytes of a .glb file."""
    if mode not in MODES:
        raise OptionError("mode", f"must be one of {', '.join(MODES)}", mode)
    if blendshapes is not None and blendshapes not in BLENDSHAPE_SETS:
        raise OptionError("blendshapes", f"must be one of {', '.join(BLENDSHAPE_SETS)}",
                          blendshapes)
    if blendshapes is not None and mode != "morph":
        raise OptionError("blendshapes", "goes with the morph mode only", blendshapes)
    if seq.n_frames == 0:
        raise FacecastError("export_gltf: the animation has no frame")
    if not face.tables:
        raise FacecastError("export_gltf: the face has no animation tables (build its FAT "
                            "first)")
    deformer = Deformer(face)
    values = engine_values(deformer.effective_values(seq))
    times = (seq.times - seq.times[0]).astype(np.float32)
    if np.any(np.diff(times) <= 0):
        raise FacecastError("export_gltf: frame times must increase")
    glb = Glb(f"facecast {facecast.__version__}")
    writer = _Writer(glb, face, times, texture_root)
    if mode == "baked":
        writer.baked(deformer, values)
    elif blendshapes == "arkit":
        writer.arkit(deformer, values, Rig.of(face))
    else:
        writer.morph(Rig.of(face).fitted(values), values)
    if writer.channels:
        glb.doc["animations"] = [{"name": seq.name or "facecast", "channels": writer.channels,
                                  "samplers": writer.samplers}]
    glb.doc["scenes"] = [{"name": face.name, "nodes": writer.roots}]
    glb.doc["scene"] = 0
    return glb.to_bytes()


class _Writer:
    """Meshes, nodes and animation channels of one export."""

    def __init__(self, glb: Glb, face: FaceModel, times: np.ndarray,
                 texture_root: str | Path | None) -> None:
        self.glb = glb
        self.face = face
        self.times = times
        self.texture_root = Path(texture_root) if texture_root is not None else None
        self.roots: list[int] = []
        self.channels: list[dict] = []
        self.samplers: list[dict] = []
        self._time_accessor: int | None = None

    # -------------------------------------------------------------- animation
    def _input(self) -> int:
        if self._time_accessor is None:
            self._time_accessor = self.glb.accessor(self.times, bounds=True)
        return self._time_accessor

    def channel(self, node: int, path: str, output: int, interpolation: str = "LINEAR") -> None:
        """An animation channel driving ``path`` of ``node`` from a new sampler."""
        self.samplers.append({"input": self._input(), "output": output,
                              "interpolation": interpolation})
        self.channels.append({"sampler": len(self.samplers) - 1,
                              "target": {"node": node, "path": path}})

    # -------------------------------------------------------------- meshes
    def mesh(self, mesh: Mesh, targets: list[tuple[str, np.ndarray, np.ndarray]],
             extras: dict | None = None) -> int | None:
        """A glTF mesh of one face mesh with morph targets (name, vertex indices, offsets);
        None for a mesh without triangles (nothing to draw)."""
        if mesh.n_faces == 0:
            return None
        g = self.glb
        n = mesh.n_vertices
        kind = np.uint16 if n <= 0xFFFF else np.uint32
        normals = vertex_normals(mesh.vertices, mesh.faces)
        attributes = {"POSITION": g.accessor(mesh.vertices.astype(np.float32),
                                             target=ARRAY_BUFFER, bounds=True),
                      "NORMAL": g.accessor(normals.astype(np.float32), target=ARRAY_BUFFER)}
        if mesh.colors is not None:
            attributes["COLOR_0"] = g.accessor(mesh.colors.astype(np.float32),
                                               target=ARRAY_BUFFER)
        material: dict = {"name": mesh.name, "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0,
            "roughnessFactor": 0.7}}
        if mesh.uv is not None:
            uv = mesh.uv.astype(np.float32).copy()
            uv[:, 1] = 1.0 - uv[:, 1]  # glTF's v runs down the image
            attributes["TEXCOORD_0"] = g.accessor(uv, target=ARRAY_BUFFER)
            image = self.texture(mesh)
            if image is not None:
                sampler = g.add("samplers", {"magFilter": 9729, "minFilter": 9987})
                texture = g.add("textures", {"source": image, "sampler": sampler})
                material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": texture}
        primitive: dict = {"attributes": attributes,
                           "indices": g.accessor(mesh.faces.astype(kind).ravel(),
                                                 target=ELEMENT_ARRAY_BUFFER),
                           "material": g.add("materials", material), "mode": 4}
        out: dict = {"name": mesh.name, "primitives": [primitive]}
        if targets:
            changes = normal_changes(mesh, normals, targets)
            primitive["targets"] = [
                {"POSITION": self.offsets(n, index, delta),
                 "NORMAL": self.offsets(n, *change, bounds=False)}
                for (_, index, delta), change in zip(targets, changes, strict=True)]
            out["weights"] = [0.0] * len(targets)
            out["extras"] = {"targetNames": [name for name, _, _ in targets], **(extras or {})}
        return g.add("meshes", out)

    def offsets(self, n: int, index: np.ndarray, delta: np.ndarray, bounds: bool = True) -> int:
        """A morph target's offsets (POSITION, NORMAL): sparse where few vertices change."""
        order = np.argsort(index, kind="stable")
        index, delta = np.asarray(index)[order], np.asarray(delta, np.float32)[order]
        if 16 * len(index) < 12 * n:
            return self.glb.sparse_accessor(index, delta, n, 3, bounds=bounds)
        full = np.zeros((n, 3), np.float32)
        full[index] = delta
        return self.glb.accessor(full, target=ARRAY_BUFFER, bounds=bounds)

    def texture(self, mesh: Mesh) -> int | None:
        """The mesh's texture image embedded (PNG or JPEG found under the texture root)."""
        if mesh.texture is None or self.texture_root is None:
            return None
        path = self.texture_root / mesh.texture
        mime = _IMAGE_TYPES.get(path.suffix.lower()) or mimetypes.guess_type(path.name)[0]
        if mime not in ("image/png", "image/jpeg") or not path.is_file():
            return None
        return self.glb.image(path.read_bytes(), mime, mesh.texture)

    def mesh_node(self, mesh: Mesh, index: int | None, weights: np.ndarray | None) -> int:
        """The node that draws a mesh, its weights animated (frames x targets)."""
        node: dict = {"name": mesh.name}
        if index is not None:
            node["mesh"] = index
        at = self.glb.add("nodes", node)
        if index is not None and weights is not None and weights.shape[1]:
            self.channel(at, "weights", self.glb.accessor(
                weights.astype(np.float32).ravel()))
        return at

    # -------------------------------------------------------------- modes
    def morph(self, rig: Rig, values: np.ndarray) -> None:
        """Morph targets from the tables, rigid parts as nodes."""
        placed: dict[tuple, int] = {}  # a chain's prefix of steps -> the node below it
        for name, mesh in self.face.meshes.items():
            targets = rig.targets[name]
            index = self.mesh(mesh, [(t.name, t.index, t.delta) for t in targets])
            if index is None:
                continue
            weights = (np.column_stack([t.weights(values) for t in targets]) if targets
                       else None)
            leaf = self.mesh_node(mesh, index, weights)
            self.place(leaf, rig.chains[name], values, placed)

    def step_nodes(self, step: Step, values: np.ndarray, parent: int | None) -> int:
        """The node(s) of one rigid step under ``parent``; returns the node its children go
        under (at -centre below the turning node, for rotations and scales)."""
        g = self.glb
        name = _step_name(step)
        centre = np.asarray(step.center)
        moving = g.add("nodes", {"name": name})
        if parent is None:
            self.roots.append(moving)
        else:
            g.doc["nodes"][parent].setdefault("children", []).append(moving)
        per_frame = step.values(values)
        path = step.kind
        if step.kind != "translation" and np.any(centre != 0):
            g.doc["nodes"][moving]["translation"] = [float(c) for c in centre]
        if np.any(per_frame != per_frame[0]) or np.any(per_frame[0] != _identity(path)):
            self.channel(moving, path, g.accessor(per_frame.astype(np.float32)))
        if step.kind == "translation" or not np.any(centre != 0):
            return moving
        back = g.add("nodes", {"name": f"{name} pivot",
                               "translation": [float(-c) for c in centre]})
        g.doc["nodes"][moving]["children"] = [back]
        return back

    def baked(self, deformer: Deformer, values: np.ndarray) -> None:
        """One morph target per frame: the engine's vertices, one-hot weights."""
        n_frames = len(values)
        positions = np.empty((n_frames, len(deformer.neutral), 3))
        for lo in range(0, n_frames, 256):
            deformer.deform_batch(values[lo:lo + 256], out=positions[lo:lo + 256])
        for name, mesh in self.face.meshes.items():
            if mesh.n_faces == 0:
                continue
            rows = deformer.slices[name]
            delta = (positions[:, rows, :].astype(np.float32)
                     - mesh.vertices.astype(np.float32)[None])
            targets = []
            if np.any(delta != 0):
                for k in range(n_frames):
                    idx = np.flatnonzero(np.any(delta[k] != 0, axis=1))
                    targets.append((f"frame {k}", idx, delta[k, idx]))
            index = self.mesh(mesh, targets)
            node = self.mesh_node(mesh, index, None)
            self.roots.append(node)
            if targets:
                # one-hot weights, stored sparse: frame k's target has weight 1 at frame k
                ones = np.arange(n_frames) * (n_frames + 1)
                out = self.glb.sparse_accessor(ones, np.ones(n_frames), n_frames * n_frames, 1)
                self.channel(node, "weights", out)

    def arkit(self, deformer: Deformer, values: np.ndarray, rig: Rig) -> None:
        """The 52 ARKit shapes as morph targets, driven by the mapped weights; the head
        turns as a node."""
        from facecast.interop.arkit import ARKIT_NAMES, blendshape_matrix, weights_from_faps

        rows = np.zeros((len(ARKIT_NAMES), N_COLUMNS))
        rows[:, :NUM_FAPS] = blendshape_matrix()
        rows[:, [f - 1 for f in HEAD_FAPS]] = 0.0  # the head is a node, not a shape
        shapes = deformer.deform_batch(engine_values(rows)) - deformer.neutral[None]
        faps = values[:, :NUM_FAPS].copy()
        weights = weights_from_faps(faps)
        heads = {name: [s for s in chain if set(s.faps) <= set(HEAD_FAPS)]
                 for name, chain in rig.chains.items()}
        extras = {"blendshapes": "arkit"}
        placed: dict[tuple, int] = {}
        for name, mesh in self.face.meshes.items():
            part = shapes[:, deformer.slices[name], :].astype(np.float32)
            targets = []
            for k, shape in enumerate(ARKIT_NAMES):
                idx = np.flatnonzero(np.any(part[k] != 0, axis=1))
                targets.append((shape, idx, part[k, idx]))
            index = self.mesh(mesh, targets, extras)
            if index is None:
                continue
            leaf = self.mesh_node(mesh, index, weights)
            self.place(leaf, heads[name], values, placed)

    def place(self, leaf: int, chain: list[Step], values: np.ndarray,
              placed: dict[tuple, int]) -> None:
        """Put a mesh node under its chain of step nodes (shared with the meshes whose
        chains begin alike)."""
        parent, key = None, ()
        for step in chain:
            key = (*key, step)
            if key not in placed:
                placed[key] = self.step_nodes(step, values, parent)
            parent = placed[key]
        if parent is None:
            self.roots.append(leaf)
        else:
            self.glb.doc["nodes"][parent].setdefault("children", []).append(leaf)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals; +z for a vertex no triangle uses."""
    v = vertices[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    acc = np.column_stack([np.bincount(faces.ravel(), np.repeat(n[:, k], 3),
                                       minlength=len(vertices)) for k in range(3)])
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    out = np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)
    out[length[:, 0] == 0] = (0.0, 0.0, 1.0)
    return out


def normal_changes(mesh: Mesh, normals: np.ndarray,
                   targets: list[tuple[str, np.ndarray, np.ndarray]],
                   chunk: int = 32) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each morph target (name, vertex indices, offsets): the vertices whose normal it
    changes and the change, the mesh's normals at weight 1 minus the neutral ones (between,
    players blend them linearly and normalise)."""
    faces = mesh.faces
    n, m = mesh.n_vertices, len(faces)
    incidence = sp.csr_matrix((np.ones(3 * m), (faces.ravel(), np.repeat(np.arange(m), 3))),
                              shape=(n, m))
    out = []
    for lo in range(0, len(targets), chunk):
        part = targets[lo:lo + chunk]
        p = np.broadcast_to(mesh.vertices, (len(part), n, 3)).copy()
        for k, (_, index, delta) in enumerate(part):
            p[k, index] += delta
        v = p[:, faces]  # (targets, triangles, 3 corners, xyz)
        fn = np.cross(v[:, :, 1] - v[:, :, 0], v[:, :, 2] - v[:, :, 0])
        acc = (incidence @ fn.transpose(1, 0, 2).reshape(m, -1)).reshape(n, len(part), 3)
        length = np.linalg.norm(acc, axis=2, keepdims=True)
        unit = np.divide(acc, length, out=np.zeros_like(acc), where=length > 0)
        unit[length[:, :, 0] == 0] = (0.0, 0.0, 1.0)
        change = unit.transpose(1, 0, 2) - normals[None]
        for k in range(len(part)):
            keep = np.flatnonzero(np.abs(change[k]).max(axis=1) > 1e-7)
            out.append((keep, change[k, keep]))
    return out


def _identity(path: str) -> np.ndarray:
    return np.array([0.0, 0.0, 0.0, 1.0]) if path == "rotation" else (
        np.ones(3) if path == "scale" else np.zeros(3))


def _step_name(step: Step) -> str:
    """A node's name: 'head' for the head's FAP 48-50, else its kind and FAPs."""
    if set(step.faps) <= set((48, 49, 50)) and step.kind == "rotation":
        return "head"
    return f"{step.kind} (FAP {', '.join(str(f) for f in step.faps)})"
