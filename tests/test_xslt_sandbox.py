"""The XSLT sandbox, proved layer by layer (issue 17, section 2).

Each attack (a file read through ``document()``, the same read hidden from the text by EXSLT's
``dyn:evaluate``, a file write through ``exsl:document``, a file pulled in by ``xsl:include`` or
``xsl:import``) is tried against each layer of facecast.adaptation.transform alone, the other
layers removed: the text check (``check_stylesheet``), the parsers (``stylesheet_parser``:
its resolver refuses every external resource) and the access control (``ACCESS``, DENY_ALL).
Every test here fails if the layer it names is taken out. A control run with every layer
removed shows that each attack does reach the file otherwise.
"""

from __future__ import annotations

import pytest
from lxml import etree

from facecast.adaptation import transform
from facecast.adaptation.transform import (
    StylesheetError,
    build_xslt,
    check_stylesheet,
    compile_stylesheet,
)

SECRET = "TOP SECRET"
XSL = "http://www.w3.org/1999/XSL/Transform"


def _stylesheet(body: str, declarations: str = "", top: str = "") -> bytes:
    return (f'<xsl:stylesheet version="1.0" xmlns:xsl="{XSL}" {declarations}>{top}'
            f'<xsl:template match="/"><out>{body}</out></xsl:template>'
            '</xsl:stylesheet>').encode()


def _attacks(folder) -> dict[str, tuple[bytes, object]]:
    """Each attack's stylesheet and what it reaches: a secret file it reads, or a file it
    would write."""
    secret = folder / "secret.xml"
    secret.write_text(f"<s>{SECRET}</s>")
    included = folder / "included.xsl"
    included.write_text(f'<xsl:stylesheet version="1.0" xmlns:xsl="{XSL}">'
                        f'<xsl:template name="leak"><s>{SECRET}</s></xsl:template>'
                        '</xsl:stylesheet>')
    url, inc = secret.as_uri(), included.as_uri()
    written = folder / "written.xml"
    return {
        "document": (_stylesheet(f"<xsl:copy-of select=\"document('{url}')\"/>"), secret),
        "dyn:evaluate": (_stylesheet(
            f"<xsl:copy-of select=\"dyn:evaluate(concat('docu', 'ment(&quot;{url}&quot;)'))\"/>",
            'xmlns:dyn="http://exslt.org/dynamic"'), secret),
        "exsl:document": (_stylesheet(
            f'<exsl:document href="{written.as_uri()}"><x>{SECRET}</x></exsl:document>',
            'xmlns:exsl="http://exslt.org/common" extension-element-prefixes="exsl"'), written),
        "xsl:include": (_stylesheet('<xsl:call-template name="leak"/>',
                                    top=f'<xsl:include href="{inc}"/>'), included),
        "xsl:import": (_stylesheet('<xsl:call-template name="leak"/>',
                                   top=f'<xsl:import href="{inc}"/>'), included),
    }


def _reaches(xslt_bytes: bytes, target, folder, compile_with) -> bool:
    """Whether the stylesheet, compiled by ``compile_with`` and run, read the secret or wrote
    its file; any refusal on the way (an exception) means it did not."""
    written = folder / "written.xml"
    written.unlink(missing_ok=True)
    try:
        xslt = compile_with(xslt_bytes)
        result = str(xslt(etree.XML(b"<a/>")))
    except (StylesheetError, etree.LxmlError):
        return False
    return SECRET in result or written.exists()


def _lax_parser() -> etree.XMLParser:
    return etree.XMLParser()  # resolves and loads whatever it is asked


@pytest.fixture()
def attacks(tmp_path):
    return _attacks(tmp_path)


#: Which layers stop which attack on their own (a write cannot be stopped by a parser).
STOPPED_BY = {
    "document": {"text", "parser", "access"},
    "dyn:evaluate": {"text", "parser", "access"},
    "exsl:document": {"text", "access"},
    "xsl:include": {"text", "parser"},
    "xsl:import": {"text", "parser"},
}


