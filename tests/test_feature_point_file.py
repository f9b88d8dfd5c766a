"""Feature point files: text and JSON forms, and clean errors on bad input."""

from __future__ import annotations

import warnings

import pytest

from facecast.codec.feature_point_file import read_feature_points, shared_vertices
from facecast.errors import FaceDefinitionError, FeaturePointWarning
from facecast.model.face_model import FeaturePointBinding


def test_text_and_json_forms(tmp_path):
    text = tmp_path / "p.txt"
    text.write_text("# comment\n2.1 12\n3.5 left_eye 0  # pupil\n")
    assert read_feature_points(text) == {"2.1": FeaturePointBinding("skin", 12),
                                         "3.5": FeaturePointBinding("left_eye", 0)}
    js = tmp_path / "p.json"
    js.write_text('\ufeff{"2.1": 12, "3.5": ["left_eye", 0], "3.6": {"mesh": "right_eye", '
                  '"vertex": 1}}', encoding="utf-8")
    points = read_feature_points(js, default_mesh="head")
    assert points["2.1"] == FeaturePointBinding("head", 12)
    assert points["3.6"] == FeaturePointBinding("right_eye", 1)


@pytest.mark.parametrize("content,line,message", [
    ("2.1 12\n12.1 5\n", 2, "not an MPEG-4 feature point"),
    ("2.1 twelve\n", 1, "expected a vertex index"),
    ("2.1 -4\n", 1, "negative"),
    ("2.1 1 2 3\n", 1, "expected 'ID VERTEX'"),
    ("2.1 1\n2.1 2\n", 2, "given twice"),
    ('{"2.1": 3,\n "9.4": 99999}', 2, "vertex 99999 is not in mesh 'skin'"),
    ('{"2.1": 3,\n "6.1": ["tongue", 1]}', 2, "on mesh 'tongue'"),
    ('{"2.1": [1,', None, "not valid JSON"),
    ('{"2.1": ' + "[" * 100_000 + "]" * 100_000 + "}", None, "JSON"),
])
def test_bad_files_name_the_file_and_line(tmp_path, content, line, message):
    path = tmp_path / "bad.fp"
    path.write_text(content)
    with pytest.raises(FaceDefinitionError, match=message) as info:
        read_feature_points(path, meshes={"skin": 100})
    assert info.value.path == str(path)
    if line is not None:
        assert info.value.line == line


# ---------------------------------------------------------------------- points that share a vertex
@pytest.mark.parametrize("content,line,points,meaning", [
    # the inner lip middles on one vertex: a mouth that cannot open
    ("2.1 12\n2.2 40\n2.3 40\n", 3, "2.2 (line 2) and 2.3", "a mouth with no slit"),
    # the upper and lower inner left eyelid: an eye that cannot open
    ('{"3.1": 7,\n "3.3": 7}', 2, "3.1 (line 1) and 3.3", "an eye with no slit"),
    # two chin points: nothing to part, but they can no longer move apart
    ("2.1 5\n2.10 5\n", 2, "2.1 (line 1) and 2.10", "they move as one"),
])
def test_points_on_one_vertex_warn_with_the_file_and_line(tmp_path, content, line, points,
                                                          meaning):
    path = tmp_path / "min.fp"
    path.write_text(content)
    with pytest.warns(FeaturePointWarning) as caught:
        bound = read_feature_points(path, meshes={"skin": 100})
    assert len(caught) == 1
    message = str(caught[0].message)
    assert message.startswith(f"{path}:{line}: feature points {points} share vertex ")
    assert meaning in message and "mesh 'skin'" in message
    assert len(bound) == content.count("\n") + (1 if content.startswith("{") else 0)


def test_the_same_index_on_two_meshes_is_two_vertices(tmp_path):
    path = tmp_path / "eyes.fp"
    path.write_text("3.5 left_eye 0\n3.6 right_eye 0\n2.2 skin 0\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_feature_points(path)
    assert shared_vertices(read_feature_points(path)) == []


def test_the_default_face_binds_every_point_to_its_own_vertex():
    from facecast.model.default_face import default_face

    assert shared_vertices(default_face(triangles=1000).feature_points) == []


# ---------------------------------------------------------------------- what the FAPU need
def test_the_fapu_name_every_missing_point_at_once():
    from facecast.model.default_face import default_face
    from facecast.mpeg4.fapu import MissingFeaturePointsError, fapu_from_points

    face = default_face(triangles=1000)
    points = face.feature_point_positions()
    for fp in ("3.1", "3.2", "8.3", "9.15"):  # both IRISD pairs, MW, and ENS and MNS
        del points[fp]
    with pytest.raises(MissingFeaturePointsError) as info:
        fapu_from_points(points)
    # data/fapu.csv: IRISD 3.1-3.3 or 3.2-3.4; ENS 3.5+3.6 to 9.15; MNS 9.15 to 2.2; MW 8.3-8.4
    assert info.value.missing == {"IRISD": (("3.1",), ("3.2",)), "ENS": (("9.15",),),
                                  "MNS": (("9.15",),), "MW": (("8.3",),)}
    assert info.value.points() == ("3.1", "9.15", "8.3")
    assert str(info.value) == ("the FAPU need feature points the face does not define: "
                               "IRISD: 3.1 (or 3.2); ENS: 9.15; MNS: 9.15; MW: 8.3")
    del points["3.4"]  # the right pair loses both ends: still one line, both alternatives
    with pytest.raises(MissingFeaturePointsError, match=r"IRISD: 3.1 \(or 3.2 and 3.4\)"):
        fapu_from_points(points)
