"""What the player page plays of a live item, made on the server from each decoded segment:
per frame the morph weights and node transforms of the player face's glTF rig (for a 3D
profile), or the face's triangles projected to the page's picture (for an SVG-only one).

The rig is the player's face exported by ``facecast.interop.gltf.export_gltf`` (morph mode)
with one neutral frame, so every morph target keeps its table extent (``Rig.of(face)``, not
fitted to an animation): at frame values x, base + sum of weight(x) x target, then the rigid
nodes, is the engine's deformation, the same identity the exported animation keys hold. The
``channels`` say which glTF node each part of a frame's vector drives: ``weights`` (one per
morph target of the node's mesh, in the mesh's target order), ``rotation`` (a quaternion x,
y, z, w), ``translation`` or ``scale`` (3 numbers).

SVG frames: per frame, the triangles the frame shows, back to front (culled and lit as the
software renderer does, ordered by depth), each as its three projected corners in pixels
and its flat lit colour: what an SVG page needs to draw the frame with paths.
"""

from __future__ import annotations

import json
import struct
import threading
from dataclasses import dataclass

import numpy as np

from facecast.animation.engine import Deformer
from facecast.errors import FacecastError
from facecast.interop.gltf import export_gltf
from facecast.interop.gltf_rig import Rig, Step, engine_values
from facecast.model.face_model import FaceModel
from facecast.model.fap_sequence import FapSequence
from facecast.player.render3d import Renderer

__all__ = ["SVG_RECORD", "LiveRig", "glb_document", "svg_frames"]

#: Bytes of one triangle of an SVG frame: 6 float32 corner coordinates, 4 bytes RGBA.
SVG_RECORD = 28


def glb_document(data: bytes) -> dict:
    """The JSON chunk of a .glb (glTF 2.0 binary)."""
    if data[:4] != b"glTF" or len(data) < 20 or data[16:20] != b"JSON":
        raise FacecastError("not a binary glTF 2.0 file")
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20:20 + length])


@dataclass(frozen=True)
class _Channel:
    node: int
    path: str  # weights, rotation, translation, scale
    size: int
    mesh: str | None = None
    step: Step | None = None


class LiveRig:
    """The player face's glTF rig (``glb``) and the map from frames to its node values."""

    def __init__(self, face: FaceModel, size: tuple[int, int] = (640, 480),
                 fps: float = 25.0) -> None:
        if not face.tables:
            raise FacecastError("the player face has no animation tables")
        self.face = face
        self.deformer = Deformer(face)
        self.rig = Rig.of(face)
        self.glb = export_gltf(FapSequence.zeros(1, fps=fps), face, mode="morph")
        self._channels = self._layout(glb_document(self.glb))
        self.width = sum(c.size for c in self._channels)
        self.renderer = Renderer(face, *size, "frontal")
        self.lock = threading.Lock()  # the renderer's buffers serve one frame at a time

    def _layout(self, doc: dict) -> list[_Channel]:
        nodes = doc.get("nodes", [])
        parent: dict[int, int] = {}
        for i, node in enumerate(nodes):
            for child in node.get("children", []):
                parent[child] = i
        by_mesh = {node.get("name"): i for i, node in enumerate(nodes) if "mesh" in node}
        out: list[_Channel] = []
        steps: dict[int, Step] = {}
        for name, mesh in self.face.meshes.items():
            if mesh.n_faces == 0:
                continue
            at = by_mesh.get(name)
            if at is None:
                raise FacecastError(f"the glTF rig has no node for the mesh {name!r}")
            targets = self.rig.targets[name]
            if targets:
                out.append(_Channel(at, "weights", len(targets), mesh=name))
            for step in reversed(self.rig.chains[name]):
                up = parent.get(at)
                if step.kind != "translation" and any(c != 0 for c in step.center):
                    if up is None or not nodes[up].get("name", "").endswith(" pivot"):
                        raise FacecastError(f"the glTF rig's chain of {name!r} is not the "
                                            "table's")
                    up = parent.get(up)
                if up is None:
                    raise FacecastError(f"the glTF rig's chain of {name!r} is too short")
                known = steps.get(up)
                if known is None:
                    steps[up] = step
                elif known != step:
                    raise FacecastError(f"the glTF rig's node {up} has two steps")
                at = up
        for node, step in sorted(steps.items()):
            out.append(_Channel(node, step.kind, 4 if step.kind == "rotation" else 3,
                                step=step))
        return out

    def channels(self) -> list[dict]:
        """The layout of a frame's vector: node, path and size of each part, in order."""
        return [{"node": c.node, "path": c.path, "size": c.size} for c in self._channels]

    def engine_input(self, seq: FapSequence) -> np.ndarray:
        """The engine's values (frames x 90) of a sequence on the player face."""
        return engine_values(self.deformer.effective_values(seq))

    def frames(self, seq: FapSequence) -> np.ndarray:
        """Each frame's node values (frames x width), float32, as ``channels`` lays them."""
        values = self.engine_input(seq)
        parts = []
        for c in self._channels:
            if c.path == "weights":
                parts.append(np.column_stack([t.weights(values)
                                              for t in self.rig.targets[c.mesh]]))
            else:
                parts.append(c.step.values(values))
        if not parts:
            return np.zeros((len(values), 0), np.float32)
        return np.concatenate(parts, axis=1).astype(np.float32)


