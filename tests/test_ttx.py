"""facecast ttx (docs/ttx.md): .fdp and .fba streams as XML and back, bit for bit; the XML's
values read by the standard's rules agree with what the independent decoder and the face say;
a malformed .ttx is one line with its file and line, exit 2, nothing written."""

from __future__ import annotations

import struct
import warnings
import zlib

import numpy as np
import pytest
from lxml import etree

from facecast.cli import main
from facecast.codec.fap_text import read_fap
from facecast.codec.fba import decode_fba, encode_fba, encode_scalable
from facecast.codec.fba.scalable.layout import read_unit_header
from facecast.codec.fdp import write_fdp
from facecast.codec.fdp.layout import BLOCK, LEVEL, MAGIC, UNIT_KINDS
from facecast.codec.ttx import TtxError, compile_ttx, dump_ttx, schema
from facecast.codec.ttx.fba import fba_root
from facecast.codec.ttx.fdp import BLOCK_KINDS, Array, Group, Scalar, fdp_root
from facecast.errors import FacecastError
from facecast.mpeg4.faps import QUANT_STEPS
from facecast.xml_safety import schema_errors
from tests.conftest import REPO, SHARED, shared_path
from tests.faces import animated_default_face
from tests.test_fdp_stream import handmade, with_positions

VECTOR_DIR = SHARED / "data" / "fba"
VECTORS = sorted(VECTOR_DIR.glob("*.fba")) if VECTOR_DIR.is_dir() else []
OWN_VECTORS = sorted((REPO / "conformance_tests" / "vectors").glob("*.fba"))


def round_trip(data: bytes, kind: str) -> bytes:
    """The dump of ``data``, after checking it is valid, compiles to the same bytes and dumps
    again to the same XML."""
    xml = dump_ttx(data, "x")
    root = etree.fromstring(xml)
    assert root.tag == kind and root.get("ttx") == "1"
    assert schema_errors(schema(kind), root) == []
    back, got = compile_ttx(xml, "x.ttx")
    assert got == kind
    assert back == data, "binary -> XML -> binary is not bit-exact"
    assert dump_ttx(back, "x") == xml, "XML -> binary -> XML is not identical"
    return xml


@pytest.fixture(scope="module")
def scalable():

    face, _ = animated_default_face(500)
    return handmade(face, (0.2, 0.5, 1.0))


@pytest.fixture(scope="module")
def fdp_stream(scalable):
    return write_fdp(scalable)[0]


@pytest.fixture(scope="module")
def anger():
    if not VECTORS:
        pytest.skip(f"{VECTOR_DIR} is absent: the shared conformance vectors are not here")
    return VECTOR_DIR / "anger-q1.fba"


# ------------------------------------------------------------------ .fdp
@pytest.mark.parametrize("deflate", [True, False], ids=["deflated", "stored"])
def test_fdp_round_trip_is_bit_exact(scalable, deflate):
    data = write_fdp(scalable, deflate)[0]
    xml = round_trip(data, "fdp")
    codings = {el.get("coding") for el in etree.fromstring(xml).iter("block")}
    assert codings == ({"deflated", "stored"} & codings if deflate else {"stored"})


def test_fdp_dump_says_what_the_face_holds(scalable, fdp_stream):
    """Header and level records by name; each block's position codes read by the format's rule
    (min + code x (max - min) / 65535) are the face's vertices within half a step."""
    root = fdp_root(fdp_stream)
    head = root.find("header")
    face = scalable.face
    assert int(head.get("nLevels")) == scalable.n_levels
    assert int(head.get("nMeshes")) == len(face.meshes) and head.get("name") == face.name
    for k, rec in enumerate(root.find("levels")):
        assert int(rec.get("triangles")) == scalable.n_triangles(k)
        assert int(rec.get("vertices")) == scalable.n_vertices(k)
    box = head.find("box")
    lo = np.array(box.get("min").split(), np.float64)
    hi = np.array(box.get("max").split(), np.float64)
    step = (hi - lo) / 65535
    names = list(face.meshes)
    got = {name: [] for name in names}
    offsets = []
    for block in root.iter("block"):
        offsets.append(int(block.get("offset")))
        codes = np.array(block.find("positions").text.split(), np.int64).reshape(-1, 3)
        assert block.get("index_width") in ("1", "2", "4")
        assert len(codes) == int(block.get("vertices"))
        got[names[int(block.get("mesh"))]].append(lo + codes * step)
    for name in names:
        pos = np.concatenate(got[name])
        assert np.all(np.abs(pos - face.meshes[name].vertices) <= step / 2 + 1e-9)
    for at in offsets:  # each block's offset attribute points at its header in the stream
        level, mesh, coding, _n = BLOCK.unpack_from(fdp_stream, at)
        assert coding in (0, 1) and mesh < len(names)


