"""The chapter's statistical saccade model (Deng & Neumann eds. 2008, ch. 4): magnitudes,
directions, durations, the velocity profile and the inter-saccade intervals of each gaze mode,
and the attention monitor and parameter generator that plan a run of saccades.

Gaze positions are (x, y) in degrees from mutual gaze (looking the listener in the eyes):
x toward the person's right, y up, so a direction of 0 deg is the person's right and 90 deg up,
as the chapter counts them. docs/synthesis-eyes-head.md gives every figure and each design
choice made where the chapter is silent.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from facecast.errors import OptionError

#: P = 15.7 e^(-A/6.9) %/deg (4.3): the scale (deg) and peak (%/deg) of the magnitude law.
MAGNITUDE_SCALE = 6.9
MAGNITUDE_PEAK = 15.7
#: The chapter draws P in (0, 15) and inverts (4.7): A = -6.9 ln(P / 15.7).
P_MAX = 15.0
#: D = D0 + d A (4.1), the chapter's values: D0 = 25 ms, d = 2.4 ms/deg.
D0_SECONDS = 0.025
D_PER_DEGREE = 0.0024
#: The velocity profile (4.4) in deg/frame over 6 normalised frames, highest power first.
VELOCITY_POLY = (0.1251, -3.1619, 31.5032, -155.8713, 394.0271, -465.9513, 200.3621)
#: The chapter's fits of how long talking gaze stays in mutual gaze (4.5) and away (4.6), in
#: % against frames, highest power first (4.6 with the signs corrected: see the docs).
CURVES: dict[str, tuple[float, ...]] = {
    "4.5": (2.5524e-4, -0.1763, 32.2815),
    "4.6": (1.8798e-5, -0.0034, 0.2262, -6.7021, 78.831),
}
#: The frame rate of the chapter's video, in which its intervals are counted.
CHAPTER_FPS = 30.0
#: The shortest fixation between two saccades (the chapter: minimum interval 50-100 ms).
MIN_INTERVAL_SECONDS = 0.05
#: Half the spread of a drawn direction about its table direction (design).
DIRECTION_JITTER_DEG = 15.0

MUTUAL, AWAY = "mutual", "away"

#: The attention monitor's head turn (design; the chapter names the rule, "follow the head
#: when it turns past a threshold", but gives no figure): the head has turned when its yaw
#: has moved HEAD_TURN_DEG or more from where it was when the gaze last landed; the saccade
#: away from mutual gaze that ends that hold then goes the way the head turned, not the
#: table's way. Why yaw, and why 10 deg: the eyes hold the gaze against the head (the
#: vestibulo-ocular reflex), so after such a turn they sit 10 deg off centre in the orbit,
#: two thirds of the 15 deg within which the chapter's saccades stay (bigger shifts recruit
#: the head); nods (pitch) are the beats of speech, which the reflex rides out; and the
#: chapter's yaw (Psi 0.9-3.7 deg) makes 10 deg a turn, not a beat.
HEAD_TURN_DEG = 10.0


def _table(name: str) -> list[dict[str, str]]:
    text = resources.files("facecast.synthesis").joinpath("data", f"{name}.csv").read_text(
        "utf-8")
    return list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))


@dataclass(frozen=True)
class IntervalModel:
    """How long the gaze holds in one state: a chapter curve (% still in state after X
    frames) or a Gaussian, in frames at 30 fps, never shorter than the minimum interval."""

    kind: str  # "curve" or "gauss"
    curve: tuple[float, ...] = ()
    mean: float = 0.0
    sd: float = 0.0

    @property
    def shortest(self) -> float:
        """The shortest interval, in chapter frames."""
        return MIN_INTERVAL_SECONDS * CHAPTER_FPS

    @property
    def falling_end(self) -> float:
        """Where a curve stops falling (its first minimum), in frames."""
        return _falling_end(self.curve)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` intervals in chapter frames."""
        if self.kind == "gauss":
            out = rng.normal(self.mean, self.sd, n)
            bad = out < self.shortest
            while bad.any():  # a Gaussian cut below at the minimum interval
                out[bad] = rng.normal(self.mean, self.sd, int(bad.sum()))
                bad = out < self.shortest
            return out
        x, y = _inverse_grid(self.curve, self.shortest, self.falling_end)
        p = rng.uniform(y[-1], y[0], n)  # P in the curve's range on its falling branch
        return _solve(self.curve, p, x, y)


