"""The catalogue: the animations (.fap, .fba) and faces (faces/*.xml, faces/*.fdp) of a folder."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from facecast.errors import FacecastError

__all__ = ["ANIMATION_SUFFIXES", "FACE_FOLDER", "FACE_SUFFIXES", "Catalogue", "CatalogueError",
           "Face", "Animation", "scan"]

#: The suffixes of the animations a batch takes (any case).
ANIMATION_SUFFIXES = (".fap", ".fba")
#: The suffixes of the faces it takes: face definitions and scalable face streams.
FACE_SUFFIXES = (".xml", ".fdp")
#: The catalogue's subfolder that holds faces (and nothing else the batch reads).
FACE_FOLDER = "faces"


class CatalogueError(FacecastError):
    """A catalogue that cannot be batched as given (no folder, an output inside it...)."""


@dataclass(frozen=True)
class Face:
    """A face: its file and the key (a name) its outputs are filed under."""

    path: Path   # absolute
    shown: str   # as messages and the manifest name it (relative to the catalogue)
    key: str     # faces/STEM


@dataclass(frozen=True)
class Animation:
    """An animation, the key its outputs are filed under and the face it goes with."""

    path: Path
    shown: str
    key: str            # its path in the catalogue without the suffix (with it on a clash)
    face: Face | None


@dataclass(frozen=True)
class Catalogue:
    """What a scan found, in a stable order."""

    root: Path
    animations: tuple[Animation, ...]
    faces: tuple[Face, ...]


def _files(root: Path, suffixes: tuple[str, ...], skip: Path | None = None) -> list[Path]:
    found = []
    for folder, dirs, names in os.walk(root):
        here = Path(folder)
        dirs[:] = sorted(d for d in dirs if not d.startswith(".")
                         and (skip is None or here / d != skip))
        found += [here / n for n in names
                  if not n.startswith(".") and n.lower().endswith(suffixes)]
    return sorted(found)


def _stem(path: Path) -> str:
    return path.name[: -len(path.suffix)] if path.suffix else path.name


def scan(root: str | os.PathLike, face: str | os.PathLike | None = None) -> Catalogue:
    """The animations and faces under ``root``: every .fap/.fba outside ``faces/``, every
    face in ``faces/`` (face definitions .xml, streams .fdp); an animation goes with the face
    of its stem (faces/STEM.xml or .fdp), else with ``face`` (one face for the rest)."""
    root = Path(root).absolute()
    if not root.is_dir():
        raise CatalogueError(f"{root}: no such folder (the catalogue)")
    face_dir = root / FACE_FOLDER
    faces: dict[str, Face] = {}
    if face_dir.is_dir():
        for path in _files(face_dir, FACE_SUFFIXES):
            if path.parent != face_dir or path.name.lower().endswith((".gbsd.xml",
                                                                       ".aqos.xml")):
                continue
            stem = _stem(path)
            if stem in faces:
                raise CatalogueError(f"{path}: {faces[stem].shown} has the same name; give "
                                     "each face its own")
            faces[stem] = Face(path, path.relative_to(root).as_posix(), f"faces/{stem}")
    shared = None
    if face is not None:
        path = Path(face).absolute()
        if not path.is_file():
            raise CatalogueError(f"{face}: no such file (the face of --face)")
        stem = _stem(path)
        if stem in faces and faces[stem].path != path:
            raise CatalogueError(f"{face}: the catalogue has a face of that name "
                                 f"({faces[stem].shown}); rename one")
        shared = faces.setdefault(stem, Face(path, os.fspath(face), f"faces/{stem}"))
    files = _files(root, ANIMATION_SUFFIXES, skip=face_dir)
    keys = [f.relative_to(root).with_suffix("").as_posix() for f in files]
    clash = {k for k in keys if keys.count(k) > 1}
    animations = []
    for path, key in zip(files, keys, strict=True):
        shown = path.relative_to(root).as_posix()
        animations.append(Animation(path, shown, shown if key in clash else key,
                                    faces.get(_stem(path), shared)))
    return Catalogue(root, tuple(animations), tuple(faces[k] for k in sorted(faces)))