def svg_frames(rig: LiveRig, seq: FapSequence) -> tuple[bytes, list[int]]:
    """Per frame, the triangles shown back to front as SVG_RECORD-byte records (corners in
    pixels, float32 x, y; flat lit colour RGBA): all frames' records joined, and how many
    each frame has. Culled as the software renderer culls (view frustum, back faces), lit
    by its lights, ordered by mean depth per frame."""
    renderer = rig.renderer
    camera = renderer.camera
    values = rig.engine_input(seq)
    faces = renderer.faces.astype(np.int64)
    cull = renderer.cull.astype(bool)
    sockets = renderer.sockets
    if sockets is not None:
        base = renderer.n_vertices
        faces = np.concatenate([faces, sockets.faces.astype(np.int64) + base])
        cull = np.concatenate([cull, np.asarray(sockets.cull, bool)])
        socket_colours = np.asarray(sockets.lit, np.float64)
    record = np.dtype([("xy", "<f4", (6,)), ("rgba", "u1", (4,))])
    chunks, counts = [], []
    with rig.lock:
        positions = rig.deformer.deform_batch(values)
        for pos in positions:
            colours = renderer.shade_vertices(pos).astype(np.float64)
            if sockets is not None:
                pos = np.concatenate([pos, sockets.update(pos)])
                colours = np.concatenate([colours, socket_colours])
            xy, depth = camera.project(pos)
            p, d = xy[faces], depth[faces]
            x, y = p[..., 0], p[..., 1]
            with np.errstate(invalid="ignore"):
                area2 = ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0])
                         - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0]))
                outside = ((x < 0).all(1) | (x > camera.width).all(1) | (y < 0).all(1)
                           | (y > camera.height).all(1))
                gone = (~(d >= camera.near).all(axis=1) | (d > camera.far).all(axis=1)
                        | outside | np.where(cull, ~(area2 < 0), ~(area2 != 0)))
            keep = np.flatnonzero(~gone)
            tri = keep[np.argsort(-d[keep].mean(axis=1), kind="stable")]
            out = np.zeros(len(tri), record)
            out["xy"] = p[tri].reshape(len(tri), 6)
            out["rgba"][:, :3] = np.clip(np.rint(colours[faces[tri]].mean(axis=1)), 0, 255)
            out["rgba"][:, 3] = 255
            chunks.append(out.tobytes())
            counts.append(len(tri))
    return b"".join(chunks), counts