def test_fdp_block_kinds_are_the_layout_table_and_the_schema_names_them():
    """The dump is driven by layout.UNIT_KINDS: every kind there is a kind here with its body's
    fields in order, and the schema declares each field (a new kind needs a schema type)."""
    xsd = etree.parse(str(REPO / "facecast" / "schemas" / "ttx-fdp.xsd"))
    ns = {"xs": "http://www.w3.org/2001/XMLSchema"}
    assert [k.label for k in BLOCK_KINDS] == list(UNIT_KINDS)
    for kind in BLOCK_KINDS:
        body = UNIT_KINDS[kind.label][3]
        assert [getattr(f, "name", None) or f.tag for f in kind.fields] == [b[0] for b in body]
        where = f"//xs:complexType[@name='{kind.tag}']"
        elements = set(xsd.xpath(f"{where}//xs:element/@name", namespaces=ns))
        attributes = set(xsd.xpath(f"{where}/xs:attribute/@name", namespaces=ns))
        assert {f.tag for f in kind.fields if isinstance(f, (Array, Group))} <= elements
        assert {f.name for f in kind.fields if isinstance(f, Scalar)} <= attributes
        assert {n for n in kind.names if n not in ("tag", "length")} <= attributes


def test_fdp_position_blocks_round_trip_and_hold_the_level_positions(scalable):
    """A stream with levels placed on their own: its position blocks are dumped too, and
    their code differences added to the in-place codes (mod 65536) are the level's positions
    quantised over the box, within half a step."""
    placed = with_positions(scalable)
    data = write_fdp(placed)[0]
    xml = round_trip(data, "fdp")
    root = etree.fromstring(xml)
    blocks = root.findall("positionsBlock")
    assert blocks and all(int(b.get("level")) < scalable.n_levels - 1 for b in blocks)
    box = root.find("header/box")
    lo = np.array(box.get("min").split(), np.float64)
    hi = np.array(box.get("max").split(), np.float64)
    step = (hi - lo) / 65535
    names = list(scalable.face.meshes)
    codes = {m: [] for m in range(len(names))}
    for el in root:
        m = el.get("mesh")
        if el.tag == "block":
            codes[int(m)].append(np.array((el.find("positions").text or "").split(), np.int64))
        elif el.tag == "positionsBlock":
            k, m = int(el.get("level")), int(m)
            base = np.concatenate(codes[m]).reshape(-1, 3)
            diff = np.array((el.find("code_differences").text or "").split(), np.int64)
            got = lo + ((base + diff.reshape(-1, 3)) % 65536) * step
            want = placed.levels[names[m]].positions[k]
            assert np.all(np.abs(got - want) <= step / 2 + 1e-9)


def test_fdp_foreign_deflate_and_nan_payload_survive(fdp_stream):
    """A block deflated by another zlib setting keeps its bytes; a float that is a NaN with a
    payload is written as its bits."""
    data = bytearray(fdp_stream)
    name_len = struct.unpack_from("<H", data, len(MAGIC) + 28)[0]
    levels_at = len(MAGIC) + 28 + 2 + name_len
    struct.pack_into("<I", data, levels_at + 12, 0x7FC00123)  # level 0's Hausdorff: NaN payload
    root = fdp_root(bytes(data))
    blocks = list(root.iter("block"))
    at = int(next(b for b in blocks if b.get("coding") == "deflated").get("offset"))
    level, mesh, coding, n = BLOCK.unpack_from(data, at)
    body = zlib.decompress(bytes(data[at + BLOCK.size:at + BLOCK.size + n]))
    other = zlib.compress(body, 1)
    assert other != zlib.compress(body, 6)
    patched = bytes(data[:at]) + BLOCK.pack(level, mesh, coding, len(other)) + other \
        + bytes(data[at + BLOCK.size + n:])
    xml = round_trip(patched, "fdp")
    assert b'hausdorff="0x7fc00123"' in xml
    assert xml.count(b"<deflated>") == 1
    assert LEVEL.size == 16


# ------------------------------------------------------------------ .fba
@pytest.mark.parametrize("path", VECTORS + OWN_VECTORS, ids=[p.name for p in VECTORS
                                                              + OWN_VECTORS])
