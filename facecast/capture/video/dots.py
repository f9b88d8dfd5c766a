"""Painted marker dots: found as blobs, identified on the first frame, tracked.

- Dots are the pixels of the dot colour (:data:`DOT_HSV`: saturated green, OpenCV's hue
  scale 0..180), grouped into blobs (cv2.connectedComponentsWithStats) inside the detected
  face's box; a blob's centre is the mean of its pixels (sub-pixel).
- A dot layout (:class:`DotLayout`, a small text file: one feature point a line, ``stab``
  after the rigid ones) says which feature points carry dots; the default is
  :data:`DEFAULT_LAYOUT`. On the first frame the dots are identified by their position
  relative to the face: the layout's points on the built-in face (frontal, orthographic) are
  fitted to the blobs by a similarity (first by their centroids and spreads, then by a few
  rounds of a one-to-one nearest assignment, scipy's linear_sum_assignment, and a refit).
- Blobs much bigger than a dot (:data:`MAX_AREA_SHARE`: two dots run together, as the
  lids of a shut eye) are left out: those dots are lost in that frame, not misplaced; so are
  blobs much smaller (:data:`MIN_AREA_SHARE`: what a video codec leaves of a dot gone).
- Each later frame's blobs are assigned one-to-one to the dots' last positions; a dot with
  no blob within :data:`MAX_STEP_SHARE` of the smallest dot spacing is lost in that frame.
  A lost dot is found again in a blob no dot took, within :data:`REACQUIRE_SHARE` of its own
  distance to its nearest dot (it moved on while it was lost).
- The rigid (stab) dots give a similarity per frame (least squares,
  :func:`facecast.capture.video.detect2d.fit_similarity`): its angle is the head's roll
  (FAP 50); every dot is mapped back onto the first frame by it. Fewer than 3 rigid dots
  seen: the frame is lost.
- Then the marker pipeline's checks in the picture plane
  (:mod:`facecast.capture.video.detect2d`): hiccups and slides of the face against the rigid
  dots, found and corrected, and short gaps filled.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from facecast.capture.solve import MAX_GAP_SECONDS
from facecast.capture.video.detect2d import apply, check_dots, fit_similarity
from facecast.capture.video.result import VideoCapture
from facecast.capture.video.source import VideoInputError, VideoSource
from facecast.errors import FileLocatedError

#: The dot colour's HSV range (OpenCV: hue 0..180): saturated green.
DOT_HSV = ((45, 120, 80), (75, 255, 255))
#: The smallest blob (pixels) that counts as a dot.
MIN_DOT_PIXELS = 3
#: The farthest a dot may move between frames, as a share of the smallest dot spacing.
MAX_STEP_SHARE = 0.45
#: A lost dot is found again in a blob no other dot took, up to this share of its distance
#: to its nearest dot on the first frame (it may have moved on meanwhile, as a brow does).
REACQUIRE_SHARE = 0.5
ICP_ROUNDS = 6
#: A blob over this multiple of the first frame's median dot area is dots run together
#: (a shut eye's lids): left out, so those dots are lost, not misplaced.
MAX_AREA_SHARE = 1.5
#: A blob under this share of that area is no dot (a video codec's ghost of a dot gone).
MIN_AREA_SHARE = 0.25


@dataclass(frozen=True)
class DotLayout:
    """The feature points that carry dots; ``stab`` those on rigid places."""

    points: tuple[str, ...]
    stab: tuple[str, ...]
    source: str = "the default layout"

    @property
    def all(self) -> tuple[str, ...]:
        """Every dotted feature point, face points then rigid ones."""
        return self.points + self.stab


#: Lips, chin, lids, brows on the face, and three reference dots on the hairline (the
#: face's pose against the rigid dots: hiccups and slides, detect2d.py); eye corners and the
#: nose's base as the rigid dots.
DEFAULT_LAYOUT = DotLayout(
    ("2.1", "2.4", "2.5", "8.1", "8.2", "3.1", "3.2", "3.3", "3.4", "4.1", "4.2", "4.5",
     "4.6", "11.1", "11.2", "11.3"),
    ("3.7", "3.8", "3.11", "3.12", "9.15"))


class DotLayoutError(FileLocatedError):
    """A dot layout file that cannot be used."""


def read_dot_layout(text: str, name: str) -> DotLayout:
    """A dot layout: lines ``FP`` or ``FP stab``; ``#`` starts a comment."""
    from facecast.mpeg4.feature_points import feature_point

    points, stab = [], []
    for number, line in enumerate(text.splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if len(words) > 2 or (len(words) == 2 and words[1] != "stab"):
            raise DotLayoutError("expected 'FEATURE_POINT' or 'FEATURE_POINT stab'", name,
                                 number)
        try:
            feature_point(words[0])
        except Exception:
            raise DotLayoutError(f"unknown feature point {words[0]!r}", name, number) from None
        if words[0] in points or words[0] in stab:
            raise DotLayoutError(f"feature point {words[0]} twice", name, number)
        (stab if len(words) == 2 else points).append(words[0])
    if len(stab) < 3:
        raise DotLayoutError(f"{len(stab)} rigid (stab) dots: the head's fit needs 3", name)
    return DotLayout(tuple(points), tuple(stab), name)


def find_dots(bgr: np.ndarray, box: tuple[int, int, int, int] | None = None,
              max_area: float | None = None, min_area: float = MIN_DOT_PIXELS
              ) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N, 2) and areas (N,) of the dot-coloured blobs (inside ``box`` x, y, w, h,
    grown by a third); blobs over ``max_area`` pixels (dots run together) or under
    ``min_area`` are left out."""
    import cv2

    x0 = y0 = 0
    img = bgr
    if box is not None:
        x, y, w, h = box
        x0, y0 = max(0, int(x - w / 3)), max(0, int(y - h / 3))
        img = bgr[y0:int(y + h * 4 / 3), x0:int(x + w * 4 / 3)]
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, np.array(DOT_HSV[0]), np.array(DOT_HSV[1]))
    n, _, stats, centres = cv2.connectedComponentsWithStats(mask)
    area = stats[1:, cv2.CC_STAT_AREA]
    keep = area >= max(min_area, MIN_DOT_PIXELS)
    if max_area is not None:
        keep &= area <= max_area
    return centres[1:][keep] + [x0, y0], area[keep]


def similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares similarity (2x3, no reflection) taking src (N, 2) onto dst (N, 2)."""
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    u, s, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    r = u @ np.diag([1.0, d]) @ vt
    scale = (s * [1.0, d]).sum() / max((a ** 2).sum(), 1e-12)
    m = scale * r
    return np.hstack([m, (md - m @ ms)[:, None]])


