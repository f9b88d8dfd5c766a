"""Closed loop on truth we know: the built-in face animated by a known FAP sequence (jaw, lip
corners, blinks, brows, head nod, turn and roll), its feature points and four skull points
taken as markers with noise and gaps, written as TRC, ';'-CSV and C3D, captured back; then
spoilt at known frames (hiccups, each kind of slide, re-glued takes) and captured back."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from facecast.capture.detect import SLIDE_KINDS
from facecast.capture.marker_map import MarkerMap, MarkerMapError, read_marker_map
from facecast.capture.markers import MarkerData
from facecast.capture.solve import CaptureWarning, fill_gaps, parse_neutral, solve
from facecast.capture.stabilise import rigid_fit
from facecast.capture.synthetic import (
    SKULL,
    Hiccup,
    Slide,
    face_markers,
    inject,
    map_text,
    marker_name,
    reglue,
)
from facecast.capture.takes import solve_takes, take_names
from facecast.capture.writers import csv_text, trc_text, write_c3d
from facecast.cli.common import registry
from facecast.errors import OptionError
from facecast.model.fap_sequence import FapSequence
from tests.faces import animated_default_face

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
def clean():
    from facecast.animation.engine import Deformer

    face, _ = animated_default_face()
    seq = truth_sequence()
    data, mapping = face_markers(face, seq, Deformer(face))
    return seq, data, mapping


@pytest.fixture(scope="module")
def recording(clean):
    seq, data, mapping = clean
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


# --- spoilt takes: hiccups, slides, gaps and head motion injected at known frames ---------

#: Tolerances of where an event is found: a hiccup at exactly its injected frames (the pop is
#: a step in and out); a slide inside its injected frames, no more than its ramp (10 frames)
#: late at its start or early at its end (the ramps rise through the threshold).
HICCUP_AT = (60, 62)
RAMP = 10
SLIDE_AT = (120, 220)
SLIDE_SIZE = {"slide-x": 3.0, "slide-y": -3.0, "slide-z": 2.5, "slide-pitch": 2.0,
              "slide-yaw": -2.0, "slide-roll": 1.5}


def spoilt(data, mapping, slides=(), hiccups=(), seed=5):
    return inject(data, mapping, noise=NOISE, seed=seed, slides=slides, hiccups=hiccups,
                  gaps=((marker_name(GAP_MARKER), *GAP_SHORT), (marker_name(GAP_MARKER),
                                                                 *GAP_LONG)))


def check_slide(event, kind, first, last, size):
    assert event.kind == kind
    assert first <= event.first <= first + RAMP and last - RAMP <= event.last <= last, event
    assert event.peak == pytest.approx(size, rel=0.1)


@pytest.mark.parametrize("kind", SLIDE_KINDS)
def test_each_kind_of_slide_and_a_hiccup_found_where_injected(clean, kind):
    truth, data, mapping = clean
    take = spoilt(data, mapping, slides=(Slide(kind, *SLIDE_AT, SLIDE_SIZE[kind], RAMP),),
                  hiccups=(Hiccup(*HICCUP_AT, 4.0, (0.3, 1.0, 0.2)),))
    got = solve(take, mapping)
    hiccup, slide = got.events
    assert (hiccup.kind, hiccup.first, hiccup.last) == ("hiccup", *HICCUP_AT)
    assert hiccup.peak == pytest.approx(4.0, rel=0.1)
    check_slide(slide, kind, *SLIDE_AT, SLIDE_SIZE[kind])
    check_accuracy(truth, got.sequence)  # corrected: the targets hold
    # found but left alone, the slide spoils the FAPs (so the correction is what saves them)
    left = solve(take, mapping, slides="report")
    assert left.events == got.events
    unspoilt = solve(spoilt(data, mapping), mapping).displacement

    def off(capture):  # mm: the markers' mean distance from the unspoilt take's, the worst
        gap = np.linalg.norm(capture.displacement - unspoilt, axis=2)[slice(*SLIDE_AT)]
        return 1000 * np.nanmax(np.nanmean(gap, axis=0))

    assert off(got) < 0.3 and off(left) > 1.0, (off(got), off(left))


def test_clean_take_has_no_events_and_one_unstable_stab_marker_is_a_hiccup(clean):
    truth, data, mapping = clean
    got = solve(spoilt(data, mapping), mapping)
    assert got.events == ()
    assert np.nanmax(np.abs(got.pose)) < 0.5  # mm and degrees: noise only
    take = spoilt(data, mapping, hiccups=(Hiccup(200, 201, 5.0, (1.0, 0.0, 0.0), SKULL[0]),))
    (event,) = solve(take, mapping).events
    assert (event.kind, event.first, event.last) == ("hiccup", 200, 201)
    assert solve(take, mapping, hiccups="off").events == ()


@pytest.mark.parametrize("kind", ["trc", "csv-markers", "c3d"])
def test_closed_loop_with_everything_injected_through_each_format(clean, tmp_path, kind):
    """Noise, a short and a long gap, a hiccup, two slides (a translation and a turn) and the
    head nodding, turning and rolling: the events are found where they were put, the gaps
    leave exactly their frames absent, the FAPs meet the targets."""
    truth, data, mapping = clean
    slides = (Slide("slide-z", 110, 170, -2.0, RAMP), Slide("slide-roll", 190, 280, 1.0, RAMP))
    take = spoilt(data, mapping, slides=slides, hiccups=(Hiccup(*HICCUP_AT, 3.0),))
    take = MarkerData(take.names, take.positions, FPS, take.frame_numbers, "take")
    path = tmp_path / {"trc": "take.trc", "csv-markers": "take.csv", "c3d": "take.c3d"}[kind]
    if kind == "trc":
        path.write_text(trc_text(take))
    elif kind == "csv-markers":
        path.write_text(csv_text(take, delimiter=";"))
    else:
        write_c3d(take, path)
    got = solve(registry().load(path, kind), mapping)
    hiccup, one, two = got.events
    assert (hiccup.kind, hiccup.first, hiccup.last) == ("hiccup", *HICCUP_AT)
    check_slide(one, "slide-z", 110, 170, -2.0)
    check_slide(two, "slide-roll", 190, 280, 1.0)
    for fap in (53, 59):  # 8.3's long gap: absent there only
        assert np.flatnonzero(~got.sequence.mask[:, fap - 1]).tolist() == list(range(*GAP_LONG))
    assert np.flatnonzero(got.filled_frames).tolist() == list(range(*GAP_SHORT))  # filled
    check_accuracy(truth, got.sequence)


def test_filter_smooths_the_face_never_the_head(recording):
    truth, data, mapping = recording
    plain = solve(data, mapping)
    smooth = solve(data, mapping, filter_hz=6.0)
    head = [f - 1 for f in (48, 49, 50)]
    np.testing.assert_array_equal(plain.sequence.values[:, head], smooth.sequence.values[:, head])
    check_accuracy(truth, smooth.sequence)

    def error(got):
        ok = got.mask[:, 2]
        return np.sqrt(np.mean((got.values[ok, 2] - truth.values[ok, 2]) ** 2))

    assert error(smooth.sequence) < 0.7 * error(plain.sequence)  # the jitter is gone
    assert np.array_equal(plain.sequence.mask, smooth.sequence.mask)  # gaps stay gaps
    with pytest.raises(OptionError, match="half the frame rate"):
        solve(data, mapping, filter_hz=30.0)


def test_takes_share_the_master_neutral_and_fapu(clean):
    """A second take with every marker glued up to 1.5 mm elsewhere and the performer turned
    and moved in the room: with the delta its FAPs are on the master's neutral and FAPU and
    meet the targets; the offsets found are the re-gluing (up to the rigid part a fit of
    re-glued reference points cannot tell)."""
    truth, data, mapping = clean
    first = spoilt(data, mapping)
    moved, offsets = reglue(data, mapping, 1.5, seed=3)
    second = spoilt(moved, mapping, seed=6)
    master, take = solve_takes([first, second], mapping)
    assert take.fapu == master.fapu and take.neutral_points is master.neutral_points
    check_accuracy(truth, take.sequence)
    own = solve(second, mapping)
    assert abs(own.fapu.MNS / master.fapu.MNS - 1) > 0.02  # re-glued lips: another MNS
    cols = [data.index(m) for m in mapping.points]
    seen = master.base + take.delta + offsets[cols]  # the master's neutral, rigidly moved
    assert rigid_fit(master.base, seen[None]).residual[0] < 0.05e-3
    assert np.median(np.linalg.norm(take.delta, axis=1)) > 0.5e-3
    alone = solve_takes([first, second], mapping, delta=False)[1]
    assert alone.fapu == own.fapu and alone.delta is None


def test_output_names_of_takes_never_collide():
    assert take_names("out.fap", ["a/take.c3d"]) == ["out.fap"]
    assert take_names("o/out.fap", ["a.c3d", "b.trc"]) == ["o/out-a.fap", "o/out-b.fap"]
    names = take_names("out.fap", ["x/take.c3d", "y/take.c3d", "take-2.trc"])
    assert names == ["out-1-take.fap", "out-2-take.fap", "out-3-take-2.fap"]
    assert len(set(names)) == 3
