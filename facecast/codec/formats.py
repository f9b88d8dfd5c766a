"""The file-format registry: for each kind of file, one place that sniffs, loads and describes it.

A :class:`FileFormat` says how to recognise a file from its first bytes (and, failing that, its
name), how to load it and how to describe it. Loaders and describers read a :class:`Source`: a
file on disk or bytes from a stream (standard input), named the way errors should name it. A
describer returns the facts as a dict of JSON values (for scripts) and the format's ``text``
function makes the lines for people from that dict, so that the two never disagree. Each layer
lists the formats it owns (:data:`CODEC_FORMATS` here, ``ADAPTATION_FORMATS`` in
facecast.adaptation.formats, ``PLAYER_FORMATS`` in facecast.player.formats), and a
:class:`FormatRegistry` is an immutable table built from such lists by whoever needs one.
Files facecast only recognises (videos, pictures, web pages) are listed too, so that a wrong
file is called by its real name.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from facecast.codec import describe
from facecast.errors import FacecastError, FileLocatedError

#: How many leading bytes a sniffer sees.
HEAD_BYTES = 8192

#: How a file that came from a stream (standard input) is named in errors and descriptions.
STREAM_NAME = "standard input"

Sniffer = Callable[[bytes], bool]
Loader = Callable[["Source"], Any]
#: The facts about a file: JSON values (str, int, float, bool, None, lists and dicts of them).
Describer = Callable[["Source"], dict[str, Any]]
#: The lines for people, made from a describer's facts.
Texter = Callable[[dict[str, Any]], list[str]]


class WrongFormatError(FacecastError):
    """A file of another kind than the one expected (named by what it really is)."""


class Source:
    """A file to read: a path on disk (read when first needed) or bytes from a stream, with the
    name errors give it and the folder its relative references resolve in."""

    def __init__(self, name: str, path: Path | None = None, data: bytes | None = None,
                 folder: Path | None = None) -> None:
        self.name = name
        self.path = path
        self._data = data
        self.folder = folder if folder is not None else (path.parent if path is not None
                                                         else Path.cwd())

    @classmethod
    def file(cls, path: str | os.PathLike) -> Source:
        """The file at ``path``, named by its path."""
        return cls(os.fspath(path), Path(path))

    @classmethod
    def stream(cls, data: bytes, name: str = STREAM_NAME) -> Source:
        """Bytes read from a stream; references resolve in the current folder."""
        return cls(name, None, bytes(data))

    @classmethod
    def of(cls, file: str | os.PathLike | Source) -> Source:
        """``file`` itself if it is a Source, else the file at that path."""
        return file if isinstance(file, Source) else cls.file(file)

    def head(self, size: int = HEAD_BYTES) -> bytes:
        """The first bytes, with a clear error naming the file when it cannot be read."""
        if self._data is not None:
            return self._data[:size]
        return read_head(self.path, size)

    def data(self) -> bytes:
        """Every byte (read once), with a clear error naming the file when it cannot be read."""
        if self._data is None:
            self.head(0)  # a missing file or a folder is named as such
            try:
                self._data = self.path.read_bytes()
            except OSError as exc:
                raise FacecastError(f"{self.name}: cannot read: {exc.strerror or exc}") from None
        return self._data

    def __repr__(self) -> str:
        return f"Source({self.name!r})"


@dataclass(frozen=True)
class FileFormat:
    """One kind of file: its name, title, file name endings, sniffer, loader, describer (the
    facts, a dict) and text (the facts as lines for people)."""

    name: str
    title: str
    suffixes: tuple[str, ...]
    sniff: Sniffer
    load: Loader | None = None
    describe: Describer | None = None
    text: Texter | None = None
    #: True for files facecast writes and reads; False for those it only recognises.
    native: bool = True

    def matches_name(self, path: str | os.PathLike) -> bool:
        """Whether the file name ends with one of the format's suffixes."""
        name = os.fspath(path).lower()
        return any(name.endswith(s) for s in self.suffixes)


