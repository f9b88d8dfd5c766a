"""A real-time window player of a FAP animation on a face (pygame), with the software renderer.

The window shows the frames of facecast's own offscreen renderer (``render3d.Renderer``),
drawn as they are needed, so it runs wherever SDL opens a window, with or without OpenGL; the
frame shown follows the wall clock (frames are skipped when drawing is slower than the
animation). Keys: space pause/play, right/left one frame (shift: ten), Home/End first/last,
L loop on/off, V the next view (frontal, three-quarter, three-quarter-right), Esc or Q quit.
The frame counter, time, fps and state are drawn in the corner.

A live item plays through ``LiveFeed`` (segments read in a background thread into a bounded
queue) and ``WindowPlayer.run_live``: the window draws the decoded frames at the stream's
rate as they arrive, holds the last one while none comes, and closes when the item ends.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from facecast.animation.engine import Deformer
from facecast.errors import FacecastError, OptionError
from facecast.extras import require
from facecast.model.face_model import FaceModel
from facecast.model.fap_sequence import FapSequence
from facecast.player.camera import VIEWS
from facecast.player.render3d import Renderer


def load_pygame():
    """pygame, imported without its support banner on standard output (the variable must be
    set before pygame is first imported); a missing extra is one line naming its pip
    command."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    return require("pygame")


