"""The file-format registry recognises every file facecast reads or writes, and the files people
give it by mistake, from their content first and their name second."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from facecast.adaptation.formats import ADAPTATION_FORMATS
from facecast.codec.formats import (
    CODEC_FORMATS,
    FormatRegistry,
    WrongFormatError,
    looks_like_fap,
    xml_root,
)
from tests.conftest import shared_path

REPO = Path(__file__).resolve().parents[1]
REGISTRY = FormatRegistry(CODEC_FORMATS + ADAPTATION_FORMATS)


@pytest.fixture(scope="module")
def demo(demo_run) -> Path:
    return demo_run[0]


def test_real_fap_files_of_other_toolkits_are_fap():
    files = sorted(shared_path("data", "fap").rglob("*.fap"))
    files += sorted(shared_path("data", "fba").glob("*.fap"))
    assert len(files) >= 8
    for path in files:
        assert REGISTRY.identify(path).name == "fap", path


def test_conformance_streams_are_fba_whatever_their_name(tmp_path):
    streams = sorted(shared_path("data", "fba").glob("*.fba"))
    streams += sorted((REPO / "conformance_tests" / "vectors").glob("*.fba"))
    assert len(streams) >= 8
    for path in streams:
        assert REGISTRY.identify(path).name == "fba", path
        renamed = tmp_path / (path.stem + ".fap")
        renamed.write_bytes(path.read_bytes())
        assert REGISTRY.identify(renamed).name == "fba", "content wins over the name"


@pytest.mark.parametrize("name, kind", [
    ("face.xml", "face"), ("demo.fap", "fap"), ("demo.fba", "fba"),
    ("demo-scalable.fba", "fba"), ("demo.gbsd.xml", "gbsd"), ("demo-scalable.gbsd.xml", "gbsd"),
    ("demo-scalable.aqos.xml", "aqos"), ("demo.mp4", "mp4"), ("demo.webm", "webm"),
    ("demo.svg", "svg"), ("index.html", "html"), ("face-2d.portrait.png", "png"),
])
def test_every_demo_output_is_recognised(demo, name, kind):
    assert REGISTRY.identify(demo / name).name == kind


def test_device_profiles_and_constraints(tmp_path):
    schemas = REPO / "facecast" / "schemas"
    for profile in sorted((schemas / "ued").glob("*.xml")):
        assert REGISTRY.identify(profile).name == "ued", profile
    assert REGISTRY.identify(schemas / "ucd" / "default.xml").name == "ucd"


def test_meshes_by_magic_and_by_name(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    for suffix in (".obj", ".ply", ".glb", ".gltf", ".stl", ".off"):
        path = tmp_path / f"box{suffix}"
        box.export(path)
        assert REGISTRY.identify(path).name == "mesh", suffix
    assert REGISTRY.identify_bytes((tmp_path / "box.glb").read_bytes()[:64]).name == "mesh"


def test_fap_sniffing_rules():
    assert looks_like_fap(b"# made by hand\n\n2.1 my anim 25 3\n1 0 1\n")
    assert looks_like_fap(b"\xef\xbb\xbf2.1 C:\\anims\\a b.fap 29.97 100\r\n")
    assert not looks_like_fap(b"v 0.0 1.0 2.0\nf 1 2 3\n")
    assert not looks_like_fap(b"\x00\x00\x01\xba")
    assert not looks_like_fap(b"<?xml version='1.0'?><a/>")


def test_xml_roots_behind_prologues():
    assert xml_root(b"<?xml version='1.0'?>\n<!-- c -->\n<dia:DIA xmlns:dia='x'/>") == "DIA"
    assert xml_root(b"\xef\xbb\xbf<FaceDefinition/>") == "FaceDefinition"
    assert xml_root(b"2.1 x 25 1") is None


def test_unknown_content_falls_back_to_the_name(tmp_path):
    path = tmp_path / "odd.gbsd.xml"
    path.write_text("not xml at all")
    assert REGISTRY.identify(path).name == "gbsd"
    other = tmp_path / "notes.txt"
    other.write_text("hello")
    assert REGISTRY.identify(other) is None


def test_a_wrong_file_is_called_by_its_real_name(demo):
    with pytest.raises(WrongFormatError) as info:
        REGISTRY.expect(demo / "demo.fba", "fap", reader="encode", hint={"fba": "decode"})
    text = str(info.value)
    assert text.startswith(f"{demo / 'demo.fba'} is an MPEG-4 FAP bitstream")
    assert "encode reads" in text and ".fap" in text and "did you mean decode?" in text
    with pytest.raises(WrongFormatError, match="is an MP4 video"):
        REGISTRY.load(demo / "demo.mp4", "fap", "fba")
    assert REGISTRY.load(demo / "demo.fap", "fap").n_frames == 125


def test_missing_files_and_folders_are_named(tmp_path):
    with pytest.raises(Exception, match="no such file"):
        REGISTRY.identify(tmp_path / "absent.fap")
    with pytest.raises(Exception, match="is a folder"):
        REGISTRY.identify(tmp_path)


def test_format_names_are_unique():
    with pytest.raises(ValueError):
        FormatRegistry(CODEC_FORMATS + CODEC_FORMATS[:1])


# ------------------------------------------------------------------ the commands (issue 11)
def _cli(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "facecast", *args], capture_output=True,
                          input=stdin, cwd=REPO, timeout=300)


def _here(capsys, *args: str) -> subprocess.CompletedProcess:
    """The command run by ``main`` in this process, reported as ``_cli`` reports a child (exit
    code, the bytes it printed); for checks where a separate process is not the point."""
    from facecast.cli import main

    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse's usage errors and --help
        code = exc.code
    said = capsys.readouterr()
    return subprocess.CompletedProcess(["facecast", *args], code, said.out.encode(),
                                       said.err.encode())


def test_every_command_names_a_wrong_file_for_what_it_is(demo, tmp_path, capsys):
    """The examples of issue 11 point 7: one line naming the real kind, exit 2, no output."""
    never = tmp_path / "never"
    cases = [
        (["encode", str(demo / "demo.fba"), "-o", f"{never}.fba"],
         f"{demo / 'demo.fba'} is an MPEG-4 FAP bitstream (FBA); encode reads ASCII FAP "
         "animation (.fap) (did you mean decode?)"),
        (["decode", str(demo / "demo.fap"), "-o", f"{never}.fap"],
         f"{demo / 'demo.fap'} is an ASCII FAP animation; decode reads MPEG-4 FAP bitstream "
         "(FBA) (.fba) (did you mean encode?)"),
        (["info", str(demo / "demo.mp4")], f"{demo / 'demo.mp4'} is an MP4 video, which "
         "facecast does not read"),
        (["render", str(demo / "demo.fap"), "--face", str(demo / "face-2d.xml"), "-o",
          f"{never}.mp4"], f"{demo / 'face-2d.xml'} is a 2D face; expected face definition "
         "(FDP) (.xml) (did you mean render --mode 2d?)"),
    ]
    for args, message in cases:
        result = _here(capsys, *args)
        err = result.stderr.decode()
        assert result.returncode == 2, (args, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"facecast: error: {message}"), err
        assert "expected a header" not in err and "Traceback" not in err
    assert not list(tmp_path.iterdir()), "a refused input wrote nothing"


def test_info_describes_every_file_facecast_writes(demo, tmp_path, capsys):
    """info takes several files: one block each, in order, separated by a blank line."""
    import trimesh

    skin = tmp_path / "skin.obj"
    trimesh.creation.icosphere(subdivisions=1).export(skin)
    schemas = REPO / "facecast" / "schemas"
    files = [demo / "face-2d.xml", demo / "demo-scalable.aqos.xml", schemas / "ued" / "pda.xml",
             schemas / "ucd" / "default.xml", skin, demo / "face.xml", demo / "demo.gbsd.xml"]
    result = _here(capsys, "info", *map(str, files))
    assert result.returncode == 0, result.stderr
    blocks = result.stdout.decode().split("\n\n")
    assert [b.splitlines()[0] for b in blocks] == [f"file:      {f}" for f in files]
    kinds = [b.splitlines()[1] for b in blocks]
    assert kinds[0].startswith("kind:      2D face") and "AQoS" in kinds[1]
    assert "usage environment" in kinds[2] and "universal constraints" in kinds[3]
    assert kinds[4] == "kind:      mesh file (obj)" and "42 vertices" in blocks[4]
    assert "80 triangles" in blocks[4]  # an icosphere of one subdivision: 42 and 80


def test_info_goes_on_after_a_file_it_cannot_describe(demo, tmp_path, capsys):
    junk = tmp_path / "notes.txt"
    junk.write_text("hello")
    files = [demo / "demo.fap", tmp_path / "absent.fba", demo / "demo.webm", junk,
             demo / "demo.fba"]
    result = _here(capsys, "info", *map(str, files))
    assert result.returncode == 2
    errors = result.stderr.decode().splitlines()
    assert len(errors) == 3
    assert errors[0] == f"facecast: error: {tmp_path / 'absent.fba'}: no such file"
    assert errors[1].startswith(f"facecast: error: {demo / 'demo.webm'} is a WebM video")
    assert errors[2].startswith(f"facecast: error: {junk}: not a file facecast knows")
    blocks = result.stdout.decode().split("\n\n")
    assert [b.splitlines()[0] for b in blocks] == [f"file:      {demo / 'demo.fap'}",
                                                   f"file:      {demo / 'demo.fba'}"]
    # as JSON: one object per file and line, the failures too
    result = _here(capsys, "info", "--json", *map(str, files))
    objects = [json.loads(line) for line in result.stdout.decode().splitlines()]
    assert result.returncode == 2 and [o["file"] for o in objects] == list(map(str, files))
    assert [("error" in o) for o in objects] == [False, True, True, True, False]


def test_info_json_and_text_say_the_same(demo):
    """Every describer's facts are what the file holds, and the text is made from them."""
    from facecast.cli.common import registry
    from facecast.codec.face_xml import read_face
    from facecast.codec.fap_text import read_fap
    from facecast.codec.fba import read_fba

    names = ["demo.fap", "demo.fba", "demo-scalable.fba", "demo.gbsd.xml", "face.xml",
             "face-2d.xml", "demo-scalable.aqos.xml"]
    result = _cli("info", "--json", *(str(demo / n) for n in names))
    assert result.returncode == 0, result.stderr
    objects = [json.loads(line) for line in result.stdout.decode().splitlines()]
    text = _cli("info", *(str(demo / n) for n in names)).stdout.decode().split("\n\n")
    for name, facts, block in zip(names, objects, text, strict=True):
        assert facts["file"] == str(demo / name)
        assert registry().lines(facts) == block.splitlines(), name
    fap, fba, scalable, gbsd, face = objects[:5]
    seq = read_fap(demo / "demo.fap")
    assert (fap["frames"], fap["fps"]) == (seq.n_frames, seq.fps)
    assert fap["active_faps"] == seq.active_faps().tolist()
    jaw = next(f for f in fap["faps"] if f["number"] == 3)
    assert (jaw["min"], jaw["max"]) == (seq.values[:, 2].min(), seq.values[:, 2].max())
    for facts, stream in ((fba, "demo.fba"), (scalable, "demo-scalable.fba")):
        decoded = read_fba(demo / stream)
        assert facts["frames"] == decoded.n_frames and facts["size"] == (demo / stream).stat(
            ).st_size
    assert scalable["layout"] == "scalable" and len(scalable["layers"]) > 1
    assert gbsd["units"] == 7 and gbsd["stream"] == "demo.fba"
    model = read_face(demo / "face.xml")
    assert (face["vertices"], face["triangles"]) == (model.n_vertices, model.n_faces)
    assert face["feature_points"] == 84 and face["missing_feature_points"] == []