# ---------------------------------------------------------------------------------- sniffing
_XML_PROLOGUE = re.compile(rb"\s*(?:<\?xml[^>]*\?>\s*)?(?:<!--.*?-->\s*|<\?[^>]*\?>\s*)*",
                           re.S)
_ROOT_TAG = re.compile(rb"<([A-Za-z_][\w.\-]*:)?([A-Za-z_][\w.\-]*)")
_XSI_TYPE = re.compile(rb"""xsi:type\s*=\s*["'](?:[\w.\-]+:)?([\w.\-]+)["']""")
_FAP_VERSION = re.compile(rb"\d+(?:\.\d+)*")
_FAP_RATE = re.compile(rb"[0-9.]+")


def xml_root(head: bytes) -> str | None:
    """The local name of the root element of an XML document's first bytes, if it is XML."""
    body = head[3:] if head.startswith(b"\xef\xbb\xbf") else head
    match = _XML_PROLOGUE.match(body)
    rest = body[match.end():] if match else body
    if rest.startswith(b"<!DOCTYPE"):
        rest = rest[rest.find(b">") + 1:].lstrip()
    tag = _ROOT_TAG.match(rest)
    return tag.group(2).decode("ascii") if tag else None


def xsi_types(head: bytes) -> list[str]:
    """The xsi:type values (without prefix) among an XML document's first bytes."""
    return [m.decode("ascii") for m in _XSI_TYPE.findall(head)]


def dia_description(head: bytes, xsi_type: str) -> bool:
    """An MPEG-21 DIA document whose first description has the given xsi:type."""
    if xml_root(head) != "DIA":
        return False
    types = xsi_types(head)
    return bool(types) and types[0] == xsi_type


def looks_like_fap(head: bytes) -> bool:
    """An ASCII .fap file: text whose first line that is not a comment is a FAP header."""
    if b"\x00" in head:
        return False
    for line in head.splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith(b"#"):
            continue
        body = stripped[3:] if stripped.startswith(b"\xef\xbb\xbf") else stripped
        words = body.split()  # VERSION NAME... FPS NFRAMES, read in linear time
        return (len(words) >= 4 and bool(_FAP_VERSION.fullmatch(words[0]))
                and bool(_FAP_RATE.fullmatch(words[-2])) and words[-1].isdigit())
    return False


FBA_STARTS = (b"\x00\x00\x01\xba", b"\x00\x00\x01\x01", b"\x00\x00\x01\xb2FCS")


def _fba(head: bytes) -> bool:
    return head.startswith(FBA_STARTS)


def _face_definition(head: bytes) -> bool:
    return xml_root(head) == "FaceDefinition"


def _gbsd(head: bytes) -> bool:
    return dia_description(head, "gBSDType")


def _mesh(head: bytes) -> bool:
    if head.startswith((b"glTF", b"ply\n", b"ply\r\n")):
        return True
    text = head.lstrip()
    return text.startswith(b"{") and b'"asset"' in head


def _never(head: bytes) -> bool:
    return False


def _mp4(head: bytes) -> bool:
    return head[4:8] == b"ftyp"


def _webm(head: bytes) -> bool:
    return head.startswith(b"\x1a\x45\xdf\xa3")


def _png(head: bytes) -> bool:
    return head.startswith(b"\x89PNG\r\n\x1a\n")


def _jpeg(head: bytes) -> bool:
    return head.startswith(b"\xff\xd8\xff")


def _svg(head: bytes) -> bool:
    return xml_root(head) == "svg"


def _html(head: bytes) -> bool:
    start = head.lstrip()[:64].lower()
    return start.startswith((b"<!doctype html", b"<html"))


def _wav(head: bytes) -> bool:
    return head.startswith(b"RIFF") and head[8:12] == b"WAVE"


# ---------------------------------------------------------------------------------- loaders
def _load_fap(source: Source):
    from facecast.codec.fap_text import parse_fap

    return parse_fap(source.data(), source.name)


def _load_fba(source: Source):
    from facecast.codec.fba import decode_fba

    return decode_fba(source.data(), source.name)


def _load_face(source: Source):
    from facecast.codec.face_xml import face_from_xml

    return face_from_xml(source.data(), source.name, base_dir=source.folder)


