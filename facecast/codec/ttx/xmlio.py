"""What the TTX dumps share: the error, integer arrays and float32 values as text, and
reading elements back with their line numbers."""

from __future__ import annotations

import os
import re

import numpy as np
from lxml import etree

from facecast.errors import FileLocatedError

__all__ = ["TTX_VERSION", "TtxError", "Element", "attr_float", "attr_int", "child", "children",
           "f32_text", "fail", "hex_bytes", "holder", "ints_text", "new", "parse_f32",
           "read_floats", "read_hex", "read_ints", "serialise", "where"]

#: The version of the XML layout itself (the root's ``ttx`` attribute).
TTX_VERSION = 1

Element = etree._Element

_HEX = re.compile(r"[0-9a-fA-F\s]*")


class TtxError(FileLocatedError):
    """A .ttx file that does not describe a stream: located by its line."""


def new(parent: Element | None, tag: str, **attrs: object) -> Element:
    """A new element (under ``parent`` when given) with its attributes as text."""
    text = {k.rstrip("_"): str(v) for k, v in attrs.items() if v is not None}
    return etree.Element(tag, text) if parent is None else etree.SubElement(parent, tag, text)


def ints_text(values: np.ndarray, per_line: int = 16) -> str:
    """Integers as whitespace-separated text, ``per_line`` to a line (``serialise`` indents
    the lines)."""
    flat = np.asarray(values).ravel()
    if not flat.size:
        return ""
    words = flat.astype(np.int64).astype(str)
    per = max(int(per_line), 1)
    return "\n".join(" ".join(words[i:i + per]) for i in range(0, len(words), per))


def f32_text(value: float | np.floating) -> str:
    """A float32 as the shortest decimal that reads back to the same bits, else its bits in
    hex (``0x7fc00001``: NaN payloads)."""
    x = np.float32(value)
    text = str(x)
    if np.array([parse_f32(text)], "<f4").view("<u4")[0] == np.array([x], "<f4").view("<u4")[0]:
        return text
    return f"0x{int(np.array([x], '<f4').view('<u4')[0]):08x}"


def parse_f32(text: str) -> np.float32:
    """The float32 a ``f32_text`` word stands for; ValueError when it is none."""
    word = text.strip()
    if word.lower().startswith("0x"):
        bits = int(word, 16)
        if not 0 <= bits < 1 << 32:
            raise ValueError(word)
        return np.array([bits], "<u4").view("<f4")[0]
    return np.float32(float(word))


def hex_bytes(data: bytes) -> str:
    """Bytes as hex, 32 to a line."""
    h = bytes(data).hex()
    return "\n".join(h[i:i + 64] for i in range(0, len(h), 64))


def holder(el: Element, text: str | None, tag: str | None = None) -> Element:
    """A detached element holding ``text`` at ``el``'s line (to read an attribute's words)."""
    h = etree.Element(tag or el.tag)
    h.text = text or ""
    if el.sourceline is not None:
        h.sourceline = el.sourceline
    return h


def where(el: Element) -> str:
    """How an element is named in an error."""
    return f"<{el.tag}>"


def fail(el: Element, path: str | os.PathLike | None, message: str) -> TtxError:
    """A TtxError at an element's line."""
    return TtxError(message, path, el.sourceline)


def attr_int(el: Element, name: str, path, lo: int, hi: int, default: int | None = None
             ) -> int:
    """An integer attribute in lo..hi (a TtxError at the element's line otherwise)."""
    text = el.get(name)
    if text is None:
        if default is not None:
            return default
        raise fail(el, path, f"{where(el)} needs the attribute {name}")
    try:
        v = int(text, 0) if text.strip().lower().startswith("0x") else int(text)
    except ValueError:
        raise fail(el, path, f"{where(el)} {name}={text!r} is not an integer") from None
    if not lo <= v <= hi:
        raise fail(el, path, f"{where(el)} {name}={v} is out of range {lo}..{hi}")
    return v


