"""Marker maps: text and JSON, feature point ids checked against the standard's table, and
every mapped marker checked against the data, each error naming the map's line."""

from __future__ import annotations

import pytest

from facecast.capture.marker_map import MarkerMapError, read_marker_map

TEXT = """# a head band and the mouth
HeadBandL  stab
HeadBandR  stab   # right side
Nose       stab
LMouthCorner 8.3
RMouthCorner 8.4
Scratch    ignore
"""


def test_text_map():
    m = read_marker_map(TEXT.encode(), "face.map")
    assert m.points == {"LMouthCorner": "8.3", "RMouthCorner": "8.4"}
    assert m.stab == ("HeadBandL", "HeadBandR", "Nose") and m.ignore == ("Scratch",)
    assert m.lines["RMouthCorner"] == 6


def test_json_map_is_the_same():
    text = ('{"HeadBandL": "stab", "HeadBandR": "stab", "Nose": "stab",\n'
            ' "LMouthCorner": "8.3", "RMouthCorner": "8.4", "Scratch": "ignore"}')
    m = read_marker_map(text.encode(), "face.json")
    t = read_marker_map(TEXT.encode(), "face.map")
    assert (m.points, m.stab, m.ignore) == (t.points, t.stab, t.ignore)
    assert m.lines["LMouthCorner"] == 2


@pytest.mark.parametrize("text, line, words", [
    (TEXT + "Chin 2.99\n", 8, "'2.99' is not an MPEG-4 feature point id"),
    (TEXT + "Chin 12.1\n", 8, "'12.1' is not an MPEG-4 feature point id"),
    (TEXT + "Lip 8.3\n", 8, "feature point 8.3 is given to LMouthCorner already"),
    (TEXT + "Nose 9.15\n", 8, "marker Nose is mapped twice"),
    (TEXT + "Chin 2.1 extra\n", 8, "expected 'MARKER FEATURE_POINT'"),
    ('{"Chin": "2.1",\n "Nose": 3}', 2, "as a string"),
    ('{"Chin": "2.1",\n "Nose": }', 2, "bad JSON"),
])
def test_bad_map_names_file_and_line(text, line, words):
    with pytest.raises(MarkerMapError) as caught:
        read_marker_map(text.encode(), "face.map")
    assert str(caught.value).startswith(f"face.map:{line}: ") and words in str(caught.value)


def test_empty_map():
    with pytest.raises(MarkerMapError, match="^face.map: the marker map names no marker"):
        read_marker_map(b"# nothing\n", "face.map")


def test_a_marker_the_data_lacks_is_named_with_the_map_line():
    m = read_marker_map(TEXT.encode(), "face.map")
    m.check(("HeadBandL", "HeadBandR", "Nose", "LMouthCorner", "RMouthCorner"))  # Scratch: fine
    with pytest.raises(MarkerMapError, match=r"^face.map:6: marker RMouthCorner is not in "
                                             r"take.trc"):
        m.check(("HeadBandL", "HeadBandR", "Nose", "LMouthCorner"), "take.trc")


def test_the_documented_example_map_reads():
    """docs/capture.md's example map is a map this reader takes, as documented."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "capture.md").read_text()
    block = doc.split("One marker a line; `#` starts a comment:\n\n", 1)[1].split("\n\n")[0]
    m = read_marker_map("\n".join(line[4:] for line in block.splitlines()).encode(), "doc")
    assert m.stab == ("HeadBandL", "HeadBandR", "NoseBridge", "Sideburn_L")
    assert m.points == {"LMouthCorner": "8.3", "RMouthCorner": "8.4", "Chin": "2.1"}
    assert m.ignore == ("Scratch",)
