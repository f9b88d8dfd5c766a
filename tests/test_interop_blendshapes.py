"""ARKit blendshapes <-> FAPs, and the files of Live Link Face, MediaPipe and OpenFace.

The files are built here as each tool lays them out (the source of each layout is named where
it is built); converted FAPs are checked on the default face through the deformation engine:
the right feature point moves the right way."""

from __future__ import annotations

import json

import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.cli import main
from facecast.interop.arkit import (
    ARKIT_NAMES,
    MEDIAPIPE_NAMES,
    InteropFormatError,
    Take,
    blendshape_matrix,
    canonical_name,
    faps_from_weights,
    round_trip,
    weights_from_faps,
)
from facecast.interop.livelink import LIVELINK_HEADER, format_livelink, parse_livelink
from facecast.interop.mediapipe import parse_mediapipe
from facecast.interop.openface import parse_openface
from facecast.model.fap_sequence import FapSequence
from tests.faces import animated_default_face

# Live Link Face CSV header, as capture-synthesis.md section 8 gives it from a real export
# (alexdjulin/LiveLinkFace-CSV-Retarget-For-Motionbuilder, JimWest/PyLiveLinkFace): ARKit's
# order in PascalCase but JawRight,JawLeft and MouthRight,MouthLeft swapped; 9 rotations.
LIVELINK_COLUMNS = (
    "Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,EyeLookInLeft,EyeLookOutLeft,"
    "EyeLookUpLeft,EyeSquintLeft,EyeWideLeft,EyeBlinkRight,EyeLookDownRight,EyeLookInRight,"
    "EyeLookOutRight,EyeLookUpRight,EyeSquintRight,EyeWideRight,JawForward,JawRight,JawLeft,"
    "JawOpen,MouthClose,MouthFunnel,MouthPucker,MouthRight,MouthLeft,MouthSmileLeft,"
    "MouthSmileRight,MouthFrownLeft,MouthFrownRight,MouthDimpleLeft,MouthDimpleRight,"
    "MouthStretchLeft,MouthStretchRight,MouthRollLower,MouthRollUpper,MouthShrugLower,"
    "MouthShrugUpper,MouthPressLeft,MouthPressRight,MouthLowerDownLeft,MouthLowerDownRight,"
    "MouthUpperUpLeft,MouthUpperUpRight,BrowDownLeft,BrowDownRight,BrowInnerUp,BrowOuterUpLeft,"
    "BrowOuterUpRight,CheekPuff,CheekSquintLeft,CheekSquintRight,NoseSneerLeft,NoseSneerRight,"
    "TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,"
    "RightEyePitch,RightEyeRoll").split(",")


def livelink_text(rows: list[dict[str, float]], start: str = "12:27:47:47.169",
                  step: int = 2) -> str:
    """A Live Link Face CSV as the app writes it: the header, then per frame the timecode
    HH:MM:SS:FF.fff (frames at 60 per second, a 30 fps take stepping 2), the count 61, 52
    weights with ten decimals and the 9 rotations (real rows: 12:27:47:47.169,
    ...:49.169). Layout: a real export in alexdjulin/LiveLinkFace-CSV-Retarget-For-Motionbuilder
    and the writer of JimWest/PyLiveLinkFace (../shared/spec/capture-synthesis.md, section 8)."""
    h, m, s, f = start.split(":")
    ticks = ((int(h) * 60 + int(m)) * 60 + int(s)) * 60 + float(f)
    lines = [",".join(LIVELINK_COLUMNS)]
    for k, row in enumerate(rows):
        t = ticks + k * step
        whole = int(t)
        secs = whole // 60
        stamp = (f"{secs // 3600:02d}:{secs // 60 % 60:02d}:{secs % 60:02d}:{whole % 60:02d}."
                 f"{round((t - whole) * 1000):03d}")
        values = [f"{row.get(name, 0.0):.10f}" for name in LIVELINK_COLUMNS[2:]]
        lines.append(",".join([stamp, "61", *values]))
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ the names