def attr_float(el: Element, name: str, path) -> np.float32:
    """A float32 attribute."""
    text = el.get(name)
    if text is None:
        raise fail(el, path, f"{where(el)} needs the attribute {name}")
    try:
        return parse_f32(text)
    except (ValueError, OverflowError):
        raise fail(el, path, f"{where(el)} {name}={text!r} is not a float32") from None


def read_ints(el: Element, path, lo: int, hi: int, count: int | None = None,
              what: str | None = None) -> np.ndarray:
    """The whitespace-separated integers of an element's text, each in lo..hi, ``count`` of
    them when given."""
    words = (el.text or "").split()
    what = what or where(el)
    try:
        arr = np.array([int(w) for w in words], dtype=object)
    except ValueError:
        bad = next(w for w in words if not re.fullmatch(r"[+-]?\d+", w))
        raise fail(el, path, f"{what}: {bad!r} is not an integer") from None
    if count is not None and len(arr) != count:
        raise fail(el, path, f"{what} holds {len(arr)} numbers; the counts say {count}")
    if len(arr):
        low, top = min(arr), max(arr)
        if low < lo or top > hi:
            bad = low if low < lo else top
            raise fail(el, path, f"{what}: the code {bad} is out of range {lo}..{hi}")
    return np.array(arr.astype(np.int64) if len(arr) else np.zeros(0, np.int64))


def read_floats(el: Element, path, count: int | None = None, what: str | None = None
                ) -> np.ndarray:
    """The float32 words of an element's text (``count`` of them when given)."""
    words = (el.text or "").split()
    what = what or where(el)
    if count is not None and len(words) != count:
        raise fail(el, path, f"{what} holds {len(words)} numbers; expected {count}")
    out = np.zeros(len(words), "<f4")
    for i, w in enumerate(words):
        try:
            out[i] = parse_f32(w)
        except (ValueError, OverflowError):
            raise fail(el, path, f"{what}: {w!r} is not a float32") from None
    return out


def read_hex(el: Element, path, what: str | None = None) -> bytes:
    """The bytes of an element's hex text."""
    text = el.text or ""
    if not _HEX.fullmatch(text):
        raise fail(el, path, f"{what or where(el)}: expected hexadecimal digits")
    digits = "".join(text.split())
    if len(digits) % 2:
        raise fail(el, path, f"{what or where(el)}: an odd number of hexadecimal digits")
    return bytes.fromhex(digits)


def children(el: Element, path, *tags: str) -> list[Element]:
    """The element children of ``el``; a TtxError on any whose tag is not one of ``tags``."""
    out = []
    for c in el:
        if not isinstance(c.tag, str):
            continue  # comments and processing instructions
        if c.tag not in tags:
            allowed = ", ".join(f"<{t}>" for t in tags) or "nothing"
            raise fail(c, path, f"unexpected element <{c.tag}> in {where(el)} (expected "
                       f"{allowed})")
        out.append(c)
    return out


def child(el: Element, path, tag: str, optional: bool = False) -> Element | None:
    """The one child ``tag`` of ``el`` (None when optional and absent)."""
    found = [c for c in el if isinstance(c.tag, str) and c.tag == tag]
    if len(found) > 1:
        raise fail(found[1], path, f"a second <{tag}> in {where(el)}")
    if not found:
        if optional:
            return None
        raise fail(el, path, f"{where(el)} needs a <{tag}> element")
    return found[0]


def serialise(root: Element) -> bytes:
    """The document's bytes (UTF-8, indented, one final newline); a leaf's text of several
    lines is indented one step below its element."""
    etree.indent(root, space="  ")
    for el in root.iter():
        text = el.text
        if isinstance(el.tag, str) and len(el) == 0 and text and "\n" in text:
            depth = sum(1 for _ in el.iterancestors())
            pad = "  " * (depth + 1)
            rows = [row.strip() for row in text.split("\n") if row.strip()]
            el.text = "".join(f"\n{pad}{row}" for row in rows) + "\n" + "  " * depth
    return (b'<?xml version="1.0" encoding="UTF-8"?>\n'
            + etree.tostring(root, encoding="UTF-8", pretty_print=True))