def test_fba_vectors_round_trip_bit_exact(path):
    data = path.read_bytes()
    xml = round_trip(data, "fba")
    assert b"raw=" not in xml  # every arithmetic segment re-encodes from its symbols


@pytest.mark.parametrize("path", VECTORS, ids=[p.name for p in VECTORS])
def test_fba_values_follow_the_standard_and_match_the_independent_decoder(path):
    """Intra levels times QP x fap_quant, plus the predicted frames' level differences, give
    the low-level values of the independent decoder's .expected.fap; FAP 1's selects and blend
    level (times fap_quant) and FAP 2's intensities likewise."""
    expected = read_fap(path.with_name(path.stem + ".expected.fap"))
    root = fba_root(path.read_bytes())
    qp = np.asarray(QUANT_STEPS, np.int64)
    level = np.zeros(68, np.int64)
    vis, exp = np.zeros(3, np.int64), np.zeros(4, np.int64)
    mask = np.zeros(68, bool)
    q = 0
    frames = [el for el in root if el.tag == "frame"]
    assert len(frames) == expected.n_frames
    bounds = [0, 2, 18, 30, 38, 42, 47, 50, 60, 64, 68]  # groups 1..10 (the spec's)
    for k, frame in enumerate(frames):
        intra = frame.get("intra") == "1"
        plane = frame.find("plane")
        if plane is not None:
            q = int(plane.get("fapQuant"))
            bits = []
            for g, grp in enumerate(plane.findall("group")):
                kind, size = int(grp.get("type")), bounds[g + 1] - bounds[g]
                bits += ([int(b) for b in grp.text.split()] if kind in (1, 2)
                         else [int(kind == 3)] * size)
            mask = np.array(bits, bool)
        low = np.flatnonzero(mask[2:]) + 2
        codes = np.array(frame.find("low").text.split(), np.int64)
        level[low] = codes if intra else level[low] + codes
        assert np.array_equal(mask, expected.mask[k])
        assert np.array_equal(level[low] * qp[low] * q, expected.values[k, low]), k
        if mask[0]:
            f = frame.find("fap1")
            codes = np.array(f.text.split(), np.int64)
            vis = codes if intra else vis + codes
            assert list(expected.visemes[k]) == [vis[0], vis[1], vis[2] * q, int(f.get("def"))]
        if mask[1]:
            f = frame.find("fap2")
            codes = np.array(f.text.split(), np.int64)
            exp = codes if intra else exp + codes
            assert list(expected.expressions[k][:4]) == [exp[0], exp[1] * q, exp[2], exp[3] * q]


@pytest.fixture(scope="module")
def sequence():
    return read_fap(shared_path("data", "fap", "xface", "joy.fap"))


@pytest.mark.parametrize("options", [
    {"fap_quant": 1}, {"fap_quant": 3, "intra_period": 7, "plane_start_codes": True},
    {"coding": "dct", "fap_quant": 2}, {"coding": "dct", "intra_period": 20,
                                        "plane_start_codes": True}],
    ids=["arith", "arith-i7-planes", "dct", "dct-i20-planes"])
