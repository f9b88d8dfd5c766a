"""Marker-less features of one stabilised frame (warped onto the first frame's geometry).

- The mouth, by the chapter's edge profile along the line from the nose to the chin: the
  lip rows of the midline (a* above the first frame's lip threshold), split into the upper
  and the lower lip where the mouth opens; their outer edges are 8.1 and 8.2, their inner
  edges 2.2 and 2.3 (closed: both on the first frame's mouth line, which stays the darkest
  row between the lips).
- The outer lip corners (8.3, 8.4: the lip colour's), the brows (4.1, 4.2, 4.5, 4.6) and
  the chin (2.1): textured points, pyramidal Lucas-Kanade from the first frame's picture.
- The inner lip corners (2.4, 2.5: where the lips part, which FAP 12/13 raise and 6/7
  stretch): the end of the mouth line, the dark crease between the lips, just inside the
  outer corner (detect.CORNER_BAND, its columns following the outer corner); its row the
  crease's there, searched around the first frame's, moved down by half the chin's drop
  (the jaw carries the corners half way).
- The eyelids (3.1-3.4): the eyeball (pixels far from the skin's colour) in the columns
  through the pupil; its top is the upper lid, its bottom the lower lid; no eyeball left
  (the eye shut): both lids at the first frame's lower lid.
- The pupils (3.5, 3.6: the iris centres) and the eye corners (3.7, 3.8, 3.11, 3.12):
  :mod:`.pupils`.
"""

from __future__ import annotations

import numpy as np

from facecast.capture.video.detect import (
    CREASE_RADIUS,
    EYE_DISTANCE,
    Layout,
    corner_columns,
    crease_row,
    inner_corner_x,
    skin_distance,
)
from facecast.capture.video.pupils import Pupils

#: Points Lucas-Kanade follows, with the window (pixels, as a share of the eye distance).
LK_POINTS = ("2.1", "8.3", "8.4", "4.1", "4.2", "4.5", "4.6")
LK_SHARE = 0.3
#: LK's per-point error (mean absolute grey difference) above which a point is lost.
LK_MAX_ERROR = 18.0
#: Lip rows: a run of fewer rows than this inside the mouth does not split the lips.
MIN_GAP_ROWS = 2


def eye_span(dist: np.ndarray, low: float, high: float) -> tuple[float, float] | None:
    """Top and bottom (sub-pixel rows) of the eyeball in a column band's distance map: the
    run of eyeball rows found searching up from row ``low`` to row ``high``; None if none."""
    profile = dist.mean(axis=1)
    inside = profile > EYE_DISTANCE
    n = len(profile)
    start = None
    for r in range(min(n - 1, int(np.ceil(low))), max(-1, int(np.floor(high)) - 1), -1):
        if inside[r]:
            start = r
            break
    if start is None:
        return None
    top = bottom = start
    while top > 0 and inside[top - 1]:
        top -= 1
    while bottom + 1 < n and inside[bottom + 1]:
        bottom += 1

    def cross(a: int, b: int) -> float:
        pa, pb = profile[a], profile[b]
        return a + (EYE_DISTANCE - pa) / (pb - pa) * (b - a) if pb != pa else float(b)

    t = cross(top - 1, top) if top > 0 else float(top)
    b = cross(bottom + 1, bottom) if bottom + 1 < n else float(bottom)
    return t, b


