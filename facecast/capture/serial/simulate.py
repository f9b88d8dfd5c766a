"""A simulated serial device: an animation played as protocol lines, with injected faults.

``device_lines(seq)`` gives the ``F`` line of each frame (values rounded to whole FAPU: the
integers sent are what a reader must get back exactly). ``Simulator.play(link)`` writes them at
the animation's frame rate (or ``fps``) to a link: ``PtyLink`` (a pseudo-terminal, ``os.openpty``,
whose slave path a reader opens like a device; optionally kept behind a fixed symlink),
``SocketLink`` (a TCP server for pyserial's ``socket://HOST:PORT``) or ``PortLink`` (an opened
pyserial port, such as ``loop://``). ``Noise`` injects, at seeded random frames, garbage lines,
lines with a corrupted character, and frames never sent (the counter still advances), and
unplugs the link at given frames for given seconds (frames due meanwhile are lost). The
returned ``SimulationLog`` says what was done to which counter, for tests to check against.
"""

from __future__ import annotations

import fcntl
import os
import select
import socket
import struct
import termios
import time
import tty
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from facecast.capture.serial.protocol import FapFrame, fap_line, info_line
from facecast.errors import FacecastError, OptionError
from facecast.model.fap_sequence import FapSequence

GARBAGE = (b"\x00\xff\xfe garbage", b"hello from the bootloader", b"$F,12,3*",
           b"~~~~~~~~~~~~~~~~~~~~", b"$$$$")


@dataclass(frozen=True)
class Noise:
    """Faults to inject: per-frame rates of a garbage line before the frame, of a corrupted
    frame line, of a frame not sent; ``unplug`` (frame index, seconds) pairs; the seed."""

    garbage: float = 0.0
    corrupt: float = 0.0
    drop: float = 0.0
    unplug: tuple[tuple[int, float], ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("garbage", "corrupt", "drop"):
            rate = getattr(self, name)
            if not 0.0 <= rate <= 1.0:
                raise OptionError("noise", f"the {name} rate is 0 to 1", f"{rate:g}")


def parse_noise(text: str, seed: int = 0) -> Noise:
    """``garbage=R,corrupt=R,drop=R,unplug=FRAME:SECONDS`` (any of them, unplug repeatable)."""
    rates: dict[str, float] = {}
    unplug: list[tuple[int, float]] = []
    for item in filter(None, (p.strip() for p in text.split(","))):
        key, eq, value = item.partition("=")
        try:
            if key == "unplug" and eq:
                frame, _, secs = value.partition(":")
                unplug.append((int(frame), float(secs or 1.0)))
            elif key in ("garbage", "corrupt", "drop") and eq:
                rates[key] = float(value)
            else:
                raise ValueError
        except ValueError:
            raise OptionError("noise", "expected garbage=RATE, corrupt=RATE, drop=RATE or "
                              "unplug=FRAME:SECONDS, separated by commas", item) from None
    return Noise(**rates, unplug=tuple(unplug), seed=seed)


@dataclass
class SimulationLog:
    """What a play did: counters sent intact, corrupted, dropped, lost while unplugged;
    garbage lines written; when each intact line was written (``time.perf_counter``)."""

    sent: list[int] = field(default_factory=list)
    corrupted: list[int] = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)
    unplugged: list[int] = field(default_factory=list)
    garbage: int = 0
    written_at: dict[int, float] = field(default_factory=dict)


def rounded(seq: FapSequence) -> FapSequence:
    """The sequence with every value rounded to a whole FAPU (what the device sends)."""
    return FapSequence(np.round(seq.values), seq.mask, seq.fps, seq.name,
                       visemes=seq.visemes, expressions=seq.expressions,
                       frame_numbers=seq.frame_numbers, version=seq.version)


def device_lines(seq: FapSequence, fps: float | None = None, start: int = 0
                 ) -> list[tuple[int, bytes]]:
    """(counter, ``F`` line) of every frame; counters are ``start`` + the frame number, times
    the frame number over the rate, in milliseconds."""
    rate = float(fps or seq.fps)
    values = np.round(seq.values)
    out = []
    for k in range(seq.n_frames):
        number = int(seq.frame_numbers[k])
        frame = FapFrame(values[k], seq.mask[k], seq.visemes[k], seq.expressions[k])
        out.append((start + number, fap_line(start + number, round(1000.0 * number / rate, 3),
                                             frame)))
    return out


