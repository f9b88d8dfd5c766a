"""Live items in the adaptation server: one publisher, many subscribers, each adapted to its
device as the segments arrive (docs/live.md).

A publisher (``GET /live/{name}/publish``, a WebSocket: a first text message of JSON, then one
binary message per frame, ``frame_bytes``) pushes frames; the hub (one per ``make_app``,
``install``) cuts them into segments of ``segment_frames`` frames and encodes every segment on
its own as a complete scalable FBA stream (``encode_scalable``: it starts with intra values,
carries its own header and layer table) with its gBSD. A subscriber (``GET /live/{name}
?context=PROFILE``, a WebSocket, or ``subscribe`` in process) gets one decision, made as the
stored-item path makes it (the optimiser on an AQoS under the default UCD, the context's
inputs), and every segment from the next one on cut to that decision by the engine (gBSD ->
XSLT -> gBSDtoBin, ``engine.adapt`` under ``server.ENGINE_LOCK``), once per (segment, distinct
decision), shared by every subscriber with that decision.

The AQoS of a live item is measured on its first segments as they are sent (``live_aqos``:
``compute_aqos`` of each of the first ``AQOS_SEGMENTS`` segment streams, their bit rates and
costs averaged, their errors summed): each segment repeats its header and layer table, and
the per-segment AQoS counts them, so the bandwidth limit sees the live bit rate. A subscriber
decides on the segments measured when it decides (at least the first).

The hub puts every new segment in every subscriber's queue and never waits. A subscriber whose
sending waits for its reader (the socket's drain, or an in-process reader that has not asked
for more) is slow: its queue then holds at most max(``QUEUE_SEGMENTS``, one second of)
segments and drops its oldest (the subscriber skips it and catches up with the source); a
queue that grows while the server itself is behind keeps up to ``WAIT_SEGMENTS``. A slow
reader slows only itself. A context message (``{"context": P}`` or ``{"ued": XML}``) is decided
again and applies from the next segment the subscriber is sent. A publisher that leaves ends
the item: every subscriber is sent what it has queued, then ``{"type": "end"}`` and a close.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
import struct
from collections import OrderedDict, deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from facecast.adaptation import live_relay
from facecast.errors import FacecastError
from facecast.extras import require

if TYPE_CHECKING:
    from aiohttp import web

__all__ = ["AQOS_SEGMENTS", "DEFAULT_SEGMENT_FRAMES", "QUEUE_SEGMENTS", "BytePlan", "LiveError",
           "LiveSegment", "LiveSource", "UnknownLiveItem", "derive_plan", "engine_cut",
           "find_live_items", "frame_bytes", "frame_from_bytes", "hub_stats", "install",
           "live_aqos", "live_items", "live_tracks", "plan_key", "publish", "share", "subscribe",
           "warm_up"]

log = logging.getLogger("facecast.live")

#: Frames per live segment: 2 frames are 80 ms of buffering at 25 fps (docs/live.md).
DEFAULT_SEGMENT_FRAMES = 2
#: The most frames a segment may hold (the publisher may ask for longer ones).
MAX_SEGMENT_FRAMES = 500
#: Segments the live AQoS is measured on (the first ones; 400 ms at 25 fps with 2-frame
#: segments): each measurement decodes its segment and evaluates every level's error.
AQOS_SEGMENTS = 5
#: Segments a subscriber's queue holds at least (and at least a second of them); a full
#: queue skips its oldest.
QUEUE_SEGMENTS = 8
#: Segments kept for a subscriber still waiting for its first decision.
WAIT_SEGMENTS = 256
#: Recent segments whose cuts are kept (for subscribers behind the source).
KEEP_SEGMENTS = QUEUE_SEGMENTS + 4
#: Segments an item keeps after dispatching them, for a subscriber moving in after them.
RECENT_SEGMENTS = 4
#: The longest run of missing frame numbers filled with empty frames (more is an error).
MAX_GAP_SECONDS = 60.0
#: Frame number meaning "the next one" in a frame message.
NEXT_FRAME = 0xFFFFFFFF
_FRAME_HEAD = struct.Struct("<I9s4h6h")
_N_FAPS = 68


#: Longer segment lengths a subscriber is moved to when its decision on the item's own
#: segments is infeasible (a thin link: the header and layer table repeat per segment).
LADDER = (8, 16, 50, 100, 250)
#: Frames kept to measure a longer segment length on before a subscriber decides on it.
HISTORY_FRAMES = max(LADDER)
#: The share of a subscriber's bandwidth a live decision may use: the live AQoS is measured
#: on a few segments, and the content that follows may need more.
BANDWIDTH_MARGIN = 0.9
#: A longer segment length is measured on at most this many of its segments (of the frames
#: kept) before a subscriber decides on it; its own first segments are measured as they come.
SEED_SEGMENTS = 2
#: A subscriber's socket holding more unsent bytes than this is slow (its sending waits).
SOCKET_HIGH_WATER = 64 * 1024
#: How often a slow subscriber's socket is looked at again, in seconds.
DRAIN_POLL = 0.02
WS_TEXT, WS_BINARY = 0x1, 0x2


def ws_frame(opcode: int, payload: bytes) -> bytes:
    """One final, unmasked WebSocket frame (RFC 6455 section 5.2: a server's frame)."""
    n = len(payload)
    if n < 126:
        head = struct.pack("!BB", 0x80 | opcode, n)
    elif n < 1 << 16:
        head = struct.pack("!BBH", 0x80 | opcode, 126, n)
    else:
        head = struct.pack("!BBQ", 0x80 | opcode, 127, n)
    return head + payload


class LiveError(FacecastError):
    """A live item that cannot be published or subscribed to as asked."""


class UnknownLiveItem(LiveError):
    """No live item of that name is publishing."""


@dataclass(frozen=True)
class LiveSegment:
    """One segment of a live item as a subscriber receives it: ``data`` is a complete scalable
    FBA stream of the segment alone, adapted to ``decision``; it holds ``frames`` frames at
    ``fps``, the first of which is the source's frame ``first_frame`` (counted at the source's
    rate, ``source_fps``)."""

    index: int
    first_frame: int
    frames: int
    fps: float
    decision: dict = field(default_factory=dict)
    data: bytes = b""
    source_fps: float = 0.0


# ---------------------------------------------------------------------------- frame messages
def frame_bytes(values: np.ndarray, mask: np.ndarray, number: int | None = None,
                visemes: np.ndarray | None = None, expressions: np.ndarray | None = None
                ) -> bytes:
    """One frame as a publisher's binary message: u32 number (NEXT_FRAME: the next), the 68
    mask flags packed in 9 bytes, FAP 1's 4 and FAP 2's 6 fields as int16, then a float64 per
    masked FAP 3..68, all little-endian."""
    mask = np.asarray(mask, dtype=bool).reshape(-1)
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if mask.shape != (_N_FAPS,) or values.shape != (_N_FAPS,):
        raise LiveError(f"a frame has 68 values and 68 mask flags, not {values.size} and "
                        f"{mask.size}")
    vis = np.zeros(4, np.int64) if visemes is None else np.asarray(visemes, np.int64)
    ex = np.zeros(6, np.int64) if expressions is None else np.asarray(expressions, np.int64)
    if not (np.all(np.abs(vis) < 32768) and np.all(np.abs(ex) < 32768)):
        raise LiveError("FAP 1/2 fields out of range")
    low = values[2:][mask[2:]]
    if not np.all(np.isfinite(low)):
        raise LiveError("a frame's FAP values must be finite numbers")
    number = NEXT_FRAME if number is None else int(number)
    if not 0 <= number <= NEXT_FRAME:
        raise LiveError(f"frame number {number} out of range")
    head = _FRAME_HEAD.pack(number, np.packbits(mask).tobytes(), *vis.tolist(), *ex.tolist())
    return head + low.astype("<f8").tobytes()


def frame_from_bytes(data: bytes) -> tuple[int | None, np.ndarray, np.ndarray, np.ndarray,
                                            np.ndarray]:
    """(number or None, values, mask, visemes, expressions) of a frame message."""
    if len(data) < _FRAME_HEAD.size:
        raise LiveError(f"a frame message of {len(data)} bytes is shorter than its "
                        f"{_FRAME_HEAD.size}-byte head")
    number, packed, *fields = _FRAME_HEAD.unpack_from(data)
    mask = np.unpackbits(np.frombuffer(packed, np.uint8))[:_N_FAPS].astype(bool)
    n = int(mask[2:].sum())
    if len(data) != _FRAME_HEAD.size + 8 * n:
        raise LiveError(f"a frame message with {n} FAPs must have "
                        f"{_FRAME_HEAD.size + 8 * n} bytes, not {len(data)}")
    values = np.zeros(_N_FAPS)
    low = np.frombuffer(data, "<f8", offset=_FRAME_HEAD.size)
    if not np.all(np.isfinite(low)):
        raise LiveError("a frame message holds a value that is not a finite number")
    values[2:][mask[2:]] = low
    vis = np.asarray(fields[:4], np.int64)
    ex = np.asarray(fields[4:], np.int64)
    return (None if number == NEXT_FRAME else number), values, mask, vis, ex


# ---------------------------------------------------------------------------- AQoS
def live_aqos(parts: list) -> object:
    """One AQoS for a live item from the AQoS of each of its first segment streams: bit rates
    and costs are their mean (segments of equal length), errors and energies their sum."""
    from facecast.adaptation.decision import Aqos, LookUpTable, StackFunction

    if not parts:
        raise LiveError("no segment measured yet")
    first = parts[0]
    modules = []
    for k, module in enumerate(first.modules):
        if isinstance(module, LookUpTable):
            contents = {}
            for key in module.contents:
                stack = np.stack([np.asarray(p.modules[k].contents[key], np.float64)
                                  for p in parts])
                mean = key.startswith(("BITRATE", "COST"))
                contents[key] = stack.mean(axis=0) if mean else stack.sum(axis=0)
            modules.append(LookUpTable(module.id, module.axes, contents))
        elif isinstance(module, StackFunction) and module.output == "COST_FULL":
            total = float(np.mean([float(p.modules[k].program[0]) for p in parts]))
            modules.append(StackFunction(module.output, (f"{total:.10g}",)))
        else:
            modules.append(module)
    frames = sum(int(p.attributes.get("frames", 0)) for p in parts)
    duration = sum(float(p.attributes.get("duration", 0)) for p in parts)
    attributes = {"frames": str(frames), "fps": first.attributes.get("fps", ""),
                  "duration": f"{duration:.10g}", "live": "true"}
    return Aqos(dict(first.pins), modules, attributes)


# ---------------------------------------------------------------------------- the hub
@dataclass(frozen=True)
class _Segment:
    """A segment as encoded: the stream, its gBSD (an lxml element), where it lies and the
    frames it was encoded from (for a bridge: its tail, for a subscriber that moved into it)."""

    index: int
    first_frame: int
    frames: int
    data: bytes
    gbsd: object
    source: tuple = ()


@dataclass(frozen=True)
class _Decision:
    """A subscriber's decision: its summary, the key it is cut by, the engine's overrides."""

    summary: dict
    key: tuple
    loa: dict
    fps: float | None
    feasible: bool = True


def _encode_segment(index: int, first: int, frames: list, fps: float, segment_frames: int,
                    fap_quant: int, measure: bool) -> tuple[_Segment, object | None]:
    """Encode one segment (a worker thread); its AQoS too when ``measure``."""
    from facecast.codec.fba.scalable import encode_scalable
    from facecast.codec.gbsd import gbsd_tree
    from facecast.model.fap_sequence import FapSequence

    values = np.stack([f[0] for f in frames])
    mask = np.stack([f[1] for f in frames])
    seq = FapSequence(values, mask, fps, "live", visemes=np.stack([f[2] for f in frames]),
                      expressions=np.stack([f[3] for f in frames]))
    data, units = encode_scalable(seq, fap_quant=fap_quant, segment_frames=segment_frames)
    seg = _Segment(index, first, len(frames), data, gbsd_tree(units), tuple(frames))
    aqos = None
    if measure and mask.any():
        from facecast.adaptation.aqos import compute_aqos

        aqos = compute_aqos(data, f"live segment {index}")
    return seg, aqos


def _decide(aqos, ucd, source: str | bytes, contexts: dict) -> _Decision:
    """The decision for a context (a worker thread), as the stored path decides."""
    from facecast.adaptation import decision as dec
    from facecast.adaptation.context import read_context
    from facecast.adaptation.engine import Adaptation, context_inputs
    from facecast.mpeg4.loa import ADAPTABLE, REGIONS

    context = contexts.get(source) if isinstance(source, str) else None
    if context is None:
        context = read_context(source)
        if isinstance(source, str):
            contexts[source] = context
    inputs = context_inputs(context)
    inputs["BANDWIDTH"] *= BANDWIDTH_MARGIN  # measured on a few frames: keep some in hand
    choice = dec.decide(aqos, ucd, inputs)
    summary = Adaptation(b"", b"", choice, aqos).summary()
    loa = {REGIONS[r]: choice.label(aqos, f"LOA_{REGIONS[r]}") for r in ADAPTABLE
           if f"LOA_{REGIONS[r]}" in choice.values}
    fps = choice.values.get("FPS")
    return _Decision(summary, tuple(sorted(choice.values.items())), loa, fps,
                     bool(choice.feasible))


def engine_cut(data: bytes, gbsd, loa: dict, fps: float | None, *, aqos=None, ucd=None,
               lock=None, path: str = "live segment") -> bytes:
    """A segment cut by the engine (gBSD -> XSLT -> gBSDtoBin; under ``lock``, the server's
    engine lock, when given) with every decision pin held: ``loa`` a level per region,
    ``fps`` the rate."""
    from facecast.adaptation import engine

    with lock if lock is not None else contextlib.nullcontext():
        return engine.adapt(data, gbsd, engine.unconstrained_context(), aqos=aqos, ucd=ucd,
                            loa=loa, fps=fps, path=path).bitstream


@dataclass(frozen=True)
class BytePlan:
    """What the engine's cut of a segment keeps, as bytes to copy: the new header, and the
    layer ids whose table entries and units are kept (in stream order). It applies to every
    segment with the same header and layer table (``plan_key``)."""

    header: bytes
    kept: frozenset[int]

    def apply(self, data: bytes) -> bytes:
        """The cut of a segment with this plan's header and layer table."""
        from facecast.codec.fba.scalable import layer_offset, scalable_layers
        from facecast.codec.fba.scalable.layout import scalable_units

        table = b"".join(data[layer_offset(k):layer_offset(k + 1)]
                         for k, lay in enumerate(scalable_layers(data))
                         if lay.ident in self.kept)
        units = b"".join(data[start:start + length] for ident, _s, start, length
                         in scalable_units(data) if ident in self.kept)
        return self.header + table + units


def plan_key(data: bytes) -> bytes:
    """The bytes a byte plan depends on: the magic, header and layer table."""
    from facecast.codec.fba.scalable import layer_offset

    return bytes(data[:layer_offset(data[9])])


def derive_plan(cut: bytes) -> BytePlan:
    """The byte plan of a segment from the engine's cut of it: the cut's header and the layers
    its table keeps (the units of a kept layer are copied whole, in order)."""
    from facecast.codec.fba.scalable import Header, scalable_layers

    return BytePlan(bytes(cut[:Header.TABLE_OFFSET]),
                    frozenset(lay.ident for lay in scalable_layers(cut)))


def _plan_cut(seg: _Segment, aqos, ucd, decision: _Decision, lock
              ) -> tuple[bytes, BytePlan]:
    """The engine's cut of a segment and the byte plan derived from it (a worker thread)."""
    cut = engine_cut(seg.data, seg.gbsd, decision.loa, decision.fps, aqos=aqos, ucd=ucd,
                     lock=lock, path=f"live segment {seg.index}")
    plan = derive_plan(cut)
    if plan.apply(seg.data) != cut:  # never expected: then this layout is always cut by
        plan = None                  # the engine
    return cut, plan


def _cut_facts(cut: bytes) -> tuple[float, int]:
    """(fps, frames) of a cut segment."""
    from facecast.codec.fba.scalable import Header

    header = Header.parse(cut)
    return header.fps, header.total_frames


def _warm_up(ucd, lock) -> None:
    """Encode, measure, decide and cut one small segment (a worker thread): the compiled
    kernels load now, not at a live item's first segment."""
    mask = np.zeros(_N_FAPS, bool)
    mask[2:] = True
    frames = [(np.full(_N_FAPS, float(k)), mask, np.array([1, 2, 3, 0]),
               np.array([1, 2, 3, 4, 0, 0])) for k in range(2)]
    seg, aqos = _encode_segment(0, 0, frames, 25.0, 2, 1, True)
    decision = _decide(aqos, ucd, "phone-svg", {})
    _plan_cut(seg, aqos, ucd, decision, lock)


class _Subscriber:
    """One subscriber's queue and decision."""

    def __init__(self, item: _Item, source: str | bytes) -> None:
        self.item = item
        self.source = source
        self.queue: deque[_Segment] = deque()
        self.wake = asyncio.Event()
        self.decision: _Decision | None = None
        self.sent_decision: _Decision | None = None
        self.skipped = 0
        self.sent = 0
        self.busy = False  # its sending is waiting for the reader
        self.sending = False  # its sender holds a segment (from ``next`` to its send)
        self.transport = None  # its socket's, once the dispatcher may write to it directly
        self.last_frame = -1  # the last frame it was sent
        self.moving: tuple[_Item, _Decision] | None = None  # a track to move to once sent
        # the frame before its start, and the decision there
        self.ended = False

    def put(self, seg: _Segment) -> None:
        # a subscriber is slow while its sending waits (on the socket's drain, or on the
        # in-process reader): then it skips; a queue that grows while the server works
        # (deciding, cutting) keeps up to WAIT_SEGMENTS
        bound = self.item.queue_bound if self.busy else WAIT_SEGMENTS
        while len(self.queue) >= bound:
            self.queue.popleft()
            self.skipped += 1
        self.queue.append(seg)
        self.wake.set()

    def end(self) -> None:
        self.ended = True
        self.wake.set()

    def decided(self, track: _Item, decision: _Decision) -> None:
        """Apply a decision from the next segment on, moving to its track if it is another.
        A track that starts after the frame following the last one sent is moved to once
        that frame is sent (until then this item's segments come, at the decision held); the
        new track's segments start after the last frame sent (an overlapping one is skipped,
        one going past it is sent from there)."""
        self.moving = None
        if track is not self.item:
            if self.ended or track.ended:  # the item has ended: what is queued is sent, by
                if self.decision is not None:  # the decision it had, if it had one
                    return
            elif self.sent and track.start_frame > self.last_frame + 1:
                self.moving = (track, decision)  # no frame lost before the track's start
                return
            else:
                self._move(track)
        self.decision = decision

    def _move(self, track: _Item) -> None:
        """Leave this item for a track: what the track dispatched lately going past the last
        frame sent is queued; a queued segment of this item is skipped if the track cannot
        give its first frame."""
        self.item.subscribers.discard(self)
        picked = [seg for seg in track.recent if self.sent
                  and seg.first_frame + seg.frames - 1 > self.last_frame]
        available = picked[0].first_frame if picked else track.dispatched
        if self.sent:  # (before its first decision, it had not joined yet)
            self.skipped += sum(seg.first_frame < available for seg in self.queue)
        self.queue.clear()
        self.queue.extend(picked)
        if picked:
            self.wake.set()
        self.item = track
        track.subscribers.add(self)

    def was_sent(self, seg: _Segment) -> None:
        """Note a segment sent; a move waiting for its frame is made."""
        self.sent += 1
        self.last_frame = seg.first_frame + seg.frames - 1
        if self.moving is not None and self.last_frame + 1 >= self.moving[0].start_frame:
            track, decision = self.moving
            self.moving = None
            if not track.ended:
                self._move(track)
                self.decision = decision

    def overlaps(self, seg: _Segment) -> bool:
        """Whether a segment holds no frame after the last frame sent (after a track change);
        then it is skipped."""
        if seg.first_frame > self.last_frame or self.bridge_from(seg) is not None:
            return False
        self.skipped += 1
        return True

    def bridge_from(self, seg: _Segment) -> int | None:
        """The first frame of a segment to send, when it starts at or before the last frame
        sent and goes on after it (after a track change mid-segment): its next even frame."""
        if seg.first_frame > self.last_frame:
            return None
        start = self.last_frame + 1 + (self.last_frame + 1) % 2
        return start if start < seg.first_frame + seg.frames else None

    def send_now(self, seg: _Segment) -> bool:
        """Write a segment to the subscriber's socket at once, if nothing is ahead of it, the
        socket is not backed up and its cut is ready (else it is queued for its sender)."""
        transport = self.transport
        if (transport is None or self.queue or self.sending or self.decision is None
                or transport.is_closing()
                or transport.get_write_buffer_size() > SOCKET_HIGH_WATER):
            return False
        if self.overlaps(seg):
            return True
        if self.bridge_from(seg) is not None:  # cut by its sender
            return False
        decision = self.decision
        cut = self.item.cut_now(seg, decision)
        if cut is None:
            return False
        changed = decision is not self.sent_decision
        transport.write(self.item.wire(seg, decision, *cut, changed, self.skipped))
        self.sent_decision = decision
        self.was_sent(seg)
        return True

    async def next(self) -> _Segment | None:
        """The next segment queued, or None once the item ended and the queue is empty."""
        while not self.queue:
            if self.ended:
                return None
            self.wake.clear()
            await self.wake.wait()
        self.sending = True
        return self.queue.popleft()


class _Item:
    """A live item: its frames so far, its segments, its subscribers."""

    def __init__(self, hub: _Hub, name: str, fps: float, segment_frames: int,
                 fap_quant: int, parent: _Item | None = None) -> None:
        self.hub = hub
        self.parent = parent  # the item whose frames a longer-segment track follows
        self.name = name
        self.fps = fps
        self.segment_frames = segment_frames
        self.fap_quant = fap_quant
        self.queue_bound = max(QUEUE_SEGMENTS, math.ceil(fps / segment_frames))
        self.pending: list = []
        self.next_frame = 0
        self.start_frame = 0  # a track's first frame
        self.first_frame = 0
        self.segments = 0
        self.measuring = 0
        self.encoded = 0
        self.bytes = 0
        self.order: asyncio.Queue = asyncio.Queue()
        self.subscribers: set[_Subscriber] = set()
        self.aqos_parts: list = []
        self.aqos_cache: tuple[int, object] | None = None
        self.measured = asyncio.Event()  # set at the first AQoS measured, or the end
        self.cuts: OrderedDict[tuple, object] = OrderedDict()  # (segment, decision) -> cut
        self.plans: dict[tuple, BytePlan] = {}  # (layout, decision) -> byte plan
        self.wires: OrderedDict[tuple, bytes] = OrderedDict()  # -> WebSocket frames
        self.bridges: OrderedDict[tuple, asyncio.Future] = OrderedDict()  # (segment, start,
        # decision) -> a segment's tail for the subscribers that moved in at that frame
        self.decisions: dict[tuple, asyncio.Future] = {}  # (context, AQoS measured) -> decision
        self.tracks: dict[int, _Item] = {}  # segment length -> a track of longer segments
        self.history: deque = deque(maxlen=HISTORY_FRAMES)  # the last frames (no track's)
        self.recent: deque[_Segment] = deque(maxlen=RECENT_SEGMENTS)  # the last dispatched
        self.dispatched = 0  # the first frame after the segments dispatched
        self.history_grew = asyncio.Event()
        self.seeded = asyncio.Event()  # a track's AQoS measured on the frames kept
        self.seeded.set()
        self.ended = False
        self.done = asyncio.Event()
        self.dispatcher = asyncio.ensure_future(self._dispatch())

    # -- the publisher's side (never awaits a subscriber)
    def push(self, values, mask, number: int | None = None, visemes=None,
             expressions=None) -> None:
        """Add a frame (missing frame numbers become empty frames)."""
        if self.ended:
            raise LiveError(f"the live item {self.name!r} has ended")
        number = self.next_frame if number is None else int(number)
        if number < self.next_frame:
            raise LiveError(f"frame number {number} after frame {self.next_frame - 1}: frame "
                            "numbers must increase")
        if number - self.next_frame > MAX_GAP_SECONDS * self.fps:
            raise LiveError(f"frame number {number} leaves a gap of more than "
                            f"{MAX_GAP_SECONDS:g} s after frame {self.next_frame - 1}")
        while self.next_frame < number:  # a gap: frames with no FAP, timing kept
            self._add((np.zeros(_N_FAPS), np.zeros(_N_FAPS, bool), np.zeros(4, np.int64),
                       np.zeros(6, np.int64)))
        vis = np.zeros(4, np.int64) if visemes is None else np.asarray(visemes, np.int64)
        ex = np.zeros(6, np.int64) if expressions is None else np.asarray(expressions, np.int64)
        self._add((np.asarray(values, np.float64).reshape(_N_FAPS),
                   np.asarray(mask, bool).reshape(_N_FAPS), vis.reshape(4), ex.reshape(6)))

    def _add(self, frame: tuple) -> None:
        if self.parent is None:
            self.history.append(frame)
            self.history_grew.set()
            for track in self.tracks.values():
                if self.next_frame >= track.next_frame:  # from an even frame on
                    track._add(frame)
        if not self.pending:
            self.first_frame = self.next_frame
        self.pending.append(frame)
        self.next_frame += 1
        if len(self.pending) >= self.segment_frames:
            self._flush()

    def _flush(self) -> None:
        if not self.pending:
            return
        # the AQoS is measured on the first AQOS_SEGMENTS segments that carry a FAP
        measure = self.measuring < AQOS_SEGMENTS and any(f[1].any() for f in self.pending)
        self.measuring += measure
        fut = self.hub.submit(_encode_segment, self.segments, self.first_frame, self.pending,
                              self.fps, self.segment_frames, self.fap_quant, measure)
        self.order.put_nowait(fut)
        self.segments += 1
        self.pending = []

    def end(self) -> None:
        """The source has stopped: encode what is left, then end every subscription."""
        if self.ended:
            return
        self._flush()
        self.ended = True
        self.history_grew.set()
        self.order.put_nowait(None)
        for track in self.tracks.values():
            track.end()

    async def _dispatch(self) -> None:
        """Hand the segments, in order, to every subscriber's queue."""
        try:
            while True:
                fut = await self.order.get()
                if fut is None:
                    break
                try:
                    seg, aqos = await fut
                except Exception:  # noqa: BLE001 - one bad segment must not end the item
                    log.exception("live item %s: a segment could not be encoded", self.name)
                    continue
                if aqos is not None:
                    self.aqos_parts.append(aqos)
                    self.measured.set()
                self.encoded += 1
                self.bytes += len(seg.data)
                self.recent.append(seg)
                self.dispatched = seg.first_frame + seg.frames
                for sub in list(self.subscribers):
                    if not sub.send_now(seg):
                        sub.put(seg)
                while len(self.cuts) > 8 * KEEP_SEGMENTS:
                    self.cuts.popitem(last=False)
        finally:
            self.ended = True
            for sub in list(self.subscribers):
                sub.end()
            self.measured.set()
            self.done.set()
            self.hub.forget(self)

    # -- the subscribers' side
    async def choose(self, source: str | bytes) -> tuple[_Item, _Decision]:
        """The track (this item, or one of longer segments) and decision for a context: this
        item's, unless it is infeasible; then the first segment length of ``LADDER``, measured
        on the frames kept, whose decision is feasible (else the longest measured)."""
        decision = await self.decide(source)
        best = (self, decision)
        for n in LADDER:
            if decision.feasible or self.parent is not None:
                break
            if n <= self.segment_frames:
                continue
            while len(self.history) < n and not self.ended:
                self.history_grew.clear()
                await self.history_grew.wait()
            if self.ended:  # no frame is left for a new track
                break
            track = await self.track(n)
            decision = await track.decide(source)
            best = (track, decision)
        return best

    async def track(self, n: int) -> _Item:
        """The track of n-frame segments of this item (from its next even frame on), its AQoS
        first measured on up to ``SEED_SEGMENTS`` n-frame segments of the frames kept."""
        found = self.tracks.get(n)
        if found is not None:
            await found.seeded.wait()
            return found
        track = _Item(self.hub, self.name, self.fps, n, self.fap_quant, parent=self)
        track.next_frame = self.next_frame + self.next_frame % 2  # even, as a segment's
        track.start_frame = track.dispatched = track.next_frame
        track.seeded.clear()
        self.tracks[n] = track
        frames = list(self.history)
        count = min(SEED_SEGMENTS, len(frames) // n)
        frames = frames[len(frames) - count * n:]
        try:
            for k in range(count):
                part = frames[k * n:(k + 1) * n]
                _seg, aqos = await self.hub.submit(_encode_segment, -1, 0, part, self.fps, n,
                                                   self.fap_quant, True)
                if aqos is not None:
                    track.aqos_parts.insert(k, aqos)
                    track.measuring += 1
            if track.aqos_parts:
                track.measured.set()
        finally:
            track.seeded.set()
        return track

    def wire(self, seg: _Segment, decision: _Decision, data: bytes, fps: float, frames: int,
             changed: bool, skipped: int) -> bytes:
        """The WebSocket frames that send a segment (its decision message first when
        ``changed``), built once per (segment, decision, skipped) for every socket."""
        key = (seg.index, seg.first_frame, decision.key, id(decision) if changed else None,
               skipped)
        found = self.wires.get(key)
        if found is None:
            head = ws_frame(WS_TEXT, json.dumps(
                {"type": "segment", "index": seg.index, "first_frame": seg.first_frame,
                 "frames": frames, "fps": fps, "source_fps": self.fps,
                 "skipped": skipped}).encode())
            if changed:
                head = ws_frame(WS_TEXT, json.dumps(
                    {"type": "decision", "decision": decision.summary,
                     "from_segment": seg.index}).encode()) + head
            found = self.wires[key] = head + ws_frame(WS_BINARY, data)
            while len(self.wires) > 8 * KEEP_SEGMENTS:
                self.wires.popitem(last=False)
        return found

    def aqos(self):
        """The live AQoS measured so far (cached per number of segments measured)."""
        n = len(self.aqos_parts)
        if self.aqos_cache is None or self.aqos_cache[0] != n:
            self.aqos_cache = (n, live_aqos(self.aqos_parts))
        return self.aqos_cache[1]

    async def decide(self, source: str | bytes) -> _Decision:
        """A decision for a context, on the segments measured so far (at least one)."""
        await self.measured.wait()
        if not self.aqos_parts:
            raise LiveError(f"the live item {self.name!r} ended before a frame with FAPs")
        import hashlib

        key = (source if isinstance(source, str) else hashlib.sha256(source).hexdigest(),
               len(self.aqos_parts))
        found = self.decisions.get(key)
        if found is None:  # one decision in flight per key, however many subscribers ask
            found = self.hub.submit(_decide, self.aqos(), self.hub.ucd, source,
                                    self.hub.contexts)
            self.decisions[key] = found

            def forget_failed(fut: asyncio.Future, key=key) -> None:
                if fut.cancelled() or fut.exception() is not None:
                    self.decisions.pop(key, None)  # the next subscriber asks again

            found.add_done_callback(forget_failed)
        return await asyncio.shield(found)

    def cut_now(self, seg: _Segment, decision: _Decision) -> tuple[bytes, float, int] | None:
        """A segment's cut if it is made, or can be made by a byte plan, now; else None."""
        key = (seg.index, decision.key)
        found = self.cuts.get(key)
        if found is not None:
            return None if isinstance(found, asyncio.Future) else found
        plan = self.plans.get((plan_key(seg.data), decision.key))
        if plan is None:
            return None
        data = plan.apply(seg.data)
        out = self.cuts[key] = (data, *_cut_facts(data))
        return out

    async def cut(self, seg: _Segment, decision: _Decision) -> tuple[bytes, float, int]:
        """A segment cut to a decision, computed once per (segment, decision): by the byte
        plan of its layout and decision (derived from the engine's first cut of that layout,
        and checked against it), else by the engine."""
        key = (seg.index, decision.key)
        found = self.cuts.get(key)
        if found is not None:
            return await asyncio.shield(found) if isinstance(found, asyncio.Future) else found
        layout = (plan_key(seg.data), decision.key)
        plan = self.plans.get(layout)
        if plan is not None:
            data = plan.apply(seg.data)
            out = (data, *_cut_facts(data))
            self.cuts[key] = out
            return out
        fut = asyncio.ensure_future(self._engine_cut(seg, decision, layout))
        self.cuts[key] = fut
        return await asyncio.shield(fut)

    async def bridge(self, seg: _Segment, start: int, decision: _Decision
                     ) -> tuple[_Segment, tuple[bytes, float, int]]:
        """A segment's frames from ``start`` on as a segment of their own, cut to a decision:
        for a subscriber that moved into this track mid-segment (made once per segment, start
        and decision, however many subscribers moved at that frame)."""
        key = (seg.index, start, decision.key)
        found = self.bridges.get(key)
        if found is None:
            found = self.bridges[key] = asyncio.ensure_future(self._bridge(seg, start, decision))
            while len(self.bridges) > KEEP_SEGMENTS:
                self.bridges.popitem(last=False)
        return await asyncio.shield(found)

    async def _bridge(self, seg: _Segment, start: int, decision: _Decision
                      ) -> tuple[_Segment, tuple[bytes, float, int]]:
        part = list(seg.source[start - seg.first_frame:])
        tail, _aqos = await self.hub.submit(_encode_segment, seg.index, start, part, self.fps,
                                            self.segment_frames, self.fap_quant, False)
        cut, _plan = await self.hub.submit(_plan_cut, tail, self.aqos(), self.hub.ucd,
                                           decision, self.hub.lock)
        self.hub.engine_cuts += 1
        self.hub.bridges += 1
        return tail, (cut, *_cut_facts(cut))

    async def _engine_cut(self, seg: _Segment, decision: _Decision, layout: tuple
                          ) -> tuple[bytes, float, int]:
        cut, plan = await self.hub.submit(_plan_cut, seg, self.aqos(), self.hub.ucd, decision,
                                          self.hub.lock)
        self.hub.engine_cuts += 1
        if plan is not None and len(self.plans) < 256:
            self.plans[layout] = plan
        out = (cut, *_cut_facts(cut))
        self.cuts[(seg.index, decision.key)] = out
        return out

    def listing(self) -> dict:
        """The item's entry in GET /items."""
        return {"name": self.name, "bytes": self.bytes, "frames": self.next_frame,
                "fps": self.fps, "duration": self.next_frame / self.fps, "live": True,
                "segment_frames": self.segment_frames, "subscribers": len(self.subscribers)}


class _Hub:
    """The live items of one application and the pool that encodes and cuts them."""

    def __init__(self, lock, valid_name: Callable[[str], bool]) -> None:
        from facecast.adaptation.engine import default_ucd

        self.lock = lock
        self.valid_name = valid_name
        self.items: dict[str, _Item] = {}
        self.pool = None
        self.ucd = default_ucd()
        self.contexts: dict = {}
        self.sockets: set = set()
        self.warmed: asyncio.Future | None = None
        self.relay: str | None = None  # the owner's socket, when another process owns
        self.owner = None  # (lock descriptor, runner of the owner's socket) when this one does
        self.context_changes = 0  # context messages decided
        self.engine_cuts = 0  # cuts the engine made (the others copied by byte plans)
        self.bridges = 0  # segments' tails encoded for subscribers that moved mid-segment

    async def warm_up(self) -> None:
        """Load the coding kernels once (the first publisher waits for it)."""
        if self.warmed is None:
            self.warmed = self.submit(_warm_up, self.ucd, self.lock)
        await asyncio.shield(self.warmed)

    def submit(self, fn, *args) -> asyncio.Future:
        if self.pool is None:
            raise LiveError("the server is not started")
        return asyncio.get_running_loop().run_in_executor(self.pool, fn, *args)

    def open(self, name: str, fps: float, segment_frames: int, fap_quant: int) -> _Item:
        if not self.valid_name(name):
            raise LiveError(f"{name[:64]!r} cannot name an item")
        if name in self.items:
            raise LiveError(f"the live item {name!r} is already being published")
        if not (isinstance(fps, int | float) and math.isfinite(fps) and 0 < fps <= 240):
            raise LiveError(f"fps {fps!r}: expected a frame rate above 0, at most 240")
        if not (isinstance(segment_frames, int) and 2 <= segment_frames <= MAX_SEGMENT_FRAMES
                and segment_frames % 2 == 0):
            raise LiveError(f"segment_frames {segment_frames!r}: expected an even number of "
                            f"frames from 2 to {MAX_SEGMENT_FRAMES}")
        if not (isinstance(fap_quant, int) and 1 <= fap_quant <= 31):
            raise LiveError(f"fap_quant {fap_quant!r}: expected 1 to 31")
        from facecast.codec.fba.scalable.layout import fps_fraction

        try:
            fps_fraction(float(fps))
        except FacecastError as exc:
            raise LiveError(str(exc)) from None
        item = _Item(self, name, float(fps), segment_frames, fap_quant)
        self.items[name] = item
        return item

    def forget(self, item: _Item) -> None:
        if self.items.get(item.name) is item:
            del self.items[item.name]

    def item(self, name: str) -> _Item:
        found = self.items.get(name)
        if found is None or found.ended:
            raise UnknownLiveItem(_unknown(name))
        return found


def _unknown(name: str) -> str:
    return f"no live item called {name[:64]!r} is publishing"


@cache
def _hub_key() -> web.AppKey:
    web = require("aiohttp.web")

    return web.AppKey("facecast_live_hub", _Hub)


def _hub(app: web.Application) -> _Hub:
    try:
        return app[_hub_key()]
    except KeyError:
        raise LiveError("this application has no live hub (facecast.adaptation.live.install)"
                        ) from None


def live_items(app: web.Application) -> list[str]:
    """The names of the live items publishing now."""
    return sorted(name for name, item in _hub(app).items.items() if not item.ended)


def live_tracks(app: web.Application, name: str) -> dict[int, int]:
    """A live item's tracks of longer segments: segment length -> the frame the track starts
    at (call it in the server's event loop); UnknownLiveItem for an unknown item."""
    return {n: t.start_frame for n, t in sorted(_hub(app).item(name).tracks.items())}


def hub_stats(app: web.Application) -> dict[str, int]:
    """Counters of the live hub: items, their tracks of longer segments (and the longest's
    segment length), subscribers (and those not decided yet), segments encoded, cuts made,
    bridges encoded (call it in the server's event loop)."""
    hub = _hub(app)
    tracks = [t for i in hub.items.values() for t in (i, *i.tracks.values())]
    return {"items": len(hub.items), "tracks": len(tracks) - len(hub.items),
            "longest_track": max((n for i in hub.items.values() for n in i.tracks), default=0),
            "subscribers": sum(len(t.subscribers) for t in tracks),
            "undecided": sum(s.decision is None for t in tracks for s in t.subscribers),
            "segments": sum(t.encoded for t in tracks),
            "cuts": sum(len(t.cuts) for t in tracks),
            "engine_cuts": hub.engine_cuts, "context_changes": hub.context_changes,
            "bridges": hub.bridges}


class LiveSource:
    """An in-process publisher of a live item (``publish``): ``push`` a frame, ``end``."""

    def __init__(self, item: _Item) -> None:
        self._item = item
        self.name = item.name

    def push(self, values: np.ndarray, mask: np.ndarray, number: int | None = None,
             visemes: np.ndarray | None = None, expressions: np.ndarray | None = None) -> None:
        """Add one frame (from the server's event loop)."""
        self._item.push(values, mask, number, visemes, expressions)

    def end(self) -> None:
        """End the item: subscribers get what is queued, then their end."""
        self._item.end()

    async def wait_done(self) -> None:
        """Until every segment has been handed to the subscribers."""
        await self._item.done.wait()


async def warm_up(app: web.Application) -> None:
    """Load the live hub's coding kernels now (a publisher over the WebSocket waits for it
    before its "ready"; an in-process ``publish`` may call it first)."""
    await _hub(app).warm_up()


def publish(app: web.Application, name: str, fps: float, *,
            segment_frames: int = DEFAULT_SEGMENT_FRAMES, fap_quant: int = 1) -> LiveSource:
    """Start a live item from this process (call it in the server's event loop)."""
    return LiveSource(_hub(app).open(name, fps, segment_frames, fap_quant))


async def _segments(sub: _Subscriber) -> AsyncIterator[tuple]:
    """(segment, decision, data, fps, frames, decision changed) for a subscriber, in order."""
    while True:
        seg = await sub.next()
        if seg is None:
            return
        if sub.overlaps(seg):
            sub.sending = False
            continue
        decision = sub.decision
        start = sub.bridge_from(seg)
        if start is None:
            data, fps, frames = await sub.item.cut(seg, decision)
        else:
            seg, (data, fps, frames) = await sub.item.bridge(seg, start, decision)
        changed = decision is not sub.sent_decision
        sub.sent_decision = decision
        sub.was_sent(seg)
        sub.busy = True
        yield seg, decision, data, fps, frames, changed
        sub.busy = sub.sending = False


async def subscribe(app: web.Application, name: str, context: str | bytes
                    ) -> AsyncIterator[LiveSegment]:
    """The segments of a live item adapted to a context (a profile name or UED bytes), from
    the next segment on, until the source ends; UnknownLiveItem for an unknown item."""
    hub = _hub(app)
    if hub.relay is not None:  # another process owns the live items
        async for seg in _remote_subscribe(hub.relay, name, context):
            yield seg
        return
    item = hub.item(name)
    sub = _Subscriber(item, context)
    item.subscribers.add(sub)
    try:
        sub.decided(*await item.choose(context))
        async for seg, decision, data, fps, frames, _changed in _segments(sub):
            yield LiveSegment(seg.index, seg.first_frame, frames, fps, decision.summary, data,
                              item.fps)
    finally:
        sub.item.subscribers.discard(sub)


async def _remote_subscribe(socket_path: str, name: str, context: str | bytes
                            ) -> AsyncIterator[LiveSegment]:
    """``subscribe`` through the process owning the live items."""
    from urllib.parse import quote

    profile = context if isinstance(context, str) else "pc"
    path_qs = f"/live/{quote(name, safe='')}?context={quote(profile, safe='')}"
    first = None if isinstance(context, str) else json.dumps({"ued": context.decode()})
    decision, head = {}, None
    try:
        async for message, data in live_relay.remote_messages(socket_path, path_qs, first):
            if data is not None and head is not None:
                yield LiveSegment(int(head["index"]), int(head["first_frame"]),
                                  int(head["frames"]), float(head["fps"]), decision, data,
                                  float(head["source_fps"]))
                head = None
            elif message is None:
                continue
            elif message.get("type") == "decision":
                decision = dict(message["decision"])
            elif message.get("type") == "segment":
                head = message
            elif message.get("type") == "error":
                raise LiveError(str(message.get("error"))[:400])
            elif message.get("type") == "end":
                return
    except LookupError:
        raise UnknownLiveItem(_unknown(name)) from None


async def find_live_items(app: web.Application) -> list[str]:
    """The names of the live items publishing now, in this process or the one owning them."""
    hub = _hub(app)
    if hub.relay is None:
        return live_items(app)
    return sorted(e["name"] for e in await live_relay.remote_listing(hub.relay)
                  if isinstance(e, dict) and isinstance(e.get("name"), str))


def share(app: web.Application, folder: str | os.PathLike) -> None:
    """Share the live items of the server processes that call this with one folder (made for
    them): the first to start owns them, the others relay to it (``live_relay``)."""
    web = require("aiohttp.web")

    hub = _hub(app)

    async def start(_app: web.Application) -> None:
        fd = live_relay.claim(folder)
        if fd is None:
            hub.relay = str(Path(folder) / live_relay.SOCKET_NAME)
            return
        owner = web.Application()
        owner[_hub_key()] = hub
        owner.router.add_get("/live/{name}", _subscriber_socket)
        owner.router.add_get("/live/{name}/publish", _publisher_socket)
        owner.router.add_get("/live-items", _listing)
        hub.owner = (fd, await live_relay.serve_owner(owner, folder))

    async def stop(_app: web.Application) -> None:
        if hub.owner is not None:
            fd, runner = hub.owner
            hub.owner = None
            await runner.cleanup()
            os.close(fd)

    app.on_startup.append(start)
    app.on_cleanup.append(stop)


async def _listing(request: web.Request) -> web.StreamResponse:
    web = require("aiohttp.web")

    hub = _hub(request.app)
    return web.json_response([item.listing() for item in hub.items.values()
                              if not item.ended])


# ---------------------------------------------------------------------------- WebSockets
def _error_text(exc: Exception) -> str:
    from facecast.errors import FileLocatedError

    if isinstance(exc, FileLocatedError):
        line = f"line {exc.line}: " if exc.line is not None else ""
        return (line + exc.message)[:400]
    return str(exc)[:400]


def _source_of(message: dict) -> str | bytes:
    """The context a subscriber's text message names."""
    from facecast.adaptation.context import PROFILES

    if not isinstance(message, dict):
        raise LiveError('a context message is {"context": "PROFILE"} or {"ued": "<xml...>"}')
    if "context" in message:
        profile = message["context"]
        if not isinstance(profile, str) or profile not in PROFILES:
            raise LiveError(f"unknown device profile {str(profile)[:64]!r}: the known "
                            f"profiles are {', '.join(PROFILES)}")
        return profile
    if "ued" in message and isinstance(message["ued"], str):
        return message["ued"].encode("utf-8")
    raise LiveError('a context message is {"context": "PROFILE"} or {"ued": "<xml...>"}')


async def _subscriber_socket(request: web.Request) -> web.StreamResponse:
    web = require("aiohttp.web")
    from facecast.adaptation.context import PROFILES

    hub = _hub(request.app)
    name = request.match_info["name"]
    if set(request.query) - {"context"} or len(request.query_string) > 512:
        return web.json_response({"error": "a live subscription takes only context=PROFILE"},
                                 status=400)
    profile = request.query.get("context")
    if profile is None or profile not in PROFILES:
        return web.json_response({"error": f"give context=PROFILE ({', '.join(PROFILES)}); "
                                  'send {"ued": "<xml...>"} then for a UED'}, status=400)
    if hub.relay is not None:  # another process owns the live items
        return await live_relay.pipe(request, hub.relay, _unknown(name))
    try:
        item = hub.item(name)
    except UnknownLiveItem as exc:
        return web.json_response({"error": str(exc)}, status=404)
    ws = web.WebSocketResponse(max_msg_size=256 * 1024, compress=False)
    await ws.prepare(request)
    hub.sockets.add(ws)
    sub = _Subscriber(item, profile)
    item.subscribers.add(sub)

    async def receive() -> None:
        async for msg in ws:
            if msg.type != web.WSMsgType.TEXT:
                continue
            try:
                source = _source_of(json.loads(msg.data))
                sub.decided(*await item.choose(source))
                hub.context_changes += 1
            except (ValueError, FacecastError) as exc:
                await ws.send_str(json.dumps({"type": "error", "error": _error_text(exc)}))

    reader = asyncio.ensure_future(receive())
    try:
        try:
            sub.decided(*await item.choose(profile))
        except FacecastError as exc:
            await ws.send_str(json.dumps({"type": "error", "error": _error_text(exc)}))
            return ws
        transport = sub.transport = request.transport
        async for seg, decision, data, fps, frames, changed in _segments(sub):
            if ws.closed or transport is None or transport.is_closing():
                break
            # busy from here to the next segment (_segments), while the socket drains
            transport.write(item.wire(seg, decision, data, fps, frames, changed, sub.skipped))
            while transport.get_write_buffer_size() > SOCKET_HIGH_WATER:
                if transport.is_closing():
                    break
                await asyncio.sleep(DRAIN_POLL)
        if not ws.closed:
            await ws.send_str(json.dumps({"type": "end", "skipped": sub.skipped}))
    except (ConnectionError, RuntimeError):
        pass  # the subscriber left
    except Exception:
        log.exception("live item %s: subscriber failed", name)
    finally:
        sub.item.subscribers.discard(sub)
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await reader
        hub.sockets.discard(ws)
        with contextlib.suppress(Exception):
            await ws.close()
    return ws


async def _publisher_socket(request: web.Request) -> web.StreamResponse:
    web = require("aiohttp.web")

    hub = _hub(request.app)
    name = request.match_info["name"]
    if hub.relay is not None:  # another process owns the live items
        return await live_relay.pipe(request, hub.relay, _unknown(name))
    ws = web.WebSocketResponse(max_msg_size=64 * 1024, compress=False)
    await ws.prepare(request)
    hub.sockets.add(ws)
    item = None
    try:
        first = await ws.receive(timeout=30.0)
        if first.type != web.WSMsgType.TEXT:
            raise LiveError('the first message is JSON: {"fps": F}')
        try:
            hello = json.loads(first.data)
        except ValueError:
            raise LiveError('the first message is JSON: {"fps": F}') from None
        if not isinstance(hello, dict) or "fps" not in hello:
            raise LiveError('the first message is JSON: {"fps": F}')
        if hello.get("name", name) != name:
            raise LiveError(f"the message names {str(hello['name'])[:64]!r}, the URL {name!r}")
        item = hub.open(name, hello["fps"], hello.get("segment_frames",
                                                      DEFAULT_SEGMENT_FRAMES),
                        hello.get("fap_quant", 1))
        await hub.warm_up()
        await ws.send_str(json.dumps({"type": "ready", "name": name,
                                      "segment_frames": item.segment_frames}))
        async for msg in ws:
            if msg.type == web.WSMsgType.BINARY:
                number, values, mask, vis, ex = frame_from_bytes(msg.data)
                item.push(values, mask, number, vis, ex)
            elif msg.type == web.WSMsgType.TEXT:
                if json.loads(msg.data).get("type") == "end":
                    break
    except (LiveError, ValueError, TimeoutError, AttributeError) as exc:
        if not ws.closed:
            text = _error_text(exc) if isinstance(exc, FacecastError) else \
                "a malformed message"
            with contextlib.suppress(Exception):
                await ws.send_str(json.dumps({"type": "error", "error": text}))
    finally:
        if item is not None:
            item.end()
        hub.sockets.discard(ws)
        with contextlib.suppress(Exception):
            await ws.close()
    return ws


#: The live routes, as ``GET /`` lists them.
ROUTES = [
    {"method": "GET", "path": "/live/{name}", "query": ["context"], "required": ["context"],
     "answers": "a WebSocket (docs/live.md): decision, segment and end messages as text JSON, "
                "each segment a complete scalable FBA stream as a binary message; the client "
                'may send {"context": PROFILE} or {"ued": XML} at any time'},
    {"method": "GET", "path": "/live/{name}/publish",
     "answers": 'a WebSocket (docs/live.md): first {"fps": F} as text JSON, then one binary '
                'message per frame; {"type": "end"} or a close ends the item'},
]


async def _with_live_items(request: web.Request, handler) -> web.StreamResponse:
    """GET /items lists the live items too, with ``"live": true``; GET / the live routes."""
    response = await handler(request)
    if request.path not in ("/", "/items") or request.method != "GET" or \
            response.status != 200:
        return response
    web = require("aiohttp.web")

    answer = json.loads(response.body)
    if request.path == "/":
        answer["routes"] = answer.get("routes", []) + ROUTES
        return web.json_response(answer)
    hub = _hub(request.app)
    if hub.relay is not None:
        live = await live_relay.remote_listing(hub.relay)
    else:
        live = [item.listing() for item in hub.items.values() if not item.ended]
    if not live:
        return response
    return web.json_response(answer + live)


def install(app: web.Application, lock, valid_name: Callable[[str], bool],
            attach_pool: Callable) -> None:
    """Add the live hub, its routes and its listing to a server application (make_app passes
    its engine lock, its item name rule and its pool helper: the server imports this room's
    module, not the other way round)."""
    web = require("aiohttp.web")

    hub = _Hub(lock, valid_name)
    app[_hub_key()] = hub
    attach_pool(app, hub, 2, "facecast-live")
    app.middlewares.append(web.middleware(_with_live_items))
    app.router.add_get("/live/{name}", _subscriber_socket)
    app.router.add_get("/live/{name}/publish", _publisher_socket)

    async def shutdown(_app: web.Application) -> None:
        for item in list(hub.items.values()):
            item.end()
        for ws in list(hub.sockets):
            with contextlib.suppress(Exception):
                await ws.close(code=1001, message=b"server shutdown")

    app.on_shutdown.append(shutdown)
