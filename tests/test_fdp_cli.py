"""The .fdp stream from the command line: lod, decode, info and render --level."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from facecast.cli import main
from facecast.codec.face_xml import read_face
from facecast.codec.fdp import decode_fdp, encode_fdp, fdp_gbsd, fdp_outline, write_fdp
from tests.faces import animated_default_face
from tests.test_fdp_stream import handmade, same_face


@pytest.fixture(scope="module")
def fdp_file(tmp_path_factory):

    face, _ = animated_default_face(2000)
    scalable = handmade(face, (0.15, 0.4, 1.0))
    folder = tmp_path_factory.mktemp("fdp")
    data, units = write_fdp(scalable)
    path = folder / "face.fdp"
    path.write_bytes(data)
    (folder / "face.gbsd.xml").write_bytes(fdp_gbsd(units, "face.fdp"))
    return path, decode_fdp(data)


def test_info_lists_levels_triangles_and_bytes(fdp_file, capsys):
    path, scalable = fdp_file
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "3 levels" in text and "16 bits per axis" in text
    for k in range(3):
        assert f"{scalable.n_triangles(k):,}" in text
    assert main(["info", "--json", str(path)]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert facts["format"] == "fdp"
    assert [lv["triangles"] for lv in facts["levels"]] == [scalable.n_triangles(k)
                                                           for k in range(3)]
    assert facts["levels"][-1]["bytes"] == path.stat().st_size


@pytest.mark.parametrize("how", ["index", "triangles"])
def test_lod_writes_a_level_as_a_plain_face(fdp_file, tmp_path, how):
    path, scalable = fdp_file
    choice = "1" if how == "index" else str(scalable.n_triangles(1) + 3)
    out = tmp_path / "level.xml"
    assert main(["lod", str(path), "--level", choice, "-o", str(out), "-q"]) == 0
    face = read_face(out)
    expected = scalable.level(1)
    assert face.n_faces == expected.n_faces
    for name, mesh in expected.meshes.items():
        assert np.array_equal(face.meshes[name].faces, mesh.faces)
        np.testing.assert_allclose(face.meshes[name].vertices, mesh.vertices, rtol=0,
                                   atol=1e-9)
    assert set(face.feature_points) == set(expected.feature_points)


def test_decode_writes_the_finest_level(fdp_file, tmp_path):
    path, scalable = fdp_file
    out = tmp_path / "full.xml"
    assert main(["decode", str(path), "-o", str(out), "-q"]) == 0
    face = read_face(out)
    assert face.n_faces == scalable.face.n_faces
    assert len(face.tables) == len(scalable.face.tables)


def test_a_level_no_face_has_is_refused(fdp_file, tmp_path, capsys):
    path, _ = fdp_file
    out = tmp_path / "x.xml"
    assert main(["lod", str(path), "--level", "9", "-o", str(out)]) == 2
    assert "--level 9" in capsys.readouterr().err and not out.exists()


def test_truncated_stream_exit_2_with_offset_and_no_output(fdp_file, tmp_path, capsys):
    path, _ = fdp_file
    cut = tmp_path / "cut.fdp"
    cut.write_bytes(path.read_bytes()[:2000])
    for command in (["decode", str(cut), "-o", str(tmp_path / "a.xml")],
                    ["lod", str(cut), "--level", "0", "-o", str(tmp_path / "b.xml")]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert f"{cut}: byte " in err and "truncated" in err
    assert not (tmp_path / "a.xml").exists() and not (tmp_path / "b.xml").exists()


def test_lod_levels_must_be_counts(tmp_path, capsys):
    face = tmp_path / "f.xml"
    from facecast.codec.face_xml import write_face
    from facecast.model.default_face import default_face

    write_face(default_face(500), face)
    assert main(["lod", str(face), "--levels", "100,abc", "-o", str(tmp_path / "f.fdp")]) == 2
    assert "--levels 100,abc" in capsys.readouterr().err
    assert not (tmp_path / "f.fdp").exists()


def test_render_a_level_of_a_fdp(fdp_file, tmp_path):
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    path, _ = fdp_file
    values = np.zeros((3, 68))
    mask = np.zeros((3, 68), bool)
    mask[:, 2] = True
    values[:, 2] = [0, 300, 600]
    anim = tmp_path / "jaw.fap"
    write_fap(FapSequence(values, mask, 25.0, "jaw"), anim)
    out = tmp_path / "frames"
    assert main(["render", str(anim), "--face", str(path), "--level", "0", "-o", str(out),
                 "--size", "64x48", "-q"]) == 0
    assert len(list(out.glob("*.png"))) == 3


@pytest.mark.skipif(importlib.util.find_spec("facecast.geometry.lod") is None,
                    reason="facecast.geometry.lod (the multiresolution simplifier) is not in "
                    "this build yet")
def test_lod_builds_a_stream_its_gbsd_and_aqos(tmp_path):
    from facecast.adaptation.decision import aqos_from_xml
    from facecast.adaptation.mesh import cut_fdp
    from facecast.codec.face_xml import write_face
    from facecast.model.default_face import default_face

    face = tmp_path / "f.xml"
    write_face(default_face(2000), face)
    out = tmp_path / "f.fdp"
    gbsd = tmp_path / "f.gbsd.xml"
    assert main(["lod", str(face), "--levels", "300,1000", "-o", str(out), "--gbsd",
                 str(gbsd), "-q"]) == 0
    data = out.read_bytes()
    aqos = aqos_from_xml((tmp_path / "f.aqos.xml").read_bytes())
    table = aqos.modules[0].contents
    back = decode_fdp(data)
    assert back.n_levels == 2
    # optimal placement by default: the coarse level has its own positions, the finest not
    assert {k for k, _m, _s, _n in fdp_outline(data).positions} == {0}
    assert all(h == h for h in table["HAUSDORFF_MESH"])  # measured, carried in the stream
    for k in range(2):
        cut = cut_fdp(data, gbsd.read_bytes(), k)
        assert len(cut) == table["BYTES_MESH"][k]
        assert cut == encode_fdp(back.truncated(k))
        same_face(decode_fdp(cut).level(k), back.level(k))


@pytest.mark.skipif(importlib.util.find_spec("facecast.geometry.lod") is None,
                    reason="facecast.geometry.lod (the multiresolution simplifier) is not in "
                    "this build yet")
def test_lod_placement_inplace_writes_no_position_blocks(tmp_path, fdp_file, capsys):
    from facecast.codec.face_xml import write_face
    from facecast.model.default_face import default_face

    face = tmp_path / "f.xml"
    made = default_face(1000)
    write_face(made, face)
    out = tmp_path / "f.fdp"
    assert main(["lod", str(face), "--levels", "300,800", "--placement", "inplace", "-o",
                 str(out), "-q"]) == 0
    back = decode_fdp(out.read_bytes())
    assert fdp_outline(out.read_bytes()).positions == ()
    coarse = back.level(0)
    for name, mesh in coarse.meshes.items():  # every vertex an input vertex, in its place
        step = np.ptp(fdp_outline(out.read_bytes()).box.astype(float), axis=0) / 65535
        source = made.meshes[name].vertices
        gap = np.abs(mesh.vertices[:, None, :] - source[None]).max(axis=2).min(axis=1)
        assert gap.max() <= 0.51 * step.max(), name
    # a .fdp stream's levels are placed already: the option is refused there
    path, _ = fdp_file
    level = tmp_path / "level.xml"
    assert main(["lod", str(path), "--level", "0", "--placement", "optimal", "-o",
                 str(level)]) == 2
    assert "--placement" in capsys.readouterr().err and not level.exists()


def test_level_on_a_plain_face_definition_is_refused(tmp_path, capsys):
    from facecast.codec.face_xml import write_face
    from facecast.model.default_face import default_face

    face = tmp_path / "f.xml"
    write_face(default_face(500), face)
    out = tmp_path / "f2d.xml"
    assert main(["face2d", str(face), "--level", "1", "-o", str(out)]) == 2
    assert "only a .fdp stream has levels" in capsys.readouterr().err and not out.exists()
