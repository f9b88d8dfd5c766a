"""Eyeball rotation (FAP 23-26) from the iris and pupil of each stabilised frame.

- Set up on the first (neutral) frame: the iris radius is half the lid gap (the standard's
  neutral has the lids tangent to the iris: IRISD), the grey levels of the sclera, the iris and
  the pupil are read around the pupil detect.py found.
- Per frame, in the picture warped back onto the first frame (head roll, shift and scale
  taken off by the rigid fit): the iris centre is a darkness-weighted centroid (pixels darker
  than half-way from the iris to the sclera, within 1.3 iris radii of the last centre and
  between the lids, iterated as a mean shift), then refined by the pupil's darkness-weighted
  centroid (pixels darker than half-way from the pupil to the iris, within 0.6 iris radii),
  when the pupil is darker than the iris. Both are sub-pixel.
- The eye corners (3.11 and 3.7 of the left eye, 3.12 and 3.8 of the right): the ends of the
  eye's opening on the first frame's pupil row (the run of pixels far from the skin's colour,
  sclera or iris alike, so the gaze does not move them), sub-pixel where they cross the
  threshold. (Lucas-Kanade on the corners was tried and dropped: the moving sclera drags it.)
- The gaze: the centre's displacement from the first frame's, in the stabilised picture (the
  head's roll, shift and scale are taken off by the rigid fit), across less the mean
  displacement of the eye's two corners (so a head turn the fit cannot take off does not read
  as gaze), over the eyeball radius in pixels, EYEBALL_RADIUS_ES x ES, gives sin(yaw) along x
  and sin(pitch) along y. The picture's x is the face's left: yaw (23, 24) is positive toward
  it, both eyes alike; the picture's y is down: pitch (25, 26) is positive down, as the
  standard has them. The corners give no height to refer the pitch to (the corner rows
  measured were too noisy), so a nod reads partly as pitch.
- A lid gap under BLINK_SHARE of the neutral's (a blink, a squint that hides the iris), a
  centre farther than REACH from the first frame's, or no dark pixel found: that eye's two
  FAPs are absent in that frame; a corner not found, its yaw. An eye whose first frame shows
  a lid gap under MIN_GAP pixels, or too few pixels around the pupil to read its levels, is
  not measured at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facecast.capture.video.detect import EYE_DISTANCE, Layout, skin_distance
from facecast.mpeg4.fapu import AU_RADIANS

#: The eyeball's radius as a share of the eye separation ES (pupil to pupil), measured on the
#: built-in face's model: its eyeball mesh's fitted sphere has radius 0.0120 and its pupils
#: are 0.063 apart (tests/test_capture_video_pupils.py checks it); an adult's eye is about
#: 24 mm across with the pupils about 63 mm apart, the same share.
EYEBALL_RADIUS_ES = 0.19
#: A lid gap below this share of the first frame's: the iris is hidden, its FAPs absent.
BLINK_SHARE = 0.6
#: The least lid gap (pixels) of the first frame whose eye's gaze is measured.
MIN_GAP = 3.0
#: The mean shift's search disc and the pupil's, in iris radii.
IRIS_SEARCH = 1.3
PUPIL_SEARCH = 0.6
#: A centre farther than this (iris radii) from the first frame's is not the iris: with the
#: eyeball's radius about one IRISD, beyond a rotation of about 0.6 rad, past what eyes turn.
REACH = 1.2
#: Rows this share of the iris radius inside the measured lids are left out (the lash line).
LID_MARGIN = 0.15

#: Per eye: the pupil, the upper and lower lid, the corners at the picture's left and right
#: (the left eye's inner 3.11 and outer 3.7, the right eye's outer 3.12 and inner 3.8), and
#: the FAPs (yaw, pitch).
EYES = (("3.5", "3.1", "3.3", ("3.11", "3.7"), (23, 25)),
        ("3.6", "3.2", "3.4", ("3.12", "3.8"), (24, 26)))


def dark_centroid(gray: np.ndarray, centre: np.ndarray, radius: float, level: float,
                  rows: tuple[float, float], steps: int = 5) -> np.ndarray | None:
    """The centroid (x, y, sub-pixel) of the pixels darker than ``level``, weighted by how much
    darker, in a disc of ``radius`` around ``centre`` and between ``rows`` (top, bottom),
    iterated ``steps`` times from ``centre`` (a mean shift); None where no pixel is darker."""
    h, w = gray.shape[:2]
    c = np.asarray(centre, float).copy()
    for _ in range(steps):
        x0, x1 = int(max(0, np.floor(c[0] - radius))), int(min(w, np.ceil(c[0] + radius) + 1))
        y0 = int(max(0, np.floor(max(c[1] - radius, rows[0]))))
        y1 = int(min(h, np.ceil(min(c[1] + radius, rows[1])) + 1))
        if x1 - x0 < 2 or y1 - y0 < 1:
            return None
        yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        wgt = np.clip(level - gray[y0:y1, x0:x1].astype(np.float32), 0.0, None)
        wgt[((xx - c[0]) ** 2 + (yy - c[1]) ** 2 > radius ** 2)
            | (yy < rows[0]) | (yy > rows[1])] = 0.0
        total = float(wgt.sum())
        if total <= 0.0:
            return None
        new = np.array([(wgt * xx).sum() / total, (wgt * yy).sum() / total])
        done = np.abs(new - c).max() < 0.01
        c = new
        if done:
            break
    return c


@dataclass
class Eye:
    """One eye's first-frame measures."""

    pupil: str
    lids: tuple[str, str]
    radius: float  # iris radius, pixels
    gap: float  # lid gap, pixels
    iris_level: float  # grey below which a pixel counts as iris
    pupil_level: float | None  # grey below which a pixel counts as pupil (None: not distinct)
    centre: np.ndarray  # the first frame's iris centre
    corners: tuple[str, str] | None  # the corners measured (None: not found on frame 0)


