"""The ``facecast fetch`` command (its parser and work still live in facecast.adaptation.client)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``fetch`` subcommand (it sets its own ``func``)."""
    from facecast.adaptation.client import add_fetch_parser

    add_fetch_parser(sub)
