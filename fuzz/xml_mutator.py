"""Structure-aware mutation of XML inputs: libFuzzer's byte mutations mostly break the syntax,
so the readers' deeper checks (counts, references, numbers, nesting) are seldom reached.

``mutate_xml`` parses the input (entities unresolved, no network), applies one to three tree
edits (delete, duplicate, move, swap or rename elements; set, drop or copy attributes; set
text), each drawing values from a list of edge cases and from the numbers of the document
itself, and serialises the tree; input that does not parse, or output over the size bound,
goes to the byte mutator instead. ``crossover_xml`` grafts a subtree of one input into the
other. The runner hands both to atheris for the targets whose ``structure`` is "xml".
"""

from __future__ import annotations

import copy
import random
import re
from collections.abc import Callable

from lxml import etree

ByteMutator = Callable[[bytes, int], bytes]

#: values that readers of numbers, names and lists get wrong
EDGE_VALUES = ("", "0", "-0", "1", "-1", "2", "255", "256", "65535", "65536", "2147483647",
               "2147483648", "-2147483649", "4294967296", "18446744073709551616", "1e309",
               "-1e309", "1e-320", "nan", "NaN", "inf", "-inf", "0x10", "1.5", "-0.5", " 7 ",
               "+3", "1,5", "1 2 3", "a", "#", "..", "../x", "/etc/passwd", "\u202e", "\x7f",
               "9" * 40, "x" * 300, "-" * 2, "true", "false", "null")

_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")

KINDS = ("delete", "duplicate", "repeat", "move", "swap", "rename", "set-attribute",
         "drop-attribute", "copy-attribute", "set-text", "shuffle")


def _parser() -> etree.XMLParser:
    return etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False,
                           load_dtd=False, remove_comments=False)


def _parse(data: bytes) -> etree._ElementTree | None:
    try:
        root = etree.fromstring(data, _parser())
    except (etree.XMLSyntaxError, ValueError):
        return None
    return root.getroottree() if root is not None else None


def _elements(root: etree._Element) -> list[etree._Element]:
    return [e for e in root.iter() if isinstance(e.tag, str)]


class _Seen:
    """The attribute values and texts of a tree's elements, gathered on first use (a tree edit
    that draws no value skips the walk over every element)."""

    def __init__(self, elements: list[etree._Element]) -> None:
        self.elements = elements
        self.values: list[str] | None = None

    def get(self) -> list[str]:
        """The values, in document order (attributes first, then texts)."""
        if self.values is None:
            els = self.elements
            self.values = [v for e in els for v in e.attrib.values()] + \
                [e.text.strip() for e in els if e.text and e.text.strip()]
        return self.values


def _value(rng: random.Random, seen: _Seen | list[str]) -> str:
    """An edge case, or a number of the document nudged or scaled, or a value it holds."""
    pick = rng.random()
    if isinstance(seen, _Seen):
        seen = seen.get()
    if pick < 0.45 or not seen:
        return rng.choice(EDGE_VALUES)
    text = rng.choice(seen)
    numbers = _NUMBER.findall(text)
    if pick < 0.8 and numbers:
        n = float(rng.choice(numbers))
        shifted = rng.choice((n + 1, n - 1, -n, n * 1000, n / 1000, n * 2 ** 31))
        return repr(int(shifted)) if shifted == int(shifted) and abs(shifted) < 1e18 \
            else repr(shifted)
    return text