def eye_levels(gray: np.ndarray, pupil: np.ndarray, radius: float, rows: tuple[float, float]
               ) -> tuple[float, float | None] | None:
    """The iris and pupil thresholds (this module's doc) of a neutral eye; None if the eye
    shows too few pixels to tell."""
    h, w = gray.shape[:2]
    x0, x1 = int(max(0, pupil[0] - 2.5 * radius)), int(min(w, pupil[0] + 2.5 * radius + 1))
    y0, y1 = int(max(0, np.ceil(rows[0]))), int(min(h, np.floor(rows[1]) + 1))
    yy, xx = np.mgrid[y0:y1, x0:x1]
    g = gray[y0:y1, x0:x1].astype(np.float32)
    r2 = (xx - pupil[0]) ** 2 + (yy - pupil[1]) ** 2
    inner = g[r2 <= (0.8 * radius) ** 2]
    outer = g[r2 >= (1.3 * radius) ** 2]
    middle = g[r2 <= (0.35 * radius) ** 2]
    if min(inner.size, outer.size, middle.size) == 0:
        return None
    sclera = float(np.percentile(outer, 90))
    iris = float(np.median(inner))
    core = float(np.percentile(middle, 10))
    pupil_level = 0.5 * (core + iris) if iris - core > 20.0 else None
    return 0.5 * (iris + sclera), pupil_level


def opening_ends(profile: np.ndarray, x: float, threshold: float = EYE_DISTANCE
                 ) -> tuple[float, float] | None:
    """The left and right ends (sub-pixel columns, where it crosses ``threshold``) of the run
    of ``profile`` above ``threshold`` that holds column ``x``; None if ``x`` is outside a
    run or the run reaches the profile's edge."""
    inside = profile > threshold
    c = int(round(x))
    if not 0 < c < len(profile) - 1 or not inside[c]:
        return None
    outside = np.flatnonzero(~inside)
    left, right = outside[outside < c], outside[outside > c]
    if not left.size or not right.size:
        return None
    a, b = int(left[-1]), int(right[0])  # the last skin column each side

    def cross(i: int, j: int) -> float:  # i outside, j inside
        return i + (threshold - profile[i]) / (profile[j] - profile[i]) * (j - i)

    return cross(a, a + 1), cross(b, b - 1)


