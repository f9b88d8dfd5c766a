"""``facecast capture markers``: marker file + map to a .fap file; bad input is one line
naming the file and place, exit 2, and no output written."""

from __future__ import annotations

import numpy as np
import pytest
from lxml import etree

from facecast.capture.marker_map import read_marker_map
from facecast.capture.markers import MarkerData
from facecast.capture.synthetic import Hiccup, Slide, face_markers, inject, map_text, marker_name
from facecast.capture.writers import csv_text, trc_text, write_c3d
from facecast.cli import main
from facecast.codec.fap_text import read_fap
from facecast.codec.feature_point_file import read_feature_points
from tests.faces import animated_default_face

from .test_capture_loop import TRUTH, truth_sequence


@pytest.fixture(scope="module")
def take(tmp_path_factory):

    face, _ = animated_default_face()
    data, mapping = face_markers(face, truth_sequence())
    folder = tmp_path_factory.mktemp("take")
    (folder / "take.csv").write_text(csv_text(data, units="cm"))
    (folder / "take.trc").write_text(trc_text(data))
    (folder / "face.map").write_text(map_text(mapping))
    return folder, data, face


def test_markers_to_fap(take, tmp_path, capsys):
    folder, data, face = take
    out = tmp_path / "out.fap"
    points = tmp_path / "perf.points"
    code = main(["capture", "markers", str(folder / "take.csv"), "--map",
                 str(folder / "face.map"), "-o", str(out), "--points-out", str(points)])
    assert code == 0, capsys.readouterr().err
    said = capsys.readouterr().out
    assert "neutral: frames 0..11" in said and "4 stabilisation markers" in said
    seq = read_fap(out)
    truth = truth_sequence()
    assert seq.n_frames == truth.n_frames and seq.fps == truth.fps
    for fap in TRUTH:
        assert np.corrcoef(seq.values[:, fap - 1], truth.values[:, fap - 1])[0, 1] > 0.999
    # the neutral's feature points: a points file and a mesh that facecast fat reads
    bound = read_feature_points(points)
    assert len(bound) == len(face.feature_points)
    face_xml = tmp_path / "perf.xml"
    assert main(["fat", str(tmp_path / "perf.obj"), "--points", str(points), "-o",
                 str(face_xml), "-q"]) == 0
    from facecast.codec.face_xml import read_face

    performer = read_face(face_xml)
    assert performer.fapu.MW == pytest.approx(face.fapu.MW, rel=1e-3)


def test_units_and_neutral_options(take, tmp_path, capsys):
    folder, _, _ = take
    out = tmp_path / "out.fap"
    # the CSV is in cm: read as mm the face is 10 times smaller, the FAPs (ratios) the same
    assert main(["capture", "markers", str(folder / "take.csv"), "--map",
                 str(folder / "face.map"), "-o", str(out), "--units", "mm", "--neutral",
                 "3-8", "-q"]) == 0
    seq = read_fap(out)
    assert np.corrcoef(seq.values[:, 2], truth_sequence().values[:, 2])[0, 1] > 0.999
    assert capsys.readouterr().out == ""


def _fails(capsys, argv: list[str], out) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not out.exists(), err
    return err[0]


def test_bad_input_is_one_line_exit_2_no_output(take, tmp_path, capsys):
    folder, data, _ = take
    out = tmp_path / "out.fap"
    take_csv, the_map = str(folder / "take.csv"), str(folder / "face.map")
    base = ["capture", "markers", take_csv, "--map", the_map, "-o", str(out)]
    bad_map = tmp_path / "bad.map"
    bad_map.write_text("# map\nHead stab\nSomeone 2.1\n")
    line = _fails(capsys, ["capture", "markers", take_csv, "--map", str(bad_map), "-o",
                           str(out)], out)
    assert line.startswith(f"facecast: error: {bad_map}:2: marker Head is not in {take_csv}")
    empty = tmp_path / "empty.trc"
    empty.write_text("".join(trc_text(data).splitlines(True)[:6]))
    line = _fails(capsys, ["capture", "markers", str(empty), "--map", the_map, "-o",
                           str(out)], out)
    assert line == f"facecast: error: {empty}:6: no frames"
    corrupt = tmp_path / "cut.c3d"
    write_c3d(MarkerData(data.names[:3], data.positions[:50, :3], 60.0, np.arange(50)),
              corrupt)
    corrupt.write_bytes(corrupt.read_bytes()[:1500])
    line = _fails(capsys, ["capture", "markers", str(corrupt), "--map", the_map, "-o",
                           str(out)], out)
    assert line.startswith(f"facecast: error: {corrupt}: truncated C3D file")
    line = _fails(capsys, base + ["--neutral", "5-x"], out)
    assert line == "facecast: error: --neutral 5-x: expected FRAME or FIRST-LAST"
    line = _fails(capsys, base + ["--units", "inch"], out)
    assert line.startswith("facecast: error: --units inch: unknown unit")
    line = _fails(capsys, ["capture", "markers", the_map, "--map", the_map, "-o", str(out)],
                  out)
    assert "capture markers reads" in line


