"""The driver of a batch on Dask distributed: skip what an earlier run made, submit the rest as
futures (each after the tasks it needs, a bounded number in flight), record each task's rows
as it completes, and on Ctrl-C cancel what is left and leave a consistent manifest."""

from __future__ import annotations

import contextlib
import glob
import logging
import os
import uuid
from collections import deque
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from facecast.batch.manifest import Manifest, options_text
from facecast.batch.plan import Task
from facecast.batch.tasks import error_line, execute, failed_rows, task_hashes
from facecast.extras import MissingExtraError
from facecast.fileio import sweep_leftovers

__all__ = ["BatchSummary", "connect", "run_batch", "skipped_rows"]

#: Tasks in flight per worker thread: enough that no worker waits for the driver.
IN_FLIGHT_PER_THREAD = 32


@dataclass
class BatchSummary:
    """What a run did: tasks made, failed and skipped, and whether Ctrl-C stopped it."""

    ok: int = 0
    failed: int = 0
    skipped: int = 0
    interrupted: bool = False
    failures: list[str] = field(default_factory=list)   # the first row's error per task

    @property
    def exit_status(self) -> int:
        """0 when every task is done, 1 when one failed, 130 after Ctrl-C."""
        return 130 if self.interrupted else (1 if self.failed else 0)


def _distributed():
    try:
        import distributed
    except ImportError:
        raise MissingExtraError("dask.distributed, which catalogue batches need, is not "
                                'installed: pip install "facecast[batch]"') from None
    return distributed


def connect(stack: ExitStack, workers: int = 1, scheduler: str | None = None):
    """A Dask client: of the cluster at ``scheduler``, else of a local cluster of
    ``workers`` processes with one thread each (both closed when ``stack`` closes)."""
    distributed = _distributed()
    if scheduler is not None:
        return stack.enter_context(distributed.Client(scheduler, timeout="20s"))
    cluster = stack.enter_context(distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.ERROR))
    return stack.enter_context(distributed.Client(cluster))


def skipped_rows(task: Task, manifest: Manifest, out_dir: Path,
                 hashes: dict[str, str]) -> list[dict] | None:
    """The rows of a task an earlier run made (recorded ok, the SHA-256 of its input and face
    and its options unchanged, each output there with its recorded size) marked skipped;
    None when it must run."""
    recorded = [manifest.recorded(task.key, out) for out in task.outputs]
    if any(r is None or r.get("status") not in ("ok", "skipped") for r in recorded):
        return None
    for row in recorded:
        try:
            if os.path.getsize(out_dir / row["output"]) != row["bytes"]:
                return None
        except OSError:
            return None
    try:
        sha = task_hashes(task, hashes) + [None]
    except OSError:
        return None
    options = options_text(task.params)
    if any(r.get("input_sha256") != sha[0] or r.get("options") != options
           or (task.face_source and r.get("face_sha256") != sha[1]) for r in recorded):
        return None
    return [{**r, "status": "skipped", "seconds": 0.0, "error": None} for r in recorded]


def run_batch(tasks: Sequence[Task], out_dir: str | os.PathLike, *, workers: int = 1,
              scheduler: str | None = None, client=None,
              on_done: Callable[[list[dict]], None] | None = None,
              on_start: Callable[[int, int], None] | None = None) -> BatchSummary:
    """Run the tasks (in dependency order) on Dask, skipping those an earlier run made: on
    ``client`` (a distributed.Client, left open), else on the cluster at ``scheduler``, else
    on a local cluster of ``workers`` processes; ``on_start(total, skipped)`` is called once
    planned, ``on_done(rows)`` per task."""
    out = Path(out_dir).absolute()
    out.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(out)
    summary = BatchSummary()
    hashes: dict[str, str] = {}
    status: dict[str, str] = {}
    pending: deque[Task] = deque()
    manifest.open()
    order = [(t.key, o) for t in tasks for o in t.outputs]

    def record(task: Task, rows: list[dict]) -> None:
        manifest.append(rows)
        bad = next((r for r in rows if r["status"] == "failed"), None)
        status[task.key] = "failed" if bad else "ok"
        if bad:
            summary.failed += 1
            summary.failures.append(f"{task.key}: {bad['error']}")
        elif rows and rows[0]["status"] == "skipped":
            summary.skipped += 1
        else:
            summary.ok += 1
        if on_done is not None:
            on_done(rows)

    try:
        for task in tasks:
            for name in task.outputs:
                sweep_leftovers(out / name)
                if task.step == "preview":
                    _sweep_video(out / name)
            rows = skipped_rows(task, manifest, out, hashes)
            if rows is None:
                pending.append(task)
            else:
                manifest.append(rows)
                status[task.key] = "ok"
                summary.skipped += 1
        if on_start is not None:
            on_start(len(tasks), summary.skipped)
        if pending:
            with ExitStack() as stack:
                if client is None:
                    client = connect(stack, workers, scheduler)
                _drive(client, pending, str(out), status, record)
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        manifest.close(order)
    return summary


def _sweep_video(target: Path) -> None:
    """Remove the temporary files a killed video writer left beside ``target``
    (``.NAME.XXXX.mp4``: they name no process, so this holds while one batch at a time
    writes the folder)."""
    for leftover in target.parent.glob(f".{glob.escape(target.name)}.*{target.suffix}"):
        with contextlib.suppress(OSError):
            leftover.unlink()


def _drive(client, pending: deque[Task], out: str, status: dict[str, str],
           record: Callable[[Task, list[dict]], None]) -> None:
    """Submit the pending tasks a window at a time and record each as it completes."""
    distributed = _distributed()
    threads = max(1, sum(client.nthreads().values()))
    window = IN_FLIGHT_PER_THREAD * threads
    token = uuid.uuid4().hex[:12]
    live: dict[str, object] = {}
    by_key: dict[str, Task] = {}
    completed = distributed.as_completed()

    def submit_more() -> None:
        while pending and len(live) < window:
            task = pending.popleft()
            failed = next((d for d in task.deps if status.get(d) == "failed"), None)
            if failed is not None:
                record(task, failed_rows(task, f"not made: {failed} failed"))
                continue
            deps = [live[d] for d in task.deps if d in live]
            future = client.submit(execute, task, out, *deps, key=f"{task.key} #{token}",
                                   pure=False)
            live[task.key] = future
            by_key[future.key] = task
            completed.add(future)

    try:
        submit_more()
        for future in completed:
            task = by_key.pop(future.key)
            try:
                rows = future.result()
            except Exception as exc:  # a worker lost, or a dependency's worker lost
                rows = failed_rows(task, f"the worker running it failed: {error_line(exc)}")
            live.pop(task.key, None)
            record(task, rows)
            submit_more()
    except BaseException:
        pending.clear()
        client.cancel(list(live.values()), force=True)
        raise
