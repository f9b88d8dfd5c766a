"""The ``facecast render`` command (its parser and work still live in facecast.player.video)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand (it sets its own ``func``)."""
    from facecast.player.video import add_render_parser

    add_render_parser(sub)