def _fdp(head: bytes) -> bool:
    from facecast.codec.fdp.layout import MAGIC

    return head.startswith(MAGIC)


def _load_fdp(source: Source):
    from facecast.codec.fdp import decode_fdp

    return decode_fdp(source.data(), source.name)


def _describe_fdp(source: Source):
    from facecast.codec.fdp.describe import describe_fdp

    return describe_fdp(source)


def _fdp_text(facts):
    from facecast.codec.fdp.describe import fdp_text

    return fdp_text(facts)


def _ttx(head: bytes) -> bool:
    from facecast.codec.ttx import is_ttx

    return is_ttx(head)


def _load_ttx(source: Source):
    from facecast.codec.ttx import compile_ttx

    return compile_ttx(source.data(), source.name)


def _describe_ttx(source: Source):
    from facecast.codec.ttx import describe_ttx

    return describe_ttx(source)


def _ttx_text(facts):
    from facecast.codec.ttx import ttx_text

    return ttx_text(facts)


def _load_gbsd(source: Source):
    from facecast.xml_safety import parse_xml_bytes

    return parse_xml_bytes(source.data(), source.name, what="gBSD")


CODEC_FORMATS: tuple[FileFormat, ...] = (
    FileFormat("fba", "MPEG-4 FAP bitstream (FBA)", (".fba",), _fba, _load_fba,
               describe.describe_fba, describe.fba_text),
    FileFormat("fap", "ASCII FAP animation", (".fap",), looks_like_fap, _load_fap,
               describe.describe_fap, describe.fap_text),
    FileFormat("face", "face definition (FDP)", (".xml",), _face_definition, _load_face,
               describe.describe_face, describe.face_text),
    FileFormat("fdp", "scalable face definition stream", (".fdp",), _fdp, _load_fdp,
               _describe_fdp, _fdp_text),
    FileFormat("ttx", "TTX dump (XML of a .fdp or .fba stream)", (".ttx",), _ttx, _load_ttx,
               _describe_ttx, _ttx_text),
    FileFormat("gbsd", "MPEG-21 gBSD (bitstream syntax description)", (".gbsd.xml",), _gbsd,
               _load_gbsd, describe.describe_gbsd, describe.gbsd_text),
    FileFormat("mesh", "mesh file", (".obj", ".ply", ".gltf", ".glb", ".stl", ".off"), _mesh,
               describe.load_mesh_source, describe.describe_mesh, describe.mesh_text),
    FileFormat("mp4", "MP4 video", (".mp4", ".m4v", ".mov"), _mp4, native=False),
    FileFormat("webm", "WebM video", (".webm",), _webm, native=False),
    FileFormat("png", "PNG picture", (".png",), _png, native=False),
    FileFormat("jpeg", "JPEG picture", (".jpg", ".jpeg"), _jpeg, native=False),
    FileFormat("svg", "SVG picture", (".svg",), _svg, native=False),
    FileFormat("html", "web page (HTML)", (".html", ".htm"), _html, native=False),
    FileFormat("wav", "WAV sound", (".wav",), _wav, native=False),
)


# ---------------------------------------------------------------------------------- registry
def read_head(path: str | os.PathLike, size: int = HEAD_BYTES) -> bytes:
    """The first bytes of a file, with a clear error naming it when it cannot be read."""
    try:
        with open(path, "rb") as handle:
            return handle.read(size)
    except IsADirectoryError:
        raise FacecastError(f"{os.fspath(path)}: is a folder, not a file") from None
    except FileNotFoundError:
        raise FacecastError(f"{os.fspath(path)}: no such file") from None
    except OSError as exc:
        raise FacecastError(f"{os.fspath(path)}: cannot read: {exc.strerror or exc}") from None


