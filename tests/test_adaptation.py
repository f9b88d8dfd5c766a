"""The adaptation engine: adapting the scalable stream to a decision decodes to the same FAP
values as reducing the animation to that LoA and frame rate directly and encoding it; the
decision, the stylesheet and gBSDtoBin are checked on the way."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pytest
from lxml import etree

from facecast.adaptation.aqos import compute_aqos
from facecast.adaptation.decision import aqos_from_xml, aqos_to_xml, decide
from facecast.adaptation.engine import AdaptationError, adapt, default_ucd, parse_loa
from facecast.adaptation.loa import reduce_to_loa
from facecast.adaptation.transform import StylesheetError, user_stylesheet
from facecast.codec.fba import decode_fba, encode_fba
from facecast.codec.fba.scalable import decode_scalable, encode_scalable
from facecast.codec.gbsd import GBSD_NS, gbsd_bytes
from facecast.errors import FacecastError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.loa import ADAPTABLE, LEVELS, REGIONS, loa_mask
from tests.conftest import all_faps_sequence, run_here


@dataclass(frozen=True)
class _Ctx:
    """A usage environment with chosen inputs (the UED reader is tested on its own)."""

    bandwidth: float = float("inf")
    budget: float = float("inf")
    emphasis: float = 1.0
    region_of_interest: tuple[int, ...] = ()

    def inputs(self) -> dict[str, float]:
        return {"BANDWIDTH": self.bandwidth, "PROCESSING_BUDGET": self.budget,
                "ANIMATION_EMPHASIS": self.emphasis}


def _all_faps(n: int = 201, seed: int = 7) -> FapSequence:
    return all_faps_sequence(n, seed)


@pytest.fixture(scope="module")
def stream():
    seq = _all_faps()
    data, units = encode_scalable(seq, segment_frames=50)
    return seq, data, gbsd_bytes(units), aqos_to_xml(compute_aqos(data))


def _direct(seq: FapSequence, levels, half: bool) -> FapSequence:
    """Reduce the animation itself, then encode it with the plain encoder and decode it."""
    red = reduce_to_loa(seq, levels)
    if half:
        red = FapSequence(red.values[::2], red.mask[::2], red.fps / 2, red.name,
                          visemes=red.visemes[::2], expressions=red.expressions[::2])
    return decode_fba(encode_fba(red))


def _same(got: FapSequence, want: FapSequence) -> None:
    assert got.n_frames == want.n_frames
    assert got.fps == pytest.approx(want.fps)
    assert np.array_equal(got.mask, want.mask)
    assert np.array_equal(got.values, want.values)
    assert np.array_equal(got.visemes, want.visemes)
    assert np.array_equal(got.expressions, want.expressions)


@pytest.mark.parametrize("half", [False, True], ids=["full-rate", "half-rate"])
@pytest.mark.parametrize("level", LEVELS)
@pytest.mark.parametrize("region", ADAPTABLE, ids=[REGIONS[r] for r in ADAPTABLE])
def test_each_region_level_and_rate_equals_reducing_directly(stream, region, level, half):
    seq, data, gbsd, aqos = stream
    fps = 12.5 if half else 25.0
    out = adapt(data, gbsd, _Ctx(), aqos=aqos, loa={region: level}, fps=fps)
    assert out.decision.values[f"LOA_{REGIONS[region]}"] == LEVELS.index(level)
    _same(decode_scalable(out.bitstream), _direct(seq, {region: level}, half))


def test_mixed_levels_equal_reducing_directly(stream):
    seq, data, gbsd, aqos = stream
    rng = np.random.default_rng(3)
    combos = list(itertools.product(range(4), repeat=len(ADAPTABLE)))
    for k in rng.choice(len(combos), 12, replace=False):
        levels = {REGIONS[r]: LEVELS[i] for r, i in zip(ADAPTABLE, combos[k], strict=True)}
        for half in (False, True):
            out = adapt(data, gbsd, _Ctx(), aqos=aqos, loa=levels, fps=12.5 if half else 25)
            _same(decode_scalable(out.bitstream), _direct(seq, levels, half))


def test_the_adapted_gbsd_describes_the_adapted_stream(stream):
    seq, data, gbsd, aqos = stream
    first = adapt(data, gbsd, _Ctx(), aqos=aqos, loa="medium", fps=25)
    doc = etree.fromstring(first.gbsd)
    units = doc.findall(f".//{{{GBSD_NS}}}gBSDUnit")
    ends = [int(u.get("start")) + int(u.get("length")) for u in units]
    assert max(ends) == len(first.bitstream)
    # adapting again, from the adapted stream and its gBSD, works and goes further (its AQoS
    # is measured: the full stream's describes another stream and is refused)
    with pytest.raises(AdaptationError, match="another stream"):
        adapt(first.bitstream, first.gbsd, _Ctx(), aqos=aqos, loa="verylow")
    second = adapt(first.bitstream, first.gbsd, _Ctx(), loa="verylow", fps=12.5)
    _same(decode_scalable(second.bitstream), _direct(seq, "verylow", True))


def test_sizes_fall_with_the_level(stream):
    seq, data, gbsd, aqos = stream
    sizes = [len(adapt(data, gbsd, _Ctx(), aqos=aqos, loa=lv, fps=25).bitstream)
             for lv in reversed(LEVELS)]
    assert sizes[0] == len(data) and sizes == sorted(sizes, reverse=True)
    assert len(adapt(data, gbsd, _Ctx(), aqos=aqos, fps=12.5).bitstream) < 0.7 * len(data)


def test_the_decision_respects_the_limits_and_explains(stream):
    seq, data, gbsd, aqos_xml = stream
    aqos = aqos_from_xml(aqos_xml)
    full = decide(aqos, default_ucd(), {**_Ctx().inputs(), **_weights()})
    assert full.feasible and all(v == 3 for k, v in full.values.items() if k.startswith("LOA"))
    assert full.values["FPS"] == 25
    bitrate = full.outputs["BITRATE"]
    tight = decide(aqos, default_ucd(), {**_Ctx(bandwidth=0.6 * bitrate).inputs(),
                                         **_weights()})
    assert tight.feasible and tight.outputs["BITRATE"] <= 0.6 * bitrate
    assert tight.outputs["QUALITY"] < full.outputs["QUALITY"]
    text = "\n".join(tight.explanation)
    assert "breaks bandwidth" in text and "rejects" in text
    none = decide(aqos, default_ucd(), {**_Ctx(bandwidth=1.0).inputs(), **_weights()})
    assert not none.feasible and "lowest point" in none.explanation[0]
    assert all(v == 0 for k, v in none.values.items() if k.startswith("LOA"))


def test_a_region_of_interest_is_kept_higher(stream):
    seq, data, gbsd, aqos_xml = stream
    aqos = aqos_from_xml(aqos_xml)
    base = decide(aqos, default_ucd(), {**_Ctx().inputs(), **_weights()}).outputs["BITRATE"]
    plain = decide(aqos, default_ucd(), {**_Ctx(bandwidth=0.55 * base).inputs(), **_weights()})
    roi = decide(aqos, default_ucd(), {**_Ctx(bandwidth=0.55 * base).inputs(),
                                       **_weights(eyebrows=4.0)})
    assert roi.values["LOA_eyebrows"] >= plain.values["LOA_eyebrows"]
    assert roi.values != plain.values


def _weights(**over: float) -> dict[str, float]:
    return {f"W_{REGIONS[r]}": over.get(REGIONS[r], 1.0) for r in ADAPTABLE}


def test_overrides_are_checked(stream):
    seq, data, gbsd, aqos = stream
    assert parse_loa("jaw=high, eyes=low") == {"jaw": "high", "eyes": "low"}
    with pytest.raises(Exception, match="unknown level"):
        parse_loa("jaw=huge")
    with pytest.raises(Exception, match="unknown face region"):
        parse_loa("mouth=high")
    with pytest.raises(FacecastError, match="12.5"):
        adapt(data, gbsd, _Ctx(), aqos=aqos, fps=10)
    with pytest.raises(FacecastError, match="always sent"):
        adapt(data, gbsd, _Ctx(), aqos=aqos, loa={"head": "low"})


def test_a_plain_stream_is_refused_with_advice():
    from facecast.codec.fba.plain import plain_units

    seq = _all_faps(40)
    data = encode_fba(seq, plane_start_codes=True)
    # the library says what to do in its own words; the command names the flag
    # (tests/test_cli.py, test_library_errors_are_worded_by_the_command)
    with pytest.raises(AdaptationError, match="encode it in the scalable layout"):
        adapt(data, gbsd_bytes(plain_units(data, 10)), _Ctx())


def test_a_gbsd_of_another_stream_is_refused(stream):
    seq, data, gbsd, aqos = stream
    other, units = encode_scalable(_all_faps(201, seed=8), segment_frames=50)
    with pytest.raises(AdaptationError, match="does not"):
        adapt(other, gbsd, _Ctx(), aqos=aqos)
    with pytest.raises(AdaptationError, match="does not match|does not describe"):
        adapt(data[:-10], gbsd, _Ctx(), aqos=aqos)


def test_bitstream_uri_is_never_opened(stream, tmp_path):
    seq, data, gbsd, aqos = stream
    doc = etree.fromstring(gbsd)
    doc[0].set("bitstreamURI", "file:///etc/passwd")
    out = adapt(data, etree.tostring(doc), _Ctx(), aqos=aqos, loa="low")
    assert decode_scalable(out.bitstream).n_frames == seq.n_frames


@pytest.mark.parametrize("bad", [
    b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY x SYSTEM "file:///etc/passwd">]><d>&x;</d>',
    b'<?xml version="1.0"?><!DOCTYPE d [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;&a;">]>'
    b'<d>&b;</d>',
    b"<not-xml",
])
def test_hostile_gbsd_is_refused(stream, bad):
    seq, data, gbsd, aqos = stream
    with pytest.raises(AdaptationError):
        adapt(data, bad, _Ctx(), aqos=aqos)


_XSL = ('<xsl:stylesheet version="1.0" xmlns:xsl="http://www.w3.org/1999/XSL/Transform">'
        '{body}<xsl:template match="/"><xsl:copy-of select="{select}"/></xsl:template>'
        '</xsl:stylesheet>')


@pytest.mark.parametrize(("body", "select", "message"), [
    ("", "document('/etc/passwd')", "document()"),
    ('<xsl:include href="other.xsl"/>', ".", "xsl:include"),
    ('<xsl:import href="http://example.invalid/x.xsl"/>', ".", "xsl:import"),
])
def test_hostile_stylesheets_are_refused(tmp_path, body, select, message):
    path = tmp_path / "evil.xsl"
    path.write_text(_XSL.format(body=body, select=select))
    with pytest.raises(StylesheetError, match=message):
        user_stylesheet(path)


def test_a_user_stylesheet_runs_without_file_access(stream, tmp_path):
    seq, data, gbsd, aqos = stream
    sneaky = tmp_path / "sneaky.xsl"  # builds the document() call at run time
    sneaky.write_text(
        '<xsl:stylesheet version="1.0" xmlns:xsl="http://www.w3.org/1999/XSL/Transform">'
        '<xsl:template match="/"><xsl:variable name="f" select="concat(\'docu\', \'ment\')"/>'
        '<xsl:copy-of select="."/></xsl:template></xsl:stylesheet>')
    out = adapt(data, gbsd, _Ctx(), aqos=aqos, stylesheet=sneaky)  # identity: same stream
    assert out.bitstream == data


def test_out_of_range_units_are_refused(stream):
    seq, data, gbsd, aqos = stream
    doc = etree.fromstring(gbsd)
    last = doc.findall(f".//{{{GBSD_NS}}}gBSDUnit")[-1]
    last.set("length", str(int(last.get("length")) + 1000))
    with pytest.raises(AdaptationError, match="does not match|passes the end|past"):
        adapt(data, etree.tostring(doc), _Ctx(), aqos=aqos)


def test_the_aqos_round_trips_and_measures_the_stream(stream):
    seq, data, gbsd, aqos_xml = stream
    aqos = aqos_from_xml(aqos_xml)
    assert aqos_to_xml(aqos) == aqos_xml
    env_full = decide(aqos, default_ucd(), {**_Ctx().inputs(), **_weights()})
    assert env_full.outputs["BITRATE"] == pytest.approx(len(data) * 8 / seq.duration)
    assert env_full.outputs["COST"] == pytest.approx(seq.mask.sum() / seq.duration)
    assert env_full.outputs["QUALITY"] == pytest.approx(1.0)
    keep = loa_mask("verylow")
    low = decide(aqos, default_ucd(), {**_Ctx().inputs(), **_weights()},
                 {f"LOA_{REGIONS[r]}": 0.0 for r in ADAPTABLE} | {"FPS": 25.0})
    assert low.outputs["COST"] == pytest.approx((seq.mask & keep).sum() / seq.duration)
    out = adapt(data, gbsd, _Ctx(), aqos=aqos, loa="verylow", fps=25)
    assert low.outputs["BITRATE"] == pytest.approx(len(out.bitstream) * 8 / seq.duration)


# ---------------------------------------------------------------------- profiles and CLI
@pytest.fixture(scope="module")
def long_stream():
    """Two minutes of every FAP at 25 fps: enough motion for the profiles' limits to bind."""
    seq = _all_faps(3000, seed=5)
    data, units = encode_scalable(seq, segment_frames=500)
    return seq, data, gbsd_bytes(units), aqos_to_xml(compute_aqos(data))