def test_info_shows_what_encode_gbsd_does_to_a_stream(demo, tmp_path, capsys):
    """Issue 11 point 14: quantiser, intra period, plane start codes and segments in info;
    a plane start code is the byte-aligned 0x000001BB of ISO/IEC 14496-2."""
    source = demo / "demo.fap"
    plain, marked = tmp_path / "plain.fba", tmp_path / "marked.fba"
    assert _here(capsys, "encode", str(source), "-o", str(plain), "--quant", "3",
                 "--intra", "10").returncode == 0
    assert _here(capsys, "encode", str(source), "-o", str(marked), "--quant", "3", "--intra",
                 "10", "--gbsd", str(tmp_path / "marked.gbsd.xml")).returncode == 0
    described = _here(capsys, "info", "--json", str(plain),
                      str(marked)).stdout.decode().splitlines()
    p, m = map(json.loads, described)
    frames = p["frames"]
    assert frames == 125
    for facts, path in ((p, plain), (m, marked)):
        assert facts["fap_quant"] == 3 and facts["intra_period"] == 10
        assert facts["intra_frames"] == list(range(0, frames, 10))
        assert facts["plane_start_codes"] == path.read_bytes().count(b"\x00\x00\x01\xbb")
    assert m["plane_start_codes"] == frames and p["plane_start_codes"] < frames
    assert m["size"] > p["size"]
    text = _here(capsys, "info", str(marked)).stdout.decode()
    assert "quantiser: fap_quant 3" in text and "intra:     every 10 frames" in text
    assert f"planes:    {frames} plane start codes (one before every frame" in text
    # the scalable layout: segments of --segment-frames frames
    scalable = tmp_path / "scalable.fba"
    assert _here(capsys, "encode", str(source), "-o", str(scalable), "--scalable",
                 "--segment-frames", "50").returncode == 0
    facts = json.loads(_here(capsys, "info", "--json", str(scalable)).stdout)
    assert (facts["segment_frames"], facts["segments"]) == (50, 3)
    assert "segments:  3 of at most 50 frames" in _here(capsys, "info",
                                                        str(scalable)).stdout.decode()
    help_text = _here(capsys, "encode", "--help").stdout.decode()
    assert "plane start code" in help_text and "+37 %" in help_text