class FormatRegistry:
    """An immutable table of file formats that identifies, loads and describes files."""

    def __init__(self, formats: Iterable[FileFormat]) -> None:
        self.formats: tuple[FileFormat, ...] = tuple(formats)
        names = [f.name for f in self.formats]
        if len(set(names)) != len(names):
            raise ValueError(f"format names must be unique: {names}")
        self._by_name = {f.name: f for f in self.formats}

    def __getitem__(self, name: str) -> FileFormat:
        return self._by_name[name]

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def identify_bytes(self, head: bytes, name: str | os.PathLike = "") -> FileFormat | None:
        """The format of a file from its first bytes, else from its name; None if unknown."""
        for fmt in self.formats:
            if fmt.sniff(head):
                return fmt
        # longest suffix first, so that .gbsd.xml wins over .xml
        by_suffix = sorted(((s, f) for f in self.formats for s in f.suffixes),
                           key=lambda sf: -len(sf[0]))
        lowered = os.fspath(name).lower()
        for suffix, fmt in by_suffix:
            if lowered.endswith(suffix):
                return fmt
        return None

    def identify(self, file: str | os.PathLike | Source) -> FileFormat | None:
        """The format of a file on disk (or a Source); None if unknown."""
        source = Source.of(file)
        return self.identify_bytes(source.head(), source.path or "")

    def expect(self, file: str | os.PathLike | Source, *names: str, reader: str | None = None,
               hint: dict[str, str] | None = None) -> FileFormat:
        """The file's format if it is one of ``names``, else a WrongFormatError naming it.

        ``reader`` words what refuses the file ("encode"); ``hint`` maps a found format to a
        suggestion ("decode" for an .fba given to encode).
        """
        source = Source.of(file)
        found = self.identify(source)
        if found is not None and found.name in names:
            return found
        wanted = " or ".join(self._wanted(n) for n in names)
        who = f"{reader} reads {wanted}" if reader else f"expected {wanted}"
        if found is None:
            what = "is empty" if not source.head(1) else "not a file facecast knows"
            raise WrongFormatError(f"{source.name}: {what}; {who}")
        advice = f" (did you mean {hint[found.name]}?)" if hint and found.name in hint else ""
        raise WrongFormatError(f"{source.name} is {article(found.title)}; {who}{advice}")

    def load(self, file: str | os.PathLike | Source, *names: str, reader: str | None = None,
             hint: dict[str, str] | None = None) -> Any:
        """Load a file of one of the given formats (any loadable one if none is given)."""
        source = Source.of(file)
        names = names or tuple(f.name for f in self.formats if f.load is not None)
        fmt = self.expect(source, *names, reader=reader, hint=hint)
        if fmt.load is None:
            raise WrongFormatError(f"{source.name}: facecast cannot read {fmt.title} files")
        try:
            return fmt.load(source)
        except FileLocatedError as exc:  # an error below the reader is still in this file
            raise exc.located(source.name) from None

    def describe(self, file: str | os.PathLike | Source, reader: str = "facecast"
                 ) -> tuple[FileFormat, dict[str, Any]]:
        """The format of a file and its facts (``file``, ``format``, then the describer's);
        a WrongFormatError naming what the file is when no describer knows it (``reader``
        words who describes)."""
        source = Source.of(file)
        fmt = self.identify(source)
        kinds = ", ".join(f.title for f in self.formats if f.describe is not None)
        if fmt is None:
            what = "is empty" if not source.head(1) else "not a file facecast knows"
            raise WrongFormatError(f"{source.name}: {what} ({reader} describes {kinds})")
        if fmt.describe is None:
            raise WrongFormatError(f"{source.name} is {article(fmt.title)}, which facecast does "
                                   f"not read ({reader} describes {kinds})")
        return fmt, {"file": source.name, "format": fmt.name, **fmt.describe(source)}

    def lines(self, facts: dict[str, Any]) -> list[str]:
        """The lines for people of a file's facts (as :meth:`describe` gives them)."""
        return self[facts["format"]].text(facts)

    def _wanted(self, name: str) -> str:
        fmt = self._by_name.get(name)
        if fmt is None:
            return name
        return f"{fmt.title} ({', '.join(fmt.suffixes)})"


def article(title: str) -> str:
    """A format's title with its indefinite article ("an MPEG-4 ...", "a face ...")."""
    return ("an " if title[:1].lower() in "aeiou" or title.startswith(("MPEG", "FBA", "SVG",
                                                                       "MP4", "HTML"))
            else "a ") + title