def test_decisions_for_each_shipped_profile(long_stream):
    from facecast.adaptation.context import PROFILES, read_context

    seq, data, gbsd, aqos = long_stream
    full_rate = len(data) * 8 / seq.duration
    chosen = {}
    for profile in PROFILES:
        ctx = read_context(profile)
        out = adapt(data, gbsd, ctx, aqos=aqos)
        d = out.decision
        assert d.feasible, profile
        assert d.outputs["BITRATE"] <= ctx.bandwidth and d.outputs["COST"] <= \
            ctx.processing_budget
        assert len(out.bitstream) * 8 / seq.duration == pytest.approx(d.outputs["BITRATE"])
        chosen[profile] = out
    for profile in ("pc", "laptop"):  # nothing binds: the full stream
        assert chosen[profile].bitstream == data
    for profile in ("pda", "phone-svg", "thin-link"):
        assert len(chosen[profile].bitstream) < 0.8 * len(data)
    assert len(chosen["phone-svg"].bitstream) < len(chosen["pda"].bitstream)
    assert read_context("thin-link").bandwidth < full_rate


def _cli(*args: str):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "facecast", *args], capture_output=True,
                          text=True, timeout=300)


def test_encode_and_adapt_from_the_command_line(tmp_path, capsys):
    from facecast.codec.fap_text import write_fap

    seq = _all_faps(400, seed=2)
    write_fap(seq, tmp_path / "talk.fap")
    r = _cli("encode", str(tmp_path / "talk.fap"), "-o", str(tmp_path / "talk.fba"),
             "--scalable", "--gbsd", str(tmp_path / "talk.gbsd.xml"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "talk.aqos.xml").is_file()
    out, gout = tmp_path / "talk-pda.fba", tmp_path / "talk-pda.gbsd.xml"
    r = _cli("adapt", str(tmp_path / "talk.fba"), "--gbsd", str(tmp_path / "talk.gbsd.xml"),
             "--context", "phone-svg", "-o", str(out), "--gbsd-out", str(gout), "--explain")
    assert r.returncode == 0, r.stderr
    assert "candidates" in r.stdout and "rejects" in r.stdout and "phone-svg" in r.stdout
    assert decode_scalable(out.read_bytes()).n_frames in (400, 200)
    r = run_here(capsys, "adapt", str(out), "--gbsd", str(gout), "--context", "pc", "-o",
                    str(tmp_path / "again.fba"), "--loa", "jaw=verylow", "--fps", "12.5")
    assert r.returncode == 0, r.stderr
    got = decode_scalable((tmp_path / "again.fba").read_bytes())
    assert got.fps == 12.5 and got.n_frames == 200
    assert not (got.mask & ~loa_mask({"jaw": "verylow"})).any()
    assert got.mask[:, 2].all()  # open_jaw is sent at every level
    # errors: exit 2, a one-line message, no output file
    bad_ued = tmp_path / "bad.xml"
    bad_ued.write_text("<dia:DIA xmlns:dia='urn:mpeg:mpeg21:2003:01-DIA-NS'/>")
    for extra, message in ((["--context", "toaster"], "toaster"),
                           (["--context", str(bad_ued)], "bad.xml"),
                           (["--context", "pc", "--loa", "jaw=huge"], "huge"),
                           (["--context", "pc", "--fps", "7"], "12.5")):
        target = tmp_path / "never.fba"
        r = run_here(capsys, "adapt", str(tmp_path / "talk.fba"), "--gbsd",
                        str(tmp_path / "talk.gbsd.xml"), "-o", str(target), *extra)
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
        assert not target.exists()
    r = run_here(capsys, "adapt", str(tmp_path / "talk.fba"), "--gbsd", str(gout),
                    "--context", "pc", "-o", str(tmp_path / "never.fba"))
    assert r.returncode == 2 and "does not" in r.stderr and not (tmp_path / "never.fba").exists()


def _draft_2003(gbsd: bytes, bit_units: bool = False) -> bytes:
    """The same description as a 2003-draft gBSD root with Header/DefaultValues."""
    from facecast.codec.gbsd import GBSD_NS_2003

    root = etree.fromstring(gbsd.replace(GBSD_NS.encode(), GBSD_NS_2003.encode()))
    desc = root[0]
    new = etree.Element(f"{{{GBSD_NS_2003}}}gBSD", nsmap={
        None: GBSD_NS_2003, "xsi": "http://www.w3.org/2001/XMLSchema-instance",
        "bs1": "urn:mpeg:mpeg21:2003:01-DIA-BSDL1-NS"})
    header = etree.SubElement(new, f"{{{GBSD_NS_2003}}}Header")
    etree.SubElement(header, f"{{{GBSD_NS_2003}}}DefaultValues",
                     addressUnit="bit" if bit_units else "byte", addressMode="Absolute")
    for child in list(desc):
        if bit_units:
            for el in child.iter(f"{{{GBSD_NS_2003}}}gBSDUnit"):
                el.set("addressUnit", "byte")  # byte units under a bit default
        new.append(child)
    return etree.tostring(new)


@pytest.mark.parametrize("bit_units", [False, True])
def test_a_2003_draft_gbsd_adapts_and_its_result_adapts_again(stream, bit_units):
    seq, data, gbsd, aqos = stream
    want = adapt(data, gbsd, _Ctx(), aqos=aqos, loa="low", fps=12.5)
    got = adapt(data, _draft_2003(gbsd, bit_units), _Ctx(), aqos=aqos, loa="low", fps=12.5)
    assert got.bitstream == want.bitstream
    again = adapt(got.bitstream, got.gbsd, _Ctx(), loa="verylow", fps=12.5)
    _same(decode_scalable(again.bitstream), _direct(seq, "verylow", True))


def test_hostile_decisions_are_refused_or_safe(stream):
    from facecast.adaptation.decision import (
        Aqos,
        DecisionError,
        Limit,
        Pin,
        StackFunction,
        Ucd,
    )

    pins = {f"X{k}": Pin(f"X{k}", "decision", (0.0, 1.0)) for k in range(40)}
    with pytest.raises(DecisionError, match="candidates"):
        decide(Aqos(pins, []), Ucd([], []), {})
    nan = Aqos({"X": Pin("X", "decision", (0.0, 1.0)), "B": Pin("B", "output")},
               [StackFunction("B", ("X", "0", "div"))])
    choice = decide(nan, Ucd([Limit("l", ("B", "B", "sub"))], []), {})
    assert not choice.feasible  # 0/0 - 0/0 is NaN: it never meets a limit
    seq, data, gbsd, aqos_xml = stream
    with pytest.raises(Exception, match="given twice"):
        parse_loa("jaw=low,0=high")
    with pytest.raises(DecisionError, match="no decision pin"):
        decide(aqos_from_xml(aqos_xml), default_ucd(), {**_Ctx().inputs(), **_weights()},
               {"LOA_mouth": 1.0})


@pytest.mark.parametrize("attribute, value, words", [
    ("duration", "4.32e", "'4.32e' is not a number"),  # libxml2 lets the dangling exponent by
    ("duration", "abc", "'abc' is not a number"),
    ("duration", "-1", "finite number >= 0"),
    ("fps", "inf", "finite number >= 0"),
    ("frames", "1.5", "whole number"),
    ("bytes", "12e3", "whole number"),
])
def test_the_described_streams_numbers_are_checked_with_their_line(stream, attribute, value,
                                                                    words):
    """An AQoS Description's frames, bytes, fps and duration (the adapt command divides by the
    duration; the engine compares the bytes): a malformed one is refused at its line."""
    from facecast.adaptation.decision import DecisionError

    aqos_xml = stream[3]
    root = etree.fromstring(aqos_xml)
    desc = root.find("{urn:mpeg:mpeg21:2003:01-DIA-NS}Description")
    assert desc.get(attribute) is not None
    desc.set(attribute, value)
    data = etree.tostring(root)
    with pytest.raises(DecisionError, match=words) as info:
        aqos_from_xml(data, "bad.aqos.xml")
    line = etree.fromstring(data).find(desc.tag).sourceline
    assert info.value.path == "bad.aqos.xml" and info.value.line == line


def test_adapt_refuses_a_malformed_aqos_and_writes_nothing(stream, tmp_path):
    from facecast.cli import main

    _seq, data, gbsd, aqos_xml = stream
    (tmp_path / "a.fba").write_bytes(data)
    (tmp_path / "a.gbsd.xml").write_bytes(gbsd)
    (tmp_path / "bad.aqos.xml").write_bytes(aqos_xml.replace(b'duration="', b'duration="x', 1))
    code = main(["adapt", str(tmp_path / "a.fba"), "--gbsd", str(tmp_path / "a.gbsd.xml"),
                 "--aqos", str(tmp_path / "bad.aqos.xml"), "--context", "pda", "-o",
                 str(tmp_path / "out.fba"), "-q"])
    assert code != 0 and not (tmp_path / "out.fba").exists()


# ---------------------------------------------------------------------- --fps full / half
def test_a_frame_rate_is_full_half_or_a_number(stream):
    from facecast.adaptation.engine import OverrideError, fixed_pins, parse_fps

    assert [parse_fps(t) for t in ("full", " Half ", "12.5", "25")] == ["full", "half", 12.5, 25.0]
    for bad in ("fast", "0", "-25", "nan", "inf", ""):
        with pytest.raises(OverrideError, match="expected full or half") as info:
            parse_fps(bad)
        assert info.value.option == "fps" and info.value.value == bad
    seq, data, gbsd, aqos = stream
    aqos = aqos_from_xml(aqos)
    # the AQoS's FPS pin: the stream's rate is 'full', half of it 'half' (its labels)
    assert fixed_pins(aqos, None, "full") == {"FPS": seq.fps}
    assert fixed_pins(aqos, None, "half") == fixed_pins(aqos, None, seq.fps / 2) \
        == {"FPS": seq.fps / 2}
    by_word = adapt(data, gbsd, _Ctx(), aqos=aqos, fps="half")
    by_number = adapt(data, gbsd, _Ctx(), aqos=aqos, fps=seq.fps / 2)
    assert by_word.bitstream == by_number.bitstream
    assert decode_scalable(by_word.bitstream).fps == seq.fps / 2


def test_half_is_refused_by_a_stream_without_a_temporal_layer():
    from facecast.adaptation.engine import OverrideError, fixed_pins

    data, _ = encode_scalable(_all_faps(40), segment_frames=50, temporal=False)
    aqos = compute_aqos(data)
    with pytest.raises(OverrideError, match=r"sent at 25 frames/s \(full\)"):
        fixed_pins(aqos, None, "half")


# ---------------------------------------------------------------------- --explain
def _jaw_and_eyes(n: int = 100) -> FapSequence:
    """Every FAP of the jaw and eyes regions moving (Table 12.1, data/loa.csv), nothing else."""
    from facecast.mpeg4.loa import region_faps

    seq = all_faps_sequence(n, seed=3, gap=False)
    keep = region_faps(0) | region_faps(1)
    return FapSequence(np.where(keep, seq.values, 0.0), np.broadcast_to(keep, seq.mask.shape),
                       seq.fps, "jaw and eyes")


def test_explain_prints_the_limits_and_groups_what_changes_nothing():
    from facecast.adaptation.decision import inert_pins, value_classes

    seq = _jaw_and_eyes()
    data, _ = encode_scalable(seq, segment_frames=50)
    aqos = compute_aqos(data)
    # the regions the stream carries no FAP in are the pins that change nothing
    assert inert_pins(aqos, default_ucd()) == ["LOA_eyebrows", "LOA_cheeks", "LOA_nose",
                                                "LOA_ears"]
    assert "FPS" not in inert_pins(aqos, default_ucd())
    full = decide(aqos, default_ucd(), {**_Ctx().inputs(), **_weights()})
    inputs = {**_Ctx(bandwidth=0.5 * full.outputs["BITRATE"], budget=300.0).inputs(),
              **_weights()}
    tight = decide(aqos, default_ucd(), inputs)
    lines = tight.explanation
    bandwidth = f"{0.5 * full.outputs['BITRATE']:,.4g}"
    assert any(line.startswith("limit bandwidth: BITRATE <= BANDWIDTH; BANDWIDTH = ")
               and line.split("BANDWIDTH = ")[1].startswith(bandwidth) and " bit/s;" in line
               for line in lines), lines
    assert any(line.startswith("limit processing: COST <= PROCESSING_BUDGET; PROCESSING_BUDGET "
                               "= 300 FAP values/s; rejects ") for line in lines), lines
    assert any("LOA_eyebrows, LOA_cheeks, LOA_nose, LOA_ears change nothing" in line
               for line in lines)
    listed = [line for line in lines if line.startswith("  LOA_")]
    assert listed and all("LOA_eyebrows" not in line and "LOA_ears" not in line
                          for line in listed)
    # each group once: no two lines alike, and their counts add up to the rejected total
    assert len(set(listed)) == len(listed)
    header = next(line for line in lines if line.startswith("rejected candidates"))
    total = int(header.split("(")[1].split(",")[0].split(")")[0])
    counts = [int(line.split("(x")[1].split(")")[0]) if "(x" in line else 1 for line in listed]
    if "... and" not in lines[-1]:
        assert sum(counts) == total
    # a group holds the candidates whose values share a class: the same outputs, so the
    # explanation loses nothing by listing one line for them
    classes = value_classes(aqos, default_ucd())
    assert set(classes["LOA_ears"]) == {0}
    unlimited = decide(aqos, default_ucd(), {**_Ctx().inputs(), **_weights()})
    assert any("BANDWIDTH = unlimited" in line for line in unlimited.explanation)


def test_values_of_one_class_make_the_same_outputs():
    from facecast.adaptation.decision import evaluate, value_classes

    data, _ = encode_scalable(_jaw_and_eyes(), segment_frames=50)
    aqos = compute_aqos(data)
    classes = value_classes(aqos, default_ucd())
    env, n = evaluate(aqos, {**_Ctx().inputs(), **_weights()})
    pins = aqos.decision_pins()
    outputs = [p.id for p in aqos.pins.values() if p.kind == "output"]
    keys = {}
    for k in range(n):
        key = tuple(classes[p.id][p.values.index(float(env[p.id][k]))] for p in pins)
        got = tuple(float(env[o][k]) for o in outputs)
        assert keys.setdefault(key, got) == pytest.approx(got)
    assert len(keys) <= n / 4 ** 4  # four empty regions of four levels each