def test_names_follow_each_tool():
    assert len(ARKIT_NAMES) == 52 and len(set(ARKIT_NAMES)) == 52
    assert ARKIT_NAMES[0] == "eyeBlinkLeft" and ARKIT_NAMES[17] == "jawOpen"
    assert ARKIT_NAMES[-1] == "tongueOut"
    # MediaPipe (face_blendshapes_graph.cc): 0 _neutral, then ASCII order without tongueOut
    assert MEDIAPIPE_NAMES[0] == "_neutral" and len(MEDIAPIPE_NAMES) == 52
    assert (MEDIAPIPE_NAMES[1], MEDIAPIPE_NAMES[9], MEDIAPIPE_NAMES[25],
            MEDIAPIPE_NAMES[51]) == ("browDownLeft", "eyeBlinkLeft", "jawOpen", "noseSneerRight")
    assert list(LIVELINK_HEADER) == LIVELINK_COLUMNS and len(LIVELINK_HEADER) == 63
    for spelling in ("EyeBlinkLeft", "eyeBlinkLeft", "eyeblinkleft", "eyeBlink_L",
                     " EYEBLINKLEFT "):
        assert canonical_name(spelling) == "eyeBlinkLeft"
    assert canonical_name("eyeBlink_R") == "eyeBlinkRight"
    assert canonical_name("_neutral") is None and canonical_name("HeadYaw") is None


def test_the_table_has_a_derivation_per_shape_and_fap_values_in_range():
    from facecast.interop.arkit import derivations
    from facecast.mpeg4.faps import FAPS

    m = blendshape_matrix()
    assert m.shape == (52, 68) and np.all(np.any(m != 0, axis=1))
    assert set(derivations()) == set(ARKIT_NAMES) and all(derivations().values())
    # no shape asks a translation FAP for more than its intra range allows
    for f in FAPS[2:]:
        if f.motion == "translation" and f.i_range:
            assert np.abs(m[:, f.index]).max() <= f.i_range * f.quant_step, f.name


# ------------------------------------------------------------------ motion on the default face


@pytest.fixture(scope="module")
def engine():
    face, _ = animated_default_face(4000)
    return face, Deformer(face)


def _point(face, deformer, positions, fp):
    b = face.feature_points[fp]
    return positions[deformer.slices[b.mesh].start + b.vertex]


def _moves(engine, seq: FapSequence, frame: int, fp: str) -> np.ndarray:
    face, d = engine
    values = d.effective_values(seq)[frame]
    return (_point(face, d, d.deform(values), fp)
            - _point(face, d, d.deform(np.zeros(68)), fp))


def test_livelink_shapes_move_the_right_feature_points(engine):
    face, _ = engine
    # the standard's left (feature points 3.1, 8.3) is the face's own left: +x in facecast
    assert face.feature_point_position("3.1")[0] > 0 and face.feature_point_position("8.3")[0] > 0
    text = livelink_text([{}, {"JawOpen": 1.0}, {"EyeBlinkLeft": 1.0},
                          {"MouthSmileLeft": 1.0}])
    seq = parse_livelink(text.encode(), "take.csv").to_sequence()
    assert seq.n_frames == 4 and seq.fps == 30.0
    assert list(seq.frame_numbers) == [0, 1, 2, 3]
    jaw = _moves(engine, seq, 1, "2.1")
    assert jaw[1] < -0.5 * 1024 * face.fapu.MNS  # the chin goes down about one MNS0
    lid = _moves(engine, seq, 2, "3.1")
    assert lid[1] < -0.8 * 1024 * face.fapu.IRISD  # the left upper lid closes
    assert np.allclose(_moves(engine, seq, 2, "3.2"), 0.0)  # the right one stays
    corner = _moves(engine, seq, 3, "8.3")
    assert corner[1] > 0 and corner[0] > 0  # up and out, toward the face's left
    assert np.allclose(_moves(engine, seq, 3, "8.4"), 0.0)


