"""What a video capture gives: the FAPs and the tracking's record."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.fapu import Fapu


@dataclass
class VideoCapture:
    """The recovered FAPs and what the tracking saw, frame by frame."""

    sequence: FapSequence
    fapu: Fapu  # pixels of the first frame
    confidence: np.ndarray  # (F,) 0..1: the share of tracked points that agree
    lost: np.ndarray  # (F,) bool: the frame's tracking was lost (its FAPs absent)
    tracks: dict[str, np.ndarray]  # feature point -> (F, 2) stabilised pixels, NaN lost
    faps: tuple[int, ...]
    mode: str  # 'markerless' or 'dots'
    box: tuple[int, int, int, int]  # the face found on the first frame
    size: tuple[int, int]  # width, height
    notes: list[str] = field(default_factory=list)
    # dots only (facecast.capture.video.detect2d): hiccups and slides, gaps, the face's pose
    events: tuple = ()  # Event2D, in frame order
    gaps: tuple = ()  # Gap, in frame order
    pose: np.ndarray | None = None  # (F, 4) the face against the stab dots
    pose_smooth: np.ndarray | None = None  # (F, 4) its running median
    hiccup_frames: np.ndarray | None = None  # (F,) frames in a hiccup
    filled: int = 0  # dot samples filled by interpolation
