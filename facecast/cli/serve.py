"""The ``facecast serve`` command (its parser and work still live in facecast.adaptation.server)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``serve`` subcommand (it sets its own ``func``)."""
    from facecast.adaptation.server import add_serve_parser

    add_serve_parser(sub)
