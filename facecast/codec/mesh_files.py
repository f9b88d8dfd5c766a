"""Mesh files of other tools (OBJ, PLY, glTF, GLB) read with trimesh, vertex order kept."""

from __future__ import annotations

import io
import os
import re
import warnings
from pathlib import Path

import numpy as np

from facecast.errors import FacecastError
from facecast.model.face_model import Mesh

#: Mesh file suffixes that can be read.
MESH_SUFFIXES = (".ply", ".obj", ".gltf", ".glb")

MeshArrays = tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]


class MeshFileError(FacecastError):
    """A mesh file that cannot be read or used."""


_OBJ_FACES = re.compile(rb"(?m)^[ \t]*f[ \t]([^\n#]*)")  # a face line's references
_OBJ_SLOTS = re.compile(rb"/[-0-9]*")  # a reference's texture and normal numbers
_OBJ_VERTEX_LINE = re.compile(rb"(?m)^[ \t]*v[ \t]")


def check_obj_indices(data: bytes) -> None:
    """Refuse an OBJ text whose faces name a vertex it does not have (index 0, or past its
    ``v`` lines either way): trimesh allocates by the largest index (3,000,000 cost 0.6 GB)."""
    text = _OBJ_SLOTS.sub(b"", b" ".join(_OBJ_FACES.findall(data)))
    n_tokens = len(text.split())
    if not n_tokens:
        return
    n_vertices = len(_OBJ_VERTEX_LINE.findall(data))
    if not re.search(rb"[0-9]{19}", text):
        try:
            with warnings.catch_warnings():  # (np.fromstring: parsed in C, deprecated)
                warnings.simplefilter("ignore", DeprecationWarning)
                index = np.fromstring(text, dtype=np.int64, sep=" ")
        except ValueError:
            index = np.empty(0, np.int64)
        if len(index) == n_tokens and ((index != 0) & (index <= n_vertices)
                                       & (index >= -n_vertices)).all():
            return
    for number, line in enumerate(data.split(b"\n"), 1):  # the first bad one, to name it
        found = _OBJ_FACES.match(line)
        for token in found.group(1).split() if found else ():
            position = token.split(b"/", 1)[0]
            if not re.fullmatch(rb"-?[0-9]+", position):
                continue  # not a number: trimesh's to refuse
            if len(position) > 18 or not (-n_vertices <= int(position) <= n_vertices
                                          and int(position) != 0):
                raise MeshFileError(f"line {number}: a face names vertex "
                                    f"{position.decode()[:24]}, and the file has {n_vertices} "
                                    "vertices")


def _load_scene(file: Path):
    """The trimesh scene of a file, with references confined to the file's folder."""
    import trimesh  # imported here: trimesh is slow to import

    suffix = file.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshFileError(f"{suffix or 'no suffix'}: not a mesh format facecast reads "
                            f"({', '.join(MESH_SUFFIXES)})")
    kwargs: dict = {"process": False, "maintain_order": True}
    if suffix == ".ply":
        kwargs["fix_texture"] = False  # never re-index vertices for per-face uv
    try:
        resolver = trimesh.resolvers.FilePathResolver(str(file), allow_anywhere=False)
        with open(file, "rb") as handle:
            if suffix == ".obj":
                data = handle.read()
                check_obj_indices(data)
                handle = io.BytesIO(data)
            scene = trimesh.load_scene(handle, file_type=suffix[1:], resolver=resolver,
                                       allow_remote=False, **kwargs)
    except OSError as exc:
        raise MeshFileError(f"cannot read it: {exc.strerror or exc}") from None
    except MeshFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of a foreign parser is a bad file
        raise MeshFileError(f"trimesh cannot read it ({type(exc).__name__}: {exc})") from None
    return scene


def load_mesh_arrays(file: str | os.PathLike, node: str | None = None) -> MeshArrays:
    """Vertices, faces, colours and uv of the one mesh (or the named node) of a mesh file."""
    file = Path(file)
    scene = _load_scene(file)
    geometry, transform = _pick_geometry(scene, node)
    return _arrays(geometry, transform, file.suffix.lower())


def load_meshes(file: str | os.PathLike) -> list[Mesh]:
    """Every triangle mesh of a mesh file, named by its node (the file stem if it has one)."""
    file = Path(file)
    scene = _load_scene(file)
    nodes = sorted(scene.graph.nodes_geometry, key=str)
    if not nodes:
        raise MeshFileError("it holds no mesh")
    out = []
    for node in nodes:
        geometry, transform = _pick_geometry(scene, node)
        vertices, faces, colors, uv = _arrays(geometry, transform, file.suffix.lower())
        name = file.stem if len(nodes) == 1 else str(node)
        try:
            out.append(Mesh(name, vertices, faces, colors=colors, uv=uv, source=str(file)))
        except FacecastError as exc:
            raise MeshFileError(str(exc)) from None
    return out


