"""Live items in the adaptation server: one publisher, many subscribers, each adapted.

(Interface first; the hub is filled in by the next commits. See docs/live.md.)
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from facecast.errors import FacecastError

if TYPE_CHECKING:
    from aiohttp import web

__all__ = ["DEFAULT_SEGMENT_FRAMES", "LiveError", "LiveSegment", "UnknownLiveItem", "install",
           "live_items", "subscribe"]

#: Frames per live segment (2 frames = 80 ms of buffering at 25 fps; docs/live.md).
DEFAULT_SEGMENT_FRAMES = 2


class LiveError(FacecastError):
    """A live item that cannot be published or subscribed to as asked."""


class UnknownLiveItem(LiveError):
    """No live item of that name is publishing."""


@dataclass(frozen=True)
class LiveSegment:
    """One segment of a live item as a subscriber receives it: ``data`` is a complete scalable
    FBA stream of the segment alone, adapted to ``decision``."""

    index: int
    first_frame: int
    frames: int
    fps: float
    decision: dict = field(default_factory=dict)
    data: bytes = b""


def install(app: web.Application) -> None:
    """Add the live hub, its routes and its listing to a server application (make_app)."""
    raise NotImplementedError


async def subscribe(app: web.Application, name: str, context: str | bytes
                    ) -> AsyncIterator[LiveSegment]:
    """The segments of a live item adapted to a context (a profile name or UED bytes), from
    the next segment on, until the source ends; UnknownLiveItem for an unknown item."""
    raise UnknownLiveItem(f"no live item called {name!r}")
    yield  # pragma: no cover


def live_items(app: web.Application) -> list[str]:
    """The names of the live items publishing now."""
    return []
