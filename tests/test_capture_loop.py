"""Closed loop on truth we know: the built-in face animated by a known FAP sequence (jaw, lip
corners, blinks, brows, head nod, turn and roll), its feature points and four skull points
taken as markers with noise and gaps, written as TRC, ';'-CSV and C3D, captured back."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from facecast.capture.marker_map import MarkerMap, MarkerMapError, read_marker_map
from facecast.capture.markers import MarkerData
from facecast.capture.solve import CaptureWarning, fill_gaps, parse_neutral, solve
from facecast.capture.synthetic import SKULL, face_markers, map_text, marker_name
from facecast.capture.writers import csv_text, trc_text, write_c3d
from facecast.cli.common import registry
from facecast.errors import OptionError
from facecast.model.fap_sequence import FapSequence

FPS = 60.0
N = 300
#: The FAPs the truth drives, each with its peak (FAPU).
TRUTH = {3: 500, 6: 120, 7: 120, 12: 150, 13: 150, 19: 1024, 20: 1024, 31: 200, 32: 200,
         35: 150, 36: 150, 48: 15000, 49: 20000, 50: 8000}
NOISE = 0.00005  # metres: 0.05 mm, an optical system's jitter
GAP_MARKER, GAP_SHORT, GAP_LONG = "8.3", (100, 104), (150, 180)


def truth_sequence() -> FapSequence:
    t = np.arange(N) / FPS
    v = np.zeros((N, 68))

    def bump(centre, width):
        return np.exp(-0.5 * ((t - centre) / width) ** 2)

    v[:, 2] = 500 * bump(1.5, 0.2)
    v[:, [5, 6]] = 120 * bump(2.1, 0.2)[:, None]
    v[:, [11, 12]] = 150 * bump(2.6, 0.2)[:, None]
    v[:, [18, 19]] = 1024 * (bump(3.2, 0.07) + bump(4.6, 0.07))[:, None]
    v[:, [30, 31]] = 200 * bump(3.8, 0.2)[:, None]
    v[:, [34, 35]] = 150 * bump(4.0, 0.2)[:, None]
    moving = np.clip((t - 0.9) / 0.3, 0, 1)  # the head starts still: the neutral is there
    v[:, 47] = 15000 * np.sin(2 * np.pi * t / 4.0) * moving
    v[:, 48] = 20000 * np.sin(2 * np.pi * t / 3.0) * moving
    v[:, 49] = 8000 * np.sin(2 * np.pi * t / 2.5) * moving
    return FapSequence(v, fps=FPS, name="truth")


@pytest.fixture(scope="module")
def recording():
    from facecast.animation.engine import Deformer
    from facecast.animation.fat import build_fat
    from facecast.model.default_face import default_face

    face, _ = build_fat(default_face())
    seq = truth_sequence()
    data, mapping = face_markers(face, seq, Deformer(face))
    rng = np.random.default_rng(12)
    pos = data.positions + rng.normal(scale=NOISE, size=data.positions.shape)
    k = data.index(marker_name(GAP_MARKER))
    pos[slice(*GAP_SHORT), k] = np.nan
    pos[slice(*GAP_LONG), k] = np.nan
    pos[:20, data.index(marker_name("4.5"))] = np.nan  # a marker found late
    data = MarkerData(data.names, pos, FPS, data.frame_numbers + 1, "take")
    return seq, data, mapping


def check_accuracy(truth: FapSequence, got: FapSequence) -> None:
    for fap, peak in TRUTH.items():
        ok = got.mask[:, fap - 1]
        assert ok.sum() > 0.8 * N, fap
        a, b = truth.values[ok, fap - 1], got.values[ok, fap - 1]
        corr = np.corrcoef(a, b)[0, 1]
        rmse = np.sqrt(np.mean((a - b) ** 2))
        assert corr >= 0.98 and rmse <= 0.05 * peak, (fap, corr, rmse / peak)


@pytest.mark.parametrize("kind", ["trc", "csv-markers", "c3d"])
def test_closed_loop_through_each_file_format(recording, tmp_path, kind):
    truth, data, mapping = recording
    path = tmp_path / {"trc": "take.trc", "csv-markers": "take.csv", "c3d": "take.c3d"}[kind]
    if kind == "trc":
        path.write_text(trc_text(data))
    elif kind == "csv-markers":
        path.write_text(csv_text(data, delimiter=";"))
    else:
        write_c3d(data, path)
    (tmp_path / "face.map").write_text(map_text(mapping))
    loaded = registry().load(path, kind)
    got = solve(loaded, read_marker_map((tmp_path / "face.map").read_bytes(), "face.map"))
    assert got.sequence.fps == FPS
    check_accuracy(truth, got.sequence)
    assert got.neutral[1] < 0.9 * FPS  # found in the still start
    # FAPU of the performer's neutral are the face's (the noise is 0.05 mm)
    assert got.fapu.MNS == pytest.approx(0.01806640625 / 1000, rel=0.02)


def test_gaps_short_filled_long_absent(recording):
    truth, data, mapping = recording
    got = solve(data, mapping).sequence
    for fap in (53, 59):  # the left outer lip corner, 8.3
        absent = np.flatnonzero(~got.mask[:, fap - 1])
        assert absent.tolist() == list(range(*GAP_LONG)), fap
    raw = np.full((10, 1, 3), 1.0)
    raw[2:4] = np.nan
    raw[6:9] = np.nan
    filled, count = fill_gaps(raw, 2)
    assert count == 2 and np.isnan(filled[6:9]).all() and np.isfinite(filled[:6]).all()


def test_head_rotation_signs_follow_the_standard(recording):
    """A positive FAP 48 nods down (the chin goes back and down), 49 turns to the face's
    left, 50 rolls to the face's right: the recovered signs are the truth's."""
    truth, data, mapping = recording
    got = solve(data, mapping).sequence
    for fap in (48, 49, 50):
        peak = int(np.argmax(truth.values[:, fap - 1]))
        assert got.values[peak, fap - 1] > 0.9 * truth.values[peak, fap - 1]


def test_without_three_stab_markers_the_head_is_left_still(recording):
    truth, data, mapping = recording
    two = MarkerMap(mapping.points, SKULL[:2])
    with pytest.warns(CaptureWarning, match="2 stabilisation markers"):
        got = solve(data, two).sequence
    assert not got.mask[:, 47:50].any()
    assert got.mask[:, 2].any()


def test_neutral_chosen_by_frame_numbers(recording):
    truth, data, mapping = recording
    assert parse_neutral("5-20") == (5, 20) and parse_neutral("7") == (7, 7)
    for bad in ("a", "9-3", "1-2-3"):
        with pytest.raises(OptionError):
            parse_neutral(bad)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = solve(data, mapping, neutral=(25, 35))
    assert got.neutral == (25, 35)
    check_accuracy(truth, got.sequence)
    with pytest.raises(OptionError, match="no such frame"):
        solve(data, mapping, neutral=(900, 910))


def test_a_map_without_the_fapu_points_is_named(recording):
    truth, data, mapping = recording
    points = {m: fp for m, fp in mapping.points.items() if fp not in ("9.15", "8.4")}
    with pytest.raises(MarkerMapError, match="^face.map: the FAPU need feature points no "
                                             "marker is mapped to: 9.15, 8.4$"):
        solve(data, MarkerMap(points, mapping.stab, source="face.map"))


def test_capture_axes_do_not_matter(recording):
    """The same take in a Z-up laboratory frame, turned and moved: the same FAPs."""
    truth, data, mapping = recording
    z_up = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]).T  # y -> z
    assert np.isclose(np.linalg.det(z_up), 1.0)
    moved = MarkerData(data.names, data.positions @ z_up.T + [1.5, -0.3, 1.7], FPS,
                       data.frame_numbers, "lab")
    a, b = solve(data, mapping).sequence, solve(moved, mapping).sequence
    np.testing.assert_array_equal(a.mask, b.mask)
    np.testing.assert_allclose(a.values, b.values, atol=1e-6 * 20000)
