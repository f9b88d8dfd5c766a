"""gBSDtoBin on a toy, non-FAP "sensor packet" format described by hand-written gBSDs.

The toy stream (18 bytes, 144 bits):

    bits   0..16   magic "SP"
    bits  16..28   count (12 bits)        bits 28..32  flags (4 bits)
    bits  32..64   session id (32 bits)
    bits  64..124  four packets, each valid (1 bit), channel (4 bits), reading (N bits):
                   P0 at 64 (16 bits), P1 at 80 (12), P2 at 92 (20), P3 at 112 (12)
    bits 124..128  zero padding
    bits 128..144  crc (16 bits)

Expected outputs are packed here from the fields, independently of the code under test.
"""

from __future__ import annotations

import random
import sys

import pytest
from lxml import etree

from facecast.adaptation.gbsdtobin import GbsdToBinError, gbsd_to_bin, resolve_addresses
from facecast.codec.gbsd import GBSD_NS, GBSD_NS_2003
from facecast.errors import FacecastError, FileLocatedError
from facecast.xml_safety import load_schema

COUNT, FLAGS, SESSION, CRC = 4, 0b0101, 0x0BADF00D, 0xC0DE
#: (valid, channel, reading, reading width) of P0..P3
PACKETS = [(1, 3, 1500, 11), (0, 9, 100, 7), (1, 12, 30000, 15), (1, 5, 77, 7)]
PACKET_STARTS = [64, 80, 92, 112]
PACKET_BITS = [16, 12, 20, 12]

Fields = list[tuple[int, int]]


