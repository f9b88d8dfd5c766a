"""Hiccups, slides and gaps of a dot video: the marker pipeline's checks in the picture plane.

The rigid (stab) dots are the stabilisation markers: each frame is mapped back onto the first
by their similarity fit (:mod:`facecast.capture.video.dots`). The face is then watched through
its *reference dots*: the layout's face dots on the places the face's own motion barely moves
(:data:`facecast.capture.detect.REFERENCE_POINTS`: the eye corners, the nose's bridge and upper
sides, the ears, the hairline; the default layout carries three on the hairline). A similarity
fit (:func:`fit_similarity`) of the stabilised reference dots of every frame onto the first
frame's gives the face's pose against the stab dots in the picture plane (:data:`COMPONENTS`):
where it takes the stab dots' first-frame centroid (x to the picture's right, which is the
face's left, and y up, in pixels), its rotation about that point (degrees, positive
counter-clockwise in the picture as seen) and its scale (per cent). About the stab dots'
centroid, a twist or a change of size of the stab dots is a pure twist or size, not a shift
as well. Expressions leave it near zero; a stab dot that
jumps or drifts (a head band slipping, a blob disturbed by glare) moves it.

- **Hiccup** (chapter 14: every marker pops at once over a few frames, so the stabilisation
  markers were bad): a frame whose pose leaves its running median of
  :data:`facecast.capture.detect.MEDIAN_SECONDS` by more than :data:`HICCUP_ES` of the eye
  separation ES (translation), :data:`HICCUP_DEG` or :data:`HICCUP_SCALE` per cent, and by
  more than :data:`facecast.capture.detect.NOISE_Z` robust standard deviations of that
  departure.
- **Slide** (chapter 14's six kinds, four of them visible in the picture): the running median
  of the pose beyond :data:`SLIDE_ES` ES, :data:`SLIDE_DEG` or :data:`SLIDE_SCALE` per cent for
  at least :data:`facecast.capture.detect.SLIDE_MIN_SECONDS`: left/right (``slide-x``), up/down
  (``slide-y``), the twist about the view axis (``slide-roll``), and forward/back, which a
  camera sees as a change of size (``slide-scale``). The nods "yes" and "no" (rotations about
  the picture's horizontal and vertical axes) turn out of the picture plane: a frontal video
  cannot tell them, so they are not looked for.

Thresholds, relative to the face: ES in pixels is the first frame's (its FAPU). A pop of a
hundredth of ES is 0.65 mm on a 65 mm eye separation, near the marker pipeline's 0.5 mm; a
slide of 0.015 ES is its 1 mm; half a degree as there. A dot's centre (the mean of its
pixels) is found to about a tenth of a pixel, so at 480x360 (ES ~90 pixels) a fit of three
reference dots is good to ~0.002 ES and a tenth of a degree; but through a perspective camera
the reference and the stab dots lie at different depths, and on rendered takes of the
built-in face with the head rolling they disagree by up to ~0.01 ES in place and ~1 % in size
with nothing wrong. The floors sit above that: 0.01 ES and 0.015 ES for translation (the
hiccup's floor is also :data:`facecast.capture.detect.NOISE_Z` robust deviations above the
take's own jitter), 1.5 % for size (forward/back is the weakest kind in a picture: 1.5 % is
~7 mm at half a metre). They are still small against the FAPs a slip would spoil: 0.01 ES is
~10 ES units, ~20 MNS on a typical face.

Correcting (each switchable, as for marker files): in a hiccup's frames (and the frame either
side) the dots are re-stabilised on that frame's own reference fit; over a slide's frames, on
the running median of the fit's sliding component (grown outwards until it falls back under
:data:`SETTLE` of its floor, so no step is left). Unlike the marker pipeline, which
re-stabilises every frame on the running median, only what was found is taken off: through a
perspective camera the two rigid sets of dots disagree by up to ~1 % of ES as the head moves
(they lie at different depths), which would otherwise be added to every dot. The head's roll
(FAP 50) gets the same correction: it is the stab dots' rotation composed with the face's
against them.

Gaps: a dot not found in a frame (lost, or run into another one, as the lids of a shut eye)
is a gap in its track. Interior gaps of at most ``max_gap`` frames are filled by linear
interpolation on the stabilised tracks, as the marker pipeline does
(:func:`facecast.capture.solve.fill_gaps`); longer ones, and those at the start or the end,
leave the dot's FAPs absent. A frame with fewer than 3 stab dots has no stabilisation: every
dot has a gap there, and the roll too (filled alike when short).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facecast.capture.detect import (
    NOISE_Z,
    REFERENCE_POINTS,
    SLIDE_MIN_SECONDS,
    median_window,
    running_median,
    runs,
)
from facecast.capture.solve import fill_gaps

#: Fewest dots a similarity fit takes (two fix it; the third checks it).
MIN_FIT = 3
#: Smallest departure from the running median that is a hiccup: share of ES (translation),
#: degrees, per cent of scale.
HICCUP_ES = 0.01
HICCUP_DEG = 0.5
HICCUP_SCALE = 1.5
#: Smallest smoothed pose that is a slide (share of ES, degrees, per cent of scale).
SLIDE_ES = 0.015
SLIDE_DEG = 0.5
SLIDE_SCALE = 1.5
#: A found slide is taken off until its component falls back under this share of its floor.
SETTLE = 0.25
#: Pose components in the picture plane: name, unit, words for the positive and negative
#: senses (the face against the stab dots).
COMPONENTS = (
    ("x", "px", "translates to the picture's right (the face's left)",
     "translates to the picture's left (the face's right)"),
    ("y", "px", "translates up", "translates down"),
    ("roll", "deg", "twists counter-clockwise in the picture",
     "twists clockwise in the picture"),
    ("scale", "%", "grows (comes forward)", "shrinks (goes back)"),
)
HICCUP = "hiccup"
#: Slide kinds seen in the picture plane, one per pose component.
SLIDE_KINDS = tuple(f"slide-{c[0]}" for c in COMPONENTS)
#: The chapter's kinds a frontal picture cannot see: the nods out of its plane.
UNSEEN_KINDS = ("pitch (yes)", "yaw (no)")


@dataclass(frozen=True)
class Event2D:
    """A hiccup or a slide of a dot video: its kind, first and last frame (indices), and its
    peak (a hiccup's: largest translation in pixels, ``peak_deg`` largest rotation; a
    slide's: its component's signed peak in that component's unit)."""

    kind: str
    first: int
    last: int
    peak: float
    peak_deg: float = 0.0

    def describe(self, es_pixels: float) -> str:
        """One line for people: what moved, how far, in which frames."""
        frames = f"frames {self.first}..{self.last}"
        es = max(es_pixels, 1e-9)
        if self.kind == HICCUP:
            return (f"hiccup: {frames}, the face pops {self.peak:.2f} px "
                    f"({self.peak / es:.3f} ES), {self.peak_deg:.2f} deg against the stab dots")
        name, unit, plus, minus = COMPONENTS[SLIDE_KINDS.index(self.kind)]
        size = f"{abs(self.peak):.2f} {unit}"
        if unit == "px":
            size += f" ({abs(self.peak) / es:.3f} ES)"
        return (f"slide ({self.kind}): {frames}, the face {plus if self.peak > 0 else minus} "
                f"{size} against the stab dots")


@dataclass(frozen=True)
class Gap:
    """A run of frames (indices, inclusive) where a dot was not seen (``"roll"``: frames
    without a stab fit, so no dot); ``filled`` when it was short enough to interpolate."""

    point: str
    first: int
    last: int
    filled: bool

    def describe(self) -> str:
        """One line for people."""
        what = ("every dot and the roll (fewer than 3 stab dots seen)" if self.point == "roll"
                else f"dot {self.point}")
        n = self.last - self.first + 1
        return (f"gap: {what}, frames {self.first}..{self.last} ({n} frame{'s' * (n != 1)}), "
                + ("filled" if self.filled else "left absent"))


@dataclass(frozen=True)
class Pose2D:
    """The face's pose against the stab dots, per frame: ``matrix`` (F, 2, 3) takes the first
    frame's reference dots onto each frame's, ``values`` (F, 4) its x, y (px), roll (deg)
    and scale (%) (:data:`COMPONENTS`); NaN where fewer than :data:`MIN_FIT` are seen;
    ``centre`` the first frame's reference centroid (picture pixels)."""

    matrix: np.ndarray
    values: np.ndarray
    centre: np.ndarray


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares similarities (F, 2, 3) taking ``src`` onto ``dst`` (each (F, N, 2), or
    (N, 2) for every frame), frame by frame over the points seen (finite) in both; and which
    frames had at least :data:`MIN_FIT` of them."""
    src, dst = np.broadcast_arrays(np.asarray(src, dtype=float), np.asarray(dst, dtype=float))
    if src.ndim == 2:
        src, dst = src[None], dst[None]
    w = (np.isfinite(src).all(axis=2) & np.isfinite(dst).all(axis=2)).astype(float)  # (F, N)
    count = w.sum(axis=1)
    ok = count >= MIN_FIT
    a0 = np.where(w[..., None] > 0, src, 0.0)
    b0 = np.where(w[..., None] > 0, dst, 0.0)
    safe = np.maximum(count, 1.0)[:, None]
    ms, md = a0.sum(axis=1) / safe, b0.sum(axis=1) / safe  # (F, 2)
    a = (a0 - ms[:, None]) * w[..., None]
    b = (b0 - md[:, None]) * w[..., None]
    dot = (a * b).sum(axis=(1, 2))
    cross = (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]).sum(axis=1)
    norm = np.maximum((a ** 2).sum(axis=(1, 2)), 1e-12)
    angle = np.arctan2(cross, dot)
    scale = np.hypot(dot, cross) / norm
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    m = np.empty((len(dst), 2, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    m[:, :, 2] = md - np.einsum("fij,fj->fi", m[:, :, :2], ms)
    m[~ok] = np.nan
    return m, ok


def apply(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (F, N, 2) moved by per-frame 2x3 maps (F, 2, 3)."""
    return np.einsum("fij,fnj->fni", matrix[:, :, :2], points) + matrix[:, None, :, 2]


def invert(matrix: np.ndarray) -> np.ndarray:
    """Per-frame inverses (F, 2, 3) of 2x3 similarity maps."""
    lin = np.linalg.inv(np.where(np.isfinite(matrix[:, :, :2]), matrix[:, :, :2], np.eye(2)))
    out = np.concatenate([lin, -np.einsum("fij,fj->fi", lin, matrix[:, :, 2])[..., None]], 2)
    out[~np.isfinite(matrix).all(axis=(1, 2))] = np.nan
    return out


def compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """Per-frame maps (F, 2, 3): ``outer`` after ``inner``."""
    lin = outer[:, :, :2] @ inner[:, :, :2]
    return np.concatenate([lin, (np.einsum("fij,fj->fi", outer[:, :, :2], inner[:, :, 2])
                                 + outer[:, :, 2])[..., None]], axis=2)


def pose_values(matrix: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """x, y (px, y up), roll (deg) and scale (%) of maps (F, 2, 3) about ``centre``."""
    moved = np.einsum("fij,j->fi", matrix[:, :, :2], centre) + matrix[:, :, 2] - centre
    angle = np.degrees(np.arctan2(matrix[:, 1, 0], matrix[:, 0, 0]))
    scale = 100.0 * (np.hypot(matrix[:, 0, 0], matrix[:, 1, 0]) - 1.0)
    # the picture's y points down, its rotations are clockwise as seen: both flipped
    return np.stack([moved[:, 0], -moved[:, 1], -angle, scale], axis=1)


def pose_matrix(values: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The maps (F, 2, 3) of poses (F, 4) about ``centre``: :func:`pose_values` undone."""
    angle = -np.radians(values[:, 2])
    scale = 1.0 + values[:, 3] / 100.0
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    m = np.empty((len(values), 2, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    shift = np.stack([values[:, 0], -values[:, 1]], axis=1)
    m[:, :, 2] = centre + shift - np.einsum("fij,j->fi", m[:, :, :2], centre)
    return m


def reference_columns(names: tuple[str, ...], stab: tuple[str, ...]) -> np.ndarray:
    """Columns of the reference dots: the face dots (not stab) on reference points."""
    return np.array([i for i, fp in enumerate(names) if fp in REFERENCE_POINTS
                     and fp not in stab], dtype=int)


def face_pose(stabilised: np.ndarray, columns: np.ndarray, centre: np.ndarray) -> Pose2D:
    """The pose (this module's doc) of the reference dots (``columns`` of stabilised tracks
    (F, D, 2)) against their first frame, about ``centre`` (picture pixels)."""
    ref = stabilised[:, columns]
    m, _ = fit_similarity(ref[0], ref)
    return Pose2D(m, pose_values(m, centre), np.asarray(centre, dtype=float))


def limits(es_pixels: float, hiccup: bool) -> np.ndarray:
    """The floors of :data:`COMPONENTS` for hiccups or slides, at a face's ES in pixels."""
    if hiccup:
        return np.array([HICCUP_ES * es_pixels] * 2 + [HICCUP_DEG, HICCUP_SCALE])
    return np.array([SLIDE_ES * es_pixels] * 2 + [SLIDE_DEG, SLIDE_SCALE])


def find_hiccups(values: np.ndarray, smooth: np.ndarray, es_pixels: float
                 ) -> tuple[list[Event2D], np.ndarray]:
    """Hiccups of a pose (F, 4) against its running median, and the frames they cover."""
    dev = values - smooth
    ok = np.isfinite(dev).all(axis=1)
    flags = np.zeros(len(values), dtype=bool)
    if not ok.any():
        return [], flags
    sigma = 1.4826 * np.median(np.abs(dev[ok]), axis=0)
    limit = np.maximum(limits(es_pixels, True), NOISE_Z * sigma)
    flags[ok] = (np.abs(dev[ok]) > limit).any(axis=1)
    events = []
    for a, b in runs(flags, join=1):
        flags[a:b + 1] = True
        px = float(np.nanmax(np.linalg.norm(dev[a:b + 1, :2], axis=1)))
        deg = float(np.nanmax(np.abs(dev[a:b + 1, 2])))
        events.append(Event2D(HICCUP, a, b, px, deg))
    return events, flags


def find_slides(smooth: np.ndarray, fps: float, es_pixels: float) -> list[Event2D]:
    """Slides of a smoothed pose (F, 4): each component beyond its floor long enough."""
    shortest = max(1, round(SLIDE_MIN_SECONDS * fps))
    floor = limits(es_pixels, False)
    events = []
    for k, kind in enumerate(SLIDE_KINDS):
        v = smooth[:, k]
        flags = np.zeros(len(v), dtype=bool)
        ok = np.isfinite(v)
        flags[ok] = np.abs(v[ok]) > floor[k]
        for a, b in runs(flags, join=1):
            if b - a + 1 >= shortest:
                peak = a + int(np.nanargmax(np.abs(v[a:b + 1])))
                events.append(Event2D(kind, a, b, float(v[peak])))
    return sorted(events, key=lambda e: (e.first, e.kind))


def slide_spans(smooth: np.ndarray, slides: list[Event2D], es_pixels: float) -> np.ndarray:
    """The smoothed pose (F, 4) where a slide was found, zero elsewhere: each slide's
    component over its frames, grown outwards to where it falls back under
    :data:`SETTLE` of its floor (so taking it off leaves no step)."""
    out = np.zeros_like(smooth)
    floor = limits(es_pixels, False)
    n = len(smooth)
    for e in slides:
        k = SLIDE_KINDS.index(e.kind)
        v = smooth[:, k]
        a, b = e.first, e.last
        while a > 0 and np.isfinite(v[a - 1]) and abs(v[a - 1]) > SETTLE * floor[k]:
            a -= 1
        while b < n - 1 and np.isfinite(v[b + 1]) and abs(v[b + 1]) > SETTLE * floor[k]:
            b += 1
        ok = np.isfinite(v[a:b + 1])
        out[a:b + 1, k][ok] = v[a:b + 1][ok]
    return out


def correction(pose: Pose2D, smooth: np.ndarray, hiccups: np.ndarray,
               slides: list[Event2D], es_pixels: float) -> np.ndarray:
    """Maps (F, 2, 3) to take off each frame's stabilised dots (their inverse is applied): the
    frame's own reference fit in ``hiccups`` (frames, grown by one; none: all false), the
    smoothed fit's sliding components over the ``slides`` found, identity elsewhere."""
    out = pose_matrix(slide_spans(smooth, slides, es_pixels), pose.centre)
    grown = hiccups.copy()
    grown[1:] |= hiccups[:-1]
    grown[:-1] |= hiccups[1:]
    grown &= np.isfinite(pose.values).all(axis=1)
    out[grown] = pose.matrix[grown]
    return out


def gap_runs(before: np.ndarray, after: np.ndarray, names: tuple[str, ...]) -> list[Gap]:
    """The gaps of tracks (F, D) seen-flags before and after filling, by dot, in frame order."""
    out = []
    for i, fp in enumerate(names):
        for a, b in runs(~before[:, i]):
            out.append(Gap(fp, a, b, bool(after[a:b + 1, i].all())))
    return sorted(out, key=lambda g: g.first)


@dataclass(frozen=True)
class Checked:
    """What the checks of a dot video found and did: tracks (F, D, 2) and the frame->first
    maps (F, 2, 3) after correction and gap filling, events, gaps, the pose and its running
    median (None when not looked for), the hiccups' frames, filled samples, notes."""

    tracks: np.ndarray
    maps: np.ndarray
    events: tuple[Event2D, ...]
    gaps: tuple[Gap, ...]
    pose: np.ndarray | None
    pose_smooth: np.ndarray | None
    hiccup_frames: np.ndarray
    filled: int
    notes: tuple[str, ...]


def check_dots(stabilised: np.ndarray, maps: np.ndarray, names: tuple[str, ...],
               stab: tuple[str, ...], fps: float, es_pixels: float, *, hiccups: str = "fix",
               slides: str = "fix", max_gap: int = 2) -> Checked:
    """Hiccups, slides and gaps of stabilised dot tracks (F, D, 2; NaN where lost) and the
    stab fits (F, 2, 3, frame -> first; NaN where lost), each step ``fix``, ``report`` or
    ``off``; gaps of at most ``max_gap`` frames filled (0: none)."""
    n = len(stabilised)
    notes: list[str] = []
    events: list[Event2D] = []
    pose = smooth = None
    hiccup_frames = np.zeros(n, dtype=bool)
    columns = reference_columns(names, stab)
    tracks = stabilised
    if hiccups != "off" or slides != "off":
        if len(columns) >= MIN_FIT:
            rigid = stabilised[0, [names.index(fp) for fp in stab]]
            found = face_pose(stabilised, columns,
                              np.nanmean(rigid, axis=0) if np.isfinite(rigid).any()
                              else np.nanmean(stabilised[0, columns], axis=0))
            pose = found.values
            smooth = running_median(pose, median_window(fps))
            slid: list[Event2D] = []
            if hiccups != "off":
                more, hiccup_frames = find_hiccups(pose, smooth, es_pixels)
                events += more
            if slides != "off":
                slid = find_slides(smooth, fps, es_pixels)
                events += slid
            events.sort(key=lambda e: (e.first, e.kind))
            if hiccups == "fix" or slides == "fix":
                back = invert(correction(
                    found, smooth, hiccup_frames if hiccups == "fix" else np.zeros(n, bool),
                    slid if slides == "fix" else [], es_pixels))
                tracks = apply(back, stabilised)
                maps = compose(back, maps)
        else:
            notes.append(f"hiccups and slides not looked for: {len(columns)} face dots on "
                         f"reference points (the eye corners, nose bridge, ears, hairline); "
                         f"the fit needs {MIN_FIT}")
    seen = np.isfinite(tracks).all(axis=2)
    lost = ~np.isfinite(maps).all(axis=(1, 2))  # no stab fit: every dot unseen
    filled = 0
    if max_gap > 0:
        padded = np.concatenate([tracks, np.zeros(tracks.shape[:2] + (1,))], axis=2)
        padded[~seen] = np.nan
        padded, filled = fill_gaps(padded, max_gap)
        tracks = padded[..., :2]
        maps, _ = fill_gaps(maps, max_gap)  # (F, 2 rows, 3): the rows as two 'markers'
    after = np.isfinite(tracks).all(axis=2)
    gaps = gap_runs(seen | lost[:, None], after, names)
    refit = np.isfinite(maps).all(axis=(1, 2))
    gaps += [Gap("roll", a, b, bool(refit[a:b + 1].all())) for a, b in runs(lost)]
    gaps.sort(key=lambda g: g.first)
    return Checked(tracks, maps, tuple(events), tuple(gaps), pose, smooth, hiccup_frames,
                   filled, tuple(notes))


def gap_lines(gaps: tuple[Gap, ...] | list[Gap]) -> list[str]:
    """The gaps for people, one line a dot: its frame ranges, filled or left absent."""
    by: dict[tuple[str, bool], list[str]] = {}
    for g in gaps:
        span = f"{g.first}" if g.first == g.last else f"{g.first}..{g.last}"
        by.setdefault((g.point, g.filled), []).append(span)
    lines = []
    for (point, filled), spans in sorted(by.items(), key=lambda kv: (not kv[0][1], kv[0][0])):
        what = ("no stab fit (every dot)" if point == "roll" else f"dot {point}")
        lines.append(f"gap{'s' * (len(spans) > 1)} {'filled' if filled else 'left absent'}: "
                     f"{what}, frames {', '.join(spans)}")
    return lines


def summary_lines(events: tuple[Event2D, ...], gaps: tuple[Gap, ...], es_pixels: float,
                  hiccups: str, slides: str) -> list[str]:
    """What the checks found and did, for a command's summary and the report page."""
    found = sum(e.kind == HICCUP for e in events), sum(e.kind != HICCUP for e in events)
    what = {"fix": "found and corrected", "report": "found, not corrected", "off": "off"}
    lines = [f"hiccups {what[hiccups]}: {found[0] if hiccups != 'off' else '-'}; slides "
             f"{what[slides]}: {found[1] if slides != 'off' else '-'} (kinds seen in the "
             f"picture: {', '.join(SLIDE_KINDS)}; not seen: {', '.join(UNSEEN_KINDS)})"]
    lines += [e.describe(es_pixels) for e in events]
    filled = sum(g.filled for g in gaps)
    lines.append(f"{len(gaps)} gap{'s' * (len(gaps) != 1)} (frames count from 0): {filled} "
                 f"filled, {len(gaps) - filled} left absent")
    return lines + gap_lines(gaps)