class Pupils:
    """The iris centres of stabilised frames (this module's doc)."""

    def __init__(self, layout: Layout, gray0: np.ndarray, lab0: np.ndarray) -> None:
        p = layout.points
        self.layout = layout
        self.eyes: list[Eye] = []
        for pupil, top, low, corners, _ in EYES:
            gap = float(p[low][1] - p[top][1])
            radius = 0.5 * gap
            rows = (p[top][1] + LID_MARGIN * radius, p[low][1] - LID_MARGIN * radius)
            levels = eye_levels(gray0, p[pupil], radius, rows) if gap >= MIN_GAP else None
            if levels is None:  # too small an eye: its gaze is not measured
                continue
            iris_level, pupil_level = levels
            eye = Eye(pupil, (top, low), radius, gap, iris_level, pupil_level,
                      np.asarray(p[pupil], float), corners)
            if self.ends(lab0, eye) is None:
                eye.corners = None
            c = self.centre(gray0, eye, eye.centre, rows)
            eye.centre = eye.centre if c is None else c
            self.eyes.append(eye)
        self.last = {eye.pupil: eye.centre.copy() for eye in self.eyes}

    def centre(self, gray: np.ndarray, eye: Eye, start: np.ndarray,
               rows: tuple[float, float]) -> np.ndarray | None:
        """The iris centre near ``start``: the iris's centroid, then the pupil's."""
        c = dark_centroid(gray, start, IRIS_SEARCH * eye.radius, eye.iris_level, rows)
        if c is None or eye.pupil_level is None:
            return c
        fine = dark_centroid(gray, c, PUPIL_SEARCH * eye.radius, eye.pupil_level, rows, steps=3)
        return c if fine is None else fine

    def ends(self, lab: np.ndarray, eye: Eye) -> tuple[float, float] | None:
        """The eye corners' columns (picture left, right): the ends of the eye's opening on
        the first frame's pupil row and the rows either side, where the eye's colour gives way
        to the skin's."""
        r = int(round(eye.centre[1]))
        if not 1 <= r < lab.shape[0] - 1:
            return None
        lay = self.layout
        dist = skin_distance(lab[r - 1:r + 2], lay.skin, lay.skin_spread)
        return opening_ends(dist.mean(axis=0), eye.centre[0])

    def measure(self, gray: np.ndarray, lab: np.ndarray, pts: dict, ok: dict) -> None:
        """Add the iris centres (3.5, 3.6) and the eye corners of a stabilised frame (grey and
        Lab) to its points ``pts`` and their found flags ``ok``; the lids 3.1-3.4 must be in
        them."""
        for eye in self.eyes:
            if eye.corners is not None:
                ends = self.ends(lab, eye)
                for fp, x in zip(eye.corners, ends or (np.nan, np.nan), strict=True):
                    pts[fp] = np.array([x, eye.centre[1]])  # on the pupil's row
                    ok[fp] = ends is not None
            top, low = eye.lids
            found = None
            if ok.get(top) and ok.get(low):
                y_top, y_low = pts[top][1], pts[low][1]
                if y_low - y_top >= BLINK_SHARE * eye.gap:
                    rows = (y_top + LID_MARGIN * eye.radius, y_low - LID_MARGIN * eye.radius)
                    found = self.centre(gray, eye, self.last[eye.pupil], rows)
                    if found is not None and np.hypot(*(found - eye.centre)) > REACH * eye.radius:
                        found = None  # ran off toward a corner: not the iris
            if found is not None:
                self.last[eye.pupil] = found
            pts[eye.pupil] = eye.centre if found is None else found
            ok[eye.pupil] = found is not None


def eyeball_rotations(tracks: dict[str, np.ndarray], es: float
                      ) -> dict[int, np.ndarray]:
    """FAP 23-26 (AU; NaN where absent) from the stabilised tracks (fp -> (F, 2) pixels, NaN
    where lost; frame 0 the neutral) of the pupils and eye corners, for an eye separation of
    ``es`` pixels; an eye without a pupil track gives nothing."""
    radius = EYEBALL_RADIUS_ES * es
    out: dict[int, np.ndarray] = {}
    for pupil, _, _, corners, (yaw, pitch) in EYES:
        if pupil not in tracks:
            continue
        d = tracks[pupil] - tracks[pupil][0]
        if all(c in tracks for c in corners):  # across: relative to the corners' middle
            d[:, 0] -= np.mean([tracks[c][:, 0] - tracks[c][0, 0] for c in corners], axis=0)
        s = d / radius
        s[np.abs(s) > 1.0] = np.nan  # beyond the eyeball: not a rotation
        out[yaw] = np.arcsin(s[:, 0]) / AU_RADIANS
        out[pitch] = np.arcsin(s[:, 1]) / AU_RADIANS
    return out