def pack(fields: Fields) -> bytes:
    """(value, width) fields MSB first, zero-padded to a whole byte."""
    acc = n = 0
    for value, width in fields:
        assert 0 <= value < 1 << width, (value, width)
        acc, n = (acc << width) | value, n + width
    pad = -n % 8
    return (acc << pad).to_bytes((n + pad) // 8, "big")


def bits_of(data: bytes, start: int, stop: int) -> int:
    """The value of bits [start, stop) of data, MSB first."""
    whole = int.from_bytes(data, "big")
    return (whole >> (len(data) * 8 - stop)) & ((1 << (stop - start)) - 1)


def header(count: int = COUNT, flags: int = FLAGS, session: int = SESSION,
           magic: bytes = b"SP") -> Fields:
    return [(magic[0], 8), (magic[1], 8), (count, 12), (flags, 4), (session, 32)]


def packet(i: int, valid: int | None = None) -> Fields:
    v, channel, reading, width = PACKETS[i]
    return [(v if valid is None else valid, 1), (channel, 4), (reading, width)]


def packets(*which: int) -> Fields:
    return [f for i in which for f in packet(i)]


PAD, TRAILER = [(0, 4)], [(CRC, 16)]
STREAM = pack(header() + packets(0, 1, 2, 3) + PAD + TRAILER)

HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<dia:DIA xmlns:dia="urn:mpeg:mpeg21:2003:01-DIA-NS"
         xmlns:gbsd="urn:mpeg:mpeg21:2003:01-DIA-gBSD-NS"
         xmlns:bs1="urn:mpeg:mpeg21:2003:01-DIA-BSDL1-NS"
         xmlns:xs="http://www.w3.org/2001/XMLSchema"
         xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
"""


def gbsd(body: str, unit: str = "byte", mode: str = "Absolute", extra: str = "") -> bytes:
    """A gBSD document: a dia:Description (gBSD namespace as default) holding ``body``."""
    return (HEAD + f'<dia:Description xmlns="{GBSD_NS}" xsi:type="gbsd:gBSDType" '
            f'addressUnit="{unit}" addressMode="{mode}"{extra}>\n{body}</dia:Description>\n'
            "</dia:DIA>\n").encode()


def param(name: str, length: int, xsi_type: str, value: object) -> str:
    return (f'<Parameter name="{name}" length="{length}">'
            f'<Value xsi:type="{xsi_type}">{value}</Value></Parameter>')


def line_of(doc: bytes, marker: str) -> int:
    return doc[:doc.index(marker.encode())].count(b"\n") + 1


def units(root: etree._Element) -> list[etree._Element]:
    return root.findall(f".//{{{GBSD_NS}}}gBSDUnit")


def by_label(root: etree._Element, label: str) -> etree._Element:
    (el,) = [u for u in units(root) if u.get("syntacticalLabel") == label]
    return el


def drop(root: etree._Element, label: str) -> etree._Element:
    """Remove a unit, as a stylesheet would."""
    el = by_label(root, label)
    el.getparent().remove(el)
    return root


# Absolute bit addressing, every field of the format as its own unit
BIT_ABSOLUTE = gbsd("""\
<gBSDUnit syntacticalLabel="header" start="0" length="64"/>
<gBSDUnit syntacticalLabel="P0" start="64" length="16"/>
<gBSDUnit syntacticalLabel="P1" start="80" length="12"/>
<gBSDUnit syntacticalLabel="P2" start="92" length="20"/>
<gBSDUnit syntacticalLabel="P3" start="112" length="12"/>
<gBSDUnit syntacticalLabel="pad" start="124" length="4"/>
<gBSDUnit syntacticalLabel="crc" start="128" length="16"/>
""", unit="bit")

# Byte addressing by default, the packets bit-addressed inside a byte-addressed body
MIXED = gbsd("""\
<gBSDUnit syntacticalLabel="header" start="0" length="8">
  <gBSDUnit syntacticalLabel="magic" start="0" length="2"/>
  <gBSDUnit syntacticalLabel="fields" start="2" length="2"/>
  <gBSDUnit syntacticalLabel="session" start="4" length="4"/>
</gBSDUnit>
<gBSDUnit syntacticalLabel="body" start="8" length="10">
  <gBSDUnit syntacticalLabel="P0" addressUnit="bit" start="64" length="16"/>
  <gBSDUnit syntacticalLabel="P1" addressUnit="bit" start="80" length="12"/>
  <gBSDUnit syntacticalLabel="P2" addressUnit="bit" start="92" length="20"/>
  <gBSDUnit syntacticalLabel="P3" addressUnit="bit" start="112" length="12"/>
  <gBSDUnit syntacticalLabel="pad" addressUnit="bit" start="124" length="4"/>
  <gBSDUnit syntacticalLabel="crc" start="16" length="2"/>
</gBSDUnit>
""")

# Consecutive byte addressing, a bit-addressed (inherited Consecutive) body
CONSECUTIVE = gbsd("""\
<gBSDUnit syntacticalLabel="header" length="8"/>
<gBSDUnit syntacticalLabel="body" addressUnit="bit" length="80">
  <gBSDUnit syntacticalLabel="P0" length="16"/>
  <gBSDUnit syntacticalLabel="P1" length="12"/>
  <gBSDUnit syntacticalLabel="P2" length="20"/>
  <gBSDUnit syntacticalLabel="P3" length="12"/>
  <gBSDUnit syntacticalLabel="pad" length="4"/>
  <gBSDUnit syntacticalLabel="crc" length="16"/>
</gBSDUnit>
""", mode="Consecutive")

# Overrides: an Offset body, a Consecutive packet with field units, a sibling back in Offset
NESTED = gbsd("""\
<gBSDUnit syntacticalLabel="header" start="0" length="8"/>
<gBSDUnit syntacticalLabel="body" addressUnit="bit" addressMode="Offset" start="64" length="60">
  <gBSDUnit syntacticalLabel="P0" start="0" length="16"/>
  <gBSDUnit syntacticalLabel="P1" start="16" length="12"/>
  <gBSDUnit syntacticalLabel="P2" addressMode="Consecutive">
    <gBSDUnit syntacticalLabel="P2.valid" length="1"/>
    <gBSDUnit syntacticalLabel="P2.channel" length="4"/>
    <gBSDUnit syntacticalLabel="P2.reading" length="15"/>
  </gBSDUnit>
  <gBSDUnit syntacticalLabel="P3" start="48" length="12"/>
</gBSDUnit>
<gBSDUnit syntacticalLabel="crc" start="16" length="2"/>
""")

# Parameters rewriting header fields of every width, and a packet's valid bit
PARAMS = gbsd(f"""\
<gBSDUnit syntacticalLabel="header" start="0" length="8">
  <gBSDUnit syntacticalLabel="magic0" start="0" length="1"/>
  {param("magic1", 1, "xs:unsignedByte", 81)}
  <gBSDUnit syntacticalLabel="fields" addressUnit="bit" start="16" length="16">
    {param("count", 12, "bs1:b12", 3)}
    {param("flags", 4, "bs1:b4", 10)}
  </gBSDUnit>
  {param("session", 4, "xs:unsignedInt", 0xDEADBEEF)}
</gBSDUnit>
<gBSDUnit syntacticalLabel="body" addressUnit="bit" start="64" length="60">
  <gBSDUnit syntacticalLabel="P0" start="64" length="16"/>
  <gBSDUnit syntacticalLabel="P1" start="80" length="12">
    {param("valid", 1, "bs1:b1", 1)}
    <gBSDUnit syntacticalLabel="P1.rest" start="81" length="11"/>
  </gBSDUnit>
  <gBSDUnit syntacticalLabel="P2-P3" start="92" length="32"/>
</gBSDUnit>
<gBSDUnit syntacticalLabel="crc" start="16" length="2">
  {param("crc", 2, "xs:unsignedShort", 0x1234)}
</gBSDUnit>
""")


# --- the toy format itself ---------------------------------------------------------------------

def test_the_toy_stream_is_laid_out_as_documented():
    assert len(STREAM) == 18
    assert STREAM[:4] == b"SP\x00\x45"  # count 0x004 then flags 0x5
    assert STREAM[4:8] == SESSION.to_bytes(4, "big")
    assert STREAM[-2:] == CRC.to_bytes(2, "big")
    assert bits_of(STREAM, 92, 93) == 1 and bits_of(STREAM, 93, 97) == 12
    assert bits_of(STREAM, 97, 112) == 30000
    assert pack([(1, 1), (0, 3), (0xF, 4), (1, 1)]) == b"\x8f\x80"


# --- identity, addressing modes ----------------------------------------------------------------

@pytest.mark.parametrize("doc", [
    gbsd('<gBSDUnit syntacticalLabel="all" start="0" length="18"/>\n'),
    gbsd('<gBSDUnit syntacticalLabel="all" start="0" length="144"/>\n', unit="bit"),
    BIT_ABSOLUTE, MIXED, CONSECUTIVE,
], ids=["one-byte-unit", "one-bit-unit", "bit-absolute", "mixed", "consecutive"])
def test_an_identity_description_reproduces_the_stream_byte_for_byte(doc):
    assert gbsd_to_bin(doc, STREAM) == STREAM


def test_bit_addressing_drops_an_unaligned_packet():
    root = drop(etree.fromstring(BIT_ABSOLUTE), "P1")
    expected = pack(header() + packets(0, 2, 3) + PAD + TRAILER)
    assert len(expected) == 17  # 132 bits, padded with 4 zero bits
    assert gbsd_to_bin(root, STREAM) == expected


def test_byte_units_copied_at_an_unaligned_output_position():
    root = drop(etree.fromstring(MIXED), "pad")  # the crc (a byte unit) now lands at bit 124
    expected = pack(header() + packets(0, 1, 2, 3) + TRAILER)
    assert gbsd_to_bin(root, STREAM) == expected
    assert bits_of(expected, 124, 140) == CRC


def test_offset_mode_is_relative_to_the_parent_start():
    doc = gbsd("""\
<gBSDUnit syntacticalLabel="header" start="0" length="8"/>
<gBSDUnit syntacticalLabel="body" start="8" length="10">
  <gBSDUnit syntacticalLabel="P0" addressUnit="bit" addressMode="Offset" start="0" length="16"/>
  <gBSDUnit syntacticalLabel="P1" addressUnit="bit" addressMode="Offset" start="16" length="12"/>
  <gBSDUnit syntacticalLabel="P2" addressUnit="bit" addressMode="Offset" start="28" length="20"/>
  <gBSDUnit syntacticalLabel="P3" addressUnit="bit" addressMode="Offset" start="48" length="12"/>
  <gBSDUnit syntacticalLabel="tail" addressMode="Offset" start="8" length="2"/>
</gBSDUnit>
""")
    assert gbsd_to_bin(doc, STREAM) == pack(header() + packets(0, 1, 2, 3) + TRAILER)
    resolved = resolve_addresses(doc)
    assert [u.get("start") for u in units(resolved)] == ["0", "8", "64", "80", "92", "112", "16"]
    root = drop(etree.fromstring(doc), "P2")
    assert gbsd_to_bin(root, STREAM) == pack(header() + packets(0, 1, 3) + TRAILER)


def test_consecutive_mode_resolves_to_absolute_starts():
    resolved = resolve_addresses(CONSECUTIVE)
    got = [(u.get("syntacticalLabel"), u.get("start"), u.get("addressMode"),
            u.get("addressUnit")) for u in units(resolved)]
    assert got == [("header", "0", "Absolute", None), ("body", "64", "Absolute", "bit"),
                   ("P0", "64", "Absolute", None), ("P1", "80", "Absolute", None),
                   ("P2", "92", "Absolute", None), ("P3", "112", "Absolute", None),
                   ("pad", "124", "Absolute", None), ("crc", "128", "Absolute", None)]
    description = resolved.find("{urn:mpeg:mpeg21:2003:01-DIA-NS}Description")
    assert description.get("addressMode") == "Absolute"
    assert gbsd_to_bin(resolved, STREAM) == STREAM
    # the resolved document still conforms to the shipped schema
    assert load_schema("facecast.schemas", "gbsd.xsd").validate(resolved)


def test_resolving_before_dropping_keeps_what_follows_in_place():
    resolved = drop(resolve_addresses(CONSECUTIVE), "P1")
    assert gbsd_to_bin(resolved, STREAM) == pack(header() + packets(0, 2, 3) + PAD + TRAILER)
    # without resolution, the Consecutive units after the hole shift onto P1's bits: P0 and
    # then 52 bits from P1's start (bits 64..132) come out
    shifted = drop(etree.fromstring(CONSECUTIVE), "P1")
    assert gbsd_to_bin(shifted, STREAM) == pack(header() + [(bits_of(STREAM, 64, 132), 68)])


def test_overridden_addressing_is_inherited_by_descendants_only():
    expected = pack(header() + packets(0, 1, 2, 3) + TRAILER)
    assert gbsd_to_bin(NESTED, STREAM) == expected
    resolved = resolve_addresses(NESTED)
    starts = {u.get("syntacticalLabel"): u.get("start") for u in units(resolved)}
    assert starts == {"header": "0", "body": "64", "P0": "64", "P1": "80", "P2": "92",
                      "P2.valid": "92", "P2.channel": "93", "P2.reading": "97", "P3": "112",
                      "crc": "16"}
    assert all(u.get("addressMode") == "Absolute" for u in units(resolved))
    # dropping the channel field of P2 after resolution: the reading stays where it was
    root = drop(resolved, "P2.channel")
    p2 = packet(2)
    assert gbsd_to_bin(root, STREAM) == pack(header() + packets(0, 1) + [p2[0], p2[2]]
                                             + packets(3) + TRAILER)


def test_resolve_returns_a_copy_and_is_idempotent():
    root = etree.fromstring(NESTED)
    before = etree.tostring(root)
    once = resolve_addresses(root)
    assert etree.tostring(root) == before
    assert once is not root
    twice = resolve_addresses(once)
    assert etree.tostring(twice) == etree.tostring(once)
    assert by_label(once, "P2.reading").sourceline == line_of(NESTED, 'P2.reading"')


def test_every_input_form_is_accepted():
    expected = pack(header() + packets(0, 2, 3) + PAD + TRAILER)
    root = drop(etree.fromstring(BIT_ABSOLUTE), "P1")
    data = etree.tostring(root)
    for doc in (data, bytearray(data), memoryview(data), root, root.getroottree()):
        assert gbsd_to_bin(doc, STREAM) == expected
        assert gbsd_to_bin(doc, bytearray(STREAM)) == expected
        assert gbsd_to_bin(doc, memoryview(STREAM)) == expected
        assert etree.tostring(resolve_addresses(doc)) == etree.tostring(resolve_addresses(root))


def test_a_description_whose_units_were_all_removed_gives_an_empty_stream():
    root = etree.fromstring(gbsd('<gBSDUnit syntacticalLabel="all" start="0" length="18"/>\n'))
    drop(root, "all")
    assert gbsd_to_bin(root, STREAM) == b""


# --- Parameters --------------------------------------------------------------------------------

def test_parameters_rewrite_fields_of_every_width():
    out = gbsd_to_bin(PARAMS, STREAM)
    expected = pack(header(count=3, flags=10, session=0xDEADBEEF, magic=b"SQ")
                    + packet(0) + packet(1, valid=1) + packets(2, 3) + [(0x1234, 16)])
    assert out == expected
    assert out[:2] == b"SQ"
    assert bits_of(out, 16, 28) == 3  # 12 bits
    assert bits_of(out, 28, 32) == 10  # 4 bits
    assert bits_of(out, 32, 64) == 0xDEADBEEF  # 32 bits
    assert bits_of(out, 80, 81) == 1  # 1 bit, P1's valid flag (0 in the source)
    assert bits_of(out, 124, 140) == 0x1234  # 16 bits, written at an unaligned position
    assert len(out) == 18 and bits_of(out, 140, 144) == 0


def test_a_parameter_in_a_consecutive_sequence_takes_its_length():
    doc = gbsd(f"""\
<gBSDUnit syntacticalLabel="header" length="8">
  <gBSDUnit syntacticalLabel="magic" length="2"/>
  <gBSDUnit syntacticalLabel="fields" addressUnit="bit" length="16">
    {param("count", 12, "bs1:b12", 4095)}
    <gBSDUnit syntacticalLabel="flags" length="4"/>
  </gBSDUnit>
  {param("session", 4, "bs1:b32", 1)}
</gBSDUnit>
<gBSDUnit syntacticalLabel="rest" length="10"/>
""", mode="Consecutive")
    resolved = resolve_addresses(doc)
    assert by_label(resolved, "flags").get("start") == "28"  # 16 + the 12-bit count
    assert by_label(resolved, "rest").get("start") == "8"  # after the 4-byte session
    expected = pack(header(count=4095, session=1) + packets(0, 1, 2, 3) + PAD + TRAILER)
    assert gbsd_to_bin(doc, STREAM) == expected
    assert gbsd_to_bin(resolved, STREAM) == expected


def test_signed_types_are_twos_complement_and_prefixes_are_resolved():
    doc = gbsd(f"""\
<gBSDUnit syntacticalLabel="t" start="0" length="3">
  {param("a", 2, "xs:short", -2)}
  <Parameter name="b" length="1"><Value xmlns:q="http://www.w3.org/2001/XMLSchema"
    xsi:type="q:byte"> -128 </Value></Parameter>
</gBSDUnit>
""")
    assert gbsd_to_bin(doc, STREAM) == b"\xff\xfe\x80"


# --- the 2003 draft namespace ------------------------------------------------------------------

@pytest.mark.parametrize("doc", [MIXED, CONSECUTIVE, NESTED, PARAMS],
                         ids=["mixed", "consecutive", "nested", "params"])
def test_the_2003_namespace_gives_the_same_output(doc):
    old = doc.replace(GBSD_NS.encode(), GBSD_NS_2003.encode())
    assert GBSD_NS.encode() not in old
    assert gbsd_to_bin(old, STREAM) == gbsd_to_bin(doc, STREAM)
    resolved = resolve_addresses(old)
    assert resolved.findall(f".//{{{GBSD_NS_2003}}}gBSDUnit")
    assert gbsd_to_bin(resolved, STREAM) == gbsd_to_bin(doc, STREAM)


def test_a_2003_draft_document_with_header_default_values():
    doc = f"""<?xml version="1.0"?>
<gBSD xmlns="{GBSD_NS_2003}" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
      xmlns:bs1="urn:mpeg:mpeg21:2003:01-DIA-BSDL1-NS">
  <Header>
    <ClassificationAlias alias="SP" href="urn:example:sensor-packets"/>
    <DefaultValues addressUnit="bit" addressMode="Consecutive" globalAddressInfo="no/such.bin"/>
  </Header>
  <gBSDUnit syntacticalLabel="header" length="64"/>
  <gBSDUnit syntacticalLabel="P0" length="16"/>
  <gBSDUnit syntacticalLabel="P1" length="12">
    {param("valid", 1, "bs1:b1", 1)}
    <gBSDUnit syntacticalLabel="P1.rest" length="11"/>
  </gBSDUnit>
  <gBSDUnit syntacticalLabel="P2" length="20"/>
  <gBSDUnit syntacticalLabel="rest" length="32"/>
</gBSD>
""".encode()
    expected = pack(header() + packet(0) + packet(1, valid=1) + packets(2, 3) + PAD + TRAILER)
    assert gbsd_to_bin(doc, STREAM) == expected
    resolved = resolve_addresses(doc)
    starts = [u.get("start") for u in resolved.iter(f"{{{GBSD_NS_2003}}}gBSDUnit")]
    assert starts == ["0", "64", "80", "81", "92", "112"]
    drop_p0 = resolved.find(f"{{{GBSD_NS_2003}}}gBSDUnit[@syntacticalLabel='P0']")
    resolved.remove(drop_p0)
    assert gbsd_to_bin(resolved, STREAM) == pack(header() + packet(1, valid=1)
                                                 + packets(2, 3) + PAD + TRAILER)


# --- the bitstream locator is never used -------------------------------------------------------

def test_bitstream_uri_and_xml_base_are_ignored(tmp_path):
    decoy = tmp_path / "decoy.bin"
    decoy.write_bytes(b"\xff" * 64)
    opened: list[str] = []
    watching = [True]

    def hook(event: str, args: tuple) -> None:
        if watching[0] and event in ("open", "os.open", "urllib.Request", "socket.connect"):
            opened.append(f"{event} {args[0]!r}")

    sys.addaudithook(hook)  # cannot be removed; it goes quiet when the test ends
    try:
        for uri in (decoy.as_uri(), str(decoy), str(tmp_path / "missing" / "nothing.bin"),
                    "http://example.invalid/stream.bin"):
            doc = gbsd('<gBSDUnit syntacticalLabel="all" start="0" length="18"/>\n',
                       extra=f' bitstreamURI="{uri}" xml:base="http://example.invalid/x/"')
            assert gbsd_to_bin(doc, STREAM, path="adapted.gbsd.xml") == STREAM
            assert resolve_addresses(doc).find(".//{*}Description").get("bitstreamURI") == uri
    finally:
        watching[0] = False
    assert opened == []


# --- a larger description, checked against plain slicing ---------------------------------------

def test_many_units_against_independent_slicing():
    rng = random.Random(7)
    source = bytes(rng.randrange(256) for _ in range(6000))
    lengths, pos = [], 0
    while pos < len(source):
        n = min(rng.randrange(1, 9), len(source) - pos)
        lengths.append((pos, n))
        pos += n
    kept = [(s, n) for i, (s, n) in enumerate(lengths) if i % 3 != 1]
    body = "".join(f'<gBSDUnit start="{s}" length="{n}"/>\n' for s, n in kept)
    assert gbsd_to_bin(gbsd(body), source) == b"".join(source[s:s + n] for s, n in kept)
    # the same in bit units of odd lengths
    bit_ranges, pos = [], 0
    while pos < 4000:
        n = rng.randrange(1, 40)
        bit_ranges.append((pos, n))
        pos += n
    kept_bits = [(s, n) for i, (s, n) in enumerate(bit_ranges) if i % 4 != 2]
    body = "".join(f'<gBSDUnit start="{s}" length="{n}"/>\n' for s, n in kept_bits)
    expected = pack([(bits_of(source, s, s + n), n) for s, n in kept_bits])
    assert gbsd_to_bin(gbsd(body, unit="bit"), source) == expected


# --- errors ------------------------------------------------------------------------------------

BAD = [
    ("past-end-bytes", '<gBSDUnit syntacticalLabel="X" start="10" length="9"/>',
     "start 10 + length 9 bytes passes the end of the 18-byte bitstream"),
    ("past-end-parent", '<gBSDUnit syntacticalLabel="X" start="8" length="11">'
                        '<gBSDUnit start="8" length="1"/></gBSDUnit>', "passes the end"),
    ("past-end-bits", '<gBSDUnit syntacticalLabel="X" addressUnit="bit" start="140" length="5"/>',
     "start 140 + length 5 bits passes the end of the 18-byte bitstream"),
    ("too-wide", '<gBSDUnit syntacticalLabel="X" addressUnit="bit" start="0" length="4">'
                 + param("flags", 4, "bs1:b4", 16) + "</gBSDUnit>",
     "Parameter 'flags' at line {line}: Value 16 does not fit bs1:b4 in 4 bits"),
    ("too-wide-32", '<gBSDUnit syntacticalLabel="X" start="0" length="4">'
                    + param("session", 4, "bs1:b32", 2**32) + "</gBSDUnit>", "does not fit"),
    ("length-vs-type", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                       + param("flags", 1, "bs1:b4", 3) + "</gBSDUnit>",
     "Parameter 'flags' at line {line}: length 8 bits does not match the 4-bit type bs1:b4"),
    ("negative-value", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                       + param("count", 1, "xs:unsignedByte", -1) + "</gBSDUnit>",
     "Value -1 is negative"),
    ("signed-too-low", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                       + param("t", 1, "xs:byte", -129) + "</gBSDUnit>", "does not fit"),
    ("unknown-type", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                     + param("count", 1, "xs:float", 1) + "</gBSDUnit>",
     "unsupported Value type 'xs:float'"),
    ("b33", '<gBSDUnit syntacticalLabel="X" start="0" length="5">'
            + param("count", 33, "bs1:b33", 1) + "</gBSDUnit>", "unsupported Value type 'bs1:b33'"),
    ("undeclared-prefix", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                          + param("count", 1, "zz:b8", 1) + "</gBSDUnit>",
     "prefix 'zz' is not declared"),
    ("no-xsi-type", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                    '<Parameter name="count" length="1"><Value>1</Value></Parameter></gBSDUnit>',
     "no xsi:type"),
    ("no-value", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                 '<Parameter name="count" length="1"/></gBSDUnit>', "expected one Value"),
    ("no-param-length", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                        '<Parameter name="count"><Value xsi:type="bs1:b8">1</Value></Parameter>'
                        '</gBSDUnit>', "Parameter 'count' at line {line}: no length"),
    ("value-not-integer", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                          + param("count", 1, "bs1:b8", "ten") + "</gBSDUnit>",
     "Value 'ten' is not an integer"),
    ("value-decimal", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                      + param("count", 1, "bs1:b8", "3.0") + "</gBSDUnit>", "not an integer"),
    ("param-addressing", '<gBSDUnit syntacticalLabel="X" start="0" length="1">'
                         '<Parameter name="count" length="8" addressUnit="bit">'
                         '<Value xsi:type="bs1:b8">1</Value></Parameter></gBSDUnit>',
     "takes no addressing attributes"),
    ("unknown-mode", '<gBSDUnit syntacticalLabel="X" addressMode="Relative" start="0" length="1"/>',
     "gBSDUnit 'X' at line {line}: unknown addressMode 'Relative'"),
    ("unknown-unit", '<gBSDUnit syntacticalLabel="X" addressUnit="nibble" start="0" length="1"/>',
     "unknown addressUnit 'nibble'"),
    ("missing-start", '<gBSDUnit syntacticalLabel="X" length="1"/>',
     "gBSDUnit 'X' at line {line}: no start in Absolute mode"),
    ("missing-start-offset", '<gBSDUnit syntacticalLabel="X" addressMode="Offset" length="1"/>',
     "no start in Offset mode"),
    ("negative-start", '<gBSDUnit syntacticalLabel="X" start="-8" length="1"/>',
     "start -8 is negative"),
    ("decimal-start", '<gBSDUnit syntacticalLabel="X" start="1.5" length="1"/>',
     "start '1.5' is not a non-negative integer"),
    ("hex-start", '<gBSDUnit syntacticalLabel="X" start="0x10" length="1"/>',
     "not a non-negative integer"),
    ("underscore-length", '<gBSDUnit syntacticalLabel="X" start="0" length="1_0"/>',
     "length '1_0' is not a non-negative integer"),
    ("negative-length", '<gBSDUnit syntacticalLabel="X" start="0" length="-1"/>',
     "length -1 is negative"),
    ("leaf-without-length", '<gBSDUnit syntacticalLabel="X" start="0"/>', "needs a length"),
    ("unaligned-byte-unit", '<gBSDUnit syntacticalLabel="X" addressMode="Consecutive" '
                            'addressUnit="bit" length="8">' + param("flags", 4, "bs1:b4", 1)
                            + '<gBSDUnit addressUnit="byte" length="1"/></gBSDUnit>',
     "must start on a byte boundary, and this one starts at bit 4"),
    ("consecutive-start-disagrees", '<gBSDUnit syntacticalLabel="X" start="0" length="2"/>'
                                    '<gBSDUnit addressMode="Consecutive" start="3" length="1"/>',
     "start 3 disagrees with its Consecutive position (2 bytes)"),
    ("unknown-gbsd-element", '<gBSDUnit syntacticalLabel="X" start="0" length="2">'
                             '<gBSDunit start="0" length="1"/></gBSDUnit>', "unexpected element"),
]


@pytest.mark.parametrize("body,message", [(b, m) for _, b, m in BAD], ids=[i for i, _, _ in BAD])
def test_bad_descriptions_are_refused_at_their_line(body, message):
    doc = gbsd("\n" + body + "\n")
    with pytest.raises(GbsdToBinError) as info:
        gbsd_to_bin(doc, STREAM, path="bad.gbsd.xml")
    err = info.value
    assert isinstance(err, FileLocatedError) and isinstance(err, FacecastError)
    assert err.path == "bad.gbsd.xml"
    last_line = doc.count(b"\n", 0, doc.index(b"</dia:Description>")) + 1
    body_line = line_of(doc, body[:20])
    assert err.line is not None and body_line <= err.line < last_line
    assert message.format(line=err.line) in err.message, err.message


def test_a_bad_description_default_is_refused_at_the_description():
    doc = gbsd('<gBSDUnit start="0" length="1"/>\n', unit="nibble")
    with pytest.raises(GbsdToBinError, match="unknown addressUnit 'nibble'") as info:
        resolve_addresses(doc)
    assert info.value.line == line_of(doc, "<dia:Description")


def test_no_addressing_in_force_is_refused():
    doc = (HEAD + f'<dia:Description xmlns="{GBSD_NS}" xsi:type="gbsd:gBSDType">\n'
           '<gBSDUnit start="0" length="1"/>\n</dia:Description></dia:DIA>').encode()
    with pytest.raises(GbsdToBinError, match="no addressUnit in force"):
        gbsd_to_bin(doc, STREAM)


def test_resolve_checks_addressing_too():
    doc = gbsd('<gBSDUnit syntacticalLabel="X" length="1"/>\n')
    with pytest.raises(GbsdToBinError, match="no start in Absolute mode") as info:
        resolve_addresses(doc)
    assert info.value.line == line_of(doc, 'syntacticalLabel="X"')


@pytest.mark.parametrize("doctype", [
    '<!DOCTYPE dia:DIA [<!ENTITY x SYSTEM "file:///etc/hostname">]>\n',
    '<!DOCTYPE dia:DIA [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>\n',
    '<!DOCTYPE dia:DIA SYSTEM "http://example.invalid/dia.dtd">\n',
], ids=["external-entity", "entity-expansion", "external-dtd"])
def test_a_doctype_is_refused_by_the_hardened_parser(doctype):
    body = '<gBSDUnit start="0" length="1"/>' + param("count", 1, "bs1:b8", "&x;")
    doc = gbsd(body).replace(b"<dia:DIA", doctype.encode() + b"<dia:DIA", 1)
    for call in (lambda: gbsd_to_bin(doc, STREAM), lambda: resolve_addresses(doc)):
        with pytest.raises(GbsdToBinError, match="DOCTYPE") as info:
            call()
        assert info.value.line == 2


@pytest.mark.parametrize("doc,bitstream,message", [
    (b"<gBSD", STREAM, "not well-formed XML"),
    (b'<root><other start="0"/></root>', STREAM, "not a gBSD"),
    ((HEAD + 2 * f'<dia:Description xmlns="{GBSD_NS}" addressUnit="byte" addressMode='
      '"Absolute"><gBSDUnit start="0" length="1"/></dia:Description>\n'
      + '</dia:DIA>').encode(), STREAM, r"2 gBSD descriptions \(lines 7, 8\)"),
    (f'<gBSDUnit xmlns="{GBSD_NS}" start="0" length="1"/>'.encode(), STREAM,
     "expected a description"),
    (gbsd('<gBSDUnit start="0" length="1">' + param("n", 1, "bs1:b8", 1).replace(
        "</Parameter>", '<gBSDUnit start="1" length="1"/></Parameter>') + "</gBSDUnit>"),
     STREAM, "gBSDUnit at line 8: inside 'Parameter'"),
    (gbsd('<gBSDUnit start="0" length="2"><x:ext xmlns:x="urn:x"><gBSDUnit start="0" '
          'length="1"/></x:ext></gBSDUnit>'), STREAM, "gBSDUnit at line 8: inside 'ext'"),
    ("<gBSD/> as a str", STREAM, "expected the gBSD as bytes"),
    (gbsd('<gBSDUnit start="0" length="1"/>'), "a str", "expected the bitstream as bytes"),
], ids=["syntax", "not-gbsd", "two-descriptions", "unit-root", "unit-in-parameter",
        "unit-in-foreign-element", "str-doc", "str-bitstream"])
def test_unusable_inputs_are_refused(doc, bitstream, message):
    with pytest.raises(GbsdToBinError, match=message):
        gbsd_to_bin(doc, bitstream)


def test_the_shipped_writer_output_is_read(tmp_path):
    from facecast.codec.gbsd import Parameter, Unit, gbsd_bytes

    doc = gbsd_bytes([Unit(":SP:Header", 0, 8, "header",
                           [Unit(":SP:Magic", 0, 2), Parameter("fields", 2, 0x0035),
                            Unit(":SP:Session", 4, 4)]),
                      Unit(":SP:Body", 8, 10, "body")], bitstream_uri=str(tmp_path / "x.bin"))
    assert gbsd_to_bin(doc, STREAM) == pack(header(count=3, flags=5) + packets(0, 1, 2, 3)
                                            + PAD + TRAILER)


def test_the_widest_values_at_an_unaligned_position():
    doc = gbsd(f"""\
<gBSDUnit syntacticalLabel="t" addressUnit="bit" start="0" length="3">
  {param("a", 3, "bs1:b3", 5)}
</gBSDUnit>
<gBSDUnit syntacticalLabel="w" start="0" length="24">
  {param("u64", 8, "xs:unsignedLong", 2**64 - 1)}
  {param("i64", 8, "xs:long", -2**63)}
  {param("i32", 4, "xs:int", -1)}
  {param("u32", 4, "bs1:b32", 0)}
</gBSDUnit>
""")
    expected = pack([(5, 3), (2**64 - 1, 64), (2**63, 64), (2**32 - 1, 32), (0, 32)])
    assert gbsd_to_bin(doc, STREAM + bytes(6)) == expected


def test_a_bitstream_memoryview_is_read_as_its_bytes():
    from array import array

    doc = gbsd('<gBSDUnit start="1" length="3"/>\n<gBSDUnit start="7" length="1"/>\n')
    words = array("H", [0x0102, 0x0304, 0x0506, 0x0708])
    assert gbsd_to_bin(doc, memoryview(words)) == words.tobytes()[1:4] + words.tobytes()[7:8]
    strided = memoryview(STREAM)[::2]
    assert gbsd_to_bin(doc, strided) == STREAM[2:8:2] + STREAM[14:15]
