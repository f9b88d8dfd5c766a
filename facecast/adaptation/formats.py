"""The adaptation engine's file formats: a stream's AQoS, usage environments and UCDs."""

from __future__ import annotations

from pathlib import Path

from facecast.codec.formats import FileFormat, dia_description


def _aqos(head: bytes) -> bool:
    return dia_description(head, "AdaptationQoSType")


def _ued(head: bytes) -> bool:
    return dia_description(head, "UsageEnvironmentType")


def _ucd(head: bytes) -> bool:
    return dia_description(head, "UCDType")


def _load_aqos(path: Path):
    from facecast.adaptation.decision import aqos_from_xml

    return aqos_from_xml(path.read_bytes(), path)


def _load_ued(path: Path):
    from facecast.adaptation.context import read_context

    return read_context(path)


def _load_ucd(path: Path):
    from facecast.adaptation.decision import ucd_from_xml

    return ucd_from_xml(path.read_bytes(), path)


ADAPTATION_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("aqos", "MPEG-21 AQoS (adaptation QoS of a stream)", (".aqos.xml",), _aqos,
               _load_aqos),
    FileFormat("ued", "MPEG-21 usage environment (UED)", (".ued.xml",), _ued, _load_ued),
    FileFormat("ucd", "MPEG-21 universal constraints (UCD)", (".ucd.xml",), _ucd, _load_ucd),
)
