"""The ``facecast play`` command (its parser and work still live in facecast.player.window)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``play`` subcommand (it sets its own ``func``)."""
    from facecast.player.window import add_play_parser

    add_play_parser(sub)
