"""What several harnesses and seed generators share: a small face, its streams and side files,
made once per process in a private temporary folder."""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

#: a folder holding the shared inputs once made (``python -m fuzz all`` makes them once for
#: every harness process); unset: each process makes its own
SETUP_ENV = "FACECAST_FUZZ_SETUP"


@dataclass(frozen=True)
class Setup:
    """Small valid inputs in ``folder``: a 2D face of the tiny face written with its images,
    its .fdp (three levels) and a scalable .fba stream with their gBSDs and AQoS, and a
    Digital Item for both."""

    folder: Path

    def read(self, name: str) -> bytes:
        """One of the files."""
        return (self.folder / name).read_bytes()

    @property
    def face2d_dir(self) -> Path:
        """The folder of the 2D face (face2d.xml and its images)."""
        return self.folder / "face2d"

    @property
    def face2d_xml(self) -> bytes:
        """The 2D face file."""
        return self.read("face2d/face2d.xml")

    @property
    def fdp(self) -> bytes:
        """The .fdp stream."""
        return self.read("face.fdp")

    @property
    def fba(self) -> bytes:
        """The scalable .fba stream."""
        return self.read("anim.fba")

    @property
    def didl(self) -> bytes:
        """The Digital Item of both streams."""
        return self.read("item.didl.xml")


#: a memory-backed folder for the files a harness writes on every call (a write and a read on
#: the disk-backed /tmp took 1.5 ms here, on /dev/shm 0.12 ms)
RAM_DIR = Path("/dev/shm")


def scratch_dir(prefix: str = "facecast-fuzz-", ram: bool = False) -> Path:
    """A private temporary folder removed when the process ends (``ram``: in memory where the
    system has a writable /dev/shm)."""
    import os

    where = str(RAM_DIR) if ram and RAM_DIR.is_dir() and os.access(RAM_DIR, os.W_OK) else None
    folder = Path(tempfile.mkdtemp(prefix=prefix, dir=where))
    atexit.register(shutil.rmtree, folder, True)
    return folder


@functools.cache
def small_face():
    """A default face of 1,000 triangles with its animation tables."""
    from facecast.animation.fat import build_fat
    from facecast.model.default_face import default_face

    return build_fat(default_face(1000))[0]


@functools.cache
def data_setup() -> Setup:
    """The shared small inputs (made on the first call, or found in $FACECAST_FUZZ_SETUP)."""
    import os

    given = os.environ.get(SETUP_ENV)
    folder = Path(given) if given else scratch_dir()
    if not (folder / "done").exists():
        folder.mkdir(parents=True, exist_ok=True)
        _make(folder)
        (folder / "done").write_text("")
    return Setup(folder)


def _make(folder: Path) -> None:
    import warnings

    from facecast.adaptation.aqos import compute_aqos
    from facecast.adaptation.decision import aqos_to_xml
    from facecast.adaptation.didl import item_to_xml, package_item
    from facecast.adaptation.mesh import mesh_aqos
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.fdp import fdp_gbsd, write_fdp
    from facecast.codec.gbsd import gbsd_bytes
    from facecast.geometry.lod import scalable_face
    from facecast.model.demo_animation import demo_animation
    from facecast.player.face2d import build_face2d
    from facecast.player.face2d_io import write_face2d

    warnings.simplefilter("ignore")
    face = tiny_face()  # 11 kB of 2D face, 2.3 kB of .fdp (the 1,000-triangle face: 221, 19)
    (folder / "face2d").mkdir(exist_ok=True)
    write_face2d(build_face2d(face, 48, 48, supersample=2), folder / "face2d" / "face2d.xml")
    fdp, units = write_fdp(scalable_face(face, [40, 80, 121]))
    (folder / "face.fdp").write_bytes(fdp)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    (folder / "face.aqos.xml").write_bytes(aqos_to_xml(mesh_aqos(fdp)))
    fba, units = encode_scalable(demo_animation(seconds=0.8, fps=25.0), segment_frames=10)
    (folder / "anim.fba").write_bytes(fba)
    (folder / "anim.gbsd.xml").write_bytes(gbsd_bytes(units))
    (folder / "anim.aqos.xml").write_bytes(aqos_to_xml(compute_aqos(fba)))
    item = package_item(folder / "item.didl.xml", folder / "face.fdp", folder / "anim.fba")
    (folder / "item.didl.xml").write_bytes(item_to_xml(item))