def test_info_reads_standard_input(demo):
    for name in ("demo.fap", "demo.fba", "demo.gbsd.xml", "face.xml"):
        data = (demo / name).read_bytes()
        piped = _cli("info", "-", stdin=data)
        named = _cli("info", str(demo / name))
        assert piped.returncode == 0, piped.stderr
        assert piped.stdout.decode().splitlines()[0] == "file:      standard input"
        assert piped.stdout.decode().splitlines()[1:] == named.stdout.decode().splitlines()[1:]
    refused = _cli("encode", "-", "-o", "-", stdin=(demo / "demo.fba").read_bytes())
    assert refused.returncode == 2 and refused.stdout == b""
    assert refused.stderr.decode().startswith("facecast: error: standard input is an MPEG-4 "
                                              "FAP bitstream")


def test_standard_input_meshes_and_nothing(tmp_path):
    import trimesh

    box = tmp_path / "box.glb"
    trimesh.creation.box().export(box)
    facts = json.loads(_cli("info", "--json", "-", stdin=box.read_bytes()).stdout)
    assert facts["kind"] == "mesh file (glb)" and facts["file"] == "standard input"
    assert [(m["vertices"], m["triangles"]) for m in facts["meshes"]] == [(8, 12)]  # a cube
    empty = _cli("info", "-", stdin=b"")
    assert empty.returncode == 2
    assert empty.stderr.decode().startswith("facecast: error: standard input: is empty")