def _edit(root: etree._Element, kind: str, rng: random.Random) -> bool:
    """Apply one edit of ``kind`` to the tree; False when the tree offers no place for it."""
    elements = _elements(root)
    inner = elements[1:]
    seen = _Seen(elements)  # the document's values, gathered only when a value is drawn
    if kind == "delete" and inner:
        victim = rng.choice(inner)
        victim.getparent().remove(victim)
    elif kind in ("duplicate", "repeat") and inner:
        el = rng.choice(inner)
        for _ in range(1 if kind == "duplicate" else rng.choice((2, 7, 31))):
            el.addnext(copy.deepcopy(el))
    elif kind == "move" and len(inner) > 1:
        el = rng.choice(inner)
        targets = [t for t in elements if t is not el and el not in t.iterancestors()
                   and t is not el.getparent()]
        if not targets:
            return False
        rng.choice(targets).append(el)
    elif kind == "swap":
        parents = [e for e in elements if len(_elements_of(e)) > 1]
        if not parents:
            return False
        parent = rng.choice(parents)
        a, b = rng.sample(_elements_of(parent), 2)
        children = list(parent)
        i, j = children.index(a), children.index(b)
        children[i], children[j] = b, a
        parent[:] = children
    elif kind == "shuffle":
        parents = [e for e in elements if len(_elements_of(e)) > 1]
        if not parents:
            return False
        parent = rng.choice(parents)
        children = _elements_of(parent)
        rng.shuffle(children)
        for child in children:
            parent.append(child)
    elif kind == "rename" and inner:
        tags = sorted({e.tag for e in elements})
        rng.choice(inner).tag = rng.choice(tags + ["x", "{urn:x}x"])
    elif kind == "set-attribute":
        with_attrs = [e for e in elements if e.attrib]
        if not with_attrs:
            return False
        el = rng.choice(with_attrs)
        el.set(rng.choice(list(el.attrib)), _value(rng, seen))
    elif kind == "drop-attribute":
        with_attrs = [e for e in elements if e.attrib]
        if not with_attrs:
            return False
        el = rng.choice(with_attrs)
        del el.attrib[rng.choice(list(el.attrib))]
    elif kind == "copy-attribute":
        names = sorted({(k, v) for e in elements for k, v in e.attrib.items()})
        if not names:
            return False
        name, value = rng.choice(names)
        rng.choice(elements).set(name, value if rng.random() < 0.5 else _value(rng, seen))
    elif kind == "set-text":
        el = rng.choice(elements)
        if len(el) and rng.random() < 0.5:
            return False
        el.text = _value(rng, seen)
    else:
        return False
    return True


def _elements_of(parent: etree._Element) -> list[etree._Element]:
    return [c for c in parent if isinstance(c.tag, str)]


def tree_edit(data: bytes, seed: int, kind: str | None = None) -> bytes | None:
    """The input with one to three tree edits (or the one ``kind``), or None if it is not XML
    or no edit applies."""
    tree = _parse(data)
    if tree is None:
        return None
    rng = random.Random(seed)
    root = tree.getroot()
    done = 0
    for _ in range(1 if kind else rng.choice((1, 1, 2, 3))):
        for _attempt in range(4):
            try:
                applied = _edit(root, kind or rng.choice(KINDS), rng)
            except ValueError:  # a value lxml will not hold (not XML-compatible)
                applied = False
            if applied:
                done += 1
                break
    if not done:
        return None
    head = b'<?xml version="1.0" encoding="UTF-8"?>\n' if data.lstrip().startswith(b"<?xml") \
        else b""
    return head + etree.tostring(root, encoding="UTF-8")


def mutate_xml(data: bytes, max_size: int, seed: int, byte_mutator: ByteMutator) -> bytes:
    """libFuzzer's custom mutator: a tree edit of XML input, else (or one time in five) the
    byte mutator's."""
    if seed % 5 != 0:
        edited = tree_edit(data, seed)
        if edited is not None and len(edited) <= max_size:
            return edited
    return byte_mutator(data, max_size)


def crossover_xml(data1: bytes, data2: bytes, max_size: int, seed: int) -> bytes:
    """libFuzzer's custom crossover: a subtree of the second input grafted into the first
    (the first unchanged if either is not XML or the graft is too large)."""
    a, b = _parse(data1), _parse(data2)
    if a is None or b is None:
        return data1[:max_size]
    rng = random.Random(seed)
    graft = copy.deepcopy(rng.choice(_elements(b.getroot())))
    rng.choice(_elements(a.getroot())).append(graft)
    out = etree.tostring(a.getroot(), encoding="UTF-8")
    return out if len(out) <= max_size else data1[:max_size]