def display_available() -> bool:
    """Whether a window can be opened here (an X11 or Wayland display, or not Linux)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


@dataclass
class PlayerState:
    """Where the player is: frame index, playing or paused, looping, and the view."""

    frame: int = 0
    playing: bool = True
    loop: bool = True
    view: str = "frontal"
    quit: bool = False


class WindowPlayer:
    """Plays a FapSequence on a face in a window; ``handle`` and ``advance`` are testable."""

    def __init__(self, face: FaceModel, seq: FapSequence, width: int = 640,
                 height: int = 480, view: str = "frontal", loop: bool = True,
                 fps: float | None = None) -> None:
        if seq.n_frames == 0:
            raise FacecastError("the animation has no frames to play")
        self.face, self.seq = face, seq
        self.fps = float(seq.fps if fps is None else fps)
        if not (np.isfinite(self.fps) and 0.01 <= self.fps <= 1000):
            raise OptionError("fps", "play at 0.01 to 1000 frames per second", f"{self.fps:g}")
        self.size = (int(width), int(height))
        self.deformer = Deformer(face)
        self._values = self.deformer.effective_values(seq)
        if view not in VIEWS:
            raise OptionError("view", f"the views are {', '.join(VIEWS)}", repr(view))
        self._renderers: dict[str, Renderer] = {}  # made when a view is first shown
        self.state = PlayerState(view=view, loop=loop)
        self._clock = 0.0  # seconds into the animation
        self._screen = None
        self._font = None

    # ------------------------------------------------------------------ state
    @property
    def n_frames(self) -> int:
        """Frames in the animation."""
        return self.seq.n_frames

    def frame_image(self, index: int | None = None) -> np.ndarray:
        """The picture (h, w, 3) uint8 of a frame (the current one by default)."""
        k = self.state.frame if index is None else int(index)
        positions = self.deformer.deform(self._values[k])
        view = self.state.view
        if view not in self._renderers:
            self._renderers[view] = Renderer(self.face, *self.size, view)
        return self._renderers[view].render(positions)

    def seek(self, frame: int) -> None:
        """Go to a frame (clamped to the animation)."""
        self.state.frame = int(np.clip(frame, 0, self.n_frames - 1))
        self._clock = self.state.frame / self.fps

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` of wall-clock time pass (nothing happens while paused)."""
        if not self.state.playing:
            return
        self._clock += max(0.0, float(seconds))
        k = int(self._clock * self.fps + 1e-9)
        if k >= self.n_frames:
            if self.state.loop:
                self._clock %= self.n_frames / self.fps
                k = int(self._clock * self.fps + 1e-9) % self.n_frames
            else:
                k = self.n_frames - 1
                self.state.playing = False
        self.state.frame = k

    def handle(self, key: str, shift: bool = False) -> None:
        """React to a key by name: space, left, right, home, end, l, v, q, escape."""
        step = 10 if shift else 1
        if key == "space":
            if not self.state.playing and self.state.frame == self.n_frames - 1 \
                    and not self.state.loop:
                self.seek(0)
            self.state.playing = not self.state.playing
        elif key == "right":
            self.state.playing = False
            self.seek(self.state.frame + step)
        elif key == "left":
            self.state.playing = False
            self.seek(self.state.frame - step)
        elif key == "home":
            self.seek(0)
        elif key == "end":
            self.seek(self.n_frames - 1)
        elif key == "l":
            self.state.loop = not self.state.loop
        elif key == "v":
            self.state.view = VIEWS[(VIEWS.index(self.state.view) + 1) % len(VIEWS)]
        elif key in ("q", "escape"):
            self.state.quit = True

    def status(self) -> str:
        """The text of the frame counter."""
        s = self.state
        return (f"frame {s.frame + 1}/{self.n_frames}  {s.frame / self.fps:6.2f} s  "
                f"{self.fps:g} fps  {'playing' if s.playing else 'paused'}"
                f"{'  loop' if s.loop else ''}  {s.view}")

    # ------------------------------------------------------------------ window
    def open(self, title: str = "facecast") -> None:
        """Open the window (pygame)."""
        if not display_available():
            raise FacecastError("no display to open a window on (DISPLAY is not set): use "
                                "'facecast render' to write the frames to a video or PNGs")
        pygame = load_pygame()

        pygame.display.init()
        pygame.font.init()
        try:
            self._screen = pygame.display.set_mode(self.size)
        except pygame.error as exc:
            raise FacecastError(f"cannot open a window: {exc}") from None
        pygame.display.set_caption(title)
        self._font = pygame.font.Font(None, 20)

    def draw(self) -> np.ndarray:
        """Draw the current frame and the counter; returns the picture shown (h, w, 3)."""
        pygame = load_pygame()

        image = self.frame_image()
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(image.swapaxes(0, 1)))
        self._screen.blit(surface, (0, 0))
        text = self._font.render(self.status(), True, (255, 255, 255), (0, 0, 0))
        self._screen.blit(text, (6, 6))
        pygame.display.flip()
        return image

    def draw_values(self, values: np.ndarray, text: str) -> np.ndarray:
        """Draw one frame of engine input (68 FAP values, or 90 from ``effective_values``)
        with a status text, for frames that arrive live; returns the picture shown."""
        pygame = load_pygame()

        view = self.state.view
        if view not in self._renderers:
            self._renderers[view] = Renderer(self.face, *self.size, view)
        image = self._renderers[view].render(self.deformer.deform(values))
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(image.swapaxes(0, 1)))
        self._screen.blit(surface, (0, 0))
        self._screen.blit(self._font.render(text, True, (255, 255, 255), (0, 0, 0)), (6, 6))
        pygame.display.flip()
        return image

    def screen_pixels(self) -> np.ndarray:
        """What the window shows now (h, w, 3) uint8, read back from the display surface."""
        pygame = load_pygame()

        return pygame.surfarray.array3d(pygame.display.get_surface()).swapaxes(0, 1).copy()

    def poll(self) -> None:
        """Handle the pending window events."""
        pygame = load_pygame()

        names = {pygame.K_SPACE: "space", pygame.K_LEFT: "left", pygame.K_RIGHT: "right",
                 pygame.K_HOME: "home", pygame.K_END: "end", pygame.K_l: "l", pygame.K_v: "v",
                 pygame.K_q: "q", pygame.K_ESCAPE: "escape"}
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                self.state.quit = True
            elif event.type == pygame.KEYDOWN and event.key in names:
                self.handle(names[event.key], bool(event.mod & pygame.KMOD_SHIFT))

    # ------------------------------------------------------------------ live
    def live_step(self, feed: LiveFeed, seconds: float) -> np.ndarray | None:
        """Let ``seconds`` pass on a live item: take the frames due from the feed, draw the
        newest (the last one again while none comes); None once the item ended and its
        frames are all shown. Frames more than two seconds behind are dropped."""
        feed.pull(self.deformer)
        if self.state.playing and feed.fps:
            feed.clock += max(0.0, float(seconds)) * feed.fps
        due = None
        most = int(2 * (feed.fps or self.fps))  # a backlog over 2 s is cut to its newest 1 s
        if len(feed.frames) > most:
            for _ in range(len(feed.frames) - most // 2):
                feed.frames.popleft()
        while feed.clock >= 1.0 and feed.frames:
            due = feed.frames.popleft()
            feed.clock -= 1.0
        if not feed.frames:
            feed.clock = min(feed.clock, 1.0)
        if due is not None:
            feed.shown, feed.current = feed.shown + 1, due
        elif feed.ended and not feed.frames:
            return None
        index, values = feed.current if feed.current is not None else (None, self._values[0])
        state = "paused" if not self.state.playing else (
            "waiting" if due is None and feed.current is not None else "live")
        text = (f"live frame {'-' if index is None else index}  {feed.fps or self.fps:g} fps  "
                f"segment {feed.segments}  {state}  {self.state.view}")
        return self.draw_values(values, text)

    def run_live(self, feed: LiveFeed, max_seconds: float | None = None) -> None:
        """Open the window and play a live feed until it ends, quit or ``max_seconds``."""
        pygame = load_pygame()

        self.open("facecast live")
        feed.start()
        try:
            last = start = time.perf_counter()
            while not self.state.quit:
                self.poll()
                now = time.perf_counter()
                if self.live_step(feed, now - last) is None:
                    break
                last = now
                if max_seconds is not None and now - start >= max_seconds:
                    break
                tick = 1.0 / (feed.fps or self.fps)
                spare = tick - (time.perf_counter() - now)
                if spare > 0:
                    time.sleep(spare)
        finally:
            feed.stop()
            pygame.display.quit()
        feed.raise_error()

    def run(self, max_seconds: float | None = None) -> None:
        """Open the window and play until quit (or ``max_seconds`` of wall-clock time)."""
        pygame = load_pygame()

        self.open()
        try:
            last = start = time.perf_counter()
            while not self.state.quit:
                self.poll()
                now = time.perf_counter()
                self.advance(now - last)
                last = now
                self.draw()
                if max_seconds is not None and now - start >= max_seconds:
                    break
                spare = 1.0 / self.fps - (time.perf_counter() - now)
                if spare > 0:
                    time.sleep(spare)
        finally:
            pygame.display.quit()


_END = object()


class LiveFeed:
    """Segments of a live item (FapSequences, e.g. decoded as they arrive) read in a
    background thread into a bounded queue of ``max_segments``; the window takes their
    frames as engine input, in order."""

    def __init__(self, segments: Iterable[FapSequence], max_segments: int = 32) -> None:
        self._segments = segments
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, int(max_segments)))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self.frames: deque[tuple[int, np.ndarray]] = deque()
        self.fps: float | None = None
        self.clock = 1.0  # frames due: the first frame is drawn as soon as it comes
        self.segments = 0
        self.shown = 0
        self.ended = False
        self.current: tuple[int, np.ndarray] | None = None
        self._next_index = 0

    def start(self) -> None:
        """Start reading the segments in a background thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._read, name="facecast-live-feed",
                                            daemon=True)
            self._thread.start()

    def _put(self, item) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _read(self) -> None:
        try:
            for seq in self._segments:
                if not self._put(seq):
                    return
        except BaseException as exc:  # noqa: BLE001 - handed to the window's thread
            self._put(exc)
            return
        self._put(_END)

    def pull(self, deformer: Deformer) -> None:
        """Move the segments that arrived into ``frames`` (engine input per frame)."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            if item is _END:
                self.ended = True
                return
            if isinstance(item, BaseException):
                self._error, self.ended = item, True
                return
            self.segments += 1
            self.fps = float(item.fps)
            values = deformer.effective_values(item)
            first = int(item.frame_numbers[0]) if len(item.frame_numbers) else self._next_index
            for k, row in enumerate(values):
                self.frames.append((first + k, row))
            self._next_index = first + len(values)

    def stop(self) -> None:
        """Stop reading (the background thread ends at its next segment)."""
        self._stop.set()

    def raise_error(self) -> None:
        """Raise what went wrong reading the segments, if anything did."""
        if self._error is not None:
            if isinstance(self._error, FacecastError):
                raise self._error
            raise FacecastError(f"the live item stopped: {self._error}") from self._error