def test_takes_with_report_and_log(take, tmp_path, capsys):
    """Two takes: the clean one as the master, and one with a hiccup and a slide; each has
    its .fap (OUT-STEM.fap), its per-frame log, and one report page shows both."""
    folder, data, _ = take
    mapping = read_marker_map((folder / "face.map").read_bytes(), "face.map")
    spoilt = inject(data, mapping, noise=5e-5, hiccups=(Hiccup(60, 62, 4.0),),
                    slides=(Slide("slide-y", 120, 220, 3.0),))
    (tmp_path / "spoilt.trc").write_text(trc_text(spoilt))
    out = tmp_path / "out.fap"
    code = main(["capture", "markers", str(folder / "take.trc"), str(tmp_path / "spoilt.trc"),
                 "--map", str(folder / "face.map"), "-o", str(out), "--report",
                 str(tmp_path / "r.html"), "--log", str(tmp_path / "frames.csv")])
    assert code == 0, capsys.readouterr().err
    said = capsys.readouterr().out
    assert "hiccup: frames 60..62" in said and "the face translates up" in said
    assert "FAPU and neutral: the master's" in said
    assert not out.exists()
    truth = truth_sequence()
    for name in ("out-take.fap", "out-spoilt.fap"):
        seq = read_fap(tmp_path / name)
        for fap in TRUTH:
            assert np.corrcoef(seq.values[:, fap - 1], truth.values[:, fap - 1])[0, 1] > 0.98
    rows = (tmp_path / "frames-spoilt.csv").read_text().splitlines()
    header = rows[0].split(",")
    events = [r.split(",")[header.index("events")] for r in rows[1:]]
    assert [i for i, e in enumerate(events) if "hiccup" in e] == [60, 61, 62]
    slid = [i for i, e in enumerate(events) if "slide-y" in e]
    assert 120 <= slid[0] <= 130 and 210 <= slid[-1] <= 220
    assert all(e == "" for e in (r.split(",")[header.index("events")] for r in
                                 (tmp_path / "frames-take.csv").read_text().splitlines()[1:]))
    page = (tmp_path / "r.html").read_text()
    doc = etree.HTML(page)
    assert len(doc.xpath("//*[local-name()='svg']")) >= 10
    cells = [[td.text for td in tr.findall("td")] for tr in doc.xpath("//table/tr")[1:]]
    assert [c[1:3] for c in cells] == [["hiccup", "60..62"], ["slide-y", cells[1][2]]]


def test_option_errors_of_the_steps(take, tmp_path, capsys):
    folder, _, _ = take
    out = tmp_path / "out.fap"
    base = ["capture", "markers", str(folder / "take.trc"), "--map", str(folder / "face.map"),
            "-o", str(out)]
    line = _fails(capsys, base + ["--filter", "40"], out)
    assert line == ("facecast: error: --filter 40: the cut-off must be above 0 and below "
                    "half the frame rate (30 Hz)")
    assert _fails(capsys, base + ["--filter", "x"], out) == \
        "facecast: error: --filter x: expected a number"
    line = _fails(capsys, base + ["--hiccups", "mend"], out)
    assert line == "facecast: error: --hiccups mend: expected one of fix, report, off"
    line = _fails(capsys, base + ["--max-gap", "-1"], out)
    assert line.startswith("facecast: error: --max-gap -1:")


def test_steps_switched_off(take, tmp_path, capsys):
    """No stabilisation: the head is left still (absent); no gap filling: a gap stays one."""
    folder, data, _ = take
    mapping = read_marker_map((folder / "face.map").read_bytes(), "face.map")
    pos = data.positions.copy()
    pos[100:103, data.index(marker_name("2.1"))] = np.nan
    (tmp_path / "gap.trc").write_text(trc_text(MarkerData(data.names, pos, data.fps,
                                                          data.frame_numbers)))
    out = tmp_path / "out.fap"
    args = ["capture", "markers", str(tmp_path / "gap.trc"), "--map", str(folder / "face.map"),
            "-o", str(out), "-q"]
    assert main(args) == 0
    assert read_fap(out).mask[100:103, 2].all()  # filled
    assert main(args + ["--max-gap", "0", "--no-stabilise"]) == 0
    seq = read_fap(out)
    assert not seq.mask[100:103, 2].any() and seq.mask[:100, 2].all()
    assert not seq.mask[:, 47:50].any()
    assert mapping.stab  # the map has them: the switch left them out
