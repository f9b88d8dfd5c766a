"""Clients of the server's live items: ``iter_live`` (a subscriber) and ``Publisher``.

(Interface first; filled in by the next commits. See docs/live.md.)
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from facecast.adaptation.live import LiveSegment

__all__ = ["Publisher", "iter_live"]


def iter_live(url: str, context: str | bytes, timeout: float = 30.0) -> Iterator[LiveSegment]:
    """The segments of a live item (``http://HOST:PORT/live/NAME`` or ``.../items/NAME``)
    adapted to a context (a profile name or UED bytes), until the source ends."""
    raise NotImplementedError
    yield  # pragma: no cover


class Publisher:
    """A live source pushing frames to ``http://HOST:PORT/live/NAME`` at ``fps``."""

    def __init__(self, url: str, fps: float, *, timeout: float = 30.0) -> None:
        self.url = url
        self.fps = float(fps)
        self.timeout = timeout

    def send(self, values: np.ndarray, mask: np.ndarray) -> None:
        """Push one frame: 68 FAP values (FAPU) where ``mask`` (68 flags) is set."""
        raise NotImplementedError

    def close(self) -> None:
        """End the item: every subscriber gets its end."""
