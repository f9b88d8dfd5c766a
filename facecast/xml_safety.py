"""Hardened parsing of untrusted XML and XSD validation, reporting errors by file and line."""

from __future__ import annotations

import os
import re
import threading
from importlib import resources

import numpy as np
from lxml import etree

from facecast.errors import FileLocatedError

__all__ = ["error_summary", "hardened_parser", "load_schema", "parse_xml_bytes", "schema_errors",
           "validate", "xml_number", "xml_numbers"]

_NAMESPACE_IN_MESSAGE = re.compile(r"\{[^{}]*\}")
_MAX_REPORTED_ERRORS = 5
_DOCTYPE_REFUSED = "a DOCTYPE declaration is not allowed (no DTDs, no entities)"


def hardened_parser() -> etree.XMLParser:
    """A new XMLParser that loads no DTD, resolves no entities and never touches the network."""
    return etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                           dtd_validation=False, huge_tree=False, remove_comments=False,
                           remove_pis=False, strip_cdata=True)


def _clean(message: str) -> str:
    """An lxml/libxml2 message without namespace URIs in braces."""
    return _NAMESPACE_IN_MESSAGE.sub("", message).strip()


def parse_xml_bytes(
    data: bytes,
    path: str | os.PathLike | None = None,
    error_cls: type[FileLocatedError] = FileLocatedError,
    what: str = "XML document",
) -> etree._ElementTree:
    """Parse untrusted XML bytes; reject syntax errors and any DOCTYPE with ``error_cls``."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise error_cls(f"expected the bytes of {what}, got {type(data).__name__}", path)
    data = bytes(data)
    if not data.strip():
        raise error_cls(f"the file is empty; expected {what}", path, 1)
    parser = hardened_parser()
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        if (doctype_line := _doctype_line(data)) is not None:
            # entity tricks (billion laughs, external entities) fail inside libxml2: name the
            # real cause, the DOCTYPE, which is refused whatever it declares
            raise error_cls(_DOCTYPE_REFUSED, path, doctype_line) from None
        line = exc.lineno if exc.lineno else None
        message = _clean(exc.msg or str(exc))
        raise error_cls(f"not well-formed XML ({message}); expected {what}", path,
                        line) from None
    except (etree.LxmlError, ValueError) as exc:
        raise error_cls(f"cannot parse XML ({_clean(str(exc))}); expected {what}",
                        path) from None
    if root is None:
        raise error_cls(f"no root element; expected {what}", path, 1)
    tree = root.getroottree()
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:
        raise error_cls(_DOCTYPE_REFUSED, path, _doctype_line(data))
    return tree


def _doctype_line(data: bytes) -> int | None:
    """Line of a DOCTYPE declaration in the raw bytes (UTF-8 or UTF-16), or None."""
    for encoding in ("utf-8", "utf-16-le", "utf-16-be"):
        marker = "<!DOCTYPE".encode(encoding)
        pos = data.find(marker)
        if pos >= 0:
            return data.count("\n".encode(encoding), 0, pos) + 1
    return None


class _ThreadSchemas(threading.local):
    """The XSDs compiled so far in a thread (an lxml schema keeps the error log of its last
    validation, so it is never shared between threads)."""

    def __init__(self) -> None:
        self.compiled: dict[tuple[str, str], etree.XMLSchema] = {}


_SCHEMAS = _ThreadSchemas()


def load_schema(package: str, resource: str) -> etree.XMLSchema:
    """The compiled XSD shipped as package data (compiled once per thread)."""
    key = (package, resource)
    found = _SCHEMAS.compiled.get(key)
    if found is None:
        found = _SCHEMAS.compiled[key] = _compile_schema(package, resource)
    return found


def _compile_schema(package: str, resource: str) -> etree.XMLSchema:
    """Compile an XSD shipped as package data (a new object)."""
    item = resources.files(package).joinpath(resource)
    with resources.as_file(item) as file:
        # The file's own location is the base URL, so xs:import of sibling XSDs resolves.
        doc = etree.fromstring(file.read_bytes(), hardened_parser(), base_url=file.as_uri())
        return etree.XMLSchema(doc)


def schema_errors(schema: etree.XMLSchema, tree: etree._ElementTree | etree._Element
                  ) -> list[tuple[int | None, str]]:
    """The schema violations of a tree as (line, message), empty when it is valid."""
    if schema.validate(tree):
        return []
    return [(err.line or None, _clean(err.message)) for err in schema.error_log]


def validate(
    schema: etree.XMLSchema,
    tree: etree._ElementTree | etree._Element,
    path: str | os.PathLike | None = None,
    error_cls: type[FileLocatedError] = FileLocatedError,
    what: str = "the schema",
) -> None:
    """Raise ``error_cls`` at the first schema violation's line, listing the first few."""
    errors = schema_errors(schema, tree)
    if not errors:
        return
    raise error_cls(error_summary(errors, f"does not conform to {what}: "), path, errors[0][0])


def error_summary(errors: list[tuple[int | None, str]], prefix: str, hint=lambda m: m) -> str:
    """One message for schema violations: the first after ``prefix``, then a few more by line."""
    message = prefix + hint(errors[0][1])
    more = [f"line {ln}: {hint(msg)}" for ln, msg in errors[1:_MAX_REPORTED_ERRORS]]
    if more:
        message += " (also " + "; ".join(more) + ")"
    if len(errors) > _MAX_REPORTED_ERRORS:
        message += f" and {len(errors) - _MAX_REPORTED_ERRORS} more"
    return message


def xml_numbers(el: etree._Element, name: str | None, path: str | os.PathLike | None = None,
                error_cls: type[FileLocatedError] = FileLocatedError) -> np.ndarray | None:
    """The numbers of an attribute (its element's text when ``name`` is None) as a float64
    array, None when absent; ``error_cls`` at the element's line for a malformed one."""
    text = el.text if name is None else el.get(name)
    if text is None:
        return None
    try:  # (libxml2's schema check lets xs:double's dangling exponent, "1e", through)
        return np.array([float(token) for token in text.split()], np.float64)
    except ValueError:
        where = f"<{etree.QName(el).localname}>" + ("" if name is None else f" {name}=")
        raise error_cls(f"{where}{text.strip()[:40]!r} is not a number", path,
                        el.sourceline) from None


def xml_number(el: etree._Element, name: str | None, path: str | os.PathLike | None = None,
               error_cls: type[FileLocatedError] = FileLocatedError) -> float | None:
    """The one number of an attribute (its element's text when ``name`` is None), None when
    absent; ``error_cls`` at the element's line for a malformed one or a list."""
    values = xml_numbers(el, name, path, error_cls)
    if values is None:
        return None
    if len(values) != 1:
        where = f"<{etree.QName(el).localname}>" + ("" if name is None else f" {name}")
        raise error_cls(f"{where} holds {len(values)} numbers; expected one", path,
                        el.sourceline)
    return float(values[0]) + 0.0  # -0 -> 0.0