def test_head_yaw_and_eye_yaw_turn_toward_the_face_s_left(engine):
    # ARKit's face frame is right-handed, +x the face's left, +z out of the face: a positive
    # yaw about +y turns the face toward its own left, as FAP 49 (positive: left) does.
    text = livelink_text([{}, {"HeadYaw": 0.3}, {"LeftEyeYaw": 0.3, "RightEyeYaw": 0.3},
                          {"HeadPitch": 0.3}])
    seq = parse_livelink(text.encode(), "take.csv").to_sequence()
    assert seq.values[1, 48] == pytest.approx(30000)
    nose = _moves(engine, seq, 1, "9.3")
    assert nose[0] > 0  # the nose tip swings toward +x, the face's left
    pupil = _moves(engine, seq, 2, "3.5")
    assert pupil[0] > 0
    assert _moves(engine, seq, 3, "9.3")[1] < 0  # positive pitch nods down


# ------------------------------------------------------------------ both directions


def test_weights_recover_from_their_faps_on_independent_shapes():
    independent = ["jawOpen", "eyeBlinkLeft", "eyeBlinkRight", "browInnerUp",
                   "browOuterUpLeft", "cheekPuff", "mouthSmileRight", "noseSneerLeft",
                   "mouthFrownLeft", "tongueOut", "mouthPucker", "eyeLookOutLeft"]
    cols = [ARKIT_NAMES.index(n) for n in independent]
    assert np.linalg.matrix_rank(blendshape_matrix()[cols]) == len(cols)
    rng = np.random.default_rng(5)
    weights = np.zeros((40, 52))
    weights[:, cols] = rng.uniform(0, 1, (40, len(cols)))
    got = weights_from_faps(faps_from_weights(weights))
    assert np.all((got >= 0) & (got <= 1))
    assert np.abs(got - weights).max() < 0.02


def test_bounded_fit_matches_an_independent_solver():
    from scipy.optimize import lsq_linear

    from facecast.interop.arkit import DAMPING

    rng = np.random.default_rng(2)
    faps = rng.normal(0, 200, (4, 68))  # FAP values no weights give exactly
    got = weights_from_faps(faps)
    m = blendshape_matrix()
    used = np.any(m != 0, axis=0)
    scale = np.abs(m).max(axis=0)[used]
    a = np.vstack([(m[:, used] / scale).T, np.sqrt(DAMPING) * np.eye(52)])
    for k in range(len(faps)):
        b = np.concatenate([faps[k, used] / scale, np.zeros(52)])
        ref = lsq_linear(a, b, bounds=(0, 1), tol=1e-12).x
        assert np.abs(got[k] - ref).max() < 1e-5


def test_round_trip_reports_what_the_shapes_cannot_express():
    weights = np.zeros((3, 52))
    weights[:, ARKIT_NAMES.index("jawOpen")] = 0.5
    faps = faps_from_weights(weights)
    faps[:, 64] = 200  # raise_l_ear: no ARKit shape moves the ears (group 10)
    trip = round_trip(faps)
    assert trip.residual_by_group[2] < 1.0
    assert trip.residual_by_group[10] == pytest.approx(np.sqrt(200 ** 2 * 1 / 4))  # 1 of 4


# ------------------------------------------------------------------ MediaPipe


def _mp_categories(scores: dict[str, float], python: bool) -> list[dict]:
    # A Face Landmarker category: index, score, categoryName and displayName (JavaScript API,
    # FaceLandmarkerResult.faceBlendshapes[i].categories) or category_name and display_name
    # (Python API, face_blendshapes[i] as Category objects written out by their fields).
    name_key, display_key = ("category_name", "display_name") if python else (
        "categoryName", "displayName")
    return [{"index": i, "score": scores.get(name, 0.0), name_key: name, display_key: ""}
            for i, name in enumerate(MEDIAPIPE_NAMES)]


