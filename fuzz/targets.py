"""The fuzz targets: each a function taking bytes that feeds one facecast reader.

A target's ``prepare()`` imports facecast (so the harness imports it while atheris instruments
it) and returns the function called with every input. Only ``errors`` (FacecastError for every
reader: its documented error type) may escape the function; every other exception is a crash.
A call slower than ``limit`` seconds is a finding, and so is the process passing the memory
bound (libFuzzer's -rss_limit_mb, see fuzz/__main__.py).
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fuzz.support import data_setup, scratch_dir

Harness = Callable[[bytes], object]

#: the folder of the real files from other toolkits (read in place, never copied)
SHARED_DATA = Path(os.environ.get("FACECAST_SHARED_DATA",
                                  Path(__file__).resolve().parents[1].parent / "shared" / "data"))


@dataclass(frozen=True)
class Target:
    """One harness: what it feeds, its per-call time limit (s) and its real-file seed folders
    (relative to the shared data folder)."""

    name: str
    what: str
    prepare: Callable[[], Harness]
    limit: float = 2.0
    shared: tuple[str, ...] = ()
    max_len: int = 0  # 0: libFuzzer's default (the largest seed)
    instrument: tuple[str, ...] = ("facecast",)  # packages whose coverage guides the fuzzer
    errors: tuple[type[BaseException], ...] = field(default=())
    # "xml": tree mutations as well (fuzz/xml_mutator.py). Not for the face definitions: their
    # seeds are 160-220 kB, which the tree edits parse and write at 15 calls/s against 85-95 for
    # byte mutations, and 20 s runs reached fewer features (docs/reliability.md)
    structure: str = "bytes"

    def seed_dirs(self) -> list[Path]:
        """The shared-data folders of this target that exist here."""
        return [SHARED_DATA / s for s in self.shared if (SHARED_DATA / s).is_dir()]


def _fba() -> Harness:
    from facecast.codec.fba import decode_fba, describe_fba

    def run(data: bytes) -> None:
        describe_fba(data, "fuzz.fba")
        decode_fba(data, "fuzz.fba")
    return run


def _fba_scalable() -> Harness:
    from facecast.codec.fba import decode_scalable, scalable_layers, scalable_units

    def run(data: bytes) -> None:
        scalable_units(data, "fuzz.fba")
        scalable_layers(data)
        decode_scalable(data, "fuzz.fba")
    return run


def _fap() -> Harness:
    from facecast.codec.fap_text import parse_fap

    return lambda data: parse_fap(data, "fuzz.fap")


def _face_xml() -> Harness:
    from facecast.codec.face_xml import face_from_xml

    base = scratch_dir()
    return lambda data: face_from_xml(data, base / "face.xml")


def _face2d_xml() -> Harness:
    from facecast.player.face2d_io import face2d_from_xml

    base = data_setup().face2d_dir
    return lambda data: face2d_from_xml(data, base / "fuzz.xml")


def _fdp() -> Harness:
    from facecast.codec.fdp import decode_fdp, fdp_outline

    def run(data: bytes) -> None:
        fdp_outline(data, "fuzz.fdp")
        decode_fdp(data, "fuzz.fdp")
    return run


def _didl() -> Harness:
    from facecast.adaptation.didl import item_from_xml

    base = data_setup().folder
    return lambda data: item_from_xml(data, base / "fuzz.didl.xml")


def _gbsdtobin() -> Harness:
    from facecast.adaptation.gbsdtobin import gbsd_to_bin, resolve_addresses

    s = data_setup()
    stream = s.fba + s.fdp  # a small valid stream every seed gBSD addresses (or its prefix)

    def run(data: bytes) -> None:
        resolve_addresses(data, path="fuzz.gbsd.xml")
        gbsd_to_bin(data, stream, path="fuzz.gbsd.xml")
    return run


def _ued() -> Harness:
    from facecast.adaptation.context import context_from_xml

    return lambda data: context_from_xml(data, "fuzz.xml")


def _aqos() -> Harness:
    from facecast.adaptation.decision import aqos_from_xml

    return lambda data: aqos_from_xml(data, "fuzz.aqos.xml")


def _ucd() -> Harness:
    from facecast.adaptation.decision import ucd_from_xml

    return lambda data: ucd_from_xml(data, "fuzz.ucd.xml")


def _mesh(suffix: str) -> Callable[[], Harness]:
    def prepare() -> Harness:
        import trimesh  # noqa: F401 - imported here so that it is instrumented too

        from facecast.codec.mesh_files import load_meshes

        path = scratch_dir(ram=True) / f"fuzz{suffix}"  # written on every call

        def run(data: bytes) -> None:
            path.write_bytes(data)
            load_meshes(path)
        return run
    return prepare


def _feature_points() -> Harness:
    import warnings

    from facecast.codec.feature_point_file import read_feature_points

    path = scratch_dir(ram=True) / "points.txt"  # written on every call

    def run(data: bytes) -> None:
        path.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            read_feature_points(path, meshes={"skin": 500, "eyes": 40})
    return run


def _markers(reader: str) -> Callable[[], Harness]:
    def prepare() -> Harness:
        from facecast.capture import readers

        read = getattr(readers, reader)
        return lambda data: read(data, "fuzz")
    return prepare


def _sealed(crc16: Callable[[bytes], int], line: bytes) -> bytes:
    """A line with its checksum, so that mutations reach the fields (a line starting with '!'
    is kept as it is, without the '!')."""
    if line.startswith(b"!"):
        return line[1:]
    return b"$" + line + b"*" + f"{crc16(line):04X}".encode("ascii")


def _serial_line() -> Harness:
    from facecast.capture.serial.protocol import crc16, parse_line

    return lambda data: parse_line(_sealed(crc16, data))


class _OnePort:
    """A port that delivers the input once, then fails (the reader then ends)."""

    def __init__(self, data: bytes) -> None:
        self.stream = io.BytesIO(data)
        self.timeout = 0
        self.port = "fuzz"

    @property
    def in_waiting(self) -> int:
        return 4096

    def read(self, n: int) -> bytes:
        chunk = self.stream.read(n)
        if not chunk:
            raise OSError("end of the fuzz input")
        return chunk


def _serial_stream() -> Harness:
    from facecast.capture.serial.protocol import crc16
    from facecast.capture.serial.reader import SerialReader

    def run(data: bytes) -> None:
        data = b"\n".join(_sealed(crc16, line) for line in data.split(b"\n"))
        reader = SerialReader(_OnePort(data), retry_seconds=0)
        for _ in reader.frames(seconds=5.0):
            pass
        reader.stats.summary()
    return run


def _bridge(module: str, parser: str, name: str) -> Callable[[], Harness]:
    def prepare() -> Harness:
        import importlib

        parse = getattr(importlib.import_module(f"facecast.interop.{module}"), parser)
        return lambda data: parse(data, name)
    return prepare


TARGETS: dict[str, Target] = {t.name: t for t in (
    # max_len 2,048: the shared fba/ folder holds the streams' expected .fap text too (up to
    # 34 kB, which made libFuzzer's default bound 34 kB), while 2 kB hold the headers and at
    # least two intra periods of every stream seed (the real ones run 30-50 bytes a frame, at
    # most 25 frames an intra period, with plane start codes in one of them)
    Target("fba-arithmetic", "FBA decoder, predictive/arithmetic coding (decode_fba, "
           "describe_fba)", _fba, 2.0, ("fba",), max_len=2048),
    Target("fba-dct", "FBA decoder, DCT coding (decode_fba, describe_fba)", _fba, 2.0),
    Target("fba-scalable", "FBA scalable layout (scalable_units, decode_scalable)",
           _fba_scalable, 2.0),
    Target("fap", ".fap text (parse_fap)", _fap, 2.0, ("fap/xface", "fba")),
    # the face seeds are of the tiny face (8 and 11 kB, every part of the format); max_len 16 kB
    # leaves room to repeat a mesh or a table
    Target("face-xml", "face definition XML (face_from_xml)", _face_xml, 3.0, max_len=16384),
    Target("face2d-xml", "2D face XML (face2d_from_xml)", _face2d_xml, 3.0, max_len=16384),
    Target("fdp", ".fdp stream (fdp_outline, decode_fdp)", _fdp, 2.0),
    Target("didl", "Digital Item (item_from_xml)", _didl, 2.0, structure="xml"),
    Target("gbsdtobin", "gBSD and gBSDtoBin (resolve_addresses, gbsd_to_bin)", _gbsdtobin, 2.0,
           structure="xml"),
    Target("ued", "usage environment (context_from_xml)", _ued, 2.0, structure="xml"),
    Target("aqos", "AQoS (aqos_from_xml)", _aqos, 2.0, structure="xml"),
    Target("ucd", "UCD (ucd_from_xml)", _ucd, 2.0, structure="xml"),
    Target("mesh-obj", "mesh file, OBJ (load_meshes, trimesh)", _mesh(".obj"), 3.0,
           instrument=("facecast", "trimesh")),
    Target("mesh-ply", "mesh file, PLY (load_meshes, trimesh)", _mesh(".ply"), 3.0,
           instrument=("facecast", "trimesh")),
    Target("mesh-glb", "mesh file, glTF binary (load_meshes, trimesh)", _mesh(".glb"), 3.0,
           instrument=("facecast", "trimesh")),
    Target("feature-points", "feature point file, text or JSON (read_feature_points)",
           _feature_points, 2.0),
    Target("trc", "capture reader, TRC (read_trc)", _markers("read_trc"), 2.0),
    Target("csv", "capture reader, CSV (read_csv)", _markers("read_csv"), 2.0),
    Target("c3d", "capture reader, C3D (read_c3d, ezc3d)", _markers("read_c3d"), 2.0),
    Target("serial-line", "serial line parser (parse_line; the harness adds the checksum "
           "unless the input starts with '!')", _serial_line, 1.0),
    Target("serial-stream", "serial reader on a port delivering the input, lines sealed as "
           "serial-line's (SerialReader)",
           _serial_stream, 2.0),
    Target("livelink", "Live Link Face CSV (parse_livelink)",
           _bridge("livelink", "parse_livelink", "fuzz.csv"), 2.0),
    Target("mediapipe", "MediaPipe blendshapes, JSON or CSV (parse_mediapipe)",
           _bridge("mediapipe", "parse_mediapipe", "fuzz.json"), 2.0),
    Target("openface", "OpenFace FeatureExtraction CSV (parse_openface)",
           _bridge("openface", "parse_openface", "fuzz.csv"), 2.0),
)}


def errors_of(target: Target) -> tuple[type[BaseException], ...]:
    """The exception types a target's function may raise (FacecastError by default)."""
    if target.errors:
        return target.errors
    from facecast.errors import FacecastError

    return (FacecastError,)