@cache
def _falling_end(curve: tuple[float, ...]) -> float:
    roots = np.roots(np.polyder(np.array(curve)))
    return float(min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0))


@cache
def _inverse_grid(curve: tuple[float, ...], lo: float, hi: float) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    x = np.linspace(lo, hi, 2049)
    return x, np.polyval(np.array(curve), x)


def _solve(curve: tuple[float, ...], p: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """X with Y(X) = p on the falling branch: interpolated, then refined by Newton steps."""
    coef = np.array(curve)
    slope = np.polyder(coef)
    out = np.interp(p, y[::-1], x[::-1])
    for _ in range(3):
        d = np.polyval(slope, out)
        out = np.clip(out - (np.polyval(coef, out) - p) / np.where(d < 0, d, -1e-9),
                      x[0], x[-1])
    return out


@dataclass(frozen=True)
class GazeMode:
    """One conversation mode's saccade and blink statistics (data/gaze_modes.csv)."""

    name: str
    cap_deg: float
    mutual: IntervalModel
    away: IntervalModel
    direction_deg: np.ndarray
    direction_p: np.ndarray
    source: str
    blink_per_min: float
    blink_range: tuple[float, float]


def _interval(row: dict[str, str], state: str) -> IntervalModel:
    kind = row[state]
    if kind.startswith("curve:"):
        return IntervalModel("curve", curve=CURVES[kind.split(":", 1)[1]])
    return IntervalModel("gauss", mean=float(row[f"{state}_mean"]), sd=float(row[f"{state}_sd"]))


@cache
def _modes() -> dict[str, GazeMode]:
    directions = _table("saccade_directions")
    angles = np.array([float(r["direction_deg"]) for r in directions])
    out = {}
    for row in _table("gaze_modes"):
        p = np.array([float(r[row["directions"]]) for r in directions])
        out[row["mode"]] = GazeMode(
            name=row["mode"], cap_deg=float(row["cap_deg"]), mutual=_interval(row, "mutual"),
            away=_interval(row, "away"), direction_deg=angles, direction_p=p / p.sum(),
            source=row["source"], blink_per_min=float(row["blink_per_min"]),
            blink_range=(float(row["blink_lo"]), float(row["blink_hi"])))
    return out


#: The gaze modes, in the table's order.
GAZE_MODES: tuple[str, ...] = tuple(_modes())


def gaze_mode(name: str) -> GazeMode:
    """The statistics of the gaze mode ``name`` (talking, listening or thinking)."""
    try:
        return _modes()[name]
    except KeyError:
        raise OptionError("mode", f"unknown gaze mode; choose one of {', '.join(GAZE_MODES)}",
                          name) from None


def magnitudes(rng: np.random.Generator, n: int, cap_deg: float) -> np.ndarray:
    """``n`` saccade magnitudes (deg) by the chapter's inverse sampling (4.7), redrawn above
    the mode's cap."""
    out = np.empty(0)
    while len(out) < n:
        p = rng.uniform(0.0, P_MAX, 2 * (n - len(out)) + 8)
        p = p[p > 0]
        a = -MAGNITUDE_SCALE * np.log(p / MAGNITUDE_PEAK)
        out = np.concatenate([out, a[a <= cap_deg]])
    return out[:n]


def directions(rng: np.random.Generator, n: int, mode: GazeMode) -> np.ndarray:
    """``n`` saccade directions (deg, 0 = the person's right, 90 = up) from the mode's table,
    each spread by up to DIRECTION_JITTER_DEG about its table direction."""
    base = rng.choice(mode.direction_deg, size=n, p=mode.direction_p)
    return (base + rng.uniform(-DIRECTION_JITTER_DEG, DIRECTION_JITTER_DEG, n)) % 360.0


def duration(magnitude_deg: np.ndarray | float) -> np.ndarray:
    """Saccade duration in seconds: D = D0 + d A (4.1)."""
    return D0_SECONDS + D_PER_DEGREE * np.asarray(magnitude_deg, dtype=float)


@cache
def _profile_table() -> tuple[np.ndarray, np.ndarray]:
    u = np.linspace(0.0, 1.0, 1025)
    v = np.clip(np.polyval(np.array(VELOCITY_POLY), 1.0 + 5.0 * u), 0.0, None)
    c = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2)])
    return u, c / c[-1]


