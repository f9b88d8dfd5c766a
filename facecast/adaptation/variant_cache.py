"""The adaptation server's variant cache on disk: content-addressed, shared by any number of
processes (and machines), bounded in size (least recently used out), verified on every read.

Keys
    ``variant_key`` is a SHA-256 over the format version (``FORMAT``), the facecast version,
    the item's content digest (a SHA-256 of its files' SHA-256s, so two machines holding the
    same files compute the same key), the context (a device profile's name and the digest of
    its UED, or the digest of a posted UED), the loa= and fps= overrides. ``entry_key`` adds
    the kind of answer (``stream``, ``gbsd``, ``face``): one entry is one answer.

Layout
    ``DIR/ab/cdef...`` for the entry whose key is ``abcdef...`` (64 hex digits: 2 for the
    folder, 62 for the file). An entry is ``MAGIC``, a 4-byte big-endian header length, a
    UTF-8 JSON header ``{"key", "headers", "size", "sha256"}`` (the answer's headers, such as
    ``X-Facecast-Decision``) and the body. Writers write a hidden temporary file beside the
    entry and rename it over it (facecast.fileio.write_bytes_atomic), so a reader opens either
    no file or a whole one; two writers of one key write the same bytes. A reader checks the
    magic, the key, the length and the body's SHA-256: anything else (a truncated, torn or
    foreign file) is a miss, and the file is removed.

Eviction
    Every hit sets the entry's modification time to now (at most once a second), so the time
    is the last use, kept by the cache itself (access times are unreliable: noatime,
    relatime). After writes, ``evict`` scans the folders and, when the entries hold more than
    ``max_bytes``, removes the least recently used until they hold at most ``LOW_WATER`` of
    it. Passes in one process are coalesced (a pass asked for while one runs makes that one
    run again); passes in several processes may overlap: a file another evictor removed is
    skipped, and a reader that has a file open keeps reading it whole (POSIX unlink). The one
    cost of overlapping evictors is evicting a little more than needed. Once writes stop, the
    last writer's pass sees every entry, so the bound holds; while they go on, it may be
    exceeded by what is written during a pass.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import logging
import os
import stat
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import facecast
from facecast.errors import FacecastError, OutputError
from facecast.fileio import write_bytes_atomic

__all__ = ["FORMAT", "LOW_WATER", "MAGIC", "CacheCounters", "CachedAnswer", "VariantCache",
           "decode_entry", "encode_entry", "entry_key", "variant_key"]

log = logging.getLogger("facecast.server")

#: Changes whenever a cached answer for the same key would differ.
FORMAT = 1
#: The first bytes of every entry.
MAGIC = b"FCVC1\n"
#: An eviction pass brings the entries down to this fraction of the bound.
LOW_WATER = 0.9
_HEADER_LEN = 4
_MAX_HEADER = 64 * 1024
_TOUCH_EVERY_NS = 1_000_000_000
_STALE_TEMP_S = 3600.0
_HEX = frozenset("0123456789abcdef")


def variant_key(content: str, context: str, loa: str, fps: float | str | None) -> str:
    """The key (64 hex digits) of a variant: item content, context, loa and fps."""
    fields = ["facecast-variant", FORMAT, facecast.__version__, content, context, loa,
              fps if isinstance(fps, str | None) else repr(float(fps))]
    return hashlib.sha256(json.dumps(fields).encode()).hexdigest()


def entry_key(variant: str, kind: str) -> str:
    """The key (64 hex digits) of one answer (``stream``, ``gbsd``, ``face``) of a variant."""
    return hashlib.sha256(f"{variant}/{kind}".encode()).hexdigest()


@dataclass(frozen=True)
class CachedAnswer:
    """An answer as the cache holds it: its body and its headers."""

    body: bytes
    headers: dict[str, str]


@dataclass
class CacheCounters:
    """What a VariantCache did in this process."""

    hits: int = 0
    misses: int = 0
    writes: int = 0
    corrupt: int = 0
    evicted: int = 0
    passes: int = 0
    failures: int = 0


def _is_key(name: str) -> bool:
    return len(name) == 64 and set(name) <= _HEX


def encode_entry(key: str, body: bytes, headers: dict[str, str]) -> bytes:
    """An entry's bytes: magic, header length, JSON header, body."""
    header = json.dumps({"key": key, "headers": headers, "size": len(body),
                         "sha256": hashlib.sha256(body).hexdigest()},
                        separators=(",", ":"), sort_keys=True).encode()
    return MAGIC + len(header).to_bytes(_HEADER_LEN, "big") + header + body


def decode_entry(key: str, data: bytes) -> CachedAnswer | None:
    """The answer an entry holds, or None when it is not a whole, sound entry of ``key``."""
    start = len(MAGIC) + _HEADER_LEN
    if len(data) < start or not data.startswith(MAGIC):
        return None
    length = int.from_bytes(data[len(MAGIC):start], "big")
    if length > _MAX_HEADER or len(data) < start + length:
        return None
    try:
        header = json.loads(data[start:start + length])
    except (UnicodeDecodeError, ValueError):
        return None
    if not isinstance(header, dict):
        return None
    body = data[start + length:]
    headers = header.get("headers")
    if (header.get("key") != key or header.get("size") != len(body)
            or not isinstance(headers, dict)
            or not all(isinstance(k, str) and isinstance(v, str) for k, v in headers.items())
            or header.get("sha256") != hashlib.sha256(body).hexdigest()):
        return None
    return CachedAnswer(body, headers)


