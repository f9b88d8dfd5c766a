"""The player page's files, read from the package data (facecast/web/static/): the page, its
script and style, and three.js (static/three/, see its README.md).

A request path is taken only when every part is a plain file name (letters, digits, ``.``,
``_``, ``-``; not starting with a dot), so ``..``, absolute paths, backslashes, empty parts
and hidden files are refused before anything is looked up; only the suffixes of CONTENT_TYPES
are served.
"""

from __future__ import annotations

import re
from importlib import resources
from types import MappingProxyType

__all__ = ["CONTENT_TYPES", "PAGE", "static_file"]

#: The suffixes served and their content types.
CONTENT_TYPES = MappingProxyType({
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".md": "text/plain; charset=utf-8",
    ".txt": "text/plain; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
})
#: Files served as plain text whatever their (absent) suffix.
_PLAIN = {"LICENSE"}
#: The page itself, inside static/.
PAGE = "player.html"
_PART = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}")
_MAX_PARTS = 8


def _content_type(name: str) -> str | None:
    if name in _PLAIN:
        return "text/plain; charset=utf-8"
    dot = name.rfind(".")
    return CONTENT_TYPES.get(name[dot:].lower()) if dot > 0 else None


def static_file(path: str) -> tuple[bytes, str] | None:
    """The bytes and content type of static/PATH, or None when PATH is not a served file."""
    parts = path.split("/")
    if not 0 < len(parts) <= _MAX_PARTS or not all(_PART.fullmatch(p) for p in parts):
        return None
    if any(p in (".", "..") for p in parts):
        return None
    kind = _content_type(parts[-1])
    if kind is None:
        return None
    node = resources.files("facecast.web").joinpath("static", *parts)
    try:
        if not node.is_file():
            return None
        return node.read_bytes(), kind
    except OSError:
        return None
