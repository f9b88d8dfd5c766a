"""Batch throughput on Dask: files per second with 1 and 2 local worker processes, the Dask
path's per-task overhead against a plain loop calling the same task function, and a
projection of 100,000 clips x 5 profiles on a 32-worker cluster from the measured costs.

    python benchmarks/bench_batch.py [--clips 24] [--frames 250] [--profiles pc,...]

Prints its figures and the machine's load (uptime) beside them; run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from facecast.batch.catalogue import scan
from facecast.batch.plan import Options, build_plan
from facecast.batch.runner import run_batch
from facecast.batch.tasks import execute
from facecast.codec.fap_text import write_fap
from facecast.model.fap_sequence import FapSequence

PROJECT_CLIPS, PROJECT_PROFILES, PROJECT_WORKERS = 100_000, 5, 32


def clip(frames: int, seed: int) -> FapSequence:
    """Every FAP in smooth motion (as a capture gives), 25 fps."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None]
    values = np.round(rng.uniform(20, 400, 68) * np.sin(t * rng.uniform(0.03, 0.4, 68)
                                                         + rng.uniform(0, 6, 68)))
    values[:, :2] = 0
    mask = np.ones((frames, 68), dtype=bool)
    mask[:, :2] = False
    return FapSequence(values, mask, 25.0, f"clip{seed}")


def load() -> str:
    """The load averages (1, 5, 15 min), as uptime prints them."""
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def warm(tasks, folder: str) -> None:
    """Run one clip's tasks in this process (imports, numba's cache), outside the timing."""
    for task in tasks:
        execute(task, folder + f"/{os.getpid()}")


def _runs(times: list[float]) -> str:
    return ", ".join(f"{t:.2f}" for t in times) + " s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=24)
    parser.add_argument("--frames", type=int, default=250)
    parser.add_argument("--profiles", default="pc,phone-svg")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each configuration; "
                        "the best counts (the machine is shared: the best run is the one "
                        "least disturbed by others)")
    args = parser.parse_args()
    profiles = tuple(args.profiles.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "catalogue"
        (root / "clips").mkdir(parents=True)
        for k in range(args.clips):
            write_fap(clip(args.frames, k), root / "clips" / f"clip{k:04d}.fap")
        tasks = build_plan(scan(root), Options(profiles=profiles))
        per_clip = len(tasks) / args.clips
        print(f"catalogue: {args.clips} clips x {args.frames} frames, profiles "
              f"{','.join(profiles)}: {len(tasks)} tasks; load {load()}")

        # warm this process (imports, numba's cache) on one clip, then the plain loop
        warm(tasks[: int(per_clip)], str(Path(tmp) / "warm"))
        by_step: dict[str, list[float]] = defaultdict(list)
        loops = []
        for run in range(args.repeat):
            start = time.perf_counter()
            for task in tasks:
                t0 = time.perf_counter()
                rows = execute(task, str(Path(tmp) / f"loop{run}"))
                by_step[task.step].append(time.perf_counter() - t0)
                assert rows[0]["status"] == "ok", rows[0]["error"]
            loops.append(time.perf_counter() - start)
        loop = min(loops)
        per_task = loop / len(tasks)
        print(f"plain loop (1 process, warm): {loop:.2f} s, {args.clips / loop:.2f} files/s, "
              f"{per_task * 1000:.1f} ms per task (best of {_runs(loops)})")
        for step, times in by_step.items():
            print(f"  {step:16s} {statistics.mean(times) * 1000:8.1f} ms mean "
                  f"({len(times)} tasks)")

        # Dask: a local cluster per worker count, started and warmed (every worker runs one
        # clip's tasks) before the clock starts; the start is timed on its own
        from distributed import Client, LocalCluster

        figures = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                client.run(warm, tasks[: int(per_clip)], str(Path(tmp) / "warm"))
                startup = time.perf_counter() - t0
                walls = []
                for run in range(args.repeat):
                    t0 = time.perf_counter()
                    summary = run_batch(tasks, Path(tmp) / f"dask{workers}-{run}",
                                        client=client)
                    walls.append(time.perf_counter() - t0)
                    assert summary.failed == 0 and summary.ok == len(tasks)
            wall = min(walls)
            figures[workers] = wall
            print(f"dask, {workers} worker process{'es' if workers > 1 else ''}: {wall:.2f} s "
                  f"({args.clips / wall:.2f} files/s; best of {_runs(walls)}; starting and "
                  f"warming the cluster took {startup:.2f} s more); load {load()}")
        wall1, wall2 = figures[1], figures[2]
        overhead = max(0.0, wall1 - loop) / len(tasks)
        speedup = wall1 / wall2
        print(f"speed-up with 2 workers: {speedup:.2f}x (target >= 1.7x on 2 quiet cores)")
        print(f"Dask per-task overhead (1 worker against the plain loop): "
              f"{overhead * 1000:.1f} ms per task ({(wall1 - loop) / loop:+.0%})")

        # projection: 100,000 clips x 5 profiles on 32 workers
        encode = sum(statistics.mean(by_step[s]) for s in ("encode-plain", "encode-scalable"))
        adapt = statistics.mean(by_step["adapt"])
        n_tasks = PROJECT_CLIPS * (2 + PROJECT_PROFILES)
        work = PROJECT_CLIPS * (encode + PROJECT_PROFILES * adapt) + n_tasks * overhead
        efficiency = min(1.0, speedup / 2)
        hours = work / (PROJECT_WORKERS * efficiency) / 3600
        scheduler = n_tasks * 1e-3 / 3600  # ~1 ms of the scheduler per task (Dask's figure)
        print(f"projection: {PROJECT_CLIPS:,} clips x {PROJECT_PROFILES} profiles = "
              f"{n_tasks:,} tasks on {PROJECT_WORKERS} workers: {work / 3600:.1f} CPU-hours, "
              f"{hours:.2f} h wall (at the {efficiency:.0%} parallel efficiency measured with "
              f"2 workers); the scheduler's own ~1 ms per task is {scheduler:.2f} h, below "
              "that, so it does not bind")
        print("  assumptions: clips of this length; one core per worker as fast as this "
              "machine's; the shared file system keeps up (about "
              f"{PROJECT_CLIPS * 40e3 / max(1.0, hours * 3600) / 1e3:.0f} kB/s of outputs); "
              "no faces or previews (a face's lod and the previews add their own per-task "
              "costs); each worker's first task (imports, numba's cache) not counted")


if __name__ == "__main__":
    main()
