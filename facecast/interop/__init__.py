"""Bridges to the face tools people use today: ARKit blendshapes (Live Link Face, MediaPipe),
OpenFace action units, glTF; readers and writers of their files.

``import_formats``/``detect_format``/``read_foreign`` are what ``facecast import`` uses; the
modules hold the rest (``arkit``: names, the mapping table and both directions; ``livelink``,
``mediapipe``, ``openface``: the files)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from facecast.model.fap_sequence import FapSequence

__all__ = ["EXPORT_FORMATS", "IMPORT_FORMATS", "detect_format", "read_foreign"]

#: The formats ``facecast import`` reads and ``facecast export`` writes.
IMPORT_FORMATS: tuple[str, ...] = ("livelink", "mediapipe", "openface")
EXPORT_FORMATS: tuple[str, ...] = ("livelink", "arkit")


def detect_format(head: bytes) -> str | None:
    """Which of ``IMPORT_FORMATS`` a file's first bytes look like, or None."""
    from facecast.interop.livelink import looks_like_livelink
    from facecast.interop.mediapipe import looks_like_mediapipe_json
    from facecast.interop.openface import looks_like_openface

    if looks_like_livelink(head):
        return "livelink"
    if looks_like_openface(head):
        return "openface"
    if looks_like_mediapipe_json(head):
        return "mediapipe"
    from facecast.interop.arkit import canonical_name

    first = head.lstrip(b"\xef\xbb\xbf").split(b"\n", 1)[0].decode("utf-8", "replace")
    names = [n.strip() for n in first.split(",")]
    if sum(canonical_name(n) is not None for n in names) >= 3:
        return "mediapipe"
    return None


def read_foreign(data: bytes, path: str | os.PathLike, fmt: str) -> FapSequence:
    """The animation in another tool's file, as FAPs (``fmt`` one of ``IMPORT_FORMATS``)."""
    if fmt == "livelink":
        from facecast.interop.livelink import parse_livelink

        return parse_livelink(data, path).to_sequence()
    if fmt == "mediapipe":
        from facecast.interop.mediapipe import parse_mediapipe

        return parse_mediapipe(data, path).to_sequence()
    if fmt == "openface":
        from facecast.interop.openface import parse_openface

        return parse_openface(data, path)
    raise ValueError(f"unknown format {fmt!r} (expected one of {IMPORT_FORMATS})")