def test_mediapipe_json_layouts(engine):
    # Layouts: the Face Landmarker result of MediaPipe Tasks, as JSON.stringify writes the web
    # API's FaceLandmarkerResult (faceBlendshapes: Classifications[], each with categories of
    # {index, score, categoryName, displayName}, and headIndex/headName), and as the Python
    # API's FaceLandmarkerResult.face_blendshapes (lists of Category with category_name)
    # serialised per frame; indices and names from face_blendshapes_graph.cc (index 0
    # _neutral), per ../shared/spec/capture-synthesis.md section 8.
    js = [{"faceBlendshapes": [{"categories": _mp_categories({"jawOpen": 1.0}, False),
                                "headIndex": -1, "headName": ""}],
           "timestampMs": 1000 + 33.3 * k} for k in range(2)]
    js.append({"faceBlendshapes": [], "timestampMs": 1066.6})  # no face found
    seq = parse_mediapipe(json.dumps(js).encode(), "js.json").to_sequence()
    assert seq.n_frames == 3 and seq.fps == 30.0
    assert seq.values[0, 2] == 1024 and not seq.mask[2].any()
    py = {"fps": 25, "frames": [{"face_blendshapes": [_mp_categories({"eyeBlinkLeft": 1.0},
                                                                     True)]}]}
    seq = parse_mediapipe(json.dumps(py).encode(), "py.json").to_sequence()
    assert seq.fps == 25 and seq.values[0, 18] == 1024  # FAP 19 close_t_l_eyelid
    bare = [_mp_categories({"mouthSmileLeft": 1.0}, False)]
    seq = parse_mediapipe(json.dumps(bare).encode(), "bare.json").to_sequence()
    corner = _moves(engine, seq, 0, "8.3")
    assert corner[1] > 0


def test_mediapipe_csv():
    header = "timestamp_ms," + ",".join(MEDIAPIPE_NAMES)
    row = ["0"] + ["0"] * 52
    row[1 + MEDIAPIPE_NAMES.index("jawOpen")] = "0.5"
    text = "\n".join([header, ",".join(row), "33", ",".join(["66.7"] + row[1:])]) + "\n"
    seq = parse_mediapipe(text.encode(), "mp.csv").to_sequence()
    assert seq.n_frames == 3 and seq.values[0, 2] == 512
    assert not seq.mask[1].any() and seq.mask[2, 2]


# ------------------------------------------------------------------ OpenFace


def openface_text(rows: list[dict[str, float]]) -> str:
    """An OpenFace 2.0 FeatureExtraction CSV: its columns in RecorderCSV.cpp's order (wiki
    "Output Format"), names after the first preceded by a space, as OpenFace writes them."""
    aus = ["01", "02", "04", "05", "06", "07", "09", "10", "12", "14", "15", "17", "20", "23",
           "25", "26", "45"]
    cols = ["frame", "face_id", "timestamp", "confidence", "success"]
    cols += [f"gaze_{e}_{a}" for e in "01" for a in "xyz"] + ["gaze_angle_x", "gaze_angle_y"]
    cols += [f"eye_lmk_{a}_{i}" for a in ("x", "y", "X", "Y", "Z") for i in range(56)]
    cols += [f"pose_{k}" for k in ("Tx", "Ty", "Tz", "Rx", "Ry", "Rz")]
    cols += [f"{a}_{i}" for a in ("x", "y", "X", "Y", "Z") for i in range(68)]
    cols += ["p_scale", "p_rx", "p_ry", "p_rz", "p_tx", "p_ty"] + [f"p_{i}" for i in range(34)]
    cols += [f"AU{a}_r" for a in aus] + [f"AU{a}_c" for a in aus[:-1] + ["28", "45"]]
    lines = [", ".join(cols)]
    for k, row in enumerate(rows):
        base = {"frame": k + 1, "timestamp": k * 0.04, "confidence": 0.98, "success": 1,
                "pose_Tz": 500.0}
        base.update(row)
        lines.append(", ".join(f"{base.get(c, 0):g}" for c in cols))
    return "\n".join(lines) + "\n"


def test_openface_aus_pose_and_success(engine):
    text = openface_text([{}, {"AU26_r": 5.0}, {"AU45_r": 5.0}, {"pose_Ry": 0.2},
                          {"success": 0, "AU26_r": 5.0}])
    seq = parse_openface(text.encode(), "of.csv")
    assert seq.fps == 25.0 and seq.n_frames == 5
    assert _moves(engine, seq, 1, "2.1")[1] < 0  # AU 26 jaw drop
    assert _moves(engine, seq, 2, "3.1")[1] < 0  # AU 45 blink closes the left lid
    # pose_Ry > 0 turns the head to the subject's right (camera y down): FAP 49 < 0
    assert seq.values[3, 48] == pytest.approx(-20000)
    assert _moves(engine, seq, 3, "9.3")[0] < 0
    assert not seq.mask[4].any()  # success 0: no FAP


