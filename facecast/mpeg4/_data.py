"""Loading of the normative CSV tables shipped in facecast/mpeg4/data."""

from __future__ import annotations

import csv
from functools import cache
from importlib import resources


@cache
def rows(name: str) -> tuple[dict[str, str], ...]:
    """Rows of the packaged table ``data/<name>.csv`` as dictionaries (``#`` lines are comments)."""
    text = resources.files("facecast.mpeg4").joinpath("data", f"{name}.csv").read_text("utf-8")
    return tuple(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
