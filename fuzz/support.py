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
    """Small valid inputs in ``folder``: a 2D face written with its images, a .fdp and a
    scalable .fba stream with their gBSDs and AQoS, and a Digital Item for both."""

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


def scratch_dir(prefix: str = "facecast-fuzz-") -> Path:
    """A private temporary folder removed when the process ends."""
    folder = Path(tempfile.mkdtemp(prefix=prefix))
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
    face = small_face()
    (folder / "face2d").mkdir(exist_ok=True)
    write_face2d(build_face2d(face, 48, 48, supersample=2), folder / "face2d" / "face2d.xml")
    fdp, units = write_fdp(scalable_face(face, [200, 500, 1000]))
    (folder / "face.fdp").write_bytes(fdp)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    (folder / "face.aqos.xml").write_bytes(aqos_to_xml(mesh_aqos(fdp)))
    fba, units = encode_scalable(demo_animation(seconds=1.6, fps=25.0), segment_frames=10)
    (folder / "anim.fba").write_bytes(fba)
    (folder / "anim.gbsd.xml").write_bytes(gbsd_bytes(units))
    (folder / "anim.aqos.xml").write_bytes(aqos_to_xml(compute_aqos(fba)))
    item = package_item(folder / "item.didl.xml", folder / "face.fdp", folder / "anim.fba")
    (folder / "item.didl.xml").write_bytes(item_to_xml(item))
