"""The file-format registry recognises every file facecast reads or writes, and the files people
give it by mistake, from their content first and their name second."""

from __future__ import annotations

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
def demo(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("formats") / "demo"
    subprocess.run([sys.executable, "-m", "facecast", "demo", "--out", str(out),
                    "--triangles", "1000"], check=True, capture_output=True, cwd=REPO)
    return out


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