# ------------------------------------------------------------------ writers and the commands


def test_livelink_writer_reads_back(tmp_path):
    rng = np.random.default_rng(1)
    w = rng.uniform(0, 1, (6, 52))
    r = rng.uniform(-0.4, 0.4, (6, 9))
    text = format_livelink(Take(w, r, np.ones(6, bool), np.arange(6), 30.0, "t"))
    lines = text.splitlines()
    assert lines[0].split(",") == LIVELINK_COLUMNS
    assert lines[1].startswith("00:00:00:00.000,61,") and lines[2].startswith("00:00:00:02.000,")
    back = parse_livelink(text.encode(), "t.csv")
    assert back.fps == 30.0 and np.abs(back.weights - w).max() < 1e-9
    assert np.abs(back.rotations - r).max() < 1e-9
    jaw = LIVELINK_COLUMNS.index("JawLeft")
    assert float(lines[1].split(",")[jaw]) == pytest.approx(w[0, ARKIT_NAMES.index("jawLeft")])


def test_import_export_commands(tmp_path, capsys):
    src = tmp_path / "take.csv"
    src.write_text(livelink_text([{"JawOpen": 0.5, "HeadYaw": 0.1}, {"JawOpen": 1.0}]))
    fap = tmp_path / "take.fap"
    assert main(["import", str(src), "-o", str(fap), "-q"]) == 0
    from facecast.codec.fap_text import read_fap

    seq = read_fap(fap)
    assert seq.values[1, 2] == 1024 and seq.values[0, 48] == 10000
    out = tmp_path / "back.csv"
    assert main(["export", str(fap), "-o", str(out)]) == 0
    back = parse_livelink(out.read_bytes(), str(out))
    assert back.weights[1, ARKIT_NAMES.index("jawOpen")] == pytest.approx(1.0, abs=0.01)
    assert back.rotations[0, 0] == pytest.approx(0.1)
    assert "group  2" in capsys.readouterr().out
    js = tmp_path / "back.json"
    assert main(["export", str(fap), "-o", str(js), "-q"]) == 0
    doc = json.loads(js.read_text())
    assert doc["names"] == list(ARKIT_NAMES) and len(doc["frames"]) == 2
    assert doc["frames"][1]["weights"][ARKIT_NAMES.index("jawOpen")] == pytest.approx(1, abs=.01)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("12:27:47:49.169", "12:27:47:40.000"), "row 2, column 1 (Timecode)"),
    (lambda t: t.replace(",0.5000000000,", ",1.5000000000,", 1), "outside [0, 1]"),
    (lambda t: t.replace(",0.5000000000,", ",abc,", 1), "'abc' is not a number"),
    (lambda t: t.replace("Timecode,", "Time,", 1), "not a Live Link Face CSV"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, edit, message):
    src = tmp_path / "bad.csv"
    src.write_text(edit(livelink_text([{"JawOpen": 0.5}, {"JawOpen": 0.5}])))
    out = tmp_path / "out.fap"
    assert main(["import", str(src), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(src) in err[0] and message in err[0]
    assert not out.exists()


def test_unknown_shape_is_warned_once_not_fatal(tmp_path, capsys):
    text = livelink_text([{"JawOpen": 0.5}] * 3).replace("TongueOut,", "TongueWag,", 1)
    src = tmp_path / "odd.csv"
    src.write_text(text)
    assert main(["import", str(src), "-o", str(tmp_path / "o.fap"), "-q"]) == 0
    err = capsys.readouterr().err
    assert err.count("TongueWag") == 1 and "warning" in err


def test_errors_name_row_and_column():
    text = livelink_text([{}, {}]).splitlines()
    text[2] = text[2].rsplit(",", 1)[0]  # a column short
    with pytest.raises(InteropFormatError, match=r"x\.csv:3: row 2 has 62 columns"):
        parse_livelink("\n".join(text).encode(), "x.csv")
