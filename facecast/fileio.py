"""Atomic file output: write to a temporary file beside the target, then rename over it."""

from __future__ import annotations

import contextlib
import glob
import os
import re
import socket
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO

from facecast.errors import OutputError


def _new_file_mode(target: Path) -> int:
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        mask = os.umask(0o022)
        os.umask(mask)
        return 0o666 & ~mask


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def temp_prefix(target: Path) -> str:
    """The name a temporary file for ``target`` starts with: hidden, naming this host and
    process so that a later writer can tell a dead writer's leftovers."""
    return f".{target.name}.{_host()}-{os.getpid()}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, another user's
        return True
    return True


def sweep_leftovers(target: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that writers of ``target`` on this host left when they were
    killed (their process is gone); returns what was removed."""
    target = Path(target)
    pattern = re.compile(rf"\.{re.escape(target.name)}\.{re.escape(_host())}-(\d+)\..*\.tmp")
    removed = []
    for name in glob.glob(glob.escape(str(target.parent / f".{target.name}.")) + "*.tmp"):
        found = pattern.fullmatch(Path(name).name)
        if found and not _alive(int(found.group(1))):
            with contextlib.suppress(OSError):
                os.unlink(name)
                removed.append(Path(name))
    return removed


def _mkstemp(target: Path) -> tuple[int, str]:
    sweep_leftovers(target)
    return tempfile.mkstemp(prefix=temp_prefix(target), suffix=".tmp", dir=target.parent)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, mode: str = "w", encoding: str | None = "utf-8",
                  newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` only if the block finishes without error."""
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = _mkstemp(target)
    except OSError as exc:
        raise OutputError(f"cannot write here: {exc.strerror or exc}", target) from None
    binary = "b" in mode
    try:
        with os.fdopen(fd, mode, encoding=None if binary else encoding,
                       newline=None if binary else newline) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _new_file_mode(target))
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write bytes to ``path`` atomically."""
    with atomic_output(path, "wb") as handle:
        handle.write(data)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write text (UTF-8, line ends as given) to ``path`` atomically."""
    with atomic_output(path, "w", newline="") as handle:
        handle.write(text)


def write_all_atomic(outputs: Mapping[str | os.PathLike, bytes | str]) -> None:
    """Write several files all or none: each to a temporary file beside it, renamed into
    place only when every one was written (text is written as UTF-8)."""
    staged: list[tuple[str, Path]] = []
    try:
        for name, data in outputs.items():
            target = Path(name)
            payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = _mkstemp(target)
            except OSError as exc:
                raise OutputError(f"cannot write here: {exc.strerror or exc}", target) from None
            staged.append((tmp, target))
            try:
                with os.fdopen(fd, "wb") as handle:
                    handle.write(payload)
                    handle.flush()
                    os.fsync(handle.fileno())
                os.chmod(tmp, _new_file_mode(target))
            except OSError as exc:
                raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
    except BaseException:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise
    for k, (tmp, target) in enumerate(staged):
        try:
            os.replace(tmp, target)
        except OSError as exc:
            for rest, _ in staged[k:]:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(rest)
            raise OutputError(f"cannot write: {exc.strerror or exc}", target) from None
