"""The ``facecast face2d`` command (its parser and work still live in facecast.player.face2d)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``face2d`` subcommand (it sets its own ``func``)."""
    from facecast.player.face2d import add_face2d_parser

    add_face2d_parser(sub)
