"""Numba's ``njit`` with a cache that works for every user.

Numba caches compiled kernels beside the package (``__pycache__``) or in the user's home
(``~/.cache``). A service account that can write neither (a typical user running ``facecast
serve``) gets "cannot cache function ...: no locator available" from every ``cache=True``
kernel at import. :func:`njit` then caches in a folder of the temporary directory that only
this user owns (``facecast-numba-UID``, mode 0700; numba's cache holds pickled code, so a folder
another user could write is never used), or compiles uncached when there is none.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable
from typing import Any

import numba
from numba.core import config

__all__ = ["cache_folder", "njit"]


def cache_folder() -> str | None:
    """This user's private fallback cache folder (made if missing), or None if none is safe."""
    uid = os.getuid() if hasattr(os, "getuid") else None
    name = f"facecast-numba-{uid if uid is not None else 'user'}"
    folder = os.path.join(tempfile.gettempdir(), name)
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        info = os.stat(folder, follow_symlinks=False)
    except OSError:
        return None
    if not stat.S_ISDIR(info.st_mode) or info.st_mode & 0o022:
        return None  # a link, a file, or a folder others may write: never trust its code
    if uid is not None and info.st_uid != uid:
        return None
    return folder if os.access(folder, os.W_OK | os.X_OK) else None


def _no_locator(exc: RuntimeError) -> bool:
    return "no locator available" in str(exc)


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``, falling back to a private cache folder, then to no cache, when numba
    finds nowhere to cache."""
    if args and callable(args[0]) and len(args) == 1 and not options:
        return njit()(args[0])

    def decorate(fn: Callable) -> Any:
        try:
            return numba.njit(*args, **options)(fn)
        except RuntimeError as exc:
            if not options.get("cache") or not _no_locator(exc):
                raise
        if not config.CACHE_DIR:
            folder = cache_folder()
            if folder is not None:
                config.CACHE_DIR = folder  # numba reads it when it locates each cache
                try:
                    return numba.njit(*args, **options)(fn)
                except RuntimeError as exc:
                    if not _no_locator(exc):
                        raise
        return numba.njit(*args, **{**options, "cache": False})(fn)

    return decorate