def _arrays(geometry, transform: np.ndarray, suffix: str) -> MeshArrays:
    try:
        vertices = np.asarray(geometry.vertices, dtype=np.float64)
        faces = np.asarray(geometry.faces, dtype=np.int64)
        if not np.array_equal(transform, np.eye(4)):
            vertices = vertices @ transform[:3, :3].T + transform[:3, 3]
        colors, uv = _ply_attributes(geometry) if suffix == ".ply" else (None, None)
        if colors is None:
            colors = _visual_colors(geometry)
        if uv is None:
            uv = _visual_uv(geometry)
    except MeshFileError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise MeshFileError(f"its mesh data is unusable ({type(exc).__name__}: {exc})"
                                 ) from None
    if not np.isfinite(vertices).all():
        raise MeshFileError("its vertices hold NaN or infinity")
    return vertices, faces.reshape(-1, 3), colors, uv


def _pick_geometry(scene, node: str | None):
    """The one triangle mesh of a scene (or the one named by node) and its world transform."""
    import trimesh

    instances = list(scene.graph.nodes_geometry)
    if node is not None:
        chosen = [n for n in instances if n == node]
        if not chosen:
            chosen = [n for n in instances if scene.graph[n][1] == node]
        if len(chosen) != 1:
            raise MeshFileError(f"it has no single node or geometry named {node!r}; "
                                     f"its nodes are {sorted(map(str, instances))}")
    else:
        chosen = instances
        if len(chosen) != 1:
            raise MeshFileError(f"it holds {len(chosen)} geometry instances; name one with "
                                     f"node=\"...\" (nodes: {sorted(map(str, instances))})")
    transform, geometry_name = scene.graph[chosen[0]]
    geometry = scene.geometry[geometry_name]
    if not isinstance(geometry, trimesh.Trimesh):
        raise MeshFileError(f"{chosen[0]!r} is a {type(geometry).__name__}, not a triangle "
                                 "mesh")
    return geometry, np.asarray(transform, dtype=np.float64)


def _ply_attributes(geometry) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Exact per-vertex colours and uv from the raw PLY vertex element, when it has them."""
    raw = (geometry.metadata or {}).get("_ply_raw", {}).get("vertex")
    if raw is None or raw.get("data") is None or raw["data"].dtype.names is None:
        return None, None
    data = raw["data"]
    names = set(data.dtype.names)
    colors = None
    if {"red", "green", "blue"} <= names:
        colors = np.column_stack([data[c] for c in ("red", "green", "blue")])
        if np.issubdtype(colors.dtype, np.integer):
            colors = colors.astype(np.float64) / np.iinfo(colors.dtype).max
        colors = colors.astype(np.float64)
        if colors.size and not (np.isfinite(colors).all() and colors.min() >= 0
                                and colors.max() <= 1):
            raise MeshFileError("its floating-point vertex colours are not within [0, 1]")
    uv = None
    for u, v in (("s", "t"), ("u", "v"), ("texture_u", "texture_v")):
        if {u, v} <= names:
            uv = np.column_stack([data[u], data[v]]).astype(np.float64)
            break
    return colors, uv


def _visual_colors(geometry) -> np.ndarray | None:
    """Per-vertex RGB in [0, 1] from trimesh's colour visuals (8 bits per channel)."""
    visual = geometry.visual
    if getattr(visual, "kind", None) != "vertex":
        return None
    colors = np.asarray(visual.vertex_colors)
    return colors[:, :3].astype(np.float64) / 255.0


def _visual_uv(geometry) -> np.ndarray | None:
    """Per-vertex texture coordinates from trimesh's texture visuals."""
    uv = getattr(geometry.visual, "uv", None)
    if uv is None:
        return None
    uv = np.asarray(uv, dtype=np.float64)
    return uv if uv.shape == (len(geometry.vertices), 2) else None


def save_meshes(meshes: list[Mesh], path: str | os.PathLike) -> None:
    """Write meshes to one OBJ, PLY or GLB file (by suffix), atomically."""
    import trimesh

    from facecast.fileio import write_bytes_atomic

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".ply", ".glb"):
        raise MeshFileError(f"{path}: cannot write {suffix or 'a file without suffix'}; "
                            "use .obj, .ply or .glb")
    parts = []
    for mesh in meshes:
        colors = None
        if mesh.colors is not None:
            colors = np.c_[np.round(mesh.colors * 255), np.full(mesh.n_vertices, 255)]
            colors = colors.astype(np.uint8)
        parts.append(trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=colors,
                                     process=False))
    if suffix == ".ply":  # PLY holds one mesh: join them, keeping each mesh's vertex order
        data = trimesh.util.concatenate(parts).export(file_type="ply")
    else:
        scene = trimesh.Scene()
        for mesh, part in zip(meshes, parts, strict=True):
            scene.add_geometry(part, node_name=mesh.name, geom_name=mesh.name)
        data = scene.export(file_type=suffix[1:])
    write_bytes_atomic(path, data.encode("utf-8") if isinstance(data, str) else data)