def corrupt_line(line: bytes, rng: np.random.Generator) -> bytes:
    """The line with one character of its body changed (the checksum then fails)."""
    star = line.rfind(b"*")
    k = int(rng.integers(1, star))
    old = line[k]
    new = old
    while new in (old, ord("\n"), ord("\r"), ord("$"), ord("*")):
        new = int(rng.integers(0x21, 0x7F))
    return line[:k] + bytes([new]) + line[k + 1:]


class Link(ABC):
    """Where the device writes: ``write`` bytes, ``unplug`` for some seconds, ``close``."""

    name = ""

    def wait_reader(self, stop: Callable[[], bool]) -> bool:
        """Wait until a reader is there (False: stopped first)."""
        return True

    @abstractmethod
    def write(self, data: bytes) -> None:
        """Send bytes."""

    @abstractmethod
    def unplug(self, seconds: float) -> None:
        """Vanish for ``seconds``, then be there again."""

    def close(self) -> None:  # noqa: B027 (a link with nothing to release keeps it)
        """Go away for good."""


class PtyLink(Link):
    """A pseudo-terminal: readers open ``name`` (the slave path, or ``link``, a symlink kept
    pointing at the current slave across unplugging)."""

    def __init__(self, link: str | None = None) -> None:
        self.link = link
        self.master = -1
        self._open()

    def _open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        os.close(slave)  # reads of the master fail (EIO) until a reader opens the slave
        self.master = master
        if self.link:
            tmp = self.link + ".tmp"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.path, tmp)
            os.replace(tmp, self.link)
        self.name = self.link or self.path

    def reader_present(self) -> bool:
        """Whether a reader holds the slave open."""
        ready, _, _ = select.select([self.master], [], [], 0)
        if not ready:
            return True
        try:
            os.read(self.master, 4096)  # a reader's echo or its writes: it is there
        except OSError:
            return False  # EIO: nobody has the slave open
        return True

    def wait_reader(self, stop: Callable[[], bool]) -> bool:
        while not stop():
            if self.reader_present():
                time.sleep(0.2)  # the reader empties its input buffer as it opens
                return True
            time.sleep(0.02)
        return False

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = os.write(self.master, view)
            view = view[n:]

    def unplug(self, seconds: float) -> None:
        self._drain()
        os.close(self.master)
        time.sleep(seconds)
        self._open()

    def _drain(self, timeout: float = 1.0) -> None:
        """Wait (up to ``timeout``) until the reader has taken every byte written: the plug is
        pulled between two frames, as on a socket, whose close delivers what was sent."""
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError:
            return
        try:
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                pending = struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0" * 4))[0]
                if pending == 0:
                    return
                time.sleep(0.002)
        finally:
            os.close(fd)

    def close(self) -> None:
        if self.master >= 0:
            os.close(self.master)
            self.master = -1
        if self.link and os.path.islink(self.link):
            os.unlink(self.link)


