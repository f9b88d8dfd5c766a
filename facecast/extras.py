"""Optional dependencies that serve one feature each, installed as pip extras."""

from __future__ import annotations

import importlib
from types import ModuleType

from facecast.errors import FacecastError

#: The extras of pyproject.toml, by the module each brings, and the feature it serves.
EXTRAS: dict[str, tuple[str, str]] = {
    "aiohttp": ("server", "the adaptation server and its client"),
    "gunicorn": ("server", "the server's worker processes (serve --workers)"),
    "pygame": ("window", "the window player and its keys"),
}


class MissingExtraError(FacecastError):
    """A feature whose optional dependency is not installed."""


def require(module: str) -> ModuleType:
    """Import an optional dependency, or say in one line which extra installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        if top not in EXTRAS or (exc.name and exc.name.split(".")[0] != top):
            raise
        extra, feature = EXTRAS[top]
        raise MissingExtraError(f"{top}, which {feature} need, is not installed: "
                                f'pip install "facecast[{extra}]"') from None
