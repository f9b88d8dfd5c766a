"""Running adaptation stylesheets (XSLT 1.0, libxslt through lxml) with the hardened settings.

Stylesheets come from the package (facecast/schemas/xslt/) unless the caller passes a file
explicitly. Either way they run with ``XSLTAccessControl.DENY_ALL`` (no ``document()`` reads,
no ``exsl:document`` writes, no network), are parsed by the hardened parser (no DOCTYPE, no
entities) with a resolver that refuses every external resource, and a stylesheet holding
``xsl:include``, ``xsl:import`` or a ``document()`` call is refused before it is compiled.
Parameters are passed as string literals (``XSLT.strparam``), never as XPath text.
"""

from __future__ import annotations

import os
import re
from functools import cache
from importlib import resources
from pathlib import Path

from lxml import etree

from facecast.errors import FileLocatedError
from facecast.xml_safety import parse_xml_bytes

XSL_NS = "http://www.w3.org/1999/XSL/Transform"
_DOCUMENT_CALL = re.compile(r"(^|[^\w.-])document\s*\(")
_PARAM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,63}$")


class StylesheetError(FileLocatedError):
    """A stylesheet that is refused, does not compile, or fails while it runs."""


class _Refuse(etree.Resolver):
    def resolve(self, system_url, public_id, context):  # noqa: D102
        raise StylesheetError(f"the stylesheet asks for an external resource ({system_url})")


def _check(doc: etree._ElementTree, path) -> None:
    for el in doc.iter():
        if not isinstance(el.tag, str):
            continue
        if el.tag in (f"{{{XSL_NS}}}include", f"{{{XSL_NS}}}import"):
            raise StylesheetError(f"xsl:{etree.QName(el).localname} is not allowed in an "
                                  "adaptation stylesheet", path, el.sourceline)
        texts = list(el.attrib.values()) + ([el.text] if el.text else [])
        if any(_DOCUMENT_CALL.search(t) for t in texts if t):
            raise StylesheetError("document() is not allowed in an adaptation stylesheet",
                                  path, el.sourceline)


def compile_stylesheet(data: bytes, path: str | os.PathLike | None = None) -> etree.XSLT:
    """Compile stylesheet bytes after the safety checks."""
    tree = parse_xml_bytes(data, path, StylesheetError, "an XSLT stylesheet")
    root = tree.getroot()
    if root.tag not in (f"{{{XSL_NS}}}stylesheet", f"{{{XSL_NS}}}transform"):
        raise StylesheetError("not an XSLT stylesheet (the root must be xsl:stylesheet)", path,
                              root.sourceline)
    _check(tree, path)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    parser.resolvers.add(_Refuse())
    try:
        doc = etree.fromstring(etree.tostring(tree), parser).getroottree()
        return etree.XSLT(doc, access_control=etree.XSLTAccessControl.DENY_ALL,
                          extensions=None)
    except etree.XSLTParseError as exc:
        raise StylesheetError(f"the stylesheet does not compile: {exc}", path) from None


@cache
def package_stylesheet(name: str) -> etree.XSLT:
    """A stylesheet shipped in facecast/schemas/xslt/, compiled once per process."""
    if not re.fullmatch(r"[a-z0-9-]+\.xsl", name):
        raise StylesheetError(f"no packaged stylesheet is called {name!r}")
    item = resources.files("facecast.schemas").joinpath("xslt", name)
    if not item.is_file():
        raise StylesheetError(f"no packaged stylesheet is called {name!r}")
    return compile_stylesheet(item.read_bytes(), f"facecast/schemas/xslt/{name}")


def user_stylesheet(path: str | os.PathLike) -> etree.XSLT:
    """A stylesheet the user names explicitly (same checks as the packaged ones)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise StylesheetError(f"cannot read the stylesheet: {exc.strerror}", path) from None
    return compile_stylesheet(data, path)


def run_stylesheet(xslt: etree.XSLT, doc: etree._ElementTree | etree._Element,
                   params: dict[str, str], path: str | os.PathLike | None = None
                   ) -> etree._ElementTree:
    """Apply a compiled stylesheet with string parameters; errors become StylesheetError."""
    for key in params:
        if not _PARAM_NAME.match(key):
            raise StylesheetError(f"bad stylesheet parameter name {key!r}")
    quoted = {k: etree.XSLT.strparam(str(v)) for k, v in params.items()}
    try:
        result = xslt(doc, **quoted)
    except etree.XSLTApplyError as exc:
        raise StylesheetError(f"the stylesheet failed: {exc}", path) from None
    if result.getroot() is None:
        raise StylesheetError("the stylesheet produced no document", path)
    return result
