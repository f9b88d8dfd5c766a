"""Running adaptation stylesheets (XSLT 1.0, libxslt through lxml) with the hardened settings.

Stylesheets come from the package (facecast/schemas/xslt/) unless the caller passes a file
explicitly. Either way three layers stand between a stylesheet and the machine, each enough on
its own against a file read, a file write or a network access (tests/test_xslt_sandbox.py
tries each layer with the others removed):

1. **The text check** (``check_stylesheet``), before anything compiles: no ``xsl:include`` or
   ``xsl:import``; no ``document()`` call; no extension: no ``extension-element-prefixes``, no
   namespace of a known extension library declared (EXSLT, libxslt's, Saxon, Xalan, MSXSL,
   ...: ``EXTENSION_NAMESPACES``), and no prefixed function call in any XPath expression (XSLT
   1.0's own functions have no prefix, so a prefixed call is always an extension such as
   ``dyn:evaluate``, which would hide a ``document()`` in a string).
2. **The parsers** (``stylesheet_parser``): the stylesheet is read by the hardened parser (no
   DOCTYPE, no entities) and compiled from a parser with no network, no DTD, no entity
   resolution and a resolver that refuses every external resource.
3. **The access control** (``ACCESS``): ``XSLTAccessControl.DENY_ALL`` (no file read or write,
   no directory creation, no network read or write) on every compiled stylesheet
   (``build_xslt``), and no extension functions registered.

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
#: Namespaces of extension libraries (elements and functions) a stylesheet may not declare:
#: namespace names that start with one of these.
EXTENSION_NAMESPACES = (
    "http://exslt.org/",                     # EXSLT: common (exsl:document), dyn, func, ...
    "http://xmlsoft.org/XSLT/",              # libxslt's own (saxon-like) extensions
    "http://icl.com/saxon", "http://saxon.sf.net/", "http://saxonica.com/",
    "http://xml.apache.org/xalan", "org.apache.xalan", "http://xml.apache.org/xslt",
    "urn:schemas-microsoft-com:xslt",        # msxsl:script
    "http://php.net/xsl",                    # PHP's registerPHPFunctions
    "http://www.jclark.com/xt", "http://xmlns.opentechnology.org/xslt-extensions/",
)
#: The access control of every compiled stylesheet.
ACCESS = etree.XSLTAccessControl.DENY_ALL
_DOCUMENT_CALL = re.compile(r"(^|[^\w.-])document\s*\(")
_LITERAL = re.compile(r"'[^']*'|\"[^\"]*\"")
_PREFIXED_CALL = re.compile(r"(?<![\w.:-])([A-Za-z_][\w.-]*):([A-Za-z_][\w.-]*)\s*\(")
_PARAM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.-]{0,63}$")


class StylesheetError(FileLocatedError):
    """A stylesheet that is refused, does not compile, or fails while it runs."""


class _Refuse(etree.Resolver):
    def resolve(self, system_url, public_id, context):  # noqa: D102
        raise StylesheetError(f"the stylesheet asks for an external resource ({system_url})")


def _extension(uri: str) -> bool:
    return any(uri.startswith(base) for base in EXTENSION_NAMESPACES)


def _prefixed_call(text: str) -> str | None:
    """The first prefixed function call of an XPath expression (string literals skipped)."""
    found = _PREFIXED_CALL.search(_LITERAL.sub("''", text))
    return f"{found.group(1)}:{found.group(2)}()" if found else None


def check_stylesheet(doc: etree._ElementTree | etree._Element,
                     path: str | os.PathLike | None = None) -> None:
    """Refuse a stylesheet that includes, imports, calls document() or uses an extension."""
    root = doc.getroot() if isinstance(doc, etree._ElementTree) else doc
    if root.tag not in (f"{{{XSL_NS}}}stylesheet", f"{{{XSL_NS}}}transform"):
        raise StylesheetError("not an XSLT stylesheet (the root must be xsl:stylesheet)", path,
                              root.sourceline)
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        if el.tag in (f"{{{XSL_NS}}}include", f"{{{XSL_NS}}}import"):
            raise StylesheetError(f"xsl:{etree.QName(el).localname} is not allowed in an "
                                  "adaptation stylesheet", path, el.sourceline)
        for prefix, uri in el.nsmap.items():
            if uri and _extension(uri):
                raise StylesheetError(f"the extension namespace {uri} (prefix {prefix}) is not "
                                      "allowed in an adaptation stylesheet", path,
                                      el.sourceline)
        if _extension(etree.QName(el).namespace or ""):
            raise StylesheetError(f"the extension element {etree.QName(el).localname} is not "
                                  "allowed in an adaptation stylesheet", path, el.sourceline)
        for name, value in el.attrib.items():
            local = etree.QName(name).localname
            if local == "extension-element-prefixes":
                raise StylesheetError("extension-element-prefixes is not allowed in an "
                                      "adaptation stylesheet", path, el.sourceline)
            call = _prefixed_call(value)
            if call is not None:
                raise StylesheetError(f"the extension function {call} is not allowed in an "
                                      "adaptation stylesheet (XSLT 1.0's own functions have "
                                      "no prefix)", path, el.sourceline)
        texts = list(el.attrib.values()) + ([el.text] if el.text else [])
        if any(_DOCUMENT_CALL.search(t) for t in texts if t):
            raise StylesheetError("document() is not allowed in an adaptation stylesheet",
                                  path, el.sourceline)


def stylesheet_parser() -> etree.XMLParser:
    """The parser a checked stylesheet is compiled from: no network, DTD or entities, and
    every external resource refused."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    parser.resolvers.add(_Refuse())
    return parser


def build_xslt(doc: etree._ElementTree | etree._Element, path: str | os.PathLike | None = None
               ) -> etree.XSLT:
    """Compile a stylesheet document through ``stylesheet_parser`` under ``ACCESS``."""
    try:
        again = etree.fromstring(etree.tostring(doc), stylesheet_parser()).getroottree()
        return etree.XSLT(again, access_control=ACCESS, extensions=None)
    except etree.XSLTParseError as exc:
        raise StylesheetError(f"the stylesheet does not compile: {exc}", path) from None
    except StylesheetError as exc:
        raise StylesheetError(exc.message, path) from None


def compile_stylesheet(data: bytes, path: str | os.PathLike | None = None) -> etree.XSLT:
    """Compile stylesheet bytes after the safety checks."""
    tree = parse_xml_bytes(data, path, StylesheetError, "an XSLT stylesheet")
    check_stylesheet(tree, path)
    return build_xslt(tree, path)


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
