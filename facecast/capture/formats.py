"""Capture's file formats: marker trajectories as C3D, TRC and CSV."""

from __future__ import annotations

import re

import numpy as np

from facecast.codec.formats import FileFormat, Source

_CSV_AXIS = re.compile(rb"[_.][xX]\s*(?:\([a-z]+\))?\s*[;,\t]\s*\"?[^;,\t]+[_.][yY]")


def _trc(head: bytes) -> bool:
    return head.lstrip(b"\xef\xbb\xbf").startswith(b"PathFileType")


def _c3d(head: bytes) -> bool:
    if len(head) < 4 or head[1] != 0x50 or not 2 <= head[0] <= 15:
        return False
    at = (head[0] - 1) * 512 + 3  # the parameter section's processor type: 84..86
    return len(head) <= at or head[at] in (84, 85, 86)


def _csv(head: bytes) -> bool:
    if b"\x00" in head:
        return False
    for line in head.lstrip(b"\xef\xbb\xbf").splitlines():
        text = line.strip()
        if not text or text.startswith(b"#"):
            continue
        low = text.lower()
        return bool(_CSV_AXIS.search(text)) and (b"frame" in low or b"time" in low)
    return False


def _load_trc(source: Source):
    from facecast.capture.readers import read_trc

    return read_trc(source.data(), source.name)


def _load_csv(source: Source):
    from facecast.capture.readers import read_csv

    return read_csv(source.data(), source.name)


def _load_c3d(source: Source):
    from facecast.capture.readers import read_c3d

    return read_c3d(source.data(), source.name)


def marker_facts(data) -> dict:
    """A marker recording's facts as JSON values."""
    seen = np.isfinite(data.positions).all(axis=2)
    return {"kind": "marker trajectories", "markers": list(data.names),
            "frames": data.n_frames, "fps": data.fps,
            "first_frame": int(data.frame_numbers[0]), "last_frame": int(data.frame_numbers[-1]),
            "seconds": data.n_frames / data.fps,
            "missing_samples": int((~seen).sum()), "samples": int(seen.size)}


def _describer(loader):
    def describe(source: Source) -> dict:
        return marker_facts(loader(source))

    return describe


def marker_text(facts: dict) -> list[str]:
    """A marker recording's facts as lines for people."""
    names = facts["markers"]
    shown = " ".join(names[:12]) + (f" ... ({len(names)} in all)" if len(names) > 12 else "")
    return [f"file:      {facts['file']}", f"kind:      {facts['kind']}",
            f"frames:    {facts['frames']} (frames {facts['first_frame']}..{facts['last_frame']})"
            f" at {facts['fps']:g} fps, {facts['seconds']:.2f} s",
            f"markers:   {len(names)}: {shown}",
            f"missing:   {facts['missing_samples']} of {facts['samples']} samples"]


CAPTURE_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("trc", "TRC marker trajectories", (".trc",), _trc, _load_trc,
               _describer(_load_trc), marker_text),
    FileFormat("c3d", "C3D motion capture", (".c3d",), _c3d, _load_c3d,
               _describer(_load_c3d), marker_text),
    FileFormat("csv-markers", "CSV marker trajectories", (".csv",), _csv, _load_csv,
               _describer(_load_csv), marker_text),
)


#: The marker formats' names in the registry.
MARKER_FORMATS: tuple[str, ...] = tuple(f.name for f in CAPTURE_FORMATS)


def load_markers(source: Source, format_name: str, units: str | None = None):
    """Marker data from a source of one of :data:`MARKER_FORMATS`, ``units`` overriding the
    file's unit."""
    from facecast.capture.readers import read_c3d, read_csv, read_trc

    reader = {"trc": read_trc, "c3d": read_c3d, "csv-markers": read_csv}[format_name]
    return reader(source.data(), source.name, units=units)
