"""Eyes: the generated gaze against the chapter's statistics (Deng & Neumann eds. 2008, ch. 4-5,
as ../shared/spec/capture-synthesis.md section 5 gives them) and the blink rates of the
literature (Bentivoglio et al. 1997; Doughty 2001).

The saccades are measured from the FAP track itself (eyeball yaw FAP 23 and pitch FAP 25, at
200 fps so that every fixation spans several frames), not taken from the generator's plan.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from facecast.codec.fba import decode_fba, encode_fba
from facecast.errors import FacecastError
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import QUANT_STEPS
from facecast.synthesis.gaze import gaze_track
from facecast.synthesis.saccades import HEAD_TURN_DEG, saccade_schedule
from tests.faces import animated_default_face

#: 1 degree in angle units (1e-5 rad), and the chapter's video rate (its intervals are frames
#: of it).
DEG_AU = np.pi / 180 / 1e-5
CHAPTER_FPS = 30.0
MEASURE_FPS = 200.0
TEN_MINUTES = 600.0
#: The chapter's figures (spec section 5).
TABLE_DIRECTIONS = np.array([15.54, 6.46, 17.69, 7.44, 16.80, 7.89, 20.38, 7.79])
CAPS = {"talking": 27.5, "listening": 22.7}
#: The chapter's shortest inter-saccade interval is 50-100 ms: the model holds at least 50 ms.
SHORTEST_FRAMES = 0.050 * CHAPTER_FPS
ALPHA = 0.01


def measure(seq) -> dict[str, np.ndarray]:
    """Saccades of a track: runs of frames where the eyes move, with the gaze (x right, y up,
    degrees, by FAP 23/24 = -A cos phi, 25/26 = -A sin phi) before and after each, and the
    still time before each."""
    x = -seq.values[:, 22] / DEG_AU
    y = -seq.values[:, 24] / DEG_AU
    moving = (np.abs(np.diff(x)) > 1e-9) | (np.abs(np.diff(y)) > 1e-9)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], moving.astype(int), [0]])))
    start, stop = edges[::2], edges[1::2]  # frames start..stop move
    # a still stretch shorter than the shortest fixation (the values are whole angle units,
    # so a saccade's slow last instants may stand still for a frame) is within one saccade
    join = (start[1:] - stop[:-1]) < 0.5 * SHORTEST_FRAMES / CHAPTER_FPS * seq.fps
    start = start[np.concatenate([[True], ~join])]
    stop = stop[np.concatenate([~join, [True]])]
    before = np.stack([x[start], y[start]], 1)
    after = np.stack([x[stop], y[stop]], 1)
    delta = after - before
    still = start - np.concatenate([[0], stop[:-1]])
    return dict(start=start / seq.fps, end=stop / seq.fps, before=before, after=after,
                magnitude=np.hypot(delta[:, 0], delta[:, 1]),
                direction=np.degrees(np.arctan2(delta[:, 1], delta[:, 0])) % 360,
                hold=still / seq.fps * CHAPTER_FPS,  # chapter frames
                from_mutual=np.hypot(*before.T) < 1e-3)


@pytest.fixture(scope="module")
def tracks() -> dict[str, object]:
    """Ten minutes of gaze per mode at 200 fps."""
    return {mode: gaze_track(mode, TEN_MINUTES, MEASURE_FPS, rng=np.random.default_rng(7))
            for mode in ("talking", "listening", "thinking")}


@pytest.fixture(scope="module")
def measured(tracks) -> dict[str, dict[str, np.ndarray]]:
    return {mode: measure(seq) for mode, seq in tracks.items()}


def magnitude_cdf(a: np.ndarray, cap: float) -> np.ndarray:
    """The chapter's magnitudes: P uniform in (0, 15), A = -6.9 ln(P / 15.7) (4.7), kept up to
    the cap: P(A <= a) = P(P >= 15.7 e^(-a/6.9)), renormalised below the cap."""
    def raw(v):
        return np.clip(1 - (15.7 / 15.0) * np.exp(-np.asarray(v) / 6.9), 0, 1)
    return raw(np.minimum(a, cap)) / raw(cap)


@pytest.mark.parametrize("mode", ["talking", "listening"])
def test_saccade_magnitudes_fit_the_chapters_distribution(measured, mode):
    """The shifts away from mutual gaze (the returns retrace them, so they are no new draws)."""
    m = measured[mode]
    away = m["magnitude"][m["from_mutual"]]
    assert len(away) >= 60
    assert m["magnitude"].max() <= CAPS[mode] + 1e-3
    result = stats.kstest(away, lambda a: magnitude_cdf(a, CAPS[mode]))
    assert result.pvalue > ALPHA, result


def test_ninety_percent_of_saccades_are_below_fifteen_degrees(measured):
    """The chapter: 90 % < 15 deg (the model gives 88-90 %)."""
    small = np.mean(measured["talking"]["magnitude"] < 15.0)
    assert 0.82 <= small <= 0.96, small


def curve_cdf(coefficients: list[float]):
    """The chapter's talking intervals: Y(X) = % still in state after X frames, P drawn in the
    curve's range on its falling branch (from the shortest interval to its minimum) and
    inverted: P(X <= x) = (Y(x0) - Y(x)) / (Y(x0) - Y(x_end))."""
    coef = np.array(coefficients)
    roots = np.roots(np.polyder(coef))
    x_end = min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
    y0, y1 = np.polyval(coef, SHORTEST_FRAMES), np.polyval(coef, x_end)

    def cdf(x):
        x = np.clip(np.asarray(x, dtype=float), SHORTEST_FRAMES, x_end)
        return (y0 - np.polyval(coef, x)) / (y0 - y1)
    return cdf, x_end


def gauss_cdf(mean: float, sd: float):
    """A Gaussian (the chapter's listening intervals) cut below at the shortest interval."""
    low = stats.norm.cdf(SHORTEST_FRAMES, mean, sd)
    return lambda x: np.clip((stats.norm.cdf(x, mean, sd) - low) / (1 - low), 0, 1)


def test_talking_intervals_fit_the_chapters_curves(measured):
    m = measured["talking"]
    mutual = m["hold"][m["from_mutual"]]  # held in mutual gaze before leaving it
    away = m["hold"][~m["from_mutual"]]
    mutual_cdf, mutual_end = curve_cdf([2.5524e-4, -0.1763, 32.2815])  # (4.5)
    away_cdf, away_end = curve_cdf([1.8798e-5, -0.0034, 0.2262, -6.7021, 78.831])  # (4.6)
    assert 340 < mutual_end < 350 and 58 < away_end < 63  # "falls to X = 345 / 60"
    for sample, cdf in ((mutual, mutual_cdf), (away, away_cdf)):
        assert len(sample) >= 100
        result = stats.kstest(sample, cdf)
        assert result.pvalue > ALPHA, result


def test_listening_intervals_fit_the_chapters_gaussians(measured):
    m = measured["listening"]
    mutual = m["hold"][m["from_mutual"]]
    away = m["hold"][~m["from_mutual"]]
    for sample, (mean, sd) in ((mutual, (237.5, 47.1)), (away, (13.0, 7.1))):
        assert len(sample) >= 50
        result = stats.kstest(sample, gauss_cdf(mean, sd))
        assert result.pvalue > ALPHA, result


def test_gaze_away_and_back(measured):
    """The attention monitor starts in mutual gaze and alternates: every shift away starts
    at mutual gaze and every other one returns to it."""
    for m in measured.values():
        assert m["from_mutual"][0]
        assert np.all(m["from_mutual"][::2]) and not np.any(m["from_mutual"][1::2])
        assert np.allclose(m["after"][1::2], 0.0, atol=1e-3)


@pytest.mark.parametrize("mode", ["talking", "listening"])
def test_direction_frequencies_follow_the_chapters_table(measured, mode):
    m = measured[mode]
    away = m["direction"][m["from_mutual"]]
    bins = np.round(away / 45.0).astype(int) % 8
    counts = np.bincount(bins, minlength=8)
    expected = TABLE_DIRECTIONS / TABLE_DIRECTIONS.sum() * counts.sum()
    result = stats.chisquare(counts, expected)
    assert result.pvalue > ALPHA, (counts, expected.round(1))


def test_thinking_looks_up_and_down_more_and_holds_longer(measured):
    """The chapter's thinking: more up/down, long holds, up-left (recall) most frequent."""
    think, talk = measured["thinking"], measured["talking"]
    bins = np.round(think["direction"][think["from_mutual"]] / 45.0).astype(int) % 8
    counts = np.bincount(bins, minlength=8)
    assert counts.argmax() == 3  # 135 deg: up and to the person's left
    vertical = np.isin(bins, [1, 2, 3, 5, 6, 7]).mean()
    table_vertical = 1 - (TABLE_DIRECTIONS[0] + TABLE_DIRECTIONS[4]) / TABLE_DIRECTIONS.sum()
    assert vertical > table_vertical + 0.1
    assert np.median(think["hold"][~think["from_mutual"]]) > 3 * np.median(
        talk["hold"][~talk["from_mutual"]])


def test_saccade_duration_is_d0_plus_d_times_magnitude(measured):
    """D = 25 ms + 2.4 ms/deg x A (4.1), measured to a frame (5 ms) and the profile's nearly
    still first and last instants."""
    m = measured["talking"]
    expected = 0.025 + 0.0024 * m["magnitude"]
    took = m["end"] - m["start"]
    assert np.median(np.abs(took - expected)) <= 0.006
    assert np.all(took <= expected + 2 / MEASURE_FPS)


def test_eyeball_faps_follow_the_chapters_formula_and_signs():
    """FAP 23/24 = -A cos phi, 25/26 = -A sin phi (AU): a look to the person's right is a
    negative yaw (positive yaw turns toward the face's left), a look up a negative pitch
    (positive pitch is down); both eyes turn alike."""
    rng = np.random.default_rng(3)
    plan = saccade_schedule("talking", TEN_MINUTES, rng)
    seq = gaze_track("talking", TEN_MINUTES, 100.0, rng=np.random.default_rng(3))
    v = seq.values
    assert np.array_equal(v[:, 22], v[:, 23]) and np.array_equal(v[:, 24], v[:, 25])
    for s in plan[:-1]:
        if s.kind != "away":
            continue
        k = int(np.ceil((s.onset + s.duration) * seq.fps)) + 1  # settled after the saccade
        phi = np.radians(s.direction)
        assert v[k, 22] == pytest.approx(-s.magnitude * np.cos(phi) * DEG_AU, abs=1.0)
        assert v[k, 24] == pytest.approx(-s.magnitude * np.sin(phi) * DEG_AU, abs=1.0)


def blinks_per_minute(seq) -> float:
    shut = (seq.values[:, 18] + seq.values[:, 20]) / 1024.0  # upper + lower lid closure
    starts = np.sum((shut[1:] >= 0.5) & (shut[:-1] < 0.5))
    return float(starts) / (seq.duration / 60.0)


@pytest.fixture(scope="module")
def tracks25() -> dict[str, object]:
    return {mode: gaze_track(mode, TEN_MINUTES, 25.0, rng=np.random.default_rng(11))
            for mode in ("talking", "listening", "thinking")}


#: Spontaneous blink rates, blinks/min, 95 % ranges of Doughty (2001): conversation 10.5-32.5,
#: primary gaze (in silence) 8.0-21.0; thinking uses the primary-gaze range.
BLINK_RANGES = {"talking": (10.5, 32.5), "listening": (8.0, 21.0), "thinking": (8.0, 21.0)}


@pytest.mark.parametrize("mode", sorted(BLINK_RANGES))
def test_blink_rate_within_the_cited_range(tracks25, mode):
    lo, hi = BLINK_RANGES[mode]
    assert lo <= blinks_per_minute(tracks25[mode]) <= hi


def test_talking_blinks_more_than_listening(tracks25):
    """Bentivoglio et al. (1997): conversation 26/min against 17/min at rest."""
    talk, listen = (blinks_per_minute(tracks25[m]) for m in ("talking", "listening"))
    assert talk > 1.2 * listen
    assert 26 * 0.85 <= talk <= 26 * 1.15 and 17 * 0.85 <= listen <= 17 * 1.15


def test_large_gaze_shifts_come_with_blinks():
    """Gaze shifts cluster in blinks, big ones most (ch. 5): a blink under way at the start of
    most shifts away over 20 deg, and of few below 8 deg (40 minutes of talking)."""
    seq = gaze_track("talking", 2400.0, 50.0, rng=np.random.default_rng(4))
    m = measure(seq)
    shut = (seq.values[:, 18] + seq.values[:, 20]) / 1024.0
    k = np.round(m["start"] * seq.fps).astype(int)
    window = int(0.15 * seq.fps)
    blinking = np.array([shut[i:i + window].max() > 0.5 for i in k])
    big = m["from_mutual"] & (m["magnitude"] > 20)
    small = m["from_mutual"] & (m["magnitude"] < 8)
    assert big.sum() >= 10 and small.sum() >= 100
    assert blinking[big].mean() >= 0.7
    assert blinking[small].mean() <= 0.35


@pytest.fixture(scope="module")
def face_and_deformer():
    from facecast.animation.engine import Deformer

    face, _ = animated_default_face()
    return face, Deformer(face)


def _points(face, deformer, values: np.ndarray, *fps: str) -> list[np.ndarray]:
    meshes = deformer.mesh_positions(deformer.deform(values))
    out = []
    for fp in fps:
        binding = face.feature_points[fp]
        out.append(meshes[binding.mesh][binding.vertex])
    return out


def test_the_lids_meet_at_the_height_of_a_blink(tracks25, face_and_deformer):
    """On the built-in face, the frame where a blink is fullest leaves no gap between the
    upper (3.1, 3.2) and lower (3.3, 3.4) lid points, whatever the gaze."""
    face, deformer = face_and_deformer
    seq = tracks25["talking"]
    shut = (seq.values[:, 18] + seq.values[:, 20]) / 1024.0
    neutral = _points(face, deformer, np.zeros(68), "3.1", "3.3")
    open_gap = neutral[0][1] - neutral[1][1]
    for k in np.flatnonzero(shut > 0.99)[:5]:
        up_l, up_r, lo_l, lo_r = _points(face, deformer, seq.values[k], "3.1", "3.2", "3.3",
                                         "3.4")
        assert up_l[1] - lo_l[1] <= 0.05 * open_gap
        assert up_r[1] - lo_r[1] <= 0.05 * open_gap


def test_the_upper_lid_follows_the_eyes_pitch(tracks25, face_and_deformer):
    """Looking down lowers the upper lid with the eye (on the built-in face: by 60-110 % of the
    pupil's drop), looking up raises it; open lids never close the eye by following."""
    face, deformer = face_and_deformer
    seq = tracks25["talking"]
    v = seq.values
    shut = (v[:, 18] + v[:, 20]) / 1024.0
    near_blink = np.convolve((shut > 0.3).astype(float), np.ones(21), mode="same") > 0
    calm = ~near_blink  # no blink within 0.4 s
    down, up = calm & (v[:, 24] > 8 * DEG_AU), calm & (v[:, 24] < -8 * DEG_AU)
    assert down.any() and up.any()
    assert np.all(v[down, 18] > 0) and np.all(v[up, 18] < 0)
    k = np.flatnonzero(down)[0]
    lid0, pupil0 = _points(face, deformer, np.zeros(68), "3.1", "3.5")
    lid, pupil = _points(face, deformer, v[k], "3.1", "3.5")
    ratio = (lid0[1] - lid[1]) / (pupil0[1] - pupil[1])
    assert 0.6 <= ratio <= 1.1, ratio
    assert np.all(v[calm, 18] + v[calm, 20] < 0.5 * 1024)


def test_the_same_seed_makes_the_same_gaze():
    a = gaze_track("listening", 60.0, rng=np.random.default_rng(5))
    b = gaze_track("listening", 60.0, rng=np.random.default_rng(5))
    c = gaze_track("listening", 60.0, rng=np.random.default_rng(6))
    assert a == b and a != c
    assert list(a.active_faps()) == list(range(19, 27))


def test_a_round_trip_through_the_codec_keeps_the_gaze(tracks25):
    """The FBA bitstream gives back every value within half its quantiser step, so the blinks
    and the gaze shifts are the ones written."""
    seq = tracks25["talking"][:1500]  # one minute (the encoder takes its time)
    back = decode_fba(encode_fba(seq))
    active = [f - 1 for f in range(19, 27)]
    err = np.abs(back.values[:, active] - seq.values[:, active])
    assert np.all(err <= QUANT_STEPS[active] / 2 + 1e-9)
    assert blinks_per_minute(back) == blinks_per_minute(seq)
    assert np.array_equal(back.mask, seq.mask)


def test_talking_spans_switch_the_mode():
    """Inside the talking spans the face talks, outside it listens (saccades at most the
    listening cap, 22.7 deg, and the listening intervals)."""
    plan = saccade_schedule("listening", 1200.0, np.random.default_rng(2),
                            talking=[(0.0, 600.0)])
    early = [s for s in plan if s.kind == "away" and s.onset < 590]
    late = [s for s in plan if s.kind == "away" and s.onset >= 615]
    assert {s.mode for s in early} == {"talking"} and {s.mode for s in late} == {"listening"}
    assert max(s.magnitude for s in late) <= 22.7
    # mutual gaze holds: the talking curve's (mean about 116 frames) against the listening
    # Gaussian's 237.5 frames
    assert np.mean([s.hold for s in early]) * 30 < 180
    assert np.mean([s.hold for s in late]) * 30 > 200


def turning_head(seconds: float, fps: float, at: float, yaw: float, pitch: float = 0.0,
                 over: float = 0.4, sway: float = 0.0) -> FapSequence:
    """A head track (FAP 48-50): still (or swaying: a 1.3 Hz nod of ``sway`` degrees and a
    0.4 Hz sway of half that in yaw), turning by ``yaw`` and ``pitch`` degrees (FAP signs:
    yaw positive to the face's left, pitch positive down) over ``over`` seconds from ``at``,
    then held."""
    t = np.arange(int(round(seconds * fps))) / fps
    share = np.clip((t - at) / over, 0.0, 1.0)
    values = np.zeros((len(t), 68))
    values[:, 48] = (yaw * share + 0.5 * sway * np.sin(2 * np.pi * 0.4 * t)) * DEG_AU
    values[:, 47] = (pitch * share + sway * np.sin(2 * np.pi * 1.3 * t)) * DEG_AU
    mask = np.zeros((len(t), 68), dtype=bool)
    mask[:, 47:50] = True
    return FapSequence(np.round(values), mask, fps, "turning head")


@pytest.mark.parametrize("yaw, pitch", [(20.0, 0.0), (-20.0, 0.0), (-12.0, 15.0)])
def test_the_saccade_after_a_head_turn_goes_the_heads_way(yaw, pitch):
    """The attention monitor (ch. 4): when the head turns past the threshold the next shift
    of gaze goes the head's way, not the direction table's. Measured on the eyes' FAPs: the
    first shift away, after a turn at 2-2.4 s, has eyeball yaw (FAP 23) of the head yaw's
    sign and points the way the head turned (a look to the person's left is a turn to the
    face's left: both FAPs positive)."""
    head = turning_head(20.0, 25.0, 2.0, yaw, pitch)
    want = np.degrees(np.arctan2(-pitch, -yaw)) % 360
    for seed in range(12):
        seq = gaze_track("listening", 20.0, 100.0, rng=np.random.default_rng(seed), head=head)
        m = measure(seq)
        assert m["from_mutual"][0] and m["start"][0] > 2.4  # the first shift, after the turn
        k = int(round(m["end"][0] * seq.fps)) + 1
        assert np.sign(seq.values[k, 22]) == np.sign(yaw)  # FAP 23 the way of FAP 49
        if pitch:
            assert np.sign(seq.values[k, 24]) == np.sign(pitch)  # FAP 25 the way of FAP 48
        assert abs((m["direction"][0] - want + 180) % 360 - 180) < 1.0


def test_without_a_turn_the_head_changes_nothing():
    """A head that nods and sways but never turns its yaw HEAD_TURN_DEG leaves the gaze to
    the chapter's tables (the same seed gives the same eyes as with no head: the direction,
    magnitude and interval statistics tested above); a turn just under the threshold too."""
    assert HEAD_TURN_DEG >= 10.0  # "past a threshold": more than the beats of speech
    for head in (turning_head(120.0, 25.0, 1.0, 0.0, sway=9.0),
                 turning_head(120.0, 25.0, 30.0, 0.9 * HEAD_TURN_DEG, 5.0)):
        with_head = gaze_track("talking", 120.0, 25.0, rng=np.random.default_rng(8), head=head)
        alone = gaze_track("talking", 120.0, 25.0, rng=np.random.default_rng(8))
        assert with_head == alone


def test_say_turns_the_eyes_with_a_turning_head(monkeypatch):
    """In ``say`` the eyes are given the head: with a head that turns 25 deg to the face's
    left at 1 s, the gaze in space (eye in head, FAP 23, plus the head, FAP 49) moves to the
    left at the first shift away after it."""
    from facecast.synthesis import head as head_module
    from facecast.synthesis.talk import talking_face

    def fake_head(seconds, fps=25.0, **_):
        return turning_head(seconds, fps, 1.0, 25.0)

    monkeypatch.setattr(head_module, "head_track", fake_head)
    text = ("Well, I was thinking that we could walk to the river and sit there for a while. "
            "Then we could go on to the bridge, and look at the boats, and come back by six.")
    checked = 0
    for seed in range(8):
        seq = talking_face(text, seed=seed).sequence
        gaze = (seq.values[:, 22] + seq.values[:, 48]) / DEG_AU  # eye in space, FAP 23 sign
        moves = np.flatnonzero(np.abs(np.diff(gaze)) > 0.05)
        if len(moves) == 0 or moves[0] < 1.5 * seq.fps:
            continue  # no shift, or one before the turn ended: not the case under test
        assert abs(gaze[moves[0]]) < 0.05  # the first shift leaves mutual gaze
        # on its way out (a shift and its return run along one line): positive FAP 23, to
        # the person's left, as the head turned
        assert gaze[moves[0] + 1] > 0.05
        checked += 1
    assert checked >= 3


def test_bad_arguments_are_refused():
    with pytest.raises(FacecastError, match="mode"):
        gaze_track("sleeping", 1.0)
    with pytest.raises(FacecastError, match="seconds"):
        gaze_track("talking", -1.0)
    with pytest.raises(FacecastError, match="fps"):
        gaze_track("talking", 1.0, fps=0)


def test_the_gaze_command(tmp_path, capsys):
    from facecast.cli import main
    from facecast.codec.fap_text import read_fap

    out, again, bits = tmp_path / "eyes.fap", tmp_path / "again.fap", tmp_path / "eyes.fba"
    assert main(["gaze", "--mode", "listening", "--seconds", "12", "-o", str(out),
                 "--seed", "4"]) == 0
    assert "wrote" in capsys.readouterr().out
    seq = read_fap(out)
    assert seq.n_frames == 300 and seq.fps == 25.0
    assert list(seq.active_faps()) == list(range(19, 27))
    assert main(["gaze", "--mode", "listening", "--seconds", "12", "-o", str(again),
                 "--seed", "4", "-q"]) == 0
    assert out.read_bytes() == again.read_bytes()
    assert main(["gaze", "--mode", "thinking", "--seconds", "4", "-o", str(bits), "-q",
                 "--seed", "1"]) == 0
    assert decode_fba(bits.read_bytes()).n_frames == 100
    capsys.readouterr()
    for bad in (["--seconds", "0"], ["--seconds", "nan"], ["--seconds", "3", "--seed", "-1"],
                ["--seconds", "3", "--fps", "-5"]):
        target = tmp_path / "bad.fap"
        assert main(["gaze", "--mode", "talking", "-o", str(target), *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("facecast: error: --") and not target.exists()