def test_fba_encoder_streams_round_trip(sequence, options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = encode_fba(sequence, **options)
    assert b"raw=" not in round_trip(data, "fba")


@pytest.mark.parametrize("options", [{}, {"coding": "dct", "fap_quant": 3, "segment_frames": 20},
                                     {"temporal": False, "segment_frames": 33}],
                         ids=["arith-temporal", "dct", "one-temporal-layer"])
def test_fba_scalable_units_round_trip_as_symbols(sequence, options):
    seq = sequence
    mask = seq.mask.copy()
    fap = int(np.flatnonzero(mask[0][2:])[0]) + 2
    mask[::3, fap] = False  # a FAP whose presence varies inside the units
    seq = type(seq)(np.where(mask, seq.values, 0.0), mask, seq.fps, seq.name,
                    visemes=seq.visemes, expressions=seq.expressions)
    data = encode_scalable(seq, **options)[0]
    root = etree.fromstring(round_trip(data, "fba"))
    assert root.get("layout") == "scalable"
    assert len(root.findall("layer")) == int(root.find("header").get("nLayers"))
    units = root.findall("unit")
    assert units and all(len(u) for u in units)  # every unit as symbols, none kept as hex
    assert any(u.get("varies") == "1" for u in units)
    if options.get("coding") != "dct":
        # A base unit's channel: its intra level, then each delta added (DPCM), times QP x q.
        q = int(root.find("header").get("fapQuant"))
        seg = int(root.find("header").get("segmentFrames"))
        n_t = int(root.find("header").get("nTemporal"))
        decoded = decode_fba(data)
        layer_of = {i: lay for i, lay in enumerate(root.findall("layer"))}
        idents = {int(lay.get("region")) * 8 + int(lay.get("level")) * 2
                  + int(lay.get("temporal")): lay for lay in layer_of.values()}
        checked = 0
        for u in units:
            if idents[int(u.get("layer"))].get("temporal") != "0" or u.get("varies") != "0":
                continue
            rows = np.arange(int(u.get("segment")) * seg, min(decoded.n_frames,
                             (int(u.get("segment")) + 1) * seg), n_t)
            for ch in u.findall("channel"):
                c = int(ch.get("c"))
                if c >= 68:
                    continue
                deltas = np.array((ch.text or "").split(), np.int64)
                col = int(ch.get("intra").split()[0]) + np.concatenate(([0], np.cumsum(deltas)))
                assert np.array_equal(col * QUANT_STEPS[c] * q, decoded.values[rows, c])
                checked += 1
        assert checked


def test_a_scalable_unit_kept_as_hex_compiles_to_its_bytes(sequence):
    data = encode_scalable(sequence, segment_frames=40)[0]
    root = fba_root(data)
    unit = root.find("unit")
    start = int(unit.get("offset"))
    first = etree.fromstring(dump_ttx(data)).find("unit")
    assert first is not None
    for c in list(unit):
        unit.remove(c)
    for name in ("varies", "usesBase"):
        del unit.attrib[name]
    framing = read_unit_header(data, start, None)
    unit.set("length", str(framing.length))
    unit.text = data[framing.body:framing.end].hex()
    back, _ = compile_ttx(etree.tostring(root))
    assert back == data


def test_an_edited_value_is_coded_again(anger, tmp_path):
    """Compile codes the symbols (it does not copy bits): one intra level changed by one step
    decodes to the value one quantiser step away, every other value as before."""
    data = anger.read_bytes()
    xml = dump_ttx(data).decode()
    start = xml.index("<low>") + len("<low>")
    words = xml[start:xml.index("</low>", start)].split()
    words[0] = str(int(words[0]) + 1)
    edited = xml[:start] + " ".join(words) + xml[xml.index("</low>", start):]
    back, _ = compile_ttx(edited.encode())
    before, after = decode_fba(data), decode_fba(back)
    fap = int(np.flatnonzero(before.mask[0][2:])[0]) + 2
    diff = after.values - before.values
    assert diff[0, fap] == QUANT_STEPS[fap]  # fap_quant 1
    assert np.count_nonzero(diff[0]) == 1


def test_a_segment_another_encoder_terminated_keeps_its_bits(anger):
    """A low-level segment whose last bit differs but decodes to the same symbols (another
    termination) is kept as raw bits: the round trip stays exact and decodes the same."""
    data = anger.read_bytes()
    bits = np.unpackbits(np.frombuffer(data, np.uint8))
    frames = [el for el in fba_root(data) if el.tag == "frame"]
    reference = decode_fba(data)
    for k in range(1, min(40, len(frames) - 1)):
        end = int(frames[k + 1].get("bit"))  # the low segment ends the predicted frame
        flipped = bits.copy()
        flipped[end - 1] ^= 1
        other = np.packbits(flipped).tobytes()
        try:
            seq = decode_fba(other)
        except Exception:  # noqa: BLE001 - most flips are damage; look for one that is not
            continue
        if np.array_equal(seq.values, reference.values) and seq.n_frames == reference.n_frames:
            xml = round_trip(other, "fba")
            assert xml.count(b"raw=") == 1
            return
    pytest.fail("no alternative termination found in the first 40 frames")


# ------------------------------------------------------------------ the command
def test_command_round_trip_beside_the_input_and_info(tmp_path, anger, fdp_stream, capsys):
    fba = tmp_path / "anger.fba"
    fba.write_bytes(anger.read_bytes())
    assert main(["ttx", str(fba)]) == 0
    ttx = tmp_path / "anger.ttx"
    assert ttx.is_file()
    assert main(["ttx", str(ttx), "-o", str(tmp_path / "again.fba"), "-q"]) == 0
    assert (tmp_path / "again.fba").read_bytes() == fba.read_bytes()
    fdp = tmp_path / "face.fdp"
    fdp.write_bytes(fdp_stream)
    assert main(["ttx", str(fdp), "-o", str(tmp_path / "face.ttx")]) == 0
    (tmp_path / "face.fdp").unlink()
    assert main(["ttx", str(tmp_path / "face.ttx")]) == 0
    assert (tmp_path / "face.fdp").read_bytes() == fdp_stream
    capsys.readouterr()
    assert main(["info", str(ttx)]) == 0
    out = capsys.readouterr().out
    assert "TTX dump of an .fba bitstream" in out and f"{len(fba.read_bytes()):,} bytes" in out
    assert main(["ttx", str(ttx), "-o", str(tmp_path / "wrong.fdp")]) == 2
    assert not (tmp_path / "wrong.fdp").exists()


@pytest.fixture(scope="module")
def anger_xml(anger):
    return dump_ttx(anger.read_bytes()).decode()


def _first(xml: str, tag: str) -> tuple[int, int]:
    start = xml.index(f"<{tag}>") + len(tag) + 2
    return start, xml.index(f"</{tag}>", start)


def _replace_first_word(xml: str, at: int, word: str) -> str:
    first = xml[at:].split()[0]
    i = xml.index(first, at)
    return xml[:i] + word + xml[i + len(first):]


def _bad_cases(anger_xml: str, fdp_xml: str) -> dict[str, tuple[str, str]]:
    s, e = _first(anger_xml, "low")
    words = anger_xml[s:e].split()
    line = anger_xml[:s].count("\n") + 1
    p, _q = _first(fdp_xml, "positions")
    fline = fdp_xml[:p].count("\n") + 1
    return {
        "wrong element": (anger_xml[:s - 5] + "<lowish>" + anger_xml[s:e] + "</lowish>"
                          + anger_xml[e + 6:], f":{line}:"),
        "code out of range": (anger_xml[:s] + " ".join(["99999"] + words[1:]) + anger_xml[e:],
                              f":{line}: <low>"),
        "count disagrees": (anger_xml[:s] + " ".join(words[1:]) + anger_xml[e:],
                            f":{line}: <low>"),
        "fdp count disagrees": (fdp_xml[:p] + "7 " + fdp_xml[p:], f":{fline}: <positions>"),
        "fdp code out of range": (_replace_first_word(fdp_xml, p, "65536"),
                                  f":{fline}: <positions>"),
        "doctype": ('<?xml version="1.0"?>\n<!DOCTYPE fdp [<!ENTITY a "b">]>\n'
                    '<fdp ttx="1" version="1">&a;</fdp>\n', ":2:"),
    }


def test_malformed_ttx_is_one_line_exit_2_nothing_written(tmp_path, anger_xml, fdp_stream,
                                                          capsys):
    fdp_xml = dump_ttx(fdp_stream).decode()
    for name, (text, where) in _bad_cases(anger_xml, fdp_xml).items():
        bad = tmp_path / "bad.ttx"
        bad.write_text(text)
        out = tmp_path / "out.bin"
        capsys.readouterr()
        assert main(["ttx", str(bad), "-o", str(out)]) == 2, name
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith(f"facecast: error: {bad}{where}"), (name, err)
        assert not out.exists(), name
        with pytest.raises(TtxError) as info:
            compile_ttx(text.encode(), "bad.ttx")
        assert info.value.line is not None, name


@pytest.mark.parametrize("path", VECTORS[:2] + OWN_VECTORS[:3], ids=[p.name for p in VECTORS[:2]
                                                                     + OWN_VECTORS[:3]])
def test_damaged_streams_are_an_error_or_round_trip(path):
    """A stream cut short or with a bit flipped is dumped exactly (when it is still a stream)
    or refused with facecast's error naming the file; never another exception."""
    data = path.read_bytes()
    rng = np.random.default_rng(5)
    cases = [data[:c] for c in (1, 4, 16, len(data) // 3, len(data) // 2, len(data) - 1)]
    for at in rng.integers(0, len(data), 12):
        flipped = bytearray(data)
        flipped[at] ^= 1 << int(rng.integers(8))
        cases.append(bytes(flipped))
    for case in cases:
        try:
            xml = dump_ttx(case, path.name)
        except FacecastError as exc:
            assert path.name in str(exc)
            continue
        assert compile_ttx(xml)[0] == case


def test_a_ttx_cut_short_is_an_error_naming_the_file(anger_xml, tmp_path, capsys):
    data = anger_xml.encode()
    for cut in (1, 9, 60, len(data) // 2, len(data) - 3):
        target = tmp_path / "cut.ttx"
        target.write_bytes(data[:cut])
        capsys.readouterr()
        assert main(["info", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"facecast: error: {target}") and len(err.splitlines()) == 1