def identify(blobs: np.ndarray, layout: DotLayout, reference: dict[str, np.ndarray]
             ) -> dict[str, np.ndarray]:
    """The first frame's dots by feature point: the layout's reference positions (fp -> x, y,
    picture orientation) fitted to the blobs (this module's doc)."""
    from scipy.optimize import linear_sum_assignment

    names = layout.all
    ref = np.array([reference[fp] for fp in names], float)
    if len(blobs) < len(names):
        raise ValueError(f"{len(blobs)} dots found, the layout has {len(names)}")
    spread = np.sqrt(((blobs - blobs.mean(0)) ** 2).sum(1).mean())
    rspread = np.sqrt(((ref - ref.mean(0)) ** 2).sum(1).mean())
    m = np.hstack([np.eye(2) * spread / rspread,
                   (blobs.mean(0) - ref.mean(0) * spread / rspread)[:, None]])
    for _ in range(ICP_ROUNDS):
        moved = ref @ m[:, :2].T + m[:, 2]
        cost = np.linalg.norm(moved[:, None] - blobs[None], axis=2)
        rows, cols = linear_sum_assignment(cost)
        m = similarity(ref[rows], blobs[cols])
    return {names[r]: blobs[c] for r, c in zip(rows, cols, strict=True)}


def reference_points(layout: DotLayout) -> dict[str, np.ndarray]:
    """The layout's feature points on the built-in face, seen from the front (x right, y down)."""
    from facecast.model.default_face import default_face

    face = default_face()
    out = {}
    for fp in layout.all:
        if fp not in face.feature_points:
            raise DotLayoutError(f"the built-in face has no feature point {fp} to place its "
                                 "dot by", layout.source)
        p = face.feature_point_position(fp)
        out[fp] = np.array([p[0], -p[1]])
    return out


