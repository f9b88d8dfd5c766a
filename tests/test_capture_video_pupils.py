"""Eyeball rotation (FAP 23-26) from a marker-less video: the built-in face rendered with a
known gaze (yaw and pitch of both eyes, a blink, head roll), captured back and compared."""

from __future__ import annotations

import numpy as np
import pytest

from facecast.model.fap_sequence import FapSequence
from tests.test_capture_video import correlations, render_truth

N, FPS = 60, 20.0
SIZE = (320, 240)
BLINK = 1.6  # seconds: the lids shut (FAP 19, 20 at 1024 IRISD)
EYEBALL = (23, 24, 25, 26)


def gaze_truth() -> FapSequence:
    """Parallel gaze sweeping left-right (0.22 rad) and up-down (0.14 rad), one blink, roll."""
    t = np.arange(N) / FPS
    v = np.zeros((N, 68))
    ramp = np.clip((t - 0.2) / 0.3, 0, 1)  # still at first: the neutral is there
    v[:, [22, 23]] = (22000 * np.sin(2 * np.pi * t / 2.0) * ramp)[:, None]
    v[:, [24, 25]] = (14000 * np.sin(2 * np.pi * t / 1.4 + 1.0) * ramp)[:, None]
    v[:, [18, 19]] = (1024 * np.exp(-0.5 * ((t - BLINK) / 0.07) ** 2))[:, None]
    v[:, 49] = 6000 * np.sin(2 * np.pi * t / 2.5) * ramp  # the head rolls: not gaze
    return FapSequence(v, fps=FPS, name="gaze truth")


@pytest.fixture(scope="module")
def captured(tmp_path_factory):
    from facecast.capture.video.capture import capture_video
    from facecast.capture.video.source import open_video
    from facecast.player.video import write_video

    truth = gaze_truth()
    path = tmp_path_factory.mktemp("pupils") / "gaze.mp4"
    write_video(render_truth(truth, SIZE), path, FPS, codec="mpeg4", crf=2)
    return truth, capture_video(open_video(path))


def test_gaze_recovered_with_the_standards_signs(captured):
    truth, got = captured
    seq = got.sequence
    assert set(EYEBALL) <= set(got.faps)
    corr = correlations(truth, seq, EYEBALL)
    for fap in EYEBALL:
        assert corr[fap] >= 0.8, corr
    # yaw positive toward the face's left (the picture's right), pitch positive down: the
    # signs and sizes at each truth's extremes, within a third
    for fap in EYEBALL:
        for peak in (int(np.argmax(truth.values[:, fap - 1])),
                     int(np.argmin(truth.values[:, fap - 1]))):
            near = [k for k in range(peak - 2, peak + 3) if seq.mask[k, fap - 1]]
            assert near, (fap, peak)
            k = min(near, key=lambda k: abs(k - peak))
            want, have = truth.values[k, fap - 1], seq.values[k, fap - 1]
            assert np.sign(have) == np.sign(want) and 0.67 < have / want < 1.5, (fap, k, have, want)


def test_shut_eye_leaves_gaze_absent(captured):
    truth, got = captured
    seq = got.sequence
    shut = truth.values[:, 18] > 0.6 * 1024  # the lid more than 60 % down
    assert shut.any()
    assert not seq.mask[shut][:, 22:26].any()
    open_ = truth.values[:, 18] < 0.2 * 1024
    assert seq.mask[open_][:, 22:26].mean() > 0.9


def test_eyeball_radius_is_the_built_in_faces():
    from facecast.animation.fat import fit_sphere
    from facecast.capture.video.pupils import EYEBALL_RADIUS_ES
    from facecast.model.default_face import default_face

    face = default_face()
    es = abs(face.feature_point_position("3.5")[0] - face.feature_point_position("3.6")[0])
    eye = face.feature_points["3.5"].mesh
    _, radius = fit_sphere(face.meshes[eye].vertices)
    assert EYEBALL_RADIUS_ES == pytest.approx(radius / es, rel=0.03)


def test_dark_centroid_is_sub_pixel():
    """A dark disc drawn at a sub-pixel centre is found there, from a start two pixels off;
    pixels outside the rows allowed are not counted; a bright window finds nothing."""
    from facecast.capture.video.pupils import dark_centroid

    yy, xx = np.mgrid[0:40, 0:50].astype(float)
    for cx, cy in ((20.3, 18.7), (24.75, 21.2)):
        inside = np.clip(6.0 - np.hypot(xx - cx, yy - cy) + 0.5, 0.0, 1.0)  # anti-aliased
        gray = 220.0 - 150.0 * inside
        got = dark_centroid(gray, np.array([cx + 2.0, cy - 1.5]), 8.0, 150.0, (0.0, 39.0))
        assert got == pytest.approx([cx, cy], abs=0.05)
    gray[:int(cy), :] = 20.0  # a dark band above the rows searched: left out
    got = dark_centroid(gray, np.array([cx, cy]), 8.0, 150.0, (cy - 0.4, 39.0), steps=1)
    assert got[1] > cy
    assert dark_centroid(np.full((40, 50), 220.0), np.array([20.0, 20.0]), 8.0, 150.0,
                         (0.0, 39.0)) is None


def test_rotations_are_relative_to_the_eye_corners():
    """A pupil that moves with its eye's corners (the head) is no gaze; one that moves between
    them turns the eyeball: toward the picture's right (the face's left) is +yaw, down is
    +pitch, arcsin of the shift over the eyeball's radius; a lost corner loses the yaw."""
    from facecast.capture.video.pupils import EYEBALL_RADIUS_ES, eyeball_rotations
    from facecast.mpeg4.fapu import AU_RADIANS

    es = 100.0
    r = EYEBALL_RADIUS_ES * es
    head = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.0], [0.0, 0.0]])  # the head moves right
    gaze = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 1.5], [-2.0, -1.5]])
    tracks = {"3.5": np.array([60.0, 40.0]) + head + gaze,
              "3.11": np.array([50.0, 40.0]) + head, "3.7": np.array([70.0, 40.0]) + head,
              "3.6": np.array([-40.0, 40.0]) + gaze}  # the right eye: no corners measured
    tracks["3.7"][3] = np.nan
    got = eyeball_rotations(tracks, es)
    yaw, pitch = np.arcsin(2.0 / r) / AU_RADIANS, np.arcsin(1.5 / r) / AU_RADIANS
    assert got[23][:3] == pytest.approx([0.0, 0.0, yaw])
    assert np.isnan(got[23][3])
    assert got[25] == pytest.approx([0.0, 0.0, pitch, -pitch])
    assert got[24] == pytest.approx([0.0, 0.0, yaw, -yaw]) and got[26][2] == pytest.approx(pitch)


def test_opening_ends_sub_pixel():
    from facecast.capture.video.pupils import opening_ends

    x = np.arange(40, dtype=float)
    profile = 12.0 * np.clip(np.minimum(x - 10.4, 29.7 - x), -1.0, 1.0)  # above 0 in (10.4, 29.7)
    assert opening_ends(profile, 20.0, 0.0) == pytest.approx((10.4, 29.7), abs=1e-6)
    assert opening_ends(profile, 5.0, 0.0) is None  # not inside the eye
    assert opening_ends(np.full(40, 12.0), 20.0, 0.0) is None  # runs off the picture