def travelled(u: np.ndarray) -> np.ndarray:
    """Share of a saccade's magnitude covered at normalised time ``u`` (0..1): the chapter's
    velocity profile (4.4) over its 6 frames, clamped at zero and scaled to integrate to 1."""
    grid, cum = _profile_table()
    return np.interp(np.clip(u, 0.0, 1.0), grid, cum)


@dataclass(frozen=True)
class Saccade:
    """One planned saccade: when, how long, from where to where (deg), and why."""

    onset: float
    duration: float
    start: tuple[float, float]
    end: tuple[float, float]
    magnitude: float
    direction: float
    mode: str
    kind: str  # "away" (leaving mutual gaze) or "return" (back to it)
    hold: float  # seconds the gaze held still before this saccade
    follows_head: bool = False  # its direction is the head's turn, not the table's draw


@dataclass(frozen=True)
class HeadPath:
    """The head's yaw and pitch over time, for the attention monitor: degrees with the FAP
    signs (yaw, FAP 49, positive toward the face's left; pitch, FAP 48, positive down)."""

    times: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray

    def turned(self, start: float, end: float) -> float | None:
        """The direction (deg, 0 = the person's right, 90 = up) the head turned between
        ``start`` and ``end`` seconds, if its yaw moved HEAD_TURN_DEG or more from where it
        was at ``start`` (the direction of its yaw and pitch change at the furthest yaw),
        else None."""
        if len(self.times) == 0 or end < start:
            return None
        inside = (self.times > start) & (self.times < end)
        at = np.concatenate([[start], self.times[inside], [end]])
        yaw = np.interp(at, self.times, self.yaw) - np.interp(start, self.times, self.yaw)
        far = int(np.argmax(np.abs(yaw)))
        if abs(yaw[far]) < HEAD_TURN_DEG:
            return None
        pitch = np.interp(at[far], self.times, self.pitch) - np.interp(start, self.times,
                                                                       self.pitch)
        # a turn to the face's left (yaw up) is a look to the person's left (x down)
        return float(np.degrees(np.arctan2(-pitch, -yaw[far])) % 360.0)


def mode_at(mode: str, talking: list[tuple[float, float]] | None, t: float) -> str:
    """The mode at time ``t``: talking inside a talking span, ``mode`` elsewhere (talking
    throughout when no spans are given and ``mode`` is talking)."""
    if talking is None:
        return mode
    return "talking" if any(a <= t < b for a, b in talking) else mode


def modes_at(mode: str, talking: list[tuple[float, float]] | None,
             times: np.ndarray) -> np.ndarray:
    """The mode at each time (an array of mode names), as :func:`mode_at` gives it."""
    times = np.asarray(times, dtype=float)
    out = np.full(len(times), mode, dtype=object)
    for a, b in talking or []:
        out[(times >= a) & (times < b)] = "talking"
    return out


def check_spans(talking: list[tuple[float, float]] | None) -> None:
    """Refuse talking spans that are not (start, end) pairs with start <= end."""
    for span in talking or []:
        if len(span) != 2 or not (np.isfinite(span).all() and span[0] <= span[1]):
            raise OptionError("talking", "each span must be (start, end) with start <= end",
                              repr(span))


class _Draws:
    """The parameter generator's random draws, made in batches per mode and quantity (the
    same seed gives the same plan)."""

    BATCH = 128

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.pools: dict[tuple[str, str], tuple[np.ndarray, int]] = {}

    def next(self, mode: GazeMode, what: str) -> float:
        values, used = self.pools.get((mode.name, what), (np.zeros(0), 0))
        if used >= len(values):
            values, used = self._fresh(mode, what), 0
        self.pools[(mode.name, what)] = (values, used + 1)
        return float(values[used])

    def _fresh(self, mode: GazeMode, what: str) -> np.ndarray:
        if what == MUTUAL:
            return mode.mutual.sample(self.rng, self.BATCH)
        if what == AWAY:
            return mode.away.sample(self.rng, self.BATCH)
        if what == "magnitude":
            return magnitudes(self.rng, self.BATCH, mode.cap_deg)
        return directions(self.rng, self.BATCH, mode)


