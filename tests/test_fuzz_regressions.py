"""Every input the fuzzers found a crash with (tests/fuzz_cases/TARGET--WHAT.hex, hex text):
fed to its target's function again, it is refused with a FacecastError, the documented error
type, instead of the crash it caused before the fix (listed in docs/reliability.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from facecast.errors import FacecastError
from fuzz.targets import TARGETS

CASES = sorted((Path(__file__).parent / "fuzz_cases").glob("*.hex"))


def _case(path: Path) -> tuple[str, bytes]:
    target = path.name.split("--", 1)[0]
    return target, bytes.fromhex("".join(path.read_text().split()))


def test_every_case_names_a_target_and_is_small():
    assert CASES, "tests/fuzz_cases/ holds no case"
    for path in CASES:
        target, data = _case(path)
        assert target in TARGETS, path.name
        assert path.stat().st_size < 10_000, path.name


def test_a_found_crash_is_a_clean_refusal():
    """c3d--ezc3d-oserror-parameter-type: ezc3d raised OSError ('Parameter type unrecognized:
    iostream error'), which read_c3d did not turn into a MarkerFileError;
    the other c3d cases: see the test below."""
    for path in CASES:
        target, data = _case(path)
        with pytest.raises(FacecastError):
            TARGETS[target].prepare()(data)


def test_a_number_cut_after_its_exponent_sign_is_refused_with_its_line():
    """face-xml: '-4.03e-' passes the schema's lexical check, and numpy 2's fromstring raised
    ValueError on it (a traceback) instead of stopping early."""
    from facecast.codec.face_xml import face_from_xml, face_to_xml
    from facecast.errors import FaceDefinitionError
    from tests.test_face_xml import make_face

    text = face_to_xml(make_face()).decode()
    start = text.index("<displacements>") + len("<displacements>")
    token = text[start:].split()[0]
    broken = text[:start] + "\n-4.03188483891414e-" + text[start + 1 + len(token):]
    with pytest.raises(FaceDefinitionError, match="'-4.03188483891414e-'") as info:
        face_from_xml(broken.encode(), "face.xml")
    assert info.value.line == broken[:start].count("\n") + 2


@pytest.mark.parametrize("case, message", [
    ("c3d--description-length-past-record-oom", "parameter record 'ZERO' runs past its end"),
    ("c3d--negative-record-link-oom", "links backwards"),
    ("c3d--nested-dimensions-slow", "has dimensions"),
    ("c3d--text-parameter-without-dimensions-segv", "parameter 'UNITS' has dimensions"),
    ("c3d--record-link-past-the-file-oom", "runs past the end of the file"),
    ("c3d--count-without-a-value-segv", "parameter 'USED' has dimensions"),
    ("c3d--rotation-ratio-hang", "a RATIO of 62720 samples per frame"),
    ("c3d--description-length-negative-oom", "a description of 128 characters"),
    ("c3d--point-used-past-the-file-segv", "POINT:USED 82 points over 12 frames"),
    ("c3d--last-frame-before-first-oom", "last frame 12 is before its first 256"),
    ("c3d--rotation-without-a-point-group-oom", "it has no POINT group"),
    ("c3d--point-frames-past-the-file-slow", "POINT:FRAMES 15628 frames describe 10253504"),
])
def test_a_c3d_parameter_section_ezc3d_chokes_on_is_refused_before_it_reads_it(case, message):
    """Without the check ezc3d allocates gigabytes (the first two, 2.5 KB files), works for
    seconds (the third: 80 dimensions, one of them 0) or crashes the process with SIGSEGV (the
    fourth: a text parameter without dimensions), or allocates again (the fifth: a group
    linking past the end of the file) or crashes again (the sixth: ANALOG:USED with dimensions
    [0, 0], no value) or hangs (the seventh: ROTATION:RATIO 62720 for 12 frames: > 16 s and
    1.6 GB), or allocates again (the eighth, from the long run: a description length byte of
    128, which ezc3d reads as -128: 2.3 GB) or crashes again (the ninth: POINT:USED 82 where
    the header says 4, so ezc3d reads a data section past the file, with a ROTATION data start
    past it: SIGSEGV), or allocates again (the tenth, found by CI's own 2 s run of the c3d
    harness: a header whose last frame, 12, is before its first, 256, without a POINT group:
    2.1 GB), or allocates again (the eleventh, from the long run: the POINT group renamed
    EZC1D, with a ROTATION group: ezc3d's bad_alloc after 86 s and 12.6 GB) or works for
    seconds (the twelfth, from the long run: POINT:FRAMES 15,628 of 82 points in 1.5 kB, which
    ezc3d reads instead of the header's one frame: 3 s); c3d_size_check walks the parameter
    records first."""
    from facecast.capture.readers import MarkerFileError, c3d_size_check

    _, data = _case(Path(__file__).parent / "fuzz_cases" / f"{case}.hex")
    with pytest.raises(MarkerFileError, match=message):
        c3d_size_check(data, "case.c3d")


@pytest.mark.parametrize("reader, number", [("read_trc", "6" + "8" * 108), ("read_csv", "1e19"),
                                            ("read_csv", "-9.3e18")])
def test_a_frame_number_past_the_integer_range_is_refused_with_its_line(reader, number):
    """trc--frame-number-past-int64-overflow: a frame number of 109 digits in a TRC row made
    numpy's integer array of frame numbers raise OverflowError (a traceback); the CSV reader
    had the same path. A frame number beyond 2^53 is now a MarkerFileError naming its line."""
    import numpy as np

    from facecast.capture import readers
    from facecast.capture.markers import MarkerData
    from facecast.capture.readers import MarkerFileError
    from facecast.capture.writers import csv_text, trc_text

    data = MarkerData(("nose", "chin"), np.zeros((3, 2, 3)), 60.0, np.arange(1, 4), "case")
    if reader == "read_trc":
        lines = trc_text(data).splitlines()
        row = lines[6].split("\t")
        lines[6] = "\t".join([number, *row[1:]])
        bad_line = 7
    else:
        lines = csv_text(data, delimiter=",").splitlines()  # "# units", header, rows
        assert lines[1].startswith("Frame,")
        lines[2] = ",".join([number, *lines[2].split(",")[1:]])
        bad_line = 3
    with pytest.raises(MarkerFileError, match="frame number .* out of range") as info:
        getattr(readers, reader)("\n".join(lines).encode(), "case")
    assert info.value.line == bad_line
    # a frame number within range is still read as it is
    lines_ok = "\n".join(lines).replace(number, "7", 1)
    got = getattr(readers, reader)(lines_ok.encode(), "case")
    assert 7 in got.frame_numbers


def test_an_openface_file_of_timestamps_alone_that_do_not_advance():
    """openface--timestamp-without-frame-keyerror (tests/fuzz_cases/accepted/: a valid input
    once fixed, so not among the refused cases): a header without its frame column and one
    row: the reader fell back to the frame column for frame numbers, a KeyError (traceback).
    One row is now one frame; several rows whose timestamps do not advance, with no frame
    column, are refused naming the row's line."""
    from facecast.interop.arkit import InteropFormatError
    from facecast.interop.openface import parse_openface

    path = Path(__file__).parent / "fuzz_cases" / "accepted" / \
        "openface--timestamp-without-frame-keyerror.hex"
    found = bytes.fromhex("".join(path.read_text().split()))
    assert b"frame," not in found.split(b"\n")[0] and b"timestamp" in found
    TARGETS["openface"].prepare()(found)  # read: no exception escapes
    one = parse_openface(b"timestamp, success, AU01_r\n0.5, 1, 2.0\n", "one.csv")
    assert list(one.frame_numbers) == [0]
    with pytest.raises(InteropFormatError, match="does not advance") as info:
        parse_openface(b"timestamp, success, AU01_r\n0.5, 1, 2.0\n0.5, 1, 3.0\n", "two.csv")
    assert info.value.line == 3
    two = parse_openface(b"timestamp, success, AU01_r\n0.0, 1, 2.0\n0.04, 1, 3.0\n", "ok.csv")
    assert two.fps == 25.0 and list(two.frame_numbers) == [0, 1]


def test_a_scalable_stream_announcing_more_frames_than_the_decoder_holds_is_refused():
    """fba-scalable (long run): a header announcing 536,870,952 frames (its u32 count; frames
    without units cost no byte) made decode_scalable ask numpy for 312 GiB: MemoryError, a
    traceback. libFuzzer left no artifact (the process ended at the exception); the input is
    the seed stream with that count. Past DECODE_FRAME_LIMIT it is a BitstreamError at the
    count's offset; a stream at the limit's scale still decodes."""
    import struct

    from facecast.codec.fba import decode_scalable
    from facecast.codec.fba.scalable import Header, encode_scalable
    from facecast.codec.fba.scalable.layout import MAGIC
    from facecast.codec.fba.scalable.reader import DECODE_FRAME_LIMIT
    from facecast.errors import BitstreamError
    from facecast.model.demo_animation import demo_animation

    data, _ = encode_scalable(demo_animation(seconds=0.8, fps=25.0), segment_frames=10)
    at = len(MAGIC) + 9  # version, n_layers, n_temporal (1 each), fps num/den, segment (2)
    assert struct.unpack_from(">I", data, at)[0] == Header.parse(data).total_frames == 20
    for total in (536_870_952, DECODE_FRAME_LIMIT + 1):
        bomb = bytearray(data)
        struct.pack_into(">I", bomb, at, total)
        with pytest.raises(BitstreamError, match=f"announces {total:,} frames") as info:
            TARGETS["fba-scalable"].prepare()(bytes(bomb))
        assert info.value.offset == at
    more = bytearray(data)
    struct.pack_into(">I", more, at, 5000)  # frames past the units: decoded, not present
    seq = decode_scalable(bytes(more))
    assert seq.n_frames == 5000 and not seq.mask[20:].any()


def _face_xml_with(old: str, new: str) -> bytes:
    from facecast.codec.face_xml import face_to_xml
    from tests.test_face_xml import make_face

    text = face_to_xml(make_face()).decode()
    start = text.index(old)
    end = text.index('"', start + len(old))
    return (text[:start] + new + text[end:]).encode()


def _ued_with(old: str, new: str) -> bytes:
    from importlib import resources

    text = resources.files("facecast.schemas").joinpath("ued", "thin-link.xml").read_text()
    assert old in text
    return text.replace(old, new, 1).encode()


def _didl_with_choice(value: str) -> bytes:
    from facecast.adaptation.didl import DigitalItem, ItemDecision, Stream, item_to_xml

    item = DigitalItem("demo", (Stream("animation", "demo.fba", "application/x-fba"),),
                       ItemDecision("pc", True, (("FPS", 25.0, ""),)))
    return item_to_xml(item).replace(b'value="25"', f'value="{value}"'.encode())


@pytest.mark.parametrize("make, read, token", [
    (lambda: _face_xml_with('value="', 'value="0.5e'), "face", "0.5e"),
    (lambda: _face_xml_with('ES="', 'ES="1e+'), "face", "1e+"),
    (lambda: _ued_with('average="1200"', 'average="1200e"'), "ued", "1200e"),
    (lambda: _didl_with_choice("25e-"), "didl", "25e-"),
])
def test_a_number_with_a_dangling_exponent_is_refused_with_its_line(make, read, token):
    """face-xml, from the long run: rotation="1.0 0.0e 0.0 0.0" passes libxml2's check of
    xs:double (it lets a dangling exponent through), and float() raised ValueError on it (a
    traceback); the UED, the 2D face and the Digital Item read attributes the same way."""
    from facecast.adaptation.context import ContextError, context_from_xml
    from facecast.adaptation.didl import DigitalItemError, item_from_xml
    from facecast.codec.face_xml import face_from_xml
    from facecast.errors import FaceDefinitionError

    data = make()
    readers = {"face": (face_from_xml, FaceDefinitionError),
               "ued": (context_from_xml, ContextError),
               "didl": (item_from_xml, DigitalItemError)}
    function, error = readers[read]
    with pytest.raises(error, match=repr(token).replace("+", r"\+")) as info:
        function(data, "bad.xml")
    line = data[:data.index(token.encode())].count(b"\n") + 1
    assert info.value.path == "bad.xml" and info.value.line == line


@pytest.mark.parametrize("text, line, index", [
    (b"v 6\nf 0000000000331980303/1 0/1\n", 2, "0000000000331980303"),  # the long run's
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 3000000/1 1/1 2/1\n", 6, "3000000"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n  f 1 2 -4\n", 4, "-4"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", 4, "0"),
])
def test_an_obj_face_naming_a_vertex_it_lacks_is_refused_before_trimesh(tmp_path, text, line,
                                                                       index):
    """mesh-obj, from the long run (mesh-obj--face-index-past-the-vertices-oom): trimesh
    allocates by a face's largest vertex index when it has a texture slot: 331,980,303 took
    24 GB before the process was killed, 3,000,000 took 0.6 GB and 17 s."""
    from facecast.codec.mesh_files import MeshFileError, load_meshes

    path = tmp_path / "bad.obj"
    path.write_bytes(text)
    with pytest.raises(MeshFileError, match=f"line {line}: a face names vertex {index}, "):
        load_meshes(path)


def test_an_obj_with_relative_and_slotted_indices_still_reads(tmp_path):
    from facecast.codec.mesh_files import load_meshes

    relative = tmp_path / "relative.obj"
    relative.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf -1 -2 -3\n")
    assert load_meshes(relative)[0].faces.tolist() == [[0, 1, 2], [3, 2, 1]]
    slotted = tmp_path / "slotted.obj"
    slotted.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\n")
    assert load_meshes(slotted)[0].faces.tolist() == [[0, 1, 2]]
