"""Eyes as FAPs: the chapter's saccade model (FAP 23-26), the lids following the gaze and the
blinks (FAP 19-22), for a talking, listening or thinking face.

Attention monitor and parameter generator: :func:`facecast.synthesis.saccades.saccade_schedule`;
saccade synthesiser: :func:`facecast.synthesis.saccades.gaze_positions`; blinks:
:mod:`facecast.synthesis.blinks`. docs/synthesis-eyes-head.md gives the figures.
"""

from __future__ import annotations

import numpy as np

from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import NUM_FAPS
from facecast.mpeg4.fapu import AU_RADIANS
from facecast.synthesis.blinks import blink_schedule, closure
from facecast.synthesis.saccades import (
    HeadPath,
    check_fps,
    gaze_mode,
    gaze_positions,
    saccade_schedule,
)

#: Angle units (1e-5 rad) in one degree.
AU_PER_DEGREE = np.pi / 180.0 / AU_RADIANS
#: The FAPs a gaze track drives: the four eyelids and the two eyeballs' yaw and pitch.
GAZE_FAPS = (19, 20, 21, 22, 23, 24, 25, 26)
#: IRISD units (1/1024 of the open lids' distance) the upper lid moves down per degree the eye
#: turns down (design: a lid riding a 12 mm eyeball over an 11.5 mm lid opening moves 18.6
#: units per degree; the upper lid follows about 90 % of vertical eye rotation).
UPPER_LID_GAIN = 16.0
#: The lower lid follows less (design: about a third of the upper lid's travel).
LOWER_LID_GAIN = 6.0
#: The upper lid rises at most this far (IRISD units) in an upward gaze.
UPPER_LID_RAISE_MAX = 250.0
#: A full blink closes the lid opening (1024 IRISD units): the upper lid travels this share,
#: the lower lid the rest (design).
UPPER_LID_SHARE = 0.9
#: IRISD units of a full lid closure.
FULL_CLOSURE = 1024.0


def lid_values(down_deg: np.ndarray, shut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper-lid (FAP 19/20) and lower-lid (FAP 21/22) values, IRISD units, for an eye pitch
    (degrees down) and a blink closure (0 open .. 1 shut)."""
    down = np.asarray(down_deg, dtype=float)
    shut = np.asarray(shut, dtype=float)
    upper = np.maximum(UPPER_LID_GAIN * down, -UPPER_LID_RAISE_MAX)
    lower = -LOWER_LID_GAIN * down
    upper = upper * (1 - shut) + shut * UPPER_LID_SHARE * FULL_CLOSURE
    lower = lower * (1 - shut) + shut * (1 - UPPER_LID_SHARE) * FULL_CLOSURE
    return upper, lower


def gaze_faps(xy_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eyeball yaw (FAP 23/24) and pitch (FAP 25/26) in AU for gaze positions (x toward the
    person's right, y up, degrees): 23/24 = -A cos(phi), 25/26 = -A sin(phi), in AU."""
    xy = np.asarray(xy_deg, dtype=float)
    return -xy[:, 0] * AU_PER_DEGREE, -xy[:, 1] * AU_PER_DEGREE


def head_path(head: FapSequence) -> HeadPath:
    """The head's yaw (FAP 49) and pitch (FAP 48) of a track, in degrees, for the gaze's
    attention monitor (frames where a FAP is absent count as the neutral)."""
    deg = np.where(head.mask[:, [48, 47]], head.values[:, [48, 47]], 0.0) / AU_PER_DEGREE
    return HeadPath(np.asarray(head.times, dtype=float), deg[:, 0], deg[:, 1])


def gaze_track(mode: str, seconds: float, fps: float = 25.0,
               rng: np.random.Generator | None = None,
               talking: list[tuple[float, float]] | None = None,
               head: FapSequence | None = None) -> FapSequence:
    """``seconds`` of eye animation in ``mode`` (talking, listening or thinking; inside the
    ``talking`` spans, when given, talking): saccades on FAP 23-26, the lids following the
    gaze and blinking on FAP 19-22; given the ``head`` track (FAP 48-49), a saccade after a
    head turn goes the head's way."""
    gaze_mode(mode)
    fps = check_fps(fps)
    rng = rng if rng is not None else np.random.default_rng()
    plan = saccade_schedule(mode, seconds, rng, talking,
                            head_path(head) if head is not None else None)
    n = int(round(float(seconds) * fps))
    times = np.arange(n) / fps
    xy = gaze_positions(plan, times)
    shut = closure(blink_schedule(plan, float(seconds), mode, talking, rng, fps), times)
    upper, lower = lid_values(-xy[:, 1], shut)
    yaw, pitch = gaze_faps(xy)
    values = np.zeros((n, NUM_FAPS))
    for number, column in ((19, upper), (20, upper), (21, lower), (22, lower), (23, yaw),
                           (24, yaw), (25, pitch), (26, pitch)):
        values[:, number - 1] = column
    mask = np.zeros((n, NUM_FAPS), dtype=bool)
    mask[:, [f - 1 for f in GAZE_FAPS]] = True
    return FapSequence(np.round(values), mask, fps, f"facecast gaze {mode}")
