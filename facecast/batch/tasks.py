"""One task of a batch, run on a worker: read its inputs, hash them, run its step, write its
outputs atomically (all or none) and return its manifest rows; an error fails this task
alone, with one line naming the file and place."""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Sequence
from pathlib import Path

from facecast.batch.manifest import file_sha256, options_text
from facecast.batch.plan import Task
from facecast.batch.steps import STEPS, StepInput
from facecast.codec.formats import Source
from facecast.errors import FacecastError

__all__ = ["error_line", "execute", "failed_rows", "task_hashes"]


def error_line(exc: BaseException) -> str:
    """An exception as the one line the manifest keeps (its first line)."""
    if isinstance(exc, FacecastError):
        text = str(exc)
    elif isinstance(exc, OSError):
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        text = f"{where}{exc.strerror or exc}"
    else:
        text = f"{type(exc).__name__}: {exc}"
    lines = text.strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _rows(task: Task, status: str, *, sha: Sequence[str | None],
          sizes: Sequence[int | None], decision: dict | None, seconds: float,
          error: str | None) -> list[dict]:
    sha = list(sha) + [None] * (2 - len(sha))
    return [{"task": task.key, "step": task.step, "profile": task.profile,
             "input": task.source, "input_sha256": sha[0], "face": task.face_source,
             "face_sha256": sha[1] if task.face_source else None,
             "options": options_text(task.params), "output": out, "bytes": size,
             "decision": decision, "seconds": round(seconds, 4), "status": status,
             "error": error} for out, size in zip(task.outputs, sizes, strict=True)]


def failed_rows(task: Task, error: str, sha: Sequence[str | None] = (),
                seconds: float = 0.0) -> list[dict]:
    """The rows of a task that failed (or could not run): every output, with the error."""
    return _rows(task, "failed", sha=sha, sizes=[None] * len(task.outputs), decision=None,
                 seconds=seconds, error=error)


def task_hashes(task: Task, file_hashes: dict[str, str] | None = None) -> list[str]:
    """The SHA-256 of each input file of a task (the animation or face, then its face),
    reading them (``file_hashes`` caches each file's)."""
    cache = {} if file_hashes is None else file_hashes
    for path in task.inputs:
        if path not in cache:
            cache[path] = file_sha256(path)
    return [cache[path] for path in task.inputs]


def execute(task: Task, out_dir: str, *deps: list[dict]) -> list[dict]:
    """Run one task; its rows for the manifest (status ok, or failed with the error)."""
    start = time.perf_counter()
    failed = next((row for rows in deps for row in rows if row["status"] == "failed"), None)
    if failed is not None:
        return failed_rows(task, f"not made: {failed['task']} failed ({failed['error']})")
    hashes: list[str] = []
    try:
        sources = []
        for path, shown in zip(task.inputs, (task.source, task.face_source or task.source),
                               strict=False):
            try:
                data = Path(path).read_bytes()
            except OSError as exc:
                raise FacecastError(f"{shown}: cannot read: {exc.strerror or exc}") from None
            hashes.append(hashlib.sha256(data).hexdigest())
            sources.append(Source(shown, Path(path), data))
        root = Path(out_dir)
        job = StepInput(sources, root, [root / r for r in task.reads],
                        [root / o for o in task.outputs], task.profile, dict(task.params))
        made = STEPS[task.step](job)
        if made.files:
            from facecast.fileio import write_all_atomic

            write_all_atomic(made.files)
        sizes = [os.path.getsize(p) for p in job.outputs]
    except Exception as exc:  # a bad input fails its own task only
        return failed_rows(task, error_line(exc), hashes, time.perf_counter() - start)
    return _rows(task, "ok", sha=hashes, sizes=sizes, decision=made.decision,
                 seconds=time.perf_counter() - start, error=None)