@functools.cache
def tiny_face():
    """A face of every part the face definition format holds, at a few kilobytes: a coloured,
    textured skin (an icosahedron split once), two eyes, teeth, feature points on each, mesh
    and transform tables (rotation, translation, scale), a high-level table, visemes and
    expressions. The seeds of the text formats use it: a call on a 160 kB face spends its time
    in the size, not in the structure."""
    import numpy as np
    import trimesh

    from facecast.model.face_model import (
        FaceDefMesh,
        FaceDefTable,
        FaceDefTransform,
        FaceModel,
        FeaturePointBinding,
        Mesh,
    )

    rng = np.random.default_rng(7)
    ball = trimesh.creation.icosphere(subdivisions=1)
    eye = trimesh.creation.icosphere(subdivisions=0)
    skin_v = np.round(ball.vertices * 0.1, 4)
    skin = Mesh("skin", skin_v, ball.faces, colors=np.round(rng.random((len(skin_v), 3)), 3),
                uv=np.round(rng.random((len(skin_v), 2)), 3), texture="skin.png")
    left = Mesh("left_eye", np.round(eye.vertices * 0.012 + [0.03, 0.03, 0.08], 4), eye.faces)
    right = Mesh("right_eye", np.round(eye.vertices * 0.012 + [-0.03, 0.03, 0.08], 4),
                 eye.faces, colors=np.full((len(eye.vertices), 3), 0.25))
    teeth = Mesh("upper_teeth", [[0, -0.03, 0.09], [0.01, -0.03, 0.09], [0, -0.035, 0.09]],
                 [[0, 1, 2]])
    points = {fp: FeaturePointBinding("skin", v) for fp, v in
              (("2.1", 13), ("2.2", 4), ("3.1", 17), ("3.2", 16), ("8.3", 9), ("9.15", 18))}
    points["3.5"] = FeaturePointBinding("left_eye", 5)
    points["3.6"] = FeaturePointBinding("right_eye", 5)
    points["9.8"] = FeaturePointBinding("upper_teeth", 2)
    idx = np.arange(0, 42, 5)
    tables = [
        FaceDefTable(3, meshes=[FaceDefMesh("skin", [-500.0, 0.0, 300.0, 1000.0], idx,
                                            np.round(rng.normal(size=(len(idx), 3, 3)), 3)
                                            * 1e-5)],
                     transforms=[FaceDefTransform("upper_teeth", "rotation",
                                                  rotation=[1, 0, 0, 1e-5],
                                                  center=[0, -0.02, 0.0])]),
        FaceDefTable(19, transforms=[
            FaceDefTransform("left_eye", "translation", translation=[0, -1e-5, 0]),
            FaceDefTransform("right_eye", "scale", scale=[1e-4, 1e-4, 1e-4],
                             center=[-0.03, 0.03, 0.08], rotation=[1, 0, 0, 0.0])],
            origin="user"),
        FaceDefTable(1, high_level_select=4, meshes=[
            FaceDefMesh("skin", [0.0, 1.0], [5, 7], [[[0.1, 0.2, 0.0]], [[0.3, -0.1, 0.2]]])]),
        FaceDefTable(2, high_level_select=6),
    ]
    return FaceModel([skin, left, right, teeth], points, tables,
                     visemes={1: {3: 100.0, 4: -20.5}, 4: {12: 0.1}},
                     expressions={1: {33: 0.5, 53: -7.0}}, name="tiny")
