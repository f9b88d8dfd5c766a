"""The exceptions facecast raises; every one derives from FacecastError."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from facecast.model.fap_sequence import FapSequence


class FacecastError(Exception):
    """Base class of every error facecast raises on purpose."""


class OptionError(FacecastError):
    """A value a caller chose that cannot be taken: ``option`` names the parameter ("fps",
    "loa"), ``value`` is the value as given (None when the reason needs none) and ``reason``
    what is wrong with it. The message is ``OPTION VALUE: REASON``; a command line or a query
    words it in its own terms with :meth:`worded`."""

    def __init__(self, option: str, reason: str, value: str | None = None) -> None:
        self.option = option
        self.reason = reason
        self.value = value
        super().__init__(self.worded(option))

    def worded(self, name: str, separator: str = " ") -> str:
        """The message with the option called ``name`` and joined to its value by
        ``separator``."""
        given = "" if self.value is None else f"{separator}{self.value}"
        return f"{name}{given}: {self.reason}"


class FileLocatedError(FacecastError):
    """An error in a file, located by path and line (or byte offset)."""

    def __init__(
        self,
        message: str,
        path: str | os.PathLike | None = None,
        line: int | None = None,
        offset: int | None = None,
    ) -> None:
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        self.offset = offset
        super().__init__(str(self))

    def where(self) -> str:
        """The location as text: ``PATH:LINE: byte N``, ``line N`` or ``byte N`` without a
        path, or "" when nothing locates the error (no stand-in for a missing path)."""
        parts = []
        if self.path:
            parts.append(self.path + (f":{self.line}" if self.line is not None else ""))
        elif self.line is not None:
            parts.append(f"line {self.line}")
        if self.offset is not None:
            parts.append(f"byte {self.offset}")
        return ": ".join(parts)

    def located(self, path: str | os.PathLike) -> FileLocatedError:
        """This error, placed in ``path`` when it names no file yet (a caller that knows the
        source re-raises it so: ``raise exc.located(path)``); returns itself."""
        if self.path is None:
            self.path = os.fspath(path)
            self.args = (str(self),)
        return self

    def __str__(self) -> str:
        where = self.where()
        return f"{where}: {self.message}" if where else self.message


class FapFormatError(FileLocatedError):
    """A malformed ASCII .fap file."""


class FaceDefinitionError(FileLocatedError):
    """A malformed or invalid face definition (FDP) file or model."""


class BitstreamError(FileLocatedError):
    """A malformed, truncated or unsupported FBA bitstream, located by byte offset.

    ``partial`` holds the frames decoded before the damage (and any recovered after a
    resynchronisation at a later start code) as a FapSequence, or None when no frame could be
    decoded or the error was raised below the frame loop. ``frame`` is the 0-based index of the
    frame being decoded (None outside a frame), ``bit`` the exact bit position, and ``errors``
    every error met when the decoder resynchronised and carried on (this one first).
    ``unsupported`` is True when the stream uses a feature facecast does not decode (BAP data)
    rather than being damaged.
    """

    def __init__(
        self,
        message: str,
        path: str | os.PathLike | None = None,
        line: int | None = None,
        offset: int | None = None,
        *,
        bit: int | None = None,
        frame: int | None = None,
        partial: FapSequence | None = None,
    ) -> None:
        self.bit = bit
        self.frame = frame
        self.partial = partial
        self.errors: list[BitstreamError] = [self]
        self.unsupported = False
        super().__init__(message, path, line, offset)


class OutputError(FileLocatedError):
    """An output file that cannot be written (the target is named, never a temporary file)."""


class FapFormatWarning(UserWarning):
    """A recoverable oddity in a .fap file (for example a header frame count that disagrees)."""


class FeaturePointWarning(UserWarning):
    """A feature point binding that can be used but will not animate well (for example two
    feature points on one vertex: a mouth with no slit)."""
