"""Marker file readers (TRC, CSV, C3D) and their FileFormat rows: positions in metres, NaN
for missing samples, the rate and the frame numbers from the file, one located error for bad
input."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.capture.markers import MarkerData
from facecast.capture.readers import MarkerFileError, read_c3d, read_csv, read_trc
from facecast.capture.writers import csv_text, trc_text, write_c3d
from facecast.cli.common import registry
from facecast.errors import OptionError

# The Motion Analysis / OpenSim layout, written out by hand: 5 header lines, a blank line,
# then Frame# Time X Y Z ...; marker 2 is not seen in frame 2 (empty fields).
TRC = (
    "PathFileType\t4\t(X/Y/Z)\tsubject01.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
    "OrigNumFrames\n"
    "60.00\t60.00\t3\t2\tmm\t60.00\t1\t3\n"
    "Frame#\tTime\tLMouthCorner\t\t\tNose\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0.000000\t10.0\t20.0\t30.0\t1.0\t2.0\t3.0\n"
    "2\t0.016667\t11.0\t21.0\t31.0\t\t\t\n"
    "3\t0.033333\t12.0\t22.0\t32.0\t1.5\t2.5\t3.5\n"
)


def test_trc_reads_the_opensim_layout():
    data = read_trc(TRC.encode(), "subject01.trc")
    assert data.names == ("LMouthCorner", "Nose") and data.fps == 60.0
    assert data.frame_numbers.tolist() == [1, 2, 3]
    assert data.positions.shape == (3, 2, 3)
    np.testing.assert_allclose(data.positions[2, 0], [0.012, 0.022, 0.032])
    assert np.isnan(data.positions[1, 1]).all() and np.isfinite(data.positions[0]).all()


def test_trc_units_from_the_header_or_the_override():
    cm = TRC.replace("\tmm\t", "\tcm\t")
    assert read_trc(cm.encode(), "a.trc").positions[0, 0, 0] == pytest.approx(0.10)
    assert read_trc(TRC.encode(), "a.trc", units="m").positions[0, 0, 0] == pytest.approx(10.0)
    with pytest.raises(OptionError, match="unknown unit"):
        read_trc(TRC.replace("\tmm\t", "\tinch\t").encode(), "a.trc")


@pytest.mark.parametrize("text, line, words", [
    (TRC.rsplit("\t", 3)[0] + "\n", 9, "5 columns, expected 8"),  # a truncated last row
    (TRC.replace("11.0\t21.0", "11.0\t21.0\t5"), 8, "9 columns, expected 8"),
    (TRC.replace("12.0\t22.0", "12.0\tx"), 9, "'x', not a number"),
    ("".join(TRC.splitlines(True)[:6]), 6, "no frames"),
])
def test_trc_bad_input_is_one_error_naming_file_and_line(text, line, words):
    with pytest.raises(MarkerFileError) as caught:
        read_trc(text.encode(), "take.trc")
    assert str(caught.value).startswith(f"take.trc:{line}: ") and words in str(caught.value)


# Semicolons, a frame column, NAME_x;NAME_y;NAME_z, NA / empty / NaN for missing samples and a
# long run of frames at the start where one marker is not seen, as tracking tools write it.
CSV = "\n".join(
    ["frame;time;Chin_x;Chin_y;Chin_z;Brow_x;Brow_y;Brow_z"]
    + [f"{k};{k / 100:.2f};NA;;NaN;{k}.5;2;3" for k in range(40)]
    + [f"{k};{k / 100:.2f};1,5;2;3;{k}.5;2;3".replace("1,5", "1.5") for k in range(40, 45)]
) + "\n"


def test_csv_semicolons_missing_samples_and_a_long_leading_gap():
    data = read_csv(CSV.encode(), "take.csv")
    assert data.names == ("Chin", "Brow") and data.fps == 100.0
    assert data.frame_numbers.tolist() == list(range(45))
    assert np.isnan(data.positions[:40, 0]).all() and np.isfinite(data.positions[40:]).all()
    np.testing.assert_allclose(data.positions[44, 0], [0.0015, 0.002, 0.003])  # mm by default


def test_csv_commas_units_and_rate_comments():
    text = "# units: cm\n# fps: 120\nFrame,A_x,A_y,A_z\n7,1,2,3\n8,1,2,\n"
    data = read_csv(text.encode(), "a.csv")
    assert data.fps == 120.0 and data.frame_numbers.tolist() == [7, 8]
    np.testing.assert_allclose(data.positions[0, 0], [0.01, 0.02, 0.03])
    assert np.isnan(data.positions[1, 0, 2])


@pytest.mark.parametrize("text, line, words", [
    ("frame;time;A_x;A_y;A_z\n0;0;1;2;3\n1;0.01;1;2\n", 3, "4 columns, expected 5"),
    ("frame;time;A_x;A_y\n0;0;1;2\n", 1, "marker A lacks z"),
    ("frame;time;A_x;A_y;A_z\n", 1, "no frames"),
    ("time;A_x;A_y;A_z;B\n0;1;2;3;4\n", 1, "column 5 ('B')"),
    ("frame;A_x;A_y;A_z\n0;1;2;3\n", 1, "no frame rate"),
])
def test_csv_bad_input_is_one_error_naming_file_and_line(text, line, words):
    with pytest.raises(MarkerFileError) as caught:
        read_csv(text.encode(), "take.csv")
    assert str(caught.value).startswith(f"take.csv:{line}: ") and words in str(caught.value)


def _data() -> MarkerData:
    rng = np.random.default_rng(3)
    pos = rng.normal(scale=0.05, size=(20, 3, 3))
    pos[:6, 1] = np.nan  # a marker seen late
    pos[10, 2] = np.nan
    return MarkerData(("Nose", "LMouthCorner", "HeadBand"), pos, 120.0, np.arange(5, 25),
                      "take")


@pytest.mark.parametrize("units", ["mm", "m"])
def test_c3d_through_ezc3d_units_and_gaps(tmp_path, units):
    data = _data()
    path = tmp_path / "take.c3d"
    write_c3d(data, path, units=units)
    back = read_c3d(path.read_bytes(), str(path))
    assert back.names == data.names and back.fps == 120.0
    np.testing.assert_array_equal(np.isnan(back.positions), np.isnan(data.positions))
    np.testing.assert_allclose(back.positions, data.positions, atol=1e-6)


def test_c3d_corrupt_is_one_error(tmp_path):
    path = tmp_path / "take.c3d"
    write_c3d(_data(), path)
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(path.read_bytes()[:700])
    with pytest.raises(MarkerFileError, match=rf"^{cut}: "):
        registry().load(cut)


def test_registry_sniffs_loads_and_describes_each_marker_format(tmp_path):
    data = _data()
    files = {"trc": tmp_path / "a.trc", "csv-markers": tmp_path / "a.csv",
             "c3d": tmp_path / "a.c3d"}
    files["trc"].write_text(trc_text(data))
    files["csv-markers"].write_text(csv_text(data, units="cm"))
    write_c3d(data, files["c3d"])
    reg = registry()
    for name, path in files.items():
        renamed = path.with_suffix(".dat")  # found by content, not by name
        path.rename(renamed)
        assert reg.identify(renamed).name == name
        loaded = reg.load(renamed, name)
        np.testing.assert_allclose(loaded.positions, data.positions, atol=1e-6)
        fmt, facts = reg.describe(renamed)
        assert facts["frames"] == 20 and facts["markers"] == list(data.names)
        assert facts["missing_samples"] == 7
        assert reg.lines(facts)[0] == f"file:      {renamed}"
    # the demo's .fap is not taken for marker data
    assert reg.identify_bytes(b"2.1 demo 25 10\n", "x.csv").name == "fap"