def track_dots(source: VideoSource, first: np.ndarray, frames: Iterable[np.ndarray],
               box: tuple[int, int, int, int], layout: DotLayout | None = None, *,
               bar: Any = None, name: str = "facecast capture video", hiccups: str = "fix",
               slides: str = "fix", max_gap_seconds: float = MAX_GAP_SECONDS) -> VideoCapture:
    """A dot capture of a video: its first frame (where ``box`` is the face) and the rest;
    hiccups and slides ``fix``, ``report`` or ``off``, gaps up to ``max_gap_seconds``
    filled (:mod:`facecast.capture.video.detect2d`)."""
    from scipy.optimize import linear_sum_assignment

    layout = layout or DEFAULT_LAYOUT
    blobs, areas = find_dots(first, box)
    try:
        found = identify(blobs, layout, reference_points(layout))
    except ValueError as exc:
        raise VideoInputError(f"frame 0: {exc}", source.name) from None
    names = layout.all
    start = np.array([found[fp] for fp in names])
    gaps = np.linalg.norm(start[:, None] - start[None], axis=2)
    gaps[np.diag_indices(len(names))] = np.inf
    max_step = MAX_STEP_SHARE * float(gaps.min())
    reach = np.maximum(REACQUIRE_SHARE * gaps.min(axis=1), max_step)  # per dot, when lost
    max_area = MAX_AREA_SHARE * float(np.median(areas))
    min_area = MIN_AREA_SHARE * float(np.median(areas))
    raw = [start.copy()]
    last = start.copy()
    if bar is not None:
        bar.update(1)
    for frame in frames:
        here = np.full_like(start, np.nan)
        b, _ = find_dots(frame, None, max_area, min_area)
        if len(b):
            cost = np.linalg.norm(last[:, None] - b[None], axis=2)
            rows, cols = linear_sum_assignment(cost)
            close = cost[rows, cols] <= max_step
            here[rows[close]] = b[cols[close]]
            lost = np.flatnonzero(~np.isfinite(here).all(axis=1))
            free = np.setdiff1d(np.arange(len(b)), cols[close])
            if len(lost) and len(free):  # a dot seen again: the blobs no dot took
                sub = cost[np.ix_(lost, free)]
                r, c = linear_sum_assignment(sub)
                near = sub[r, c] <= reach[lost[r]]
                here[lost[r[near]]] = b[free[c[near]]]
            last = np.where(np.isfinite(here), here, last)
        raw.append(here)
        if bar is not None:
            bar.update(1)
    h, w = first.shape[:2]
    return solve_dots(np.array(raw), layout, source.fps, box, (w, h), name=name,
                      hiccups=hiccups, slides=slides, max_gap_seconds=max_gap_seconds)


def solve_dots(raw: np.ndarray, layout: DotLayout, fps: float, box: tuple[int, int, int, int],
               size: tuple[int, int], *, name: str = "facecast capture video",
               hiccups: str = "fix", slides: str = "fix",
               max_gap_seconds: float = MAX_GAP_SECONDS) -> VideoCapture:
    """The capture of dot tracks (F, D, 2: picture pixels, the layout's order, NaN where not
    found; the first frame neutral): stabilised, checked (detect2d.py), solved to FAPs."""
    from facecast.capture.solve import check_mode
    from facecast.capture.video.solve2d import neutral_fapu, solve_points

    check_mode("hiccups", hiccups)
    check_mode("slides", slides)
    names = layout.all
    stab = [names.index(fp) for fp in layout.stab]
    maps = stab_maps(raw, stab)
    stabilised = apply(maps, raw)
    conf = np.isfinite(raw).all(axis=2).mean(axis=1)
    fapu = neutral_fapu({fp: raw[0, i] for i, fp in enumerate(names)})
    checked = check_dots(stabilised, maps, names, layout.stab, fps, fapu.ES * 1024,
                         hiccups=hiccups, slides=slides,
                         max_gap=max(1, round(max_gap_seconds * fps))
                         if max_gap_seconds > 0 else 0)
    tracks = {fp: checked.tracks[:, i] for i, fp in enumerate(names)}
    rolls = np.arctan2(checked.maps[:, 1, 0], checked.maps[:, 0, 0])
    seq, fapu, faps = solve_points(tracks, rolls, fps, name=name)
    return VideoCapture(seq, fapu, conf, ~np.isfinite(rolls), tracks, faps, "dots", box, size,
                        [f"{len(names)} dots ({len(layout.stab)} rigid) from {layout.source}",
                         *checked.notes],
                        events=checked.events, gaps=checked.gaps, pose=checked.pose,
                        pose_smooth=checked.pose_smooth, hiccup_frames=checked.hiccup_frames,
                        filled=checked.filled)


def stab_maps(raw: np.ndarray, stab: list[int]) -> np.ndarray:
    """Per frame, the similarity (F, 2, 3) of the stab dots of tracks (F, D, 2) onto their
    first frame's (NaN where fewer than 3 are seen)."""
    maps, _ = fit_similarity(raw[:, stab], raw[0, stab])
    return maps