def test_every_attack_reaches_its_file_with_every_layer_removed(attacks, tmp_path,
                                                                monkeypatch):
    """The control: without the sandbox each attack works, so the tests below can fail."""
    monkeypatch.setattr(transform, "stylesheet_parser", _lax_parser)
    monkeypatch.setattr(transform, "ACCESS", etree.XSLTAccessControl())
    for name, (xslt_bytes, target) in attacks.items():
        assert _reaches(xslt_bytes, target, tmp_path,
                        lambda b: build_xslt(etree.fromstring(b))), name


@pytest.mark.parametrize("name", [n for n, layers in STOPPED_BY.items() if "text" in layers])
def test_the_text_check_alone_refuses(attacks, tmp_path, monkeypatch, name):
    monkeypatch.setattr(transform, "stylesheet_parser", _lax_parser)
    monkeypatch.setattr(transform, "ACCESS", etree.XSLTAccessControl())
    xslt_bytes, target = attacks[name]
    with pytest.raises(StylesheetError, match="not allowed"):
        check_stylesheet(etree.fromstring(xslt_bytes))
    assert not _reaches(xslt_bytes, target, tmp_path, compile_stylesheet)


@pytest.mark.parametrize("name", [n for n, layers in STOPPED_BY.items() if "parser" in layers])
def test_the_parsers_alone_refuse(attacks, tmp_path, monkeypatch, name):
    monkeypatch.setattr(transform, "ACCESS", etree.XSLTAccessControl())  # no access control
    xslt_bytes, target = attacks[name]
    # the text check is skipped: build_xslt is the compilation without it
    assert not _reaches(xslt_bytes, target, tmp_path,
                        lambda b: build_xslt(etree.fromstring(b)))


@pytest.mark.parametrize("name", [n for n, layers in STOPPED_BY.items() if "access" in layers])
def test_the_access_control_alone_denies(attacks, tmp_path, monkeypatch, name):
    monkeypatch.setattr(transform, "stylesheet_parser", _lax_parser)  # no refusing resolver
    xslt_bytes, target = attacks[name]
    assert not _reaches(xslt_bytes, target, tmp_path,
                        lambda b: build_xslt(etree.fromstring(b)))


def test_all_layers_together_refuse_every_attack_with_its_reason(attacks, tmp_path):
    for name, (xslt_bytes, target) in attacks.items():
        with pytest.raises(StylesheetError, match="not allowed") as info:
            compile_stylesheet(xslt_bytes, "attack.xsl")
        assert str(info.value).startswith("attack.xsl:1: "), name
        assert not _reaches(xslt_bytes, target, tmp_path, compile_stylesheet)


@pytest.mark.parametrize("declarations, body, words", [
    ('xmlns:str="http://exslt.org/strings"', '<xsl:value-of select="1"/>',
     "extension namespace http://exslt.org/strings"),
    ('xmlns:saxon="http://icl.com/saxon"', '<xsl:value-of select="1"/>', "saxon"),
    ('xmlns:msxsl="urn:schemas-microsoft-com:xslt"', '', "msxsl"),
    ('xmlns:php="http://php.net/xsl"', '', "php"),
    ('xmlns:my="urn:my-own"', '<xsl:value-of select="my:read(\'/etc/passwd\')"/>',
     "extension function my:read()"),
    ('xmlns:my="urn:my-own" extension-element-prefixes="my"', '', "extension-element-prefixes"),
])
def test_extension_namespaces_are_refused_before_it_runs(declarations, body, words):
    with pytest.raises(StylesheetError, match=words):
        compile_stylesheet(_stylesheet(body, declarations))


@pytest.mark.parametrize("select", [
    "concat('a:b(', &quot;c:d(&quot;)",  # prefixed names inside string literals are text
    "child::node()", "self::node()", "string-length('x')", "translate('a', 'a', 'b')",
])
def test_plain_xpath_is_not_mistaken_for_an_extension(select):
    xslt = compile_stylesheet(_stylesheet(f'<xsl:value-of select="{select}"/>'))
    assert str(xslt(etree.XML(b"<a/>"))).strip()


def test_the_packaged_stylesheets_pass_the_checks():
    from importlib import resources

    folder = resources.files("facecast.schemas").joinpath("xslt")
    names = [item.name for item in folder.iterdir() if item.name.endswith(".xsl")]
    assert names
    for name in names:
        check_stylesheet(etree.fromstring(folder.joinpath(name).read_bytes()))