class SocketLink(Link):
    """A TCP server (one reader at a time): readers open ``socket://HOST:PORT``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self.host = host
        self.server: socket.socket | None = None
        self.client: socket.socket | None = None
        self._listen(port)

    def _listen(self, port: int) -> None:
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind((self.host, port))
        except OSError as exc:
            server.close()
            raise FacecastError(f"socket://{self.host}:{port}: cannot serve: "
                                f"{exc.strerror or exc}") from None
        server.listen(1)
        self.server = server
        self.port = server.getsockname()[1]
        self.name = f"socket://{self.host}:{self.port}"

    def wait_reader(self, stop: Callable[[], bool]) -> bool:
        assert self.server is not None
        while not stop():
            ready, _, _ = select.select([self.server], [], [], 0.05)
            if ready:
                self.client, _ = self.server.accept()
                self.client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                time.sleep(0.2)  # pyserial empties its input buffer as it opens
                return True
        return False

    def write(self, data: bytes) -> None:
        if self.client is None:
            return
        try:
            self.client.sendall(data)
        except OSError:  # the reader went away: it is lost until one connects again
            self.client.close()
            self.client = None

    def unplug(self, seconds: float) -> None:
        for s in (self.client, self.server):
            if s is not None:
                s.close()
        self.client = None
        time.sleep(seconds)
        self._listen(self.port)
        self.wait_reader(lambda: False)

    def close(self) -> None:
        for s in (self.client, self.server):
            if s is not None:
                s.close()
        self.client = self.server = None


class PortLink(Link):
    """An opened pyserial port (``loop://``, or a real port wired to the reader's)."""

    def __init__(self, port) -> None:
        self.port = port
        self.name = str(getattr(port, "port", "") or "port")

    def write(self, data: bytes) -> None:
        self.port.write(data)

    def unplug(self, seconds: float) -> None:
        time.sleep(seconds)  # a port object cannot vanish: only silence

    def close(self) -> None:
        self.port.close()


def open_link(port: str) -> Link:
    """The link a ``--port`` value names: ``pty`` or ``pty:LINK``, ``socket://HOST:PORT``,
    or any pyserial URL or device (``loop://`` included)."""
    if port == "pty" or port.startswith("pty:"):
        return PtyLink(port[4:] or None)
    if port.startswith("socket://"):
        host, _, number = port[len("socket://"):].rpartition(":")
        try:
            return SocketLink(host or "127.0.0.1", int(number))
        except ValueError:
            raise OptionError("port", "expected socket://HOST:PORT", port) from None
    import serial

    try:
        return PortLink(serial.serial_for_url(port, baudrate=115200))
    except (serial.SerialException, OSError, ValueError) as exc:
        raise FacecastError(f"{port}: cannot open the serial port: {exc}") from None


class Simulator:
    """Plays a sequence as a device (module docstring)."""

    def __init__(self, seq: FapSequence, fps: float | None = None, noise: Noise | None = None,
                 start_counter: int = 0, announce: bool = True) -> None:
        if seq.n_frames == 0:
            raise FacecastError("the animation has no frames to play")
        self.seq = seq
        self.fps = float(fps or seq.fps)
        if not 0.1 <= self.fps <= 1000:
            raise OptionError("fps", "play at 0.1 to 1000 frames per second", f"{self.fps:g}")
        self.noise = noise or Noise()
        self.lines = device_lines(seq, self.fps, start_counter)
        self.announce = announce

    def play(self, link: Link, stop: Callable[[], bool] | None = None,
             log: SimulationLog | None = None) -> SimulationLog:
        """Write every frame's line at its time; returns (or fills) the log."""
        stop = stop or (lambda: False)
        log = log if log is not None else SimulationLog()
        noise = self.noise
        rng = np.random.default_rng(noise.seed)
        unplug = dict(noise.unplug)
        if self.announce:
            link.write(info_line(self.fps, self.seq.name))
        t0 = time.perf_counter()
        first = int(self.seq.frame_numbers[0])
        lost_until = -1
        for k, (counter, line) in enumerate(self.lines):
            if stop():
                break
            number = int(self.seq.frame_numbers[k]) - first
            if number <= lost_until:
                log.unplugged.append(counter)
                continue
            due = t0 + number / self.fps
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            if k in unplug:  # between two frames: the previous one had its frame time
                seconds = unplug[k]
                link.unplug(seconds)
                lost_until = number + round(seconds * self.fps) - 1
                t0 += seconds
                if number <= lost_until:
                    log.unplugged.append(counter)
                    continue
            g, c, d = rng.random(3)
            if g < noise.garbage:
                link.write(GARBAGE[int(rng.integers(len(GARBAGE)))] + b"\n")
                log.garbage += 1
            if d < noise.drop:
                log.dropped.append(counter)
                continue
            if c < noise.corrupt:
                link.write(corrupt_line(line, rng))
                log.corrupted.append(counter)
                continue
            link.write(line)
            log.written_at[counter] = time.perf_counter()
            log.sent.append(counter)
        return log