class Features:
    """The per-frame measures of a layout found on the first frame (this module's doc)."""

    def __init__(self, layout: Layout, gray0: np.ndarray, lab0: np.ndarray) -> None:
        self.layout = layout
        self.gray0 = gray0
        p = layout.points
        self.es = abs(p["3.5"][0] - p["3.6"][0])
        w = int(max(7, round(LK_SHARE * self.es))) | 1
        self.window = (w, w)
        self.lk0 = np.array([p[fp] for fp in LK_POINTS], np.float32).reshape(-1, 1, 2)
        self.lk_last = self.lk0.copy()
        self.cx = int(round(p["8.1"][0]))
        self.rows = (int(p["9.15"][1]), int(min(gray0.shape[0] - 1, p["2.1"][1])))
        self.half = max(1, int(round(0.05 * self.es)))
        self.radius = CREASE_RADIUS * (p["8.2"][1] - p["8.1"][1])
        self.pupils = Pupils(layout, gray0, lab0)

    def measure(self, gray: np.ndarray, lab: np.ndarray) -> tuple[dict[str, np.ndarray],
                                                                 dict[str, bool]]:
        """Feature points (x, y in the first frame's geometry) of a stabilised frame, and
        whether each was found."""
        import cv2

        pts: dict[str, np.ndarray] = {}
        ok: dict[str, bool] = {}
        p1, status, err = cv2.calcOpticalFlowPyrLK(
            self.gray0, gray, self.lk0, self.lk_last.copy(), winSize=self.window, maxLevel=2,
            flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
            criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
        good = (status.ravel() == 1) & (err.ravel() < LK_MAX_ERROR)
        for k, fp in enumerate(LK_POINTS):
            pts[fp] = p1[k, 0].astype(float)
            ok[fp] = bool(good[k])
        self.lk_last = np.where(good[:, None, None], p1, self.lk_last).astype(np.float32)
        self.corners(gray, pts, ok)
        self.mouth(gray, lab, pts, ok)
        self.eyes(lab, pts, ok)
        self.pupils.measure(gray, lab, pts, ok)
        return pts, ok

    def corners(self, gray: np.ndarray, pts: dict, ok: dict) -> None:
        """The inner lip corners 2.4, 2.5 from the mouth line's ends (this module's doc)."""
        lay = self.layout.points
        cx = lay["8.1"][0]
        drop = 0.5 * (pts["2.1"][1] - lay["2.1"][1]) if ok["2.1"] else 0.0
        for inner, outer in (("2.4", "8.3"), ("2.5", "8.4")):
            ox = pts[outer][0] if ok[outer] else lay[outer][0]
            cols = corner_columns(ox, cx, gray.shape[1])
            row = crease_row(gray, cols, lay[inner][1] + drop, self.radius + abs(drop))
            ok[inner] = row is not None and ok[outer]
            pts[inner] = np.array([inner_corner_x(ox, cx), lay[inner][1] if row is None
                                   else row])

    def mouth(self, gray: np.ndarray, lab: np.ndarray, pts: dict, ok: dict) -> None:
        """The midline's lip rows: 8.1, 8.2 (outer edges), 2.2, 2.3 (inner edges)."""
        lo, hi = self.rows
        c, h = self.cx, self.half
        a = lab[lo:hi + 1, c - h:c + h + 1, 1].astype(np.float32).mean(axis=1)
        thr = self.layout.lip_threshold
        lip = a > thr
        rows = np.flatnonzero(lip)
        names = ("8.1", "8.2", "2.2", "2.3")
        if rows.size < 2:
            for fp in names:
                ok[fp] = False
            return

        def cross(i: int, j: int) -> float:  # sub-pixel threshold crossing between rows
            ai, aj = a[i], a[j]
            return i + (thr - ai) / (aj - ai) * (j - i) if aj != ai else float(j)

        top, bottom = int(rows[0]), int(rows[-1])
        y_top = cross(top - 1, top) if top > 0 else float(top)
        y_bot = cross(bottom + 1, bottom) if bottom + 1 < len(a) else float(bottom)
        gaps = np.flatnonzero(np.diff(rows) > MIN_GAP_ROWS)
        if gaps.size:  # open: the first gap parts the lips
            g = int(gaps[0])
            up_end, low_start = int(rows[g]), int(rows[g + 1])
            y_in_up = cross(up_end + 1, up_end)
            y_in_low = cross(low_start - 1, low_start)
        else:  # closed: the darkest row between the lips
            strip = gray[lo:hi + 1, c - h:c + h + 1].astype(np.float32).mean(axis=1)
            span = bottom - top
            inner = slice(top + span // 5, bottom - span // 5 + 1)
            k = inner.start + int(np.argmin(strip[inner]))
            y_in_up = y_in_low = float(k)
        for fp, y in zip(names, (y_top, y_bot, y_in_up, y_in_low), strict=True):
            pts[fp] = np.array([self.layout.points["8.1"][0], lo + y])
            ok[fp] = True

    def eyes(self, lab: np.ndarray, pts: dict, ok: dict) -> None:
        """The lids 3.1-3.4 from the eyeball's rows through each pupil."""
        lay = self.layout
        h = self.half
        for pupil, top, low in (("3.5", "3.1", "3.3"), ("3.6", "3.2", "3.4")):
            px = int(round(lay.points[pupil][0]))
            y0 = int(max(0, lay.points[top][1] - 0.25 * self.es))
            y1 = int(lay.points[low][1] + 0.1 * self.es) + 1
            band = lab[y0:y1, px - h:px + h + 1]
            dist = skin_distance(band, lay.skin, lay.skin_spread)
            span = eye_span(dist, lay.points[low][1] - y0, lay.points[top][1] - y0 - 0.2 * self.es)
            x = lay.points[pupil][0]
            if span is None:  # shut: the upper lid on the lower lid
                pts[top] = pts[low] = np.array([x, lay.points[low][1]])
            else:
                pts[top] = np.array([x, y0 + span[0]])
                pts[low] = np.array([x, y0 + span[1]])
            ok[top] = ok[low] = True