class VariantCache:
    """Answers on disk under ``directory``, at most ``max_bytes`` of them once writes stop."""

    def __init__(self, directory: str | os.PathLike, max_bytes: int) -> None:
        if not (isinstance(max_bytes, int) and max_bytes > 0):
            raise FacecastError(f"the cache size must be a positive number of bytes, not "
                                f"{max_bytes!r}")
        self.directory = Path(directory)
        self.max_bytes = max_bytes
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self.directory = self.directory.resolve(strict=True)
        except OSError as exc:
            raise FacecastError(f"{directory}: cannot use as the cache folder "
                                f"({exc.strerror or exc})") from None
        if not self.directory.is_dir():
            raise FacecastError(f"{directory}: the cache folder must be a folder")
        if not os.access(self.directory, os.W_OK | os.X_OK):
            raise FacecastError(f"{directory}: the cache folder is not writable")
        self.counters = CacheCounters()
        self._lock = threading.Lock()
        self._evicting = False
        self._again = False

    def path(self, key: str) -> Path:
        """Where the entry of a key lives."""
        return self.directory / key[:2] / key[2:]

    # -- reading
    def get(self, key: str) -> CachedAnswer | None:
        """The answer under ``key``, or None (absent, or unsound: then it is removed)."""
        path = self.path(key)
        flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(path, flags)
        except OSError as exc:
            if exc.errno not in (errno.ENOENT, errno.ELOOP, errno.ENOTDIR):
                log.warning("variant cache: cannot read %s (%s)", path, exc.strerror or exc)
            self.counters.misses += 1
            return None
        try:
            with os.fdopen(fd, "rb") as handle:
                st = os.fstat(handle.fileno())
                data = handle.read() if stat.S_ISREG(st.st_mode) else b""
        except OSError as exc:  # (ESTALE: removed by another machine's evictor meanwhile)
            log.info("variant cache: cannot read %s (%s)", path.name, exc.strerror or exc)
            self.counters.misses += 1
            return None
        found = decode_entry(key, data)
        if found is None:
            self.counters.corrupt += 1
            self.counters.misses += 1
            self._discard(path, st)
            return None
        self.counters.hits += 1
        now = time.time_ns()
        if now - st.st_mtime_ns > _TOUCH_EVERY_NS:
            with contextlib.suppress(OSError):  # evicted meanwhile: nothing to touch
                os.utime(path, ns=(now, now))
        return found

    def _discard(self, path: Path, seen: os.stat_result) -> None:
        """Remove an unsound entry, if the file there is still the one that was read."""
        with contextlib.suppress(OSError):
            now = os.stat(path, follow_symlinks=False)
            if (now.st_ino, now.st_dev) == (seen.st_ino, seen.st_dev):
                os.unlink(path)
                log.warning("variant cache: removed an unsound entry %s", path.name)

    # -- writing
    def put(self, key: str, body: bytes, headers: dict[str, str]) -> bool:
        """Store an answer under ``key`` (atomically); False when it cannot be stored."""
        data = encode_entry(key, body, headers)
        if len(data) > self.max_bytes:
            return False
        try:
            write_bytes_atomic(self.path(key), data)
        except (OutputError, OSError) as exc:
            self.counters.failures += 1
            log.warning("variant cache: cannot write %s (%s)", key, exc)
            return False
        self.counters.writes += 1
        return True

    # -- the bound
    def usage(self) -> tuple[int, int]:
        """(entries, bytes) on disk now."""
        entries = self._scan()[0]
        return len(entries), sum(size for _, size, _ in entries)

    def _scan(self) -> tuple[list[tuple[int, int, Path]], list[Path]]:
        """The entries (last use, size, path) and the stale temporary files."""
        entries: list[tuple[int, int, Path]] = []
        stale: list[Path] = []
        old = time.time() - _STALE_TEMP_S
        try:
            folders = [e for e in os.scandir(self.directory)
                       if len(e.name) == 2 and set(e.name) <= _HEX
                       and e.is_dir(follow_symlinks=False)]
        except OSError as exc:
            log.warning("variant cache: cannot list %s (%s)", self.directory,
                        exc.strerror or exc)
            return entries, stale
        for folder in folders:
            try:
                found = list(os.scandir(folder.path))
            except OSError:
                continue  # removed meanwhile
            for entry in found:
                try:
                    st = entry.stat(follow_symlinks=False)
                except OSError:
                    continue  # evicted or replaced meanwhile
                if not stat.S_ISREG(st.st_mode):
                    continue
                if entry.name.startswith("."):
                    if entry.name.endswith(".tmp") and st.st_mtime < old:
                        stale.append(Path(entry.path))
                elif _is_key(folder.name + entry.name):
                    entries.append((st.st_mtime_ns, st.st_size, Path(entry.path)))
        return entries, stale

    def evict(self) -> None:
        """Bring the entries within the bound, least recently used out (coalesced)."""
        with self._lock:
            if self._evicting:
                self._again = True
                return
            self._evicting = True
        try:
            while True:
                with self._lock:
                    self._again = False
                self._evict_once()
                with self._lock:
                    if not self._again:
                        self._evicting = False
                        return
        except BaseException:
            with self._lock:
                self._evicting = False
            raise

    def _evict_once(self) -> None:
        entries, stale = self._scan()
        self.counters.passes += 1
        for path in stale:
            with contextlib.suppress(OSError):
                os.unlink(path)
        total = sum(size for _, size, _ in entries)
        if total <= self.max_bytes:
            return
        goal = int(self.max_bytes * LOW_WATER)
        entries.sort(key=lambda e: e[0])
        for _mtime, size, path in entries:
            if total <= goal:
                break
            try:
                os.unlink(path)
                self.counters.evicted += 1
            except FileNotFoundError:
                pass  # another evictor took it
            except OSError as exc:
                log.warning("variant cache: cannot evict %s (%s)", path.name,
                            exc.strerror or exc)
                continue
            total -= size
