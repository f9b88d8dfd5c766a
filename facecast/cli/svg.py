"""The ``facecast svg`` command (its parser and work still live in facecast.player.svg)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``svg`` subcommand (it sets its own ``func``)."""
    from facecast.player.svg import add_svg_parser

    add_svg_parser(sub)
