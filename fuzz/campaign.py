"""A long run toward a total number of executions, done in resumable chunks.

    python -m fuzz TARGET --total-runs 1000000 --campaign DIR [--chunk-seconds 600]

keeps the corpus in DIR/TARGET/corpus/, crashing inputs in DIR/TARGET/artifacts/, each chunk's
libFuzzer output in DIR/TARGET/logs/, and appends one entry per chunk to DIR/TARGET/ledger.json
(start and end time, executions, seconds, cov/ft at the end, peak RSS, findings). A rerun
resumes from the kept corpus until the ledger's executions reach the total. A chunk stopped by
SIGTERM or SIGINT is recorded too, with the executions libFuzzer had reported by then.
Several processes may run one target's campaign at once (libFuzzer's workers sharing one
corpus): each chunk takes its log's number and appends its entry under the folder's lock.
``python -m fuzz.report --campaign DIR`` prints the cumulative table.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from fuzz.support import SETUP_ENV

LEDGER = "ledger.json"


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def read_ledger(folder: Path) -> dict:
    """The ledger of one target's campaign folder (empty when there is none yet)."""
    path = folder / LEDGER
    if not path.exists():
        return {"target": folder.name, "chunks": [], "fixed": {}}
    ledger = json.loads(path.read_text())
    ledger.setdefault("fixed", {})
    return ledger


def write_ledger(folder: Path, ledger: dict) -> None:
    """Replace the ledger atomically (a kill mid-write leaves the old one)."""
    tmp = folder / f".{LEDGER}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(ledger, indent=1) + "\n")
    os.replace(tmp, folder / LEDGER)


@contextlib.contextmanager
def locked(folder: Path):
    """The target folder's lock, held by one campaign process at a time."""
    with open(folder / ".lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def next_log(folder: Path) -> tuple[int, Path]:
    """A new chunk's number and its log, created (the next free number in the folder)."""
    with locked(folder):
        taken = [int(m.group(1)) for f in os.listdir(folder / "logs")
                 if (m := re.fullmatch(r"chunk-(\d+)\.log", f))]
        number = max(taken, default=0) + 1
        log = folder / "logs" / f"chunk-{number:04d}.log"
        log.touch(exist_ok=False)
        return number, log


def append_chunk(folder: Path, entry: dict) -> dict:
    """Add a chunk's entry to the ledger as it is now (another process may have added one
    since this one read it); the ledger written."""
    with locked(folder):
        ledger = read_ledger(folder)
        ledger["chunks"].append(entry)
        write_ledger(folder, ledger)
        return ledger


def executions(ledger: dict) -> int:
    """The executions summed over the ledger's chunks."""
    return sum(c["executions"] or 0 for c in ledger["chunks"])


def open_findings(ledger: dict) -> list[str]:
    """The findings' artifacts not yet marked fixed (``python -m fuzz.report --fixed``)."""
    return [a for c in ledger["chunks"] for a in c["findings"] if a not in ledger["fixed"]]


def progress(text: str) -> tuple[int | None, int | None, int | None]:
    """The last executions, cov and ft of libFuzzer's progress lines (``#N ... cov: C ft: F``)."""
    lines = re.findall(r"^#(\d+)\s.*?cov: (\d+) ft: (\d+)", text, re.M)
    if not lines:
        return None, None, None
    n, cov, ft = lines[-1]
    return int(n), int(cov), int(ft)


def _children_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


class _Stop(Exception):
    pass


def run_campaign(name: str, args, child_args: list[str]) -> int:
    """Run chunks of ``name`` until the campaign's total is reached; 1 at a finding."""
    from fuzz.runner import generate_seeds, parse_log

    root = args.campaign.resolve()
    folder = root / name
    for sub in ("corpus", "artifacts", "logs"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    os.environ.setdefault(SETUP_ENV, str(root / "setup"))  # the shared inputs, made once
    seeds = root / "seeds"
    if not args.no_generated and not (seeds / name / ".done").exists():
        generate_seeds(seeds, [name])
        (seeds / name / ".done").write_text("")

    def stop(signum, frame):
        raise _Stop()
    signal.signal(signal.SIGTERM, stop)

    ran = 0
    while True:
        ledger = read_ledger(folder)
        done = executions(ledger)
        if done >= args.total_runs:
            print(f"{name}: {done:,} executions of {args.total_runs:,}: reached", flush=True)
            return 0 if not open_findings(ledger) else 1
        if args.max_chunks and ran >= args.max_chunks:
            return 0
        ran += 1
        runs = args.total_runs - done
        if args.chunk_runs > 0:
            runs = min(runs, args.chunk_runs)
        number, log = next_log(folder)
        before = set(os.listdir(folder / "artifacts"))
        cmd = [sys.executable, "-m", "fuzz", name, "--runs", str(runs), "--seconds",
               str(args.chunk_seconds), "--corpus", str(folder / "corpus"), "--artifacts",
               str(folder / "artifacts"), *child_args]
        if not args.no_generated:
            cmd += ["--no-generated", "--seeds", str(seeds / name)]
        start, clock = _now(), time.perf_counter()
        cpu = _children_cpu()
        stopped = False
        with open(log, "wb") as out:
            child = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
            try:
                code = child.wait()
            except (_Stop, KeyboardInterrupt):
                stopped = True
                child.terminate()
                try:
                    child.wait(30)
                except subprocess.TimeoutExpired:
                    child.kill()
                    child.wait()
                code = 0
        took = time.perf_counter() - clock
        cpu = _children_cpu() - cpu
        text = log.read_text(errors="replace")
        result = parse_log(name, text, took, code, log)
        n, cov, ft = progress(text)
        if stopped or result.executions is None:  # the final statistics, else the last line
            result.executions = max(result.executions or 0, n or 0)
            result.seconds = round(took, 1)
        findings = sorted(set(os.listdir(folder / "artifacts")) - before)
        if code != 0 and not findings:
            findings = [f"{log.name}: {result.status}"]
        entry = {"chunk": number, "start": start, "end": _now(),
                 "executions": result.executions, "seconds": result.seconds,
                 "wall_seconds": round(took, 1), "cpu_seconds": round(cpu, 1),
                 "cov": result.coverage or cov, "ft": result.features or ft,
                 "peak_rss_mb": result.peak_rss_mb,
                 "status": "stopped" if stopped else result.status, "findings": findings,
                 "log": str(log.relative_to(root))}
        ledger = append_chunk(folder, entry)
        total = executions(ledger)
        print(f"{name} chunk {number}: {entry['executions']:,} execs in {entry['seconds']} s "
              f"(cov {entry['cov']}, ft {entry['ft']}); {total:,} of {args.total_runs:,}; "
              f"{entry['status']}", flush=True)
        if stopped:
            return 130
        if code != 0:
            return 1