def saccade_schedule(mode: str, seconds: float, rng: np.random.Generator | None = None,
                     talking: list[tuple[float, float]] | None = None,
                     head: HeadPath | None = None) -> list[Saccade]:
    """The saccades of ``seconds`` of gaze: the attention monitor alternates mutual gaze and
    gaze away (starting in mutual gaze), the parameter generator draws each shift's magnitude,
    direction, duration and the hold before the next; with the ``head``'s motion, a shift
    away after the head turned (HEAD_TURN_DEG) in the hold before it goes the head's way."""
    seconds = float(seconds)
    if not (np.isfinite(seconds) and seconds >= 0):
        raise OptionError("seconds", "must be a duration of 0 or more", f"{seconds:g}")
    gaze_mode(mode)
    check_spans(talking)
    rng = rng if rng is not None else np.random.default_rng()
    draws = _Draws(rng)
    out: list[Saccade] = []
    t, state, pos = 0.0, MUTUAL, (0.0, 0.0)
    while True:
        here = gaze_mode(mode_at(mode, talking, t))
        hold = draws.next(here, state) / CHAPTER_FPS
        onset = t + hold
        if onset >= seconds:
            return out
        follows = False
        if state == MUTUAL:
            a = draws.next(here, "magnitude")
            phi = draws.next(here, "direction")  # drawn either way: the same seed, same plan
            turned = head.turned(t, onset) if head is not None else None
            if turned is not None:
                phi, follows = turned, True
            end = (a * np.cos(np.radians(phi)), a * np.sin(np.radians(phi)))
            kind, state = AWAY, AWAY
        else:
            a = float(np.hypot(*pos))
            phi = float(np.degrees(np.arctan2(-pos[1], -pos[0])) % 360.0)
            end, kind, state = (0.0, 0.0), "return", MUTUAL
        d = float(duration(a))
        out.append(Saccade(onset, d, pos, end, a, phi, here.name, kind, hold, follows))
        t, pos = onset + d, end


def schedule_arrays(plan: list[Saccade]) -> dict[str, np.ndarray]:
    """A plan as arrays: onset, duration, start (n, 2), end (n, 2), magnitude, direction."""
    if not plan:
        z = np.zeros(0)
        return dict(onset=z, duration=z, start=np.zeros((0, 2)), end=np.zeros((0, 2)),
                    magnitude=z, direction=z)
    return dict(onset=np.array([s.onset for s in plan]),
                duration=np.array([s.duration for s in plan]),
                start=np.array([s.start for s in plan], dtype=float),
                end=np.array([s.end for s in plan], dtype=float),
                magnitude=np.array([s.magnitude for s in plan]),
                direction=np.array([s.direction for s in plan]))


def gaze_positions(plan: list[Saccade], times: np.ndarray) -> np.ndarray:
    """The gaze (x, y) in degrees at each time: still between saccades, moving along the
    velocity profile during them (the saccade synthesiser)."""
    times = np.asarray(times, dtype=float)
    arr = schedule_arrays(plan)
    out = np.zeros((len(times), 2))
    if not plan:
        return out
    i = np.searchsorted(arr["onset"], times, side="right") - 1
    on = i >= 0
    k = i[on]
    u = (times[on] - arr["onset"][k]) / arr["duration"][k]
    share = travelled(u)[:, None]
    out[on] = arr["start"][k] + (arr["end"][k] - arr["start"][k]) * share
    return out


def check_fps(fps: float) -> float:
    """A frame rate above 0 (an OptionError naming ``fps`` otherwise)."""
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise OptionError("fps", "must be a frame rate above 0", f"{fps:g}")
    return fps


__all__ = ["AWAY", "CHAPTER_FPS", "CURVES", "GAZE_MODES", "HEAD_TURN_DEG", "MUTUAL", "GazeMode",
           "HeadPath", "IntervalModel", "Saccade", "check_fps", "check_spans", "directions",
           "duration", "gaze_mode", "gaze_positions", "magnitudes", "mode_at", "modes_at",
           "saccade_schedule", "schedule_arrays", "travelled"]
